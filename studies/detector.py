"""Detector harness: the triggered law's detector measured against Floquet truth.

A labelled scenario set on the default cab. *Unstable*: frame heave inside the Floquet
unstable region at the calm damping ``k_min`` (several amplitudes and frequencies; roll
and, at 1.03 Hz / 20 mm, pitch), from a 1 mrad roll and pitch. *Stable*: ISO 8608 roads
A-D at 30-90 km/h with several seeds, bumps and a pothole, sines outside the unstable
region, forced resonances among them (heave, roll, pitch). Every label comes from
:func:`cabctl.floquet.stability` (roads and bumps have no period: stable by construction,
the cab is a passive, dissipative system under bounded input).

For each case it simulates passive soft and hard, on-off skyhook, the triggered law alone
(calm ``k_min``) and over skyhook, and reports a confusion table (detected against the
label), the detection delay in seconds and in e-folding times of the Floquet growth, the
share of time k_z was raised on stable cases after the first 3 s, the seat ISO 2631-1 a_v
and the peak angles per law, and the least time between two switches. Detector *variants*
are compared on the open-loop inputs (the calm law's V and dV/dt; a closed loop equals
the open one until the first alarm) by a numpy replay of the detector
(:func:`replay_cusum`): false-alarm rate and detection delay per variant.

Writes ``detector.json`` and the figures ``detector_cases.png``,
``detector_histories.png`` to ``--out``.

Run: ``python studies/detector.py [--out DIR] [--quick]`` (quick: 2 unstable and 2
stable cases, 12 s).
"""

from __future__ import annotations

import argparse
import json
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from cabctl import CabParams
from cabctl.core.plotting import new_figure
from cabctl.excitation import Bump, RoadExcitation, Sine
from cabctl.floquet import stability
from cabctl.linear.modes import coupled_modes
from cabctl.model.lyapunov import SUBSYSTEMS
from cabctl.sim.metrics import COMPARISON_METRICS
from cabctl.sim.simulation import simulate
from controllers import LyapunovTriggered, PassiveHard, PassiveSoft, SkyhookOnOff
from controllers.triggered import WATCHED, energy_scales

#: Control period of every run [s] (the engine's default).
PERIOD = 5e-3
#: Ramp of the sines [s]: the unstable orbit exists from its end, the delay's origin.
RAMP_S = 2.0
#: Time after which raising counts on stable cases [s].
SETTLED_S = 3.0
#: Initial perturbation of every periodic case [rad].
X0 = {"theta": 1e-3, "psi": 1e-3}


@dataclass(frozen=True)
class Case:
    """A labelled scenario."""

    name: str
    kind: str  # "parametric", "road", "bump", "sine", "resonance"
    excitation: object
    x0: dict = field(default_factory=dict)


def laws() -> dict:
    """The compared laws."""
    return {
        "passive_soft": PassiveSoft(),
        "passive_hard": PassiveHard(),
        "skyhook": SkyhookOnOff(),
        "triggered": LyapunovTriggered(),
        "triggered_over_skyhook": LyapunovTriggered(base=SkyhookOnOff()),
    }


