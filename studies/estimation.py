"""Absolute-velocity estimate from the default sensors: error per road class, speed and seed.

Runs on-off skyhook on the default realistic sensor set (:meth:`cabctl.SensorSet.default`)
over ISO 8608 roads and compares each mount's estimated absolute vertical velocity
(``estimated_mount_velocity_<mount>``) with the true one (the cab model's mount
velocities) for three estimators: the Kalman filter with the road as two coherent wheel
tracks and the rear mounts delayed (``KalmanEstimator()``, the default), the same filter
with four independent frame points (``frame_model="points"``, the earlier model) and the
band-limited integration (``BandLimitedEstimator()``). The filters are told the road class
and speed of each run (the controller knows its speed; the class is its design value).

The error is the RMS of estimate minus truth over the RMS of the truth, per mount, after
the first :data:`SETTLE_S` seconds: a road run starts with a jolt (the frame at a random
height, the cab at its design pose), left out. Besides the whole band, the error in the
band :data:`BAND_HZ` (both signals through one zero-phase Butterworth band-pass: the cab's
modes and where ISO 2631-1 weights the seat), and on a longer drive (:data:`LONG_DRIVE_S`,
class C at 60 km/h) after its first minute, when the filter has learnt the offsets the
drive started with. The seeds here are held out: the filter's
bias memory was chosen on road seeds 1-3 with sensor seeds 5-6, this study uses road seeds
11-13 with sensor seeds 21-22.

Writes ``estimation.json`` (the error table, its summary and the long drive),
``estimation_table.txt`` and ``estimation_trace.png`` (estimate against truth on one run).

Run: ``python studies/estimation.py [--out DIR] [--quick]`` (quick: one seed pair, class
C at 60 km/h, 15 s runs, the two Kalman models only, a 20 s long drive counted after 10 s).
"""

from __future__ import annotations

import argparse
import json
import warnings
from pathlib import Path

import numpy as np
from scipy import signal

from cabctl import MOUNT_NAMES, CabParams, RoadExcitation, SensorSet, simulate
from cabctl.core.plotting import new_figure
from cabctl.model.nonlinear import CabModel
from controllers import SkyhookOnOff
from controllers.estimators import BandLimitedEstimator, KalmanEstimator

#: The start left out of every error [s] (the road run's start jolt).
SETTLE_S = 5.0
#: Held-out seeds (road, sensor): disjoint from the tuning seeds (road 1-3, sensor 5-6).
ROAD_SEEDS = (11, 12, 13)
SENSOR_SEEDS = (21, 22)
#: (class, speed [km/h]) cases.
CASES = (("B", 60), ("C", 60), ("D", 60), ("C", 40), ("C", 90))
#: The bound the results are read against: RMS error / RMS signal per mount [-].
BOUND = 0.10
#: The band of the band-limited error [Hz]: the cab's modes and the seat weighting.
BAND_HZ = (0.5, 20.0)
#: The long drive: its length and the start left out [s].
LONG_DRIVE_S, LONG_DRIVE_FROM_S = 120.0, 60.0


def estimators(road_class: str, speed_m_s: float, quick: bool) -> dict:
    """The estimators compared, told the road class and speed."""
    out = {
        "kalman_tracks": KalmanEstimator(road_class=road_class, speed=speed_m_s),
        "kalman_points": KalmanEstimator(
            road_class=road_class, speed=speed_m_s, frame_model="points", bias_drift=1e-4
        ),
    }
    if not quick:
        out["band_limited"] = BandLimitedEstimator()
    return out


