"""The paper's three measures side by side (Section 3.1-3.2 and the conclusions): more
damping k_z (fixed, and raised online by the Lyapunov-triggered law), progressive air
bellows instead of linear springs, and mounts farther from the centre of mass; with the
cab's anti-roll bar, the one element of the model the paper does not name.

Every measure changes one thing of the default cab at its dampers' soft end k_min (where
its parametric roll lives), and every one meets the same three excitations:

- *parametric roll*: the scenario's frame heave, 35 mm at 1.85 x the default cab's soft
  roll mode, from 1 mrad of roll;
- *heave resonance*: frame heave 10 mm at the default cab's soft heave mode, from the same
  1 mrad of roll (without it a left-right symmetric cab never rolls, stable or not);
- *road*: the scenario's ISO 8608 class C road at 60 km/h, coherent tracks.

Measured for each: the Floquet margin (``cabctl.stability``: the largest growth rate of the
periodic response [1/s], > 0 unstable) at the two sines and the worst over a band of 35 mm
heave sines (the parametric roll of a changed cab moves with its roll mode), in closed loop
for the triggered law (its Lyapunov exponent); and comfort from ``cabctl.simulate``: the
seat's ISO 2631-1 weighted acceleration a_w [m/s^2], the largest mount stroke [m] and the
peak roll [rad] on each excitation. The bellows are also run with their end stops off, to
tell the two apart.

Writes ``three_measures_margins.png`` (the growth rate over the band, every measure),
``three_measures_comfort.png`` (a_w and stroke of every measure on the three excitations)
and ``three_measures.json`` (every measure's cab, law, margins and metrics, and its change
against the default cab at k_min).

Run: ``python studies/three_measures.py [--out DIR] [--quick]``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from cabctl import CabParams, simulate, stability
from cabctl.core.errors import NoVerdictError, SimulationError
from cabctl.core.plotting import run_style
from cabctl.design.scenarios import scenario
from cabctl.design.study_spec import set_cab_values
from cabctl.excitation import Sine
from cabctl.linear.modes import coupled_modes
from controllers import LyapunovTriggered, Passive

#: The metrics of every simulation.
METRICS = ("seat_weighted_rms_m_s2", "max_mount_stroke_m", "peak_roll_rad", "k_z_raised_fraction")
#: Mount positions of the wider cab: x and y of every mount times this [-].
SPREAD = 1.2
#: Torsional stiffness of the stiffer front anti-roll bar [N m/rad] (the default's is 2 kN m/rad).
STIFF_BAR = 8000.0
#: Amplitude of the heave-resonance sine [m].
HEAVE_RESONANCE_M = 0.010
#: The excitations, by name.
EXCITATIONS = ("parametric_roll", "heave_resonance", "road")


@dataclasses.dataclass(frozen=True)
class Measure:
    """One measure: the cab, its damping (fixed or a law) and what the paper says of it.

    Attributes
    ----------
    name : str
        Short name.
    paper : str
        The paper's recommendation it stands for.
    params : CabParams
        The cab.
    damping : str
        ``"k_min"``, ``"own"`` or ``"k_max"`` (fixed dampers), or ``"triggered"``.
    bump_stops : bool
        End stops modelled.
    """

    name: str
    paper: str
    params: CabParams
    damping: str = "k_min"
    bump_stops: bool = True

    def k_z(self) -> tuple[float, ...] | None:
        """The fixed k_z of each mount [N s/m], or None for the triggered law."""
        p = self.params
        values = {
            "k_min": p.damping_min,
            "own": np.array([m.damping for m in p.mounts]),
            "k_max": p.damping_max,
        }.get(self.damping)
        return None if values is None else tuple(float(v) for v in values)

    def law(self):
        """The control law of its simulations."""
        k = self.k_z()
        return LyapunovTriggered() if k is None else Passive(k_z=k)


def wider(params: CabParams, factor: float) -> CabParams:
    """``params`` with every mount's x and y position times ``factor`` (the swept names of
    the design studies, :func:`cabctl.design.study_spec.set_cab_values`)."""
    values = {
        "mounts.front.position.x": factor * params.mounts[0].position[0],
        "mounts.rear.position.x": factor * abs(params.mounts[2].position[0]),
        "mounts.front.position.y": factor * params.mounts[0].position[1],
        "mounts.rear.position.y": factor * params.mounts[2].position[1],
    }
    cab = set_cab_values(params, values)
    return dataclasses.replace(cab, name=f"{params.name}, mounts x{factor:g}")


def measures(base: CabParams) -> list[Measure]:
    """The measures, the default cab at k_min first (the reference)."""
    (bar,) = base.anti_roll_bars
    stiff = dataclasses.replace(bar, torsional_stiffness=STIFF_BAR)
    return [
        Measure("default, k_min", "reference (the semi-active calm setting)", base),
        Measure("k_z raised: own dampers", "(a) more damping k_z", base, "own"),
        Measure("k_z raised: k_max", "(a) more damping k_z", base, "k_max"),
        Measure("k_z raised when triggered", "(a) raise k_z when unstable, online", base,
                "triggered"),
        Measure("linear springs (no bellows)", "(b) bellows, not linear springs: the opposite",
                base.with_linear_springs()),
        Measure("bellows, end stops off", "(b) what the bellows do without the stops", base,
                bump_stops=False),
        Measure(f"mounts x{SPREAD:g} (x and y)", "(c) mounts farther from the centre of mass",
                wider(base, SPREAD)),
        Measure("no anti-roll bar", "not in the paper", dataclasses.replace(
            base, anti_roll_bars=(), name="default, no bar")),
        Measure(f"anti-roll bar x{STIFF_BAR / bar.torsional_stiffness:g}", "not in the paper",
                dataclasses.replace(base, anti_roll_bars=(stiff,), name="default, stiff bar")),
    ]  # fmt: skip


def excitations(base: CabParams, quick: bool) -> dict[str, dict]:
    """The three excitations: the frame motion, horizon [s], initial state and, for the
    sines, the steady sine the Floquet analysis takes."""
    pr = scenario("parametric_roll", base)
    road = scenario("random_road", base)
    soft = base.with_damping(base.damping_min)
    f_heave = coupled_modes(soft).by_motion("heave").damped_frequency_hz
    heave = Sine(amplitude_m=HEAVE_RESONANCE_M, frequency_hz=f_heave, pattern="heave", ramp_s=2.0)
    t_end = 12.0 if quick else 30.0
    return {
        "parametric_roll": {"excitation": pr.excitation, "t_end": t_end, "x0": pr.x0},
        "heave_resonance": {"excitation": heave, "t_end": t_end, "x0": dict(pr.x0)},
        "road": {"excitation": road.excitation, "t_end": t_end, "x0": {}},
    }


def steady(sine: Sine) -> Sine:
    """The sine without its ramp (the Floquet analysis's)."""
    return dataclasses.replace(sine, ramp_s=0.0)


def margin(measure: Measure, sine: Sine) -> dict:
    """The Floquet verdict of ``measure`` on ``sine``: growth rate [1/s], motion, method."""
    try:
        if measure.damping == "triggered":
            result = stability(
                measure.params, sine, law=measure.law(), bump_stops=measure.bump_stops
            )
        else:
            result = stability(
                measure.params, sine, measure.k_z(), bump_stops=measure.bump_stops,
                parametric=True,
            )  # fmt: skip
    except NoVerdictError as exc:
        return {"growth_rate_per_s": None, "no_verdict": str(exc)}
    return {
        "growth_rate_per_s": result.growth_rate_per_s,
        "critical_motion": result.motion,
        "critical_kind": result.kind,
        "method": getattr(result, "method", "ad"),
    }


def run(measure: Measure, case: dict) -> dict:
    """The metrics of one simulation (or why it failed)."""
    try:
        result = simulate(
            measure.params, case["excitation"], measure.law(), t_end=case["t_end"],
            x0=case["x0"], bump_stops=measure.bump_stops,
        )  # fmt: skip
    except SimulationError as exc:
        return {"failed": str(exc).splitlines()[0]}
    return {k: float(v) for k, v in result.metrics(list(METRICS)).items()}


def worst(values) -> float | None:
    """The largest growth rate of a band [1/s] (None where a point has no verdict)."""
    numbers = [v for v in values if v is not None]
    return max(numbers) if numbers else None


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="out/three_measures", help="output folder")
    parser.add_argument(
        "--quick", action="store_true", help="three measures, a two-point band, 12 s runs"
    )
    args = parser.parse_args(argv)
    base = CabParams.default()
    cases = excitations(base, args.quick)
    chosen = measures(base)
    if args.quick:
        chosen = [chosen[0], chosen[2], chosen[6]]
        band_hz = np.array([1.1, 1.3])
    else:
        band_hz = np.round(np.arange(0.8, 2.001, 0.15), 3)
    band_amplitude = cases["parametric_roll"]["excitation"].amplitude_m
    t_start = time.perf_counter()
    results: dict[str, dict] = {}
    for measure in chosen:
        t0 = time.perf_counter()
        soft = measure.params.with_damping(measure.params.damping_min)
        entry = {
            "paper": measure.paper,
            "cab": measure.params.name,
            "damping": measure.damping,
            "k_z_n_s_m": measure.k_z(),
            "bump_stops": measure.bump_stops,
            "roll_mode_hz": coupled_modes(soft).by_motion("roll").damped_frequency_hz,
            "floquet": {
                name: margin(measure, steady(cases[name]["excitation"]))
                for name in ("parametric_roll", "heave_resonance")
            },
        }
        band = [
            margin(measure, Sine(amplitude_m=band_amplitude, frequency_hz=float(f)))[
                "growth_rate_per_s"
            ]
            for f in band_hz
        ]
        entry["band_growth_rate_per_s"] = band
        entry["band_worst_growth_rate_per_s"] = worst(band)
        entry["runs"] = {name: run(measure, case) for name, case in cases.items()}
        entry["seconds"] = time.perf_counter() - t0
        results[measure.name] = entry
        g = entry["floquet"]["parametric_roll"]["growth_rate_per_s"]
        road = entry["runs"]["road"]
        print(
            f"{measure.name:<30} growth {'none' if g is None else f'{g:+.3f}'} 1/s"
            f" (band worst {fmt(entry['band_worst_growth_rate_per_s'])}), road a_w"
            f" {road.get('seat_weighted_rms_m_s2', float('nan')):.3f} m/s^2,"
            f" {entry['seconds']:.0f} s"
        )
    reference = results[chosen[0].name]
    for entry in results.values():
        entry["against_reference"] = changes(entry, reference)

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    plot_margins(out / "three_measures_margins.png", results, band_hz, band_amplitude)
    plot_comfort(out / "three_measures_comfort.png", results)
    summary = {
        "cab": base.name,
        "quick": args.quick,
        "excitations": {
            name: {
                "excitation": case["excitation"].to_spec(),
                "t_end_s": case["t_end"],
                "x0": case["x0"],
            }
            for name, case in cases.items()
        },
        "band_hz": band_hz.tolist(),
        "band_amplitude_m": band_amplitude,
        "spread": SPREAD,
        "stiff_bar_n_m_rad": STIFF_BAR,
        "seconds": time.perf_counter() - t_start,
        "measures": results,
    }
    (out / "three_measures.json").write_text(json.dumps(summary, indent=2))
    return summary


