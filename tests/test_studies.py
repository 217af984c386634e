"""Every study runs as a script in quick mode and writes its figures and JSON summary."""

from __future__ import annotations

import dataclasses
import importlib.util
import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

STUDIES = sorted((Path(__file__).parent.parent / "studies").glob("*.py"))


def _study_module(script):
    """A study script (a path, or the name of one in ``studies/``) imported as a module
    without running it."""
    if isinstance(script, str):
        script = next(s for s in STUDIES if s.stem == script)
    spec = importlib.util.spec_from_file_location(f"study_{script.stem}", script)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # as a script's: its dataclasses look their module up
    try:
        spec.loader.exec_module(module)
    finally:
        del sys.modules[spec.name]
    return module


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
    lanes = summary["lanes"]  # lanes on against off: the same runs flagged, the same metrics
    study = lanes.pop("design study, 2 processes")
    assert study["study_in_lanes_equals_sweep_in_lanes"] is True and study["ratio_median"] > 0
    cases = [case for case in lanes.values() if isinstance(case, dict)]
    assert len(cases) == 3
    for case in cases:
        assert case["same_divergence"] and case["largest_relative_difference"] < 1e-10
        assert case["ratio_median"] > 0 and case["lanes"] == lanes["lane_width"]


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


def check_truck_roads(out: Path) -> None:
    """The quick run's numbers are the library's: the tuned LQG on the sensors through the
    6x4 and tuned skyhook through the filter equal one ``simulate`` of the same road, seeds
    and law (the sweep and simulate share the engine: 1e-9 relative); the truck-to-filter
    ratios are those of the runs."""
    from cabctl import CabParams, RoadExcitation, SensorSet, simulate
    from controllers import ClippedLQ, SkyhookOnOff
    from controllers.estimators import KalmanEstimator

    module = _study_module("truck_roads")
    summary = json.loads((out / "truck_roads.json").read_text())
    sensors = summary["on_sensors"]
    (road_seed,), (sensor_seed,) = sensors["road_seeds"], sensors["sensor_seeds"]
    params = CabParams.default()
    for path, law, estimator in (
        ("6x4", ClippedLQ(**module.TUNED_LQG), KalmanEstimator()),
        ("filter", SkyhookOnOff(k_sky=module.TUNED_K_SKY), None),
    ):
        truck = None if path == "filter" else path
        run = simulate(
            params,
            RoadExcitation("C", 60 / 3.6, seed=road_seed, truck=truck),
            law,
            sensors["t_end_s"],
            sensors=SensorSet.default(seed=sensor_seed),
            estimator=estimator,
        )
        name = "lqg_tuned" if path == "6x4" else "skyhook_tuned"
        stored = sensors["runs"][path]["C_60kmh"][name]
        metrics = run.metrics(["seat_weighted_rms_m_s2", "max_mount_stroke_m"])
        for metric, value in metrics.items():
            assert stored[metric] == pytest.approx(value, rel=1e-9), metric
    ratio = summary["truck_against_filter"]["on_sensors"]["C_60kmh"]["passive"]["a_v"]
    by_path = sensors["runs"]
    assert ratio == pytest.approx(
        by_path["6x4"]["C_60kmh"]["passive"]["seat_weighted_rms_m_s2"]
        / by_path["filter"]["C_60kmh"]["passive"]["seat_weighted_rms_m_s2"]
    )
    assert set(summary["six_laws"]["runs"]) == {"filter", "6x4"}
    # the detector's share: the latch of one run through the truck, after the start-up hold
    import numpy as np

    from controllers import LyapunovTriggered

    latch = summary["detector"]
    law = LyapunovTriggered(base=SkyhookOnOff())
    road = RoadExcitation("C", 60 / 3.6, seed=latch["road_seeds"][0], truck="6x4")
    run = simulate(params, road, law, latch["t_end_s"])
    share = np.mean(run.signals["raised"][run.t > law.startup_s] > 0.5)
    assert latch["roads"]["6x4"]["C_60kmh"]["per_seed"][0] == pytest.approx(share, abs=1e-12)
    assert set(summary["reference_laws"]["roads"]["6x4"]["C_60kmh"]) == set(
        module.REFERENCE_LAWS[:3]
    )
    assert (out / "truck_roads.png").exists()


