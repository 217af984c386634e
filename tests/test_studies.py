"""Every study runs as a script in quick mode and writes its figures and JSON summary."""

from __future__ import annotations

import importlib.util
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
    C loop and as CasADi's mapaccum record the same history to the last bit. The Floquet
    design metric's designs share the library its period map timing loaded."""
    summary = json.loads((out / "benchmark.json").read_text())
    assert summary["compiled_calls_identical"] is True
    assert summary["peak_roll_relative_difference"] < 1e-4
    assert summary["closed_loop_skyhook"]["peak_roll_relative_difference"] < 0.02
    floquet = summary["floquet"]
    assert floquet["chart_points"] == 6 and floquet["orbit_s"] > 0 and floquet["chart_s"] > 0
    designs = summary["floquet_design_metric"]  # one library, already loaded, for them all
    assert designs["designs"] == 4 and designs["compiles"] == designs["library_loads"] == 0


def _recomputed(excitation, law, t_end, x0=None) -> dict:
    from cabctl import CabParams, simulate
    from cabctl.sim.metrics import COMPARISON_METRICS

    run = simulate(CabParams.default(), excitation, law, t_end=t_end, x0=x0)
    return run.metrics(COMPARISON_METRICS)


def _assert_same_metrics(reported: dict, recomputed: dict) -> None:
    """The study's numbers are the library's: the same simulation, the same metrics (to
    1e-12, the JSON keeps every digit)."""
    assert set(reported) == set(recomputed)
    for name, value in recomputed.items():
        assert reported[name] == pytest.approx(value, rel=1e-12, abs=1e-15), name


def check_suppression(out: Path) -> None:
    from cabctl import CabParams
    from cabctl.design.scenarios import scenario
    from controllers import PassiveHard

    summary = json.loads((out / "suppression.json").read_text())
    assert set(summary["scenarios"]) == {"parametric_roll", "random_road"}
    sc = scenario("random_road", CabParams.default())
    reported = summary["scenarios"]["random_road"]["runs"]["passive_hard"]
    _assert_same_metrics(reported, _recomputed(sc.excitation, PassiveHard(), 10.0, sc.x0))
    assert len(list(out.glob("*_histories.png"))) == 2


def check_reference_laws(out: Path) -> None:
    from cabctl import CabParams
    from cabctl.excitation import Sine
    from cabctl.linear.modes import coupled_modes
    from controllers import SkyhookOnOff

    summary = json.loads((out / "reference_laws.json").read_text())
    f_roll = coupled_modes(CabParams.default()).by_motion("roll").natural_frequency_hz
    case = summary["results"][f"torsion_5mm_{f_roll:.2f}Hz"]
    assert len(case) == 10
    torsion = Sine(amplitude_m=0.005, frequency_hz=f_roll, pattern="torsion", ramp_s=1.0)
    _assert_same_metrics(case["skyhook_on_off"], _recomputed(torsion, SkyhookOnOff(), 2.0))


def check_road_coherence(out: Path) -> None:
    """The isotropic case's numbers are the library's (same simulation, to 1e-12); the
    coherence at the roll wavelength is the library's coherence at the reported mode;
    identical tracks give the front frame points no height difference at all (a property
    of the excitation, not of the cab, whose modes may change)."""
    import numpy as np

    from cabctl import CabParams, simulate
    from cabctl.excitation import isotropic_coherence, parse_excitation

    summary = json.loads((out / "road_coherence.json").read_text())
    results = summary["results"]
    assert set(results) == {"independent", "isotropic", "identical"}
    exc = parse_excitation(results["isotropic"]["excitation"])
    assert exc.track_correlation is None and exc.track_m == 2.0
    run = simulate(CabParams.default(), exc, t_end=summary["t_end_s"])
    m = run.metrics()
    reported = results["isotropic"]
    assert reported["peak_roll_deg"] == pytest.approx(np.degrees(m["peak_roll_rad"]), rel=1e-12)
    assert reported["max_stroke_mm"] == pytest.approx(1e3 * m["max_mount_stroke_m"], rel=1e-12)
    for axis in "yz":
        key = f"seat_rms_{axis}_m_s2"
        assert reported[key] == pytest.approx(m[key], rel=1e-12)
    v, f_roll = summary["speed_m_s"], summary["roll_mode_hz"]
    assert summary["roll_wavelength_m"] == pytest.approx(v / f_roll, rel=1e-12)
    gamma = float(isotropic_coherence(f_roll / v, 2.0))
    assert summary["coherence_at_roll_wavelength"] == pytest.approx(gamma, rel=1e-12)
    assert summary["frame_difference_rms_mm"]["identical"] == 0.0
    assert len(list(out.glob("road_coherence_*.png"))) == 2


