"""controllers.optimal: clipped-optimal LQ and LQ with road preview, against second
computations (scipy's Riccati solvers, an augmented-state LQ, python-control's closed loop)."""

from __future__ import annotations

import casadi as ca
import control
import numpy as np
import pytest
import scipy.linalg

from cabctl import CabParams, RoadExcitation, simulate, sweep
from cabctl.core.errors import ParameterError
from cabctl.design.tune import tune
from cabctl.linear.plant import plant_matrices
from controllers import ClippedLQ, PreviewLQ, check_law, law_spec, parse_law
from controllers.optimal import (
    FRAME_VZ,
    clipped_damping,
    filter_step_matrices,
    front_to_rear,
    lq_design,
    preview_design,
)
from controllers.protocol import law_function, parameter_vector, state_vector

CAB = CabParams.default()
PERIOD = 5e-3


def test_lq_gain_equals_scipy_riccati():
    """control.lqr (with the forces scaled) against scipy's CARE on the unscaled problem:
    the same gain to 1e-6 relative (both backward-stable solvers on a 30-state problem)."""
    design = lq_design(CAB)
    X = scipy.linalg.solve_continuous_are(design.model.A, design.model.B, design.Q, design.R)
    K = np.linalg.solve(design.R, design.model.B.T @ X)
    assert np.max(np.abs(design.K - K)) < 1e-6 * np.max(np.abs(K))
    poles = np.linalg.eigvals(design.model.A - design.model.B @ K)
    assert np.max(poles.real) < 0
    np.testing.assert_allclose(np.sort_complex(poles), np.sort_complex(design.poles), rtol=1e-6)


def test_weighting_filter_is_the_iso_weighting_without_band_limit():
    """The design filter's gain at 1 and 4 Hz equals |Wk| / |H_l| and |Wd| / |H_l| of
    cabctl.comfort (the 100 Hz band limit is within 1e-3 of 1 there anyway)."""
    from cabctl.comfort import weighting_factors, weighting_magnitude
    from controllers.optimal import seat_weighting_filter

    A, B, C = seat_weighting_filter()
    for f in (1.0, 4.0):
        s = 2j * np.pi * f
        h = C @ np.linalg.solve(s * np.eye(A.shape[0]) - A, B)
        for axis, name in ((0, "Wd"), (1, "Wd"), (2, "Wk")):
            band = abs(complex(weighting_factors(name)["H_l"](s)))
            assert abs(h[axis, axis]) == pytest.approx(weighting_magnitude(name, f) / band, 1e-9)


def test_preview_gains_equal_augmented_state_lq():
    """The preview formula against dlqr on the state augmented by a shift register of the
    rear disturbance (the textbook equivalent): gains equal to 1e-6 relative, at a speed
    whose delay is a whole number of steps (10)."""
    steps = 10
    speed = 1.8 / (steps * PERIOD)
    design = preview_design(CAB, speed, PERIOD, n_history=20)
    assert design.delay_steps == pytest.approx(steps)
    n = design.A.shape[0]
    na = n + 2 * (steps + 1)
    A = np.zeros((na, na))
    A[:n, :n] = design.A
    A[:n, n : n + 2] = design.E[:, 2:4]
    for j in range(steps):
        A[n + 2 * j : n + 2 * j + 2, n + 2 * j + 2 : n + 2 * j + 4] = np.eye(2)
    B = np.zeros((na, 4))
    B[:n] = design.B
    Q = np.zeros((na, na))
    Q[:n, :n] = design.Q
    K, _, _ = control.dlqr(A, B * 2000.0, Q, design.R * 2000.0**2)
    K = K * 2000.0
    scale = np.max(np.abs(design.K))
    assert np.max(np.abs(K[:, :n] - design.K)) < 1e-6 * scale
    T = front_to_rear(CAB)
    for j in range(steps):  # rear j steps ahead = front (steps - j) steps ago (i = 0: now)
        i = steps - j
        expected = K[:, n + 2 * j : n + 2 * j + 2] @ T
        got = design.preview_gain[:, 2 * i : 2 * i + 2]
        assert np.max(np.abs(got - expected)) < 1e-6 * np.max(np.abs(expected))


def test_front_to_rear_map_on_a_road():
    """The rear frame velocities a spacing later are the front ones mapped: exact for the
    rigid frame between the tracks (to the road spline's round-off, 1e-9 m/s)."""
    road = RoadExcitation("C", speed_m_s=15.0, seed=5)
    delay = 1.8 / 15.0
    t = np.linspace(1.0, 3.0, 50)
    now = road.inputs(t + delay, CAB)[:, list(FRAME_VZ)]
    before = road.inputs(t, CAB)[:, list(FRAME_VZ)]
    mapped = before[:, :2] @ front_to_rear(CAB).T
    assert np.max(np.abs(now[:, 2:] - mapped)) < 1e-9


