"""Periodic orbits and Floquet multipliers against closed forms and published values, and the
cab's verdicts against simulation."""

from __future__ import annotations

import contextlib
import dataclasses
import io
import json
import math

import casadi as ca
import numpy as np
import pytest

from cabctl import CabParams, ParameterError, SimulationError, linear
from cabctl.excitation import RoadExcitation, Sine
from cabctl.floquet import (
    floquet_multipliers,
    multiplier_kind,
    period_map,
    periodic_orbit,
    stability,
)

X, T, P = ca.SX.sym("x", 2), ca.SX.sym("t"), ca.SX.sym("p", 3)

#: Damped Mathieu equation x'' + c x' + (delta + eps cos t) x = 0, p = (delta, eps, c).
MATHIEU = ca.Function(
    "mathieu", [X, T, P], [ca.vertcat(X[1], -P[2] * X[1] - (P[0] + P[1] * ca.cos(T)) * X[0])]
)


def mu_max(delta, eps, c=0.0, steps=400):
    _, M = period_map(MATHIEU, steps)(np.zeros(2), 2 * np.pi, [delta, eps, c])
    return float(np.abs(np.linalg.eigvals(np.asarray(M))).max())


def boundary(eps, inside, outside, c=0.0):
    """delta on the transition curve between ``inside`` (unstable) and ``outside``."""
    for _ in range(55):
        mid = 0.5 * (inside + outside)
        if mu_max(mid, eps, c) > 1.0 + 1e-12:
            inside = mid
        else:
            outside = mid
    return 0.5 * (inside + outside)


@pytest.mark.parametrize("eps", [0.05, 0.1, 0.2])
def test_mathieu_first_tongue_against_the_transition_curve_series(eps):
    """delta = 1/4 +- eps/2 - eps^2/8 -+ eps^3/32 + O(eps^4) (e.g. Rand, Lecture notes on
    nonlinear vibrations, ch. 4; Nayfeh & Mook 5.2). The series' remainder is O(eps^4):
    allow eps^4 (6e-6 at 0.05, 1.6e-3 at 0.2); RK4 with 400 steps per period is exact to
    ~1e-10 here, far below it."""
    upper = boundary(eps, 0.25, 0.25 + eps)
    lower = boundary(eps, 0.25, 0.25 - eps)
    assert upper == pytest.approx(0.25 + eps / 2 - eps**2 / 8 - eps**3 / 32, abs=eps**4)
    assert lower == pytest.approx(0.25 - eps / 2 - eps**2 / 8 + eps**3 / 32, abs=eps**4)


def test_mathieu_second_tongue_against_the_transition_curve_series():
    """delta = 1 - eps^2/12 + O(eps^4) and 1 + 5 eps^2/12 + O(eps^4), eps = 0.1; a
    multiplier +1 on both (period-2 pi solutions)."""
    eps = 0.1
    lower = boundary(eps, 1.0, 0.9)
    upper = boundary(eps, 1.0, 1.1)
    assert lower == pytest.approx(1 - eps**2 / 12, abs=eps**4)
    assert upper == pytest.approx(1 + 5 * eps**2 / 12, abs=eps**4)
    mu = floquet_multipliers(ca.Function("m", [X, T], [MATHIEU(X, T, [1.0, eps, 0.0])]), 2 * np.pi)
    assert multiplier_kind(mu[0]) == "fold"


def test_damped_mathieu_threshold_amplitude():
    """x'' + c x' + (1/4 + eps cos t) x = 0: with x = exp(-c t / 2) y, y obeys Mathieu's
    equation; at the centre of the first tongue y grows at eps / 2 (half the tongue's width
    eps/2 in delta over twice the natural frequency 1/2), x at eps/2 - c/2. The threshold
    is eps = c to first order (the c^2/4 detuning shifts it by O(c^2) relative, 1 % here)."""
    c = 0.01
    lo, hi = 0.0, 0.1
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if mu_max(0.25, mid, c) > 1.0 else (mid, hi)
    assert 0.5 * (lo + hi) == pytest.approx(c, rel=0.01)


def test_undamped_oscillator_multipliers_are_exp_of_i_w0_T():
    """x'' + w0^2 x = 0 over T: mu = exp(+-i w0 T) exactly; RK4 at 400 steps: 1e-9."""
    w0, period = 1.3, 2.0
    osc = ca.Function("osc", [X, T], [ca.vertcat(X[1], -(w0**2) * X[0])])
    mu = floquet_multipliers(osc, period)
    np.testing.assert_allclose(
        sorted(mu, key=lambda m: m.imag), np.exp([-1j * w0 * period, 1j * w0 * period]), atol=1e-9
    )


def test_forced_linear_oscillator_orbit_is_the_steady_state_response():
    """x'' + 2 zeta w0 x' + w0^2 x = cos(w t): the orbit's amplitude is
    1 / sqrt((w0^2 - w^2)^2 + (2 zeta w0 w)^2), found in one Newton step (linear)."""
    w0, zeta, w = 1.0, 0.05, 0.9
    f = ca.Function(
        "forced", [X, T], [ca.vertcat(X[1], ca.cos(w * T) - 2 * zeta * w0 * X[1] - w0**2 * X[0])]
    )
    orbit = periodic_orbit(f, 2 * np.pi / w, [0.0, 0.0], steps=2000)
    assert orbit.iterations == 1 and orbit.stable
    x = np.asarray(period_map(f, 2000)(orbit.x0, 2 * np.pi / w)[0]).ravel()
    np.testing.assert_allclose(x, orbit.x0, atol=1e-10)  # periodic
    amplitude = 1 / math.hypot(w0**2 - w**2, 2 * zeta * w0 * w)
    # the state at phase 0: x = A cos(-phase lag), with the lag of the steady response
    lag = math.atan2(2 * zeta * w0 * w, w0**2 - w**2)
    assert orbit.x0[0] == pytest.approx(amplitude * math.cos(lag), rel=1e-8)
    assert orbit.x0[1] == pytest.approx(amplitude * w * math.sin(lag), rel=1e-8)


def test_an_orbit_that_does_not_converge_is_an_error_naming_the_residual():
    """x'' = x^2 + 1 has no periodic orbit: the line search finds no step that lowers the
    residual (before it, Newton ran out of its 5 iterations), and says so with it."""
    unstable_growth = ca.Function("g", [X, T], [ca.vertcat(X[1], X[0] ** 2 + 1.0)])
    with pytest.raises(
        SimulationError,
        match=r"did not converge in 1 iteration \(residual \|x\(T\) - x\(0\)\| = 1\.02: "
        r"no step along Newton's direction lowers it\); try a guess",
    ) as error:
        periodic_orbit(unstable_growth, 1.0, [0.0, 0.0], max_iterations=5)
    reason = error.value.reason
    assert reason.kind == "search failed" and reason.residual == pytest.approx(1.02, abs=0.005)


def _atan_map(domain: float = 3.0):
    """A 1-state period map with its orbit at x = 1, ``x(T) = x - atan(x - 1)``, not finite
    beyond ``x = domain`` (a model leaving its domain), recording every x it is given.
    Plain Newton, ``x - (x - 1) - atan(x - 1) (1 + (x - 1)^2)``, overshoots from
    ``|x - 1| > 1.39``: from x = -2 its first step lands at 10.5, where the map is NaN."""
    seen = []

    def evaluate(x, period, parameters):
        seen.append(float(x[0]))
        u = x[0] - 1.0
        if x[0] > domain:
            return np.array([np.nan]), np.array([[np.nan]])
        return np.array([x[0] - math.atan(u)]), np.array([[1.0 - 1.0 / (1.0 + u * u)]])

    return evaluate, seen


def test_the_line_search_shortens_a_newton_step_into_nan_and_converges():
    """From x = -2 plain Newton's first step evaluates NaN (and plain Newton on atan
    diverges from there in any case); the line search halves it until the residual falls,
    and converges to the orbit. No accepted iterate has a non-finite map."""
    from cabctl.floquet.orbits import shoot

    evaluate, seen = _atan_map()
    orbit = shoot(evaluate, 1.0, np.array([-2.0]), (), steps=1)
    assert orbit.x0[0] == pytest.approx(1.0, abs=1e-10) and orbit.residual <= 1e-10 * 2
    assert seen[1] == pytest.approx(-2.0 + math.atan(3.0) * 10.0)  # the full step: NaN
    assert seen[1] > 3.0 and any(x <= 3.0 for x in seen[2:])  # shortened, not taken
    assert orbit.stable and orbit.multipliers[0] == pytest.approx(0.0, abs=1e-9)


