"""The physical limits of a run (:mod:`cabctl.cab.state_limits`): initial states refused, runs
stopped at the first recorded row beyond a limit, time steps beyond RK4's stability refused, and
arguments of the wrong kind named in a TypeError."""

from __future__ import annotations

import dataclasses
import subprocess
import sys
from types import SimpleNamespace

import numpy as np
import pytest
from conftest import mixed_cab, with_clearance

import cabctl.sim.engine
from cabctl import CabParams, ParameterError, SimulationError
from cabctl.cab import state_limits
from cabctl.cab.mount import LINEAR_STOP
from cabctl.cab.ranges import RANGES
from cabctl.cab.springs import AirSpring
from cabctl.core.signals import MOUNT_NAMES, STATES
from cabctl.excitation import Sine, parse_excitation
from cabctl.linear.models import general_model
from cabctl.sim import divergence as run_checks
from cabctl.sim import step_limit
from cabctl.sim.batch import sweep
from cabctl.sim.settings import DEFAULT_DT
from cabctl.sim.simulation import simulate
from controllers import Passive, SkyhookOnOff

DEFAULT = CabParams.default()


def with_mounts(cab: CabParams, name: str, clearance=None, **changes) -> CabParams:
    """``cab`` with every mount changed by ``changes`` (and both stops' ``clearance`` [m])."""
    mounts = tuple(dataclasses.replace(m, **changes) for m in cab.mounts)
    if clearance is not None:
        mounts = tuple(with_clearance(m, clearance) for m in mounts)
    return dataclasses.replace(cab, mounts=mounts, name=name)


#: The default cab on linear 300 kN/m bump stops (the rebound stop is one already): at
#: 5 m/s onto them, it passes the 0.14 m travel, which the progressive stops keep it within.
LINEAR_STOPS = with_mounts(DEFAULT, "linear_stops", bump_stop=LINEAR_STOP)
#: 0.1 m struts: 4 x 35 mm of travel is more than the strut, its length binds first.
SHORT = with_mounts(DEFAULT, "short", length=0.1)
#: 0.5 l bellows: solid 53 mm below the design pose, before the travel.
SMALL_BELLOWS = with_mounts(
    DEFAULT, "small_bellows", spring=AirSpring(effective_area=95e-4, volume=0.5e-3)
)
#: 1 m linear struts with 0.3 m of free stroke: roll and pitch can reach 30 deg.
TALL = with_mounts(CabParams.symmetric(length=1.0), "tall", clearance=0.3)
#: The same on 5 kN/m springs: rolled 0.45 rad, its bushings (1 m below the CG) throw it
#: sideways faster than it rolls.
TALL_SOFT = with_mounts(CabParams.symmetric(length=1.0, c_z=5e3), "tall_soft", clearance=0.3)


def state(**values) -> np.ndarray:
    x = np.zeros(12)
    for name, value in values.items():
        x[STATES.index(name)] = value
    return x


# --------------------------------------------------------------------------- initial state
@pytest.mark.parametrize(
    ("cab", "x0", "match"),
    [
        (
            DEFAULT,
            {"theta": 3.1},
            r"^x0\.theta = 3\.1 \[rad\]: roll beyond the cab's limit of 0\.52 rad \(30 deg\): "
            r"there the mount front_left, 0\.655 m from the CG, moves 0\.33 m",
        ),
        (DEFAULT, {"theta": 1e6}, r"^x0\.theta = 1e\+06 \[rad\]: roll beyond"),
        (DEFAULT, {"psi": -0.6}, r"^x0\.psi = -0\.6 \[rad\]: pitch beyond .* rear_left, 0\.972 m"),
        (DEFAULT, {"v_x": 11.0}, r"^x0\.v_x = 11 \[m/s\]: beyond the limit of 10 m/s"),
        (DEFAULT, {"v_z": -10.5}, r"^x0\.v_z = -10\.5 \[m/s\]: beyond the limit of 10 m/s"),
        (DEFAULT, {"omega_x": 1e3}, r"^x0\.omega_x = 1000 \[rad/s\]: beyond the limit of 10 rad/s"),
        (DEFAULT, {"omega_z": -10.1}, r"^x0\.omega_z = -10\.1 \[rad/s\]: beyond"),
        (
            DEFAULT,
            {"z": -0.5},
            r"^x0 \(z = -0\.5 m\): strut front_left would be -0\.200 m long "
            r"\(0\.3 m at the design pose\): .* the cab pushed through the frame",
        ),
        (
            DEFAULT,
            {"z": 0.2},
            r"^x0 \(z = 0\.2 m\): stroke front_left = 0\.200 m beyond the "
            r"mount's travel in rebound of \+0\.140 m \(4 x its rebound stop's clearance "
            r"0\.035 m: the free stroke, then the stop compressed by 3 more\)",
        ),
        (DEFAULT, {"z": -0.15}, r"stroke front_left = -0\.150 m beyond the mount's travel"),
        (DEFAULT, {"z": 0.1, "psi": -0.05}, r"stroke front_left = 0\.145 m beyond"),
        (DEFAULT, {"phi": 0.6}, r"^x0 \(phi = 0\.6 rad\): stroke front_left = 0\.392 m beyond"),
        (DEFAULT, {"x": 0.4}, r"^x0 \(x = 0\.4 m\): stroke front_left = 0\.200 m beyond"),
        (DEFAULT, {"z": float("nan")}, r"^x0\.z = nan \[m\]: must be finite"),
        (SHORT, {"z": -0.095}, r"strut front_left would be 0\.005 m long \(0\.1 m at the"),
        (
            SMALL_BELLOWS,
            {"z": -0.05},
            r"stroke front_left = -0\.050 m: the air bellow is "
            r"compressed to within 10% of solid \(-0\.053 m\)",
        ),
    ],
)
def test_initial_states_beyond_the_limits_are_refused(cab, x0, match):
    with pytest.raises(ParameterError, match=match):
        simulate(cab, x0=x0, t_end=0.1)


