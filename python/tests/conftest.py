"""Shared fixtures: the repository, the CLI binary the Python results are
compared with, and the Vulkan validation layer on for every renderer (a
render it objects to raises, so no GPU test passes with an error)."""

import os
import pathlib
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]

# Every Renderer of the suite runs with the validation layer.
os.environ.setdefault("PRECAST_VALIDATE", "1")


@pytest.fixture(scope="session")
def root() -> pathlib.Path:
    return ROOT


@pytest.fixture(scope="session")
def cli() -> pathlib.Path:
    """The CLI of this checkout (`cargo build --release` makes it; the
    README's test command, which CI runs first, does)."""
    exe = pathlib.Path(os.environ.get("PRECAST_BIN", ROOT / "target" / "release" / "precast"))
    if not exe.is_file():
        pytest.fail(f"{exe} is missing: build it with `cargo build --release` first")
    return exe


def run_cli(cli: pathlib.Path, *args: str, cwd=None) -> subprocess.CompletedProcess:
    """Runs the CLI; a failure shows its stderr."""
    res = subprocess.run([str(cli), *args], capture_output=True, text=True, cwd=cwd)
    assert res.returncode == 0, f"precast {' '.join(args)} failed:\n{res.stderr}"
    return res