def check_benchmark_sweep(out: Path) -> None:
    """Every execution path (threads, processes, Dask, cold and warm) stores the same
    numbers as one library call, bit for bit: the same compiled step on the same inputs."""
    summary = json.loads((out / "benchmark_sweep.json").read_text())
    assert summary["runs"] == summary["designs"] == 12
    assert summary["compiles_first_sweep"] <= 1
    assert len(summary["identical_results"]) == 8
    assert all(summary["identical_results"].values())
    assert summary["sweep_equals_study"] is True
    assert set(summary["one_cab_runs_per_s"]) == {"constant", "parametric"}
    assert summary["cluster_of_100_nodes"]["predicted_runs_per_s"] > 0


def check_model_based_design(out: Path) -> None:
    """The quick run's numbers are the library's: the tuned LQG on the default sensors and
    the Kalman estimate, simulated on the evaluation seeds, gives the reported a_v and
    stroke (a sweep against simulate: 1e-12); the comparison is the ratio of the reported
    numbers; the LQG was tuned within tuned skyhook's stroke; the supervisor's share is the
    latch's mean of its own run."""
    import numpy as np

    from cabctl import CabParams, RoadExcitation, SensorSet, simulate
    from controllers import ClippedLQ, LyapunovTriggered
    from controllers.estimators import KalmanEstimator

    summary = json.loads((out / "model_based_design.json").read_text())
    params = CabParams.default()
    tuning, evaluation = summary["tuning"], summary["evaluation"]
    sky, lqg = tuning["skyhook"], tuning["lqg"]
    assert lqg["stroke_limit_m"] == sky["optimum"]["max_mount_stroke_m"]
    assert lqg["info"]["sensors"]["estimator"] == "KalmanEstimator"
    assert sky["info"]["sensors"]["estimator"] == "BandLimitedEstimator"
    assert set(evaluation["road_seeds"]).isdisjoint(tuning["road_seeds"])
    assert tuning["sensor_seed"] not in evaluation["sensor_seeds"]
    weights = lqg["optimum"]["values"]
    road = RoadExcitation("C", 60 / 3.6, seed=evaluation["road_seeds"][0])
    sensors = SensorSet.default(seed=evaluation["sensor_seeds"][0])
    t_end = evaluation["t_end_s"]
    run = simulate(
        params,
        road,
        ClippedLQ(**weights),
        t_end=t_end,
        sensors=sensors,
        estimator=KalmanEstimator(),
    )
    case = summary["results"]["C_60kmh"]
    for name, value in run.metrics(["seat_weighted_rms_m_s2", "max_mount_stroke_m"]).items():
        assert case["lqg_tuned"][name] == pytest.approx(value, rel=1e-12), name
    row = summary["against_tuned_skyhook"]["lqg_tuned"]["cases"]["C_60kmh"]
    a_v = {k: case[k]["seat_weighted_rms_m_s2"] for k in ("lqg_tuned", "skyhook_tuned")}
    assert row["a_v_improvement"] == pytest.approx(1 - a_v["lqg_tuned"] / a_v["skyhook_tuned"])
    law = LyapunovTriggered(base=ClippedLQ(**weights))
    run = simulate(params, road, law, t_end=t_end, sensors=sensors, estimator=KalmanEstimator())
    share = float(np.mean(run.signals["raised"][run.t > law.startup_s] > 0.5))
    assert summary["triggered"]["cases"]["C_60kmh"]["raised_share"] == share
    cost = summary["cost"]
    assert cost["ratio_median"] > 0 and set(cost["first_run"]) == {
        "lqg_on_sensors",
        "skyhook_ideal",
    }
    assert len(list(out.glob("model_based_design_*.png"))) == 3


