"""Elastic elements of the cab mounts: linear, cubic hardening, polytropic air bellow.

Every element maps the mount's axial *extension* ``u`` [m] (``u > 0``: rebound, the cab
moves away from the frame; ``u < 0``: bump) to the axial *support force* ``F`` [N] that
pushes the cab away from the frame. At the design pose ``u = 0`` and ``F(0) = F0``, the
static load share of the mount (levelling valves set an air bellow's pressure for it).
The tangent stiffness is ``-dF/du`` [N/m], and the elastic potential energy relative to the
design pose is ``U(u) = -integral_0^u F(s) ds`` [J] (so ``dU/du = -F``; the ``F0 u`` part is
the work of the preload against gravity).

The force laws use only ``+ - * / **``, so they evaluate on numpy arrays and on CasADi
symbols alike. Every parameter is checked against its entry of
:data:`cabctl.params.RANGES` (a :class:`cabctl.errors.ParameterError` names the field, the
value, the unit and the accepted range); inside those ranges no force, energy or stiffness
overflows.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import ClassVar

from cabctl.errors import check_number

#: Standard atmosphere [Pa].
STANDARD_ATMOSPHERE = 101_325.0


def _set_checked(spring, name: str, **sign) -> None:
    """Validate field ``name`` of a frozen spring (sign, then :data:`cabctl.params.RANGES`)
    and store it as a float."""
    from cabctl.params import RANGES  # params imports this module

    value = check_number(
        name, getattr(spring, name), spring.units[name], limits=RANGES[name], **sign
    )
    object.__setattr__(spring, name, value)


@dataclass(frozen=True)
class LinearSpring:
    """Linear elastic element, ``F = F0 - c u``.

    Parameters
    ----------
    stiffness : float
        Axial stiffness ``c`` [N/m].
    """

    stiffness: float
    kind: ClassVar[str] = "linear"
    units: ClassVar[dict[str, str]] = {"stiffness": "N/m"}

    def __post_init__(self) -> None:
        _set_checked(self, "stiffness", positive=True)

    def force(self, u, static_load: float):
        """Axial support force [N] at extension ``u`` [m] for preload ``static_load`` [N]."""
        return static_load - self.stiffness * u

    def potential(self, u, static_load: float):
        """Elastic energy ``-integral_0^u F ds`` [J] at extension ``u`` [m]."""
        return -static_load * u + 0.5 * self.stiffness * u**2

    def tangent_stiffness(self, static_load: float) -> float:
        """Tangent stiffness ``-dF/du`` at the design pose [N/m]."""
        return float(self.stiffness)


@dataclass(frozen=True)
class CubicSpring:
    """Progressive (hardening) element, ``F = F0 - c u - c3 u**3``.

    Parameters
    ----------
    stiffness : float
        Linear stiffness ``c`` [N/m].
    cubic : float
        Cubic hardening coefficient ``c3`` [N/m^3], ``>= 0``.
    """

    stiffness: float
    cubic: float
    kind: ClassVar[str] = "cubic"
    units: ClassVar[dict[str, str]] = {"stiffness": "N/m", "cubic": "N/m^3"}

    def __post_init__(self) -> None:
        _set_checked(self, "stiffness", positive=True)
        _set_checked(self, "cubic", nonnegative=True)

    def force(self, u, static_load: float):
        """Axial support force [N] at extension ``u`` [m] for preload ``static_load`` [N]."""
        return static_load - self.stiffness * u - self.cubic * u**3

    def potential(self, u, static_load: float):
        """Elastic energy ``-integral_0^u F ds`` [J] at extension ``u`` [m]."""
        return -static_load * u + 0.5 * self.stiffness * u**2 + 0.25 * self.cubic * u**4

    def tangent_stiffness(self, static_load: float) -> float:
        """Tangent stiffness ``-dF/du`` at the design pose [N/m]."""
        return float(self.stiffness)


@dataclass(frozen=True)
class AirSpring:
    """Polytropic air bellow with constant effective area.

    ``F = A_e (p - p_a)``, ``p = p0 (V0 / (V0 + A_e u))**n``, with the static absolute
    pressure ``p0 = p_a + F0 / A_e`` set by the levelling valve for the static load ``F0``.
    Its tangent stiffness ``n p A_e**2 / V`` grows with the bellow's compression, which is
    what makes the roll and pitch stiffness depend on heave.

    Parameters
    ----------
    effective_area : float
        Effective area ``A_e`` [m^2].
    volume : float
        Air volume at the design pose ``V0`` [m^3].
    polytropic_index : float
        Polytropic exponent ``n`` [-]: 1.0 isothermal (static), 1.4 adiabatic; cab
        vibration at about 1 Hz is in between (default 1.35).
    ambient_pressure : float
        Ambient absolute pressure ``p_a`` [Pa].
    """

    effective_area: float
    volume: float
    polytropic_index: float = 1.35
    ambient_pressure: float = STANDARD_ATMOSPHERE
    kind: ClassVar[str] = "air"
    units: ClassVar[dict[str, str]] = {
        "effective_area": "m^2",
        "volume": "m^3",
        "polytropic_index": "-",
        "ambient_pressure": "Pa",
    }

    def __post_init__(self) -> None:
        _set_checked(self, "effective_area", positive=True)
        _set_checked(self, "volume", positive=True)
        _set_checked(self, "polytropic_index")
        _set_checked(self, "ambient_pressure", nonnegative=True)

    def static_pressure(self, static_load: float) -> float:
        """Absolute bellow pressure at the design pose ``p0`` [Pa]."""
        return self.ambient_pressure + static_load / self.effective_area

    def force(self, u, static_load: float):
        """Axial support force [N] at extension ``u`` [m] for preload ``static_load`` [N]."""
        area, volume = self.effective_area, self.volume
        # (V0 / V)**n written as (V / V0)**-n: no division
        ratio = _power(1.0 + (area / volume) * u, -self.polytropic_index)
        return area * (self.static_pressure(static_load) * ratio - self.ambient_pressure)

    def potential(self, u, static_load: float):
        """Elastic energy ``-integral_0^u F ds`` [J] at extension ``u`` [m].

        ``p0 V0^n [V0^(1-n) - V^(1-n)] / (1 - n) + p_a A_e u`` with ``V = V0 + A_e u``
        (``p0 V0 ln(V0 / V) + p_a A_e u`` for the isothermal ``n = 1``).
        """
        import numpy as np

        area, volume, n = self.effective_area, self.volume, self.polytropic_index
        p0 = self.static_pressure(static_load)
        v = volume + area * u
        if n == 1.0:
            log = np.log if not _is_symbolic(v) else _casadi_log
            gas = -p0 * volume * log(v / volume)
        else:
            gas = p0 * volume**n * (volume ** (1 - n) - v ** (1 - n)) / (1 - n)
        return gas + self.ambient_pressure * area * u

    def tangent_stiffness(self, static_load: float) -> float:
        """Tangent stiffness ``n p0 A_e**2 / V0`` at the design pose [N/m]."""
        return (
            self.polytropic_index
            * self.static_pressure(static_load)
            * self.effective_area**2
            / self.volume
        )

    def stroke_to_solid(self) -> float:
        """Compression at which the air volume would vanish, ``V0 / A_e`` [m]."""
        return self.volume / self.effective_area


def _is_symbolic(value) -> bool:
    return type(value).__module__.startswith("casadi")


def _casadi_log(value):
    import casadi

    return casadi.log(value)


def _power(base, exponent: float):
    """``base**exponent`` for ``base > 0``; symbolically as ``exp(exponent log(base))``,
    which compiles to cheaper C than libm's general ``pow`` (the bellows' power is the
    single most expensive operation of the simulation step) and agrees to round-off."""
    if _is_symbolic(base):
        import casadi

        return casadi.exp(exponent * casadi.log(base))
    return base**exponent


Spring = LinearSpring | CubicSpring | AirSpring
SPRING_KINDS: dict[str, type] = {cls.kind: cls for cls in (LinearSpring, CubicSpring, AirSpring)}


def spring_from_mapping(data: dict, where: str) -> Spring:
    """Build an elastic element from a TOML table ``{"kind": ..., **parameters}``."""
    from cabctl.errors import ParameterError, reject_unknown_keys, short_repr

    kind = data.get("kind")
    if not isinstance(kind, str) or kind not in SPRING_KINDS:
        raise ParameterError(
            f"{where}.kind = {kind!r}: must be one of {', '.join(map(repr, SPRING_KINDS))}"
        )
    cls = SPRING_KINDS[kind]
    fields = {f.name for f in dataclasses.fields(cls)}
    reject_unknown_keys({k for k in data if k != "kind"}, fields, where)
    kwargs = {}
    for name, value in data.items():
        if name == "kind":
            continue
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ParameterError(
                f"{where}.{name} = {short_repr(value)}: expected a number [{cls.units[name]}]"
            )
        kwargs[name] = value  # the element's own check converts and bounds it
    try:
        return cls(**kwargs)
    except TypeError as exc:  # a required parameter is missing
        missing = sorted(
            f.name
            for f in dataclasses.fields(cls)
            if f.name not in kwargs and f.default is dataclasses.MISSING
        )
        raise ParameterError(
            f"{where}: a {kind!r} spring needs {', '.join(missing)} "
            f"[{', '.join(cls.units[m] for m in missing)}]"
        ) from exc
    except ParameterError as exc:
        raise ParameterError(f"{where}.{exc}") from None


def spring_to_mapping(spring: Spring) -> dict:
    """The TOML table of an elastic element (inverse of :func:`spring_from_mapping`)."""
    out = {"kind": spring.kind}
    for f in dataclasses.fields(spring):
        out[f.name] = float(getattr(spring, f.name))
    return out
