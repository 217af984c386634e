"""Bounds checked before work starts: the memory a run would take, its step count, and the
streamed (thinned) recording that keeps a long run's memory small."""

from __future__ import annotations

import json
import re
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from cabctl import CabParams, ParameterError
from cabctl.core.resources import check_memory, format_bytes, memory_limit
from cabctl.excitation import RoadExcitation
from cabctl.sim.engine import get_engine
from cabctl.sim.metrics import METRICS
from cabctl.sim.simulation import simulate
from controllers import SkyhookOnOff

DEFAULT = CabParams.default()


def test_memory_limit_sources(monkeypatch):
    monkeypatch.delenv("CABCTL_MEMORY_LIMIT_MB", raising=False)
    limit, source = memory_limit()
    assert 0 < limit and source.startswith("half of the")
    assert memory_limit(64) == (64 * 2**20, "memory_limit_mb = 64 MB")
    monkeypatch.setenv("CABCTL_MEMORY_LIMIT_MB", "32")
    assert memory_limit() == (32 * 2**20, "CABCTL_MEMORY_LIMIT_MB = 32 MB")
    monkeypatch.setenv("CABCTL_MEMORY_LIMIT_MB", "lots")
    with pytest.raises(ParameterError, match="CABCTL_MEMORY_LIMIT_MB = 'lots'"):
        memory_limit()
    assert format_bytes(1.5 * 2**40) == "1.50 TiB" and format_bytes(512) == "512 B"
    assert format_bytes(2**30) == "1 GiB" and format_bytes(1000 * 2**20) == "1000 MiB"
    with pytest.raises(ParameterError, match=r"t_end = 9: would allocate about 1 GiB"):
        check_memory("t_end = 9", 2**30, 1.0)


@pytest.mark.slow
def test_the_record_estimate_is_what_a_run_allocates():
    """The engine's estimate against the arrays a run returns (8 bytes per value; the
    estimate may round up to whole chunks, so 0 to 2 % above for a 10 s run)."""
    engine = get_engine(DEFAULT, SkyhookOnOff())
    for every in (1, 10):
        r = simulate(DEFAULT, None, SkyhookOnOff(), t_end=10.0, record_every=every)
        n_rec = engine.limit_column + 1 + 4
        returned = r.t.size * (n_rec + 24) * 8
        estimate = engine.record_bytes(2000, every)
        assert returned <= estimate, every
        if every == 1:
            assert estimate <= 1.02 * returned


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"t_end": 1e9}, r"t_end = 1e\+09 s at dt = 0\.001 s: 1e\+12 integration steps"),
        (
            {"t_end": 2e4, "memory_limit_mb": 1000},
            r"t_end = 20000 s recorded every 1 step\(s\): would allocate about \d+\.\d+ GiB, "
            r"more than the limit of 1000 MiB \(memory_limit_mb = 1000 MB\); record every "
            r"N-th step \(record_every, --record-every\)",
        ),
        ({"record_every": 0}, r"record_every = 0"),
        ({"record_every": 2.5}, r"record_every = 2\.5: expected a whole number"),
    ],
)
def test_runs_beyond_the_limits_are_refused_before_they_start(kwargs, match):
    with pytest.raises(ParameterError, match=match):
        simulate(DEFAULT, **{"t_end": 0.1, **kwargs})


