"""``cabctl modes``: the natural frequencies of Eq. 11 and the coupled modes."""

from __future__ import annotations

import numpy as np

from cabctl.cli.commands._common import load_params
from cabctl.cli.document import dumps
from cabctl.cli.output import Output
from cabctl.excitation.chassis import truck_of
from cabctl.linear.chassis import chassis_modes
from cabctl.linear.models import natural_frequencies
from cabctl.linear.modes import coupled_modes

__all__ = ["cmd_modes"]


def cmd_modes(args, out: Output) -> tuple[dict, str]:
    """``cabctl modes``: the natural frequencies and the modes; writes ``modes.json``."""
    params = load_params(args)
    lam = natural_frequencies(params)
    ms = coupled_modes(params, args.model)
    doc = {
        "cab": params.name,
        "model": args.model,
        "natural_frequencies": lam,
        "modes": ms.to_dict(),
    }
    lines = ["natural frequencies, Eq. 11:"]
    lines += [f"  {k} = {v:8.3f} rad/s = {v / (2 * np.pi):6.3f} Hz" for k, v in lam.items()]
    lines += ["", ms.table()]
    truck = truck_of("--truck", args.truck) if args.truck is not None else None
    if truck is not None:
        chassis = chassis_modes(truck, params)
        doc["truck"] = truck.name
        doc["chassis_modes"] = chassis.to_dict()
        lines += ["", chassis.table()]
    out.text("modes.json", dumps(doc))
    return doc, "\n".join(lines)
