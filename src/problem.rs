//! A robust planning problem (paper eq. 46) and the evaluation of one reference against it.
//!
//! `min_a ‖Π(a, t_f) W Π(a, t_f)ᵀ‖_γ` subject to the boundary conditions (by construction of
//! the [`CurveFamily`]) and the robust input constraint
//! `−u_max + α_Θ(a) ≤ u(a) ≤ u_max − α_Θ(a)`, i.e. `|u_i| + α_i ≤ u_max,i` at every sample.

use crate::error::{Error, Result, check_len};
use crate::reference::{BasisTable, CurveFamily, Reference, SplineReference};
use crate::sensitivity::{ClosedLoop, Grid, Trajectory, rollout};
use crate::tube::{Envelope, KernelNorm, TubeShape, Uncertainty};

/// The planning objective.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Objective {
    /// `‖Π(t_f) W Π(t_f)ᵀ‖_γ` (eq. 46): terminal sensitivity, Frobenius or spectral.
    Kernel(KernelNorm),
    /// The worst-case input bound `max_{t,i} (|u_i| + α_i)` under the constraint's tube shape:
    /// minimising it gives the smallest uniform actuator limit the motion can meet robustly.
    TubePeak,
}

/// System, uncertainty, time grid, reference family, limits and objective.
#[derive(Debug, Clone)]
pub struct Problem<Sys, const NP: usize> {
    /// Plant and controller.
    pub system: Sys,
    /// The parameter set (box or zonotope).
    pub uncertainty: Uncertainty<NP>,
    /// Time grid and integrator.
    pub grid: Grid,
    /// References with pinned boundaries; the free control points are the decision vector.
    pub family: CurveFamily,
    /// Symmetric input limits `u_max,i`.
    pub limits: Vec<f64>,
    /// Samples at the start where the tube radius is forced to 0 (paper: 3 for the mass).
    pub tube_skip: usize,
    /// What to minimise.
    pub objective: Objective,
    /// Optional symmetric state limits `|x_i| + α_i ≤ x_max,i` (`f64::INFINITY` for a free
    /// component); `None` for no state constraint.
    pub state_limits: Option<Vec<f64>>,
}

/// How one reference fares on a [`Problem`].
#[derive(Debug, Clone)]
pub struct Evaluation<const NP: usize> {
    /// The nominal rollout with its sensitivity.
    pub trajectory: Trajectory<NP>,
    /// The objective: `‖Π(t_f) W Π(t_f)ᵀ‖_γ`, or for [`Objective::TubePeak`] the peak
    /// `max (|u| + α)` under the first of the evaluated shapes.
    pub cost: f64,
    /// Input-tube margin `min_{t,i} (u_max,i − (|u_i| + α_i))` per shape (negative: violated).
    pub margin: Vec<(TubeShape, f64)>,
    /// Largest input-tube radius per input and shape.
    pub max_radius: Vec<(TubeShape, Vec<f64>)>,
    /// Largest `|u_i|` of the nominal rollout.
    pub max_abs_u: f64,
    /// `max_{t,i} (|u_i| + α_i)` per shape.
    pub peak: Vec<(TubeShape, f64)>,
}

impl<const NP: usize> Evaluation<NP> {
    /// `max_{t,i} (|u_i| + α_i)` under `shape` (`u_max − margin` for uniform limits); NaN if
    /// the shape was not evaluated.
    pub fn max_abs_u_plus_radius(&self, shape: TubeShape) -> f64 {
        self.peak
            .iter()
            .find(|(s, _)| *s == shape)
            .map_or(f64::NAN, |m| m.1)
    }
    /// The margin under `shape`, if it was evaluated.
    pub fn margin_of(&self, shape: TubeShape) -> Option<f64> {
        self.margin.iter().find(|(s, _)| *s == shape).map(|m| m.1)
    }
    /// The per-input maximum radius under `shape`, if it was evaluated.
    pub fn max_radius_of(&self, shape: TubeShape) -> Option<&[f64]> {
        self.max_radius
            .iter()
            .find(|(s, _)| *s == shape)
            .map(|m| m.1.as_slice())
    }
}

