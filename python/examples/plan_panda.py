"""The Franka Panda from its URDF: uncertain viscous friction, within its joint limits.

Seven joints; nominal friction 0.5 Nm s/rad and 1 Nm on every joint, the viscous one known to
±0.25 Nm s/rad; armature 0.1 kg m²; the URDF's effort limits on the torques and its position
and speed limits on the state tubes. The plan is exported as the controller executes it.

    python python/examples/plan_panda.py             # writes logs/panda.png, logs/panda_plan.npz
"""

from __future__ import annotations

import os
import sys

import numpy as np

import sensitivity_tubes as st
from sensitivity_tubes import plot


def main() -> int:
    os.makedirs("logs", exist_ok=True)
    arm = st.Arm.from_urdf("data/panda.urdf", armature=[0.1], friction=(0.5, 1.0))
    pb = st.ArmProblem(arm, link_masses=0.0, friction_delta=(0.25, 0.0), limit="effort",
                       joint_limits=True)
    print(pb)
    plan = pb.plan(seed=0)
    print(plan)
    print(pb.validate(plan).table())
    s = plan.sample(0.01)  # every 10 ms: reference q, qd, qdd, torque and its tube
    arrays = {k: v for k, v in s.items() if isinstance(v, np.ndarray)}
    np.savez("logs/panda_plan.npz", allow_pickle=False, **arrays)
    plot.input_tubes(plan, list(pb.limits), "logs/panda.png",
                     "Panda, viscous friction ± 0.25 Nm s/rad, joint limits: torque tubes",
                     names=arm.joints)
    print("plot: logs/panda.png, plan: logs/panda_plan.npz")
    return 0


if __name__ == "__main__":
    sys.exit(main())
