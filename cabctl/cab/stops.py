"""End stops of the cab mounts: a bump stop and a rebound stop on every mount.

A stop engages once the mount's stroke has used up its ``clearance`` [m], the free travel
from the design pose: the bump stop at ``u = -clearance`` (compression), the rebound stop
(a strap or the damper's rebound stop) at ``u = +clearance``. On the *penetration*
``e >= 0`` beyond contact it pushes back with ``k e + k3 e**3`` [N]: rubber stops are
progressive, a linear one (``k3 = 0``) is what a strap or a stiff bushing gives. Its
potential is ``k e**2 / 2 + k3 e**4 / 4`` [J], its tangent stiffness ``k + 3 k3 e**2`` [N/m].

The laws use only ``+ - * **``, so they evaluate on numpy arrays and on CasADi symbols
alike; the penetration itself (a comparison) is left to the model, which writes it as a
branch-free select (:mod:`cabctl.model.nonlinear`) or with ``numpy.maximum``
(:mod:`cabctl.model.numpy_twin`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from cabctl.cab.ranges import RANGES
from cabctl.cab.springs import is_zero
from cabctl.core.errors import ParameterError
from cabctl.core.validation import check_number, reject_unknown_keys, short_repr

__all__ = ["EndStop", "stop_from_mapping", "stop_to_mapping"]


@dataclass(frozen=True)
class EndStop:
    """A progressive end stop, ``F = k e + k3 e**3`` on the penetration ``e`` [m].

    Parameters
    ----------
    clearance : float
        Free travel from the design pose to contact [m].
    stiffness : float
        Rate at contact ``k`` [N/m] (0 with ``cubic`` 0: no stop).
    cubic : float
        Progressive term ``k3`` [N/m^3], ``>= 0``.

    Raises
    ------
    ParameterError
        A value outside its :data:`cabctl.cab.ranges.RANGES` entry (the keys of
        :attr:`ranges`), naming the field, the value and the unit.
    """

    clearance: float
    stiffness: float
    cubic: float = 0.0
    units: ClassVar[dict[str, str]] = {"clearance": "m", "stiffness": "N/m", "cubic": "N/m^3"}
    #: Field -> its :data:`cabctl.cab.ranges.RANGES` key (a stop is stiffer than a spring).
    ranges: ClassVar[dict[str, str]] = {
        "clearance": "clearance",
        "stiffness": "stop_stiffness",
        "cubic": "stop_cubic",
    }

    def __post_init__(self) -> None:
        for name, sign in (
            ("clearance", {"positive": True}),
            ("stiffness", {"nonnegative": True}),
            ("cubic", {"nonnegative": True}),
        ):
            value = check_number(
                name,
                getattr(self, name),
                self.units[name],
                limits=RANGES[self.ranges[name]],
                **sign,
            )
            object.__setattr__(self, name, value)

    @property
    def engaged(self) -> bool:
        """Whether the stop pushes back at all (a stiffness or a cubic term)."""
        return self.stiffness > 0 or self.cubic > 0

    def force(self, penetration):
        """Force of the stop [N] at ``penetration`` ``e >= 0`` beyond contact [m]."""
        e = penetration
        if is_zero(self.cubic):  # a linear stop: the same operations as k e alone
            return self.stiffness * e
        return self.stiffness * e + self.cubic * e**3

    def potential(self, penetration):
        """Elastic energy of the stop ``k e**2 / 2 + k3 e**4 / 4`` [J] at ``penetration`` [m]."""
        e = penetration
        if is_zero(self.cubic):
            return 0.5 * self.stiffness * e**2
        return 0.5 * self.stiffness * e**2 + 0.25 * self.cubic * e**4

    def tangent_stiffness(self, penetration: float = 0.0) -> float:
        """Tangent stiffness ``k + 3 k3 e**2`` [N/m] at ``penetration`` [m] (contact: 0)."""
        return float(self.stiffness + 3.0 * self.cubic * penetration**2)


def stop_from_mapping(data, base: EndStop, where: str) -> EndStop:
    """An end stop from a TOML table, the keys left out taken from ``base``."""
    if not isinstance(data, dict):
        raise ParameterError(
            f"{where} = {short_repr(data)}: expected a table with "
            f"{', '.join(f'{k} [{u}]' for k, u in EndStop.units.items())}"
        )
    reject_unknown_keys(data, EndStop.units, where)
    values = stop_to_mapping(base)
    for key, value in data.items():
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ParameterError(
                f"{where}.{key} = {short_repr(value)}: expected a number [{EndStop.units[key]}]"
            )
        values[key] = value
    try:
        return EndStop(**values)
    except ParameterError as exc:
        raise ParameterError(f"{where}.{exc}") from None


def stop_to_mapping(stop: EndStop) -> dict:
    """The TOML table of an end stop (inverse of :func:`stop_from_mapping`)."""
    return {name: float(getattr(stop, name)) for name in EndStop.units}
