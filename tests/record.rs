//! The MCAP recorder: a synthetic run (helix, made-up tubes) read back with the `mcap` crate.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use foxglove::messages::{FrameTransforms, SceneUpdate};
use glam::{DQuat, DVec3};
use prost::Message;
use sensitivity_tubes::Error;
use sensitivity_tubes::record::{
    DrawTrace, EPOCH_NS, ITERATION_STEP_NS, IterationStats, PlanTrace, Recorder, TubeBounds, sim_ns,
};

/// A fresh, empty directory under Cargo's per-target temp dir.
fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("record_{name}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("create scratch dir");
    dir
}

/// Mirror of `InputTubeSample` for decoding with prost (field numbers in declaration order).
#[derive(Clone, PartialEq, prost::Message)]
struct InputTubeMirror {
    #[prost(uint64, tag = "1")]
    sample: u64,
    #[prost(double, tag = "2")]
    t: f64,
    #[prost(double, repeated, tag = "3")]
    u: Vec<f64>,
    #[prost(double, repeated, tag = "4")]
    box_upper: Vec<f64>,
    #[prost(double, repeated, tag = "5")]
    box_lower: Vec<f64>,
    #[prost(double, repeated, tag = "6")]
    sq_upper: Vec<f64>,
    #[prost(double, repeated, tag = "7")]
    sq_lower: Vec<f64>,
    #[prost(double, repeated, tag = "8")]
    ell_upper: Vec<f64>,
    #[prost(double, repeated, tag = "9")]
    ell_lower: Vec<f64>,
    #[prost(double, repeated, tag = "10")]
    limit: Vec<f64>,
    #[prost(double, repeated, tag = "11")]
    limit_lower: Vec<f64>,
}

/// Mirror of `MpcSample`.
#[derive(Clone, PartialEq, prost::Message)]
struct MpcSampleMirror {
    #[prost(double, tag = "1")]
    t: f64,
    #[prost(double, repeated, tag = "2")]
    y: Vec<f64>,
    #[prost(double, repeated, tag = "3")]
    y_ref: Vec<f64>,
    #[prost(double, repeated, tag = "4")]
    u: Vec<f64>,
    #[prost(double, repeated, tag = "5")]
    limit: Vec<f64>,
    #[prost(double, repeated, tag = "6")]
    limit_lower: Vec<f64>,
}

/// Mirror of `MonteCarloSample`.
#[derive(Clone, PartialEq, prost::Message)]
struct DrawMirror {
    #[prost(uint64, tag = "1")]
    draw: u64,
    #[prost(uint64, tag = "2")]
    sample: u64,
    #[prost(double, tag = "3")]
    t: f64,
    #[prost(double, repeated, tag = "4")]
    u: Vec<f64>,
    #[prost(double, repeated, tag = "5")]
    x: Vec<f64>,
    #[prost(bool, tag = "6")]
    left_box: bool,
    #[prost(bool, tag = "7")]
    left_sq: bool,
    #[prost(bool, tag = "8")]
    left_ell: bool,
}

const N: usize = 25;
const NU: usize = 3;
const NX: usize = 6;

/// Synthetic plan data: a helix with tubes growing over time.
struct Synthetic {
    t: Vec<f64>,
    u: Vec<f64>,
    x: Vec<f64>,
    ub: [Vec<f64>; 6],
    xb: [Vec<f64>; 6],
    path: Vec<[f64; 3]>,
    half: Vec<[f64; 3]>,
}

fn synthetic() -> Synthetic {
    let t: Vec<f64> = (0..N).map(|i| 0.1 * i as f64).collect();
    let mut s = Synthetic {
        t: t.clone(),
        u: vec![],
        x: vec![],
        ub: Default::default(),
        xb: Default::default(),
        path: vec![],
        half: vec![],
    };
    for &ti in &t {
        let p = [ti.cos(), ti.sin(), 0.2 * ti];
        s.path.push(p);
        s.half.push([0.01 + 0.02 * ti, 0.02 + 0.01 * ti, 0.01]);
        for j in 0..NU {
            let u = (ti + j as f64).sin() * 5.0;
            let r = 1.0 + ti + j as f64;
            s.u.push(u);
            for (k, scale) in [1.0, -1.0, 0.9, -0.9, 0.7, -0.7].into_iter().enumerate() {
                s.ub[k].push(u + scale * r);
            }
        }
        for j in 0..NX {
            let x = p.get(j).copied().unwrap_or(0.1 * j as f64);
            s.x.push(x);
            for (k, scale) in [1.0, -1.0, 0.9, -0.9, 0.7, -0.7].into_iter().enumerate() {
                s.xb[k].push(x + scale * 0.05 * (1.0 + ti));
            }
        }
    }
    s
}

fn bounds(b: &[Vec<f64>; 6]) -> TubeBounds<'_> {
    TubeBounds {
        box_upper: &b[0],
        box_lower: &b[1],
        sq_upper: &b[2],
        sq_lower: &b[3],
        ell_upper: &b[4],
        ell_lower: &b[5],
    }
}

const LIMIT: [f64; NU] = [16.0, 16.0, 20.0];

