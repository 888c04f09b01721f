//! The Python package's native module, `sensitivity_tubes._core`: a thin typed layer over the
//! crate's front door ([`sensitivity_tubes::dynamic`]). Every number is computed by the crate;
//! this file converts arguments (keyword arguments, numpy arrays), releases the GIL while the
//! core works, turns Ctrl-C into an interrupt of the planner and the core's errors into the
//! package's exceptions (`sensitivity_tubes.errors`).

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::time::Duration;

use numpy::{PyArray1, PyArray2, PyArrayMethods};
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyType};

use sensitivity_tubes::closed_loop::second_order::InputBound;
use sensitivity_tubes::dynamic::arm::{
    self, ArmCheck, ArmObjective, ArmStudy, ArmSummary, TorqueLimit,
};
use sensitivity_tubes::dynamic::{AnyEvaluation, AnyProblem};
use sensitivity_tubes::eval::certify::{Certification, CertifyConfig};
use sensitivity_tubes::eval::montecarlo::{MonteCarlo, Report};
use sensitivity_tubes::paper::arm::{PointToPoint, default_start, quarter_turn};
use sensitivity_tubes::paper::mass;
use sensitivity_tubes::planner::{IterationView, Observer, PlanResult, PlannerConfig};
use sensitivity_tubes::rbd::{self, Model, urdf};
use sensitivity_tubes::record::export::ExportLabels;
use sensitivity_tubes::record::summary::{GaussianMass, MassSummary, PlanRun, PlanSummary};
use sensitivity_tubes::reference::SplineReference;
use sensitivity_tubes::robots::serial_arm::{Payload, UncertainChoice};
use sensitivity_tubes::scoring::Path;
use sensitivity_tubes::task::position_tube;
use sensitivity_tubes::tube::Uncertainty;
use sensitivity_tubes::{Error, Integrator, TubeShape, check};

// ---------------------------------------------------------------------------------------------
// errors

/// The package's exception class `name` (`Error`, `InvalidInputError`, `DivergedError`), from
/// the pure-Python module `sensitivity_tubes.errors`.
fn exception(name: &str, message: String) -> PyErr {
    Python::attach(|py| {
        match py
            .import("sensitivity_tubes.errors")
            .and_then(|m| m.getattr(name))
            .and_then(|c| c.cast_into::<PyType>().map_err(PyErr::from))
        {
            Ok(cls) => PyErr::from_type(cls, message),
            Err(e) => e,
        }
    })
}

/// Bad input: `InvalidInputError`, a subclass of `ValueError` and of the package's `Error`.
fn invalid(message: impl Into<String>) -> PyErr {
    exception("InvalidInputError", message.into())
}

/// A core error as the package's exception: bad input as `InvalidInputError`, the rest as
/// `Error` (a diverged rollout as `DivergedError`).
fn core(e: Error) -> PyErr {
    let class = match e {
        Error::Diverged { .. } => "DivergedError",
        Error::Exhausted { .. } | Error::Io { .. } | Error::NotAffine { .. } => "Error",
        _ => "InvalidInputError",
    };
    exception(class, e.to_string())
}

trait OrPy<T> {
    fn py(self) -> PyResult<T>;
}
impl<T> OrPy<T> for Result<T, Error> {
    fn py(self) -> PyResult<T> {
        self.map_err(core)
    }
}

// ---------------------------------------------------------------------------------------------
// arguments

fn parse_integrator(name: &str) -> PyResult<Integrator> {
    name.parse::<Integrator>()
        .map_err(|e| invalid(format!("integrator: {e} (euler or rk4)")))
}

fn scoring_path(name: &str) -> PyResult<Path> {
    name.parse::<Path>()
        .map_err(|e| invalid(format!("path: {e}")))
}

/// One value for every joint, or one per joint.
fn per_joint(what: &str, v: &[f64], n: usize) -> PyResult<Vec<f64>> {
    match v {
        [a] => Ok(vec![*a; n]),
        a if a.len() == n => Ok(a.to_vec()),
        a => Err(invalid(format!(
            "{what} needs 1 or {n} values (the chain has {n} joints), got {}",
            a.len()
        ))),
    }
}

/// Run `work` with the GIL released on a thread of its own (a pool of `threads` workers, 0: all
/// cores), checking for Ctrl-C every 50 ms: on a signal `interrupt` is raised (the planner stops
/// at the next iteration), the work is joined, and the signal's exception (`KeyboardInterrupt`)
/// is returned. A panic in the core becomes `RuntimeError`.
fn run_detached<T: Send>(
    py: Python<'_>,
    threads: usize,
    interrupt: &Arc<AtomicBool>,
    work: impl FnOnce() -> Result<T, Error> + Send,
) -> PyResult<T> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| PyRuntimeError::new_err(format!("thread pool: {e}")))?;
    // set by the worker when it is done; the caller waits on it with the GIL released
    let done = (Mutex::new(false), Condvar::new());
    let mut signal: Option<PyErr> = None;
    let joined = std::thread::scope(|s| {
        let done = &done;
        let handle = s.spawn(move || {
            let out = pool.install(work);
            *done.0.lock().unwrap_or_else(|e| e.into_inner()) = true;
            done.1.notify_all();
            out
        });
        loop {
            let finished = py.detach(|| {
                let guard = done.0.lock().unwrap_or_else(|e| e.into_inner());
                let (guard, _) = done
                    .1
                    .wait_timeout_while(guard, Duration::from_millis(50), |d| !*d)
                    .unwrap_or_else(|e| e.into_inner());
                *guard
            });
            if finished || handle.is_finished() {
                break;
            }
            if signal.is_none()
                && let Err(e) = py.check_signals()
            {
                interrupt.store(true, Ordering::Relaxed);
                signal = Some(e);
            }
        }
        py.detach(|| handle.join())
    });
    if let Some(e) = signal {
        return Err(e);
    }
    match joined {
        Ok(out) => out.py(),
        Err(panic) => {
            let what = panic
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| panic.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "a panic".into());
            Err(PyRuntimeError::new_err(format!(
                "the core panicked (a bug: please report it): {what}"
            )))
        }
    }
}

/// `threads`, or every core for 0; more than 1,024 is refused (a typo, not a machine).
fn threads_or_all(threads: usize) -> PyResult<usize> {
    const MAX_THREADS: usize = 1024;
    match threads {
        0 => Ok(std::thread::available_parallelism().map_or(1, |n| n.get())),
        t if t <= MAX_THREADS => Ok(t),
        t => Err(invalid(format!(
            "threads is {t}: at most {MAX_THREADS} (0: every core)"
        ))),
    }
}

/// The progress callback: `callback(iteration, stats)` after every iteration; returning `False`
/// stops the planner at the next iteration (the best plan so far is returned). An exception in
/// the callback stops it too and is raised once the planner returns.
struct Progress {
    callback: Option<Py<PyAny>>,
    interrupt: Arc<AtomicBool>,
    error: Option<PyErr>,
}

