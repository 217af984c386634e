"""A model-predictive damper law: the damping of each mount over a short horizon, optimised
inside the compiled step.

The prediction model
--------------------
The design plant :func:`cabctl.linear.plant.plant_matrices`: the linear cab with its dampers
at the fixed rate ``k_0 = k_min`` and a force ``u_i`` per mount, discretised at the control
period ``T`` with a zero-order hold (:func:`prediction_model`). A semi-active damper at
``k_i`` adds, on top of the ``k_0`` already in the plant, the force

    u_i = -(k_i - k_0,i) v_rel,i,        v_rel = C_v x + D_v w,

(sign convention of :mod:`controllers.hooks`), so the prediction is *bilinear* in the state
and the damping, and the problem below is nonconvex. The frame motion ``w`` over the
horizon is extrapolated from its measurement: velocities held, displacements advanced at
them. The damper valve is part of the prediction: the command ``c_j`` reaches the damper
through the actuator's first-order lag (time constant ``tau``), ``k_{j+1} = c_j + (k_j -
c_j) e^{-T/tau}`` starting from the applied damping ``sensors.k_applied``, and over step
``j`` the damper acts with the lag's mean ``c_j + (k_j - c_j) (tau/T)(1 - e^{-T/tau})``.
The model's numbers are compiled into the step (the law reads the cab while its step is
built), so a design sweep over several cabs runs one engine per design, with the warning
of :func:`cabctl.sim.batch.sweep`; the weights are parameters.

The problem
-----------
With the commands ``c_j = k_min + theta_j (k_max - k_min)``, ``theta_j`` in ``[0, 1]^4``,
``j = 0 .. N-1``:

    minimise   J(theta) = 1/2 sum_j ( sum_axes w_a a_j^2 + w_s |s_{j+1}|^2
                                      + w_dk |theta_j - theta_{j-1}|^2 )
                          + 1/2 w_end x_N^T P x_N

with ``a_j`` the predicted seat acceleration per axis (``w_a`` per axis, [-]) over step
``j``, ``s_{j+1}`` the predicted strokes at its end and ``theta_{-1}`` the previous
command, and ``x_N^T P x_N`` the cost to go from the horizon's end with the dampers held
at the cab's own rates (:func:`cost_to_go_factors`): without it a horizon of tens of
milliseconds sees little of what damping does over the cab's periods of 0.6-1.5 s. ``J`` is a
sum of squares of a residual ``r(theta)``; its unit is that of a squared
seat acceleration, [m^2/s^4] (times the step count).

The solver
----------
A fixed number of *projected Gauss-Newton steepest-descent* iterations, unrolled into the
step's CasADi expression graph (all SX, compiled with the rest of the control step): per
iteration

1. ``g = J_r^T r`` by reverse-mode AD of the unrolled prediction (:func:`casadi.gradient`);
2. ``d = -g`` where a variable is free, 0 where it sits on a bound and ``g`` pushes it out;
3. the step that minimises the Gauss-Newton model of ``J`` along ``d``, ``t = |d|^2 /
   |J_r d|^2`` (``J_r d`` by forward-mode AD, :func:`casadi.jtimes`): scale free, so the
   same law works at millimetres and at centimetres of motion;
4. ``theta <- clip(theta + t d, 0, 1)``.

It starts from the previous solution shifted by one step (held in the law state, the last
move repeated), so that the budget is spent on the new information. The first move is
applied. No Python and no ``nlpsol`` runs in the time loop.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import casadi as ca
import numpy as np

from cabctl.cab.params import CabParams
from cabctl.core.errors import ParameterError
from cabctl.core.signals import AXES, MOUNT_NAMES
from cabctl.core.validation import check_number
from cabctl.linear.plant import PLANT_OUTPUTS, held_input_discretization, plant_matrices
from controllers.common import bounds, damping_range
from controllers.protocol import ControlLaw, Step

#: Default horizon [control steps] and solver iterations per step.
DEFAULT_HORIZON = 5
DEFAULT_ITERATIONS = 4


# ------------------------------------------------------------------------ the model
@dataclass(frozen=True)
class PredictionModel:
    """The design plant discretised at the control period (zero-order hold).

    ``x_{j+1} = A x_j + B_u u_j + B_w w_j`` with ``u`` the extra damper forces [N] and ``w``
    the 24 frame inputs (:data:`cabctl.core.signals.FRAME_INPUTS`); outputs ``y = C x +
    D_u u + D_w w`` of the continuous plant, sampled at the step start.

    Attributes
    ----------
    period : float
        Control period [s].
    k0 : ndarray (4)
        Damper rate in the plant [N s/m].
    A, B_u, B_w : ndarray
        The discrete state map (12, 12), force input (12, 4), frame input (12, 24).
    stroke_rate, stroke_rate_frame : ndarray
        ``v_rel = C_v x + D_v w`` (4, 12), (4, 24) [m/s].
    stroke, stroke_frame : ndarray
        ``s = C_s x + D_s w`` (4, 12), (4, 24) [m].
    seat, seat_force, seat_frame : ndarray
        Seat acceleration per axis ``a = C_a x + D_a u + D_aw w`` (3, 12), (3, 4), (3, 24)
        [m/s^2].
    frame_advance : ndarray (24, 24)
        ``w(t + T) = (I + frame_advance) w(t)``: displacements advanced at the held
        velocities.
    """

    period: float
    k0: np.ndarray
    A: np.ndarray
    B_u: np.ndarray
    B_w: np.ndarray
    stroke_rate: np.ndarray
    stroke_rate_frame: np.ndarray
    stroke: np.ndarray
    stroke_frame: np.ndarray
    seat: np.ndarray
    seat_force: np.ndarray
    seat_frame: np.ndarray
    frame_advance: np.ndarray


def _rows(prefix: str, names) -> list[int]:
    return [PLANT_OUTPUTS.index(f"{prefix}_{n}") for n in names]


def prediction_model(params: CabParams, period: float) -> PredictionModel:
    """The prediction model of :class:`ModelPredictive` on ``params`` at ``period`` [s]
    (module docstring): :func:`cabctl.linear.plant.plant_matrices` at ``k_0 = k_min``,
    discretised exactly for inputs held over the period."""
    period = check_number("period", period, "s", positive=True)
    k0 = np.asarray(params.damping_min, dtype=float)
    m = plant_matrices(params, k0)
    A, B, C, D = m["A"], m["B"], m["C"], m["D"]
    Ad, Bd = held_input_discretization(A, B, period)
    rate_rows = _rows("stroke_rate", MOUNT_NAMES)
    stroke_rows = _rows("stroke", MOUNT_NAMES)
    seat_rows = _rows("seat_acceleration", AXES)
    advance = np.zeros((24, 24))
    advance[:12, 12:] = period * np.eye(12)
    return PredictionModel(
        period=period,
        k0=k0,
        A=Ad,
        B_u=Bd[:, :4],
        B_w=Bd[:, 4:],
        stroke_rate=C[rate_rows],
        stroke_rate_frame=D[rate_rows, 4:],
        stroke=C[stroke_rows],
        stroke_frame=D[stroke_rows, 4:],
        seat=C[seat_rows],
        seat_force=D[seat_rows, :4],
        seat_frame=D[seat_rows, 4:],
        frame_advance=advance,
    )


def valve_factors(time_constant_s: float, period: float) -> tuple[float, float]:
    """``(e^{-T/tau}, (tau/T)(1 - e^{-T/tau}))``: the valve lag over one control step and
    its mean over the step (both 0 for an ideal valve, ``tau = 0``)."""
    if time_constant_s <= 0:
        return 0.0, 0.0
    decay = math.exp(-period / time_constant_s)
    return decay, time_constant_s / period * (1.0 - decay)


# ---------------------------------------------------------------------- the problem
@dataclass(frozen=True)
class PredictiveProblem:
    """The finite-horizon problem of one control step, as CasADi functions.

    Attributes
    ----------
    horizon : int
        Steps ``N`` of the horizon.
    model : PredictionModel
        The prediction model.
    residual : casadi.Function
        ``(plan, x, frame, k_applied, previous, weights, k_min, k_max) -> r``: the residual
        whose half squared norm is the cost (module docstring). ``plan`` (4 N) the
        normalised commands ``theta`` [-], mount by mount within each step; ``previous`` the
        normalised previous command [-]; ``weights`` ``(w_a (3), w_s, w_dk, w_end)``.
    cost : casadi.Function
        The same inputs -> ``J`` [m^2/s^4].
    iteration : casadi.Function
        The same inputs -> the plan after one solver iteration.
    """

    horizon: int
    model: PredictionModel
    residual: ca.Function
    cost: ca.Function
    iteration: ca.Function

    def solve(self, plan, iterations: int, *args):
        """The plan after ``iterations`` solver iterations from ``plan`` (symbolic or
        numeric; ``args`` the other inputs of :attr:`residual`)."""
        for _ in range(iterations):
            plan = self.iteration(plan, *args)
        return plan


def predictive_problem(
    params: CabParams, period: float, horizon: int, time_constant_s: float
) -> PredictiveProblem:
    """The problem of :class:`ModelPredictive` (module docstring) on ``params`` with the
    control period ``period`` [s], ``horizon`` steps and a valve of time constant
    ``time_constant_s`` [s]."""
    model = prediction_model(params, period)
    decay, mean = valve_factors(time_constant_s, period)
    n = int(horizon)
    plan = ca.SX.sym("plan", 4 * n)
    x0 = ca.SX.sym("x", 12)
    frame = ca.SX.sym("frame", 24)
    k_applied = ca.SX.sym("k_applied", 4)
    previous = ca.SX.sym("previous", 4)
    weights = ca.SX.sym("weights", 6)
    k_min = ca.SX.sym("k_min", 4)
    k_max = ca.SX.sym("k_max", 4)
    inputs = [plan, x0, frame, k_applied, previous, weights, k_min, k_max]
    names = ["plan", "x", "frame", "k_applied", "previous", "weights", "k_min", "k_max"]

    dm = ca.DM
    A, B_u, C_v, C_s = dm(model.A), dm(model.B_u), dm(model.stroke_rate), dm(model.stroke)
    C_a, D_a = dm(model.seat), dm(model.seat_force)
    k0 = dm(model.k0)
    # the frame's part of every prediction is affine in the step index: computed once
    frame_rate = dm(model.frame_advance) @ frame
    terms = {}
    for name, matrix in (
        ("state", model.B_w),
        ("rate", model.stroke_rate_frame),
        ("stroke", model.stroke_frame),
        ("seat", model.seat_frame),
    ):
        terms[name] = (dm(matrix) @ frame, dm(matrix) @ frame_rate)

    def frame_term(name, j):
        at, slope = terms[name]
        return at + j * slope

    w_a = ca.sqrt(weights[:3])
    w_s, w_dk, w_end = ca.sqrt(weights[3]), ca.sqrt(weights[4]), ca.sqrt(weights[5])
    span = k_max - k_min
    x, k, before = x0, k_applied, previous
    parts = []
    for j in range(n):
        theta = plan[4 * j : 4 * j + 4]
        command = k_min + theta * span
        acting = command + (k - command) * mean
        k = command + (k - command) * decay
        rate = C_v @ x + frame_term("rate", j)
        force = -(acting - k0) * rate
        seat = C_a @ x + D_a @ force + frame_term("seat", j)
        x = A @ x + B_u @ force + frame_term("state", j)
        stroke = C_s @ x + frame_term("stroke", j + 1)
        parts += [w_a * seat, w_s * stroke, w_dk * (theta - before)]
        before = theta
    # the cost to go from the horizon's end with the dampers held at the cab's own rates
    weighted = ca.vertcat(w_a, w_s)
    for i, factor in enumerate(cost_to_go_factors(params, model)):
        parts.append(w_end * weighted[i] * (ca.DM(factor) @ x))
    r = ca.vertcat(*parts)
    cost = 0.5 * ca.dot(r, r)
    gradient = ca.gradient(cost, plan)
    free = ca.logic_and(ca.logic_or(plan > 0, gradient < 0), ca.logic_or(plan < 1, gradient > 0))
    direction = ca.if_else(free, -gradient, 0)
    along = ca.jtimes(r, plan, direction)
    dd = ca.dot(direction, direction)
    step = dd / (ca.dot(along, along) + 1e-30)
    updated = ca.fmin(ca.fmax(plan + step * direction, 0), 1)
    return PredictiveProblem(
        horizon=n,
        model=model,
        residual=ca.Function("mpc_residual", inputs, [r], names, ["r"]),
        cost=ca.Function("mpc_cost", inputs, [cost], names, ["cost"]),
        iteration=ca.Function("mpc_iteration", inputs, [updated], names, ["plan_next"]),
    )


def cost_to_go_factors(params: CabParams, model: PredictionModel) -> list[np.ndarray]:
    """``L_i`` with ``L_i^T L_i = P_i``, the cost to go of the running cost's four state terms
    (seat acceleration x, y, z, strokes) with the dampers held at the cab's own rates
    (``params.damping``, clipped to the range) and the frame at rest:
    ``P_i = A_c^T P_i A_c + Q_i`` (discrete Lyapunov equation, ``A_c`` the closed loop of
    the prediction model). The terminal cost is ``1/2 sum_i w_i |L_i x_N|^2`` times the
    terminal weight."""
    from scipy.linalg import solve_discrete_lyapunov

    k_ref = np.clip(params.damping, params.damping_min, params.damping_max) - model.k0
    feedback = -np.diag(k_ref) @ model.stroke_rate  # u = feedback @ x
    closed = model.A + model.B_u @ feedback
    seat = model.seat + model.seat_force @ feedback
    outputs = [seat[0:1], seat[1:2], seat[2:3], model.stroke]
    factors = []
    for C in outputs:
        P = solve_discrete_lyapunov(closed.T, C.T @ C)
        values, vectors = np.linalg.eigh(0.5 * (P + P.T))
        factors.append(np.sqrt(np.clip(values, 0.0, None))[:, None] * vectors.T)
    return factors


def shifted(plan, horizon: int):
    """The plan one step on: its moves from the second on, the last one repeated."""
    if horizon == 1:
        return plan
    return ca.vertcat(plan[4:], plan[-4:])


# -------------------------------------------------------------------------- the law
def _count(field: str, value, minimum: int = 1) -> int:
    """A whole number of at least ``minimum`` (an integral float, as a spec writes it, too)."""
    if isinstance(value, float) and value.is_integer():
        value = int(value)
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise ParameterError(f"{field} = {value!r} [-]: expected a whole number >= {minimum}")
    return value


@dataclass(frozen=True)
class ModelPredictive(ControlLaw):
    """Model-predictive damping: each step, the commands over a horizon that minimise the
    predicted seat acceleration, stroke and damping changes, by a fixed-budget projected
    Gauss-Newton descent inside the compiled step (:mod:`controllers.predictive`).

    Parameters
    ----------
    horizon : int
        Control steps predicted, ``N`` [-] (default 5: 25 ms at 5 ms); structural.
    iterations : int
        Solver iterations per control step [-] (default 4); structural.
    acceleration_weight : float or tuple of 3 float
        Weight of the squared seat acceleration per axis x, y, z [-] (default 1 each).
    stroke_weight : float
        Weight of the squared mount strokes [1/s^4] (default 1e3: 10 mm of stroke costs as
        much as 0.32 m/s^2 of seat acceleration).
    damping_change_weight : float
        Weight of the squared change of command per step, the change measured as a fraction
        of the mount's range ``k_max - k_min`` [m^2/s^4] (default 1e-3).
    terminal_weight : float
        Weight of the cost to go from the horizon's end with the dampers held at the cab's
        own rates (:func:`cost_to_go_factors`) [-] (default 1: the whole of it; 0: none).

    Signals
    -------
    ``mpc_cost_start`` (the cost of the shifted plan it starts from) and ``mpc_cost`` (of
    the plan it applies) [m^2/s^4].
    """

    horizon: int = DEFAULT_HORIZON
    iterations: int = DEFAULT_ITERATIONS
    acceleration_weight: float | tuple[float, ...] = 1.0
    stroke_weight: float = 1e3
    damping_change_weight: float = 1e-3
    terminal_weight: float = 1.0

    numeric_fields: ClassVar[tuple[str, ...]] = (
        "acceleration_weight",
        "stroke_weight",
        "damping_change_weight",
        "terminal_weight",
    )
    signal_names: ClassVar[tuple[str, ...]] = ("mpc_cost_start", "mpc_cost")
    #: The sensors the law reads.
    needs: ClassVar[tuple[str, ...] | None] = ("x", "frame", "k_applied")
    label = "model predictive"

    @property
    def switching(self) -> bool:  # type: ignore[override]
        """Whether the step switches: with any solver iteration, yes. The projection's
        ``if_else`` drops a variable from the descent direction once it sits on a bound
        with the gradient pushing out, and the step length ``|d|^2 / |J_r d|^2`` along the
        whole direction changes with it, so every other variable's update jumps where a
        variable reaches a bound (measured: moving one plan entry off 0 by 1e-9 moved the
        next iterate by 0.27 of the damping range). With no iteration the command is the
        shifted plan, linear."""
        return self.iterations > 0

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(self, "horizon", _count("horizon", self.horizon))
        object.__setattr__(self, "iterations", _count("iterations", self.iterations, 0))

    @property
    def state_sizes(self) -> dict[str, int]:  # type: ignore[override]
        """``{"plan": 4 N}``: the last solution, normalised commands [-]."""
        return {"plan": 4 * self.horizon}

    def initial_state(self, params: CabParams) -> dict:
        """The plan of holding the initial damping (:meth:`initial_damping`) [-]."""
        k_min, k_max = bounds(params)
        theta = (self.initial_damping(params) - k_min) / (k_max - k_min)
        return {"plan": np.tile(theta, self.horizon)}

    def parameters(self, params: CabParams) -> dict:
        """``{"weights": (w_a x, y, z [-], w_s [1/s^4], w_dk [m^2/s^4], w_end [-])}``."""
        try:
            w_a = np.broadcast_to(np.asarray(self.acceleration_weight, dtype=float), (3,))
        except (TypeError, ValueError):
            raise ParameterError(
                f"acceleration_weight = {self.acceleration_weight!r} [-]: expected a number "
                "or one per axis (3)"
            ) from None
        for axis, value in zip(AXES, w_a, strict=True):
            check_number(f"acceleration_weight[{axis}]", value, "-", nonnegative=True)
        w_s = check_number("stroke_weight", self.stroke_weight, "1/s^4", nonnegative=True)
        w_dk = check_number(
            "damping_change_weight", self.damping_change_weight, "m^2/s^4", nonnegative=True
        )
        w_end = check_number("terminal_weight", self.terminal_weight, "-", nonnegative=True)
        return {"weights": np.array([*w_a, w_s, w_dk, w_end])}

    def problem(self, params: CabParams, period: float = 5e-3) -> PredictiveProblem:
        """The finite-horizon problem this law solves on ``params`` every ``period`` [s]."""
        return predictive_problem(params, period, self.horizon, self.actuator.time_constant_s)

    def symbolic_step(self, state, sensors, parameters, params, period) -> Step:
        k_min, k_max = damping_range(params)
        problem = self.problem(params, period)
        plan = state["plan"]
        previous = plan[:4]
        args = (
            sensors.x,
            sensors.frame,
            sensors.k_applied,
            previous,
            parameters["weights"],
            k_min,
            k_max,
        )
        start = shifted(plan, self.horizon)
        solution = problem.solve(start, self.iterations, *args)
        command = k_min + solution[:4] * (k_max - k_min)
        return Step(
            k_command=command,
            state={"plan": solution},
            signals={
                "mpc_cost_start": problem.cost(start, *args),
                "mpc_cost": problem.cost(solution, *args),
            },
        )


__all__ = [
    "ModelPredictive",
    "PredictionModel",
    "PredictiveProblem",
    "prediction_model",
    "predictive_problem",
    "shifted",
    "valve_factors",
]
