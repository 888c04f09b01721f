//! Recording a run to one MCAP file for [Foxglove](https://foxglove.dev).
//!
//! The [`Recorder`] is an observer: it takes plain data (slices of numbers) after the planner,
//! a Monte Carlo campaign or an optimisation iteration has produced it, and never runs inside
//! the rollout hot loop. It owns its own [`foxglove::Context`] (never the global one), writes
//! zstd-compressed chunks with a summary and message index, and tracks every write error so
//! [`Recorder::finish`] reports it as [`Error::Io`] instead of the `tracing` warning the SDK
//! would emit.
//!
//! # File life cycle
//!
//! [`Recorder::create`] writes to `<path>.tmp` in the same directory. [`Recorder::finish`]
//! closes the MCAP (summary, index, footer) and renames it to `<path>`. A recorder dropped
//! without `finish` (an error propagated with `?`, a panic that unwinds, an early return)
//! still closes the MCAP, so the messages logged so far form a valid, indexed file, and
//! renames it to `<path>.partial`: an interrupted run is readable but never mistaken for a
//! complete one.
//!
//! Live view (cargo feature `live`): `Recorder::serve_live` also serves every topic over the
//! Foxglove WebSocket protocol (the foxglove SDK's own server, on the recorder's context) while
//! the file is written; `finish` and `drop` stop it. A slow client loses its oldest messages
//! and never slows the recording; the MCAP file is the same with or without it.
//!
//! # Clock
//!
//! Every message is stamped on one simulated clock, both as MCAP log time and in the
//! `timestamp` fields of the Foxglove messages (the 3D panel places entities by the latter):
//! `t_ns = EPOCH_NS + round(t_sim · 1e9)`, with [`EPOCH_NS`] = 1 700 000 000 s. Sample times
//! must be finite and `≥ 0`. Optimisation iteration `i` is stamped at
//! `EPOCH_NS + i · ITERATION_STEP_NS` ([`ITERATION_STEP_NS`] = 10 ms), so a 100-iteration
//! optimisation replays over the first second of the plan and its last rollouts stay in the
//! 3D view while the plan plays.
//!
//! Timestamps never go back on a topic: a call whose first stamp is earlier than the last
//! one already written on one of its topics returns [`Error::OutOfRange`] and writes nothing,
//! so call [`Recorder::plan`], [`Recorder::scene`] and [`Recorder::arm`] once per recording
//! and [`Recorder::iteration`] with increasing indices.
//!
//! # Topics
//!
//! | topic | schema | written by | messages |
//! |---|---|---|---|
//! | `/plan/inputs` | `inputtubesample.InputTubeSample` | [`Recorder::plan`] | one per sample |
//! | `/plan/states` | `statetubesample.StateTubeSample` | [`Recorder::plan`] | one per sample |
//! | `/scene/plan` | `foxglove.SceneUpdate` | [`Recorder::scene`] | one: entities `plan_path` (line strip) and `plan_tube` (one box per sample, at most [`MAX_TUBE_BOXES`], subsampled) |
//! | `/scene/marker` | `foxglove.SceneUpdate` | [`Recorder::scene`] | one per sample, entity `marker`: sphere, heading arrow and current tube box |
//! | `/tf` | `foxglove.FrameTransforms` | [`Recorder::scene`] | one per sample: `world` → `marker` (position on the path, x axis along the tangent) |
//! | `/scene/obstacles` | `foxglove.SceneUpdate` | [`Recorder::obstacles`] (by [`record_plan`] for a task with obstacles) | one: entity `obstacles` (spheres, vertical cylinders and boxes) |
//! | `/scene/arm` | `foxglove.SceneUpdate` | [`Recorder::arm`] | one per sample, entity `arm`: joints as spheres, links as cylinders, link frames as axes |
//! | `/scene/vehicle` | `foxglove.SceneUpdate` | [`Recorder::vehicle`] | one per sample, entity `vehicle`: a quadrotor's body, arms and four rotors at its pose |
//! | `/optim/stats` | `iterationstats.IterationStats` | [`Recorder::iteration`] | one per iteration |
//! | `/optim/rollouts` | `foxglove.SceneUpdate` | [`Recorder::iteration`] | one per iteration: entity `rollouts` (one `LINE_LIST`, per-point colours by weight) and `best_rollout` (line strip) |
//! | `/montecarlo/draw_<d>` | `montecarlosample.MonteCarloSample` | [`Recorder::montecarlo`] | one per sample of draw `d` (at most [`MAX_DRAW_TOPICS`] draws) |
//! | `/mpc/<mode>/true` | `mpcsample.MpcSample` | [`Recorder::mpc`] | one per sample of the true plant: outputs, reference in force, commanded input, limits |
//! | `/mpc/<mode>/cycle` | `mpccycle.MpcCycle` | [`Recorder::mpc`] | one per replanning cycle, at its measurement time |
//! | `/mpc/<mode>/scene` | `foxglove.SceneUpdate` | [`Recorder::mpc`] | one per cycle, each whole: entities `true_path` (the true path so far), `plan` (the path of the reference in force), `plan_tube` (its tube boxes) and `obstacles` (those of [`MpcTrace::obstacles`]); one at the start when the first cycle is later, evenly spaced ones for a mode without cycles, and the whole true path at the end |
//!
//! One topic per Monte Carlo draw lets Foxglove's Plot panel show each draw as its own series
//! (`/montecarlo/draw_3.u[0]`). All custom messages are flat (no arrays of arrays), so every
//! field can be plotted over time, e.g. `/plan/inputs.box_upper[0]`. All geometry is in the
//! fixed frame `world`.
//!
//! [`export`] writes a plan sampled on the controller's clock, with its tubes, as CSV or JSON;
//! [`online`] records a true plant of the closed-loop harness on the `/mpc/<mode>/…` topics;
//! [`summary`] holds the serialisable summaries of a run.

pub mod export;
pub mod online;
pub mod summary;

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{self, BufWriter, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use foxglove::messages::{
    ArrowPrimitive, Color, CubePrimitive, CylinderPrimitive, FrameTransform, FrameTransforms,
    LinePrimitive, Point3, Pose, Quaternion, SceneEntity, SceneUpdate, SpherePrimitive, Timestamp,
    Vector3, line_primitive,
};
use foxglove::{Channel, Context, Encode, FoxgloveError, McapCompression, McapWriteOptions};
use glam::{DQuat, DVec3};

// `Result` is not imported: `#[derive(Encode)]` expands to the unqualified name with two
// parameters, which the crate's one-parameter alias would shadow.
use crate::error::{Error, check_finite, check_len};

/// Start of the simulated clock: `t_sim = 0` is 1 700 000 000 s after the Unix epoch, in ns.
pub const EPOCH_NS: u64 = 1_700_000_000_000_000_000;

/// Spacing of optimisation iterations on the simulated clock: iteration `i` is stamped at
/// `EPOCH_NS + i · ITERATION_STEP_NS` (10 ms).
pub const ITERATION_STEP_NS: u64 = 10_000_000;

/// Most tube boxes drawn in `/scene/plan`; longer plans are subsampled evenly (first and last
/// sample always drawn).
pub const MAX_TUBE_BOXES: usize = 100;

/// Most distinct Monte Carlo draws recorded (one topic each).
pub const MAX_DRAW_TOPICS: usize = 16;

/// Scene messages [`Recorder::mpc`] writes for a mode without cycles (the offline mode), at
/// evenly spaced samples.
const MPC_SCENE_FRAMES: usize = 50;

/// What the I/O errors of this module say they were writing.
const WHAT: &str = "MCAP log";

/// The recorder's clock: `EPOCH_NS + round(t_sim · 1e9)` ns for `t_sim ≥ 0` seconds (the
/// recorder validates its sample times; a negative or NaN `t_sim` here counts as 0).
pub fn sim_ns(t_sim: f64) -> u64 {
    EPOCH_NS.saturating_add((t_sim * 1e9).round() as u64)
}

/// Foxglove timestamp for a simulated time in ns.
fn stamp(ns: u64) -> Timestamp {
    Timestamp::new((ns / 1_000_000_000) as u32, (ns % 1_000_000_000) as u32)
}

/// One sample of the planned inputs and their tubes, on `/plan/inputs`.
///
/// Every vector has one entry per input. Upper and lower bounds are the nominal input plus
/// and minus the tube radius of each shape.
#[derive(Debug, Clone, PartialEq, Encode)]
pub struct InputTubeSample {
    /// Sample index along the plan.
    pub sample: u64,
    /// Simulated time of the sample, s.
    pub t: f64,
    /// Nominal input.
    pub u: Vec<f64>,
    /// Hyperbox tube, upper bound.
    pub box_upper: Vec<f64>,
    /// Hyperbox tube, lower bound.
    pub box_lower: Vec<f64>,
    /// Superquadric tube, upper bound.
    pub sq_upper: Vec<f64>,
    /// Superquadric tube, lower bound.
    pub sq_lower: Vec<f64>,
    /// Ellipsoid tube, upper bound.
    pub ell_upper: Vec<f64>,
    /// Ellipsoid tube, lower bound.
    pub ell_lower: Vec<f64>,
    /// Actuator limit `+u_max`.
    pub limit: Vec<f64>,
    /// Actuator limit `-u_max` (so a plot shows both bounds without a math path).
    pub limit_lower: Vec<f64>,
}

/// One sample of the planned states and their tubes, on `/plan/states`.
///
/// Every vector has one entry per state.
#[derive(Debug, Clone, PartialEq, Encode)]
pub struct StateTubeSample {
    /// Sample index along the plan.
    pub sample: u64,
    /// Simulated time of the sample, s.
    pub t: f64,
    /// Nominal state.
    pub x: Vec<f64>,
    /// Hyperbox tube, upper bound.
    pub box_upper: Vec<f64>,
    /// Hyperbox tube, lower bound.
    pub box_lower: Vec<f64>,
    /// Superquadric tube, upper bound.
    pub sq_upper: Vec<f64>,
    /// Superquadric tube, lower bound.
    pub sq_lower: Vec<f64>,
    /// Ellipsoid tube, upper bound.
    pub ell_upper: Vec<f64>,
    /// Ellipsoid tube, lower bound.
    pub ell_lower: Vec<f64>,
}

/// Optimisation progress of one planner iteration, on `/optim/stats`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Encode)]
pub struct IterationStats {
    /// Iteration index (0-based); also sets the message time, see the module docs.
    pub iteration: u64,
    /// Rollouts evaluated in this iteration.
    pub rollouts: u64,
    /// Lowest cost of the iteration.
    pub best_cost: f64,
    /// Mean cost over the finite-cost rollouts.
    pub mean_cost: f64,
    /// Largest constraint violation of the best rollout.
    pub max_violation: f64,
    /// Fraction of rollouts that meet every constraint.
    pub feasible_fraction: f64,
    /// Effective sample size of the MPPI weights.
    pub ess: f64,
    /// MPPI temperature λ.
    pub temperature: f64,
    /// Sampling standard deviation.
    pub sigma: f64,
    /// Wall time spent in the optimisation so far, s.
    pub elapsed_s: f64,
    /// `log10(best_cost)`: costs span decades, so this is what the shipped layout plots.
    pub log10_best_cost: f64,
}

/// One sample of a true plant under online replanning, on `/mpc/<mode>/true`.
#[derive(Debug, Clone, PartialEq, Encode)]
pub struct MpcSample {
    /// Simulated time, s.
    pub t: f64,
    /// True tracked outputs.
    pub y: Vec<f64>,
    /// The reference in force.
    pub y_ref: Vec<f64>,
    /// Commanded input.
    pub u: Vec<f64>,
    /// Input limits (the upper bounds).
    pub limit: Vec<f64>,
    /// The lower bounds (`−limit` for symmetric limits; a rotor's `f_min`).
    pub limit_lower: Vec<f64>,
}

/// One replanning cycle, on `/mpc/<mode>/cycle`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Encode)]
pub struct MpcCycle {
    /// Measurement time, s.
    pub t_measure: f64,
    /// When the new reference takes over, s.
    pub t_switch: f64,
    /// Planning wall time, ms.
    pub planning_ms: f64,
    /// Rollouts spent.
    pub rollouts: u64,
    /// A feasible plan was found.
    pub feasible: bool,
    /// The previous reference was kept.
    pub kept_previous: bool,
    /// The plan's objective.
    pub cost: f64,
    /// The plan's violation (0: feasible).
    pub violation: f64,
}

/// One cycle for [`Recorder::mpc`]: its statistics and its plan as a 3D path with the
/// hyperbox half-extents of that path's tube (absolute time `t_switch + t_i`).
#[derive(Debug, Clone, Copy)]
pub struct CycleTrace<'a> {
    /// Statistics.
    pub stats: MpcCycle,
    /// The plan's path (empty: kept the previous reference).
    pub path: &'a [[f64; 3]],
    /// Its tube half-extents per point.
    pub half_extents: &'a [[f64; 3]],
}

