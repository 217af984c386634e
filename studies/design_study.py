"""Design study of the default cab: mount spread and bellow volume against comfort, stroke
and stability, its Pareto front, and the paper's recommendations measured.

Every design runs a class-C road at 60 km/h under on-off skyhook (the semi-active law whose
calm phases are k_min): the seat's ISO 2631-1 weighted acceleration a_w [m/s^2] and the
largest mount stroke [m]; and its stability margin is the Floquet growth rate of its
periodic response to 35 mm of frame heave at k_min, the worst over 0.6-2 Hz, a band that
holds the parametric roll of every design sampled (its roll mode runs from 0.44 to 0.98 Hz)
(``floquet_growth_rate_per_s`` [1/s]: > 0 unstable, e-folding in 1/rate s; < 0 stable, the
margin). All three are minimised.

1. *Samples*: a seeded Latin hypercube over the lateral spread ``y0`` (|y| of every mount),
   the front and rear mounts' distance from the centre of mass ``x_f``, ``x_r``, the bellow
   volume ``V`` (every mount) and the dampers' calm setting ``k_min``, through
   :func:`cabctl.design.study.run_study` (what ``cabctl sweep`` runs); the Pareto front,
   and each variable's effect on each metric: a least-squares fit on the five variables,
   the change of the metric across each one's range, and Spearman's rank correlation.
2. *Lines* from the default design, one variable at a time set on every mount: ``y0``,
   ``V``, ``k_min``, and ``y0`` again with linear springs of the bellows' rate at the design
   load; and the default design itself.
3. *The paper's recommendations*, read off those lines: mounts farther from the centre of
   mass, progressive (air) bellows instead of linear springs, more damping.

Writes ``design_study.json``, ``design_study_pareto.png``, ``design_study_lines.png`` and
``design_study_samples.png``, and the specs it ran (``design_study_*.toml``).

Run: ``python studies/design_study.py [--out DIR] [--quick] [--workers N]`` (quick: a few
designs, two frequencies, 5 s roads, no linear-spring line).
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

import numpy as np
from scipy import stats

from cabctl import CabParams
from cabctl.core.plotting import new_figure
from cabctl.design.pareto import pareto_front
from cabctl.design.store import OUTPUT, ResultStore
from cabctl.design.study import run_study
from cabctl.design.study_spec import load_spec

#: The study's metrics, all minimised, and how the figures call them.
METRICS = {
    "seat_weighted_rms_m_s2": "seat a_w [m/s²]",
    "max_mount_stroke_m": "largest stroke [m]",
    "floquet_growth_rate_per_s": "Floquet growth rate [1/s]",
}
AW, STROKE, GROWTH = METRICS
#: The swept quantities: spec name, short name, bounds of the samples.
VARIABLES = {
    "mounts.*.position.y": ("y0 [m]", (0.45, 0.85)),
    "mounts.front.position.x": ("x_f [m]", (0.60, 1.10)),
    "mounts.rear.position.x": ("x_r [m]", (0.70, 1.20)),
    "mounts.*.spring.volume": ("V [m³]", (0.0015, 0.0045)),
    "mounts.*.damping_min": ("k_min [N s/m]", (300.0, 3000.0)),
}
#: One-at-a-time lines through the default design.
LINES = ("mounts.*.position.y", "mounts.*.spring.volume", "mounts.*.damping_min")


def spec_text(sweep: str, *, quick: bool, params: str | None = None) -> str:
    """A spec of the study with the ``[sweep]`` or ``[sample]`` part ``sweep``."""
    road_s = 5.0 if quick else 20.0
    band = "[0.9, 1.3227]" if quick else "{ start = 0.6, stop = 2.0, num = 8 }"
    base = f'params = "{params}"\n' if params else ""
    return f"""[base]
{base}t_end = {road_s}
metrics = {json.dumps(list(METRICS))}

[scenarios]
road = "road:class=C,speed_kmh=60,seed=1"

