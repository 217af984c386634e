"""Table 1 against the truth: which of the paper's adverse frequency ratios make the cab's
oscillations unstable (Floquet), which only make it resonate, which are harmless, and which
Floquet instabilities at the same excitation frequencies the table misses.

The screening is :func:`cabctl.linear.adverse_ratios` with the truck under the cab
(``TruckParams.default(cab)``, a 6x4): its sources are the chassis modes (sprung-mass
bounce, pitch and roll, frame torsion and bending, axle hop and tramp) and, at a speed, the
wheel-passing frequencies ``v / d`` of every pair of axles ``d`` apart. Each source becomes
a steady frame sine at the four cab mounts, its direction and size the truck's own: one
third-octave band of an isotropic ISO 8608 road around the source frequency (class C,
average, and D, poor; the band's power as a sine of equal power) driven through the
truck's linear chassis (:func:`cabctl.excitation.chassis.track_transfer`): for a vertical
source (bounce, pitch, bending, hop, wheel-passing) the band's common part, the two tracks
in phase, for a roll-type one (sprung-mass roll, frame torsion, axle tramp) its
differential part, the tracks in antiphase (the tracks' coherence sets the split,
:func:`cabctl.excitation.road.isotropic_coherence`, tracks 2 m apart); the amplitude and
phase of the frame at each mount are those of that road harmonic. Its verdict, from the
Floquet analysis of the cab's periodic response (:func:`cabctl.stability`), is

- ``unstable``: growth rate > 0 (or no periodic response of the forcing period at all),
  confirmed after :data:`CHECK_SETTLE_PERIODS` periods of settling from rest;
- ``resonant``: stable, but the largest mount stroke of the periodic response is at least
  :data:`RESONANT_STROKE_RATIO` times the largest frame amplitude (a cab that follows the
  frame strokes about nothing, one isolated from it about the frame's amplitude);
- ``harmless``: stable and not resonant.

Two cabs: the default cab (air bellows, end stops, bar and rod) and the paper's symmetric
layout (``CabParams.symmetric()``: four equal linear mounts, Eq. 10's cab), each at the
dampers' soft end k_min (the semi-active calm setting) and at its own passive dampers; the
speed from 20 to 90 km/h. Besides the sources, a frequency grid (the same road bands, both
track patterns, k_min) shows where the cab is Floquet-unstable at all, flagged by Table 1
or not.

Writes ``table1_map.png`` (speed against excitation frequency: every source at every speed,
marked by its verdict, filled where Table 1 flags it; the grid's growth rate behind),
``table1_growth.png`` (the grid's largest growth rate over frequency, per speed) and
``table1.json`` (per cab, speed, source and road class: the flags, the sine, the verdict and
its numbers; the grid).

Run: ``python studies/table1.py [--out DIR] [--quick]``.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np
from matplotlib.colors import TwoSlopeNorm
from matplotlib.figure import Figure

from cabctl import CabParams, stability
from cabctl.cab.truck import TruckParams
from cabctl.core.errors import NoVerdictError
from cabctl.core.signals import MOUNT_NAMES
from cabctl.excitation import Sine
from cabctl.excitation.chassis import chassis_matrices, track_transfer
from cabctl.excitation.road import DEFAULT_TRACK_M, iso8608_psd, isotropic_coherence
from cabctl.floquet import RESPONSE_ROWS
from cabctl.floquet.cab_period_map import (
    CHUNK_STEPS,
    forcing_parameters,
    output_chunk,
    run_outputs,
    steps_for,
)
from cabctl.linear import ExcitationSource, adverse_ratios, chassis_sources, coupled_modes

#: Relative width of a one-third-octave band, ``2^(1/6) - 2^(-1/6)`` [-].
THIRD_OCTAVE = 2.0 ** (1 / 6) - 2.0 ** (-1 / 6)
#: Sources whose road input is the two tracks in antiphase (a roll-type frame input).
ROLL_TYPE = ("roll", "torsion", "tramp")
#: Largest mount stroke over the largest frame amplitude from which a stable response counts
#: as resonant [-].
RESONANT_STROKE_RATIO = 2.0
#: The frequency grid above the cab's rigid-body modes [Hz] (full run; below 2.4 Hz it is
#: 0.15 Hz apart from 0.6 Hz): the chassis's torsion, bending, hop and tramp.
GRID_ABOVE_HZ = (3.0, 4.0, 5.2, 6.5, 8.5, 10.5, 12.5)
#: Forcing periods an unstable verdict is checked with [-]: the cab settles this long from
#: rest before the orbit search (the default settles until the slowest linear mode's
#: transient has gone, which can leave it near the unstable middle orbit of a bent-over
#: resonance); the longer settling's verdict stands.
CHECK_SETTLE_PERIODS = 300
#: The verdicts, and how the map marks them.
VERDICTS = {
    "unstable": ("X", "tab:red"),
    "resonant": ("^", "tab:orange"),
    "harmless": ("o", "tab:green"),
}


def road_amplitude(
    frequency_hz: float, speed_m_s: float, road_class: str, antiphase: bool = False
) -> float:
    """Amplitude [m] on each track of the sine carrying the power of one third-octave band
    of an isotropic ISO 8608 road around ``frequency_hz`` [Hz] at ``speed_m_s`` [m/s]: of
    its common part (the tracks' mean, PSD ``Gd (1 + gamma) / 2``) or, ``antiphase``, of
    its differential part (half their difference, ``Gd (1 - gamma) / 2``), ``gamma`` the
    coherence of tracks :data:`~cabctl.excitation.road.DEFAULT_TRACK_M` apart: ``sqrt(2 S n
    b)``, ``n = f / v`` [cycles/m], ``b`` :data:`THIRD_OCTAVE`."""
    n = frequency_hz / speed_m_s
    gamma = float(isotropic_coherence(n, DEFAULT_TRACK_M))
    share = 0.5 * (1.0 - gamma) if antiphase else 0.5 * (1.0 + gamma)
    return math.sqrt(2.0 * float(iso8608_psd(n, road_class)) * share * n * THIRD_OCTAVE)


def is_roll_type(source_name: str) -> bool:
    """Whether a source drives the frame in antiphase across the track."""
    return any(word in source_name for word in ROLL_TYPE)


def road_sine(truck, chassis, frequency_hz, speed_m_s, road_class, antiphase) -> Sine:
    """The frame sine at the cab mounts of one road band through the truck's chassis:
    per-mount amplitude [m] and phase [rad] of the frame height for the band's common
    harmonic on both tracks or (``antiphase``) its differential one, left against right
    (:func:`road_amplitude`)."""
    n = np.array([frequency_hz / speed_m_s])
    transfer = track_transfer(truck, chassis, n, speed_m_s)[0]  # (4 mounts, 2 tracks)
    mounts = transfer[:, 0] - transfer[:, 1] if antiphase else transfer[:, 0] + transfer[:, 1]
    a = road_amplitude(frequency_hz, speed_m_s, road_class, antiphase)
    return Sine.per_mount(a * np.abs(mounts), np.angle(mounts), frequency_hz)


def orbit_stroke(params: CabParams, verdict) -> float:
    """Largest mount stroke amplitude [m] along the periodic orbit of a Floquet verdict."""
    sine = verdict.excitation
    period = 1.0 / sine.frequency_hz
    calls = math.ceil(steps_for(period) / CHUNK_STEPS)
    chunk = output_chunk(params, sine.axis, True)
    p = forcing_parameters(sine, verdict.damping)
    _, rows = run_outputs(chunk, calls, verdict.orbit.x0, period / (calls * CHUNK_STEPS), p)
    amplitude = 0.5 * (rows.max(axis=1) - rows.min(axis=1))
    return float(max(amplitude[RESPONSE_ROWS.index(f"stroke_{m}")] for m in MOUNT_NAMES))


def judge(params: CabParams, sine: Sine, damping) -> dict:
    """The Floquet verdict on ``sine`` at ``damping`` (module docstring) and its numbers."""
    frame = float(np.max(np.abs(sine.amplitudes)))
    first = None
    try:
        result = stability(params, sine, damping)
        if not result.stable:
            first = result.growth_rate_per_s
            result = stability(params, sine, damping, settle_periods=CHECK_SETTLE_PERIODS)
    except NoVerdictError as exc:
        reason = getattr(exc.reason, "kind", None) or str(exc)
        return {"verdict": "unstable", "growth_rate_per_s": None, "no_periodic_response": reason}
    stroke = orbit_stroke(params, result)
    ratio = stroke / frame if frame > 0 else 0.0
    if not result.stable:
        verdict = "unstable"
    elif ratio >= RESONANT_STROKE_RATIO:
        verdict = "resonant"
    else:
        verdict = "harmless"
    return {
        "verdict": verdict,
        "growth_rate_per_s": result.growth_rate_per_s,
        "critical_motion": result.motion,
        "critical_kind": result.kind,
        "largest_stroke_m": stroke,
        "stroke_ratio": ratio,
        "into_stops": stroke > min(m.bump_stop.clearance for m in params.mounts),
        "settle_periods": result.settle_periods,
        "first_search_growth_rate_per_s": first,
    }


def flags(params: CabParams, truck, speed_m_s: float) -> dict[str, list[dict]]:
    """Table 1's flags at a speed: source name -> the relations that hold for it."""
    out: dict[str, list[dict]] = {}
    for m in adverse_ratios(params, truck=truck, speed_m_s=speed_m_s).matches:
        if m.source is not None:
            out.setdefault(m.source, []).append(
                {"relation": m.relation, "kind": m.kind, "detuning_percent": m.detuning_percent}
            )
    return out


def grid_flagged(params: CabParams, frequency_hz: float) -> list[str]:
    """The Table 1 relations (external and parametric) that hold at an excitation
    frequency."""
    ratios = adverse_ratios(params, sources=[ExcitationSource("grid", frequency_hz)])
    return sorted({m.relation for m in ratios.matches if m.source is not None})


def cabs() -> dict[str, CabParams]:
    """The two cabs: the default and the paper's symmetric layout."""
    return {"default": CabParams.default(), "paper": CabParams.symmetric()}


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="out/table1", help="output folder")
    parser.add_argument(
        "--quick", action="store_true", help="two speeds, class C, k_min, a coarse grid"
    )
    args = parser.parse_args(argv)
    if args.quick:
        speeds_kmh, classes, dampings = (40.0, 80.0), ("C",), ("k_min",)
        grid_hz = np.array([1.0, 1.4, 5.0])
    else:
        speeds_kmh = tuple(float(v) for v in np.arange(20.0, 90.1, 10.0))
        classes, dampings = ("C", "D"), ("k_min", "own")
        grid_hz = np.concatenate([np.arange(0.6, 2.41, 0.15), GRID_ABOVE_HZ])
    damping_of = {"k_min": "soft", "own": None}
    t_start, cpu_start = time.perf_counter(), time.process_time()
    results: dict[str, dict] = {}
    for cab_name, cab in cabs().items():
        truck = TruckParams.default(cab)
        chassis = chassis_matrices(truck, cab)
        rows, grid = [], []
        for kmh in speeds_kmh:
            v = kmh / 3.6
            flagged = flags(cab, truck, v)
            for source in chassis_sources(truck, cab, v):
                antiphase = is_roll_type(source.name)
                row = {
                    "speed_kmh": kmh,
                    "source": source.name,
                    "frequency_hz": source.frequency_hz,
                    "track_pattern": "antiphase" if antiphase else "in phase",
                    "relations": flagged.get(source.name, []),
                    "flagged": source.name in flagged,
                    "cases": {},
                }
                for road_class in classes:
                    sine = road_sine(truck, chassis, source.frequency_hz, v, road_class, antiphase)
                    for damping in dampings:
                        case = judge(cab, sine, damping_of[damping])
                        case["excitation"] = sine.to_spec()
                        case["largest_frame_amplitude_m"] = float(np.max(sine.amplitudes))
                        row["cases"][f"{road_class}, {damping}"] = case
                rows.append(row)
            for road_class in classes:
                for antiphase in (False, True):
                    growth = []
                    for f in grid_hz:
                        sine = road_sine(truck, chassis, float(f), v, road_class, antiphase)
                        case = judge(cab, sine, "soft")
                        growth.append(case["growth_rate_per_s"])
                    grid.append(
                        {
                            "speed_kmh": kmh,
                            "road_class": road_class,
                            "track_pattern": "antiphase" if antiphase else "in phase",
                            "growth_rate_per_s": growth,
                        }
                    )
            print(f"{cab_name} {kmh:4.0f} km/h: {len(flagged)} sources flagged")
        summary_rows = summarise(rows, classes, dampings)
        soft = cab.with_damping(cab.damping_min)
        results[cab_name] = {
            "cab": cab.name,
            "natural_frequencies_hz": adverse_ratios(cab).to_dict()["natural_frequencies_hz"],
            "coupled_modes_k_min_hz": {
                m.motion: m.damped_frequency_hz for m in coupled_modes(soft)
            },
            "axle_x_m": {a.name: a.x for a in truck.axles},
            "sources": rows,
            "grid_hz": grid_hz.tolist(),
            "grid": grid,
            "grid_flagged": {f"{f:.4g}": grid_flagged(cab, float(f)) for f in grid_hz},
            "summary": summary_rows,
        }
        for key, s in summary_rows.items():
            print(f"  {key}: {s}")

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    plot_map(out / "table1_map.png", results, speeds_kmh, classes, grid_hz)
    plot_growth(out / "table1_growth.png", results, classes, grid_hz)
    summary = {
        "quick": args.quick,
        "speeds_kmh": list(speeds_kmh),
        "road_classes": list(classes),
        "dampings": list(dampings),
        "third_octave": THIRD_OCTAVE,
        "resonant_stroke_ratio": RESONANT_STROKE_RATIO,
        "roll_type_sources": list(ROLL_TYPE),
        "seconds": time.perf_counter() - t_start,
        "processor_seconds": time.process_time() - cpu_start,
        "cabs": results,
    }
    (out / "table1.json").write_text(json.dumps(summary, indent=2))
    return summary


