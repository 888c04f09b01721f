//! The online examples' shared flags, summaries and recording (`mpc_mass`, `mpc_ur10e`).

use super::*;

/// One mode of an online-MPPI comparison as summary JSON (the keys of the examples'
/// `logs/mpc_*.summary.json`).
pub fn mode_json(s: &sensitivity_tubes::mpc::ModeSummary, obstacles: bool) -> Value {
    let mut v = json!({
        "plants": s.plants,
        "limit_violations": s.limit_violations,
        "worst_limit_excess": s.worst_limit_excess,
        "final_error": {"median": s.final_error.0, "max": s.final_error.1},
        "cost": {"median": s.cost.0, "max": s.cost.1},
        "cycle_ms": {"p50": nan_null(s.cycle_ms.0), "p99": nan_null(s.cycle_ms.1), "max": nan_null(s.cycle_ms.2)},
        "rollouts_per_cycle": nan_null(s.rollouts_per_cycle),
        "cycles": s.cycles,
        "deadline_misses": s.deadline_misses,
        "kept_previous": s.kept_previous,
        "guard_rejected": s.guard_rejected,
    });
    if obstacles {
        v["obstacle_hits"] = json!(s.obstacle_hits);
        v["worst_penetration"] = json!(s.worst_penetration);
    }
    v
}

fn nan_null(v: f64) -> Value {
    if v.is_finite() { json!(v) } else { Value::Null }
}

/// The three modes side by side.
pub fn print_modes(
    rows: &[(
        sensitivity_tubes::mpc::Mode,
        sensitivity_tubes::mpc::ModeSummary,
    )],
    unit: &str,
    obstacles: bool,
) {
    let cell = |f: &dyn Fn(&sensitivity_tubes::mpc::ModeSummary) -> String| {
        rows.iter()
            // a space before each cell: wide cells stay apart
            .map(|(_, s)| format!(" {:>15}", f(s)))
            .collect::<String>()
    };
    println!(
        "{:<34}{}",
        "",
        rows.iter()
            .map(|(m, _)| format!(" {:>15}", m.name()))
            .collect::<String>()
    );
    println!("{:<34}{}", "plants", cell(&|s| s.plants.to_string()));
    println!(
        "{:<34}{}",
        "over the input limit (no sat.)",
        cell(&|s| s.limit_violations.to_string())
    );
    println!(
        "{:<34}{}",
        format!("worst excess ({unit})"),
        cell(&|s| format!("{:.4}", s.worst_limit_excess))
    );
    if obstacles {
        println!(
            "{:<34}{}",
            "obstacle hits",
            cell(&|s| s.obstacle_hits.to_string())
        );
        println!(
            "{:<34}{}",
            "deepest penetration (m)",
            cell(&|s| format!("{:.2e}", s.worst_penetration))
        );
    }
    println!(
        "{:<34}{}",
        "final error median / max",
        cell(&|s| format!("{:.1e}/{:.1e}", s.final_error.0, s.final_error.1))
    );
    println!(
        "{:<34}{}",
        "executed cost median",
        cell(&|s| format!("{:.4e}", s.cost.0))
    );
    println!(
        "{:<34}{}",
        "cycle ms p50 / p99 / max",
        cell(&|s| if s.cycles == 0 {
            "-".into()
        } else {
            format!(
                "{:.1}/{:.1}/{:.1}",
                s.cycle_ms.0, s.cycle_ms.1, s.cycle_ms.2
            )
        })
    );
    println!(
        "{:<34}{}",
        "rollouts per cycle (median)",
        cell(&|s| if s.cycles == 0 {
            "-".into()
        } else {
            format!("{:.0}", s.rollouts_per_cycle)
        })
    );
    println!("{:<34}{}", "cycles", cell(&|s| s.cycles.to_string()));
    println!(
        "{:<34}{}",
        "misses / kept previous (guard)",
        cell(&|s| format!(
            "{}/{} ({})",
            s.deadline_misses, s.kept_previous, s.guard_rejected
        ))
    );
}

