"""The ``cabctl`` command line: a thin layer over the library.

Every command takes ``--params FILE.toml`` (default: the built-in cab), ``--json`` (stdout
is one JSON document) and ``--out DIR`` (figures and a JSON summary).

Errors and exit status
----------------------
Every failure ends in exactly one ``error: ...`` line on stderr and no traceback:

* exit status 2: bad input (arguments, parameter file, parameters out of their
  :data:`cabctl.cab.ranges.RANGES`), a diverged simulation, an unwritable ``--out`` or stdout,
  and -- as ``error: internal error: <type>: <message> (please report)`` -- any
  unexpected exception;
* 128 + the signal number when interrupted: ``error: interrupted`` and status 130 for
  SIGINT (Ctrl-C), 143 for SIGTERM, 129 for SIGHUP.

Output is transactional. The files of a command are written to a temporary folder
``.cabctl-tmp-*`` created inside the parent of ``--out`` (the same filesystem), so
nothing appears in ``--out`` while the command runs. When the command has succeeded,
every destination is checked (not a directory, writable), the text or JSON is written
to stdout and flushed, and only then are the files moved into ``--out``, one atomic
``os.replace`` each; if any move fails or a signal arrives, the files already moved are
put back, and ``--out`` is left exactly as it was (files that existed keep their
content). The temporary folder is removed on every exit path.
"""

from __future__ import annotations

import argparse
import contextlib
import errno
import json
import math
import os
import shutil
import signal
import stat
import sys
import tempfile
import threading
import warnings
from pathlib import Path

from cabctl.core.errors import ParameterError, SimulationError
from cabctl.core.validation import check_number

#: numpy and :class:`cabctl.cab.params.CabParams`, imported by :func:`main` once its signal
#: handlers are installed, so that an interrupt during the slow imports is reported too.
np = None
CabParams = None

#: Exit status of every failure that is not an interrupt.
EXIT_ERROR = 2

#: Prefix of the temporary output folders (inside the parent of ``--out``).
TEMP_PREFIX = ".cabctl-tmp-"

#: Longest error line written [characters]; longer messages are cut.
_MAX_MESSAGE = 2000


class UsageError(Exception):
    """Bad command-line input (exit status 2)."""


class Interrupted(KeyboardInterrupt):
    """A terminating signal (SIGINT, SIGTERM, SIGHUP) arrived; exit status 128 + ``signum``."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


class _StdoutError(Exception):
    """Writing the result to stdout failed (``--out`` is then not written)."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, no usage dump
        raise UsageError(message)


# ------------------------------------------------------------------------------ signals
_SIGNALS = tuple(
    getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, name)
)


class _Signals:
    """SIGINT, SIGTERM and SIGHUP as :class:`Interrupted`, while :func:`main` runs.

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
        """Raise :class:`Interrupted` if a signal arrived (used by the commit to roll back)."""
        if self.pending is not None:
            self.raised = True
            raise Interrupted(self.pending)


# ------------------------------------------------------------------------------ helpers
def _import_libraries() -> None:
    """Import numpy and CabParams into this module (see :data:`np`)."""
    global np, CabParams
    import numpy

    import cabctl.cab.params

    np, CabParams = numpy, cabctl.cab.params.CabParams


def _load_params(args) -> CabParams:
    """The cab of ``--params`` (or the default); one that cannot stand is refused, except
    by ``cabctl params``, which only shows it."""
    p = CabParams.from_toml(args.params) if args.params else CabParams.default()
    if getattr(args, "command", None) != "params":
        _check_standing(p)
    return p


def _check_standing(p) -> None:
    """Refuse a cab that tips over at its design pose: the preload's negative (pendulum)
    stiffness beats the springs and bushings, so the general model's static stiffness
    ``M^-1 K`` has a negative eigenvalue and every analysis would show a runaway mode."""
    from cabctl.core.signals import DOF, MOTION
    from cabctl.linear.models import general_model

    model = general_model(p)
    values, vectors = np.linalg.eig(np.linalg.solve(model.mass, model.stiffness))
    i = int(np.argmin(values.real))
    if values.real[i] < 0:
        dof = DOF[int(np.argmax(np.abs(vectors[:, i])))]
        raise ParameterError(
            f"the cab cannot stand at its design pose: its static stiffness is negative in "
            f"{MOTION[dof]} ({dof}; eigenvalue {values.real[i]:.4g} 1/s^2 of M^-1 K, "
            "general model): the preload's pendulum stiffness (static load / length) "
            "exceeds what the bushings and springs hold; use stiffer bushings, longer "
            "elements or a lighter cab"
        )


#: Plausible ranges of the numeric options [option: (low, high, unit, reason)]; the
#: library checks the sign (and its own ranges) with its own messages.
_OPTION_RANGES = {
    "t_end": ("--t-end", 0.01, 86400.0, "s", "from a few control steps to a day"),
    "fmin": ("--fmin", 1e-3, 1e3, "Hz", "cab dynamics live within 0.1 .. 30 Hz"),
    "fmax": ("--fmax", 1e-3, 1e3, "Hz", "cab dynamics live within 0.1 .. 30 Hz"),
    "speed": ("--speed", 0.1, 300.0, "km/h", "a truck"),
    "wavelength": ("--wavelength", 0.01, 1000.0, "m", "a road unevenness"),
    "steps": ("--steps", 2, 10000, "-", "damper settings of a locus"),
}


def _check_options(args) -> None:
    """Reject numeric options outside :data:`_OPTION_RANGES` with the range and why;
    values the library refuses anyway (zero, negative, reversed) are left to it."""
    from cabctl.core.validation import Range

    for attr, (option, low, high, unit, reason) in _OPTION_RANGES.items():
        value = getattr(args, attr, None)
        if value is None:
            continue
        number = check_number(option, value, unit)  # finite
        if number > 0 and not low <= number <= high:
            limits = Range(low, high, unit, reason)
            raise UsageError(
                f"{option} = {value!r} [{unit}]: must be {limits.describe()} ({reason})"
            )
    if isinstance(getattr(args, "damping", None), float):
        from cabctl.cab.ranges import RANGES

        check_number("--damping", args.damping, "N s/m", nonnegative=True, limits=RANGES["damping"])
    # --x0 values are checked by the library against the cab's limits (cabctl.cab.state_limits)


def _check_paths(args) -> None:
    """Reject an empty ``--out=`` or ``--params=`` (argparse takes the empty string)."""
    for option in ("out", "params"):
        if getattr(args, option, None) == "":
            raise UsageError(f"--{option}: empty path")


def _json_default(obj):
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, complex):
        return [obj.real, obj.imag]
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def _dumps(doc) -> str:
    try:
        return json.dumps(doc, indent=2, default=_json_default, allow_nan=False)
    except ValueError as exc:  # NaN or infinity: JSON has neither
        raise SimulationError(
            f"the result holds a number that is not finite ({exc}); the input is likely "
            "outside what the model can represent"
        ) from None


def _strerror(exc: OSError) -> str:
    return exc.strerror or str(exc) or type(exc).__name__


def _silence(stream) -> None:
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


def _write_stdout(text: str) -> None:
    """Write ``text`` to stdout and flush it, or raise :class:`_StdoutError`."""
    stream = sys.stdout
    if stream is None:
        raise _StdoutError("cannot write to stdout: it is closed")
    try:
        stream.write(text)
        stream.flush()
    except UnicodeEncodeError as exc:
        _silence(stream)
        raise _StdoutError(
            f"cannot write to stdout: its encoding {exc.encoding} has no {exc.object[exc.start]!r}"
            " (set PYTHONIOENCODING=utf-8)"
        ) from None
    except (OSError, ValueError) as exc:  # ValueError: a closed file
        _silence(stream)
        why = _strerror(exc) if isinstance(exc, OSError) else str(exc)
        raise _StdoutError(f"cannot write to stdout: {why}") from None


def _settle_stdout() -> None:
    """Flush stdout at the end of any run; a broken one is silenced, so that the
    interpreter's own flush at exit does not add a second message."""
    stream = sys.stdout
    if stream is None:
        return
    try:
        stream.flush()
    except (OSError, ValueError):
        _silence(stream)


