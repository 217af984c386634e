"""The command-line parser: every command, its options, and the checks of their values.

The checks here run before a command starts: an empty path, and a numeric option outside
its plausible range (:data:`_OPTION_RANGES`), each a :class:`~cabctl.cli.errors.UsageError`.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from cabctl.cab.ranges import RANGES
from cabctl.cli.errors import UsageError
from cabctl.core.resources import DURATION
from cabctl.core.validation import Range, check_number
from cabctl.core.work import MAX_RUNS, MAX_WORK_HOURS

__all__ = ["build_parser", "check_options", "check_paths", "option_range"]


class _HelpFormatter(argparse.HelpFormatter):
    """Every option's help ends with its default, unless the help already says it."""

    def _get_help_string(self, action):
        text = action.help or ""
        default = action.default
        if (
            action.option_strings
            and default not in (None, False, argparse.SUPPRESS)
            and "default" not in text
            and "%(default)" not in text
        ):
            text += " (default %(default)s)"
        return text


class _Parser(argparse.ArgumentParser):
    def __init__(self, *args, **kwargs):
        kwargs.setdefault("formatter_class", _HelpFormatter)
        super().__init__(*args, **kwargs)

    def error(self, message: str):  # one line, no usage dump
        raise UsageError(message)


#: Plausible ranges of the numeric options [option: (low, high, unit, reason)], each a
#: positive quantity; the library checks its own ranges with its own messages.
_OPTION_RANGES = {
    "t_end": ("--t-end", DURATION.low, DURATION.high, DURATION.unit, DURATION.reason),
    "fmin": ("--fmin", 1e-3, 1e3, "Hz", "cab dynamics live within 0.1 .. 30 Hz"),
    "fmax": ("--fmax", 1e-3, 1e3, "Hz", "cab dynamics live within 0.1 .. 30 Hz"),
    "speed": ("--speed", 0.1, 300.0, "km/h", "a truck"),
    "wavelength": ("--wavelength", 0.01, 1000.0, "m", "a road unevenness"),
    "steps": ("--steps", 2, 10000, "-", "damper settings of a locus"),
    "amplitude": ("--amplitude", 1e-6, 0.5, "m", "a frame motion at the cab mounts"),
    "max_hours": ("--max-hours", 1e-4, 1e4, "h", "from a second to a year of work"),
}


def option_range(attr: str) -> Range:
    """The plausible range of a numeric option of :data:`_OPTION_RANGES` (``"fmin"``), for
    the options that hold several such numbers (``--f-span LOW:HIGH``)."""
    _, low, high, unit, reason = _OPTION_RANGES[attr]
    return Range(low, high, unit, reason)


def _amplitudes(text: str) -> tuple[float, ...]:
    """``--amplitude``'s value: one number or several apart by commas [m] (their ranges are
    :func:`check_options`')."""
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{text!r}: expected an amplitude [m] or several apart by commas, e.g. 0.01,0.02"
        ) from None
    return values


def check_options(args) -> None:
    """Reject numeric options outside :data:`_OPTION_RANGES` (zero and negative values
    too) with the option, the range and why."""
    # (at the top of this module it makes --help 3-4 times slower: 0.32 s against 0.08 s)
    for attr, (option, low, high, unit, reason) in _OPTION_RANGES.items():
        value = getattr(args, attr, None)
        if value is None:
            continue
        for one in value if isinstance(value, tuple) else (value,):  # a list: each of it
            number = check_number(option, one, unit)  # finite
            if not low <= number <= high:
                limits = Range(low, high, unit, reason)
                raise UsageError(
                    f"{option} = {one!r} [{unit}]: must be {limits.describe()} ({reason})"
                )
    if isinstance(getattr(args, "damping", None), float):
        check_number("--damping", args.damping, "N s/m", nonnegative=True, limits=RANGES["damping"])
    # --x0 values are checked by the library against the cab's limits (cabctl.cab.state_limits)


def check_paths(args) -> None:
    """Reject an empty ``--out=`` or ``--params=`` (argparse takes the empty string)."""
    for option in ("out", "params"):
        if getattr(args, option, None) == "":
            raise UsageError(f"--{option}: empty path")


