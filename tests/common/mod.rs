//! Test systems shared by the integration tests.
#![allow(dead_code)]

use sensitivity_tubes::closed_loop::{ClosedLoop, Dims, RefPoint};
use sensitivity_tubes::{Boundary, CurveFamily, Grid, Scalar, SplineBasis, SplineReference};

/// A damped pendulum (nonlinear plant) under a PID controller with an integrator state `ξ`
/// (`ξ̇ = θ_d − θ`), nominal-model feedforward and gravity compensation. `p = (m, b)`.
#[derive(Debug, Clone, Copy)]
pub struct PidPendulum {
    pub m_n: f64,
    pub b_n: f64,
    pub l: f64,
    pub g: f64,
    pub kp: f64,
    pub ki: f64,
    pub kd: f64,
}

impl Default for PidPendulum {
    fn default() -> Self {
        Self {
            m_n: 1.5,
            b_n: 0.4,
            l: 0.8,
            g: 9.81,
            kp: 60.0,
            ki: 40.0,
            kd: 12.0,
        }
    }
}

impl ClosedLoop<2> for PidPendulum {
    fn dims(&self) -> Dims {
        Dims {
            nx: 2,
            nxi: 1,
            nu: 1,
            ny: 1,
        }
    }
    fn nominal(&self) -> [f64; 2] {
        [self.m_n, self.b_n]
    }
    fn initial_state(&self, x0: &mut [f64], xi0: &mut [f64]) {
        x0.fill(0.0);
        xi0.fill(0.0);
    }
    fn plant<S: Scalar>(&self, x: &[S], u: &[S], p: &[S; 2], dx: &mut [S]) {
        let ml2 = p[0] * (self.l * self.l);
        dx[0] = x[1];
        dx[1] = (u[0] - p[1] * x[1] - p[0] * (self.g * self.l) * x[0].sin()) / ml2;
    }
    fn control<S: Scalar>(&self, _t: f64, xi: &[S], x: &[S], r: &RefPoint<'_>, u: &mut [S]) {
        let e = -(x[0] - r.y[0]);
        let ed = -(x[1] - r.dy[0]);
        let v = e * self.kp + ed * self.kd + xi[0] * self.ki + r.ddy[0];
        u[0] = v * (self.m_n * self.l * self.l)
            + x[1] * self.b_n
            + x[0].sin() * (self.m_n * self.g * self.l);
    }
    fn controller_state<S: Scalar>(
        &self,
        _t: f64,
        _xi: &[S],
        x: &[S],
        r: &RefPoint<'_>,
        dxi: &mut [S],
    ) {
        dxi[0] = -(x[0] - r.y[0]);
    }
}

/// A swing of the pendulum from 0 to 1.2 rad in 2 s, with non-trivial free control points.
pub fn pendulum_reference() -> SplineReference {
    let fam = CurveFamily::new(
        SplineBasis::new(8, 9).unwrap(),
        2.0,
        &Boundary::rest(&[0.0]),
        &Boundary::rest(&[1.2]),
    )
    .unwrap();
    fam.curve(&[0.9, -0.4, 1.7]).unwrap()
}

pub fn pendulum_grid(integrator: sensitivity_tubes::Integrator) -> Grid {
    Grid::new(integrator, 0.01, 2.0).unwrap()
}

/// Max |a − b| / max|b| over two equally long sequences.
pub fn rel_err(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    let scale = b.iter().fold(0.0f64, |m, v| m.max(v.abs())).max(1e-300);
    a.iter()
        .zip(b)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()))
        / scale
}

/// `k` candidates (free control points, flat) around the min-norm guess of `pb`, Gaussian
/// noise of spread `sd`, seeded by `seed`.
pub fn candidates<Sys: ClosedLoop<NP>, const NP: usize>(
    pb: &sensitivity_tubes::Problem<Sys, NP>,
    k: usize,
    sd: f64,
    seed: u64,
) -> Vec<f64> {
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};
    let g = pb.family().min_norm_guess().unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let noise = Normal::new(0.0, sd).unwrap();
    (0..k)
        .flat_map(|_| {
            g.iter()
                .map(|v| v + noise.sample(&mut rng))
                .collect::<Vec<_>>()
        })
        .collect()
}
