//! # sensitivity_tubes
//!
//! Robust motion planning for robots with uncertain model parameters, after *On the
//! Computation of Sensitivity Tubes* (Pupa, Belvedere, Secchi, Robuffo Giordano).
//!
//! A tracking controller uses nominal parameters `p_n`; the real ones lie in a box around
//! them. The closed-loop sensitivities `Π = ∂x/∂p`, `Θ = ∂u/∂p` (eq. 3–5) map that box to
//! *sensitivity tubes*, worst-case envelopes of every state and input (eq. 8–10).
//!
//! Dependencies run one way, from the model to the tools around the planner (a room per
//! concept):
//!
//! * [`ad`]: the scalar abstraction, dual and hyper-dual numbers (forward-mode AD);
//!   [`seed`]: seed mixing for reproducible parallel draws;
//! * [`rbd`]: rigid-body dynamics (a general serial model, the DH chain, URDF reading);
//! * [`closed_loop`]: the [`ClosedLoop`] trait and the rollout engine with exact discrete
//!   sensitivity, first and second order;
//! * [`robots`]: the shipped closed loops, a file per robot (the paper's point mass, any serial
//!   arm, the UR arms, a synthetic spring chain);
//! * [`tube`]: hyperbox, ellipsoid and superquadric radii, Gaussian parameters and their
//!   chance tubes, envelopes, volume ratio;
//!   [`mod@reference`]: Bézier / clamped B-spline references with pinned boundaries;
//! * [`task`]: pluggable objectives and constraints (the paper's kernel norm, input and state
//!   limits, obstacles, goals, running costs, your own); [`problem`]: a planning problem for
//!   any closed loop; [`paper`]: the paper's problems and published solutions;
//! * [`scoring`]: the score of a candidate on the fastest exact [`scoring::Path`]: automatic
//!   differentiation, a system's hand-written tangent (docs/DESIGN.md §9.5), or superposition
//!   for closed loops affine in the reference;
//! * [`planner`]: the gradient-free sampling planner (MPPI with covariance adaptation);
//! * [`online`]: the controller a robot runs, [`online::Mpc`]: the planner online,
//!   replanning in a receding horizon from the measured state;
//! * [`eval`]: Monte Carlo validation of the tubes, certification on fresh draws, and the
//!   closed-loop harness that runs many true plants through the online controller;
//! * [`record`]: MCAP logs for Foxglove, and a plan sampled on the controller's clock with its
//!   tubes, as CSV or JSON;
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

pub mod ad;
pub mod check;
pub mod closed_loop;
pub mod dynamic;
pub mod error;
pub mod eval;
mod linalg;
pub mod online;
pub mod paper;
pub mod planner;
pub mod problem;
pub mod rbd;
pub mod record;
pub mod reference;
pub mod robots;
pub mod scoring;
pub mod seed;
pub mod task;
pub mod tube;

pub use ad::{Dual, HyperDual, LANES, Lanes, Real, Scalar};
pub use closed_loop::{
    ClosedLoop, Dims, Grid, Integrator, RefPoint, Tangent, TangentScratch, Trajectory,
    has_hand_tangent, rollout, rollout_with,
};
pub use error::{Error, Result};
pub use problem::{Evaluation, Problem, ProblemBuilder};
pub use reference::{
    Boundary, CurveFamily, LaneReference, Reference, SplineBasis, SplineReference,
};
pub use task::{Task, TaskTerm, Term};
pub use tube::{Envelope, KernelNorm, TubeShape, Uncertainty};