def test_initial_states_within_the_limits_pass_and_are_checked_before_compiling(monkeypatch):
    """Just inside every limit passes; a refused state never reaches the engine."""
    for cab, x0 in (
        (DEFAULT, state(z=0.139)),
        (DEFAULT, state(z=-0.139)),
        (DEFAULT, state(theta=0.1)),  # 0.2 rad: the strokes bind before the 30 deg
        (DEFAULT, state(v_x=9.99, v_z=-9.99, omega_x=9.99, omega_y=-9.99, omega_z=9.99)),
        (TALL, state(theta=0.52, psi=-0.52)),
        (SHORT, state(z=-0.089)),  # a 11 mm strut
    ):
        state_limits.check_initial_state(x0, cab)

    def no_engine(*args, **kwargs):
        raise AssertionError("an engine was built for a refused state")

    monkeypatch.setattr("cabctl.sim.simulation.get_engine", no_engine)
    monkeypatch.setattr("cabctl.sim.batch.get_engine", no_engine)
    with pytest.raises(ParameterError, match=r"x0\.theta"):
        simulate(DEFAULT, x0={"theta": 3.1})
    with pytest.raises(ParameterError, match=r"x0\.theta"):
        sweep(DEFAULT, None, [Passive(), Passive()], x0={"theta": 3.1})


def test_strut_lengths_are_signed():
    """Through the frame the strut length is negative, not the distance (the 0.2 m the
    unsigned model stroke would report as -0.1 m)."""
    np.testing.assert_allclose(state_limits.strut_lengths(state(z=-0.5), DEFAULT), [-0.2] * 4)
    np.testing.assert_allclose(state_limits.strut_lengths(state(), DEFAULT), DEFAULT.lengths)
    frame = np.zeros(24)
    frame[2] = 0.1  # front_left's frame point up 0.1 m
    np.testing.assert_allclose(state_limits.strut_lengths(state(), DEFAULT, frame)[0], 0.2)


# ------------------------------------------------------------------------------ divergence
def rows(n=10, **at):
    """``n`` rows of the design pose and zero strokes; ``at[name] = (row, value)`` sets a
    state (or ``stroke_<mount>``) from that row on."""
    x, strokes = np.zeros((n, 12)), np.zeros((n, 4))
    for name, (row, value) in at.items():
        if name.startswith("stroke_"):
            strokes[row:, MOUNT_NAMES.index(name[7:])] = value
        else:
            x[row:, STATES.index(name)] = value
    return x, strokes


