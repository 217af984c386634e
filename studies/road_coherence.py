"""Wheel-track coherence on a class C road: independent, isotropic and identical tracks.

Simulates the default cab (passive damping, the cab's own k_z) on an ISO 8608 class C
road at 60 km/h with three models of the left/right tracks: independent
(``track_correlation=0``), the isotropic road's wavelength-dependent coherence of tracks
2 m apart (the default, :func:`cabctl.excitation.isotropic_coherence`) and identical
(``track_correlation=1``). Reports peak and r.m.s. roll [deg], r.m.s. lateral and vertical
seat acceleration [m/s^2] and the largest mount stroke [mm]; writes
``road_coherence.json``, the coherence against wavelength with the roll mode's wavelength
at that speed marked (``road_coherence_gamma.png``) and the PSD of the front frame points'
height difference, which drives the cab's roll, per case (``road_coherence_psd.png``).

Run: ``python studies/road_coherence.py [--out DIR] [--quick]`` (quick: 10 s runs instead
of 60 s).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
from scipy import signal

from cabctl import CabParams, simulate
from cabctl.core.plotting import new_figure
from cabctl.core.signals import STATES
from cabctl.excitation import (
    DEFAULT_TRACK_M,
    RoadExcitation,
    chassis_transfer,
    iso8608_psd,
    isotropic_coherence,
)
from cabctl.linear.modes import coupled_modes

SPEED_M_S = 60 / 3.6
ROAD_CLASS = "C"
SEED = 1

#: The three track models: label -> track_correlation (None: the isotropic coherence).
CASES = {
    "independent": 0.0,
    "isotropic": None,
    "identical": 1.0,
}

#: Frame-motion sample rate for the difference PSD [Hz] (a run's 1 ms record, decimated).
_PSD_FS = 50.0


def road(correlation: float | None) -> RoadExcitation:
    """The study's road with one track model."""
    return RoadExcitation(ROAD_CLASS, SPEED_M_S, seed=SEED, track_correlation=correlation)


def run_metrics(run, params: CabParams) -> dict:
    """Peak and r.m.s. roll [deg] (about the static equilibrium, the run's start), seat
    r.m.s. acceleration lateral and vertical [m/s^2], largest stroke [mm]."""
    m = run.metrics(["peak_roll_rad", "max_mount_stroke_m", "seat_rms_y_m_s2", "seat_rms_z_m_s2"])
    theta = run.x[:, STATES.index("theta")]
    return {
        "peak_roll_deg": float(np.degrees(m["peak_roll_rad"])),
        "rms_roll_deg": float(np.degrees(np.sqrt(np.mean((theta - theta[0]) ** 2)))),
        "seat_rms_y_m_s2": m["seat_rms_y_m_s2"],
        "seat_rms_z_m_s2": m["seat_rms_z_m_s2"],
        "max_stroke_mm": 1e3 * m["max_mount_stroke_m"],
    }


def frame_difference(run) -> np.ndarray:
    """Height difference front-left minus front-right frame point [m] over the run."""
    return run.frame[:, 2] - run.frame[:, 5]  # z of mounts 0 and 1 (3 axes per mount)


