//! Your own system and task, in one file: a planar two-link arm in a vertical plane with
//! viscous and smooth Coulomb friction, an uncertain payload at its tip, computed-torque
//! control on the nominal model, planned robustly, validated by Monte Carlo, summarised and
//! recorded. Copy it and change the plant, the controller and the task.
//!
//! It uses only the crate's public API and its dependencies `serde_json` and `rayon` (no
//! `examples/common`), so it builds as it is in a crate of yours that depends on
//! `sensitivity_tubes`.
//!
//! `cargo run --release --example custom_system`

use sensitivity_tubes::eval::montecarlo::{self, MonteCarlo};
use sensitivity_tubes::planner::{Planner, PlannerConfig};
use sensitivity_tubes::record::summary::{PlanRun, PlanSummary};
use sensitivity_tubes::task::{Effort, InputLimits, TerminalKernel};
use sensitivity_tubes::{
    Boundary, ClosedLoop, CurveFamily, Dims, Grid, Integrator, KernelNorm, Problem, RefPoint,
    Scalar, SplineBasis, Uncertainty, record,
};
use serde_json::json;

/// Link lengths (m), link-1 mass (kg), gravity, friction smoothing (rad/s), gains.
const L: [f64; 2] = [0.5, 0.4];
const M1: f64 = 2.0;
const G: f64 = 9.81;
const EPS: f64 = 0.05;
const KP: f64 = 100.0;
const KD: f64 = 20.0;

/// The closed loop: `x = (q, q̇)`, `u = τ`, uncertain `p = (m₂, b, f_c)`: the tip mass
/// (payload), viscous and Coulomb friction of both joints.
struct TwoLink {
    nominal: [f64; 3],
}

/// `τ = M(q) q̈ + c(q, q̇) + g(q) + b q̇ + f_c tanh(q̇/ε)` for parameters `p`.
fn inverse_dynamics<S: Scalar>(q: &[S], qd: &[S], qdd: [S; 2], p: &[S; 3]) -> [S; 2] {
    let (m2, b, fc) = (p[0], p[1], p[2]);
    let (c2, s2) = (q[1].cos(), q[1].sin());
    let h = m2 * s2 * (L[0] * L[1]);
    let m12 = m2 * (L[1] * L[1]) + m2 * c2 * (L[0] * L[1]);
    let m11 = (m2 + M1) * (L[0] * L[0]) + m12 + m2 * c2 * (L[0] * L[1]);
    let m22 = m2 * (L[1] * L[1]);
    let g2 = m2 * (q[0] + q[1]).cos() * (G * L[1]);
    let g1 = (m2 + M1) * q[0].cos() * (G * L[0]) + g2;
    let f = |j: usize| qd[j] * b + (qd[j] / EPS).tanh() * fc;
    [
        m11 * qdd[0] + m12 * qdd[1] - h * (qd[0] * qd[1] * 2.0 + qd[1] * qd[1]) + g1 + f(0),
        m12 * qdd[0] + m22 * qdd[1] + h * qd[0] * qd[0] + g2 + f(1),
    ]
}

impl ClosedLoop<3> for TwoLink {
    fn dims(&self) -> Dims {
        Dims {
            nx: 4,
            nxi: 0,
            nu: 2,
            ny: 2,
        }
    }
    fn nominal(&self) -> [f64; 3] {
        self.nominal
    }
    fn initial_state(&self, x0: &mut [f64], _xi0: &mut [f64]) {
        x0.copy_from_slice(&[Q0[0], Q0[1], 0.0, 0.0]);
    }
    /// `q̈ = M⁻¹ (τ − c − g − friction)`: the inverse dynamics at `q̈ = 0` gives the bias,
    /// at unit accelerations the columns of `M`.
    fn plant<S: Scalar>(&self, x: &[S], u: &[S], p: &[S; 3], dx: &mut [S]) {
        let (q, qd) = x.split_at(2);
        let (z, one) = (S::zero(), S::one());
        let bias = inverse_dynamics(q, qd, [z, z], p);
        let g = inverse_dynamics(q, &[z, z], [z, z], p);
        let col = |a: [S; 2]| {
            let t = inverse_dynamics(q, &[z, z], a, p);
            [t[0] - g[0], t[1] - g[1]]
        };
        let (m1, m2) = (col([one, z]), col([z, one]));
        let (r0, r1) = (u[0] - bias[0], u[1] - bias[1]);
        let det = m1[0] * m2[1] - m2[0] * m1[1];
        dx[0] = qd[0];
        dx[1] = qd[1];
        dx[2] = (m2[1] * r0 - m2[0] * r1) / det;
        dx[3] = (m1[0] * r1 - m1[1] * r0) / det;
    }
    /// Computed torque on the nominal model: `τ = ID(q, q̇, q̈_d + K_p q̃ + K_d q̃̇; p_n)`.
    fn control<S: Scalar>(&self, _t: f64, _xi: &[S], x: &[S], r: &RefPoint<'_>, u: &mut [S]) {
        let (q, qd) = x.split_at(2);
        let v =
            |j: usize| (q[j].sub_re(r.y[j]) * -KP + qd[j].sub_re(r.dy[j]) * -KD).add_re(r.ddy[j]);
        let tau = inverse_dynamics(q, qd, [v(0), v(1)], &self.nominal.map(S::cst));
        u.copy_from_slice(&tau);
    }
}

