"""The main job: does a damper law suppress the oscillation, and what does comfort pay?

:func:`compare_laws` simulates one scenario (:mod:`cabctl.design.scenarios`) with several control
laws and judges each run by its peak roll and pitch, mount stroke, ISO 2631-1 weighted seat
acceleration and vibration dose value at the driver seat (:mod:`cabctl.comfort`), and the
share of time the dampers were raised.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from cabctl.cab.params import CabParams
from cabctl.core.errors import ParameterError
from cabctl.core.plotting import new_figure, run_style
from cabctl.core.progress import progress_for
from cabctl.core.signals import MOUNT_NAMES
from cabctl.core.text import Column, format_table
from cabctl.core.validation import short_repr
from cabctl.design.scenarios import Scenario, as_scenario
from cabctl.sim.metrics import COMPARISON_METRICS, evaluate
from cabctl.sim.result import SimulationResult
from cabctl.sim.simulation import simulate
from controllers import LyapunovTriggered, Passive, PassiveHard, PassiveSoft, SkyhookOnOff
from controllers.spec import parse_law

__all__ = [
    "BEST_IS_LEAST",
    "DAMPER_SMOOTHING_S",
    "TIE_TOLERANCE",
    "Comparison",
    "compare_laws",
    "default_laws",
    "moving_average",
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


#: The moving window of the damper panel of the law comparison's histories [s]: 50 control
#: steps, long against a switching law's chatter (one step, 5 ms), short against the roll
#: and pitch periods (1-1.4 s).
DAMPER_SMOOTHING_S = 0.25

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

    def plot_histories(self, smoothing_s: float = DAMPER_SMOOTHING_S):
        """Roll, pitch, largest stroke and mean k_z over time per law, and the triggered
        laws' CUSUM statistic with each one's raised intervals shaded in its colour.

        Runs are named as in :attr:`metrics` (the names given), each with its own colour
        and line style (:func:`cabctl.core.plotting.run_style`); the legend sits outside
        the axes. The damper panel shows the mean k_z of the four mounts averaged over a
        moving window of ``smoothing_s`` [s] (a switching law's raw command fills the panel
        with a solid block; its moving average is the duty cycle in N s/m).
        """
        fig = new_figure(13.0, 11.0)
        ax = fig.subplots(5, 1, sharex=True)
        for i, (name, r) in enumerate(self.results.items()):
            style = {**run_style(i), "lw": 1.0, "label": name}
            ax[0].plot(r.t, np.degrees(r.outputs["theta"]), **style)
            ax[1].plot(r.t, np.degrees(r.outputs["psi"]), **style)
            strokes = np.column_stack([r.outputs[f"stroke_{m}"] for m in MOUNT_NAMES])
            ax[2].plot(r.t, 1e3 * np.abs(strokes).max(axis=1), **style)
            ax[3].plot(r.t, moving_average(r.t, r.k_z.mean(axis=1), smoothing_s) / 1e3, **style)
            if "cusum" in r.signals:
                ax[4].plot(r.t, r.signals["cusum"], **style)
                _shade(ax[4], r.t, r.signals["raised"] > 0.5, run_style(i)["color"])
        ax[0].set_ylabel("roll θ [deg]")
        ax[1].set_ylabel("pitch ψ [deg]")
        ax[2].set_ylabel("largest |stroke| [mm]")
        ax[3].set_ylabel(f"mean k_z, {smoothing_s:g} s\nmoving average [kN s/m]")
        ax[4].set_ylabel("detector S [-]")
        ax[4].set_xlabel("time [s]")
        if not ax[4].lines:
            ax[4].text(
                0.5, 0.5, "no triggered law", transform=ax[4].transAxes, ha="center", va="center"
            )
        for a in ax:
            a.grid(True, alpha=0.3)
        handles, labels = ax[0].get_legend_handles_labels()
        fig.legend(handles, labels, loc="outside right upper", fontsize=9, title="law")
        fig.suptitle(
            f"{self.scenario.name}: {self.scenario.description}\n"
            "(shaded in the detector panel: where a triggered law raised k_z)"
        )
        return fig

    def plot(self):
        """The comparison's figure: :meth:`plot_metrics` (the histories:
        :meth:`plot_histories`)."""
        return self.plot_metrics()

    def plot_metrics(self):
        """Bar chart of every metric, per law (named as given), the least value's bar
        outlined on the metrics where less is better."""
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
        colours = [run_style(i)["color"] for i in range(len(names))]
        best = self.best
        for ax, metric in zip(axes, COMPARISON_METRICS, strict=True):
            values = [self.metrics[n][metric] * scale.get(metric, 1.0) for n in names]
            bars = ax.bar(range(len(names)), values, color=colours)
            for bar, name in zip(bars, names, strict=True):
                if name in best.get(metric, ()):
                    bar.set_edgecolor("black")
                    bar.set_linewidth(2.0)
            ax.bar_label(bars, fmt="%.3g", fontsize=8)
            ax.margins(y=0.12)  # room for the labels above the tallest bar
            ax.set_xticks(range(len(names)), names, rotation=25, ha="right", fontsize=8)
            title = units[metric] + (" (least outlined)" if metric in best else "")
            ax.set_title(title, fontsize=10)
            ax.grid(True, axis="y", alpha=0.3)
        fig.suptitle(f"Control laws compared: {self.scenario.name}")
        return fig


def moving_average(t, values, window_s: float):
    """``values`` averaged over a centred moving window of ``window_s`` [s] (sampled at the
    times ``t``, uniformly); ``window_s`` no longer than a sample: ``values`` as they are."""
    values = np.asarray(values, dtype=float)
    if len(t) < 2:
        return values
    n = round(window_s / (t[1] - t[0]))
    if n <= 1:
        return values
    kernel = np.ones(n) / n
    padded = np.pad(values, (n // 2, n - 1 - n // 2), mode="edge")
    return np.convolve(padded, kernel, mode="valid")


def _shade(ax, t, mask, colour: str = "tab:green") -> None:
    """Shade the intervals where ``mask`` holds, in ``colour``."""
    if not mask.any():
        return
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(int), [0]])))
    for start, stop in zip(edges[::2], edges[1::2], strict=True):
        ax.axvspan(t[start], t[min(stop, len(t) - 1)], color=colour, alpha=0.12, lw=0)


def compare_laws(
    params: CabParams,
    case="parametric_roll",
    laws=None,
    t_end: float | None = None,
    *,
    x0: dict | None = None,
    name: str | None = None,
    progress=False,
    sensors=None,
    estimator=None,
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
        Name -> control law, or law spec string (:func:`controllers.spec.parse_law`); at
        least one.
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
    sensors : SensorSet, optional
        What the laws read, as in :func:`cabctl.simulate`: each law runs on the estimate
        made from these sensors (:func:`controllers.estimators.on_sensors`); None or the
        ideal set: the exact state.
    estimator : Estimator, optional
        With ``sensors``: the estimator (default
        :func:`controllers.estimators.default_estimator` of each law).
    """
    sc = as_scenario(case, params, name=name, t_end=t_end, x0=x0)
    laws = default_laws() if laws is None else laws
    if not isinstance(laws, Mapping):
        raise TypeError(
            f"laws = {short_repr(laws)}: expected a mapping name -> control law or law spec "
            "({'sky': SkyhookOnOff(), 'design': 'passive'}) or None for the six laws"
        )
    if not laws:
        raise ParameterError("laws = {}: name at least one law, or None for the six laws")
    laws = {key: parse_law(law) if isinstance(law, str) else law for key, law in laws.items()}
    results, metrics, labels = {}, {}, {}
    with progress_for(progress, len(laws), unit="laws", label=sc.name) as bar:
        for key, law in laws.items():
            result = simulate(
                params,
                sc.excitation,
                law,
                t_end=sc.t_end,
                x0=sc.x0,
                sensors=sensors,
                estimator=estimator,
            )
            results[key] = result
            metrics[key] = run_metrics(result, params)
            labels[key] = law.label
            bar.advance(1)
        bar.finish()
    return Comparison(scenario=sc, results=results, metrics=metrics, labels=labels)
