//! Any serial arm ([`rbd::Model`](crate::rbd::Model), e.g. from a URDF) under computed torque,
//! with the uncertain parameters chosen by the user: link masses, any of the ten inertial
//! parameters of a body, a payload at the tip (mass, centre of mass), joint friction and
//! armature.
//!
//! The closed loop [`ArmLoop`] (state `x = (q, q̇) ∈ R²ᴺ`, input `τ ∈ Rᴺ`):
//!
//! * plant: `q̈ = M(q, π(p))⁻¹ (τ − rnea(q, q̇, 0; π(p)))`, with the dynamic parameters `π(p)`
//!   of [`ArmLoop::parameters_at`] (friction and armature included, see [`crate::rbd`]);
//! * controller: `τ = rnea(q, q̇, q̈_d + K_p (q_d − q) + K_d (q̇_d − q̇); π(p_n))`, the
//!   computed torque of the paper's eq. 50 on the nominal model (friction compensated too).
//!
//! At `p = p_n` the controller cancels the plant, so its hand-written tangent (docs/DESIGN.md
//! §9.5) needs only `∂q̈/∂p = −M⁻¹ Σ (∂τ/∂π)(∂π/∂p)` at `(q, q̇, v)`: the tangents `∂π/∂p` are
//! computed once, with dual numbers, when the loop is built, and the torque derivatives come
//! from one backward Newton–Euler pass over the controller's own kinematics.
//!
//! # Sizes at run time
//!
//! The joint count is the model's, read at run time: the dynamics run over the first
//! [`Model::dof`] entries of fixed-size workspaces of capacity [`MAX_DOF`]. The number of
//! uncertain parameters is the width `NP` of the sensitivity, a compile-time constant of the
//! hot kernels; the front door [`AnyProblem`](crate::dynamic::AnyProblem) takes any set of 1
//! to 16 parameters at run time and runs at the smallest width of [`PARAMETER_CAPACITIES`]
//! that holds it, padding with zero columns that leave every number unchanged bit for bit.
//! Code that knows its parameters when it is written names the exact width,
//! `ArmLoop::<6>`.

use crate::ad::dual::{Dual, Real, Scalar};
use crate::closed_loop::{ClosedLoop, Dims, RefPoint, TangentScratch};
use crate::error::{Error, Result};
use crate::rbd::{
    Data, Inertia, MAX_DOF, Model, ParameterJacobian, Parameters, Placement, forward_dynamics,
    forward_dynamics_parameter_derivative, forward_kinematics, is_physically_consistent,
    rnea_nominal, tip_pose,
};

/// One uncertain parameter of an arm (joint and body indices from the root, 0-based).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Parameter {
    /// Mass of body `i`, its centre of mass and its inertia about the centre of mass fixed
    /// (Pinocchio's "fixed com inertia" mode; the paper's case).
    LinkMass(usize),
    /// Dynamic parameter `index` (`0..10`, the order of [`Inertia::dynamic_parameters`]) of
    /// body `link`, the others fixed.
    LinkInertial {
        /// Body.
        link: usize,
        /// Which of the ten.
        index: usize,
    },
    /// Mass of the payload (its centre of mass and shape fixed, so its inertia scales with
    /// the mass).
    PayloadMass,
    /// Coordinate `axis` (0 = x, 1 = y, 2 = z) of the payload's centre of mass in the tip frame.
    PayloadCom(usize),
    /// Viscous friction of a joint.
    Viscous(usize),
    /// Coulomb friction of a joint.
    Coulomb(usize),
    /// Armature of a joint.
    Armature(usize),
    /// An offset common to the viscous friction of every joint, nominal 0: `b_i = b_i,0 + p`
    /// (joints whose friction is off by the same amount, e.g. the same lubricant's
    /// temperature). One parameter where [`Viscous`](Self::Viscous) takes one per joint.
    ViscousAll,
    /// An offset common to the Coulomb friction of every joint, nominal 0:
    /// `f_c,i = f_c,i,0 + p`.
    CoulombAll,
}

