"""Floquet stability of the cab under periodic frame motion.

The nonlinear cab (:class:`cabctl.model.nonlinear.CabModel`) driven by a steady :class:`~cabctl.
excitation.Sine` -- ``A_i sin(2 pi f t + phi_i)`` at every mount along one axis, the ramp
left out, since a periodic orbit is the state after it -- with fixed dampers has a periodic
steady response. Its Floquet multipliers (:mod:`cabctl.floquet.orbits`) say whether that
response is stable, and if not, how fast a disturbance grows (``ln|mu|_max / T``) and in
which motion: a principal parametric roll is a roll-dominated multiplier leaving through -1
(the cab rolling at half the excitation frequency), a roll that grows in step with the
forcing one leaving through +1 (the default cab's, under heave into its stops).

The period map takes RK4 steps of at most :data:`MAX_STEP_S` (the simulation's own step),
the state and its sensitivity matrix together, in one compiled C loop per cab and axis --
or, with ``parametric=True``, per :func:`~cabctl.cab.vector.structure_key` and axis, the
cab's numbers an input, for design sweeps (:mod:`cabctl.design.design_metrics`).
Accuracy, measured against 4x finer steps on the default cab under 35 mm of heave: an
orbit that stays off the end stops has its multipliers to 1e-12; one that strikes the
stops (a kink in the force, whose contact instants fall between steps) to about 1e-3
relative.

Where several periodic responses coexist (a resonance bent over by the progressive
stops: between its folds, a large and a small orbit and an unstable one between them),
Newton's method finds the one nearest its guess; :func:`stability` starts from the design
pose unless given ``x_guess``, for example the end state of a simulation.
"""

from __future__ import annotations

import functools
import math
import threading
from dataclasses import dataclass

import casadi as ca
import numpy as np

from cabctl.cab.params import CabParams
from cabctl.core.errors import ParameterError
from cabctl.core.signals import AXES, DOF, MOUNT_NAMES, STATES
from cabctl.excitation import Excitation, Sine
from cabctl.floquet.orbits import PeriodicOrbit, rk4_step, rk4_variational_step, shoot

#: Largest RK4 step of the cab's period map [s]: the simulation's default step.
MAX_STEP_S = 1e-3


@dataclass(frozen=True, eq=False)
class Stability:
    """The Floquet verdict on the cab's periodic response.

    Attributes
    ----------
    orbit : PeriodicOrbit
        The periodic orbit (state at phase zero, monodromy, multipliers).
    damping : ndarray
        The fixed k_z of each mount [N s/m].
    excitation : Sine
        The forcing.
    motion : str
        The motion the critical multiplier's eigenvector lies in (``"roll"``, ``"heave"``,
        ...; :func:`cabctl.linear.modes.motion_name`).
    """

    orbit: PeriodicOrbit
    damping: np.ndarray
    excitation: Sine
    motion: str

    @property
    def multipliers(self) -> np.ndarray:
        """Floquet multipliers, largest modulus first."""
        return self.orbit.multipliers

    @property
    def max_multiplier(self) -> float:
        """``|mu|_max`` [-]."""
        return self.orbit.max_multiplier

    @property
    def growth_rate_per_s(self) -> float:
        """``ln|mu|_max / T`` [1/s]: positive, a disturbance grows."""
        return self.orbit.growth_rate_per_s

    @property
    def period_s(self) -> float:
        """The forcing period ``T`` [s]."""
        return self.orbit.period

    @property
    def stable(self) -> bool:
        """Whether the periodic response is stable."""
        return self.orbit.stable

    @property
    def kind(self) -> str:
        """How the critical multiplier sits: period doubling, fold or complex pair."""
        return self.orbit.kind

    def to_dict(self) -> dict:
        """JSON-ready summary."""
        return {
            "excitation": self.excitation.describe(),
            "damping_n_s_m": self.damping.tolist(),
            "period_s": self.period_s,
            "max_multiplier": self.max_multiplier,
            "growth_rate_per_s": self.growth_rate_per_s,
            "stable": self.stable,
            "critical_motion": self.motion,
            "critical_kind": self.kind,
            "multipliers": [[float(m.real), float(m.imag)] for m in self.multipliers],
            "orbit_residual": self.orbit.residual,
        }


def check_periodic(excitation) -> Sine:
    """``excitation`` if it is a steady sine, else a ParameterError saying why."""
    if isinstance(excitation, Sine):
        return excitation
    kind = getattr(excitation, "kind", type(excitation).__name__)
    if isinstance(excitation, Excitation):
        raise ParameterError(
            f"excitation = {kind!r}: Floquet analysis needs a periodic excitation, a steady "
            "sine; a road, a bump or a sweep has no period (simulate it instead)"
        )
    raise ParameterError(f"excitation = {excitation!r}: expected a cabctl.excitation.Sine")