@pytest.mark.parametrize(
    ("cab", "at", "row", "match"),
    [
        (DEFAULT, {"z": (7, np.nan)}, 7, r"^state z = nan$"),
        (DEFAULT, {"omega_y": (2, np.inf), "theta": (1, 0.6)}, 1, r"^roll theta = 34\.4 deg "),
        (DEFAULT, {"theta": (3, 0.6)}, 3, r"^roll theta = 34\.4 deg beyond .* \+-30 deg$"),
        (DEFAULT, {"psi": (4, -0.53)}, 4, r"^pitch psi = -30\.4 deg beyond the cab's limit"),
        (DEFAULT, {"v_y": (5, -10.2)}, 5, r"^v_y = -10\.2 m/s beyond the limit of \+-10 m/s$"),
        (DEFAULT, {"omega_z": (6, 11.0)}, 6, r"^omega_z = 11 rad/s beyond the limit"),
        (
            DEFAULT,
            {"stroke_rear_right": (5, -0.15)},
            5,
            r"^stroke rear_right = -0\.150 m "
            r"beyond the mount's travel in bump of -0\.140 m",
        ),
        (DEFAULT, {"stroke_front_left": (2, 0.141), "psi": (2, 0.6)}, 2, r"^stroke front_left"),
        (
            SHORT,
            {"stroke_front_right": (8, -0.095)},
            8,
            r"^strut front_right 0\.005 m long "
            r"\(0\.1 m at the design pose, 10% of it the shortest\): the cab has reached the frame",
        ),
        (
            SMALL_BELLOWS,
            {"stroke_rear_left": (1, -0.05)},
            1,
            r"^stroke rear_left = -0\.050 m: "
            r"the air bellow is compressed",
        ),
    ],
)
def test_divergence_names_the_first_row_beyond_a_limit(cab, at, row, match):
    """Each kind at the first row beyond it; a non-finite state before any other kind, the
    strokes (the mount's reason) before the angles of the same row."""
    x, strokes = rows(**at)
    violation = run_checks.divergence(np.hstack([x, strokes]), x[-1], cab, strokes_at=12)
    assert violation is not None and violation.row == row
    assert __import__("re").search(match, violation.what), violation.what
    np.testing.assert_array_equal(violation.state, x[row])


def test_divergence_fast_path_and_the_state_after_the_rows():
    x, strokes = rows(theta=(0, 0.5), stroke_front_left=(0, 0.139))
    record = np.hstack([x, np.full((len(x), 3), 1e3), strokes])  # other outputs between
    scan = run_checks.RowScan(DEFAULT, strokes_at=15, rows=len(x))
    assert scan.clear(record, x[-1])
    assert run_checks.divergence(record, x[-1], DEFAULT, 15, scan) is None
    final = state(v_z=np.nan)
    violation = run_checks.divergence(record, final, DEFAULT, 15, scan)
    assert violation.row == len(x) and violation.what == "state v_z = nan"
    assert run_checks.divergence(x, x[-1], DEFAULT) is None  # states only: no strokes
    # the fast path's test of asymmetric stroke bounds is sufficient, the exact scan decides
    short = np.hstack([x, rows(stroke_rear_left=(0, 0.12))[1]])
    assert not run_checks.RowScan(SHORT, 12, len(x)).clear(short, x[-1])
    assert run_checks.divergence(short, x[-1], SHORT, 12) is None


@pytest.fixture
def unlimited(monkeypatch):
    """Bounds wide open (the run records every row), and the real bounds to judge them;
    engines of their own (an engine keeps the bounds of its fast scan)."""
    monkeypatch.setattr(cabctl.sim.engine, "_ENGINES", {})
    real = state_limits.bounds

    def wide(params):
        b = real(params)
        inf = np.full(4, np.inf)
        return dataclasses.replace(b, state=np.full(12, np.inf), stroke_min=-inf, stroke_max=inf)

    monkeypatch.setattr(state_limits, "bounds", wide)  # x0's check reads these
    monkeypatch.setattr(run_checks, "bounds", wide)  # the run's checks these
    return real


class _Broken:
    """A frame whose samples turn NaN from ``t_nan`` on."""

    def __init__(self, t_nan):
        self.t_nan = t_nan

    def sample(self, t, params):
        motion = np.where((t >= self.t_nan)[:, None, None], np.nan, 0.0) * np.ones((1, 4, 3))
        return SimpleNamespace(displacement=motion, velocity=motion)


