"""The main job: does a damper law suppress the oscillation, and what does comfort pay?

:func:`compare_laws` simulates one scenario (:mod:`cabctl.design.scenarios`) with several control
laws and judges each run by its peak roll and pitch, mount stroke, ISO 2631-1 weighted seat
acceleration and vibration dose value at the driver seat (:mod:`cabctl.comfort`), and the
share of time the dampers were raised.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cabctl.cab.params import CabParams
from cabctl.core.plotting import new_figure
from cabctl.core.progress import progress_for
from cabctl.core.signals import MOUNT_NAMES
from cabctl.core.text import Column, format_table
from cabctl.design.scenarios import Scenario, as_scenario
from cabctl.sim.metrics import COMPARISON_METRICS, evaluate
from cabctl.sim.result import SimulationResult
from cabctl.sim.simulation import simulate
from controllers import LyapunovTriggered, Passive, PassiveHard, PassiveSoft, SkyhookOnOff
from controllers.spec import parse_law

__all__ = [
    "BEST_IS_LEAST",
    "TIE_TOLERANCE",
    "Comparison",
    "compare_laws",
    "default_laws",
    "run_metrics",
]


def default_laws() -> dict:
    """The six laws of ``cabctl suppress``: the cab's own passive dampers (its design
    ``damping``, the baseline a semi-active law must beat), passive soft and hard,
    Lyapunov-triggered (calm k_min), on-off skyhook, and the triggered law supervising
    skyhook."""
    return {
        "passive_design": Passive(),
        "passive_soft": PassiveSoft(),
        "passive_hard": PassiveHard(),
        "lyapunov_triggered": LyapunovTriggered(),
        "skyhook": SkyhookOnOff(),
        "triggered_over_skyhook": LyapunovTriggered(base=SkyhookOnOff()),
    }


#: The comparison metrics where less is better, with their short names in tables
#: (the share of time raised is a cost of a semi-active law, not a quality: not ranked).
BEST_IS_LEAST = {
    "peak_roll_rad": "roll",
    "peak_pitch_rad": "pitch",
    "max_mount_stroke_m": "stroke",
    "seat_weighted_rms_m_s2": "a_v",
    "vdv_m_s1_75": "VDV",
}


#: Relative difference within which two laws tie on a metric [-] (below the tables'
#: precision).
TIE_TOLERANCE = 1e-3


def run_metrics(result: SimulationResult, params: CabParams) -> dict[str, float]:
    """The :data:`cabctl.sim.metrics.COMPARISON_METRICS` of one run."""
    return evaluate(result, COMPARISON_METRICS, params)


@dataclass(frozen=True)
class Comparison:
    """Runs of several laws on one scenario.

    Attributes
    ----------
    scenario : Scenario
        What was simulated.
    results : dict
        Law name -> :class:`cabctl.sim.result.SimulationResult`.
    metrics : dict
        Law name -> :data:`cabctl.sim.metrics.COMPARISON_METRICS`.
    labels : dict
        Law name -> the law's label.
    """

    scenario: Scenario
    results: dict[str, SimulationResult]
    metrics: dict[str, dict[str, float]]
    labels: dict[str, str]

    @property
    def best(self) -> dict[str, list[str]]:
        """Metric -> the laws with its least value, for each metric of
        :data:`BEST_IS_LEAST`: the least, and any within :data:`TIE_TOLERANCE` of it (a
        supervisor that never triggered runs as its base)."""
        best = {}
        for metric in BEST_IS_LEAST:
            values = {name: m[metric] for name, m in self.metrics.items()}
            if not values:
                continue
            least = min(values.values())
            best[metric] = [n for n, v in values.items() if v <= least + TIE_TOLERANCE * abs(least)]
        return best

    def to_dict(self) -> dict:
        """JSON-ready summary: the scenario, ``runs`` with the metrics of each law, the
        laws' labels, and ``best``: the law with the least value of each metric."""
        return {
            "scenario": self.scenario.to_dict(),
            "runs": self.metrics,
            "labels": self.labels,
            "best": self.best,
        }

    def table(self) -> str:
        """Plain-text table of the metrics (:func:`cabctl.core.text.format_table`)."""
        columns = (
            Column("law", 22),
            Column("roll [deg]", 11, ">", ".3f"),
            Column("pitch [deg]", 12, ">", ".3f"),
            Column("stroke [mm]", 12, ">", ".1f"),
            Column("a_v [m/s2]", 11, ">", ".3f"),
            Column("VDV", 8, ">", ".3f"),
            Column("raised", 8, ">", ".0%"),
        )
        rows = [
            (
                name,
                np.degrees(m["peak_roll_rad"]),
                np.degrees(m["peak_pitch_rad"]),
                1e3 * m["max_mount_stroke_m"],
                m["seat_weighted_rms_m_s2"],
                m["vdv_m_s1_75"],
                m["k_z_raised_fraction"],
            )
            for name, m in self.metrics.items()
        ]
        title = f"{self.scenario.name}: {self.scenario.description}"
        table = format_table(columns, rows, title=title, rule="header")
        best = ", ".join(
            f"{BEST_IS_LEAST[m]} {' = '.join(names)}" for m, names in self.best.items()
        )
        return f"{table}\nleast: {best}"

    def plot_histories(self):
        """Roll, pitch, largest stroke, mean k_z over time per law, and the triggered laws'
        CUSUM statistic with the first triggered law's raised intervals shaded."""
        fig = new_figure(12.0, 11.0)
        ax = fig.subplots(5, 1, sharex=True)
        for name, r in self.results.items():
            label = self.labels[name]
            ax[0].plot(r.t, np.degrees(r.outputs["theta"]), label=label, lw=0.9)
            ax[1].plot(r.t, np.degrees(r.outputs["psi"]), label=label, lw=0.9)
            strokes = np.column_stack([r.outputs[f"stroke_{m}"] for m in MOUNT_NAMES])
            ax[2].plot(r.t, 1e3 * np.abs(strokes).max(axis=1), label=label, lw=0.9)
            ax[3].plot(r.t, r.k_z.mean(axis=1) / 1e3, label=label, lw=0.9)
        triggered = {n: r for n, r in self.results.items() if "cusum" in r.signals}
        for i, (name, r) in enumerate(triggered.items()):
            ax[4].plot(r.t, r.signals["cusum"], lw=0.9, label=f"S, {self.labels[name]}")
            if i == 0:
                for a in ax:
                    _shade(a, r.t, r.signals["raised"] > 0.5)
        ax[0].set_ylabel("roll θ [deg]")
        ax[1].set_ylabel("pitch ψ [deg]")
        ax[2].set_ylabel("largest |stroke| [mm]")
        ax[3].set_ylabel("mean k_z [kN s/m]")
        ax[4].set_ylabel("detector S [-]")
        ax[4].set_xlabel("time [s]")
        for a in ax:
            a.grid(True, alpha=0.3)
            if a.get_legend_handles_labels()[0]:
                a.legend(fontsize=8, loc="upper right", ncols=2)
        fig.suptitle(
            f"{self.scenario.name}: {self.scenario.description}\n"
            "(shaded: the Lyapunov-triggered law raised k_z)"
        )
        return fig

    def plot_metrics(self):
        """Bar chart of every metric, per law."""
        fig = new_figure(13.0, 6.5)
        axes = fig.subplots(2, 3).ravel()
        names = list(self.metrics)
        scale = {
            "peak_roll_rad": np.degrees(1),
            "peak_pitch_rad": np.degrees(1),
            "max_mount_stroke_m": 1e3,
            "k_z_raised_fraction": 100.0,
        }
        units = {
            "peak_roll_rad": "peak roll [deg]",
            "peak_pitch_rad": "peak pitch [deg]",
            "max_mount_stroke_m": "max stroke [mm]",
            "seat_weighted_rms_m_s2": "seat a_v, ISO 2631-1 [m/s²]",
            "vdv_m_s1_75": "VDV [m/s^1.75]",
            "k_z_raised_fraction": "k_z raised [% time]",
        }
        colours = ["tab:blue", "tab:red", "tab:green", "tab:orange", "tab:purple", "tab:brown"]
        colours = (colours * 2)[: max(len(names), 1)]
        for ax, metric in zip(axes, COMPARISON_METRICS, strict=True):
            values = [self.metrics[n][metric] * scale.get(metric, 1.0) for n in names]
            bars = ax.bar(range(len(names)), values, color=colours[: len(names)])
            ax.bar_label(bars, fmt="%.3g", fontsize=8)
            ax.margins(y=0.12)  # room for the labels above the tallest bar
            ax.set_xticks(
                range(len(names)), [self.labels[n] for n in names], rotation=20, fontsize=8
            )
            ax.set_title(units[metric], fontsize=10)
            ax.grid(True, axis="y", alpha=0.3)
        fig.suptitle(f"Control laws compared: {self.scenario.name}")
        return fig


