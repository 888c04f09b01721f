"""Shared fixtures: the repository's root (the tests run from any directory) and the Rust
examples' binaries the agreement tests compare with."""

from __future__ import annotations

import os
import pathlib

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def root() -> pathlib.Path:
    return ROOT


@pytest.fixture(scope="session")
def ur10e() -> str:
    return str(ROOT / "data" / "ur10e.urdf")


def example_binary(name: str) -> pathlib.Path:
    """The built Rust example `name`: `$SENSITIVITY_TUBES_EXAMPLES/<name>`, else
    `target/release/examples`, else `target/debug/examples` (CI builds the latter with
    `cargo build --all-targets`). Skips the test when none is built, unless
    `SENSITIVITY_TUBES_REQUIRE_EXAMPLES=1` (CI), where it fails."""
    dirs = [os.environ.get("SENSITIVITY_TUBES_EXAMPLES")]
    dirs += [str(ROOT / "target" / p / "examples") for p in ("release", "debug")]
    for d in dirs:
        if d and (pathlib.Path(d) / name).is_file():
            return pathlib.Path(d) / name
    message = f"the Rust example {name} is not built (cargo build --examples)"
    if os.environ.get("SENSITIVITY_TUBES_REQUIRE_EXAMPLES") == "1":
        pytest.fail(message)
    pytest.skip(message)
