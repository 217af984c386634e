"""Speed of the compiled closed-loop engine against a plain solve_ivp baseline.

Times, in one run on this machine: (1) the baseline a user would write -- scipy's
``solve_ivp`` (RK45) on a vectorized numpy right-hand side of the same equations
(:class:`cabctl.model.numpy_twin.NumpyTwin`), restarted at every 5 ms control step with the damper
command recomputed in Python; (2) :func:`cabctl.simulate` (controller + RK4 fused, compiled,
whole horizon in a few calls); both for the passive cab and in closed loop with on-off
skyhook (an ideal valve, so both sides hold each command over its control period); (3) a
200-run :func:`cabctl.sim.batch` on two threads; (4) the first simulation in a fresh
process with the compiled library cached, and with an empty cache (compile cost); (5) the
compiled calls alone, the chunk as the engine's C loop against CasADi's ``mapaccum``; (6)
Floquet verdicts against simulated ones: a periodic orbit with its multipliers against the
60 s simulation the parametric-roll scenario needs (and where the orbit's time goes), a
stability chart against one such simulation per point, its points in vector lanes and one
at a time, alternating in pairs; (7) a design sweep (mount spread and bellow stiffness) on the
parametric step, designs/s and its compile count, and the metrics chunk of the parametric
step against the constant-folded one, alternating in one process; (8) the Floquet period
map on the parametric chunk against the constant-folded one, alternating in one process,
and the design metric ``floquet_growth_rate_per_s`` per design of such a sweep. Engine
and baseline are timed in alternation (three rounds), so both see the same machine, whose
speed drifts. Checks that baseline and engine agree (peak roll), prints the medians and the
ratios; writes ``benchmark.json`` and ``benchmark.png``.

Run: ``python studies/benchmark_engine.py [--out DIR] [--quick]``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from scipy.integrate import solve_ivp

from cabctl import CabParams
from cabctl.excitation import Sine
from cabctl.model.numpy_twin import NumpyTwin
from cabctl.sim.batch import sweep
from cabctl.sim.codegen import chain, compiled
from cabctl.sim.engine import RECORD_CHAIN, get_engine, sample_frame
from cabctl.sim.settings import DEFAULT_CONTROL_PERIOD, DEFAULT_DT
from cabctl.sim.simulation import simulate
from controllers import DamperActuator, Passive, SkyhookOnOff
from controllers.common import bounds

EXCITATION = Sine(amplitude_m=0.005, frequency_hz=0.9, pattern="torsion")
#: The closed-loop case: on-off skyhook with an ideal valve.
SKYHOOK = SkyhookOnOff(actuator=DamperActuator(time_constant_s=0.0))


def baseline_solve_ivp(params: CabParams, t_end: float, skyhook: bool = False) -> float:
    """RK45 restarted every control period, numpy right-hand side, the law in Python;
    returns the peak roll [rad] at the control instants."""
    rhs = NumpyTwin(params)
    k_min, k_max = bounds(params)
    period = DEFAULT_CONTROL_PERIOD
    x = np.zeros(12)
    k_command = np.clip(params.damping, k_min, k_max)
    peak_roll = 0.0
    for i in range(round(t_end / period)):
        t0 = i * period
        if skyhook:  # Karnopp: k_max where v_abs * v_rel > 0, else k_min
            frame0 = sample_frame(EXCITATION, np.array([t0]), params)[0]
            _, stroke_rate, mount_velocity = rhs.mount_motion(x, frame0)
            k_command = np.where(mount_velocity * stroke_rate > 0, k_max, k_min)

        def f(t, state, k_command=k_command):
            frame = sample_frame(EXCITATION, np.array([t]), params)[0]
            return rhs(state, k_command, frame)

        sol = solve_ivp(f, (t0, t0 + period), x, method="RK45", rtol=1e-6, atol=1e-9)
        x = sol.y[:, -1]
        peak_roll = max(peak_roll, abs(x[3]))
    return peak_roll


def median_time(func, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        func()
        times.append(time.perf_counter() - start)
    return float(np.median(times))


FIRST_RUN = """
import time
start = time.perf_counter()
from cabctl import CabParams
from cabctl.sim.simulation import simulate
simulate(CabParams.default(), t_end=10.0)
print(time.perf_counter() - start)
"""


class ChunkCalls:
    """The compiled calls alone of a closed-loop (skyhook) run of ``t_end``: inputs sampled
    once, record allocated once, so only the calls are timed."""

    def __init__(self, params: CabParams, t_end: float):
        engine = get_engine(params, SKYHOOK)
        n_control = round(t_end / engine.control_period)
        self.n_chunks = engine.padded(n_control) // engine.chunk_steps
        self.frames = EXCITATION.inputs(engine.block_times(n_control), params)
        self.width = self.frames.shape[0] // self.n_chunks
        self.rows = engine.substeps * engine.chunk_steps
        self.record = np.empty((self.n_chunks * self.rows, engine.chunk.size_out(1)[0]))
        self.s0 = engine.initial_state(np.zeros(12), SKYHOOK)
        self.law_params = engine.parameter_vector(SKYHOOK)

    def seconds(self, chunk) -> float:
        """Wall time of the calls of ``chunk`` (the engine's signature) [s]."""
        s_in, s_out = self.s0.copy(), np.empty_like(self.s0)
        buf, evaluate = chunk.buffer()
        buf.set_arg(0, memoryview(s_in))
        buf.set_arg(2, memoryview(self.law_params))
        buf.set_res(0, memoryview(s_out))
        w, r = self.width, self.rows
        start = time.perf_counter()
        for c in range(self.n_chunks):
            buf.set_arg(1, memoryview(self.frames[c * w : (c + 1) * w]))
            buf.set_res(1, memoryview(self.record[c * r : (c + 1) * r]))
            evaluate()
            s_in[:] = s_out
        return time.perf_counter() - start


def first_run_in_new_process(cache: str) -> float:
    env = {**os.environ, "CABCTL_CACHE": cache}
    out = subprocess.run(
        [sys.executable, "-c", FIRST_RUN], env=env, capture_output=True, text=True, check=True
    )
    return float(out.stdout.strip())


def floquet_timings(params: CabParams, quick: bool) -> dict:
    """Floquet verdicts against simulated ones, in this run: one periodic orbit with its
    multipliers (the parametric-roll point, k_min, from the state 10 periods into a
    simulation) against the 60 s simulation that scenario needs, with where its time goes
    (settling, the period maps with sensitivities, the rest); and the command line's
    40 x 30 stability chart on two worker processes, its points in vector lanes and one at
    a time, alternating in pairs, against one such simulation per point."""
    from cabctl.design.scenarios import scenario
    from cabctl.floquet import stability, stability_chart
    from cabctl.floquet.cab_chart import chart_lanes

    sc = scenario("parametric_roll", params)
    stability(params, sc.excitation, "soft", settle_periods=10)  # build and load once
    orbit_s = median_time(
        lambda: stability(params, sc.excitation, "soft", settle_periods=10), 3 if quick else 7
    )
    profile = orbit_profile(params, sc.excitation, 3 if quick else 7)
    law = Passive(k_z=float(params.damping_min[0]))
    simulate(params, sc.excitation, law, t_end=60.0)
    sim_s = median_time(lambda: simulate(params, sc.excitation, law, t_end=60.0), 3)
    # the command line's default chart: 40 x 30 points over 0.3-3 Hz and 5-40 mm
    nf, na = (3, 2) if quick else (40, 30)
    f, a = np.linspace(0.3, 3.0, nf), np.linspace(0.005, 0.04, na)
    width = chart_lanes(params, "z", True, True)  # the lane libraries built, before timing
    times: dict[bool, list[float]] = {True: [], False: []}
    charts = {}
    for _ in range(1 if quick else PAIRS):
        for lanes in (True, False):
            t0 = time.perf_counter()
            charts[lanes] = stability_chart(params, "heave", f, a, "soft", workers=2, lanes=lanes)
            times[lanes].append(time.perf_counter() - t0)
    ratios = [one / lanes for lanes, one in zip(times[True], times[False], strict=True)]
    chart_s = float(np.median(times[True]))
    return {
        "orbit_s": orbit_s,
        "orbit_profile_s": profile,
        "simulation_60s_s": sim_s,
        "orbit_speedup_vs_simulation": sim_s / orbit_s,
        "chart_points": nf * na,
        "chart_lanes": width,
        "chart_s": chart_s,
        "chart_lanes_s": times[True],
        "chart_one_point_at_a_time_s": times[False],
        "chart_one_point_at_a_time_over_lanes": {
            "median_of_pairs": float(np.median(ratios)),
            "min": float(min(ratios)),
            "max": float(max(ratios)),
        },
        "chart_lanes_agree": chart_agreement(charts[True], charts[False]),
        "chart_speedup_vs_simulation": sim_s * nf * na / chart_s,
    }


#: Pairs of 40 x 30 charts (in lanes, one point at a time) the benchmark times [-].
PAIRS = 2


def orbit_profile(params: CabParams, sine, repeats: int) -> dict:
    """Where one orbit's time goes (:func:`floquet_timings`' orbit): the settling (10
    periods of the settling map), one period map with sensitivities, how many the search
    evaluated, and the rest (Newton's linear algebra, the multipliers, Python) [s]."""
    from cabctl.floquet import stability
    from cabctl.floquet.cab_period_map import settle
    from cabctl.floquet.cab_stability import OrbitSearch, resolve_damping

    k = resolve_damping(params, "soft")
    search = OrbitSearch(params, sine, k, True, False)
    settling = settle(search.coarse, search.period, search.forcing, 10, early=False)
    settle_s = median_time(
        lambda: settle(search.coarse, search.period, search.forcing, 10, early=False), repeats
    )
    map_s = median_time(lambda: search.map(settling.state, search.period, search.forcing), repeats)
    counted = {"maps": 0}
    answer = search.answer

    def counting(request):
        counted["maps"] += request[0] == "variational"
        return answer(request)

    search.answer = counting
    search.shoot(settling.state)
    total = median_time(lambda: stability(params, sine, "soft", settle_periods=10), repeats)
    maps = counted["maps"]
    return {
        "total": total,
        "settling_10_periods": settle_s,
        "period_map_with_sensitivities": map_s,
        "period_maps": maps,
        "rest": total - settle_s - maps * map_s,
    }


def chart_agreement(lanes, one) -> dict:
    """How the chart in lanes agrees with the one-point-at-a-time chart: points whose
    verdict texts differ, and the largest relative difference of ``max_multiplier`` and
    of the growth rate where both have one."""
    differ = 0
    for name in ("found_by", "kind", "motion", "no_verdict_kind"):
        differ += int((getattr(lanes, name) != getattr(one, name)).sum())
    both = np.isfinite(lanes.max_multiplier) & np.isfinite(one.max_multiplier)
    mu = np.abs(lanes.max_multiplier - one.max_multiplier)[both] / one.max_multiplier[both]
    rate = np.abs(lanes.growth_rate_per_s - one.growth_rate_per_s)[both]
    rate = rate / np.abs(one.growth_rate_per_s[both])
    return {
        "text_fields_differing": differ,
        "verdicts_differing": int((lanes.no_orbit != one.no_orbit).sum())
        + int((lanes.unstable != one.unstable).sum()),
        "max_multiplier_relative": float(mu.max()) if mu.size else 0.0,
        "growth_rate_relative": float(rate.max()) if rate.size else 0.0,
    }


def spread_and_stiffness(base: CabParams, n: int) -> list[CabParams]:
    """``n`` x ``n`` designs of ``base``: mounts moved out by -5 .. +8 % in x and y, bellow
    volumes divided by 0.8 .. 1.4 (stiffer)."""
    import dataclasses

    designs = []
    for spread in np.linspace(-0.05, 0.08, n):
        for stiffness in np.linspace(0.8, 1.4, n):
            mounts = tuple(
                dataclasses.replace(
                    m,
                    position=(
                        m.position[0] * (1 + spread),
                        m.position[1] * (1 + spread),
                        m.position[2],
                    ),
                    spring=dataclasses.replace(m.spring, volume=m.spring.volume / stiffness),
                )
                for m in base.mounts
            )
            designs.append(
                dataclasses.replace(base, mounts=mounts, name=f"{spread:+.3f} {stiffness:.2f}")
            )
    return designs


def metrics_chunk_seconds(engine, params: CabParams, frames: np.ndarray):
    """``run()``: the wall time of the metrics chunk's calls for 10 s of ``params`` [s]."""
    law = Passive()
    n = engine.control_steps(10.0)
    n_chunks = engine.padded(n) // engine.chunk_steps
    width = frames.shape[0] // n_chunks
    plan, chunk, _ = engine.metrics_chunk(None)
    s0, law_params = engine.initial_state(np.zeros(12), law), engine.parameter_vector(law)
    cab = engine.cab_vector(params)
    active = np.ones(engine.chunk_steps)
    s_in, s_out = s0.copy(), np.empty_like(s0)
    a_in = np.zeros(plan.size + 18)
    a_out = np.empty_like(a_in)
    buf, evaluate = chunk.buffer()
    for i, array in ((0, s_in), (1, a_in), (3, active), (4, law_params)):
        buf.set_arg(i, memoryview(array))
    if engine.parametric:
        buf.set_arg(5, memoryview(cab))
    buf.set_res(0, memoryview(s_out))
    buf.set_res(1, memoryview(a_out))

    def run() -> float:
        s_in[:], a_in[:] = s0, 0.0
        start = time.perf_counter()
        for c in range(n_chunks):
            buf.set_arg(2, memoryview(frames[c * width : (c + 1) * width]))
            evaluate()
            s_in[:], a_in[:] = s_out, a_out
        return time.perf_counter() - start

    return run


def design_sweep_timings(params: CabParams, quick: bool) -> dict:
    """A design sweep of 10 s runs on the parametric step (one library), and the step's
    cost against the constant-folded one's (alternating, one process)."""
    from cabctl.sim.library_cache import compile_counts

    designs = spread_and_stiffness(params, 4 if quick else 10)
    before = compile_counts()
    first = sweep(designs, EXCITATION, t_end=10.0, lanes=False)
    compiles_first = compile_counts()["compiles"] - before["compiles"]
    times = []
    for _ in range(2 if quick else 5):
        start = time.perf_counter()
        again = sweep(designs, EXCITATION, t_end=10.0, lanes=False)
        times.append(time.perf_counter() - start)
    constant, parametric = get_engine(params), get_engine(params, parametric=True)
    frames = EXCITATION.inputs(constant.block_times(constant.control_steps(10.0)), params)
    runs = {"constant": metrics_chunk_seconds(constant, params, frames)}
    runs["parametric"] = metrics_chunk_seconds(parametric, params, frames)
    step = {"constant": [], "parametric": []}
    for _ in range(3 if quick else 15):
        for name, run in runs.items():
            step[name].append(run())
    c, p = np.array(step["constant"]), np.array(step["parametric"])
    return {
        "designs": len(designs),
        "libraries": again.info["libraries"],
        "compiles_first_sweep": compiles_first,
        "compiles_again": again.info["compiles"],
        "sweep_s_median": float(np.median(times)),
        "designs_per_s": len(designs) / float(np.median(times)),
        "designs_per_s_best": len(designs) / float(np.min(times)),
        "metrics_chunk_10s_s": {
            "constant": {"min": float(c.min()), "median": float(np.median(c))},
            "parametric": {"min": float(p.min()), "median": float(np.median(p))},
        },
        "parametric_over_constant": {
            "min": float(p.min() / c.min()),
            "median_of_pairs": float(np.median(p / c)),
        },
        "first_sweep_metrics_equal": bool(
            all(np.array_equal(first.metrics[k], again.metrics[k]) for k in first.metrics)
        ),
    }


def floquet_design_timings(params: CabParams, quick: bool) -> dict:
    """The Floquet period map (one period at the parametric-roll point, k_min, from its
    orbit) on the parametric chunk against the constant-folded one, alternating in one
    process; then the design metric ``floquet_growth_rate_per_s`` of the heave case at
    k_min (settled from rest, then Newton) for each design of a spread-and-stiffness
    sweep, the library already loaded, and the compiles and loads over those designs."""
    from cabctl.design.design_metrics import StabilityCase, design_values, load_period_map
    from cabctl.design.scenarios import scenario
    from cabctl.floquet import stability
    from cabctl.floquet.cab_period_map import compiled_period_map, forcing_parameters
    from cabctl.floquet.cab_stability import resolve_damping
    from cabctl.sim.library_cache import compile_counts

    metric = "floquet_growth_rate_per_s"
    sine = scenario("parametric_roll", params).excitation
    period = 1.0 / sine.frequency_hz
    forcing = forcing_parameters(sine, resolve_damping(params, "soft"))
    maps = {
        name: compiled_period_map(params, sine.axis, True, period, parametric=name == "parametric")
        for name in ("constant", "parametric")
    }
    x0 = stability(params, sine, "soft").orbit.x0
    seconds = {name: [] for name in maps}
    for _ in range(3 if quick else 15):
        for name, (period_map, _) in maps.items():
            start = time.perf_counter()
            for _ in range(5):
                period_map(x0, period, forcing)
            seconds[name].append((time.perf_counter() - start) / 5)
    c, p = np.array(seconds["constant"]), np.array(seconds["parametric"])
    case = StabilityCase(Sine(amplitude_m=0.035, frequency_hz=sine.frequency_hz))
    designs = spread_and_stiffness(params, 2 if quick else 4)
    load_period_map(params, case)  # the libraries the metric runs on, as a study does first
    before = compile_counts()
    per_design, rates = [], []
    for design in designs:
        start = time.perf_counter()
        rates.append(design_values(design, case, [metric])[0][metric])
        per_design.append(time.perf_counter() - start)
    after = compile_counts()
    return {
        "period_map_s": {
            "constant": {"min": float(c.min()), "median": float(np.median(c))},
            "parametric": {"min": float(p.min()), "median": float(np.median(p))},
            "steps": maps["constant"][1],
        },
        "parametric_over_constant": {
            "min": float(p.min() / c.min()),
            "median_of_pairs": float(np.median(p / c)),
        },
        "designs": len(designs),
        "metric_per_design_s": {
            "median": float(np.median(per_design)),
            "min": float(np.min(per_design)),
            "max": float(np.max(per_design)),
        },
        "growth_rate_per_s": {"min": float(np.nanmin(rates)), "max": float(np.nanmax(rates))},
        "no_orbit": int(np.isnan(rates).sum()),
        "compiles": after["compiles"] - before["compiles"],
        "library_loads": after["loads"] - before["loads"],
    }


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="out/benchmark", help="output folder")
    parser.add_argument("--quick", action="store_true", help="short horizons, few repeats")
    args = parser.parse_args(argv)
    quick = args.quick
    params = CabParams.default()
    t_end = 10.0
    t_base = 0.5 if quick else 10.0  # the baseline horizon; its time is scaled to 10 s
    repeats = 2 if quick else 11
    n_sweep = 20 if quick else 200

    m = round(DEFAULT_CONTROL_PERIOD / DEFAULT_DT)  # sub-steps per control step
    cases = {}
    for name, law in (("passive", None), ("skyhook", SKYHOOK)):
        simulate(params, EXCITATION, law, t_end=t_end)  # compile (or load) once
        # interleaved, so that engine and baseline see the same (varying) machine
        engine_runs, base_runs = [], []
        for _ in range(1 if quick else 3):
            engine_runs.append(
                median_time(lambda law=law: simulate(params, EXCITATION, law, t_end), repeats)
            )
            start = time.perf_counter()
            base_peak = baseline_solve_ivp(params, t_base, skyhook=law is not None)
            base_runs.append(time.perf_counter() - start)
        engine_s = float(np.median(engine_runs))
        base_s = float(np.median(base_runs)) * t_end / t_base
        roll = simulate(params, EXCITATION, law, t_end=t_base).outputs["theta"]
        engine_peak = float(np.abs(roll[m::m]).max())  # at the control instants, as above
        cases[name] = {
            "baseline_solve_ivp_rk45_s": base_s,
            "engine_simulate_s": engine_s,
            "speedup_vs_solve_ivp": base_s / engine_s,
            "peak_roll_rad": {"baseline": base_peak, "engine": engine_peak},
            "peak_roll_relative_difference": abs(engine_peak - base_peak) / base_peak,
        }
    # the chunk as a C loop over the step (the engine's) against CasADi's mapaccum
    engine = get_engine(params, SKYHOOK)
    loop = engine.chunk
    nested = compiled(chain(engine.step, engine.chunk_steps, *RECORD_CHAIN, "cab_chunk_mapaccum"))
    calls, timer = {"c_loop": [], "mapaccum": []}, ChunkCalls(params, t_end)
    for _ in range(3 * repeats):
        calls["c_loop"].append(timer.seconds(loop))
        calls["mapaccum"].append(timer.seconds(nested))
    loop_s, nested_s = (float(np.median(v)) for v in calls.values())
    timer.seconds(loop)
    loop_record = timer.record.copy()
    timer.seconds(nested)
    identical = bool(np.array_equal(loop_record, timer.record))  # same operations, same order
    controllers = [Passive(k_z=k) for k in np.linspace(500.0, 8000.0, n_sweep)]
    # one run per compiled call (the exact path), and sweep's default (vector lanes where
    # they pay: sweep(lanes=None)), alternating
    sweep(params, EXCITATION, controllers, t_end=t_end, lanes=False)  # build once
    default = sweep(params, EXCITATION, controllers, t_end=t_end)
    sweep_runs, default_runs = [], []
    for _ in range(1 if quick else 3):
        sweep_runs.append(
            median_time(
                lambda: sweep(params, EXCITATION, controllers, t_end=t_end, lanes=False),
                max(1, repeats // 3),
            )
        )
        default_runs.append(
            median_time(
                lambda: sweep(params, EXCITATION, controllers, t_end=t_end), max(1, repeats // 3)
            )
        )
    sweep_s, default_s = float(np.median(sweep_runs)), float(np.median(default_runs))
    cached_first = first_run_in_new_process(os.environ.get("CABCTL_CACHE", ""))
    with tempfile.TemporaryDirectory() as empty:
        cold_first = first_run_in_new_process(empty)

    floquet = floquet_timings(params, quick)
    designs = design_sweep_timings(params, quick)
    floquet_designs = floquet_design_timings(params, quick)

    result = {
        "floquet": floquet,
        "design_sweep": designs,
        "floquet_design_metric": floquet_designs,
        "machine": {"cpus": os.cpu_count()},
        "horizon_s": t_end,
        "quick": quick,
        "repeats": repeats,
        "baseline_horizon_simulated_s": t_base,
        **cases["passive"],
        "closed_loop_skyhook": cases["skyhook"],
        "compiled_calls_s": {"c_loop": loop_s, "mapaccum": nested_s},
        "compiled_calls_identical": identical,
        "sweep_runs": n_sweep,
        "sweep_s": sweep_s,
        "sweep_sims_per_s": n_sweep / sweep_s,
        "sweep_default_sims_per_s": n_sweep / default_s,
        "sweep_default_lanes": default.info["lanes"],
        "new_process_first_simulation_cached_s": cached_first,
        "new_process_first_simulation_empty_cache_s": cold_first,
        "compile_cost_s": cold_first - cached_first,
    }
    print(f"10 s of simulation, default cab, {EXCITATION.to_spec()}")
    for name, case in cases.items():
        print(f"  {name}:")
        print(
            f"    solve_ivp RK45, numpy rhs, restarted per 5 ms step : "
            f"{case['baseline_solve_ivp_rk45_s'] * 1e3:9.1f} ms"
        )
        print(
            f"    cabctl.simulate (fused, compiled)                  : "
            f"{case['engine_simulate_s'] * 1e3:9.1f} ms"
        )
        print(
            f"    speed-up                                            : "
            f"{case['speedup_vs_solve_ivp']:9.0f} x"
        )
        print(
            f"    peak roll, engine vs baseline                      : "
            f"{100 * case['peak_roll_relative_difference']:9.2f} % apart"
        )
    print(
        f"  compiled calls alone, skyhook: C loop / mapaccum    : "
        f"{loop_s * 1e3:.2f} ms / {nested_s * 1e3:.2f} ms ({nested_s / loop_s:.2f} x), "
        f"{'identical' if identical else 'DIFFERENT'} records"
    )
    print(
        f"  sweep of {n_sweep} runs, 2 threads                      : "
        f"{n_sweep / sweep_s:9.0f} sims/s one per call, {n_sweep / default_s:.0f} by "
        f"default ({default.info['lanes']} lane(s) per call)"
    )
    print(
        f"  first simulation in a new process, cache warm/empty : "
        f"{cached_first:.2f} s / {cold_first:.2f} s"
    )
    print(
        f"  Floquet: one orbit (settled guess) / 60 s simulation : "
        f"{floquet['orbit_s'] * 1e3:.0f} ms / {floquet['simulation_60s_s'] * 1e3:.0f} ms"
    )
    op = floquet["orbit_profile_s"]
    print(
        f"  Floquet: the orbit's time, settling / period maps   : "
        f"{op['settling_10_periods'] * 1e3:.1f} ms / {op['period_maps']} x "
        f"{op['period_map_with_sensitivities'] * 1e3:.1f} ms, the rest "
        + (f"{op['rest'] * 1e3:.1f} ms" if op["rest"] > 0 else "about 0 (medians timed apart)")
    )
    ratio = floquet["chart_one_point_at_a_time_over_lanes"]
    print(
        f"  Floquet: {floquet['chart_points']}-point chart on 2 processes    : "
        f"{floquet['chart_s']:.1f} s in {floquet['chart_lanes']} lanes, "
        f"{floquet['chart_speedup_vs_simulation']:.0f} x faster than a 60 s simulation per "
        f"point; one point at a time {ratio['median_of_pairs']:.2f} x as long (median of "
        f"pairs, {ratio['min']:.2f}-{ratio['max']:.2f})"
    )

    ratio = designs["parametric_over_constant"]
    print(
        f"  design sweep, {designs['designs']} designs of 10 s, 2 threads : "
        f"{designs['designs_per_s']:9.0f} designs/s, {designs['libraries']} library, "
        f"{designs['compiles_first_sweep']} compile(s) (then {designs['compiles_again']})"
    )
    print(
        f"  metrics chunk 10 s, parametric / constant step      : "
        f"{ratio['min']:.2f} x (min), {ratio['median_of_pairs']:.2f} x (median of pairs)"
    )
    fd = floquet_designs
    print(
        f"  Floquet period map, parametric / constant chunk     : "
        f"{fd['parametric_over_constant']['min']:.2f} x (min), "
        f"{fd['parametric_over_constant']['median_of_pairs']:.2f} x (median of pairs); "
        f"{fd['period_map_s']['constant']['median'] * 1e3:.1f} / "
        f"{fd['period_map_s']['parametric']['median'] * 1e3:.1f} ms"
    )
    label = f"  floquet_growth_rate_per_s, {fd['designs']} designs"
    print(
        f"{label:<54}: "
        f"{fd['metric_per_design_s']['median'] * 1e3:.0f} ms a design (median), "
        f"{fd['compiles']} compile(s), {fd['library_loads']} load(s)"
    )

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "benchmark.json").write_text(json.dumps(result, indent=2))
    fig = Figure(figsize=(9, 4.5), layout="constrained")
    ax = fig.add_subplot()
    labels, values, colors = [], [], []
    for name, case in cases.items():
        labels += [f"solve_ivp RK45\n{name}", f"cabctl.simulate\n{name}"]
        values += [case["baseline_solve_ivp_rk45_s"] * 1e3, case["engine_simulate_s"] * 1e3]
        colors += ["0.6", "tab:blue"]
    labels.append("sweep, per run\n(2 threads)")
    values.append(sweep_s / n_sweep * 1e3)
    colors.append("tab:green")
    bars = ax.bar(labels, values, color=colors)
    ax.bar_label(bars, labels=[f"{v:.1f} ms" for v in values])
    ax.set_yscale("log")
    ax.set_ylabel("wall time per 10 s simulation [ms]")
    speedups = ", ".join(f"{n} {c['speedup_vs_solve_ivp']:.0f}x" for n, c in cases.items())
    ax.set_title(f"Engine speed, medians (speed-up: {speedups})")
    fig.savefig(out / "benchmark.png", dpi=110)
    return result


if __name__ == "__main__":
    main()
