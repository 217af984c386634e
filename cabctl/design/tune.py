"""Tuning a damper law: the least seat vibration on a road, within a stroke limit, stable.

:func:`tune` chooses numeric fields of any control law (a frozen dataclass deriving from
:class:`controllers.protocol.ControlLaw`: a law of :mod:`controllers` or one of your own)
within bounds, to

    minimise   a_w, the ISO 2631-1 seat value on the road (mean over the road's seeds),
    subject to the largest mount stroke on the road (over every seed) <= the stroke limit,
               and staying stable on the instability scenario.

What is tuned is named by the ``bounds``: ``{name: (low, high)}``, where ``name`` is one of
the law's ``numeric_fields`` (one value for the field), or, for a field that holds one value
per mount, ``<field>_<group>`` with ``group`` an axle (``front``, ``rear``) or a mount
(``front_left``, ...; :data:`MOUNT_GROUPS`): one value for those mounts, the others keeping
the law's own. ``tune(params, Passive(), {"k_z_front": (500, 8000), "k_z_rear": (500,
8000)})`` tunes passive k_z per axle. Each candidate is ``dataclasses.replace(law,
**values)``: the numeric fields reach the compiled step as parameters, so every candidate
shares one compiled library. Points the law refuses to be built with (its ``__post_init__``
raises :class:`~cabctl.core.errors.ParameterError`, e.g. the triggered law's
``release_level`` above ``alarm_level``) are skipped: that constraint is the law's own.

Stability is judged two ways, by what the law is:

- **constant damping, by Floquet** (:func:`cabctl.floquet.stability`): where the law's
  command depends on its parameters alone -- not on its sensors, its state or the time (a
  passive damper; found from the law's symbolic step) -- the cab under the scenario's steady
  sine has a periodic response whose largest Floquet multiplier decides exactly whether a
  disturbance grows; required ``|mu|max <= max_multiplier`` (1 by default). The orbit is
  searched from the state ten forcing periods into a run from rest, which keeps a
  left-right symmetric cab on its symmetric (non-rolling) response, the one whose roll
  stability is the question.
- **any other law, by simulation**: an on-off, triggered or user law has no fixed damping
  and may have a state of its own (latches, filters, timers); its closed loop switches, so
  it has no smooth period map to take multipliers of. The instability scenario is
  simulated from its initial roll (1 mrad on ``parametric_roll``) and the peak roll must
  stay within ``roll_limit_rad`` (default twice the initial roll): a stable loop never
  rolls beyond its start (the forcing is a symmetric heave), an unstable one grows tenfold
  (10.2 mrad at ``k_min`` over the scenario's 60 s).

The search (``method``, :mod:`cabctl.design.search`):

- ``"refine"`` (default): a coarse grid over the bounds, every point one batch of
  :func:`cabctl.sim.batch.sweep` runs (both threads, one compiled library), then rounds of
  grid refinement (:func:`~cabctl.design.search.refine_search`): each round evaluates the
  3^d grid at half the previous spacing around the best point so far, so the spacing after
  ``r`` rounds is the coarse one over 2^r. It needs no gradient and no smoothness -- on-off
  laws and end stops make the objective kinked and rough -- it handles the constraints as a
  filter (only feasible points can be the answer; a bound constraint's edge is approached
  within the final spacing), and each round is one parallel batch.
- ``"brent"`` (one parameter, :func:`~cabctl.design.search.brent_search`): the same coarse
  grid, then bounded Brent within the two grid cells around the best point, whose ends are
  first moved to the constraint's edge where a neighbour is infeasible; one run per
  evaluation, so it takes fewer runs on a smooth objective but no parallel batches.
- ``"grid"``: the coarse grid alone (``points`` per parameter): the brute-force reference.

Every method answers with the best *feasible* point evaluated (ties: the one nearest the
law as given); with none, the result says so (``feasible`` False, the least violating point
as ``optimum``) and :meth:`TuneResult.require_feasible` raises. Everything is deterministic:
the road's seeds are fixed, the grids are fixed, the search has no random step.

The named problems of the command line (``cabctl tune passive|skyhook|triggered``) are
presets (:func:`preset`, :func:`tune_preset`): passive ``k_z`` (:class:`controllers.Passive`,
one value or one per axle), the on-off skyhook's ``k_sky`` (:class:`controllers.SkyhookOnOff`,
likewise) or the triggered law's detector thresholds ``alarm_level``, ``release_level`` and
``drift_per_s`` (:class:`controllers.LyapunovTriggered`, calm at ``k_min``), each with its
default bounds and units.

Units: a law does not declare the units of its fields (the protocol has no place for them;
its docstring states them), so :func:`tune` takes them in ``units`` (the presets give
theirs); a field without one is shown as ``[?]``.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import casadi as ca
import numpy as np

from cabctl.cab.params import CabParams, check_params
from cabctl.cab.ranges import RANGES
from cabctl.core.errors import ParameterError, SimulationError
from cabctl.core.plotting import new_figure
from cabctl.core.progress import progress_for
from cabctl.core.signals import MOUNT_NAMES
from cabctl.core.text import Column, format_table
from cabctl.core.validation import check_choice, check_flag, check_number, short_repr
from cabctl.core.work import WorkPlan
from cabctl.design.scenarios import Scenario, as_scenario
from cabctl.design.search import NoValidPointError, Trace, brent_search, refine_search
from cabctl.excitation import RoadExcitation
from cabctl.floquet.cab_stability import ORBIT_SECONDS, check_periodic, stability
from cabctl.sim.batch import sweep
from cabctl.sim.settings import DEFAULT_CONTROL_PERIOD
from controllers import LyapunovTriggered, Passive, SkyhookOnOff
from controllers.estimators import on_sensors
from controllers.protocol import (
    ControlLaw,
    Sensors,
    build_step,
    describe,
    parameter_layout,
    parameter_vector,
    state_layout,
)
from controllers.sensing import SensorSet

#: The named problems of :func:`preset` (``cabctl tune LAW``).
PRESETS = ("passive", "skyhook", "triggered")
#: The search methods (module docstring).
METHODS = ("refine", "brent", "grid")
#: The objective and the stroke metric (:data:`cabctl.sim.metrics.METRICS`).
OBJECTIVE = "seat_weighted_rms_m_s2"
STROKE = "max_mount_stroke_m"
PEAK_ROLL = "peak_roll_rad"
#: Mount groups of a per-mount field (``k_z_front``): the axles, then each mount, by the
#: mount indices they hold (order of :data:`cabctl.core.signals.MOUNT_NAMES`).
MOUNT_GROUPS: dict[str, tuple[int, ...]] = {
    **{
        axle: tuple(i for i, m in enumerate(MOUNT_NAMES) if m.startswith(axle))
        for axle in ("front", "rear")
    },
    **{m: (i,) for i, m in enumerate(MOUNT_NAMES)},
}
#: Bounds of the triggered law's thresholds by default: ``(low, high)`` [-], [-], [1/s].
TRIGGERED_BOUNDS = {
    "alarm_level": (0.05, 3.0),
    "release_level": (0.0, 1.0),
    "drift_per_s": (0.0, 1.0),
}
_TRIGGERED_UNITS = {"alarm_level": "-", "release_level": "-", "drift_per_s": "1/s"}
#: Coarse grid points per parameter and refinement rounds by default, by the number of
#: tuned parameters (from three on, the values for three): the final spacing is 1/640,
#: 1/192 and 1/64 of each range.
DEFAULT_POINTS = {1: 11, 2: 7, 3: 5}
DEFAULT_ROUNDS = {1: 6, 2: 5, 3: 4}
#: Road horizon when the road is a spec without a natural length [s].
DEFAULT_ROAD_T_END = 30.0
#: Initial roll of the instability run when the instability is a spec, not a scenario [rad].
DEFAULT_INITIAL_ROLL = 1e-3
#: Horizon of the instability run when the instability is a spec, not a scenario [s].
DEFAULT_INSTABILITY_T_END = 60.0
#: Wall-clock time of a search's runs per simulated second of a point [s/s], for sizing a
#: search before it starts: a batch holds a few laws and samples its road, so the rate is
#: well below a large sweep's; 4.6 ms measured from on-off skyhook's default search on
#: 30 s against 60 s roads (23 evaluations each) on two threads of a two-core machine.
SECONDS_PER_SIMULATED_S = 4.6e-3
#: Forcing periods simulated from rest before the Floquet orbit search (then more, once,
#: if Newton's method does not converge from there).
FLOQUET_SETTLE_TRIES = (10, 40)
#: Most coarse grid points and refinement rounds accepted.
MAX_POINTS = 101
MAX_ROUNDS = 20
#: The unit shown for a tuned field whose unit is not given.
UNKNOWN_UNIT = "?"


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
        The value of the law as given [unit]; None where that law is not one point of this
        space (the cab's own k_z differs per axle, but one k_z is tuned).
    law_field : str or None
        The law's field it sets (None: ``name``).
    mounts : tuple of int or None
        The mounts it sets in that field (indices into
        :data:`cabctl.core.signals.MOUNT_NAMES`); None: the whole field, one value.
    """

    name: str
    unit: str
    low: float
    high: float
    default: float | None = None
    law_field: str | None = None
    mounts: tuple[int, ...] | None = None

    def to_dict(self) -> dict:
        """JSON-ready description."""
        return {
            "name": self.name,
            "unit": self.unit,
            "low": self.low,
            "high": self.high,
            "default": self.default,
        }