def cases(params: CabParams, quick: bool) -> list[Case]:
    """The scenario set (labels are computed separately, :func:`label`)."""
    soft = coupled_modes(params.with_damping(params.damping_min))
    f_roll, f_pitch, f_heave = (
        soft.by_motion(m).damped_frequency_hz for m in ("roll", "pitch", "heave")
    )

    def heave(a_mm, f):
        return Sine(amplitude_m=a_mm / 1e3, frequency_hz=f, pattern="heave", ramp_s=RAMP_S)

    parametric = [(30, 1.1), (40, 1.1), (30, 1.2), (35, 1.2), (35, 1.33), (40, 1.4)]
    parametric += [(20, 1.03), (30, 1.03)]
    out = [Case(f"heave {a} mm {f} Hz", "parametric", heave(a, f), X0) for a, f in parametric]
    roads = [("A", 90, 1), ("B", 30, 1), ("B", 60, 2), ("B", 90, 3), ("C", 30, 1)]
    roads += [("C", 60, 1), ("C", 60, 2), ("C", 90, 3), ("D", 30, 1), ("D", 60, 2)]
    roads += [("D", 90, 3), ("C", 90, 4)]
    out += [
        Case(f"road {c} {v} km/h seed {s}", "road", RoadExcitation(c, v / 3.6, seed=s))
        for c, v, s in roads
    ]
    out += [
        Case(
            "bump 50 mm at 30 km/h",
            "bump",
            Bump(height_m=0.05, length_m=1.0, speed_m_s=30 / 3.6, start_s=4.0),
        ),
        Case(
            "pothole 40 mm at 60 km/h",
            "bump",
            Bump(height_m=-0.04, length_m=0.6, speed_m_s=60 / 3.6, start_s=4.0),
        ),
        Case("heave 20 mm 1.6 Hz", "sine", heave(20, 1.6), X0),
        Case("heave 10 mm 2.0 Hz", "sine", heave(10, 2.0), X0),
        Case("heave 35 mm 0.8 Hz", "sine", heave(35, 0.8), X0),
        Case(f"heave 20 mm at heave mode {f_heave:.2f} Hz", "resonance", heave(20, f_heave), X0),
        Case(
            f"torsion 3 mm at roll mode {f_roll:.2f} Hz",
            "resonance",
            Sine(amplitude_m=0.003, frequency_hz=f_roll, pattern="torsion", ramp_s=RAMP_S),
            X0,
        ),
        Case(
            f"bending 3 mm at pitch mode {f_pitch:.2f} Hz",
            "resonance",
            Sine(amplitude_m=0.003, frequency_hz=f_pitch, pattern="bending", ramp_s=RAMP_S),
            X0,
        ),
    ]
    if quick:
        keep = {"heave 35 mm 1.2 Hz", "heave 40 mm 1.4 Hz", "road C 60 km/h seed 1"}
        keep.add("bump 50 mm at 30 km/h")
        out = [c for c in out if c.name in keep]
    return out


def label(params: CabParams, case: Case) -> dict:
    """Floquet verdict at k_min for a sine; roads and bumps are stable by construction."""
    if not isinstance(case.excitation, Sine):
        return {"unstable": False, "growth_rate_per_s": None, "motion": None, "source": "input"}
    s = stability(params, replace(case.excitation, ramp_s=0.0), "soft", settle_periods=10)
    return {
        "unstable": not s.stable,
        "growth_rate_per_s": s.growth_rate_per_s,
        "motion": s.motion,
        "kind": s.kind,
        "source": "floquet",
    }


# --------------------------------------------------------------------- numpy replay
def replay_cusum(V, dV_dt, scale, window_s, drift_per_s, max_rate_per_s, startup_s, period):
    """The detector's CUSUM ``S_s`` per control step, from recorded ``V_s`` and ``dV_s/dt``
    (arrays (n, 3)) -- a numpy twin of :class:`controllers.LyapunovTriggered`'s steps 2-5.

    Returns ``(g, S)``, each (n, 3): the growth rate [1/s] and the CUSUM [-] after each step.
    """
    from scipy.signal import lfilter

    alpha = 1 - np.exp(-2 * period / window_s)

    def smooth(x):
        return lfilter([alpha], [1, -(1 - alpha)], x, axis=0)

    energy, rate = smooth(smooth(np.asarray(V))), smooth(smooth(np.asarray(dV_dt)))
    g = rate / (np.maximum(energy, 0) + np.asarray(scale))
    increment = (np.minimum(g, max_rate_per_s) - drift_per_s) * period
    S = np.zeros_like(g)
    s = np.zeros(g.shape[1])
    for k in range(len(g)):
        armed = (k + 0.5) * period >= startup_s  # as the law: the step nearest startup_s
        s = np.maximum(0, s + increment[k]) if armed else np.zeros_like(s)
        S[k] = s
    return g, S


