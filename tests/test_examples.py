"""The scripts in examples/ run as a user would run them, and write what they say."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
WRITES = {
    "model_and_fit.py": "fig4.png",
    "design.py": "controller.npz",
    "one_experiment.py": "experiment.png",
    "fast_force.py": "fast_force.png",
}


def test_every_example_is_listed() -> None:
    assert {p.name for p in EXAMPLES.glob("*.py")} == set(WRITES)


@pytest.mark.parametrize("name", sorted(WRITES))
def test_example_runs(tmp_path: Path, name: str) -> None:
    env = {k: v for k, v in os.environ.items() if k != "MPLBACKEND"}
    proc = subprocess.run(
        [sys.executable, str(EXAMPLES / name), str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=300,
        env=env,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    written = tmp_path / WRITES[name]
    assert written.is_file() and written.stat().st_size > 1000
    assert f"wrote {written}" in proc.stdout
