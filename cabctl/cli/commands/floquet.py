"""``cabctl stability`` and ``cabctl frequency-response``: the cab under a frame sine, by
periodic orbits and their Floquet multipliers.
"""

from __future__ import annotations

import math

import numpy as np

from cabctl.cab.ranges import RANGES
from cabctl.cli.commands._common import load_params, sensors_of, sized, work_hook
from cabctl.cli.document import dumps
from cabctl.cli.errors import UsageError
from cabctl.cli.output import Output
from cabctl.cli.parser import option_range
from cabctl.core.validation import Range, check_number
from cabctl.floquet import frequency_response, frequency_responses, stability_chart
from controllers import check_law, parse_law
from controllers.estimators import on_sensors

__all__ = ["NO_VERDICT_LINES", "cmd_frequency_response", "cmd_stability"]


def _span(option: str, text: str, limits: Range) -> tuple[float, float]:
    """``LOW:HIGH`` as two increasing positive numbers within ``limits`` (those of the
    options of one such number: ``--fmin``, ``--amplitude``), or a UsageError naming the
    option."""
    unit = limits.unit
    parts = text.split(":")
    try:
        low, high = (float(v) for v in parts)
    except ValueError:
        raise UsageError(f"{option} = {text!r}: expected LOW:HIGH [{unit}], e.g. 0.3:3") from None
    if not (math.isfinite(low) and math.isfinite(high) and 0 < low < high):
        raise UsageError(f"{option} = {text!r} [{unit}]: expected 0 < LOW < HIGH")
    for value in (low, high):
        if not limits.accepts(value):
            raise UsageError(
                f"{option} = {text!r} [{unit}]: {value:g} {unit} is not {limits.describe()} "
                f"({limits.reason})"
            )
    return low, high


def _grid(text: str) -> tuple[int, int]:
    """``NFxNA``: frequencies by amplitudes, each 2 .. 200."""
    try:
        nf, na = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise UsageError(f"--grid = {text!r}: expected NFxNA, e.g. 40x30") from None
    if not (2 <= nf <= 200 and 2 <= na <= 200):
        raise UsageError(f"--grid = {text!r}: each count must be 2 .. 200")
    return nf, na


def _damping_choice(text: str | None):
    """``--damping`` of the stability commands: None, soft, hard or a number [N s/m]."""
    if text is None or text in ("soft", "hard"):
        return text
    try:
        value = float(text)
    except ValueError:
        raise UsageError(
            f"--damping = {text!r}: expected soft, hard or a damping [N s/m]"
        ) from None
    return check_number("--damping", value, "N s/m", nonnegative=True, limits=RANGES["damping"])


def _law_on_sensors(law, args, params):
    """``law`` on ``--sensors`` (with ``--estimator``), checked before anything is
    compiled; fixed dampers (no ``--law``) read nothing, so ``--sensors`` needs a law."""
    sensors, estimator = sensors_of(args)
    law = on_sensors(law, sensors, estimator)
    check_law(law, params)  # the defect, named
    return law


def _no_sensors_without_a_law(args) -> None:
    if getattr(args, "sensors", None) is not None:
        raise UsageError("--sensors: only with --law (fixed dampers read nothing)")