impl Parameter {
    /// A readable name, e.g. `mass[wrist_3_link]`, `payload.com.x`, `viscous[elbow_joint]`.
    pub fn name(&self, model: &Model) -> String {
        let link = |i: usize| {
            model
                .links()
                .get(i)
                .cloned()
                .unwrap_or_else(|| i.to_string())
        };
        let joint = |i: usize| {
            model
                .joints()
                .get(i)
                .map(|j| j.name.clone())
                .unwrap_or_else(|| i.to_string())
        };
        const PI_NAMES: [&str; 10] = [
            "m", "mcx", "mcy", "mcz", "Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz",
        ];
        match *self {
            Parameter::LinkMass(i) => format!("mass[{}]", link(i)),
            Parameter::LinkInertial { link: i, index } => format!(
                "{}[{}]",
                PI_NAMES.get(index).copied().unwrap_or("?"),
                link(i)
            ),
            Parameter::PayloadMass => "payload.mass".into(),
            Parameter::PayloadCom(a) => {
                format!("payload.com.{}", ["x", "y", "z"].get(a).unwrap_or(&"?"))
            }
            Parameter::Viscous(j) => format!("viscous[{}]", joint(j)),
            Parameter::Coulomb(j) => format!("coulomb[{}]", joint(j)),
            Parameter::Armature(j) => format!("armature[{}]", joint(j)),
            Parameter::ViscousAll => "viscous[all joints] (offset)".into(),
            Parameter::CoulombAll => "coulomb[all joints] (offset)".into(),
        }
    }
}

/// Every link mass of `model` uncertain by `relative` of its nominal value (the paper's
/// ±20 %: `relative = 0.2`): `(LinkMass(i), relative · m_i)` for each body, root first.
pub fn link_masses(model: &Model, relative: f64) -> Vec<(Parameter, f64)> {
    model
        .bodies()
        .iter()
        .enumerate()
        .map(|(i, b)| (Parameter::LinkMass(i), relative * b.mass))
        .collect()
}

/// The state limits of `model`'s joints for `x = (q, q̇)`, as
/// [`StateLimits`](crate::task::StateLimits) takes them: lower `(q_min, −q̇_max)` and upper
/// `(q_max, q̇_max)` from each joint's [`JointLimits`](crate::rbd::JointLimits) (the URDF's
/// position and velocity limits).
pub fn joint_state_limits(model: &Model) -> (Vec<f64>, Vec<f64>) {
    let j = model.joints();
    let lower = j
        .iter()
        .map(|j| j.limits.lower)
        .chain(j.iter().map(|j| -j.limits.velocity));
    let upper = j
        .iter()
        .map(|j| j.limits.upper)
        .chain(j.iter().map(|j| j.limits.velocity));
    (lower.collect(), upper.collect())
}

/// Which parameters of an arm are uncertain, and by how much (half-widths of the box), as a
/// user chooses them: the `arm` example's flags. [`parameters`](Self::parameters) lists them
/// in the order of the sensitivity's columns.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct UncertainChoice {
    /// Every link mass, relative to its nominal value (0: known).
    pub link_masses: f64,
    /// The payload's mass (kg; 0: known).
    pub payload_mass: f64,
    /// The payload's centre of mass per tip-frame axis (m; 0: known).
    pub payload_com: [f64; 3],
    /// Viscous friction (Nm s/rad; 0: known).
    pub viscous: f64,
    /// Coulomb friction (Nm; 0: known).
    pub coulomb: f64,
    /// Friction uncertain per joint ([`Parameter::Viscous`], [`Parameter::Coulomb`]: one
    /// parameter each per joint) instead of one offset common to every joint
    /// ([`Parameter::ViscousAll`], [`Parameter::CoulombAll`]).
    pub friction_per_joint: bool,
}

impl UncertainChoice {
    /// [`parameters`](Self::parameters), each half-width checked first so that no vertex of
    /// the box has a negative mass or friction: the link masses' relative half-width in
    /// `[0, 1)`, every half-width finite and `≥ 0`, the centre-of-mass offsets only with a
    /// payload, each friction half-width within every joint's nominal friction, and at least
    /// one uncertain parameter.
    ///
    /// Errors: [`Error::InvalidValue`], [`Error::DeltaExceedsNominal`] naming the setting,
    /// [`Error::Unsupported`] for offsets without a payload, [`Error::Zero`] when nothing is
    /// uncertain.
    pub fn checked_parameters(
        &self,
        model: &Model,
        payload: bool,
    ) -> Result<Vec<(Parameter, f64)>> {
        use crate::check;
        check::relative_half_width("link masses (relative half-width)", self.link_masses)?;
        check::non_negative("payload mass half-width (kg)", self.payload_mass)?;
        for &d in &self.payload_com {
            check::non_negative("payload centre-of-mass half-width (m)", d)?;
        }
        if !payload && (self.payload_mass > 0.0 || self.payload_com.iter().any(|&d| d > 0.0)) {
            return Err(Error::Unsupported {
                what: "an uncertain payload without a payload (give its nominal mass)",
            });
        }
        check::non_negative("viscous friction half-width (Nm s/rad)", self.viscous)?;
        check::non_negative("Coulomb friction half-width (Nm)", self.coulomb)?;
        for joint in model.joints() {
            if self.viscous > 0.0 {
                check::half_width_within(
                    "viscous friction half-width (Nm s/rad)",
                    self.viscous,
                    "a joint's nominal viscous friction (Nm s/rad)",
                    joint.damping,
                )?;
            }
            if self.coulomb > 0.0 {
                check::half_width_within(
                    "Coulomb friction half-width (Nm)",
                    self.coulomb,
                    "a joint's nominal Coulomb friction (Nm)",
                    joint.friction,
                )?;
            }
        }
        let out = self.parameters(model, payload);
        if out.is_empty() {
            return Err(Error::Zero {
                what: "the number of uncertain parameters",
            });
        }
        Ok(out)
    }

