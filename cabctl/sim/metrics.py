"""The run metrics, in one registry: each with a numpy reducer and a compiled accumulator.

A *metric* turns one run into one number: a peak angle, the largest mount stroke, a seat
acceleration r.m.s., an ISO 2631-1 comfort value. Each is computed two ways, which agree to
round-off (``tests/test_metrics.py``):

- its **reducer** reads a recorded run (:class:`cabctl.sim.result.SimulationResult`): what
  :meth:`~cabctl.sim.result.SimulationResult.summary` and :mod:`cabctl.design.suppress` use;
- its **accumulator** is a few CasADi operations that update running values (peaks, sums,
  filter states) sample by sample inside the compiled step, so :func:`cabctl.sim.batch.sweep`
  keeps no histories; a ``finish`` turns the accumulated values into the metric.

Both see the same samples: every recorded row of a run, from ``t = 0`` to the final time
(``n + 1`` rows for ``n`` integration steps), each with the state, the model's outputs and the
applied ``k_z``.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from cabctl.cab.params import CabParams
from cabctl.comfort import (
    SEAT_WEIGHTINGS,
    combined_value,
    combined_vdv,
    discrete_weighting,
    vdv,
    weighted,
    weighted_rms,
)
from cabctl.core.errors import ParameterError
from cabctl.core.signals import AXES, STATES, STROKE_OUTPUTS
from controllers.protocol import damping_range


@dataclass(frozen=True)
class Sample:
    """One recorded sample inside the compiled step (CasADi expressions).

    Attributes
    ----------
    x : SX (12)
        The state (:data:`cabctl.core.signals.STATES`).
    outputs : mapping
        The model's outputs by name (``seat_acceleration_z``, ``stroke_front_left``, ...).
    k_z : SX (4)
        The applied damping [N s/m].
    """

    x: Any
    outputs: Mapping[str, Any]
    k_z: Any

    def __getitem__(self, name: str):
        """A state or an output by name."""
        if name in STATES:
            return self.x[STATES.index(name)]
        return self.outputs[name]


@dataclass(frozen=True)
class Accumulator:
    """Running values that a compiled step updates sample by sample.

    Attributes
    ----------
    name : str
        What it accumulates (metrics sharing an accumulator share its slots).
    size : int or callable
        Number of running values, or ``size(context) -> int``.
    update : callable
        ``update(acc, sample, context) -> acc_next`` on CasADi expressions; ``context`` is a
        :class:`Context`.
    """

    name: str
    size: int | Callable
    update: Callable

    def slots(self, context: Context) -> int:
        """Number of running values for ``context``."""
        return self.size(context) if callable(self.size) else int(self.size)


@dataclass(frozen=True)
class Context:
    """What a metric needs besides the run: the cab and the sampling interval.

    Attributes
    ----------
    params : CabParams
        The cab (its damping range, for the raised fraction).
    dt : float
        Sampling interval of the run [s].
    """

    params: CabParams
    dt: float


@dataclass(frozen=True)
class Metric:
    """One number per run.

    Attributes
    ----------
    name : str
        Its name, unit included (``peak_roll_rad``).
    unit : str
        Its unit.
    description : str
        What it is, in a line.
    reduce : callable
        ``reduce(result, context) -> float`` from a recorded run.
    accumulator : Accumulator
        The running values the compiled path keeps.
    finish : callable
        ``finish(acc, n_samples, context) -> float`` from the accumulated values.
    """

    name: str
    unit: str
    description: str
    reduce: Callable
    accumulator: Accumulator
    finish: Callable


# ------------------------------------------------------------------------------ peaks
def _peak_of(names: tuple[str, ...]) -> Accumulator:
    """Running ``max |value|`` over samples and over ``names`` (one slot)."""

    def update(acc, sample, context):
        value = ca.mmax(ca.fabs(ca.vertcat(*(sample[n] for n in names))))
        return ca.if_else(value > acc, value, acc)  # a select, not libm's fmax

    return Accumulator(f"peak[{','.join(names)}]", 1, update)


def _peak_metric(name: str, unit: str, description: str, signals: tuple[str, ...]) -> Metric:
    def reduce(result, context):
        return float(np.max(np.abs([_history(result, s) for s in signals])))

    return Metric(
        name, unit, description, reduce, _peak_of(signals), lambda acc, n, context: float(acc[0])
    )


def _history(result, name: str) -> np.ndarray:
    return result.x[:, STATES.index(name)] if name in STATES else result.outputs[name]


# --------------------------------------------------------------------- unweighted r.m.s.
def _sum_of_squares(name: str) -> Accumulator:
    def update(acc, sample, context):
        return acc + sample[name] ** 2

    return Accumulator(f"sum_sq[{name}]", 1, update)


def _rms_metric(axis: str) -> Metric:
    name = f"seat_acceleration_{axis}"

    def reduce(result, context):
        values = result.outputs[name]
        return float(np.sqrt(np.mean(values**2)))

    return Metric(
        f"seat_rms_{axis}_m_s2",
        "m/s^2",
        f"r.m.s. of the unweighted driver-seat acceleration along {axis} (body frame)",
        reduce,
        _sum_of_squares(name),
        lambda acc, n, context: math.sqrt(acc[0] / n),
    )


# -------------------------------------------------------------- ISO 2631-1 weighted values
@functools.lru_cache(maxsize=8)
def _seat_sections(dt: float) -> tuple[np.ndarray, ...]:
    """The discrete seat weighting of each axis (:func:`cabctl.comfort.discrete_weighting`)."""
    return tuple(np.array(discrete_weighting(SEAT_WEIGHTINGS[a], dt).sos) for a in AXES)


def _weighted_seat_update(acc, sample, context):
    """Filter each seat axis through its weighting (second-order sections, transposed direct
    form II as ``scipy.signal.sosfilt``) and add the square and the fourth power of the
    weighted value. Slots: per axis the section states, then 3 sums of squares and 3 sums
    of fourth powers."""
    sections = _seat_sections(context.dt)
    states = []
    weighted = []
    offset = 0
    for axis, sos in zip(AXES, sections, strict=True):
        value = sample[f"seat_acceleration_{axis}"]
        for b0, b1, b2, _, a1, a2 in sos:
            z1, z2 = acc[offset], acc[offset + 1]
            out = b0 * value + z1
            states += [b1 * value - a1 * out + z2, b2 * value - a2 * out]
            value = out
            offset += 2
        weighted.append(value)
    squares = [acc[offset + i] + w**2 for i, w in enumerate(weighted)]
    fourth = [acc[offset + 3 + i] + (w**2) ** 2 for i, w in enumerate(weighted)]
    return ca.vertcat(*states, *squares, *fourth)


def _weighted_seat_slots(context: Context) -> int:
    """Section states (2 per section and axis), 3 sums of squares, 3 of fourth powers."""
    return 2 * sum(len(sos) for sos in _seat_sections(context.dt)) + 6


_WEIGHTED_SEAT = Accumulator("seat_weighted", _weighted_seat_slots, _weighted_seat_update)


def _weighted_sums(acc: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The sums of squares and of fourth powers of the weighted axes (3 each)."""
    return acc[-6:-3], acc[-3:]


