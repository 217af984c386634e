"""The failures of the command line and their one ``error:`` line on stderr.

Every failure that is not an interrupt exits with :data:`EXIT_ERROR`; :func:`describe`
turns any exception into the text of its line, :func:`report` writes it.
"""

from __future__ import annotations

import os
import sys

from cabctl.core.errors import ParameterError, SimulationError

__all__ = [
    "EXIT_ERROR",
    "StdoutError",
    "UsageError",
    "describe",
    "one_line",
    "report",
    "silence",
    "strerror",
]

#: Exit status of every failure that is not an interrupt.
EXIT_ERROR = 2

#: Longest error line written [characters]; longer messages are cut.
_MAX_MESSAGE = 2000


class UsageError(Exception):
    """Bad command-line input (exit status 2)."""


class StdoutError(Exception):
    """Writing the result to stdout failed (``--out`` is then not written)."""


def strerror(exc: OSError) -> str:
    """The reason of an ``OSError``, without its number."""
    return exc.strerror or str(exc) or type(exc).__name__


def silence(stream) -> None:
    """Point a broken standard stream at ``os.devnull``: what is still buffered in it can
    then be flushed at exit without a second error ("Exception ignored ...")."""
    try:
        fd = stream.fileno()
    except (AttributeError, OSError, ValueError):
        return  # not a real file (a test's capture): nothing flushes it at exit
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, fd)
        os.close(devnull)
    except OSError:  # pragma: no cover
        pass


def report(line: str) -> None:
    """Write one line to stderr; a broken stderr is ignored (the exit status remains)."""
    stream = sys.stderr
    if stream is None:
        return
    try:
        try:
            stream.write(line + "\n")
        except UnicodeEncodeError:  # an ASCII-only stderr: escape, but say it
            stream.write(line.encode("ascii", "backslashreplace").decode("ascii") + "\n")
        stream.flush()
    except (OSError, ValueError):
        silence(stream)


def one_line(text: str) -> str:
    """``text`` on one line, cut to :data:`_MAX_MESSAGE` characters."""
    text = " ".join(str(text).split())
    return text if len(text) <= _MAX_MESSAGE else text[: _MAX_MESSAGE - 5] + " ..."


def describe(exc: BaseException) -> str:
    """The message of an expected failure, or the internal-error line of any other."""
    if isinstance(exc, UsageError | ParameterError | SimulationError | StdoutError):
        return str(exc)
    if isinstance(exc, MemoryError):
        return "out of memory"
    if isinstance(exc, OSError):
        name = exc.filename
        return f"{name}: {strerror(exc)}" if name else strerror(exc)
    if isinstance(exc, ValueError) and not isinstance(exc, UnicodeError):
        return str(exc) or "invalid value"  # the library's input checks
    return f"internal error: {type(exc).__name__}: {exc} (please report)"