    /// The uncertain parameters with their half-widths, in the order of the sensitivity's
    /// columns: link masses ([`link_masses`]), the payload's mass and centre of mass (only
    /// with `payload`), viscous and Coulomb friction. A half-width of 0 leaves its parameter
    /// out. The half-widths are not checked here (a caller checks each within its nominal value,
    /// so that no vertex of the box has a negative mass or friction).
    pub fn parameters(&self, model: &Model, payload: bool) -> Vec<(Parameter, f64)> {
        let mut out = if self.link_masses > 0.0 {
            link_masses(model, self.link_masses)
        } else {
            Vec::new()
        };
        if payload && self.payload_mass > 0.0 {
            out.push((Parameter::PayloadMass, self.payload_mass));
        }
        if payload {
            for (a, &d) in self.payload_com.iter().enumerate() {
                if d > 0.0 {
                    out.push((Parameter::PayloadCom(a), d));
                }
            }
        }
        for (delta, per_joint, all) in [
            (
                self.viscous,
                Parameter::Viscous as fn(usize) -> Parameter,
                Parameter::ViscousAll,
            ),
            (self.coulomb, Parameter::Coulomb, Parameter::CoulombAll),
        ] {
            if delta > 0.0 && self.friction_per_joint {
                out.extend((0..model.dof()).map(|j| (per_joint(j), delta)));
            } else if delta > 0.0 {
                out.push((all, delta));
            }
        }
        out
    }
}

/// A rigid payload held at the tip frame: a solid body whose inertia about its centre of mass
/// is `mass ×` a fixed unit inertia (a body of fixed size and density profile).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Payload {
    /// Mass (kg).
    pub mass: f64,
    /// Centre of mass in the tip frame (m).
    pub com: [f64; 3],
    /// Inertia about the centre of mass per kilogram, tip-frame axes, `[xx, xy, xz, yy, yz,
    /// zz]` (m²).
    pub unit_inertia: [f64; 6],
}

impl Payload {
    /// A solid cylinder of `radius` and `height` (m) with its axis along the tip frame's `z`.
    pub fn solid_cylinder(mass: f64, com: [f64; 3], radius: f64, height: f64) -> Self {
        Self::of(Inertia::solid_cylinder(1.0, com, radius, height), mass)
    }
    /// A solid box of edge lengths `size` (m), tip-frame axes.
    pub fn solid_box(mass: f64, com: [f64; 3], size: [f64; 3]) -> Self {
        Self::of(Inertia::solid_box(1.0, com, size), mass)
    }
    /// A point mass (no inertia of its own).
    pub fn point(mass: f64, com: [f64; 3]) -> Self {
        Self::of(Inertia::point(1.0, com), mass)
    }
    fn of(unit: Inertia, mass: f64) -> Self {
        Self {
            mass,
            com: unit.com,
            unit_inertia: unit.inertia,
        }
    }
    /// The payload as a body in the tip frame.
    pub fn inertia(&self) -> Inertia {
        Inertia {
            mass: self.mass,
            com: self.com,
            inertia: self.unit_inertia.map(|v| v * self.mass),
        }
    }
}

/// What an [`ArmLoop`] of any width is made of: its model, payload and uncertain parameters
/// (for a caller that holds the loop behind the front door, [`AnyProblem::arm`](crate::dynamic::AnyProblem::arm)).
#[derive(Debug, Clone, Copy)]
pub struct ArmView<'a> {
    /// The arm's model.
    pub model: &'a Model,
    /// The payload at the tip, if any.
    pub payload: Option<&'a Payload>,
    /// The uncertain parameters, in the order of the sensitivity columns.
    pub uncertain: &'a [Parameter],
}

