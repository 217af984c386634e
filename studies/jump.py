"""The jump (the paper's Fig. 5): which element of the mount bends the heave resonance over
far enough for a stepped sine to jump: linear springs, the progressive air bellows, or the
end stops.

Four cabs under the same frame heave at k_min (soft dampers, where the resonance is
sharpest): the default cab's air bellows with and without its end stops, and the same cab
on linear springs of the bellows' rate at the design load, with and without the stops.
For each: the branch of periodic responses over frequency at each amplitude (continued
through its folds: ``cabctl.floquet.frequency_responses``, the amplitudes on two
processes, main branch only) and a simulated stepped sine up from rest and back down
(``cabctl.floquet.stepped_sine_response``), the rig's view; a cab without stops whose
stroke passes the mount's travel (four clearances) cannot be run on the rig, and the
summary says so.

Writes ``jump_branches.png`` (the cab's heave amplitude and the largest mount stroke
against frequency, every cab and amplitude, the free stroke marked),
``jump_stepped_sine.png`` (the stepped sines' heave at the largest amplitude) and
``jump.json`` (per case: folds, the largest heave and stroke, the frequencies where the
stepped sine's heave jumped, up and down, and where the two sweeps disagree; the time of
the cab's continuations at every amplitude).

Run: ``python studies/jump.py [--out DIR] [--quick]``.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from cabctl import CabParams
from cabctl.core.errors import SimulationError
from cabctl.core.plotting import run_style
from cabctl.core.signals import MOUNT_NAMES
from cabctl.floquet import RESPONSE_ROWS, frequency_responses, stepped_sine_response
from cabctl.floquet.continuation import plot_branch

#: Change of the cab's heave amplitude between neighbouring steps that counts as a jump
#: [-] (the largest stroke, capped by the stops, changes by less: 8 % at the jump up).
JUMP_RATIO = 1.15
#: Difference of the up and down sweeps' largest stroke, over the larger, that counts as
#: two coexisting responses at one frequency [-].
HYSTERESIS = 0.1


def cabs(params: CabParams) -> dict[str, tuple[CabParams, bool]]:
    """The four cabs: name -> (parameters, end stops on)."""
    linear = params.with_linear_springs()
    return {
        "linear springs": (linear, False),
        "linear springs + stops": (linear, True),
        "air bellows": (params, False),
        "air bellows + stops": (params, True),
    }


def largest_stroke(amplitudes: np.ndarray) -> np.ndarray:
    """The largest mount's stroke amplitude of stepped-sine rows [m]."""
    return np.max([amplitudes[:, RESPONSE_ROWS.index(f"stroke_{m}")] for m in MOUNT_NAMES], axis=0)


def heave(amplitudes: np.ndarray) -> np.ndarray:
    """The cab's heave amplitude of stepped-sine rows [m]."""
    return amplitudes[:, RESPONSE_ROWS.index("z")]


def stepped_jumps(rig) -> dict:
    """Where the cab's heave amplitude in a stepped sine changed by more than
    :data:`JUMP_RATIO` between neighbouring steps: ``{"up": [[f_before, f_after]], "down":
    ...}`` [Hz]."""
    out = {}
    for name, w, a in (
        ("up", rig.omega_up, heave(rig.amplitude_up)),
        ("down", rig.omega_down, heave(rig.amplitude_down)),
    ):
        q = a[1:] / np.maximum(a[:-1], 1e-300)
        idx = np.nonzero((q > JUMP_RATIO) | (q < 1 / JUMP_RATIO))[0]
        out[name] = [[w[i] / (2 * math.pi), w[i + 1] / (2 * math.pi)] for i in idx]
    return out


