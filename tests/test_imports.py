"""Every public module of both packages imports on its own, first, in a fresh interpreter
(a circular import shows only when a module is the first one loaded)."""

from __future__ import annotations

import importlib
import pkgutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[1]


def public_modules() -> list[str]:
    names = []
    for package in ("cabctl", "controllers"):
        names.append(package)
        for info in pkgutil.walk_packages([str(ROOT / package)], prefix=f"{package}."):
            if not any(part.startswith("_") for part in info.name.split(".")):
                names.append(info.name)
    return sorted(names)


def test_there_are_modules_to_import():
    names = public_modules()
    assert {"cabctl", "controllers", "controllers.protocol", "cabctl.sim.engine"} <= set(names)


@pytest.mark.slow
def test_each_public_module_imports_first_in_a_fresh_interpreter():
    """One interpreter per module, two at a time (the machine's cores)."""
    names = public_modules()
    failures = {}
    running: list[tuple[str, subprocess.Popen]] = []

    def reap(entry):
        name, proc = entry
        _, err = proc.communicate(timeout=120)
        if proc.returncode != 0:
            failures[name] = err.strip().splitlines()[-1] if err.strip() else proc.returncode

    for name in names:
        if len(running) >= 2:
            reap(running.pop(0))
        proc = subprocess.Popen(
            [sys.executable, "-c", f"import {name}"],
            cwd=ROOT,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
        )
        running.append((name, proc))
    for entry in running:
        reap(entry)
    assert not failures, failures


@pytest.mark.parametrize("first", ["controllers", "cabctl"])
@pytest.mark.slow
def test_both_orders_and_the_public_names(first):
    second = "cabctl" if first == "controllers" else "controllers"
    code = (
        f"import {first}, {second}\n"
        "import cabctl, controllers\n"
        "missing = [n for n in cabctl.__all__ if getattr(cabctl, n, None) is None]\n"
        "missing += [n for n in controllers.__all__ if getattr(controllers, n, None) is None]\n"
        "assert not missing, missing\n"
    )
    subprocess.run([sys.executable, "-c", code], cwd=ROOT, check=True, timeout=120)


#: The library contract other code relies on: module -> the names it must offer.
CONTRACT = {
    "cabctl": ("CabParams", "simulate", "sweep", "stability", "stability_chart", "tune"),
    "cabctl.linear": ("natural_frequencies", "subsystems", "state_space"),
    "cabctl.model": ("CabModel",),
    "cabctl.floquet": (
        "floquet_multipliers",
        "periodic_orbit",
        "continue_orbits",
        "stability",
        "stability_chart",
        "frequency_response",
    ),
    "controllers": ("ControlLaw", "check_law", "Passive", "SkyhookOnOff", "LyapunovTriggered"),
}


@pytest.mark.parametrize("module", CONTRACT)
def test_the_library_contract_names_import_from_where_it_says(module):
    imported = importlib.import_module(module)
    for name in CONTRACT[module]:
        assert callable(getattr(imported, name)), f"{module}.{name}"
        assert name in imported.__all__, f"{module}.__all__ lacks {name}"
