"""The ``cabctl`` command line: a thin layer over the library.

Every command takes ``--params FILE.toml`` (default: the built-in cab), ``--json`` (stdout
is one JSON document) and ``--out DIR`` (figures and a JSON summary). Bad input exits with
status 2 and one ``error: ...`` line on stderr; output files are written to a temporary
folder first and moved into ``--out`` only when the whole command has succeeded.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np

from cabctl.errors import ParameterError, SimulationError, check_number
from cabctl.params import CabParams


class UsageError(Exception):
    """Bad command-line input (exit status 2)."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, no usage dump
        raise UsageError(message)


# ------------------------------------------------------------------------------ helpers
def _load_params(args) -> CabParams:
    return CabParams.from_toml(args.params) if args.params else CabParams.default()


def _json_default(obj):
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, complex):
        return [obj.real, obj.imag]
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def _dumps(doc) -> str:
    return json.dumps(doc, indent=2, default=_json_default, allow_nan=False)


class _Output:
    """Collects the files of one command in a temporary folder, then moves them."""

    def __init__(self, out: str | None):
        self.target = Path(out) if out else None
        self.files: dict[str, Path] = {}
        self._tmp = tempfile.TemporaryDirectory(prefix="cabctl-")
        if self.target is not None and self.target.exists() and not self.target.is_dir():
            raise UsageError(f"--out {str(self.target)!r} exists and is not a directory")

    def figure(self, name: str, fig) -> None:
        path = Path(self._tmp.name) / name
        fig.savefig(path, dpi=110)
        self.files[name] = path

    def path(self, name: str) -> Path:
        """Where to write file ``name`` before :meth:`commit` (register it in ``files``)."""
        return Path(self._tmp.name) / name

    def text(self, name: str, text: str) -> None:
        path = Path(self._tmp.name) / name
        path.write_text(text, encoding="utf-8")
        self.files[name] = path

    def commit(self) -> list[str]:
        if self.target is None or not self.files:
            return []
        self.target.mkdir(parents=True, exist_ok=True)
        written = []
        for name, path in self.files.items():
            dest = self.target / name
            shutil.move(str(path), dest)
            written.append(str(dest))
        return written

    def close(self) -> None:
        self._tmp.cleanup()


# ----------------------------------------------------------------------------- commands
def cmd_params(args, out: _Output) -> tuple[dict, str]:
    if args.template:
        text = CabParams.default().to_toml()
        doc = {"template": text}
        return doc, text.rstrip("\n")
    p = _load_params(args)
    doc = {
        "params": p.to_mapping(),
        "derived": {
            "static_loads_n": p.static_loads,
            "vertical_stiffness_n_m": p.vertical_stiffness,
        },
    }
    text = p.to_toml()
    loads = ", ".join(f"{f:.0f}" for f in p.static_loads)
    stiff = ", ".join(f"{c / 1e3:.2f}" for c in p.vertical_stiffness)
    text += (
        f"\n# derived: static loads [N] = {loads}\n# derived: tangent stiffness [kN/m] = {stiff}"
    )
    out.text("params.toml", p.to_toml())
    return doc, text


def cmd_modes(args, out: _Output) -> tuple[dict, str]:
    from cabctl.linear import natural_frequencies
    from cabctl.modes import coupled_modes

    p = _load_params(args)
    lam = natural_frequencies(p)
    ms = coupled_modes(p, args.model)
    doc = {"cab": p.name, "model": args.model, "natural_frequencies": lam, "modes": ms.to_dict()}
    lines = ["natural frequencies, Eq. 11:"]
    lines += [f"  {k} = {v:8.3f} rad/s = {v / (2 * np.pi):6.3f} Hz" for k, v in lam.items()]
    lines += ["", ms.table()]
    out.text("modes.json", _dumps(doc))
    return doc, "\n".join(lines)


def _parse_sources(args):
    from cabctl.ratios import DEFAULT_SOURCES, ExcitationSource, parse_source

    sources = [parse_source(text) for text in args.source or []]
    if args.speed is not None or args.wavelength is not None:
        if args.speed is None or args.wavelength is None:
            raise UsageError("--speed and --wavelength go together")
        speed = check_number("--speed", args.speed, "km/h", positive=True)
        wavelength = check_number("--wavelength", args.wavelength, "m", positive=True)
        sources.append(ExcitationSource.from_speed(speed / 3.6, wavelength))
    return tuple(sources) if sources else DEFAULT_SOURCES


