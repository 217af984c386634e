"""Stability charts of the cab: the largest Floquet multiplier over frequency and amplitude.

:func:`stability_chart` runs the search of :func:`~cabctl.floquet.cab_stability.stability`
from rest at each point of a grid of sine frequencies and amplitudes, in worker processes,
the points of one frequency together in the processor's vector lanes
(:func:`lane_searches`: their period maps evaluated in one call);
:func:`mode_marks` and :func:`draw_marks` give and draw the mode frequencies and twice them
(the forced and the principal parametric resonances) a chart or a frequency response marks.
"""

from __future__ import annotations

import dataclasses
import functools
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass

import numpy as np

from cabctl.cab.params import CabParams
from cabctl.core.errors import NoVerdictError, ParameterError
from cabctl.core.plotting import new_figure
from cabctl.core.progress import progress_for
from cabctl.core.signals import AXES, MOUNT_PATTERNS
from cabctl.core.tasks import Tasks
from cabctl.core.validation import check_choice, check_count, check_number
from cabctl.core.work import WorkPlan
from cabctl.excitation import Sine
from cabctl.floquet.cab_period_map import (
    LANE_KINDS,
    LaneMaps,
    lane_maps,
    state_chunk,
    variational_chunk,
)
from cabctl.floquet.cab_stability import (
    SETTLE_STEP_S,
    OrbitSearch,
    closed_loop_stability,
    resolve_damping,
    stability,
    stability_by_continuation,
)
from cabctl.floquet.closed_loop import AD, closed_loop_map, periodic_frequency, resolve_method
from cabctl.floquet.verdict import NoVerdict
from cabctl.linear.modes import coupled_modes
from cabctl.sim.engine import as_law
from cabctl.sim.lanes import lane_width
from cabctl.sim.settings import RunSettings
from controllers.protocol import describe

__all__ = [
    "CLOSED_LOOP_SECONDS_PER_POINT",
    "LANES_BUILD_PAYS_POINTS",
    "LANES_RTOL",
    "MARKED_MODES",
    "MAX_CHART_POINTS",
    "SEARCHES_PER_LANE",
    "SECONDS_PER_POINT",
    "SECONDS_PER_POINT_IN_LANES",
    "SLOW_BELOW_HZ",
    "StabilityChart",
    "chart_lanes",
    "draw_marks",
    "lane_searches",
    "mode_marks",
    "stability_chart",
]


#: Largest stability-chart grid [points].
MAX_CHART_POINTS = 40_000
#: Wall-clock time of a chart point on one worker [s], for sizing a chart before it
#: starts: 0.07 s a point on two workers, a 10 x 8 heave chart of the default cab on a
#: loaded two-core machine.
SECONDS_PER_POINT = 0.14
#: The same with the points of a frequency in vector lanes (:func:`stability_chart`'s
#: ``lanes``) [s]: the command line's 40 x 30 heave chart at k_min took 1.5-1.9 times as
#: long one point at a time, on a loaded two-core machine.
SECONDS_PER_POINT_IN_LANES = 0.08
#: The same of a closed-loop chart point, per method [s]: settling on the engine's step
#: (about 18 ms a period of 150 control steps), then Newton's method (about 0.1 s an
#: iteration) or the Lyapunov pair (2 x 60 periods, about 2.2 s); measured on the default
#: cab on a loaded two-core machine. The first use of a law structure compiles its
#: libraries too (about 10 s for the state step, one to two minutes for its derivative).
CLOSED_LOOP_SECONDS_PER_POINT = {"ad": 1.0, "lyapunov": 2.6}
#: The frequency below which a point's time grows as its forcing period [Hz]: the settling
#: then takes its fewest periods and every period more steps (measured, four points on one
#: worker: 0.05 s a point at 0.3 Hz, 0.11 s at 0.1 Hz, 0.41 s at 0.03 Hz); the rates above
#: hold from here up.
SLOW_BELOW_HZ = 0.1


#: Modes whose frequency and twice it a chart marks on its frequency axis.
MARKED_MODES = ("roll", "pitch", "heave")


