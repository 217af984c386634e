"""Transmissibility from frame motion to driver-seat acceleration (Bode plots).

A frame-motion *pattern* moves the four frame attachment points together with signs:
``heave`` (all four up), ``bending`` (front up, rear down: frame bending in the vertical
plane), ``torsion`` (left up, right down: frame torsion), ``lateral`` and ``longitudinal``
(all four sideways / fore-aft). The transmissibility is the seat acceleration [m/s^2] per
frame acceleration [m/s^2] of the pattern, ``T(jw) = (G_g(jw) w + jw G_v(jw) w) / (jw)^2``
with ``G_g``, ``G_v`` the model's responses to frame displacement and velocity and ``w`` the
pattern's weights.

It is evaluated from the second-order form ``M q'' + D q' + K q = B_g g + B_v g'`` without
forming ``(jw)^2`` on its own, which overflows above about 1e153 Hz and underflows below about
1e-162 Hz: ``T = S (M s^2 + D s + K)^-1 (B_g w_d + s B_v w_v)`` for ``|s| <= 1`` and the
same divided through by ``s^2``, ``T = S (M + D/s + K/s^2)^-1 (B_g w_d/s^2 + B_v w_v/s)``,
above (``s = jw``, ``S`` the seat map), so every frequency whose angular frequency is a
finite float gives a finite value without a floating-point warning.
"""

from __future__ import annotations

from dataclasses import dataclass

import control
import numpy as np

from cabctl.cab.params import CabParams, check_params
from cabctl.core.errors import ParameterError
from cabctl.core.plotting import MODEL_NAMES, new_figure
from cabctl.core.signals import (
    AXES,
    FRAME_PATTERNS,
    MOUNT_NAMES,
    SEAT_OUTPUTS,
    frame_input_names,
)
from cabctl.core.validation import (
    MAX_POINTS,
    check_choice,
    check_number,
    check_patterns,
    check_points,
)
from cabctl.linear.models import SecondOrderModel, check_model, second_order

__all__ = [
    "MAX_FREQUENCY_HZ",
    "MAX_POINTS",
    "ZERO_RESPONSE",
    "Transmissibility",
    "pattern_weights",
    "transmissibility",
]


def pattern_weights(pattern: str, axes=AXES) -> tuple[np.ndarray, np.ndarray]:
    """Weights of a frame-motion pattern on the frame inputs of the linear model.

    Parameters
    ----------
    pattern : str
        One of :data:`cabctl.core.signals.FRAME_PATTERNS` (case-insensitive).
    axes : sequence of str, optional
        Frame axes of the model's inputs (default all of :data:`cabctl.core.signals.AXES`).

    Returns
    -------
    wd, wv : ndarray
        Weight [-] of each frame displacement and velocity input of
        :func:`cabctl.linear.models.to_state_space`, in the order of
        :func:`cabctl.core.signals.frame_input_names`.

    Raises
    ------
    ParameterError
        For an unknown pattern.
    """
    axis, weights = FRAME_PATTERNS[check_choice("pattern", pattern, FRAME_PATTERNS)]
    disp, vel = frame_input_names(axes)
    by_name = {f"frame_{axis}_{m}": w for m, w in zip(MOUNT_NAMES, weights, strict=True)}
    wd = np.array([by_name.get(n, 0.0) for n in disp])
    wv = np.array([by_name.get(n.replace("frame_v", "frame_"), 0.0) for n in vel])
    return wd, wv


#: Largest transmissibility [-] that counts as no response: the round-off of a pattern
#: that, by symmetry, does not move a seat axis (exactly zero in exact arithmetic).
ZERO_RESPONSE = 1e-9

#: Highest frequency [Hz] a transmissibility is evaluated at: the largest whose angular
#: frequency ``2 pi f`` [rad/s] is a finite float.
MAX_FREQUENCY_HZ = float(np.finfo(float).max / (2 * np.pi))


@dataclass(frozen=True)
class Transmissibility:
    """Seat-acceleration transmissibility of frame-motion patterns.

    Attributes
    ----------
    frequency_hz : ndarray
        Frequencies [Hz].
    response : dict
        Per pattern, complex array of shape (3, n): seat acceleration x, y, z per frame
        acceleration [-].
    model : str
        The linear model used.
    """

    frequency_hz: np.ndarray
    response: dict[str, np.ndarray]
    model: str

    @property
    def omega(self) -> np.ndarray:
        """Angular frequencies [rad/s]."""
        return 2 * np.pi * self.frequency_hz

    def to_frd(self, pattern: str) -> control.FrequencyResponseData:
        """The pattern's response as a python-control ``FrequencyResponseData``."""
        return control.frd(
            self.response[pattern][:, None, :],
            self.omega,
            inputs=[f"frame_acceleration_{pattern}"],
            outputs=list(SEAT_OUTPUTS),
        )

    def peaks(self) -> dict[str, dict[str, dict[str, float]]]:
        """Per pattern and seat axis, the peak magnitude [-] and its frequency [Hz]; an axis
        the pattern does not move (peak below :data:`ZERO_RESPONSE`, round-off of a
        symmetry) has no peak and is left out."""
        out = {}
        for pattern, resp in self.response.items():
            out[pattern] = {}
            for axis, row in zip(AXES, np.abs(resp), strict=True):
                if row.max() < ZERO_RESPONSE:
                    continue
                i = int(np.argmax(row))
                out[pattern][axis] = {
                    "peak": float(row[i]),
                    "frequency_hz": float(self.frequency_hz[i]),
                }
        return out

    def to_dict(self) -> dict:
        """JSON-ready summary (the peaks)."""
        return {"model": self.model, "peaks": self.peaks()}

    def plot(self):
        """Bode plot: magnitude and phase per seat axis, one line per pattern.

        A pattern that does not move an axis (peak magnitude below :data:`ZERO_RESPONSE`) is
        left out of that
        axis's panels.

        Returns
        -------
        matplotlib.figure.Figure
            Two rows of three panels: ``|T|`` [-] (log-log) over the phase [deg], seat axes
            x, y, z left to right; frequency [Hz] on a log axis.
        """
        fig = new_figure(13.0, 7.0)
        axes = fig.subplots(2, 3, sharex=True)
        for ax in axes.flat:  # the computed range, no margin: past ~1e300 Hz it overflows
            ax.set_xmargin(0.0)
        for pattern, resp in self.response.items():
            for j in range(len(AXES)):
                mag = np.abs(resp[j])
                if mag.max() < ZERO_RESPONSE:
                    continue  # a pattern that does not move this axis
                axes[0, j].loglog(self.frequency_hz, mag, label=pattern)
                axes[1, j].semilogx(
                    self.frequency_hz, np.degrees(np.unwrap(np.angle(resp[j]))), label=pattern
                )
        for j, axis in enumerate(AXES):
            axes[0, j].set_title(f"driver seat, {axis} axis")
            axes[0, j].set_ylabel("|a_seat / a_frame| [-]")
            axes[1, j].set_ylabel("phase [deg]")
            axes[1, j].set_xlabel("frequency [Hz]")
            for ax in axes[:, j]:
                ax.grid(True, which="both", alpha=0.3)
            axes[0, j].legend(fontsize=8)
        model = MODEL_NAMES.get(self.model, self.model)
        fig.suptitle(f"Transmissibility frame → driver-seat acceleration ({model} model)")
        return fig


