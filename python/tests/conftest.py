"""Shared fixtures: the repository, the command line built from it, and scratch folders."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def target_dir() -> Path:
    return Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target")).resolve()


@pytest.fixture(scope="session")
def root() -> Path:
    """The repository's root."""
    return ROOT


@pytest.fixture(scope="session")
def sosh_bin() -> Path:
    """The `sosh` binary: $SOSH_BIN, else target/release/sosh, built when missing."""
    if "SOSH_BIN" in os.environ:
        return Path(os.environ["SOSH_BIN"])
    path = target_dir() / "release" / "sosh"
    if not path.exists():
        subprocess.run(["cargo", "build", "--release", "--quiet", "-p", "sosh", "--bin", "sosh"],
                       cwd=ROOT, check=True)
    return path


@pytest.fixture(scope="session")
def cli(sosh_bin):
    """Runs `sosh ARGS...` from the repository's root; returns the completed process."""

    def run(*args: str, check: bool = True) -> subprocess.CompletedProcess:
        return subprocess.run([str(sosh_bin), *map(str, args)], cwd=ROOT, check=check,
                              capture_output=True, text=True)

    return run


@pytest.fixture(scope="session")
def cargo_example():
    """Runs `cargo run --release --example NAME -- ARGS...` of the command line's crate."""

    def run(name: str, *args: str) -> subprocess.CompletedProcess:
        return subprocess.run(["cargo", "run", "--release", "--quiet", "-p", "sosh", "--example",
                               name, "--", *map(str, args)], cwd=ROOT, check=True,
                              capture_output=True, text=True)

    return run
