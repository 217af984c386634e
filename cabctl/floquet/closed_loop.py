"""The cab's period map in closed loop under a control law, and its two stability methods.

The closed loop is the simulation's own discrete system: one control step of
:class:`cabctl.sim.engine.Engine` (``Engine.step``: the law at the step's start, then the RK4
sub-steps with the damper actuator advancing each sub-step) is the building block, and a
forcing period is ``n`` of those steps with the frame motion of a steady sine sampled at
the steps' stage times, as a simulation samples it. Its state is the engine's augmented
state without its clock: the cab (12), the applied damping ``k_z`` (4, the actuator's lag
state) and the law's own state; the clock is carried along (a law may read it) but is not
a state of the map.

Periodic sampling
-----------------
A sampled controller makes the closed loop periodic only where the forcing period is a
whole number of control periods. The analysis therefore runs the sine at
``f_n = 1 / (n T_c)``, ``n = round(1 / (f T_c))``, the nearest such frequency to the one
asked for (:func:`periodic_frequency`): within ``f T_c / 2`` of it, relative (0.33 % at
1.3 Hz with the default 5 ms). The control period and the RK4 step stay those of the run
settings, so every frequency runs on one compiled library per law structure, and a
simulation at ``f_n`` integrates exactly the same discrete system.

Methods
-------
``"ad"`` (:func:`shoot_orbit`), for laws whose step is continuous (``law.switching`` false,
nested laws included: :func:`is_switching`): Newton's method on the period map
(:func:`cabctl.floquet.orbits.shoot`) with its monodromy by forward-mode automatic
differentiation of the engine's step, :data:`DIRECTIONS` directions per compiled call,
chained over the period's steps; the Floquet multipliers are its eigenvalues.

``"lyapunov"`` (:func:`lyapunov_exponent`), for switching laws: a decision that jumps
(``if_else`` between damping levels) has a derivative, with the decision frozen, that is
wrong wherever a disturbance moves a sample across its switching surface. The largest
Lyapunov exponent of the settled response is measured instead from a pair of runs, the
second moved by :data:`PERTURBATION` (in the cab state's 2-norm [m, rad, m/s, rad/s]) and
renormalised to that distance every period; the exponent is the mean log growth per
period after :data:`TRANSIENT_PERIODS` (the disturbance turning into the fastest-growing
direction) over :data:`LYAPUNOV_PERIODS`, divided by the period; how far that mean has
converged is the later half's mean against it. It needs no periodic orbit (a chattering response
need not have one of the forcing period).
"""

from __future__ import annotations

import functools
import math
import threading
from dataclasses import dataclass, replace

import casadi as ca
import numpy as np

from cabctl.cab.params import CabParams
from cabctl.core.errors import NoVerdictError, ParameterError
from cabctl.core.signals import MOUNT_NAMES, STATES
from cabctl.excitation import Sine
from cabctl.floquet.cab_period_map import settle, settling_periods
from cabctl.floquet.orbits import MAX_ITERATIONS, PeriodicOrbit, shoot
from cabctl.floquet.verdict import DIVERGED, NoVerdict
from cabctl.sim.codegen import compiled
from cabctl.sim.engine import as_law, get_engine
from cabctl.sim.settings import RunSettings
from controllers.protocol import ControlLaw, describe, state_layout

__all__ = [
    "AD",
    "DIRECTIONS",
    "LYAPUNOV",
    "LYAPUNOV_PERIODS",
    "METHODS",
    "PERTURBATION",
    "TRANSIENT_PERIODS",
    "ClosedLoopMap",
    "LyapunovEstimate",
    "closed_loop_map",
    "is_switching",
    "lyapunov_exponent",
    "lyapunov_multiplier",
    "periodic_frequency",
    "resolve_method",
    "settled",
    "shoot_orbit",
]

#: The methods: Newton's method and Floquet multipliers by automatic differentiation, or
#: the largest Lyapunov exponent from a perturbed pair of runs.
AD, LYAPUNOV = "ad", "lyapunov"
METHODS = ("auto", AD, LYAPUNOV)

#: Forward-mode directions per compiled call of the step's derivative [-]: four directions
#: compile in 65 s and run in 0.55 ms a call, one in 53 s and 0.41 ms (measured, skyhook
#: on the default cab): four at a time is the cheaper monodromy for the compile.
DIRECTIONS = 4

