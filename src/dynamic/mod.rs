//! The front door: a planning problem whose sizes are known at run time only (a URDF, flags,
//! Python, a Ray task's data), planned, scored, validated and recorded with `&[f64]` and plain
//! results in and out.
//!
//! [`AnyProblem`] holds any typed [`Problem<Sys, NP>`](crate::Problem) whose closed loop is a
//! [`Robot`] (every shipped robot is; a system of your own is with one line), behind one
//! object-safe interface: the const generics stay inside the hot kernels, compiled once per
//! robot and width **in this crate**, and a program that plans through the door compiles
//! none of the planner itself. Its constructors:
//!
//! * [`AnyProblem::new`]: any typed problem, e.g. the paper's mass
//!   ([`paper_problem`](crate::paper::mass::paper_problem)), the UR arms
//!   ([`ur10e_problem`](crate::paper::ur::ur10e_problem)), the
//!   [`spring_chain::problem`](crate::robots::spring_chain::problem);
//! * [`AnyProblem::arm_point_to_point`]: the paper's point-to-point problem
//!   ([`crate::paper::arm`]) on an [`ArmLoop`] of any chain of up to
//!   [`MAX_DOF`](crate::rbd::MAX_DOF) joints with 1 to 16 uncertain parameters of any kind
//!   ([`Parameter`]), held at the smallest sensitivity width of [`PARAMETER_CAPACITIES`] that
//!   holds them.
//!
//! The door mirrors the typed API one to one, so that what a reader learns on one holds on
//! the other:
//!
//! | typed (`Problem<Sys, NP>`) | door |
//! |---|---|
//! | [`Problem::evaluate`](crate::Problem::evaluate) → [`Evaluation<NP>`] | [`AnyProblem::evaluate`] → [`AnyEvaluation`] |
//! | [`Planner::new`], [`Planner::with_warmup`] | [`AnyProblem::planner`], [`AnyProblem::planner_with_warmup`] → [`AnyPlanner`] |
//! | [`Scorer::new`] | [`AnyProblem::scorer`] → [`AnyScorer`] |
//! | [`certify`](crate::eval::certify::certify) | [`AnyProblem::certify`] |
//! | [`montecarlo::validate`] | [`AnyProblem::validate`] |
//! | [`rollout_second_order`] | [`AnyProblem::second_order`] |
//! | [`sample_evaluation`](crate::record::export::sample_evaluation) | [`AnyProblem::sample`] |
//! | [`record_plan`](crate::record::record_plan), [`record_montecarlo`](crate::record::record_montecarlo) | [`AnyProblem::record_plan`] (with [`Robot::draw`]), [`AnyProblem::record_montecarlo`] |
//!
//! ```no_run
//! use sensitivity_tubes::dynamic::AnyProblem;
//! use sensitivity_tubes::planner::{NoObserver, PlannerConfig};
//! use sensitivity_tubes::paper::arm::PointToPoint;
//! use sensitivity_tubes::rbd::urdf;
//! use sensitivity_tubes::robots::serial_arm::Parameter;
//! use sensitivity_tubes::{Integrator, TubeShape};
//!
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let model = urdf::load_chain("data/ur10e.urdf", None, None)?;
//! // the six link masses ±20 % and nothing else: width 6
//! let uncertain: Vec<_> = (0..model.dof())
//!     .map(|i| (Parameter::LinkMass(i), 0.2 * model.bodies()[i].mass))
//!     .collect();
//! let q0 = [0.0, -1.885, 1.885, -1.571, -1.571, 0.0];
//! let mut qf = q0;
//! qf[0] += 1.571;
//! let motion = PointToPoint { q0: q0.to_vec(), qf: qf.to_vec(), tf: 1.0, ts: 0.005,
//!                             integrator: Integrator::Euler };
//! let pb = AnyProblem::arm_point_to_point(model, None, &uncertain, &motion, Some(&[48.0; 6]))?;
//! let plan = pb.planner(PlannerConfig::default())?.optimise(&mut NoObserver)?;
//! let ev = pb.evaluate(&plan.reference, &[TubeShape::Hyperbox])?;
//! println!("cost {}, box margin {:?} Nm", ev.cost(), ev.margin_of(TubeShape::Hyperbox));
//!
//! // the paper's mass, through the same door
//! use sensitivity_tubes::paper::mass;
//! let pb = AnyProblem::new(mass::paper_problem(Integrator::Euler, 9)?);
//! let plan = pb.planner(PlannerConfig::default())?.optimise(&mut NoObserver)?;
//! # Ok(()) }
//! ```
//!
//! [`Planner::new`]: crate::planner::Planner::new
//! [`Planner::with_warmup`]: crate::planner::Planner::with_warmup
//! [`Scorer::new`]: crate::scoring::Scorer::new
//! [`rollout_second_order`]: crate::closed_loop::second_order::rollout_second_order
//! [`Uncertainty::boxed_padded`]: crate::tube::Uncertainty::boxed_padded

