//! The serialisable summaries the examples write (`--summary FILE`) and a binding would
//! return: a plan with what it was planned under.
//!
//! The other parts of a summary are inherent `to_json` methods next to their types:
//! [`Report::to_json`](crate::eval::montecarlo::Report::to_json) (`"montecarlo"`),
//! [`Certification::to_json`](crate::eval::certify::Certification::to_json)
//! (`"certification"`) and
//! [`InputBound::to_json`](crate::closed_loop::second_order::InputBound::to_json)
//! (`"second_order"`). Every value is JSON through `serde_json`; a number the summary cannot
//! hold (NaN, ±∞) is written as `null`.

use crate::closed_loop::Integrator;
use crate::closed_loop::second_order::InputBound;
use crate::eval::certify::Certification;
use crate::eval::montecarlo::Report;
use crate::paper::mass;
use crate::planner::PlanResult;
use crate::problem::Evaluation;
use crate::robots::quadrotor::{self, Forest, ForestProblem};
use crate::tube::{TubeShape, Uncertainty};
use serde_json::{Map, Value, json};

/// How a plan was made, for its summary: what [`PlanResult`] does not carry.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanRun {
    /// The tube the constraint used.
    pub shape: TubeShape,
    /// Worker threads.
    pub threads: usize,
    /// The integrator of the grid.
    pub integrator: Integrator,
    /// The planner's seed.
    pub seed: u64,
}

/// The `"plan"` part of a summary: a plan, its objective and margins re-evaluated on the
/// generic path, and how it was made ([`PlanRun`]).
#[derive(Debug, Clone)]
pub struct PlanSummary<'a> {
    /// The plan.
    pub plan: &'a PlanResult,
    /// Its objective re-evaluated (for the kernel objective, the kernel norm of paper eq. 46).
    pub cost: f64,
    /// Its margin `min(u_max − (|u| + α))` under the hyperbox tube, when evaluated.
    pub hyperbox_margin: Option<f64>,
    /// Its margin under each evaluated shape, in order (`None`: not evaluated).
    pub margins: Vec<(TubeShape, Option<f64>)>,
    /// How it was made.
    pub run: PlanRun,
}

impl<'a> PlanSummary<'a> {
    /// The summary of `plan`, whose evaluation has objective `cost` and margin
    /// `margin_of(shape)` under each of `shapes` (and the hyperbox); for evaluations other than
    /// [`Evaluation`] (the run-time door's, for one).
    pub fn new(
        plan: &'a PlanResult,
        cost: f64,
        margin_of: impl Fn(TubeShape) -> Option<f64>,
        shapes: &[TubeShape],
        run: PlanRun,
    ) -> Self {
        Self {
            plan,
            cost,
            hyperbox_margin: margin_of(TubeShape::Hyperbox),
            margins: shapes.iter().map(|&s| (s, margin_of(s))).collect(),
            run,
        }
    }

    /// The summary of `plan` evaluated as `ev` under `shapes`.
    pub fn of<const NP: usize>(
        plan: &'a PlanResult,
        ev: &Evaluation<NP>,
        shapes: &[TubeShape],
        run: PlanRun,
    ) -> Self {
        Self::new(plan, ev.cost, |s| ev.margin_of(s), shapes, run)
    }

    /// The summary as JSON: `cost`, `feasible`, `violation`, `hyperbox_margin`, `margin` (per
    /// evaluated shape, by [`name`](TubeShape::name)), the budget spent (`iterations`,
    /// `rollouts`, `wall_s`), the run (`threads`, `tube`, `k` for a superquadric, `z` for a
    /// chance tube, `integrator`, `seed`), the scoring `path` and its `path_fallback`, `stop`,
    /// `restarts`, the plan as absolute-time monomials (`coefficients`, highest power first;
    /// `null` for B-splines with interior knots), its `control_points` and `knots`, and the
    /// `convergence` curve: per iteration `[rollouts, best feasible objective (null: none
    /// yet), wall s]`.
    pub fn to_json(&self) -> Value {
        let (plan, run) = (self.plan, &self.run);
        let margin: Map<String, Value> = self
            .margins
            .iter()
            .map(|&(s, m)| (s.name().to_string(), json!(m)))
            .collect();
        let mut v = json!({
            "cost": self.cost,
            "feasible": plan.feasible,
            "violation": plan.score.violation,
            "hyperbox_margin": self.hyperbox_margin,
            "margin": margin,
            "iterations": plan.iterations,
            "rollouts": plan.rollouts,
            "wall_s": plan.wall.as_secs_f64(),
            "threads": run.threads,
            "tube": run.shape.name(),
            "k": match run.shape {
                TubeShape::Superquadric { k } => Some(k),
                _ => None,
            },
            "integrator": format!("{:?}", run.integrator),
            "seed": run.seed,
            "path": plan.path.name(),
            "path_fallback": plan.fallback,
            "stop": format!("{:?}", plan.stop),
            "restarts": plan.restarts,
            "coefficients": plan.reference.to_monomials(),
            "control_points": plan.reference.control_points(),
            "knots": plan.reference.basis().knots(),
            "convergence": plan
                .history
                .iter()
                .map(|h| {
                    let best = h.best_objective.is_finite().then_some(h.best_objective);
                    json!([h.rollouts, best, h.elapsed_s])
                })
                .collect::<Vec<_>>(),
        });
        if let TubeShape::Gaussian { z } = run.shape {
            v["z"] = json!(z);
        }
        v
    }
}

