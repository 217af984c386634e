"""Law specs: a control law written as one string, wherever a law is taken.

Forms::

    skyhook_on_off                        # a law of the package by its spec name
    skyhook_on_off:k_sky=4000             # with fields set (numbers in the field's unit)
    passive:k_z=4800/4800/2300/2300       # a per-mount value, mounts in MOUNT_NAMES order
    triggered:base=skyhook_on_off(k_sky=3000),alarm_level=1.2
    skyhook_on_off:actuator.time_constant_s=0.02
    mypkg.laws:RollRate(gain=3000)        # a user's law: module (or file.py) : class (fields)
    ./my_laws.py:RollRate                 # from a file, its defaults

A value is a number, ``a/b/c/d`` (per mount, or a tuple of words), ``true``/``false``,
``none``, a law (for a field that holds one: ``base=...``) or a word (``lyapunov=paper``).
A dotted key sets a field of a field (``actuator.time_constant_s``). The law built is
checked by its own constructor; :func:`controllers.check_law` checks it against a cab.

:data:`LAWS` maps the spec names to the classes; :func:`describe` lists each law's fields,
defaults and units (the units are read from the ``[unit]`` of the field's entry in the
class docstring's Parameters section, the one place they are written).
"""

from __future__ import annotations

import dataclasses
import difflib
import importlib
import importlib.util
import numbers
import re
import sys
from dataclasses import dataclass
from pathlib import Path

from cabctl.core.errors import ParameterError
from cabctl.core.validation import check_number, short_repr
from controllers.acceleration import ADD, SHADD
from controllers.bang_bang import LyapunovBangBang
from controllers.h2 import H2Law
from controllers.hooks import Groundhook, SkyhookContinuous, SkyhookOnOff
from controllers.optimal import ClippedLQ, PreviewLQ
from controllers.passive import Passive, PassiveHard, PassiveSoft
from controllers.predictive import ModelPredictive
from controllers.protocol import ControlLaw, DamperActuator
from controllers.triggered import LyapunovTriggered

__all__ = [
    "LAWS",
    "LAW_ALIASES",
    "FieldInfo",
    "LawInfo",
    "describe",
    "law_from_table",
    "law_spec",
    "parse_law",
]

#: The laws of the package by spec name.
LAWS: dict[str, type[ControlLaw]] = {
    "passive": Passive,
    "passive_soft": PassiveSoft,
    "passive_hard": PassiveHard,
    "skyhook_on_off": SkyhookOnOff,
    "skyhook_continuous": SkyhookContinuous,
    "groundhook": Groundhook,
    "add": ADD,
    "sh_add": SHADD,
    "lyapunov_bang_bang": LyapunovBangBang,
    "lyapunov_triggered": LyapunovTriggered,
    "clipped_lq": ClippedLQ,
    "preview_lq": PreviewLQ,
    "h2": H2Law,
    "model_predictive": ModelPredictive,
}

#: Short names also read: ``skyhook`` is on-off skyhook, ``triggered`` the Lyapunov-
#: triggered law.
LAW_ALIASES: dict[str, str] = {"skyhook": "skyhook_on_off", "triggered": "lyapunov_triggered"}

_NAME = re.compile(r"[A-Za-z_]\w*\Z")
_WORDS = {"true": True, "false": False, "none": None}


@dataclass(frozen=True)
class FieldInfo:
    """One field of a law: its name, default, unit and what it is.

    Attributes
    ----------
    name : str
        The field (a spec key).
    default : object
        Its default value (None: derived from the cab, see ``doc``).
    unit : str
        Its unit, ``"-"`` for a dimensionless number, ``""`` where none is written.
    doc : str
        The first sentence of its docstring entry.
    numeric : bool
        A numeric field: it reaches the compiled step as an input, so two values of it
        share one compiled library.
    """

    name: str
    default: object
    unit: str
    doc: str
    numeric: bool


@dataclass(frozen=True)
class LawInfo:
    """A law of :data:`LAWS`: its spec name, class, label and fields.

    Attributes
    ----------
    name : str
        Spec name.
    cls : type
        The law class.
    label : str
        The default law's label.
    summary : str
        The first line of the class docstring.
    fields : tuple of FieldInfo
        The fields a spec may set, the class's own first, then ``actuator``.
    """

    name: str
    cls: type
    label: str
    summary: str
    fields: tuple[FieldInfo, ...]