pub mod arm;

use std::any::Any;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use crate::closed_loop::second_order::{InputBound, rollout_second_order};
use crate::closed_loop::{ClosedLoop, Dims, Grid, Trajectory};
use crate::error::{Error, Result};
use crate::eval::certify::{Certification, CertifyConfig};
use crate::eval::montecarlo::{self, MonteCarlo, Report};
use crate::paper::arm::{PointToPoint, point_to_point};
use crate::planner::{Observer, PlanResult, Planner, PlannerConfig};
use crate::problem::{Evaluation, Problem};
use crate::rbd::Model;
use crate::record::Recorder;
use crate::record::export::{ExportLabels, PlanSamples};
use crate::reference::{CurveFamily, Reference, SplineReference};
use crate::robots::serial_arm::{self, ArmLoop, ArmView, PARAMETER_CAPACITIES, Parameter, Payload};
use crate::robots::{PointMass, Quadrotor, SpringChain, UrArm, quadrotor, ur};
use crate::scoring::{Path, Score, Scorer};
use crate::task::{InputLimits, StateLimits, TaskTerm, TubePeak};
use crate::tube::{TubeShape, Uncertainty};

/// A closed loop that can go through the front door: a [`ClosedLoop`] that is plain data
/// (`Clone + Send + Sync + 'static`), with two optional hooks. The shipped robots implement it
/// (below); a system of your own does with `impl Robot<NP> for MySystem {}`.
pub trait Robot<const NP: usize>: ClosedLoop<NP> + Clone + Send + Sync + 'static {
    /// How many of the `NP` sensitivity columns are real uncertain parameters (default: all);
    /// the rest are zero padding ([`ArmLoop`]'s run-time count inside a compiled width).
    fn parameters(&self) -> usize {
        NP
    }
    /// The arm inside, for a serial arm's closed loop (default: none).
    fn arm(&self) -> Option<ArmView<'_>> {
        None
    }
    /// Draw the robot along an evaluated plan (after [`record_plan`](crate::record::record_plan)'s
    /// plots): for instance the 3D path of a point with its tube (`/scene`,
    /// [`Recorder::scene`]) and the links ([`Recorder::arm`]). Default: nothing.
    fn draw(
        &self,
        _rec: &mut Recorder,
        _trajectory: &Trajectory<NP>,
        _uncertainty: &Uncertainty<NP>,
    ) -> Result<()> {
        Ok(())
    }
}

/// The paper's mass: the position `z` with its hyperbox tube.
impl Robot<2> for PointMass {
    fn draw(&self, rec: &mut Recorder, tr: &Trajectory<2>, unc: &Uncertainty<2>) -> Result<()> {
        let (path, half) = crate::paper::mass::position_tube(tr, unc);
        rec.scene(&tr.t, &path, &half)
    }
}

/// The quadrotor: the path with its position tube and the vehicle (body and four rotors) at
/// its attitude along the path.
impl Robot<{ quadrotor::NP }> for Quadrotor {
    fn draw(
        &self,
        rec: &mut Recorder,
        tr: &Trajectory<{ quadrotor::NP }>,
        unc: &Uncertainty<{ quadrotor::NP }>,
    ) -> Result<()> {
        let (path, half) =
            crate::task::position_tube(tr, unc, quadrotor::POSITION, TubeShape::Hyperbox, 0);
        rec.scene(&tr.t, &path, &half)?;
        let poses: Vec<_> = (0..tr.len())
            .map(|i| {
                let x = tr.x_at(i);
                (
                    glam::DVec3::new(x[0], x[1], x[2]),
                    glam::DQuat::from_xyzw(x[7], x[8], x[9], x[6]),
                )
            })
            .collect();
        rec.vehicle(&tr.t, &poses, self.nominal.arm_length)
    }
}

/// The spring chain draws nothing in 3D (its plots are [`record_plan`](crate::record::record_plan)'s).
impl<const NP: usize> Robot<NP> for SpringChain<NP> {}

/// The UR arm: the flange's path with its hyperbox tube and the DH links.
impl Robot<6> for UrArm {
    fn draw(&self, rec: &mut Recorder, tr: &Trajectory<6>, unc: &Uncertainty<6>) -> Result<()> {
        let (path, half) = ur::flange_tube(self, tr, unc);
        rec.scene(&tr.t, &path, &half)?;
        let links: Vec<_> = (0..tr.len())
            .map(|i| ur::link_poses(self, &std::array::from_fn(|j| tr.x_at(i)[j])))
            .collect();
        rec.arm(&tr.t, &links, 0.05)
    }
}

