"""Internal resonance (Table 1's last row): can a cab have lambda4 = 2 lambda2 (roll
against lateral) or lambda5 = 2 lambda1 (pitch against longitudinal), and does a cab tuned
to 2:1 exchange energy between its coupled motions?

Three questions, each answered with numbers:

1. **The paper's partial frequencies.** lambda1 .. lambda5 are Eq. 11's frequencies of the
   cab held in every other coordinate. The bushing scale that makes lambda4 = 2 lambda2
   (lambda5 = 2 lambda1) is found by Brent's method; whether that cab can stand at all (its
   general model's static stiffness, preload included, positive) is checked.
2. **The coupled modes.** The two modes of a coupled plane (lateral and roll; longitudinal
   and pitch) are those of ``y`` (``x``) and the rotation joined by bushings a height ``h``
   below the CG. Their frequency ratio can never fall below ``r + sqrt(1 + r^2)`` with
   ``r = h sqrt(M / J)``, whatever the bushing and roll stiffness (the minimum over the
   rotational stiffness of the 2-DOF system; derivation in docs/studies.md). The bound is
   checked against the general model's modes over a sweep of the bushing stiffness.
3. **A cab tuned to 2:1.** Where the bound allows it (mounts raised to ``h`` = 0.6 m), the
   anti-roll bars are tuned until the roll-plane modes stand at 2:1 exactly, and detuned to
   1.8 and 2.3. Each cab, every damper off, is released in the shape of its upper
   roll-plane mode (with 1 % of the lower mode's, a seed), and the energy of each mode
   (mass-normalised modal coordinates of the general linear model) is followed: in the
   nonlinear model (``cabctl.simulate``) and in
   the linear one (python-control's ``initial_response``, whose modal energies cannot
   move). Energy reaching the lower mode in the nonlinear model is the nonlinear exchange
   an internal resonance would make.

Writes ``internal_resonance_bound.png`` (mode ratio against the bar stiffness, with the
bound), ``internal_resonance_energy.png`` (the lower mode's share of the energy over time)
and ``internal_resonance.json``.

Run: ``python studies/internal_resonance.py [--out DIR] [--quick]``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
from pathlib import Path

import control
import numpy as np
import scipy.linalg
from matplotlib.figure import Figure
from scipy.optimize import brentq

from cabctl import CabParams, natural_frequencies, simulate
from cabctl.cab.linkage import AntiRollBar
from cabctl.cli.commands._common import check_standing
from cabctl.core.errors import ParameterError
from cabctl.core.plotting import run_style
from cabctl.core.signals import DOF, STATES
from cabctl.linear.models import general_state_space, second_order

#: The coupled planes: name -> (higher Eq. 11 partial, lower partial, translation,
#: rotation, the inertia tensor's diagonal index of the rotation).
PLANES = {
    "roll_lateral": ("lambda4", "lambda2", "y", "theta", 0),
    "pitch_longitudinal": ("lambda5", "lambda1", "x", "psi", 1),
}
#: Height of the raised mounts below the CG for the tuned cabs [m].
RAISED_HEIGHT_M = 0.6
#: Share of the lower mode's shape added to the release in the upper one [-].
SEED = 0.01
#: Bushing scales swept for the default cab's planes [-].
BUSHING_SWEEP = np.geomspace(0.05, 50.0, 40)
#: Total anti-roll bar stiffness swept, split equally over the two axles [N m/rad].
BAR_SWEEP = np.geomspace(1e3, 3e5, 40)


def undamped(params: CabParams) -> CabParams:
    """``params`` with every damper off: mounts, bushings, rods."""
    return dataclasses.replace(
        params,
        mounts=tuple(
            dataclasses.replace(m, damping=0.0, bushing_damping=0.0) for m in params.mounts
        ),
        rods=tuple(dataclasses.replace(r, damping=0.0) for r in params.rods),
    )


def with_bushings(params: CabParams, scale: float) -> CabParams:
    """``params`` with every bushing ``scale`` times as stiff."""
    mounts = tuple(
        dataclasses.replace(m, bushing_stiffness=m.bushing_stiffness * scale) for m in params.mounts
    )
    return dataclasses.replace(params, mounts=mounts)


def with_bars(params: CabParams, total: float) -> CabParams:
    """``params`` with anti-roll bars of ``total`` torsional stiffness [N m/rad], half on
    each axle (arms 0.3 m)."""
    bars = tuple(AntiRollBar(axle, total / 2, 0.3) for axle in ("front", "rear"))
    return dataclasses.replace(params, anti_roll_bars=bars)


def raised(params: CabParams, height: float) -> CabParams:
    """``params`` with every mount ``height`` [m] below the CG."""
    mounts = tuple(
        dataclasses.replace(m, position=(m.position[0], m.position[1], -height))
        for m in params.mounts
    )
    return dataclasses.replace(params, mounts=mounts, name=f"{params.name}, mounts raised")


def mount_height(params: CabParams) -> float:
    """Mean height of the mounts below the CG [m]."""
    return float(-np.mean([m.position[2] for m in params.mounts]))


def bound(params: CabParams, plane: str) -> float:
    """The least ratio of a coupled plane's two mode frequencies, ``r + sqrt(1 + r^2)``
    with ``r = h sqrt(M / J)`` [-]."""
    r = mount_height(params) * math.sqrt(
        params.mass / params.inertia[PLANES[plane][4]][PLANES[plane][4]]
    )
    return r + math.sqrt(1 + r * r)


def plane_modes(params: CabParams, plane: str):
    """The two undamped modes of ``plane`` of the general model: frequencies [Hz] (lower,
    upper) and mass-normalised shapes (6, 2); the pair holding the most of the plane's
    kinetic energy."""
    model = second_order(params, "general")
    w2, phi = scipy.linalg.eigh(model.stiffness, model.mass)
    trans, rot = PLANES[plane][2], PLANES[plane][3]
    idx = [DOF.index(trans), DOF.index(rot)]
    m = np.diag(model.mass)
    share = np.array(
        [(m * phi[:, k] ** 2)[idx].sum() / (m * phi[:, k] ** 2).sum() for k in range(6)]
    )
    pair = sorted(np.argsort(share)[-2:], key=lambda k: w2[k])
    return np.sqrt(np.maximum(w2[pair], 0.0)) / (2 * math.pi), phi[:, pair], model


def ratio_of(params: CabParams, plane: str) -> float | None:
    """The plane's upper over lower mode frequency [-] (None: a lower mode of no positive
    stiffness, a cab that cannot stand)."""
    f, _, _ = plane_modes(params, plane)
    return float(f[1] / f[0]) if f[0] > 0 else None


def stands(params: CabParams) -> bool:
    try:
        check_standing(params)
    except ParameterError:
        return False
    return True


def partial_tuning(params: CabParams, plane: str) -> dict:
    """The bushing scale giving Eq. 11's 2:1 in ``plane``, and whether that cab stands."""
    hi, lo = PLANES[plane][:2]

    def gap(log_scale: float) -> float:
        lam = natural_frequencies(with_bushings(params, math.exp(log_scale)))
        return lam[hi] / lam[lo] - 2.0

    scale = math.exp(brentq(gap, math.log(1e-3), math.log(1e2), xtol=1e-12))
    cab = with_bushings(params, scale)
    lam = natural_frequencies(params)
    return {
        "default_ratio": lam[hi] / lam[lo],
        "bushing_scale": scale,
        "bushing_stiffness_n_m": [m.bushing_stiffness for m in cab.mounts],
        "stands": stands(cab),
    }


