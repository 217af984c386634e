"""Model-based damper laws on real sensors: LQG and its kin against tuned on-off skyhook.

The measurement: with the default production sensors (:meth:`cabctl.SensorSet.default`:
an accelerometer over each mount, a three-axis rate gyro, a stroke sensor per mount, each
noisy, biased, band-limited, quantised and 2 ms late), how much lower is the driver seat's
ISO 2631-1 comfort value a_v (``seat_weighted_rms_m_s2``) of the laws designed from the
model than on-off skyhook's, skyhook *tuned* on the same sensors, at a largest mount stroke
(``max_mount_stroke_m``) no larger?

1. **Tuning, on one road and one set of seeds.** :func:`cabctl.design.tune.tune_preset`
   ``"skyhook"`` tunes ``k_sky`` of :class:`controllers.SkyhookOnOff` on its production
   estimator (:class:`controllers.estimators.BandLimitedEstimator`), then
   :func:`cabctl.design.tune.tune` tunes the LQG law's weights (``stroke_scale``,
   ``force_scale`` of :class:`controllers.ClippedLQ` on
   :class:`controllers.estimators.KalmanEstimator`) within a stroke limit equal to tuned
   skyhook's largest stroke on the tuning road: both on ISO 8608 class C at 60 km/h, road
   seeds :data:`TUNE_ROAD_SEEDS`, sensor seed :data:`TUNE_SENSOR_SEED`, stable on the
   parametric-roll scenario.
2. **Evaluation, on seeds no tuning saw.** Roads B, C, D at 40, 60 and 90 km/h, each on
   the road seeds :data:`EVAL_ROAD_SEEDS` paired with the sensor seeds
   :data:`EVAL_SENSOR_SEEDS`: the cab's own dampers (``Passive()``), tuned skyhook on its
   estimator and on the Kalman estimate, the tuned LQG (and at its default weights, and
   on the ideal state), :class:`controllers.PreviewLQ` on the LQG's weights at the road's
   speed, :class:`controllers.ModelPredictive` at its defaults (both on the Kalman
   estimate) and :class:`controllers.H2Law` (strokes and accelerations, on its default
   estimator). a_v is the mean over the seeds, the stroke the largest. The filters are
   the defaults (designed for class C at 60 km/h) on every road: one production filter.
   Each law is also run on the parametric-roll scenario on each evaluation sensor seed
   (its peak roll against the 2 mrad of the tuning's criterion).
3. **The triggered supervisor** :class:`controllers.LyapunovTriggered` over the tuned LQG,
   on the same sensors (it reads the Kalman estimate of the state): the share of the time
   after its start-up hold during which its latch (``raised``) is set on the road runs;
   and on the ideal state, for comparison.
4. **Cost**: the wall-clock time of 10 s of :func:`cabctl.simulate` of the LQG on sensors
   against plain ``SkyhookOnOff()`` on the ideal state, alternated in one process, the
   compile excluded; the first run of each (the compile, or the load from the on-disk
   cache, which the summary says) and, in the full run, the first run of each in a fresh
   process on an empty library cache (the code generation and the C compile).

Writes ``model_based_design.json`` (every number), ``model_based_design_roads.png`` (a_v
and stroke of each law against tuned skyhook per road), ``model_based_design_tune.png``
(the LQG search), ``model_based_design_triggered.png`` (the supervisor's share per road).

Run: ``python studies/model_based_design.py [--out DIR] [--quick] [--truck NAME]`` (quick:
the tuning on a coarse grid without the stability check, one road, one seed pair, 5 s;
passive, skyhook and the LQG only; ``--truck``: every road, the tuning's too, through that
truck (:class:`cabctl.cab.truck.TruckParams`: ``6x4``, ``4x2`` or a file), skyhook's
stroke limit the cab's own dampers' largest stroke on the tuning road (through the 6x4 no
damping keeps this cab off its end stops), the cost not measured).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from cabctl import CabParams, RoadExcitation, SensorSet, simulate
from cabctl.core.plotting import new_figure
from cabctl.design.scenarios import scenario
from cabctl.design.tune import tune, tune_preset
from cabctl.sim.batch import sweep
from cabctl.sim.library_cache import compile_counts
from controllers import (
    ClippedLQ,
    H2Law,
    LyapunovTriggered,
    ModelPredictive,
    Passive,
    PreviewLQ,
    SkyhookOnOff,
)
from controllers.estimators import KalmanEstimator

#: The tuning road: ISO 8608 class, speed [km/h], road seeds, sensor seed, horizon [s].
TUNE_CLASS, TUNE_SPEED_KMH = "C", 60.0
TUNE_ROAD_SEEDS = (1, 2)
TUNE_SENSOR_SEED = 1
TUNE_T_END = 20.0
#: The evaluation: classes, speeds [km/h], paired road and sensor seeds, horizon [s].
EVAL_CLASSES = ("B", "C", "D")
EVAL_SPEEDS_KMH = (40.0, 60.0, 90.0)
EVAL_ROAD_SEEDS = (101, 202, 303)
EVAL_SENSOR_SEEDS = (11, 22, 33)
EVAL_T_END = 30.0
#: The LQG weights' bounds: stroke_scale [m], force_scale [N].
LQG_BOUNDS = {"stroke_scale": (0.005, 0.04), "force_scale": (100.0, 3000.0)}
LQG_UNITS = {"stroke_scale": "m", "force_scale": "N"}
#: The design targets: a_v at least this much below tuned skyhook's [-] (stroke no
#: larger); the supervisor's raised share at most this [-]; the cost ratio at most this.
TARGET_IMPROVEMENT = 0.10
TARGET_RAISED_SHARE = 0.05
TARGET_COST_RATIO = 3.0
#: The cost runs: horizon [s], repeats of each law.
COST_T_END = 10.0
METRICS = ["seat_weighted_rms_m_s2", "max_mount_stroke_m"]
#: The full run also judges each law on the parametric-roll scenario as tune does: its peak
#: roll within twice the initial 1 mrad [rad].
ROLL_LIMIT = 2e-3


def case_name(road_class: str, speed_kmh: float) -> str:
    return f"{road_class}_{speed_kmh:g}kmh"


def sensors_of(seed: int) -> SensorSet:
    return SensorSet.default(seed=seed)


def tune_laws(params: CabParams, quick: bool, truck: str | None = None) -> dict:
    """Tuned skyhook on its estimator, then the LQG within skyhook's stroke (steps 1)."""
    road = f"road:class={TUNE_CLASS},speed_kmh={TUNE_SPEED_KMH:g},seed={TUNE_ROAD_SEEDS[0]}"
    if truck is not None:
        road += f",truck={truck}"
    common = {
        "road": road,
        "seeds": list(TUNE_ROAD_SEEDS[:1] if quick else TUNE_ROAD_SEEDS),
        "t_end": 3.0 if quick else TUNE_T_END,
        "sensors": sensors_of(TUNE_SENSOR_SEED),
        "instability": None if quick else "parametric_roll",
    }
    if truck is not None:
        # through a truck no damping keeps this cab off its end stops (47.5 mm at best on
        # the 6x4's tuning road): the limit is the cab's own dampers' stroke there instead
        roads = [
            RoadExcitation(TUNE_CLASS, TUNE_SPEED_KMH / 3.6, seed=r, truck=truck)
            for r in common["seeds"]
        ]
        own = sweep(params, roads, Passive(), t_end=common["t_end"], metrics=["max_mount_stroke_m"])
        common["stroke_limit_m"] = float(np.max(own.metrics["max_mount_stroke_m"]))
    grid = {"method": "grid", "points": 3} if quick else {}
    sky = tune_preset(params, "skyhook", **common, **grid).require_feasible()
    limit = sky.optimum.max_mount_stroke_m
    grid = {"method": "grid", "points": 2} if quick else {"points": 7, "rounds": 4}
    lqg = tune(
        params,
        ClippedLQ(),
        LQG_BOUNDS,
        units=LQG_UNITS,
        label="LQG (clipped LQ on the Kalman estimate)",
        estimator=KalmanEstimator(),
        **{**common, "stroke_limit_m": limit},
        **grid,
    )
    return {"skyhook": sky, "lqg": lqg}


