"""Transmissibility from frame motion to driver-seat acceleration (Bode plots).

A frame-motion *pattern* moves the four frame attachment points together with signs:
``heave`` (all four up), ``bending`` (front up, rear down: frame bending in the vertical
plane), ``torsion`` (left up, right down: frame torsion), ``lateral`` and ``longitudinal``
(all four sideways / fore-aft). The transmissibility is the seat acceleration [m/s^2] per
frame acceleration [m/s^2] of the pattern, ``T(jw) = (G_g(jw) w + jw G_v(jw) w) / (jw)^2``
with ``G_g``, ``G_v`` the model's responses to frame displacement and velocity and ``w`` the
pattern's weights.
"""

from __future__ import annotations

from dataclasses import dataclass

import control
import numpy as np

from cabctl.cab.params import CabParams
from cabctl.core.errors import ParameterError
from cabctl.core.plotting import MODEL_NAMES, new_figure
from cabctl.core.signals import (
    AXES,
    FORCE_INPUTS,
    FRAME_PATTERNS,
    MOUNT_NAMES,
    SEAT_OUTPUTS,
    frame_input_names,
)
from cabctl.core.validation import check_choice, check_number
from cabctl.linear.models import second_order, to_state_space

__all__ = ["ZERO_RESPONSE", "Transmissibility", "pattern_weights", "transmissibility"]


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
    patterns : sequence of str
        Names from :data:`cabctl.core.signals.FRAME_PATTERNS`.
    f_min_hz, f_max_hz : float
        Frequency range [Hz], log-spaced.
    n : int
        Number of frequencies.
    model : str
        ``"general"`` or ``"eq10"``.
    """
    f_min = check_number("f_min_hz", f_min_hz, "Hz", positive=True)
    f_max = check_number("f_max_hz", f_max_hz, "Hz", positive=True)
    if f_min >= f_max:
        raise ParameterError(f"f_min_hz = {f_min:g} [Hz] must be below f_max_hz = {f_max:g} [Hz]")
    freq = np.logspace(np.log10(f_min), np.log10(f_max), int(n))
    sys = to_state_space(second_order(p, model))
    jw = 2j * np.pi * freq
    out_idx = [sys.output_labels.index(o) for o in SEAT_OUTPUTS]
    n_force = len(FORCE_INPUTS)
    n_frame = len(frame_input_names()[0])
    G = sys.horner(jw)[out_idx]  # (3, n_inputs, n_freq)
    Gd = G[:, n_force : n_force + n_frame]
    Gv = G[:, n_force + n_frame :]
    response = {}
    for pattern in patterns:
        pattern = check_choice("pattern", pattern, FRAME_PATTERNS)
        wd, wv = pattern_weights(pattern)
        response[pattern] = (
            np.einsum("oif,i->of", Gd, wd) / jw**2 + np.einsum("oif,i->of", Gv, wv) / jw
        )
    return Transmissibility(frequency_hz=freq, response=response, model=sys.name)