def _report(line: str) -> None:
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
        _silence(stream)


def _one_line(text: str) -> str:
    text = " ".join(str(text).split())
    return text if len(text) <= _MAX_MESSAGE else text[: _MAX_MESSAGE - 5] + " ..."


def _describe(exc: BaseException) -> str:
    """The message of an expected failure, or the internal-error line of any other."""
    if isinstance(exc, UsageError | ParameterError | SimulationError | _StdoutError):
        return str(exc)
    if isinstance(exc, MemoryError):
        return "out of memory"
    if isinstance(exc, OSError):
        name = exc.filename
        return f"{name}: {_strerror(exc)}" if name else _strerror(exc)
    if isinstance(exc, ValueError) and not isinstance(exc, UnicodeError):
        return str(exc) or "invalid value"  # the library's input checks
    return f"internal error: {type(exc).__name__}: {exc} (please report)"


class _Output:
    """Collects the files of one command in a temporary folder, then moves them.

    The temporary folder (:data:`TEMP_PREFIX`) is created in the parent of ``--out``, or
    its nearest existing ancestor, so the moves are renames on one filesystem; without
    ``--out`` it is a system temporary folder whose files are dropped.

    Parameters
    ----------
    out : str or None
        The ``--out`` directory (created at :meth:`commit`, with missing parents).

    Raises
    ------
    UsageError
        ``out`` exists and is not a directory, or no temporary folder can be made.
    """

    def __init__(self, out: str | None):
        self.target = Path(out) if out else None
        self.files: dict[str, Path] = {}
        self._missing: list[Path] = []  # folders of --out that commit must create
        if self.target is None:
            self._tmp = Path(tempfile.mkdtemp(prefix="cabctl-"))
            return
        if os.path.lexists(self.target) and not self.target.is_dir():
            raise UsageError(f"--out {str(self.target)!r} exists and is not a directory")
        base = Path(os.path.abspath(self.target)).parent
        while not os.path.lexists(base):
            base = base.parent
        if not base.is_dir():
            raise UsageError(f"--out {str(self.target)!r}: {str(base)!r} is not a directory")
        try:
            self._tmp = Path(tempfile.mkdtemp(prefix=TEMP_PREFIX, dir=base))
        except OSError:  # a read-only parent: stage elsewhere, copy at commit
            try:
                self._tmp = Path(tempfile.mkdtemp(prefix=TEMP_PREFIX))
            except OSError as exc:
                raise UsageError(
                    f"--out {str(self.target)!r}: cannot create a temporary folder: "
                    f"{_strerror(exc)}"
                ) from None

    def figure(self, name: str, fig) -> None:
        path = self._tmp / name
        fig.savefig(path, dpi=110)
        self.files[name] = path

    def path(self, name: str) -> Path:
        """Where to write file ``name`` before :meth:`commit` (register it in ``files``)."""
        return self._tmp / name

    def text(self, name: str, text: str) -> None:
        path = self._tmp / name
        path.write_text(text, encoding="utf-8")
        self.files[name] = path

    def check(self) -> list[str]:
        """Check every destination before anything is moved; return their paths.

        Raises
        ------
        UsageError
            ``--out`` or a folder above it is not a directory or not writable, or a
            destination is a directory.
        """
        if self.target is None or not self.files:
            return []
        target = self.target
        where = f"--out {str(target)!r}"
        self._missing = []
        existing = Path(os.path.abspath(target))
        while not os.path.lexists(existing):
            self._missing.insert(0, existing)
            existing = existing.parent
        if not existing.is_dir():
            raise UsageError(f"{where}: {str(existing)!r} is not a directory")
        if not os.access(existing, os.W_OK | os.X_OK):
            raise UsageError(f"{where}: {str(existing)!r} is not writable")
        for name in self.files:
            dest = target / name
            try:
                mode = os.lstat(dest).st_mode
            except FileNotFoundError:
                continue
            except OSError as exc:
                raise UsageError(f"{where}: {str(dest)!r}: {_strerror(exc)}") from None
            if stat.S_ISDIR(mode):
                raise UsageError(f"{where}: {str(dest)!r} is a directory, not a file")
        return [str(target / name) for name in self.files]

    def commit(self, signals: _Signals | None = None) -> list[str]:
        """Move every file into ``--out``, atomically each; all or nothing.

        Existing files are first linked (or copied) into the temporary folder, so a
        failure, or a signal recorded in ``signals``, puts every one back.

        Returns
        -------
        list of str
            The paths written.
        """
        written = self.check()
        if not written:
            return []
        if signals is not None:
            signals.raise_pending()
        backups = self._tmp / ".backup"
        created: list[Path] = []
        placed: list[tuple[Path, Path | None]] = []
        name = ""
        try:
            for folder in self._missing:
                folder.mkdir()
                created.append(folder)
            backups.mkdir()
            for name, path in self.files.items():
                dest = self.target / name
                backup = None
                if os.path.lexists(dest):
                    backup = backups / name
                    _preserve(dest, backup)
                _place(path, dest)
                placed.append((dest, backup))
            if signals is not None:
                signals.raise_pending()
        except BaseException as exc:
            restored = _roll_back(placed, created)
            if isinstance(exc, OSError):
                left = "left as it was" if restored else "NOT fully restored"
                raise UsageError(
                    f"--out {str(self.target)!r}: cannot write {name}: {_strerror(exc)} "
                    f"({str(self.target)!r} {left})"
                ) from None
            raise
        return written

    def close(self) -> None:
        """Remove the temporary folder (idempotent)."""
        shutil.rmtree(self._tmp, ignore_errors=True)


