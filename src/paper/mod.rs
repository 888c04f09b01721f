//! The paper's planning problems with its settings, and the authors' published solutions:
//! the 3D mass (Sec. IV-A, [`mass`]), the point-to-point arm problem on any arm (eq. 46,
//! [`arm`]) and on the UR arms ([`ur`], Sec. IV-B).

pub mod arm;
pub mod mass;
pub mod ur;

pub use ur::UrProblem;