/// Any serial arm: the tip's path with its hyperbox tube and the links; its real parameter
/// count is [`ArmLoop::uncertain`]'s.
impl<const NP: usize> Robot<NP> for ArmLoop<NP> {
    fn parameters(&self) -> usize {
        self.uncertain().len()
    }
    fn arm(&self) -> Option<ArmView<'_>> {
        Some(self.view())
    }
    fn draw(&self, rec: &mut Recorder, tr: &Trajectory<NP>, unc: &Uncertainty<NP>) -> Result<()> {
        let model = self.model();
        let (path, half) = serial_arm::tip_tube(model, tr, unc);
        rec.scene(&tr.t, &path, &half)?;
        let n = model.dof();
        let links: Vec<_> = (0..tr.len())
            .map(|i| serial_arm::link_poses(model, &tr.x_at(i)[..n]))
            .collect();
        rec.arm(&tr.t, &links, 0.05)
    }
}

/// The object-safe face of a [`Problem<Sys, NP>`] (what [`AnyProblem`] holds).
trait Erased: Send + Sync {
    fn as_any(&self) -> &dyn Any;
    fn width(&self) -> usize;
    fn parameters(&self) -> usize;
    fn arm(&self) -> Option<ArmView<'_>>;
    fn dims(&self) -> Dims;
    fn nominal(&self) -> &[f64];
    fn half_widths(&self) -> &[f64];
    fn grid(&self) -> &Grid;
    fn family(&self) -> &CurveFamily;
    fn input_limits(&self) -> Option<&[f64]>;
    fn tube_skip(&self) -> usize;
    fn with_input_limits(&self, term: InputLimits) -> Result<AnyProblem>;
    fn with_state_limits(&self, term: StateLimits) -> Result<AnyProblem>;
    fn with_input_back_off(&self, back_off: &[f64]) -> Result<AnyProblem>;
    fn minimising_tube_peak(&self) -> Result<AnyProblem>;
    fn coarsened(&self, factor: usize) -> Result<AnyProblem>;
    fn evaluate(&self, reference: &dyn Reference, shapes: &[TubeShape]) -> Result<AnyEvaluation>;
    fn planner(&self, cfg: PlannerConfig) -> Result<AnyPlanner<'_>>;
    fn planner_with_warmup<'p>(
        &'p self,
        warmup: &'p dyn Erased,
        iterations: usize,
        cfg: PlannerConfig,
    ) -> Result<AnyPlanner<'p>>;
    fn scorer(&self, path: Path) -> Result<AnyScorer<'_>>;
    fn certify(
        &self,
        plan: &PlanResult,
        limits: &[f64],
        shape: TubeShape,
        cfg: &CertifyConfig,
    ) -> Result<(PlanResult, Certification)>;
    fn second_order(&self, reference: &dyn Reference, limits: &[f64]) -> Result<SecondOrder>;
    fn validate(&self, run: &Run<'_>, limits: &[f64], cfg: &MonteCarlo) -> Result<Report>;
    fn sample(
        &self,
        run: &Run<'_>,
        shape: TubeShape,
        period: Option<f64>,
        labels: ExportLabels,
    ) -> Result<PlanSamples>;
    fn record_plan(&self, rec: &mut Recorder, evaluation: &AnyEvaluation, k: f64) -> Result<()>;
}

/// A reference with its evaluation, as the methods that need both take them.
struct Run<'a> {
    reference: &'a dyn Reference,
    evaluation: &'a AnyEvaluation,
}

fn mismatch(expected: usize, got: usize) -> Error {
    Error::DimensionMismatch {
        what: "sensitivity width (an evaluation or warm-up of another problem)",
        expected,
        got,
    }
}

impl<Sys: Robot<NP>, const NP: usize> Problem<Sys, NP> {
    /// This problem's own evaluation inside `e` (an evaluation of another width is an error).
    fn own<'e>(&self, e: &'e AnyEvaluation) -> Result<&'e Evaluation<NP>> {
        e.0.as_any()
            .downcast_ref::<Evaluation<NP>>()
            .ok_or_else(|| mismatch(NP, e.width()))
    }
}

