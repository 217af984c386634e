"""``cabctl bode``: the frame-to-seat transmissibility of a linear model."""

from __future__ import annotations

from cabctl.cli.commands._common import load_params
from cabctl.cli.document import dumps
from cabctl.cli.output import Output
from cabctl.core.signals import AXES
from cabctl.core.text import Column, format_table
from cabctl.linear.response import transmissibility

__all__ = ["cmd_bode"]


def cmd_bode(args, out: Output) -> tuple[dict, str]:
    """``cabctl bode``: the peak transmissibility per pattern; writes ``bode.png`` and
    ``bode.json``."""
    params = load_params(args)
    tr = transmissibility(params, f_min_hz=args.fmin, f_max_hz=args.fmax, model=args.model)
    doc = {"cab": params.name, **tr.to_dict()}
    out.figure("bode.png", tr.plot())
    out.text("bode.json", dumps(doc))

    def peak(v: dict | None) -> str:
        if v is None:  # the pattern does not move that axis
            return "-"
        return f"{v['peak']:>10.3f} @ {v['frequency_hz']:6.2f} Hz"

    columns = (Column("pattern", 14), *(Column(f"seat {a}", 22, ">", peak) for a in AXES))
    rows = [(pattern, *(by_axis.get(a) for a in AXES)) for pattern, by_axis in tr.peaks().items()]
    title = f"peak transmissibility frame -> seat acceleration ({args.model} model)"
    return doc, format_table(columns, rows, title=title)
