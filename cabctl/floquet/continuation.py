"""Frequency-response branches of a forced system: continuation of periodic orbits through
folds, the stepped-sine test-bench view, and first-order harmonic balance for a cubic element.

A system ``x' = f(x, t, w)`` forced at ``w`` [rad/s] (period ``2 pi / w``) has, for each
``w``, periodic responses ``x0(w)``; traced over ``w`` they form a branch, which a hardening
element bends over so that it turns back at two *folds* (saddle-node points, a multiplier
``+1``) with an unstable middle part between them: a rig sweeping up follows the upper part
past the first fold and jumps down, sweeping down it jumps up at the other -- the jump
phenomenon and its hysteresis.

:func:`continue_orbits` follows the branch by **pseudo-arclength continuation**: the
unknowns ``y = (x0, w)``, scaled so that a state and the frequency weigh alike; a predictor
along the tangent ``t`` (the null vector of ``[M - I, dP/dw]``) and a corrector that solves
``P(x0, w) - x0 = 0`` together with ``t . (y - y_pred) = 0`` by Newton's method, so the
corrector works across a fold where ``w`` alone would not. A fold is where the tangent's
``w`` component changes sign; it is located by bisection in arclength to 1e-9 of the step.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from cabctl.core.errors import NoVerdictError, ParameterError
from cabctl.core.plotting import new_figure
from cabctl.core.progress import progress_for
from cabctl.core.validation import check_number
from cabctl.floquet.orbits import (
    DEFAULT_STEPS,
    MAX_ITERATIONS,
    _check_steps,
    _state_size,
    rk4_step,
    shoot,
)
from cabctl.floquet.verdict import SEARCH_FAILED, NoVerdict

__all__ = [
    "MAX_TURN_RAD",
    "STALL_SPAN",
    "STALL_TURNS",
    "Branch",
    "BranchFailure",
    "SteppedSine",
    "check_span",
    "continue_orbits",
    "duffing_backbone",
    "duffing_harmonic_balance",
    "empty_branch",
    "orbit_at",
    "plot_branch",
    "stepped_sine",
    "trace_branch",
]


@dataclass(frozen=True, eq=False)
class Branch:
    """A branch of periodic responses over the forcing frequency, in branch order.

    Attributes
    ----------
    omega : ndarray (n,)
        Forcing frequency of each point [rad/s]; it turns back at folds.
    amplitude : ndarray (n, states)
        Half the peak-to-peak of each state over one period (state units).
    stable : ndarray of bool (n,)
        Whether each point's orbit is stable (all multipliers inside the unit circle).
    multipliers : ndarray of complex (n, states)
        Floquet multipliers, largest modulus first.
    x0 : ndarray (n, states)
        The orbit's state at phase zero.
    folds : ndarray
        The ``omega`` of each saddle-node point, located accurately [rad/s].
    branch_points : ndarray
        The ``omega`` of each simple branch point, where another branch crosses this one
        (a multiplier through ``+1`` without a fold: in a symmetric system, the symmetric
        response losing stability to a pair of mirror-image asymmetric ones) [rad/s].
    secondary : tuple of Branch
        The branches followed off the branch points (empty unless asked for); each starts
        at its branch point and ends where it leaves the span or meets another branch
        point.
    end : str
        Why the branch ends: ``"span"``, ``"max_points"``, ``"branch_point"`` (a secondary
        branch rejoining), or ``"stalled: ..."`` / ``"corrector failed: ..."`` /
        ``"no orbit at the start: ..."`` with where and why.
    start : str
        How the branch starts: ``"orbit at the start"``, ``"branch point at ..."``, or
        where a frequency response restarted it past a failure.
    failures : tuple of BranchFailure
        Where the continuation failed on or off this branch, and why: no orbit at the
        start (the branch then has no points), the corrector failing at its smallest step
        (the branch ends there), no orbit next to a branch point (no branch followed off
        it that way), a frequency with no orbit where a frequency response looked for one
        to restart.
    """

    omega: np.ndarray
    amplitude: np.ndarray
    stable: np.ndarray
    multipliers: np.ndarray
    x0: np.ndarray
    folds: np.ndarray
    branch_points: np.ndarray
    secondary: tuple
    end: str
    start: str = "orbit at the start"
    failures: tuple = ()

    @property
    def branches(self) -> tuple:
        """This branch and its secondary branches."""
        return (self, *self.secondary)

    def plot(self, state: int = 0, ax=None, label: str | None = None, scale: float = 1.0):
        """The amplitude of ``state`` against frequency [rad/s], this branch and its
        secondary ones: stable parts solid, unstable dashed, folds ``x``, branch points
        ``o``."""
        if ax is None:
            fig = new_figure(8.0, 5.0)
            ax = fig.subplots()
        for k, b in enumerate(self.branches):
            amp = scale * b.amplitude[:, state]
            name = label if k == 0 else f"{label or 'branch'}, secondary {k}"
            plot_branch(ax, b.omega, amp, b.stable, label=name)
            for w, marker in [(w, "kx") for w in b.folds] + [(w, "ko") for w in b.branch_points]:
                i = int(np.argmin(np.abs(b.omega - w)))
                ax.plot(w, amp[i], marker, ms=7, mfc="none")
        ax.set_xlabel("forcing frequency ω [rad/s]")
        ax.set_ylabel(f"amplitude of state {state}")
        ax.grid(True, alpha=0.3)
        return ax.figure


@dataclass(frozen=True)
class BranchFailure:
    """A place where a continuation failed, and why.

    Attributes
    ----------
    omega : float
        The forcing frequency where it failed [rad/s].
    reason : str
        Why, with the last residual where a search ran.
    """

    omega: float
    reason: str

    def to_dict(self) -> dict:
        """JSON-ready, the frequency in Hz."""
        return {"frequency_hz": self.omega / (2 * math.pi), "reason": self.reason}


def plot_branch(ax, x, y, stable, label=None, **style):
    """``y`` against ``x`` in one colour, the stable runs solid, the unstable ones dashed;
    ``label`` on the first run only; ``style`` passed to ``ax.plot``."""
    line = None
    start = 0
    for k in range(1, len(x) + 1):
        if k == len(x) or stable[k] != stable[start]:
            end = min(k + 1, len(x))
            extra = {"label": label} if line is None else {"color": line.get_color()}
            (segment,) = ax.plot(
                x[start:end], y[start:end], "-" if stable[start] else "--", **{**style, **extra}
            )
            line = line or segment
            start = k
    return line


def check_span(field: str, value, unit: str) -> tuple[float, float]:
    """Two positive, different numbers ``(start, end)`` [``unit``], either way round."""
    try:
        span = np.asarray(value, dtype=float).ravel()
    except (TypeError, ValueError):
        span = np.array([])
    if span.size != 2:
        raise ParameterError(f"{field} = {value!r}: expected (start, end) [{unit}]")
    start = check_number(f"{field}[0]", span[0], unit, positive=True)
    end = check_number(f"{field}[1]", span[1], unit, positive=True)
    if start == end:
        raise ParameterError(f"{field} = {value!r}: the two ends must differ [{unit}]")
    return start, end


@functools.lru_cache(maxsize=32)
def _branch_map(rhs: ca.Function, steps: int) -> tuple[ca.Function, ca.Function]:
    """``(x0, w) -> (x(T), dx(T)/dx0, dx(T)/dw, the states over the period)`` and the same
    without the derivatives, ``T = 2 pi / w``, ``steps`` RK4 steps."""
    n = _state_size(rhs)
    x, t, h, w = ca.SX.sym("x", n), ca.SX.sym("t"), ca.SX.sym("h"), ca.SX.sym("w")
    x_next = rk4_step(lambda xi, ti: rhs(xi, ti, w), x, t, h)
    step = ca.Function("rk4w", [ca.vertcat(x, t), h, w], [ca.vertcat(x_next, t + h)])
    steps_all = step.mapaccum("rk4w_all", steps)
    x0, omega = ca.MX.sym("x0", n), ca.MX.sym("w")
    period = 2 * math.pi / omega
    history = steps_all(ca.vertcat(x0, 0), period / steps, omega)
    states = ca.horzcat(x0, history[:n, :])
    xT = history[:n, -1]
    full = ca.Function(
        "branch_map",
        [x0, omega],
        [xT, ca.jacobian(xT, x0), ca.jacobian(xT, omega), states],
        ["x0", "w"],
        ["xT", "M", "dxT_dw", "states"],
    )
    plain = ca.Function("period_states", [x0, omega], [xT, states], ["x0", "w"], ["xT", "states"])
    return full, plain


class _Map:
    """The period map of a forced system and its derivatives, numeric."""

    def __init__(self, rhs, steps):
        self.f, self.plain = _branch_map(rhs, steps)
        self.n = rhs.size1_in(0)

    def advance(self, x0, w):
        """One period from ``x0``: the end state and the half peak-to-peak of each state."""
        xT, states = self.plain(x0, w)
        states = np.asarray(states, dtype=float)
        return np.asarray(xT, dtype=float).ravel(), 0.5 * (states.max(axis=1) - states.min(axis=1))

    def __call__(self, x0, w):
        """``(x(T), M, dx(T)/dw)`` from ``x0`` at ``w``."""
        xT, M, dw, _ = self.f(x0, w)
        return (
            np.asarray(xT, dtype=float).ravel(),
            np.asarray(M, dtype=float),
            np.asarray(dw, dtype=float).ravel(),
        )

    def amplitude(self, x0, w):
        """Half the peak-to-peak of each state over the period from ``x0``."""
        return self.advance(x0, w)[1]


def orbit_at(P, x, w: float, tol: float, max_iterations: int = MAX_ITERATIONS) -> np.ndarray:
    """The orbit of ``P(x0, w) -> (x(T), M, ...)`` near ``x`` at fixed ``w`` [rad/s]:
    Newton's method with the line search of :func:`~cabctl.floquet.orbits.shoot`.

    Raises
    ------
    NoVerdictError
        Not found; the message names ``w`` and the residual.
    """

    def evaluate(x0, period, parameters):
        xT, M = P(x0, w)[:2]
        return np.asarray(xT, dtype=float), np.asarray(M, dtype=float)

    x = np.asarray(x, dtype=float).ravel()
    if not np.all(np.isfinite(x)):
        reason = f"search failed: at w = {w:.6g} rad/s the guess is not finite"
        raise NoVerdictError(reason, NoVerdict(SEARCH_FAILED, reason))
    try:
        return shoot(evaluate, 2 * math.pi / w, x, (), 0, tol, max_iterations).x0.copy()
    except NoVerdictError as e:
        residual = e.reason.residual
        reason = (
            f"search failed: no periodic orbit found at w = {w:.6g} rad/s "
            f"({w / (2 * math.pi):.5g} Hz) from the guess (residual {residual:.3g}); give "
            "x_guess near the response there"
        )
        raise NoVerdictError(reason, NoVerdict(SEARCH_FAILED, reason, residual)) from None


def continue_orbits(
    rhs: ca.Function,
    omega_span,
    x_guess=None,
    *,
    steps: int = DEFAULT_STEPS,
    ds: float = 0.02,
    max_points: int = 2000,
    tol: float = 1e-10,
    switch: bool = False,
) -> Branch:
    """The branch of periodic orbits of ``x' = rhs(x, t, w)`` over ``omega_span``.

    Parameters
    ----------
    rhs : casadi.Function
        ``(x, t, w) -> dx/dt``, forced with period ``2 pi / w``.
    omega_span : (float, float)
        ``(w_start, w_end)`` [rad/s], either way.
    x_guess : array_like, optional
        Guess of the orbit at ``w_start``; default zeros.
    steps : int
        RK4 steps per period.
    ds : float
        Initial arclength step, in units of the scaled unknowns (the span of ``w`` and the
        largest state met so far count 1) [-]; adapted between ``ds / 64`` and ``3 ds``.
    max_points : int
        Points at most, per branch.
    tol : float
        Newton tolerance, relative.
    switch : bool
        Also follow, both ways, the branch that crosses this one at each of its branch
        points (``Branch.secondary``).

    Returns
    -------
    Branch
        Where no orbit is found at ``w_start``, a branch of no points whose ``end`` says
        so; a branch on which the corrector fails at the smallest step ends there. Either
        way the reason, with its residual, is in ``end`` and ``failures``.
    """
    n = _state_size(rhs)
    if rhs.n_in() != 3 or rhs.numel_in(2) != 1:
        raise ParameterError("rhs: expected a casadi.Function (x, t, w) -> dx/dt, w a scalar")
    w0, w1 = check_span("omega_span", omega_span, "rad/s")
    ds = check_number("ds", ds, "-", positive=True)
    P = _Map(rhs, _check_steps(steps))
    x = np.zeros(n) if x_guess is None else np.asarray(x_guess, dtype=float).ravel()
    return trace_branch(P, n, w0, w1, x, ds=ds, max_points=max_points, tol=tol, switch=switch)


def trace_branch(
    P,
    n: int,
    w0: float,
    w1: float,
    x,
    *,
    ds=0.02,
    max_points=2000,
    tol=1e-10,
    switch=False,
    progress=False,
    label: str = "continuation",
) -> Branch:
    """Pseudo-arclength continuation (module docstring) with a period map ``P(x0, w) ->
    (x(T), M, dx(T)/dw)`` that also has ``P.amplitude(x0, w)`` (half the peak-to-peak of
    what the branch reports), from the orbit near ``x`` at ``w0`` towards ``w1``; with
    ``switch``, the branches crossing it at its branch points too (one level deep).

    ``progress`` (:func:`cabctl.core.progress.progress_for`, ``label`` before its line)
    counts the share of the span covered [%] after each continuation step: 100 for the
    branch, and 100 more for each way off each branch point once they are known.

    Where no orbit is found at ``w0`` the branch has no points and its ``end`` and
    ``failures`` give the reason (:class:`BranchFailure`); nothing is raised."""
    try:
        x = orbit_at(P, x, w0, tol)
    except NoVerdictError as e:
        return empty_branch(n, w0, f"no orbit at the start: {e}")
    arc = _Arclength(P, n, (w0, w1), tol)
    arc.grow_scale(P.amplitude(x, w0)[:n])
    z = np.concatenate([x, [w0]])
    _, A, M = arc.evaluate(arc.hat(z))
    t = arc.first_tangent(A, math.copysign(1.0, w1 - w0))
    with progress_for(progress, 100, unit="% of the span", label=label) as bar:
        span = arc.progress = _SpanProgress(bar, (w0, w1))
        span.leg(w0)
        trace = arc.primary = arc.trace(z, t, A, M, ds, max_points)
        span.end_leg(2 * len(trace.branch_points) if switch else 0)
        if switch:
            for z_bp, t_bp in trace.branch_points:
                for sense in (1.0, -1.0):
                    span.leg(z_bp[n])
                    arc.branch_off(z_bp, t_bp, sense, ds, max_points)
                    span.end_leg()
        bar.finish()
    return trace.branch(tuple(s.branch() for s in arc.secondary), tuple(arc.failures))


def empty_branch(n: int, w: float, reason: str, start: str = "orbit at the start") -> Branch:
    """A branch of no points, ended (and failed) at ``w`` [rad/s] for ``reason``."""
    return Branch(
        omega=np.zeros(0),
        amplitude=np.zeros((0, n)),
        stable=np.zeros(0, dtype=bool),
        multipliers=np.zeros((0, n), dtype=complex),
        x0=np.zeros((0, n)),
        folds=np.zeros(0),
        branch_points=np.zeros(0),
        secondary=(),
        end=reason,
        start=start,
        failures=(BranchFailure(float(w), reason),),
    )


class _SpanProgress:
    """A continuation's progress as the share of the span covered [%]: each leg (the
    branch, each way off each branch point) counts 100, the part of a leg done the largest
    distance in ``w`` from its start over the farther end of the span from there."""

    def __init__(self, bar, span: tuple[float, float]):
        self.bar = bar
        self.lo, self.hi = min(span), max(span)
        self.finished = 0  # legs done
        self.legs = 1  # legs known
        self.start = self.lo
        self.covered = 0.0

    def leg(self, w: float) -> None:
        """A leg starts at ``w`` [rad/s]."""
        self.start, self.covered = float(w), 0.0

    def point(self, w: float) -> None:
        """The leg has reached ``w`` [rad/s]."""
        reach = max(self.start - self.lo, self.hi - self.start, 1e-300)
        self.covered = max(self.covered, min(abs(float(w) - self.start) / reach, 0.99))
        self.bar.update(100 * self.finished + int(100 * self.covered), 100 * self.legs)

    def end_leg(self, more: int = 0) -> None:
        """The leg is done; ``more`` legs are now known to follow."""
        self.finished += 1
        self.legs += more
        self.bar.update(100 * self.finished, 100 * self.legs)


#: Largest angle between the tangents at two successive points, in the scaled unknowns
#: [rad]: a step that turns more is retried shorter.
MAX_TURN_RAD = 0.3

#: Turning points within this fraction of the span, one after another, mean the branch is
#: stalled at a singular point rather than folding [-].
STALL_SPAN = 1e-3

#: How many such turning points in a row end the continuation [-].
STALL_TURNS = 4


def _stall_reason(points, tangents, w_scale: float) -> str | None:
    """Why the branch must end, if the last :data:`STALL_TURNS` turns of the branch lie
    within :data:`STALL_SPAN` of the span: the tangent flips between two directions, as at a
    point where two responses meet, and the branch goes back and forth. ``points`` and
    ``tangents`` hold ``(x0, w)`` and the tangent's ``w`` last."""
    turns = [
        k
        for k in range(max(0, len(points) - 8 * STALL_TURNS), len(points) - 1)
        if tangents[k][-1] * tangents[k + 1][-1] < 0
    ]
    if len(turns) < STALL_TURNS:
        return None
    ws = np.array([points[k][-1] for k in turns[-STALL_TURNS:]])
    if np.ptp(ws) >= STALL_SPAN * w_scale:
        return None
    return (
        f"stalled: turned back and forth {STALL_TURNS} times at w = {ws.mean():.6g} rad/s "
        f"({ws.mean() / (2 * math.pi):.5g} Hz), where two responses meet and the direction "
        "to continue is not unique"
    )


