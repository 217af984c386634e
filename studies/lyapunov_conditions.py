"""The Lyapunov conditions (the paper's Eq. 12-14): where along forced trajectories dV3/dt
(longitudinal-pitch) and dV4/dt (lateral-roll) are positive, how mount spread and k_z shrink
that region, and whether it says what the Floquet growth rates say.

The forced trajectory is the parametric-roll scenario's (frame heave 35 mm at 1.85 x the
soft roll mode, from 1 mrad of roll) on designs of the default cab: its mounts moved out by
a spread factor (x and y positions times it, the paper's first measure) and fixed dampers
from k_min to k_max (its second). Along each run, ``dV/dt`` of the lateral-roll and
longitudinal-pitch subsystems is evaluated by ``cabctl.model.lyapunov.lyapunov_derivative``
(symbolic, along the nonlinear model, frame motion and damping as applied), for the
energy-based V (default) and the paper's Eq. 12. Reported per design: the share of time
over the last 10 s each derivative is positive, the subsystem's mean energy and mean
positive dV/dt there, and the Floquet growth rate of the same sine (``cabctl.stability``:
positive, the periodic response is unstable).

Writes ``lyapunov_conditions_history.png`` (dV4/dt along the default cab's trajectory at
k_min and k_max), ``lyapunov_conditions_shares.png`` (the positive share against the
Floquet growth rate, every design) and ``lyapunov_conditions.json``.

Run: ``python studies/lyapunov_conditions.py [--out DIR] [--quick]``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from cabctl import CabParams, simulate, stability
from cabctl.core.plotting import run_style
from cabctl.design.scenarios import scenario
from cabctl.model.lyapunov import SUBSYSTEMS, lyapunov_derivative
from controllers import Passive

#: The paper's names of the watched subsystems' derivatives.
PAPER_NAMES = {"lateral_roll": "dV4/dt", "longitudinal_pitch": "dV3/dt"}
#: The last part of each run the shares are taken over [s].
TAIL_S = 10.0


def spread(params: CabParams, factor: float) -> CabParams:
    """``params`` with every mount's x and y position times ``factor``."""
    mounts = tuple(
        dataclasses.replace(
            m, position=(m.position[0] * factor, m.position[1] * factor, m.position[2])
        )
        for m in params.mounts
    )
    return dataclasses.replace(params, mounts=mounts, name=f"{params.name}, spread x{factor:g}")