impl<Sys: Robot<NP>, const NP: usize> Erased for Problem<Sys, NP> {
    fn as_any(&self) -> &dyn Any {
        self
    }
    fn width(&self) -> usize {
        NP
    }
    fn parameters(&self) -> usize {
        self.system().parameters()
    }
    fn arm(&self) -> Option<ArmView<'_>> {
        self.system().arm()
    }
    fn dims(&self) -> Dims {
        self.system().dims()
    }
    fn nominal(&self) -> &[f64] {
        &self.uncertainty().nominal()[..self.parameters()]
    }
    fn half_widths(&self) -> &[f64] {
        &self.uncertainty().half_width()[..self.parameters()]
    }
    fn grid(&self) -> &Grid {
        Problem::grid(self)
    }
    fn family(&self) -> &CurveFamily {
        Problem::family(self)
    }
    fn input_limits(&self) -> Option<&[f64]> {
        self.symmetric_input_limits()
    }
    fn tube_skip(&self) -> usize {
        Problem::tube_skip(self)
    }
    fn with_input_limits(&self, term: InputLimits) -> Result<AnyProblem> {
        Ok(AnyProblem::new(self.to_builder().set(term).build()?))
    }
    fn with_state_limits(&self, term: StateLimits) -> Result<AnyProblem> {
        Ok(AnyProblem::new(self.to_builder().term(term).build()?))
    }
    fn with_input_back_off(&self, back_off: &[f64]) -> Result<AnyProblem> {
        Ok(AnyProblem::new(Problem::with_input_back_off(
            self, back_off,
        )?))
    }
    fn minimising_tube_peak(&self) -> Result<AnyProblem> {
        Ok(AnyProblem::new(
            self.to_builder()
                .retain(|t| !matches!(t, TaskTerm::Kernel(_) | TaskTerm::InputLimits(_)))
                .term(TubePeak)
                .build()?,
        ))
    }
    fn coarsened(&self, factor: usize) -> Result<AnyProblem> {
        Ok(AnyProblem::new(Problem::coarsened(self, factor)?))
    }
    fn evaluate(&self, reference: &dyn Reference, shapes: &[TubeShape]) -> Result<AnyEvaluation> {
        Ok(AnyEvaluation(Box::new(Problem::evaluate(
            self, reference, shapes,
        )?)))
    }
    fn planner(&self, cfg: PlannerConfig) -> Result<AnyPlanner<'_>> {
        Ok(AnyPlanner(Box::new(Planner::new(self, cfg)?)))
    }
    fn planner_with_warmup<'p>(
        &'p self,
        warmup: &'p dyn Erased,
        iterations: usize,
        cfg: PlannerConfig,
    ) -> Result<AnyPlanner<'p>> {
        let coarse = warmup
            .as_any()
            .downcast_ref::<Problem<Sys, NP>>()
            .ok_or_else(|| mismatch(NP, warmup.width()))?;
        Ok(AnyPlanner(Box::new(Planner::with_warmup(
            self, coarse, iterations, cfg,
        )?)))
    }
    fn scorer(&self, path: Path) -> Result<AnyScorer<'_>> {
        Ok(AnyScorer(Box::new(Scorer::new(self, path)?)))
    }
    fn certify(
        &self,
        plan: &PlanResult,
        limits: &[f64],
        shape: TubeShape,
        cfg: &CertifyConfig,
    ) -> Result<(PlanResult, Certification)> {
        crate::eval::certify::certify(self, plan, limits, shape, cfg)
    }
    fn second_order(&self, reference: &dyn Reference, limits: &[f64]) -> Result<SecondOrder> {
        let so = rollout_second_order(self.system(), reference, Problem::grid(self))?;
        Ok(SecondOrder {
            bound: so.input_bound(self.uncertainty(), limits)?,
            quadratic: so.input_quadratic(self.uncertainty()),
        })
    }
    fn validate(&self, run: &Run<'_>, limits: &[f64], cfg: &MonteCarlo) -> Result<Report> {
        let e = self.own(run.evaluation)?;
        montecarlo::validate(
            self.system(),
            run.reference,
            Problem::grid(self),
            &e.trajectory,
            self.uncertainty(),
            limits,
            cfg,
        )
    }
    fn sample(
        &self,
        run: &Run<'_>,
        shape: TubeShape,
        period: Option<f64>,
        labels: ExportLabels,
    ) -> Result<PlanSamples> {
        let e = self.own(run.evaluation)?;
        crate::record::export::sample_evaluation(self, run.reference, e, shape, period, labels)
    }
    fn record_plan(&self, rec: &mut Recorder, evaluation: &AnyEvaluation, k: f64) -> Result<()> {
        let tr = &self.own(evaluation)?.trajectory;
        crate::record::record_plan(rec, self, tr, k)?;
        self.system().draw(rec, tr, self.uncertainty())
    }
}

/// A planning problem whose sizes are known at run time only: the front door (see the
/// [module documentation](self)). Cheap to clone (shared).
#[derive(Clone)]
pub struct AnyProblem(Arc<dyn Erased>);

impl std::fmt::Debug for AnyProblem {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("AnyProblem")
            .field("width", &self.width())
            .field("dims", &self.dims())
            .field("nominal", &self.nominal())
            .field("half_widths", &self.half_widths())
            .finish_non_exhaustive()
    }
}

/// How one reference fares on an [`AnyProblem`]: an [`Evaluation`] at the problem's width.
pub struct AnyEvaluation(Box<dyn ErasedEvaluation>);

/// The sampling planner on an [`AnyProblem`] ([`Planner`] at the problem's width).
pub struct AnyPlanner<'p>(Box<dyn ErasedPlanner + 'p>);

/// The bulk scorer of an [`AnyProblem`] ([`Scorer`] at the problem's width).
pub struct AnyScorer<'p>(Box<dyn ErasedScorer + 'p>);

/// The second-order view of a plan ([`AnyProblem::second_order`]).
#[derive(Clone, Debug, PartialEq)]
pub struct SecondOrder {
    /// The first- and second-order input bounds against the limits
    /// ([`SecondOrderTrajectory::input_bound`](crate::closed_loop::second_order::SecondOrderTrajectory::input_bound)).
    pub bound: InputBound,
    /// The quadratic terms of the inputs along the plan, `N × n_u`
    /// ([`SecondOrderTrajectory::input_quadratic`](crate::closed_loop::second_order::SecondOrderTrajectory::input_quadratic)),
    /// for [`MonteCarlo::second_order`].
    pub quadratic: Vec<f64>,
}

