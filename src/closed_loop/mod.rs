//! Closed-loop rollouts with their parameter sensitivity (paper eq. 1–5).
//!
//! A user describes the plant `ẋ = f(x, u, p)` (eq. 1) and a tracking controller with internal
//! state `ξ̇ = g(ξ, x, y_d, p_n)`, `u = h(ξ, x, y_d, p_n)` (eq. 2) once, generic over the scalar,
//! by implementing [`ClosedLoop`]. The engine integrates the stacked closed loop
//! `ż = F(z, p, t)`, `z = (x, ξ)`, `u = H(z, t)` on [`Dual`] numbers whose tangents are seeded
//! with `Π_z(0) = 0` and `∂p/∂p = I`; after each step the tangents of `x`, `ξ` and `u` are the
//! exact derivatives of the *discrete* trajectory,
//! `Π = ∂x/∂p` (eq. 3), `Π_ξ = ∂ξ/∂p` and `Θ = ∂u/∂p` (eq. 4), i.e. the discrete counterpart of
//! the sensitivity ODE (eq. 5). The same code on `f64` is the plain (perturbed) simulator used
//! by the Monte Carlo validation.
//!
//! [`second_order`] is the same rollout on hyper-dual numbers, with the exact Hessians
//! `∂²x/∂p²`, `∂²u/∂p²` of the discrete trajectory.

pub mod second_order;

use crate::ad::dual::{Dual, Lanes, Real, Scalar};
use crate::error::{Error, Result, check_finite, check_len};
use crate::reference::{LaneReference, Reference};

/// Sizes of a closed-loop system.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Dims {
    /// Plant state `x`.
    pub nx: usize,
    /// Controller state `ξ` (0 for a static controller).
    pub nxi: usize,
    /// Inputs `u`.
    pub nu: usize,
    /// Tracked outputs `y_d` (reference dimension).
    pub ny: usize,
}

/// The desired output and its first two time derivatives at one instant, for one candidate
/// (`T = f64`) or for a batch ([`Lanes`]).
#[derive(Debug, Clone, Copy)]
pub struct RefPoint<'a, T = f64> {
    /// `y_d(t)`.
    pub y: &'a [T],
    /// `ẏ_d(t)`.
    pub dy: &'a [T],
    /// `ÿ_d(t)`.
    pub ddy: &'a [T],
}

