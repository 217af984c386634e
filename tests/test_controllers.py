"""The reference damper laws (controllers.hooks, .acceleration, .bang_bang): passivity,
switching logic on hand-made sensor values, the ideal skyhook closed form, Karnopp's on-off
result, the Lyapunov design, and sweeps without recompiling."""

from __future__ import annotations

import numpy as np
import pytest

from cabctl import MOUNT_NAMES, CabParams, ParameterError
from cabctl.excitation import RoadExcitation, Sine
from cabctl.linear.models import heave_invariant_frequency
from cabctl.sim.batch import sweep
from cabctl.sim.engine import get_engine
from cabctl.sim.simulation import simulate
from controllers import (
    ADD,
    SHADD,
    DamperActuator,
    Groundhook,
    LyapunovBangBang,
    PassiveHard,
    PassiveSoft,
    SkyhookContinuous,
    SkyhookOnOff,
)
from controllers.protocol import law_function, parameter_vector

DEFAULT = CabParams.default()
K_MIN, K_MAX = 500.0, 8000.0  # the default cab's semi-active range [N s/m]

SEMI_ACTIVE = [
    SkyhookOnOff(),
    SkyhookContinuous(),
    Groundhook(),
    Groundhook(on_off=True),
    ADD(),
    SHADD(),
    LyapunovBangBang(),
]
#: Frame torsion near the default cab's roll mode, and a class C road.
EXCITATIONS = {
    "torsion": Sine(amplitude_m=0.01, frequency_hz=0.42, pattern="torsion", ramp_s=1.0),
    "road": RoadExcitation("C"),
}


# ------------------------------------------------------------------------------ passivity
@pytest.mark.parametrize("law", [PassiveSoft(), PassiveHard(), *SEMI_ACTIVE], ids=lambda c: c.label)
@pytest.mark.slow
def test_dampers_only_dissipate_and_stay_in_range(law):
    """``damper_power = -k u'^2`` is <= 0 in exact arithmetic and its sign survives
    floating point (a product of a non-negative k and -u'*u'); the bound 1e-9 W only
    guards against an engine that would ever let k go negative. The valve lag moves k by
    convex combinations of in-range values, so k stays in [k_min, k_max] up to round-off
    (1e-9 of k_max). The on-off laws must really switch, or the test would be vacuous."""
    for name, excitation in EXCITATIONS.items():
        r = simulate(DEFAULT, excitation, law, t_end=3.0)
        power = np.column_stack([r.outputs[f"damper_power_{m}"] for m in MOUNT_NAMES])
        assert power.max() <= 1e-9, (name, power.max())
        assert power.min() < -1.0, name  # the dampers do work
        if law.semi_active:
            assert r.k_z.min() >= K_MIN - 1e-9 * K_MAX, name
            assert r.k_z.max() <= K_MAX * (1 + 1e-9), name
            assert r.k_z.min() < K_MIN + 0.1 * (K_MAX - K_MIN), name
            assert r.k_z.max() > K_MIN + 0.5 * (K_MAX - K_MIN), name
            for signal in law.signal_names:
                assert np.isfinite(r.signals[signal]).all(), (name, signal)


# ------------------------------------------------------------------------ switching logic
def step_function(law, params=DEFAULT):
    """The law's step (:func:`controllers.protocol.law_function`, the engine's own build)
    as a numeric function of the sensor values it may use; returns the target k_z after
    the clipping and the signals."""
    f = law_function(law, params)
    theta = parameter_vector(law, params)

    def evaluate(v_abs=0.0, v_rel=0.0, a_abs=0.0, v_frame=0.0, x=None):
        out = f(
            state=np.zeros(law.n_states),
            x=np.zeros(12) if x is None else x,
            mount_velocity=np.broadcast_to(v_abs, (4,)),
            stroke_rate=np.broadcast_to(v_rel, (4,)),
            mount_acceleration=np.broadcast_to(a_abs, (4,)),
            frame_velocity=np.broadcast_to(v_frame, (4,)),
            parameters=theta,
        )
        signals = np.asarray(out["signals"]).ravel()
        assert signals.shape[0] == len(law.signal_names)
        return np.asarray(out["k_target"]).ravel(), signals

    return evaluate


