//! UR10e / UR5e rigid-body dynamics against Pinocchio, mass sensitivities by dual numbers, the
//! closed-loop sensitivity against finite differences, and the paper's golden numbers.

use nalgebra::{SMatrix, SymmetricEigen};
use sensitivity_tubes::closed_loop::{Rollout, Workspace, simulate_perturbed};
use sensitivity_tubes::paper::ur::{
    UR_SUPERQUADRIC_ORDER, paper_torque_limit, ur5e_paper_problem, ur10e_problem,
};
use sensitivity_tubes::rbd::dh::{
    ChainData, SerialChain, coriolis_times_qdot, crba, forward_dynamics, forward_kinematics,
    gravity, ldlt_solve, nonlinear_effects, rnea,
};
use sensitivity_tubes::robots::ur::{ur5e_paper, ur10e};
use sensitivity_tubes::{
    ClosedLoop, Dual, Grid, Integrator, Reference, Trajectory, TubeShape, Uncertainty, rollout,
};
use serde_json::Value;

const REFERENCE: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/tests/data/ur10e_pinocchio_reference.json"
);

fn load() -> Value {
    let text = std::fs::read_to_string(REFERENCE).expect("reference JSON in tests/data");
    serde_json::from_str(&text).expect("valid JSON")
}

fn vec_of(v: &Value) -> Vec<f64> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_f64().expect("number"))
        .collect()
}

fn arr6(v: &Value) -> [f64; 6] {
    let x = vec_of(v);
    assert_eq!(x.len(), 6);
    std::array::from_fn(|i| x[i])
}

fn mat(v: &Value) -> Vec<Vec<f64>> {
    v.as_array().expect("array").iter().map(vec_of).collect()
}

fn max_abs(x: &[f64]) -> f64 {
    x.iter().fold(0.0f64, |m, v| m.max(v.abs()))
}

/// Largest error relative to the largest reference entry (absolute when that is below 1e-3).
fn rel_err(got: &[f64], want: &[f64]) -> f64 {
    assert_eq!(got.len(), want.len());
    let scale = max_abs(want).max(1e-3);
    got.iter()
        .zip(want)
        .map(|(g, w)| (g - w).abs())
        .fold(0.0, f64::max)
        / scale
}

fn flat(m: &[Vec<f64>]) -> Vec<f64> {
    m.iter().flatten().copied().collect()
}

fn flat6(m: &[[f64; 6]; 6]) -> Vec<f64> {
    m.iter().flatten().copied().collect()
}

#[test]
fn dynamics_and_kinematics_match_pinocchio() {
    let doc = load();
    let model = ur10e();
    let masses = model.masses::<6>().expect("six links");
    let pin_masses = arr6(&doc["parameters"]["masses"]);
    assert_eq!(masses, pin_masses);
    let mut data = ChainData::<f64, 6>::new();
    let configs = doc["configs"].as_array().expect("configs");
    assert_eq!(configs.len(), 5);
    let mut worst = [0.0f64; 7];
    for c in configs {
        let name = c["name"].as_str().expect("name");
        let q = arr6(&c["q"]);
        let qd = arr6(&c["qd"]);
        let tau = arr6(&c["tau"]);

        let m = crba(&model, &mut data, &q, &masses);
        let e_m = rel_err(&flat6(&m), &flat(&mat(&c["M"])));
        let g = gravity(&model, &mut data, &q, &masses);
        let e_g = rel_err(&g, &vec_of(&c["g"]));
        let cqd = coriolis_times_qdot(&model, &mut data, &q, &qd, &masses);
        let e_c = rel_err(&cqd, &vec_of(&c["Cqd"]));
        let nle = nonlinear_effects(&model, &mut data, &q, &qd, &masses);
        let e_n = rel_err(&nle, &vec_of(&c["nle"]));
        let qdd = forward_dynamics(&model, &mut data, &q, &qd, &tau, &masses);
        let e_a = rel_err(&qdd, &vec_of(&c["qdd"]));
        let pair = &c["inverse_dynamics_pair"];
        let tau_id = rnea(&model, &mut data, &q, &qd, &arr6(&pair["qdd"]), &masses);
        let e_id = rel_err(&tau_id, &vec_of(&pair["tau"]));

        let frames = forward_kinematics(&model, &q);
        let tool0 = frames[5];
        let mut pose: Vec<f64> = tool0.translation.to_vec();
        pose.extend(tool0.rotation.iter().flatten());
        let mut want: Vec<f64> = vec_of(&c["ee_tool0"]["position"]);
        want.extend(flat(&mat(&c["ee_tool0"]["rotation"])));
        let e_p = rel_err(&pose, &want);

        eprintln!(
            "{name}: M {e_m:.1e} g {e_g:.1e} Cqd {e_c:.1e} nle {e_n:.1e} qdd {e_a:.1e} \
             rnea {e_id:.1e} tool0 {e_p:.1e}"
        );
        for (w, e) in worst.iter_mut().zip([e_m, e_g, e_c, e_n, e_a, e_id, e_p]) {
            *w = w.max(e);
        }
    }
    for (what, e) in ["M", "g", "Cqd", "nle", "qdd", "rnea", "tool0"]
        .iter()
        .zip(worst)
    {
        assert!(e < 1e-9, "{what}: relative error {e:e}");
    }
}

