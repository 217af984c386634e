"""The compiled simulation engine against conservation, the linear model, a second
integrator, and free-vibration closed forms."""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys
import textwrap

import control
import numpy as np
import pytest
from conftest import undamped, with_clearance
from scipy.integrate import solve_ivp
from scipy.signal import find_peaks

from cabctl import MOUNT_NAMES, CabParams, ParameterError, linear
from cabctl.cab.mount import LINEAR_STOP
from cabctl.core.errors import SimulationError
from cabctl.core.signals import STATES
from cabctl.excitation import Sine
from cabctl.linear.modes import coupled_modes
from cabctl.model.nonlinear import CabModel
from cabctl.sim.engine import sample_frame
from cabctl.sim.simulation import simulate
from controllers import Passive


@pytest.mark.slow
def test_energy_is_conserved_without_damping_from_a_large_displacement():
    """Undamped, unexcited, from 30 mm heave, 3.4 deg roll, 2.3 deg pitch, with rates.

    The air bellows work far into their nonlinear range (strokes ~0.12 m, bump stops off so
    the force law stays smooth). RK4's energy error is then pure truncation, O(h^4): at
    h = 1 ms the drift over 5 s must stay below 1e-6 of E0, about an order of magnitude
    above what RK4's truncation gives here, and halving h must shrink the drift by >= 10x
    (16x for a 4th-order method). The runs are evaluated by CasADi's virtual machine: the
    same RK4 graph as the compiled chunk (bit for bit, tests/test_codegen.py), without two
    compiles of a cab of its own.
    """
    cab = undamped(CabParams.default())
    model = CabModel(cab, bump_stops=False)
    x0 = {"z": 0.03, "theta": 0.06, "psi": -0.04, "v_y": 0.2, "omega_z": 0.3}
    drift = {}
    for dt in (1e-3, 5e-4):
        r = simulate(
            cab,
            x0=x0,
            t_end=5.0,
            dt=dt,
            control_period=10 * dt,
            bump_stops=False,
            law=Passive(k_z=0.0),
            compiled=False,
        )
        energy = np.array([model.energy(x) for x in r.x[::20]])
        drift[dt] = np.abs(energy - energy[0]).max() / energy[0]
    assert energy[0] > 1000.0  # a large displacement: > 1 kJ
    assert drift[1e-3] < 1e-6
    assert drift[1e-3] / drift[5e-4] > 10


def test_small_amplitude_response_equals_the_linear_model():
    """0.1 mm frame torsion at 0.5 Hz: the nonlinear response equals python-control's
    forced_response of the general linear model to within 2e-3 of its peak (the
    nonlinearity scales with amplitude / mount length ~ 3e-4)."""
    cab = CabParams.default()
    exc = Sine(amplitude_m=1e-4, frequency_hz=0.5, pattern="torsion")
    r = simulate(cab, exc, t_end=6.0)
    sys = linear.general_state_space(cab)
    U = np.vstack([np.zeros((6, len(r.t))), r.frame.T])
    lin = control.forced_response(sys, r.t, U)
    for name in ("theta", "y", "seat_acceleration_y", f"stroke_{MOUNT_NAMES[0]}"):
        ref = lin.outputs[sys.output_labels.index(name)]
        err = np.abs(r.outputs[name] - ref).max() / np.abs(ref).max()
        assert err < 2e-3, (name, err)


def _damped_oscillation(t, signal):
    """Damped frequency [Hz] and damping ratio from the peaks of a free decay."""
    peaks, _ = find_peaks(signal)
    # parabolic refinement of each peak on the sample grid
    y0, y1, y2 = signal[peaks - 1], signal[peaks], signal[peaks + 1]
    shift = 0.5 * (y0 - y2) / (y0 - 2 * y1 + y2)
    dt = t[1] - t[0]
    times = t[peaks] + shift * dt
    values = y1 - 0.25 * (y0 - y2) * shift
    period = np.diff(times).mean()
    delta = np.log(values[:-1] / values[1:]).mean()  # logarithmic decrement
    zeta = delta / np.sqrt(4 * np.pi**2 + delta**2)
    return 1 / period, zeta


@pytest.mark.slow
def test_free_heave_frequency_and_log_decrement_equal_the_linear_model():
    """Symmetric cab, light damping, 1 mm heave: only the heave mode moves. Frequency and
    damping ratio from the peaks within 0.2 % and 1 % (peak timing on a 1 ms grid with
    parabolic refinement)."""
    cab = CabParams.symmetric(k_z=200.0)
    r = simulate(cab, x0={"z": 1e-3}, t_end=6.0)
    f, zeta = _damped_oscillation(r.t, r.outputs["z"])
    heave = coupled_modes(cab).by_motion("heave")
    assert f == pytest.approx(heave.damped_frequency_hz, rel=2e-3)
    assert zeta == pytest.approx(heave.damping_ratio, rel=1e-2)


