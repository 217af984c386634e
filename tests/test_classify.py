"""cabctl.classify on the cab's own simulations (one case per oscillation type the model
shows), on measured channels in a CSV file and on arrays; the channel file format; the
superposition of excitations the two-tone cases use."""

from __future__ import annotations

import numpy as np
import pytest

from cabctl import CabParams, ParameterError, classify, parse_excitation, simulate
from cabctl.core.channels import read_channels, write_channels
from cabctl.design.scenarios import scenario
from cabctl.excitation import Sine, Superposition
from cabctl.linear.modes import coupled_modes
from cabctl.sim.classify import mode_frequencies
from controllers import Passive
from controllers.estimators import KalmanEstimator

P = CabParams.default()

#: Two lateral frame tones 0.8 Hz apart near the cab's lateral mode (5.5 Hz), and two
#: 0.3 Hz apart: the cab beats and rattles in roll at the frame's difference frequency.
BEATING = "sine:amplitude=0.002,frequency=5.0,axis=y + sine:amplitude=0.002,frequency=5.8,axis=y"
RATTLE = "sine:amplitude=0.002,frequency=5.3,axis=y + sine:amplitude=0.0015,frequency=5.6,axis=y"


@pytest.fixture(scope="module")
def parametric_run():
    """The parametric-roll scenario (frame heave 35 mm at 1.85 x the soft roll mode, soft
    dampers) over its first 14 s, while the roll grows from 1 mrad."""
    sc = scenario("parametric_roll", P)
    return simulate(P, sc.excitation, Passive(k_z=float(P.damping_min[0])), 14.0, x0=sc.x0)


def test_parametric_roll_is_classic_resonance(parametric_run):
    """From 6 s (after the ramp and the start-up) to 14 s the roll envelope grows steadily
    at a low carrier: classic resonance; its carrier is the excitation frequency (the roll
    follows the heave 1:1), and the growth rate is that of the envelope's own fit."""
    c = classify(parametric_run, channels=["theta", "z"], start_s=6.0)
    theta = c["theta"]
    assert theta.kind == "classic_resonance", theta.reason
    f_exc = scenario("parametric_roll", P).excitation.frequency_hz
    assert theta.carrier_frequency_hz == pytest.approx(f_exc, rel=0.02)
    t, env = theta.t, theta.envelope
    rate = np.polyfit(t - t[0], np.log(env), 1)[0]
    assert theta.growth_rate_per_s == pytest.approx(rate, rel=1e-9)
    assert c["z"].kind == "steady", c["z"].reason  # the heave just follows the frame


def test_resonance_at_the_roll_mode_is_steady():
    """Frame torsion at the roll mode: a large but steady forced response; the carrier is
    the excitation frequency and the nearest mode the roll mode."""
    sc = scenario("roll_resonance", P)
    c = classify(simulate(P, sc.excitation, t_end=30.0), channels=["theta"], start_s=10.0)
    v = c["theta"]
    assert v.kind == "steady", v.reason
    assert v.carrier_frequency_hz == pytest.approx(sc.excitation.frequency_hz, rel=0.01)
    assert v.nearest_mode == "roll"
    roll = coupled_modes(P).by_motion("roll").natural_frequency_hz
    assert v.nearest_mode_hz == roll and v.mode_ratio == pytest.approx(
        v.carrier_frequency_hz / roll
    )


@pytest.mark.parametrize(
    ("spec", "kind", "f_mod"), [(BEATING, "beating", 0.8), (RATTLE, "rattle", 0.3)]
)
def test_two_tones_beat_or_rattle(spec, kind, f_mod):
    """Two lateral frame tones: roll and lateral motion at the lower tone, modulated at the
    tones' difference (1 %): beating for 0.8 Hz on 5 Hz, rattle for 0.3 Hz on 5.3 Hz."""
    run = simulate(P, parse_excitation(spec), t_end=20.0)
    c = classify(run, channels=["theta", "y"], start_s=2.0)
    for name in ("theta", "y"):
        assert c[name].kind == kind, c[name].reason
        assert c[name].modulation_frequency_hz == pytest.approx(f_mod, rel=0.01)
        assert c[name].nearest_mode == "lateral"


def test_random_road_is_not_a_resonance():
    sc = scenario("random_road", P)
    c = classify(simulate(P, sc.excitation, t_end=30.0), start_s=5.0)
    assert all(v.kind == "unclassified" for v in c.values()), c.table()


def test_csv_round_trip_gives_the_same_verdicts(tmp_path, parametric_run):
    """A run saved by SimulationResult.save (header without units) and by write_channels
    (with units) classifies as the run itself, number for number (the CSV keeps 9 and 10
    significant digits: 1e-6 relative)."""
    direct = classify(parametric_run, start_s=6.0)
    path = tmp_path / "run.csv"
    parametric_run.save(path)
    from_file = classify(path, start_s=6.0)
    assert from_file.kinds() == direct.kinds()
    assert from_file["theta"].unit == "rad" and from_file["z"].unit == "m"
    assert from_file["theta"].growth_rate_per_s == pytest.approx(
        direct["theta"].growth_rate_per_s, rel=1e-6
    )
    other = tmp_path / "measured.csv"
    write_channels(
        other, parametric_run.t, {"roll": parametric_run.state("theta")}, {"roll": "rad"}
    )
    measured = read_channels(other)
    assert measured.units == {"roll": "rad"}
    assert classify(measured, start_s=6.0)["roll"].kind == "classic_resonance"


