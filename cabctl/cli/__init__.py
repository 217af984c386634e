"""The ``cabctl`` command line: a thin layer over the library.

:func:`main` runs one command line in this process and restores the signal handlers it
found; :func:`console` is the ``cabctl`` program itself (the console script and
``python -m cabctl``). Both install the handlers of :mod:`cabctl.cli.interrupts` before
anything else of the command line is imported, so that a signal during those imports, the
parsing, the command's own imports (numpy, CasADi, python-control), a compile, the run or
the writing of the outputs ends the run with one ``error: interrupted`` line and 128 + the
signal number (:mod:`cabctl.cli.app`).
"""

from __future__ import annotations

import signal
import sys

__all__ = ["console", "main"]


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit status.

    Parameters
    ----------
    argv : list of str, optional
        The arguments (default ``sys.argv[1:]``).

    Returns
    -------
    int
        0 on success; 2 on any error (one ``error:`` line on stderr, no traceback);
        128 + the signal number after SIGINT (130), SIGTERM (143) or SIGHUP (129),
        which a handler installed for the run turns into
        :class:`~cabctl.cli.interrupts.Interrupted`. The handlers found are restored.
    """
    # lazily, as everything of the command line: the handlers first (a few stdlib modules)
    from cabctl.cli.interrupts import Signals

    signals = Signals()
    try:
        return _run(argv, signals)
    finally:
        signals.restore()


def console() -> int:
    """The ``cabctl`` program: :func:`main` on ``sys.argv``, owning the process to its exit.

    The handlers are not restored at the end: from the moment the outcome is settled the
    signals are ignored, so that one arriving while the interpreter shuts down neither
    prints a traceback nor kills the process without its line (the finalization would hand
    it to the default action). A signal before this function runs (the interpreter's own
    start, about 20 ms) is the interpreter's.

    Returns
    -------
    int
        The exit status, as :func:`main`'s.
    """
    try:
        # lazily, as in main: SIGINT during this import is Python's KeyboardInterrupt
        from cabctl.cli.interrupts import Signals

        signals = Signals()
    except KeyboardInterrupt:
        return _interrupted_early(signal.SIGINT)
    status = _run(None, signals)
    signals.ignore()
    return status


def _run(argv: list[str] | None, signals) -> int:
    """Install ``signals``, import the command line, run it; the exit status."""
    try:
        signals.install()
        # lazily: the command line's modules load after the handlers are in place
        from cabctl.cli import app
    except KeyboardInterrupt as exc:  # Interrupted, or Python's own before the install
        signals.defer()
        return _interrupted_early(getattr(exc, "signum", signal.SIGINT))
    return app.run(argv, signals)


def _interrupted_early(signum: int) -> int:
    """The one line and the status of an interrupt before :mod:`cabctl.cli.app` loaded."""
    try:
        sys.stderr.write("error: interrupted\n")
        sys.stderr.flush()
    except (AttributeError, OSError, ValueError):
        pass
    return 128 + signum