def resolve_damping(params: CabParams, damping) -> np.ndarray:
    """The fixed k_z of each mount [N s/m]: ``None`` the cab's passive dampers, ``"soft"``
    / ``"hard"`` the ends of the semi-active range, one number or four."""
    if damping is None:
        return np.array(params.damping)
    if isinstance(damping, str):
        if damping not in ("soft", "hard"):
            raise ParameterError(
                f"damping = {damping!r}: expected 'soft', 'hard', a number or 4 numbers [N s/m]"
            )
        return np.array(params.damping_min if damping == "soft" else params.damping_max)
    return np.array(params.with_damping(damping).damping)


@functools.lru_cache(maxsize=16)
def forced_rhs(params: CabParams, axis: str, bump_stops: bool = True) -> ca.Function:
    """``(x, t, p) -> dx/dt`` of the cab under sine frame motion along ``axis``;
    ``p = (omega [rad/s], a_c (4) [m], a_s (4) [m], k_z (4) [N s/m])``: mount ``i`` moves
    ``a_c,i sin(omega t) + a_s,i cos(omega t)``."""
    from cabctl.model.nonlinear import CabModel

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
def _output_chunk(params: CabParams, axis: str, bump_stops: bool):
    """:data:`CHUNK_STEPS` RK4 steps of the forced cab recording :data:`RESPONSE_ROWS` at
    each step's start, compiled: ``(x, t, p, h) -> (x, t, rows)``."""
    from cabctl.model.nonlinear import CabModel
    from cabctl.sim.codegen import compiled_chain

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


#: Largest RK4 step along a frequency response [s]: twice the simulation's, since each
#: branch point needs several period maps (measured: multipliers within 1e-3 of the 1 ms
#: ones off the stops, where the orbits are smooth).
CONTINUATION_STEP_S = 2e-3

#: RK4 steps per compiled call of the period map [-]: a period is a whole number of calls.
CHUNK_STEPS = 32


@functools.lru_cache(maxsize=16)
def _variational_chunk(params: CabParams, axis: str, bump_stops: bool):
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
    """``(chunk, layout)``: :func:`_variational_chunk` with the cab's numbers as its last
    input ``cab`` (``(z, t, p, h, cab) -> (z, t)``, ``cab`` laid out by ``layout``), built
    on the parametric :class:`~cabctl.model.nonlinear.CabModel`, so one library serves every cab of
    ``params``'s :func:`~cabctl.cab.vector.structure_key`."""
    from cabctl.cab.vector import structure_key
    from cabctl.model.nonlinear import CabModel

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
    cab]) -> dx/dt`` (:func:`_variational_chunk`); inputs after ``p`` are constant over the
    chunk, as ``p`` and ``h`` are."""
    from cabctl.sim.codegen import compiled_chain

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
        from cabctl.cab.vector import cab_vector

        chunk, layout = parametric_variational_chunk(params, axis, bool(bump_stops))
        cab = (cab_vector(params, layout),)
    else:
        chunk, cab = _variational_chunk(params, axis, bool(bump_stops)), ()
    calls = math.ceil(steps_for(period_s) / CHUNK_STEPS)
    steps = calls * CHUNK_STEPS

    def evaluate(x0, T, p):
        return _run_variational(chunk, calls, x0, T / steps, p, cab)

    return evaluate, steps


def _run_variational(chunk, calls: int, x0, h: float, p, cab=()) -> tuple[np.ndarray, np.ndarray]:
    """``calls`` compiled chunks from ``x0`` with the identity as sensitivity (and the cab
    vector ``cab`` of a parametric chunk): the end state and the monodromy ``dx/dx0``
    (12, 12)."""
    z = np.concatenate([np.asarray(x0, dtype=float), np.eye(12).ravel(order="F")])
    t = 0.0
    for _ in range(calls):
        z_dm, t_dm = chunk(z, t, p, h, *cab)
        z, t = np.asarray(z_dm, dtype=float).ravel(), float(t_dm)
    return z[:12], z[12:].reshape(12, 12, order="F")


def _run_outputs(chunk, calls: int, x0, h: float, p) -> tuple[np.ndarray, np.ndarray]:
    """``calls`` compiled :func:`_output_chunk` calls from ``x0``: the end state and the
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


