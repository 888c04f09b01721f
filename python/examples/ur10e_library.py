"""Write a random UR10e motion library for `python -m sensitivity_tubes.batch plan`.

Every motion starts at the paper's start and ends at a goal drawn uniformly inside the URDF's
joint limits, at most `--reach` rad from the start on each joint, in `--tf` s, with the
link masses uncertain by ±20 % and the paper's torque-limit rule; the draw is seeded, so the
same flags write the same library.

    python python/examples/ur10e_library.py --motions 64 --out logs/ur10e_library.jsonl
    python -m sensitivity_tubes.batch plan logs/ur10e_library.jsonl --out logs/ur10e_library
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from typing import Optional

import numpy as np

import sensitivity_tubes as st

UR_Q0 = [0.0, -0.6 * np.pi, 0.6 * np.pi, -0.5 * np.pi, -0.5 * np.pi, 0.0]


def main(argv: Optional[list[str]] = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--motions", type=int, default=64, help="motions in the library")
    p.add_argument("--out", default="logs/ur10e_library.jsonl", help="the JSON Lines file")
    p.add_argument("--urdf", default="data/ur10e.urdf", help="the UR10e's URDF")
    p.add_argument("--reach", type=float, default=1.0, help="largest joint move (rad)")
    p.add_argument("--tf", type=float, default=1.0, help="duration of each motion (s)")
    p.add_argument("--iterations", type=int, help="planner budget per motion (default 1,300)")
    p.add_argument("--mc-draws", type=int, default=500, help="Monte Carlo draws per motion")
    p.add_argument("--seed", type=int, default=0, help="seed of the goals and the plans")
    a = p.parse_args(argv)
    if a.motions < 1 or not a.reach > 0:
        print("error: --motions must be at least 1 and --reach positive", file=sys.stderr)
        return 2
    lower, upper = st.Arm.from_urdf(a.urdf).position_limits
    rng = np.random.default_rng(a.seed)
    q0 = np.array(UR_Q0)
    lo, hi = np.maximum(lower, q0 - a.reach), np.minimum(upper, q0 + a.reach)
    os.makedirs(os.path.dirname(a.out) or ".", exist_ok=True)
    with open(a.out, "w") as f:
        for i in range(a.motions):
            qf = rng.uniform(lo, hi)
            line = {
                "id": f"ur10e-{i:05d}",
                "urdf": a.urdf,
                "q0": UR_Q0,
                "qf": [float(v) for v in qf],
                "tf": a.tf,
                "uncertainty": {"link_masses": 0.2},
                "limit": "rule",
                "seed": a.seed,
                "mc_draws": a.mc_draws,
            }
            if a.iterations:
                line["iterations"] = a.iterations
            f.write(json.dumps(line) + "\n")
    print(f"{a.motions} motions: {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
