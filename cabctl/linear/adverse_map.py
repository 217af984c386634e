"""The adverse-frequency map: the band of excitation frequency at which each Table 1
relation holds, and its figure.

For a relation ``L ≈ k omega_s`` of :mod:`cabctl.linear.ratios` and a detuning tolerance ``tol``
(a fraction), the relation holds for sources in the band

    L / (2 pi k (1 + tol)) <= f_s <= L / (2 pi k (1 - tol))   [Hz],

with zero detuning at ``L / (2 pi k)``. :func:`adverse_map` computes the bands over a range
of excitation frequency (and the detuning of the internal relations, which involve no
source); :meth:`AdverseMap.plot` draws them, one row per relation, with the excitation
sources as vertical lines. matplotlib is imported when a figure is drawn, not with this
module.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING

from cabctl.cab.params import CabParams
from cabctl.core.errors import ParameterError
from cabctl.core.validation import check_number
from cabctl.linear.ratios import (
    DEFAULT_SOURCES,
    ExcitationSource,
    RatioMatch,
    check_frequencies,
    check_sources,
    check_tolerance,
    frequencies_hz,
    internal_match,
    relations,
)

if TYPE_CHECKING:  # matplotlib loads with the first figure, not with this module
    from matplotlib.figure import Figure

__all__ = ["AdverseBand", "AdverseMap", "adverse_map"]

_TWO_PI = 2.0 * math.pi


@dataclass(frozen=True)
class AdverseBand:
    """The excitation frequencies at which one relation holds.

    Attributes
    ----------
    relation : str
        Label of the :class:`cabctl.linear.ratios.AdverseRelation`.
    kind : str
        ``"external"`` or ``"parametric"``.
    f_low_hz, f_high_hz : float
        Band edges ``L / (2 pi k (1 + tol))`` and ``L / (2 pi k (1 - tol))`` [Hz], clipped
        to the map's frequency range.
    f_center_hz : float
        Exact resonance ``L / (2 pi k)`` [Hz] (not clipped, may lie outside a clipped band).
    """

    relation: str
    kind: str
    f_low_hz: float
    f_high_hz: float
    f_center_hz: float

    def to_dict(self) -> dict:
        """JSON-ready dict of the fields, plain floats."""
        return {
            "relation": self.relation,
            "kind": self.kind,
            "f_low_hz": float(self.f_low_hz),
            "f_high_hz": float(self.f_high_hz),
            "f_center_hz": float(self.f_center_hz),
        }


_SOURCE_FONT = 8.5  # [pt]
_COLOURS = {"external": "#1f77b4", "parametric": "#d62728", "internal": "#2ca02c"}


@dataclass(frozen=True)
class AdverseMap:
    """Bands of adverse excitation frequency, one per relation (see :func:`adverse_map`).

    Attributes
    ----------
    natural_frequencies : dict
        ``lambda1 .. lambda6`` [rad/s].
    f_min_hz, f_max_hz : float
        Excitation frequency range of the map [Hz].
    tolerance_percent : float
        Detuning tolerance [%].
    include_parametric : bool
        Whether the parametric relations (not in Table 1) are mapped.
    relations : tuple of str
        Labels of all external/parametric relations considered, in Table 1 order.
    bands : tuple of AdverseBand
        Bands that intersect ``[f_min_hz, f_max_hz]``, in the order of ``relations``.
    internal : tuple of RatioMatch
        Every internal relation with its detuning, whether it holds or not.
    """

    natural_frequencies: dict[str, float]
    f_min_hz: float
    f_max_hz: float
    tolerance_percent: float
    include_parametric: bool
    relations: tuple[str, ...]
    bands: tuple[AdverseBand, ...]
    internal: tuple[RatioMatch, ...]

    def internal_holds(self, match: RatioMatch) -> bool:
        """Whether an internal relation holds, ``|detuning| <= tolerance_percent``."""
        return abs(match.detuning_percent) <= self.tolerance_percent

    def to_dict(self) -> dict:
        """JSON-ready dict (plain floats, lists), for ``json.dumps`` and ``--json``."""
        internal = []
        for m in self.internal:
            entry = m.to_dict()
            if not math.isfinite(m.detuning_percent):
                entry["detuning_percent"] = None
            entry["holds"] = self.internal_holds(m)
            internal.append(entry)
        return {
            "natural_frequencies_rad_s": {k: float(v) for k, v in self.natural_frequencies.items()},
            "natural_frequencies_hz": frequencies_hz(self.natural_frequencies),
            "f_min_hz": float(self.f_min_hz),
            "f_max_hz": float(self.f_max_hz),
            "tolerance_percent": float(self.tolerance_percent),
            "include_parametric": bool(self.include_parametric),
            "relations": list(self.relations),
            "bands": [b.to_dict() for b in self.bands],
            "internal": internal,
        }

    def plot(self, ax=None, sources: Iterable[ExcitationSource] = DEFAULT_SOURCES) -> Figure:
        """Draw the bands over excitation frequency, one row per relation.

        Parameters
        ----------
        ax : matplotlib.axes.Axes, optional
            Axes to draw in; a new :class:`matplotlib.figure.Figure` if omitted.
        sources : iterable of ExcitationSource, optional
            Sources drawn as labelled vertical dashed lines (default
            :data:`cabctl.linear.ratios.DEFAULT_SOURCES`); those outside the map's range are
            left out.

        Returns
        -------
        matplotlib.figure.Figure
            The figure (no window is opened; save it with ``fig.savefig``).
        """
        sources = check_sources(sources)
        labels = list(self.relations)
        n = len(labels)
        if ax is None:
            from matplotlib.figure import Figure

            fig = Figure(figsize=(10.0, 3.2 + 0.36 * n), layout="constrained")
            ax = fig.add_subplot()
        else:
            fig = ax.figure
        row = {label: n - 1 - i for i, label in enumerate(labels)}  # first relation on top
        by_label = {b.relation: b for b in self.bands}
        kinds_drawn = []
        for label in labels:
            y = row[label]
            band = by_label.get(label)
            if band is None:
                ax.text(
                    self.f_max_hz,
                    y,
                    "outside range ",
                    ha="right",
                    va="center",
                    fontsize=9,
                    color="0.45",
                    style="italic",
                )
                continue
            colour = _COLOURS[band.kind]
            ax.barh(
                y,
                band.f_high_hz - band.f_low_hz,
                left=band.f_low_hz,
                height=0.62,
                color=colour,
                alpha=0.35 if band.kind == "external" else 0.45,
                edgecolor=colour,
                linewidth=1.0,
                label=None if band.kind in kinds_drawn else _KIND_LEGEND[band.kind],
            )
            if band.kind not in kinds_drawn:
                kinds_drawn.append(band.kind)
            if self.f_min_hz <= band.f_center_hz <= self.f_max_hz:
                ax.plot([band.f_center_hz] * 2, [y - 0.31, y + 0.31], color=colour, lw=2.0)
        for i in range(n):  # light row separators
            ax.axhline(i - 0.5, color="0.9", lw=0.6, zorder=0)
        ax.set_yticks(range(n))
        ax.set_yticklabels([_math_label(labels[n - 1 - i]) for i in range(n)], fontsize=11)
        ax.set_ylim(-0.5, n - 0.5)
        ax.set_xscale("log")
        ax.set_xlim(self.f_min_hz, self.f_max_hz)
        ticks = [
            t
            for t in (0.1, 0.2, 0.5, 1, 2, 5, 10, 20, 50, 100, 200, 500, 1000)
            if self.f_min_hz <= t <= self.f_max_hz
        ]
        ax.set_xticks(ticks)
        ax.set_xticklabels([f"{t:g}" for t in ticks], fontsize=10)
        ax.minorticks_off()
        ax.grid(True, axis="x", which="major", color="0.85", lw=0.6)
        ax.set_xlabel("excitation frequency $f_s$ [Hz]", fontsize=11)
        ax.set_ylabel("adverse frequency ratio", fontsize=11)
        longest = _draw_sources(ax, sources, self.f_min_hz, self.f_max_hz)
        lam_hz = frequencies_hz(self.natural_frequencies)
        ax.set_title(
            f"Adverse excitation frequencies (Table 1), detuning within "
            f"±{self.tolerance_percent:g} %\n"
            + ", ".join(f"$\\lambda_{k[-1]}$ = {v:.2f} Hz" for k, v in lam_hz.items()),
            fontsize=11,
            pad=12.0 + 1.2 * longest,  # TextPath width underestimates the rendered text
        )
        if kinds_drawn:
            ax.legend(
                loc="upper left",
                bbox_to_anchor=(0.0, -0.09),
                fontsize=9,
                frameon=False,
                title="band of the relation (bar: zero detuning)",
                title_fontsize=9,
            )
        if self.internal:
            text = "internal resonance (Table 1), no source involved:\n" + "\n".join(
                f"{_math_label(m.relation)}:  {_fmt_detuning(m.detuning_percent)}"
                + ("  (HOLDS)" if self.internal_holds(m) else "")
                for m in self.internal
            )
            ax.text(
                1.0,
                -0.09,
                text,
                transform=ax.transAxes,
                fontsize=9,
                va="top",
                ha="right",
                multialignment="left",
                bbox={"boxstyle": "round", "facecolor": "white", "edgecolor": "0.6"},
            )
        return fig


def _draw_sources(ax, sources, f_min: float, f_max: float) -> float:
    """Dashed vertical lines with rotated labels; returns the longest label's length [pt]."""
    from matplotlib.textpath import TextPath

    shown = sorted(
        (s for s in sources if f_min <= s.frequency_hz <= f_max), key=lambda s: s.frequency_hz
    )
    longest = 0.0
    for i, s in enumerate(shown):
        ax.axvline(s.frequency_hz, color="0.25", ls="--", lw=1.0)
        crowded = i + 1 < len(shown) and shown[i + 1].frequency_hz < 1.2 * s.frequency_hz
        text = f"{s.name} {s.frequency_hz:g} Hz"
        longest = max(longest, TextPath((0, 0), text, size=_SOURCE_FONT).get_extents().width)
        ax.annotate(
            text,
            xy=(s.frequency_hz, 1.0),
            xycoords=("data", "axes fraction"),
            xytext=(-1 if crowded else 1, 3),
            textcoords="offset points",
            rotation=90,
            ha="right" if crowded else "left",
            va="bottom",
            fontsize=_SOURCE_FONT,
            color="0.2",
        )
    return longest


