"""The CasADi nonlinear model: equilibrium, linearization, energy, second implementation."""

from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np
import pytest
from conftest import linked_cab, mixed_cab
from conftest import undamped as without_dampers

from cabctl import MOUNT_NAMES, AirSpring, CabParams, EndStop, TabulatedSpring, linear
from cabctl.model.nonlinear import CabModel
from cabctl.model.numpy_twin import NumpyTwin


def sprung_cab() -> CabParams:
    """The default cab on measured springs: tabulated curves front-left and rear-right, a
    rolling-lobe bellow whose area grows in bump front-right, the default bellow rear-left;
    progressive stops of unequal clearance either way."""
    base = CabParams.default()
    x = np.linspace(0.0, 0.12, 13)  # 10 mm apart; 3.3 kN at about 66 mm
    front = TabulatedSpring(x, 3290.0 * (x / 0.066) * (1 + 4 * (x - 0.066) ** 2 / 0.066))
    rear = TabulatedSpring(x, 20e3 * x + 2e6 * x**3)
    springs = [
        front,
        AirSpring(effective_area=95e-4, volume=2.3e-3, area_slope=-0.03),
        base.mounts[2].spring,
        rear,
    ]
    stops = [
        (EndStop(0.03, 80e3, 3e8), EndStop(0.04, 200e3, 1e8)),
        (EndStop(0.035, 100e3, 2e8), EndStop(0.03, 300e3)),
        (EndStop(0.025, 0.0, 1e9), EndStop(0.035, 300e3)),
        (EndStop(0.035, 100e3, 2e8), EndStop(0.045, 150e3, 5e8)),
    ]
    mounts = tuple(
        dataclasses.replace(m, spring=s, bump_stop=b, rebound_stop=r)
        for m, s, (b, r) in zip(base.mounts, springs, stops, strict=True)
    )
    return dataclasses.replace(base, mounts=mounts, name="sprung")


MIXED = mixed_cab()
SPRUNG = sprung_cab()
CABS = [CabParams.default(), CabParams.symmetric(), MIXED, SPRUNG, linked_cab()]
IDS = ["default", "symmetric", "mixed", "sprung", "linked"]


@pytest.mark.parametrize("cab", CABS, ids=IDS)
def test_equilibrium_residual_vanishes(cab):
    """The design pose balances gravity: residual below 1e-12 of the weight."""
    eq = CabModel(cab).equilibrium()
    weight = cab.mass * cab.gravity
    assert np.abs(eq.residual_force).max() < 1e-12 * weight
    assert np.abs(eq.residual_moment).max() < 1e-12 * weight
    np.testing.assert_allclose(eq.state, 0.0, atol=1e-12)


@pytest.mark.parametrize("cab", CABS, ids=IDS)
def test_linearize_equals_the_general_linear_model(cab):
    """CasADi's Jacobian at equilibrium is the geometry-assembled model, to round-off."""
    nl = CabModel(cab).linearize()
    lin = linear.general_state_space(cab)
    assert nl.state_labels == lin.state_labels
    assert nl.input_labels == lin.input_labels
    assert nl.output_labels == lin.output_labels
    for name in "ABCD":
        a, b = getattr(nl, name), getattr(lin, name)
        assert np.abs(a - b).max() <= 1e-12 * np.abs(b).max(), name


def test_linearize_without_gravity_is_eq10():
    cab = dataclasses.replace(CabParams.symmetric(), gravity=0.0)
    nl, eq10 = CabModel(cab).linearize(), linear.state_space(cab)
    for name in "ABCD":
        a, b = getattr(nl, name), getattr(eq10, name)
        assert np.abs(a - b).max() <= 1e-12 * np.abs(b).max(), name


def test_linearize_with_gravity_differs_from_eq10_by_the_preload_stiffness():
    """K_nonlinear - K_Eq10 = -Mg (z0 + z0^2/L) in roll/pitch, -Mg/L sideways (closed form)."""
    cab = CabParams.symmetric()
    M, g, z0, L = cab.mass, cab.gravity, -cab.positions[0, 2], cab.lengths[0]
    x0, y0 = cab.positions[0, 0], cab.positions[0, 1]
    mass = np.diag(linear.eq10_model(cab).mass)
    K_nl = -mass[:, None] * CabModel(cab).linearize().A[6:, :6]
    K_eq10 = linear.eq10_model(cab).stiffness
    W = M * g
    x, y, _, th, ps, ph = range(6)
    expected = np.zeros((6, 6))
    expected[x, x] = expected[y, y] = -W / L
    expected[y, th] = expected[th, y] = -W * z0 / L
    expected[x, ps] = expected[ps, x] = W * z0 / L
    expected[th, th] = expected[ps, ps] = -W * (z0 + z0**2 / L)
    expected[ph, ph] = -W * (x0**2 + y0**2) / L
    np.testing.assert_allclose(K_nl - K_eq10, expected, atol=1e-9 * np.abs(K_eq10).max())


