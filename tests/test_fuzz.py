"""A corpus of malformed inputs, generated as a careless or hostile user would write them:
sweep specs, command lines and parameter files. Each must end in a clear refusal naming
what is wrong, never in a traceback, an internal error or a hang.

The corpus is generated from a valid input by replacing each value (a table, a key, an
item) with values of every wrong kind and out of every range, so a new key or option is
covered without a new test. The library is asked in-process (fast, the whole corpus);
the command line through its ``main`` in-process (the exit status and the one ``error:``
line), and a sample through a real subprocess.
"""

from __future__ import annotations

import copy
import io
import math
import subprocess
import sys
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

import pytest

from cabctl import CabParams
from cabctl.cli import main
from cabctl.core.errors import ParameterError
from cabctl.design.study_spec import load_spec

#: A valid spec touching every table (each run is 0.5 s: nothing here is run).
VALID_SPEC = {
    "base": {"t_end": 0.5, "metrics": ["seat_weighted_rms_m_s2", "floquet_growth_rate_per_s"]},
    "scenarios": {"road": "road:class=C,speed_kmh=60,seed=1"},
    "laws": {
        "soft": "passive_soft",
        "sky": {"law": "SkyhookOnOff", "k_sky": 3000.0, "actuator": {"time_constant_s": 0.02}},
        "watch": {"law": "triggered", "base": {"law": "skyhook", "k_sky": 2000.0}},
    },
    "sweep": {"mounts.*.damping": {"start": 1000.0, "stop": 2000.0, "num": 2}, "law.k_sky": [3e3]},
    "stability": {"excitation": "sine:amplitude=0.03,frequency=1.3,pattern=heave"},
}

#: Values of every wrong kind, and numbers out of every range.
WRONG_VALUES = [
    3,
    -1,
    0,
    1e300,
    -1e300,
    1e-300,
    math.nan,
    math.inf,
    True,
    "",
    "nonsense",
    "\x00",
    [],
    [1, "a"],
    [[1.0]],
    {},
    {"x": 1},
    10**400,
]


def _paths(data, prefix=()):
    """Every path to a value of ``data`` (tables and lists walked)."""
    items = data.items() if isinstance(data, dict) else enumerate(data)
    for key, value in items:
        path = (*prefix, key)
        yield path
        if isinstance(value, dict | list):
            yield from _paths(value, path)


def _replaced(data, path, value):
    data = copy.deepcopy(data)
    node = data
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value
    return data


def _spec_corpus():
    """(id, spec, names) for every path of the valid spec and every wrong value, plus
    unknown keys at each level; ``names`` are what the message should name (any one)."""
    cases = []
    for path in _paths(VALID_SPEC):
        names = [str(p) for p in path if isinstance(p, str)]
        for value in WRONG_VALUES:
            cases.append((f"{'.'.join(map(str, path))}={value!r:.20}", path, value, names))
    for path in [(), *(p for p in _paths(VALID_SPEC) if isinstance(_at(p), dict))]:
        names = [str(p) for p in path] + ["nonsense_key"]
        cases.append((f"{'.'.join(map(str, path))}+unknown", (*path, "nonsense_key"), 1, names))
    return cases


def _at(path):
    node = VALID_SPEC
    for key in path:
        node = node[key]
    return node


SPEC_CORPUS = _spec_corpus()


def test_the_valid_spec_is_valid():
    spec = load_spec(VALID_SPEC)
    assert len(spec.runs()) == 2 * 3 and spec.stability is not None


@pytest.mark.parametrize("case", SPEC_CORPUS, ids=[c[0] for c in SPEC_CORPUS])
def test_every_malformed_spec_is_refused_naming_the_field(case):
    _, path, value, names = case
    spec = _replaced(VALID_SPEC, path, value)
    try:
        load_spec(spec)
    except ParameterError as e:
        message = str(e)
        assert "\n" not in message.strip()
        if value != {}:  # an empty table is one left out: what needed it is named
            assert any(name in message for name in names), (names, message)
        return
    # some replacements are valid (a law spec is a string, 0 a valid seed): then the spec
    # must have been fully checked, runs and all
    assert load_spec(spec).runs()


def _bytes_corpus(tmp_path: Path) -> list[tuple[str, bytes]]:
    valid = b'[base]\nt_end = 1.0\n[laws]\np = "passive"\n'
    return [
        ("not utf-8", b"\xff\xfe" + valid),
        ("latin-1", "[laws]\np = 'pass\xefve'\n".encode("latin-1")),
        ("nested 1000 deep", b"a = " + b"[" * 1000 + b"]" * 1000 + b"\n"),
        ("tables 1000 deep", b"[" + b".".join(b"t%d" % i for i in range(1000)) + b"]\n"),
        ("truncated", valid[:20]),
        ("NUL bytes", valid.replace(b"=", b"\x00", 1)),
        ("huge integer", b"[base]\nt_end = " + b"9" * 5000 + b"\n"),
        ("too large", b"# " + b"x" * (2 << 20) + b"\n"),
        ("empty", b""),
        ("a table as a key", b"[base]\n[base.t_end]\n"),
        ("an array of tables", b"[[laws]]\np = 1\n"),
    ]


