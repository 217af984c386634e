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

from cabctl.core.lazy import lazy_exports

#: Public name -> the module that defines it (loaded on first use).
_EXPORTS = {
    "SCENARIOS": "cabctl.design.scenarios",
    "Comparison": "cabctl.design.suppress",
    "ParetoFront": "cabctl.design.pareto",
    "ResultStore": "cabctl.design.store",
    "Scenario": "cabctl.design.scenarios",
    "StudyResult": "cabctl.design.study",
    "StudySpec": "cabctl.design.study_spec",
    "TuneResult": "cabctl.design.tune",
    "compare_laws": "cabctl.design.suppress",
    "load_spec": "cabctl.design.study_spec",
    "pareto_front": "cabctl.design.pareto",
    "run_study": "cabctl.design.study",
    "scenario": "cabctl.design.scenarios",
    "tune": "cabctl.design.tune",
}
__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
