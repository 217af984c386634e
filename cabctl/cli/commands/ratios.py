"""``cabctl ratios``: the adverse frequency ratios (Table 1) and their map."""

from __future__ import annotations

from cabctl.cli.commands._common import load_params
from cabctl.cli.document import dumps
from cabctl.cli.errors import UsageError
from cabctl.cli.output import Output
from cabctl.core.validation import check_number
from cabctl.excitation.chassis import truck_of
from cabctl.linear.adverse_map import adverse_map
from cabctl.linear.modes import modal_frequencies
from cabctl.linear.ratios import (
    DEFAULT_SOURCES,
    ExcitationSource,
    adverse_ratios,
    chassis_sources,
    parse_source,
)

__all__ = ["cmd_ratios"]


def _parse_sources(args, params):
    truck = truck_of("--truck", args.truck) if getattr(args, "truck", None) is not None else None
    sources = [parse_source(text) for text in args.source or []]
    speed = None
    if args.speed is not None:
        speed = check_number("--speed", args.speed, "km/h", positive=True)
    if args.wavelength is not None or (speed is not None and truck is None):
        if args.speed is None or args.wavelength is None:
            raise UsageError(
                "--speed and --wavelength go together (without --truck, whose axle passing "
                "frequencies --speed gives alone)"
            )
        wavelength = check_number("--wavelength", args.wavelength, "m", positive=True)
        sources.append(ExcitationSource.from_speed(speed / 3.6, wavelength))
    if truck is not None:
        speed_m_s = None if speed is None else speed / 3.6
        sources = [*chassis_sources(truck, params, speed_m_s), *sources]
    return (tuple(sources) if sources else DEFAULT_SOURCES), truck


def cmd_ratios(args, out: Output) -> tuple[dict, str]:
    """``cabctl ratios``: the adverse ratios and their map; writes ``adverse_map.png`` and
    ``ratios.json``."""
    params = load_params(args)
    sources, truck = _parse_sources(args, params)
    if args.frequencies == "modal":
        lam = modal_frequencies(params)
    else:
        lam = params
    result = adverse_ratios(lam, sources=sources, tolerance_percent=args.tolerance)
    amap = adverse_map(
        lam, f_min_hz=args.fmin, f_max_hz=args.fmax, tolerance_percent=args.tolerance
    )
    doc = {
        "cab": params.name,
        "truck": None if truck is None else truck.name,
        "frequencies": args.frequencies,
        **result.to_dict(),
        "map": amap.to_dict(),
    }
    out.figure("adverse_map.png", amap.plot(sources=sources))
    out.text("ratios.json", dumps(doc))
    return doc, result.table()
