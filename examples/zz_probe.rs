use sensitivity_tubes::planner::{NoObserver, Planner, PlannerConfig};
use sensitivity_tubes::systems::ur::UrProblem;
use sensitivity_tubes::Integrator;
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let sigma: f64 = a[1].parse().unwrap();
    let k: usize = a[2].parse().unwrap();
    let its: usize = a[3].parse().unwrap();
    let pen: f64 = a[4].parse().unwrap();
    let ts: f64 = a.get(5).map(|s| s.parse().unwrap()).unwrap_or(0.005);
    let mut pb = UrProblem::ur10e(Integrator::Euler).unwrap();
    pb.grid = sensitivity_tubes::Grid::new(Integrator::Euler, ts, 1.0).unwrap();
    pb.limits = vec![47.84; 6];
    if a.len() > 6 { pb.objective = sensitivity_tubes::Objective::TubePeak; pb.limits = vec![f64::INFINITY; 6]; }
    let cfg = PlannerConfig { samples: k, max_iterations: its, sigma0: sigma, penalty: pen, stall_iterations: 0, ..Default::default() };
    let mut p = Planner::new(&pb, cfg).unwrap();
    let r = p.optimise(&mut NoObserver).unwrap();
    for h in r.history.iter().step_by(its / 10) {
        println!("it {:4} best {:.5} feas {:.2} sigma {:.2e} meancost {:.3}", h.iteration, h.best_objective, h.feasible_fraction, h.sigma, h.mean_cost);
    }
    println!("final {:.6} feasible {} wall {:.1}", r.score.objective, r.feasible, r.wall.as_secs_f64());
}