/// One true plant under online replanning for [`Recorder::mpc`] (flat, row-major slices).
#[derive(Debug, Clone, Copy)]
pub struct MpcTrace<'a> {
    /// `offline`, `nominal` or `tube` (part of the topic names).
    pub mode: &'a str,
    /// Sample times.
    pub t: &'a [f64],
    /// Outputs per sample.
    pub ny: usize,
    /// Inputs per sample.
    pub nu: usize,
    /// True outputs (`N × ny`).
    pub y: &'a [f64],
    /// The reference in force (`N × ny`).
    pub y_ref: &'a [f64],
    /// Commanded inputs (`N × nu`).
    pub u: &'a [f64],
    /// Input limits (`nu`): the upper bounds.
    pub limit: &'a [f64],
    /// The lower bounds (`nu`), for limits that are not symmetric (a rotor's `f_min`);
    /// `None`: `−limit`.
    pub limit_lower: Option<&'a [f64]>,
    /// The true path in 3D (`N` points: the mass, the tool tip).
    pub path: &'a [[f64; 3]],
    /// The cycles, by measurement time.
    pub cycles: &'a [CycleTrace<'a>],
    /// Obstacles drawn in every scene of the mode (entity `obstacles`), in the frame of
    /// `path`, e.g. those of [`HarnessConfig::obstacles`](crate::eval::harness::HarnessConfig::obstacles);
    /// empty: none.
    pub obstacles: &'a [crate::task::Obstacle],
}

/// One sample of one perturbed Monte Carlo simulation, on `/montecarlo/draw_<draw>`.
#[derive(Debug, Clone, PartialEq, Encode)]
pub struct MonteCarloSample {
    /// Draw index in the campaign.
    pub draw: u64,
    /// Sample index along the plan.
    pub sample: u64,
    /// Simulated time of the sample, s.
    pub t: f64,
    /// Perturbed input.
    pub u: Vec<f64>,
    /// Perturbed state.
    pub x: Vec<f64>,
    /// Some input or state left the hyperbox tube at this sample.
    pub left_box: bool,
    /// Some input or state left the superquadric tube at this sample.
    pub left_sq: bool,
    /// Some input or state left the ellipsoid tube at this sample.
    pub left_ell: bool,
}

/// Upper and lower bounds of the three tube shapes for one signal, each flat `N × n`
/// (row-major: sample `i`, component `j` at `i * n + j`).
#[derive(Debug, Clone, Copy)]
pub struct TubeBounds<'a> {
    /// Hyperbox, upper bound.
    pub box_upper: &'a [f64],
    /// Hyperbox, lower bound.
    pub box_lower: &'a [f64],
    /// Superquadric, upper bound.
    pub sq_upper: &'a [f64],
    /// Superquadric, lower bound.
    pub sq_lower: &'a [f64],
    /// Ellipsoid, upper bound.
    pub ell_upper: &'a [f64],
    /// Ellipsoid, lower bound.
    pub ell_lower: &'a [f64],
}

impl TubeBounds<'_> {
    fn check(&self, len: usize) -> crate::Result<()> {
        check_len("tube box_upper", len, self.box_upper.len())?;
        check_len("tube box_lower", len, self.box_lower.len())?;
        check_len("tube sq_upper", len, self.sq_upper.len())?;
        check_len("tube sq_lower", len, self.sq_lower.len())?;
        check_len("tube ell_upper", len, self.ell_upper.len())?;
        check_len("tube ell_lower", len, self.ell_lower.len())
    }
}

/// The planned trajectory with its tubes, for [`Recorder::plan`].
#[derive(Debug, Clone, Copy)]
pub struct PlanTrace<'a> {
    /// Sample times, s: `N` entries, finite, `≥ 0`, non-decreasing.
    pub t: &'a [f64],
    /// Number of inputs `nu`.
    pub nu: usize,
    /// Nominal inputs, flat `N × nu`.
    pub u: &'a [f64],
    /// Input tubes, flat `N × nu` each.
    pub u_tubes: TubeBounds<'a>,
    /// Actuator limits `u_max` (the upper bounds), `nu` entries.
    pub limit: &'a [f64],
    /// The lower bounds, `nu` entries, for limits that are not symmetric (a rotor's
    /// `f_min`); `None`: `−u_max`.
    pub limit_lower: Option<&'a [f64]>,
    /// Number of states `nx`.
    pub nx: usize,
    /// Nominal states, flat `N × nx`.
    pub x: &'a [f64],
    /// State tubes, flat `N × nx` each.
    pub x_tubes: TubeBounds<'a>,
}

/// One perturbed simulation of a Monte Carlo campaign, for [`Recorder::montecarlo`].
#[derive(Debug, Clone, Copy)]
pub struct DrawTrace<'a> {
    /// Draw index in the campaign (one topic per distinct index).
    pub draw: u64,
    /// Sample times, s: `N` entries, finite, `≥ 0`, non-decreasing.
    pub t: &'a [f64],
    /// Number of inputs `nu`.
    pub nu: usize,
    /// Perturbed inputs, flat `N × nu`.
    pub u: &'a [f64],
    /// Number of states `nx` (0 records no states).
    pub nx: usize,
    /// Perturbed states, flat `N × nx`.
    pub x: &'a [f64],
    /// Per sample: left the hyperbox tube (`N` entries).
    pub left_box: &'a [bool],
    /// Per sample: left the superquadric tube (`N` entries).
    pub left_sq: &'a [bool],
    /// Per sample: left the ellipsoid tube (`N` entries).
    pub left_ell: &'a [bool],
}

/// What a finished recording wrote.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RecordSummary {
    /// Final path of the MCAP file.
    pub path: PathBuf,
    /// Messages written per topic.
    pub counts: BTreeMap<String, u64>,
}

impl RecordSummary {
    /// Messages written over all topics.
    pub fn total(&self) -> u64 {
        self.counts.values().sum()
    }
}

