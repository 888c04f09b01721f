//! A URDF arm through the front door, as the `arm` example and the Python package plan it: the
//! torque limits (the paper's rule, the URDF's efforts or numbers), the objective, the
//! planner's settings, the Monte Carlo check with its second-order bound, and the summary. One
//! place for what both callers do, so that they make the same plan from the same settings and
//! write the same summary.
//!
//! ```no_run
//! use sensitivity_tubes::dynamic::AnyProblem;
//! use sensitivity_tubes::dynamic::arm::{ArmObjective, ArmStudy, TorqueLimit};
//! use sensitivity_tubes::paper::ur::paper_motion;
//! use sensitivity_tubes::planner::NoObserver;
//! use sensitivity_tubes::rbd::urdf;
//! use sensitivity_tubes::robots::serial_arm::link_masses;
//! use sensitivity_tubes::Integrator;
//!
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let model = urdf::load_chain("data/ur10e.urdf", None, None)?;
//! let uncertain = link_masses(&model, 0.2);
//! let motion = paper_motion(Integrator::Euler);
//! let free = AnyProblem::arm_point_to_point(model, None, &uncertain, &motion, None)?;
//! let study = ArmStudy::new(free, &TorqueLimit::PaperRule, false, ArmObjective::Kernel)?;
//! let plan = study.problem.planner(study.planner_config())?.optimise(&mut NoObserver)?;
//! let ev = study.evaluate(&plan)?;
//! let check = study.validate(&plan, &ev, &study.monte_carlo(500, 0, 0))?;
//! println!("cost {}, worst |u| {} Nm", ev.cost(), check.report.max_abs_u);
//! # Ok(()) }
//! ```

use serde_json::{Value, json};

use crate::closed_loop::second_order::InputBound;
use crate::dynamic::{AnyEvaluation, AnyProblem};
use crate::error::{Error, Result};
use crate::eval::certify::{Certification, CertifyConfig};
use crate::eval::montecarlo::{MonteCarlo, Report};
use crate::paper::arm::PointToPoint;
use crate::paper::ur::{UR_SUPERQUADRIC_ORDER, paper_torque_limit};
use crate::planner::{PlanResult, PlannerConfig};
use crate::record::summary::{PlanRun, PlanSummary};
use crate::robots::serial_arm::joint_state_limits;
use crate::tube::TubeShape;

/// Where an arm's torque limits `u_max` come from.
#[derive(Debug, Clone, PartialEq)]
pub enum TorqueLimit {
    /// The paper's rule (Sec. IV-B): `0.92 ⌊max(|u| + α_Q)⌋` of the min-norm guess under the
    /// superquadric tube of order 10 ([`paper_torque_limit`]), for every joint, and at most the
    /// joint's URDF effort.
    PaperRule,
    /// The URDF's effort limits.
    Effort,
    /// One limit for every joint (Nm, or N for a prismatic joint).
    Uniform(f64),
    /// One limit per joint.
    PerJoint(Vec<f64>),
}

impl TorqueLimit {
    /// Read `rule`, `effort`, one number or comma-separated numbers (one per joint), as the
    /// `arm` example's `--limit` takes them. The numbers are checked by [`ArmStudy::new`].
    pub fn parse(s: &str) -> std::result::Result<Self, String> {
        match s {
            "rule" => Ok(Self::PaperRule),
            "effort" => Ok(Self::Effort),
            s => {
                let v: Vec<f64> = s
                    .split(',')
                    .map(|x| {
                        x.trim().parse::<f64>().map_err(|e| {
                            format!("cannot read {x:?} as rule, effort or a torque in Nm: {e}")
                        })
                    })
                    .collect::<std::result::Result<_, _>>()?;
                Ok(match v.as_slice() {
                    [l] => Self::Uniform(*l),
                    _ => Self::PerJoint(v),
                })
            }
        }
    }

