"""The three resonance types of the paper's bench tests (Figs. 7-9) in the model: which
frame excitations make the cab show classic resonance, rattle and beating, as
``cabctl.classify`` labels each degree of freedom.

Cases (frame motions the toolkit has: sines, two-tone combinations, roads, a sweep), on the
default cab (the parametric roll on soft dampers, as its scenario has it):

- ``parametric_roll``: frame heave 35 mm at 1.85 x the soft roll mode, from 1 mrad of roll;
  analysed while the roll grows (6-14 s) and over the whole run;
- ``roll_resonance``: frame torsion 3 mm at the roll mode, after the start-up;
- ``lateral_mode_sine``: a lateral frame sine at 5 Hz, near the lateral bushing mode, from
  rest without a ramp (forced response and free response together);
- ``two_tones_beating``: lateral frame tones at 5.0 and 5.8 Hz (an engine order and a
  wheel order, say);
- ``two_tones_rattle``: lateral frame tones at 5.3 and 5.6 Hz;
- ``sine_on_road``: the roll-mode torsion on an ISO 8608 class C road at 60 km/h;
- ``random_road``: the road alone;
- ``accelerating``: frame torsion swept 0.2 -> 3 Hz (a vehicle accelerating);

and through the truck's chassis (``TruckParams.default(cab)``, the 6x4, whose free frame's
first torsion and bending modes are at :func:`chassis_frequencies`):

- ``road_6x4``: the same road through the 6x4 (tyres, axles, primary suspension, frame);
- ``bump_6x4``: a 40 mm, 0.6 m bump at 30 km/h under the left track, through the 6x4;
- ``frame_torsion_sine``: a frame torsion sine (left/right antiphase) 2 mm at the 6x4's
  frame-torsion frequency, as that mode puts it under the mounts;
- ``frame_torsion_bending``: that sine with a frame bending sine (front/rear antiphase)
  2 mm at the frame-bending frequency, the two frame modes together.

Writes ``resonance_types_<kind>.png`` (the history of the case that shows each type, in the
style of Figs. 7-9: the degree of freedom, its envelope and trend), one
``resonance_types_cases.png`` (every case's verdict per degree of freedom) and
``resonance_types.json`` (per case and degree of freedom: the verdict and its numbers; for
the parametric roll also the Floquet growth rate of the same sine, ``cabctl.stability``,
against the envelope's).

Run: ``python studies/resonance_types.py [--out DIR] [--quick]``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from cabctl import CabParams, classify, parse_excitation, simulate, stability
from cabctl.cab.truck import TruckParams
from cabctl.core.oscillation import KINDS
from cabctl.core.signals import DOF
from cabctl.design.scenarios import scenario
from cabctl.excitation import Bump, Sine, Superposition
from cabctl.linear.chassis import chassis_modes
from controllers import Passive

#: The two-tone combinations: lateral frame tones [m, Hz].
BEATING = "sine:amplitude=0.002,frequency=5.0,axis=y + sine:amplitude=0.002,frequency=5.8,axis=y"
RATTLE = "sine:amplitude=0.002,frequency=5.3,axis=y + sine:amplitude=0.0015,frequency=5.6,axis=y"
#: The frame modes of the truck whose frequencies the chassis sines take.
FRAME_MODES = ("torsion", "bending")
#: The chassis sines' amplitude at the mounts [m].
FRAME_SINE_M = 0.002
#: The figure's case and channel for each type.
SHOWN = {
    "classic_resonance": ("parametric_roll", "theta"),
    "steady": ("roll_resonance", "theta"),
    "rattle": ("two_tones_rattle", "theta"),
    "beating": ("two_tones_beating", "theta"),
}


def chassis_frequencies(params: CabParams) -> dict[str, float]:
    """The 6x4's frame-torsion and frame-bending frequencies under ``params`` [Hz] (its
    coupled chassis modes, :func:`cabctl.linear.chassis.chassis_modes`)."""
    modes = chassis_modes(TruckParams.default(params), params)
    return {m: modes.by_motion(m).natural_frequency_hz for m in FRAME_MODES}


def chassis_cases(params: CabParams, quick: bool) -> dict[str, dict]:
    """The cases excited through the truck's chassis (module docstring)."""
    truck = TruckParams.default(params)
    road = dataclasses.replace(scenario("random_road", params).excitation, truck=truck)
    bump = Bump(
        height_m=0.04, length_m=0.6, speed_m_s=30 / 3.6, start_s=1.0, side="left", truck=truck
    )
    f = chassis_frequencies(params)
    torsion = Sine(amplitude_m=FRAME_SINE_M, frequency_hz=f["torsion"], pattern="torsion")
    bending = Sine(amplitude_m=FRAME_SINE_M, frequency_hz=f["bending"], pattern="bending")
    long = not quick
    return {
        "road_6x4": {
            "excitation": road, "law": None, "t_end": 30.0 if long else 12.0, "x0": {},
            "window": (5.0, None),
        },
        "bump_6x4": {
            "excitation": bump, "law": None, "t_end": 10.0, "x0": {}, "window": (1.0, None),
        },
        "frame_torsion_sine": {
            "excitation": torsion, "law": None, "t_end": 20.0 if long else 10.0, "x0": {},
            "window": (2.0, None),
        },
        "frame_torsion_bending": {
            "excitation": Superposition((torsion, bending)), "law": None,
            "t_end": 20.0 if long else 10.0, "x0": {}, "window": (2.0, None),
        },
    }  # fmt: skip


