"""The road through the truck: the cab on the primary-suspension filter and on the 6x4 and
4x2 chassis models.

Drives the default cab (passive, its own k_z) over ISO 8608 class C roads at 60 km/h,
seeds 1-3, three ways: the filter of earlier versions (``truck=None``, no ramp), the
built-in 6x4 and 4x2 trucks (ramped in over their default 2 s). Reports per case the
frame's r.m.s. height at the front-left mount point [mm], the seat's weighted r.m.s.
acceleration a_w [m/s^2], the largest mount stroke of the first second and of the rest
[mm], and the time a 30 s run takes against the filter's (a run whose truck transfer is
cached, as every seed after the first at one speed, and a first one); writes
``truck_chassis.json`` and the road-to-mount transmissibility of both trucks
(``truck_transmissibility.png``).

Run: ``python studies/truck_chassis.py [--out DIR] [--quick]`` (quick: 10 s runs, one
timing repeat).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from cabctl import CabParams, simulate
from cabctl.cab.truck import TruckParams
from cabctl.core.plotting import new_figure
from cabctl.core.signals import MOUNT_NAMES
from cabctl.excitation import RoadExcitation
from cabctl.excitation import chassis as chassis_module
from cabctl.linear.chassis import chassis_modes, road_transmissibility

SPEED_M_S = 60 / 3.6
SEEDS = (1, 2, 3)
CASES = {"filter": None, "6x4": "6x4", "4x2": "4x2"}
_STROKES = tuple(f"stroke_{m}" for m in MOUNT_NAMES)


def case_metrics(params: CabParams, truck, seed: int, t_end: float) -> dict:
    road = RoadExcitation("C", speed_m_s=SPEED_M_S, seed=seed, truck=truck)
    run = simulate(params, road, t_end=t_end)
    stroke = np.abs(np.column_stack([run.outputs[n] for n in _STROKES])).max(axis=1)
    frame = run.frame[:, 2]  # front-left frame point, z
    return {
        "road": road.to_spec(),
        "frame_rms_mm": 1e3 * float(np.sqrt(np.mean(frame**2))),
        "seat_a_w_m_s2": float(run.metrics(["seat_weighted_rms_m_s2"])["seat_weighted_rms_m_s2"]),
        "stroke_first_second_mm": 1e3 * float(stroke[run.t <= 1.0].max()),
        "stroke_after_3s_mm": 1e3 * float(stroke[run.t >= 3.0].max()),
    }


def timing(params: CabParams, repeats: int, t_end: float) -> dict:
    """Median wall time of a road run [s] per case, each on a road of its own seed: the
    filter; a truck computing its per-harmonic transfer (``cold``, the first road at a
    speed) and one reusing it (``warm``, a further seed at that speed)."""
    from cabctl.excitation import road as road_module

    simulate(params, RoadExcitation("C", seed=99), t_end=1.0)  # the compiled library
    times: dict[str, list[float]] = {"filter": [], "6x4 cold": [], "6x4 warm": []}
    for rep in range(repeats):
        for k, name in enumerate(times):
            if name == "6x4 cold":
                chassis_module._grid_transfer.cache_clear()
            truck = None if name == "filter" else "6x4"
            seed = 200 + 3 * rep + k
            road = RoadExcitation("C", speed_m_s=SPEED_M_S, seed=seed, truck=truck)
            start = time.perf_counter()
            simulate(params, road, t_end=t_end)
            times[name].append(time.perf_counter() - start)
            road_module._frame_spline.cache_clear()
            road_module._truck_spline.cache_clear()
    median = {k: float(np.median(v)) for k, v in times.items()}
    return {
        "t_end_s": t_end,
        "repeats": repeats,
        "median_s": median,
        "warm_over_filter": median["6x4 warm"] / median["filter"],
        "cold_over_filter": median["6x4 cold"] / median["filter"],
    }


def transmissibility_figure(params: CabParams):
    fig = new_figure(12.0, 5.0)
    axes = fig.subplots(1, 2, sharey=True)
    for truck, color in (
        (TruckParams.default(), "tab:blue"),
        (TruckParams.two_axle(), "tab:orange"),
    ):
        tr = road_transmissibility(truck, params, SPEED_M_S, f_min_hz=0.3, f_max_hz=30.0, n=800)
        for ax, (pattern, resp) in zip(axes, tr.response.items(), strict=True):
            ax.loglog(
                tr.frequency_hz, np.abs(resp[0]), color=color, label=f"{truck.name} front left"
            )
            ax.loglog(
                tr.frequency_hz,
                np.abs(resp[2]),
                color=color,
                ls="--",
                label=f"{truck.name} rear left",
            )
            ax.set_title(f"road tracks {pattern.replace('_', ' ')}")
    for ax in axes:
        ax.set_xlabel("frequency [Hz]")
        ax.grid(True, which="both", alpha=0.3)
        ax.set_xmargin(0.0)
    axes[0].set_ylabel("|frame height at the mount / road height| [-]")
    axes[0].legend(fontsize=8)
    fig.suptitle(f"Road → cab-mount frame points at {3.6 * SPEED_M_S:g} km/h (default cab)")
    return fig


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="out/truck_chassis", help="output folder")
    parser.add_argument("--quick", action="store_true", help="10 s runs, one timing repeat")
    args = parser.parse_args(argv)
    params = CabParams.default()
    t_end = 10.0 if args.quick else 30.0
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    results = {
        name: {str(seed): case_metrics(params, truck, seed, t_end) for seed in SEEDS}
        for name, truck in CASES.items()
    }
    modes = {
        t.name: [m.to_dict() | {"motion": m.motion} for m in chassis_modes(t, params)]
        for t in (TruckParams.default(), TruckParams.two_axle())
    }
    summary = {
        "t_end_s": t_end,
        "speed_m_s": SPEED_M_S,
        "results": results,
        "timing": timing(params, 1 if args.quick else 9, t_end),
        "modes_hz": {
            k: {m["motion"]: m["natural_frequency_hz"] for m in v} for k, v in modes.items()
        },
    }
    transmissibility_figure(params).savefig(out / "truck_transmissibility.png", dpi=100)
    (out / "truck_chassis.json").write_text(json.dumps(summary, indent=2), encoding="utf-8")
    print(
        f"{'case':<8}{'seed':>5}{'frame rms':>11}{'a_w':>8}{'stroke 0-1 s':>14}{'stroke >3 s':>13}"
    )
    print(f"{'':<8}{'':>5}{'[mm]':>11}{'[m/s2]':>8}{'[mm]':>14}{'[mm]':>13}")
    for name, by_seed in results.items():
        for seed, r in by_seed.items():
            print(
                f"{name:<8}{seed:>5}{r['frame_rms_mm']:>11.1f}{r['seat_a_w_m_s2']:>8.3f}"
                f"{r['stroke_first_second_mm']:>14.1f}{r['stroke_after_3s_mm']:>13.1f}"
            )
    tm = summary["timing"]
    print(
        f"\n{t_end:g} s road run: filter {tm['median_s']['filter']:.3f} s, 6x4 "
        f"{tm['median_s']['6x4 warm']:.3f} s warm ({tm['warm_over_filter']:.2f}x), "
        f"{tm['median_s']['6x4 cold']:.3f} s cold ({tm['cold_over_filter']:.2f}x)"
    )
    return summary


if __name__ == "__main__":
    main()
