"""The fields of an excitation: unit, checks and spec key, declared once per field.

Every numeric or choice field of an excitation dataclass is declared with
:func:`spec_field`, which stores a :class:`FieldSpec` in the field's metadata. From it

- :func:`check_fields` (called by each ``__post_init__``) validates and normalises every
  field (a float, the canonical spelling of a choice, a tuple of 4 floats, an int seed);
- :mod:`cabctl.excitation.spec` builds the keys of :func:`parse_excitation` and writes
  :meth:`Excitation.to_spec`.

So a unit or a bound is written once and the constructor and the command line agree.
Rules that tie several fields together (a custom pattern needs weights) stay in the
classes.
"""

from __future__ import annotations

import dataclasses
import functools
import warnings
from collections.abc import Callable
from dataclasses import dataclass

from cabctl.core.errors import ImplausibleValueWarning
from cabctl.core.signals import MOUNT_NAMES
from cabctl.core.validation import check_choice, check_number, check_seed, check_vector

__all__ = [
    "MOUNT_VECTOR",
    "PLAUSIBLE_SPEED",
    "SPEC",
    "SPEED_KMH",
    "Alias",
    "FieldSpec",
    "check_fields",
    "field_specs",
    "spec_field",
    "to_spec",
]

#: Key of the :class:`FieldSpec` in a field's metadata.
SPEC = "cabctl.excitation.spec"

#: Number of values of a per-mount vector field: one per mount.
MOUNT_VECTOR = len(MOUNT_NAMES)


@dataclass(frozen=True)
class Alias:
    """A second spec key for a field, in another unit.

    Attributes
    ----------
    key : str
        The key (``"speed_kmh"``).
    unit : str
        Its unit, quoted in messages (``"km/h"``).
    scale : float
        Factor from the alias unit to the field's unit [-] (``1 / 3.6``).
    """

    key: str
    unit: str
    scale: float


#: The ``speed_kmh`` spec key of a vehicle speed field in [m/s].
SPEED_KMH = Alias("speed_kmh", "km/h", 1 / 3.6)

#: The largest plausible vehicle speed [m/s] and why (``plausible`` of a speed field).
PLAUSIBLE_SPEED = (50.0, "a truck: 180 km/h")


@dataclass(frozen=True)
class FieldSpec:
    """Unit, checks and spec keys of one excitation field; the attributes are the
    parameters of :func:`spec_field`, which builds it."""

    key: str
    unit: str = "-"
    positive: bool = False
    nonnegative: bool = False
    minimum: float | None = None
    maximum: float | None = None
    choices: tuple[str, ...] = ()
    vector: bool = False
    seed: bool = False
    optional: bool = False
    spec_none: bool = False
    aliases: tuple[Alias, ...] = ()
    plausible: tuple[float, str] | None = None
    convert: Callable | None = None
    text: Callable | None = None

    def warn_if_implausible(self, owner: str, value) -> None:
        """A :class:`ImplausibleValueWarning` when ``|value|`` exceeds the plausible
        bound: a value in the wrong unit, most likely."""
        if self.plausible is None or value is None or isinstance(value, str):
            return
        if self.convert is not None:
            return
        bound, reason = self.plausible
        if abs(float(value)) > bound:
            warnings.warn(
                f"{owner}.{self.key} = {float(value):g} [{self.unit}] is above {bound:g} "
                f"{self.unit} ({reason}); if it is in another unit, write the unit with the "
                "number (e.g. 60km/h, 35mm)",
                ImplausibleValueWarning,
                stacklevel=4,
            )

    def check(self, name: str, value):
        """``value`` checked and normalised, or :class:`ParameterError` naming ``name``,
        the value and the unit."""
        if value is None and self.optional:
            return None
        if self.convert is not None:
            return self.convert(name, value)
        if self.choices:
            return check_choice(name, value, self.choices)
        if self.seed:
            return check_seed(name, value)
        if self.vector:
            return check_vector(name, value, self.unit, length=MOUNT_VECTOR)
        return self.check_number(name, value)

    def check_number(self, name: str, value, unit: str | None = None, scale: float = 1.0) -> float:
        """:func:`cabctl.core.errors.check_number` with this field's bounds.

        ``unit`` and ``scale`` are those of an :class:`Alias` when the value is given in
        its unit (the bounds are converted); by default the field's.
        """
        return check_number(
            name,
            value,
            self.unit if unit is None else unit,
            positive=self.positive,
            nonnegative=self.nonnegative,
            minimum=None if self.minimum is None else self.minimum / scale,
            maximum=None if self.maximum is None else self.maximum / scale,
        )


