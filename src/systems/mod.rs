//! Closed-loop systems: plants with their tracking controllers, generic over the scalar.

pub mod mass;

pub use mass::PointMass;
