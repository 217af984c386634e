"""``cabctl locus``: the poles against the damper setting k_z."""

from __future__ import annotations

from cabctl.cli.commands._common import load_params, sized, work_hook
from cabctl.cli.document import dumps
from cabctl.cli.output import Output
from cabctl.core.text import Column, format_table
from cabctl.linear.locus import damping_locus

__all__ = ["cmd_locus"]


@sized
def cmd_locus(args, out: Output) -> tuple[dict, str]:
    """``cabctl locus``: each branch from k_min to k_max; writes ``locus.png`` and
    ``locus.json``."""
    params = load_params(args)
    loc = damping_locus(params, steps=args.steps, model=args.model, on_plan=work_hook(args))
    doc = {"cab": params.name, **loc.to_dict()}
    out.figure("locus.png", loc.plot())
    out.text("locus.json", dumps(doc))
    rows = [
        (
            b["motion"],
            (b["natural_frequency_hz_at_k_min"], b["natural_frequency_hz_at_k_max"]),
            (b["damping_ratio_at_k_min"], b["damping_ratio_at_k_max"]),
            b["real_poles_hz_at_k_max"],
        )
        for b in doc["branches"]
    ]

    def real_poles(v) -> str:
        return "overdamped: " + ", ".join(f"{f:.3f}" for f in v) + " Hz"

    def ends(v: tuple[float, float]) -> str:
        return f"{v[0]:>8.3f} -> {v[1]:<6.3f}"

    columns = (
        Column(("motion", ""), 13),
        Column(("f_n [Hz]", "k_min -> k_max"), 18, ">", ends),
        Column(("zeta [-]", "k_min -> k_max"), 18, ">", ends),
        Column(("at k_max", "real poles"), 0, "<", real_poles, missing="", gap="  "),
    )
    title = f"damping locus, k_z from k_min to k_max ({args.model} model)"
    return doc, format_table(columns, rows, title=title)
