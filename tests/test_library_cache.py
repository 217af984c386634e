"""The compiled-library cache under damage, races, interruptions, a size cap and an
unusable folder; the ``cabctl cache`` command.

A damaged library is never loaded in this process before it is verified: were it, a
truncated one would end the test run with a bus error.
"""

from __future__ import annotations

import fcntl
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import textwrap
import time
import warnings
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

import cabctl.sim.codegen as codegen
import cabctl.sim.library_cache as library_cache

TESTS = Path(__file__).resolve().parent
X = [0.3, -1.2, 2.0]


def target() -> ca.Function:
    x = ca.SX.sym("x", 3)
    return ca.Function("cabctl_cache_f", [x], [ca.sin(x) * ca.sumsqr(x) + ca.exp(-x)])


def foreign() -> ca.Function:
    """Another function under the same name and signature: a valid library of it copied
    over ``target``'s would load, and give other numbers."""
    x = ca.SX.sym("x", 3)
    return ca.Function("cabctl_cache_f", [x], [ca.cos(x) * ca.sumsqr(x) + ca.exp(-x)])


def lru_function(name: str) -> ca.Function:
    x = ca.SX.sym("x", 3)
    return ca.Function(name, [x], [ca.tanh(x) * ca.sumsqr(x)])


def hexes(function: ca.Function) -> list[str]:
    return [float(v).hex() for v in np.asarray(function(X)).ravel()]


