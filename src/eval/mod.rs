//! Evaluation of plans on the true, nonlinear closed loop: [`montecarlo`] validation of the
//! tubes by perturbed simulations, and [`certify`], the first-order tubes tightened until the
//! true closed loop keeps the limits on fresh draws.

pub mod certify;
pub mod montecarlo;
