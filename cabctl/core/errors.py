"""The errors of cabctl: each message names the field, the value and the unit."""

from __future__ import annotations

__all__ = [
    "CabDependentError",
    "ImplausibleValueWarning",
    "NoVerdictError",
    "ParameterError",
    "SimulationError",
]


class ParameterError(ValueError):
    """An invalid parameter value; the message names the field, the value and the unit."""


class SimulationError(RuntimeError):
    """A simulation diverged; the message names the time and the state."""


class NoVerdictError(SimulationError):
    """No Floquet verdict: no periodic orbit was found. ``reason`` (a
    :class:`cabctl.floquet.verdict.NoVerdict`, or None) says why, with its evidence: no
    periodic orbit (the response is not periodic, or diverged) or the search failed (its
    final residual)."""

    def __init__(self, message: str, reason=None):
        super().__init__(message)
        self.reason = reason

    def __reduce__(self):  # pickled with its reason (worker processes)
        return (type(self), (str(self), self.reason))


class CabDependentError(TypeError):
    """A law or a metric read the cab's numbers while its part of a parametric step was
    built (:mod:`cabctl.cab.vector`): they would be the base cab's, compiled into a step
    that other designs share."""


class ImplausibleValueWarning(UserWarning):
    """A value that is valid but far outside what a truck cab meets: a unit mistake, most
    likely (a road at 60 m/s, a 35 m amplitude, a damping of 4.8 N s/m)."""
