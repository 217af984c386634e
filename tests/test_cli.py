"""The command line through a real subprocess: JSON contract, figures, error contract."""

from __future__ import annotations

import io
import json
import math
import struct
import subprocess
import sys

import pytest

from cabctl import CabParams, linear
from cabctl.cli import commands, main
from cabctl.cli.parser import build_parser


def run(*args, cwd=None):
    return subprocess.run(
        [sys.executable, "-m", "cabctl", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=120,
    )


def test_every_command_of_the_parser_has_its_function():
    (sub,) = (a for a in build_parser()._actions if a.dest == "command")
    assert set(sub.choices) == set(commands.COMMANDS)
    for name in sub.choices:
        assert callable(commands.load(name)), name


def test_help_imports_no_command_module():
    """``cabctl --help`` stays light: the commands and numpy load only when one runs."""
    code = (
        "import contextlib, io, sys\n"
        "from cabctl.cli import main\n"
        "with contextlib.redirect_stdout(io.StringIO()):\n"
        "    assert main(['--help']) == 0\n"
        "loaded = [m for m in sys.modules if m.startswith(('numpy', 'cabctl.cli.commands.'))]\n"
        "assert not loaded, loaded\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120)


def test_modes_json_contract():
    res = run("modes", "--json")
    assert res.returncode == 0, res.stderr
    doc = json.loads(res.stdout)
    lam = doc["natural_frequencies"]
    assert list(lam) == [f"lambda{i}" for i in range(1, 7)]
    expected = linear.natural_frequencies(CabParams.default())
    for key, value in expected.items():
        assert math.isclose(lam[key], value, rel_tol=1e-12)
    assert isinstance(doc["modes"], list) and len(doc["modes"]) == 6
    assert {m["motion"] for m in doc["modes"]} >= {"roll", "pitch", "heave"}


def test_params_file_changes_the_result(tmp_path):
    path = tmp_path / "heavy.toml"
    path.write_text("mass = 1500.0\n")
    res = run("modes", "--json", "--params", str(path))
    assert res.returncode == 0, res.stderr
    lam3 = json.loads(res.stdout)["natural_frequencies"]["lambda3"]
    base = linear.natural_frequencies(CabParams.default())["lambda3"]
    assert lam3 < base  # heavier cab, same bellows (stiffer with load, but less than mass)


def test_params_template_round_trips(tmp_path):
    res = run("params", "--template")
    assert res.returncode == 0, res.stderr
    path = tmp_path / "cab.toml"
    path.write_text(res.stdout)
    assert CabParams.from_toml(path) == CabParams.default()
    res = run("params", "--json", "--params", str(path))
    doc = json.loads(res.stdout)
    assert doc["params"]["mass"] == 1242.63
    assert len(doc["derived"]["static_loads_n"]) == 4


def png_size(path) -> tuple[int, int]:
    """Width and height [px] of a PNG file, from its signature and IHDR chunk."""
    head = path.read_bytes()[:24]
    assert head[:8] == b"\x89PNG\r\n\x1a\n" and head[12:16] == b"IHDR", f"{path}: not a PNG"
    return struct.unpack(">II", head[16:24])


@pytest.mark.parametrize(
    ("command", "figure", "size_in"),
    [  # the library's figure size [in]; the CLI saves at 110 dpi
        ("bode", "bode.png", (13.0, 7.0)),
        ("poles", "poles.png", (14.0, 6.0)),
        ("locus", "locus.png", (13.0, 6.0)),
        ("ratios", "adverse_map.png", (10.0, 3.2 + 0.36 * 15)),  # 15 relations
    ],
)
@pytest.mark.slow
def test_figure_commands_write_figure_and_summary(tmp_path, command, figure, size_in):
    """The figure written is the library's figure (its size at 110 dpi), the JSON summary
    equals the document on stdout; what a figure shows is tested with the library."""
    out = tmp_path / "out"
    res = run(command, "--json", "--out", str(out))
    assert res.returncode == 0, res.stderr
    doc = json.loads(res.stdout)
    assert png_size(out / figure) == tuple(round(110 * x) for x in size_in)
    assert json.loads((out / f"{command}.json").read_text()) == doc
    assert sorted(p.name for p in out.iterdir()) == sorted([figure, f"{command}.json"])


def test_ratios_with_sources_and_speed():
    res = run(
        "ratios", "--json", "--source", "frame_torsion=5.5", "--speed", "60", "--wavelength", "5"
    )
    assert res.returncode == 0, res.stderr
    doc = json.loads(res.stdout)
    assert "matches" in doc


def test_modes_and_bode_take_a_truck(tmp_path):
    res = run("modes", "--json", "--truck", "4x2")
    assert res.returncode == 0, res.stderr
    doc = json.loads(res.stdout)
    assert doc["truck"] == "4x2"
    assert {m["motion"] for m in doc["chassis_modes"]} >= {"bounce", "torsion", "hop_rear"}
    res = run("bode", "--json", "--truck", "6x4", "--speed", "80", "--out", str(tmp_path))
    assert res.returncode == 0, res.stderr
    doc = json.loads(res.stdout)
    assert doc["truck"]["speed_m_s"] == pytest.approx(80 / 3.6)
    assert (tmp_path / "truck_transmissibility.png").exists()


def test_ratios_takes_its_sources_from_a_truck():
    """``--truck`` replaces the typical sources with the truck's chassis modes, ``--speed``
    alone adds its axle passing frequencies (``v / spacing``)."""
    res = run("ratios", "--json", "--truck", "6x4", "--speed", "60")
    assert res.returncode == 0, res.stderr
    doc = json.loads(res.stdout)
    assert doc["truck"] == "6x4"
    sources = {s["name"]: s["frequency_hz"] for s in doc["sources"]}
    assert "frame_torsion" in sources and sources["frame_torsion"] != 5.5
    assert sources["passing_front_rear1"] == pytest.approx(60 / 3.6 / 3.8)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["modes", "--params", "missing.toml"], "cannot read parameter file"),
        (["modes", "--model", "quadratic"], "invalid choice"),
        (["bogus"], "invalid choice"),
        (["bode", "--fmin", "5", "--fmax", "1"], "f_min_hz = 5"),
        (["bode", "--fmin", "abc"], "invalid float value"),
        (["locus", "--steps", "1"], "steps = 1"),
        (["ratios", "--source", "torsion:5"], "torsion:5"),
        (["ratios", "--speed", "60"], "--speed and --wavelength go together"),
        (["ratios", "--truck", "8x8"], "--truck = '8x8': expected a built-in truck"),
        (["bode", "--speed", "60"], "--speed is the truck's: give --truck with it"),
        (["simulate", "--excitation", "road:truck=8x8"], "road.truck = '8x8'"),
    ],
)
@pytest.mark.slow
def test_bad_input_exits_2_with_one_error_line(tmp_path, args, message):
    out = tmp_path / "out"
    res = run(*args, "--out", str(out), cwd=tmp_path)
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), res.stderr
    assert message in lines[0]
    assert "Traceback" not in res.stderr
    assert res.stdout == ""
    assert not out.exists()  # no partial output


