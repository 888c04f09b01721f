//! Reference trajectories `y_d(t)` with pinned boundary conditions (docs/DESIGN.md §4).
//!
//! One clamped B-spline of degree `d` with `n` control points per output, in normalised time
//! `τ = t/t_f ∈ [0, 1]`. With `n = d + 1` it is the Bézier curve of degree `d`: the same
//! function space as the authors' degree-`d` monomials in absolute time, but well scaled.
//! Position, velocity and acceleration at `τ = 0` depend only on the first three control
//! points, and at `τ = 1` only on the last three, so six control points per output are fixed
//! by the boundary conditions and the remaining `n − 6` are the **free coordinates** a planner
//! samples (3 per output for degree-8 Bézier curves: 9 for the mass, as in the paper).

use std::cell::RefCell;
use std::sync::Arc;

use crate::ad::dual::{Lanes, Real};
use crate::error::{Error, Result, check_finite, check_len};
use nalgebra::{DMatrix, DVector};

/// A desired output trajectory: `y_d(t)`, `ẏ_d(t)`, `ÿ_d(t)`.
pub trait Reference: Sync {
    /// Number of outputs `n_y`.
    fn ny(&self) -> usize;
    /// Evaluate position, velocity and acceleration at time `t` (each of length `n_y`).
    fn eval(&self, t: f64, y: &mut [f64], dy: &mut [f64], ddy: &mut [f64]);
}

/// Position, velocity and acceleration of every output at one end of the trajectory.
#[derive(Debug, Clone, PartialEq)]
pub struct Boundary {
    /// `y`.
    pub y: Vec<f64>,
    /// `ẏ`.
    pub dy: Vec<f64>,
    /// `ÿ`.
    pub ddy: Vec<f64>,
}

impl Boundary {
    /// At rest at `y`: zero velocity and acceleration.
    pub fn rest(y: &[f64]) -> Self {
        Self {
            y: y.to_vec(),
            dy: vec![0.0; y.len()],
            ddy: vec![0.0; y.len()],
        }
    }
}

/// Clamped, uniform B-spline basis of degree `d` with `n` functions on `[0, 1]`.
#[derive(Debug, Clone, PartialEq)]
pub struct SplineBasis {
    degree: usize,
    n: usize,
    knots: Vec<f64>,
}

impl SplineBasis {
    /// Basis of degree `degree ≥ 2` with `n ≥ max(degree + 1, 6)` functions.
    pub fn new(degree: usize, n: usize) -> Result<Self> {
        if degree < 2 {
            return Err(Error::OutOfRange {
                what: "spline degree (needs >= 2 for accelerations)",
                value: degree as f64,
            });
        }
        if n < degree + 1 || n < 6 {
            return Err(Error::OutOfRange {
                what: "number of control points (needs >= degree + 1 and >= 6)",
                value: n as f64,
            });
        }
        let inner = n - degree - 1;
        let mut knots = vec![0.0; degree + 1];
        knots.extend((1..=inner).map(|i| i as f64 / (inner + 1) as f64));
        knots.extend(std::iter::repeat_n(1.0, degree + 1));
        Ok(Self { degree, n, knots })
    }
    /// Degree `d`.
    pub fn degree(&self) -> usize {
        self.degree
    }
    /// Number of basis functions (control points per output).
    pub fn len(&self) -> usize {
        self.n
    }
    /// Always false (a basis has at least 6 functions).
    pub fn is_empty(&self) -> bool {
        false
    }
    /// True for a single Bézier segment (`n = d + 1`).
    pub fn is_bezier(&self) -> bool {
        self.n == self.degree + 1
    }
    /// Knot vector.
    pub fn knots(&self) -> &[f64] {
        &self.knots
    }

