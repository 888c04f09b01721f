"""Validate a plan by Monte Carlo: the true closed loop at random parameter draws.

Plans the paper's UR10e motion (link masses ±20 %), then simulates the true closed loop at
2,000 random draws and the box's 64 vertices, once as planned and once with the torques
saturated at the limits, and draws each joint's per-draw peak torque against the limit and
the tube's worst case ``max(|u| + α)``.

    python python/examples/validate_plan.py          # writes logs/validate_plan.png
"""

from __future__ import annotations

import os
import sys

import numpy as np

import sensitivity_tubes as st
from sensitivity_tubes import plot


def main() -> int:
    os.makedirs("logs", exist_ok=True)
    arm = st.Arm.from_urdf("data/ur10e.urdf")
    pb = st.ArmProblem(arm, link_masses=0.2)
    plan = pb.plan(seed=0)
    print(plan)
    for saturate in (False, True):
        report = pb.validate(plan, draws=2000, seed=1, saturate=saturate)
        print(f"saturated at the limits: {saturate}")
        print(report.table())
        peaks = report.peaks  # draws x joints, numpy float64
        worst = np.max(peaks / report.limits, axis=0)
        print("  largest peak / limit per joint:", np.round(worst, 4))
    report = pb.validate(plan, draws=2000, seed=1)
    plot.peaks(report, plan, "logs/validate_plan.png",
               "UR10e, link masses ± 20 %: peak torque of 2,064 draws", names=arm.joints)
    print("plot: logs/validate_plan.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
