"""Robust motion planning with sensitivity tubes, from Python.

A thin typed layer over the Rust crate ``sensitivity_tubes``: every number is computed by the
crate (the same plans, bit for bit, as its ``arm`` and ``mass`` examples), with numpy
``float64`` arrays in and out. The GIL is released while the core works; Ctrl-C stops a plan
within one iteration and raises :class:`KeyboardInterrupt`.

The pipeline::

    import sensitivity_tubes as st

    arm = st.Arm.from_urdf("data/ur10e.urdf")          # the chain root -> tip
    pb = st.ArmProblem(arm, link_masses=0.2)            # +-20 % on every link mass (paper eq. 2)
    plan = pb.plan(seed=0)                              # MPPI on the exact hyperbox tube (eq. 8)
    report = pb.validate(plan)                          # Monte Carlo on the true closed loop
    pb.record("logs/arm.mcap", plan, report)            # for Foxglove

Python drives the shipped systems (URDF arms, the paper's 3D mass). A system of your own is
written in Rust (``docs/guide.md`` in the repository): a closed loop in Python would run at
Python speed inside the rollout loop, thousands of times slower.
"""

from __future__ import annotations

from . import errors
from ._core import Arm, ArmProblem, MassProblem, MonteCarloReport, Plan, Problem, clopper_pearson
from .errors import DivergedError, Error, InvalidInputError, UrdfNotFoundError

__all__ = [
    "Arm",
    "ArmProblem",
    "MassProblem",
    "MonteCarloReport",
    "Plan",
    "Problem",
    "clopper_pearson",
    "errors",
    "Error",
    "InvalidInputError",
    "DivergedError",
    "UrdfNotFoundError",
]