def test_a_thinned_record_is_the_full_record_s_rows_and_its_metrics_are_full_resolution():
    """Every kept row equals the full record's row of the same time, bit for bit (the same
    compiled chunks run; only the copy differs); the final point is always kept; the
    accumulated metrics equal the full record's reducers to 1e-12 (the same samples)."""
    road = RoadExcitation("C", seed=4)
    law = SkyhookOnOff()
    full = simulate(DEFAULT, road, law, t_end=2.3)
    names = list(METRICS)
    for every in (3, 10, 1000, 10_000):
        thin = simulate(DEFAULT, road, law, t_end=2.3, record_every=every, metrics=names)
        rows = np.arange(0, full.t.size, every)
        rows = np.append(rows, full.t.size - 1) if rows[-1] != full.t.size - 1 else rows
        np.testing.assert_array_equal(thin.t, full.t[rows])
        np.testing.assert_array_equal(thin.x, full.x[rows])
        np.testing.assert_array_equal(thin.k_z, full.k_z[rows])
        np.testing.assert_array_equal(thin.frame, full.frame[rows])
        for name, values in thin.outputs.items():
            np.testing.assert_array_equal(values, full.outputs[name][rows], err_msg=name)
        for name, values in thin.signals.items():
            np.testing.assert_array_equal(values, full.signals[name][rows], err_msg=name)
        reference = full.metrics(names)
        for name in names:
            assert thin.metrics([name])[name] == pytest.approx(reference[name], rel=1e-12)
    assert thin.summary()["t_end_s"] == pytest.approx(2.3)
    short = simulate(DEFAULT, road, law, t_end=2.3, record_every=10)
    with pytest.raises(ParameterError, match=r"recorded every 10 steps .* pass metrics="):
        short.metrics(["vdv_m_s1_75"])


@pytest.mark.slow
@pytest.mark.slow
def test_one_hour_of_class_c_road_streams_in_under_500_mb():
    """3.6 million steps, recorded every 100th: the peak resident memory of the whole
    process (interpreter, numpy, CasADi, the 61 km road and the record) stays under
    500 MB (measured 297 MB). The peak is the process's own (``VmHWM`` of
    ``/proc/self/status`` on Linux): ``getrusage``'s ``ru_maxrss`` keeps, across the exec, the
    resident size of the process that started it, here a test worker that may hold more."""
    code = textwrap.dedent(
        """
        import resource
        from pathlib import Path
        from cabctl import CabParams, simulate
        from cabctl.excitation import RoadExcitation
        r = simulate(CabParams.default(), RoadExcitation("C", seed=1), t_end=3600.0,
                     record_every=100)
        assert r.t.size == 36001 and r.summary()["max_mount_stroke_m"] > 0
        status = Path("/proc/self/status")
        lines = status.read_text().splitlines() if status.exists() else []
        peak = [int(line.split()[1]) for line in lines if line.startswith("VmHWM:")]
        print(peak[0] if peak else resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)
        """
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=900, check=True
    )
    peak_mb = int(out.stdout.strip()) / 1024
    assert peak_mb < 500, peak_mb


@pytest.mark.parametrize(
    ("args", "match"),
    [
        (
            ["--t-end", "20000"],
            r"^error: --t-end 20000 s with --record-every 1: would allocate about [\d.]+ [GT]iB",
        ),
        (["--t-end", "1", "--memory-limit", "0.5"], r"more than the limit of 512 KiB"),
        (["--t-end", "1", "--memory-limit", "-3"], r"^error: --memory-limit = -3\.0 \[MB\]"),
        (["--t-end", "1", "--record-every", "0"], r"^error: --record-every 0: must be"),
    ],
)
def test_the_command_line_refuses_before_it_computes(args, match, tmp_path):
    """Exit 2, one error line, nothing written (the estimate includes the figure and the
    files: about 2.5 records)."""
    out = tmp_path / "out"
    res = subprocess.run(
        [sys.executable, "-m", "cabctl", "simulate", *args, "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and re.search(match, lines[0]), res.stderr
    assert not out.exists()


@pytest.mark.slow
def test_the_command_line_streams_a_long_run(tmp_path):
    out = tmp_path / "out"
    res = subprocess.run(
        [
            sys.executable,
            "-m",
            "cabctl",
            "simulate",
            "--t-end",
            "30",
            "--record-every",
            "50",
            "--json",
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert res.returncode == 0, res.stderr
    data = np.load(out / "simulation.npz")
    assert data["t"].size == 30_000 // 50 + 1 and data["t"][-1] == pytest.approx(30.0)
    full = simulate(DEFAULT, t_end=30.0)
    summary = json.loads(res.stdout)["summary"]
    for name, value in full.summary().items():
        assert summary[name] == pytest.approx(value, rel=1e-12, abs=1e-300), name


def test_a_horizon_shorter_than_a_control_step_runs_one_step():
    r = simulate(DEFAULT, t_end=1e-9)
    np.testing.assert_allclose(r.t, np.arange(6) * 1e-3)
