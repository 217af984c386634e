"""Design metrics: one number per design (a cab), not per run.

A run metric (:mod:`cabctl.sim.metrics`) reduces one simulation; a *design metric* is a property
of the cab itself in a stated case, the same whatever scenario and law a study runs the
cab with. A design study (:mod:`cabctl.design.study`) computes it once per distinct design
in each process and stores it in every row of that design, beside the run metrics, so the
Pareto front weighs it like any other (minimised).

The metric, in :data:`DESIGN_METRICS`:

``floquet_growth_rate_per_s`` [1/s]
    ``ln|mu|_max / T`` of the cab's periodic response to the study's periodic case
    (:class:`StabilityCase`: a steady frame sine and a fixed damping), from its Floquet
    multipliers (:func:`cabctl.floquet.stability`): the rate at which the most unstable
    disturbance of that response grows. Positive: the response is unstable (a parametric
    roll, a jump), e-folding in ``1 / rate`` seconds; negative: it is stable, and ``-rate``
    is its stability margin, the rate at which the slowest disturbance dies out (the
    periodic counterpart of the distance of the least damped pole from the imaginary
    axis). Smaller is better, so the front minimises it as it does every metric. It is
    ``ln`` of the largest multiplier over one period, so over designs sharing a case it
    orders them as ``|mu|_max`` does, with ``|mu|_max = 1`` at zero.

The damping of the case is by default ``"soft"``: every mount's k_min, the softest setting
a semi-active law commands (the triggered law's calm state, an on-off law's off phases),
where the cab's parametric instabilities live (at k_max the default cab is stable over the
whole heave chart of docs/results.md). A negative rate there says the design stays stable in
that case without the law raising the damping; a positive one, that it relies on the law
to, and how fast the motion grows until it does. The other choices are ``"hard"`` (k_max),
``"passive"`` (the cab's own k_z: a passive damper of that rate) and a number or four
[N s/m].

The verdict is found as :func:`cabctl.floquet.stability` finds it: the design settles from
rest (by default for as many periods as its slowest linear mode needs to decay by 1e-3,
ending sooner once the measured transient has), then Newton's method with a line search,
and where that fails the stroboscopic evidence and a second search. Where there is no
verdict the value is NaN and the reason (:class:`~cabctl.floquet.verdict.NoVerdict`: the
response is not periodic, with the evidence, or the search failed, with its residual) is
stored with the design's rows.

Cost: the state-only and the variational period maps on the parametric compiled chunks
(:func:`cabctl.floquet.stability` with ``parametric=True``), one library each for every
design of a :func:`~cabctl.cab.vector.structure_key`; per design, the settling on the
state map and a Newton search of 2-4 variational period maps.
"""

from __future__ import annotations

import dataclasses
import threading
from collections import OrderedDict
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

from cabctl.cab.params import CabParams
from cabctl.core.errors import NoVerdictError, ParameterError, SimulationError
from cabctl.core.validation import check_number, short_repr
from cabctl.excitation import Sine, parse_excitation
from cabctl.floquet.cab_period_map import parametric_state_chunk, parametric_variational_chunk
from cabctl.floquet.cab_stability import check_periodic, resolve_damping, stability
from cabctl.floquet.cab_stability import check_settle_periods as check_periods
from cabctl.floquet.verdict import SEARCH_FAILED, NoVerdict

#: The words a case's damping can be: k_min, k_max, the cab's own k_z.
DAMPING_WORDS = ("soft", "hard", "passive")

#: A case's ``settle_periods`` by default: from the slowest mode's decay
#: (:func:`cabctl.floquet.cab_period_map.settling_periods`).
SETTLE_AUTO = "auto"

#: Forcing periods from rest before the orbit search at most, where a case gives them [-].
MAX_SETTLE_PERIODS = 1000


