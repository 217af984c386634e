"""Periodic orbits, Floquet multipliers and the stability of the periodically excited cab.

Generic tools for any CasADi system ``(x, t[, p]) -> dx/dt`` (:mod:`cabctl.floquet.orbits`):
:func:`periodic_orbit`, :func:`floquet_multipliers`, :func:`period_map`; for a system forced
at ``w``, ``(x, t, w) -> dx/dt`` (:mod:`cabctl.floquet.continuation`): :func:`continue_orbits`
(branches through folds), :func:`stepped_sine` (the test-bench sweep),
:func:`duffing_harmonic_balance` and :func:`duffing_backbone` (closed-form overlays).
For the cab under a steady sine: :func:`stability` (:mod:`cabctl.floquet.cab_stability`),
:func:`stability_chart` (:mod:`cabctl.floquet.cab_chart`), :func:`frequency_response` (with
the branches crossing it at its branch points) and :func:`stepped_sine_response` (the rig's
sweep, simulated; :mod:`cabctl.floquet.cab_response`), all on the cab's compiled period map
(:mod:`cabctl.floquet.cab_period_map`, which also names the :data:`RESPONSE_ROWS`).
"""

from cabctl.floquet.cab_chart import StabilityChart, stability_chart
from cabctl.floquet.cab_period_map import RESPONSE_ROWS
from cabctl.floquet.cab_response import (
    FrequencyResponse,
    frequency_response,
    stepped_sine_response,
)
from cabctl.floquet.cab_stability import Stability, stability
from cabctl.floquet.continuation import (
    Branch,
    SteppedSine,
    continue_orbits,
    duffing_backbone,
    duffing_harmonic_balance,
    stepped_sine,
)
from cabctl.floquet.orbits import (
    PeriodicOrbit,
    floquet_multipliers,
    multiplier_kind,
    period_map,
    periodic_orbit,
)

__all__ = [
    "RESPONSE_ROWS",
    "Branch",
    "FrequencyResponse",
    "PeriodicOrbit",
    "Stability",
    "StabilityChart",
    "SteppedSine",
    "continue_orbits",
    "duffing_backbone",
    "duffing_harmonic_balance",
    "floquet_multipliers",
    "frequency_response",
    "multiplier_kind",
    "period_map",
    "periodic_orbit",
    "stability",
    "stability_chart",
    "stepped_sine",
    "stepped_sine_response",
]
