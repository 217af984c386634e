"""The on-disk cache of compiled libraries: each built once, verified, shared by processes.

A library is keyed by the SHA-256 of its C source, the compiler command, the CasADi version
and the processor, and kept as ``<cache>/<name>-<key>.so``; :func:`load_library` loads it,
building it with the C compiler only when it is not there yet, so a second process pays no
compile time. The C source comes from :mod:`cabctl.sim.codegen`.

Where
    ``$CABCTL_CACHE``, else ``~/.cache/cabctl`` (created if need be). Where that cannot
    hold the cache (a file, a path that cannot be created, a folder others could replace
    libraries in), a ``RuntimeWarning`` names ``CABCTL_CACHE`` and the problem, and the
    process uses a temporary folder ``cabctl-cache-*`` instead, removed at exit. A folder
    it can read but not write (another user's, a shared one) is read-only: its libraries
    are loaded, after the same checks, and new ones are built in the temporary folder,
    with one warning. A folder that refuses a new library while one is built (a full disk,
    a quota, a read-only file system, permissions: ``ENOSPC``, ``EDQUOT``, ``EROFS``,
    ``EACCES``, ``EPERM``, from cabctl's own writes or the compiler's) becomes read-only
    for the rest of the process the same way: one warning, nothing of the failed build
    left behind, the library built again in the temporary folder with the same compiler
    and flags (so the same numbers, to the bit). Only where that fails too is the run left
    to CasADi's virtual machine (:mod:`cabctl.sim.codegen`).
Entries
    ``<name>-<key>.so`` (the library), ``<name>-<key>.json`` (its sidecar) and
    ``<name>-<key>.lock`` (the lock file of its builds). The sidecar is a JSON object:
    ``format`` (1), ``name``, ``key``, ``library`` (file name), ``size`` [bytes], ``sha256``
    (hex digest of the library file), ``symbols`` (what it exports for
    ``casadi.external``, checked in the built file), ``compiler`` (command and flags),
    ``casadi`` (version) and ``built`` (UTC time).
Verification
    A library is loaded only once its size and SHA-256 match its sidecar, and the
    sidecar's name, key and symbols match the function asked for: a damaged file is never
    handed to the dynamic loader (a truncated library it maps is a bus error), and a valid
    library of something else under the name fails the hash. On any mismatch -- sidecar
    missing or damaged, wrong size, wrong hash, wrong symbols -- a ``RuntimeWarning`` says
    what was wrong and the library is rebuilt. The hash is computed once per process per
    library file (a fraction of a millisecond for the ~0.1-0.6 MB libraries of a cab).
Trust
    Loading a library runs its code, and its sidecar is written by whoever wrote the
    library, so the hash proves the file intact, not harmless. A library is loaded only
    where no one but the trusted could have written it: it is a regular file (not a
    symbolic link), not writable by every user, writable by its group only if that is the
    cache folder's group and the folder is shared with it (group-writable, and you are a
    member), and it belongs to you, to root, to the cache folder's owner or to a member
    of that shared group. A cache folder writable by every user (or by a group you are not
    in) without the sticky bit is refused as a whole: anyone could replace a library in it.
    A library that fails these checks is treated as damaged: a warning says why, and it is
    rebuilt (in the temporary folder where the cache cannot take it). The folders above
    the cache folder are not checked. cabctl's own libraries are published with mode 0755
    (sidecars 0644), whatever the umask.
Concurrency
    A build holds an exclusive ``flock`` on the entry's lock file and checks again, under
    it, whether another process has built the entry meanwhile: processes starting on an
    empty cache compile once and all load the one library. The build happens in a folder
    ``<name>-<key>.<random>.tmp`` in the cache; library, then sidecar, enter by
    ``os.replace`` (atomic), so no process sees a half-written file.
Interruptions
    Any exception during a build (``KeyboardInterrupt``, the ``SystemExit`` of a SIGTERM
    handler) kills the compiler with every process it started and removes the temporary
    folder. Temporaries left by a killed process (SIGKILL) are removed by a later build
    once :data:`STALE_AGE_S` (1 h) old, and by pruning or ``cabctl cache --clear`` at once,
    provided no build holds the entry's lock.
Size cap
    After each build, if the entries take more than ``$CABCTL_CACHE_MAX_MB`` (default
    :data:`CACHE_MAX_MB`, 200 MB of 10**6 bytes), the least recently loaded ones are
    deleted down to the cap, never the one just built (:func:`prune_cache`). Each load
    sets the library's access time, which is what "recently loaded" reads.
``cabctl cache [--clear] [--json]``
    Shows the folder, the number of entries, their size [MB] and the cap
    (:func:`cache_info`); ``--clear`` removes every entry and temporary not in use by a
    running build (:func:`clear_cache`).
"""

from __future__ import annotations

import atexit
import contextlib
import dataclasses
import errno
import fcntl
import grp
import hashlib
import json
import math
import os
import platform
import pwd
import re
import shutil
import signal
import stat
import subprocess
import tempfile
import threading
import time
import warnings
from pathlib import Path

