"""The evidence that a response is not periodic, on stroboscopic samples of known kind."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cabctl.floquet.verdict import (
    LINE_SHARE,
    PERIODIC_SPREAD,
    RETURN_TOLERANCE,
    NoVerdict,
    recurrence,
)

N = 64  # samples, as the cab's search takes them
AMPLITUDE = np.array([0.02, 0.5])  # two states of unlike size: [m] and [m/s]


def samples(values):
    """Samples of one shape (N,) in both states, each at its amplitude's scale."""
    v = np.asarray(values, dtype=float)
    return np.column_stack([AMPLITUDE[0] * v, AMPLITUDE[1] * v])


def test_samples_of_a_periodic_response_are_periodic():
    """A fixed point, with round-off: spread 1e-15 of the amplitude, far below
    PERIODIC_SPREAD."""
    x = samples(0.3 + 1e-15 * np.random.default_rng(1).standard_normal(N))
    r = recurrence(x, AMPLITUDE)
    assert r.spread < PERIODIC_SPREAD and r.kind == "periodic"


def test_samples_still_settling_to_a_periodic_response_are_periodic():
    """A transient decaying by 0.8 a period: the spread is large, but the changes shrink
    from one end to the other by 0.8^48, far more than tenfold."""
    x = samples(0.3 + 0.5 * 0.8 ** np.arange(N) * np.cos(2.0 * np.arange(N)))
    r = recurrence(x, AMPLITUDE)
    assert r.spread > 0.1 and r.converging and r.kind == "periodic"


def test_a_period_three_response_is_subharmonic_with_its_lag():
    x = samples(np.tile([0.1, -0.4, 0.25], N // 3 + 1)[:N])
    r = recurrence(x, AMPLITUDE)
    assert r.kind == "subharmonic" and r.return_lag == 3
    assert r.closest_return <= RETURN_TOLERANCE
    assert r.line_frequency == pytest.approx(1 / 3, abs=1 / N)  # a line at f / 3


def test_a_response_still_settling_to_period_two_is_subharmonic():
    """x_n = 0.2 + (-1)^n (0.3 + 0.2 0.9^n): lag-2 differences of 0.04 at the start, far
    above RETURN_TOLERANCE, but shrinking by 0.9^48 over the samples."""
    n = np.arange(N)
    r = recurrence(samples(0.2 + (-1.0) ** n * (0.3 + 0.2 * 0.9**n)), AMPLITUDE)
    assert r.closest_return > RETURN_TOLERANCE and r.returning
    assert r.kind == "subharmonic" and r.return_lag == 2


def test_a_quasi_periodic_response_has_its_incommensurate_line_and_no_return():
    """Samples of a torus: a secondary oscillation at the golden ratio's fraction of the
    forcing frequency, nu = 0.382 (never a whole number of periods), with a harmonic.
    Its line is found to the spectrum's resolution (1/N); lag-k returns are
    |2 sin(pi nu k)| of the amplitude at best (0.23 at k = 8), far from a return."""
    nu = (3 - math.sqrt(5)) / 2
    n = np.arange(N)
    x = samples(0.5 * np.cos(2 * math.pi * nu * n) + 0.1 * np.cos(4 * math.pi * nu * n + 1.0))
    r = recurrence(x, AMPLITUDE)
    assert r.kind == "quasi-periodic" and r.line_share >= LINE_SHARE
    assert r.line_frequency == pytest.approx(nu, abs=1 / N)
    assert r.closest_return > 0.1 and r.spread > 0.5


def test_a_chaotic_response_is_irregular():
    """The logistic map at r = 4 (chaotic, a broadband spectrum): its three strongest lines
    hold well under LINE_SHARE of the variance."""
    v = [0.2]
    for _ in range(N - 1):
        v.append(4 * v[-1] * (1 - v[-1]))
    r = recurrence(samples(v), AMPLITUDE)
    assert r.kind == "irregular" and r.line_share < LINE_SHARE
    assert r.closest_return > 0.1


def test_a_state_that_does_not_move_is_not_evidence():
    """The roll of a symmetric cab under heave: round-off (1e-17) in a state of no
    amplitude is scaled by the floor (1e-6 of the largest amplitude), not by its own."""
    x = np.column_stack([np.full(N, 0.01), 1e-17 * np.random.default_rng(2).standard_normal(N)])
    assert recurrence(x, [0.02, 0.0]).kind == "periodic"


def test_too_few_samples_are_refused_and_a_reason_is_json_ready():
    with pytest.raises(ValueError, match="expected at least 16 periods, got 5"):
        recurrence(np.zeros((5, 2)), AMPLITUDE)
    r = recurrence(samples(np.tile([0.1, -0.4], N // 2)), AMPLITUDE)
    doc = NoVerdict("subharmonic", "why", 0.5, r).to_dict()
    assert doc["evidence"]["kind"] == "subharmonic" and doc["evidence"]["return_lag"] == 2
    assert NoVerdict("diverged", "why").to_dict()["residual"] is None