[laws]
skyhook = {{ law = "SkyhookOnOff" }}

[stability]
excitation = "sine:amplitude=0.035,frequency=1.3227,pattern=heave"
frequencies = {band}
damping = "soft"

{sweep}
"""


def samples_part(n: int) -> str:
    lines = [f"[sample]\nn = {n}\nseed = 1\n\n[sweep]"]
    for name, (_, (low, high)) in VARIABLES.items():
        lines.append(f'"{name}" = {{ low = {low}, high = {high} }}')
    return "\n".join(lines)


def line_part(name: str, num: int) -> str:
    low, high = VARIABLES[name][1]
    return f'[sweep]\n"{name}" = {{ start = {low}, stop = {high}, num = {num} }}'


def linear_springs(params: CabParams) -> CabParams:
    """``params`` with each bellow replaced by a linear spring of its rate at the design load
    (:meth:`CabParams.with_linear_springs`)."""
    return params.with_linear_springs()


def study(name: str, text: str, out: Path, work: Path, workers: int) -> list[dict]:
    """Run the spec ``text`` (written to ``out``) and return its rows."""
    path = out / f"design_study_{name}.toml"
    path.write_text(text)
    spec = load_spec(path)
    result = run_study(spec, work / name, mode="processes", workers=workers, progress=False)
    with ResultStore(result.store) as store:
        rows = store.rows()
    keep = [f"in:{v}" for v in VARIABLES] + [OUTPUT + m for m in METRICS] + ["status", "reason"]
    return [{k: r.get(k) for k in keep if k in r} for r in rows]


def values(rows: list[dict], metric: str) -> np.ndarray:
    return np.array(
        [np.nan if r.get(OUTPUT + metric) is None else r[OUTPUT + metric] for r in rows]
    )


def effects(rows: list[dict]) -> dict:
    """Per metric: the least-squares fit on the five variables (its R^2 and, per variable,
    the metric's change across the variable's sampled range) and Spearman's rank
    correlation of the metric with each variable."""
    X = np.array([[r[f"in:{v}"] for v in VARIABLES] for r in rows], dtype=float)
    out = {}
    for metric in METRICS:
        y = values(rows, metric)
        ok = np.isfinite(y)
        A = np.column_stack([np.ones(ok.sum()), X[ok]])
        coef, *_ = np.linalg.lstsq(A, y[ok], rcond=None)
        fitted = A @ coef
        total = np.sum((y[ok] - y[ok].mean()) ** 2)
        r2 = 1.0 - np.sum((y[ok] - fitted) ** 2) / total if total > 0 else float("nan")
        spans = {v: (high - low) for v, (_, (low, high)) in VARIABLES.items()}
        out[metric] = {
            "designs": int(ok.sum()),
            "r_squared": float(r2),
            "change_across_range": {
                v: float(c * spans[v]) for v, c in zip(VARIABLES, coef[1:], strict=True)
            },
            "spearman": {
                v: float(stats.spearmanr(X[ok, j], y[ok]).statistic)
                for j, v in enumerate(VARIABLES)
            },
        }
    return out


def line_table(rows: list[dict], name: str) -> dict:
    """A line's designs ordered by its variable: the variable and each metric."""
    rows = sorted(rows, key=lambda r: r[f"in:{name}"])
    return {
        "values": [r[f"in:{name}"] for r in rows],
        **{m: [None if np.isnan(v) else float(v) for v in values(rows, m)] for m in METRICS},
    }


def default_values(params: CabParams) -> dict:
    """The default design's value of each line's variable: its mounts' mean."""
    return {
        "mounts.*.position.y": float(np.mean(np.abs(params.positions[:, 1]))),
        "mounts.*.spring.volume": float(np.mean([m.spring.volume for m in params.mounts])),
        "mounts.*.damping_min": float(np.mean(params.damping_min)),
    }