impl AnyProblem {
    /// Any typed problem through the door: a shipped robot's (the paper's mass
    /// [`paper_problem`](crate::paper::mass::paper_problem), the UR arms'
    /// [`ur10e_problem`](crate::paper::ur::ur10e_problem), a
    /// [`spring_chain::problem`](crate::robots::spring_chain::problem)) or one on a system of
    /// your own that implements [`Robot`].
    pub fn new<Sys: Robot<NP>, const NP: usize>(problem: Problem<Sys, NP>) -> Self {
        Self(Arc::new(problem))
    }

    /// The paper's point-to-point problem on any serial arm, with the number of joints and
    /// of uncertain parameters known at run time ([`point_to_point`]: degree-8 references from
    /// rest at `motion.q0` to rest at `motion.qf`, objective `‖Π(t_f) W Π(t_f)ᵀ‖₂`, eq. 46,
    /// torque limits `limits` per joint, or none) on the [`ArmLoop`] of `model` with
    /// `payload` and the uncertain parameters `uncertain`, each with its half-width (1 to 16,
    /// in any combination; the box of eq. 2), starting at rest at `motion.q0`. Inside it is a
    /// `Problem<ArmLoop<NP>, NP>` at the smallest width `NP` of [`PARAMETER_CAPACITIES`] that
    /// holds the parameters, padded with zero columns (bit for bit the plan of the exact
    /// width; [`Uncertainty::boxed_padded`]).
    ///
    /// Errors: no uncertain parameter ([`Error::Zero`]), more than 16 ([`Error::OutOfRange`]),
    /// those of [`ArmLoop::new`], [`ArmLoop::uncertainty`] and [`ArmLoop::check_uncertainty`]
    /// (a vertex of the box that is not a physical arm), and those of [`point_to_point`].
    pub fn arm_point_to_point(
        model: Model,
        payload: Option<Payload>,
        uncertain: &[(Parameter, f64)],
        motion: &PointToPoint,
        limits: Option<&[f64]>,
    ) -> Result<Self> {
        fn at<const NP: usize>(
            model: Model,
            payload: Option<Payload>,
            uncertain: &[(Parameter, f64)],
            motion: &PointToPoint,
            limits: Option<&[f64]>,
        ) -> Result<AnyProblem> {
            let (s, u) = serial_arm::padded::<NP>(model, payload, uncertain, &motion.q0)?;
            Ok(AnyProblem::new(point_to_point(s, u, motion, limits)?))
        }
        const _: () = assert!(matches!(PARAMETER_CAPACITIES, [4, 6, 8, 16]));
        match uncertain.len() {
            0 => Err(Error::Zero {
                what: "uncertain parameters",
            }),
            1..=4 => at::<4>(model, payload, uncertain, motion, limits),
            5..=6 => at::<6>(model, payload, uncertain, motion, limits),
            7..=8 => at::<8>(model, payload, uncertain, motion, limits),
            9..=16 => at::<16>(model, payload, uncertain, motion, limits),
            n => Err(Error::OutOfRange {
                what: "number of uncertain parameters (at most 16)",
                value: n as f64,
            }),
        }
    }

    /// The typed problem inside, when it is a `Problem<Sys, NP>`.
    pub fn downcast<Sys: Robot<NP>, const NP: usize>(&self) -> Option<&Problem<Sys, NP>> {
        self.0.as_any().downcast_ref()
    }

    /// The same problem with the symmetric input limits `limits` (`|u_j| + α_j ≤ u_max,j`,
    /// eq. 11), replacing any it had.
    ///
    /// Errors: [`InputLimits::symmetric`]'s and a number of limits that is not `n_u`
    /// ([`Error::DimensionMismatch`]).
    pub fn with_input_limits(&self, limits: &[f64]) -> Result<Self> {
        self.0
            .with_input_limits(InputLimits::symmetric(limits.to_vec())?)
    }

    /// The same problem with the state tubes kept within bounds (robust state constraints,
    /// [`StateLimits`]): `lower ≤ x ± β ≤ upper` (for an arm `x = (q, q̇)`, its joint limits).
    ///
    /// Errors: [`StateLimits::new`]'s, and sizes that are not `n_x`.
    pub fn with_state_limits(&self, lower: Vec<f64>, upper: Vec<f64>) -> Result<Self> {
        self.0.with_state_limits(StateLimits::new(lower, upper)?)
    }

    /// The same problem planning against input limits moved inwards by `back_off`
    /// ([`Problem::with_input_back_off`]).
    pub fn with_input_back_off(&self, back_off: &[f64]) -> Result<Self> {
        self.0.with_input_back_off(back_off)
    }

