"""``cabctl tune``: a damper law tuned for the least seat a_w on a road, within limits."""

from __future__ import annotations

from cabctl.cli.commands._common import load_params, sensors_of, sized, work_hook
from cabctl.cli.document import dumps
from cabctl.cli.errors import UsageError
from cabctl.cli.output import Output
from cabctl.core.validation import check_number
from cabctl.design.tune import PRESETS, tune, tune_preset
from controllers import check_law, parse_law
from controllers.spec import describe

__all__ = ["cmd_tune"]


def _parse_bounds(items) -> dict:
    """``--bounds NAME=LOW:HIGH`` (or ``LOW:HIGH`` for the one tuned parameter, as
    ``"*"``) as ``{name: (low, high)}``; the library checks the names and the values."""
    bounds = {}
    for text in items or []:
        name, sep, span = text.rpartition("=")
        name = name.strip() if sep else "*"
        parts = span.split(":")
        try:
            low, high = (float(v) for v in parts)
        except ValueError:
            raise UsageError(
                f"--bounds {text!r}: expected NAME=LOW:HIGH, e.g. k_z=1000:6000 [N s/m]"
            ) from None
        if name in bounds:
            raise UsageError(f"--bounds {text!r}: {name} given twice")
        bounds[name] = (low, high)
    return bounds


def _parse_seeds(text: str | None) -> list[int] | None:
    """``--seeds 1,2,3`` as a list of whole numbers."""
    if text is None:
        return None
    try:
        return [int(v) for v in text.split(",")]
    except ValueError:
        raise UsageError(f"--seeds {text!r}: expected whole numbers separated by commas") from None


def _common_options(args) -> dict:
    """The options of ``cabctl tune`` that every law takes, checked."""
    if args.stroke_limit is not None:
        check_number("--stroke-limit", args.stroke_limit, "m", positive=True)
    if args.roll_limit is not None:
        check_number("--roll-limit", args.roll_limit, "rad", positive=True)
    sensors, estimator = sensors_of(args)
    return dict(
        sensors=sensors,
        estimator=estimator,
        road=args.road,
        seeds=_parse_seeds(args.seeds),
        t_end=args.t_end,
        stroke_limit_m=args.stroke_limit,
        instability=None if args.no_stability else args.instability,
        roll_limit_rad=args.roll_limit,
        method=args.method,
        points=args.points,
        rounds=args.rounds,
        lanes=args.lanes,
        progress=args.progress,
        on_plan=work_hook(args),
    )


def _finish(params, result, out: Output) -> tuple[dict, str]:
    result = result.require_feasible()  # no feasible point: one error line, nothing written
    doc = {"cab": params.name, **result.to_dict()}
    out.figure("tune.png", result.plot())
    out.text("tune.json", dumps(doc))
    return doc, result.table()


def _tune_law(args, params, bounds: dict, out: Output) -> tuple[dict, str]:
    """``cabctl tune SPEC --bounds NAME=LOW:HIGH ...``: any law, the named fields tuned."""
    law = parse_law(args.law)
    if not bounds or "*" in bounds:
        raise UsageError(
            f"tune {args.law!r}: a law other than {', '.join(PRESETS)} needs the fields to "
            "tune, each with its bounds: --bounds NAME=LOW:HIGH (cabctl laws lists the fields)"
        )
    if args.per_axle:
        raise UsageError("--per-axle is for the presets; name the axles: --bounds k_sky_front=..")
    check_law(law, params)
    units = {f.name: f.unit for f in describe(type(law)).fields if f.numeric and f.unit}
    result = tune(params, law, bounds, units=units, **_common_options(args))
    return _finish(params, result, out)


@sized
def cmd_tune(args, out: Output) -> tuple[dict, str]:
    """``cabctl tune``: the optimum against the default; writes ``tune.png`` and
    ``tune.json``."""
    params = load_params(args)
    bounds = _parse_bounds(args.bounds)
    if args.law not in PRESETS:  # any law, by its spec: the bounds say what is tuned
        return _tune_law(args, params, bounds, out)
    law = args.law
    if "*" in bounds:
        if len(bounds) > 1 or args.per_axle or law == "triggered":
            raise UsageError(
                "--bounds LOW:HIGH without a name is for one tuned parameter only; give "
                "NAME=LOW:HIGH (k_z_front, alarm_level, ...)"
            )
        bounds = {"k_z" if law == "passive" else "k_sky": bounds["*"]}
    result = tune_preset(
        params,
        law,
        per_axle=args.per_axle,
        bounds=bounds or None,
        **_common_options(args),
    )
    return _finish(params, result, out)
