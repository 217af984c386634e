"""Rational functions of s without overflow, against the direct form where it is finite."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from cabctl.core.rational import rational_response

# a band-pass, a low-pass, a high-pass and a first-order lag of the kind the weightings and
# the chassis filter are made of (coefficients highest power first)
CASES = [
    ([2.0, 0.0], [1.0, 1.5, 100.0]),
    ([0.0, 0.0, 50.0], [1.0, 3.0, 50.0]),
    ([1.0, 0.0, 0.0], [1.0, 0.2, 4.0]),
    ([7.0], [0.5, 7.0]),
]


@pytest.mark.parametrize(("b", "a"), CASES)
def test_equals_the_direct_form_where_that_is_finite(b, a):
    """Between 1e-3 and 1e3 rad/s the direct ratio of polyvals is exact to round-off: the
    two forms agree to 1e-13 relative (about 100 ulp)."""
    s = 1j * np.geomspace(1e-3, 1e3, 61)
    np.testing.assert_allclose(
        rational_response(b, a, s), np.polyval(b, s) / np.polyval(a, s), rtol=1e-13
    )


@pytest.mark.parametrize(("b", "a"), CASES)
def test_the_whole_float_range_without_a_warning(b, a):
    """From 1e-300 to 1e308 rad/s: no warning (they are errors here), finite values, and the
    leading terms of the two asymptotes, ``b_0 / a_0`` at the bottom and
    ``b_n / a_n s^(n_b - n_a)`` at the top, to 1e-12."""
    s = 1j * np.geomspace(1e-300, 1e308, 400)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        h = rational_response(b, a, s)
    assert np.isfinite(h).all()
    bt, at = np.trim_zeros(np.asarray(b), "f"), np.asarray(a)
    np.testing.assert_allclose(h[0], bt[-1] / at[-1], rtol=1e-12, atol=1e-300)
    top = bt[0] / at[0] * (1.0 / s[-1]) ** (at.size - bt.size)
    assert h[-1] == pytest.approx(top, rel=1e-12, abs=1e-300)


def test_improper_and_empty_are_refused():
    with pytest.raises(ValueError, match="degree 2 over degree 1 is not proper"):
        rational_response([1.0, 0.0, 0.0], [1.0, 1.0], 1j)
    with pytest.raises(ValueError, match="denominator is zero"):
        rational_response([1.0], [0.0], 1j)
    assert rational_response([0.0], [1.0, 1.0], np.array([1j, 1e300j])).tolist() == [0j, 0j]
