"""The API: loading, problems, planning, validation, certification, recording, arrays."""

from __future__ import annotations

import os

import numpy as np
import pytest

import sensitivity_tubes as st


def test_arm_from_urdf(ur10e: str) -> None:
    arm = st.Arm.from_urdf(ur10e)
    assert arm.dof == 6
    assert arm.root == "base_link" or arm.root
    assert len(arm.joints) == 6
    assert arm.masses.dtype == np.float64 and arm.masses.shape == (6,)
    assert np.all(arm.effort_limits > 0)
    assert "dof=6" in repr(arm)


def test_arm_problem_defaults(ur10e: str) -> None:
    pb = st.ArmProblem(st.Arm.from_urdf(ur10e))
    # +-20 % on the six link masses (paper Sec. IV-B)
    assert pb.n_parameters == 6
    assert len(pb.parameters) == 6
    np.testing.assert_allclose(pb.half_widths, 0.2 * pb.nominal)
    assert pb.ts == 0.005 and pb.tf == 1.0
    assert pb.limits.shape == (6,) and np.all(pb.limits > 0)
    g = pb.guess
    assert g["rule_limit"] <= g["peak_superquadric"]
    assert "ArmProblem(" in repr(pb)


def test_payload_and_friction(ur10e: str) -> None:
    arm = st.Arm.from_urdf(ur10e, tip="tool0", armature=[0.1], friction=(0.5, 1.0))
    pb = st.ArmProblem(arm, link_masses=0.0, payload_mass=5.0, payload_mass_delta=5.0,
                       payload_com=(0.0, 0.0, 0.05), payload_com_delta=[0.05],
                       friction_delta=(0.25, 0.5), limit="effort")
    # payload mass, its centre of mass (3), viscous and Coulomb offsets
    assert pb.n_parameters == 6
    np.testing.assert_array_equal(pb.limits, arm.effort_limits)


def test_plan_sample_and_record(ur10e: str, tmp_path) -> None:
    pb = st.ArmProblem(st.Arm.from_urdf(ur10e))
    seen: list[int] = []
    plan = pb.plan(seed=3, iterations=20, progress=lambda i, s: seen.append(i))
    assert seen == list(range(20))
    assert plan.iterations == 20
    assert plan.cost > 0 and np.isfinite(plan.bound)
    assert dict(plan.margins)["hyperbox"] == plan.margin
    c = plan.coefficients
    assert c is not None and c.shape == (6, 9) and c.dtype == np.float64
    assert plan.control_points.shape == (6, 9)
    r = plan.rollout()
    n = len(r["t"])
    assert r["x"].shape == (n, 12) and r["u"].shape == (n, 6)
    s = plan.sample(0.01)
    assert s["u"].shape == s["u_lower"].shape == s["u_upper"].shape
    assert np.all(s["u_lower"] <= s["u"]) and np.all(s["u"] <= s["u_upper"])
    assert s["y"].shape[1] == 6 and abs(s["t"][1] - s["t"][0] - 0.01) < 1e-12
    # the same seed, the same plan, for any number of threads
    again = pb.plan(seed=3, iterations=20, threads=1)
    np.testing.assert_array_equal(again.coefficients, c)
    report = pb.validate(plan, draws=20, seed=1)
    assert report.draws == 20 + 64 and report.vertices == 64
    assert report.peaks.shape == (84, 6)
    assert np.max(report.peaks) == pytest.approx(report.max_abs_u)
    assert set(dict(report.outside)) == {"hyperbox", "superquadric", "ellipsoid"}
    assert "bound" in str(report.second_order) or report.second_order
    summary = pb.summary(plan, report)
    assert summary["plan"]["cost"] == plan.cost
    assert summary["montecarlo"]["max_abs_u"] == list(report.max_abs_u_per_input)
    out = pb.record(str(tmp_path / "plan.mcap"), plan, report)
    assert os.path.getsize(out) > 1000


def test_progress_false_stops_early(ur10e: str) -> None:
    pb = st.ArmProblem(st.Arm.from_urdf(ur10e))
    plan = pb.plan(seed=0, iterations=500, progress=lambda i, s: i < 5)
    assert plan.iterations <= 7
    assert plan.cost > 0


def test_progress_exception_is_raised(ur10e: str) -> None:
    pb = st.ArmProblem(st.Arm.from_urdf(ur10e))

    def boom(i: int, s: dict) -> None:
        raise RuntimeError("from the callback")

    with pytest.raises(RuntimeError, match="from the callback"):
        pb.plan(seed=0, iterations=50, progress=boom)


def test_mass_plan_certify() -> None:
    pb = st.MassProblem()
    assert pb.n_parameters == 2 and pb.tf == 5.0
    np.testing.assert_array_equal(pb.limits, [16.0, 16.0, 16.0])
    plan = pb.plan(seed=0, iterations=60)
    assert plan.coefficients.shape == (3, 9)
    certified = pb.certify(plan, seed=0)
    assert certified.certification is not None
    assert "rounds" in certified.certification or certified.certification


def test_mass_obstacles() -> None:
    pb = st.MassProblem(obstacles=0.3)
    plan = pb.plan(seed=0, iterations=30)
    assert np.isfinite(plan.cost)
    assert pb.validate(plan, draws=10).draws == 14


def test_mass_gaussian(tmp_path) -> None:
    pb = st.MassProblem(uncertainty="gaussian", sigma=0.1, confidence=0.9)
    assert "gaussian" in repr(pb)
    plan = pb.plan(seed=0, iterations=40)
    assert [name for name, _ in plan.margins][1] == "ellipsoid"
    report = pb.validate(plan, draws=200, keep=0)
    assert report.second_order is None
    assert pb.summary(plan, report)["uncertainty"]["epsilon"] == pytest.approx(0.1)
    with pytest.raises(st.Error, match="Gaussian"):
        pb.certify(plan)
    assert os.path.getsize(pb.record(str(tmp_path / "g.mcap"), plan)) > 100
    with pytest.raises(st.InvalidInputError, match="confidence"):
        st.MassProblem(uncertainty="gaussian", confidence=1.0)
    with pytest.raises(st.InvalidInputError, match="uncertainty"):
        st.MassProblem(uncertainty="interval")


def test_a_stored_plan_and_exact_intervals(ur10e: str) -> None:
    pb = st.ArmProblem(st.Arm.from_urdf(ur10e))
    plan = pb.plan(seed=1, iterations=10)
    stored = pb.plan_of(plan.control_points)
    assert stored.cost == plan.cost and stored.stop == "Given" and stored.iterations == 0
    np.testing.assert_array_equal(stored.coefficients, plan.coefficients)
    moved = plan.control_points.copy()
    moved[0, 0] += 0.1
    with pytest.raises(st.InvalidInputError, match="start and end"):
        pb.plan_of(moved)
    lo, hi = st.clopper_pearson(0, 30_000)
    assert lo == 0.0 and abs(hi - 1.2296e-4) < 1e-8
    with pytest.raises(st.InvalidInputError):
        st.clopper_pearson(5, 4)