/// First I/O error seen by the file under the MCAP writer (the SDK only logs it).
type ErrorSlot = Arc<Mutex<Option<io::ErrorKind>>>;

/// A file that remembers the first I/O error, so a failed write is reported by
/// [`Recorder::finish`] even though the SDK swallows it.
struct TrackedFile {
    inner: BufWriter<File>,
    error: ErrorSlot,
}

impl TrackedFile {
    fn track<T>(&self, r: io::Result<T>) -> io::Result<T> {
        if let Err(e) = &r
            && let Ok(mut slot) = self.error.lock()
            && slot.is_none()
        {
            *slot = Some(e.kind());
        }
        r
    }
}

impl Write for TrackedFile {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        let r = self.inner.write(buf);
        self.track(r)
    }
    fn flush(&mut self) -> io::Result<()> {
        let r = self.inner.flush();
        self.track(r)
    }
}

impl Seek for TrackedFile {
    fn seek(&mut self, pos: SeekFrom) -> io::Result<u64> {
        let r = self.inner.seek(pos);
        self.track(r)
    }
}

/// The SDK's error as the crate's [`Error::Io`].
fn sdk_error(e: FoxgloveError) -> Error {
    let kind = match e {
        FoxgloveError::IoError(io) => io.kind(),
        _ => io::ErrorKind::Other,
    };
    Error::Io { what: WHAT, kind }
}

/// `<path><suffix>`, e.g. `run.mcap.tmp`.
fn with_suffix(path: &Path, suffix: &str) -> PathBuf {
    let mut s = path.as_os_str().to_owned();
    s.push(suffix);
    PathBuf::from(s)
}

/// `Ok` when every time is finite, `≥ 0` and not before the previous one.
fn check_times(t: &[f64]) -> crate::Result<()> {
    check_finite("sample time", t)?;
    let mut prev = 0.0;
    for &ti in t {
        if ti < prev {
            return Err(Error::OutOfRange {
                what: "sample time (must be >= 0 and non-decreasing)",
                value: ti,
            });
        }
        prev = ti;
    }
    Ok(())
}

fn vec3(p: DVec3) -> Vector3 {
    Vector3 {
        x: p.x,
        y: p.y,
        z: p.z,
    }
}

fn point3(p: DVec3) -> Point3 {
    Point3 {
        x: p.x,
        y: p.y,
        z: p.z,
    }
}

fn quat(q: DQuat) -> Quaternion {
    Quaternion {
        x: q.x,
        y: q.y,
        z: q.z,
        w: q.w,
    }
}

fn pose(p: DVec3, q: DQuat) -> Option<Pose> {
    Some(Pose {
        position: Some(vec3(p)),
        orientation: Some(quat(q)),
    })
}

fn rgba(r: f64, g: f64, b: f64, a: f64) -> Option<Color> {
    Some(Color { r, g, b, a })
}

/// Colour of a rollout with normalised weight `w ∈ [0, 1]`: faint blue to opaque red.
fn weight_color(w: f64) -> Color {
    let w = if w.is_finite() {
        w.clamp(0.0, 1.0)
    } else {
        0.0
    };
    Color {
        r: 0.15 + 0.85 * w,
        g: 0.35 * (1.0 - w),
        b: 1.0 - 0.8 * w,
        a: 0.25 + 0.75 * w,
    }
}

/// Rotation taking the +x axis to `dir` (identity for a zero or non-finite direction).
fn heading(dir: DVec3) -> DQuat {
    match dir.try_normalize() {
        Some(d) => DQuat::from_rotation_arc(DVec3::X, d),
        None => DQuat::IDENTITY,
    }
}

/// Tangent of a path at sample `i` (central difference, one-sided at the ends).
fn tangent(path: &[DVec3], i: usize) -> DVec3 {
    let n = path.len();
    if n < 2 {
        return DVec3::X;
    }
    let a = path[i.saturating_sub(1)];
    let b = path[(i + 1).min(n - 1)];
    b - a
}

/// How tall the scene draws a vertical cylinder (which has no end), from the ground up (m).
pub const CYLINDER_HEIGHT: f64 = 4.0;

/// The entity `obstacles` at `ns` in `world`: spheres as spheres, boxes as cubes, vertical
/// cylinders as cylinders from `z = 0` to [`CYLINDER_HEIGHT`], red and half transparent.
fn obstacle_entity(ns: u64, obstacles: &[crate::task::Obstacle]) -> SceneEntity {
    use crate::task::Obstacle;
    let color = rgba(0.9, 0.15, 0.1, 0.45);
    let mut entity = SceneEntity {
        timestamp: Some(stamp(ns)),
        frame_id: "world".into(),
        id: "obstacles".into(),
        ..Default::default()
    };
    for o in obstacles {
        match *o {
            Obstacle::Sphere { center, radius } => entity.spheres.push(SpherePrimitive {
                pose: pose(DVec3::from_array(center), DQuat::IDENTITY),
                size: Some(vec3(DVec3::splat(2.0 * radius))),
                color,
            }),
            Obstacle::Cylinder { center, radius } => entity.cylinders.push(CylinderPrimitive {
                pose: pose(
                    DVec3::new(center[0], center[1], 0.5 * CYLINDER_HEIGHT),
                    DQuat::IDENTITY,
                ),
                size: Some(vec3(DVec3::new(
                    2.0 * radius,
                    2.0 * radius,
                    CYLINDER_HEIGHT,
                ))),
                bottom_scale: 1.0,
                top_scale: 1.0,
                color,
            }),
            Obstacle::Aabb { min, max } => {
                let (lo, hi) = (DVec3::from_array(min), DVec3::from_array(max));
                entity.cubes.push(CubePrimitive {
                    pose: pose(0.5 * (lo + hi), DQuat::IDENTITY),
                    size: Some(vec3(hi - lo)),
                    color,
                })
            }
        }
    }
    entity
}

/// Writes one run to one MCAP file; see the [module docs](self) for topics and clock.
pub struct Recorder {
    ctx: Arc<Context>,
    handle: Option<foxglove::McapWriterHandle<TrackedFile>>,
    error: ErrorSlot,
    tmp_path: PathBuf,
    path: PathBuf,
    counts: BTreeMap<String, u64>,
    last_ns: BTreeMap<String, u64>,
    inputs: Channel<InputTubeSample>,
    states: Channel<StateTubeSample>,
    scene_plan: Channel<SceneUpdate>,
    scene_marker: Channel<SceneUpdate>,
    tf: Channel<FrameTransforms>,
    scene_arm: Channel<SceneUpdate>,
    scene_vehicle: Channel<SceneUpdate>,
    scene_obstacles: Channel<SceneUpdate>,
    stats: Channel<IterationStats>,
    rollouts: Channel<SceneUpdate>,
    draws: BTreeMap<u64, Arc<Channel<MonteCarloSample>>>,
    mpc_samples: BTreeMap<String, Arc<Channel<MpcSample>>>,
    mpc_cycles: BTreeMap<String, Arc<Channel<MpcCycle>>>,
    mpc_scenes: BTreeMap<String, Arc<Channel<SceneUpdate>>>,
    iteration_step_ns: u64,
    #[cfg(feature = "live")]
    live: Option<foxglove::WebSocketServerHandle>,
}

impl std::fmt::Debug for Recorder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Recorder")
            .field("path", &self.path)
            .field("tmp_path", &self.tmp_path)
            .field("counts", &self.counts)
            .finish_non_exhaustive()
    }
}

/// The lower input bounds a trace gives, or `−limit` for symmetric limits.
fn lower_limits(limit: &[f64], lower: Option<&[f64]>) -> Vec<f64> {
    match lower {
        Some(l) => l.to_vec(),
        None => limit.iter().map(|l| -l).collect(),
    }
}

impl Recorder {
    /// Starts a recording that [`finish`](Self::finish) will leave at `path`.
    ///
    /// Writes to `<path>.tmp` until then (see the module docs for an interrupted run).
    /// Returns [`Error::Io`] (`what: "MCAP log"`) when `path` is a directory, its directory
    /// does not exist or cannot be written.
    pub fn create(path: impl AsRef<Path>) -> crate::Result<Recorder> {
        let path = path.as_ref().to_path_buf();
        if path.is_dir() || path.file_name().is_none() {
            return Err(Error::Io {
                what: WHAT,
                kind: io::ErrorKind::IsADirectory,
            });
        }
        let tmp_path = with_suffix(&path, ".tmp");
        let file = File::create(&tmp_path).map_err(|e| Error::io(WHAT, &e))?;
        let error: ErrorSlot = Arc::new(Mutex::new(None));
        let writer = TrackedFile {
            inner: BufWriter::new(file),
            error: error.clone(),
        };
        let ctx = Context::new();
        // Compress on the logging thread at a fast level: zstd's default worker threads (one
        // per core) would compete with the planner's rollout threads (measured on the mass
        // example, 2 cores: +18 % wall time with them, see README).
        let options = McapWriteOptions::new()
            .compression(Some(McapCompression::Zstd))
            .compression_threads(0)
            .compression_level(1);
        let handle = ctx
            .mcap_writer_with_options(options)
            .create(writer)
            .map_err(sdk_error)?;
        Ok(Recorder {
            inputs: ctx.channel_builder("/plan/inputs").build(),
            states: ctx.channel_builder("/plan/states").build(),
            scene_plan: ctx.channel_builder("/scene/plan").build(),
            scene_marker: ctx.channel_builder("/scene/marker").build(),
            tf: ctx.channel_builder("/tf").build(),
            scene_arm: ctx.channel_builder("/scene/arm").build(),
            scene_vehicle: ctx.channel_builder("/scene/vehicle").build(),
            scene_obstacles: ctx.channel_builder("/scene/obstacles").build(),
            stats: ctx.channel_builder("/optim/stats").build(),
            rollouts: ctx.channel_builder("/optim/rollouts").build(),
            draws: BTreeMap::new(),
            mpc_samples: BTreeMap::new(),
            mpc_cycles: BTreeMap::new(),
            mpc_scenes: BTreeMap::new(),
            iteration_step_ns: ITERATION_STEP_NS,
            ctx,
            handle: Some(handle),
            error,
            tmp_path,
            path,
            counts: BTreeMap::new(),
            last_ns: BTreeMap::new(),
            #[cfg(feature = "live")]
            live: None,
        })
    }