def summarise(rows: list[dict], classes, dampings) -> dict:
    """Per road class and damping: how many (source, speed) points Table 1 flags, and each
    verdict's count among the flagged and among the others; the largest growth rate of
    each; the unstable points Table 1 misses."""
    out = {}
    for road_class in classes:
        for damping in dampings:
            key = f"{road_class}, {damping}"
            counts = {group: dict.fromkeys(VERDICTS, 0) for group in ("flagged", "not flagged")}
            worst = {"flagged": -math.inf, "not flagged": -math.inf}
            missed = []
            for row in rows:
                case = row["cases"][key]
                group = "flagged" if row["flagged"] else "not flagged"
                counts[group][case["verdict"]] += 1
                g = case["growth_rate_per_s"]
                worst[group] = max(worst[group], math.inf if g is None else g)
                if case["verdict"] == "unstable" and not row["flagged"]:
                    missed.append([row["source"], row["speed_kmh"]])
            out[key] = {
                "counts": counts,
                "largest_growth_rate_per_s": worst,
                "unstable_not_flagged": missed,
            }
    return out


def plot_map(path: Path, results: dict, speeds_kmh, classes, grid_hz) -> None:
    """Speed against excitation frequency per cab and road class (k_min)."""
    fig = Figure(figsize=(6.5 * len(results), 4.8 * len(classes)), layout="constrained")
    axes = fig.subplots(len(classes), len(results), squeeze=False)
    speeds = np.asarray(speeds_kmh, dtype=float)
    norm = TwoSlopeNorm(vmin=-1.0, vcenter=0.0, vmax=1.0)
    image = None
    for column, (cab_name, res) in enumerate(results.items()):
        for row_index, road_class in enumerate(classes):
            ax = axes[row_index, column]
            worst = np.full((grid_hz.size, speeds.size), np.nan)
            for g in res["grid"]:
                if g["road_class"] != road_class:
                    continue
                j = int(np.argmin(np.abs(speeds - g["speed_kmh"])))
                values = np.array([np.inf if x is None else x for x in g["growth_rate_per_s"]])
                worst[:, j] = np.fmax(worst[:, j], values)
            if speeds.size > 1:
                image = ax.pcolormesh(
                    speeds, grid_hz, np.clip(worst, -1.0, 1.0), cmap="RdBu_r", norm=norm,
                    shading="nearest", alpha=0.45,
                )  # fmt: skip
            key = f"{road_class}, k_min"
            for verdict, (marker, colour) in VERDICTS.items():
                for flagged in (True, False):
                    pts = [
                        (r["speed_kmh"], r["frequency_hz"])
                        for r in res["sources"]
                        if r["cases"][key]["verdict"] == verdict and r["flagged"] == flagged
                    ]
                    if not pts:
                        continue
                    x, y = np.array(pts).T
                    ax.scatter(
                        x, y, marker=marker, s=45, edgecolors=colour,
                        facecolors=colour if flagged else "none",
                        label=f"{verdict}, {'flagged' if flagged else 'not flagged'} by Table 1",
                    )  # fmt: skip
            ax.set_yscale("log")
            ax.set_xlabel("vehicle speed [km/h]")
            ax.set_ylabel("excitation (source) frequency [Hz]")
            ax.set_title(f"{cab_name} cab, class {road_class} road bands, k_min", fontsize=10)
            ax.grid(True, alpha=0.3, which="both")
            ax.legend(fontsize=7, loc="lower right")
    if image is not None:
        fig.colorbar(image, ax=axes, label="grid: largest Floquet growth rate [1/s] (clipped ±1)")
    fig.savefig(path, dpi=100)


