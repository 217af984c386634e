"""``cabctl classify``: the oscillation type of each degree of freedom, from measured
channels in a CSV file or from a simulation of an excitation spec."""

from __future__ import annotations

import dataclasses

from cabctl.cli.commands._common import load_params
from cabctl.cli.commands.simulate import parse_x0
from cabctl.cli.document import dumps
from cabctl.cli.errors import UsageError
from cabctl.cli.output import Output
from cabctl.core.oscillation import OscillationThresholds
from cabctl.excitation import parse_excitation
from cabctl.sim.classify import classify
from cabctl.sim.simulation import simulate
from controllers import check_law, law_spec, parse_law

__all__ = ["cmd_classify", "parse_thresholds"]


def parse_thresholds(items) -> OscillationThresholds:
    """``NAME=VALUE`` items of ``--threshold`` as :class:`OscillationThresholds`."""
    values: dict[str, float | int] = {}
    names = OscillationThresholds.names()
    for text in items or []:
        name, sep, value = text.partition("=")
        name = name.strip()
        if not sep:
            raise UsageError(f"--threshold {text!r}: expected NAME=VALUE, e.g. beating_ratio=0.2")
        if name not in names:
            raise UsageError(
                f"--threshold {text!r}: unknown name {name!r} (known: {', '.join(names)})"
            )
        if name in values:
            raise UsageError(f"--threshold {text!r}: {name} given twice")
        try:
            values[name] = int(value) if name == "trend_degree" else float(value)
        except ValueError:
            raise UsageError(f"--threshold {text!r}: {value!r} is not a number") from None
    return dataclasses.replace(OscillationThresholds(), **values)


def _channels(text: str | None) -> list[str] | None:
    if text is None:
        return None
    names = [n.strip() for n in text.split(",") if n.strip()]
    if not names:
        raise UsageError(f"--channels {text!r}: give channel names separated by commas")
    return names


def cmd_classify(args, out: Output) -> tuple[dict, str]:
    """``cabctl classify``: one verdict per channel; writes ``classification.png`` and
    ``classification.json``."""
    if (args.file is None) == (args.excitation is None):
        raise UsageError(
            "give a channel file (FILE.csv) or --excitation SPEC to simulate, not both"
            if args.file
            else "give a channel file (FILE.csv) or --excitation SPEC to simulate"
        )
    if args.file is not None and (args.law or args.x0 or args.t_end is not None):
        raise UsageError("--law, --x0 and --t-end belong to a simulation (--excitation)")
    params = load_params(args)
    thresholds = parse_thresholds(args.threshold)
    channels = _channels(args.channels)
    window = {"start_s": args.start, "end_s": args.end}
    if args.file is not None:
        result = classify(
            args.file, channels=channels, params=params, thresholds=thresholds, **window
        )
        source = {"file": args.file}
    else:
        excitation = parse_excitation(args.excitation)
        law = None
        if args.law is not None:
            law = parse_law(args.law)
            check_law(law, params)
        t_end = args.t_end if args.t_end is not None else (excitation.duration_hint or 20.0)
        run = simulate(
            params, excitation, law, t_end=t_end, x0=parse_x0(args.x0), progress=args.progress
        )
        result = classify(run, channels=channels, thresholds=thresholds, **window)
        source = {
            "excitation": excitation.to_spec(),
            "law": law_spec(law) if law is not None else "passive (the cab's own dampers)",
            "t_end_s": t_end,
        }
    doc = {"cab": params.name, **source, **result.to_dict()}
    out.figure("classification.png", result.plot())
    out.text("classification.json", dumps(doc))
    where = args.file or f"{args.excitation} on the {params.name} cab"
    lines = [f"oscillation types, {where}:"]
    lines += ["  " + v.summary_line() for v in result.values()]
    return doc, "\n".join(lines)