def python(code: str, cache: Path, **env) -> subprocess.Popen:
    """A process running ``code`` with ``cache`` as its CABCTL_CACHE and this folder on
    its path (for the functions above)."""
    prelude = f"import sys; sys.path.insert(0, {str(TESTS)!r})\n"
    environ = {**os.environ, "CABCTL_CACHE": str(cache), **env}
    environ.pop("CABCTL_CACHE_MAX_MB", None)
    return subprocess.Popen(
        [sys.executable, "-c", prelude + code],
        env=environ,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


PRINT_TARGET = textwrap.dedent(
    """
    import cabctl.sim.codegen as codegen
    from test_library_cache import hexes, target
    g = codegen.compiled(target())
    assert g.is_a("External"), "not compiled"
    print(" ".join(hexes(g)))
    """
)


def finish(process: subprocess.Popen, timeout: float = 240) -> str:
    out, err = process.communicate(timeout=timeout)
    assert process.returncode == 0, err
    return out


@pytest.fixture(scope="module")
def pristine(tmp_path_factory):
    """A cache holding ``target`` built by another process, its numbers (hex), and a
    library of ``foreign`` under the same function name."""
    root = tmp_path_factory.mktemp("pristine")
    numbers = finish(python(PRINT_TARGET, root / "target")).split()
    code = (
        "import cabctl.sim.codegen as codegen\nfrom test_library_cache import foreign\n"
        "codegen.compiled(foreign())"
    )
    finish(python(code, root / "foreign"))
    (library,) = (root / "target").glob("*.so")
    (foreign_library,) = (root / "foreign").glob("*.so")
    return root / "target", library.name, numbers, foreign_library


@pytest.fixture
def fresh_state(monkeypatch):
    """The cache module as in a new process: no folders resolved, nothing verified."""
    monkeypatch.setattr(library_cache, "_folders", {})
    monkeypatch.setattr(library_cache, "_temporary", [])
    monkeypatch.setattr(library_cache, "_verified", {})
    monkeypatch.setattr(library_cache, "_trusts", {})
    monkeypatch.delenv("CABCTL_CACHE_MAX_MB", raising=False)


def truncate(library: Path, sidecar: Path, other: Path) -> None:
    os.truncate(library, 1000)


def random_bytes(library: Path, sidecar: Path, other: Path) -> None:
    library.write_bytes(os.urandom(library.stat().st_size))  # same size: the hash tells


def foreign_library(library: Path, sidecar: Path, other: Path) -> None:
    shutil.copyfile(other, library)


def sidecar_deleted(library: Path, sidecar: Path, other: Path) -> None:
    sidecar.unlink()


def sidecar_garbage(library: Path, sidecar: Path, other: Path) -> None:
    sidecar.write_bytes(b"\x00\xffnot json{")


def sidecar_of_another(library: Path, sidecar: Path, other: Path) -> None:
    shutil.copyfile(other, library)
    shutil.copyfile(other.with_suffix(".json"), sidecar)  # consistent, but not this key


def wrong_symbols(library: Path, sidecar: Path, other: Path) -> None:
    meta = json.loads(sidecar.read_text())
    meta["symbols"] = ["some_other_function"]
    sidecar.write_text(json.dumps(meta))


def forged_sidecar(library: Path, sidecar: Path, other: Path) -> None:
    """Garbage with a sidecar made to match it: passes verification, the loader refuses
    it (not ELF: rejected from its header, nothing mapped), and the cache rebuilds."""
    import hashlib

    data = b"\x7fnot an ELF file" * 100
    library.write_bytes(data)
    meta = json.loads(sidecar.read_text())
    meta.update(size=len(data), sha256=hashlib.sha256(data).hexdigest())
    sidecar.write_text(json.dumps(meta))


@pytest.mark.parametrize(
    "damage, reported",
    [
        (truncate, "is 1000 bytes where its sidecar says"),
        (random_bytes, "does not match the SHA-256 in its sidecar"),
        (foreign_library, "does not match the SHA-256|bytes where its sidecar says"),
        (sidecar_deleted, "has no sidecar"),
        (sidecar_garbage, "has a damaged sidecar"),
        (sidecar_of_another, "has a sidecar that describes another library"),
        (wrong_symbols, "has a sidecar listing other symbols"),
        (forged_sidecar, "does not load"),
    ],
    ids=lambda v: v.__name__ if callable(v) else None,
)
def test_a_damaged_entry_is_rebuilt_with_a_warning(
    pristine, damage, reported, tmp_path, monkeypatch, fresh_state
):
    """Each damage is named in a warning, the library is rebuilt, and the numbers are the
    clean build's (another process's), to the bit."""
    folder, name, numbers, other = pristine
    cache = tmp_path / "cache"
    shutil.copytree(folder, cache)
    library = cache / name
    damage(library, library.with_suffix(".json"), other)
    monkeypatch.setenv("CABCTL_CACHE", str(cache))
    with pytest.warns(RuntimeWarning, match=f"{re.escape(name)} ({reported}).*; rebuilding it"):
        g = codegen.compiled(target())
    assert g.is_a("External")
    assert hexes(g) == numbers
    meta = json.loads(library.with_suffix(".json").read_text())
    assert meta["size"] == library.stat().st_size
    assert meta["sha256"] == library_cache.hashlib.sha256(library.read_bytes()).hexdigest()
    assert not list(cache.glob("*.tmp"))
    monkeypatch.setattr(library_cache, "_verified", {})  # as a new process would: verify again
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert hexes(codegen.compiled(target())) == numbers


def test_the_foreign_library_would_mislead(pristine):
    """Why the hash matters: the foreign library has the same symbols and loads."""
    assert hexes(foreign()) != hexes(target())


def test_verification_hashes_a_library_once_per_process(pristine, tmp_path, monkeypatch):
    folder, _, numbers, _ = pristine
    shutil.copytree(folder, tmp_path / "cache")
    monkeypatch.setenv("CABCTL_CACHE", str(tmp_path / "cache"))
    monkeypatch.setattr(library_cache, "_verified", {})
    calls = []
    digest = library_cache.hashlib.file_digest
    monkeypatch.setattr(
        library_cache.hashlib, "file_digest", lambda *a: calls.append(1) or digest(*a)
    )
    for _ in range(3):
        assert hexes(codegen.compiled(target())) == numbers
    assert len(calls) == 1


def compiler_wrapper(path: Path, body: str) -> Path:
    path.write_text(f"#!/bin/sh\n{body}\n")
    path.chmod(0o755)
    return path


@pytest.mark.slow
def test_processes_racing_on_an_empty_cache_compile_once(pristine, tmp_path):
    """Four processes start on an empty cache at once (the compiler slowed down so that
    all arrive during the build): one compiles, the others wait for its lock, and all
    load the one library."""
    log = tmp_path / "library_cache.log"
    wrapper = compiler_wrapper(tmp_path / "cc", f'echo call >> {log}\nsleep 1\nexec cc "$@"')
    cache = tmp_path / "cache"
    racers = [python(PRINT_TARGET, cache, CC=str(wrapper)) for _ in range(4)]
    outputs = [finish(p).split() for p in racers]
    assert all(out == pristine[2] for out in outputs)
    assert log.read_text().count("call") == 1
    assert len(list(cache.glob("*.so"))) == len(list(cache.glob("*.json"))) == 1
    assert not list(cache.glob("*.tmp"))


def gone(pid: int) -> bool:
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except FileNotFoundError:
        return True
    return re.search(r"^State:\s+Z", status, re.M) is not None  # a zombie is dead


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_an_interrupted_build_leaves_nothing_behind(sig, tmp_path):
    """SIGINT (KeyboardInterrupt) or SIGTERM (made an exception, as the CLI does) while
    the compiler runs: the compiler and what it started are killed, and neither the cache
    nor the temporary folder keeps anything."""
    started = tmp_path / "compiler.pid"
    wrapper = compiler_wrapper(tmp_path / "cc", f"sleep 120 &\necho $! > {started}\nwait")
    cache, tmp = tmp_path / "cache", tmp_path / "tmp"
    tmp.mkdir()
    code = "import signal\nsignal.signal(signal.SIGTERM, lambda *_: sys.exit(128 + 15))\n"
    process = python(code + PRINT_TARGET, cache, CC=str(wrapper), TMPDIR=str(tmp))
    deadline = time.monotonic() + 120
    while not (started.exists() and started.read_text().strip()):
        assert process.poll() is None, process.communicate()
        assert time.monotonic() < deadline, "the compiler never started"
        time.sleep(0.05)
    compiler = int(started.read_text())
    process.send_signal(sig)
    _, err = process.communicate(timeout=240)  # generous: a loaded machine is slow to unwind
    assert process.returncode in (-sig, 128 + sig), err
    deadline = time.monotonic() + 30  # a loaded machine reaps slowly
    while not gone(compiler) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert gone(compiler), "the compiler outlived the interrupted build"
    assert sorted(p.name for p in cache.iterdir()) == []  # no .tmp, no .so, no lock
    assert sorted(p.name for p in tmp.iterdir()) == []


#: In the child: the moment after the compiler's fork, before the build knows its
#: process, widened to a second (under load it was long enough for a test's signal).
SLOW_SPAWN = textwrap.dedent(
    """
    import subprocess, time
    class SlowToReturn(subprocess.Popen):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            time.sleep(1.0)
    subprocess.Popen = SlowToReturn
    """
)
#: The same for the build's folder: made in the cache, not yet known to the build (a
#: stress run of the command line's interrupt test left one there once).
SLOW_FOLDER = textwrap.dedent(
    """
    import tempfile, time
    real_mkdtemp = tempfile.mkdtemp
    def mkdtemp(*args, **kwargs):
        folder = real_mkdtemp(*args, **kwargs)
        if folder.endswith(".tmp"):
            time.sleep(1.0)
        return folder
    tempfile.mkdtemp = mkdtemp
    """
)


def _compiler_started(started: Path, cache: Path) -> bool:
    return started.exists() and bool(started.read_text().strip())


def _folder_made(started: Path, cache: Path) -> bool:
    return cache.exists() and any(cache.glob("*.tmp"))


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
@pytest.mark.parametrize(
    ("slowed", "reached"),
    [(SLOW_SPAWN, _compiler_started), (SLOW_FOLDER, _folder_made)],
    ids=["compiler", "build folder"],
)
def test_a_signal_as_the_build_makes_something_leaves_nothing(sig, slowed, reached, tmp_path):
    """The signal arrives while the build has just made its folder or started the compiler
    and does not know it yet: held until it does, then the build is undone as any
    interrupted one (no compiler left running, nothing left in the cache)."""
    started = tmp_path / "compiler.pid"
    wrapper = compiler_wrapper(tmp_path / "cc", f"sleep 120 &\necho $! > {started}\nwait")
    cache = tmp_path / "cache"
    code = "import signal\nsignal.signal(signal.SIGTERM, lambda *_: sys.exit(128 + 15))\n"
    process = python(code + slowed + PRINT_TARGET, cache, CC=str(wrapper))
    deadline = time.monotonic() + 120
    while not reached(started, cache):
        assert process.poll() is None, process.communicate()
        assert time.monotonic() < deadline, "the build never got there"
        time.sleep(0.01)
    process.send_signal(sig)  # within the second the slowed step takes
    _, err = process.communicate(timeout=240)
    assert process.returncode in (-sig, 128 + sig), err
    if started.exists() and started.read_text().strip():
        compiler = int(started.read_text())
        deadline = time.monotonic() + 30
        while not gone(compiler) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert gone(compiler), "the compiler outlived the build it was started for"
    assert sorted(p.name for p in cache.iterdir()) == []


def test_stale_temporaries_are_swept_by_the_next_build(tmp_path, monkeypatch, fresh_state):
    """A build removes temporaries over an hour old whose entry no build holds; a young
    one, or one whose lock is held, stays; pruning removes any whose lock is free."""
    cache = tmp_path / "cache"
    cache.mkdir()
    old = time.time() - 2 * 3600
    stale_dir = cache / f"cabctl_old_f-{'a' * 24}.x1.tmp"
    stale_dir.mkdir()
    (stale_dir / "cabctl_old_f.c").write_text("int x;")
    stale_file = cache / f"cabctl_old_g-{'b' * 24}.x2.tmp"
    young = cache / f"cabctl_new_f-{'c' * 24}.x3.tmp"
    busy = cache / f"cabctl_busy_f-{'d' * 24}.x4.tmp"
    for path in (stale_file, young, busy):
        path.write_bytes(b"partial")
    for path in (stale_dir, stale_file, busy):
        os.utime(path, (old, old))
    lock = os.open(cache / f"cabctl_busy_f-{'d' * 24}.lock", os.O_RDWR | os.O_CREAT)
    fcntl.flock(lock, fcntl.LOCK_EX)  # a build of that entry is running
    try:
        monkeypatch.setenv("CABCTL_CACHE", str(cache))
        assert codegen.compiled(target()).is_a("External")
        assert sorted(p.name for p in cache.glob("*.tmp")) == sorted([young.name, busy.name])
        assert not list(cache.glob("cabctl_old_*"))  # nor their lock files
        assert library_cache.prune_cache(cache)["temporaries"] == 1  # the young one
    finally:
        os.close(lock)
    assert library_cache.prune_cache(cache)["temporaries"] == 1  # the busy one, now free
    assert len(list(cache.glob("cabctl_cache_f-*.so"))) == 1  # within the cap: kept


def test_the_cap_prunes_the_least_recently_loaded(tmp_path, monkeypatch, fresh_state):
    """Over the cap, the entry loaded longest ago goes first, the one just built never:
    ``a`` built before ``b`` but loaded after it survives."""
    cache = tmp_path / "cache"
    monkeypatch.setenv("CABCTL_CACHE", str(cache))
    functions = {n: lru_function(f"cabctl_lru_{n}") for n in "abcd"}
    codegen.compiled(functions["a"])
    time.sleep(0.02)
    codegen.compiled(functions["b"])
    time.sleep(0.02)
    codegen.compiled(functions["a"])  # a load, not a build: "used" now
    sizes = {stem: e["bytes"] for stem, e in library_cache._entries(cache).items()}
    assert len(sizes) == 2
    monkeypatch.setenv("CABCTL_CACHE_MAX_MB", str(1.25 * sum(sizes.values()) / 1e6))
    time.sleep(0.02)
    codegen.compiled(functions["c"])  # three entries where two and a half fit
    assert sorted(s.split("-")[0] for s in library_cache._entries(cache)) == [
        "cabctl_lru_a",
        "cabctl_lru_c",
    ]
    monkeypatch.setenv("CABCTL_CACHE_MAX_MB", "0")
    g = codegen.compiled(functions["d"])
    assert [s.split("-")[0] for s in library_cache._entries(cache)] == ["cabctl_lru_d"]
    np.testing.assert_array_equal(np.asarray(g(X)), np.asarray(functions["d"](X)))
    assert not list(cache.glob("*.tmp"))


def test_a_bad_cap_warns_and_uses_the_default(monkeypatch):
    monkeypatch.setenv("CABCTL_CACHE_MAX_MB", "lots")
    with pytest.warns(RuntimeWarning, match="CABCTL_CACHE_MAX_MB = 'lots'.*200 MB"):
        assert library_cache.cache_cap_mb() == library_cache.CACHE_MAX_MB
    monkeypatch.setenv("CABCTL_CACHE_MAX_MB", "12.5")
    assert library_cache.cache_cap_mb() == 12.5


def test_a_file_as_the_cache_falls_back_to_a_temporary_folder(
    pristine, tmp_path, monkeypatch, fresh_state
):
    file = tmp_path / "not-a-folder"
    file.write_text("")
    monkeypatch.setenv("CABCTL_CACHE", str(file))
    with pytest.warns(RuntimeWarning, match=r"CABCTL_CACHE = .*not-a-folder.* is a file") as got:
        g = codegen.compiled(target())
    assert len(got) == 1  # and no virtual-machine fallback
    assert hexes(g) == pristine[2]
    (folder,) = library_cache._temporary
    assert folder.name.startswith("cabctl-cache-") and list(folder.glob("*.so"))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # warned once per process
        assert library_cache.cache_dir() == folder


def test_a_cache_under_a_file_warns_and_its_stand_in_is_removed_at_exit(pristine, tmp_path):
    """``$file/sub`` cannot be created, even by root: the warning, the same numbers, and
    the temporary folder gone once the process has ended."""
    file = tmp_path / "file"
    file.write_text("")
    code = (
        PRINT_TARGET
        + "import cabctl.sim.library_cache as library_cache\nprint(library_cache.cache_dir())\n"
    )
    out, err = python(code, file / "sub", TMPDIR=str(tmp_path)).communicate(timeout=240)
    assert re.search(r"CABCTL_CACHE = .*file/sub.* cannot be created, .*file.* being a file", err)
    numbers, folder = out.splitlines()
    assert numbers.split() == pristine[2]
    assert Path(folder).parent == tmp_path and Path(folder).name.startswith("cabctl-cache-")
    assert not Path(folder).exists()


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes to any folder")
def test_an_unwritable_cache_falls_back(tmp_path, monkeypatch, fresh_state):
    folder = tmp_path / "locked"
    folder.mkdir(mode=0o500)
    monkeypatch.setenv("CABCTL_CACHE", str(folder))
    with pytest.warns(RuntimeWarning, match="CABCTL_CACHE = .* it is not writable"):
        assert codegen.compiled(target()).is_a("External")


# ------------------------------------------------------- read-only, full, shared, tampered
def entry_files(cache: Path) -> list[str]:
    """What the cache holds besides lock files (a lock without its entry is harmless)."""
    return sorted(p.name for p in cache.iterdir() if not p.name.endswith(".lock"))


def not_writable(monkeypatch, folder: Path) -> None:
    """``folder`` as another user's, to this process: ``os.access`` says it cannot be
    written (these tests run as root too, whom permissions do not stop)."""
    real = os.access

    def access(path, mode, *args, **kwargs):
        if Path(path) == folder and mode & os.W_OK:
            return False
        return real(path, mode, *args, **kwargs)

    monkeypatch.setattr(os, "access", access)


def snapshot(folder: Path) -> dict:
    """Each file of ``folder``: its mode, owner and bytes."""
    return {p.name: (p.stat().st_mode, p.stat().st_uid, p.read_bytes()) for p in folder.iterdir()}


def built(what) -> int:
    """How many libraries ``what()`` compiled (a cache miss each)."""
    before = library_cache.compile_counts()["compiles"]
    what()
    return library_cache.compile_counts()["compiles"] - before


def test_a_read_only_cache_is_loaded_from_and_builds_elsewhere(
    pristine, tmp_path, monkeypatch, fresh_state
):
    """Another user's cache (read, not written): its verified library is loaded as it is,
    one warning names CABCTL_CACHE and says so, a library it lacks is built in the
    temporary folder, and nothing in the cache changes."""
    cache = tmp_path / "theirs"
    shutil.copytree(pristine[0], cache)
    os.chown(cache, 4242, 4242)
    for path in cache.iterdir():
        os.chown(path, 4242, 4242)  # the folder's owner built them
    not_writable(monkeypatch, cache)
    monkeypatch.setenv("CABCTL_CACHE", str(cache))
    before = snapshot(cache)
    with warnings.catch_warnings(record=True) as got:
        warnings.simplefilter("always")
        assert built(lambda: hexes(codegen.compiled(target()))) == 0
        g = codegen.compiled(target())
        other = codegen.compiled(lru_function("cabctl_read_only_f"))
    messages = [str(w.message) for w in got]
    assert len(messages) == 1, messages
    assert re.search(
        r"CABCTL_CACHE = .*theirs.* cannot hold compiled libraries: it is not writable; "
        r"loading the libraries it holds, building new ones in the temporary folder",
        messages[0],
    )
    assert hexes(g) == pristine[2]
    assert snapshot(cache) == before
    (temporary,) = library_cache._temporary
    assert [p.name.split("-")[0] for p in temporary.glob("*.so")] == ["cabctl_read_only_f"]
    info = library_cache.cache_info(cache)
    assert (info["usable"], info["readable"], info["entries"]) == (False, True, 1)
    np.testing.assert_array_equal(
        np.asarray(other(X)), np.asarray(lru_function("cabctl_read_only_f")(X))
    )


def no_space_compiler(path: Path, cache: Path) -> Path:
    """A compiler that cannot write its output into ``cache`` (the linker's message of a
    full disk, as GNU ld says it), and is ``cc`` anywhere else."""
    return compiler_wrapper(
        path,
        f'case "$*" in *{cache}/*) echo "/usr/bin/ld: final link failed: No space left on '
        f'device" >&2; exit 1;; esac\nexec cc "$@"',
    )


def enospc(*args, **kwargs):
    raise OSError(28, "No space left on device")


def _fail_sidecar_write(monkeypatch, cache: Path) -> None:
    real = Path.write_text

    def write_text(self, *args, **kwargs):
        if self.suffix == ".json" and cache in self.parents:
            enospc()
        return real(self, *args, **kwargs)

    monkeypatch.setattr(Path, "write_text", write_text)


def _fail_sidecar_publish(monkeypatch, cache: Path) -> None:
    """The library is in place, the sidecar's rename fails: the library must go again."""
    real = os.replace

    def replace(source, dest, *args, **kwargs):
        if str(dest).endswith(".json") and Path(dest).parent == cache:
            enospc()
        return real(source, dest, *args, **kwargs)

    monkeypatch.setattr(os, "replace", replace)


def _fail_linker(monkeypatch, cache: Path) -> None:
    monkeypatch.setenv("CC", str(no_space_compiler(cache.parent / "cc", cache)))


@pytest.mark.parametrize(
    "fill",
    [_fail_linker, _fail_sidecar_write, _fail_sidecar_publish],
    ids=["linker", "sidecar write", "sidecar rename"],
)
def test_a_full_disk_falls_back_cleanly(pristine, tmp_path, monkeypatch, fresh_state, fill):
    """ENOSPC while the library or its sidecar is written: one warning naming CABCTL_CACHE
    and the problem, no entry and no temporary left in the cache, the library built in
    the temporary folder with the same flags (the numbers of a normal cache, to the bit);
    the next library of the process goes there at once, without a second warning."""
    cache = tmp_path / "cache"
    cache.mkdir()
    fill(monkeypatch, cache)
    monkeypatch.setenv("CABCTL_CACHE", str(cache))
    with warnings.catch_warnings(record=True) as got:
        warnings.simplefilter("always")
        g = codegen.compiled(target())
        second = codegen.compiled(lru_function("cabctl_full_disk_f"))
    messages = [str(w.message) for w in got]
    assert len(messages) == 1, messages  # and no virtual-machine fallback
    assert re.search(
        r"CABCTL_CACHE = .*cache.* cannot take a new compiled library \(No space left on "
        r"device.*\); loading the libraries it holds, building new ones in the temporary",
        messages[0],
    )
    assert g.is_a("External") and second.is_a("External")
    assert hexes(g) == pristine[2]
    assert entry_files(cache) == []
    (temporary,) = library_cache._temporary
    assert len(list(temporary.glob("*.so"))) == len(list(temporary.glob("*.json"))) == 2


def test_a_full_temporary_folder_too_leaves_the_virtual_machine(tmp_path, monkeypatch, fresh_state):
    """Where the temporary folder cannot be made either, the run still works: CasADi's
    virtual machine, with its warning, and nothing left in the cache."""
    cache = tmp_path / "cache"
    cache.mkdir()
    _fail_linker(monkeypatch, cache)
    monkeypatch.setenv("CABCTL_CACHE", str(cache))
    monkeypatch.setattr(library_cache, "_temporary_folder", enospc)  # the same full disk
    monkeypatch.setattr(codegen, "_warned", False)
    with pytest.warns(RuntimeWarning, match="virtual machine"):
        g = codegen.compiled(target())
    assert not g.is_a("External")
    np.testing.assert_array_equal(np.asarray(g(X)), np.asarray(target()(X)))
    assert entry_files(cache) == []


def tampered_world_writable(library: Path) -> None:
    library.chmod(0o777)


def tampered_owner(library: Path) -> None:
    os.chown(library, 4343, 4343)  # neither us, root, nor the folder's owner


def tampered_group_writable(library: Path) -> None:
    os.chown(library, -1, 4343)
    library.chmod(0o775)  # writable by a group the folder is not shared with


def tampered_symlink(library: Path) -> None:
    elsewhere = library.parent.parent / "elsewhere.so"
    shutil.move(library, elsewhere)
    library.symlink_to(elsewhere)


@pytest.mark.parametrize(
    "tamper, reported",
    [
        (tampered_world_writable, "is writable by every user"),
        (tampered_owner, "belongs to the user 4343, who is not you, root, the cache folder's"),
        (tampered_group_writable, "is writable by the group 4343, which the cache folder is"),
        (tampered_symlink, "is a symbolic link"),
    ],
    ids=lambda v: v.__name__ if callable(v) else None,
)
def test_a_library_others_could_have_written_is_not_loaded(
    pristine, tmp_path, monkeypatch, fresh_state, tamper, reported
):
    """A valid library (its hash matches) that someone untrusted could have written: not
    loaded (that would run their code), a warning says why, it is rebuilt as the
    process's own (mode 0755), with the numbers of a normal cache."""
    cache = tmp_path / "cache"
    shutil.copytree(pristine[0], cache)
    library = cache / pristine[1]
    tamper(library)
    monkeypatch.setenv("CABCTL_CACHE", str(cache))
    loaded = []
    real = library_cache._load
    monkeypatch.setattr(library_cache, "_load", lambda e: loaded.append(e.library) or real(e))
    with pytest.warns(RuntimeWarning, match=f"{re.escape(pristine[1])} {reported}.*; rebuilding"):
        assert built(lambda: hexes(codegen.compiled(target()))) == 1
    st = library.lstat()
    assert stat_mode(st) == 0o755 and st.st_uid == os.geteuid() and not library.is_symlink()
    assert hexes(codegen.compiled(target())) == pristine[2]
    assert len(loaded) >= 1 and all(not p.is_symlink() for p in loaded)


def stat_mode(st) -> int:
    return st.st_mode & 0o7777


def test_a_cache_anyone_could_swap_libraries_in_is_not_read(
    pristine, tmp_path, monkeypatch, fresh_state
):
    """World-writable without the sticky bit: its valid library is not loaded, the warning
    says why, the process builds in the temporary folder."""
    cache = tmp_path / "open"
    shutil.copytree(pristine[0], cache)
    cache.chmod(0o777)
    monkeypatch.setenv("CABCTL_CACHE", str(cache))
    with pytest.warns(RuntimeWarning, match=r"writable by every user, without the sticky bit"):
        assert built(lambda: codegen.compiled(target())) == 1
    (temporary,) = library_cache._temporary
    assert len(list(temporary.glob("*.so"))) == 1
    assert not library_cache.cache_info(cache)["readable"]


def test_a_shared_sticky_folder_loads_the_trusted_and_rebuilds_the_rest(
    pristine, tmp_path, monkeypatch, fresh_state
):
    """A world-writable folder with the sticky bit (as /tmp), owned by another user: their
    library is loaded (only its owner could replace it); a stranger's is not."""
    cache = tmp_path / "shared"
    shutil.copytree(pristine[0], cache)
    os.chown(cache, 4242, 4242)
    cache.chmod(0o1777)
    for path in cache.iterdir():
        os.chown(path, 4242, 4242)
    monkeypatch.setenv("CABCTL_CACHE", str(cache))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert built(lambda: codegen.compiled(target())) == 0
    monkeypatch.setattr(library_cache, "_verified", {})  # a new process
    os.chown(cache / pristine[1], 4343, 4343)
    with pytest.warns(RuntimeWarning, match="belongs to the user 4343"):
        assert built(lambda: codegen.compiled(target())) == 1
    assert hexes(codegen.compiled(target())) == pristine[2]


@pytest.mark.slow
def test_simulations_through_every_fallback_equal_a_normal_cache_bit_for_bit(tmp_path):
    """The same simulation in fresh processes: a normal cache; a full disk (the linker's
    ENOSPC); a read-only one; its states and outputs are the same bytes."""
    code = textwrap.dedent(
        """
        import hashlib, os, sys, warnings
        from pathlib import Path
        warnings.simplefilter("ignore")
        if os.environ.get("READ_ONLY"):
            real = os.access
            folder = Path(os.environ["CABCTL_CACHE"])
            os.access = lambda p, m, *a, **k: False if Path(p) == folder and m & os.W_OK \
                else real(p, m, *a, **k)
        import cabctl
        r = cabctl.simulate(cabctl.CabParams.default(), "sine:amplitude=0.005,frequency=1.5",
                            t_end=2.0)
        digest = hashlib.sha256(r.x.tobytes())
        for name in sorted(r.outputs):
            digest.update(r.outputs[name].tobytes())
        print(digest.hexdigest())
        """
    )

    def run(cache, **env):
        res = subprocess.run(
            [sys.executable, "-c", code],
            capture_output=True,
            text=True,
            env={**os.environ, "CABCTL_CACHE": str(cache), **env},
            timeout=600,
        )
        assert res.returncode == 0, res.stderr
        return res.stdout.strip()

    normal = run(tmp_path / "normal")
    full = tmp_path / "full"
    full.mkdir()
    wrapper = no_space_compiler(tmp_path / "cc", full)
    assert run(full, CC=str(wrapper)) == normal
    assert entry_files(full) == []
    assert run(tmp_path / "normal", READ_ONLY="1") == normal


def cabctl(*args, cache: Path):
    env = {**os.environ, "CABCTL_CACHE": str(cache)}
    env.pop("CABCTL_CACHE_MAX_MB", None)
    res = subprocess.run(
        [sys.executable, "-m", "cabctl", "cache", *args],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
    )
    assert res.returncode == 0, res.stderr
    return res


def test_cabctl_cache_shows_and_clears(pristine, tmp_path):
    cache = tmp_path / "cache"
    shutil.copytree(pristine[0], cache)
    (cache / f"cabctl_x-{'e' * 24}.q.tmp").write_bytes(b"partial")  # a killed build's
    (cache / "notes.txt").write_text("not the cache's: left alone")
    doc = json.loads(cabctl("--json", cache=cache).stdout)
    files = [cache / pristine[1], (cache / pristine[1]).with_suffix(".json")]
    assert doc["folder"] == str(cache) and doc["usable"] and doc["configured_by"] == "CABCTL_CACHE"
    assert doc["entries"] == 1 and doc["temporaries"] == 1 and doc["cap_mb"] == 200
    assert doc["size_mb"] == pytest.approx(sum(f.stat().st_size for f in files) / 1e6)
    assert doc["cleared"] is None
    out = tmp_path / "out"
    res = cabctl("--clear", "--json", "--out", str(out), cache=cache)
    doc = json.loads(res.stdout)
    assert doc["cleared"]["entries"] == 1 and doc["cleared"]["temporaries"] == 1
    assert doc["entries"] == 0 and doc["temporaries"] == 0
    assert json.loads((out / "cache.json").read_text()) == doc
    assert [p.name for p in cache.iterdir()] == ["notes.txt"]
    text = cabctl(cache=cache).stdout
    assert str(cache) in text and "0 compiled libraries" in text and "200 MB" in text


def test_cabctl_cache_names_an_unusable_folder(tmp_path):
    file = tmp_path / "file"
    file.write_text("")
    res = cabctl("--clear", cache=file / "sub")
    assert "not usable: it cannot be created" in res.stdout and "being a file" in res.stdout
    doc = json.loads(cabctl("--json", cache=file).stdout)
    assert not doc["usable"] and doc["problem"] == "it is a file, not a folder"


def test_clear_leaves_an_entry_being_built(pristine, tmp_path):
    cache = tmp_path / "cache"
    shutil.copytree(pristine[0], cache)
    lock = os.open((cache / pristine[1]).with_suffix(".lock"), os.O_RDWR | os.O_CREAT)
    fcntl.flock(lock, fcntl.LOCK_EX)
    try:
        assert library_cache.clear_cache(cache)["busy"] == 1
        assert (cache / pristine[1]).exists()
    finally:
        os.close(lock)
    assert library_cache.clear_cache(cache)["entries"] == 1
    assert not list(cache.iterdir())


def test_a_compile_says_so_once_as_it_starts(tmp_path, monkeypatch, fresh_state):
    """The notice is said when the compiler starts, not when the library is found."""
    from cabctl.core import progress

    said = []
    monkeypatch.setattr(library_cache, "notice", said.append)
    monkeypatch.setattr(library_cache, "NOTICE_FROM_S", 0.0)
    monkeypatch.setenv("CABCTL_CACHE", str(tmp_path / "cache"))
    assert library_cache.notice is not progress.notice
    codegen.compiled(lru_function("cabctl_notice_f"))
    assert len(said) == 1 and said[0].startswith("compiling the cab model (cabctl_notice_f, ")
    assert said[0].endswith(" s")
    monkeypatch.setattr(library_cache, "_verified", {})
    codegen.compiled(lru_function("cabctl_notice_f"))  # loaded from the cache: nothing said
    assert len(said) == 1


def test_the_compile_notice_quotes_the_measured_time_per_kb():
    text = library_cache.compile_notice("cab_variational_z_chain", 640_000)
    assert text == (
        "compiling the cab model (cab_variational_z_chain, 640 kB of C), once for this "
        "cache: ~19-38 s"
    )
    assert library_cache.compile_notice("tiny", 9_000) is None  # well under 2 s: not said
