"""``cabctl simulate``: one run of the nonlinear cab, its summary, figure and histories."""

from __future__ import annotations

from cabctl.cli.commands._common import load_params, sensors_of
from cabctl.cli.document import dumps
from cabctl.cli.errors import UsageError
from cabctl.cli.output import Output
from cabctl.core.resources import DURATION, MAX_MEMORY_LIMIT_MB, check_memory
from cabctl.core.units import display
from cabctl.core.validation import check_number
from cabctl.excitation import parse_excitation
from cabctl.sim.engine import get_engine
from cabctl.sim.simulation import simulate
from controllers import Passive, check_law, law_spec, parse_law
from controllers.estimators import on_sensors

__all__ = ["cmd_simulate", "parse_x0"]


def parse_x0(items) -> dict[str, float]:
    """``NAME=VALUE`` items of ``--x0`` as ``{state: offset}`` (the library checks the
    names and the values); a state given twice is refused."""
    x0 = {}
    for text in items or []:
        name, sep, value = text.partition("=")
        if not sep:
            raise UsageError(f"--x0 {text!r}: expected NAME=VALUE, e.g. theta=0.01")
        if name.strip() in x0:
            raise UsageError(f"--x0 {text!r}: {name.strip()} given twice")
        try:
            x0[name.strip()] = float(value)
        except ValueError:
            raise UsageError(f"--x0 {text!r}: {value!r} is not a number") from None
    return x0


#: What the figure and the files of ``cabctl simulate`` take, as a multiple of the record:
#: matplotlib keeps float copies and paths of the 14 plotted lines (about 1.3 records).
_SIMULATE_OUTPUT_FACTOR = 2.5


def _check_simulation_memory(params, law, horizon: str, t_end: float, every: int, limit_mb) -> None:
    """Refuse a simulation whose record, figure and files would exceed the memory limit,
    before anything is computed (the engine's estimate needs no compilation)."""
    if every < 1:
        raise UsageError(f"--record-every {every}: must be a whole number >= 1")
    if limit_mb is not None:
        check_number("--memory-limit", limit_mb, "MB", positive=True, maximum=MAX_MEMORY_LIMIT_MB)
    engine = get_engine(params, law)
    n_control = engine.control_steps(t_end)
    check_memory(
        f"{horizon} with --record-every {every}",
        _SIMULATE_OUTPUT_FACTOR * engine.record_bytes(n_control, every),
        limit_mb,
        "record every N-th step (--record-every N), shorten the run or raise --memory-limit",
    )


def _displayed(summary: dict) -> list[tuple[str, float]]:
    """The summary's entries as ``(name [unit], value)`` in engineering units (deg, mm),
    as the other commands show them; the JSON keeps SI."""
    rows = []
    for key, value in summary.items():
        if key == "t_end_s":
            continue
        label, unit, factor = display(key)
        rows.append((f"{label} [{unit}]" if unit else key, value * factor))
    return rows


def cmd_simulate(args, out: Output) -> tuple[dict, str]:
    """``cabctl simulate``: the run's summary; writes ``simulation.png``, the histories
    (``simulation.npz`` or ``.csv``) and ``simulation.json``."""
    params = load_params(args)
    excitation = None if args.excitation == "none" else parse_excitation(args.excitation)
    t_end = args.t_end
    if t_end is None:
        hint = getattr(excitation, "duration_hint", None)
        t_end = hint if hint else 10.0
    law = None
    if args.damping is not None:
        law = Passive(k_z=check_number("--damping", args.damping, "N s/m", nonnegative=True))
    if args.law is not None:
        law = parse_law(args.law)
        check_law(law, params)  # before anything is compiled: the defect, named
    every = args.record_every
    horizon = f"--t-end {t_end:g} s" if args.t_end is not None else f"t_end {t_end:g} s"
    if args.t_end is None and t_end != 10.0:
        horizon = f"the excitation's length {t_end:g} s (give --t-end to shorten it)"
        if not DURATION.accepts(t_end):
            raise UsageError(f"{horizon}: must be {DURATION.describe()} ({DURATION.reason})")
    sensors, estimator = sensors_of(args)
    run = on_sensors(law or Passive(), sensors, estimator)  # the law the engine runs
    _check_simulation_memory(params, run, horizon, t_end, every, args.memory_limit)
    result = simulate(
        params,
        excitation,
        law,
        t_end=t_end,
        x0=parse_x0(args.x0),
        record_every=every,
        memory_limit_mb=args.memory_limit,
        progress=args.progress,
        sensors=sensors,
        estimator=estimator,
    )
    summary = result.summary()
    doc = {
        "cab": params.name,
        "excitation": args.excitation,
        "controller": result.info["controller"],
        "law": law_spec(law if law is not None else Passive()),
        "sensors": args.sensors or "ideal",
        "summary": summary,
    }
    out.figure("simulation.png", result.plot())
    histories = f"simulation.{args.format}"
    path = out.path(histories)
    result.save(path)
    out.files[histories] = path
    out.text("simulation.json", dumps(doc))
    lines = [f"simulated {summary['t_end_s']:.3f} s of the {params.name} cab, {args.excitation}"]
    lines.append(f"  law: {doc['law']}, sensors: {doc['sensors']}")
    lines += [f"  {label:<30} {value:.6g}" for label, value in _displayed(summary)]
    return doc, "\n".join(lines)
