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

from cabctl.errors import ParameterError, SimulationError, check_number
from cabctl.floquet.orbits import (
    DEFAULT_STEPS,
    MAX_ITERATIONS,
    _check_steps,
    _state_size,
    rk4_step,
)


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
    """

    omega: np.ndarray
    amplitude: np.ndarray
    stable: np.ndarray
    multipliers: np.ndarray
    x0: np.ndarray
    folds: np.ndarray

    def plot(self, state: int = 0, ax=None, label: str | None = None, scale: float = 1.0):
        """The amplitude of ``state`` against frequency [rad/s]: stable parts solid,
        unstable dashed, folds marked."""
        from cabctl.plotting import new_figure

        if ax is None:
            fig = new_figure(8.0, 5.0)
            ax = fig.subplots()
        amp = scale * self.amplitude[:, state]
        plot_branch(ax, self.omega, amp, self.stable, label=label)
        for w in self.folds:
            i = int(np.argmin(np.abs(self.omega - w)))
            ax.plot(w, amp[i], "kx", ms=8)
        ax.set_xlabel("forcing frequency ω [rad/s]")
        ax.set_ylabel(f"amplitude of state {state}")
        ax.grid(True, alpha=0.3)
        return ax.figure


def plot_branch(ax, x, y, stable, label=None):
    """``y`` against ``x`` in one colour, the stable runs solid, the unstable ones dashed;
    ``label`` on the first run only."""
    line = None
    start = 0
    for k in range(1, len(x) + 1):
        if k == len(x) or stable[k] != stable[start]:
            end = min(k + 1, len(x))
            style = {"label": label} if line is None else {"color": line.get_color()}
            (segment,) = ax.plot(
                x[start:end], y[start:end], "-" if stable[start] else "--", **style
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


def _orbit_at(P: _Map, x, w, tol, max_iterations):
    """Newton on ``P(x, w) - x`` at fixed ``w``."""
    for _ in range(max_iterations):
        xT, M, _ = P(x, w)
        r = xT - x
        if np.abs(r).max() <= tol * (1 + np.abs(x).max()):
            return x
        x = x + np.linalg.lstsq(M - np.eye(P.n), -r, rcond=None)[0]
    raise SimulationError(
        f"continuation: no periodic orbit found at w = {w:.6g} rad/s from the guess "
        f"(residual {np.abs(r).max():.3g}); give x_guess near the response there"
    )


def continue_orbits(
    rhs: ca.Function,
    omega_span,
    x_guess=None,
    *,
    steps: int = DEFAULT_STEPS,
    ds: float = 0.02,
    max_points: int = 2000,
    tol: float = 1e-10,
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
        first orbit's size count 1) [-]; adapted between ``ds / 64`` and ``3 ds``.
    max_points : int
        Points at most.
    tol : float
        Newton tolerance, relative.

    Raises
    ------
    SimulationError
        No orbit at ``w_start``, or the corrector failed at the smallest step.
    """
    n = _state_size(rhs)
    if rhs.n_in() != 3 or rhs.numel_in(2) != 1:
        raise ParameterError("rhs: expected a casadi.Function (x, t, w) -> dx/dt, w a scalar")
    w0, w1 = check_span("omega_span", omega_span, "rad/s")
    ds = check_number("ds", ds, "-", positive=True)
    P = _Map(rhs, _check_steps(steps))
    x = np.zeros(n) if x_guess is None else np.asarray(x_guess, dtype=float).ravel()
    return trace_branch(P, n, w0, w1, x, ds=ds, max_points=max_points, tol=tol)


