"""Tasks on a pool of threads or processes that an interrupt stops at once.

``with ThreadPoolExecutor(...) as pool`` shuts the pool down on leaving the block by
waiting for every task submitted, so a Ctrl-C during a sweep of thousands of runs waits
for all of them. :class:`Tasks` submits the work, hands the results back as they finish,
and, when its block is left by an exception (``KeyboardInterrupt`` included), cancels
every task not yet started -- by hand, since a process pool cancels its queue only if it
is still alive when its manager thread looks -- and shuts the pool down waiting only for
what is running: one task's time at most. A task that runs long in a thread may watch
:attr:`Tasks.cancelled` to end sooner.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Executor, wait

__all__ = ["Tasks"]


class Tasks:
    """``function(item)`` of every item on ``pool``, as a ``with`` block (module docstring).

    Parameters
    ----------
    pool : concurrent.futures.Executor
        Where the tasks run; shut down on leaving the block.
    function : callable
        The task (module level for a process pool: it travels by reference).
    items : sequence
        One task each.
    cancelled : threading.Event, optional
        The event :attr:`cancelled` is (set as the block is left by an exception), for
        tasks defined before the block that watch it; default a new one.
    """

    def __init__(
        self,
        pool: Executor,
        function: Callable,
        items: Sequence,
        cancelled: threading.Event | None = None,
    ):
        self.pool, self.function, self.items = pool, function, items
        self.cancelled = threading.Event() if cancelled is None else cancelled
        self._pending: dict = {}

    def __enter__(self) -> Tasks:
        try:
            self._pending = {
                self.pool.submit(self.function, x): i for i, x in enumerate(self.items)
            }
        except BaseException:
            self._cancel()
            raise
        return self

    def finished(self) -> Iterator[tuple[int, object]]:
        """``(index, result)`` of each task as it finishes, in completion order; a task's
        exception is raised here."""
        while self._pending:
            done, _ = wait(self._pending, return_when=FIRST_COMPLETED)
            for future in done:
                yield self._pending.pop(future), future.result()

    def results(self) -> list:
        """Every task's result, in the order of the items."""
        out: list = [None] * len(self.items)
        for i, result in self.finished():
            out[i] = result
        return out

    def _cancel(self) -> None:
        self.cancelled.set()
        for future in self._pending:
            future.cancel()
        # waiting here for what runs (one task's time) while the pool is alive, not at the
        # interpreter's exit for a pool already collected: that exit path once hung
        self.pool.shutdown(wait=True, cancel_futures=True)

    def __exit__(self, kind, value, traceback) -> None:
        if kind is not None:
            self._cancel()
        else:
            self.pool.shutdown(wait=True)
