"""Closed-loop stability charts of the damper laws under the parametric-roll heave (the
paper's Section 3.1, measure 2, and Section 3.2, Fig. 5c: raise k_z when the cab's
oscillations go unstable, and they are suppressed).

The default cab under frame heave (all four mounts in phase), the excitation on which its
soft cab rolls parametrically (docs/stability.md): over a grid of frequency and amplitude,
the growth rate of a small disturbance of the response settled from rest, for six damper
settings:

- the cab's own passive dampers, k_min (soft) and k_max (hard) at every mount: fixed
  dampers, the open loop's Floquet multipliers by automatic differentiation
  (``stability_chart(damping=...)``);
- on-off skyhook (``SkyhookOnOff()``), the Lyapunov-triggered law (``LyapunovTriggered()``:
  k_min while calm, k_max once its detector fires) and the best model-based law on this cab,
  the tuned LQG's clipped-optimal LQ (:data:`TUNED_LQG`) on the exact state: closed-loop
  charts (``stability_chart(law=...)``), each by the largest Lyapunov exponent of a pair of
  runs (``method="lyapunov"``: skyhook and the triggered law switch; the LQ law's clipped
  command kinks where a stroke rate changes sign).

Every frequency of the grid is one whose period is a whole number of control periods
(:func:`cabctl.floquet.closed_loop.periodic_frequency`), so the open-loop and closed-loop
charts are at the same frequencies. A Floquet verdict is of a small disturbance, which the
triggered law's detector does not see; what the detector decides is measured by
simulation: at every chart point the cab is run from a 1 mrad roll (as the parametric-roll
scenario starts) for :data:`RUN_S` under the triggered law and under k_min, recording when
and how long the detector raised k_z and the roll it leaves.

Writes ``closed_loop_charts.png`` (the six charts, the triggered law's decisions marked on
its own), ``closed_loop_charts_decisions.png`` (the share of time raised, the first trigger
time and the roll left at the end of the runs, triggered against k_min) and
``closed_loop_charts.json`` (every chart, every run's numbers, the timings). Every point
a closed-loop chart calls unstable is judged again by a pair ten times closer
(:data:`RECHECK_PERTURBATION`), and the figure marks those it finds stable.

Run: ``python studies/closed_loop_charts.py [--out DIR] [--quick]``.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
from matplotlib.colors import LogNorm
from matplotlib.figure import Figure

from cabctl import CabParams, simulate
from cabctl.design.scenarios import scenario
from cabctl.excitation import Sine
from cabctl.floquet import stability, stability_chart
from cabctl.floquet.closed_loop import LYAPUNOV_PERIODS, PERTURBATION, periodic_frequency
from cabctl.sim.settings import RunSettings
from controllers import ClippedLQ, LyapunovTriggered, PassiveSoft, SkyhookOnOff

#: The tuned LQG's weights (docs/design-workflow.md, ``studies/model_based_design.py``):
#: the model-based law that met the stroke limit and the parametric-roll check there.
TUNED_LQG = {"stroke_scale": 0.0152, "force_scale": 1067.0}
#: Simulated time of each decision run [s] (the parametric-roll scenario's 60 s).
RUN_S = 60.0
#: The initial roll of each decision run [rad] (the parametric-roll scenario's).
ROLL_SEED_RAD = 1e-3
#: The last stretch of each run over which the roll left is taken [s].
TAIL_S = 10.0
#: Frame ramp of each decision run [s] (the scenario's).
RAMP_S = 2.0
#: The smaller perturbation of the second verdict at a point a closed-loop chart calls
#: unstable [m, rad, m/s, rad/s]: a switching law's pair of runs 1e-5 apart can straddle a
#: switching surface and measure the jump as growth.
RECHECK_PERTURBATION = PERTURBATION / 10
#: The watched subsystems whose CUSUM may raise k_z, as the detector names them.
WATCHED = ("lateral_roll", "longitudinal_pitch")
#: The letter the decisions figure writes for the subsystem that fired first.
LETTERS = {"lateral_roll": "R", "longitudinal_pitch": "P"}
#: The charts, in the order drawn: name -> fixed damping or the law.
FIXED = {"passive": None, "soft": "soft", "hard": "hard"}


def laws() -> dict:
    """The closed-loop laws charted: name -> law."""
    return {
        "skyhook": SkyhookOnOff(),
        "triggered": LyapunovTriggered(),
        "lqg": ClippedLQ(**TUNED_LQG),
    }


TITLES = {
    "passive": "the cab's own dampers",
    "soft": "k_min (soft)",
    "hard": "k_max (hard)",
    "skyhook": "on-off skyhook",
    "triggered": "Lyapunov-triggered (k_min, k_max when fired)",
    "lqg": "tuned LQG (clipped LQ, exact state)",
}


def grid(quick: bool) -> tuple[np.ndarray, np.ndarray]:
    """The chart's frequencies [Hz] (each a whole number of control periods) and
    amplitudes [m]."""
    if quick:
        asked, amplitudes = np.array([1.2, 1.32]), np.array([0.02, 0.035])
    else:
        asked, amplitudes = np.linspace(0.9, 1.6, 10), np.arange(0.010, 0.0451, 0.005)
    period = RunSettings().control_period
    frequencies = np.unique([periodic_frequency(float(f), period)[0] for f in asked])
    return frequencies, amplitudes


def decision_run(params: CabParams, law, amplitude: float, frequency: float) -> dict:
    """One run from a 1 mrad roll under ``law``: the roll's peak and what is left of it
    over the last :data:`TAIL_S`; for the triggered law its decisions (share of time with
    k_z raised after the start-up hold, first trigger time, the roll then, the number of
    raises and, for each, which watched subsystem's CUSUM was the highest)."""
    sine = Sine(amplitude_m=amplitude, frequency_hz=frequency, pattern="heave", ramp_s=RAMP_S)
    run = simulate(params, sine, law, t_end=RUN_S, x0={"theta": ROLL_SEED_RAD})
    theta = np.abs(np.asarray(run.x)[:, 3])
    tail = run.t >= run.t[-1] - TAIL_S
    out = {"peak_roll_rad": float(theta.max()), "tail_roll_rad": float(theta[tail].max())}
    if "raised" in run.signals:
        raised = np.asarray(run.signals["raised"]) > 0.5
        rises = np.flatnonzero(~raised[:-1] & raised[1:]) + 1
        armed = run.t >= law.startup_s
        out["raised_share"] = float(np.mean(raised[armed]))
        out["raises"] = int(rises.size)
        out["largest_cusum"] = {
            w: float(np.max(np.asarray(run.signals[f"cusum_{w}"])[armed])) for w in WATCHED
        }
        by = [max(WATCHED, key=lambda w, i=i: run.signals[f"cusum_{w}"][i]) for i in rises]
        out["raises_by"] = {w: by.count(w) for w in WATCHED}
        if rises.size:
            i = int(rises[0])
            out["first_trigger_s"] = float(run.t[i])
            out["first_fired_by"] = by[0]
            out["roll_at_first_trigger_rad"] = float(theta[i])
        else:
            out["first_trigger_s"], out["first_fired_by"] = None, None
            out["roll_at_first_trigger_rad"] = None
    return out


def recheck(params: CabParams, chart, law) -> list[dict]:
    """Every point ``chart`` (a closed-loop chart of ``law``) calls unstable, judged again
    by the Lyapunov pair :data:`RECHECK_PERTURBATION` apart: the amplitude [m], the
    frequency [Hz] as analysed, both growth rates [1/s]."""
    out = []
    for i, j in zip(*np.nonzero(chart.unstable), strict=True):
        sine = Sine(
            amplitude_m=float(chart.amplitudes_m[i]),
            frequency_hz=float(chart.analysed_frequencies_hz[j]),
            pattern="heave",
        )
        again = stability(
            params, sine, law=law, method="lyapunov", perturbation=RECHECK_PERTURBATION
        )
        out.append(
            {
                "row": int(i),
                "column": int(j),
                "amplitude_m": sine.amplitude_m,
                "frequency_hz": sine.frequency_hz,
                "growth_rate_per_s": float(chart.growth_rate_per_s[i, j]),
                "growth_rate_smaller_perturbation_per_s": again.growth_rate_per_s,
            }
        )
    return out


def field(runs: list[list[dict]], key: str) -> np.ndarray:
    """``key`` of every run as an (amplitudes, frequencies) array (None as NaN)."""
    return np.array([[np.nan if r[key] is None else r[key] for r in row] for row in runs])


def draw_decisions(ax, f: np.ndarray, a: np.ndarray, runs: list[list[dict]]) -> None:
    """The triggered law's decisions over its chart: a circle sized by the share of time
    k_z was raised (filled: the roll's CUSUM fired first; open: the pitch's), a dot where
    the detector never fired."""
    share = field(runs, "raised_share")
    first = np.array([[r["first_fired_by"] for r in row] for row in runs], dtype=object)
    ff, aa = np.meshgrid(f, 1e3 * a)
    never = share == 0
    ax.scatter(ff[never], aa[never], marker=".", color="0.2", s=8, label="detector never fired")
    for who, face in (("lateral_roll", "k"), ("longitudinal_pitch", "none")):
        cells = (first == who) & ~never
        if cells.any():
            ax.scatter(
                ff[cells], aa[cells], s=20 + 180 * share[cells], facecolors=face,
                edgecolors="k", linewidths=1.0,
                label=f"raised (size: share of time), {who.replace('_', '-')} fired first",
            )  # fmt: skip


def latch_states(params: CabParams, chart, points) -> list[dict]:
    """The triggered law's latch at the end of the Lyapunov pair of each of ``points``
    (``(row, column)`` of ``chart``): raised or not and the time since its last switch [s]
    (a latch that switched within the pair's periods was cycling while it ran)."""
    law = laws()["triggered"]
    out = []
    for i, j in points:
        sine = Sine(
            amplitude_m=float(chart.amplitudes_m[i]),
            frequency_hz=float(chart.analysed_frequencies_hz[j]),
            pattern="heave",
        )
        s = stability(params, sine, law=law, method="lyapunov")
        state = dict(zip(s.state_names, np.delete(s.lyapunov.state, 16), strict=True))
        out.append(
            {
                "amplitude_m": sine.amplitude_m,
                "frequency_hz": sine.frequency_hz,
                "growth_rate_per_s": s.growth_rate_per_s,
                "raised": bool(state["raised"] > 0.5),
                "time_since_switch_s": float(state["time_since_switch"]),
                "pair_s": float(s.period_s * LYAPUNOV_PERIODS),
            }
        )
    return out


def _span(values: np.ndarray) -> list[float] | None:
    """``[least, largest]`` of the finite ``values``, None if there are none."""
    values = values[np.isfinite(values)]
    return [float(values.min()), float(values.max())] if values.size else None


def decision_summary(f, a, trig, soft, unstable_soft, chart) -> dict:
    """What the triggered law's detector did over the chart: where it fired against where
    k_min is unstable, which subsystem fired it first, how late (time, roll), and where the
    runs' roll was suppressed (left below 1e-3 of k_min's over the last :data:`TAIL_S`)."""
    share = field(trig, "raised_share")
    fired = share > 0
    by = np.array([[r["first_fired_by"] for r in row] for row in trig], dtype=object)
    roll_first, pitch_first = by == "lateral_roll", by == "longitudinal_pitch"
    ratio = field(trig, "tail_roll_rad") / field(soft, "tail_roll_rad")
    suppressed = unstable_soft & (ratio < 1e-3)
    peak = field(trig, "peak_roll_rad") / field(soft, "peak_roll_rad")
    left = [
        {
            "amplitude_m": float(a[i]),
            "frequency_hz": float(f[j]),
            "raised_share": trig[i][j]["raised_share"],
            "first_fired_by": trig[i][j]["first_fired_by"],
            "tail_roll_rad": trig[i][j]["tail_roll_rad"],
            "tail_roll_soft_rad": soft[i][j]["tail_roll_rad"],
        }
        for i, j in zip(*np.nonzero(unstable_soft & ~suppressed), strict=True)
    ]
    return {
        "soft_unstable_points": int(unstable_soft.sum()),
        "fired_points": int(fired.sum()),
        "fired_where_soft_unstable": int((fired & unstable_soft).sum()),
        "fired_where_soft_stable": int((fired & ~unstable_soft).sum()),
        "roll_first_points": int(roll_first.sum()),
        "pitch_first_points": int(pitch_first.sum()),
        "pitch_first_where_soft_stable": int((pitch_first & ~unstable_soft).sum()),
        "suppressed_points": int(suppressed.sum()),
        "not_suppressed": left,
        "roll_at_first_trigger_rad": _span(
            np.where(roll_first, field(trig, "roll_at_first_trigger_rad"), np.nan)
        ),
        "first_trigger_s_roll_first": _span(
            np.where(roll_first, field(trig, "first_trigger_s"), np.nan)
        ),
        "first_trigger_s_pitch_first": _span(
            np.where(pitch_first, field(trig, "first_trigger_s"), np.nan)
        ),
        "peak_roll_over_soft_where_soft_unstable": _span(np.where(unstable_soft, peak, np.nan)),
        "raised_share_where_soft_stable": _span(np.where(fired & ~unstable_soft, share, np.nan)),
        "raises_where_soft_stable": _span(
            np.where(fired & ~unstable_soft, field(trig, "raises"), np.nan)
        ),
        "chart_unstable_where_soft_unstable": int((chart.unstable & unstable_soft).sum()),
        "chart_unstable_where_soft_stable": int((chart.unstable & ~unstable_soft).sum()),
    }


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="out/closed_loop_charts", help="output folder")
    parser.add_argument("--quick", action="store_true", help="a 2 x 2 grid")
    args = parser.parse_args(argv)
    params = CabParams.default()
    f, a = grid(args.quick)
    sc = scenario("parametric_roll", params)
    point = (sc.excitation.frequency_hz, sc.excitation.amplitude_m)
    charts, seconds = {}, {}
    for name, damping in FIXED.items():
        t0 = time.perf_counter()
        charts[name] = stability_chart(params, "heave", f, a, damping)
        seconds[name] = time.perf_counter() - t0
        print(f"{name}: {int(charts[name].unstable.sum())} unstable, {seconds[name]:.1f} s")
    rechecked = {}
    for name, law in laws().items():
        t0 = time.perf_counter()
        charts[name] = stability_chart(params, "heave", f, a, law=law, method="lyapunov")
        seconds[name] = time.perf_counter() - t0
        t0 = time.perf_counter()
        rechecked[name] = recheck(params, charts[name], law)
        seconds[f"{name}_recheck"] = time.perf_counter() - t0
        held = sum(r["growth_rate_smaller_perturbation_per_s"] > 0 for r in rechecked[name])
        print(
            f"{name}: {int(charts[name].unstable.sum())} unstable ({held} at the smaller "
            f"perturbation too), {seconds[name]:.1f} s"
        )
    t0 = time.perf_counter()
    runs = {
        name: [[decision_run(params, law, float(ai), float(fj)) for fj in f] for ai in a]
        for name, law in (("triggered", LyapunovTriggered()), ("soft", PassiveSoft()))
    }
    seconds["decision_runs"] = time.perf_counter() - t0
    print(f"decision runs: {seconds['decision_runs']:.1f} s")

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    fig = Figure(figsize=(19, 12.5), layout="constrained")
    for ax, (name, chart) in zip(fig.subplots(2, 3).ravel(), charts.items(), strict=True):
        chart.plot(ax=ax, point=point)
        if name == "triggered":
            draw_decisions(ax, f, a, runs["triggered"])
        gone = [
            r for r in rechecked.get(name, ()) if r["growth_rate_smaller_perturbation_per_s"] < 0
        ]
        if gone:
            ax.scatter(
                [f[r["column"]] for r in gone], [1e3 * a[r["row"]] for r in gone], marker="X",
                s=60, color="w", edgecolors="k",
                label=f"stable at {RECHECK_PERTURBATION:g} apart ({len(gone)})",
            )  # fmt: skip
        if name == "triggered" or gone:
            ax.legend(loc="upper left", bbox_to_anchor=(0.0, -0.12), fontsize=7, ncols=2)
        how = "open loop, AD" if name in FIXED else "closed loop, Lyapunov pair"
        ax.set_title(
            f"{TITLES[name]}\n{int(chart.unstable.sum())} of {chart.unstable.size} unstable "
            f"({how})",
            fontsize=10,
        )
    fig.suptitle(
        "Default cab, frame heave: growth rate of a small disturbance [1/s] "
        "(black line: zero growth, ★ the parametric-roll scenario)"
    )
    fig.savefig(out / "closed_loop_charts.png", dpi=90)

    trig, soft = runs["triggered"], runs["soft"]
    fig = Figure(figsize=(18, 5.5), layout="constrained")
    axes = fig.subplots(1, 3)
    panels = (
        ("share of time k_z raised after the start-up hold [-]", field(trig, "raised_share"),
         {"vmin": 0.0, "vmax": 1.0, "cmap": "viridis"}),
        ("first trigger time [s]", field(trig, "first_trigger_s"),
         {"vmin": 0.0, "cmap": "viridis"}),
        (f"roll left over the last {TAIL_S:g} s, triggered / k_min [-]",
         field(trig, "tail_roll_rad") / field(soft, "tail_roll_rad"),
         {"norm": LogNorm(1e-16, 10.0), "cmap": "magma"}),
    )  # fmt: skip
    for k, (ax, (label, values, style)) in enumerate(zip(axes, panels, strict=True)):
        mesh = ax.pcolormesh(f, 1e3 * a, values, shading="nearest", **style)
        if k == 0:  # which subsystem's CUSUM fired first: R roll, P pitch
            for i, row in enumerate(trig):
                for j, r in enumerate(row):
                    if r["first_fired_by"]:
                        ax.text(f[j], 1e3 * a[i], LETTERS[r["first_fired_by"]],
                                ha="center", va="center", fontsize=8, color="w")  # fmt: skip
        fig.colorbar(mesh, ax=ax, label=label)
        unstable = charts["soft"].max_multiplier
        if min(unstable.shape) >= 2 and np.nanmax(unstable) > 1 > np.nanmin(unstable):
            ax.contour(f, 1e3 * a, unstable, levels=[1.0], colors="w", linewidths=1.5)
        ax.plot(point[0], 1e3 * point[1], "w*", ms=12)
        ax.set_xlabel("excitation frequency [Hz]")
        ax.set_ylabel("excitation amplitude [mm]")
        ax.set_title(label, fontsize=10)
    fig.suptitle(
        f"Lyapunov-triggered law, {RUN_S:g} s runs from a {1e3 * ROLL_SEED_RAD:g} mrad roll "
        "(white line: where k_min is unstable; blank or zero: never fired; R/P: the roll's or the "
        "pitch's CUSUM fired first)"
    )
    fig.savefig(out / "closed_loop_charts_decisions.png", dpi=90)

    unstable_soft = charts["soft"].unstable
    summary = {
        "cab": params.name,
        "quick": args.quick,
        "pattern": "heave",
        "frequencies_hz": f.tolist(),
        "amplitudes_m": a.tolist(),
        "scenario_point": {"frequency_hz": point[0], "amplitude_m": point[1]},
        "tuned_lqg": TUNED_LQG,
        "run_s": RUN_S,
        "roll_seed_rad": ROLL_SEED_RAD,
        "tail_s": TAIL_S,
        "ramp_s": RAMP_S,
        "charts": {name: chart.to_dict() for name, chart in charts.items()},
        "unstable_points": {name: int(chart.unstable.sum()) for name, chart in charts.items()},
        "no_verdict_points": {name: int(chart.no_orbit.sum()) for name, chart in charts.items()},
        "recheck_perturbation": RECHECK_PERTURBATION,
        "rechecked": rechecked,
        "runs": runs,
        "growth_rate_range_per_s": {
            name: [float(np.nanmin(c.growth_rate_per_s)), float(np.nanmax(c.growth_rate_per_s))]
            for name, c in charts.items()
        },
        "triggered": decision_summary(f, a, trig, soft, unstable_soft, charts["triggered"]),
        "triggered_latch_where_stable_and_soft_unstable": latch_states(
            params,
            charts["triggered"],
            list(zip(*np.nonzero(unstable_soft & ~charts["triggered"].unstable), strict=True)),
        ),
        "seconds": seconds,
    }
    (out / "closed_loop_charts.json").write_text(json.dumps(summary, indent=2))
    t = summary["triggered"]
    print(
        f"triggered: fired at {t['fired_points']} points, {t['fired_where_soft_unstable']} of "
        f"the {t['soft_unstable_points']} where k_min is unstable"
    )
    return summary


if __name__ == "__main__":
    main()
