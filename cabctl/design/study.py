"""A design study from a sweep spec: every run of :class:`cabctl.design.study_spec.StudySpec` on
threads, processes or a Dask cluster (:mod:`cabctl.design.execution`), each finished batch stored
(:mod:`cabctl.design.store`), points already stored skipped, and the Pareto front of the designs
(:mod:`cabctl.design.pareto`) per scenario and law.

Runs are batched within one law of the spec (a batch shares its law's structure, so the
batch is one call of :func:`cabctl.sim.batch.sweep`, its designs on one parametric engine). The
spec's design metrics (:mod:`cabctl.design.design_metrics`) are computed once per distinct design
in each process and stored in every run row of that design.
"""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cabctl.core.errors import CabDependentError, ParameterError, SimulationError
from cabctl.core.progress import progress_for
from cabctl.core.validation import check_flag
from cabctl.core.work import WorkPlan
from cabctl.design.design_metrics import design_values, load_period_map
from cabctl.design.execution import batches, run_batches
from cabctl.design.pareto import pareto_front
from cabctl.design.store import OUTPUT, ResultStore, point_key
from cabctl.design.study_spec import StudySpec
from cabctl.floquet.cab_stability import ORBIT_SECONDS
from cabctl.sim.batch import RUN_SECONDS_PER_SIMULATED_S, sweep
from cabctl.sim.engine import get_engine
from controllers.estimators import on_sensors

__all__ = [
    "BATCH_RUNS",
    "STORE_NAME",
    "StudyResult",
    "check_stored",
    "evaluate_runs",
    "law_structures",
    "plan_study",
    "run_study",
]

#: The store's file in a study's folder.
STORE_NAME = "results.sqlite"

#: Runs per batch by default: a 10 s run takes tens of milliseconds, a Dask task round trip
#: about one, so 32 runs keep scheduling below a few per cent.
BATCH_RUNS = 32


#: Bytes a stored run takes, per column (its inputs and metrics), and for the row itself
#: (a 400-run study of 6 columns: 174 bytes a run).
_STORE_BYTES_PER_COLUMN, _STORE_BYTES_PER_ROW = 22.0, 40.0


def check_stored(spec: StudySpec, folder) -> None:
    """What :func:`run_study` refuses of ``spec`` in ``folder`` before any run, checked
    without running or writing anything (a dry run's check): a law, scenario or base whose
    name stands for something else in the store's runs, or a metric they lack
    (:meth:`~cabctl.design.store.ResultStore.check_definitions`). Nothing to check where the
    folder holds no store yet."""
    path = Path(folder) / STORE_NAME
    if path.is_file():
        with ResultStore(path, read_only=True) as store:
            _runs_to_do(store, spec, spec.runs(), spec.definitions())


def _runs_to_do(store: ResultStore, spec: StudySpec, runs: list[dict], definitions) -> list:
    """The runs of ``runs`` not yet in ``store``, once it is checked that the stored ones
    it would reuse are of ``definitions`` (the spec's) and have the spec's metrics
    (:meth:`~cabctl.design.store.ResultStore.check_definitions`)."""
    done = store.finished()
    keys = [point_key(r) for r in runs]
    reused = [k for k in keys if k in done]
    store.check_definitions(definitions, spec.metrics, reused)
    return [r for r, k in zip(runs, keys, strict=True) if k not in done]


def plan_study(spec: StudySpec, workers: int = 2) -> WorkPlan:
    """What :func:`run_study` of ``spec`` will take on ``workers``: its runs, the compiled
    libraries it builds or loads, the time estimated from the rates measured
    (:data:`cabctl.sim.batch.RUN_SECONDS_PER_SIMULATED_S` a run,
    :data:`cabctl.floquet.cab_stability.ORBIT_SECONDS` a design's Floquet metric) and the
    size of the store. Runs already stored are counted as well (they are skipped)."""
    workers = max(1, int(workers))
    runs = len(spec.points) * len(spec.scenarios) * len(spec.laws)
    rate = RUN_SECONDS_PER_SIMULATED_S["parametric" if _parametric(spec) else "shared"]
    seconds = runs * spec.t_end * rate if spec.run_metrics else 0.0
    libraries = law_structures(spec) if spec.run_metrics else 0
    if spec.design_metrics:
        seconds += spec.design_count() * ORBIT_SECONDS
        libraries += 1
    columns = len(spec.points[0]) + 2 + len(spec.metrics) if spec.points else 2
    return WorkPlan(
        what="sweep",
        count=runs,
        unit="runs",
        seconds=seconds / workers,
        workers=workers,
        libraries=libraries,
        store_bytes=runs * (_STORE_BYTES_PER_ROW + _STORE_BYTES_PER_COLUMN * columns),
        basis="rates measured on a two-core machine (cabctl.design.study)",
    )