def check_jump(out: Path) -> None:
    """The quick run's folds and stepped sine are the library's (the same continuation and
    simulations: 1e-12); the stops make the jump: with them the branch folds twice and the
    stepped sine jumps, without them neither (strokes beyond the travel stop the rig)."""
    from cabctl import CabParams
    from cabctl.floquet import RESPONSE_ROWS, frequency_response, stepped_sine_response

    summary = json.loads((out / "jump.json").read_text())
    params = CabParams.default()
    case = summary["cases"]["air bellows + stops, 35 mm"]
    fr = frequency_response(
        params, "heave", 0.035, summary["span_hz"], "soft", bump_stops=True, switch=False
    )
    assert case["folds_hz"] == pytest.approx(fr.folds_hz.tolist(), rel=1e-12)
    assert len(case["folds_hz"]) == 2
    rig = stepped_sine_response(
        params, "heave", 0.035, case["stepped_sine"]["frequencies_hz"], "soft", bump_stops=True
    )
    z = RESPONSE_ROWS.index("z")
    assert case["stepped_sine"]["heave_up_m"] == pytest.approx(
        rig.amplitude_up[:, z].tolist(), rel=1e-12
    )
    assert case["stepped_sine"]["hysteresis_hz"]
    for name in ("linear springs", "air bellows"):
        assert "failed" in summary["cases"][f"{name}, 35 mm"]["stepped_sine"]
    assert len(list(out.glob("jump_*.png"))) == 2


def check_internal_resonance(out: Path) -> None:
    """The tunings hold by the library's own frequencies: Eq. 11's 2:1 at the reported
    bushing scale (1e-9) on a cab check_standing refuses; the tuned cab's roll-plane
    coupled modes (cabctl.linear.modes) at 2:1 (1e-6); the bound is the closed form of the
    cab's mass, roll inertia and mount height, and the modes never go below it."""
    import math

    from cabctl import CabParams, ParameterError, natural_frequencies
    from cabctl.cli.commands._common import check_standing
    from cabctl.linear.modes import coupled_modes

    summary = json.loads((out / "internal_resonance.json").read_text())
    base = CabParams.default()
    roll = summary["partial_frequencies"]["roll_lateral"]
    cab = dataclasses.replace(
        base,
        mounts=tuple(
            dataclasses.replace(m, bushing_stiffness=k)
            for m, k in zip(base.mounts, roll["bushing_stiffness_n_m"], strict=True)
        ),
    )
    lam = natural_frequencies(cab)
    assert lam["lambda4"] / lam["lambda2"] == pytest.approx(2.0, rel=1e-9)
    assert roll["stands"] is False
    with pytest.raises(ParameterError, match="cannot stand"):
        check_standing(cab)
    plane = summary["coupled_modes"]["roll_lateral"]
    r = plane["mount_height_m"] * math.sqrt(base.mass / base.inertia[0][0])
    assert plane["bound"] == pytest.approx(r + math.sqrt(1 + r * r), rel=1e-12)
    assert plane["least_ratio_over_bushing_sweep"] >= plane["bound"]
    tuned = summary["tuned_cabs"]["ratio 2, 0.02 rad"]
    f_lo, f_hi = tuned["modes_hz"]
    assert f_hi / f_lo == pytest.approx(2.0, rel=1e-6)
    modes = coupled_modes(_tuned_cab(base, summary["raised_height_m"], tuned))
    in_plane = sorted(
        (m.natural_frequency_hz for m in modes
         if m.energy_fractions["y"] + m.energy_fractions["theta"] > 0.5),
    )  # fmt: skip
    assert in_plane[-1] / in_plane[0] == pytest.approx(2.0, rel=1e-6)
    assert tuned["largest_lower_share_linear"] < 1e-3
    assert len(list(out.glob("internal_resonance_*.png"))) == 2


def _tuned_cab(base, height, case):
    """The undamped default cab with mounts ``height`` below the CG and the case's bars."""
    from cabctl import AntiRollBar

    mounts = tuple(
        dataclasses.replace(
            m, position=(m.position[0], m.position[1], -height), damping=0.0, bushing_damping=0.0
        )
        for m in base.mounts
    )
    k = case["bar_stiffness_n_m_rad"]
    return dataclasses.replace(
        base,
        mounts=mounts,
        rods=tuple(dataclasses.replace(r, damping=0.0) for r in base.rods),
        anti_roll_bars=(AntiRollBar("front", k / 2, 0.3), AntiRollBar("rear", k / 2, 0.3)),
    )


