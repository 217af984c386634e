"""The model-predictive law: its prediction against the plant discretised by python-control,
its in-step solver against ipopt and, in the convex case, against a bounded least-squares
solve and a grid, the protocol, and runs in simulate and sweep."""

from __future__ import annotations

import casadi as ca
import control
import numpy as np
import pytest
from scipy.optimize import lsq_linear

from cabctl import CabParams, ParameterError
from cabctl.core.signals import MOUNT_NAMES
from cabctl.excitation import RoadExcitation
from cabctl.linear.plant import PLANT_OUTPUTS, damper_plant
from cabctl.sim.batch import sweep
from cabctl.sim.simulation import simulate
from controllers import LAWS, ModelPredictive, check_law, law_spec, parse_law
from controllers.predictive import cost_to_go_factors, valve_factors
from controllers.protocol import DamperActuator

CAB = CabParams.default()
PERIOD = 5e-3
K_MIN, K_MAX = np.asarray(CAB.damping_min), np.asarray(CAB.damping_max)
#: State and frame scales of the random test points: centimetres, tenths of m/s, degrees
#: (the motion of a cab on a rough road), as check_law samples them.
X_SCALE = np.array([0.01] * 6 + [0.1] * 6)
FRAME_SCALE = np.array([0.01] * 12 + [0.1] * 12)


def _point(rng):
    """A random state, frame input, applied damping and previous command."""
    return (
        X_SCALE * rng.standard_normal(12),
        FRAME_SCALE * rng.standard_normal(24),
        rng.uniform(K_MIN, K_MAX),
        rng.uniform(0.0, 1.0, 4),
    )


def _args(law, point):
    x, frame, k_applied, previous = point
    weights = law.parameters(CAB)["weights"]
    return (x, frame, k_applied, previous, weights, K_MIN, K_MAX)


def _rows(prefix, names):
    return [PLANT_OUTPUTS.index(f"{prefix}_{n}") for n in names]


def test_prediction_is_the_plant_discretised_by_python_control():
    """The law's residual against a rollout of ``control.c2d(damper_plant, T, "zoh")``
    written here with the bilinear damper, the valve lag and the frame extrapolation of the
    module docstring: equal to 1e-9 relative (round-off of two discretisations, expm of
    scipy and python-control's)."""
    law = ModelPredictive(horizon=6, terminal_weight=0.0, damping_change_weight=0.3)
    problem = law.problem(CAB, PERIOD)
    rng = np.random.default_rng(3)
    x0, frame, k_applied, previous = point = _point(rng)
    plan = rng.uniform(0, 1, 4 * law.horizon)
    discrete = control.c2d(damper_plant(CAB), PERIOD, "zoh")
    A, B, C, D = (np.asarray(m) for m in (discrete.A, discrete.B, discrete.C, discrete.D))
    seat, stroke = _rows("seat_acceleration", "xyz"), _rows("stroke", MOUNT_NAMES)
    rate = _rows("stroke_rate", MOUNT_NAMES)
    decay, mean = valve_factors(law.actuator.time_constant_s, PERIOD)
    w_a, w_s, w_dk = 1.0, law.stroke_weight, law.damping_change_weight
    x, k, before, expected = x0, k_applied, previous, []
    for j in range(law.horizon):
        w = frame.copy()
        w[:12] += j * PERIOD * frame[12:]
        w_next = frame.copy()
        w_next[:12] += (j + 1) * PERIOD * frame[12:]
        theta = plan[4 * j : 4 * j + 4]
        command = K_MIN + theta * (K_MAX - K_MIN)
        acting = command + (k - command) * mean
        k = command + (k - command) * decay
        force = -(acting - K_MIN) * (C[rate] @ x + D[rate, 4:] @ w)
        u = np.concatenate([force, w])
        a = C[seat] @ x + D[seat] @ u
        x = A @ x + B @ u
        s = C[stroke] @ x + D[stroke, 4:] @ w_next
        expected += [np.sqrt(w_a) * a, np.sqrt(w_s) * s, np.sqrt(w_dk) * (theta - before)]
        before = theta
    expected = np.concatenate(expected)
    got = np.asarray(problem.residual(plan, *_args(law, point))).ravel()
    running, terminal = got[: expected.size], got[expected.size :]
    np.testing.assert_allclose(running, expected, rtol=1e-9, atol=1e-9 * np.abs(expected).max())
    np.testing.assert_array_equal(terminal, 0.0)  # terminal_weight = 0