    /// The `d + 1` non-zero basis functions at `τ` and their first two derivatives with respect
    /// to `τ` (NURBS Book, A2.2/A2.3). Returns the index of the first non-zero function;
    /// `out[k][r]` is the `k`-th derivative of function `first + r`. `τ` is clamped to [0, 1].
    pub fn eval_nonzero(&self, tau: f64, out: &mut [[f64; 3]]) -> usize {
        let p = self.degree;
        debug_assert!(out.len() > p);
        let tau = tau.clamp(0.0, 1.0);
        let u = &self.knots;
        // span: u[s] <= tau < u[s+1], with the last span closed at tau = 1.
        let mut s = p;
        while s + 1 < self.n && tau >= u[s + 1] {
            s += 1;
        }
        // ndu[j][r]: basis values (upper triangle) and knot differences (lower), as in A2.3.
        const MAXP: usize = 16;
        assert!(p < MAXP, "spline degree above 15 is not supported");
        let mut ndu = [[0.0f64; MAXP]; MAXP];
        let mut left = [0.0f64; MAXP];
        let mut right = [0.0f64; MAXP];
        ndu[0][0] = 1.0;
        for j in 1..=p {
            left[j] = tau - u[s + 1 - j];
            right[j] = u[s + j] - tau;
            let mut saved = 0.0;
            for r in 0..j {
                ndu[j][r] = right[r + 1] + left[j - r];
                let temp = ndu[r][j - 1] / ndu[j][r];
                ndu[r][j] = saved + right[r + 1] * temp;
                saved = left[j - r] * temp;
            }
            ndu[j][j] = saved;
        }
        for j in 0..=p {
            out[j][0] = ndu[j][p];
        }
        let nd = 2.min(p);
        let mut a = [[0.0f64; MAXP]; 2];
        for r in 0..=p {
            let (mut s1, mut s2) = (0usize, 1usize);
            a[0][0] = 1.0;
            for k in 1..=nd {
                let mut d = 0.0;
                let rk = r as isize - k as isize;
                let pk = p - k;
                if r >= k {
                    a[s2][0] = a[s1][0] / ndu[pk + 1][rk as usize];
                    d = a[s2][0] * ndu[rk as usize][pk];
                }
                let j1 = if rk >= -1 { 1 } else { (-rk) as usize };
                let j2 = if (r as isize - 1) <= pk as isize {
                    k - 1
                } else {
                    p - r
                };
                for j in j1..=j2 {
                    let idx = (rk + j as isize) as usize;
                    a[s2][j] = (a[s1][j] - a[s1][j - 1]) / ndu[pk + 1][idx];
                    d += a[s2][j] * ndu[idx][pk];
                }
                if r <= pk {
                    a[s2][k] = -a[s1][k - 1] / ndu[pk + 1][r];
                    d += a[s2][k] * ndu[r][pk];
                }
                out[r][k] = d;
                std::mem::swap(&mut s1, &mut s2);
            }
            let mut f = p as f64;
            for k in 1..=nd {
                out[r][k] *= f;
                f *= (p - k) as f64;
            }
        }
        s - p
    }

    /// Greville abscissae `τ_j = (u_{j+1} + … + u_{j+d}) / d`, one per control point.
    pub fn greville(&self) -> Vec<f64> {
        (0..self.n)
            .map(|j| self.knots[j + 1..=j + self.degree].iter().sum::<f64>() / self.degree as f64)
            .collect()
    }
}

/// Tables kept per thread by [`BasisTable::shared`] (a table of a 5 s horizon at 2.5 ms is
/// 430 kB).
pub const SHARED_TABLES: usize = 4;

/// The non-zero basis functions (and derivatives) tabulated on a uniform time grid
/// `t_j = j · step`, shared by every candidate of a planner (the basis does not depend on the
/// control points).
#[derive(Debug, Clone, PartialEq)]
pub struct BasisTable {
    step: f64,
    width: usize,
    first: Vec<usize>,
    vals: Vec<[f64; 3]>,
}

