"""The bottom layer: what every other layer uses and that knows nothing of a cab's physics.

Modules: :mod:`~cabctl.core.errors` (the error types), :mod:`~cabctl.core.validation` (the
input checks, one home), :mod:`~cabctl.core.signals` (one home for signal names: mounts,
axes, states, inputs, sensors, outputs, frame patterns), :mod:`~cabctl.core.kinematics`
(skew matrices, rotations, point Jacobians, the rigid-body mass matrix),
:mod:`~cabctl.core.layout` (named vectors), :mod:`~cabctl.core.files` (reading the files
a user gives), :mod:`~cabctl.core.resources` (memory and step budgets),
:mod:`~cabctl.core.text` (text tables), :mod:`~cabctl.core.rational` (rational functions
of s without overflow), :mod:`~cabctl.core.plotting` (shared figure
helpers; matplotlib loads with the first figure) and :mod:`~cabctl.core.progress` (the
progress line on a terminal, the ``progress=`` argument, the compile notice).
"""

from cabctl.core.errors import CabDependentError, ParameterError, SimulationError

__all__ = ["CabDependentError", "ParameterError", "SimulationError"]
