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
