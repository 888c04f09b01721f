//! Rigid-body dynamics of any serial arm, generic over the scalar ([`Real`]): revolute and
//! prismatic joints about any axis, general joint placements (a URDF's `origin`s), all ten inertial
//! parameters of every body, joint armature and friction.
//!
//! The model is plain data (Pinocchio style): a [`Model`] is a list of [`Joint`]s with the
//! [`Inertia`] of the body each one moves, and the algorithms are free functions over
//! `(model, data, parameters)` named after the algorithm ([`rnea`], [`crba`],
//! [`forward_dynamics`], [`joint_torque_regressor`], [`forward_kinematics`]), with a [`Data`]
//! workspace of fixed-size arrays (no allocation). The dynamic parameters are passed to every
//! algorithm as scalars ([`Parameters`]), so any of them can be a dual variable: that is how
//! the sensitivity to a payload, an inertia or a friction coefficient is obtained exactly. The
//! closed loop on this model, with the uncertain parameters chosen by the user, is
//! [`crate::robots::serial_arm::ArmLoop`]; models are read from URDF files by [`super::urdf`].
//!
//! # Conventions (those of URDF and Pinocchio)
//!
//! * Link `i` is moved by joint `i`. Its frame is the joint frame: the parent link's frame,
//!   then the joint's fixed placement `X_i = (E_i, t_i)` (URDF `origin`: `xyz`, then
//!   `rpy` = `Rz(yaw)·Ry(pitch)·Rx(roll)`), then the joint motion about (revolute) or along
//!   (prismatic) the unit axis `a_i` given in the joint frame:
//!   `R_i = E_i·Rot(a_i, q_i)`, `p_i = t_i` (revolute) or `R_i = E_i`, `p_i = t_i + E_i a_i q_i`
//!   (prismatic); `x_parent = R_i x_child + p_i`.
//! * Body `i`'s dynamic parameters in link frame `i`, about its origin, in Pinocchio's order
//!   (`Inertia::toDynamicParameters`): `π_i = [m, h_x, h_y, h_z, I_xx, I_xy, I_yy, I_xz, I_yz,
//!   I_zz]`, with `h = m c` the first moment and `I = I_c + m(|c|²1 − c cᵀ)` the rotational
//!   inertia about the origin. The dynamics are linear in `π`.
//! * Joint armature `J_a` (reflected rotor inertia), viscous friction `b` and smoothed Coulomb
//!   friction `f_c`: `τ_i = τ_rigid,i + J_a,i q̈_i + b_i q̇_i + f_c,i tanh(q̇_i / v_s)`, with the
//!   model's smoothing velocity `v_s`.
//! * Gravity `g₀` in the root frame, `(0, 0, −9.81)` m/s² by default.
//!
//! # Algorithms
//!
//! * [`rnea`], recursive Newton–Euler in link frames. Forward (`ω₀ = ω̇₀ = 0`, `a₀ = −g₀`,
//!   `a` the acceleration of the frame origin): with `ā = a_{i−1} + ω̇_{i−1} × p_i +
//!   ω_{i−1} × (ω_{i−1} × p_i)`, revolute: `ω_i = R_iᵀω_{i−1} + a_i q̇_i`,
//!   `ω̇_i = R_iᵀω̇_{i−1} + a_i q̈_i + (R_iᵀω_{i−1}) × a_i q̇_i`, `a_i = R_iᵀā`; prismatic:
//!   `ω_i = R_iᵀω_{i−1}`, `ω̇_i = R_iᵀω̇_{i−1}`, `a_i = R_iᵀā + 2ω_i × a_i q̇_i + a_i q̈_i`. Body
//!   wrench about the origin: `f_i = m a_i + ω̇_i × h + ω_i × (ω_i × h)`,
//!   `n_i = I ω̇_i + ω_i × I ω_i + h × a_i`. Backward: `f_i ← f_i + R_{i+1} f_{i+1}`,
//!   `n_i ← n_i + R_{i+1} n_{i+1} + p_{i+1} × R_{i+1} f_{i+1}`; `τ_i = a_i·n_i` (revolute) or
//!   `a_i·f_i` (prismatic).
//! * [`crba`], composite rigid bodies: the composite `(m, h, I)` of bodies `i…n` in frame `i`
//!   (a child's carried over by `h' = R h + m p`, `I' = R I Rᵀ + (2 (R h)·p + m|p|²)1 −
//!   (R h)pᵀ − p(R h)ᵀ − m p pᵀ`); joint `i`'s unit motion gives the wrench `(n, f) = (I a_i,
//!   a_i × h)` (revolute) or `(h × a_i, m a_i)` (prismatic), carried towards the base
//!   (`f ← R_j f`, `n ← R_j n + p_j × f`) and projected on each joint axis: `M_ji`. Armature
//!   on the diagonal.
//! * [`forward_dynamics`]: `q̈ = M⁻¹(τ − rnea(q, q̇, 0))` by `LDLᵀ`.
//! * [`joint_torque_regressor`]: `Y(q, q̇, q̈)` with `τ_rigid = Σ_k Y_k π_k` (Pinocchio's
//!   `computeJointTorqueRegressor`).
//!
//! Fixed rotations `E_i` that are signed permutations to within `1e-12` (every rotation of
//! the UR and Panda files: `rpy` multiples of π/2) are applied as exact permutations, and axes
//! along a coordinate axis as plane rotations; anything else takes the general formulas.

use super::dh::{Frame, ldlt_factor_n, ldlt_substitute_n};
use crate::ad::dual::Real;
use crate::error::{Error, Result, check_finite};

/// Standard gravity in the root frame, `(0, 0, −9.81)` m/s².
pub const GRAVITY: [f64; 3] = [0.0, 0.0, -9.81];

/// Default smoothing velocity `v_s` of the Coulomb friction `f_c tanh(q̇ / v_s)` (rad/s or m/s).
pub const COULOMB_VELOCITY: f64 = 0.01;

/// The most joints of a chain that the closed loop ([`crate::robots::serial_arm::ArmLoop`]) and the
/// run-time entry points take: the capacity of their fixed-size [`Data`] workspaces. Seven
/// covers the UR arms and the Franka Panda; a longer chain is refused with a typed error.
pub const MAX_DOF: usize = 7;

/// A 3×3 matrix, row-major.
pub type Mat3 = [[f64; 3]; 3];

/// A rigid placement: `x_parent = rotation · x_child + translation`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Placement {
    /// Rotation matrix, row-major.
    pub rotation: Mat3,
    /// Origin of the child frame in the parent frame.
    pub translation: [f64; 3],
}

impl Placement {
    /// The identity.
    pub const IDENTITY: Placement = Placement {
        rotation: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        translation: [0.0; 3],
    };

    /// A URDF `origin`: translation `xyz`, rotation `Rz(yaw)·Ry(pitch)·Rx(roll)` of
    /// `rpy = (roll, pitch, yaw)`.
    pub fn from_xyz_rpy(xyz: [f64; 3], rpy: [f64; 3]) -> Self {
        let (sr, cr) = rpy[0].sin_cos();
        let (sp, cp) = rpy[1].sin_cos();
        let (sy, cy) = rpy[2].sin_cos();
        Self {
            rotation: [
                [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                [-sp, cp * sr, cp * cr],
            ],
            translation: xyz,
        }
    }

    /// `self ∘ child`: the placement of `child`'s frame in `self`'s parent frame.
    pub fn then(&self, child: &Placement) -> Placement {
        Placement {
            rotation: mat_mul(&self.rotation, &child.rotation),
            translation: self.act(child.translation),
        }
    }

    /// A point of the child frame in the parent frame, `R x + t`.
    pub fn act(&self, x: [f64; 3]) -> [f64; 3] {
        add(mat_v(&self.rotation, x), self.translation)
    }
}

/// The kind of a moving joint (fixed joints are folded into their parent body when a model is
/// built).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JointKind {
    /// Rotation about the axis (URDF `revolute` and `continuous`); `q` in rad.
    Revolute,
    /// Translation along the axis; `q` in m.
    Prismatic,
}

/// Joint limits (infinite where the description has none).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointLimits {
    /// Lowest position (rad or m).
    pub lower: f64,
    /// Highest position.
    pub upper: f64,
    /// Largest speed `|q̇|` (rad/s or m/s).
    pub velocity: f64,
    /// Largest effort `|τ|` (Nm or N).
    pub effort: f64,
}

impl Default for JointLimits {
    fn default() -> Self {
        Self {
            lower: f64::NEG_INFINITY,
            upper: f64::INFINITY,
            velocity: f64::INFINITY,
            effort: f64::INFINITY,
        }
    }
}

/// One moving joint of the chain.
#[derive(Debug, Clone, PartialEq)]
pub struct Joint {
    /// Name (from the description).
    pub name: String,
    /// Revolute or prismatic.
    pub kind: JointKind,
    /// Placement of the joint frame in the parent link's frame (URDF `origin`).
    pub placement: Placement,
    /// Unit axis in the joint frame.
    pub axis: [f64; 3],
    /// Position, velocity and effort limits.
    pub limits: JointLimits,
    /// Viscous friction `b` (Nm s/rad; URDF `dynamics damping`).
    pub damping: f64,
    /// Coulomb friction `f_c` (Nm; URDF `dynamics friction`).
    pub friction: f64,
    /// Armature `J_a`: reflected rotor inertia (kg m²), 0 unless set.
    pub armature: f64,
}

