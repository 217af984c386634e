"""Stability charts of the cab: the largest Floquet multiplier over frequency and amplitude.

:func:`stability_chart` runs :func:`~cabctl.floquet.cab_stability.stability` from rest at
each point of a grid of sine frequencies and amplitudes, in worker processes;
:func:`mode_marks` and :func:`draw_marks` give and draw the mode frequencies and twice them
(the forced and the principal parametric resonances) a chart or a frequency response marks.
"""

from __future__ import annotations

from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass

import numpy as np

from cabctl.cab.params import CabParams
from cabctl.core.errors import ParameterError, SimulationError
from cabctl.core.plotting import new_figure
from cabctl.core.progress import progress_for
from cabctl.core.signals import AXES, MOUNT_PATTERNS
from cabctl.core.validation import check_choice, check_number
from cabctl.excitation import Sine
from cabctl.floquet.cab_period_map import variational_chunk
from cabctl.floquet.cab_stability import resolve_damping, stability
from cabctl.linear.modes import coupled_modes

__all__ = [
    "MARKED_MODES",
    "MAX_CHART_POINTS",
    "StabilityChart",
    "draw_marks",
    "mode_marks",
    "stability_chart",
]


#: Largest stability-chart grid [points].
MAX_CHART_POINTS = 40_000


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

    @property
    def unstable(self) -> np.ndarray:
        """Where the periodic response is unstable, ``|mu|_max > 1`` (n_a, n_f)."""
        with np.errstate(invalid="ignore"):
            return self.max_multiplier > 1.0

    @property
    def no_orbit(self) -> np.ndarray:
        """Where no periodic orbit was found, so there is no verdict (n_a, n_f)."""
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
            "unstable_ranges_m": [[list(b) for b in bands] for bands in self.unstable_ranges()],
        }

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
        if missing.any():  # no verdict: grey and hatched, never the white of zero growth
            from matplotlib.colors import ListedColormap

            grey = np.ma.masked_where(~missing, np.ones_like(rate))
            ax.pcolormesh(f, a, grey, shading="nearest", cmap=ListedColormap(["0.6"]))
            ff, aa = np.meshgrid(f, a)
            ax.scatter(
                ff[missing],
                aa[missing],
                marker="x",
                color="0.2",
                s=18,
                label=f"no periodic orbit: no verdict ({int(missing.sum())} points)",
            )
        if np.nanmax(self.max_multiplier) > 1.0 > np.nanmin(self.max_multiplier):
            ax.contour(f, a, self.max_multiplier, levels=[1.0], colors="k", linewidths=1.5)
        draw_marks(ax, self.marks_hz, f[0], f[-1], label_at=a[-1], ha="right")
        if point is not None:
            ax.plot(point[0], 1e3 * point[1], "k*", ms=14, label="scenario")
        if ax.get_legend_handles_labels()[0]:
            ax.legend(loc="upper left", bbox_to_anchor=(0.0, -0.12), fontsize=8, ncols=2)
        k = ", ".join(f"{v / 1e3:g}" for v in np.unique(self.damping))
        ax.set_title(
            f"Floquet stability, {self.cab} cab, frame {self.pattern} ({self.axis}), "
            f"k_z = {k} kN s/m (black: |μ| = 1)"
        )
        ax.set_xlabel("excitation frequency [Hz]")
        ax.set_ylabel("excitation amplitude [mm]")
        return fig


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
    try:
        items = [float(v) for v in np.asarray(values, dtype=float).ravel()]
    except (TypeError, ValueError):
        raise ParameterError(f"{name}: expected numbers [{unit}]") from None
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
    settle_periods: int = 10,
    bump_stops: bool = True,
    progress=False,
) -> StabilityChart:
    """The largest Floquet multiplier over a grid of sine frequencies and amplitudes.

    Each point is the periodic response the cab settles to from rest: ``settle_periods``
    forcing periods simulated from the design pose, then Newton's method from there
    (:func:`stability`); so where a bent-over resonance has several responses, the chart
    shows the one a rig started at that point would find (the others are the frequency
    response's branches). Points run in ``workers`` processes (the compiled libraries are
    shared through the cache); one whose orbit is not found is NaN.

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
    settle_periods : int
        Forcing periods simulated from rest before the orbit search.
    bump_stops : bool
        Model the end stops.
    progress : bool or callable
        ``True``: a progress line on stderr (on a terminal); a callable
        ``progress(done, total)``: called with the grid points done [points]
        (:func:`cabctl.core.progress.progress_for`); default nothing.
    """
    pattern = check_choice("pattern", pattern, MOUNT_PATTERNS)
    axis = check_choice("axis", axis, AXES)
    f = _check_grid("frequencies_hz", frequencies_hz, "Hz", positive=True)
    a = _check_grid("amplitudes_m", amplitudes_m, "m", positive=False)
    if f.size * a.size > MAX_CHART_POINTS:
        raise ParameterError(
            f"grid of {f.size} x {a.size} = {f.size * a.size} points: at most {MAX_CHART_POINTS}"
        )
    k = resolve_damping(params, damping)
    shape = (a.size, f.size)
    mu = np.full(shape, np.nan)
    rate = np.full(shape, np.nan)
    motion = np.full(shape, "", dtype=object)
    kind = np.full(shape, "", dtype=object)
    variational_chunk(params, axis, bool(bump_stops))  # build once, before the workers

    points = [(i, j) for j in range(f.size) for i in range(a.size)]
    tasks = [
        (params, float(a[i]), float(f[j]), pattern, axis, tuple(k), settle_periods, bump_stops)
        for i, j in points
    ]
    with progress_for(progress, len(tasks), label="stability chart") as bar:
        results = _run_points(tasks, int(workers), bar)
        bar.finish()
    for (i, j), result in zip(points, results, strict=True):
        if result is not None:
            mu[i, j], rate[i, j], motion[i, j], kind[i, j] = result
    marks = mode_marks(params, k)
    return StabilityChart(
        frequencies_hz=f,
        amplitudes_m=a,
        max_multiplier=mu,
        growth_rate_per_s=rate,
        motion=motion.astype(str),
        kind=kind.astype(str),
        pattern=pattern,
        axis=axis,
        damping=k,
        marks_hz=marks,
        cab=params.name,
    )


