//! Executable plans: a plan sampled on the controller's clock, with its tubes, written as CSV
//! or JSON for a robot's trajectory interface.
//!
//! [`sample_plan`] rolls the reference out on the problem's grid ([`Problem::evaluate`], the
//! nominal rollout with its sensitivity) and keeps every `period / t_s`-th sample from `t = 0`
//! to `t_f`: the reference's position, velocity and acceleration (for an arm, `q`, `q̇`, `q̈`),
//! the nominal input `u`, and its tube `u ∓ α` under a [`TubeShape`] (paper eq. 8–10; the
//! radii of [`Envelope`], so the margins of the samples are the evaluation's). When the task
//! has [`StateLimits`](crate::task::StateLimits), the tubes of the constrained states too.
//! [`sample_evaluation`] does the same from an [`Evaluation`] already at hand, without a
//! second rollout.
//!
//! What the channels are called, and in which units, is the caller's to say
//! ([`ExportLabels`]): the library does not guess whether the outputs are joints or
//! coordinates.
//!
//! ```
//! use sensitivity_tubes::record::export::{ExportLabels, sample_plan};
//! use sensitivity_tubes::paper::mass;
//! use sensitivity_tubes::{Integrator, TubeShape};
//! # fn main() -> sensitivity_tubes::Result<()> {
//! let problem = mass::paper_problem(Integrator::Euler, 9)?;
//! let plan = mass::paper_solution(&mass::RES_SQ)?;
//! let labels = ExportLabels::cartesian(["x", "y", "z"]);
//! // every 50 ms: t = 0, 0.05, …, 5 s
//! let samples = sample_plan(&problem, &plan, TubeShape::Hyperbox, Some(0.05), labels)?;
//! assert_eq!(samples.len(), 101);
//! assert_eq!(samples.t[100], 5.0);
//! # Ok(()) }
//! ```

use crate::closed_loop::{ClosedLoop, Grid};
use crate::error::{Error, Result, check_len};
use crate::problem::{Evaluation, Problem};
use crate::reference::Reference;
use crate::tube::{Envelope, TubeShape};
use serde_json::{Map, Value, json};
use std::fmt::Write as _;
use std::path::Path;

/// What the outputs of a plan are, which sets the export's keys.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OutputKind {
    /// Joint positions: keys `q`, `qd`, `qdd`, names under `joints`.
    Joints,
    /// Coordinates in space (the point mass's `x, y, z`): keys `y`, `dy`, `ddy`, names under
    /// `axes`.
    Cartesian,
}

impl OutputKind {
    /// The keys of position, velocity and acceleration, and of the output names.
    pub fn keys(self) -> [&'static str; 4] {
        match self {
            OutputKind::Joints => ["q", "qd", "qdd", "joints"],
            OutputKind::Cartesian => ["y", "dy", "ddy", "axes"],
        }
    }
}

/// Names and units of an export's channels.
///
/// The two constructors fill the units and the state names for the crate's two state
/// layouts, `x = (q, q̇)` ([`ArmLoop`](crate::robots::serial_arm::ArmLoop), revolute joints)
/// and `x = (z, ż)` ([`PointMass`](crate::robots::point_mass::PointMass)); change the fields for
/// anything else (a prismatic joint's metres, another system's states).
#[derive(Debug, Clone, PartialEq)]
pub struct ExportLabels {
    /// What the outputs are (sets the keys).
    pub kind: OutputKind,
    /// One name per reference output (joint or axis).
    pub outputs: Vec<String>,
    /// One name per input.
    pub inputs: Vec<String>,
    /// Units of the outputs' position, velocity and acceleration.
    pub output_units: [String; 3],
    /// Unit of the inputs.
    pub input_unit: String,
    /// One `(name, unit)` per plant state, read only when the task limits states.
    pub states: Vec<(String, String)>,
}