    /// The actuator-sizing variant: the objective is the worst-case input bound
    /// `max_{t,j} (|u_j| + α_j)` ([`TubePeak`]), without the kernel norm and the input limits.
    pub fn minimising_tube_peak(&self) -> Result<Self> {
        self.0.minimising_tube_peak()
    }

    /// The same problem on a time grid `factor` times coarser ([`Problem::coarsened`]), for a
    /// warm-up.
    pub fn coarsened(&self, factor: usize) -> Result<Self> {
        self.0.coarsened(factor)
    }

    /// The sensitivity width `NP` the problem is compiled at (at least [`parameters`](Self::parameters)).
    pub fn width(&self) -> usize {
        self.0.width()
    }
    /// The number of uncertain parameters `n_p`.
    pub fn parameters(&self) -> usize {
        self.0.parameters()
    }
    /// Sizes of `x`, `ξ`, `u` and `y_d`.
    pub fn dims(&self) -> Dims {
        self.0.dims()
    }
    /// The arm of a serial arm's problem: its model, payload and uncertain parameters.
    ///
    /// Errors: [`Error::Unsupported`] for a problem on another robot.
    pub fn arm(&self) -> Result<ArmView<'_>> {
        self.0.arm().ok_or(Error::Unsupported {
            what: "an arm's model on a problem that is not a serial arm's",
        })
    }
    /// The nominal parameters `p_n` (without the padding).
    pub fn nominal(&self) -> Vec<f64> {
        self.0.nominal().to_vec()
    }
    /// Their half-widths `Δp` (without the padding).
    pub fn half_widths(&self) -> Vec<f64> {
        self.0.half_widths().to_vec()
    }
    /// The time grid.
    pub fn grid(&self) -> &Grid {
        self.0.grid()
    }
    /// The family of references (the planner's free coordinates).
    pub fn family(&self) -> &CurveFamily {
        self.0.family()
    }
    /// The symmetric input limits `u_max` of the task, if it has such limits.
    pub fn input_limits(&self) -> Option<&[f64]> {
        self.0.input_limits()
    }
    /// The first samples whose tubes are not tested ([`Problem::tube_skip`]), for
    /// [`MonteCarlo::tube_skip`].
    pub fn tube_skip(&self) -> usize {
        self.0.tube_skip()
    }
    /// The minimum-norm reference of the family, the planner's first mean.
    pub fn min_norm_guess(&self) -> Result<SplineReference> {
        let f = self.family();
        f.curve(&f.min_norm_guess()?)
    }

    /// The nominal rollout of `reference` with its sensitivity and tubes under `shapes`
    /// ([`Problem::evaluate`]).
    pub fn evaluate(
        &self,
        reference: &dyn Reference,
        shapes: &[TubeShape],
    ) -> Result<AnyEvaluation> {
        self.0.evaluate(reference, shapes)
    }

    /// A stored reference (read back from a summary's `control_points` and `knots`, say) as
    /// a plan of this problem: its free coordinates in the problem's family, its score under
    /// `shape` on the generic path with the planner's default penalty, no iterations, stop
    /// [`StopReason::Given`](crate::planner::StopReason::Given). Validate, certify, sample or
    /// record it as a planned one.
    ///
    /// Errors: [`Error::Unsupported`] when the reference has another basis or duration than
    /// the family or does not meet its boundary conditions (bit for bit),
    /// [`Error::DimensionMismatch`] when it has other outputs.
    pub fn plan_of(&self, reference: SplineReference, shape: TubeShape) -> Result<PlanResult> {
        let family = self.family();
        if reference.basis().knots() != family.basis().knots() || reference.tf() != family.tf() {
            return Err(Error::Unsupported {
                what: "a stored reference of another basis or duration than the problem's",
            });
        }
        let free = family.free_of(&reference)?;
        if family.curve(&free)?.control_points() != reference.control_points() {
            return Err(Error::Unsupported {
                what: "a stored reference that does not start and end as the problem's motion",
            });
        }
        let mut score = [Score {
            objective: f64::NAN,
            violation: f64::NAN,
            cost: f64::NAN,
        }];
        self.scorer(Path::Generic)?.score_batch(
            shape,
            PlannerConfig::default().penalty,
            &free,
            &mut score,
        )?;
        Ok(PlanResult {
            free,
            reference,
            feasible: score[0].feasible(),
            score: score[0],
            iterations: 0,
            rollouts: 1,
            wall: std::time::Duration::ZERO,
            stop: crate::planner::StopReason::Given,
            restarts: 0,
            path: Path::Generic,
            fallback: None,
            history: Vec::new(),
        })
    }

    /// The planner on this problem ([`Planner::new`]).
    pub fn planner(&self, cfg: PlannerConfig) -> Result<AnyPlanner<'_>> {
        self.0.planner(cfg)
    }

    /// The planner with a warm-up of `iterations` on `warmup`, usually
    /// [`coarsened`](Self::coarsened) ([`Planner::with_warmup`]).
    ///
    /// Errors: as [`Planner::with_warmup`], and [`Error::DimensionMismatch`] when `warmup` is a
    /// problem of another system or width.
    pub fn planner_with_warmup<'p>(
        &'p self,
        warmup: &'p AnyProblem,
        iterations: usize,
        cfg: PlannerConfig,
    ) -> Result<AnyPlanner<'p>> {
        self.0.planner_with_warmup(&*warmup.0, iterations, cfg)
    }

    /// The bulk scorer on `path` ([`Scorer::new`]).
    pub fn scorer(&self, path: Path) -> Result<AnyScorer<'_>> {
        self.0.scorer(path)
    }

    /// Certify `plan` ([`certify`](crate::eval::certify::certify)): simulate the true closed
    /// loop at the box's vertices and draws, tighten the limits where they are exceeded and
    /// re-plan.
    pub fn certify(
        &self,
        plan: &PlanResult,
        limits: &[f64],
        shape: TubeShape,
        cfg: &CertifyConfig,
    ) -> Result<(PlanResult, Certification)> {
        self.0.certify(plan, limits, shape, cfg)
    }

    /// The plan's second-order rollout (exact Hessians `∂²u/∂p²`, [`rollout_second_order`]):
    /// its input bound against `limits` and the quadratic terms for the Monte Carlo.
    pub fn second_order(&self, reference: &dyn Reference, limits: &[f64]) -> Result<SecondOrder> {
        self.0.second_order(reference, limits)
    }

    /// Monte Carlo validation of the tubes of `evaluation` (the evaluation of `reference` on
    /// this problem) against `limits` ([`montecarlo::validate`]).
    pub fn validate(
        &self,
        reference: &dyn Reference,
        evaluation: &AnyEvaluation,
        limits: &[f64],
        cfg: &MonteCarlo,
    ) -> Result<Report> {
        let run = Run {
            reference,
            evaluation,
        };
        self.0.validate(&run, limits, cfg)
    }

    /// The plan as the controller executes it, every `period` (default: the control step), with
    /// its `shape` tube ([`sample_evaluation`](crate::record::export::sample_evaluation)).
    pub fn sample(
        &self,
        reference: &dyn Reference,
        evaluation: &AnyEvaluation,
        shape: TubeShape,
        period: Option<f64>,
        labels: ExportLabels,
    ) -> Result<PlanSamples> {
        let run = Run {
            reference,
            evaluation,
        };
        self.0.sample(&run, shape, period, labels)
    }

    /// Record the evaluated plan ([`record_plan`](crate::record::record_plan), superquadric
    /// order `k`) and the robot along it ([`Robot::draw`]).
    pub fn record_plan(
        &self,
        rec: &mut Recorder,
        evaluation: &AnyEvaluation,
        k: f64,
    ) -> Result<()> {
        self.0.record_plan(rec, evaluation, k)
    }

    /// Record the kept draws of a Monte Carlo `report` of `evaluation`
    /// ([`record_montecarlo`](crate::record::record_montecarlo)).
    pub fn record_montecarlo(
        &self,
        rec: &mut Recorder,
        evaluation: &AnyEvaluation,
        report: &Report,
    ) -> Result<()> {
        evaluation.0.record_montecarlo(rec, report)
    }
}