impl BasisTable {
    /// Tabulate `basis` over `[0, t_f]` at times `j · step`, `j = 0 … round(t_f/step)`.
    pub fn new(basis: &SplineBasis, tf: f64, step: f64) -> Result<Self> {
        if !(step.is_finite() && step > 0.0) {
            return Err(Error::NonPositiveStep { ts: step });
        }
        let n = (tf / step).round() as usize + 1;
        let width = basis.degree() + 1;
        let mut first = Vec::with_capacity(n);
        let mut vals = vec![[0.0; 3]; n * width];
        for j in 0..n {
            let f = basis.eval_nonzero(j as f64 * step / tf, &mut vals[j * width..(j + 1) * width]);
            first.push(f);
        }
        Ok(Self {
            step,
            width,
            first,
            vals,
        })
    }
    /// [`BasisTable::new`], shared: the last [`SHARED_TABLES`] tables made on this thread are
    /// kept and handed out again for the same basis, horizon and step. A table is a pure
    /// function of those, so this only saves time (the receding-horizon cycles of one window
    /// length, [`crate::online`], tabulate their basis once instead of twice per cycle).
    pub fn shared(basis: &SplineBasis, tf: f64, step: f64) -> Result<Arc<Self>> {
        type Key = (usize, usize, u64, u64);
        thread_local! {
            static CACHE: RefCell<Vec<(Key, Arc<BasisTable>)>> = const { RefCell::new(Vec::new()) };
        }
        let key = (basis.degree, basis.n, tf.to_bits(), step.to_bits());
        let hit = CACHE.with(|c| {
            let mut c = c.borrow_mut();
            let i = c.iter().position(|(k, _)| *k == key)?;
            let entry = c.remove(i);
            let table = entry.1.clone();
            c.push(entry);
            Some(table)
        });
        if let Some(table) = hit {
            return Ok(table);
        }
        let table = Arc::new(Self::new(basis, tf, step)?);
        CACHE.with(|c| {
            let mut c = c.borrow_mut();
            if c.len() == SHARED_TABLES {
                c.remove(0);
            }
            c.push((key, table.clone()));
        });
        Ok(table)
    }
    #[inline]
    fn lookup(&self, t: f64) -> Option<(usize, &[[f64; 3]])> {
        if t < 0.0 {
            return None;
        }
        let j = (t / self.step + 0.5) as usize;
        if (j as f64 * self.step - t).abs() > 1e-9 * self.step {
            return None;
        }
        let f = *self.first.get(j)?;
        Some((f, &self.vals[j * self.width..(j + 1) * self.width]))
    }
}

/// A clamped B-spline reference, one curve per output, over `[0, t_f]`.
#[derive(Debug, Clone, PartialEq)]
pub struct SplineReference {
    basis: SplineBasis,
    tf: f64,
    ny: usize,
    /// Control points, output-major: `ctrl[o * n + j]`.
    ctrl: Vec<f64>,
    table: Option<Arc<BasisTable>>,
}

impl SplineReference {
    /// A reference from explicit control points (`n_y × n`, output-major).
    pub fn new(basis: SplineBasis, tf: f64, ny: usize, ctrl: Vec<f64>) -> Result<Self> {
        if !(tf.is_finite() && tf > 0.0) {
            return Err(Error::NonPositiveHorizon { tf });
        }
        if ny == 0 {
            return Err(Error::Zero {
                what: "number of outputs",
            });
        }
        check_len("control points", ny * basis.len(), ctrl.len())?;
        check_finite("control points", &ctrl)?;
        Ok(Self {
            basis,
            tf,
            ny,
            ctrl,
            table: None,
        })
    }
    /// Use a precomputed basis table for evaluations at its grid times (others are computed
    /// directly); the values agree with direct evaluation up to round-off in `τ`.
    pub(crate) fn with_table(mut self, table: Arc<BasisTable>) -> Self {
        self.table = Some(table);
        self
    }
    /// The basis.
    pub fn basis(&self) -> &SplineBasis {
        &self.basis
    }
    /// Horizon `t_f`.
    pub fn tf(&self) -> f64 {
        self.tf
    }
    /// All control points, output-major.
    pub fn control_points(&self) -> &[f64] {
        &self.ctrl
    }
    /// Mutable control points (the planner overwrites the free ones in place).
    pub(crate) fn control_points_mut(&mut self) -> &mut [f64] {
        &mut self.ctrl
    }

