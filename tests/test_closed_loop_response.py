"""The closed-loop frequency response (frequency_response(..., law=...): a stepped sine on
the closed-loop period map, cabctl.floquet.closed_loop_response) against long simulations
(cabctl.simulate and stepped_sine_response: the engine's compiled chunks, not the period
map) and through the command line."""

from __future__ import annotations

import dataclasses
import json
import math
import subprocess
import sys

import numpy as np
import pytest

from cabctl import CabParams, ParameterError, simulate
from cabctl.excitation import Sine
from cabctl.floquet import RESPONSE_ROWS, frequency_response, stepped_sine_response
from cabctl.floquet.closed_loop import closed_loop_map
from cabctl.floquet.closed_loop_response import (
    CONTINUED,
    SETTLED,
    closed_loop_plan,
    stepped_frequencies,
)
from controllers import ClippedLQ, Passive, SkyhookContinuous, SkyhookOnOff

CAB = CabParams.default()

#: Rows compared with simulation.
ROWS = ("z", "seat_acceleration_z", "stroke_front_left", "stroke_rear_left")
#: Amplitudes against simulation, relative: the response settles until its change over a
#: period is 1e-3 of the transient's largest (cabctl.floquet.closed_loop.settled), so an
#: amplitude is that close to the steady one; measured 3e-4 at worst (the first point up,
#: settled from rest) and 5e-4 (a point just past a jump), 1e-6 to 1e-13 elsewhere.
RTOL = 2e-3


def simulated_amplitudes(law, sine: Sine, periods: int = 60) -> dict[str, float]:
    """Half the peak-to-peak of each of :data:`ROWS` over the last period of a simulation of
    ``periods`` periods of ``sine`` from rest (the cab's slowest mode at k_min decays by
    1e-3 in 61 periods at 1.2 Hz)."""
    T = 1.0 / sine.frequency_hz
    run = simulate(CAB, dataclasses.replace(sine, ramp_s=0.0), law, t_end=periods * T)
    t = np.asarray(run.t)
    last = t >= t[-1] - T - 1e-9
    return {r: 0.5 * float(np.ptp(np.asarray(run.outputs[r])[last])) for r in ROWS}


@pytest.mark.parametrize(
    "law, amplitude, span, method, found",
    [
        (SkyhookOnOff(), 0.02, (1.0, 1.4), "lyapunov", {SETTLED}),
        (SkyhookContinuous(), 0.035, (1.25, 1.45), "ad", {SETTLED, CONTINUED}),
    ],
)
def test_closed_loop_amplitudes_are_what_long_simulations_show(law, amplitude, span, method, found):
    """Each point of a two-frequency stepped sine, up and down, against a 60-period
    simulation from rest at the analysed frequency (a single response there): within
    :data:`RTOL`. A switching law's points are settled and judged by the Lyapunov pair; a
    continuous law's are continued from the neighbour's orbit where it converged to a
    stable one (all but the first here)."""
    fr = frequency_response(CAB, "heave", amplitude, span, law=law, points=2)
    assert fr.law.startswith(law.label) and fr.method == method
    assert fr.control_period_s == 5e-3 and len(fr.branches) == 2
    seen = set()
    for k, branch in enumerate(fr.branches):
        points = fr.closed_loop[k]
        assert points.direction == ("up", "down")[k]
        assert np.all(points.method == method) and np.all(branch.stable)
        seen |= set(points.found.tolist())
        for i, w in enumerate(branch.omega):
            f = w / (2 * math.pi)
            assert f == pytest.approx(1 / (points.control_steps[i] * 5e-3))
            sine = Sine(amplitude_m=amplitude, frequency_hz=f, pattern="heave")
            simulated = simulated_amplitudes(law, sine)
            for row in ROWS:
                assert fr.response(row, k)[i] == pytest.approx(simulated[row], rel=RTOL), row
    assert seen == found
    assert fr.hysteresis_hz().size == 0  # one response at each frequency
    doc = json.loads(json.dumps(fr.to_dict()))
    assert doc["law"] == fr.law and doc["closed_loop"]["method"] == [method] * 2
    assert doc["secondary"][0]["closed_loop"]["direction"] == "down"


