"""The searches (:mod:`cabctl.design.search`) against known optima: grid refinement and
bounded Brent on closed-form objectives (quadratics, a kink), binding and infeasible
constraints, ties, skipped points, and their input checks.

Every objective here has its minimiser in closed form, so the tolerance is the search's own
resolution: the final grid spacing of :func:`refine_search` (the last round brackets the
minimiser by one spacing on each side), Brent's ``xatol`` for :func:`brent_search`."""

from __future__ import annotations

import numpy as np
import pytest

from cabctl import ParameterError
from cabctl.design.search import NoValidPointError, brent_search, refine_search


def quadratic(centre, margin_of=None):
    """A batch objective ``sum (x - centre)^2`` and a margin (default: always feasible)."""
    centre = np.asarray(centre, float)

    def evaluate(X):
        f = np.sum((X - centre) ** 2, axis=1)
        m = np.full(len(X), -1.0) if margin_of is None else margin_of(X)
        return f, m

    return evaluate


@pytest.mark.parametrize("centre", [0.3137, 0.0, 0.9999])
def test_refine_finds_a_known_minimum_within_its_final_spacing(centre):
    """Unconstrained quadratic on [0, 1]: the answer lies within the final spacing of the
    true minimiser (the last round brackets it by one spacing on each side), also at the
    bounds."""
    trace = refine_search(quadratic([centre]), [0.0], [1.0], points=11, rounds=6)
    assert trace.spacing[0] == pytest.approx(0.1 / 64)
    assert abs(trace.points[trace.best, 0] - centre) <= trace.spacing[0]
    assert trace.feasible[trace.best]


def test_refine_in_two_dimensions_and_on_a_kink():
    """A kinked objective |x - a| + 2 |y - b| (no gradient at the optimum) in 2-D: within
    the final spacing in each coordinate."""

    def evaluate(X):
        return np.abs(X[:, 0] - 0.61) + 2 * np.abs(X[:, 1] - 1.7), np.full(len(X), -1.0)

    trace = refine_search(evaluate, [0.0, 1.0], [1.0, 3.0], points=7, rounds=5)
    best = trace.points[trace.best]
    assert np.all(np.abs(best - [0.61, 1.7]) <= trace.spacing)


def test_a_binding_constraint_moves_the_optimum_to_its_edge():
    """Minimum at 0.3, feasible only for x >= 0.6: the answer is feasible and within the
    final spacing of the edge, for both searches."""

    def margin(X):
        return (0.6 - X[:, 0]) / 0.6

    evaluate = quadratic([0.3], margin)
    trace = refine_search(evaluate, [0.0], [1.0], points=11, rounds=6)
    x = trace.points[trace.best, 0]
    assert trace.feasible[trace.best] and 0.6 <= x <= 0.6 + trace.spacing[0]
    trace = brent_search(evaluate, 0.0, 1.0, points=11, xatol=1e-4)
    x = trace.points[trace.best, 0]
    assert trace.feasible[trace.best] and 0.6 <= x <= 0.6 + 2e-4


def test_brent_finds_a_known_minimum_to_its_tolerance():
    trace = brent_search(quadratic([0.4321]), 0.0, 1.0, points=11, xatol=1e-5)
    assert abs(trace.points[trace.best, 0] - 0.4321) < 1e-4
    assert len(trace) < 11 + 25  # the grid and a few Brent steps
    assert np.all(trace.stage[:11] == 0) and np.all(trace.stage[11:] == 1)


def test_no_feasible_point_gives_the_least_violating_one():
    """Feasible nowhere (x >= 2 on [0, 1]): not a silent answer -- the trace's best is
    infeasible, and it is the point of least violation."""

    def margin(X):
        return (2.0 - X[:, 0]) / 2.0

    for trace in (
        refine_search(quadratic([0.3], margin), [0.0], [1.0], points=5, rounds=3),
        brent_search(quadratic([0.3], margin), 0.0, 1.0, points=5, xatol=1e-3),
    ):
        assert not trace.feasible.any()
        assert trace.points[trace.best, 0] == pytest.approx(1.0, abs=1e-3)


