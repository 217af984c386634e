"""Rational functions of the Laplace variable evaluated without floating-point overflow.

``b(s) / a(s)`` evaluated as written forms ``s^n``, which overflows for ``|s|`` above about
``1e308^(1/n)`` (1e154 rad/s for a second-order section) although the ratio of a proper
function stays finite. Above ``|s| = 1`` both polynomials are divided by their own leading
power, ``b(s) / a(s) = s^(n_b - n_a) b~(1/s) / a~(1/s)`` with ``b~``, ``a~`` the
coefficients reversed, so only powers of ``1/s`` (at most 1 in magnitude) are formed; at and
below ``|s| = 1`` the direct form forms no power above 1 either.
"""

from __future__ import annotations

import numpy as np

__all__ = ["rational_response"]


def rational_response(b, a, s) -> np.ndarray:
    """``b(s) / a(s)`` of polynomial coefficients ``b``, ``a`` (highest power first).

    Parameters
    ----------
    b, a : array_like
        Numerator and denominator coefficients, highest power of ``s`` first (the order of
        ``numpy.polyval``); leading zeros are ignored. The function must be proper
        (``deg b <= deg a``).
    s : array_like of complex
        Values of the Laplace variable [rad/s].

    Returns
    -------
    ndarray of complex, shape of ``s``
        The ratio; finite wherever ``a(s) != 0`` and ``s`` is finite, without an overflow
        or a division by an underflowed power.

    Raises
    ------
    ValueError
        For an improper function or an empty or zero denominator.
    """
    b = np.trim_zeros(np.atleast_1d(np.asarray(b, dtype=float)), "f")
    a = np.trim_zeros(np.atleast_1d(np.asarray(a, dtype=float)), "f")
    if a.size == 0:
        raise ValueError("rational_response: the denominator is zero")
    if b.size > a.size:
        raise ValueError(
            f"rational_response: degree {b.size - 1} over degree {a.size - 1} is not proper"
        )
    s = np.asarray(s, dtype=complex)
    out = np.zeros(s.shape, dtype=complex)
    if b.size == 0:
        return out
    high = np.abs(s) > 1.0
    low = ~high
    out[low] = np.polyval(b, s[low]) / np.polyval(a, s[low])
    r = 1.0 / s[high]
    out[high] = np.polyval(b[::-1], r) / np.polyval(a[::-1], r) * r ** (a.size - b.size)
    return out