#: The four sign combinations of two signals, one per mount: ++, +-, -+, --.
FIRST = np.array([1.0, 1.0, -1.0, -1.0])
SECOND = np.array([1.0, -1.0, 1.0, -1.0])
LOW, HIGH = np.full(4, K_MIN), np.full(4, K_MAX)


def test_skyhook_on_off_switches_on_where_v_abs_times_v_rel_is_positive():
    k, signals = step_function(SkyhookOnOff())(v_abs=0.2 * FIRST, v_rel=0.1 * SECOND)
    np.testing.assert_array_equal(k, [K_MAX, K_MIN, K_MIN, K_MAX])
    np.testing.assert_array_equal(signals, [1, 0, 0, 1, 0.5])
    k, _ = step_function(SkyhookOnOff(k_sky=3000.0))(v_abs=0.2 * FIRST, v_rel=0.1 * SECOND)
    np.testing.assert_array_equal(k, [3000.0, K_MIN, K_MIN, 3000.0])
    k, _ = step_function(SkyhookOnOff())(v_abs=0.2 * FIRST, v_rel=0.0)  # no stroke: off
    np.testing.assert_array_equal(k, LOW)


def test_skyhook_continuous_makes_the_skyhook_force_where_it_can():
    """k = c_sky v_abs / v_rel where v_abs v_rel > 0 (exact to round-off), capped at k_max,
    k_min elsewhere; a zero or tiny v_rel neither divides by zero nor goes past k_max."""
    f = step_function(SkyhookContinuous(k_sky=1000.0))
    k, signals = f(v_abs=np.array([0.2, 0.2, -0.3, -0.1]), v_rel=np.array([0.1, -0.1, 0.3, -0.05]))
    np.testing.assert_allclose(k, [2000.0, K_MIN, K_MIN, 2000.0], rtol=1e-12)
    np.testing.assert_array_equal(signals, [1, 0, 0, 1, 0.5])
    force = -k * np.array([0.1, -0.1, 0.3, -0.05])
    np.testing.assert_allclose(force[[0, 3]], -1000.0 * np.array([0.2, -0.1]), rtol=1e-12)
    k, _ = f(v_abs=np.array([1.0, 1.0, 1.0, 1.0]), v_rel=np.array([0.01, 1e-12, 0.0, -1e-12]))
    np.testing.assert_array_equal(k, [K_MAX, K_MAX, K_MIN, K_MIN])
    k, _ = step_function(SkyhookContinuous(k_sky=(1000.0, 2000.0, 3000.0, 4000.0)))(
        v_abs=0.2, v_rel=0.1
    )
    np.testing.assert_allclose(k, [2000.0, 4000.0, 6000.0, K_MAX], rtol=1e-12)


def test_groundhook_acts_where_v_frame_times_v_rel_is_negative():
    f = step_function(Groundhook(k_ground=1000.0))
    k, signals = f(v_frame=0.2 * FIRST, v_rel=0.1 * SECOND, v_abs=5.0)  # v_abs is ignored
    np.testing.assert_allclose(k, [K_MIN, 2000.0, 2000.0, K_MIN], rtol=1e-12)
    np.testing.assert_array_equal(signals, [0, 1, 1, 0, 0.5])
    k, _ = step_function(Groundhook(on_off=True))(v_frame=0.2 * FIRST, v_rel=0.1 * SECOND)
    np.testing.assert_array_equal(k, [K_MIN, K_MAX, K_MAX, K_MIN])


