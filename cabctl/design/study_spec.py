"""Sweep specifications: the base cab, the scenarios, the laws, the swept quantities and the
metrics of a design study, read from TOML and validated before any run.

A spec::

    [base]
    params = "my_cab.toml"         # optional; default the built-in cab
    t_end = 10.0                   # [s]
    metrics = ["seat_weighted_rms_m_s2", "max_mount_stroke_m"]

    [scenarios]
    road = "road:class=C,speed_kmh=60,seed=1"
    parametric = "sine:amplitude=0.035,frequency=1.32,pattern=heave"

    [laws]                         # a law spec (cabctl laws), or a table of its fields
    skyhook = { law = "SkyhookOnOff", k_sky = 3000.0 }
    soft = "passive_soft"
    supervised = "triggered:base=skyhook_on_off(k_sky=3000)"

    [sweep]                        # a grid: every combination
    "mounts.*.position.y" = { start = 0.55, stop = 0.75, num = 5 }
    "mounts.*.spring.volume" = [0.0020, 0.0025, 0.0030]   # [m^3]; default 2.3 / 2.8 l
    "law.k_sky" = [2000.0, 4000.0]
    "excitation.speed_kmh" = [30, 60, 90]

    [sample]                       # instead of the grid: seeded Latin-hypercube samples
    n = 200                        # of the [sweep] bounds, { low = .., high = .. }
    seed = 1

    [sensors]                      # optional: every law runs on these sensors
    set = "default:seed=1"         # a sensor set, as cabctl --sensors takes it
    estimator = "kalman"           # optional: kalman or band-limited (default by what
                                   # each law reads)

    [stability]                    # the periodic case of a design metric (below)
    excitation = "sine:amplitude=0.035,frequency=1.32,pattern=heave"
    damping = "soft"               # k_min (default); "hard", "passive" or [N s/m]
    settle_periods = "auto"        # periods from rest before the orbit search (default:
                                   # the slowest mode's decay by 1e-3; 0: none)

Swept names (dotted):

- the cab: ``mass``, ``gravity``, ``seat.x|y|z``, ``inertia.xx|yy|zz|xy|xz|yz``, and per
  mount ``mounts.<which>.<field>`` with ``<which>`` a mount's name, ``*`` (all), ``front``,
  ``rear``, ``left`` or ``right``, and ``<field>`` one of the mount's numbers (``damping``,
  ``damping_min``, ``damping_max``, ``bushing_stiffness``, ``bushing_damping``, ``length``),
  ``position.x|y|z``, ``spring.<a number of its spring>`` or ``bump_stop.`` /
  ``rebound_stop.<clearance|stiffness|cubic>``. A position set on several mounts sets the
  size of the coordinate and each mount keeps its side (``mounts.*.position.y = 0.7``: every
  mount 0.7 m from the centre line);
- the law: ``law.<numeric field>`` of every law that has it (``law.base.<field>`` for a
  supervisor's base); at least one law must have it;
- the excitation: ``excitation.<key>`` of its spec (``amplitude``, ``frequency``, ``class``,
  ``speed_kmh``, ``seed``, ...), for every scenario whose kind has the key; at least one
  must have it;
- the sensors: ``sensors.seed`` (their noise and offsets), with a ``[sensors]`` table.

With ``[sensors]`` each run's law runs on the estimate made from those sensors
(:func:`cabctl.sim.batch.sweep`'s ``sensors=`` and ``estimator=``); the set and the
estimator are inputs of every run (``sensors``, ``estimator``), so a store keeps runs on
sensors apart from the same runs on the exact state.

Values: a list, a range ``{start, stop, num}`` (``log = true`` for geometric spacing) or
``{start, stop, step}``; for ``[sample]``, bounds ``{low, high}``.

Metrics: run metrics (:data:`cabctl.sim.metrics.METRICS`) and design metrics
(:data:`cabctl.design.design_metrics.DESIGN_METRICS`, one value per design: its Floquet growth
rate in the ``[stability]`` case, which a spec asking for one must have and a spec asking
for none must not). The case is the same for every run: ``excitation.*`` sweeps change the
scenarios, not it; its damping is resolved per design (``"soft"``: that design's k_min).
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cabctl.cab.params import CabParams
from cabctl.cab.springs import spring_with
from cabctl.core.errors import ParameterError
from cabctl.core.files import MAX_DEPTH, read_toml_file, toml_depth
from cabctl.core.resources import DURATION
from cabctl.core.validation import (
    check_count,
    check_number,
    check_seed,
    reject_unknown_keys,
    short_repr,
)
from cabctl.core.work import MAX_RUNS, format_count
from cabctl.design.design_metrics import DESIGN_METRICS, StabilityCase, stability_case
from cabctl.excitation import parse_excitation
from cabctl.excitation.fields import to_spec
from cabctl.excitation.spec import KINDS, spec_keys
from cabctl.sim.metrics import METRICS, metric_names
from controllers.estimators import ESTIMATORS, on_sensors
from controllers.protocol import parameter_vector
from controllers.sensing import parse_sensors
from controllers.spec import law_from_table, law_spec

__all__ = [
    "CHECK_ALL_DESIGNS",
    "DEFAULT_METRICS",
    "StudySpec",
    "axis_size",
    "axis_values",
    "cab_names",
    "latin_hypercube",
    "load_spec",
    "set_cab",
    "set_cab_values",
]

#: Distinct cabs up to which :meth:`StudySpec.check` builds every combination of the swept
#: values (about 4 s); above, each value is checked on its own.
CHECK_ALL_DESIGNS = 2000

#: The metrics of a spec that names none.
DEFAULT_METRICS = ("seat_weighted_rms_m_s2", "max_mount_stroke_m", "peak_roll_rad")

#: Mount selections by position (the sign of x: front > 0; of y: left > 0).
_GROUPS = {
    "*": lambda p: True,
    "front": lambda p: p[0] > 0,
    "rear": lambda p: p[0] < 0,
    "left": lambda p: p[1] > 0,
    "right": lambda p: p[1] < 0,
}
_MOUNT_NUMBERS = (
    "damping",
    "damping_min",
    "damping_max",
    "bushing_stiffness",
    "bushing_damping",
    "length",
)
_STOP_NUMBERS = ("clearance", "stiffness", "cubic")
_XYZ = ("x", "y", "z")
_INERTIA = {"xx": (0, 0), "yy": (1, 1), "zz": (2, 2), "xy": (0, 1), "xz": (0, 2), "yz": (1, 2)}


# ------------------------------------------------------------------------------ the cab
def cab_names(params: CabParams) -> list[str]:
    """Every swept cab name of ``params`` (module docstring), mount selections spelled out
    for ``*`` only."""
    names = ["mass", "gravity", *(f"seat.{a}" for a in _XYZ), *(f"inertia.{k}" for k in _INERTIA)]
    return names + [f"mounts.*.{f}" for f in _mount_fields(params.mounts[0])]


def _spring_numbers(spring) -> list[str]:
    checks = getattr(spring, "checks", None)
    if checks is not None:  # a spring of numbers, each checked to be a float on construction
        return [name for name, _ in checks]
    return [
        f.name
        for f in dataclasses.fields(spring)
        if isinstance(getattr(spring, f.name), float | int)
        and not isinstance(getattr(spring, f.name), bool)
    ]


def _selected(params: CabParams, which: str) -> list[int]:
    names = [m.name for m in params.mounts]
    if which in _GROUPS:
        picked = [i for i, m in enumerate(params.mounts) if _GROUPS[which](m.position)]
    elif which in names:
        picked = [names.index(which)]
    else:
        raise ParameterError(
            f"mounts.{which}: no such mount; expected one of {', '.join([*_GROUPS, *names])}"
        )
    if not picked:
        raise ParameterError(f"mounts.{which}: selects no mount of cab {params.name!r}")
    return picked


def set_cab(params: CabParams, name: str, value: float) -> CabParams:
    """``params`` with the swept ``name`` set to ``value`` (module docstring); the result
    is validated as any :class:`CabParams` is."""
    return set_cab_values(params, {name: value})


def set_cab_values(params: CabParams, values: dict) -> CabParams:
    """``params`` with each swept name of ``values`` set to its value (module docstring),
    in order, and the cab built and validated once (as any :class:`CabParams` is)."""
    top: dict = {}
    edits: list[dict] = [{} for _ in params.mounts]  # per mount: (part, field) -> value
    for name, value in values.items():
        parts = name.split(".")
        if name in ("mass", "gravity"):
            top[name] = value
        elif parts[0] == "seat" and len(parts) == 2 and parts[1] in _XYZ:
            seat = list(top.get("seat", params.seat))
            seat[_XYZ.index(parts[1])] = value
            top["seat"] = tuple(seat)
        elif parts[0] == "inertia" and len(parts) == 2 and parts[1] in _INERTIA:
            inertia = [list(row) for row in top.get("inertia", params.inertia)]
            i, j = _INERTIA[parts[1]]
            inertia[i][j] = inertia[j][i] = value
            top["inertia"] = tuple(tuple(r) for r in inertia)
        elif parts[0] == "mounts" and len(parts) >= 3:
            for i in _selected(params, parts[1]):
                edits[i][_mount_edit(params.mounts[i], parts[2:], name)] = value
        else:
            raise ParameterError(
                f"{name}: not a swept cab quantity; expected one of {_listing(params)}"
            )
    if any(edits):
        top["mounts"] = tuple(_edited(m, e) for m, e in zip(params.mounts, edits, strict=True))
    return dataclasses.replace(params, **top) if top else params


def _mount_edit(mount, path: list[str], name: str) -> tuple[str | None, str]:
    """``(part, field)`` of a mount's swept number ``path`` (part None: the mount's own
    field; ``"position"`` with the axis; ``"spring"``, ``"bump_stop"``, ``"rebound_stop"``)."""
    head = path[0]
    if len(path) == 1 and head in _MOUNT_NUMBERS:
        return None, head
    if len(path) == 2:
        if head == "position" and path[1] in _XYZ:
            return head, path[1]
        if head == "spring" and path[1] in _spring_numbers(mount.spring):
            return head, path[1]
        if head in ("bump_stop", "rebound_stop") and path[1] in _STOP_NUMBERS:
            return head, path[1]
    raise ParameterError(
        f"{name}: not a number of a mount; expected one of {_mount_listing(mount)}"
    )


def _edited(mount, edits: dict):
    """``mount`` with ``edits`` (:func:`_mount_edit` keys) applied, built once, checked by
    the checks the edited values take part in (:meth:`~cabctl.cab.mount.Mount.with_changes`,
    :func:`~cabctl.cab.springs.spring_with`). A position keeps its side: the value sets the
    coordinate's size where it is not 0."""
    if not edits:
        return mount
    fields = {f: v for (part, f), v in edits.items() if part is None}
    position = list(mount.position)
    parts: dict[str, dict] = {}
    for (part, f), value in edits.items():
        if part == "position":
            k = _XYZ.index(f)
            position[k] = math.copysign(abs(value), position[k]) if position[k] != 0 else value
            fields["position"] = tuple(position)
        elif part is not None:
            parts.setdefault(part, {})[f] = value
    for part, changes in parts.items():
        value = getattr(mount, part)
        if part == "spring":
            fields[part] = spring_with(value, **changes)
        else:
            fields[part] = dataclasses.replace(value, **changes)
    return mount.with_changes(**fields)


