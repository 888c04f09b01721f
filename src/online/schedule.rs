//! The references in force over time ([`Schedule`]) and the closed loop started at a measured
//! state ([`StartAt`]), on which a cycle's problem is posed.

use crate::closed_loop::{ClosedLoop, Dims, RefPoint, TangentScratch};
use crate::error::{Error, Result};
use crate::reference::{BasisTable, Boundary, Reference, SplineReference};
use crate::{Dual, Real};

/// A closed loop started at a given state and time: the system `inner` whose time `t = 0` is
/// the absolute time `t0`, started at `(x0, ξ0)`. The planning problem of one replanning
/// cycle is posed on it; everything else (plant, controller, hand tangent, affinity) is the
/// inner system's.
#[derive(Debug, Clone, PartialEq)]
pub struct StartAt<Sys> {
    /// The closed loop.
    pub inner: Sys,
    /// Absolute time of the local `t = 0` (s).
    pub t0: f64,
    /// Plant state at `t0`.
    pub x0: Vec<f64>,
    /// Controller state at `t0`.
    pub xi0: Vec<f64>,
    /// Sensitivity `Π_z(t0)` carried over (row-major, `n_z × NP`), or empty for `Π_z = 0`.
    pub pi0: Vec<f64>,
}

impl<Sys: ClosedLoop<NP>, const NP: usize> ClosedLoop<NP> for StartAt<Sys> {
    fn dims(&self) -> Dims {
        self.inner.dims()
    }
    fn nominal(&self) -> [f64; NP] {
        self.inner.nominal()
    }
    fn initial_state(&self, x0: &mut [f64], xi0: &mut [f64]) {
        x0.copy_from_slice(&self.x0);
        xi0.copy_from_slice(&self.xi0);
    }
    fn initial_sensitivity(&self, pi0: &mut [f64]) -> bool {
        if self.pi0.len() == pi0.len() {
            pi0.copy_from_slice(&self.pi0);
            true
        } else {
            false
        }
    }
    #[inline]
    fn plant<S: crate::Scalar>(&self, x: &[S], u: &[S], p: &[S; NP], dx: &mut [S]) {
        self.inner.plant(x, u, p, dx);
    }
    #[inline]
    fn control<S: crate::Scalar>(&self, t: f64, xi: &[S], x: &[S], r: &RefPoint<'_>, u: &mut [S]) {
        self.inner.control(t + self.t0, xi, x, r, u);
    }
    #[inline]
    fn controller_state<S: crate::Scalar>(
        &self,
        t: f64,
        xi: &[S],
        x: &[S],
        r: &RefPoint<'_>,
        dxi: &mut [S],
    ) {
        self.inner.controller_state(t + self.t0, xi, x, r, dxi);
    }
    #[inline]
    fn closed_loop_tangent<T: Real<Re = T>>(
        &self,
        t: f64,
        z: &[Dual<NP, T>],
        r: &RefPoint<'_, T>,
        u: &mut [Dual<NP, T>],
        dz: &mut [Dual<NP, T>],
        scratch: &mut TangentScratch,
    ) -> bool {
        self.inner
            .closed_loop_tangent(t + self.t0, z, r, u, dz, scratch)
    }
    fn affine_in_reference(&self) -> bool {
        self.inner.affine_in_reference()
    }
}

/// The references in force over time: segment `k` starts at absolute time `start_k` and is
/// evaluated at `t − start_k` (clamped to its end beyond it), until the next one starts.
#[derive(Debug, Clone)]
pub struct Schedule {
    segments: Vec<(f64, SplineReference)>,
}

