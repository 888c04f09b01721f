//! # sensitivity_tubes
//!
//! Robust motion planning for robots with uncertain model parameters, after *On the
//! Computation of Sensitivity Tubes* (Pupa, Belvedere, Secchi, Robuffo Giordano).
//!
//! A tracking controller uses nominal parameters `p_n`; the real ones lie in a box around
//! them. The closed-loop sensitivities `Π = ∂x/∂p`, `Θ = ∂u/∂p` (eq. 3–5) map that box to
//! *sensitivity tubes*, worst-case envelopes of every state and input (eq. 8–10).
//!
//! Dependencies run one way, from the model to the tools around the planner:
//!
//! * [`dual`]: the scalar abstraction and dual numbers (forward-mode AD); [`hyperdual`]:
//!   hyper-dual numbers (value, gradient and Hessian, second-order AD); [`seed`]: seed
//!   mixing for reproducible parallel draws;
//! * [`systems`]: plants, controllers and rigid-body dynamics (the paper's point mass, the
//!   UR arms, a synthetic spring chain);
//! * [`sensitivity`]: the closed-loop rollout engine with exact discrete sensitivity;
//!   [`second_order`]: the same rollout on hyper-dual numbers, with the exact Hessians
//!   `∂²x/∂p²`, `∂²u/∂p²` of the discrete trajectory;
//! * [`tube`]: hyperbox, ellipsoid and superquadric radii, Gaussian parameters and their
//!   chance tubes, envelopes, volume ratio;
//!   [`mod@reference`]: Bézier / clamped B-spline references with pinned boundaries;
//! * [`task`]: pluggable objectives and constraints (the paper's kernel norm, input and state
//!   limits, obstacles, goals, running costs, your own); [`problem`]: a planning problem for
//!   any closed loop; [`problems`]: the paper's problems;
//! * [`scoring`]: the score of a candidate on the fastest exact [`scoring::Path`]: automatic
//!   differentiation, a system's hand-written tangent (docs/DESIGN.md §9.5), or superposition
//!   for closed loops affine in the reference;
//! * [`planner`]: the gradient-free sampling planner (MPPI with covariance adaptation);
//! * [`montecarlo`]: validation of the tubes by perturbed simulations;
//! * [`mpc`]: the planner online, replanning in a receding horizon, and a harness that runs
//!   many true plants through it;
//! * [`record`]: MCAP logs for Foxglove; [`export`]: a plan sampled on the controller's clock
//!   with its tubes, as CSV or JSON;
//! * [`dynamic`]: the front door for sizes known at run time only: a URDF arm's problem
//!   with any number of joints and uncertain parameters, planned, scored, validated and
//!   recorded with plain values in and out (the examples and bindings use it);
//! * [`check`]: checks of user-given numbers (flags, constructor arguments) with typed errors
//!   naming the setting.
//!
//! The design note `docs/DESIGN.md` in the repository has the math (with the paper's
//! errata), the architecture and the fast paths' conditions; `README.md` shows how to write
//! your own system and task.
#![warn(missing_docs)]
#![allow(clippy::needless_range_loop, clippy::too_many_arguments)]

pub mod certify;
pub mod check;
pub mod dual;
pub mod dynamic;
pub mod error;
pub mod export;
pub mod hyperdual;
mod linalg;
pub mod montecarlo;
pub mod mpc;
pub mod planner;
pub mod problem;
pub mod problems;
pub mod record;
pub mod reference;
pub mod scoring;
pub mod second_order;
pub mod seed;
pub mod sensitivity;
pub mod systems;
pub mod task;
pub mod tube;

pub use dual::{Dual, LANES, Lanes, Real, Scalar};
pub use error::{Error, Result};
pub use hyperdual::HyperDual;
pub use problem::{Evaluation, Problem, ProblemBuilder};
pub use reference::{
    Boundary, CurveFamily, LaneReference, Reference, SplineBasis, SplineReference,
};
pub use sensitivity::{
    ClosedLoop, Dims, Grid, Integrator, RefPoint, Tangent, TangentScratch, Trajectory,
    has_hand_tangent, rollout, rollout_with,
};
pub use task::{Task, TaskTerm, Term};
pub use tube::{Envelope, KernelNorm, TubeShape, Uncertainty};
