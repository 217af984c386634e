"""Measured channels in a CSV file: a time column [s] and named channels with units.

The format (what :func:`read_channels` reads and :func:`write_channels` writes):

- UTF-8 text, comma-separated; lines starting with ``#`` are comments;
- the first other line is the header: the time column first, named ``t`` or ``time``,
  with or without its unit (``t [s]``; seconds only), then one name per channel, each
  with its unit in brackets: ``theta [rad]``, ``z [m]``, ``acc_seat_z [m/s^2]``. A channel
  without a bracket takes the unit cabctl gives that name
  (:data:`cabctl.core.signals.STATE_UNIT`: ``theta`` is in rad, ``z`` in m), else ``-``;
- one row per sample, every value a number; times increasing.

So a simulation's histories written by ``SimulationResult.save("run.csv")`` (the header
``t,x,y,z,theta,...``) read as they are.
"""

from __future__ import annotations

import os
import re
import stat
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cabctl.core.errors import ParameterError
from cabctl.core.signals import STATE_UNIT
from cabctl.core.validation import short_repr

__all__ = ["MAX_CHANNEL_FILE_BYTES", "MeasuredChannels", "read_channels", "write_channels"]

#: Largest channel file read [bytes] (60 s at 1 kHz of 50 channels take about 30 MB).
MAX_CHANNEL_FILE_BYTES = 512 << 20

_COLUMN = re.compile(r"\s*([^\[\]]*?)\s*(?:\[\s*([^\[\]]*?)\s*\])?\s*\Z")
_TIME_NAMES = ("t", "time")


@dataclass(frozen=True)
class MeasuredChannels:
    """Named channels sampled at common times.

    Attributes
    ----------
    t : ndarray, shape (n,)
        Time [s].
    values : dict
        Channel name -> values, shape (n,), in its unit.
    units : dict
        Channel name -> unit.
    source : str
        Where they came from (a path).
    """

    t: np.ndarray
    values: dict[str, np.ndarray]
    units: dict[str, str]
    source: str = ""


def _parse_header(line: str, where: str) -> tuple[list[str], list[str]]:
    names, units = [], []
    for k, cell in enumerate(line.split(",")):
        match = _COLUMN.match(cell)
        name = match.group(1) if match else ""
        if not name:
            raise ParameterError(f"{where}: header column {k + 1} {cell.strip()!r}: no name")
        unit = match.group(2) if match.group(2) is not None else None
        if name in names:
            raise ParameterError(f"{where}: header: channel {name!r} is given twice")
        names.append(name)
        units.append(unit if unit is not None else STATE_UNIT.get(name, "-"))
    if names[0].lower() not in _TIME_NAMES:
        raise ParameterError(
            f"{where}: the first column is {names[0]!r}; it must be the time, named t or time [s]"
        )
    if units[0] not in ("s", "-"):
        raise ParameterError(f"{where}: time column unit [{units[0]}]: must be [s]")
    if len(names) < 2:
        raise ParameterError(f"{where}: no channel besides the time column")
    return names, units


def read_channels(path) -> MeasuredChannels:
    """Channels of the CSV file ``path`` (format in the module docstring).

    Raises
    ------
    ParameterError
        The file cannot be read, is not a regular file, is larger than
        :data:`MAX_CHANNEL_FILE_BYTES`, or breaks the format (the line and column named).
    """
    path = Path(path)
    where = f"channel file {short_repr(str(path))}"
    try:
        mode = os.stat(path).st_mode
        if not stat.S_ISREG(mode):
            raise ParameterError(f"cannot read {where}: not a regular file")
        if os.path.getsize(path) > MAX_CHANNEL_FILE_BYTES:
            raise ParameterError(
                f"cannot read {where}: larger than {MAX_CHANNEL_FILE_BYTES >> 20} MiB"
            )
        text = path.read_text(encoding="utf-8-sig")
    except OSError as exc:
        raise ParameterError(f"cannot read {where}: {exc.strerror}") from None
    except UnicodeDecodeError as exc:
        raise ParameterError(f"cannot read {where}: not UTF-8 text ({exc.reason})") from None
    lines = [
        (i + 1, line)
        for i, line in enumerate(text.splitlines())
        if line.strip() and not line.lstrip().startswith("#")
    ]
    if not lines:
        raise ParameterError(f"{where}: empty (no header)")
    names, units = _parse_header(lines[0][1], where)
    rows = np.empty((len(lines) - 1, len(names)))
    for r, (number, line) in enumerate(lines[1:]):
        cells = line.split(",")
        if len(cells) != len(names):
            raise ParameterError(
                f"{where}: line {number}: {len(cells)} values, the header names {len(names)}"
            )
        try:
            rows[r] = [float(c) for c in cells]
        except ValueError:
            bad = next(c for c in cells if not _is_float(c))
            raise ParameterError(
                f"{where}: line {number}: {bad.strip()!r} is not a number"
            ) from None
    if not np.all(np.isfinite(rows)):
        r, c = np.argwhere(~np.isfinite(rows))[0]
        raise ParameterError(
            f"{where}: line {lines[r + 1][0]}, column {names[c]!r}: {float(rows[r, c])!r} is "
            "not finite"
        )
    back = np.flatnonzero(np.diff(rows[:, 0]) <= 0)
    if back.size:  # a window of the record would silently drop what follows such a row
        r = int(back[0]) + 1
        raise ParameterError(
            f"{where}: line {lines[r + 1][0]}, column {names[0]!r}: {float(rows[r, 0])!r} [s] "
            f"is not after the time before it, {float(rows[r - 1, 0])!r} s: times must increase"
        )
    values = {name: rows[:, k] for k, name in enumerate(names) if k > 0}
    return MeasuredChannels(
        t=rows[:, 0],
        values=values,
        units={n: u for n, u in zip(names[1:], units[1:], strict=True)},
        source=str(path),
    )


def _is_float(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def write_channels(path, t, values: dict, units: dict | None = None) -> None:
    """Write times ``t`` [s] and the channels ``values`` (name -> array, each in its unit of
    ``units``, default cabctl's for the name or ``-``) to the CSV file ``path``."""
    units = units or {}
    header = ["t [s]"] + [f"{n} [{units.get(n, STATE_UNIT.get(n, '-'))}]" for n in values]
    data = np.column_stack([np.asarray(t, float)] + [np.asarray(v, float) for v in values.values()])
    np.savetxt(path, data, delimiter=",", header=",".join(header), comments="", fmt="%.10g")