const Q0: [f64; 2] = [-1.2, 0.6];
const QF: [f64; 2] = [0.6, -0.4];

fn main() -> std::process::ExitCode {
    match run() {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            std::process::ExitCode::FAILURE
        }
    }
}

fn run() -> Result<(), Box<dyn std::error::Error>> {
    let system = TwoLink {
        nominal: [1.0, 0.2, 0.5],
    };
    // payload 1 kg ± 30 %, friction ± 30 %
    let uncertainty = Uncertainty::relative(system.nominal, 0.3)?;
    let tf = 2.0;
    let family = CurveFamily::new(
        SplineBasis::new(8, 9)?,
        tf,
        &Boundary::rest(&Q0),
        &Boundary::rest(&QF),
    )?;
    let problem = Problem::builder(
        system,
        uncertainty,
        Grid::new(Integrator::Rk4, 0.005, tf)?,
        family,
    )
    .term(TerminalKernel::new(KernelNorm::Spectral))
    .term(Effort { weight: 1e-6 })
    .term(InputLimits::symmetric(vec![40.0, 12.0])?)
    .build()?;

    let mut planner = Planner::new(
        &problem,
        PlannerConfig {
            samples: 32,
            max_iterations: 300,
            ..Default::default()
        },
    )?;
    println!("scoring path: {}", planner.path());
    std::fs::create_dir_all("logs")?;
    let mut rec = record::Recorder::create("logs/custom_system.mcap")?;
    let tip = |q: &[f64]| {
        [
            L[0] * q[0].cos() + L[1] * (q[0] + q[1]).cos(),
            0.0,
            L[0] * q[0].sin() + L[1] * (q[0] + q[1]).sin(),
        ]
    };
    // every iteration recorded: its statistics and its heaviest candidates' tip paths
    let plan = planner.optimise(&mut record::PlannerLog::paths(
        &mut rec,
        problem.family(),
        300,
        tip,
    )?)?;

    // validate: 500 random draws and the 8 vertices of the box, on the true nonlinear loop
    let shapes = MonteCarlo::default().shapes; // hyperbox, superquadric k = 50, ellipsoid
    let ev = problem.evaluate(&plan.reference, &shapes)?;
    let mc = MonteCarlo {
        samples: 500,
        keep: 10,
        ..Default::default()
    };
    let rep = montecarlo::validate_plan(&problem, &plan.reference, &ev, &mc)?;
    println!(
        "plan: objective {:.5e}, box margin {:.4} Nm, feasible {}, {} rollouts in {:.2} s",
        plan.score.objective,
        ev.margin[0].1,
        plan.feasible,
        plan.rollouts,
        plan.wall.as_secs_f64()
    );
    print!("{}", rep.table("Monte Carlo", "Nm"));

    let shapes = [shapes[0], shapes[1], shapes[2]];
    let threads = rayon::current_num_threads();
    let run = PlanRun {
        shape: shapes[0],
        threads,
        integrator: Integrator::Rk4,
        seed: 0,
    };
    let summary = json!({
        "plan": PlanSummary::of(&plan, &ev, &shapes, run).to_json(),
        "montecarlo": rep.to_json(0, false),
    });
    let text = serde_json::to_string_pretty(&summary)?;
    std::fs::write("logs/custom_system.summary.json", text)?;
    record::record_plan(&mut rec, &problem, &ev.trajectory, 50.0)?;
    let path: Vec<[f64; 3]> = (0..ev.trajectory.len())
        .map(|i| tip(ev.trajectory.x_at(i)))
        .collect();
    rec.scene(&ev.trajectory.t, &path, &vec![[0.0; 3]; path.len()])?;
    record::record_montecarlo(&mut rec, &ev.trajectory, &rep)?;
    println!("log: {}", rec.finish()?.path.display());
    Ok(())
}