impl Observer for Progress {
    fn observe(&mut self, v: &IterationView<'_>) -> Result<(), Error> {
        let Some(cb) = &self.callback else {
            return Ok(());
        };
        let s = &v.stats;
        let stop = Python::attach(|py| -> PyResult<bool> {
            let d = PyDict::new(py);
            d.set_item("iteration", s.iteration)?;
            d.set_item("rollouts", s.rollouts)?;
            d.set_item("best_objective", s.best_objective)?;
            d.set_item("best_cost", s.best_cost)?;
            d.set_item("mean_cost", s.mean_cost)?;
            d.set_item("max_violation", s.max_violation)?;
            d.set_item("feasible_fraction", s.feasible_fraction)?;
            d.set_item("ess", s.ess)?;
            d.set_item("temperature", s.temperature)?;
            d.set_item("sigma", s.sigma)?;
            d.set_item("elapsed_s", s.elapsed_s)?;
            let r = cb.bind(py).call1((s.iteration, d))?;
            Ok(r.is_instance_of::<PyBool>() && !r.is_truthy()?)
        });
        match stop {
            Ok(false) => {}
            Ok(true) => self.interrupt.store(true, Ordering::Relaxed),
            Err(e) => {
                self.interrupt.store(true, Ordering::Relaxed);
                self.error.get_or_insert(e);
            }
        }
        Ok(())
    }
}

// ---------------------------------------------------------------------------------------------
// arrays

fn array1<'py>(py: Python<'py>, v: &[f64]) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_slice(py, v)
}

/// `rows` of equal length as a 2-D array (`n × m`; `0 × 0` when empty).
fn array2<'py>(py: Python<'py>, rows: &[Vec<f64>]) -> PyResult<Bound<'py, PyArray2<f64>>> {
    PyArray2::from_vec2(py, rows).map_err(|e| PyRuntimeError::new_err(e.to_string()))
}

/// A flat row-major `n × m` buffer as a 2-D array.
fn reshape<'py>(py: Python<'py>, flat: &[f64], m: usize) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let m = m.max(1);
    array1(py, flat).reshape([flat.len() / m, m])
}

fn json_to_py(py: Python<'_>, v: &serde_json::Value) -> PyResult<Py<PyAny>> {
    let text = serde_json::to_string(v).map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    Ok(py.import("json")?.call_method1("loads", (text,))?.unbind())
}

// ---------------------------------------------------------------------------------------------
// the arm

/// A serial arm loaded from a URDF file: the chain from `root` to `tip` with its links'
/// inertial parameters, joint limits, armature and friction (Pinocchio's folding rules for
/// fixed joints).
#[pyclass(frozen, module = "sensitivity_tubes")]
struct Arm {
    model: Model,
    urdf: String,
}

#[pymethods]
impl Arm {
    /// Load the chain from `root` to `tip` of the URDF file `path` (default: the URDF's root
    /// and its only leaf). `armature`: reflected rotor inertia per joint (kg m², one value or
    /// one per joint; URDFs have none). `friction`: nominal `(viscous Nm s/rad, Coulomb Nm)`
    /// on every joint, replacing the URDF's damping and friction.
    #[staticmethod]
    #[pyo3(signature = (path, root=None, tip=None, armature=None, friction=None))]
    fn from_urdf(
        path: &str,
        root: Option<&str>,
        tip: Option<&str>,
        armature: Option<Vec<f64>>,
        friction: Option<(f64, f64)>,
    ) -> PyResult<Self> {
        let mut model = urdf::load_chain(path, root, tip).map_err(|e| match e {
            urdf::UrdfError::Io { .. } => exception("UrdfNotFoundError", e.to_string()),
            e => invalid(e.to_string()),
        })?;
        let n = model.dof();
        if n > rbd::MAX_DOF {
            return Err(invalid(format!(
                "{path}: the chain from {} to {} has {n} joints; at most {} are supported (choose a shorter chain with root/tip)",
                model.root(),
                model.tip(),
                rbd::MAX_DOF
            )));
        }
        if let Some(a) = armature {
            let a = per_joint("armature", &a, n)?;
            for &x in &a {
                check::non_negative("armature (kg m^2)", x).py()?;
            }
            model = model.with_armature(&a).py()?;
        }
        if let Some((b, c)) = friction {
            check::non_negative("friction viscous (Nm s/rad)", b).py()?;
            check::non_negative("friction Coulomb (Nm)", c).py()?;
            model = model.with_friction(&vec![b; n], &vec![c; n]).py()?;
        }
        Ok(Self {
            model,
            urdf: path.to_string(),
        })
    }

    /// The robot's name in the URDF.
    #[getter]
    fn name(&self) -> String {
        self.model.name().to_string()
    }
    /// Number of joints of the chain.
    #[getter]
    fn dof(&self) -> usize {
        self.model.dof()
    }
    /// The chain's root link.
    #[getter]
    fn root(&self) -> String {
        self.model.root().to_string()
    }
    /// The chain's tip link.
    #[getter]
    fn tip(&self) -> String {
        self.model.tip().to_string()
    }
    /// The joints' names, root first.
    #[getter]
    fn joints(&self) -> Vec<String> {
        self.model.joints().iter().map(|j| j.name.clone()).collect()
    }
    /// The links' masses (kg), root first.
    #[getter]
    fn masses<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        let m: Vec<f64> = self.model.bodies().iter().map(|b| b.mass).collect();
        array1(py, &m)
    }
    /// The URDF's effort limits per joint (Nm or N; `inf` where the URDF gives none).
    #[getter]
    fn effort_limits<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        array1(py, &self.model.effort_limits())
    }
    /// The URDF's position limits per joint, `(lower, upper)` (rad or m; `∓inf` where the
    /// URDF gives none, as for a continuous joint).
    #[getter]
    fn position_limits<'py>(
        &self,
        py: Python<'py>,
    ) -> (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>) {
        let j = self.model.joints();
        let lower: Vec<f64> = j.iter().map(|j| j.limits.lower).collect();
        let upper: Vec<f64> = j.iter().map(|j| j.limits.upper).collect();
        (array1(py, &lower), array1(py, &upper))
    }
    /// The URDF's speed limits `|q̇|` per joint (rad/s or m/s; `inf` where it gives none).
    #[getter]
    fn velocity_limits<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        let v: Vec<f64> = self
            .model
            .joints()
            .iter()
            .map(|j| j.limits.velocity)
            .collect();
        array1(py, &v)
    }
    fn __repr__(&self) -> String {
        format!(
            "Arm(name={:?}, dof={}, root={:?}, tip={:?}, urdf={:?})",
            self.model.name(),
            self.model.dof(),
            self.model.root(),
            self.model.tip(),
            self.urdf
        )
    }
}

