"""The batch runner on Ray, on loopback only: determinism over 1 worker, 2 workers, a 2-node
cluster and the plain loop; broken lines; a killed worker; a stopped driver; Monte Carlo
counts."""

from __future__ import annotations

import json
import os
import pathlib
import signal
import subprocess
import sys
import threading
import time

# before Ray is imported: bind 127.0.0.1, send no usage statistics
os.environ["RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"] = "0"
os.environ["RAY_USAGE_STATS_ENABLED"] = "0"

import pytest  # noqa: E402

ray = pytest.importorskip("ray") if os.environ.get("CI") != "true" else __import__("ray")
from ray.cluster_utils import Cluster  # noqa: E402

from sensitivity_tubes import batch  # noqa: E402

from conftest import ROOT  # noqa: E402

UR10E = str(ROOT / "data" / "ur10e.urdf")


def library(path: pathlib.Path, motions: int, iterations: int = 12, broken: bool = True) -> str:
    lines = []
    for i in range(motions):
        lines.append(json.dumps({
            "id": f"m{i}", "urdf": UR10E, "qf": [1.0 + 0.1 * i, -1.7, 1.9, -1.57, -1.57, 0.0],
            "uncertainty": {"link_masses": 0.2}, "limit": "rule", "seed": 7,
            "iterations": iterations, "mc_draws": 8,
        }))
        if broken and i == 1:
            lines.append("{not json")
            lines.append(json.dumps({"id": "no-urdf", "urdf": "data/missing.urdf"}))
    path.write_text("\n".join(lines) + "\n")
    return str(path)


def rows(out: pathlib.Path) -> dict[str, dict]:
    return {p.stem: json.loads(p.read_text()) for p in (out / "rows").glob("*.json")}


def same(out: pathlib.Path) -> dict[str, object]:
    """What must not depend on the workers: the rows but their times and nodes, and each
    summary's plan and Monte Carlo."""
    v: dict[str, object] = {}
    for k, r in rows(out).items():
        v[k] = {c: r[c] for c in r if c not in ("wall_s", "node")}
        s = out / "summaries" / f"{k}.summary.json"
        if s.exists():
            d = json.loads(s.read_text())
            v[k + ".plan"] = (d["plan"]["control_points"], d["plan"]["cost"],
                              d["montecarlo"]["max_abs_u"])
    return v


@pytest.fixture(autouse=True)
def no_ray_left():
    yield
    if ray.is_initialized():
        ray.shutdown()


def test_same_numbers_on_any_workers_and_a_two_node_cluster(tmp_path: pathlib.Path) -> None:
    lib = library(tmp_path / "lib.jsonl", 4)
    local = batch.plan_library(lib, str(tmp_path / "local"), local=True)
    assert local["motions"] == 6 and local["failed"] == 2
    reference = same(tmp_path / "local")
    r = rows(tmp_path / "local")
    assert "JSONDecodeError" in r["line-3"]["error"]
    assert "UrdfNotFoundError" in r["no-urdf"]["error"]
    assert all(r[f"m{i}"]["error"] is None and r[f"m{i}"]["cost"] > 0 for i in range(4))

    for workers in (1, 2):
        ray.init(num_cpus=workers, include_dashboard=False)
        batch.plan_library(lib, str(tmp_path / f"ray{workers}"))
        ray.shutdown()
        assert same(tmp_path / f"ray{workers}") == reference

    cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 1})
    try:
        cluster.add_node(num_cpus=1)
        ray.init(address=cluster.address)
        cluster.wait_for_nodes()
        nodes = [n for n in ray.nodes() if n["Alive"]]
        assert len(nodes) == 2
        assert {n["NodeManagerAddress"] for n in nodes} == {"127.0.0.1"}
        batch.plan_library(lib, str(tmp_path / "cluster"))
        ran_on = {r["node"] for r in rows(tmp_path / "cluster").values() if r.get("node")}
        assert ran_on == {n["NodeID"] for n in nodes}, "tasks ran on both nodes"
        assert same(tmp_path / "cluster") == reference
    finally:
        ray.shutdown()
        cluster.shutdown()

    import pyarrow.parquet as pq

    table = pq.read_table(tmp_path / "cluster" / "results.parquet")
    assert table.column_names[:8] == ["id", "feasible", "cost", "hyperbox_margin",
                                      "mc_violations", "mc_worst_excess", "wall_s", "error"]
    assert table.num_rows == 6


