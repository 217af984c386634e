"""Design studies from a sweep spec: every execution mode gives the same table; a killed
study resumes with no point lost or duplicated; a bad spec runs nothing."""

from __future__ import annotations

import json
import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

from cabctl.design.store import OUTPUT, ResultStore, point_key
from cabctl.design.study import STORE_NAME, evaluate_runs, run_study
from cabctl.design.study_spec import load_spec

SPEC = {
    "base": {"t_end": 1.0, "metrics": ["seat_weighted_rms_m_s2", "max_mount_stroke_m"]},
    "scenarios": {"road": "road:class=C,speed_kmh=60,seed=1"},
    "laws": {"passive": {"law": "Passive"}},
    "sweep": {
        "mounts.*.position.y": [0.6, 0.7],
        "mounts.*.spring.volume": [0.008, 0.012],
    },
}


def sweep_command(spec_file, out, *extra) -> list[str]:
    """``cabctl sweep`` as a subprocess command."""
    return [sys.executable, "-m", "cabctl", "sweep", str(spec_file), "--out", str(out), *extra]


def table(folder):
    with sqlite3.connect(folder / STORE_NAME) as db:
        rows = db.execute(
            'SELECT key, status, "out:seat_weighted_rms_m_s2", "out:max_mount_stroke_m" '
            "FROM points ORDER BY key"
        ).fetchall()
    return rows


@pytest.mark.slow
def test_threads_processes_and_dask_give_the_same_table(tmp_path):
    spec = load_spec(SPEC)
    modes = [("threads", None), ("processes", None)]
    if __import__("importlib").util.find_spec("distributed"):
        modes.append(("dask", "local"))
    tables = []
    for mode, cluster in modes:
        study = run_study(
            spec, tmp_path / mode, mode=mode, cluster=cluster, batch_runs=2, progress=False
        )
        assert (study.runs, study.new, study.reused) == (4, 4, 0)
        tables.append(table(tmp_path / mode))
    assert all(t == tables[0] for t in tables[1:])
    assert len(tables[0]) == 4 and all(r[1] == "ok" for r in tables[0])
    again = run_study(spec, tmp_path / "threads", batch_runs=2, progress=False)
    assert (again.new, again.reused) == (0, 4)
    assert set(study.to_pandas()["status"]) == {"ok"}
    front = again.fronts[("road", "passive")]
    assert front.on_front.any() and len(front.values) == 4


def _survivors(spec_file, wait_s: float = 60.0) -> list[int]:
    """The processes still running the study of ``spec_file`` after up to ``wait_s`` [s]."""
    deadline = time.time() + wait_s
    while True:
        alive = []
        for entry in os.listdir("/proc"):
            if entry.isdigit():
                try:
                    cmdline = Path(f"/proc/{entry}/cmdline").read_bytes()
                except OSError:
                    continue
                if str(spec_file).encode() in cmdline:
                    alive.append(int(entry))
        if not alive or time.time() > deadline:
            return alive
        time.sleep(0.1)


#: Points of the killed study.
POINTS = 20