@dataclass(frozen=True, eq=False)
class StabilityChart:
    """The largest Floquet multiplier of the cab over a grid of sine frequencies and
    amplitudes.

    Attributes
    ----------
    frequencies_hz : ndarray (n_f,)
        Excitation frequencies [Hz].
    amplitudes_m : ndarray (n_a,)
        Excitation amplitudes [m].
    max_multiplier : ndarray (n_a, n_f)
        ``|mu|_max`` [-] at each point (NaN where no orbit was found).
    growth_rate_per_s : ndarray (n_a, n_f)
        ``ln|mu|_max / T`` [1/s].
    motion, kind : ndarray of str (n_a, n_f)
        The critical multiplier's motion and kind (``""`` where no orbit was found).
    pattern, axis : str
        The frame pattern and its direction.
    damping : ndarray (4,)
        The fixed k_z [N s/m].
    marks_hz : dict
        ``{"2 f_roll": ..., "f_roll": ...}``: the mode frequencies (at this damping) and
        twice them, the principal parametric and the forced resonances [Hz].
    cab : str
        The cab's name.
    reason : ndarray of str (n_a, n_f)
        Why a point has no verdict, with the evidence (not periodic: the stroboscopic
        samples' spread, return and spectrum; the search failed: its final residual;
        :class:`~cabctl.floquet.verdict.NoVerdict`), and that continuation from its
        neighbours failed too; ``""`` where there is a verdict.
    no_verdict_kind : ndarray of str (n_a, n_f)
        The kind of each missing verdict (:data:`~cabctl.floquet.verdict.NO_VERDICT_KINDS`,
        ``"unknown"`` where none was recorded); ``""`` where there is a verdict.
    found_by : ndarray of str (n_a, n_f)
        How each point's orbit was found (``"settled N periods from rest"``, ``"continued
        from F Hz, A mm ..."``: from a neighbour, :func:`stability_chart`); ``""`` where
        there is no verdict.
    law : str
        The control law of a closed-loop chart (``""``: fixed dampers, :attr:`damping`);
        its :attr:`damping` is then the applied k_z of the first point with a verdict.
    method : str
        A closed-loop chart's method (``"ad"`` or ``"lyapunov"``; ``""`` otherwise).
    analysed_frequencies_hz : ndarray (n_f,) or None
        A closed-loop chart's frequencies as analysed, each the nearest whose period is a
        whole number of control periods (:func:`~cabctl.floquet.closed_loop.periodic_frequency`).

    The reason, kind and found-by default to what ``max_multiplier`` alone says (a chart
    built by hand).
    """

    frequencies_hz: np.ndarray
    amplitudes_m: np.ndarray
    max_multiplier: np.ndarray
    growth_rate_per_s: np.ndarray
    motion: np.ndarray
    kind: np.ndarray
    pattern: str
    axis: str
    damping: np.ndarray
    marks_hz: dict
    cab: str
    reason: np.ndarray | None = None
    no_verdict_kind: np.ndarray | None = None
    found_by: np.ndarray | None = None
    law: str = ""
    method: str = ""
    analysed_frequencies_hz: np.ndarray | None = None

    def __post_init__(self):
        missing = ~np.isfinite(self.max_multiplier)
        defaults = {
            "reason": np.where(missing, "no periodic orbit found (no reason recorded)", ""),
            "no_verdict_kind": np.where(missing, "unknown", ""),
            "found_by": np.where(missing, "", "not recorded"),
        }
        for name, default in defaults.items():
            value = getattr(self, name)
            value = default if value is None else np.asarray(value, dtype=str)
            if value.shape != missing.shape:
                raise ParameterError(
                    f"{name}: expected the grid's shape {missing.shape}, got {value.shape}"
                )
            object.__setattr__(self, name, value.astype(str))

    @property
    def continued(self) -> np.ndarray:
        """Where the orbit was continued from a neighbouring point (n_a, n_f): no orbit was
        found from rest there."""
        return np.char.startswith(self.found_by, "continued")

    def no_verdict_counts(self) -> dict[str, int]:
        """The points without a verdict, per kind (only the kinds present)."""
        kinds, counts = np.unique(self.no_verdict_kind[self.no_orbit], return_counts=True)
        return {str(k): int(c) for k, c in zip(kinds, counts, strict=True)}

    @property
    def unstable(self) -> np.ndarray:
        """Where the periodic response is unstable, ``|mu|_max > 1`` (n_a, n_f)."""
        with np.errstate(invalid="ignore"):
            return self.max_multiplier > 1.0

    @property
    def no_orbit(self) -> np.ndarray:
        """Where no periodic orbit was found, so there is no verdict (n_a, n_f); why, in
        :attr:`reason`."""
        return ~np.isfinite(self.max_multiplier)

    def unstable_ranges(self) -> list[list[tuple[float, float]]]:
        """Per frequency, the amplitude ranges ``(low, high)`` [m] of consecutive unstable
        grid rows: a column stable again above an unstable band has two or more (the
        lowest ``low`` is the threshold amplitude, which alone would hide them)."""
        a = self.amplitudes_m
        ranges = []
        for column in self.unstable.T:
            # the rows where a run of unstable rows starts and where it has just ended
            edges = np.flatnonzero(np.diff(np.concatenate([[0], column.astype(int), [0]])))
            runs = zip(edges[::2], edges[1::2], strict=True)
            ranges.append([(float(a[i]), float(a[j - 1])) for i, j in runs])
        return ranges

    def to_dict(self) -> dict:
        """JSON-ready summary (NaN as None)."""

        def plain(a):
            return [[None if not np.isfinite(v) else float(v) for v in row] for row in a]

        def words(a):
            return [[str(v) or None for v in row] for row in a]

        return {
            "cab": self.cab,
            "pattern": self.pattern,
            "axis": self.axis,
            "damping_n_s_m": self.damping.tolist(),
            "frequencies_hz": self.frequencies_hz.tolist(),
            "amplitudes_m": self.amplitudes_m.tolist(),
            "max_multiplier": plain(self.max_multiplier),
            "growth_rate_per_s": plain(self.growth_rate_per_s),
            "critical_motion": self.motion.tolist(),
            "critical_kind": self.kind.tolist(),
            "marks_hz": dict(self.marks_hz),
            "unstable_points": int(self.unstable.sum()),
            "no_orbit_points": int(self.no_orbit.sum()),
            "no_verdict_points": self.no_verdict_counts(),
            "continued_points": int(self.continued.sum()),
            "unstable_ranges_m": [[list(b) for b in bands] for bands in self.unstable_ranges()],
            "reason": words(self.reason),
            "no_verdict_kind": words(self.no_verdict_kind),
            "found_by": words(self.found_by),
            **(
                {
                    "law": self.law,
                    "method": self.method,
                    "analysed_frequencies_hz": self.analysed_frequencies_hz.tolist(),
                }
                if self.law
                else {}
            ),
        }

    def no_verdict_lines(self, most: int | None = None) -> list[str]:
        """One line per point without a verdict, ``f [Hz], A [mm]: reason``, at most
        ``most`` of them (then a line saying how many more)."""
        i, j = np.nonzero(self.no_orbit)
        lines = [
            f"{self.frequencies_hz[b]:.3f} Hz, {1e3 * self.amplitudes_m[a]:.1f} mm: "
            f"{self.reason[a, b]}"
            for a, b in zip(i, j, strict=True)
        ]
        if most is not None and len(lines) > most:
            lines = [*lines[:most], f"... and {len(lines) - most} more"]
        return lines

    def plot(self, ax=None, point=None):
        """The growth rate over the grid: unstable tongues shaded, the stability boundary
        ``|mu| = 1`` drawn, the mode frequencies and twice them marked; ``point`` =
        ``(f [Hz], A [m])`` marks a case (a scenario)."""
        from matplotlib.colors import TwoSlopeNorm  # lazily: matplotlib, 0.1 s

        fig = None
        if ax is None:
            fig = new_figure(9.0, 5.5)
            ax = fig.subplots()
        else:
            fig = ax.figure
        f, a = self.frequencies_hz, 1e3 * self.amplitudes_m
        rate = self.growth_rate_per_s
        finite = rate[np.isfinite(rate)]
        top = max(float(finite.max()) if finite.size else 1.0, 1e-3)
        low = min(float(finite.min()) if finite.size else -1.0, -1e-3)
        mesh = ax.pcolormesh(
            f, a, rate, shading="nearest", cmap="RdBu_r", norm=TwoSlopeNorm(0.0, low, top)
        )
        fig.colorbar(mesh, ax=ax, label="Floquet growth rate ln|μ|max / T [1/s]")
        missing = self.no_orbit
        if missing.any():  # no verdict: grey, never the white of zero growth; marked by kind
            from matplotlib.colors import ListedColormap

            grey = np.ma.masked_where(~missing, np.ones_like(rate))
            ax.pcolormesh(f, a, grey, shading="nearest", cmap=ListedColormap(["0.6"]))
            ff, aa = np.meshgrid(f, a)
            for kind in sorted(set(self.no_verdict_kind[missing])):
                cells = missing & (self.no_verdict_kind == kind)
                label, marker = _NO_VERDICT_MARKS.get(kind, _NO_VERDICT_MARKS["unknown"])
                n = int(cells.sum())
                ax.scatter(
                    ff[cells],
                    aa[cells],
                    marker=marker,
                    color="0.1",
                    s=22,
                    label=f"{label} ({n} point{'s' if n != 1 else ''})",
                )
        continued = self.continued
        if continued.any():
            ff, aa = np.meshgrid(f, a)
            n = int(continued.sum())
            ax.scatter(
                ff[continued],
                aa[continued],
                marker="o",
                facecolors="none",
                edgecolors="0.1",
                s=26,
                label=f"orbit continued from a neighbour ({n} point{'s' if n != 1 else ''})",
            )
        mu = self.max_multiplier
        crossed = finite.size and np.nanmax(mu) > 1.0 > np.nanmin(mu)
        if crossed and min(mu.shape) >= 2:  # a contour needs two rows and two columns
            ax.contour(f, a, self.max_multiplier, levels=[1.0], colors="k", linewidths=1.5)
        draw_marks(ax, self.marks_hz, f[0], f[-1], label_at=a[-1], ha="right")
        if point is not None:
            ax.plot(point[0], 1e3 * point[1], "k*", ms=14, label="scenario")
        if ax.get_legend_handles_labels()[0]:
            ax.legend(loc="upper left", bbox_to_anchor=(0.0, -0.12), fontsize=8, ncols=2)
        k = ", ".join(f"{v / 1e3:g}" for v in np.unique(np.round(self.damping, 1)))
        under = f"law {self.law} ({self.method})" if self.law else f"k_z = {k} kN s/m"
        ax.set_title(
            f"Floquet stability, {self.cab} cab, frame {self.pattern} ({self.axis}), "
            f"{under} (black: |μ| = 1)"
        )
        ax.set_xlabel("excitation frequency [Hz]")
        ax.set_ylabel("excitation amplitude [mm]")
        return fig