@pytest.mark.parametrize(
    ("cab", "run", "match"),
    [
        (TALL, {"x0": {"theta": 0.52, "omega_x": 5.0}, "bump_stops": False}, "roll theta = 30"),
        (TALL, {"x0": {"psi": -0.52, "omega_y": -5.0}, "bump_stops": False}, "pitch psi = -30"),
        (TALL, {"x0": {"theta": -0.4, "omega_x": 9.5}, "bump_stops": False}, r"omega_x = 10\.0"),
        (TALL_SOFT, {"x0": {"theta": 0.45, "omega_x": 6.0}, "bump_stops": False}, r"v_y = -10\.0"),
        (LINEAR_STOPS, {"x0": {"v_z": -5.0}}, r"stroke \w+ = -0\.14\d m beyond the mount's travel"),
        (DEFAULT, {"x0": {"v_z": -10.0}}, r"stroke \w+ = -0\.14\d m beyond the mount's travel"),
        (SHORT, {"x0": {"v_z": -5.0}}, r"strut \w+ 0\.0\d\d m long .* reached the frame"),
    ],
)
def test_a_run_stops_at_the_first_recorded_row_beyond_a_limit(unlimited, cab, run, match):
    """The same run with the limits wide open records the whole horizon; the first of its
    rows beyond a real limit (judged here with numpy) is where and when the checked run
    stops, by the kind named. In CasADi's virtual machine: the compiled C is generated from
    the same step function (equal to round-off, tests/test_simulate.py)."""
    kwargs = {"t_end": 0.06, "compiled": False, **run}
    free = simulate(cab, **kwargs)
    b = unlimited(cab)
    strokes = np.column_stack([free.outputs[f"stroke_{m}"] for m in MOUNT_NAMES])
    beyond = (
        ~np.isfinite(free.x).all(axis=1)
        | (np.abs(free.x) > b.state).any(axis=1)
        | (strokes < b.stroke_min).any(axis=1)
        | (strokes > b.stroke_max).any(axis=1)
    )
    assert beyond.any() and beyond[0] == False  # noqa: E712 -- starts within
    t = free.t[np.argmax(beyond)]
    state_limits.bounds = run_checks.bounds = unlimited  # the real limits again, new engine
    cabctl.sim.engine._ENGINES.clear()
    with pytest.raises(SimulationError, match=rf"diverged at t = {t:.4f} s: .*{match}"):
        simulate(cab, **kwargs)


def test_a_run_stops_where_the_frame_turns_non_finite():
    """Frame samples NaN from 30.5 ms on: the step from 30 ms samples the frame at its
    midpoint, 30.5 ms, so the state at 31 ms is the first non-finite one."""
    with pytest.raises(SimulationError, match=r"diverged at t = 0\.0310 s: state x = nan"):
        simulate(DEFAULT, _Broken(0.0305), t_end=0.1, compiled=False)


def test_sweep_flags_the_runs_a_simulation_stops():
    """A 0.1 m heave at 4 Hz drives the strokes past the mount's travel (nothing goes
    non-finite): simulate stops, the sweep flags that run and keeps the others."""
    calm = Sine(amplitude_m=0.002, frequency_hz=1.0)
    hard = Sine(amplitude_m=0.1, frequency_hz=4.0)
    with pytest.raises(SimulationError, match="beyond the mount's travel"):
        simulate(DEFAULT, hard, t_end=1.0)
    result = sweep(DEFAULT, [calm, hard, calm], t_end=1.0)
    assert result.diverged.tolist() == [False, True, False]


# ------------------------------------------------------------------------------- time step
def test_a_too_large_step_is_refused_with_the_limit_and_the_mode():
    with pytest.raises(
        ParameterError,
        match=r"^dt = 0\.1 s is too large for this cab: RK4 is stable up to about 0\.0543 s "
        r"here \(stiffest mode: bushings of all four mounts, f = 8\.46 Hz, zeta = 0\.26, "
        r"linearised with end stops\); use dt <= 0\.0434 s",
    ):
        simulate(LINEAR_STOPS, dt=0.1, control_period=0.1)
    # the progressive bump stops at the deepest penetration the travel allows, 105 mm:
    # 100 kN/m + 3 x 2e8 N/m^3 x (0.105 m)^2 = 6.7 MN/m
    with pytest.raises(
        ParameterError,
        match=r"^dt = 0\.02 s is too large for this cab: RK4 is stable up to about 0\.0191 s "
        r"here \(stiffest mode: end stops of rear_left, rear_right, f = 23\.73 Hz, "
        r"zeta = 0\.01, linearised with end stops\); use dt <= 0\.0153 s",
    ):
        simulate(DEFAULT, dt=0.02, control_period=0.02)
    # a passive law applies its damping unclipped: 1 MN s/m sets a real pole at -3291 1/s
    with pytest.raises(ParameterError, match=r"dampers of rear_left, rear_right, a real pole"):
        simulate(DEFAULT, law=Passive(k_z=1e6), t_end=0.1, compiled=False)


