//! Universal Robots arms (paper Sec. IV-B, eq. 49–50) with a computed-torque controller.
//!
//! Two shipped models (standard DH, base = DH frame 0, `tool0` = DH frame 6, gravity
//! `(0, 0, −9.81)`; see [`chain`](crate::rbd::dh) for the conventions):
//!
//! * [`ur10e`]: the real UR10e — Universal Robots' "DH parameters for calculations of
//!   kinematics and dynamics" page (DH rows, masses, centres of mass) and the full inertia
//!   tensors of `UniversalRobots/Universal_Robots_ROS2_Description`, `config/ur10e/
//!   physical_parameters.yaml` (Sep 2024), expressed about the centre of mass in DH-frame-`i`
//!   axes. Checked against Pinocchio 4.1 (`tests/data/ur10e_pinocchio_reference.json`).
//! * [`ur5e_paper`]: the model the paper's authors actually simulate — the UR5e DH rows,
//!   masses and centres of mass with point-mass links (every inertia tensor zero except link
//!   6, `Izz = 2·10⁻⁴ kg m²`, which keeps `M` non-singular).
//!
//! The closed loop [`UrArm`] (state `x = (q, q̇) ∈ R¹²`, input `τ ∈ R⁶`, uncertain `p` = the
//! six link masses):
//!
//! * plant: `q̈ = M(q, p)⁻¹ (τ − C(q, q̇, p) q̇ − g(q, p))`;
//! * controller (eq. 50 as in the authors' code, with `C·q̇` where the paper prints `C·q̃̇`):
//!   `τ = M(q, p_n)(q̈_d + K_p (q_d − q) + K_d (q̇_d − q̇)) + C(q, q̇, p_n) q̇ + g(q, p_n)`,
//!   evaluated as one inverse-dynamics call `rnea(q, q̇, q̈_d + K_p q̃ + K_d q̃̇, p_n)`;
//!   `K_p = 100`, `K_d = 10`.
//!
//! The paper's problem on these arms is [`crate::paper::ur`].

use std::f64::consts::FRAC_PI_2;

use crate::ad::dual::{Dual, Real, Scalar};
use crate::closed_loop::{ClosedLoop, Dims, RefPoint, TangentScratch};
use crate::error::{Error, Result};
use crate::tube::Uncertainty;

use crate::rbd::dh::{
    ChainData, Link, SerialChain, forward_dynamics, forward_dynamics_implicit,
    forward_dynamics_mass_derivative_after_rnea, rnea,
};

/// The UR10e as published by Universal Robots (see the module docs for the sources).
///
/// | joint | a | d | α | mass | CoM (frame i) |
/// |---|---|---|---|---|---|
/// | 1 | 0 | 0.1807 | π/2 | 7.369 | (0.021, 0, 0.027) |
/// | 2 | −0.6127 | 0 | 0 | 13.051 | (0.38, 0, 0.158) |
/// | 3 | −0.57155 | 0 | 0 | 3.989 | (0.24, 0, 0.068) |
/// | 4 | 0 | 0.17415 | π/2 | 2.1 | (0, 0.007, 0.018) |
/// | 5 | 0 | 0.11985 | −π/2 | 1.98 | (0, 0.007, 0.018) |
/// | 6 | 0 | 0.11655 | 0 | 0.615 | (0, 0, −0.026) |
///
/// with the full inertia tensors about the centres of mass. `g(q = 0) = [0, −121.29, −39.30,
/// 0, 0, 0]` Nm.
pub fn ur10e() -> SerialChain {
    let l = |a, d, alpha, mass, com, inertia| Link {
        a,
        d,
        alpha,
        mass,
        com,
        inertia,
    };
    SerialChain::new(vec![
        l(
            0.0,
            0.1807,
            FRAC_PI_2,
            7.369,
            [0.021, 0.0, 0.027],
            [0.03408, 0.00002, -0.00425, 0.03529, 0.00008, 0.02156],
        ),
        l(
            -0.6127,
            0.0,
            0.0,
            13.051,
            [0.38, 0.0, 0.158],
            [0.02814, 0.00005, -0.01561, 0.77068, 0.00002, 0.76943],
        ),
        l(
            -0.57155,
            0.0,
            0.0,
            3.989,
            [0.24, 0.0, 0.068],
            [0.01014, 0.00008, 0.00916, 0.30928, 0.0, 0.30646],
        ),
        l(
            0.0,
            0.17415,
            FRAC_PI_2,
            2.1,
            [0.0, 0.007, 0.018],
            [0.00296, -0.00001, 0.0, 0.00222, -0.00024, 0.00258],
        ),
        l(
            0.0,
            0.11985,
            -FRAC_PI_2,
            1.98,
            [0.0, 0.007, 0.018],
            [0.00296, -0.00001, 0.0, 0.00222, -0.00024, 0.00258],
        ),
        l(
            0.0,
            0.11655,
            0.0,
            0.615,
            [0.0, 0.0, -0.026],
            [0.00040, 0.0, 0.0, 0.00041, 0.0, 0.00034],
        ),
    ])
}

