//! Obstacles in the space of a position output, and the obstacle term: the signed distance
//! between the hyperbox tube `p ± α` of a position and a sphere, a vertical cylinder or an
//! axis-aligned box, the
//! cheap test that they are clearly apart, and the position tube of a rollout.

use super::{Accumulator, Channels, SampleView, Term, check_states};
use crate::closed_loop::{Dims, Trajectory};
use crate::error::{Error, Result};
use crate::tube::{TubeShape, Uncertainty};

/// An obstacle in the space of a position output.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Obstacle {
    /// A ball.
    Sphere {
        /// Centre.
        center: [f64; 3],
        /// Radius (> 0).
        radius: f64,
    },
    /// A vertical cylinder, infinite along `z` (a tree, a pillar): the points whose
    /// horizontal distance to `center` is below `radius`.
    Cylinder {
        /// Axis position `(x, y)`.
        center: [f64; 2],
        /// Radius (> 0).
        radius: f64,
    },
    /// An axis-aligned box `[min, max]`.
    Aabb {
        /// Lower corner.
        min: [f64; 3],
        /// Upper corner.
        max: [f64; 3],
    },
}

impl Obstacle {
    /// Signed distance between the box `p ± a` (the hyperbox tube of a position) and the
    /// obstacle: the Euclidean gap when they are apart, minus the depth of the shallowest
    /// way out when they overlap (0 when they touch).
    ///
    /// * Sphere: with `q = clamp(c, p − a, p + a)` the box's point nearest to the centre,
    ///   `d = |c − q| − r` when `c` is outside the box, else `−(r + min_k (a_k − |c_k − p_k|))`.
    /// * Cylinder: the sphere's formula in the horizontal plane (the box's `x–y` rectangle
    ///   against the disc), as the cylinder has no end.
    /// * Box: the gaps `g_k = max(lo_k − (p_k + a_k), (p_k − a_k) − hi_k)` per axis give
    ///   `d = |g₊|` when some `g_k > 0`, else `max_k g_k ≤ 0`.
    #[inline]
    pub fn signed_distance(&self, p: &[f64; 3], a: &[f64; 3]) -> f64 {
        match *self {
            Obstacle::Sphere { center, radius } => ball_distance(p, a, &center, radius),
            Obstacle::Cylinder { center, radius } => ball_distance(p, a, &center, radius),
            Obstacle::Aabb { min, max } => {
                let mut outside = 0.0f64;
                let mut deepest = f64::NEG_INFINITY;
                for k in 0..3 {
                    let g = (min[k] - (p[k] + a[k])).max((p[k] - a[k]) - max[k]);
                    if g > 0.0 {
                        outside += g * g;
                    }
                    deepest = deepest.max(g);
                }
                if outside > 0.0 {
                    outside.sqrt()
                } else {
                    deepest
                }
            }
        }
    }
    /// A cheap test that the box `p ± a` is more than `clearance` away from the obstacle
    /// (true only when [`signed_distance`](Self::signed_distance) `> clearance`, with a
    /// relative slack of 1e-9 against round-off; false says nothing). Sphere: the box lies
    /// within `‖a‖₁` of `p`, so `|p − c| ≥ r + clearance + ‖a‖₁` suffices (for a cylinder in
    /// the horizontal plane, with `|a_x| + |a_y|`); box: one axis gap
    /// `g_k > clearance` suffices.
    #[inline]
    pub fn clearly_apart(&self, p: &[f64; 3], a: &[f64; 3], clearance: f64) -> bool {
        match *self {
            Obstacle::Sphere { center, radius } => {
                let d2 = (p[0] - center[0]).powi(2)
                    + (p[1] - center[1]).powi(2)
                    + (p[2] - center[2]).powi(2);
                let reach =
                    (radius + clearance + a[0].abs() + a[1].abs() + a[2].abs()) * (1.0 + 1e-9);
                d2 > reach * reach
            }
            Obstacle::Cylinder { center, radius } => {
                let d2 = (p[0] - center[0]).powi(2) + (p[1] - center[1]).powi(2);
                let reach = (radius + clearance + a[0].abs() + a[1].abs()) * (1.0 + 1e-9);
                d2 > reach * reach
            }
            Obstacle::Aabb { min, max } => (0..3).any(|k| {
                let g = (min[k] - (p[k] + a[k])).max((p[k] - a[k]) - max[k]);
                g > clearance * (1.0 + 1e-9) + 1e-12 * (max[k] - min[k])
            }),
        }
    }
    /// The obstacle as JSON, for summaries: `{"kind": "sphere", "center", "radius"}`,
    /// `{"kind": "cylinder", "center": [x, y], "radius"}` or `{"kind": "box", "min", "max"}`.
    pub fn to_json(&self) -> serde_json::Value {
        use serde_json::json;
        match *self {
            Obstacle::Sphere { center, radius } => {
                json!({"kind": "sphere", "center": center, "radius": radius})
            }
            Obstacle::Cylinder { center, radius } => {
                json!({"kind": "cylinder", "center": center, "radius": radius})
            }
            Obstacle::Aabb { min, max } => json!({"kind": "box", "min": min, "max": max}),
        }
    }
    /// The length that makes a penetration relative: the radius, or the smallest half extent.
    pub fn size(&self) -> f64 {
        match *self {
            Obstacle::Sphere { radius, .. } | Obstacle::Cylinder { radius, .. } => radius,
            Obstacle::Aabb { min, max } => (0..3)
                .map(|k| 0.5 * (max[k] - min[k]))
                .fold(f64::INFINITY, f64::min),
        }
    }
    pub(crate) fn validate(&self) -> Result<()> {
        match *self {
            Obstacle::Sphere { center, radius } => check_ball(&center, radius)?,
            Obstacle::Cylinder { center, radius } => check_ball(&center, radius)?,
            Obstacle::Aabb { min, max } => {
                crate::error::check_finite("obstacle box corners", &min)?;
                crate::error::check_finite("obstacle box corners", &max)?;
                if let Some(k) = (0..3).find(|&k| min[k] >= max[k]) {
                    return Err(Error::OutOfRange {
                        what: "obstacle box extent (max must exceed min on every axis)",
                        value: max[k] - min[k],
                    });
                }
            }
        }
        Ok(())
    }
}

