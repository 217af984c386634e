"""``cabctl sweep``: a design study from a sweep spec, stored run by run, and its Pareto fronts."""

from __future__ import annotations

from cabctl.cli.commands._common import DryRun, sized, start_work
from cabctl.cli.document import dumps
from cabctl.cli.errors import UsageError
from cabctl.cli.output import Output
from cabctl.core.validation import check_number
from cabctl.design.execution import check_cluster
from cabctl.design.study import STORE_NAME, check_stored, plan_study, run_study
from cabctl.design.study_spec import load_spec

__all__ = ["cmd_sweep"]


@sized
def cmd_sweep(args, out: Output) -> tuple[dict, str]:
    """``cabctl sweep``: the study's runs and Pareto fronts; writes the fronts' figures and
    ``sweep.json`` (the store itself is written by the study, as it runs)."""
    workers = check_number(
        "--workers", 2 if args.workers is None else args.workers, "-", positive=True, maximum=4096
    )
    batch = check_number("--batch", args.batch, "runs", positive=True, maximum=1e6)
    if workers != int(workers) or batch != int(batch):
        raise UsageError(f"--workers {workers:g} / --batch {batch:g}: expected whole numbers")
    max_runs = check_number("--max-runs", args.max_runs, "runs", positive=True, maximum=1e12)
    if max_runs != int(max_runs):
        raise UsageError(f"--max-runs {max_runs:g}: expected a whole number")
    if args.threads and args.cluster is not None:
        raise UsageError("sweep: --threads and --cluster exclude each other")
    # processes by default: a run's Python preparation on one thread holds up the compiled
    # calls of the others (docs/performance.md), so threads gain little
    mode = (
        "dask"
        if check_cluster(args.cluster) is not None
        else "threads"
        if args.threads
        else "processes"
    )
    # the size first: a million-run spec is refused before its points are made
    spec = load_spec(args.spec, max_runs=int(max_runs), check=False)
    plan = plan_study(spec, int(workers))
    start_work(plan, args)
    spec.check()  # every name and value checked before any run
    if args.dry_run:
        check_stored(spec, args.out)  # what the run would refuse of the folder's store
        raise DryRun(plan)
    study = run_study(
        spec,
        args.out,
        mode=mode,
        workers=int(workers),
        cluster=args.cluster,
        batch_runs=int(batch),
        progress=args.progress,
        lanes=args.lanes,
    )
    doc = study.to_dict()
    for (scenario, law), front in study.fronts.items():
        if len(front.names) >= 2:
            labels = study.labels[(scenario, law)]
            out.figure(f"pareto_{scenario}_{law}.png", front.plot_matrix(labels=labels))
    out.text("sweep.json", dumps(doc))
    lines = [
        f"sweep: {study.runs} runs, {study.new} run now, {study.reused} already in "
        f"{args.out}/{STORE_NAME} ({study.info['mode']}, {study.info['workers']} workers, "
        f"{study.info['seconds']:.1f} s)"
    ]
    for (scenario, law), front in study.fronts.items():
        lines.append(f"Pareto front, {scenario} / {law}: {len(front.indices)} designs")
        for row in front.table(labels=study.labels[(scenario, law)]):
            design = ", ".join(f"{k} = {v:g}" for k, v in row.pop("design").items())
            values = ", ".join(f"{k} = {v:.4g}" for k, v in row.items())
            lines.append(f"  {design}: {values}")
    return doc, "\n".join(lines)
