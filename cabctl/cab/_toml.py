"""TOML reading (onto a base cab) and annotated writing of :class:`cabctl.CabParams`."""

from __future__ import annotations

import dataclasses
from pathlib import Path

from cabctl.cab.linkage import AntiRollBar, Rod
from cabctl.cab.mount import Mount
from cabctl.cab.ranges import MAX_AXIS_TILT_DEG, RANGES
from cabctl.cab.springs import SPRING_KINDS, TabulatedSpring, spring_from_mapping, spring_to_mapping
from cabctl.cab.stops import EndStop, stop_from_mapping
from cabctl.core.errors import ParameterError
from cabctl.core.signals import MOUNT_NAMES
from cabctl.core.validation import reject_unknown_keys, short_repr

_TOP_UNITS = {
    "name": None,
    "mass": "kg",
    "inertia": "kg m^2",
    "seat": "m",
    "gravity": "m/s^2",
}
_TOP_HELP = {
    "name": "label used in plots and reports",
    "mass": "cab mass",
    "inertia": "inertia tensor about the CG, body axes X fwd / Y left / Z up",
    "seat": "driver-seat point relative to the CG, body frame",
    "gravity": "gravitational acceleration (0 = no preload)",
    "anti_roll_bars": "stabilizer bars across an axle of mounts",
    "rods": "Panhard or reaction rods from the cab to frame brackets",
}
_MOUNT_HELP = {
    "position": "cab attachment point E_i relative to the CG, body frame",
    "length": "element length |E_i - G_i| at the design pose (frame point straight below)",
    "damping": "passive axial damping k_z",
    "damping_min": "semi-active damper lower bound k_min",
    "damping_max": "semi-active damper upper bound k_max",
    "bushing_stiffness": "horizontal bushing stiffness c_xy (X and Y)",
    "bushing_damping": "horizontal bushing damping k_xy (X and Y)",
    "axis": "element direction at the design pose, frame point up to cab point",
}
_ELEMENT_HELP = {
    "axle": '"front" | "rear": the left and right mounts the bar joins',
    "torsional_stiffness": "bar torsional stiffness k_t",
    "arm_length": "bar arm length a (bar axis to drop link)",
    "name": "label, unique among the rods",
    "cab_point": "attachment on the cab, relative to the CG",
    "frame_point": "frame bracket at the design pose, relative to the CG",
    "stiffness": "axial stiffness of the rod and its end bushings",
    "damping": "axial damping of the rod's end bushings",
}
#: Range entries of the element fields whose RANGES key differs from the field's name.
_ELEMENT_RANGE = {"stiffness": "rod_stiffness", "damping": "rod_damping"}
#: The end-stop tables of a mount, and what each is.
_STOPS = {
    "bump_stop": "in bump, from u < -clearance on",
    "rebound_stop": "in rebound (a strap, the damper's stop), from u > clearance on",
}
_STOP_HELP = {
    "clearance": "free travel from the design pose to contact",
    "stiffness": "rate at contact k: F = k e + k3 e^3 on the penetration e",
    "cubic": "progressive term k3 (0: a linear stop)",
}
#: Mount keys of earlier versions, replaced by the end-stop tables.
_OLD_MOUNT_KEYS = ("stroke_limit", "bump_stop_stiffness")
_SPRING_HELP = {
    "kind": '"linear" | "cubic" | "air" | "table"',
    "stiffness": "axial stiffness c",
    "cubic": "cubic hardening c3: F = F0 - c u - c3 u^3",
    "effective_area": "effective area A_e",
    "volume": "air volume V0 at the design pose",
    "polytropic_index": "polytropic exponent n (1.0 isothermal .. 1.4 adiabatic)",
    "ambient_pressure": "ambient absolute pressure p_a",
    "area_slope": "a = dA_e/du, A = A_e + a u (< 0: the area grows in bump); |a|",
    "deflection": "compression from the free length at each point (strictly increasing)",
    "force": 'force at each point (strictly increasing); or csv = "file.csv"',
}
#: RANGES key of a spring or stop table's key, where it differs.
_RANGE_KEYS = {"force": "load"}


