//! # sensitivity_tubes
//!
//! Robust motion planning for robots with uncertain model parameters, after *On the
//! Computation of Sensitivity Tubes* (Pupa, Belvedere, Secchi, Robuffo Giordano).
//!
//! A tracking controller uses nominal parameters `p_n`; the real ones lie in a box around
//! them. The closed-loop sensitivities `Π = ∂x/∂p`, `Θ = ∂u/∂p` (eq. 3–5) map that box to
//! *sensitivity tubes*, worst-case envelopes of every state and input (eq. 8–10).
//!
//! * [`dual`]: the scalar abstraction and dual numbers (forward-mode AD);
//! * [`sensitivity`]: the closed-loop rollout engine with exact discrete sensitivity;
//! * [`tube`]: hyperbox, ellipsoid and superquadric radii, envelopes, volume ratio;
//! * [`mod@reference`]: Bézier / clamped B-spline references with pinned boundaries;
//! * [`problem`] and [`planner`]: the robust planning problem (eq. 46) and the gradient-free
//!   sampling planner, which scores candidates on the fastest exact [`planner::Path`]:
//!   automatic differentiation, a system's hand-written tangent (DESIGN §9.5), or
//!   superposition for closed loops affine in the reference ([`affine`]);
//! * [`systems`]: the 3D point mass of the paper, the UR arms on a rigid-body dynamics core,
//!   a synthetic spring chain;
//! * [`montecarlo`]: validation of the tubes by perturbed simulations;
//! * [`record`]: MCAP logs for Foxglove.
#![warn(missing_docs)]
#![allow(clippy::needless_range_loop, clippy::too_many_arguments)]

pub mod affine;
pub mod dual;
pub mod error;
mod linalg;
pub mod montecarlo;
pub mod planner;
pub mod problem;
pub mod record;
pub mod reference;
pub mod sensitivity;
pub mod systems;
pub mod tube;

pub use dual::{Dual, LANES, Lanes, Real, Scalar};
pub use error::{Error, Result};
pub use problem::{Evaluation, Objective, Problem};
pub use reference::{
    Boundary, CurveFamily, LaneReference, Reference, SplineBasis, SplineReference,
};
pub use sensitivity::{
    ClosedLoop, Dims, Grid, Integrator, RefPoint, Tangent, TangentScratch, Trajectory, rollout,
    rollout_with,
};
pub use tube::{Envelope, KernelNorm, TubeShape, Uncertainty};
