"""Errors are exceptions of the package, bad input a ValueError, with the core's messages."""

from __future__ import annotations

import pytest

import sensitivity_tubes as st


def test_hierarchy() -> None:
    assert issubclass(st.InvalidInputError, st.Error)
    assert issubclass(st.InvalidInputError, ValueError)
    assert issubclass(st.DivergedError, st.Error)
    assert issubclass(st.UrdfNotFoundError, FileNotFoundError)
    assert st.errors.Error is st.Error


def test_missing_urdf() -> None:
    with pytest.raises(st.UrdfNotFoundError):
        st.Arm.from_urdf("no/such/robot.urdf")


def test_unknown_tip(ur10e: str) -> None:
    with pytest.raises(st.InvalidInputError, match="nowhere"):
        st.Arm.from_urdf(ur10e, tip="nowhere")


@pytest.mark.parametrize(
    "kwargs, words",
    [
        ({"link_masses": 1.5}, "link masses"),
        ({"link_masses": float("nan")}, "link masses"),
        ({"payload_mass": -1.0}, "payload_mass"),
        ({"payload_mass": 1.0, "payload_mass_delta": 2.0}, "payload_mass_delta"),
        ({"payload_com_delta": [0.1]}, "payload"),
        ({"payload_com_delta": [0.1, 0.2]}, "payload_com_delta"),
        ({"ts": 0.0}, "ts"),
        ({"tf": -1.0}, "tf"),
        ({"q0": [0.0, 1.0]}, "6"),
        ({"integrator": "leapfrog"}, "integrator"),
        ({"limit": "loose"}, "limit"),
        ({"limit": [1.0, 2.0]}, "6"),
        ({"limit": -3.0}, "limit"),
        ({"objective": "fast"}, "objective"),
        ({"friction_delta": (1.0, 0.0)}, "friction"),
        ({"link_masses": 0.0}, "uncertain"),
    ],
)
def test_bad_problem(ur10e: str, kwargs: dict, words: str) -> None:
    arm = st.Arm.from_urdf(ur10e)
    with pytest.raises(ValueError, match=f"(?i){words}") as e:
        st.ArmProblem(arm, **kwargs)
    assert isinstance(e.value, st.InvalidInputError)


def test_bad_plan_settings(ur10e: str) -> None:
    pb = st.ArmProblem(st.Arm.from_urdf(ur10e))
    for kwargs in ({"samples": 0}, {"iterations": 0}, {"sigma0": -1.0}, {"path": "warp"},
                   {"time_budget": 0.0}, {"threads": 10**6}):
        with pytest.raises(st.InvalidInputError):
            pb.plan(**kwargs)


def test_bad_sample_period(ur10e: str) -> None:
    pb = st.ArmProblem(st.Arm.from_urdf(ur10e))
    plan = pb.plan(iterations=2)
    with pytest.raises(st.InvalidInputError):
        plan.sample(0.0123)


def test_bad_mass() -> None:
    with pytest.raises(st.InvalidInputError):
        st.MassProblem(control_points=3)
    with pytest.raises(st.InvalidInputError):
        st.MassProblem(obstacles=-1.0)
    with pytest.raises(st.InvalidInputError):
        st.MassProblem(k=0.5)


def test_type_errors_stay_type_errors(ur10e: str) -> None:
    with pytest.raises(TypeError):
        st.ArmProblem("not an arm")  # type: ignore[arg-type]
    with pytest.raises(TypeError):
        st.ArmProblem(st.Arm.from_urdf(ur10e), 0.2)  # type: ignore[misc]
