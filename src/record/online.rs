//! Recording one true plant of the closed-loop harness ([`crate::eval::harness`]) through one
//! mode, on the `/mpc/<mode>/…` topics of [`Recorder::mpc`].

use super::{CycleTrace, MpcCycle, MpcTrace, Recorder};
use crate::closed_loop::Trajectory;
use crate::error::Result;
use crate::eval::harness::{HarnessConfig, Mode, PlantOutcome};
use crate::reference::Reference;

/// A 3D path and the hyperbox half-extents of its tube, one pair per point.
pub type Tube3d = (Vec<[f64; 3]>, Vec<[f64; 3]>);

/// How a plant's run is drawn by [`record_mpc`].
#[derive(Clone, Copy)]
pub struct MpcDrawing<'a, const NP: usize> {
    /// The input limits drawn beside the inputs (the upper bounds).
    pub limits: &'a [f64],
    /// The lower bounds, for limits that are not symmetric (a rotor's `f_min`); `None`:
    /// `−limits`.
    pub limits_lower: Option<&'a [f64]>,
    /// The 3D point drawn for a state of the true plant (the mass's position, the arm's tool
    /// tip).
    pub point3d: &'a dyn Fn(&[f64]) -> [f64; 3],
    /// The 3D path and tube of a cycle's plan from its rollout with sensitivity (the mass's
    /// position tube, the arm's tip tube).
    pub tube3d: &'a dyn Fn(&Trajectory<NP>) -> Tube3d,
}

/// Record `outcome`, one true plant's run through `mode` (`/mpc/<mode>/…`): its outputs
/// (`cfg`'s output states), the reference in force, its inputs, per cycle the new plan's 3D
/// path and tube (for the feasible cycles of a run with [`HarnessConfig::keep_plans`]), and
/// in every scene the obstacles of `cfg`.
///
/// Errors: those of [`Recorder::mpc`].
pub fn record_mpc<const NP: usize>(
    rec: &mut Recorder,
    mode: Mode,
    outcome: &PlantOutcome<NP>,
    cfg: &HarnessConfig<NP>,
    drawing: &MpcDrawing<'_, NP>,
) -> Result<()> {
    let n = outcome.t.len();
    let nx = outcome.x.len() / n.max(1);
    let nu = outcome.u.len() / n.max(1);
    let output_states = &cfg.controller.goal_states;
    let ny = output_states.len();
    let (mut y, mut y_ref, mut path) = (Vec::new(), Vec::new(), Vec::new());
    // the reference has every output; the first `ny` are the states' ([`crate::online::MpcSettings::goal_states`])
    let nr = outcome.schedule.ny();
    let (mut r, mut dr, mut ddr) = (vec![0.0; nr], vec![0.0; nr], vec![0.0; nr]);
    for (i, &t) in outcome.t.iter().enumerate() {
        let x = &outcome.x[i * nx..(i + 1) * nx];
        y.extend(output_states.iter().map(|&s| x[s]));
        outcome.schedule.eval(t, &mut r, &mut dr, &mut ddr);
        y_ref.extend_from_slice(&r[..ny]);
        path.push((drawing.point3d)(x));
    }
    let tubes: Vec<Tube3d> = outcome
        .cycles
        .iter()
        .enumerate()
        .map(|(k, c)| match outcome.plans.get(k) {
            Some((_, tr)) if c.feasible => (drawing.tube3d)(tr),
            _ => (Vec::new(), Vec::new()),
        })
        .collect();
    let cycles: Vec<CycleTrace<'_>> = outcome
        .cycles
        .iter()
        .zip(&tubes)
        .map(|(c, (p, h))| CycleTrace {
            stats: MpcCycle {
                t_measure: c.t_measure,
                t_switch: c.t_switch,
                planning_ms: c.planning_ms,
                rollouts: c.rollouts as u64,
                feasible: c.feasible,
                kept_previous: c.kept_previous,
                cost: c.cost,
                violation: c.violation,
            },
            path: p,
            half_extents: h,
        })
        .collect();
    let obstacles: Vec<_> = cfg
        .obstacles
        .iter()
        .flat_map(|o| o.obstacles.iter().copied())
        .collect();
    rec.mpc(&MpcTrace {
        mode: mode.name(),
        t: &outcome.t,
        ny,
        nu,
        y: &y,
        y_ref: &y_ref,
        u: &outcome.u,
        limit: drawing.limits,
        limit_lower: drawing.limits_lower,
        path: &path,
        cycles: &cycles,
        obstacles: &obstacles,
    })
}