/// The UR5e model of the authors' code: UR5e DH rows, masses and centres of mass with
/// point-mass links (all inertia tensors zero except link 6, `Izz = 2·10⁻⁴ kg m²`).
///
/// | joint | a | d | α | mass | CoM (frame i) |
/// |---|---|---|---|---|---|
/// | 1 | 0 | 0.1625 | π/2 | 3.761 | (0, −0.02561, 0.00193) |
/// | 2 | −0.425 | 0 | 0 | 8.058 | (0.2125, 0, 0.11336) |
/// | 3 | −0.3922 | 0 | 0 | 2.846 | (0.15, 0, 0.0265) |
/// | 4 | 0 | 0.1333 | π/2 | 1.37 | (0, −0.0018, 0.01634) |
/// | 5 | 0 | 0.0997 | −π/2 | 1.3 | (0, 0.0018, 0.01634) |
/// | 6 | 0 | 0.0996 | 0 | 0.365 | (0, 0, −0.001159) |
pub fn ur5e_paper() -> SerialChain {
    let l = |a, d, alpha, mass, com| Link {
        a,
        d,
        alpha,
        mass,
        com,
        inertia: [0.0; 6],
    };
    let mut links = vec![
        l(0.0, 0.1625, FRAC_PI_2, 3.761, [0.0, -0.02561, 0.00193]),
        l(-0.425, 0.0, 0.0, 8.058, [0.2125, 0.0, 0.11336]),
        l(-0.3922, 0.0, 0.0, 2.846, [0.15, 0.0, 0.0265]),
        l(0.0, 0.1333, FRAC_PI_2, 1.37, [0.0, -0.0018, 0.01634]),
        l(0.0, 0.0997, -FRAC_PI_2, 1.3, [0.0, 0.0018, 0.01634]),
        l(0.0, 0.0996, 0.0, 0.365, [0.0, 0.0, -0.001159]),
    ];
    links[5].inertia[5] = 0.0002;
    SerialChain::new(links)
}

/// Rated joint torques of the UR10e in Nm (`config/ur10e/joint_limits.yaml`).
pub const UR10E_EFFORT: [f64; 6] = [330.0, 330.0, 150.0, 54.0, 54.0, 54.0];
/// Rated joint torques of the UR5e in Nm (`config/ur5e/joint_limits.yaml`).
pub const UR5E_EFFORT: [f64; 6] = [150.0, 150.0, 150.0, 28.0, 28.0, 28.0];
/// A six-joint arm with its computed-torque controller (closed loop of paper eq. 49–50).
#[derive(Debug, Clone, PartialEq)]
pub struct UrArm {
    model: SerialChain,
    nominal: [f64; 6],
    /// Proportional gain `K_p` (same on every joint).
    pub kp: f64,
    /// Derivative gain `K_d`.
    pub kd: f64,
    /// Initial configuration `q(0)` (the arm starts at rest).
    pub q0: [f64; 6],
    /// Differentiate the plant's forward dynamics by the implicit-function theorem
    /// ([`forward_dynamics_implicit`]) instead of
    /// through the factorisation: same sensitivities up to round-off, fewer dual operations.
    /// Off by default (the generic path is the reference). First order only: on
    /// [`HyperDual`](crate::ad::hyperdual::HyperDual) numbers the gradients stay exact but the
    /// Hessians do not (keep it off for [`crate::closed_loop::second_order`]).
    pub implicit_dynamics: bool,
}