def derivatives(params: CabParams, run, kind: str) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """``(V, dV/dt)`` of each watched subsystem along ``run`` ([J] and [W] for
    ``"energy"``)."""
    f = lyapunov_derivative(params, kind).map(run.t.size)
    value, rate = f(np.asarray(run.x).T, np.asarray(run.k_z).T, np.asarray(run.frame).T)
    value, rate = np.asarray(value), np.asarray(rate)
    return {name: (value[i], rate[i]) for i, name in enumerate(SUBSYSTEMS) if name in PAPER_NAMES}


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="out/lyapunov_conditions", help="output folder")
    parser.add_argument("--quick", action="store_true", help="two spreads, two dampers, 12 s")
    args = parser.parse_args(argv)
    base = CabParams.default()
    sc = scenario("parametric_roll", base)
    if args.quick:
        factors, dampings, t_end = (1.0, 1.2), ("k_min", "k_max"), 12.0
    else:
        factors, dampings, t_end = (0.8, 0.9, 1.0, 1.1, 1.2), ("k_min", "own", "k_max"), 30.0
    cases, histories = {}, {}
    for factor in factors:
        cab = spread(base, factor)
        for damping in dampings:
            k = {
                "k_min": cab.damping_min,
                "k_max": cab.damping_max,
                "own": np.array([m.damping for m in cab.mounts]),
            }[damping]
            law = Passive(k_z=tuple(float(v) for v in k))
            run = simulate(cab, sc.excitation, law, t_end=t_end, x0=sc.x0)
            tail = run.t >= run.t[-1] - TAIL_S
            growth = stability(cab, sc.excitation, tuple(float(v) for v in k)).growth_rate_per_s
            key = f"spread {factor:g}, {damping}"
            case = {
                "spread": factor,
                "damping": damping,
                "k_z_n_s_m": [float(v) for v in k],
                "floquet_growth_rate_per_s": growth,
                "peak_roll_rad": float(np.max(np.abs(run.state("theta")[tail]))),
            }
            for kind in ("energy", "paper"):
                rates = derivatives(cab, run, kind)
                for name, (value, rate) in rates.items():
                    case[f"{name}_positive_share_{kind}"] = float(np.mean(rate[tail] > 0))
                    if kind == "energy":
                        case[f"{name}_mean_energy_j"] = float(np.mean(value[tail]))
                        case[f"{name}_mean_positive_rate_w"] = float(
                            np.mean(np.maximum(rate[tail], 0.0))
                        )
                if kind == "energy" and factor == 1.0:
                    histories[damping] = (run.t, rates["lateral_roll"][1])
            cases[key] = case
            print(
                f"{key:<18} Floquet {growth:+.3f} 1/s, peak roll {case['peak_roll_rad']:.4f} rad;"
                f" dV4/dt > 0 {case['lateral_roll_positive_share_energy']:.0%} of the time"
                f" (paper's V {case['lateral_roll_positive_share_paper']:.0%}), dV3/dt > 0"
                f" {case['longitudinal_pitch_positive_share_energy']:.0%}"
                f" ({case['longitudinal_pitch_positive_share_paper']:.0%})"
            )

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    fig = Figure(figsize=(10, 3.0 * len(histories)), layout="constrained")
    axes = np.atleast_1d(fig.subplots(len(histories), 1, squeeze=False)[:, 0])
    for ax, (damping, (t, rate)) in zip(axes, histories.items(), strict=True):
        show = t >= t[-1] - 4.0
        ax.plot(t[show], rate[show], lw=0.8, color="tab:red")
        ax.fill_between(t[show], 0, rate[show], where=rate[show] > 0, color="tab:red", alpha=0.3)
        ax.axhline(0.0, color="black", lw=0.6)
        ax.set_ylabel("dV4/dt, lateral-roll energy [W]")
        ax.set_title(f"default cab, {damping}: the last 4 s (shaded: dV4/dt > 0)", fontsize=9)
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("time [s]")
    fig.savefig(out / "lyapunov_conditions_history.png", dpi=100)

    fig = Figure(figsize=(8, 5), layout="constrained")
    ax = fig.subplots()
    for i, damping in enumerate(dampings):
        rows = [c for c in cases.values() if c["damping"] == damping]
        style = run_style(i)
        for kind, marker in (("energy", "o"), ("paper", "x")):
            ax.plot(
                [c["floquet_growth_rate_per_s"] for c in rows],
                [c[f"lateral_roll_positive_share_{kind}"] for c in rows],
                marker, color=style["color"], label=f"{damping}, {kind} V",
            )  # fmt: skip
    ax.axvline(0.0, color="black", lw=0.6)
    ax.set_xlabel("Floquet growth rate of the heave response [1/s]")
    ax.set_ylabel("share of time dV4/dt > 0 [-]")
    ax.set_title("Lateral-roll Lyapunov condition against Floquet (every spread)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    fig.savefig(out / "lyapunov_conditions_shares.png", dpi=100)

    summary = {
        "cab": base.name,
        "quick": args.quick,
        "excitation": sc.excitation.to_spec(),
        "x0": sc.x0,
        "t_end_s": t_end,
        "tail_s": TAIL_S,
        "cases": cases,
    }
    (out / "lyapunov_conditions.json").write_text(json.dumps(summary, indent=2))
    return summary


if __name__ == "__main__":
    main()