    /// The limits for `free`'s arm, whose min-norm guess is `guess`.
    ///
    /// Errors: [`Error::DimensionMismatch`] for per-joint limits of the wrong length,
    /// [`Error::ImpossibleLimit`] for a limit that is not positive and finite (an effort the
    /// URDF does not give is infinite: give the limits).
    fn resolve(&self, free: &AnyProblem, guess: &Guess) -> Result<Vec<f64>> {
        let n = free.dims().ny;
        let effort = free.arm()?.model.effort_limits();
        let limits = match self {
            Self::PaperRule => effort.iter().map(|&e| guess.rule_limit.min(e)).collect(),
            Self::Effort => effort,
            Self::Uniform(l) => vec![*l; n],
            Self::PerJoint(l) => {
                crate::error::check_len("torque limits (one per joint)", n, l.len())?;
                l.clone()
            }
        };
        for (index, &value) in limits.iter().enumerate() {
            if !(value.is_finite() && value > 0.0) {
                return Err(Error::ImpossibleLimit { index, value });
            }
        }
        Ok(limits)
    }
}

/// What the problem minimises.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ArmObjective {
    /// The terminal sensitivity `‖Π(t_f) W Π(t_f)ᵀ‖₂` (paper eq. 46) under the torque limits.
    Kernel,
    /// The smallest torque bound `max(|u| + α)` over the motion (no torque limit), with the
    /// joint limits if asked.
    MinBound,
}

/// The min-norm guess, which sets the paper's limit rule.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Guess {
    /// Its objective `‖Π(t_f) W Π(t_f)ᵀ‖₂`.
    pub cost: f64,
    /// `max(|u| + α_Q)` under the superquadric tube of order [`UR_SUPERQUADRIC_ORDER`].
    pub peak_superquadric: f64,
    /// The paper's limit from that peak ([`paper_torque_limit`]).
    pub rule_limit: f64,
    /// Its margin under the hyperbox tube on the problem without limits (`None`: no limit to
    /// have a margin to).
    pub hyperbox_margin: Option<f64>,
    /// `max(|u| + α)` under the hyperbox tube.
    pub hyperbox_bound: f64,
}

/// The shapes a plan is evaluated and validated on: the hyperbox (the constraint), the
/// superquadric of order 10 (the paper's) and the ellipsoid.
pub const SHAPES: [TubeShape; 3] = [
    TubeShape::Hyperbox,
    TubeShape::Superquadric {
        k: UR_SUPERQUADRIC_ORDER,
    },
    TubeShape::Ellipsoid,
];

/// Candidates per iteration of the arm's planner.
pub const SAMPLES: usize = 32;
/// Its iteration budget.
pub const ITERATIONS: usize = 1300;
/// Monte Carlo draws of the validation (plus the box's vertices when there are at most 1,024).
pub const MONTE_CARLO_DRAWS: usize = 500;

/// A URDF arm's point-to-point problem with its torque limits and objective chosen: what to
/// plan, what to check the plan against, and the guess that set the limits.
#[derive(Debug, Clone)]
pub struct ArmStudy {
    /// The problem without limits ([`AnyProblem::arm_point_to_point`] with no limits).
    pub free: AnyProblem,
    /// The min-norm guess.
    pub guess: Guess,
    /// The torque limits `u_max`.
    pub limits: Vec<f64>,
    /// The problem a plan is checked on: the torque limits, and the joint limits when asked.
    pub check: AnyProblem,
    /// The problem the planner solves: [`check`](Self::check) for the kernel objective, its
    /// smallest-bound variant ([`AnyProblem::minimising_tube_peak`]) otherwise.
    pub problem: AnyProblem,
    /// The objective.
    pub objective: ArmObjective,
    /// Whether the position and velocity tubes are kept inside the URDF's joint limits.
    pub joint_limits: bool,
}