CABS = {
    "default": DEFAULT,
    "symmetric": CabParams.symmetric(),
    "mixed": mixed_cab(),
    "light_damping": CabParams.symmetric(k_z=200.0),
    "undamped": CabParams.symmetric(k_z=0.0, k_xy=0.0, k_min=0.0),
    "stiff_range": CabParams.symmetric(gravity=0.0, k_z=0.0, k_min=0.0, k_max=1e5),
    "short": SHORT,
    "small_bellows": SMALL_BELLOWS,
}


@pytest.mark.parametrize("name", CABS)
def test_the_default_step_passes_on_every_cab_and_damping_extreme(name):
    """Passive, k_min and k_max (the default), a passive law at 0 and at k_max, with and
    without end stops: 1 ms is at least 8 times below the limit (the stiffest, k_max =
    100 kN s/m, gives 8.7 ms; the repo's real cabs 66 ms)."""
    cab = CABS[name]
    for bump_stops in (True, False):
        for damping in (None, 0.0, cab.damping_max):
            step_limit.check_step(cab, DEFAULT_DT, bump_stops, damping)
            assert step_limit.rk4_step_limit(cab, bump_stops, damping).dt_max > 8 * DEFAULT_DT


def test_rk4_region_on_the_axes():
    """The region's reach: 2.785 on the negative real axis, 2 sqrt(2) on the imaginary
    axis (to 1e-9: bisection to round-off)."""
    np.testing.assert_allclose(step_limit.rk4_radius([-1.0, 1j]), [2.785294, 2 * np.sqrt(2)], 1e-6)
    assert step_limit.rk4_amplification(-2.7) < 1 < step_limit.rk4_amplification(-2.8)


def test_rk4_radius_bounds_over_the_left_half_plane_hold():
    """The bounds that let a design sweep's check skip the poles that cannot set a limit
    (``_RADIUS_BOUNDS``) hold on 40 001 directions from the imaginary axis to the negative
    real one (measured 2.6156-2.9601), and the pruned batch gives each cab's own limit."""
    angles = np.linspace(np.pi / 2, np.pi, 40_001)
    r = step_limit.rk4_radius(np.exp(1j * angles))
    low, high = step_limit._RADIUS_BOUNDS
    assert low < r.min() and r.max() < high
    cabs = [CabParams.default(), CabParams.default().with_damping(9000.0)]
    matrices = [step_limit._system_matrix(c, True, c.damping) for c in cabs]
    own = [step_limit.rk4_step_limit(c, True, c.damping).dt_max for c in cabs]
    np.testing.assert_allclose(step_limit._batch_step_limits(matrices), own, rtol=1e-12)


def _stable(cab, dt, bump_stops, x0, n=400):
    """Whether ``n`` RK4 steps of ``dt`` from ``x0`` (free vibration) end smaller than they
    started (an unstable mode grows by |R| per step: e^4 over 400 steps for |R| = 1.01)."""
    try:
        r = simulate(
            cab,
            x0=x0,
            t_end=n * dt,
            dt=dt,
            control_period=dt,
            bump_stops=bump_stops,
            compiled=False,
        )
    except SimulationError:  # the growth reached non-finite states
        return False
    return bool(np.abs(r.x[-50:]).max() < np.abs(r.x[0]).max())


def _empirical_limit(cab, estimate, bump_stops, x0):
    """The stability boundary of the engine's RK4 by bisection on dt between 0.6 and 1.4
    times the estimate, to 1/64 of that bracket (1.3 %)."""
    lo, hi = 0.6 * estimate, 1.4 * estimate
    assert _stable(cab, lo, bump_stops, x0) and not _stable(cab, hi, bump_stops, x0)
    for _ in range(6):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if _stable(cab, mid, bump_stops, x0) else (lo, mid)
    return 0.5 * (lo + hi)