    /// Path the file is being written to until [`finish`](Self::finish).
    pub fn temp_path(&self) -> &Path {
        &self.tmp_path
    }

    /// Messages logged so far per topic.
    pub fn counts(&self) -> &BTreeMap<String, u64> {
        &self.counts
    }

    /// `Err` when a write has already failed.
    fn check_io(&self) -> crate::Result<()> {
        match self.error.lock().map(|slot| *slot) {
            Ok(Some(kind)) => Err(Error::Io { what: WHAT, kind }),
            Ok(None) => Ok(()),
            Err(_) => Err(Error::Io {
                what: WHAT,
                kind: io::ErrorKind::Other,
            }),
        }
    }

    /// `Ok` when the first stamp of a call is not before the last one written on `topic`.
    fn check_clock(&self, topic: &str, first_ns: u64) -> crate::Result<()> {
        match self.last_ns.get(topic) {
            Some(&last) if first_ns < last => Err(Error::OutOfRange {
                what: "record time (a topic's timestamps must not go back)",
                value: (first_ns as f64 - EPOCH_NS as f64) * 1e-9,
            }),
            _ => Ok(()),
        }
    }

    fn note(&mut self, topic: &str, ns: u64) {
        *self.counts.entry(topic.to_string()).or_insert(0) += 1;
        self.last_ns.insert(topic.to_string(), ns);
    }

    /// Records the planned trajectory: one [`InputTubeSample`] on `/plan/inputs` and one
    /// [`StateTubeSample`] on `/plan/states` per sample.
    ///
    /// Returns [`Error::DimensionMismatch`] when a slice does not have `N × nu`, `N × nx` or
    /// `nu` entries, [`Error::NonFinite`] / [`Error::OutOfRange`] for bad sample times, and
    /// [`Error::Io`] when writing failed; nothing is written on a validation error.
    pub fn plan(&mut self, plan: &PlanTrace<'_>) -> crate::Result<()> {
        let n = plan.t.len();
        check_times(plan.t)?;
        check_len("plan inputs u (N x nu)", n * plan.nu, plan.u.len())?;
        plan.u_tubes.check(n * plan.nu)?;
        check_len("actuator limits (nu)", plan.nu, plan.limit.len())?;
        if let Some(l) = plan.limit_lower {
            check_len("actuator lower limits (nu)", plan.nu, l.len())?;
        }
        check_len("plan states x (N x nx)", n * plan.nx, plan.x.len())?;
        plan.x_tubes.check(n * plan.nx)?;
        let Some(&t0) = plan.t.first() else {
            return Ok(());
        };
        self.check_clock("/plan/inputs", sim_ns(t0))?;
        self.check_clock("/plan/states", sim_ns(t0))?;
        let limit_lower = lower_limits(plan.limit, plan.limit_lower);
        let (nu, nx) = (plan.nu, plan.nx);
        for (i, &t) in plan.t.iter().enumerate() {
            let ns = sim_ns(t);
            let r = i * nu..(i + 1) * nu;
            let b = &plan.u_tubes;
            let msg = InputTubeSample {
                sample: i as u64,
                t,
                u: plan.u[r.clone()].to_vec(),
                box_upper: b.box_upper[r.clone()].to_vec(),
                box_lower: b.box_lower[r.clone()].to_vec(),
                sq_upper: b.sq_upper[r.clone()].to_vec(),
                sq_lower: b.sq_lower[r.clone()].to_vec(),
                ell_upper: b.ell_upper[r.clone()].to_vec(),
                ell_lower: b.ell_lower[r].to_vec(),
                limit: plan.limit.to_vec(),
                limit_lower: limit_lower.clone(),
            };
            self.inputs.log_with_time(&msg, ns);
            self.note("/plan/inputs", ns);
            let r = i * nx..(i + 1) * nx;
            let b = &plan.x_tubes;
            let msg = StateTubeSample {
                sample: i as u64,
                t,
                x: plan.x[r.clone()].to_vec(),
                box_upper: b.box_upper[r.clone()].to_vec(),
                box_lower: b.box_lower[r.clone()].to_vec(),
                sq_upper: b.sq_upper[r.clone()].to_vec(),
                sq_lower: b.sq_lower[r.clone()].to_vec(),
                ell_upper: b.ell_upper[r.clone()].to_vec(),
                ell_lower: b.ell_lower[r].to_vec(),
            };
            self.states.log_with_time(&msg, ns);
            self.note("/plan/states", ns);
        }
        self.check_io()
    }

    /// Records the 3D scene of a planned path with its position tube.
    ///
    /// `path[i]` is the position at `t[i]` (e.g. the mass or an end effector) and
    /// `half_extents[i]` the hyperbox tube radius of each axis there. Writes `/scene/plan`
    /// once at `t[0]` (path as a line strip, tube as boxes), and per sample a moving marker
    /// on `/scene/marker` and the transform `world` → `marker` on `/tf`.
    ///
    /// Errors as for [`plan`](Self::plan).
    pub fn scene(
        &mut self,
        t: &[f64],
        path: &[[f64; 3]],
        half_extents: &[[f64; 3]],
    ) -> crate::Result<()> {
        let n = t.len();
        check_times(t)?;
        check_len("scene path (N points)", n, path.len())?;
        check_len("scene tube half-extents (N)", n, half_extents.len())?;
        let Some(&t0) = t.first() else {
            return Ok(());
        };
        for topic in ["/scene/plan", "/scene/marker", "/tf"] {
            self.check_clock(topic, sim_ns(t0))?;
        }
        let pts: Vec<DVec3> = path.iter().map(|p| DVec3::from_array(*p)).collect();
        let half: Vec<DVec3> = half_extents
            .iter()
            .map(|h| DVec3::from_array(*h).abs())
            .collect();

        let ns0 = sim_ns(t0);
        // wider than the best rollout's 3 px, which converges onto the plan and would hide it
        let line = LinePrimitive {
            r#type: line_primitive::Type::LineStrip as i32,
            pose: pose(DVec3::ZERO, DQuat::IDENTITY),
            thickness: 6.0,
            scale_invariant: true,
            points: pts.iter().map(|&p| point3(p)).collect(),
            color: rgba(1.0, 0.85, 0.1, 1.0),
            ..Default::default()
        };
        let stride = n.div_ceil(MAX_TUBE_BOXES).max(1);
        let mut idx: Vec<usize> = (0..n).step_by(stride).collect();
        if idx.last() != Some(&(n - 1)) {
            idx.push(n - 1);
        }
        let cubes = idx
            .iter()
            .map(|&i| CubePrimitive {
                pose: pose(pts[i], DQuat::IDENTITY),
                size: Some(vec3(2.0 * half[i])),
                color: rgba(0.2, 0.6, 1.0, 0.08),
            })
            .collect();
        let update = SceneUpdate {
            deletions: Vec::new(),
            entities: vec![
                SceneEntity {
                    timestamp: Some(stamp(ns0)),
                    frame_id: "world".into(),
                    id: "plan_path".into(),
                    lines: vec![line],
                    ..Default::default()
                },
                SceneEntity {
                    timestamp: Some(stamp(ns0)),
                    frame_id: "world".into(),
                    id: "plan_tube".into(),
                    cubes,
                    ..Default::default()
                },
            ],
        };
        self.scene_plan.log_with_time(&update, ns0);
        self.note("/scene/plan", ns0);

        let scale = half
            .iter()
            .fold(0.0_f64, |m, h| m.max(h.max_element()))
            .max(1e-3);
        for (i, &ti) in t.iter().enumerate() {
            let ns = sim_ns(ti);
            let p = pts[i];
            let q = heading(tangent(&pts, i));
            let marker = SceneEntity {
                timestamp: Some(stamp(ns)),
                frame_id: "world".into(),
                id: "marker".into(),
                spheres: vec![SpherePrimitive {
                    pose: pose(p, DQuat::IDENTITY),
                    size: Some(vec3(DVec3::splat(0.6 * scale))),
                    color: rgba(1.0, 0.3, 0.1, 1.0),
                }],
                arrows: vec![ArrowPrimitive {
                    pose: pose(p, q),
                    shaft_length: 2.0 * scale,
                    shaft_diameter: 0.15 * scale,
                    head_length: 0.6 * scale,
                    head_diameter: 0.35 * scale,
                    color: rgba(1.0, 0.3, 0.1, 1.0),
                }],
                cubes: vec![CubePrimitive {
                    pose: pose(p, DQuat::IDENTITY),
                    size: Some(vec3(2.0 * half[i])),
                    color: rgba(1.0, 0.5, 0.1, 0.35),
                }],
                ..Default::default()
            };
            let update = SceneUpdate {
                deletions: Vec::new(),
                entities: vec![marker],
            };
            self.scene_marker.log_with_time(&update, ns);
            self.note("/scene/marker", ns);
            let tf = FrameTransforms {
                transforms: vec![FrameTransform {
                    timestamp: Some(stamp(ns)),
                    parent_frame_id: "world".into(),
                    child_frame_id: "marker".into(),
                    translation: Some(vec3(p)),
                    rotation: Some(quat(q)),
                }],
            };
            self.tf.log_with_time(&tf, ns);
            self.note("/tf", ns);
        }
        self.check_io()
    }