/// Inertial parameters of a rigid body in some frame: mass, centre of mass and the inertia
/// tensor about the centre of mass in that frame's axes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inertia {
    /// Mass (kg).
    pub mass: f64,
    /// Centre of mass (m).
    pub com: [f64; 3],
    /// Inertia about the centre of mass, `[Ixx, Ixy, Ixz, Iyy, Iyz, Izz]` (kg m²).
    pub inertia: [f64; 6],
}

impl Inertia {
    /// No body at all (the identity of [`Inertia::add`]).
    pub const ZERO: Inertia = Inertia {
        mass: 0.0,
        com: [0.0; 3],
        inertia: [0.0; 6],
    };

    /// A point mass at `com`.
    pub fn point(mass: f64, com: [f64; 3]) -> Self {
        Self {
            mass,
            com,
            inertia: [0.0; 6],
        }
    }

    /// A solid cylinder of `radius` and `height` with its axis along `z`, centred at `com`:
    /// `I_xx = I_yy = m(3r² + h²)/12`, `I_zz = m r²/2`.
    pub fn solid_cylinder(mass: f64, com: [f64; 3], radius: f64, height: f64) -> Self {
        let t = mass * (3.0 * radius * radius + height * height) / 12.0;
        Self {
            mass,
            com,
            inertia: [t, 0.0, 0.0, t, 0.0, mass * radius * radius / 2.0],
        }
    }

    /// A solid box of edge lengths `size` centred at `com`: `I_xx = m(y² + z²)/12`, …
    pub fn solid_box(mass: f64, com: [f64; 3], size: [f64; 3]) -> Self {
        let [x, y, z] = size.map(|v| v * v);
        let k = mass / 12.0;
        Self {
            mass,
            com,
            inertia: [k * (y + z), 0.0, 0.0, k * (x + z), 0.0, k * (x + y)],
        }
    }

    /// A solid sphere of `radius` centred at `com`: `I = 2 m r²/5`.
    pub fn solid_sphere(mass: f64, com: [f64; 3], radius: f64) -> Self {
        let i = 0.4 * mass * radius * radius;
        Self {
            mass,
            com,
            inertia: [i, 0.0, 0.0, i, 0.0, i],
        }
    }

    /// The inertia about the centre of mass as a symmetric matrix.
    pub fn inertia_matrix(&self) -> Mat3 {
        let [xx, xy, xz, yy, yz, zz] = self.inertia;
        [[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]]
    }

    /// The ten dynamic parameters about the frame origin in Pinocchio's order,
    /// `[m, m c_x, m c_y, m c_z, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz]`, with
    /// `I = I_c + m(|c|²1 − c cᵀ)`.
    pub fn dynamic_parameters(&self) -> [f64; 10] {
        let m = self.mass;
        let c = self.com;
        let [xx, xy, xz, yy, yz, zz] = self.inertia;
        let c2 = dot(c, c);
        [
            m,
            m * c[0],
            m * c[1],
            m * c[2],
            xx + m * (c2 - c[0] * c[0]),
            xy - m * c[0] * c[1],
            yy + m * (c2 - c[1] * c[1]),
            xz - m * c[0] * c[2],
            yz - m * c[1] * c[2],
            zz + m * (c2 - c[2] * c[2]),
        ]
    }

    /// The inverse of [`dynamic_parameters`](Self::dynamic_parameters) (the centre of mass is
    /// the origin when the mass is zero).
    pub fn from_dynamic_parameters(pi: &[f64; 10]) -> Self {
        let m = pi[0];
        let c = if m != 0.0 {
            [pi[1] / m, pi[2] / m, pi[3] / m]
        } else {
            [0.0; 3]
        };
        let c2 = dot(c, c);
        Self {
            mass: m,
            com: c,
            inertia: [
                pi[4] - m * (c2 - c[0] * c[0]),
                pi[5] + m * c[0] * c[1],
                pi[7] + m * c[0] * c[2],
                pi[6] - m * (c2 - c[1] * c[1]),
                pi[8] + m * c[1] * c[2],
                pi[9] - m * (c2 - c[2] * c[2]),
            ],
        }
    }

    /// The same body seen from the parent frame of `x`: `c' = R c + t`, `I_c' = R I_c Rᵀ`.
    pub fn transformed(&self, x: &Placement) -> Self {
        let r = &x.rotation;
        let ri = mat_mul(r, &self.inertia_matrix());
        let mut out = [[0.0; 3]; 3];
        for a in 0..3 {
            for b in 0..3 {
                out[a][b] = ri[a][0] * r[b][0] + ri[a][1] * r[b][1] + ri[a][2] * r[b][2];
            }
        }
        Self {
            mass: self.mass,
            com: x.act(self.com),
            inertia: [
                out[0][0], out[0][1], out[0][2], out[1][1], out[1][2], out[2][2],
            ],
        }
    }

    /// Two bodies rigidly joined (both in the same frame).
    pub fn add(&self, other: &Inertia) -> Self {
        let (a, b) = (self.dynamic_parameters(), other.dynamic_parameters());
        Self::from_dynamic_parameters(&std::array::from_fn(|i| a[i] + b[i]))
    }

    /// Whether the body is physically consistent: positive finite mass and an inertia about
    /// the centre of mass that is positive definite and meets the triangle inequalities of its
    /// principal moments (`I₁ + I₂ ≥ I₃` for every ordering), to within `tol` (relative).
    pub fn is_physical(&self, tol: f64) -> bool {
        let finite = self.com.iter().chain(&self.inertia).all(|v| v.is_finite());
        if !(finite && self.mass.is_finite() && self.mass > 0.0) {
            return false;
        }
        let (vals, _) = crate::linalg::symmetric_eigen(self.inertia_matrix());
        let scale = vals.iter().fold(0.0f64, |a, v| a.max(v.abs())).max(1e-300);
        let t = tol * scale;
        vals.iter().all(|&v| v > -t)
            && vals[0] + vals[1] >= vals[2] - t
            && vals[0] + vals[2] >= vals[1] - t
            && vals[1] + vals[2] >= vals[0] - t
    }
}

/// Whether dynamic parameters `π` (module order) describe a physically realisable body:
/// its pseudo-inertia `J = [[½ tr(I) 1 − I, h], [hᵀ, m]]` is positive semidefinite (to within
/// `tol` relative to its largest eigenvalue). This is equivalent to a non-negative mass, an
/// inertia about the centre of mass that is positive semidefinite and meets the triangle
/// inequalities (Wensing, Kim, Slotine, "Linear matrix inequalities for physically
/// consistent inertial parameter identification", IEEE RA-L 2018), and the set is convex in
/// `π`.
pub fn is_physically_consistent(pi: &[f64; 10], tol: f64) -> bool {
    if !pi.iter().all(|v| v.is_finite()) {
        return false;
    }
    let (xx, xy, yy, xz, yz, zz) = (pi[4], pi[5], pi[6], pi[7], pi[8], pi[9]);
    let half = 0.5 * (xx + yy + zz);
    let j = [
        [half - xx, -xy, -xz, pi[1]],
        [-xy, half - yy, -yz, pi[2]],
        [-xz, -yz, half - zz, pi[3]],
        [pi[1], pi[2], pi[3], pi[0]],
    ];
    let (vals, _) = crate::linalg::symmetric_eigen(j);
    let scale = vals.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    vals.iter().all(|&v| v >= -tol * scale)
}

/// The dynamic parameters of every joint of a chain of `N` joints, as scalars `S` (so that any
/// of them can be a dual variable).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Parameters<S, const N: usize> {
    /// Body `i`'s ten dynamic parameters in link frame `i` (see the module docs for the order).
    pub bodies: [[S; 10]; N],
    /// Armature `J_a,i` (kg m²).
    pub armature: [S; N],
    /// Viscous friction `b_i`.
    pub viscous: [S; N],
    /// Coulomb friction `f_c,i`.
    pub coulomb: [S; N],
}

impl<const N: usize> Parameters<f64, N> {
    /// The same values as scalars `S`.
    pub fn cast<S: Real>(&self) -> Parameters<S, N> {
        Parameters {
            bodies: self.bodies.map(|b| b.map(S::cst)),
            armature: self.armature.map(S::cst),
            viscous: self.viscous.map(S::cst),
            coulomb: self.coulomb.map(S::cst),
        }
    }
}

/// A serial chain from a root link to a tip frame (the model: plain data).
#[derive(Debug, Clone, PartialEq)]
pub struct Model {
    name: String,
    root: String,
    tip: String,
    links: Vec<String>,
    joints: Vec<Joint>,
    bodies: Vec<Inertia>,
    tip_placement: Placement,
    /// Gravity in the root frame (m/s²).
    pub gravity: [f64; 3],
    /// Smoothing velocity `v_s` of the Coulomb friction (see the module docs).
    pub coulomb_velocity: f64,
    geometry: Vec<Geometry>,
}