impl UrArm {
    /// The closed loop of `model` (six links; its masses are the nominal `p_n`) with gains
    /// `K_p = 100`, `K_d = 10`, starting at rest at `q0`.
    ///
    /// Errors: the model does not have six valid links (see [`SerialChain::validate`]), or `q0`
    /// is not finite.
    pub fn new(model: SerialChain, q0: [f64; 6]) -> Result<Self> {
        model.validate(6)?;
        if !q0.iter().all(|v| v.is_finite()) {
            return Err(Error::NonFinite {
                what: "initial configuration",
            });
        }
        let nominal = model.masses::<6>()?;
        Ok(Self {
            model,
            nominal,
            kp: 100.0,
            kd: 10.0,
            q0,
            implicit_dynamics: false,
        })
    }
    /// The rigid-body model (nominal masses in its links).
    pub fn model(&self) -> &SerialChain {
        &self.model
    }
}

impl UrArm {
    /// The computed torque (eq. 50) as one inverse-dynamics call,
    /// `τ = rnea(q, q̇, v, p_n)` with `v = q̈_d + K_p (q_d − q) + K_d (q̇_d − q̇)`; returns `(τ, v)`.
    #[inline]
    fn computed_torque<S: Real>(
        &self,
        x: &[S],
        r: &RefPoint<'_, S::Re>,
        data: &mut ChainData<S, 6>,
    ) -> ([S; 6], [S; 6]) {
        let (q, qd) = split6(x);
        // plain loops, not `array::from_fn`: on `Dual<6, Lanes>` it was not inlined and cost a
        // call per element (2 % of a lanes profile)
        let mut v = [S::zero(); 6];
        for i in 0..6 {
            v[i] = (q[i].sub_re(r.y[i]) * (-self.kp) + qd[i].sub_re(r.dy[i]) * (-self.kd))
                .add_re(r.ddy[i]);
        }
        (rnea(&self.model, data, &q, &qd, &v, &self.nominal), v)
    }
}

#[inline(always)]
fn split6<S: Real>(x: &[S]) -> ([S; 6], [S; 6]) {
    let (mut q, mut qd) = ([S::zero(); 6], [S::zero(); 6]);
    q.copy_from_slice(&x[..6]);
    qd.copy_from_slice(&x[6..12]);
    (q, qd)
}