    /// The same curve on `[t0, t_f]` only, re-expressed exactly as a curve of its own over the
    /// horizon `t_f − t0` (its time `t' = t − t0`): what a receding-horizon planner warm-starts
    /// from. For a Bézier curve this is de Casteljau subdivision at `τ0 = t0 / t_f`: the right
    /// part's control points are `c'_j = b_j^{(d−j)}(τ0)`, the `j`-th point of level `d − j`
    /// of the de Casteljau triangle, and the new curve equals the old one (values and every
    /// derivative in absolute time) up to round-off.
    ///
    /// Errors: `t0` outside `[0, t_f)` ([`Error::OutOfRange`]), or a B-spline with interior
    /// knots ([`Error::Unsupported`]; it would need knot insertion).
    pub fn tail(&self, t0: f64) -> Result<Self> {
        if !(t0.is_finite() && (0.0..self.tf).contains(&t0)) {
            return Err(Error::OutOfRange {
                what: "start of the remaining interval (must be in [0, t_f))",
                value: t0,
            });
        }
        if !self.basis.is_bezier() {
            return Err(Error::Unsupported {
                what: "restriction of a B-spline with interior knots (Bezier only)",
            });
        }
        let n = self.basis.len();
        let tau = t0 / self.tf;
        let mut ctrl = Vec::with_capacity(self.ctrl.len());
        let mut b = vec![0.0; n];
        for o in 0..self.ny {
            b.copy_from_slice(&self.ctrl[o * n..(o + 1) * n]);
            // level r of the triangle overwrites b[j] for j < n − r; the right part's point j
            // is b_j at level d − j, which the loop below leaves in place at index j
            let mut right = vec![0.0; n];
            right[n - 1] = b[n - 1];
            for r in 1..n {
                for j in 0..n - r {
                    b[j] = (1.0 - tau) * b[j] + tau * b[j + 1];
                }
                right[n - 1 - r] = b[n - 1 - r];
            }
            ctrl.extend_from_slice(&right);
        }
        Self::new(self.basis.clone(), self.tf - t0, self.ny, ctrl)
    }

    /// The same curve on `[0, t1]` only, as a curve of its own over `t1` (de Casteljau
    /// subdivision at `τ1 = t1 / t_f`, the left part: `c'_j = b_0^{(j)}(τ1)`), exact to
    /// round-off; with [`tail`](Self::tail) any sub-interval of a Bézier curve.
    ///
    /// Errors: `t1` outside `(0, t_f]` ([`Error::OutOfRange`]), or a B-spline with interior
    /// knots ([`Error::Unsupported`]).
    pub fn head(&self, t1: f64) -> Result<Self> {
        if !(t1.is_finite() && t1 > 0.0 && t1 <= self.tf) {
            return Err(Error::OutOfRange {
                what: "end of the interval (must be in (0, t_f])",
                value: t1,
            });
        }
        if !self.basis.is_bezier() {
            return Err(Error::Unsupported {
                what: "restriction of a B-spline with interior knots (Bezier only)",
            });
        }
        let n = self.basis.len();
        let tau = t1 / self.tf;
        let mut ctrl = Vec::with_capacity(self.ctrl.len());
        let mut b = vec![0.0; n];
        for o in 0..self.ny {
            b.copy_from_slice(&self.ctrl[o * n..(o + 1) * n]);
            ctrl.push(b[0]);
            for r in 1..n {
                for j in 0..n - r {
                    b[j] = (1.0 - tau) * b[j] + tau * b[j + 1];
                }
                ctrl.push(b[0]);
            }
        }
        Self::new(self.basis.clone(), t1, self.ny, ctrl)
    }

