"""The CasADi nonlinear model: equilibrium, linearization, energy, second implementation."""

from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np
import pytest
from conftest import linked_cab, mixed_cab
from conftest import undamped as without_dampers

from cabctl import MOUNT_NAMES, CabParams, linear
from cabctl.model import CabModel
from cabctl.numpy_twin import NumpyTwin

MIXED = mixed_cab()
CABS = [CabParams.default(), CabParams.symmetric(), MIXED, linked_cab()]
IDS = ["default", "symmetric", "mixed", "linked"]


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
