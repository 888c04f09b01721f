//! Rigid-body dynamics, Pinocchio style: a model is plain data, the algorithms are free
//! functions over `(model, data, parameters)` named after the algorithm, generic over the
//! scalar so that any parameter can be a dual variable.
//!
//! * the general serial model ([`Model`], re-exported from its file): revolute and prismatic
//!   joints about any axis, URDF placements, the ten inertial parameters of every body,
//!   armature and friction; [`rnea`], [`crba`], [`forward_dynamics`],
//!   [`joint_torque_regressor`], [`forward_kinematics`];
//! * [`dh`]: the standard-DH revolute chain ([`dh::SerialChain`]) with kernels specialised to
//!   DH twists, the UR arms' fast path (docs/results.md, "Why the DH chain and UrArm stay");
//! * [`urdf`]: URDF files read into a [`Model`].
//!
//! The closed loops on these models are in [`crate::robots`].

pub mod dh;
mod model;
pub mod urdf;

pub use model::*;
