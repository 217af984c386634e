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
  must have it.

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
import itertools
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import controllers
from cabctl.cab.params import CabParams
from cabctl.core.errors import ParameterError
from cabctl.core.validation import check_number, short_repr
from cabctl.design.design_metrics import DESIGN_METRICS, StabilityCase, stability_case
from cabctl.excitation import parse_excitation
from cabctl.excitation.spec import KINDS, spec_keys
from cabctl.sim.metrics import METRICS, metric_names
from controllers.spec import parse_law

__all__ = [
    "DEFAULT_METRICS",
    "StudySpec",
    "axis_values",
    "cab_names",
    "latin_hypercube",
    "law_classes",
    "load_spec",
    "set_cab",
    "set_cab_values",
]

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


def law_classes() -> dict:
    """The laws a spec can name: ``{class name: class}``."""
    return {
        name: getattr(controllers, name)
        for name in controllers.__all__
        if isinstance(getattr(controllers, name), type)
        and issubclass(getattr(controllers, name), controllers.ControlLaw)
        and getattr(controllers, name) is not controllers.ControlLaw
    }


# ------------------------------------------------------------------------------ the cab
def cab_names(params: CabParams) -> list[str]:
    """Every swept cab name of ``params`` (module docstring), mount selections spelled out
    for ``*`` only."""
    names = ["mass", "gravity", *(f"seat.{a}" for a in _XYZ), *(f"inertia.{k}" for k in _INERTIA)]
    return names + [f"mounts.*.{f}" for f in _mount_fields(params.mounts[0])]