    /// Records one true plant under online replanning (module docs: `/mpc/<mode>/…`): every
    /// sample on `/mpc/<mode>/true`, every cycle on `/mpc/<mode>/cycle`, and at each cycle's
    /// measurement time the plan in force with its tube boxes, the true path so far and the
    /// obstacles on `/mpc/<mode>/scene` (each message whole, so a seek in Foxglove shows all
    /// of it; a mode without cycles gets the growing true path at evenly spaced samples).
    /// Call it once per mode.
    ///
    /// Errors as for [`plan`](Self::plan); an invalid obstacle (a radius or extent that is
    /// not positive, a non-finite coordinate) as in [`crate::task::Obstacles`].
    pub fn mpc(&mut self, run: &MpcTrace<'_>) -> crate::Result<()> {
        let n = run.t.len();
        check_times(run.t)?;
        check_len("true outputs (N x ny)", n * run.ny, run.y.len())?;
        check_len("reference outputs (N x ny)", n * run.ny, run.y_ref.len())?;
        check_len("commanded inputs (N x nu)", n * run.nu, run.u.len())?;
        check_len("input limits (nu)", run.nu, run.limit.len())?;
        if let Some(l) = run.limit_lower {
            check_len("lower input limits (nu)", run.nu, l.len())?;
        }
        check_len("true path (N points)", n, run.path.len())?;
        for o in run.obstacles {
            o.validate()?;
        }
        for c in run.cycles {
            check_len(
                "cycle tube half-extents",
                c.path.len(),
                c.half_extents.len(),
            )?;
            check_finite("cycle time", &[c.stats.t_measure])?;
        }
        let Some(&t0) = run.t.first() else {
            return Ok(());
        };
        let topics = ["true", "cycle", "scene"].map(|k| format!("/mpc/{}/{k}", run.mode));
        for t in &topics {
            self.check_clock(t, sim_ns(t0))?;
        }
        let ctx = self.ctx.clone();
        let samples = self
            .mpc_samples
            .entry(topics[0].clone())
            .or_insert_with(|| Arc::new(ctx.channel_builder(topics[0].clone()).build()))
            .clone();
        let cycles = self
            .mpc_cycles
            .entry(topics[1].clone())
            .or_insert_with(|| Arc::new(ctx.channel_builder(topics[1].clone()).build()))
            .clone();
        let scenes = self
            .mpc_scenes
            .entry(topics[2].clone())
            .or_insert_with(|| Arc::new(ctx.channel_builder(topics[2].clone()).build()))
            .clone();
        let limit_lower = lower_limits(run.limit, run.limit_lower);
        for (i, &t) in run.t.iter().enumerate() {
            let ns = sim_ns(t);
            samples.log_with_time(
                &MpcSample {
                    t,
                    y: run.y[i * run.ny..(i + 1) * run.ny].to_vec(),
                    y_ref: run.y_ref[i * run.ny..(i + 1) * run.ny].to_vec(),
                    u: run.u[i * run.nu..(i + 1) * run.nu].to_vec(),
                    limit: run.limit.to_vec(),
                    limit_lower: limit_lower.clone(),
                },
                ns,
            );
            self.note(&topics[0], ns);
        }
        let line = |pts: &[[f64; 3]], color| LinePrimitive {
            r#type: line_primitive::Type::LineStrip as i32,
            pose: pose(DVec3::ZERO, DQuat::IDENTITY),
            thickness: 4.0,
            scale_invariant: true,
            points: pts.iter().map(|&p| point3(DVec3::from_array(p))).collect(),
            color,
            ..Default::default()
        };
        // Every scene message is whole (the true path so far, the plan in force, the
        // obstacles): Foxglove restores only the last message of a topic when it seeks.
        let scene = |ns: u64, upto: usize, plan: Option<&(LinePrimitive, Vec<CubePrimitive>)>| {
            let entity = |id: &str| SceneEntity {
                timestamp: Some(stamp(ns)),
                frame_id: "world".into(),
                id: id.into(),
                ..Default::default()
            };
            let mut entities = vec![SceneEntity {
                lines: vec![line(&run.path[..upto], rgba(1.0, 0.3, 0.1, 1.0))],
                ..entity("true_path")
            }];
            if let Some((path, cubes)) = plan {
                entities.push(SceneEntity {
                    lines: vec![path.clone()],
                    ..entity("plan")
                });
                entities.push(SceneEntity {
                    cubes: cubes.clone(),
                    ..entity("plan_tube")
                });
            }
            if !run.obstacles.is_empty() {
                entities.push(obstacle_entity(ns, run.obstacles));
            }
            SceneUpdate {
                deletions: Vec::new(),
                entities,
            }
        };
        let mut last = sim_ns(t0);
        match run.cycles.first() {
            // no cycles (the offline mode): the true path as it grows, at evenly spaced samples
            None => {
                for i in (0..n).step_by(n.div_ceil(MPC_SCENE_FRAMES).max(1)) {
                    let ns = sim_ns(run.t[i]).max(last);
                    last = ns;
                    scenes.log_with_time(&scene(ns, i + 1, None), ns);
                    self.note(&topics[2], ns);
                }
            }
            // the obstacles from the start, before the first cycle
            Some(c) if sim_ns(c.stats.t_measure.max(0.0)) > last => {
                scenes.log_with_time(&scene(last, 1, None), last);
                self.note(&topics[2], last);
            }
            Some(_) => {}
        }
        let mut plan = None;
        for c in run.cycles {
            let ns = sim_ns(c.stats.t_measure.max(0.0)).max(last);
            last = ns;
            cycles.log_with_time(&c.stats, ns);
            self.note(&topics[1], ns);
            let upto = run.t.partition_point(|&t| t <= c.stats.t_measure).max(1);
            if !c.path.is_empty() {
                let m = c.path.len();
                let stride = m.div_ceil(MAX_TUBE_BOXES / 2).max(1);
                let cubes = (0..m)
                    .step_by(stride)
                    .map(|i| CubePrimitive {
                        pose: pose(DVec3::from_array(c.path[i]), DQuat::IDENTITY),
                        size: Some(vec3(2.0 * DVec3::from_array(c.half_extents[i]).abs())),
                        color: rgba(0.2, 0.6, 1.0, 0.08),
                    })
                    .collect();
                plan = Some((line(c.path, rgba(1.0, 0.85, 0.1, 1.0)), cubes));
            }
            scenes.log_with_time(&scene(ns, upto, plan.as_ref()), ns);
            self.note(&topics[2], ns);
        }
        // the whole true path at the end
        let ns = sim_ns(*run.t.last().unwrap_or(&t0)).max(last);
        scenes.log_with_time(&scene(ns, n, plan.as_ref()), ns);
        self.note(&topics[2], ns);
        self.check_io()
    }

    /// Records obstacles (spheres and axis-aligned boxes, [`crate::task::Obstacle`]) once at
    /// sim time `t0` on `/scene/obstacles`, as the entity `obstacles` (drawn in red, half
    /// transparent). [`record_plan`] calls it with the obstacles of the problem's task.
    ///
    /// The obstacles have a topic of their own: Foxglove restores only the last message of
    /// each topic when it seeks, so a second message on `/scene/plan` would hide the path.
    ///
    /// Errors: [`Error::OutOfRange`] when `t0` is negative or before the topic's last
    /// message, [`Error::NonFinite`] for a NaN or infinite `t0`; an invalid obstacle as in
    /// [`crate::task::Obstacles`].
    pub fn obstacles(&mut self, t0: f64, obstacles: &[crate::task::Obstacle]) -> crate::Result<()> {
        check_times(&[t0])?;
        for o in obstacles {
            o.validate()?;
        }
        let ns0 = sim_ns(t0);
        self.check_clock("/scene/obstacles", ns0)?;
        let update = SceneUpdate {
            deletions: Vec::new(),
            entities: vec![obstacle_entity(ns0, obstacles)],
        };
        self.scene_obstacles.log_with_time(&update, ns0);
        self.note("/scene/obstacles", ns0);
        self.check_io()
    }