@dataclass(frozen=True)
class StabilityCriterion:
    """How staying stable is judged.

    Attributes
    ----------
    kind : str
        ``"floquet"`` (constant damping: ``|mu|max`` of the periodic response below
        ``limit``), ``"simulation"`` (any other law: the peak roll of a run below
        ``limit``) or ``"none"``.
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
        (one k_z, the cab's per axle), the law's own values per mount, ``{"per_mount":
        [4 values]}`` (one tuned field) or ``{"per_mount": {field: values}}`` (several).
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
class TuneResult:
    """The tuned law against the law as given.

    Attributes
    ----------
    label : str
        What was tuned, in titles, the table and the JSON summary (``"law"``): a preset's
        name (``"passive"``, ``"skyhook"``, ``"triggered"``) or the law's label.
    parameters : tuple of TunedParameter
        The tuned numbers and their bounds.
    optimum : TunePoint
        The best feasible point (or, if ``feasible`` is False, the least violating one).
    default : TunePoint
        The law as given (its ``default``), evaluated the same way.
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

    label: str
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
            f"tune {self.label}: no feasible point in {space}; {'; '.join(failed)} (least "
            f"violating point: {where}); relax the limit or widen the bounds"
        )

    def to_dict(self) -> dict:
        """JSON-ready summary: the set-up, optimum and default, every evaluation."""
        names = self.names
        return {
            "law": self.label,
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
            for p in self.parameters:
                row.append(point.values.get(p.name, _per_mount_text(point.values, p)))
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
            f"tune {self.label}: a_w on {road.name} ({road.t_end:g} s"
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
        from matplotlib.ticker import FuncFormatter  # lazily: matplotlib, optional and heavy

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
            f"Tuning {self.label} ({self.method}, {self.info['evaluations']} points){verdict}\n"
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


def _per_mount_text(values: Mapping, parameter: TunedParameter) -> str:
    """The law's own per-mount values where they are not a tuned point."""
    k = values.get("per_mount")
    if isinstance(k, Mapping):
        k = k.get(parameter.law_field or parameter.name)
    if k is None:
        return "-"
    spec = ".0f" if parameter.unit == "N s/m" else ".4g"
    if np.ndim(k) == 0:
        return format(float(k), spec)
    return "/".join(format(float(v), spec) for v in k)


# ------------------------------------------------------------------------------ inputs
def _check_count(name: str, value, minimum: int, maximum: int) -> int:
    """``value`` as a whole number within ``minimum .. maximum``, or a ParameterError."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise ParameterError(f"{name} = {value!r}: expected a whole number [-]")
    if not minimum <= value <= maximum:
        raise ParameterError(f"{name} = {value!r} [-]: must be {minimum} .. {maximum}")
    return int(value)


def _check_bounds(name: str, value, unit: str, nonnegative: bool = False) -> tuple[float, float]:
    """``bounds[name]`` as ``(low, high)``: two finite numbers, ``low < high``."""
    field_ = f"bounds[{name}]"
    try:
        low, high = value
    except (TypeError, ValueError):
        raise ParameterError(
            f"{field_} = {short_repr(value)} [{unit}]: expected (low, high)"
        ) from None
    low = check_number(f"{field_} low", low, unit, nonnegative=nonnegative)
    high = check_number(f"{field_} high", high, unit, nonnegative=nonnegative)
    if not low < high:
        raise ParameterError(
            f"{field_} = ({low:g}, {high:g}) [{unit}]: low must be below high (reversed or "
            "empty bounds)"
        )
    return low, high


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
    return as_scenario(
        spec,
        params,
        role=role,
        t_end=t_end,
        default_t_end=DEFAULT_ROAD_T_END if role == "road" else DEFAULT_INSTABILITY_T_END,
        x0={} if role == "road" else {"theta": DEFAULT_INITIAL_ROLL},
    )


def default_stroke_limit(params: CabParams) -> float:
    """The smallest free stroke to an end stop of the cab's mounts [m]: the largest stroke
    that keeps every mount off its stops (35 mm on the default cab)."""
    return float(min(min(m.bump_stop.clearance, m.rebound_stop.clearance) for m in params.mounts))


# ------------------------------------------------------------------------- the tuned space
class _Space:
    """The tuned numbers of a law: each name's field and mounts, bounds, unit and default;
    the candidate law at a point."""

    def __init__(self, params: CabParams, law: ControlLaw, bounds, units):
        self.params = params
        self.law = law
        self.own = law.parameters(params)
        self.layout = parameter_layout(law, params)
        #: The first point the law refused to be built with, and why.
        self.rejected: tuple[dict, str] | None = None
        self.parameters = self._parameters(bounds, units)

    # ------------------------------------------------------------------- the names
    def _own_values(self, field_name: str) -> np.ndarray | None:
        """The law's own value of a field: its number, else what reaches its step (a field
        left None takes the cab's values), else the field as an array; None if unknown."""
        value = getattr(self.law, field_name, None)
        if isinstance(value, numbers.Real) and not isinstance(value, bool):
            return np.asarray(float(value))
        if field_name in self.own:
            return np.asarray(self.own[field_name], dtype=float)
        if value is None:
            return None
        try:
            return np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            return None

    def _per_mount(self, field_name: str) -> bool:
        """Whether the field reaches the step as one value per mount."""
        return np.shape(self.own.get(field_name)) == (len(MOUNT_NAMES),)

    def _names(self) -> tuple[str, ...]:
        numeric = tuple(self.law.numeric_fields)
        grouped = tuple(f"{f}_{g}" for f in numeric if self._per_mount(f) for g in MOUNT_GROUPS)
        return numeric + grouped

    def _resolve(self, name) -> tuple[str, str, tuple[int, ...] | None]:
        """``(name, field, mounts)`` of a bounds name (case as the law spells it)."""
        law = self.law
        if not isinstance(name, str):
            raise ParameterError(f"bounds name = {short_repr(name)}: expected a field name")
        numeric = tuple(law.numeric_fields)
        if name in numeric:
            return name, name, None
        for field_name in sorted(numeric, key=len, reverse=True):
            for group, mounts in MOUNT_GROUPS.items():
                if name == f"{field_name}_{group}":
                    self._check_per_mount(name, field_name)
                    return name, field_name, mounts
        value = getattr(law, name, None)
        if name in (f.name for f in dataclasses.fields(law)):
            raise ParameterError(
                f"bounds name = {name!r}: {name} = {short_repr(value)} is a structural field "
                f"of {describe(law)}, not one of its numeric fields "
                f"({', '.join(numeric) or 'none'}); a change of it changes the compiled code"
            )
        return self._resolve(check_choice("bounds name", name, self._names()))

    def _check_per_mount(self, name: str, field_name: str) -> None:
        """A group name needs a field that takes one value per mount."""
        law = self.law
        if not self._per_mount(field_name):
            raise ParameterError(
                f"bounds name = {name!r}: {field_name} of {describe(law)} does not reach its "
                f"step as one value per mount (shape {np.shape(self.own.get(field_name))}); "
                f"tune {field_name} as a whole"
            )
        own = tuple(float(v) for v in self.own[field_name])
        try:
            dataclasses.replace(law, **{field_name: own}).parameters(self.params)
        except (ParameterError, TypeError, ValueError) as exc:
            raise ParameterError(
                f"bounds name = {name!r}: {describe(law)} takes {field_name} as one value, "
                f"not one per mount ({exc})"
            ) from None

    def _check_shape(self, name: str, field_name: str, unit: str) -> None:
        """A field tuned as a whole must hold one number or one per mount."""
        values = self._own_values(field_name)
        if values is not None and values.ndim != 0 and values.shape != (len(MOUNT_NAMES),):
            raise ParameterError(
                f"bounds name = {name!r}: {field_name} of {describe(self.law)} holds "
                f"{values.shape} values [{unit}], not a number or one per mount; one tuned "
                "number cannot stand for it"
            )

    def _parameters(self, bounds, units) -> tuple[TunedParameter, ...]:
        law = self.law
        numeric = tuple(law.numeric_fields)
        if not numeric:
            raise ParameterError(f"law = {describe(law)}: it has no numeric fields to tune")
        if not isinstance(bounds, Mapping):
            raise ParameterError(
                f"bounds = {short_repr(bounds)}: expected a mapping name -> (low, high)"
            )
        if not bounds:
            raise ParameterError(
                f"bounds = {{}}: nothing to tune; give (low, high) for one or more of the "
                f"numeric fields of {describe(law)} ({', '.join(numeric)})"
            )
        units = {} if units is None else units
        if not isinstance(units, Mapping):
            raise ParameterError(f"units = {short_repr(units)}: expected a mapping name -> unit")
        for key, unit in units.items():
            if not isinstance(unit, str):
                raise ParameterError(f"units[{key}] = {short_repr(unit)}: expected a unit text")
        resolved = [self._resolve(name) for name in bounds]
        known = {n for n, _, _ in resolved} | set(numeric)
        for key in units:
            if key not in known:
                check_choice("units name", key, sorted(known))
        out: list[TunedParameter] = []
        for (name, field_name, mounts), value in zip(resolved, bounds.values(), strict=True):
            unit = units.get(name, units.get(field_name, UNKNOWN_UNIT))
            if mounts is None:
                self._check_shape(name, field_name, unit)
            for other in out:
                if other.law_field == field_name and (
                    other.mounts is None or mounts is None or set(other.mounts) & set(mounts)
                ):
                    raise ParameterError(
                        f"bounds[{name}]: sets {field_name} where bounds[{other.name}] does "
                        "too; give one or the other"
                    )
            low, high = _check_bounds(name, value, unit)
            out.append(
                TunedParameter(
                    name, unit, low, high, self._default(field_name, mounts), field_name, mounts
                )
            )
        return tuple(out)

    def _default(self, field_name: str, mounts) -> float | None:
        """The law's own value of one tuned number; None where it is not one number."""
        values = self._own_values(field_name)
        if values is None:
            return None
        if mounts is not None:
            values = np.broadcast_to(values, (len(MOUNT_NAMES),))[list(mounts)]
        values = np.ravel(values)
        return float(values[0]) if values.size and np.all(values == values[0]) else None

    # ------------------------------------------------------------------ the points
    @property
    def lows(self) -> list[float]:
        return [p.low for p in self.parameters]

    @property
    def highs(self) -> list[float]:
        return [p.high for p in self.parameters]

    @property
    def default_point(self) -> list[float] | None:
        values = [p.default for p in self.parameters]
        return None if any(v is None for v in values) else values

    def values_of(self, x) -> dict:
        return {p.name: float(v) for p, v in zip(self.parameters, x, strict=True)}

    def default_values(self) -> dict:
        """The law as given: its tuned values, or its own per-mount values where it is not
        one point of the tuned space."""
        point = self.default_point
        if point is not None:
            return self.values_of(point)
        own = {}
        for p in self.parameters:
            if p.law_field not in own:
                values = self._own_values(p.law_field)
                own[p.law_field] = (
                    None
                    if values is None
                    else float(values)
                    if values.ndim == 0
                    else [float(v) for v in values.ravel()]
                )
        return {"per_mount": next(iter(own.values())) if len(own) == 1 else own}

    def field_values(self, x) -> dict:
        """The law's fields at point ``x``: a number, or a tuple per mount."""
        values: dict = {}
        for p, v in zip(self.parameters, x, strict=True):
            if p.mounts is None:
                values[p.law_field] = float(v)
                continue
            k = values.get(p.law_field)
            if k is None:
                own = self._own_values(p.law_field)
                k = np.array(np.broadcast_to(own, (len(MOUNT_NAMES),)), dtype=float)
            k[list(p.mounts)] = v
            values[p.law_field] = k
        return {
            name: v if isinstance(v, float) else tuple(float(e) for e in v)
            for name, v in values.items()
        }

    def law_at(self, x) -> ControlLaw:
        """The candidate law at ``x``: ``dataclasses.replace(law, **fields)``."""
        return dataclasses.replace(self.law, **self.field_values(x))

    def valid(self, X) -> np.ndarray:
        """Where the law can be built (its own checks pass: e.g. release <= alarm)."""
        ok = np.ones(len(X), dtype=bool)
        for i, x in enumerate(X):
            try:
                self.law_at(x)
            except ParameterError as exc:
                ok[i] = False
                if self.rejected is None:
                    self.rejected = (self.values_of(x), str(exc))
        return ok


def _constant_damping(law: ControlLaw, params: CabParams) -> ca.Function | None:
    """The law's damping per mount as a function of its parameter vector, where its command
    depends on nothing else (not on its sensors, its state or the time): ``(parameters) ->
    k_z (4)`` [N s/m], clipped to the damper range for a semi-active law; else None."""
    sensors = Sensors.symbols()
    state = ca.SX.sym("state", state_layout(law).size)
    theta = ca.SX.sym("parameters", parameter_layout(law, params).size)
    built = build_step(law, state, sensors, theta, params, DEFAULT_CONTROL_PERIOD)
    inputs = ca.vertcat(state, *(getattr(sensors, f.name) for f in dataclasses.fields(Sensors)))
    if ca.depends_on(built.target, inputs):
        return None
    return ca.Function("constant_damping", [theta], [built.target])


# ------------------------------------------------------------------------- evaluation
class _Problem:
    """The batch evaluation of points: the road runs, the stability of each law."""

    def __init__(
        self,
        space: _Space,
        road,
        stroke_limit,
        criterion,
        damping,
        threads,
        sensors,
        estimator,
        lanes=None,
    ):
        self.space = space
        self.params = space.params
        self.road = road
        self.stroke_limit = stroke_limit
        self.criterion = criterion
        self.damping = damping
        self.threads = threads
        self.sensors = sensors
        self.estimator = estimator
        self.lanes = lanes
        self.lanes_used = 1  # the most runs a sweep ran per compiled call
        self.counts = {"road_runs": 0, "instability_runs": 0, "floquet_orbits": 0}
        self.stroke: dict[tuple, float] = {}
        self.stability: dict[tuple, float] = {}
        self.notes: dict[tuple, str] = {}
        self._layout_checked = False
        self.progress = None  # a cabctl.core.progress.Reporter, advanced per run
        #: road runs and stability checks of one point: the units of the progress
        self.runs_per_point = len(road) + (criterion.kind != "none")

    def plan(self, what: str, evaluations: int) -> WorkPlan:
        """The :class:`~cabctl.core.work.WorkPlan` of ``evaluations`` points: their road and
        instability runs at :data:`SECONDS_PER_SIMULATED_S`, and a Floquet orbit
        (:data:`cabctl.floquet.cab_stability.ORBIT_SECONDS`) each where that is the
        criterion."""
        simulated = sum(case.t_end for case in self.road)
        if self.criterion.kind == "simulation":
            simulated += self.criterion.case.t_end
        per_point = simulated * SECONDS_PER_SIMULATED_S
        if self.criterion.kind == "floquet":
            per_point += ORBIT_SECONDS
        return WorkPlan(
            what,
            evaluations,
            "evaluations",
            evaluations * per_point,
            workers=self.threads,
            libraries=1 + (self.criterion.kind == "floquet"),
            basis="rates measured on a two-core machine (cabctl.design.tune)",
        )

    def _sweep(self, case: Scenario, laws, metrics):
        """The laws on the cab in ``case``: one :func:`cabctl.sim.batch.sweep`, each law on
        the sensors (if any)."""
        result = sweep(
            self.params,
            case.excitation,
            list(laws),
            t_end=case.t_end,
            x0=case.x0 or None,
            threads=self.threads,
            metrics=metrics,
            sensors=self.sensors,
            estimator=self.estimator,
            lanes=self.lanes,
        )
        self.lanes_used = max(self.lanes_used, result.info["lanes"])
        return result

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
            self._advance(n)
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
            self._advance(n)
            stab = np.where(s.diverged, np.inf, s.metrics[PEAK_ROLL])
            for i in np.nonzero(s.diverged)[0]:
                notes[i] = notes[i] or f"diverged on {case.name}"
        elif kind == "floquet":
            for i, law in enumerate(laws):
                stab[i], note = self._floquet(law)
                notes[i] = notes[i] or note
                self._advance(1)
        return a_w, stroke, stab, notes

    def _advance(self, runs: int) -> None:
        if self.progress is not None:
            self.progress.advance(runs)

    def _floquet(self, law) -> tuple[float, str]:
        theta = parameter_vector(law, self.params, self.space.layout)
        damping = np.asarray(self.damping(theta), dtype=float).ravel()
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
        """The constraint margin of each point (:class:`~cabctl.design.search.Trace`)."""
        margin = stroke / self.stroke_limit - 1.0
        if self.criterion.kind != "none":
            margin = np.maximum(margin, stab / self.criterion.limit - 1.0)
        return np.where(np.isfinite(stroke), margin, np.inf)

    def _check_layout(self, x, law) -> None:
        """A candidate's parameters have the shapes of the law's (one compiled step)."""
        layout = parameter_layout(law, self.params)
        if layout != self.space.layout:
            raise ParameterError(
                f"bounds: {describe(law)} at {self.space.values_of(x)} has parameters "
                f"{dict(layout.entries)}, the law as given {dict(self.space.layout.entries)}: "
                "a tuned field must keep its shape (a number, or one per mount)"
            )
        self._layout_checked = True

    def evaluate(self, X) -> tuple[np.ndarray, np.ndarray]:
        laws = [self.space.law_at(x) for x in X]
        if not self._layout_checked:
            self._check_layout(X[0], laws[0])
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


def _road_cases(params: CabParams, road, seeds, t_end) -> tuple[Scenario, ...]:
    """The road runs of each evaluation: the road, or one per seed."""
    road_case = resolve_case(road, params, "road", t_end)
    if seeds is None:
        return (road_case,)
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
    return tuple(
        dataclasses.replace(
            road_case,
            name=f"{road_case.name} (seed {s})",
            excitation=dataclasses.replace(road_case.excitation, seed=s),
        )
        for s in seeds
    )


def _criterion(law, params, instability, t_end, max_multiplier, roll_limit_rad):
    """How stability is judged (module docstring), and the constant damping's function."""
    unused = (
        f"roll_limit_rad = {roll_limit_rad!r} [rad]: the roll limit judges stability by "
        "simulation, for a law whose damping changes with the motion; "
    )
    if instability is None:
        if roll_limit_rad is not None:
            raise ParameterError(unused + "here stability is not judged (instability=None)")
        return StabilityCriterion("none"), None
    case = resolve_case(instability, params, "instability", t_end)
    damping = _constant_damping(law, params)
    if damping is not None:
        if roll_limit_rad is not None:
            raise ParameterError(
                unused + "this law's damping is constant, judged by its Floquet multipliers "
                "(max_multiplier)"
            )
        try:
            check_periodic(case.excitation)
        except ParameterError as exc:
            raise ParameterError(f"instability = {case.name!r}: {exc}") from None
        limit = check_number("max_multiplier", max_multiplier, "-", positive=True)
        return StabilityCriterion("floquet", case, limit), damping
    if roll_limit_rad is None:
        initial = abs(float(case.x0.get("theta", 0.0)))
        if initial == 0.0:
            raise ParameterError(
                f"instability = {case.name!r}: it starts without roll, so the default roll "
                "limit (twice the initial roll) is undefined; give roll_limit_rad"
            )
        limit = 2.0 * initial
    else:
        limit = check_number("roll_limit_rad", roll_limit_rad, "rad", positive=True)
    return StabilityCriterion("simulation", case, limit), None


# --------------------------------------------------------------------------------- tune
def tune(
    params: CabParams,
    law: ControlLaw,
    bounds: Mapping[str, tuple[float, float]],
    *,
    units: Mapping[str, str] | None = None,
    label: str | None = None,
    road="random_road",
    seeds: Sequence[int] | None = None,
    t_end: float | None = None,
    stroke_limit_m: float | None = None,
    instability="parametric_roll",
    instability_t_end: float | None = None,
    max_multiplier: float = 1.0,
    roll_limit_rad: float | None = None,
    method: str = "refine",
    points: int | None = None,
    rounds: int | None = None,
    threads: int = 2,
    progress=False,
    on_plan=None,
    sensors=None,
    estimator=None,
    lanes: bool | None = None,
) -> TuneResult:
    """Tune numeric fields of a damper law: the least seat a_w on a road, within a stroke
    limit, stable.

    Parameters
    ----------
    params : CabParams
        The cab.
    law : ControlLaw
        The law to tune, as a frozen dataclass of :mod:`controllers` or your own
        (``SkyhookOnOff()``, ``Passive()``, ...): the candidates are
        ``dataclasses.replace(law, **values)``, and the law as given is the result's
        ``default``.
    bounds : mapping
        ``{name: (low, high)}`` [its unit]: what is tuned, in this order. ``name`` is one
        of the law's ``numeric_fields`` (one value for the whole field), or
        ``<field>_<group>`` for a field that reaches the step as one value per mount,
        ``group`` an axle or a mount (:data:`MOUNT_GROUPS`: ``k_z_front``,
        ``k_sky_rear_left``): that value on those mounts, the law's own on the others.
    units : mapping, optional
        Unit of each tuned field or name (``{"k_sky": "N s/m"}``), for the messages, the
        table, the figure and the summary: a law does not declare its units; without one,
        ``[?]``.
    label : str, optional
        What was tuned, in titles, the table and the summary's ``"law"``; default the law's
        ``label``.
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
        A law of constant damping: Floquet at its steady sine (a sine is needed); any other
        law: simulated from the scenario's initial state (a spec: 1 mrad of roll, 60 s).
    instability_t_end : float, optional
        Simulated laws: horizon of the instability run [s]; default the scenario's (60 s
        for ``parametric_roll``).
    max_multiplier : float
        Constant damping: the largest Floquet multiplier allowed, ``|mu|max <=
        max_multiplier`` [-] (default 1: stable).
    roll_limit_rad : float, optional
        Simulated laws: the largest peak roll allowed on the instability run [rad];
        default twice the initial roll (2 mrad). Refused where it would not be used (a
        constant damping, judged by its multipliers, or ``instability=None``).
    method : str
        ``"refine"`` (default), ``"brent"`` (one parameter) or ``"grid"`` (module
        docstring).
    points : int, optional
        Coarse grid points per parameter (default :data:`DEFAULT_POINTS`).
    rounds : int, optional
        Refinement rounds of ``"refine"`` (default :data:`DEFAULT_ROUNDS`); for
        ``"brent"`` Brent's tolerance is the range over ``(points - 1) 2^rounds``; refused
        with ``"grid"``.
    threads : int
        Threads of each sweep.
    lanes : bool or None
        Each sweep's ``lanes`` (:func:`cabctl.sim.batch.sweep`): True runs the points'
        road and instability runs in the processor's vector lanes (the lane library
        compiled once), False one run at a time, None (default) lanes where they pay for
        a sweep (the lane library cached and 1 000 simulated run-seconds in it). The
        points' values agree within 1e-12 relative either way, so a search may only take
        another path where two points tie to that.
    progress : bool or callable
        ``True``: a progress line on stderr (on a terminal); a callable
        ``progress(done, total)``: called as the runs of each batch finish (a road run per
        seed and a stability check per point, the law as given included) with the runs
        done and the total expected, an estimate for the refinement rounds and Brent's
        steps revised as the search goes, ``done == total`` at the end
        (:func:`cabctl.core.progress.progress_for`); default nothing.
    on_plan : callable, optional
        Called with the :class:`~cabctl.core.work.WorkPlan` of the search (its expected
        evaluations and time) once the inputs are checked, before any run; it may raise to
        refuse it (the command line's ``--max-hours`` and ``--dry-run``).
    sensors : SensorSet, optional
        What the law reads: every candidate (still ``dataclasses.replace(law, **values)``,
        and so the result's laws) runs, on the road and on the instability run, on the
        estimate made from these sensors,
        :func:`controllers.estimators.on_sensors` ``(candidate, sensors, estimator,
        period)``; their seed is the noise's and the biases' on every run. A law of
        constant damping is still judged by Floquet (its command reads no sensor). None or
        the ideal set: the law reads the exact state, the search is the one without
        sensors, bit for bit.
    estimator : Estimator, optional
        With ``sensors``: the estimator (default
        :func:`controllers.estimators.default_estimator` of the law: the band-limited one
        for a law that reads the mount signals only, such as skyhook; the Kalman filter
        otherwise).

    Returns
    -------
    TuneResult

    Raises
    ------
    ParameterError
        A law that is not a control law, a bounds name that is not a numeric field of it
        (or a structural one, or a group of a field that is not per mount), bounds that are
        not two finite numbers in order, an unknown method, a stroke limit that is not
        positive, a spec that does not parse, seeds on a road that has none, a Floquet
        criterion on an excitation that is not a sine, ``brent`` with more than one
        parameter, no point of the coarse grid the law can be built with.

    Examples
    --------
    >>> from cabctl import CabParams
    >>> from controllers import SkyhookOnOff
    >>> r = tune(CabParams.default(), SkyhookOnOff(), {"k_sky": (500.0, 8000.0)},
    ...          units={"k_sky": "N s/m"}, t_end=3.0, points=3, rounds=1)  # doctest: +SKIP
    >>> r.optimum.values, r.optimum.law  # doctest: +SKIP
    """
    start = time.perf_counter()
    params = check_params(params)
    if not isinstance(law, ControlLaw) or not dataclasses.is_dataclass(law):
        hint = (
            f"; for the named problem use tune_preset(params, {law!r})"
            if isinstance(law, str) and law.strip().lower() in PRESETS
            else ""
        )
        raise ParameterError(
            f"law = {short_repr(law)}: expected a control law (a controllers.ControlLaw "
            f"dataclass, e.g. SkyhookOnOff()){hint}"
        )
    if label is None:
        label = law.label
    elif not isinstance(label, str):
        raise ParameterError(f"label = {short_repr(label)}: expected a text")
    method = check_choice("method", method, METHODS)
    threads = _check_count("threads", threads, 1, 64)
    if stroke_limit_m is None:
        stroke_limit = default_stroke_limit(params)
    else:
        stroke_limit = check_number("stroke_limit_m", stroke_limit_m, "m", positive=True)
    cases = _road_cases(params, road, seeds, t_end)
    criterion, damping = _criterion(
        law, params, instability, instability_t_end, max_multiplier, roll_limit_rad
    )
    if sensors is not None and not isinstance(sensors, SensorSet):
        raise ParameterError(f"sensors = {short_repr(sensors)}: expected a cabctl.SensorSet")
    if sensors is not None and sensors.is_ideal:
        sensors = None
    if sensors is not None:
        # a law its estimator cannot feed is said now, before any run
        on_sensors(law, sensors, estimator, DEFAULT_CONTROL_PERIOD)
    space = _Space(params, law, bounds, units)
    if lanes is not None:
        lanes = check_flag("lanes", lanes)
    problem = _Problem(
        space, cases, stroke_limit, criterion, damping, threads, sensors, estimator, lanes
    )
    d = len(space.parameters)
    if points is None:
        points = DEFAULT_POINTS.get(d, DEFAULT_POINTS[3])
    else:
        points = _check_count("points", points, 2, MAX_POINTS)
    if rounds is None:
        rounds = DEFAULT_ROUNDS.get(d, DEFAULT_ROUNDS[3])
    elif method == "grid":
        raise ParameterError(f"rounds = {rounds!r}: method 'grid' has no refinement rounds")
    else:
        rounds = _check_count("rounds", rounds, 0, MAX_ROUNDS)
    if points**d > 20_000:
        raise ParameterError(f"points = {points}: {points}^{d} grid points, at most 20000")
    if method == "brent":  # before the plan: a dry run checks what the search would refuse
        if d != 1:
            raise ParameterError(
                f"method = 'brent': tunes one parameter, here {d} "
                f"({', '.join(p.name for p in space.parameters)}); use 'refine'"
            )
        if points < 3:
            raise ParameterError(f"points = {points}: 'brent' needs at least 3 grid points")
    evaluations = _expected_points(method, d, points, rounds)
    expected = evaluations * problem.runs_per_point
    if on_plan is not None:
        on_plan(problem.plan(f"tune {label}", evaluations))
    with progress_for(progress, expected, unit="runs", label=f"tune {label}") as bar:
        problem.progress = bar
        trace = _search(problem, space, law, method, points, rounds)
        keys = [tuple(map(float, x)) for x in trace.points]
        stroke = np.array([problem.stroke[k] for k in keys])
        stab = np.array([problem.stability[k] for k in keys])
        b = trace.best
        optimum = problem.point(
            "optimum",
            space.values_of(trace.points[b]),
            space.law_at(trace.points[b]),
            trace.objective[b],
            stroke[b],
            stab[b],
            problem.notes[keys[b]],
        )
        a_w, s, q, notes = problem.run([law])
        bar.finish()
    default = problem.point("default", space.default_values(), law, a_w[0], s[0], q[0], notes[0])
    info = {
        "evaluations": len(trace),
        **problem.counts,
        "seconds": time.perf_counter() - start,
        "spacing": [float(v) for v in trace.spacing],
        "points": points,
        "rounds": rounds if method != "grid" else 0,
        "lanes": problem.lanes_used,
    }
    if sensors is not None:
        wrapped = on_sensors(law, sensors, estimator, DEFAULT_CONTROL_PERIOD)
        info["sensors"] = {
            "channels": list(sensors.channel_names()),
            "seed": sensors.seed,
            "estimator": type(wrapped.estimator).__name__,
        }
    return TuneResult(
        label=label,
        parameters=space.parameters,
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


def _expected_points(method: str, d: int, points: int, rounds: int) -> int:
    """Points a search is expected to evaluate, the law as given included: the coarse grid,
    each refinement round's new points (at most ``3^d - 1``) or Brent's steps (about 1.5
    per halving of the bracket)."""
    total = points**d + 1
    if method == "refine":
        total += rounds * (3**d - 1)
    elif method == "brent":
        total += math.ceil(1.5 * (rounds + 1))
    return total


def _search(problem: _Problem, space: _Space, law, method: str, points: int, rounds: int):
    """The search's :class:`~cabctl.design.search.Trace`."""
    try:
        if method == "brent":  # one parameter, three points at least (checked by tune)
            p = space.parameters[0]
            xatol = (p.high - p.low) / ((points - 1) * 2**rounds)
            trace = brent_search(
                problem.evaluate, p.low, p.high, points, xatol, default=p.default, valid=space.valid
            )
        else:
            trace = refine_search(
                problem.evaluate,
                space.lows,
                space.highs,
                points,
                rounds if method == "refine" else 0,
                default=space.default_point,
                valid=space.valid,
            )
    except NoValidPointError as exc:
        why = ""
        if space.rejected is not None:
            values, message = space.rejected
            where = ", ".join(f"{k} = {v:g}" for k, v in values.items())
            why = f"; {describe(law)} refuses {where}: {message}"
        raise ParameterError(f"tune: {exc}{why}") from None
    return trace


# ------------------------------------------------------------------------------ presets
@dataclass(frozen=True)
class TuneSetup:
    """A named tuning problem: what :func:`tune` takes for it.

    Attributes
    ----------
    name : str
        The preset (:data:`PRESETS`), the result's ``label``.
    law : ControlLaw
        The law as given: ``Passive()`` (the cab's own dampers), ``SkyhookOnOff()``
        (``k_sky`` at ``k_max``) or ``LyapunovTriggered()`` (alone, calm at ``k_min``).
    bounds : dict
        ``{name: (low, high)}`` [its unit], in the order tuned.
    units : dict
        Unit of each tuned field.
    """

    name: str
    law: ControlLaw
    bounds: Mapping[str, tuple[float, float]]
    units: Mapping[str, str]


def preset(name: str, params: CabParams, *, per_axle: bool = False, bounds=None) -> TuneSetup:
    """The named tuning problem of ``cabctl tune NAME``: its law, bounds and units.

    ============  ==========================================  ================================
    name          tuned [unit]                                default bounds
    ============  ==========================================  ================================
    ``passive``   ``k_z`` of :class:`controllers.Passive`,    the dampers' common ``k_min ..
                  or ``k_z_front``, ``k_z_rear`` [N s/m]      k_max`` (500 .. 8000 N s/m on
                                                              the default cab)
    ``skyhook``   ``k_sky`` of :class:`controllers.           likewise, at most ``k_max``
                  SkyhookOnOff`` (or per axle) [N s/m]
    ``triggered`` ``alarm_level`` [-], ``release_level`` [-], :data:`TRIGGERED_BOUNDS`
                  ``drift_per_s`` [1/s] of
                  :class:`controllers.LyapunovTriggered`
    ============  ==========================================  ================================

    Parameters
    ----------
    name : str
        ``"passive"``, ``"skyhook"`` or ``"triggered"``.
    params : CabParams
        The cab (its damper range sets the default bounds).
    per_axle : bool
        Passive and skyhook: one value per axle (front, rear) instead of one for all.
    bounds : mapping, optional
        ``{name: (low, high)}`` replacing default bounds [their units].

    Raises
    ------
    ParameterError
        An unknown name, per axle for the triggered law, a bounds name the preset does not
        tune, bounds reversed, negative, out of the dampers' range (or, for ``k_sky``,
        above ``k_max``, where the actuator clips it anyway), ``alarm_level`` not positive.
    """
    params = check_params(params)
    name = check_choice("preset", name, PRESETS)
    if not isinstance(per_axle, bool):
        raise ParameterError(f"per_axle = {per_axle!r}: expected True or False")
    if name == "triggered":
        if per_axle:
            raise ParameterError(
                "per_axle = True: only passive k_z and skyhook k_sky are per axle; the "
                "triggered law's thresholds are one set for the cab"
            )
        law: ControlLaw = LyapunovTriggered()
        space = dict(TRIGGERED_BOUNDS)
        units = dict(_TRIGGERED_UNITS)
        unit_of = dict(_TRIGGERED_UNITS)
    else:
        field_name = "k_z" if name == "passive" else "k_sky"
        law = Passive() if name == "passive" else SkyhookOnOff()
        span = (float(np.max(params.damping_min)), float(np.min(params.damping_max)))
        names = [f"{field_name}_{a}" for a in ("front", "rear")] if per_axle else [field_name]
        space = dict.fromkeys(names, span)
        units = {field_name: "N s/m"}
        unit_of = dict.fromkeys(names, "N s/m")
    bounds = {} if bounds is None else bounds
    if not isinstance(bounds, Mapping):
        raise ParameterError(f"bounds = {bounds!r}: expected a mapping name -> (low, high)")
    known = list(space)
    given = {}
    for key, value in bounds.items():
        given[key if key in known else check_choice("bounds name", key, known)] = value
    out = {}
    for n, (low, high) in space.items():
        if n in given:
            low, high = _check_preset_bounds(name, n, given[n], unit_of[n], params)
        elif not low < high:  # the mounts' semi-active ranges do not overlap
            raise ParameterError(
                f"{n}: no default bounds: the largest k_min {low:g} [N s/m] is not "
                f"below the smallest k_max {high:g} [N s/m]; give bounds for {n}"
            )
        out[n] = (float(low), float(high))
    return TuneSetup(name, law, out, units)


def _check_preset_bounds(name: str, key: str, value, unit: str, params) -> tuple[float, float]:
    """A preset's bounds: non-negative, in order, a damping within the dampers' range."""
    low, high = _check_bounds(key, value, unit, nonnegative=True)
    field_ = f"bounds[{key}]"
    if unit == "N s/m":
        check_number(f"{field_} high", high, unit, limits=RANGES["damping"])
        k_max = float(np.min(params.damping_max))
        if name == "skyhook" and high > k_max * (1 + 1e-12):
            raise ParameterError(
                f"{field_} high = {high:g} [{unit}]: above the dampers' k_max {k_max:g} N s/m, "
                "where the actuator clips k_sky anyway"
            )
    if key == "alarm_level" and low <= 0.0:
        raise ParameterError(f"{field_} low = {low:g} [-]: alarm_level must be positive")
    return low, high


def tune_preset(
    params: CabParams, name: str, *, per_axle: bool = False, bounds=None, **options
) -> TuneResult:
    """:func:`tune` on a named problem (:func:`preset`): ``cabctl tune NAME``.

    Parameters
    ----------
    params : CabParams
        The cab.
    name : str
        ``"passive"``, ``"skyhook"`` or ``"triggered"``.
    per_axle : bool
        Passive and skyhook: one value per axle (front, rear).
    bounds : mapping, optional
        Bounds replacing the preset's [their units].
    **options
        The other options of :func:`tune` (``road``, ``seeds``, ``t_end``,
        ``stroke_limit_m``, ``instability``, ``method``, ``points``, ...).

    Returns
    -------
    TuneResult
        Its ``label`` is ``name``.
    """
    setup = preset(name, params, per_axle=per_axle, bounds=bounds)
    return tune(params, setup.law, setup.bounds, units=setup.units, label=setup.name, **options)


__all__ = [
    "METHODS",
    "MOUNT_GROUPS",
    "PRESETS",
    "SECONDS_PER_SIMULATED_S",
    "StabilityCriterion",
    "TunePoint",
    "TuneResult",
    "TuneSetup",
    "TunedParameter",
    "default_stroke_limit",
    "preset",
    "resolve_case",
    "tune",
    "tune_preset",
]