def test_malformed_spec_files_are_refused(tmp_path):
    for name, data in _bytes_corpus(tmp_path):
        path = tmp_path / "spec.toml"
        path.write_bytes(data)
        try:
            load_spec(path)
        except ParameterError as e:
            assert "spec" in str(e) or str(e).startswith("["), (name, str(e))
        else:
            assert name == "empty", name  # an empty spec is the default study
    for bad in (tmp_path, tmp_path / "missing.toml"):
        with pytest.raises(ParameterError, match="cannot read sweep spec"):
            load_spec(bad)


def test_sizes_are_refused_before_the_points_are_made():
    huge = {"sweep": {"mass": {"start": 1000.0, "stop": 1400.0, "num": 10**9}}}
    with pytest.raises(ParameterError, match=r"1 000 000 000 runs .* max_runs = 250 000"):
        load_spec(huge)
    grid = {f"mounts.*.{k}": {"start": 1e3, "stop": 2e3, "num": 100} for k in ("damping",)}
    grid["mass"] = {"start": 1000.0, "stop": 1400.0, "num": 100}
    with pytest.raises(ParameterError, match=r"20 000 runs \(100 mounts.\*.damping x 100 mass"):
        load_spec({"sweep": grid, "laws": {"a": "passive", "b": "skyhook"}}, max_runs=10_000)
    steps = {"sweep": {"mass": {"start": 1000.0, "stop": 1400.0, "step": 1e-300}}}
    with pytest.raises(ParameterError, match="make the step larger"):
        load_spec(steps)
    sample = {"sweep": {"mass": {"low": 1e3, "high": 2e3}}, "sample": {"n": 1e12}}
    with pytest.raises(ParameterError, match="samples"):
        load_spec(sample)


# ------------------------------------------------------------------------ command line
def _cli(*argv) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        status = main([str(a) for a in argv])
    return status, out.getvalue(), err.getvalue()


#: Quick base command lines (sized commands stop at their plan) and their numeric options.
COMMANDS = {
    "simulate": (("--t-end", "0.2"), ["--t-end", "--record-every", "--memory-limit"]),
    "locus": (("--dry-run",), ["--steps", "--max-hours"]),
    "stability": (("--dry-run",), ["--f-span", "--a-span", "--grid", "--damping", "--max-hours"]),
    "frequency-response": (("--dry-run",), ["--f-span", "--amplitude", "--damping"]),
    "tune": (("skyhook", "--dry-run"), ["--t-end", "--points", "--rounds", "--stroke-limit"]),
    "ratios": ((), ["--speed", "--wavelength"]),
    "bode": ((), ["--fmin", "--fmax"]),
    "sweep": (("spec.toml", "--dry-run"), ["--workers", "--batch", "--max-runs", "--max-hours"]),
}
OPTION_VALUES = ["1e308", "-1e308", "nan", "inf", "-inf", "0", "-1", "1e-308", "abc", "", "1:"]


def _cli_corpus():
    return [
        (command, option, value)
        for command, (_, options) in COMMANDS.items()
        for option in options
        for value in OPTION_VALUES
    ]


@pytest.mark.parametrize("case", _cli_corpus(), ids=lambda c: " ".join(c))
def test_every_bad_option_value_ends_in_one_error_line(case, tmp_path, monkeypatch):
    command, option, value = case
    monkeypatch.chdir(tmp_path)
    (tmp_path / "spec.toml").write_text('[laws]\np = "passive"\n')
    base, _ = COMMANDS[command]
    status, _, err = _cli(command, *base, f"{option}={value}", "--quiet")
    assert "Traceback" not in err and "internal error" not in err, err
    if status == 0:  # a value that is valid here (0 workers is not, 1e-308 Hz may be)
        return
    lines = err.splitlines()
    assert status == 2 and len(lines) == 1 and lines[0].startswith("error: "), err
    assert option in lines[0] or option.lstrip("-") in lines[0].replace("-", "_"), lines[0]


def test_a_million_run_spec_is_refused_and_a_large_one_sized(tmp_path):
    spec = tmp_path / "million.toml"
    spec.write_text('[sweep]\n"mass" = { start = 1000.0, stop = 1400.0, num = 1000000 }\n')
    status, _, err = _cli("sweep", spec, "--out", tmp_path / "study")
    assert status == 2 and "1 000 000 runs" in err and "--max-runs" in err, err
    large = tmp_path / "large.toml"
    large.write_text('[sweep]\n"mass" = { start = 1000.0, stop = 1400.0, num = 300000 }\n')
    status, out, err = _cli("sweep", large, "--max-runs", "4e5", "--dry-run", "--json")
    assert status == 0, err
    assert '"count": 300000' in out and '"unit": "runs"' in out
    assert not (tmp_path / "study").exists() and not (tmp_path / "large_study").exists()
    status, _, err = _cli("sweep", large, "--max-runs", "4e5", "--max-hours", "0.1")
    assert status == 2 and "longer than --max-hours = 0.1 h" in err, err


