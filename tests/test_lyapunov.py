"""The Lyapunov-derivative-triggered law: its dV/dt, its detector, its effect."""

from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np
import pytest

from cabctl import CabParams, ParameterError, linear
from cabctl.core.signals import STATES
from cabctl.design.scenarios import scenario
from cabctl.excitation import Sine
from cabctl.model.lyapunov import lyapunov_derivative, lyapunov_functions, paper_eq14
from cabctl.sim.simulation import simulate
from controllers import LyapunovTriggered, PassiveHard, PassiveSoft

CAB = CabParams.default()
NEVER = LyapunovTriggered(alarm_level=1e9)  # the detector runs, k_z stays at k_low


@pytest.mark.slow
def test_symbolic_dv_dt_equals_finite_differences_along_a_trajectory():
    """Recorded V and dV/dt (once per 5 ms control step) on a smooth (ramped) forced run:
    central differences of V agree with dV/dt to 2e-3 of its range. The difference
    quotient's relative error is (w T_c)^2 / 6: 1e-4 for the 0.8 Hz forcing, 5e-3 for the
    5.5 Hz lateral-roll mode that carries a small share of dV/dt."""
    exc = Sine(amplitude_m=0.004, frequency_hz=0.8, pattern="torsion", ramp_s=1.0)
    r = simulate(CAB, exc, NEVER, t_end=6.0)
    step = 5  # samples per control period: the signals are held over it
    t = r.t[:-1:step]  # the final sample only repeats the last control step's signals
    for name in ("lateral_roll", "longitudinal_pitch", "vertical"):
        V = r.signals[f"V_{name}"][:-1:step]
        dV = r.signals[f"dV_dt_{name}"][:-1:step]
        fd = (V[2:] - V[:-2]) / (t[2:] - t[:-2])
        err = np.abs(fd - dV[1:-1]).max() / np.abs(dV).max()
        assert err < 2e-3, (name, err)


def test_energy_function_is_the_linear_models_energy_and_decays_unforced():
    """V_s = 1/2 (v^T M v + q^T K q) per block; along the unforced linear model
    dV/dt = -v^T D v <= 0 (checked against the general model's matrices directly)."""
    model = linear.general_model(CAB)
    V = lyapunov_functions(CAB)
    rate = lyapunov_derivative(CAB)
    rng = np.random.default_rng(4)
    for _ in range(5):
        x = np.concatenate([rng.normal(0, 1e-3, 6), rng.normal(0, 1e-2, 6)])
        values = np.asarray(V(x)).ravel()
        idx = [STATES.index(d) for d in ("y", "theta")]
        q, v = x[idx], x[[i + 6 for i in idx]]
        K = model.stiffness[np.ix_(idx, idx)]
        Mb = model.mass[np.ix_(idx, idx)]
        assert values[0] == pytest.approx(0.5 * (v @ Mb @ v + q @ K @ q), rel=1e-12)
        # total energy of the three blocks along the nonlinear model at small amplitude
        _, dV = (np.asarray(a).ravel() for a in rate(x, CAB.damping, np.zeros(24)))
        assert dV.sum() < 1e-9  # dissipative (cross-block couplings move energy around)


def test_the_papers_eq14_is_not_the_derivative_of_v4():
    """Eq. 12's V4 = y^2 + V_y^2 + theta^2 + w^2 differentiated along Eq. 10 (symmetric cab,
    no gravity) is 2 y V_y + 2 V_y V_y' + 2 theta w + 2 w w'; the printed Eq. 14 differs."""
    cab = dataclasses.replace(CabParams.symmetric(), gravity=0.0)
    A = linear.state_space(cab).A
    rate = lyapunov_derivative(cab, "paper")
    rng = np.random.default_rng(5)
    x = np.concatenate([rng.normal(0, 1e-4, 6), rng.normal(0, 1e-3, 6)])
    xdot = A @ x
    i = {n: STATES.index(n) for n in ("y", "theta", "v_y", "omega_x")}
    by_hand = 2 * (
        x[i["y"]] * x[i["v_y"]]
        + x[i["v_y"]] * xdot[i["v_y"]]
        + x[i["theta"]] * x[i["omega_x"]]
        + x[i["omega_x"]] * xdot[i["omega_x"]]
    )
    symbolic = np.asarray(rate(x, cab.damping, np.zeros(24))[1]).ravel()[0]
    # the nonlinear model at 1e-4 m / rad differs from Eq. 10 by ~ amplitude / length
    assert symbolic == pytest.approx(by_hand, rel=1e-3)
    printed = paper_eq14(x, cab)
    assert abs(printed - by_hand) > 0.1 * abs(by_hand)