/// The signed distance between the box `p ± a` and the ball of radius `r` about `c` in the
/// first `c.len()` coordinates (a sphere in 3D, a vertical cylinder's disc in 2D): with `q`
/// the box's point nearest to `c`, `|c − q| − r` when `c` is outside the box, else
/// `−(r + min_k (a_k − |c_k − p_k|))`.
#[inline(always)]
fn ball_distance<const D: usize>(
    p: &[f64; 3],
    a: &[f64; 3],
    center: &[f64; D],
    radius: f64,
) -> f64 {
    let mut outside = 0.0f64;
    let mut inside = f64::INFINITY;
    for k in 0..D {
        let (lo, hi) = (p[k] - a[k], p[k] + a[k]);
        let c = center[k];
        let g = if c < lo {
            lo - c
        } else if c > hi {
            c - hi
        } else {
            0.0
        };
        outside += g * g;
        inside = inside.min(a[k] - (c - p[k]).abs());
    }
    if outside > 0.0 {
        outside.sqrt() - radius
    } else {
        -(radius + inside)
    }
}

fn check_ball(center: &[f64], radius: f64) -> Result<()> {
    crate::error::check_finite("obstacle centre", center)?;
    if !(radius.is_finite() && radius > 0.0) {
        return Err(Error::OutOfRange {
            what: "obstacle radius (must be positive and finite)",
            value: radius,
        });
    }
    Ok(())
}

/// Obstacle clearance of a position tube: the position `p = (x_{s0}, x_{s1}, x_{s2})` (three
/// states) with its hyperbox tube `p ± α` must keep `clearance` away from every obstacle at
/// every sample. Violation `Σ_t Σ_o (clearance − d_o)₊ / size_o` with `d_o` from
/// [`Obstacle::signed_distance`].
#[derive(Debug, Clone, PartialEq)]
pub struct Obstacles {
    /// The three state indices of the position.
    pub position: [usize; 3],
    /// The obstacles.
    pub obstacles: Vec<Obstacle>,
    /// Required distance between the tube and each obstacle (m, ≥ 0).
    pub clearance: f64,
}