def evaluation_laws(tuned: dict, quick: bool) -> dict:
    """Name -> (law per speed, estimator, on sensors?) of the evaluation (step 2)."""
    k_sky = tuned["skyhook"].optimum.values["k_sky"]
    weights = tuned["lqg"].optimum.values
    kalman = KalmanEstimator()
    laws = {
        "passive": (lambda v: Passive(), None, False),  # the cab's dampers read nothing
        "skyhook_tuned": (lambda v: SkyhookOnOff(k_sky=k_sky), None, True),
        "lqg_tuned": (lambda v: ClippedLQ(**weights), kalman, True),
    }
    if not quick:
        laws.update(
            {
                "skyhook_tuned_on_kalman": (lambda v: SkyhookOnOff(k_sky=k_sky), kalman, True),
                "lqg_default_weights": (lambda v: ClippedLQ(), kalman, True),
                "lqg_tuned_ideal_state": (lambda v: ClippedLQ(**weights), None, False),
                "preview_lq": (lambda v: PreviewLQ(speed_m_s=v, **weights), kalman, True),
                "model_predictive": (lambda v: ModelPredictive(), kalman, True),
                "h2": (lambda v: H2Law(), None, True),
            }
        )
    return laws


def evaluate(
    params: CabParams, laws: dict, quick: bool, truck: str | None = None
) -> tuple[dict, list]:
    """Every law on every road and seed pair: one sweep per law (step 2)."""
    classes = ("C",) if quick else EVAL_CLASSES
    speeds = (60.0,) if quick else EVAL_SPEEDS_KMH
    pairs = list(zip(EVAL_ROAD_SEEDS, EVAL_SENSOR_SEEDS, strict=True))[: 1 if quick else None]
    t_end = 5.0 if quick else EVAL_T_END
    runs = [(c, v, r, s) for c in classes for v in speeds for r, s in pairs]
    roads = [RoadExcitation(c, v / 3.6, seed=r, truck=truck) for c, v, r, _ in runs]
    results: dict = {case_name(c, v): {} for c in classes for v in speeds}
    metrics = METRICS if quick else [*METRICS, "peak_roll_rad"]
    stability = {}
    roll = scenario("parametric_roll", params)
    for name, (make, estimator, on_sensors) in laws.items():
        start = time.perf_counter()
        s = sweep(
            params,
            roads,
            [make(v / 3.6) for _, v, _, _ in runs],
            t_end=t_end,
            metrics=metrics,
            sensors=[sensors_of(seed) if on_sensors else None for *_, seed in runs],
            estimator=estimator,
        )
        if not quick:  # the same library: the same metrics
            r = sweep(
                params,
                roll.excitation,
                [make(60 / 3.6)] * len(pairs),
                t_end=roll.t_end,
                x0=roll.x0,
                metrics=metrics,
                sensors=[sensors_of(seed) if on_sensors else None for _, seed in pairs],
                estimator=estimator,
            )
            peaks = np.where(r.diverged, np.inf, r.metrics["peak_roll_rad"])
            stability[name] = {
                "peak_roll_rad": [float(x) for x in peaks],
                "stable": bool(np.all(peaks <= ROLL_LIMIT)),
            }
        seconds = time.perf_counter() - start
        for c in classes:
            for v in speeds:
                rows = [i for i, (c_, v_, _, _) in enumerate(runs) if (c_, v_) == (c, v)]
                a_v = s.metrics["seat_weighted_rms_m_s2"][rows]
                stroke = s.metrics["max_mount_stroke_m"][rows]
                results[case_name(c, v)][name] = {
                    "seat_weighted_rms_m_s2": float(np.mean(a_v)),
                    "max_mount_stroke_m": float(np.max(stroke)),
                    "per_seed": {
                        "seat_weighted_rms_m_s2": [float(x) for x in a_v],
                        "max_mount_stroke_m": [float(x) for x in stroke],
                    },
                    "diverged": int(np.sum(s.diverged[rows])),
                }
        print(f"{name}: {len(runs)} runs in {seconds:.1f} s", flush=True)
    cases = [{"class": c, "speed_kmh": v} for c in classes for v in speeds]
    return results, cases, stability


