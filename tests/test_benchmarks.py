"""`make bench` keeps working: its fast benchmarks run and report their keys (the numbers
are the benchmark's business, not a test's)."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

BENCH = Path(__file__).resolve().parent.parent / "benchmarks" / "run.py"


def test_fast_benchmarks_run_and_report(tmp_path: Path) -> None:
    out = tmp_path / "bench.json"
    cmd = [sys.executable, str(BENCH), "--only", "tick", "--only", "design", "--out", str(out)]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300, check=False)
    assert proc.returncode == 0, proc.stderr
    report = json.loads(out.read_text())
    assert {"tick_mean_us", "tick_p99_us", "design_tables_s"} <= set(report)
    assert all(math.isfinite(v) and v > 0 for v in report.values())
