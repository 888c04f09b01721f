//! The shipped robots, one file each: a plant with its tracking controller, written once over
//! the scalar as a [`ClosedLoop`](crate::ClosedLoop), and the problem constructors posed on it.
//!
//! * [`point_mass`]: the paper's 3D point mass (Sec. IV-A);
//! * [`serial_arm`]: any serial arm of [`crate::rbd`] (a URDF, a DH table) under computed
//!   torque, with the uncertain parameters the user picks (link masses, payload, inertias,
//!   friction);
//! * [`ur`]: the UR arms' DH closed loop with the link masses uncertain (paper Sec. IV-B), the
//!   fast path of the paper's arm problems;
//! * [`spring_chain`]: a synthetic chain of masses for scaling studies.
//!
//! A new robot is one file here (its closed loop and a problem constructor); the paper's
//! settings and published solutions are in [`crate::paper`].

pub mod point_mass;
pub mod quadrotor;
pub mod serial_arm;
pub mod spring_chain;
pub mod ur;

pub use point_mass::PointMass;
pub use quadrotor::Quadrotor;
pub use serial_arm::ArmLoop;
pub use spring_chain::SpringChain;
pub use ur::UrArm;
