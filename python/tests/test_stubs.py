"""The type stubs match the module (mypy's stubtest) and the docstrings carry units."""

from __future__ import annotations

import subprocess
import sys

import sensitivity_tubes as st


def test_stubtest() -> None:
    r = subprocess.run([sys.executable, "-m", "mypy.stubtest", "sensitivity_tubes"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr


def test_docstrings() -> None:
    assert "eq. 8" in (st.Problem.plan.__doc__ or "") or "eq." in (st.Problem.plan.__doc__ or "")
    assert "(s)" in (st.Problem.ts.__doc__ or "")
    assert "kg" in (st.ArmProblem.__doc__ or "")
    assert "eq. 46" in (st.ArmProblem.__doc__ or "")
