"""Same numbers as Rust: the same problem and seed give the same plan, bit for bit, as the
`arm` and `mass` examples, and the same summary."""

from __future__ import annotations

import json
import pathlib
import subprocess
import sys

import pytest

from conftest import ROOT, example_binary

# keys that measure the run (time, threads), not the plan
MEASURED = ("wall_s", "threads", "rollouts_per_s", "convergence")


def strip(v: object) -> object:
    if isinstance(v, dict):
        return {k: strip(x) for k, x in v.items() if not any(k.endswith(m) for m in MEASURED)}
    if isinstance(v, list):
        return [strip(x) for x in v]
    return v


def run_both(tmp: pathlib.Path, name: str, script: str, flags: list[str]) -> tuple[dict, dict]:
    rust, py = tmp / f"{name}.rust.json", tmp / f"{name}.py.json"
    subprocess.run([str(example_binary(name)), *flags, "--summary", str(rust), "--no-log"],
                   cwd=ROOT, check=True, capture_output=True)
    subprocess.run([sys.executable, str(ROOT / "python" / "examples" / script), *flags,
                    "--summary", str(py), "--no-log", *(["--png", str(tmp / "arm.png")]
                                                         if name == "arm" else [])],
                   cwd=ROOT, check=True, capture_output=True)
    return json.loads(rust.read_text()), json.loads(py.read_text())


@pytest.mark.parametrize(
    "flags",
    [
        ["--urdf", "data/ur10e.urdf", "--seed", "1"],
        ["--urdf", "data/ur10e.urdf", "--tip", "tool0", "--link-masses", "0", "--payload-mass",
         "5", "--payload-mass-delta", "5", "--payload-com", "0,0,0.05", "--payload-com-delta",
         "0.05", "--limit", "effort", "--armature", "0.1"],
    ],
    ids=["ur10e", "ur10e-payload"],
)
def test_arm_example(tmp_path: pathlib.Path, flags: list[str]) -> None:
    budget = ["--iterations", "40", "--mc", "16"]
    rust, py = run_both(tmp_path, "arm", "plan_arm.py", flags + budget)
    assert py["plan"]["coefficients"] == rust["plan"]["coefficients"]
    assert py["plan"]["cost"] == rust["plan"]["cost"]
    assert py["parameters"] == rust["parameters"]
    assert py["montecarlo"]["max_abs_u"] == rust["montecarlo"]["max_abs_u"]
    assert strip(py) == strip(rust)


def test_mass_example(tmp_path: pathlib.Path) -> None:
    rust, py = run_both(tmp_path, "mass", "plan_mass.py", ["--seed", "0", "--iterations", "80"])
    assert py["plan"]["coefficients"] == rust["plan"]["coefficients"]
    assert py["plan"]["cost"] == rust["plan"]["cost"]
    assert strip(py) == strip(rust)


def test_mass_example_gaussian(tmp_path: pathlib.Path) -> None:
    flags = ["--seed", "2", "--iterations", "80", "--uncertainty", "gaussian", "--joint",
             "--mc", "200"]
    rust, py = run_both(tmp_path, "mass", "plan_mass.py", flags)
    assert py["uncertainty"]["kind"] == "gaussian"
    assert py["plan"]["coefficients"] == rust["plan"]["coefficients"]
    assert strip(py) == strip(rust)