/// A plant with its tracking controller, written once for any [`Scalar`].
///
/// `NP` is the number of uncertain parameters `p` (the number of dual tangents). The controller
/// uses the nominal parameters `p_n`, which the implementor holds; the plant receives the true
/// `p` (nominal ones seeded as dual variables for the sensitivity, sampled ones in Monte Carlo).
pub trait ClosedLoop<const NP: usize>: Sync {
    /// Sizes of `x`, `ξ`, `u` and `y_d`.
    fn dims(&self) -> Dims;
    /// Nominal parameters `p_n`.
    fn nominal(&self) -> [f64; NP];
    /// Initial plant and controller state `x(0)`, `ξ(0)`.
    fn initial_state(&self, x0: &mut [f64], xi0: &mut [f64]);
    /// Initial sensitivity `Π_z(0) = ∂z(0)/∂p` of the stacked state `z = (x, ξ)`, row-major
    /// (`n_z` rows of `NP`), written into `pi0` (zeros on entry); returns `true` when it wrote
    /// one. The default is the paper's `Π_z(0) = 0` (the initial state does not depend on
    /// `p`) and returns `false`. A receding-horizon cycle that carries the previous plan's
    /// sensitivity over sets it ([`crate::online::StartAt`]).
    fn initial_sensitivity(&self, pi0: &mut [f64]) -> bool {
        let _ = pi0;
        false
    }
    /// Plant (eq. 1): `dx = f(x, u, p)`.
    fn plant<S: Scalar>(&self, x: &[S], u: &[S], p: &[S; NP], dx: &mut [S]);
    /// Controller output (eq. 2): `u = h(ξ, x, y_d, p_n)`.
    fn control<S: Scalar>(&self, t: f64, xi: &[S], x: &[S], r: &RefPoint<'_>, u: &mut [S]);
    /// Controller state derivative (eq. 2): `dξ = g(ξ, x, y_d, p_n)`. The default is for
    /// static controllers (`n_ξ = 0`).
    fn controller_state<S: Scalar>(
        &self,
        _t: f64,
        _xi: &[S],
        _x: &[S],
        _r: &RefPoint<'_>,
        _dxi: &mut [S],
    ) {
    }
    /// Optional hand-written closed-loop tangent (docs/DESIGN.md §9.5), the fast alternative to
    /// automatic differentiation for the sensitivity rollout at `p = p_n` without saturation.
    ///
    /// Given the stacked state `z = (x, ξ)` as duals whose tangents are the rows of
    /// `Π_z = ∂z/∂p`, write the input `u = H(z, t)` with `Θ = ∂u/∂p` into `u` and the closed-loop
    /// right-hand side `ż = F(z, p_n, t)` with its total derivative
    /// `dΠ_z/dt = ∂F/∂z Π_z + ∂F/∂p` into `dz` (eq. 5), exactly as the AD path would compute
    /// them with `p` seeded at `p_n`, and return `true`. The default writes nothing and
    /// returns `false`: no hand tangent, the engine differentiates [`plant`](Self::plant) and
    /// [`control`](Self::control) instead. Selected by [`Tangent::Hand`]; whether a system has
    /// one is found by calling it once ([`has_hand_tangent`]), and every rollout on it checks
    /// the answer of every call, so the capability and the tangent cannot disagree.
    ///
    /// Generic over the value type `T`: `f64` for one candidate, [`Lanes`] for a batch of
    /// candidates scored together (each lane must see the operations of the `f64` case).
    /// `scratch` keeps whatever working memory the tangent wants between the steps of a
    /// rollout (see [`TangentScratch`]), so the hot loop neither allocates nor re-initialises
    /// it.
    fn closed_loop_tangent<T: Real<Re = T>>(
        &self,
        _t: f64,
        _z: &[Dual<NP, T>],
        _r: &RefPoint<'_, T>,
        _u: &mut [Dual<NP, T>],
        _dz: &mut [Dual<NP, T>],
        _scratch: &mut TangentScratch,
    ) -> bool {
        false
    }
    /// Whether the nominal closed loop and its sensitivity are affine in the reference for
    /// every reference (linear error dynamics and `∂f/∂p` linear in `(x, u)`, as for the point
    /// mass), so candidates can be scored by superposition ([`crate::scoring::AffineModel`]). The default is
    /// `false`; a system that says `true` is still verified numerically before that path is
    /// used, and the automatic path choice only tries it for systems that say `true`.
    fn affine_in_reference(&self) -> bool {
        false
    }
}

/// How the sensitivity right-hand side of a nominal rollout is obtained.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Tangent {
    /// Forward-mode automatic differentiation of [`ClosedLoop::plant`] and
    /// [`ClosedLoop::control`] (the oracle; works for every system).
    #[default]
    Automatic,
    /// The system's hand-written [`ClosedLoop::closed_loop_tangent`] (docs/DESIGN.md §9.5).
    Hand,
}

/// Time integration scheme of the closed loop (and so of its sensitivity).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Integrator {
    /// Forward Euler in the paper's ordering (docs/DESIGN.md §6): at sample `i`, `u_i = H(z_i)` and
    /// `Θ_i` come from `Π_i` *before* the update, then `z_{i+1} = z_i + t_s F(z_i)`; the loop
    /// runs over all `N = t_f/t_s + 1` samples, so the terminal sensitivity is `Π_N`, after the
    /// last update (time `t_f + t_s`). This reproduces the authors' numbers.
    Euler,
    /// Classical fourth-order Runge–Kutta with the controller evaluated at every stage; samples
    /// `t_i = i t_s`, `i = 0 … N−1` with `t_{N−1} = t_f`, and the terminal sensitivity is
    /// `Π(t_f)`.
    Rk4,
}

/// The time grid of a rollout.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Grid {
    /// Integrator.
    pub integrator: Integrator,
    /// Time step `t_s`.
    pub ts: f64,
    /// Horizon `t_f`.
    pub tf: f64,
    /// Number of samples `N = t_f/t_s + 1` (recorded `x_i`, `u_i`, `Π_i`, `Θ_i`).
    pub samples: usize,
}