def stability(
    params: CabParams,
    excitation: Sine,
    damping=None,
    *,
    x_guess=None,
    settle_periods: int = 0,
    bump_stops: bool = True,
    parametric: bool = False,
) -> Stability:
    """Floquet stability of the cab's periodic response to a steady sine.

    Parameters
    ----------
    params : CabParams
        The cab.
    excitation : Sine
        The periodic frame motion (its ramp is left out).
    damping : None, "soft", "hard", float or 4 floats
        Fixed k_z [N s/m]: None the cab's passive dampers, "soft"/"hard" k_min/k_max.
    x_guess : array_like (12), optional
        Guess of the orbit's state at phase zero; default the design pose.
    settle_periods : int
        If > 0 (and no ``x_guess``), the guess is the state after that many forcing periods
        simulated from rest: the response the cab settles to, where several coexist.
    bump_stops : bool
        Include the end stops.
    parametric : bool
        False (default): the period map's compiled code has the cab's numbers folded in,
        one library per cab, about 1.17x faster a step. True: they are an input (the cab
        vector of :mod:`cabctl.cab.vector`), so every cab of one
        :func:`~cabctl.cab.vector.structure_key` shares one library: a design sweep
        compiles once. The multipliers are the same to round-off. ``settle_periods`` then
        settles by the period map itself (a simulation would build the design's own
        engine): the guess differs from the simulated one by the two step grids' error,
        and Newton finds the same orbit from either where both lie in its basin.

    Raises
    ------
    ParameterError
        The excitation is not a steady sine, or the damping is invalid.
    SimulationError
        The orbit search did not converge, or the settling response went non-finite (the
        message says what to try).
    """
    sine = check_periodic(excitation)
    k = resolve_damping(params, damping)
    period = 1.0 / sine.frequency_hz
    forcing = forcing_parameters(sine, k)
    period_map, steps = compiled_period_map(
        params, sine.axis, bump_stops, period, parametric=bool(parametric)
    )
    if x_guess is not None:
        guess = np.asarray(x_guess, dtype=float)
    elif settle_periods > 0 and parametric:
        guess = settled_by_period_map(period_map, period, forcing, int(settle_periods))
    elif settle_periods > 0:
        guess = settled_state(params, sine, k, int(settle_periods), bump_stops)
    else:
        guess = np.zeros(12)
    orbit = shoot(period_map, period, guess, forcing, steps)
    return Stability(orbit, k, sine, critical_motion(params, orbit))


def settled_by_period_map(period_map, period_s: float, forcing, periods: int) -> np.ndarray:
    """The state after ``periods`` applications of ``period_map`` (:func:`compiled_period_map`,
    the forcing ``p`` = ``forcing``) from the design pose: the response the cab settles to,
    on the period map's own steps.

    Raises
    ------
    SimulationError
        The state went non-finite.
    """
    from cabctl.core.errors import SimulationError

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
    import dataclasses

    from cabctl.sim.simulation import simulate
    from controllers import Passive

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


def critical_motion(params: CabParams, orbit: PeriodicOrbit) -> str:
    """The motion of the critical multiplier's eigenvector: its displacement part weighted
    by mass and inertia, named as a mode is (:func:`cabctl.linear.modes.motion_name`)."""
    from cabctl.linear.modes import motion_name

    mu, vectors = np.linalg.eig(orbit.monodromy)
    v = vectors[:, int(np.argmax(np.abs(mu)))]
    q = v[: len(DOF)]
    weights = np.array([params.mass] * 3 + list(np.diag(params.inertia_matrix)))
    energy = weights * np.abs(q) ** 2
    if not energy.sum() > 0:  # a rate-only vector: use the rates
        q = v[len(DOF) : len(STATES)]
        energy = weights * np.abs(q) ** 2
    return motion_name(q, energy / energy.sum())


#: Largest stability-chart grid [points].
MAX_CHART_POINTS = 40_000

#: Modes whose frequency and twice it a chart marks on its frequency axis.
MARKED_MODES = ("roll", "pitch", "heave")