impl Model {
    /// A chain of `joints` (from the root), joint `i` moving link `links[i]` whose body is
    /// `bodies[i]` (in link frame `i`), and the tip frame at `tip_placement` in the last link's
    /// frame. Gravity [`GRAVITY`], Coulomb smoothing [`COULOMB_VELOCITY`].
    ///
    /// Errors: sizes that disagree ([`Error::DimensionMismatch`]), no joint ([`Error::Zero`]),
    /// a non-finite number ([`Error::NonFinite`]), an axis that is not a unit vector or a
    /// rotation that is not orthonormal (to 1e-9), a negative mass, armature or friction
    /// ([`Error::OutOfRange`]), a joint whose subtree has no mass at all (M singular).
    pub fn new(
        name: impl Into<String>,
        root: impl Into<String>,
        tip: impl Into<String>,
        links: Vec<String>,
        joints: Vec<Joint>,
        bodies: Vec<Inertia>,
        tip_placement: Placement,
    ) -> Result<Self> {
        let n = joints.len();
        if n == 0 {
            return Err(Error::Zero {
                what: "moving joints between the root and the tip",
            });
        }
        crate::error::check_len("bodies of the chain", n, bodies.len())?;
        crate::error::check_len("links of the chain", n, links.len())?;
        check_placement(&tip_placement)?;
        let mut geometry = Vec::with_capacity(n);
        for j in &joints {
            check_placement(&j.placement)?;
            check_finite("joint axis", &j.axis)?;
            let norm = dot(j.axis, j.axis).sqrt();
            if (norm - 1.0).abs() > 1e-9 {
                return Err(Error::OutOfRange {
                    what: "length of a joint axis (must be 1)",
                    value: norm,
                });
            }
            for (what, v) in [
                ("joint damping (must be >= 0)", j.damping),
                ("joint friction (must be >= 0)", j.friction),
                ("joint armature (must be >= 0)", j.armature),
            ] {
                if !(v.is_finite() && v >= 0.0) {
                    return Err(Error::OutOfRange { what, value: v });
                }
            }
            let l = &j.limits;
            if l.lower.is_nan() || l.upper.is_nan() || l.lower > l.upper {
                return Err(Error::OutOfRange {
                    what: "joint position limits (lower must not exceed upper)",
                    value: l.lower,
                });
            }
            for (what, v) in [
                ("joint velocity limit (must be positive)", l.velocity),
                ("joint effort limit (must be positive)", l.effort),
            ] {
                if v.is_nan() || v <= 0.0 {
                    return Err(Error::OutOfRange { what, value: v });
                }
            }
            geometry.push(Geometry::of(j));
        }
        for b in &bodies {
            check_finite("body centre of mass", &b.com)?;
            check_finite("body inertia", &b.inertia)?;
            if !(b.mass.is_finite() && b.mass >= 0.0) {
                return Err(Error::OutOfRange {
                    what: "body mass (must be >= 0 and finite)",
                    value: b.mass,
                });
            }
        }
        // the last joint moves nothing when every body from it outwards is massless
        let mut subtree = 0.0;
        for (i, b) in bodies.iter().enumerate().rev() {
            subtree += b.mass + b.inertia.iter().map(|v| v.abs()).sum::<f64>();
            if subtree == 0.0 && joints[i].armature == 0.0 {
                return Err(Error::OutOfRange {
                    what: "inertia moved by a joint (the bodies beyond it are massless)",
                    value: i as f64,
                });
            }
        }
        Ok(Self {
            name: name.into(),
            root: root.into(),
            tip: tip.into(),
            links,
            joints,
            bodies,
            tip_placement,
            gravity: GRAVITY,
            coulomb_velocity: COULOMB_VELOCITY,
            geometry,
        })
    }

    /// The chain of a standard-DH [`SerialChain`](super::dh::SerialChain) (revolute
    /// joints about `z`): link frame `i` is DH frame `i−1` turned by `q_i`, so joint `i`'s
    /// placement is the fixed part `Tz(d)Tx(a)Rx(α)` of DH row `i−1`, body `i` is link `i`'s
    /// inertia carried by that of row `i`, and the tip is DH frame `N` (the flange). Same
    /// dynamics as the DH algorithms of [`super::dh`]; names `joint_1…`, `link_1…`.
    pub fn from_dh(chain: &super::dh::SerialChain) -> Result<Self> {
        let fixed =
            |l: &super::dh::Link| Placement::from_xyz_rpy([l.a, 0.0, l.d], [l.alpha, 0.0, 0.0]);
        let n = chain.links.len();
        let mut joints = Vec::with_capacity(n);
        let mut bodies = Vec::with_capacity(n);
        for (i, l) in chain.links.iter().enumerate() {
            let placement = if i == 0 {
                Placement::IDENTITY
            } else {
                fixed(&chain.links[i - 1])
            };
            joints.push(Joint {
                name: format!("joint_{}", i + 1),
                kind: JointKind::Revolute,
                placement,
                axis: [0.0, 0.0, 1.0],
                limits: JointLimits::default(),
                damping: 0.0,
                friction: 0.0,
                armature: 0.0,
            });
            let body = Inertia {
                mass: l.mass,
                com: l.com,
                inertia: l.inertia,
            };
            bodies.push(body.transformed(&fixed(l)));
        }
        let tip = chain.links.last().map(fixed).unwrap_or(Placement::IDENTITY);
        let mut model = Self::new(
            "dh",
            "base",
            "flange",
            (1..=n).map(|i| format!("link_{i}")).collect(),
            joints,
            bodies,
            tip,
        )?;
        model.gravity = chain.gravity;
        Ok(model)
    }

    /// The robot's name.
    pub fn name(&self) -> &str {
        &self.name
    }
    /// The root link.
    pub fn root(&self) -> &str {
        &self.root
    }
    /// The tip link (or frame).
    pub fn tip(&self) -> &str {
        &self.tip
    }
    /// Number of moving joints.
    pub fn dof(&self) -> usize {
        self.joints.len()
    }
    /// The moving joints, from the root.
    pub fn joints(&self) -> &[Joint] {
        &self.joints
    }
    /// The link moved by each joint.
    pub fn links(&self) -> &[String] {
        &self.links
    }
    /// Body `i` in link frame `i` (fixed descendants folded in).
    pub fn bodies(&self) -> &[Inertia] {
        &self.bodies
    }
    /// The tip frame in the last link's frame.
    pub fn tip_placement(&self) -> &Placement {
        &self.tip_placement
    }

    /// `self` through [`Model::new`]'s checks again, its gravity and Coulomb velocity kept:
    /// the end of every `with_*` edit.
    fn rechecked(self) -> Result<Self> {
        let (gravity, coulomb_velocity) = (self.gravity, self.coulomb_velocity);
        Self::new(
            self.name,
            self.root,
            self.tip,
            self.links,
            self.joints,
            self.bodies,
            self.tip_placement,
        )
        .map(|m| Self {
            gravity,
            coulomb_velocity,
            ..m
        })
    }

    /// The same chain with body `i` replaced.
    ///
    /// Errors: `i` out of range, a non-finite number or a negative mass.
    pub fn with_body(mut self, i: usize, body: Inertia) -> Result<Self> {
        if i >= self.bodies.len() {
            return Err(Error::OutOfRange {
                what: "body index",
                value: i as f64,
            });
        }
        self.bodies[i] = body;
        self.rechecked()
    }

    /// The same chain with the given armature on every joint.
    pub fn with_armature(mut self, armature: &[f64]) -> Result<Self> {
        crate::error::check_len("armature values", self.joints.len(), armature.len())?;
        for (j, &a) in self.joints.iter_mut().zip(armature) {
            j.armature = a;
        }
        self.rechecked()
    }

    /// The same chain with the given viscous (`b`) and Coulomb (`f_c`) friction per joint.
    pub fn with_friction(mut self, viscous: &[f64], coulomb: &[f64]) -> Result<Self> {
        crate::error::check_len("viscous friction values", self.joints.len(), viscous.len())?;
        crate::error::check_len("Coulomb friction values", self.joints.len(), coulomb.len())?;
        for ((j, &b), &f) in self.joints.iter_mut().zip(viscous).zip(coulomb) {
            j.damping = b;
            j.friction = f;
        }
        self.rechecked()
    }

    /// The model's own parameters (bodies, armature, damping, friction) in arrays of capacity
    /// `N ≥` [`dof`](Self::dof) (the entries past the chain's joints are zero).
    ///
    /// Errors: [`Error::OutOfRange`] when the chain has more than `N` joints.
    pub fn parameters<const N: usize>(&self) -> Result<Parameters<f64, N>> {
        self.check_capacity(N)?;
        let joint = |i: usize| self.joints.get(i);
        Ok(Parameters {
            bodies: std::array::from_fn(|i| {
                self.bodies
                    .get(i)
                    .map_or([0.0; 10], Inertia::dynamic_parameters)
            }),
            armature: std::array::from_fn(|i| joint(i).map_or(0.0, |j| j.armature)),
            viscous: std::array::from_fn(|i| joint(i).map_or(0.0, |j| j.damping)),
            coulomb: std::array::from_fn(|i| joint(i).map_or(0.0, |j| j.friction)),
        })
    }

    /// Checks that the chain has exactly `n` joints.
    pub fn check_dof(&self, n: usize) -> Result<()> {
        crate::error::check_len("moving joints of the chain", n, self.joints.len())?;
        self.check_capacity(n)
    }

    /// Checks that the chain fits the algorithms over [`Data<S, N>`](Data) with `N = capacity`:
    /// at most `capacity` joints (the algorithms run over the first [`dof`](Self::dof) entries
    /// of their fixed-size arrays, and panic on a chain longer than them), finite gravity and a
    /// positive Coulomb smoothing velocity.
    ///
    /// Errors: [`Error::OutOfRange`] naming what is wrong.
    pub fn check_capacity(&self, capacity: usize) -> Result<()> {
        if self.joints.len() > capacity {
            return Err(Error::OutOfRange {
                what: "moving joints of the chain (more than the workspace holds)",
                value: self.joints.len() as f64,
            });
        }
        check_finite("gravity", &self.gravity)?;
        if !(self.coulomb_velocity.is_finite() && self.coulomb_velocity > 0.0) {
            return Err(Error::OutOfRange {
                what: "Coulomb smoothing velocity (must be positive)",
                value: self.coulomb_velocity,
            });
        }
        Ok(())
    }