import casadi as ca

from cabctl.core.progress import notice

__all__ = [
    "CACHE_MAX_MB",
    "COMPILE_S_PER_KB",
    "NOTICE_FROM_S",
    "SIDECAR_FORMAT",
    "STALE_AGE_S",
    "cache_cap_mb",
    "cache_dir",
    "cache_info",
    "clear_cache",
    "compile_counts",
    "compile_notice",
    "configured_cache_dir",
    "load_library",
    "prune_cache",
]

#: Compile time per kB of generated C source, low and high [s/kB], for the notice said
#: when a compile starts: gcc with the flags of cabctl.sim.codegen (-O3), an empty cache,
#: two cores busy with other work,
#: measured 38.3 s for the 640 kB variational chain of ``cabctl stability`` (0.060 s/kB),
#: 9.7 s for the 304 kB simulation chunk (0.032 s/kB), 0.3 s for a 9 kB metrics chunk.
COMPILE_S_PER_KB = (0.03, 0.06)

#: Shortest expected compile that gets a notice [s].
NOTICE_FROM_S = 2.0


def compile_notice(name: str, source_bytes: int) -> str | None:
    """The one line said when the library ``name`` of ``source_bytes`` of C starts to
    compile (once per cache), with its expected time; None for a compile too short to
    mention (under :data:`NOTICE_FROM_S`)."""
    kb = source_bytes / 1e3
    low, high = (max(1, round(kb * rate)) for rate in COMPILE_S_PER_KB)
    if kb * COMPILE_S_PER_KB[1] < NOTICE_FROM_S:
        return None
    return (
        f"compiling the cab model ({name}, {kb:.0f} kB of C), once for this cache: ~{low}-{high} s"
    )


_counts = {"compiles": 0, "loads": 0}
_counts_lock = threading.Lock()


def compile_counts() -> dict[str, int]:
    """What this process has done so far: ``compiles``, the libraries it built with the C
    compiler (a cache miss), and ``loads``, the libraries it loaded (built or found in the
    cache). A sweep reports the differences over its run (:func:`cabctl.sim.batch`)."""
    with _counts_lock:
        return dict(_counts)


def _count(what: str) -> None:
    with _counts_lock:
        _counts[what] += 1


def _key(source: bytes, cc: str, flags: tuple[str, ...]) -> str:
    """Cache key: the generated code, the compiler command, CasADi's version and the
    processor (``-march=native`` code runs only where it was built)."""
    text = " ".join((cc, *flags, ca.__version__, _processor()))
    return hashlib.sha256(source + text.encode()).hexdigest()[:24]


def _processor() -> str:
    """Identity of this processor (model and feature flags), since -march=native code runs
    only where it was built."""
    text = platform.machine()
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as info:
            for line in info:
                if line.startswith(("model name", "flags", "Features")):
                    text += line
                if line.strip() == "":
                    break  # the first processor is enough
    except OSError:
        text += platform.processor()
    return text


#: Default cap of the cache [MB, 10**6 bytes]; ``$CABCTL_CACHE_MAX_MB`` overrides it.
CACHE_MAX_MB = 200.0
#: Age [s] from which a build removes a temporary left in the cache by a killed process.
STALE_AGE_S = 3600.0
#: Layout version of the sidecar ``<name>-<key>.json``.
SIDECAR_FORMAT = 1
#: What follows a function's name in the symbols its library must export.
_SYMBOL_SUFFIXES = (
    "",
    "_checkout",
    "_release",
    "_incref",
    "_decref",
    "_default_in",
    "_n_in",
    "_n_out",
    "_name_in",
    "_name_out",
    "_sparsity_in",
    "_sparsity_out",
    "_work",
    "_work_bytes",
)
_STEM = re.compile(r"[A-Za-z_][A-Za-z0-9_]*-[0-9a-f]{24}")  # "<name>-<key>" of an entry
_KINDS = ("so", "json", "lock")  # an entry's files: library, sidecar, lock
_MISSING = "is not built yet"  # the one problem that needs no warning
#: The errors that mean "this folder takes no new file" (full disk, quota, read-only file
#: system, permissions): a build there is moved to the temporary folder.
_WRITE_ERRNOS = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EACCES, errno.EPERM})
#: The same, as the compiler reports them (the system's message for the error).
_WRITE_MESSAGES = tuple(os.strerror(code) for code in sorted(_WRITE_ERRNOS))
#: Why trust matters, said once with each problem of trust.
_RUNS_CODE = "loading a library runs its code"
_state = threading.Lock()  # guards the process-wide tables below
_folders: dict[str, _Place] = {}  # configured folder -> where its libraries are loaded, built
_temporary: list[Path] = []  # this process's fallback folder, made at most once
_verified: dict[str, tuple] = {}  # library -> (dev, inode, size, mtime, mode, owner, group)
_trusts: dict[str, _Trust] = {}  # folder -> who may have written its libraries


