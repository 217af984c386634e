"""Compile CasADi functions to C once, and cache the shared library on disk.

``compiled(f)`` generates C code for ``f``, keys it by the SHA-256 of that code, the
compiler command and the CasADi version, and loads ``<cache>/<key>.so`` -- compiling it with
the system C compiler only when it is not there yet. A second process therefore pays no
compile time. Where no C compiler works, it warns once and returns ``f`` itself, evaluated
by CasADi's virtual machine (slower, same numbers).

The cache folder is ``$CABCTL_CACHE`` or ``~/.cache/cabctl``.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
import warnings
from pathlib import Path

import casadi as ca

#: Compiler flags: no fast-math, so NaN/inf survive for divergence detection;
#: -fno-semantic-interposition lets the generated helpers (casadi_sq, ...) inline, and
#: -fno-plt calls libm (exp, log, sincos) without the PLT detour (each about 5 % of a step).
CFLAGS = (
    "-O3",
    "-march=native",
    "-fno-math-errno",
    "-fno-semantic-interposition",
    "-fno-plt",
    "-fPIC",
    "-shared",
)
#: Flags any C compiler takes: the retry when :data:`CFLAGS` are rejected.
PORTABLE_CFLAGS = ("-O2", "-fPIC", "-shared")
_warned = False


def cache_dir() -> Path:
    """The folder of compiled libraries."""
    root = os.environ.get("CABCTL_CACHE") or Path.home() / ".cache" / "cabctl"
    return Path(root)


def c_compiler() -> str | None:
    """The C compiler to use: ``$CC``, else ``cc`` or ``gcc`` on the PATH, else None."""
    for name in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if name and shutil.which(name):
            return name
    return None


def compiled(f: ca.Function) -> ca.Function:
    """``f`` as a compiled, disk-cached external function (or ``f`` itself, with a warning,
    where no C compiler works).

    Tries :data:`CFLAGS` first and, should the compiler reject them, the plain
    :data:`PORTABLE_CFLAGS`; each build is cached under its own key.
    """
    cc = c_compiler()
    if cc is None:
        return _fallback(f, "no C compiler found")
    with tempfile.TemporaryDirectory(prefix="cabctl-cg-") as tmp:
        name = f"{f.name()}.c"
        gen = ca.CodeGenerator(name, {"with_header": False})
        gen.add(f)
        gen.generate(tmp + os.sep)
        source = Path(tmp, name)
        errors = []
        for flags in (CFLAGS, PORTABLE_CFLAGS):
            library = cache_dir() / f"{f.name()}-{_key(source.read_bytes(), cc, flags)}.so"
            if library.exists():
                return ca.external(f.name(), str(library))
            error = _build(cc, flags, source, library)
            if error is None:
                return ca.external(f.name(), str(library))
            errors.append(error)
    return _fallback(f, f"{cc} failed: {errors[-1][:200]}")


def _key(source: bytes, cc: str, flags: tuple[str, ...]) -> str:
    """Cache key: the generated code, the compiler command, CasADi's version and the
    processor (``-march=native`` code runs only where it was built)."""
    text = " ".join((cc, *flags, ca.__version__, _processor()))
    return hashlib.sha256(source + text.encode()).hexdigest()[:24]


def _build(cc: str, flags: tuple[str, ...], source: Path, library: Path) -> str | None:
    """Compile ``source`` to ``library``; the compiler's message on failure, else None."""
    library.parent.mkdir(parents=True, exist_ok=True)
    # a name of its own per build: threads and processes may build the same library at once
    handle, name = tempfile.mkstemp(suffix=".tmp", prefix=library.stem + ".", dir=library.parent)
    os.close(handle)
    partial = Path(name)
    cmd = [cc, *flags, "-o", str(partial), str(source), "-lm"]
    result = subprocess.run(cmd, capture_output=True, text=True)
    if result.returncode != 0:
        partial.unlink(missing_ok=True)
        return result.stderr.strip() or f"exit status {result.returncode}"
    os.replace(partial, library)  # atomic: concurrent processes see all or nothing
    return None


def _processor() -> str:
    """Identity of this processor (model and feature flags), since -march=native code runs
    only where it was built."""
    import platform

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


def _fallback(f: ca.Function, why: str) -> ca.Function:
    global _warned
    if not _warned:
        warnings.warn(
            f"cabctl: {why}; simulating with CasADi's virtual machine (slower)",
            RuntimeWarning,
            stacklevel=3,
        )
        _warned = True
    return f