#: Distance of the perturbed run of the Lyapunov method from the reference, in the cab
#: state's 2-norm [m, rad, m/s, rad/s], restored every period.
PERTURBATION = 1e-5
#: Periods of the pair whose growths are averaged [-], and the first of them left out
#: while the disturbance turns into the fastest-growing direction [-].
LYAPUNOV_PERIODS = 60
TRANSIENT_PERIODS = 10

#: The applied damping's unit inside the map [N s/m]: kN s/m, so its entries weigh like the
#: cab's in Newton's residual (the multipliers do not depend on it).
DAMPING_SCALE = 1e3


def is_switching(law: ControlLaw) -> bool:
    """Whether ``law`` or any law nested in it (a supervisor's base) switches
    (``ControlLaw.switching``)."""
    if bool(getattr(law, "switching", True)):
        return True
    return any(is_switching(nested) for nested in law.nested_laws().values())


def resolve_method(law: ControlLaw, method: str) -> str:
    """``"ad"`` or ``"lyapunov"``: ``method`` itself, or for ``"auto"`` the one that holds
    for ``law`` (:func:`is_switching`: Lyapunov for a switching law)."""
    if method not in METHODS:
        raise ParameterError(f"method = {method!r}: expected one of {', '.join(METHODS)}")
    if method == "auto":
        return LYAPUNOV if is_switching(law) else AD
    return method


def periodic_frequency(frequency_hz: float, control_period_s: float) -> tuple[float, int]:
    """``(f_n [Hz], n)``: the frequency nearest ``frequency_hz`` [Hz] whose period is a
    whole number ``n >= 1`` of control periods ``control_period_s`` [s] (module
    docstring)."""
    n = max(1, round(1.0 / (frequency_hz * control_period_s)))
    return 1.0 / (n * control_period_s), int(n)


