//! The online examples' shared flags and printing (`mpc_mass`, `mpc_ur10e`); the comparison
//! itself is the library's (`eval::harness::run_modes`, `record::online::record_mpc`).

use super::*;
use sensitivity_tubes::eval::harness::ModeSummary;
use sensitivity_tubes::eval::harness::{
    Comparison, HarnessConfig, ModeRows, OfflinePlans, run_modes,
};
use sensitivity_tubes::online::{Constraints, MpcSettings};
use sensitivity_tubes::record::online::{MpcDrawing, record_mpc};

/// The three modes side by side.
pub fn print_modes<const NP: usize>(rows: &ModeRows<NP>, unit: &str) {
    let obstacles = rows.runs.iter().any(|r| r.summary.obstacles);
    let cell = |f: &dyn Fn(&ModeSummary) -> String| {
        rows.runs
            .iter()
            // a space before each cell: wide cells stay apart
            .map(|r| format!(" {:>15}", f(&r.summary)))
            .collect::<String>()
    };
    println!(
        "{:<34}{}",
        "",
        rows.runs
            .iter()
            .map(|r| format!(" {:>15}", r.mode.name()))
            .collect::<String>()
    );
    println!("{:<34}{}", "plants", cell(&|s| s.plants.to_string()));
    println!(
        "{:<34}{}",
        "over the input limit (no sat.)",
        cell(&|s| s.limit_violations.to_string())
    );
    println!(
        "{:<34}{}",
        format!("worst excess ({unit})"),
        cell(&|s| format!("{:.4}", s.worst_limit_excess))
    );
    if obstacles {
        println!(
            "{:<34}{}",
            "obstacle hits",
            cell(&|s| s.obstacle_hits.to_string())
        );
        println!(
            "{:<34}{}",
            "deepest penetration (m)",
            cell(&|s| format!("{:.2e}", s.worst_penetration))
        );
    }
    println!(
        "{:<34}{}",
        "final error median / max",
        cell(&|s| format!("{:.1e}/{:.1e}", s.final_error.0, s.final_error.1))
    );
    println!(
        "{:<34}{}",
        "executed cost median",
        cell(&|s| format!("{:.4e}", s.cost.0))
    );
    println!(
        "{:<34}{}",
        "cycle ms p50 / p99 / max",
        cell(&|s| if s.cycles == 0 {
            "-".into()
        } else {
            format!(
                "{:.1}/{:.1}/{:.1}",
                s.cycle_ms.0, s.cycle_ms.1, s.cycle_ms.2
            )
        })
    );
    println!(
        "{:<34}{}",
        "rollouts per cycle p50 (/ p1 / min)",
        cell(&|s| match (s.cycles, s.deadline) {
            (0, _) => "-".into(),
            (_, None) => format!("{:.0}", s.rollouts_per_cycle),
            (_, Some(_)) => format!(
                "{:.0}/{:.0}/{:.0}",
                s.rollouts_per_cycle, s.rollouts_p1_min.0, s.rollouts_p1_min.1
            ),
        })
    );
    println!("{:<34}{}", "cycles", cell(&|s| s.cycles.to_string()));
    println!(
        "{:<34}{}",
        "misses / kept previous (guard)",
        cell(&|s| format!(
            "{}/{} ({})",
            s.deadline_misses, s.kept_previous, s.guard_rejected
        ))
    );
}

/// `--live`: serve the recording over the Foxglove WebSocket protocol on loopback (needs the
/// crate's `live` feature).
pub fn serve_live(
    rec: &mut sensitivity_tubes::record::Recorder,
    port: u16,
) -> Result<(), Box<dyn std::error::Error>> {
    #[cfg(feature = "live")]
    {
        let addr = rec.serve_live("127.0.0.1", port)?;
        println!("live: Foxglove → Open connection → Foxglove WebSocket → ws://{addr}");
        Ok(())
    }
    #[cfg(not(feature = "live"))]
    {
        let _ = (rec, port);
        Err(
            "--live needs the `live` feature: cargo run --release --features live --example ..."
                .into(),
        )
    }
}