@dataclasses.dataclass
class _Place:
    """Where the libraries of one configured cache folder are loaded from and built in."""

    configured: Path
    read: Path | None  # the configured folder, where its libraries may be loaded
    write: Path  # where builds go: the configured folder, or this process's temporary one


@dataclasses.dataclass(frozen=True)
class _Trust:
    """Who may have written the libraries of a folder: ``users`` (you, root, the folder's
    owner) and the folder's ``group`` where the folder is shared with it (group-writable,
    and you are a member), else None."""

    users: frozenset[int]
    group: int | None


def configured_cache_dir() -> Path:
    """The cache folder asked for: ``$CABCTL_CACHE``, else ``~/.cache/cabctl``."""
    return Path(os.environ.get("CABCTL_CACHE") or Path.home() / ".cache" / "cabctl")


def cache_dir() -> Path:
    """The folder compiled libraries are built in, created if need be.

    Returns
    -------
    pathlib.Path
        :func:`configured_cache_dir` where it is usable. Where it is not (a file, a folder
        without write permission, a path that cannot be created, a folder others could
        replace libraries in), a ``RuntimeWarning`` naming ``CABCTL_CACHE`` and the
        problem, once per process, and a temporary folder ``cabctl-cache-*`` for this
        process, removed at exit (the configured folder's libraries are still loaded where
        it can be read and is safe: module docstring).

    Raises
    ------
    OSError
        Where not even the temporary folder can be made.
    """
    return _place().write


def _place() -> _Place:
    """The configured folder's :class:`_Place`, resolved once per process (with its
    warning)."""
    configured = configured_cache_dir()
    with _state:
        place = _folders.get(str(configured))
        if place is None:
            place = _resolve(configured)
            _folders[str(configured)] = place
    return place


def _resolve(configured: Path) -> _Place:
    """Where ``configured``'s libraries are loaded from and built in; the warning where it
    cannot take builds."""
    problem = _unusable(configured)
    readable = _readable(configured)
    if problem is None:
        return _Place(configured, configured, configured)
    folder = _temporary_folder()
    if readable:
        what = "loading the libraries it holds, building new ones in"
    else:
        what = "using"
    warnings.warn(
        f"cabctl: {_describe(configured)} cannot hold compiled libraries: {problem}; "
        f"{what} the temporary folder {folder} for this process (removed at exit). "
        "Point CABCTL_CACHE at a writable folder.",
        RuntimeWarning,
        stacklevel=4,
    )
    return _Place(configured, configured if readable else None, folder)


def _divert(place: _Place, folder: Path, exc: OSError) -> bool:
    """After ``folder`` (the place's build folder) refused a build with ``exc``: from now on
    build in the temporary folder, with the one warning. False where builds already go to
    the temporary folder (nothing to divert to)."""
    with _state:
        if place.write != folder:
            return True  # another thread diverted meanwhile
        if folder != place.configured:
            return False
        temporary = _temporary_folder()
        place.write = temporary
    reason = exc.strerror or str(exc)
    warnings.warn(
        f"cabctl: {_describe(place.configured)} cannot take a new compiled library "
        f"({reason}); loading the libraries it holds, building new ones in the temporary "
        f"folder {temporary} for this process (removed at exit)",
        RuntimeWarning,
        stacklevel=4,
    )
    return True


def _readable(folder: Path) -> bool:
    """Whether ``folder`` is a folder whose libraries may be loaded: it can be read and no
    untrusted user could replace a library in it."""
    try:
        st = os.stat(folder)
    except OSError:
        return False
    if not stat.S_ISDIR(st.st_mode) or _unsafe(st) is not None:
        return False
    return os.access(folder, os.R_OK | os.X_OK)


def _my_groups() -> set[int]:
    return {os.getegid(), *os.getgroups()}


def _group_name(gid: int) -> str:
    try:
        return repr(grp.getgrgid(gid).gr_name)
    except KeyError:
        return str(gid)


def _unsafe(st: os.stat_result) -> str | None:
    """Why a cache folder of status ``st`` lets an untrusted user replace a library in it:
    writable by every user, or by a group you are not in, without the sticky bit (with
    it, only a file's owner can replace the file)."""
    if st.st_mode & stat.S_ISVTX:
        return None
    who = None
    if st.st_mode & stat.S_IWOTH:
        who = "every user"
    elif st.st_mode & stat.S_IWGRP and st.st_gid not in _my_groups():
        who = f"the group {_group_name(st.st_gid)}, which you are not in"
    if who is None:
        return None
    return (
        f"it is writable by {who}, without the sticky bit, so anyone of them could replace "
        f"a library in it ({_RUNS_CODE})"
    )


def _trust(folder: Path) -> _Trust:
    """Who may have written the libraries of ``folder`` (:class:`_Trust`), once per
    process per folder."""
    with _state:
        trust = _trusts.get(str(folder))
    if trust is None:
        st = os.stat(folder)
        shared = st.st_mode & stat.S_IWGRP and st.st_gid in _my_groups()
        trust = _Trust(frozenset({os.geteuid(), 0, st.st_uid}), st.st_gid if shared else None)
        with _state:
            _trusts[str(folder)] = trust
    return trust