/// A serial arm under computed torque (see the module docs) with up to [`MAX_DOF`] joints
/// and up to `NP` uncertain parameters, both counts chosen at run time: the joint count is
/// the model's, and `NP` is the number of sensitivity columns, of which the first
/// [`n_uncertain`](Self::n_uncertain) are the chosen parameters and the rest, if any, are
/// padding that no parameter moves (zero columns; [`AnyProblem`](crate::dynamic::AnyProblem) picks the capacity).
#[derive(Debug, Clone)]
pub struct ArmLoop<const NP: usize> {
    model: Model,
    payload: Option<Payload>,
    uncertain: Vec<Parameter>,
    nominal: [f64; NP],
    /// The model's own dynamic parameters (no payload).
    own: Parameters<f64, MAX_DOF>,
    /// The nominal ones, `π(p_n)`.
    base: Parameters<f64, MAX_DOF>,
    jacobian: ParameterJacobian<MAX_DOF, NP>,
    /// Proportional gain `K_p` (same on every joint).
    pub kp: f64,
    /// Derivative gain `K_d`.
    pub kd: f64,
    /// Initial configuration `q(0)` (the arm starts at rest; one value per joint).
    q0: Vec<f64>,
}

impl<const NP: usize> ArmLoop<NP> {
    /// The closed loop of `model` holding `payload` (if any) with the uncertain parameters
    /// `uncertain` (their nominal values are the model's and the payload's; at most `NP`, the
    /// columns past them are padding), gains `K_p = 100`, `K_d = 10`, starting at rest at
    /// `q0` (one value per joint).
    ///
    /// Errors: the model has more than [`MAX_DOF`] joints, `q0` does not have one value per
    /// joint or is not finite; more than `NP` parameters; a parameter names a body or joint
    /// that does not exist, an index outside `0..10` or `0..3`, a payload parameter without a
    /// payload, or appears twice (also a link mass together with a dynamic parameter of that
    /// link); a nominal mass that is not positive; a payload with a negative or non-finite
    /// value.
    pub fn new(
        model: Model,
        payload: Option<Payload>,
        uncertain: &[Parameter],
        q0: &[f64],
    ) -> Result<Self> {
        model.check_capacity(MAX_DOF)?;
        let n = model.dof();
        crate::error::check_len("initial configuration (one value per joint)", n, q0.len())?;
        crate::error::check_finite("initial configuration", q0)?;
        if uncertain.len() > NP {
            return Err(Error::DimensionMismatch {
                what: "uncertain parameters (more than the sensitivity's columns)",
                expected: NP,
                got: uncertain.len(),
            });
        }
        if let Some(p) = &payload {
            crate::error::check_finite("payload centre of mass", &p.com)?;
            crate::error::check_finite("payload inertia", &p.unit_inertia)?;
            if !(p.mass.is_finite() && p.mass >= 0.0) {
                return Err(Error::OutOfRange {
                    what: "payload mass (must be >= 0)",
                    value: p.mass,
                });
            }
        }
        let model_params = model.parameters::<MAX_DOF>()?;
        let mut nominal = [0.0; NP];
        for (j, par) in uncertain.iter().enumerate() {
            let bad = |what| {
                Err(Error::OutOfRange {
                    what,
                    value: j as f64,
                })
            };
            let body_ok = |i: usize| i < n;
            nominal[j] = match *par {
                Parameter::LinkMass(i) if body_ok(i) => {
                    let m = model.bodies()[i].mass;
                    if m.is_nan() || m <= 0.0 {
                        return Err(Error::OutOfRange {
                            what: "nominal mass of an uncertain link (must be positive)",
                            value: m,
                        });
                    }
                    m
                }
                Parameter::LinkInertial { link, index } if body_ok(link) && index < 10 => {
                    model_params.bodies[link][index]
                }
                Parameter::PayloadMass => match &payload {
                    Some(p) => p.mass,
                    None => return bad("uncertain payload parameter without a payload (index)"),
                },
                Parameter::PayloadCom(a) if a < 3 => match &payload {
                    Some(p) => p.com[a],
                    None => return bad("uncertain payload parameter without a payload (index)"),
                },
                Parameter::Viscous(i) if i < n => model_params.viscous[i],
                Parameter::Coulomb(i) if i < n => model_params.coulomb[i],
                Parameter::Armature(i) if i < n => model_params.armature[i],
                Parameter::ViscousAll | Parameter::CoulombAll => 0.0,
                _ => return bad("uncertain parameter out of range (index)"),
            };
            for other in &uncertain[..j] {
                let clash = match (*par, *other) {
                    (a, b) if a == b => true,
                    (Parameter::LinkMass(i), Parameter::LinkInertial { link, .. })
                    | (Parameter::LinkInertial { link, .. }, Parameter::LinkMass(i)) => i == link,
                    _ => false,
                };
                if clash {
                    return bad("uncertain parameter given twice (index)");
                }
            }
        }
        let mut arm = Self {
            model,
            payload,
            uncertain: uncertain.to_vec(),
            nominal,
            own: model_params,
            base: model_params,
            kp: 100.0,
            kd: 10.0,
            q0: q0.to_vec(),
            jacobian: ParameterJacobian::of(&model_params.cast()),
        };
        arm.base = arm.parameters_at(&nominal);
        let vars: [Dual<NP>; NP] = std::array::from_fn(|j| Dual::variable(nominal[j], j));
        arm.jacobian = ParameterJacobian::of(&arm.parameters_at(&vars));
        Ok(arm)
    }