#: Detector variants compared on the open-loop inputs: name -> (stroke fraction, drift,
#: rate cap, level, watched subsystems).
VARIANTS = {
    "tiny scale (1e-4), all subsystems, no cap": (1e-4, 0.2, np.inf, 0.9, SUBSYSTEMS),
    "scale 2 %, all subsystems, no cap": (0.02, 0.2, np.inf, 0.9, SUBSYSTEMS),
    "scale 2 %, all subsystems, cap 1/s": (0.02, 0.2, 1.0, 0.9, SUBSYSTEMS),
    "scale 2 %, roll+pitch, no cap": (0.02, 0.2, np.inf, 0.9, WATCHED),
    "chosen: scale 2 %, roll+pitch, cap 1/s, level 0.9": (0.02, 0.2, 1.0, 0.9, WATCHED),
    "chosen, level 0.5": (0.02, 0.2, 1.0, 0.5, WATCHED),
    "chosen, level 1.5": (0.02, 0.2, 1.0, 1.5, WATCHED),
    "scale 5 %, roll+pitch, cap 1/s": (0.05, 0.2, 1.0, 0.9, WATCHED),
    "chosen, drift 0.1/s": (0.02, 0.1, 1.0, 0.9, WATCHED),
    "chosen, drift 0.4/s": (0.02, 0.4, 1.0, 0.9, WATCHED),
}


def open_loop(params, case, base, t_end):
    """V and dV/dt per control step under the calm law alone (the detector never raises)."""
    law = LyapunovTriggered(base=base, alarm_level=1e9, release_level=0.0)
    r = simulate(params, case.excitation, law, t_end=t_end, x0=case.x0)
    V = np.column_stack([r.signals[f"V_{s}"][:-1:5] for s in SUBSYSTEMS])
    dV = np.column_stack([r.signals[f"dV_dt_{s}"][:-1:5] for s in SUBSYSTEMS])
    return V, dV


def variant_table(params, case_list, labels, t_end) -> dict:
    """False-alarm rate and detection delay per detector variant, open loop, calm k_min
    and calm skyhook (the unstable cases are judged at k_min, where they are labelled)."""
    window = LyapunovTriggered().window(params)
    recordings = {
        (base_name, c.name): open_loop(params, c, base, t_end)
        for base_name, base in (("k_min", None), ("skyhook", SkyhookOnOff()))
        for c in case_list
    }
    out = {}
    for name, (fraction, drift, cap, level, watch) in VARIANTS.items():
        scale = energy_scales(params, fraction)
        idx = [list(SUBSYSTEMS).index(w) for w in watch]
        row = {"delays_e_folds": [], "false_alarms": {"k_min": 0, "skyhook": 0}}
        for (base_name, case_name), (V, dV) in recordings.items():
            _, S = replay_cusum(V, dV, scale, window, drift, cap, SETTLED_S, PERIOD)
            hit = S[:, idx].max(axis=1) > level
            first = np.argmax(hit) * PERIOD if hit.any() else np.inf
            lab = labels[case_name]
            if lab["unstable"] and base_name == "k_min":
                row["delays_e_folds"].append((first - RAMP_S) * lab["growth_rate_per_s"])
            elif not lab["unstable"]:
                row["false_alarms"][base_name] += bool(hit.any())
        delays = np.array(row["delays_e_folds"])
        n_stable = sum(not lab["unstable"] for lab in labels.values())
        out[name] = {
            "detected": int(np.isfinite(delays).sum()),
            "unstable_cases": len(delays),
            "median_delay_e_folds": float(np.median(delays)) if len(delays) else None,
            "false_alarm_rate_k_min": row["false_alarms"]["k_min"] / max(n_stable, 1),
            "false_alarm_rate_skyhook": row["false_alarms"]["skyhook"] / max(n_stable, 1),
        }
    return out


# ------------------------------------------------------------------------ closed loop
def switching(t, raised):
    """Switch count and the least time between two switches [s] (inf for < 2)."""
    edges = t[1:][np.diff(raised) != 0]
    gap = float(np.diff(edges).min()) if len(edges) > 1 else float("inf")
    return len(edges), gap


