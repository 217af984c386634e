"""The road results of the docs, re-measured through the truck: what the 6x4 under the cab
changes.

The road results elsewhere in the docs drive the cab's mounts through the default road's
primary-suspension filter (each track through a 1.8 Hz oscillator, the frame rigid, the rear
mounts delayed by the cab-mount spacing). This study runs the same cases with the road
through the default truck (:meth:`cabctl.cab.truck.TruckParams.default`, a 6x4: the wheels
at the real axle positions, the frame's pitch, roll, torsion and bending, the road ramped in
over 2 s) and puts the two side by side, the same road profiles, seeds and laws:

1. **The six laws of the suppression table** (:func:`cabctl.design.suppress.default_laws`)
   on the ``random_road`` scenario (ISO 8608 class C, 60 km/h, 30 s, exact state).
2. **The model-based comparison on the production sensors**: the cab's own dampers,
   on-off skyhook and the clipped LQ law on the Kalman estimate, with the weights tuned on
   the filter road (:data:`TUNED_K_SKY`, :data:`TUNED_LQG`: the tuning of
   ``studies/model_based_design.py``), on roads B, C, D at 40, 60 and 90 km/h, on the
   held-out road and sensor seeds of that study; a_v is the mean over the seeds, the
   stroke the largest, both over the runs that kept within the state limits (a run past
   one, diverged, is counted, and its road left out of the LQG-to-skyhook comparison).
   The laws are not re-tuned for the truck: the question is how far a design made on the
   filter road carries over (``model_based_design.py --truck 6x4`` re-tunes them there).
3. **The triggered detector on the roads**: :class:`controllers.LyapunovTriggered` over
   on-off skyhook on the exact state (the supervisor of the suppression table, whose runs
   on the filter road are skyhook's), on step 2's roads and road seeds: the share of the
   time after its start-up hold during which its latch is set.
4. **Every reference law** of the docs' comparison on roads (:data:`REFERENCE_LAWS`, exact
   state, class C and B at 60 km/h, seed 1, 20 s).

Writes ``truck_roads.json`` (every number) and ``truck_roads.png`` (seat a_v and the largest
stroke of each law of step 2, filter against truck, per road).

Run: ``python studies/truck_roads.py [--out DIR] [--quick]`` (quick: 5 s runs, road C at
60 km/h, one seed pair, three of the six laws and of the reference laws).
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
from matplotlib.ticker import ScalarFormatter

from cabctl import CabParams, RoadExcitation, SensorSet, simulate
from cabctl.core.plotting import new_figure
from cabctl.design.scenarios import scenario
from cabctl.design.suppress import compare_laws, default_laws
from cabctl.design.tune import default_stroke_limit
from cabctl.sim.batch import sweep
from controllers import ClippedLQ, LyapunovTriggered, Passive, SkyhookOnOff
from controllers.estimators import KalmanEstimator
from controllers.spec import LAWS

#: The truck the roads are re-measured through.
TRUCK = "6x4"
#: On-off skyhook's gain tuned on the filter road on the default sensors [N s/m].
TUNED_K_SKY = 4062.0
#: The clipped LQ law's weights tuned there: stroke_scale [m], force_scale [N].
TUNED_LQG = {"stroke_scale": 0.0152, "force_scale": 1067.0}
#: The evaluation roads: classes, speeds [km/h], paired road and sensor seeds, horizon [s].
CLASSES = ("B", "C", "D")
SPEEDS_KMH = (40.0, 60.0, 90.0)
ROAD_SEEDS = (101, 202, 303)
SENSOR_SEEDS = (11, 22, 33)
T_END = 30.0
#: The laws of the docs' comparison of every law on roads (``studies/reference_laws.py``),
#: by their names on the command line; and its roads: class, speed [km/h], seed; horizon [s].
REFERENCE_LAWS = (
    "passive_soft",
    "passive_hard",
    "passive",
    "lyapunov_triggered",
    "skyhook_on_off",
    "skyhook_continuous",
    "groundhook",
    "add",
    "sh_add",
    "lyapunov_bang_bang",
)
REFERENCE_ROADS = (("C", 60.0, 1), ("B", 60.0, 1))
REFERENCE_T_END = 20.0
METRICS = ["seat_weighted_rms_m_s2", "max_mount_stroke_m", "peak_roll_rad"]
#: The six laws' metrics reported (the suppression table's columns).
SUPPRESSION_METRICS = (
    "peak_roll_rad",
    "max_mount_stroke_m",
    "seat_weighted_rms_m_s2",
    "vdv_m_s1_75",
    "k_z_raised_fraction",
)


def _mean(values) -> float | None:
    return float(np.mean(values)) if len(values) else None


def _largest(values) -> float | None:
    return float(np.max(values)) if len(values) else None


def _below(law: dict, reference: dict) -> float | None:
    """``1 - a_v(law) / a_v(reference)`` [-]; None if either lost a run (diverged)."""
    if law["diverged"] or reference["diverged"]:
        return None
    return 1.0 - law["seat_weighted_rms_m_s2"] / reference["seat_weighted_rms_m_s2"]


def paths() -> dict:
    """Road path name -> the ``truck`` a road takes (None: the filter)."""
    return {"filter": None, TRUCK: TRUCK}


def six_laws(params: CabParams, quick: bool) -> dict:
    """Step 1: the suppression table's road scenario through each path."""
    base = scenario("random_road", params)
    laws = default_laws()
    if quick:
        laws = {k: laws[k] for k in ("passive_design", "passive_hard", "skyhook")}
    out = {}
    for path, truck in paths().items():
        case = replace(base, excitation=replace(base.excitation, truck=truck))
        comparison = compare_laws(params, case, laws, t_end=5.0 if quick else None)
        print(comparison.table(), end="\n\n", flush=True)
        out[path] = {
            law: {m: float(metrics[m]) for m in SUPPRESSION_METRICS}
            for law, metrics in comparison.metrics.items()
        }
    return {"scenario": base.description, "t_end_s": 5.0 if quick else base.t_end, "runs": out}


