"""The triggered law's detector (CUSUM on the normalised log-energy growth) and its
supervisor mode over a base law."""

from __future__ import annotations

import numpy as np
import pytest

from cabctl import CabParams, ParameterError
from cabctl.core.signals import STATES
from cabctl.excitation import RoadExcitation
from cabctl.linear.models import general_model
from cabctl.model.lyapunov import SUBSYSTEMS
from cabctl.sim.batch import sweep
from cabctl.sim.engine import get_engine
from cabctl.sim.simulation import simulate
from controllers import LyapunovTriggered, Passive, SkyhookOnOff, check_law
from controllers.protocol import law_function, parameter_vector, state_layout, state_vector
from controllers.triggered import energy_scales

CAB = CabParams.default()
ROAD = RoadExcitation("C", 60 / 3.6, seed=1)


def test_energy_scale_is_the_energy_at_the_stroke_fraction():
    """Roll: theta_ref = f * clearance / max|y_i| (vertical mounts: the stroke per radian
    of roll is |y_i|), E = 1/2 K_theta theta_ref^2 with K from the general model."""
    K = general_model(CAB).stiffness
    theta_ref = 0.02 * 0.035 / 0.655
    E = energy_scales(CAB, 0.02)
    assert E[0] == pytest.approx(0.5 * K[3, 3] * theta_ref**2, rel=1e-9)
    z_ref = 0.02 * 0.035
    assert E[2] == pytest.approx(0.5 * K[2, 2] * z_ref**2, rel=1e-9)
    np.testing.assert_allclose(energy_scales(CAB, 0.04), 4 * E, rtol=1e-12)


def _run_detector(law, theta, omega_x, period=5e-3, rate_bias_per_s=0.0):
    """Step the compiled law (law_function) on a prescribed roll history; returns the
    CUSUM of the roll subsystem and the latch per step. ``rate_bias_per_s`` adds ``b x``
    to the roll coordinates of the ``xdot`` the law is given (an estimate whose model
    derivative is not the rate of its own history: ``dV/dt`` along it is ``2 b V`` more)."""
    f = law_function(law, CAB, period)
    z = state_vector(law, CAB)
    theta_par = parameter_vector(law, CAB)
    layout = state_layout(law)
    i_theta, i_w = STATES.index("theta"), STATES.index("omega_x")
    S, raised = [], []
    for k in range(len(theta) - 1):
        x = np.zeros(12)
        x[i_theta], x[i_w] = theta[k], omega_x[k]
        xdot = np.zeros(12)
        xdot[i_theta] = omega_x[k]
        xdot[i_w] = (omega_x[k + 1] - omega_x[k]) / period  # consistent with the history
        xdot[[i_theta, i_w]] += rate_bias_per_s * x[[i_theta, i_w]]
        out = f(state=z, x=x, xdot=xdot, time=k * period, parameters=theta_par)
        z = np.asarray(out["state_next"]).ravel()
        values = layout.unpack(z)
        S.append(values["cusum"][0])
        raised.append(values["raised"])
    return np.array(S), np.array(raised)


def test_cusum_grows_at_the_energy_growth_rate_less_the_drift_and_stays_quiet_on_a_steady_one():
    """Synthetic roll theta = A(t) sin(w t). Exponential A = A0 e^(sigma t), sigma = 0.3
    1/s, 14-50 mrad over 6-10 s, 200-2000 times the energy scale (1.07 mrad of roll):
    d/dt ln(1 + V/E) -> 2 sigma = 0.6 1/s (below the 1 1/s cap), so S rises at
    2 sigma - nu = 0.4 1/s once armed; measured over 6-10 s within 5 % (the window's lag
    and the 2w ripple of the averaged V are below that). A steady oscillation of the
    same size: ln V is constant, S stays below 0.05 (its averaged ripple), far below the
    alarm level."""
    law = LyapunovTriggered(alarm_level=1e6, window_s=1.4)
    period, w, sigma = 5e-3, 2 * np.pi * 0.7, 0.3
    t = np.arange(0, 10.0 + period, period)
    for kind in ("growing", "steady"):
        A = 0.05 * (np.exp(sigma * (t - 10.0)) if kind == "growing" else np.ones_like(t))
        dA = sigma * A if kind == "growing" else 0 * A
        theta = A * np.sin(w * t)
        omega = dA * np.sin(w * t) + A * w * np.cos(w * t)
        S, _ = _run_detector(law, theta, omega, period)
        if kind == "growing":
            k6, k10 = round(6.0 / period), len(S) - 1
            slope = (S[k10] - S[k6]) / (t[k10] - t[k6])
            assert slope == pytest.approx(2 * sigma - law.drift_per_s, rel=0.05)
        else:
            assert S.max() < 0.05
        assert np.all(S[: round(law.startup_s / period) - 1] == 0)  # held during start-up


