"""Tasks on a pool: results in order and as they finish, a task's error raised, and an
interrupt that leaves the tasks not started unstarted (threads and processes), with the
library's long runs (a sweep's threads) stopping between runs."""

from __future__ import annotations

import signal
import threading
import time
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor

import pytest

from cabctl.core.tasks import Tasks


def square(x):
    return x * x


def slow_square(x):
    time.sleep(0.05 * (3 - x))  # the first finishes last
    return x * x


def failing(x):
    if x == 2:
        raise ValueError("task 2 failed")
    return x


def marked(item):
    """A slow task that leaves a file as it starts (item: folder, index)."""
    folder, i = item
    (folder / f"started-{i}").touch()
    time.sleep(0.2)
    return i


POOLS = {"threads": ThreadPoolExecutor, "processes": ProcessPoolExecutor}


@pytest.mark.parametrize("kind", POOLS)
def test_results_in_order_and_finished_in_completion_order(kind):
    with Tasks(POOLS[kind](max_workers=2), square, range(5)) as tasks:
        assert tasks.results() == [0, 1, 4, 9, 16]
    with Tasks(ThreadPoolExecutor(max_workers=3), slow_square, range(3)) as tasks:
        order = [i for i, _ in tasks.finished()]
    assert order == [2, 1, 0]


def test_a_tasks_error_is_raised_from_the_results():
    with pytest.raises(ValueError, match="task 2 failed"):
        with Tasks(ThreadPoolExecutor(max_workers=2), failing, range(5)) as tasks:
            tasks.results()
    assert tasks.cancelled.is_set()


@pytest.mark.parametrize("kind", POOLS)
def test_leaving_by_an_interrupt_starts_no_more_tasks(tmp_path, kind):
    """KeyboardInterrupt at the first result of 40 slow tasks on two workers: raised at
    once, ``cancelled`` set, and only the tasks done before it, running or handed to a worker
    process's queue (two, and three more) ever start -- at most ten under load, measured 5-7;
    the pool's own ``with`` would run all 40."""
    items = [(tmp_path, i) for i in range(40)]
    start = time.monotonic()
    with pytest.raises(KeyboardInterrupt):
        with Tasks(POOLS[kind](max_workers=2), marked, items) as tasks:
            for _ in tasks.finished():
                raise KeyboardInterrupt
    assert tasks.cancelled.is_set() and time.monotonic() - start < 5.0
    time.sleep(1.0)  # what was running has ended by now
    started = len(list(tmp_path.glob("started-*")))
    assert 1 <= started <= 10, started  # those done, two running, three in the queue


@pytest.mark.slow
def test_an_interrupted_sweep_stops_its_threads_between_runs():
    """A real SIGINT while a long sweep's threads run (one run after another, no lanes):
    the KeyboardInterrupt comes out of ``sweep`` and its threads end within a run or two,
    not after the thousands of runs left (10 s runs, tens of milliseconds each)."""
    from cabctl import CabParams
    from cabctl.excitation import Sine
    from cabctl.sim.batch import sweep
    from controllers import SkyhookOnOff

    cab = CabParams.default()
    sine = Sine(amplitude_m=0.005, frequency_hz=0.9, pattern="torsion")
    laws = [SkyhookOnOff(k_sky=1000.0 + i) for i in range(4000)]
    sweep(cab, sine, laws[:2], t_end=1.0, lanes=False)  # the library, built beforehand
    before = threading.active_count()
    main = threading.main_thread().ident

    def interrupt_once_running():
        deadline = time.monotonic() + 60.0
        while threading.active_count() < before + 3 and time.monotonic() < deadline:
            time.sleep(0.01)  # this thread and the sweep's two
        time.sleep(0.3)
        signal.pthread_kill(main, signal.SIGINT)

    watcher = threading.Thread(target=interrupt_once_running, daemon=True)
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        watcher.start()
        with pytest.raises(KeyboardInterrupt):
            sweep(cab, sine, laws, t_end=10.0, lanes=False, threads=2)
    finally:
        signal.signal(signal.SIGINT, previous)
    deadline = time.monotonic() + 3.0
    while threading.active_count() > before and time.monotonic() < deadline:
        time.sleep(0.01)
    assert threading.active_count() <= before