    /// Records an arm moving through the plan on `/scene/arm`.
    ///
    /// `links[i]` lists the link frame poses (origin, orientation) at `t[i]` in `world`, from
    /// the base to the end effector. Joints are drawn as spheres, consecutive origins joined
    /// by cylinders of diameter `radius * 2`, and each frame's axes as short red/green/blue
    /// lines. Errors as for [`plan`](Self::plan); the number of links may vary per sample.
    pub fn arm(
        &mut self,
        t: &[f64],
        links: &[Vec<(DVec3, DQuat)>],
        radius: f64,
    ) -> crate::Result<()> {
        let n = t.len();
        check_times(t)?;
        check_len("arm link poses (N)", n, links.len())?;
        check_finite("arm link radius", &[radius])?;
        let Some(&t0) = t.first() else {
            return Ok(());
        };
        self.check_clock("/scene/arm", sim_ns(t0))?;
        let r = radius.abs().max(1e-4);
        for (i, &ti) in t.iter().enumerate() {
            let ns = sim_ns(ti);
            let frames = &links[i];
            let spheres = frames
                .iter()
                .map(|&(p, _)| SpherePrimitive {
                    pose: pose(p, DQuat::IDENTITY),
                    size: Some(vec3(DVec3::splat(2.6 * r))),
                    color: rgba(0.3, 0.3, 0.35, 1.0),
                })
                .collect();
            let cylinders = frames
                .windows(2)
                .filter_map(|w| {
                    let (a, b) = (w[0].0, w[1].0);
                    let d = b - a;
                    let len = d.length();
                    (len > 1e-9 && len.is_finite()).then(|| CylinderPrimitive {
                        pose: pose(0.5 * (a + b), DQuat::from_rotation_arc(DVec3::Z, d / len)),
                        size: Some(vec3(DVec3::new(2.0 * r, 2.0 * r, len))),
                        bottom_scale: 1.0,
                        top_scale: 1.0,
                        color: rgba(0.55, 0.6, 0.7, 0.9),
                    })
                })
                .collect();
            let axis_len = 4.0 * r;
            let mut points = Vec::with_capacity(frames.len() * 6);
            let mut colors = Vec::with_capacity(frames.len() * 6);
            for &(p, q) in frames {
                for (axis, c) in [
                    (
                        DVec3::X,
                        Color {
                            r: 1.0,
                            g: 0.0,
                            b: 0.0,
                            a: 1.0,
                        },
                    ),
                    (
                        DVec3::Y,
                        Color {
                            r: 0.0,
                            g: 1.0,
                            b: 0.0,
                            a: 1.0,
                        },
                    ),
                    (
                        DVec3::Z,
                        Color {
                            r: 0.0,
                            g: 0.0,
                            b: 1.0,
                            a: 1.0,
                        },
                    ),
                ] {
                    points.push(point3(p));
                    points.push(point3(p + axis_len * (q * axis)));
                    colors.push(c);
                    colors.push(c);
                }
            }
            let axes = LinePrimitive {
                r#type: line_primitive::Type::LineList as i32,
                pose: pose(DVec3::ZERO, DQuat::IDENTITY),
                thickness: 2.0,
                scale_invariant: true,
                points,
                colors,
                ..Default::default()
            };
            let update = SceneUpdate {
                deletions: Vec::new(),
                entities: vec![SceneEntity {
                    timestamp: Some(stamp(ns)),
                    frame_id: "world".into(),
                    id: "arm".into(),
                    spheres,
                    cylinders,
                    lines: vec![axes],
                    ..Default::default()
                }],
            };
            self.scene_arm.log_with_time(&update, ns);
            self.note("/scene/arm", ns);
        }
        self.check_io()
    }

    /// Records a quadrotor flying the plan on `/scene/vehicle`: at each `t[i]` the entity
    /// `vehicle` at position `poses[i].0` with attitude `poses[i].1` (body to world): a
    /// central body, two crossed arms of half-length `arm_length` along the body's `x` and `y`
    /// axes, and four rotor discs at their ends (rotor 1, on `+x`, the front, in red; the
    /// others grey). Errors as for [`plan`](Self::plan), and a non-positive or non-finite arm
    /// length ([`Error::OutOfRange`]).
    pub fn vehicle(
        &mut self,
        t: &[f64],
        poses: &[(DVec3, DQuat)],
        arm_length: f64,
    ) -> crate::Result<()> {
        let n = t.len();
        check_times(t)?;
        check_len("vehicle poses (N)", n, poses.len())?;
        if !(arm_length.is_finite() && arm_length > 0.0) {
            return Err(Error::OutOfRange {
                what: "vehicle arm length (must be positive and finite)",
                value: arm_length,
            });
        }
        for (p, q) in poses {
            check_finite("vehicle pose", &[p.x, p.y, p.z, q.x, q.y, q.z, q.w])?;
        }
        let Some(&t0) = t.first() else {
            return Ok(());
        };
        self.check_clock("/scene/vehicle", sim_ns(t0))?;
        let d = arm_length;
        let rotor = 0.4 * d;
        for (i, &ti) in t.iter().enumerate() {
            let ns = sim_ns(ti);
            let (p, q) = poses[i];
            let q = q.normalize();
            let at = |local: DVec3| p + q * local;
            let body = CubePrimitive {
                pose: pose(p, q),
                size: Some(vec3(DVec3::new(0.35 * d, 0.35 * d, 0.15 * d))),
                color: rgba(0.2, 0.2, 0.25, 1.0),
            };
            let arms = [DVec3::X, DVec3::Y].map(|axis| CubePrimitive {
                pose: pose(p, q),
                size: Some(vec3(2.0 * d * axis + 0.06 * d * (DVec3::ONE - axis))),
                color: rgba(0.45, 0.45, 0.5, 1.0),
            });
            let cylinders = [DVec3::X, DVec3::Y, -DVec3::X, -DVec3::Y]
                .iter()
                .enumerate()
                .map(|(k, &dir)| CylinderPrimitive {
                    pose: pose(at(d * dir + DVec3::new(0.0, 0.0, 0.06 * d)), q),
                    size: Some(vec3(DVec3::new(2.0 * rotor, 2.0 * rotor, 0.03 * d))),
                    bottom_scale: 1.0,
                    top_scale: 1.0,
                    color: if k == 0 {
                        rgba(0.9, 0.2, 0.15, 0.85)
                    } else {
                        rgba(0.6, 0.6, 0.65, 0.85)
                    },
                })
                .collect();
            let mut cubes = vec![body];
            cubes.extend(arms);
            let update = SceneUpdate {
                deletions: Vec::new(),
                entities: vec![SceneEntity {
                    timestamp: Some(stamp(ns)),
                    frame_id: "world".into(),
                    id: "vehicle".into(),
                    cubes,
                    cylinders,
                    ..Default::default()
                }],
            };
            self.scene_vehicle.log_with_time(&update, ns);
            self.note("/scene/vehicle", ns);
        }
        self.check_io()
    }

    /// Records one optimisation iteration: `stats` on `/optim/stats` and the candidate
    /// rollouts on `/optim/rollouts`, both at `EPOCH_NS + stats.iteration · ITERATION_STEP_NS`.
    ///
    /// `rollouts` holds `K` 3D paths of `samples_per_rollout` points each, flat (rollout `k`
    /// at `k * samples_per_rollout ..`), and `weights` their `K` MPPI weights; they are drawn
    /// as one `LINE_LIST` coloured by weight relative to the largest (faint blue to red), the
    /// heaviest also as a thick line strip. Pass a subsample, not every rollout. Empty
    /// `rollouts` writes only the stats. The entity ids are fixed, so each iteration replaces
    /// the previous one in the 3D panel.
    pub fn iteration(
        &mut self,
        stats: &IterationStats,
        rollouts: &[[f64; 3]],
        samples_per_rollout: usize,
        weights: &[f64],
    ) -> crate::Result<()> {
        let k = weights.len();
        check_len(
            "rollout points (K x samples_per_rollout)",
            k * samples_per_rollout,
            rollouts.len(),
        )?;
        let ns = stats
            .iteration
            .checked_mul(self.iteration_step_ns)
            .and_then(|d| d.checked_add(EPOCH_NS))
            .ok_or(Error::OutOfRange {
                what: "iteration index",
                value: stats.iteration as f64,
            })?;
        self.check_clock("/optim/stats", ns)?;
        self.check_clock("/optim/rollouts", ns)?;
        self.stats.log_with_time(stats, ns);
        self.note("/optim/stats", ns);
        if k > 0 && samples_per_rollout > 0 {
            let w_max = weights
                .iter()
                .filter(|w| w.is_finite())
                .fold(0.0_f64, |m, &w| m.max(w));
            let norm = |w: f64| if w_max > 0.0 { w / w_max } else { 0.0 };
            let segs = samples_per_rollout.saturating_sub(1);
            let mut points = Vec::with_capacity(2 * k * segs);
            let mut colors = Vec::with_capacity(2 * k * segs);
            let best = weights
                .iter()
                .enumerate()
                .filter(|(_, w)| w.is_finite())
                .fold((0, f64::NEG_INFINITY), |(bj, bw), (j, &w)| {
                    if w > bw { (j, w) } else { (bj, bw) }
                })
                .0;
            for (j, &w) in weights.iter().enumerate() {
                let c = weight_color(norm(w));
                let path = &rollouts[j * samples_per_rollout..(j + 1) * samples_per_rollout];
                for s in path.windows(2) {
                    points.push(point3(DVec3::from_array(s[0])));
                    points.push(point3(DVec3::from_array(s[1])));
                    colors.push(c);
                    colors.push(c);
                }
            }
            let best_path = &rollouts[best * samples_per_rollout..(best + 1) * samples_per_rollout];
            let update = SceneUpdate {
                deletions: Vec::new(),
                entities: vec![
                    SceneEntity {
                        timestamp: Some(stamp(ns)),
                        frame_id: "world".into(),
                        id: "rollouts".into(),
                        lines: vec![LinePrimitive {
                            r#type: line_primitive::Type::LineList as i32,
                            pose: pose(DVec3::ZERO, DQuat::IDENTITY),
                            thickness: 1.5,
                            scale_invariant: true,
                            points,
                            colors,
                            ..Default::default()
                        }],
                        ..Default::default()
                    },
                    SceneEntity {
                        timestamp: Some(stamp(ns)),
                        frame_id: "world".into(),
                        id: "best_rollout".into(),
                        lines: vec![LinePrimitive {
                            r#type: line_primitive::Type::LineStrip as i32,
                            pose: pose(DVec3::ZERO, DQuat::IDENTITY),
                            thickness: 3.0,
                            scale_invariant: true,
                            points: best_path
                                .iter()
                                .map(|p| point3(DVec3::from_array(*p)))
                                .collect(),
                            color: rgba(0.9, 0.1, 0.1, 1.0),
                            ..Default::default()
                        }],
                        ..Default::default()
                    },
                ],
            };
            self.rollouts.log_with_time(&update, ns);
            self.note("/optim/rollouts", ns);
        }
        self.check_io()
    }