impl Obstacles {
    /// Obstacles for the position states `position`, no extra clearance.
    pub fn new(position: [usize; 3], obstacles: Vec<Obstacle>) -> Self {
        Self {
            position,
            obstacles,
            clearance: 0.0,
        }
    }
    /// `min_o d_o` at position `p` with tube half-extents `a`.
    #[inline]
    pub fn distance(&self, p: &[f64; 3], a: &[f64; 3]) -> f64 {
        self.obstacles
            .iter()
            .map(|o| o.signed_distance(p, a))
            .fold(f64::INFINITY, f64::min)
    }
    /// The violation at position `p` with tube half-extents `a`.
    #[inline]
    pub fn violation(&self, p: &[f64; 3], a: &[f64; 3]) -> f64 {
        let mut v = 0.0;
        for o in &self.obstacles {
            if o.clearly_apart(p, a, self.clearance) {
                continue;
            }
            let e = (self.clearance - o.signed_distance(p, a)) / o.size();
            if e > 0.0 {
                v += e;
            }
        }
        v
    }
}

impl Obstacles {
    /// `min_{t,o} d_o` along a rollout: the signed distance between the position tube of
    /// shape `shape` (radii 0 on the first `tube_skip` samples) and the nearest obstacle
    /// (negative: overlap), the obstacle margin of a plan.
    pub fn margin<const NP: usize>(
        &self,
        traj: &Trajectory<NP>,
        unc: &Uncertainty<NP>,
        shape: TubeShape,
        tube_skip: usize,
    ) -> f64 {
        let (p, a) = position_tube(traj, unc, self.position, shape, tube_skip);
        p.iter()
            .zip(&a)
            .map(|(p, a)| self.distance(p, a))
            .fold(f64::INFINITY, f64::min)
    }
}

/// The position `(x_{s0}, x_{s1}, x_{s2})` at every sample of a rollout and its tube
/// half-extents (the radii of shape `shape` of those states' sensitivity rows, 0 on the first
/// `tube_skip` samples): the box `p ± α` that [`Obstacles`] keeps clear.
pub fn position_tube<const NP: usize>(
    traj: &Trajectory<NP>,
    unc: &Uncertainty<NP>,
    states: [usize; 3],
    shape: TubeShape,
    tube_skip: usize,
) -> (Vec<[f64; 3]>, Vec<[f64; 3]>) {
    (0..traj.len())
        .map(|i| {
            let (x, pi) = (traj.x_at(i), traj.pi_at(i));
            (
                states.map(|k| x[k]),
                states.map(|k| {
                    if i < tube_skip {
                        0.0
                    } else {
                        unc.radius(shape, &pi[k])
                    }
                }),
            )
        })
        .unzip()
}

impl<const NP: usize> Term<NP> for Obstacles {
    fn name(&self) -> &str {
        "obstacles"
    }
    fn channels(&self, _dims: Dims) -> Channels {
        Channels::states(self.position)
    }
    #[inline]
    fn sample(&self, s: &SampleView<'_>, acc: &mut Accumulator) {
        let [a, b, c] = self.position;
        let p = [s.x[a], s.x[b], s.x[c]];
        let r = [s.x_radius[a], s.x_radius[b], s.x_radius[c]];
        acc.violation += self.violation(&p, &r);
    }
    fn validate(&self, dims: Dims) -> Result<()> {
        check_states(&self.position, dims)?;
        for o in &self.obstacles {
            o.validate()?;
        }
        if !(self.clearance.is_finite() && self.clearance >= 0.0) {
            return Err(Error::OutOfRange {
                what: "obstacle clearance (must be >= 0 and finite)",
                value: self.clearance,
            });
        }
        Ok(())
    }
}