def _distance_to_polyline(y, points) -> float:
    """The distance from ``y`` to the polyline through ``points`` (rows)."""
    a, b = points[:-1], points[1:]
    if len(a) == 0:
        return float(np.linalg.norm(y - points[0]))
    d = b - a
    s = np.clip(
        np.einsum("ij,ij->i", y - a, d) / np.maximum(np.einsum("ij,ij->i", d, d), 1e-300), 0, 1
    )
    return float(np.linalg.norm(a + s[:, None] * d - y, axis=1).min())


class _Trace:
    """The points of one traced branch, before its amplitudes are evaluated."""

    def __init__(self, arc):
        self.arc = arc
        self.z, self.t, self.M = [], [], []  # (x0, w), unscaled tangent, monodromy
        self.folds, self.branch_points = [], []  # w; (z, unscaled tangent)
        self.end = "span"
        self.start = "orbit at the start"
        self.failures: list[BranchFailure] = []

    def add(self, z, t, M):
        self.z.append(z)
        self.t.append(t)
        self.M.append(M)

    def branch(self, secondary=(), failures=()) -> Branch:
        n = self.arc.n
        zs = np.array(self.z)
        mults = []
        for M in self.M:
            mu = np.linalg.eigvals(M)
            mults.append(mu[np.argsort(-np.abs(mu), kind="stable")])
        mults = np.array(mults)
        return Branch(
            omega=zs[:, n],
            amplitude=np.array([self.arc.P.amplitude(z[:n], z[n]) for z in zs]),
            stable=np.abs(mults[:, 0]) < 1.0,
            multipliers=mults,
            x0=zs[:, :n],
            folds=np.array(self.folds),
            branch_points=np.array([z[n] for z, _ in self.branch_points]),
            secondary=tuple(secondary),
            end=self.end,
            start=self.start,
            failures=(*self.failures, *failures),
        )