def test_a_guess_where_the_map_is_not_finite_is_a_reason_not_a_nan_search():
    """At a guess where the period map is NaN there is no Newton direction: the search
    stops at once with its reason (kind "search failed", no residual), evaluating nothing
    more."""
    from cabctl.core.errors import NoVerdictError
    from cabctl.floquet.orbits import shoot

    evaluate, seen = _atan_map()
    with pytest.raises(NoVerdictError, match="the period map is not finite at the guess") as e:
        shoot(evaluate, 1.0, np.array([5.0]), (), steps=1)
    assert e.value.reason.kind == "search failed" and math.isnan(e.value.reason.residual)
    assert seen == [5.0]


def test_bad_rhs_and_period_are_rejected():
    with pytest.raises(ParameterError, match=r"^rhs = int: expected a casadi\.Function"):
        floquet_multipliers(3, 1.0)
    with pytest.raises(ParameterError, match=r"^period = -1\.0 \[s\]: must be positive"):
        floquet_multipliers(MATHIEU, -1.0)
    with pytest.raises(ParameterError, match=r"^steps = 2\.5 \[-\]: expected a whole number"):
        period_map(MATHIEU, 2.5)


# -------------------------------------------------------------------------------- cab
CAB = CabParams.default()


@pytest.mark.slow
def test_unforced_undamped_cab_multipliers_are_its_linear_modes():
    """No forcing, no damping: the design pose is an orbit of any period T, its
    multipliers exp(lambda T) with lambda the general linear model's poles (lambda = +-i w).
    T = 0.1 s, 1 ms steps: RK4's phase error (w h)^4 T w / 120 is 3e-7 for the fastest
    linear mode (longitudinal, 7.9 Hz; the stops are not engaged at the design pose);
    allow 1e-6."""
    from conftest import undamped

    cab = undamped(CAB)
    s = stability(cab, Sine(amplitude_m=0.0, frequency_hz=10.0), damping=0.0)
    poles = np.linalg.eigvals(linear.general_model(cab).state_matrix())
    expected = np.exp(poles * 0.1)
    got = np.sort_complex(s.multipliers)
    np.testing.assert_allclose(got, np.sort_complex(expected), atol=1e-6)
    assert s.max_multiplier == pytest.approx(1.0, abs=1e-6)


@pytest.mark.slow
def test_parametric_roll_growth_rate_matches_a_long_simulation():
    """The scenario's point at k_min: the Floquet growth rate against the envelope growth of
    the simulated roll, started from a tiny roll so it stays linear while measured (fit of
    ln|theta| peaks over 8-20 s; the envelope fit's scatter sets the 10 % tolerance)."""
    from cabctl import simulate
    from cabctl.design.scenarios import scenario
    from controllers import Passive

    sc = scenario("parametric_roll", CAB)
    sine = sc.excitation
    s = stability(CAB, sine, "soft")
    assert not s.stable and s.motion == "roll"
    run = simulate(
        CAB, sine, Passive(k_z=float(CAB.damping_min[0])), t_end=20.0, x0={"theta": 1e-7}
    )
    t, theta = run.t, np.abs(run.outputs["theta"])
    window = (t > 8) & (t < 20)
    # envelope: the largest |theta| in each forcing period
    period = s.period_s
    bins = np.floor(t[window] / period).astype(int)
    peaks = np.array([theta[window][bins == b].max() for b in np.unique(bins)])
    times = np.array([t[window][bins == b].mean() for b in np.unique(bins)])
    rate = np.polyfit(times, np.log(peaks), 1)[0]
    assert rate == pytest.approx(s.growth_rate_per_s, rel=0.10)


@pytest.mark.slow
def test_the_hard_cab_is_stable_where_the_soft_one_is_not_as_simulation_shows():
    """The verdicts at k_min and k_max against 20 s simulations from 1 mrad of roll: the
    soft cab's roll grows past fivefold (it saturates near 10 mrad), the hard cab's decays
    below its start at no less than half the rate the multiplier says (a loose check; the
    growth rate itself is checked to 10 % above)."""
    from cabctl import simulate
    from controllers import Passive

    sine = Sine(amplitude_m=0.035, frequency_hz=1.3227, pattern="heave")
    assert not stability(CAB, sine, "soft").stable
    hard = stability(CAB, sine, "hard")
    assert hard.stable and hard.growth_rate_per_s < 0
    for k, grows in ((CAB.damping_min, True), (CAB.damping_max, False)):
        run = simulate(CAB, sine, Passive(k_z=float(k[0])), t_end=20.0, x0={"theta": 1e-3})
        late = np.abs(run.outputs["theta"])[run.t > 15].max()
        if grows:
            assert late > 5e-3  # the roll saturates near 10 mrad (nonlinear)
        else:
            assert late < 1e-3 * np.exp(0.5 * hard.growth_rate_per_s * 15)


def test_a_road_is_not_periodic():
    with pytest.raises(ParameterError, match=r"'road': Floquet analysis needs a periodic"):
        stability(CAB, RoadExcitation("C"))
    with pytest.raises(ParameterError, match=r"damping = 'medium': expected 'soft', 'hard'"):
        stability(CAB, Sine(amplitude_m=0.01, frequency_hz=1.0), "medium")


def test_settling_periods_are_the_slowest_modes_decay_by_its_closed_form():
    """N = ceil(ln(1 / 1e-3) / (sigma T)), sigma = zeta w_n of the least damped mode (a
    damped mode decays as exp(-zeta w_n t)): at k_min the roll mode (zeta 0.030 at 0.715
    Hz, sigma 0.136 1/s), 51 s, 61 periods at 1.2 Hz. The free roll of the simulated
    nonlinear cab from 0.1 mrad decays at that sigma: the envelope (the largest |theta| of
    each roll period, after 5 s, when the 5.5 Hz lateral-roll mode has died out) falls at
    sigma within 3 % (measured 0.4 %: the roll is small enough to be linear, the peaks
    are resolved to the 1 ms step)."""
    from cabctl import simulate
    from cabctl.floquet.cab_period_map import MAX_SETTLE_PERIODS, SETTLE_DECAY, settling_periods
    from cabctl.linear.modes import coupled_modes
    from controllers import Passive

    soft = np.array(CAB.damping_min)
    modes = coupled_modes(CAB.with_damping(soft))
    sigma = min(m.damping_ratio * 2 * math.pi * m.natural_frequency_hz for m in modes)
    roll = modes.by_motion("roll")
    assert sigma == pytest.approx(roll.damping_ratio * 2 * math.pi * roll.natural_frequency_hz)
    period = 1 / 1.2
    n = settling_periods(CAB, soft, period)
    assert n == math.ceil(math.log(1 / SETTLE_DECAY) / (sigma * period)) == 61
    assert math.exp(-sigma * n * period) <= SETTLE_DECAY < math.exp(-sigma * (n - 1) * period)
    run = simulate(CAB, None, Passive(k_z=float(soft[0])), t_end=n * period, x0={"theta": 1e-4})
    theta, t = np.abs(run.outputs["theta"]), run.t
    cycle = np.floor(t / (1 / roll.damped_frequency_hz)).astype(int)
    late = t > 5.0
    peaks = [(t[late & (cycle == c)].mean(), theta[late & (cycle == c)].max()) for c in
             np.unique(cycle[late])[:-1]]  # fmt: skip
    times, values = np.array(peaks).T
    assert -np.polyfit(times, np.log(values), 1)[0] == pytest.approx(sigma, rel=0.03)
    # more damping, fewer periods (the passive dampers: roll zeta 0.22); none, the cap
    assert settling_periods(CAB, np.array(CAB.damping), period) < n / 4
    assert settling_periods(CAB, np.zeros(4), period) <= MAX_SETTLE_PERIODS