fn plan(s: &Synthetic) -> PlanTrace<'_> {
    PlanTrace {
        t: &s.t,
        nu: NU,
        u: &s.u,
        u_tubes: bounds(&s.ub),
        limit: &LIMIT,
        limit_lower: None,
        nx: NX,
        x: &s.x,
        x_tubes: bounds(&s.xb),
    }
}

const ITERS: u64 = 4;
const K: usize = 5;
const M: usize = 7;
const DRAWS: u64 = 3;

/// Writes every kind of record and returns what the file must hold per topic.
fn write_all(rec: &mut Recorder, s: &Synthetic) -> BTreeMap<String, u64> {
    for it in 0..ITERS {
        let paths: Vec<[f64; 3]> = (0..K * M)
            .map(|q| [q as f64 * 0.01, it as f64, (q % M) as f64])
            .collect();
        let weights: Vec<f64> = (0..K).map(|k| (k + 1) as f64).collect();
        let stats = IterationStats {
            iteration: it,
            rollouts: 64,
            best_cost: 10.0 / (it + 1) as f64,
            ..Default::default()
        };
        rec.iteration(&stats, &paths, M, &weights)
            .expect("iteration");
    }
    rec.plan(&plan(s)).expect("plan");
    rec.scene(&s.t, &s.path, &s.half).expect("scene");
    let links: Vec<Vec<(DVec3, DQuat)>> = s
        .path
        .iter()
        .map(|p| {
            vec![
                (DVec3::ZERO, DQuat::IDENTITY),
                (DVec3::new(0.0, 0.0, 0.5), DQuat::IDENTITY),
                (DVec3::from_array(*p), DQuat::from_rotation_z(0.3)),
            ]
        })
        .collect();
    rec.arm(&s.t, &links, 0.03).expect("arm");
    for d in 0..DRAWS {
        let u: Vec<f64> = s.u.iter().map(|u| u + 0.1 * d as f64).collect();
        let flags: Vec<bool> = (0..N).map(|i| i % (d as usize + 2) == 0).collect();
        rec.montecarlo(&DrawTrace {
            draw: d,
            t: &s.t,
            nu: NU,
            u: &u,
            nx: NX,
            x: &s.x,
            left_box: &flags,
            left_sq: &flags,
            left_ell: &[true; N],
        })
        .expect("montecarlo");
    }
    let n = N as u64;
    let mut expected: BTreeMap<String, u64> = [
        ("/optim/stats", ITERS),
        ("/optim/rollouts", ITERS),
        ("/plan/inputs", n),
        ("/plan/states", n),
        ("/scene/plan", 1),
        ("/scene/marker", n),
        ("/tf", n),
        ("/scene/arm", n),
    ]
    .into_iter()
    .map(|(k, v)| (k.to_string(), v))
    .collect();
    for d in 0..DRAWS {
        expected.insert(format!("/montecarlo/draw_{d}"), n);
    }
    expected
}

/// Reads a file back: summary and index present and consistent, every channel with a
/// protobuf schema, timestamps monotone per channel. Returns the messages per topic.
fn read_back(path: &Path) -> BTreeMap<String, Vec<(u64, Vec<u8>)>> {
    let bytes = std::fs::read(path).expect("read mcap");
    let summary = mcap::Summary::read(&bytes)
        .expect("summary parses")
        .expect("summary present");
    let stats = summary.stats.as_ref().expect("statistics present");
    assert!(!summary.chunk_indexes.is_empty(), "chunk index present");
    for ci in &summary.chunk_indexes {
        assert_eq!(ci.compression, "zstd");
    }
    for ch in summary.channels.values() {
        assert_eq!(ch.message_encoding, "protobuf", "{}", ch.topic);
        let schema = ch.schema.as_ref().expect("every channel has a schema");
        assert_eq!(schema.encoding, "protobuf", "{}", ch.topic);
        assert!(!schema.data.is_empty(), "{}: descriptor embedded", ch.topic);
        let set = foxglove::prost_types::FileDescriptorSet::decode(&schema.data[..])
            .expect("schema is a FileDescriptorSet");
        let (pkg, name) = schema.name.split_once('.').expect("package.Type");
        assert!(
            set.file
                .iter()
                .any(|f| f.package() == pkg && f.message_type.iter().any(|m| m.name() == name)),
            "{}: descriptor defines {}",
            ch.topic,
            schema.name
        );
        if !schema.name.starts_with("foxglove.") {
            assert_eq!(pkg, name.to_lowercase(), "custom schema name");
        }
    }

    // Messages through the index, per chunk.
    let mut indexed: BTreeMap<String, u64> = BTreeMap::new();
    for ci in &summary.chunk_indexes {
        for (ch, entries) in summary.read_message_indexes(&bytes, ci).expect("index") {
            *indexed.entry(ch.topic.clone()).or_default() += entries.len() as u64;
        }
    }

    let mut by_topic: BTreeMap<String, Vec<(u64, Vec<u8>)>> = BTreeMap::new();
    for msg in mcap::MessageStream::new(&bytes).expect("stream") {
        let msg = msg.expect("message");
        by_topic
            .entry(msg.channel.topic.clone())
            .or_default()
            .push((msg.log_time, msg.data.to_vec()));
    }
    let linear: BTreeMap<String, u64> = by_topic
        .iter()
        .map(|(k, v)| (k.clone(), v.len() as u64))
        .collect();
    assert_eq!(indexed, linear, "index agrees with a linear read");
    assert_eq!(stats.message_count, linear.values().sum::<u64>());
    for (id, count) in &stats.channel_message_counts {
        let topic = &summary.channels[id].topic;
        assert_eq!(linear.get(topic), Some(count), "statistics of {topic}");
    }
    for (topic, msgs) in &by_topic {
        assert!(
            msgs.windows(2).all(|w| w[0].0 <= w[1].0),
            "{topic}: log times monotone"
        );
        assert!(
            msgs.iter().all(|m| m.0 >= EPOCH_NS),
            "{topic}: on the sim clock"
        );
    }
    by_topic
}