@sized
def cmd_stability(args, out: Output) -> tuple[dict, str]:
    """``cabctl stability``: the threshold amplitude per frequency; writes
    ``stability_chart.png`` and ``stability.json``."""
    params = load_params(args)
    f0, f1 = _span("--f-span", args.f_span, option_range("fmin"))
    a0, a1 = _span("--a-span", args.a_span, option_range("amplitude"))
    nf, na = _grid(args.grid)
    law = None
    if getattr(args, "law", None) is not None:
        if args.damping is not None:
            raise UsageError("--law and --damping: the law sets the damping; give one or the other")
        law = _law_on_sensors(parse_law(args.law), args, params)
    else:
        _no_sensors_without_a_law(args)
        if getattr(args, "method", "auto") != "auto":
            raise UsageError(
                f"--method {args.method}: only with --law (fixed dampers: multipliers)"
            )
    chart = stability_chart(
        params,
        args.pattern,
        np.linspace(f0, f1, nf),
        np.linspace(a0, a1, na),
        _damping_choice(args.damping),
        axis=args.axis,
        progress=args.progress,
        on_plan=work_hook(args),
        **({} if law is None else {"law": law, "method": args.method}),
    )
    doc = chart.to_dict()
    out.figure("stability_chart.png", chart.plot())
    out.text("stability.json", dumps(doc))
    missing = doc["no_orbit_points"]
    kinds = ", ".join(f"{n} {kind}" for kind, n in doc["no_verdict_points"].items())
    lines = [
        f"Floquet stability, frame {chart.pattern} ({chart.axis}), {nf} x {na} points"
        + (f", closed loop under {chart.law} ({chart.method})" if chart.law else "")
        + ": "
        f"{doc['unstable_points']} unstable, {missing} without a verdict"
        + (f" ({kinds})" if kinds else "")
        + f", {doc['continued_points']} continued from a neighbour (no orbit from rest)",
        f"{'f [Hz]':>8}  {'threshold [mm]':>14}  {'worst rate [1/s]':>16}  "
        f"{'motion':<14}  unstable amplitudes [mm]",
    ]
    for j, (f, bands) in enumerate(zip(chart.frequencies_hz, chart.unstable_ranges(), strict=True)):
        unstable = np.nonzero(chart.unstable[:, j])[0]
        if unstable.size == 0:
            continue
        worst = unstable[int(np.nanargmax(chart.growth_rate_per_s[unstable, j]))]
        spans = ", ".join(
            f"{1e3 * low:.1f}" if low == high else f"{1e3 * low:.1f}-{1e3 * high:.1f}"
            for low, high in bands
        )
        lines.append(
            f"{f:>8.3f}  {1e3 * bands[0][0]:>14.1f}  "
            f"{chart.growth_rate_per_s[worst, j]:>16.3f}  {chart.motion[worst, j]:<14}  {spans}"
        )
    if missing:
        lines.append("no verdict (every point's reason is in stability.json):")
        lines += [f"  {line}" for line in chart.no_verdict_lines(most=NO_VERDICT_LINES)]
    return doc, "\n".join(lines)


#: Points without a verdict whose reason the text of ``cabctl stability`` lists [-].
NO_VERDICT_LINES = 20


def _hz_list(omega) -> str:
    """Angular frequencies [rad/s] as a list in Hz, or "none"."""
    return ", ".join(f"{w / (2 * math.pi):.3f}" for w in omega) or "none"


@sized
def cmd_frequency_response(args, out: Output) -> tuple[dict, str]:
    """``cabctl frequency-response``: each branch, its folds and branch points; writes
    ``frequency_response.png`` and ``frequency_response.json`` (with several amplitudes,
    every amplitude's responses in one figure and one document)."""
    params = load_params(args)
    f0, f1 = _span("--f-span", args.f_span, option_range("fmin"))
    amplitudes = args.amplitude
    law = getattr(args, "law", None)
    closed = {}
    if law is not None:
        if args.damping is not None:
            raise UsageError("--law and --damping: the law sets the damping; give one or the other")
        if args.main_only:
            raise UsageError("--law and --main-only: a closed-loop response has no branch points")
        if len(amplitudes) > 1:
            raise UsageError(
                f"--amplitude {','.join(f'{a:g}' for a in amplitudes)} with --law: a "
                "closed-loop response takes one amplitude at a time"
            )
        law = _law_on_sensors(parse_law(law), args, params)
        closed = {"law": law, "method": args.method, "points": args.points}
    else:
        _no_sensors_without_a_law(args)
        given = (("--method", args.method, "auto"), ("--points", args.points, None))
        for option, value, default in given:
            if value != default:
                raise UsageError(f"{option} {value}: only with --law (fixed dampers: continuation)")
    options = {
        "axis": args.axis,
        "switch": not args.main_only,
        "progress": args.progress,
        "on_plan": work_hook(args),
    }
    if len(amplitudes) > 1:
        family = frequency_responses(
            params, args.pattern, amplitudes, (f0, f1), _damping_choice(args.damping), **options
        )
        doc = family.to_dict()
        out.figure("frequency_response.png", family.plot())
        out.text("frequency_response.json", dumps(doc))
        lines = [
            f"frequency responses, frame {family[0].pattern} "
            f"{', '.join(f'{1e3 * a:g}' for a in family.amplitudes_m)} mm ({family[0].axis}), "
            "on two processes"
        ]
        for fr in family:
            lines += [f"{1e3 * fr.amplitude_m:g} mm: {len(fr.branches)} branch(es)"]
            lines += ["  " + line for line in _branch_lines(fr)]
        return doc, "\n".join(lines)
    fr = frequency_response(
        params,
        args.pattern,
        amplitudes[0],
        (f0, f1),
        _damping_choice(args.damping),
        **options,
        **closed,
    )
    doc = fr.to_dict()
    out.figure("frequency_response.png", fr.plot())
    out.text("frequency_response.json", dumps(doc))
    if fr.law:
        return doc, "\n".join(_closed_loop_lines(fr))
    lines = [
        f"frequency response, frame {fr.pattern} {1e3 * fr.amplitude_m:g} mm ({fr.axis}), "
        f"{len(fr.branches)} branch(es)",
        *_branch_lines(fr),
    ]
    return doc, "\n".join(lines)


