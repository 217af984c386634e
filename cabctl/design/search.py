"""Searches for the best feasible point of a box: grid refinement and bounded Brent.

Both are pure functions over a batch evaluator ``evaluate(X) -> (objective, margin)``: for
an array of points ``X`` of shape (m, d) it returns the objective of each (to minimise;
NaN for a failed evaluation) and its constraint margin (feasible where ``<= 0``, +inf
where the constraints could not be decided). They know nothing of what is evaluated
(:func:`cabctl.design.tune.tune` evaluates damper laws on a cab).

- :func:`refine_search`: a coarse grid over the box, then rounds of grid refinement: each
  round evaluates the 3^d grid at half the previous spacing around the best point so far,
  so the spacing after ``r`` rounds is the coarse one over 2^r. It needs no gradient and
  no smoothness, it handles the constraints as a filter (only feasible points can be the
  answer; a bound constraint's edge is approached within the final spacing), and each
  round is one batch.
- :func:`brent_search` (one parameter): the same coarse grid, then
  :func:`scipy.optimize.minimize_scalar` (bounded Brent) within the two grid cells around
  the best point, whose ends are first moved to the constraint's edge where a neighbour is
  infeasible (:func:`scipy.optimize.brentq` on the margin); one evaluation at a time after
  the grid, so fewer on a smooth objective but no batches.

Both answer with the best *feasible* point evaluated (ties: the one nearest ``default``,
then the first evaluated); with none, the least violating one. A point is never evaluated
twice, and points that ``valid`` rejects are never evaluated. Nothing is random.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq, minimize_scalar

from cabctl.core.errors import ParameterError
from cabctl.core.validation import check_number


class NoValidPointError(ParameterError):
    """No point of the coarse grid passed ``valid``: nothing was evaluated."""


@dataclass(frozen=True, eq=False)
class Trace:
    """Every point a search evaluated, in order.

    Attributes
    ----------
    points : ndarray, shape (n, d)
        The parameters of each point [their units].
    objective : ndarray (n)
        The objective [its unit].
    margin : ndarray (n)
        The constraint margin [-]: feasible where ``<= 0``; +inf for a point whose
        objective is not finite or whose constraints could not be decided.
    stage : ndarray of int (n)
        0 for the coarse grid, 1, 2, ... for the refinement round (or the order of the
        Brent and edge evaluations, all 1).
    best : int
        Index of the answer: the best feasible point, or the least violating one.
    spacing : ndarray (d)
        The final grid spacing of each parameter [their units] (the coarse one without
        refinement rounds; Brent's ``xatol`` for :func:`brent_search`).
    """

    points: np.ndarray
    objective: np.ndarray
    margin: np.ndarray
    stage: np.ndarray
    best: int
    spacing: np.ndarray

    @property
    def feasible(self) -> np.ndarray:
        """Where the constraints hold."""
        return self.margin <= 0.0

    def __len__(self) -> int:
        return len(self.objective)


def _rank(objective: np.ndarray, margin: np.ndarray, distance: np.ndarray) -> int:
    """Index of the best point: feasible first (then the least objective), else the least
    margin; ties go to the point nearest the default, then to the first evaluated."""
    infeasible = ~(margin <= 0.0)
    order = np.lexsort(
        (
            np.arange(len(objective)),
            distance,
            np.where(infeasible, 0.0, np.nan_to_num(objective, nan=np.inf)),
            np.where(infeasible, np.nan_to_num(margin, nan=np.inf), 0.0),
            infeasible,
        )
    )
    return int(order[0])


class _Evaluator:
    """Caches the evaluations of a batch function ``evaluate(X) -> (objective, margin)``
    by point, keeps them in order with their stage, and skips invalid points."""

    def __init__(self, evaluate, lows, highs, default=None, valid=None):
        self.evaluate = evaluate
        self.lows, self.highs = np.asarray(lows, float), np.asarray(highs, float)
        self.span = np.where(self.highs > self.lows, self.highs - self.lows, 1.0)
        self.default = None if default is None else np.asarray(default, float)
        self.valid = valid
        self.index: dict[tuple, int] = {}
        self.points: list[np.ndarray] = []
        self.objective: list[float] = []
        self.margin: list[float] = []
        self.stage: list[int] = []

    def key(self, x) -> tuple:
        return tuple(np.round((np.asarray(x, float) - self.lows) / self.span, 9))

    def __call__(self, X, stage: int) -> list[int]:
        """Evaluate the new valid points of ``X`` (in the bounds) as one batch; the indices
        of all the valid points of ``X``."""
        X = np.clip(np.atleast_2d(np.asarray(X, float)), self.lows, self.highs)
        if self.valid is not None:
            X = X[np.asarray(self.valid(X), dtype=bool)]
        new, seen = [], set()
        for x in X:
            k = self.key(x)
            if k not in self.index and k not in seen:
                seen.add(k)
                new.append(x)
        if new:
            objective, margin = self.evaluate(np.array(new))
            for x, f, m in zip(new, objective, margin, strict=True):
                self.index[self.key(x)] = len(self.points)
                self.points.append(np.array(x))
                self.objective.append(float(f))
                self.margin.append(float(m) if np.isfinite(f) else math.inf)
                self.stage.append(stage)
        return [self.index[self.key(x)] for x in X]

    def best(self) -> int:
        P = np.array(self.points)
        if self.default is None:
            distance = np.zeros(len(P))
        else:
            distance = np.linalg.norm((P - self.default) / self.span, axis=1)
        return _rank(np.array(self.objective), np.array(self.margin), distance)

    def trace(self, spacing) -> Trace:
        return Trace(
            points=np.array(self.points),
            objective=np.array(self.objective),
            margin=np.array(self.margin),
            stage=np.array(self.stage),
            best=self.best(),
            spacing=np.asarray(spacing, float),
        )


def _coarse_grid(lows, highs, points: int) -> tuple[np.ndarray, np.ndarray]:
    """The full grid of ``points`` per parameter, and its spacing."""
    axes = [np.linspace(lo, hi, points) for lo, hi in zip(lows, highs, strict=True)]
    spacing = (np.asarray(highs) - np.asarray(lows)) / (points - 1)
    grid = np.array(np.meshgrid(*axes, indexing="ij")).reshape(len(axes), -1).T
    return grid, spacing


def _check_box(lows, highs) -> tuple[np.ndarray, np.ndarray]:
    """The bounds as float arrays: finite, one pair per parameter, ``low <= high``."""
    lows = [check_number(f"lows[{i}]", v, "-") for i, v in enumerate(np.ravel(lows))]
    highs = [check_number(f"highs[{i}]", v, "-") for i, v in enumerate(np.ravel(highs))]
    if not lows or len(lows) != len(highs):
        raise ParameterError(
            f"lows, highs: {len(lows)} and {len(highs)} bounds; expected one pair per parameter"
        )
    for i, (low, high) in enumerate(zip(lows, highs, strict=True)):
        if low > high:
            raise ParameterError(f"lows[{i}] = {low:g} > highs[{i}] = {high:g}: reversed bounds")
    return np.array(lows), np.array(highs)


def _check_points(points, least: int) -> int:
    if isinstance(points, bool) or not isinstance(points, int | np.integer) or points < least:
        raise ParameterError(f"points = {points!r} [-]: expected a whole number >= {least}")
    return int(points)


def refine_search(
    evaluate: Callable,
    lows: Sequence[float],
    highs: Sequence[float],
    points: int,
    rounds: int,
    *,
    default=None,
    valid: Callable | None = None,
) -> Trace:
    """Coarse grid, then grid refinement around the best point, each round one batch.

    Round ``r`` evaluates the 3^d points ``x* + {-1, 0, 1} h_r`` (clipped to the bounds),
    ``x*`` the best point so far (the best feasible, else the least violating) and ``h_r``
    the coarse spacing over ``2^r``. Points evaluated before are not evaluated again.

    Parameters
    ----------
    evaluate : callable
        ``evaluate(X) -> (objective, margin)`` for an array of points ``X`` (m, d): the
        objective (to minimise; NaN for a failed evaluation) and the constraint margin
        (feasible where ``<= 0``).
    lows, highs : sequence of float
        Bounds of each parameter [its unit].
    points : int
        Coarse grid points per parameter (>= 2).
    rounds : int
        Refinement rounds (0: the coarse grid alone).
    default : sequence of float, optional
        Ties between equal objectives go to the point nearest it.
    valid : callable, optional
        ``valid(X) -> bool array``: points to evaluate at all (the others are skipped).

    Returns
    -------
    Trace

    Raises
    ------
    ParameterError
        Bounds that are not finite or reversed, fewer than 2 points, negative rounds;
        :class:`NoValidPointError` where ``valid`` rejects the whole coarse grid.
    """
    lows, highs = _check_box(lows, highs)
    points = _check_points(points, 2)
    if isinstance(rounds, bool) or not isinstance(rounds, int | np.integer) or rounds < 0:
        raise ParameterError(f"rounds = {rounds!r} [-]: expected a whole number >= 0")
    ev = _Evaluator(evaluate, lows, highs, default, valid)
    grid, spacing = _coarse_grid(lows, highs, points)
    ev(grid, 0)
    if not ev.points:
        raise NoValidPointError("no valid point on the coarse grid (nothing was evaluated)")
    h = spacing
    d = len(lows)
    offsets = np.array(np.meshgrid(*([(-1.0, 0.0, 1.0)] * d), indexing="ij")).reshape(d, -1).T
    for r in range(1, rounds + 1):
        h = spacing / 2**r
        centre = ev.points[ev.best()]
        ev(centre + offsets * h, r)
    return ev.trace(h if rounds else spacing)


def brent_search(
    evaluate: Callable,
    low: float,
    high: float,
    points: int,
    xatol: float,
    *,
    default: float | None = None,
    valid: Callable | None = None,
) -> Trace:
    """Coarse grid, then bounded Brent within the two cells around the best grid point.

    Where a neighbour of the best feasible grid point is infeasible, the bracket's end on
    that side is first moved to the constraint's edge (:func:`scipy.optimize.brentq` on the
    margin, to ``xatol``); Brent's method (:func:`scipy.optimize.minimize_scalar`, bounded)
    then minimises the objective, penalised outside the constraints, in the bracket. With
    no feasible grid point, it minimises the margin instead. One parameter only.

    Parameters
    ----------
    evaluate : callable
        As :func:`refine_search` (called with one point at a time after the grid).
    low, high : float
        Bounds [the parameter's unit].
    points : int
        Coarse grid points (>= 3).
    xatol : float
        Absolute tolerance of the edge and of Brent's method [the parameter's unit].
    default : float, optional
        As :func:`refine_search`.
    valid : callable, optional
        As :func:`refine_search`; Brent's method treats a rejected point as infeasible.

    Returns
    -------
    Trace

    Raises
    ------
    ParameterError
        As :func:`refine_search`, fewer than 3 points, or ``xatol`` not positive.
    """
    (low,), (high,) = _check_box([low], [high])
    low, high = float(low), float(high)
    points = _check_points(points, 3)
    xatol = check_number("xatol", xatol, "-", positive=True)
    ev = _Evaluator(evaluate, [low], [high], None if default is None else [default], valid)
    grid, (h,) = _coarse_grid([low], [high], points)
    ev(grid, 0)
    if not ev.points:
        raise NoValidPointError("no valid point on the coarse grid (nothing was evaluated)")
    best = ev.best()
    x_best = float(ev.points[best][0])

    def at(x: float) -> tuple[float, float]:
        index = ev([[x]], 1)
        if not index:  # rejected by valid
            return math.nan, math.inf
        return ev.objective[index[0]], ev.margin[index[0]]

    def margin_of(x: float) -> float:
        m = at(x)[1]
        return m if math.isfinite(m) else 1e6

    feasible = ev.margin[best] <= 0.0
    ends = [max(low, x_best - h), min(high, x_best + h)]
    if feasible:
        for side, end in enumerate(ends):
            if end != x_best and not margin_of(end) <= 0.0:
                ends[side] = brentq(margin_of, x_best, end, xtol=xatol)

        def objective(x: float) -> float:
            f, m = at(x)
            if not math.isfinite(f):
                return 1e6
            return f if m <= 0.0 else f + (abs(f) + 1.0) * (1.0 + m)

    else:

        def objective(x: float) -> float:
            return margin_of(x)

    if ends[1] > ends[0]:
        minimize_scalar(objective, bounds=tuple(ends), method="bounded", options={"xatol": xatol})
    return ev.trace([xatol])


__all__ = ["NoValidPointError", "Trace", "brent_search", "refine_search"]