@dataclass(frozen=True, eq=False)
class StabilityChart:
    """The largest Floquet multiplier of the cab over a grid of sine frequencies and
    amplitudes.

    Attributes
    ----------
    frequencies_hz : ndarray (n_f,)
        Excitation frequencies [Hz].
    amplitudes_m : ndarray (n_a,)
        Excitation amplitudes [m].
    max_multiplier : ndarray (n_a, n_f)
        ``|mu|_max`` [-] at each point (NaN where no orbit was found).
    growth_rate_per_s : ndarray (n_a, n_f)
        ``ln|mu|_max / T`` [1/s].
    motion, kind : ndarray of str (n_a, n_f)
        The critical multiplier's motion and kind (``""`` where no orbit was found).
    pattern, axis : str
        The frame pattern and its direction.
    damping : ndarray (4,)
        The fixed k_z [N s/m].
    marks_hz : dict
        ``{"2 f_roll": ..., "f_roll": ...}``: the mode frequencies (at this damping) and
        twice them, the principal parametric and the forced resonances [Hz].
    cab : str
        The cab's name.
    """

    frequencies_hz: np.ndarray
    amplitudes_m: np.ndarray
    max_multiplier: np.ndarray
    growth_rate_per_s: np.ndarray
    motion: np.ndarray
    kind: np.ndarray
    pattern: str
    axis: str
    damping: np.ndarray
    marks_hz: dict
    cab: str

    @property
    def unstable(self) -> np.ndarray:
        """Where the periodic response is unstable, ``|mu|_max > 1`` (n_a, n_f)."""
        with np.errstate(invalid="ignore"):
            return self.max_multiplier > 1.0

    def to_dict(self) -> dict:
        """JSON-ready summary (NaN as None)."""

        def plain(a):
            return [[None if not np.isfinite(v) else float(v) for v in row] for row in a]

        return {
            "cab": self.cab,
            "pattern": self.pattern,
            "axis": self.axis,
            "damping_n_s_m": self.damping.tolist(),
            "frequencies_hz": self.frequencies_hz.tolist(),
            "amplitudes_m": self.amplitudes_m.tolist(),
            "max_multiplier": plain(self.max_multiplier),
            "growth_rate_per_s": plain(self.growth_rate_per_s),
            "critical_motion": self.motion.tolist(),
            "critical_kind": self.kind.tolist(),
            "marks_hz": dict(self.marks_hz),
            "unstable_points": int(self.unstable.sum()),
        }

    def plot(self, ax=None, point=None):
        """The growth rate over the grid: unstable tongues shaded, the stability boundary
        ``|mu| = 1`` drawn, the mode frequencies and twice them marked; ``point`` =
        ``(f [Hz], A [m])`` marks a case (a scenario)."""
        from matplotlib.colors import TwoSlopeNorm

        from cabctl.core.plotting import new_figure

        fig = None
        if ax is None:
            fig = new_figure(9.0, 5.5)
            ax = fig.subplots()
        else:
            fig = ax.figure
        f, a = self.frequencies_hz, 1e3 * self.amplitudes_m
        rate = self.growth_rate_per_s
        finite = rate[np.isfinite(rate)]
        top = max(float(finite.max()) if finite.size else 1.0, 1e-3)
        low = min(float(finite.min()) if finite.size else -1.0, -1e-3)
        mesh = ax.pcolormesh(
            f, a, rate, shading="nearest", cmap="RdBu_r", norm=TwoSlopeNorm(0.0, low, top)
        )
        fig.colorbar(mesh, ax=ax, label="Floquet growth rate ln|μ|max / T [1/s]")
        if np.nanmax(self.max_multiplier) > 1.0 > np.nanmin(self.max_multiplier):
            ax.contour(f, a, self.max_multiplier, levels=[1.0], colors="k", linewidths=1.5)
        draw_marks(ax, self.marks_hz, f[0], f[-1], label_at=a[-1], ha="right")
        if point is not None:
            ax.plot(point[0], 1e3 * point[1], "k*", ms=14, label="scenario")
            ax.legend(loc="lower right")
        k = ", ".join(f"{v / 1e3:g}" for v in np.unique(self.damping))
        ax.set_title(
            f"Floquet stability, {self.cab} cab, frame {self.pattern} ({self.axis}), "
            f"k_z = {k} kN s/m (black: |μ| = 1)"
        )
        ax.set_xlabel("excitation frequency [Hz]")
        ax.set_ylabel("excitation amplitude [mm]")
        return fig


def mode_marks(params: CabParams, damping: np.ndarray) -> dict[str, float]:
    """The frequencies of the :data:`MARKED_MODES` at ``damping`` and twice them [Hz]:
    ``{"f_roll": ..., "2 f_roll": ..., ...}``, the forced and the principal parametric
    resonances a chart marks."""
    from cabctl.linear.modes import coupled_modes

    modes = coupled_modes(params.with_damping(damping))
    marks = {}
    for name in MARKED_MODES:
        fm = modes.by_motion(name).natural_frequency_hz
        marks[f"f_{name}"] = fm
        marks[f"2 f_{name}"] = 2 * fm
    return marks


def draw_marks(ax, marks: dict, low: float, high: float, label_at=None, ha="left") -> None:
    """Dotted vertical lines at the ``marks`` (label -> frequency [Hz]) within
    ``[low, high]``, labelled at the height ``label_at`` if given."""
    for label, value in marks.items():
        if low <= value <= high:
            ax.axvline(value, color="0.4", ls=":", lw=1)
            if label_at is not None:
                ax.text(value, label_at, f" {label}", rotation=90, va="top", ha=ha, fontsize=8)