class _Arclength:
    """Pseudo-arclength continuation in scaled unknowns ``y = z / scale``, ``z = (x0, w)``:
    a state and the frequency weigh alike, the state scale growing with the largest state
    met, the frequency's the span."""

    def __init__(self, P, n: int, span: tuple[float, float], tol: float):
        self.P, self.n, self.tol = P, n, tol
        self.span = (min(span), max(span))
        self.scale = np.concatenate([np.full(n, 1e-9), [self.span[1] - self.span[0]]])
        self.primary: _Trace | None = None
        self.secondary: list[_Trace] = []
        self.progress: _SpanProgress | None = None
        self.failures: list[BranchFailure] = []  # off the branch points
        self.residual = math.nan  # the last failed correction's

    def grow_scale(self, x) -> None:
        """Raise the state scale to ``|x|_max`` if that is over twice it."""
        size = float(np.abs(x).max())
        if size > 2 * self.scale[0]:
            self.scale[: self.n] = size

    def hat(self, z):
        return z / self.scale

    def unit(self, d):
        """The unscaled direction ``d`` as a unit tangent in scaled unknowns."""
        t = d / self.scale
        return t / np.linalg.norm(t)

    def evaluate(self, y):
        """``(r, A, M)``: the scaled residual of ``P(x0, w) - x0``, its Jacobian ``A`` in
        ``y`` (n, n + 1) and the monodromy."""
        n, s = self.n, self.scale
        z = y * s
        xT, M, dw = self.P(z[:n], z[n])
        r = (xT - z[:n]) / s[0]
        A = np.hstack([M - np.eye(n), (dw * s[n] / s[0])[:, None]])
        return r, A, M

    def first_tangent(self, A, direction: float):
        t = np.linalg.svd(A)[2][-1]
        return t * math.copysign(1.0, t[-1] * direction)

    @staticmethod
    def tangent(A, previous):
        """The null vector of ``A`` continuing ``previous``: ``[A; previous] t = e_n``."""
        rhs = np.zeros(A.shape[1])
        rhs[-1] = 1.0
        t = np.linalg.lstsq(np.vstack([A, previous]), rhs, rcond=None)[0]
        return t / np.linalg.norm(t)

    @staticmethod
    def branch_test(A, t) -> float:
        """``det [A; t]``: it changes sign at a simple branch point (where the null space of
        ``A`` is two-dimensional), not at a fold."""
        sign, log = np.linalg.slogdet(np.vstack([A, t]))
        return float(sign * math.exp(min(log, 700.0)))

    def correct(self, y_pred, t):
        """Newton on ``P(x0, w) - x0 = 0``, ``t . (y - y_pred) = 0``: ``(y, A, M)`` or None
        (then :attr:`residual` is the last finite residual, unscaled, state units)."""
        y = y_pred.copy()
        self.residual = math.nan
        for _ in range(8):
            r, A, M = self.evaluate(y)
            if not (np.all(np.isfinite(r)) and np.all(np.isfinite(A))):
                return None  # the map left its domain: a shorter step may not
            self.residual = float(np.abs(r).max() * self.scale[0])
            r = np.concatenate([r, [t @ (y - y_pred)]])
            if np.abs(r).max() <= self.tol * (1 + np.abs(y[: self.n]).max()):
                return y, A, M
            try:
                y = y - np.linalg.solve(np.vstack([A, t]), r)
            except np.linalg.LinAlgError:
                return None
            if not np.all(np.isfinite(y)):
                return None
        return None

    def trace(self, z, t, A, M, ds, max_points, stop_at_branch=False):
        """Follow the branch from ``z`` (scaled tangent ``t``, Jacobian ``A``) until ``w``
        leaves the span (that point included), recording folds and branch points; with
        ``stop_at_branch`` stop at the first branch point."""
        n = self.n
        out = _Trace(self)
        out.add(z, t * self.scale, M)
        test = self.branch_test(A, t)
        step = ds
        lo, hi = self.span
        while True:
            if len(out.z) >= max_points:
                out.end = "max_points"
                break
            y = self.hat(out.z[-1])
            t = self.unit(out.t[-1])
            y_pred = y + step * t
            new = self.correct(y_pred, t)
            smallest = step / 2 < ds / 64
            if new is None:
                if smallest:
                    w_last = out.z[-1][n]
                    out.end = (
                        f"corrector failed: no orbit found at the smallest step from w = "
                        f"{w_last:.6g} rad/s ({w_last / (2 * math.pi):.5g} Hz), last residual "
                        f"{self.residual:.3g}; more steps per period or a smaller ds may pass"
                    )
                    out.failures.append(BranchFailure(float(w_last), out.end))
                    break
                step /= 2
                continue
            y_new, A_new, M_new = new
            t_new = self.tangent(A_new, t)
            # too long a step for the branch's curvature (and the corrector may have jumped
            # to another branch): shorter, unless it is already the shortest (a corner)
            far = np.linalg.norm(y_new - y_pred) > step
            if (far or t @ t_new < math.cos(MAX_TURN_RAD)) and not smallest:
                step /= 2
                continue
            test_new = self.branch_test(A_new, t_new)
            z_new = y_new * self.scale
            special = []  # the located fold and branch point, in arclength order
            if t[-1] * t_new[-1] < 0:
                end = (y_new, t_new, M_new)
                z_f, t_f, M_f = self._locate(y, t, t[-1], step, t_new[-1], end, "fold")
                out.folds.append(z_f[n])
                special.append((np.linalg.norm(self.hat(z_f) - y), z_f, t_f, M_f))
            if test * test_new < 0:
                end = (y_new, t_new, M_new)
                z_bp, t_bp, M_bp = self._locate(y, t, test, step, test_new, end, "branch")
                out.branch_points.append((z_bp, t_bp))
                special.append((np.linalg.norm(self.hat(z_bp) - y), z_bp, t_bp, M_bp))
                if stop_at_branch:  # end at the crossing, not past it on its other half
                    out.add(z_bp, t_bp, M_bp)
                    out.end = "branch_point"
                    break
            for _, z_s, t_s, M_s in sorted(special, key=lambda item: item[0]):
                out.add(z_s, t_s, M_s)  # the branch passes exactly through them
            out.add(z_new, t_new * self.scale, M_new)
            if self.progress is not None:
                self.progress.point(z_new[n])
            test = test_new
            reason = _stall_reason(out.z, out.t, hi - lo)
            if reason:
                out.end = reason
                break
            # the sign of the branch test does not depend on the scale (its value is the
            # tangent's scaled length times a scale-free factor), so it carries over
            self.grow_scale(z_new[:n])
            step = min(step * 1.3, 3 * ds)
            if not lo <= z_new[n] <= hi:
                break
        return out

    def _locate(self, y_a, t_a, g_a, step, g_b, end, kind: str):
        """The fold (tangent's ``w`` component zero) or branch point (:meth:`branch_test`
        zero) between the point ``y_a`` and the one ``end = (y, t, M)`` the step of
        arclength ``step`` along ``t_a`` led to, the test function ``g_a`` and ``g_b`` at
        them: regula falsi (Illinois) in that arclength, each trial corrected onto the
        branch, to 1e-9 of the step. Returns the unscaled point, its unscaled tangent and the
        monodromy there (at a failed trial, the best point so far)."""
        lo, hi, g_lo, g_hi = 0.0, step, g_a, g_b
        best = end
        side = 0
        for _ in range(60):
            if hi - lo < 1e-9 * step:
                break
            s = hi - g_hi * (hi - lo) / (g_hi - g_lo) if g_hi != g_lo else 0.5 * (lo + hi)
            if not lo < s < hi:
                s = 0.5 * (lo + hi)
            got = self.correct(y_a + s * t_a, t_a)
            if got is None:
                break
            y, A, M = got
            t = self.tangent(A, t_a)
            g = t[-1] if kind == "fold" else self.branch_test(A, t)
            best = (y, t, M)
            if g * g_lo > 0:
                lo, g_lo = s, g
                if side == -1:
                    g_hi /= 2
                side = -1
            else:
                hi, g_hi = s, g
                if side == 1:
                    g_lo /= 2
                side = 1
        y, t, M = best
        if kind == "branch":  # there the null space is two-dimensional: keep this branch's
            t = t_a  # direction, not whichever null vector the bordered solve returns
        return y * self.scale, t * self.scale, M

    def branch_off(self, z_bp, t_bp, sense: float, ds: float, max_points: int) -> None:
        """Trace the branch crossing this one at the branch point ``z_bp`` (tangent
        ``t_bp``) into :attr:`secondary`: started along ``sense`` times the second null
        vector of ``A`` there and followed until it leaves the span, meets a branch point
        (where it rejoins) or stalls. Nothing where no orbit is found next to the
        crossing, or where the one found lies on this branch or on one already traced (from
        its other end)."""
        y_bp = self.hat(z_bp)
        t1 = self.unit(t_bp)
        _, A, M = self.evaluate(y_bp)
        # the two-dimensional null space at the crossing. Where the orbit strikes the end
        # stops the map has kinks and a multiplier can jump past +1 instead: the second
        # singular value is then small but not zero (measured 1e-4 to 1e-3 of the largest,
        # against 1e-10 at the smooth branch points of heave, yet also 4e-4 at real ones of
        # torsion), and the start off it may fall back on this branch (checked below)
        null = np.linalg.svd(A)[2][-2:]
        c = null @ t1
        t2 = np.array([-c[1], c[0]]) @ null
        t2 = sense * t2 / np.linalg.norm(t2)
        for h in ds * 0.5 ** np.arange(6):
            got = self.correct(y_bp + h * t2, t2)
            if got is not None and np.linalg.norm(got[0] - y_bp) < 4 * h:
                break  # next to the crossing: on the other branch, not back on this one
        else:
            w = float(z_bp[self.n])
            way = "up" if t2[-1] >= 0 else "down"
            self.failures.append(
                BranchFailure(
                    w,
                    f"no branch followed off the branch point at {w / (2 * math.pi):.5g} Hz "
                    f"going {way} in frequency: "
                    f"no orbit found next to the crossing from {ds:g} down to {ds / 32:g} "
                    f"along it (last residual {self.residual:.3g})",
                )
            )
            return
        y, A_new, M_new = got
        for known in (self.primary, *self.secondary):
            if _distance_to_polyline(y, self.hat(np.array(known.z))) < 0.5 * h:
                return  # back on this branch, or a half traced from its other end
        trace = self.trace(
            y * self.scale, self.tangent(A_new, t2), A_new, M_new, ds, max_points, True
        )
        trace.z.insert(0, z_bp)
        trace.t.insert(0, t2 * self.scale)
        trace.M.insert(0, M)
        trace.start = f"branch point at {z_bp[self.n] / (2 * math.pi):.5g} Hz"
        self.secondary.append(trace)