impl ExportLabels {
    /// A revolute arm whose joints are `joints` (inputs: their torques): rad, rad/s, rad/s²,
    /// Nm; states `<joint>.q`, then `<joint>.qd`.
    pub fn arm<S: Into<String>>(joints: impl IntoIterator<Item = S>) -> Self {
        let joints: Vec<String> = joints.into_iter().map(Into::into).collect();
        Self::layout(
            OutputKind::Joints,
            joints,
            ["rad", "rad/s", "rad/s^2"],
            "Nm",
            ["q", "qd"],
        )
    }
    /// The arm `model`'s joints by their names ([`arm`](Self::arm)).
    pub fn for_arm(model: &crate::rbd::Model) -> Self {
        Self::arm(model.joints().iter().map(|j| j.name.clone()))
    }
    /// Coordinates named `axes` (inputs: forces along them): m, m/s, m/s², N; states `<axis>.y`,
    /// then `<axis>.dy`.
    pub fn cartesian<S: Into<String>>(axes: impl IntoIterator<Item = S>) -> Self {
        let axes: Vec<String> = axes.into_iter().map(Into::into).collect();
        Self::layout(
            OutputKind::Cartesian,
            axes,
            ["m", "m/s", "m/s^2"],
            "N",
            ["y", "dy"],
        )
    }
    fn layout(
        kind: OutputKind,
        names: Vec<String>,
        units: [&str; 3],
        input_unit: &str,
        state_keys: [&str; 2],
    ) -> Self {
        let states = (0..2)
            .flat_map(|d| {
                names
                    .iter()
                    .map(move |n| (format!("{n}.{}", state_keys[d]), units[d].to_string()))
            })
            .collect();
        Self {
            kind,
            inputs: names.clone(),
            outputs: names,
            output_units: units.map(str::to_string),
            input_unit: input_unit.to_string(),
            states,
        }
    }
}

/// The file formats of [`PlanSamples::write`], by extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// `.csv`: a header row, then one row per sample.
    Csv,
    /// `.json`: one object of arrays of rows.
    Json,
}

impl Format {
    /// The format of `path` from its extension, `.csv` or `.json` (case-insensitive): to
    /// check an export path before the work that makes the plan.
    ///
    /// Errors: [`Error::Unsupported`] for any other extension or none.
    pub fn of(path: impl AsRef<Path>) -> Result<Self> {
        let ext = path
            .as_ref()
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase);
        match ext.as_deref() {
            Some("csv") => Ok(Format::Csv),
            Some("json") => Ok(Format::Json),
            _ => Err(Error::Unsupported {
                what: "plan export file extension (use .csv or .json)",
            }),
        }
    }
}

/// A plan sampled at a fixed period: plain data, one row per sample.
#[derive(Debug, Clone, PartialEq)]
pub struct PlanSamples {
    /// Names and units.
    pub labels: ExportLabels,
    /// The sampling period (s), a whole multiple of the problem's `t_s`.
    pub period: f64,
    /// The tube shape of the envelopes.
    pub shape: TubeShape,
    /// Sample times, `0, period, …, t_f`.
    pub t: Vec<f64>,
    /// Reference position `y_d(t)` per sample (joint `q` for an arm).
    pub y: Vec<Vec<f64>>,
    /// Reference velocity `ẏ_d(t)`.
    pub dy: Vec<Vec<f64>>,
    /// Reference acceleration `ÿ_d(t)`.
    pub ddy: Vec<Vec<f64>>,
    /// Nominal input `u(t)` of the rollout.
    pub u: Vec<Vec<f64>>,
    /// `u − α` per input.
    pub u_lower: Vec<Vec<f64>>,
    /// `u + α` per input.
    pub u_upper: Vec<Vec<f64>>,
    /// Indices of the states the task limits (empty without state limits).
    pub states: Vec<usize>,
    /// `x − α` of the limited states, per sample.
    pub x_lower: Vec<Vec<f64>>,
    /// `x + α` of the limited states, per sample.
    pub x_upper: Vec<Vec<f64>>,
}

/// Roll `reference` out on `problem` ([`Problem::evaluate`]) and sample it every `period`
/// seconds (`None`: every `t_s` of the problem's grid) with the tubes under `shape`; see
/// [`sample_evaluation`].
///
/// Errors: those of [`Problem::evaluate`] and of [`sample_evaluation`].
pub fn sample_plan<Sys: ClosedLoop<NP>, const NP: usize, R: Reference + ?Sized>(
    problem: &Problem<Sys, NP>,
    reference: &R,
    shape: TubeShape,
    period: Option<f64>,
    labels: ExportLabels,
) -> Result<PlanSamples> {
    let evaluation = problem.evaluate(reference, &[shape])?;
    sample_evaluation(problem, reference, &evaluation, shape, period, labels)
}