@pytest.mark.parametrize("bump_stops", [False, True])
def test_the_step_limit_is_the_engines_stability_boundary(monkeypatch, unlimited, bump_stops):
    """The symmetric cab's free vibration from 0.1 mm and 0.1 mrad in every coordinate
    (linear to ~1e-4), stepped by the engine: the empirical boundary is within 3 % of the
    estimate. 3 %: the bisection's resolution (1.3 %), plus the growth that 400 steps need
    to show (|R| > 1.003, about 1 % past the boundary); the linear model is the nonlinear
    one to ~1e-4 at this amplitude. With end stops: a 1 um free stroke keeps them engaged
    all the time (the limits are opened, the 4 um travel would stop the run at once)."""
    monkeypatch.setattr(step_limit, "STEP_MARGIN", 10.0)  # let the check pass the unstable steps
    cab = CabParams.symmetric()
    if bump_stops:  # a free stroke far below any real mount's, so the stops stay engaged
        low = RANGES["clearance"]
        monkeypatch.setitem(RANGES, "clearance", dataclasses.replace(low, low=1e-7))
        cab = with_mounts(cab, "always_on_the_stops", clearance=1e-6)
    x0 = {name: 1e-4 for name in STATES[:6]}
    estimate = step_limit.rk4_step_limit(cab, bump_stops, cab.damping).dt_max
    empirical = _empirical_limit(cab, estimate, bump_stops, x0)
    assert empirical == pytest.approx(estimate, rel=0.03)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"t_end": 0.0}, r"^t_end = 0\.0 \[s\]: must be positive"),
        ({"t_end": float("inf")}, r"^t_end = inf \[s\]: must be finite"),
        ({"t_end": float("nan")}, r"^t_end = nan \[s\]: must be finite"),
        ({"t_end": "1"}, r"^t_end = '1': expected a number \[s\]"),
        ({"dt": 0.0}, r"^dt = 0\.0 \[s\]: must be positive"),
        ({"dt": float("nan")}, r"^dt = nan \[s\]: must be finite"),
        ({"control_period": 0.0}, r"^control_period = 0\.0 \[s\]: must be positive"),
        ({"control_period": float("inf")}, r"^control_period = inf \[s\]: must be finite"),
        ({"control_period": 2.5e-3}, r"^control_period = 0\.0025 \[s\]: must be a whole"),
    ],
)
def test_times_must_be_plausible(kwargs, match):
    with pytest.raises(ParameterError, match=match):
        simulate(DEFAULT, **{"t_end": 0.1, "compiled": False, **kwargs})


# ------------------------------------------------------------------------------ arg kinds
SINE = Sine(amplitude_m=0.005, frequency_hz=0.45)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"params": "default"}, r"^params = 'default': expected a CabParams"),
        (
            {"law": "skyhook"},
            r"^law = 'skyhook': expected a control law .* not "
            r"its name",
        ),
        ({"law": 42}, r"^law = 42: expected a control law"),
        (
            {"law": SkyhookOnOff},
            r"expected a control law .* \(the class: make one, "
            r"SkyhookOnOff\(\)\)$",
        ),
        ({"excitation": object()}, r"^excitation = <object .*>: expected an excitation"),
        ({"excitation": 0.005}, r"^excitation = 0\.005: expected an excitation .* a spec string"),
        ({"x0": np.zeros((3, 4))}, r"^x0: a 2-D array of shape \(3, 4\); expected a mapping"),
        ({"x0": [[0.0] * 12]}, r"^x0: a 2-D array of shape \(1, 12\)"),
        ({"x0": "z=0.1"}, r"^x0 = 'z=0\.1': expected a mapping \{name: value\} or 12 numbers"),
        ({"x0": 0.1}, r"^x0 = 0\.1: expected a mapping"),
        ({"x0": ["a"] * 12}, r"^x0 = \['a', .*: expected a mapping"),
        ({"x0": {"z": "0.1"}}, r"^x0\.z = '0\.1': expected a number \[m\]"),
        ({"x0": {"z": True}}, r"^x0\.z = True: expected a number \[m\]"),
        ({"bump_stops": "no"}, r"^bump_stops = 'no': expected True or False$"),
        ({"bump_stops": 1}, r"^bump_stops = 1: expected True or False$"),
        ({"compiled": "yes"}, r"^compiled = 'yes': expected True or False$"),
        ({"settings": {"dt": 1e-3}}, r"^settings = \{'dt': 0\.001\}: expected a RunSettings"),
    ],
)
def test_simulate_names_an_argument_of_the_wrong_kind(kwargs, match):
    params = kwargs.pop("params", DEFAULT)
    with pytest.raises(TypeError, match=match):
        simulate(params, **{"t_end": 0.1, **kwargs})


