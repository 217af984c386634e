"""Command-line specs ``KIND:key=value,...``: :func:`parse_excitation` and :func:`to_spec`.

The keys of each kind, their units, checks and aliases are read from the fields'
metadata (:func:`cabctl.excitation.fields.spec_field`); a key is required when its field
has no default.
"""

from __future__ import annotations

import difflib
import functools
from dataclasses import MISSING, dataclass

from cabctl.core.errors import ParameterError
from cabctl.core.signals import MOUNT_NAMES
from cabctl.core.units import parse_quantity
from cabctl.core.validation import check_choice, reject_unknown_keys
from cabctl.excitation.base import Excitation
from cabctl.excitation.bump import Bump
from cabctl.excitation.fields import MOUNT_VECTOR, FieldSpec, field_specs
from cabctl.excitation.periodic import Chirp, Sine
from cabctl.excitation.road import RoadExcitation
from cabctl.excitation.superposition import SEPARATOR, Superposition

__all__ = ["KINDS", "KIND_ALIASES", "SpecKey", "parse_excitation", "spec_keys"]

#: The excitation class of each spec kind.
KINDS: dict[str, type[Excitation]] = {cls.kind: cls for cls in (Sine, Chirp, Bump, RoadExcitation)}

#: Older spelling of a kind, still read: the chirp was once called ``sweep``.
KIND_ALIASES: dict[str, str] = {"sweep": "chirp"}

#: Spec values that give None to a field declared with ``spec_none``.
_NONE_WORDS = ("none", "off")


@dataclass(frozen=True)
class SpecKey:
    """One key of a kind's spec: the field it sets, in which unit.

    Attributes
    ----------
    field : str
        Name of the constructor field.
    spec : FieldSpec
        The field's unit and checks.
    unit : str
        Unit the value is given in (the field's, or an alias's).
    scale : float
        Factor to the field's unit [-] (1 but for an alias).
    required : bool
        The field has no default.
    """

    field: str
    spec: FieldSpec
    unit: str
    scale: float = 1.0
    required: bool = False


@functools.cache
def spec_keys(cls: type[Excitation]) -> dict[str, SpecKey]:
    """The spec keys of an excitation class, in field order, each field's aliases after
    its key."""
    keys: dict[str, SpecKey] = {}
    for f, spec in field_specs(cls):
        required = f.default is MISSING and f.default_factory is MISSING
        keys[spec.key] = SpecKey(f.name, spec, spec.unit, required=required)
        for alias in spec.aliases:
            keys[alias.key] = SpecKey(f.name, spec, alias.unit, alias.scale, required)
    return keys


def _convert(name: str, raw: str, key: SpecKey):
    """Convert one spec value, raising ParameterError naming the key, value and unit."""
    spec = key.spec
    if spec.spec_none and raw.lower() in _NONE_WORDS:
        return None
    if spec.convert is not None:
        return spec.convert(name, raw)
    if spec.choices:
        return check_choice(name, raw, spec.choices)
    if spec.seed:
        if not raw.isdigit():
            raise ParameterError(f"{name} = {raw!r}: expected a non-negative integer [-]")
        return int(raw)
    texts = raw.split("/") if spec.vector else [raw]
    if spec.vector and len(texts) != MOUNT_VECTOR:
        raise ParameterError(
            f"{name} = {raw!r}: expected {MOUNT_VECTOR} numbers [{key.unit}] separated by "
            f"'/', one per mount ({', '.join(MOUNT_NAMES)})"
        )
    values = []
    for i, text in enumerate(texts):
        label = f"{name}[{i}]" if spec.vector else name
        try:
            number = float(text)
        except ValueError:  # a number with its unit: 60km/h, 35mm
            number = parse_quantity(text, key.unit, label)
        number = spec.check_number(label, number, key.unit, key.scale)
        values.append(number * key.scale if key.scale != 1.0 else number)
    return tuple(values) if spec.vector else values[0]


