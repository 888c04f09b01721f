//! [`Problem::evaluate`]: the one way to evaluate a reference (its rollout, the task's score
//! through the scorer's tally, and the input-tube margins), here beside the tally it runs.

use super::tally::Tally;
use crate::closed_loop::{ClosedLoop, rollout};
use crate::error::Result;
use crate::problem::{Evaluation, Problem};
use crate::reference::Reference;
use crate::tube::{Envelope, TubeShape};

impl<Sys: ClosedLoop<NP>, const NP: usize> Problem<Sys, NP> {
    /// Roll `reference` out with sensitivity and evaluate the task (under the first of
    /// `shapes`; if none, the hyperbox, or for a Gaussian the ellipsoid `σ`:
    /// [`Uncertainty::default_shape`](crate::Uncertainty::default_shape)) and the input-tube
    /// margins under each of `shapes`. The one way to evaluate a reference; many candidates of
    /// the problem's family are scored with [`Scorer::score_batch`](super::Scorer::score_batch).
    ///
    /// Errors: validation, rollout errors, and
    /// [`Uncertainty::check_shape`](crate::Uncertainty::check_shape)'s for a shape that does
    /// not fit the uncertainty.
    pub fn evaluate<R: Reference + ?Sized>(
        &self,
        reference: &R,
        shapes: &[TubeShape],
    ) -> Result<Evaluation<NP>> {
        self.validate()?;
        let trajectory = rollout(self.system(), reference, self.grid())?;
        let d = self.system().dims();
        let first = shapes
            .first()
            .copied()
            .unwrap_or(self.uncertainty().default_shape());
        self.uncertainty().check_shape(first)?;
        let mut tally = Tally::new(self.task(), d, self.grid().ts, self.tube_skip(), first);
        let dual =
            |v: &[f64], rows: &[[f64; NP]], k: usize| crate::ad::dual::Dual::new(v[k], rows[k]);
        for i in 0..trajectory.len() {
            let (x, pi, u, th) = (
                trajectory.x_at(i),
                trajectory.pi_at(i),
                trajectory.u_at(i),
                trajectory.theta_at(i),
            );
            tally.sample_duals(
                self.task(),
                self.uncertainty(),
                i,
                self.grid().time(i),
                (0..d.nx).map(|k| dual(x, pi, k)),
                (0..d.nu).map(|k| dual(u, th, k)),
            );
        }
        let (x, pi) = (&trajectory.x_final, &trajectory.pi_final);
        let (cost, violation) = tally.finish(
            self.task(),
            self.uncertainty(),
            self.grid().tf,
            (0..d.nx).map(|k| dual(x, pi, k)),
        );
        let mut margin = Vec::new();
        let mut max_radius = Vec::new();
        let mut peaks = Vec::new();
        for &s in shapes {
            let e = Envelope::new(
                self.uncertainty(),
                s,
                &trajectory.u,
                &trajectory.theta,
                d.nu,
                self.tube_skip(),
            )?;
            let m = match self.task().input_limits() {
                Some(l) => e.margin_bounds(l.0.lower(), l.0.upper()),
                None => f64::INFINITY,
            };
            margin.push((s, m));
            let pk = e
                .upper
                .iter()
                .zip(&e.lower)
                .fold(0.0f64, |m, (a, b)| m.max(a.abs()).max(b.abs()));
            peaks.push((s, pk));
            max_radius.push((s, (0..d.nu).map(|c| e.max_radius(c)).collect()));
        }
        let max_abs_u = trajectory.u.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        Ok(Evaluation {
            trajectory,
            cost,
            violation,
            margin,
            max_radius,
            max_abs_u,
            peak: peaks,
        })
    }
}