#: How a chart's figure marks a point without a verdict, per kind: (legend text, marker).
_NO_VERDICT_MARKS = {
    "not periodic": ("no periodic orbit: not periodic (quasi-periodic or irregular)", "x"),
    "subharmonic": ("no orbit of the forcing period: a subharmonic response", "s"),
    "diverged": ("no periodic orbit: the response diverged", "^"),
    "search failed": ("no verdict: the orbit search failed", "+"),
    "unknown": ("no periodic orbit: no verdict", "x"),
}


def _chart_plan(
    what: str,
    frequencies_hz: np.ndarray,
    amplitudes: int,
    seconds_per_point: float,
    workers: int,
    libraries: int,
    where: str,
) -> WorkPlan:
    """The :class:`~cabctl.core.work.WorkPlan` of a chart of ``amplitudes`` points at each
    of ``frequencies_hz`` on ``workers`` processes, at a rate measured here (``where``
    names it), each point below :data:`SLOW_BELOW_HZ` as much longer as its period."""
    points = len(frequencies_hz) * amplitudes
    used = min(workers, points)
    slow = np.maximum(1.0, SLOW_BELOW_HZ / np.asarray(frequencies_hz, dtype=float))
    return WorkPlan(
        what,
        points,
        "points",
        float(np.sum(slow)) * amplitudes * seconds_per_point / used,
        workers=used,
        libraries=libraries,
        basis=f"rate measured on a two-core machine ({where})",
    )


