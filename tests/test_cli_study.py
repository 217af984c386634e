"""``cabctl study``: the repository's studies by name, their files through the output
transaction, and the error contract."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from cabctl.cli.commands.study import STUDIES_FOLDER, study_names


def run(*args, cwd=None):
    return subprocess.run(
        [sys.executable, "-m", "cabctl", "study", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=600,
    )


def test_the_studies_are_the_scripts_of_the_folder():
    scripts = sorted(p.stem for p in (Path(__file__).parents[1] / "studies").glob("*.py"))
    assert STUDIES_FOLDER == Path(__file__).resolve().parents[1] / "studies"
    assert study_names() == scripts
    res = run("--list", "--json")
    assert res.returncode == 0, res.stderr
    assert json.loads(res.stdout) == {"studies": scripts}


@pytest.mark.parametrize(
    ("args", "message"),
    [
        ([], "give a study NAME"),
        (["stabilty"], "study 'stabilty': unknown; did you mean 'stability'?"),
    ],
)
def test_study_bad_input(tmp_path, args, message):
    res = run(*args, "--out", str(tmp_path / "o"))
    assert res.returncode == 2 and res.stderr.startswith("error: ")
    assert res.stderr.count("\n") == 1 and message in res.stderr
    assert not (tmp_path / "o").exists()


@pytest.mark.slow
def test_study_quick_run_writes_the_scripts_files(tmp_path):
    """The command's JSON is the script's summary and --out holds exactly its files."""
    res = run("jump", "--quick", "--json", "--out", str(tmp_path / "o"))
    assert res.returncode == 0, res.stderr
    doc = json.loads(res.stdout)
    assert doc["study"] == "jump" and doc["quick"] is True
    assert sorted(p.name for p in (tmp_path / "o").iterdir()) == doc["files"]
    assert doc["summary"] == json.loads((tmp_path / "o" / "jump.json").read_text())
