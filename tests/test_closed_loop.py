"""Closed-loop Floquet stability under a control law (cabctl.floquet.closed_loop and
stability(..., law=...)) against the open loop, against each other and against long
simulations (cabctl.simulate: the engine's compiled chunks, not the period map)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cabctl import CabParams, ParameterError, simulate
from cabctl.core.signals import MOUNT_NAMES
from cabctl.excitation import Sine
from cabctl.floquet import stability, stability_chart
from cabctl.floquet.closed_loop import is_switching, periodic_frequency, resolve_method
from controllers import (
    ADD,
    SHADD,
    ClippedLQ,
    Groundhook,
    H2Law,
    LyapunovBangBang,
    LyapunovTriggered,
    ModelPredictive,
    Passive,
    PassiveHard,
    PassiveSoft,
    PreviewLQ,
    SkyhookContinuous,
    SkyhookOnOff,
)
from controllers.estimators import OnSensors
from controllers.sensing import SensorSet

CAB = CabParams.default()


def roll_envelope(s, law, roll: float = 1e-3, t_end: float = 20.0, x0=None):
    """The largest |theta_b - theta_a| in each forcing period [rad] and its times [s]: two
    simulations of the analysed sine under ``law`` from the settled cab state (``x0``,
    default the orbit's), the second with ``roll`` [rad] added."""
    T = s.period_s
    x = np.array(s.orbit.x0[:12] if x0 is None else x0, dtype=float)
    a = simulate(CAB, s.excitation, law, t_end=t_end, x0=x)
    x[3] += roll
    b = simulate(CAB, s.excitation, law, t_end=t_end, x0=x)
    d = np.abs(np.asarray(b.outputs["theta"]) - np.asarray(a.outputs["theta"]))
    period = np.floor(np.asarray(a.t) / T).astype(int)
    envelope = np.array([d[period == k].max() for k in range(period.max())])
    return (np.arange(envelope.size) + 0.5) * T, envelope


def settled_state(law, sine: Sine, seconds: float = 40.0) -> np.ndarray:
    """The cab state after a simulation of ``seconds`` [s] (whole periods) from rest."""
    periods = math.ceil(seconds * sine.frequency_hz)
    return np.asarray(simulate(CAB, sine, law, t_end=periods / sine.frequency_hz).x)[-1]


# ------------------------------------------------------------------------- declarations
@pytest.mark.parametrize(
    "law, switching",
    [
        (Passive(), False),
        (PassiveSoft(), False),
        (PassiveHard(), False),
        (SkyhookContinuous(), False),
        (Groundhook(), False),
        (Groundhook(on_off=True), True),
        (SkyhookOnOff(), True),
        (ADD(), True),
        (SHADD(), True),
        (LyapunovBangBang(), True),
        (LyapunovTriggered(), True),
        (LyapunovTriggered(base=SkyhookContinuous()), True),
        (ClippedLQ(), False),
        (PreviewLQ(), False),
        (PreviewLQ(preview=False), False),
        (H2Law(), False),
        (ModelPredictive(), True),
        (ModelPredictive(iterations=0), False),
        (LyapunovTriggered(base=ClippedLQ()), True),
        (OnSensors(law=SkyhookContinuous(), sensors=SensorSet.default()), True),
        (OnSensors(law=SkyhookOnOff(), sensors=SensorSet.default()), True),
    ],
)
def test_every_law_says_whether_it_switches_and_picks_its_method(law, switching):
    assert is_switching(law) is switching
    assert resolve_method(law, "auto") == ("lyapunov" if switching else "ad")
    assert resolve_method(law, "ad") == "ad"


def test_the_force_laws_command_jumps_only_where_its_force_is_zero():
    """Why the clipped force laws (ClippedLQ, PreviewLQ, H2Law) count as continuous: their
    command ``clip(k_0 - u / v_rel)`` jumps between k_min and k_max only across v_rel = 0
    (the guarded division's sign), where the force ``k v_rel`` is zero on both sides; it is
    continuous across a sign change of the demand ``u``."""
    import casadi as ca

    from controllers.optimal import clipped_damping

    u, v = ca.SX.sym("u"), ca.SX.sym("v")
    k = ca.Function("k", [u, v], [clipped_damping(u, v, 500.0, 500.0, 5000.0, 1e-4)[0]])
    for force in (50.0, -50.0):
        below, above = float(k(force, -1e-9)), float(k(force, 1e-9))
        assert {below, above} == {500.0, 5000.0}  # a jump across v_rel = 0 ...
        assert abs(below * -1e-9) < 1e-5 and abs(above * 1e-9) < 1e-5  # ... at no force
    for rate in (-0.05, 0.05):  # across u = 0 at v_rel != 0: continuous
        assert abs(float(k(1e-9, rate)) - float(k(-1e-9, rate))) < 1e-4


def test_model_predictive_projection_jumps_where_a_variable_reaches_a_bound():
    """Why ModelPredictive switches: an entry of the plan on its bound (0) with the gradient
    pushing out leaves the descent direction, and the exact step along the rest changes
    with it; the same entry 1e-9 off the bound moves the next iterate by a finite part of
    the damping range (measured 0.27 on this draw)."""
    law = ModelPredictive()
    problem = law.problem(CAB)
    k_min, k_max = np.array(CAB.damping_min), np.array(CAB.damping_max)
    rng = np.random.default_rng(1)
    jumps = []
    for _ in range(20):
        plan = rng.uniform(0, 1, 4 * law.horizon)
        x = rng.normal(0, [0.01] * 6 + [0.1] * 6)
        args = (x, np.zeros(24), k_min, plan[:4], np.array([1, 1, 1, 1e3, 1e-3, 1]), k_min, k_max)
        iterate = np.array(problem.iteration(plan, *args)).ravel()
        for i in np.flatnonzero(iterate == 0):
            moved = iterate.copy()
            moved[i] = 1e-9
            a = np.array(problem.iteration(iterate, *args)).ravel()
            b = np.array(problem.iteration(moved, *args)).ravel()
            jumps.append(np.abs(a - b).max())
    assert max(jumps) > 0.1


def test_a_supervisor_switches_if_its_base_does():
    """A wrapper that is itself continuous but supervises a switching law switches."""
    from dataclasses import dataclass
    from typing import ClassVar

    @dataclass(frozen=True)
    class Wrapper(SkyhookContinuous):
        switching: ClassVar[bool] = False

        def nested_laws(self):
            return {"base": SkyhookOnOff()}

    assert is_switching(Wrapper())


def test_the_sine_runs_at_the_nearest_frequency_of_whole_control_periods():
    for f in (0.3, 1.0, 1.3227, 2.7, 17.0):
        fn, n = periodic_frequency(f, 5e-3)
        assert n == round(1 / (f * 5e-3)) and fn * n * 5e-3 == pytest.approx(1.0, abs=1e-12)
        assert abs(fn - f) / f <= 0.5 * f * 5e-3 * (1 + 1e-9) / (1 - 0.5 * f * 5e-3)
    assert periodic_frequency(500.0, 5e-3) == (200.0, 1)  # at least one control period


def test_bad_closed_loop_input_is_rejected_naming_it():
    sine = Sine(amplitude_m=0.01, frequency_hz=1.2)
    with pytest.raises(ParameterError, match=r"damping = 'soft' with law = passive"):
        stability(CAB, sine, "soft", law=Passive())
    with pytest.raises(ParameterError, match=r"method = 'newton': expected one of auto, ad"):
        stability(CAB, sine, law=Passive(), method="newton")
    with pytest.raises(ParameterError, match=r"perturbation = -1"):
        stability(CAB, sine, law=SkyhookOnOff(), perturbation=-1.0)
    with pytest.raises(ParameterError, match=r"lyapunov_periods = 5 \[-\]"):
        stability(CAB, sine, law=SkyhookOnOff(), lyapunov_periods=5)
    with pytest.raises(TypeError, match=r"law = 'skyhook'"):
        stability(CAB, sine, law="skyhook")
    with pytest.raises(ParameterError, match=r"x_guess: expected 16 finite numbers"):
        stability(CAB, sine, law=Passive(), x_guess=[0.0] * 12)


# ------------------------------------------------------------ the open loop, reproduced
def test_passive_law_gives_the_open_loop_multipliers():
    """``law=Passive(k_z=k)`` against ``damping=k`` at the analysed sine (off the end
    stops): the twelve cab multipliers agree to 1e-6 (measured 2e-9: RK4 steps of 1 ms
    against the open loop's T / 864, both O(h^4) accurate on a smooth orbit), and the four
    of k_z are exactly 0 (a passive damper is set each step: its k_z does not depend on the
    last). A semi-active law's k_z would add exp(-T / tau_valve), about 1e-22 here."""
    sine = Sine(amplitude_m=0.012, frequency_hz=1.2, pattern="heave")
    closed = stability(CAB, sine, law=Passive(k_z=1000.0))
    assert closed.method == "ad" and closed.found_by.startswith("settled")
    assert closed.excitation.frequency_hz == pytest.approx(1 / (167 * 5e-3))
    assert closed.requested_frequency_hz == 1.2 and closed.control_steps == 167
    opened = stability(CAB, closed.excitation, 1000.0)
    mu = closed.multipliers
    assert np.all(mu[12:] == 0)
    np.testing.assert_allclose(np.abs(mu[:12]), np.abs(opened.multipliers), atol=1e-6)
    assert closed.growth_rate_per_s == pytest.approx(opened.growth_rate_per_s, rel=1e-5)
    assert closed.stable and closed.motion == opened.motion
    np.testing.assert_allclose(closed.orbit.x0[:12], opened.orbit.x0, atol=1e-7)
    np.testing.assert_allclose(closed.damping, 1000.0)
    doc = closed.to_dict()
    assert doc["method"] == "ad" and doc["control_steps"] == 167 and len(doc["state_names"]) == 16
    closed.plot().savefig(__import__("io").BytesIO(), format="png")


def test_the_lyapunov_pair_measures_the_ad_growth_rate_of_a_smooth_law():
    """Both methods on the default cab's parametric roll under a passive k_min damper (a
    real multiplier 1.46, through +1): the Lyapunov exponent of the pair equals ln|mu|/T
    to 1e-4 relative (measured 3e-6)."""
    sine = Sine(amplitude_m=0.035, frequency_hz=1.3227, pattern="heave")
    law = Passive(k_z=float(CAB.damping_min[0]))
    ad = stability(CAB, sine, law=law)
    lyapunov = stability(CAB, sine, law=law, method="lyapunov")
    assert lyapunov.method == "lyapunov" and lyapunov.orbit is None
    assert not ad.stable and not lyapunov.stable and ad.kind == lyapunov.kind == "fold"
    assert lyapunov.growth_rate_per_s == pytest.approx(ad.growth_rate_per_s, rel=1e-4)
    assert lyapunov.max_multiplier == pytest.approx(ad.max_multiplier, rel=1e-4)
    assert lyapunov.motion == "roll"
    lyapunov.plot().savefig(__import__("io").BytesIO(), format="png")


# ------------------------------------------------------------------------ simulation
def fitted_rate(t, envelope, linear: float) -> float:
    """The slope of ln(envelope) over 3 s on (the other multipliers' share gone), while the
    envelope has stayed below ``linear`` [rad] [1/s]."""
    use = (t > 3.0) & (np.maximum.accumulate(envelope) < linear)
    assert use.sum() >= 5
    return float(np.polyfit(t[use], np.log(envelope[use]), 1)[0])


def test_a_smooth_law_unstable_growth_rate_is_what_simulation_shows():
    """A passive k_min damper as a law, under 35 mm of heave at 1.32 Hz: unstable in roll
    (|mu| 1.46, 0.504 1/s, checked by the Lyapunov pair). The growth rate against the fit
    of ln of the roll envelope of a 1 urad roll added to the orbit in a 20 s simulation:
    within 5 % (measured 0.3 %). A 1 mrad roll leaves the linear range within three
    periods (it saturates near 9 mrad: measured envelopes 1, 2.8, 7.9, 9.1 mrad three
    periods apart), so it measures no growth rate; 1 urad stays below 1 mrad for 14 s."""
    law = Passive(k_z=float(CAB.damping_min[0]))
    s = stability(CAB, Sine(amplitude_m=0.035, frequency_hz=1.3227, pattern="heave"), law=law)
    assert s.method == "ad" and s.found_by.endswith("checked by the Lyapunov pair")
    assert not s.stable and s.motion == "roll"
    t, envelope = roll_envelope(s, law, roll=1e-6)
    assert fitted_rate(t, envelope, 1e-3) == pytest.approx(s.growth_rate_per_s, rel=0.05)


@pytest.mark.slow
def test_a_continuous_law_whose_orbit_is_not_its_settled_response_gets_the_measured_rate():
    """Continuous skyhook at a weak k_sky (300 N s/m) under 40 mm of heave at 1.45 Hz:
    Newton's method finds a periodic orbit (growth 0.225 1/s, its multipliers by AD equal
    central differences of the map to 2e-8), but the response settled from rest does not
    settle on it (it stays 0.017 kN s/m away in the rear k_z, changing by 0.008 a period):
    the law's kink. ``"auto"`` checks the orbit against the settled response's Lyapunov
    exponent (0.410 1/s) and gives that. A 1 urad roll added to the response settled in a
    40 s simulation grows at 0.347 1/s, added to the orbit's state at 0.40 1/s: the settled
    response is not periodic, so a 20 s run's growth depends on where on it the roll is
    added (hence 20 %), and is in any case far from the orbit's 0.225 1/s."""
    law = SkyhookContinuous(k_sky=300.0)
    sine = Sine(amplitude_m=0.04, frequency_hz=1.45, pattern="heave")
    s = stability(CAB, sine, law=law)
    assert s.method == "lyapunov" and "is not what the settled response does" in s.found_by
    assert stability(CAB, sine, law=law, method="ad").growth_rate_per_s < 0.8 * s.growth_rate_per_s
    t, envelope = roll_envelope(s, law, roll=1e-6, x0=settled_state(law, s.excitation))
    rate = fitted_rate(t, envelope, 1e-3)
    assert rate == pytest.approx(s.growth_rate_per_s, rel=0.20)
    assert abs(rate - s.growth_rate_per_s) < abs(rate - 0.225)


def test_a_smooth_law_stable_case_decays_in_simulation():
    """Continuous skyhook (default k_sky) where the soft passive cab rolls parametrically
    (35 mm at 1.32 Hz): stable, and a 1 mrad roll decays in simulation at about the rate
    the multiplier says (the envelope 20 s later below exp(0.5 rate 15 s) of its start;
    the rate itself is checked above and by the Lyapunov pair)."""
    law = SkyhookContinuous()
    s = stability(CAB, Sine(amplitude_m=0.035, frequency_hz=1.3227, pattern="heave"), law=law)
    assert s.stable and s.growth_rate_per_s < -0.3
    assert not stability(CAB, s.excitation, "soft").stable  # the open loop at k_min rolls
    t, envelope = roll_envelope(s, law)
    assert envelope[t > 15].max() < 1e-3 * np.exp(0.5 * s.growth_rate_per_s * 15)


#: On-off skyhook with a weak on state (650 N s/m, k_min 500): heave cases (amplitude
#: [m], frequency [Hz]) and whether the response it settles to is stable.
ON_OFF = SkyhookOnOff(k_sky=650.0)
ON_OFF_CASES = [
    (0.020, 1.0, True),
    (0.020, 1.2, True),
    (0.020, 1.3227, True),
    (0.020, 1.45, True),
    (0.030, 1.3227, True),
    (0.030, 1.45, True),
    (0.040, 1.0, False),
    (0.040, 1.2, False),
    (0.040, 1.3227, False),
    (0.040, 1.45, False),
]


def on_off_simulation_grows(s, law) -> bool:
    """Whether a 1 mrad roll added to the response settled from rest (a 40 s simulation)
    grows: its envelope over the last 3 s of a 20 s run against 1 mrad (measured: 0.02 to
    0.05 where it decays, 4 to 15 where it grows)."""
    x = settled_state(law, s.excitation)
    t, envelope = roll_envelope(s, law, x0=x)
    late = envelope[t > t[-1] - 3.0].max() / 1e-3
    assert late < 0.2 or late > 2.0, f"no clear growth or decay: {late:.3g}"
    return bool(late > 2.0)


def check_on_off_case(amplitude, frequency, stable):
    s = stability(CAB, Sine(amplitude_m=amplitude, frequency_hz=frequency), law=ON_OFF)
    assert s.method == "lyapunov" and s.stable is stable, s.growth_rate_per_s
    assert abs(s.growth_rate_per_s) > 0.1  # the verdict is clear of zero
    assert on_off_simulation_grows(s, ON_OFF) is (not stable)


@pytest.mark.parametrize("amplitude, frequency, stable", [ON_OFF_CASES[2], ON_OFF_CASES[-1]])
def test_on_off_skyhook_verdict_is_what_simulation_shows(amplitude, frequency, stable):
    check_on_off_case(amplitude, frequency, stable)


@pytest.mark.slow
@pytest.mark.parametrize("amplitude, frequency, stable", ON_OFF_CASES)
def test_on_off_skyhook_verdicts_on_ten_heave_cases_are_what_simulation_shows(
    amplitude, frequency, stable
):
    check_on_off_case(amplitude, frequency, stable)


@pytest.mark.slow
def test_a_finite_roll_can_leave_a_locally_stable_on_off_response():
    """At 30 mm, 1.0 Hz the on-off response is locally stable (the Lyapunov exponent about
    -0.2 1/s, and a 10 urad roll dies out in simulation after a transient growth), but a
    1 mrad roll does not decay: it settles on a rolling response of its own (about 2.4
    mrad), a finite-amplitude effect of the switching that no linearisation sees."""
    s = stability(CAB, Sine(amplitude_m=0.03, frequency_hz=1.0), law=ON_OFF)
    assert s.stable and s.growth_rate_per_s < -0.1
    x = settled_state(ON_OFF, s.excitation)
    t, small = roll_envelope(s, ON_OFF, roll=1e-5, t_end=30.0, x0=x)
    assert small[t > 27].max() < 0.2e-5
    t, large = roll_envelope(s, ON_OFF, roll=1e-3, t_end=30.0, x0=x)
    assert large[t > 27].max() > 1.5e-3


# ------------------------------------------------------------------------------ chart
def test_a_closed_loop_chart_is_its_points_verdicts_and_plots(tmp_path):
    chart = stability_chart(CAB, "heave", [1.3227], [0.02, 0.04], law=ON_OFF, workers=1)
    assert chart.law.startswith("skyhook on-off") and chart.method == "lyapunov"
    single = stability(CAB, Sine(amplitude_m=0.04, frequency_hz=1.3227), law=ON_OFF)
    assert chart.growth_rate_per_s[1, 0] == pytest.approx(single.growth_rate_per_s, rel=1e-9)
    assert chart.unstable[:, 0].tolist() == [False, True]
    assert chart.analysed_frequencies_hz[0] == pytest.approx(single.excitation.frequency_hz)
    doc = chart.to_dict()
    assert doc["law"] == chart.law and doc["method"] == "lyapunov"
    chart.plot().savefig(tmp_path / "chart.png")
    with pytest.raises(ParameterError, match=r"damping = 'soft' with law"):
        stability_chart(CAB, "heave", [1.3], [0.02], "soft", law=ON_OFF)
    plans = []

    def refuse(plan):
        plans.append(plan)
        raise RuntimeError("planned")

    with pytest.raises(RuntimeError, match="planned"):
        stability_chart(CAB, "heave", [1.0, 1.3], [0.02], law=ON_OFF, on_plan=refuse)
    assert plans[0].count == 2 and plans[0].what == "closed-loop stability chart"
    assert plans[0].seconds == pytest.approx(2 * 2.6 / 2)


def test_the_stability_command_takes_a_law_and_sizes_its_work():
    import json
    import subprocess
    import sys

    def run(*args):
        return subprocess.run(
            [sys.executable, "-m", "cabctl", "stability", *args],
            capture_output=True,
            text=True,
            timeout=300,
        )

    res = run("--grid", "4x3", "--law", "skyhook_on_off:k_sky=650", "--dry-run", "--json")
    assert res.returncode == 0, res.stderr
    plan = json.loads(res.stdout)["plan"]
    assert plan["count"] == 12 and plan["what"] == "closed-loop stability chart"
    for args, message in (
        (("--law", "skyhook_on_off", "--damping", "soft"), "--law and --damping"),
        (("--method", "ad"), "--method ad: only with --law"),
        (("--law", "no_such_law"), "no_such_law"),
        (("--sensors", "default"), "--sensors: only with --law"),
        (("--law", "skyhook_on_off", "--sensors", "defualt"), "unknown set 'defualt'"),
    ):
        res = run(*args, "--dry-run")
        assert res.returncode == 2 and res.stderr.startswith("error: ") and message in res.stderr


def test_a_closed_loop_chart_point_without_a_verdict_is_tried_from_its_neighbours():
    """Continuous skyhook under 35 mm of heave by AD alone: at 1.3158 Hz the law's kink
    stalls Newton's method from the settled response (residual 2.6e-4), at 1.3245 Hz it
    converges (-0.7466 1/s). The failed point is then tried from its neighbour's orbit,
    which stalls too (9.4e-5): its reason says both."""
    chart = stability_chart(
        CAB, "heave", [1.3158, 1.3245], [0.035], law=SkyhookContinuous(), method="ad", workers=1
    )
    assert np.isnan(chart.growth_rate_per_s[0, 0]) and not chart.continued.any()
    assert chart.growth_rate_per_s[0, 1] == pytest.approx(-0.7466, abs=1e-3)
    assert "continuation from the neighbours failed too" in chart.reason[0, 0]


@pytest.mark.parametrize(
    "law, method, amplitude, start_hz, tolerance",
    [(Passive(k_z=1000.0), "ad", 0.012, 1.25, 1e-9), (ON_OFF, "lyapunov", 0.02, 1.0, 0.02)],
)
def test_a_closed_loop_point_continued_from_a_neighbour_has_its_verdict_from_rest(
    law, method, amplitude, start_hz, tolerance
):
    """The chart's continuation of a closed-loop point (its worker, on a point that has a
    verdict from rest too, at 1.2 Hz): by AD, Newton's method from the neighbour's orbit
    finds the same orbit (growth rates equal to round-off, measured 6e-16 relative); by
    the Lyapunov pair, settling from the neighbour's response reaches the same response
    (the exponents within 2 %, measured 0.3 %: the pair's convergence over 60 periods)."""
    from cabctl.floquet.cab_chart import _closed_continued_point, _closed_point
    from cabctl.sim.settings import RunSettings

    case = (CAB, "heave", "z", law, method, RunSettings())
    near = _closed_point((case, amplitude, start_hz, None))
    here = _closed_point((case, amplitude, 1.2, None))
    task = (case, amplitude, 1.2, [(amplitude, start_hz, near.start)], "no verdict (a test)")
    continued = _closed_continued_point(task)
    assert continued.growth_rate_per_s == pytest.approx(here.growth_rate_per_s, rel=tolerance)
    assert continued.found_by.startswith(f"continued from {start_hz:g} Hz")
    assert continued.found_by.endswith("; from rest, no verdict (a test)")


# ------------------------------------------------------------------- a law on sensors
def test_a_law_on_sensors_is_analysed_without_their_noise_and_quantisation():
    law = OnSensors(law=SkyhookOnOff(), sensors=SensorSet.default(seed=4))
    analysed = law.for_analysis()
    assert analysed.sensors.seed == 4 and analysed.estimator == law.estimator
    for raw, quiet in zip(law.sensors.sensors, analysed.sensors.sensors, strict=True):
        assert quiet.model.noise_density is None and quiet.model.noise_rms is None
        assert quiet.model.resolution is None
        kept = ("bias_std", "bandwidth_hz", "sample_rate_hz", "latency_s", "full_scale")
        assert all(getattr(quiet.model, k) == getattr(raw.model, k) for k in kept)
    assert SkyhookOnOff().for_analysis() == SkyhookOnOff()


class _Unquiet(OnSensors):
    """A law on sensors analysed as it runs, noise and quantisation in (the test's foil)."""

    def for_analysis(self):
        return self


@pytest.mark.slow
def test_skyhook_on_sensors_is_stable_as_its_noisy_simulation_says():
    """On-off skyhook on the default sensors, heave 10 mm at 1.3 Hz (by the parametric-roll
    band): the verdict is stable (measured -0.08 1/s, the slow estimator mode), as the full
    noisy loop simulated from a 1 mrad roll says (its roll falls to the noise's 0.1 mrad in
    60 s). Analysed with the noise and the quantisation in, the perturbed pair reads the
    staircase as growth: +0.14 1/s (noise off, quantisation on), +0.28 with both; a
    positive exponent here would be that artefact."""
    sensors = SensorSet.default(seed=1)
    sine = Sine(0.01, 1.3, pattern="heave")
    s = stability(CAB, sine, law=OnSensors(law=SkyhookOnOff(), sensors=sensors))
    assert s.stable and -0.5 < s.growth_rate_per_s < 0, s.growth_rate_per_s
    run = simulate(CAB, sine, SkyhookOnOff(), 60.0, x0={"theta": 1e-3}, sensors=sensors)
    roll = np.abs(run.x[:, 3])
    assert roll[run.t > 50].max() < 0.3e-3
    raw = stability(CAB, sine, law=_Unquiet(law=SkyhookOnOff(), sensors=sensors))
    assert raw.growth_rate_per_s > 0


def test_closed_loop_monodromy_is_the_simulations_own_period_map():
    """The closed loop's period map is the simulation's discrete system: under a passive
    law of four different k_z, 30 mm of frame bending at 1.1976 Hz (167 control periods,
    835 RK4 steps of 1 ms) with the strokes on the bump stops, the orbit found closes in
    ``cabctl.simulate`` and the cab block of its monodromy by AD equals central differences
    of ``simulate`` over one period. Tolerance 1e-5 of max |M|: the two are one map, so
    what differs is the differences' error (measured 5e-9; first order in the 1e-7 step
    where a perturbed stroke crosses a stop's kink); a map of other steps differs by
    about 4e-3 here (the open loop's T/768, 0.36 % in |mu|)."""
    law = Passive(k_z=(500.0, 650.0, 800.0, 550.0))
    s = stability(CAB, Sine(amplitude_m=0.03, frequency_hz=1.2, pattern="bending"), law=law)
    assert s.method == "ad" and s.control_steps == 167
    period, steps = s.period_s, 835
    x_star = np.asarray(s.orbit.x0)[:12]
    orbit = simulate(CAB, s.excitation, law=law, t_end=period, x0=x_star)
    assert orbit.t[steps] == pytest.approx(period, abs=1e-12)
    np.testing.assert_allclose(orbit.x[steps], x_star, rtol=0, atol=1e-10)
    clearance = min(m.bump_stop.clearance for m in CAB.mounts)
    strokes = [orbit.outputs[f"stroke_{name}"] for name in MOUNT_NAMES]
    assert min(np.min(u) for u in strokes) < -clearance  # on the bump stops
    columns = []
    for j in range(12):
        h = 1e-7 if j < 6 else 1e-6  # [m, rad] and [m/s, rad/s]
        ends = []
        for sign in (1.0, -1.0):
            x0 = x_star.copy()
            x0[j] += sign * h
            ends.append(simulate(CAB, s.excitation, law=law, t_end=period, x0=x0).x[steps])
        columns.append((ends[0] - ends[1]) / (2 * h))
    by_simulation = np.array(columns).T
    monodromy = np.asarray(s.orbit.monodromy)[:12, :12]
    np.testing.assert_allclose(
        monodromy, by_simulation, rtol=0, atol=1e-5 * np.abs(by_simulation).max()
    )