def _preserve(dest: Path, backup: Path) -> None:
    """Keep the file at ``dest`` as ``backup`` (a hard link: no copy, no window)."""
    try:
        os.link(dest, backup, follow_symlinks=False)
    except OSError:
        if os.path.islink(dest):
            os.symlink(os.readlink(dest), backup)
        else:
            shutil.copy2(dest, backup)


def _place(source: Path, dest: Path) -> None:
    """``os.replace(source, dest)``; across filesystems by a copy next to ``dest`` first."""
    try:
        os.replace(source, dest)
        return
    except OSError as exc:
        if exc.errno != errno.EXDEV:
            raise
    handle, staged = tempfile.mkstemp(prefix=TEMP_PREFIX, dir=dest.parent)
    os.close(handle)
    try:
        shutil.copy2(source, staged, follow_symlinks=False)
        os.replace(staged, dest)
    except BaseException:
        Path(staged).unlink(missing_ok=True)
        raise


def _roll_back(placed: list[tuple[Path, Path | None]], created: list[Path]) -> bool:
    """Undo a partial commit; True if ``--out`` is as it was."""
    ok = True
    for dest, backup in reversed(placed):
        try:
            if backup is None:
                os.unlink(dest)
            else:
                _place(backup, dest)
        except OSError:
            ok = False
    for folder in reversed(created):
        try:
            folder.rmdir()
        except OSError:
            ok = False
    return ok


# ----------------------------------------------------------------------------- commands
def cmd_params(args, out: _Output) -> tuple[dict, str]:
    if args.template:
        text = CabParams.default().to_toml()
        doc = {"template": text}
        return doc, text.rstrip("\n")
    p = _load_params(args)
    doc = {
        "params": p.to_mapping(),
        "derived": {
            "static_loads_n": p.static_loads,
            "static_bushing_loads_n": p.static_bushing_loads,
            "vertical_stiffness_n_m": p.vertical_stiffness,
        },
    }
    text = p.to_toml()
    loads = ", ".join(f"{f:.0f}" for f in p.static_loads)
    stiff = ", ".join(f"{c / 1e3:.2f}" for c in p.vertical_stiffness)
    text += (
        f"\n# derived: static loads [N] = {loads}\n# derived: tangent stiffness [kN/m] = {stiff}"
    )
    if p.static_bushing_loads.any():
        shear = ", ".join(f"({bx:.0f}, {by:.0f})" for bx, by in p.static_bushing_loads)
        text += f"\n# derived: static bushing shear X, Y [N] = {shear}"
    out.text("params.toml", p.to_toml())
    return doc, text


def cmd_modes(args, out: _Output) -> tuple[dict, str]:
    from cabctl.linear.models import natural_frequencies
    from cabctl.linear.modes import coupled_modes

    p = _load_params(args)
    lam = natural_frequencies(p)
    ms = coupled_modes(p, args.model)
    doc = {"cab": p.name, "model": args.model, "natural_frequencies": lam, "modes": ms.to_dict()}
    lines = ["natural frequencies, Eq. 11:"]
    lines += [f"  {k} = {v:8.3f} rad/s = {v / (2 * np.pi):6.3f} Hz" for k, v in lam.items()]
    lines += ["", ms.table()]
    out.text("modes.json", _dumps(doc))
    return doc, "\n".join(lines)


def _parse_sources(args):
    from cabctl.linear.ratios import DEFAULT_SOURCES, ExcitationSource, parse_source

    sources = [parse_source(text) for text in args.source or []]
    if args.speed is not None or args.wavelength is not None:
        if args.speed is None or args.wavelength is None:
            raise UsageError("--speed and --wavelength go together")
        speed = check_number("--speed", args.speed, "km/h", positive=True)
        wavelength = check_number("--wavelength", args.wavelength, "m", positive=True)
        sources.append(ExcitationSource.from_speed(speed / 3.6, wavelength))
    return tuple(sources) if sources else DEFAULT_SOURCES


def cmd_ratios(args, out: _Output) -> tuple[dict, str]:
    from cabctl.linear.adverse_map import adverse_map
    from cabctl.linear.ratios import adverse_ratios

    p = _load_params(args)
    sources = _parse_sources(args)
    if args.frequencies == "modal":
        from cabctl.linear.modes import modal_frequencies

        lam = modal_frequencies(p)
    else:
        lam = p
    result = adverse_ratios(lam, sources=sources, tolerance_percent=args.tolerance)
    amap = adverse_map(
        lam, f_min_hz=args.fmin, f_max_hz=args.fmax, tolerance_percent=args.tolerance
    )
    doc = {
        "cab": p.name,
        "frequencies": args.frequencies,
        **result.to_dict(),
        "map": amap.to_dict(),
    }
    out.figure("adverse_map.png", amap.plot(sources=sources))
    out.text("ratios.json", _dumps(doc))
    return doc, result.table()


