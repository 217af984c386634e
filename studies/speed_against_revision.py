"""This checkout's speed against an earlier revision of cabctl, measured in the same run.

The machine's speed drifts (by up to 2.5x between days here, and by different factors for
compiled and interpreted work), so a speed-up is only meaningful against a baseline timed
alongside. This study exports ``--revision`` (default :data:`BASELINE`, the last revision
before runs in vector lanes) with ``git archive`` into a temporary folder and times the
same workloads on both trees, each in its own process, alternating baseline and checkout
``--pairs`` times:

- ``simulate``: one 10 s closed-loop on-off skyhook run under a torsion sine [ms];
- ``sweep``: 200 such runs, the skyhook gain varied, with :func:`cabctl.sim.batch.sweep`
  on 2 threads [runs/s];
- ``study``: the 400-design study of ``studies/benchmark_sweep.py`` with
  :func:`cabctl.design.study.run_study` on 2 processes [designs/s];
- ``chart``: the command line's 40 x 30 heave stability chart on 2 processes [s];
- ``orbit``: one periodic orbit with its multipliers at the parametric-roll point, from
  the state 10 periods into a simulation [ms].

Each tree runs the fastest path it offers (vector lanes where the checkout has them) with
its own compiled libraries (built before timing, in the same disk cache). Reports per
workload both trees' medians, the ratio of each pair (checkout over baseline, as a
speed-up) with its median and range, and the speed-up that each of the performance
budgets of ``docs/performance.md`` asks for, from the baseline's figure when that budget
was set. Writes ``speed_against_revision.json`` and ``speed_against_revision.png``.

Run: ``python studies/speed_against_revision.py [--revision REV] [--pairs N] [--quick]
[--out DIR]`` from a git checkout (``--quick``: small workloads against ``HEAD``).
"""

from __future__ import annotations

import argparse
import inspect
import json
import os
import shutil
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

ROOT = Path(__file__).resolve().parent.parent

#: The last revision before runs in vector lanes.
BASELINE = "65721fc"

#: Per workload: what is timed, its unit, whether more is faster, and the budget of
#: ``docs/performance.md`` with the baseline's own figure when it was set (None: "no slower").
WORKLOADS = {
    "simulate": ("one 10 s skyhook run", "ms", False, None),
    "sweep": ("10 s skyhook runs, sweep, 2 threads", "runs/s", True, (1000.0, 320.0)),
    "study": ("design study, 2 processes", "designs/s", True, (250.0, 73.0)),
    "chart": ("stability chart, 2 processes", "s", False, (25.0, 50.0)),
    "orbit": ("one Floquet orbit", "ms", False, (50.0, 62.0)),
}

#: Workload sizes: full, and ``--quick``.
SIZES = {
    False: {"runs": 200, "grid": (40, 30), "repeats": 7, "study_shape": (10, 4, 10)},
    True: {"runs": 8, "grid": (3, 2), "repeats": 2, "study_shape": (2, 2, 1)},
}


# ------------------------------------------------------------------------- the workloads
def _median_time(f, repeats: int) -> float:
    """The median wall time of ``repeats`` calls of ``f`` after one untimed call [s]."""
    f()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        f()
        times.append(time.perf_counter() - start)
    return float(np.median(times))


def _fastest(function) -> dict:
    """``lanes=True`` where ``function`` takes it (the revision has vector lanes)."""
    return {"lanes": True} if "lanes" in inspect.signature(function).parameters else {}


