"""The cab's compiled period map under steady sine frame motion.

:func:`forced_rhs` is the nonlinear cab (:class:`cabctl.model.nonlinear.CabModel`) driven by
a steady :class:`~cabctl.excitation.Sine` -- ``A_i sin(2 pi f t + phi_i)`` at every mount
along one axis, the ramp left out, since a periodic orbit is the state after it -- with fixed
dampers, the forcing and the dampers an input ``p`` (:func:`forcing_parameters`).

The period map (:func:`compiled_period_map`) takes RK4 steps of at most :data:`MAX_STEP_S`
(the simulation's own step), the state and its sensitivity matrix together, in one compiled
C loop per cab and axis (:func:`variational_chunk`) -- or, with ``parametric=True``, per
:func:`~cabctl.cab.vector.structure_key` and axis, the cab's numbers an input
(:func:`parametric_variational_chunk`), for design sweeps
(:mod:`cabctl.design.design_metrics`). Accuracy, measured against 4x finer steps on the
default cab under 35 mm of heave: an orbit that stays off the end stops has its multipliers
to 1e-12; one that strikes the stops (a kink in the force, whose contact instants fall
between steps) to about 1e-3 relative. :func:`output_chunk` steps the state alone,
recording :data:`RESPONSE_ROWS` (the frequency response's amplitudes).

The guess of the response the cab settles to from rest: :func:`settled_state` (simulated)
or :func:`settled_by_period_map` (on the period map's own steps).
"""

from __future__ import annotations

import dataclasses
import functools
import math
import threading

import casadi as ca
import numpy as np

from cabctl.cab.params import CabParams
from cabctl.cab.vector import cab_vector, structure_key
from cabctl.core.errors import SimulationError
from cabctl.core.signals import AXES, MOUNT_NAMES, STATES
from cabctl.excitation import Sine
from cabctl.floquet.orbits import rk4_step, rk4_variational_step
from cabctl.model.nonlinear import CabModel
from cabctl.sim.codegen import compiled_chain
from cabctl.sim.simulation import simulate
from controllers import Passive

__all__ = [
    "CHUNK_STEPS",
    "MAX_STEP_S",
    "RESPONSE_ROWS",
    "compiled_period_map",
    "forced_rhs",
    "forcing_parameters",
    "output_chunk",
    "parametric_variational_chunk",
    "run_outputs",
    "run_variational",
    "settled_by_period_map",
    "settled_state",
    "steps_for",
    "variational_chunk",
]


#: Largest RK4 step of the cab's period map [s]: the simulation's default step.
MAX_STEP_S = 1e-3


#: RK4 steps per compiled call of the period map [-]: a period is a whole number of calls.
CHUNK_STEPS = 32


@functools.lru_cache(maxsize=16)
def forced_rhs(params: CabParams, axis: str, bump_stops: bool = True) -> ca.Function:
    """``(x, t, p) -> dx/dt`` of the cab under sine frame motion along ``axis``;
    ``p = (omega [rad/s], a_c (4) [m], a_s (4) [m], k_z (4) [N s/m])``: mount ``i`` moves
    ``a_c,i sin(omega t) + a_s,i cos(omega t)``."""
    return _forced_rhs(CabModel(params, bump_stops=bump_stops), axis)


def _forced_rhs(model, axis: str) -> ca.Function:
    """:func:`forced_rhs` of a :class:`~cabctl.model.nonlinear.CabModel`; a parametric model's takes
    the cab vector (:func:`cabctl.cab.vector.cab_vector`) last: ``(x, t, p, cab)``."""
    x, t, p = ca.SX.sym("x", 12), ca.SX.sym("t"), ca.SX.sym("p", 13)
    cab = [ca.SX.sym("cab", model.cab_layout.size)] if model.parametric else []
    xdot = model.rhs(x, p[9:13], _frame(t, p, axis), ca.DM.zeros(6), *cab)
    names = ["x", "t", "p", *(["cab"] if cab else [])]
    return ca.Function("cab_forced", [x, t, p, *cab], [xdot], names, ["xdot"])


def _frame(t, p, axis: str):
    """The frame input (24) at time ``t`` of the forcing ``p`` (:func:`forced_rhs`)."""
    omega, a_c, a_s = p[0], p[1:5], p[5:9]
    s, c = ca.sin(omega * t), ca.cos(omega * t)
    j = AXES.index(axis)
    frame_d, frame_v = ca.SX.zeros(3, 4), ca.SX.zeros(3, 4)
    frame_d[j, :] = (a_c * s + a_s * c).T
    frame_v[j, :] = (omega * (a_c * c - a_s * s)).T
    return ca.vertcat(ca.reshape(frame_d, 12, 1), ca.reshape(frame_v, 12, 1))