def _mount_fields(mount) -> list[str]:
    """The swept names of one mount's numbers, after ``mounts.<which>.``."""
    fields = [*_MOUNT_NUMBERS, *(f"position.{a}" for a in _XYZ)]
    fields += [f"spring.{f}" for f in _spring_numbers(mount.spring)]
    fields += [f"{s}.{f}" for s in ("bump_stop", "rebound_stop") for f in _STOP_NUMBERS]
    return fields


def _mount_listing(mount) -> str:
    return ", ".join(_mount_fields(mount))


def _listing(params: CabParams) -> str:
    return ", ".join(cab_names(params)) + " (mounts.<name|front|rear|left|right>. as well)"


# ------------------------------------------------------------------------------ values
def axis_size(name: str, value) -> int:
    """The number of values of one swept quantity (:func:`axis_values`), without making
    them: a range of a billion values is sized, not built."""
    if isinstance(value, list | tuple):
        if not value:
            raise ParameterError(f"sweep {name!r}: an empty list")
        for i, item in enumerate(value):
            if isinstance(item, bool) or not isinstance(item, int | float | str):
                raise ParameterError(
                    f"sweep {name!r}[{i}] = {short_repr(item)}: expected a number (or a word, "
                    "for an excitation key such as class)"
                )
            if not isinstance(item, str):
                check_number(f"sweep {name!r}[{i}]", item, "-")  # finite, within floats
        return len(value)
    if not isinstance(value, Mapping):
        raise ParameterError(
            f"sweep {name!r} = {short_repr(value)}: expected a list or {{start, stop, num}} / "
            "{start, stop, step}"
        )
    unknown = set(value) - {"start", "stop", "num", "step", "log"}
    if unknown or "start" not in value or "stop" not in value or not {"num", "step"} & set(value):
        extra = f"; unknown: {', '.join(sorted(map(str, unknown)))}" if unknown else ""
        raise ParameterError(
            f"sweep {name!r} = {short_repr(value)}: expected keys start, stop and num or step "
            f"(log = true for geometric spacing){extra}"
        )
    if {"num", "step"} <= set(value):
        raise ParameterError(f"sweep {name!r}: give num or step, not both")
    start = check_number(f"sweep {name!r}.start", value["start"], "-")
    stop = check_number(f"sweep {name!r}.stop", value["stop"], "-")
    if "log" in value and not isinstance(value["log"], bool):
        raise ParameterError(
            f"sweep {name!r}.log = {short_repr(value['log'])}: expected true or false"
        )
    if "num" in value:
        num = check_number(f"sweep {name!r}.num", value["num"], "-", positive=True)
        if num != int(num):
            raise ParameterError(f"sweep {name!r}.num = {value['num']!r}: expected a whole number")
        if value.get("log", False) and (start <= 0 or stop <= 0):
            raise ParameterError(f"sweep {name!r}: a log range needs start, stop > 0")
        return int(num)
    if value.get("log", False):
        raise ParameterError(f"sweep {name!r}: log = true needs num, not step")
    step = check_number(f"sweep {name!r}.step", value.get("step"), "-", positive=True)
    if stop < start:
        raise ParameterError(f"sweep {name!r}: stop below start")
    n = (stop - start) / step
    if not math.isfinite(n) or n > 1e12:
        raise ParameterError(
            f"sweep {name!r}: (stop - start) / step = {n:.3g} values; make the step larger"
        )
    return math.floor(n + 1e-9) + 1