def test_cost_to_go_is_the_sum_of_the_running_cost_at_the_passive_damping():
    """``x^T P x`` against the running cost summed along the closed loop for 40 s (the
    slowest mode decays far below 1e-9 of its energy by then): 1e-7 relative."""
    problem = ModelPredictive().problem(CAB, PERIOD)
    model = problem.model
    k_ref = np.clip(CAB.damping, K_MIN, K_MAX) - model.k0
    feedback = -np.diag(k_ref) @ model.stroke_rate
    closed = model.A + model.B_u @ feedback
    seat = model.seat + model.seat_force @ feedback
    outputs = [seat[0:1], seat[1:2], seat[2:3], model.stroke]
    x0 = X_SCALE * np.random.default_rng(5).standard_normal(12)
    sums = np.zeros(4)
    x = x0.copy()
    for _ in range(int(40.0 / PERIOD)):
        sums += [float(np.sum((C @ x) ** 2)) for C in outputs]
        x = closed @ x
    factors = cost_to_go_factors(CAB, model)
    got = [float(np.sum((L @ x0) ** 2)) for L in factors]
    np.testing.assert_allclose(got, sums, rtol=1e-7)


@pytest.mark.parametrize(("horizon", "iterations"), [(5, 4), (10, 6)])
def test_the_in_step_solver_reaches_the_optimum_ipopt_finds(horizon, iterations):
    """At random states the fixed-budget solution (from the previous command held, a cold
    warm start) is feasible and within 1 % of the cost reduction of ipopt's best of four
    starts (tolerance 1e-12) on the same problem: the problem is nonconvex, so ipopt from
    several starts is the reference, and the in-step budget must get nearly all of what
    the optimum gains over the start."""
    law = ModelPredictive(horizon=horizon, iterations=iterations)
    problem = law.problem(CAB, PERIOD)
    rng = np.random.default_rng(11)
    theta = ca.SX.sym("theta", 4 * horizon)
    for _ in range(4):
        point = _point(rng)
        args = _args(law, point)
        start = np.tile(point[3], horizon)
        solution = np.asarray(problem.solve(ca.DM(start), iterations, *args)).ravel()
        assert np.all(solution >= 0.0) and np.all(solution <= 1.0)
        solver = ca.nlpsol(
            "reference",
            "ipopt",
            {"x": theta, "f": problem.cost(theta, *args)},
            {"ipopt.print_level": 0, "print_time": False, "ipopt.tol": 1e-12},
        )
        best = min(
            float(solver(x0=s0, lbx=0.0, ubx=1.0)["f"])
            for s0 in (
                start,
                np.zeros(4 * horizon),
                np.ones(4 * horizon),
                rng.uniform(0, 1, 4 * horizon),
            )
        )
        cost_start = float(problem.cost(start, *args))
        cost = float(problem.cost(solution, *args))
        assert best <= cost + 1e-9 * cost  # ipopt is the reference: it is not beaten
        assert cost - best <= 0.01 * (cost_start - best) + 1e-9 * best


def test_one_step_without_stroke_penalty_is_the_bounded_least_squares_optimum():
    """N = 1, no stroke, change or terminal penalty: the seat acceleration over the step is
    affine in the command, ``a = a_free - D_a diag(v_rel) (1 - m) c + ...``, so the problem
    is a bounded linear least squares in the four commands. Its solution by
    ``scipy.optimize.lsq_linear`` (built here from ``damper_plant``), confirmed by a grid of
    21^4 commands, is what 40 in-step iterations reach: cost within 1e-6 relative."""
    law = ModelPredictive(
        horizon=1,
        iterations=40,
        stroke_weight=0.0,
        damping_change_weight=0.0,
        terminal_weight=0.0,
        acceleration_weight=(1.0, 2.0, 1.0),
    )
    problem = law.problem(CAB, PERIOD)
    plant = damper_plant(CAB)
    C, D = np.asarray(plant.C), np.asarray(plant.D)
    seat, rate = _rows("seat_acceleration", "xyz"), _rows("stroke_rate", MOUNT_NAMES)
    _, mean = valve_factors(law.actuator.time_constant_s, PERIOD)
    weights = np.sqrt([1.0, 2.0, 1.0])[:, None]
    rng = np.random.default_rng(2)
    for _ in range(3):
        x, frame, k_applied, previous = point = _point(rng)
        v_rel = C[rate] @ x + D[rate, 4:] @ frame
        a_free = C[seat] @ x + D[seat, 4:] @ frame
        # a = a_free + D_a f, f = -(acting - k_min) v_rel, acting = (1 - m) c + m k_applied
        gain = D[seat, :4] * (-v_rel)  # da / d(acting)
        offset = a_free + gain @ (mean * k_applied - K_MIN)
        matrix = gain * (1 - mean)
        best = lsq_linear(weights * matrix, -weights[:, 0] * offset, bounds=(K_MIN, K_MAX))
        cost_lsq = 0.5 * float(np.sum((weights[:, 0] * (matrix @ best.x + offset)) ** 2))
        grid = np.linspace(0, 1, 21)
        c = K_MIN + np.stack(np.meshgrid(grid, grid, grid, grid), -1).reshape(-1, 4) * (
            K_MAX - K_MIN
        )
        cost_grid = 0.5 * np.sum((weights[:, 0] * (c @ matrix.T + offset)) ** 2, axis=1).min()
        assert cost_lsq <= cost_grid * (1 + 1e-12)
        args = _args(law, point)
        solution = np.asarray(problem.solve(ca.DM(previous), law.iterations, *args)).ravel()
        cost = float(problem.cost(solution, *args))
        assert cost == pytest.approx(cost_lsq, rel=1e-6, abs=1e-12)