#[test]
fn synthetic_run_reads_back() {
    let dir = scratch("synthetic");
    let path = dir.join("run.mcap");
    let s = synthetic();
    let mut rec = Recorder::create(&path).expect("create");
    assert!(rec.temp_path().exists());
    let expected = write_all(&mut rec, &s);
    assert_eq!(rec.counts(), &expected);
    let summary = rec.finish().expect("finish");
    assert_eq!(summary.path, path);
    assert_eq!(summary.counts, expected);
    assert!(path.exists());
    assert!(!dir.join("run.mcap.tmp").exists(), "temp file renamed");

    let msgs = read_back(&path);
    let counts: BTreeMap<String, u64> = msgs
        .iter()
        .map(|(k, v)| (k.clone(), v.len() as u64))
        .collect();
    assert_eq!(counts, expected, "file holds what finish() reported");

    // An input-tube sample decodes to the values written, at its sim time.
    let (log_time, data) = &msgs["/plan/inputs"][7];
    assert_eq!(*log_time, sim_ns(s.t[7]));
    let m = InputTubeMirror::decode(&data[..]).expect("decode InputTubeSample");
    assert_eq!(m.sample, 7);
    assert_eq!(m.t, s.t[7]);
    assert_eq!(m.u, s.u[7 * NU..8 * NU]);
    assert_eq!(m.box_upper, s.ub[0][7 * NU..8 * NU]);
    assert_eq!(m.box_lower, s.ub[1][7 * NU..8 * NU]);
    assert_eq!(m.sq_upper, s.ub[2][7 * NU..8 * NU]);
    assert_eq!(m.ell_lower, s.ub[5][7 * NU..8 * NU]);
    assert_eq!(m.limit, LIMIT);
    assert_eq!(m.limit_lower, LIMIT.map(|l| -l));

    // The plan scene: the path as a line strip and one tube box per sample.
    let (log_time, data) = &msgs["/scene/plan"][0];
    assert_eq!(*log_time, EPOCH_NS);
    let update = SceneUpdate::decode(&data[..]).expect("decode SceneUpdate");
    let path_entity = update
        .entities
        .iter()
        .find(|e| e.id == "plan_path")
        .expect("plan_path entity");
    assert_eq!(path_entity.frame_id, "world");
    let ts = path_entity.timestamp.expect("entity timestamp");
    assert_eq!(ts.total_nanos(), EPOCH_NS, "entity on the sim clock");
    let pts = &path_entity.lines[0].points;
    assert_eq!(pts.len(), N);
    for (p, q) in pts.iter().zip(&s.path) {
        assert_eq!([p.x, p.y, p.z], *q);
    }
    let tube = update
        .entities
        .iter()
        .find(|e| e.id == "plan_tube")
        .expect("plan_tube entity");
    assert_eq!(tube.cubes.len(), N);
    let size = tube.cubes[3].size.expect("cube size");
    assert_eq!(
        [size.x, size.y, size.z],
        s.half[3].map(|h| 2.0 * h),
        "cube is the hyperbox"
    );

    // The moving marker keeps one entity id, stamped per sample.
    for (i, (log_time, data)) in msgs["/scene/marker"].iter().enumerate() {
        let u = SceneUpdate::decode(&data[..]).expect("decode marker");
        assert_eq!(u.entities.len(), 1);
        assert_eq!(u.entities[0].id, "marker");
        let ts = u.entities[0].timestamp.expect("timestamp");
        assert_eq!(ts.total_nanos(), *log_time);
        assert_eq!(*log_time, sim_ns(s.t[i]));
    }
    let tf = FrameTransforms::decode(&msgs["/tf"][4].1[..]).expect("decode tf");
    let tr = &tf.transforms[0];
    assert_eq!(
        (tr.parent_frame_id.as_str(), tr.child_frame_id.as_str()),
        ("world", "marker")
    );
    let v = tr.translation.expect("translation");
    assert_eq!([v.x, v.y, v.z], s.path[4]);

    // Iterations on their documented clock, rollouts as one LINE_LIST with per-point colours.
    for (i, (log_time, data)) in msgs["/optim/rollouts"].iter().enumerate() {
        assert_eq!(*log_time, EPOCH_NS + i as u64 * ITERATION_STEP_NS);
        let u = SceneUpdate::decode(&data[..]).expect("decode rollouts");
        let e = u
            .entities
            .iter()
            .find(|e| e.id == "rollouts")
            .expect("rollouts");
        let line = &e.lines[0];
        assert_eq!(line.points.len(), 2 * K * (M - 1));
        assert_eq!(line.colors.len(), line.points.len());
        let best = u
            .entities
            .iter()
            .find(|e| e.id == "best_rollout")
            .expect("best");
        let first = &best.lines[0].points[0];
        assert_eq!(
            first.x,
            ((K - 1) * M) as f64 * 0.01,
            "heaviest rollout highlighted"
        );
        assert_eq!(first.y, i as f64);
    }

    // A Monte Carlo sample decodes with its flags.
    let m = DrawMirror::decode(&msgs["/montecarlo/draw_2"][4].1[..]).expect("decode draw");
    assert_eq!((m.draw, m.sample), (2, 4));
    assert!(m.left_box && m.left_sq && m.left_ell);
    assert_eq!(m.u[0], s.u[4 * NU] + 0.2);
    assert_eq!(m.x, s.x[4 * NX..5 * NX]);
}

