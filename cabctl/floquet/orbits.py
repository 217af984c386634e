"""Periodic orbits and their Floquet multipliers, for any periodically forced system.

A system ``x' = f(x, t)`` forced with period ``T`` has a periodic orbit when the period map
``P(x0) = x(T; x0)`` has a fixed point, ``P(x0) = x0``. The orbit is stable when every
eigenvalue ``mu`` of the monodromy matrix ``M = dP/dx0`` (its Floquet multipliers) lies
inside the unit circle; a small disturbance then shrinks by ``|mu|`` per period, so
``ln|mu|_max / T`` is its growth rate [1/s] (positive: it grows). How the largest multiplier
leaves the circle says how the orbit loses stability: through ``-1`` a period doubling (the
motion at half the forcing frequency: a parametric resonance), through ``+1`` a fold (the
jump of a resonance curve), as a complex pair a secondary (Neimark-Sacker) oscillation.

Method
------
*Shooting* with Newton's method on ``P(x0) - x0``: ``(M - I) dx = -(P(x0) - x0)``. The
period map is ``steps`` fixed RK4 steps, built as one CasADi function, and ``M`` its
Jacobian by automatic differentiation through the integration (the variational equations
integrated by the same RK4 steps, exactly). RK4's global error is ``O(h^4)``, ``h = T /
steps``; on smooth systems the default 400 steps per period give multipliers to about
1e-9 (the Mathieu and oscillator checks of ``tests/test_floquet.py`` state theirs). For a
linear periodic system ``M`` does not depend on ``x0``, and :func:`floquet_multipliers`
needs no orbit at all.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from cabctl.core.errors import NoVerdictError, ParameterError
from cabctl.core.validation import check_number
from cabctl.floquet.verdict import SEARCH_FAILED, NoVerdict

__all__ = [
    "DEFAULT_STEPS",
    "EVALUATIONS_PER_ITERATION",
    "MAX_ITERATIONS",
    "MIN_STEP",
    "PeriodicOrbit",
    "answered",
    "floquet_multipliers",
    "multiplier_kind",
    "period_map",
    "periodic_orbit",
    "rk4_step",
    "rk4_variational_step",
    "shoot",
    "shoot_requests",
]

#: RK4 steps per forcing period by default [-].
DEFAULT_STEPS = 400

#: Newton iterations at most [-].
MAX_ITERATIONS = 30

#: The shortest step of the line search, as a share of Newton's step [-]: ten halvings.
MIN_STEP = 2.0**-10

#: Period maps evaluated at most by one search, every trial of the line search counted, per
#: Newton iteration allowed [-], and one whole line search more (the eleven trials from the
#: full step down to :data:`MIN_STEP`): a search that backtracks at every step still ends
#: in time.
EVALUATIONS_PER_ITERATION = 2


@dataclass(frozen=True, eq=False)
class PeriodicOrbit:
    """A periodic orbit of a forced system and its Floquet multipliers.

    Attributes
    ----------
    x0 : ndarray
        The state at ``t = 0`` (phase zero of the forcing).
    period : float
        Forcing period ``T`` [s] (or the time unit of the system).
    monodromy : ndarray, shape (n, n)
        ``M = dx(T)/dx(0)`` along the orbit.
    multipliers : ndarray of complex
        Eigenvalues of ``M``, largest modulus first.
    residual : float
        ``|x(T) - x(0)|_inf`` at the returned ``x0`` (state units).
    iterations : int
        Newton iterations used (0: the guess was already periodic, or the system linear).
    steps : int
        RK4 steps per period.
    """

    x0: np.ndarray
    period: float
    monodromy: np.ndarray
    multipliers: np.ndarray
    residual: float
    iterations: int
    steps: int

    @property
    def max_multiplier(self) -> float:
        """The largest multiplier modulus ``|mu|_max`` [-]."""
        return float(np.abs(self.multipliers[0]))

    @property
    def growth_rate_per_s(self) -> float:
        """Growth rate of the most unstable disturbance, ``ln|mu|_max / T`` [1/s]."""
        return float(np.log(self.max_multiplier) / self.period)

    @property
    def stable(self) -> bool:
        """Whether every multiplier lies inside the unit circle."""
        return self.max_multiplier < 1.0

    @property
    def kind(self) -> str:
        """How the largest multiplier sits: ``"period doubling"`` (real, negative),
        ``"fold"`` (real, positive) or ``"complex pair"``."""
        return multiplier_kind(self.multipliers[0])


def multiplier_kind(mu: complex) -> str:
    """``"period doubling"`` for a real negative multiplier (near -1 at the loss of
    stability), ``"fold"`` for a real positive one (near +1), else ``"complex pair"``."""
    mu = complex(mu)
    if abs(mu.imag) > 1e-9 * max(abs(mu), 1e-300):
        return "complex pair"
    return "period doubling" if mu.real < 0 else "fold"


def rk4_step(f, x, t, h):
    """One classical Runge-Kutta step of ``x' = f(x, t)`` from ``(x, t)`` by ``h``
    (symbolic or numeric)."""
    k1 = f(x, t)
    k2 = f(x + 0.5 * h * k1, t + 0.5 * h)
    k3 = f(x + 0.5 * h * k2, t + 0.5 * h)
    k4 = f(x + h * k3, t + h)
    return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def rk4_variational_step(f, jac, x, phi, t, h):
    """One RK4 step of ``x' = f(x, t)`` and of its variational equation ``Phi' = J Phi``
    (``J = jac(x, t) = df/dx``) on the same stages: ``(x_next, Phi_next)``, ``Phi_next``
    exactly the derivative of the RK4 step times ``Phi``. With ``J`` sparse (symbolic),
    ``J Phi`` costs its nonzeros times the columns of ``Phi``, far less than differentiating
    the step in as many directions."""
    k1, g1 = f(x, t), jac(x, t) @ phi
    x2, p2 = x + 0.5 * h * k1, phi + 0.5 * h * g1
    k2, g2 = f(x2, t + 0.5 * h), jac(x2, t + 0.5 * h) @ p2
    x3, p3 = x + 0.5 * h * k2, phi + 0.5 * h * g2
    k3, g3 = f(x3, t + 0.5 * h), jac(x3, t + 0.5 * h) @ p3
    x4, p4 = x + h * k3, phi + h * g3
    k4, g4 = f(x4, t + h), jac(x4, t + h) @ p4
    return (
        x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4),
        phi + h / 6 * (g1 + 2 * g2 + 2 * g3 + g4),
    )


def _state_size(rhs) -> int:
    """The state size of ``rhs``, checked to be a CasADi ``Function`` ``(x, t[, p...]) ->
    dx/dt`` with ``x`` a column and ``t`` a scalar."""
    if not isinstance(rhs, ca.Function) or rhs.n_in() < 2 or rhs.n_out() != 1:
        raise ParameterError(
            f"rhs = {type(rhs).__name__}: expected a casadi.Function (x, t[, p...]) -> dx/dt"
        )
    n = rhs.size1_in(0)
    if rhs.size2_in(0) != 1 or rhs.numel_in(1) != 1 or rhs.size_out(0) != (n, 1):
        raise ParameterError(
            f"rhs: expected (x, t[, p...]) -> dx/dt with x a column and t a scalar; got "
            f"inputs {rhs.size_in(0)}, {rhs.size_in(1)} and output {rhs.size_out(0)}"
        )
    return n


def _check_steps(steps) -> int:
    value = check_number("steps", steps, "-", positive=True)
    if value != int(value) or value > 1e6:
        raise ParameterError(f"steps = {steps!r} [-]: expected a whole number up to 1e6")
    return int(value)


def period_map(rhs: ca.Function, steps: int = DEFAULT_STEPS) -> ca.Function:
    """The RK4 period map of ``rhs`` (``(x, t[, p]) -> dx/dt``) and its Jacobian:
    ``(x0, T[, p]) -> (x(T), dx(T)/dx0)``, ``steps`` RK4 steps over ``[0, T]``.

    Extra inputs of ``rhs`` after ``t`` (parameters, constant over the period) are passed
    through; the map is cached per function and step count.
    """
    _state_size(rhs)
    return _period_map(rhs, _check_steps(steps))


@functools.lru_cache(maxsize=64)
def _period_map(rhs: ca.Function, steps: int) -> ca.Function:
    n = rhs.size1_in(0)
    extra = [ca.SX.sym(f"p{i}", rhs.size_in(i)) for i in range(2, rhs.n_in())]
    x, t, h = ca.SX.sym("x", n), ca.SX.sym("t"), ca.SX.sym("h")

    z = ca.vertcat(x, t)
    x_next = rk4_step(lambda xi, ti: rhs(xi, ti, *extra), x, t, h)
    step = ca.Function("rk4", [z, h, *extra], [ca.vertcat(x_next, t + h)])
    chain = step.fold(steps)
    x0, period = ca.MX.sym("x0", n), ca.MX.sym("T")
    pars = [ca.MX.sym(f"p{i}", rhs.size_in(i + 2)) for i in range(len(extra))]
    zT = chain(ca.vertcat(x0, 0), period / steps, *pars)
    xT = zT[:n]
    return ca.Function(
        "period_map",
        [x0, period, *pars],
        [xT, ca.jacobian(xT, x0)],
        ["x0", "T"] + [f"p{i}" for i in range(len(pars))],
        ["xT", "M"],
    )


def periodic_orbit(
    rhs: ca.Function,
    period: float,
    x_guess,
    *,
    steps: int = DEFAULT_STEPS,
    tol: float = 1e-10,
    max_iterations: int = MAX_ITERATIONS,
    parameters=(),
) -> PeriodicOrbit:
    """The periodic orbit of ``x' = rhs(x, t)`` through (near) ``x_guess``, by shooting.

    Parameters
    ----------
    rhs : casadi.Function
        ``(x, t[, p...]) -> dx/dt``, periodic in ``t`` with period ``period``.
    period : float
        Forcing period ``T`` [s].
    x_guess : array_like
        Starting guess of ``x(0)``.
    steps : int
        RK4 steps per period.
    tol : float
        Newton stops when ``|x(T) - x(0)|_inf <= tol (1 + |x(0)|_inf)``.
    max_iterations : int
        Newton iterations at most.
    parameters : sequence
        Values of ``rhs``'s inputs after ``t``.

    Raises
    ------
    NoVerdictError
        Newton did not converge (a :class:`~cabctl.core.errors.SimulationError`): the
        message names the residual and what to try; :func:`shoot` says how the step is
        globalised.
    """
    n = _state_size(rhs)
    T = check_number("period", period, "s", positive=True)
    x = np.array(x_guess, dtype=float).ravel()
    if x.shape != (n,):
        raise ParameterError(f"x_guess: expected {n} numbers (the state), got {x.size}")
    P = period_map(rhs, steps)

    def evaluate(x0, period, p):
        xT, M = P(x0, period, *p)
        return np.asarray(xT, dtype=float).ravel(), np.asarray(M, dtype=float)

    return shoot(evaluate, T, x, tuple(parameters), steps, tol, max_iterations)


def shoot(
    evaluate,
    period: float,
    x_guess: np.ndarray,
    parameters,
    steps: int,
    tol: float = 1e-10,
    max_iterations: int = MAX_ITERATIONS,
) -> PeriodicOrbit:
    """Newton's method on ``r(x0) = x(T) - x(0)`` with a period map ``evaluate(x0, T,
    parameters) -> (x(T), M)`` (module docstring), globalised by a backtracking line
    search; see :func:`periodic_orbit`.

    Each Newton step ``dx`` solves ``(M - I) dx = -r``; the trial ``x0 + s dx`` is accepted
    where its residual is finite and ``|r|_2`` falls by at least ``1e-4 s`` relative
    (Armijo's condition), else ``s`` is halved, down to :data:`MIN_STEP`. A full step that
    lowers the residual costs nothing more than plain Newton (the trial's map and monodromy
    are the next iteration's); a step into a region where the map is not finite (the model
    leaving its domain) or uphill is shortened, never taken. ``max_iterations`` counts the
    Newton steps; all trials together are at most :data:`EVALUATIONS_PER_ITERATION` times
    as many, and one line search more.

    Raises
    ------
    NoVerdictError
        Not converged (its ``reason``, a :class:`~cabctl.floquet.verdict.NoVerdict` of kind
        ``"search failed"``, has the final residual): too many iterations, no step along
        Newton's direction lowers the residual (a local minimum of ``|r|``, or a singular
        ``M - I`` at a fold), or the map is not finite at the guess.
    """
    return answered(
        shoot_requests(period, x_guess, steps, tol, max_iterations),
        lambda x0: evaluate(x0, period, parameters),
    )


def answered(requests, answer):
    """What the generator ``requests`` returns when each request it yields is sent back
    ``answer(request)``: a search run one request at a time (its errors raised as they
    are)."""
    try:
        request = next(requests)
        while True:
            request = requests.send(answer(request))
    except StopIteration as done:
        return done.value


def shoot_requests(
    period: float,
    x_guess: np.ndarray,
    steps: int,
    tol: float = 1e-10,
    max_iterations: int = MAX_ITERATIONS,
):
    """:func:`shoot` as a generator: it yields each ``x0`` whose period map it needs, is
    sent ``(x(T), M)`` for it, and returns the :class:`PeriodicOrbit` (or raises
    :func:`shoot`'s error), so a caller can evaluate the maps of several searches
    together (:func:`answered` runs it one map at a time)."""
    x = np.array(x_guess, dtype=float)
    n, T = x.size, period
    trials = 1 + round(-math.log2(MIN_STEP))  # one whole line search
    evaluations, most = 1, EVALUATIONS_PER_ITERATION * max_iterations + trials
    xT, M = yield x
    r = xT - x
    if not (np.all(np.isfinite(r)) and np.all(np.isfinite(M))):
        _search_failed(
            "periodic orbit: the period map is not finite at the guess (the state leaves "
            "the model's domain within one period); try a guess nearer the orbit",
            math.nan,
        )
    why = ""
    for iteration in range(max_iterations + 1):
        residual = float(np.abs(r).max())
        if residual <= tol * (1.0 + np.abs(x).max()):
            return _orbit(x, T, M, residual, iteration, steps)
        if iteration == max_iterations:
            break
        A = M - np.eye(n)
        try:
            dx = np.linalg.solve(A, -r)
        except np.linalg.LinAlgError:
            dx = np.linalg.lstsq(A, -r, rcond=None)[0]
        norm, s, accepted = float(np.linalg.norm(r)), 1.0, False
        while s >= MIN_STEP and evaluations < most:
            x_try = x + s * dx
            xT_try, M_try = yield x_try
            evaluations += 1
            r_try = xT_try - x_try
            finite = np.all(np.isfinite(r_try)) and np.all(np.isfinite(M_try))
            if finite and np.linalg.norm(r_try) <= (1.0 - 1e-4 * s) * norm:
                x, r, M, accepted = x_try, r_try, M_try, True
                break
            s *= 0.5
        if not accepted:
            why = (
                f" (residual |x(T) - x(0)| = {residual:.3g}: "
                + (
                    f"{most} period maps evaluated"
                    if evaluations >= most
                    else "no step along Newton's direction lowers it"
                )
                + ")"
            )
            break
    residual = float(np.abs(r).max())
    _search_failed(
        f"periodic orbit: Newton's method did not converge in {iteration} "
        + ("iteration" if iteration == 1 else "iterations")
        + (why or f" (residual |x(T) - x(0)| = {residual:.3g})")
        + "; try a guess nearer the orbit (for example the end state of a simulation of a "
        "few periods), more steps, or continue from a nearby forcing where the orbit is known",
        residual,
    )


def _search_failed(message: str, residual: float):
    """Raise the :class:`~cabctl.core.errors.NoVerdictError` of a failed search."""
    raise NoVerdictError(message, NoVerdict(SEARCH_FAILED, message, residual))


def _orbit(x, T, M, residual, iterations, steps) -> PeriodicOrbit:
    mu = np.linalg.eigvals(M)
    order = np.argsort(-np.abs(mu), kind="stable")
    x.setflags(write=False)
    M.setflags(write=False)
    mu = mu[order]
    mu.setflags(write=False)
    return PeriodicOrbit(x, T, M, mu, residual, iterations, steps)


def floquet_multipliers(
    rhs: ca.Function, period: float, x0=None, *, steps: int = DEFAULT_STEPS
) -> np.ndarray:
    """Floquet multipliers of ``x' = rhs(x, t)``, forced with period ``period`` [s].

    With ``x0=None`` the system is taken as linear, ``x' = A(t) x``: the multipliers are
    the eigenvalues of its monodromy matrix (largest modulus first), at no orbit search.
    Otherwise those of the periodic orbit found from ``x0`` (:func:`periodic_orbit`).
    """
    n = _state_size(rhs)
    if x0 is not None:
        return periodic_orbit(rhs, period, x0, steps=steps).multipliers
    T = check_number("period", period, "s", positive=True)
    _, M = period_map(rhs, steps)(np.zeros(n), T)
    return _orbit(np.zeros(n), T, np.asarray(M, dtype=float), 0.0, 0, steps).multipliers
