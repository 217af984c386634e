"""The oscillation-type classifier on synthetic signals whose envelopes are known in closed
form, its thresholds and its invalid inputs (cabctl.core.oscillation)."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from scipy import signal

from cabctl.core.errors import ParameterError
from cabctl.core.oscillation import (
    KINDS,
    OscillationThresholds,
    analytic_envelope,
    analyze_channel,
    classify_channels,
)

DT = 1e-3
T = np.arange(0.0, 20.0, DT)


def tone(f_hz, t=T, phase=0.0):
    return np.sin(2 * np.pi * f_hz * t + phase)


def test_envelope_of_two_sines_is_the_closed_form():
    """|A1 e^{i w1 t} + A2 e^{i w2 t}| = sqrt(A1^2 + A2^2 + 2 A1 A2 cos((w1 - w2) t)): the
    analytic envelope matches it to 1e-3 of A1 from ten carrier periods off the ends (the
    band-pass rings at the record's abrupt ends: 0.6 % of A1 between 5 and 10 periods in)."""
    y = tone(5.0) + 0.5 * tone(5.8)
    exact = np.sqrt(1.25 + np.cos(2 * np.pi * 0.8 * T))
    env = analytic_envelope(y, DT, 5.0, 1.0)
    inner = (T > 2.0) & (T < T[-1] - 2.0)
    assert np.max(np.abs(env[inner] - exact[inner])) < 1e-3
    near = (T > 1.0) & (T < T[-1] - 1.0)
    assert np.max(np.abs(env[near] - exact[near])) < 0.006


@pytest.mark.parametrize("sigma", [0.1, 0.2, 0.35])
def test_exponential_growth_rate_and_classic_resonance(sigma):
    """e^{sigma t} sin(2 pi 1 Hz t): the growth rate within 1 % of sigma (fitted over 14 s),
    a depth below 0.1 (the band-pass cuts the tails of the growing tone's spectrum and
    rings at the record's end: up to 8 % of the envelope at sigma = 0.35 1/s), a low
    carrier: classic resonance."""
    v = analyze_channel(T, np.exp(sigma * T) * tone(1.0), "theta", "rad")
    assert v.growth_rate_per_s == pytest.approx(sigma, rel=0.01)
    assert v.carrier_frequency_hz == pytest.approx(1.0, abs=0.01)
    assert v.modulation_depth < 0.1
    assert v.kind == "classic_resonance", v.reason


@pytest.mark.parametrize(("f1", "f2", "a2"), [(5.0, 5.8, 0.5), (6.0, 7.0, 1.0), (4.0, 4.6, 0.7)])
def test_two_close_sines_beat_at_the_difference(f1, f2, a2):
    """sin(2 pi f1 t) + a2 sin(2 pi f2 t): the envelope is modulated at |f1 - f2| (within
    1 %) to the depth a2 (within 0.02), regularly; |f1 - f2| >= 0.1 f1: beating."""
    v = analyze_channel(T, tone(f1) + a2 * tone(f2, phase=0.4))
    assert v.modulation_frequency_hz == pytest.approx(abs(f2 - f1), rel=0.01)
    assert v.modulation_depth == pytest.approx(min(a2, 1.0), abs=0.02)
    assert v.modulation_regularity > 0.9
    assert abs(v.growth_rate_per_s) < 0.01
    assert v.kind == "beating", v.reason


@pytest.mark.parametrize(("f_mod", "m"), [(0.2, 0.5), (0.3, 0.3), (0.25, 0.8)])
def test_slow_amplitude_modulation_is_rattle(f_mod, m):
    """(1 + m cos(2 pi f_mod t)) sin(2 pi 5 Hz t): modulated at f_mod (1 %) to the depth m
    (within 0.02); f_mod < 0.1 f_c: rattle."""
    v = analyze_channel(T, (1 + m * np.cos(2 * np.pi * f_mod * T)) * tone(5.0))
    assert v.modulation_frequency_hz == pytest.approx(f_mod, rel=0.01)
    assert v.modulation_depth == pytest.approx(m, abs=0.02)
    assert v.kind == "rattle", v.reason


def test_depth_against_a_quadratic_trend():
    """The depth of 1 + 0.5 cos is 0.5 to 1e-3 against the default straight-line trend; a
    quadratic trend (trend_degree 2, for an envelope that levels off) takes some of the
    3.8 cycles' modulation into the trend: within 0.02."""
    y = (1 + 0.5 * np.cos(2 * np.pi * 0.2 * T)) * tone(5.0)
    assert analyze_channel(T, y).modulation_depth == pytest.approx(0.5, abs=1e-3)
    v = analyze_channel(T, y, thresholds=OscillationThresholds(trend_degree=2))
    assert v.modulation_depth == pytest.approx(0.5, abs=0.02)


def test_growing_rattle_keeps_its_growth_rate_and_its_modulation():
    """A slowly modulated tone that also grows at 0.1 1/s: the growth rate within 3 % (the
    modulation's 3.4 cycles bias the fit a little), the modulation still found: rattle."""
    y = np.exp(0.1 * T) * (1 + 0.4 * np.cos(2 * np.pi * 0.2 * T)) * tone(5.0)
    v = analyze_channel(T, y)
    assert v.growth_rate_per_s == pytest.approx(0.1, rel=0.03)
    assert v.modulation_frequency_hz == pytest.approx(0.2, rel=0.02)
    assert v.kind == "rattle", v.reason


def test_steady_sine_with_offset_and_drift_is_steady():
    y = 0.003 + 0.01 * T + 0.02 * tone(1.3, phase=0.3)
    v = analyze_channel(T, y, "z", "m", modes_hz={"heave": 1.29, "pitch": 1.02})
    assert v.kind == "steady", v.reason
    assert v.amplitude == pytest.approx(0.02, rel=1e-3)
    assert v.nearest_mode == "heave" and v.mode_ratio == pytest.approx(1.3 / 1.29, rel=1e-3)


def test_decay_is_a_free_response_not_steady():
    v = analyze_channel(T, np.exp(-0.3 * T) * tone(3.0))
    assert v.growth_rate_per_s == pytest.approx(-0.3, rel=0.01)
    assert v.kind == "unclassified" and "decaying" in v.reason


@pytest.mark.parametrize("seed", range(5))
def test_white_noise_is_broadband(seed):
    y = np.random.default_rng(seed).standard_normal(T.size)
    v = analyze_channel(T, y)
    assert v.kind == "unclassified" and "broadband" in v.reason


@pytest.mark.parametrize("seed", range(8))
def test_narrow_band_noise_is_not_called_a_resonance(seed):
    """Noise through a resonator (5 Hz, Q 10): its random envelope is not periodic (the
    correlation one modulation period later stays below 0.5): unclassified or steady,
    never rattle or beating. (A resonator ten times narrower, Q 30, gave 1 rattle in 20
    seeds: its envelope then varies as slowly as a real modulation.)"""
    b, a = signal.iirpeak(5.0 / 500.0, 10.0)
    y = signal.lfilter(b, a, np.random.default_rng(seed).standard_normal(T.size))
    v = analyze_channel(T, y)
    assert v.kind in ("unclassified", "steady"), v.reason


def test_a_low_carrier_modulation_and_a_high_carrier_growth_are_unclassified():
    beats = analyze_channel(T, tone(0.8) + 0.5 * tone(1.0))
    assert beats.kind == "unclassified" and "low carrier" in beats.reason
    growth = analyze_channel(T, np.exp(0.2 * T) * tone(5.0))
    assert growth.kind == "unclassified" and "growing" in growth.reason


def test_thresholds_move_the_verdict():
    """The boundary between rattle and beating is beating_ratio: 0.16 f_c beats by default
    and rattles with the boundary at 0.2; a 5 Hz growth is classic resonance once the
    high-frequency boundary is above it."""
    y = tone(5.0) + 0.5 * tone(5.8)
    assert analyze_channel(T, y).kind == "beating"
    slow = OscillationThresholds(beating_ratio=0.2)
    assert analyze_channel(T, y, thresholds=slow).kind == "rattle"
    high = OscillationThresholds(high_frequency_hz=8.0)
    assert analyze_channel(T, np.exp(0.2 * T) * tone(5.0), thresholds=high).kind == (
        "classic_resonance"
    )


def test_uneven_samples_are_resampled():
    """Jittered sample times give the same numbers as the even grid (within 1 %)."""
    rng = np.random.default_rng(3)
    t = np.sort(T + rng.uniform(-2e-4, 2e-4, T.size))
    v = analyze_channel(t, np.exp(0.2 * t) * tone(1.0, t))
    assert v.growth_rate_per_s == pytest.approx(0.2, rel=0.01)


def test_classification_mapping_dict_and_plot():
    c = classify_channels(
        T,
        {"a": tone(5.0) + 0.5 * tone(5.8), "b": np.exp(0.2 * T) * tone(1.0)},
        units={"a": "m"},
        modes_hz={"roll": 0.72},
        source="synthetic",
    )
    assert set(c) == {"a", "b"} and len(c) == 2
    assert c.kinds() == {"a": "beating", "b": "classic_resonance"}
    doc = json.loads(json.dumps(c.to_dict()))
    assert doc["channels"]["a"]["unit"] == "m" and doc["channels"]["b"]["unit"] == "-"
    assert doc["channels"]["b"]["nearest_mode"] == "roll"
    assert doc["thresholds"] == dataclasses.asdict(OscillationThresholds())
    assert all(v.kind in KINDS for v in c.values())
    fig = c.plot()
    assert fig.axes[0].get_ylabel() == "a [m]" and fig.axes[-1].get_xlabel() == "time [s]"
    with pytest.raises(KeyError, match="no channel 'c'"):
        c["c"]


def test_a_flat_channel_has_no_oscillation():
    v = analyze_channel(T, np.full(T.size, 0.2))
    assert v.kind == "unclassified" and v.reason == "no oscillation"
    assert v.to_dict()["carrier_frequency_hz"] is None


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"high_frequency_hz": -1.0}, r"thresholds.high_frequency_hz = -1.0 \[Hz\]: must be pos"),
        ({"growth_factor": 1.0}, r"thresholds.growth_factor = 1.0 \[-\]: must be above 1"),
        ({"modulation_depth": 1.5}, r"thresholds.modulation_depth = 1.5 \[-\]: must be below 1"),
        ({"trend_degree": 7}, r"thresholds.trend_degree = 7 \[-\]"),
        ({"growth_rate_per_s": float("nan")}, r"growth_rate_per_s = nan \[1/s\]: must be fin"),
        ({"min_frequency_hz": 5.0, "max_frequency_hz": 2.0}, r"must be below max_frequency_hz"),
    ],
)
def test_invalid_thresholds(kwargs, match):
    with pytest.raises(ParameterError, match=match):
        OscillationThresholds(**kwargs)


@pytest.mark.parametrize(
    ("t", "y", "match"),
    [
        (T[:10], np.zeros(10), "10 samples; at least 32"),
        (T, np.zeros(T.size - 1), "values against"),
        (T[::-1], tone(1.0), r"times must increase"),
        (T, np.where(T > 3, np.nan, 0.0), "must be finite"),
        (T[::-1], tone(1.0), r"t\[1\] = 19\.998 \[s\]: times must increase \(t\[0\] = 19\.999 s\)"),
        (
            T * 1e-300,
            tone(1.0),
            r"sampling step 1e-303 \[s\] \(the median\): must be at least 1e-09 s",
        ),
    ],
)
def test_invalid_histories(t, y, match):
    with pytest.raises(ParameterError, match=match):
        analyze_channel(t, y, "theta")