def _study_folder(args) -> str:
    """A sweep's results folder without ``--out``: ``<spec>_study`` beside the spec, so
    running the same spec again resumes it."""
    spec = Path(args.spec)
    return str(spec.with_name(f"{spec.stem}_study"))


def _study_out(args) -> str | None:
    """A study's folder without ``--out``: ``out/NAME`` (``out/NAME_quick`` in quick mode),
    where the scripts write when run by hand."""
    if args.name is None or args.list:
        return None
    return f"out/{args.name}{'_quick' if args.quick else ''}"


def build_parser() -> argparse.ArgumentParser:
    """The parser of every command (its name in ``command``; see :mod:`cabctl.cli.commands`)."""
    common = _Parser(add_help=False)
    common.add_argument(
        "--params", metavar="FILE.toml", help="cab parameters (default: built-in cab)"
    )
    common.add_argument("--json", action="store_true", help="print one JSON document")
    common.add_argument("--out", metavar="DIR", help="write figures and a JSON summary here")
    common.add_argument(
        "--quiet",
        action="store_true",
        help="no progress line or compile notice on stderr (--json implies it)",
    )
    work = _Parser(add_help=False)  # the commands whose work is sized before it starts
    work.add_argument(
        "--max-hours",
        type=float,
        default=MAX_WORK_HOURS,
        metavar="H",
        help="refuse work estimated to take longer [h]",
    )
    work.add_argument(
        "--dry-run",
        action="store_true",
        help="check the inputs, print the plan (work, estimated time) and stop",
    )
    sensing = _Parser(add_help=False)  # the commands whose laws may run on sensors
    sensing.add_argument(
        "--sensors",
        metavar="SPEC",
        help="what the law measures: default[:seed=N] (accelerometers over the mounts, a "
        "rate gyro, stroke sensors, with data-sheet noise, bias and latency) or ideal "
        "(the exact state; the default)",
    )
    sensing.add_argument(
        "--estimator",
        choices=("kalman", "band-limited"),
        help="with --sensors: the estimator the law runs on (default: band-limited for a "
        "law that reads the mount signals only, else kalman)",
    )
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

    p = sub.add_parser("modes", parents=[common, model], help="natural frequencies and modes")
    p.add_argument(
        "--truck",
        metavar="6x4|4x2|FILE.toml",
        help="also the modes of the chassis of this truck under the cab",
    )

    p = sub.add_parser("ratios", parents=[common], help="adverse frequency ratios (Table 1)")
    p.add_argument(
        "--source",
        action="append",
        metavar="NAME=HZ",
        help="an excitation source; repeat for more (default: typical truck set)",
    )
    p.add_argument(
        "--truck",
        metavar="6x4|4x2|FILE.toml",
        help="the truck under the cab: its chassis modes (and with --speed its axle "
        "passing frequencies) are the sources, with any --source added (default: none, "
        "the typical truck set)",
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

    p = sub.add_parser("bode", parents=[common, model], help="frame-to-seat transmissibility")
    p.add_argument("--fmin", type=float, default=0.1, help="start frequency [Hz]")
    p.add_argument("--fmax", type=float, default=30.0, help="end frequency [Hz]")
    p.add_argument(
        "--truck",
        metavar="6x4|4x2|FILE.toml",
        help="also the road-to-cab-mount transmissibility of this truck at --speed "
        "(truck_transmissibility.png)",
    )
    p.add_argument(
        "--speed",
        type=float,
        metavar="KM/H",
        help="with --truck: vehicle speed [km/h] (default 60)",
    )

    p = sub.add_parser("poles", parents=[common], help="pole map of both linear models")

    p = sub.add_parser("simulate", parents=[common, sensing], help="simulate the nonlinear cab")
    p.add_argument(
        "--excitation",
        default="none",
        metavar="SPEC",
        help="frame motion, e.g. sine:amplitude=0.005,frequency=1,pattern=torsion; "
        "chirp:..., bump:..., road:class=C,speed_kmh=60 (default none)",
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
        "--record-every",
        type=int,
        default=1,
        metavar="N",
        help="keep every N-th integration step (and the last) in the files and figure; "
        "the summary stays exact (default 1)",
    )
    p.add_argument(
        "--memory-limit",
        type=float,
        metavar="MB",
        help="refuse a run that would need more memory [MB] (default: half of the "
        "available memory, or $CABCTL_MEMORY_LIMIT_MB)",
    )
    law = p.add_mutually_exclusive_group()
    law.add_argument(
        "--law",
        metavar="SPEC",
        help="the damper law, e.g. skyhook_on_off:k_sky=4000, "
        "triggered:base=skyhook_on_off, mypkg.laws:MyLaw(gain=3) (cabctl laws lists "
        "them; default: the cab's own passive dampers)",
    )

    law.add_argument(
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

    p = sub.add_parser(
        "classify",
        parents=[common],
        help="oscillation type per degree of freedom: steady, classic resonance, rattle, beating",
    )
    p.add_argument(
        "file",
        nargs="?",
        metavar="FILE.csv",
        help="measured channels: a time column t [s], then one column per channel, "
        "'name [unit]' (the histories of cabctl simulate --format csv read as they are)",
    )
    p.add_argument(
        "--excitation",
        metavar="SPEC",
        help="simulate this frame motion instead of reading a file, e.g. "
        "'sine:amplitude=0.002,frequency=5,axis=y + sine:amplitude=0.002,frequency=5.8,axis=y'",
    )
    p.add_argument(
        "--t-end",
        type=float,
        metavar="S",
        help="simulated time [s] (default 20 or the excitation's)",
    )
    p.add_argument("--law", metavar="SPEC", help="damper law of the simulation (cabctl laws)")
    p.add_argument(
        "--x0", action="append", metavar="NAME=VALUE", help="initial state offset, e.g. theta=0.001"
    )
    p.add_argument(
        "--channels",
        metavar="A,B,...",
        help="channels to classify (default: x, y, z, theta, psi, phi when present, else all)",
    )
    p.add_argument("--start", type=float, metavar="S", help="analyse from this time [s]")
    p.add_argument("--end", type=float, metavar="S", help="analyse up to this time [s]")
    p.add_argument(
        "--threshold",
        action="append",
        metavar="NAME=VALUE",
        help="a verdict threshold, e.g. beating_ratio=0.2 or high_frequency_hz=3; repeat for "
        "more (docs/oscillation-types.md lists them)",
    )

    p = sub.add_parser(
        "suppress",
        parents=[common, sensing],
        help="compare damper laws on a scenario (the main job)",
    )
    p.add_argument(  # no default here: cmd_suppress refuses it beside --excitation
        "--scenario",
        help="parametric_roll (default), roll_resonance, pitch_resonance, "
        "accelerating, random_road",
    )
    p.add_argument(
        "--road",
        help="a second scenario run alongside, for comfort where the cab is stable "
        "(default random_road; none: skip)",
    )
    p.add_argument(
        "--law",
        action="append",
        metavar="[NAME=]SPEC",
        help="a law to compare, e.g. sky=skyhook_on_off:k_sky=4000 or "
        "mypkg.laws:MyLaw(gain=3); repeat for more; 'defaults' adds the six default "
        "laws (default: those six)",
    )
    p.add_argument(
        "--excitation",
        action="append",
        metavar="[NAME=]SPEC",
        help="a case to compare the laws on, instead of --scenario and --road: a scenario "
        "name or an excitation spec, e.g. hump=bump:height=0.05; repeat for more",
    )
    p.add_argument(
        "--t-end",
        type=float,
        metavar="S",
        help="simulated time of every case [s] (default: each scenario's; an excitation's "
        "natural length or 10)",
    )
    p.add_argument(
        "--x0",
        action="append",
        metavar="NAME=VALUE",
        help="initial state offset of an --excitation case, e.g. theta=0.001 [rad]",
    )

    p = sub.add_parser("locus", parents=[common, model, work], help="poles versus damper setting")
    p.add_argument("--steps", type=int, default=61, help="number of k_z settings")

    def periodic(p):
        p.add_argument(
            "--pattern",
            default="heave",
            choices=("heave", "torsion", "bending", "warp"),
            help="frame pattern (default heave)",
        )
        p.add_argument(
            "--axis", default="z", choices=("x", "y", "z"), help="direction of the frame motion"
        )
        p.add_argument(
            "--damping",
            metavar="soft|hard|N_S_M",
            help="fixed dampers: k_min, k_max or one value [N s/m] (default: the cab's)",
        )

    p = sub.add_parser(
        "stability",
        parents=[common, work, sensing],
        help="Floquet stability chart under a frame sine",
    )
    periodic(p)
    p.add_argument("--f-span", default="0.3:3", metavar="LOW:HIGH", help="frequencies [Hz]")
    p.add_argument(
        "--a-span", default="0.005:0.04", metavar="LOW:HIGH", help="frame amplitudes [m]"
    )
    p.add_argument("--grid", default="40x30", metavar="NFxNA", help="points (default 40x30)")
    p.add_argument(
        "--law",
        metavar="SPEC",
        help="the closed loop under a damper law instead of fixed dampers, e.g. "
        "skyhook_continuous or skyhook_on_off:k_sky=4000 (cabctl laws lists them)",
    )
    p.add_argument(
        "--method",
        default="auto",
        choices=("auto", "ad", "lyapunov"),
        help="with --law: Floquet multipliers by automatic differentiation (ad) or the "
        "largest Lyapunov exponent of a perturbed pair (lyapunov); auto (default): "
        "lyapunov for a switching law",
    )

    p = sub.add_parser(
        "frequency-response",
        parents=[common, work, sensing],
        help="branches of periodic responses over frequency, with folds (jumps)",
    )
    periodic(p)
    p.add_argument(
        "--amplitude",
        type=_amplitudes,
        default="0.005",  # a string: argparse converts it with _amplitudes
        metavar="A[,A...]",
        help="frame amplitude [m]; several apart by commas (e.g. 0.01,0.02,0.035): their "
        "responses traced on two processes, in one figure",
    )
    p.add_argument("--f-span", default="0.2:2", metavar="LOW:HIGH", help="frequencies [Hz]")
    p.add_argument(
        "--main-only",
        action="store_true",
        help="follow only the main branch, not the branches crossing it at its branch points",
    )
    p.add_argument(
        "--law",
        metavar="SPEC",
        help="the closed loop under a damper law instead of fixed dampers: a stepped sine up "
        "and down, each point with its closed-loop verdict, e.g. skyhook_on_off (cabctl "
        "laws lists them)",
    )
    p.add_argument(
        "--method",
        default="auto",
        choices=("auto", "ad", "lyapunov"),
        help="with --law: the verdict by Floquet multipliers by automatic differentiation "
        "(ad) or the largest Lyapunov exponent of a perturbed pair (lyapunov); auto "
        "(default): lyapunov for a switching law",
    )
    p.add_argument(
        "--points",
        type=int,
        metavar="N",
        help="with --law: stepped frequencies over --f-span (default 20 per Hz, at least 3)",
    )

    p = sub.add_parser(
        "sweep",
        parents=[common, work],
        help="a design study from a sweep spec: every run stored as it finishes, Pareto fronts",
    )
    p.add_argument("spec", metavar="SPEC.toml", help="the sweep spec")
    p.add_argument(
        "--workers",
        type=float,
        default=None,
        help="worker processes (threads with --threads; the LocalCluster's workers with "
        "--cluster local) (default 2)",
    )
    p.add_argument(
        "--threads",
        action="store_true",
        help="run in --workers threads of this process instead of processes",
    )
    p.add_argument(
        "--cluster",
        metavar="local|tcp://HOST:PORT",
        help="run on a Dask cluster: a LocalCluster of --workers, or a running scheduler",
    )
    p.add_argument("--batch", type=float, default=32, help="runs per task (default 32)")
    p.add_argument(
        "--lanes",
        action="store_true",
        help="run several runs per compiled call in the processor's vector lanes (AVX2: 4, "
        "AVX-512: 8; compiles a lane library once, 6-26 s)",
    )
    p.add_argument(
        "--max-runs",
        type=float,
        default=MAX_RUNS,
        metavar="N",
        help="refuse a spec of more runs, before any is made",
    )
    p.set_defaults(default_out=_study_folder)

    p = sub.add_parser(
        "tune",
        parents=[common, work, sensing],
        help="tune a damper law: least seat a_w on a road, within a stroke limit, stable",
    )
    p.add_argument(
        "law",
        metavar="LAW",
        help="passive (k_z), skyhook (k_sky), triggered, or any law spec with --bounds "
        "(skyhook_on_off --bounds k_sky=500:8000)",
    )
    p.add_argument(
        "--road",
        default="random_road",
        metavar="SPEC|NAME",
        help="the road: a scenario or an excitation spec (default random_road: ISO 8608 "
        "class C, 60 km/h, seed 1, 30 s)",
    )
    p.add_argument(
        "--seeds", metavar="N,N,...", help="road seeds to average a_w over (default the road's)"
    )
    p.add_argument("--t-end", type=float, metavar="S", help="road horizon [s] (default 30)")
    p.add_argument(
        "--stroke-limit",
        type=float,
        metavar="M",
        help="largest mount stroke allowed on the road [m] (default: the free stroke to "
        "the end stops, 0.035 on the default cab)",
    )
    stability = p.add_mutually_exclusive_group()
    stability.add_argument(
        "--instability",
        default="parametric_roll",
        metavar="SPEC|NAME",
        help="where the law must stay stable (default parametric_roll): Floquet for "
        "passive, a simulation for the switching laws",
    )
    stability.add_argument("--no-stability", action="store_true", help="do not check stability")
    p.add_argument(
        "--roll-limit",
        type=float,
        metavar="RAD",
        help="switching laws: largest peak roll on the instability run [rad] (default "
        "twice the initial roll, 0.002; passive laws are judged by Floquet instead)",
    )
    p.add_argument("--per-axle", action="store_true", help="passive, skyhook: one value per axle")
    p.add_argument(
        "--bounds",
        action="append",
        metavar="NAME=LOW:HIGH",
        help="search bounds of a tuned parameter; repeat for more (default k_min:k_max; "
        "alarm_level=0.05:3, release_level=0:1, drift_per_s=0:1)",
    )
    p.add_argument(
        "--method",
        default="refine",
        metavar="refine|brent|grid",
        help="refine: a coarse grid, then grids at half the spacing around the best "
        "point (default); brent: the coarse grid, then bounded Brent (one parameter); "
        "grid: the coarse grid alone",
    )
    p.add_argument(
        "--points",
        type=int,
        metavar="N",
        help="coarse grid points per parameter (default 11, 7, 5 for 1, 2, 3 parameters)",
    )
    p.add_argument(
        "--rounds",
        type=int,
        metavar="N",
        help="refinement rounds, each halving the spacing (default 6, 5, 4)",
    )
    p.add_argument(
        "--lanes",
        action="store_true",
        default=None,
        help="run the points' runs several per compiled call in the processor's vector lanes "
        "(AVX2: 4, AVX-512: 8; compiles a lane library once, 6-26 s); default: lanes where "
        "their library is cached and a sweep of points is large enough",
    )

    p = sub.add_parser(
        "study",
        parents=[common],
        help="run one of the repository's studies (studies/NAME.py): figures and a JSON summary",
    )
    p.add_argument("name", nargs="?", metavar="NAME", help="the study (--list names them)")
    p.add_argument("--quick", action="store_true", help="the study's quick mode (seconds)")
    p.add_argument("--list", action="store_true", help="list the studies and stop")
    p.set_defaults(default_out=_study_out)

    sub.add_parser(
        "laws", parents=[common], help="the damper laws, their fields, defaults and units"
    )

    p = sub.add_parser("cache", parents=[common], help="the compiled-library cache")
    p.add_argument("--clear", action="store_true", help="remove every cached library and temporary")
    for choice in sub._choices_actions:  # each command's --help starts with its one line
        command = sub.choices[choice.dest]
        if command.description is None:
            command.description = choice.help[:1].upper() + choice.help[1:] + "."
    return parser
