//! # sensitivity_tubes
//!
//! Robust motion planning for robots with uncertain model parameters, after *On the
//! Computation of Sensitivity Tubes* (Pupa, Belvedere, Secchi, Robuffo Giordano).
//!
//! A tracking controller uses nominal parameters `p_n`; the real ones lie in a box around
//! them. The closed-loop sensitivities `Π = ∂x/∂p`, `Θ = ∂u/∂p` (eq. 3–5) map that box to
//! *sensitivity tubes*, worst-case envelopes of every state and input (eq. 8–10). A
//! gradient-free sampling planner ([`Planner`], MPPI) scores thousands of candidate
//! references with those tubes as exact constraints, a Monte Carlo ([`MonteCarlo`])
//! validates the plan on the true closed loop, and a [`Recorder`] writes it to MCAP for
//! Foxglove.
//!
//! # Where to start
//!
//! * **Plan a shipped robot, sizes known at run time** (a URDF, flags, Python):
//!   [`AnyProblem`], the front door: `&[f64]` in and out.
//! * **Your own robot**: implement [`ClosedLoop`] over a [`Scalar`], pose a [`Problem`]
//!   with [`Problem::builder`] (an [`Uncertainty`], a [`Grid`], a [`CurveFamily`] of
//!   references, the task's [`Term`]s), then plan it with a [`Planner`].
//! * **Online**: [`online::Mpc::replan`] takes the measured state and returns the
//!   reference to track.
//!
//! # The rooms
//!
//! Dependencies run one way, from the model to the tools around the planner (docs/DESIGN.md
//! §3 draws them):
//!
//! * [`ad`]: the scalar abstraction, dual and hyper-dual numbers (forward-mode AD);
//!   [`seed`]: seed mixing for reproducible parallel draws;
//! * [`rbd`]: rigid-body dynamics (the general serial model, the DH chain, URDF reading);
//! * [`tube`]: hyperbox, ellipsoid and superquadric radii, Gaussian parameters and their
//!   chance tubes, envelopes, volume ratio; [`mod@reference`]: Bézier / clamped B-spline
//!   references with pinned boundaries;
//! * [`closed_loop`]: the [`ClosedLoop`] trait and the rollout engine with exact discrete
//!   sensitivity, first and second order;
//! * [`robots`]: the shipped robots, a file each (the paper's point mass, any serial arm,
//!   the UR arms, a synthetic spring chain);
//! * [`task`]: pluggable objectives and constraints (the paper's kernel norm, input and
//!   state limits, obstacles, goals, running costs, your own); [`problem`]: a planning
//!   problem for any closed loop; [`paper`]: the paper's problems and published solutions;
//! * [`scoring`]: the score of a candidate on the fastest exact [`scoring::Path`]:
//!   automatic differentiation, a system's hand-written tangent (docs/DESIGN.md §9.5), or
//!   superposition for closed loops affine in the reference;
//! * [`planner`]: the gradient-free sampling planner (MPPI with covariance adaptation) and
//!   its observers;
//! * [`online`]: the planner as a controller, replanning in a receding horizon;
//! * [`eval`]: the true closed loop: Monte Carlo validation, certification on fresh draws,
//!   the harness that runs many true plants through the controller, statistics;
//! * [`record`]: MCAP logs for Foxglove, a plan sampled on the controller's clock with its
//!   tubes (CSV, JSON), and the summaries the examples write;
//! * [`dynamic`]: the front door, [`AnyProblem`];
//! * [`check`], [`error`]: checks of user-given numbers, and the one `Copy` error enum.
//!
//! The design note `docs/DESIGN.md` in the repository has the math (with the paper's
//! errata), the architecture and the fast paths' conditions; `README.md` shows how to write
//! your own system and task.
#![warn(missing_docs)]
#![allow(clippy::needless_range_loop)]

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

// Write a robot: a closed loop over a scalar, and its rollout.
pub use ad::{Dual, Real, Scalar};
pub use closed_loop::{ClosedLoop, Dims, Grid, Integrator, RefPoint, Trajectory, rollout};
// Pose a problem: uncertainty, references, task.
pub use problem::{Evaluation, Problem, ProblemBuilder};
pub use reference::{Boundary, CurveFamily, Reference, SplineBasis, SplineReference};
pub use task::{TaskTerm, Term};
pub use tube::{KernelNorm, TubeShape, Uncertainty};
// Plan, validate, record; the front door.
pub use dynamic::AnyProblem;
pub use error::{Error, Result};
pub use eval::montecarlo::MonteCarlo;
pub use planner::{Observer, PlanResult, Planner, PlannerConfig};
pub use record::Recorder;