#[test]
fn unwritable_paths_give_io_errors() {
    let dir = scratch("unwritable");
    let missing = dir.join("no_such_dir").join("run.mcap");
    match Recorder::create(&missing) {
        Err(Error::Io { what, kind }) => {
            assert_eq!(what, "MCAP log");
            assert_eq!(kind, std::io::ErrorKind::NotFound);
        }
        other => panic!("expected Error::Io, got {other:?}"),
    }
    match Recorder::create(&dir) {
        Err(Error::Io { what, kind }) => {
            assert_eq!(what, "MCAP log");
            assert_eq!(kind, std::io::ErrorKind::IsADirectory);
        }
        other => panic!("expected Error::Io for a directory, got {other:?}"),
    }
    // A file used as a directory.
    let file = dir.join("plain_file");
    std::fs::write(&file, b"x").expect("write");
    assert!(matches!(
        Recorder::create(file.join("run.mcap")),
        Err(Error::Io {
            what: "MCAP log",
            ..
        })
    ));
}

/// A run that stops with an error part-way: `?` drops the recorder unfinished.
fn interrupted_run(
    path: &Path,
    s: &Synthetic,
    logged: &mut BTreeMap<String, u64>,
) -> Result<(), Error> {
    let mut rec = Recorder::create(path)?;
    rec.plan(&plan(s))?;
    rec.scene(&s.t, &s.path, &s.half)?;
    *logged = rec.counts().clone();
    // A Monte Carlo draw with too few flags: the error ends the run.
    rec.montecarlo(&DrawTrace {
        draw: 0,
        t: &s.t,
        nu: NU,
        u: &s.u,
        nx: 0,
        x: &[],
        left_box: &[false; 3],
        left_sq: &[false; 3],
        left_ell: &[false; 3],
    })?;
    rec.finish()?;
    Ok(())
}

#[test]
fn interrupted_run_leaves_a_readable_partial_file() {
    let dir = scratch("interrupted");
    let path = dir.join("run.mcap");
    let s = synthetic();
    let mut logged = BTreeMap::new();
    let err = interrupted_run(&path, &s, &mut logged).expect_err("the run fails part-way");
    assert!(matches!(err, Error::DimensionMismatch { .. }), "{err:?}");
    assert!(logged["/plan/inputs"] > 0);
    assert!(
        !path.exists(),
        "an unfinished run never takes the final name"
    );
    assert!(!dir.join("run.mcap.tmp").exists());
    let partial = dir.join("run.mcap.partial");
    assert!(partial.exists(), "dropped recorder leaves <path>.partial");
    let msgs = read_back(&partial);
    let counts: BTreeMap<String, u64> = msgs
        .iter()
        .map(|(k, v)| (k.clone(), v.len() as u64))
        .collect();
    assert_eq!(
        counts, logged,
        "everything logged before the error is in the file"
    );
    assert!(
        !counts.contains_key("/montecarlo/draw_0"),
        "nothing from the failed call"
    );
}