def _member(uid: int, gid: int) -> bool:
    """Whether the user ``uid`` belongs to the group ``gid`` (primary or listed)."""
    try:
        user = pwd.getpwuid(uid)
    except KeyError:
        return False
    if user.pw_gid == gid:
        return True
    try:
        return user.pw_name in grp.getgrgid(gid).gr_mem
    except KeyError:
        return False


def _untrusted(st: os.stat_result, trust: _Trust) -> str | None:
    """Why a library of status ``st`` may have been written by someone not trusted
    (module docstring), as words to follow its path; None where it may be loaded."""
    if not stat.S_ISREG(st.st_mode):
        return f"is not a regular file ({_RUNS_CODE})"
    if st.st_mode & stat.S_IWOTH:
        return f"is writable by every user ({_RUNS_CODE})"
    if st.st_mode & stat.S_IWGRP and st.st_gid != trust.group:
        return (
            f"is writable by the group {_group_name(st.st_gid)}, which the cache folder is "
            f"not shared with ({_RUNS_CODE})"
        )
    if st.st_uid in trust.users:
        return None
    if trust.group is not None and _member(st.st_uid, trust.group):
        return None
    return (
        f"belongs to the user {st.st_uid}, who is not you, root, the cache folder's owner "
        f"or a member of a group it is shared with ({_RUNS_CODE})"
    )


def cache_cap_mb() -> float:
    """The cache's cap [MB, 10**6 bytes]: ``$CABCTL_CACHE_MAX_MB``, else
    :data:`CACHE_MAX_MB` (with a warning where the variable is not a number >= 0)."""
    text = os.environ.get("CABCTL_CACHE_MAX_MB", "").strip()
    if not text:
        return CACHE_MAX_MB
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value >= 0):
        warnings.warn(
            f"cabctl: CABCTL_CACHE_MAX_MB = {text!r} is not a size in MB >= 0; "
            f"capping the cache at the default {CACHE_MAX_MB:g} MB",
            RuntimeWarning,
            stacklevel=2,
        )
        return CACHE_MAX_MB
    return value


def cache_info(folder: Path | str | None = None) -> dict:
    """What the cache holds, without changing it.

    Parameters
    ----------
    folder : path, optional
        The cache folder (default :func:`configured_cache_dir`).

    Returns
    -------
    dict
        ``folder``; ``configured_by`` (``"CABCTL_CACHE"`` or ``"default"``); ``usable`` and
        ``problem`` (None, or why builds would go to a temporary folder); ``readable``
        (whether its libraries are loaded: usable, or read-only); ``entries``
        (compiled libraries); ``size_mb`` (their libraries, sidecars and locks) [MB];
        ``cap_mb`` [MB]; ``temporaries`` (unfinished builds' files and folders).
    """
    folder = configured_cache_dir() if folder is None else Path(folder)
    problem = _unusable(folder, create=False)
    present = folder.is_dir() and (problem is None or _readable(folder))
    entries = _entries(folder) if present else {}
    temporaries = list(folder.glob("*.tmp")) if present else []
    return {
        "folder": str(folder),
        "configured_by": "CABCTL_CACHE" if os.environ.get("CABCTL_CACHE") else "default",
        "usable": problem is None,
        "problem": problem,
        "readable": present,
        "entries": sum(1 for e in entries.values() if e["files"] - {"lock"}),
        "size_mb": sum(e["bytes"] for e in entries.values()) / 1e6,
        "cap_mb": cache_cap_mb(),
        "temporaries": len(temporaries),
    }


def clear_cache(folder: Path | str | None = None) -> dict:
    """Remove every entry of the cache and every temporary no build is using.

    Only the cache's own files (``<name>-<key>.so/.json/.lock`` and ``*.tmp``) go; an entry
    another process is building is left (counted in ``busy``).

    Parameters
    ----------
    folder : path, optional
        The cache folder (default :func:`configured_cache_dir`).

    Returns
    -------
    dict
        ``entries`` removed, ``size_mb`` they took [MB], ``temporaries`` removed, ``busy``
        (entries left because a build holds their lock).
    """
    folder = configured_cache_dir() if folder is None else Path(folder)
    done = {"entries": 0, "size_mb": 0.0, "temporaries": 0, "busy": 0}
    if not folder.is_dir():
        return done
    for stem, entry in _entries(folder).items():
        if _remove_entry(folder, stem) is None:
            done["busy"] += 1
        elif entry["files"] - {"lock"}:
            done["entries"] += 1
            done["size_mb"] += entry["bytes"] / 1e6
    done["temporaries"] = _sweep(folder, min_age_s=0.0)
    return done


