"""The batch runner's scaling and overhead, and a rare-event Monte Carlo, on this machine.

A random `--motions`-motion UR10e library (python/examples/ur10e_library.py) planned by the
in-process loop (`--local`) and by Ray on 1 and 2 workers, each into a fresh folder: wall time,
speed-up, Ray's overhead per motion against the loop, time to first result, and that the
three give the same rows. Then `--draws` fresh draws of the default UR10e plan on Ray:
draws per second and the violation rate with its Clopper-Pearson interval.

    python python/bench/batch_scale.py --motions 64 --iterations 300 --draws 1000000
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import shutil
import subprocess
import sys
import tempfile
import time

os.environ.setdefault("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "0")
os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")

from plan_time import cpu  # noqa: E402  (this folder's other benchmark)

from sensitivity_tubes import batch  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[2]


def rows(out: pathlib.Path) -> dict:
    return {p.stem: {k: v for k, v in json.loads(p.read_text()).items()
                     if k not in ("wall_s", "node")} for p in (out / "rows").glob("*.json")}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--motions", type=int, default=64)
    p.add_argument("--iterations", type=int, default=300)
    p.add_argument("--draws", type=int, default=1_000_000)
    p.add_argument("--chunk", type=int, default=50_000)
    a = p.parse_args()
    import ray

    work = pathlib.Path(tempfile.mkdtemp(prefix="batch_scale."))
    lib = work / "lib.jsonl"
    subprocess.run([sys.executable, str(ROOT / "python/examples/ur10e_library.py"),
                    "--motions", str(a.motions), "--iterations", str(a.iterations),
                    "--out", str(lib), "--urdf", str(ROOT / "data/ur10e.urdf")], check=True)
    print(f"CPU: {cpu()}, {os.cpu_count()} cores; {a.motions} motions of {a.iterations} "
          f"iterations (32 candidates) and 500 Monte Carlo draws each")
    times = {}
    for name, workers in (("loop", None), ("ray-1", 1), ("ray-2", 2)):
        out = work / name
        start = time.perf_counter()
        if workers is None:
            f = batch.plan_library(str(lib), str(out), local=True)
        else:
            ray.init(num_cpus=workers, include_dashboard=False)
            f = batch.plan_library(str(lib), str(out))
            ray.shutdown()
        times[name] = (time.perf_counter() - start, f["first_result_s"], f["failed"])
        print(f"{name:6s} {times[name][0]:8.1f} s, first result {times[name][1]:6.2f} s, "
              f"{f['failed']} failed", flush=True)
    same = rows(work / "loop") == rows(work / "ray-1") == rows(work / "ray-2")
    loop, one, two = times["loop"][0], times["ray-1"][0], times["ray-2"][0]
    print(f"same rows in all three: {same}; speed-up 2 workers / 1: {one / two:.2f}x; "
          f"Ray overhead per motion (1 worker against the loop): "
          f"{(one - loop) / a.motions * 1e3:.0f} ms = {100 * (one - loop) / loop:.1f} %")

    # the default UR10e plan, then the rare-event campaign on 2 workers
    default = work / "default.jsonl"
    default.write_text(json.dumps({"id": "ur10e-default", "urdf": str(ROOT / "data/ur10e.urdf")})
                       + "\n")
    batch.plan_library(str(default), str(work / "default"), local=True)
    summary = work / "default" / "summaries" / "ur10e-default.summary.json"
    ray.init(num_cpus=2, include_dashboard=False)
    start = time.perf_counter()
    v = batch.monte_carlo(str(summary), a.draws, str(work / "mc.json"), chunk=a.chunk)
    wall = time.perf_counter() - start
    ray.shutdown()
    print(f"{v['draws']:,} draws of the default UR10e plan on 2 workers: {wall:.1f} s, "
          f"{v['draws'] / wall:,.0f} draws/s; {v['violations']} with a limit exceeded, rate "
          f"{v['rate']:.3e} in [{v['ci_low']:.3e}, {v['ci_high']:.3e}] (95 %), worst excess "
          f"{v['worst_excess']:.4f} Nm")
    for r in v["per_input"]:
        print(f"  {r['input']:22s} {r['violations']:7d}  rate {r['rate']:.3e} "
              f"[{r['ci_low']:.3e}, {r['ci_high']:.3e}]")
    shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
