//! Executable plans (`sensitivity_tubes::record::export`): a plan written as CSV and JSON reads back
//! as the reference curves at the sample times, the nominal rollout's input and tubes whose
//! margin to the limits is the evaluation's; bad periods and file names get typed errors.

use sensitivity_tubes::paper::{mass, ur};
use sensitivity_tubes::record::export::{ExportLabels, OutputKind, PlanSamples, sample_plan};
use sensitivity_tubes::task::StateLimits;
use sensitivity_tubes::{ClosedLoop, Error, Integrator, Problem, Reference, TubeShape};
use serde_json::Value;
use std::path::PathBuf;

/// A fresh folder under the system's temp dir, unique to this process and `name`.
fn temp_dir(name: &str) -> PathBuf {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos());
    let dir = std::env::temp_dir().join(format!(
        "sensitivity_tubes_export_{name}_{}_{nanos}",
        std::process::id()
    ));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-12 * a.abs().max(b.abs()).max(1.0)
}

/// The CSV read back: header and rows of numbers.
fn read_csv(path: &PathBuf) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header = lines
        .next()
        .unwrap()
        .split(',')
        .map(str::to_string)
        .collect();
    let rows = lines
        .map(|l| l.split(',').map(|v| v.parse::<f64>().unwrap()).collect())
        .collect();
    (header, rows)
}

fn rows(v: &Value, key: &str) -> Vec<Vec<f64>> {
    v[key]
        .as_array()
        .unwrap_or_else(|| panic!("key {key}"))
        .iter()
        .map(|r| {
            r.as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_f64().unwrap())
                .collect()
        })
        .collect()
}

/// The samples as read back from a file, in the struct's layout.
struct Read {
    t: Vec<f64>,
    y: Vec<Vec<f64>>,
    dy: Vec<Vec<f64>>,
    ddy: Vec<Vec<f64>>,
    u: Vec<Vec<f64>>,
    lower: Vec<Vec<f64>>,
    upper: Vec<Vec<f64>>,
    x_lower: Vec<Vec<f64>>,
    x_upper: Vec<Vec<f64>>,
}

fn from_csv(path: &PathBuf, ny: usize, nu: usize, ns: usize) -> (Vec<String>, Read) {
    let (header, data) = read_csv(path);
    assert_eq!(header.len(), 1 + 3 * ny + 3 * nu + 2 * ns);
    let block = |i: usize, start: usize, w: usize| data[i][start..start + w].to_vec();
    let n = data.len();
    let ns_rows = if ns == 0 { 0 } else { n };
    let r = Read {
        t: data.iter().map(|r| r[0]).collect(),
        y: (0..n).map(|i| block(i, 1, ny)).collect(),
        dy: (0..n).map(|i| block(i, 1 + ny, ny)).collect(),
        ddy: (0..n).map(|i| block(i, 1 + 2 * ny, ny)).collect(),
        u: (0..n).map(|i| block(i, 1 + 3 * ny, nu)).collect(),
        lower: (0..n).map(|i| block(i, 1 + 3 * ny + nu, nu)).collect(),
        upper: (0..n).map(|i| block(i, 1 + 3 * ny + 2 * nu, nu)).collect(),
        x_lower: (0..ns_rows)
            .map(|i| block(i, 1 + 3 * ny + 3 * nu, ns))
            .collect(),
        x_upper: (0..ns_rows)
            .map(|i| block(i, 1 + 3 * ny + 3 * nu + ns, ns))
            .collect(),
    };
    (header, r)
}

