"""Design-sweep throughput: one design study through every execution path, in one run.

The spec moves the mounts sideways (``mounts.*.position.y``) and lengthways
(``mounts.*.position.x``) and changes the bellow volume (``mounts.*.spring.volume``): 10 s
runs of the torsion sine with the cab's passive dampers. Timed in one run on this machine:
(1) :func:`cabctl.sim.batch` given the list of cabs, on 1 and 2 threads, and its compile count,
against as many runs of one cab (passive k_z varied) on its constant-folded and on the
parametric engine;
(2) :func:`cabctl.design.study.run_study` (what ``cabctl sweep`` runs) on 1 and 2 threads and
1 and 2 processes; (3) the same on a Dask ``LocalCluster`` of 1 and 2 single-threaded worker
processes, cold (each worker builds its engine) and warm (a second study on the same
workers); (4) a Dask task's round trip and its payload, the scheduler's rate for empty tasks,
and the result store's write rate; (5) from those, what a cluster of 100 two-core nodes would
give; (6) runs in vector lanes (:mod:`cabctl.sim.lanes`): 10 s closed-loop skyhook runs of
one cab under a shared sine and under a road each, and the design sweep of (1), with
``sweep(..., lanes=False)`` (one run per compiled call) and ``lanes=True`` timed in
alternating pairs in this process, runs/s of each and the ratio's median and range. Checks
that every path stores the same numbers, bit for bit, and that lanes agree with one run at
a time within their stated accuracy. Writes ``benchmark_sweep.json`` and
``benchmark_sweep.png``.

Run: ``python studies/benchmark_sweep.py [--out DIR] [--quick]``.
"""

from __future__ import annotations

import argparse
import functools
import json
import pickle
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from cabctl import CabParams
from cabctl.design.store import OUTPUT, ResultStore, point_key
from cabctl.design.study import BATCH_RUNS, STORE_NAME, evaluate_runs, run_study
from cabctl.design.study_spec import load_spec
from cabctl.excitation import RoadExcitation, Sine
from cabctl.sim.batch import sweep
from cabctl.sim.lanes import lane_width
from cabctl.sim.library_cache import compile_counts
from controllers import Passive, SkyhookOnOff

SCENARIO = "sine:amplitude=0.005,frequency=0.9,pattern=torsion"
METRICS = ("seat_weighted_rms_m_s2", "max_mount_stroke_m", "peak_roll_rad")
#: Two-core nodes of the extrapolated cluster.
NODES = 100


def spec_text(n_y: int, n_x: int, n_volume: int) -> str:
    """The study's TOML: ``n_y x n_x x n_volume`` designs of the default cab."""
    xs = ", ".join(f"{x:.3f}" for x in np.linspace(0.8, 1.1, n_x))
    return f"""[base]
t_end = 10.0
metrics = {json.dumps(list(METRICS))}

[scenarios]
torsion = "{SCENARIO}"

[laws]
passive = {{ law = "Passive" }}

[sweep]
"mounts.*.position.y" = {{ start = 0.50, stop = 0.75, num = {n_y} }}
"mounts.*.position.x" = [{xs}]
"mounts.*.spring.volume" = {{ start = 0.006, stop = 0.014, num = {n_volume} }}
"""


def stored(folder: Path) -> dict:
    """``key -> (metric values)`` of a study's store."""
    with ResultStore(folder / STORE_NAME) as store:
        return {r["key"]: tuple(r[OUTPUT + m] for m in METRICS) for r in store.rows()}


def time_study(spec, folder: Path, **how) -> tuple[float, dict]:
    """Wall time [s] of a fresh study of ``spec`` in ``folder`` and its stored values."""
    shutil.rmtree(folder, ignore_errors=True)
    start = time.perf_counter()
    run_study(spec, folder, progress=False, **how)
    return time.perf_counter() - start, stored(folder)


def _nothing(x):
    return x