def prune_cache(folder: Path | str | None = None, cap_mb: float | None = None, keep=()) -> dict:
    """Delete least-recently-loaded entries until the cache is within its cap, and the
    temporaries no build is using.

    Parameters
    ----------
    folder : path, optional
        The cache folder (default :func:`cache_dir`).
    cap_mb : float, optional
        The cap [MB] (default :func:`cache_cap_mb`).
    keep : iterable of str
        Entries (``<name>-<key>``) never to delete, such as the one just built.

    Returns
    -------
    dict
        ``entries`` deleted, ``size_mb`` the cache now takes [MB], ``temporaries`` removed.
    """
    folder = cache_dir() if folder is None else Path(folder)
    cap = (cache_cap_mb() if cap_mb is None else cap_mb) * 1e6
    entries = _entries(folder)
    total = sum(e["bytes"] for e in entries.values())
    deleted = 0
    for stem, entry in sorted(entries.items(), key=lambda item: item[1]["used"]):
        if total <= cap:
            break
        if stem not in keep and _remove_entry(folder, stem) is not None:
            total -= entry["bytes"]
            deleted += 1
    return {"entries": deleted, "size_mb": total / 1e6, "temporaries": _sweep(folder, 0.0)}


def _describe(folder: Path) -> str:
    if os.environ.get("CABCTL_CACHE"):
        return f"CABCTL_CACHE = {str(folder)!r}"
    return f"the default cache folder {str(folder)!r} (CABCTL_CACHE is unset)"


def _unusable(folder: Path, create: bool = True) -> str | None:
    """Why ``folder`` cannot hold the cache (created first where ``create``), or None."""
    if folder.exists():
        if not folder.is_dir():
            return "it is a file, not a folder"
    else:
        blocker = next((p for p in folder.parents if p.exists()), None)
        if blocker is not None and not blocker.is_dir():
            return f"it cannot be created, {str(blocker)!r} being a file"
        if not create:
            ok = blocker is not None and os.access(blocker, os.W_OK | os.X_OK)
            return None if ok else f"it cannot be created in {str(blocker)!r} (not writable)"
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            return f"it cannot be created ({exc.strerror or exc})"
    try:
        unsafe = _unsafe(os.stat(folder))
    except OSError as exc:
        return f"it cannot be read ({exc.strerror or exc})"
    if unsafe is not None:
        return unsafe
    if not os.access(folder, os.W_OK | os.X_OK):
        return "it is not writable"
    return None


def _temporary_folder() -> Path:
    """This process's fallback cache folder, removed at exit."""
    if not _temporary:
        folder = Path(tempfile.mkdtemp(prefix="cabctl-cache-"))
        atexit.register(shutil.rmtree, folder, ignore_errors=True)
        _temporary.append(folder)
    return _temporary[0]


@dataclasses.dataclass(frozen=True)
class _Entry:
    """One cached library: ``<folder>/<name>-<key>.so``, its sidecar and its lock file."""

    folder: Path
    stem: str

    @property
    def name(self) -> str:
        return self.stem.rsplit("-", 1)[0]

    @property
    def key(self) -> str:
        return self.stem.rsplit("-", 1)[1]

    @property
    def library(self) -> Path:
        return self.folder / f"{self.stem}.so"

    @property
    def sidecar(self) -> Path:
        return self.folder / f"{self.stem}.json"

    @property
    def lock(self) -> Path:
        return self.folder / f"{self.stem}.lock"


def _symbols(name: str) -> list[str]:
    """The symbols the library of the function ``name`` exports for ``casadi.external``."""
    return [name + suffix for suffix in _SYMBOL_SUFFIXES]


def _load_or_build(entry: _Entry, cc: str, flags, source: str):
    """``(function, None)``: ``entry`` loaded, verified first and (re)built under its lock
    if it is missing or fails verification; or ``(None, why)`` where it cannot be built."""
    for attempt in (1, 2):
        built = False
        if _verify(entry) is not None:
            entry.folder.mkdir(parents=True, exist_ok=True)
            with _locked(entry.lock):
                problem = _verify(entry)  # another process may have built it meanwhile
                if problem is not None:
                    if problem is not _MISSING:
                        _warn(f"compiled library {entry.library} {problem}; rebuilding it")
                    try:
                        _sweep(entry.folder, STALE_AGE_S)
                        said = compile_notice(entry.name, len(source.encode()))
                        if said is not None:
                            notice(said)
                        error = _build(cc, flags, source, entry)
                    finally:
                        if not entry.library.exists():  # failed or interrupted
                            entry.lock.unlink(missing_ok=True)
                    if error is not None:
                        return None, f"{cc} failed: {error}"
                    built = True
                    _count("compiles")
        try:
            function = _load(entry)
        except RuntimeError as exc:  # verified, yet the loader refuses it
            reason = " ".join(str(exc).split())[:300]
            if attempt == 2:
                return None, f"{entry.library} was rebuilt and still does not load: {reason}"
            _warn(f"compiled library {entry.library} does not load ({reason}); rebuilding it")
            _remove_entry(entry.folder, entry.stem, wait=True)
            continue
        if built and _size(entry.folder) > cache_cap_mb() * 1e6:
            prune_cache(entry.folder, keep={entry.stem})
        _count("loads")
        return function, None
    raise AssertionError("unreachable")  # pragma: no cover