def mode_marks(params: CabParams, damping: np.ndarray) -> dict[str, float]:
    """The frequencies of the :data:`MARKED_MODES` at ``damping`` and twice them [Hz]:
    ``{"f_roll": ..., "2 f_roll": ..., ...}``, the forced and the principal parametric
    resonances a chart marks."""
    modes = coupled_modes(params.with_damping(damping))
    marks = {}
    for name in MARKED_MODES:
        fm = modes.by_motion(name).natural_frequency_hz
        marks[f"f_{name}"] = fm
        marks[f"2 f_{name}"] = 2 * fm
    return marks


def draw_marks(ax, marks: dict, low: float, high: float, label_at=None, ha="left") -> None:
    """Dotted vertical lines at the ``marks`` (label -> frequency [Hz]) within
    ``[low, high]``, labelled at the height ``label_at`` if given."""
    for label, value in marks.items():
        if low <= value <= high:
            ax.axvline(value, color="0.4", ls=":", lw=1)
            if label_at is not None:
                ax.text(value, label_at, f" {label}", rotation=90, va="top", ha=ha, fontsize=8)


def _check_grid(name: str, values, unit: str, positive: bool) -> np.ndarray:
    """``values``, one axis of a chart: one number or a 1-D sequence, increasing, finite,
    positive (or not negative), else :class:`~cabctl.core.errors.ParameterError`."""
    try:
        array = np.asarray(values, dtype=float)
        items = [float(v) for v in array.ravel()]
    except (TypeError, ValueError, OverflowError):
        raise ParameterError(f"{name}: expected finite numbers [{unit}]") from None
    if array.ndim > 1:
        raise ParameterError(
            f"{name}: an array of shape {array.shape}: expected one axis of the chart, a "
            f"1-D sequence [{unit}] (the chart is their grid)"
        )
    if not items:
        raise ParameterError(f"{name}: expected at least one value [{unit}]")
    for i, v in enumerate(items):
        check_number(f"{name}[{i}]", v, unit, positive=positive, nonnegative=not positive)
    out = np.array(items)
    if np.any(np.diff(out) <= 0):
        raise ParameterError(f"{name}: values must increase [{unit}]")
    return out