def _run_points(tasks: list, workers: int, bar) -> list:
    """The result of every task, in order: in ``workers`` processes, in chunks of about a
    64th of the grid (at most 8 points, so the bar moves), each chunk reported to ``bar``
    as it finishes."""
    if workers <= 1 or len(tasks) <= 1:
        results = []
        for task in tasks:
            results.append(_chart_point(task))
            bar.advance(1)
        return results
    size = min(8, max(1, len(tasks) // 64))
    chunks = [(k, tasks[k : k + size]) for k in range(0, len(tasks), size)]
    results: list = [None] * len(tasks)
    with ProcessPoolExecutor(max_workers=workers) as pool:
        pending = {pool.submit(_chart_points, chunk): k for k, chunk in chunks}
        while pending:
            done, _ = wait(pending, return_when=FIRST_COMPLETED)
            for future in done:
                k = pending.pop(future)
                rows = future.result()
                results[k : k + len(rows)] = rows
                bar.advance(len(rows))
    return results


def _chart_points(tasks: list) -> list:
    """A chunk of chart points in a worker."""
    return [_chart_point(task) for task in tasks]


def _chart_point(task):
    """One chart point in a worker: ``(|mu|max, growth rate, motion, kind)`` or None."""
    params, amplitude, frequency, pattern, axis, k, settle_periods, bump_stops = task
    sine = Sine(amplitude_m=amplitude, frequency_hz=frequency, pattern=pattern, axis=axis)
    try:
        s = stability(
            params, sine, np.array(k), settle_periods=settle_periods, bump_stops=bump_stops
        )
    except SimulationError:
        return None
    return s.max_multiplier, s.growth_rate_per_s, s.motion, s.kind