def test_arrays_and_modes():
    t = np.arange(0.0, 20.0, 1e-3)
    y = np.sin(2 * np.pi * 5.0 * t) + 0.5 * np.sin(2 * np.pi * 5.8 * t)
    c = classify({"theta": y}, t=t, params=P)
    assert c["theta"].kind == "beating" and c["theta"].unit == "rad"
    assert c.modes_hz == mode_frequencies(P)
    assert c["theta"].nearest_mode == "lateral"


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("", "empty"),
        ("x [m],t [s]\n0,0\n", "first column is 'x'"),
        ("t [ms],x\n0,0\n", r"time column unit \[ms\]"),
        ("t,x,x\n0,1,2\n", "'x' is given twice"),
        ("t\n0\n", "no channel besides the time"),
        ("t,x\n0,1\n1,2,3\n", "line 3: 3 values, the header names 2"),
        ("t,x\n0,abc\n", "line 2: 'abc' is not a number"),
        ("t,x\n0,nan\n", r"line 2, column 'x': nan is not finite"),
        # a window of the record (up to its last time) would have dropped the rows after
        (
            "t,x\n" + "".join(f"{k / 10},{k % 3}\n" for k in range(40)) + "1.05,0\n",
            r"line 42, column 't': 1.05 \[s\] is not after the time before it, 3.9 s",
        ),
        ("t,x\n0,1\n0.1,2\n0.1,3\n", r"line 4, column 't': 0.1 \[s\] is not after"),
    ],
)
def test_bad_channel_files(tmp_path, text, match):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(ParameterError, match=match):
        read_channels(path)


def test_bad_classify_calls(parametric_run):
    with pytest.raises(ParameterError, match=r"channels \['nope'\]: not in the record"):
        classify(parametric_run, channels=["nope"])
    with pytest.raises(ParameterError, match=r"window start_s = 20.0"):
        classify(parametric_run, start_s=20.0)
    with pytest.raises(ParameterError, match="give the times"):
        classify({"a": np.zeros(100)})
    with pytest.raises(ParameterError, match="cannot read channel file"):
        classify("/nonexistent/run.csv")


def test_superposition_is_the_sum_of_its_parts():
    """Inputs and samples of a sum equal the sums of the parts' (exactly: the same
    arithmetic); the spec round-trips; a nested sum flattens."""
    a = Sine(amplitude_m=0.002, frequency_hz=5.0, axis="y")
    b = Sine(amplitude_m=0.003, frequency_hz=1.2, pattern="torsion", ramp_s=1.0)
    s = Superposition((a, b))
    t = np.linspace(0.0, 3.0, 301)
    np.testing.assert_array_equal(s.inputs(t, P), a.inputs(t, P) + b.inputs(t, P))
    m = s.sample(t, P)
    np.testing.assert_allclose(m.velocity, a.sample(t, P).velocity + b.sample(t, P).velocity)
    assert parse_excitation(s.to_spec()) == s
    assert Superposition((s, a)).parts == (a, b, a)
    assert s.speed_m_s is None  # two sines: no vehicle speed
    road = parse_excitation("road:class=C,speed_kmh=72,seed=1")
    assert Superposition((a, road)).speed_m_s == pytest.approx(20.0)
    on_road = KalmanEstimator().for_excitation(Superposition((a, road)))
    assert on_road.speed == pytest.approx(20.0)  # the filter is scheduled on the road's speed
    with pytest.raises(ParameterError, match="needs two or more"):
        Superposition((a,))
    with pytest.raises(ParameterError, match=r"parts\[1\]"):
        Superposition((a, "sine"))


def test_a_thinned_record_gives_the_same_verdict():
    """A run recorded every 7th step (7 ms, the last step kept) classifies as the full
    record: the same kind, the modulation frequency within 1e-4 (the envelope's samples
    differ, not the motion)."""
    excitation = parse_excitation(BEATING)
    full = classify(simulate(P, excitation, t_end=12.0), channels=["theta"], start_s=2.0)
    thin_run = simulate(P, excitation, t_end=12.0, record_every=7)
    thin = classify(thin_run, channels=["theta"], start_s=2.0)
    assert thin["theta"].kind == full["theta"].kind == "beating"
    assert thin["theta"].modulation_frequency_hz == pytest.approx(
        full["theta"].modulation_frequency_hz, rel=1e-4
    )


def test_an_unclassified_channel_plots_its_reason_without_a_warning():
    import warnings

    import matplotlib

    matplotlib.use("Agg")
    verdicts = classify(simulate(P, None, t_end=0.5, x0={"theta": 0.01}), channels=["theta"])
    assert verdicts["theta"].kind == "unclassified"
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        fig = verdicts.plot()
    texts = [t.get_text() for t in fig.axes[0].texts]
    assert texts == [verdicts["theta"].reason]
    assert fig.axes[0].get_title() == "theta: unclassified"
