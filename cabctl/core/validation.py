"""The input checks of cabctl, one home for all: each raises with the field, the value and
the unit (:class:`~cabctl.core.errors.ParameterError` for a bad value, ``TypeError`` for an
argument of the wrong kind)."""

from __future__ import annotations

import difflib
import math
import numbers
import reprlib
from collections.abc import Iterable
from dataclasses import dataclass

from cabctl.core.errors import ParameterError

__all__ = [
    "MAX_POINTS",
    "Range",
    "check_choice",
    "check_count",
    "check_flag",
    "check_magnitudes",
    "check_number",
    "check_patterns",
    "check_points",
    "check_seed",
    "check_vector",
    "reject_unknown_keys",
    "short_repr",
]


@dataclass(frozen=True)
class Range:
    """The physically plausible values of a field (see :data:`cabctl.cab.ranges.RANGES`).

    Parameters
    ----------
    low, high : float
        Inclusive bounds of the accepted magnitude, in ``unit``.
    unit : str
        Unit of the field (``"-"``: dimensionless).
    reason : str
        Why: what the bounds stand for, quoted in the error message.
    zero : bool
        Whether 0 is accepted as well (it switches the element off: no damping, no
        end stops, no gravity), while values between 0 and ``low`` are not.
    """

    low: float
    high: float
    unit: str
    reason: str
    zero: bool = False

    def describe(self) -> str:
        """The accepted values in words, e.g. ``"between 10 kg and 20000 kg"``."""
        unit = "" if self.unit == "-" else f" {self.unit}"
        text = f"between {self.low:g}{unit} and {self.high:g}{unit}"
        return f"0 or {text}" if self.zero else text

    def accepts(self, number: float) -> bool:
        """Whether ``number`` (finite) lies in the range."""
        return (self.zero and number == 0.0) or self.low <= number <= self.high


_REPR = reprlib.Repr()
_REPR.maxlevel = 3
_REPR.maxstring = 60
_REPR.maxother = 60
_REPR.maxlist = _REPR.maxtuple = _REPR.maxdict = 6


def short_repr(value) -> str:
    """``repr(value)`` cut to a readable length for a one-line error message.

    Deeply nested or long values (a parameter file can hold anything) are shortened with
    ``...``; integers too long for ``repr`` are described by their number of digits.
    """
    try:
        return _REPR.repr(value)
    except (ValueError, RecursionError):
        if isinstance(value, int):
            return f"<integer of about {int(value.bit_length() * math.log10(2)) + 1} digits>"
        return f"<{type(value).__name__}>"