def cmd_ratios(args, out: _Output) -> tuple[dict, str]:
    from cabctl.adverse_map import adverse_map
    from cabctl.ratios import adverse_ratios

    p = _load_params(args)
    sources = _parse_sources(args)
    if args.frequencies == "modal":
        from cabctl.modes import modal_frequencies

        lam = modal_frequencies(p)
    else:
        lam = p
    result = adverse_ratios(lam, sources=sources, tolerance_percent=args.tolerance)
    amap = adverse_map(
        lam, f_min_hz=args.fmin, f_max_hz=args.fmax, tolerance_percent=args.tolerance
    )
    doc = {
        "cab": p.name,
        "frequencies": args.frequencies,
        **result.to_dict(),
        "map": amap.to_dict(),
    }
    out.figure("adverse_map.png", amap.plot(sources=sources))
    out.text("ratios.json", _dumps(doc))
    return doc, result.table()


def cmd_bode(args, out: _Output) -> tuple[dict, str]:
    from cabctl.response import transmissibility
    from cabctl.signals import AXES
    from cabctl.text import Column, format_table

    p = _load_params(args)
    tr = transmissibility(p, f_min_hz=args.fmin, f_max_hz=args.fmax, model=args.model)
    doc = {"cab": p.name, **tr.to_dict()}
    out.figure("bode.png", tr.plot())
    out.text("bode.json", _dumps(doc))

    def peak(v: dict) -> str:
        return f"{v['peak']:>10.3f} @ {v['frequency_hz']:6.2f} Hz"

    columns = (Column("pattern", 14), *(Column(f"seat {a}", 22, ">", peak) for a in AXES))
    rows = [(pattern, *(by_axis[a] for a in AXES)) for pattern, by_axis in tr.peaks().items()]
    title = f"peak transmissibility frame -> seat acceleration ({args.model} model)"
    return doc, format_table(columns, rows, title=title)


def cmd_poles(args, out: _Output) -> tuple[dict, str]:
    from cabctl.modes import coupled_modes
    from cabctl.plotting import pole_map

    p = _load_params(args)
    sets = [coupled_modes(p, m) for m in ("general", "eq10")]
    doc = {"cab": p.name, "models": {ms.model: ms.to_dict() for ms in sets}}
    out.figure("poles.png", pole_map(*sets, title=f"Pole map, {p.name} cab"))
    out.text("poles.json", _dumps(doc))
    return doc, "\n\n".join(ms.table() for ms in sets)


def cmd_locus(args, out: _Output) -> tuple[dict, str]:
    from cabctl.locus import damping_locus
    from cabctl.text import Column, format_table

    p = _load_params(args)
    loc = damping_locus(p, steps=args.steps, model=args.model)
    doc = {"cab": p.name, **loc.to_dict()}
    out.figure("locus.png", loc.plot())
    out.text("locus.json", _dumps(doc))
    rows = [
        (
            b["motion"],
            (b["natural_frequency_hz_at_k_min"], b["natural_frequency_hz_at_k_max"]),
            (b["damping_ratio_at_k_min"], b["damping_ratio_at_k_max"]),
        )
        for b in doc["branches"]
    ]

    def ends(v: tuple[float, float]) -> str:
        return f"{v[0]:>8.3f} -> {v[1]:<6.3f}"

    columns = (
        Column(("motion", ""), 13),
        Column(("f_n [Hz]", "k_min -> k_max"), 18, ">", ends),
        Column(("zeta [-]", "k_min -> k_max"), 18, ">", ends),
    )
    title = f"damping locus, k_z from k_min to k_max ({args.model} model)"
    return doc, format_table(columns, rows, title=title)


def _parse_x0(items) -> dict[str, float]:
    x0 = {}
    for text in items or []:
        name, sep, value = text.partition("=")
        if not sep:
            raise UsageError(f"--x0 {text!r}: expected NAME=VALUE, e.g. theta=0.01")
        try:
            x0[name.strip()] = float(value)
        except ValueError:
            raise UsageError(f"--x0 {text!r}: {value!r} is not a number") from None
    return x0