def difference_model(f_hz: np.ndarray, correlation: float | None, params: CabParams) -> np.ndarray:
    """Expected PSD of the front frame-point difference [m^2/Hz]: ``(2 y / b)^2 |H|^2
    2 G(n) (1 - gamma(n)) / v`` at ``n = f / v`` (``gamma`` the track coherence, ``H`` the
    primary suspension, the frame rigid between the tracks)."""
    exc = road(correlation)
    n = f_hz / SPEED_M_S
    gamma = (
        isotropic_coherence(n, exc.track_m, exc.waviness) if correlation is None else correlation
    )
    y = params.positions[0, 1]
    h2 = np.abs(chassis_transfer(f_hz, exc.chassis_hz, exc.chassis_damping)) ** 2
    g = iso8608_psd(n, ROAD_CLASS, exc.waviness)
    return (2 * y / exc.track_m) ** 2 * h2 * 2 * g * (1 - gamma) / SPEED_M_S


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="out/road_coherence", help="output folder")
    parser.add_argument("--quick", action="store_true", help="10 s runs")
    args = parser.parse_args(argv)
    params = CabParams.default()
    t_end = 10.0 if args.quick else 60.0
    roll = coupled_modes(params).by_motion("roll")
    roll_wavelength = SPEED_M_S / roll.natural_frequency_hz
    gamma_roll = float(isotropic_coherence(1 / roll_wavelength, DEFAULT_TRACK_M))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    results, differences = {}, {}
    for name, correlation in CASES.items():
        exc = road(correlation)
        run = simulate(params, exc, t_end=t_end)
        results[name] = {"excitation": exc.to_spec(), **run_metrics(run, params)}
        step = max(1, round(1 / (_PSD_FS * float(run.t[1] - run.t[0]))))
        differences[name] = frame_difference(run)[::step]

    print(f"roll mode {roll.natural_frequency_hz:.3f} Hz: wavelength {roll_wavelength:.1f} m at")
    print(f"{3.6 * SPEED_M_S:g} km/h, isotropic coherence there {gamma_roll:.3f}\n")
    print(f"{'tracks':<12}{'peak roll':>11}{'rms roll':>10}{'seat y':>9}{'seat z':>9}{'stroke':>8}")
    print(f"{'':<12}{'[deg]':>11}{'[deg]':>10}{'[m/s2]':>9}{'[m/s2]':>9}{'[mm]':>8}")
    for name, r in results.items():
        print(
            f"{name:<12}{r['peak_roll_deg']:>11.3f}{r['rms_roll_deg']:>10.3f}"
            f"{r['seat_rms_y_m_s2']:>9.3f}{r['seat_rms_z_m_s2']:>9.3f}{r['max_stroke_mm']:>8.1f}"
        )

    # Coherence against wavelength, the roll mode's wavelength marked.
    wavelength = np.geomspace(0.5, 1 / 0.011, 400)
    gamma = isotropic_coherence(1 / wavelength, DEFAULT_TRACK_M)
    fig = new_figure(8.0, 4.5)
    ax = fig.subplots()
    ax.semilogx(wavelength, gamma, label=r"coherence $\gamma$")
    ax.semilogx(wavelength, gamma**2, "--", label=r"$\gamma^2$ (magnitude-squared)")
    ax.axvline(roll_wavelength, color="tab:red", ls=":")
    ax.annotate(
        f"roll mode {roll.natural_frequency_hz:.2f} Hz\nat {3.6 * SPEED_M_S:g} km/h: "
        f"{roll_wavelength:.0f} m, γ = {gamma_roll:.2f}",
        (roll_wavelength, 0.35),
        xytext=(-8, 0),
        textcoords="offset points",
        ha="right",
        fontsize=9,
    )
    ax.set_xlabel("wavelength [m]")
    ax.set_ylabel("coherence of the tracks [-]")
    ax.set_title(f"Isotropic ISO 8608 road: tracks {DEFAULT_TRACK_M:g} m apart (w = 2)")
    ax.set_ylim(0, 1.02)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.savefig(out / "road_coherence_gamma.png", dpi=100)

    # PSD of the front frame points' height difference, measured and expected.
    fig = new_figure(8.0, 4.5)
    ax = fig.subplots()
    psd_peak = {}
    for (name, correlation), color in zip(CASES.items(), ("C0", "C1", "C2"), strict=True):
        d = differences[name]
        f, pxx = signal.welch(d, fs=_PSD_FS, nperseg=min(d.size, 512))
        keep = f > 0
        psd_peak[name] = float(np.max(pxx))
        if np.any(pxx[keep] > 0):
            ax.loglog(f[keep], pxx[keep], color=color, label=f"{name} (simulated frame)")
            ax.loglog(f[keep], difference_model(f[keep], correlation, params), ":", color=color)
        else:
            ax.plot([], [], color=color, label=f"{name}: difference exactly 0")
    ax.axvline(roll.natural_frequency_hz, color="tab:red", ls=":", label="roll mode")
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("PSD of FL - FR frame height [m²/Hz]")
    ax.set_title("Front frame-point height difference (dotted: expected)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.savefig(out / "road_coherence_psd.png", dpi=100)

    summary = {
        "cab": params.name,
        "quick": args.quick,
        "t_end_s": t_end,
        "road_class": ROAD_CLASS,
        "speed_m_s": SPEED_M_S,
        "seed": SEED,
        "track_m": DEFAULT_TRACK_M,
        "roll_mode_hz": roll.natural_frequency_hz,
        "roll_wavelength_m": roll_wavelength,
        "coherence_at_roll_wavelength": gamma_roll,
        "results": results,
        "frame_difference_rms_mm": {
            k: 1e3 * float(np.sqrt(np.mean(v**2))) for k, v in differences.items()
        },
        "frame_difference_psd_peak_m2_hz": psd_peak,
    }
    (out / "road_coherence.json").write_text(json.dumps(summary, indent=2))
    return summary


if __name__ == "__main__":
    main()