def against_skyhook(results: dict, laws) -> dict:
    """Per law and road: a_v below tuned skyhook's [-] and the stroke against its [-]."""
    out = {}
    for name in laws:
        if name == "skyhook_tuned":
            continue
        rows = {}
        for case, by_law in results.items():
            sky, law = by_law["skyhook_tuned"], by_law[name]
            improvement = 1 - law["seat_weighted_rms_m_s2"] / sky["seat_weighted_rms_m_s2"]
            stroke_ratio = law["max_mount_stroke_m"] / sky["max_mount_stroke_m"]
            rows[case] = {
                "a_v_improvement": improvement,
                "stroke_ratio": stroke_ratio,
                "target_met": bool(improvement >= TARGET_IMPROVEMENT and stroke_ratio <= 1.0),
            }
        improvements = [r["a_v_improvement"] for r in rows.values()]
        out[name] = {
            "mean_a_v_improvement": float(np.mean(improvements)),
            "min_a_v_improvement": float(np.min(improvements)),
            "max_a_v_improvement": float(np.max(improvements)),
            "cases_meeting_target": sum(r["target_met"] for r in rows.values()),
            "cases": rows,
        }
    return out


def triggered_share(
    params: CabParams, tuned: dict, cases: list, quick: bool, truck: str | None = None
) -> dict:
    """The supervisor's latch over the tuned LQG on the sensors (step 3)."""
    weights = tuned["lqg"].optimum.values
    law = LyapunovTriggered(base=ClippedLQ(**weights))
    pairs = list(zip(EVAL_ROAD_SEEDS, EVAL_SENSOR_SEEDS, strict=True))[: 1 if quick else None]
    t_end = 5.0 if quick else EVAL_T_END
    shares, all_raised, ideal_raised = {}, [], []
    for case in cases:
        per_seed, ideal = [], []
        for road_seed, sensor_seed in pairs:
            road = RoadExcitation(
                case["class"], case["speed_kmh"] / 3.6, seed=road_seed, truck=truck
            )
            for sensors, into in ((sensors_of(sensor_seed), per_seed), (None, ideal)):
                if sensors is None and quick:
                    continue
                run = simulate(
                    params, road, law, t_end=t_end, sensors=sensors, estimator=KalmanEstimator()
                )
                after = run.t > law.startup_s
                raised = run.signals["raised"][after] > 0.5
                into.append(float(np.mean(raised)))
                (all_raised if sensors is not None else ideal_raised).append(raised)
        shares[case_name(case["class"], case["speed_kmh"])] = {
            "raised_share": float(np.mean(per_seed)),
            "per_seed": per_seed,
            "ideal_state_per_seed": ideal,
        }
    overall = float(np.mean(np.concatenate(all_raised)))
    ideal_overall = float(np.mean(np.concatenate(ideal_raised))) if ideal_raised else None
    return {
        "law": "LyapunovTriggered(base=ClippedLQ(tuned weights)) on the Kalman estimate",
        "counted_after_s": law.startup_s,
        "t_end_s": t_end,
        "cases": shares,
        "overall_raised_share": overall,
        "ideal_state_raised_share": ideal_overall,
        "target": TARGET_RAISED_SHARE,
        "target_met": bool(overall <= TARGET_RAISED_SHARE),
    }


