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
recording :data:`RESPONSE_ROWS` (the frequency response's amplitudes);
:func:`compiled_state_map` (:func:`state_chunk`) steps the state alone on the period map's
steps, one call from Python a period (:func:`chained_calls`).

The response the cab settles to from rest: :func:`settle` on the state map, for as many
periods as the slowest linear mode needs to decay by :data:`SETTLE_DECAY`
(:func:`settling_periods`), ending sooner once the measured transient has.
"""

from __future__ import annotations

import functools
import math
import threading
from dataclasses import dataclass

import casadi as ca
import numpy as np

from cabctl.cab.params import CabParams
from cabctl.cab.vector import cab_vector, structure_key
from cabctl.core.signals import AXES, MOUNT_NAMES, STATES
from cabctl.excitation import Sine
from cabctl.floquet.orbits import answered, rk4_step, rk4_variational_step
from cabctl.floquet.stage_lanes import stage_lanes_chunk
from cabctl.linear.modes import coupled_modes
from cabctl.model.nonlinear import CabModel
from cabctl.sim.codegen import compiled_chain
from cabctl.sim.lanes import compiled_lanes

__all__ = [
    "CHUNK_STEPS",
    "LANE_KINDS",
    "MAX_SETTLE_PERIODS",
    "MAX_STEP_S",
    "MIN_SETTLE_PERIODS",
    "RESPONSE_ROWS",
    "SETTLE_DECAY",
    "STAGE_LANES",
    "BranchLaneMaps",
    "LaneMaps",
    "branch_lane_maps",
    "compiled_period_map",
    "compiled_state_map",
    "forced_rhs",
    "forcing_parameters",
    "lane_maps",
    "output_chunk",
    "parametric_state_chunk",
    "parametric_variational_chunk",
    "run_outputs",
    "run_variational",
    "settle",
    "settle_requests",
    "settling_periods",
    "state_chunk",
    "state_step",
    "steps_for",
    "strobe_requests",
    "variational_chunk",
    "variational_step",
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


#: Whether :func:`variational_chunk` is by default the chunk with the four Jacobians of a
#: step in vector lanes (:mod:`cabctl.floquet.stage_lanes`) where it can be built; else the
#: fused step's. Read when a chunk is first built (the chunks are cached: clear
#: ``variational_chunk``'s cache after changing it).
STAGE_LANES = True


@functools.lru_cache(maxsize=16)
def variational_chunk(params: CabParams, axis: str, bump_stops: bool, exact: bool | None = None):
    """:data:`CHUNK_STEPS` RK4 steps of the forced cab with its sensitivity matrix, one
    compiled C loop for every forcing and step size: ``(z = [x; vec(Phi)], t, p, h) -> (z,
    t)`` with ``Phi = dx/dx0`` stepped by RK4 of the variational equations (exactly the
    derivative of the RK4 map), ``J Phi`` with the sparse Jacobian ``J``. The cab's numbers
    are constants of the code: one library per cab.

    By default (``exact`` None: not :data:`STAGE_LANES`; False) the state's step scalar, the
    step's four Jacobians in vector lanes and ``Phi``'s update vectorized across its columns
    (:func:`cabctl.floquet.stage_lanes.stage_lanes_chunk`): 0.53x the fused step's time
    (median of 11 pairs, 0.46-0.60, the parametric roll's period map on an AMD EPYC core),
    the same numbers to rounding (measured up to 4e-14 of the monodromy's norm over a
    period). ``exact=True``, or where that chunk cannot be built: the fused step
    (:func:`variational_step`) chained by :func:`cabctl.sim.codegen.compiled_chain`, 27 %
    faster than differentiating the step in 12 directions."""
    if not (not STAGE_LANES if exact is None else exact):
        chunk, _ = stage_lanes_chunk(
            forced_rhs(params, axis, bump_stops), CHUNK_STEPS, f"cab_variational_{axis}_staged"
        )
        if chunk is not None:
            return chunk
    step = variational_step(params, axis, bump_stops)
    return compiled_chain(step, CHUNK_STEPS, {0: 0, 1: 1}, constant=(2, 3))


#: The parametric variational chunks built in this process, by ``(structure key, axis,
#: bump stops)``: ``(chunk, cab layout)``.
_PARAMETRIC_CHUNKS: dict[tuple, tuple] = {}
_PARAMETRIC_LOCK = threading.Lock()


def parametric_variational_chunk(params: CabParams, axis: str, bump_stops: bool):
    """``(chunk, layout)``: :func:`variational_chunk` with the cab's numbers as its last
    input ``cab`` (``(z, t, p, h, cab) -> (z, t)``, ``cab`` laid out by ``layout``), built
    on the parametric :class:`~cabctl.model.nonlinear.CabModel`, so one library serves every cab of
    ``params``'s :func:`~cabctl.cab.vector.structure_key`."""
    return _parametric(
        _PARAMETRIC_CHUNKS,
        _variational_chain,
        "cab_variational_parametric",
        params,
        axis,
        bump_stops,
    )


def _parametric(cache: dict, chain, name: str, params: CabParams, axis: str, bump_stops: bool):
    """``(chunk, layout)`` of ``chain`` on the parametric model of ``params``'s structure,
    built once per process (``cache``, by structure, axis and bump stops)."""
    key = (structure_key(params), axis, bool(bump_stops))
    with _PARAMETRIC_LOCK:
        built = cache.get(key)
    if built is None:
        model = CabModel(params, bump_stops=bump_stops, parametric=True)
        chunk = chain(_forced_rhs(model, axis), f"{name}_{axis}")
        with _PARAMETRIC_LOCK:
            built = cache.setdefault(key, (chunk, model.cab_layout))
    return built


def _variational_chain(rhs: ca.Function, name: str):
    """The compiled :data:`CHUNK_STEPS`-step variational chain of ``rhs`` ``(x, t, p[,
    cab]) -> dx/dt`` (:func:`variational_chunk`); inputs after ``p`` are constant over the
    chunk, as ``p`` and ``h`` are."""
    step = _variational_step(rhs, name)
    constant = tuple(range(2, step.n_in()))
    return compiled_chain(step, CHUNK_STEPS, {0: 0, 1: 1}, constant=constant)


def _variational_step(rhs: ca.Function, name: str) -> ca.Function:
    """One RK4 step of ``rhs`` with its sensitivity matrix, ``(z, t, p, h[, cab]) -> (z,
    t)``: the step :func:`_variational_chain` chains."""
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
    return ca.Function(
        name,
        [z, t, p, h, *extra],
        [z_next, t + h],
        ["z", "t", "p", "h", *extra_names],
        ["z_next", "t_next"],
        {"cse": True},
    )


@functools.lru_cache(maxsize=16)
def state_chunk(params: CabParams, axis: str, bump_stops: bool):
    """:data:`CHUNK_STEPS` RK4 steps of the forced cab, the state alone (no sensitivities,
    no outputs), compiled: ``(x, t, p, h) -> (x, t)``. The steps of :func:`variational_chunk`
    without its sensitivity matrix, so the same discrete period map, at about a tenth of
    its cost: what settling and the stroboscopic samples of
    :func:`~cabctl.floquet.cab_stability.stability` step with."""
    step = state_step(params, axis, bump_stops)
    return compiled_chain(step, CHUNK_STEPS, {0: 0, 1: 1}, constant=(2, 3))


#: The parametric state chunks built in this process (as :data:`_PARAMETRIC_CHUNKS`).
_PARAMETRIC_STATE_CHUNKS: dict[tuple, tuple] = {}


def parametric_state_chunk(params: CabParams, axis: str, bump_stops: bool):
    """``(chunk, layout)``: :func:`state_chunk` with the cab's numbers as its last input
    ``cab`` (as :func:`parametric_variational_chunk`), one library per structure."""
    return _parametric(
        _PARAMETRIC_STATE_CHUNKS, _state_chain, "cab_state_parametric", params, axis, bump_stops
    )


def _state_chain(rhs: ca.Function, name: str):
    """The compiled :data:`CHUNK_STEPS`-step chain of ``rhs`` ``(x, t, p[, cab]) -> dx/dt``,
    the state alone: ``(x, t, p, h[, cab]) -> (x, t)``."""
    step = _state_step(rhs, name)
    constant = tuple(range(2, step.n_in()))
    return compiled_chain(step, CHUNK_STEPS, {0: 0, 1: 1}, constant=constant)


def _state_step(rhs: ca.Function, name: str) -> ca.Function:
    """One RK4 step of ``rhs``, the state alone, ``(x, t, p, h[, cab]) -> (x, t)``: the
    step :func:`_state_chain` chains."""
    x, t, p, h = ca.SX.sym("x", 12), ca.SX.sym("t"), ca.SX.sym("p", 13), ca.SX.sym("h")
    extra_names = [rhs.name_in(i) for i in range(3, rhs.n_in())]
    extra = [ca.SX.sym(n, rhs.size_in(i)) for i, n in enumerate(extra_names, start=3)]
    x_next = rk4_step(lambda xi, ti: rhs(xi, ti, p, *extra), x, t, h)
    return ca.Function(
        name,
        [x, t, p, h, *extra],
        [x_next, t + h],
        ["x", "t", "p", "h", *extra_names],
        ["x_next", "t_next"],
        {"cse": True},
    )


@functools.lru_cache(maxsize=16)
def variational_step(params: CabParams, axis: str, bump_stops: bool) -> ca.Function:
    """The one RK4 step of the forced cab with its sensitivity matrix that
    :func:`variational_chunk` chains, ``(z, t, p, h) -> (z, t)``."""
    return _variational_step(forced_rhs(params, axis, bump_stops), f"cab_variational_{axis}")


@functools.lru_cache(maxsize=16)
def state_step(params: CabParams, axis: str, bump_stops: bool) -> ca.Function:
    """The one RK4 step of the forced cab, the state alone, that :func:`state_chunk`
    chains, ``(x, t, p, h) -> (x, t)``."""
    return _state_step(forced_rhs(params, axis, bump_stops), f"cab_state_{axis}")


#: The period maps a :class:`LaneMaps` evaluates: the state alone on the period map's
#: steps, the state alone on the settling steps, the state and its monodromy.
LANE_KINDS = ("states", "coarse", "variational")


class LaneMaps:
    """The cab's period maps at one forcing period for up to :attr:`lanes` forcings per
    call: :data:`CHUNK_STEPS`-step chunks compiled for ``lanes`` runs at once in the
    processor's vector lanes (:func:`cabctl.sim.lanes.compiled_lanes`, from the steps that
    :func:`state_chunk` and :func:`variational_chunk` chain: the same RK4 of the same
    equations), a period one CasADi call. Each lane computes what the one-run map does, to
    rounding: the vector math library rounds some last bits of ``sin`` and ``cos``
    differently (about 1e-15 relative a step); ``exact=True`` puts the scalar math library
    in the lanes.

    Build with :func:`lane_maps`, which says why where no lane library can be had.

    Attributes
    ----------
    lanes : int
        Forcings per call [-].
    steps, coarse_steps : int
        RK4 steps per period of the period map and of the settling map [-] (as
        :func:`compiled_period_map` and :func:`compiled_state_map` with
        ``SETTLE_STEP_S``-sized steps take them).
    """

    def __init__(self, state_lanes, variational_lanes, lanes: int, period_s: float, settle_step_s):
        self.lanes, self.period = int(lanes), float(period_s)
        self._calls = {
            "states": math.ceil(steps_for(period_s) / CHUNK_STEPS),
            "coarse": math.ceil(steps_for(period_s, settle_step_s) / CHUNK_STEPS),
        }
        self._calls["variational"] = self._calls["states"]
        self.steps = self._calls["states"] * CHUNK_STEPS
        self.coarse_steps = self._calls["coarse"] * CHUNK_STEPS
        self._chunks = {
            "states": state_lanes,
            "coarse": state_lanes,
            "variational": variational_lanes,
        }

    def evaluate(self, kind: str, states, forcings) -> list:
        """The map ``kind`` (:data:`LANE_KINDS`) over one period from each of ``states``
        (up to :attr:`lanes` of them, 12 each, phase zero) under the matching
        ``forcings`` (``p`` of :func:`forced_rhs`): a list of end states, or with
        ``"variational"`` of ``(end state, monodromy (12, 12))``."""
        calls = self._calls[kind]
        h = self.period / (calls * CHUNK_STEPS)
        return _lane_evaluate(
            self._chunks[kind], calls, self.lanes, kind, states, forcings, lambda p: h
        )


def _lane_evaluate(chunk, calls: int, lanes: int, kind: str, states, forcings, step) -> list:
    """:meth:`LaneMaps.evaluate` and :meth:`BranchLaneMaps.evaluate` on the lane chunk
    ``chunk``, ``calls`` calls a period, the step size ``step(p)`` of the padded forcings
    ``p (lanes, 13)`` (a number, or a column of one per lane)."""
    n = len(states)
    if not 1 <= n <= lanes or len(forcings) != n:
        raise ValueError(f"{n} states, {len(forcings)} forcings: 1 to {lanes} of each")
    x = np.empty((lanes, 12))
    p = np.empty((lanes, 13))
    x[:n], p[:n] = states, forcings
    x[n:], p[n:] = x[0], p[0]  # the spare lanes repeat the first: finite, unused
    run = _lane_calls(chunk, calls, lanes)
    if kind == "variational":
        z = np.hstack([x, np.tile(np.eye(12).ravel(order="F"), (lanes, 1))])
        z = np.asarray(run(z, p, step(p)), dtype=float)
        return [(z[i, :12].copy(), z[i, 12:].reshape(12, 12, order="F")) for i in range(n)]
    z = np.asarray(run(x, p, step(p)), dtype=float)
    return [z[i].copy() for i in range(n)]


@functools.lru_cache(maxsize=256)
def _lane_calls(chunk: ca.Function, calls: int, lanes: int) -> ca.Function:
    """``calls`` calls of a lane chunk ``(z (lanes, n), t (lanes, 1), p (lanes, 13), h) ->
    (z, t)`` from ``t = 0`` as one function ``(z0, p, h) -> z`` (as :func:`chained_calls`)."""
    z0 = ca.MX.sym("z0", chunk.size_in(0))
    rest = [ca.MX.sym(chunk.name_in(i), chunk.size_in(i)) for i in range(2, chunk.n_in())]
    z, t = z0, ca.MX.zeros(lanes, 1)
    for _ in range(int(calls)):
        z, t = chunk(z, t, *rest)
    return ca.Function(f"{chunk.name()}_x{calls}", [z0, *rest], [z])


def lane_maps(
    params: CabParams,
    axis: str,
    bump_stops: bool,
    period_s: float,
    lanes: int,
    settle_step_s: float,
    *,
    exact: bool = False,
    build: bool = True,
) -> tuple[LaneMaps | None, str | None]:
    """``(maps, None)``: the :class:`LaneMaps` of the cab at ``period_s`` [s] for ``lanes``
    forcings per call, settling on steps of at most ``settle_step_s`` [s]; ``(None, why)``
    where the lane libraries cannot be had (fewer than 2 lanes, no C compiler, a failed
    build; ``build=False``: not in the disk cache yet). The two libraries are compiled
    once per cab, axis, end stops, lane width and ``exact`` and kept in the disk cache
    (:mod:`cabctl.sim.library_cache`)."""
    chunks = _lane_chunks(params, axis, bool(bump_stops), int(lanes), bool(exact), bool(build))
    if chunks[0] is None:
        return None, chunks[1]
    return LaneMaps(*chunks, int(lanes), float(period_s), float(settle_step_s)), None


class BranchLaneMaps:
    """The cab's period maps for up to :attr:`lanes` forcings per call, each at its own
    forcing frequency on the same number of steps per period (so each lane its own step
    size): the lane libraries of :class:`LaneMaps` with the step size a lane input, for
    continuations traced side by side (:func:`~cabctl.floquet.cab_response.frequency_responses`).
    Each lane computes what the one-run map does, to the vector math library's rounding
    (:class:`LaneMaps`).

    Build with :func:`branch_lane_maps`.

    Attributes
    ----------
    lanes : int
        Forcings per call [-].
    steps : int
        RK4 steps per period [-], a whole number of :data:`CHUNK_STEPS`-step calls.
    """

    def __init__(self, state_lanes, variational_lanes, lanes: int, steps: int):
        if steps % CHUNK_STEPS:
            raise ValueError(f"steps = {steps}: expected a multiple of {CHUNK_STEPS}")
        self.lanes, self.steps = int(lanes), int(steps)
        self._chunks = {"states": state_lanes, "variational": variational_lanes}

    def evaluate(self, kind: str, states, forcings) -> list:
        """The map ``kind`` (``"states"`` or ``"variational"``) over one period ``2 pi /
        p[0]`` of each forcing ``p`` of ``forcings`` (:func:`forced_rhs`), from the matching
        state of ``states`` (phase zero), up to :attr:`lanes` of each: a list of end states,
        or with ``"variational"`` of ``(end state, monodromy (12, 12))``."""

        def step(p):  # each lane its forcing's period over the same steps
            return (2 * math.pi / p[:, 0] / self.steps)[:, None]

        calls = self.steps // CHUNK_STEPS
        return _lane_evaluate(self._chunks[kind], calls, self.lanes, kind, states, forcings, step)


def branch_lane_maps(
    params: CabParams,
    axis: str,
    bump_stops: bool,
    steps: int,
    lanes: int,
    *,
    build: bool = True,
) -> tuple[BranchLaneMaps | None, str | None]:
    """``(maps, None)``: the :class:`BranchLaneMaps` of the cab on ``steps`` RK4 steps per
    period for ``lanes`` forcings per call; ``(None, why)`` where the lane libraries cannot
    be had (as :func:`lane_maps`). Compiled once per cab, axis, end stops and lane width,
    and kept in the disk cache."""
    chunks = _lane_chunks(params, axis, bool(bump_stops), int(lanes), False, bool(build), True)
    if chunks[0] is None:
        return None, chunks[1]
    return BranchLaneMaps(*chunks, int(lanes), int(steps)), None


#: The lane libraries loaded in this process, by cab, axis, end stops, lanes and exactness.
_LANE_CHUNKS: dict[tuple, tuple] = {}


def _lane_chunks(params, axis, bump_stops, lanes, exact, build, lane_steps=False):
    """``(state lanes, variational lanes)`` or ``(None, why)``; a success is kept for the
    process. ``lane_steps``: each lane its own step size ``h`` (``(lanes, 1)``), else one
    for all."""
    key = (params, axis, bump_stops, lanes, exact, lane_steps)
    with _PARAMETRIC_LOCK:
        chunks = _LANE_CHUNKS.get(key)
    if chunks is None:
        chunks = _lane_chunks_built(params, axis, bump_stops, lanes, exact, build, lane_steps)
        if chunks[0] is not None:
            with _PARAMETRIC_LOCK:
                chunks = _LANE_CHUNKS.setdefault(key, chunks)
    return chunks


def _lane_chunks_built(params, axis, bump_stops, lanes, exact, build, lane_steps):
    built = []
    for step in (state_step(params, axis, bump_stops), variational_step(params, axis, bump_stops)):
        suffix = ("_exact" if exact else "") + ("_steps" if lane_steps else "")
        function, why = compiled_lanes(
            step,
            CHUNK_STEPS,
            lanes,
            {0: 0, 1: 1},
            shared=() if lane_steps else (3,),
            exact=exact,
            name=f"{step.name()}_lanes{lanes}{suffix}",
            build=build,
        )
        if function is None:
            return None, why
        built.append(function)
    return tuple(built)


def compiled_period_map(
    params,
    axis: str,
    bump_stops: bool,
    period_s: float,
    parametric: bool = False,
    exact: bool | None = None,
):
    """``(evaluate(x0, T, p) -> (x(T), M), steps)``: the cab's period map, steps of at
    most :data:`MAX_STEP_S`, a whole number of compiled :data:`CHUNK_STEPS`-step calls
    (:func:`variational_chunk`, ``exact`` as there); ``parametric``: on the structure's
    parametric chunk, fed ``params``'s cab vector."""
    if parametric:
        chunk, layout = parametric_variational_chunk(params, axis, bool(bump_stops))
        cab = (cab_vector(params, layout),)
    else:
        chunk, cab = variational_chunk(params, axis, bool(bump_stops), exact), ()
    calls = math.ceil(steps_for(period_s) / CHUNK_STEPS)
    steps = calls * CHUNK_STEPS

    def evaluate(x0, T, p):
        return run_variational(chunk, calls, x0, T / steps, p, cab)

    return evaluate, steps


class StateMap:
    """The cab's period map on the state alone (:func:`compiled_state_map`), on the same
    steps as :func:`compiled_period_map`'s, so its fixed points are that map's.

    Attributes
    ----------
    steps : int
        RK4 steps per period.
    calls : int
        Compiled :data:`CHUNK_STEPS`-step calls per period.
    """

    def __init__(self, chunk, calls: int, cab=()):
        self.chunk, self.calls, self.cab = chunk, calls, tuple(cab)
        self.steps = calls * CHUNK_STEPS

    def advance(self, x0, period_s: float, p) -> np.ndarray:
        """The state one period ``period_s`` [s] after ``x0`` (phase zero), forcing ``p``."""
        period = chained_calls(self.chunk, self.calls)
        x = period(np.asarray(x0, dtype=float), p, period_s / self.steps, *self.cab)
        return np.asarray(x, dtype=float).ravel()

    def strobe(self, x0, period_s: float, p, periods: int) -> np.ndarray:
        """The stroboscopic samples: the state at phase zero after each of ``periods``
        periods from ``x0``, ``x0`` first (``(periods + 1, 12)``); ending early, with it,
        at the first state that is not finite."""
        return answered(strobe_requests(x0, periods), lambda x: self.advance(x, period_s, p))

    def within_period(self, x0, period_s: float, p) -> np.ndarray:
        """The states at the end of each compiled call over one period from ``x0``,
        ``x0`` first: ``(calls + 1, 12)``, every :data:`CHUNK_STEPS` steps."""
        h, x, t = period_s / self.steps, np.asarray(x0, dtype=float), 0.0
        states = [x]
        for _ in range(self.calls):
            x_dm, t_dm = self.chunk(x, t, p, h, *self.cab)
            x, t = np.asarray(x_dm, dtype=float).ravel(), float(t_dm)
            states.append(x)
        return np.array(states)


def strobe_requests(x0, periods: int):
    """:meth:`StateMap.strobe` as a generator: it yields each state to advance one period,
    is sent the state a period later, and returns the samples."""
    x = np.asarray(x0, dtype=float)
    samples = [x]
    for _ in range(int(periods)):
        x = yield x
        samples.append(x)
        if not np.all(np.isfinite(x)):
            break
    return np.array(samples)


def compiled_state_map(
    params,
    axis: str,
    bump_stops: bool,
    period_s: float,
    parametric: bool = False,
    max_step_s: float = MAX_STEP_S,
) -> StateMap:
    """The :class:`StateMap` of the cab at ``period_s`` [s]: :func:`compiled_period_map`'s
    steps without the sensitivities (:func:`state_chunk`, or with ``parametric`` the
    structure's :func:`parametric_state_chunk`, fed ``params``'s cab vector); with a
    ``max_step_s`` [s] other than :data:`MAX_STEP_S`, steps of at most that instead (the
    same compiled chunk, fewer calls)."""
    if parametric:
        chunk, layout = parametric_state_chunk(params, axis, bool(bump_stops))
        cab = (cab_vector(params, layout),)
    else:
        chunk, cab = state_chunk(params, axis, bool(bump_stops)), ()
    steps = steps_for(period_s, max_step_s)
    return StateMap(chunk, math.ceil(steps / CHUNK_STEPS), cab)


def run_variational(chunk, calls: int, x0, h: float, p, cab=()) -> tuple[np.ndarray, np.ndarray]:
    """``calls`` compiled chunks from ``x0`` with the identity as sensitivity (and the cab
    vector ``cab`` of a parametric chunk): the end state and the monodromy ``dx/dx0``
    (12, 12)."""
    z = np.concatenate([np.asarray(x0, dtype=float), np.eye(12).ravel(order="F")])
    z = np.asarray(chained_calls(chunk, calls)(z, p, h, *cab), dtype=float).ravel()
    return z[:12], z[12:].reshape(12, 12, order="F")


@functools.lru_cache(maxsize=256)
def chained_calls(chunk: ca.Function, calls: int) -> ca.Function:
    """``calls`` calls of a compiled chunk ``(z, t, p, h[, cab]) -> (z, t)`` from ``t = 0``
    as one CasADi function ``(z0, p, h[, cab]) -> z``, so a period is one call from Python:
    each call from Python costs about 60 us more than one inside CasADi (measured: 8 % of
    a variational period, three quarters of a state-only one). The same arithmetic in the
    same order: the numbers are those of calling the chunk in a loop, to the bit."""
    z0 = ca.MX.sym("z0", chunk.size_in(0))
    rest = [ca.MX.sym(chunk.name_in(i), chunk.size_in(i)) for i in range(2, chunk.n_in())]
    z, t = z0, ca.MX(0.0)
    for _ in range(int(calls)):
        z, t = chunk(z, t, *rest)
    return ca.Function(f"{chunk.name()}_x{calls}", [z0, *rest], [z])


def run_outputs(chunk, calls: int, x0, h: float, p) -> tuple[np.ndarray, np.ndarray]:
    """``calls`` compiled :func:`output_chunk` calls from ``x0``: the end state and the
    :data:`RESPONSE_ROWS` at each step's start (rows x steps), in one call from Python
    (:func:`chained_outputs`)."""
    x, rows = chained_outputs(chunk, calls)(np.asarray(x0, dtype=float), p, h)
    return np.asarray(x, dtype=float).ravel(), np.asarray(rows, dtype=float)


@functools.lru_cache(maxsize=256)
def chained_outputs(chunk: ca.Function, calls: int) -> ca.Function:
    """``calls`` calls of a compiled :func:`output_chunk` ``(x, t, p, h) -> (x, t, rows)``
    from ``t = 0`` as one CasADi function ``(x0, p, h) -> (x, rows)``, the rows of every
    call side by side: one call and one conversion from Python a period instead of one a
    chunk (a period's outputs took 1.8x its variational map that way). The same arithmetic
    in the same order, so the numbers of calling the chunk in a loop, to the bit."""
    x0 = ca.MX.sym("x0", chunk.size_in(0))
    p, h = ca.MX.sym("p", chunk.size_in(2)), ca.MX.sym("h", chunk.size_in(3))
    x, t, rows = x0, ca.MX(0.0), []
    for _ in range(int(calls)):
        x, t, r = chunk(x, t, p, h)
        rows.append(r)
    return ca.Function(f"{chunk.name()}_x{calls}", [x0, p, h], [x, ca.horzcat(*rows)])


def forcing_parameters(excitation: Sine, damping: np.ndarray) -> np.ndarray:
    """The ``p`` of :func:`forced_rhs` for a sine and the dampers."""
    a = excitation.amplitudes
    phi = excitation.mount_phases
    omega = 2 * math.pi * excitation.frequency_hz
    return np.concatenate([[omega], a * np.cos(phi), a * np.sin(phi), damping])


def steps_for(period_s: float, max_step_s: float = MAX_STEP_S) -> int:
    """RK4 steps per period: steps of at most ``max_step_s`` [s], at least 100."""
    return max(100, math.ceil(period_s / max_step_s))


#: The share of its start to which the slowest linear mode's transient decays while the
#: cab settles from rest [-]: 1e-3, e^-6.9 (the settled state is then within 0.1 % of the
#: transient's size from the orbit it settles to, well inside Newton's basin).
SETTLE_DECAY = 1e-3

#: The fewest and the most forcing periods the cab settles for by default [-]. 200 periods
#: of the state map cost about 0.5 s (measured: 2.5 ms a period of 864 steps).
MIN_SETTLE_PERIODS = 3
MAX_SETTLE_PERIODS = 200


def settling_periods(params: CabParams, damping, period_s: float, decay: float = SETTLE_DECAY):
    """The forcing periods the cab settles for from rest by default: enough for the slowest
    mode of the linear cab at ``damping`` [N s/m] to decay by ``decay``,
    ``ceil(ln(1 / decay) / (sigma T))`` with ``sigma = min -Re(s)`` over its poles ``s``
    [1/s] (a mode ``exp(s t)`` decays by ``exp(-sigma T)`` a period ``T``), within
    [:data:`MIN_SETTLE_PERIODS`, :data:`MAX_SETTLE_PERIODS`] (the most where no mode
    decays)."""
    sigma = _slowest_decay_rate(params, tuple(float(v) for v in np.ravel(damping)))
    if not sigma > 0:
        return MAX_SETTLE_PERIODS
    periods = math.ceil(math.log(1.0 / decay) / (sigma * period_s))
    return int(min(max(periods, MIN_SETTLE_PERIODS), MAX_SETTLE_PERIODS))


@functools.lru_cache(maxsize=256)
def _slowest_decay_rate(params: CabParams, damping: tuple) -> float:
    """``min -Re(s)`` over the poles of the general linear cab at ``damping`` [1/s]."""
    return min(-m.pole.real for m in coupled_modes(params.with_damping(damping)))


@dataclass(frozen=True, eq=False)
class Settling:
    """The cab's settling from rest under a steady sine (:func:`settle`).

    Attributes
    ----------
    state : ndarray (12,)
        The state at phase zero after :attr:`periods` (the last finite one, if it diverged).
    periods : int
        Forcing periods run [-].
    budget : int
        The most periods allowed [-].
    decay : float
        The last period's change of the state over the largest change of any period [-]:
        how far the transient has decayed (NaN if it diverged).
    diverged : bool
        Whether the state went non-finite (in period ``periods + 1``).
    """

    state: np.ndarray
    periods: int
    budget: int
    decay: float
    diverged: bool


def settle(
    state_map: StateMap,
    period_s: float,
    forcing,
    budget: int,
    *,
    decay: float = SETTLE_DECAY,
    early: bool = True,
    x0=None,
) -> Settling:
    """Step the cab from rest (or ``x0``) by its period map ``state_map`` for at most
    ``budget`` periods of ``period_s`` [s] under the forcing ``forcing``; with ``early``,
    end sooner, once the change of the state over a period (``|x_(n+1) - x_n|_inf``) has
    been at most ``decay`` times the largest change for two periods running: the
    transient has decayed by that much, measured, in the modes the forcing excites (a
    mode it does not excite, such as the roll of a left-right symmetric cab under heave,
    need not be waited for)."""
    return answered(
        settle_requests(budget, decay=decay, early=early, x0=x0),
        lambda x: state_map.advance(x, period_s, forcing),
    )


def settle_requests(budget: int, *, decay: float = SETTLE_DECAY, early: bool = True, x0=None):
    """:func:`settle` as a generator: it yields each state to advance one period, is sent
    the state a period later, and returns the :class:`Settling`
    (:func:`~cabctl.floquet.orbits.answered` runs it on a :class:`StateMap`)."""
    x = np.zeros(12) if x0 is None else np.asarray(x0, dtype=float)
    largest, change, quiet, n = 0.0, 0.0, 0, 0
    for n in range(1, int(budget) + 1):
        x_new = yield x
        if not np.all(np.isfinite(x_new)):
            return Settling(x, n - 1, int(budget), math.nan, True)
        change = float(np.abs(x_new - x).max())
        largest, x = max(largest, change), x_new
        quiet = quiet + 1 if change <= decay * largest else 0
        if early and quiet >= 2 and n >= MIN_SETTLE_PERIODS:
            break
    return Settling(x, n, int(budget), change / largest if largest > 0 else 0.0, False)