def spec_field(
    key: str,
    unit: str = "-",
    *,
    default=dataclasses.MISSING,
    positive: bool = False,
    nonnegative: bool = False,
    minimum: float | None = None,
    maximum: float | None = None,
    choices=(),
    vector: bool = False,
    seed: bool = False,
    optional: bool = False,
    spec_none: bool = False,
    aliases: tuple[Alias, ...] = (),
    plausible: tuple[float, str] | None = None,
    convert: Callable | None = None,
    text: Callable | None = None,
) -> dataclasses.Field:
    """A dataclass field with its unit, checks and spec key in the metadata.

    Parameters
    ----------
    key : str
        Key of the field in a :func:`parse_excitation` spec (``"amplitude"``).
    unit : str
        Unit quoted in messages (``"m"``); ``"-"`` for dimensionless and choice fields.
    default : object, optional
        Default value; without one the field, and its spec key, is required.
    positive, nonnegative : bool
        Require ``value > 0`` or ``value >= 0``.
    minimum, maximum : float, optional
        Inclusive bounds [``unit``].
    choices : iterable of str
        The allowed spellings (case-insensitive; stored canonical).
    vector : bool
        A tuple of 4 numbers, one per mount (``a/b/c/d`` in a spec).
    seed : bool
        A non-negative integer seed [-].
    optional : bool
        The constructor accepts None (then no check).
    spec_none : bool
        A spec may give ``none`` (or ``off``) for None, and :meth:`Excitation.to_spec`
        writes ``key=none`` (for a field whose default is not None).
    aliases : tuple of Alias
        Further keys in other units (``speed_kmh``).
    plausible : (float, str), optional
        The largest plausible magnitude [``unit``] and why: a larger one is accepted
        with an :class:`ImplausibleValueWarning` (a value in another unit, most likely).
    convert : callable, optional
        ``convert(name, value)``: the field's value of a spec text or of what the
        constructor was given (an object field, e.g. a truck from its name or file);
        ParameterError if it cannot.
    text : callable, optional
        ``text(value)``: the spec text of such a value (the inverse of ``convert``).

    Returns
    -------
    dataclasses.Field
        The field, its :class:`FieldSpec` under the metadata key :data:`SPEC`.
    """
    spec = FieldSpec(
        key=key,
        unit=unit,
        positive=positive,
        nonnegative=nonnegative,
        minimum=minimum,
        maximum=maximum,
        choices=tuple(choices),
        vector=vector,
        seed=seed,
        optional=optional,
        spec_none=spec_none,
        aliases=tuple(aliases),
        plausible=plausible,
        convert=convert,
        text=text,
    )
    return dataclasses.field(default=default, metadata={SPEC: spec})


@functools.cache
def field_specs(cls: type) -> tuple[tuple[dataclasses.Field, FieldSpec], ...]:
    """The fields of a dataclass declared with :func:`spec_field`, in declaration order."""
    return tuple((f, f.metadata[SPEC]) for f in dataclasses.fields(cls) if SPEC in f.metadata)


def check_fields(obj) -> None:
    """Check and normalise, in place, every :func:`spec_field` of a frozen dataclass."""
    for f, spec in field_specs(type(obj)):
        value = spec.check(f.name, getattr(obj, f.name))
        object.__setattr__(obj, f.name, value)
        spec.warn_if_implausible(getattr(obj, "kind", type(obj).__name__), value)


def to_spec(excitation) -> str:
    """The :func:`~cabctl.excitation.parse_excitation` string of an excitation (exact round trip).

    Every field is written under its key (not its aliases): floats as ``repr`` (exact),
    vectors as ``a/b/c/d``, None as ``key=none`` where the spec accepts it and left out
    (the default) elsewhere.
    """
    parts = []
    for f, spec in field_specs(type(excitation)):
        value = getattr(excitation, f.name)
        if value is None:
            if spec.spec_none:
                parts.append(f"{spec.key}=none")
            continue
        if spec.text is not None:
            text = spec.text(value)
        elif isinstance(value, tuple):
            text = "/".join(repr(v) for v in value)
        elif isinstance(value, float):
            text = repr(value)
        else:
            text = str(value)
        parts.append(f"{spec.key}={text}")
    return f"{excitation.kind}:" + ",".join(parts)