/// What a problem of either kind holds: the problem to plan, the one to check a plan on, the
/// shapes of its evaluation, and how to validate and summarise.
enum Kind {
    Arm {
        study: Box<ArmStudy>,
        motion: PointToPoint,
        urdf: String,
        payload_cylinder: Option<[f64; 2]>,
        limit_source: String,
    },
    Mass {
        problem: AnyProblem,
        control_points: usize,
        k: f64,
        obstacles: Option<f64>,
        gaussian: Option<Gaussian>,
    },
}

/// The mass under Gaussian parameters (the `mass` example's `--uncertainty gaussian`).
struct Gaussian {
    uncertainty: Uncertainty<2>,
    sigma: f64,
    confidence: f64,
    joint: bool,
    /// The chance tube the plan is constrained with.
    shape: TubeShape,
}

impl Gaussian {
    /// How the tube was chosen, as the example's summary says it.
    fn tube(&self) -> &'static str {
        if self.joint {
            "joint over the trajectory"
        } else {
            "per constraint"
        }
    }
}

impl Kind {
    fn planned(&self) -> &AnyProblem {
        match self {
            Kind::Arm { study, .. } => &study.problem,
            Kind::Mass { problem, .. } => problem,
        }
    }
    fn checked(&self) -> &AnyProblem {
        match self {
            Kind::Arm { study, .. } => &study.check,
            Kind::Mass { problem, .. } => problem,
        }
    }
    fn shapes(&self) -> Vec<TubeShape> {
        match self {
            Kind::Arm { .. } => arm::SHAPES.to_vec(),
            Kind::Mass {
                gaussian: Some(g), ..
            } => vec![g.shape, TubeShape::Ellipsoid],
            Kind::Mass { k, .. } => vec![
                TubeShape::Hyperbox,
                TubeShape::Superquadric { k: *k },
                TubeShape::Ellipsoid,
            ],
        }
    }
    fn limits(&self) -> Vec<f64> {
        match self {
            Kind::Arm { study, .. } => study.limits.clone(),
            Kind::Mass { problem, .. } => problem.input_limits().unwrap_or(&[]).to_vec(),
        }
    }
}

/// A planning problem: an arm's point-to-point motion ([`ArmProblem`]) or the paper's 3D mass
/// ([`MassProblem`]).
#[pyclass(frozen, subclass, module = "sensitivity_tubes")]
struct Problem {
    kind: Arc<Kind>,
}

/// A plan and its evaluation (objective, margins and tubes, re-checked on the generic path).
#[pyclass(frozen, module = "sensitivity_tubes")]
struct Plan {
    kind: Arc<Kind>,
    result: PlanResult,
    evaluation: Arc<AnyEvaluation>,
    run: PlanRun,
    /// Candidates per iteration it was planned with (the certification re-plans with as many).
    samples: usize,
    certification: Option<Certification>,
}

/// A Monte Carlo validation of a plan: the true closed loop simulated at random parameter
/// draws (and the box's vertices), each draw's inputs compared with the tubes and the limits.
#[pyclass(frozen, module = "sensitivity_tubes")]
struct MonteCarloReport {
    report: Report,
    limits: Vec<f64>,
    /// The second-order bound (none under Gaussian parameters).
    second_order: Option<InputBound>,
    seed: u64,
    /// The inputs' unit: Nm for an arm, N for the mass.
    unit: &'static str,
}

fn plan_with(
    py: Python<'_>,
    kind: &Arc<Kind>,
    cfg: PlannerConfig,
    threads: usize,
    progress: Option<Py<PyAny>>,
) -> PyResult<Plan> {
    let interrupt = Arc::new(AtomicBool::new(false));
    let mut observer = Progress {
        callback: progress,
        interrupt: interrupt.clone(),
        error: None,
    };
    let shapes = kind.shapes();
    let shape = cfg.shape;
    let seed = cfg.seed;
    let integrator = kind.planned().grid().integrator;
    let k = kind.clone();
    let flag = interrupt.clone();
    let obs = &mut observer;
    let all = threads_or_all(threads)?;
    let samples = cfg.samples;
    let (result, evaluation) = run_detached(py, all, &interrupt, move || {
        let mut planner = k.planned().planner(cfg)?;
        planner.set_interrupt(flag);
        let result = planner.optimise(obs)?;
        let evaluation = k.checked().evaluate(&result.reference, &shapes)?;
        Ok((result, evaluation))
    })?;
    if let Some(e) = observer.error {
        return Err(e);
    }
    Ok(Plan {
        kind: kind.clone(),
        result,
        evaluation: Arc::new(evaluation),
        run: PlanRun {
            shape,
            threads: all,
            integrator,
            seed,
        },
        samples,
        certification: None,
    })
}

impl Problem {
    /// The planner's default settings for this problem (the examples' defaults).
    fn default_config(&self) -> PlannerConfig {
        match &*self.kind {
            Kind::Arm { study, .. } => study.planner_config(),
            Kind::Mass { gaussian, .. } => PlannerConfig {
                samples: mass::PLANNER_SAMPLES,
                max_iterations: mass::PLANNER_ITERATIONS,
                sigma0: mass::PLANNER_SIGMA0,
                shape: gaussian.as_ref().map_or(TubeShape::Hyperbox, |g| g.shape),
                ..PlannerConfig::default()
            },
        }
    }
    /// The tube the constraint uses: the hyperbox, or the chance tube of a Gaussian.
    fn default_shape(&self) -> TubeShape {
        self.default_config().shape
    }
}