impl Schedule {
    /// A schedule of one reference from `t = 0`.
    pub fn new(first: SplineReference) -> Self {
        Self {
            segments: vec![(0.0, first)],
        }
    }
    /// A schedule of one reference from `t = 0` that carries the scorers' basis tables at half
    /// the grid step `ts` ([`BasisTable::shared`]): the true loop, the prediction and the
    /// switch guard evaluate the references in force at grid times and half steps, and the
    /// tables spare them de Boor's algorithm at every step.
    pub fn tabled(first: SplineReference, ts: f64) -> Result<Self> {
        Ok(Self::new(tabled(first, ts)?))
    }
    /// `reference` takes over at absolute time `start` (> 0), replacing every segment that
    /// starts at or after it.
    pub fn push(&mut self, start: f64, reference: SplineReference) -> Result<()> {
        if !(start.is_finite() && start > 0.0) {
            return Err(Error::OutOfRange {
                what: "start of a new reference (must be after 0)",
                value: start,
            });
        }
        self.segments.retain(|s| s.0 < start);
        self.segments.push((start, reference));
        Ok(())
    }
    /// The reference in force on `[t0, t1]` as one curve of `basis` over `t1 − t0`: exact (de
    /// Casteljau subdivision) when one Bézier segment covers the interval, else the
    /// interpolant at the Greville abscissae (exact for pieces of degree ≤ the basis').
    pub fn piece(&self, t0: f64, t1: f64, basis: &crate::SplineBasis) -> Result<SplineReference> {
        let (s, r) = self.at(t0);
        let next = self
            .segments
            .iter()
            .find(|x| x.0 > t0)
            .map_or(f64::INFINITY, |x| x.0);
        let end = s + r.tf();
        if t1 <= next.min(end) + 1e-12 && r.basis().is_bezier() && basis == r.basis() {
            let tail = r.tail(t0 - s)?;
            if (end - t1).abs() <= 1e-9 * end.max(1.0) {
                return Ok(tail);
            }
            return tail.head(t1 - t0);
        }
        let ny = self.ny();
        let h = t1 - t0;
        SplineReference::interpolate(basis.clone(), h, ny, |tau, out| {
            let (mut dy, mut ddy) = (vec![0.0; ny], vec![0.0; ny]);
            self.eval(t0 + tau * h, out, &mut dy, &mut ddy);
        })
    }
    /// The segments, as `(start, reference)`.
    pub fn segments(&self) -> &[(f64, SplineReference)] {
        &self.segments
    }
    /// Position, velocity and acceleration of the reference in force at `t`.
    pub fn boundary_at(&self, t: f64) -> Boundary {
        let ny = self.ny();
        let mut b = Boundary {
            y: vec![0.0; ny],
            dy: vec![0.0; ny],
            ddy: vec![0.0; ny],
        };
        self.eval(t, &mut b.y, &mut b.dy, &mut b.ddy);
        b
    }
    /// The segment in force at `t`.
    pub fn at(&self, t: f64) -> &(f64, SplineReference) {
        let k = self.segments.partition_point(|s| s.0 <= t);
        &self.segments[k.saturating_sub(1)]
    }
}

impl Reference for Schedule {
    fn ny(&self) -> usize {
        self.segments[0].1.ny()
    }
    fn eval(&self, t: f64, y: &mut [f64], dy: &mut [f64], ddy: &mut [f64]) {
        let (s, r) = self.at(t);
        r.eval(t - s, y, dy, ddy);
    }
}

/// The schedule seen from `t0`: its time 0 is the absolute time `t0`.
pub(crate) struct Shifted<'a> {
    pub(crate) schedule: &'a Schedule,
    pub(crate) t0: f64,
}

impl Reference for Shifted<'_> {
    fn ny(&self) -> usize {
        self.schedule.ny()
    }
    fn eval(&self, t: f64, y: &mut [f64], dy: &mut [f64], ddy: &mut [f64]) {
        self.schedule.eval(t + self.t0, y, dy, ddy);
    }
}

/// `r` with the (per-thread shared) basis table of its horizon at half the grid step `ts`.
pub(crate) fn tabled(r: SplineReference, ts: f64) -> Result<SplineReference> {
    let table = BasisTable::shared(r.basis(), r.tf(), 0.5 * ts)?;
    Ok(r.with_table(table))
}