def params_from_mapping(cls, data: dict, base):
    """Build ``cls`` (CabParams) from parsed TOML, keys left out taken from ``base``."""
    if not isinstance(data, dict):
        raise ParameterError(f"parameters must be a table, got {type(data).__name__}")
    reject_unknown_keys(data, [*_TOP_UNITS, "mounts", *_ELEMENTS], "")
    top = {}
    for key, value in data.items():
        if key == "mounts":
            continue
        if key in _ELEMENTS:
            top[key] = _elements(key, value)
            continue
        if key == "name":
            if not isinstance(value, str):
                raise ParameterError(f"name = {short_repr(value)}: expected a string")
        elif key in ("mass", "gravity"):
            _number(key, value, _TOP_UNITS[key])
        elif not isinstance(value, list):
            raise ParameterError(
                f"{key} = {short_repr(value)}: expected an array [{_TOP_UNITS[key]}]"
            )
        top[key] = value
    if "inertia" in top:
        top["inertia"] = tuple(
            tuple(row) if isinstance(row, list) else row for row in top["inertia"]
        )
    mounts_data = data.get("mounts", {})
    if not isinstance(mounts_data, dict):
        raise ParameterError(
            f"mounts = {short_repr(mounts_data)}: expected tables [mounts.front_left] ..."
        )
    reject_unknown_keys(mounts_data, MOUNT_NAMES, "mounts")
    mount_fields = {f.name for f in dataclasses.fields(Mount)} - {"name"}
    mounts = []
    for mount in base.mounts:
        table = mounts_data.get(mount.name, {})
        where = f"mounts.{mount.name}"
        if not isinstance(table, dict):
            raise ParameterError(f"{where} = {short_repr(table)}: expected a table")
        for key in _OLD_MOUNT_KEYS:
            if key in table:
                raise ParameterError(
                    f"{where}.{key}: replaced by the end-stop tables [{where}.bump_stop] and "
                    f"[{where}.rebound_stop], each with clearance [m], stiffness [N/m] and "
                    "cubic [N/m^3] (cubic = 0.0: a linear stop)"
                )
        reject_unknown_keys(table, mount_fields, where)
        changes = {}
        for key, value in table.items():
            if key == "spring":
                changes[key] = _spring(value, mount.spring, f"{where}.spring")
            elif key in _STOPS:
                changes[key] = stop_from_mapping(value, getattr(mount, key), f"{where}.{key}")
            elif key in ("position", "axis"):
                if not isinstance(value, list):
                    raise ParameterError(
                        f"{where}.{key} = {short_repr(value)}: expected 3 numbers "
                        f"[{Mount.units[key]}]"
                    )
                changes[key] = tuple(value)
            else:
                changes[key] = _number(f"{where}.{key}", value, Mount.units[key])
        mounts.append(dataclasses.replace(mount, **changes))
    return dataclasses.replace(base, **top, mounts=tuple(mounts))


def _element_classes() -> dict:

    return {"anti_roll_bars": AntiRollBar, "rods": Rod}


#: The top-level arrays of tables and the element each holds.
_ELEMENTS = ("anti_roll_bars", "rods")


def checked_tables(cls, value, key: str):
    """``(where, table)`` of each table of the TOML array of tables ``key`` whose entries
    make ``cls`` (a frozen dataclass with a ``units`` map): the array and each table
    checked, no unknown key, every field without a default given."""
    if not isinstance(value, list):
        raise ParameterError(f"{key} = {short_repr(value)}: expected an array of tables [[{key}]]")
    fields = {f.name: f for f in dataclasses.fields(cls)}
    for i, table in enumerate(value):
        where = f"{key}[{i}]"
        if not isinstance(table, dict):
            raise ParameterError(f"{where} = {short_repr(table)}: expected a table")
        reject_unknown_keys(table, fields, where)
        missing = [
            name
            for name, f in fields.items()
            if name not in table and f.default is dataclasses.MISSING
        ]
        if missing:
            raise ParameterError(
                f"{where}: needs {', '.join(missing)} [{', '.join(cls.units[m] for m in missing)}]"
            )
        yield where, table


def _elements(key: str, value) -> tuple:
    """Anti-roll bars or rods from an array of tables; it replaces the base cab's list."""
    cls = _element_classes()[key]
    out = []
    for where, table in checked_tables(cls, value, key):
        kwargs = {}
        for name, item in table.items():
            unit = cls.units[name]
            if name in ("axle", "name"):
                kwargs[name] = item  # the element checks the string
            elif name.endswith("_point"):
                if not isinstance(item, list):
                    raise ParameterError(
                        f"{where}.{name} = {short_repr(item)}: expected 3 numbers [{unit}]"
                    )
                kwargs[name] = tuple(item)
            else:
                kwargs[name] = _number(f"{where}.{name}", item, unit)
        try:
            out.append(cls(**kwargs))
        except ParameterError as exc:
            raise ParameterError(f"{where}: {exc}") from None
    return tuple(out)