impl Grid {
    /// A grid over `[0, t_f]` with step `t_s`; `t_s` must divide `t_f`.
    pub fn new(integrator: Integrator, ts: f64, tf: f64) -> Result<Self> {
        if !(tf.is_finite() && tf > 0.0) {
            return Err(Error::NonPositiveHorizon { tf });
        }
        if !(ts.is_finite() && ts > 0.0) {
            return Err(Error::NonPositiveStep { ts });
        }
        let steps = (tf / ts).round();
        if steps < 1.0 || ((steps * ts - tf).abs() > 1e-9 * tf) {
            return Err(Error::StepDoesNotDivideHorizon { tf, ts });
        }
        Ok(Self {
            integrator,
            ts,
            tf,
            samples: steps as usize + 1,
        })
    }
    /// Time of sample `i`.
    #[inline]
    pub fn time(&self, i: usize) -> f64 {
        i as f64 * self.ts
    }
    /// Number of integrator steps taken: `N` for [`Integrator::Euler`] (paper ordering),
    /// `N − 1` for [`Integrator::Rk4`].
    pub fn steps(&self) -> usize {
        match self.integrator {
            Integrator::Euler => self.samples,
            Integrator::Rk4 => self.samples - 1,
        }
    }
}

/// Working memory that a hand-written [`ClosedLoop::closed_loop_tangent`] keeps between the
/// steps of a rollout: one value of any type, made by `Default` on first use and then reused
/// (a rigid-body workspace of dual numbers, say, whose zero-fill on every step of the UR
/// arm's lanes tangent was 9 % of the step: measured in docs/history.md). The tangent must overwrite
/// what it reads, as the value carries the previous step's contents. A [`Workspace`] owns
/// one; a clone starts empty.
///
/// ```
/// use sensitivity_tubes::closed_loop::TangentScratch;
/// let mut s = TangentScratch::default();
/// s.get::<[f64; 4]>()[2] = 7.0; // first use: made by Default, then written
/// assert_eq!(s.get::<[f64; 4]>(), &[0.0, 0.0, 7.0, 0.0]); // kept for the next step
/// assert_eq!(*s.get::<u32>(), 0); // another type: a fresh value
/// assert_eq!(s.get::<[f64; 4]>(), &[0.0; 4]);
/// assert_eq!(*s.clone().get::<u32>(), 0);
/// ```
#[derive(Default)]
pub struct TangentScratch(Option<Box<dyn std::any::Any + Send + Sync>>);

impl TangentScratch {
    /// The scratch value of type `D`: the one kept from the previous call, or a new
    /// `D::default()` (also when the previous call asked for another type).
    #[inline]
    pub fn get<D: Default + Send + Sync + 'static>(&mut self) -> &mut D {
        if !self.0.as_ref().is_some_and(|b| b.is::<D>()) {
            self.0 = Some(Box::new(D::default()));
        }
        match self.0.as_mut().and_then(|b| b.downcast_mut::<D>()) {
            Some(d) => d,
            None => unreachable!("the scratch value was just made of this type"),
        }
    }
}

impl Clone for TangentScratch {
    fn clone(&self) -> Self {
        Self::default()
    }
}

impl std::fmt::Debug for TangentScratch {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(if self.0.is_some() {
            "TangentScratch(in use)"
        } else {
            "TangentScratch(empty)"
        })
    }
}

/// Scratch memory of one rollout, reused so the hot loop allocates nothing.
#[derive(Debug, Clone)]
pub struct Workspace<S: Real> {
    dims: Dims,
    scratch: TangentScratch,
    z: Vec<S>,
    zs: Vec<S>,
    k: [Vec<S>; 4],
    u: Vec<S>,
    y: Vec<S::Re>,
    dy: Vec<S::Re>,
    ddy: Vec<S::Re>,
    x0: Vec<f64>,
    xi0: Vec<f64>,
    pi0: Vec<f64>,
}

impl<S: Real> Workspace<S> {
    /// A workspace for a system of the given sizes.
    pub fn new(dims: Dims) -> Self {
        let nz = dims.nx + dims.nxi;
        let zero = S::zero();
        let re = S::Re::zero();
        Self {
            dims,
            scratch: TangentScratch::default(),
            z: vec![zero; nz],
            zs: vec![zero; nz],
            k: std::array::from_fn(|_| vec![zero; nz]),
            u: vec![zero; dims.nu],
            y: vec![re; dims.ny],
            dy: vec![re; dims.ny],
            ddy: vec![re; dims.ny],
            x0: vec![0.0; dims.nx],
            xi0: vec![0.0; dims.nxi],
            pi0: Vec::new(),
        }
    }
    /// Sizes this workspace was made for.
    pub fn dims(&self) -> Dims {
        self.dims
    }
    /// The stacked state `z = (x, ξ)` after the last step.
    pub fn state(&self) -> &[S] {
        &self.z
    }
}