def test_free_roll_mode_frequency_and_log_decrement_equal_the_linear_model():
    """Default (asymmetric) cab at k_min: start on the linear roll mode's eigenvector, so
    that pair alone responds; its frequency and decrement are the linear model's."""
    cab = CabParams.default().with_damping(500.0)
    model = linear.general_model(cab)
    poles, vectors = np.linalg.eig(model.state_matrix())
    roll = coupled_modes(cab).by_motion("roll")
    v = vectors[:, np.argmin(np.abs(poles - roll.pole))]
    v = v / v[STATES.index("theta")]
    x0 = 2e-3 * v.real  # 2 mrad roll
    r = simulate(cab, x0=x0, t_end=12.0)
    f, zeta = _damped_oscillation(r.t, r.outputs["theta"])
    assert f == pytest.approx(roll.damped_frequency_hz, rel=3e-3)
    assert zeta == pytest.approx(roll.damping_ratio, rel=2e-2)


def test_agrees_with_solve_ivp_dop853():
    """Same model right-hand side, continuous excitation, DOP853 at rtol 1e-11: RK4 at 1 ms
    agrees to 1e-6 of each state's peak (RK4's global error ~ (w h)^4 ~ 1e-8 here)."""
    cab = CabParams.default()
    exc = Sine(amplitude_m=0.01, frequency_hz=1.3, pattern="bending")
    r = simulate(cab, exc, t_end=3.0)
    model = CabModel(cab)
    k = cab.damping

    def f(t, x):
        return model.derivative(x, k, sample_frame(exc, np.array([t]), cab)[0])

    ref = solve_ivp(
        f, (0, 3.0), np.zeros(12), method="DOP853", rtol=1e-11, atol=1e-14, t_eval=r.t[::50]
    )
    assert ref.success
    for i, name in enumerate(STATES):
        peak = np.abs(ref.y[i]).max()
        if peak < 1e-9:
            continue
        err = np.abs(r.x[::50, i] - ref.y[i]).max() / peak
        assert err < 1e-6, (name, err)


def test_virtual_machine_gives_the_compiled_numbers():
    cab = CabParams.default()
    exc = Sine(amplitude_m=0.005, frequency_hz=0.8, pattern="torsion")
    a = simulate(cab, exc, t_end=1.0)
    b = simulate(cab, exc, t_end=1.0, compiled=False)
    assert a.info["compiled"] and not b.info["compiled"]
    np.testing.assert_allclose(a.x, b.x, rtol=1e-12, atol=1e-15)


@pytest.mark.slow
def test_divergence_raises_with_time_and_state():
    """Falling onto linear 300 kN/m bump stops at 5 m/s: the strokes pass the mount's 0.14 m
    travel (4 x the bump stop's 35 mm clearance) at 42 ms; the error names the time, the
    stroke, the limit and the state (each kind of limit: tests/test_limits.py)."""
    base = CabParams.default()
    cab = dataclasses.replace(
        base, mounts=tuple(dataclasses.replace(m, bump_stop=LINEAR_STOP) for m in base.mounts)
    )
    with pytest.raises(
        SimulationError,
        match=r"diverged at t = 0\.0420 s: stroke rear_left = -0\.141 m beyond the mount's "
        r"travel in bump of -0\.140 m .*; state: x = .*, v_z = -0\.848",
    ):
        simulate(cab, x0={"v_z": -5.0}, t_end=1.0)


def test_divergence_after_the_horizon_is_not_an_error():
    """The last chunk runs on past t_end (padding to whole chunks); what the cab does
    there is not the run's. Rolling at 9.5 rad/s from -0.4 rad on 1 m struts, the cab's
    springs spin it past the 10 rad/s limit at 6 ms: a 5 ms run is fine, a 10 ms run names
    that time."""
    cab = CabParams.symmetric(length=1.0)
    cab = dataclasses.replace(cab, mounts=tuple(with_clearance(m, 0.3) for m in cab.mounts))
    spinning = {"theta": -0.4, "omega_x": 9.5}
    result = simulate(cab, x0=spinning, t_end=0.005, bump_stops=False, compiled=False)
    assert result.t[-1] == pytest.approx(0.005) and np.abs(result.x[:, 9]).max() < 10.0
    with pytest.raises(SimulationError, match=r"t = 0\.0060 s: omega_x = 10\.0\d rad/s beyond"):
        simulate(cab, x0=spinning, t_end=0.01, bump_stops=False, compiled=False)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"t_end": -1.0}, r"t_end = -1\.0 \[s\]: must be positive"),
        ({"dt": 1e-3, "control_period": 2.5e-3}, "control_period = 0.0025 .* whole multiple"),
        ({"x0": {"rol": 0.1}}, "unknown state 'rol'"),
        ({"x0": [0.0] * 5}, "x0: expected 12"),
        ({"law": Passive(k_z=-5.0)}, r"k_z\[front_left\] = -5\.0 \[N s/m\]"),
    ],
)
def test_invalid_arguments(kwargs, match):
    with pytest.raises(ParameterError, match=match):
        simulate(CabParams.default(), **{"t_end": 0.1, **kwargs})


