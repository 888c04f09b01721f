//! The front door for sizes known at run time only: a serial arm's planning problem whose
//! number of joints and of uncertain parameters come from data (a URDF, flags, Python), with
//! `&[f64]` and plain results in and out.
//!
//! [`ArmProblem`] is the paper's point-to-point problem ([`crate::paper::arm`]) on an
//! [`ArmLoop`] of any chain of up to [`MAX_DOF`](crate::rbd::MAX_DOF) joints with 1
//! to 16 uncertain parameters of any kind ([`Parameter`]). Inside, it is a
//! [`Problem<ArmLoop<NP>, NP>`](crate::Problem) at the smallest sensitivity width `NP` of
//! [`PARAMETER_CAPACITIES`] that holds the parameters, padded with zero columns (bit for bit
//! the plan of the exact width; see [`Uncertainty::boxed_padded`]). Every algorithm is the
//! const-generic one, compiled once per width **in this crate**: a program that plans
//! through this door compiles none of the planner itself (an example that named the widths
//! compiled the planner four times, minutes on two cores).
//!
//! The door mirrors the typed API one to one, so that what a reader learns on one holds on
//! the other:
//!
//! | typed (`Problem<Sys, NP>`) | door |
//! |---|---|
//! | [`point_to_point`] | [`ArmProblem::point_to_point`] |
//! | [`Problem::evaluate`](crate::Problem::evaluate) → [`Evaluation<NP>`] | [`ArmProblem::evaluate`] → [`ArmEvaluation`] |
//! | [`Planner::new`], [`Planner::with_warmup`] | [`ArmProblem::planner`], [`ArmProblem::planner_with_warmup`] → [`ArmPlanner`] |
//! | [`Scorer::new`] | [`ArmProblem::scorer`] → [`ArmScorer`] |
//! | [`certify`](crate::eval::certify::certify) | [`ArmProblem::certify`] |
//! | [`montecarlo::validate`] | [`ArmProblem::validate`] |
//! | [`rollout_second_order`] | [`ArmProblem::second_order`] |
//! | [`sample_evaluation`](crate::record::export::sample_evaluation) | [`ArmProblem::sample`] |
//! | [`record_plan`](crate::record::record_plan), [`record_montecarlo`](crate::record::record_montecarlo) | [`ArmProblem::record_plan`], [`ArmProblem::record_montecarlo`] |
//!
//! ```no_run
//! use sensitivity_tubes::dynamic::ArmProblem;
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
//! let pb = ArmProblem::point_to_point(model, None, &uncertain, &motion, Some(&[48.0; 6]))?;
//! let plan = pb.planner(PlannerConfig::default())?.optimise(&mut NoObserver)?;
//! let ev = pb.evaluate(&plan.reference, &[TubeShape::Hyperbox])?;
//! println!("cost {}, box margin {:?} Nm", ev.cost(), ev.margin_of(TubeShape::Hyperbox));
//! # Ok(()) }
//! ```
//!
//! [`Planner::new`]: crate::planner::Planner::new
//! [`Planner::with_warmup`]: crate::planner::Planner::with_warmup
//! [`Scorer::new`]: crate::scoring::Scorer::new
//! [`rollout_second_order`]: crate::closed_loop::second_order::rollout_second_order
//! [`Uncertainty::boxed_padded`]: crate::tube::Uncertainty::boxed_padded

use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use crate::closed_loop::Grid;
use crate::closed_loop::second_order::{InputBound, rollout_second_order};
use crate::error::{Error, Result};
use crate::eval::certify::{Certification, CertifyConfig};
use crate::eval::montecarlo::{self, MonteCarlo, Report};
use crate::paper::arm::{PointToPoint, point_to_point};
use crate::planner::{Observer, PlanResult, Planner, PlannerConfig};
use crate::problem::{Evaluation, Problem};
use crate::rbd::{self, Model};
use crate::record::Recorder;
use crate::record::export::{ExportLabels, PlanSamples};
use crate::reference::{CurveFamily, Reference};
use crate::robots::serial_arm::{ArmLoop, PARAMETER_CAPACITIES, Parameter, Payload};
use crate::scoring::{Path, Score, Scorer};
use crate::task::{InputLimits, StateLimits, TaskTerm, TubePeak};
use crate::tube::TubeShape;

/// One value per sensitivity width of [`PARAMETER_CAPACITIES`].
#[derive(Clone, Debug)]
enum Widths<A, B, C, D> {
    W4(A),
    W6(B),
    W8(C),
    W16(D),
}