#[pymethods]
impl Problem {
    /// The number of uncertain parameters `n_p`.
    #[getter]
    fn n_parameters(&self) -> usize {
        self.kind.planned().parameters()
    }
    /// The nominal parameters `p_n`.
    #[getter]
    fn nominal<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        array1(py, &self.kind.planned().nominal())
    }
    /// Their half-widths `Δp` (the box `p_n ± Δp` of paper eq. 2).
    #[getter]
    fn half_widths<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        array1(py, &self.kind.planned().half_widths())
    }
    /// The symmetric input limits `u_max` (Nm, N), one per input.
    #[getter]
    fn limits<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        array1(py, &self.kind.limits())
    }
    /// The time step `t_s` (s).
    #[getter]
    fn ts(&self) -> f64 {
        self.kind.planned().grid().ts
    }
    /// The duration `t_f` (s).
    #[getter]
    fn tf(&self) -> f64 {
        self.kind.planned().grid().tf
    }

    /// Plan a robust reference with the sampling planner (MPPI with covariance adaptation,
    /// DESIGN.md §5), scoring every candidate with the exact hyperbox tube (paper eq. 8) as
    /// the constraint. `seed` fixes the plan for any number of `threads` (0: all cores).
    /// `samples`: candidates per iteration; `iterations`: the budget; `sigma0`: the initial
    /// exploration (m or rad; default: the problem's); `path`: how candidates are scored
    /// (`auto`, `generic`, `hand`, `lanes`, `affine`: every path is exact); `time_budget`:
    /// seconds (None: none), a deadline that also stops the iteration in progress starting
    /// candidates (so a timed plan is not reproducible). `progress(iteration, stats)` is called after every iteration;
    /// returning `False` stops early with the best plan so far. Ctrl-C stops within one
    /// iteration and raises `KeyboardInterrupt`. The GIL is released while planning.
    #[pyo3(signature = (*, seed=0, threads=0, samples=None, iterations=None, sigma0=None, path="auto", time_budget=None, progress=None))]
    #[allow(clippy::too_many_arguments)]
    fn plan(
        &self,
        py: Python<'_>,
        seed: u64,
        threads: usize,
        samples: Option<usize>,
        iterations: Option<usize>,
        sigma0: Option<f64>,
        path: &str,
        time_budget: Option<f64>,
        progress: Option<Py<PyAny>>,
    ) -> PyResult<Plan> {
        let d = self.default_config();
        if let Some(s) = sigma0 {
            check::positive("sigma0", s).py()?;
        }
        let time_budget = match time_budget {
            Some(t) => Some(Duration::from_secs_f64(
                check::positive("time_budget (s)", t).py()?,
            )),
            None => None,
        };
        let cfg = PlannerConfig {
            samples: samples.unwrap_or(d.samples),
            max_iterations: iterations.unwrap_or(d.max_iterations),
            sigma0: sigma0.unwrap_or(d.sigma0),
            seed,
            path: scoring_path(path)?,
            time_budget,
            ..d
        };
        plan_with(py, &self.kind, cfg, threads, progress)
    }

    /// A stored plan (a summary's `plan.control_points`, `n_outputs × n_control_points`, as
    /// `Plan.control_points` gives them) as a plan of this problem, scored and evaluated as
    /// a planned one (0 iterations, stop `Given`): validate, certify, sample or record it.
    /// Raises `InvalidInputError` when it does not start and end as this problem's motion.
    fn plan_of(&self, py: Python<'_>, control_points: Vec<Vec<f64>>) -> PyResult<Plan> {
        let pb = self.kind.planned();
        let family = pb.family();
        let (ny, n) = (pb.dims().ny, family.basis().len());
        if control_points.len() != ny || control_points.iter().any(|r| r.len() != n) {
            return Err(invalid(format!(
                "control_points must be {ny} x {n} (outputs x control points of the problem's curves)"
            )));
        }
        let flat: Vec<f64> = control_points.concat();
        check::all_finite("control_points", &flat).py()?;
        let reference = SplineReference::new(family.basis().clone(), family.tf(), ny, flat).py()?;
        let shape = self.default_shape();
        let kind = self.kind.clone();
        let shapes = kind.shapes();
        let interrupt = Arc::new(AtomicBool::new(false));
        let (result, evaluation) = run_detached(py, 1, &interrupt, move || {
            let result = kind.planned().plan_of(reference, shape)?;
            let evaluation = kind.checked().evaluate(&result.reference, &shapes)?;
            Ok((result, evaluation))
        })?;
        Ok(Plan {
            kind: self.kind.clone(),
            result,
            evaluation: Arc::new(evaluation),
            run: PlanRun {
                shape,
                threads: 1,
                integrator: pb.grid().integrator,
                seed: 0,
            },
            samples: self.default_config().samples,
            certification: None,
        })
    }

    /// Certify `plan` (DESIGN.md §7.1): simulate the true closed loop at the box's vertices and
    /// random draws, tighten the limits where they are exceeded and re-plan, until a fresh
    /// validation set shows no excess; with `second_order`, also tighten by the second-order
    /// bound (DESIGN.md §10). Returns the certified plan (its `certification` holds the
    /// rounds). Settings as the Rust examples' `--certify`. The GIL is released; Ctrl-C
    /// raises `KeyboardInterrupt` once the certification returns.
    #[pyo3(signature = (plan, *, seed=0, second_order=false, threads=0))]
    fn certify(
        &self,
        py: Python<'_>,
        plan: &Plan,
        seed: u64,
        second_order: bool,
        threads: usize,
    ) -> PyResult<Plan> {
        let kind = self.kind.clone();
        let result = plan.result.clone();
        let samples = plan.samples;
        let shapes = kind.shapes();
        let interrupt = Arc::new(AtomicBool::new(false));
        let all = threads_or_all(threads)?;
        let (certified, c, evaluation) = run_detached(py, all, &interrupt, move || {
            let (certified, c) = match &*kind {
                Kind::Arm { study, .. } => {
                    let cfg = CertifyConfig {
                        seed,
                        second_order,
                        ..CertifyConfig::default()
                    };
                    study.certify(&result, &cfg)?
                }
                Kind::Mass {
                    gaussian: Some(_), ..
                } => {
                    return Err(Error::Unsupported {
                        what: "certification under Gaussian parameters (it is for the box)",
                    });
                }
                Kind::Mass { problem, .. } => {
                    let cfg = mass::certify_config(seed, samples, result.path, second_order);
                    let limits = kind.limits();
                    problem.certify(&result, &limits, TubeShape::Hyperbox, &cfg)?
                }
            };
            let evaluation = kind.checked().evaluate(&certified.reference, &shapes)?;
            Ok((certified, c, evaluation))
        })?;
        Ok(Plan {
            kind: self.kind.clone(),
            result: certified,
            evaluation: Arc::new(evaluation),
            run: plan.run,
            samples,
            certification: Some(c),
        })
    }

    /// Validate `plan` by Monte Carlo: `draws` random parameter draws with `seed` and, when
    /// `vertices` (default: with at most 10 parameters), the box's `2^n_p` vertices; inputs
    /// saturated at the limits when `saturate`. Each draw is tested against the hyperbox,
    /// superquadric and ellipsoid tubes, the limits, and the second-order tube (under
    /// Gaussian parameters: the chance tube). `keep`: draws whose trajectories are kept for
    /// `record`. The GIL is released; Ctrl-C raises `KeyboardInterrupt` once it returns.
    #[pyo3(signature = (plan, *, draws=None, seed=0, vertices=None, saturate=false, keep=10, threads=0))]
    #[allow(clippy::too_many_arguments)]
    fn validate(
        &self,
        py: Python<'_>,
        plan: &Plan,
        draws: Option<usize>,
        seed: u64,
        vertices: Option<bool>,
        saturate: bool,
        keep: usize,
        threads: usize,
    ) -> PyResult<MonteCarloReport> {
        let kind = self.kind.clone();
        let result = plan.result.clone();
        let ev = plan.evaluation.clone();
        let interrupt = Arc::new(AtomicBool::new(false));
        let all = threads_or_all(threads)?;
        let (report, limits, second) = run_detached(py, all, &interrupt, move || {
            let pb = kind.planned();
            match &*kind {
                Kind::Arm { study, .. } => {
                    let d = draws.unwrap_or(arm::MONTE_CARLO_DRAWS);
                    let mut cfg = study.monte_carlo(d, seed, keep);
                    cfg.vertices = vertices.unwrap_or(cfg.vertices);
                    cfg.saturate = saturate;
                    let c = study.validate(&result, &ev, &cfg)?;
                    Ok((c.report, c.limits, Some(c.second_order)))
                }
                Kind::Mass {
                    gaussian: Some(g),
                    obstacles,
                    ..
                } => {
                    // a Gaussian has no worst case: the chance tube, no second-order bound
                    let limits = kind.limits();
                    let cfg = MonteCarlo {
                        samples: draws.unwrap_or(mass::MONTE_CARLO_DRAWS_GAUSSIAN),
                        vertices: vertices.unwrap_or(true),
                        seed,
                        saturate,
                        keep,
                        shapes: kind.shapes(),
                        tube_skip: pb.tube_skip(),
                        obstacles: obstacles.map(mass::blocking_spheres).into_iter().collect(),
                        epsilon: 1.0 - g.confidence,
                        chance_tube: Some(g.shape),
                        ..MonteCarlo::default()
                    };
                    let report = pb.validate(&result.reference, &ev, &limits, &cfg)?;
                    Ok((report, limits, None))
                }
                Kind::Mass { obstacles, .. } => {
                    let limits = kind.limits();
                    let second = pb.second_order(&result.reference, &limits)?;
                    let cfg = MonteCarlo {
                        samples: draws.unwrap_or(mass::MONTE_CARLO_DRAWS),
                        vertices: vertices.unwrap_or(true),
                        seed,
                        saturate,
                        keep,
                        shapes: kind.shapes(),
                        tube_skip: pb.tube_skip(),
                        obstacles: obstacles.map(mass::blocking_spheres).into_iter().collect(),
                        second_order: Some(second.quadratic),
                        ..MonteCarlo::default()
                    };
                    let report = pb.validate(&result.reference, &ev, &limits, &cfg)?;
                    Ok((report, limits, Some(second.bound)))
                }
            }
        })?;
        let unit = match &*self.kind {
            Kind::Arm { .. } => "Nm",
            Kind::Mass { .. } => "N",
        };
        Ok(MonteCarloReport {
            report,
            limits,
            second_order: second,
            seed,
            unit,
        })
    }

    /// The summary the Rust example writes (`logs/<example>.summary.json`) for `plan` and its
    /// Monte Carlo `report`, as a dict (`json.dump` it to get the same file).
    fn summary(
        &self,
        py: Python<'_>,
        plan: &Plan,
        report: &MonteCarloReport,
    ) -> PyResult<Py<PyAny>> {
        let v = match &*self.kind {
            Kind::Arm {
                study,
                motion,
                urdf,
                payload_cylinder,
                limit_source,
            } => {
                let check = ArmCheck {
                    limits: report.limits.clone(),
                    report: report.report.clone(),
                    second_order: report
                        .second_order
                        .ok_or_else(|| invalid("the report has no second-order bound"))?,
                };
                ArmSummary {
                    study,
                    urdf,
                    payload_cylinder: *payload_cylinder,
                    motion,
                    limit_source,
                    plan: &plan.result,
                    evaluation: &plan.evaluation,
                    run: plan.run,
                    check: &check,
                    certification: plan.certification.as_ref(),
                    seed: report.seed,
                }
                .to_json()
                .py()?
            }
            Kind::Mass {
                control_points,
                gaussian,
                ..
            } => MassSummary {
                plan: PlanSummary::new(
                    &plan.result,
                    plan.evaluation.cost(),
                    |s| plan.evaluation.margin_of(s),
                    &self.kind.shapes(),
                    plan.run,
                ),
                control_points: *control_points,
                montecarlo: &report.report,
                seed: report.seed,
                second_order: report.second_order.as_ref(),
                certification: plan.certification.as_ref(),
                gaussian: gaussian.as_ref().map(|g| GaussianMass {
                    uncertainty: &g.uncertainty,
                    sigma_relative: g.sigma,
                    confidence: g.confidence,
                    joint: g.joint,
                    tube: g.tube(),
                }),
            }
            .to_json(),
        };
        json_to_py(py, &v)
    }

    /// Record `plan` (its tubes and, for an arm, the links along it) and the kept draws of
    /// `report` to the MCAP file `path` for Foxglove (zstd; written to `<path>.tmp` and
    /// renamed when complete).
    #[pyo3(signature = (path, plan, report=None))]
    fn record(
        &self,
        py: Python<'_>,
        path: &str,
        plan: &Plan,
        report: Option<&MonteCarloReport>,
    ) -> PyResult<String> {
        let kind = self.kind.clone();
        let ev = plan.evaluation.clone();
        let rep = report.map(|r| r.report.clone());
        let path = path.to_string();
        let k = match &*self.kind {
            Kind::Arm { .. } => sensitivity_tubes::paper::ur::UR_SUPERQUADRIC_ORDER,
            Kind::Mass { k, .. } => *k,
        };
        let interrupt = Arc::new(AtomicBool::new(false));
        run_detached(py, 1, &interrupt, move || {
            let mut rec = sensitivity_tubes::record::Recorder::create(&path)?;
            if let Kind::Mass {
                gaussian: Some(g), ..
            } = &*kind
            {
                // the plan and draw topics carry the box's tubes, which a Gaussian does not
                // have: the scene with the chance tube of the position
                let typed = ev.downcast::<2>().ok_or(Error::Unsupported {
                    what: "a mass evaluation of another width",
                })?;
                let (path, half) =
                    position_tube(&typed.trajectory, &g.uncertainty, [0, 1, 2], g.shape, 0);
                rec.scene(&typed.trajectory.t, &path, &half)?;
                let done = rec.finish()?;
                return Ok(done.path.display().to_string());
            }
            kind.checked().record_plan(&mut rec, &ev, k)?;
            if let Some(rep) = &rep {
                kind.planned().record_montecarlo(&mut rec, &ev, rep)?;
            }
            let done = rec.finish()?;
            Ok(done.path.display().to_string())
        })
    }
}