/// The `mass` example's summary of a plan (`logs/mass.summary.json`), under the paper's box or
/// Gaussian parameters, which the Python package writes too.
#[derive(Debug, Clone)]
pub struct MassSummary<'a> {
    /// The plan's part.
    pub plan: PlanSummary<'a>,
    /// Control points per axis.
    pub control_points: usize,
    /// Its Monte Carlo check.
    pub montecarlo: &'a Report,
    /// The Monte Carlo seed.
    pub seed: u64,
    /// The second-order input bound, when computed.
    pub second_order: Option<&'a InputBound>,
    /// The certification, when the plan was certified.
    pub certification: Option<&'a Certification>,
    /// The Gaussian parameters, when the mass was planned under them (`--uncertainty
    /// gaussian`) instead of the paper's box.
    pub gaussian: Option<GaussianMass<'a>>,
}

/// The Gaussian parameters of a [`MassSummary`]: independent, mean the nominal, standard
/// deviation `sigma_relative` of it ([`mass::with_gaussian_parameters`]), planned under a
/// chance tube of `confidence`.
#[derive(Debug, Clone, Copy)]
pub struct GaussianMass<'a> {
    /// The uncertainty.
    pub uncertainty: &'a Uncertainty<2>,
    /// The standard deviations relative to the nominal.
    pub sigma_relative: f64,
    /// The chance tube's confidence `1 − ε`.
    pub confidence: f64,
    /// Whether the tube is joint over the trajectory (else per constraint).
    pub joint: bool,
    /// How the tube was chosen, in words.
    pub tube: &'a str,
}

impl MassSummary<'_> {
    /// The summary as JSON: `plan` ([`PlanSummary::to_json`] with `control_points_per_axis`
    /// and `coefficients_convention`), the `paper`'s costs (Ipopt on the superquadric and on
    /// the hyperbox, the certified optimum), `montecarlo`, `second_order` and `certification`;
    /// under Gaussian parameters `plan` (its objective `‖Π(t_f) Σ Π(t_f)ᵀ‖_F`), `uncertainty`
    /// and `montecarlo`.
    pub fn to_json(&self) -> Value {
        let mut plan = self.plan.to_json();
        plan["control_points_per_axis"] = json!(self.control_points);
        plan["coefficients_convention"] = json!(
            "per axis x, y, z: monomials in absolute time t in [0, 5] s, highest power first (null for B-splines with interior knots)"
        );
        if let Some(g) = &self.gaussian {
            plan["objective"] = json!("||Pi(tf) Sigma Pi(tf)'||_F");
            return json!({
                "plan": plan,
                "uncertainty": {
                    "kind": "gaussian",
                    "mean": g.uncertainty.nominal(),
                    "covariance": g.uncertainty.covariance(),
                    "sigma_relative": g.sigma_relative,
                    "confidence": g.confidence,
                    "epsilon": 1.0 - g.confidence,
                    "joint": g.joint,
                    "tube": g.tube,
                },
                "montecarlo": self.montecarlo.to_json(self.seed, false),
            });
        }
        json!({
            "plan": plan,
            "paper": {
                "ipopt_superquadric_k50": mass::PAPER_COST_SUPERQUADRIC,
                "ipopt_hyperbox": mass::PAPER_COST_HYPERBOX,
                "certified_optimum_hyperbox": mass::CERTIFIED_OPTIMUM_HYPERBOX,
            },
            "montecarlo": self.montecarlo.to_json(self.seed, false),
            "second_order": self.second_order.map(InputBound::to_json),
            "certification": self.certification.map(Certification::to_json),
        })
    }
}

/// The `quadrotor` example's summary of a flight through the forest
/// (`logs/quadrotor.summary.json`): the model with its controller in words (enough to
/// re-simulate the plan), the parameters, the bounds and trees, the plan and the straight
/// guess with their margins ([`quadrotor::forest_margins`]), and the Monte Carlo checks
/// without and with rotor saturation.
#[derive(Debug, Clone)]
pub struct QuadrotorSummary<'a> {
    /// The problem.
    pub problem: &'a ForestProblem,
    /// The task it was built from.
    pub forest: &'a Forest,
    /// The plan's part.
    pub plan: PlanSummary<'a>,
    /// The plan evaluated (its rollout with sensitivity).
    pub evaluation: &'a Evaluation<{ quadrotor::NP }>,
    /// The min-norm guess (the straight line) evaluated.
    pub guess: &'a Evaluation<{ quadrotor::NP }>,
    /// Monte Carlo without rotor saturation.
    pub montecarlo: &'a Report,
    /// Monte Carlo with the rotors saturated at their bounds.
    pub saturated: &'a Report,
    /// The Monte Carlo seed.
    pub seed: u64,
    /// The certification, when the plan was certified.
    pub certification: Option<&'a Certification>,
}