#: What a frequency response reports along an orbit: the states, the seat acceleration in
#: the body frame [m/s^2] and the strokes [m].
RESPONSE_ROWS = (
    *STATES,
    *(f"seat_acceleration_{a}" for a in AXES),
    *(f"stroke_{m}" for m in MOUNT_NAMES),
)


@functools.lru_cache(maxsize=16)
def output_chunk(params: CabParams, axis: str, bump_stops: bool):
    """:data:`CHUNK_STEPS` RK4 steps of the forced cab recording :data:`RESPONSE_ROWS` at
    each step's start, compiled: ``(x, t, p, h) -> (x, t, rows)``."""
    model = CabModel(params, bump_stops=bump_stops)
    rhs = forced_rhs(params, axis, bump_stops)
    x, t, p, h = ca.SX.sym("x", 12), ca.SX.sym("t"), ca.SX.sym("p", 13), ca.SX.sym("h")
    y = model.output(x, p[9:13], _frame(t, p, axis), ca.DM.zeros(6))
    names = model.output_names
    picked = ca.vertcat(*(y[names.index(r)] for r in RESPONSE_ROWS[12:]))
    x_next = rk4_step(lambda xi, ti: rhs(xi, ti, p), x, t, h)
    step = ca.Function(
        f"cab_response_{axis}",
        [x, t, p, h],
        [x_next, t + h, ca.vertcat(x, picked)],
        ["x", "t", "p", "h"],
        ["x_next", "t_next", "rows"],
        {"cse": True},
    )
    return compiled_chain(step, CHUNK_STEPS, {0: 0, 1: 1}, constant=(2, 3))


@functools.lru_cache(maxsize=16)
def variational_chunk(params: CabParams, axis: str, bump_stops: bool):
    """:data:`CHUNK_STEPS` RK4 steps of the forced cab with its sensitivity matrix, one
    compiled C loop (:mod:`cabctl.sim.codegen`) for every forcing and step size:
    ``(z = [x; vec(Phi)], t, p, h) -> (z, t)`` with ``Phi = dx/dx0`` stepped by RK4 of the
    variational equations (exactly the derivative of the RK4 map), ``J Phi`` with the
    sparse Jacobian ``J``: 27 % faster than differentiating the step in 12 directions.
    The cab's numbers are constants of the code: one library per cab."""
    return _variational_chain(forced_rhs(params, axis, bump_stops), f"cab_variational_{axis}")


#: The parametric variational chunks built in this process, by ``(structure key, axis,
#: bump stops)``: ``(chunk, cab layout)``.
_PARAMETRIC_CHUNKS: dict[tuple, tuple] = {}
_PARAMETRIC_LOCK = threading.Lock()


def parametric_variational_chunk(params: CabParams, axis: str, bump_stops: bool):
    """``(chunk, layout)``: :func:`variational_chunk` with the cab's numbers as its last
    input ``cab`` (``(z, t, p, h, cab) -> (z, t)``, ``cab`` laid out by ``layout``), built
    on the parametric :class:`~cabctl.model.nonlinear.CabModel`, so one library serves every cab of
    ``params``'s :func:`~cabctl.cab.vector.structure_key`."""
    key = (structure_key(params), axis, bool(bump_stops))
    with _PARAMETRIC_LOCK:
        built = _PARAMETRIC_CHUNKS.get(key)
    if built is None:
        model = CabModel(params, bump_stops=bump_stops, parametric=True)
        chunk = _variational_chain(_forced_rhs(model, axis), f"cab_variational_parametric_{axis}")
        with _PARAMETRIC_LOCK:
            built = _PARAMETRIC_CHUNKS.setdefault(key, (chunk, model.cab_layout))
    return built


def _variational_chain(rhs: ca.Function, name: str):
    """The compiled :data:`CHUNK_STEPS`-step variational chain of ``rhs`` ``(x, t, p[,
    cab]) -> dx/dt`` (:func:`variational_chunk`); inputs after ``p`` are constant over the
    chunk, as ``p`` and ``h`` are."""
    x, t, p, h = ca.SX.sym("x", 12), ca.SX.sym("t"), ca.SX.sym("p", 13), ca.SX.sym("h")
    extra_names = [rhs.name_in(i) for i in range(3, rhs.n_in())]
    extra = [ca.SX.sym(n, rhs.size_in(i)) for i, n in enumerate(extra_names, start=3)]
    phi = ca.SX.sym("phi", 12, 12)
    xdot = rhs(x, t, p, *extra)
    # J: 87 nonzeros
    f_and_jac = ca.Function("f_and_jac", [x, t, p, *extra], [xdot, ca.jacobian(xdot, x)])

    x_next, phi_next = rk4_variational_step(
        lambda xi, ti: f_and_jac(xi, ti, p, *extra)[0],
        lambda xi, ti: f_and_jac(xi, ti, p, *extra)[1],
        x,
        phi,
        t,
        h,
    )
    z = ca.vertcat(x, ca.reshape(phi, 144, 1))
    z_next = ca.vertcat(x_next, ca.reshape(phi_next, 144, 1))
    step = ca.Function(
        name,
        [z, t, p, h, *extra],
        [z_next, t + h],
        ["z", "t", "p", "h", *extra_names],
        ["z_next", "t_next"],
        {"cse": True},
    )
    constant = (2, 3, *range(4, 4 + len(extra)))
    return compiled_chain(step, CHUNK_STEPS, {0: 0, 1: 1}, constant=constant)