/// The paper's point-to-point problem (Sec. IV-B, eq. 46) on a URDF arm under computed
/// torque on the nominal model: degree-8 Bézier references from rest at `q0` to rest at `qf`
/// in `tf` seconds, sampled every `ts`; the objective is the terminal sensitivity
/// `‖Π(t_f) W Π(t_f)ᵀ‖₂` (or, with `objective="min-bound"`, the smallest torque bound), and
/// the hyperbox torque tubes must stay within the limits.
///
/// Uncertain parameters (half-widths of the box, paper eq. 2): `link_masses` (relative, every
/// link), `payload_mass_delta` (kg) and `payload_com_delta` (m, one value or x, y, z) of a
/// payload of `payload_mass` kg at `payload_com` (m, tip frame), a solid cylinder
/// `payload_cylinder` (radius, height in m); `friction_delta` (viscous Nm s/rad, Coulomb Nm),
/// one offset common to every joint (`friction_per_joint`: one per joint).
///
/// `limit`: `"rule"` (the paper's rule, at most the URDF's effort), `"effort"` (the URDF's),
/// a number or one per joint (Nm). `joint_limits`: keep the position and velocity tubes within
/// the URDF's joint limits.
#[pyclass(frozen, extends = Problem, module = "sensitivity_tubes")]
struct ArmProblem;