def _number(field: str, value, unit: str):
    """``value`` if it is a TOML number, else ParameterError; the classes check the rest
    (sign, finiteness, :data:`cabctl.cab.ranges.RANGES`) with their own messages."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ParameterError(f"{field} = {short_repr(value)}: expected a number [{unit}]")
    return value


def _spring(value, base_spring, where):
    if not isinstance(value, dict):
        raise ParameterError(f"{where} = {short_repr(value)}: expected a table with a 'kind'")
    kind = value.get("kind", base_spring.kind)
    if kind == base_spring.kind:
        base = spring_to_mapping(base_spring)
        if "csv" in value:  # the file replaces the base curve
            base = {k: v for k, v in base.items() if k not in TabulatedSpring.keys.values()}
        merged = {**base, **value}
    else:
        merged = dict(value)
    if not isinstance(kind, str) or kind not in SPRING_KINDS:
        raise ParameterError(
            f"{where}.kind = {short_repr(kind)}: "
            f"must be one of {', '.join(map(repr, SPRING_KINDS))}"
        )
    return spring_from_mapping(merged, where)


#: TOML basic-string escapes; the other control characters are written as \uXXXX.
_ESCAPES = {
    '"': '\\"',
    "\\": "\\\\",
    "\b": "\\b",
    "\t": "\\t",
    "\n": "\\n",
    "\f": "\\f",
    "\r": "\\r",
}


def _string(text: str) -> str:
    def escape(ch: str) -> str:
        if ch in _ESCAPES:
            return _ESCAPES[ch]
        return f"\\u{ord(ch):04X}" if ord(ch) < 0x20 or ord(ch) == 0x7F else ch

    return '"' + "".join(map(escape, text)) + '"'


def _value(v) -> str:
    if isinstance(v, str):
        return _string(v)
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float | int):
        return repr(float(v))
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {v!r} to TOML")


def resolve_csv_paths(data, folder) -> None:
    """Make each relative ``mounts.<name>.spring.csv`` path of parsed TOML ``data``
    relative to ``folder`` (the TOML file's), in place; anything else is left to the
    checks."""
    mounts = data.get("mounts") if isinstance(data, dict) else None
    if not isinstance(mounts, dict):
        return
    for table in mounts.values():
        spring = table.get("spring") if isinstance(table, dict) else None
        if isinstance(spring, dict) and isinstance(spring.get("csv"), str):
            path = Path(spring["csv"])
            if not path.is_absolute():
                spring["csv"] = str(Path(folder) / path)


def _line(key: str, value, unit: str | None, help_: str, range_key: str | None = None) -> str:
    text = f"{key} = {_value(value)}"
    note = f"[{unit}] {help_}" if unit else help_
    range_key = range_key or key
    if range_key in RANGES:
        r = RANGES[range_key]
        note += f"; range {'0 or ' if r.zero else ''}{r.low:g} .. {r.high:g}"
    return f"{text:<44} # {note}"


def dumps(mapping: dict) -> str:
    """Annotated TOML of a parameter mapping (``CabParams.to_mapping()``)."""
    lines = [
        "# cabctl cab parameters, SI units. Axes ISO 8855: X forward, Y left, Z up,",
        "# origin at the cab's centre of mass (CG). Keys left out keep the built-in",
        "# default cab's values. Static load shares follow the minimum-norm rule (README).",
        "",
    ]
    for key in _TOP_UNITS:
        lines.append(_line(key, mapping[key], _TOP_UNITS[key], _TOP_HELP[key]))
    for key in _ELEMENTS:  # an empty array must come before the first table
        if not mapping[key]:
            lines.append(_line(key, [], None, f"none; add [[{key}]] tables ({_TOP_HELP[key]})"))
    for name, table in mapping["mounts"].items():
        lines += ["", f"[mounts.{name}]"]
        for key, value in table.items():
            if key == "axis":
                help_ = f"{_MOUNT_HELP[key]}; tilt at most {MAX_AXIS_TILT_DEG:g} deg"
                lines.append(_line(key, value, None, help_, range_key=""))
            elif not isinstance(value, dict):
                lines.append(_line(key, value, Mount.units[key], _MOUNT_HELP[key]))
        spring = table["spring"]
        cls = SPRING_KINDS[spring["kind"]]
        units = {getattr(cls, "keys", {}).get(f, f): u for f, u in cls.units.items()}
        lines += ["", f"[mounts.{name}.spring]"]
        for key, value in spring.items():
            lines.append(_line(key, value, units.get(key), _SPRING_HELP[key], _RANGE_KEYS.get(key)))
        for stop, help_ in _STOPS.items():
            lines += ["", f"[mounts.{name}.{stop}]  # {help_}"]
            for key, value in table[stop].items():
                lines.append(
                    _line(key, value, EndStop.units[key], _STOP_HELP[key], EndStop.ranges[key])
                )
    for key, cls in _element_classes().items():
        for table in mapping[key]:
            lines += ["", f"[[{key}]]"]
            for name, value in table.items():
                unit = None if cls.units[name] == "-" else cls.units[name]
                help_ = _ELEMENT_HELP[name]
                lines.append(_line(name, value, unit, help_, _ELEMENT_RANGE.get(name)))
    return "\n".join(lines) + "\n"