def test_settling_ends_once_the_excited_transient_has_decayed():
    """Under heave the symmetric cab's roll, its slowest mode, is not excited: settling
    ends when the heave and pitch transient has decayed by 1e-3 (measured: 16 of the 61
    periods the roll would need), and that state is within Newton's basin (2 steps)."""
    from cabctl.floquet.cab_period_map import settling_periods

    sine = Sine(amplitude_m=0.03, frequency_hz=1.2, pattern="heave")
    s = stability(CAB, sine, "soft")
    budget = settling_periods(CAB, np.array(CAB.damping_min), 1 / 1.2)
    assert 3 <= s.settle_periods < budget / 2 and s.orbit.iterations <= 3
    assert s.found_by == f"settled {s.settle_periods} periods from rest"
    exact = stability(CAB, sine, "soft", settle_periods=budget)  # every period of the budget
    assert exact.settle_periods == budget
    np.testing.assert_allclose(exact.multipliers, s.multipliers, rtol=0, atol=1e-9)


def test_a_response_of_four_periods_has_no_verdict_and_says_so_with_its_evidence():
    """Heave of 50 mm at 1.7 Hz at k_min: the cab settles to a response that repeats every
    four forcing periods (a line at exactly a quarter of the forcing frequency), and no
    orbit of the forcing period is found from it: a NoVerdictError (a SimulationError) of
    kind "subharmonic", its evidence and its final residual in the reason."""
    from cabctl.core.errors import NoVerdictError

    with pytest.raises(NoVerdictError, match=r"^subharmonic: at 1.7 Hz, 50 mm, after \d+ "
                       r"periods from rest the response repeats every 4 periods") as e:  # fmt: skip
        stability(CAB, Sine(amplitude_m=0.05, frequency_hz=1.7, pattern="heave"), "soft")
    reason = e.value.reason
    assert isinstance(e.value, SimulationError) and reason.kind == "subharmonic"
    evidence = reason.evidence
    assert evidence.return_lag == 4 and evidence.line_frequency == pytest.approx(0.25)
    assert evidence.spread > 0.1  # not periodic at the forcing period
    assert reason.residual > 1e-3 and f"residual {reason.residual:.3g}" in reason.reason


def simulated_growth(s, t_end: float = 30.0, offset: float = 1e-6) -> float:
    """The growth rate [1/s] of a disturbance of the orbit of ``s`` (a Stability) in a long
    simulation (:func:`cabctl.simulate`: its own engine, not the period map): two runs of
    the steady sine, from the orbit's state and from it moved by ``offset`` in every state;
    the fit of ln of the largest difference in each forcing period, after 3 s (the faster
    multipliers' share gone) and while it stays below 1e-3 (linear)."""
    from cabctl import simulate
    from controllers import Passive

    sine = dataclasses.replace(s.excitation, ramp_s=0.0)
    law = Passive(k_z=tuple(float(v) for v in s.damping))
    x0 = np.array(s.orbit.x0)
    a = simulate(CAB, sine, law, t_end=t_end, x0=x0)
    b = simulate(CAB, sine, law, t_end=t_end, x0=x0 + offset)
    d = np.abs(np.asarray(b.x) - np.asarray(a.x)).max(axis=1)
    period = np.floor(np.asarray(a.t) / s.period_s).astype(int)
    envelope = np.array([d[period == k].max() for k in range(period.max())])
    t = (np.arange(envelope.size) + 0.5) * s.period_s
    use = (t > 3.0) & (np.maximum.accumulate(envelope) < 1e-3)
    return float(np.polyfit(t[use], np.log(envelope[use]), 1)[0])


#: The heave grid around the default cab's parametric band (k_min): 6 amplitudes by 8
#: frequencies.
GRID_AMPLITUDES_M = np.linspace(0.024, 0.036, 6)
GRID_FREQUENCIES_HZ = np.linspace(1.0, 1.4, 8)


@pytest.mark.parametrize(
    "amplitude, frequency, stable",
    [(0.024, GRID_FREQUENCIES_HZ[4], True), (0.0312, GRID_FREQUENCIES_HZ[2], False)],
)
def test_a_verdict_is_what_a_long_simulation_shows(amplitude, frequency, stable):
    """Two points of the heave grid at k_min, settled from rest: the Floquet verdict and
    growth rate against a disturbance's growth in two long simulations. The rates agree
    within 5 % (measured 1.3 % and 0.05 %: the fit of the envelope over 3-30 s of a
    disturbance decaying at 0.15 1/s, over 3-9 s of one growing at 0.94 1/s)."""
    s = stability(CAB, Sine(amplitude_m=amplitude, frequency_hz=frequency, pattern="heave"), "soft")
    assert s.stable is stable and s.found_by.startswith("settled")
    assert simulated_growth(s) == pytest.approx(s.growth_rate_per_s, rel=0.05)


@pytest.mark.slow
def test_every_point_of_the_heave_grid_has_a_verdict_and_it_is_what_simulation_shows():
    """The 6 x 8 grid of heave at k_min (24-36 mm, 1.0-1.4 Hz): a verdict at every point
    (required: at least 47) under stability()'s defaults, each the same as a long
    simulation's where its growth rate is clear of zero by 0.005 1/s (the envelope fit's
    resolution over 27 s; measured: every point, the closest +0.010 against +0.027 1/s).
    The cab's own dampers: every point a verdict, all stable."""
    verdicts, agree = 0, 0
    for a in GRID_AMPLITUDES_M:
        for f in GRID_FREQUENCIES_HZ:
            sine = Sine(amplitude_m=a, frequency_hz=f, pattern="heave")
            try:
                s = stability(CAB, sine, "soft")
            except SimulationError:
                continue
            verdicts += 1
            if abs(s.growth_rate_per_s) > 0.005:
                assert (simulated_growth(s) > 0) is (not s.stable), (a, f)
                agree += 1
            assert stability(CAB, sine).stable  # the passive dampers
    assert verdicts >= 47 and agree >= verdicts - 1


def spread(cab: CabParams, factor: float, stiffness: float) -> CabParams:
    """``cab`` with its mounts moved out by ``factor`` in x and y and its bellows
    ``stiffness`` times as stiff (their volume divided): another design, same structure."""
    mounts = tuple(
        dataclasses.replace(
            m,
            position=(m.position[0] * (1 + factor), m.position[1] * (1 + factor), m.position[2]),
            spring=dataclasses.replace(m.spring, volume=m.spring.volume / stiffness),
        )
        for m in cab.mounts
    )
    return dataclasses.replace(cab, mounts=mounts, name=f"{cab.name} {factor:+g} {stiffness:g}")


HEAVE = Sine(amplitude_m=0.035, frequency_hz=1.3227, pattern="heave")


@pytest.mark.slow
def test_parametric_period_map_gives_the_constant_multipliers_to_round_off(monkeypatch):
    """The parametric chunk, built on another design of the structure, against the default
    cab's constant-folded one at the parametric-roll point (an orbit into the stops), from
    the same guesses: the same RK4 of the same equations, the numbers read from an input
    instead of folded in, so the operations round differently. Measured up to 6e-15 on the
    multipliers (|mu| up to 3.6) and 2.5e-14 on the monodromy (entries up to 10); allowed
    1e-11, far below the 1e-3 the stops' kinks leave in the multipliers themselves. Settled
    from rest, the parametric path settles by its period map instead of a simulation:
    another guess, the same orbit to Newton's tolerance (1e-10 of the state): 1e-8 on the
    multipliers (measured 3e-12 here, 3e-10 at 1.32 Hz)."""
    monkeypatch.setattr("cabctl.floquet.cab_period_map._PARAMETRIC_CHUNKS", {})
    stability(spread(CAB, 0.05, 1.2), HEAVE, "soft", settle_periods=10, parametric=True)
    verdicts = []
    # from the design pose: the rolling orbit; from the hard cab's: one without roll
    for guess in (np.zeros(12), stability(CAB, HEAVE, "hard").orbit.x0):
        constant = stability(CAB, HEAVE, "soft", x_guess=guess)
        parametric = stability(CAB, HEAVE, "soft", x_guess=guess, parametric=True)
        assert parametric.orbit.iterations == constant.orbit.iterations
        np.testing.assert_allclose(parametric.multipliers, constant.multipliers, rtol=0, atol=1e-11)
        np.testing.assert_allclose(parametric.orbit.x0, constant.orbit.x0, rtol=0, atol=1e-11)
        assert (parametric.motion, parametric.kind) == (constant.motion, constant.kind)
        verdicts.append(constant)
    assert not verdicts[0].stable and verdicts[0].motion == "roll"
    assert abs(verdicts[0].max_multiplier - verdicts[1].max_multiplier) > 0.1  # two orbits
    settled = stability(CAB, HEAVE, "soft", settle_periods=10)
    settled_p = stability(CAB, HEAVE, "soft", settle_periods=10, parametric=True)
    np.testing.assert_allclose(settled_p.multipliers, settled.multipliers, rtol=0, atol=1e-8)