#[pymethods]
impl ArmProblem {
    #[new]
    #[pyo3(signature = (arm, *, link_masses=0.2, payload_mass=0.0, payload_mass_delta=0.0,
        payload_com=(0.0, 0.0, 0.0), payload_com_delta=vec![0.0], payload_cylinder=(0.05, 0.1),
        friction_delta=(0.0, 0.0), friction_per_joint=false, q0=None, qf=None, tf=None,
        ts=0.005, integrator="euler", limit=None, joint_limits=false, objective="kernel"))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        arm: &Arm,
        link_masses: f64,
        payload_mass: f64,
        payload_mass_delta: f64,
        payload_com: (f64, f64, f64),
        payload_com_delta: Vec<f64>,
        payload_cylinder: (f64, f64),
        friction_delta: (f64, f64),
        friction_per_joint: bool,
        q0: Option<Vec<f64>>,
        qf: Option<Vec<f64>>,
        tf: Option<f64>,
        ts: f64,
        integrator: &str,
        limit: Option<&Bound<'_, PyAny>>,
        joint_limits: bool,
        objective: &str,
    ) -> PyResult<PyClassInitializer<Self>> {
        let model = arm.model.clone();
        let n = model.dof();
        check::non_negative("payload_mass (kg)", payload_mass).py()?;
        check::half_width_within(
            "payload_mass_delta (kg)",
            payload_mass_delta,
            "payload_mass (kg)",
            payload_mass,
        )
        .py()?;
        let (r, h) = payload_cylinder;
        check::positive("payload_cylinder radius (m)", r).py()?;
        check::positive("payload_cylinder height (m)", h).py()?;
        let com = [payload_com.0, payload_com.1, payload_com.2];
        check::all_finite("payload_com (m)", &com).py()?;
        let payload =
            (payload_mass > 0.0).then(|| Payload::solid_cylinder(payload_mass, com, r, h));
        let com_delta = match payload_com_delta.as_slice() {
            [d] => [*d; 3],
            [x, y, z] => [*x, *y, *z],
            d => {
                return Err(invalid(format!(
                    "payload_com_delta needs 1 or 3 values, got {}",
                    d.len()
                )));
            }
        };
        let uncertain = UncertainChoice {
            link_masses,
            payload_mass: payload_mass_delta,
            payload_com: com_delta,
            viscous: friction_delta.0,
            coulomb: friction_delta.1,
            friction_per_joint,
        }
        .checked_parameters(&model, payload.is_some())
        .py()?;
        let q0 = q0.unwrap_or_else(|| default_start(n));
        let qf = qf.unwrap_or_else(|| quarter_turn(&q0));
        check::all_finite("q0 (rad or m)", &q0).py()?;
        check::all_finite("qf (rad or m)", &qf).py()?;
        let tf = tf.unwrap_or(if n == 7 { 1.5 } else { 1.0 });
        check::positive("tf (s)", tf).py()?;
        check::positive("ts (s)", ts).py()?;
        let motion = PointToPoint {
            q0,
            qf,
            tf,
            ts,
            integrator: parse_integrator(integrator)?,
        };
        let (limit, limit_source) = match limit {
            None => (TorqueLimit::PaperRule, "rule".to_string()),
            Some(l) => {
                if let Ok(s) = l.extract::<String>() {
                    (
                        TorqueLimit::parse(&s).map_err(|e| invalid(format!("limit: {e}")))?,
                        s,
                    )
                } else if let Ok(v) = l.extract::<f64>() {
                    (TorqueLimit::Uniform(v), format!("{v}"))
                } else {
                    let v: Vec<f64> = l.extract().map_err(|_| {
                        invalid(
                            "limit is \"rule\", \"effort\", a number or one number per joint (Nm)",
                        )
                    })?;
                    let source = v
                        .iter()
                        .map(|x| format!("{x}"))
                        .collect::<Vec<_>>()
                        .join(",");
                    (TorqueLimit::PerJoint(v), source)
                }
            }
        };
        let objective = match objective {
            "kernel" => ArmObjective::Kernel,
            "min-bound" | "min_bound" => ArmObjective::MinBound,
            o => {
                return Err(invalid(format!(
                    "objective is \"kernel\" or \"min-bound\", got {o:?}"
                )));
            }
        };
        let free =
            AnyProblem::arm_point_to_point(model, payload, &uncertain, &motion, None).py()?;
        let study = ArmStudy::new(free, &limit, joint_limits, objective).py()?;
        Ok(PyClassInitializer::from(Problem {
            kind: Arc::new(Kind::Arm {
                study: Box::new(study),
                motion,
                urdf: arm.urdf.clone(),
                payload_cylinder: Some([r, h]),
                limit_source,
            }),
        })
        .add_subclass(Self))
    }

    /// The uncertain parameters' names, in the order of the sensitivity's columns.
    #[getter]
    fn parameters(self_: PyRef<'_, Self>) -> PyResult<Vec<String>> {
        let base = self_.as_super();
        let arm = base.kind.checked().arm().py()?;
        Ok(arm.uncertain.iter().map(|p| p.name(arm.model)).collect())
    }

    /// The min-norm guess: `cost`, `peak_superquadric` (max(|u| + α_Q), k = 10, Nm),
    /// `rule_limit` (the paper's rule, Nm) and `hyperbox_bound` (max(|u| + α), Nm).
    #[getter]
    fn guess(self_: PyRef<'_, Self>, py: Python<'_>) -> PyResult<Py<PyAny>> {
        let base = self_.as_super();
        let Kind::Arm { study, .. } = &*base.kind else {
            unreachable!("an ArmProblem holds an arm")
        };
        let g = &study.guess;
        let d = PyDict::new(py);
        d.set_item("cost", g.cost)?;
        d.set_item("peak_superquadric", g.peak_superquadric)?;
        d.set_item("rule_limit", g.rule_limit)?;
        d.set_item("hyperbox_bound", g.hyperbox_bound)?;
        Ok(d.into_any().unbind())
    }

    fn __repr__(self_: PyRef<'_, Self>) -> PyResult<String> {
        let base = self_.as_super();
        let Kind::Arm { study, motion, .. } = &*base.kind else {
            unreachable!("an ArmProblem holds an arm")
        };
        let arm = study.check.arm().py()?;
        Ok(format!(
            "ArmProblem(arm={:?}, dof={}, n_parameters={}, tf={} s, ts={} s, limits={:?} Nm, objective={:?})",
            arm.model.name(),
            arm.model.dof(),
            study.free.parameters(),
            motion.tf,
            motion.ts,
            study
                .limits
                .iter()
                .map(|l| (l * 1e4).round() / 1e4)
                .collect::<Vec<_>>(),
            study.objective
        ))
    }
}