def velocity_error(run, model: CabModel, settle_s: float = SETTLE_S, band_hz=None) -> tuple:
    """``(error per mount [-], t [s], true (n, 4) [m/s], estimate (n, 4) [m/s])`` at the
    control steps after ``settle_s``; with ``band_hz`` ``(low, high)`` [Hz], of both
    signals band-passed (4th-order Butterworth, forward and back: no phase) over the
    whole run before the start is cut."""
    rows = np.arange(0, len(run.t) - 1, 5)
    true = np.array(
        model.sensors.map(len(rows))(
            run.x[rows].T, run.k_z[rows].T, run.frame[rows].T, np.zeros((6, len(rows)))
        )
    ).T[:, 8:12]
    est = np.array([run.signals[f"estimated_mount_velocity_{m}"][rows] for m in MOUNT_NAMES]).T
    if band_hz is not None:
        fs = 1.0 / (run.t[rows[1]] - run.t[rows[0]])
        sos = signal.butter(4, band_hz, btype="band", fs=fs, output="sos")
        true, est = signal.sosfiltfilt(sos, true, axis=0), signal.sosfiltfilt(sos, est, axis=0)
    kept = run.t[rows] > settle_s
    true, est = true[kept], est[kept]
    error = np.sqrt(np.mean((est - true) ** 2, axis=0) / np.mean(true**2, axis=0))
    return error, run.t[rows][kept], true, est


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="out/estimation", help="output folder")
    parser.add_argument("--quick", action="store_true", help="one case, one seed pair")
    args = parser.parse_args(argv)
    warnings.simplefilter("ignore")  # the start jolt's warnings, one per run
    params = CabParams.default()
    model = CabModel(params)
    quick = args.quick
    t_end = 15.0 if quick else 30.0
    cases = (("C", 60),) if quick else CASES
    road_seeds, sensor_seeds = (
        (ROAD_SEEDS[:1], SENSOR_SEEDS[:1]) if quick else (ROAD_SEEDS, SENSOR_SEEDS)
    )
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    rows, trace = [], None
    for road_class, kmh in cases:
        speed = kmh / 3.6
        for name, estimator in estimators(road_class, speed, quick).items():
            for road_seed in road_seeds:
                for sensor_seed in sensor_seeds:
                    road = RoadExcitation(road_class, speed, seed=road_seed)
                    run = simulate(
                        params,
                        road,
                        SkyhookOnOff(),
                        t_end,
                        sensors=SensorSet.default(seed=sensor_seed),
                        estimator=estimator,
                    )
                    error, t, true, est = velocity_error(run, model)
                    in_band, *_ = velocity_error(run, model, band_hz=BAND_HZ)
                    rows.append(
                        {
                            "estimator": name,
                            "road_class": road_class,
                            "speed_kmh": kmh,
                            "road_seed": road_seed,
                            "sensor_seed": sensor_seed,
                            "error": dict(zip(MOUNT_NAMES, map(float, error), strict=True)),
                            "band_error": dict(zip(MOUNT_NAMES, map(float, in_band), strict=True)),
                            "signal_rms_m_s": dict(
                                zip(
                                    MOUNT_NAMES,
                                    map(float, np.sqrt(np.mean(true**2, 0))),
                                    strict=True,
                                )
                            ),
                        }
                    )
                    if trace is None and name == "kalman_tracks" and road_class == "C":
                        trace = (t, true, est, road_seed, sensor_seed)

    lines = [f"{'estimator':<15}{'class':>6}{'km/h':>6}{'road':>6}{'sens':>6}"]
    lines[0] += "".join(f"{m:>13}" for m in MOUNT_NAMES)
    for r in rows:
        line = f"{r['estimator']:<15}{r['road_class']:>6}{r['speed_kmh']:>6}{r['road_seed']:>6}"
        line += f"{r['sensor_seed']:>6}" + "".join(
            f"{100 * e:>12.1f}%" for e in r["error"].values()
        )
        lines.append(line)
    table = "\n".join(lines)
    print(table)
    (out / "estimation_table.txt").write_text(table + "\n")

    summary_cases = {}
    for r in rows:
        key = f"{r['estimator']}/{r['road_class']}/{r['speed_kmh']}"
        entry = summary_cases.setdefault(key, {"errors": [], "band_errors": [], "runs": 0})
        entry["errors"].extend(r["error"].values())
        entry["band_errors"].extend(r["band_error"].values())
        entry["runs"] += 1
    for entry in summary_cases.values():
        errors, band = entry.pop("errors"), entry.pop("band_errors")
        entry.update(worst=max(errors), mean=float(np.mean(errors)))
        entry.update(band_worst=max(band), band_mean=float(np.mean(band)))
    c60 = summary_cases["kalman_tracks/C/60"]
    long_drive = _long_drive(params, model, road_seeds, sensor_seeds, quick)

    t, true, est, rs, ss = trace
    fig = new_figure(9.0, 6.0)
    axes = fig.subplots(2, 1, sharex=True)
    for i, ax in zip((0, 2), axes, strict=True):
        ax.plot(t, true[:, i], label="true", lw=1.2)
        ax.plot(t, est[:, i], "--", label="Kalman (tracks)", lw=1.0)
        ax.plot(t, est[:, i] - true[:, i], label="error", lw=0.8)
        ax.set_ylabel(f"{MOUNT_NAMES[i]} [m/s]")
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=8, ncol=3)
    axes[0].set_title(f"Absolute mount velocity, class C at 60 km/h (road seed {rs}, sensors {ss})")
    axes[1].set_xlabel("time [s]")
    fig.savefig(out / "estimation_trace.png", dpi=100)

    summary = {
        "cab": params.name,
        "quick": quick,
        "t_end_s": t_end,
        "settle_s": SETTLE_S,
        "road_seeds": list(road_seeds),
        "sensor_seeds": list(sensor_seeds),
        "tuning_seeds": {"road": [1, 2, 3], "sensor": [5, 6]},
        "bound": BOUND,
        "band_hz": list(BAND_HZ),
        "class_c_60_within_bound": bool(c60["worst"] <= BOUND),
        "class_c_60_band_within_bound": bool(c60["band_worst"] <= BOUND),
        "cases": summary_cases,
        "long_drive": long_drive,
        "runs": rows,
    }
    (out / "estimation.json").write_text(json.dumps(summary, indent=2))
    return summary


def _long_drive(params, model, road_seeds, sensor_seeds, quick: bool) -> dict:
    """The Kalman filter (tracks) on a longer class C drive at 60 km/h: the error per mount
    after the first minute, when the offsets the drive started with are learnt."""
    t_end, start = (20.0, 10.0) if quick else (LONG_DRIVE_S, LONG_DRIVE_FROM_S)
    runs = []
    for road_seed in road_seeds:
        for sensor_seed in sensor_seeds:
            run = simulate(
                params,
                RoadExcitation("C", 60 / 3.6, seed=road_seed),
                SkyhookOnOff(),
                t_end,
                sensors=SensorSet.default(seed=sensor_seed),
                estimator=KalmanEstimator(),
            )
            error, *_ = velocity_error(run, model, settle_s=start)
            in_band, *_ = velocity_error(run, model, settle_s=start, band_hz=BAND_HZ)
            runs.append(
                {
                    "road_seed": road_seed,
                    "sensor_seed": sensor_seed,
                    "error": [float(e) for e in error],
                    "band_error": [float(e) for e in in_band],
                }
            )
    errors = [e for r in runs for e in r["error"]]
    band = [e for r in runs for e in r["band_error"]]
    return {
        "t_end_s": t_end,
        "counted_after_s": start,
        "worst": max(errors),
        "mean": float(np.mean(errors)),
        "band_worst": max(band),
        "band_mean": float(np.mean(band)),
        "runs": runs,
    }


if __name__ == "__main__":
    main()
