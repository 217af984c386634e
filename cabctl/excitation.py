"""Frame (base) motion at the four cab mounts: sines, sweeps, bumps, ISO 8608 random road.

An *excitation* describes how the four frame attachment points ``G_i`` of the cab mounts
move. It is a small immutable object that samples to arrays: ``exc.sample(t, params)``
returns a :class:`FrameMotion` with the displacement [m] and velocity [m/s] of every mount
point, shape ``(n, 4, 3)``: mounts in the order of :data:`cabctl.params.MOUNT_NAMES`,
axes x, y, z (ISO 8855: X forward, Y left, Z up). The velocity is always the exact time
derivative of the displacement (closed form, or the derivative of the interpolant), so a
simulation driven by both sees a consistent base motion. ``displacement.reshape(n, 12)``
is in the order of :func:`cabctl.linear.frame_input_names`.

The simulation engine calls ``exc.inputs(t, params)`` instead: the same motion as the
model's 24 frame inputs, shape ``(n, 24)``, optionally into a given array. It samples a run
in pieces, after ``exc.for_horizon(t_end, params)`` has fixed whatever depends on the span
sampled (a road's default length), so every piece belongs to one excitation.

Kinds
-----
:class:`Sine`
    Steady sine, per-mount sign pattern (:data:`PATTERNS`) or per-mount amplitude and
    phase (:meth:`Sine.per_mount`), with an optional smooth ramp-in.
:class:`Sweep`
    Linear or logarithmic chirp, up (vehicle accelerating) or down (braking).
:class:`Bump`
    A (1 - cos) bump or pothole passed at constant speed; the rear mounts meet it
    ``wheelbase / speed`` after the front mounts.
:class:`RoadExcitation`
    ISO 8608 random road (classes A-H), two wheel tracks, rear mounts delayed, filtered
    by the truck's primary suspension (see its docstring for the modelling choices).

:func:`parse_excitation` turns a command-line string (``"sine:amplitude=0.005,
frequency=1.0,pattern=torsion"``) into one of these; ``exc.to_spec()`` is its inverse.

Patterns
--------
A pattern gives each mount a sign (front_left, front_right, rear_left, rear_right):
``heave`` (+ + + +), ``torsion`` (+ - + -: left up, right down, the frame rolling under the
cab), ``bending`` (+ + - -: front up, rear down, frame bending in the vertical plane) and
``warp`` (+ - - +: FL and RR up, FR and RL down, the frame twisting between the front and
the rear mount pair). ``heave``, ``torsion`` and ``bending`` are the vertical patterns of
:data:`cabctl.response.FRAME_PATTERNS`; the direction of motion is the ``axis`` argument.
"""

from __future__ import annotations

import dataclasses
import difflib
import functools
import math
import numbers
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from cabctl.errors import ParameterError, check_number, check_vector, reject_unknown_keys
from cabctl.params import MOUNT_NAMES, CabParams
from cabctl.plotting import new_figure

if TYPE_CHECKING:  # matplotlib and scipy.interpolate load when first needed (import time)
    from matplotlib.figure import Figure
    from scipy.interpolate import CubicHermiteSpline

#: Axes of the frame motion, in the order of the last array dimension.
AXES = ("x", "y", "z")

#: Sign of each mount (front_left, front_right, rear_left, rear_right) per pattern.
PATTERNS = {
    "heave": (1.0, 1.0, 1.0, 1.0),
    "torsion": (1.0, -1.0, 1.0, -1.0),
    "bending": (1.0, 1.0, -1.0, -1.0),
    "warp": (1.0, -1.0, -1.0, 1.0),
}

#: ISO 8608 class mean displacement PSD ``Gd(n0)`` at ``n0 = 0.1`` cycles/m [m^3]; each
#: class is 4x (6 dB in amplitude) above the previous one.
ROAD_CLASSES = {c: 16e-6 * 4.0**i for i, c in enumerate("ABCDEFGH")}

#: ISO 8608 reference spatial frequency ``n0`` [cycles/m].
REFERENCE_SPATIAL_FREQUENCY = 0.1

#: Long-wave end of the generated band [cycles/m] (ISO 8608 band 0.011 .. 2.83 cycles/m):
#: longer waves are grade changes, not roughness.
MIN_SPATIAL_FREQUENCY = 0.011

#: Unit [m] to which the default road length is rounded up (see RoadExcitation).
DEFAULT_ROAD_UNIT_M = 1000.0

_MOUNT_SIDE = {"both": (1.0, 1.0, 1.0, 1.0), "left": (1.0, 0.0, 1.0, 0.0), "right": (0, 1, 0, 1)}
_BUMP_SHAPES = ("cosine", "half_sine")
_SWEEP_LAWS = ("linear", "log")
_MAX_PROFILE_POINTS = 2**26


# ------------------------------------------------------------------------------ helpers
def _check_choice(field: str, value, choices) -> str:
    """Return the canonical spelling of ``value`` among ``choices`` (case-insensitive)."""
    choices = tuple(choices)
    if isinstance(value, str):
        for choice in choices:
            if value.strip().lower() == choice.lower():
                return choice
    close = (
        difflib.get_close_matches(value.strip().lower(), [c.lower() for c in choices], 1, 0.5)
        if isinstance(value, str)
        else []
    )
    hint = f"; did you mean {close[0]!r}?" if close else ""
    raise ParameterError(f"{field} = {value!r}: must be one of {', '.join(choices)}{hint}")


def _set_number(obj, name: str, unit: str, **checks) -> None:
    """Validate the number field ``name`` of a frozen dataclass in place (check_number)."""
    object.__setattr__(obj, name, check_number(name, getattr(obj, name), unit, **checks))


def _set_choice(obj, name: str, choices) -> None:
    """Replace the choice field ``name`` of a frozen dataclass by its canonical spelling."""
    object.__setattr__(obj, name, _check_choice(name, getattr(obj, name), choices))


def _check_seed(field: str, value) -> int | None:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < 0:
        raise ParameterError(f"{field} = {value!r}: expected a non-negative integer [-]")
    return int(value)


def _check_road_class(value) -> str:
    return _check_choice("road_class", value, tuple(ROAD_CLASSES))