/// `match` on a [`Widths`], the same body for every width (each arm type-checked at its own
/// width).
macro_rules! each {
    ($e:expr, $v:ident => $body:expr) => {
        match $e {
            Widths::W4($v) => $body,
            Widths::W6($v) => $body,
            Widths::W8($v) => $body,
            Widths::W16($v) => $body,
        }
    };
}

/// [`each!`] that wraps the body's value in the same width.
macro_rules! map {
    ($e:expr, $v:ident => $body:expr) => {
        match $e {
            Widths::W4($v) => Widths::W4($body),
            Widths::W6($v) => Widths::W6($body),
            Widths::W8($v) => Widths::W8($body),
            Widths::W16($v) => Widths::W16($body),
        }
    };
}

/// Two [`Widths`] that must be of the same width (a problem and its evaluation); another
/// pairing is [`mismatch`].
macro_rules! pair {
    ($a:expr, $b:expr, ($x:ident, $y:ident) => $body:expr) => {
        match ($a, $b) {
            (Widths::W4($x), Widths::W4($y)) => $body,
            (Widths::W6($x), Widths::W6($y)) => $body,
            (Widths::W8($x), Widths::W8($y)) => $body,
            (Widths::W16($x), Widths::W16($y)) => $body,
            (a, b) => Err(mismatch(a.width(), b.width())),
        }
    };
}

impl<A, B, C, D> Widths<A, B, C, D> {
    fn width(&self) -> usize {
        match self {
            Widths::W4(_) => 4,
            Widths::W6(_) => 6,
            Widths::W8(_) => 8,
            Widths::W16(_) => 16,
        }
    }
}

const _: () = assert!(matches!(PARAMETER_CAPACITIES, [4, 6, 8, 16]));

fn mismatch(expected: usize, got: usize) -> Error {
    Error::DimensionMismatch {
        what: "sensitivity width (an evaluation of another problem)",
        expected,
        got,
    }
}

type ProblemAt<const NP: usize> = Problem<ArmLoop<NP>, NP>;

/// A serial arm's planning problem with run-time sizes (see the [module documentation](self)).
#[derive(Clone, Debug)]
pub struct ArmProblem(Widths<ProblemAt<4>, ProblemAt<6>, ProblemAt<8>, ProblemAt<16>>);

/// How one reference fares on an [`ArmProblem`]: an [`Evaluation`] at the problem's width.
#[derive(Clone, Debug)]
pub struct ArmEvaluation(Widths<Evaluation<4>, Evaluation<6>, Evaluation<8>, Evaluation<16>>);

/// The sampling planner on an [`ArmProblem`] ([`Planner`] at the problem's width).
pub struct ArmPlanner<'p>(
    Widths<
        Planner<'p, ArmLoop<4>, 4>,
        Planner<'p, ArmLoop<6>, 6>,
        Planner<'p, ArmLoop<8>, 8>,
        Planner<'p, ArmLoop<16>, 16>,
    >,
);

/// The bulk scorer of an [`ArmProblem`] ([`Scorer`] at the problem's width).
pub struct ArmScorer<'p>(
    Widths<
        Scorer<'p, ArmLoop<4>, 4>,
        Scorer<'p, ArmLoop<6>, 6>,
        Scorer<'p, ArmLoop<8>, 8>,
        Scorer<'p, ArmLoop<16>, 16>,
    >,
);

/// The second-order view of a plan ([`ArmProblem::second_order`]).
#[derive(Clone, Debug, PartialEq)]
pub struct SecondOrder {
    /// The first- and second-order torque bounds against the limits
    /// ([`SecondOrderTrajectory::input_bound`](crate::closed_loop::second_order::SecondOrderTrajectory::input_bound)).
    pub bound: InputBound,
    /// The quadratic terms of the inputs along the plan, `N × n_u`
    /// ([`SecondOrderTrajectory::input_quadratic`](crate::closed_loop::second_order::SecondOrderTrajectory::input_quadratic)),
    /// for [`MonteCarlo::second_order`].
    pub quadratic: Vec<f64>,
}

