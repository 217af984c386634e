"""Where a command's output goes: stdout, and the files of ``--out`` as one transaction.

The files of a command are written to a temporary folder ``.cabctl-tmp-*`` created inside
the parent of ``--out`` (the same filesystem), so nothing appears in ``--out`` while the
command runs. When the command has succeeded, every destination is checked (not a
directory, writable), the text or JSON is written to stdout and flushed, and only then are
the files moved into ``--out``, one atomic ``os.replace`` each; if any move fails or a
signal arrives, the files already moved are put back, and ``--out`` is left exactly as it
was (files that existed keep their content). The temporary folder is removed on every exit
path.
"""

from __future__ import annotations

import errno
import os
import shutil
import stat
import sys
import tempfile
from pathlib import Path

from cabctl.cli.errors import StdoutError, UsageError, silence, strerror
from cabctl.cli.interrupts import Signals

__all__ = ["TEMP_PREFIX", "Output", "settle_stdout", "write_stdout"]

#: Prefix of the temporary output folders (inside the parent of ``--out``).
TEMP_PREFIX = ".cabctl-tmp-"


def write_stdout(text: str) -> None:
    """Write ``text`` to stdout and flush it, or raise :class:`StdoutError`."""
    stream = sys.stdout
    if stream is None:
        raise StdoutError("cannot write to stdout: it is closed")
    try:
        stream.write(text)
        stream.flush()
    except UnicodeEncodeError as exc:
        silence(stream)
        raise StdoutError(
            f"cannot write to stdout: its encoding {exc.encoding} has no {exc.object[exc.start]!r}"
            " (set PYTHONIOENCODING=utf-8)"
        ) from None
    except (OSError, ValueError) as exc:  # ValueError: a closed file
        silence(stream)
        why = strerror(exc) if isinstance(exc, OSError) else str(exc)
        raise StdoutError(f"cannot write to stdout: {why}") from None


def settle_stdout() -> None:
    """Flush stdout at the end of any run; a broken one is silenced, so that the
    interpreter's own flush at exit does not add a second message."""
    stream = sys.stdout
    if stream is None:
        return
    try:
        stream.flush()
    except (OSError, ValueError):
        silence(stream)


class Output:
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
                    f"--out {str(self.target)!r}: cannot create a temporary folder: {strerror(exc)}"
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
                raise UsageError(f"{where}: {str(dest)!r}: {strerror(exc)}") from None
            if stat.S_ISDIR(mode):
                raise UsageError(f"{where}: {str(dest)!r} is a directory, not a file")
        return [str(target / name) for name in self.files]

    def commit(self, signals: Signals | None = None) -> list[str]:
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
                    f"--out {str(self.target)!r}: cannot write {name}: {strerror(exc)} "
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
