"""The command line's failure contract, through a real subprocess.

Every failure: the exit status (2, or 128 + the signal), exactly one stderr line starting
``error:``, no traceback, and ``--out`` exactly as it was (a snapshot of its contents,
before and after; files that existed keep their content). The temporary folders
(``.cabctl-tmp-*``, in the parent of ``--out``) are gone after every run.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import subprocess
import sys
import textwrap
import time
import warnings
from pathlib import Path

import pytest

from cabctl.cli import main
from cabctl.cli import output as cli_output
from cabctl.cli.commands import modes
from cabctl.cli.errors import UsageError
from cabctl.cli.interrupts import Interrupted, Signals
from cabctl.cli.output import TEMP_PREFIX, Output

#: What a failing command would have overwritten, and a file of the user's.
OLD_FILES = {"keep.txt": b"the user's file\n", "modes.json": b"old modes\n"}


def _default_sigint() -> None:
    """In the child: SIGINT as Python expects it, even if this run ignores it (a
    background job does), so that the child can be interrupted."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def run(*args, cwd=None, timeout=120, **kwargs) -> subprocess.CompletedProcess:
    kwargs.setdefault("stdout", subprocess.PIPE)
    return subprocess.run(
        [sys.executable, "-m", "cabctl", *map(str, args)],
        stderr=subprocess.PIPE,
        text=True,
        cwd=cwd,
        timeout=timeout,
        preexec_fn=_default_sigint,
        **kwargs,
    )


def snapshot(root: Path) -> dict:
    """Every entry below ``root`` (and ``root`` itself): relative path -> what it is."""
    if not os.path.lexists(root):
        return {}
    entries = {}
    for path in [root, *sorted(root.rglob("*"))]:
        rel = path.relative_to(root).as_posix()
        if path.is_symlink():
            entries[rel] = ("link", os.readlink(path))
        elif path.is_dir():
            entries[rel] = ("dir",)
        elif path.is_file():
            entries[rel] = ("file", path.read_bytes())
        else:
            entries[rel] = ("special",)
    return entries


def temporaries(parent: Path) -> list[str]:
    return sorted(p.name for p in parent.iterdir() if p.name.startswith(TEMP_PREFIX))


def assert_one_error(res, status: int = 2, match: str | None = None) -> str:
    """One ``error:`` line, no traceback, the status; returns the line."""
    assert "Traceback" not in res.stderr, res.stderr
    lines = res.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), res.stderr
    assert res.stderr.endswith("\n")
    assert res.returncode == status, (res.returncode, res.stderr)
    if match is not None:
        assert re.search(match, lines[0]), lines[0]
    return lines[0]


@pytest.fixture
def out(tmp_path) -> Path:
    """An existing ``--out`` folder with a file of the user's and one a command writes."""
    folder = tmp_path / "work" / "D"
    folder.mkdir(parents=True)
    for name, data in OLD_FILES.items():
        (folder / name).write_bytes(data)
    return folder


def check_failure(args, out: Path, status=2, match=None, **kwargs) -> str:
    """Run ``args`` with ``--out out``; one error line, ``out`` and its parent unchanged."""
    before, parent = snapshot(out), snapshot(out.parent)
    res = run(*args, "--out", out, **kwargs)
    line = assert_one_error(res, status, match)
    assert snapshot(out) == before
    assert snapshot(out.parent) == parent  # no temporary folder left either
    return line


# ------------------------------------------------------------- 1. no traceback, ever
def _nested_arrays(depth: int) -> str:
    return "mass = " + "[" * depth + "]" * depth + "\n"


#: Parameter files that used to end in a traceback, and what the message must say.
TRACEBACK_FILES = {
    "effective area 1e300": (
        "[mounts.front_left.spring]\neffective_area = 1e300\n",
        r"mounts\.front_left\.spring\.effective_area = 1e\+300 \[m\^2\]: must be between",
    ),
    "volume 1e300": (
        "[mounts.rear_right.spring]\nvolume = 1e300\n",
        r"mounts\.rear_right\.spring\.volume = 1e\+300 \[m\^3\]: must be between",
    ),
    "arrays nested 1000 deep": (_nested_arrays(1000), r"nested more than 8 levels deep"),
    "arrays nested 20 deep": (_nested_arrays(20), r"nested more than 8 levels deep"),
    "tables nested 300 deep": (
        "[" + ".".join(["a"] * 300) + "]\nx = 1\n",
        r"nested more than 8 levels deep",
    ),
    "inline tables nested 1000 deep": (
        "x = " + "{a = " * 1000 + "1" + "}" * 1000 + "\n",
        r"nested more than 8 levels deep",
    ),
    "integer of 5000 digits": ("mass = " + "1" * 5000 + "\n", r"invalid TOML"),
    "integer beyond the float range": (
        "mass = " + "9" * 400 + "\n",
        r"mass = 9+\.\.\.9+ \[kg\]: must be between 10 kg and 20000 kg",
    ),
    "a key of 100 kB": ("k" * 100_000 + " = 1\n", r"unknown key 'k+\.\.\.k+'"),
    "an array of 100000 numbers": (
        "seat = [" + ", ".join(["1.0"] * 100_000) + "]\n",
        r"seat = \[1\.0, .*\.\.\.\]: expected 3 numbers \[m\], got 100000",
    ),
}