/// The object-safe face of an [`Evaluation<NP>`].
trait ErasedEvaluation: Send + Sync {
    fn as_any(&self) -> &dyn Any;
    fn width(&self) -> usize;
    fn evaluation_dims(&self) -> Dims;
    fn cost(&self) -> f64;
    fn violation(&self) -> f64;
    fn margin_of(&self, shape: TubeShape) -> Option<f64>;
    fn max_abs_u_plus_radius(&self, shape: TubeShape) -> f64;
    fn max_abs_u(&self) -> f64;
    fn t(&self) -> &[f64];
    fn x(&self) -> &[f64];
    fn u(&self) -> &[f64];
    fn record_montecarlo(&self, rec: &mut Recorder, report: &Report) -> Result<()>;
}

impl<const NP: usize> ErasedEvaluation for Evaluation<NP> {
    fn as_any(&self) -> &dyn Any {
        self
    }
    fn width(&self) -> usize {
        NP
    }
    fn evaluation_dims(&self) -> Dims {
        self.trajectory.dims
    }
    fn cost(&self) -> f64 {
        self.cost
    }
    fn violation(&self) -> f64 {
        self.violation
    }
    fn margin_of(&self, shape: TubeShape) -> Option<f64> {
        Evaluation::margin_of(self, shape)
    }
    fn max_abs_u_plus_radius(&self, shape: TubeShape) -> f64 {
        Evaluation::max_abs_u_plus_radius(self, shape)
    }
    fn max_abs_u(&self) -> f64 {
        self.max_abs_u
    }
    fn t(&self) -> &[f64] {
        &self.trajectory.t
    }
    fn x(&self) -> &[f64] {
        &self.trajectory.x
    }
    fn u(&self) -> &[f64] {
        &self.trajectory.u
    }
    fn record_montecarlo(&self, rec: &mut Recorder, report: &Report) -> Result<()> {
        crate::record::record_montecarlo(rec, &self.trajectory, report)
    }
}