def _linear_active_cost(preview: bool, seed: int) -> float:
    """The per-step cost of the unclipped discrete design, forces applied as they are, on
    a class C road's frame velocities (20 s)."""
    speed = 60 / 3.6
    design = preview_design(CAB, speed, PERIOD, preview=preview)
    t = np.arange(0, 20, PERIOD)
    v = RoadExcitation("C", speed_m_s=speed, seed=seed).inputs(t, CAB)[:, list(FRAME_VZ)]
    xi, history, cost = np.zeros(design.A.shape[0]), np.zeros(200), 0.0
    for k in range(t.size):
        front = v[k, :2]
        u = -design.K @ xi - design.preview_gain @ np.concatenate([front, history])
        cost += xi @ design.Q @ xi + u @ design.R @ u
        xi = design.A @ xi + design.B @ u + design.E @ v[k]
        history = np.concatenate([front, history[:-2]])
    return cost


def test_preview_beats_plain_lq_on_the_linear_model():
    """Same weights, forces unclipped: the preview lowers the design cost on a road it
    was not designed on (by 29 % measured; asserted 15 %)."""
    plain, preview = _linear_active_cost(False, 7), _linear_active_cost(True, 7)
    assert preview < 0.85 * plain


def test_clipping_is_passive_and_exact_within_the_range():
    """At 2000 random sensor samples: k within k_min .. k_max, the damper power -k v^2 <= 0
    and, where k is not clipped, the damper makes the demanded force exactly (1e-9)."""
    rng = np.random.default_rng(3)
    force = ca.SX.sym("u", 4)
    v = ca.SX.sym("v", 4)
    k_min, k_max = np.asarray(CAB.damping_min), np.asarray(CAB.damping_max)
    k, clipped = clipped_damping(force, v, k_min, k_min, k_max, 1e-4)
    f = ca.Function("clip", [force, v], [k, clipped])
    for _ in range(500):
        u_i = rng.normal(0, 1000, 4)
        v_i = rng.normal(0, 0.1, 4) * rng.choice([1, 1e-4, 0], 4)
        k_i, c_i = (np.asarray(x).ravel() for x in f(u_i, v_i))
        assert np.all(k_i >= k_min - 1e-9) and np.all(k_i <= k_max + 1e-9)
        assert np.all(-k_i * v_i**2 <= 0)
        exact = (c_i == 0) & (np.abs(v_i) >= 1e-4)
        made = -(k_i - k_min) * v_i
        np.testing.assert_allclose(made[exact], u_i[exact], rtol=1e-9, atol=1e-9)


def _law_step_loop(law, x0, n_steps):
    """The law's compiled step closing the loop on the linear cab (ZOH at 5 ms) with its
    force demand applied as an active force: (x history, demand history)."""
    m = plant_matrices(CAB, CAB.damping_min)
    A, B = m["A"], m["B"][:, :4]
    C_rate = m["C"][19:23]  # the stroke rates (PLANT_OUTPUTS)
    step = law_function(law, CAB, PERIOD)
    theta = parameter_vector(law, CAB)
    z = state_vector(law, CAB)
    block = np.zeros((16, 16))
    block[:12, :12], block[:12, 12:] = A, B
    E = scipy.linalg.expm(block * PERIOD)
    Ad, Bd = E[:12, :12], E[:12, 12:]
    x, u_prev = np.array(x0, dtype=float), np.zeros(4)
    xs, us = [], []
    for _ in range(n_steps):
        out = step(
            state=z,
            x=x,
            xdot=A @ x + B @ u_prev,
            frame=np.zeros(24),
            k_applied=np.asarray(CAB.damping_min),
            stroke=np.zeros(4),
            stroke_rate=C_rate @ x,
            mount_velocity=np.zeros(4),
            mount_acceleration=np.zeros(4),
            frame_velocity=np.zeros(4),
            time=0.0,
            parameters=theta,
        )
        z = np.asarray(out["state_next"]).ravel()
        u = np.asarray(out["signals"]).ravel()[:4]
        xs.append(x)
        us.append(u)
        x = Ad @ x + Bd @ u
        u_prev = u
    return np.array(xs), np.array(us)


