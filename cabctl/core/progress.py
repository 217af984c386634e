"""Progress of long work on a terminal: one line on stderr, and one-line notices.

:class:`Progress` draws ``[#####.....] 12/40 points, 3.1/s, 00:09 left`` on its stream,
redrawn in place at most five times a second, only when the stream is a terminal (or
``force``). It ends its line with a newline when the work is done, and clears it when the
work ends early (:meth:`Progress.close`, also on leaving a ``with`` block by an
exception), so an ``error:`` line or the final output never follows half a bar.

A library function that takes ``progress=`` passes it to :func:`progress_for`, which
accepts:

- ``False`` or ``None`` (the library default): nothing is reported;
- ``True``: a :class:`Progress` on ``sys.stderr`` (drawn only on a terminal);
- a callable ``progress(done, total)``: called with the units done so far (never
  decreasing) and the total expected (which may be revised while the work runs, as a
  search or a continuation learns how much is left); the last call has ``done == total``
  when the work finishes;
- a :class:`Progress`, used as it is.

:func:`notice` writes a one-line notice (a compile starting) on stderr, on a terminal,
once :func:`enable_notices` has turned notices on (the command line does, unless
``--json`` or ``--quiet``); a library user sees none unless asking for them.
"""

from __future__ import annotations

import io
import math
import os
import sys
import threading
import time
from collections.abc import Callable

from cabctl.core.errors import ParameterError
from cabctl.core.validation import short_repr

__all__ = [
    "Progress",
    "ProgressCallback",
    "ProgressParts",
    "Reporter",
    "enable_notices",
    "notice",
    "notices_enabled",
    "progress_for",
]

#: ``progress(done, total)``: the units done so far and the total expected.
ProgressCallback = Callable[[int, int], None]

#: Shortest time between two redraws of a bar [s].
REDRAW_S = 0.2

#: Width of the bar [characters].
BAR_WIDTH = 30

_lock = threading.Lock()
_drawn: list[Progress] = []  # bars with a partly drawn line on their stream
_notices = {"enabled": False}


def _is_terminal(stream) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, OSError, ValueError):
        return False


