"""Work sized before it starts: how many runs or points, how long, how much is stored.

A command that may run long (a sweep, a stability chart, a branch continuation, a locus, a
tuning) first makes a :class:`WorkPlan` from its inputs and the rates measured for its kind
of work (each rate lives beside the work it measures, with where it was measured), says it
on stderr, and refuses above a limit, naming the option that raises it::

    sweep: 1 000 000 runs, 2 libraries to build or load, ~1.8 h on 2 workers, ~170 MiB stored

The estimate is a guide, not a promise: it scales a rate measured on a two-core machine,
and the progress line corrects it once the work runs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from cabctl.core.errors import ParameterError
from cabctl.core.resources import format_bytes

__all__ = ["MAX_RUNS", "MAX_WORK_HOURS", "WorkPlan", "format_count", "format_duration"]

#: The longest work a command starts unless told otherwise (``--max-hours``) [h].
MAX_WORK_HOURS = 24.0
#: The most runs a sweep spec may ask for unless told otherwise (``max_runs=``, ``cabctl
#: sweep --max-runs``): about 15 minutes of 10 s runs of one cab on two cores, an hour of
#: a design sweep, and a store of about 50 MiB.
MAX_RUNS = 250_000


def format_count(n: int) -> str:
    """``1 000 000``: a count with its thousands apart."""
    return f"{int(n):,}".replace(",", " ")


def format_duration(seconds: float) -> str:
    """A duration in the unit that reads best, to two figures: ``40 s``, ``12 min``,
    ``4.2 h``, ``3.5 days``."""
    if not math.isfinite(seconds):
        return "forever"
    for unit, size in (("days", 86400.0), ("h", 3600.0), ("min", 60.0)):
        if seconds >= 1.5 * size:
            value = seconds / size
            return f"{value:.2g} {unit}" if value < 10 else f"{value:.0f} {unit}"
    return f"{max(seconds, 0.0):.2g} s" if seconds < 10 else f"{seconds:.0f} s"


@dataclass(frozen=True)
class WorkPlan:
    """What a computation will take, estimated before it starts.

    Attributes
    ----------
    what : str
        The work, as the command names it (``"sweep"``, ``"stability chart"``).
    count : int
        Its units of work (runs, points, evaluations).
    unit : str
        Their name, plural (``"runs"``).
    seconds : float
        Estimated wall-clock time [s], on ``workers``.
    workers : int
        Processes or threads the work is spread over.
    libraries : int
        Compiled libraries it builds or loads (each built once per cache).
    store_bytes : float or None
        Estimated size of what it stores [bytes] (None: nothing is stored).
    basis : str
        How the estimate was made (the rate and where it was measured).
    """

    what: str
    count: int
    unit: str
    seconds: float
    workers: int = 1
    libraries: int = 0
    store_bytes: float | None = None
    basis: str = ""

    def describe(self) -> str:
        """``"sweep: 1 000 000 runs, 1 library to build or load, ~4 h on 2 workers, ~120 MiB
        stored"``."""
        parts = [f"{format_count(self.count)} {self.unit}"]
        if self.libraries:
            s = "y" if self.libraries == 1 else "ies"
            parts.append(f"{self.libraries} compiled librar{s} to build or load")
        on = f" on {self.workers} workers" if self.workers > 1 else ""
        parts.append(f"~{format_duration(self.seconds)}{on}")
        if self.store_bytes is not None:
            parts.append(f"~{format_bytes(self.store_bytes)} stored")
        return f"{self.what}: " + ", ".join(parts)

    def check(
        self,
        *,
        max_count: int | None = None,
        max_hours: float | None = MAX_WORK_HOURS,
        count_option: str = "max_count",
        hours_option: str = "max_hours",
    ) -> None:
        """Refuse work above a limit: more than ``max_count`` units, or an estimate beyond
        ``max_hours``; the message gives the plan and names the option (None: no limit).

        Raises
        ------
        ParameterError
        """
        if max_count is not None and self.count > max_count:
            raise ParameterError(
                f"{self.describe()}: more {self.unit} than {count_option} = "
                f"{format_count(max_count)}; make the work smaller or raise {count_option}"
            )
        if max_hours is not None and self.seconds > 3600.0 * max_hours:
            raise ParameterError(
                f"{self.describe()}: longer than {hours_option} = {max_hours:g} h; make the "
                f"work smaller, spread it over more workers or raise {hours_option}"
            )

    def to_dict(self) -> dict:
        return {
            "what": self.what,
            "count": self.count,
            "unit": self.unit,
            "seconds": self.seconds,
            "workers": self.workers,
            "libraries": self.libraries,
            "store_bytes": self.store_bytes,
            "basis": self.basis,
            "text": self.describe(),
        }