def _check_grid(name: str, values, unit: str, positive: bool) -> np.ndarray:
    from cabctl.core.validation import check_number

    try:
        items = [float(v) for v in np.asarray(values, dtype=float).ravel()]
    except (TypeError, ValueError):
        raise ParameterError(f"{name}: expected numbers [{unit}]") from None
    if not items:
        raise ParameterError(f"{name}: expected at least one value [{unit}]")
    for i, v in enumerate(items):
        check_number(f"{name}[{i}]", v, unit, positive=positive, nonnegative=not positive)
    out = np.array(items)
    if np.any(np.diff(out) <= 0):
        raise ParameterError(f"{name}: values must increase [{unit}]")
    return out


def stability_chart(
    params: CabParams,
    pattern: str,
    frequencies_hz,
    amplitudes_m,
    damping=None,
    *,
    axis: str = "z",
    workers: int = 2,
    settle_periods: int = 10,
    bump_stops: bool = True,
) -> StabilityChart:
    """The largest Floquet multiplier over a grid of sine frequencies and amplitudes.

    Each point is the periodic response the cab settles to from rest: ``settle_periods``
    forcing periods simulated from the design pose, then Newton's method from there
    (:func:`stability`); so where a bent-over resonance has several responses, the chart
    shows the one a rig started at that point would find (the others are the frequency
    response's branches). Points run in ``workers`` processes (the compiled libraries are
    shared through the cache); one whose orbit is not found is NaN.

    Parameters
    ----------
    params : CabParams
        The cab.
    pattern : str
        Frame pattern (``heave``, ``torsion``, ``bending``, ``warp``).
    frequencies_hz, amplitudes_m : array_like
        Increasing grids [Hz], [m].
    damping : None, "soft", "hard", float or 4 floats
        Fixed k_z [N s/m] (:func:`stability`).
    axis : str
        Direction of the frame motion.
    workers : int
        Processes (1: in this one).
    settle_periods : int
        Forcing periods simulated from rest before the orbit search.
    """
    from concurrent.futures import ProcessPoolExecutor

    from cabctl.core.signals import MOUNT_PATTERNS
    from cabctl.core.validation import check_choice

    pattern = check_choice("pattern", pattern, MOUNT_PATTERNS)
    axis = check_choice("axis", axis, AXES)
    f = _check_grid("frequencies_hz", frequencies_hz, "Hz", positive=True)
    a = _check_grid("amplitudes_m", amplitudes_m, "m", positive=False)
    if f.size * a.size > MAX_CHART_POINTS:
        raise ParameterError(
            f"grid of {f.size} x {a.size} = {f.size * a.size} points: at most {MAX_CHART_POINTS}"
        )
    k = resolve_damping(params, damping)
    shape = (a.size, f.size)
    mu = np.full(shape, np.nan)
    rate = np.full(shape, np.nan)
    motion = np.full(shape, "", dtype=object)
    kind = np.full(shape, "", dtype=object)
    _variational_chunk(params, axis, bool(bump_stops))  # build once, before the workers

    points = [(i, j) for j in range(f.size) for i in range(a.size)]
    tasks = [
        (params, float(a[i]), float(f[j]), pattern, axis, tuple(k), settle_periods, bump_stops)
        for i, j in points
    ]
    if workers > 1 and len(tasks) > 1:
        with ProcessPoolExecutor(max_workers=int(workers)) as pool:
            results = list(pool.map(_chart_point, tasks, chunksize=max(1, len(tasks) // 32)))
    else:
        results = [_chart_point(task) for task in tasks]
    for (i, j), result in zip(points, results, strict=True):
        if result is not None:
            mu[i, j], rate[i, j], motion[i, j], kind[i, j] = result
    marks = mode_marks(params, k)
    return StabilityChart(
        frequencies_hz=f,
        amplitudes_m=a,
        max_multiplier=mu,
        growth_rate_per_s=rate,
        motion=motion.astype(str),
        kind=kind.astype(str),
        pattern=pattern,
        axis=axis,
        damping=k,
        marks_hz=marks,
        cab=params.name,
    )


def _chart_point(task):
    """One chart point in a worker: ``(|mu|max, growth rate, motion, kind)`` or None."""
    from cabctl.core.errors import SimulationError

    params, amplitude, frequency, pattern, axis, k, settle_periods, bump_stops = task
    sine = Sine(amplitude_m=amplitude, frequency_hz=frequency, pattern=pattern, axis=axis)
    try:
        s = stability(
            params, sine, np.array(k), settle_periods=settle_periods, bump_stops=bump_stops
        )
    except SimulationError:
        return None
    return s.max_multiplier, s.growth_rate_per_s, s.motion, s.kind


class _CabBranchMap:
    """The cab's period map over the forcing frequency for :func:`trace_branch`: a fixed
    number of steps (so the map is smooth in ``w``), ``dx(T)/dw`` by central differences."""

    def __init__(self, params, sine: Sine, k, steps: int, bump_stops: bool):
        self.chunk = _variational_chunk(params, sine.axis, bump_stops)
        self.outputs = _output_chunk(params, sine.axis, bump_stops)
        self.forcing = forcing_parameters(sine, k)
        self.calls = steps // CHUNK_STEPS
        self.steps = steps
        self.n = 12

    def _p(self, w):
        p = self.forcing.copy()
        p[0] = w
        return p

    def advance(self, x0, w):
        return _run_variational(
            self.chunk, self.calls, x0, 2 * math.pi / w / self.steps, self._p(w)
        )

    def __call__(self, x0, w):
        xT, M = self.advance(x0, w)
        dw = 1e-7 * w  # one-sided: the truncation error 1e-7 relative is below Newton's tol
        dxdw = (self._states(x0, w + dw)[0] - xT) / dw
        return xT, M, dxdw

    def _states(self, x0, w):
        """The end state and the recorded rows over one period (no sensitivities)."""
        return _run_outputs(self.outputs, self.calls, x0, 2 * math.pi / w / self.steps, self._p(w))

    def amplitude(self, x0, w):
        rows = self._states(x0, w)[1]
        return 0.5 * (rows.max(axis=1) - rows.min(axis=1))


@dataclass(frozen=True, eq=False)
class FrequencyResponse:
    """The cab's periodic responses over frequency under a steady sine of fixed amplitude.

    Attributes
    ----------
    branch : Branch
        The branch continued from the response the cab settles to at the first frequency;
        ``branch.amplitude`` has the rows of :data:`RESPONSE_ROWS`, ``branch.secondary``
        the branches that cross it at its branch points (for a left-right symmetric cab,
        the symmetric response giving way to a pair of mirror-image rolling ones).
    pattern, axis : str
        The frame pattern and its direction.
    amplitude_m : float
        The frame amplitude [m].
    damping : ndarray (4,)
        The fixed k_z [N s/m].
    marks_hz : dict
        Mode frequencies and twice them [Hz].
    cab : str
        The cab's name.
    """

    branch: object  # cabctl.floquet.continuation.Branch
    pattern: str
    axis: str
    amplitude_m: float
    damping: np.ndarray
    marks_hz: dict
    cab: str

    @property
    def frequencies_hz(self) -> np.ndarray:
        """``branch.omega / 2 pi`` [Hz], in branch order (it turns back at folds)."""
        return self.branch.omega / (2 * math.pi)

    @property
    def folds_hz(self) -> np.ndarray:
        """Frequencies of the main branch's folds [Hz]: the jumps of a stepped sine."""
        return self.branch.folds / (2 * math.pi)

    @property
    def branch_points_hz(self) -> np.ndarray:
        """Frequencies of the main branch's branch points [Hz]."""
        return self.branch.branch_points / (2 * math.pi)

    @property
    def branches(self) -> tuple:
        """The main branch, then its secondary branches."""
        return self.branch.branches

    def response(self, row: str, branch: int = 0) -> np.ndarray:
        """Half the peak-to-peak of one of :data:`RESPONSE_ROWS` along a branch (0: the
        main one, k: its k-th secondary branch)."""
        return self.branches[branch].amplitude[:, RESPONSE_ROWS.index(row)]

    def largest_stroke_m(self, branch: int = 0) -> np.ndarray:
        """The largest mount's stroke amplitude along a branch [m]."""
        return np.max([self.response(f"stroke_{m}", branch) for m in MOUNT_NAMES], axis=0)

    def _branch_dict(self, k: int) -> dict:
        b = self.branches[k]
        return {
            "frequencies_hz": (b.omega / (2 * math.pi)).tolist(),
            "stable": b.stable.tolist(),
            "max_multiplier": np.abs(b.multipliers[:, 0]).tolist(),
            "folds_hz": (b.folds / (2 * math.pi)).tolist(),
            "branch_points_hz": (b.branch_points / (2 * math.pi)).tolist(),
            "end": b.end,
            "seat_acceleration_amplitude_m_s2": {
                a: self.response(f"seat_acceleration_{a}", k).tolist() for a in AXES
            },
            "largest_stroke_amplitude_m": self.largest_stroke_m(k).tolist(),
        }

    def to_dict(self) -> dict:
        """JSON-ready summary: the main branch's points at the top level, the secondary
        branches under ``"secondary"``."""
        return {
            "cab": self.cab,
            "pattern": self.pattern,
            "axis": self.axis,
            "amplitude_m": self.amplitude_m,
            "damping_n_s_m": self.damping.tolist(),
            **self._branch_dict(0),
            "secondary": [self._branch_dict(k) for k in range(1, len(self.branches))],
            "marks_hz": dict(self.marks_hz),
        }

    def plot(self, sweep=None):
        """Seat acceleration amplitude (three axes) and the largest stroke amplitude against
        frequency, every branch: stable parts solid, unstable dashed, folds (grey lines) and
        branch points (circles) marked, mode frequencies dotted. Secondary branches are
        drawn thinner, the stroke of each in its own colour. ``sweep``, a
        :func:`stepped_sine_response` of the same case, adds its up and down sweeps'
        largest stroke (triangles)."""
        from cabctl.core.plotting import new_figure
        from cabctl.floquet.continuation import plot_branch

        fig = new_figure(9.0, 7.0)
        top, bottom = fig.subplots(2, 1, sharex=True)
        colours = {a: f"C{i}" for i, a in enumerate(AXES)}
        for k, b in enumerate(self.branches):
            f = b.omega / (2 * math.pi)
            lw = 1.8 if k == 0 else 0.9
            for a in AXES:
                plot_branch(
                    top,
                    f,
                    self.response(f"seat_acceleration_{a}", k),
                    b.stable,
                    label=a if k == 0 else None,
                    color=colours[a],
                    lw=lw,
                )
            stroke = 1e3 * self.largest_stroke_m(k)
            colour = "k" if k == 0 else f"C{k + 2}"
            plot_branch(
                bottom,
                f,
                stroke,
                b.stable,
                label=f"branch {k + 1}" if k else "main branch",
                color=colour,
                lw=lw,
            )
            for w in b.branch_points / (2 * math.pi):
                i = int(np.argmin(np.abs(f - w)))
                bottom.plot(w, stroke[i], "o", mfc="none", mec="k", ms=7)
        for ax in (top, bottom):
            for w in np.concatenate([b.folds for b in self.branches]) / (2 * math.pi):
                ax.axvline(w, color="k", lw=0.8, alpha=0.4)
            ax.grid(True, alpha=0.3)
        low = min(b.omega.min() for b in self.branches) / (2 * math.pi)
        high = max(b.omega.max() for b in self.branches) / (2 * math.pi)
        draw_marks(top, self.marks_hz, low, high, label_at=top.get_ylim()[1])
        draw_marks(bottom, self.marks_hz, low, high)
        top.set_ylabel("seat acceleration amplitude [m/s²]")
        top.legend(title="seat axis (dashed: unstable)")
        bottom.set_ylabel("largest stroke amplitude [mm]")
        bottom.set_xlabel("excitation frequency [Hz]")
        if sweep is not None:
            for name, w, amp, marker in (
                ("stepped up", sweep.omega_up, sweep.amplitude_up, "^"),
                ("stepped down", sweep.omega_down, sweep.amplitude_down, "v"),
            ):
                strokes = [RESPONSE_ROWS.index(f"stroke_{m}") for m in MOUNT_NAMES]
                bottom.plot(
                    w / (2 * math.pi),
                    1e3 * amp[:, strokes].max(axis=1),
                    marker,
                    ms=4,
                    mfc="none",
                    color="0.35",
                    label=f"{name} (simulated)",
                )
        if len(self.branches) > 1 or sweep is not None:
            bottom.legend(title="o: branch point", fontsize="small")
        k = ", ".join(f"{v / 1e3:g}" for v in np.unique(self.damping))
        top.set_title(
            f"Frequency response, {self.cab} cab, frame {self.pattern} "
            f"{1e3 * self.amplitude_m:g} mm, k_z = {k} kN s/m (grey lines: folds)"
        )
        return fig


def _check_sine_case(pattern, axis, amplitude_m) -> tuple[str, str, float]:
    """The frame pattern, its direction and a positive amplitude [m], checked."""
    from cabctl.core.signals import MOUNT_PATTERNS
    from cabctl.core.validation import check_choice, check_number

    return (
        check_choice("pattern", pattern, MOUNT_PATTERNS),
        check_choice("axis", axis, AXES),
        check_number("amplitude_m", amplitude_m, "m", positive=True),
    )


def frequency_response(
    params: CabParams,
    pattern: str,
    amplitude_m: float,
    f_span_hz,
    damping=None,
    *,
    axis: str = "z",
    ds: float = 0.02,
    bump_stops: bool = True,
    switch: bool = True,
) -> FrequencyResponse:
    """The cab's branch of periodic responses over ``f_span_hz = (f_start, f_end)`` [Hz]
    under a sine of ``amplitude_m`` [m] with the frame ``pattern``, by pseudo-arclength
    continuation from the response the cab settles to at ``f_start``
    (:func:`cabctl.floquet.continuation.trace_branch`). The period map takes the same
    number of steps all along (the lowest frequency's, at most :data:`CONTINUATION_STEP_S`
    each).
    """
    from cabctl.floquet.continuation import check_span, trace_branch

    pattern, axis, amplitude = _check_sine_case(pattern, axis, amplitude_m)
    f0, f1 = check_span("f_span_hz", f_span_hz, "Hz")
    k = resolve_damping(params, damping)
    sine = Sine(amplitude_m=amplitude, frequency_hz=f0, pattern=pattern, axis=axis)
    # the same steps all along, so the map is smooth in w: the lowest frequency's, each at
    # most CONTINUATION_STEP_S long
    low = min(f0, f1)
    steps = CHUNK_STEPS * max(4, math.ceil(1.0 / low / CONTINUATION_STEP_S / CHUNK_STEPS))
    P = _CabBranchMap(params, sine, k, steps, bool(bump_stops))
    start = settled_state(params, sine, k, 10, bump_stops)
    branch = trace_branch(
        P, 12, 2 * math.pi * f0, 2 * math.pi * f1, start, ds=ds, tol=1e-9, switch=switch
    )
    marks = mode_marks(params, k)
    return FrequencyResponse(
        branch=branch,
        pattern=pattern,
        axis=axis,
        amplitude_m=amplitude,
        damping=k,
        marks_hz=marks,
        cab=params.name,
    )


def stepped_sine_response(
    params: CabParams,
    pattern: str,
    amplitude_m: float,
    frequencies_hz,
    damping=None,
    *,
    axis: str = "z",
    settle_periods: int = 40,
    bump_stops: bool = True,
):
    """The rig's view of a frequency response, by simulation (:func:`cabctl.simulate`, its
    own 1 ms steps): a steady sine of ``amplitude_m`` [m] with the frame ``pattern`` stepped
    up through ``frequencies_hz`` (increasing) [Hz] from rest and back down, each step
    ``settle_periods`` periods long and starting from the previous step's end state, so
    the jumps at the folds and their hysteresis show as a test bench records them.

    Returns
    -------
    cabctl.floquet.SteppedSine
        ``omega_*`` [rad/s]; ``amplitude_*`` half the peak-to-peak over each step's last
        period of each of :data:`RESPONSE_ROWS` (columns).
    """
    import dataclasses

    from cabctl.core.validation import check_number
    from cabctl.floquet.continuation import SteppedSine
    from cabctl.sim.simulation import simulate
    from controllers import Passive

    pattern, axis, amplitude = _check_sine_case(pattern, axis, amplitude_m)
    f = np.asarray(frequencies_hz, dtype=float).ravel()
    if f.size < 2 or not np.all(np.isfinite(f)) or np.any(np.diff(f) <= 0) or f[0] <= 0:
        raise ParameterError(
            f"frequencies_hz = {frequencies_hz!r}: expected at least 2 increasing positive "
            "values [Hz]"
        )
    periods = check_number("settle_periods", settle_periods, "-", positive=True)
    law = Passive(k_z=tuple(float(v) for v in resolve_damping(params, damping)))
    sine = Sine(amplitude_m=amplitude, frequency_hz=float(f[0]), pattern=pattern, axis=axis)

    def sweep(order, x):
        amps = []
        for fk in order:
            step = dataclasses.replace(sine, frequency_hz=float(fk), ramp_s=0.0)
            run = simulate(params, step, law, t_end=int(periods) / fk, x0=x, bump_stops=bump_stops)
            last = np.asarray(run.t) >= run.t[-1] - 1.0 / fk
            rows = [np.asarray(run.x)[last, i] for i in range(len(STATES))]
            rows += [np.asarray(run.outputs[r])[last] for r in RESPONSE_ROWS[len(STATES) :]]
            amps.append([0.5 * np.ptp(r) for r in rows])
            x = np.array(run.x[-1])
        return np.array(amps), x

    up, x = sweep(f, None)
    down, _ = sweep(f[::-1], x)
    w = 2 * math.pi * f
    return SteppedSine(w, up, w[::-1].copy(), down)