/// A plan's Monte Carlo check ([`ArmStudy::validate`]).
#[derive(Debug, Clone)]
pub struct ArmCheck {
    /// The limits the draws were checked against: the torque limits, or for the smallest-bound
    /// objective the plan's own bound on every joint.
    pub limits: Vec<f64>,
    /// The report of the draws, with the second-order tube's containment.
    pub report: Report,
    /// The second-order input bound (exact Hessians, paper Sec. 10 of DESIGN.md).
    pub second_order: InputBound,
}

impl ArmStudy {
    /// The study of `free` (a problem of [`AnyProblem::arm_point_to_point`] without limits):
    /// its min-norm guess, the torque limits from `limit`, the joint limits when
    /// `joint_limits`, and `objective`.
    ///
    /// Errors: `free` is not an arm's problem ([`Error::Unsupported`]), limits that are
    /// not positive and finite or of the wrong length, and the errors of the evaluation.
    pub fn new(
        free: AnyProblem,
        limit: &TorqueLimit,
        joint_limits: bool,
        objective: ArmObjective,
    ) -> Result<Self> {
        let sq10 = SHAPES[1];
        let g = free.evaluate(&free.min_norm_guess()?, &[sq10, TubeShape::Hyperbox])?;
        let peak_superquadric = g.max_abs_u_plus_radius(sq10);
        let guess = Guess {
            cost: g.cost(),
            peak_superquadric,
            rule_limit: paper_torque_limit(peak_superquadric),
            hyperbox_margin: g.margin_of(TubeShape::Hyperbox),
            hyperbox_bound: g.max_abs_u_plus_radius(TubeShape::Hyperbox),
        };
        let limits = limit.resolve(&free, &guess)?;
        let mut check = free.with_input_limits(&limits)?;
        if joint_limits {
            let (lower, upper) = joint_state_limits(free.arm()?.model);
            check = check.with_state_limits(lower, upper)?;
        }
        let problem = match objective {
            ArmObjective::Kernel => check.clone(),
            ArmObjective::MinBound => check.minimising_tube_peak()?,
        };
        Ok(Self {
            free,
            guess,
            limits,
            check,
            problem,
            objective,
            joint_limits,
        })
    }

    /// The planner's settings: [`SAMPLES`] candidates, [`ITERATIONS`] iterations, the initial
    /// exploration `σ₀` 0.5 rad (1 rad for the smallest bound), the hyperbox constraint, a
    /// restart window of 80 iterations; seed 0 and the automatic scoring path (change them
    /// with struct update syntax).
    pub fn planner_config(&self) -> PlannerConfig {
        PlannerConfig {
            samples: SAMPLES,
            max_iterations: ITERATIONS,
            sigma0: match self.objective {
                ArmObjective::Kernel => 0.5,
                ArmObjective::MinBound => 1.0,
            },
            shape: TubeShape::Hyperbox,
            restart_window: 80,
            ..PlannerConfig::default()
        }
    }

    /// Certify `plan` under the torque limits ([`AnyProblem::certify`], hyperbox tube).
    ///
    /// Errors: the smallest-bound objective has no torque limit to certify against
    /// ([`Error::Unsupported`]), and the errors of the certification.
    pub fn certify(
        &self,
        plan: &PlanResult,
        cfg: &CertifyConfig,
    ) -> Result<(PlanResult, Certification)> {
        if self.objective == ArmObjective::MinBound {
            return Err(Error::Unsupported {
                what: "certification of the smallest-bound objective (it has no torque limits)",
            });
        }
        self.check
            .certify(plan, &self.limits, TubeShape::Hyperbox, cfg)
    }

    /// `plan` evaluated on the checked problem under [`SHAPES`].
    pub fn evaluate(&self, plan: &PlanResult) -> Result<AnyEvaluation> {
        self.check.evaluate(&plan.reference, &SHAPES)
    }