def _weighted_histories(result, context) -> list[np.ndarray]:
    return [
        weighted(result.outputs[f"seat_acceleration_{a}"], context.dt, SEAT_WEIGHTINGS[a])
        for a in AXES
    ]


def _weighted_rms_reduce(result, context):
    return combined_value(*(weighted_rms(a) for a in _weighted_histories(result, context)))


def _weighted_rms_finish(acc, n, context):
    squares, _ = _weighted_sums(acc)
    return math.sqrt(float(np.sum(squares)) / n)  # comfort axis factors are 1, 1, 1


def _vdv_reduce(result, context):
    return combined_vdv(*(vdv(a, context.dt) for a in _weighted_histories(result, context)))


def _vdv_finish(acc, n, context):
    _, fourth = _weighted_sums(acc)
    return float(np.sum(fourth * context.dt)) ** 0.25  # sums of fourth powers: >= 0 or NaN


# ----------------------------------------------------------------------- damper setting
def _raised_update(acc, sample, context):
    k_min, k_max = damping_range(context.params)  # numbers, or a parametric step's inputs
    span = k_max - k_min
    setting = ca.sum1((sample.k_z - k_min) / ca.if_else(span > 0, span, 1.0)) / 4
    return acc + ca.if_else(setting > 0.5, 1, 0)


def raised_fraction(result, params: CabParams) -> float:
    """Share of the samples with the mean damper setting in the upper half of its range [-].

    The setting of a mount is ``(k_z - k_min) / (k_max - k_min)`` (0 where the range is
    empty).
    """
    k_min, k_max = np.array(params.damping_min), np.array(params.damping_max)
    span = k_max - k_min
    setting = ((result.k_z - k_min) * (1.0 / np.where(span > 0, span, 1.0))).sum(axis=1) / 4
    return float(np.mean(setting > 0.5))


