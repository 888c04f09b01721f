"""Planning time from Python against the Rust examples', alternated in one run.

For the UR10e default (the `arm` example) and the mass default (the `mass` example): the Rust
example's own planning time (`plan.wall_s` of its summary) and the wall time of
`Problem.plan` measured around the Python call (thread pool, GIL release, the plan's
evaluation and the conversion included), `--repeats` times each, alternated. Prints the
medians and their ratio, and the CPU.

    cargo build --release --examples && pip install ./python
    python python/bench/plan_time.py --repeats 5
"""

from __future__ import annotations

import argparse
import json
import pathlib
import platform
import statistics
import subprocess
import tempfile
import time

import sensitivity_tubes as st

ROOT = pathlib.Path(__file__).resolve().parents[2]


def cpu() -> str:
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


def rust_wall(example: str, flags: list[str]) -> float:
    with tempfile.TemporaryDirectory() as d:
        out = pathlib.Path(d) / "s.json"
        subprocess.run([str(ROOT / "target" / "release" / "examples" / example), *flags,
                        "--summary", str(out), "--no-log"], cwd=ROOT, check=True,
                       capture_output=True)
        return float(json.loads(out.read_text())["plan"]["wall_s"])


def python_wall(pb: st.Problem) -> tuple[float, float]:
    start = time.perf_counter()
    plan = pb.plan(seed=0)
    return time.perf_counter() - start, plan.cost


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=5)
    a = p.parse_args()
    cases = [
        ("UR10e default (arm)", "arm", ["--mc", "1"],
         st.ArmProblem(st.Arm.from_urdf(str(ROOT / "data" / "ur10e.urdf")))),
        ("mass default (mass)", "mass", ["--mc", "1"], st.MassProblem()),
    ]
    print(f"CPU: {cpu()}; {a.repeats} runs each, alternated")
    for name, example, flags, pb in cases:
        rust, py = [], []
        for _ in range(a.repeats):
            rust.append(rust_wall(example, flags))
            py.append(python_wall(pb)[0])
        r, q = statistics.median(rust), statistics.median(py)
        print(f"{name:22s} Rust example {r:8.4f} s   Python {q:8.4f} s   ratio {q / r:.4f}"
              f"   (Rust {min(rust):.4f}-{max(rust):.4f}, Python {min(py):.4f}-{max(py):.4f})")


if __name__ == "__main__":
    main()
