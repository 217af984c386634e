"""controllers.h2: the H2 law's controller against an independent two-Riccati H2 norm."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

from cabctl import CabParams
from controllers import H2Law, check_law, law_spec, parse_law
from controllers.h2 import generalized_plant, h2_design

CAB = CabParams.default()


def test_h2_norm_equals_the_two_riccati_formula():
    """h2syn's closed-loop H2 norm (control.norm, p=2) against the textbook optimum
    ||T||^2 = tr(B1' X B1) + tr(F Y F') from scipy's two CAREs (D12'D12 = I,
    D21 D21' = I, D12'C1 = 0, B1 D21' = 0 in the scaled plant): equal to 1e-6 relative."""
    plant, _, _ = generalized_plant(CAB)
    A = plant.A
    B1, B2 = plant.B[:, :12], plant.B[:, 12:]
    C1, C2 = plant.C[:11], plant.C[11:]
    D12, D21 = plant.D[:11, 12:], plant.D[11:, :12]
    X = scipy.linalg.solve_continuous_are(A, B2, C1.T @ C1, D12.T @ D12)
    Y = scipy.linalg.solve_continuous_are(A.T, C2.T, B1 @ B1.T, D21 @ D21.T)
    F = -B2.T @ X
    expected = np.sqrt(np.trace(B1.T @ X @ B1) + np.trace(F @ Y @ F.T))
    design = h2_design(CAB)
    assert design.closed_loop_h2 == pytest.approx(expected, rel=1e-6)
    # and the law's observer gain is h2syn's state feedback
    np.testing.assert_allclose(design.controller.C, F, rtol=1e-6, atol=1e-6 * np.abs(F).max())


def test_h2syn_controller_alone_is_unstable_its_observer_is_not():
    """Why the law runs the observer form (module docstring): measured on the default cab."""
    design = h2_design(CAB)
    assert np.max(design.controller.poles().real) > 10.0
    assert np.max(np.abs(np.linalg.eigvals(design.A))) < 1.0


def test_h2_law_passes_check_law():
    law = H2Law()
    report = check_law(law, CAB)
    assert set(report.checked_fields) == set(law.numeric_fields)
    assert parse_law(law_spec(law)) == law
    assert parse_law("h2:stroke_scale=0.03").stroke_scale == 0.03
