"""Figures shared by the analyses: the s-plane pole map and the common style.

Figures are built with ``matplotlib.figure.Figure`` (no pyplot), so nothing ever opens a
window or needs a display; save them with ``fig.savefig(path)``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from cabctl.core.signals import AXES, MOUNT_NAMES

__all__ = [
    "MODEL_NAMES",
    "MOTION_COLOURS",
    "RUN_COLOURS",
    "damping_ratio_rays",
    "new_figure",
    "pole_map",
    "run_style",
    "simulation_figure",
]

if TYPE_CHECKING:  # matplotlib loads with the first figure, not with cabctl
    from matplotlib.figure import Figure

#: Colour of each dominant motion, used in every figure.
MOTION_COLOURS = {
    "heave": "tab:blue",
    "roll": "tab:red",
    "pitch": "tab:green",
    "yaw": "tab:purple",
    "lateral": "tab:orange",
    "longitudinal": "tab:brown",
}
#: Colours of the runs of a comparison, in order: twelve that read apart (matplotlib's
#: ten, then black and olive).
RUN_COLOURS = (
    "tab:blue",
    "tab:orange",
    "tab:green",
    "tab:red",
    "tab:purple",
    "tab:brown",
    "tab:pink",
    "tab:gray",
    "tab:olive",
    "tab:cyan",
    "black",
    "#8c6d00",
)
_RUN_LINESTYLES = ("-", "--", "-.", ":")
_MARKERS = {"general": "o", "eq10": "x"}
#: Display name of each linear model.
MODEL_NAMES = {"general": "general (with preload)", "eq10": "Eq. 10"}


def run_style(i: int) -> dict:
    """Colour and line style of the ``i``-th run of a comparison: twelve distinct colours,
    and the line style cycling over four, so neighbours differ in both (and the runs read
    apart in grey print too); beyond twelve the colours repeat with another style."""
    return {
        "color": RUN_COLOURS[i % len(RUN_COLOURS)],
        "linestyle": _RUN_LINESTYLES[(i + i // len(RUN_COLOURS)) % len(_RUN_LINESTYLES)],
    }


def new_figure(width: float = 9.0, height: float = 6.0) -> Figure:
    """A figure with the project's default size [in] and layout engine."""
    from matplotlib.figure import Figure

    return Figure(figsize=(width, height), layout="constrained")


def damping_ratio_rays(ax, ratios=(0.05, 0.1, 0.2, 0.5), radius: float = 1.0) -> None:
    """Draw lines of constant damping ratio from the origin into the left half-plane."""
    for zeta in ratios:
        angle = np.arccos(zeta)
        ax.plot(
            [0, -radius * np.cos(angle)],
            [0, radius * np.sin(angle)],
            color="0.75",
            lw=0.8,
            ls=":",
            zorder=0,
        )
        ax.annotate(
            f"ζ={zeta:g}",
            (-radius * np.cos(angle), radius * np.sin(angle)),
            color="0.5",
            fontsize=8,
            ha="right",
        )


def pole_map(*mode_sets, title: str = "Pole map", zoom_hz: float = 2.0) -> Figure:
    """s-plane map of the modes of one or more :class:`cabctl.linear.modes.ModeSet`.

    Poles with ``Im s >= 0`` are drawn, coloured by motion, marked by model, and labelled
    (first model) with frequency [Hz] and damping ratio. The right panel zooms on the
    modes below ``zoom_hz`` [Hz], where the cab's rigid-body modes on soft mounts sit.
    """
    fig = new_figure(14.0, 6.0)
    panels = fig.subplots(1, 2)
    radius = max((abs(m.pole) for ms in mode_sets for m in ms), default=1.0) * 1.05
    for ax, limit in zip(panels, (radius, 2 * np.pi * zoom_hz * 1.1), strict=True):
        damping_ratio_rays(ax, radius=limit)
        for ms in mode_sets:
            marker = _MARKERS.get(ms.model, "s")
            for m in ms:
                if abs(m.pole) > limit:
                    continue
                ax.plot(
                    m.pole.real,
                    m.pole.imag,
                    marker=marker,
                    ls="none",
                    ms=9,
                    mfc="none" if marker == "o" else None,
                    color=MOTION_COLOURS[m.motion],
                )
                if ms is mode_sets[0]:
                    ax.annotate(
                        f"{m.motion} {m.natural_frequency_hz:.2f} Hz, ζ={m.damping_ratio:.2f}",
                        (m.pole.real, m.pole.imag),
                        textcoords="offset points",
                        xytext=(6, 4),
                        fontsize=8,
                    )
        ax.axvline(0.0, color="k", lw=0.8)
        ax.set_xlim(-limit, 0.35 * limit)
        ax.set_ylim(-0.03 * limit, 1.05 * limit)
        ax.set_xlabel("Re s [1/s]")
        ax.set_ylabel("Im s [rad/s]")
        ax.grid(True, alpha=0.3)
    panels[0].set_title("all modes")
    panels[1].set_title(f"modes below {zoom_hz:g} Hz")
    for ms in mode_sets:
        panels[0].plot(
            [],
            [],
            marker=_MARKERS.get(ms.model, "s"),
            ls="none",
            color="k",
            label=MODEL_NAMES.get(ms.model, ms.model),
        )
    for motion, colour in MOTION_COLOURS.items():
        panels[0].plot([], [], marker="s", ls="none", color=colour, label=motion)
    panels[0].legend(fontsize=8, loc="upper left", ncols=2)
    fig.suptitle(title)
    return fig


def simulation_figure(result) -> Figure:
    """Angles [deg], mount strokes [mm], seat accelerations [m/s²] and k_z [kN s/m] of a
    :class:`cabctl.sim.result.SimulationResult` over time [s]."""
    fig = new_figure(11.0, 9.0)
    ax = fig.subplots(4, 1, sharex=True)
    for name, label in (("theta", "roll θ"), ("psi", "pitch ψ"), ("phi", "yaw φ")):
        ax[0].plot(result.t, np.degrees(result.outputs[name]), label=label)
    ax[0].set_ylabel("angle [deg]")
    for m in MOUNT_NAMES:
        ax[1].plot(result.t, 1e3 * result.outputs[f"stroke_{m}"], label=m.replace("_", " "))
    ax[1].set_ylabel("mount stroke [mm]")
    for a in AXES:
        ax[2].plot(result.t, result.outputs[f"seat_acceleration_{a}"], label=f"seat {a}", lw=0.8)
    ax[2].set_ylabel("seat acceleration [m/s²]")
    for i, m in enumerate(MOUNT_NAMES):
        ax[3].plot(result.t, result.k_z[:, i] / 1e3, label=m.replace("_", " "))
    ax[3].set_ylabel("k_z [kN s/m]")
    ax[3].set_xlabel("time [s]")
    for a in ax:
        a.grid(True, alpha=0.3)
        a.legend(fontsize=8, loc="upper right", ncols=4)
    fig.suptitle(f"Simulation ({result.info.get('controller', 'passive')})")
    return fig
