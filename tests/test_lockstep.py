"""Searches in lock-step: each sees the answers to its own requests, in its own order; the
requests are evaluated together only once every live search has asked; errors reach the
searches that asked."""

from __future__ import annotations

import threading

import pytest

from cabctl.floquet.lockstep import Lockstep, run_in_lockstep


def _squares(payloads):
    return [p * p for p in payloads]


def test_each_search_gets_its_own_answers_in_order_and_the_batches_hold_every_live_search():
    """Three searches of 4, 2 and 3 requests: the first batches hold all three, then two,
    then one, as searches end; every answer is the evaluation of its own request."""
    lockstep = Lockstep(_squares, 3)
    lengths = (4, 2, 3)

    def search(i):
        return [lockstep.ask(10 * i + j) for j in range(lengths[i])]

    got = run_in_lockstep([lambda i=i: search(i) for i in range(3)], lockstep)
    assert got == [[(10 * i + j) ** 2 for j in range(n)] for i, n in enumerate(lengths)]
    assert lockstep.batches == [3, 3, 2, 1]


def test_a_search_that_leaves_early_does_not_hold_up_the_others():
    """One search asks nothing (it ends at once), another asks twice: its batches are of
    one, not waiting for the first."""
    lockstep = Lockstep(_squares, 2)
    got = run_in_lockstep([lambda: "none", lambda: [lockstep.ask(2), lockstep.ask(3)]], lockstep)
    assert got == ["none", [4, 9]] and lockstep.batches == [1, 1]


def test_an_error_of_the_evaluation_reaches_every_search_that_asked():
    def evaluate(payloads):
        raise ValueError(f"bad batch {payloads}")

    lockstep = Lockstep(evaluate, 2)
    with pytest.raises(ValueError, match="bad batch"):
        run_in_lockstep([lambda: lockstep.ask(1), lambda: lockstep.ask(2)], lockstep)


def test_an_error_of_a_search_is_raised_after_every_search_has_ended():
    lockstep = Lockstep(_squares, 2)
    done = threading.Event()

    def failing():
        raise RuntimeError("search failed")

    def asking():
        value = lockstep.ask(5)
        done.set()
        return value

    with pytest.raises(RuntimeError, match="search failed"):
        run_in_lockstep([failing, asking], lockstep)
    assert done.is_set()


def test_a_wrong_number_of_answers_is_an_error():
    lockstep = Lockstep(lambda payloads: [], 1)
    with pytest.raises(RuntimeError, match="0 answers to 1 requests"):
        run_in_lockstep([lambda: lockstep.ask(1)], lockstep)
