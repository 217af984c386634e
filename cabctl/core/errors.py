"""The errors of cabctl: each message names the field, the value and the unit."""

from __future__ import annotations

__all__ = ["CabDependentError", "ParameterError", "SimulationError"]


class ParameterError(ValueError):
    """An invalid parameter value; the message names the field, the value and the unit."""


class SimulationError(RuntimeError):
    """A simulation diverged; the message names the time and the state."""


class CabDependentError(TypeError):
    """A law or a metric read the cab's numbers while its part of a parametric step was
    built (:mod:`cabctl.cab.vector`): they would be the base cab's, compiled into a step
    that other designs share."""
