"""``cabctl suppress``: the damper laws compared on a scenario, and on a road."""

from __future__ import annotations

from cabctl.cli.commands._common import load_params
from cabctl.cli.document import dumps
from cabctl.cli.output import Output
from cabctl.design.scenarios import scenario
from cabctl.design.suppress import compare_laws

__all__ = ["cmd_suppress"]


def cmd_suppress(args, out: Output) -> tuple[dict, str]:
    """``cabctl suppress``: the comparison of the laws (and on ``--road``); writes their
    figures and ``suppress.json``."""
    params = load_params(args)
    scenario(args.scenario, params)  # both names checked before any run
    if args.road != "none":
        scenario(args.road, params)
    comparison = compare_laws(params, args.scenario)
    doc = {"cab": params.name, **comparison.to_dict()}
    out.figure("suppress_histories.png", comparison.plot_histories())
    out.figure("suppress_metrics.png", comparison.plot_metrics())
    text = comparison.table()
    if args.road != "none":  # comfort where the cab is stable, next to suppression
        road = compare_laws(params, args.road)
        doc["road"] = road.to_dict()
        out.figure("suppress_road_histories.png", road.plot_histories())
        out.figure("suppress_road_metrics.png", road.plot_metrics())
        text = f"{text}\n\n{road.table()}"
    out.text("suppress.json", dumps(doc))
    return doc, text