def test_a_smooth_law_jumps_where_a_stepped_simulation_does(tmp_path):
    """A passive k_min damper as a law under 35 mm of heave, stepped over 1.2-1.62 Hz: the
    open loop's heave resonance is bent over by the stops, with folds at 1.243 and 1.574 Hz
    (docs/results.md). Up from rest the cab stays on the large response through 1.41 Hz
    and drops to the small one past the upper fold; down it stays on the small one through
    1.41 Hz and jumps back up below the lower fold. The same steps simulated
    (:func:`stepped_sine_response`, 100 periods a step, each from the last one's state: a
    passive law keeps no state of its own) give every amplitude within 5e-3 and the same
    hysteresis: the point just past the jump down lies next to the fold at 1.243 Hz, where a
    multiplier near +1 makes the simulation converge slowly (its seat acceleration 100
    periods after the jump measured 2.4e-3 from the orbit's, 4e-3 after 60 periods; the
    other points within 1e-4). The symmetric cab's response at 1.2 Hz is unstable in roll
    (+1.02 1/s), but under pure heave its roll stays zero (to round-off), in both."""
    law = Passive(k_z=float(CAB.damping_min[0]))
    done = []
    fr = frequency_response(
        CAB, "heave", 0.035, (1.2, 1.62), law=law, points=3, progress=lambda *c: done.append(c)
    )
    assert done == [(k, 6) for k in range(1, 7)]  # both sweeps' points
    f = fr.branches[0].omega / (2 * math.pi)
    np.testing.assert_allclose(f, [1 / (167 * 5e-3), 1 / (142 * 5e-3), 1 / (123 * 5e-3)])
    rig = stepped_sine_response(CAB, "heave", 0.035, f, law.k_z, settle_periods=100)
    mine = fr.stepped_sine()
    np.testing.assert_allclose(mine.omega_down, rig.omega_down)
    pairs = ((mine.amplitude_up, rig.amplitude_up), (mine.amplitude_down, rig.amplitude_down))
    for ours, theirs in pairs:
        for row in ROWS:
            i = RESPONSE_ROWS.index(row)
            np.testing.assert_allclose(ours[:, i], theirs[:, i], rtol=5e-3)
    assert fr.hysteresis_hz("z").tolist() == pytest.approx([f[1]])  # up large, down small
    z = RESPONSE_ROWS.index("z")
    assert mine.amplitude_up[1, z] > 1.15 * mine.amplitude_down[1, z]
    assert rig.amplitude_up[1, z] > 1.15 * rig.amplitude_down[1, z]
    assert not fr.branches[0].stable[0] and fr.closed_loop[0].growth_rate_per_s[0] > 0.5
    assert np.all(fr.response("theta", 0) < 1e-12)  # round-off of the Newton steps [rad]
    fr.plot(sweep=rig).savefig(tmp_path / "response.png")


def test_bad_closed_loop_response_input_is_rejected_naming_it():
    with pytest.raises(ParameterError, match=r"damping = 'soft' with law = passive"):
        frequency_response(CAB, "heave", 0.01, (1.0, 1.2), "soft", law=Passive())
    with pytest.raises(ParameterError, match=r"points = 1 \[-\]: must be >= 2"):
        frequency_response(CAB, "heave", 0.01, (1.0, 1.2), law=Passive(), points=1)
    with pytest.raises(ParameterError, match=r"method = 'newton'"):
        frequency_response(CAB, "heave", 0.01, (1.0, 1.2), law=Passive(), method="newton")
    with pytest.raises(ParameterError, match=r"points, method, settings: only with law"):
        frequency_response(CAB, "heave", 0.01, (1.0, 1.2), points=5)
    plans = []

    def refuse(plan):
        plans.append(plan)
        raise RuntimeError("planned")

    with pytest.raises(RuntimeError, match="planned"):  # before any work
        frequency_response(CAB, "heave", 0.01, (1.0, 1.5), law=SkyhookOnOff(), on_plan=refuse)
    assert plans[0].count == 2 * 11 and plans[0].seconds == pytest.approx(22 * 3.7)


def test_the_stepped_frequencies_are_distinct_periodic_ones():
    f = stepped_frequencies((1.0, 2.0), None, 5e-3)
    assert f.size == 21 and f[0] == 1.0 and f[-1] == 2.0
    steps = [round(1 / (v * 5e-3)) for v in stepped_frequencies((3.0, 6.0), 200, 5e-3)]
    assert len(steps) == len(set(steps)) < 200  # neighbours of one n left out
    plan = closed_loop_plan(8, "lyapunov")
    assert plan.count == 8 and plan.what == "closed-loop frequency response"


def test_the_map_names_a_law_vector_state_entry_by_entry():
    names = closed_loop_map(CAB, ClippedLQ()).state_names
    assert names[16:18] == ("seat_filter_0", "seat_filter_1") and len(names) == 16 + 14