def axis_values(name: str, value) -> tuple[float | str, ...]:
    """The values of one swept quantity: a list, ``{start, stop, num[, log]}`` or
    ``{start, stop, step}`` (checked by :func:`axis_size`)."""
    n = axis_size(name, value)
    if isinstance(value, list | tuple):
        return tuple(value)
    start, stop = float(value["start"]), float(value["stop"])
    if "num" in value:
        if value.get("log", False):
            return tuple(float(v) for v in np.geomspace(start, stop, n))
        return tuple(float(v) for v in np.linspace(start, stop, n))
    step = float(value["step"])
    return tuple(float(start + k * step) for k in range(n))


def latin_hypercube(bounds: dict[str, tuple[float, float]], n: int, seed: int) -> list[dict]:
    """``n`` seeded Latin-hypercube samples of the box ``bounds`` (name -> (low, high)): each
    quantity's range cut into ``n`` equal strata, one sample in each, the strata paired at
    random between quantities."""
    rng = np.random.default_rng(seed)
    names = list(bounds)
    u = (
        rng.permuted(np.tile(np.arange(n), (len(names), 1)), axis=1).T + rng.random((n, len(names)))
    ) / n
    return [
        {
            k: float(bounds[k][0] + u[i, j] * (bounds[k][1] - bounds[k][0]))
            for j, k in enumerate(names)
        }
        for i in range(n)
    ]