/// Sample `evaluation` — the evaluation of `reference` on `problem` (its nominal rollout and
/// sensitivity) — at `t = k · period` for `k = 0 … t_f / period`: the reference re-evaluated
/// at each sample time, the rollout's input, and the envelopes of the inputs and of the
/// states limited by the task under `shape` ([`Envelope`], with the problem's tube skip).
///
/// Errors: [`Error::ExportPeriod`] when `period` is not a positive whole multiple of `t_s`
/// (to 1e-9 relative) that divides the horizon; [`Error::DimensionMismatch`] when the labels
/// do not name every output and input (and every state, with state limits), or the
/// evaluation is not of this problem's grid and system; [`Envelope::new`]'s errors (a shape
/// that does not fit the uncertainty).
pub fn sample_evaluation<Sys: ClosedLoop<NP>, const NP: usize, R: Reference + ?Sized>(
    problem: &Problem<Sys, NP>,
    reference: &R,
    evaluation: &Evaluation<NP>,
    shape: TubeShape,
    period: Option<f64>,
    labels: ExportLabels,
) -> Result<PlanSamples> {
    let grid = problem.grid();
    let d = problem.system().dims();
    let tr = &evaluation.trajectory;
    check_len(
        "rollout samples (evaluation of this problem)",
        grid.samples,
        tr.len(),
    )?;
    check_len(
        "rollout inputs (evaluation of this problem)",
        d.nu,
        tr.dims.nu,
    )?;
    check_len(
        "rollout states (evaluation of this problem)",
        d.nx,
        tr.dims.nx,
    )?;
    check_len("reference outputs", d.ny, reference.ny())?;
    check_len("export labels: outputs", d.ny, labels.outputs.len())?;
    check_len("export labels: inputs", d.nu, labels.inputs.len())?;
    let stride = period_stride(grid, period)?;
    let period = period.unwrap_or(grid.ts);
    let skip = problem.tube_skip();
    let unc = problem.uncertainty();
    let inputs = Envelope::new(unc, shape, &tr.u, &tr.theta, d.nu, skip)?;
    let states: Vec<usize> = problem
        .task()
        .state_limits()
        .map(|l| l.0.constrained().collect())
        .unwrap_or_default();
    let state_env = if states.is_empty() {
        None
    } else {
        check_len("export labels: states", d.nx, labels.states.len())?;
        Some(Envelope::new(unc, shape, &tr.x, &tr.pi, d.nx, skip)?)
    };
    let n = (grid.samples - 1) / stride + 1;
    let mut out = PlanSamples {
        labels,
        period,
        shape,
        t: Vec::with_capacity(n),
        y: Vec::with_capacity(n),
        dy: Vec::with_capacity(n),
        ddy: Vec::with_capacity(n),
        u: Vec::with_capacity(n),
        u_lower: Vec::with_capacity(n),
        u_upper: Vec::with_capacity(n),
        x_lower: Vec::new(),
        x_upper: Vec::new(),
        states,
    };
    let nu = d.nu;
    for i in (0..grid.samples).step_by(stride) {
        let t = tr.t[i];
        let (mut y, mut dy, mut ddy) = (vec![0.0; d.ny], vec![0.0; d.ny], vec![0.0; d.ny]);
        reference.eval(t, &mut y, &mut dy, &mut ddy);
        out.t.push(t);
        out.y.push(y);
        out.dy.push(dy);
        out.ddy.push(ddy);
        out.u.push(tr.u_at(i).to_vec());
        out.u_lower
            .push(inputs.lower[i * nu..(i + 1) * nu].to_vec());
        out.u_upper
            .push(inputs.upper[i * nu..(i + 1) * nu].to_vec());
        if let Some(e) = &state_env {
            let nx = d.nx;
            out.x_lower
                .push(out.states.iter().map(|&k| e.lower[i * nx + k]).collect());
            out.x_upper
                .push(out.states.iter().map(|&k| e.upper[i * nx + k]).collect());
        }
    }
    Ok(out)
}

/// The number of grid steps between two export samples: `period / t_s` (`None`: 1), when
/// that is a whole number `m ≥ 1` (to 1e-9 relative) dividing the grid's steps, so the
/// samples `k · period` fall on the grid from `t = 0` to `t_f`. To check an export period
/// before the work that makes the plan.
///
/// Errors: [`Error::ExportPeriod`] otherwise (a non-positive or non-finite period too).
pub fn period_stride(grid: &Grid, period: Option<f64>) -> Result<usize> {
    let ts = grid.ts;
    let period = period.unwrap_or(ts);
    let err = Error::ExportPeriod {
        period,
        ts,
        tf: grid.tf,
    };
    if !(period.is_finite() && period > 0.0) {
        return Err(err);
    }
    let m = (period / ts).round();
    if !(m >= 1.0 && (m * ts - period).abs() <= 1e-9 * period) {
        return Err(err);
    }
    // saturates for a huge m, which then does not divide the steps
    let m = m as usize;
    let steps = grid.samples.saturating_sub(1);
    if steps == 0 || !steps.is_multiple_of(m) {
        return Err(err);
    }
    Ok(m)
}