#[test]
fn mass_derivatives_by_dual_numbers_match_pinocchio() {
    let doc = load();
    let model = ur10e();
    let masses = model.masses::<6>().expect("six links");
    let p: [Dual<6>; 6] = std::array::from_fn(|i| Dual::variable(masses[i], i));
    let cst = |x: [f64; 6]| x.map(|v| Dual::<6>::new(v, [0.0; 6]));
    let mut data = ChainData::<Dual<6>, 6>::new();
    let mut worst = [0.0f64; 3];
    for c in doc["configs"].as_array().expect("configs") {
        let name = c["name"].as_str().expect("name");
        let sens = &c["mass_sensitivity"]["fixed_com_inertia"];
        let q = cst(arr6(&c["q"]));
        let qd = cst(arr6(&c["qd"]));
        let tau = cst(arr6(&c["tau"]));

        // dqdd_dm[j][i] = ∂qdd_j/∂m_i
        let qdd = forward_dynamics(&model, &mut data, &q, &qd, &tau, &p);
        let got: Vec<f64> = qdd.iter().flat_map(|v| v.eps).collect();
        let e_a = rel_err(&got, &flat(&mat(&sens["dqdd_dm_exact"])));
        let g = gravity(&model, &mut data, &q, &p);
        let got: Vec<f64> = g.iter().flat_map(|v| v.eps).collect();
        let e_g = rel_err(&got, &flat(&mat(&sens["dg_dm"])));
        // dM_dm[i][r][c] = ∂M_rc/∂m_i
        let m = crba(&model, &mut data, &q, &p);
        let want: Vec<f64> = sens["dM_dm"]
            .as_array()
            .expect("dM_dm")
            .iter()
            .flat_map(|b| flat(&mat(b)))
            .collect();
        let got: Vec<f64> = (0..6)
            .flat_map(|i| m.iter().flatten().map(move |v| v.eps[i]))
            .collect();
        let e_m = rel_err(&got, &want);
        eprintln!("{name}: dqdd/dm {e_a:.1e} dg/dm {e_g:.1e} dM/dm {e_m:.1e}");
        for (w, e) in worst.iter_mut().zip([e_a, e_g, e_m]) {
            *w = w.max(e);
        }
    }
    for (what, e) in ["dqdd/dm", "dg/dm", "dM/dm"].iter().zip(worst) {
        assert!(e < 1e-7, "{what}: relative error {e:e}");
    }
}

#[test]
fn gravity_at_zero_and_total_mass() {
    let doc = load();
    let model = ur10e();
    let masses = model.masses::<6>().expect("six links");
    let total: f64 = masses.iter().sum();
    assert!((total - 29.104).abs() < 1e-12);
    let mut data = ChainData::<f64, 6>::new();
    let g = gravity(&model, &mut data, &[0.0; 6], &masses);
    let want = [0.0, -121.29, -39.30, 0.0, 0.0, 0.0];
    for (a, b) in g.iter().zip(want) {
        assert!((a - b).abs() < 5e-3, "g(0) = {g:?}");
    }
    assert!(rel_err(&g, &vec_of(&doc["sanity"]["g_at_q_zero"])) < 1e-12);
    let tool0 = forward_kinematics(&model, &[0.0; 6])[5];
    let e = rel_err(
        &tool0.translation,
        &vec_of(&doc["sanity"]["tool0_position_at_q_zero"]),
    );
    assert!(e < 1e-12, "tool0(0) = {:?}", tool0.translation);
}

/// Small deterministic generator for test configurations.
fn uniform(state: &mut u64) -> f64 {
    *state ^= *state << 13;
    *state ^= *state >> 7;
    *state ^= *state << 17;
    (*state >> 11) as f64 / (1u64 << 53) as f64
}