class ClosedLoopMap:
    """The closed-loop period map of one cab, law structure and run settings, on the
    engine's step (module docstring).

    Attributes
    ----------
    engine : cabctl.sim.engine.Engine
        The simulation's engine whose step the map chains.
    state_names : tuple of str
        The map's state: the cab's states, ``k_z_<mount>`` [N s/m] and the law's state
        (``<name>`` or ``<name>_<i>``).
    """

    def __init__(self, params: CabParams, law: ControlLaw, settings: RunSettings):
        self.params, self.settings = params, settings
        self.engine = get_engine(params, law, settings)
        e = self.engine
        self.n = e.n_states
        self.reduced = np.array([i for i in range(self.n) if i != 16])  # the clock left out
        self.scale = np.ones(self.reduced.size)
        self.scale[12:16] = DAMPING_SCALE
        law_names = []
        for name, shape in state_layout(e.law).entries:
            size = math.prod(shape)  # the entries' shapes, e.g. (14,)
            law_names += [name] if size == 1 else [f"{name}_{i}" for i in range(size)]
        self.state_names = (*STATES, *(f"k_z_{m}" for m in MOUNT_NAMES), *law_names)
        self.width = 2 * e.substeps + 1
        self._lock = threading.Lock()
        self._state_step = None
        self._tangent_step = None

    # ------------------------------------------------------------------ compiled steps
    def _symbols(self):
        s = ca.SX.sym("s", self.n)
        frames = ca.SX.sym("frames", 24, self.width)
        law_params = ca.SX.sym("law_params", self.engine.layout.size)
        return s, frames, law_params, self.engine.step(s, frames, law_params)[0]

    def _build(self, f: ca.Function) -> ca.Function:
        return compiled(f) if self.settings.compiled else f

    @property
    def state_step(self) -> ca.Function:
        """One control step, the augmented state alone: ``(s, frames, law_params) ->
        s_next`` (the engine's step without its record), compiled."""
        with self._lock:
            if self._state_step is None:
                s, frames, law_params, s_next = self._symbols()
                f = ca.Function(
                    "closed_loop_state", [s, frames, law_params], [s_next], {"cse": True}
                )
                self._state_step = self._build(f)
            return self._state_step

    @property
    def tangent_step(self) -> ca.Function:
        """One control step and its derivative along :data:`DIRECTIONS` directions:
        ``(s, d, frames, law_params) -> (s_next, d_next)``, forward mode, compiled."""
        with self._lock:
            if self._tangent_step is None:
                s, frames, law_params, s_next = self._symbols()
                d = ca.SX.sym("d", self.n, DIRECTIONS)
                f = ca.Function(
                    "closed_loop_tangent",
                    [s, d, frames, law_params],
                    [s_next, ca.jtimes(s_next, s, d)],
                    {"cse": True},
                )
                self._tangent_step = self._build(f)
            return self._tangent_step

    def build(self, tangent: bool = True) -> None:
        """Build (or load from the cache) the compiled state step and, with ``tangent``,
        its derivative: before worker processes start, so they load them."""
        _ = self.state_step
        if tangent:
            _ = self.tangent_step

    # ---------------------------------------------------------------------- a period
    def frames(self, sine: Sine, steps: int) -> np.ndarray:
        """The frame inputs of ``steps`` control steps from ``t = 0`` at their stage times
        (the engine's half-step grid), ramp left out: ``(24, steps (2 m + 1))``."""
        m, dt = self.engine.substeps, self.engine.dt
        half = (2 * m * np.arange(steps))[:, None] + np.arange(self.width)[None, :]
        times = half.ravel() * (dt / 2)
        steady = replace(sine, ramp_s=0.0)
        return np.ascontiguousarray(steady.inputs(times, self.params).T)

    @functools.lru_cache(maxsize=32)  # noqa: B019 (one map per structure, kept for the process)
    def state_period(self, steps: int) -> ca.Function:
        """``steps`` state steps as one function ``(s0, frames, law_params) -> s``."""
        s0 = ca.MX.sym("s0", self.n)
        frames = ca.MX.sym("frames", 24, self.width * steps)
        law_params = ca.MX.sym("law_params", self.engine.layout.size)
        step, s = self.state_step, s0
        for j in range(steps):
            s = step(s, frames[:, j * self.width : (j + 1) * self.width], law_params)
        return ca.Function("closed_loop_period", [s0, frames, law_params], [s])

    @functools.lru_cache(maxsize=32)  # noqa: B019 (as state_period)
    def tangent_period(self, steps: int) -> ca.Function:
        """``steps`` steps with the derivative of the end state along every column of
        ``d0`` (``n`` rows, a multiple of :data:`DIRECTIONS` columns): ``(s0, d0, frames,
        law_params) -> (s, d)``."""
        cols = self.reduced.size + (-self.reduced.size) % DIRECTIONS
        s0, d0 = ca.MX.sym("s0", self.n), ca.MX.sym("d0", self.n, cols)
        frames = ca.MX.sym("frames", 24, self.width * steps)
        law_params = ca.MX.sym("law_params", self.engine.layout.size)
        step, s, d = self.tangent_step, s0, d0
        for j in range(steps):
            f_j = frames[:, j * self.width : (j + 1) * self.width]
            blocks, s_next = [], None
            for b in range(0, cols, DIRECTIONS):
                s_next, d_b = step(s, d[:, b : b + DIRECTIONS], f_j, law_params)
                blocks.append(d_b)
            s, d = s_next, ca.horzcat(*blocks)
        return ca.Function("closed_loop_tangent_period", [s0, d0, frames, law_params], [s, d])

    # ------------------------------------------------------------- reduced coordinates
    def full(self, z, time: float) -> np.ndarray:
        """The augmented state of the scaled reduced state ``z`` at clock ``time`` [s]."""
        s = np.empty(self.n)
        s[self.reduced] = np.asarray(z, dtype=float) * self.scale
        s[16] = time
        return s

    def reduce(self, s) -> np.ndarray:
        """The scaled reduced state of the augmented state ``s``."""
        return np.asarray(s, dtype=float).ravel()[self.reduced] / self.scale

    def initial_state(self, law: ControlLaw) -> np.ndarray:
        """The augmented state at rest at t = 0 (the law's initial damping and state)."""
        return self.engine.initial_state(np.zeros(12), law)


_MAPS: dict[tuple, ClosedLoopMap] = {}
_MAPS_LOCK = threading.Lock()