def plot_lines(lines: dict, linear: dict | None, default: dict, at: dict):
    fig = new_figure(13.0, 7.5)
    axes = fig.subplots(2, len(LINES), sharex="col")
    for j, name in enumerate(LINES):
        line = lines[name]
        x = np.array(line["values"])
        scale = 1e3 if "volume" in name else 1.0
        label = VARIABLES[name][0].replace("m³", "L") if scale != 1.0 else VARIABLES[name][0]
        top, bottom = axes[0, j], axes[1, j]
        top.plot(x * scale, line[GROWTH], "o-", label="air bellows")
        mark = {"marker": "*", "ms": 13, "ls": "none", "mec": "k"}
        top.plot(
            at[name] * scale,
            default[OUTPUT + GROWTH],
            **mark,
            color="tab:blue",
            label="the default design",
        )
        top.legend(fontsize=8)
        if linear is not None and name == "mounts.*.position.y":
            top.plot(np.array(linear["values"]), linear[GROWTH], "s--", label="linear springs")
            top.legend(fontsize=8)
        bottom.plot(at[name] * scale, default[OUTPUT + AW], **mark, color="tab:green")
        top.axhline(0.0, color="0.5", lw=0.8)
        top.set_ylabel(METRICS[GROWTH])
        top.set_title(f"one at a time: {label}")
        bottom.plot(x * scale, line[AW], "o-", color="tab:green")
        bottom.set_ylabel(METRICS[AW], color="tab:green")
        twin = bottom.twinx()
        twin.plot(x * scale, np.array(line[STROKE]) * 1e3, "^-", color="tab:red")
        twin.set_ylabel("largest stroke [mm]", color="tab:red")
        twin.plot(at[name] * scale, default[OUTPUT + STROKE] * 1e3, **mark, color="tab:red")
        bottom.set_xlabel(label)
    fig.suptitle(
        "From the default design, one variable set on every mount: road C at 60 km/h under "
        "skyhook, heave 35 mm at k_min\n(stars: the default design, at its mounts' mean value)"
    )
    return fig