def check_resonance_types(out: Path) -> None:
    """Each type is shown by the case the docs name, and the numbers are the library's: the
    two-tone case simulated and classified again (1e-12); the parametric roll's Floquet
    growth rate is cabctl.stability's, and the envelope's is within 10 % of it."""
    from cabctl import CabParams, classify, parse_excitation, simulate, stability
    from cabctl.design.scenarios import scenario

    summary = json.loads((out / "resonance_types.json").read_text())
    cases = summary["cases"]
    for kind, (name, channel) in summary["shown"].items():
        assert cases[name]["kinds"][channel] == kind, (name, channel)
    params = CabParams.default()
    beating = cases["two_tones_beating"]
    run = simulate(params, parse_excitation(beating["excitation"]), t_end=beating["t_end_s"])
    again = classify(run, start_s=beating["window_s"][0]).to_dict()["channels"]
    for dof, numbers in again.items():
        for key, value in numbers.items():
            reported = beating["channels"][dof][key]
            if isinstance(value, float):
                assert reported == pytest.approx(value, rel=1e-12), (dof, key)
            else:
                assert reported == value, (dof, key)
    pr = cases["parametric_roll"]
    growth = stability(params, scenario("parametric_roll", params).excitation, "soft")
    assert pr["floquet_growth_rate_per_s"] == pytest.approx(growth.growth_rate_per_s, rel=1e-9)
    envelope = pr["channels"]["theta"]["growth_rate_per_s"]
    assert envelope == pytest.approx(growth.growth_rate_per_s, rel=0.1)
    assert len(list(out.glob("resonance_types_*.png"))) == 5
    _check_chassis_cases(summary, params)


def _check_chassis_cases(summary: dict, params) -> None:
    """The chassis cases run through the 6x4 and at its frame modes (the library's
    chassis_modes); the frame-torsion sine simulated and classified again gives the same
    verdicts (1e-12), steady in roll at the torsion frequency; the road through the truck
    is none of the three types in roll."""
    from cabctl import classify, parse_excitation, simulate
    from cabctl.cab.truck import TruckParams
    from cabctl.linear.chassis import chassis_modes

    cases = summary["cases"]
    modes = chassis_modes(TruckParams.default(params), params)
    f = summary["chassis_frequencies_hz"]
    for name in ("torsion", "bending"):
        assert f[name] == modes.by_motion(name).natural_frequency_hz
    for name in summary["chassis_cases"]:
        spec = cases[name]["excitation"]
        assert "truck=6x4" in spec or f"frequency={f['torsion']!r}" in spec, name
    sine = cases["frame_torsion_sine"]
    run = simulate(params, parse_excitation(sine["excitation"]), t_end=sine["t_end_s"])
    again = classify(run, start_s=sine["window_s"][0]).to_dict()["channels"]
    for dof, numbers in again.items():
        for key, value in numbers.items():
            reported = sine["channels"][dof][key]
            if isinstance(value, float):
                assert reported == pytest.approx(value, rel=1e-12, nan_ok=True), (dof, key)
            else:
                assert reported == value, (dof, key)
    theta = sine["channels"]["theta"]
    assert sine["kinds"]["theta"] == "steady"
    assert theta["carrier_frequency_hz"] == pytest.approx(f["torsion"], rel=0.01)
    assert cases["road_6x4"]["kinds"]["theta"] == "unclassified"


def check_lyapunov_conditions(out: Path) -> None:
    """The default cab's k_min case is the library's: the same run, dV4/dt by
    lyapunov_derivative along it (the positive share exactly), and the Floquet growth rate
    of cabctl.stability (1e-9); k_min is unstable there and k_max stable."""
    import numpy as np

    from cabctl import CabParams, parse_excitation, simulate, stability
    from cabctl.model.lyapunov import lyapunov_derivative
    from controllers import Passive

    summary = json.loads((out / "lyapunov_conditions.json").read_text())
    params = CabParams.default()
    case = summary["cases"]["spread 1, k_min"]
    sine = parse_excitation(summary["excitation"])
    k = tuple(case["k_z_n_s_m"])
    run = simulate(params, sine, Passive(k_z=k), t_end=summary["t_end_s"], x0=summary["x0"])
    f = lyapunov_derivative(params).map(run.t.size)
    _, rate = f(np.asarray(run.x).T, np.asarray(run.k_z).T, np.asarray(run.frame).T)
    tail = run.t >= run.t[-1] - summary["tail_s"]
    share = float(np.mean(np.asarray(rate)[0][tail] > 0))
    assert case["lateral_roll_positive_share_energy"] == share
    growth = stability(params, sine, k).growth_rate_per_s
    assert case["floquet_growth_rate_per_s"] == pytest.approx(growth, rel=1e-9)
    assert growth > 0 > summary["cases"]["spread 1, k_max"]["floquet_growth_rate_per_s"]
    assert len(list(out.glob("lyapunov_conditions_*.png"))) == 2


