"""Scenarios, the law comparison and the `cabctl suppress` contract."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from cabctl import CabParams, ParameterError
from cabctl.metrics import COMPARISON_METRICS, raised_fraction
from cabctl.scenarios import SCENARIOS, scenario
from cabctl.simulation import simulate
from cabctl.suppress import compare_laws
from controllers import PassiveHard, PassiveSoft

CAB = CabParams.default()


def test_every_scenario_builds_for_the_default_cab():
    for name in SCENARIOS:
        sc = scenario(name, CAB)
        assert sc.t_end > 0 and json.dumps(sc.to_dict())
    with pytest.raises(ParameterError, match="did you mean 'random_road'"):
        scenario("random_raod", CAB)


def test_raised_fraction_of_passive_laws():
    r_soft = simulate(CAB, None, PassiveSoft(), t_end=0.2)
    r_hard = simulate(CAB, None, PassiveHard(), t_end=0.2)
    assert raised_fraction(r_soft, CAB) == 0.0
    assert raised_fraction(r_hard, CAB) == 1.0


def test_comparison_metrics_and_figures(tmp_path):
    laws = {"passive_soft": PassiveSoft(), "passive_hard": PassiveHard()}
    c = compare_laws(CAB, "roll_resonance", laws=laws, t_end=8.0)
    assert set(c.metrics) == set(laws)
    for m in c.metrics.values():
        assert set(m) == set(COMPARISON_METRICS) and all(np.isfinite(list(m.values())))
    # more damping: less roll at the roll resonance
    assert c.metrics["passive_hard"]["peak_roll_rad"] < c.metrics["passive_soft"]["peak_roll_rad"]
    c.plot_histories().savefig(tmp_path / "h.png")
    c.plot_metrics().savefig(tmp_path / "m.png")
    assert "roll_resonance" in c.table()


def test_cli_suppress_json_contract(tmp_path):
    out = tmp_path / "out"
    res = subprocess.run(
        [sys.executable, "-m", "cabctl", "suppress", "--json", "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert res.returncode == 0, res.stderr
    doc = json.loads(res.stdout)
    runs = doc["runs"]
    assert set(runs) == {"passive_soft", "passive_hard", "lyapunov_triggered", "skyhook"}
    for metrics in runs.values():
        assert set(metrics) >= {
            "peak_roll_rad",
            "peak_pitch_rad",
            "max_mount_stroke_m",
            "seat_weighted_rms_m_s2",
            "vdv_m_s1_75",
            "k_z_raised_fraction",
        }
    # the main claim on the default (parametric-instability) scenario
    assert (
        runs["lyapunov_triggered"]["peak_roll_rad"] <= 0.5 * runs["passive_soft"]["peak_roll_rad"]
    )
    for name in ("suppress_histories.png", "suppress_metrics.png", "suppress.json"):
        assert (out / name).stat().st_size > 1000


def test_cli_suppress_bad_scenario(tmp_path):
    res = subprocess.run(
        [
            sys.executable,
            "-m",
            "cabctl",
            "suppress",
            "--scenario",
            "bogus",
            "--out",
            str(tmp_path / "o"),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert res.returncode == 2 and res.stderr.startswith("error: scenario = 'bogus'")
    assert not (tmp_path / "o").exists()
