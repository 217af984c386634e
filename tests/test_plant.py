"""The control-design plant (cabctl.linear.plant) against the general linear cab and the
nonlinear model."""

import casadi as ca
import numpy as np
import pytest

from cabctl import CabParams
from cabctl.core.errors import ParameterError
from cabctl.core.signals import MOUNT_NAMES
from cabctl.linear.models import general_state_space
from cabctl.linear.plant import FORCE_NAMES, PLANT_OUTPUTS, damper_plant, plant_matrices
from cabctl.model.nonlinear import CabModel

CABS = {"default": CabParams.default(), "paper": CabParams.symmetric()}


def rows(*names):
    return [PLANT_OUTPUTS.index(n) for n in names]


@pytest.mark.parametrize("name", CABS)
def test_plant_at_the_cab_damping_is_the_general_linear_cab(name):
    # same equations assembled two ways: round-off (1e-12 of the largest entry)
    p = CABS[name]
    m = plant_matrices(p, p.damping)
    g = general_state_space(p)
    assert np.allclose(m["A"], g.A, rtol=0, atol=1e-12 * abs(g.A).max())
    assert np.allclose(m["B"][:, 4:], g.B[:, 6:], rtol=0, atol=1e-12 * abs(g.B).max())


@pytest.mark.parametrize("name", CABS)
def test_a_force_of_minus_dk_times_stroke_rate_is_a_damper_of_dk_more(name):
    p = CABS[name]
    k0, k1 = np.asarray(p.damping_min), np.asarray(p.damping)
    low, high = plant_matrices(p, k0), plant_matrices(p, k1)
    stroke_rates = rows(*(f"stroke_rate_{m}" for m in MOUNT_NAMES))
    rate_x, rate_u = high["C"][stroke_rates], high["D"][stroke_rates]
    extra = -np.diag(k1 - k0)
    A = low["A"] + low["B"][:, :4] @ extra @ rate_x
    B = low["B"][:, 4:] + low["B"][:, :4] @ extra @ rate_u[:, 4:]
    assert np.allclose(A, high["A"], atol=1e-12 * abs(high["A"]).max())
    assert np.allclose(B, high["B"][:, 4:], atol=1e-12 * abs(high["B"]).max())


@pytest.mark.parametrize("name", CABS)
def test_force_input_is_the_nonlinear_models_damping_sensitivity(name):
    # the nonlinear model's d xdot / d k_i at a small velocity is the force column times
    # minus the stroke rate: the damper force is linear in the stroke rate, so the two agree
    # to round-off (1e-12 relative) at any rate small enough for the linear kinematics
    p = CABS[name]
    k = np.asarray(p.damping)
    m = plant_matrices(p, k)
    model = CabModel(p)
    x = np.zeros(12)
    x[6:] = np.array([0.01, -0.02, 0.03, 0.02, -0.01, 0.015]) * 1e-3
    K = ca.SX.sym("k", 4)
    jac = ca.Function("j", [K], [ca.jacobian(model.rhs(x, K, np.zeros(24), np.zeros(6)), K)])
    J = np.asarray(jac(k))
    i = PLANT_OUTPUTS.index("stroke_rate_front_left")
    rate = m["C"][i : i + 4] @ x
    assert np.allclose(J, m["B"][:, :4] * -rate, atol=1e-12 * abs(J).max())
    sensed = np.asarray(model.sensors(x, k, np.zeros(24), np.zeros(6))).ravel()
    j = PLANT_OUTPUTS.index("mount_velocity_front_left")
    assert np.allclose(sensed[4:8], rate, rtol=1e-12)
    assert np.allclose(sensed[8:12], m["C"][j : j + 4] @ x, rtol=1e-12)


def test_signal_names_and_bad_damping():
    plant = damper_plant(CabParams.default())
    assert plant.input_labels[:4] == list(FORCE_NAMES)
    assert plant.output_labels == list(PLANT_OUTPUTS)
    with pytest.raises(ParameterError, match=r"damping\[front_left\].*N s/m"):
        plant_matrices(CabParams.default(), -1.0)