def stability_chart(
    params: CabParams,
    pattern: str,
    frequencies_hz,
    amplitudes_m,
    damping=None,
    *,
    axis: str = "z",
    workers: int = 2,
    settle_periods: int | None = None,
    bump_stops: bool = True,
    progress=False,
    on_plan=None,
    law=None,
    method: str = "auto",
    settings: RunSettings | None = None,
    lanes: bool | None = None,
) -> StabilityChart:
    """The largest Floquet multiplier over a grid of sine frequencies and amplitudes.

    Each point is the periodic response the cab settles to from rest, found as
    :func:`stability` finds it (settling from rest, Newton's method with a line search,
    the stroboscopic evidence and a second search); so where a bent-over resonance has
    several responses, the chart shows the one a rig started at that point would find (the
    others are the frequency response's branches). Points run in ``workers`` processes
    (the compiled libraries are shared through the cache).

    A point whose orbit is not found from rest is then continued from each neighbouring
    point (the same frequency first, then the same amplitude) whose orbit was found:
    natural-parameter continuation in amplitude or frequency from that orbit
    (:func:`~cabctl.floquet.cab_stability.stability_by_continuation`), in waves until no
    more points are found. Such a point's verdict is of the orbit continued from there
    (``found_by`` says which), which need not be what the cab settles to from rest (that
    failed: its response may not be periodic). A point with no verdict at all is NaN, and
    ``reason`` says why.

    Parameters
    ----------
    params : CabParams
        The cab.
    pattern : str
        Frame pattern (``heave``, ``torsion``, ``bending``, ``warp``).
    frequencies_hz, amplitudes_m : array_like
        Increasing grids [Hz], [m].
    damping : None, "soft", "hard", float or 4 floats
        Fixed k_z [N s/m] (:func:`stability`).
    axis : str
        Direction of the frame motion.
    workers : int
        Processes (1: in this one).
    settle_periods : int, optional
        Forcing periods the cab settles for from rest before the orbit search (None: from
        the slowest mode's decay, :func:`stability`).
    bump_stops : bool
        Model the end stops.
    progress : bool or callable
        ``True``: a progress line on stderr (on a terminal); a callable
        ``progress(done, total)``: called with the grid points done [points]
        (:func:`cabctl.core.progress.progress_for`); default nothing. The continuation
        from neighbours runs after the last point is reported.
    on_plan : callable, optional
        Called with the :class:`~cabctl.core.work.WorkPlan` of the chart (its points, the
        time at :data:`SECONDS_PER_POINT`) once the inputs are checked, before any work;
        it may raise to refuse it (the command line's ``--max-hours`` and ``--dry-run``).
    law : ControlLaw, optional
        The closed loop under this law at every point (``damping`` must then be None):
        :func:`stability` with ``law`` (:mod:`cabctl.floquet.closed_loop`), each frequency
        analysed at the nearest one whose period is a whole number of control periods
        (``analysed_frequencies_hz``). A point without a verdict from rest is then tried
        from each neighbour's state with one (its orbit, or where its Lyapunov pair
        ended: Newton's method or the pair starting there, as :func:`stability` does from
        ``x_guess``), in waves, as the open loop's; ``found_by`` says from where.
    method, settings
        With ``law``: the method (``"auto"``, ``"ad"``, ``"lyapunov"``) and the run
        settings, as :func:`stability` takes them (without ``law``: a ParameterError).
    lanes : bool, optional
        Run the points of one frequency in the processor's vector lanes (fixed dampers
        only): every point's search is :func:`stability`'s, step for step, but the period
        maps that up to :func:`~cabctl.sim.lanes.lane_width` points of a column need next
        are evaluated in one compiled call (:class:`~cabctl.floquet.cab_period_map.LaneMaps`),
        a column (or a block of one) to a task. None (default): lanes for a chart of
        :data:`LANES_BUILD_PAYS_POINTS` points or more where the processor has vectors of 2
        or more doubles (the lane libraries are compiled once per cab, axis and end stops,
        about 70 s, then kept in the disk cache), one point at a time for a smaller chart --
        by the grid alone, so a chart's numbers do not depend on what the cache holds;
        True: lanes, building the libraries if need be (where lanes cannot be had, one
        point at a time); False: one point at a time, each point bit for bit what
        :func:`stability` gives. Accuracy: a lane computes what the
        one-point path does but for the vector math library's rounding of some last bits
        (about 1e-15 relative a step), so where the search from rest is well conditioned a
        point has the same verdict as without lanes -- stable or not, the critical
        multiplier's kind and motion, how it was found (the same settling periods), the
        kind of a missing verdict -- and its ``max_multiplier`` within
        :data:`LANES_RTOL` relative, its growth rate within :data:`LANES_RTOL` over the
        period. Where it is not -- a settling transient sensitive to rounding among
        coexisting responses, as deep in the end stops (on the default 40 x 30 heave
        chart at k_min, 24 of 1200 points at 2.5-3 Hz and 25-39 mm) -- a change of
        rounding may settle on another of the coexisting responses, with another verdict:
        lanes there, as the ``parametric`` period map of :func:`stability` does (which
        rounds differently too); the one-point path is then one of those responses, not
        the right one.
    """
    pattern = check_choice("pattern", pattern, MOUNT_PATTERNS)
    axis = check_choice("axis", axis, AXES)
    f = _check_grid("frequencies_hz", frequencies_hz, "Hz", positive=True)
    a = _check_grid("amplitudes_m", amplitudes_m, "m", positive=False)
    if f.size * a.size > MAX_CHART_POINTS:
        raise ParameterError(
            f"frequencies_hz x amplitudes_m: a grid of {f.size} x {a.size} = "
            f"{f.size * a.size} points, at most {MAX_CHART_POINTS}"
        )
    workers = check_count("workers", workers)
    if workers > 256:
        raise ParameterError(f"workers = {workers} [-]: at most 256 processes")
    if law is not None:
        if damping is not None:
            raise ParameterError(
                f"damping = {damping!r} with law = {describe(law)}: the law sets the damping; "
                "give one or the other"
            )
        return _closed_loop_chart(
            params, pattern, axis, f, a, law, method, settings, bump_stops, workers,
            settle_periods, progress, on_plan,
        )  # fmt: skip
    if method != "auto" or settings is not None:
        raise ParameterError(
            "method, settings: only with law (fixed dampers: the orbits' Floquet multipliers)"
        )
    k = resolve_damping(params, damping)
    asked = _asks_for_lanes(lanes, f.size * a.size)  # checks lanes before any work
    if on_plan is not None:
        in_lanes = asked and lane_width() > 1
        on_plan(
            _chart_plan(
                "stability chart", f, a.size,
                SECONDS_PER_POINT_IN_LANES if in_lanes else SECONDS_PER_POINT, workers,
                4 if in_lanes else 2, "cabctl.floquet.cab_chart",
            )
        )  # fmt: skip
    variational_chunk(params, axis, bool(bump_stops))  # build once, before the workers
    state_chunk(params, axis, bool(bump_stops))
    width = chart_lanes(params, axis, bump_stops, lanes, f.size * a.size)

    case = (params, pattern, axis, tuple(k), bump_stops)
    points = [(i, j) for j in range(f.size) for i in range(a.size)]
    with progress_for(progress, len(points), label="stability chart") as bar:
        if width > 1:  # a column of points to a task, or a block of one
            size = a.size if f.size >= 2 * workers else -(-a.size * f.size // (2 * workers))
            size = max(size, 2 * width)
            tasks = [
                (case, tuple(float(v) for v in a[i : i + size]), float(v), settle_periods, width)
                for v in f
                for i in range(0, a.size, size)
            ]
            blocks = _run_points(_chart_column, tasks, int(workers), bar, lambda t: len(t[1]))
            results = [point for block in blocks for point in block]
        else:
            tasks = [(case, float(a[i]), float(f[j]), settle_periods) for i, j in points]
            results = _run_points(_chart_point, tasks, int(workers), bar)
        found = dict(zip(points, results, strict=True))
        bar.finish()
    _continue_from_neighbours(found, case, a, f, int(workers))

    return StabilityChart(
        frequencies_hz=f,
        amplitudes_m=a,
        pattern=pattern,
        axis=axis,
        damping=k,
        marks_hz=mode_marks(params, k),
        cab=params.name,
        **_gathered(found, (a.size, f.size)),
    )


def _closed_loop_chart(
    params, pattern, axis, f, a, law, method, settings, bump_stops, workers, settle_periods,
    progress, on_plan,
) -> StabilityChart:  # fmt: skip
    """:func:`stability_chart` under ``law``: every point's closed-loop verdict."""
    law = as_law(law).for_analysis()
    how = resolve_method(law, method)
    settings = RunSettings(bump_stops=bump_stops) if settings is None else settings
    settings = RunSettings.resolve(settings)
    if on_plan is not None:
        on_plan(
            _chart_plan(
                "closed-loop stability chart", f, a.size,
                CLOSED_LOOP_SECONDS_PER_POINT[how], workers, 2 if how == AD else 1,
                "cabctl.floquet.cab_chart.CLOSED_LOOP_SECONDS_PER_POINT",
            )
        )  # fmt: skip
    cl = closed_loop_map(params, law, settings)
    cl.build(tangent=how == AD)  # once, before the workers
    analysed = np.array([periodic_frequency(v, cl.engine.control_period)[0] for v in f])
    case = (params, pattern, axis, law, how, settings)
    points = [(i, j) for j in range(f.size) for i in range(a.size)]
    tasks = [(case, float(a[i]), float(f[j]), settle_periods) for i, j in points]
    with progress_for(progress, len(tasks), label="closed-loop stability chart") as bar:
        found = dict(zip(points, _run_points(_closed_point, tasks, workers, bar), strict=True))
        bar.finish()
    _continue_from_neighbours(found, case, a, f, workers, _closed_continued_point)
    applied = [p.damping for p in found.values() if isinstance(p, _Point)]
    k = applied[0] if applied else np.asarray(law.initial_damping(params), dtype=float)
    return StabilityChart(
        frequencies_hz=f,
        amplitudes_m=a,
        pattern=pattern,
        axis=axis,
        damping=k,
        marks_hz=mode_marks(params, np.asarray(law.initial_damping(params), dtype=float)),
        cab=params.name,
        law=describe(law),
        method=how,
        analysed_frequencies_hz=analysed,
        **_gathered(found, (a.size, f.size)),
    )


def _gathered(found: dict, shape: tuple[int, int]) -> dict:
    """The chart's per-point fields from the points ``found`` ({(i, j): _Point or
    NoVerdict}): ``max_multiplier``, ``growth_rate_per_s`` (NaN without a verdict) and the
    text fields."""
    mu, rate = np.full(shape, np.nan), np.full(shape, np.nan)
    text = {name: np.full(shape, "", dtype=object) for name in _TEXT_FIELDS}
    for (i, j), point in found.items():
        if isinstance(point, NoVerdict):
            text["reason"][i, j], text["no_verdict_kind"][i, j] = point.reason, point.kind
        else:
            mu[i, j], rate[i, j] = point.max_multiplier, point.growth_rate_per_s
            text["motion"][i, j], text["kind"][i, j] = point.motion, point.kind
            text["found_by"][i, j] = point.found_by
    return {
        "max_multiplier": mu,
        "growth_rate_per_s": rate,
        **{name: value.astype(str) for name, value in text.items()},
    }


def _closed_point(task):
    """One closed-loop chart point in a worker: a :class:`_Point` (its ``x0`` the applied
    k_z) or the :class:`NoVerdict`."""
    case, amplitude, frequency, settle_periods = task
    params, _, _, law, how, settings = case
    try:
        s = stability(
            params,
            _sine(case, amplitude, frequency),
            law=law,
            method=how,
            settings=settings,
            settle_periods=settle_periods,
        )
    except NoVerdictError as e:
        return e.reason
    return _closed(s)


def _closed(s) -> _Point:
    """A closed-loop verdict as a chart point: its ``start`` the map's state to continue a
    neighbour from (the orbit's, or the Lyapunov pair's end), its ``damping`` the applied
    k_z."""
    if s.orbit is not None:
        state = np.array(s.orbit.x0)
    else:
        state = np.array(s.lyapunov.state)
        state = np.delete(state, 16)  # the map's state: the clock left out
    return _Point(
        s.max_multiplier,
        s.growth_rate_per_s,
        s.motion,
        s.kind,
        s.found_by,
        state,
        s.damping.copy(),
    )


def _closed_continued_point(task):
    """One closed-loop chart point from its neighbours' states ``(A, f, state)`` in turn
    (``"ad"``: Newton's method from the neighbour's orbit; ``"lyapunov"``: settled from
    the neighbour's response, then the pair): the first :class:`_Point` found,
    ``found_by`` saying from where and why there was none from rest, else the last
    :class:`NoVerdict`."""
    case, amplitude, frequency, starts, from_rest = task
    params, _, _, law, how, settings = case
    failed = None
    for a0, f0, state in starts:
        start = {"x_guess": state} if how == AD else {"settle_from": state}
        try:
            s = closed_loop_stability(
                params, _sine(case, amplitude, frequency), law, method=how, settings=settings,
                **start,
            )  # fmt: skip
        except NoVerdictError as e:
            failed = e.reason
            continue
        where = f"continued from {f0:g} Hz, {1e3 * a0:g} mm"
        found_by = s.found_by.replace("from the guess", where)
        found_by = found_by.replace("the given state", "its response")
        if not found_by.startswith("continued"):
            found_by = f"{where}: {found_by}"
        return dataclasses.replace(_closed(s), found_by=f"{found_by}; from rest, {from_rest}")
    return failed


#: The chart's fields of text, one per point.
_TEXT_FIELDS = ("motion", "kind", "reason", "no_verdict_kind", "found_by")


@dataclass(frozen=True)
class _Point:
    """A chart point's verdict, as a worker returns it (small, picklable)."""

    max_multiplier: float
    growth_rate_per_s: float
    motion: str
    kind: str
    found_by: str
    #: The state a neighbour is continued from: the orbit's start (open loop), the closed
    #: loop map's state (its orbit's, or where the Lyapunov pair ended).
    start: np.ndarray
    #: The k_z the law applied [N s/m] (closed loop; None in the open loop).
    damping: np.ndarray | None = None


def _continue_from_neighbours(found: dict, case, a, f, workers: int, worker=None) -> None:
    """Replace, in ``found``, each :class:`NoVerdict` with a neighbour's continued orbit
    where one is found, in waves (a point found in one wave is a start for the next); a
    point left without says so in its reason. ``worker``: the task of one point (default
    :func:`_continued_point`, the open loop's); a closed-loop chart's starts from its
    neighbours' :attr:`_Point.start`."""
    worker = _continued_point if worker is None else worker
    tried: dict = {}
    while True:
        wave = []
        for (i, j), point in found.items():
            if not isinstance(point, NoVerdict):
                continue
            starts = [
                (n, found[n])
                for n in ((i - 1, j), (i + 1, j), (i, j - 1), (i, j + 1))
                if n in found and isinstance(found[n], _Point) and n not in tried.get((i, j), ())
            ]
            if starts:
                tried.setdefault((i, j), set()).update(n for n, _ in starts)
                start = [(float(a[n[0]]), float(f[n[1]]), p.start) for n, p in starts]
                wave.append(((i, j), (case, float(a[i]), float(f[j]), start, point.reason)))
        if not wave:
            break
        results = _run_points(worker, [t for _, t in wave], workers, None)
        for (ij, _), result in zip(wave, results, strict=True):
            if isinstance(result, _Point):
                found[ij] = result
            else:
                found[ij] = _with_continuation(found[ij], result)


def _with_continuation(first: NoVerdict, failed: NoVerdict) -> NoVerdict:
    """``first``, its reason saying that continuation from the neighbours failed too."""
    if "; continuation from" in first.reason:  # a later wave: keep the first account
        return first
    return dataclasses.replace(
        first,
        reason=f"{first.reason}; continuation from the neighbours failed too ({failed.reason})",
    )


def _run_points(function, tasks: list, workers: int, bar, points=None) -> list:
    """``function(task)`` of every task, in order: in ``workers`` processes, in chunks of
    about a 64th of the tasks (at most 8, so the bar moves), each chunk reported to
    ``bar`` (if any) as it finishes, ``points(task)`` grid points a task (default 1)."""
    points = (lambda task: 1) if points is None else points
    if workers <= 1 or len(tasks) <= 1:
        results = []
        for task in tasks:
            results.append(function(task))
            if bar is not None:
                bar.advance(points(task))
        return results
    size = min(8, max(1, len(tasks) // 64))
    chunks = [(k, tasks[k : k + size]) for k in range(0, len(tasks), size)]
    results: list = [None] * len(tasks)
    pool = ProcessPoolExecutor(max_workers=workers)
    work = functools.partial(_chart_points, function)
    with Tasks(pool, work, [chunk for _, chunk in chunks]) as running:
        for j, rows in running.finished():
            k = chunks[j][0]
            results[k : k + len(rows)] = rows
            if bar is not None:
                bar.advance(sum(points(task) for task in tasks[k : k + len(rows)]))
    return results


def _chart_points(function, tasks: list) -> list:
    """A chunk of chart points in a worker."""
    return [function(task) for task in tasks]


def _sine(case, amplitude: float, frequency: float) -> Sine:
    pattern, axis = case[1], case[2]
    return Sine(amplitude_m=amplitude, frequency_hz=frequency, pattern=pattern, axis=axis)


def _point(s) -> _Point:
    return _Point(
        s.max_multiplier, s.growth_rate_per_s, s.motion, s.kind, s.found_by, s.orbit.x0.copy()
    )


def _chart_point(task):
    """One chart point from rest in a worker: a :class:`_Point` or the :class:`NoVerdict`."""
    case, amplitude, frequency, settle_periods = task
    params, _, _, k, bump_stops = case
    try:
        s = stability(
            params,
            _sine(case, amplitude, frequency),
            np.array(k),
            settle_periods=settle_periods,
            bump_stops=bump_stops,
        )
    except NoVerdictError as e:
        return e.reason
    return _point(s)


#: Points of a chart from which ``lanes=None`` builds the lane libraries where the disk
#: cache does not hold them yet [-]: building them takes about 70 s, once, and lanes save
#: about 0.04 s a point on two workers.
LANES_BUILD_PAYS_POINTS = 1000


def _asks_for_lanes(lanes: bool | None, points: int) -> bool:
    """Whether a chart of ``points`` runs in lanes where the processor has them (``lanes``
    as :func:`stability_chart` takes it, checked): True, or None and at least
    :data:`LANES_BUILD_PAYS_POINTS` points."""
    if lanes is not None and not isinstance(lanes, bool | np.bool_):
        raise ParameterError(f"lanes = {lanes!r}: expected True, False or None")
    return bool(lanes) if lanes is not None else points >= LANES_BUILD_PAYS_POINTS


def chart_lanes(
    params: CabParams, axis: str, bump_stops: bool, lanes: bool | None, points: int = 0
) -> int:
    """The points per compiled call of a chart of ``points`` with fixed dampers (``lanes``
    as :func:`stability_chart` takes it): :func:`~cabctl.sim.lanes.lane_width`, with the
    lane libraries loaded here, before the workers (built where ``lanes`` is True, or None
    and the chart has :data:`LANES_BUILD_PAYS_POINTS` or more); 1 where lanes are off or
    cannot be had."""
    if not _asks_for_lanes(lanes, points):
        return 1
    width = lane_width()
    if width < 2:
        return 1
    maps, _ = lane_maps(params, axis, bool(bump_stops), 1.0, width, SETTLE_STEP_S, build=True)
    return width if maps is not None else 1


def _chart_column(task) -> list:
    """The points of one frequency column (or a block of it) from rest in a worker, their
    searches' period maps evaluated in vector lanes (:func:`lane_searches`): per amplitude a
    :class:`_Point` or the :class:`NoVerdict`; one point at a time where the lane
    libraries are not in the cache."""
    case, amplitudes, frequency, settle_periods, width = task
    params, _, axis, k, bump_stops = case
    maps, _ = lane_maps(
        params, axis, bool(bump_stops), 1.0 / frequency, width, SETTLE_STEP_S, build=False
    )
    if maps is None:
        return [_chart_point((case, a, frequency, settle_periods)) for a in amplitudes]
    damping = resolve_damping(params, np.array(k))
    searches = [
        OrbitSearch(params, _sine(case, a, frequency), damping, bump_stops, False)
        for a in amplitudes
    ]
    done = lane_searches(maps, searches, [s.from_rest_requests(settle_periods) for s in searches])
    return [r if isinstance(r, NoVerdict) else _point(r) for r in done]


#: How close a chart's point in vector lanes comes to the one-point path's, where the search
#: from rest is well conditioned (:func:`stability_chart`'s ``lanes``): ``max_multiplier``
#: within this relative [-], the growth rate within this over the period [1/s]. Newton's
#: method stops at a residual of 1e-10 of the state, from starts that differ by rounding,
#: so the two orbits differ by that residual times ``|(M - I)^-1|`` and the multipliers by
#: that times their sensitivity to the state (large for an orbit that strikes the stops);
#: measured on the command line's 40 x 30 chart: up to 2e-11 relative.
LANES_RTOL = 1e-9

#: Searches in flight per lane of :func:`lane_searches` [-]: with more searches than
#: lanes, the map most of them wait for fills more of the lanes.
SEARCHES_PER_LANE = 2


def lane_searches(maps: LaneMaps, searches: list, requests: list) -> list:
    """Run the generators ``requests`` of the :class:`OrbitSearch` ``searches`` (one each,
    e.g. :meth:`OrbitSearch.from_rest_requests`), evaluating their period maps in the
    vector lanes of ``maps``: of the searches in flight (:data:`SEARCHES_PER_LANE` per
    lane), those waiting for the map most of them wait for are answered together, up to
    :attr:`LaneMaps.lanes` per call, lowest first; a search that ends frees its place for
    the next. Requests of kind ``"within"`` (rare: a failed search's evidence) are
    answered one at a time. Returns per search its :class:`Stability` or, where it raised
    a :class:`~cabctl.core.errors.NoVerdictError`, the :class:`NoVerdict`."""
    results: list = [None] * len(searches)
    waiting: dict[int, tuple] = {}
    queue = list(range(len(searches)))[::-1]

    def resume(i: int, answer=None, first: bool = False) -> None:
        try:
            request = next(requests[i]) if first else requests[i].send(answer)
        except StopIteration as done:
            results[i] = done.value
        except NoVerdictError as e:
            results[i] = e.reason
        else:
            waiting[i] = request

    for s in searches:
        if s.steps != maps.steps:
            raise ValueError(f"{s.steps} steps a period against the lanes' {maps.steps}")
    while queue or waiting:
        while queue and len(waiting) < SEARCHES_PER_LANE * maps.lanes:
            resume(queue.pop(), first=True)
        for i in [i for i, (kind, _) in waiting.items() if kind == "within"]:
            resume(i, searches[i].answer(waiting.pop(i)))
        if not waiting:
            continue
        kinds = [kind for kind, _ in waiting.values()]
        kind = max(LANE_KINDS, key=kinds.count)
        batch = sorted(i for i, (k, _) in waiting.items() if k == kind)[: maps.lanes]
        states = [waiting.pop(i)[1] for i in batch]
        answers = maps.evaluate(kind, states, [searches[i].forcing for i in batch])
        for i, answer in zip(batch, answers, strict=True):
            resume(i, answer)
    return results


def _continued_point(task):
    """One chart point continued from its neighbours ``(A, f, x0)`` in turn: the first
    :class:`_Point` found (``found_by`` adding why there was none from rest), else the
    last neighbour's :class:`NoVerdict`."""
    case, amplitude, frequency, starts, from_rest = task
    params, _, _, k, bump_stops = case
    failed = None
    for a0, f0, x0 in starts:
        try:
            s = stability_by_continuation(
                params,
                _sine(case, amplitude, frequency),
                np.array(k),
                _sine(case, a0, f0),
                x0,
                bump_stops=bump_stops,
            )
        except NoVerdictError as e:
            failed = e.reason
            continue
        return dataclasses.replace(_point(s), found_by=f"{s.found_by}; from rest, {from_rest}")
    return failed