def law_structures(spec: StudySpec) -> int:
    """The compiled libraries the runs of ``spec`` need: one per law structure among them
    (:meth:`~controllers.base.ControlLaw.structure_key` of the law as the run reads: on
    the spec's sensors, its estimator made for the run's excitation, so a Kalman filter
    designed for each road's speed is one library per speed). The cab's swept values and
    the sensors' seed are parameters of a library, not structure: each scenario and law
    is built once on the base cab per distinct value of what else is swept (the law's and
    the excitation's values)."""
    points = spec.points or [{}]
    names = [k for k in points[0] if k.startswith(("law.", "excitation."))]
    swept = (tuple(point[k] for k in names) for point in points)
    values = {repr(v): v for v in swept}.values() if names else [()]  # distinct, by text
    estimator = spec.estimator_object()
    structures = set()
    for value in values:
        for scenario in spec.scenarios:
            for name in spec.laws:
                run = {"scenario": scenario, "law": name, **dict(zip(names, value, strict=True))}
                _, excitation, law = spec.realise(run, spec.base)
                read = on_sensors(law, spec.sensors_of(run), estimator, None, excitation)
                structures.add(read.structure_key())
    return len(structures)


def evaluate_runs(spec: StudySpec, runs: list[dict], lanes: bool = False) -> list[dict]:
    """One batch: the runs (of one law) in one :func:`cabctl.sim.batch.sweep`; a row per run
    with its inputs, metrics and status (``"diverged"`` with the reason, or ``"failed"``
    for all the batch's runs with the error if the batch could not run). ``lanes``: the
    sweep's, True or False (never its automatic choice, which depends on the batch's
    size: a run's numbers must not depend on the batch it falls in).

    The spec's design metrics (:mod:`cabctl.design.design_metrics`) are computed once per distinct
    design of the batch (and kept for the process's later batches) and written into each
    of its runs' rows. A design whose periodic orbit is not found gets NaN there, the
    reason in its rows' ``reason``; its runs keep their own status.
    """

    start = time.perf_counter()
    run_metrics, design_metrics = spec.run_metrics, spec.design_metrics
    try:
        designs = _realised(spec, runs)
        result = None
        if run_metrics:
            result = sweep(
                [d[0] for d in designs],
                [d[1] for d in designs],
                [d[2] for d in designs],
                t_end=spec.t_end,
                threads=1,
                metrics=run_metrics,
                parametric=_parametric(spec),
                sensors=[spec.sensors_of(run) for run in runs],
                estimator=spec.estimator_object(),
                lanes=check_flag("lanes", lanes),
            )
    except (ParameterError, SimulationError) as e:
        seconds = (time.perf_counter() - start) / len(runs)
        return [
            {"inputs": run, "metrics": {}, "status": "failed", "reason": str(e), "seconds": seconds}
            for run in runs
        ]
    per_design = {}
    if design_metrics:
        for params in dict.fromkeys(d[0] for d in designs):
            per_design[params] = design_values(params, spec.stability, design_metrics)
    seconds = (time.perf_counter() - start) / len(runs)
    rows = []
    for i, run in enumerate(runs):
        diverged = result is not None and bool(result.diverged[i])
        metrics = {m: float(result.metrics[m][i]) for m in run_metrics}
        reasons = []
        if diverged:
            reasons.append(
                "diverged: a state went non-finite or past a limit of cabctl.cab.state_limits"
            )
        if design_metrics:
            values, why = per_design[designs[i][0]]
            metrics.update(values)
            if why is not None:
                reasons.append(why)
        rows.append(
            {
                "inputs": run,
                "metrics": {m: metrics[m] for m in spec.metrics},
                "status": "diverged" if diverged else "ok",
                "reason": "; ".join(reasons) or None,
                "seconds": seconds,
            }
        )
    return rows


def _parametric(spec: StudySpec) -> bool:
    """Whether the spec's runs take the parametric engine: where it sweeps the cab, so
    that every batch (even one of a single design) shares its one library."""
    return any(spec.cab_values(point) for point in spec.points)


def _prepare(spec: StudySpec, laws) -> None:
    """Build (or load) the engine of each of ``laws`` in this process before its workers
    start: forked workers inherit it instead of each building its own (about a second
    each: the step's graph and the seat weighting's design), and the design metrics'
    library likewise."""
    import warnings

    try:
        for name in laws if spec.run_metrics else ():
            engine = get_engine(spec.base, spec.laws[name], parametric=_parametric(spec))
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    engine.metrics_chunk(spec.run_metrics)
            except CabDependentError:
                continue  # this law runs an engine per design (cabctl.sim.batch), built per batch
        if spec.design_metrics and laws:
            load_period_map(spec.base, spec.stability)
    except (ParameterError, SimulationError):
        return  # the batches meet it again, and report it in their rows


