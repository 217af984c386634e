"""Every study runs as a script in quick mode and writes its figures and JSON summary."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

STUDIES = sorted((Path(__file__).parent.parent / "studies").glob("*.py"))


def check_benchmark(out: Path) -> None:
    """The speed comparison is between equal computations: peak roll of the solve_ivp
    baseline and the engine agree to 1e-4 passive (both integrate accurately) and to 2 %
    with skyhook (the engine applies each command one 1 ms sub-step later). The chunk as a
    C loop and as CasADi's mapaccum record the same history to the last bit."""
    summary = json.loads((out / "benchmark.json").read_text())
    assert summary["compiled_calls_identical"] is True
    assert summary["peak_roll_relative_difference"] < 1e-4
    assert summary["closed_loop_skyhook"]["peak_roll_relative_difference"] < 0.02


#: Study-specific checks of the quick run's output.
CHECKS = {"benchmark_engine": check_benchmark}


@pytest.mark.parametrize("script", STUDIES, ids=[s.stem for s in STUDIES])
def test_study_runs_in_quick_mode(tmp_path, script):
    res = subprocess.run(
        [sys.executable, str(script), "--quick", "--out", str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert res.returncode == 0, res.stderr[-2000:]
    summaries = list(tmp_path.glob("*.json"))
    figures = list(tmp_path.glob("*.png"))
    assert summaries and figures
    for path in summaries:
        json.loads(path.read_text())
    if script.stem in CHECKS:
        CHECKS[script.stem](tmp_path)