    /// A degree-`d` Bézier curve from the authors' absolute-time monomial coefficients,
    /// `y_o(t) = Σ_k a_{o,k} t^{d−k}` (**descending** powers, `d + 1` per output). Exact:
    /// with `b_k = a_k t_f^k` (ascending in `τ`), the Bernstein control points are
    /// `c_j = Σ_{k≤j} C(j,k)/C(d,k) b_k`.
    pub fn from_monomials(coefficients: &[Vec<f64>], tf: f64) -> Result<Self> {
        let ny = coefficients.len();
        if ny == 0 {
            return Err(Error::Zero {
                what: "number of outputs",
            });
        }
        let m = coefficients[0].len();
        if m < 7 {
            return Err(Error::OutOfRange {
                what: "monomial degree (needs >= 6 for pinned boundaries)",
                value: m as f64 - 1.0,
            });
        }
        let d = m - 1;
        let basis = SplineBasis::new(d, d + 1)?;
        let mut ctrl = Vec::with_capacity(ny * m);
        for c in coefficients {
            check_len("monomial coefficients per output", m, c.len())?;
            check_finite("monomial coefficients", c)?;
            let b: Vec<f64> = (0..=d).map(|k| c[d - k] * tf.powi(k as i32)).collect();
            for j in 0..=d {
                ctrl.push((0..=j).map(|k| binom(j, k) / binom(d, k) * b[k]).sum());
            }
        }
        Self::new(basis, tf, ny, ctrl)
    }

    /// The curve as absolute-time monomials, descending powers (the authors' convention), one
    /// list per output; `None` for a B-spline with interior knots (piecewise polynomial).
    pub fn to_monomials(&self) -> Option<Vec<Vec<f64>>> {
        if !self.basis.is_bezier() {
            return None;
        }
        let d = self.basis.degree;
        let n = self.basis.n;
        Some(
            (0..self.ny)
                .map(|o| {
                    let c = &self.ctrl[o * n..(o + 1) * n];
                    let b: Vec<f64> = (0..=d)
                        .map(|k| {
                            binom(d, k)
                                * (0..=k)
                                    .map(|j| {
                                        let s = if (k - j) % 2 == 0 { 1.0 } else { -1.0 };
                                        s * binom(k, j) * c[j]
                                    })
                                    .sum::<f64>()
                        })
                        .collect();
                    (0..=d)
                        .rev()
                        .map(|k| b[k] / self.tf.powi(k as i32))
                        .collect()
                })
                .collect(),
        )
    }

    /// The control points that make the curve of `basis` pass through `f` at the Greville
    /// abscissae; exact (to round-off) when `f` lies in the spline space, e.g. a polynomial of
    /// degree ≤ `d`. `f(τ, out)` writes the `n_y` outputs at `τ`.
    pub fn interpolate(
        basis: SplineBasis,
        tf: f64,
        ny: usize,
        f: impl Fn(f64, &mut [f64]),
    ) -> Result<Self> {
        let n = basis.len();
        let g = basis.greville();
        let mut a = DMatrix::<f64>::zeros(n, n);
        let mut vals = vec![[0.0; 3]; basis.degree() + 1];
        let mut rhs = DMatrix::<f64>::zeros(n, ny);
        let mut out = vec![0.0; ny];
        for (i, &tau) in g.iter().enumerate() {
            let first = basis.eval_nonzero(tau, &mut vals);
            for (r, v) in vals.iter().enumerate() {
                a[(i, first + r)] = v[0];
            }
            f(tau, &mut out);
            for o in 0..ny {
                rhs[(i, o)] = out[o];
            }
        }
        let sol = a.lu().solve(&rhs).ok_or(Error::NonFinite {
            what: "interpolation system",
        })?;
        let mut ctrl = vec![0.0; ny * n];
        for o in 0..ny {
            for j in 0..n {
                ctrl[o * n + j] = sol[(j, o)];
            }
        }
        Self::new(basis, tf, ny, ctrl)
    }
}