@pytest.mark.parametrize(
    ("toml", "message"),
    [
        ("mas = 3.0\n", "did you mean 'mass'"),
        ("mass = -3.0\n", "mass = -3"),
        ("mass = 'heavy'\n", "expected a number [kg]"),
        ("[mounts.front_left]\ndamping = -1.0\n", "mounts.front_left.damping"),
        ("mass = [\n", "invalid TOML"),
    ],
)
@pytest.mark.slow
def test_bad_parameter_file(tmp_path, toml, message):
    path = tmp_path / "bad.toml"
    path.write_text(toml)
    out = tmp_path / "out"
    res = run("bode", "--params", str(path), "--out", str(out))
    assert res.returncode == 2
    assert res.stderr.startswith("error: ") and res.stderr.count("\n") == 1
    assert message in res.stderr
    assert not out.exists()


@pytest.mark.parametrize("fmt", ["npz", "csv"])
@pytest.mark.slow
def test_simulate_writes_histories_figure_and_summary(tmp_path, fmt):
    out = tmp_path / "out"
    res = run(
        "simulate",
        "--excitation",
        "sine:amplitude=0.004,frequency=0.6,pattern=torsion",
        "--t-end",
        "1.0",
        "--format",
        fmt,
        "--json",
        "--out",
        str(out),
    )
    assert res.returncode == 0, res.stderr
    doc = json.loads(res.stdout)
    summary = doc["summary"]
    assert summary["t_end_s"] == pytest.approx(1.0)
    assert summary["peak_roll_rad"] > 0 and summary["max_mount_stroke_m"] > 0
    assert (out / "simulation.png").stat().st_size > 10_000
    assert (out / f"simulation.{fmt}").stat().st_size > 1_000
    assert json.loads((out / "simulation.json").read_text())["summary"] == summary


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--excitation", "sin:amplitude=1"], "did you mean 'sine'"),
        (["--excitation", "sine:amplitude=-1,frequency=1"], "sine.amplitude = -1"),
        (["--t-end", "-2"], "--t-end = -2.0 [s]: must be between 0.01 s and 86400 s"),
        (["--x0", "theta"], "expected NAME=VALUE"),
        (["--x0", "psi=1.5"], "x0.psi = 1.5 [rad]: pitch beyond the cab's limit"),
        (["--damping", "-10"], "--damping = -10"),
        (["--sensors", "nope"], "sensors = 'nope': unknown set 'nope'; sets are ideal, default"),
        (["--sensors", "default:seed=x"], "seed = 'x': expected a whole number >= 0"),
        (["--sensors", "default:gain=2"], "'gain=2': the only option is seed=N"),
        (["--estimator", "kalman"], "--estimator: give --sensors with it"),
    ],
)
def test_simulate_bad_input(tmp_path, args, message):
    out = tmp_path / "out"
    res = run("simulate", *args, "--out", str(out))
    assert res.returncode == 2, res.stderr
    assert res.stderr.startswith("error: ") and res.stderr.count("\n") == 1
    assert message in res.stderr
    assert not out.exists()


