"""Quantities written with their unit: ``60km/h``, ``16.7m/s``, ``35mm``, ``2.3l``.

:func:`parse_quantity` reads a number with an optional unit and gives it in the unit the
field is documented in; a bare number is taken in that unit. A unit of another dimension
(``speed=35mm``) is refused, naming both.
"""

from __future__ import annotations

import math
import re

from cabctl.core.errors import ParameterError

__all__ = ["DISPLAY_UNITS", "UNITS", "display", "parse_quantity", "unit_factor"]

#: Unit spelling -> (dimension, factor to the dimension's SI unit).
UNITS: dict[str, tuple[str, float]] = {
    # length
    "m": ("length", 1.0),
    "mm": ("length", 1e-3),
    "cm": ("length", 1e-2),
    "km": ("length", 1e3),
    # speed
    "m/s": ("speed", 1.0),
    "km/h": ("speed", 1 / 3.6),
    "kmh": ("speed", 1 / 3.6),
    "kph": ("speed", 1 / 3.6),
    "mph": ("speed", 0.44704),
    # time
    "s": ("time", 1.0),
    "ms": ("time", 1e-3),
    "min": ("time", 60.0),
    "h": ("time", 3600.0),
    # frequency
    "hz": ("frequency", 1.0),
    "khz": ("frequency", 1e3),
    # angle
    "rad": ("angle", 1.0),
    "mrad": ("angle", 1e-3),
    "deg": ("angle", math.pi / 180),
    # damping, stiffness, mass, volume
    "n s/m": ("damping", 1.0),
    "ns/m": ("damping", 1.0),
    "kn s/m": ("damping", 1e3),
    "kns/m": ("damping", 1e3),
    "n/m": ("stiffness", 1.0),
    "kn/m": ("stiffness", 1e3),
    "kg": ("mass", 1.0),
    "t": ("mass", 1e3),
    "m^3": ("volume", 1.0),
    "l": ("volume", 1e-3),
}

_QUANTITY = re.compile(r"\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*(.*?)\s*\Z")


def unit_factor(unit: str) -> tuple[str, float] | None:
    """(dimension, factor to SI) of a unit spelling, case-insensitive; None if unknown."""
    return UNITS.get(" ".join(unit.lower().split()))


def parse_quantity(text: str, unit: str, name: str) -> float:
    """The number of ``text`` in ``unit``: ``"60km/h"`` with unit ``"m/s"`` is 16.67.

    Parameters
    ----------
    text : str
        A number, optionally followed by a unit (``60``, ``60km/h``, ``60 km/h``).
    unit : str
        The unit the value is wanted in (the field's); a bare number is in it.
    name : str
        The field, for messages.

    Raises
    ------
    ParameterError
        Not a number; an unknown unit; a unit of another dimension than ``unit``'s.
    """
    match = _QUANTITY.match(text)
    if not match:
        raise ParameterError(f"{name} = {text!r}: expected a number [{unit}]")
    number, given = float(match.group(1)), match.group(2)
    if not given or given == unit:
        return number
    have, want = unit_factor(given), unit_factor(unit)
    if have is None:
        known = ", ".join(u for u, (d, _) in UNITS.items() if want and d == want[0])
        raise ParameterError(
            f"{name} = {text!r}: unknown unit {given!r}"
            + (f"; for [{unit}] write one of {known}" if known else f"; expected [{unit}]")
        )
    if want is None or have[0] != want[0]:
        raise ParameterError(f"{name} = {text!r}: {given} is not a unit of [{unit}]")
    return number * have[1] / want[1]


#: How an SI-suffixed name reads for an engineer: suffix -> (unit shown, factor from SI),
#: longest suffixes first (angles in deg, strokes in mm, as every table of cabctl).
DISPLAY_UNITS = (
    ("_m_s1_75", "m/s^1.75", 1.0),
    ("_m_s2", "m/s²", 1.0),
    ("_per_s", "1/s", 1.0),
    ("_rad", "deg", 180.0 / math.pi),
    ("_hz", "Hz", 1.0),
    ("_m", "mm", 1e3),
    ("_s", "s", 1.0),
)


def display(name: str) -> tuple[str, str, float]:
    """``(label, unit, factor)`` of a name with an SI suffix: ``"max_mount_stroke_m"`` ->
    ``("max mount stroke", "mm", 1000.0)``; a name without one: ``(name, "", 1.0)``.
    Multiply the SI value by ``factor`` to show it in ``unit``."""
    for suffix, unit, factor in DISPLAY_UNITS:
        if name.endswith(suffix) and len(name) > len(suffix):
            return name[: -len(suffix)].replace("_", " "), unit, factor
    return name, "", 1.0