def _branch_lines(fr) -> list[str]:
    """The text of an open-loop frequency response: each branch, its folds, branch points,
    largest seat acceleration and stroke, where it is unstable and where it failed."""
    lines = []
    for k, b in enumerate(fr.branches):
        f = b.omega / (2 * math.pi)
        failures = [f"  failed at {x.omega / (2 * math.pi):.3f} Hz: {x.reason}" for x in b.failures]
        if not f.size:
            lines += [f"branch {k + 1}{' (main)' if k == 0 else ''}: no points, ends: {b.end}"]
            lines += failures
            continue
        seat = fr.largest_seat_acceleration_m_s2(k)
        i = int(np.argmax(seat))
        unstable = f[~b.stable]
        lines += [
            f"branch {k + 1}{' (main)' if k == 0 else ''}: {len(f)} points, "
            f"{f.min():.3f} .. {f.max():.3f} Hz, starts: {b.start}, ends: {b.end}",
            f"  folds (jumps) [Hz]             : {_hz_list(b.folds)}",
            f"  branch points [Hz]             : {_hz_list(b.branch_points)}",
            f"  largest seat acceleration      : {seat[i]:.3f} m/s^2 at {f[i]:.3f} Hz",
            f"  largest stroke amplitude       : {1e3 * fr.largest_stroke_m(k).max():.1f} mm",
            "  unstable response [Hz]         : "
            + (f"{unstable.min():.3f} .. {unstable.max():.3f}" if unstable.size else "none"),
            *failures,
        ]
    return lines


def _closed_loop_lines(fr) -> list[str]:
    """The text of a closed-loop frequency response: each sweep's points and its jumps."""
    lines = [
        f"closed-loop frequency response, frame {fr.pattern} {1e3 * fr.amplitude_m:g} mm "
        f"({fr.axis}) under {fr.law}, verdicts by {fr.method}: a stepped sine up and down",
        f"{'sweep':<5}  {'f [Hz]':>7}  {'found':<9}  {'method':<8}  {'rate [1/s]':>10}  "
        f"{'seat a_z [m/s^2]':>16}  {'stroke [mm]':>11}",
    ]
    for k, b in enumerate(fr.branches):
        points = fr.closed_loop[k]
        seat, stroke = fr.response("seat_acceleration_z", k), 1e3 * fr.largest_stroke_m(k)
        for i, w in enumerate(b.omega):
            rate = points.growth_rate_per_s[i]
            verdict = "no verdict" if not np.isfinite(rate) else f"{rate:+.3f}"
            lines.append(
                f"{points.direction:<5}  {w / (2 * math.pi):>7.4f}  {points.found[i]:<9}  "
                f"{points.method[i] or '-':<8}  {verdict:>10}  {seat[i]:>16.3f}  {stroke[i]:>11.1f}"
            )
        lines += [f"  {points.direction}: {x.reason}" for x in b.failures]
    both = fr.hysteresis_hz("seat_acceleration_z")
    lines.append(
        "up and down differ (coexisting responses: a jump between them) [Hz]: "
        + (", ".join(f"{f:.4f}" for f in both) or "nowhere")
    )
    return lines