def test_a_killed_worker_loses_no_motion(tmp_path: pathlib.Path) -> None:
    from ray.util.state import list_tasks

    lib = library(tmp_path / "lib.jsonl", 6, iterations=150, broken=False)
    out = tmp_path / "out"
    ray.init(num_cpus=2, include_dashboard=True)
    done: dict[str, object] = {}
    t = threading.Thread(target=lambda: done.update(batch.plan_library(lib, str(out))))
    t.start()
    killed = None
    deadline = time.monotonic() + 60
    while killed is None and time.monotonic() < deadline:
        running = list_tasks(filters=[("state", "=", "RUNNING"), ("name", "=", "plan_motion")])
        if running and running[0].worker_pid:
            killed = running[0].worker_pid
            os.kill(killed, signal.SIGKILL)
        time.sleep(0.2)
    t.join(timeout=300)
    assert killed is not None, "no running task to kill"
    assert not t.is_alive() and done["planned"] == 6
    r = rows(out)
    assert sorted(r) == [f"m{i}" for i in range(6)]
    assert all(v["error"] is None for v in r.values()), r
    retried = list_tasks(filters=[("name", "=", "plan_motion")], limit=100)
    assert max(task.attempt_number for task in retried) >= 1


def test_a_stopped_driver_resumes_with_only_what_was_missing(tmp_path: pathlib.Path) -> None:
    lib = library(tmp_path / "lib.jsonl", 8, iterations=100, broken=False)
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "sensitivity_tubes.batch", "plan", lib, "--out", str(out),
           "--workers", "1"]
    env = dict(os.environ)
    driver = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and len(rows(out) if (out / "rows").exists() else {}) < 2:
        time.sleep(0.1)
    driver.send_signal(signal.SIGINT)
    driver.wait(timeout=60)
    before = set(rows(out))
    assert 2 <= len(before) < 8
    again = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300)
    assert again.returncode == 0, again.stdout + again.stderr
    facts = json.loads((out / "run.json").read_text())
    after = rows(out)
    assert sorted(after) == [f"m{i}" for i in range(8)]
    assert facts["skipped"] >= len(before) and facts["planned"] == 8 - facts["skipped"]
    assert f"{facts['planned']} planned" in again.stdout


def test_monte_carlo_counts_equal_a_single_process_run(tmp_path: pathlib.Path) -> None:
    lib = library(tmp_path / "lib.jsonl", 1, iterations=30, broken=False)
    batch.plan_library(lib, str(tmp_path / "lib"), local=True, record=True)
    assert (tmp_path / "lib" / "mcap" / "m0.mcap").stat().st_size > 1000
    summary = str(tmp_path / "lib" / "summaries" / "m0.summary.json")
    one = batch.monte_carlo(summary, 900, str(tmp_path / "local.json"), seed=3, chunk=300,
                            local=True)
    ray.init(num_cpus=2, include_dashboard=False)
    spread = batch.monte_carlo(summary, 900, str(tmp_path / "ray.json"), seed=3, chunk=300)
    keys = ("draws", "violations", "rate", "ci_low", "ci_high", "worst_excess", "per_input")
    assert {k: one[k] for k in keys} == {k: spread[k] for k in keys}
    assert one["draws"] == 900 and one["chunks"] == 3
    assert one["ci_low"] <= one["rate"] <= one["ci_high"]
    # the CLI writes the same keys, and a rerun reuses the chunks
    cli = subprocess.run([sys.executable, "-m", "sensitivity_tubes.batch", "monte-carlo",
                          summary, "--draws", "900", "--chunk", "300", "--seed", "3",
                          "--out", str(tmp_path / "local.json"), "--local"],
                         capture_output=True, text=True, timeout=120)
    assert cli.returncode == 0, cli.stderr
    again = json.loads((tmp_path / "local.json").read_text())
    assert {k: again[k] for k in keys} == {k: one[k] for k in keys}