def test_a_failed_evaluation_is_never_the_answer():
    """NaN objective (a diverged run) counts as infeasible whatever its margin says."""

    def evaluate(X):
        f = (X[:, 0] - 0.5) ** 2
        return np.where(np.isclose(X[:, 0], 0.5), np.nan, f), np.full(len(X), -1.0)

    trace = refine_search(evaluate, [0.0], [1.0], points=11, rounds=2)
    failed = np.isnan(trace.objective)
    assert failed.any() and np.all(trace.margin[failed] == np.inf)
    assert not failed[trace.best] and trace.feasible[trace.best]


def test_ties_go_to_the_default_and_invalid_points_are_skipped():
    """A flat objective: the answer is the grid point nearest the default. Points that
    ``valid`` rejects are never evaluated."""
    calls = []

    def evaluate(X):
        calls.append(X.copy())
        return np.zeros(len(X)), np.full(len(X), -1.0)

    trace = refine_search(
        evaluate,
        [0.0, 0.0],
        [1.0, 1.0],
        points=5,
        rounds=2,
        default=[0.74, 0.26],
        valid=lambda X: X[:, 1] <= X[:, 0],
    )
    assert np.allclose(trace.points[trace.best], [0.75, 0.25])
    evaluated = np.vstack(calls)
    assert np.all(evaluated[:, 1] <= evaluated[:, 0])
    assert len(evaluated) == len(trace) == len({tuple(x) for x in evaluated})  # no repeats


def test_brent_skips_invalid_points_as_infeasible():
    """Minimum at 0.45, points above 0.5 invalid: the grid and Brent never evaluate one,
    and the answer is the minimiser within the tolerance."""
    calls = []

    def evaluate(X):
        calls.append(X.copy())
        return quadratic([0.45])(X)

    trace = brent_search(evaluate, 0.0, 1.0, points=11, xatol=1e-5, valid=lambda X: X[:, 0] <= 0.5)
    assert np.all(np.vstack(calls)[:, 0] <= 0.5)
    assert abs(trace.points[trace.best, 0] - 0.45) < 1e-4


def test_nothing_valid_is_an_error_not_an_empty_answer():
    def nothing(X):
        return np.zeros(len(X), dtype=bool)

    with pytest.raises(NoValidPointError, match="no valid point on the coarse grid"):
        refine_search(quadratic([0.5]), [0.0], [1.0], points=5, rounds=1, valid=nothing)
    with pytest.raises(NoValidPointError, match="no valid point on the coarse grid"):
        brent_search(quadratic([0.5]), 0.0, 1.0, points=5, xatol=1e-3, valid=nothing)


BAD_INPUT = {
    "reversed bounds": (
        lambda: refine_search(quadratic([0.5]), [1.0], [0.0], 5, 1),
        r"lows\[0\] = 1 > highs\[0\] = 0: reversed bounds",
    ),
    "infinite bound": (
        lambda: refine_search(quadratic([0.5]), [0.0], [np.inf], 5, 1),
        r"highs\[0\] = inf \[-\]: must be finite",
    ),
    "bounds of unequal length": (
        lambda: refine_search(quadratic([0.5, 0.5]), [0.0, 0.0], [1.0], 5, 1),
        r"lows, highs: 2 and 1 bounds; expected one pair per parameter",
    ),
    "one grid point": (
        lambda: refine_search(quadratic([0.5]), [0.0], [1.0], 1, 1),
        r"points = 1 \[-\]: expected a whole number >= 2",
    ),
    "negative rounds": (
        lambda: refine_search(quadratic([0.5]), [0.0], [1.0], 5, -1),
        r"rounds = -1 \[-\]: expected a whole number >= 0",
    ),
    "brent on two grid points": (
        lambda: brent_search(quadratic([0.5]), 0.0, 1.0, 2, 1e-3),
        r"points = 2 \[-\]: expected a whole number >= 3",
    ),
    "brent without tolerance": (
        lambda: brent_search(quadratic([0.5]), 0.0, 1.0, 5, 0.0),
        r"xatol = 0\.0 \[-\]: must be positive",
    ),
}


@pytest.mark.parametrize(("call", "match"), BAD_INPUT.values(), ids=BAD_INPUT.keys())
def test_bad_input_names_the_argument_and_value(call, match):
    with pytest.raises(ParameterError, match=match):
        call()