@pytest.mark.slow
def test_floquet_verdicts_of_many_designs_share_one_library(monkeypatch):
    """Designs of one structure: one pair of libraries (the variational period map and the
    state map the cab settles on) loaded for all of them (at most two compiles, on a cold
    cache); the chunks built again for another design, as a new process would, find those
    libraries on disk, their code the same to the byte: no compile."""
    from cabctl.sim.library_cache import compile_counts

    chunks = ("_PARAMETRIC_CHUNKS", "_PARAMETRIC_STATE_CHUNKS")
    for name in chunks:
        monkeypatch.setattr(f"cabctl.floquet.cab_period_map.{name}", {})
    designs = [spread(CAB, f, k) for f, k in ((-0.05, 0.8), (0.0, 1.0), (0.04, 1.2))]
    before = compile_counts()
    rates = [
        stability(d, HEAVE, "soft", settle_periods=10, parametric=True).growth_rate_per_s
        for d in designs
    ]
    after = compile_counts()
    assert after["loads"] - before["loads"] == 2
    assert after["compiles"] - before["compiles"] <= 2
    assert len(set(np.round(rates, 6))) == len(designs)  # the designs differ
    for name in chunks:
        monkeypatch.setattr(f"cabctl.floquet.cab_period_map.{name}", {})
    stability(spread(CAB, 0.08, 1.4), HEAVE, "soft", settle_periods=10, parametric=True)
    again = compile_counts()
    assert (again["compiles"] - after["compiles"], again["loads"] - after["loads"]) == (0, 2)


def test_stability_chart_points_are_the_single_verdicts_and_it_plots():
    """A small chart on two worker processes, one point at a time, equals stability() (its
    defaults: settled from rest) at each point, bit for bit (the same computation), and
    draws its labelled figure (in vector lanes: tests/test_chart_lanes.py)."""
    from cabctl.floquet import stability_chart

    f, a = [1.2, 1.3227], [0.01, 0.035]
    chart = stability_chart(CAB, "heave", f, a, "soft", workers=2, lanes=False)
    for i, amplitude in enumerate(a):
        for j, frequency in enumerate(f):
            single = stability(
                CAB,
                Sine(amplitude_m=amplitude, frequency_hz=frequency, pattern="heave"),
                "soft",
            )
            assert chart.max_multiplier[i, j] == single.max_multiplier
            assert chart.found_by[i, j] == single.found_by
            assert chart.motion[i, j] == single.motion
    assert chart.unstable[1, 1] and not chart.unstable[0, 0]  # the scenario's point, 10 mm
    assert set(chart.marks_hz) >= {"f_roll", "2 f_roll", "f_heave"}
    fig = chart.plot(point=(1.3227, 0.035))
    ax = fig.axes[0]
    assert ax.get_xlabel() == "excitation frequency [Hz]"
    assert ax.get_ylabel() == "excitation amplitude [mm]"
    doc = chart.to_dict()
    assert doc["unstable_points"] == int(chart.unstable.sum())


def test_a_chart_marks_points_without_a_verdict_and_describes_every_unstable_band():
    """A point with no periodic orbit is drawn grey and hatched with its count, never as
    the white of zero growth; a column unstable, stable, then unstable again has two bands
    (the threshold alone would read as 'unstable from there up')."""
    from cabctl.floquet.cab_chart import StabilityChart

    nan = np.nan
    mu = np.array(  # rows: amplitudes 1..5 mm; columns: 1.0, 1.1, 1.2 Hz
        [[0.9, 1.2, 0.9], [0.9, 0.95, nan], [1.1, 1.3, 0.8], [1.2, 0.9, 0.8], [nan, 1.1, 0.7]]
    )
    chart = StabilityChart(
        frequencies_hz=np.array([1.0, 1.1, 1.2]),
        amplitudes_m=1e-3 * np.arange(1.0, 6.0),
        max_multiplier=mu,
        growth_rate_per_s=np.log(mu),
        motion=np.where(np.isfinite(mu), "roll", ""),
        kind=np.where(np.isfinite(mu), "real", ""),
        pattern="heave",
        axis="z",
        damping=np.full(4, 500.0),
        marks_hz={},
        cab="test",
    )
    assert chart.no_orbit.sum() == 2 and not chart.unstable[~np.isfinite(mu)].any()
    ranges = chart.unstable_ranges()
    assert ranges[0] == [pytest.approx((0.003, 0.004))]
    assert ranges[1] == [pytest.approx((0.001, 0.001)), pytest.approx((0.003, 0.003)),
                         pytest.approx((0.005, 0.005))]  # fmt: skip
    assert ranges[2] == []
    doc = chart.to_dict()
    assert doc["no_orbit_points"] == 2 and doc["unstable_points"] == 5
    assert doc["unstable_ranges_m"][0] == [pytest.approx([0.003, 0.004])]
    ax = chart.plot().axes[0]
    (marks,) = [c for c in ax.collections if c.get_label().startswith("no periodic orbit")]
    assert marks.get_label() == "no periodic orbit: no verdict (2 points)"
    assert len(marks.get_offsets()) == 2
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    assert legend == ["no periodic orbit: no verdict (2 points)"]


def _failing_from_rest(monkeypatch, frequency_hz: float):
    """Make every chart point at ``frequency_hz`` find no orbit from rest (a search that
    failed there, residual 0.25), as a point whose settled response is not periodic does
    (in a chart that runs its points one at a time, ``lanes=False``)."""
    import cabctl.floquet.cab_chart as cab_chart
    from cabctl.core.errors import NoVerdictError
    from cabctl.floquet.verdict import NoVerdict

    real = cab_chart.stability

    def from_rest(params, sine, damping=None, **kwargs):
        if sine.frequency_hz == frequency_hz:
            why = f"search failed: at {frequency_hz:g} Hz, from rest (residual 0.25)"
            raise NoVerdictError(why, NoVerdict("search failed", why, 0.25))
        return real(params, sine, damping, **kwargs)

    monkeypatch.setattr(cab_chart, "stability", from_rest)


CHART_CASE = dict(frequencies_hz=[1.2, 1.25, 1.3], amplitudes_m=[0.03], damping="soft")


def test_a_chart_point_without_an_orbit_from_rest_is_continued_from_its_neighbour(monkeypatch):
    """The middle point finds no orbit from rest: its orbit is continued from its
    neighbour at 1.2 Hz (the first one tried) and is the one stability() finds there from
    rest (the same orbit: multipliers to Newton's tolerance, 1e-9); it says how it was
    found, and why not from rest, in the chart, its JSON and its figure."""
    from cabctl.floquet import stability_chart

    _failing_from_rest(monkeypatch, 1.25)
    chart = stability_chart(CAB, "heave", **CHART_CASE, workers=1, lanes=False)
    direct = stability(CAB, Sine(amplitude_m=0.03, frequency_hz=1.25, pattern="heave"), "soft")
    assert chart.max_multiplier[0, 1] == pytest.approx(direct.max_multiplier, abs=1e-9)
    assert not chart.no_orbit.any() and chart.continued.tolist() == [[False, True, False]]
    assert chart.found_by[0, 1] == (
        "continued from 1.2 Hz, 30 mm; from rest, search failed: at 1.25 Hz, from rest "
        "(residual 0.25)"
    )
    assert chart.found_by[0, 0].startswith("settled ") and chart.reason.tolist() == [[""] * 3]
    doc = chart.to_dict()
    assert doc["continued_points"] == 1 and doc["no_verdict_points"] == {}
    assert doc["found_by"][0][1] == chart.found_by[0, 1] and doc["reason"] == [[None] * 3]
    legend = [t.get_text() for t in chart.plot().axes[0].get_legend().get_texts()]
    assert legend == ["orbit continued from a neighbour (1 point)"]


