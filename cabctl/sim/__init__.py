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

from cabctl.sim.batch import SweepResult, sweep
from cabctl.sim.result import SimulationResult
from cabctl.sim.settings import RunSettings
from cabctl.sim.simulation import simulate

__all__ = ["RunSettings", "SimulationResult", "SweepResult", "simulate", "sweep"]