@pytest.mark.parametrize(("text", "match"), TRACEBACK_FILES.values(), ids=TRACEBACK_FILES.keys())
def test_parameter_files_that_used_to_raise(tmp_path, out, text, match):
    path = tmp_path / "cab.toml"
    path.write_text(text, encoding="utf-8")
    line = check_failure(["modes", "--params", path], out, match=match)
    assert str(path) in line  # the file is named
    assert len(line) < 600  # a readable line, whatever the file holds


def test_broken_stdout_leaves_out_unwritten(out):
    """``> /dev/full``: the result cannot be written, so --out is not either."""
    before = snapshot(out)
    with open("/dev/full", "w") as full:
        res = run("modes", "--json", "--out", out, stdout=full)
    assert_one_error(res, match=r"^error: cannot write to stdout: No space left on device")
    assert snapshot(out) == before
    assert temporaries(out.parent) == []


def test_closed_pipe_leaves_out_unwritten(out):
    before = snapshot(out)
    proc = subprocess.Popen(
        [sys.executable, "-m", "cabctl", "poles", "--json", "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=_default_sigint,
    )
    proc.stdout.close()  # the reader went away before the result came
    _, err = proc.communicate(timeout=120)
    res = subprocess.CompletedProcess(proc.args, proc.returncode, "", err)
    assert_one_error(res, match=r"^error: cannot write to stdout: Broken pipe")
    assert snapshot(out) == before
    assert temporaries(out.parent) == []


def test_closed_stdout(out):
    before = snapshot(out)
    res = subprocess.run(
        [sys.executable, "-m", "cabctl", "modes", "--out", str(out)],
        stderr=subprocess.PIPE,
        text=True,
        timeout=120,
        preexec_fn=lambda: os.close(1),
    )
    assert_one_error(res, match=r"^error: cannot write to stdout: it is closed")
    assert snapshot(out) == before


def test_help_to_a_full_stdout():
    with open("/dev/full", "w") as full:
        res = run("modes", "--help", stdout=full)
    assert_one_error(res, match=r"cannot write to stdout")


def test_unexpected_exception_is_one_internal_error_line(tmp_path, out):
    """The last resort: any exception of a command, one line naming its type."""
    code = (
        "import sys\n"
        "import cabctl.cli\n"
        "import cabctl.cli.commands.modes as modes\n"
        "def boom(args, out):\n"
        "    out.text('modes.json', 'half')\n"
        "    raise ZeroDivisionError('float division\\nby zero')\n"
        "modes.cmd_modes = boom\n"
        f"sys.exit(cabctl.cli.main(['modes', '--out', {str(out)!r}]))\n"
    )
    before = snapshot(out.parent)
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert_one_error(
        res,
        match=r"^error: internal error: ZeroDivisionError: float division by zero "
        r"\(please report\)$",
    )
    assert snapshot(out.parent) == before


# ---------------------------------------------------------------- 2. half-written
@pytest.mark.slow
def test_destination_that_is_a_directory(out):
    """The tester's case: D/simulation.npz is a folder; nothing at all may be moved."""
    (out / "simulation.npz" / "simulation.npz").mkdir(parents=True)
    (out / "simulation.json").write_bytes(b"old summary\n")
    line = check_failure(
        ["simulate", "--t-end", "0.2"], out, match=r"simulation\.npz' is a directory"
    )
    assert "--out" in line
    assert not (out / "simulation.png").exists()
    assert (out / "simulation.json").read_bytes() == b"old summary\n"


@pytest.mark.parametrize(
    ("setup", "target", "match"),
    [
        (lambda d: (d.parent / "file").write_text("x"), "file", r"exists and is not a directory"),
        (lambda d: (d.parent / "file").write_text("x"), "file/sub", r"is not a directory"),
        (lambda d: None, "D/modes.json/sub", r"is not a directory"),
    ],
    ids=["out is a file", "out below a file", "out below one of out's files"],
)
def test_out_that_cannot_be_a_folder(out, setup, target, match):
    setup(out)
    parent = snapshot(out.parent)
    res = run("modes", "--out", out.parent / target)
    assert_one_error(res, match=match)
    assert snapshot(out.parent) == parent


def test_success_replaces_old_files_and_keeps_the_others(out):
    res = run("modes", "--out", out)
    assert res.returncode == 0, res.stderr
    assert (out / "keep.txt").read_bytes() == OLD_FILES["keep.txt"]
    assert (out / "modes.json").read_bytes().startswith(b"{")
    assert temporaries(out.parent) == []
    assert f"wrote {out / 'modes.json'}" in res.stdout


def test_new_out_with_missing_parents(tmp_path):
    target = tmp_path / "a" / "b" / "c"
    res = run("modes", "--out", target)
    assert res.returncode == 0, res.stderr
    assert sorted(p.name for p in target.iterdir()) == ["modes.json"]
    assert temporaries(tmp_path) == []


class _Fails:
    """Stands in for ``cabctl.cli.output._place``: the ``n``-th move fails (or records a
    signal)."""

    def __init__(self, n: int, error: BaseException | None = None, signals=None):
        self.n, self.error, self.signals, self.calls = n, error, signals, 0
        self.real = cli_output._place

    def __call__(self, source, dest):
        self.calls += 1
        if self.calls == self.n:
            if self.signals is not None:  # a signal arrives during the commit
                self.signals.pending = signal.SIGTERM
            else:
                raise self.error
        self.real(source, dest)


def _staged(tmp_path, target):
    output = Output(str(target))
    for name in ("a.json", "modes.json", "c.json"):
        output.text(name, f"new {name}\n")
    return output


@pytest.mark.parametrize("links", [True, False], ids=["hard links", "copies"])
def test_commit_failure_restores_every_file(tmp_path, out, monkeypatch, links):
    """The second move fails: the first file gets its old content back, new ones go
    (old files kept as hard links, or as copies where links fail)."""
    if not links:
        monkeypatch.setattr(os, "link", _no_links)
    (out / "a.json").write_bytes(b"old a\n")
    before = snapshot(out)
    output = _staged(tmp_path, out)
    monkeypatch.setattr(cli_output, "_place", _Fails(2, OSError(28, "No space left on device")))
    with pytest.raises(UsageError, match=r"cannot write modes\.json: No space left.*as it was"):
        output.commit()
    output.close()
    assert snapshot(out) == before
    assert temporaries(out.parent) == []


def _no_links(*args, **kwargs):
    raise OSError(1, "Operation not permitted")


def test_move_across_filesystems(tmp_path, out, monkeypatch):
    """Staged elsewhere (a read-only --out parent): EXDEV, then a copy next to the
    destination and a rename, so each file still appears at once."""
    real, calls = os.replace, []

    def replace(source, dest):
        calls.append((Path(source), Path(dest)))
        if len(calls) == 1:
            raise OSError(18, "Invalid cross-device link")
        real(source, dest)

    output = _staged(tmp_path, out)
    monkeypatch.setattr(os, "replace", replace)
    output.commit()
    output.close()
    assert (out / "modes.json").read_text() == "new modes.json\n"
    assert calls[1][0].parent == out and calls[1][0].name.startswith(TEMP_PREFIX)
    assert not [p for p in out.iterdir() if p.name.startswith(TEMP_PREFIX)]


def test_commit_failure_removes_the_folders_it_made(tmp_path, monkeypatch):
    target = tmp_path / "new" / "deeper"
    output = _staged(tmp_path, target)
    monkeypatch.setattr(cli_output, "_place", _Fails(3, OSError(13, "Permission denied")))
    with pytest.raises(UsageError, match="Permission denied"):
        output.commit()
    output.close()
    assert sorted(p.name for p in tmp_path.iterdir()) == []


def test_signal_during_commit_rolls_it_back(tmp_path, out, monkeypatch):
    before = snapshot(out)
    output = _staged(tmp_path, out)
    signals = Signals()
    monkeypatch.setattr(cli_output, "_place", _Fails(2, signals=signals))
    with pytest.raises(Interrupted):
        output.commit(signals)
    output.close()
    assert snapshot(out) == before


def test_commit_checks_every_destination_first(tmp_path, out):
    (out / "c.json").mkdir()
    before = snapshot(out)
    output = _staged(tmp_path, out)
    with pytest.raises(UsageError, match=r"c\.json' is a directory"):
        output.commit()
    output.close()
    assert snapshot(out) == before


def test_temporary_folder_is_inside_the_out_parent(tmp_path, out):
    output = Output(str(out))
    try:
        assert output.path("x").parent.parent == out.parent
        assert output.path("x").parent.name.startswith(TEMP_PREFIX)
    finally:
        output.close()
    assert temporaries(out.parent) == []


# ------------------------------------------------------------ 3. nonsense parameters
NONSENSE = {
    "mass 1e300": ("mass = 1e300", r"mass = 1e\+300 \[kg\]: must be between 10 kg and 20000 kg"),
    "mass 1e-300": ("mass = 1e-300", r"mass = 1e-300 \[kg\]: must be between 10 kg"),
    "gravity 1e300": ("gravity = 1e300", r"gravity = 1e\+300 \[m/s\^2\]: must be 0 or between"),
    "gravity 1e-300": ("gravity = 1e-300", r"gravity = 1e-300 \[m/s\^2\]: must be 0 or between"),
    "inertia 1e300": (
        "inertia = [[1e300, 0, 0], [0, 1e300, 0], [0, 0, 1e300]]",
        r"inertia\[0\]\[0\] = 1e\+300 \[kg m\^2\]: must be between",
    ),
    "inertia 1e-300": (
        "inertia = [[1e-300, 0, 0], [0, 1e-300, 0], [0, 0, 1e-300]]",
        r"inertia\[0\]\[0\] = 1e-300 \[kg m\^2\]: must be between",
    ),
    "position 1e300": (
        "[mounts.front_left]\nposition = [1e300, 0.6, -1.0]",
        r"mounts\.front_left\.position\[0\] = 1e\+300 \[m\]: its magnitude must be",
    ),
    "length 1e-300": (
        "[mounts.rear_left]\nlength = 1e-300",
        r"mounts\.rear_left\.length = 1e-300 \[m\]: must be between 0\.02 m and 2 m",
    ),
    "stop clearance 1e300": (
        "[mounts.rear_left.bump_stop]\nclearance = 1e300",
        r"mounts\.rear_left\.bump_stop\.clearance = 1e\+300 \[m\]: must be between",
    ),
    "old stroke_limit key": (
        "[mounts.rear_left]\nstroke_limit = 0.035",
        r"mounts\.rear_left\.stroke_limit: replaced by the end-stop tables "
        r"\[mounts\.rear_left\.bump_stop\] and \[mounts\.rear_left\.rebound_stop\]",
    ),
    "damping 1e300": (
        "[mounts.front_right]\ndamping = 1e300",
        r"mounts\.front_right\.damping = 1e\+300 \[N s/m\]: must be 0 or between",
    ),
    "bushing stiffness 1e-300": (
        "[mounts.front_right]\nbushing_stiffness = 1e-300",
        r"mounts\.front_right\.bushing_stiffness = 1e-300 \[N/m\]: must be between",
    ),
    "ambient pressure 1e300": (
        "[mounts.front_left.spring]\nambient_pressure = 1e300",
        r"spring\.ambient_pressure = 1e\+300 \[Pa\]: must be between",
    ),
    "linear stiffness 1e300": (
        '[mounts.front_left.spring]\nkind = "linear"\nstiffness = 1e300',
        r"spring\.stiffness = 1e\+300 \[N/m\]: must be between",
    ),
    "bellow solid inside its stroke": (
        "[mounts.front_left.spring]\nvolume = 1e-4",
        r"mounts\.front_left: the air bellow goes solid before the bump stop: .*"
        r"10\.53 mm of bump, before the bump stop at bump_stop\.clearance = 35 mm",
    ),
    "cab that tips over": (
        "\n".join(
            f"[mounts.{m}]\nbushing_stiffness = 1000.0"
            for m in ("front_left", "front_right", "rear_left", "rear_right")
        ),
        r"error: the cab cannot stand at its design pose: .* negative in lateral",
    ),
}


@pytest.mark.parametrize(("text", "match"), NONSENSE.values(), ids=NONSENSE.keys())
def test_nonsense_parameters(tmp_path, out, text, match):
    path = tmp_path / "cab.toml"
    path.write_text(text + "\n", encoding="utf-8")
    check_failure(["modes", "--json", "--params", path], out, match=match)


@pytest.mark.parametrize(
    ("args", "match"),
    [
        (["simulate", "--t-end", "1e300"], r"--t-end = 1e\+300 \[s\]: must be between"),
        (["simulate", "--t-end", "1e-300"], r"--t-end = 1e-300 \[s\]: must be between"),
        (["simulate", "--damping", "1e300"], r"--damping = 1e\+300 \[N s/m\]: must be 0 or"),
        (["simulate", "--x0", "theta=1e300"], r"x0\.theta = 1e\+300 \[rad\]: roll beyond"),
        (["bode", "--fmin", "1e-300"], r"--fmin = 1e-300 \[Hz\]: must be between"),
        (["locus", "--steps", "100000000"], r"--steps = 100000000 \[-\]: must be between 2"),
        (["ratios", "--speed", "1e300", "--wavelength", "5"], r"--speed = 1e\+300 \[km/h\]"),
        # a point's time grows as its period: a microhertz chart was hours of work
        (
            ["stability", "--f-span", "1e-6:2e-6", "--grid", "2x2", "--dry-run"],
            r"--f-span = '1e-6:2e-6' \[Hz\]: 1e-06 Hz is not between 0\.001 Hz and 1000 Hz",
        ),
        (
            ["stability", "--a-span", "0.01:1e9", "--dry-run"],
            r"--a-span = '0\.01:1e9' \[m\]: 1e\+09 m is not between 1e-06 m and 0\.5 m",
        ),
        (["frequency-response", "--f-span", "0.3:1e9"], r"--f-span = '0\.3:1e9' \[Hz\]: 1e\+09"),
    ],
    ids=lambda v: " ".join(v) if isinstance(v, list) else None,
)
def test_nonsense_options(out, args, match):
    check_failure(args, out, match=match)


@pytest.mark.parametrize(
    ("args", "match"),
    [
        (["simulate", "--x0", "theta=0.01", "--x0", "theta=0.02"], r"theta given twice"),
        (
            [
                "classify",
                "--excitation",
                "sine:amplitude=0.001,frequency=1",
                "--x0",
                "z=0.001",
                "--x0",
                "z=0.002",
            ],
            r"--x0 'z=0.002': z given twice",
        ),
        (
            [
                "classify",
                "x.csv",
                "--threshold",
                "beating_ratio=0.2",
                "--threshold",
                "beating_ratio=0.3",
            ],
            r"--threshold 'beating_ratio=0.3': beating_ratio given twice",
        ),
        (
            ["simulate", "--sensors", "default:seed=1,seed=2"],
            r"'default:seed=1,seed=2': seed given",
        ),
        (["simulate", "--sensors", "ideal", "--estimator", "kalman"], r"^error: --estimator: give"),
        (["params", "--template", "--params", "cab.toml"], r"--template and --params 'cab\.toml'"),
        (
            ["suppress", "--law", "skyhook=passive_hard", "--law", "defaults", "--road", "none"],
            r"--law skyhook: 'skyhook' names one of the default laws .* yours is another law",
        ),
        (
            ["suppress", "--law", "defaults", "--law", "passive_soft=passive_hard"],
            r"--law passive_soft: 'passive_soft' names one of the default laws",
        ),
        (
            ["suppress", "--excitation", "random_road", "--scenario", "roll_resonance"],
            r"--excitation and --scenario or --road: the --excitation cases replace",
        ),
        (["suppress", "--excitation", "random_road", "--road", "random_road"], r"--excitation and"),
        (["ratios", "--truck", ""], r"--truck = '': expected a built-in truck"),
        (["modes", "--truck", ""], r"--truck = '': expected a built-in truck"),
        (["bode", "--truck", ""], r"--truck = '': expected a built-in truck"),
        (["study", "jump", "--list"], r"--list lists the studies: NAME would do nothing"),
        (["study", "--list", "--quick"], r"--list lists the studies: --quick would do nothing"),
        (
            ["frequency-response", "--amplitude", "0.01,0.02,0.01"],
            r"0\.01 m is given more than once",
        ),
    ],
    ids=lambda v: " ".join(v) if isinstance(v, list) else None,
)
def test_repeated_and_contradicting_options(out, args, match):
    """What a user gave twice, or an option the others make void, is refused, not dropped."""
    check_failure(args, out, match=match)


def test_a_default_law_given_beside_defaults_as_itself_is_no_clash(tmp_path):
    """``--law passive_soft --law defaults``: the law named as a default law is that default
    law, so the six laws run; ``--road none`` beside ``--excitation`` only says "no road"."""
    res = run(
        "suppress", "--law", "passive_soft", "--law", "defaults", "--excitation",
        "sine:amplitude=0.001,frequency=1", "--road", "none", "--t-end", "0.05", "--json",
        "--out", tmp_path / "out",
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    doc = json.loads(res.stdout)
    assert len(next(iter(doc["cases"].values()))["labels"]) == 6


@pytest.mark.parametrize(
    ("args", "match"),
    [
        (
            ["tune", "skyhook", "--per-axle", "--method", "brent"],
            r"method = 'brent': tunes one parameter, here 2",
        ),
        (["tune", "skyhook", "--method", "brent", "--points", "2"], r"'brent' needs at least 3"),
        (
            ["tune", "passive", "--roll-limit", "0.01"],
            r"roll_limit_rad = 0\.01 \[rad\]: .* this law's damping is constant",
        ),
        (
            ["tune", "skyhook", "--no-stability", "--roll-limit", "0.01"],
            r"roll_limit_rad = 0\.01 \[rad\]: .* stability is not judged",
        ),
        (["tune", "skyhook", "--method", "grid", "--rounds", "3"], r"'grid' has no refinement"),
        (["sweep", "spec.toml", "--threads", "--cluster", "local"], r"exclude each other"),
        (["sweep", "spec.toml", "--cluster", "scheduler:8786"], r"cluster = 'scheduler:8786'"),
    ],
    ids=lambda v: " ".join(v) if isinstance(v, list) else None,
)
def test_a_dry_run_checks_what_the_run_would_refuse(tmp_path, out, args, match):
    (tmp_path / "spec.toml").write_text('[laws]\np = "passive"\n')
    check_failure([*args, "--dry-run"], out, match=match, cwd=tmp_path)


def test_a_sweeps_dry_run_checks_the_folders_store(tmp_path):
    """The dry run refuses what the run would refuse of the runs already in ``--out``: a
    metric they lack, or a law redefined under its name; it leaves the store as it was."""
    spec = tmp_path / "spec.toml"
    metrics = 'metrics = ["seat_weighted_rms_m_s2"]\n'
    laws = '[laws]\np = "passive"\n'
    spec.write_text(f"[base]\nt_end = 0.1\n{metrics}{laws}")
    store = tmp_path / "study"
    res = run("sweep", spec, "--out", store, "--workers", "1", "--quiet")
    assert res.returncode == 0, res.stderr
    more = 'metrics = ["seat_weighted_rms_m_s2", "max_mount_stroke_m"]\n'
    spec.write_text(f"[base]\nt_end = 0.1\n{more}{laws}")
    before = snapshot(store)
    res = run("sweep", spec, "--out", store, "--dry-run")
    assert_one_error(res, 2, r"1 of the runs this spec would reuse have no max_mount_stroke_m")
    spec.write_text(f'[base]\nt_end = 0.1\n{metrics}[laws]\np = "passive_hard"\n')
    res = run("sweep", spec, "--out", store, "--dry-run")
    assert_one_error(res, 2, r"its runs of law p are of 'passive'")
    assert snapshot(store) == before


def test_the_template_is_written_to_out(tmp_path):
    res = run("params", "--template", "--out", tmp_path / "D")
    assert res.returncode == 0, res.stderr
    assert (tmp_path / "D" / "params.toml").read_text() == res.stdout.split("\nwrote ")[0] + "\n"


# --------------------------------------------------------------- 4. paths and files
@pytest.mark.parametrize(
    ("args", "match"),
    [
        (["modes", "--out="], r"^error: --out: empty path$"),
        (["modes", "--params="], r"^error: --params: empty path$"),
        (["modes", "--out", ""], r"^error: --out: empty path$"),
        (["modes", "--params", ""], r"^error: --params: empty path$"),
    ],
)
def test_empty_paths(tmp_path, args, match):
    before = snapshot(tmp_path)
    res = run(*args, cwd=tmp_path)
    assert_one_error(res, match=match)
    assert snapshot(tmp_path) == before


def _fifo(tmp_path) -> Path:
    path = tmp_path / "fifo.toml"
    os.mkfifo(path)
    return path


def _big(tmp_path) -> Path:
    path = tmp_path / "big.toml"
    path.write_text("# " + "x" * (1 << 20) + "\nmass = 1300.0\n")
    return path


def _latin1(tmp_path) -> Path:
    path = tmp_path / "latin1.toml"
    path.write_bytes('name = "Kabine \xe4"\n'.encode("latin-1"))
    return path


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda t: Path("/dev/zero"), r"'/dev/zero': not a regular file \(a device\)"),
        (_fifo, r"fifo\.toml': not a regular file \(a FIFO\)"),
        (lambda t: t, r"not a regular file \(a directory\)"),
        (_big, r"big\.toml': larger than 1 MiB"),
        (_latin1, r"latin1\.toml': not UTF-8 text \(byte 0xe4 at offset 15\)"),
        (lambda t: t / "missing.toml", r"missing\.toml': No such file or directory"),
    ],
    ids=["dev-zero", "fifo", "directory", "over 1 MiB", "not utf-8", "missing"],
)
def test_parameter_files_that_are_not_parameter_files(tmp_path, out, make, match):
    path = make(tmp_path)
    check_failure(["modes", "--params", path], out, match=r"cannot read parameter file .*" + match)