def check_table1(out: Path) -> None:
    """The quick run's numbers are the library's: each source's flags are
    adverse_ratios's at that speed with the truck under the cab; the frame sine of a source
    is the class-C band's differential part (iso8608_psd, isotropic_coherence) through the
    chassis's track transfer for a roll-type source (1e-9); its Floquet growth
    rate is cabctl.stability's (1e-9), and the verdict follows from it and the stroke."""
    import math

    import numpy as np

    from cabctl import CabParams, parse_excitation, stability
    from cabctl.cab.truck import TruckParams
    from cabctl.excitation.chassis import chassis_matrices, track_transfer
    from cabctl.excitation.road import iso8608_psd, isotropic_coherence
    from cabctl.linear import adverse_ratios

    summary = json.loads((out / "table1.json").read_text())
    assert set(summary["cabs"]) == {"default", "paper"}
    cabs = {"default": CabParams.default(), "paper": CabParams.symmetric()}
    for name, result in summary["cabs"].items():
        cab = cabs[name]
        truck = TruckParams.default(cab)
        for kmh in summary["speeds_kmh"]:
            matches = adverse_ratios(cab, truck=truck, speed_m_s=kmh / 3.6).matches
            rows = [r for r in result["sources"] if r["speed_kmh"] == kmh]
            assert {r["source"] for r in rows if r["flagged"]} == {
                m.source for m in matches if m.source is not None
            }
        row = next(r for r in result["sources"] if r["source"] == "frame_torsion")
        case = row["cases"]["C, k_min"]
        sine = parse_excitation(case["excitation"])
        v = row["speed_kmh"] / 3.6
        n = row["frequency_hz"] / v
        transfer = track_transfer(truck, chassis_matrices(truck, cab), np.array([n]), v)[0]
        assert row["track_pattern"] == "antiphase"
        gamma = float(isotropic_coherence(n, 2.0))  # the differential part of the band
        share = 0.5 * (1 - gamma)
        road = math.sqrt(2 * float(iso8608_psd(n, "C")) * share * n * summary["third_octave"])
        expected = road * np.abs(transfer[:, 0] - transfer[:, 1])
        assert np.allclose(np.abs(sine.amplitudes), expected, rtol=1e-9, atol=1e-15)
        growth = stability(cab, sine, "soft").growth_rate_per_s
        assert case["growth_rate_per_s"] == pytest.approx(growth, rel=1e-9)
        for r in result["sources"]:
            c = r["cases"]["C, k_min"]
            if c["growth_rate_per_s"] is not None and c["growth_rate_per_s"] > 0:
                assert c["verdict"] == "unstable"
            elif c["growth_rate_per_s"] is not None:
                resonant = c["stroke_ratio"] >= summary["resonant_stroke_ratio"]
                assert c["verdict"] == ("resonant" if resonant else "harmless")
    assert len(list(out.glob("table1_*.png"))) == 2