def test_a_chart_point_without_any_orbit_carries_its_reason_everywhere(monkeypatch, tmp_path):
    """Continuation from the neighbours fails too: the point is NaN, its reason the one
    from rest and the continuation's, its kind "search failed", in the chart, the JSON,
    the figure's legend and the text of `cabctl stability`."""
    import cabctl.floquet.cab_chart as cab_chart
    from cabctl.cli import main
    from cabctl.core.errors import NoVerdictError
    from cabctl.floquet import stability_chart
    from cabctl.floquet.verdict import NoVerdict

    _failing_from_rest(monkeypatch, 1.25)

    def stalls(params, excitation, damping, start, start_x0, **kwargs):
        why = f"search failed: continuation from {start.frequency_hz:g} Hz stalled (residual 0.5)"
        raise NoVerdictError(why, NoVerdict("search failed", why, 0.5))

    monkeypatch.setattr(cab_chart, "stability_by_continuation", stalls)
    chart = stability_chart(CAB, "heave", **CHART_CASE, workers=1, lanes=False)
    assert chart.no_orbit.tolist() == [[False, True, False]]
    assert chart.no_verdict_kind.tolist() == [["", "search failed", ""]]
    reason = (
        "search failed: at 1.25 Hz, from rest (residual 0.25); continuation from the "
        "neighbours failed too (search failed: continuation from 1.3 Hz stalled (residual 0.5))"
    )
    assert chart.reason[0, 1] == reason and chart.found_by[0, 1] == ""
    doc = chart.to_dict()
    assert doc["reason"][0] == [None, reason, None] and doc["no_orbit_points"] == 1
    assert doc["no_verdict_points"] == {"search failed": 1}
    assert doc["no_verdict_kind"][0][1] == "search failed"
    ax = chart.plot().axes[0]
    assert [t.get_text() for t in ax.get_legend().get_texts()] == [
        "no verdict: the orbit search failed (1 point)"
    ]
    assert chart.no_verdict_lines() == [f"1.250 Hz, 30.0 mm: {reason}"]

    monkeypatch.setattr("cabctl.cli.commands.floquet.stability_chart", lambda *a, **k: chart)
    monkeypatch.setenv("MPLBACKEND", "Agg")
    out = tmp_path / "out"
    text = io.StringIO()
    with contextlib.redirect_stdout(text):
        assert main(["stability", "--grid", "3x2", "--out", str(out)]) == 0
    lines = text.getvalue().splitlines()
    assert lines[0].endswith(
        "1 without a verdict (1 search failed), 0 continued from a neighbour (no orbit from rest)"
    )
    listed = lines.index("no verdict (every point's reason is in stability.json):")
    assert lines[listed + 1] == f"  1.250 Hz, 30.0 mm: {reason}"
    saved = json.loads((out / "stability.json").read_text())
    assert saved["reason"][0][1] == reason and saved["no_verdict_kind"][0][1] == "search failed"


def test_stability_chart_rejects_bad_grids():
    from cabctl.floquet import stability_chart

    with pytest.raises(ParameterError, match=r"^frequencies_hz\[0\] = -1\.0 \[Hz\]: must be"):
        stability_chart(CAB, "heave", [-1.0, 1.0], [0.01])
    with pytest.raises(ParameterError, match=r"^amplitudes_m: values must increase \[m\]"):
        stability_chart(CAB, "heave", [1.0], [0.02, 0.01])
    with pytest.raises(ParameterError, match=r"^frequencies_hz: an array of shape \(2, 2\)"):
        stability_chart(CAB, "heave", [[1.0, 1.5], [2.0, 2.5]], [0.01])
    with pytest.raises(ParameterError, match=r"^pattern = 'twist': must be one of"):
        stability_chart(CAB, "twist", [1.0], [0.01])
    with pytest.raises(ParameterError, match=r"a grid of .* points, at most 40000"):
        stability_chart(CAB, "heave", np.linspace(1, 2, 300), np.linspace(0, 0.04, 300))


# ---------------------------------------------------------------- branches and jumps
W = ca.SX.sym("w")
ZETA, CUBIC, FORCE = 0.05, 1.0, 0.1
#: Hardening Duffing oscillator x'' + 2 zeta x' + x + a x^3 = F cos(w t).
DUFFING = ca.Function(
    "duffing",
    [X, T, W],
    [ca.vertcat(X[1], FORCE * ca.cos(W * T) - 2 * ZETA * X[1] - X[0] - CUBIC * X[0] ** 3)],
)


@pytest.fixture(scope="module")
def duffing_branch():
    from cabctl.floquet import continue_orbits

    return continue_orbits(DUFFING, (0.5, 2.0))


@pytest.mark.slow
def test_duffing_folds_against_harmonic_balance(duffing_branch):
    """Both folds of the continued branch against first-order harmonic balance. Its error
    is the neglected third harmonic, of relative size a A^2 / 32 ~ 2 % at A = 0.83: allow
    1 % on the fold frequencies (measured 0.15 %)."""
    from cabctl.floquet import duffing_harmonic_balance

    w = np.linspace(0.5, 2.0, 6001)
    hb = duffing_harmonic_balance(w, 1.0, ZETA, CUBIC, FORCE)
    three = ~np.isnan(hb[:, 2])
    hb_folds = sorted([w[three].min(), w[three].max()])
    np.testing.assert_allclose(sorted(duffing_branch.folds), hb_folds, rtol=0.01)


def test_duffing_middle_branch_is_unstable_and_the_outer_ones_stable(duffing_branch):
    b = duffing_branch
    low, high = sorted(b.folds)
    # the middle branch is the part between the two turning points, in branch order
    turns = [int(np.argmin(np.abs(b.omega - f))) for f in b.folds]
    middle = slice(min(turns) + 2, max(turns) - 1)
    assert not b.stable[middle].any()
    outside = (b.omega < low - 0.01) | (b.omega > high + 0.01)
    assert b.stable[outside].all()
    assert b.omega[0] == pytest.approx(0.5) and b.omega[-1] >= 2.0


@pytest.mark.slow
def test_linear_oscillator_branch_is_the_exact_response():
    """a = 0: the continued amplitude is F / sqrt((1 - w^2)^2 + (2 zeta w)^2), no fold, all
    stable. The amplitude is read off the 800 RK4 points of a period, which can miss the
    peak by a relative 1 - cos(pi / 800) = 7.7e-6 (RK4's own error is ~1e-10): allow 1e-5."""
    from cabctl.floquet import continue_orbits

    linear_osc = ca.Function(
        "lin", [X, T, W], [ca.vertcat(X[1], FORCE * ca.cos(W * T) - 2 * ZETA * X[1] - X[0])]
    )
    b = continue_orbits(linear_osc, (0.5, 1.5), steps=800)
    exact = FORCE / np.hypot(1 - b.omega**2, 2 * ZETA * b.omega)
    np.testing.assert_allclose(b.amplitude[:, 0], exact, rtol=1e-5)
    assert b.folds.size == 0 and b.stable.all()


@pytest.mark.slow
def test_stepped_sine_jumps_at_the_folds_within_a_step(duffing_branch):
    from cabctl.floquet import stepped_sine

    w = np.linspace(0.8, 1.8, 51)  # steps of 0.02 rad/s
    jumps = stepped_sine(DUFFING, w).jumps()
    (up,), (down,) = jumps["up"], jumps["down"]
    high, low = max(duffing_branch.folds), min(duffing_branch.folds)
    assert up[0] <= high + 1e-9 and up[1] >= high - 0.02  # jumps down just past the upper fold
    assert down[1] <= low + 1e-9 and down[0] >= low - 0.02


def test_branch_and_stepped_sine_plot(duffing_branch):
    from cabctl.floquet import stepped_sine

    fig = duffing_branch.plot()
    stepped_sine(DUFFING, np.linspace(0.8, 1.8, 11), settle_periods=20).plot(ax=fig.axes[0])
    assert fig.axes[0].get_xlabel() == "forcing frequency ω [rad/s]"