def cost(params: CabParams, tuned: dict, quick: bool) -> dict:
    """Wall-clock time of 10 s closed loops, alternated, compile excluded (step 4)."""
    road = RoadExcitation("C", 60 / 3.6, seed=EVAL_ROAD_SEEDS[0])
    lqg = ClippedLQ(**tuned["lqg"].optimum.values)
    runs = {
        "lqg_on_sensors": lambda: simulate(
            params,
            road,
            lqg,
            t_end=COST_T_END,
            sensors=sensors_of(EVAL_SENSOR_SEEDS[0]),
            estimator=KalmanEstimator(),
        ),
        "skyhook_ideal": lambda: simulate(params, road, SkyhookOnOff(), t_end=COST_T_END),
    }
    first = {}
    for name, run in runs.items():
        before = compile_counts()
        start = time.perf_counter()
        run()
        after = compile_counts()
        first[name] = {
            "seconds": time.perf_counter() - start,
            "compiled": after["compiles"] > before["compiles"],
        }
    cold = None if quick else cold_compile()
    repeats = 3 if quick else 7
    times: dict = {name: [] for name in runs}
    for _ in range(repeats):
        for name, run in runs.items():
            start = time.perf_counter()
            run()
            times[name].append(time.perf_counter() - start)
    best = {name: min(t) for name, t in times.items()}
    median = {name: statistics.median(t) for name, t in times.items()}
    ratio_best = best["lqg_on_sensors"] / best["skyhook_ideal"]
    ratio_median = median["lqg_on_sensors"] / median["skyhook_ideal"]
    return {
        "t_end_s": COST_T_END,
        "repeats": repeats,
        "seconds": times,
        "best_s": best,
        "median_s": median,
        "ratio_best": ratio_best,
        "ratio_median": ratio_median,
        "first_run": first,
        "cold_cache_first_run_s": cold,
        "load_average_1min": os.getloadavg()[0],
        "target": TARGET_COST_RATIO,
        "target_met": bool(ratio_median <= TARGET_COST_RATIO),
    }