def parse_excitation(spec: str) -> Excitation:
    """Build an excitation from a command-line spec ``KIND:key=value,key=value,...``.

    Kinds and keys (units in brackets; defaults as in the classes):

    - ``sine`` (:class:`~cabctl.excitation.Sine`): ``amplitude`` [m], ``frequency`` [Hz],
      ``pattern`` (heave, torsion, bending, warp, custom), ``axis`` (x, y, z), ``phase``
      [rad], ``ramp`` [s], ``weights`` [-] and ``phases`` [rad] as 4 values ``a/b/c/d`` per
      mount (``weights`` implies ``pattern=custom``).
      Example ``sine:amplitude=0.005,frequency=1.0,pattern=torsion``.
    - ``chirp`` (:class:`~cabctl.excitation.Chirp`; ``sweep`` is read as ``chirp``):
      ``amplitude`` [m], ``f_start`` [Hz],
      ``f_end`` [Hz], ``duration`` [s], ``law`` (linear, log), ``pattern``, ``axis``,
      ``ramp`` [s]. Example ``chirp:amplitude=0.005,f_start=0.5,f_end=5,duration=20,law=log``.
    - ``bump`` (:class:`~cabctl.excitation.Bump`): ``height`` [m] (negative: pothole),
      ``length`` [m], ``speed`` [m/s] or ``speed_kmh`` [km/h], ``start`` [s], ``side``
      (both, left, right), ``shape`` (cosine, half_sine), ``truck`` [-] (6x4, 4x2, filter, a
      truck file FILE.toml, or none: the bump under the frame itself).
      Example ``bump:height=0.04,length=0.6,speed=8``.
    - ``road`` (:class:`~cabctl.excitation.RoadExcitation`): ``class`` (A..H), ``speed``
      [m/s] or ``speed_kmh`` [km/h], ``seed`` [-], ``length`` [m], ``track`` [m] (wheel
      track spacing, >= 0), ``correlation`` [-] (0..1, one correlation at every
      wavelength; left out: the isotropic road's coherence of tracks ``track`` apart),
      ``chassis_hz`` [Hz] or ``none``, ``chassis_damping`` [-], ``truck`` [-] (6x4, 4x2,
      filter, a truck file FILE.toml, or none: the ``chassis_hz`` filter), ``ramp`` [s],
      ``dx`` [m], ``waviness`` [-]. Example ``road:class=C,speed_kmh=60,seed=1,truck=6x4``.
    - several of these joined by `` + `` (spaces around the plus): their sum
      (:class:`~cabctl.excitation.superposition.Superposition`). Example
      ``sine:amplitude=0.002,frequency=4.7,pattern=torsion + road:class=B,speed_kmh=40``.

    Keys and choice values are case-insensitive. A number may carry its unit
    (``speed=60km/h``, ``amplitude=35mm``, ``ramp=500ms``; :mod:`cabctl.core.units`): it
    is converted to the key's unit; a bare number is in the key's unit.
    :meth:`Excitation.to_spec` is the inverse.

    Parameters
    ----------
    spec : str
        The spec.

    Returns
    -------
    Excitation
        The excitation of that kind.

    Raises
    ------
    ParameterError
        Unknown kind or key (with the closest known one), a value that is not a number,
        out of range, or not one of the choices; a missing required key; a key given
        twice. The message names the key, the value and the unit.
    """
    if not isinstance(spec, str):
        raise ParameterError(f"excitation = {spec!r}: expected a string KIND:key=value,...")
    if SEPARATOR.strip() in spec and SEPARATOR in spec:
        return Superposition(tuple(parse_excitation(part) for part in spec.split(SEPARATOR)))
    kind, _, rest = spec.strip().partition(":")
    kind = kind.strip().lower()
    kind = KIND_ALIASES.get(kind, kind)
    if kind not in KINDS:
        close = difflib.get_close_matches(kind, list(KINDS), n=1, cutoff=0.5)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise ParameterError(
            f"excitation kind {kind!r} in {spec!r}: unknown{hint} "
            f"(known: {', '.join(sorted(KINDS))}; form KIND:key=value,...)"
        )
    cls = KINDS[kind]
    keys = spec_keys(cls)
    items: dict[str, str] = {}
    for token in rest.split(","):
        token = token.strip()
        if not token:
            continue
        key, eq, value = token.partition("=")
        key = key.strip().lower()
        if not eq:
            raise ParameterError(f"excitation {kind}: {token!r} is not key=value")
        if key in items:
            raise ParameterError(f"excitation {kind}: key {kind}.{key} given twice")
        items[key] = value.strip()
    reject_unknown_keys(items, keys, where=kind)
    kwargs: dict = {}
    given_as: dict[str, str] = {}
    for key, raw in items.items():
        k = keys[key]
        if k.field in kwargs:
            raise ParameterError(
                f"excitation {kind}: give either {kind}.{given_as[k.field]} or {kind}.{key}, "
                "not both"
            )
        kwargs[k.field] = _convert(f"{kind}.{key}", raw, k)
        given_as[k.field] = key
    for k in keys.values():
        if k.required and k.field not in kwargs:
            aliases = [f"{kind}.{a} [{ka.unit}]" for a, ka in keys.items() if ka.field == k.field]
            raise ParameterError(f"excitation {kind}: {' or '.join(aliases)} is required")
    try:
        return cls._from_spec(kwargs)
    except ParameterError as exc:
        raise ParameterError(f"excitation {kind}: {exc}") from None