def test_frequency_response_command_takes_a_law_and_sizes_its_work(tmp_path):
    def run(*args):
        return subprocess.run(
            [sys.executable, "-m", "cabctl", "frequency-response", *args],
            capture_output=True,
            text=True,
            timeout=600,
        )

    res = run(
        "--law", "skyhook_on_off", "--f-span", "1:1.4", "--points", "3", "--dry-run", "--json"
    )
    assert res.returncode == 0, res.stderr
    plan = json.loads(res.stdout)["plan"]
    assert plan["count"] == 6 and plan["what"] == "closed-loop frequency response"
    for args, message in (
        (("--law", "skyhook_on_off", "--damping", "soft"), "--law and --damping"),
        (("--law", "skyhook_on_off", "--main-only"), "--law and --main-only"),
        (("--method", "ad"), "--method ad: only with --law"),
        (("--points", "4"), "--points 4: only with --law"),
        (("--law", "no_such_law"), "no_such_law"),
        (("--sensors", "default"), "--sensors: only with --law"),
        (("--law", "skyhook_on_off", "--sensors", "defualt"), "unknown set 'defualt'"),
    ):
        res = run(*args, "--dry-run")
        assert res.returncode == 2 and res.stderr.startswith("error: ") and message in res.stderr
    out = tmp_path / "out"
    args = ("--law", "skyhook_on_off", "--amplitude", "0.02", "--f-span", "1:1.4")
    res = run(*args, "--points", "2", "--json", "--out", str(out))
    assert res.returncode == 0, res.stderr
    doc = json.loads(res.stdout)
    assert doc["law"].startswith("skyhook on-off") and doc["method"] == "lyapunov"
    assert doc["closed_loop"]["found"] == ["settled", "settled"]
    assert doc["stable"] == [True, True] and len(doc["secondary"]) == 1
    assert (out / "frequency_response.png").exists() and (out / "frequency_response.json").exists()


def test_a_point_without_a_verdict_keeps_its_amplitude_and_says_why():
    """Continuous skyhook under 35 mm of heave by AD alone: at 1.3158 Hz its kink stalls
    Newton's method both from the settled response and from the neighbour's orbit, at
    1.3245 Hz it converges. The point without a verdict keeps its settled amplitude (within
    1 % of its neighbour's, 0.66 % away in frequency), its rate is NaN, its failure is on
    the branch, and the JSON holds None for its multiplier."""
    from cabctl.cli.document import dumps

    fr = frequency_response(
        CAB, "heave", 0.035, (1.3158, 1.3245), law=SkyhookContinuous(), method="ad", points=2
    )
    up = fr.closed_loop[0]
    assert up.method.tolist() == ["", "ad"] and np.isnan(up.growth_rate_per_s[0])
    assert "no verdict" in up.found_by[0] and "did not converge" in up.found_by[0]
    z = fr.response("z", 0)
    assert z[0] == pytest.approx(z[1], rel=0.01)
    assert fr.branches[0].failures and not fr.branches[0].stable[0]
    doc = json.loads(dumps(fr.to_dict()))
    assert doc["max_multiplier"][0] is None and doc["closed_loop"]["growth_rate_per_s"][0] is None


def simulated_stepped_sine(law, amplitude, frequencies, periods: int = 100):
    """A rig's stepped sine under ``law`` by simulation: up through ``frequencies`` [Hz]
    from rest and back down, each step ``periods`` periods from the previous step's cab
    state (the damper and the law restart from their initial state, a transient the
    periods outlast); the heave amplitude over each step's last period [m]."""

    def sweep(order, x):
        amplitudes = []
        for f in order:
            sine = Sine(amplitude_m=amplitude, frequency_hz=f, pattern="heave", ramp_s=0.0)
            run = simulate(CAB, sine, law, t_end=periods / f, x0=x)
            t = np.asarray(run.t)
            last = t >= t[-1] - 1.0 / f - 1e-9
            amplitudes.append(0.5 * float(np.ptp(np.asarray(run.outputs["z"])[last])))
            x = np.asarray(run.x)[-1]
        return np.array(amplitudes), x

    up, x = sweep(frequencies, None)
    down, _ = sweep(frequencies[::-1], x)
    return up, down[::-1]


@pytest.mark.slow
def test_a_weak_continuous_skyhook_jumps_where_a_simulated_rig_does():
    """Continuous skyhook at a weak k_sky (300 N s/m) under 35 mm of heave, stepped over
    1.20, 1.41 and 1.63 Hz: the bent heave resonance survives it, so up from rest the cab
    stays on the large response at 1.41 Hz (68.9 mm of heave) and down on the small one
    (58.6 mm). On its kink Newton's method stalls or its orbit fails the check (the
    verdicts are the Lyapunov pair's), and the responses are not exactly periodic: a rig
    simulated step by step (100 periods a step) gives the same hysteresis and every heave
    amplitude within 3 % (measured 1.9 % at worst, at 1.20 Hz down, just past the jump;
    0.6 % up, 0.3 % elsewhere)."""
    law = SkyhookContinuous(k_sky=300.0)
    fr = frequency_response(CAB, "heave", 0.035, (1.2, 1.62), law=law, points=3)
    sweep = fr.stepped_sine()
    z = RESPONSE_ROWS.index("z")
    up, down = sweep.amplitude_up[:, z], sweep.amplitude_down[::-1, z]
    f = sweep.omega_up / (2 * math.pi)
    assert fr.hysteresis_hz("z").tolist() == pytest.approx([f[1]])
    assert up[1] > 1.1 * down[1]
    rig_up, rig_down = simulated_stepped_sine(law, 0.035, f)
    assert rig_up[1] > 1.1 * rig_down[1]
    np.testing.assert_allclose(up, rig_up, rtol=0.03)
    np.testing.assert_allclose(down, rig_down, rtol=0.03)