    /// Records one perturbed Monte Carlo simulation on `/montecarlo/draw_<draw>`, one
    /// [`MonteCarloSample`] per sample.
    ///
    /// Record a subsample of the campaign: at most [`MAX_DRAW_TOPICS`] distinct draws, more
    /// return [`Error::OutOfRange`]. Other errors as for [`plan`](Self::plan).
    pub fn montecarlo(&mut self, draw: &DrawTrace<'_>) -> crate::Result<()> {
        let n = draw.t.len();
        check_times(draw.t)?;
        check_len("Monte Carlo inputs u (N x nu)", n * draw.nu, draw.u.len())?;
        check_len("Monte Carlo states x (N x nx)", n * draw.nx, draw.x.len())?;
        check_len("Monte Carlo left_box (N)", n, draw.left_box.len())?;
        check_len("Monte Carlo left_sq (N)", n, draw.left_sq.len())?;
        check_len("Monte Carlo left_ell (N)", n, draw.left_ell.len())?;
        if !self.draws.contains_key(&draw.draw) && self.draws.len() >= MAX_DRAW_TOPICS {
            return Err(Error::OutOfRange {
                what: "Monte Carlo draws recorded (at most MAX_DRAW_TOPICS distinct draws)",
                value: (self.draws.len() + 1) as f64,
            });
        }
        let Some(&t0) = draw.t.first() else {
            return Ok(());
        };
        let topic = format!("/montecarlo/draw_{}", draw.draw);
        self.check_clock(&topic, sim_ns(t0))?;
        let ctx = self.ctx.clone();
        let channel = self
            .draws
            .entry(draw.draw)
            .or_insert_with(|| Arc::new(ctx.channel_builder(topic.clone()).build()))
            .clone();
        for (i, &t) in draw.t.iter().enumerate() {
            let ns = sim_ns(t);
            let msg = MonteCarloSample {
                draw: draw.draw,
                sample: i as u64,
                t,
                u: draw.u[i * draw.nu..(i + 1) * draw.nu].to_vec(),
                x: draw.x[i * draw.nx..(i + 1) * draw.nx].to_vec(),
                left_box: draw.left_box[i],
                left_sq: draw.left_sq[i],
                left_ell: draw.left_ell[i],
            };
            channel.log_with_time(&msg, ns);
            self.note(&topic, ns);
        }
        self.check_io()
    }

    /// Closes the MCAP (summary, index, footer), renames `<path>.tmp` to `path` and returns
    /// the path with the message count of every topic.
    ///
    /// Returns [`Error::Io`] when any write, the close or the rename failed; the temporary
    /// file is then left where it is.
    pub fn finish(mut self) -> crate::Result<RecordSummary> {
        #[cfg(feature = "live")]
        self.stop_live();
        let handle = self.handle.take().ok_or(Error::Io {
            what: WHAT,
            kind: io::ErrorKind::Other,
        })?;
        let mut file = handle.close().map_err(sdk_error)?;
        file.flush().map_err(|e| Error::io(WHAT, &e))?;
        self.check_io()?;
        file.inner
            .get_ref()
            .sync_all()
            .map_err(|e| Error::io(WHAT, &e))?;
        drop(file);
        std::fs::rename(&self.tmp_path, &self.path).map_err(|e| Error::io(WHAT, &e))?;
        Ok(RecordSummary {
            path: self.path.clone(),
            counts: std::mem::take(&mut self.counts),
        })
    }

    /// Stamp iteration `i` at `EPOCH_NS + i · step_ns` instead of [`ITERATION_STEP_NS`], e.g.
    /// `t_f / iterations` so the whole optimisation replays within the plan's duration.
    /// Zero is rejected ([`Error::OutOfRange`]).
    pub fn set_iteration_step(&mut self, step_ns: u64) -> crate::Result<()> {
        if step_ns == 0 {
            return Err(Error::OutOfRange {
                what: "iteration step (ns)",
                value: 0.0,
            });
        }
        self.iteration_step_ns = step_ns;
        Ok(())
    }

    /// Where a recorder dropped without [`finish`](Self::finish) leaves its file:
    /// `<path>.partial`.
    pub fn partial_path(&self) -> PathBuf {
        with_suffix(&self.path, ".partial")
    }
}

impl Drop for Recorder {
    /// An unfinished recording is closed (a valid MCAP with what was logged) and moved to
    /// `<path>.partial`; errors cannot be reported from `drop` and are ignored.
    fn drop(&mut self) {
        #[cfg(feature = "live")]
        self.stop_live();
        if let Some(handle) = self.handle.take() {
            if let Ok(mut file) = handle.close() {
                let _ = file.flush();
            }
            let _ = std::fs::rename(&self.tmp_path, self.partial_path());
        }
    }
}

// ---------------------------------------------------------------------------------------
// Adapters from the library's own types (planner, rollout, Monte Carlo) to the recorder.
// ---------------------------------------------------------------------------------------

impl From<&crate::planner::IterationStats> for IterationStats {
    fn from(s: &crate::planner::IterationStats) -> Self {
        Self {
            iteration: s.iteration as u64,
            rollouts: s.rollouts as u64,
            best_cost: s.best_objective,
            mean_cost: s.mean_cost,
            max_violation: s.max_violation,
            feasible_fraction: s.feasible_fraction,
            ess: s.ess,
            temperature: s.temperature,
            sigma: s.sigma,
            elapsed_s: s.elapsed_s,
            log10_best_cost: s.best_objective.log10(),
        }
    }
}

/// A planner [`Observer`](crate::planner::Observer) that records every iteration's statistics
/// on `/optim/stats` and the paths of its `max_paths` heaviest candidates on
/// `/optim/rollouts`. `path(free, out)` appends the 3D points of the candidate with free
/// coordinates `free` (always the same number of points). A write error stops the run with
/// that error (the log written so far stays readable, see [`Recorder`]).
pub struct PlannerLog<'r, F> {
    rec: &'r mut Recorder,
    path: F,
    max_paths: usize,
    points: Vec<[f64; 3]>,
}

impl<'r, F: FnMut(&[f64], &mut Vec<[f64; 3]>)> PlannerLog<'r, F> {
    /// Records into `rec`, drawing at most `max_paths` candidates per iteration.
    pub fn new(rec: &'r mut Recorder, max_paths: usize, path: F) -> Self {
        Self {
            rec,
            path,
            max_paths,
            points: Vec::new(),
        }
    }
}

/// The path function of a [`PlannerLog`] made by [`PlannerLog::paths`]: the free coordinates
/// of a candidate to the 3D points appended.
pub type PathFn<'f> = Box<dyn FnMut(&[f64], &mut Vec<[f64; 3]>) + 'f>;

/// Candidates drawn per iteration by [`PlannerLog::paths`].
pub const LOGGED_PATHS: usize = 6;

/// Points per candidate path drawn by [`PlannerLog::paths`].
pub const LOGGED_PATH_POINTS: usize = 30;

impl<'r> PlannerLog<'r, ()> {
    /// The log of an optimisation of at most `iterations` iterations over `family`: its
    /// iterations spread over the plan's duration (`rec`'s iteration step set to
    /// `t_f / iterations`, at least 1 ns; see [`Recorder::set_iteration_step`]), each drawing
    /// its [`LOGGED_PATHS`] heaviest candidates as [`reference_path`]s of
    /// [`LOGGED_PATH_POINTS`] points mapped to 3D by `map` (the mass's position, an arm's
    /// flange through [`tip_pose`](crate::rbd::tip_pose)).
    ///
    /// Errors: none in practice (the step is at least 1 ns), [`Error::OutOfRange`] from
    /// [`Recorder::set_iteration_step`] otherwise.
    pub fn paths<'f, M: Fn(&[f64]) -> [f64; 3] + 'f>(
        rec: &'r mut Recorder,
        family: &'f crate::CurveFamily,
        iterations: usize,
        map: M,
    ) -> crate::Result<PlannerLog<'r, PathFn<'f>>> {
        let tf = family.tf();
        rec.set_iteration_step(((tf * 1e9) as u64 / iterations.max(1) as u64).max(1))?;
        Ok(PlannerLog::new(
            rec,
            LOGGED_PATHS,
            Box::new(move |free: &[f64], out: &mut Vec<[f64; 3]>| {
                reference_path(family, free, LOGGED_PATH_POINTS, &map, out)
            }),
        ))
    }
}