/// Print what [`offline_plans`](sensitivity_tubes::eval::harness::offline_plans) made, with its
/// wall times; `unit`: the inputs' unit.
pub fn print_offline(plans: &OfflinePlans, unit: &str) {
    // the robust plan as planned, before any certification
    let robust = plans.first_order.as_ref().unwrap_or(&plans.robust);
    let nominal = &plans.nominal;
    println!(
        "offline plans ({:.1} s): robust cost {:.4e} feasible {}, nominal cost {:.4e} feasible {}",
        plans.planning_wall.as_secs_f64(),
        robust.score.objective,
        robust.feasible,
        nominal.score.objective,
        nominal.feasible
    );
    if let (Some(c), Some(wall)) = (&plans.certification, plans.certification_wall) {
        print!("({:.1} s) ", wall.as_secs_f64());
        print_certification(c, unit);
    }
}

/// [`run_modes`] of `comparison`, printing each mode's wall time and, with `rec`, recording
/// the shown plant of each mode as `drawing` draws it.
pub fn run_and_record<Sys: sensitivity_tubes::ClosedLoop<NP> + Clone + Send, const NP: usize>(
    comparison: &Comparison<'_, Sys, NP>,
    mut rec: Option<&mut sensitivity_tubes::record::Recorder>,
    drawing: &MpcDrawing<'_, NP>,
) -> Result<ModeRows<NP>, sensitivity_tubes::Error> {
    run_modes(comparison, |run| {
        println!("{:<8} {:.1} s", run.mode.name(), run.wall.as_secs_f64());
        match (rec.as_deref_mut(), &run.shown) {
            (Some(r), Some(o)) => record_mpc(r, run.mode, o, comparison.config, drawing),
            _ => Ok(()),
        }
    })
}

/// The options both online examples share (`#[command(flatten)]` into their `Args`).
#[derive(clap::Args)]
pub struct OnlineArgs {
    /// Plants run at once, each on one core with its own planner (1: one plant at a time,
    /// the planner on every core).
    #[arg(long, default_value_t = 1)]
    pub plant_threads: usize,
    /// Start each cycle from the total sensitivity since t = 0 (nominal loop on the executed
    /// references) instead of from zero at the measured state.
    #[arg(long)]
    pub carry_sensitivity: bool,
    /// Weight of the cycles' terminal goal cost on the nominal rollout from the measured
    /// state, `w ‖y(t_e) − y_e‖²` beside the kernel (0: none).
    #[arg(long, default_value_t = 1.0)]
    pub goal_weight: f64,
    /// Take every cycle's best feasible plan, even when it is worse than the reference in
    /// force on the rest of the motion (no switch guard).
    #[arg(long)]
    pub unguarded: bool,
    /// Deadline mode: every cycle ends within D ms of its start (prediction, planning, the
    /// plan's checks), sampling as many iterations as fit (--iterations no longer caps them);
    /// the best candidate that passes the checks is used, else the reference in force is kept.
    /// Without it each cycle has the fixed budget --samples x --iterations (deterministic).
    #[arg(long)]
    pub deadline_ms: Option<f64>,
    /// Seed of the plans, the plants and the cycles.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Worker threads (0: all cores).
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// Do not write the MCAP log.
    #[arg(long)]
    pub no_log: bool,
    /// Also serve the log's topics live over the Foxglove WebSocket protocol on loopback
    /// while the example runs (build with `--features live`).
    #[arg(long)]
    pub live: bool,
    /// Port of the live view.
    #[arg(long, default_value_t = 8765)]
    pub port: u16,
    /// Keep the live view up this long after the run (s).
    #[arg(long, default_value_t = 0.0)]
    pub live_hold: f64,
}