    /// Its model, payload and uncertain parameters at once.
    pub fn view(&self) -> ArmView<'_> {
        ArmView {
            model: &self.model,
            payload: self.payload.as_ref(),
            uncertain: &self.uncertain,
        }
    }
    /// The rigid-body model (without the payload).
    pub fn model(&self) -> &Model {
        &self.model
    }
    /// The payload, if any.
    pub fn payload(&self) -> Option<&Payload> {
        self.payload.as_ref()
    }
    /// The uncertain parameters, in the order of the sensitivity columns (the first
    /// [`n_uncertain`](Self::n_uncertain) columns; the others are padding).
    pub fn uncertain(&self) -> &[Parameter] {
        &self.uncertain
    }
    /// The number of chosen uncertain parameters (`≤ NP`).
    pub fn n_uncertain(&self) -> usize {
        self.uncertain.len()
    }
    /// The number of joints.
    pub fn dof(&self) -> usize {
        self.model.dof()
    }
    /// The initial configuration `q(0)`.
    pub fn q0(&self) -> &[f64] {
        &self.q0
    }
    /// The nominal dynamic parameters (payload included), in arrays of capacity [`MAX_DOF`].
    pub fn nominal_parameters(&self) -> &Parameters<f64, MAX_DOF> {
        &self.base
    }
    /// The box `p_n ± Δp` with the half-widths `half_width` of the chosen parameters (one
    /// each, in their order), padded to `NP` columns ([`Uncertainty::boxed_padded`]).
    ///
    /// [`Uncertainty::boxed_padded`]: crate::tube::Uncertainty::boxed_padded
    ///
    /// Errors: not one half-width per chosen parameter, or one that is not finite and
    /// positive.
    pub fn uncertainty(&self, half_width: &[f64]) -> Result<crate::tube::Uncertainty<NP>> {
        crate::error::check_len(
            "half-widths (one per uncertain parameter)",
            self.uncertain.len(),
            half_width.len(),
        )?;
        crate::tube::Uncertainty::boxed_padded(self.nominal, half_width)
    }

    /// Checks that every parameter vector of `uncertainty`'s box describes a physical arm:
    /// every body physically consistent ([`is_physically_consistent`], to 1e-12) and no
    /// negative armature or friction, at every vertex. `π(p)` is affine in every parameter but
    /// the payload's, and the payload (a solid of positive mass) is consistent wherever it is,
    /// so by convexity the whole box is then consistent: the Monte Carlo's draws in it are
    /// physical arms. A body that is not consistent at the nominal parameters already is the
    /// model's own choice, not the box's (the paper authors' UR5e,
    /// [`ur5e_paper`](crate::robots::ur::ur5e_paper), gives link 6 an `I_zz` with
    /// `I_xx = I_yy = 0`, which breaks the triangle inequality): such a body is only required
    /// to keep a positive mass at every vertex.
    ///
    /// Errors: [`Error::OutOfRange`] naming the first offending body or joint (its index), or
    /// more than 20 uncertain parameters (2²⁰ vertices).
    pub fn check_uncertainty(&self, uncertainty: &crate::tube::Uncertainty<NP>) -> Result<()> {
        if uncertainty.n_uncertain() > 20 {
            return Err(Error::OutOfRange {
                what: "uncertain parameters for the vertex check (at most 20)",
                value: uncertainty.n_uncertain() as f64,
            });
        }
        if let Some(p) = &self.payload {
            let m_low = self
                .uncertain
                .iter()
                .position(|u| *u == Parameter::PayloadMass)
                .map_or(p.mass, |j| {
                    uncertainty.nominal()[j] - uncertainty.half_width()[j]
                });
            if m_low < 0.0 {
                return Err(Error::OutOfRange {
                    what: "smallest payload mass in the box (must be >= 0)",
                    value: m_low,
                });
            }
        }
        let nominal = self.parameters_at(uncertainty.nominal());
        let own: Vec<bool> = nominal
            .bodies
            .iter()
            .map(|b| is_physically_consistent(b, 1e-12))
            .collect();
        for v in uncertainty.vertices() {
            let params = self.parameters_at(&v);
            for (k, b) in params.bodies.iter().enumerate() {
                let ok = if own[k] {
                    is_physically_consistent(b, 1e-12)
                } else {
                    b[0] > 0.0
                };
                if !ok {
                    return Err(Error::OutOfRange {
                        what: "index of the first body that is not physically consistent (a mass or an inertia that is not positive) at a vertex of the box",
                        value: k as f64,
                    });
                }
            }
            for i in 0..self.dof() {
                if params.armature[i] < 0.0 || params.viscous[i] < 0.0 || params.coulomb[i] < 0.0 {
                    return Err(Error::OutOfRange {
                        what: "index of the first joint with a negative armature or friction at a vertex of the box",
                        value: i as f64,
                    });
                }
            }
        }
        Ok(())
    }

    /// The dynamic parameters `π(p)` of the chain with the payload folded into the last body
    /// (the payload's parameters in the tip frame, `[m, m c, m(U + |c|²1 − c cᵀ)]`, carried to
    /// the last link frame by the tip placement), as scalars `S` so that `p` may be duals.
    pub fn parameters_at<S: Real>(&self, p: &[S; NP]) -> Parameters<S, MAX_DOF> {
        let model = &self.model;
        let mut out: Parameters<S, MAX_DOF> = self.own.cast();
        let (mut pm, mut pc) = match &self.payload {
            Some(pl) => (S::cst(pl.mass), pl.com.map(S::cst)),
            None => (S::zero(), [S::zero(); 3]),
        };
        for (j, par) in self.uncertain.iter().enumerate() {
            match *par {
                Parameter::LinkMass(i) => {
                    let b = &model.bodies()[i];
                    out.bodies[i] = body_parameters(p[j], b.com.map(S::cst), b.inertia.map(S::cst));
                }
                Parameter::LinkInertial { link, index } => out.bodies[link][index] = p[j],
                Parameter::PayloadMass => pm = p[j],
                Parameter::PayloadCom(a) => pc[a] = p[j],
                Parameter::Viscous(i) => out.viscous[i] = p[j],
                Parameter::Coulomb(i) => out.coulomb[i] = p[j],
                Parameter::Armature(i) => out.armature[i] = p[j],
                Parameter::ViscousAll => {
                    for v in &mut out.viscous[..model.dof()] {
                        *v += p[j];
                    }
                }
                Parameter::CoulombAll => {
                    for c in &mut out.coulomb[..model.dof()] {
                        *c += p[j];
                    }
                }
            }
        }
        if let Some(pl) = &self.payload {
            let unit = pl.unit_inertia.map(|v| pm * v);
            let local = body_parameters(pm, pc, unit);
            let carried = transform_parameters(&local, model.tip_placement());
            for k in 0..10 {
                out.bodies[model.dof() - 1][k] += carried[k];
            }
        }
        out
    }
}

