"""Searches in lock-step: each sees the answers to its own requests, in its own order; the
requests are evaluated together only once every live search has asked; errors reach the
searches that asked."""

from __future__ import annotations

import threading

import pytest

from cabctl.floquet.lockstep import CancelledError, Lockstep, run_in_lockstep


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


def test_an_interrupt_of_the_caller_cancels_the_searches_at_their_next_request():
    """Ctrl-C while the caller waits: it gets the KeyboardInterrupt at once, and the
    searches, which would ask forever, end at their next request by CancelledError (nothing
    goes on computing in the background)."""
    import signal
    import time

    lockstep = Lockstep(_squares, 2)
    ended = []

    def forever():
        try:
            while True:
                lockstep.ask(3)
                time.sleep(0.001)
        except CancelledError:
            ended.append(threading.current_thread())

    main = threading.main_thread().ident  # a real SIGINT, as a terminal sends it
    timer = threading.Timer(0.2, signal.pthread_kill, (main, signal.SIGINT))
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        timer.start()
        with pytest.raises(KeyboardInterrupt):
            run_in_lockstep([forever, forever], lockstep)
    finally:
        signal.signal(signal.SIGINT, previous)
    deadline = time.monotonic() + 5.0
    while len(ended) < 2 and time.monotonic() < deadline:
        time.sleep(0.01)
    assert len(ended) == 2 and lockstep.batches  # both asked, then both were cancelled
    with pytest.raises(CancelledError):
        lockstep.ask(1)  # and so is any request after


def test_more_searches_than_threads_run_a_few_at_a_time_each_with_its_own_answers():
    """Ten searches on three threads: never more than three requests at once, no more
    threads than three, and every search's answers are its own, in order."""
    lockstep = Lockstep(_squares, 3)
    base = threading.active_count()
    seen = []

    def search(k):
        def run():
            seen.append(threading.active_count() - base)
            return [lockstep.ask(10 * k + j) for j in range(k % 4 + 1)]

        return run

    results = run_in_lockstep([search(k) for k in range(10)], lockstep)
    assert results == [[(10 * k + j) ** 2 for j in range(k % 4 + 1)] for k in range(10)]
    assert max(lockstep.batches) <= 3 and max(seen) <= 3
