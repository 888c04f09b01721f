"""Motion libraries and rare-event Monte Carlo on Ray.

    python -m sensitivity_tubes.batch plan LIBRARY.jsonl --out DIR
    python -m sensitivity_tubes.batch monte-carlo DIR/summaries/ID.summary.json --draws N --out FILE.json

``plan`` plans, validates (and, when a line asks, certifies) every motion of a JSON Lines
library, one Ray task per motion; ``monte-carlo`` splits ``N`` fresh draws of a planned motion
into chunks, one task each, and counts the violations with exact (Clopper-Pearson) intervals.

With no address Ray starts on this machine, bound to 127.0.0.1 and with its usage statistics
off; ``--address`` (or ``RAY_ADDRESS``) runs the same command on a cluster. ``--local`` runs
the same work in a plain loop in this process, without Ray. Each task keeps the core on one
thread: the parallelism is Ray's.

Results survive: each finished motion's row (``DIR/rows/ID.json``) and summary
(``DIR/summaries/ID.summary.json``) are written at once, atomically (a temporary file and a
rename); ``DIR/results.parquet`` is rebuilt from the rows at the end. A rerun with the same
folder skips the motions that have a row (``--resume``, the default). A motion that fails (a
malformed line, a URDF that cannot be read, an infeasible setting, a panic in the core) is a
row with its error and never stops the job. Ray retries a task whose worker died; a retried
task writes the same files (its seed does not depend on the worker), so no motion is lost or
written twice.

Seeds are derived from (the line's seed, the motion's id) for a plan and from (the seed, the
chunk's index) for a Monte Carlo chunk, never from the worker or the order: 1 worker, 2
workers, a cluster and ``--local`` give the same numbers.

A library line (every key but ``id`` and ``urdf`` optional; the ``ArmProblem`` and
``Arm.from_urdf`` arguments of the same names, SI units)::

    {"id": "pick-3", "urdf": "data/ur10e.urdf", "tip": "tool0", "q0": [...], "qf": [...],
     "tf": 1.0, "ts": 0.005, "integrator": "euler", "armature": [0.1], "friction": [0.5, 1.0],
     "uncertainty": {"link_masses": 0.2, "payload_mass": 5, "payload_mass_delta": 5,
                     "payload_com": [0, 0, 0.05], "payload_com_delta": [0.05],
                     "payload_cylinder": [0.05, 0.1], "friction_delta": [0.25, 0],
                     "friction_per_joint": false},
     "limit": "rule", "joint_limits": false, "objective": "kernel", "seed": 0,
     "certify": false, "samples": 32, "iterations": 1300, "mc_draws": 500}
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import pathlib
import re
import sys
import tempfile
import time
from collections.abc import Sequence
from typing import Any, Callable, Optional

from . import _core
from .errors import Error, InvalidInputError

__all__ = [
    "COLUMNS",
    "derive_seed",
    "plan_library",
    "plan_motion",
    "monte_carlo",
    "monte_carlo_chunk",
    "problem_of",
    "main",
]

#: The columns of ``results.parquet``, in order.
COLUMNS = [
    "id",
    "feasible",
    "cost",
    "hyperbox_margin",
    "mc_violations",
    "mc_worst_excess",
    "wall_s",
    "error",
    "seed",
    "line",
]

_ID = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]{0,127}$")
_ARM_KEYS = {"root", "tip", "armature", "friction"}
_MOTION_KEYS = {"q0", "qf", "tf", "ts", "integrator", "limit", "joint_limits", "objective"}
_UNCERTAINTY_KEYS = {
    "link_masses",
    "payload_mass",
    "payload_mass_delta",
    "payload_com",
    "payload_com_delta",
    "payload_cylinder",
    "friction_delta",
    "friction_per_joint",
}
_RUN_KEYS = {"id", "urdf", "uncertainty", "seed", "certify", "samples", "iterations", "mc_draws"}


def derive_seed(seed: int, key: str) -> int:
    """A 63-bit seed from ``(seed, key)`` (SHA-256): the same on every machine and worker."""
    digest = hashlib.sha256(f"{int(seed)}\x00{key}".encode()).digest()
    return int.from_bytes(digest[:8], "little") >> 1


def _write_atomic(path: pathlib.Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file in the same folder and a rename:
    a reader sees the old file or the whole new one, never a part."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def problem_of(spec: dict[str, Any]) -> _core.ArmProblem:
    """The :class:`ArmProblem` of a library line (``urdf`` resolved as given)."""
    unknown = set(spec) - _ARM_KEYS - _MOTION_KEYS - _RUN_KEYS
    if unknown:
        raise InvalidInputError(f"unknown keys {sorted(unknown)}")
    u = spec.get("uncertainty", {})
    if not isinstance(u, dict) or set(u) - _UNCERTAINTY_KEYS:
        raise InvalidInputError(
            f"uncertainty must be an object with keys among {sorted(_UNCERTAINTY_KEYS)}"
        )
    friction = spec.get("friction")
    arm = _core.Arm.from_urdf(
        str(spec["urdf"]),
        root=spec.get("root"),
        tip=spec.get("tip"),
        armature=spec.get("armature"),
        friction=tuple(friction) if friction is not None else None,
    )
    kwargs: dict[str, Any] = {k: spec[k] for k in _MOTION_KEYS if k in spec}
    for k, v in u.items():
        kwargs[k] = tuple(v) if k in ("payload_com", "payload_cylinder", "friction_delta") else v
    return _core.ArmProblem(arm, **kwargs)


def _row(spec_id: str, line: int, seed: Optional[int], error: Optional[str]) -> dict[str, Any]:
    return {
        "id": spec_id,
        "feasible": None,
        "cost": None,
        "hyperbox_margin": None,
        "mc_violations": None,
        "mc_worst_excess": None,
        "wall_s": None,
        "error": error,
        "seed": seed,
        "line": line,
    }


def plan_motion(spec: dict[str, Any], line: int, out: str, record: bool = False) -> dict[str, Any]:
    """Plan, validate and (when ``spec["certify"]``) certify one motion on one thread; write
    its summary and row atomically under ``out``; return the row. An error in any step is
    the row's ``error``, never an exception (but ``KeyboardInterrupt``)."""
    root = pathlib.Path(out)
    seed = derive_seed(int(spec.get("seed", 0)), str(spec["id"]))
    row = _row(str(spec["id"]), line, seed, None)
    start = time.perf_counter()
    try:
        pb = problem_of(spec)
        plan = pb.plan(
            seed=seed, threads=1, samples=spec.get("samples"), iterations=spec.get("iterations")
        )
        if spec.get("certify", False):
            plan = pb.certify(plan, seed=seed, threads=1)
        report = pb.validate(
            plan, draws=spec.get("mc_draws"), seed=seed, keep=10 if record else 0, threads=1
        )
        summary = pb.summary(plan, report)
        summary["motion_spec"] = spec
        summary["batch"] = {"derived_seed": seed, "line": line}
        _write_atomic(root / "summaries" / f"{row['id']}.summary.json", json.dumps(summary))
        if record:
            (root / "mcap").mkdir(parents=True, exist_ok=True)
            pb.record(str(root / "mcap" / f"{row['id']}.mcap"), plan, report)
        row.update(
            feasible=plan.feasible,
            cost=plan.cost,
            hyperbox_margin=plan.margin,
            mc_violations=report.limit_violations,
            mc_worst_excess=report.worst_limit_excess,
        )
    except (Error, ValueError, TypeError, KeyError, OSError, RuntimeError) as e:
        row["error"] = f"{type(e).__name__}: {e}"
    row["wall_s"] = time.perf_counter() - start
    row["node"] = _ray_node()
    _write_atomic(root / "rows" / f"{row['id']}.json", json.dumps(row))
    return row


