"""Plan a URDF arm's robust point-to-point motion, validate it and plot its torque tubes.

The Python twin of the Rust ``arm`` example, with its flags and defaults: the same problem
and seed give the same plan, bit for bit, and the same ``logs/arm.summary.json``. It also
draws the torque tubes ``u ± α`` of every joint against the limits to a PNG.

    python python/examples/plan_arm.py --urdf data/ur10e.urdf --seed 1
    # the UR10e carrying an unknown payload of 0-10 kg, centre of mass known to +-5 cm
    python python/examples/plan_arm.py --urdf data/ur10e.urdf --tip tool0 --link-masses 0 \
        --payload-mass 5 --payload-mass-delta 5 --payload-com 0,0,0.05 \
        --payload-com-delta 0.05 --limit effort --armature 0.1
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from typing import Optional, Union

import sensitivity_tubes as st
from sensitivity_tubes import plot


def floats(text: str) -> list[float]:
    return [float(v) for v in text.split(",")]


def fraction(text: str) -> float:
    """``20%`` or ``0.2``."""
    t = text.strip()
    return float(t[:-1]) / 100.0 if t.endswith("%") else float(t)


def arguments(argv: Optional[list[str]] = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--urdf", default="data/ur10e.urdf", help="the URDF file")
    p.add_argument("--root", help="root link (default: the URDF's root)")
    p.add_argument("--tip", help="tip link (default: the only leaf below the root)")
    p.add_argument("--q0", type=floats, help="start configuration, comma separated (rad or m)")
    p.add_argument("--qf", type=floats, help="goal (default: the start, joint 1 turned by pi/2)")
    p.add_argument("--tf", type=float, help="duration (s; default 1 s, 1.5 s for seven joints)")
    p.add_argument("--ts", type=float, default=0.005, help="time step (s)")
    p.add_argument("--integrator", default="euler", help="euler (the paper's) or rk4")
    p.add_argument("--link-masses", type=fraction, default=0.2,
                   help="relative uncertainty of every link mass, 20%% or 0.2")
    p.add_argument("--payload-mass", type=float, default=0.0, help="payload at the tip (kg)")
    p.add_argument("--payload-mass-delta", type=float, default=0.0,
                   help="half-width of the payload mass (kg)")
    p.add_argument("--payload-com", type=floats, default=[0.0, 0.0, 0.0],
                   help="payload centre of mass in the tip frame (m)")
    p.add_argument("--payload-com-delta", type=floats, default=[0.0],
                   help="half-width of the centre of mass per axis (m; one value or x,y,z)")
    p.add_argument("--payload-cylinder", type=floats, default=[0.05, 0.1],
                   help="payload shape: a solid cylinder radius,height (m)")
    p.add_argument("--friction", type=floats,
                   help="nominal friction on every joint: viscous (Nm s/rad),Coulomb (Nm)")
    p.add_argument("--friction-delta", type=floats, default=[0.0, 0.0],
                   help="half-widths of the friction: viscous,Coulomb")
    p.add_argument("--friction-per-joint", action="store_true",
                   help="one uncertain friction pair per joint")
    p.add_argument("--armature", type=floats, default=[0.0],
                   help="armature (kg m^2), one value or one per joint")
    p.add_argument("--limit", default="rule",
                   help="torque limits: rule, effort, a number or one per joint (Nm)")
    p.add_argument("--objective", default="kernel", help="kernel or min-bound")
    p.add_argument("--joint-limits", action="store_true",
                   help="keep the position and velocity tubes within the URDF's joint limits")
    p.add_argument("--samples", type=int, default=32, help="candidates per iteration")
    p.add_argument("--iterations", type=int, default=1300, help="iteration budget")
    p.add_argument("--sigma0", type=float, help="initial exploration (rad)")
    p.add_argument("--seed", type=int, default=0, help="seed of the planner and the Monte Carlo")
    p.add_argument("--path", default="auto", help="scoring path (every path is exact)")
    p.add_argument("--mc", type=int, default=500, help="random Monte Carlo draws")
    p.add_argument("--threads", type=int, default=0, help="worker threads (0: all cores)")
    p.add_argument("--certify", action="store_true", help="certify the plan after planning")
    p.add_argument("--summary", default="logs/arm.summary.json", help="summary JSON path")
    p.add_argument("--png", default="logs/arm.torque_tubes.png", help="torque-tube plot")
    p.add_argument("--out", default="logs/arm.mcap", help="MCAP log path")
    p.add_argument("--no-log", action="store_true", help="do not write the MCAP log")
    return p.parse_args(argv)


def limit_argument(text: str) -> Union[str, float, list[float]]:
    if text in ("rule", "effort"):
        return text
    values = floats(text)
    return values[0] if len(values) == 1 else values


def main(argv: Optional[list[str]] = None) -> int:
    a = arguments(argv)
    try:
        arm = st.Arm.from_urdf(a.urdf, root=a.root, tip=a.tip, armature=a.armature,
                               friction=tuple(a.friction) if a.friction else None)
        pb = st.ArmProblem(
            arm,
            link_masses=a.link_masses,
            payload_mass=a.payload_mass,
            payload_mass_delta=a.payload_mass_delta,
            payload_com=tuple(a.payload_com),
            payload_com_delta=a.payload_com_delta,
            payload_cylinder=tuple(a.payload_cylinder),
            friction_delta=tuple(a.friction_delta),
            friction_per_joint=a.friction_per_joint,
            q0=a.q0,
            qf=a.qf,
            tf=a.tf,
            ts=a.ts,
            integrator=a.integrator,
            limit=limit_argument(a.limit),
            joint_limits=a.joint_limits,
            objective=a.objective,
        )
    except st.Error as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(pb)
    print("uncertain:", ", ".join(pb.parameters))
    print("torque limits:", [round(float(v), 4) for v in pb.limits], "Nm")

    def progress(iteration: int, stats: dict) -> bool:
        if iteration % 100 == 0:
            print(f"  iteration {iteration:5d}: best {stats['best_objective']:.7f}, "
                  f"feasible {100 * stats['feasible_fraction']:.0f} %")
        return True

    plan = pb.plan(seed=a.seed, threads=a.threads, samples=a.samples, iterations=a.iterations,
                   sigma0=a.sigma0, path=a.path, progress=progress)
    if a.certify:
        plan = pb.certify(plan, seed=a.seed, threads=a.threads)
    print(plan)
    report = pb.validate(plan, draws=a.mc, seed=a.seed, keep=0 if a.no_log else 10,
                         threads=a.threads)
    print(report.table())

    for path in (a.summary, a.png):
        os.makedirs(os.path.dirname(path) or ".", exist_ok=True)
    with open(a.summary, "w") as f:
        json.dump(pb.summary(plan, report), f, indent=2)
    print("summary:", a.summary)
    plot.input_tubes(plan, list(report.limits), a.png,
                     f"{arm.name}: torque tubes (hyperbox, {pb.n_parameters} parameters)",
                     names=arm.joints)
    print("plot:", a.png)
    if not a.no_log:
        print("log:", pb.record(a.out, plan, report))
    return 0


if __name__ == "__main__":
    sys.exit(main())