def run_workload(name: str, quick: bool, spec_path: str) -> float:
    """The figure of workload ``name`` (:data:`WORKLOADS`) on the cabctl this process
    imports, in the workload's unit."""
    from cabctl import CabParams
    from cabctl.excitation import Sine
    from controllers import SkyhookOnOff

    size = SIZES[quick]
    cab = CabParams.default()
    sine = Sine(amplitude_m=0.005, frequency_hz=0.9, pattern="torsion")
    if name == "simulate":
        from cabctl.sim.simulation import simulate

        law = SkyhookOnOff(k_sky=4000.0)
        return 1e3 * _median_time(lambda: simulate(cab, sine, law, t_end=10.0), 2 * size["repeats"])
    if name == "sweep":
        from cabctl.sim.batch import sweep

        laws = [SkyhookOnOff(k_sky=k) for k in np.linspace(1000.0, 8000.0, size["runs"])]
        seconds = _median_time(lambda: sweep(cab, sine, laws, **_fastest(sweep)), 3)
        return len(laws) / seconds
    if name == "study":
        from cabctl.design.study import run_study
        from cabctl.design.study_spec import load_spec

        spec = load_spec(spec_path)
        folder = Path(tempfile.mkdtemp(prefix="cabctl-speed-study-"))

        def study():
            shutil.rmtree(folder / "store", ignore_errors=True)
            how = {"mode": "processes", "workers": 2, "progress": False}
            run_study(spec, folder / "store", **how, **_fastest(run_study))

        try:
            return len(spec.runs()) / _median_time(study, 2)
        finally:
            shutil.rmtree(folder, ignore_errors=True)
    if name == "chart":
        from cabctl.floquet import stability_chart

        nf, na = size["grid"]
        f, a = np.linspace(0.3, 3.0, nf), np.linspace(0.005, 0.04, na)
        options = {"workers": 2, **_fastest(stability_chart)}
        stability_chart(cab, "heave", f[:2], a[:1], "soft", **options)  # libraries built
        start = time.perf_counter()
        stability_chart(cab, "heave", f, a, "soft", **options)
        return time.perf_counter() - start
    if name == "orbit":
        from cabctl.design.scenarios import scenario
        from cabctl.floquet import stability

        sine = scenario("parametric_roll", cab).excitation
        return 1e3 * _median_time(
            lambda: stability(cab, sine, "soft", settle_periods=10), 1 + size["repeats"]
        )
    raise ValueError(f"workload = {name!r}: expected one of {', '.join(WORKLOADS)}")


# ---------------------------------------------------------------------------- the driver
def export(revision: str, folder: Path) -> str:
    """``revision``'s files exported into ``folder`` (``git archive``); its full hash."""
    git = ["git", "-C", str(ROOT)]
    found = subprocess.run(
        [*git, "rev-parse", "--verify", "--quiet", f"{revision}^{{commit}}"],
        capture_output=True,
        text=True,
    )
    if found.returncode != 0:
        raise SystemExit(
            f"error: revision = {revision!r}: not a commit of the git checkout at {ROOT}"
        )
    commit = found.stdout.strip()
    archive = subprocess.run([*git, "archive", commit], capture_output=True, check=True)
    subprocess.run(["tar", "-x", "-C", str(folder)], input=archive.stdout, check=True)
    return commit


def timed_in_process(tree: Path, name: str, quick: bool, spec_path: Path) -> float:
    """:func:`run_workload` in a new process that imports cabctl from ``tree``."""
    env = {**os.environ, "PYTHONPATH": str(tree)}
    command = [
        sys.executable,
        str(Path(__file__).resolve()),
        "--workload",
        name,
        "--tree",
        str(tree),
        "--spec",
        str(spec_path),
        *(["--quick"] if quick else []),
    ]
    done = subprocess.run(command, env=env, cwd=tempfile.gettempdir(), capture_output=True)
    if done.returncode != 0:
        tail = done.stderr.decode(errors="replace").strip().splitlines()[-1:] or ["?"]
        raise SystemExit(f"error: workload {name!r} failed on {tree}: {tail[0]}")
    return float(json.loads(done.stdout.decode().strip().splitlines()[-1])["value"])


def summarise(name: str, baseline: list[float], checkout: list[float]) -> dict:
    """A workload's figures on both trees and the checkout's speed-up, pair by pair."""
    what, unit, higher_is_faster, budget = WORKLOADS[name]
    b, c = np.array(baseline), np.array(checkout)
    speedups = c / b if higher_is_faster else b / c
    needed = None
    if budget is not None:
        target, then = budget
        needed = target / then if higher_is_faster else then / target
    summary = {
        "what": what,
        "unit": unit,
        "baseline": baseline,
        "checkout": checkout,
        "baseline_median": float(np.median(b)),
        "checkout_median": float(np.median(c)),
        "speedup_median": float(np.median(speedups)),
        "speedup_range": [float(speedups.min()), float(speedups.max())],
        "speedup_budgeted": needed,
    }
    if needed is None:  # "no slower": the pairs' median speed-up at least 1 within noise
        summary["within_budget"] = bool(summary["speedup_median"] >= 0.97)
    else:
        summary["within_budget"] = bool(summary["speedup_median"] >= needed)
    return summary


