"""Every control law on three excitations: frame torsion at the roll mode, class C and B roads.

Simulates the passive laws, the Lyapunov-triggered law and the reference laws of
:mod:`controllers` on the default cab and reports peak roll, ISO 2631-1 seat value
and peak stroke; writes ``reference_laws.json`` and a bar chart ``reference_laws.png``.

Run: ``python studies/reference_laws.py [--out DIR] [--quick]`` (quick: 2 s runs).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from cabctl import CabParams, simulate
from cabctl.excitation import RoadExcitation, Sine
from cabctl.linear.modes import coupled_modes
from cabctl.sim.metrics import COMPARISON_METRICS
from controllers import (
    ADD,
    SHADD,
    Groundhook,
    LyapunovBangBang,
    LyapunovTriggered,
    Passive,
    PassiveHard,
    PassiveSoft,
    SkyhookContinuous,
    SkyhookOnOff,
)

LAWS = {
    "passive_soft": PassiveSoft(),
    "passive_hard": PassiveHard(),
    "passive_nominal": Passive(),
    "lyapunov_triggered": LyapunovTriggered(),
    "skyhook_on_off": SkyhookOnOff(),
    "skyhook_continuous": SkyhookContinuous(),
    "groundhook": Groundhook(),
    "add": ADD(),
    "sh_add": SHADD(),
    "lyapunov_bang_bang": LyapunovBangBang(),
}


def cases(params: CabParams) -> dict:
    """The three excitations: frame torsion 5 mm at the cab's roll mode, class C and B
    roads at 60 km/h (wavelength-coherent tracks)."""
    f_roll = coupled_modes(params).by_motion("roll").natural_frequency_hz
    return {
        f"torsion_5mm_{f_roll:.2f}Hz": Sine(
            amplitude_m=0.005, frequency_hz=f_roll, pattern="torsion", ramp_s=1.0
        ),
        "road_C_60kmh": RoadExcitation("C", 60 / 3.6, seed=1),
        "road_B_60kmh": RoadExcitation("B", 60 / 3.6, seed=1),
    }


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="out/reference_laws", help="output folder")
    parser.add_argument("--quick", action="store_true", help="2 s runs")
    args = parser.parse_args(argv)
    params = CabParams.default()
    excitations = cases(params)
    t_end = 2.0 if args.quick else 20.0
    table = {case: {} for case in excitations}
    for case, excitation in excitations.items():
        for name, law in LAWS.items():
            run = simulate(params, excitation, law, t_end=t_end)
            table[case][name] = run.metrics(COMPARISON_METRICS)
    print(f"{'law':<20}" + "".join(f"{case:>30}" for case in excitations))
    print(f"{'':<20}" + "".join(f"{'roll deg / a_v m/s2 / mm':>30}" for _ in excitations))
    for name in LAWS:
        cells = "".join(
            f"{np.degrees(m['peak_roll_rad']):>12.2f} / {m['seat_weighted_rms_m_s2']:5.3f} / "
            f"{1e3 * m['max_mount_stroke_m']:4.0f}"
            for m in (table[case][name] for case in excitations)
        )
        print(f"{name:<20}{cells}")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    summary = {"cab": params.name, "t_end_s": t_end, "quick": args.quick, "results": table}
    (out / "reference_laws.json").write_text(json.dumps(summary, indent=2))
    fig = Figure(figsize=(13, 8), layout="constrained")
    axes = fig.subplots(2, len(excitations))
    x = np.arange(len(LAWS))
    for j, case in enumerate(excitations):
        roll = [np.degrees(table[case][n]["peak_roll_rad"]) for n in LAWS]
        comfort = [table[case][n]["seat_weighted_rms_m_s2"] for n in LAWS]
        axes[0, j].bar(x, roll, color="tab:red")
        axes[1, j].bar(x, comfort, color="tab:blue")
        axes[0, j].set_title(case)
        axes[0, j].set_ylabel("peak roll [deg]")
        axes[1, j].set_ylabel("seat a_v, ISO 2631-1 [m/s²]")
        for ax in axes[:, j]:
            ax.set_xticks(x, list(LAWS), rotation=60, ha="right", fontsize=8)
            ax.grid(True, axis="y", alpha=0.3)
    fig.suptitle(f"Control laws on the default cab ({t_end:g} s runs)")
    fig.savefig(out / "reference_laws.png", dpi=100)
    return summary


if __name__ == "__main__":
    main()
