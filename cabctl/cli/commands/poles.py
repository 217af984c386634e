"""``cabctl poles``: the pole map of both linear models."""

from __future__ import annotations

from cabctl.cli.commands._common import load_params
from cabctl.cli.document import dumps
from cabctl.cli.output import Output
from cabctl.core.plotting import pole_map
from cabctl.linear.modes import coupled_modes

__all__ = ["cmd_poles"]


def cmd_poles(args, out: Output) -> tuple[dict, str]:
    """``cabctl poles``: the modes of both models; writes ``poles.png`` and ``poles.json``."""
    params = load_params(args)
    sets = [coupled_modes(params, m) for m in ("general", "eq10")]
    doc = {"cab": params.name, "models": {ms.model: ms.to_dict() for ms in sets}}
    out.figure("poles.png", pole_map(*sets, title=f"Pole map, {params.name} cab"))
    out.text("poles.json", dumps(doc))
    return doc, "\n\n".join(ms.table() for ms in sets)