impl Reference for SplineReference {
    fn ny(&self) -> usize {
        self.ny
    }
    #[inline]
    fn eval(&self, t: f64, y: &mut [f64], dy: &mut [f64], ddy: &mut [f64]) {
        self.eval_points(&self.ctrl, t, y, dy, ddy);
    }
}

impl SplineReference {
    /// [`Reference::eval`] for control points `ctrl` of this shape (`f64`, or one lane per
    /// candidate): the basis from the table at its grid times, else computed.
    #[inline(always)]
    fn eval_points<T: Real>(&self, ctrl: &[T], t: f64, y: &mut [T], dy: &mut [T], ddy: &mut [T]) {
        if let Some((first, vals)) = self.table.as_ref().and_then(|tb| tb.lookup(t)) {
            self.combine(ctrl, first, vals, y, dy, ddy);
        } else {
            let mut buf = [[0.0; 3]; 16];
            let first = self.basis.eval_nonzero(t / self.tf, &mut buf);
            self.combine(ctrl, first, &buf, y, dy, ddy);
        }
    }
    /// `y = Σ_j N_j(τ) c_j` and its time derivatives from the non-zero basis values.
    #[inline(always)]
    fn combine<T: Real>(
        &self,
        ctrl: &[T],
        first: usize,
        vals: &[[f64; 3]],
        y: &mut [T],
        dy: &mut [T],
        ddy: &mut [T],
    ) {
        let (s1, s2) = (1.0 / self.tf, 1.0 / (self.tf * self.tf));
        let n = self.basis.n;
        let p = self.basis.degree;
        for o in 0..self.ny {
            let c = &ctrl[o * n + first..o * n + first + p + 1];
            let (mut a, mut b, mut e) = (T::zero(), T::zero(), T::zero());
            for (&cj, v) in c.iter().zip(vals) {
                a += cj * v[0];
                b += cj * v[1];
                e += cj * v[2];
            }
            y[o] = a;
            dy[o] = b * s1;
            ddy[o] = e * s2;
        }
    }
}

/// [`LANES`](crate::ad::LANES) references of one [`SplineReference`] shape (same basis, horizon and basis
/// table), one per lane, evaluated together: lane `l` gets exactly the numbers
/// [`SplineReference::eval`] gives for its own control points (same operations in the same
/// order), so a batch of candidates sees the references the one-by-one path sees.
#[derive(Debug, Clone, PartialEq)]
pub struct LaneReference {
    curve: SplineReference,
    /// Control points, output-major, one lane per candidate.
    ctrl: Vec<Lanes>,
}

impl LaneReference {
    /// Every lane set to `curve` (whose basis table, if any, is shared).
    pub fn new(curve: SplineReference) -> Self {
        let ctrl = curve.ctrl.iter().map(|&c| Lanes::splat(c)).collect();
        Self { curve, ctrl }
    }
    /// Number of outputs.
    pub fn ny(&self) -> usize {
        self.curve.ny
    }
    /// Set lane `lane` to the control points `ctrl` (output-major, as
    /// [`SplineReference::control_points`]). Panics if `lane ≥ LANES` or on a length mismatch.
    pub(crate) fn set_lane(&mut self, lane: usize, ctrl: &[f64]) {
        assert_eq!(ctrl.len(), self.ctrl.len(), "control points of a lane");
        for (c, &v) in self.ctrl.iter_mut().zip(ctrl) {
            c.0[lane] = v;
        }
    }
    /// Position, velocity and acceleration of every output at time `t`, per lane.
    #[inline]
    pub fn eval(&self, t: f64, y: &mut [Lanes], dy: &mut [Lanes], ddy: &mut [Lanes]) {
        self.curve.eval_points(&self.ctrl, t, y, dy, ddy);
    }
}

/// A family of references sharing basis, horizon and boundary conditions, parametrised by
/// their free control points (the planner's decision vector).
#[derive(Debug, Clone, PartialEq)]
pub struct CurveFamily {
    basis: SplineBasis,
    tf: f64,
    ny: usize,
    /// The three first and three last control points per output, fixed by the boundaries.
    ends: Vec<[f64; 6]>,
    start: Boundary,
    end: Boundary,
}