@pytest.mark.slow
def test_heave_frequency_response_has_coexisting_orbits_between_its_folds():
    """35 mm of heave at k_min: the branch turns back twice (the stops bend the resonance
    over); between the folds several periodic responses coexist, each a periodic orbit
    whose multipliers stability() finds again from the branch's state (to 1e-6: the
    continuation steps 2 ms, stability() 1 ms, off the stops' kinks ~1e-3; allow 1e-2)."""
    from cabctl.floquet import frequency_response

    fr = frequency_response(CAB, "heave", 0.035, (1.2, 1.65), "soft", switch=False)
    assert fr.folds_hz.size == 2
    low, high = sorted(fr.folds_hz)
    assert 1.2 < low < high < 1.65
    mid = 0.5 * (low + high)
    crossings = np.nonzero(np.diff(np.sign(fr.frequencies_hz - mid)))[0]
    assert crossings.size == 3  # three responses at one frequency
    k = crossings[0]
    s = stability(
        CAB,
        Sine(amplitude_m=0.035, frequency_hz=float(fr.frequencies_hz[k]), pattern="heave"),
        "soft",
        x_guess=fr.branch.x0[k],
    )
    assert s.max_multiplier == pytest.approx(abs(fr.branch.multipliers[k, 0]), rel=1e-2)
    assert fr.largest_stroke_m().max() > 0.035  # into the stops
    fig = fr.plot()
    assert fig.axes[1].get_xlabel() == "excitation frequency [Hz]"
    assert fr.to_dict()["folds_hz"] == fr.folds_hz.tolist()


@pytest.mark.slow
def test_parametric_roll_is_a_branch_point_and_its_rolling_branch_is_what_simulation_settles_to():
    """35 mm of heave at k_min from 1.28 Hz: the symmetric (roll-free) response loses
    stability in roll at a branch point, where stability() sees the largest multiplier
    cross 1 in roll; the branch followed off it rolls, and a 1 ms simulation started from
    a small roll settles to its roll and heave amplitudes. Tolerance 3 %: the branch takes
    2 ms steps and the stops' kinks cost ~1e-3 in the map; both amplitudes are read off
    sampled periods (measured: within 1.5 %)."""
    from cabctl.floquet import frequency_response
    from cabctl.sim.simulation import simulate
    from controllers import Passive

    fr = frequency_response(CAB, "heave", 0.035, (1.28, 1.40), "soft")
    (f_bp,) = fr.branch_points_hz
    assert 1.3 < f_bp < 1.4
    for f, stable in ((f_bp - 0.01, False), (f_bp + 0.01, True)):
        s = stability(CAB, Sine(amplitude_m=0.035, frequency_hz=f, pattern="heave"), "soft")
        assert s.stable is stable and (stable or s.motion == "roll")
    rolling = [k for k, b in enumerate(fr.branches) if k and b.stable[1:].any()]
    assert rolling
    k = rolling[0]
    b = fr.branches[k]
    i = int(np.argmin(np.abs(b.omega / (2 * math.pi) - 1.32)))
    assert b.stable[i]
    f = float(b.omega[i] / (2 * math.pi))
    x0 = np.zeros(12)
    x0[3] = 0.001  # a small roll off the symmetric response
    sine = Sine(amplitude_m=0.035, frequency_hz=f, pattern="heave", ramp_s=0.0)
    run = simulate(CAB, sine, Passive(k_z=float(CAB.damping_min[0])), t_end=120 / f, x0=x0)
    last = np.asarray(run.t) > run.t[-1] - 1 / f
    for row in ("theta", "z"):
        simulated = 0.5 * np.ptp(np.asarray(run.outputs[row])[last])
        assert fr.response(row, k)[i] == pytest.approx(simulated, rel=0.03)
    assert fr.response("theta", k)[i] > 0.003  # it does roll (the main branch does not)
    assert fr.response("theta")[np.isfinite(fr.response("theta"))].max() < 1e-6
    assert len(fr.to_dict()["secondary"]) == len(fr.branches) - 1


def test_a_branch_without_an_orbit_at_its_start_is_empty_with_the_reason():
    """x'' = x^2 + 1 + cos(w t) has no periodic orbit: no error, a branch of no points whose
    end and failures say why, with the residual."""
    from cabctl.floquet import BranchFailure, continue_orbits

    w = ca.SX.sym("w")
    forced = ca.Function("g", [X, T, w], [ca.vertcat(X[1], X[0] ** 2 + 1.0 + ca.cos(w * T))])
    b = continue_orbits(forced, (1.0, 2.0))
    assert b.omega.size == 0 and b.amplitude.shape == (0, 2) and b.secondary == ()
    assert b.end.startswith("no orbit at the start: search failed: no periodic orbit found at ")
    assert "(residual " in b.end
    assert b.failures == (BranchFailure(1.0, b.end),)
    assert b.failures[0].to_dict() == {"frequency_hz": 1 / (2 * math.pi), "reason": b.end}


def test_a_frequency_response_without_an_orbit_at_its_first_frequency_starts_at_the_next(
    monkeypatch, tmp_path
):
    """No orbit at 1.5 Hz: the response starts at the next frequency tried (1/50 of the
    span on), says so, and keeps the first frequency's reason among its failures, in the
    object, its JSON and the text of `cabctl frequency-response`."""
    import cabctl.floquet.cab_response as cab_response
    from cabctl.cli import main
    from cabctl.core.errors import NoVerdictError
    from cabctl.floquet import frequency_response
    from cabctl.floquet.verdict import NoVerdict

    real = cab_response.stability

    def not_at_the_first(params, sine, damping=None, **kwargs):
        if sine.frequency_hz == 1.5:
            why = "not periodic: at 1.5 Hz (evidence)"
            raise NoVerdictError(why, NoVerdict("not periodic", why))
        return real(params, sine, damping, **kwargs)

    monkeypatch.setattr(cab_response, "stability", not_at_the_first)
    fr = frequency_response(CAB, "heave", 0.005, (1.5, 1.7), "soft", ds=0.1, switch=False)
    b = fr.branch
    assert fr.frequencies_hz[0] == pytest.approx(1.504) and b.end == "span"
    assert b.start == "orbit at 1.504 Hz, the first frequency from 1.5 Hz with one"
    assert [(f.omega, f.reason) for f in b.failures] == [
        (2 * math.pi * 1.5, "no start at 1.5 Hz: not periodic: at 1.5 Hz (evidence)")
    ]
    doc = fr.to_dict()
    assert doc["failures"] == [{"frequency_hz": pytest.approx(1.5), "reason": b.failures[0].reason}]
    assert doc["start"] == b.start
    fr.plot()  # the failure marked

    monkeypatch.setattr("cabctl.cli.commands.floquet.frequency_response", lambda *a, **k: fr)
    monkeypatch.setenv("MPLBACKEND", "Agg")
    text = io.StringIO()
    with contextlib.redirect_stdout(text):
        assert main(["frequency-response", "--out", str(tmp_path)]) == 0
    lines = text.getvalue().splitlines()
    assert f"starts: {b.start}, ends: span" in lines[1]
    assert "  failed at 1.500 Hz: no start at 1.5 Hz: not periodic: at 1.5 Hz (evidence)" in lines