# ------------------------------------------------------------------ harmonic balance
def duffing_harmonic_balance(omega, natural=1.0, damping_ratio=0.05, cubic=1.0, force=0.1):
    """First-order harmonic balance of ``x'' + 2 zeta wn x' + wn^2 x + a x^3 = F cos(w t)``:
    the amplitudes ``A`` with ``A^2 [(wn^2 - w^2 + 3 a A^2 / 4)^2 + (2 zeta wn w)^2] = F^2``
    at each ``w`` [rad/s] (one or three real roots), shape (len(omega), 3), NaN where a root
    is missing, sorted ascending."""
    out = np.full((np.size(omega), 3), np.nan)
    for i, w in enumerate(np.atleast_1d(omega)):
        d, c = natural**2 - w**2, 2 * damping_ratio * natural * w
        k = 0.75 * cubic
        # in z = A^2: k^2 z^3 + 2 d k z^2 + (d^2 + c^2) z - F^2 = 0
        roots = np.roots([k**2, 2 * d * k, d**2 + c**2, -(force**2)])
        z = np.sort(
            roots[(np.abs(roots.imag) < 1e-9 * np.abs(roots).max()) & (roots.real > 0)].real
        )
        out[i, : z.size] = np.sqrt(z)
    return out


def duffing_backbone(amplitude, natural=1.0, cubic=1.0):
    """The backbone ``w = sqrt(wn^2 + 3 a A^2 / 4)`` [rad/s] at amplitudes ``A``."""
    return np.sqrt(natural**2 + 0.75 * cubic * np.asarray(amplitude, dtype=float) ** 2)


