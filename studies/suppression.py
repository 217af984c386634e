"""Closed-loop suppression: six damper laws on every scenario, judged by angle, stroke and
ISO 2631-1 comfort.

For each named scenario of :mod:`cabctl.design.scenarios` (parametric roll, roll and pitch
resonance, an accelerating sweep, a class C road) it simulates the laws of ``cabctl
suppress`` (:func:`cabctl.design.suppress.default_laws`: the cab's own passive dampers,
passive soft and hard, the Lyapunov-triggered law alone and over on-off skyhook, skyhook) on
the default cab, writes the time
histories figure (angles, strokes, k_z, the detector signal with the triggered intervals
shaded) and the metrics chart per scenario, and ``suppression.json`` with every metric.

Run: ``python studies/suppression.py [--out DIR] [--quick]`` (quick: two scenarios, 10 s).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from cabctl import CabParams
from cabctl.design.scenarios import SCENARIOS
from cabctl.design.suppress import compare_laws


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="out/suppression", help="output folder")
    parser.add_argument("--quick", action="store_true", help="two scenarios, 10 s each")
    args = parser.parse_args(argv)
    params = CabParams.default()
    names = ["parametric_roll", "random_road"] if args.quick else list(SCENARIOS)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    summary = {"cab": params.name, "quick": args.quick, "scenarios": {}}
    for name in names:
        comparison = compare_laws(params, name, t_end=10.0 if args.quick else None)
        print(comparison.table(), end="\n\n")
        comparison.plot_histories().savefig(out / f"{name}_histories.png", dpi=100)
        comparison.plot_metrics().savefig(out / f"{name}_metrics.png", dpi=100)
        summary["scenarios"][name] = comparison.to_dict()
    (out / "suppression.json").write_text(json.dumps(summary, indent=2))
    return summary


if __name__ == "__main__":
    main()