# ------------------------------------------------------------------------------ the spec
@dataclass(frozen=True)
class StudySpec:
    """A validated design study (module docstring).

    Attributes
    ----------
    base : CabParams
        The base cab.
    scenarios : dict
        Name -> excitation spec string.
    laws : dict
        Name -> control law.
    points : tuple of dict
        The swept values of each point (name -> value).
    metrics : tuple of str
        Metric names, run metrics (:data:`cabctl.sim.metrics.METRICS`) and design metrics
        (:data:`cabctl.design.design_metrics.DESIGN_METRICS`) in the order given.
    t_end : float
        Simulated time per run [s].
    stability : StabilityCase or None
        The periodic case of the design metrics (None: the spec asks for none).
    sensors : str or None
        The sensor set every law runs on, as ``cabctl --sensors`` takes it
        (:func:`controllers.sensing.parse_sensors`); None: the exact state.
    estimator : str or None
        With ``sensors``: the estimator's name (:data:`controllers.estimators.ESTIMATORS`);
        None: by what each law reads.
    """

    base: CabParams
    scenarios: dict
    laws: dict
    points: tuple
    metrics: tuple
    t_end: float
    stability: StabilityCase | None = None
    sensors: str | None = None
    estimator: str | None = None

    def __post_init__(self):
        if self.design_metrics and self.stability is None:
            raise ParameterError(
                f"metrics {', '.join(self.design_metrics)}: a design metric needs the "
                "stability case it is measured in (stability=StabilityCase(...), in a "
                "spec file a [stability] table)"
            )

    @property
    def run_metrics(self) -> tuple:
        """The metrics of each simulated run (:data:`cabctl.sim.metrics.METRICS`)."""
        return tuple(m for m in self.metrics if m not in DESIGN_METRICS)

    @property
    def design_metrics(self) -> tuple:
        """The metrics of each design (:data:`cabctl.design.design_metrics.DESIGN_METRICS`)."""
        return tuple(m for m in self.metrics if m in DESIGN_METRICS)

    def runs(self) -> list[dict]:
        """Every run: each point on each scenario with each law, as the run's inputs
        ``{"scenario": .., "law": .., <swept name>: value, ...}``."""
        on = {} if self.sensors is None else {"sensors": self.sensors}
        if self.estimator is not None:
            on["estimator"] = self.estimator
        return [
            {"scenario": s, "law": law, **on, **point}
            for point in self.points
            for s in self.scenarios
            for law in self.laws
        ]

    def sensors_of(self, run: dict):
        """The :class:`~controllers.sensing.SensorSet` a run's law reads (its swept
        ``sensors.seed`` set), None for the exact state."""
        if self.sensors is None:
            return None
        sensors = parse_sensors(self.sensors)
        seed = run.get("sensors.seed")
        return sensors if seed is None else sensors.with_seed(_whole_seed(seed))

    def estimator_object(self):
        """The estimator of ``estimator`` (None: by what each law reads)."""
        return None if self.estimator is None else ESTIMATORS[self.estimator]()

    def realise(self, run: dict, params: CabParams | None = None, parsed: dict | None = None):
        """``(params, excitation, law)`` of one run of :meth:`runs` (``params``, if given,
        the run's cab, :meth:`cab`, made already; ``parsed``, if given, a dict of the
        excitations parsed so far by their spec, read and filled: the runs sharing a spec
        share its excitation, parsed once)."""
        law, spec = self.laws[run["law"]], self.scenarios[run["scenario"]]
        for name, value in run.items():
            if name.startswith("law."):
                law = _set_law(law, name[4:], value, name)
            elif name.startswith("excitation."):
                key = name[len("excitation.") :]
                if _kind_has(spec, key):
                    spec = _set_excitation_key(spec, key, value)
        excitation = None if parsed is None else parsed.get(spec)
        if excitation is None:
            excitation = parse_excitation(spec)
            if parsed is not None:
                parsed[spec] = excitation
        return self.cab(run) if params is None else params, excitation, law

    def cab(self, run: dict) -> CabParams:
        """The cab of one run of :meth:`runs` (or of a point): the base with the run's cab
        values set (:func:`set_cab_values`)."""
        return set_cab_values(self.base, self.cab_values(run))

    def definitions(self) -> dict[str, str]:
        """What the names a run's inputs hold stand for: each law's spec, each scenario's
        excitation, and the base (the cab, ``t_end`` and the stability case), as text; a
        store's runs are those of these definitions
        (:meth:`cabctl.design.store.ResultStore.check_definitions`)."""
        unnamed = dataclasses.replace(self.base, name="")  # the cab's label is not its numbers
        cab = hashlib.sha256(repr(unnamed).encode()).hexdigest()[:24]
        return {
            **{f"law {name}": law_spec(law) for name, law in self.laws.items()},
            **{f"scenario {name}": _canonical(spec) for name, spec in self.scenarios.items()},
            "base": f"t_end = {self.t_end!r} s, cab {cab}, stability {self.stability!r}",
        }

    def check(self) -> None:
        """Build runs' cabs, excitations and laws once, and each law's parameters on its
        cabs, so that a value a run would refuse is refused now, naming the point.

        Every value of every swept quantity is checked on its own (on the base cab, with
        each scenario and law); every combination as well when the spec has at most
        :data:`CHECK_ALL_DESIGNS` distinct cabs. Beyond that (a cab takes about 2 ms to
        build and check) a combination only the pair refuses (``damping_min`` above
        ``damping_max`` from two quantities) fails its own runs, stored with the reason.
        """
        cabs: dict = {}
        laws: set = set()
        parsed: dict = {}
        every = self.design_count() <= CHECK_ALL_DESIGNS
        points = self.points if every else _one_at_a_time(self.points)
        for point in points:
            self._check_point(point, cabs, laws, parsed)

    def _check_point(self, point: dict, cabs: dict, laws: set, parsed: dict) -> None:
        run = point
        try:
            key = self.design_key(point)
            params = cabs.get(key)
            if params is None:
                params = cabs[key] = self.cab(point)
                if self.stability is not None:
                    try:
                        self.stability.damping_of(params)
                    except ParameterError as e:
                        raise ParameterError(f"[stability] {e}") from None
            for s in self.scenarios:
                for name in self.laws:
                    run = {"scenario": s, "law": name, **point}
                    _, excitation, law = self.realise(run, params, parsed)
                    # a law its estimator cannot feed is refused now
                    on_sensors(law, self.sensors_of(run), self.estimator_object(), None, excitation)
                    if (law, key) not in laws:
                        laws.add((law, key))
                        parameter_vector(law, params)
        except (ParameterError, TypeError) as e:
            where = f"sweep point {short_repr(run)}" if point else f"[laws] {run['law']}"
            raise ParameterError(f"{where}: {e}") from None

    def design_count(self) -> int:
        """The distinct cabs of the spec's points."""
        return len({self.design_key(p) for p in self.points})

    @classmethod
    def design_key(cls, run: dict) -> tuple:
        """The design of a run or a point, hashable: its swept cab values, in order."""
        return tuple(cls.cab_values(run).items())

    @staticmethod
    def cab_values(run: dict) -> dict:
        """The swept cab values of a run or a point, by name."""
        return {
            name: value
            for name, value in run.items()
            if name not in ("scenario", "law", "sensors", "estimator")
            and not name.startswith(("law.", "excitation.", "sensors."))
        }