def test_unclipped_law_reproduces_the_linear_closed_loop():
    """The law's compiled step (filter in its state, seat acceleration from xdot, gain
    as a parameter) with its demand applied as an active force on the linear cab (ZOH at
    5 ms), from 10 mrad of roll and 5 mm of heave, against two python-control closed loops
    built from the design matrices:

    - the sampled-data loop as a discrete system (state: cab, filter, last force; the
      filter's input is the seat acceleration at the last force, as the law measures it):
      the same to 1e-9 of each motion's peak (round-off);
    - the continuous design (``initial_response``): the heave and roll within 6 % of
      their peaks (measured 4.8 %, 2.4 %): the 5 ms hold of a design with a 264 rad/s
      closed-loop pole is not the continuous loop, and velocities differ more (26 % on
      v_z), which is why the law's own discretisation is what the first check pins.
    """
    law = ClippedLQ()
    design = law.design(CAB)
    model = design.model
    x0 = np.zeros(12)
    x0[2], x0[3] = 0.005, 0.01
    n_steps = 400
    xs, _ = _law_step_loop(law, x0, n_steps)
    m = plant_matrices(CAB, CAB.damping_min)
    A, B = m["A"], m["B"][:, :4]
    block = np.zeros((16, 16))
    block[:12, :12], block[:12, 12:] = A, B
    E = scipy.linalg.expm(block * PERIOD)
    Ad, Bd = E[:12, :12], E[:12, 12:]
    Phi, Gamma = filter_step_matrices(PERIOD)
    nf = Phi.shape[0]
    Kx, Kf = design.K[:, :12], design.K[:, 12 : 12 + nf]  # the frame is at rest
    seat = model.seat_map
    # state [x, filter, u_prev]; u = -Kx x - Kf f
    F = np.zeros((12 + nf + 4, 12 + nf + 4))
    F[:12, :12] = Ad - Bd @ Kx
    F[:12, 12 : 12 + nf] = -Bd @ Kf
    F[12 : 12 + nf, :12] = Gamma @ seat @ A[6:]
    F[12 : 12 + nf, 12 : 12 + nf] = Phi
    F[12 : 12 + nf, 12 + nf :] = Gamma @ seat @ B[6:]
    F[12 + nf :, :12] = -Kx
    F[12 + nf :, 12 : 12 + nf] = -Kf
    sampled = control.ss(F, np.zeros((F.shape[0], 1)), np.eye(F.shape[0]), 0, dt=PERIOD)
    X0 = np.zeros(F.shape[0])
    X0[:12] = x0
    t = np.arange(n_steps) * PERIOD
    ref = control.initial_response(sampled, T=t, X0=X0).outputs[:12].T
    peaks = np.max(np.abs(ref), axis=0)
    assert np.all(np.max(np.abs(xs - ref), axis=0) < 1e-9 * peaks + 1e-15)
    n = model.n_states
    closed = control.ss(model.A - model.B @ design.K, np.zeros((n, 1)), np.eye(n), 0)
    xi0 = np.zeros(n)
    xi0[:12] = x0
    cont = control.initial_response(closed, T=t, X0=xi0).outputs[:12].T
    for i in (2, 3):  # z, theta
        assert np.max(np.abs(xs[:, i] - cont[:, i])) < 0.06 * np.max(np.abs(cont[:, i]))


@pytest.mark.parametrize("law", [ClippedLQ(), PreviewLQ(), PreviewLQ(preview=False)])
def test_laws_pass_check_law_and_round_trip_specs(law):
    report = check_law(law, CAB)
    assert set(report.checked_fields) == set(law.numeric_fields)
    assert parse_law(law_spec(law)) == law
    assert set(law.needs) <= {"x", "xdot", "frame", "stroke_rate"}


def test_preview_rejects_a_wrong_period_and_a_slow_speed():
    with pytest.raises(ParameterError, match=r"period_s = 0.005 \[s\]"):
        simulate(CAB, None, PreviewLQ(), t_end=0.1, control_period=0.01)
    with pytest.raises(ParameterError, match=r"speed_m_s = 2 \[m/s\].*delay line"):
        PreviewLQ(speed_m_s=2.0).parameters(CAB)
    with pytest.raises(ParameterError, match=r"stroke_scale = -1.*\[m\]"):
        ClippedLQ(stroke_scale=-1.0).parameters(CAB)


def test_lq_runs_in_simulate_sweep_and_tune():
    """A short road run, a sweep over the stroke weight (one structure, no recompile), and
    a two-point tune of it."""
    road = RoadExcitation("C", speed_m_s=60 / 3.6, seed=3)
    run = simulate(CAB, road, ClippedLQ(), t_end=2.0)
    k = run.k_z
    assert np.all(k >= np.asarray(CAB.damping_min) - 1e-6)
    assert np.all(k <= np.asarray(CAB.damping_max) + 1e-6)
    laws = [ClippedLQ(stroke_scale=s) for s in (0.01, 0.04)]
    result = sweep(CAB, [road, road], laws, t_end=2.0, metrics=["max_mount_stroke_m"])
    strokes = result.metrics["max_mount_stroke_m"]
    assert strokes[0] < strokes[1]  # a heavier stroke weight, a smaller stroke
    tuned = tune(
        CAB,
        ClippedLQ(),
        {"stroke_scale": (0.01, 0.04)},
        units={"stroke_scale": "m"},
        instability=None,
        t_end=2.0,
        points=2,
        rounds=0,
    )
    assert tuned.optimum is not None