def check_estimation(out: Path) -> None:
    """The quick run is on held-out seeds, class C at 60 km/h: the tracks model's worst
    mount is within the bound tests/test_estimators.py measured (17 % with a 15 % margin),
    and below the four-point model's."""
    summary = json.loads((out / "estimation.json").read_text())
    assert set(summary["road_seeds"]).isdisjoint(summary["tuning_seeds"]["road"])
    assert set(summary["sensor_seeds"]).isdisjoint(summary["tuning_seeds"]["sensor"])
    cases = summary["cases"]
    assert cases["kalman_tracks/C/60"]["worst"] <= 0.17 * 1.15
    assert cases["kalman_tracks/C/60"]["worst"] < cases["kalman_points/C/60"]["worst"]
    # in the cab's band (0.5-20 Hz) the error is smaller than over the whole band: what the
    # band leaves out is the road's long waves (measured 4-5 % against 12-17 %)
    tracks = cases["kalman_tracks/C/60"]
    assert tracks["band_worst"] < tracks["worst"] and summary["band_hz"] == [0.5, 20.0]
    drive = summary["long_drive"]
    assert drive["counted_after_s"] == 10.0 and len(drive["runs"]) == 1
    assert 0 < drive["band_worst"] < drive["worst"] < 1


def check_truck_chassis(out: Path) -> None:
    """The road through a truck starts without a jolt: on every seed the first second's
    largest stroke is below the rest's; the filter case is today's road (its spec has no
    truck) and the modes are the library's."""
    from cabctl import CabParams
    from cabctl.cab.truck import TruckParams
    from cabctl.linear.chassis import chassis_modes

    summary = json.loads((out / "truck_chassis.json").read_text())
    for name in ("6x4", "4x2"):
        for r in summary["results"][name].values():
            assert r["stroke_first_second_mm"] < r["stroke_after_3s_mm"]
            assert "truck=" in r["road"]
    assert all("truck=" not in r["road"] for r in summary["results"]["filter"].values())
    bounce = chassis_modes(TruckParams.default(), CabParams.default()).by_motion("bounce")
    assert summary["modes_hz"]["6x4"]["bounce"] == bounce.natural_frequency_hz
    assert (out / "truck_transmissibility.png").exists()


#: Study-specific checks of the quick run's output.
CHECKS = {
    "benchmark_engine": check_benchmark,
    "benchmark_sweep": check_benchmark_sweep,
    "model_based_design": check_model_based_design,
    "suppression": check_suppression,
    "reference_laws": check_reference_laws,
    "road_coherence": check_road_coherence,
    "estimation": check_estimation,
    "truck_chassis": check_truck_chassis,
}


@pytest.mark.parametrize("script", STUDIES, ids=[s.stem for s in STUDIES])
def test_every_study_imports_against_the_package_and_takes_quick_and_out(script):
    """The fast tier's check of the studies: each imports (every name it takes from cabctl
    and controllers exists) without running, and offers ``--quick`` and ``--out``."""
    spec = importlib.util.spec_from_file_location(f"study_{script.stem}", script)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # as a script's: its dataclasses look their module up
    try:
        spec.loader.exec_module(module)
    finally:
        del sys.modules[spec.name]
    assert callable(module.main)
    source = script.read_text(encoding="utf-8")
    assert '"--quick"' in source and '"--out"' in source


@pytest.mark.parametrize("script", STUDIES, ids=[s.stem for s in STUDIES])
@pytest.mark.slow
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