def _one_at_a_time(points) -> list[dict]:
    """Points that set one swept quantity each: every distinct value of it among
    ``points``, or, for more than a thousand (a range or samples, monotone between), its
    least and largest."""
    values: dict = {}
    for point in points:
        for name, value in point.items():
            values.setdefault(name, set()).add(value)
    checked = []
    for name, seen in values.items():
        ordered = sorted(seen, key=lambda v: (isinstance(v, str), v))
        if len(ordered) > 1000:
            ordered = [ordered[0], ordered[-1]]
        checked += [{name: v} for v in ordered]
    return checked


def _law_has(law, path: str) -> bool:
    head, _, rest = path.partition(".")
    if rest:
        inner = getattr(law, head, None)
        return hasattr(inner, "numeric_fields") and _law_has(inner, rest)
    return head in law.numeric_fields


def _law_fields(law) -> list[str]:
    names = list(law.numeric_fields)
    base = getattr(law, "base", None)  # a supervisor's base law
    if hasattr(base, "numeric_fields"):
        names += [f"base.{n}" for n in _law_fields(base)]
    return names


def _kind_keys(spec: str) -> list[str]:
    kind = spec.partition(":")[0].strip().lower()
    return list(spec_keys(KINDS[kind])) if kind in KINDS else []


def _kind_has(spec: str, key: str) -> bool:
    return key.lower() in _kind_keys(spec)