def test_the_corpus_through_a_real_process(tmp_path):
    """A sample of the corpus in a subprocess: the interpreter's own exit path too."""
    bad = tmp_path / "bad.toml"
    bad.write_bytes(b"\xff[laws]\n")
    deep = tmp_path / "deep.toml"
    deep.write_text("a = " + "[" * 1000 + "]" * 1000 + "\n")
    law = tmp_path / "law.toml"
    law.write_text('[laws]\npassive = { law = "Passive", nonsense = 3 }\n')
    for argv, match in [
        (["sweep", bad], "not UTF-8"),
        (["sweep", deep], "nested more than 8 levels"),
        (["sweep", law], "Passive takes k_z [N s/m]; got nonsense"),
        (["simulate", "--memory-limit", "1e308"], "--memory-limit = 1e+308 [MB]"),
        (["simulate", "--excitation", "road:length=1e308"], "the excitation's length 6e+306 s"),
    ]:
        res = subprocess.run(
            [sys.executable, "-m", "cabctl", *map(str, argv)],
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert res.returncode == 2 and res.stderr.count("\n") == 1, res.stderr
        assert res.stderr.startswith("error: ") and match in res.stderr, res.stderr


# ---------------------------------------------------------------------- parameter files
def _params_corpus():
    data = CabParams.default().to_mapping()
    cases = []
    for path in _paths(data):
        if path[-1] == "name":
            continue  # a label: any text is valid
        for value in (-1.0, 1e300, "x", [], {}, True, math.nan):
            cases.append((path, value))
    return data, cases


PARAMS_DATA, PARAMS_CORPUS = _params_corpus()


@pytest.mark.parametrize(
    "case", PARAMS_CORPUS, ids=[f"{'.'.join(map(str, p))}={v!r}" for p, v in PARAMS_CORPUS]
)
def test_every_malformed_parameter_file_is_refused_naming_the_field(case):
    """The parsed file (as :meth:`CabParams.from_toml` hands it on) with one value replaced."""
    path, value = case
    try:
        CabParams.from_mapping(_replaced(PARAMS_DATA, path, value))
    except ParameterError as e:
        names = [str(p) for p in path if isinstance(p, str)]
        assert any(name in str(e) for name in names), (names, str(e))


# ----------------------------------------------------------------------------- library
def _library_corpus():
    import numpy as np

    from cabctl import simulate
    from cabctl.excitation import Sine
    from cabctl.floquet import frequency_response, stability, stability_chart
    from cabctl.linear.response import transmissibility
    from cabctl.sim.batch import sweep

    cab = CabParams.default()
    sine = Sine(amplitude_m=0.01, frequency_hz=1.0, pattern="heave")
    calls = {
        "simulate dt": lambda x: simulate(cab, sine, t_end=0.1, dt=x),
        "simulate control_period": lambda x: simulate(cab, sine, t_end=0.1, control_period=x),
        "simulate record_every": lambda x: simulate(cab, sine, t_end=0.1, record_every=x),
        "simulate t_end": lambda x: simulate(cab, sine, t_end=x),
        "simulate memory_limit_mb": lambda x: simulate(cab, sine, t_end=0.1, memory_limit_mb=x),
        "sweep t_end": lambda x: sweep(cab, sine, [None], t_end=x),
        "sweep threads": lambda x: sweep(cab, sine, [None], t_end=0.1, threads=x),
        "stability settle_periods": lambda x: stability(cab, sine, settle_periods=x),
        "frequency_response ds": lambda x: frequency_response(
            cab, "heave", 0.005, (0.5, 0.6), ds=x, switch=False
        ),
        "stability_chart workers": lambda x: stability_chart(
            cab, "heave", [1.0, 1.1], [0.01, 0.02], workers=x
        ),
        "transmissibility f_max_hz": lambda x: transmissibility(cab, f_max_hz=x),
        "stability_chart amplitudes_m": lambda x: stability_chart(
            cab, "heave", np.linspace(0.5, 2, 300), [*np.linspace(0.01, 0.02, 299), x]
        ),
    }
    values = [1e308, -1e308, 1e-308, math.nan, math.inf, 10**400]
    return [(name, call, value) for name, call in calls.items() for value in values]


LIBRARY_CORPUS = _library_corpus()


@pytest.mark.parametrize(
    "case", LIBRARY_CORPUS, ids=[f"{name}={value!r:.8}" for name, _, value in LIBRARY_CORPUS]
)
def test_every_number_that_sizes_work_is_checked_before_it_is_used(case):
    """Durations, steps, counts and grids at the ends of the float range: a clear refusal
    (a ParameterError naming the argument, a TypeError for a count that is not one), never
    an overflow, a hang or a numpy warning."""
    import warnings

    from cabctl.core.errors import SimulationError

    name, call, value = case
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        try:
            call(value)
        except (ParameterError, TypeError) as e:
            argument = name.split()[-1]
            assert argument in str(e) or "t_end" in str(e), str(e)
        except SimulationError:
            pass  # a valid request whose run leaves what a cab can do