def test_add_switches_on_where_a_abs_times_v_rel_is_positive():
    k, signals = step_function(ADD())(a_abs=2.0 * FIRST, v_rel=0.1 * SECOND, v_abs=-FIRST)
    np.testing.assert_array_equal(k, [K_MAX, K_MIN, K_MIN, K_MAX])
    np.testing.assert_array_equal(signals, [1, 0, 0, 1, 0.5])


def test_shadd_uses_skyhook_for_slow_and_add_for_fast_motion():
    """alpha = 2 pi rad/s. Mounts 1-2: |a| < alpha |v| (skyhook regime); mount 2 is on
    although ADD would say off. Mounts 3-4: |a| > alpha |v| (ADD regime); mount 3 is off
    although skyhook would say on, mount 4 on although skyhook would say off."""
    f = step_function(SHADD(crossover_hz=1.0))
    v_abs = np.array([0.1, 0.1, 0.1, -0.01])
    a_abs = np.array([0.1, -0.1, -5.0, 2.0])
    k, signals = f(v_abs=v_abs, a_abs=a_abs, v_rel=0.1)
    np.testing.assert_array_equal(k, [K_MAX, K_MAX, K_MIN, K_MAX])
    np.testing.assert_array_equal(signals, [1, 1, 0, 1, 0.75, 0.5])
    # the regime boundary a^2 = alpha^2 v^2 belongs to skyhook
    k, _ = f(v_abs=0.1, a_abs=-0.2 * np.pi, v_rel=0.1)
    np.testing.assert_array_equal(k, HIGH)


def test_shadd_default_crossover_is_the_heave_invariant_frequency():
    """sqrt(2) lambda3 with lambda3 = sqrt(sum c_z / M): 1.83 Hz on the default cab."""
    f_inv = heave_invariant_frequency(DEFAULT)
    lam3 = np.sqrt(DEFAULT.vertical_stiffness.sum() / DEFAULT.mass)
    assert f_inv == pytest.approx(np.sqrt(2) * lam3 / (2 * np.pi), rel=1e-12)
    assert f_inv == pytest.approx(1.827, abs=1e-3)
    assert SHADD().parameters(DEFAULT)["crossover_hz"] == pytest.approx(f_inv, rel=1e-12)


def test_lyapunov_bang_bang_switches_on_where_the_switching_function_times_v_rel_is_positive():
    law = LyapunovBangBang()
    design = law.design(DEFAULT)
    x = np.array([0.002, -0.003, 0.01, 0.02, -0.01, 0.005, 0.1, -0.05, 0.2, 0.1, 0.3, -0.2])
    s = design.B.T @ design.P @ x  # s_i = x^T P B_i
    assert np.all(np.abs(s) > 1e-3 * np.abs(s).max())  # no mount sits on the boundary
    v_rel = np.sign(s) * np.array([0.1, -0.1, 0.1, -0.1])  # s v_rel: +, -, +, -
    k, signals = step_function(law)(x=x, v_rel=v_rel, v_abs=1.0, a_abs=1.0)
    np.testing.assert_array_equal(k, [K_MAX, K_MIN, K_MAX, K_MIN])
    np.testing.assert_array_equal(signals[:5], [1, 0, 1, 0, 0.5])
    assert signals[5] == pytest.approx(x @ design.P @ x, rel=1e-12)


# ------------------------------------------------------------- quarter-car reductions
QC_MASS, QC_STIFFNESS = 1242.63, 20.5e3  # CabParams.symmetric defaults: M [kg], c_z [N/m]
QC_OMEGA_N = np.sqrt(4 * QC_STIFFNESS / QC_MASS)  # heave [rad/s]: 8.12 rad/s, 1.29 Hz


