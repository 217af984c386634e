"""``cabctl laws``: every damper law a spec can name, with its fields, defaults and units."""

from __future__ import annotations

from cabctl.cli.document import dumps
from cabctl.cli.output import Output
from controllers.spec import LAW_ALIASES, LAWS, describe

__all__ = ["cmd_laws"]


def _default_text(value) -> str:
    if value is None:
        return "none"
    if isinstance(value, tuple):
        return "/".join(str(v) for v in value)
    if hasattr(value, "__dataclass_fields__"):
        return type(value).__name__
    return f"{value:g}" if isinstance(value, float) else str(value)


def cmd_laws(args, out: Output) -> tuple[dict, str]:
    """``cabctl laws``: the laws and their fields; writes ``laws.json``."""
    infos = [describe(cls, name) for name, cls in LAWS.items()]
    doc = {
        "laws": [
            {
                "name": info.name,
                "class": f"{info.cls.__module__}.{info.cls.__name__}",
                "label": info.label,
                "summary": info.summary,
                "fields": [
                    {
                        "name": f.name,
                        "default": _default_text(f.default),
                        "unit": f.unit,
                        "numeric": f.numeric,
                        "doc": f.doc,
                    }
                    for f in info.fields
                ],
            }
            for info in infos
        ],
        "aliases": dict(LAW_ALIASES),
    }
    out.text("laws.json", dumps(doc))
    lines = [
        "Damper laws: --law NAME[:field=value,...] (cabctl simulate, suppress, tune; "
        "sweep specs); your own: --law MODULE:Class(field=value,...)",
        "A value is a number in the field's unit, a/b/c/d per mount "
        "(front_left/front_right/rear_left/rear_right), true/false, none, or a law.",
        "",
    ]
    aliases = {target: alias for alias, target in LAW_ALIASES.items()}
    for info in infos:
        also = f" (also {aliases[info.name]})" if info.name in aliases else ""
        lines.append(f"{info.name}{also}: {info.summary}")
        for f in info.fields:
            unit = f" [{f.unit}]" if f.unit else ""
            doc_text = f"  {f.doc}" if f.doc else ""
            lines.append(f"    {f.name} = {_default_text(f.default)}{unit}{doc_text}")
        lines.append("")
    lines.append("none: the value comes from the cab (its k_min, k_max, damping or modes).")
    return doc, "\n".join(lines)