def cmd_simulate(args, out: _Output) -> tuple[dict, str]:
    from cabctl.excitation import parse_excitation
    from cabctl.simulation import simulate
    from controllers import Passive

    p = _load_params(args)
    excitation = None if args.excitation == "none" else parse_excitation(args.excitation)
    t_end = args.t_end
    if t_end is None:
        hint = getattr(excitation, "duration_hint", None)
        t_end = hint if hint else 10.0
    controller = None
    if args.damping is not None:
        controller = Passive(k_z=check_number("--damping", args.damping, "N s/m", nonnegative=True))
    result = simulate(p, excitation, controller, t_end=t_end, x0=_parse_x0(args.x0))
    summary = result.summary()
    doc = {
        "cab": p.name,
        "excitation": args.excitation,
        "controller": result.info["controller"],
        "summary": summary,
    }
    out.figure("simulation.png", result.plot())
    histories = f"simulation.{args.format}"
    path = out.path(histories)
    result.save(path)
    out.files[histories] = path
    out.text("simulation.json", _dumps(doc))
    lines = [f"simulated {summary['t_end_s']:.3f} s of the {p.name} cab, {args.excitation}"]
    lines += [f"  {k:<22} {v:.6g}" for k, v in summary.items() if k != "t_end_s"]
    return doc, "\n".join(lines)


def cmd_suppress(args, out: _Output) -> tuple[dict, str]:
    from cabctl.suppress import compare_laws

    p = _load_params(args)
    comparison = compare_laws(p, args.scenario)
    doc = {"cab": p.name, **comparison.to_dict()}
    out.figure("suppress_histories.png", comparison.plot_histories())
    out.figure("suppress_metrics.png", comparison.plot_metrics())
    out.text("suppress.json", _dumps(doc))
    return doc, comparison.table()


def cmd_cache(args, out: _Output) -> tuple[dict, str]:
    from cabctl.compile import cache_info, clear_cache

    cleared = clear_cache() if args.clear else None
    info = cache_info()
    doc = {**info, "cleared": cleared}
    out.text("cache.json", _dumps(doc))
    source = "CABCTL_CACHE" if info["configured_by"] == "CABCTL_CACHE" else "default"
    lines = [f"cache folder   {info['folder']} ({source})"]
    if not info["usable"]:
        lines.append(f"  not usable: {info['problem']}; runs use a temporary folder each")
    lines += [
        f"entries        {info['entries']} compiled libraries, {info['size_mb']:.2f} MB",
        f"cap            {info['cap_mb']:g} MB (CABCTL_CACHE_MAX_MB), least recently "
        "loaded pruned first",
        f"temporaries    {info['temporaries']} (unfinished builds)",
    ]
    if cleared is not None:
        line = (
            f"cleared        {cleared['entries']} libraries ({cleared['size_mb']:.2f} MB), "
            f"{cleared['temporaries']} temporaries"
        )
        if cleared["busy"]:
            line += f"; {cleared['busy']} left, being built by another process"
        lines.append(line)
    return doc, "\n".join(lines)