impl CurveFamily {
    /// Curves of `basis` over `[0, t_f]` that start at `start` and end at `end` (positions,
    /// velocities and accelerations, pinned by construction).
    pub fn new(basis: SplineBasis, tf: f64, start: &Boundary, end: &Boundary) -> Result<Self> {
        if !(tf.is_finite() && tf > 0.0) {
            return Err(Error::NonPositiveHorizon { tf });
        }
        let ny = start.y.len();
        if ny == 0 {
            return Err(Error::Zero {
                what: "number of outputs",
            });
        }
        for b in [start, end] {
            check_len("boundary positions", ny, b.y.len())?;
            check_len("boundary velocities", ny, b.dy.len())?;
            check_len("boundary accelerations", ny, b.ddy.len())?;
            check_finite("boundary conditions", &b.y)?;
            check_finite("boundary conditions", &b.dy)?;
            check_finite("boundary conditions", &b.ddy)?;
        }
        let p = basis.degree();
        let n = basis.len();
        let mut v0 = vec![[0.0; 3]; p + 1];
        let mut v1 = vec![[0.0; 3]; p + 1];
        basis.eval_nonzero(0.0, &mut v0);
        let f1 = basis.eval_nonzero(1.0, &mut v1);
        debug_assert_eq!(f1 + p + 1, n);
        let mut ends = Vec::with_capacity(ny);
        for o in 0..ny {
            // start: lower-triangular in (c0, c1, c2); derivatives in τ = t_f × time derivative.
            let ys = [start.y[o], start.dy[o] * tf, start.ddy[o] * tf * tf];
            let c0 = ys[0] / v0[0][0];
            let c1 = (ys[1] - v0[0][1] * c0) / v0[1][1];
            let c2 = (ys[2] - v0[0][2] * c0 - v0[1][2] * c1) / v0[2][2];
            // end: upper-triangular in (c_{n-1}, c_{n-2}, c_{n-3}).
            let ye = [end.y[o], end.dy[o] * tf, end.ddy[o] * tf * tf];
            let (a, b, c) = (p, p - 1, p - 2);
            let e2 = ye[0] / v1[a][0];
            let e1 = (ye[1] - v1[a][1] * e2) / v1[b][1];
            let e0 = (ye[2] - v1[a][2] * e2 - v1[b][2] * e1) / v1[c][2];
            ends.push([c0, c1, c2, e0, e1, e2]);
        }
        Ok(Self {
            basis,
            tf,
            ny,
            ends,
            start: start.clone(),
            end: end.clone(),
        })
    }
    /// The basis.
    pub fn basis(&self) -> &SplineBasis {
        &self.basis
    }
    /// Horizon.
    pub fn tf(&self) -> f64 {
        self.tf
    }
    /// Boundary conditions at `t = 0` and `t = t_f`.
    pub fn boundaries(&self) -> (&Boundary, &Boundary) {
        (&self.start, &self.end)
    }
    /// Outputs.
    pub fn ny(&self) -> usize {
        self.ny
    }
    /// Free coordinates per output (`n − 6`).
    pub fn free_per_output(&self) -> usize {
        self.basis.len() - 6
    }
    /// Length of the decision vector (`n_y (n − 6)`).
    pub fn n_free(&self) -> usize {
        self.ny * self.free_per_output()
    }
    /// Write the full control points for free coordinates `free` (output-major) into `ctrl`.
    pub fn fill(&self, free: &[f64], ctrl: &mut [f64]) {
        let n = self.basis.len();
        let m = self.free_per_output();
        for o in 0..self.ny {
            let c = &mut ctrl[o * n..(o + 1) * n];
            let e = &self.ends[o];
            c[..3].copy_from_slice(&e[..3]);
            c[n - 3..].copy_from_slice(&e[3..]);
            c[3..n - 3].copy_from_slice(&free[o * m..(o + 1) * m]);
        }
    }
    /// The reference for free coordinates `free`.
    pub fn curve(&self, free: &[f64]) -> Result<SplineReference> {
        check_len("free coordinates", self.n_free(), free.len())?;
        check_finite("free coordinates", free)?;
        let mut ctrl = vec![0.0; self.ny * self.basis.len()];
        self.fill(free, &mut ctrl);
        SplineReference::new(self.basis.clone(), self.tf, self.ny, ctrl)
    }
    /// The free coordinates of a curve of this family (its middle control points).
    pub fn free_of(&self, curve: &SplineReference) -> Result<Vec<f64>> {
        let n = self.basis.len();
        check_len("control points", self.ny * n, curve.control_points().len())?;
        let c = curve.control_points();
        Ok((0..self.ny)
            .flat_map(|o| c[o * n + 3..o * n + n - 3].iter().copied())
            .collect())
    }