@pytest.mark.parametrize(
    ("args", "kwargs", "match"),
    [
        ((SINE, [Passive(), "skyhook"]), {}, r"^laws\[1\] = 'skyhook': expected a law"),
        ((SINE, [object()]), {}, r"^laws\[0\] = <object .*>: expected a control law"),
        ((SINE, 42), {}, r"^laws = 42: expected a control law"),
        (([SINE, object()],), {}, r"^excitations\[1\] = <object .*>: expected an excitation"),
        ((42,), {}, r"^excitations = 42: expected an excitation"),
        ((), {"threads": 2.5}, r"^threads = 2\.5: expected an integer >= 1$"),
        ((), {"threads": True}, r"^threads = True: expected an integer >= 1$"),
        ((), {"threads": "2"}, r"^threads = '2': expected an integer >= 1$"),
        ((), {"metrics": 42}, r"^metrics = 42: expected metric names"),
        ((), {"metrics": ["peak_roll_rad", 1]}, r"^metrics = \['peak_roll_rad', 1\]: expected"),
        ((), {"bump_stops": "no"}, r"^bump_stops = 'no': expected True or False$"),
        ((), {"x0": np.zeros((2, 6))}, r"^x0: a 2-D array of shape \(2, 6\)"),
    ],
)
def test_sweep_names_an_argument_of_the_wrong_kind(args, kwargs, match):
    match = match.replace("expected a law", "expected a control law")
    with pytest.raises(TypeError, match=match):
        sweep(DEFAULT, *args, **{"t_end": 0.1, **kwargs})


@pytest.mark.slow
def test_an_excitation_spec_string_is_parsed_as_on_the_command_line():
    spec = "sine:amplitude=0.005,frequency=0.45"
    by_spec = simulate(DEFAULT, spec, t_end=0.5)
    by_object = simulate(DEFAULT, parse_excitation(spec), t_end=0.5)
    np.testing.assert_array_equal(by_spec.x, by_object.x)
    assert by_spec.info["excitation"]["spec"] == parse_excitation(spec).to_spec()
    torsion = "sine:amplitude=0.004,frequency=0.9,pattern=torsion"
    shared = sweep(DEFAULT, spec, [Passive(k_z=k) for k in (1e3, 4e3)], t_end=0.5)
    per_run = sweep(DEFAULT, [spec, torsion], t_end=0.5)
    objects = sweep(DEFAULT, [parse_excitation(spec), parse_excitation(torsion)], t_end=0.5)
    for name, values in per_run.metrics.items():
        np.testing.assert_array_equal(values, objects.metrics[name])
    assert not shared.diverged.any()
    with pytest.raises(ParameterError, match=r"^excitation = 'sine:amplitude=x': sine\.amp"):
        simulate(DEFAULT, "sine:amplitude=x")
    with pytest.raises(ParameterError, match=r"^excitations\[1\] = 'bump:height=1,lenght=1'"):
        sweep(DEFAULT, [spec, "bump:height=1,lenght=1"])