# ---------------------------------------------------------------------- stepped sine
@dataclass(frozen=True, eq=False)
class SteppedSine:
    """A stepped-sine test: the steady amplitude at each frequency of an up and a down
    sweep, each step starting from the previous step's end state.

    Attributes
    ----------
    omega_up, omega_down : ndarray
        The frequencies of each sweep [rad/s], in the order visited.
    amplitude_up, amplitude_down : ndarray (len, states)
        Half the peak-to-peak of each state over the last period of each step.
    """

    omega_up: np.ndarray
    amplitude_up: np.ndarray
    omega_down: np.ndarray
    amplitude_down: np.ndarray

    def jumps(self, state: int = 0, ratio: float = 1.5) -> dict:
        """The frequency steps across which the amplitude of ``state`` changes by more
        than ``ratio`` either way, per sweep: ``{"up": [(w_before, w_after)], "down": ...}``."""
        out = {}
        for name, w, a in (
            ("up", self.omega_up, self.amplitude_up[:, state]),
            ("down", self.omega_down, self.amplitude_down[:, state]),
        ):
            q = a[1:] / np.maximum(a[:-1], 1e-300)
            idx = np.nonzero((q > ratio) | (q < 1 / ratio))[0]
            out[name] = [(float(w[i]), float(w[i + 1])) for i in idx]
        return out

    def plot(self, state: int = 0, ax=None, scale: float = 1.0):
        """Up (triangles up) and down (triangles down) sweeps of ``state``."""
        if ax is None:
            fig = new_figure(8.0, 5.0)
            ax = fig.subplots()
        ax.plot(self.omega_up, scale * self.amplitude_up[:, state], "^", ms=4, label="stepped up")
        ax.plot(
            self.omega_down,
            scale * self.amplitude_down[:, state],
            "v",
            ms=4,
            label="stepped down",
        )
        ax.legend()
        return ax.figure