def check_number(
    field: str,
    value,
    unit: str,
    *,
    positive: bool = False,
    nonnegative: bool = False,
    minimum: float | None = None,
    maximum: float | None = None,
    limits: Range | None = None,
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
    limits : Range, optional
        The physically plausible range, checked after the sign; the message quotes its
        bounds and reason.
    """
    if type(value) is float:  # the common case, without the abstract class's check
        number = value
    # numbers.Real also admits numpy scalars (np.float32, np.int64, ...); bool is excluded.
    elif isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ParameterError(f"{field} = {short_repr(value)}: expected a number [{unit}]")
    else:
        try:
            number = float(value)
        except OverflowError:  # an integer beyond the float range
            bound = f"must be {limits.describe()} ({limits.reason})" if limits else "too large"
            raise ParameterError(f"{field} = {short_repr(value)} [{unit}]: {bound}") from None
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
    if limits is not None and not limits.accepts(number):
        raise ParameterError(
            f"{field} = {number!r} [{unit}]: must be {limits.describe()} ({limits.reason})"
        )
    return number


def check_vector(
    field: str, value, unit: str, length: int = 3, limits: Range | None = None
) -> tuple[float, ...]:
    """Return ``value`` as a tuple of ``length`` finite floats or raise ParameterError.

    ``limits`` (optional) applies to the magnitude of every component: a signed
    coordinate ``x`` is accepted when ``abs(x)`` is in the range.
    """
    if isinstance(value, str | bytes) or not isinstance(value, Iterable):
        raise ParameterError(f"{field} = {short_repr(value)}: expected {length} numbers [{unit}]")
    try:
        items = list(value)
    except TypeError:  # an iterable that fails to iterate (a 0-d array, ...)
        raise ParameterError(
            f"{field} = {short_repr(value)}: expected {length} numbers [{unit}]"
        ) from None
    if len(items) != length:
        raise ParameterError(
            f"{field} = {short_repr(value)}: expected {length} numbers [{unit}], got {len(items)}"
        )
    numbers_ = tuple(check_number(f"{field}[{i}]", v, unit) for i, v in enumerate(items))
    if limits is not None:
        check_magnitudes(field, numbers_, unit, limits)
    return numbers_


def check_magnitudes(field: str, numbers_: tuple[float, ...], unit: str, limits: Range) -> None:
    """Raise :class:`ParameterError` unless the magnitude of every component of
    ``numbers_`` (finite floats, as :func:`check_vector` returns them) is in ``limits``."""
    for i, number in enumerate(numbers_):
        if not limits.accepts(abs(number)):
            raise ParameterError(
                f"{field}[{i}] = {number!r} [{unit}]: its magnitude must be "
                f"{limits.describe()} ({limits.reason})"
            )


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
    raise ParameterError(
        f"{field} = {short_repr(value)}: must be one of {', '.join(choices)}{hint}"
    )


#: Most frequencies [-] a frequency response is evaluated at (a transmissibility solves a
#: complex 6x6 system at each: 100 000 of them take about 60 MB).
MAX_POINTS = 100_000


def check_points(n) -> int:
    """``n``, a number of frequencies, checked to be a whole number 1 .. :data:`MAX_POINTS`,
    else :class:`~cabctl.core.errors.ParameterError` naming it."""
    whole = isinstance(n, numbers.Integral) or (
        isinstance(n, numbers.Real) and math.isfinite(n) and float(n).is_integer()
    )
    if isinstance(n, bool) or not whole:
        raise ParameterError(f"n = {n!r}: expected a whole number of frequencies [-]")
    return int(check_number("n", n, "-", minimum=1, maximum=MAX_POINTS))


def check_patterns(patterns, choices) -> list[str]:
    """``patterns`` (one name or a sequence of them) checked against ``choices``: their
    canonical spellings, in order; :class:`~cabctl.core.errors.ParameterError` for an
    unknown one or none, TypeError for a value that is neither."""
    if isinstance(patterns, str):
        patterns = (patterns,)
    if not isinstance(patterns, Iterable):
        raise TypeError(f"patterns = {patterns!r}: expected a pattern name or a sequence of them")
    checked = [check_choice("pattern", pattern, choices) for pattern in patterns]
    if not checked:
        raise ParameterError(f"patterns = []: name at least one of {', '.join(choices)}")
    return checked


def reject_unknown_keys(keys: Iterable[str], allowed: Iterable[str], where: str) -> None:
    """Raise ParameterError for the first key not in ``allowed``, suggesting the closest."""
    allowed = sorted(allowed)
    for key in keys:
        if key not in allowed:
            prefix = f"{where}." if where else ""
            key = key if isinstance(key, str) else repr(key)
            close = difflib.get_close_matches(key[:100], allowed, n=1, cutoff=0.5)
            hint = (
                f"; did you mean {prefix + close[0]!r}?"
                if close
                else f"; known keys: {', '.join(allowed)}"
            )
            raise ParameterError(f"unknown key {short_repr(prefix + key)}{hint}")


def check_flag(argument: str, value) -> bool:
    """``value`` checked to be a bool (numpy's included), else TypeError naming
    ``argument``: a string such as ``"no"`` would count as true."""
    if isinstance(value, bool) or _is_numpy_bool(value):
        return bool(value)
    raise TypeError(f"{argument} = {value!r}: expected True or False")


def check_count(argument: str, value, minimum: int = 1) -> int:
    """``value`` checked to be an integer (not a bool) of at least ``minimum``: TypeError for
    another kind, ParameterError below ``minimum``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise TypeError(f"{argument} = {value!r}: expected an integer >= {minimum}")
    if value < minimum:
        raise ParameterError(f"{argument} = {value!r} [-]: must be >= {minimum}")
    return int(value)


def check_seed(field: str, value) -> int | None:
    """``value`` as an int seed (None passes) or :class:`ParameterError` naming ``field``."""
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < 0:
        raise ParameterError(f"{field} = {value!r}: expected a non-negative integer [-]")
    return int(value)


def _is_numpy_bool(value) -> bool:
    """Whether ``value`` is a numpy bool scalar (tested by its dtype: this module, the
    command line's first import, does not load numpy)."""
    dtype = getattr(value, "dtype", None)
    return getattr(dtype, "kind", None) == "b" and getattr(value, "shape", None) == ()