def _math_label(label: str) -> str:
    """``"lambda4 + lambda5 ≈ omega_s"`` as mathtext, ``λ_4 + λ_5 ≈ ω_s``."""
    text = re.sub(r"lambda(\d)", r"\\lambda_\1", label)
    text = text.replace("omega_s", r"\omega_s").replace("≈", r"\approx")
    return f"${text}$"


_KIND_LEGEND = {
    "external": "external resonance (Table 1)",
    "parametric": "parametric resonance (not in Table 1)",
}


def adverse_map(
    params: CabParams | Mapping[str, float],
    f_min_hz: float = 0.2,
    f_max_hz: float = 20.0,
    tolerance_percent: float = 10.0,
    include_parametric: bool = True,
) -> AdverseMap:
    """Map each relation to the band of excitation frequency at which it holds.

    For a relation ``L ≈ k omega_s`` the band is
    ``L / (2 pi k (1 + tol)) <= f_s <= L / (2 pi k (1 - tol))`` [Hz] with ``tol`` the
    tolerance as a fraction, centred (in the sense of zero detuning) on ``L / (2 pi k)``.

    Parameters
    ----------
    params : CabParams or mapping
        A cab or the natural frequencies ``lambda1 .. lambda6`` [rad/s].
    f_min_hz, f_max_hz : float, optional
        Excitation frequency range [Hz], ``0 < f_min_hz < f_max_hz``; bands are clipped to it
        and bands entirely outside it are left out.
    tolerance_percent : float, optional
        Detuning tolerance [%], in (0, 100).
    include_parametric : bool, optional
        Also map the parametric resonances (not in Table 1 as printed).

    Returns
    -------
    AdverseMap
        ``bands`` for the external/parametric relations, ``internal`` with the detuning of
        every internal relation.

    Raises
    ------
    ParameterError
        For bad frequencies, range or tolerance.
    """
    lam = check_frequencies(params)
    f_min = check_number("f_min", f_min_hz, "Hz", positive=True)
    f_max = check_number("f_max", f_max_hz, "Hz", positive=True)
    if f_min >= f_max:
        raise ParameterError(f"f_min = {f_min!r} [Hz]: must be below f_max = {f_max!r} [Hz]")
    tol = check_tolerance(tolerance_percent)
    frac = tol / 100.0
    bands, internal, labels = [], [], []
    for rel in relations(bool(include_parametric)):
        if rel.kind == "internal":
            internal.append(internal_match(rel, lam))
            continue
        labels.append(rel.label)
        centre = rel.combination(lam) / (_TWO_PI * rel.multiple)
        low, high = centre / (1.0 + frac), centre / (1.0 - frac)
        if centre <= 0.0 or high < f_min or low > f_max:
            continue
        bands.append(AdverseBand(rel.label, rel.kind, max(low, f_min), min(high, f_max), centre))
    return AdverseMap(
        natural_frequencies=lam,
        f_min_hz=f_min,
        f_max_hz=f_max,
        tolerance_percent=tol,
        include_parametric=bool(include_parametric),
        relations=tuple(labels),
        bands=tuple(bands),
        internal=tuple(internal),
    )


def _fmt_detuning(value: float) -> str:
    return f"{value:+.1f} %" if math.isfinite(value) else "undefined (zero reference)"