#[test]
fn validation_errors_write_nothing() {
    let dir = scratch("validation");
    let s = synthetic();
    let mut rec = Recorder::create(dir.join("run.mcap")).expect("create");
    let mut p = plan(&s);
    p.limit = &[1.0];
    assert!(matches!(
        rec.plan(&p),
        Err(Error::DimensionMismatch {
            expected: 3,
            got: 1,
            ..
        })
    ));
    let t_bad = [0.0, f64::NAN];
    assert!(matches!(
        rec.scene(&t_bad, &s.path[..2], &s.half[..2]),
        Err(Error::NonFinite { .. })
    ));
    let t_back = [0.2, 0.1];
    assert!(matches!(
        rec.scene(&t_back, &s.path[..2], &s.half[..2]),
        Err(Error::OutOfRange { .. })
    ));
    rec.plan(&plan(&s)).expect("plan");
    // A second plan would send the topic's clock back.
    assert!(matches!(rec.plan(&plan(&s)), Err(Error::OutOfRange { .. })));
    let stats = IterationStats {
        iteration: 3,
        ..Default::default()
    };
    rec.iteration(&stats, &[], 0, &[]).expect("iteration 3");
    let stats = IterationStats {
        iteration: 2,
        ..Default::default()
    };
    assert!(matches!(
        rec.iteration(&stats, &[], 0, &[]),
        Err(Error::OutOfRange { .. })
    ));
    let summary = rec.finish().expect("finish");
    assert_eq!(summary.counts["/plan/inputs"], N as u64);
    assert_eq!(summary.counts["/optim/stats"], 1);
    assert!(!summary.counts.contains_key("/scene/marker"));
    let counts: BTreeMap<String, u64> = read_back(&summary.path)
        .into_iter()
        .map(|(k, v)| (k, v.len() as u64))
        .collect();
    assert_eq!(counts, summary.counts);
}

/// The mass example's recording path on a short real run: planner observer, plan with its
/// tubes, 3D scene and Monte Carlo draws, read back and compared with what was computed.
#[test]
fn mass_planning_run_reads_back() {
    use sensitivity_tubes::eval::montecarlo::{self, MonteCarlo};
    use sensitivity_tubes::paper::mass;
    use sensitivity_tubes::planner::{Planner, PlannerConfig};
    use sensitivity_tubes::record::{PlannerLog, record_montecarlo, record_plan};
    use sensitivity_tubes::tube::Envelope;
    use sensitivity_tubes::{Integrator, Reference, TubeShape};

    let dir = scratch("mass_run");
    let path = dir.join("mass.mcap");
    let pb = mass::paper_problem(Integrator::Euler, 9).expect("problem");
    let mut rec = Recorder::create(&path).expect("create");
    let iterations = 6;
    let mut planner = Planner::new(
        &pb,
        PlannerConfig {
            samples: 16,
            max_iterations: iterations,
            stall_iterations: 0,
            ..PlannerConfig::default()
        },
    )
    .expect("planner");
    let points = 20;
    let plan = {
        let mut log = PlannerLog::new(&mut rec, 4, |free: &[f64], out: &mut Vec<[f64; 3]>| {
            let r = pb.family().curve(free).expect("curve");
            let (mut y, mut dy, mut ddy) = ([0.0; 3], [0.0; 3], [0.0; 3]);
            for j in 0..points {
                r.eval(
                    5.0 * j as f64 / (points - 1) as f64,
                    &mut y,
                    &mut dy,
                    &mut ddy,
                );
                out.push(y);
            }
        });
        // a recording error would stop the run with that error
        planner.optimise(&mut log).expect("optimise")
    };
    let shapes = [
        TubeShape::Hyperbox,
        TubeShape::Superquadric { k: 50.0 },
        TubeShape::Ellipsoid,
    ];
    let ev = pb.evaluate(&plan.reference, &shapes).expect("evaluate");
    let tr = &ev.trajectory;
    record_plan(&mut rec, &pb, tr, 50.0).expect("plan");
    let (pos, half) = mass::position_tube(tr, pb.uncertainty());
    rec.scene(&tr.t, &pos, &half).expect("scene");
    let rep = montecarlo::validate(
        pb.system(),
        &plan.reference,
        pb.grid(),
        tr,
        pb.uncertainty(),
        pb.symmetric_input_limits().expect("symmetric limits"),
        &MonteCarlo {
            samples: 3,
            vertices: false,
            shapes: shapes.to_vec(),
            tube_skip: pb.tube_skip(),
            keep: 3,
            ..MonteCarlo::default()
        },
    )
    .expect("monte carlo");
    record_montecarlo(&mut rec, tr, &rep).expect("draws");
    let done = rec.finish().expect("finish");

    let n = pb.grid().samples as u64;
    let by_topic = read_back(&done.path);
    let counts: BTreeMap<String, u64> = by_topic
        .iter()
        .map(|(k, v)| (k.clone(), v.len() as u64))
        .collect();
    assert_eq!(counts, done.counts, "file holds exactly what was recorded");
    assert_eq!(counts["/optim/stats"], iterations as u64);
    assert_eq!(counts["/optim/rollouts"], iterations as u64);
    assert_eq!(counts["/plan/inputs"], n);
    assert_eq!(counts["/plan/states"], n);
    assert_eq!(counts["/scene/marker"], n);
    assert_eq!(counts["/montecarlo/draw_2"], n);

    // an input-tube message decodes to the rollout's values and its hyperbox tube
    let env = Envelope::new(
        pb.uncertainty(),
        TubeShape::Hyperbox,
        &tr.u,
        &tr.theta,
        3,
        3,
    )
    .expect("envelope");
    let i = 600;
    let m = InputTubeMirror::decode(&by_topic["/plan/inputs"][i].1[..]).expect("decode");
    assert_eq!(m.sample, i as u64);
    assert_eq!(m.u, tr.u_at(i));
    assert_eq!(m.box_upper, env.upper[3 * i..3 * i + 3]);
    assert_eq!(m.box_lower, env.lower[3 * i..3 * i + 3]);
    assert_eq!(m.limit, vec![16.0; 3]);
    // the plan's scene: the path strip goes through the rollout's positions
    let scene = SceneUpdate::decode(&by_topic["/scene/plan"][0].1[..]).expect("scene");
    let strip = scene
        .entities
        .iter()
        .flat_map(|e| e.lines.iter())
        .find(|l| l.points.len() == pos.len())
        .expect("path line strip with one point per sample");
    let p = strip.points[i];
    assert_eq!([p.x, p.y, p.z], pos[i]);
    // the marker moves along the same path on the sim clock
    let marker = SceneUpdate::decode(&by_topic["/scene/marker"][i].1[..]).expect("marker");
    let ts = marker.entities[0].timestamp.expect("timestamp");
    let t_ns = ts.sec() as u64 * 1_000_000_000 + ts.nsec() as u64;
    assert_eq!(
        t_ns, by_topic["/scene/marker"][i].0,
        "entity time = log time"
    );
}