def trace_branch(P, n: int, w0: float, w1: float, x, *, ds=0.02, max_points=2000, tol=1e-10):
    """Pseudo-arclength continuation (module docstring) with a period map ``P(x0, w) ->
    (x(T), M, dx(T)/dw)`` that also has ``P.amplitude(x0, w)`` (half the peak-to-peak of
    what the branch reports), from the orbit near ``x`` at ``w0`` towards ``w1``."""
    x = _orbit_at(P, x, w0, tol, MAX_ITERATIONS)
    x_scale = max(float(np.abs(P.amplitude(x, w0)[:n]).max()), 1e-9)
    w_scale = abs(w1 - w0)
    scale = np.concatenate([np.full(n, x_scale), [w_scale]])  # y = scale * yhat
    direction = math.copysign(1.0, w1 - w0)

    def tangent(x, w, previous=None):
        _, M, dw = P(x, w)
        A = np.hstack([M - np.eye(n), dw[:, None]]) * scale  # in scaled unknowns
        t = np.linalg.svd(A)[2][-1]
        if previous is None:
            t = t * math.copysign(1.0, t[-1] * direction)
        elif t @ previous < 0:
            t = -t
        return t

    def correct(y_pred, t):
        y = y_pred.copy()
        for _ in range(8):
            xs, w = y[:n] * x_scale, y[n] * w_scale
            xT, M, dw = P(xs, w)
            r = np.concatenate([(xT - xs) / x_scale, [t @ (y - y_pred)]])
            if np.abs(r).max() <= tol * (1 + np.abs(y[:n]).max()):
                return y
            J = np.vstack([np.hstack([M - np.eye(n), dw[:, None] * w_scale / x_scale]), t])
            y = y - np.linalg.solve(J, r)
            if not np.all(np.isfinite(y)):
                return None
        return None

    y = np.concatenate([x / x_scale, [w0 / w_scale]])
    t = tangent(x, w0)
    points, tangents = [y], [t]
    step = ds
    while len(points) < max_points:
        y_new = correct(points[-1] + step * tangents[-1], tangents[-1])
        if y_new is None:
            step /= 2
            if step < ds / 64:
                raise SimulationError(
                    f"continuation: the corrector failed at w = {points[-1][n] * w_scale:.6g} "
                    f"rad/s with the smallest step; try more steps per period or a smaller ds"
                )
            continue
        t_new = tangent(y_new[:n] * x_scale, y_new[n] * w_scale, tangents[-1])
        points.append(y_new)
        tangents.append(t_new)
        _check_not_stalled(points, tangents, n, w_scale)
        step = min(step * 1.3, 3 * ds)
        w_now = y_new[n] * w_scale
        if (w_now - w1) * direction > 0:
            break
    folds = [
        _locate_fold(points[k], tangents[k], points[k + 1], correct, tangent, n, x_scale, w_scale)
        for k in range(len(points) - 1)
        if tangents[k][-1] * tangents[k + 1][-1] < 0
    ]
    xs = np.array([p[:n] * x_scale for p in points])
    ws = np.array([p[n] * w_scale for p in points])
    amps, mults = [], []
    for xk, wk in zip(xs, ws, strict=True):
        _, M, _ = P(xk, wk)
        mu = np.linalg.eigvals(M)
        mults.append(mu[np.argsort(-np.abs(mu), kind="stable")])
        amps.append(P.amplitude(xk, wk))
    mults = np.array(mults)
    return Branch(
        omega=ws,
        amplitude=np.array(amps),
        stable=np.abs(mults[:, 0]) < 1.0,
        multipliers=mults,
        x0=xs,
        folds=np.array(folds),
    )


#: Turning points within this fraction of the span, one after another, mean the branch is
#: stalled at a branch point rather than folding [-].
STALL_SPAN = 1e-3

#: How many such turning points in a row stop the continuation [-].
STALL_TURNS = 4


def _check_not_stalled(points, tangents, n: int, w_scale: float) -> None:
    """Raise if the last :data:`STALL_TURNS` turns of the branch lie within
    :data:`STALL_SPAN` of the span: the tangent flips between two directions, as at a
    branch point where two responses meet, and the branch goes back and forth."""
    turns = [
        k
        for k in range(max(0, len(points) - 8 * STALL_TURNS), len(points) - 1)
        if tangents[k][-1] * tangents[k + 1][-1] < 0
    ]
    if len(turns) < STALL_TURNS:
        return
    ws = np.array([points[k][n] * w_scale for k in turns[-STALL_TURNS:]])
    if np.ptp(ws) < STALL_SPAN * w_scale:
        raise SimulationError(
            f"continuation: the branch turns back and forth {STALL_TURNS} times at "
            f"w = {ws.mean():.6g} rad/s ({ws.mean() / (2 * math.pi):.5g} Hz): a branch point "
            "(two responses meeting), where the direction to continue is not unique; end "
            "the span before it, or start a second branch beyond it"
        )


def _locate_fold(y_a, t_a, y_b, correct, tangent, n, x_scale, w_scale) -> float:
    """The ``w`` where the tangent's ``w`` component vanishes between two branch points:
    bisection in arclength along the chord from ``y_a``, each trial corrected onto the
    branch."""
    chord = y_b - y_a
    length = float(np.linalg.norm(chord))
    lo, hi = 0.0, length
    sign_a = math.copysign(1.0, t_a[-1])
    y_mid = y_a
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        y_try = correct(y_a + mid * t_a, t_a)
        if y_try is None:
            break
        y_mid = y_try
        t_mid = tangent(y_mid[:n] * x_scale, y_mid[n] * w_scale, t_a)
        if math.copysign(1.0, t_mid[-1]) == sign_a:
            lo = mid
        else:
            hi = mid
        if hi - lo < 1e-9 * length:
            break
    return float(y_mid[n] * w_scale)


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
        from cabctl.plotting import new_figure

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