#[test]
fn mass_matrix_is_symmetric_positive_definite_and_consistent() {
    let mut rng = 0x9E37_79B9_7F4A_7C15u64;
    for model in [ur10e(), ur5e_paper(), twisted()] {
        let masses = model.masses::<6>().expect("six links");
        let mut data = ChainData::<f64, 6>::new();
        for _ in 0..200 {
            let q: [f64; 6] = std::array::from_fn(|_| (2.0 * uniform(&mut rng) - 1.0) * 6.3);
            let qd: [f64; 6] = std::array::from_fn(|_| (2.0 * uniform(&mut rng) - 1.0) * 3.0);
            let m = crba(&model, &mut data, &q, &masses);
            let nm = SMatrix::<f64, 6, 6>::from_fn(|r, c| m[r][c]);
            assert!(
                (nm - nm.transpose()).amax() <= 1e-15 * nm.amax(),
                "M not symmetric"
            );
            let eig = SymmetricEigen::new(nm).eigenvalues;
            assert!(eig.min() > 0.0, "M not positive definite: {eig}");
            // M columns from RNEA without gravity and velocity: M e_k = rnea(q, 0, e_k) − g.
            let g = gravity(&model, &mut data, &q, &masses);
            for k in 0..6 {
                let mut e = [0.0; 6];
                e[k] = 1.0;
                let col = rnea(&model, &mut data, &q, &[0.0; 6], &e, &masses);
                for r in 0..6 {
                    assert!((col[r] - g[r] - m[r][k]).abs() < 1e-12 * nm.amax().max(1.0));
                }
            }
            // forward dynamics inverts inverse dynamics.
            let qdd: [f64; 6] = std::array::from_fn(|_| 2.0 * uniform(&mut rng) - 1.0);
            let tau = rnea(&model, &mut data, &q, &qd, &qdd, &masses);
            let back = forward_dynamics(&model, &mut data, &q, &qd, &tau, &masses);
            let cond = eig.max() / eig.min();
            for (a, b) in back.iter().zip(qdd) {
                assert!((a - b).abs() < 1e-14 * cond, "{back:?} vs {qdd:?}");
            }
        }
    }
}

/// The UR10e with generic twists, so every product with `sin α`, `cos α` is exercised.
fn twisted() -> SerialChain {
    let mut model = ur10e();
    for (l, alpha) in model.links.iter_mut().zip([0.3, -0.7, 1.1, 2.0, -2.5, 0.2]) {
        l.alpha = alpha;
    }
    model
}

#[test]
fn special_twists_agree_with_the_general_formulas() {
    // Twists 0 and ±π/2 take shortcuts; nudged by 1e-9 they take the general path.
    let exact = ur10e();
    let mut nudged = ur10e();
    for l in nudged.links.iter_mut() {
        l.alpha += 1e-9;
    }
    let masses = exact.masses::<6>().expect("six links");
    let mut data = ChainData::<f64, 6>::new();
    let q = [0.3, -1.2, 1.5, -0.8, 0.9, -1.1];
    let qd = [-0.7, 0.9, -1.1, 1.3, -1.5, 1.7];
    let qdd = [1.0, -1.0, 0.5, -0.5, 2.0, -2.0];
    let m0 = crba(&exact, &mut data, &q, &masses);
    let m1 = crba(&nudged, &mut data, &q, &masses);
    assert!(rel_err(&flat6(&m1), &flat6(&m0)) < 1e-7);
    let t0 = rnea(&exact, &mut data, &q, &qd, &qdd, &masses);
    let t1 = rnea(&nudged, &mut data, &q, &qd, &qdd, &masses);
    assert!(rel_err(&t1, &t0) < 1e-7);
    let f0 = forward_kinematics(&exact, &q)[5];
    let f1 = forward_kinematics(&nudged, &q)[5];
    assert!(rel_err(&f1.translation, &f0.translation) < 1e-7);
}

#[test]
fn ldlt_rejects_indefinite_matrices() {
    let mut a = [[1.0, 2.0], [2.0, 1.0]];
    let mut b = [1.0, 1.0];
    assert!(!ldlt_solve(&mut a, &mut b));
    assert!(b.iter().all(|v| v.is_nan()));
    let mut a = [[4.0, 2.0], [2.0, 3.0]];
    let mut b = [2.0, 1.0];
    assert!(ldlt_solve(&mut a, &mut b));
    assert!((b[0] - 0.5).abs() < 1e-15 && b[1].abs() < 1e-15);
}

#[test]
fn invalid_models_are_rejected() {
    let mut model = ur10e();
    assert!(model.validate(6).is_ok());
    assert!(model.validate(7).is_err());
    model.links[2].mass = -1.0;
    assert!(model.validate(6).is_err());
    assert!(SerialChain::new(Vec::new()).masses::<6>().is_err());
}