def _spring_numbers(spring) -> list[str]:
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
    """``mount`` with ``edits`` (:func:`_mount_edit` keys) applied, built once. A position
    keeps its side: the value sets the coordinate's size where it is not 0."""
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
        fields[part] = dataclasses.replace(getattr(mount, part), **changes)
    return dataclasses.replace(mount, **fields)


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
def axis_values(name: str, value) -> tuple[float | str, ...]:
    """The values of one swept quantity: a list, ``{start, stop, num[, log]}`` or
    ``{start, stop, step}``."""
    if isinstance(value, list | tuple):
        if not value:
            raise ParameterError(f"sweep {name!r}: an empty list")
        return tuple(value)
    if not isinstance(value, dict):
        raise ParameterError(
            f"sweep {name!r} = {value!r}: expected a list or {{start, stop, num}} / "
            "{start, stop, step}"
        )
    unknown = set(value) - {"start", "stop", "num", "step", "log"}
    if unknown or "start" not in value or "stop" not in value or not {"num", "step"} & set(value):
        extra = f"; unknown: {', '.join(sorted(unknown))}" if unknown else ""
        raise ParameterError(
            f"sweep {name!r} = {value!r}: expected keys start, stop and num or step "
            f"(log = true for geometric spacing){extra}"
        )
    start = check_number(f"sweep {name!r}.start", value["start"], "-")
    stop = check_number(f"sweep {name!r}.stop", value["stop"], "-")
    if "num" in value:
        num = check_number(f"sweep {name!r}.num", value["num"], "-", positive=True)
        if num != int(num):
            raise ParameterError(f"sweep {name!r}.num = {value['num']!r}: expected a whole number")
        if value.get("log", False):
            if start <= 0 or stop <= 0:
                raise ParameterError(f"sweep {name!r}: a log range needs start, stop > 0")
            return tuple(float(v) for v in np.geomspace(start, stop, int(num)))
        return tuple(float(v) for v in np.linspace(start, stop, int(num)))
    step = check_number(f"sweep {name!r}.step", value.get("step"), "-", positive=True)
    n = math.floor((stop - start) / step + 1e-9) + 1
    if n < 1:
        raise ParameterError(f"sweep {name!r}: stop below start")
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
    """

    base: CabParams
    scenarios: dict
    laws: dict
    points: tuple
    metrics: tuple
    t_end: float
    stability: StabilityCase | None = None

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
        return [
            {"scenario": s, "law": law, **point}
            for point in self.points
            for s in self.scenarios
            for law in self.laws
        ]

    def realise(self, run: dict, params: CabParams | None = None):
        """``(params, excitation, law)`` of one run of :meth:`runs` (``params``, if given,
        the run's cab, :meth:`cab`, made already)."""
        law, spec = self.laws[run["law"]], self.scenarios[run["scenario"]]
        for name, value in run.items():
            if name.startswith("law."):
                law = _set_law(law, name[4:], value, name)
            elif name.startswith("excitation."):
                key = name[len("excitation.") :]
                if _kind_has(spec, key):
                    spec = _set_excitation_key(spec, key, value)
        return self.cab(run) if params is None else params, parse_excitation(spec), law

    def cab(self, run: dict) -> CabParams:
        """The cab of one run of :meth:`runs` (or of a point): the base with the run's cab
        values set (:func:`set_cab_values`)."""
        return set_cab_values(self.base, self.cab_values(run))

    @staticmethod
    def cab_values(run: dict) -> dict:
        """The swept cab values of a run or a point, by name."""
        return {
            name: value
            for name, value in run.items()
            if name not in ("scenario", "law") and not name.startswith(("law.", "excitation."))
        }


def _named_law(name: str, field: str, kind):
    """The law a ``[laws]`` entry names in ``field``: a class name of :mod:`controllers`
    (``"SkyhookOnOff"``) or a law spec (``"skyhook_on_off:k_sky=3000"``)."""
    classes = law_classes()
    if kind in classes:
        return classes[kind]()
    if not isinstance(kind, str):
        raise ParameterError(f"[laws] {name}: {field} = {kind!r}; expected a law name or spec")
    try:
        return parse_law(kind)
    except ParameterError as e:
        reason = str(e).removeprefix(f"law {kind!r}: ")
        raise ParameterError(f"[laws] {name}: {field} = {kind!r}: {reason}") from None


def _spec_law(name: str, value):
    """A ``[laws]`` entry: a law spec string, or a table ``{law = NAME, field = value}``."""
    if not isinstance(value, dict):
        return _named_law(name, "law", value)
    table = dict(value)
    law = _named_law(name, "law", table.pop("law", None))
    if "base" in table:
        table["base"] = _named_law(name, "base", table.pop("base"))
    fields = {f.name for f in dataclasses.fields(law) if f.init}
    unknown = sorted(set(table) - fields)
    if unknown:
        raise ParameterError(
            f"[laws] {name}: {type(law).__name__} has no field {unknown[0]!r}; "
            f"its fields: {', '.join(sorted(fields))}"
        )
    try:
        return dataclasses.replace(law, **table)
    except (TypeError, ValueError) as e:
        raise ParameterError(f"[laws] {name}: {e}") from None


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


def load_spec(source) -> StudySpec:
    """A :class:`StudySpec` from a TOML file (a path) or its parsed mapping, every name and
    value checked, and every run's cab, excitation and law built once, before any run."""
    import tomllib

    folder = Path.cwd()
    if isinstance(source, str | Path):
        path = Path(source)
        folder = path.parent
        try:
            data = tomllib.loads(path.read_text())
        except OSError as e:
            raise ParameterError(f"sweep spec {str(path)!r}: cannot read it ({e.strerror})") from e
        except tomllib.TOMLDecodeError as e:
            raise ParameterError(f"sweep spec {str(path)!r}: not valid TOML ({e})") from e
    else:
        data = dict(source)
    unknown = set(data) - {"base", "scenarios", "laws", "sweep", "sample", "stability"}
    if unknown:
        raise ParameterError(
            f"sweep spec: unknown tables {', '.join(sorted(unknown))}; expected base, "
            "scenarios, laws, sweep, sample, stability"
        )
    base_table = dict(data.get("base", {}))
    extra = set(base_table) - {"params", "t_end", "metrics"}
    if extra:
        raise ParameterError(
            f"[base]: unknown keys {', '.join(sorted(extra))}; expected params, t_end, metrics"
        )
    base = CabParams.default()
    if "params" in base_table:  # a relative path is relative to the spec's folder
        base = CabParams.from_toml(folder / Path(base_table["params"]))
    t_end = check_number("[base] t_end", base_table.get("t_end", 10.0), "s", positive=True)
    metrics = _metrics(base_table.get("metrics", DEFAULT_METRICS))
    case = None
    design = [m for m in metrics if m in DESIGN_METRICS]
    if design and "stability" not in data:
        raise ParameterError(
            f"[base] metrics: {', '.join(design)} needs a [stability] table naming the "
            'periodic case: excitation = "sine:amplitude=..,frequency=..,pattern=..", '
            'damping = "soft" (k_min, the default), "hard", "passive" or [N s/m]'
        )
    if "stability" in data:
        if not design:
            raise ParameterError(
                "[stability]: no metric of [base] metrics uses it; add a design metric ("
                f"{', '.join(DESIGN_METRICS)}) or leave the table out"
            )
        case = stability_case(data["stability"])
    scenarios = dict(data.get("scenarios", {})) or {"road": "road:class=C,speed_kmh=60,seed=1"}
    for name, spec in scenarios.items():
        try:
            parse_excitation(spec)
        except ParameterError as e:
            raise ParameterError(f"[scenarios] {name}: {e}") from e
    laws = {
        name: _spec_law(name, value)
        for name, value in (dict(data.get("laws", {})) or {"passive": {"law": "Passive"}}).items()
    }
    sweep = dict(data.get("sweep", {}))
    if "sample" in data:
        sample = dict(data["sample"])
        n = int(check_number("[sample] n", sample.get("n"), "-", positive=True))
        seed = int(check_number("[sample] seed", sample.get("seed", 0), "-", nonnegative=True))
        bounds = {}
        for name, b in sweep.items():
            if not (isinstance(b, dict) and set(b) == {"low", "high"}):
                raise ParameterError(
                    f"sweep {name!r} = {b!r}: with [sample], expected {{low, high}}"
                )
            bounds[name] = (
                check_number(f"sweep {name!r}.low", b["low"], "-"),
                check_number(f"sweep {name!r}.high", b["high"], "-"),
            )
        points = tuple(latin_hypercube(bounds, n, seed))
    else:
        axes = {name: axis_values(name, v) for name, v in sweep.items()}
        points = tuple(
            dict(zip(axes, combo, strict=True)) for combo in itertools.product(*axes.values())
        )
    for name in sweep:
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
    spec = StudySpec(base, scenarios, laws, points, metrics, t_end, case)
    for point in spec.points:  # every value checked before any run, each cab built once
        run = point
        try:
            params = spec.cab(point)
            if case is not None:
                try:
                    case.damping_of(params)
                except ParameterError as e:
                    raise ParameterError(f"[stability] {e}") from None
            for s in spec.scenarios:
                for law in spec.laws:
                    run = {"scenario": s, "law": law, **point}
                    spec.realise(run, params)
        except ParameterError as e:
            raise ParameterError(f"sweep point {run}: {e}") from e
    return spec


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