/// `[m, m c, I_c + m(|c|²1 − c cᵀ)]` (Pinocchio order) of a body with mass `m`, centre of mass
/// `c` and inertia about it `ic = [xx, xy, xz, yy, yz, zz]`.
fn body_parameters<S: Real>(m: S, c: [S; 3], ic: [S; 6]) -> [S; 10] {
    let c2 = c[0] * c[0] + c[1] * c[1] + c[2] * c[2];
    [
        m,
        m * c[0],
        m * c[1],
        m * c[2],
        ic[0] + m * (c2 - c[0] * c[0]),
        ic[1] - m * c[0] * c[1],
        ic[3] + m * (c2 - c[1] * c[1]),
        ic[2] - m * c[0] * c[2],
        ic[4] - m * c[1] * c[2],
        ic[5] + m * (c2 - c[2] * c[2]),
    ]
}

/// Dynamic parameters about a child frame's origin carried to the parent frame of `x`
/// (linear in `π`): `h' = R h + m t`, `I' = R I Rᵀ + (2 (R h)·t + m|t|²)1 − (R h)tᵀ − t(R h)ᵀ −
/// m t tᵀ`.
fn transform_parameters<S: Real>(pi: &[S; 10], x: &Placement) -> [S; 10] {
    let r = &x.rotation;
    let t = x.translation;
    let m = pi[0];
    let rv = |v: [S; 3]| -> [S; 3] {
        std::array::from_fn(|a| v[0] * r[a][0] + v[1] * r[a][1] + v[2] * r[a][2])
    };
    let rh = rv([pi[1], pi[2], pi[3]]);
    let full = [
        [pi[4], pi[5], pi[7]],
        [pi[5], pi[6], pi[8]],
        [pi[7], pi[8], pi[9]],
    ];
    // R I Rᵀ: rotate the columns, then the rows
    let cols: [[S; 3]; 3] = std::array::from_fn(|k| rv([full[0][k], full[1][k], full[2][k]]));
    let q: [[S; 3]; 3] = std::array::from_fn(|a| rv([cols[0][a], cols[1][a], cols[2][a]]));
    let rt = rh[0] * t[0] + rh[1] * t[1] + rh[2] * t[2];
    let k = rt + rt + m * (t[0] * t[0] + t[1] * t[1] + t[2] * t[2]);
    let c = |a: usize, b: usize| rh[a] * t[b] + rh[b] * t[a] + m * (t[a] * t[b]);
    [
        m,
        rh[0] + m * t[0],
        rh[1] + m * t[1],
        rh[2] + m * t[2],
        q[0][0] + k - c(0, 0),
        q[0][1] - c(0, 1),
        q[1][1] + k - c(1, 1),
        q[0][2] - c(0, 2),
        q[1][2] - c(1, 2),
        q[2][2] + k - c(2, 2),
    ]
}