    /// The authors' initial guess: per output the **minimum-norm** degree-`d` monomial
    /// coefficients (absolute time) meeting the six boundary conditions, via the
    /// pseudo-inverse, represented in this family's basis. Returns its free coordinates.
    pub fn min_norm_guess(&self) -> Result<Vec<f64>> {
        let d = self.basis.degree();
        let mono = min_norm_monomials(d, self.tf, &self.start, &self.end)?;
        let bez = SplineReference::from_monomials(&mono, self.tf)?;
        if self.basis.is_bezier() {
            return self.free_of(&bez);
        }
        let ny = self.ny;
        let tf = self.tf;
        let curve = SplineReference::interpolate(self.basis.clone(), tf, ny, |tau, out| {
            let (mut dy, mut ddy) = (vec![0.0; ny], vec![0.0; ny]);
            bez.eval(tau * tf, out, &mut dy, &mut ddy);
        })?;
        self.free_of(&curve)
    }
}

/// Minimum-norm monomial coefficients (absolute time, **descending** powers, `d + 1` per
/// output) of degree-`d` polynomials meeting position, velocity and acceleration at `t = 0`
/// and `t = t_f`: `a = A⁺ b` with `A` the 6 × (d+1) boundary-condition matrix.
pub fn min_norm_monomials(
    d: usize,
    tf: f64,
    start: &Boundary,
    end: &Boundary,
) -> Result<Vec<Vec<f64>>> {
    if d < 5 {
        return Err(Error::OutOfRange {
            what: "polynomial degree (needs >= 5 for six boundary conditions)",
            value: d as f64,
        });
    }
    let ny = start.y.len();
    let mut a = DMatrix::<f64>::zeros(6, d + 1);
    // column c ↔ power d − c
    for c in 0..=d {
        let k = (d - c) as i32;
        let kf = k as f64;
        let pw = |t: f64, e: i32| if e < 0 { 0.0 } else { t.powi(e) };
        for (row, t) in [(0usize, 0.0f64), (3, tf)] {
            a[(row, c)] = if k == 0 { 1.0 } else { pw(t, k) };
            a[(row + 1, c)] = if k >= 1 { kf * pw(t, k - 1) } else { 0.0 };
            a[(row + 2, c)] = if k >= 2 {
                kf * (kf - 1.0) * pw(t, k - 2)
            } else {
                0.0
            };
        }
    }
    let pinv = a.pseudo_inverse(1e-14).map_err(|_| Error::NonFinite {
        what: "boundary-condition pseudo-inverse",
    })?;
    Ok((0..ny)
        .map(|o| {
            let b = DVector::from_vec(vec![
                start.y[o],
                start.dy[o],
                start.ddy[o],
                end.y[o],
                end.dy[o],
                end.ddy[o],
            ]);
            (&pinv * b).iter().copied().collect()
        })
        .collect())
}

fn binom(n: usize, k: usize) -> f64 {
    (0..k).fold(1.0, |acc, i| acc * (n - i) as f64 / (i + 1) as f64)
}