impl<F: FnMut(&[f64], &mut Vec<[f64; 3]>)> crate::planner::Observer for PlannerLog<'_, F> {
    fn observe(&mut self, v: &crate::planner::IterationView<'_>) -> crate::Result<()> {
        let k = v.weights.len();
        let n = v.candidates.len().checked_div(k).unwrap_or(0);
        let mut idx: Vec<usize> = (0..k).filter(|&c| v.scores[c].cost.is_finite()).collect();
        idx.sort_by(|&a, &b| v.weights[b].total_cmp(&v.weights[a]).then(a.cmp(&b)));
        idx.truncate(self.max_paths);
        self.points.clear();
        let mut per = 0;
        let mut weights = Vec::with_capacity(idx.len());
        for &c in &idx {
            let before = self.points.len();
            (self.path)(&v.candidates[c * n..(c + 1) * n], &mut self.points);
            let added = self.points.len() - before;
            if per == 0 {
                per = added;
            }
            if added != per {
                self.points.truncate(before);
                continue;
            }
            weights.push(v.weights[c]);
        }
        let stats = IterationStats::from(&v.stats);
        self.rec.iteration(&stats, &self.points, per, &weights)
    }
}

fn envelopes<const NP: usize>(
    unc: &crate::tube::Uncertainty<NP>,
    shapes: &[crate::tube::TubeShape; 3],
    values: &[f64],
    rows: &[[f64; NP]],
    dim: usize,
    skip: usize,
) -> crate::Result<[crate::tube::Envelope; 3]> {
    let e = |s| crate::tube::Envelope::new(unc, s, values, rows, dim, skip);
    Ok([e(shapes[0])?, e(shapes[1])?, e(shapes[2])?])
}

fn bounds(e: &[crate::tube::Envelope; 3]) -> TubeBounds<'_> {
    TubeBounds {
        box_upper: &e[0].upper,
        box_lower: &e[0].lower,
        sq_upper: &e[1].upper,
        sq_lower: &e[1].lower,
        ell_upper: &e[2].upper,
        ell_lower: &e[2].lower,
    }
}

/// Records the plan of `problem` rolled out in `traj` (`/plan/inputs`, `/plan/states`):
/// nominal inputs and states with their hyperbox, superquadric (order `k`) and ellipsoid
/// tubes, and the actuator limits (the larger magnitude of each input's bounds; infinite or
/// missing limits are written as the tube's peak, so plots keep their scale). When the
/// problem's task has [`Obstacles`](crate::task::Obstacles), also records them at the plan's
/// start ([`Recorder::obstacles`], `/scene/obstacles`).
pub fn record_plan<Sys: crate::ClosedLoop<NP>, const NP: usize>(
    rec: &mut Recorder,
    problem: &crate::Problem<Sys, NP>,
    traj: &crate::Trajectory<NP>,
    k: f64,
) -> crate::Result<()> {
    let d = traj.dims;
    let shapes = [
        crate::TubeShape::Hyperbox,
        crate::TubeShape::superquadric(k)?,
        crate::TubeShape::Ellipsoid,
    ];
    let unc = problem.uncertainty();
    let eu = envelopes(
        unc,
        &shapes,
        &traj.u,
        &traj.theta,
        d.nu,
        problem.tube_skip(),
    )?;
    let ex = envelopes(unc, &shapes, &traj.x, &traj.pi, d.nx, problem.tube_skip())?;
    let peak = eu[0]
        .upper
        .iter()
        .chain(&eu[0].lower)
        .fold(0.0f64, |m, v| m.max(v.abs()));
    // the bounds as they are (an open side drawn at the tube's peak)
    let (lower, upper): (Vec<f64>, Vec<f64>) = match problem.input_limits() {
        Some(l) => {
            l.0.lower()
                .iter()
                .zip(l.0.upper())
                .map(|(&lo, &hi)| {
                    (
                        if lo.is_finite() { lo } else { -peak },
                        if hi.is_finite() { hi } else { peak },
                    )
                })
                .unzip()
        }
        None => (vec![-peak; d.nu], vec![peak; d.nu]),
    };
    rec.plan(&PlanTrace {
        t: &traj.t,
        nu: d.nu,
        u: &traj.u,
        u_tubes: bounds(&eu),
        limit: &upper,
        limit_lower: Some(&lower),
        nx: d.nx,
        x: &traj.x,
        x_tubes: bounds(&ex),
    })?;
    let obstacles: Vec<crate::task::Obstacle> = problem
        .task()
        .obstacles()
        .flat_map(|o| o.obstacles.iter().copied())
        .collect();
    match traj.t.first() {
        Some(&t0) if !obstacles.is_empty() => rec.obstacles(t0, &obstacles),
        _ => Ok(()),
    }
}

/// Records the kept draws of a Monte Carlo report (`/montecarlo/draw_<d>`), with which tube
/// each left at each sample. The report must have been made with the shapes
/// `[Hyperbox, Superquadric, Ellipsoid]` in that order (as [`record_plan`] writes them).
pub fn record_montecarlo<const NP: usize>(
    rec: &mut Recorder,
    traj: &crate::Trajectory<NP>,
    report: &crate::eval::montecarlo::Report,
) -> crate::Result<()> {
    let d = traj.dims;
    for (i, draw) in report.kept.iter().enumerate().take(MAX_DRAW_TOPICS) {
        if draw.left.len() < 3 {
            return Err(Error::DimensionMismatch {
                what: "Monte Carlo shapes (hyperbox, superquadric, ellipsoid)",
                expected: 3,
                got: draw.left.len(),
            });
        }
        rec.montecarlo(&DrawTrace {
            draw: i as u64,
            t: &traj.t,
            nu: d.nu,
            u: &draw.u,
            nx: d.nx,
            x: &draw.x,
            left_box: &draw.left[0],
            left_sq: &draw.left[1],
            left_ell: &draw.left[2],
        })?;
    }
    Ok(())
}

/// Appends `points` samples (evenly spaced over the horizon) of the reference with free
/// coordinates `free`, mapped to 3D by `map` (e.g. the mass's position, or an arm's flange
/// through its forward kinematics): the candidate paths of [`PlannerLog`]. Appends nothing
/// when the coordinates do not make a curve (wrong length, non-finite).
pub fn reference_path(
    family: &crate::CurveFamily,
    free: &[f64],
    points: usize,
    map: &impl Fn(&[f64]) -> [f64; 3],
    out: &mut Vec<[f64; 3]>,
) {
    use crate::Reference;
    if let Ok(r) = family.curve(free) {
        let ny = family.ny();
        let (mut y, mut dy, mut ddy) = (vec![0.0; ny], vec![0.0; ny], vec![0.0; ny]);
        for j in 0..points {
            r.eval(
                family.tf() * j as f64 / (points.max(2) - 1) as f64,
                &mut y,
                &mut dy,
                &mut ddy,
            );
            out.push(map(&y));
        }
    }
}

// ---------------------------------------------------------------------------------------
// Live view: the foxglove SDK's WebSocket server on the recorder's context.
// ---------------------------------------------------------------------------------------

#[cfg(feature = "live")]
impl Recorder {
    /// What the I/O errors of the live view say they were serving.
    const LIVE: &'static str = "live view";

    /// Also serve every topic of this recording live over the Foxglove WebSocket protocol
    /// (the foxglove SDK's server) on `host:port` (`port` 0: any free port); returns the bound
    /// address. Foxglove connects with "Open connection → Foxglove WebSocket → ws://host:port".
    ///
    /// The server (named `sensitivity_tubes`) runs on the recorder's own context, so a client
    /// sees the channels created so far and those created later (`/montecarlo/draw_<d>`), and
    /// receives what is logged after it subscribed. [`finish`](Self::finish) and `drop` stop it.
    /// `host` is resolved first and the server bound to its first address, which is returned.
    ///
    /// Returns [`Error::Io`] (`what: "live view"`) when `host` does not resolve, the port is
    /// taken (`AddrInUse`) or cannot be bound, and with `AlreadyExists` when this recorder
    /// already serves a live view.
    ///
    /// # Panics
    ///
    /// When called from within an async (tokio) runtime: the SDK starts its server with a
    /// blocking call.
    pub fn serve_live(&mut self, host: &str, port: u16) -> crate::Result<std::net::SocketAddr> {
        use std::net::{SocketAddr, ToSocketAddrs};
        if self.live.is_some() {
            return Err(Error::Io {
                what: Self::LIVE,
                kind: io::ErrorKind::AlreadyExists,
            });
        }
        let addr = (host, port)
            .to_socket_addrs()
            .map_err(|e| Error::io(Self::LIVE, &e))?
            .next()
            .ok_or(Error::Io {
                what: Self::LIVE,
                kind: io::ErrorKind::AddrNotAvailable,
            })?;
        // The SDK binds `format!("{host}:{port}")`: an IPv6 address needs its brackets.
        let ip = match addr {
            SocketAddr::V4(a) => a.ip().to_string(),
            SocketAddr::V6(a) => format!("[{}]", a.ip()),
        };
        let server = foxglove::WebSocketServer::new()
            .name("sensitivity_tubes")
            .context(&self.ctx)
            .bind(ip, addr.port())
            .start_blocking()
            .map_err(|e| {
                let kind = match e {
                    FoxgloveError::Bind(io) | FoxgloveError::IoError(io) => io.kind(),
                    _ => io::ErrorKind::Other,
                };
                Error::Io {
                    what: Self::LIVE,
                    kind,
                }
            })?;
        let bound = SocketAddr::new(addr.ip(), server.port());
        self.live = Some(server);
        Ok(bound)
    }

    /// Stops the live view, if any: the listener closes and every client is sent a close frame
    /// in the background (waiting for it could block the caller's async runtime).
    fn stop_live(&mut self) {
        if let Some(server) = self.live.take() {
            server.stop().detach_all();
        }
    }
}