def _load(entry: _Entry) -> ca.Function:
    """The verified library of ``entry`` through ``casadi.external``, its access time set
    to now: the cache's "recently used"."""
    try:
        os.utime(entry.library, ns=(time.time_ns(), entry.library.stat().st_mtime_ns))
    except OSError:
        pass  # another user's cache: least-recently-used by build time then
    return ca.external(entry.name, str(entry.library))


def _verify(entry: _Entry) -> str | None:
    """None if ``entry``'s library is the file its sidecar describes (size, SHA-256, name,
    key and symbols) and only the trusted could have written it (module docstring), else
    what is wrong, as words to follow the library's path (:data:`_MISSING` when neither
    file is there). Hashes a file once per process."""
    try:  # not through a symbolic link: what it points to is anyone's
        fd = os.open(entry.library, os.O_RDONLY | os.O_NOFOLLOW | os.O_CLOEXEC)
    except FileNotFoundError:
        return "is missing (its sidecar is left)" if entry.sidecar.exists() else _MISSING
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            return f"is a symbolic link ({_RUNS_CODE})"
        return f"cannot be read ({exc.strerror})"
    with open(fd, "rb") as handle:  # closed below, after the hash
        st = os.fstat(handle.fileno())
        signature = (
            st.st_dev,
            st.st_ino,
            st.st_size,
            st.st_mtime_ns,
            st.st_mode,
            st.st_uid,
            st.st_gid,
        )
        if _verified.get(str(entry.library)) == signature:
            return None
        untrusted = _untrusted(st, _trust(entry.folder))
        if untrusted is not None:
            return untrusted
        meta, problem = _read_sidecar(entry)
        if problem is not None:
            return problem
        if st.st_size != meta["size"]:
            return (
                f"is {st.st_size} bytes where its sidecar says {meta['size']} "
                "(truncated or overwritten)"
            )
        if hashlib.file_digest(handle, "sha256").hexdigest() != meta["sha256"]:
            return "does not match the SHA-256 in its sidecar (overwritten by another file)"
    _verified[str(entry.library)] = signature
    return None


def _read_sidecar(entry: _Entry) -> tuple[dict | None, str | None]:
    """``(sidecar, None)``, or ``(None, what is wrong with it)``."""
    try:
        text = entry.sidecar.read_bytes()
    except FileNotFoundError:
        return None, f"has no sidecar {entry.sidecar.name} (its size and SHA-256) to verify it"
    except OSError as exc:
        return None, f"has an unreadable sidecar {entry.sidecar.name} ({exc.strerror})"
    try:
        meta = json.loads(text)
    except ValueError:  # JSONDecodeError and UnicodeDecodeError
        meta = None
    if not isinstance(meta, dict):
        return None, f"has a damaged sidecar {entry.sidecar.name} (not a JSON object)"
    if meta.get("format") != SIDECAR_FORMAT:
        return None, f"has a sidecar of unknown format {meta.get('format')!r}"
    if (meta.get("name"), meta.get("key")) != (entry.name, entry.key):
        other = f"{meta.get('name')}-{meta.get('key')}"
        return None, f"has a sidecar that describes another library ({other})"
    if meta.get("symbols") != _symbols(entry.name):
        return None, f"has a sidecar listing other symbols than {entry.name}'s"
    size, digest = meta.get("size"), meta.get("sha256")
    if not (
        isinstance(size, int)
        and isinstance(digest, str)
        and re.fullmatch(r"[0-9a-f]{64}", digest) is not None
    ):
        return None, "has a sidecar without a valid size and SHA-256"
    return meta, None


def _build(cc: str, flags: tuple[str, ...], source: str, entry: _Entry) -> str | None:
    """Compile ``source`` and publish ``entry`` (library, then sidecar), holding its lock;
    the compiler's message on failure, else None.

    Everything is made in a folder ``<name>-<key>.<random>.tmp`` of the cache, removed on
    any exit (a failure, ``KeyboardInterrupt``, ``SystemExit``); the library and the
    sidecar enter the cache by ``os.replace``, which is atomic. The folder is made with the
    terminating signals held (:func:`_made_holding_signals`), so it is never made without
    being removed.
    """
    work, release = _made_holding_signals(
        lambda: Path(tempfile.mkdtemp(prefix=f"{entry.stem}.", suffix=".tmp", dir=entry.folder))
    )
    try:
        release()  # a signal held meanwhile is raised here, where the folder is known
        c_file = work / f"{entry.name}.c"
        c_file.write_text(source)
        partial = work / entry.library.name
        error = _run_compiler([cc, *flags, "-o", str(partial), str(c_file), "-lm"])
        if error is not None:
            refused = next((m for m in _WRITE_MESSAGES if m in error), None)
            if refused is not None:  # the folder refused the compiler's output
                code = next(c for c in _WRITE_ERRNOS if os.strerror(c) == refused)
                said = " ".join(error.split())[:200]
                raise OSError(code, f"{refused} (the compiler: {said})")
            return error
        data = partial.read_bytes()
        symbols = _symbols(entry.name)
        missing = [s for s in symbols if b"\0" + s.encode() + b"\0" not in data]
        if missing:
            return f"the library does not export {', '.join(missing)}"
        meta = {
            "format": SIDECAR_FORMAT,
            "name": entry.name,
            "key": entry.key,
            "library": entry.library.name,
            "size": len(data),
            "sha256": hashlib.sha256(data).hexdigest(),
            "symbols": symbols,
            "compiler": [cc, *flags],
            "casadi": ca.__version__,
            "built": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        }
        sidecar = work / entry.sidecar.name
        sidecar.write_text(json.dumps(meta, indent=1) + "\n", encoding="utf-8")
        os.chmod(partial, 0o755)  # whatever the umask: writable by its owner only
        os.chmod(sidecar, 0o644)
        entry.sidecar.unlink(missing_ok=True)  # until both are in, a reader waits for the lock
        try:
            os.replace(partial, entry.library)
            os.replace(sidecar, entry.sidecar)
        except BaseException:  # no library without its sidecar (a failure, or a signal)
            if not entry.sidecar.exists():
                entry.library.unlink(missing_ok=True)
            raise
        return None
    finally:
        shutil.rmtree(work, ignore_errors=True)