/// One cycle's budget and horizon, as each online example sets them.
pub struct CycleArgs {
    /// Replanning period `T_r` (s).
    pub period: f64,
    /// Planning window (s; 0: the whole remaining motion).
    pub window: f64,
    /// Candidates per iteration.
    pub samples: usize,
    /// Iterations per cycle.
    pub iterations: usize,
    /// Exploration scale around the warm start.
    pub sigma: f64,
    /// No replanning once less than this remains of the motion (s).
    pub min_horizon: f64,
}

impl OnlineArgs {
    /// The harness's configuration: `cycle`'s budget and horizon, these options, the tube
    /// cycles' `back_off`, the goal and the final error on `output_states`; no obstacles, no
    /// disturbance, no saturation, no plans kept.
    pub fn config<const NP: usize>(
        &self,
        cycle: &CycleArgs,
        output_states: Vec<usize>,
        back_off: Vec<f64>,
    ) -> HarnessConfig<NP> {
        let iterations = if self.deadline_ms.is_some() {
            0
        } else {
            cycle.iterations
        };
        let controller = MpcSettings {
            period: cycle.period,
            planner: MpcSettings::cycle_planner(cycle.samples, iterations, cycle.sigma),
            min_horizon: cycle.min_horizon,
            window: (cycle.window > 0.0).then_some(cycle.window),
            constraints: Constraints::Tube,
            carry_sensitivity: self.carry_sensitivity,
            back_off,
            back_off_lower: vec![],
            goal_states: output_states,
            goal_weight: self.goal_weight,
            guard_switch: !self.unguarded,
            deadline: self.deadline_ms.map(|d| d * 1e-3),
        };
        HarnessConfig {
            plant_threads: self.plant_threads,
            ..HarnessConfig::new(controller)
        }
    }

    /// The recorder of `out` (none with `--no-log` unless live), serving it live with
    /// `--live`.
    pub fn recorder(
        &self,
        out: &str,
    ) -> Result<Option<sensitivity_tubes::record::Recorder>, Box<dyn std::error::Error>> {
        let mut rec = recorder(out, self.no_log && !self.live)?;
        if self.live {
            serve_live(rec.as_mut().ok_or("--live needs the log")?, self.port)?;
        }
        Ok(rec)
    }

    /// The summary keys both examples write, `extra`'s keys merged in.
    pub fn summary(
        &self,
        cycle: &CycleArgs,
        limit: f64,
        threads: usize,
        plans: &OfflinePlans,
        modes: &Value,
        extra: Value,
    ) -> Value {
        let mut v = json!({
            "period_s": cycle.period,
            "limit": limit,
            "seed": self.seed,
            "threads": threads,
            "plant_threads": self.plant_threads,
            "window_s": if cycle.window > 0.0 { json!(cycle.window) } else { Value::Null },
            "min_horizon_s": cycle.min_horizon,
            "sensitivity_at_switch": if self.carry_sensitivity { "carried over" } else { "zero" },
            "goal_weight": self.goal_weight,
            "guard_switch": !self.unguarded,
            "deadline_ms": self.deadline_ms,
            "certification": plans.certification.as_ref().map(sensitivity_tubes::eval::certify::Certification::to_json),
            "offline": modes["offline"],
            "nominal": modes["nominal"],
            "tube": modes["tube"],
        });
        if let (Some(m), Value::Object(e)) = (v.as_object_mut(), extra) {
            m.extend(e);
        }
        v
    }

    /// Keep the live view up for `--live-hold`, then close the log (printing where it is).
    pub fn finish(
        &self,
        rec: Option<sensitivity_tubes::record::Recorder>,
    ) -> Result<(), Box<dyn std::error::Error>> {
        if self.live && self.live_hold > 0.0 {
            std::thread::sleep(std::time::Duration::from_secs_f64(self.live_hold));
        }
        if let Some(r) = rec.filter(|_| !self.no_log) {
            let done = r.finish()?;
            println!("log: {} ({} messages)", done.path.display(), done.total());
        }
        Ok(())
    }
}