def dask_overheads(client, n: int) -> dict:
    """A Dask task's round trip, one at a time [s], and the rate of ``n`` empty tasks
    submitted at once [tasks/s]."""
    trips = []
    for i in range(max(n // 10, 5)):
        start = time.perf_counter()
        client.submit(_nothing, i, pure=False).result()
        trips.append(time.perf_counter() - start)
    start = time.perf_counter()
    client.gather(client.map(_nothing, range(n), pure=False))
    return {
        "round_trip_s": float(np.median(trips)),
        "empty_tasks_per_s": n / (time.perf_counter() - start),
    }


def dask_paths(spec, folder: Path, workers: int, n_empty: int) -> dict:
    """Cold and warm studies on a LocalCluster of ``workers`` single-threaded processes."""
    from distributed import Client, LocalCluster

    start = time.perf_counter()
    cluster = LocalCluster(
        n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None
    )
    client = Client(cluster)
    startup = time.perf_counter() - start
    try:
        cold, values = time_study(
            spec, folder, mode="dask", workers=workers, cluster=cluster.scheduler_address
        )
        warm, again = time_study(
            spec, folder, mode="dask", workers=workers, cluster=cluster.scheduler_address
        )
        overheads = dask_overheads(client, n_empty)
    finally:
        client.close()
        cluster.close()
    return {
        "startup_s": startup,
        "cold_s": cold,
        "warm_s": warm,
        "values": values,
        "warm_values": again,
        **overheads,
    }


def store_rate(rows: list[dict], batches: int) -> float:
    """Rows per second :class:`ResultStore` takes in batches of ``len(rows)`` (one
    transaction each), each batch's points made distinct."""
    with tempfile.TemporaryDirectory() as tmp, ResultStore(Path(tmp) / STORE_NAME) as store:
        start = time.perf_counter()
        for b in range(batches):
            store.write([{**r, "inputs": {**r["inputs"], "batch": b}} for r in rows])
        return batches * len(rows) / (time.perf_counter() - start)


def _largest_difference(lanes, one) -> float:
    """The largest difference between two sweeps' metrics, relative to the largest value
    of the same metric (the scale :func:`cabctl.sim.batch.sweep` states its lanes'
    accuracy on)."""
    worst = 0.0
    for name, values in one.metrics.items():
        scale = np.nanmax(np.abs(values))
        if scale > 0:
            worst = max(worst, float(np.nanmax(np.abs(lanes.metrics[name] - values)) / scale))
    return worst


def lane_timings(designs, quick: bool) -> dict:
    """Runs/s of :func:`sweep` with ``lanes=False`` and ``lanes=True``, timed in alternating
    pairs (so both see the same machine): 10 s on-off skyhook runs of the default cab (the
    gain varied) under one torsion sine and under a class C road each (its own seed), and
    the design sweep ``designs`` (passive, the torsion sine). Each first call builds (or
    loads) its library, untimed."""
    n_runs = 16 if quick else 200
    pairs = 1 if quick else 5
    cab = CabParams.default()
    laws = [SkyhookOnOff(k_sky=k) for k in np.linspace(1000.0, 8000.0, n_runs)]
    sine = Sine(amplitude_m=0.005, frequency_hz=0.9, pattern="torsion")
    roads = [RoadExcitation(road_class="C", speed_m_s=20.0, seed=s) for s in range(n_runs)]
    cases = {
        "skyhook, shared sine": (lambda lanes: sweep(cab, sine, laws, lanes=lanes), n_runs),
        "skyhook, a road per run": (lambda lanes: sweep(cab, roads, laws, lanes=lanes), n_runs),
        "design sweep, passive": (
            lambda lanes: sweep(designs, SCENARIO, metrics=METRICS, lanes=lanes),
            len(designs),
        ),
    }
    out = {"lane_width": lane_width(), "pairs": pairs}
    for name, (run, n) in cases.items():
        one, lanes = run(False), run(True)  # compile or load, untimed
        rates = {False: [], True: []}
        for _ in range(pairs):
            for on in (False, True):
                start = time.perf_counter()
                run(on)
                rates[on].append(n / (time.perf_counter() - start))
        ratios = np.array(rates[True]) / np.array(rates[False])
        out[name] = {
            "runs": n,
            "lanes": lanes.info["lanes"],
            "runs_per_s_lanes_off": rates[False],
            "runs_per_s_lanes_on": rates[True],
            "ratio_median": float(np.median(ratios)),
            "ratio_range": [float(ratios.min()), float(ratios.max())],
            "same_divergence": bool(np.array_equal(lanes.diverged, one.diverged)),
            "largest_relative_difference": _largest_difference(lanes, one),
        }
    return out


def study_lane_timings(spec, folder: Path, designs, quick: bool) -> dict:
    """Designs/s of ``run_study`` on 2 processes with ``lanes=False`` and ``lanes=True``,
    alternating, and whether the study in lanes stores the numbers of one ``sweep`` in
    lanes over all its designs, bit for bit (a run computes the same in any lane and
    batch)."""
    n = len(spec.runs())
    rates = {False: [], True: []}
    values = {}
    for _ in range(1 if quick else 3):
        for on in (False, True):
            seconds, values[on] = time_study(spec, folder, mode="processes", workers=2, lanes=on)
            rates[on].append(n / seconds)
    ratios = np.array(rates[True]) / np.array(rates[False])
    whole = sweep(designs, SCENARIO, t_end=spec.t_end, metrics=METRICS, lanes=True)
    in_lanes = {
        point_key(r): tuple(float(whole.metrics[m][i]) for m in METRICS)
        for i, r in enumerate(spec.runs())
    }
    return {
        "runs": n,
        "runs_per_s_lanes_off": rates[False],
        "runs_per_s_lanes_on": rates[True],
        "ratio_median": float(np.median(ratios)),
        "ratio_range": [float(ratios.min()), float(ratios.max())],
        "study_in_lanes_equals_sweep_in_lanes": values[True] == in_lanes,
    }


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="out/benchmark", help="output folder")
    parser.add_argument("--quick", action="store_true", help="few designs")
    args = parser.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    shape = (3, 2, 2) if args.quick else (10, 4, 10)
    spec_path = out / "benchmark_sweep_spec.toml"
    spec_path.write_text(spec_text(*shape))
    spec = load_spec(spec_path)
    runs = spec.runs()
    n = len(runs)
    work = Path(tempfile.mkdtemp(prefix="cabctl-sweep-bench-"))
    try:
        # (1) the library call: one compile on a cold in-process engine cache
        designs = [spec.cab(r) for r in runs]
        before = compile_counts()
        first = sweep(designs, SCENARIO, t_end=spec.t_end, metrics=METRICS, lanes=False)
        compiles = compile_counts()["compiles"] - before["compiles"]
        direct = {}
        for threads in (1, 2):
            times = []
            for _ in range(1 if args.quick else 2):
                start = time.perf_counter()
                sweep(
                    designs,
                    SCENARIO,
                    t_end=spec.t_end,
                    metrics=METRICS,
                    threads=threads,
                    lanes=False,
                )
                times.append(time.perf_counter() - start)
            direct[threads] = min(times)
        # the baseline in the same run: as many runs of one cab (passive k_z varied), on
        # its constant-folded engine and on the parametric one, 2 threads
        laws = [Passive(k_z=k) for k in np.linspace(500.0, 8000.0, n)]
        one_cab = {}
        for name, parametric in (("constant", False), ("parametric", True)):
            times = []
            for _ in range(1 + (1 if args.quick else 2)):  # the first loads the library
                start = time.perf_counter()
                sweep(
                    spec.base,
                    SCENARIO,
                    laws,
                    t_end=spec.t_end,
                    metrics=METRICS,
                    parametric=parametric,
                    lanes=False,
                )
                times.append(time.perf_counter() - start)
            one_cab[name] = n / min(times[1:])
        # (2) the study, as cabctl sweep runs it
        paths, values = {}, {}
        for mode in ("threads", "processes"):
            for workers in (1, 2):
                name = f"{mode}, {workers}"
                seconds, values[name] = time_study(spec, work / name, mode=mode, workers=workers)
                paths[name] = seconds
        # (3, 4) Dask
        dask = {}
        for workers in (1, 2):
            d = dask_paths(spec, work / f"dask {workers}", workers, 50 if args.quick else 400)
            values[f"dask, {workers}"] = d.pop("values")
            values[f"dask, {workers}, warm"] = d.pop("warm_values")
            paths[f"dask, {workers}"] = d["cold_s"]
            paths[f"dask, {workers}, warm"] = d["warm_s"]
            dask[workers] = d
        batch = runs[:BATCH_RUNS]
        rows = evaluate_runs(spec, batch)
        task_bytes = len(pickle.dumps((functools.partial(evaluate_runs, spec), batch)))
        result_bytes = len(pickle.dumps(rows))
        writes = store_rate(rows, 5 if args.quick else 50)
        lanes = lane_timings(designs, args.quick)
        lanes["design study, 2 processes"] = study_lane_timings(
            spec, work / "lanes", designs, args.quick
        )
    finally:
        shutil.rmtree(work, ignore_errors=True)

    reference = values["threads, 1"]
    identical = {name: v == reference for name, v in values.items()}
    # the library call's numbers are the store's, run by run
    library = {
        point_key(r): tuple(float(first.metrics[m][i]) for m in METRICS) for i, r in enumerate(runs)
    }
    rate = {name: n / s for name, s in paths.items()}
    per_worker = rate["processes, 2"] / 2
    batch_s = BATCH_RUNS / per_worker
    efficiency = rate["dask, 2, warm"] / rate["processes, 2"]
    scheduler = dask[2]["empty_tasks_per_s"]
    workers_total = 2 * NODES
    demand_tasks = workers_total / batch_s  # tasks/s the scheduler must hand out
    predicted = min(
        workers_total * per_worker * min(efficiency, 1.0), scheduler * BATCH_RUNS, writes
    )
    result = {
        "runs": n,
        "designs": len(set(designs)),
        "t_end_s": spec.t_end,
        "compiles_first_sweep": compiles,
        "sweep_designs_per_s": {f"{t} threads": n / s for t, s in direct.items()},
        "one_cab_runs_per_s": one_cab,
        "designs_over_one_cab_parametric": (n / direct[2]) / one_cab["parametric"],
        "study_runs_per_s": rate,
        "identical_results": identical,
        "dask": {
            str(w): {k: v for k, v in d.items() if k not in ("cold_s", "warm_s")}
            for w, d in dask.items()
        },
        "dask_warm_over_processes": {
            str(w): rate[f"dask, {w}, warm"] / rate[f"processes, {w}"] for w in (1, 2)
        },
        "dask_cold_over_processes": {
            str(w): rate[f"dask, {w}"] / rate[f"processes, {w}"] for w in (1, 2)
        },
        "two_over_one_worker": {
            mode: rate[f"{mode}, 2"] / rate[f"{mode}, 1"] for mode in ("threads", "processes")
        }
        | {"dask, warm": rate["dask, 2, warm"] / rate["dask, 1, warm"]},
        "batch_runs": BATCH_RUNS,
        "batch_s": batch_s,
        "task_payload_bytes": task_bytes,
        "result_payload_bytes": result_bytes,
        "store_rows_per_s": writes,
        "cluster_of_100_nodes": {
            "workers": workers_total,
            "per_worker_runs_per_s": per_worker,
            "dask_efficiency": efficiency,
            "scheduler_tasks_per_s_needed": demand_tasks,
            "scheduler_empty_tasks_per_s": scheduler,
            "store_rows_per_s_needed": workers_total * per_worker,
            "predicted_runs_per_s": predicted,
        },
        "sweep_equals_study": library == reference,
        "lanes": lanes,
    }
    (out / "benchmark_sweep.json").write_text(json.dumps(result, indent=2))

    print(
        f"design sweep: {n} runs of {spec.t_end:g} s, {len(set(designs))} designs, "
        f"{compiles} compile(s)"
    )
    for t, s in direct.items():
        print(f"  cabctl.sim.batch, {t} thread(s)        : {n / s:7.1f} designs/s")
    for name, r in one_cab.items():
        print(f"  one cab, {n} k_z, {name:<10} : {r:7.1f} runs/s (2 threads)")
    for name, r in rate.items():
        print(f"  study, {name:<20}: {r:7.1f} runs/s  (same numbers: {identical[name]})")
    print(
        f"  vector lanes ({lanes['lane_width']} per call), lanes off -> on, "
        f"{lanes['pairs']} pair(s):"
    )
    for name, case in lanes.items():
        if not isinstance(case, dict):
            continue
        off, on = (float(np.median(case[f"runs_per_s_lanes_{k}"])) for k in ("off", "on"))
        low, high = case["ratio_range"]
        check = (
            f"largest difference {case['largest_relative_difference']:.1e}"
            if "largest_relative_difference" in case
            else f"same as one sweep in lanes: {case['study_in_lanes_equals_sweep_in_lanes']}"
        )
        print(
            f"    {name:<26}: {off:7.1f} -> {on:7.1f} runs/s, x{case['ratio_median']:.2f} "
            f"({low:.2f}-{high:.2f}); {check}"
        )
    c = result["cluster_of_100_nodes"]
    print(
        f"  Dask: round trip {dask[2]['round_trip_s'] * 1e3:.1f} ms, "
        f"{scheduler:.0f} empty tasks/s; batch of {BATCH_RUNS}: {batch_s:.2f} s, "
        f"{task_bytes / 1e3:.0f} kB out, {result_bytes / 1e3:.0f} kB back; "
        f"store {writes:.0f} rows/s"
    )
    print(
        f"  100 nodes x 2 workers: {c['predicted_runs_per_s']:.0f} runs/s predicted "
        f"(scheduler needs {demand_tasks:.0f} tasks/s of its {scheduler:.0f})"
    )

    fig = Figure(figsize=(11, 4.5), layout="constrained")
    ax, bx = fig.subplots(1, 2, width_ratios=(3, 2))
    labels = [f"one cab\n{k[:5]}." for k in one_cab]
    labels += [f"sweep()\n{t} thr." for t in direct] + [
        k.replace("processes", "proc.").replace(", ", "\n") for k in rate
    ]
    values_ = list(one_cab.values()) + [n / s for s in direct.values()] + list(rate.values())
    colors = (
        ["0.6"] * len(one_cab)
        + ["tab:green"] * len(direct)
        + [
            "tab:blue"
            if k.startswith("threads")
            else "tab:orange"
            if k.startswith("proc")
            else "tab:purple"
            for k in rate
        ]
    )
    bars = ax.bar(labels, values_, color=colors)
    ax.bar_label(bars, labels=[f"{v:.0f}" for v in values_], fontsize=8)
    ax.set_ylabel("10 s designs per second [1/s]")
    ax.set_title(f"{n} designs (grey: {n} runs of one cab), this 2-core machine")
    ax.tick_params(axis="x", labelsize=8)
    nodes = np.unique(np.geomspace(1, NODES, 30).round())
    compute = 2 * nodes * per_worker * min(efficiency, 1.0)
    bx.loglog(nodes, compute, label="workers x measured rate x Dask efficiency")
    bx.axhline(
        scheduler * BATCH_RUNS,
        color="tab:red",
        ls="--",
        label=f"scheduler: {scheduler:.0f} tasks/s x {BATCH_RUNS} runs",
    )
    bx.axhline(writes, color="0.4", ls=":", label="result store's write rate")
    bx.set_xlabel("two-core nodes [-]")
    bx.set_ylabel("designs per second [1/s]")
    bx.set_title("Extrapolated to a cluster")
    bx.legend(fontsize=8)
    fig.savefig(out / "benchmark_sweep.png", dpi=110)
    return result


if __name__ == "__main__":
    main()