def _run_compiler(cmd: list[str]) -> str | None:
    """Run the compiler in a process group of its own; its message on failure, else None.
    Killed, with every process it started, if anything interrupts the wait.

    The terminating signals are held while it starts (:func:`_held_signals`): one raised
    after the fork but before ``process`` is known would leave the compiler running on
    (seen under load: SIGINT as the wrapper of a test compiler had just started)."""
    process, release = _made_holding_signals(
        lambda: subprocess.Popen(
            cmd,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            start_new_session=True,
        )
    )
    try:
        release()  # a signal held meanwhile is raised here, where the compiler is known
        _, err = process.communicate()
    except BaseException:
        try:
            os.killpg(process.pid, signal.SIGKILL)
        except OSError:
            process.kill()
        process.wait()
        raise
    if process.returncode != 0:
        return err.strip() or f"exit status {process.returncode}"
    return None


def _made_holding_signals(make):
    """``(make(), release)``: ``make()`` run with the terminating signals held
    (:func:`_held_signals`), so that what it makes (a folder, a process) is never made
    without its maker knowing it. Call ``release`` first thing in the block that cleans it
    up: a signal held meanwhile is raised there."""
    release = _held_signals()
    try:
        return make(), release
    except BaseException:
        release()
        raise


#: The signals :func:`_held_signals` holds.
_HELD = tuple(getattr(signal, n) for n in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, n))


def _held_signals():
    """Hold SIGINT, SIGTERM and SIGHUP (those with a Python handler) in the main thread;
    returns the function that puts the handlers back and raises again, through them, the
    signals that arrived meanwhile. In another thread (no handler can be set there)
    nothing is held: the signal is the main thread's then, and this build goes on."""
    if threading.current_thread() is not threading.main_thread():
        return lambda: None
    arrived: list[int] = []
    previous = {}
    for sig in _HELD:
        handler = signal.getsignal(sig)
        if callable(handler):  # not SIG_DFL / SIG_IGN / a handler set outside Python
            previous[sig] = signal.signal(sig, lambda signum, frame: arrived.append(signum))

    def release() -> None:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        previous.clear()
        for sig in dict.fromkeys(arrived):
            signal.raise_signal(sig)

    return release


def _acquire(path: Path, wait: bool = True) -> int | None:
    """A descriptor holding an exclusive ``flock`` on ``path`` (created if need be), or
    None where ``wait`` is false and another holds it. Where the file system has no
    ``flock``, the descriptor unlocked (the atomic replacement still guards loads)."""
    while True:
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
        except PermissionError:  # another user's lock file: a lock needs no write access
            fd = os.open(path, os.O_RDONLY | os.O_CLOEXEC)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX if wait else fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            return None
        except OSError:  # no flock here
            return fd
        except BaseException:
            os.close(fd)
            raise
        try:
            held = os.fstat(fd)
            now = os.stat(path)
            if (held.st_dev, held.st_ino) == (now.st_dev, now.st_ino):
                return fd
        except FileNotFoundError:
            pass
        os.close(fd)  # the lock file was removed while we waited: lock its successor


@contextlib.contextmanager
def _locked(path: Path):
    fd = _acquire(path)
    try:
        yield
    finally:
        os.close(fd)


def _remove_entry(folder: Path, stem: str, wait: bool = False) -> int | None:
    """Delete the entry ``stem`` (sidecar, library, lock file) holding its lock; the bytes
    freed, or None where another process holds the lock and ``wait`` is false."""
    entry = _Entry(folder, stem)
    fd = _acquire(entry.lock, wait)
    if fd is None:
        return None
    freed = 0
    try:
        _verified.pop(str(entry.library), None)
        for path in (entry.sidecar, entry.library, entry.lock):  # the lock file while held
            try:
                freed += path.stat().st_size
                path.unlink()
            except FileNotFoundError:
                pass
    finally:
        os.close(fd)
    return freed