def test_energy_rate_by_difference_grows_as_the_models_and_ignores_a_biased_derivative():
    """``energy_rate="difference"`` takes <dV/dt> as the change of <V> over the step. On a
    history consistent with its derivative it is the model rate: the same growth slope
    2 sigma - nu within 5 % (as above). Given a steady oscillation with a derivative biased
    by b x (b = 0.5 1/s: dV/dt along that "model" is 2 b V more, a growth rate of 1 1/s
    though the energy is constant), the model rate accumulates it at up to g_max - nu =
    0.8 1/s (S > 4 by t = 10 s; 5.6 if at once at the cap), while the difference stays
    below the 0.05 of the steady ripple: it reads what the energy does."""
    period, w, sigma = 5e-3, 2 * np.pi * 0.7, 0.3
    t = np.arange(0, 10.0 + period, period)
    A = 0.05 * np.exp(sigma * (t - 10.0))
    theta = A * np.sin(w * t)
    omega = sigma * A * np.sin(w * t) + A * w * np.cos(w * t)
    difference = LyapunovTriggered(alarm_level=1e6, window_s=1.4, energy_rate="difference")
    S, _ = _run_detector(difference, theta, omega, period)
    k6, k10 = round(6.0 / period), len(S) - 1
    assert (S[k10] - S[k6]) / (t[k10] - t[k6]) == pytest.approx(2 * sigma - 0.2, rel=0.05)

    steady = 0.05 * np.sin(w * t), 0.05 * w * np.cos(w * t)
    S_model, _ = _run_detector(
        LyapunovTriggered(alarm_level=1e6, window_s=1.4, energy_rate="model"),
        *steady, period, rate_bias_per_s=0.5,
    )  # fmt: skip
    S_difference, _ = _run_detector(difference, *steady, period, rate_bias_per_s=0.5)
    assert S_model[-1] > 4.0
    assert S_difference.max() < 0.05


def test_energy_rate_default_is_the_model_on_the_true_state_and_the_difference_on_an_estimate():
    import dataclasses

    from controllers.protocol import Estimate, Sensors

    true = Sensors.symbols()
    estimate = Estimate(**{f.name: getattr(true, f.name) for f in dataclasses.fields(true)})
    assert LyapunovTriggered().rate_of(true) == "model"
    assert LyapunovTriggered().rate_of(estimate) == "difference"
    assert LyapunovTriggered(energy_rate="model").rate_of(estimate) == "model"
    assert LyapunovTriggered(energy_rate="difference").rate_of(true) == "difference"
    with pytest.raises(ParameterError, match="energy_rate"):
        LyapunovTriggered(energy_rate="finite")


def test_supervised_law_equals_its_base_exactly_when_never_triggered():
    """The latch never rises (alarm level out of reach): k_z and the base's signals equal
    the base law's run to the last bit; the state to round-off (1e-12 of its largest
    value; measured 3e-16 absolute: the two compiled steps share the arithmetic but not
    the order of every common subexpression)."""
    base = SkyhookOnOff(k_sky=5000.0)
    alone = simulate(CAB, ROAD, base, t_end=6.0)
    supervised = simulate(CAB, ROAD, LyapunovTriggered(base=base, alarm_level=1e9), t_end=6.0)
    assert supervised.signals["raised"].max() == 0.0
    np.testing.assert_array_equal(supervised.k_z, alone.k_z)
    np.testing.assert_allclose(supervised.x, alone.x, rtol=0, atol=1e-12 * np.abs(alone.x).max())
    for name in base.signal_names:
        np.testing.assert_array_equal(supervised.signals[name], alone.signals[name])


@pytest.mark.slow
def test_supervisor_raises_all_mounts_to_k_high_when_triggered():
    """Passive soft base at 1 kN s/m; a tiny alarm level, no start-up, a 1 s hold: the
    first step over the level raises k_z to k_max on every mount."""
    law = LyapunovTriggered(
        base=Passive(k_z=1000.0), alarm_level=1e-6, release_level=0.0, startup_s=0.0, hold_s=1.0
    )
    r = simulate(CAB, ROAD, law, t_end=3.0)
    raised = r.signals["raised"] > 0.5
    start = int(np.argmax(raised))
    assert raised.any() and start > 0
    end = start + (int(np.argmax(~raised[start:])) if not raised[start:].all() else 10**9)
    assert start > 400  # the valve has left the initial (passive) damping by then
    np.testing.assert_allclose(r.k_z[200:start], 1000.0, rtol=1e-4)
    settled = r.k_z[start + 200 : end]  # 200 ms after the rise: 13 valve time constants
    assert len(settled) >= 100
    np.testing.assert_allclose(settled, np.broadcast_to(CAB.damping_max, settled.shape), rtol=1e-4)


