"""The cab's frequency response in closed loop under a control law: a stepped sine on the
closed-loop period map, each point with its closed-loop verdict.

A control law sampled every ``T_c`` makes the closed loop periodic only at the frequencies
``f_n = 1 / (n T_c)`` (:func:`cabctl.floquet.closed_loop.periodic_frequency`), and its
control period and RK4 step are compiled in, so the forcing frequency is not a smooth
parameter of the map: pseudo-arclength continuation through folds, as the open loop's
:func:`cabctl.floquet.frequency_response` does, is not available (it would compile one map
per frequency). What a test rig does is: a **stepped sine**. The frequencies are stepped up
through the span from rest and back down, each step starting from the response of the
step before (the full state of the map: the cab, the applied ``k_z``, the law's state), so
a jump at a fold and its hysteresis show as on the rig. At each step:

1. **Continued** (laws whose step is continuous, method ``"ad"``): Newton's method from the
   previous steps' orbit (the secant of the last two predicting it), the monodromy by
   automatic differentiation (:func:`cabctl.floquet.closed_loop.shoot_orbit`). A *stable*
   orbit found there is where a slowly stepped rig stays (natural-parameter continuation in
   ``n``), and needs no settling. With ``method="auto"`` it is checked by the Lyapunov pair
   as :func:`cabctl.floquet.stability` checks an orbit.
2. Otherwise (a switching law, no converged neighbour, Newton's method failing, or the
   continued orbit unstable: the rig would leave it) **settled**: the map is stepped from the
   previous step's response for as many periods as the slowest linear mode needs to decay
   by 1e-3 (ending sooner once the measured transient has,
   :func:`cabctl.floquet.closed_loop.settled`), and the verdict is the closed loop's from
   there (:func:`cabctl.floquet.cab_stability.closed_loop_stability` with the settled state as
   its start: Newton's method and AD multipliers, or the Lyapunov pair).

The amplitude of each point is half the peak-to-peak over one period of the simulation's
own compiled chunks (:meth:`cabctl.sim.engine.Engine.run`) from the orbit's state (a
verdict by AD) or the settled state (by the Lyapunov pair): the rows of
:data:`cabctl.floquet.cab_period_map.RESPONSE_ROWS`. Each point says how it was found
(:class:`ClosedLoopPoints`).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from cabctl.cab.params import CabParams
from cabctl.core.errors import NoVerdictError, ParameterError, SimulationError
from cabctl.core.progress import progress_for
from cabctl.core.signals import STATES
from cabctl.core.validation import check_count
from cabctl.core.work import WorkPlan
from cabctl.excitation import Sine
from cabctl.floquet.cab_period_map import RESPONSE_ROWS
from cabctl.floquet.cab_stability import (
    CONTINUATION_ITERATIONS,
    ClosedLoopStability,
    closed_loop_stability,
)
from cabctl.floquet.closed_loop import (
    AD,
    _Periodic,
    closed_loop_map,
    periodic_frequency,
    resolve_method,
    settled,
    shoot_orbit,
)
from cabctl.floquet.continuation import Branch, BranchFailure
from cabctl.sim.engine import as_law
from cabctl.sim.settings import RunSettings

__all__ = [
    "CLOSED_LOOP_POINTS_PER_HZ",
    "CLOSED_LOOP_RESPONSE_SECONDS_PER_POINT",
    "CONTINUED",
    "MAX_CLOSED_LOOP_POINTS",
    "SETTLED",
    "ClosedLoopPoints",
    "closed_loop_plan",
    "closed_loop_sweeps",
    "period_amplitudes",
    "stepped_frequencies",
]

#: How a point was found: from the neighbour's orbit, or settled from the previous response.
CONTINUED, SETTLED = "continued", "settled"

#: Stepped frequencies per hertz of the span by default [1/Hz].
CLOSED_LOOP_POINTS_PER_HZ = 20.0
#: The most stepped frequencies one way [-].
MAX_CLOSED_LOOP_POINTS = 400
#: Wall-clock time of a point, per method [s], for sizing the work before it starts:
#: settling from the previous response (up to a few dozen periods at about 18 ms each),
#: the verdict (the Lyapunov pair, 2 x 60 periods, about 2.2 s; Newton's method from the
#: neighbour, a few 0.1 s iterations, plus the pair's check under "auto") and the recorded
#: period. Measured on the default cab on a loaded two-core machine, heave 0.6-2 Hz: the
#: continuous skyhook 2.3 s a point, the cab's passive dampers 8.4 s (a more loaded run),
#: the on-off skyhook 3.7 s. The first use of a law structure compiles its libraries too
#: (as a closed-loop chart's).
CLOSED_LOOP_RESPONSE_SECONDS_PER_POINT = {"ad": 4.0, "lyapunov": 3.7}


@dataclass(frozen=True, eq=False)
class ClosedLoopPoints:
    """How each point of one closed-loop sweep was found (aligned with its branch's points).

    Attributes
    ----------
    direction : str
        ``"up"`` or ``"down"``.
    requested_frequencies_hz : ndarray (n,)
        The stepped frequencies asked for [Hz]; the branch's ``omega`` is each one as
        analysed, the nearest whose period is :attr:`control_steps` control periods.
    control_steps : ndarray of int (n,)
        Control steps per forcing period [-].
    found : ndarray of str (n,)
        :data:`CONTINUED` (Newton's method from the neighbour's orbit) or :data:`SETTLED`
        (settled from the previous step's response).
    method : ndarray of str (n,)
        The verdict's method, ``"ad"`` or ``"lyapunov"`` (``""``: no verdict).
    growth_rate_per_s : ndarray (n,)
        ``ln|mu|_max / T`` or the Lyapunov exponent [1/s] (NaN: no verdict).
    found_by : ndarray of str (n,)
        The verdict's own account (:attr:`ClosedLoopStability.found_by`), or why there is
        none.
    settle_periods : ndarray of int (n,)
        Periods settled from the previous response before the verdict [-] (0: continued).
    """

    direction: str
    requested_frequencies_hz: np.ndarray
    control_steps: np.ndarray
    found: np.ndarray
    method: np.ndarray
    growth_rate_per_s: np.ndarray
    found_by: np.ndarray
    settle_periods: np.ndarray

    @property
    def has_verdict(self) -> np.ndarray:
        """Where the point has a closed-loop verdict (n,)."""
        return self.method != ""

    def to_dict(self) -> dict:
        """JSON-ready, one list per field (NaN as None)."""
        return {
            "direction": self.direction,
            "requested_frequencies_hz": self.requested_frequencies_hz.tolist(),
            "control_steps": self.control_steps.tolist(),
            "found": self.found.tolist(),
            "method": self.method.tolist(),
            "growth_rate_per_s": [
                float(v) if np.isfinite(v) else None for v in self.growth_rate_per_s
            ],
            "found_by": self.found_by.tolist(),
            "settle_periods": self.settle_periods.tolist(),
        }


def stepped_frequencies(
    f_span_hz: tuple[float, float], points: int | None, control_period_s: float
) -> np.ndarray:
    """The frequencies [Hz] stepped through ``f_span_hz = (low, high)`` [Hz], ``points``
    of them evenly spaced (None: :data:`CLOSED_LOOP_POINTS_PER_HZ` per hertz, at least
    3), increasing; those analysed at the same whole number of control periods of
    ``control_period_s`` [s] as an earlier one are left out (above about 3 Hz at 5 ms,
    neighbouring ``f_n`` lie more than 1.5 % apart)."""
    low, high = sorted(float(f) for f in f_span_hz)
    if points is None:
        points = max(3, math.ceil(CLOSED_LOOP_POINTS_PER_HZ * (high - low)) + 1)
    n = check_count("points", points, minimum=2)
    if n > MAX_CLOSED_LOOP_POINTS:
        raise ParameterError(f"points = {n} [-]: at most {MAX_CLOSED_LOOP_POINTS} a way")
    f = np.linspace(low, high, n)
    steps = [periodic_frequency(v, control_period_s)[1] for v in f]
    keep = [i for i in range(n) if steps[i] not in steps[:i]]
    return f[keep]


def closed_loop_plan(count: int, method: str) -> WorkPlan:
    """The :class:`~cabctl.core.work.WorkPlan` of ``count`` closed-loop points by ``method``
    (``"ad"`` or ``"lyapunov"``; :data:`CLOSED_LOOP_RESPONSE_SECONDS_PER_POINT`)."""
    return WorkPlan(
        "closed-loop frequency response",
        int(count),
        "points (stepped up and down)",
        count * CLOSED_LOOP_RESPONSE_SECONDS_PER_POINT[method],
        libraries=3 if method == AD else 2,
        basis="rate measured on a two-core machine "
        "(cabctl.floquet.closed_loop_response.CLOSED_LOOP_RESPONSE_SECONDS_PER_POINT)",
    )


def period_amplitudes(cl, law, sine: Sine, steps: int, z) -> np.ndarray:
    """Half the peak-to-peak of each of :data:`RESPONSE_ROWS` over one period of ``steps``
    control steps from the scaled reduced state ``z`` at phase zero, on the simulation's
    compiled chunks (state units; [m/s^2] and [m] for the seat accelerations and strokes)."""
    engine = cl.engine
    s0 = cl.full(z, 0.0)
    steady = dataclasses.replace(sine, ramp_s=0.0)
    record, _, _ = engine.run(s0, steady, engine.parameter_vector(law), int(steps))
    columns = [STATES.index(r) if r in STATES else None for r in RESPONSE_ROWS]
    outputs = engine.recorded_outputs
    columns = [
        c if c is not None else len(STATES) + outputs.index(r)
        for c, r in zip(columns, RESPONSE_ROWS, strict=True)
    ]
    rows = record[:, columns]
    return 0.5 * (rows.max(axis=0) - rows.min(axis=0))


class _Sweep:
    """One way of the stepped sine: its points as they are found."""

    def __init__(self, direction: str):
        self.direction = direction
        self.rows: list[dict] = []
        self.failures: list[BranchFailure] = []
        self.end = "span"

    def add(self, **row) -> None:
        self.rows.append(row)

    def branch(self, start: str, size: int) -> tuple[Branch, ClosedLoopPoints]:
        rows = self.rows

        def column(name, dtype=float, default=None):
            if not rows:
                return np.zeros(0, dtype=dtype) if default is None else default
            return np.array([r[name] for r in rows], dtype=dtype)

        branch = Branch(
            omega=2 * math.pi * column("frequency_hz"),
            amplitude=column("amplitude", default=np.zeros((0, len(RESPONSE_ROWS)))),
            stable=column("stable", bool),
            multipliers=column("multiplier", complex, np.zeros((0, 1), complex)).reshape(-1, 1),
            x0=column("state", default=np.zeros((0, size))),
            folds=np.zeros(0),
            branch_points=np.zeros(0),
            secondary=(),
            end=self.end,
            start=start,
            failures=tuple(self.failures),
        )
        points = ClosedLoopPoints(
            direction=self.direction,
            requested_frequencies_hz=column("requested_hz"),
            control_steps=column("steps", int),
            found=column("found", str),
            method=column("method", str),
            growth_rate_per_s=column("rate"),
            found_by=column("found_by", str),
            settle_periods=column("settle", int),
        )
        return branch, points


def closed_loop_sweeps(
    params: CabParams,
    sine: Sine,
    law,
    frequencies_hz,
    *,
    method: str = "auto",
    settings: RunSettings | None = None,
    progress=False,
    on_plan=None,
) -> tuple[tuple[Branch, ClosedLoopPoints], tuple[Branch, ClosedLoopPoints], str]:
    """The stepped sine of ``sine``'s pattern and amplitude under ``law`` up through
    ``frequencies_hz`` (increasing) [Hz] from rest and back down (module docstring):
    ``((up branch, its points), (down branch, its points), method)``.

    A point whose response diverges ends its sweep there (the branch's ``end`` and
    ``failures`` say where; a sweep down after it starts from rest); a point whose verdict
    fails (no orbit by ``method="ad"``) keeps its amplitude, without a verdict (NaN rate,
    ``found_by`` saying why).

    Parameters
    ----------
    params : CabParams
        The cab.
    sine : Sine
        The frame pattern, axis and amplitude [m] (its frequency and ramp are replaced).
    law : ControlLaw
        The control law.
    frequencies_hz : array_like
        The stepped frequencies, increasing [Hz] (:func:`stepped_frequencies`).
    method : str
        ``"auto"``, ``"ad"`` or ``"lyapunov"`` (:func:`cabctl.floquet.stability`).
    settings : RunSettings, optional
        Control period, RK4 step and end stops of the closed loop.
    progress : bool or callable
        Points done out of both sweeps' (:func:`cabctl.core.progress.progress_for`).
    on_plan : callable, optional
        Called with the :func:`closed_loop_plan` before any work; it may raise to refuse it.
    """
    law = as_law(law).for_analysis()
    how = resolve_method(law, method)
    settings = RunSettings.resolve(settings)
    f = np.asarray(frequencies_hz, dtype=float)
    if on_plan is not None:
        on_plan(closed_loop_plan(2 * f.size, how))
    cl = closed_loop_map(params, law, settings)
    cl.build(tangent=how == AD)
    size = len(cl.state_names)
    z = cl.reduce(cl.initial_state(law))
    history: list[tuple[float, np.ndarray]] = []  # (f [Hz], orbit z) of stable AD points
    out, restarted = [], False
    with progress_for(progress, 2 * f.size, label="closed-loop frequency response") as bar:
        for direction, order in (("up", f), ("down", f[::-1])):
            sweep = _Sweep(direction)
            for fk in order:
                try:
                    case = (params, sine, law, cl, how, method, settings)
                    z, history = _point(case, fk, z, history, sweep)
                except SimulationError as e:  # diverged: no response to step on from
                    sweep.failures.append(BranchFailure(2 * math.pi * fk, str(e)))
                    sweep.end = f"diverged at {fk:.5g} Hz: {e}"
                    z, history, restarted = cl.reduce(cl.initial_state(law)), [], True
                    bar.advance(1)
                    break
                bar.advance(1)
            if direction == "up":
                start = f"stepped up from rest at {f[0]:.5g} Hz"
            elif restarted:
                start = f"stepped down from rest at {f[-1]:.5g} Hz (the sweep up diverged)"
            else:
                start = f"stepped down from the up sweep's response at {f[-1]:.5g} Hz"
            out.append(sweep.branch(start, size))
        bar.finish()
    return out[0], out[1], how


def _point(case, fk, z, history, sweep):
    """One step of a sweep at ``fk`` [Hz] from the scaled reduced state ``z``: the point
    added to ``sweep``; returns ``(z, history)`` to step on from. ``case``: ``(params,
    sine, law, map, resolved method, method asked for, settings)``."""
    params, sine, law, cl, how, method, settings = case
    fn, steps = periodic_frequency(fk, cl.engine.control_period)
    analysed = dataclasses.replace(sine, frequency_hz=fn, ramp_s=0.0)
    verdict, found, periods, start = None, SETTLED, 0, z
    if how == AD and history:
        verdict = _continued(params, law, cl, method, settings, analysed, steps, fn, history)
        if verdict is not None:
            found = CONTINUED
    if verdict is None:
        _, start, periods = settled(cl, law, analysed, steps, None, start=z)
        try:
            verdict = closed_loop_stability(
                params, analysed, law, method=method, settings=settings, x_guess=start * cl.scale
            )
        except NoVerdictError as e:
            verdict = e
    state_z = start
    if isinstance(verdict, ClosedLoopStability) and verdict.orbit is not None:
        orbit = verdict.orbit.x0
        state_z = np.asarray(orbit, dtype=float) / cl.scale
    amplitude = period_amplitudes(cl, law, analysed, steps, state_z)
    if isinstance(verdict, ClosedLoopStability):
        if found == CONTINUED:
            account = verdict.found_by.replace(
                "from the guess", f"continued from the orbit at {history[-1][0]:.5g} Hz"
            )
        else:
            account = verdict.found_by.replace(
                "from the guess", f"settled {periods} periods from the previous response"
            )
        sweep.add(
            requested_hz=fk,
            frequency_hz=fn,
            steps=steps,
            amplitude=amplitude,
            stable=verdict.stable,
            multiplier=verdict.multipliers[0],
            state=state_z * cl.scale,
            found=found,
            method=verdict.method,
            rate=verdict.growth_rate_per_s,
            found_by=account,
            settle=periods,
        )
        if verdict.orbit is not None and verdict.stable:
            kept = [h for h in history[-1:] if h[0] != fn]  # a sweep turning: not twice
            history = [*kept, (fn, state_z)]
        else:
            history = []
        if verdict.lyapunov is not None:  # the pair's reference run went on settling
            end = cl.reduce(verdict.lyapunov.state)
            if np.all(np.isfinite(end)):
                state_z = end
        return state_z, history
    sweep.add(
        requested_hz=fk,
        frequency_hz=fn,
        steps=steps,
        amplitude=amplitude,
        stable=False,
        multiplier=complex(math.nan),
        state=state_z * cl.scale,
        found=found,
        method="",
        rate=math.nan,
        found_by=f"settled {periods} periods from the previous response; no verdict: {verdict}",
        settle=periods,
    )
    sweep.failures.append(BranchFailure(2 * math.pi * fn, f"no verdict at {fn:.5g} Hz: {verdict}"))
    return state_z, []


def _continued(params, law, cl, method, settings, analysed, steps, fn, history):
    """The stable closed-loop orbit at ``fn`` [Hz] by Newton's method from the neighbours'
    orbits ``history`` (the secant of the last two predicting it), checked as ``method``
    asks (``"auto"``: by the Lyapunov pair), or None (no convergence, an unstable orbit,
    or the check disagreeing)."""
    guess = history[-1][1]
    if len(history) == 2 and history[0][0] != history[1][0]:
        (f_a, z_a), (f_b, z_b) = history
        guess = z_b + (fn - f_b) / (f_b - f_a) * (z_b - z_a)
    periodic = _Periodic(cl, law, analysed, steps)
    try:
        orbit = shoot_orbit(periodic, guess, max_iterations=CONTINUATION_ITERATIONS)
    except NoVerdictError:
        return None
    if not orbit.stable:
        return None
    try:
        verdict = closed_loop_stability(
            params, analysed, law, method=method, settings=settings, x_guess=orbit.x0
        )
    except NoVerdictError:
        return None
    if verdict.orbit is None or not verdict.stable:
        return None
    return verdict