impl ClosedLoop<6> for UrArm {
    fn dims(&self) -> Dims {
        Dims {
            nx: 12,
            nxi: 0,
            nu: 6,
            ny: 6,
        }
    }
    fn nominal(&self) -> [f64; 6] {
        self.nominal
    }
    fn initial_state(&self, x0: &mut [f64], _xi0: &mut [f64]) {
        x0[..6].copy_from_slice(&self.q0);
        x0[6..12].fill(0.0);
    }
    #[inline]
    fn plant<S: Scalar>(&self, x: &[S], u: &[S], p: &[S; 6], dx: &mut [S]) {
        let (q, qd) = split6(x);
        let mut tau = [S::zero(); 6];
        tau.copy_from_slice(&u[..6]);
        let mut data = ChainData::<S, 6>::new();
        let qdd = if self.implicit_dynamics {
            forward_dynamics_implicit(&self.model, &mut data, &q, &qd, &tau, p)
        } else {
            forward_dynamics(&self.model, &mut data, &q, &qd, &tau, p)
        };
        dx[..6].copy_from_slice(&qd);
        dx[6..12].copy_from_slice(&qdd);
    }
    #[inline]
    fn control<S: Scalar>(&self, _t: f64, _xi: &[S], x: &[S], r: &RefPoint<'_>, u: &mut [S]) {
        let mut data = ChainData::<S, 6>::new();
        let (tau, _) = self.computed_torque(x, r, &mut data);
        u[..6].copy_from_slice(&tau);
    }
    /// docs/DESIGN.md §9.5: at `p = p_n` the computed torque cancels the plant, so `q̈ = v =
    /// q̈_d + K_p q̃ + K_d q̃̇` for every state, `∂q̈/∂x = (−K_p, −K_d)` is constant and only
    /// `∂q̈/∂p = −M⁻¹ Y(q, q̇, v)` needs the model (on `f64`,
    /// `dh::forward_dynamics_mass_derivative_after_rnea`, reusing the controller's RNEA). The input `τ` and `Θ` come from the controller's
    /// RNEA on duals, as on the generic path; the dual forward dynamics of the plant is gone.
    #[inline]
    fn closed_loop_tangent<T: Real<Re = T>>(
        &self,
        _t: f64,
        z: &[Dual<6, T>],
        r: &RefPoint<'_, T>,
        u: &mut [Dual<6, T>],
        dz: &mut [Dual<6, T>],
        scratch: &mut TangentScratch,
    ) -> bool {
        // the controller's RNEA on duals gives τ and Θ (as `control` does) ...  The dual
        // workspace is kept between steps (every field it reads is rewritten first): its 25 kB
        // zero-fill per step was 9 % of a lanes step (measured in docs/history.md).
        let (data, values) = scratch.get::<(ChainData<Dual<6, T>, 6>, ChainData<T, 6>)>();
        let (tau, v) = self.computed_torque(z, r, data);
        u[..6].copy_from_slice(&tau);
        // ... and its forward pass, on values, the plant's ∂q̈/∂m = −M⁻¹Y(q, q̇, v)
        let dqdd =
            forward_dynamics_mass_derivative_after_rnea(&self.model, data, values, &self.nominal)
                .unwrap_or([[T::cst(f64::NAN); 6]; 6]);
        dz[..6].copy_from_slice(&z[6..12]);
        for i in 0..6 {
            let mut eps = v[i].eps;
            for (e, &d) in eps.iter_mut().zip(&dqdd[i]) {
                *e += d;
            }
            dz[6 + i] = Dual::new(v[i].re, eps);
        }
        true
    }
}

/// The flange position along a rollout and its hyperbox tube half-extents per axis
/// ([`Trajectory::point_tube`](crate::closed_loop::Trajectory::point_tube) of the DH forward
/// kinematics: the flange's sensitivity `J(q) Π_q`, exact).
pub fn flange_tube(
    arm: &UrArm,
    traj: &crate::closed_loop::Trajectory<6>,
    uncertainty: &Uncertainty<6>,
) -> (Vec<[f64; 3]>, Vec<[f64; 3]>) {
    traj.point_tube(uncertainty, crate::tube::TubeShape::Hyperbox, |x| {
        let q: [Dual<6>; 6] = std::array::from_fn(|j| x[j]);
        crate::rbd::dh::forward_kinematics(arm.model(), &q)[5].translation
    })
}

/// The base and the six DH frames at configuration `q` as (position, orientation), for
/// drawing the arm.
pub fn link_poses(arm: &UrArm, q: &[f64; 6]) -> Vec<(glam::DVec3, glam::DQuat)> {
    let frames = crate::rbd::dh::forward_kinematics(arm.model(), q);
    std::iter::once((glam::DVec3::ZERO, glam::DQuat::IDENTITY))
        .chain(frames.iter().map(|f| f.pose()))
        .collect()
}