def plot_samples(rows: list[dict], default: dict):
    fig = new_figure(12.0, 4.8)
    axes = fig.subplots(1, 3)
    y0 = np.array([r["in:mounts.*.position.y"] for r in rows])
    volume = np.array([r["in:mounts.*.spring.volume"] for r in rows]) * 1e3
    k_min = np.array([r["in:mounts.*.damping_min"] for r in rows])
    for ax, metric in zip(axes, METRICS, strict=True):
        v = values(rows, metric) * (1e3 if metric == STROKE else 1.0)
        dots = ax.scatter(y0, v, c=volume, s=14 + k_min / 100, cmap="viridis")
        ax.set_xlabel(VARIABLES["mounts.*.position.y"][0])
        ax.set_ylabel(METRICS[metric].replace("[m]", "[mm]"))
        mine = default[OUTPUT + metric] * (1e3 if metric == STROKE else 1.0)
        ax.axhline(mine, color="tab:red", ls="--", lw=1.0, label="the default design")
        if metric == GROWTH:
            ax.axhline(0.0, color="0.5", lw=0.8)
        ax.legend(fontsize=8)
    fig.colorbar(dots, ax=axes, label="bellow volume V [L] (dot size: k_min)")
    fig.suptitle(f"{len(rows)} Latin-hypercube designs of the default cab")
    return fig


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="out/design_study", help="output folder")
    parser.add_argument("--quick", action="store_true", help="a few designs, short roads")
    parser.add_argument("--workers", type=int, default=2, help="worker processes")
    args = parser.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    quick = args.quick
    n_samples, n_line = (8, 3) if quick else (120, 7)
    summary: dict = {"quick": quick, "metrics": METRICS, "variables": {}}
    base = CabParams.default()
    for name, (short, bounds) in VARIABLES.items():
        summary["variables"][name] = {"short": short, "bounds": list(bounds)}
    with tempfile.TemporaryDirectory(prefix="cabctl-design-study-") as tmp:
        work = Path(tmp)
        samples = study(
            "samples", spec_text(samples_part(n_samples), quick=quick), out, work, args.workers
        )
        lines = {
            name: line_table(
                study(
                    name.split(".")[-1],
                    spec_text(line_part(name, n_line), quick=quick),
                    out,
                    work,
                    args.workers,
                ),
                name,
            )
            for name in LINES
        }
        default = study(
            "default",
            spec_text('[sweep]\n"mounts.*.damping_min" = [500.0]', quick=quick),
            out,
            work,
            args.workers,
        )[0]
        linear = None
        if not quick:
            cab_file = out / "design_study_linear_springs.toml"
            linear_springs(base).save(cab_file)
            linear = line_table(
                study(
                    "linear_y",
                    spec_text(
                        line_part("mounts.*.position.y", n_line), quick=quick, params=cab_file.name
                    ),
                    out,
                    work,
                    args.workers,
                ),
                "mounts.*.position.y",
            )
    # the Pareto front of the samples
    objectives = np.column_stack([values(samples, m) for m in METRICS])
    front = pareto_front(objectives, list(METRICS), ["min"] * len(METRICS))
    labels = [{VARIABLES[v][0]: r[f"in:{v}"] for v in VARIABLES} for r in samples]
    summary["samples"] = {
        "designs": len(samples),
        "unstable": int(np.sum(values(samples, GROWTH) > 0)),
        "no_verdict": int(np.sum(~np.isfinite(values(samples, GROWTH)))),
        "pareto_front": front.table(labels=labels),
        "effects": effects(samples),
    }
    summary["default_design"] = {m: default.get(OUTPUT + m) for m in METRICS}
    summary["lines"] = lines
    summary["linear_springs_y0_line"] = linear
    summary["recommendations"] = recommendations(lines, linear)
    (out / "design_study.json").write_text(json.dumps(summary, indent=2))
    fig = front.plot(x=0, y=2)
    fig.axes[0].set_xlabel(METRICS[AW])
    fig.axes[0].set_ylabel(METRICS[GROWTH])
    fig.axes[0].axhline(0.0, color="0.5", lw=0.8)
    fig.axes[0].plot(
        default[OUTPUT + AW],
        default[OUTPUT + GROWTH],
        "*",
        color="tab:red",
        ms=14,
        label="the default design",
    )
    fig.axes[0].legend(fontsize=8)
    fig.axes[0].set_title(f"Pareto front of {len(samples)} designs (stroke the third objective)")
    fig.savefig(out / "design_study_pareto.png", dpi=110)
    plot_lines(lines, linear, default, default_values(base)).savefig(
        out / "design_study_lines.png", dpi=110
    )
    plot_samples(samples, default).savefig(out / "design_study_samples.png", dpi=110)
    print(json.dumps(summary["recommendations"], indent=2))
    return summary


def recommendations(lines: dict, linear: dict | None) -> dict:
    """What the lines say about the paper's three recommendations: the metrics at each end
    of the line (and, for the springs, air against linear at each spread)."""

    def ends(line):
        return {k: {"low": line[k][0], "high": line[k][-1]} for k in ("values", *METRICS)}

    out = {
        "mounts_farther_from_the_centre_of_mass": ends(lines["mounts.*.position.y"]),
        "more_damping": ends(lines["mounts.*.damping_min"]),
        "bellow_volume": ends(lines["mounts.*.spring.volume"]),
    }
    if linear is not None:
        air = lines["mounts.*.position.y"]
        out["progressive_bellows_against_linear_springs"] = {
            "y0_m": air["values"],
            "air_growth_per_s": air[GROWTH],
            "linear_growth_per_s": linear[GROWTH],
            "air_a_w": air[AW],
            "linear_a_w": linear[AW],
        }
    return out


if __name__ == "__main__":
    main()