# ---------------------------------------------------------------------------- splitting
def _split_top(text: str, sep: str) -> list[str]:
    """``text`` split at ``sep`` outside parentheses; unbalanced parentheses raise."""
    parts, depth, start = [], 0, 0
    for i, char in enumerate(text):
        if char == "(":
            depth += 1
        elif char == ")":
            depth -= 1
            if depth < 0:
                raise ValueError("a ')' without its '('")
        elif char == sep and depth == 0:
            parts.append(text[start:i])
            start = i + 1
    if depth:
        raise ValueError("a '(' without its ')'")
    parts.append(text[start:])
    return parts


def _head_and_body(text: str) -> tuple[str, str | None]:
    """``NAME(BODY)`` or ``NAME:BODY`` -> (NAME, BODY); ``NAME`` -> (NAME, None)."""
    text = text.strip()
    if text.endswith(")") and "(" in text:
        head, _, body = text.partition("(")
        return head.strip(), body[:-1]
    head, colon, body = text.partition(":")
    return head.strip(), (body if colon else None)


# ---------------------------------------------------------------------------- resolving
def _user_class(module_text: str, class_name: str, spec: str) -> type[ControlLaw]:
    """The class ``class_name`` of a module (dotted name) or a ``.py`` file."""
    try:
        if module_text.endswith(".py"):
            path = Path(module_text).expanduser()
            if not path.is_file():
                raise ParameterError(f"law {spec!r}: no file {str(path)!r}")
            name = f"cabctl_user_laws_{path.stem}"
            module = sys.modules.get(name)
            if module is None or getattr(module, "__file__", None) != str(path.resolve()):
                loader = importlib.util.spec_from_file_location(name, path.resolve())
                module = importlib.util.module_from_spec(loader)
                sys.modules[name] = module  # dataclasses look their module up
                module.__law_source__ = str(path)  # what law_spec writes for its laws
                loader.loader.exec_module(module)
        else:
            module = importlib.import_module(module_text)
    except ParameterError:
        raise
    except ImportError as exc:
        raise ParameterError(f"law {spec!r}: cannot import {module_text!r} ({exc})") from None
    cls = getattr(module, class_name, None)
    if not (isinstance(cls, type) and issubclass(cls, ControlLaw)):
        raise ParameterError(
            f"law {spec!r}: {module_text} has no control law {class_name!r} "
            "(a class deriving from controllers.ControlLaw)"
        )
    return cls


def _package_class(name: str, spec: str) -> type[ControlLaw]:
    key = LAW_ALIASES.get(name.lower(), name.lower())
    if key in LAWS:
        return LAWS[key]
    close = difflib.get_close_matches(key, [*LAWS, *LAW_ALIASES], n=1)
    hint = f" (did you mean {close[0]!r}?)" if close else ""
    raise ParameterError(
        f"law {spec!r}: unknown law {name!r}{hint}; expected one of {', '.join(LAWS)} "
        "or module:Class(...) for your own (cabctl laws lists them)"
    )


def _class_and_body(text: str, spec: str) -> tuple[type[ControlLaw], str | None]:
    """The class a spec names and the text of its fields."""
    text = text.strip()
    head, body = _head_and_body(text)
    if _NAME.match(head) and LAW_ALIASES.get(head.lower(), head.lower()) in LAWS:
        return _package_class(head, spec), body
    # a user's law: MODULE:Class or MODULE:Class(fields), MODULE a dotted name or a file
    target, paren, fields = text.partition("(")
    module_text, colon, class_name = target.rpartition(":")
    if not colon:
        if _NAME.match(head):
            _package_class(head, spec)  # raises: an unknown law, with the names
        raise ParameterError(
            f"law {spec!r}: expected NAME, NAME:key=value,... or MODULE:Class(key=value,...)"
        )
    if not _NAME.match(class_name.strip()) or (paren and not fields.endswith(")")):
        raise ParameterError(f"law {spec!r}: expected MODULE:Class or MODULE:Class(key=value,...)")
    body = fields[:-1] if paren else None
    return _user_class(module_text.strip(), class_name.strip(), spec), body


def _fields(cls: type) -> dict[str, dataclasses.Field]:
    """The fields a spec may set: the constructor's, less a numeric field of a base that
    the class no longer reads (``passive_soft`` has no ``k_z``)."""
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    own = set(getattr(cls, "numeric_fields", ()))
    dropped = {
        name
        for base in cls.__mro__[1:]
        for name in getattr(base, "numeric_fields", ())
        if name not in own
    }
    return {name: f for name, f in fields.items() if name not in dropped}