def sensor_laws() -> dict:
    """Name -> (law, estimator, reads the sensors?) of step 2."""
    return {
        "passive": (Passive(), None, False),  # the cab's own dampers read nothing
        "skyhook_tuned": (SkyhookOnOff(k_sky=TUNED_K_SKY), None, True),
        "lqg_tuned": (ClippedLQ(**TUNED_LQG), KalmanEstimator(), True),
    }


def on_sensors(params: CabParams, quick: bool) -> dict:
    """Step 2: every law on every road, seed pair and path, one sweep per law and path."""
    classes = ("C",) if quick else CLASSES
    speeds = (60.0,) if quick else SPEEDS_KMH
    pairs = list(zip(ROAD_SEEDS, SENSOR_SEEDS, strict=True))[: 1 if quick else None]
    t_end = 5.0 if quick else T_END
    runs = [(c, v, r, s) for c in classes for v in speeds for r, s in pairs]
    cases = {f"{c}_{v:g}kmh": (c, v) for c in classes for v in speeds}
    results: dict = {path: {case: {} for case in cases} for path in paths()}
    for path, truck in paths().items():
        roads = [RoadExcitation(c, v / 3.6, seed=r, truck=truck) for c, v, r, _ in runs]
        for name, (law, estimator, reads) in sensor_laws().items():
            start = time.perf_counter()
            s = sweep(
                params,
                roads,
                law,
                t_end=t_end,
                metrics=METRICS,
                sensors=[SensorSet.default(seed=seed) if reads else None for *_, seed in runs],
                estimator=estimator,
            )
            for case, (c, v) in cases.items():
                rows = [i for i, run in enumerate(runs) if run[:2] == (c, v)]
                kept = [i for i in rows if not s.diverged[i]]  # a diverged run has no metrics
                metric = {m: s.metrics[m][kept] for m in METRICS}
                results[path][case][name] = {
                    "seat_weighted_rms_m_s2": _mean(metric["seat_weighted_rms_m_s2"]),
                    "max_mount_stroke_m": _largest(metric["max_mount_stroke_m"]),
                    "peak_roll_rad": _largest(metric["peak_roll_rad"]),
                    "diverged": len(rows) - len(kept),
                }
            print(f"{path} {name}: {len(runs)} runs in {time.perf_counter() - start:.1f} s")
    return {
        "t_end_s": t_end,
        "road_seeds": [r for r, _ in pairs],
        "sensor_seeds": [s for _, s in pairs],
        "runs": results,
        "lqg_below_skyhook": {
            path: {case: _below(r["lqg_tuned"], r["skyhook_tuned"]) for case, r in by_case.items()}
            for path, by_case in results.items()
        },
    }


