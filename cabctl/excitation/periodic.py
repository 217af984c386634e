"""Oscillating frame motion: the steady :class:`Sine` and the chirp :class:`Chirp`.

Both move every mount as ``A_i r(t) sin(phase(t) + phi_i)`` along one axis, with a ramp
``r(t)`` and a per-mount amplitude ``A_i`` and phase offset ``phi_i``; they are sampled as
four basis signals (:func:`_oscillation_basis`) times per-mount weights, so sampling costs
two transcendentals per time whatever the number of mounts.
"""

from __future__ import annotations

import math
from abc import abstractmethod
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from cabctl.cab.params import CabParams
from cabctl.core.errors import ParameterError
from cabctl.core.signals import AXES, MOUNT_PATTERNS
from cabctl.core.validation import check_number, check_vector
from cabctl.excitation.base import Excitation, check_times, inputs_out
from cabctl.excitation.fields import check_fields, spec_field

__all__ = ["SWEEP_LAWS", "Chirp", "Sine"]

#: Chirp laws: linear or logarithmic frequency in time.
SWEEP_LAWS = ("linear", "log")

#: Rows per block of the basis-times-weights product in :meth:`_Oscillation.inputs`.
_PRODUCT_ROWS = 2048


def _ramp(t: np.ndarray, ramp_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Cosine ramp ``r = (1 - cos(pi t / T)) / 2`` on ``0 <= t <= T`` [-] and its
    derivative [1/s]."""
    if ramp_s == 0.0:
        return np.ones_like(t), np.zeros_like(t)
    tau = np.clip(t / ramp_s, 0.0, 1.0)
    return 0.5 * (1.0 - np.cos(np.pi * tau)), 0.5 * np.pi / ramp_s * np.sin(np.pi * tau)


def _oscillation_basis(t, phase, rate, ramp_s) -> np.ndarray:
    """The four signals every ``A_i r(t) sin(phase(t) + phi_i)`` is made of, shape (4, n).

    By the addition theorem the displacement is ``a_c r sin(phase) + a_s r cos(phase)`` and
    its exact derivative ``a_c (r' sin + r phase' cos) + a_s (r' cos - r phase' sin)`` with
    ``a_c = A_i cos(phi_i)``, ``a_s = A_i sin(phi_i)`` (:func:`_phasors`): rows
    ``[r sin, r cos, r' sin + r phase' cos, r' cos - r phase' sin]``, two transcendentals
    per time whatever the number of mounts.

    Parameters
    ----------
    t : ndarray, shape (n,)
        Times [s].
    phase : ndarray, shape (n,)
        Oscillation phase at ``t`` [rad].
    rate : float or ndarray, shape (n,)
        Its time derivative [rad/s].
    ramp_s : float
        Ramp-in time [s] (0: none).
    """
    basis = np.empty((4, t.size))
    sin_p, cos_p = np.sin(phase, out=basis[0]), np.cos(phase, out=basis[1])
    if ramp_s == 0.0:  # r = 1, r' = 0
        np.multiply(rate, cos_p, out=basis[2])
        np.multiply(-rate, sin_p, out=basis[3])
        return basis
    r, dr = _ramp(t, ramp_s)
    ramped_rate = r * rate
    basis[2] = dr * sin_p + ramped_rate * cos_p
    basis[3] = dr * cos_p - ramped_rate * sin_p
    basis[:2] *= r
    return basis


def _phasors(amplitudes, phases) -> np.ndarray:
    """``[A_i cos(phi_i); A_i sin(phi_i)]``, shape (2, 4): the weights of the basis [m]."""
    a, phi = np.asarray(amplitudes, dtype=float), np.asarray(phases, dtype=float)
    return np.vstack([a * np.cos(phi), a * np.sin(phi)])


class _Oscillation(Excitation):
    """Frame motion ``A_i r(t) sin(phase(t) + phi_i)`` along one axis (sine, sweep):
    sampled as four basis signals (:func:`_oscillation_basis`) times per-mount weights."""

    @abstractmethod
    def _oscillation(self, t: np.ndarray):
        """``(phase, phase', A_i, phi_i, label)`` at the checked times ``t``."""

    def _sampled(self, t):
        t = check_times(t)
        phase, rate, amplitudes, phases, label = self._oscillation(t)
        return (
            t,
            _oscillation_basis(t, phase, rate, self.ramp_s),
            _phasors(amplitudes, phases),
            label,
        )

    def sampling_key(self, params: CabParams | None) -> tuple:
        """``()``: the motion is the same under any cab."""
        return ()

    def _axis_motion(self, t: np.ndarray, params: CabParams | None = None):
        """Frame motion at the times ``t`` [s] (``params`` is not needed)."""
        t, basis, weights, label = self._sampled(t)
        return t, self.axis, basis[:2].T @ weights, basis[2:].T @ weights, label

    def inputs(
        self, t: np.ndarray, params: CabParams | None = None, out: np.ndarray | None = None
    ) -> np.ndarray:
        """The model's 24 frame inputs (:meth:`Excitation.inputs`) as the product of the
        basis (n, 4) and a (4, 24) weight matrix: no per-mount temporaries.

        The product runs in blocks of :data:`_PRODUCT_ROWS` rows: each stays in cache and
        on the calling thread (a bigger one wakes OpenBLAS's threads, which then compete
        with a sweep's threads for the cores: half the sweep's throughput).
        """
        t, basis, weights, _ = self._sampled(t)
        j = AXES.index(self.axis)
        to_inputs = np.zeros((4, 24))
        to_inputs[:2, j:12:3] = weights  # displacement of mount i, axis j: column 3 i + j
        to_inputs[2:, 12 + j :: 3] = weights  # velocity
        out = inputs_out(out, t.size)
        for a in range(0, t.size, _PRODUCT_ROWS):
            b = a + _PRODUCT_ROWS
            np.matmul(basis[:, a:b].T, to_inputs, out=out[a:b])
        return out


# --------------------------------------------------------------------------------- Sine
@dataclass(frozen=True)
class Sine(_Oscillation):
    """Sinusoidal frame motion ``A_i r(t) sin(2 pi f t + phase_rad + phi_i)``.

    Parameters
    ----------
    amplitude_m : float
        Amplitude ``A`` [m], >= 0.
    frequency_hz : float
        Frequency ``f`` [Hz], > 0.
    pattern : str
        Sign pattern over the mounts (:data:`cabctl.core.signals.MOUNT_PATTERNS`: ``heave``,
        ``torsion``, ``bending``, ``warp``) or ``"custom"`` with ``weights``.
    axis : str
        Direction of the motion: ``"x"``, ``"y"`` or ``"z"``.
    phase_rad : float
        Common phase [rad].
    ramp_s : float
        Ramp-in time ``T`` [s]: the amplitude rises as ``r(t) = (1 - cos(pi t / T)) / 2``
        from 0 at ``t <= 0`` to 1 at ``t >= T`` (its derivative is in the velocity); 0 (the
        default) means no ramp, a pure sine at all ``t``.
    weights : tuple of 4 float, optional
        Per-mount amplitude factors [-] for ``pattern="custom"``: mount amplitude
        ``A * weights[i]`` [m]. Easier: :meth:`per_mount`.
    phases : tuple of 4 float, optional
        Per-mount phase offsets ``phi_i`` [rad] (default 0), with any pattern.
    """

    amplitude_m: float = spec_field(
        "amplitude", "m", nonnegative=True, plausible=(0.2, "a frame's motion: mm to cm")
    )
    frequency_hz: float = spec_field(
        "frequency", "Hz", positive=True, plausible=(100.0, "cab dynamics: below 30 Hz")
    )
    pattern: str = spec_field("pattern", default="heave", choices=(*MOUNT_PATTERNS, "custom"))
    axis: str = spec_field("axis", default="z", choices=AXES)
    phase_rad: float = spec_field("phase", "rad", default=0.0)
    ramp_s: float = spec_field("ramp", "s", default=0.0, nonnegative=True)
    weights: tuple[float, float, float, float] | None = spec_field(
        "weights", "-", default=None, vector=True, optional=True
    )
    phases: tuple[float, float, float, float] | None = spec_field(
        "phases", "rad", default=None, vector=True, optional=True
    )

    kind: ClassVar[str] = "sine"

    def __post_init__(self) -> None:
        weights = self.weights  # as given, for the message
        check_fields(self)
        if self.pattern == "custom" and self.weights is None:
            raise ParameterError(
                "pattern = 'custom' needs weights (4 numbers [-]); see Sine.per_mount"
            )
        if self.pattern != "custom" and self.weights is not None:
            raise ParameterError(
                f"weights = {weights!r} [-] given with pattern = {self.pattern!r}: "
                "per-mount weights need pattern = 'custom'"
            )

    @classmethod
    def _from_spec(cls, kwargs: dict) -> Sine:
        """In a spec, ``weights`` without a ``pattern`` means ``pattern=custom``."""
        if "weights" in kwargs:
            kwargs = {"pattern": "custom", **kwargs}
        return cls(**kwargs)

    @classmethod
    def per_mount(
        cls, amplitudes, phases, frequency_hz: float, axis: str = "z", ramp_s: float = 0.0
    ) -> Sine:
        """A sine with its own amplitude and phase at each mount.

        Parameters
        ----------
        amplitudes : array_like, shape (4,)
            Amplitude of each mount (order :data:`cabctl.core.signals.MOUNT_NAMES`) [m], >= 0.
        phases : array_like, shape (4,)
            Phase of each mount [rad].
        frequency_hz : float
            Frequency [Hz].
        axis : str
            Direction of the motion.
        ramp_s : float
            Ramp-in time [s] (see :class:`Sine`).
        """
        amps = check_vector("amplitudes", amplitudes, "m", length=4)
        for i, a in enumerate(amps):
            check_number(f"amplitudes[{i}]", a, "m", nonnegative=True)
        peak = max(amps)
        weights = tuple(a / peak for a in amps) if peak > 0 else (0.0, 0.0, 0.0, 0.0)
        return cls(
            amplitude_m=peak,
            frequency_hz=frequency_hz,
            pattern="custom",
            axis=axis,
            ramp_s=ramp_s,
            weights=weights,
            phases=phases,
        )

    @property
    def amplitudes(self) -> np.ndarray:
        """Amplitude of each mount [m] (signed by the pattern)."""
        w = self.weights if self.pattern == "custom" else MOUNT_PATTERNS[self.pattern]
        return self.amplitude_m * np.asarray(w, dtype=float)

    @property
    def mount_phases(self) -> np.ndarray:
        """Phase of each mount, ``phase_rad + phases`` [rad]."""
        extra = np.zeros(4) if self.phases is None else np.asarray(self.phases)
        return self.phase_rad + extra

    @property
    def duration_hint(self) -> float | None:
        """None: a steady sine has no natural length."""
        return None

    def _oscillation(self, t: np.ndarray):
        omega = 2.0 * np.pi * self.frequency_hz
        label = f"sine {self.pattern}, {1e3 * self.amplitude_m:g} mm, {self.frequency_hz:g} Hz"
        return omega * t, omega, self.amplitudes, self.mount_phases, label

    def describe(self) -> dict:
        """JSON-ready description, with the resolved per-mount amplitudes [m] and phases
        [rad]."""
        out = super().describe()
        out["mount_amplitudes_m"] = self.amplitudes.tolist()
        out["mount_phases_rad"] = self.mount_phases.tolist()
        return out


# -------------------------------------------------------------------------------- Chirp
@dataclass(frozen=True)
class Chirp(_Oscillation):
    """Chirp: sine of constant amplitude whose frequency runs from ``f_start`` to ``f_end``.

    ``f_end > f_start`` is an up-sweep (a vehicle accelerating over a periodic road
    feature or through engine orders), ``f_end < f_start`` a down-sweep (braking). The
    phase is

    - linear law: ``Phi(t) = 2 pi (f0 t + (f1 - f0) t^2 / (2 T))``, frequency
      ``f0 + (f1 - f0) t / T``;
    - log law: ``Phi(t) = 2 pi f0 T / ln(f1 / f0) ((f1 / f0)^(t / T) - 1)``, frequency
      ``f0 (f1 / f0)^(t / T)`` (equal time per octave);

    for ``0 <= t <= T``. **After** ``duration_s`` the motion continues as a sine at
    ``f_end`` (phase continuous), and before ``t = 0`` as a sine at ``f_start``; so a
    simulation may run past the sweep to let the response settle.

    Parameters
    ----------
    amplitude_m : float
        Amplitude [m], >= 0.
    f_start_hz, f_end_hz : float
        Start and end frequency ``f0``, ``f1`` [Hz], > 0 (equal: a plain sine).
    duration_s : float
        Chirp time ``T`` [s], > 0.
    law : str
        ``"linear"`` or ``"log"``.
    pattern : str
        Sign pattern over the mounts (:data:`cabctl.core.signals.MOUNT_PATTERNS`).
    axis : str
        Direction of the motion.
    ramp_s : float
        Ramp-in time of the amplitude [s] (as :class:`Sine`), default 0.
    """

    amplitude_m: float = spec_field(
        "amplitude", "m", nonnegative=True, plausible=(0.2, "a frame's motion: mm to cm")
    )
    f_start_hz: float = spec_field("f_start", "Hz", positive=True)
    f_end_hz: float = spec_field("f_end", "Hz", positive=True)
    duration_s: float = spec_field("duration", "s", positive=True)
    law: str = spec_field("law", default="linear", choices=SWEEP_LAWS)
    pattern: str = spec_field("pattern", default="heave", choices=MOUNT_PATTERNS)
    axis: str = spec_field("axis", default="z", choices=AXES)
    ramp_s: float = spec_field("ramp", "s", default=0.0, nonnegative=True)

    kind: ClassVar[str] = "chirp"

    def __post_init__(self) -> None:
        check_fields(self)

    @property
    def duration_hint(self) -> float:
        """The sweep time ``duration_s`` [s]."""
        return self.duration_s

    def _log_rate(self) -> float:
        return math.log(self.f_end_hz / self.f_start_hz)

    def instantaneous_frequency(self, t) -> np.ndarray:
        """Instantaneous frequency ``dPhi/dt / (2 pi)`` [Hz] at the times ``t`` [s]."""
        t = check_times(t)
        f0, f1, T = self.f_start_hz, self.f_end_hz, self.duration_s
        tau = np.clip(t, 0.0, T) / T
        if self.law == "linear":
            return f0 + (f1 - f0) * tau
        return f0 * np.exp(self._log_rate() * tau)

    def phase(self, t) -> np.ndarray:
        """Chirp phase ``Phi(t)`` [rad] at the times ``t`` [s] (continued at ``f_start`` /
        ``f_end`` outside the sweep)."""
        t = check_times(t)
        f0, f1, T = self.f_start_hz, self.f_end_hz, self.duration_s
        tc = np.clip(t, 0.0, T)
        if self.law == "linear":
            chirp = f0 * tc + (f1 - f0) * tc**2 / (2.0 * T)
        else:
            c = self._log_rate()
            chirp = f0 * T * (np.expm1(c * tc / T) / c if c != 0.0 else tc / T)
        outside = f0 * np.minimum(t, 0.0) + f1 * np.maximum(t - T, 0.0)
        return 2.0 * np.pi * (chirp + outside)

    def _oscillation(self, t: np.ndarray):
        amplitudes = self.amplitude_m * np.asarray(MOUNT_PATTERNS[self.pattern], dtype=float)
        label = (
            f"{self.law} sweep {self.pattern}, {1e3 * self.amplitude_m:g} mm, "
            f"{self.f_start_hz:g} → {self.f_end_hz:g} Hz in {self.duration_s:g} s"
        )
        rate = 2.0 * np.pi * self.instantaneous_frequency(t)
        return self.phase(t), rate, amplitudes, np.zeros(4), label