#: The first runs of the cost comparison in a fresh process on an empty library cache.
COLD_SCRIPT = """
import json, sys, time
from cabctl import CabParams, RoadExcitation, SensorSet, simulate
from controllers import ClippedLQ, SkyhookOnOff
from controllers.estimators import KalmanEstimator

params, road = CabParams.default(), RoadExcitation("C", 60 / 3.6, seed=1)
out = {}
for name, law, sensors in (
    ("skyhook_ideal", SkyhookOnOff(), None),
    ("lqg_on_sensors", ClippedLQ(), SensorSet.default(seed=1)),
):
    start = time.perf_counter()
    simulate(params, road, law, t_end=0.1, sensors=sensors, estimator=KalmanEstimator())
    out[name] = time.perf_counter() - start
print(json.dumps(out))
"""


def cold_compile() -> dict:
    """The first 0.1 s run of each law in a fresh process on an empty cache [s]: the
    code generation and the C compile, once per law structure (step 4)."""
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "CABCTL_CACHE": cache}
        res = subprocess.run(
            [sys.executable, "-c", COLD_SCRIPT], env=env, capture_output=True, text=True
        )
    if res.returncode != 0:
        raise RuntimeError(res.stderr[-2000:])
    return json.loads(res.stdout.strip().splitlines()[-1])


def plot_roads(results: dict, laws, path: Path) -> None:
    cases = list(results)
    names = [n for n in laws if n != "skyhook_tuned"]
    fig = new_figure(10.0, 7.0)
    ax_a, ax_s = fig.subplots(2, 1, sharex=True)
    width = 0.8 / len(names)
    x = np.arange(len(cases))
    for j, name in enumerate(names):
        a = [
            100
            * (r[name]["seat_weighted_rms_m_s2"] / r["skyhook_tuned"]["seat_weighted_rms_m_s2"] - 1)
            for r in results.values()
        ]
        s = [
            100 * (r[name]["max_mount_stroke_m"] / r["skyhook_tuned"]["max_mount_stroke_m"] - 1)
            for r in results.values()
        ]
        ax_a.bar(x + j * width, a, width, label=name)
        ax_s.bar(x + j * width, s, width, label=name)
    ax_a.axhline(-100 * TARGET_IMPROVEMENT, color="k", ls="--", lw=1, label="target -10 %")
    ax_s.axhline(0.0, color="k", lw=1)
    ax_a.set_ylabel("seat a_v against tuned skyhook [%]")
    ax_s.set_ylabel("largest stroke against tuned skyhook [%]")
    ax_s.set_xticks(x + 0.4 - width / 2, cases)
    ax_s.set_xlabel("ISO 8608 road and speed")
    ax_a.legend(fontsize=7, ncol=3)
    ax_a.set_title("On the default sensors, unseen seeds: each law against tuned on-off skyhook")
    fig.savefig(path, dpi=100)