def plot(result: dict, path: Path) -> None:
    """The speed-up of each workload (median and range of the pairs) against its budget."""
    names = list(result["workloads"])
    fig = Figure(figsize=(9, 4.2), layout="constrained")
    ax = fig.subplots()
    x = np.arange(len(names))
    for i, name in enumerate(names):
        w = result["workloads"][name]
        low, high = w["speedup_range"]
        ax.bar(i, w["speedup_median"], color="tab:blue" if w["within_budget"] else "tab:orange")
        ax.vlines(i, low, high, color="k", lw=1.5)
        label = f"{w['speedup_median']:.3f}x"
        ax.annotate(label, (i, high), xytext=(0, 6), textcoords="offset points", ha="center")
        needed = w["speedup_budgeted"] or 1.0
        ax.hlines(needed, i - 0.4, i + 0.4, color="tab:red", ls="--", lw=1.5)
    ax.axhline(1.0, color="0.5", lw=0.8)
    tops = [result["workloads"][n]["speedup_range"][1] for n in names]
    ax.set_ylim(0.0, 1.15 * max(tops))  # room for the labels above the ranges
    what = [textwrap.fill(result["workloads"][n]["what"], 20) for n in names]
    ax.set_xticks(x, [f"{n}\n{w}" for n, w in zip(names, what, strict=True)], fontsize=8)
    ax.set_ylabel("speed-up against the baseline [-]")
    ax.set_title(
        f"This checkout against {result['revision'][:7]}, {result['pairs']} alternating "
        "pairs of processes\n(bar: median, line: range of the pairs, red dashes: the "
        "budget's speed-up; orange: short of it)",
        fontsize=9,
    )
    fig.savefig(path, dpi=110)


def main(argv=None) -> dict | None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--revision", default=None, help=f"baseline (default {BASELINE})")
    parser.add_argument("--pairs", type=int, default=None, help="alternating pairs")
    parser.add_argument("--out", default="out/speed_against_revision", help="output folder")
    parser.add_argument("--quick", action="store_true", help="small workloads against HEAD")
    parser.add_argument("--workload", choices=list(WORKLOADS), help=argparse.SUPPRESS)
    parser.add_argument("--tree", help=argparse.SUPPRESS)
    parser.add_argument("--spec", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.workload:  # a child process: one workload on the tree PYTHONPATH names
        import cabctl
        import controllers

        for package in (cabctl, controllers):
            where = Path(package.__file__).resolve()
            if not where.is_relative_to(Path(args.tree).resolve()):
                raise SystemExit(
                    f"error: imported {package.__name__} from {where}, not {args.tree}"
                )
        value = run_workload(args.workload, args.quick, args.spec)
        print(json.dumps({"value": value}))
        return None
    pairs = args.pairs if args.pairs is not None else (1 if args.quick else 4)
    if pairs < 1:
        raise SystemExit(f"error: pairs = {pairs}: expected at least 1")
    revision = args.revision or ("HEAD" if args.quick else BASELINE)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    sys.path.insert(0, str(ROOT / "studies"))
    from benchmark_sweep import spec_text

    with tempfile.TemporaryDirectory(prefix="cabctl-baseline-") as work:
        tree = Path(work) / "tree"
        tree.mkdir()
        commit = export(revision, tree)
        spec_path = Path(work) / "study.toml"
        spec_path.write_text(spec_text(*SIZES[args.quick]["study_shape"]))
        figures: dict[str, dict[str, list[float]]] = {}
        for name in WORKLOADS:
            figures[name] = {"baseline": [], "checkout": []}
            for _ in range(pairs):
                for side, where in (("baseline", tree), ("checkout", ROOT)):
                    value = timed_in_process(where, name, args.quick, spec_path)
                    figures[name][side].append(value)
            w = summarise(name, figures[name]["baseline"], figures[name]["checkout"])
            print(
                f"{name:9s} {w['what']:36s}: {w['baseline_median']:8.1f} -> "
                f"{w['checkout_median']:8.1f} {w['unit']:9s} x{w['speedup_median']:.2f} "
                f"({w['speedup_range'][0]:.2f}-{w['speedup_range'][1]:.2f}); budget "
                + (f"x{w['speedup_budgeted']:.2f}" if w["speedup_budgeted"] else "no slower")
            )
    result = {
        "revision": commit,
        "pairs": pairs,
        "quick": bool(args.quick),
        "machine": {"cpus": os.cpu_count()},
        "sizes": SIZES[bool(args.quick)],
        "workloads": {n: summarise(n, f["baseline"], f["checkout"]) for n, f in figures.items()},
    }
    (out / "speed_against_revision.json").write_text(json.dumps(result, indent=1))
    plot(result, out / "speed_against_revision.png")
    return result


if __name__ == "__main__":
    main()