def heave_transmissibility(params, law, frequency_hz, control_period=5e-3, periods=3):
    """|z / z_frame| of the fundamental, fitted (sine, cosine, offset) over the last whole
    periods after 4 s of settling; frame heave 2 mm with a 1 s ramp-in."""
    omega = 2 * np.pi * frequency_hz
    excitation = Sine(amplitude_m=0.002, frequency_hz=frequency_hz, ramp_s=1.0)
    r = simulate(
        params, excitation, law, t_end=4.0 + periods / frequency_hz, control_period=control_period
    )
    keep = r.t >= r.t[-1] - periods / frequency_hz
    t = r.t[keep]
    basis = np.column_stack([np.sin(omega * t), np.cos(omega * t), np.ones_like(t)])

    def phasor(y):
        c = np.linalg.lstsq(basis, y[keep], rcond=None)[0]
        return complex(c[0], c[1])

    return abs(phasor(r.state("z")) / phasor(r.frame[:, 2]))


def test_clipped_skyhook_follows_the_ideal_skyhook_transmissibility():
    """A heave-only quarter-car reduction: the symmetric cab, gravity 0 (no preload, linear
    springs), frame heave; 4 mounts of M/4 and c_z each, so omega_n^2 = 4 c_z / M. With
    k_min = 0 the only vertical damping is the skyhook force, and with k_max = 1e5 N s/m, an
    ideal valve (time constant 0) and a 1 ms control period the law makes exactly
    ``-c_sky v_abs`` wherever a damper can, i.e. where v_abs v_rel > 0, and no force
    elsewhere. The ideal (active) skyhook's closed form is
    ``|omega_n^2 / (-omega^2 + 2 zeta_sky omega_n j omega + omega_n^2)|`` with
    ``zeta_sky = 4 c_sky / (2 M omega_n)``, here 0.5.

    The semi-active emulation equals the active law only where it can, so the two differ:
    an independent integration of the clipped single-mass law (numpy RK4 at 0.2 ms, the
    switching evaluated at every stage) gives +7.4 % at resonance, +6.9 % at 2 Hz, -4.2 % at
    0.6 Hz, +2.4 % at 3 Hz, <= 1.2 % at 0.2 Hz and 5 Hz. The tolerances bound that
    deviation: 8 % around resonance (0.6-2 Hz), 2.5 % well below (0.2 Hz) and
    above (3, 5 Hz). At resonance the undamped cab would give 225 and a passive damper of
    the same zeta 1.41: the semi-active skyhook keeps the ideal's ~1. A valve lag and a
    coarser control period add errors beyond these tolerances, which is why this test uses
    an ideal valve and a 1 ms period.
    """
    zeta = 0.5
    c_sky = zeta * 2 * QC_MASS * QC_OMEGA_N / 4
    cab = CabParams.symmetric(gravity=0.0, k_z=0.0, k_min=0.0, k_max=1e5)
    law = SkyhookContinuous(k_sky=c_sky, actuator=DamperActuator(time_constant_s=0.0))
    f_n = QC_OMEGA_N / (2 * np.pi)
    cases = ((0.2, 0.025), (0.6, 0.08), (f_n, 0.08), (2.0, 0.08), (3.0, 0.025), (5.0, 0.025))
    for frequency, rtol in cases:
        w = 2 * np.pi * frequency
        ideal = abs(QC_OMEGA_N**2 / (-(w**2) + 2j * zeta * QC_OMEGA_N * w + QC_OMEGA_N**2))
        measured = heave_transmissibility(cab, law, frequency, control_period=1e-3)
        assert measured == pytest.approx(ideal, rel=rtol), frequency
    passive_peak = np.sqrt(1 + 4 * zeta**2) / (2 * zeta)
    assert heave_transmissibility(cab, law, f_n, control_period=1e-3) < 0.8 * passive_peak


