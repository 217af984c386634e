"""Bounds on what a computation may take, checked before it starts: memory and steps.

A command estimates what it will allocate from its inputs (a simulation: recorded rows times
recorded columns) and refuses, naming the option and the estimate, when that exceeds the
memory limit: by default half of the memory available when it starts (``MemAvailable`` of
``/proc/meminfo``), else ``$CABCTL_MEMORY_LIMIT_MB``, else what the caller passes
(``memory_limit_mb=`` in the library, ``--memory-limit MB`` on the command line).
"""

from __future__ import annotations

import os

from cabctl.core.errors import ParameterError
from cabctl.core.validation import Range, check_number

#: Share of the available memory a computation may take by default [-].
DEFAULT_MEMORY_FRACTION = 0.5
#: Largest number of integration steps of one simulation [-]: about 15 minutes of compute
#: at the engine's speed on a small machine.
MAX_STEPS = 10**9

#: The simulated time one run may take [s], wherever a duration is given (``--t-end``, a sweep
#: spec's ``t_end``).
DURATION = Range(0.01, 86400.0, "s", "from a few control steps to a day")
#: Largest memory limit accepted [MB] (MiB): a petabyte, far above any machine, and a
#: number whose bytes are an integer.
MAX_MEMORY_LIMIT_MB = 1e9

_MIB = 2**20


def available_memory() -> int:
    """Memory available to a new allocation [bytes] (``MemAvailable``; else physical)."""
    try:
        with open("/proc/meminfo", encoding="ascii") as meminfo:
            for line in meminfo:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_AVPHYS_PAGES")
    except (ValueError, OSError, AttributeError):  # pragma: no cover - not POSIX
        return 4 * 2**30


def memory_limit(limit_mb: float | None = None) -> tuple[int, str]:
    """The memory limit [bytes] and where it comes from (for messages).

    Parameters
    ----------
    limit_mb : float, optional
        An explicit limit [MB] (MiB); default ``$CABCTL_MEMORY_LIMIT_MB`` or half the
        available memory.
    """
    if limit_mb is not None:
        value = check_number(
            "memory_limit_mb", limit_mb, "MB", positive=True, maximum=MAX_MEMORY_LIMIT_MB
        )
        return int(value * _MIB), f"memory_limit_mb = {value:g} MB"
    env = os.environ.get("CABCTL_MEMORY_LIMIT_MB")
    if env:
        try:
            number = float(env)
        except ValueError:
            raise ParameterError(
                f"CABCTL_MEMORY_LIMIT_MB = {env!r}: expected a positive number [MB]"
            ) from None
        value = check_number(
            "CABCTL_MEMORY_LIMIT_MB", number, "MB", positive=True, maximum=MAX_MEMORY_LIMIT_MB
        )
        return int(value * _MIB), f"CABCTL_MEMORY_LIMIT_MB = {value:g} MB"
    available = available_memory()
    limit = int(DEFAULT_MEMORY_FRACTION * available)
    return limit, f"half of the {format_bytes(available)} available"


def format_bytes(n: float) -> str:
    """``n`` bytes in the largest binary unit that keeps it >= 1 (``1.46 TiB``, ``12.5
    GiB``, ``640 MiB``)."""
    for unit, size in (("TiB", 2**40), ("GiB", 2**30), ("MiB", _MIB), ("KiB", 1024)):
        if n >= size:
            value = n / size
            digits = 0 if value >= 100 else 1 if value >= 10 else 2
            return f"{value:.{digits}f} {unit}".replace(".00 ", " ")
    return f"{int(n)} B"


def check_memory(what: str, estimate: float, limit_mb: float | None = None, hint: str = "") -> None:
    """Raise ParameterError when ``estimate`` [bytes] exceeds the memory limit.

    Parameters
    ----------
    what : str
        The input that sets the size, as the user gave it (``"t_end = 1e+09 s"``).
    estimate : float
        The estimated allocation [bytes].
    limit_mb : float, optional
        An explicit limit [MB] (:func:`memory_limit`).
    hint : str
        What to change to need less.
    """
    limit, source = memory_limit(limit_mb)
    if estimate > limit:
        tail = f"; {hint}" if hint else ""
        raise ParameterError(
            f"{what}: would allocate about {format_bytes(estimate)}, more than the limit of "
            f"{format_bytes(limit)} ({source}){tail}"
        )


def check_steps(what: str, steps: float) -> None:
    """Raise ParameterError when a simulation would take more than :data:`MAX_STEPS`."""
    if steps > MAX_STEPS:
        raise ParameterError(
            f"{what}: {steps:.3g} integration steps, more than the {MAX_STEPS:.0e} one run may "
            "take (hours of computing); shorten the horizon or enlarge dt"
        )


__all__ = [
    "DEFAULT_MEMORY_FRACTION",
    "DURATION",
    "MAX_MEMORY_LIMIT_MB",
    "MAX_STEPS",
    "available_memory",
    "check_memory",
    "check_steps",
    "format_bytes",
    "memory_limit",
]