/// The ur10e example's recording path: the arm's links, the flange path with its tube
/// `J(q)Π_q` and the plan, read back and compared with the forward kinematics.
#[test]
fn ur10e_recording_reads_back() {
    use sensitivity_tubes::paper::ur::ur10e_problem;
    use sensitivity_tubes::record::record_plan;
    use sensitivity_tubes::robots::ur;
    use sensitivity_tubes::task::InputLimits;
    use sensitivity_tubes::{Integrator, rollout};

    let dir = scratch("ur10e_run");
    let path = dir.join("ur10e.mcap");
    let pb = ur10e_problem(Integrator::Euler)
        .expect("problem")
        .to_builder()
        .set(InputLimits::symmetric(vec![47.84; 6]).expect("limits"))
        .build()
        .expect("problem");
    let r = pb
        .family()
        .curve(&pb.family().min_norm_guess().expect("guess"))
        .expect("curve");
    let tr = rollout(pb.system(), &r, pb.grid()).expect("rollout");
    let mut rec = Recorder::create(&path).expect("create");
    record_plan(&mut rec, &pb, &tr, 10.0).expect("plan");
    let (flange, half) = ur::flange_tube(pb.system(), &tr, pb.uncertainty());
    rec.scene(&tr.t, &flange, &half).expect("scene");
    let links: Vec<_> = (0..tr.len())
        .map(|i| {
            let x = tr.x_at(i);
            ur::link_poses(pb.system(), &std::array::from_fn(|j| x[j]))
        })
        .collect();
    rec.arm(&tr.t, &links, 0.05).expect("arm");
    let done = rec.finish().expect("finish");
    let by_topic = read_back(&done.path);
    let n = pb.grid().samples as u64;
    for topic in [
        "/plan/inputs",
        "/plan/states",
        "/scene/marker",
        "/scene/arm",
        "/tf",
    ] {
        assert_eq!(by_topic[topic].len() as u64, n, "{topic}");
        assert_eq!(done.counts[topic], n, "{topic}");
    }
    // the flange path starts at the forward kinematics of q0 and its tube is empty there
    let x0 = tr.x_at(0);
    let fk = ur::link_poses(pb.system(), &std::array::from_fn(|j| x0[j]));
    assert_eq!(flange[0], fk[6].0.to_array());
    assert_eq!(half[0], [0.0; 3]);
    assert!(
        half[100].iter().all(|h| *h > 0.0),
        "tube grows during the motion"
    );
    let scene = SceneUpdate::decode(&by_topic["/scene/plan"][0].1[..]).expect("scene");
    let strip = scene
        .entities
        .iter()
        .flat_map(|e| e.lines.iter())
        .find(|l| l.points.len() == flange.len())
        .expect("flange path strip");
    let p = strip.points[150];
    assert_eq!([p.x, p.y, p.z], flange[150]);
    // the arm at sample 150 is drawn through the link origins of the forward kinematics
    let arm = SceneUpdate::decode(&by_topic["/scene/arm"][150].1[..]).expect("arm");
    let x = tr.x_at(150);
    let fk = ur::link_poses(pb.system(), &std::array::from_fn(|j| x[j]));
    let spheres: Vec<[f64; 3]> = arm.entities[0]
        .spheres
        .iter()
        .filter_map(|s| s.pose.as_ref()?.position.as_ref().map(|v| [v.x, v.y, v.z]))
        .collect();
    for (pos, _) in &fk {
        assert!(
            spheres
                .iter()
                .any(|s| (0..3).all(|a| (s[a] - pos[a]).abs() < 1e-12)),
            "joint sphere at every link origin"
        );
    }
}

