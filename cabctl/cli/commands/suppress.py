"""``cabctl suppress``: damper laws compared on a scenario and a road, or on given cases."""

from __future__ import annotations

from cabctl.cli.commands._common import load_params, named_specs, sensors_of, slug
from cabctl.cli.commands.simulate import parse_x0
from cabctl.cli.document import dumps
from cabctl.cli.errors import UsageError
from cabctl.cli.output import Output
from cabctl.design.scenarios import as_scenario
from cabctl.design.suppress import compare_laws, default_laws
from controllers import check_law, parse_law

__all__ = ["cmd_suppress"]


def _laws(args, params) -> dict | None:
    """The laws of ``--law`` (``defaults``: the six default laws), parsed and checked
    before any run; None without ``--law``."""
    if not args.law:
        return None
    laws, defaults, added = {}, default_laws(), False
    for name, spec in named_specs(args.law, "--law").items():
        if spec == "defaults":
            added = True
            for default, law in defaults.items():
                _refuse_a_clash(default, laws.get(default, law), law)
            laws.update(defaults)
            continue
        law = parse_law(spec)
        check_law(law, params)
        if added and name in defaults:
            _refuse_a_clash(name, law, defaults[name])
        laws[name] = law
    return laws


def _refuse_a_clash(name: str, law, default) -> None:
    """A law of the user's under the name of a default law (``name``) that is another law:
    ``defaults`` would replace it, or it the default."""
    if law != default:
        raise UsageError(
            f"--law {name}: {name!r} names one of the default laws that 'defaults' adds, "
            "and yours is another law; give it another name"
        )


def cmd_suppress(args, out: Output) -> tuple[dict, str]:
    """``cabctl suppress``: the comparison of the laws on ``--scenario`` and ``--road``, or
    on each ``--excitation``; writes their figures and ``suppress.json``."""
    params = load_params(args)
    laws = _laws(args, params)
    sensors, estimator = sensors_of(args)
    on = {"progress": args.progress, "sensors": sensors, "estimator": estimator}
    if args.excitation:
        if args.scenario is not None or args.road not in (None, "none"):
            raise UsageError(
                "--excitation and --scenario or --road: the --excitation cases replace the "
                "scenario and the road; give one or the other"
            )
        x0 = parse_x0(args.x0)
        cases = {
            name: as_scenario(spec, params, name=name, role="--excitation", x0=x0)
            for name, spec in named_specs(args.excitation, "--excitation").items()
        }
        doc: dict = {"cab": params.name, "sensors": args.sensors or "ideal", "cases": {}}
        texts = []
        for name, case in cases.items():  # every case built and checked before any run
            comparison = compare_laws(params, case, laws, t_end=args.t_end, **on)
            doc["cases"][name] = comparison.to_dict()
            out.figure(f"suppress_{slug(name)}_histories.png", comparison.plot_histories())
            out.figure(f"suppress_{slug(name)}_metrics.png", comparison.plot_metrics())
            texts.append(comparison.table())
        out.text("suppress.json", dumps(doc))
        return doc, "\n\n".join(texts)
    if args.x0:
        raise UsageError("--x0 is for --excitation cases: a named scenario has its own")
    scenario = "parametric_roll" if args.scenario is None else args.scenario
    road = "random_road" if args.road is None else args.road
    as_scenario(scenario, params, role="--scenario")  # both checked before any run
    if road != "none":
        as_scenario(road, params, role="--road")
    comparison = compare_laws(params, scenario, laws, t_end=args.t_end, **on)
    doc = {"cab": params.name, "sensors": args.sensors or "ideal", **comparison.to_dict()}
    out.figure("suppress_histories.png", comparison.plot_histories())
    out.figure("suppress_metrics.png", comparison.plot_metrics())
    text = comparison.table()
    if road != "none":  # comfort where the cab is stable, next to suppression
        comfort = compare_laws(params, road, laws, t_end=args.t_end, **on)
        doc["road"] = comfort.to_dict()
        out.figure("suppress_road_histories.png", comfort.plot_histories())
        out.figure("suppress_road_metrics.png", comfort.plot_metrics())
        text = f"{text}\n\n{comfort.table()}"
    out.text("suppress.json", dumps(doc))
    return doc, text