def _value(raw: str, field: dataclasses.Field | None, spec: str):
    """A spec value as the field takes it."""
    raw = raw.strip()
    if field is not None and "ControlLaw" in str(field.type) and raw.lower() != "none":
        return _parse(raw, spec)
    if raw.lower() in _WORDS:
        return _WORDS[raw.lower()]
    words = raw.split("/") if "/" in raw else [raw]
    values = []
    for word in words:
        try:
            values.append(float(word))
        except ValueError:
            values.append(word.strip())
    if len(values) == 1:
        if field is not None and str(field.type).startswith("tuple"):
            return (values[0],)  # a tuple field given one entry
        return values[0]
    if any(isinstance(v, float) for v in values) and not all(isinstance(v, float) for v in values):
        raise ParameterError(f"law {spec!r}: {raw!r} mixes numbers and words")
    return tuple(values)


def _parse(text: str, spec: str) -> ControlLaw:
    cls, body = _class_and_body(text, spec)
    fields = _fields(cls)
    direct: dict = {}
    nested: dict[str, dict] = {}
    for item in _split_top(body, ",") if body and body.strip() else []:
        key, equals, raw = item.partition("=")
        key = key.strip()
        if not equals or not key:
            raise ParameterError(f"law {spec!r}: {item.strip()!r} is not key=value")
        head, dot, sub = key.partition(".")
        if head not in fields:
            raise ParameterError(f"law {spec!r}: {_takes(cls, [head])}")
        if dot:
            nested.setdefault(head, {})[sub] = raw
        else:
            direct[head] = _value(raw, fields[head], spec)
    for head, values in nested.items():
        inner = direct.get(head, _default(fields[head]))
        if not dataclasses.is_dataclass(inner):
            raise ParameterError(f"law {spec!r}: {head} has no fields to set")
        inner_fields = _fields(type(inner))
        unknown = sorted(set(values) - set(inner_fields))
        if unknown:
            raise ParameterError(f"law {spec!r}: {head}: {_takes(type(inner), unknown)}")
        changes = {k: _value(v, inner_fields[k], spec) for k, v in values.items()}
        direct[head] = _build(type(inner), {**_as_dict(inner), **changes}, spec)
    return _build(cls, direct, spec)


def _takes(cls: type, unknown: list[str]) -> str:
    """``"Passive takes k_z [N s/m]; got nonsense"``: every field a spec of ``cls`` may set,
    with its unit, and the names given that are not among them (the closest suggested)."""
    infos = _infos(cls)
    takes = ", ".join(f"{i.name} [{i.unit}]" if i.unit else i.name for i in infos) or "no field"
    names = [i.name for i in infos] + list(_fields(cls))
    close = difflib.get_close_matches(str(unknown[0]), names, n=1)
    hint = f" (did you mean {close[0]!r}?)" if close else ""
    return f"{cls.__name__} takes {takes}; got {', '.join(map(str, unknown))}{hint}"


def law_from_table(table, where: str = "law") -> ControlLaw:
    """The control law a table names: ``{law = NAME or spec, field = value, ...}`` (a sweep
    spec's ``[laws]`` entry, parsed TOML).

    ``law`` is a spec name, a class name of the package (``"SkyhookOnOff"``) or a law spec
    (:func:`parse_law`); the other keys set fields: a number or a list of numbers (one per
    mount, :data:`cabctl.core.signals.MOUNT_NAMES` order) for a numeric field, a law (a spec
    string or a table like this one) for a field that holds one (``base``), a table for a
    part of the law (``actuator = {time_constant_s = 0.02}``), else a word, a number or a
    boolean as the field takes it.

    Raises
    ------
    ParameterError
        No ``law``, an unknown law, a key the law does not take (the message lists every
        field it takes, with units), or a value its field refuses; ``where`` begins the
        message.
    """
    if isinstance(table, str):
        return _named(table, where)
    if not isinstance(table, dict):
        raise ParameterError(
            f"{where} = {short_repr(table)}: expected a law spec (a string, cabctl laws lists "
            "them) or a table {law = NAME, field = value, ...}"
        )
    values = dict(table)
    if "law" not in values:
        raise ParameterError(
            f"{where}: no law = NAME in {short_repr(table)} (a spec name such as skyhook_on_off, "
            "a class name such as SkyhookOnOff, or a law spec)"
        )
    law = _named(values.pop("law"), f"{where}: law")
    return _with_table(law, values, where)