/// The paper's 3D point mass (Sec. IV-A): a degree-8 reference per axis (`control_points`
/// per axis; more: a clamped B-spline) from rest at the origin to rest at the goal in 5 s,
/// `t_s` = 5 ms; mass and damping uncertain by ±25 % (paper eq. 2); objective
/// `‖Π(t_f) W Π(t_f)ᵀ‖_F` under `|u_i| ≤ 16 N` with the exact hyperbox tube. `obstacles`: the
/// radius (m) of two spheres on the straight line to the goal whose position tube must stay
/// clear (`mass_obstacles`). `k`: the order of the superquadric tube evaluated beside the box
/// and the ellipsoid.
#[pyclass(frozen, extends = Problem, module = "sensitivity_tubes")]
struct MassProblem;

#[pymethods]
impl MassProblem {
    #[new]
    #[pyo3(signature = (*, control_points=9, integrator="euler", obstacles=None, k=50.0,
        uncertainty="box", sigma=0.1, confidence=0.95, joint=false))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        control_points: usize,
        integrator: &str,
        obstacles: Option<f64>,
        k: f64,
        uncertainty: &str,
        sigma: f64,
        confidence: f64,
        joint: bool,
    ) -> PyResult<PyClassInitializer<Self>> {
        TubeShape::superquadric(k).py()?;
        let mut pb = mass::paper_problem(parse_integrator(integrator)?, control_points).py()?;
        let gaussian = match uncertainty {
            "box" => None,
            "gaussian" => {
                check::positive("sigma (relative standard deviation)", sigma).py()?;
                check::open_unit_interval("confidence", confidence).py()?;
                pb = mass::with_gaussian_parameters(&pb, sigma).py()?;
                let epsilon = 1.0 - confidence;
                let shape = if joint {
                    TubeShape::chance_joint(epsilon, 2)
                } else {
                    TubeShape::chance(epsilon)
                }
                .py()?;
                Some(Gaussian {
                    uncertainty: pb.uncertainty().clone(),
                    sigma,
                    confidence,
                    joint,
                    shape,
                })
            }
            u => {
                return Err(invalid(format!(
                    "uncertainty is \"box\" or \"gaussian\", got {u:?}"
                )));
            }
        };
        let pb = match obstacles {
            Some(r) => {
                check::positive("obstacles (sphere radius, m)", r).py()?;
                pb.to_builder()
                    .term(mass::blocking_spheres(r))
                    .build()
                    .py()?
            }
            None => pb,
        };
        Ok(PyClassInitializer::from(Problem {
            kind: Arc::new(Kind::Mass {
                problem: AnyProblem::new(pb),
                control_points,
                k,
                obstacles,
                gaussian,
            }),
        })
        .add_subclass(Self))
    }

    fn __repr__(self_: PyRef<'_, Self>) -> String {
        let base = self_.as_super();
        let Kind::Mass {
            control_points,
            obstacles,
            gaussian,
            ..
        } = &*base.kind
        else {
            unreachable!("a MassProblem holds the mass")
        };
        let uncertainty = match gaussian {
            Some(g) => format!(
                "gaussian, sigma={} of nominal, confidence={}{}",
                g.sigma,
                g.confidence,
                if g.joint { ", joint" } else { "" }
            ),
            None => "box, +-25 %".to_string(),
        };
        format!(
            "MassProblem(control_points={control_points}, samples={}, limits=16 N, uncertainty=({uncertainty}), obstacles={obstacles:?})",
            base.kind.planned().grid().samples
        )
    }
}

#[pymethods]
impl Plan {
    /// The objective, re-evaluated on the generic path (for an arm `‖Π(t_f) W Π(t_f)ᵀ‖₂`, paper
    /// eq. 46; for the mass the Frobenius norm).
    #[getter]
    fn cost(&self) -> f64 {
        self.evaluation.cost()
    }
    /// Whether the plan meets every constraint with the exact hyperbox tube.
    #[getter]
    fn feasible(&self) -> bool {
        self.result.feasible
    }
    /// Its total relative constraint violation (0 when feasible).
    #[getter]
    fn violation(&self) -> f64 {
        self.result.score.violation
    }
    /// The margin `min(u_max − (|u| + α))` under the hyperbox tube (Nm, N; negative: over the
    /// limit).
    #[getter]
    fn margin(&self) -> Option<f64> {
        self.evaluation.margin_of(TubeShape::Hyperbox)
    }
    /// The margin under each evaluated tube shape, by name.
    #[getter]
    fn margins(&self) -> Vec<(String, Option<f64>)> {
        self.kind
            .shapes()
            .iter()
            .map(|&s| (s.name().to_string(), self.evaluation.margin_of(s)))
            .collect()
    }
    /// `max(|u| + α)` under the hyperbox tube (Nm, N).
    #[getter]
    fn bound(&self) -> f64 {
        self.evaluation.max_abs_u_plus_radius(TubeShape::Hyperbox)
    }
    /// Iterations run.
    #[getter]
    fn iterations(&self) -> usize {
        self.result.iterations
    }
    /// Candidates scored.
    #[getter]
    fn rollouts(&self) -> usize {
        self.result.rollouts
    }
    /// Planning wall time (s).
    #[getter]
    fn wall_s(&self) -> f64 {
        self.result.wall.as_secs_f64()
    }
    /// Why the planner stopped.
    #[getter]
    fn stop(&self) -> String {
        format!("{:?}", self.result.stop)
    }
    /// The scoring path used.
    #[getter]
    fn path(&self) -> String {
        self.result.path.name().to_string()
    }
    /// The reference per output as monomials in absolute time, highest power first
    /// (`n_outputs × (degree + 1)`), or None for B-splines with interior knots.
    #[getter]
    fn coefficients<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyArray2<f64>>>> {
        self.result
            .reference
            .to_monomials()
            .map(|c| array2(py, &c))
            .transpose()
    }
    /// The reference's control points (`n_outputs × n_control_points`).
    #[getter]
    fn control_points<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let ny = self.kind.planned().dims().ny;
        let cp = self.result.reference.control_points();
        let per = cp.len() / ny.max(1);
        // control points are stored per output, contiguous
        reshape(py, cp, per)
    }
    /// The certification rounds, when the plan was certified (`Problem.certify`), as a dict.
    #[getter]
    fn certification(&self, py: Python<'_>) -> PyResult<Option<Py<PyAny>>> {
        self.certification
            .as_ref()
            .map(|c| json_to_py(py, &c.to_json()))
            .transpose()
    }
    /// The nominal rollout: times `t` (s, `N`), states `x` (`N × n_x`), inputs `u` (`N × n_u`).
    fn rollout<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let dims = self.evaluation.dims();
        let d = PyDict::new(py);
        d.set_item("t", array1(py, self.evaluation.t()))?;
        d.set_item("x", reshape(py, self.evaluation.x(), dims.nx)?)?;
        d.set_item("u", reshape(py, self.evaluation.u(), dims.nu)?)?;
        Ok(d)
    }
    /// The plan as the controller executes it, every `dt` seconds (default: the control step;
    /// a whole multiple of it that divides the horizon), with the hyperbox tubes of every
    /// channel: `t` (s), reference `y`, `dy`, `ddy`, inputs `u` with `u_lower`, `u_upper`, and
    /// the tubes of the states `x_lower`, `x_upper` (columns `states`), each `samples × n`.
    #[pyo3(signature = (dt=None))]
    fn sample<'py>(&self, py: Python<'py>, dt: Option<f64>) -> PyResult<Bound<'py, PyDict>> {
        let pb = self.kind.checked();
        let labels = match pb.arm() {
            Ok(a) => ExportLabels::for_arm(a.model),
            Err(_) => ExportLabels::cartesian(["x", "y", "z"]),
        };
        let s = pb
            .sample(
                &self.result.reference,
                &self.evaluation,
                TubeShape::Hyperbox,
                dt,
                labels,
            )
            .py()?;
        let d = PyDict::new(py);
        d.set_item("t", array1(py, &s.t))?;
        for (key, rows) in [
            ("y", &s.y),
            ("dy", &s.dy),
            ("ddy", &s.ddy),
            ("u", &s.u),
            ("u_lower", &s.u_lower),
            ("u_upper", &s.u_upper),
            ("x_lower", &s.x_lower),
            ("x_upper", &s.x_upper),
        ] {
            d.set_item(key, array2(py, rows)?)?;
        }
        d.set_item("states", s.states.clone())?;
        d.set_item("period", s.period)?;
        Ok(d)
    }
    fn __repr__(&self) -> String {
        format!(
            "Plan(cost={:.7e}, feasible={}, margin={:.4}, bound={:.4}, iterations={}, rollouts={}, wall_s={:.3}, stop={:?})",
            self.cost(),
            if self.result.feasible {
                "True"
            } else {
                "False"
            },
            self.margin().unwrap_or(f64::NAN),
            self.bound(),
            self.result.iterations,
            self.result.rollouts,
            self.wall_s(),
            self.result.stop
        )
    }
}