@pytest.mark.slow
def test_a_study_killed_midway_resumes_without_loss_or_duplicate(tmp_path):
    # 20 points of 4 s: after the second row, the rest take about 0.8 s on two idle cores
    # (rows 2 -> 20 measured 3.04 -> 3.81 s), and longer on busy ones: the kill, sent as
    # soon as two rows are seen, lands mid-sweep with room to spare
    spec_file = _study_spec(tmp_path)
    out = tmp_path / "study"
    cmd = sweep_command(spec_file, out, "--batch", "1")
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    _wait_for_rows(proc, out, 2)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert _survivors(spec_file) == [], "worker processes outlived the killed study"
    first = table(out)
    assert 2 <= len(first) < POINTS
    res = subprocess.run([*cmd, "--json"], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    doc = json.loads(res.stdout)
    assert doc["runs"] == POINTS and doc["reused"] == len(first)
    assert doc["new"] == POINTS - len(first)
    final = table(out)
    assert len(final) == POINTS and len({r[0] for r in final}) == POINTS
    assert set(first) <= set(final)  # the points finished before the kill are kept as they were


def _study_spec(tmp_path) -> Path:
    """A study of :data:`POINTS` points of 4 s each."""
    damping = ", ".join(f"{600.0 + 50.0 * i:.1f}" for i in range(POINTS))
    spec_file = tmp_path / "spec.toml"
    spec_file.write_text(f'[base]\nt_end = 4.0\n[sweep]\n"mounts.*.damping" = [{damping}]\n')
    return spec_file


def _wait_for_rows(proc, out, n: int) -> None:
    """Poll the store until it holds ``n`` rows (a state, with a generous deadline)."""
    deadline = time.time() + 240
    while True:
        assert proc.poll() is None, f"the study ended before {n} rows were seen"
        assert time.time() < deadline, f"no {n} rows within 240 s"
        try:
            if (out / STORE_NAME).exists() and len(table(out)) >= n:
                return
        except sqlite3.OperationalError:  # the store is being made: no table or columns yet
            pass
        time.sleep(0.005)


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_an_interrupted_sweep_says_so_keeps_its_rows_and_resumes(tmp_path, sig):
    """SIGINT or SIGTERM once the store holds two rows: one ``error: interrupted`` line,
    128 + the signal, no worker left, the rows stored so far whole, and the same command
    finishes the study reusing them."""
    spec_file = _study_spec(tmp_path)
    out = tmp_path / "study"
    cmd = sweep_command(spec_file, out, "--batch", "1")
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _wait_for_rows(proc, out, 2)
    proc.send_signal(sig)
    stdout, stderr = proc.communicate(timeout=240)
    assert (proc.returncode, stdout, stderr) == (128 + sig, "", "error: interrupted\n")
    assert _survivors(spec_file) == [], "worker processes outlived the interrupted study"
    first = table(out)
    assert 2 <= len(first) < POINTS and all(r[1] == "ok" for r in first)
    res = subprocess.run([*cmd, "--json"], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    doc = json.loads(res.stdout)
    assert (doc["runs"], doc["reused"]) == (POINTS, len(first))
    assert set(first) <= set(table(out))


FLOQUET = "floquet_growth_rate_per_s"


@pytest.mark.slow
def test_a_study_stores_each_designs_floquet_growth_rate_once_and_fronts_use_it(
    tmp_path, monkeypatch
):
    """Two designs, one scenario, two laws: the verdict is reached once per design (not per
    law), on the parametric period map, and each run's row carries its design's growth
    rate, equal to the verdict's own (the same computation: exact); the fronts minimise it
    beside the run metric. The heave case at k_min: mounts 0.6 m from the centre line
    stable (measured -0.14 1/s), 0.7 m unstable in roll (+0.86 1/s)."""
    from cabctl.design import design_metrics

    calls = []

    def counted(params, case):
        calls.append(params)
        return verdict(params, case)

    verdict = design_metrics.floquet_verdict
    design_metrics.clear_design_values()
    monkeypatch.setattr(design_metrics, "floquet_verdict", counted)
    spec = load_spec(
        {
            "base": {"t_end": 0.5, "metrics": [*SPEC["base"]["metrics"], FLOQUET]},
            "scenarios": SPEC["scenarios"],
            "laws": {"soft": {"law": "Passive", "k_z": 800.0}, "firm": {"law": "Passive"}},
            "sweep": {"mounts.*.position.y": [0.6, 0.7]},
            "stability": {
                "excitation": "sine:amplitude=0.035,frequency=1.3227,pattern=heave",
                "settle_periods": 3,
            },
        }
    )
    try:
        study = run_study(spec, tmp_path, batch_runs=1, progress=False)
    finally:
        design_metrics.clear_design_values()
    assert (study.runs, study.new) == (4, 4)
    assert len(calls) == 2 and len(set(calls)) == 2  # once per design, whatever the law
    with sqlite3.connect(tmp_path / STORE_NAME) as db:
        rows = db.execute(
            f'SELECT "in:mounts.*.position.y", "in:law", status, reason, "out:{FLOQUET}", '
            '"out:seat_weighted_rms_m_s2" FROM points'
        ).fetchall()
    for y, _law, status, reason, rate, rms in rows:
        params = next(p for p in calls if abs(max(m.position[1] for m in p.mounts) - y) < 1e-12)
        assert rate == verdict(params, spec.stability).growth_rate_per_s
        assert (status, reason) == ("ok", None) and rms > 0
        assert (rate < 0) == (y < 0.65)
    front = study.fronts[("road", "soft")]
    assert front.names == (*SPEC["base"]["metrics"], FLOQUET) and front.on_front.any()
    assert all(FLOQUET in row for row in front.table())


@pytest.mark.slow
@pytest.mark.filterwarnings("ignore::cabctl.core.errors.ImplausibleValueWarning")  # on purpose
def test_a_periodic_case_without_an_orbit_is_nan_with_the_reason_and_the_runs_go_on(tmp_path):
    """30 cm of frame heave at 2 Hz: Newton's method finds no orbit for either design. The
    runs are stored with their run metric, the growth rate empty (NaN) and the reason; no
    design is on a front (a NaN metric dominates nothing)."""
    from cabctl.design import design_metrics

    spec = load_spec(
        {
            "base": {"t_end": 0.5, "metrics": [*SPEC["base"]["metrics"], FLOQUET]},
            "scenarios": SPEC["scenarios"],
            "sweep": {"mounts.*.position.y": [0.6, 0.7]},
            "stability": {
                "excitation": "sine:amplitude=0.3,frequency=2.0,pattern=heave",
                "settle_periods": 0,
            },
        }
    )
    try:
        study = run_study(spec, tmp_path, batch_runs=2, progress=False)
    finally:
        design_metrics.clear_design_values()
    with sqlite3.connect(tmp_path / STORE_NAME) as db:
        rows = db.execute(
            f'SELECT status, reason, "out:{FLOQUET}", "out:seat_weighted_rms_m_s2" FROM points'
        ).fetchall()
    assert len(rows) == 2
    for status, reason, rate, rms in rows:
        assert status == "ok" and rate is None and rms > 0
        assert reason.startswith(f"{FLOQUET} (sine:amplitude=0.3,frequency=2.0,")
        assert "Newton's method did not converge" in reason
    assert not study.fronts[("road", "passive")].on_front.any()


@pytest.mark.parametrize(
    "text, match",
    [
        ('[sweep]\n"mounts.*.dampingg" = [1.0]\n', "not a number of a mount"),
        ('[sweep]\n"mass" = [1000.0, -3.0]\n', "mass"),
        ('[laws]\nx = { law = "Skyhok" }\n', "law = 'Skyhok': unknown law"),
        ('[base]\nmetrics = ["floquet_growth_rate_per_s"]\n', "needs a [stability] table"),
        ('[sensors]\nset = "defualt"\n', "[sensors] set: sensors = 'defualt': unknown set"),
        ('[sensors]\nset = "default"\nestimator = "kalmann"\n', "estimator = 'kalmann'"),
        ('[sweep]\n"sensors.seed" = [1, 2]\n', "needs a [sensors] table"),
        (
            '[sensors]\nset = "default"\nestimator = "band-limited"\n[laws]\nx = "clipped_lq"\n',
            "does not estimate",
        ),
    ],
)
def test_a_bad_spec_is_one_error_line_and_runs_nothing(tmp_path, text, match):
    spec_file = tmp_path / "spec.toml"
    spec_file.write_text(text)
    out = tmp_path / "study"
    res = subprocess.run(sweep_command(spec_file, out), capture_output=True, text=True, timeout=120)
    assert res.returncode == 2
    assert res.stderr.startswith("error:") and match in res.stderr and "Traceback" not in res.stderr
    assert not out.exists()


@pytest.mark.slow
def test_without_out_the_study_goes_beside_its_spec_and_resumes_there(tmp_path):
    """``cabctl sweep SPEC.toml`` alone writes to ``SPEC_study`` beside the spec; the same
    command again finds every run stored."""
    spec_file = tmp_path / "designs.toml"
    spec_file.write_text('[base]\nt_end = 0.2\n[sweep]\n"mounts.*.damping" = [900.0, 1800.0]\n')
    command = [sys.executable, "-m", "cabctl", "sweep", str(spec_file), "--json"]
    first = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert first.returncode == 0, first.stderr
    assert (tmp_path / "designs_study" / STORE_NAME).is_file()
    again = subprocess.run(command, capture_output=True, text=True, timeout=300)
    doc = json.loads(again.stdout)
    assert (doc["runs"], doc["new"], doc["reused"]) == (2, 0, 2)


def test_an_unknown_cluster_is_refused_before_any_run(tmp_path):
    spec_file = tmp_path / "spec.toml"
    spec_file.write_text('[sweep]\n"mass" = [1200.0]\n')
    command = sweep_command(spec_file, tmp_path / "o", "--cluster", "nowhere")
    res = subprocess.run(command, capture_output=True, text=True, timeout=120)
    assert res.returncode == 2 and "cluster = 'nowhere'" in res.stderr
    assert not (tmp_path / "o").exists()
    assert os.listdir(tmp_path) == ["spec.toml"]


@pytest.mark.slow
def test_a_band_of_frequencies_gives_the_worst_verdict():
    """The case's verdict over a band is the largest growth rate of the verdicts at each
    frequency (the same computations: exact). 0.8 and 1.3227 Hz at 35 mm, k_min: stable
    and roll-unstable on the default cab."""
    from cabctl import CabParams
    from cabctl.design.design_metrics import StabilityCase, floquet_verdict
    from cabctl.excitation import Sine
    from cabctl.floquet import stability

    cab = CabParams.default()
    sine = Sine(amplitude_m=0.035, frequency_hz=0.8, pattern="heave")
    case = StabilityCase(sine, settle_periods=3, frequencies_hz=(0.8, 1.3227))
    alone = [
        stability(cab, e, cab.damping_min, settle_periods=3, parametric=True).growth_rate_per_s
        for e in case.excitations()
    ]
    assert alone[0] < 0 < alone[1]
    assert floquet_verdict(cab, case).growth_rate_per_s == max(alone)


@pytest.mark.slow
def test_a_study_on_sensors_runs_each_law_on_them_and_keeps_its_runs_apart(tmp_path):
    """``[sensors]``: every run's law on those sensors, its metrics the library sweep's on
    the same sensor set (the swept seed) to 1e-12; the set is an input of each run, so the
    same spec on the exact state in the same store is run anew, not reused."""
    import numpy as np

    from cabctl import CabParams, sweep
    from cabctl.design.store import ResultStore
    from controllers import SkyhookOnOff
    from controllers.sensing import SensorSet

    road = "road:class=C,speed_kmh=60,seed=1"
    spec = {
        "base": {"t_end": 0.4, "metrics": ["seat_weighted_rms_m_s2"]},
        "scenarios": {"road": road},
        "laws": {"sky": "skyhook_on_off"},
        "sensors": {"set": "default"},
        "sweep": {"sensors.seed": [1, 2]},
    }
    study = run_study(load_spec(spec), tmp_path, mode="threads", workers=1)
    with ResultStore(study.store) as store:
        rows = sorted(store.rows(), key=lambda r: r["in:sensors.seed"])
    sets = [SensorSet.default(seed=k) for k in (1, 2)]
    law, a_v = SkyhookOnOff(), ["seat_weighted_rms_m_s2"]
    want = sweep(CabParams.default(), road, law, t_end=0.4, sensors=sets, metrics=a_v)
    got = [r["out:seat_weighted_rms_m_s2"] for r in rows]
    np.testing.assert_allclose(got, want.metrics["seat_weighted_rms_m_s2"], rtol=1e-12)
    assert got[0] != got[1] and all(r["in:sensors"] == "default" for r in rows)
    exact = {k: v for k, v in spec.items() if k != "sensors"} | {"sweep": {"mass": [1234.0]}}
    again = run_study(load_spec(exact), tmp_path, mode="threads", workers=1)
    assert (again.new, again.reused) == (1, 0)


def test_a_store_refuses_a_spec_whose_names_stand_for_other_laws_scenarios_or_cab(tmp_path):
    """A run's inputs name its law and scenario, not what they are: the same folder with a
    law, a scenario or the base redefined under the same names would have taken the stored
    runs for the new ones (a passive run reused as passive_hard's). The store keeps what
    each name stood for and refuses another, before any run; the same spec, or one that
    adds a law, reuses its runs."""
    from cabctl.core.errors import ParameterError

    spec = {
        "base": {"t_end": 0.2, "metrics": ["seat_weighted_rms_m_s2"]},
        "scenarios": {"road": "road:class=C,speed_kmh=60,seed=1"},
        "laws": {"p": "passive"},
    }
    first = run_study(load_spec(spec), tmp_path, workers=1)
    assert (first.new, first.reused) == (1, 0)
    changed = {
        "law p": {**spec, "laws": {"p": "passive_hard"}},
        "scenario road": {**spec, "scenarios": {"road": "road:class=D,speed_kmh=60,seed=1"}},
        "base": {**spec, "base": {**spec["base"], "t_end": 0.3}},
    }
    for name, other in changed.items():
        with pytest.raises(ParameterError, match=f"its runs of {name} are of '"):
            run_study(load_spec(other), tmp_path, workers=1)
    more = run_study(load_spec({**spec, "laws": {"p": "passive", "h": "passive_hard"}}), tmp_path)
    assert (more.new, more.reused) == (1, 1)
    with ResultStore(tmp_path / STORE_NAME) as store:
        assert len(store) == 2


def test_a_store_refuses_a_metric_its_reused_runs_lack_and_a_dry_run_checks_it_read_only(
    tmp_path,
):
    """A stored run has no value of a metric added to the spec later: reusing it would
    leave the new metric empty. Each run records the metrics it was computed with; a spec
    that would reuse runs lacking one of its metrics is refused, before any run, by the run
    and by the dry run's check (which opens the store read-only); a spec asking for fewer
    metrics reuses the runs, and a spec whose reused runs all have its metrics is not
    refused for runs it does not reuse. A store from before the metrics were recorded is
    judged by its columns."""
    import sqlite3

    from cabctl.core.errors import ParameterError
    from cabctl.design.study import check_stored

    a_v, stroke = "seat_weighted_rms_m_s2", "max_mount_stroke_m"
    spec = {
        "base": {"t_end": 0.2, "metrics": [a_v, stroke]},
        "scenarios": {"road": "road:class=C,speed_kmh=60,seed=1"},
        "laws": {"p": "passive"},
    }
    run_study(load_spec(spec), tmp_path, workers=1)
    fewer = {**spec, "base": {"t_end": 0.2, "metrics": [a_v]}}
    assert run_study(load_spec(fewer), tmp_path, workers=1).reused == 1
    more_laws = {**fewer, "laws": {"p": "passive", "h": "passive_hard"}}
    assert run_study(load_spec(more_laws), tmp_path, workers=1).new == 1  # h without stroke
    assert run_study(load_spec(spec), tmp_path, workers=1).reused == 1  # p has both
    both = {**spec, "laws": more_laws["laws"]}
    path = tmp_path / STORE_NAME
    before = path.read_bytes()
    for check in (check_stored, lambda s, f: run_study(s, f, workers=1)):
        with pytest.raises(
            ParameterError, match=f"1 of the runs this spec would reuse have no {stroke} "
        ):
            check(load_spec(both), tmp_path)  # the passive_hard run has no stroke
    assert path.read_bytes() == before
    with sqlite3.connect(path) as db:  # as a store written before the metrics were recorded
        db.execute("UPDATE points SET computed_metrics = NULL")
    with pytest.raises(ParameterError, match=r"2 of the runs .* have no peak_roll_rad"):
        check_stored(
            load_spec({**both, "base": {"t_end": 0.2, "metrics": ["peak_roll_rad"]}}), tmp_path
        )
    check_stored(load_spec(both), tmp_path)  # by its columns: both metrics


def test_a_name_without_stored_runs_may_be_redefined_and_a_second_writer_may_not(tmp_path):
    """A definition counts where runs of it are stored: a law recorded but never run (a
    study interrupted before its batches) may be given another spec; a writer that
    redefined a law meanwhile is refused in its write, nothing written. One excitation
    spelt two ways, or a law's number as numpy's float, is the same definition."""
    import sqlite3

    import numpy as np

    from cabctl.core.errors import ParameterError
    from cabctl.design.store import ResultStore
    from controllers import SkyhookOnOff, law_spec

    spec = {
        "base": {"t_end": 0.2, "metrics": ["seat_weighted_rms_m_s2"]},
        "scenarios": {"road": "road:class=C,speed_kmh=60,seed=1"},
        "laws": {"p": "passive"},
    }
    run_study(load_spec(spec), tmp_path, workers=1)
    path = tmp_path / STORE_NAME
    with sqlite3.connect(path) as db:  # recorded, no run of it
        db.execute("INSERT INTO definitions VALUES ('law h', 'passive_hard')")
    other = {**spec, "laws": {"p": "passive", "h": "passive_soft"}}
    assert run_study(load_spec(other), tmp_path, workers=1).new == 1
    spelt = {**spec, "scenarios": {"road": "road:speed_kmh=60, class=C, seed=1"}}
    assert run_study(load_spec(spelt), tmp_path, workers=1).reused == 1
    assert law_spec(SkyhookOnOff(k_sky=np.float64(3000.0))) == law_spec(SkyhookOnOff(k_sky=3000.0))
    row = {"inputs": {"scenario": "road", "law": "p", "x": 1.0}, "metrics": {}, "status": "ok"}
    with ResultStore(path) as store:
        count = len(store)
        with pytest.raises(ParameterError, match="its runs of law p are of 'passive'"):
            store.write([row], definitions={"law p": "passive_hard"})
        assert len(store) == count


def test_the_plan_counts_a_library_per_law_structure_a_speed_scheduled_filter_one_per_speed():
    """The plan's libraries are the law structures the runs compile, as ``sweep`` groups
    them: a Kalman filter designed for each road's speed makes one library per swept speed
    (the sensors' seed and the cab's values do not); skyhook on its band-limited estimator,
    which has no speed in it, one for both speeds. Checked against the structures of the
    laws the runs read, built as ``sweep`` builds them."""
    from cabctl import RoadExcitation, SensorSet
    from cabctl.design.study import plan_study
    from controllers import ClippedLQ, SkyhookOnOff
    from controllers.estimators import on_sensors

    def spec(law: str) -> dict:
        return {
            "base": {"t_end": 1.0, "metrics": ["seat_weighted_rms_m_s2"]},
            "scenarios": {"road": "road:class=C,speed_kmh=60,seed=1"},
            "laws": {"x": law},
            "sensors": {"set": "default"},
            "sweep": {
                "excitation.speed_kmh": [40.0, 60.0, 40.0],
                "sensors.seed": [1, 2],
                "mounts.*.damping": [1500.0, 2500.0],
            },
        }

    assert plan_study(load_spec(spec("clipped_lq"))).libraries == 2
    assert plan_study(load_spec(spec("skyhook_on_off"))).libraries == 1
    sensors = SensorSet.default(seed=1)

    def structures(law) -> int:
        roads = [RoadExcitation("C", v / 3.6, seed=1) for v in (40.0, 60.0)]
        return len({on_sensors(law, sensors, None, None, r).structure_key() for r in roads})

    assert (structures(ClippedLQ()), structures(SkyhookOnOff())) == (2, 1)


@pytest.mark.slow
def test_a_study_in_lanes_stores_the_numbers_of_one_batch_in_lanes(tmp_path):
    """``cabctl sweep --lanes`` with a run per batch (each alone in its call, the other
    lanes spare) stores, bit for bit, what one batch of all the runs in lanes gives: a
    run's numbers do not depend on its batch."""
    spec_file = tmp_path / "designs.toml"
    spec_file.write_text(
        '[base]\nt_end = 0.3\n[sweep]\n"mounts.*.damping" = [900.0, 1800.0, 2700.0]\n'
    )
    out = tmp_path / "study"
    res = subprocess.run(
        sweep_command(spec_file, out, "--lanes", "--batch", "1", "--threads"),
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert res.returncode == 0, res.stderr
    spec = load_spec(spec_file)
    together = evaluate_runs(spec, spec.runs(), lanes=True)
    want = {point_key(r["inputs"]): r["metrics"] for r in together}
    with ResultStore(out / STORE_NAME) as store:
        rows = store.rows()
    assert len(rows) == len(want) == 3
    for row in rows:
        for name, value in want[row["key"]].items():
            assert row[OUTPUT + name] == value, name
