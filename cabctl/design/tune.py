"""Tuning a damper law: the least seat vibration on a road, within a stroke limit, stable.

:func:`tune` chooses the numeric parameters of one law -- passive ``k_z``
(:class:`controllers.Passive`, one value or one per axle), the on-off skyhook's ``k_sky``
(:class:`controllers.SkyhookOnOff`, likewise) or the triggered law's detector thresholds
``alarm_level``, ``release_level`` and ``drift_per_s`` (:class:`controllers.LyapunovTriggered`,
calm at ``k_min``) -- to

    minimise   a_w, the ISO 2631-1 seat value on the road (mean over the road's seeds),
    subject to the largest mount stroke on the road (over every seed) <= the stroke limit,
               and staying stable on the instability scenario.

Stability is judged two ways, by what the law is:

- **passive dampers, by Floquet** (:func:`cabctl.floquet.stability`): with fixed ``k_z`` the
  cab under the scenario's steady sine has a periodic response whose largest Floquet
  multiplier decides exactly whether a disturbance grows; required ``|mu|max <=
  max_multiplier`` (1 by default). The orbit is searched from the state ten forcing periods
  into a run from rest, which keeps a left-right symmetric cab on its symmetric (non-rolling)
  response, the one whose roll stability is the question.
- **switching laws, by simulation**: an on-off or triggered law has no fixed damping and a
  state of its own (latches, filters, timers); its closed loop switches, so it has no smooth
  period map to take multipliers of. The instability scenario is simulated from its initial
  roll (1 mrad on ``parametric_roll``) and the peak roll must stay within
  ``roll_limit_rad`` (default twice the initial roll): a stable loop never rolls beyond its
  start (the forcing is a symmetric heave), an unstable one grows tenfold (10.2 mrad at
  ``k_min`` over the scenario's 60 s).

The search (``method``):

- ``"refine"`` (default): a coarse grid over the bounds, every point one batch of
  :func:`cabctl.sim.batch.sweep` runs (both threads, one compiled library), then rounds of grid
  refinement: each round evaluates the 3^d grid at half the previous spacing around the best
  point so far, so the spacing after ``r`` rounds is the coarse one over 2^r. It needs no
  gradient and no smoothness -- on-off laws and end stops make the objective kinked and
  rough -- it handles the constraints as a filter (only feasible points can be the answer;
  a bound constraint's edge is approached within the final spacing), and each round is one
  parallel batch.
- ``"brent"`` (one parameter): the same coarse grid, then :func:`scipy.optimize.
  minimize_scalar` (bounded Brent) within the two grid cells around the best point, whose
  ends are first moved to the constraint's edge where a neighbour is infeasible
  (:func:`scipy.optimize.brentq` on the constraint margin); one run per evaluation, so it
  takes fewer runs on a smooth objective but no parallel batches.
- ``"grid"``: the coarse grid alone (``points`` per parameter): the brute-force reference.

Every method answers with the best *feasible* point evaluated (ties: the one nearest the
default); with none, the result says so (``feasible`` False, the least violating point as
``optimum``) and :meth:`TuneResult.require_feasible` raises. Everything is deterministic:
the road's seeds are fixed, the grids are fixed, the search has no random step.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from cabctl.cab.params import CabParams
from cabctl.core.errors import ParameterError, SimulationError
from cabctl.core.plotting import new_figure
from cabctl.core.signals import MOUNT_NAMES
from cabctl.core.text import Column, format_table
from cabctl.core.validation import check_choice, check_number
from cabctl.design.scenarios import Scenario

#: The laws :func:`tune` tunes.
LAWS = ("passive", "skyhook", "triggered")
#: The search methods (module docstring).
METHODS = ("refine", "brent", "grid")
#: The objective and the stroke metric (:data:`cabctl.sim.metrics.METRICS`).
OBJECTIVE = "seat_weighted_rms_m_s2"
STROKE = "max_mount_stroke_m"
PEAK_ROLL = "peak_roll_rad"
#: Bounds of the triggered law's thresholds by default: ``(low, high)`` [-], [-], [1/s].
TRIGGERED_BOUNDS = {
    "alarm_level": (0.05, 3.0),
    "release_level": (0.0, 1.0),
    "drift_per_s": (0.0, 1.0),
}
_TRIGGERED_UNITS = {"alarm_level": "-", "release_level": "-", "drift_per_s": "1/s"}
#: Coarse grid points per parameter and refinement rounds by default, by the number of
#: tuned parameters: the final spacing is 1/640, 1/192 and 1/64 of each range.
DEFAULT_POINTS = {1: 11, 2: 7, 3: 5}
DEFAULT_ROUNDS = {1: 6, 2: 5, 3: 4}
#: Road horizon when the road is a spec without a natural length [s].
DEFAULT_ROAD_T_END = 30.0
#: Initial roll of the instability run when the instability is a spec, not a scenario [rad].
DEFAULT_INITIAL_ROLL = 1e-3
#: Horizon of the instability run when the instability is a spec, not a scenario [s].
DEFAULT_INSTABILITY_T_END = 60.0
#: Forcing periods simulated from rest before the Floquet orbit search (then more, once,
#: if Newton's method does not converge from there).
FLOQUET_SETTLE_TRIES = (10, 40)
#: Most coarse grid points and refinement rounds accepted.
MAX_POINTS = 101
MAX_ROUNDS = 20


# ------------------------------------------------------------------------------ inputs
@dataclass(frozen=True)
class TunedParameter:
    """One tuned number.

    Attributes
    ----------
    name : str
        Its name (``k_z``, ``k_z_front``, ``k_sky``, ``alarm_level``, ...).
    unit : str
        Its unit.
    low, high : float
        The search bounds [unit].
    default : float or None
        The default law's value [unit]; None where the default is not one point of this
        space (the cab's own k_z differs per axle, but one k_z is tuned).
    """

    name: str
    unit: str
    low: float
    high: float
    default: float | None = None

    def to_dict(self) -> dict:
        """JSON-ready description."""
        return dataclasses.asdict(self)


@dataclass(frozen=True)
class StabilityCriterion:
    """How staying stable is judged.

    Attributes
    ----------
    kind : str
        ``"floquet"`` (passive: ``|mu|max`` of the periodic response below ``limit``),
        ``"simulation"`` (switching laws: the peak roll of a run below ``limit``) or
        ``"none"``.
    case : Scenario or None
        The instability scenario.
    limit : float
        ``max_multiplier`` [-] or ``roll_limit_rad`` [rad].
    """

    kind: str
    case: Scenario | None = None
    limit: float = math.nan

    @property
    def quantity(self) -> str:
        """What is compared with the limit, with its unit."""
        return {"floquet": "max |multiplier| [-]", "simulation": "peak roll [rad]"}.get(
            self.kind, "-"
        )

    def to_dict(self) -> dict:
        """JSON-ready description."""
        return {
            "kind": self.kind,
            "case": None if self.case is None else self.case.to_dict(),
            "quantity": self.quantity,
            "limit": None if self.kind == "none" else self.limit,
        }


# ------------------------------------------------------------------------------ results
@dataclass(frozen=True)
class TunePoint:
    """One law evaluated against the objective and the constraints.

    Attributes
    ----------
    label : str
        ``"optimum"`` or ``"default"``.
    values : dict
        The tuned parameters by name [their units]; for a default outside the tuned space
        (one k_z, the cab's per axle), the default law's own values.
    law : ControlLaw
        The law evaluated.
    seat_weighted_rms_m_s2 : float
        a_w on the road, mean over the seeds [m/s^2].
    max_mount_stroke_m : float
        Largest mount stroke on the road, over the seeds [m].
    stability : float or None
        ``|mu|max`` [-] (Floquet) or the peak roll [rad] (simulation); None unchecked.
    stroke_ok, stable : bool
        Whether each constraint holds (``stable`` is True when unchecked).
    note : str
        Why a point is infeasible beyond its numbers (``"diverged"``, ``"no periodic
        orbit found"``), else empty.
    """

    label: str
    values: dict
    law: object
    seat_weighted_rms_m_s2: float
    max_mount_stroke_m: float
    stability: float | None
    stroke_ok: bool
    stable: bool
    note: str = ""

    @property
    def feasible(self) -> bool:
        """Both constraints hold."""
        return self.stroke_ok and self.stable

    def to_dict(self) -> dict:
        """JSON-ready summary."""
        return {
            "values": dict(self.values),
            "law": getattr(self.law, "label", type(self.law).__name__),
            "seat_weighted_rms_m_s2": _finite_or_none(self.seat_weighted_rms_m_s2),
            "max_mount_stroke_m": _finite_or_none(self.max_mount_stroke_m),
            "stability": None if self.stability is None else _finite_or_none(self.stability),
            "stroke_ok": self.stroke_ok,
            "stable": self.stable,
            "feasible": self.feasible,
            "note": self.note,
        }


@dataclass(frozen=True, eq=False)
class Trace:
    """Every point a search evaluated, in order.

    Attributes
    ----------
    points : ndarray, shape (n, d)
        The tuned parameters of each point [their units].
    objective : ndarray (n)
        The objective [m/s^2 for :func:`tune`].
    margin : ndarray (n)
        The constraint margin [-]: the largest relative excess over a limit, ``max_c
        (value_c - limit_c) / limit_c``; feasible where ``<= 0``; +inf for a run that
        diverged or a stability that could not be decided.
    stage : ndarray of int (n)
        0 for the coarse grid, 1, 2, ... for the refinement round (or the order of the
        Brent and edge evaluations, all 1).
    best : int
        Index of the answer: the best feasible point, or the least violating one.
    spacing : ndarray (d)
        The final grid spacing of each parameter [their units] (the coarse one for
        ``"grid"``; Brent's ``xatol`` for ``"brent"``).
    """

    points: np.ndarray
    objective: np.ndarray
    margin: np.ndarray
    stage: np.ndarray
    best: int
    spacing: np.ndarray

    @property
    def feasible(self) -> np.ndarray:
        """Where the constraints hold."""
        return self.margin <= 0.0

    def __len__(self) -> int:
        return len(self.objective)


@dataclass(frozen=True, eq=False)
class TuneResult:
    """The tuned law against its defaults.

    Attributes
    ----------
    law : str
        ``"passive"``, ``"skyhook"`` or ``"triggered"``.
    parameters : tuple of TunedParameter
        The tuned numbers and their bounds.
    optimum : TunePoint
        The best feasible point (or, if ``feasible`` is False, the least violating one).
    default : TunePoint
        The default law's parameters, evaluated the same way.
    feasible : bool
        Whether any point met the constraints.
    method : str
        The search (:data:`METHODS`).
    road : tuple of Scenario
        The road runs of each evaluation (one per seed).
    stroke_limit_m : float
        The stroke limit [m].
    stability : StabilityCriterion
        How stability was judged.
    trace : Trace
        Every point evaluated, with the stroke and stability of each in ``stroke_m`` and
        ``stability_values``.
    stroke_m, stability_values : ndarray (n)
        Largest stroke [m] and stability quantity (``|mu|max`` [-] or peak roll [rad];
        NaN where unchecked) of each traced point.
    info : dict
        ``evaluations`` (points), ``road_runs``, ``instability_runs``, ``floquet_orbits``,
        ``seconds``, ``spacing`` per parameter.
    """

    law: str
    parameters: tuple[TunedParameter, ...]
    optimum: TunePoint
    default: TunePoint
    feasible: bool
    method: str
    road: tuple[Scenario, ...]
    stroke_limit_m: float
    stability: StabilityCriterion
    trace: Trace
    stroke_m: np.ndarray
    stability_values: np.ndarray
    info: dict

    @property
    def names(self) -> tuple[str, ...]:
        """The tuned parameters' names."""
        return tuple(p.name for p in self.parameters)

    @property
    def improvement(self) -> float:
        """Relative change of a_w from the default to the optimum [-] (negative: better)."""
        return self.optimum.seat_weighted_rms_m_s2 / self.default.seat_weighted_rms_m_s2 - 1.0

    def require_feasible(self) -> TuneResult:
        """The result itself if a point met the constraints.

        Raises
        ------
        ParameterError
            No point did: the message names the constraint that failed, its limit and the
            least violating point.
        """
        if self.feasible:
            return self
        o = self.optimum
        where = ", ".join(f"{p.name} = {o.values[p.name]:.4g} [{p.unit}]" for p in self.parameters)
        space = ", ".join(f"{p.name} {p.low:g} .. {p.high:g} [{p.unit}]" for p in self.parameters)
        failed = []
        if not o.stroke_ok:
            failed.append(
                f"stroke_limit_m = {self.stroke_limit_m:g} [m] not reached: the largest "
                f"stroke is {1e3 * o.max_mount_stroke_m:.1f} mm at best"
            )
        if not o.stable:
            value = "undecided" if o.stability is None else f"{o.stability:.4g}"
            failed.append(
                f"stability ({self.stability.quantity} <= {self.stability.limit:g}): "
                f"{value}{f', {o.note}' if o.note else ''}"
            )
        raise ParameterError(
            f"tune {self.law}: no feasible point in {space}; {'; '.join(failed)} (least "
            f"violating point: {where}); relax the limit or widen the bounds"
        )

    def to_dict(self) -> dict:
        """JSON-ready summary: the set-up, optimum and default, every evaluation."""
        names = self.names
        return {
            "law": self.law,
            "method": self.method,
            "parameters": [p.to_dict() for p in self.parameters],
            "objective": OBJECTIVE,
            "road": [c.to_dict() for c in self.road],
            "stroke_limit_m": self.stroke_limit_m,
            "stability": self.stability.to_dict(),
            "feasible": self.feasible,
            "optimum": self.optimum.to_dict(),
            "default": self.default.to_dict(),
            "improvement": _finite_or_none(self.improvement),
            "info": dict(self.info),
            "evaluations": [
                {
                    "values": dict(zip(names, map(float, x), strict=True)),
                    "seat_weighted_rms_m_s2": _finite_or_none(self.trace.objective[i]),
                    "max_mount_stroke_m": _finite_or_none(self.stroke_m[i]),
                    "stability": _finite_or_none(self.stability_values[i]),
                    "feasible": bool(self.trace.feasible[i]),
                    "stage": int(self.trace.stage[i]),
                }
                for i, x in enumerate(self.trace.points)
            ],
        }

    def table(self) -> str:
        """The optimum against the default, as a text table."""
        units = {p.name: p.unit for p in self.parameters}
        stab = self.stability.kind != "none"
        columns = [
            Column("", 8),
            *(Column(f"{n} [{units[n]}]", None, ">", _value_format(units[n])) for n in self.names),
            Column("a_w [m/s2]", 11, ">", ".4f"),
            Column("stroke [mm]", 12, ">", ".1f"),
        ]
        if stab:
            title = "|mu|max [-]" if self.stability.kind == "floquet" else "roll [mrad]"
            columns.append(Column(title, 12, ">", ".3f"))
        columns.append(Column("feasible", 9, ">"))
        rows = []
        for point in (self.default, self.optimum):
            row = [point.label]
            for n in self.names:
                row.append(point.values.get(n, _per_axle_text(point.values)))
            row += [point.seat_weighted_rms_m_s2, 1e3 * point.max_mount_stroke_m]
            if stab:
                s = point.stability
                row.append(
                    None if s is None else s if self.stability.kind == "floquet" else 1e3 * s
                )
            row.append("yes" if point.feasible else "NO")
            rows.append(row)
        road = self.road[0]
        seeds = [getattr(c.excitation, "seed", None) for c in self.road]
        stability = {
            "floquet": f"Floquet |mu|max <= {self.stability.limit:g}",
            "simulation": f"peak roll <= {1e3 * self.stability.limit:.3g} mrad",
            "none": "not checked",
        }[self.stability.kind]
        where = "" if self.stability.case is None else f" on {self.stability.case.name}"
        title = [
            f"tune {self.law}: a_w on {road.name} ({road.t_end:g} s"
            + (f", seeds {', '.join(map(str, seeds))}" if len(seeds) > 1 else "")
            + f"), stroke <= {1e3 * self.stroke_limit_m:.1f} mm, stability {stability}{where}",
        ]
        text = format_table(columns, rows, title=title, sep="  ", rule="header")
        info = self.info
        spacing = ", ".join(
            f"{n} {s:.3g} {units[n]}" for n, s in zip(self.names, info["spacing"], strict=True)
        )
        footer = (
            f"{self.method}: {info['evaluations']} points, {info['road_runs']} road runs, "
            f"{info['instability_runs']} instability runs, {info['floquet_orbits']} Floquet "
            f"orbits, {info['seconds']:.1f} s; final spacing {spacing}; a_w "
            f"{100 * self.improvement:+.1f} % against the default"
        )
        if not self.feasible:
            footer += "; NO FEASIBLE POINT: the optimum row is the least violating one"
        return f"{text}\n{footer}"

    def plot(self):
        """Objective and constraints against each tuned parameter: every evaluated point
        (feasible filled, infeasible open), the limits, the optimum (star) and the default
        (diamond; a dashed line where it is not one point of the tuned space)."""
        from matplotlib.ticker import FuncFormatter

        stab = self.stability.kind != "none"
        rows = 3 if stab else 2
        d = len(self.parameters)
        fig = new_figure(max(8.0, 4.6 * d + 1.4), 2.6 * rows + 1.0)
        axes = np.atleast_2d(np.array(fig.subplots(rows, d, squeeze=False)))
        feasible = self.trace.feasible
        scale = 1e3 if self.stability.kind == "simulation" else 1.0
        series = [
            (self.trace.objective, 1.0, "seat a_w [m/s²]", None),
            (self.stroke_m, 1e3, "largest stroke [mm]", 1e3 * self.stroke_limit_m),
        ]
        if stab:
            label = "max |μ| [-]" if self.stability.kind == "floquet" else "peak roll [mrad]"
            series.append((self.stability_values, scale, label, scale * self.stability.limit))
        o, dflt = self.optimum, self.default
        o_vals = [o.seat_weighted_rms_m_s2, o.max_mount_stroke_m, o.stability]
        d_vals = [dflt.seat_weighted_rms_m_s2, dflt.max_mount_stroke_m, dflt.stability]
        for j, p in enumerate(self.parameters):
            x = self.trace.points[:, j]
            order = np.argsort(x, kind="stable")
            for i, (values, factor, ylabel, limit) in enumerate(series):
                ax = axes[i, j]
                y = factor * np.asarray(values, dtype=float)
                if d == 1:
                    ax.plot(x[order], y[order], color="0.6", lw=0.8, zorder=1)
                ax.plot(x[feasible], y[feasible], "o", ms=4, color="C0", label="feasible")
                ax.plot(
                    x[~feasible],
                    y[~feasible],
                    "o",
                    ms=4,
                    mfc="none",
                    color="C3",
                    label="infeasible",
                )
                if limit is not None:
                    line = ax.axhline(limit, color="C3", ls=":", lw=1.2, label="limit")
                    ax.legend(handles=[line], fontsize=7, loc="best")
                if o_vals[i] is not None:
                    ax.plot(
                        o.values[p.name], factor * o_vals[i], "*", ms=14, color="k", label="optimum"
                    )
                if d_vals[i] is not None:
                    if p.default is not None:
                        ax.plot(
                            p.default,
                            factor * d_vals[i],
                            "D",
                            ms=8,
                            mfc="none",
                            color="C2",
                            label="default",
                        )
                    else:
                        ax.axhline(factor * d_vals[i], color="C2", ls="--", lw=1.0, label="default")
                ax.set_ylabel(ylabel)
                finite = y[np.isfinite(y) & (y > 0)]
                if i == 0 and finite.size and finite.max() > 3 * finite.min():
                    ax.set_yscale("log")  # the soft end's a_w would flatten the rest
                    plain = FuncFormatter(lambda v, _: f"{v:g}")
                    ax.yaxis.set_major_formatter(plain)
                    ax.yaxis.set_minor_formatter(plain)
                ax.grid(True, alpha=0.3, which="both")
                if i == rows - 1:
                    ax.set_xlabel(f"{p.name} [{p.unit}]")
            axes[0, j].legend(fontsize=7, loc="best")
        verdict = "" if self.feasible else " -- no feasible point"
        fig.suptitle(
            f"Tuning {self.law} ({self.method}, {self.info['evaluations']} points){verdict}\n"
            f"seat a_w {o.seat_weighted_rms_m_s2:.3f} m/s² at the optimum, "
            f"{dflt.seat_weighted_rms_m_s2:.3f} m/s² by default"
        )
        return fig


def _finite_or_none(value) -> float | None:
    value = float(value)
    return value if math.isfinite(value) else None


def _value_format(unit: str):
    """A cell format for a tuned value (a number, or the default's per-mount text)."""
    spec = ".0f" if unit == "N s/m" else ".4g"
    return lambda v: v if isinstance(v, str) else format(v, spec)


def _per_axle_text(values: Mapping) -> str:
    """The default law's own per-mount values where they are not a tuned point."""
    k = values.get("per_mount")
    if k is None:
        return "-"
    return "/".join(f"{v:.0f}" for v in k)


# ------------------------------------------------------------------------------ search
def _rank(objective: np.ndarray, margin: np.ndarray, distance: np.ndarray) -> int:
    """Index of the best point: feasible first (then the least objective), else the least
    margin; ties go to the point nearest the default, then to the first evaluated."""
    infeasible = ~(margin <= 0.0)
    order = np.lexsort(
        (
            np.arange(len(objective)),
            distance,
            np.where(infeasible, 0.0, np.nan_to_num(objective, nan=np.inf)),
            np.where(infeasible, np.nan_to_num(margin, nan=np.inf), 0.0),
            infeasible,
        )
    )
    return int(order[0])


class _Evaluator:
    """Caches the evaluations of a batch function ``evaluate(X) -> (objective, margin)``
    by point, keeps them in order with their stage, and skips invalid points."""

    def __init__(self, evaluate, lows, highs, default=None, valid=None):
        self.evaluate = evaluate
        self.lows, self.highs = np.asarray(lows, float), np.asarray(highs, float)
        self.span = np.where(self.highs > self.lows, self.highs - self.lows, 1.0)
        self.default = None if default is None else np.asarray(default, float)
        self.valid = valid
        self.index: dict[tuple, int] = {}
        self.points: list[np.ndarray] = []
        self.objective: list[float] = []
        self.margin: list[float] = []
        self.stage: list[int] = []

    def key(self, x) -> tuple:
        return tuple(np.round((np.asarray(x, float) - self.lows) / self.span, 9))

    def __call__(self, X, stage: int) -> list[int]:
        """Evaluate the new valid points of ``X`` (in the bounds) as one batch; the indices
        of all the valid points of ``X``."""
        X = np.clip(np.atleast_2d(np.asarray(X, float)), self.lows, self.highs)
        if self.valid is not None:
            X = X[np.asarray(self.valid(X), dtype=bool)]
        new, seen = [], set()
        for x in X:
            k = self.key(x)
            if k not in self.index and k not in seen:
                seen.add(k)
                new.append(x)
        if new:
            objective, margin = self.evaluate(np.array(new))
            for x, f, m in zip(new, objective, margin, strict=True):
                self.index[self.key(x)] = len(self.points)
                self.points.append(np.array(x))
                self.objective.append(float(f))
                self.margin.append(float(m) if np.isfinite(f) else math.inf)
                self.stage.append(stage)
        return [self.index[self.key(x)] for x in X]

    def best(self) -> int:
        P = np.array(self.points)
        if self.default is None:
            distance = np.zeros(len(P))
        else:
            distance = np.linalg.norm((P - self.default) / self.span, axis=1)
        return _rank(np.array(self.objective), np.array(self.margin), distance)

    def trace(self, spacing) -> Trace:
        if not self.points:
            raise ParameterError("tune: no valid point in the bounds (nothing was evaluated)")
        return Trace(
            points=np.array(self.points),
            objective=np.array(self.objective),
            margin=np.array(self.margin),
            stage=np.array(self.stage),
            best=self.best(),
            spacing=np.asarray(spacing, float),
        )


def _coarse_grid(lows, highs, points: int) -> tuple[np.ndarray, np.ndarray]:
    """The full grid of ``points`` per parameter, and its spacing."""
    axes = [np.linspace(lo, hi, points) for lo, hi in zip(lows, highs, strict=True)]
    spacing = (np.asarray(highs) - np.asarray(lows)) / (points - 1)
    grid = np.array(np.meshgrid(*axes, indexing="ij")).reshape(len(axes), -1).T
    return grid, spacing


def refine_search(
    evaluate: Callable,
    lows: Sequence[float],
    highs: Sequence[float],
    points: int,
    rounds: int,
    *,
    default=None,
    valid: Callable | None = None,
) -> Trace:
    """Coarse grid, then grid refinement around the best point, each round one batch.

    Round ``r`` evaluates the 3^d points ``x* + {-1, 0, 1} h_r`` (clipped to the bounds),
    ``x*`` the best point so far (the best feasible, else the least violating) and ``h_r``
    the coarse spacing over ``2^r``. Points evaluated before are not evaluated again.

    Parameters
    ----------
    evaluate : callable
        ``evaluate(X) -> (objective, margin)`` for an array of points ``X`` (m, d): the
        objective (to minimise; NaN for a failed run) and the constraint margin (feasible
        where ``<= 0``).
    lows, highs : sequence of float
        Bounds of each parameter.
    points : int
        Coarse grid points per parameter (>= 2).
    rounds : int
        Refinement rounds (0: the coarse grid alone).
    default : sequence of float, optional
        Ties between equal objectives go to the point nearest it.
    valid : callable, optional
        ``valid(X) -> bool array``: points to evaluate at all (the others are skipped).

    Returns
    -------
    Trace
    """
    lows, highs = np.asarray(lows, float), np.asarray(highs, float)
    ev = _Evaluator(evaluate, lows, highs, default, valid)
    grid, spacing = _coarse_grid(lows, highs, points)
    ev(grid, 0)
    if not ev.points:
        raise ParameterError("tune: no valid point on the coarse grid (nothing was evaluated)")
    h = spacing
    d = len(lows)
    offsets = np.array(np.meshgrid(*([(-1.0, 0.0, 1.0)] * d), indexing="ij")).reshape(d, -1).T
    for r in range(1, rounds + 1):
        h = spacing / 2**r
        centre = ev.points[ev.best()]
        ev(centre + offsets * h, r)
    return ev.trace(h if rounds else spacing)


def brent_search(
    evaluate: Callable,
    low: float,
    high: float,
    points: int,
    xatol: float,
    *,
    default: float | None = None,
) -> Trace:
    """Coarse grid, then bounded Brent within the two cells around the best grid point.

    Where a neighbour of the best feasible grid point is infeasible, the bracket's end on
    that side is first moved to the constraint's edge (:func:`scipy.optimize.brentq` on the
    margin, to ``xatol``); Brent's method (:func:`scipy.optimize.minimize_scalar`, bounded)
    then minimises the objective, penalised outside the constraints, in the bracket. With
    no feasible grid point, it minimises the margin instead. One parameter only.

    Parameters
    ----------
    evaluate : callable
        As :func:`refine_search` (called with one point at a time after the grid).
    low, high : float
        Bounds.
    points : int
        Coarse grid points (>= 3).
    xatol : float
        Absolute tolerance of the edge and of Brent's method [the parameter's unit].
    default : float, optional
        As :func:`refine_search`.

    Returns
    -------
    Trace
    """
    from scipy.optimize import brentq, minimize_scalar

    ev = _Evaluator(evaluate, [low], [high], None if default is None else [default])
    grid, (h,) = _coarse_grid([low], [high], points)
    ev(grid, 0)
    best = ev.best()
    x_best = float(ev.points[best][0])

    def at(x: float) -> tuple[float, float]:
        i = ev([[x]], 1)[0]
        return ev.objective[i], ev.margin[i]

    def margin_of(x: float) -> float:
        m = at(x)[1]
        return m if math.isfinite(m) else 1e6

    feasible = ev.margin[best] <= 0.0
    ends = [max(low, x_best - h), min(high, x_best + h)]
    if feasible:
        for side, end in enumerate(ends):
            if end != x_best and not margin_of(end) <= 0.0:
                ends[side] = brentq(margin_of, x_best, end, xtol=xatol)

        def objective(x: float) -> float:
            f, m = at(x)
            if not math.isfinite(f):
                return 1e6
            return f if m <= 0.0 else f + (abs(f) + 1.0) * (1.0 + m)

    else:

        def objective(x: float) -> float:
            return margin_of(x)

    if ends[1] > ends[0]:
        minimize_scalar(objective, bounds=tuple(ends), method="bounded", options={"xatol": xatol})
    return ev.trace([xatol])


# ------------------------------------------------------------------------------ problem
def _axle_mounts() -> dict[str, list[int]]:
    return {
        axle: [i for i, m in enumerate(MOUNT_NAMES) if m.startswith(axle)]
        for axle in ("front", "rear")
    }


def _check_count(name: str, value, minimum: int, maximum: int) -> int:
    """``value`` as a whole number within ``minimum .. maximum``, or a ParameterError."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise ParameterError(f"{name} = {value!r}: expected a whole number [-]")
    if not minimum <= value <= maximum:
        raise ParameterError(f"{name} = {value!r} [-]: must be {minimum} .. {maximum}")
    return int(value)


def resolve_case(spec, params: CabParams, role: str, t_end=None) -> Scenario:
    """A :class:`~cabctl.design.scenarios.Scenario` from a scenario name
    (:data:`cabctl.design.scenarios.SCENARIOS`), an excitation spec string, an excitation or a
    scenario itself.

    Parameters
    ----------
    spec : str, Excitation or Scenario
        What to run.
    params : CabParams
        The cab (a scenario's frequencies follow its modes).
    role : str
        ``"road"`` or ``"instability"``: the field named in errors, and the default horizon
        and initial roll of a bare excitation.
    t_end : float, optional
        Horizon [s]; default the scenario's, the excitation's natural length, or
        :data:`DEFAULT_ROAD_T_END` / :data:`DEFAULT_INSTABILITY_T_END`.
    """
    from cabctl.design.scenarios import SCENARIOS, scenario
    from cabctl.excitation import Excitation
    from cabctl.sim.engine import as_excitation

    if isinstance(spec, str) and spec.strip() in SCENARIOS:
        spec = scenario(spec.strip(), params)
    if isinstance(spec, Scenario):
        case = spec
    else:
        if isinstance(spec, str) and ":" not in spec:
            import difflib

            close = difflib.get_close_matches(spec.strip(), list(SCENARIOS), n=1, cutoff=0.5)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise ParameterError(
                f"{role} = {spec!r}: neither a scenario ({', '.join(SCENARIOS)}) nor an "
                f"excitation spec KIND:key=value,...{hint}"
            )
        excitation = as_excitation(spec, role)
        if not isinstance(excitation, Excitation):
            raise ParameterError(f"{role} = {spec!r}: expected a scenario name or a spec")
        hint = excitation.duration_hint
        default_t = DEFAULT_ROAD_T_END if role == "road" else DEFAULT_INSTABILITY_T_END
        x0 = {} if role == "road" else {"theta": DEFAULT_INITIAL_ROLL}
        name = excitation.to_spec()
        case = Scenario(name, f"{role}: {name}", excitation, hint or default_t, x0)
    if t_end is not None:
        case = dataclasses.replace(
            case, t_end=check_number(f"{role} t_end", t_end, "s", positive=True)
        )
    return case


class _Problem:
    """The law's tuned space, its laws, and the batch evaluation of points."""

    def __init__(self, params, law, per_axle, bounds, road, stroke_limit, criterion, threads):
        self.params = params
        self.law = law
        self.per_axle = per_axle
        self.road = road
        self.stroke_limit = stroke_limit
        self.criterion = criterion
        self.threads = threads
        self.parameters = self._parameters(bounds)
        self.counts = {"road_runs": 0, "instability_runs": 0, "floquet_orbits": 0}
        self.stroke: dict[tuple, float] = {}
        self.stability: dict[tuple, float] = {}
        self.notes: dict[tuple, str] = {}

    # ------------------------------------------------------------------- the space
    def _parameters(self, bounds) -> tuple[TunedParameter, ...]:
        p = self.params
        k_min = float(np.max(p.damping_min))
        k_max = float(np.min(p.damping_max))
        if self.law == "triggered":
            if self.per_axle:
                raise ParameterError(
                    "per_axle = True: only passive k_z and skyhook k_sky are per axle; the "
                    "triggered law's thresholds are one set for the cab"
                )
            defaults = {
                f.name: f.default
                for f in dataclasses.fields(_law_class("triggered"))
                if f.name in TRIGGERED_BOUNDS
            }
            space = [
                (n, _TRIGGERED_UNITS[n], *TRIGGERED_BOUNDS[n], defaults[n])
                for n in TRIGGERED_BOUNDS
            ]
        else:
            field_name = "k_z" if self.law == "passive" else "k_sky"
            per_mount = np.array(p.damping) if self.law == "passive" else np.array(p.damping_max)
            names = [f"{field_name}_{a}" for a in _axle_mounts()] if self.per_axle else [field_name]
            groups = list(_axle_mounts().values()) if self.per_axle else [list(range(4))]
            space = []
            for name, mounts in zip(names, groups, strict=True):
                values = per_mount[mounts]
                default = float(values[0]) if np.all(values == values[0]) else None
                space.append((name, "N s/m", k_min, k_max, default))
        bounds = {} if bounds is None else bounds
        if not isinstance(bounds, Mapping):
            raise ParameterError(f"bounds = {bounds!r}: expected a mapping name -> (low, high)")
        known = [s[0] for s in space]
        for name in bounds:
            if name not in known:
                check_choice("bounds name", name, known)
        out = []
        for name, unit, low, high, default in space:
            if name in bounds:
                low, high = self._check_bounds(name, bounds[name], unit)
            elif not low < high:  # the mounts' semi-active ranges do not overlap
                raise ParameterError(
                    f"{name}: no default bounds: the largest k_min {low:g} [N s/m] is not "
                    f"below the smallest k_max {high:g} [N s/m]; give bounds for {name}"
                )
            out.append(TunedParameter(name, unit, float(low), float(high), default))
        return tuple(out)

    def _check_bounds(self, name: str, value, unit: str) -> tuple[float, float]:
        field_ = f"bounds[{name}]"
        try:
            low, high = value
        except (TypeError, ValueError):
            raise ParameterError(f"{field_} = {value!r} [{unit}]: expected (low, high)") from None
        low = check_number(f"{field_} low", low, unit, nonnegative=True)
        high = check_number(f"{field_} high", high, unit, nonnegative=True)
        if not low < high:
            raise ParameterError(
                f"{field_} = ({low:g}, {high:g}) [{unit}]: low must be below high (reversed or "
                "empty bounds)"
            )
        if unit == "N s/m":
            from cabctl.cab.ranges import RANGES

            check_number(f"{field_} high", high, unit, limits=RANGES["damping"])
            if self.law == "skyhook" and high > float(np.min(self.params.damping_max)) * (
                1 + 1e-12
            ):
                raise ParameterError(
                    f"{field_} high = {high:g} [{unit}]: above the dampers' k_max "
                    f"{float(np.min(self.params.damping_max)):g} N s/m, where the actuator "
                    "clips k_sky anyway"
                )
        if name == "alarm_level" and low <= 0.0:
            raise ParameterError(f"{field_} low = {low:g} [-]: alarm_level must be positive")
        return low, high

    @property
    def lows(self):
        return [p.low for p in self.parameters]

    @property
    def highs(self):
        return [p.high for p in self.parameters]

    @property
    def default_point(self):
        values = [p.default for p in self.parameters]
        return None if any(v is None for v in values) else values

    def valid(self, X) -> np.ndarray:
        """The triggered law's latch needs release <= alarm."""
        if self.law != "triggered":
            return np.ones(len(X), dtype=bool)
        names = [p.name for p in self.parameters]
        return X[:, names.index("release_level")] <= X[:, names.index("alarm_level")]

    # -------------------------------------------------------------------- the laws
    def law_at(self, x):
        cls = _law_class(self.law)
        if self.law == "triggered":
            return cls(**{p.name: float(v) for p, v in zip(self.parameters, x, strict=True)})
        field_name = "k_z" if self.law == "passive" else "k_sky"
        if not self.per_axle:
            return cls(**{field_name: float(x[0])})
        k = np.empty(4)
        for value, mounts in zip(x, _axle_mounts().values(), strict=True):
            k[mounts] = value
        return cls(**{field_name: tuple(float(v) for v in k)})

    def default_law(self):
        return _law_class(self.law)()

    def values_of(self, x) -> dict:
        return {p.name: float(v) for p, v in zip(self.parameters, x, strict=True)}

    def default_values(self) -> dict:
        point = self.default_point
        if point is not None:
            return self.values_of(point)
        law = self.default_law()
        (name,) = law.numeric_fields
        return {"per_mount": [float(v) for v in law.parameters(self.params)[name]]}

    # ----------------------------------------------------------------- evaluation
    def _sweep(self, case: Scenario, laws, metrics):
        """The laws on the cab in ``case``: one :func:`cabctl.sim.batch.sweep`."""
        from cabctl.sim.batch import sweep

        return sweep(
            self.params,
            case.excitation,
            list(laws),
            t_end=case.t_end,
            x0=case.x0 or None,
            threads=self.threads,
            metrics=metrics,
        )

    def run(self, laws) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[str]]:
        """a_w (mean over seeds), largest stroke (over seeds), the stability quantity and
        a note per law; one sweep per road seed and one for the instability runs."""
        n = len(laws)
        a_w = np.zeros(n)
        stroke = np.zeros(n)
        notes = [""] * n
        for case in self.road:
            s = self._sweep(case, laws, [OBJECTIVE, STROKE])
            self.counts["road_runs"] += n
            a_w += s.metrics[OBJECTIVE] / len(self.road)
            stroke = np.maximum(stroke, s.metrics[STROKE])
            for i in np.nonzero(s.diverged)[0]:
                notes[i] = f"diverged on {case.name}"
        stab = np.full(n, np.nan)
        kind = self.criterion.kind
        if kind == "simulation":
            case = self.criterion.case
            s = self._sweep(case, laws, [PEAK_ROLL])
            self.counts["instability_runs"] += n
            stab = np.where(s.diverged, np.inf, s.metrics[PEAK_ROLL])
            for i in np.nonzero(s.diverged)[0]:
                notes[i] = notes[i] or f"diverged on {case.name}"
        elif kind == "floquet":
            for i, law in enumerate(laws):
                stab[i], note = self._floquet(law)
                notes[i] = notes[i] or note
        return a_w, stroke, stab, notes

    def _floquet(self, law) -> tuple[float, str]:
        from cabctl.floquet import stability

        damping = law.parameters(self.params)["k_z"]
        for periods in FLOQUET_SETTLE_TRIES:
            self.counts["floquet_orbits"] += 1
            try:
                s = stability(
                    self.params,
                    self.criterion.case.excitation,
                    tuple(float(v) for v in damping),
                    settle_periods=periods,
                )
            except SimulationError:
                continue
            return s.max_multiplier, ""
        return math.inf, "no periodic orbit found"

    def margins(self, stroke, stab) -> np.ndarray:
        """The constraint margin of each point (:class:`Trace`)."""
        margin = stroke / self.stroke_limit - 1.0
        if self.criterion.kind != "none":
            margin = np.maximum(margin, stab / self.criterion.limit - 1.0)
        return np.where(np.isfinite(stroke), margin, np.inf)

    def evaluate(self, X) -> tuple[np.ndarray, np.ndarray]:
        laws = [self.law_at(x) for x in X]
        a_w, stroke, stab, notes = self.run(laws)
        for x, s, q, note in zip(X, stroke, stab, notes, strict=True):
            key = tuple(map(float, x))
            self.stroke[key], self.stability[key], self.notes[key] = s, q, note
        return a_w, self.margins(stroke, stab)

    def point(self, label, values, law, a_w, stroke, stab, note) -> TunePoint:
        checked = self.criterion.kind != "none"
        return TunePoint(
            label=label,
            values=values,
            law=law,
            seat_weighted_rms_m_s2=float(a_w),
            max_mount_stroke_m=float(stroke),
            stability=float(stab) if checked else None,
            stroke_ok=bool(stroke <= self.stroke_limit),
            stable=bool(stab <= self.criterion.limit) if checked else True,
            note=note,
        )


def _law_class(law: str):
    from controllers import LyapunovTriggered, Passive, SkyhookOnOff

    return {"passive": Passive, "skyhook": SkyhookOnOff, "triggered": LyapunovTriggered}[law]


def default_stroke_limit(params: CabParams) -> float:
    """The smallest free stroke to an end stop of the cab's mounts [m]: the largest stroke
    that keeps every mount off its stops (35 mm on the default cab)."""
    return float(min(min(m.bump_stop.clearance, m.rebound_stop.clearance) for m in params.mounts))


# --------------------------------------------------------------------------------- tune
def tune(
    params: CabParams,
    law: str = "passive",
    *,
    road="random_road",
    seeds: Sequence[int] | None = None,
    t_end: float | None = None,
    stroke_limit_m: float | None = None,
    instability="parametric_roll",
    instability_t_end: float | None = None,
    max_multiplier: float = 1.0,
    roll_limit_rad: float | None = None,
    per_axle: bool = False,
    bounds: Mapping | None = None,
    method: str = "refine",
    points: int | None = None,
    rounds: int | None = None,
    threads: int = 2,
) -> TuneResult:
    """Tune a damper law: the least seat a_w on a road, within a stroke limit, stable.

    Parameters
    ----------
    params : CabParams
        The cab.
    law : str
        ``"passive"`` (``k_z``), ``"skyhook"`` (on-off skyhook ``k_sky``) or
        ``"triggered"`` (:class:`controllers.LyapunovTriggered` alone, calm at ``k_min``:
        ``alarm_level``, ``release_level``, ``drift_per_s``).
    road : str, Excitation or Scenario
        The road: a scenario name (default ``"random_road"``: ISO 8608 class C at 60 km/h,
        seed 1, 30 s) or an excitation spec (``"road:class=C,speed_kmh=60,seed=1"``).
    seeds : sequence of int, optional
        Road seeds to average a_w over (the stroke is the largest over them); default the
        road's own seed. Only for a road excitation.
    t_end : float, optional
        Road horizon [s]; default the scenario's, the spec's natural length or 30 s.
    stroke_limit_m : float, optional
        Largest mount stroke allowed on the road [m]; default the smallest free stroke to
        an end stop (:func:`default_stroke_limit`, 35 mm on the default cab).
    instability : str, Excitation, Scenario or None
        Where the law must stay stable (default ``"parametric_roll"``); None: not checked.
        Passive: Floquet at its steady sine (a sine is needed); other laws: simulated from
        the scenario's initial state (a spec: 1 mrad of roll, 60 s).
    instability_t_end : float, optional
        Switching laws: horizon of the instability run [s]; default the scenario's (60 s
        for ``parametric_roll``).
    max_multiplier : float
        Passive: the largest Floquet multiplier allowed, ``|mu|max <= max_multiplier``
        [-] (default 1: stable).
    roll_limit_rad : float, optional
        Switching laws: the largest peak roll allowed on the instability run [rad];
        default twice the initial roll (2 mrad).
    per_axle : bool
        Passive and skyhook: one value per axle (front, rear) instead of one for all.
    bounds : mapping, optional
        ``{name: (low, high)}`` for tuned parameters [their units]; default the dampers'
        common ``k_min .. k_max`` (500 .. 8000 N s/m on the default cab) or
        :data:`TRIGGERED_BOUNDS`.
    method : str
        ``"refine"`` (default), ``"brent"`` (one parameter) or ``"grid"`` (module
        docstring).
    points : int, optional
        Coarse grid points per parameter (default :data:`DEFAULT_POINTS`).
    rounds : int, optional
        Refinement rounds of ``"refine"`` (default :data:`DEFAULT_ROUNDS`); for
        ``"brent"`` Brent's tolerance is the range over ``(points - 1) 2^rounds``.
    threads : int
        Threads of each sweep.

    Returns
    -------
    TuneResult

    Raises
    ------
    ParameterError
        An unknown law or method, bounds reversed or out of range, a stroke limit that is
        not positive, a spec that does not parse, seeds on a road that has none, a
        Floquet criterion on an excitation that is not a sine, ``brent`` with more than one
        parameter.
    """
    from cabctl.cab.params import check_params
    from cabctl.excitation import RoadExcitation

    start = time.perf_counter()
    params = check_params(params)
    law = check_choice("law", law, LAWS)
    method = check_choice("method", method, METHODS)
    if not isinstance(per_axle, bool):
        raise ParameterError(f"per_axle = {per_axle!r}: expected True or False")
    threads = _check_count("threads", threads, 1, 64)
    if stroke_limit_m is None:
        stroke_limit = default_stroke_limit(params)
    else:
        stroke_limit = check_number("stroke_limit_m", stroke_limit_m, "m", positive=True)
    road_case = resolve_case(road, params, "road", t_end)
    if seeds is None:
        cases = (road_case,)
    else:
        if not isinstance(road_case.excitation, RoadExcitation):
            raise ParameterError(
                f"seeds = {seeds!r}: the road {road_case.name!r} is not a random road "
                "(only an ISO 8608 road has seeds)"
            )
        if isinstance(seeds, str | bytes) or not isinstance(seeds, Sequence) or not seeds:
            raise ParameterError(f"seeds = {seeds!r}: expected one or more whole numbers [-]")
        seeds = [_check_count(f"seeds[{i}]", s, 0, 2**63 - 1) for i, s in enumerate(seeds)]
        if len(set(seeds)) != len(seeds):
            raise ParameterError(f"seeds = {seeds!r}: a seed given twice")
        cases = tuple(
            dataclasses.replace(
                road_case,
                name=f"{road_case.name} (seed {s})",
                excitation=dataclasses.replace(road_case.excitation, seed=s),
            )
            for s in seeds
        )
    if instability is None:
        criterion = StabilityCriterion("none")
    else:
        case = resolve_case(instability, params, "instability", instability_t_end)
        if law == "passive":
            from cabctl.floquet.cab_stability import check_periodic

            try:
                check_periodic(case.excitation)
            except ParameterError as exc:
                raise ParameterError(f"instability = {case.name!r}: {exc}") from None
            limit = check_number("max_multiplier", max_multiplier, "-", positive=True)
            criterion = StabilityCriterion("floquet", case, limit)
        else:
            if roll_limit_rad is None:
                initial = abs(float(case.x0.get("theta", 0.0)))
                if initial == 0.0:
                    raise ParameterError(
                        f"instability = {case.name!r}: it starts without roll, so the "
                        "default roll limit (twice the initial roll) is undefined; give "
                        "roll_limit_rad"
                    )
                limit = 2.0 * initial
            else:
                limit = check_number("roll_limit_rad", roll_limit_rad, "rad", positive=True)
            criterion = StabilityCriterion("simulation", case, limit)
    problem = _Problem(params, law, per_axle, bounds, cases, stroke_limit, criterion, threads)
    d = len(problem.parameters)
    points = DEFAULT_POINTS[d] if points is None else _check_count("points", points, 2, MAX_POINTS)
    rounds = DEFAULT_ROUNDS[d] if rounds is None else _check_count("rounds", rounds, 0, MAX_ROUNDS)
    if points**d > 20_000:
        raise ParameterError(f"points = {points}: {points}^{d} grid points, at most 20000")
    if method == "brent":
        if d != 1:
            raise ParameterError(
                f"method = 'brent': tunes one parameter, here {d} "
                f"({', '.join(p.name for p in problem.parameters)}); use 'refine'"
            )
        if points < 3:
            raise ParameterError(f"points = {points}: 'brent' needs at least 3 grid points")
        p = problem.parameters[0]
        xatol = (p.high - p.low) / ((points - 1) * 2**rounds)
        trace = brent_search(problem.evaluate, p.low, p.high, points, xatol, default=p.default)
    else:
        trace = refine_search(
            problem.evaluate,
            problem.lows,
            problem.highs,
            points,
            rounds if method == "refine" else 0,
            default=problem.default_point,
            valid=problem.valid,
        )
    keys = [tuple(map(float, x)) for x in trace.points]
    stroke = np.array([problem.stroke[k] for k in keys])
    stab = np.array([problem.stability[k] for k in keys])
    b = trace.best
    best_law = problem.law_at(trace.points[b])
    optimum = problem.point(
        "optimum",
        problem.values_of(trace.points[b]),
        best_law,
        trace.objective[b],
        stroke[b],
        stab[b],
        problem.notes[keys[b]],
    )
    default_law = problem.default_law()
    a_w, s, q, notes = problem.run([default_law])
    default = problem.point(
        "default", problem.default_values(), default_law, a_w[0], s[0], q[0], notes[0]
    )
    info = {
        "evaluations": len(trace),
        **problem.counts,
        "seconds": time.perf_counter() - start,
        "spacing": [float(v) for v in trace.spacing],
        "points": points,
        "rounds": rounds if method != "grid" else 0,
    }
    return TuneResult(
        law=law,
        parameters=problem.parameters,
        optimum=optimum,
        default=default,
        feasible=bool(trace.margin[b] <= 0.0),
        method=method,
        road=cases,
        stroke_limit_m=stroke_limit,
        stability=criterion,
        trace=trace,
        stroke_m=stroke,
        stability_values=stab,
        info=info,
    )


__all__ = [
    "LAWS",
    "METHODS",
    "StabilityCriterion",
    "Trace",
    "TunePoint",
    "TuneResult",
    "TunedParameter",
    "brent_search",
    "default_stroke_limit",
    "refine_search",
    "resolve_case",
    "tune",
]