impl ArmProblem {
    /// The point-to-point problem ([`point_to_point`]: degree-8 references from rest at
    /// `motion.q0` to rest at `motion.qf`, objective `‖Π(t_f) W Π(t_f)ᵀ‖₂`, eq. 46, torque
    /// limits `limits` per joint, or none) on the closed loop of `model` with `payload` and the
    /// uncertain parameters `uncertain`, each with its half-width (1 to 16, in any
    /// combination; the box of eq. 2), starting at rest at `motion.q0`.
    ///
    /// Errors: no uncertain parameter ([`Error::Zero`]), more than 16 ([`Error::OutOfRange`]),
    /// those of [`ArmLoop::new`], [`ArmLoop::uncertainty`] and [`ArmLoop::check_uncertainty`]
    /// (a vertex of the box that is not a physical arm), and those of [`point_to_point`].
    pub fn point_to_point(
        model: Model,
        payload: Option<Payload>,
        uncertain: &[(Parameter, f64)],
        motion: &PointToPoint,
        limits: Option<&[f64]>,
    ) -> Result<Self> {
        use crate::robots::serial_arm::padded;
        let np = uncertain.len();
        let q0 = &motion.q0;
        let w = if np == 0 {
            return Err(Error::Zero {
                what: "uncertain parameters",
            });
        } else if np <= 4 {
            let (s, u) = padded::<4>(model, payload, uncertain, q0)?;
            Widths::W4(point_to_point(s, u, motion, limits)?)
        } else if np <= 6 {
            let (s, u) = padded::<6>(model, payload, uncertain, q0)?;
            Widths::W6(point_to_point(s, u, motion, limits)?)
        } else if np <= 8 {
            let (s, u) = padded::<8>(model, payload, uncertain, q0)?;
            Widths::W8(point_to_point(s, u, motion, limits)?)
        } else if np <= 16 {
            let (s, u) = padded::<16>(model, payload, uncertain, q0)?;
            Widths::W16(point_to_point(s, u, motion, limits)?)
        } else {
            return Err(Error::OutOfRange {
                what: "number of uncertain parameters (at most 16)",
                value: np as f64,
            });
        };
        Ok(Self(w))
    }

    /// The same problem with the torque limits `limits` per joint (`|u_j| + α_j ≤ τ_max,j`,
    /// eq. 11), replacing any it had.
    ///
    /// Errors: [`InputLimits::symmetric`]'s and a number of limits that is not the number of
    /// joints ([`Error::DimensionMismatch`]).
    pub fn with_input_limits(&self, limits: &[f64]) -> Result<Self> {
        let term = InputLimits::symmetric(limits.to_vec())?;
        Ok(Self(map!(&self.0, p => p.to_builder().set(term).build()?)))
    }

    /// The same problem with the position and velocity tubes kept within the joints' limits
    /// (robust state constraints, [`StateLimits`]): `lower ≤ x ± β ≤ upper` over `x = (q, q̇)`.
    ///
    /// Errors: [`StateLimits::new`]'s, and sizes that are not `2 × dof`.
    pub fn with_state_limits(&self, lower: Vec<f64>, upper: Vec<f64>) -> Result<Self> {
        let term = StateLimits::new(lower, upper)?;
        Ok(Self(map!(&self.0, p => p.to_builder().term(term).build()?)))
    }

    /// The actuator-sizing variant: the objective is the worst-case torque bound
    /// `max_{t,j} (|u_j| + α_j)` ([`TubePeak`]), without the kernel norm and the torque limits.
    pub fn minimising_tube_peak(&self) -> Result<Self> {
        Ok(Self(map!(&self.0, p => p
            .to_builder()
            .retain(|t| !matches!(t, TaskTerm::Kernel(_) | TaskTerm::InputLimits(_)))
            .term(TubePeak)
            .build()
            ?)))
    }

    /// The same problem on a time grid `factor` times coarser
    /// ([`Problem::coarsened`](crate::Problem::coarsened)), for a warm-up.
    pub fn coarsened(&self, factor: usize) -> Result<Self> {
        Ok(Self(map!(&self.0, p => p.coarsened(factor)?)))
    }

    /// The sensitivity width `NP` the problem runs at (4, 6, 8 or 16).
    pub fn width(&self) -> usize {
        self.0.width()
    }
    /// The closed loop's arm model.
    pub fn model(&self) -> &Model {
        each!(&self.0, p => p.system().model())
    }
    /// The payload at the tip, if any.
    pub fn payload(&self) -> Option<&Payload> {
        each!(&self.0, p => p.system().payload())
    }
    /// Number of joints.
    pub fn dof(&self) -> usize {
        self.model().dof()
    }
    /// The uncertain parameters, in the order of the sensitivity columns.
    pub fn uncertain(&self) -> &[Parameter] {
        each!(&self.0, p => p.system().uncertain())
    }
    /// Their nominal values `p_n` (without the padding).
    pub fn nominal(&self) -> Vec<f64> {
        let n = self.uncertain().len();
        each!(&self.0, p => p.uncertainty().nominal()[..n].to_vec())
    }
    /// Their half-widths `Δp` (without the padding).
    pub fn half_widths(&self) -> Vec<f64> {
        let n = self.uncertain().len();
        each!(&self.0, p => p.uncertainty().half_width()[..n].to_vec())
    }
    /// The time grid.
    pub fn grid(&self) -> &Grid {
        each!(&self.0, p => p.grid())
    }
    /// The family of references (the planner's free coordinates).
    pub fn family(&self) -> &CurveFamily {
        each!(&self.0, p => p.family())
    }
    /// The minimum-norm reference of the family, the planner's first mean.
    pub fn min_norm_guess(&self) -> Result<crate::SplineReference> {
        let f = self.family();
        f.curve(&f.min_norm_guess()?)
    }

