"""The ``cabctl`` command line: a thin layer over the library.

Every command takes ``--params FILE.toml`` (default: the built-in cab), ``--json`` (stdout
is one JSON document), ``--out DIR`` (figures and a JSON summary) and ``--quiet`` (no
progress line, no compile notice on stderr; ``--json`` implies it). :func:`run` parses
(:mod:`cabctl.cli.parser`), runs one command (:mod:`cabctl.cli.commands`), writes stdout
and commits ``--out`` (:mod:`cabctl.cli.output`), under the signal handlers the entry
points of :mod:`cabctl.cli` installed before this module loaded.

Errors and exit status
----------------------
Every failure ends in exactly one ``error: ...`` line on stderr and no traceback
(:mod:`cabctl.cli.errors`):

* exit status 2: bad input (arguments, parameter file, parameters out of their
  :data:`cabctl.cab.ranges.RANGES`), a diverged simulation, an unwritable ``--out`` or stdout,
  and -- as ``error: internal error: <type>: <message> (please report)`` -- any
  unexpected exception;
* 128 + the signal number when interrupted (:mod:`cabctl.cli.interrupts`): ``error:
  interrupted`` and status 130 for SIGINT (Ctrl-C), 143 for SIGTERM, 129 for SIGHUP.

Output is transactional: nothing appears in ``--out`` unless the command succeeded and its
text or JSON reached stdout; then every file appears, or, on any failure or signal, none
(``--out`` is left exactly as it was).
"""

from __future__ import annotations

import signal
import sys
import warnings

from cabctl.cli import commands
from cabctl.cli.errors import EXIT_ERROR, StdoutError, describe, one_line, report
from cabctl.cli.interrupts import Interrupted, Signals
from cabctl.cli.output import Output, settle_stdout, write_stdout
from cabctl.cli.parser import build_parser, check_options, check_paths
from cabctl.core.progress import Progress, enable_notices

__all__ = ["run"]


def _run(argv: list[str] | None, signals: Signals, outputs: list[Output]) -> int:
    """Parse, run the command, write stdout, commit ``--out``; the exit status."""
    parser = build_parser()
    if not (sys.argv[1:] if argv is None else argv):  # bare `cabctl`: the help, no error
        write_stdout(parser.format_help())
        return 0
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help, --version: argparse printed, and exits
        write_stdout("")
        return exc.code if isinstance(exc.code, int) else 0
    check_paths(args)
    check_options(args)
    # a progress line and the compile notices on stderr, on a terminal, unless --json or
    # --quiet (cabctl.core.progress); the commands pass args.progress to the library
    args.progress = not (getattr(args, "json", False) or getattr(args, "quiet", False))
    enable_notices(args.progress)
    if getattr(args, "out", None) is None and getattr(args, "default_out", None) is not None:
        args.out = args.default_out(args)
    with signals.held():  # the temporary folder is made and registered, or not made
        out = Output(getattr(args, "out", None))
        outputs.append(out)
    with warnings.catch_warnings(record=True) as caught:
        # the command's module and its libraries are imported only here (timings in
        # commands.load), after the signal handlers are installed: an interrupt during the
        # imports is reported too, and their warnings are reported as the command's
        command = commands.load(args.command)
        doc, text = command(args, out)
        destinations = out.check()  # a destination that cannot be written fails here
        if getattr(args, "json", False):
            # lazily, as the commands: numpy (the command has imported it by now)
            from cabctl.cli.document import dumps

            result = dumps(doc) + "\n"
        else:
            result = text + "\n" + "".join(f"wrote {path}\n" for path in destinations)
    # a signal whose Interrupted a library swallowed on its way up (one raised inside a
    # CasADi call, say) still ends the run here, before anything reaches stdout
    signals.raise_pending()
    Progress.clear_all()  # no half-drawn progress line before the output
    # stdout first: if it fails, --out is untouched; the commit then rolls itself back on
    # any failure, and a signal from here on is honoured by that rollback
    try:
        write_stdout(result)
    except StdoutError as exc:
        if getattr(args, "out", None):
            raise StdoutError(f"{exc} (nothing written to --out)") from None
        raise
    signals.defer()
    out.commit(signals)
    for w in caught:
        report(f"warning: {w.category.__name__}: {one_line(w.message)}")
    return 0


def _failure(exc: BaseException, signals: Signals) -> int:
    """Report ``exc`` as the one ``error:`` line; the exit status (a ``SystemExit`` from
    a command, not argparse's, is an internal error too)."""
    Progress.clear_all()  # the error line never follows half a progress line
    if isinstance(exc, KeyboardInterrupt) or signals.raised:
        # a signal, or whatever it broke on its way (an exception of a C extension)
        signum = exc.signum if isinstance(exc, Interrupted) else signals.pending
        report("error: interrupted")
        return 128 + (signum or signal.SIGINT)
    report(f"error: {one_line(describe(exc))}")
    return EXIT_ERROR


def _close(outputs: list[Output]) -> None:
    for out in outputs:
        out.close()


def run(argv: list[str] | None, signals: Signals) -> int:
    """Run the command line with ``signals`` installed; returns the exit status.

    The entry points (:func:`cabctl.cli.main`, :func:`cabctl.cli.console`) install the
    handlers before this module is imported and restore or settle them after.

    Parameters
    ----------
    argv : list of str or None
        The arguments (``None``: ``sys.argv[1:]``).
    signals : Signals
        The installed handlers of the run.

    Returns
    -------
    int
        0 on success; 2 on any error (one ``error:`` line on stderr, no traceback);
        128 + the signal number after SIGINT (130), SIGTERM (143) or SIGHUP (129).
    """
    notices = enable_notices(False)
    outputs: list[Output] = []
    status = EXIT_ERROR
    unraisable = sys.unraisablehook
    try:
        try:
            sys.unraisablehook = _unraisable(signals, unraisable)
            status = _run(argv, signals, outputs)
        except BaseException as exc:
            signals.defer()
            status = _failure(exc, signals)
        finally:
            signals.defer()
            _close(outputs)
    except BaseException as exc:  # the one interrupt, arriving while the run ended
        signals.defer()
        status = _failure(exc, signals)
        _close(outputs)
    finally:
        settle_stdout()
        enable_notices(notices)
        sys.unraisablehook = unraisable
    return status


def _unraisable(signals: Signals, previous):
    """A ``sys.unraisablehook`` that drops the run's own interrupt: raised where Python
    cannot pass it on (a ``__del__``, a weakref callback), it would print a traceback
    ("Exception ignored in ...") although the run still ends on it (the signal is pending
    and :meth:`Signals.raise_pending` raises it again); anything else goes to ``previous``."""

    def hook(unraisable) -> None:
        if isinstance(unraisable.exc_value, Interrupted) and signals.pending is not None:
            return
        previous(unraisable)

    return hook