def _ray_node() -> Optional[str]:
    """The Ray node this runs on (None outside Ray): kept in the row's JSON, not the table."""
    if "ray" not in sys.modules:
        return None
    import ray

    return ray.get_runtime_context().get_node_id() if ray.is_initialized() else None


def _read_library(path: str) -> tuple[list[tuple[dict[str, Any], int]], list[dict[str, Any]]]:
    """The library's motions ``(spec, line)`` and the rows of its broken lines."""
    motions: list[tuple[dict[str, Any], int]] = []
    broken: list[dict[str, Any]] = []
    seen: set[str] = set()
    with open(path) as f:
        for n, text in enumerate(f, start=1):
            if not text.strip() or text.lstrip().startswith("#"):
                continue
            spec: Any = None
            try:
                spec = json.loads(text)
                if not isinstance(spec, dict):
                    raise ValueError("a line must be a JSON object")
                mid = spec.get("id")
                if not isinstance(mid, str) or not _ID.match(mid):
                    raise ValueError(
                        "id must be a string of letters, digits, '.', '_' or '-' (at most 128)"
                    )
                if mid in seen:
                    raise ValueError(f"duplicate id {mid!r}")
                if "urdf" not in spec:
                    raise ValueError("no urdf")
                seen.add(mid)
                spec = dict(spec, urdf=os.path.abspath(str(spec["urdf"])))
                motions.append((spec, n))
            except ValueError as e:  # json.JSONDecodeError is a ValueError
                mid = spec.get("id") if isinstance(spec, dict) else None
                bad = f"line-{n}"
                if isinstance(mid, str) and _ID.match(mid) and mid not in seen:
                    bad = mid
                seen.add(bad)
                broken.append(_row(bad, n, None, f"{type(e).__name__}: {e}"))
    return motions, broken