fn spectral_norm_pwp(tr: &Trajectory<6>, unc: &Uncertainty<6>) -> f64 {
    let w = unc.weight();
    let pi = SMatrix::<f64, 12, 6>::from_fn(|r, c| tr.pi_final[r][c]);
    let w = SMatrix::<f64, 6, 6>::from_fn(|r, c| w[r][c]);
    let s = pi * w * pi.transpose();
    let eig = SymmetricEigen::new(s).eigenvalues;
    eig.iter().fold(0.0f64, |m, v| m.max(v.abs()))
}

/// `max over t, j of |u_j(t)| + α(Θ row)`.
fn peak_torque_tube(tr: &Trajectory<6>, unc: &Uncertainty<6>, shape: TubeShape) -> f64 {
    let mut peak = 0.0f64;
    for i in 0..tr.len() {
        for (u, row) in tr.u_at(i).iter().zip(tr.theta_at(i)) {
            peak = peak.max(u.abs() + unc.radius(shape, row));
        }
    }
    peak
}

#[test]
fn closed_loop_sensitivity_matches_finite_differences() {
    let problem = ur10e_problem(Integrator::Euler).expect("problem");
    let reference = problem
        .family()
        .curve(&problem.family().min_norm_guess().expect("guess"))
        .expect("curve");
    for integrator in [Integrator::Euler, Integrator::Rk4] {
        let grid = Grid::new(integrator, 0.005, 0.2).expect("grid");
        let sys = problem.system();
        let tr: Trajectory<6> = rollout(sys, &reference, &grid).expect("rollout");
        let dims = sys.dims();
        let pn = sys.nominal();
        let mut ws = Workspace::<f64>::new(dims);
        let (mut plus, mut minus) = (Rollout::default(), Rollout::default());
        let mut worst = 0.0f64;
        for j in 0..6 {
            let h = 1e-4 * pn[j];
            let mut p = pn;
            p[j] = pn[j] + h;
            simulate_perturbed(sys, &reference, &p, &grid, None, &mut ws, &mut plus);
            p[j] = pn[j] - h;
            simulate_perturbed(sys, &reference, &p, &grid, None, &mut ws, &mut minus);
            let (xp, up, xm, um) = (&plus.x, &plus.u, &minus.x, &minus.u);
            let fd_x: Vec<f64> = xp
                .iter()
                .zip(xm)
                .map(|(a, b)| (a - b) / (2.0 * h))
                .collect();
            let fd_u: Vec<f64> = up
                .iter()
                .zip(um)
                .map(|(a, b)| (a - b) / (2.0 * h))
                .collect();
            let ad_x: Vec<f64> = tr.pi.iter().map(|r| r[j]).collect();
            let ad_u: Vec<f64> = tr.theta.iter().map(|r| r[j]).collect();
            let (ex, eu) = (rel_err(&ad_x, &fd_x), rel_err(&ad_u, &fd_u));
            assert!(max_abs(&fd_x) > 1e-6 && max_abs(&fd_u) > 1e-3);
            worst = worst.max(ex).max(eu);
        }
        eprintln!("{integrator:?}: worst relative AD vs FD error {worst:.1e}");
        assert!(worst < 1e-6, "{integrator:?}: {worst:e}");
    }
}

#[test]
fn ur10e_golden_values_at_the_min_norm_guess() {
    let problem = ur10e_problem(Integrator::Euler).expect("problem");
    assert_eq!(problem.grid().samples, 201);
    assert_eq!(problem.family().n_free(), 18);
    let reference = problem
        .family()
        .curve(&problem.family().min_norm_guess().expect("guess"))
        .expect("curve");
    let tr: Trajectory<6> = rollout(problem.system(), &reference, problem.grid()).expect("rollout");
    let unc = problem.uncertainty();
    let norm = spectral_norm_pwp(&tr, unc);
    let box_peak = peak_torque_tube(&tr, unc, TubeShape::Hyperbox);
    let sq = TubeShape::superquadric(UR_SUPERQUADRIC_ORDER).expect("k = 10");
    let sq_peak = peak_torque_tube(&tr, unc, sq);
    let limit = paper_torque_limit(sq_peak);
    eprintln!(
        "UR10e: ‖ΠWΠᵀ‖₂ = {norm:.7}, max|u|+α_B = {box_peak:.4}, max|u|+α_Q = {sq_peak:.4}, \
         limit {limit:.2}"
    );
    assert!((norm - 0.1199994).abs() < 1e-7, "{norm}");
    assert!((box_peak - 53.488).abs() < 1e-3, "{box_peak}");
    assert!((sq_peak - 52.787).abs() < 1e-3, "{sq_peak}");
    assert!((limit - 47.84).abs() < 1e-9, "{limit}");
}