@pytest.mark.slow
def test_stability_and_frequency_response_commands(tmp_path):
    """The Floquet commands write their figure and JSON and print a summary; bad spans,
    grids and damping exit 2 with one error line."""
    import json as _json
    import subprocess as _sp
    import sys as _sys

    def run(*args):
        return _sp.run(
            [_sys.executable, "-m", "cabctl", *args], capture_output=True, text=True, timeout=600
        )

    out = tmp_path / "st"
    res = run(
        "stability",
        "--grid",
        "2x2",
        "--f-span",
        "1.2:1.32",
        "--a-span",
        "0.01:0.035",
        "--damping",
        "soft",
        "--json",
        "--out",
        str(out),
    )
    assert res.returncode == 0, res.stderr
    doc = _json.loads(res.stdout)
    assert doc["unstable_points"] >= 1 and (out / "stability_chart.png").exists()
    out = tmp_path / "fr"
    res = run(
        "frequency-response", "--f-span", "1.5:1.7", "--amplitude", "0.005", "--out", str(out)
    )
    assert res.returncode == 0, res.stderr
    assert "folds (jumps) [Hz]" in res.stdout and (out / "frequency_response.json").exists()
    out = tmp_path / "family"
    res = run(
        "frequency-response", "--f-span", "1.5:1.6", "--amplitude", "0.005,0.01", "--damping",
        "soft", "--main-only", "--out", str(out),
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    assert "5 mm: 1 branch(es)" in res.stdout and "10 mm: 1 branch(es)" in res.stdout
    doc = _json.loads((out / "frequency_response.json").read_text())
    assert doc["amplitudes_m"] == [0.005, 0.01] and len(doc["responses"]) == 2
    assert (out / "frequency_response.png").exists()
    for args, message in (
        (("stability", "--f-span", "3:1"), "--f-span = '3:1' [Hz]: expected 0 < LOW < HIGH"),
        (("stability", "--grid", "40"), "--grid = '40': expected NFxNA"),
        (("stability", "--damping", "firm"), "--damping = 'firm': expected soft, hard"),
        (("frequency-response", "--amplitude", "-1"), "--amplitude = -1.0 [m]: must be between"),
        (("frequency-response", "--amplitude", "0.01,2"), "--amplitude = 2.0 [m]: must be"),
        (("frequency-response", "--amplitude", "0.01,x"), "argument --amplitude: '0.01,x': "),
        (
            ("frequency-response", "--amplitude", "0.01,0.02", "--law", "skyhook"),
            "--amplitude 0.01,0.02 with --law: a closed-loop response takes one amplitude",
        ),
    ):
        res = run(*args)
        assert res.returncode == 2 and res.stderr.startswith(f"error: {message}"), res.stderr


# ------------------------------------------------------------------------ laws by spec
def test_laws_lists_every_law_with_fields_defaults_and_units():
    from controllers.spec import LAWS

    res = run("laws", "--json")
    assert res.returncode == 0, res.stderr
    doc = json.loads(res.stdout)
    assert [law["name"] for law in doc["laws"]] == list(LAWS)
    sky = next(law for law in doc["laws"] if law["name"] == "skyhook_on_off")
    fields = {f["name"]: f for f in sky["fields"]}
    assert fields["k_sky"] == {
        "name": "k_sky",
        "default": "none",
        "unit": "N s/m",
        "numeric": True,
        "doc": fields["k_sky"]["doc"],
    }
    assert fields["actuator.time_constant_s"]["default"] == "0.015"
    assert doc["aliases"]["skyhook"] == "skyhook_on_off"
    text = run("laws").stdout
    assert "skyhook_on_off (also skyhook): " in text and "    k_sky = none [N s/m]" in text


def test_simulate_runs_any_law_by_its_spec(tmp_path):
    law = "triggered:base=skyhook_on_off(k_sky=3000),alarm_level=1.2"
    res = run("simulate", "--law", law, "--x0", "theta=0.001", "--t-end", "0.5", "--json")
    assert res.returncode == 0, res.stderr
    doc = json.loads(res.stdout)
    assert doc["law"] == "lyapunov_triggered:base=skyhook_on_off(k_sky=3000.0),alarm_level=1.2"
    assert "Lyapunov-triggered" in doc["controller"]
    plain = json.loads(run("simulate", "--t-end", "0.5", "--json").stdout)
    assert plain["law"] == "passive"  # the cab's own dampers


def test_tune_takes_sensors_and_refuses_an_estimator_without_them():
    res = run("tune", "skyhook", "--sensors", "default:seed=1", "--dry-run", "--json")
    assert res.returncode == 0, res.stderr
    assert json.loads(res.stdout)["plan"]["count"] > 0
    res = run("tune", "skyhook", "--estimator", "kalman", "--dry-run")
    assert res.returncode == 2 and res.stderr.startswith("error: --estimator: give --sensors")


def test_simulate_runs_a_law_on_sensors(tmp_path):
    res = run(
        "simulate", "--law", "skyhook_on_off", "--sensors", "default:seed=2", "--t-end", "0.1",
        "--excitation", "sine:amplitude=0.005,frequency=1.2", "--out", str(tmp_path), "--json",
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    doc = json.loads(res.stdout)
    assert doc["sensors"] == "default:seed=2" and doc["controller"].endswith("on sensors")


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--law", "skyhok"], r"^error: law 'skyhok': unknown law 'skyhok' \(did you mean"),
        (["--law", "skyhook:k_sky=-5"], r"^error: k_sky\[front_left\] = -5.0 \[N s/m\]"),
        (["--law", "passive", "--damping", "3000"], r"not allowed with argument --law"),
    ],
)
def test_simulate_refuses_a_bad_law_in_one_line(tmp_path, args, message):
    import re

    res = run("simulate", *args, "--out", str(tmp_path / "o"))
    assert res.returncode == 2 and res.stdout == ""
    assert res.stderr.count("\n") == 1 and re.search(message, res.stderr), res.stderr
    assert not (tmp_path / "o").exists()


@pytest.mark.slow
def test_tune_takes_any_law_with_the_fields_to_tune(tmp_path):
    args = ["--t-end", "1", "--points", "3", "--rounds", "1", "--no-stability", "--json"]
    res = run("tune", "skyhook_continuous", "--bounds", "k_sky=500:6000", *args)
    assert res.returncode == 0, res.stderr
    doc = json.loads(res.stdout)
    assert [p["name"] for p in doc["parameters"]] == ["k_sky"]
    assert doc["parameters"][0]["unit"] == "N s/m"  # from the law's docstring
    res = run("tune", "skyhook_continuous", *args)
    assert res.returncode == 2 and "needs the fields to tune" in res.stderr


# ---------------------------------------------------------------------------------- help
def test_bare_cabctl_prints_the_help_and_succeeds():
    res = run()
    assert res.returncode == 0 and res.stderr == ""
    assert res.stdout.startswith("usage: cabctl") and "laws" in res.stdout


def test_every_command_describes_itself_and_shows_its_defaults():
    import contextlib
    import io

    parser = build_parser()
    (sub,) = (a for a in parser._actions if a.dest == "command")
    for choice in sub._choices_actions:
        assert choice.help and len(choice.help) < 90, choice.dest  # one line in --help
        assert sub.choices[choice.dest].description, choice.dest
    text = io.StringIO()
    with contextlib.redirect_stdout(text), pytest.raises(SystemExit):
        parser.parse_args(["stability", "--help"])
    helped = " ".join(text.getvalue().split())
    for shown in ("(default 0.3:3)", "(default 0.005:0.04)", "(default z)", "(default heave)"):
        assert shown in helped, shown
    assert "(default: the cab's) (default" not in helped  # a default is said once


# ------------------------------------------------------------------ progress on stderr
class Terminal(io.StringIO):
    """A stderr that says it is a terminal (a subprocess's captured stderr is not one)."""

    def isatty(self) -> bool:
        return True


#: Two laws on a short hump: a fast suppress, in this process.
SUPPRESS = [
    "suppress",
    "--excitation",
    "hump=bump:height=0.02,length=0.5,speed_kmh=30",
    "--law",
    "passive_soft",
    "--law",
    "passive_hard",
    "--t-end",
    "0.2",
]


def test_progress_line_on_a_terminal_ends_before_the_output(monkeypatch, capsys, tmp_path):
    monkeypatch.setenv("MPLBACKEND", "Agg")
    stderr = Terminal()
    monkeypatch.setattr(sys, "stderr", stderr)
    assert main(["stability", "--grid", "2x2", "--out", str(tmp_path)]) == 0
    text = stderr.getvalue()
    assert "stability chart: [" in text and "4/4 points" in text and "left" in text
    plan, bar = text.split("\n", 1)  # the plan first, then the bar, ended, and nothing else
    assert plan.startswith("stability chart: 4 points, ") and "on 2 workers" in plan
    assert bar.endswith("left\n") and bar.count("\n") == 1
    assert capsys.readouterr().out.startswith("Floquet stability")
    assert main(SUPPRESS) == 0
    assert "hump: [" in stderr.getvalue() and "2/2 laws" in stderr.getvalue()


@pytest.mark.parametrize("option", ["--json", "--quiet"])
def test_json_and_quiet_draw_no_progress(monkeypatch, capsys, option):
    stderr = Terminal()
    monkeypatch.setattr(sys, "stderr", stderr)
    assert main([*SUPPRESS, option]) == 0
    assert stderr.getvalue() == ""
    out = capsys.readouterr().out
    if option == "--json":
        assert json.loads(out)["cases"]["hump"]  # stdout: exactly one JSON document
    else:
        assert out.startswith("hump: bump:")


def test_a_failure_clears_the_progress_line_before_its_error(monkeypatch, capsys):
    from cabctl.core.errors import SimulationError
    from cabctl.design import suppress

    real, runs = suppress.simulate, []

    def fail_second(*args, **kwargs):
        runs.append(1)
        if len(runs) == 2:
            raise SimulationError("the second law diverged")
        return real(*args, **kwargs)

    monkeypatch.setattr(suppress, "simulate", fail_second)
    stderr = Terminal()
    monkeypatch.setattr(sys, "stderr", stderr)
    assert main(SUPPRESS) == 2
    text = stderr.getvalue()
    drawn, _, error = text.rpartition("\r")
    assert "1/2 laws" in drawn  # the bar was drawn, then blanked: the error starts a line
    assert error == "error: the second law diverged\n"
    assert capsys.readouterr().out == ""


def test_quiet_is_an_option_of_every_command():
    parser = build_parser()
    for name in commands.COMMANDS:
        extra = {"sweep": ["spec.toml"], "tune": ["passive"]}.get(name, [])
        assert parser.parse_args([name, *extra, "--quiet"]).quiet
