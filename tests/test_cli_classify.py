"""``cabctl classify`` through a real subprocess: a CSV file and a simulated excitation, the
JSON contract against the library's verdicts, and the error contract."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from cabctl import CabParams, classify
from cabctl.core.channels import write_channels

T = np.arange(0.0, 20.0, 1e-3)


def run(*args, cwd=None):
    return subprocess.run(
        [sys.executable, "-m", "cabctl", "classify", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=120,
    )


@pytest.fixture
def measured(tmp_path):
    """A channel file of two known signals: beats (5 and 5.8 Hz) and a 1 Hz growth."""
    path = tmp_path / "bench.csv"
    beats = 0.01 * (np.sin(2 * np.pi * 5 * T) + 0.5 * np.sin(2 * np.pi * 5.8 * T))
    growth = 1e-3 * np.exp(0.2 * T) * np.sin(2 * np.pi * T)
    write_channels(path, T, {"acc_y": beats, "roll": growth}, {"acc_y": "m/s^2", "roll": "rad"})
    return path


def test_classify_a_file_json_is_the_library(measured, tmp_path):
    """The JSON holds the library's numbers for the same file (every digit), and --out the
    figure and the JSON."""
    out = tmp_path / "out"
    res = run(str(measured), "--json", "--out", str(out))
    assert res.returncode == 0, res.stderr
    doc = json.loads(res.stdout)
    expected = classify(measured, params=CabParams.default()).to_dict()
    assert doc["channels"] == json.loads(json.dumps(expected["channels"]))
    assert doc["channels"]["acc_y"]["kind"] == "beating"
    assert doc["channels"]["roll"]["kind"] == "classic_resonance"
    assert doc["channels"]["roll"]["unit"] == "rad"
    assert sorted(p.name for p in out.iterdir()) == ["classification.json", "classification.png"]


def test_classify_thresholds_and_channels(measured):
    res = run(str(measured), "--channels", "acc_y", "--threshold", "beating_ratio=0.2", "--json")
    assert res.returncode == 0, res.stderr
    doc = json.loads(res.stdout)
    assert list(doc["channels"]) == ["acc_y"] and doc["thresholds"]["beating_ratio"] == 0.2
    assert doc["channels"]["acc_y"]["kind"] == "rattle"


def test_classify_a_simulated_excitation():
    spec = "sine:amplitude=0.002,frequency=5.0,axis=y + sine:amplitude=0.002,frequency=5.8,axis=y"
    res = run("--excitation", spec, "--t-end", "12", "--start", "2", "--channels", "theta")
    assert res.returncode == 0, res.stderr
    assert "theta    beating" in res.stdout


@pytest.mark.parametrize(
    ("args", "message"),
    [
        ([], "give a channel file (FILE.csv) or --excitation SPEC"),
        (["f.csv", "--excitation", "sine:amplitude=0.001,frequency=1"], "not both"),
        (["f.csv", "--law", "passive"], "--law, --x0 and --t-end belong to a simulation"),
        (["f.csv", "--threshold", "nope=1"], "unknown name 'nope'"),
        (["f.csv", "--threshold", "beating_ratio"], "expected NAME=VALUE"),
        (["f.csv", "--threshold", "beating_ratio=x"], "'x' is not a number"),
        (["f.csv", "--threshold", "growth_factor=0.5"], "thresholds.growth_factor = 0.5 [-]"),
        (["f.csv", "--channels", "nope"], "channels ['nope']: not in the record"),
        (["f.csv", "--start", "30"], "window start_s = 30.0"),
        (["missing.csv"], "cannot read channel file 'missing.csv'"),
        (["--excitation", "sine:amplitude=-1,frequency=1"], "sine.amplitude = -1"),
    ],
)
def test_classify_bad_input(measured, tmp_path, args, message):
    (tmp_path / "f.csv").write_bytes(measured.read_bytes())
    out = tmp_path / "o"
    res = run(*args, "--out", str(out), cwd=tmp_path)
    assert res.returncode == 2, res.stderr
    assert res.stderr.startswith("error: ") and res.stderr.count("\n") == 1, res.stderr
    assert message in res.stderr
    assert not out.exists()
