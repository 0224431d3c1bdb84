"""Fixtures of the phyllo Python tests: the repository's data, the `phyllo` command (the Rust
results each function is compared against) and scratch folders."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path
from typing import List

import pytest

ROOT = Path(__file__).resolve().parents[3]
DATA = ROOT / "data"


def _phyllo_bin() -> Path:
    """The `phyllo` command: $PHYLLO_BIN, else the test build's, else the release build's."""
    if os.environ.get("PHYLLO_BIN"):
        return Path(os.environ["PHYLLO_BIN"])
    for profile in ("debug", "release"):
        p = ROOT / "target" / profile / "phyllo"
        if p.is_file():
            return p
    raise RuntimeError(
        "the phyllo command is not built: run `cargo build -p phyllo-cli` or set PHYLLO_BIN"
    )


@pytest.fixture(scope="session")
def cli():
    """Runs `phyllo ARGS…`; fails the test with its stderr when it fails."""
    binary = _phyllo_bin()

    def run(*args: object) -> subprocess.CompletedProcess:
        argv: List[str] = [os.fspath(binary)] + [os.fspath(a) if isinstance(a, Path) else str(a) for a in args]
        p = subprocess.run(argv, capture_output=True, text=True)
        assert p.returncode == 0, f"{' '.join(argv)}: {p.stderr}"
        return p

    return run


@pytest.fixture(scope="session")
def jadeplant() -> Path:
    return DATA / "middlebury2014_Q_Jadeplant"


@pytest.fixture(scope="session")
def canopy(tmp_path_factory, cli) -> Path:
    """The synthetic canopy preset (seed 3, one sample per pixel), rendered by the command."""
    out = tmp_path_factory.mktemp("canopy")
    cli("synth", "--preset", "canopy", "--seed", 3, "--samples", 1, "-o", out)
    return out