def _clock(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "--:--"
    seconds = round(seconds)
    if seconds >= 3600:
        return f"{seconds // 3600}:{seconds // 60 % 60:02d}:{seconds % 60:02d}"
    return f"{seconds // 60:02d}:{seconds % 60:02d}"


def _columns(stream) -> int | None:
    """The width of the terminal behind ``stream`` [characters], or None if unknown."""
    try:
        return os.get_terminal_size(stream.fileno()).columns or None
    except (AttributeError, OSError, ValueError, io.UnsupportedOperation):
        return None


class Progress:
    """A one-line progress bar on a terminal: units done, rate, time left.

    Parameters
    ----------
    total : int
        Units of work expected (may be revised by :meth:`update`).
    stream : file, optional
        Where to draw (default ``sys.stderr`` at creation); nothing is drawn unless it is a
        terminal or ``force`` is set.
    force : bool
        Draw even on a stream that is not a terminal.
    unit : str
        What is counted, e.g. ``"points"``, ``"runs"``, ``"% of the span"``.
    label : str
        Said before the bar, e.g. ``"stability chart"``.
    """

    def __init__(
        self,
        total: int,
        stream=None,
        force: bool = False,
        *,
        unit: str = "points",
        label: str = "",
    ):
        self.total = max(int(total), 0)
        self.stream = sys.stderr if stream is None else stream
        self.unit = unit
        self.label = label
        self.done = 0
        self.started = time.perf_counter()
        self.enabled = bool(force) or _is_terminal(self.stream)
        self.finished = False
        self._last = -math.inf
        self._width = 0  # characters of the line on the stream now

    def line(self, columns: int | None = None) -> str:
        """The bar's text: ``[###...] done/total unit, rate/s, mm:ss left``, within
        ``columns - 1`` characters if given (the bar shortened first, to 10), so that it
        does not wrap and can be redrawn in place."""
        elapsed = max(time.perf_counter() - self.started, 1e-9)
        rate = self.done / elapsed
        left = max(self.total - self.done, 0) / rate if rate > 0 else math.inf
        head = f"{self.label}: " if self.label else ""
        tail = f" {self.done}/{self.total} {self.unit}, {rate:.1f}/s, {_clock(left)} left"
        width = BAR_WIDTH
        if columns is not None:
            width = max(10, min(BAR_WIDTH, columns - 1 - len(head) - len(tail) - 2))
        filled = min(width, int(width * self.done / max(self.total, 1)))
        text = f"{head}[{'#' * filled}{'.' * (width - filled)}]{tail}"
        return text if columns is None else text[: max(columns - 1, 1)]

    def advance(self, n: int = 1) -> None:
        """Count ``n`` more units done."""
        self.update(self.done + int(n))

    def update(self, done: int, total: int | None = None) -> None:
        """Set the units done (never decreasing) and, if given, a revised total; the line
        is redrawn at most every :data:`REDRAW_S` and ended with a newline once ``done``
        reaches the total."""
        if total is not None:
            self.total = max(int(total), 0)
        self.done = max(self.done, int(done))
        if self.finished:
            return
        now = time.perf_counter()
        complete = self.done >= self.total
        if self.enabled and (complete or now - self._last >= REDRAW_S):
            self._last = now
            self._draw(self.line(_columns(self.stream)), end=complete)
        if complete:
            self.finished = True

    __call__ = update  # a Progress is a callback ``progress(done, total)`` too

    def close(self) -> None:
        """End the bar: a line left partly drawn (work that ended early) is cleared."""
        self.clear()
        self.finished = True

    def clear(self) -> None:
        """Erase a partly drawn line (the next update draws it again)."""
        if self._width:
            self._write("\r" + " " * self._width + "\r")
            self._width = 0
        with _lock:
            if self in _drawn:
                _drawn.remove(self)

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _draw(self, text: str, end: bool) -> None:
        pad = " " * max(self._width - len(text), 0)  # a shorter line covers a longer one
        self._write("\r" + text + pad + ("\n" if end else ""))
        self._width = 0 if end else len(text)
        with _lock:
            if end and self in _drawn:
                _drawn.remove(self)
            elif not end and self not in _drawn:
                _drawn.append(self)

    def _write(self, text: str) -> None:
        try:
            self.stream.write(text)
            self.stream.flush()
        except (OSError, ValueError):  # a broken or closed stream: stop drawing on it
            self.enabled = False
            self._width = 0

    @staticmethod
    def clear_all() -> None:
        """Erase every bar's partly drawn line (before an error line or a notice)."""
        with _lock:
            bars = list(_drawn)
        for bar in bars:
            bar.clear()


class Reporter:
    """What :func:`progress_for` gives a library function: ``update(done, total)``,
    ``advance(n)``, ``finish()`` (the work is done: ``done`` becomes the total) and
    ``close()``; a ``with`` block closes it. A no-op where nothing is reported."""

    def __init__(self, target: ProgressCallback | None, total: int):
        self._target = target
        self.done = 0
        self.total = max(int(total), 0)
        self._reported: tuple[int, int] | None = None

    def update(self, done: int, total: int | None = None) -> None:
        if total is not None:
            self.total = max(int(total), 0)
        self.done = max(self.done, int(done))
        if self.done > self.total:  # an estimate exceeded: more to come, until finish()
            self.total = self.done + 1
        if self._target is not None and (self.done, self.total) != self._reported:
            self._reported = (self.done, self.total)  # each state reported once
            self._target(self.done, self.total)

    def advance(self, n: int = 1) -> None:
        self.update(self.done + int(n))

    def finish(self) -> None:
        """The work is done: report ``done == total`` (the total revised to what was done
        where an estimate was high)."""
        if self.done:
            self.total = self.done
        self.update(self.done, self.total)

    def close(self) -> None:
        if isinstance(self._target, Progress):
            self._target.close()

    def __enter__(self) -> Reporter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def progress_for(
    progress, total: int, *, unit: str = "points", label: str = "", stream=None
) -> Reporter:
    """The :class:`Reporter` of a library function's ``progress=`` argument (module
    docstring): ``False``/``None`` nothing, ``True`` a :class:`Progress` on ``stream``
    (default ``sys.stderr``), a callable or a :class:`Progress` as given.

    Raises
    ------
    ParameterError
        ``progress`` is none of these.
    """
    if progress is None or progress is False:
        return Reporter(None, total)
    if progress is True:
        return Reporter(Progress(total, stream, unit=unit, label=label), total)
    if callable(progress):
        return Reporter(progress, total)
    raise ParameterError(
        f"progress = {short_repr(progress)}: expected True, False, a Progress or a callable "
        "progress(done, total)"
    )


class ProgressParts:
    """Several pieces of work, running side by side, reported as one: :meth:`part` ``i``
    is a ``progress(done, total)`` callable for piece ``i``, and each call reports the sum
    of every piece's last ``done`` over the sum of their last ``total`` to ``reporter``.
    Safe to call from several threads.

    Parameters
    ----------
    reporter : Reporter
        Where the sum goes (:func:`progress_for`).
    parts : int
        The pieces [-].
    total_each : int
        Each piece's total until it says its own.
    """

    def __init__(self, reporter: Reporter, parts: int, total_each: int):
        self.reporter = reporter
        self._done = [0] * int(parts)
        self._total = [max(int(total_each), 0)] * int(parts)
        self._lock = threading.Lock()

    def part(self, i: int) -> ProgressCallback:
        """The ``progress(done, total)`` of piece ``i``."""

        def report(done: int, total: int) -> None:
            with self._lock:
                self._done[i], self._total[i] = int(done), int(total)
                self.reporter.update(sum(self._done), sum(self._total))

        return report


def enable_notices(enabled: bool = True) -> bool:
    """Turn :func:`notice` on or off for this process; returns the previous setting."""
    previous = _notices["enabled"]
    _notices["enabled"] = bool(enabled)
    return previous


def notices_enabled() -> bool:
    """Whether :func:`notice` writes (see :func:`enable_notices`)."""
    return _notices["enabled"]


def notice(text: str, stream=None) -> None:
    """Write ``text`` as one line on ``stream`` (default ``sys.stderr``), if notices are on
    and it is a terminal; a bar partly drawn there is cleared first."""
    if not _notices["enabled"]:
        return
    stream = sys.stderr if stream is None else stream
    if stream is None or not _is_terminal(stream):
        return
    Progress.clear_all()
    try:
        stream.write(text + "\n")
        stream.flush()
    except (OSError, ValueError):
        pass