impl QuadrotorSummary<'_> {
    /// The summary as JSON: `model` (`mass`, `inertia`, `arm_length`, `c_tau_f`, `gains`,
    /// `attitude` and its measured `attitude_drift`, `integrator`, `dt`, `tf`,
    /// `desired_rates`, …), `parameters` (`[{name, nominal, delta}]`), `rotor_limits`,
    /// `altitude_limits`, `clearance`, `obstacles`, `plan` (`feasible`, `cost`,
    /// `hyperbox_margin` of the thrust tube, `obstacle_margin`, `coefficients`, `rollouts`,
    /// `wall_s`, and [`PlanSummary::to_json`] as `details`), `initial_guess` (`cost`,
    /// `hyperbox_margin`, `obstacle_margin`, `feasible`), `montecarlo` (with `samples`,
    /// `max_thrust`, `min_thrust`, `obstacle_hits`, `worst_penetration`, and the saturated
    /// run as `saturated_run`) and `certification`.
    pub fn to_json(&self) -> Value {
        let pb = self.problem;
        let sys = pb.system();
        let forest = self.forest;
        let result = self.plan.plan;
        let (thrust, clear) = quadrotor::forest_margins(pb, self.evaluation);
        let (thrust_guess, clear_guess) = quadrotor::forest_margins(pb, self.guess);
        let mut details = self.plan.to_json();
        details["obstacle_margin"] = json!(clear);
        details["coefficients_convention"] = json!(format!(
            "per flat output x, y, z, yaw: monomials in absolute time t in [0, {}] s, highest power first",
            forest.tf
        ));
        let mc = |rep: &Report, saturated: bool| {
            let mut v = rep.to_json(self.seed, saturated);
            v["samples"] = json!(rep.draws - rep.vertices);
            v["draws"] = json!(rep.draws);
            v["max_thrust"] = json!(rep.max_u);
            v["min_thrust"] = json!(rep.min_u);
            v["obstacle_hits"] = json!(rep.obstacle_hits);
            v["worst_penetration"] = json!(rep.worst_penetration);
            v["min_obstacle_distance"] = json!(rep.min_obstacle_distance);
            v
        };
        let mut montecarlo = mc(self.montecarlo, false);
        montecarlo["saturated_run"] = mc(self.saturated, true);
        let g = sys.gains;
        let hw = pb.uncertainty().half_width();
        json!({
            "model": {
                "mass": sys.nominal.mass,
                "inertia": sys.nominal.inertia,
                "arm_length": sys.nominal.arm_length,
                "c_tau_f": sys.nominal.c_tau_f,
                "gains": {"k_x": g.kx, "k_v": g.kv, "k_R": g.kr, "k_Omega": g.kw},
                "attitude": "unit quaternion (w, x, y, z), body to world; R = R_h(q)/|q|^2",
                "attitude_drift": quadrotor::attitude_drift(&self.evaluation.trajectory),
                "integrator": "rk4",
                "dt": forest.ts,
                "tf": forest.tf,
                "gravity": quadrotor::GRAVITY,
                "desired_rates": quadrotor::DESIRED_RATES,
                "start": forest.start,
                "goal": forest.goal,
            },
            "parameters": quadrotor::PARAMETER_NAMES
                .iter()
                .zip(sys.nominal.vector())
                .zip(hw)
                .map(|((name, nominal), delta)| json!({"name": name, "nominal": nominal, "delta": delta}))
                .collect::<Vec<_>>(),
            "rotor_limits": forest.rotor_limits,
            "altitude_limits": forest.altitude,
            "clearance": forest.clearance,
            "obstacles": forest.obstacles.iter().map(|o| o.to_json()).collect::<Vec<_>>(),
            "plan": {
                "feasible": result.feasible,
                "cost": self.evaluation.cost,
                "hyperbox_margin": thrust,
                "obstacle_margin": clear,
                "obstacle_margin_convention": "min over time and trees of the signed distance between the position tube (hyperbox) and the tree, less the clearance",
                "coefficients": result.reference.to_monomials(),
                "rollouts": result.rollouts,
                "wall_s": result.wall.as_secs_f64(),
                "details": details,
            },
            "initial_guess": {
                "cost": self.guess.cost,
                "hyperbox_margin": thrust_guess,
                "obstacle_margin": clear_guess,
                "feasible": self.guess.violation == 0.0,
            },
            "montecarlo": montecarlo,
            "certification": self.certification.map(Certification::to_json),
        })
    }
}