impl<Sys: ClosedLoop<NP> + Clone, const NP: usize> Problem<Sys, NP> {
    /// The same problem on a time grid `factor` times coarser (same horizon and integrator;
    /// `tube_skip` scaled to cover the same time), for the cheap first iterations of a
    /// coarse-to-fine plan ([`Planner::with_warmup`](crate::planner::Planner::with_warmup)).
    ///
    /// Errors: [`Error::Zero`] for `factor = 0`, [`Error::StepDoesNotDivideHorizon`] when the
    /// coarse step does not divide the horizon.
    pub fn coarsened(&self, factor: usize) -> Result<Self> {
        if factor == 0 {
            return Err(Error::Zero {
                what: "grid coarsening factor",
            });
        }
        let g = self.grid;
        Ok(Self {
            grid: Grid::new(g.integrator, g.ts * factor as f64, g.tf)?,
            tube_skip: self.tube_skip.div_ceil(factor),
            ..self.clone()
        })
    }
}

impl<Sys: ClosedLoop<NP>, const NP: usize> Problem<Sys, NP> {
    /// A reference of the family for scoring candidates on this grid (fill its control points
    /// per candidate), with the basis tabulated at every sample and RK4 half step once, shared
    /// by every copy.
    pub(crate) fn scoring_reference(&self) -> Result<SplineReference> {
        let g = &self.grid;
        let table = BasisTable::new(self.family.basis(), g.tf, 0.5 * g.ts)?;
        Ok(self
            .family
            .curve(&vec![0.0; self.family.n_free()])?
            .with_table(std::sync::Arc::new(table)))
    }

    /// Checks sizes and limits.
    pub fn validate(&self) -> Result<()> {
        let d = self.system.dims();
        check_len("reference outputs", d.ny, self.family.ny())?;
        check_len("input limits", d.nu, self.limits.len())?;
        for (index, &value) in self.limits.iter().enumerate() {
            if value.is_nan() || value <= 0.0 {
                return Err(Error::ImpossibleLimit { index, value });
            }
        }
        if let Some(xl) = &self.state_limits {
            check_len("state limits", d.nx, xl.len())?;
            for (index, &value) in xl.iter().enumerate() {
                if value.is_nan() || value <= 0.0 {
                    return Err(Error::ImpossibleLimit { index, value });
                }
            }
        }
        if self.grid.samples <= self.tube_skip {
            return Err(Error::OutOfRange {
                what: "tube_skip (must be below the number of samples)",
                value: self.tube_skip as f64,
            });
        }
        Ok(())
    }

    /// Roll `reference` out with sensitivity and evaluate the objective and the input-tube
    /// margins under each of `shapes`.
    pub fn evaluate<R: Reference + ?Sized>(
        &self,
        reference: &R,
        shapes: &[TubeShape],
    ) -> Result<Evaluation<NP>> {
        self.validate()?;
        let trajectory = rollout(&self.system, reference, &self.grid)?;
        let nu = self.system.dims().nu;
        let peak = |shape| -> Result<f64> {
            let e = Envelope::new(
                &self.uncertainty,
                shape,
                &trajectory.u,
                &trajectory.theta,
                nu,
                self.tube_skip,
            )?;
            Ok(e.upper
                .iter()
                .zip(&e.lower)
                .fold(0.0f64, |m, (a, b)| m.max(a.abs()).max(b.abs())))
        };
        let cost = match self.objective {
            Objective::Kernel(norm) => self.uncertainty.kernel_norm(norm, &trajectory.pi_final),
            Objective::TubePeak => peak(shapes.first().copied().unwrap_or(TubeShape::Hyperbox))?,
        };
        let mut margin = Vec::new();
        let mut max_radius = Vec::new();
        let mut peaks = Vec::new();
        for &s in shapes {
            let e = Envelope::new(
                &self.uncertainty,
                s,
                &trajectory.u,
                &trajectory.theta,
                nu,
                self.tube_skip,
            )?;
            margin.push((s, e.margin(&self.limits)));
            let pk = e
                .upper
                .iter()
                .zip(&e.lower)
                .fold(0.0f64, |m, (a, b)| m.max(a.abs()).max(b.abs()));
            peaks.push((s, pk));
            max_radius.push((s, (0..nu).map(|c| e.max_radius(c)).collect()));
        }
        let max_abs_u = trajectory.u.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        Ok(Evaluation {
            trajectory,
            cost,
            margin,
            max_radius,
            max_abs_u,
            peak: peaks,
        })
    }
}