def _shade(ax, t, mask) -> None:
    """Shade the intervals where ``mask`` holds."""
    if not mask.any():
        return
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(int), [0]])))
    for start, stop in zip(edges[::2], edges[1::2], strict=True):
        ax.axvspan(t[start], t[min(stop, len(t) - 1)], color="tab:green", alpha=0.12, lw=0)


def compare_laws(
    params: CabParams,
    case="parametric_roll",
    laws=None,
    t_end: float | None = None,
    *,
    x0: dict | None = None,
    name: str | None = None,
    progress=False,
) -> Comparison:
    """Simulate one case with each law (default :func:`default_laws`).

    Parameters
    ----------
    params : CabParams
        The cab.
    case : str, Excitation or Scenario
        A name from :data:`cabctl.design.scenarios.SCENARIOS`, an excitation spec
        (``"sine:amplitude=0.01,frequency=1.2,pattern=torsion"``), an excitation or a
        scenario (:func:`cabctl.design.scenarios.as_scenario`).
    laws : dict, optional
        Name -> control law, or law spec string (:func:`controllers.spec.parse_law`).
    t_end : float, optional
        Override the case's horizon [s] (a bare excitation: default its natural length or
        10 s).
    x0 : dict, optional
        Initial state offsets of a bare excitation (a named scenario keeps its own).
    name : str, optional
        The case's name in tables and figures.
    progress : bool or callable
        ``True``: a progress line on stderr (on a terminal); a callable
        ``progress(done, total)``: called after each law's run with the laws done
        (:func:`cabctl.core.progress.progress_for`); default nothing.
    """
    sc = as_scenario(case, params, name=name, t_end=t_end, x0=x0)
    laws = default_laws() if laws is None else laws
    laws = {key: parse_law(law) if isinstance(law, str) else law for key, law in laws.items()}
    results, metrics, labels = {}, {}, {}
    with progress_for(progress, len(laws), unit="laws", label=sc.name) as bar:
        for key, law in laws.items():
            result = simulate(params, sc.excitation, law, t_end=sc.t_end, x0=sc.x0)
            results[key] = result
            metrics[key] = run_metrics(result, params)
            labels[key] = law.label
            bar.advance(1)
        bar.finish()
    return Comparison(scenario=sc, results=results, metrics=metrics, labels=labels)