def cmd_bode(args, out: _Output) -> tuple[dict, str]:
    from cabctl.core.signals import AXES
    from cabctl.core.text import Column, format_table
    from cabctl.linear.response import transmissibility

    p = _load_params(args)
    tr = transmissibility(p, f_min_hz=args.fmin, f_max_hz=args.fmax, model=args.model)
    doc = {"cab": p.name, **tr.to_dict()}
    out.figure("bode.png", tr.plot())
    out.text("bode.json", _dumps(doc))

    def peak(v: dict) -> str:
        return f"{v['peak']:>10.3f} @ {v['frequency_hz']:6.2f} Hz"

    columns = (Column("pattern", 14), *(Column(f"seat {a}", 22, ">", peak) for a in AXES))
    rows = [(pattern, *(by_axis[a] for a in AXES)) for pattern, by_axis in tr.peaks().items()]
    title = f"peak transmissibility frame -> seat acceleration ({args.model} model)"
    return doc, format_table(columns, rows, title=title)


def cmd_poles(args, out: _Output) -> tuple[dict, str]:
    from cabctl.core.plotting import pole_map
    from cabctl.linear.modes import coupled_modes

    p = _load_params(args)
    sets = [coupled_modes(p, m) for m in ("general", "eq10")]
    doc = {"cab": p.name, "models": {ms.model: ms.to_dict() for ms in sets}}
    out.figure("poles.png", pole_map(*sets, title=f"Pole map, {p.name} cab"))
    out.text("poles.json", _dumps(doc))
    return doc, "\n\n".join(ms.table() for ms in sets)


def cmd_locus(args, out: _Output) -> tuple[dict, str]:
    from cabctl.core.text import Column, format_table
    from cabctl.linear.locus import damping_locus

    p = _load_params(args)
    loc = damping_locus(p, steps=args.steps, model=args.model)
    doc = {"cab": p.name, **loc.to_dict()}
    out.figure("locus.png", loc.plot())
    out.text("locus.json", _dumps(doc))
    rows = [
        (
            b["motion"],
            (b["natural_frequency_hz_at_k_min"], b["natural_frequency_hz_at_k_max"]),
            (b["damping_ratio_at_k_min"], b["damping_ratio_at_k_max"]),
        )
        for b in doc["branches"]
    ]

    def ends(v: tuple[float, float]) -> str:
        return f"{v[0]:>8.3f} -> {v[1]:<6.3f}"

    columns = (
        Column(("motion", ""), 13),
        Column(("f_n [Hz]", "k_min -> k_max"), 18, ">", ends),
        Column(("zeta [-]", "k_min -> k_max"), 18, ">", ends),
    )
    title = f"damping locus, k_z from k_min to k_max ({args.model} model)"
    return doc, format_table(columns, rows, title=title)


def _parse_x0(items) -> dict[str, float]:
    x0 = {}
    for text in items or []:
        name, sep, value = text.partition("=")
        if not sep:
            raise UsageError(f"--x0 {text!r}: expected NAME=VALUE, e.g. theta=0.01")
        try:
            x0[name.strip()] = float(value)
        except ValueError:
            raise UsageError(f"--x0 {text!r}: {value!r} is not a number") from None
    return x0


#: What the figure and the files of ``cabctl simulate`` take, as a multiple of the record:
#: matplotlib keeps float copies and paths of the 14 plotted lines (about 1.3 records).
_SIMULATE_OUTPUT_FACTOR = 2.5


def _check_simulation_memory(
    p, controller, horizon: str, t_end: float, every: int, limit_mb
) -> None:
    """Refuse a simulation whose record, figure and files would exceed the memory limit,
    before anything is computed (the engine's estimate needs no compilation)."""

    from cabctl.core.resources import check_memory
    from cabctl.sim.engine import get_engine

    if every < 1:
        raise UsageError(f"--record-every {every}: must be a whole number >= 1")
    if limit_mb is not None:
        check_number("--memory-limit", limit_mb, "MB", positive=True)
    engine = get_engine(p, controller)
    n_control = engine.control_steps(t_end)
    check_memory(
        f"{horizon} with --record-every {every}",
        _SIMULATE_OUTPUT_FACTOR * engine.record_bytes(n_control, every),
        limit_mb,
        "record every N-th step (--record-every N), shorten the run or raise --memory-limit",
    )


def cmd_simulate(args, out: _Output) -> tuple[dict, str]:
    from cabctl.excitation import parse_excitation
    from cabctl.sim.simulation import simulate
    from controllers import Passive

    p = _load_params(args)
    excitation = None if args.excitation == "none" else parse_excitation(args.excitation)
    t_end = args.t_end
    if t_end is None:
        hint = getattr(excitation, "duration_hint", None)
        t_end = hint if hint else 10.0
    controller = None
    if args.damping is not None:
        controller = Passive(k_z=check_number("--damping", args.damping, "N s/m", nonnegative=True))
    every = args.record_every
    horizon = f"--t-end {t_end:g} s" if args.t_end is not None else f"t_end {t_end:g} s"
    if args.t_end is None and t_end != 10.0:
        horizon = f"the excitation's length {t_end:g} s (give --t-end to shorten it)"
    _check_simulation_memory(p, controller, horizon, t_end, every, args.memory_limit)
    result = simulate(
        p,
        excitation,
        controller,
        t_end=t_end,
        x0=_parse_x0(args.x0),
        record_every=every,
        memory_limit_mb=args.memory_limit,
    )
    summary = result.summary()
    doc = {
        "cab": p.name,
        "excitation": args.excitation,
        "controller": result.info["controller"],
        "summary": summary,
    }
    out.figure("simulation.png", result.plot())
    histories = f"simulation.{args.format}"
    path = out.path(histories)
    result.save(path)
    out.files[histories] = path
    out.text("simulation.json", _dumps(doc))
    lines = [f"simulated {summary['t_end_s']:.3f} s of the {p.name} cab, {args.excitation}"]
    lines += [f"  {k:<22} {v:.6g}" for k, v in summary.items() if k != "t_end_s"]
    return doc, "\n".join(lines)