def closed_loop_map(params: CabParams, law, settings: RunSettings | None = None) -> ClosedLoopMap:
    """The :class:`ClosedLoopMap` of ``params`` and ``law``'s structure under ``settings``
    (default :class:`~cabctl.sim.settings.RunSettings`), built once per process."""
    law = as_law(law).for_analysis()
    settings = RunSettings.resolve(settings)
    key = (params, law.structure_key(), settings)
    with _MAPS_LOCK:
        built = _MAPS.get(key)
    if built is None:
        built = ClosedLoopMap(params, law, settings)
        with _MAPS_LOCK:
            if len(_MAPS) >= 16:
                _MAPS.pop(next(iter(_MAPS)))
            built = _MAPS.setdefault(key, built)
    return built


class _Periodic:
    """One law on one map at one sine of ``steps`` control steps: the period's frames,
    the law's parameter vector and a clock that each :meth:`advance` moves on by a
    period (:func:`cabctl.floquet.cab_period_map.settle` steps it)."""

    def __init__(self, cl: ClosedLoopMap, law: ControlLaw, sine: Sine, steps: int):
        self.cl, self.law, self.steps = cl, law, steps
        self.period = steps * cl.engine.control_period
        self.frames = cl.frames(sine, steps)
        self.law_params = cl.engine.parameter_vector(law)
        self.time = 0.0

    def advance_full(self, s) -> np.ndarray:
        """The augmented state a period after ``s`` (its clock moved on too)."""
        out = self.cl.state_period(self.steps)(s, self.frames, self.law_params)
        return np.asarray(out, dtype=float).ravel()

    def advance(self, z, period_s=None, forcing=None) -> np.ndarray:
        """The scaled reduced state a period after ``z`` at the clock, which moves on."""
        s = self.advance_full(self.cl.full(z, self.time))
        self.time += self.period
        return self.cl.reduce(s)

    def evaluate(self, z, period_s=None, parameters=None):
        """``(z(T), M)`` from ``z`` at the clock (which stays): the map and its monodromy
        in scaled reduced coordinates."""
        cl = self.cl
        cols = cl.reduced.size + (-cl.reduced.size) % DIRECTIONS
        d0 = np.zeros((cl.n, cols))
        d0[cl.reduced, np.arange(cl.reduced.size)] = cl.scale
        period = cl.tangent_period(self.steps)
        s, d = period(cl.full(z, self.time), d0, self.frames, self.law_params)
        s, d = np.asarray(s, dtype=float).ravel(), np.asarray(d, dtype=float)
        M = d[cl.reduced, : cl.reduced.size] / cl.scale[:, None]
        return cl.reduce(s), M


def settled(
    cl, law, sine, steps, settle_periods=None, start=None
) -> tuple[_Periodic, np.ndarray, int]:
    """The response settled from rest: ``(periodic, z, periods)``, ``z`` the scaled reduced
    state after ``periods`` (as :func:`cabctl.floquet.cab_period_map.settle` settles the
    open loop: the slowest linear mode's decay at the law's softest damping, ending sooner
    once the measured transient has decayed; ``settle_periods``: exactly that many).
    ``start``: the scaled reduced state to settle from instead of rest (a stepped sine's
    previous frequency's response)."""
    periodic = _Periodic(cl, law, sine, steps)
    z0 = cl.reduce(cl.initial_state(law)) if start is None else np.asarray(start, dtype=float)
    if settle_periods is not None and int(settle_periods) == 0:
        return periodic, z0, 0
    if settle_periods is None:
        k = law.initial_damping(cl.params) if not law.semi_active else cl.params.damping_min
        budget, early = settling_periods(cl.params, k, periodic.period), True
    else:
        budget, early = int(settle_periods), False
    result = settle(periodic, periodic.period, None, budget, early=early, x0=z0)
    if result.diverged:
        _diverged(sine, result.periods + 1, law)
    return periodic, result.state, result.periods


def _diverged(sine: Sine, period: int, law):
    f, a = sine.frequency_hz, sine.amplitude_m
    reason = (
        f"diverged: at {f:g} Hz, {1e3 * a:g} mm under {describe(law)} the closed-loop "
        f"response went non-finite in period {period} (the model left its domain): no "
        "response to analyse"
    )
    raise NoVerdictError(reason, NoVerdict(DIVERGED, reason))