def detector(params: CabParams, quick: bool) -> dict:
    """Step 3: the supervisor over skyhook on step 2's roads, its latch's share of the time
    after its start-up hold [-], per road (the mean over the seeds) and path."""
    law = LyapunovTriggered(base=SkyhookOnOff())
    classes = ("C",) if quick else CLASSES
    speeds = (60.0,) if quick else SPEEDS_KMH
    seeds = ROAD_SEEDS[: 1 if quick else None]
    t_end = 5.0 if quick else T_END
    out: dict = {}
    for path, truck in paths().items():
        out[path] = {}
        for c in classes:
            for v in speeds:
                shares = []
                for seed in seeds:
                    run = simulate(
                        params, RoadExcitation(c, v / 3.6, seed=seed, truck=truck), law, t_end
                    )
                    shares.append(
                        float(np.mean(run.signals["raised"][run.t > law.startup_s] > 0.5))
                    )
                out[path][f"{c}_{v:g}kmh"] = {
                    "raised_share": float(np.mean(shares)),
                    "per_seed": shares,
                }
    return {
        "law": "LyapunovTriggered(base=SkyhookOnOff()), exact state",
        "counted_after_s": law.startup_s,
        "t_end_s": t_end,
        "road_seeds": list(seeds),
        "roads": out,
    }


def reference(params: CabParams, quick: bool) -> dict:
    """Step 4: every reference law on the reference roads, each path: a_v [m/s^2] and the
    largest stroke [m]."""
    names = REFERENCE_LAWS[:3] if quick else REFERENCE_LAWS
    laws = {name: LAWS[name]() for name in names}
    roads = REFERENCE_ROADS[:1] if quick else REFERENCE_ROADS
    t_end = 5.0 if quick else REFERENCE_T_END
    out: dict = {}
    for path, truck in paths().items():
        out[path] = {}
        for c, v, seed in roads:
            road = RoadExcitation(c, v / 3.6, seed=seed, truck=truck)
            comparison = compare_laws(params, road, laws, t_end)
            out[path][f"{c}_{v:g}kmh"] = {
                name: {
                    m: float(metrics[m]) for m in ("seat_weighted_rms_m_s2", "max_mount_stroke_m")
                }
                for name, metrics in comparison.metrics.items()
            }
    return {"t_end_s": t_end, "roads": out}


def changes(six: dict, sensors: dict) -> dict:
    """Truck against filter: the ratio of each law's a_v and largest stroke [-]."""

    def ratio(a, b) -> float | None:
        return None if a is None or b is None else a / b

    def ratios(filt: dict, truck: dict) -> dict:
        return {
            law: {
                "a_v": ratio(
                    truck[law]["seat_weighted_rms_m_s2"], filt[law]["seat_weighted_rms_m_s2"]
                ),
                "stroke": ratio(truck[law]["max_mount_stroke_m"], filt[law]["max_mount_stroke_m"]),
            }
            for law in filt
        }

    runs = sensors["runs"]
    return {
        "six_laws": ratios(six["runs"]["filter"], six["runs"][TRUCK]),
        "on_sensors": {
            case: ratios(runs["filter"][case], runs[TRUCK][case]) for case in runs["filter"]
        },
    }


