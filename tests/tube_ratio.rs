//! The tube-radius ratio `r_α = α_Q(k)/α_B` on the UR10e's input tubes (paper Fig. 4), on a
//! few random references: bounded by the ellipsoid and the hyperbox, increasing with `k`, and
//! the ellipsoid recovering about half of the hyperbox radius.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use sensitivity_tubes::paper::ur::ur10e_problem;
use sensitivity_tubes::{Integrator, TubeShape, rollout};

const ORDERS: [f64; 7] = [1.0, 2.0, 3.0, 5.0, 10.0, 20.0, 50.0];

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

#[test]
fn ratio_statistics_of_the_ur10e_input_tubes() {
    let pb = ur10e_problem(Integrator::Euler).unwrap();
    let unc = pb.uncertainty();
    let guess = pb.family().min_norm_guess().unwrap();
    let normal = Normal::new(0.0, 0.25).unwrap();
    let mut ratios: Vec<Vec<f64>> = vec![Vec::new(); ORDERS.len()];
    for seed in 0..3u64 {
        // The min-norm guess with its free control points perturbed (the examples' generator).
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let free: Vec<f64> = guess.iter().map(|g| g + normal.sample(&mut rng)).collect();
        let reference = pb.family().curve(&free).unwrap();
        let tr = rollout(pb.system(), &reference, pb.grid()).unwrap();
        assert_eq!(tr.len(), 201);
        let alpha_b: Vec<f64> = tr
            .theta
            .iter()
            .map(|row| unc.radius(TubeShape::Hyperbox, row))
            .collect();
        let cut = 1e-12 * alpha_b.iter().fold(0.0f64, |m, &v| m.max(v));
        assert!(cut > 0.0, "the input tubes must not vanish");
        for (row, &ab) in tr.theta.iter().zip(&alpha_b) {
            if ab <= cut {
                continue;
            }
            let ae = unc.radius(TubeShape::Ellipsoid, row);
            let mut prev = ae;
            for (k, &order) in ORDERS.iter().enumerate() {
                let aq = unc.radius(TubeShape::Superquadric { k: order }, row);
                let tol = 1e-12 * ab;
                assert!(
                    aq >= ae - tol && aq <= ab + tol,
                    "alpha_E <= alpha_Q <= alpha_B"
                );
                assert!(aq >= prev - tol, "alpha_Q non-decreasing in k");
                if order == 1.0 {
                    assert!((aq - ae).abs() <= tol, "k = 1 is the ellipsoid");
                }
                prev = aq;
                let r = aq / ab;
                assert!((0.0..=1.0 + 1e-12).contains(&r), "ratio {r} outside [0, 1]");
                ratios[k].push(r);
            }
        }
    }
    let medians: Vec<f64> = ratios.into_iter().map(median).collect();
    for w in medians.windows(2) {
        assert!(w[1] > w[0], "medians must increase with k: {medians:?}");
    }
    assert!(
        (0.3..=0.7).contains(&medians[0]),
        "k = 1 median {} (paper: about 0.5)",
        medians[0]
    );
    assert!(medians[4] > 0.9, "k = 10 median {}", medians[4]);
}