    /// The nominal rollout of `reference` with its sensitivity and tubes under `shapes`
    /// ([`Problem::evaluate`](crate::Problem::evaluate)).
    pub fn evaluate(
        &self,
        reference: &dyn Reference,
        shapes: &[TubeShape],
    ) -> Result<ArmEvaluation> {
        Ok(ArmEvaluation(
            map!(&self.0, p => p.evaluate(reference, shapes)?),
        ))
    }

    /// The planner on this problem ([`Planner::new`]).
    pub fn planner(&self, cfg: PlannerConfig) -> Result<ArmPlanner<'_>> {
        Ok(ArmPlanner(map!(&self.0, p => Planner::new(p, cfg)?)))
    }

    /// The planner with a warm-up of `iterations` on `warmup`, usually
    /// [`coarsened`](Self::coarsened) ([`Planner::with_warmup`]).
    ///
    /// Errors: as [`Planner::with_warmup`], and [`Error::DimensionMismatch`] when `warmup` runs
    /// at another width.
    pub fn planner_with_warmup<'p>(
        &'p self,
        warmup: &'p ArmProblem,
        iterations: usize,
        cfg: PlannerConfig,
    ) -> Result<ArmPlanner<'p>> {
        let w = match (&self.0, &warmup.0) {
            (Widths::W4(p), Widths::W4(c)) => {
                Widths::W4(Planner::with_warmup(p, c, iterations, cfg)?)
            }
            (Widths::W6(p), Widths::W6(c)) => {
                Widths::W6(Planner::with_warmup(p, c, iterations, cfg)?)
            }
            (Widths::W8(p), Widths::W8(c)) => {
                Widths::W8(Planner::with_warmup(p, c, iterations, cfg)?)
            }
            (Widths::W16(p), Widths::W16(c)) => {
                Widths::W16(Planner::with_warmup(p, c, iterations, cfg)?)
            }
            (a, b) => return Err(mismatch(a.width(), b.width())),
        };
        Ok(ArmPlanner(w))
    }

    /// The bulk scorer on `path` ([`Scorer::new`]).
    pub fn scorer(&self, path: Path) -> Result<ArmScorer<'_>> {
        Ok(ArmScorer(map!(&self.0, p => Scorer::new(p, path)?)))
    }

    /// Certify `plan` ([`crate::eval::certify::certify`]): simulate the true closed loop at the box's
    /// vertices and draws, tighten the limits where they are exceeded and re-plan.
    pub fn certify(
        &self,
        plan: &PlanResult,
        limits: &[f64],
        shape: TubeShape,
        cfg: &CertifyConfig,
    ) -> Result<(PlanResult, Certification)> {
        each!(&self.0, p => crate::eval::certify::certify(p, plan, limits, shape, cfg))
    }

    /// The plan's second-order rollout (exact Hessians `∂²u/∂p²`,
    /// [`rollout_second_order`]): its torque bound
    /// against `limits` and the quadratic terms for the Monte Carlo.
    pub fn second_order(&self, reference: &dyn Reference, limits: &[f64]) -> Result<SecondOrder> {
        each!(&self.0, p => {
            let so = rollout_second_order(p.system(), reference, p.grid())?;
            Ok(SecondOrder {
                bound: so.input_bound(p.uncertainty(), limits)?,
                quadratic: so.input_quadratic(p.uncertainty()),
            })
        })
    }

    /// Monte Carlo validation of the tubes of `evaluation` (the evaluation of `reference` on
    /// this problem) against `limits` ([`montecarlo::validate`]).
    pub fn validate(
        &self,
        reference: &dyn Reference,
        evaluation: &ArmEvaluation,
        limits: &[f64],
        cfg: &MonteCarlo,
    ) -> Result<Report> {
        pair!(&self.0, &evaluation.0, (p, e) => montecarlo::validate(
            p.system(),
            reference,
            p.grid(),
            &e.trajectory,
            p.uncertainty(),
            limits,
            cfg,
        ))
    }

    /// The plan as the controller executes it, every `period` (default: the control step), with
    /// its `shape` tube ([`crate::record::export::sample_evaluation`]).
    pub fn sample(
        &self,
        reference: &dyn Reference,
        evaluation: &ArmEvaluation,
        shape: TubeShape,
        period: Option<f64>,
        labels: ExportLabels,
    ) -> Result<PlanSamples> {
        pair!(&self.0, &evaluation.0, (p, e) =>
            crate::record::export::sample_evaluation(p, reference, e, shape, period, labels))
    }

    /// Record the evaluated plan ([`crate::record::record_plan`], superquadric order `k`), the
    /// tip's path with its position tube (`/scene`) and the arm's links along the plan.
    pub fn record_plan(
        &self,
        rec: &mut Recorder,
        evaluation: &ArmEvaluation,
        k: f64,
    ) -> Result<()> {
        pair!(&self.0, &evaluation.0, (p, e) => {
            let tr = &e.trajectory;
            let model = p.system().model();
            crate::record::record_plan(rec, p, tr, k)?;
            let (path, half) = rbd::tip_tube(model, tr, p.uncertainty());
            rec.scene(&tr.t, &path, &half)?;
            let n = model.dof();
            let links: Vec<_> = (0..tr.len())
                .map(|i| rbd::link_poses(model, &tr.x_at(i)[..n]))
                .collect();
            rec.arm(&tr.t, &links, 0.05)
        })
    }

    /// Record the kept draws of a Monte Carlo `report` of `evaluation`
    /// ([`crate::record::record_montecarlo`]).
    pub fn record_montecarlo(
        &self,
        rec: &mut Recorder,
        evaluation: &ArmEvaluation,
        report: &Report,
    ) -> Result<()> {
        each!(&evaluation.0, e => crate::record::record_montecarlo(rec, &e.trajectory, report))
    }
}