/// Record one true plant's run through one mode (`/mpc/<mode>/…`): its outputs, the
/// reference in force, its inputs, per cycle the new plan's 3D path and tube from `tube3d`
/// (the mass's position tube, the arm's tip tube), and in every scene the obstacles of `cfg`;
/// `point3d` maps a state to the 3D point drawn for the true plant.
pub fn record_mpc<const NP: usize>(
    rec: &mut sensitivity_tubes::record::Recorder,
    mode: sensitivity_tubes::mpc::Mode,
    outcome: &sensitivity_tubes::mpc::PlantOutcome<NP>,
    cfg: &sensitivity_tubes::mpc::MpcConfig<NP>,
    limits: &[f64],
    point3d: impl Fn(&[f64]) -> [f64; 3],
    tube3d: impl Fn(&sensitivity_tubes::Trajectory<NP>) -> (Vec<[f64; 3]>, Vec<[f64; 3]>),
) -> Result<(), sensitivity_tubes::Error> {
    use sensitivity_tubes::Reference;
    use sensitivity_tubes::record::{CycleTrace, MpcCycle, MpcTrace};
    let n = outcome.t.len();
    let nx = outcome.x.len() / n;
    let nu = outcome.u.len() / n;
    let output_states = &cfg.output_states;
    let ny = output_states.len();
    let (mut y, mut y_ref, mut path) = (Vec::new(), Vec::new(), Vec::new());
    let (mut r, mut dr, mut ddr) = (vec![0.0; ny], vec![0.0; ny], vec![0.0; ny]);
    for (i, &t) in outcome.t.iter().enumerate() {
        let x = &outcome.x[i * nx..(i + 1) * nx];
        y.extend(output_states.iter().map(|&s| x[s]));
        outcome.schedule.eval(t, &mut r, &mut dr, &mut ddr);
        y_ref.extend_from_slice(&r);
        path.push(point3d(x));
    }
    type Tube = (Vec<[f64; 3]>, Vec<[f64; 3]>);
    let tubes: Vec<Tube> = outcome
        .cycles
        .iter()
        .map(|c| match &c.plan {
            Some((_, tr)) if c.feasible => tube3d(tr),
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
        limit: limits,
        path: &path,
        cycles: &cycles,
        obstacles: &obstacles,
    })
}

/// `--live`: serve the recording over the Foxglove WebSocket protocol on loopback (needs the
/// crate's `live` feature).
pub fn serve_live(
    rec: &mut sensitivity_tubes::record::Recorder,
    port: u16,
) -> Result<(), Box<dyn std::error::Error>> {
    #[cfg(feature = "live")]
    {
        let addr = rec.serve_live("127.0.0.1", port)?;
        println!("live: Foxglove → Open connection → Foxglove WebSocket → ws://{addr}");
        Ok(())
    }
    #[cfg(not(feature = "live"))]
    {
        let _ = (rec, port);
        Err(
            "--live needs the `live` feature: cargo run --release --features live --example ..."
                .into(),
        )
    }
}

/// The offline plans the modes start from, and the back-off of the tube planner's cycles
/// ([`MpcConfig::back_off`](sensitivity_tubes::mpc::MpcConfig::back_off)).
///
/// The robust plan is made on `pb` with its input limits backed off by `disturbance` (per
/// input: what an unmodelled disturbance can add to `u`) and, with `certify`, certified
/// against the first-order tube's linearisation error ([`certify`](sensitivity_tubes::eval::certify::certify):
/// the true closed loop at the box's vertices and fresh draws, without the disturbance); the
/// back-off is then `disturbance` plus the certification's tightening. The nominal plan is
/// made on `pb` with every tube radius zero and no back-off.
pub fn offline_plans<Sys: sensitivity_tubes::ClosedLoop<NP> + Clone, const NP: usize>(
    pb: &sensitivity_tubes::Problem<Sys, NP>,
    disturbance: &[f64],
    certify: bool,
    iterations: usize,
    seed: u64,
    unit: &str,
) -> Result<OfflinePlans, sensitivity_tubes::Error> {
    use sensitivity_tubes::eval::certify::{CertifyConfig, certify as certify_plan};
    use sensitivity_tubes::planner::{NoObserver, Planner, PlannerConfig};
    let cfg = PlannerConfig {
        samples: 64,
        max_iterations: iterations,
        seed,
        ..PlannerConfig::default()
    };
    let nominal_pb = sensitivity_tubes::mpc::nominal_problem(pb)?;
    let robust_pb = pb.with_input_back_off(disturbance)?;
    let t0 = std::time::Instant::now();
    let mut robust = Planner::new(&robust_pb, cfg.clone())?.optimise(&mut NoObserver)?;
    let nominal = Planner::new(&nominal_pb, cfg)?.optimise(&mut NoObserver)?;
    println!(
        "offline plans ({:.1} s): robust cost {:.4e} feasible {}, nominal cost {:.4e} feasible {}",
        t0.elapsed().as_secs_f64(),
        robust.score.objective,
        robust.feasible,
        nominal.score.objective,
        nominal.feasible
    );
    let mut back_off = disturbance.to_vec();
    let mut certification = None;
    if certify {
        let t0 = std::time::Instant::now();
        let limits = robust_pb
            .symmetric_input_limits()
            .ok_or(sensitivity_tubes::Error::Unsupported {
                what: "certification without symmetric input limits",
            })?
            .to_vec();
        let cc = CertifyConfig {
            seed,
            ..CertifyConfig::default()
        };
        let (certified, c) = certify_plan(&robust_pb, &robust, &limits, TubeShape::Hyperbox, &cc)?;
        print!("({:.1} s) ", t0.elapsed().as_secs_f64());
        print_certification(&c, unit);
        for (b, t) in back_off.iter_mut().zip(&c.tightening) {
            *b += t;
        }
        robust = certified;
        certification = Some(c);
    }
    Ok(OfflinePlans {
        robust,
        nominal,
        back_off,
        certification,
    })
}