def test_detector_stays_quiet_on_a_decaying_oscillation():
    """Free decay from 10 mrad roll at k_min: the energy only falls, k_z is never raised
    (it starts at the passive value and the valve settles to k_min within 0.2 s)."""
    r = simulate(CAB, None, LyapunovTriggered(), t_end=15.0, x0={"theta": 0.01})
    assert r.signals["raised"].max() == 0.0
    settled = r.k_z[r.t > 0.2]
    np.testing.assert_allclose(settled, np.broadcast_to(CAB.damping_min, settled.shape), rtol=1e-4)


def test_detector_fires_on_a_growing_oscillation_and_raises_k_z():
    """Roll resonance build-up at k_min (a forced resonance whose build-up carries the roll
    energy far past the energy scale): the CUSUM passes the alarm level after the start-up,
    k_z goes up at that control step (plus the valve lag), and the roll stays far below
    the soft cab's."""
    sc = scenario("roll_resonance", CAB)
    law = LyapunovTriggered()
    r = simulate(CAB, sc.excitation, law, t_end=15.0)
    raised = r.signals["raised"] > 0.5
    assert raised.any()
    first = r.t[np.argmax(raised)]
    above = r.t[np.argmax(r.signals["cusum"] > law.alarm_level)]
    assert first == pytest.approx(above, abs=0.006) and first >= law.startup_s
    start = int(np.argmax(raised))
    end = start + int(np.argmax(~raised[start:])) if not raised[start:].all() else len(raised)
    held = slice(start + 200, end)  # 200 ms after the rise = 13 valve time constants
    np.testing.assert_allclose(r.k_z[held].min(axis=0), CAB.damping_max, rtol=1e-4)
    soft = simulate(CAB, sc.excitation, PassiveSoft(), t_end=15.0)
    assert np.abs(r.outputs["theta"]).max() < 0.5 * np.abs(soft.outputs["theta"]).max()


def test_parametric_roll_is_suppressed_without_chattering():
    """The soft cab's roll grows from 1 mrad (parametric resonance); the hard cab's does not;
    the triggered law detects it, keeps the roll below the soft peak and never switches
    twice within its hold time."""
    sc = scenario("parametric_roll", CAB)
    runs = {
        law: simulate(CAB, sc.excitation, law, t_end=sc.t_end, x0=sc.x0)
        for law in (PassiveSoft(), PassiveHard(), LyapunovTriggered())
    }
    soft, hard, triggered = (np.abs(r.outputs["theta"]) for r in runs.values())
    t = next(iter(runs.values())).t
    assert soft[t > 40].max() > 4 * soft[(t > 2) & (t < 10)].max()  # grows
    assert hard[t > 50].max() < hard[t < 10].max()  # decays
    assert triggered.max() < soft.max()
    run = list(runs.values())[2]
    raised = run.signals["raised"]
    assert raised.max() == 1.0
    edges = run.t[1:][np.diff(raised) != 0]
    hold = LyapunovTriggered().parameters(CAB)["hold_s"]
    assert np.diff(edges).min() >= hold - 1e-9


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"alarm_level": -1.0}, r"alarm_level = -1\.0 \[-\]: must be positive"),
        ({"drift_per_s": -0.1}, r"drift_per_s = -0\.1 \[1/s\]: must not be negative"),
        ({"stroke_fraction": 2.0}, r"stroke_fraction = 2\.0 \[-\]: must be <= 1"),
        ({"startup_s": float("inf")}, r"startup_s = inf \[s\]: must be finite"),
        ({"max_rate_per_s": 0.0}, r"max_rate_per_s = 0\.0 \[1/s\]: must be positive"),
        ({"watch": ("roll",)}, "watch = 'roll'"),
        ({"window_s": 0.0}, r"window_s = 0\.0 \[s\]: must be positive"),
        ({"k_high": -5.0}, r"k_high = -5\.0 \[N s/m\]"),
        ({"lyapunov": "quadratic"}, "lyapunov = 'quadratic'"),
        ({"release_level": 2.0}, "release_level = 2 .* exceeds"),
    ],
)
def test_invalid_parameters(kwargs, match):
    with pytest.raises(ParameterError, match=match):
        LyapunovTriggered(**kwargs)


def test_default_window_is_one_slow_mode_period():
    law = LyapunovTriggered()
    from cabctl.linear.modes import coupled_modes

    ms = coupled_modes(CAB.with_damping(CAB.damping_min))
    assert law.window(CAB) == pytest.approx(1 / ms.by_motion("roll").natural_frequency_hz)
    assert isinstance(lyapunov_functions(CAB), ca.Function)