#[test]
fn ur5e_paper_golden_values_at_the_min_norm_guess() {
    let problem = ur5e_paper_problem(Integrator::Euler).expect("problem");
    let reference = problem
        .family()
        .curve(&problem.family().min_norm_guess().expect("guess"))
        .expect("curve");
    // The reference really goes from q0 to qf at rest.
    let (mut y, mut dy, mut ddy) = ([0.0; 6], [0.0; 6], [0.0; 6]);
    reference.eval(1.0, &mut y, &mut dy, &mut ddy);
    assert!((y[0] - std::f64::consts::FRAC_PI_2).abs() < 1e-12 && dy[0].abs() < 1e-12);
    let tr: Trajectory<6> = rollout(problem.system(), &reference, problem.grid()).expect("rollout");
    let unc = problem.uncertainty();
    let norm = spectral_norm_pwp(&tr, unc);
    let sq = TubeShape::superquadric(UR_SUPERQUADRIC_ORDER).expect("k = 10");
    let sq_peak = peak_torque_tube(&tr, unc, sq);
    let limit = paper_torque_limit(sq_peak);
    eprintln!("UR5e paper: ‖ΠWΠᵀ‖₂ = {norm:.7}, max|u|+α_Q = {sq_peak:.4}, limit {limit:.2}");
    assert!((norm - 0.1636934).abs() < 1e-7, "{norm}");
    assert!((sq_peak - 25.1506).abs() < 1e-4, "{sq_peak}");
    assert!((limit - 23.0).abs() < 1e-9, "{limit}");
}

/// The implicit-function derivative of the forward dynamics equals the one through the
/// factorisation, on random dual states, and the closed loop's Π and Θ with either plant agree.
#[test]
fn implicit_forward_dynamics_agrees_with_the_generic_path() {
    use sensitivity_tubes::rbd::dh::forward_dynamics_implicit;
    let model = ur10e();
    let masses = model.masses::<6>().expect("six links");
    let mut state = 12345u64;
    let mut worst = 0.0f64;
    for _ in 0..50 {
        let mut dual = |scale: f64| -> [Dual<6>; 6] {
            std::array::from_fn(|_| {
                Dual::new(
                    scale * uniform(&mut state),
                    std::array::from_fn(|_| uniform(&mut state)),
                )
            })
        };
        let (q, qd, tau) = (dual(3.0), dual(2.0), dual(40.0));
        let p: [Dual<6>; 6] = std::array::from_fn(|i| Dual::variable(masses[i], i));
        let mut d1 = ChainData::<Dual<6>, 6>::new();
        let mut d2 = ChainData::<Dual<6>, 6>::new();
        let a = forward_dynamics(&model, &mut d1, &q, &qd, &tau, &p);
        let b = forward_dynamics_implicit(&model, &mut d2, &q, &qd, &tau, &p);
        let fa: Vec<f64> = a
            .iter()
            .flat_map(|v| std::iter::once(v.re).chain(v.eps))
            .collect();
        let fb: Vec<f64> = b
            .iter()
            .flat_map(|v| std::iter::once(v.re).chain(v.eps))
            .collect();
        worst = worst.max(rel_err(&fb, &fa));
    }
    assert!(
        worst < 1e-12,
        "implicit vs generic forward dynamics: {worst:e}"
    );

    let pb = ur10e_problem(Integrator::Euler).expect("problem");
    let r = pb
        .family()
        .curve(&pb.family().min_norm_guess().expect("guess"))
        .expect("curve");
    let generic = rollout(pb.system(), &r, pb.grid()).expect("rollout");
    let mut implicit = pb.system().clone();
    implicit.implicit_dynamics = true;
    let fast = rollout(&implicit, &r, pb.grid()).expect("rollout");
    let flat = |t: &[[f64; 6]]| t.iter().flatten().copied().collect::<Vec<f64>>();
    assert!(rel_err(&fast.x, &generic.x) < 1e-12);
    assert!(rel_err(&flat(&fast.pi), &flat(&generic.pi)) < 1e-12);
    assert!(rel_err(&flat(&fast.theta), &flat(&generic.theta)) < 1e-12);
    assert!(rel_err(&flat(&fast.pi_final), &flat(&generic.pi_final)) < 1e-12);
}