def cmd_suppress(args, out: _Output) -> tuple[dict, str]:
    from cabctl.design.scenarios import scenario
    from cabctl.design.suppress import compare_laws

    p = _load_params(args)
    scenario(args.scenario, p)  # both names checked before any run
    if args.road != "none":
        scenario(args.road, p)
    comparison = compare_laws(p, args.scenario)
    doc = {"cab": p.name, **comparison.to_dict()}
    out.figure("suppress_histories.png", comparison.plot_histories())
    out.figure("suppress_metrics.png", comparison.plot_metrics())
    text = comparison.table()
    if args.road != "none":  # comfort where the cab is stable, next to suppression
        road = compare_laws(p, args.road)
        doc["road"] = road.to_dict()
        out.figure("suppress_road_histories.png", road.plot_histories())
        out.figure("suppress_road_metrics.png", road.plot_metrics())
        text = f"{text}\n\n{road.table()}"
    out.text("suppress.json", _dumps(doc))
    return doc, text


def cmd_cache(args, out: _Output) -> tuple[dict, str]:
    from cabctl.sim.library_cache import cache_info, clear_cache

    cleared = clear_cache() if args.clear else None
    info = cache_info()
    doc = {**info, "cleared": cleared}
    out.text("cache.json", _dumps(doc))
    source = "CABCTL_CACHE" if info["configured_by"] == "CABCTL_CACHE" else "default"
    lines = [f"cache folder   {info['folder']} ({source})"]
    if not info["usable"]:
        lines.append(f"  not usable: {info['problem']}; runs use a temporary folder each")
    lines += [
        f"entries        {info['entries']} compiled libraries, {info['size_mb']:.2f} MB",
        f"cap            {info['cap_mb']:g} MB (CABCTL_CACHE_MAX_MB), least recently "
        "loaded pruned first",
        f"temporaries    {info['temporaries']} (unfinished builds)",
    ]
    if cleared is not None:
        line = (
            f"cleared        {cleared['entries']} libraries ({cleared['size_mb']:.2f} MB), "
            f"{cleared['temporaries']} temporaries"
        )
        if cleared["busy"]:
            line += f"; {cleared['busy']} left, being built by another process"
        lines.append(line)
    return doc, "\n".join(lines)


# ------------------------------------------------------------------------------ parser
def _span(option: str, text: str, unit: str) -> tuple[float, float]:
    """``LOW:HIGH`` as two increasing positive numbers, or a UsageError naming the option."""
    parts = text.split(":")
    try:
        low, high = (float(v) for v in parts)
    except ValueError:
        raise UsageError(f"{option} = {text!r}: expected LOW:HIGH [{unit}], e.g. 0.3:3") from None
    if not (math.isfinite(low) and math.isfinite(high) and 0 < low < high):
        raise UsageError(f"{option} = {text!r} [{unit}]: expected 0 < LOW < HIGH")
    return low, high


def _grid(text: str) -> tuple[int, int]:
    """``NFxNA``: frequencies by amplitudes, each 2 .. 200."""
    try:
        nf, na = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise UsageError(f"--grid = {text!r}: expected NFxNA, e.g. 40x30") from None
    if not (2 <= nf <= 200 and 2 <= na <= 200):
        raise UsageError(f"--grid = {text!r}: each count must be 2 .. 200")
    return nf, na


def _damping_choice(text: str | None):
    """``--damping`` of the stability commands: None, soft, hard or a number [N s/m]."""
    if text is None or text in ("soft", "hard"):
        return text
    from cabctl.cab.ranges import RANGES

    try:
        value = float(text)
    except ValueError:
        raise UsageError(
            f"--damping = {text!r}: expected soft, hard or a damping [N s/m]"
        ) from None
    return check_number("--damping", value, "N s/m", nonnegative=True, limits=RANGES["damping"])


def cmd_stability(args, out: _Output) -> tuple[dict, str]:
    from cabctl.floquet import stability_chart

    p = _load_params(args)
    f0, f1 = _span("--f-span", args.f_span, "Hz")
    a0, a1 = _span("--a-span", args.a_span, "m")
    nf, na = _grid(args.grid)
    chart = stability_chart(
        p,
        args.pattern,
        np.linspace(f0, f1, nf),
        np.linspace(a0, a1, na),
        _damping_choice(args.damping),
        axis=args.axis,
    )
    doc = chart.to_dict()
    out.figure("stability_chart.png", chart.plot())
    out.text("stability.json", _dumps(doc))
    lines = [
        f"Floquet stability, frame {chart.pattern} ({chart.axis}), {nf} x {na} points: "
        f"{doc['unstable_points']} unstable",
        f"{'f [Hz]':>8}  {'threshold [mm]':>14}  {'worst rate [1/s]':>16}  motion",
    ]
    for j, f in enumerate(chart.frequencies_hz):
        unstable = np.nonzero(chart.unstable[:, j])[0]
        if unstable.size == 0:
            continue
        i = unstable[0]
        worst = unstable[int(np.nanargmax(chart.growth_rate_per_s[unstable, j]))]
        lines.append(
            f"{f:>8.3f}  {1e3 * chart.amplitudes_m[i]:>14.1f}  "
            f"{chart.growth_rate_per_s[worst, j]:>16.3f}  {chart.motion[worst, j]}"
        )
    return doc, "\n".join(lines)


def _study_folder(args) -> str:
    """A sweep's results folder without ``--out``: ``<spec>_study`` beside the spec, so
    running the same spec again resumes it."""
    spec = Path(args.spec)
    return str(spec.with_name(f"{spec.stem}_study"))