# ------------------------------------------------------------------------------------ CLI
def test_cli_refuses_impossible_initial_states_with_one_error_line():
    """The reproducers: each exits 2 with a single ``error:`` line naming the field (run
    concurrently: each pays the interpreter's start-up, not the compile)."""
    cases = {
        "theta=3.1": "x0.theta = 3.1 [rad]: roll beyond",
        "theta=1e6": "x0.theta = 1e+06 [rad]: roll beyond",
        "omega_x=1e3": "x0.omega_x = 1000 [rad/s]: beyond",
        "z=-0.5": "strut front_left would be -0.200 m long",
    }
    procs = {
        x0: subprocess.Popen(
            [sys.executable, "-m", "cabctl", "simulate", "--t-end", "1", "--x0", x0],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for x0 in cases
    }
    for x0, proc in procs.items():
        out, err = proc.communicate(timeout=120)
        assert proc.returncode == 2, (x0, out, err)
        lines = err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("error: "), err
        assert cases[x0] in lines[0], lines[0]


@pytest.mark.slow
def test_the_damping_envelope_bounds_the_step_limit_of_settings_between_its_ends():
    """check_applied_damping checks a sweep's passive laws at the per-mount largest and
    smallest damping only. Any setting between them (200 random per-mount ranges up to
    20 kN s/m, random points inside) has a step limit at least 90 % of the smaller end's:
    inside the 80 % margin of check_step, so no run of the sweep escapes the check."""
    rng = np.random.default_rng(1)
    for bump_stops in (True, False):
        worst = 1.0
        for _ in range(200):
            ends = rng.uniform(0.0, 2e4, (2, 4))
            low, high = ends.min(axis=0), ends.max(axis=0)
            inside = low + rng.uniform(0.0, 1.0, 4) * (high - low)
            bound = min(
                step_limit.rk4_step_limit(DEFAULT, bump_stops, k).dt_max for k in (low, high)
            )
            worst = min(
                worst, step_limit.rk4_step_limit(DEFAULT, bump_stops, inside).dt_max / bound
            )
        assert worst >= 0.9, (bump_stops, worst)
        assert worst >= step_limit.STEP_MARGIN


def test_a_sweep_checks_the_step_once_for_its_passive_laws(monkeypatch):
    calls = []
    original = step_limit.check_step
    monkeypatch.setattr(
        step_limit,
        "check_step",
        lambda *a, **k: calls.append(k.get("damping")) or original(*a, **k),
    )
    laws = [Passive(k_z=k) for k in np.linspace(500.0, 8000.0, 50)]
    step_limit.check_applied_damping(DEFAULT, DEFAULT_DT, True, laws)
    assert len(calls) == 2
    np.testing.assert_array_equal(calls[0], np.full(4, 8000.0))
    np.testing.assert_array_equal(calls[1], np.full(4, 500.0))
    with pytest.raises(ParameterError, match=r"dt = 0\.001 s is too large"):
        step_limit.check_applied_damping(DEFAULT, DEFAULT_DT, True, [*laws, Passive(k_z=1e6)])


def test_the_batched_check_gives_every_cabs_limit_and_its_error():
    """check_design_steps over many cabs passes exactly where check_step passes on each and raises
    check_step's error, labelled, for the first that fails. The limits of the boundary
    cases are set from check_step's own: 1.001 and 0.999 of STEP_MARGIN times the limit, a
    margin far above the eigensolvers' round-off (1e-13 of |lambda|)."""
    cabs = list(CABS.values())
    step_limit.check_design_steps(cabs, DEFAULT_DT, True)
    step_limit.check_design_steps(cabs, DEFAULT_DT, False)
    worst = min(step_limit.rk4_step_limit(cab, True).dt_max for cab in cabs)
    step_limit.check_design_steps(cabs, 0.999 * step_limit.STEP_MARGIN * worst, True)
    too_large = 1.001 * step_limit.STEP_MARGIN * worst
    first = next(
        i for i, c in enumerate(cabs) if step_limit.rk4_step_limit(c, True).dt_max == worst
    )
    with pytest.raises(ParameterError) as single:
        step_limit.check_step(cabs[first], too_large, True)
    with pytest.raises(ParameterError) as batched:
        step_limit.check_design_steps(cabs, too_large, True)
    assert str(batched.value) == f"params[{first}] ({cabs[first].name!r}): {single.value}"
    # a damping a passive law applies as it is: checked besides the cab's own range
    applied = [(np.full(4, 1e6),) if i == 2 else () for i in range(len(cabs))]
    with pytest.raises(ParameterError, match=r"^params\[2\] \('mixed'\): dt = 0\.001 s"):
        step_limit.check_design_steps(cabs, DEFAULT_DT, True, applied=applied)
    with pytest.raises(ParameterError, match=r"^dt = -1\.0 \[s\]: must be positive"):
        step_limit.check_design_steps(cabs, -1.0)


def test_the_batched_checks_system_matrices_are_the_single_checks_bit_for_bit():
    """check_design_steps linearises all its cabs at once and builds the matrices of all
    their damping settings at once: the same matrices as rk4_step_limit's, one cab and one
    setting at a time, and each linearisation's stroke map is the general model's."""
    cabs = list(CABS.values())
    settings = [
        (i, k)
        for i, cab in enumerate(cabs)
        for k in (cab.damping, cab.damping_min, cab.damping_max, np.full(4, 1e4))
    ]
    owner = [i for i, _ in settings]
    for bump_stops in (True, False):
        systems = step_limit._linear_systems(cabs, bump_stops)
        for i, cab in enumerate(cabs):
            one = step_limit._linear_system(cab, bump_stops)
            assert all(np.array_equal(a[i], b) for a, b in zip(systems, one, strict=True))
            assert np.array_equal(one[3], general_model(cab).stroke_map)
        batched = step_limit._system_matrices(
            *(part[owner] for part in systems), np.array([k for _, k in settings])
        )
        for (i, k), matrix in zip(settings, batched, strict=True):
            assert np.array_equal(matrix, step_limit._system_matrix(cabs[i], bump_stops, k))


def test_a_sweep_names_the_design_whose_step_is_too_large():
    """0.02 s passes the linear stops (limit 0.0543 s) and not the default's progressive
    ones (0.0191 s)."""
    stiff = dataclasses.replace(DEFAULT, name="stiff")
    with pytest.raises(ParameterError, match=r"^params\[1\] \('stiff'\): dt = 0\.02 s is too"):
        sweep([LINEAR_STOPS, stiff], None, t_end=0.5, dt=0.02, control_period=0.02)