def _init_ray(address: Optional[str], workers: Optional[int]) -> Any:
    """Ray on this machine (127.0.0.1, no usage statistics) unless ``address`` (or
    ``RAY_ADDRESS``) names a cluster."""
    address = address or os.environ.get("RAY_ADDRESS")
    if not address:
        os.environ.setdefault("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "0")
        os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    import ray

    if not ray.is_initialized():
        if address:
            ray.init(address=address, log_to_driver=False)
        else:
            ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
    return ray


def _window(ray: Any) -> int:
    """Tasks kept in flight: four per CPU of the cluster (enough to keep every CPU busy while
    results come back, few enough that a huge library is not submitted at once)."""
    return 4 * max(1, int(ray.cluster_resources().get("CPU", 1)))


def _write_table(out: pathlib.Path) -> pathlib.Path:
    """``results.parquet`` from every row under ``out/rows``, sorted by line, atomically."""
    import pyarrow as pa  # type: ignore[import-untyped]
    import pyarrow.parquet as pq  # type: ignore[import-untyped]

    rows = [json.loads(p.read_text()) for p in sorted((out / "rows").glob("*.json"))]
    rows.sort(key=lambda r: (r.get("line") or 0, r["id"]))
    types = {
        "id": pa.string(),
        "feasible": pa.bool_(),
        "cost": pa.float64(),
        "hyperbox_margin": pa.float64(),
        "mc_violations": pa.int64(),
        "mc_worst_excess": pa.float64(),
        "wall_s": pa.float64(),
        "error": pa.string(),
        "seed": pa.uint64(),
        "line": pa.int64(),
    }
    table = pa.table(
        {c: pa.array([r.get(c) for r in rows], type=types[c]) for c in COLUMNS},
    )
    path = out / "results.parquet"
    tmp = out / ".results.parquet.tmp"
    pq.write_table(table, tmp)
    os.replace(tmp, path)
    return path


def plan_library(
    library: str,
    out: str,
    *,
    address: Optional[str] = None,
    local: bool = False,
    resume: bool = True,
    record: bool = False,
    workers: Optional[int] = None,
    retries: int = 3,
    progress: Optional[Callable[[dict[str, Any], int, int], None]] = None,
) -> dict[str, Any]:
    """Plan every motion of ``library`` into ``out`` (see the module's doc); returns the run's
    facts: ``motions``, ``planned`` (this run), ``skipped`` (done before), ``failed``,
    ``wall_s``, ``first_result_s``, ``table`` (the Parquet file)."""
    root = pathlib.Path(out)
    (root / "rows").mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    motions, broken = _read_library(library)
    done = {p.stem for p in (root / "rows").glob("*.json")} if resume else set()
    for row in broken:
        if row["id"] not in done:
            _write_atomic(root / "rows" / f"{row['id']}.json", json.dumps(row))
    todo = [(s, n) for s, n in motions if s["id"] not in done]
    total, finished, first = len(todo), 0, None
    failed = 0

    def finish(row: dict[str, Any]) -> None:
        nonlocal finished, first, failed
        finished += 1
        failed += row["error"] is not None
        if first is None:
            first = time.perf_counter() - start
        if progress:
            progress(row, finished, total)

    if local:
        for spec, n in todo:
            finish(plan_motion(spec, n, str(root), record))
    elif todo:
        ray = _init_ray(address, workers)
        task = ray.remote(num_cpus=1, max_retries=retries)(plan_motion)
        queue = iter(todo)
        pending: dict[Any, tuple[dict[str, Any], int]] = {}
        while True:
            # a bounded window of tasks in flight: a library of a million lines is read, not
            # submitted at once
            while len(pending) < _window(ray):
                nxt = next(queue, None)
                if nxt is None:
                    break
                pending[task.remote(nxt[0], nxt[1], str(root), record)] = nxt
            if not pending:
                break
            ready, _ = ray.wait(list(pending), num_returns=1)
            for ref in ready:
                spec, n = pending.pop(ref)
                try:
                    row = ray.get(ref)
                except Exception as e:  # the task's worker died more often than retried
                    row = _row(spec["id"], n, derive_seed(int(spec.get("seed", 0)), spec["id"]),
                               f"{type(e).__name__}: {e}")
                    _write_atomic(root / "rows" / f"{row['id']}.json", json.dumps(row))
                finish(row)
    table = _write_table(root)
    facts = {
        "motions": len(motions) + len(broken),
        "planned": finished,
        "skipped": len(motions) - total,
        "failed": failed + sum(r["id"] not in done for r in broken),
        "wall_s": time.perf_counter() - start,
        "first_result_s": first,
        "table": str(table),
    }
    _write_atomic(root / "run.json", json.dumps(facts, indent=2))
    return facts


def monte_carlo_chunk(
    spec: dict[str, Any], control_points: Sequence[Sequence[float]], draws: int, seed: int
) -> dict[str, Any]:
    """``draws`` fresh random draws (no vertices, no saturation) of the true closed loop along
    the stored plan, on one thread: counts of draws with any limit exceeded and per input,
    the worst excess, the diverged draws."""
    import numpy as np

    pb = problem_of(spec)
    plan = pb.plan_of(control_points)
    r = pb.validate(plan, draws=draws, seed=seed, vertices=False, keep=0, threads=1)
    over = r.peaks > r.limits  # draws x inputs (a diverged draw's peaks are inf)
    return {
        "draws": r.draws,
        "violations": r.limit_violations,
        "per_input": [int(v) for v in over.sum(axis=0)],
        "worst_excess": r.worst_limit_excess,
        "diverged": r.diverged,
        "max_abs_u_per_input": [float(v) for v in np.max(r.peaks, axis=0)],
    }


def _chunks(draws: int, chunk: int) -> list[int]:
    return [min(chunk, draws - i) for i in range(0, draws, chunk)]


def monte_carlo(
    summary: str,
    draws: int,
    out: str,
    *,
    seed: int = 0,
    chunk: int = 50_000,
    confidence: float = 0.95,
    address: Optional[str] = None,
    local: bool = False,
    workers: Optional[int] = None,
    retries: int = 3,
    progress: Optional[Callable[[int, int, int], None]] = None,
) -> dict[str, Any]:
    """``draws`` fresh draws of the plan in ``summary`` (written by ``plan``), in chunks of
    ``chunk``; chunk ``i`` draws with the seed derived from ``(seed, i)``. Each chunk's counts
    are kept in ``out + ".chunks/"`` (a rerun skips them). Writes and returns ``draws``,
    ``violations``, ``rate``, ``ci_low``, ``ci_high`` (Clopper-Pearson, ``confidence``),
    ``worst_excess``, per input the same, and the run's facts."""
    if draws < 1 or chunk < 1:
        raise InvalidInputError("draws and chunk must be at least 1")
    s = json.loads(pathlib.Path(summary).read_text())
    spec = s.get("motion_spec")
    if not isinstance(spec, dict):
        raise InvalidInputError(
            f"{summary}: no motion_spec (a summary written by `sensitivity_tubes.batch plan`)"
        )
    ny = int(s["model"]["dof"])
    flat = s["plan"]["control_points"]
    cps = [flat[i * (len(flat) // ny):(i + 1) * (len(flat) // ny)] for i in range(ny)]
    sizes = _chunks(draws, chunk)
    cache = pathlib.Path(out + ".chunks")
    cache.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    results: dict[int, dict[str, Any]] = {}
    for i in range(len(sizes)):
        p = cache / f"{i}.json"
        if p.exists():
            c = json.loads(p.read_text())
            if c.get("draws") == sizes[i] and c.get("seed") == derive_seed(seed, f"chunk-{i}"):
                results[i] = c

    def keep(i: int, c: dict[str, Any]) -> None:
        c["seed"] = derive_seed(seed, f"chunk-{i}")
        _write_atomic(cache / f"{i}.json", json.dumps(c))
        results[i] = c
        if progress:
            progress(len(results), len(sizes), sum(r["draws"] for r in results.values()))

    todo = [i for i in range(len(sizes)) if i not in results]
    if local:
        for i in todo:
            keep(i, monte_carlo_chunk(spec, cps, sizes[i], derive_seed(seed, f"chunk-{i}")))
    elif todo:
        ray = _init_ray(address, workers)
        task = ray.remote(num_cpus=1, max_retries=retries)(monte_carlo_chunk)
        spec_ref, cps_ref = ray.put(spec), ray.put(cps)
        queue = iter(todo)
        pending: dict[Any, int] = {}
        while True:
            while len(pending) < _window(ray):
                c = next(queue, None)
                if c is None:
                    break
                ref = task.remote(spec_ref, cps_ref, sizes[c], derive_seed(seed, f"chunk-{c}"))
                pending[ref] = c
            if not pending:
                break
            ready, _ = ray.wait(list(pending), num_returns=1)
            for ref in ready:
                keep(pending.pop(ref), ray.get(ref))
    n = sum(r["draws"] for r in results.values())
    k = sum(r["violations"] for r in results.values())
    lo, hi = _core.clopper_pearson(k, n, confidence)
    per_input = []
    names = s["model"].get("joints") or [f"input {j}" for j in range(ny)]
    for j, name in enumerate(names):
        kj = sum(r["per_input"][j] for r in results.values())
        lj, hj = _core.clopper_pearson(kj, n, confidence)
        per_input.append(
            {"input": name, "violations": kj, "rate": kj / n, "ci_low": lj, "ci_high": hj,
             "max_abs_u": max(r["max_abs_u_per_input"][j] for r in results.values())}
        )
    worst = max(r["worst_excess"] for r in results.values())
    wall = time.perf_counter() - start
    v = {
        "summary": summary,
        "id": spec.get("id"),
        "draws": n,
        "violations": k,
        "rate": k / n,
        "ci_low": lo,
        "ci_high": hi,
        "confidence": confidence,
        "worst_excess": worst,
        "diverged": sum(r["diverged"] for r in results.values()),
        "per_input": per_input,
        "limits": s.get("limit"),
        "seed": seed,
        "chunks": len(sizes),
        "chunk": chunk,
        "wall_s": wall,
        "draws_per_s": (sum(sizes[i] for i in todo) / wall) if todo and wall > 0 else None,
    }
    _write_atomic(pathlib.Path(out), json.dumps(v, indent=2))
    return v


def _arguments(argv: Optional[Sequence[str]]) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="python -m sensitivity_tubes.batch",
                                description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True)
    for name in ("plan", "monte-carlo"):
        q = sub.add_parser(name)
        q.add_argument("--address", help="a Ray cluster (default: RAY_ADDRESS, else this machine)")
        q.add_argument("--local", action="store_true", help="a plain loop here, without Ray")
        q.add_argument("--workers", type=int, help="CPUs of the local Ray (default: all)")
        q.add_argument("--retries", type=int, default=3, help="retries of a task whose worker died")
        if name == "plan":
            q.add_argument("library", help="the JSON Lines file of motions")
            q.add_argument("--out", required=True, help="the output folder")
            q.add_argument("--resume", action=argparse.BooleanOptionalAction, default=True,
                           help="skip the motions the folder has (default)")
            q.add_argument("--record", action="store_true", help="also write each MCAP log")
        else:
            q.add_argument("summary", help="a summary written by `plan`")
            q.add_argument("--draws", type=int, required=True, help="fresh random draws")
            q.add_argument("--out", required=True, help="the result JSON")
            q.add_argument("--seed", type=int, default=0)
            q.add_argument("--chunk", type=int, default=50_000, help="draws per task")
            q.add_argument("--confidence", type=float, default=0.95)
    return p.parse_args(argv)


def main(argv: Optional[Sequence[str]] = None) -> int:
    a = _arguments(argv)
    try:
        if a.command == "plan":
            def say(row: dict[str, Any], i: int, n: int) -> None:
                what = row["error"] or (f"cost {row['cost']:.7g}, "
                                        f"{'feasible' if row['feasible'] else 'INFEASIBLE'}")
                print(f"[{i}/{n}] {row['id']}: {what} ({row['wall_s']:.2f} s)", flush=True)

            f = plan_library(a.library, a.out, address=a.address, local=a.local,
                             resume=a.resume, record=a.record, workers=a.workers,
                             retries=a.retries, progress=say)
            print(f"{f['planned']} planned, {f['skipped']} done before, {f['failed']} failed; "
                  f"{f['wall_s']:.1f} s (first result {f['first_result_s'] or 0:.1f} s); "
                  f"{f['table']}")
        else:
            def tick(done: int, n: int, d: int) -> None:
                print(f"chunk {done}/{n} ({d:,} draws)", flush=True)

            v = monte_carlo(a.summary, a.draws, a.out, seed=a.seed, chunk=a.chunk,
                            confidence=a.confidence, address=a.address, local=a.local,
                            workers=a.workers, retries=a.retries, progress=tick)
            print(f"{v['draws']:,} draws: {v['violations']} with a limit exceeded, rate "
                  f"{v['rate']:.3g} in [{v['ci_low']:.3g}, {v['ci_high']:.3g}] "
                  f"({100 * v['confidence']:.0f} %), worst excess {v['worst_excess']:.4g}; "
                  f"{a.out}")
    except (Error, ValueError, OSError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    # the tasks must name functions of the importable module, not of __main__
    from sensitivity_tubes.batch import main as _main

    sys.exit(_main())