@pytest.mark.slow
def test_a_second_process_pays_no_compile_time(tmp_path):
    """The compiled library is cached on disk by content: a fresh process with the same
    cab loads it instead of calling the C compiler (a logging compiler wrapper counts)."""
    log = tmp_path / "cc.log"
    wrapper = tmp_path / "cc"
    wrapper.write_text(f'#!/bin/sh\necho call >> {log}\nexec cc "$@"\n')
    wrapper.chmod(0o755)
    env = {**os.environ, "CABCTL_CACHE": str(tmp_path / "cache"), "CC": str(wrapper)}
    code = textwrap.dedent(
        """
        from cabctl import CabParams
        from cabctl import simulate
        r = simulate(CabParams.symmetric(), t_end=0.2)
        assert r.info["compiled"]
        """
    )
    for _ in range(2):
        subprocess.run([sys.executable, "-c", code], env=env, check=True, timeout=300)
    assert log.read_text().count("call") == 1
    assert len(list((tmp_path / "cache").glob("*.so"))) == 1


def test_a_new_process_simulates_without_loading_the_analysis_libraries():
    """``import cabctl`` and a simulation leave python-control, scipy.signal,
    scipy.interpolate, scipy.linalg and matplotlib unloaded: their import time is what a
    CLI call or a worker process would pay for nothing."""
    code = textwrap.dedent(
        """
        import sys
        from cabctl import CabParams, simulate
        from cabctl.excitation import Sine
        simulate(CabParams.default(), Sine(amplitude_m=0.005, frequency_hz=1.0), t_end=0.1)
        heavy = ("control", "matplotlib", "scipy.signal", "scipy.interpolate", "scipy.linalg")
        print(",".join(m for m in heavy if m in sys.modules))
        """
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=300
    )
    assert out.stdout.strip() == ""


class _Foreign:
    """A user's excitation (not a cabctl Excitation): sampled over the whole horizon."""

    def __init__(self, inner):
        self.inner = inner

    def sample(self, t, params):
        return self.inner.sample(t, params)


def test_blockwise_sampling_equals_whole_horizon_sampling(monkeypatch):
    """The engine samples cabctl excitations a few chunks at a time; a run spanning
    several sampling blocks (2 chunks each here, 5 chunks) equals the run fed the whole
    horizon at once (a foreign object), states and frame, to round-off."""
    import cabctl.sim.engine as engine
    from cabctl.excitation import RoadExcitation

    monkeypatch.setattr(engine, "SAMPLED_CHUNKS", 2)
    cab = CabParams.default()
    for exc in (
        Sine(amplitude_m=0.004, frequency_hz=0.9, pattern="torsion", ramp_s=0.3),
        RoadExcitation("C", speed_m_s=20.0, seed=7),
    ):
        blockwise = simulate(cab, exc, t_end=4.6)
        whole = simulate(cab, _Foreign(exc), t_end=4.6)
        np.testing.assert_allclose(blockwise.frame, whole.frame, rtol=0, atol=1e-15)
        np.testing.assert_allclose(blockwise.x, whole.x, rtol=1e-9, atol=1e-12)


def test_reused_sample_buffer_does_not_leak_between_runs():
    """The engine keeps one buffer per thread for sampled inputs: a run after a run with
    another excitation (and another horizon) equals the same run done first."""
    cab = CabParams.default()
    first = simulate(cab, Sine(amplitude_m=0.004, frequency_hz=0.9, pattern="torsion"), t_end=1.0)
    simulate(cab, Sine(amplitude_m=0.01, frequency_hz=2.0), t_end=2.5)
    again = simulate(cab, Sine(amplitude_m=0.004, frequency_hz=0.9, pattern="torsion"), t_end=1.0)
    np.testing.assert_array_equal(again.x, first.x)
    np.testing.assert_array_equal(again.frame, first.frame)


def test_a_simulation_reports_each_chunk_to_a_progress_callback():
    """One call per compiled chunk (1 s of simulated time), the last with done == total;
    the run is the same with and without it."""
    calls = []
    cab = CabParams.default()
    with_progress = simulate(
        cab, t_end=2.5, x0={"theta": 0.01}, progress=lambda *c: calls.append(c)
    )
    assert calls == [(1, 3), (2, 3), (3, 3)]
    plain = simulate(cab, t_end=2.5, x0={"theta": 0.01})
    np.testing.assert_array_equal(with_progress.x, plain.x)


def test_metrics_are_checked_whether_or_not_the_run_is_thinned():
    """An unknown metric is refused before anything runs, also where every step is kept
    (the metrics are then reduced from the histories, and were not looked at)."""
    for every in (1, 10):
        with pytest.raises(ParameterError, match=r"metrics = \['peak_roll'\]: unknown"):
            simulate(
                CabParams.default(), None, t_end=0.05, record_every=every, metrics=["peak_roll"]
            )