def fmt(value) -> str:
    """A growth rate for the console."""
    return "none" if value is None else f"{value:+.3f}"


def changes(entry: dict, reference: dict) -> dict:
    """Each excitation's a_w and stroke change against the reference [%] and whether the
    parametric roll is cured (the band's worst growth rate below zero)."""
    out = {}
    for name in EXCITATIONS:
        mine, ref = entry["runs"][name], reference["runs"][name]
        for key in ("seat_weighted_rms_m_s2", "max_mount_stroke_m"):
            if key in mine and key in ref:
                out[f"{name}_{key}_percent"] = 100.0 * (mine[key] / ref[key] - 1.0)
    band = entry["band_worst_growth_rate_per_s"]
    out["parametric_roll_cured"] = band is not None and band < 0.0
    return out


def plot_margins(path: Path, results: dict, band_hz, amplitude_m: float) -> None:
    """The Floquet growth rate over the band of heave sines, every measure."""
    fig = Figure(figsize=(9, 5.5), layout="constrained")
    ax = fig.subplots()
    for i, (name, entry) in enumerate(results.items()):
        values = np.array(
            [np.nan if v is None else v for v in entry["band_growth_rate_per_s"]], dtype=float
        )
        style = run_style(i)
        ax.plot(band_hz, values, marker="o", ms=4, label=name, **style)
    ax.axhline(0.0, color="black", lw=0.6)
    ax.set_xlabel("frame heave frequency [Hz]")
    ax.set_ylabel("largest Floquet growth rate [1/s] (> 0: unstable)")
    ax.set_title(f"Floquet margin under {1e3 * amplitude_m:g} mm of frame heave")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, ncols=2)
    fig.savefig(path, dpi=100)


def plot_comfort(path: Path, results: dict) -> None:
    """a_w and the largest stroke of every measure on the three excitations."""
    fig = Figure(figsize=(12, 5.5), layout="constrained")
    axes = fig.subplots(1, 2)
    names = list(results)
    width = 0.8 / len(EXCITATIONS)
    for ax, (key, label, scale) in zip(
        axes,
        (
            ("seat_weighted_rms_m_s2", "seat a_w, ISO 2631-1 [m/s²]", 1.0),
            ("max_mount_stroke_m", "largest mount stroke [mm]", 1e3),
        ),
        strict=True,
    ):
        for j, exc in enumerate(EXCITATIONS):
            values = [scale * results[n]["runs"][exc].get(key, np.nan) for n in names]
            ax.barh(np.arange(len(names)) + (j - 1) * width, values, height=width,
                    label=exc.replace("_", " "))  # fmt: skip
        ax.set_yticks(np.arange(len(names)), names, fontsize=8)
        ax.invert_yaxis()
        ax.set_xlabel(label)
        ax.grid(True, axis="x", alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle("Comfort and stroke of each measure (a missing bar: the run left the mount)")
    fig.savefig(path, dpi=100)


if __name__ == "__main__":
    main()
