//! Closed-loop systems: plants with their tracking controllers, generic over the scalar.

pub mod chain;
pub mod mass;
pub mod spring_chain;
pub mod ur;

pub use chain::{Link, SerialChain};
pub use mass::PointMass;
pub use ur::{UrArm, UrProblem};
