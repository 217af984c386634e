"""SIGINT, SIGTERM and SIGHUP during a command: one :class:`Interrupted` at most.

The exit status of an interrupted run is 128 + the signal number: 130 for SIGINT
(Ctrl-C), 143 for SIGTERM, 129 for SIGHUP.
"""

from __future__ import annotations

import contextlib
import signal
import threading

__all__ = ["Interrupted", "Signals"]

_SIGNALS = tuple(
    getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, name)
)


class Interrupted(KeyboardInterrupt):
    """A terminating signal (SIGINT, SIGTERM, SIGHUP) arrived; exit status 128 + ``signum``."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


class Signals:
    """SIGINT, SIGTERM and SIGHUP as :class:`Interrupted`, while a command line runs
    (:func:`cabctl.cli.main`, :func:`cabctl.cli.console`).

    At most one :class:`Interrupted` is raised per run; after :meth:`defer` (cleanup,
    commit) or after the first, signals are only recorded in :attr:`pending`.
    """

    def __init__(self) -> None:
        self.previous: dict[int, object] = {}
        self.deferred = False
        self.pending: int | None = None  # the first signal that arrived
        self.raised = False

    def install(self) -> None:
        if threading.current_thread() is not threading.main_thread():
            return  # signal.signal works in the main thread only
        for sig in _SIGNALS:
            try:
                if signal.getsignal(sig) == signal.SIG_IGN:
                    continue  # ignored by whoever started us (nohup, a background job)
                self.previous[sig] = signal.signal(sig, self._handle)
            except (OSError, ValueError):  # pragma: no cover - not a settable signal here
                pass

    def restore(self) -> None:
        for sig, handler in self.previous.items():
            try:
                signal.signal(sig, handler)
            except (OSError, TypeError, ValueError):  # pragma: no cover
                pass
        self.previous.clear()

    def ignore(self) -> None:
        """Ignore the signals handled so far, to the exit of the process (the run's outcome is
        settled; at its shutdown the interpreter would hand them to the default action,
        which kills the process without its line)."""
        for sig in self.previous:
            try:
                signal.signal(sig, signal.SIG_IGN)
            except (OSError, ValueError):  # pragma: no cover
                pass
        self.previous.clear()

    def defer(self) -> None:
        """From now on only record signals (the commit and the cleanup must not be cut)."""
        self.deferred = True

    def _handle(self, signum: int, frame) -> None:
        if self.pending is None:
            self.pending = signum
        if self.deferred or self.raised:
            return
        self.raised = True
        raise Interrupted(signum)

    @contextlib.contextmanager
    def held(self):
        """Only record signals inside the block (so that it either does not start or
        completes: a temporary folder is created *and* registered); raise one that
        arrived after it."""
        before = self.deferred
        self.deferred = True
        try:
            yield
        finally:
            self.deferred = before
        if not before and not self.raised:
            self.raise_pending()

    def raise_pending(self) -> None:
        """Raise :class:`Interrupted` if a signal arrived, also when one was raised already
        and swallowed on its way up (used before stdout, and by the commit to roll back)."""
        if self.pending is not None:
            self.raised = True
            raise Interrupted(self.pending)