impl std::fmt::Debug for AnyEvaluation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("AnyEvaluation")
            .field("width", &self.width())
            .field("cost", &self.cost())
            .field("violation", &self.violation())
            .finish_non_exhaustive()
    }
}

impl AnyEvaluation {
    /// The sensitivity width of the problem that made it.
    pub fn width(&self) -> usize {
        self.0.width()
    }
    /// Sizes of the rollout.
    pub fn dims(&self) -> Dims {
        self.0.evaluation_dims()
    }
    /// The typed evaluation inside, when it is an `Evaluation<NP>`.
    pub fn downcast<const NP: usize>(&self) -> Option<&Evaluation<NP>> {
        self.0.as_any().downcast_ref()
    }
    /// The objective (the `cost` of [`Evaluation`]).
    pub fn cost(&self) -> f64 {
        self.0.cost()
    }
    /// The task's violation under the first shape (0: feasible).
    pub fn violation(&self) -> f64 {
        self.0.violation()
    }
    /// Input-tube margin to the limits under `shape` ([`Evaluation::margin_of`]).
    pub fn margin_of(&self, shape: TubeShape) -> Option<f64> {
        self.0.margin_of(shape)
    }
    /// `max_{t,j} (|u_j| + α_j)` under `shape` ([`Evaluation::max_abs_u_plus_radius`]).
    pub fn max_abs_u_plus_radius(&self, shape: TubeShape) -> f64 {
        self.0.max_abs_u_plus_radius(shape)
    }
    /// Largest `|u_j|` of the nominal rollout.
    pub fn max_abs_u(&self) -> f64 {
        self.0.max_abs_u()
    }
    /// Sample times `t_i`.
    pub fn t(&self) -> &[f64] {
        self.0.t()
    }
    /// States `x_i`, `N × n_x`, row-major (for an arm `(q, q̇)`).
    pub fn x(&self) -> &[f64] {
        self.0.x()
    }
    /// Inputs `u_i`, `N × n_u`, row-major.
    pub fn u(&self) -> &[f64] {
        self.0.u()
    }
}

/// The object-safe face of a [`Planner`].
trait ErasedPlanner: Send {
    fn path(&self) -> Path;
    fn set_interrupt(&mut self, flag: Arc<AtomicBool>);
    fn optimise(&mut self, observer: &mut dyn Observer) -> Result<PlanResult>;
}

impl<Sys: ClosedLoop<NP>, const NP: usize> ErasedPlanner for Planner<'_, Sys, NP> {
    fn path(&self) -> Path {
        Planner::path(self)
    }
    fn set_interrupt(&mut self, flag: Arc<AtomicBool>) {
        Planner::set_interrupt(self, flag)
    }
    fn optimise(&mut self, observer: &mut dyn Observer) -> Result<PlanResult> {
        Planner::optimise(self, observer)
    }
}

impl AnyPlanner<'_> {
    /// The scoring path in use ([`Planner::path`]).
    pub fn path(&self) -> Path {
        self.0.path()
    }
    /// Stop at the next iteration once `flag` is set ([`Planner::set_interrupt`]).
    pub fn set_interrupt(&mut self, flag: Arc<AtomicBool>) {
        self.0.set_interrupt(flag)
    }
    /// Run to the end ([`Planner::optimise`]), telling `observer` after every iteration.
    pub fn optimise(&mut self, observer: &mut dyn Observer) -> Result<PlanResult> {
        self.0.optimise(observer)
    }
}

/// The object-safe face of a [`Scorer`].
trait ErasedScorer: Send + Sync {
    fn path(&self) -> Path;
    fn score_batch(
        &self,
        shape: TubeShape,
        penalty: f64,
        candidates: &[f64],
        scores: &mut [Score],
    ) -> Result<()>;
}

impl<Sys: ClosedLoop<NP>, const NP: usize> ErasedScorer for Scorer<'_, Sys, NP> {
    fn path(&self) -> Path {
        Scorer::path(self)
    }
    fn score_batch(
        &self,
        shape: TubeShape,
        penalty: f64,
        candidates: &[f64],
        scores: &mut [Score],
    ) -> Result<()> {
        Scorer::score_batch(self, shape, penalty, candidates, scores)
    }
}

impl AnyScorer<'_> {
    /// The path in use ([`Scorer::path`]).
    pub fn path(&self) -> Path {
        self.0.path()
    }
    /// Score `candidates` (`K × n_free`, row-major) into `scores` ([`Scorer::score_batch`]).
    pub fn score_batch(
        &self,
        shape: TubeShape,
        penalty: f64,
        candidates: &[f64],
        scores: &mut [Score],
    ) -> Result<()> {
        self.0.score_batch(shape, penalty, candidates, scores)
    }
}