def test_a_branch_going_back_and_forth_at_one_frequency_ends_with_the_reason():
    """Tangents flipping in w at four points within 1e-3 of the span: the branch is stalled
    where two responses meet, not folding; it ends, saying so (unit test of the guard)."""
    from cabctl.floquet.continuation import _stall_reason

    points = [np.array([0.1 * k, 0.0, 1.0 + 1e-6 * (k % 2)]) for k in range(10)]
    tangents = [np.array([1.0, 0.0, (-1.0) ** k]) for k in range(10)]
    assert "turned back and forth 4 times" in _stall_reason(points, tangents, w_scale=1.0)
    folds = [np.array([1.0, 0.0, (-1.0) ** (k // 4)]) for k in range(10)]  # two real folds
    assert _stall_reason(points, folds, w_scale=1.0) is None


# A forced oscillator x driving a mode y through its energy: y = 0 is a symmetric response
# (y -> -y) at every w, whose y-multiplier is exp((C X^2 - K) T) exactly, X = X(w) the
# linear response amplitude (x^2 + (x'/w)^2 = X^2 all along the orbit); it crosses +1 where
# C X(w)^2 = K, on either side of the resonance: two pitchforks, joined by the pair of
# asymmetric responses y = +-sqrt(C X^2 - K) (constant on the orbit).
PF_ZETA, PF_F, PF_C, PF_K = 0.05, 0.1, 1.0, 0.5
X3 = ca.SX.sym("x", 3)
PITCHFORK = ca.Function(
    "pitchfork",
    [X3, T, W],
    [
        ca.vertcat(
            X3[1],
            PF_F * ca.cos(W * T) - 2 * PF_ZETA * X3[1] - X3[0],
            (PF_C * (X3[0] ** 2 + (X3[1] / W) ** 2) - PF_K) * X3[2] - X3[2] ** 3,
        )
    ],
)


def _pf_amplitude(w):
    return PF_F / np.hypot(1 - np.asarray(w) ** 2, 2 * PF_ZETA * np.asarray(w))


@pytest.fixture(scope="module")
def pitchfork_branch():
    from cabctl.floquet import continue_orbits

    return continue_orbits(PITCHFORK, (0.5, 1.5), switch=True)


@pytest.mark.slow
@pytest.mark.slow
def test_branch_points_against_their_closed_form(pitchfork_branch):
    """Both branch points where C X(w)^2 = K, located by the sign change of the bordered
    Jacobian's determinant to 1e-9 of a step (steps ~0.03 rad/s): allow 1e-8 rad/s. No
    fold: the symmetric response has no turning point."""
    from scipy.optimize import brentq

    exact = [
        brentq(lambda w: PF_C * _pf_amplitude(w) ** 2 - PF_K, *ab) for ab in ((0.5, 1), (1, 1.5))
    ]
    b = pitchfork_branch
    np.testing.assert_allclose(b.branch_points, exact, atol=1e-8)
    assert b.folds.size == 0 and b.end == "span"
    inside = (b.omega > exact[0] + 1e-3) & (b.omega < exact[1] - 1e-3)
    outside = (b.omega < exact[0] - 1e-3) | (b.omega > exact[1] + 1e-3)
    assert not b.stable[inside].any() and b.stable[outside].all()


@pytest.mark.slow
def test_secondary_branches_are_the_mirror_pair_of_asymmetric_responses(pitchfork_branch):
    """Switching at the first branch point follows both halves (y > 0 and y < 0); each
    rejoins the symmetric response at the second branch point, and from there nothing new
    is traced. Along them y^2 = C X^2 - K to Newton's tolerance and RK4's O(h^4) error
    (400 steps per period: ~1e-9 relative on X^2; allow 1e-7); both are stable inside."""
    b = pitchfork_branch
    assert len(b.secondary) == 2
    signs = set()
    for s in b.secondary:
        assert s.end == "branch_point"
        np.testing.assert_allclose(s.omega[[0, -1]], b.branch_points, atol=1e-7)
        y, w = s.x0[1:-1, 2], s.omega[1:-1]
        np.testing.assert_allclose(y**2, PF_C * _pf_amplitude(w) ** 2 - PF_K, atol=1e-7)
        assert s.stable[1:-1].all()
        signs.add(float(np.sign(np.median(y))))
    assert signs == {1.0, -1.0}
    fig = b.plot(state=2)
    assert len(fig.axes[0].lines) >= 3


def test_frequency_response_amplitudes_match_a_steady_simulation():
    """A stable point of a small-amplitude heave branch (5 mm, k_min, off the stops)
    against the steady state of a 30 s simulation at that frequency: the stroke and seat
    amplitudes over the last period agree to 1e-3. The transients have decayed by then
    (slowest excited mode, heave at zeta 0.1: e^-24), RK4 at 2 ms against 1 ms differs by
    ~1e-6 off the stops, and reading the peaks off 1 ms samples misses them by < 1e-4."""
    from cabctl import simulate
    from cabctl.floquet import frequency_response
    from controllers import Passive

    fr = frequency_response(CAB, "heave", 0.005, (1.5, 1.7), "soft")
    k = len(fr.frequencies_hz) // 2
    assert fr.branch.stable[k]
    f = float(fr.frequencies_hz[k])
    run = simulate(
        CAB,
        Sine(amplitude_m=0.005, frequency_hz=f, pattern="heave"),
        Passive(k_z=float(CAB.damping_min[0])),
        t_end=30.0,
    )
    last = run.t > 30.0 - 1.0 / f
    for row in ("stroke_front_left", "stroke_rear_right", "seat_acceleration_z"):
        y = run.outputs[row][last]
        simulated = 0.5 * (y.max() - y.min())
        assert fr.response(row)[k] == pytest.approx(simulated, rel=1e-3), row


def _recorder():
    calls = []
    return calls, lambda done, total: calls.append((done, total))


class PlanRefusedError(Exception):
    """Raised by :func:`_refusing_plan`'s callback."""


def _refusing_plan():
    """``(plans, on_plan)``: an ``on_plan`` that keeps the plan it is given and refuses the
    work (:class:`PlanRefusedError`), before any is done."""
    plans = []

    def refuse(plan):
        plans.append(plan)
        raise PlanRefusedError

    return plans, refuse


def _check_progress_calls(calls, total=None):
    """Done counts never decrease, never pass the total, and end at the total."""
    assert calls
    dones = [d for d, _ in calls]
    assert dones == sorted(dones) and all(d <= t for d, t in calls)
    assert calls[-1][0] == calls[-1][1]
    if total is not None:
        assert calls[-1] == (total, total) and all(t == total for _, t in calls)


@pytest.mark.parametrize("workers", [1, 2])
def test_stability_chart_reports_its_points_to_a_progress_callback(workers):
    from cabctl.floquet import stability_chart

    calls, record = _recorder()
    f, a = [1.0, 2.0], [0.005, 0.01]
    stability_chart(CAB, "heave", f, a, "soft", workers=workers, progress=record)
    _check_progress_calls(calls, total=4)


def test_frequency_response_reports_the_span_covered_to_a_progress_callback():
    from cabctl.floquet import frequency_response

    calls, record = _recorder()
    frequency_response(CAB, "heave", 0.005, (1.5, 1.6), "soft", switch=False, progress=record)
    _check_progress_calls(calls, total=100)
    assert len(calls) > 2  # after each continuation step


def test_a_chart_plan_grows_with_the_period_below_the_measured_rates():
    """A point's time grows as its period below SLOW_BELOW_HZ (its settling and Newton's
    periods take as many more steps): a chart at 1 microhertz, a million-second period, is
    sized as such, not at the rate of a point at 1 Hz; above, the measured rate as it was."""
    from cabctl.floquet import stability_chart
    from cabctl.floquet.cab_chart import SECONDS_PER_POINT, SLOW_BELOW_HZ

    plans, refuse = _refusing_plan()

    for f in ([1.0, 2.0], [1e-6, 2e-6]):
        with pytest.raises(PlanRefusedError):
            stability_chart(CAB, "heave", f, [0.005, 0.01], on_plan=refuse, lanes=False)
    assert plans[0].seconds == pytest.approx(4 * SECONDS_PER_POINT / 2)
    slow = (SLOW_BELOW_HZ / 1e-6 + SLOW_BELOW_HZ / 2e-6) * 2 * SECONDS_PER_POINT / 2
    assert plans[1].seconds == pytest.approx(slow)  # 5.8 h, --max-hours can refuse it


@pytest.mark.parametrize(("lanes", "workers"), [(True, 1), (False, 1), (True, 2)])
def test_frequency_responses_report_the_spans_covered_and_their_plan_before_work(lanes, workers):
    """Three amplitudes side by side, one after the other, or dealt out over two worker
    processes: the plan of the three main branches comes before any work (an on_plan that
    raises stops everything, nothing traced), its time that of the branches one process
    traces one after another; the progress is the continuations' shares of the span summed
    (100 each, no branch point switched to) -- on workers, 100 a response as its process
    ends -- never going back. Traced one by one (no lanes, or on workers, where each
    process has fewer than three), each response is frequency_response's to the bit."""
    from cabctl.floquet import FrequencyResponses, frequency_response, frequency_responses

    plans, refuse = _refusing_plan()

    amplitudes, span = [0.005, 0.0075, 0.01], (1.5, 1.6)
    calls, record = _recorder()
    with pytest.raises(PlanRefusedError):
        frequency_responses(CAB, "heave", amplitudes, span, on_plan=refuse, progress=record)
    assert calls == [] and plans[0].what == "frequency responses"
    one = frequency_responses(CAB, "heave", [0.005], span, on_plan=plans.append)
    assert plans[0].count == 3 * plans[1].count and plans[1].workers == 1
    options = {"switch": False, "lanes": lanes, "workers": workers}
    family = frequency_responses(
        CAB, "heave", amplitudes, span, "soft", **options, on_plan=plans.append, progress=record
    )
    assert plans[2].workers == workers
    assert plans[2].seconds == pytest.approx(-(-3 // workers) * plans[1].seconds)
    _check_progress_calls(calls, total=300)
    assert len(calls) > 4 if workers == 1 else len(calls) == 2  # a step, or a process
    assert isinstance(family, FrequencyResponses) and len(family) == 3 and len(one) == 1
    np.testing.assert_array_equal(family.amplitudes_m, amplitudes)
    assert [r.amplitude_m for r in family] == amplitudes and family[1] is family.responses[1]
    if not lanes or workers > 1:
        for a, response in zip(amplitudes, family, strict=True):
            alone = frequency_response(CAB, "heave", a, span, "soft", switch=False)
            np.testing.assert_array_equal(response.branch.amplitude, alone.branch.amplitude)
            np.testing.assert_array_equal(response.branch.multipliers, alone.branch.multipliers)


def test_frequency_responses_summary_and_figure_hold_every_amplitude():
    """The document lists what the responses share and each response's own document; the
    figure has a line of each amplitude in its legend, labelled axes with units."""
    from cabctl.floquet import frequency_responses

    family = frequency_responses(CAB, "heave", [0.005, 0.01], (1.5, 1.6), "soft", switch=False)
    doc = family.to_dict()
    assert doc["amplitudes_m"] == [0.005, 0.01] and doc["pattern"] == "heave"
    assert [r["amplitude_m"] for r in doc["responses"]] == [0.005, 0.01]
    assert doc["responses"][1] == family[1].to_dict()
    top, bottom = family.plot().axes
    assert [t.get_text() for t in top.get_legend().get_texts()] == ["5 mm", "10 mm"]
    assert "[m/s²]" in top.get_ylabel() and "[mm]" in bottom.get_ylabel()
    assert "[Hz]" in bottom.get_xlabel()
    seat = family[1].largest_seat_acceleration_m_s2()
    axes = [family[1].response(f"seat_acceleration_{a}") for a in "xyz"]
    np.testing.assert_array_equal(seat, np.max(axes, axis=0))


@pytest.mark.slow
def test_branch_lane_maps_are_the_one_run_maps_each_lane_at_its_own_frequency():
    """Three forcings at 1.1, 1.3 and 1.7 Hz on the same steps per period, so three step
    sizes, in one call of the lanes: each lane's end state and monodromy are the one-run
    map's to 1e-13 of their size (the vector math library's last bits, about 1e-15 a step,
    over 640 steps; measured 8e-15)."""
    from cabctl.floquet.cab_period_map import (
        branch_lane_maps,
        forcing_parameters,
        run_variational,
        variational_chunk,
    )
    from cabctl.floquet.cab_stability import resolve_damping
    from cabctl.sim.lanes import lane_width

    if lane_width() < 2:
        pytest.skip("no vector lanes on this processor")
    k = resolve_damping(CAB, "soft")
    maps, why = branch_lane_maps(CAB, "z", True, 640, lane_width())
    assert why is None
    rng = np.random.default_rng(3)
    xs = [1e-3 * rng.normal(size=12) for _ in range(3)]
    ps = [
        forcing_parameters(Sine(amplitude_m=0.02, frequency_hz=f, pattern="heave"), k)
        for f in (1.1, 1.3, 1.7)
    ]
    chunk = variational_chunk(CAB, "z", True)
    for (xT, M), x, p in zip(maps.evaluate("variational", xs, ps), xs, ps, strict=True):
        x_one, M_one = run_variational(chunk, 20, x, 2 * math.pi / p[0] / 640, p)
        assert np.abs(xT - x_one).max() <= 1e-13 * np.abs(x_one).max()
        assert np.abs(M - M_one).max() <= 1e-13 * np.abs(M_one).max()
    with pytest.raises(ValueError, match="1 to"):
        maps.evaluate("states", [], [])


@pytest.mark.slow
def test_frequency_responses_in_lanes_are_the_one_by_one_responses():
    """Three amplitudes of heave at k_min through the resonance, traced side by side in vector
    lanes in this process: each is the branch frequency_response() gives -- the same points,
    folds and branch points -- to the continuation's tolerance (its Newton stops at
    residuals of 1e-9, and the lanes' last bits move the iterates within it: measured 7e-9
    relative in frequency and 2e-8 in amplitude on wider spans; allowed 1e-7), the leading
    multiplier's modulus to 1e-6 away from the folds and branch points; and lanes=False
    gives those responses to the bit. At a fold or branch point a multiplier is 1 by
    definition and the monodromy of an orbit on the end stops is not smooth: measured at the
    lower fold of 35 mm, two orbits 4e-13 apart (one by lanes, one by the one-run map, both
    converged) have 1.016 and 0.998 as their largest multiplier, so there neither the
    multipliers nor the stability flag are compared."""
    from cabctl.floquet import frequency_response, frequency_responses

    amplitudes, span = (0.02, 0.03, 0.035), (1.2, 1.6)
    options = {"switch": False, "workers": 1}
    together = frequency_responses(CAB, "heave", amplitudes, span, "soft", **options, lanes=True)
    apart = frequency_responses(CAB, "heave", amplitudes, span, "soft", **options, lanes=False)
    for a, lane, one_by_one in zip(amplitudes, together, apart, strict=True):
        alone = frequency_response(CAB, "heave", a, span, "soft", switch=False)
        assert lane.amplitude_m == alone.amplitude_m == a
        np.testing.assert_array_equal(one_by_one.branch.omega, alone.branch.omega)
        np.testing.assert_array_equal(one_by_one.branch.multipliers, alone.branch.multipliers)
        b, o = lane.branch, alone.branch
        assert b.omega.size == o.omega.size and b.end == o.end
        np.testing.assert_allclose(b.omega, o.omega, rtol=1e-7)
        np.testing.assert_allclose(
            b.amplitude, o.amplitude, rtol=1e-7, atol=1e-7 * np.abs(o.amplitude).max()
        )
        special = np.concatenate([o.folds, o.branch_points])
        away = np.all(np.abs(o.omega[:, None] - special[None, :]) > 1e-6 * o.omega[:, None], 1)
        assert away.sum() >= o.omega.size - 2 * special.size
        np.testing.assert_allclose(
            np.abs(b.multipliers[away, 0]), np.abs(o.multipliers[away, 0]), rtol=1e-6
        )
        np.testing.assert_array_equal(b.stable[away], o.stable[away])
        np.testing.assert_allclose(b.folds, o.folds, rtol=1e-7)
        np.testing.assert_allclose(b.branch_points, o.branch_points, rtol=1e-7)
    assert together[2].folds_hz.size == 2  # 35 mm folds over in the span


def test_frequency_responses_refuses_no_amplitude_and_a_bad_one():
    from cabctl.floquet import frequency_responses

    with pytest.raises(ParameterError, match=r"amplitudes_m = \[\] \[m\]"):
        frequency_responses(CAB, "heave", [], (1.2, 1.6))
    with pytest.raises(ParameterError, match="amplitude"):
        frequency_responses(CAB, "heave", [0.01, -0.02], (1.2, 1.6))


def test_the_closed_loop_options_without_a_law_are_refused_by_name():
    """method, settings, perturbation and lyapunov_periods choose how a law's closed loop
    is analysed; with fixed dampers they would be ignored."""
    from cabctl import RunSettings
    from cabctl.floquet import stability_chart

    sine = Sine(amplitude_m=0.035, frequency_hz=1.32, pattern="heave")
    for given in (
        {"method": "lyapunov"},
        {"settings": RunSettings()},
        {"perturbation": 1e-6},
        {"lyapunov_periods": 30},
    ):
        (name,) = given
        with pytest.raises(ParameterError, match=rf"^{name}: only with law"):
            stability(CAB, sine, "soft", **given)
    for given in ({"method": "ad"}, {"settings": RunSettings()}):
        with pytest.raises(ParameterError, match=r"method, settings: only with law"):
            stability_chart(CAB, "heave", [1.3], [0.03], "soft", **given)


def test_the_multiplier_plot_is_titled_by_the_sine_in_words():
    import matplotlib

    matplotlib.use("Agg")
    sine = Sine(amplitude_m=0.035, frequency_hz=1.32, pattern="heave")
    fig = stability(CAB, sine, "soft", settle_periods=5).plot()
    title = fig.axes[0].get_title()
    assert title.startswith("frame heave (z), 35 mm at 1.32 Hz\n|μ|max 1.4"), title
    assert "{" not in title
