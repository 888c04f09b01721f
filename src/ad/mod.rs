//! Automatic differentiation, forward mode: the [`Scalar`] a system is written over, the dual
//! number [`Dual<N>`] (value and `N` tangents, the sensitivity of paper eq. 3–5), its
//! [`LANES`]-wide SIMD form [`Lanes`] (four candidates in one rollout), and the hyper-dual
//! number [`HyperDual<N>`] (value, gradient and Hessian, for the second-order bound).

pub mod dual;
pub mod hyperdual;

pub use dual::{Dual, LANES, Lanes, Real, Scalar};
pub use hyperdual::HyperDual;