@dataclass(frozen=True)
class StabilityCase:
    """The periodic case of a design's Floquet metric.

    Attributes
    ----------
    excitation : Sine
        The steady frame sine (its ramp is left out: an orbit is the state after it).
    damping : str, float or tuple of 4 float
        Fixed k_z of the mounts: ``"soft"`` (k_min, the default), ``"hard"`` (k_max),
        ``"passive"`` (the cab's k_z), or a value or one per mount [N s/m]; resolved per
        design (:meth:`damping_of`), so a design with another damping range has its own.
    settle_periods : int or None
        Forcing periods from rest before the orbit search [-]: the orbit is then the
        response the cab settles to, as a rig started at rest would find it. None (or
        ``"auto"``, the default): as many as the design's slowest linear mode needs to
        decay by 1e-3, ending sooner once settled (:func:`cabctl.floquet.stability`); 0:
        Newton from the design pose, the orbit nearest it.
    frequencies_hz : tuple of float
        Forcing frequencies [Hz] to analyse the sine at instead of its own: the verdict
        is the worst of them (the largest growth rate), so a design whose modes, and with
        them its unstable band, move with its numbers is judged over a band rather than at
        one frequency; empty: the sine's own frequency.
    """

    excitation: Sine
    damping: str | float | tuple = "soft"
    settle_periods: int | None = None
    frequencies_hz: tuple = ()

    def __post_init__(self):
        check_periodic(self.excitation)
        object.__setattr__(self, "damping", check_damping("damping", self.damping))
        object.__setattr__(self, "settle_periods", check_settle_periods(self.settle_periods))
        frequencies = tuple(
            check_number(f"frequencies[{i}]", f, "Hz", positive=True)
            for i, f in enumerate(self.frequencies_hz)
        )
        object.__setattr__(self, "frequencies_hz", frequencies)

    def excitations(self) -> tuple[Sine, ...]:
        """The sine at each frequency of the case (:attr:`frequencies_hz`, or its own)."""
        if not self.frequencies_hz:
            return (self.excitation,)
        return tuple(
            dataclasses.replace(self.excitation, frequency_hz=f) for f in self.frequencies_hz
        )

    def damping_of(self, params: CabParams) -> np.ndarray:
        """The fixed k_z of each mount of the design ``params`` [N s/m].

        Raises
        ------
        ParameterError
            A numeric damping outside the design's plausible range.
        """
        return resolve_damping(params, None if self.damping == "passive" else self.damping)

    def to_dict(self) -> dict:
        """JSON-ready: the excitation's spec, the damping and the settling periods."""
        damping = self.damping if isinstance(self.damping, str | float) else list(self.damping)
        return {
            "excitation": self.excitation.to_spec(),
            "damping": damping,
            "settle_periods": SETTLE_AUTO if self.settle_periods is None else self.settle_periods,
            "frequencies_hz": list(self.frequencies_hz),
        }


def check_settle_periods(value) -> int | None:
    """A case's ``settle_periods`` checked: None or ``"auto"`` (from the slowest mode's
    decay) as None, else a whole number of periods up to :data:`MAX_SETTLE_PERIODS`."""
    if value is None or (isinstance(value, str) and value.strip().lower() == SETTLE_AUTO):
        return None
    if isinstance(value, str):
        raise ParameterError(
            f"settle_periods = {value!r}: expected {SETTLE_AUTO!r} or a whole number of "
            "forcing periods"
        )
    return check_periods(value, maximum=MAX_SETTLE_PERIODS)


def check_damping(field: str, value) -> str | float | tuple:
    """A case's damping checked: one of :data:`DAMPING_WORDS`, a value >= 0 or four
    [N s/m] (their range is checked per design, :meth:`StabilityCase.damping_of`)."""
    if isinstance(value, str):
        word = value.strip().lower()
        if word not in DAMPING_WORDS:
            raise ParameterError(
                f"{field} = {value!r}: expected {', '.join(map(repr, DAMPING_WORDS))}, a "
                "number or 4 numbers [N s/m]"
            )
        return word
    if isinstance(value, list | tuple | np.ndarray):
        values = list(value)
        if len(values) != 4:
            raise ParameterError(
                f"{field} = {short_repr(value)}: expected 4 numbers, one per mount [N s/m]"
            )
        return tuple(
            check_number(f"{field}[{i}]", v, "N s/m", nonnegative=True)
            for i, v in enumerate(values)
        )
    return check_number(field, value, "N s/m", nonnegative=True)


