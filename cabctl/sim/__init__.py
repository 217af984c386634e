"""Simulation of the nonlinear cab in closed loop: the compiled engine and what runs on it.

:func:`simulate` runs one cab under one law and excitation and records its history
(:class:`SimulationResult`); :func:`sweep` runs many in parallel and keeps per-run metrics
(:class:`SweepResult`); :class:`RunSettings` says how a run is integrated. Beneath them:
the engine (:mod:`~cabctl.sim.engine`: law, damper and RK4 fused into one compiled step),
C generation (:mod:`~cabctl.sim.codegen`) and the on-disk library cache
(:mod:`~cabctl.sim.library_cache`), RK4's step limit (:mod:`~cabctl.sim.step_limit`), the
run's divergence checks (:mod:`~cabctl.sim.divergence`) and the run metrics
(:mod:`~cabctl.sim.metrics`).
"""

from cabctl.core.lazy import lazy_exports

#: Public name -> the module that defines it (loaded on first use).
_EXPORTS = {
    "RunSettings": "cabctl.sim.settings",
    "SimulationResult": "cabctl.sim.result",
    "SweepResult": "cabctl.sim.batch",
    "simulate": "cabctl.sim.simulation",
    "sweep": "cabctl.sim.batch",
}
__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