def plot_triggered(triggered: dict, path: Path) -> None:
    fig = new_figure(8.0, 4.0)
    ax = fig.subplots()
    cases = list(triggered["cases"])
    ax.bar(cases, [100 * triggered["cases"][c]["raised_share"] for c in cases])
    ax.axhline(100 * TARGET_RAISED_SHARE, color="k", ls="--", lw=1, label="target 5 %")
    ax.set_ylabel("time with k_z raised [%]")
    ax.set_xlabel("ISO 8608 road and speed")
    ax.set_title("Triggered supervisor over the LQG, noisy sensors")
    ax.legend()
    fig.savefig(path, dpi=100)


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="out/model_based_design", help="output folder")
    parser.add_argument("--quick", action="store_true", help="coarse tuning, one road, 5 s")
    parser.add_argument(
        "--truck", default=None, help="every road through this truck (6x4, 4x2, FILE.toml)"
    )
    args = parser.parse_args(argv)
    start = time.perf_counter()
    params = CabParams.default()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    tuned = tune_laws(params, args.quick, args.truck)
    print(tuned["skyhook"].table(), tuned["lqg"].table(), sep="\n\n", flush=True)
    laws = evaluation_laws(tuned, args.quick)
    results, cases, stability = evaluate(params, laws, args.quick, args.truck)
    comparison = against_skyhook(results, laws)
    triggered = triggered_share(params, tuned, cases, args.quick, args.truck)
    # the cost is the filter's and the law's, measured on the default road
    timing = cost(params, tuned, args.quick) if args.truck is None else None

    plot_roads(results, laws, out / "model_based_design_roads.png")
    tuned["lqg"].plot().savefig(out / "model_based_design_tune.png", dpi=100)
    plot_triggered(triggered, out / "model_based_design_triggered.png")
    summary = {
        "cab": params.name,
        "quick": args.quick,
        "sensors": "SensorSet.default(seed=...)",
        "truck": args.truck,
        "tuning": {
            "road": {"class": TUNE_CLASS, "speed_kmh": TUNE_SPEED_KMH},
            "road_seeds": list(TUNE_ROAD_SEEDS[:1] if args.quick else TUNE_ROAD_SEEDS),
            "sensor_seed": TUNE_SENSOR_SEED,
            "skyhook": tuned["skyhook"].to_dict(),
            "lqg": tuned["lqg"].to_dict(),
        },
        "evaluation": {
            "road_seeds": list(EVAL_ROAD_SEEDS[: 1 if args.quick else None]),
            "sensor_seeds": list(EVAL_SENSOR_SEEDS[: 1 if args.quick else None]),
            "t_end_s": 5.0 if args.quick else EVAL_T_END,
            "cases": cases,
            "laws": list(laws),
        },
        "results": results,
        "parametric_roll": {
            "scenario": "parametric_roll",
            "sensor_seeds": list(EVAL_SENSOR_SEEDS),
            "roll_limit_rad": ROLL_LIMIT,
            "laws": stability,
        },
        "against_tuned_skyhook": comparison,
        "target_improvement": TARGET_IMPROVEMENT,
        "triggered": triggered,
        "cost": timing,
        "seconds": time.perf_counter() - start,
    }
    (out / "model_based_design.json").write_text(json.dumps(summary, indent=2))
    for name, row in comparison.items():
        print(
            f"{name:26s} a_v vs tuned skyhook: mean {100 * row['mean_a_v_improvement']:+.1f} % "
            f"(min {100 * row['min_a_v_improvement']:+.1f}, max "
            f"{100 * row['max_a_v_improvement']:+.1f}); target met on "
            f"{row['cases_meeting_target']}/{len(row['cases'])} roads"
        )
    cost_text = "" if timing is None else f"cost: {timing['ratio_median']:.2f}x skyhook (median), "
    print(
        f"triggered: raised {100 * triggered['overall_raised_share']:.2f} % of the time; "
        f"{cost_text}{summary['seconds']:.0f} s in all"
    )
    return summary


if __name__ == "__main__":
    main()
