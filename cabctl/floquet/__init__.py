"""Periodic orbits, Floquet multipliers and the stability of the periodically excited cab.

Generic tools for any CasADi system ``(x, t[, p]) -> dx/dt`` (:mod:`cabctl.floquet.orbits`):
:func:`periodic_orbit`, :func:`floquet_multipliers`, :func:`period_map`. For the cab under
a steady sine (:mod:`cabctl.floquet.cab`): :func:`stability`, :func:`stability_chart`.
"""

from cabctl.floquet.cab import Stability, StabilityChart, stability, stability_chart
from cabctl.floquet.orbits import (
    PeriodicOrbit,
    floquet_multipliers,
    multiplier_kind,
    period_map,
    periodic_orbit,
)

__all__ = [
    "PeriodicOrbit",
    "Stability",
    "StabilityChart",
    "floquet_multipliers",
    "multiplier_kind",
    "period_map",
    "periodic_orbit",
    "stability",
    "stability_chart",
]