def _sweep(folder: Path, min_age_s: float) -> int:
    """Remove the temporaries ``*.tmp`` in ``folder`` at least ``min_age_s`` old [s] whose
    entry's lock is free (no build is making them); how many went."""
    removed = 0
    now = time.time()
    for path in folder.glob("*.tmp"):
        try:
            if now - path.lstat().st_mtime < min_age_s:
                continue
        except FileNotFoundError:
            continue
        stem = path.name.split(".", 1)[0]
        fd = _acquire(folder / f"{stem}.lock", wait=False) if _STEM.fullmatch(stem) else -1
        if fd is None:
            continue  # its build is running
        try:
            if path.is_dir() and not path.is_symlink():
                shutil.rmtree(path, ignore_errors=True)
            else:
                path.unlink(missing_ok=True)
            removed += not path.exists()
            entry = _Entry(folder, stem)
            if fd >= 0 and not (entry.library.exists() or entry.sidecar.exists()):
                entry.lock.unlink(missing_ok=True)  # held: a waiter would lock its successor
        finally:
            if fd >= 0:
                os.close(fd)
    return removed


def _entries(folder: Path) -> dict[str, dict]:
    """The entries in ``folder``: ``{stem: {"files", "bytes", "used"}}``, ``used`` the
    library's access time (when it was last loaded) [ns]."""
    entries: dict[str, dict] = {}
    try:
        items = list(os.scandir(folder))
    except OSError:
        return entries
    for item in items:
        stem, _, kind = item.name.rpartition(".")
        if kind not in _KINDS or not _STEM.fullmatch(stem):
            continue
        try:
            st = item.stat(follow_symlinks=False)
        except OSError:
            continue
        entry = entries.setdefault(stem, {"files": set(), "bytes": 0, "used": 0})
        entry["files"].add(kind)
        entry["bytes"] += st.st_size
        if kind == "so":
            entry["used"] = st.st_atime_ns
        elif "so" not in entry["files"]:
            entry["used"] = max(entry["used"], st.st_mtime_ns)
    return entries


def _size(folder: Path) -> int:
    """Bytes the entries in ``folder`` take."""
    return sum(e["bytes"] for e in _entries(folder).values())


def _warn(message: str) -> None:
    warnings.warn(f"cabctl: {message}", RuntimeWarning, stacklevel=6)


#: Why :func:`load_library` with ``build=False`` returned no function.
NOT_CACHED = "not in the cache (and not built: build=False)"


def load_library(
    name: str, source: str, cc: str, flags, build: bool = True
) -> tuple[ca.Function | None, str | None]:
    """The external function ``name`` of the C ``source``, built with ``cc`` and ``flags``
    where the cache does not hold it yet (module docstring); with ``build=False``, only
    loaded where the cache holds it (else ``(None, NOT_CACHED)``: the caller's choice
    whether a build pays).

    A read-only cache folder's library is loaded where it verifies; else it is built in
    the temporary folder. A build the cache folder refuses (a full disk, permissions) is
    made again in the temporary folder, with one warning.

    Returns
    -------
    (casadi.Function, None), or (None, why)
        The loaded function, or why it could not be built or loaded.

    Raises
    ------
    OSError
        Where no cache folder can be had (:func:`cache_dir`).
    """
    place = _place()
    stem = f"{name}-{_key(source.encode(), cc, flags)}"
    if not build:
        for folder in dict.fromkeys(f for f in (place.read, place.write) if f is not None):
            function, _ = _load_read_only(_Entry(folder, stem))
            if function is not None:
                return function, None
        return None, NOT_CACHED
    if place.read is not None and place.read != place.write:
        function, problem = _load_read_only(_Entry(place.read, stem))
        if function is not None:
            return function, None
        if problem is not _MISSING:
            library = place.read / f"{stem}.so"
            _warn(f"compiled library {library} {problem}; building it in {place.write}")
    while True:
        folder = place.write
        try:
            return _load_or_build(_Entry(folder, stem), cc, flags, source)
        except OSError as exc:
            diverted = exc.errno in _WRITE_ERRNOS and _divert_safely(place, folder, exc)
            if not diverted:
                return None, f"cannot build in {folder}: {exc}"


def _divert_safely(place: _Place, folder: Path, exc: OSError) -> bool:
    """:func:`_divert`, False where not even the temporary folder can be made."""
    try:
        return _divert(place, folder, exc)
    except OSError:
        return False


def _load_read_only(entry: _Entry) -> tuple[ca.Function | None, str | None]:
    """``entry`` of a folder this process does not build in, loaded if it verifies:
    ``(function, None)``, or ``(None, what is wrong)`` (:data:`_MISSING` where it is not
    there)."""
    problem = _verify(entry)
    if problem is not None:
        return None, problem
    try:
        function = _load(entry)
    except RuntimeError as exc:  # verified, yet the loader refuses it
        return None, f"does not load ({' '.join(str(exc).split())[:300]})"
    _count("loads")
    return function, None