def stepped_sine(
    rhs: ca.Function,
    omegas,
    x_start=None,
    *,
    settle_periods: int = 60,
    steps: int = DEFAULT_STEPS,
) -> SteppedSine:
    """The test-bench view of a frequency response: sweep ``omegas`` up then down in steps,
    each step ``settle_periods`` forcing periods long and starting from the previous step's
    end state (by simulation: the RK4 period map, ``steps`` per period); report the steady
    amplitude over each step's last period.

    Parameters
    ----------
    rhs : casadi.Function
        ``(x, t, w) -> dx/dt``.
    omegas : array_like
        Increasing step frequencies [rad/s].
    x_start : array_like, optional
        State before the first up step; default zeros.
    settle_periods : int
        Periods per step.
    steps : int
        RK4 steps per period.
    """
    n = _state_size(rhs)
    w = np.asarray(omegas, dtype=float).ravel()
    if w.size < 2 or np.any(np.diff(w) <= 0) or np.any(w <= 0):
        raise ParameterError("omegas: expected at least 2 increasing positive values [rad/s]")
    P = _Map(rhs, _check_steps(steps))
    x = np.zeros(n) if x_start is None else np.asarray(x_start, dtype=float).ravel()

    def sweep(order, x):
        amps = []
        for wk in order:
            for _ in range(int(settle_periods)):
                x, amp = P.advance(x, wk)
            amps.append(amp)
        return np.array(amps), x

    up, x = sweep(w, x)
    down, _ = sweep(w[::-1], x)
    return SteppedSine(w, up, w[::-1].copy(), down)