    /// The example's Monte Carlo settings: `draws` random draws with `seed` and, with at most
    /// 10 parameters, the box's `2^n_p` vertices, tested against the hyperbox, superquadric
    /// and ellipsoid tubes, no saturation, keeping the first `keep` draws for the log.
    pub fn monte_carlo(&self, draws: usize, seed: u64, keep: usize) -> MonteCarlo {
        MonteCarlo {
            samples: draws,
            vertices: self.free.parameters() <= 10,
            seed,
            shapes: SHAPES.to_vec(),
            keep,
            ..MonteCarlo::default()
        }
    }

    /// The Monte Carlo check of `plan` (evaluated as `ev`) under `cfg` (usually
    /// [`monte_carlo`](Self::monte_carlo)), with the second-order tube of the plan added:
    /// against the torque limits, or for the smallest-bound objective against the plan's own
    /// bound `max(|u| + α)`.
    pub fn validate(
        &self,
        plan: &PlanResult,
        ev: &AnyEvaluation,
        cfg: &MonteCarlo,
    ) -> Result<ArmCheck> {
        let limits = match self.objective {
            ArmObjective::Kernel => self.limits.clone(),
            ArmObjective::MinBound => {
                vec![ev.max_abs_u_plus_radius(TubeShape::Hyperbox); self.limits.len()]
            }
        };
        let second = self.problem.second_order(&plan.reference, &limits)?;
        let cfg = MonteCarlo {
            second_order: Some(second.quadratic),
            ..cfg.clone()
        };
        let report = self.problem.validate(&plan.reference, ev, &limits, &cfg)?;
        Ok(ArmCheck {
            limits,
            report,
            second_order: second.bound,
        })
    }
}

/// The `arm` example's summary (`logs/arm.summary.json`), which the Python package writes
/// too: the model, payload, parameters, motion, limits, guess, plan, Monte Carlo,
/// certification and second-order bound.
#[derive(Debug, Clone)]
pub struct ArmSummary<'a> {
    /// The study.
    pub study: &'a ArmStudy,
    /// The URDF file's path, as given.
    pub urdf: &'a str,
    /// The payload's shape, a solid cylinder `[radius, height]` (m), when it has one.
    pub payload_cylinder: Option<[f64; 2]>,
    /// The motion.
    pub motion: &'a PointToPoint,
    /// How the torque limits were given, as text (`rule`, `effort` or the numbers).
    pub limit_source: &'a str,
    /// The plan (after certification, if any).
    pub plan: &'a PlanResult,
    /// Its evaluation ([`ArmStudy::evaluate`]).
    pub evaluation: &'a AnyEvaluation,
    /// How it was planned.
    pub run: PlanRun,
    /// Its Monte Carlo check.
    pub check: &'a ArmCheck,
    /// The certification, if the plan was certified.
    pub certification: Option<&'a Certification>,
    /// The Monte Carlo seed.
    pub seed: u64,
}

