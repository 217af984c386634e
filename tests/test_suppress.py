"""Scenarios, the law comparison and the `cabctl suppress` contract."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from cabctl import CabParams, ParameterError, SensorSet
from cabctl.core.signals import STATES
from cabctl.design.scenarios import PARAMETRIC_RATIO, SCENARIOS, scenario
from cabctl.design.suppress import BEST_IS_LEAST, TIE_TOLERANCE, compare_laws
from cabctl.excitation import parse_excitation
from cabctl.linear.modes import coupled_modes
from cabctl.sim.metrics import COMPARISON_METRICS, raised_fraction
from cabctl.sim.simulation import simulate
from controllers import PassiveHard, PassiveSoft, SkyhookOnOff

CAB = CabParams.default()


def test_every_scenario_builds_for_the_default_cab():
    """Each scenario's JSON description survives a round trip and its excitation spec
    rebuilds the very excitation that runs; the frequencies follow the cab's soft modes."""
    for name in SCENARIOS:
        sc = scenario(name, CAB)
        doc = sc.to_dict()
        assert json.loads(json.dumps(doc)) == doc
        assert doc["name"] == name and doc["t_end_s"] == sc.t_end > 0
        assert parse_excitation(doc["excitation"]["spec"]) == sc.excitation
        assert set(sc.x0) <= set(STATES)
    roll_hz = coupled_modes(CAB.with_damping(CAB.damping_min)).by_motion("roll")
    parametric = scenario("parametric_roll", CAB).excitation
    assert parametric.frequency_hz == pytest.approx(
        PARAMETRIC_RATIO * roll_hz.damped_frequency_hz, rel=1e-12
    )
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
    histories = c.plot_histories()
    assert [a.get_ylabel() for a in histories.axes] == [
        "roll θ [deg]",
        "pitch ψ [deg]",
        "largest |stroke| [mm]",
        "mean k_z, 0.25 s\nmoving average [kN s/m]",
        "detector S [-]",
    ]
    roll = histories.axes[0].get_lines()
    assert [line.get_label() for line in roll] == ["passive_soft", "passive_hard"]
    np.testing.assert_allclose(
        roll[1].get_ydata(), np.degrees(c.results["passive_hard"].outputs["theta"])
    )
    bars = c.plot_metrics().axes
    assert len(bars) == len(COMPARISON_METRICS)
    assert [a.get_ylabel() for a in c.plot().axes] == [a.get_ylabel() for a in bars]
    heights = [p.get_height() for p in bars[0].patches]
    expected = [np.degrees(c.metrics[n]["peak_roll_rad"]) for n in laws]
    np.testing.assert_allclose(heights, expected)
    assert bars[3].get_title() == "seat a_v, ISO 2631-1 [m/s²] (least outlined)"
    lines = c.table().splitlines()
    assert lines[0].startswith("roll_resonance: ")
    assert lines[1].split()[:3] == ["law", "roll", "[deg]"] and set(lines[2]) == {"-"}
    soft = lines[3].split()
    assert soft[0] == "passive_soft"
    assert float(soft[1]) == pytest.approx(
        np.degrees(c.metrics["passive_soft"]["peak_roll_rad"]), abs=5e-4
    )


