"""Errors with the field, the value and the unit, and the checks that raise them."""

from __future__ import annotations

import difflib
import math
import numbers
from collections.abc import Iterable


class ParameterError(ValueError):
    """An invalid parameter value; the message names the field, the value and the unit."""


def check_number(
    field: str,
    value,
    unit: str,
    *,
    positive: bool = False,
    nonnegative: bool = False,
    minimum: float | None = None,
    maximum: float | None = None,
) -> float:
    """Return ``value`` as a float or raise :class:`ParameterError` naming ``field``.

    Parameters
    ----------
    field : str
        Name of the field, as the user writes it (``"mass"``, ``"mounts.rear_left.damping"``).
    value : object
        The value to check (a real number, numpy scalars included); booleans and
        non-numbers are rejected.
    unit : str
        Unit of the field, quoted in the message (``"kg"``).
    positive, nonnegative : bool
        Require ``value > 0`` or ``value >= 0``.
    minimum, maximum : float, optional
        Inclusive bounds.
    """
    # numbers.Real also admits numpy scalars (np.float32, np.int64, ...); bool is excluded.
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ParameterError(f"{field} = {value!r}: expected a number [{unit}]")
    number = float(value)
    if not math.isfinite(number):
        raise ParameterError(f"{field} = {number!r} [{unit}]: must be finite")
    if positive and number <= 0.0:
        raise ParameterError(f"{field} = {number!r} [{unit}]: must be positive")
    if nonnegative and number < 0.0:
        raise ParameterError(f"{field} = {number!r} [{unit}]: must not be negative")
    if minimum is not None and number < minimum:
        raise ParameterError(f"{field} = {number!r} [{unit}]: must be >= {minimum:g}")
    if maximum is not None and number > maximum:
        raise ParameterError(f"{field} = {number!r} [{unit}]: must be <= {maximum:g}")
    return number


def check_vector(field: str, value, unit: str, length: int = 3) -> tuple[float, ...]:
    """Return ``value`` as a tuple of ``length`` finite floats or raise ParameterError."""
    if isinstance(value, str) or not isinstance(value, Iterable):
        raise ParameterError(f"{field} = {value!r}: expected {length} numbers [{unit}]")
    items = list(value)
    if len(items) != length:
        raise ParameterError(
            f"{field} = {value!r}: expected {length} numbers [{unit}], got {len(items)}"
        )
    return tuple(check_number(f"{field}[{i}]", v, unit) for i, v in enumerate(items))


def check_choice(field: str, value, choices) -> str:
    """Return the canonical spelling of ``value`` among ``choices`` (case-insensitive).

    Raises
    ------
    ParameterError
        ``value`` is not a string or not one of ``choices``; the message lists them and
        suggests the closest.
    """
    choices = tuple(choices)
    if isinstance(value, str):
        for choice in choices:
            if value.strip().lower() == choice.lower():
                return choice
        close = difflib.get_close_matches(
            value.strip().lower(), [c.lower() for c in choices], n=1, cutoff=0.5
        )
    else:
        close = []
    hint = ""
    if close:
        hint = f"; did you mean {next(c for c in choices if c.lower() == close[0])!r}?"
    raise ParameterError(f"{field} = {value!r}: must be one of {', '.join(choices)}{hint}")


def reject_unknown_keys(keys: Iterable[str], allowed: Iterable[str], where: str) -> None:
    """Raise ParameterError for the first key not in ``allowed``, suggesting the closest."""
    allowed = sorted(allowed)
    for key in keys:
        if key not in allowed:
            prefix = f"{where}." if where else ""
            close = difflib.get_close_matches(key, allowed, n=1, cutoff=0.5)
            hint = (
                f"; did you mean {prefix + close[0]!r}?"
                if close
                else f"; known keys: {', '.join(allowed)}"
            )
            raise ParameterError(f"unknown key {prefix + key!r}{hint}")


class SimulationError(RuntimeError):
    """A simulation diverged; the message names the time and the state."""
