"""Periodic orbits, Floquet multipliers and the stability of the periodically excited cab.

Generic tools for any CasADi system ``(x, t[, p]) -> dx/dt`` (:mod:`cabctl.floquet.orbits`):
:func:`periodic_orbit`, :func:`floquet_multipliers`, :func:`period_map`; for a system forced
at ``w``, ``(x, t, w) -> dx/dt`` (:mod:`cabctl.floquet.continuation`): :func:`continue_orbits`
(branches through folds), :func:`stepped_sine` (the test-bench sweep),
:func:`duffing_harmonic_balance` and :func:`duffing_backbone` (closed-form overlays).
For the cab under a steady sine: :func:`stability` (:mod:`cabctl.floquet.cab_stability`;
where it finds no orbit, a :class:`NoVerdictError` whose :class:`NoVerdict` says why,
:mod:`cabctl.floquet.verdict`), :func:`stability_by_continuation`,
:func:`stability_chart` (:mod:`cabctl.floquet.cab_chart`), :func:`frequency_response` (with
the branches crossing it at its branch points; :func:`frequency_responses` at several
amplitudes, on worker processes, a :class:`FrequencyResponses`) and
:func:`stepped_sine_response` (the rig's sweep, simulated;
:mod:`cabctl.floquet.cab_response`), all on the cab's compiled period map
(:mod:`cabctl.floquet.cab_period_map`, which also names the :data:`RESPONSE_ROWS`). In
closed loop under a control law (``law=``): :func:`stability` and :func:`stability_chart`
(:mod:`cabctl.floquet.closed_loop`) and :func:`frequency_response`, a stepped sine whose
points say how each was found (:class:`ClosedLoopPoints`,
:mod:`cabctl.floquet.closed_loop_response`).
"""

from cabctl.core.lazy import lazy_exports

#: Public name -> the module that defines it (loaded on first use).
_EXPORTS = {
    "RESPONSE_ROWS": "cabctl.floquet.cab_period_map",
    "Branch": "cabctl.floquet.continuation",
    "BranchFailure": "cabctl.floquet.continuation",
    "ClosedLoopPoints": "cabctl.floquet.closed_loop_response",
    "NoVerdict": "cabctl.floquet.verdict",
    "NoVerdictError": "cabctl.core.errors",
    "FrequencyResponse": "cabctl.floquet.cab_response",
    "FrequencyResponses": "cabctl.floquet.cab_response",
    "PeriodicOrbit": "cabctl.floquet.orbits",
    "Stability": "cabctl.floquet.cab_stability",
    "StabilityChart": "cabctl.floquet.cab_chart",
    "SteppedSine": "cabctl.floquet.continuation",
    "continue_orbits": "cabctl.floquet.continuation",
    "duffing_backbone": "cabctl.floquet.continuation",
    "duffing_harmonic_balance": "cabctl.floquet.continuation",
    "floquet_multipliers": "cabctl.floquet.orbits",
    "frequency_response": "cabctl.floquet.cab_response",
    "frequency_responses": "cabctl.floquet.cab_response",
    "multiplier_kind": "cabctl.floquet.orbits",
    "period_map": "cabctl.floquet.orbits",
    "periodic_orbit": "cabctl.floquet.orbits",
    "stability": "cabctl.floquet.cab_stability",
    "stability_by_continuation": "cabctl.floquet.cab_stability",
    "stability_chart": "cabctl.floquet.cab_chart",
    "stepped_sine": "cabctl.floquet.continuation",
    "stepped_sine_response": "cabctl.floquet.cab_response",
}
__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