def transmissibility(
    p: CabParams,
    patterns=tuple(FRAME_PATTERNS),
    f_min_hz: float = 0.1,
    f_max_hz: float = 30.0,
    n: int = 600,
    model: str = "general",
) -> Transmissibility:
    """Seat-acceleration transmissibility of frame-motion patterns.

    Parameters
    ----------
    p : CabParams
        The cab.
    patterns : str or sequence of str
        Names from :data:`cabctl.core.signals.FRAME_PATTERNS` (at least one).
    f_min_hz, f_max_hz : float
        Frequency range [Hz], log-spaced, positive and at most :data:`MAX_FREQUENCY_HZ`.
    n : int
        Number of frequencies [-], 1 .. :data:`MAX_POINTS`.
    model : str
        ``"general"`` or ``"eq10"``.

    Raises
    ------
    ParameterError
        For an unknown pattern, no pattern, a number of frequencies out of range, an unknown
        model, or a frequency range that is not positive, finite, increasing and at most
        :data:`MAX_FREQUENCY_HZ`.
    TypeError
        ``p`` is not a :class:`~cabctl.cab.params.CabParams`.
    """
    p = check_params(p)
    model = check_model(model)
    n = check_points(n)
    patterns = check_patterns(patterns, FRAME_PATTERNS)
    f_min = check_number("f_min_hz", f_min_hz, "Hz", positive=True, maximum=MAX_FREQUENCY_HZ)
    f_max = check_number("f_max_hz", f_max_hz, "Hz", positive=True, maximum=MAX_FREQUENCY_HZ)
    if f_min >= f_max:
        raise ParameterError(f"f_min_hz = {f_min:g} [Hz] must be below f_max_hz = {f_max:g} [Hz]")
    freq = np.logspace(np.log10(f_min), np.log10(f_max), n)
    # logspace's last point can round a hair past f_max, which overflows 2 pi f at the top
    freq = np.clip(freq, f_min, f_max)
    sm = second_order(p, model)
    s = 2j * np.pi * freq
    response = {}
    for pattern in patterns:
        wd, wv = pattern_weights(pattern)
        response[pattern] = _seat_per_frame_acceleration(sm, s, wd, wv)
    return Transmissibility(frequency_hz=freq, response=response, model=sm.label)


def _seat_per_frame_acceleration(
    sm: SecondOrderModel, s: np.ndarray, wd: np.ndarray, wv: np.ndarray
) -> np.ndarray:
    """Seat acceleration per frame acceleration [-] of the pattern ``(wd, wv)`` at ``s``.

    With the frame displacement ``g = w_d a / s^2`` and velocity ``g' = w_v a / s``, the seat
    acceleration ``S s^2 q`` is ``S (M s^2 + D s + K)^-1 (B_g w_d + s B_v w_v) a``; above
    ``|s| = 1`` numerator and denominator are divided by ``s^2``, so no power of ``s`` is
    formed that could overflow, nor one that could underflow to zero and be divided by.

    Returns
    -------
    ndarray
        Complex, shape (3, len(s)): seat x, y, z.
    """
    stiff = sm.frame_stiffness @ wd  # generalized force per frame displacement
    damp = sm.frame_damping @ wv  # generalized force per frame velocity
    M, D, K = sm.mass, sm.damping, sm.stiffness
    lhs = np.empty((s.size, *M.shape), dtype=complex)
    rhs = np.empty((s.size, M.shape[0]), dtype=complex)
    high = np.abs(s) > 1.0
    low = ~high
    r = 1.0 / s[high]  # |r| < 1
    lhs[high] = M + D * r[:, None, None] + K * (r * r)[:, None, None]
    rhs[high] = stiff * (r * r)[:, None] + damp * r[:, None]
    sl = s[low]  # |sl| <= 1
    lhs[low] = M * (sl * sl)[:, None, None] + D * sl[:, None, None] + K
    rhs[low] = stiff + damp * sl[:, None]
    q_acc = np.linalg.solve(lhs, rhs[..., None])[..., 0]  # s^2 q per frame acceleration
    return sm.seat_map @ q_acc.T