/// What a visitor sees at sample `i`: time, plant state `x_i`, controller state `ξ_i` and
/// input `u_i` (on duals the tangents are the rows of `Π_i`, `Π_ξ,i`, `Θ_i`).
pub struct Sample<'a, S> {
    /// Sample index.
    pub i: usize,
    /// Time `t_i`.
    pub t: f64,
    /// `x_i`.
    pub x: &'a [S],
    /// `ξ_i`.
    pub xi: &'a [S],
    /// `u_i`.
    pub u: &'a [S],
}

/// How the rollout ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// All samples were visited; the terminal state is in the workspace.
    Completed,
    /// The state or input became non-finite at this sample; the rollout stopped there.
    Diverged(usize),
    /// The visitor asked to stop at this sample.
    Stopped(usize),
}

/// Optional input saturation `u_i ← clamp(u_i, lower_i, upper_i)` before the plant, as
/// `(lower, upper)`.
pub type Saturation<'a> = Option<(&'a [f64], &'a [f64])>;

#[inline]
fn saturate<S: Scalar>(u: &mut [S], sat: Saturation<'_>) {
    if let Some((lo, hi)) = sat {
        for ((ui, &l), &h) in u.iter_mut().zip(lo).zip(hi) {
            let v = ui.re();
            if v > h {
                *ui = S::cst(h);
            } else if v < l {
                *ui = S::cst(l);
            }
        }
    }
}

/// The closed loop with the plant on the parameters `p` (the controller nominal) and the input
/// saturated as `sat` says: [`rhs`](Self::rhs) writes the input and the right-hand side.
struct Perturbed<'a, Sys: ?Sized, S, const NP: usize> {
    sys: &'a Sys,
    p: &'a [S; NP],
    sat: Saturation<'a>,
}

impl<Sys: ClosedLoop<NP> + ?Sized, S: Scalar, const NP: usize> Perturbed<'_, Sys, S, NP> {
    #[inline]
    fn rhs(&self, t: f64, z: &[S], r: &RefPoint<'_>, u: &mut [S], dz: &mut [S]) {
        let nx = self.sys.dims().nx;
        let (x, xi) = z.split_at(nx);
        self.sys.control(t, xi, x, r, u);
        saturate(u, self.sat);
        let (dx, dxi) = dz.split_at_mut(nx);
        self.sys.plant(x, u, self.p, dx);
        self.sys.controller_state(t, xi, x, r, dxi);
    }
}