def _check_times(t) -> np.ndarray:
    try:
        times = np.asarray(t, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(f"t = {t!r}: expected an array of times [s]") from None
    if times.ndim == 0:
        times = times.reshape(1)
    if times.ndim != 1 or times.size == 0:
        raise ParameterError(f"t: expected a non-empty 1-D array of times [s], got {times.shape}")
    if not np.all(np.isfinite(times)):
        raise ParameterError("t: times [s] must be finite")
    return times


def _require_params(params, who: str) -> CabParams:
    if params is None:
        raise ParameterError(
            f"{who}.sample(t, params): params is required [CabParams]: the rear mounts meet "
            "the road wheelbase / speed after the front mounts, and the wheelbase (mean front "
            "minus mean rear mount x) comes from the cab's mount positions"
        )
    if not isinstance(params, CabParams):
        raise ParameterError(f"params = {params!r}: expected a CabParams")
    return params


def wheelbase(params: CabParams) -> float:
    """Longitudinal spacing of the cab mounts: mean front minus mean rear mount x [m].

    This is the delay distance between the front and rear mount pairs on the frame (1.8 m
    for :meth:`CabParams.default`), not the truck's axle wheelbase.
    """
    x = params.positions[:, 0]
    return float(x[:2].mean() - x[2:].mean())


def _motion(t, axis: str, displacement, velocity, label: str) -> FrameMotion:
    """FrameMotion with ``(n, 4)`` displacement and velocity along one axis."""
    j = AXES.index(axis)
    disp = np.zeros((t.size, 4, 3))
    vel = np.zeros((t.size, 4, 3))
    disp[:, :, j] = displacement
    vel[:, :, j] = velocity
    return FrameMotion._owned(np.asarray(t, dtype=float), disp, vel, label)


def _ramp(t: np.ndarray, ramp_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Cosine ramp ``r = (1 - cos(pi t / T)) / 2`` on ``0 <= t <= T`` and its derivative."""
    if ramp_s == 0.0:
        return np.ones_like(t), np.zeros_like(t)
    tau = np.clip(t / ramp_s, 0.0, 1.0)
    return 0.5 * (1.0 - np.cos(np.pi * tau)), 0.5 * np.pi / ramp_s * np.sin(np.pi * tau)


def _oscillation_basis(t, theta, dtheta, ramp_s) -> np.ndarray:
    """The four signals every ``A_i r(t) sin(theta(t) + phi_i)`` is made of, shape (4, n).

    By the addition theorem the displacement is ``a_c r sin(theta) + a_s r cos(theta)`` and
    its exact derivative ``a_c (r' sin + r theta' cos) + a_s (r' cos - r theta' sin)`` with
    ``a_c = A_i cos(phi_i)``, ``a_s = A_i sin(phi_i)`` (:func:`_phasors`): rows
    ``[r sin, r cos, r' sin + r theta' cos, r' cos - r theta' sin]``, two transcendentals
    per time whatever the number of mounts.
    """
    basis = np.empty((4, t.size))
    sin_t, cos_t = np.sin(theta, out=basis[0]), np.cos(theta, out=basis[1])
    if ramp_s == 0.0:  # r = 1, r' = 0
        np.multiply(dtheta, cos_t, out=basis[2])
        np.multiply(-dtheta, sin_t, out=basis[3])
        return basis
    r, dr = _ramp(t, ramp_s)
    rate = r * dtheta
    basis[2] = dr * sin_t + rate * cos_t
    basis[3] = dr * cos_t - rate * sin_t
    basis[:2] *= r
    return basis


def _inputs_out(out, n: int) -> np.ndarray:
    """The (n, 24) array that :meth:`Excitation.inputs` fills: ``out`` checked, or new."""
    if out is None:
        return np.empty((n, 24))
    if not (
        isinstance(out, np.ndarray)
        and out.shape == (n, 24)
        and out.dtype == np.float64
        and out.flags.c_contiguous
        and out.flags.writeable
    ):
        raise ParameterError(
            f"out: expected a writeable C-contiguous float64 array of shape {(n, 24)} [m, m/s]"
        )
    return out


def _phasors(amplitudes, phases) -> np.ndarray:
    """``[A_i cos(phi_i); A_i sin(phi_i)]``, shape (2, 4): the weights of the basis."""
    a, phi = np.asarray(amplitudes, dtype=float), np.asarray(phases, dtype=float)
    return np.vstack([a * np.cos(phi), a * np.sin(phi)])


def _jsonable(value):
    if isinstance(value, tuple):
        return [_jsonable(v) for v in value]
    return value


# --------------------------------------------------------------------------- FrameMotion
@dataclass(frozen=True, eq=False)
class FrameMotion:
    """Sampled motion of the four frame attachment points.

    Attributes
    ----------
    t : ndarray, shape (n,)
        Times [s].
    displacement : ndarray, shape (n, 4, 3)
        Displacement of each frame point from its design position [m]: mounts in the order
        of :data:`MOUNT_NAMES`, axes x, y, z.
    velocity : ndarray, shape (n, 4, 3)
        Its time derivative [m/s].
    label : str
        Description for plot titles.
    """

    t: np.ndarray
    displacement: np.ndarray
    velocity: np.ndarray
    label: str = ""

    def __post_init__(self) -> None:
        t = np.array(self.t, dtype=float)
        if t.ndim != 1:
            raise ParameterError(f"FrameMotion.t: expected shape (n,) [s], got {t.shape}")
        for name, unit in (("displacement", "m"), ("velocity", "m/s")):
            value = np.array(getattr(self, name), dtype=float)
            if value.shape != (t.size, 4, 3):
                raise ParameterError(
                    f"FrameMotion.{name}: expected shape {(t.size, 4, 3)} [{unit}], "
                    f"got {value.shape}"
                )
            value.setflags(write=False)
            object.__setattr__(self, name, value)
        t.setflags(write=False)
        object.__setattr__(self, "t", t)

    @classmethod
    def _owned(cls, t, displacement, velocity, label: str = "") -> FrameMotion:
        """Wrap freshly built, correctly shaped float arrays without copying them."""
        motion = object.__new__(cls)
        for name, value in (("t", t), ("displacement", displacement), ("velocity", velocity)):
            value.setflags(write=False)
            object.__setattr__(motion, name, value)
        object.__setattr__(motion, "label", label)
        return motion

    def plot(self, axis: str = "z") -> Figure:
        """Displacement of each mount's frame point [mm] against time [s].

        Parameters
        ----------
        axis : str
            ``"z"`` (vertical, default), ``"x"`` or ``"y"``.
        """
        j = AXES.index(_check_choice("axis", axis, AXES))
        fig = new_figure(9.0, 4.5)
        ax = fig.subplots()
        styles = ("-", "-", "--", "--")
        for i, (name, ls) in enumerate(zip(MOUNT_NAMES, styles, strict=True)):
            ax.plot(self.t, 1e3 * self.displacement[:, i, j], ls=ls, label=name.replace("_", " "))
        ax.set_xlabel("time [s]")
        direction = {"x": "longitudinal", "y": "lateral", "z": "vertical"}[AXES[j]]
        ax.set_ylabel(f"{direction} frame displacement [mm]")
        ax.set_title(self.label or "Frame motion at the cab mounts")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8, ncols=2)
        return fig


# ---------------------------------------------------------------------------- protocol
class Excitation(ABC):
    """Frame motion at the four mounts, sampled on demand.

    Subclasses are frozen dataclasses; ``kind`` names them in :func:`parse_excitation`.
    """

    kind: ClassVar[str] = ""

    def sample(self, t: np.ndarray, params: CabParams | None = None) -> FrameMotion:
        """Frame displacement and velocity at the times ``t``.

        Parameters
        ----------
        t : array_like, shape (n,)
            Times [s], any spacing.
        params : CabParams, optional
            The cab; its mount positions give the wheelbase delay where one is needed
            (:class:`Bump`, :class:`RoadExcitation`).
        """
        t, axis, displacement, velocity, label = self._axis_motion(t, params)
        return _motion(t, axis, displacement, velocity, label)

    def inputs(
        self, t: np.ndarray, params: CabParams | None = None, out: np.ndarray | None = None
    ) -> np.ndarray:
        """The same motion as the model's 24 frame inputs, shape (n, 24): displacement then
        velocity, mount by mount, axes x, y, z (what the simulation engine consumes).

        ``out``, an (n, 24) float array, is filled and returned instead of a new array (the
        engine reuses one buffer for its blocks of samples).
        """
        t, axis, displacement, velocity, _ = self._axis_motion(t, params)
        j = AXES.index(axis)
        out = _inputs_out(out, t.size)
        out[:] = 0.0
        out[:, j:12:3] = displacement
        out[:, 12 + j :: 3] = velocity
        return out

    @abstractmethod
    def _axis_motion(self, t: np.ndarray, params: CabParams | None = None):
        """``(t, axis, displacement (n, 4), velocity (n, 4), label)``: every excitation
        here moves the four frame points along one axis."""

    def for_horizon(self, t_end: float, params: CabParams | None = None) -> Excitation:
        """An excitation equal to this one for all times up to ``t_end`` [s] whose samples
        depend on each time alone, so a horizon may be sampled in pieces (as the simulation
        engine does). Itself, except for a road whose length follows the sampled span
        (:meth:`RoadExcitation.for_horizon`)."""
        return self

    @property
    @abstractmethod
    def duration_hint(self) -> float | None:
        """A natural simulation length [s], or None when there is none."""

    def describe(self) -> dict:
        """JSON-ready description: ``kind``, every field, and the ``spec`` string."""
        out = {"kind": self.kind}
        for f in dataclasses.fields(self):
            out[f.name] = _jsonable(getattr(self, f.name))
        out["duration_hint_s"] = self.duration_hint
        out["spec"] = self.to_spec()
        return out

    def to_spec(self) -> str:
        """The :func:`parse_excitation` string of this excitation (exact round trip)."""
        _, keys = _SPEC[self.kind]
        parts = []
        for key, k in keys.items():
            if k.scale != 1.0:
                continue  # unit alias (speed_kmh) of a primary key
            value = getattr(self, k.field)
            if value is None:
                if k.none_ok:
                    parts.append(f"{key}=none")
                continue
            if isinstance(value, tuple):
                text = "/".join(repr(v) for v in value)
            elif isinstance(value, float):
                text = repr(value)
            else:
                text = str(value)
            parts.append(f"{key}={text}")
        return f"{self.kind}:" + ",".join(parts)


#: Rows per block of the basis-times-weights product in :meth:`_Oscillation.inputs`.
_PRODUCT_ROWS = 2048


class _Oscillation(Excitation):
    """Frame motion ``A_i r(t) sin(theta(t) + phi_i)`` along one axis (sine, sweep):
    sampled as four basis signals (:func:`_oscillation_basis`) times per-mount weights."""

    @abstractmethod
    def _oscillation(self, t: np.ndarray):
        """``(theta, theta', A_i, phi_i, label)`` at the checked times ``t``."""

    def _sampled(self, t):
        t = _check_times(t)
        theta, rate, amplitudes, phases, label = self._oscillation(t)
        return (
            t,
            _oscillation_basis(t, theta, rate, self.ramp_s),
            _phasors(amplitudes, phases),
            label,
        )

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
        out = _inputs_out(out, t.size)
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
        Sign pattern over the mounts (:data:`PATTERNS`: ``heave``, ``torsion``, ``bending``,
        ``warp``) or ``"custom"`` with ``weights``.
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

    amplitude_m: float
    frequency_hz: float
    pattern: str = "heave"
    axis: str = "z"
    phase_rad: float = 0.0
    ramp_s: float = 0.0
    weights: tuple[float, float, float, float] | None = None
    phases: tuple[float, float, float, float] | None = None

    kind: ClassVar[str] = "sine"

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        _set_number(self, "amplitude_m", "m", nonnegative=True)
        _set_number(self, "frequency_hz", "Hz", positive=True)
        _set_choice(self, "pattern", (*PATTERNS, "custom"))
        _set_choice(self, "axis", AXES)
        _set_number(self, "phase_rad", "rad")
        _set_number(self, "ramp_s", "s", nonnegative=True)
        if self.pattern == "custom":
            if self.weights is None:
                raise ParameterError(
                    "pattern = 'custom' needs weights (4 numbers [-]); see Sine.per_mount"
                )
            set_(self, "weights", check_vector("weights", self.weights, "-", length=4))
        elif self.weights is not None:
            raise ParameterError(
                f"weights = {self.weights!r} [-] given with pattern = {self.pattern!r}: "
                "per-mount weights need pattern = 'custom'"
            )
        if self.phases is not None:
            set_(self, "phases", check_vector("phases", self.phases, "rad", length=4))

    @classmethod
    def per_mount(
        cls, amplitudes, phases, frequency_hz: float, axis: str = "z", ramp_s: float = 0.0
    ) -> Sine:
        """A sine with its own amplitude and phase at each mount.

        Parameters
        ----------
        amplitudes : array_like, shape (4,)
            Amplitude of each mount (order :data:`MOUNT_NAMES`) [m], >= 0.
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
        w = self.weights if self.pattern == "custom" else PATTERNS[self.pattern]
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
        """JSON-ready description, with the resolved per-mount amplitudes and phases."""
        out = super().describe()
        out["mount_amplitudes_m"] = self.amplitudes.tolist()
        out["mount_phases_rad"] = self.mount_phases.tolist()
        return out


# -------------------------------------------------------------------------------- Sweep
@dataclass(frozen=True)
class Sweep(_Oscillation):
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
        Sweep time ``T`` [s], > 0.
    law : str
        ``"linear"`` or ``"log"``.
    pattern : str
        Sign pattern over the mounts (:data:`PATTERNS`).
    axis : str
        Direction of the motion.
    ramp_s : float
        Ramp-in time of the amplitude [s] (as :class:`Sine`), default 0.
    """

    amplitude_m: float
    f_start_hz: float
    f_end_hz: float
    duration_s: float
    law: str = "linear"
    pattern: str = "heave"
    axis: str = "z"
    ramp_s: float = 0.0

    kind: ClassVar[str] = "sweep"

    def __post_init__(self) -> None:
        _set_number(self, "amplitude_m", "m", nonnegative=True)
        _set_number(self, "f_start_hz", "Hz", positive=True)
        _set_number(self, "f_end_hz", "Hz", positive=True)
        _set_number(self, "duration_s", "s", positive=True)
        _set_choice(self, "law", _SWEEP_LAWS)
        _set_choice(self, "pattern", PATTERNS)
        _set_choice(self, "axis", AXES)
        _set_number(self, "ramp_s", "s", nonnegative=True)

    @property
    def duration_hint(self) -> float:
        """The sweep time ``duration_s`` [s]."""
        return self.duration_s

    def _log_rate(self) -> float:
        return math.log(self.f_end_hz / self.f_start_hz)

    def instantaneous_frequency(self, t) -> np.ndarray:
        """Instantaneous frequency ``dPhi/dt / (2 pi)`` at the times ``t`` [s], in [Hz]."""
        t = _check_times(t)
        f0, f1, T = self.f_start_hz, self.f_end_hz, self.duration_s
        tau = np.clip(t, 0.0, T) / T
        if self.law == "linear":
            return f0 + (f1 - f0) * tau
        return f0 * np.exp(self._log_rate() * tau)

    def phase(self, t) -> np.ndarray:
        """Sweep phase ``Phi(t)`` [rad] (continued at ``f_start`` / ``f_end`` outside)."""
        t = _check_times(t)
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
        amplitudes = self.amplitude_m * np.asarray(PATTERNS[self.pattern], dtype=float)
        label = (
            f"{self.law} sweep {self.pattern}, {1e3 * self.amplitude_m:g} mm, "
            f"{self.f_start_hz:g} → {self.f_end_hz:g} Hz in {self.duration_s:g} s"
        )
        rate = 2.0 * np.pi * self.instantaneous_frequency(t)
        return self.phase(t), rate, amplitudes, np.zeros(4), label


# --------------------------------------------------------------------------------- Bump
@dataclass(frozen=True)
class Bump(Excitation):
    """A single bump (or pothole) passed at constant speed, vertical frame motion.

    The front mount points meet the start of the bump at ``start_s``; a point that is
    ``xi = speed (t - t_i)`` past the start rises to

    - ``cosine``: ``h(xi) = height (1 - cos(2 pi xi / length)) / 2`` (smooth, C1),
    - ``half_sine``: ``h(xi) = height sin(pi xi / length)`` (kinks at both ends),

    for ``0 <= xi <= length`` and is 0 elsewhere. The rear mount points meet it at
    ``t_i = start_s + wheelbase / speed``, with ``wheelbase`` the mean front minus mean
    rear mount x of the cab (:func:`wheelbase`), so :meth:`sample` needs ``params``. The
    bump shape is applied to the frame points directly (no primary-suspension filter):
    it describes the frame motion, e.g. as measured under the cab.

    Parameters
    ----------
    height_m : float
        Bump height [m]; negative for a pothole.
    length_m : float
        Bump length along the road [m], > 0.
    speed_m_s : float
        Vehicle speed [m/s], > 0.
    start_s : float
        Time the front mounts reach the bump [s], >= 0.
    side : str
        ``"both"`` tracks, or only the ``"left"`` / ``"right"`` mounts.
    shape : str
        ``"cosine"`` or ``"half_sine"``.
    """

    height_m: float
    length_m: float
    speed_m_s: float
    start_s: float = 0.5
    side: str = "both"
    shape: str = "cosine"

    kind: ClassVar[str] = "bump"
    #: Wheelbase bound [m] and settling time [s] in :attr:`duration_hint`.
    _MAX_WHEELBASE_M: ClassVar[float] = 3.0
    _SETTLE_S: ClassVar[float] = 3.0

    def __post_init__(self) -> None:
        _set_number(self, "height_m", "m")
        _set_number(self, "length_m", "m", positive=True)
        _set_number(self, "speed_m_s", "m/s", positive=True)
        _set_number(self, "start_s", "s", nonnegative=True)
        _set_choice(self, "side", _MOUNT_SIDE)
        _set_choice(self, "shape", _BUMP_SHAPES)

    @property
    def duration_hint(self) -> float:
        """``start_s + (length_m + 3 m) / speed_m_s + 3 s`` [s]: both mount pairs of any cab
        with a wheelbase up to 3 m are past the bump, and a 1 Hz mode with 10 % damping has
        then decayed to about 15 %."""
        return (
            self.start_s
            + (self.length_m + self._MAX_WHEELBASE_M) / self.speed_m_s
            + (self._SETTLE_S)
        )

    def arrival_times(self, params: CabParams) -> np.ndarray:
        """Time each mount (order :data:`MOUNT_NAMES`) reaches the bump's start [s]."""
        delay = wheelbase(_require_params(params, "Bump")) / self.speed_m_s
        return self.start_s + np.array([0.0, 0.0, delay, delay])

    def _axis_motion(self, t: np.ndarray, params: CabParams | None = None):
        """Frame motion at the times ``t`` [s]; ``params`` gives the wheelbase."""
        t = _check_times(t)
        arrival = self.arrival_times(params)
        xi = self.speed_m_s * (t[:, None] - arrival[None, :])
        on = (xi >= 0.0) & (xi <= self.length_m)
        side = np.asarray(_MOUNT_SIDE[self.side], dtype=float)[None, :]
        k = np.pi / self.length_m
        if self.shape == "cosine":
            d = 0.5 * self.height_m * (1.0 - np.cos(2.0 * k * xi))
            v = self.height_m * k * self.speed_m_s * np.sin(2.0 * k * xi)
        else:
            d = self.height_m * np.sin(k * xi)
            v = self.height_m * k * self.speed_m_s * np.cos(k * xi)
        what = "bump" if self.height_m >= 0 else "pothole"
        label = (
            f"{what} {1e3 * self.height_m:g} mm x {self.length_m:g} m at "
            f"{self.speed_m_s:g} m/s ({self.side})"
        )
        return t, "z", np.where(on, d, 0.0) * side, np.where(on, v, 0.0) * side, label


# ------------------------------------------------------------------------ ISO 8608 road
@dataclass(frozen=True, eq=False)
class RoadProfile:
    """A sampled road height profile, periodic with period ``length_m``.

    Attributes
    ----------
    x : ndarray, shape (N,)
        Distance along the road, ``0, dx, ..., (N - 1) dx`` [m].
    height : ndarray, shape (N,)
        Road height [m] (zero mean).
    road_class : str
        ISO 8608 class, ``"A"`` .. ``"H"``.
    waviness : float
        PSD exponent ``w`` [-].
    """

    x: np.ndarray
    height: np.ndarray
    road_class: str
    waviness: float = 2.0

    def __post_init__(self) -> None:
        x = np.array(self.x, dtype=float)
        h = np.array(self.height, dtype=float)
        if x.ndim != 1 or x.shape != h.shape or x.size < 2:
            raise ParameterError(
                f"RoadProfile: x [m] and height [m] must be equal 1-D arrays, got "
                f"{x.shape} and {h.shape}"
            )
        x.setflags(write=False)
        h.setflags(write=False)
        object.__setattr__(self, "x", x)
        object.__setattr__(self, "height", h)
        object.__setattr__(self, "road_class", _check_road_class(self.road_class))

    @property
    def dx_m(self) -> float:
        """Sample spacing [m]."""
        return float(self.x[1] - self.x[0])

    @property
    def length_m(self) -> float:
        """Period of the profile, ``N dx`` [m]."""
        return self.x.size * self.dx_m


def iso8608_psd(n, road_class: str = "C", waviness: float = 2.0) -> np.ndarray:
    """ISO 8608 class mean displacement PSD ``Gd(n) = Gd(n0) (n / n0)^-w`` [m^3].

    Parameters
    ----------
    n : array_like
        Spatial frequency [cycles/m], > 0.
    road_class : str
        ``"A"`` .. ``"H"`` (case-insensitive).
    waviness : float
        Exponent ``w`` [-] (2 in ISO 8608).
    """
    level = ROAD_CLASSES[_check_road_class(road_class)]
    w = check_number("waviness", waviness, "-", positive=True)
    return level * (np.asarray(n, dtype=float) / REFERENCE_SPATIAL_FREQUENCY) ** (-w)


def iso8608_profile(
    road_class: str,
    length_m: float,
    dx_m: float,
    seed=None,
    waviness: float = 2.0,
) -> RoadProfile:
    """An ISO 8608 random road profile by harmonic superposition with random phases.

    ``h(x) = sum_k sqrt(2 Gd(n_k) dn) cos(2 pi n_k x + phi_k)`` with ``n_k = k / L``,
    ``dn = 1 / L`` and ``phi_k`` uniform on ``[0, 2 pi)``, evaluated exactly on the grid by
    an inverse real FFT. The band is ``max(1 / L, 0.011) <= n < 1 / (2 dx)`` cycles/m: the
    long-wave end is capped at 0.011 cycles/m (90 m waves) as ISO 8608 does; the Nyquist
    frequency itself is left out. The one-sided PSD of the profile is ``Gd(n)`` across the
    band, and the profile is periodic with period ``L = N dx``.

    Parameters
    ----------
    road_class : str
        ``"A"`` (very good) .. ``"H"`` (very poor), case-insensitive; class mean
        ``Gd(0.1 cycles/m)`` in :data:`ROAD_CLASSES`.
    length_m : float
        Profile length [m]; rounded to ``N = round(length_m / dx_m)`` samples.
    dx_m : float
        Sample spacing [m].
    seed : int, numpy.random.SeedSequence or numpy.random.Generator, optional
        Seed for ``numpy.random.default_rng``; same seed, same profile. The phases of the
        classes share the stream, so for one seed class B is exactly 2x class A.
    waviness : float
        PSD exponent ``w`` [-], default 2.
    """
    road_class = _check_road_class(road_class)
    length = check_number("length_m", length_m, "m", positive=True)
    dx = check_number("dx_m", dx_m, "m", positive=True)
    w = check_number("waviness", waviness, "-", positive=True)
    if isinstance(seed, bool) or (isinstance(seed, numbers.Integral) and seed < 0):
        raise ParameterError(f"seed = {seed!r}: expected a non-negative integer [-]")
    n_points = round(length / dx)
    if n_points < 4:
        raise ParameterError(
            f"length_m = {length:g} [m] with dx_m = {dx:g} [m]: fewer than 4 samples"
        )
    if n_points > _MAX_PROFILE_POINTS:
        raise ParameterError(
            f"length_m = {length:g} [m] with dx_m = {dx:g} [m]: {n_points} samples, more "
            f"than {_MAX_PROFILE_POINTS}; use a coarser dx_m or a shorter road"
        )
    period = n_points * dx
    k = np.arange(1, (n_points - 1) // 2 + 1)  # no DC, no Nyquist bin
    n = k / period
    keep = n >= MIN_SPATIAL_FREQUENCY
    if not keep.any():
        raise ParameterError(
            f"dx_m = {dx:g} [m]: the band up to 1 / (2 dx) = {0.5 / dx:g} cycles/m lies below "
            f"the ISO 8608 long-wave end {MIN_SPATIAL_FREQUENCY:g} cycles/m"
        )
    phases = np.random.default_rng(seed).uniform(0.0, 2.0 * np.pi, size=k.size)
    amplitude = np.where(keep, np.sqrt(2.0 * iso8608_psd(n, road_class, w) / period), 0.0)
    spectrum = np.zeros(n_points // 2 + 1, dtype=complex)
    spectrum[k] = 0.5 * n_points * amplitude * np.exp(1j * phases)
    return RoadProfile(
        x=np.arange(n_points) * dx,
        height=np.fft.irfft(spectrum, n=n_points),
        road_class=road_class,
        waviness=w,
    )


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
    """
    f_n = check_number("chassis_hz", chassis_hz, "Hz", positive=True)
    zeta = check_number("chassis_damping", chassis_damping, "-", positive=True)
    w = 2.0 * np.pi * f_n
    omega = 2.0 * np.pi * np.atleast_1d(np.asarray(frequency_hz, dtype=float))
    s = 1j * omega
    h = (2.0 * zeta * w * s + w**2) / (s**2 + 2.0 * zeta * w * s + w**2)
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


@dataclass(frozen=True)
class RoadExcitation(Excitation):
    """ISO 8608 random road under the cab mounts, through the truck's primary suspension.

    Modelling choices
    -----------------
    - **Tracks.** The left mounts follow the left wheel track, the right mounts the right
      one. The left track is ``iso8608_profile(road_class, L, dx_m, seed)``; the right
      track is ``c left + sqrt(1 - c^2) independent`` with ``c = track_correlation`` and
      an independent profile of the same class (seeded from ``SeedSequence(seed).spawn``),
      so both tracks have the class PSD and correlation ``c``.
    - **Delay.** The front mounts are at road position ``wheelbase + v t`` and the rear
      mounts ``wheelbase`` behind, i.e. they see the same road ``wheelbase / v`` later
      (``wheelbase`` = mean front minus mean rear mount x, :func:`wheelbase`; ``params``
      is required).
    - **Primary suspension.** The cab mounts sit on the truck frame, not on the road. Each
      mount's frame point follows its road point through a base-excited second-order
      filter ``H(s) = (2 zeta w s + w^2) / (s^2 + 2 zeta w s + w^2)`` (natural frequency
      ``chassis_hz``, damping ratio ``chassis_damping``): a quarter-vehicle without tyre
      and wheel hop, frame pitch and flex ignored. Because the generated road is periodic
      and the speed constant, the filter is applied as its exact **steady-state** response
      per Fourier harmonic (:func:`frame_response`, :func:`chassis_transfer`) instead of a
      time-stepping ``lsim``: no start-up transient (the truck has been driving on this
      road forever), no time-step error, any sample spacing, and the same answer as
      ``lsim`` once its transient has decayed (tested). The frame velocity is the filter's
      state derivative ``j w Z``. With ``chassis_hz=None`` the mounts follow the road
      directly, velocity ``v dh/dx``.
    - **Between grid points** displacement and velocity come from a periodic cubic
      Hermite spline through the grid values and slopes, so the sampled velocity is the
      exact derivative of the sampled displacement and equals the filter's at the grid.
    - **Length.** ``length_m=None`` generates the shortest whole number of kilometres
      (:data:`DEFAULT_ROAD_UNIT_M`, at least 1 km) that covers the sampled trip
      ``wheelbase + v max(t)``, so runs up to 1 km share the same road for a seed; beyond
      that the road changes with the horizon: pass ``length_m`` to fix it. Beyond
      ``length_m`` the periodic profile repeats.

    Parameters
    ----------
    road_class : str
        ISO 8608 class ``"A"`` .. ``"H"``, case-insensitive.
    speed_m_s : float
        Vehicle speed [m/s] (default 60 km/h).
    seed : int or None
        Seed [-]; None draws one at construction (then kept, so samples repeat).
    length_m : float or None
        Road length [m] (see above).
    track_correlation : float
        Correlation ``c`` of the right track with the left [-], 0 .. 1.
    chassis_hz : float or None
        Primary-suspension natural frequency [Hz]; None: no filter.
    chassis_damping : float
        Primary-suspension damping ratio [-], > 0.
    dx_m : float
        Road sample spacing [m] (0.05 m resolves 2 x 167 Hz at 60 km/h).
    waviness : float
        ISO 8608 PSD exponent [-].
    """

    road_class: str = "C"
    speed_m_s: float = 60.0 / 3.6
    seed: int | None = 0
    length_m: float | None = None
    track_correlation: float = 0.0
    chassis_hz: float | None = 1.8
    chassis_damping: float = 0.25
    dx_m: float = 0.05
    waviness: float = 2.0

    kind: ClassVar[str] = "road"

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "road_class", _check_road_class(self.road_class))
        _set_number(self, "speed_m_s", "m/s", positive=True)
        seed = _check_seed("seed", self.seed)
        set_(self, "seed", int(np.random.SeedSequence().entropy) if seed is None else seed)
        if self.length_m is not None:
            _set_number(self, "length_m", "m", positive=True)
        _set_number(self, "track_correlation", "-", minimum=0.0, maximum=1.0)
        if self.chassis_hz is not None:
            _set_number(self, "chassis_hz", "Hz", positive=True)
        _set_number(self, "chassis_damping", "-", positive=True)
        _set_number(self, "dx_m", "m", positive=True)
        _set_number(self, "waviness", "-", positive=True)

    @property
    def duration_hint(self) -> float | None:
        """``length_m / speed_m_s`` [s] when a length is set, else None."""
        return None if self.length_m is None else self.length_m / self.speed_m_s

    def profiles(self, length_m: float | None = None) -> tuple[RoadProfile, RoadProfile]:
        """The left and right track profiles (``length_m`` defaults to the field, or 1 km)."""
        length = length_m or self.length_m or DEFAULT_ROAD_UNIT_M
        left = iso8608_profile(self.road_class, length, self.dx_m, self.seed, self.waviness)
        other_seed = np.random.SeedSequence(self.seed).spawn(1)[0]
        other = iso8608_profile(self.road_class, length, self.dx_m, other_seed, self.waviness)
        c = self.track_correlation
        right = c * left.height + math.sqrt(1.0 - c * c) * other.height
        return left, dataclasses.replace(left, height=right)

    def for_horizon(self, t_end: float, params: CabParams | None = None) -> RoadExcitation:
        """With ``length_m=None``: this road with the length that sampling up to ``t_end``
        picks fixed, so that pieces of the horizon sample the same road (see Length)."""
        if self.length_m is not None:
            return self
        base = wheelbase(_require_params(params, "RoadExcitation"))
        return dataclasses.replace(self, length_m=self._covering_length(base, t_end))

    def _covering_length(self, base: float, t_max: float) -> float:
        """Whole kilometres of road covering the trip ``wheelbase + v t_max`` [m]."""
        trip = base + self.speed_m_s * max(float(t_max), 0.0)
        return DEFAULT_ROAD_UNIT_M * max(1, math.ceil(trip / DEFAULT_ROAD_UNIT_M))

    def _axis_motion(self, t: np.ndarray, params: CabParams | None = None):
        """Frame motion at the times ``t`` [s]; ``params`` gives the wheelbase."""
        t = _check_times(t)
        base = wheelbase(_require_params(params, "RoadExcitation"))
        v = self.speed_m_s
        length = self.length_m or self._covering_length(base, t.max())
        spline = _frame_spline(self, length)
        front = base + v * t
        rear = front - base
        d = np.column_stack([spline(front), spline(rear)])  # FL, FR, RL, RR
        dv = v * np.column_stack([spline(front, 1), spline(rear, 1)])
        filt = "frame" if self.chassis_hz is None else f"frame via {self.chassis_hz:g} Hz chassis"
        label = f"ISO 8608 class {self.road_class} road at {3.6 * v:g} km/h ({filt})"
        return t, "z", d, dv, label


@functools.lru_cache(maxsize=4)
def _frame_spline(road: RoadExcitation, length: float) -> CubicHermiteSpline:
    """Periodic spline of the left/right frame displacement over the road distance [m]
    (slopes: velocity / speed); cached, since a simulation samples it chunk by chunk."""
    from scipy.interpolate import CubicHermiteSpline

    left, right = road.profiles(length)
    heights = np.column_stack([left.height, right.height])
    disp, vel = frame_response(
        heights, left.dx_m, road.speed_m_s, road.chassis_hz, road.chassis_damping
    )
    x = np.append(left.x, left.length_m)
    return CubicHermiteSpline(
        x,
        np.vstack([disp, disp[:1]]),
        np.vstack([vel, vel[:1]]) / road.speed_m_s,
        axis=0,
        extrapolate="periodic",
    )


# ------------------------------------------------------------------------ CLI specs
@dataclass(frozen=True)
class _Key:
    """One key of an excitation spec: the constructor field, unit and checks."""

    field: str
    unit: str = "-"
    required: bool = False
    positive: bool = False
    nonnegative: bool = False
    minimum: float | None = None
    maximum: float | None = None
    choices: tuple[str, ...] = ()
    vector: bool = False
    seed: bool = False
    none_ok: bool = False
    scale: float = 1.0


_SPEC: dict[str, tuple[type[Excitation], dict[str, _Key]]] = {
    "sine": (
        Sine,
        {
            "amplitude": _Key("amplitude_m", "m", required=True, nonnegative=True),
            "frequency": _Key("frequency_hz", "Hz", required=True, positive=True),
            "pattern": _Key("pattern", choices=(*PATTERNS, "custom")),
            "axis": _Key("axis", choices=AXES),
            "phase": _Key("phase_rad", "rad"),
            "ramp": _Key("ramp_s", "s", nonnegative=True),
            "weights": _Key("weights", "-", vector=True),
            "phases": _Key("phases", "rad", vector=True),
        },
    ),
    "sweep": (
        Sweep,
        {
            "amplitude": _Key("amplitude_m", "m", required=True, nonnegative=True),
            "f_start": _Key("f_start_hz", "Hz", required=True, positive=True),
            "f_end": _Key("f_end_hz", "Hz", required=True, positive=True),
            "duration": _Key("duration_s", "s", required=True, positive=True),
            "law": _Key("law", choices=_SWEEP_LAWS),
            "pattern": _Key("pattern", choices=tuple(PATTERNS)),
            "axis": _Key("axis", choices=AXES),
            "ramp": _Key("ramp_s", "s", nonnegative=True),
        },
    ),
    "bump": (
        Bump,
        {
            "height": _Key("height_m", "m", required=True),
            "length": _Key("length_m", "m", required=True, positive=True),
            "speed": _Key("speed_m_s", "m/s", required=True, positive=True),
            "speed_kmh": _Key("speed_m_s", "km/h", positive=True, scale=1 / 3.6),
            "start": _Key("start_s", "s", nonnegative=True),
            "side": _Key("side", choices=tuple(_MOUNT_SIDE)),
            "shape": _Key("shape", choices=_BUMP_SHAPES),
        },
    ),
    "road": (
        RoadExcitation,
        {
            "class": _Key("road_class", choices=tuple(ROAD_CLASSES)),
            "speed": _Key("speed_m_s", "m/s", positive=True),
            "speed_kmh": _Key("speed_m_s", "km/h", positive=True, scale=1 / 3.6),
            "seed": _Key("seed", seed=True),
            "length": _Key("length_m", "m", positive=True),
            "correlation": _Key("track_correlation", minimum=0.0, maximum=1.0),
            "chassis_hz": _Key("chassis_hz", "Hz", positive=True, none_ok=True),
            "chassis_damping": _Key("chassis_damping", positive=True),
            "dx": _Key("dx_m", "m", positive=True),
            "waviness": _Key("waviness", positive=True),
        },
    ),
}


def _convert(name: str, raw: str, key: _Key):
    """Convert one spec value, raising ParameterError naming the key, value and unit."""
    if key.none_ok and raw.lower() in ("none", "off"):
        return None
    if key.choices:
        return _check_choice(name, raw, key.choices)
    if key.seed:
        if not raw.isdigit():
            raise ParameterError(f"{name} = {raw!r}: expected a non-negative integer [-]")
        return int(raw)
    texts = raw.split("/") if key.vector else [raw]
    if key.vector and len(texts) != 4:
        raise ParameterError(
            f"{name} = {raw!r}: expected 4 numbers [{key.unit}] separated by '/', one per "
            f"mount ({', '.join(MOUNT_NAMES)})"
        )
    values = []
    for i, text in enumerate(texts):
        label = f"{name}[{i}]" if key.vector else name
        try:
            number = float(text)
        except ValueError:
            raise ParameterError(f"{label} = {text!r}: expected a number [{key.unit}]") from None
        number = check_number(
            label,
            number,
            key.unit,
            positive=key.positive,
            nonnegative=key.nonnegative,
            minimum=key.minimum,
            maximum=key.maximum,
        )
        values.append(number * key.scale if key.scale != 1.0 else number)
    return tuple(values) if key.vector else values[0]


def parse_excitation(spec: str) -> Excitation:
    """Build an excitation from a command-line spec ``KIND:key=value,key=value,...``.

    Kinds and keys (units in brackets; defaults as in the classes):

    - ``sine`` (:class:`Sine`): ``amplitude`` [m], ``frequency`` [Hz], ``pattern``
      (heave, torsion, bending, warp, custom), ``axis`` (x, y, z), ``phase`` [rad],
      ``ramp`` [s], ``weights`` [-] and ``phases`` [rad] as 4 values ``a/b/c/d`` per mount
      (``weights`` implies ``pattern=custom``).
      Example ``sine:amplitude=0.005,frequency=1.0,pattern=torsion``.
    - ``sweep`` (:class:`Sweep`): ``amplitude`` [m], ``f_start`` [Hz], ``f_end`` [Hz],
      ``duration`` [s], ``law`` (linear, log), ``pattern``, ``axis``, ``ramp`` [s].
      Example ``sweep:amplitude=0.005,f_start=0.5,f_end=5,duration=20,law=log``.
    - ``bump`` (:class:`Bump`): ``height`` [m] (negative: pothole), ``length`` [m],
      ``speed`` [m/s] or ``speed_kmh`` [km/h], ``start`` [s], ``side`` (both, left,
      right), ``shape`` (cosine, half_sine). Example ``bump:height=0.04,length=0.6,speed=8``.
    - ``road`` (:class:`RoadExcitation`): ``class`` (A..H), ``speed`` [m/s] or
      ``speed_kmh`` [km/h], ``seed`` [-], ``length`` [m], ``correlation`` [-] (0..1),
      ``chassis_hz`` [Hz] or ``none``, ``chassis_damping`` [-], ``dx`` [m], ``waviness``
      [-]. Example ``road:class=C,speed_kmh=60,seed=1``.

    Keys and choice values are case-insensitive. :meth:`Excitation.to_spec` is the
    inverse.

    Raises
    ------
    ParameterError
        Unknown kind or key (with the closest known one), a value that is not a number,
        out of range, or not one of the choices; a missing required key; a key given
        twice. The message names the key, the value and the unit.
    """
    if not isinstance(spec, str):
        raise ParameterError(f"excitation = {spec!r}: expected a string KIND:key=value,...")
    kind, _, rest = spec.strip().partition(":")
    kind = kind.strip().lower()
    if kind not in _SPEC:
        close = difflib.get_close_matches(kind, list(_SPEC), n=1, cutoff=0.5)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise ParameterError(
            f"excitation kind {kind!r} in {spec!r}: unknown{hint} "
            f"(known: {', '.join(sorted(_SPEC))}; form KIND:key=value,...)"
        )
    cls, keys = _SPEC[kind]
    items: dict[str, str] = {}
    for token in rest.split(","):
        token = token.strip()
        if not token:
            continue
        key, eq, value = token.partition("=")
        key = key.strip().lower()
        if not eq:
            raise ParameterError(f"excitation {kind}: {token!r} is not key=value")
        if key in items:
            raise ParameterError(f"excitation {kind}: key {kind}.{key} given twice")
        items[key] = value.strip()
    reject_unknown_keys(items, keys, where=kind)
    kwargs: dict = {}
    given_as: dict[str, str] = {}
    for key, raw in items.items():
        k = keys[key]
        if k.field in kwargs:
            raise ParameterError(
                f"excitation {kind}: give either {kind}.{given_as[k.field]} or {kind}.{key}, "
                "not both"
            )
        kwargs[k.field] = _convert(f"{kind}.{key}", raw, k)
        given_as[k.field] = key
    for k in keys.values():
        if k.required and k.field not in kwargs:
            aliases = [f"{kind}.{a} [{ka.unit}]" for a, ka in keys.items() if ka.field == k.field]
            raise ParameterError(f"excitation {kind}: {' or '.join(aliases)} is required")
    if kind == "sine" and "weights" in kwargs:
        kwargs.setdefault("pattern", "custom")
    try:
        return cls(**kwargs)
    except ParameterError as exc:
        raise ParameterError(f"excitation {kind}: {exc}") from None