def plot_growth(path: Path, results: dict, classes, grid_hz) -> None:
    """The grid's largest growth rate (both track patterns) over frequency, per speed."""
    fig = Figure(figsize=(6.5 * len(results), 4.2 * len(classes)), layout="constrained")
    axes = fig.subplots(len(classes), len(results), squeeze=False)
    for column, (cab_name, res) in enumerate(results.items()):
        for row_index, road_class in enumerate(classes):
            ax = axes[row_index, column]
            by_speed: dict[float, np.ndarray] = {}
            for g in res["grid"]:
                if g["road_class"] != road_class:
                    continue
                values = np.array([np.inf if x is None else x for x in g["growth_rate_per_s"]])
                prev = by_speed.get(g["speed_kmh"])
                by_speed[g["speed_kmh"]] = values if prev is None else np.fmax(prev, values)
            for i, (kmh, values) in enumerate(sorted(by_speed.items())):
                ax.semilogx(grid_hz, values, ".-", lw=1, color=f"C{i % 10}", label=f"{kmh:g} km/h")
            ax.axhline(0.0, color="black", lw=0.6)
            ax.set_xlabel("excitation frequency [Hz]")
            ax.set_ylabel("largest Floquet growth rate [1/s]")
            ax.set_title(f"{cab_name} cab, class {road_class} road bands, k_min", fontsize=10)
            ax.grid(True, alpha=0.3, which="both")
            ax.legend(fontsize=7, ncols=2)
    fig.savefig(path, dpi=100)


if __name__ == "__main__":
    main()
