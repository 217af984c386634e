"""Several searches in lock-step: each runs as written, in a thread, and the evaluations
they ask for are made together, once every search still running has asked.

A continuation (or any search) is a loop whose every step waits for one expensive
evaluation -- a period map -- and whose next request depends on the last answer, so one
search cannot fill the processor's vector lanes. Several independent ones can:
:func:`run_in_lockstep` runs each search's unchanged code in a thread (a bounded number
of them, each taking the next search when its last one ends); a search asks through
:meth:`Lockstep.ask`, which blocks; when every live search is waiting, the
thread that asked last evaluates all the pending requests in one call of ``evaluate``
(vector lanes) and wakes the others. ``evaluate`` runs in one thread at a time, and
each search sees the answers to its own requests in its own order, so the results do not
depend on how the threads are scheduled (between requests the searches run as threads
do: each on its own objects).
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Sequence

__all__ = ["CancelledError", "Lockstep", "run_in_lockstep"]


class CancelledError(Exception):
    """The searches of a :class:`Lockstep` were cancelled (by an interrupt of the caller
    of :func:`run_in_lockstep`); raised in each search at its next request."""


class _Request:
    __slots__ = ("answer", "done", "error", "payload")

    def __init__(self, payload):
        self.payload, self.done, self.answer, self.error = payload, False, None, None


class Lockstep:
    """The meeting point of ``live`` searches (module docstring).

    Parameters
    ----------
    evaluate : callable
        ``evaluate(payloads) -> answers``: the answers to a list of requests, in order.
    live : int
        Searches taking part at once (:func:`run_in_lockstep`: its threads); each calls
        :meth:`leave` when it ends.
    """

    def __init__(self, evaluate: Callable[[list], Sequence], live: int):
        self._evaluate, self._live = evaluate, int(live)
        self._pending: list[_Request] = []
        self._turn = threading.Condition()
        self._cancelled: BaseException | None = None
        self.batches: list[int] = []  # requests per evaluation, in order
        self.at_once = int(live)  # as made: the threads of run_in_lockstep

    def cancel(self, reason: BaseException) -> None:
        """End the searches: every request waiting, and every one asked from now on, raises
        :class:`CancelledError` (from ``reason``) instead of being evaluated."""
        with self._turn:
            self._cancelled = reason
            for r in self._pending:
                r.error, r.done = CancelledError(reason), True
            self._pending = []
            self._turn.notify_all()

    def ask(self, payload):
        """The answer to ``payload``, once every live search has asked (blocks).

        Raises
        ------
        CancelledError
            The searches were cancelled (:meth:`cancel`)."""
        request = _Request(payload)
        with self._turn:
            if self._cancelled is not None:
                raise CancelledError(self._cancelled)
            self._pending.append(request)
            while not request.done:
                if len(self._pending) >= self._live:
                    self._run()
                else:
                    self._turn.wait()
        if request.error is not None:
            raise request.error
        return request.answer

    def leave(self) -> None:
        """A search has ended: the others no longer wait for it."""
        with self._turn:
            self._live -= 1
            if self._pending and len(self._pending) >= self._live:
                self._run()

    def _run(self) -> None:
        """Evaluate every pending request (the caller holds the lock) and wake their
        searches; an error of ``evaluate`` is raised in each of them."""
        batch, self._pending = self._pending, []
        self.batches.append(len(batch))
        try:
            answers = list(self._evaluate([r.payload for r in batch]))
            if len(answers) != len(batch):
                raise RuntimeError(f"{len(answers)} answers to {len(batch)} requests")
        except BaseException as exc:  # handed to every search that asked
            for r in batch:
                r.error, r.done = exc, True
        else:
            for r, answer in zip(batch, answers, strict=True):
                r.answer, r.done = answer, True
        self._turn.notify_all()


def run_in_lockstep(searches: Sequence[Callable[[], object]], lockstep: Lockstep) -> list:
    """Run ``searches`` (callables of no argument that ask ``lockstep``) on as many threads
    as ``lockstep`` has live searches, each thread taking the next search not yet started
    when its last one ends (so the threads, and the requests waiting at once, are bounded
    however many searches there are); their results in order. The first search's error,
    if any, is raised once all have ended. An interrupt of the wait (``KeyboardInterrupt``)
    cancels the searches (:meth:`Lockstep.cancel`: each ends at its next request, in the
    background) and is raised at once."""
    results: list = [None] * len(searches)
    errors: list = [None] * len(searches)
    queue = iter(range(len(searches)))
    taking = threading.Lock()

    def run() -> None:
        try:
            while True:
                with taking:
                    i = next(queue, None)
                if i is None:
                    return
                try:
                    results[i] = searches[i]()
                except BaseException as exc:  # re-raised in the caller below
                    errors[i] = exc
        finally:
            lockstep.leave()

    threads = [threading.Thread(target=run, daemon=True) for _ in range(lockstep.at_once)]
    for thread in threads:
        thread.start()
    try:
        for thread in threads:
            thread.join()
    except BaseException as exc:  # an interrupt: the searches must not go on computing
        lockstep.cancel(exc)
        raise
    for error in errors:
        if error is not None:
            raise error
    return results