def cmd_sweep(args, out: _Output) -> tuple[dict, str]:
    from cabctl.design.execution import check_cluster
    from cabctl.design.study import STORE_NAME, run_study
    from cabctl.design.study_spec import load_spec

    spec = load_spec(args.spec)  # every name and value checked before any run
    workers = check_number(
        "--workers", 2 if args.workers is None else args.workers, "-", positive=True
    )
    batch = check_number("--batch", args.batch, "runs", positive=True)
    if workers != int(workers) or batch != int(batch):
        raise UsageError(f"--workers {workers:g} / --batch {batch:g}: expected whole numbers")
    if args.threads and args.cluster is not None:
        raise UsageError("sweep: --threads and --cluster exclude each other")
    # processes by default: a run's Python preparation on one thread holds up the compiled
    # calls of the others (docs/performance.md), so threads gain little
    mode = (
        "dask"
        if check_cluster(args.cluster) is not None
        else "threads"
        if args.threads
        else "processes"
    )
    study = run_study(
        spec,
        args.out,
        mode=mode,
        workers=int(workers),
        cluster=args.cluster,
        batch_runs=int(batch),
        progress=not args.json,
    )
    doc = study.to_dict()
    for (scenario, law), front in study.fronts.items():
        if len(front.names) >= 2:
            out.figure(f"pareto_{scenario}_{law}.png", front.plot())
    out.text("sweep.json", _dumps(doc))
    lines = [
        f"sweep: {study.runs} runs, {study.new} run now, {study.reused} already in "
        f"{args.out}/{STORE_NAME} ({study.info['mode']}, {study.info['workers']} workers, "
        f"{study.info['seconds']:.1f} s)"
    ]
    for (scenario, law), front in study.fronts.items():
        lines.append(f"Pareto front, {scenario} / {law}: {len(front.indices)} designs")
        for row in front.table(labels=study.labels[(scenario, law)]):
            design = ", ".join(f"{k} = {v:g}" for k, v in row.pop("design").items())
            values = ", ".join(f"{k} = {v:.4g}" for k, v in row.items())
            lines.append(f"  {design}: {values}")
    return doc, "\n".join(lines)


def _parse_bounds(items) -> dict:
    """``--bounds NAME=LOW:HIGH`` (or ``LOW:HIGH`` for the one tuned parameter, as
    ``"*"``) as ``{name: (low, high)}``; the library checks the names and the values."""
    bounds = {}
    for text in items or []:
        name, sep, span = text.rpartition("=")
        name = name.strip() if sep else "*"
        parts = span.split(":")
        try:
            low, high = (float(v) for v in parts)
        except ValueError:
            raise UsageError(
                f"--bounds {text!r}: expected NAME=LOW:HIGH, e.g. k_z=1000:6000 [N s/m]"
            ) from None
        if name in bounds:
            raise UsageError(f"--bounds {text!r}: {name} given twice")
        bounds[name] = (low, high)
    return bounds


def _parse_seeds(text: str | None) -> list[int] | None:
    """``--seeds 1,2,3`` as a list of whole numbers."""
    if text is None:
        return None
    try:
        return [int(v) for v in text.split(",")]
    except ValueError:
        raise UsageError(f"--seeds {text!r}: expected whole numbers separated by commas") from None


def cmd_tune(args, out: _Output) -> tuple[dict, str]:
    from cabctl.core.validation import check_choice
    from cabctl.design.tune import PRESETS, tune_preset

    p = _load_params(args)
    law = check_choice("law", args.law, PRESETS)
    bounds = _parse_bounds(args.bounds)
    if "*" in bounds:
        if len(bounds) > 1 or args.per_axle or law == "triggered":
            raise UsageError(
                "--bounds LOW:HIGH without a name is for one tuned parameter only; give "
                "NAME=LOW:HIGH (k_z_front, alarm_level, ...)"
            )
        bounds = {"k_z" if law == "passive" else "k_sky": bounds["*"]}
    if args.stroke_limit is not None:
        check_number("--stroke-limit", args.stroke_limit, "m", positive=True)
    if args.roll_limit is not None:
        check_number("--roll-limit", args.roll_limit, "rad", positive=True)
    result = tune_preset(
        p,
        law,
        road=args.road,
        seeds=_parse_seeds(args.seeds),
        t_end=args.t_end,
        stroke_limit_m=args.stroke_limit,
        instability=None if args.no_stability else args.instability,
        roll_limit_rad=args.roll_limit,
        per_axle=args.per_axle,
        bounds=bounds or None,
        method=args.method,
        points=args.points,
        rounds=args.rounds,
    ).require_feasible()  # no feasible point: one error line, nothing written
    doc = {"cab": p.name, **result.to_dict()}
    out.figure("tune.png", result.plot())
    out.text("tune.json", _dumps(doc))
    return doc, result.table()


def _hz_list(omega) -> str:
    """Angular frequencies [rad/s] as a list in Hz, or "none"."""
    return ", ".join(f"{w / (2 * math.pi):.3f}" for w in omega) or "none"


def cmd_frequency_response(args, out: _Output) -> tuple[dict, str]:
    from cabctl.floquet import frequency_response

    p = _load_params(args)
    f0, f1 = _span("--f-span", args.f_span, "Hz")
    fr = frequency_response(
        p,
        args.pattern,
        args.amplitude,
        (f0, f1),
        _damping_choice(args.damping),
        axis=args.axis,
        switch=not args.main_only,
    )
    doc = fr.to_dict()
    out.figure("frequency_response.png", fr.plot())
    out.text("frequency_response.json", _dumps(doc))
    lines = [
        f"frequency response, frame {fr.pattern} {1e3 * fr.amplitude_m:g} mm ({fr.axis}), "
        f"{len(fr.branches)} branch(es)"
    ]
    for k, b in enumerate(fr.branches):
        f = b.omega / (2 * math.pi)
        seat = np.max([fr.response(f"seat_acceleration_{a}", k) for a in "xyz"], axis=0)
        i = int(np.argmax(seat))
        unstable = f[~b.stable]
        lines += [
            f"branch {k + 1}{' (main)' if k == 0 else ''}: {len(f)} points, "
            f"{f.min():.3f} .. {f.max():.3f} Hz, ends: {b.end}",
            f"  folds (jumps) [Hz]             : {_hz_list(b.folds)}",
            f"  branch points [Hz]             : {_hz_list(b.branch_points)}",
            f"  largest seat acceleration      : {seat[i]:.3f} m/s^2 at {f[i]:.3f} Hz",
            f"  largest stroke amplitude       : {1e3 * fr.largest_stroke_m(k).max():.1f} mm",
            "  unstable response [Hz]         : "
            + (f"{unstable.min():.3f} .. {unstable.max():.3f}" if unstable.size else "none"),
        ]
    return doc, "\n".join(lines)