def _set_law(law, path: str, value, name: str):
    """``law`` with ``path`` set, or ``law`` itself if it has no such number (the quantity is
    swept for the spec's other laws; :func:`load_spec` checks one of them has it)."""
    if not _law_has(law, path):
        return law
    head, _, rest = path.partition(".")
    if rest:
        return dataclasses.replace(law, **{head: _set_law(getattr(law, head), rest, value, name)})
    return dataclasses.replace(law, **{head: value})


def _set_excitation_key(spec: str, key: str, value) -> str:
    kind, _, body = spec.partition(":")
    pairs = [p.split("=", 1) for p in body.split(",") if p]
    keys = [k.strip().lower() for k, _ in pairs]
    text = repr(float(value)) if isinstance(value, float) else str(value)  # every digit
    if key.lower() in keys:
        pairs[keys.index(key.lower())][1] = text
    else:
        pairs.append([key, text])
    return f"{kind}:" + ",".join(f"{k}={v}" for k, v in pairs)


def load_spec(source, *, max_runs: int | None = None, check: bool = True) -> StudySpec:
    """A :class:`StudySpec` from a TOML file (a path) or its parsed mapping, every table,
    name, value and unit checked before any run.

    Parameters
    ----------
    source : str, Path or mapping
        The spec file, or its parsed TOML.
    max_runs : int, optional
        The most runs the spec may ask for (default :data:`cabctl.core.work.MAX_RUNS`);
        checked before the points are made, so a spec of a million runs is refused at once.
    check : bool
        Also build every run's cab, excitation and law once (:meth:`StudySpec.check`);
        False leaves that to the caller (who may first show the plan of a large study).

    Raises
    ------
    ParameterError
        Anything a spec must not be: an unreadable or invalid file, a table given as a
        value, an unknown table or key, a value of the wrong type or out of range, a law
        keyword the law does not take, more runs than ``max_runs``; the message names the
        table and key.
    """
    limit = MAX_RUNS if max_runs is None else check_count("max_runs", max_runs)
    data, folder = _read(source)
    tables = _tables(data)
    base_table = tables["base"]
    reject_unknown_keys(base_table, ("params", "t_end", "metrics"), "[base]")
    base = CabParams.default()
    if "params" in base_table:  # a relative path is relative to the spec's folder
        name = base_table["params"]
        if not isinstance(name, str) or not name.strip():
            raise ParameterError(
                f"[base] params = {short_repr(name)}: expected the name of a cab parameter "
                "file (a string)"
            )
        base = CabParams.from_toml(folder / Path(name))
    t_end = check_number(
        "[base] t_end", base_table.get("t_end", 10.0), "s", positive=True, limits=DURATION
    )
    metrics = _metrics(base_table.get("metrics", DEFAULT_METRICS))
    case = _stability_table(tables["stability"], "stability" in data, metrics)
    scenarios = _scenarios(tables["scenarios"])
    laws = {
        name: law_from_table(value, f"[laws] {name}")
        for name, value in (tables["laws"] or {"passive": "passive"}).items()
    }
    sweep = tables["sweep"]
    per_point = len(scenarios) * len(laws)
    if "sample" in data:
        points = _sample(tables["sample"], sweep, per_point, limit)
    else:
        points = _grid(sweep, per_point, limit)
    sensors, estimator = _sensors_table(tables["sensors"], "sensors" in data)
    _check_swept_names(sweep, laws, scenarios, sensors)
    spec = StudySpec(base, scenarios, laws, points, metrics, t_end, case, sensors, estimator)
    if check:
        spec.check()
    return spec


