"""The truck's primary suspension between the road and the frame under the cab.

A module of its own, not part of :mod:`cabctl.excitation.road`: the filter is a property
of the truck (frame mass on the axle suspension), not of the road, and applies to any
periodic road input, generated or measured. :class:`~cabctl.excitation.RoadExcitation`
passes its ISO 8608 tracks through :func:`frame_response`.
"""

from __future__ import annotations

import numpy as np

from cabctl.core.rational import rational_response
from cabctl.core.validation import check_number

__all__ = ["chassis_transfer", "frame_response"]


def chassis_transfer(frequency_hz, chassis_hz: float, chassis_damping: float) -> np.ndarray:
    """Primary-suspension transmissibility ``H(j 2 pi f)`` from road to frame [-].

    ``H(s) = (2 zeta w s + w^2) / (s^2 + 2 zeta w s + w^2)``, ``w = 2 pi chassis_hz``: the
    base-excited single-degree-of-freedom oscillator (frame mass on the axle suspension).

    Parameters
    ----------
    frequency_hz : array_like
        Excitation frequency [Hz].
    chassis_hz : float
        Natural frequency of the frame on the primary suspension [Hz].
    chassis_damping : float
        Damping ratio ``zeta`` [-].

    Returns
    -------
    ndarray of complex, shape of ``frequency_hz``
        ``H`` at each frequency [-].
    """
    f_n = check_number("chassis_hz", chassis_hz, "Hz", positive=True)
    zeta = check_number("chassis_damping", chassis_damping, "-", positive=True)
    w = 2.0 * np.pi * f_n
    omega = 2.0 * np.pi * np.atleast_1d(np.asarray(frequency_hz, dtype=float))
    s = 1j * omega
    h = rational_response([2.0 * zeta * w, w**2], [1.0, 2.0 * zeta * w, w**2], s)
    return h.reshape(np.shape(frequency_hz))


def frame_response(
    height,
    dx_m: float,
    speed_m_s: float,
    chassis_hz: float | None = 1.8,
    chassis_damping: float = 0.25,
) -> tuple[np.ndarray, np.ndarray]:
    """Steady-state frame displacement and velocity for a periodic road driven at speed.

    The profile (period ``N dx``) passed at constant speed is a periodic input; its
    steady-state response through :func:`chassis_transfer` is computed exactly per
    Fourier harmonic, ``Z_k = H(j w_k) R_k`` with ``w_k = 2 pi v k / (N dx)``, and the
    velocity is ``j w_k Z_k``: the filter's state derivative, exact on the grid. With
    ``chassis_hz=None`` the road itself is returned with velocity ``v dh/dx`` (spectral
    gradient). The Nyquist harmonic of an even-length profile is dropped (the generator
    never puts power there).

    Parameters
    ----------
    height : array_like, shape (N,) or (N, m)
        Road height on a uniform grid, one column per track [m].
    dx_m : float
        Grid spacing [m].
    speed_m_s : float
        Vehicle speed [m/s].
    chassis_hz : float or None
        Primary-suspension natural frequency [Hz]; None: no filter.
    chassis_damping : float
        Primary-suspension damping ratio [-].

    Returns
    -------
    displacement, velocity : ndarray, same shape as ``height``
        Frame displacement [m] and velocity [m/s] at the grid points, the vehicle being at
        ``x = 0, dx, ...``.
    """
    h = np.asarray(height, dtype=float)
    dx = check_number("dx_m", dx_m, "m", positive=True)
    speed = check_number("speed_m_s", speed_m_s, "m/s", positive=True)
    n_points = h.shape[0]
    spectrum = np.fft.rfft(h, axis=0)
    freq_hz = speed * np.arange(spectrum.shape[0]) / (n_points * dx)
    shape = (-1,) + (1,) * (h.ndim - 1)
    if chassis_hz is not None:
        spectrum = spectrum * chassis_transfer(freq_hz, chassis_hz, chassis_damping).reshape(shape)
    if n_points % 2 == 0:
        spectrum[-1] = 0.0
    velocity = np.fft.irfft(2j * np.pi * freq_hz.reshape(shape) * spectrum, n=n_points, axis=0)
    return np.fft.irfft(spectrum, n=n_points, axis=0), velocity
