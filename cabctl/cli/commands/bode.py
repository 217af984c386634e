"""``cabctl bode``: the frame-to-seat transmissibility of a linear model."""

from __future__ import annotations

from cabctl.cli.commands._common import load_params
from cabctl.cli.document import dumps
from cabctl.cli.errors import UsageError
from cabctl.cli.output import Output
from cabctl.core.signals import AXES
from cabctl.core.text import Column, format_table
from cabctl.excitation.chassis import truck_of
from cabctl.linear.chassis import road_transmissibility
from cabctl.linear.response import transmissibility

__all__ = ["cmd_bode"]


def cmd_bode(args, out: Output) -> tuple[dict, str]:
    """``cabctl bode``: the peak transmissibility per pattern; writes ``bode.png`` and
    ``bode.json``."""
    params = load_params(args)
    truck = truck_of("--truck", args.truck) if args.truck is not None else None
    if args.speed is not None and truck is None:
        raise UsageError("--speed is the truck's: give --truck with it")
    tr = transmissibility(params, f_min_hz=args.fmin, f_max_hz=args.fmax, model=args.model)
    doc = {"cab": params.name, **tr.to_dict()}
    chassis = None
    if truck is not None:
        speed = (60.0 if args.speed is None else args.speed) / 3.6
        chassis = road_transmissibility(
            truck, params, speed, f_min_hz=args.fmin, f_max_hz=args.fmax
        )
        doc["truck"] = chassis.to_dict()
    out.figure("bode.png", tr.plot())
    if chassis is not None:
        out.figure("truck_transmissibility.png", chassis.plot())
    out.text("bode.json", dumps(doc))

    def peak(v: dict | None) -> str:
        if v is None:  # the pattern does not move that axis
            return "-"
        return f"{v['peak']:>10.3f} @ {v['frequency_hz']:6.2f} Hz"

    columns = (Column("pattern", 14), *(Column(f"seat {a}", 22, ">", peak) for a in AXES))
    rows = [(pattern, *(by_axis.get(a) for a in AXES)) for pattern, by_axis in tr.peaks().items()]
    title = f"peak transmissibility frame -> seat acceleration ({args.model} model)"
    text = format_table(columns, rows, title=title)
    if chassis is not None:
        at = f"{chassis.truck} truck at {3.6 * chassis.speed_m_s:g} km/h"
        lines = [f"peak road -> cab-mount frame height, {at}:"]
        for pattern, by_mount in chassis.peaks().items():
            cells = ", ".join(
                f"{m} {v['peak']:.2f} @ {v['frequency_hz']:.2f} Hz" for m, v in by_mount.items()
            )
            lines.append(f"  {pattern}: {cells}")
        text += "\n\n" + "\n".join(lines)
    return doc, text