def tuned_bars(params: CabParams, ratio: float) -> float:
    """The total bar stiffness [N m/rad] (below the ratio's minimum) at which the roll
    plane's modes stand in ``ratio``."""
    ratios = [ratio_of(with_bars(params, k), "roll_lateral") or math.inf for k in BAR_SWEEP]
    k_min = int(np.argmin(ratios))
    if ratios[k_min] > ratio:
        raise ValueError(f"ratio {ratio}: below the least reachable {ratios[k_min]:.3f}")
    lo, hi = math.log(BAR_SWEEP[0]), math.log(BAR_SWEEP[k_min])
    return math.exp(
        brentq(lambda s: ratio_of(with_bars(params, math.exp(s)), "roll_lateral") - ratio, lo, hi)
    )


def modal_energies(phi: np.ndarray, model, f_hz: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Energies [J] of the two modes (mass-normalised ``phi``) along states ``x`` (n, 12)."""
    eta = x[:, :6] @ model.mass @ phi
    rate = x[:, 6:] @ model.mass @ phi
    w = 2 * math.pi * f_hz
    return 0.5 * (rate**2 + (w * eta) ** 2)


def exchange(cab: CabParams, amplitude: float, t_end: float) -> dict:
    """Release ``cab`` in its upper roll-plane mode with roll ``amplitude`` [rad], seeded
    with :data:`SEED` of the lower mode (a parametric exchange needs a seed to grow from);
    the lower mode's share of the two modes' energy over time, nonlinear and linear."""
    f, phi, model = plane_modes(cab, "roll_lateral")
    theta = DOF.index("theta")
    shape = phi[:, 1] / phi[theta, 1] + SEED * phi[:, 0] / phi[theta, 0]
    x0 = {d: float(amplitude * shape[i]) for i, d in enumerate(DOF) if abs(shape[i]) > 1e-12}
    run = simulate(cab, None, t_end=t_end, x0=x0)
    t = np.asarray(run.t)
    e = modal_energies(phi, model, f, np.asarray(run.x))
    start = np.zeros(12)
    for name, value in x0.items():
        start[STATES.index(name)] = value
    lin = np.asarray(control.initial_response(general_state_space(cab), T=t, X0=start).states).T
    e_lin = modal_energies(phi, model, f, lin)
    share = e[:, 0] / e.sum(axis=1)
    share_lin = e_lin[:, 0] / e_lin.sum(axis=1)
    return {
        "t": t,
        "share": share,
        "share_linear": share_lin,
        "modes_hz": f.tolist(),
        "x0": x0,
    }


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="out/internal_resonance", help="output folder")
    parser.add_argument("--quick", action="store_true", help="two ratios, one amplitude, 4 s")
    args = parser.parse_args(argv)
    base = undamped(CabParams.default())
    if args.quick:
        ratios, amplitudes, t_end = (2.0, 2.3), (0.02,), 4.0
    else:
        ratios, amplitudes, t_end = (1.8, 2.0, 2.3), (0.005, 0.02, 0.05), 40.0

    partial = {plane: partial_tuning(base, plane) for plane in PLANES}
    bounds = {}
    for plane in PLANES:
        swept = [ratio_of(with_bushings(base, k), plane) for k in BUSHING_SWEEP]
        bounds[plane] = {
            "mount_height_m": mount_height(base),
            "bound": bound(base, plane),
            "least_ratio_over_bushing_sweep": min(r for r in swept if r is not None),
            "ratio_default_cab": ratio_of(base, plane),
            "swept_ratios": swept,
        }
    high = raised(base, RAISED_HEIGHT_M)
    bounds["roll_lateral_raised"] = {
        "mount_height_m": RAISED_HEIGHT_M,
        "bound": bound(high, "roll_lateral"),
        "swept_ratios": [ratio_of(with_bars(high, k), "roll_lateral") for k in BAR_SWEEP],
    }
    bounds["roll_lateral_raised"]["least_ratio_over_bar_sweep"] = min(
        r for r in bounds["roll_lateral_raised"]["swept_ratios"] if r is not None
    )
    for plane, b in partial.items():
        print(
            f"{plane}: Eq. 11 ratio {b['default_ratio']:.3f}; 2:1 needs the bushings x"
            f"{b['bushing_scale']:.4f} ({b['bushing_stiffness_n_m'][0]:.0f} N/m), the cab "
            f"{'stands' if b['stands'] else 'cannot stand'}; coupled modes' ratio "
            f"{bounds[plane]['ratio_default_cab']:.2f}, never below "
            f"{bounds[plane]['least_ratio_over_bushing_sweep']:.3f} (bound "
            f"{bounds[plane]['bound']:.3f})"
        )

    cases, histories = {}, {}
    for ratio in ratios:
        k_bar = tuned_bars(high, ratio)
        cab = with_bars(high, k_bar)
        for amplitude in amplitudes:
            key = f"ratio {ratio:g}, {amplitude:g} rad"
            h = exchange(cab, amplitude, t_end)
            histories[key] = h
            cases[key] = {
                "ratio": ratio,
                "bar_stiffness_n_m_rad": k_bar,
                "modes_hz": h["modes_hz"],
                "stands": stands(cab),
                "amplitude_rad": amplitude,
                "x0": h["x0"],
                "largest_lower_share_nonlinear": float(h["share"].max()),
                "largest_lower_share_linear": float(h["share_linear"].max()),
                "mean_lower_share_nonlinear": float(h["share"].mean()),
            }
            c = cases[key]
            print(
                f"tuned cab, {key}: bars {k_bar:.0f} N m/rad, modes "
                f"{h['modes_hz'][0]:.3f} / {h['modes_hz'][1]:.3f} Hz; lower mode's share of the "
                f"energy up to {c['largest_lower_share_nonlinear']:.3e} "
                f"(linear {c['largest_lower_share_linear']:.1e})"
            )

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    fig = Figure(figsize=(13, 5), layout="constrained")
    left, right = fig.subplots(1, 2)
    for i, plane in enumerate(PLANES):
        colour = run_style(i)["color"]
        b = bounds[plane]
        swept = [math.nan if r is None else r for r in b["swept_ratios"]]
        left.semilogx(BUSHING_SWEEP, swept, color=colour, label=f"{plane}, modes")
        left.axhline(b["bound"], color=colour, ls=":", label=f"{plane}, bound r + sqrt(1 + r²)")
    left.set_xlabel("bushing stiffness / the default cab's [-]")
    left.set_title(f"default cab, mounts {mount_height(base):.2f} m below the CG")
    b = bounds["roll_lateral_raised"]
    right.semilogx(BAR_SWEEP, b["swept_ratios"], color=run_style(0)["color"], label="modes")
    right.axhline(b["bound"], color=run_style(0)["color"], ls=":", label="bound r + sqrt(1 + r²)")
    right.set_xlabel("anti-roll bar stiffness, both axles [N m/rad]")
    right.set_title(f"roll plane, mounts raised to {RAISED_HEIGHT_M} m below the CG")
    for ax in (left, right):
        ax.axhline(2.0, color="black", lw=1.0, label="2:1")
        ax.set_ylabel("upper / lower mode frequency of the plane [-]")
        ax.set_ylim(1.0, 12.0)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    fig.savefig(out / "internal_resonance_bound.png", dpi=100)

    fig = Figure(figsize=(10, 3.2 * len(amplitudes)), layout="constrained")
    axes = np.atleast_1d(fig.subplots(len(amplitudes), 1, squeeze=False)[:, 0])
    for ax, amplitude in zip(axes, amplitudes, strict=True):
        for i, ratio in enumerate(ratios):
            h = histories[f"ratio {ratio:g}, {amplitude:g} rad"]
            colour = run_style(i)["color"]
            every = slice(None, None, 20)  # 20 ms apart: the figure stays light
            ax.plot(
                h["t"][every], h["share"][every], color=colour, lw=0.8,
                label=f"{ratio:g}:1, nonlinear",
            )  # fmt: skip
            ax.plot(
                h["t"][every],
                h["share_linear"][every],
                color=colour,
                lw=0.8,
                ls=":",
                label=f"{ratio:g}:1, linear",
            )
        ax.set_ylabel("lower mode's share of energy [-]")
        ax.set_title(
            f"mounts {RAISED_HEIGHT_M} m below the CG, released in the upper roll-plane mode "
            f"({amplitude:g} rad roll), no damping",
            fontsize=9,
        )
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, ncols=3, loc="upper right")
    axes[-1].set_xlabel("time [s]")
    fig.savefig(out / "internal_resonance_energy.png", dpi=100)

    summary = {
        "cab": "default, every damper off",
        "quick": args.quick,
        "t_end_s": t_end,
        "partial_frequencies": partial,
        "coupled_modes": {
            k: {n: v for n, v in b.items() if n != "swept_ratios"} for k, b in bounds.items()
        },
        "bar_sweep_n_m_rad": BAR_SWEEP.tolist(),
        "bushing_sweep": BUSHING_SWEEP.tolist(),
        "raised_height_m": RAISED_HEIGHT_M,
        "seed": SEED,
        "tuned_cabs": cases,
    }
    (out / "internal_resonance.json").write_text(json.dumps(summary, indent=2))
    return summary


if __name__ == "__main__":
    main()
