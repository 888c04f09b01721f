//! Evaluation of plans on the true, nonlinear closed loop: [`montecarlo`] validation of the
//! tubes by perturbed simulations, [`certify`], the first-order tubes tightened until the
//! true closed loop keeps the limits on fresh draws, the closed-loop [`harness`] that runs
//! true plants through the online controller ([`crate::online::Mpc`]) as a robot would, and
//! the [`stats`] of its runs.

pub mod certify;
pub mod harness;
pub mod montecarlo;
pub mod stats;