def _realised(spec: StudySpec, runs: list[dict]) -> list[tuple]:
    """``spec.realise`` of each run, the cab of a design built once for all its runs, the
    excitation of a spec parsed once for all its runs."""
    cabs: dict = {}
    parsed: dict = {}
    out = []
    for run in runs:
        key = spec.design_key(run)
        if key not in cabs:
            cabs[key] = spec.cab(run)
        out.append(spec.realise(run, cabs[key], parsed))
    return out


@dataclass(frozen=True, eq=False)
class StudyResult:
    """What a design study wrote and found.

    Attributes
    ----------
    store : Path
        The results file (:class:`cabctl.design.store.ResultStore`).
    runs, new, reused : int
        Runs in the spec, run now, found already stored.
    info : dict
        How they ran (mode, workers, batches, seconds).
    fronts : dict
        ``(scenario, law) -> ParetoFront`` over the spec's metrics (all minimised).
    labels : dict
        ``(scenario, law) ->`` the swept values of each design of that front's values.
    """

    store: Path
    runs: int
    new: int
    reused: int
    info: dict
    fronts: dict
    labels: dict

    def to_pandas(self):
        """Every stored run as a ``pandas.DataFrame`` (needs the ``pandas`` extra)."""
        with ResultStore(self.store) as store:
            return store.to_pandas()

    def to_dict(self) -> dict:
        return {
            "store": str(self.store),
            "runs": self.runs,
            "new": self.new,
            "reused": self.reused,
            "info": self.info,
            "pareto": {
                f"{s} / {law}": {
                    "objectives": list(f.names),
                    "front": f.table(labels=self.labels[(s, law)]),
                }
                for (s, law), f in self.fronts.items()
            },
        }


def run_study(
    spec: StudySpec,
    folder,
    *,
    mode: str = "threads",
    workers: int = 2,
    cluster: str | None = None,
    batch_runs: int = BATCH_RUNS,
    progress=False,
    lanes: bool = False,
) -> StudyResult:
    """Run every run of ``spec`` not yet stored in ``folder`` (:data:`STORE_NAME`), store
    each batch as it finishes, and find the Pareto fronts (module docstring).

    ``progress``: ``True`` for a progress line on stderr (on a terminal), or a callable
    ``progress(done, total)`` called with the runs done after each batch
    (:func:`cabctl.core.progress.progress_for`); default nothing. ``lanes``: True runs
    every batch in vector lanes (:func:`cabctl.sim.batch.sweep` ``lanes=True``; the first
    batch to need a lane library builds it, 12-26 s on an AVX2 machine, 6-8 s on an AVX-512
    one, the others wait for it);
    False (default) one run at a time, the metrics equal to each run's recorded one to
    round-off. Either way every execution path stores the same numbers, bit for bit."""
    lanes = check_flag("lanes", lanes)
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / STORE_NAME
    runs = spec.runs()
    with ResultStore(path) as store:
        definitions = spec.definitions()
        todo = _runs_to_do(store, spec, runs, definitions)
        work = []
        for law in spec.laws:
            work += batches([r for r in todo if r["law"] == law], batch_runs)
        if mode != "dask":
            _prepare(spec, {r["law"] for r in todo})
        with progress_for(progress, len(todo), unit="runs", label="sweep") as bar:
            info = run_batches(
                work,
                functools.partial(evaluate_runs, spec, lanes=lanes),
                functools.partial(store.write, definitions=definitions),
                mode=mode,
                workers=workers,
                cluster=cluster,
                progress=bar,
            )
            bar.finish()
        rows = store.rows()
    return StudyResult(
        store=path,
        runs=len(runs),
        new=len(todo),
        reused=len(runs) - len(todo),
        info=info,
        **_fronts(spec, rows),
    )


def _fronts(spec: StudySpec, rows: list[dict]) -> dict:
    """``{"fronts": ..., "labels": ...}`` of the spec's runs among the stored ``rows``."""
    keys = {point_key(r) for r in spec.runs()}
    swept = [name for name in (spec.points[0] if spec.points else {})]
    fronts, labels = {}, {}
    for s in spec.scenarios:
        for law in spec.laws:
            mine = [
                r for r in rows if r["in:scenario"] == s and r["in:law"] == law and r["key"] in keys
            ]
            if not mine:
                continue
            values = np.array(
                [[_number(r.get(OUTPUT + m)) for m in spec.metrics] for r in mine], dtype=float
            )
            fronts[(s, law)] = pareto_front(values, spec.metrics, ["min"] * len(spec.metrics))
            labels[(s, law)] = [{n: r.get("in:" + n) for n in swept} for r in mine]
    return {"fronts": fronts, "labels": labels}


def _number(value) -> float:
    return np.nan if value is None else float(value)