def run_case(params, case, lab, t_end) -> tuple[dict, dict]:
    """Every law on one case: metrics and detector figures of merit; and the histories."""
    rows, histories = {}, {}
    for name, law in laws().items():
        r = simulate(params, case.excitation, law, t_end=t_end, x0=case.x0)
        m = r.metrics(COMPARISON_METRICS)
        row = {
            "seat_a_v_m_s2": m["seat_weighted_rms_m_s2"],
            "peak_roll_deg": float(np.degrees(m["peak_roll_rad"])),
            "peak_pitch_deg": float(np.degrees(m["peak_pitch_rad"])),
            "max_stroke_mm": 1e3 * m["max_mount_stroke_m"],
        }
        if "raised" in r.signals:
            raised = r.signals["raised"] > 0.5
            after = r.t > SETTLED_S
            first = float(r.t[np.argmax(raised)]) if raised.any() else None
            n_switch, gap = switching(r.t, raised)
            row.update(
                detected=first is not None,
                first_raise_s=first,
                raised_share_after_3s=float(raised[after].mean()),
                switches=n_switch,
                least_time_between_switches_s=gap,
            )
        histories[name] = r
        rows[name] = row
    onset = RAMP_S
    if lab["unstable"] and lab["motion"] == "roll":
        # the instability visibly begins: passive soft's roll first twice its initial value
        soft = histories["passive_soft"]
        past = (np.abs(soft.outputs["theta"]) > 2 * X0["theta"]) & (soft.t >= RAMP_S)
        onset = float(soft.t[np.argmax(past)]) if past.any() else RAMP_S
    for row in rows.values():
        if lab["unstable"] and row.get("first_raise_s") is not None:
            first = row["first_raise_s"]
            row["delay_s"] = first - RAMP_S
            row["delay_e_folds"] = (first - RAMP_S) * lab["growth_rate_per_s"]
            row["delay_from_onset_s"] = first - onset
            row["delay_from_onset_e_folds"] = (first - onset) * lab["growth_rate_per_s"]
    rows["onset_s"] = onset
    return rows, histories


def confusion(results: dict, law: str) -> dict:
    """Counts of detected / not detected per label (forced resonances apart)."""
    table = {}
    for res in results.values():
        lab = res["label"]
        group = "unstable" if lab["unstable"] else res["kind"]
        group = {"road": "stable", "bump": "stable", "sine": "stable"}.get(group, group)
        cell = table.setdefault(group, {"detected": 0, "not_detected": 0})
        cell["detected" if res["runs"][law]["detected"] else "not_detected"] += 1
    return table


def summarise(results: dict) -> dict:
    out = {}
    for law in ("triggered", "triggered_over_skyhook"):
        unstable = [r["runs"][law] for r in results.values() if r["label"]["unstable"]]
        stable = [
            r["runs"][law]
            for r in results.values()
            if not r["label"]["unstable"] and r["kind"] in ("road", "bump", "sine")
        ]
        roads = [r["runs"][law] for r in results.values() if r["kind"] == "road"]
        delays = [u.get("delay_e_folds", np.inf) for u in unstable]
        onset = [u.get("delay_from_onset_e_folds", np.inf) for u in unstable]
        gaps = [r["runs"][law]["least_time_between_switches_s"] for r in results.values()]
        out[law] = {
            "confusion": confusion(results, law),
            "median_delay_e_folds": float(np.median(delays)) if delays else None,
            "median_delay_from_onset_e_folds": float(np.median(onset)) if onset else None,
            "median_delay_s": (
                float(np.median([u.get("delay_s", np.inf) for u in unstable])) if delays else None
            ),
            "max_raised_share_roads": max((r["raised_share_after_3s"] for r in roads), default=0),
            "max_raised_share_stable": max((r["raised_share_after_3s"] for r in stable), default=0),
            "least_time_between_switches_s": min(gaps),
        }
    roads = [r["runs"] for r in results.values() if r["kind"] == "road"]
    out["road_a_v_over_skyhook"] = [
        r["triggered_over_skyhook"]["seat_a_v_m_s2"] / r["skyhook"]["seat_a_v_m_s2"] for r in roads
    ]
    return out