#: The tables of a spec and what each holds (for messages).
_TABLES = {
    "base": "params, t_end, metrics",
    "scenarios": "name = excitation spec",
    "laws": "name = law spec or {law = NAME, field = value}",
    "sweep": "quantity = a list or {start, stop, num}",
    "sample": "n, seed",
    "sensors": "set, estimator",
    "stability": "excitation, damping, settle_periods, frequencies",
}


def _read(source) -> tuple[dict, Path]:
    """The parsed spec and the folder its relative paths start from."""
    if isinstance(source, str | Path):
        path = Path(source)
        return read_toml_file(path, "sweep spec", "a spec nests 4"), path.parent
    if not isinstance(source, Mapping):
        raise TypeError(
            f"sweep spec: expected a path or a mapping (parsed TOML), got {type(source).__name__}"
        )
    if toml_depth(source) > MAX_DEPTH:
        raise ParameterError(
            f"sweep spec: tables and arrays nested more than {MAX_DEPTH} levels deep "
            "(a spec nests 4)"
        )
    return dict(source), Path.cwd()


def _tables(data: dict) -> dict[str, dict]:
    """Each table of the spec (empty where it is left out), each checked to be a table with
    names for keys."""
    reject_unknown_keys(data, _TABLES, "")
    tables = {}
    for name, holds in _TABLES.items():
        table = data.get(name, {})
        if not isinstance(table, Mapping):
            raise ParameterError(
                f"{name} = {short_repr(table)}: expected a table [{name}] ({holds})"
            )
        for key in table:
            if not isinstance(key, str) or not key.strip():
                raise ParameterError(f"[{name}]: key {short_repr(key)}: expected a name")
        tables[name] = dict(table)
    return tables


def _stability_table(table: dict, given: bool, metrics: tuple) -> StabilityCase | None:
    """The ``[stability]`` case, which a spec asking for a design metric must have and one
    asking for none must not."""
    design = [m for m in metrics if m in DESIGN_METRICS]
    if design and not given:
        raise ParameterError(
            f"[base] metrics: {', '.join(design)} needs a [stability] table naming the "
            'periodic case: excitation = "sine:amplitude=..,frequency=..,pattern=..", '
            'damping = "soft" (k_min, the default), "hard", "passive" or [N s/m]'
        )
    if given and not design:
        raise ParameterError(
            "[stability]: no metric of [base] metrics uses it; add a design metric ("
            f"{', '.join(DESIGN_METRICS)}) or leave the table out"
        )
    return stability_case(table) if given else None


def _scenarios(table: dict) -> dict[str, str]:
    """``[scenarios]``: name -> excitation spec, each parsed once."""
    scenarios = table or {"road": "road:class=C,speed_kmh=60,seed=1"}
    for name, spec in scenarios.items():
        if not isinstance(spec, str):
            raise ParameterError(
                f"[scenarios] {name} = {short_repr(spec)}: expected an excitation spec (a "
                'string such as "road:class=C,speed_kmh=60,seed=1")'
            )
        try:
            parse_excitation(spec)
        except ParameterError as e:
            raise ParameterError(f"[scenarios] {name}: {e}") from None
    return dict(scenarios)


def _too_many(runs: int, limit: int, how: str) -> ParameterError:
    return ParameterError(
        f"sweep spec: {format_count(runs)} runs ({how}), more than max_runs = "
        f"{format_count(limit)}; split the study or raise the limit (cabctl sweep --max-runs)"
    )


def _grid(sweep: dict, per_point: int, limit: int) -> tuple[dict, ...]:
    """The points of a ``[sweep]`` grid: every combination, its size checked against
    ``limit`` (runs) before any is made."""
    sizes = {name: axis_size(name, value) for name, value in sweep.items()}
    runs = math.prod(sizes.values()) * per_point
    if runs > limit:
        shape = " x ".join(f"{n} {name}" for name, n in sizes.items())
        raise _too_many(runs, limit, f"{shape} values x {per_point} scenario-law pairs")
    axes = {name: axis_values(name, v) for name, v in sweep.items()}
    return tuple(dict(zip(axes, combo, strict=True)) for combo in itertools.product(*axes.values()))


