"""Design work on top of simulation and stability: scenarios, law comparisons, tuning,
design studies.

:mod:`~cabctl.design.scenarios` (the named test scenarios), :mod:`~cabctl.design.suppress`
(:func:`compare_laws`, behind ``cabctl suppress``), :mod:`~cabctl.design.tune` (a law's
numbers for the least seat a_w within a stroke limit, stable), design studies from a spec
(:mod:`~cabctl.design.study_spec`, :mod:`~cabctl.design.study`: :func:`run_study`, run on
threads, processes or a Dask cluster by :mod:`~cabctl.design.execution`, stored by
:mod:`~cabctl.design.store`), the per-design Floquet metric
(:mod:`~cabctl.design.design_metrics`) and Pareto fronts (:mod:`~cabctl.design.pareto`).
"""

from cabctl.design.pareto import ParetoFront, pareto_front
from cabctl.design.scenarios import SCENARIOS, Scenario, scenario
from cabctl.design.store import ResultStore
from cabctl.design.study import StudyResult, run_study
from cabctl.design.study_spec import StudySpec, load_spec
from cabctl.design.suppress import Comparison, compare_laws
from cabctl.design.tune import TuneResult, tune

__all__ = [
    "SCENARIOS",
    "Comparison",
    "ParetoFront",
    "ResultStore",
    "Scenario",
    "StudyResult",
    "StudySpec",
    "TuneResult",
    "compare_laws",
    "load_spec",
    "pareto_front",
    "run_study",
    "scenario",
    "tune",
]