impl ArmSummary<'_> {
    /// The summary as JSON: `model` (`urdf`, `name`, `root`, `tip`, `dof`, `joints`,
    /// `armature`), `payload`, `parameters` (per column `name`, `nominal`, `delta`), `motion`,
    /// `limit` (the Monte Carlo's), `limit_source`, `joint_limits`, `effort_limits`,
    /// `paper_rule_limit`, `initial_guess`, `plan` ([`PlanSummary::to_json`] with `min_bound`,
    /// `max_abs_u_plus_alpha_box` and `coefficients_convention`), `montecarlo`
    /// ([`Report::to_json`] with `max_abs_u` per joint and `max_abs_u_all`), `certification`
    /// and `second_order`.
    pub fn to_json(&self) -> Result<Value> {
        let study = self.study;
        let arm = study.check.arm()?;
        let model = arm.model;
        let n = model.dof();
        let ev = self.evaluation;
        let bound = ev.max_abs_u_plus_radius(TubeShape::Hyperbox);
        let min_bound = study.objective == ArmObjective::MinBound;
        let mut plan =
            PlanSummary::new(self.plan, ev.cost(), |s| ev.margin_of(s), &SHAPES, self.run)
                .to_json();
        plan["min_bound"] = json!(min_bound.then_some(bound));
        plan["max_abs_u_plus_alpha_box"] = json!(bound);
        plan["coefficients_convention"] = json!(format!(
            "per joint 1..{n}: monomials in absolute time t in [0, {}] s, highest power first",
            study.check.grid().tf
        ));
        let rep = &self.check.report;
        let mut mc = rep.to_json(self.seed, false);
        mc["max_abs_u"] = json!(rep.max_abs_u_per_input);
        mc["max_abs_u_all"] = json!(rep.max_abs_u);
        let names: Vec<String> = arm.uncertain.iter().map(|p| p.name(model)).collect();
        let parameters: Vec<Value> = names
            .iter()
            .zip(study.free.half_widths())
            .zip(study.free.nominal())
            .map(|((name, delta), nominal)| {
                json!({"name": name, "nominal": nominal, "delta": delta})
            })
            .collect();
        let effort = model.effort_limits();
        let g = &study.guess;
        Ok(json!({
            "model": {
                "urdf": self.urdf,
                "name": model.name(),
                "root": model.root(),
                "tip": model.tip(),
                "dof": n,
                "joints": model.joints().iter().map(|j| j.name.clone()).collect::<Vec<_>>(),
                "armature": model.joints().iter().map(|j| j.armature).collect::<Vec<_>>(),
            },
            "payload": arm.payload.map(|p| json!({
                "mass": p.mass, "com": p.com, "unit_inertia": p.unit_inertia,
                "shape": self.payload_cylinder.map(|[radius, height]| json!({"cylinder": {"radius": radius, "height": height}})),
            })),
            "parameters": parameters,
            "motion": {"q0": self.motion.q0, "qf": self.motion.qf, "tf": self.motion.tf, "ts": self.motion.ts},
            "limit": self.check.limits,
            "limit_source": self.limit_source,
            "joint_limits": study.joint_limits,
            "effort_limits": effort.iter().map(|e| e.is_finite().then_some(*e)).collect::<Vec<_>>(),
            "paper_rule_limit": g.rule_limit,
            "initial_guess": {
                "cost": g.cost,
                "max_abs_u_plus_alpha_q10": g.peak_superquadric,
                "hyperbox_margin": g.hyperbox_margin,
            },
            "plan": plan,
            "montecarlo": mc,
            "certification": self.certification.map(Certification::to_json),
            "second_order": self.check.second_order.to_json(),
        }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::closed_loop::Integrator;
    use crate::planner::NoObserver;
    use crate::rbd::urdf;
    use crate::robots::serial_arm::UncertainChoice;

    fn ur10e(limit: &TorqueLimit, objective: ArmObjective) -> Result<(ArmStudy, PointToPoint)> {
        let model = urdf::load_chain("data/ur10e.urdf", None, None).expect("data/ur10e.urdf");
        let motion = crate::paper::ur::paper_motion(Integrator::Euler);
        let uncertain = UncertainChoice {
            link_masses: 0.2,
            ..UncertainChoice::default()
        }
        .checked_parameters(&model, false)?;
        let free = AnyProblem::arm_point_to_point(model, None, &uncertain, &motion, None)?;
        Ok((ArmStudy::new(free, limit, false, objective)?, motion))
    }

    #[test]
    fn limits_parse_as_the_flag_reads_them() {
        assert_eq!(TorqueLimit::parse("rule"), Ok(TorqueLimit::PaperRule));
        assert_eq!(TorqueLimit::parse("effort"), Ok(TorqueLimit::Effort));
        assert_eq!(TorqueLimit::parse("40"), Ok(TorqueLimit::Uniform(40.0)));
        assert_eq!(
            TorqueLimit::parse("1, 2"),
            Ok(TorqueLimit::PerJoint(vec![1.0, 2.0]))
        );
        assert!(TorqueLimit::parse("loose").is_err());
    }

    #[test]
    fn the_paper_rule_gives_the_papers_ur10e_limit() -> Result<()> {
        // Sec. IV-B: 0.92 floor(max(|u| + alpha_Q(k = 10))) at the min-norm guess = 47.84 Nm
        let (study, _) = ur10e(&TorqueLimit::PaperRule, ArmObjective::Kernel)?;
        assert_eq!(study.limits, vec![47.84; 6]);
        assert_eq!(study.guess.rule_limit, 47.84);
        assert!(study.guess.hyperbox_bound > 0.0 && study.guess.cost > 0.0);
        Ok(())
    }

    #[test]
    fn bad_limits_are_typed_errors() {
        let wrong = ur10e(&TorqueLimit::PerJoint(vec![10.0; 2]), ArmObjective::Kernel);
        assert!(
            matches!(wrong, Err(Error::DimensionMismatch { .. })),
            "{wrong:?}"
        );
        let negative = ur10e(&TorqueLimit::Uniform(-1.0), ArmObjective::Kernel);
        assert!(
            matches!(negative, Err(Error::ImpossibleLimit { .. })),
            "{negative:?}"
        );
    }

    #[test]
    fn the_summary_has_the_examples_keys() -> Result<()> {
        let (study, motion) = ur10e(&TorqueLimit::Uniform(60.0), ArmObjective::Kernel)?;
        let cfg = PlannerConfig {
            max_iterations: 3,
            ..study.planner_config()
        };
        let plan = study.problem.planner(cfg)?.optimise(&mut NoObserver)?;
        let ev = study.evaluate(&plan)?;
        let check = study.validate(&plan, &ev, &study.monte_carlo(4, 0, 0))?;
        assert_eq!(check.report.draws, 4 + 64);
        assert_eq!(check.limits, vec![60.0; 6]);
        let v = ArmSummary {
            study: &study,
            urdf: "data/ur10e.urdf",
            payload_cylinder: None,
            motion: &motion,
            limit_source: "60",
            plan: &plan,
            evaluation: &ev,
            run: PlanRun {
                shape: TubeShape::Hyperbox,
                threads: 1,
                integrator: Integrator::Euler,
                seed: 0,
            },
            check: &check,
            certification: None,
            seed: 0,
        }
        .to_json()?;
        for key in ["plan", "parameters", "montecarlo", "limit", "initial_guess"] {
            assert!(v.get(key).is_some(), "no {key} in {v}");
        }
        assert_eq!(v["plan"]["cost"], serde_json::json!(ev.cost()));
        assert_eq!(v["parameters"].as_array().map(Vec::len), Some(6));
        Ok(())
    }

    #[test]
    fn a_stored_plan_scores_as_it_was_planned() -> Result<()> {
        use crate::planner::StopReason;
        use crate::reference::SplineReference;
        let (study, _) = ur10e(&TorqueLimit::Uniform(60.0), ArmObjective::Kernel)?;
        let cfg = PlannerConfig {
            max_iterations: 3,
            ..study.planner_config()
        };
        let plan = study.problem.planner(cfg)?.optimise(&mut NoObserver)?;
        let stored = study
            .problem
            .plan_of(plan.reference.clone(), TubeShape::Hyperbox)?;
        assert_eq!(stored.free, plan.free);
        // scored on the generic path, planned on the auto path: bit for bit the same
        assert_eq!(stored.score, plan.score);
        assert_eq!(stored.stop, StopReason::Given);
        // a curve that starts elsewhere is not this problem's plan
        let mut cp = plan.reference.control_points().to_vec();
        cp[0] += 0.1;
        let r = &plan.reference;
        let moved = SplineReference::new(r.basis().clone(), r.tf(), 6, cp)?;
        let refused = study.problem.plan_of(moved, TubeShape::Hyperbox);
        assert!(
            matches!(refused, Err(Error::Unsupported { .. })),
            "{refused:?}"
        );
        Ok(())
    }
}
