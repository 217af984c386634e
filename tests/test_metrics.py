"""The metrics registry: each metric's numpy reducer against closed forms, and its compiled
accumulator (in a sweep) against the reducer on the same run."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cabctl import CabParams, ParameterError
from cabctl.core.signals import MOUNT_NAMES, STATES
from cabctl.excitation import RoadExcitation, Sine
from cabctl.sim.batch import sweep
from cabctl.sim.metrics import COMPARISON_METRICS, METRICS, SUMMARY_METRICS, evaluate
from cabctl.sim.result import SimulationResult
from cabctl.sim.simulation import simulate
from controllers import LyapunovTriggered, PassiveSoft, SkyhookOnOff

DEFAULT = CabParams.default()


def test_registry_entries_are_complete_and_the_sets_are_in_it():
    for name, metric in METRICS.items():
        assert metric.name == name and metric.unit and metric.description
        suffix = name.rsplit("_", 1)[-1]
        assert suffix in {"rad", "m", "s2", "75", "fraction"}, name  # the unit in the name
    assert set(SUMMARY_METRICS) <= set(METRICS) and set(COMPARISON_METRICS) <= set(METRICS)


def _synthetic(dt=1e-3, duration=4.0, amplitude=0.8, frequency=4.0):
    """A made-up record: roll, strokes and seat z as sines, k_z stepping at mid-run."""
    t = np.arange(round(duration / dt) + 1) * dt
    n = t.size
    x = np.zeros((n, 12))
    x[:, STATES.index("theta")] = 0.02 * np.sin(2 * np.pi * 0.5 * t)
    outputs = {name: x[:, i] for i, name in enumerate(STATES)}
    for i, m in enumerate(MOUNT_NAMES):
        outputs[f"stroke_{m}"] = (0.01 + 0.005 * i) * np.cos(2 * np.pi * 1.0 * t)
    outputs["seat_acceleration_x"] = np.zeros(n)
    outputs["seat_acceleration_y"] = np.zeros(n)
    outputs["seat_acceleration_z"] = amplitude * np.sin(2 * np.pi * frequency * t)
    k_z = np.where((t < duration / 2)[:, None], DEFAULT.damping_min, DEFAULT.damping_max)
    return SimulationResult(
        t=t,
        x=x,
        k_z=k_z,
        outputs=outputs,
        frame=np.zeros((n, 24)),
        info={"dt_s": dt},
        params=DEFAULT,
    )


def test_reducers_against_closed_forms():
    """Peaks of sampled sines (the grid hits the crests: exact); r.m.s. of a whole number
    of periods A / sqrt(2) (exact on a uniform grid but for the one extra end sample:
    rel 1e-3); the ISO 2631-1 value of a 4 Hz vertical sine: A / sqrt(2) |Wk(4 Hz)| with
    |Wk(4 Hz)| = 0.967 (ISO 2631-1 Table 3, given to 3 digits: abs 0.002), to 2 % for the
    filter's start-up transient in a 4 s record; the VDV of a sine (3/8 A_w^4 T)^(1/4),
    likewise; the raised fraction of k_z at k_max for the second half (one sample)."""
    from cabctl.comfort import weighting_magnitude

    r = _synthetic()
    m = evaluate(r, list(METRICS))
    assert m["peak_roll_rad"] == pytest.approx(0.02, rel=1e-12)
    assert m["max_mount_stroke_m"] == pytest.approx(0.025, rel=1e-12)
    assert m["peak_pitch_rad"] == 0.0 and m["peak_yaw_rad"] == 0.0
    assert m["seat_rms_z_m_s2"] == pytest.approx(0.8 / math.sqrt(2), rel=1e-3)
    gain = float(weighting_magnitude("Wk", 4.0))
    assert gain == pytest.approx(0.967, abs=0.002)
    assert m["seat_weighted_rms_m_s2"] == pytest.approx(0.8 / math.sqrt(2) * gain, rel=0.02)
    vdv = (3 / 8 * (0.8 * gain) ** 4 * 4.0) ** 0.25
    assert m["vdv_m_s1_75"] == pytest.approx(vdv, rel=0.02)
    assert m["k_z_raised_fraction"] == pytest.approx(0.5, abs=1 / r.t.size)


@pytest.mark.parametrize(
    ("law", "excitation"),
    [
        (SkyhookOnOff(), RoadExcitation("C", seed=2)),
        (LyapunovTriggered(window_s=0.5), Sine(amplitude_m=0.006, frequency_hz=0.9)),
        (PassiveSoft(), Sine(amplitude_m=0.004, frequency_hz=0.42, pattern="torsion")),
    ],
    ids=["skyhook-road", "triggered-sine", "passive-torsion"],
)
@pytest.mark.slow
def test_every_metric_agrees_between_the_reducer_and_the_compiled_accumulator(law, excitation):
    """The same run recorded (simulate, numpy reducers) and accumulated (sweep, compiled):
    both see the same n + 1 samples, so they agree to round-off. 1e-10 relative covers the
    different summation order and the filter recursions run in C instead of scipy's
    sosfilt over 2500 samples; counts (the raised fraction) agree exactly."""
    names = list(METRICS)
    t_end = 2.5
    accumulated = sweep(DEFAULT, excitation, [law], t_end=t_end, metrics=names)
    recorded = simulate(DEFAULT, excitation, law, t_end=t_end).metrics(names)
    assert not accumulated.diverged.any()
    for name in names:
        assert accumulated.metrics[name][0] == pytest.approx(recorded[name], rel=1e-10), name
    if isinstance(law, SkyhookOnOff):
        assert 0 < recorded["k_z_raised_fraction"] < 1  # the case is not vacuous


def test_unknown_metric_names_are_rejected_with_the_known_ones():
    with pytest.raises(ParameterError, match=r"unknown \['seat_rms'\]; known: peak_roll_rad"):
        evaluate(_synthetic(), ["seat_rms"])