@pytest.mark.slow
def test_on_off_skyhook_beats_passive_soft_at_resonance_and_passive_hard_above_it():
    """Karnopp's result, on the same heave reduction with the default range 0.5-8 kN s/m
    and the default valve (15 ms lag, 5 ms period). At resonance (1.29 Hz) both skyhooks
    (continuous with zeta_sky 0.5) must at least halve passive soft's transmissibility;
    at 5 Hz both must beat passive hard, continuous by 4x. On-off chatters at high
    frequency, so it is compared with hard there, not with soft; continuous must stay
    within 5 % of soft. The factors state Karnopp's result, not fits; the least margin is
    on-off against passive hard at 5 Hz."""
    cab = CabParams.symmetric(gravity=0.0)
    f_n = QC_OMEGA_N / (2 * np.pi)
    continuous = SkyhookContinuous(k_sky=0.5 * 2 * QC_MASS * QC_OMEGA_N / 4)
    laws = (PassiveSoft(), PassiveHard(), SkyhookOnOff(), continuous)
    at_resonance = {law.label: heave_transmissibility(cab, law, f_n) for law in laws}
    assert at_resonance["skyhook on-off"] < 0.5 * at_resonance["passive soft"]
    assert at_resonance["skyhook continuous"] < 0.5 * at_resonance["passive soft"]
    above = {law.label: heave_transmissibility(cab, law, 5.0) for law in laws}
    assert above["skyhook on-off"] < 0.75 * above["passive hard"]
    assert above["skyhook continuous"] < 0.25 * above["passive hard"]
    assert above["skyhook continuous"] < 1.05 * above["passive soft"]


# ------------------------------------------------------------------------- Lyapunov law
def test_lyapunov_design_solves_the_lyapunov_equation_with_a_positive_definite_p():
    """Residual ||A^T P + P A + Q|| / ||Q|| <= 1e-9 (scipy's Bartels-Stewart solver gives
    ~5e-14; cond(P) ~ 1.7e3), P symmetric positive definite, and the default Q is
    blockdiag(K, M): x^T Q x is twice the linear cab's energy."""
    design = LyapunovBangBang().design(DEFAULT)
    A, P, Q = design.A, design.P, design.Q
    residual = A.T @ P + P @ A + Q
    assert np.linalg.norm(residual) <= 1e-9 * np.linalg.norm(Q)
    np.testing.assert_array_equal(P, P.T)
    assert np.linalg.eigvalsh(P).min() > 0
    assert np.linalg.eigvalsh(Q).min() > 0
    np.testing.assert_allclose(Q[6:, 6:], np.diag([DEFAULT.mass] * 3 + [1490.0, 1273.0, 1476.4]))
    # B: a unit axial force at the front-left mount accelerates the CG by 1/M upwards and
    # rolls the cab (left side up) by y_i / J_x
    b = design.B[:, 0]
    assert b[8] == pytest.approx(1 / DEFAULT.mass, rel=1e-12)
    assert b[9] == pytest.approx(0.655 / 1490.0, rel=1e-12)
    assert b[10] == pytest.approx(-0.828 / 1273.0, rel=1e-12)
    np.testing.assert_array_equal(b[:6], 0.0)


@pytest.mark.slow
def test_lyapunov_function_decreases_monotonically_in_free_roll_decay():
    """From 1.7 deg roll (nonlinear model, gravity, air bellows, 15 ms valve), V = x^T P x
    sampled at every control period never rises: V falls in every 5 ms period, and the
    bound allows only round-off, 1e-12 of V(0). The law must also drain V at least 1000x
    more than passive soft over the same 4 s."""
    law = LyapunovBangBang()
    design = law.design(DEFAULT)
    r = simulate(DEFAULT, None, law, t_end=4.0, x0={"theta": 0.03})
    V = design.lyapunov(r.x[::5])  # 5 RK4 steps of 1 ms per control period
    assert np.diff(V).max() <= 1e-12 * V[0]
    np.testing.assert_allclose(r.signals["lyapunov_V"][::5][:-1], V[:-1], rtol=1e-8)
    soft = simulate(DEFAULT, None, PassiveSoft(), t_end=4.0, x0={"theta": 0.03})
    V_soft = design.lyapunov(soft.x)
    assert V[-1] / V[0] < 1e-3 * V_soft[-1] / V_soft[0]