# ------------------------------------------------------------------------------ registry
_METRICS = (
    _peak_metric("peak_roll_rad", "rad", "largest |roll angle theta|", ("theta",)),
    _peak_metric("peak_pitch_rad", "rad", "largest |pitch angle psi|", ("psi",)),
    _peak_metric("peak_yaw_rad", "rad", "largest |yaw angle phi|", ("phi",)),
    _peak_metric(
        "max_mount_stroke_m", "m", "largest |mount stroke| over the four mounts", STROKE_OUTPUTS
    ),
    *(_rms_metric(axis) for axis in AXES),
    Metric(
        "seat_weighted_rms_m_s2",
        "m/s^2",
        "ISO 2631-1 vibration total value at the driver seat (comfort, Wd Wd Wk)",
        _weighted_rms_reduce,
        _WEIGHTED_SEAT,
        _weighted_rms_finish,
    ),
    Metric(
        "vdv_m_s1_75",
        "m/s^1.75",
        "ISO 2631-1 total vibration dose value at the driver seat (comfort)",
        _vdv_reduce,
        _WEIGHTED_SEAT,
        _vdv_finish,
    ),
    Metric(
        "k_z_raised_fraction",
        "-",
        "share of the time the mean damper setting is in the upper half of its range",
        lambda result, context: raised_fraction(result, context.params),
        Accumulator("raised", 1, _raised_update),
        lambda acc, n, context: float(acc[0] / n),
    ),
)
#: Every metric by name.
METRICS: dict[str, Metric] = {m.name: m for m in _METRICS}
#: The metrics of :meth:`cabctl.sim.result.SimulationResult.summary` and, by default, of a sweep.
SUMMARY_METRICS = (
    "peak_roll_rad",
    "peak_pitch_rad",
    "peak_yaw_rad",
    "max_mount_stroke_m",
    "seat_rms_x_m_s2",
    "seat_rms_y_m_s2",
    "seat_rms_z_m_s2",
)
#: The metrics of a law comparison (:mod:`cabctl.design.suppress`).
COMPARISON_METRICS = (
    "peak_roll_rad",
    "peak_pitch_rad",
    "max_mount_stroke_m",
    "seat_weighted_rms_m_s2",
    "vdv_m_s1_75",
    "k_z_raised_fraction",
)


def metric_names(names=None) -> tuple[str, ...]:
    """``names`` checked against the registry (None: :data:`SUMMARY_METRICS`)."""
    if names is None:
        return SUMMARY_METRICS
    if isinstance(names, str):
        names = (names,)
    kind = f"metrics = {names!r}: expected metric names (a str or a sequence of str) or None"
    try:
        names = tuple(names)
    except TypeError:
        raise TypeError(kind) from None
    if not all(isinstance(n, str) for n in names):
        raise TypeError(kind)
    unknown = [n for n in names if n not in METRICS]
    if unknown or not names:
        what = f"unknown {unknown}" if unknown else "name at least one"
        raise ParameterError(f"metrics = {list(names)!r}: {what}; known: {', '.join(METRICS)}")
    return names


def evaluate(result, names=None, params: CabParams | None = None) -> dict[str, float]:
    """The metrics ``names`` of a recorded run, by their reducers.

    Parameters
    ----------
    result : SimulationResult
        The run.
    names : sequence of str, optional
        Metric names (default :data:`SUMMARY_METRICS`).
    params : CabParams, optional
        The cab (default the run's own, ``result.params``).
    """
    context = Context(params=result.params if params is None else params, dt=result.info["dt_s"])
    return {name: float(METRICS[name].reduce(result, context)) for name in metric_names(names)}


@dataclass(frozen=True)
class AccumulatorPlan:
    """The accumulators of a set of metrics, laid out in one vector for a compiled step.

    Attributes
    ----------
    names : tuple of str
        The metrics.
    context : Context
        Cab and sampling interval.
    slots : dict
        Accumulator name -> slice of the vector.
    size : int
        Length of the vector.
    """

    names: tuple[str, ...]
    context: Context
    slots: dict[str, slice]
    size: int

    @classmethod
    def of(cls, names, context: Context) -> AccumulatorPlan:
        slots: dict[str, slice] = {}
        start = 0
        for name in metric_names(names):
            acc = METRICS[name].accumulator
            if acc.name not in slots:
                size = acc.slots(context)
                slots[acc.name] = slice(start, start + size)
                start += size
        return cls(metric_names(names), context, slots, start)

    def update(self, acc, sample: Sample):
        """The next accumulator vector after ``sample`` (CasADi)."""
        accumulators = {METRICS[m].accumulator.name: METRICS[m].accumulator for m in self.names}
        parts = [
            accumulators[name].update(acc[part], sample, self.context)
            for name, part in self.slots.items()
        ]
        return ca.vertcat(*parts) if parts else ca.SX.zeros(0)

    def finish(self, acc: np.ndarray, n_samples: int) -> dict[str, float]:
        """The metrics from the accumulated vector ``acc`` after ``n_samples`` samples."""
        out = {}
        for name in self.names:
            metric = METRICS[name]
            values = acc[self.slots[metric.accumulator.name]]
            out[name] = metric.finish(values, n_samples, self.context)
        return out


__all__ = [
    "COMPARISON_METRICS",
    "METRICS",
    "SUMMARY_METRICS",
    "Accumulator",
    "AccumulatorPlan",
    "Context",
    "Metric",
    "Sample",
    "evaluate",
    "metric_names",
    "raised_fraction",
]