impl ArmEvaluation {
    /// The sensitivity width of the problem that made it.
    pub fn width(&self) -> usize {
        self.0.width()
    }
    /// The objective ([`Evaluation::cost`]).
    pub fn cost(&self) -> f64 {
        each!(&self.0, e => e.cost)
    }
    /// The task's violation under the first shape (0: feasible).
    pub fn violation(&self) -> f64 {
        each!(&self.0, e => e.violation)
    }
    /// Input-tube margin to the limits under `shape` ([`Evaluation::margin_of`]).
    pub fn margin_of(&self, shape: TubeShape) -> Option<f64> {
        each!(&self.0, e => e.margin_of(shape))
    }
    /// `max_{t,j} (|u_j| + α_j)` under `shape` ([`Evaluation::max_abs_u_plus_radius`]).
    pub fn max_abs_u_plus_radius(&self, shape: TubeShape) -> f64 {
        each!(&self.0, e => e.max_abs_u_plus_radius(shape))
    }
    /// Largest `|u_j|` of the nominal rollout.
    pub fn max_abs_u(&self) -> f64 {
        each!(&self.0, e => e.max_abs_u)
    }
    /// Sample times `t_i`.
    pub fn t(&self) -> &[f64] {
        each!(&self.0, e => &e.trajectory.t)
    }
    /// States `x_i = (q, q̇)`, `N × 2 dof`, row-major.
    pub fn x(&self) -> &[f64] {
        each!(&self.0, e => &e.trajectory.x)
    }
    /// Torques `u_i`, `N × dof`, row-major.
    pub fn u(&self) -> &[f64] {
        each!(&self.0, e => &e.trajectory.u)
    }
}

impl ArmPlanner<'_> {
    /// The scoring path in use ([`Planner::path`]).
    pub fn path(&self) -> Path {
        each!(&self.0, p => p.path())
    }
    /// Stop at the next iteration once `flag` is set ([`Planner::set_interrupt`]).
    pub fn set_interrupt(&mut self, flag: Arc<AtomicBool>) {
        each!(&mut self.0, p => p.set_interrupt(flag))
    }
    /// Run to the end ([`Planner::optimise`]), telling `observer` after every iteration.
    pub fn optimise(&mut self, observer: &mut dyn Observer) -> Result<PlanResult> {
        each!(&mut self.0, p => p.optimise(observer))
    }
}

impl ArmScorer<'_> {
    /// The path in use ([`Scorer::path`]).
    pub fn path(&self) -> Path {
        each!(&self.0, s => s.path())
    }
    /// Score `candidates` (`K × n_free`, row-major) into `scores` ([`Scorer::score_batch`]).
    pub fn score_batch(
        &self,
        shape: TubeShape,
        penalty: f64,
        candidates: &[f64],
        scores: &mut [Score],
    ) -> Result<()> {
        each!(&self.0, s => s.score_batch(shape, penalty, candidates, scores))
    }
}