fn from_json(path: &PathBuf, kind: OutputKind) -> (Value, Read) {
    let v: Value = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let [kp, kv, ka, _] = kind.keys();
    let opt = |k: &str| {
        if v.get(k).is_some() {
            rows(&v, k)
        } else {
            Vec::new()
        }
    };
    let r = Read {
        t: v["t"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect(),
        y: rows(&v, kp),
        dy: rows(&v, kv),
        ddy: rows(&v, ka),
        u: rows(&v, "u"),
        lower: rows(&v, "u_lower"),
        upper: rows(&v, "u_upper"),
        x_lower: opt("x_lower"),
        x_upper: opt("x_upper"),
    };
    (v, r)
}

/// Every sample read back against the reference at its time and the rollout at its index;
/// the bit-exact round trip of the numbers against `s`.
fn check_read<Sys: ClosedLoop<NP>, const NP: usize>(
    pb: &Problem<Sys, NP>,
    reference: &dyn Reference,
    s: &PlanSamples,
    r: &Read,
    stride: usize,
) {
    let ev = pb.evaluate(reference, &[TubeShape::Hyperbox]).unwrap();
    let tr = &ev.trajectory;
    let ny = reference.ny();
    assert_eq!(r.t.len(), (pb.grid().samples - 1) / stride + 1);
    assert_eq!(r.t[0], 0.0);
    assert!(close(*r.t.last().unwrap(), pb.grid().tf));
    let (mut y, mut dy, mut ddy) = (vec![0.0; ny], vec![0.0; ny], vec![0.0; ny]);
    for (k, &t) in r.t.iter().enumerate() {
        let i = k * stride;
        assert!(close(t, tr.t[i]), "t[{k}] = {t} vs {}", tr.t[i]);
        reference.eval(t, &mut y, &mut dy, &mut ddy);
        for j in 0..ny {
            assert!(close(r.y[k][j], y[j]), "y[{k}][{j}]");
            assert!(close(r.dy[k][j], dy[j]), "dy[{k}][{j}]");
            assert!(close(r.ddy[k][j], ddy[j]), "ddy[{k}][{j}]");
        }
        for (j, &u) in tr.u_at(i).iter().enumerate() {
            assert!(close(r.u[k][j], u), "u[{k}][{j}]");
            assert!(r.lower[k][j] <= u && u <= r.upper[k][j]);
        }
    }
    // the files hold the struct's numbers exactly
    assert_eq!(r.t, s.t);
    assert_eq!(r.y, s.y);
    assert_eq!(r.dy, s.dy);
    assert_eq!(r.ddy, s.ddy);
    assert_eq!(r.u, s.u);
    assert_eq!(r.lower, s.u_lower);
    assert_eq!(r.upper, s.u_upper);
    assert_eq!(r.x_lower, s.x_lower);
    assert_eq!(r.x_upper, s.x_upper);
}

/// `min over samples and inputs of (limit − u_upper, u_lower + limit)`.
fn margin(r: &Read, limits: &[f64]) -> f64 {
    let mut m = f64::INFINITY;
    for (lo, up) in r.lower.iter().zip(&r.upper) {
        for (c, l) in limits.iter().enumerate() {
            m = m.min(l - up[c]).min(lo[c] + l);
        }
    }
    m
}

#[test]
fn mass_plan_round_trips_through_csv_and_json() {
    let pb = mass::paper_problem(Integrator::Euler, 9).unwrap();
    let plan = mass::paper_solution(&mass::RES_SQ).unwrap();
    let dir = temp_dir("mass");
    let labels = ExportLabels::cartesian(["x", "y", "z"]);
    let s = sample_plan(&pb, &plan, TubeShape::Hyperbox, None, labels).unwrap();
    assert_eq!(s.len(), pb.grid().samples);
    assert_eq!(s.period, pb.grid().ts);
    assert!(s.states.is_empty() && s.x_lower.is_empty());
    let ev = pb.evaluate(&plan, &[TubeShape::Hyperbox]).unwrap();
    let limits = pb.symmetric_input_limits().unwrap().to_vec();
    let expected = ev.margin_of(TubeShape::Hyperbox).unwrap();

    let csv = dir.join("plan.csv");
    s.write(&csv).unwrap();
    let (header, r) = from_csv(&csv, 3, 3, 0);
    assert_eq!(header[0], "t [s]");
    assert_eq!(header[1], "x.y [m]");
    assert_eq!(header[4], "x.dy [m/s]");
    assert_eq!(header[7], "x.ddy [m/s^2]");
    assert_eq!(header[10], "x.u [N]");
    assert_eq!(header[13], "x.u_lower [N]");
    assert_eq!(header[18], "z.u_upper [N]");
    check_read(&pb, &plan, &s, &r, 1);
    let m = margin(&r, &limits);
    assert!(
        close(m, expected),
        "csv margin {m} vs evaluation {expected}"
    );

    let json = dir.join("plan.json");
    s.write(&json).unwrap();
    let (v, r) = from_json(&json, OutputKind::Cartesian);
    for key in ["t", "y", "dy", "ddy", "u", "u_lower", "u_upper", "axes"] {
        assert!(v.get(key).is_some(), "key {key}");
    }
    assert!(v.get("q").is_none() && v.get("x_lower").is_none());
    assert_eq!(v["axes"], serde_json::json!(["x", "y", "z"]));
    assert_eq!(v["units"]["ddy"], "m/s^2");
    assert_eq!(v["units"]["u"], "N");
    check_read(&pb, &plan, &s, &r, 1);
    let m = margin(&r, &limits);
    assert!(
        close(m, expected),
        "json margin {m} vs evaluation {expected}"
    );

    // every 4th sample (20 ms): t = 0, 0.02, …, 5 s
    let s4 = sample_plan(
        &pb,
        &plan,
        TubeShape::Hyperbox,
        Some(0.02),
        ExportLabels::cartesian(["x", "y", "z"]),
    )
    .unwrap();
    let csv4 = dir.join("plan4.CSV");
    s4.write(&csv4).unwrap();
    let (_, r4) = from_csv(&csv4, 3, 3, 0);
    assert_eq!(r4.t.len(), 251);
    check_read(&pb, &plan, &s4, &r4, 4);
    // the whole horizon in one step: its two ends
    let s_end = sample_plan(
        &pb,
        &plan,
        TubeShape::Ellipsoid,
        Some(5.0),
        ExportLabels::cartesian(["x", "y", "z"]),
    )
    .unwrap();
    assert_eq!(s_end.t, vec![0.0, 5.0]);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn state_limits_give_state_tubes() {
    let pb = mass::paper_problem(Integrator::Euler, 9).unwrap();
    let inf = f64::INFINITY;
    let pb = pb
        .to_builder()
        .term(StateLimits::symmetric(vec![inf, inf, inf, 2.0, 2.0, 2.0]).unwrap())
        .build()
        .unwrap();
    let plan = mass::paper_solution(&mass::RES_SQ).unwrap();
    let s = sample_plan(
        &pb,
        &plan,
        TubeShape::Hyperbox,
        None,
        ExportLabels::cartesian(["x", "y", "z"]),
    )
    .unwrap();
    assert_eq!(s.states, vec![3, 4, 5]);
    let ev = pb.evaluate(&plan, &[TubeShape::Hyperbox]).unwrap();
    let tr = &ev.trajectory;
    for (i, (lo, up)) in s.x_lower.iter().zip(&s.x_upper).enumerate() {
        for (c, &k) in s.states.iter().enumerate() {
            let x = tr.x_at(i)[k];
            let a = if i < pb.tube_skip() {
                0.0
            } else {
                pb.uncertainty()
                    .radius(TubeShape::Hyperbox, &tr.pi_at(i)[k])
            };
            assert!(
                close(lo[c], x - a) && close(up[c], x + a),
                "sample {i} state {k}"
            );
        }
    }
    let dir = temp_dir("states");
    let json = dir.join("plan.json");
    s.write(&json).unwrap();
    let (v, r) = from_json(&json, OutputKind::Cartesian);
    assert_eq!(v["states"][0]["name"], "x.dy");
    assert_eq!(v["states"][0]["unit"], "m/s");
    check_read(&pb, &plan, &s, &r, 1);
    let csv = dir.join("plan.csv");
    s.write(&csv).unwrap();
    let (header, r) = from_csv(&csv, 3, 3, 3);
    assert_eq!(header[19], "x.dy.x_lower [m/s]");
    assert_eq!(header[24], "z.dy.x_upper [m/s]");
    check_read(&pb, &plan, &s, &r, 1);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn arm_plan_exports_joint_keys() {
    let pb = ur::ur10e_problem(Integrator::Euler).unwrap();
    let guess = pb
        .family()
        .curve(&pb.family().min_norm_guess().unwrap())
        .unwrap();
    let joints: Vec<String> = (1..=6).map(|j| format!("joint_{j}")).collect();
    let s = sample_plan(
        &pb,
        &guess,
        TubeShape::Hyperbox,
        None,
        ExportLabels::arm(joints.clone()),
    )
    .unwrap();
    let dir = temp_dir("arm");
    let json = dir.join("plan.json");
    s.write(&json).unwrap();
    let (v, r) = from_json(&json, OutputKind::Joints);
    for key in ["t", "q", "qd", "qdd", "u", "u_lower", "u_upper", "joints"] {
        assert!(v.get(key).is_some(), "key {key}");
    }
    assert!(v.get("y").is_none());
    assert_eq!(v["joints"], serde_json::json!(joints));
    assert_eq!(v["units"]["qdd"], "rad/s^2");
    check_read(&pb, &guess, &s, &r, 1);
    let ev = pb.evaluate(&guess, &[TubeShape::Hyperbox]).unwrap();
    let limits = pb.symmetric_input_limits().unwrap().to_vec();
    let expected = ev.margin_of(TubeShape::Hyperbox).unwrap();
    let m = margin(&r, &limits);
    assert!(close(m, expected), "margin {m} vs evaluation {expected}");
    let csv = dir.join("plan.csv");
    s.write(&csv).unwrap();
    let (header, r) = from_csv(&csv, 6, 6, 0);
    assert_eq!(header[1], "joint_1.q [rad]");
    assert_eq!(header[7], "joint_1.qd [rad/s]");
    assert_eq!(header[13], "joint_1.qdd [rad/s^2]");
    assert_eq!(header[19], "joint_1.u [Nm]");
    assert_eq!(header[25], "joint_1.u_lower [Nm]");
    assert_eq!(header[31], "joint_1.u_upper [Nm]");
    check_read(&pb, &guess, &s, &r, 1);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_periods_labels_and_extensions_are_typed_errors() {
    let pb = mass::paper_problem(Integrator::Euler, 9).unwrap();
    let plan = mass::paper_solution(&mass::RES_SQ).unwrap();
    let labels = || ExportLabels::cartesian(["x", "y", "z"]);
    // not a whole multiple of 5 ms, not dividing 5 s, non-positive, non-finite, past t_f
    for period in [
        0.0075,
        0.003,
        0.015,
        0.0,
        -0.005,
        f64::NAN,
        f64::INFINITY,
        10.0,
    ] {
        let e = sample_plan(&pb, &plan, TubeShape::Hyperbox, Some(period), labels()).unwrap_err();
        assert!(
            matches!(e, Error::ExportPeriod { ts, tf, .. } if ts == 0.005 && tf == 5.0),
            "{period}: {e:?}"
        );
        assert!(e.to_string().contains("whole multiple"), "{e}");
    }
    // within 1e-9 relative of a multiple: accepted, on the grid's own times
    let s = sample_plan(
        &pb,
        &plan,
        TubeShape::Hyperbox,
        Some(0.01 * (1.0 + 1e-12)),
        labels(),
    )
    .unwrap();
    assert_eq!(s.len(), 501);
    assert_eq!(s.t[1], pb.grid().time(2));
    // labels that do not fit the system
    let e = sample_plan(
        &pb,
        &plan,
        TubeShape::Hyperbox,
        None,
        ExportLabels::cartesian(["x", "y"]),
    )
    .unwrap_err();
    assert!(
        matches!(
            e,
            Error::DimensionMismatch {
                expected: 3,
                got: 2,
                ..
            }
        ),
        "{e:?}"
    );
    // a shape the box does not have
    assert!(sample_plan(&pb, &plan, TubeShape::Gaussian { z: 2.0 }, None, labels()).is_err());
    // an extension that is neither csv nor json: nothing written
    let dir = temp_dir("ext");
    let s = sample_plan(&pb, &plan, TubeShape::Hyperbox, Some(1.0), labels()).unwrap();
    for name in ["plan.txt", "plan"] {
        let path = dir.join(name);
        assert!(matches!(s.write(&path), Err(Error::Unsupported { .. })));
        assert!(!path.exists());
    }
    // a folder that cannot be made: an I/O error, not a panic
    let blocker = dir.join("file");
    std::fs::write(&blocker, "x").unwrap();
    assert!(matches!(
        s.write(blocker.join("plan.csv")),
        Err(Error::Io { .. })
    ));
    let _ = std::fs::remove_dir_all(&dir);
}