@pytest.mark.parametrize("cab", CABS, ids=IDS)
def test_rhs_equals_the_numpy_implementation(cab):
    """Random large states (angles to 0.4 rad, strokes into the end stops) and inputs."""
    model, ref = CabModel(cab), NumpyTwin(cab)
    rng = np.random.default_rng(1)
    for _ in range(20):
        x = np.concatenate(
            [rng.normal(0, 0.03, 3), rng.uniform(-0.4, 0.4, 3), rng.normal(0, 0.5, 6)]
        )
        k = rng.uniform(0, 8e3, 4)
        frame = np.concatenate([rng.normal(0, 0.02, 12), rng.normal(0, 0.3, 12)])
        got = model.derivative(x, k, frame)
        want = ref(x, k, frame)
        np.testing.assert_allclose(got, want, rtol=1e-10, atol=1e-10 * np.abs(want).max())


@pytest.mark.parametrize("side", ["bump", "rebound"])
def test_rhs_equals_the_numpy_implementation_in_the_stops(side):
    """Heave into the stops (60 mm of bump, 65 mm of rebound, every mount at least 5 mm
    into its stop) with small random tilts, rates and frame motion: the CasADi model and
    the numpy twin agree to round-off (the stop forces are ~1e4 N there, the differences
    ~1e-11 of them), with tabulated springs and a sloped bellow."""
    model, ref = CabModel(SPRUNG), NumpyTwin(SPRUNG)
    rng = np.random.default_rng(4)
    for _ in range(10):
        x = np.zeros(12)
        x[2] = -0.06 if side == "bump" else 0.065
        x[3:5] = rng.normal(0, 0.005, 2)
        x[6:] = rng.normal(0, 0.3, 6)
        frame = np.concatenate([rng.normal(0, 0.001, 12), rng.normal(0, 0.1, 12)])
        strokes, *_ = ref.mount_motion(x, frame)
        clearance = [getattr(m, f"{side}_stop").clearance for m in SPRUNG.mounts]
        assert np.all(np.abs(strokes) > np.array(clearance) + 0.005)  # engaged, 5+ mm deep
        k = rng.uniform(0, 8e3, 4)
        got, want = model.derivative(x, k, frame), ref(x, k, frame)
        np.testing.assert_allclose(got, want, rtol=1e-11, atol=1e-11 * np.abs(want).max())
        # and the stops do act: without them the accelerations differ by g's
        free = NumpyTwin(SPRUNG, bump_stops=False)(x, k, frame)
        assert np.abs(free[8] - want[8]) > 10.0


def test_linear_stops_reproduce_the_former_model():
    """The symmetric cab keeps its linear 300 kN/m stops at +-35 mm: its right-hand side
    and energy in both stops and a 0.3 s run from 15 mm into them equal the numbers of the
    model before the end stops became elements (bit for bit on the machine they were
    taken on; 1e-14 here, round-off of a different build)."""
    from cabctl.sim.simulation import simulate

    cab = CabParams.symmetric()
    model = CabModel(cab)
    x = np.array([0.001, -0.002, -0.05, 0.05, -0.03, 0.01, 0.1, -0.2, 0.3, 0.4, -0.5, 0.6])
    before = [0.1, -0.2, 0.3, 0.3827670126455241, -0.5293626317598902, 0.5745190858008135,
              -19.897267099887685, -28.83230915660141, 14.359474321469227, -33.54130293120228,
              38.29293248941274, -12.432960408423801]  # fmt: skip
    np.testing.assert_allclose(model.derivative(x), before, rtol=1e-14, atol=1e-14)
    assert model.energy(x) == pytest.approx(2744.069956780094, rel=1e-14)
    run = simulate(cab, x0={"z": 0.045, "psi": -0.01}, t_end=0.3, compiled=False)
    after = [0.008923640238979347, 0.0, -0.003361668948821569, 0.0, 0.008548598902596662, 0.0,
             0.027621964079662262, 0.0, -0.031410313263334856, 0.0, -0.0069831981896230425,
             0.0]  # fmt: skip
    np.testing.assert_allclose(run.x[-1], after, rtol=1e-12, atol=1e-15)


def test_energy_is_conserved_in_the_stops_when_undamped():
    """No damping anywhere: dE/dt = grad E . xdot vanishes to round-off (symbolic, the
    stops' potential is their force's), at states in the bump and the rebound stops; and an
    RK4 run of 1 ms steps bouncing between them for 1 s keeps its 883 J to 1e-4 (measured
    1.6e-5: RK4 steps across a stop's contact, where the stiffness jumps, lose their
    fourth order)."""
    from cabctl.sim.simulation import simulate
    from controllers import Passive

    cab = without_dampers(SPRUNG)
    model = CabModel(cab)
    x, frame0 = model.x_sym, ca.DM.zeros(24)
    E = model._energy(x, frame0)
    dE = ca.Function(
        "dE", [x], [ca.jacobian(E, x) @ model.rhs(x, ca.DM.zeros(4), frame0, ca.DM.zeros(6))]
    )
    rng = np.random.default_rng(5)
    for z in (-0.06, 0.065):
        for _ in range(5):
            xv = np.concatenate([[0, 0, z], rng.normal(0, 0.005, 3), rng.normal(0, 0.5, 6)])
            assert abs(float(dE(xv))) < 1e-6  # [W], terms ~1e4 W
    x0 = {"z": -0.06, "theta": 0.004}  # in the bump stops, bouncing into the rebound ones
    run = simulate(cab, law=Passive(k_z=0.0), x0=x0, t_end=1.0, compiled=False)
    energy = np.array([model.energy(row) for row in run.x])
    strokes = run.outputs["stroke_front_left"]
    assert strokes.min() < -0.03 - 0.01 and strokes.max() > 0.04  # both stops engaged
    assert np.abs(energy - energy[0]).max() < 1e-4 * energy[0]