/// `(q, q̇)` of a state `x = (q, q̇)` of `n` joints, borrowed (a copy of two dual arrays was a
/// memmove per call: 1.5 KB each for the lanes tangent's `Dual<7, Lanes>`). The engine always
/// passes `n_x = 2n` values.
#[inline(always)]
fn split<S>(x: &[S], n: usize) -> (&[S], &[S]) {
    (&x[..n], &x[n..2 * n])
}

impl<const NP: usize> ArmLoop<NP> {
    /// The computed torque (eq. 50) as one inverse-dynamics call on the nominal parameters,
    /// `τ = rnea(q, q̇, v; π(p_n))` with `v = q̈_d + K_p (q_d − q) + K_d (q̇_d − q̇)`; returns
    /// `(τ, v)`.
    #[inline]
    fn computed_torque<S: Real>(
        &self,
        x: &[S],
        r: &RefPoint<'_, S::Re>,
        data: &mut Data<S, MAX_DOF>,
    ) -> ([S; MAX_DOF], [S; MAX_DOF]) {
        let n = self.dof();
        let (q, qd) = split(x, n);
        let mut v = [S::zero(); MAX_DOF];
        for i in 0..n {
            v[i] = (q[i].sub_re(r.y[i]) * (-self.kp) + qd[i].sub_re(r.dy[i]) * (-self.kd))
                .add_re(r.ddy[i]);
        }
        (
            rnea_nominal(&self.model, data, &self.base, q, qd, &v[..n]),
            v,
        )
    }
}

/// What the hand-written tangent keeps between steps.
struct Scratch<T, const NP: usize> {
    data: Data<Dual<NP, T>, MAX_DOF>,
    values: Data<T, MAX_DOF>,
    nominal: Parameters<T, MAX_DOF>,
}

/// The scratch slot: empty until the first step of a rollout fills it.
struct Slot<T, const NP: usize>(Option<Box<Scratch<T, NP>>>);

impl<T, const NP: usize> Default for Slot<T, NP> {
    fn default() -> Self {
        Self(None)
    }
}