# ------------------------------------------------------------------- interrupts
#: How long a phase of a run may take to be reached on two busy cores [s]: a generous
#: deadline, not a timing the test depends on (it waits for what it can see).
DEADLINE = 240.0

#: The bit of SIGTERM in /proc/PID/status's SigCgt mask: set once cabctl's handlers are in
#: (Python itself catches SIGINT only).
_SIGTERM_CAUGHT = 1 << (signal.SIGTERM - 1)

#: A run long enough never to end before its signal: 10 min of road (seconds of work).
ROAD = "road:class=C,speed_kmh=60,seed=1"


def _status(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/status").read_text()
    except (FileNotFoundError, ProcessLookupError):
        return ""


def handlers_installed(proc) -> bool:
    """Whether cabctl's signal handlers are in (SIGTERM caught, per /proc)."""
    found = re.search(r"^SigCgt:\s*([0-9a-f]+)", _status(proc.pid), re.M)
    return bool(found and int(found.group(1), 16) & _SIGTERM_CAUGHT)


def mapped(proc, text: str) -> bool:
    """Whether a file whose path contains ``text`` is mapped into the process (a loaded
    extension module or compiled library)."""
    try:
        return text in Path(f"/proc/{proc.pid}/maps").read_text()
    except (FileNotFoundError, ProcessLookupError):
        return False


def _staged_files(parent: Path) -> list[Path]:
    return [f for t in parent.glob(TEMP_PREFIX + "*") for f in t.iterdir()]


#: The phases of a run, each the observable state the test waits for before it signals:
#: the handlers in (then the command line's imports and the parsing follow); numpy loaded
#: (the command's own imports: numpy, CasADi, python-control, matplotlib); a build in an
#: empty cache (the compiler runs); the compiled library of a warm cache mapped (the run);
#: a first output file staged (the figure and the histories being written).
PHASES = {
    "parsing": lambda proc, cache, out: handlers_installed(proc),
    "imports": lambda proc, cache, out: mapped(proc, "numpy"),
    "compile": lambda proc, cache, out: any(cache.glob("*.tmp")),
    "run": lambda proc, cache, out: mapped(proc, str(cache)),
    "outputs": lambda proc, cache, out: bool(_staged_files(out.parent)),
}


def start_cabctl(argv, cache: Path) -> subprocess.Popen:
    """``python -m cabctl ARGV`` with ``cache`` as its CABCTL_CACHE, SIGINT as a terminal
    delivers it."""
    return subprocess.Popen(
        [sys.executable, "-m", "cabctl", *map(str, argv)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "CABCTL_CACHE": str(cache)},
        preexec_fn=_default_sigint,
    )


def wait_for(proc, condition, what: str) -> None:
    """Poll ``condition()`` every 5 ms until it holds; fail if the process ends first or
    :data:`DEADLINE` passes."""
    deadline = time.monotonic() + DEADLINE
    while not condition():
        if proc.poll() is not None:
            _, err = proc.communicate()
            pytest.fail(f"the run ended ({proc.returncode}) before {what}: {err[-2000:]}")
        assert time.monotonic() < deadline, f"{what}: not within {DEADLINE:g} s"
        time.sleep(0.005)


def interrupt_at(phase: str, sig, out: Path, cache: Path, delay: float = 0.0):
    """Run a long ``cabctl simulate --out out``, wait for ``phase`` (:data:`PHASES`), then
    ``delay`` more seconds, send ``sig``; the finished process."""
    t_end = "20" if phase == "outputs" else "600"  # outputs: the run must reach them
    argv = ["simulate", "--excitation", ROAD, "--t-end", t_end, "--record-every", "100"]
    proc = start_cabctl([*argv, "--out", out], cache)
    try:
        wait_for(proc, lambda: PHASES[phase](proc, cache, out), phase)
        if delay:
            time.sleep(delay)
        proc.send_signal(sig)
        stdout, stderr = proc.communicate(timeout=DEADLINE)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    return subprocess.CompletedProcess(proc.args, proc.returncode, stdout, stderr)


def assert_interrupted(res, sig, out: Path, before: dict, cache: Path) -> None:
    """One ``error: interrupted`` line, 128 + the signal, nothing on stdout, ``--out`` and
    its parent as they were (``before``: no temporaries), and the cache holds whole entries
    only (a library with its sidecar, no build left over)."""
    assert_one_error(res, 128 + sig, match=r"^error: interrupted$")
    assert res.stdout == ""
    assert snapshot(out.parent) == before  # --out as it was, no temporary folder left
    if cache.exists():
        assert not list(cache.glob("*.tmp")), sorted(cache.iterdir())
        libraries = {p.stem for p in cache.glob("*.so")}
        assert libraries == {p.stem for p in cache.glob("*.json")}, sorted(cache.iterdir())


@pytest.fixture(scope="module")
def warm_cache(tmp_path_factory) -> Path:
    """A cache holding the libraries ``cabctl simulate`` of :data:`ROAD` needs."""
    cache = tmp_path_factory.mktemp("warm") / "cache"
    argv = ["simulate", "--excitation", ROAD, "--t-end", "1", "--quiet"]
    proc = start_cabctl(argv, cache)
    _, err = proc.communicate(timeout=DEADLINE)
    assert proc.returncode == 0, err
    return cache


SIGNALS = [signal.SIGINT, signal.SIGTERM]


@pytest.mark.parametrize("sig", SIGNALS, ids=["SIGINT", "SIGTERM"])
@pytest.mark.parametrize("phase", ["parsing", "imports", "compile"])
def test_an_interrupt_before_the_run_is_one_line(tmp_path, out, phase, sig):
    """SIGINT or SIGTERM as the command line loads, as the command imports its libraries,
    as it compiles into an empty cache: status 128 + the signal, the one line, nothing
    written, no build left in the cache."""
    cache, before = tmp_path / "cache", snapshot(out.parent)
    res = interrupt_at(phase, sig, out, cache)
    assert_interrupted(res, sig, out, before, cache)


@pytest.mark.slow
@pytest.mark.parametrize("sig", SIGNALS, ids=["SIGINT", "SIGTERM"])
@pytest.mark.parametrize("phase", ["run", "outputs"])
def test_an_interrupt_in_the_run_or_its_outputs_is_one_line(tmp_path, out, warm_cache, phase, sig):
    """The same while the compiled run goes and while its files are written."""
    cache, before = tmp_path / "cache", snapshot(out.parent)
    shutil.copytree(warm_cache, cache)
    res = interrupt_at(phase, sig, out, cache)
    assert_interrupted(res, sig, out, before, cache)


def test_the_handlers_are_in_before_the_command_line_loads():
    """``cabctl.cli`` loads nothing of the command line; ``console`` installs the handlers
    before ``cabctl.cli.app`` is imported (seen by an import hook) and leaves the signals
    ignored for the exit, so a signal from the first line of cabctl's own code on is
    caught (only the interpreter's start, before it, is Python's)."""
    code = textwrap.dedent(
        """
        import contextlib, io, signal, sys
        before = set(sys.modules)
        import cabctl.cli
        new = sorted(m for m in set(sys.modules) - before if m.startswith("cabctl"))
        assert new == ["cabctl", "cabctl.cli", "cabctl.core", "cabctl.core.errors",
                       "cabctl.core.lazy"], new
        seen = {}
        class Spy:
            def find_spec(self, name, path=None, target=None):
                if name == "cabctl.cli.app":
                    seen.update({s.name: signal.getsignal(s) for s in
                                 (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)})
        sys.meta_path.insert(0, Spy())
        sys.argv = ["cabctl", "--help"]
        with contextlib.redirect_stdout(io.StringIO()):
            assert cabctl.cli.console() == 0
        from cabctl.cli.interrupts import Signals
        assert {type(getattr(h, "__self__", None)) for h in seen.values()} == {Signals}, seen
        assert signal.getsignal(signal.SIGTERM) == signal.SIG_IGN
        assert signal.getsignal(signal.SIGINT) == signal.SIG_IGN
        """
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120)


# ----------------------------------------------------------------- in-process main
def test_main_restores_the_signal_handlers(capsys):
    before = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    assert main(["modes", "--params="]) == 2
    assert {s: signal.getsignal(s) for s in before} == before
    assert capsys.readouterr().err == "error: --params: empty path\n"


@pytest.mark.parametrize(
    ("exc", "status", "line"),
    [
        (KeyboardInterrupt(), 130, "error: interrupted"),
        (Interrupted(signal.SIGTERM), 143, "error: interrupted"),
        (MemoryError(), 2, "error: out of memory"),
        (RecursionError("maximum recursion depth exceeded"), 2, "error: internal error: "),
        (KeyError("lambda7"), 2, "error: internal error: KeyError: 'lambda7' (please report)"),
        (OSError(28, "No space left on device", "/x/y.png"), 2, "error: /x/y.png: No space"),
    ],
    ids=lambda v: type(v).__name__ if isinstance(v, BaseException) else None,
)
def test_main_turns_every_exception_into_one_line(monkeypatch, capsys, tmp_path, exc, status, line):
    def command(args, out):
        out.text("modes.json", "half")
        warnings.warn("dropped with the failure", RuntimeWarning, stacklevel=1)
        raise exc

    monkeypatch.setattr(modes, "cmd_modes", command)
    assert main(["modes", "--out", str(tmp_path / "D")]) == status
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err.count("\n") == 1 and captured.err.startswith(line), captured.err
    assert sorted(tmp_path.iterdir()) == []


def test_a_signal_whose_interrupt_a_library_swallowed_still_ends_the_run(
    monkeypatch, capsys, tmp_path
):
    """The handler raises once; code that catches what it raised (a library calling back
    into Python) cannot make the run succeed: no stdout, nothing in --out, 130."""

    def command(args, out):
        out.text("modes.json", "{}")
        try:
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(1.0)  # the handler runs here
        except KeyboardInterrupt:
            pass  # swallowed
        return {}, "done"

    monkeypatch.setattr(modes, "cmd_modes", command)
    assert main(["modes", "--out", str(tmp_path / "D")]) == 130
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err == "error: interrupted\n"
    assert sorted(tmp_path.iterdir()) == []


def test_warnings_of_a_successful_run_are_one_line_each(monkeypatch, capsys):
    def command(args, out):
        warnings.warn("slower\nthan usual", RuntimeWarning, stacklevel=1)
        return {}, "done"

    monkeypatch.setattr(modes, "cmd_modes", command)
    assert main(["modes"]) == 0
    captured = capsys.readouterr()
    assert captured.out == "done\n"
    assert captured.err == "warning: RuntimeWarning: slower than usual\n"
