"""Ctrl-C: SIGINT to a child process that is planning ends it within 2 s with
KeyboardInterrupt, and the GIL is released while the core works."""

from __future__ import annotations

import signal
import subprocess
import sys
import textwrap
import threading
import time

import pytest

import sensitivity_tubes as st

CHILD = textwrap.dedent(
    """
    import sys, time
    import sensitivity_tubes as st
    pb = st.ArmProblem(st.Arm.from_urdf(sys.argv[1]))
    print("planning", flush=True)
    try:
        pb.plan(seed=0, iterations=1_000_000)
    except KeyboardInterrupt:
        print("interrupted", flush=True)
        sys.exit(42)
    print("finished", flush=True)
    """
)


@pytest.mark.skipif(sys.platform == "win32", reason="SIGINT is POSIX")
def test_sigint_stops_planning(ur10e: str) -> None:
    child = subprocess.Popen([sys.executable, "-c", CHILD, ur10e], stdout=subprocess.PIPE,
                             text=True)
    assert child.stdout is not None
    assert child.stdout.readline().strip() == "planning"
    time.sleep(1.0)  # well inside the plan
    sent = time.monotonic()
    child.send_signal(signal.SIGINT)
    try:
        rc = child.wait(timeout=10)
    finally:
        child.kill()
    took = time.monotonic() - sent
    assert rc == 42, child.stdout.read()
    assert child.stdout.read().strip() == "interrupted"
    assert took <= 2.0, f"ended {took:.2f} s after SIGINT"


def test_gil_released(ur10e: str) -> None:
    pb = st.ArmProblem(st.Arm.from_urdf(ur10e))
    ticks = 0
    done = threading.Event()

    def count() -> None:
        nonlocal ticks
        while not done.is_set():
            ticks += 1
            time.sleep(0.001)

    t = threading.Thread(target=count)
    t.start()
    start = time.monotonic()
    pb.plan(seed=0, iterations=60, threads=1)
    wall = time.monotonic() - start
    done.set()
    t.join()
    # a thread holding the GIL for the whole plan would leave the counter near 0
    assert ticks > 0.1 * wall / 0.001, (ticks, wall)