#[test]
fn an_online_run_reads_back() {
    use sensitivity_tubes::record::{CycleTrace, MpcCycle, MpcTrace};
    let dir = scratch("mpc");
    let path = dir.join("mpc.mcap");
    let mut rec = Recorder::create(&path).unwrap();
    let t: Vec<f64> = (0..5).map(|i| i as f64 * 0.1).collect();
    let y: Vec<f64> = t.iter().flat_map(|&t| [t, 2.0 * t]).collect();
    let u: Vec<f64> = t.iter().map(|&t| 1.0 - t).collect();
    let path3: Vec<[f64; 3]> = t.iter().map(|&t| [t, 0.0, 0.0]).collect();
    let plan = [[0.2, 0.0, 0.0], [0.3, 0.1, 0.0]];
    let half = [[0.01; 3], [0.02; 3]];
    let cycles = [
        CycleTrace {
            stats: MpcCycle {
                t_measure: 0.0,
                t_switch: 0.1,
                rollouts: 64,
                feasible: true,
                ..MpcCycle::default()
            },
            path: &plan,
            half_extents: &half,
        },
        CycleTrace {
            stats: MpcCycle {
                t_measure: 0.2,
                t_switch: 0.3,
                kept_previous: true,
                ..MpcCycle::default()
            },
            path: &[],
            half_extents: &[],
        },
    ];
    let trace = MpcTrace {
        mode: "tube",
        t: &t,
        ny: 2,
        nu: 1,
        y: &y,
        y_ref: &y,
        u: &u,
        limit: &[2.0],
        limit_lower: None,
        path: &path3,
        cycles: &cycles,
        obstacles: &[],
    };
    rec.mpc(&trace).unwrap();
    // a second call on the same mode would go back in time: refused, nothing written
    assert!(matches!(rec.mpc(&trace), Err(Error::OutOfRange { .. })));
    // a wrongly sized slice is refused
    let bad = MpcTrace {
        u: &u[..3],
        mode: "offline",
        ..trace
    };
    assert!(matches!(
        rec.mpc(&bad),
        Err(Error::DimensionMismatch { .. })
    ));
    let done = rec.finish().unwrap();
    assert_eq!(done.counts["/mpc/tube/true"], 5);
    assert_eq!(done.counts["/mpc/tube/cycle"], 2);
    assert_eq!(done.counts["/mpc/tube/scene"], 3);
    let back = read_back(&path);
    assert_eq!(back["/mpc/tube/true"].len(), 5);
    // symmetric limits: the lower bounds are −limit
    let m = MpcSampleMirror::decode(back["/mpc/tube/true"][2].1.as_slice()).unwrap();
    assert_eq!((m.limit, m.limit_lower), (vec![2.0], vec![-2.0]));
    assert_eq!(back["/mpc/tube/cycle"][1].0, sim_ns(0.2));
    let scene = SceneUpdate::decode(back["/mpc/tube/scene"][0].1.as_slice()).unwrap();
    let ids: Vec<&str> = scene.entities.iter().map(|e| e.id.as_str()).collect();
    assert_eq!(ids, ["true_path", "plan", "plan_tube"]);
}

