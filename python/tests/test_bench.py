"""The overhead benchmark (python/bench/overhead.py) runs and reports what
it says it reports. Its numbers are recorded in docs/performance.md; no
timing is asserted here (times on a shared 2-core machine vary by tens of
per cent between runs)."""

import json
import subprocess
import sys

from conftest import ROOT


def test_overhead_bench_reports_both_rows():
    res = subprocess.run(
        [sys.executable, str(ROOT / "python" / "bench" / "overhead.py"), "--rounds", "1",
         "--size", "16", "--json"],
        capture_output=True, text=True,
    )
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    for row in ("first", "moved"):
        o = out[row]
        assert o["python_wall_ms"] > 0 and o["passes_and_pipelines_ms"] > 0
        assert o["overhead"] == o["python_wall_ms"] / o["passes_and_pipelines_ms"] - 1
    # The first render builds pipelines and runs the attribute pass; the
    # moved one reuses both, so its passes take less.
    assert out["moved"]["passes_and_pipelines_ms"] < out["first"]["passes_and_pipelines_ms"]