    /// Effort limits per joint (infinite where the description has none).
    pub fn effort_limits(&self) -> Vec<f64> {
        self.joints.iter().map(|j| j.limits.effort).collect()
    }
}

fn check_placement(x: &Placement) -> Result<()> {
    check_finite("placement translation", &x.translation)?;
    for r in &x.rotation {
        check_finite("placement rotation", r)?;
    }
    let r = &x.rotation;
    let mut worst = 0.0f64;
    for a in 0..3 {
        for b in 0..3 {
            let d = r[0][a] * r[0][b] + r[1][a] * r[1][b] + r[2][a] * r[2][b];
            worst = worst.max((d - if a == b { 1.0 } else { 0.0 }).abs());
        }
    }
    if worst > 1e-9 {
        return Err(Error::OutOfRange {
            what: "orthonormality error of a placement rotation",
            value: worst,
        });
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Per-joint geometry, prepared once.

/// A fixed rotation: an exact signed permutation, or a general matrix.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Rot3 {
    /// The identity.
    Identity,
    /// `Rx(π/2)`: `(x, y, z) ↦ (x, −z, y)`.
    XPlus,
    /// `Rx(−π/2)`: `(x, y, z) ↦ (x, z, −y)`.
    XMinus,
    /// `(E v)_r = sign_r v_{idx_r}`.
    Perm {
        idx: [usize; 3],
        neg: [bool; 3],
    },
    General(Mat3),
}

impl Rot3 {
    fn of(r: &Mat3) -> Self {
        let mut idx = [0; 3];
        let mut neg = [false; 3];
        for row in 0..3 {
            let mut found = None;
            for (col, &v) in r[row].iter().enumerate() {
                if (v.abs() - 1.0).abs() <= 1e-12 {
                    found = Some((col, v < 0.0));
                } else if v.abs() > 1e-12 {
                    return Rot3::General(*r);
                }
            }
            match found {
                Some((c, n)) => {
                    idx[row] = c;
                    neg[row] = n;
                }
                None => return Rot3::General(*r),
            }
        }
        match (idx, neg) {
            ([0, 1, 2], [false, false, false]) => Rot3::Identity,
            ([0, 2, 1], [false, true, false]) => Rot3::XPlus,
            ([0, 2, 1], [false, false, true]) => Rot3::XMinus,
            _ => Rot3::Perm { idx, neg },
        }
    }
    #[inline(always)]
    fn apply<S: Real>(&self, v: [S; 3]) -> [S; 3] {
        match self {
            Rot3::Identity => v,
            Rot3::XPlus => [v[0], -v[2], v[1]],
            Rot3::XMinus => [v[0], v[2], -v[1]],
            Rot3::Perm { idx, neg } => {
                let mut out = [v[idx[0]], v[idx[1]], v[idx[2]]];
                for r in 0..3 {
                    if neg[r] {
                        out[r] = -out[r];
                    }
                }
                out
            }
            Rot3::General(m) => mat_cv(m, v),
        }
    }
    #[inline(always)]
    fn apply_t<S: Real>(&self, v: [S; 3]) -> [S; 3] {
        match self {
            Rot3::Identity => v,
            Rot3::XPlus => [v[0], v[2], -v[1]],
            Rot3::XMinus => [v[0], -v[2], v[1]],
            Rot3::Perm { idx, neg } => {
                let mut out = [S::zero(); 3];
                for r in 0..3 {
                    out[idx[r]] = if neg[r] { -v[r] } else { v[r] };
                }
                out
            }
            Rot3::General(m) => mat_t_cv(m, v),
        }
    }
}

/// The joint axis: a coordinate axis (with its sign) or a general unit vector.
#[derive(Debug, Clone, Copy, PartialEq)]
enum AxisKind {
    /// Coordinate axis `k`, negative when `neg`.
    Coord {
        k: usize,
        neg: bool,
    },
    General([f64; 3]),
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Geometry {
    prismatic: bool,
    rot: Rot3,
    /// `E_i` itself (for the prismatic offset).
    e: Mat3,
    t: [f64; 3],
    axis: [f64; 3],
    kind: AxisKind,
}

impl Geometry {
    fn of(j: &Joint) -> Self {
        let a = j.axis;
        let mut kind = AxisKind::General(a);
        for k in 0..3 {
            let others = (0..3).filter(|&o| o != k).all(|o| a[o] == 0.0);
            if others && a[k].abs() == 1.0 {
                kind = AxisKind::Coord { k, neg: a[k] < 0.0 };
            }
        }
        Self {
            prismatic: j.kind == JointKind::Prismatic,
            rot: Rot3::of(&j.placement.rotation),
            e: j.placement.rotation,
            t: j.placement.translation,
            axis: a,
            kind,
        }
    }

    /// `(sin q, cos q)` of a revolute joint (with the axis sign folded in); `(0, 1)` for a
    /// prismatic one.
    #[inline(always)]
    fn sincos<S: Real>(&self, q: S) -> (S, S) {
        if self.prismatic {
            return (S::zero(), S::one());
        }
        let (s, c) = q.sin_cos();
        match self.kind {
            AxisKind::Coord { neg: true, .. } => (-s, c),
            _ => (s, c),
        }
    }

    /// `Rot(a, q) v`.
    #[inline(always)]
    fn motion<S: Real>(&self, (s, c): (S, S), v: [S; 3]) -> [S; 3] {
        if self.prismatic {
            return v;
        }
        match self.kind {
            AxisKind::Coord { k: 0, .. } => [v[0], c * v[1] - s * v[2], s * v[1] + c * v[2]],
            AxisKind::Coord { k: 1, .. } => [s * v[2] + c * v[0], v[1], c * v[2] - s * v[0]],
            AxisKind::Coord { .. } => [c * v[0] - s * v[1], s * v[0] + c * v[1], v[2]],
            AxisKind::General(a) => {
                // Rodrigues: c v + s (a × v) + (1 − c)(a·v) a
                let axv = cross_cv(a, v);
                let k = (S::one() - c) * dot_cv(a, v);
                std::array::from_fn(|r| c * v[r] + s * axv[r] + k * a[r])
            }
        }
    }

    /// `Rot(a, q)ᵀ v`.
    #[inline(always)]
    fn motion_t<S: Real>(&self, (s, c): (S, S), v: [S; 3]) -> [S; 3] {
        self.motion((-s, c), v)
    }

    /// `R_i v` (child to parent).
    #[inline(always)]
    fn up<S: Real>(&self, sc: (S, S), v: [S; 3]) -> [S; 3] {
        self.rot.apply(self.motion(sc, v))
    }

    /// `R_iᵀ v` (parent to child).
    #[inline(always)]
    fn down<S: Real>(&self, sc: (S, S), v: [S; 3]) -> [S; 3] {
        self.motion_t(sc, self.rot.apply_t(v))
    }

    /// `a · v` with the joint axis.
    #[inline(always)]
    fn axis_dot<S: Real>(&self, v: [S; 3]) -> S {
        match self.kind {
            AxisKind::Coord { k, neg } => {
                if neg {
                    -v[k]
                } else {
                    v[k]
                }
            }
            AxisKind::General(a) => dot_cv(a, v),
        }
    }

    /// `v + a s`.
    #[inline(always)]
    fn add_axis<S: Real>(&self, v: [S; 3], s: S) -> [S; 3] {
        match self.kind {
            AxisKind::Coord { k, neg } => {
                let s = if neg { -s } else { s };
                match k {
                    0 => [v[0] + s, v[1], v[2]],
                    1 => [v[0], v[1] + s, v[2]],
                    _ => [v[0], v[1], v[2] + s],
                }
            }
            AxisKind::General(a) => [v[0] + s * a[0], v[1] + s * a[1], v[2] + s * a[2]],
        }
    }

    /// `v × a s`.
    #[inline(always)]
    fn cross_axis<S: Real>(&self, v: [S; 3], s: S) -> [S; 3] {
        match self.kind {
            AxisKind::Coord { k, neg } => {
                let s = if neg { -s } else { s };
                let z = S::zero();
                match k {
                    0 => [z, v[2] * s, -(v[1] * s)],
                    1 => [-(v[2] * s), z, v[0] * s],
                    _ => [v[1] * s, -(v[0] * s), z],
                }
            }
            AxisKind::General(a) => cross(v, [s * a[0], s * a[1], s * a[2]]),
        }
    }

    /// `a s`.
    #[inline(always)]
    fn axis_times<S: Real>(&self, s: S) -> [S; 3] {
        match self.kind {
            AxisKind::Coord { k, neg } => {
                let mut out = [S::zero(); 3];
                out[k] = if neg { -s } else { s };
                out
            }
            AxisKind::General(a) => [s * a[0], s * a[1], s * a[2]],
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Data.

/// Workspace and results of the algorithms for a chain of at most `N` joints on scalar `S`.
///
/// Fixed-size arrays only: it lives on the stack and the algorithms never allocate. `N` is a
/// capacity: the algorithms use the first [`Model::dof`] entries of every array (the joint
/// count is a run-time value, so one build serves every arm of up to `N` joints; the closed
/// loop uses [`MAX_DOF`]), and the entries past them stay zero.
#[derive(Debug, Clone, Copy)]
pub struct Data<S, const N: usize> {
    sincos: [(S, S); N],
    /// Origin of link `i` relative to its parent's, in the parent frame (`p_i`).
    offset: [[S; 3]; N],
    omega: [[S; 3]; N],
    domega: [[S; 3]; N],
    acc: [[S; 3]; N],
    /// Body wrench about the link origin, moment and force (link frame).
    moment: [[S; 3]; N],
    force: [[S; 3]; N],
    /// Joint torques of the last [`rnea`] call.
    pub tau: [S; N],
    /// Joint-space inertia matrix of the last [`crba`] (or [`forward_dynamics`]) call.
    pub mass_matrix: [[S; N]; N],
    /// Joint accelerations of the last [`forward_dynamics`] call.
    pub ddq: [S; N],
}

impl<S: Real, const N: usize> Data<S, N> {
    /// A zeroed workspace.
    pub fn new() -> Self {
        let z = S::zero();
        Self {
            sincos: [(z, z); N],
            offset: [[z; 3]; N],
            omega: [[z; 3]; N],
            domega: [[z; 3]; N],
            acc: [[z; 3]; N],
            moment: [[z; 3]; N],
            force: [[z; 3]; N],
            tau: [z; N],
            mass_matrix: [[z; N]; N],
            ddq: [z; N],
        }
    }
}

impl<S: Real, const N: usize> Default for Data<S, N> {
    fn default() -> Self {
        Self::new()
    }
}

// ---------------------------------------------------------------------------------------------
// Algorithms.

/// The joint placements at `q`: `sin/cos` of the revolute joints and the origin offsets `p_i`.
#[inline(always)]
fn place<S: Real, const N: usize>(model: &Model, data: &mut Data<S, N>, q: &[S]) {
    let n = model.dof();
    assert!(n <= N, "a chain longer than the workspace");
    let q = &q[..n];
    for i in 0..n {
        let g = &model.geometry[i];
        data.sincos[i] = g.sincos(q[i]);
        // revolute joints use the constant `t_i` directly (fewer dual products)
        if g.prismatic {
            data.offset[i] = prismatic_offset(g, q[i]);
        }
    }
}

/// `p_i` as scalars (the constant `t_i` of a revolute joint, the offset of [`place`] for a
/// prismatic one).
#[inline(always)]
fn offset_of<S: Real, const N: usize>(g: &Geometry, data: &Data<S, N>, i: usize) -> [S; 3] {
    if g.prismatic {
        data.offset[i]
    } else {
        [S::cst(g.t[0]), S::cst(g.t[1]), S::cst(g.t[2])]
    }
}

/// `p × v` for joint `i`'s offset `p`.
#[inline(always)]
fn offset_cross<S: Real>(g: &Geometry, offset: &[S; 3], v: [S; 3]) -> [S; 3] {
    if g.prismatic {
        cross(*offset, v)
    } else {
        cross_cv(g.t, v)
    }
}

/// `p_i = t_i + E_i a_i q_i` of a prismatic joint.
#[inline(always)]
fn prismatic_offset<S: Real>(g: &Geometry, q: S) -> [S; 3] {
    let a = mat_cv(&g.e, g.axis_times(q));
    [
        a[0] + S::cst(g.t[0]),
        a[1] + S::cst(g.t[1]),
        a[2] + S::cst(g.t[2]),
    ]
}

/// The forward pass of [`rnea`]: velocities and accelerations of every link frame.
#[inline(always)]
fn forward_pass<S: Real, const N: usize>(
    model: &Model,
    data: &mut Data<S, N>,
    qd: &[S],
    qdd: &[S],
    gravity_on: bool,
) {
    let n = model.dof();
    assert!(n <= N, "a chain longer than the workspace");
    let qd = &qd[..n];
    let qdd = &qdd[..n];
    let z = S::zero();
    let (mut w, mut wd) = ([z; 3], [z; 3]);
    let mut acc = if gravity_on {
        let g = model.gravity;
        [S::cst(-g[0]), S::cst(-g[1]), S::cst(-g[2])]
    } else {
        [z; 3]
    };
    for i in 0..n {
        let g = &model.geometry[i];
        let sc = data.sincos[i];
        // ā = a + ω̇ × p + ω × (ω × p), with ω̇ × p = −p × ω̇
        let wd_p = neg(offset_cross(g, &data.offset[i], wd));
        let w_wp = cross(w, neg(offset_cross(g, &data.offset[i], w)));
        let abar = add(add(acc, wd_p), w_wp);
        let wp = g.down(sc, w);
        let wdp = g.down(sc, wd);
        let ap = g.down(sc, abar);
        if g.prismatic {
            w = wp;
            wd = wdp;
            let aqd = g.axis_times(qd[i]);
            let c = cross(w, aqd);
            acc = add(
                add(ap, [c[0] + c[0], c[1] + c[1], c[2] + c[2]]),
                g.axis_times(qdd[i]),
            );
        } else {
            w = g.add_axis(wp, qd[i]);
            wd = add(g.add_axis(wdp, qdd[i]), g.cross_axis(wp, qd[i]));
            acc = ap;
        }
        data.omega[i] = w;
        data.domega[i] = wd;
        data.acc[i] = acc;
    }
}

/// The wrench `(n, f)` of a body with dynamic parameters `pi` at velocity `w`, angular
/// acceleration `wd` and origin acceleration `a`, about its origin.
#[inline(always)]
fn body_wrench<S: Real>(pi: &[S; 10], w: [S; 3], wd: [S; 3], a: [S; 3]) -> ([S; 3], [S; 3]) {
    let m = pi[0];
    let h = [pi[1], pi[2], pi[3]];
    let f = add(
        add([a[0] * m, a[1] * m, a[2] * m], cross(wd, h)),
        cross(w, cross(w, h)),
    );
    let n = add(add(sym_v(pi, wd), cross(w, sym_v(pi, w))), cross(h, a));
    (n, f)
}

/// The backward pass of [`rnea`]: the joint torques of the body wrenches `(n_i, f_i)`.
#[inline(always)]
///
/// Bodies above `top` carry no wrench (only `0..=top` are read) and their torques are zero.
fn backward_pass<S: Real, const N: usize>(
    model: &Model,
    sincos: &[(S, S); N],
    offset: &[[S; 3]; N],
    top: usize,
    moment: &[[S; 3]; N],
    force: &[[S; 3]; N],
) -> [S; N] {
    let z = S::zero();
    let mut tau = [z; N];
    let (mut n, mut f) = ([z; 3], [z; 3]);
    for i in (0..=top.min(model.dof() - 1)).rev() {
        let (ni, fi) = (moment[i], force[i]);
        if i < top {
            let g = &model.geometry[i + 1];
            let rf = g.up(sincos[i + 1], f);
            let rn = g.up(sincos[i + 1], n);
            n = add(add(ni, rn), offset_cross(g, &offset[i + 1], rf));
            f = add(fi, rf);
        } else {
            n = ni;
            f = fi;
        }
        let g = &model.geometry[i];
        tau[i] = if g.prismatic {
            g.axis_dot(f)
        } else {
            g.axis_dot(n)
        };
    }
    tau
}

/// The armature and friction torques `J_a q̈ + b q̇ + f_c tanh(q̇ / v_s)`, added to `tau`.
#[inline(always)]
fn add_joint_terms<S: Real, const N: usize>(
    model: &Model,
    params: &Parameters<S, N>,
    qd: &[S],
    qdd: Option<&[S]>,
    tau: &mut [S; N],
) {
    let n = model.dof();
    assert!(n <= N, "a chain longer than the workspace");
    let qd = &qd[..n];
    let qdd = qdd.map(|a| &a[..n]);
    let inv_vs = 1.0 / model.coulomb_velocity;
    for i in 0..n {
        let mut t =
            tau[i] + params.viscous[i] * qd[i] + params.coulomb[i] * (qd[i] * inv_vs).tanh();
        if let Some(qdd) = qdd {
            t += params.armature[i] * qdd[i];
        }
        tau[i] = t;
    }
}

/// Inverse dynamics (recursive Newton–Euler, see the module docs):
/// `τ = M(q)q̈ + C(q, q̇)q̇ + g(q) + J_a q̈ + b q̇ + f_c tanh(q̇ / v_s)`; also stored in
/// `data.tau`. Panics when the model has more than `N` joints (check with
/// [`Model::check_capacity`]); `q`, `q̇`, `q̈` hold at least [`Model::dof`] values.
pub fn rnea<S: Real, const N: usize>(
    model: &Model,
    data: &mut Data<S, N>,
    params: &Parameters<S, N>,
    q: &[S],
    qd: &[S],
    qdd: &[S],
) -> [S; N] {
    place(model, data, q);
    rnea_placed(model, data, params, qd, qdd, true)
}

/// [`rnea`] after [`place`]; `gravity_on = false` leaves gravity out.
#[inline(always)]
fn rnea_placed<S: Real, const N: usize>(
    model: &Model,
    data: &mut Data<S, N>,
    params: &Parameters<S, N>,
    qd: &[S],
    qdd: &[S],
    gravity_on: bool,
) -> [S; N] {
    let n = model.dof();
    assert!(n <= N, "a chain longer than the workspace");
    let qd = &qd[..n];
    let qdd = &qdd[..n];
    forward_pass(model, data, qd, qdd, gravity_on);
    for i in 0..n {
        let (n, f) = body_wrench(
            &params.bodies[i],
            data.omega[i],
            data.domega[i],
            data.acc[i],
        );
        data.moment[i] = n;
        data.force[i] = f;
    }
    let d = &*data;
    let mut tau = backward_pass(model, &d.sincos, &d.offset, n - 1, &d.moment, &d.force);
    add_joint_terms(model, params, qd, Some(qdd), &mut tau);
    data.tau = tau;
    tau
}

/// [`rnea`] with constant (`f64`) parameters on any scalar: the computed-torque controller's
/// inverse dynamics on the nominal model, without lifting every parameter to a dual number.
pub(crate) fn rnea_nominal<S: Real, const N: usize>(
    model: &Model,
    data: &mut Data<S, N>,
    params: &Parameters<f64, N>,
    q: &[S],
    qd: &[S],
    qdd: &[S],
) -> [S; N] {
    let n = model.dof();
    assert!(n <= N, "a chain longer than the workspace");
    let q = &q[..n];
    let qd = &qd[..n];
    let qdd = &qdd[..n];
    place(model, data, q);
    forward_pass(model, data, qd, qdd, true);
    for i in 0..n {
        let (n, f) = body_wrench_c(
            &params.bodies[i],
            data.omega[i],
            data.domega[i],
            data.acc[i],
        );
        data.moment[i] = n;
        data.force[i] = f;
    }
    let d = &*data;
    let mut tau = backward_pass(model, &d.sincos, &d.offset, n - 1, &d.moment, &d.force);
    let inv_vs = 1.0 / model.coulomb_velocity;
    for i in 0..n {
        let mut t = tau[i];
        if params.viscous[i] != 0.0 {
            t += qd[i] * params.viscous[i];
        }
        if params.coulomb[i] != 0.0 {
            t += (qd[i] * inv_vs).tanh() * params.coulomb[i];
        }
        if params.armature[i] != 0.0 {
            t += qdd[i] * params.armature[i];
        }
        tau[i] = t;
    }
    data.tau = tau;
    tau
}

/// [`body_wrench`] with constant parameters.
#[inline(always)]
fn body_wrench_c<S: Real>(pi: &[f64; 10], w: [S; 3], wd: [S; 3], a: [S; 3]) -> ([S; 3], [S; 3]) {
    let m = pi[0];
    let h = [pi[1], pi[2], pi[3]];
    // ω̇ × h = −h × ω̇
    let f = add(
        add([a[0] * m, a[1] * m, a[2] * m], neg(cross_cv(h, wd))),
        cross(w, neg(cross_cv(h, w))),
    );
    let n = add(add(sym_cv(pi, wd), cross(w, sym_cv(pi, w))), cross_cv(h, a));
    (n, f)
}

/// Generalised gravity `g(q) = rnea(q, 0, 0)` (friction is zero at rest).
pub fn gravity<S: Real, const N: usize>(
    model: &Model,
    data: &mut Data<S, N>,
    params: &Parameters<S, N>,
    q: &[S],
) -> [S; N] {
    let z = [S::zero(); N];
    rnea(model, data, params, q, &z, &z)
}

/// Nonlinear effects `C(q, q̇)q̇ + g(q) + b q̇ + f_c tanh(q̇ / v_s) = rnea(q, q̇, 0)`.
pub fn nonlinear_effects<S: Real, const N: usize>(
    model: &Model,
    data: &mut Data<S, N>,
    params: &Parameters<S, N>,
    q: &[S],
    qd: &[S],
) -> [S; N] {
    rnea(model, data, params, q, qd, &[S::zero(); N])
}

/// `C(q, q̇)q̇`: the rigid-body velocity terms alone (no gravity, no friction).
pub fn coriolis_times_qdot<S: Real, const N: usize>(
    model: &Model,
    data: &mut Data<S, N>,
    params: &Parameters<S, N>,
    q: &[S],
    qd: &[S],
) -> [S; N] {
    let mut rigid = *params;
    rigid.viscous = [S::zero(); N];
    rigid.coulomb = [S::zero(); N];
    place(model, data, q);
    rnea_placed(model, data, &rigid, qd, &[S::zero(); N], false)
}

/// The joint-space inertia matrix `M(q)` (composite rigid bodies, see the module docs), with
/// the armature on its diagonal; also stored in `data.mass_matrix`.
pub fn crba<S: Real, const N: usize>(
    model: &Model,
    data: &mut Data<S, N>,
    params: &Parameters<S, N>,
    q: &[S],
) -> [[S; N]; N] {
    place(model, data, q);
    crba_placed(model, data, params);
    data.mass_matrix
}

/// [`crba`] after [`place`]: writes every entry of the leading `n × n` block of
/// `data.mass_matrix` in place (no local matrix to zero and copy: 11 KB per call for the
/// 4-lane duals of six parameters at the capacity of seven joints).
#[inline(always)]
fn crba_placed<S: Real, const N: usize>(
    model: &Model,
    data: &mut Data<S, N>,
    params: &Parameters<S, N>,
) {
    let n = model.dof();
    assert!(n <= N, "a chain longer than the workspace");
    let z = S::zero();
    // composite (m, h, I) of bodies i..n in frame i
    let mut m = z;
    let mut h = [z; 3];
    let mut inertia = [z; 6]; // xx, xy, yy, xz, yz, zz (Pinocchio order)
    for i in (0..n).rev() {
        let pi = &params.bodies[i];
        if i + 1 < n {
            // carry the composite of i+1.. into frame i
            let g = &model.geometry[i + 1];
            let sc = data.sincos[i + 1];
            let p = offset_of(g, data, i + 1);
            let rh = g.up(sc, h);
            let ri = rotate_sym(g, sc, &inertia);
            let rp = dot_s(rh, p);
            let k = rp + rp + m * dot_s(p, p);
            let c = |a: usize, b: usize| rh[a] * p[b] + p[a] * rh[b] + m * p[a] * p[b];
            inertia = [
                ri[0] + k - c(0, 0),
                ri[1] - c(0, 1),
                ri[2] + k - c(1, 1),
                ri[3] - c(0, 2),
                ri[4] - c(1, 2),
                ri[5] + k - c(2, 2),
            ];
            h = add(rh, [p[0] * m, p[1] * m, p[2] * m]);
        } else {
            inertia = [z; 6];
            h = [z; 3];
            m = z;
        }
        m += pi[0];
        h = add(h, [pi[1], pi[2], pi[3]]);
        for k in 0..6 {
            inertia[k] += pi[4 + k];
        }
        // the unit motion of joint i and its wrench
        let g = &model.geometry[i];
        let a = g.axis_times(S::one());
        let (mut n, mut f) = if g.prismatic {
            (cross(h, a), [a[0] * m, a[1] * m, a[2] * m])
        } else {
            let comp = [
                z, h[0], h[1], h[2], inertia[0], inertia[1], inertia[2], inertia[3], inertia[4],
                inertia[5],
            ];
            (sym_v(&comp, a), cross(a, h))
        };
        data.mass_matrix[i][i] = if g.prismatic {
            g.axis_dot(f)
        } else {
            g.axis_dot(n)
        };
        let mut j = i;
        while j > 0 {
            let gj = &model.geometry[j];
            let sc = data.sincos[j];
            f = gj.up(sc, f);
            n = add(gj.up(sc, n), offset_cross(gj, &data.offset[j], f));
            j -= 1;
            let gp = &model.geometry[j];
            let v = if gp.prismatic {
                gp.axis_dot(f)
            } else {
                gp.axis_dot(n)
            };
            data.mass_matrix[j][i] = v;
            data.mass_matrix[i][j] = v;
        }
    }
    for i in 0..n {
        data.mass_matrix[i][i] += params.armature[i];
    }
}

/// `R I Rᵀ` of a symmetric matrix in Pinocchio order `[xx, xy, yy, xz, yz, zz]` with the
/// joint rotation `R = E Rot(a, q)`: the plane rotation of a coordinate axis and the exact
/// permutations take short formulas, anything else the general product.
#[inline(always)]
fn rotate_sym<S: Real>(g: &Geometry, sc: (S, S), s: &[S; 6]) -> [S; 6] {
    let general = |s: &[S; 6]| -> [S; 6] {
        let full = [[s[0], s[1], s[3]], [s[1], s[2], s[4]], [s[3], s[4], s[5]]];
        // c[k] = R I e_k (column k of R I); rows[a] = R · (row a of R I) = column a of R I Rᵀ
        let c: [[S; 3]; 3] = std::array::from_fn(|k| g.up(sc, full[k]));
        let rows: [[S; 3]; 3] = std::array::from_fn(|a| g.up(sc, [c[0][a], c[1][a], c[2][a]]));
        [
            rows[0][0], rows[1][0], rows[1][1], rows[2][0], rows[2][1], rows[2][2],
        ]
    };
    if g.prismatic || matches!(g.kind, AxisKind::General(_)) {
        return general(s);
    }
    let AxisKind::Coord { k, .. } = g.kind else {
        return general(s);
    };
    // Rot(e_k, q) I Rot(e_k, q)ᵀ: in the cyclic order (i, j, k) the 2×2 block (i, j) turns
    let (sn, c) = sc;
    let (xx, xy, yy, xz, yz, zz) = (s[0], s[1], s[2], s[3], s[4], s[5]);
    // (a_ii, a_ij, a_jj, a_ik, a_jk, a_kk) for k = 2 (z), 0 (x), 1 (y)
    let (ii, ij, jj, ik, jk, kk) = match k {
        2 => (xx, xy, yy, xz, yz, zz),
        0 => (yy, yz, zz, xy, xz, xx),
        _ => (zz, xz, xx, yz, xy, yy),
    };
    let (c2, s2, cs) = (c * c, sn * sn, c * sn);
    let cs_ij = cs * ij;
    let ii2 = c2 * ii - (cs_ij + cs_ij) + s2 * jj;
    let jj2 = s2 * ii + (cs_ij + cs_ij) + c2 * jj;
    let ij2 = cs * (ii - jj) + (c2 - s2) * ij;
    let ik2 = c * ik - sn * jk;
    let jk2 = sn * ik + c * jk;
    let r = match k {
        2 => [ii2, ij2, jj2, ik2, jk2, kk],
        // k = 0: (i, j) = (y, z): xx = kk, xy = ik, yy = ii, xz = jk, yz = ij, zz = jj
        0 => [kk, ik2, ii2, jk2, ij2, jj2],
        // k = 1: (i, j) = (z, x): xx = jj, xy = jk, yy = kk, xz = ij, yz = ik, zz = ii
        _ => [jj2, jk2, kk, ij2, ik2, ii2],
    };
    // then E · Eᵀ
    match g.rot {
        Rot3::Identity => r,
        // E = Rx(π/2): (x, y, z) ↦ (x, −z, y): I'' = [[xx, −xz, xy], [−xz, zz, −yz], [xy, −yz, yy]]
        Rot3::XPlus => [r[0], -r[3], r[5], r[1], -r[4], r[2]],
        // E = Rx(−π/2): (x, y, z) ↦ (x, z, −y): I'' = [[xx, xz, −xy], [xz, zz, −yz], [−xy, −yz, yy]]
        Rot3::XMinus => [r[0], r[3], r[5], -r[1], -r[4], r[2]],
        _ => {
            let full = [[r[0], r[1], r[3]], [r[1], r[2], r[4]], [r[3], r[4], r[5]]];
            let c: [[S; 3]; 3] = std::array::from_fn(|k| g.rot.apply(full[k]));
            let rows: [[S; 3]; 3] =
                std::array::from_fn(|a| g.rot.apply([c[0][a], c[1][a], c[2][a]]));
            [
                rows[0][0], rows[1][0], rows[1][1], rows[2][0], rows[2][1], rows[2][2],
            ]
        }
    }
}

/// Forward dynamics `q̈ = M(q)⁻¹(τ − rnea(q, q̇, 0))`: one RNEA for the bias, one CRBA, one
/// `LDLᵀ` solve. Also stored in `data.ddq` (and `M` in `data.mass_matrix`). NaN when `M` is not
/// positive definite (non-physical parameters), so a bad draw shows up as a diverged rollout.
pub fn forward_dynamics<S: Real, const N: usize>(
    model: &Model,
    data: &mut Data<S, N>,
    params: &Parameters<S, N>,
    q: &[S],
    qd: &[S],
    tau: &[S],
) -> [S; N] {
    let n = model.dof();
    assert!(n <= N, "a chain longer than the workspace");
    let q = &q[..n];
    let qd = &qd[..n];
    let tau = &tau[..n];
    place(model, data, q);
    let bias = rnea_placed(model, data, params, qd, &[S::zero(); N], true);
    crba_placed(model, data, params);
    let mut b = [S::zero(); N];
    for i in 0..n {
        b[i] = tau[i] - bias[i];
    }
    let mut m = data.mass_matrix;
    if ldlt_factor_n(&mut m, n) {
        ldlt_substitute_n(&m, &mut b, n);
    } else {
        b = [S::cst(f64::NAN); N];
    }
    data.ddq = b;
    b
}

/// The joint torque regressor: `Y[i][k][e] = ∂τ_rigid,i / ∂π_{k,e}` at `(q, q̇, q̈)`, so that
/// `τ_rigid = Σ_k Y[·][k] · π_k` (rigid-body part of [`rnea`], no armature or friction; those
/// are `q̈_i`, `q̇_i` and `tanh(q̇_i / v_s)` on their own joint). Pinocchio's
/// `computeJointTorqueRegressor`, parameters in the order of the module docs.
pub fn joint_torque_regressor<const N: usize>(
    model: &Model,
    q: &[f64; N],
    qd: &[f64; N],
    qdd: &[f64; N],
) -> [[[f64; 10]; N]; N] {
    let n = model.dof();
    let mut data = Data::<f64, N>::new();
    place(model, &mut data, q);
    forward_pass(model, &mut data, qd, qdd, true);
    let mut y = [[[0.0; 10]; N]; N];
    for k in 0..n {
        for e in 0..10 {
            let mut pi = [0.0; 10];
            pi[e] = 1.0;
            let (nk, fk) = body_wrench(&pi, data.omega[k], data.domega[k], data.acc[k]);
            let (mut moment, mut force) = ([[0.0; 3]; N], [[0.0; 3]; N]);
            moment[k] = nk;
            force[k] = fk;
            let tau = backward_pass(model, &data.sincos, &data.offset, k, &moment, &force);
            for i in 0..n {
                y[i][k][e] = tau[i];
            }
        }
    }
    y
}

/// The pose of every link frame and of the tip in the root frame at `q`: `N + 1` frames, the
/// tip last.
pub fn forward_kinematics<S: Real>(model: &Model, q: &[S]) -> Vec<Frame<S>> {
    let n = model.dof();
    let (z, o) = (S::zero(), S::one());
    let mut rot = [[o, z, z], [z, o, z], [z, z, o]];
    let mut pos = [z; 3];
    let mut out = Vec::with_capacity(n + 1);
    for i in 0..n {
        let g = &model.geometry[i];
        let sc = g.sincos(q[i]);
        let p = if g.prismatic {
            prismatic_offset(g, q[i])
        } else {
            g.t.map(S::cst)
        };
        pos = add(pos, mat_v(&rot, p));
        // columns of R_i = E Rot: R_i e_k
        let cols: [[S; 3]; 3] = std::array::from_fn(|k| {
            let mut e = [z; 3];
            e[k] = o;
            g.up(sc, e)
        });
        let mut r = [[z; 3]; 3];
        for a in 0..3 {
            for b in 0..3 {
                r[a][b] = rot[a][0] * cols[b][0] + rot[a][1] * cols[b][1] + rot[a][2] * cols[b][2];
            }
        }
        rot = r;
        out.push(Frame {
            rotation: rot,
            translation: pos,
        });
    }
    let t = &model.tip_placement;
    let tip_pos = add(pos, mat_v(&rot, t.translation.map(S::cst)));
    let mut tr = [[z; 3]; 3];
    for a in 0..3 {
        for b in 0..3 {
            tr[a][b] = rot[a][0] * S::cst(t.rotation[0][b])
                + rot[a][1] * S::cst(t.rotation[1][b])
                + rot[a][2] * S::cst(t.rotation[2][b]);
        }
    }
    out.push(Frame {
        rotation: tr,
        translation: tip_pos,
    });
    out
}

/// The tip pose alone (the last frame of [`forward_kinematics`]).
pub fn tip_pose<S: Real>(model: &Model, q: &[S]) -> Frame<S> {
    forward_kinematics(model, q)[model.dof()]
}

// ---------------------------------------------------------------------------------------------
// Used by the closed loop's hand-written tangent.

/// The derivatives `∂π/∂p` of the dynamic parameters in `NP` uncertain parameters at their
/// nominal values, stored per column with the bodies each column touches: what
/// [`forward_dynamics_parameter_derivative`] needs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct ParameterJacobian<const N: usize, const NP: usize> {
    /// `bodies[j][k]`: `∂π_k/∂p_j`.
    bodies: [[[f64; 10]; N]; NP],
    /// Whether column `j` touches body `k`.
    touches: [[bool; N]; NP],
    /// The outermost body column `j` touches.
    top: [Option<usize>; NP],
    /// `∂J_a,i/∂p_j`, `∂b_i/∂p_j`, `∂f_c,i/∂p_j` as `[j][i]`.
    armature: [[f64; N]; NP],
    viscous: [[f64; N]; NP],
    coulomb: [[f64; N]; NP],
}

impl<const N: usize, const NP: usize> ParameterJacobian<N, NP> {
    /// From parameters whose tangents are `∂π/∂p`.
    pub(crate) fn of(p: &Parameters<crate::ad::dual::Dual<NP>, N>) -> Self {
        let mut out = Self {
            bodies: [[[0.0; 10]; N]; NP],
            touches: [[false; N]; NP],
            top: [None; NP],
            armature: [[0.0; N]; NP],
            viscous: [[0.0; N]; NP],
            coulomb: [[0.0; N]; NP],
        };
        for j in 0..NP {
            for k in 0..N {
                for e in 0..10 {
                    out.bodies[j][k][e] = p.bodies[k][e].eps[j];
                }
                if out.bodies[j][k].iter().any(|&v| v != 0.0) {
                    out.touches[j][k] = true;
                    out.top[j] = Some(k);
                }
                out.armature[j][k] = p.armature[k].eps[j];
                out.viscous[j][k] = p.viscous[k].eps[j];
                out.coulomb[j][k] = p.coulomb[k].eps[j];
            }
        }
        out
    }
}

/// `∂q̈/∂p = −M(q)⁻¹ Σ (∂τ/∂π)(∂π/∂p)` at the state and acceleration of the last [`rnea`] on
/// `data` (whose real parts are the kinematics used): the derivative of the forward dynamics
/// in the uncertain parameters when the plant runs at `q̈` (docs/DESIGN.md §9.5). One backward
/// pass per column, from the outermost body it touches, on the value type; one CRBA and one
/// `LDLᵀ` on the nominal parameters. `values` is a workspace; `None` when `M` is not positive
/// definite.
pub(crate) fn forward_dynamics_parameter_derivative<T, D, const N: usize, const NP: usize>(
    model: &Model,
    data: &Data<D, N>,
    values: &mut Data<T, N>,
    nominal: &Parameters<T, N>,
    jac: &ParameterJacobian<N, NP>,
    qd: &[T],
    qdd: &[T],
) -> Option<[[T; NP]; N]>
where
    T: Real<Re = T>,
    D: Real<Re = T>,
{
    let n = model.dof();
    assert!(n <= N, "a chain longer than the workspace");
    let qd = &qd[..n];
    let qdd = &qdd[..n];
    for i in 0..n {
        let (s, c) = data.sincos[i];
        values.sincos[i] = (s.real(), c.real());
        let o = &data.offset[i];
        values.offset[i] = [o[0].real(), o[1].real(), o[2].real()];
        let (w, wd, a) = (&data.omega[i], &data.domega[i], &data.acc[i]);
        values.omega[i] = [w[0].real(), w[1].real(), w[2].real()];
        values.domega[i] = [wd[0].real(), wd[1].real(), wd[2].real()];
        values.acc[i] = [a[0].real(), a[1].real(), a[2].real()];
    }
    crba_placed(model, values, nominal);
    let mut m = values.mass_matrix;
    if !ldlt_factor_n(&mut m, n) {
        return None;
    }
    let inv_vs = 1.0 / model.coulomb_velocity;
    let mut out = [[T::zero(); NP]; N];
    let z3 = [T::zero(); 3];
    for j in 0..NP {
        let mut col = match jac.top[j] {
            Some(top) => {
                for k in 0..=top {
                    let v = &mut *values;
                    (v.moment[k], v.force[k]) = if jac.touches[j][k] {
                        body_wrench_c(&jac.bodies[j][k], v.omega[k], v.domega[k], v.acc[k])
                    } else {
                        (z3, z3)
                    };
                }
                let v = &*values;
                backward_pass(model, &v.sincos, &v.offset, top, &v.moment, &v.force)
            }
            None => [T::zero(); N],
        };
        for i in 0..n {
            let (ja, b, fc) = (jac.armature[j][i], jac.viscous[j][i], jac.coulomb[j][i]);
            let mut t = col[i];
            if ja != 0.0 {
                t += qdd[i] * ja;
            }
            if b != 0.0 {
                t += qd[i] * b;
            }
            if fc != 0.0 {
                t += (qd[i] * inv_vs).tanh() * fc;
            }
            col[i] = -t;
        }
        ldlt_substitute_n(&m, &mut col, n);
        for i in 0..n {
            out[i][j] = col[i];
        }
    }
    Some(out)
}

// ---------------------------------------------------------------------------------------------
// Small fixed-size helpers.

#[inline(always)]
fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

#[inline(always)]
fn dot_cv<S: Real>(c: [f64; 3], v: [S; 3]) -> S {
    v[0] * c[0] + v[1] * c[1] + v[2] * c[2]
}

#[inline(always)]
fn cross<S: Real>(a: [S; 3], b: [S; 3]) -> [S; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// `c × v` with a constant `c`.
#[inline(always)]
fn cross_cv<S: Real>(c: [f64; 3], v: [S; 3]) -> [S; 3] {
    [
        v[2] * c[1] - v[1] * c[2],
        v[0] * c[2] - v[2] * c[0],
        v[1] * c[0] - v[0] * c[1],
    ]
}

#[inline(always)]
fn add<S: Real>(a: [S; 3], b: [S; 3]) -> [S; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

/// `M v` with a constant `M`.
#[inline(always)]
fn mat_cv<S: Real>(m: &Mat3, v: [S; 3]) -> [S; 3] {
    [dot_cv(m[0], v), dot_cv(m[1], v), dot_cv(m[2], v)]
}

/// `Mᵀ v` with a constant `M`.
#[inline(always)]
fn mat_t_cv<S: Real>(m: &Mat3, v: [S; 3]) -> [S; 3] {
    [
        v[0] * m[0][0] + v[1] * m[1][0] + v[2] * m[2][0],
        v[0] * m[0][1] + v[1] * m[1][1] + v[2] * m[2][1],
        v[0] * m[0][2] + v[1] * m[1][2] + v[2] * m[2][2],
    ]
}

#[inline(always)]
fn dot_s<S: Real>(a: [S; 3], b: [S; 3]) -> S {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// `M v` for a matrix of scalars.
#[inline(always)]
fn mat_v<S: Real>(m: &[[S; 3]; 3], v: [S; 3]) -> [S; 3] {
    [
        m[0][0] * v[0] + m[0][1] * v[1] + m[0][2] * v[2],
        m[1][0] * v[0] + m[1][1] * v[1] + m[1][2] * v[2],
        m[2][0] * v[0] + m[2][1] * v[1] + m[2][2] * v[2],
    ]
}

#[inline(always)]
fn neg<S: Real>(a: [S; 3]) -> [S; 3] {
    [-a[0], -a[1], -a[2]]
}

/// `I v` with constant dynamic parameters `pi`.
#[inline(always)]
fn sym_cv<S: Real>(pi: &[f64; 10], v: [S; 3]) -> [S; 3] {
    let (xx, xy, yy, xz, yz, zz) = (pi[4], pi[5], pi[6], pi[7], pi[8], pi[9]);
    [
        v[0] * xx + v[1] * xy + v[2] * xz,
        v[0] * xy + v[1] * yy + v[2] * yz,
        v[0] * xz + v[1] * yz + v[2] * zz,
    ]
}

/// `I v` for the rotational part of dynamic parameters `pi` (entries 4..10, Pinocchio order).
#[inline(always)]
fn sym_v<S: Real>(pi: &[S; 10], v: [S; 3]) -> [S; 3] {
    let (xx, xy, yy, xz, yz, zz) = (pi[4], pi[5], pi[6], pi[7], pi[8], pi[9]);
    [
        xx * v[0] + xy * v[1] + xz * v[2],
        xy * v[0] + yy * v[1] + yz * v[2],
        xz * v[0] + yz * v[1] + zz * v[2],
    ]
}

fn mat_mul(a: &Mat3, b: &Mat3) -> Mat3 {
    std::array::from_fn(|r| {
        std::array::from_fn(|c| a[r][0] * b[0][c] + a[r][1] * b[1][c] + a[r][2] * b[2][c])
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dynamic_parameters_round_trip() {
        let b = Inertia {
            mass: 2.5,
            com: [0.1, -0.2, 0.3],
            inertia: [0.03, 0.001, -0.002, 0.04, 0.003, 0.05],
        };
        let back = Inertia::from_dynamic_parameters(&b.dynamic_parameters());
        assert!((back.mass - b.mass).abs() < 1e-15);
        for i in 0..3 {
            assert!((back.com[i] - b.com[i]).abs() < 1e-15);
        }
        for i in 0..6 {
            assert!((back.inertia[i] - b.inertia[i]).abs() < 1e-15);
        }
        assert!(b.is_physical(1e-12));
        assert!(!Inertia::point(-1.0, [0.0; 3]).is_physical(1e-12));
    }

    #[test]
    fn short_rotations_equal_the_general_product() {
        let inertia = [0.3, 0.01, 0.2, -0.02, 0.03, 0.1];
        let rpys = [
            [0.0, 0.0, 0.0],
            [std::f64::consts::FRAC_PI_2, 0.0, 0.0],
            [-std::f64::consts::FRAC_PI_2, 0.0, 0.0],
            [0.0, std::f64::consts::FRAC_PI_2, std::f64::consts::PI],
            [0.3, -0.2, 0.7],
        ];
        let axes = [
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
            [0.0, 0.0, -1.0],
            [0.0, -1.0, 0.0],
            [0.6, 0.0, 0.8],
        ];
        for rpy in rpys {
            for axis in axes {
                let joint = Joint {
                    name: "j".into(),
                    kind: JointKind::Revolute,
                    placement: Placement::from_xyz_rpy([0.1, 0.2, 0.3], rpy),
                    axis,
                    limits: JointLimits::default(),
                    damping: 0.0,
                    friction: 0.0,
                    armature: 0.0,
                };
                let g = Geometry::of(&joint);
                let sc = g.sincos(0.7f64);
                let fast = rotate_sym(&g, sc, &inertia);
                // R = E Rot(a, q) from the placement and Rodrigues' formula
                let (s, c) = 0.7f64.sin_cos();
                let rot: Mat3 = std::array::from_fn(|r| {
                    std::array::from_fn(|k| {
                        let a = axis;
                        let cross = [[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]];
                        (if r == k { c } else { 0.0 }) + s * cross[r][k] + (1.0 - c) * a[r] * a[k]
                    })
                });
                let r = mat_mul(&joint.placement.rotation, &rot);
                let full = [
                    [inertia[0], inertia[1], inertia[3]],
                    [inertia[1], inertia[2], inertia[4]],
                    [inertia[3], inertia[4], inertia[5]],
                ];
                let ri = mat_mul(&r, &full);
                let q: Mat3 = std::array::from_fn(|a| {
                    std::array::from_fn(|b| (0..3).map(|k| ri[a][k] * r[b][k]).sum())
                });
                let want = [q[0][0], q[0][1], q[1][1], q[0][2], q[1][2], q[2][2]];
                for e in 0..6 {
                    assert!(
                        (fast[e] - want[e]).abs() < 1e-14,
                        "{rpy:?} {axis:?} {e}: {fast:?} {want:?}"
                    );
                }
                // and the vector rotations
                let v = [0.3, -0.5, 0.7];
                let up = g.up(sc, v);
                let want_up = mat_v(&r, v);
                let down = g.down(sc, want_up);
                for e in 0..3 {
                    assert!((up[e] - want_up[e]).abs() < 1e-14);
                    assert!((down[e] - v[e]).abs() < 1e-14);
                }
            }
        }
    }
}