def stability_case(table: Mapping, where: str = "[stability]") -> StabilityCase:
    """A :class:`StabilityCase` from a spec's table: ``excitation`` (a sine spec, required,
    :func:`cabctl.excitation.parse_excitation`), ``damping``, ``settle_periods`` (a number
    or ``"auto"``) and
    ``frequencies`` (a list [Hz] or a range ``{start, stop, num}``); errors name ``where``
    and the key."""
    if not isinstance(table, Mapping):
        raise ParameterError(f"{where} = {short_repr(table)}: expected a table")
    keys = ("excitation", "damping", "settle_periods", "frequencies")
    unknown = sorted(set(table) - set(keys))
    if unknown:
        raise ParameterError(
            f"{where}: unknown keys {', '.join(unknown)}; expected {', '.join(keys)}"
        )
    if "excitation" not in table:
        raise ParameterError(
            f"{where}: excitation is required, the periodic case as a sine spec "
            '(excitation = "sine:amplitude=0.035,frequency=1.32,pattern=heave")'
        )
    spec = table["excitation"]
    try:
        excitation = parse_excitation(spec)
    except ParameterError as e:
        raise ParameterError(f"{where} excitation: {e}") from None
    if not isinstance(excitation, Sine):
        raise ParameterError(
            f"{where} excitation = {spec!r}: a Floquet metric needs a periodic case, a "
            "steady sine (sine:amplitude=..,frequency=..,pattern=..); a road, a bump or a "
            "sweep has no period"
        )
    try:
        return StabilityCase(
            excitation,
            table.get("damping", "soft"),
            table.get("settle_periods"),
            _frequencies(table.get("frequencies", ())),
        )
    except ParameterError as e:
        raise ParameterError(f"{where} {e}") from None


def _frequencies(value) -> tuple:
    """``frequencies`` of a [stability] table: a list [Hz] or ``{start, stop, num}``."""
    if isinstance(value, Mapping):
        if set(value) != {"start", "stop", "num"}:
            raise ParameterError(
                f"frequencies = {short_repr(value)}: expected a list [Hz] or {{start, stop, num}}"
            )
        num = check_number("frequencies.num", value["num"], "-", positive=True, maximum=1000)
        if num != int(num):
            raise ParameterError(
                f"frequencies.num = {short_repr(value['num'])} [-]: expected a whole number"
            )
        start = check_number("frequencies.start", value["start"], "Hz", positive=True)
        stop = check_number("frequencies.stop", value["stop"], "Hz", positive=True)
        return tuple(float(f) for f in np.linspace(start, stop, int(num)))
    if not isinstance(value, list | tuple):
        raise ParameterError(
            f"frequencies = {short_repr(value)}: expected a list [Hz] or {{start, stop, num}}"
        )
    return tuple(value)


@dataclass(frozen=True)
class DesignMetric:
    """One design metric.

    Attributes
    ----------
    name : str
        Its name, ending in its unit (``floquet_growth_rate_per_s``).
    unit : str
        Its unit.
    description : str
        What it measures, and which way is better.
    of_stability : callable
        ``Stability -> float``: the value from the design's Floquet verdict.
    """

    name: str
    unit: str
    description: str
    of_stability: Callable


#: The design metrics, by name (module docstring).
DESIGN_METRICS: dict[str, DesignMetric] = {
    m.name: m
    for m in (
        DesignMetric(
            "floquet_growth_rate_per_s",
            "1/s",
            "Floquet growth rate ln|mu|max / T of the periodic response to the study's "
            "[stability] case: > 0 unstable (e-folding in 1/rate s), < 0 stable with margin "
            "-rate; smaller is better",
            lambda s: s.growth_rate_per_s,
        ),
    )
}