@pytest.mark.slow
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
    laws = {"passive_design", "passive_soft", "passive_hard", "lyapunov_triggered", "skyhook"}
    laws.add("triggered_over_skyhook")
    assert set(runs) == laws
    # the road alongside: comfort where the cab is stable; the supervisor over skyhook
    # keeps skyhook's comfort there (within 5 %, the harness's target) and is not raised
    road = doc["road"]["runs"]
    assert doc["road"]["scenario"]["name"] == "random_road" and set(road) == laws
    sky, supervised = road["skyhook"], road["triggered_over_skyhook"]
    assert supervised["seat_weighted_rms_m_s2"] <= 1.05 * sky["seat_weighted_rms_m_s2"]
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
    # (the target of the detector harness: a cut of at least 75 %; the triggered law alone
    # detects the roll only once it has grown, so it cuts less)
    soft_roll = runs["passive_soft"]["peak_roll_rad"]
    assert runs["triggered_over_skyhook"]["peak_roll_rad"] <= 0.25 * soft_roll
    assert runs["lyapunov_triggered"]["peak_roll_rad"] < soft_roll
    # the cab's own dampers are in the comparison, and each metric names its best law
    assert doc["labels"]["passive_design"] == "passive"
    for metric, names in doc["best"].items():
        least = min(m[metric] for m in runs.values())
        assert all(runs[n][metric] <= least * (1 + 1e-3) for n in names), metric
    assert json.loads((out / "suppress.json").read_text()) == doc
    names = ("suppress_histories.png", "suppress_metrics.png", "suppress_road_metrics.png")
    for name in names:
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("option", ["--scenario", "--road"])
def test_cli_suppress_bad_scenario(tmp_path, option):
    res = subprocess.run(
        [
            sys.executable,
            "-m",
            "cabctl",
            "suppress",
            option,
            "bogus",
            "--out",
            str(tmp_path / "o"),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert res.returncode == 2
    assert res.stderr.startswith(f"error: {option} = 'bogus': neither a scenario"), res.stderr
    assert not (tmp_path / "o").exists()


def test_laws_compared_on_any_case_by_spec():
    """A case as an excitation spec, laws as specs beside objects: named as given, the
    least value of each metric named in the table and the summary."""
    laws = {"design": "passive", "sky": "skyhook_on_off:k_sky=4000", "hard": PassiveHard()}
    c = compare_laws(
        CAB, "sine:amplitude=0.003,frequency=0.7,pattern=torsion", laws, t_end=1.0, name="tors"
    )
    assert list(c.metrics) == ["design", "sky", "hard"]
    assert c.scenario.name == "tors" and c.scenario.t_end == 1.0
    assert c.labels == {"design": "passive", "sky": "skyhook on-off", "hard": "passive hard"}
    assert set(c.best) == set(BEST_IS_LEAST)
    for metric, names in c.best.items():
        least = min(m[metric] for m in c.metrics.values())
        assert c.metrics[names[0]][metric] == least
        assert all(c.metrics[n][metric] <= least * (1 + TIE_TOLERANCE) for n in names)
    last = c.table().splitlines()[-1]
    assert last.startswith("least: roll ") and "a_v " in last
    assert c.to_dict()["best"] == c.best
    with pytest.raises(ParameterError, match=r"law 'skyhok': unknown law"):
        compare_laws(CAB, "roll_resonance", {"x": "skyhok"}, t_end=0.1)
    with pytest.raises(ParameterError, match=r"neither a scenario .* nor an excitation spec"):
        compare_laws(CAB, "roll_resonanse", t_end=0.1)


def test_cli_suppress_any_laws_on_any_cases(tmp_path):
    out = tmp_path / "out"
    args = ["--law", "design=passive", "--law", "skyhook_on_off:k_sky=4000"]
    args += ["--excitation", "tors=sine:amplitude=0.003,frequency=0.7,pattern=torsion"]
    args += ["--excitation", "bump:height=0.02,length=0.5,speed=5", "--t-end", "0.5"]
    res = subprocess.run(
        [sys.executable, "-m", "cabctl", "suppress", *args, "--json", "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert res.returncode == 0, res.stderr
    doc = json.loads(res.stdout)
    assert list(doc["cases"]) == ["tors", "bump:height=0.02,length=0.5,speed=5"]
    for case in doc["cases"].values():
        assert list(case["runs"]) == ["design", "skyhook_on_off:k_sky=4000"]
        assert case["scenario"]["t_end_s"] == 0.5
    names = sorted(p.name for p in out.iterdir())
    assert names == [
        "suppress.json",
        "suppress_bump_height_0_02_length_0_5_speed_5_histories.png",
        "suppress_bump_height_0_02_length_0_5_speed_5_metrics.png",
        "suppress_tors_histories.png",
        "suppress_tors_metrics.png",
    ]


def test_cli_suppress_runs_the_laws_on_sensors(tmp_path):
    # --sensors: each law on the estimate from those sensors, the numbers of the library's
    # compare_laws(sensors=...) to the last digit (the same compiled library)
    from controllers.sensing import SensorSet

    case = "sine:amplitude=0.003,frequency=1.5,pattern=heave"
    out = tmp_path / "out"
    args = ["--law", "sky=skyhook_on_off", "--excitation", f"c={case}", "--t-end", "0.5"]
    args += ["--sensors", "default:seed=2", "--json", "--out", str(out)]
    res = subprocess.run(
        [sys.executable, "-m", "cabctl", "suppress", *args],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert res.returncode == 0, res.stderr
    doc = json.loads(res.stdout)
    assert doc["sensors"] == "default:seed=2"
    got = doc["cases"]["c"]["runs"]["sky"]
    want = compare_laws(CAB, case, {"sky": "skyhook_on_off"}, 0.5, sensors=SensorSet.default(2))
    exact = compare_laws(CAB, case, {"sky": "skyhook_on_off"}, 0.5)
    a_v = "seat_weighted_rms_m_s2"
    assert got[a_v] == want.metrics["sky"][a_v] != exact.metrics["sky"][a_v]


def test_the_comparison_figures_keep_many_runs_apart():
    """Twelve runs, two of one law: each named as given, in its own colour, the legend
    outside the axes, each triggered law's raised time shaded in its colour, the damper
    panel a moving average (a switching law's duty cycle, not a solid block)."""
    from cabctl.design.suppress import moving_average
    from controllers import LyapunovTriggered, Passive, SkyhookOnOff

    laws = {f"sky {k:g}": SkyhookOnOff(k_sky=k) for k in (1000.0, 2000.0, 3000.0, 4000.0)}
    laws |= {f"passive {k:g}": Passive(k_z=k) for k in (1000.0, 2000.0, 4000.0, 6000.0)}
    laws |= {"soft": PassiveSoft(), "hard": PassiveHard()}
    eager = {"startup_s": 0.0, "alarm_level": 0.05, "release_level": 0.0, "drift_per_s": 0.0}
    laws |= {"trig": LyapunovTriggered(**eager)}  # raises within 4 s on the torsion
    laws |= {"trig over sky": LyapunovTriggered(base=SkyhookOnOff(), startup_s=0.0)}
    c = compare_laws(CAB, "roll_resonance", laws, t_end=4.0)
    fig = c.plot_histories()
    for ax in fig.axes[:4]:
        lines = ax.get_lines()
        assert [line.get_label() for line in lines] == list(laws)
        styles = {(line.get_color(), line.get_linestyle()) for line in lines}
        assert len({line.get_color() for line in lines}) == 12 and len(styles) == 12
        assert ax.get_legend() is None  # no legend over the data
    (legend,) = fig.legends
    assert [t.get_text() for t in legend.get_texts()] == list(laws)
    detector = fig.axes[4]
    assert [line.get_label() for line in detector.get_lines()] == ["trig", "trig over sky"]
    raised = c.results["trig"].signals["raised"] > 0.5
    assert raised.any()  # the eager detector raised: its shading is drawn in its colour
    colour = detector.get_lines()[0].get_color()
    from matplotlib.colors import to_rgba

    shaded = [p for p in detector.patches if p.get_facecolor()[:3] == to_rgba(colour)[:3]]
    assert shaded
    sky = c.results["sky 4000"]
    drawn = fig.axes[3].get_lines()[3].get_ydata()
    np.testing.assert_allclose(drawn, moving_average(sky.t, sky.k_z.mean(axis=1), 0.25) / 1e3)
    assert np.ptp(drawn) < np.ptp(sky.k_z.mean(axis=1) / 1e3)  # smoother than the command
    bars = c.plot_metrics().axes[0]
    assert [t.get_text() for t in bars.get_xticklabels()] == list(laws)
    outlined = [p for p in bars.patches if p.get_linewidth() == 2.0]
    assert len(outlined) == len(c.best["peak_roll_rad"])


def test_moving_average_keeps_the_mean_and_the_length():
    from cabctl.design.suppress import moving_average

    t = np.arange(0.0, 2.0, 0.001)
    square = np.where((t * 20) % 1 < 0.5, 8.0, 0.5)  # 20 Hz switching, duty 50 %
    smooth = moving_average(t, square, 0.25)
    assert smooth.shape == square.shape
    np.testing.assert_allclose(smooth[300:-300], 4.25, atol=0.05)  # the duty cycle's mean
    np.testing.assert_array_equal(moving_average(t, square, 0.0), square)  # no window
    np.testing.assert_array_equal(moving_average(t, square, 0.0005), square)  # under a sample


def test_compare_laws_reports_each_law_to_a_progress_callback():
    calls = []
    laws = {"soft": PassiveSoft(), "hard": PassiveHard()}
    compare_laws(CAB, "roll_resonance", laws, t_end=0.1, progress=lambda *c: calls.append(c))
    assert calls == [(1, 2), (2, 2)]


@pytest.mark.slow
def test_compare_laws_on_sensors_runs_each_law_on_them():
    """``sensors=`` runs every law on the sensors, each on its default estimator: its
    metrics are simulate's on them; None and the ideal set are the comparison without."""
    case = "sine:amplitude=0.005,frequency=1.2"
    laws = {"skyhook": SkyhookOnOff()}
    sensors = SensorSet.default(seed=3)
    plain = compare_laws(CAB, case, laws, t_end=0.5)
    ideal = compare_laws(CAB, case, laws, t_end=0.5, sensors=SensorSet.ideal())
    assert ideal.metrics == plain.metrics
    on = compare_laws(CAB, case, laws, t_end=0.5, sensors=sensors)
    run = simulate(CAB, parse_excitation(case), SkyhookOnOff(), t_end=0.5, sensors=sensors)
    assert on.metrics["skyhook"] == pytest.approx(run.metrics(COMPARISON_METRICS), rel=1e-12)
    assert "estimated_mount_velocity_front_left" in on.results["skyhook"].signals
    assert on.metrics != plain.metrics


def test_the_laws_are_a_mapping_of_at_least_one():
    with pytest.raises(TypeError, match=r"laws = \[.*\]: expected a mapping name -> control law"):
        compare_laws(CAB, "random_road", [SkyhookOnOff()], t_end=0.1)
    with pytest.raises(ParameterError, match=r"laws = \{\}: name at least one law"):
        compare_laws(CAB, "random_road", {}, t_end=0.1)