def cases(params: CabParams, quick: bool) -> dict[str, dict]:
    """Each case: its excitation, law, horizon [s], initial state and analysed window [s]."""
    soft = Passive(k_z=float(params.damping_min[0]))
    pr = scenario("parametric_roll", params)
    roll = scenario("roll_resonance", params)
    road = scenario("random_road", params)
    sweep = scenario("accelerating", params)
    long = not quick
    return {
        "parametric_roll": {
            "excitation": pr.excitation, "law": soft, "t_end": 14.0, "x0": pr.x0,
            "window": (6.0, None),
        },
        **(
            {
                "parametric_roll_60s": {
                    "excitation": pr.excitation, "law": soft, "t_end": 60.0, "x0": pr.x0,
                    "window": (6.0, None),
                }
            }
            if long
            else {}
        ),
        "roll_resonance": {
            "excitation": roll.excitation, "law": None, "t_end": 30.0 if long else 16.0,
            "x0": {}, "window": (8.0, None),
        },
        "lateral_mode_sine": {
            "excitation": parse_excitation("sine:amplitude=0.002,frequency=5.0,axis=y"),
            "law": None, "t_end": 10.0, "x0": {}, "window": (None, None),
        },
        "two_tones_beating": {
            "excitation": parse_excitation(BEATING), "law": None,
            "t_end": 20.0 if long else 12.0, "x0": {}, "window": (2.0, None),
        },
        "two_tones_rattle": {
            "excitation": parse_excitation(RATTLE), "law": None,
            "t_end": 20.0 if long else 12.0, "x0": {}, "window": (2.0, None),
        },
        "sine_on_road": {
            "excitation": Superposition((roll.excitation, road.excitation)), "law": None,
            "t_end": 30.0 if long else 12.0, "x0": {}, "window": (8.0, None),
        },
        "random_road": {
            "excitation": road.excitation, "law": None, "t_end": 30.0 if long else 12.0,
            "x0": {}, "window": (5.0, None),
        },
        **(
            {
                "accelerating": {
                    "excitation": sweep.excitation, "law": None, "t_end": 60.0, "x0": {},
                    "window": (None, None),
                }
            }
            if long
            else {}
        ),
        **chassis_cases(params, quick),
    }  # fmt: skip


def run_case(params: CabParams, case: dict):
    """The case's simulation and classification of the six coordinates."""
    run = simulate(params, case["excitation"], case["law"], t_end=case["t_end"], x0=case["x0"])
    start, end = case["window"]
    return run, classify(run, start_s=start, end_s=end)


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="out/resonance_types", help="output folder")
    parser.add_argument("--quick", action="store_true", help="shorter runs, fewer cases")
    args = parser.parse_args(argv)
    params = CabParams.default()
    results, classified = {}, {}
    for name, case in cases(params, args.quick).items():
        _, c = run_case(params, case)
        classified[name] = c
        results[name] = {
            "excitation": case["excitation"].to_spec(),
            "law": "passive k_min" if case["law"] is not None else "the cab's own dampers",
            "t_end_s": case["t_end"],
            "x0": case["x0"],
            "window_s": list(case["window"]),
            "kinds": c.kinds(),
            "channels": {k: v.to_dict() for k, v in c.items()},
        }
        print(f"{name}:")
        for v in c.values():
            print("  " + v.summary_line())

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    for kind, (name, channel) in SHOWN.items():
        fig = classified[name].plot([channel])
        fig.suptitle(f"{kind.replace('_', ' ')}: {name.replace('_', ' ')}")
        fig.savefig(out / f"resonance_types_{kind}.png", dpi=100)
    names = list(results)
    grid = np.array([[KINDS.index(results[n]["kinds"][d]) for d in DOF] for n in names])
    fig = Figure(figsize=(9, 0.45 * len(names) + 2), layout="constrained")
    ax = fig.subplots()
    image = ax.imshow(grid, cmap="tab10", vmin=0, vmax=9, aspect="auto")
    for i, n in enumerate(names):
        for j, d in enumerate(DOF):
            ax.text(j, i, results[n]["kinds"][d].replace("_", "\n"), ha="center", va="center",
                    fontsize=6)  # fmt: skip
    ax.set_xticks(
        range(len(DOF)), [f"{d} [{'rad' if d in ('theta', 'psi', 'phi') else 'm'}]" for d in DOF]
    )
    ax.set_yticks(range(len(names)), names)
    ax.set_xlabel("degree of freedom")
    ax.set_title("Oscillation type of each case and degree of freedom")
    image.set_clim(0, 9)
    fig.savefig(out / "resonance_types_cases.png", dpi=100)
    # the classic resonance's growth against the Floquet growth rate of the same sine
    pr = scenario("parametric_roll", params)
    floquet = stability(params, pr.excitation, "soft")
    theta = results["parametric_roll"]["channels"]["theta"]
    results["parametric_roll"]["floquet_growth_rate_per_s"] = floquet.growth_rate_per_s
    print(
        f"parametric roll: envelope growth {theta['growth_rate_per_s']:.4f} 1/s, Floquet "
        f"{floquet.growth_rate_per_s:.4f} 1/s"
    )
    summary = {
        "cab": params.name,
        "quick": args.quick,
        "shown": SHOWN,
        "truck": TruckParams.default(params).name,
        "chassis_frequencies_hz": chassis_frequencies(params),
        "chassis_cases": list(chassis_cases(params, args.quick)),
        "cases": results,
    }
    (out / "resonance_types.json").write_text(json.dumps(summary, indent=2))
    return summary


if __name__ == "__main__":
    main()