impl PlanSamples {
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.t.len()
    }
    /// True when there is no sample.
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }

    /// The CSV header: `t [s]`, then per output `<name>.<key> [unit]` for position, velocity
    /// and acceleration, then `<input>.u`, `<input>.u_lower`, `<input>.u_upper`, and with
    /// state limits `<state>.x_lower`, `<state>.x_upper`.
    pub fn csv_header(&self) -> Vec<String> {
        let l = &self.labels;
        let keys = l.kind.keys();
        let mut h = vec!["t [s]".to_string()];
        for d in 0..3 {
            h.extend(
                l.outputs
                    .iter()
                    .map(|n| format!("{n}.{} [{}]", keys[d], l.output_units[d])),
            );
        }
        for key in ["u", "u_lower", "u_upper"] {
            h.extend(
                l.inputs
                    .iter()
                    .map(|n| format!("{n}.{key} [{}]", l.input_unit)),
            );
        }
        for key in ["x_lower", "x_upper"] {
            h.extend(self.states.iter().map(|&k| {
                let (n, unit) = &l.states[k];
                format!("{n}.{key} [{unit}]")
            }));
        }
        h
    }

    /// The samples as CSV: the [header](Self::csv_header), then one row per sample, every
    /// number in Rust's shortest round-trip form (`str::parse::<f64>` gives it back exactly).
    pub fn to_csv(&self) -> String {
        let mut s = self.csv_header().join(",");
        s.push('\n');
        for i in 0..self.len() {
            let _ = write!(s, "{:?}", self.t[i]);
            for block in [
                &self.y,
                &self.dy,
                &self.ddy,
                &self.u,
                &self.u_lower,
                &self.u_upper,
                &self.x_lower,
                &self.x_upper,
            ] {
                if let Some(row) = block.get(i) {
                    for v in row {
                        let _ = write!(s, ",{v:?}");
                    }
                }
            }
            s.push('\n');
        }
        s
    }

    /// The samples as a JSON object: `t`, the position, velocity and acceleration under the
    /// keys of [`OutputKind::keys`] (`q`, `qd`, `qdd` or `y`, `dy`, `ddy`), `u`, `u_lower`,
    /// `u_upper` as arrays of rows (one per sample), the output names (`joints` or `axes`),
    /// `inputs`, `units`, `period`, `shape`; with state limits `states` (names), `x_lower`
    /// and `x_upper`. Numbers round-trip exactly.
    pub fn to_json(&self) -> Value {
        let l = &self.labels;
        let [kp, kv, ka, names] = l.kind.keys();
        let mut m = Map::new();
        m.insert("t".into(), json!(self.t));
        m.insert(kp.into(), json!(self.y));
        m.insert(kv.into(), json!(self.dy));
        m.insert(ka.into(), json!(self.ddy));
        m.insert("u".into(), json!(self.u));
        m.insert("u_lower".into(), json!(self.u_lower));
        m.insert("u_upper".into(), json!(self.u_upper));
        m.insert(names.into(), json!(l.outputs));
        m.insert("inputs".into(), json!(l.inputs));
        let [up, uv, ua] = &l.output_units;
        m.insert(
            "units".into(),
            json!({"t": "s", kp: up, kv: uv, ka: ua, "u": l.input_unit}),
        );
        m.insert("period".into(), json!(self.period));
        m.insert("shape".into(), json!(self.shape.to_string()));
        if !self.states.is_empty() {
            let st: Vec<_> = self
                .states
                .iter()
                .map(|&k| json!({"name": l.states[k].0, "unit": l.states[k].1, "index": k}))
                .collect();
            m.insert("states".into(), json!(st));
            m.insert("x_lower".into(), json!(self.x_lower));
            m.insert("x_upper".into(), json!(self.x_upper));
        }
        Value::Object(m)
    }

    /// Write the samples to `path`, as CSV ([`to_csv`](Self::to_csv)) for a `.csv` file and
    /// JSON ([`to_json`](Self::to_json)) for a `.json` file (case-insensitive), creating
    /// the folder.
    ///
    /// Errors: [`Format::of`]'s for another extension (before anything is written),
    /// [`Error::Io`] when the file cannot be written.
    pub fn write(&self, path: impl AsRef<Path>) -> Result<()> {
        let path = path.as_ref();
        let text = match Format::of(path)? {
            Format::Csv => self.to_csv(),
            Format::Json => self.to_json().to_string(),
        };
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| Error::io("plan export folder", &e))?;
        }
        std::fs::write(path, text).map_err(|e| Error::io("plan export", &e))
    }
}