def build_parser() -> argparse.ArgumentParser:
    common = _Parser(add_help=False)
    common.add_argument(
        "--params", metavar="FILE.toml", help="cab parameters (default: built-in cab)"
    )
    common.add_argument("--json", action="store_true", help="print one JSON document")
    common.add_argument("--out", metavar="DIR", help="write figures and a JSON summary here")
    model = _Parser(add_help=False)
    model.add_argument(
        "--model",
        choices=("general", "eq10"),
        default="general",
        help="linear model: exact small-motion with preload, or the paper's Eq. 10",
    )

    parser = _Parser(prog="cabctl", description="Semi-active damping of suspended truck cabs.")
    parser.add_argument("--version", action="version", version="cabctl 0.1.0")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    p = sub.add_parser("params", parents=[common], help="print the effective parameters")
    p.add_argument("--template", action="store_true", help="print an annotated template")
    p.set_defaults(func=cmd_params)

    p = sub.add_parser("modes", parents=[common, model], help="natural frequencies and modes")
    p.set_defaults(func=cmd_modes)

    p = sub.add_parser("ratios", parents=[common], help="adverse frequency ratios (Table 1)")
    p.add_argument(
        "--source",
        action="append",
        metavar="NAME=HZ",
        help="an excitation source; repeat for more (default: typical truck set)",
    )
    p.add_argument("--speed", type=float, metavar="KM/H", help="vehicle speed [km/h]")
    p.add_argument("--wavelength", type=float, metavar="M", help="road wavelength [m]")
    p.add_argument(
        "--tolerance",
        type=float,
        default=10.0,
        metavar="PCT",
        help="detuning tolerance [%%] (default 10)",
    )
    p.add_argument(
        "--frequencies",
        choices=("eq11", "modal"),
        default="eq11",
        help="lambda1..6 from Eq. 11 (partial, the paper's) or from the coupled "
        "modes of the general model (lambda4 = roll mode, lambda5 = pitch, ...)",
    )
    p.add_argument("--fmin", type=float, default=0.2, help="map range start [Hz]")
    p.add_argument("--fmax", type=float, default=20.0, help="map range end [Hz]")
    p.set_defaults(func=cmd_ratios)

    p = sub.add_parser("bode", parents=[common, model], help="frame-to-seat transmissibility")
    p.add_argument("--fmin", type=float, default=0.1, help="start frequency [Hz]")
    p.add_argument("--fmax", type=float, default=30.0, help="end frequency [Hz]")
    p.set_defaults(func=cmd_bode)

    p = sub.add_parser("poles", parents=[common], help="pole map of both linear models")
    p.set_defaults(func=cmd_poles)

    p = sub.add_parser("simulate", parents=[common], help="simulate the nonlinear cab")
    p.add_argument(
        "--excitation",
        default="none",
        metavar="SPEC",
        help="frame motion, e.g. sine:amplitude=0.005,frequency=1,pattern=torsion; "
        "sweep:..., bump:..., road:class=C,speed_kmh=60 (default none)",
    )
    p.add_argument(
        "--t-end",
        type=float,
        metavar="S",
        help="simulated time [s] (default: the excitation's natural length or 10)",
    )
    p.add_argument(
        "--x0",
        action="append",
        metavar="NAME=VALUE",
        help="initial state offset, e.g. theta=0.01 [rad]; repeat for more",
    )
    p.add_argument(
        "--record-every",
        type=int,
        default=1,
        metavar="N",
        help="keep every N-th integration step (and the last) in the files and figure; "
        "the summary stays exact (default 1)",
    )
    p.add_argument(
        "--memory-limit",
        type=float,
        metavar="MB",
        help="refuse a run that would need more memory [MB] (default: half of the "
        "available memory, or $CABCTL_MEMORY_LIMIT_MB)",
    )
    p.add_argument(
        "--damping",
        type=float,
        metavar="N_S_M",
        help="passive damping of every mount [N s/m] (default: the cab's)",
    )
    p.add_argument(
        "--format",
        choices=("npz", "csv"),
        default="npz",
        help="time-history file format (default npz)",
    )
    p.set_defaults(func=cmd_simulate)

    p = sub.add_parser(
        "suppress", parents=[common], help="compare damper laws on a scenario (the main job)"
    )
    p.add_argument(
        "--scenario",
        default="parametric_roll",
        help="parametric_roll (default), roll_resonance, pitch_resonance, "
        "accelerating, random_road",
    )
    p.add_argument(
        "--road",
        default="random_road",
        help="a second scenario run alongside, for comfort where the cab is stable "
        "(default random_road; none: skip)",
    )
    p.set_defaults(func=cmd_suppress)

    p = sub.add_parser("locus", parents=[common, model], help="poles versus damper setting")
    p.add_argument("--steps", type=int, default=61, help="number of k_z settings")
    p.set_defaults(func=cmd_locus)

    def periodic(p):
        p.add_argument(
            "--pattern",
            default="heave",
            choices=("heave", "torsion", "bending", "warp"),
            help="frame pattern (default heave)",
        )
        p.add_argument("--axis", default="z", choices=("x", "y", "z"), help="direction")
        p.add_argument(
            "--damping",
            metavar="soft|hard|N_S_M",
            help="fixed dampers: k_min, k_max or one value [N s/m] (default: the cab's)",
        )

    p = sub.add_parser(
        "stability", parents=[common], help="Floquet stability chart under a frame sine"
    )
    periodic(p)
    p.add_argument("--f-span", default="0.3:3", metavar="LOW:HIGH", help="frequencies [Hz]")
    p.add_argument("--a-span", default="0.005:0.04", metavar="LOW:HIGH", help="amplitudes [m]")
    p.add_argument("--grid", default="40x30", metavar="NFxNA", help="points (default 40x30)")
    p.set_defaults(func=cmd_stability)

    p = sub.add_parser(
        "frequency-response",
        parents=[common],
        help="branches of periodic responses over frequency, with folds (jumps)",
    )
    periodic(p)
    p.add_argument("--amplitude", type=float, default=0.005, help="frame amplitude [m]")
    p.add_argument("--f-span", default="0.2:2", metavar="LOW:HIGH", help="frequencies [Hz]")
    p.add_argument(
        "--main-only",
        action="store_true",
        help="follow only the main branch, not the branches crossing it at its branch points",
    )
    p.set_defaults(func=cmd_frequency_response)

    p = sub.add_parser(
        "sweep",
        parents=[common],
        help="a design study from a sweep spec: every run stored as it finishes, Pareto fronts",
    )
    p.add_argument("spec", metavar="SPEC.toml", help="the sweep spec")
    p.add_argument(
        "--workers",
        type=float,
        default=None,
        help="worker processes (threads with --threads; the LocalCluster's workers with "
        "--cluster local) (default 2)",
    )
    p.add_argument(
        "--threads",
        action="store_true",
        help="run in --workers threads of this process instead of processes",
    )
    p.add_argument(
        "--cluster",
        metavar="local|tcp://HOST:PORT",
        help="run on a Dask cluster: a LocalCluster of --workers, or a running scheduler",
    )
    p.add_argument("--batch", type=float, default=32, help="runs per task (default 32)")
    p.set_defaults(func=cmd_sweep, default_out=_study_folder)

    p = sub.add_parser(
        "tune",
        parents=[common],
        help="tune a damper law: least seat a_w on a road, within a stroke limit, stable",
    )
    p.add_argument("law", metavar="LAW", help="passive (k_z), skyhook (k_sky) or triggered")
    p.add_argument(
        "--road",
        default="random_road",
        metavar="SPEC|NAME",
        help="the road: a scenario or an excitation spec (default random_road: ISO 8608 "
        "class C, 60 km/h, seed 1, 30 s)",
    )
    p.add_argument(
        "--seeds", metavar="N,N,...", help="road seeds to average a_w over (default the road's)"
    )
    p.add_argument("--t-end", type=float, metavar="S", help="road horizon [s] (default 30)")
    p.add_argument(
        "--stroke-limit",
        type=float,
        metavar="M",
        help="largest mount stroke allowed on the road [m] (default: the free stroke to "
        "the end stops, 0.035 on the default cab)",
    )
    stability = p.add_mutually_exclusive_group()
    stability.add_argument(
        "--instability",
        default="parametric_roll",
        metavar="SPEC|NAME",
        help="where the law must stay stable (default parametric_roll): Floquet for "
        "passive, a simulation for the switching laws",
    )
    stability.add_argument("--no-stability", action="store_true", help="do not check stability")
    p.add_argument(
        "--roll-limit",
        type=float,
        metavar="RAD",
        help="switching laws: largest peak roll on the instability run [rad] (default "
        "twice the initial roll, 0.002; passive laws are judged by Floquet instead)",
    )
    p.add_argument("--per-axle", action="store_true", help="passive, skyhook: one value per axle")
    p.add_argument(
        "--bounds",
        action="append",
        metavar="NAME=LOW:HIGH",
        help="search bounds of a tuned parameter; repeat for more (default k_min:k_max; "
        "alarm_level=0.05:3, release_level=0:1, drift_per_s=0:1)",
    )
    p.add_argument(
        "--method",
        default="refine",
        metavar="refine|brent|grid",
        help="refine: a coarse grid, then grids at half the spacing around the best "
        "point (default); brent: the coarse grid, then bounded Brent (one parameter); "
        "grid: the coarse grid alone",
    )
    p.add_argument(
        "--points",
        type=int,
        metavar="N",
        help="coarse grid points per parameter (default 11, 7, 5 for 1, 2, 3 parameters)",
    )
    p.add_argument(
        "--rounds",
        type=int,
        metavar="N",
        help="refinement rounds, each halving the spacing (default 6, 5, 4)",
    )
    p.set_defaults(func=cmd_tune)

    p = sub.add_parser("cache", parents=[common], help="the compiled-library cache")
    p.add_argument("--clear", action="store_true", help="remove every cached library and temporary")
    p.set_defaults(func=cmd_cache)
    return parser