def check_three_measures(out: Path) -> None:
    """The reference (the default cab at k_min) is the library's: its parametric-roll
    Floquet growth rate is cabctl.stability's (1e-9) and positive, k_max's negative; the
    road run of k_max is simulate's (1e-12); the wider cab's mounts are the default's
    times the spread."""
    import numpy as np

    from cabctl import CabParams, parse_excitation, simulate, stability
    from controllers import Passive

    summary = json.loads((out / "three_measures.json").read_text())
    params = CabParams.default()
    measures = summary["measures"]
    reference = measures["default, k_min"]
    sine = parse_excitation(summary["excitations"]["parametric_roll"]["excitation"])
    steady = dataclasses.replace(sine, ramp_s=0.0)
    k_min = tuple(float(k) for k in params.damping_min)
    growth = stability(params, steady, k_min, parametric=True).growth_rate_per_s
    assert reference["floquet"]["parametric_roll"]["growth_rate_per_s"] == pytest.approx(
        growth, rel=1e-9
    )
    hard = measures["k_z raised: k_max"]["floquet"]["parametric_roll"]
    assert growth > 0 > hard["growth_rate_per_s"]
    road = summary["excitations"]["road"]
    k_max = tuple(float(k) for k in params.damping_max)
    run = simulate(params, parse_excitation(road["excitation"]), Passive(k_z=k_max),
                   t_end=road["t_end_s"])  # fmt: skip
    reported = measures["k_z raised: k_max"]["runs"]["road"]
    for key, value in reported.items():
        assert value == pytest.approx(float(run.metrics([key])[key]), rel=1e-12, abs=1e-15)
    wide = next(v for k, v in measures.items() if k.startswith("mounts x"))
    assert wide["cab"].endswith(f"mounts x{summary['spread']:g}")
    assert reference["against_reference"]["parametric_roll_cured"] is False
    assert np.isfinite(wide["band_worst_growth_rate_per_s"])
    assert len(list(out.glob("three_measures_*.png"))) == 2


def check_closed_loop_charts(out: Path) -> None:
    """The charts are the library's: the k_min chart recomputed (the same computation:
    1e-12), the skyhook point by ``stability`` (1e-9); at the parametric-roll point the
    triggered law's detector does not fire in the analysis (its latch is down at the end of
    the Lyapunov pair), so its growth rate is k_min's as a law (the same method: 1e-4, the
    settling differs) and positive; the decision run is the library's simulation (its
    raised share exactly), and where the roll fired the detector, the roll left is below
    1e-3 of k_min's."""
    import numpy as np

    from cabctl import CabParams, simulate
    from cabctl.excitation import Sine
    from cabctl.floquet import stability, stability_chart
    from controllers import LyapunovTriggered, PassiveSoft, SkyhookOnOff

    summary = json.loads((out / "closed_loop_charts.json").read_text())
    params = CabParams.default()
    f, a = summary["frequencies_hz"], summary["amplitudes_m"]
    assert set(summary["charts"]) == {"passive", "soft", "hard", "skyhook", "triggered", "lqg"}
    soft = stability_chart(params, "heave", f, a, "soft", workers=1)
    reported = np.array(summary["charts"]["soft"]["growth_rate_per_s"])
    assert reported == pytest.approx(soft.growth_rate_per_s, rel=1e-12, nan_ok=True)
    i, j = a.index(0.035), len(f) - 1  # 35 mm at 1.3158 Hz: where k_min rolls
    sine = Sine(amplitude_m=a[i], frequency_hz=f[j], pattern="heave")
    sky = stability(params, sine, law=SkyhookOnOff(), method="lyapunov")
    reported = summary["charts"]["skyhook"]["growth_rate_per_s"][i][j]
    assert reported == pytest.approx(sky.growth_rate_per_s, rel=1e-9)
    trig = stability(params, sine, law=LyapunovTriggered(), method="lyapunov")
    assert trig.lyapunov.state[trig.state_names.index("raised") + 1] == 0.0  # + the clock
    calm = stability(params, sine, law=PassiveSoft(), method="lyapunov")
    reported = summary["charts"]["triggered"]["growth_rate_per_s"][i][j]
    assert reported == pytest.approx(trig.growth_rate_per_s, rel=1e-9)
    assert reported == pytest.approx(calm.growth_rate_per_s, rel=1e-4) and reported > 0
    run = simulate(
        params,
        Sine(amplitude_m=a[i], frequency_hz=f[j], pattern="heave", ramp_s=summary["ramp_s"]),
        LyapunovTriggered(),
        t_end=summary["run_s"],
        x0={"theta": summary["roll_seed_rad"]},
    )
    share = float(np.mean(run.signals["raised"][run.t >= LyapunovTriggered().startup_s] > 0.5))
    case = summary["runs"]["triggered"][i][j]
    assert case["raised_share"] == share and case["first_fired_by"] == "lateral_roll"
    assert case["tail_roll_rad"] < 1e-3 * summary["runs"]["soft"][i][j]["tail_roll_rad"]
    assert len(list(out.glob("closed_loop_charts*.png"))) == 2