def _named(name, where: str) -> ControlLaw:
    """The law ``name`` names: a class name of the package or a law spec string."""
    classes = {cls.__name__: cls for cls in LAWS.values()}
    if isinstance(name, str) and name.strip() in classes:
        return classes[name.strip()]()
    if not isinstance(name, str):
        raise ParameterError(
            f"{where} = {short_repr(name)}: expected a law name or spec (a string)"
        )
    try:
        return parse_law(name)
    except ParameterError as e:
        reason = str(e).removeprefix(f"law {name!r}: ")
        raise ParameterError(f"{where} = {name!r}: {reason}") from None


def _with_table(obj, values: dict, where: str):
    """``obj`` (a law or a part of one) with the fields of ``values`` set from TOML values."""
    cls = type(obj)
    fields = _fields(cls)
    unknown = [k for k in values if k not in fields]
    if unknown:
        raise ParameterError(f"{where}: {_takes(cls, unknown)}")
    numeric = set(getattr(cls, "numeric_fields", ()))
    units = {i.name: i.unit for i in _infos(cls)}
    changes = {}
    for key, value in values.items():
        field, here = fields[key], f"{where}: {key}"
        current = getattr(obj, key)
        if "ControlLaw" in str(field.type) and not (isinstance(value, str) and value == "none"):
            changes[key] = law_from_table(value, here)
        elif isinstance(value, dict):
            if not dataclasses.is_dataclass(current) or isinstance(current, ControlLaw):
                raise ParameterError(f"{here} = {short_repr(value)}: {key} has no fields to set")
            changes[key] = _with_table(current, value, here)
        elif key in numeric:
            changes[key] = _numbers(here, value, units.get(key) or "-")
        elif isinstance(value, list):
            changes[key] = tuple(value)
        else:
            changes[key] = None if value == "none" else value
    try:
        return dataclasses.replace(obj, **changes)
    except (ParameterError, ValueError, TypeError) as exc:
        raise ParameterError(f"{where}: {str(exc).splitlines()[0]}") from None


def _numbers(where: str, value, unit: str):
    """A numeric field's value: a finite number, or a list of them (one per mount)."""
    if isinstance(value, list):
        if not value:
            raise ParameterError(f"{where} = []: expected a number [{unit}] or one per mount")
        return tuple(check_number(f"{where}[{i}]", v, unit) for i, v in enumerate(value))
    return check_number(where, value, unit)


def _as_dict(obj) -> dict:
    return {f.name: getattr(obj, f.name) for f in dataclasses.fields(obj) if f.init}


def _default(field: dataclasses.Field):
    if field.default is not dataclasses.MISSING:
        return field.default
    if field.default_factory is not dataclasses.MISSING:
        return field.default_factory()
    return None


def _build(cls: type, values: dict, spec: str):
    try:
        return cls(**values)
    except (ParameterError, ValueError, TypeError) as exc:
        message = str(exc).split("\n", 1)[0]
        raise ParameterError(f"law {spec!r}: {message}") from None


def parse_law(spec: str) -> ControlLaw:
    """The control law a spec string names (module docstring: the forms).

    Parameters
    ----------
    spec : str
        ``NAME``, ``NAME:key=value,...``, ``NAME(key=value,...)`` or
        ``MODULE:Class(key=value,...)`` (``MODULE`` a dotted module name or a ``.py`` file).

    Returns
    -------
    ControlLaw

    Raises
    ------
    ParameterError
        An unknown law or field, a value its field refuses, a module that does not import,
        or a class that is not a control law; the message names the spec.
    """
    if not isinstance(spec, str):
        raise TypeError(f"law spec: expected a string, got {type(spec).__name__}")
    if not spec.strip():
        raise ParameterError("law spec: empty; expected a law name (cabctl laws lists them)")
    try:
        return _parse(spec, spec)
    except ValueError as exc:  # unbalanced parentheses
        if isinstance(exc, ParameterError):
            raise
        raise ParameterError(f"law {spec!r}: {exc}") from None


# ------------------------------------------------------------------------------ writing
def _spec_value(value) -> str:
    if isinstance(value, ControlLaw):
        return law_spec(value, nested=True)
    if isinstance(value, bool) or value is None:
        return str(value).lower()
    if isinstance(value, tuple):
        return "/".join(_spec_value(v) for v in value)
    if isinstance(value, float):  # a numpy float too, written as a plain one
        return repr(float(value))
    if isinstance(value, numbers.Integral):
        return str(int(value))
    return str(value)