/// The integrator loop shared by every rollout: `eval(t, y, ẏ, ÿ)` evaluates the reference,
/// `rhs(t, z, r, u, dz, scratch)` writes the input and the closed-loop right-hand side at
/// `(t, z)` (`scratch`: the workspace's [`TangentScratch`]); `z` is initialised from
/// `sys.initial_state`. With `stop_nonfinite` a non-finite state or input
/// ends the rollout ([`Outcome::Diverged`]); a batch of lanes runs on instead (one lane's
/// NaN never touches the others) and its visitor tracks finiteness per lane.
fn integrate<const NP: usize, S, Sys, E, F, V>(
    sys: &Sys,
    mut eval: E,
    grid: &Grid,
    ws: &mut Workspace<S>,
    stop_nonfinite: bool,
    mut rhs: F,
    mut visit: V,
) -> Outcome
where
    S: Real,
    Sys: ClosedLoop<NP> + ?Sized,
    E: FnMut(f64, &mut [S::Re], &mut [S::Re], &mut [S::Re]),
    F: FnMut(f64, &[S], &RefPoint<'_, S::Re>, &mut [S], &mut [S], &mut TangentScratch),
    V: FnMut(&Sample<'_, S>) -> bool,
{
    let Dims { nx, .. } = ws.dims;
    let Workspace {
        scratch,
        z,
        zs,
        k,
        u,
        y,
        dy,
        ddy,
        x0,
        xi0,
        pi0,
        ..
    } = ws;
    sys.initial_state(x0, xi0);
    for (zi, &v) in z.iter_mut().zip(x0.iter().chain(xi0.iter())) {
        *zi = S::cst(v);
    }
    pi0.clear();
    pi0.resize(z.len() * NP, 0.0);
    if sys.initial_sensitivity(pi0) {
        for (j, (zi, &v)) in z.iter_mut().zip(x0.iter().chain(xi0.iter())).enumerate() {
            *zi = S::with_tangent(v, &pi0[j * NP..(j + 1) * NP]);
        }
    }
    let ts = grid.ts;
    let n = grid.samples;
    for i in 0..n {
        let t = grid.time(i);
        eval(t, y, dy, ddy);
        let r = RefPoint { y, dy, ddy };
        // u_i = H(z_i): recorded before the update (paper ordering for Euler).
        let [k1, k2, k3, k4] = k;
        rhs(t, z, &r, u, k1, scratch);
        if stop_nonfinite && !(z.iter().all(|v| v.is_finite()) && u.iter().all(|v| v.is_finite())) {
            return Outcome::Diverged(i);
        }
        let (x, xi) = z.split_at(nx);
        if !visit(&Sample { i, t, x, xi, u }) {
            return Outcome::Stopped(i);
        }
        match grid.integrator {
            Integrator::Euler => {
                for (zj, &kj) in z.iter_mut().zip(k1.iter()) {
                    *zj += kj * ts;
                }
            }
            Integrator::Rk4 => {
                if i + 1 == n {
                    break;
                }
                let h = 0.5 * ts;
                eval(t + h, y, dy, ddy);
                let r = RefPoint { y, dy, ddy };
                stage(zs, z, k1, h);
                rhs(t + h, zs, &r, u, k2, scratch);
                stage(zs, z, k2, h);
                rhs(t + h, zs, &r, u, k3, scratch);
                eval(t + ts, y, dy, ddy);
                let r = RefPoint { y, dy, ddy };
                stage(zs, z, k3, ts);
                rhs(t + ts, zs, &r, u, k4, scratch);
                let c = ts / 6.0;
                for ((zj, (&a, &b)), (&d, &e)) in z
                    .iter_mut()
                    .zip(k1.iter().zip(k2.iter()))
                    .zip(k3.iter().zip(k4.iter()))
                {
                    *zj += (a + (b + d) * 2.0 + e) * c;
                }
            }
        }
    }
    if !stop_nonfinite || z.iter().all(|v| v.is_finite()) {
        Outcome::Completed
    } else {
        Outcome::Diverged(n)
    }
}

/// An RK4 stage's state `z_s = z + h k` (a loop over zipped slices: no bounds checks).
#[inline(always)]
fn stage<S: Real>(zs: &mut [S], z: &[S], k: &[S], h: f64) {
    for ((s, &zj), &kj) in zs.iter_mut().zip(z.iter()).zip(k.iter()) {
        *s = zj + kj * h;
    }
}

/// Roll the closed loop out along `reference` with true parameters `p` (plant) and the
/// controller's nominal ones, calling `visit` at every sample (eq. 1–2, and on duals eq. 3–5).
///
/// `visit` returns `false` to stop early. Non-finite states or inputs end the rollout with
/// [`Outcome::Diverged`], so a diverging candidate never produces garbage downstream.
pub fn simulate<const NP: usize, S, Sys, R, V>(
    sys: &Sys,
    reference: &R,
    p: &[S; NP],
    grid: &Grid,
    saturation: Saturation<'_>,
    ws: &mut Workspace<S>,
    visit: V,
) -> Outcome
where
    S: Scalar,
    Sys: ClosedLoop<NP> + ?Sized,
    R: Reference + ?Sized,
    V: FnMut(&Sample<'_, S>) -> bool,
{
    integrate(
        sys,
        |t, y: &mut [f64], dy: &mut [f64], ddy: &mut [f64]| reference.eval(t, y, dy, ddy),
        grid,
        ws,
        true,
        {
            let closed = Perturbed {
                sys,
                p,
                sat: saturation,
            };
            move |t, z, r, u, dz, _| closed.rhs(t, z, r, u, dz)
        },
        visit,
    )
}

/// The nominal rollout (`p = p_n`, no saturation) with its sensitivity, the tangents obtained
/// as `tangent` says: by AD (the same as [`simulate`] with [`seed_parameters`]) or by the
/// system's hand-written [`ClosedLoop::closed_loop_tangent`]. Both give the same numbers up
/// to round-off (checked in the tests to 1e-12).
///
/// Errors: [`Error::Unsupported`] when [`Tangent::Hand`] is asked of a system without one.
pub(crate) fn simulate_nominal<const NP: usize, Sys, R, V>(
    sys: &Sys,
    reference: &R,
    grid: &Grid,
    tangent: Tangent,
    ws: &mut Workspace<Dual<NP>>,
    visit: V,
) -> Result<Outcome>
where
    Sys: ClosedLoop<NP> + ?Sized,
    R: Reference + ?Sized,
    V: FnMut(&Sample<'_, Dual<NP>>) -> bool,
{
    Ok(match tangent {
        Tangent::Automatic => {
            let p = seed_parameters(&sys.nominal());
            simulate(sys, reference, &p, grid, None, ws, visit)
        }
        Tangent::Hand => {
            let mut provided = true;
            let out = integrate(
                sys,
                |t, y: &mut [f64], dy: &mut [f64], ddy: &mut [f64]| reference.eval(t, y, dy, ddy),
                grid,
                ws,
                true,
                |t, z, r, u, dz, scratch| {
                    provided &= sys.closed_loop_tangent(t, z, r, u, dz, scratch);
                },
                visit,
            );
            if !provided {
                return Err(NO_HAND_TANGENT);
            }
            out
        }
    })
}

const NO_HAND_TANGENT: Error = Error::Unsupported {
    what: "a hand-written closed-loop tangent",
};

/// `Ok` unless `tangent` is [`Tangent::Hand`] and `sys` has no hand tangent
/// ([`Error::Unsupported`]): the check of every entry point that takes a [`Tangent`].
pub(crate) fn check_tangent<const NP: usize, Sys: ClosedLoop<NP> + ?Sized>(
    sys: &Sys,
    tangent: Tangent,
) -> Result<()> {
    if tangent == Tangent::Hand && !has_hand_tangent(sys) {
        return Err(NO_HAND_TANGENT);
    }
    Ok(())
}

/// Whether `sys` provides a hand-written [`ClosedLoop::closed_loop_tangent`], found by calling
/// it once at the initial state with a reference at rest at the origin (its answer is the
/// capability; rollouts on [`Tangent::Hand`] check the answer of every call again).
pub fn has_hand_tangent<const NP: usize, Sys: ClosedLoop<NP> + ?Sized>(sys: &Sys) -> bool {
    let d = sys.dims();
    let (mut x0, mut xi0) = (vec![0.0; d.nx], vec![0.0; d.nxi]);
    sys.initial_state(&mut x0, &mut xi0);
    let z: Vec<Dual<NP>> = x0
        .iter()
        .chain(&xi0)
        .map(|&v| Dual::new(v, [0.0; NP]))
        .collect();
    let zero = vec![0.0; d.ny];
    let r = RefPoint {
        y: &zero,
        dy: &zero,
        ddy: &zero,
    };
    let mut u = vec![Dual::<NP>::zero(); d.nu];
    let mut dz = vec![Dual::<NP>::zero(); z.len()];
    sys.closed_loop_tangent(0.0, &z, &r, &mut u, &mut dz, &mut TangentScratch::default())
}

/// The nominal rollout with sensitivity of [`LANES`](crate::ad::dual::LANES) candidates at once,
/// one per lane of `reference`, on the system's hand-written tangent
/// ([`ClosedLoop::closed_loop_tangent`] with `T = Lanes`): every lane computes what
/// the nominal rollout with [`Tangent::Hand`] ([`rollout_with`]) computes for its candidate, bit for bit, with
/// the arithmetic running across candidates in SIMD registers.
///
/// A non-finite lane does not stop the batch (nor touch the other lanes): the rollout always
/// runs to the end and the visitor sees every sample, so it must check finiteness per lane.
///
/// Errors: [`Error::Unsupported`] for a system without a hand-written tangent.
pub fn simulate_nominal_lanes<const NP: usize, Sys, V>(
    sys: &Sys,
    reference: &LaneReference,
    grid: &Grid,
    ws: &mut Workspace<Dual<NP, Lanes>>,
    visit: V,
) -> Result<Outcome>
where
    Sys: ClosedLoop<NP> + ?Sized,
    V: FnMut(&Sample<'_, Dual<NP, Lanes>>) -> bool,
{
    check_len("reference outputs", sys.dims().ny, reference.ny())?;
    let mut provided = true;
    let out = integrate(
        sys,
        |t, y: &mut [Lanes], dy: &mut [Lanes], ddy: &mut [Lanes]| reference.eval(t, y, dy, ddy),
        grid,
        ws,
        false,
        |t, z, r, u, dz, scratch| {
            provided &= sys.closed_loop_tangent(t, z, r, u, dz, scratch);
        },
        visit,
    );
    if !provided {
        return Err(NO_HAND_TANGENT);
    }
    Ok(out)
}

/// The parameters `p_n` as dual variables: value `p_n,j`, tangent `e_j` (the seed `∂p/∂p = I`).
pub fn seed_parameters<const NP: usize>(nominal: &[f64; NP]) -> [Dual<NP>; NP] {
    std::array::from_fn(|j| Dual::variable(nominal[j], j))
}

/// A whole rollout with its sensitivity, stored sample by sample (row-major, flat).
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory<const NP: usize> {
    /// Sizes.
    pub dims: Dims,
    /// Sample times `t_i`.
    pub t: Vec<f64>,
    /// `x_i` (`N × n_x`).
    pub x: Vec<f64>,
    /// `ξ_i` (`N × n_ξ`).
    pub xi: Vec<f64>,
    /// `u_i` (`N × n_u`).
    pub u: Vec<f64>,
    /// `Π_i = ∂x_i/∂p` (`N × n_x` rows of `NP`).
    pub pi: Vec<[f64; NP]>,
    /// `Π_ξ,i` (`N × n_ξ` rows of `NP`).
    pub pi_xi: Vec<[f64; NP]>,
    /// `Θ_i = ∂u_i/∂p` (`N × n_u` rows of `NP`).
    pub theta: Vec<[f64; NP]>,
    /// Terminal state after the last step (see [`Integrator`]).
    pub x_final: Vec<f64>,
    /// Terminal sensitivity `Π(t_f)` (`n_x` rows), the objective's argument.
    pub pi_final: Vec<[f64; NP]>,
}

impl<const NP: usize> Trajectory<NP> {
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.t.len()
    }
    /// True when empty.
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }
    /// `u_i`.
    pub fn u_at(&self, i: usize) -> &[f64] {
        let nu = self.dims.nu;
        &self.u[i * nu..(i + 1) * nu]
    }
    /// A point of the robot along the rollout with its tube: `point` maps the state `x_i`,
    /// on dual numbers whose tangents are the rows of `Π_i`, to a 3D point (the mass's
    /// position, an arm's tip by its forward kinematics), so its tangents are the point's
    /// sensitivity `∂c/∂x · Π_i` exactly; returns the point per sample and its tube's radius
    /// per axis under `shape` (eq. 8–10 on those rows).
    pub fn point_tube<F>(
        &self,
        uncertainty: &crate::tube::Uncertainty<NP>,
        shape: crate::tube::TubeShape,
        point: F,
    ) -> (Vec<[f64; 3]>, Vec<[f64; 3]>)
    where
        F: Fn(&[Dual<NP>]) -> [Dual<NP>; 3],
    {
        (0..self.len())
            .map(|i| {
                let x: Vec<Dual<NP>> = self
                    .x_at(i)
                    .iter()
                    .zip(self.pi_at(i))
                    .map(|(&v, row)| Dual::new(v, *row))
                    .collect();
                let c = point(&x);
                (
                    std::array::from_fn(|a| c[a].re),
                    std::array::from_fn(|a| uncertainty.radius(shape, &c[a].eps)),
                )
            })
            .unzip()
    }
    /// `x_i`.
    pub fn x_at(&self, i: usize) -> &[f64] {
        let nx = self.dims.nx;
        &self.x[i * nx..(i + 1) * nx]
    }
    /// Rows of `Θ_i`.
    pub fn theta_at(&self, i: usize) -> &[[f64; NP]] {
        let nu = self.dims.nu;
        &self.theta[i * nu..(i + 1) * nu]
    }
    /// Rows of `Π_i`.
    pub fn pi_at(&self, i: usize) -> &[[f64; NP]] {
        let nx = self.dims.nx;
        &self.pi[i * nx..(i + 1) * nx]
    }
}

/// Roll out the nominal closed loop (`p = p_n`) with sensitivity and store everything.
///
/// Errors: [`Error::DimensionMismatch`] if the reference does not have `n_y` outputs,
/// [`Error::Diverged`] if the closed loop blows up.
pub fn rollout<const NP: usize, Sys, R>(
    sys: &Sys,
    reference: &R,
    grid: &Grid,
) -> Result<Trajectory<NP>>
where
    Sys: ClosedLoop<NP> + ?Sized,
    R: Reference + ?Sized,
{
    rollout_with(sys, reference, grid, Tangent::Automatic)
}

/// [`rollout`] with the tangents obtained as `tangent` says: by AD, or by the system's hand-written
/// tangent ([`ClosedLoop::closed_loop_tangent`], docs/DESIGN.md §9.5), bit for bit the same rollout.
pub fn rollout_with<const NP: usize, Sys, R>(
    sys: &Sys,
    reference: &R,
    grid: &Grid,
    tangent: Tangent,
) -> Result<Trajectory<NP>>
where
    Sys: ClosedLoop<NP> + ?Sized,
    R: Reference + ?Sized,
{
    let dims = sys.dims();
    check_len("reference outputs", dims.ny, reference.ny())?;
    let nominal = sys.nominal();
    check_finite("nominal parameters", &nominal)?;
    let mut ws = Workspace::<Dual<NP>>::new(dims);
    let n = grid.samples;
    let mut tr = Trajectory {
        dims,
        t: Vec::with_capacity(n),
        x: Vec::with_capacity(n * dims.nx),
        xi: Vec::with_capacity(n * dims.nxi),
        u: Vec::with_capacity(n * dims.nu),
        pi: Vec::with_capacity(n * dims.nx),
        pi_xi: Vec::with_capacity(n * dims.nxi),
        theta: Vec::with_capacity(n * dims.nu),
        x_final: Vec::new(),
        pi_final: Vec::new(),
    };
    let out = simulate_nominal(sys, reference, grid, tangent, &mut ws, |s| {
        tr.t.push(s.t);
        for v in s.x {
            tr.x.push(v.re);
            tr.pi.push(v.eps);
        }
        for v in s.xi {
            tr.xi.push(v.re);
            tr.pi_xi.push(v.eps);
        }
        for v in s.u {
            tr.u.push(v.re);
            tr.theta.push(v.eps);
        }
        true
    })?;
    match out {
        Outcome::Completed => {}
        Outcome::Diverged(i) | Outcome::Stopped(i) => return Err(Error::Diverged { sample: i }),
    }
    for v in &ws.state()[..dims.nx] {
        tr.x_final.push(v.re);
        tr.pi_final.push(v.eps);
    }
    Ok(tr)
}

/// A simulated run's states and inputs, flat (`N × n_x`, `N × n_u`): the buffers
/// [`simulate_perturbed`] fills, reused from run to run.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Rollout {
    /// `x_i`, row-major.
    pub x: Vec<f64>,
    /// `u_i`, row-major.
    pub u: Vec<f64>,
}

/// Simulate the closed loop on `f64` with true parameters `p` (controller still nominal),
/// storing `x_i` and `u_i` in `out` (cleared first). Used by the Monte Carlo validation.
pub fn simulate_perturbed<const NP: usize, Sys, R>(
    sys: &Sys,
    reference: &R,
    p: &[f64; NP],
    grid: &Grid,
    saturation: Saturation<'_>,
    ws: &mut Workspace<f64>,
    out: &mut Rollout,
) -> Outcome
where
    Sys: ClosedLoop<NP> + ?Sized,
    R: Reference + ?Sized,
{
    out.x.clear();
    out.u.clear();
    simulate(sys, reference, p, grid, saturation, ws, |s| {
        out.x.extend_from_slice(s.x);
        out.u.extend_from_slice(s.u);
        true
    })
}

impl std::str::FromStr for Integrator {
    type Err = Error;
    /// `euler` or `rk4`.
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "euler" => Ok(Integrator::Euler),
            "rk4" => Ok(Integrator::Rk4),
            _ => Err(Error::Unsupported {
                what: "integrator (euler or rk4)",
            }),
        }
    }
}