/// What [`offline_plans`] gives.
pub struct OfflinePlans {
    /// The robust plan (certified, when asked).
    pub robust: PlanResult,
    /// The nominal plan.
    pub nominal: PlanResult,
    /// The tube cycles' back-off per input.
    pub back_off: Vec<f64>,
    /// The certification of the robust plan.
    pub certification: Option<sensitivity_tubes::eval::certify::Certification>,
}

/// The three modes' summaries in mode order, and their JSON.
pub type ModeRows = (
    Vec<(
        sensitivity_tubes::mpc::Mode,
        sensitivity_tubes::mpc::ModeSummary,
    )>,
    serde_json::Map<String, Value>,
);

/// Run every plant through the three modes (offline and tube from `robust`, nominal from
/// `nominal`), print each mode's wall time, and record plant `shown` of each mode (its plans
/// kept) when `rec` is given. Returns the summaries in mode order and their JSON.
#[allow(clippy::too_many_arguments)]
pub fn run_modes<Sys: sensitivity_tubes::ClosedLoop<NP> + Clone + Send, const NP: usize>(
    pb: &sensitivity_tubes::Problem<Sys, NP>,
    robust: &PlanResult,
    nominal: &PlanResult,
    plants: &sensitivity_tubes::mpc::PlantSet<NP>,
    cfg: &sensitivity_tubes::mpc::MpcConfig<NP>,
    seed: u64,
    mut rec: Option<&mut sensitivity_tubes::record::Recorder>,
    shown: usize,
    limits: &[f64],
    obstacles: bool,
    point3d: impl Fn(&[f64]) -> [f64; 3] + Copy,
    tube3d: impl Fn(&sensitivity_tubes::Trajectory<NP>) -> (Vec<[f64; 3]>, Vec<[f64; 3]>) + Copy,
) -> Result<ModeRows, sensitivity_tubes::Error> {
    use sensitivity_tubes::mpc::{self, Mode, MpcConfig};
    let mut rows = Vec::new();
    let mut modes = serde_json::Map::new();
    for mode in Mode::ALL {
        let initial = if mode == Mode::Nominal {
            &nominal.reference
        } else {
            &robust.reference
        };
        let t = std::time::Instant::now();
        let out = mpc::run_plants(pb, mode, initial, plants, cfg, seed)?;
        let s = mpc::summarise(&out, cfg.period, 0.0);
        println!("{:<8} {:.1} s", mode.name(), t.elapsed().as_secs_f64());
        if let Some(r) = rec.as_deref_mut() {
            let keep = MpcConfig {
                keep_plans: true,
                ..cfg.clone()
            };
            let o = mpc::run_plant(
                pb,
                mode,
                initial,
                plants.parameters[shown],
                &keep,
                sensitivity_tubes::seed::mix(seed, shown as u64),
            )?;
            record_mpc(r, mode, &o, cfg, limits, point3d, tube3d)?;
        }
        modes.insert(mode.name().into(), mode_json(&s, obstacles));
        rows.push((mode, s));
    }
    Ok((rows, modes))
}

/// The options both online examples share (`#[command(flatten)]` into their `Args`).
#[derive(clap::Args)]
pub struct OnlineArgs {
    /// Plants run at once, each on one core with its own planner (1: one plant at a time,
    /// the planner on every core).
    #[arg(long, default_value_t = 1)]
    pub plant_threads: usize,
    /// Start each cycle from the total sensitivity since t = 0 (nominal loop on the executed
    /// references) instead of from zero at the measured state.
    #[arg(long)]
    pub carry_sensitivity: bool,
    /// Weight of the cycles' terminal goal cost on the nominal rollout from the measured
    /// state, `w ‖y(t_e) − y_e‖²` beside the kernel (0: none).
    #[arg(long, default_value_t = 1.0)]
    pub goal_weight: f64,
    /// Take every cycle's best feasible plan, even when it is worse than the reference in
    /// force on the rest of the motion (no switch guard).
    #[arg(long)]
    pub unguarded: bool,
    /// Seed of the plans, the plants and the cycles.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Worker threads (0: all cores).
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// Do not write the MCAP log.
    #[arg(long)]
    pub no_log: bool,
    /// Also serve the log's topics live over the Foxglove WebSocket protocol on loopback
    /// while the example runs (build with `--features live`).
    #[arg(long)]
    pub live: bool,
    /// Port of the live view.
    #[arg(long, default_value_t = 8765)]
    pub port: u16,
    /// Keep the live view up this long after the run (s).
    #[arg(long, default_value_t = 0.0)]
    pub live_hold: f64,
}