def plot(sensors: dict, path: Path, free_stroke_m: float) -> None:
    """Seat a_v and the largest stroke per road, each law, through the filter (light) and
    the truck (dark); the end stops drawn at ``free_stroke_m`` [m]."""
    runs = sensors["runs"]
    cases = list(runs["filter"])
    laws = list(sensor_laws())
    fig = new_figure(10.0, 7.0)
    ax_a, ax_s = fig.subplots(2, 1, sharex=True)
    x = np.arange(len(cases))
    bars = [(law, road_path) for law in laws for road_path in paths()]
    width = 0.8 / len(bars)
    for j, (law, road_path) in enumerate(bars):
        xs = x + (j - (len(bars) - 1) / 2) * width
        rows = [runs[road_path][c][law] for c in cases]
        a_v = [np.nan if r["diverged"] else r["seat_weighted_rms_m_s2"] for r in rows]
        stroke = [np.nan if r["diverged"] else 1e3 * r["max_mount_stroke_m"] for r in rows]
        through = "the filter" if road_path == "filter" else f"the {TRUCK}"
        style = {"color": f"C{laws.index(law)}", "alpha": 0.45 if road_path == "filter" else 0.9}
        ax_a.bar(xs, a_v, width * 0.9, label=f"{law}, {through}", **style)
        ax_s.bar(xs, stroke, width * 0.9, **style)
        for x_lost in xs[[r["diverged"] > 0 for r in rows]]:
            ax_a.annotate(
                "diverged",
                (x_lost, 0.0),
                xycoords=("data", "axes fraction"),
                rotation=90,
                ha="center",
                va="bottom",
                fontsize=7,
            )
    ax_s.axhline(1e3 * free_stroke_m, color="k", lw=0.8, ls="--", label="end stops engage")
    ax_a.set_yscale("log")
    ax_a.yaxis.set_major_formatter(ScalarFormatter())
    ax_a.yaxis.set_minor_formatter(ScalarFormatter())
    ax_a.tick_params(axis="y", which="minor", labelsize=7)
    ax_a.set_ylabel("seat a_v [m/s²] (log scale)")
    ax_s.set_ylabel("largest mount stroke [mm]")
    ax_s.set_xticks(x, [c.replace("_", " ").replace("kmh", " km/h") for c in cases])
    ax_s.set_xlabel("ISO 8608 road class and speed")
    ax_a.set_title(
        f"Production sensors, laws tuned on the filter road: road through the filter "
        f"(light) and the {TRUCK} (dark)"
    )
    ax_a.legend(fontsize=7, ncol=3)
    ax_s.legend(fontsize=7)
    fig.savefig(path, dpi=100)


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="out/truck_roads", help="output folder")
    parser.add_argument("--quick", action="store_true", help="short runs, one road and seed")
    args = parser.parse_args(argv)
    params = CabParams.default()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    six = six_laws(params, args.quick)
    sensors = on_sensors(params, args.quick)
    latch = detector(params, args.quick)
    every = reference(params, args.quick)
    summary = {
        "cab": params.name,
        "truck": TRUCK,
        "quick": args.quick,
        "six_laws": six,
        "on_sensors": sensors,
        "detector": latch,
        "reference_laws": every,
        "truck_against_filter": changes(six, sensors),
    }
    plot(sensors, out / "truck_roads.png", default_stroke_limit(params))
    (out / "truck_roads.json").write_text(json.dumps(summary, indent=2))
    for road_path, by_case in sensors["lqg_below_skyhook"].items():
        text = ", ".join(
            f"{case} " + ("a run diverged" if v is None else f"{100 * v:+.1f} %")
            for case, v in by_case.items()
        )
        print(f"LQG a_v below tuned skyhook through the {road_path}: {text}")
    return summary


if __name__ == "__main__":
    main()