impl<const NP: usize> ClosedLoop<NP> for ArmLoop<NP> {
    fn dims(&self) -> Dims {
        let n = self.dof();
        Dims {
            nx: 2 * n,
            nxi: 0,
            nu: n,
            ny: n,
        }
    }
    fn nominal(&self) -> [f64; NP] {
        self.nominal
    }
    fn initial_state(&self, x0: &mut [f64], _xi0: &mut [f64]) {
        let n = self.dof();
        x0[..n].copy_from_slice(&self.q0);
        x0[n..2 * n].fill(0.0);
    }
    #[inline]
    fn plant<S: Scalar>(&self, x: &[S], u: &[S], p: &[S; NP], dx: &mut [S]) {
        let n = self.dof();
        let (q, qd) = split(x, n);
        let params = self.parameters_at(p);
        let mut data = Data::<S, MAX_DOF>::new();
        let qdd = forward_dynamics(&self.model, &mut data, &params, q, qd, &u[..n]);
        dx[..n].copy_from_slice(qd);
        dx[n..2 * n].copy_from_slice(&qdd[..n]);
    }
    #[inline]
    fn control<S: Scalar>(&self, _t: f64, _xi: &[S], x: &[S], r: &RefPoint<'_>, u: &mut [S]) {
        let n = self.dof();
        let mut data = Data::<S, MAX_DOF>::new();
        let (tau, _) = self.computed_torque(x, r, &mut data);
        u[..n].copy_from_slice(&tau[..n]);
    }
    /// docs/DESIGN.md §9.5: at `p = p_n` the computed torque cancels the plant, so `q̈ = v`
    /// for every state and only `∂q̈/∂p = −M⁻¹ Σ (∂τ/∂π)(∂π/∂p)` at `(q, q̇, v)` needs the
    /// model: one backward Newton–Euler pass with the parameter tangents over the
    /// controller's kinematics, one CRBA and one `LDLᵀ` with `NP` right-hand sides.
    #[inline]
    fn closed_loop_tangent<T: Real<Re = T>>(
        &self,
        _t: f64,
        z: &[Dual<NP, T>],
        r: &RefPoint<'_, T>,
        u: &mut [Dual<NP, T>],
        dz: &mut [Dual<NP, T>],
        scratch: &mut TangentScratch,
    ) -> bool {
        let n = self.dof();
        let slot = scratch.get::<Slot<T, NP>>();
        let s = slot.0.get_or_insert_with(|| {
            Box::new(Scratch {
                data: Data::new(),
                values: Data::new(),
                nominal: self.base.cast(),
            })
        });
        let (tau, v) = self.computed_torque(z, r, &mut s.data);
        u[..n].copy_from_slice(&tau[..n]);
        let mut qd = [T::zero(); MAX_DOF];
        let mut vr = [T::zero(); MAX_DOF];
        for i in 0..n {
            qd[i] = z[n + i].re;
            vr[i] = v[i].re;
        }
        let dqdd = forward_dynamics_parameter_derivative(
            &self.model,
            &s.data,
            &mut s.values,
            &s.nominal,
            &self.jacobian,
            &qd[..n],
            &vr[..n],
        )
        .unwrap_or([[T::cst(f64::NAN); NP]; MAX_DOF]);
        dz[..n].copy_from_slice(&z[n..2 * n]);
        for i in 0..n {
            let mut eps = v[i].eps;
            for (e, &d) in eps.iter_mut().zip(&dqdd[i]) {
                *e += d;
            }
            dz[n + i] = Dual::new(v[i].re, eps);
        }
        true
    }
}

/// The sensitivity widths that [`AnyProblem`](crate::dynamic::AnyProblem) compiles. A run-time count of uncertain parameters
/// runs at the smallest that holds it, padded with zero columns
/// ([`Uncertainty::boxed_padded`](crate::tube::Uncertainty::boxed_padded): the same numbers
/// bit for bit as at the exact width, at the cost of the padding's arithmetic). Four and six
/// are exact for the common cases (a payload's mass and centre of mass; the link masses of a
/// 6-joint arm); each width compiles the planner once more, in this crate.
pub const PARAMETER_CAPACITIES: [usize; 4] = [4, 6, 8, 16];

/// The closed loop of `model` with `payload` and the uncertain parameters `uncertain` (with
/// their half-widths) at width `NP`, padded, and its checked box: [`ArmLoop::new`],
/// [`ArmLoop::uncertainty`], [`ArmLoop::check_uncertainty`].
pub(crate) fn padded<const NP: usize>(
    model: Model,
    payload: Option<Payload>,
    uncertain: &[(Parameter, f64)],
    q0: &[f64],
) -> Result<(ArmLoop<NP>, crate::tube::Uncertainty<NP>)> {
    let pars: Vec<Parameter> = uncertain.iter().map(|u| u.0).collect();
    let deltas: Vec<f64> = uncertain.iter().map(|u| u.1).collect();
    let arm = ArmLoop::<NP>::new(model, payload, &pars, q0)?;
    let unc = arm.uncertainty(&deltas)?;
    arm.check_uncertainty(&unc)?;
    Ok((arm, unc))
}

/// The root, every link frame and the tip at configuration `q` as (position, orientation), for
/// drawing the arm ([`crate::record::Recorder::arm`]).
pub fn link_poses(model: &Model, q: &[f64]) -> Vec<(glam::DVec3, glam::DQuat)> {
    std::iter::once((glam::DVec3::ZERO, glam::DQuat::IDENTITY))
        .chain(forward_kinematics(model, q).iter().map(|f| f.pose()))
        .collect()
}

/// The tip position along a rollout and its hyperbox tube half-extents per axis
/// ([`Trajectory::point_tube`](crate::closed_loop::Trajectory::point_tube) of the forward
/// kinematics: the tip's sensitivity `J(q) Π_q`, exact).
pub fn tip_tube<const NP: usize>(
    model: &Model,
    traj: &crate::closed_loop::Trajectory<NP>,
    uncertainty: &crate::tube::Uncertainty<NP>,
) -> (Vec<[f64; 3]>, Vec<[f64; 3]>) {
    traj.point_tube(uncertainty, crate::tube::TubeShape::Hyperbox, |x| {
        tip_pose(model, &x[..model.dof()]).translation
    })
}
