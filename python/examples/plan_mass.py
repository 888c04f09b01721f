"""Plan the paper's 3D point mass (Sec. IV-A) and validate the plan by Monte Carlo.

The Python twin of the Rust ``mass`` example with the box uncertainty: the same seed gives
the same plan, bit for bit, and the same ``logs/mass.summary.json``, under the box or
(``--uncertainty gaussian``) under Gaussian parameters with a chance tube.

    python python/examples/plan_mass.py --seed 0
    python python/examples/plan_mass.py --obstacles 0.3     # past two spheres (mass_obstacles)
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from typing import Optional

import sensitivity_tubes as st


def main(argv: Optional[list[str]] = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--control-points", type=int, default=9, help="control points per axis")
    p.add_argument("--integrator", default="euler", help="euler (the paper's) or rk4")
    p.add_argument("--samples", type=int, default=64, help="candidates per iteration")
    p.add_argument("--iterations", type=int, default=600, help="iteration budget")
    p.add_argument("--sigma0", type=float, default=0.3, help="initial exploration (m)")
    p.add_argument("--seed", type=int, default=0, help="seed of the planner and the Monte Carlo")
    p.add_argument("--path", default="auto", help="scoring path (every path is exact)")
    p.add_argument("--k", type=float, default=50.0, help="order of the superquadric tube")
    p.add_argument("--obstacles", type=float, help="radius (m) of two spheres on the way")
    p.add_argument("--uncertainty", default="box",
                   help="box (the paper's +-25 %%) or gaussian (independent, sigma of nominal)")
    p.add_argument("--sigma", type=float, default=0.1,
                   help="with gaussian: standard deviation relative to the nominal")
    p.add_argument("--confidence", type=float, default=0.95,
                   help="with gaussian: confidence of the chance tube")
    p.add_argument("--joint", action="store_true",
                   help="with gaussian: the chance tube joint over the trajectory")
    p.add_argument("--mc", type=int, help="random Monte Carlo draws (100; 2,000 for gaussian)")
    p.add_argument("--threads", type=int, default=0, help="worker threads (0: all cores)")
    p.add_argument("--certify", action="store_true", help="certify the plan after planning")
    p.add_argument("--summary", default="logs/mass.summary.json", help="summary JSON path")
    p.add_argument("--out", default="logs/mass.mcap", help="MCAP log path")
    p.add_argument("--no-log", action="store_true", help="do not write the MCAP log")
    a = p.parse_args(argv)
    try:
        pb = st.MassProblem(control_points=a.control_points, integrator=a.integrator,
                            obstacles=a.obstacles, k=a.k, uncertainty=a.uncertainty,
                            sigma=a.sigma, confidence=a.confidence, joint=a.joint)
        plan = pb.plan(seed=a.seed, threads=a.threads, samples=a.samples,
                       iterations=a.iterations, sigma0=a.sigma0, path=a.path)
    except st.Error as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    if a.certify:
        plan = pb.certify(plan, seed=a.seed, threads=a.threads)
    print(pb)
    print(plan)
    gaussian = a.uncertainty == "gaussian"
    report = pb.validate(plan, draws=a.mc, seed=a.seed, keep=0 if a.no_log or gaussian else 10,
                         threads=a.threads)
    print(report.table())
    os.makedirs(os.path.dirname(a.summary) or ".", exist_ok=True)
    with open(a.summary, "w") as f:
        json.dump(pb.summary(plan, report), f, indent=2)
    print("summary:", a.summary)
    if not a.no_log:
        print("log:", pb.record(a.out, plan, report))
    return 0


if __name__ == "__main__":
    sys.exit(main())