def test_mount_sensors_equal_the_numpy_implementation():
    """The controllers' stroke, stroke rate and attachment-point velocity (CasADi) equal
    NumpyTwin.mount_motion, which the closed-loop benchmark baseline uses."""
    cab = CabParams.default()
    model, ref = CabModel(cab), NumpyTwin(cab)
    rng = np.random.default_rng(2)
    for _ in range(10):
        x = np.concatenate(
            [rng.normal(0, 0.03, 3), rng.uniform(-0.4, 0.4, 3), rng.normal(0, 0.5, 6)]
        )
        frame = np.concatenate([rng.normal(0, 0.02, 12), rng.normal(0, 0.3, 12)])
        sensed = np.asarray(model.sensors(x, np.zeros(4), frame, np.zeros(6))).ravel()
        for got, want in zip(np.split(sensed[:12], 3), ref.mount_motion(x, frame), strict=True):
            np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-14)


def test_energy_rate_is_the_damper_power():
    """dE/dt along the model = power of dampers and bushing dampers (frame at rest):
    zero when undamped, the (negative) damper power otherwise. Symbolic, exact."""
    cab = CabParams.default()
    model = CabModel(cab)
    x, k = model.x_sym, model.k_sym
    frame0 = ca.DM.zeros(24)
    E = model._energy(x, frame0)
    xdot = model.rhs(x, k, frame0, ca.DM.zeros(6))
    dE = ca.Function("dE", [x, k], [ca.jacobian(E, x) @ xdot])
    rng = np.random.default_rng(2)
    undamped = CabModel(without_dampers(cab))
    dE0 = ca.Function(
        "dE0",
        [undamped.x_sym],
        [
            ca.jacobian(undamped._energy(undamped.x_sym, frame0), undamped.x_sym)
            @ undamped.rhs(undamped.x_sym, ca.DM.zeros(4), frame0, ca.DM.zeros(6))
        ],
    )
    for _ in range(10):
        xv = np.concatenate(
            [rng.normal(0, 0.02, 3), rng.uniform(-0.3, 0.3, 3), rng.normal(0, 0.5, 6)]
        )
        # individual power terms are ~1e4 N x 1 m/s; round-off leaves ~1e-12 of that
        assert abs(float(dE0(xv))) < 1e-6  # [W]
        kv = rng.uniform(0, 8e3, 4)
        out = model.outputs(xv, kv)
        damper = sum(out[f"damper_power_{m}"] for m in MOUNT_NAMES)
        assert damper <= 0.0
        assert float(dE(xv, kv)) <= damper + 1e-9  # bushing and rod dampers dissipate too


def test_seat_acceleration_includes_the_centripetal_term():
    """Pure yaw rate w, no forces beyond equilibrium: seat accel = -w^2 (x_s, y_s) + ..."""
    base = CabParams.default()
    cab = dataclasses.replace(
        base,
        gravity=0.0,
        mounts=tuple(dataclasses.replace(m, bushing_damping=0.0) for m in base.mounts),
    )
    model = CabModel(cab, bump_stops=False)
    w = 0.5
    x = np.zeros(12)
    x[11] = w  # omega_z
    out = model.outputs(x, np.zeros(4))
    xs, ys, _ = cab.seat
    # at the design pose, undamped and unloaded, the mounts exert no force: the CG is not
    # accelerated and the yaw rate is constant (J has no x-z / y-z products), leaving -w^2 r
    assert out["seat_acceleration_x"] == pytest.approx(-(w**2) * xs, rel=1e-12)
    assert out["seat_acceleration_y"] == pytest.approx(-(w**2) * ys, rel=1e-12)
    assert out["seat_acceleration_z"] == pytest.approx(0.0, abs=1e-12)


def test_energy_is_zero_at_the_design_pose_and_positive_nearby():
    model = CabModel(CabParams.default())
    assert model.energy(np.zeros(12)) == pytest.approx(0.0, abs=1e-9)
    rng = np.random.default_rng(3)
    for _ in range(10):
        x = np.concatenate([rng.normal(0, 0.01, 6), rng.normal(0, 0.1, 6)])
        assert model.energy(x) > 0


def test_the_model_refuses_what_is_not_a_cab_by_name():
    with pytest.raises(TypeError, match=r"params = None: expected a CabParams"):
        CabModel(None)