@pytest.mark.slow
def test_check_law_checks_the_bases_parameters_and_a_sweep_does_not_recompile():
    law = LyapunovTriggered(base=SkyhookOnOff())
    report = check_law(law, CAB)
    assert "base.k_sky" in report.checked_fields and "alarm_level" in report.checked_fields
    assert "base_k_sky" in report.parameters.names
    laws = [LyapunovTriggered(base=SkyhookOnOff(k_sky=k)) for k in (2000.0, 8000.0)]
    assert laws[0].structure_key() == laws[1].structure_key()
    assert get_engine(CAB, laws[0]) is get_engine(CAB, laws[1])
    result = sweep(CAB, ROAD, laws, t_end=2.0, metrics=["seat_rms_z_m_s2"])
    np.testing.assert_allclose(result.parameters["base_k_sky"][:, 0], [2000.0, 8000.0])
    a, b = result.metrics["seat_rms_z_m_s2"]
    assert abs(a - b) > 0.01 * max(a, b)  # the base's gain reached the compiled step


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"base": "skyhook"}, r"base = 'skyhook': expected a control law"),
        ({"base": LyapunovTriggered()}, "cannot supervise another triggered law"),
        ({"base": SkyhookOnOff(), "k_low": 500.0}, "k_low = 500 .* while calm the base"),
        ({"watch": ()}, "watch = \\(\\): expected one or more"),
        ({"watch": ("vertical", "vertical")}, "given twice"),
        ({"hold_s": -1.0}, r"hold_s = -1\.0 \[s\]: must not be negative"),
    ],
)
def test_invalid_supervisor_and_detector_values(kwargs, match):
    with pytest.raises(ParameterError, match=match):
        LyapunovTriggered(**kwargs)


def _detector_study():
    """``studies/detector.py`` as a module (its numpy replay of the detector)."""
    import importlib.util
    import sys
    from pathlib import Path

    path = Path(__file__).parent.parent / "studies" / "detector.py"
    spec = importlib.util.spec_from_file_location("detector_study", path)
    study = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = study  # its dataclasses look their module up
    spec.loader.exec_module(study)
    return study


def test_replay_of_the_harness_equals_the_compiled_detector():
    """studies/detector.py replays variants on recorded V, dV/dt: its numpy twin gives the
    compiled law's CUSUM to round-off (1e-9 of the alarm level)."""
    study = _detector_study()
    law = LyapunovTriggered(alarm_level=1e9)
    r = simulate(CAB, ROAD, law, t_end=8.0)
    V = np.column_stack([r.signals[f"V_{s}"][:-1:5] for s in SUBSYSTEMS])
    dV = np.column_stack([r.signals[f"dV_dt_{s}"][:-1:5] for s in SUBSYSTEMS])
    p = law.parameters(CAB)
    _, S = study.replay_cusum(
        V,
        dV,
        p["energy_scale"],
        p["window_s"],
        p["drift_per_s"],
        p["max_rate_per_s"],
        p["startup_s"],
        5e-3,
    )
    recorded = np.column_stack([r.signals[f"cusum_{s}"][:-1:5] for s in SUBSYSTEMS])
    assert S.max() > 0.1  # the comparison is not vacuous
    np.testing.assert_allclose(S, recorded, atol=1e-9)


@pytest.mark.slow
def test_on_sensors_the_detector_reads_the_energy_the_true_state_has():
    """The supervisor over an LQG on the default sensors and the Kalman estimate, class C
    road at 90 km/h (road seed 303, sensor seed 33), 20 s, never raising. Its CUSUM (the
    energy rate by difference, the default on an estimate) is within 0.15 (a sixth of the
    0.9 alarm) of the detector replayed on the true state of the same run; measured 0.13
    for roll, 0.05 for pitch, whose peaks are 0.45 and 0.97. Replayed with the model's
    derivative at the estimate instead (the recorded ``dV_dt``), the pitch CUSUM is 2.1
    off and reaches 2.25: a false alarm the true state does not have."""
    from cabctl import SensorSet
    from cabctl.model.lyapunov import lyapunov_functions
    from controllers import ClippedLQ
    from controllers.estimators import KalmanEstimator

    study = _detector_study()
    law = LyapunovTriggered(
        base=ClippedLQ(stroke_scale=0.0152, force_scale=1067.0), alarm_level=1e9
    )
    r = simulate(
        CAB,
        RoadExcitation("C", 90 / 3.6, seed=303),
        law,
        t_end=20.0,
        sensors=SensorSet.default(seed=33),
        estimator=KalmanEstimator(),
    )
    p = law.parameters(CAB)
    args = (p["energy_scale"], p["window_s"], p["drift_per_s"], p["max_rate_per_s"])
    args = (*args, p["startup_s"], 5e-3)
    V_true = np.asarray(lyapunov_functions(CAB)(r.x[:-1:5].T)).T
    _, S_true = study.replay_cusum(V_true, np.gradient(V_true, 5e-3, axis=0), *args)
    V_estimate = np.column_stack([r.signals[f"V_{s}"][:-1:5] for s in SUBSYSTEMS])
    model_rate = np.column_stack([r.signals[f"dV_dt_{s}"][:-1:5] for s in SUBSYSTEMS])
    _, S_model = study.replay_cusum(V_estimate, model_rate, *args)
    S = np.column_stack([r.signals[f"cusum_{s}"][:-1:5] for s in SUBSYSTEMS])
    watched = [list(SUBSYSTEMS).index(w) for w in law.watch]
    assert np.abs(S - S_true)[:, watched].max() < 0.15
    assert S_true[:, watched].max() > 0.5  # not vacuous: the road moves the statistic
    assert np.abs(S_model - S_true)[:, watched].max() > 1.0