def test_conforms_and_is_registered():
    """check_law proves every weight numeric; the spec name round-trips; horizon and
    iterations are structural."""
    law = ModelPredictive(horizon=3, iterations=2)
    report = check_law(law, CAB)
    assert set(report.checked_fields) == set(ModelPredictive.numeric_fields)
    assert report.states.size == 12
    assert LAWS["model_predictive"] is ModelPredictive
    spec = law_spec(law)
    assert spec == "model_predictive:horizon=3,iterations=2"
    assert parse_law(spec) == law
    assert ModelPredictive(stroke_weight=1.0).structure_key() == ModelPredictive().structure_key()
    assert ModelPredictive(horizon=4).structure_key() != ModelPredictive().structure_key()
    assert "frame" in ModelPredictive.needs and "x" in ModelPredictive.needs


@pytest.mark.parametrize(
    ("changes", "match"),
    [
        ({"horizon": 0}, r"horizon = 0 \[-\]: expected a whole number >= 1"),
        ({"horizon": 2.5}, r"horizon = 2.5 \[-\]"),
        ({"iterations": -1}, r"iterations = -1 \[-\]: expected a whole number >= 0"),
        ({"stroke_weight": -1.0}, r"stroke_weight = -1.0 \[1/s\^4\]: must not be negative"),
        ({"acceleration_weight": (1.0, 2.0)}, r"acceleration_weight = .* \[-\]: expected"),
        ({"terminal_weight": float("nan")}, r"terminal_weight = nan \[-\]: must be finite"),
    ],
)
def test_invalid_fields(changes, match):
    with pytest.raises(ParameterError, match=match):
        ModelPredictive(**changes).parameters(CAB)


def test_runs_in_simulate_and_sweep_and_only_dissipates():
    """On a class C road: k_z within the range, damper power never positive, the applied
    plan's cost never above the start's (the solver descends), and a sweep over a weight
    (no recompilation) equals the recorded runs' metrics (1e-9 relative). On CasADi's
    virtual machine, to keep the test quick (the compiled step is the same function; the
    documentation's example and the measurements run it compiled)."""
    law = ModelPredictive(horizon=2, iterations=2, actuator=DamperActuator(0.01))
    road = RoadExcitation("C", 60 / 3.6, seed=4)
    run = simulate(CAB, road, law=law, t_end=1.0, compiled=False)
    assert np.all(run.k_z >= K_MIN - 1e-9) and np.all(run.k_z <= K_MAX + 1e-9)
    power = np.stack([run.outputs[f"damper_power_{m}"] for m in MOUNT_NAMES])
    assert power.max() <= 1e-9
    assert np.all(run.signals["mpc_cost"] <= run.signals["mpc_cost_start"] * (1 + 1e-9))
    assert np.ptp(run.k_z) > 0  # it does switch
    laws = [
        law,
        ModelPredictive(horizon=2, iterations=2, actuator=DamperActuator(0.01), stroke_weight=1e5),
    ]
    names = ["seat_weighted_rms_m_s2", "max_mount_stroke_m"]
    swept = sweep(CAB, road, laws, t_end=1.0, metrics=names, threads=1, compiled=False)
    for i, one in enumerate(laws):
        recorded = simulate(CAB, road, law=one, t_end=1.0, compiled=False).metrics(names)
        for name in names:
            assert swept.metrics[name][i] == pytest.approx(recorded[name], rel=1e-9)
    assert swept.metrics["max_mount_stroke_m"][1] != swept.metrics["max_mount_stroke_m"][0]