/// One cycle's budget and horizon, as each online example sets them.
pub struct CycleArgs {
    /// Replanning period `T_r` (s).
    pub period: f64,
    /// Planning window (s; 0: the whole remaining motion).
    pub window: f64,
    /// Candidates per iteration.
    pub samples: usize,
    /// Iterations per cycle.
    pub iterations: usize,
    /// Exploration scale around the warm start.
    pub sigma: f64,
    /// No replanning once less than this remains of the motion (s).
    pub min_horizon: f64,
}

impl OnlineArgs {
    /// The receding-horizon configuration: `cycle`'s budget and horizon, these options, the
    /// tube cycles' `back_off`, the goal on `output_states`; no saturation, no plans kept.
    pub fn config<const NP: usize>(
        &self,
        cycle: &CycleArgs,
        output_states: Vec<usize>,
        obstacles: Vec<sensitivity_tubes::task::Obstacles>,
        disturbance: sensitivity_tubes::mpc::Disturbance<NP>,
        back_off: Vec<f64>,
    ) -> sensitivity_tubes::mpc::MpcConfig<NP> {
        sensitivity_tubes::mpc::MpcConfig {
            period: cycle.period,
            planner: sensitivity_tubes::planner::PlannerConfig {
                samples: cycle.samples,
                max_iterations: cycle.iterations,
                sigma0: cycle.sigma,
                stall_iterations: 0,
                path: sensitivity_tubes::scoring::Path::Auto,
                recheck_all: false,
                ..Default::default()
            },
            min_horizon: cycle.min_horizon,
            window: (cycle.window > 0.0).then_some(cycle.window),
            output_states,
            obstacles,
            disturbance,
            saturate: false,
            plant_threads: self.plant_threads,
            carry_sensitivity: self.carry_sensitivity,
            back_off,
            goal_weight: self.goal_weight,
            guard_switch: !self.unguarded,
            keep_plans: false,
        }
    }

    /// The recorder of `out` (none with `--no-log` unless live), serving it live with
    /// `--live`.
    pub fn recorder(
        &self,
        out: &str,
    ) -> Result<Option<sensitivity_tubes::record::Recorder>, Box<dyn std::error::Error>> {
        let mut rec = recorder(out, self.no_log && !self.live)?;
        if self.live {
            serve_live(rec.as_mut().ok_or("--live needs the log")?, self.port)?;
        }
        Ok(rec)
    }

    /// The summary keys both examples write, `extra`'s keys merged in.
    pub fn summary(
        &self,
        cycle: &CycleArgs,
        limit: f64,
        threads: usize,
        plans: &OfflinePlans,
        modes: &serde_json::Map<String, Value>,
        extra: Value,
    ) -> Value {
        let mut v = json!({
            "period_s": cycle.period,
            "limit": limit,
            "seed": self.seed,
            "threads": threads,
            "plant_threads": self.plant_threads,
            "window_s": if cycle.window > 0.0 { json!(cycle.window) } else { Value::Null },
            "min_horizon_s": cycle.min_horizon,
            "sensitivity_at_switch": if self.carry_sensitivity { "carried over" } else { "zero" },
            "goal_weight": self.goal_weight,
            "guard_switch": !self.unguarded,
            "certification": plans.certification.as_ref().map(sensitivity_tubes::eval::certify::Certification::to_json),
            "offline": modes["offline"],
            "nominal": modes["nominal"],
            "tube": modes["tube"],
        });
        if let (Some(m), Value::Object(e)) = (v.as_object_mut(), extra) {
            m.extend(e);
        }
        v
    }

    /// Keep the live view up for `--live-hold`, then close the log (printing where it is).
    pub fn finish(
        &self,
        rec: Option<sensitivity_tubes::record::Recorder>,
    ) -> Result<(), Box<dyn std::error::Error>> {
        if self.live && self.live_hold > 0.0 {
            std::thread::sleep(std::time::Duration::from_secs_f64(self.live_hold));
        }
        if let Some(r) = rec.filter(|_| !self.no_log) {
            let done = r.finish()?;
            println!("log: {} ({} messages)", done.path.display(), done.total());
        }
        Ok(())
    }
}