def check_speed_against_revision(out: Path) -> None:
    """Every workload timed on both trees in each pair, against the commit exported, and
    its speed-up the ratio of the pair's figures, the faster way round."""
    summary = json.loads((out / "speed_against_revision.json").read_text())
    module = _study_module("speed_against_revision")
    assert re.fullmatch(r"[0-9a-f]{40}", summary["revision"])
    assert list(summary["workloads"]) == list(module.WORKLOADS)
    for name, w in summary["workloads"].items():
        assert len(w["baseline"]) == len(w["checkout"]) == summary["pairs"] == 1
        _, _, higher_is_faster, _ = module.WORKLOADS[name]
        (b,), (c,) = w["baseline"], w["checkout"]
        assert b > 0 and c > 0
        assert w["speedup_median"] == pytest.approx(c / b if higher_is_faster else b / c)


def test_speed_against_revision_speedups_and_budgets():
    """A speed-up is checkout over baseline for a rate, baseline over checkout for a time;
    a budget's speed-up is the budget over the baseline's figure when it was set."""
    module = _study_module("speed_against_revision")
    rate = module.summarise("sweep", [100.0, 120.0, 110.0], [300.0, 240.0, 330.0])
    assert rate["speedup_median"] == pytest.approx(3.0)
    assert rate["speedup_range"] == pytest.approx([2.0, 3.0])
    assert rate["speedup_budgeted"] == pytest.approx(1000.0 / 320.0)
    assert rate["within_budget"] is False
    time_ = module.summarise("chart", [50.0, 60.0], [20.0, 30.0])
    assert time_["speedup_median"] == pytest.approx((2.5 + 2.0) / 2)
    assert time_["speedup_budgeted"] == pytest.approx(2.0) and time_["within_budget"] is True
    same = module.summarise("simulate", [10.0], [10.2])
    assert same["speedup_budgeted"] is None and same["within_budget"] is True


def test_speed_against_revision_refuses_what_it_cannot_compare(tmp_path):
    """A revision the checkout does not hold and a number of pairs below one are refused
    with one error line, before any work."""
    module = _study_module("speed_against_revision")
    with pytest.raises(SystemExit, match=r"^error: revision = 'no-such-rev': not a commit"):
        module.export("no-such-rev", tmp_path)
    with pytest.raises(SystemExit, match=r"^error: pairs = 0: expected at least 1"):
        module.main(["--pairs", "0", "--out", str(tmp_path)])
    assert not list(tmp_path.iterdir())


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
    "truck_roads": check_truck_roads,
    "jump": check_jump,
    "internal_resonance": check_internal_resonance,
    "resonance_types": check_resonance_types,
    "lyapunov_conditions": check_lyapunov_conditions,
    "table1": check_table1,
    "three_measures": check_three_measures,
    "closed_loop_charts": check_closed_loop_charts,
    "speed_against_revision": check_speed_against_revision,
}


@pytest.mark.parametrize("script", STUDIES, ids=[s.stem for s in STUDIES])
def test_every_study_imports_against_the_package_and_takes_quick_and_out(script):
    """The fast tier's check of the studies: each imports (every name it takes from cabctl
    and controllers exists) without running, and offers ``--quick`` and ``--out``."""
    module = _study_module(script)
    assert callable(module.main)
    source = script.read_text(encoding="utf-8")
    assert '"--quick"' in source and '"--out"' in source


#: Seconds a study's quick run may take: 600, and more for the one that runs every
#: workload on two trees, whose libraries a cold cache builds first (4 min 42 s measured on
#: a busy 2-core machine).
QUICK_TIMEOUT_S = {"speed_against_revision": 1200}


@pytest.mark.parametrize("script", STUDIES, ids=[s.stem for s in STUDIES])
@pytest.mark.slow
def test_study_runs_in_quick_mode(tmp_path, script):
    res = subprocess.run(
        [sys.executable, str(script), "--quick", "--out", str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=QUICK_TIMEOUT_S.get(script.stem, 600),
    )
    assert res.returncode == 0, res.stderr[-2000:]
    summaries = list(tmp_path.glob("*.json"))
    figures = list(tmp_path.glob("*.png"))
    assert summaries and figures
    for path in summaries:
        json.loads(path.read_text())
    if script.stem in CHECKS:
        CHECKS[script.stem](tmp_path)