def compiled_period_map(
    params, axis: str, bump_stops: bool, period_s: float, parametric: bool = False
):
    """``(evaluate(x0, T, p) -> (x(T), M), steps)``: the cab's period map, steps of at
    most :data:`MAX_STEP_S`, a whole number of compiled :data:`CHUNK_STEPS`-step calls;
    ``parametric``: on the structure's parametric chunk, fed ``params``'s cab vector."""
    if parametric:
        chunk, layout = parametric_variational_chunk(params, axis, bool(bump_stops))
        cab = (cab_vector(params, layout),)
    else:
        chunk, cab = variational_chunk(params, axis, bool(bump_stops)), ()
    calls = math.ceil(steps_for(period_s) / CHUNK_STEPS)
    steps = calls * CHUNK_STEPS

    def evaluate(x0, T, p):
        return run_variational(chunk, calls, x0, T / steps, p, cab)

    return evaluate, steps


def run_variational(chunk, calls: int, x0, h: float, p, cab=()) -> tuple[np.ndarray, np.ndarray]:
    """``calls`` compiled chunks from ``x0`` with the identity as sensitivity (and the cab
    vector ``cab`` of a parametric chunk): the end state and the monodromy ``dx/dx0``
    (12, 12)."""
    z = np.concatenate([np.asarray(x0, dtype=float), np.eye(12).ravel(order="F")])
    t = 0.0
    for _ in range(calls):
        z_dm, t_dm = chunk(z, t, p, h, *cab)
        z, t = np.asarray(z_dm, dtype=float).ravel(), float(t_dm)
    return z[:12], z[12:].reshape(12, 12, order="F")


def run_outputs(chunk, calls: int, x0, h: float, p) -> tuple[np.ndarray, np.ndarray]:
    """``calls`` compiled :func:`output_chunk` calls from ``x0``: the end state and the
    :data:`RESPONSE_ROWS` at each step's start (rows x steps)."""
    x, t, rows = np.asarray(x0, dtype=float), 0.0, []
    for _ in range(calls):
        x_dm, t_dm, r = chunk(x, t, p, h)
        x, t = np.asarray(x_dm, dtype=float).ravel(), float(t_dm)
        rows.append(np.asarray(r, dtype=float))
    return x, np.hstack(rows)


def forcing_parameters(excitation: Sine, damping: np.ndarray) -> np.ndarray:
    """The ``p`` of :func:`forced_rhs` for a sine and the dampers."""
    a = excitation.amplitudes
    phi = excitation.mount_phases
    omega = 2 * math.pi * excitation.frequency_hz
    return np.concatenate([[omega], a * np.cos(phi), a * np.sin(phi), damping])


def steps_for(period_s: float) -> int:
    """RK4 steps per period: steps of at most :data:`MAX_STEP_S`, at least 100."""
    return max(100, math.ceil(period_s / MAX_STEP_S))


def settled_by_period_map(period_map, period_s: float, forcing, periods: int) -> np.ndarray:
    """The state after ``periods`` applications of ``period_map`` (:func:`compiled_period_map`,
    the forcing ``p`` = ``forcing``) from the design pose: the response the cab settles to,
    on the period map's own steps.

    Raises
    ------
    SimulationError
        The state went non-finite.
    """
    x = np.zeros(12)
    for n in range(1, periods + 1):
        x = period_map(x, period_s, forcing)[0]
        if not np.all(np.isfinite(x)):
            raise SimulationError(
                f"settling from rest: the state went non-finite in forcing period {n} of "
                f"{periods} (T = {period_s:.6g} s): no periodic response to analyse; try a "
                "smaller amplitude or more damping"
            )
    return x


def settled_state(
    params: CabParams, sine: Sine, damping: np.ndarray, periods: int, bump_stops: bool = True
) -> np.ndarray:
    """The state after ``periods`` forcing periods simulated from rest (the design pose),
    the sine without its ramp: a guess of the periodic response the cab settles to. The run
    ends on the simulation's time grid nearest a whole number of periods."""
    steady = dataclasses.replace(sine, ramp_s=0.0)
    run = simulate(
        params,
        steady,
        Passive(k_z=tuple(float(v) for v in damping)),
        t_end=periods / sine.frequency_hz,
        bump_stops=bump_stops,
        record_every=1_000_000,
    )
    return np.array(run.x[-1])