/// The obstacles of an online run are in every scene message of each mode, with the plan in
/// force (Foxglove shows only a topic's last message after a seek), and a mode without cycles
/// still gets scenes while it runs.
#[test]
fn an_online_run_shows_its_obstacles() {
    use sensitivity_tubes::record::{CycleTrace, MpcCycle, MpcTrace};
    use sensitivity_tubes::task::Obstacle;
    let dir = scratch("mpc_obstacles");
    let path = dir.join("mpc.mcap");
    let mut rec = Recorder::create(&path).unwrap();
    let t: Vec<f64> = (0..200).map(|i| i as f64 * 0.01).collect();
    let y: Vec<f64> = t.iter().flat_map(|&t| [t, 0.0, 0.0]).collect();
    let u: Vec<f64> = t.iter().flat_map(|&t| [1.0 - t, 0.0, 0.0]).collect();
    let path3: Vec<[f64; 3]> = t.iter().map(|&t| [t, 0.0, 0.0]).collect();
    let obstacles = [
        Obstacle::Sphere {
            center: [1.0, 0.5, 0.0],
            radius: 0.3,
        },
        Obstacle::Aabb {
            min: [0.0, -1.0, -0.5],
            max: [0.5, -0.8, 0.5],
        },
    ];
    let plan = [[0.6, 0.0, 0.0], [0.7, 0.0, 0.0]];
    let half = [[0.01; 3], [0.02; 3]];
    let cycles = [
        CycleTrace {
            stats: MpcCycle {
                t_measure: 0.5,
                feasible: true,
                ..MpcCycle::default()
            },
            path: &plan,
            half_extents: &half,
        },
        CycleTrace {
            stats: MpcCycle {
                t_measure: 1.0,
                kept_previous: true,
                ..MpcCycle::default()
            },
            path: &[],
            half_extents: &[],
        },
    ];
    let tube = MpcTrace {
        mode: "tube",
        t: &t,
        ny: 3,
        nu: 3,
        y: &y,
        y_ref: &y,
        u: &u,
        limit: &[2.0; 3],
        limit_lower: Some(&[-1.0, 0.5, -2.0]),
        path: &path3,
        cycles: &cycles,
        obstacles: &obstacles,
    };
    rec.mpc(&tube).unwrap();
    rec.mpc(&MpcTrace {
        mode: "offline",
        cycles: &[],
        ..tube
    })
    .unwrap();
    // an invalid obstacle is refused, nothing written
    let bad = [Obstacle::Sphere {
        center: [0.0; 3],
        radius: -1.0,
    }];
    assert!(matches!(
        rec.mpc(&MpcTrace {
            mode: "nominal",
            obstacles: &bad,
            ..tube
        }),
        Err(Error::OutOfRange { .. })
    ));
    let done = rec.finish().unwrap();
    assert!(!done.counts.contains_key("/mpc/nominal/scene"));
    let back = read_back(&path);
    // one-sided limits: the lower bounds as given
    let m = MpcSampleMirror::decode(back["/mpc/tube/true"][0].1.as_slice()).unwrap();
    assert_eq!(m.limit_lower, [-1.0, 0.5, -2.0]);
    // tube: one scene at the start (the first cycle is later), one per cycle, one at the end
    let scenes = &back["/mpc/tube/scene"];
    assert_eq!(scenes.len(), 4);
    assert_eq!(scenes[0].0, sim_ns(0.0));
    for (i, (_, data)) in scenes.iter().enumerate() {
        let scene = SceneUpdate::decode(data.as_slice()).unwrap();
        let ids: Vec<&str> = scene.entities.iter().map(|e| e.id.as_str()).collect();
        // the plan of the first cycle stays in the kept cycle's scene and the last one
        let want: &[&str] = if i == 0 {
            &["true_path", "obstacles"]
        } else {
            &["true_path", "plan", "plan_tube", "obstacles"]
        };
        assert_eq!(ids, want, "scene {i}");
        let o = scene.entities.iter().find(|e| e.id == "obstacles").unwrap();
        assert_eq!(o.frame_id, "world");
        assert_eq!(o.spheres.len(), 1);
        let s = o.spheres[0].size.as_ref().unwrap();
        assert_eq!((s.x, s.y, s.z), (0.6, 0.6, 0.6));
        let p = o.spheres[0]
            .pose
            .as_ref()
            .unwrap()
            .position
            .as_ref()
            .unwrap();
        assert_eq!((p.x, p.y, p.z), (1.0, 0.5, 0.0));
        assert_eq!(o.cubes.len(), 1);
        let c = o.cubes[0].size.as_ref().unwrap();
        assert!((c.x - 0.5).abs() < 1e-12 && (c.y - 0.2).abs() < 1e-12 && c.z == 1.0);
    }
    // offline (no cycles): the growing true path at evenly spaced samples, then the whole
    let scenes = &back["/mpc/offline/scene"];
    assert!(scenes.len() >= 10, "{} offline scenes", scenes.len());
    let mut points = 0;
    for (_, data) in scenes {
        let scene = SceneUpdate::decode(data.as_slice()).unwrap();
        let ids: Vec<&str> = scene.entities.iter().map(|e| e.id.as_str()).collect();
        assert_eq!(ids, ["true_path", "obstacles"]);
        let n = scene.entities[0].lines[0].points.len();
        assert!(n >= points);
        points = n;
    }
    assert_eq!(points, t.len());
}

/// A plan whose task has obstacles records them on their own topic, `/scene/obstacles`, so
/// the path on `/scene/plan` is not replaced by them in Foxglove after a seek.
#[test]
fn a_plan_records_its_task_obstacles() {
    use sensitivity_tubes::paper::mass;
    use sensitivity_tubes::record::record_plan;
    use sensitivity_tubes::task::{Obstacle, Obstacles};
    use sensitivity_tubes::{Integrator, TubeShape};
    let dir = scratch("plan_obstacles");
    let path = dir.join("plan.mcap");
    let sphere = Obstacle::Sphere {
        center: [0.5, 1.5, -0.5],
        radius: 0.4,
    };
    let pb = mass::paper_problem(Integrator::Euler, 9)
        .unwrap()
        .to_builder()
        .term(Obstacles::new([0, 1, 2], vec![sphere]))
        .build()
        .unwrap();
    let free = vec![0.0; pb.family().n_free()];
    let curve = pb.family().curve(&free).unwrap();
    let ev = pb.evaluate(&curve, &[TubeShape::Hyperbox]).unwrap();
    let traj = ev.trajectory;
    let mut rec = Recorder::create(&path).unwrap();
    record_plan(&mut rec, &pb, &traj, 50.0).unwrap();
    let (p, h) = mass::position_tube(&traj, pb.uncertainty());
    rec.scene(&traj.t, &p, &h).unwrap();
    let done = rec.finish().unwrap();
    assert_eq!(done.counts["/scene/obstacles"], 1);
    assert_eq!(done.counts["/scene/plan"], 1);
    let back = read_back(&path);
    let (ns, data) = &back["/scene/obstacles"][0];
    assert_eq!(*ns, sim_ns(traj.t[0]));
    let scene = SceneUpdate::decode(data.as_slice()).unwrap();
    assert_eq!(scene.entities.len(), 1);
    assert_eq!(scene.entities[0].id, "obstacles");
    assert_eq!(scene.entities[0].spheres.len(), 1);
}