def law_spec(law: ControlLaw, nested: bool = False) -> str:
    """The spec string of ``law``: the fields that differ from their defaults, so that
    ``parse_law(law_spec(law)) == law`` for the laws of the package.

    Raises
    ------
    TypeError
        ``law`` is not a :class:`~controllers.protocol.ControlLaw`.
    """
    if not isinstance(law, ControlLaw):
        raise TypeError(
            f"law = {short_repr(law)}: expected a control law (a controllers.ControlLaw, "
            "e.g. SkyhookOnOff())"
        )
    names = {cls: name for name, cls in LAWS.items()}
    cls = type(law)
    source = getattr(sys.modules.get(cls.__module__), "__law_source__", cls.__module__)
    head = names.get(cls) or f"{source}:{cls.__name__}"
    changed = []
    for name, field in _fields(cls).items():
        value, default = getattr(law, name), _default(field)
        if value == default:
            continue
        if isinstance(value, DamperActuator) and isinstance(default, DamperActuator):
            for sub, sub_field in _fields(DamperActuator).items():
                if getattr(value, sub) != _default(sub_field):
                    changed.append(f"{name}.{sub}={_spec_value(getattr(value, sub))}")
            continue
        changed.append(f"{name}={_spec_value(value)}")
    if not changed:
        return head
    if nested or cls not in names:
        return f"{head}({','.join(changed)})"
    return f"{head}:{','.join(changed)}"


# ---------------------------------------------------------------------------- describing
def _field_docs(cls: type) -> dict[str, str]:
    """Field name -> its numpydoc entry's text, from the class and its bases."""
    docs: dict[str, str] = {}
    for klass in reversed(cls.__mro__):
        text = klass.__doc__ or ""
        section = re.search(
            r"Parameters\n\s*-+\n(.*?)(?:\n\s*\n\s*[A-Z]\w+\n\s*-+\n|\Z)", text, re.S
        )
        if not section:
            continue
        for match in re.finditer(
            r"^(\s*)(\w+) :[^\n]*\n((?:\1\s+[^\n]*\n?)*)", section.group(1), re.M
        ):
            docs[match.group(2)] = " ".join(match.group(3).split())
    return docs


def _unit(doc: str) -> str:
    found = re.search(r"\[([^\]]+)\]", doc)
    return found.group(1) if found else ""


def _first_sentence(doc: str) -> str:
    doc = re.sub(r"\s*\[[^\]]+\]", "", doc).replace("``", "")
    doc = re.sub(r":(?:data|func|class|mod):`~?([^`]+)`", r"\1", doc)
    sentence = re.split(r"(?<!e\.g)(?<!i\.e)(?<!Eq)\.\s+(?=[A-Z(])|;\s", doc)[0]
    return sentence.rstrip(".")


def _infos(cls: type, prefix: str = "") -> list[FieldInfo]:
    docs = _field_docs(cls)
    numeric = set(getattr(cls, "numeric_fields", ()))
    fields = list(_fields(cls).values())
    fields.sort(key=lambda f: f.name == "actuator")  # the class's own first
    infos = []
    for f in fields:
        if f.name == "actuator" and not getattr(cls, "semi_active", True):
            continue  # a passive damper applies its value as is: no valve
        default = _default(f)
        if dataclasses.is_dataclass(default) and not isinstance(default, ControlLaw):
            infos += _infos(type(default), prefix=f"{prefix}{f.name}.")
            continue
        doc = docs.get(f.name, "")
        infos.append(
            FieldInfo(
                f"{prefix}{f.name}", default, _unit(doc), _first_sentence(doc), f.name in numeric
            )
        )
    return infos


def describe(cls: type[ControlLaw], name: str | None = None) -> LawInfo:
    """The fields of a law class, with defaults and units (from its docstring); a field
    holding a dataclass (the actuator) is listed by its own fields, dotted."""
    try:
        label = cls().label
    except Exception:  # a law without defaults for every field
        label = cls.__name__
    summary = (cls.__doc__ or cls.__name__).strip().splitlines()[0].replace("``", "")
    return LawInfo(
        name=name or cls.__name__,
        cls=cls,
        label=label,
        summary=summary,
        fields=tuple(_infos(cls)),
    )