def shoot_orbit(periodic: _Periodic, z0, max_iterations: int = MAX_ITERATIONS) -> PeriodicOrbit:
    """The closed loop's periodic orbit from the scaled reduced state ``z0`` by Newton's
    method with the monodromy by automatic differentiation, returned in the map's own
    units (:attr:`ClosedLoopMap.state_names`)."""
    steps = periodic.steps * periodic.cl.engine.substeps
    orbit = shoot(periodic.evaluate, periodic.period, z0, (), steps, max_iterations=max_iterations)
    scale = periodic.cl.scale
    x0 = orbit.x0 * scale
    M = orbit.monodromy * scale[:, None] / scale[None, :]
    for a in (x0, M):
        a.setflags(write=False)
    return replace(orbit, x0=x0, monodromy=M)


@dataclass(frozen=True, eq=False)
class LyapunovEstimate:
    """The largest Lyapunov exponent of a closed-loop response (:func:`lyapunov_exponent`).

    Attributes
    ----------
    exponent_per_s : float
        The mean growth rate of the disturbance [1/s].
    convergence_per_s : float
        How far the mean has converged: the mean over the later half of the periods used
        against the mean over all of them [1/s].
    growths : ndarray
        ``ln(|d_k| / PERTURBATION)`` of each period, the transient's included [-].
    direction : ndarray
        The disturbance at the end, in the map's units, unit cab-state norm.
    kind : str
        How the disturbance repeats: ``"period doubling"`` (it flips sign each period),
        ``"fold"`` (it keeps it) or ``"complex pair"`` (neither, consistently).
    state : ndarray
        The reference run's augmented state at the end.
    """

    exponent_per_s: float
    convergence_per_s: float
    growths: np.ndarray
    direction: np.ndarray
    kind: str
    state: np.ndarray


def lyapunov_exponent(
    periodic: _Periodic,
    z0,
    *,
    perturbation: float = PERTURBATION,
    periods: int = LYAPUNOV_PERIODS,
    transient: int = TRANSIENT_PERIODS,
    seed: int = 0,
) -> LyapunovEstimate:
    """The largest Lyapunov exponent of the response through the scaled reduced state
    ``z0`` (module docstring): a run from it and one moved by ``perturbation`` along a
    fixed pseudo-random direction of the cab state, renormalised to that distance after
    each of ``periods`` periods."""
    cl = periodic.cl
    a = cl.full(z0, periodic.time)
    v = np.random.default_rng(seed).standard_normal(12)
    d = np.zeros(cl.n)
    d[:12] = perturbation * v / np.linalg.norm(v)
    b = a + d
    growths, dots, last = [], [], None
    for k in range(int(periods)):
        a, b = periodic.advance_full(a), periodic.advance_full(b)
        if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
            raise NoVerdictError(
                f"diverged: the closed-loop response went non-finite in period {k + 1} of "
                "the Lyapunov pair",
                NoVerdict(DIVERGED, "diverged: the Lyapunov pair went non-finite"),
            )
        d = b - a
        d[16] = 0.0
        size = float(np.linalg.norm(d[:12]))
        growths.append(math.log(size / perturbation) if size > 0 else -math.inf)
        unit = d / size if size > 0 else d
        if last is not None and k >= transient:
            dots.append(float(unit[:12] @ last[:12]))
        last = unit
        b = a + perturbation * unit
    periodic.time = float(a[16])
    g = np.array(growths)
    used = g[int(transient) :]
    T = periodic.period
    exponent = float(np.mean(used) / T)
    # how far the mean has converged: the later half's mean against the whole's (the
    # periods' growths oscillate where the critical multipliers are a complex pair, so
    # their scatter overstates the error of the mean by far)
    error = float(abs(np.mean(used[used.size // 2 :]) / T - exponent))
    dots = np.array(dots)
    if dots.size and np.all(dots < -0.5):
        kind = "period doubling"
    elif dots.size and np.all(dots > 0.5):
        kind = "fold"
    else:
        kind = "complex pair"
    return LyapunovEstimate(exponent, error, g, last, kind, a)


def lyapunov_multiplier(estimate: LyapunovEstimate, period_s: float) -> complex:
    """The multiplier the exponent stands for, ``exp(lambda T)``, negative for a period
    doubling (the kind of :func:`cabctl.floquet.orbits.multiplier_kind`)."""
    mu = math.exp(estimate.exponent_per_s * period_s)
    return complex(-mu if estimate.kind == "period doubling" else mu)