# ---------------------------------------------------------------------------- figures
def plot_cases(results: dict):
    """Raised share (stable) or delay (unstable) per case, both triggered laws."""
    fig = new_figure(13.0, 7.0)
    ax = fig.subplots(2, 1)
    names = list(results)
    x = np.arange(len(names))
    for offset, law, colour in (
        (-0.2, "triggered", "tab:green"),
        (0.2, "triggered_over_skyhook", "tab:purple"),
    ):
        share = [100 * results[n]["runs"][law]["raised_share_after_3s"] for n in names]
        ax[0].bar(x + offset, share, 0.4, color=colour, label=law.replace("_", " "))
        roll = [results[n]["runs"][law]["peak_roll_deg"] for n in names]
        ax[1].bar(x + offset, roll, 0.4, color=colour, label=law.replace("_", " "))
    soft = [results[n]["runs"]["passive_soft"]["peak_roll_deg"] for n in names]
    ax[1].plot(x, soft, "k_", ms=12, label="passive soft")
    for i, n in enumerate(names):
        if results[n]["label"]["unstable"]:
            for a in ax:
                a.axvspan(i - 0.5, i + 0.5, color="tab:red", alpha=0.08, lw=0)
    ax[0].axhline(5, color="k", lw=0.8, ls="--")
    ax[0].set_ylabel("k_z raised after 3 s [% time]")
    ax[1].set_ylabel("peak roll [deg]")
    ax[1].set_yscale("log")
    ax[1].set_xticks(x, names, rotation=60, ha="right", fontsize=7)
    ax[0].set_xticks(x, [""] * len(names))
    for a in ax:
        a.grid(True, axis="y", alpha=0.3)
        a.legend(fontsize=8)
    fig.suptitle("Detector harness (red band: Floquet-unstable at k_min)")
    return fig


def plot_histories(params, examples: dict):
    """Roll, the CUSUM statistic and the latch on two example cases."""
    fig = new_figure(13.0, 8.0)
    ax = fig.subplots(3, len(examples), sharex="col", squeeze=False)
    level = LyapunovTriggered().alarm_level
    for j, (title, runs) in enumerate(examples.items()):
        for name, r in runs.items():
            ax[0, j].plot(r.t, np.degrees(r.outputs["theta"]), lw=0.8, label=name)
            if "cusum" in r.signals:
                ax[1, j].plot(r.t, r.signals["cusum"], lw=0.9, label=name)
                ax[2, j].plot(r.t, r.signals["raised"], lw=0.9, label=name)
        ax[1, j].axhline(level, color="k", ls="--", lw=0.8)
        ax[0, j].set_title(title, fontsize=10)
        ax[2, j].set_xlabel("time [s]")
    ax[0, 0].set_ylabel("roll θ [deg]")
    ax[1, 0].set_ylabel("CUSUM S [-]")
    ax[2, 0].set_ylabel("raised")
    for a in ax.ravel():
        a.grid(True, alpha=0.3)
        if a.get_legend_handles_labels()[0]:
            a.legend(fontsize=7)
    return fig


def _jsonable(value):
    if isinstance(value, dict):
        return {k: _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if isinstance(value, float) and not np.isfinite(value):
        return None
    if isinstance(value, np.floating | np.integer | np.bool_):
        return _jsonable(value.item())
    return value


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="out/detector", help="output folder")
    parser.add_argument("--quick", action="store_true", help="4 cases, 12 s")
    args = parser.parse_args(argv)
    params = CabParams.default()
    t_end = 12.0 if args.quick else 30.0
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    case_list = cases(params, args.quick)
    labels = {c.name: label(params, c) for c in case_list}
    results, examples = {}, {}
    for c in case_list:
        rows, histories = run_case(params, c, labels[c.name], t_end)
        onset = rows.pop("onset_s")
        results[c.name] = {"kind": c.kind, "label": labels[c.name], "onset_s": onset, "runs": rows}
        if c.kind == "parametric" and "parametric" not in examples:
            examples["parametric"] = (c.name, histories)
        if c.kind == "road" and "road" not in examples:
            examples["road"] = (c.name, histories)
        print(c.name, {k: round(v["seat_a_v_m_s2"], 3) for k, v in rows.items()}, flush=True)
    summary = summarise(results)
    variants = variant_table(params, case_list, labels, t_end)
    doc = {
        "cab": params.name,
        "quick": args.quick,
        "t_end_s": t_end,
        "law": repr(LyapunovTriggered()),
        "summary": summary,
        "variants": variants,
        "cases": results,
    }
    (out / "detector.json").write_text(json.dumps(_jsonable(doc), indent=2))
    plot_cases(results).savefig(out / "detector_cases.png", dpi=100)
    plot_histories(params, {f"{k}: {n}": h for k, (n, h) in examples.items()}).savefig(
        out / "detector_histories.png", dpi=100
    )
    print(json.dumps(_jsonable(summary), indent=1))
    for name, v in variants.items():
        print(f"{name:55s} {v}")
    return doc


if __name__ == "__main__":
    main()
