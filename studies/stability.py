"""Where the default cab goes unstable under frame heave: Floquet charts at k_min and k_max
with the parametric-roll scenario marked; the heave and torsion frequency responses with
their folds, branch points and the branches off them, the torsion one with a simulated
stepped sine over it.

Writes ``stability_soft_hard.png`` (the two charts side by side),
``frequency_response_heave.png``, ``frequency_response_torsion.png`` and ``stability.json``;
prints the unstable area, the folds and branch points, and how long the chart took against
reaching the same verdicts by simulation (60 s runs per grid point, as the parametric-roll
scenario needs).

Run: ``python studies/stability.py [--out DIR] [--quick]``.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from cabctl import CabParams, simulate
from cabctl.design.scenarios import scenario
from cabctl.floquet import (
    RESPONSE_ROWS,
    frequency_response,
    stability_chart,
    stepped_sine_response,
)
from controllers import Passive

#: Frame torsion amplitude of the torsion frequency response [m].
TORSION_M = 0.005


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="out/stability", help="output folder")
    parser.add_argument("--quick", action="store_true", help="a 4 x 3 grid, a short branch")
    args = parser.parse_args(argv)
    params = CabParams.default()
    sc = scenario("parametric_roll", params)
    point = (sc.excitation.frequency_hz, sc.excitation.amplitude_m)
    if args.quick:
        f, a, span = np.linspace(1.2, 1.5, 4), np.linspace(0.01, 0.035, 3), (1.5, 1.7)
        torsion_span, steps_hz = (1.0, 1.2), np.linspace(1.0, 1.2, 3)
    else:
        f, a, span = np.linspace(0.9, 1.8, 37), np.linspace(0.0025, 0.04, 16), (0.9, 1.8)
        torsion_span, steps_hz = (0.4, 2.0), np.arange(0.5, 1.6001, 0.02)
    charts, seconds = {}, {}
    for damping in ("soft", "hard"):
        t0 = time.perf_counter()
        charts[damping] = stability_chart(params, "heave", f, a, damping)
        seconds[damping] = time.perf_counter() - t0
    # the same verdict by simulation: one 60 s run per point (timed on one point)
    t0 = time.perf_counter()
    simulate(params, sc.excitation, Passive(k_z=float(params.damping_min[0])), t_end=60.0)
    per_run = time.perf_counter() - t0
    t0 = time.perf_counter()
    response = frequency_response(params, "heave", sc.excitation.amplitude_m, span, "soft")
    seconds["frequency_response"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    torsion = frequency_response(params, "torsion", TORSION_M, torsion_span, "soft")
    seconds["frequency_response_torsion"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    rig = stepped_sine_response(params, "torsion", TORSION_M, steps_hz, "soft")
    seconds["stepped_sine_torsion"] = time.perf_counter() - t0

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    fig = Figure(figsize=(15, 5.5), layout="constrained")
    for ax, damping in zip(fig.subplots(1, 2), charts, strict=True):
        charts[damping].plot(ax=ax, point=point)
    fig.savefig(out / "stability_soft_hard.png", dpi=100)
    response.plot().savefig(out / "frequency_response_heave.png", dpi=100)
    torsion.plot(sweep=rig).savefig(out / "frequency_response_torsion.png", dpi=100)
    summary = {
        "cab": params.name,
        "quick": args.quick,
        "scenario_point": {"frequency_hz": point[0], "amplitude_m": point[1]},
        "charts": {d: c.to_dict() for d, c in charts.items()},
        "frequency_response": response.to_dict(),
        "frequency_response_torsion": torsion.to_dict(),
        "stepped_sine_torsion": {
            "frequencies_hz": steps_hz.tolist(),
            "jumps_hz": {
                k: [[v / (2 * np.pi) for v in pair] for pair in pairs]
                for k, pairs in rig.jumps(RESPONSE_ROWS.index("stroke_front_left"), 1.3).items()
            },
        },
        "seconds": seconds,
        "simulation_per_point_s": per_run,
        "speedup_over_simulation": {d: per_run * f.size * a.size / seconds[d] for d in charts},
    }
    (out / "stability.json").write_text(json.dumps(summary, indent=2))
    for d, c in charts.items():
        print(
            f"{d}: {int(c.unstable.sum())} of {c.unstable.size} points unstable, "
            f"{int(c.no_orbit.sum())} without a verdict {c.no_verdict_counts()}, "
            f"{int(c.continued.sum())} continued from a neighbour, "
            f"{seconds[d]:.1f} s ({summary['speedup_over_simulation'][d]:.0f} x faster than "
            f"60 s simulations at {per_run:.2f} s each)"
        )
        for line in c.no_verdict_lines(most=5):
            print(f"  no verdict at {line}")
    for name, fr in (("heave", response), ("torsion", torsion)):
        for k, b in enumerate(fr.branches):
            for failure in b.failures:
                print(f"{name} branch {k + 1}: failed at {failure.to_dict()}")
            if not b.omega.size:
                print(f"{name} branch {k + 1}: no points, ends: {b.end}")
                continue
            folds = ", ".join(f"{v / (2 * np.pi):.3f}" for v in b.folds) or "none"
            points = ", ".join(f"{v / (2 * np.pi):.4f}" for v in b.branch_points) or "none"
            print(
                f"{name} {1e3 * fr.amplitude_m:g} mm at k_min, branch {k + 1}: "
                f"{b.omega.min() / (2 * np.pi):.3f}..{b.omega.max() / (2 * np.pi):.3f} Hz, "
                f"folds {folds} Hz, branch points {points} Hz, ends: {b.end}"
            )
    print(
        "torsion stepped sine, jumps of the front-left stroke [Hz]:",
        summary["stepped_sine_torsion"]["jumps_hz"],
    )
    return summary


if __name__ == "__main__":
    main()