def floquet_verdict(params: CabParams, case: StabilityCase):
    """The :class:`~cabctl.floquet.cab_stability.Stability` of ``params`` in ``case``, on the
    parametric period map (one library per structure): at the worst of the case's
    frequencies (:meth:`StabilityCase.excitations`), the largest growth rate.

    Raises
    ------
    NoVerdictError
        No periodic orbit found at one of the frequencies (a
        :class:`~cabctl.core.errors.SimulationError`; its ``reason``, a
        :class:`~cabctl.floquet.verdict.NoVerdict`, says why, and the message names the
        frequency).
    """
    damping = case.damping_of(params)
    worst = None
    for excitation in case.excitations():
        at = f"at {excitation.frequency_hz:g} Hz"
        try:
            verdict = stability(
                params, excitation, damping, settle_periods=case.settle_periods, parametric=True
            )
        except NoVerdictError as e:
            raise NoVerdictError(f"{at}: {e}", e.reason) from None
        if not np.isfinite(verdict.growth_rate_per_s):
            reason = f"search failed: {at} the multipliers are not finite"
            raise NoVerdictError(reason, NoVerdict(SEARCH_FAILED, reason))
        if worst is None or verdict.growth_rate_per_s > worst.growth_rate_per_s:
            worst = verdict
    return worst


def load_period_map(params: CabParams, case: StabilityCase) -> None:
    """Build, or load from the disk cache, the compiled period map the verdicts of the
    designs of ``params``'s structure run on in ``case`` (a study does it before its
    workers fork, so they inherit it)."""
    parametric_variational_chunk(params, case.excitation.axis, True)
    parametric_state_chunk(params, case.excitation.axis, True)


#: Most (design, case, names) entries :func:`design_values` keeps in a process.
CACHED_DESIGNS = 4096


class _Once:
    """One cache entry: its value is computed once, under its own lock."""

    __slots__ = ("lock", "value")

    def __init__(self):
        self.lock = threading.Lock()
        self.value = None


_CACHE: OrderedDict[tuple, _Once] = OrderedDict()
_CACHE_LOCK = threading.Lock()


def design_values(params: CabParams, case: StabilityCase, names) -> tuple[dict, str | None]:
    """``(values, reason)``: the design metrics ``names`` of ``params`` in ``case``
    (name -> value); where no verdict could be reached, every value NaN and ``reason`` the
    message naming the case (else None).

    Computed once per design, case and names in a process, however many threads ask at
    once (the others wait for the first); the last :data:`CACHED_DESIGNS` are kept.
    """
    key = (params, case, tuple(names))
    with _CACHE_LOCK:
        entry = _CACHE.get(key)
        if entry is None:
            entry = _CACHE[key] = _Once()
            if len(_CACHE) > CACHED_DESIGNS:
                _CACHE.popitem(last=False)
        else:
            _CACHE.move_to_end(key)
    with entry.lock:
        if entry.value is None:
            entry.value = _evaluate(params, case, key[2])
        values, reason = entry.value
    return dict(values), reason


def clear_design_values() -> None:
    """Forget every design metric computed in this process."""
    with _CACHE_LOCK:
        _CACHE.clear()


def _evaluate(params: CabParams, case: StabilityCase, names: tuple) -> tuple:
    try:
        verdict = floquet_verdict(params, case)
    except (SimulationError, ParameterError) as e:
        reason = f"{', '.join(names)} ({case.excitation.to_spec()}, damping {case.damping}): {e}"
        return tuple((n, float("nan")) for n in names), reason
    return tuple((n, float(DESIGN_METRICS[n].of_stability(verdict))) for n in names), None


__all__ = [
    "DAMPING_WORDS",
    "DESIGN_METRICS",
    "SETTLE_AUTO",
    "DesignMetric",
    "StabilityCase",
    "check_settle_periods",
    "clear_design_values",
    "design_values",
    "floquet_verdict",
    "stability_case",
]