def _sample(table: dict, sweep: dict, per_point: int, limit: int) -> tuple[dict, ...]:
    """The points of ``[sample]``: Latin-hypercube samples of the ``[sweep]`` bounds."""
    reject_unknown_keys(table, ("n", "seed"), "[sample]")
    n = check_number("[sample] n", table.get("n"), "-", positive=True)
    if n != int(n):
        raise ParameterError(f"[sample] n = {short_repr(table.get('n'))} [-]: a whole number")
    if int(n) * per_point > limit:
        raise _too_many(
            int(n) * per_point,
            limit,
            f"{format_count(int(n))} samples x {per_point} scenario-law pairs",
        )
    seed = check_seed("[sample] seed", table.get("seed", 0))
    bounds = {}
    for name, b in sweep.items():
        if not (isinstance(b, Mapping) and set(b) == {"low", "high"}):
            raise ParameterError(
                f"sweep {name!r} = {short_repr(b)}: with [sample], expected {{low, high}}"
            )
        bounds[name] = (
            check_number(f"sweep {name!r}.low", b["low"], "-"),
            check_number(f"sweep {name!r}.high", b["high"], "-"),
        )
    return tuple(latin_hypercube(bounds, int(n), seed))


def _sensors_table(table: dict, given: bool) -> tuple[str | None, str | None]:
    """The ``[sensors]`` table's set and estimator, checked (None, None without one)."""
    if not given:
        return None, None
    reject_unknown_keys(table, ("set", "estimator"), "[sensors]")
    if "set" not in table:
        raise ParameterError('[sensors]: no set = "NAME[:seed=N]" (e.g. "default:seed=1")')
    text = table["set"]
    if not isinstance(text, str):
        raise ParameterError(
            f"[sensors] set = {short_repr(text)}: expected a sensor set name such as "
            '"default:seed=1"'
        )
    try:
        parse_sensors(text)
    except ParameterError as e:
        raise ParameterError(f"[sensors] set: {e}") from None
    estimator = table.get("estimator")
    if estimator is not None and estimator not in ESTIMATORS:
        raise ParameterError(
            f"[sensors] estimator = {short_repr(estimator)}: expected one of "
            f"{', '.join(ESTIMATORS)}"
        )
    return text.strip(), estimator


def _whole_seed(value) -> int:
    """A swept ``sensors.seed`` as a whole number >= 0."""
    if isinstance(value, bool) or not float(value).is_integer() or value < 0:
        raise ParameterError(f"sensors.seed = {short_repr(value)}: expected a whole number >= 0")
    return int(value)


def _canonical(scenario: str) -> str:
    """An excitation spec as :func:`cabctl.excitation.fields.to_spec` writes it (keys in
    order, numbers as floats, defaults filled in), so that spellings of one excitation agree;
    a scenario's name as it is."""
    try:
        return to_spec(parse_excitation(scenario))
    except ParameterError:
        return scenario


def _check_swept_names(sweep: dict, laws: dict, scenarios: dict, sensors=None) -> None:
    """Every ``law.*`` and ``excitation.*`` name is a number of at least one law or
    scenario, ``sensors.*`` is ``sensors.seed`` with a ``[sensors]`` table (cab names are
    checked with their values, :meth:`StudySpec.check`)."""
    for name in sweep:
        if name.startswith("sensors."):
            if name != "sensors.seed":
                raise ParameterError(f"sweep {name!r}: of the sensors only sensors.seed sweeps")
            if sensors is None:
                raise ParameterError(f"sweep {name!r}: needs a [sensors] table (the set)")
        if name.startswith("law.") and not any(_law_has(law, name[4:]) for law in laws.values()):
            raise ParameterError(
                f"sweep {name!r}: no law of the spec has it; their numbers: "
                + "; ".join(f"{n}: {', '.join(_law_fields(law))}" for n, law in laws.items())
            )
        if name.startswith("excitation.") and not any(
            _kind_has(spec, name[len("excitation.") :]) for spec in scenarios.values()
        ):
            raise ParameterError(
                f"sweep {name!r}: no scenario's excitation has that key; theirs: "
                + "; ".join(f"{n}: {', '.join(_kind_keys(s))}" for n, s in scenarios.items())
            )


def _metrics(names) -> tuple[str, ...]:
    """The ``[base] metrics`` names, each a run metric (:data:`cabctl.sim.metrics.METRICS`) or a
    design metric (:data:`cabctl.design.design_metrics.DESIGN_METRICS`)."""
    if isinstance(names, str):
        names = [names]
    if (
        not isinstance(names, list | tuple)
        or not names
        or not all(isinstance(n, str) for n in names)
    ):
        raise ParameterError(f"[base] metrics = {short_repr(names)}: expected a list of names")
    unknown = [n for n in names if n not in METRICS and n not in DESIGN_METRICS]
    if unknown:
        raise ParameterError(
            f"[base] metrics = {list(names)!r}: unknown {unknown}; run metrics: "
            f"{', '.join(METRICS)}; design metrics: {', '.join(DESIGN_METRICS)}"
        )
    run = [n for n in names if n not in DESIGN_METRICS]
    if run:
        metric_names(run)
    return tuple(names)