def hysteresis_hz(rig) -> list[float]:
    """The frequencies [Hz] at which the sweeps up and down settled to different responses
    (heave amplitudes apart by more than :data:`HYSTERESIS` of the larger)."""
    up = dict(zip(rig.omega_up.tolist(), heave(rig.amplitude_up), strict=True))
    out = []
    for w, b in zip(rig.omega_down.tolist(), heave(rig.amplitude_down), strict=True):
        a = up[w]
        if abs(a - b) > HYSTERESIS * max(a, b):
            out.append(w / (2 * math.pi))
    return sorted(out)


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="out/jump", help="output folder")
    parser.add_argument("--quick", action="store_true", help="one amplitude, a short span")
    args = parser.parse_args(argv)
    params = CabParams.default()
    if args.quick:
        amplitudes, span, steps = (0.035,), (1.15, 1.65), np.linspace(1.15, 1.65, 6)
    else:
        amplitudes, span, steps = (0.01, 0.035), (0.9, 1.8), np.arange(0.9, 1.8001, 0.02)
    clearance = min(m.bump_stop.clearance for m in params.mounts)
    results: dict[str, dict] = {}
    responses, rigs, families = {}, {}, {}
    for name, (cab, stops) in cabs(params).items():  # each cab's amplitudes on two processes
        t0 = time.perf_counter()
        family = frequency_responses(
            cab, "heave", amplitudes, span, "soft", bump_stops=stops, switch=False
        )
        families[name] = (family, time.perf_counter() - t0)
    for index, amplitude in enumerate(amplitudes):
        for name, (cab, stops) in cabs(params).items():
            key = f"{name}, {1e3 * amplitude:g} mm"
            family, seconds = families[name]
            fr = responses[key] = family[index]
            case = {
                "cab": name,
                "end_stops": stops,
                "amplitude_m": amplitude,
                "folds_hz": fr.folds_hz.tolist(),
                "largest_stroke_m": float(fr.largest_stroke_m().max()),
                "largest_heave_m": float(fr.response("z").max()),
                "unstable_points": int((~fr.branch.stable).sum()),
                "points": int(fr.branch.omega.size),
                "branch_end": fr.branch.end,
                "continuations_s": seconds,  # the cab's every amplitude, on two processes
            }
            if amplitude == max(amplitudes):
                t0 = time.perf_counter()
                try:
                    rig = stepped_sine_response(
                        cab, "heave", amplitude, steps, "soft", bump_stops=stops
                    )
                except SimulationError as exc:  # the stroke beyond the mount's travel
                    case["stepped_sine"] = {"failed": str(exc)}
                    results[key] = case
                    print(f"{key:<32} stepped sine failed: {exc}")
                    continue
                rigs[key] = rig
                case["stepped_sine"] = {
                    "frequencies_hz": steps.tolist(),
                    "largest_stroke_up_m": largest_stroke(rig.amplitude_up).tolist(),
                    "largest_stroke_down_m": largest_stroke(rig.amplitude_down).tolist(),
                    "heave_up_m": heave(rig.amplitude_up).tolist(),
                    "heave_down_m": heave(rig.amplitude_down).tolist(),
                    "jumps_hz": stepped_jumps(rig),
                    "hysteresis_hz": hysteresis_hz(rig),
                    "seconds": time.perf_counter() - t0,
                }
            results[key] = case
            print(
                f"{key:<32} folds {', '.join(f'{f:.3f}' for f in case['folds_hz']) or 'none':<14}"
                f" Hz, largest stroke {1e3 * case['largest_stroke_m']:6.1f} mm"
                + (
                    f", stepped sine jumps {case['stepped_sine']['jumps_hz']}"
                    if "jumps_hz" in case.get("stepped_sine", {})
                    else ""
                )
            )

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    fig = Figure(figsize=(7 * len(amplitudes), 9), layout="constrained")
    grid = fig.subplots(2, len(amplitudes), squeeze=False)
    for column, amplitude in enumerate(amplitudes):
        for row, (label, values) in enumerate(
            (
                ("cab heave amplitude [mm]", lambda fr: fr.response("z")),
                ("largest mount stroke amplitude [mm]", lambda fr: fr.largest_stroke_m()),
            )
        ):
            ax = grid[row, column]
            for i, name in enumerate(cabs(params)):
                fr = responses[f"{name}, {1e3 * amplitude:g} mm"]
                colour = run_style(i)["color"]
                plot_branch(
                    ax, fr.frequencies_hz, 1e3 * values(fr), fr.branch.stable, label=name,
                    color=colour,
                )  # fmt: skip
                for f in fr.folds_hz:
                    ax.axvline(f, color=colour, lw=0.6, alpha=0.5)
            if row == 1:
                ax.axhline(1e3 * clearance, color="grey", ls=":", label="free stroke")
            ax.set_xlabel("frame heave frequency [Hz]")
            ax.set_ylabel(label)
            ax.set_title(f"{1e3 * amplitude:g} mm frame heave, k_min (dashed: unstable)")
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize=8)
    fig.savefig(out / "jump_branches.png", dpi=100)

    fig = Figure(figsize=(9, 5.5), layout="constrained")
    ax = fig.subplots()
    for i, (key, rig) in enumerate(rigs.items()):
        colour = run_style(i)["color"]
        ax.plot(
            steps,
            1e3 * heave(rig.amplitude_up),
            "^-",
            ms=4,
            color=colour,
            label=f"{key}, up",
        )
        ax.plot(
            rig.omega_down / (2 * math.pi),
            1e3 * heave(rig.amplitude_down),
            "v--",
            ms=4,
            color=colour,
            label=f"{key}, down",
        )
    ax.set_xlabel("frame heave frequency [Hz]")
    ax.set_ylabel("cab heave amplitude [mm]")
    ax.set_title("Stepped sine up from rest and back down (simulated, 40 periods a step)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, ncols=2)
    fig.savefig(out / "jump_stepped_sine.png", dpi=100)

    summary = {
        "cab": params.name,
        "quick": args.quick,
        "pattern": "heave",
        "damping": "soft (k_min)",
        "damping_n_s_m": params.damping_min.tolist(),
        "span_hz": list(span),
        "free_stroke_m": clearance,
        "jump_ratio": JUMP_RATIO,
        "hysteresis": HYSTERESIS,
        "cases": results,
    }
    (out / "jump.json").write_text(json.dumps(summary, indent=2))
    return summary


if __name__ == "__main__":
    main()