# ------------------------------------------------------------------------------ parser
def build_parser() -> argparse.ArgumentParser:
    common = _Parser(add_help=False)
    common.add_argument(
        "--params", metavar="FILE.toml", help="cab parameters (default: built-in cab)"
    )
    common.add_argument("--json", action="store_true", help="print one JSON document")
    common.add_argument("--out", metavar="DIR", help="write figures and a JSON summary here")
    model = _Parser(add_help=False)
    model.add_argument(
        "--model",
        choices=("general", "eq10"),
        default="general",
        help="linear model: exact small-motion with preload, or the paper's Eq. 10",
    )

    parser = _Parser(prog="cabctl", description="Semi-active damping of suspended truck cabs.")
    parser.add_argument("--version", action="version", version="cabctl 0.1.0")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    p = sub.add_parser("params", parents=[common], help="print the effective parameters")
    p.add_argument("--template", action="store_true", help="print an annotated template")
    p.set_defaults(func=cmd_params)

    p = sub.add_parser("modes", parents=[common, model], help="natural frequencies and modes")
    p.set_defaults(func=cmd_modes)

    p = sub.add_parser("ratios", parents=[common], help="adverse frequency ratios (Table 1)")
    p.add_argument(
        "--source",
        action="append",
        metavar="NAME=HZ",
        help="an excitation source; repeat for more (default: typical truck set)",
    )
    p.add_argument("--speed", type=float, metavar="KM/H", help="vehicle speed [km/h]")
    p.add_argument("--wavelength", type=float, metavar="M", help="road wavelength [m]")
    p.add_argument(
        "--tolerance",
        type=float,
        default=10.0,
        metavar="PCT",
        help="detuning tolerance [%%] (default 10)",
    )
    p.add_argument(
        "--frequencies",
        choices=("eq11", "modal"),
        default="eq11",
        help="lambda1..6 from Eq. 11 (partial, the paper's) or from the coupled "
        "modes of the general model (lambda4 = roll mode, lambda5 = pitch, ...)",
    )
    p.add_argument("--fmin", type=float, default=0.2, help="map range start [Hz]")
    p.add_argument("--fmax", type=float, default=20.0, help="map range end [Hz]")
    p.set_defaults(func=cmd_ratios)

    p = sub.add_parser("bode", parents=[common, model], help="frame-to-seat transmissibility")
    p.add_argument("--fmin", type=float, default=0.1, help="start frequency [Hz]")
    p.add_argument("--fmax", type=float, default=30.0, help="end frequency [Hz]")
    p.set_defaults(func=cmd_bode)

    p = sub.add_parser("poles", parents=[common], help="pole map of both linear models")
    p.set_defaults(func=cmd_poles)

    p = sub.add_parser("simulate", parents=[common], help="simulate the nonlinear cab")
    p.add_argument(
        "--excitation",
        default="none",
        metavar="SPEC",
        help="frame motion, e.g. sine:amplitude=0.005,frequency=1,pattern=torsion; "
        "sweep:..., bump:..., road:class=C,speed_kmh=60 (default none)",
    )
    p.add_argument(
        "--t-end",
        type=float,
        metavar="S",
        help="simulated time [s] (default: the excitation's natural length or 10)",
    )
    p.add_argument(
        "--x0",
        action="append",
        metavar="NAME=VALUE",
        help="initial state offset, e.g. theta=0.01 [rad]; repeat for more",
    )
    p.add_argument(
        "--damping",
        type=float,
        metavar="N_S_M",
        help="passive damping of every mount [N s/m] (default: the cab's)",
    )
    p.add_argument(
        "--format",
        choices=("npz", "csv"),
        default="npz",
        help="time-history file format (default npz)",
    )
    p.set_defaults(func=cmd_simulate)

    p = sub.add_parser(
        "suppress", parents=[common], help="compare damper laws on a scenario (the main job)"
    )
    p.add_argument(
        "--scenario",
        default="parametric_roll",
        help="parametric_roll (default), roll_resonance, pitch_resonance, "
        "accelerating, random_road",
    )
    p.set_defaults(func=cmd_suppress)

    p = sub.add_parser("locus", parents=[common, model], help="poles versus damper setting")
    p.add_argument("--steps", type=int, default=61, help="number of k_z settings")
    p.set_defaults(func=cmd_locus)

    p = sub.add_parser("cache", parents=[common], help="the compiled-library cache")
    p.add_argument("--clear", action="store_true", help="remove every cached library and temporary")
    p.set_defaults(func=cmd_cache)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit status."""
    parser = build_parser()
    out = None
    try:
        args = parser.parse_args(argv)
        out = _Output(args.out)
        doc, text = args.func(args, out)
        written = out.commit()
    except (UsageError, ParameterError, SimulationError, ValueError, OSError) as exc:
        message = " ".join(str(exc).split())
        print(f"error: {message}", file=sys.stderr)
        return 2
    finally:
        if out is not None:
            out.close()
    if args.json:
        print(_dumps(doc))
    else:
        print(text)
        for path in written:
            print(f"wrote {path}")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