def _run(argv: list[str] | None, signals: _Signals, outputs: list[_Output]) -> int:
    """Parse, run the command, write stdout, commit ``--out``; the exit status."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help, --version: argparse printed, and exits
        _write_stdout("")
        return exc.code if isinstance(exc.code, int) else 0
    _check_paths(args)
    _import_libraries()
    _check_options(args)
    if getattr(args, "out", None) is None and getattr(args, "default_out", None) is not None:
        args.out = args.default_out(args)
    with signals.held():  # the temporary folder is made and registered, or not made
        out = _Output(getattr(args, "out", None))
        outputs.append(out)
    with warnings.catch_warnings(record=True) as caught:
        doc, text = args.func(args, out)
        destinations = out.check()  # a destination that cannot be written fails here
        if getattr(args, "json", False):
            result = _dumps(doc) + "\n"
        else:
            result = text + "\n" + "".join(f"wrote {path}\n" for path in destinations)
    # stdout first: if it fails, --out is untouched; the commit then rolls itself back on
    # any failure, and a signal from here on is honoured by that rollback
    try:
        _write_stdout(result)
    except _StdoutError as exc:
        if getattr(args, "out", None):
            raise _StdoutError(f"{exc} (nothing written to --out)") from None
        raise
    signals.defer()
    out.commit(signals)
    for w in caught:
        _report(f"warning: {w.category.__name__}: {_one_line(w.message)}")
    return 0


def _failure(exc: BaseException, signals: _Signals) -> int:
    """Report ``exc`` as the one ``error:`` line; the exit status (a ``SystemExit`` from
    a command, not argparse's, is an internal error too)."""
    if isinstance(exc, KeyboardInterrupt) or signals.raised:
        # a signal, or whatever it broke on its way (an exception of a C extension)
        signum = exc.signum if isinstance(exc, Interrupted) else signals.pending
        _report("error: interrupted")
        return 128 + (signum or signal.SIGINT)
    _report(f"error: {_one_line(_describe(exc))}")
    return EXIT_ERROR


def _close(outputs: list[_Output]) -> None:
    for out in outputs:
        out.close()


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
        which a handler installed for the run turns into :class:`Interrupted`.
    """
    signals = _Signals()
    outputs: list[_Output] = []
    status = EXIT_ERROR
    try:
        try:
            signals.install()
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
        _settle_stdout()
        signals.restore()
    return status


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