#[pymethods]
impl MonteCarloReport {
    /// Draws simulated (random and vertices).
    #[getter]
    fn draws(&self) -> usize {
        self.report.draws
    }
    /// Of which the box's vertices.
    #[getter]
    fn vertices(&self) -> usize {
        self.report.vertices
    }
    /// Draws whose simulation diverged (counted as outside every tube and over the limits).
    #[getter]
    fn diverged(&self) -> usize {
        self.report.diverged
    }
    /// Draws with some input over its limit.
    #[getter]
    fn limit_violations(&self) -> usize {
        self.report.limit_violations
    }
    /// The largest `|u_i| − u_max,i` over all draws (Nm, N; ≤ 0 when no draw exceeds a
    /// limit).
    #[getter]
    fn worst_limit_excess(&self) -> f64 {
        self.report.worst_limit_excess
    }
    /// The largest `|u|` over all draws, samples and inputs (Nm, N).
    #[getter]
    fn max_abs_u(&self) -> f64 {
        self.report.max_abs_u
    }
    /// The largest `|u_i|` per input (Nm, N).
    #[getter]
    fn max_abs_u_per_input<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        array1(py, &self.report.max_abs_u_per_input)
    }
    /// The peak `max_k |u_i(t_k)|` of every draw and input (`draws × n_u`, random draws first,
    /// then the vertices; `inf` for a diverged draw).
    #[getter]
    fn peaks<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        reshape(
            py,
            &self.report.peaks,
            self.report.max_abs_u_per_input.len(),
        )
    }
    /// The limits the draws were checked against (Nm, N).
    #[getter]
    fn limits<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        array1(py, &self.limits)
    }
    /// Fraction of draws leaving each tube shape by more than 2 % of its largest radius.
    #[getter]
    fn outside(&self) -> Vec<(String, f64)> {
        self.report
            .shapes
            .iter()
            .map(|s| (s.shape.name().to_string(), s.outside_2pct))
            .collect()
    }
    /// The second-order bound of the plan (DESIGN.md §10: a second-order rollout with exact
    /// Hessians `∂²u/∂p²`) against the limits, as the examples' summaries write it
    /// (`"second_order"`), as a dict.
    #[getter]
    fn second_order(&self, py: Python<'_>) -> PyResult<Option<Py<PyAny>>> {
        self.second_order
            .as_ref()
            .map(|b| json_to_py(py, &b.to_json()))
            .transpose()
    }
    /// The report as the Rust examples' summary writes it (`"montecarlo"`), as a dict.
    fn to_dict(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        json_to_py(py, &self.report.to_json(self.seed, false))
    }
    /// The table the Rust examples print.
    fn table(&self) -> String {
        self.report.table("Monte Carlo", self.unit)
    }
    fn __repr__(&self) -> String {
        format!(
            "MonteCarloReport(draws={}, vertices={}, diverged={}, max_abs_u={:.4}, limit_violations={}, outside_2pct={:?})",
            self.report.draws,
            self.report.vertices,
            self.report.diverged,
            self.report.max_abs_u,
            self.report.limit_violations,
            self.outside()
        )
    }
}

/// The exact (Clopper–Pearson) two-sided interval `(low, high)` of `confidence` for a rate
/// of `k` events in `n` trials (`eval::stats::clopper_pearson` of the crate): with
/// `α = 1 − confidence`, the `α/2` and `1 − α/2` quantiles of Beta distributions; for `k = 0`,
/// `(0, 1 − (α/2)^(1/n))`.
#[pyfunction]
#[pyo3(signature = (k, n, confidence=0.95))]
fn clopper_pearson(k: u64, n: u64, confidence: f64) -> PyResult<(f64, f64)> {
    sensitivity_tubes::eval::stats::clopper_pearson(k, n, confidence).py()
}

/// The native core of `sensitivity_tubes`.
#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(clopper_pearson, m)?)?;
    m.add_class::<Arm>()?;
    m.add_class::<Problem>()?;
    m.add_class::<ArmProblem>()?;
    m.add_class::<MassProblem>()?;
    m.add_class::<Plan>()?;
    m.add_class::<MonteCarloReport>()?;
    Ok(())
}
