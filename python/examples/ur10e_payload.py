"""The UR10e carrying an unknown payload: plan a motion that works for all of it, and plot it.

The payload weighs 0 to 10 kg (5 ± 5 kg) and its centre of mass is known to ±5 cm on each
axis; the torque limits are the URDF's efforts, the motor armature 0.1 kg m². The plan keeps
the torque tubes ``u ± α`` (paper eq. 8) inside the limits for every payload in that box, to
first order; the Monte Carlo check simulates the true closed loop at random payloads.

    python python/examples/ur10e_payload.py          # writes logs/ur10e_payload.png
"""

from __future__ import annotations

import os
import sys

import sensitivity_tubes as st
from sensitivity_tubes import plot


def main() -> int:
    os.makedirs("logs", exist_ok=True)
    arm = st.Arm.from_urdf("data/ur10e.urdf", tip="tool0", armature=[0.1])
    pb = st.ArmProblem(
        arm,
        link_masses=0.0,  # the arm's own masses are known
        payload_mass=5.0,
        payload_mass_delta=5.0,  # kg
        payload_com=(0.0, 0.0, 0.05),
        payload_com_delta=[0.05],  # m, on each axis
        limit="effort",
    )
    print(pb)
    print("uncertain:", ", ".join(pb.parameters))
    plan = pb.plan(seed=0)
    print(plan)
    report = pb.validate(plan, draws=500)
    print(report.table())
    plot.input_tubes(plan, list(report.limits), "logs/ur10e_payload.png",
                     "UR10e, payload 5 ± 5 kg, CoM ± 5 cm: torque tubes", names=arm.joints)
    print("plot: logs/ur10e_payload.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