def test_lyapunov_design_rejects_an_unstable_linear_model_and_a_bad_q():
    with pytest.raises(ParameterError, match="not asymptotically stable"):
        LyapunovBangBang().design(CabParams.symmetric(gravity=0.0, k_min=0.0))
    with pytest.raises(ParameterError, match="positive definite"):
        LyapunovBangBang(Q=-np.eye(12)).design(DEFAULT)
    with pytest.raises(ParameterError, match="12x12"):
        LyapunovBangBang(Q=np.eye(3))


# --------------------------------------------------------------------------- parameters
@pytest.mark.parametrize(
    ("law", "match"),
    [
        (SkyhookContinuous(k_sky=-1.0), r"k_sky\[front_left\] = -1\.0 \[N s/m\]"),
        (SkyhookContinuous(min_stroke_rate=0.0), r"min_stroke_rate = 0\.0 \[m/s\]"),
        (SkyhookOnOff(k_sky=(1.0, 2.0)), r"k_sky = \(1\.0, 2\.0\) \[N s/m\]"),
        (Groundhook(k_ground=float("nan")), r"k_ground\[front_left\] = nan \[N s/m\]"),
        (SHADD(crossover_hz=0.0), r"crossover_hz = 0\.0 \[Hz\]"),
        (ADD(k_on=-5.0), r"k_on\[front_left\] = -5\.0 \[N s/m\]"),
    ],
)
def test_invalid_parameters_name_the_field(law, match):
    with pytest.raises(ParameterError, match=match):
        law.parameters(DEFAULT)


def test_numeric_parameters_do_not_change_the_compiled_structure():
    a, b = SkyhookContinuous(k_sky=1000.0), SkyhookContinuous(k_sky=(1.0, 2.0, 3.0, 4.0))
    assert a.structure_key() == b.structure_key()
    slow = SkyhookContinuous(actuator=DamperActuator(time_constant_s=0.02))
    assert slow.structure_key() != a.structure_key()  # the lag is compiled in
    assert SHADD(crossover_hz=1.0).structure_key() == SHADD().structure_key()
    assert LyapunovBangBang(Q=np.eye(12)).structure_key() == LyapunovBangBang().structure_key()
    labels = {law.label for law in SEMI_ACTIVE}
    assert len(labels) == len(SEMI_ACTIVE)


@pytest.mark.slow
def test_skyhook_sweep_runs_without_recompiling_and_gives_distinct_metrics():
    """One compiled engine for every k_sky (the parameter is an input); the sweep's
    metrics equal a single simulation's (the same samples, tests/test_metrics.py)."""
    values = (500.0, 2000.0, 6000.0)
    laws = [SkyhookContinuous(k_sky=c) for c in values]
    assert len({law.structure_key() for law in laws}) == 1
    assert get_engine(DEFAULT, laws[0]) is get_engine(DEFAULT, laws[-1])
    # Independent tracks (the default before the isotropic coherence): their roll input
    # in 3 s is strong enough that the peak roll tells the three k_sky apart by > 1 %.
    road = RoadExcitation("C", track_correlation=0.0)
    result = sweep(DEFAULT, road, laws, t_end=3.0)
    assert not result.diverged.any()
    np.testing.assert_allclose(
        result.parameters["k_sky"], np.repeat(np.array(values)[:, None], 4, 1)
    )
    for name in ("seat_rms_z_m_s2", "peak_roll_rad", "max_mount_stroke_m"):
        metric = result.metrics[name]
        assert np.min(np.abs(np.diff(np.sort(metric)))) > 0.01 * metric.max(), name
    single = simulate(DEFAULT, road, laws[1], t_end=3.0).summary()
    assert result.metrics["peak_roll_rad"][1] == pytest.approx(single["peak_roll_rad"], rel=1e-12)
    assert result.metrics["seat_rms_z_m_s2"][1] == pytest.approx(
        single["seat_rms_z_m_s2"], rel=1e-9
    )
