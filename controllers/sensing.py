"""Sensor sets: what a production cab controller measures, sampled, noisy, biased and late.

A control law reads the ideal state (:class:`controllers.protocol.Sensors`) unless it is
given a :class:`SensorSet`. A sensor set is a tuple of sensors -- accelerometers at named cab
points, rate gyros, stroke sensors per mount, frame accelerometers -- each with a channel
model (:class:`ChannelModel`), and a seed. :func:`controllers.estimators.on_sensors` runs a
law on an estimate made from its measured channels.

Every channel passes, once per control step of ``T`` [s], through

1. the true value (a CasADi expression of the cab state, its rate and the frame motion);
2. ``+ bias``: a constant per channel, drawn from the seed (``bias_std``);
3. the sensor's first-order bandwidth, exact at the control rate:
   ``y <- y + (1 - exp(-2 pi B T)) (v - y)`` (none if ``bandwidth_hz`` is None);
4. ``+ sigma w``, ``w`` standard normal from the set's random stream, ``sigma`` the noise RMS:
   given, or from the density ``N`` as ``N sqrt(pi B / 2)`` (the first-order filter's noise
   bandwidth) or ``N sqrt(f_s / 2)`` without one;
5. sample and hold at ``sample_rate_hz`` (a new sample every ``round(1 / (f_s T))`` control
   steps when the sensor is slower than the controller; a faster sensor gives one per step);
6. the latency, as a fractional delay of ``latency / T`` control steps (linear interpolation
   between the two nearest held samples);
7. saturation at ``+-full_scale`` and quantisation to ``resolution``.

The random stream is L'Ecuyer's MRG32k3a in its floating-point form, whose every product is
below 2^53 and so exact in double precision: the compiled step and the numpy reference
(:meth:`SensorSet.reference`) draw the same uniforms bit for bit; the normals come from the
Box-Muller transform (libm's log, cos and sin: equal to the last bit or two). The stream's
state and the biases are part of the law's state (set from the seed at t = 0), so runs of
other seeds share one compiled library.

The defaults are data-sheet values of real parts (typical values, not limits):

* cab and frame accelerometers -- a low-noise MEMS part of the ADXL355 class (Analog Devices
  ADXL354/ADXL355 data sheet: noise density 25 ug/sqrt(Hz), 20 bits, +-2 g; output data rate
  1 kHz with its digital low-pass at ODR/4), and the offset left after the controller zeroes
  it at standstill before the drive: its drift, 0.15 mg/degC, over 10 degC (1.5 mg);
* rate gyro -- a BMI088-class MEMS gyro (Bosch Sensortec BMI088 data sheet: noise density
  0.014 deg/s/sqrt(Hz), 16 bits at +-125 deg/s, 400 Hz with a 47 Hz filter), zeroed at
  standstill as well: its offset drift, 0.015 deg/s/K, over 10 K (0.15 deg/s);
* stroke sensors -- a contactless Hall-effect height sensor as used for cab and chassis
  levelling: 12 bits over +-50 mm, 0.05 mm noise RMS, 1 kHz, 200 Hz bandwidth, 0.5 mm
  installation offset;
* 2 ms from the sample to the controller (conversion and the bus).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import casadi as ca
import numpy as np

from cabctl.cab.params import CabParams
from cabctl.core.errors import ParameterError
from cabctl.core.signals import AXES, MOUNT_NAMES
from cabctl.core.validation import Range, check_number
from cabctl.model.nonlinear import rotation

__all__ = [
    "ACCELEROMETER",
    "FRAME_ACCELEROMETER",
    "GYRO",
    "STROKE_SENSOR",
    "Accelerometer",
    "Channel",
    "ChannelModel",
    "FrameAccelerometer",
    "RateGyro",
    "SensorSet",
    "StrokeSensor",
    "mrg32k3a",
    "parse_sensors",
]

G = 9.80665  # standard gravity [m/s^2], for data-sheet values in g
DEG = math.pi / 180
#: Latencies a sensor may have: below a second (a cab controller runs at 100-1000 Hz).
LATENCY = Range(0.0, 1.0, "s", "a sensor reading older than a second is not a measurement")


# ------------------------------------------------------------------------ channel model
@dataclass(frozen=True)
class ChannelModel:
    """What a sensor does to the value it measures (module docstring: the chain).

    Parameters
    ----------
    unit : str
        The measured quantity's unit (``"m/s^2"``, ``"rad/s"``, ``"m"``).
    noise_density : float or None
        White-noise density [unit/sqrt(Hz)]; give this or ``noise_rms``.
    noise_rms : float or None
        Noise RMS per sample [unit].
    bias_std : float
        Standard deviation of the constant offset each channel draws from the seed [unit].
    bandwidth_hz : float or None
        First-order bandwidth [Hz]; None: none below the sample rate.
    sample_rate_hz : float
        Output data rate [Hz].
    latency_s : float
        Delay from the sample to the controller [s].
    resolution : float or None
        Quantisation step, one LSB [unit]; None: not quantised.
    full_scale : float or None
        Saturation level [unit]; None: none.
    """

    unit: str
    noise_density: float | None = None
    noise_rms: float | None = None
    bias_std: float = 0.0
    bandwidth_hz: float | None = None
    sample_rate_hz: float = 1000.0
    latency_s: float = 0.0
    resolution: float | None = None
    full_scale: float | None = None

    def __post_init__(self) -> None:
        u = self.unit
        if self.noise_density is not None and self.noise_rms is not None:
            raise ParameterError(
                f"noise_density = {self.noise_density!r} and noise_rms = {self.noise_rms!r}: "
                "give one of them"
            )
        for name, unit, allow_zero in (
            ("noise_density", f"{u}/sqrt(Hz)", True),
            ("noise_rms", u, True),
            ("bandwidth_hz", "Hz", False),
            ("resolution", u, False),
            ("full_scale", u, False),
        ):
            value = getattr(self, name)
            if value is not None:
                check_number(name, value, unit, nonnegative=allow_zero, positive=not allow_zero)
        check_number("bias_std", self.bias_std, u, nonnegative=True)
        check_number("sample_rate_hz", self.sample_rate_hz, "Hz", positive=True)
        check_number("latency_s", self.latency_s, "s", nonnegative=True, limits=LATENCY)

    def noise_std(self) -> float:
        """The noise RMS per sample [unit] (module docstring, step 4)."""
        if self.noise_rms is not None:
            return float(self.noise_rms)
        if self.noise_density is None:
            return 0.0
        band = (
            math.pi / 2 * self.bandwidth_hz
            if self.bandwidth_hz is not None
            else self.sample_rate_hz / 2
        )
        return float(self.noise_density) * math.sqrt(band)

    def hold_steps(self, period: float) -> int:
        """Control steps per new sample (1 for a sensor at least as fast as the control)."""
        return max(1, round(1.0 / (self.sample_rate_hz * period)))

    def smoothing(self, period: float) -> float:
        """The first-order filter's gain per control step, ``1 - exp(-2 pi B T)`` (1: none)."""
        if self.bandwidth_hz is None:
            return 1.0
        return 1.0 - math.exp(-2 * math.pi * self.bandwidth_hz * period)

    def delay_steps(self, period: float) -> float:
        """The latency in control steps (fractional)."""
        return self.latency_s / period

    @property
    def ideal(self) -> bool:
        """No noise, bias, bandwidth, latency, quantisation or saturation."""
        return (
            self.noise_std() == 0
            and self.bias_std == 0
            and self.bandwidth_hz is None
            and self.latency_s == 0
            and self.resolution is None
            and self.full_scale is None
        )


#: A low-noise MEMS accelerometer (ADXL355 class; module docstring).
ACCELEROMETER = ChannelModel(
    unit="m/s^2",
    noise_density=25e-6 * G,
    bias_std=1.5e-3 * G,
    bandwidth_hz=250.0,
    sample_rate_hz=1000.0,
    latency_s=2e-3,
    resolution=4 * G / 2**20,
    full_scale=2 * G,
)
#: The same part on the frame, at its +-8 g range.
FRAME_ACCELEROMETER = replace(ACCELEROMETER, resolution=16 * G / 2**20, full_scale=8 * G)
#: A MEMS rate gyro (BMI088 class).
GYRO = ChannelModel(
    unit="rad/s",
    noise_density=0.014 * DEG,
    bias_std=0.15 * DEG,
    bandwidth_hz=47.0,
    sample_rate_hz=400.0,
    latency_s=2e-3,
    resolution=250 * DEG / 2**16,
    full_scale=125 * DEG,
)
#: A contactless Hall-effect stroke (height) sensor.
STROKE_SENSOR = ChannelModel(
    unit="m",
    noise_rms=5e-5,
    bias_std=5e-4,
    bandwidth_hz=200.0,
    sample_rate_hz=1000.0,
    latency_s=2e-3,
    resolution=0.1 / 2**12,
    full_scale=0.05,
)


# ---------------------------------------------------------------------------- sensors
def _axes(field_name: str, axes: str) -> str:
    if not isinstance(axes, str) or not axes or any(a not in AXES for a in axes):
        raise ParameterError(f"{field_name} = {axes!r}: expected some of 'xyz' (e.g. 'z')")
    if len(set(axes)) != len(axes):
        raise ParameterError(f"{field_name} = {axes!r}: an axis given twice")
    return axes


def _mounts(mounts) -> tuple[str, ...]:
    mounts = (mounts,) if isinstance(mounts, str) else tuple(mounts)
    for m in mounts:
        if m not in MOUNT_NAMES:
            raise ParameterError(f"mounts: {m!r} is not a mount ({', '.join(MOUNT_NAMES)})")
    if not mounts or len(set(mounts)) != len(mounts):
        raise ParameterError(f"mounts = {mounts!r}: expected distinct mounts")
    return mounts


def _model(value) -> ChannelModel:
    if not isinstance(value, ChannelModel):
        raise TypeError(f"model = {value!r}: expected a ChannelModel")
    return value


#: Named cab points an accelerometer can sit at (besides body coordinates [m]).
POINTS = ("cg", "seat", *(f"mount_{m}" for m in MOUNT_NAMES))


def point_position(point, params: CabParams) -> np.ndarray:
    """The body-frame position [m] of a named cab point (:data:`POINTS`) or of three numbers."""
    if isinstance(point, str):
        if point == "cg":
            return np.zeros(3)
        if point == "seat":
            return np.asarray(params.seat, dtype=float)
        if point.startswith("mount_") and point[6:] in MOUNT_NAMES:
            return np.asarray(params.positions[MOUNT_NAMES.index(point[6:])], dtype=float)
        raise ParameterError(
            f"point = {point!r}: expected one of {', '.join(POINTS)} or (x, y, z) [m]"
        )
    r = np.asarray(point, dtype=float)
    if r.shape != (3,) or not np.all(np.isfinite(r)):
        raise ParameterError(f"point = {point!r}: expected (x, y, z) [m] from the cab's CG")
    return r


@dataclass(frozen=True)
class Accelerometer:
    """An accelerometer fixed to the cab, its axes along the cab's body axes.

    It reads the specific force at its point, zeroed at rest: ``R^T (a_P + g e_z) - g e_z``
    with ``a_P`` the point's absolute acceleration and ``R`` the cab's rotation -- a tilted
    cab's lateral axis sees ``g sin(theta)``.

    Parameters
    ----------
    point : str or (3,) floats
        A named point (:data:`POINTS`: ``"cg"``, ``"seat"``, ``"mount_front_left"``, ...) or
        body coordinates from the CG [m].
    axes : str
        Measured axes, some of ``"xyz"``.
    model : ChannelModel
        The part (default :data:`ACCELEROMETER`).
    name : str or None
        Channel prefix (default ``acc_<point>``): channels ``<name>_<axis>``.
    """

    point: Any = "cg"
    axes: str = "z"
    model: ChannelModel = ACCELEROMETER
    name: str | None = None

    def __post_init__(self) -> None:
        _axes("axes", self.axes)
        _model(self.model)
        if isinstance(self.point, str):
            if self.point not in POINTS:
                raise ParameterError(
                    f"point = {self.point!r}: expected one of {', '.join(POINTS)} or (x, y, z) [m]"
                )
        else:
            r = np.asarray(self.point, dtype=float).ravel()
            if r.shape != (3,) or not np.all(np.isfinite(r)):
                raise ParameterError(f"point = {self.point!r}: expected (x, y, z) [m] from the CG")
            object.__setattr__(self, "point", tuple(float(v) for v in r))

    def channels(self) -> list[Channel]:
        prefix = self.name or (f"acc_{self.point}" if isinstance(self.point, str) else "acc")
        return [
            Channel(f"{prefix}_{a}", self.model, _specific_force(self.point, AXES.index(a)))
            for a in self.axes
        ]


@dataclass(frozen=True)
class RateGyro:
    """A rate gyro on the cab: body angular rates [rad/s] about ``axes``.

    Parameters
    ----------
    axes : str
        Measured axes, some of ``"xyz"`` (roll, pitch, yaw rate).
    model : ChannelModel
        The part (default :data:`GYRO`).
    name : str
        Channel prefix: channels ``<name>_<axis>``.
    """

    axes: str = "xyz"
    model: ChannelModel = GYRO
    name: str = "gyro"

    def __post_init__(self) -> None:
        _axes("axes", self.axes)
        _model(self.model)

    def channels(self) -> list[Channel]:
        return [
            Channel(f"{self.name}_{a}", self.model, _body_rate(AXES.index(a))) for a in self.axes
        ]


@dataclass(frozen=True)
class StrokeSensor:
    """Stroke (height) sensors: each mount's extension [m] (positive: rebound).

    Parameters
    ----------
    mounts : sequence of str
        The mounts fitted (default all four).
    model : ChannelModel
        The part (default :data:`STROKE_SENSOR`).
    name : str
        Channel prefix: channels ``<name>_<mount>``.
    """

    mounts: tuple[str, ...] = MOUNT_NAMES
    model: ChannelModel = STROKE_SENSOR
    name: str = "stroke"

    def __post_init__(self) -> None:
        object.__setattr__(self, "mounts", _mounts(self.mounts))
        _model(self.model)

    def channels(self) -> list[Channel]:
        return [
            Channel(f"{self.name}_{m}", self.model, _mount_value("stroke", MOUNT_NAMES.index(m)))
            for m in self.mounts
        ]


@dataclass(frozen=True)
class FrameAccelerometer:
    """Vertical accelerometers on the frame at the mounts' frame points [m/s^2].

    Parameters
    ----------
    mounts : sequence of str
        The frame points fitted (default all four).
    model : ChannelModel
        The part (default :data:`FRAME_ACCELEROMETER`).
    name : str
        Channel prefix: channels ``<name>_<mount>``.
    """

    mounts: tuple[str, ...] = MOUNT_NAMES
    model: ChannelModel = FRAME_ACCELEROMETER
    name: str = "frame_acc"

    def __post_init__(self) -> None:
        object.__setattr__(self, "mounts", _mounts(self.mounts))
        _model(self.model)

    def channels(self) -> list[Channel]:
        return [
            Channel(
                f"{self.name}_{m}",
                self.model,
                _mount_value("frame_acceleration", MOUNT_NAMES.index(m)),
            )
            for m in self.mounts
        ]


SENSOR_KINDS = (Accelerometer, RateGyro, StrokeSensor, FrameAccelerometer)


# --------------------------------------------------------------------- true values
def _specific_force(point, axis: int):
    def truth(s, params: CabParams):
        r, gravity = point_position(point, params), params.gravity
        x, xdot = s.x, s.xdot
        R = rotation(x[3], x[4], x[5])
        omega, omega_dot = x[9:12], xdot[9:12]
        up = ca.DM([0.0, 0.0, gravity])
        a = R.T @ (xdot[6:9] + up) + ca.cross(omega_dot, r) + ca.cross(omega, ca.cross(omega, r))
        return a[axis] - (gravity if axis == 2 else 0.0)

    return truth


def _body_rate(axis: int):
    return lambda s, params: s.x[9 + axis]


def _mount_value(field_name: str, mount: int):
    return lambda s, params: getattr(s, field_name)[mount]


@dataclass(frozen=True)
class Channel:
    """One measured channel: its name, its part and its true value.

    Attributes
    ----------
    name : str
        The channel's name (``acc_mount_front_left_z``, ``gyro_x``, ``stroke_rear_left``).
    model : ChannelModel
        The part.
    truth : callable
        ``truth(sensors, params) -> SX``: the true value from the ideal
        :class:`~controllers.protocol.Sensors` of the cab ``params``.
    """

    name: str
    model: ChannelModel
    truth: Any = field(compare=False)


# ---------------------------------------------------------------------- random stream
_M1, _M2 = 4294967087.0, 4294944443.0
_A12, _A13N, _A21, _A23N = 1403580.0, 810728.0, 527612.0, 1370589.0
_NORM = 1.0 / (_M1 + 1.0)


def mrg32k3a(state, fmod=np.fmod, select=np.where):
    """One draw of L'Ecuyer's MRG32k3a: ``(uniform in (0, 1), next state)``.

    ``state`` holds the six seeds ``(s10, s11, s12, s20, s21, s22)``; ``fmod`` and
    ``select`` are numpy's (default) or CasADi's (``ca.fmod``, ``ca.if_else``): every
    product is below 2^53 and ``fmod`` is exact, so both give the same bits.
    """
    s10, s11, s12, s20, s21, s22 = (state[i] for i in range(6))
    p1 = fmod(_A12 * s11 - _A13N * s10, _M1)
    p1 = select(p1 < 0, p1 + _M1, p1)
    p2 = fmod(_A21 * s22 - _A23N * s20, _M2)
    p2 = select(p2 < 0, p2 + _M2, p2)
    u = select(p1 > p2, (p1 - p2) * _NORM, (p1 - p2 + _M1) * _NORM)
    return u, (s11, s12, p1, s21, s22, p2)


def _normals(state, n: int, lib):
    """``n`` standard normals (Box-Muller on pairs of uniforms) and the next state."""
    out = []
    while len(out) < n:
        u1, state = mrg32k3a(state, lib.fmod, lib.where)
        u2, state = mrg32k3a(state, lib.fmod, lib.where)
        radius, angle = lib.sqrt(-2.0 * lib.log(u1)), 2.0 * math.pi * u2
        out.extend((radius * lib.cos(angle), radius * lib.sin(angle)))
    return out[:n], state


def seed_state(seed: int, n_biases: int) -> tuple[np.ndarray, np.ndarray]:
    """``(stream state (6), n_biases standard normals for the channels' biases)`` from
    ``seed``."""
    words = np.random.SeedSequence(seed).generate_state(6, dtype=np.uint32).astype(float)
    state = np.concatenate([np.fmod(words[:3], _M1), np.fmod(words[3:], _M2)])
    state[0] = state[0] or 1.0  # neither component all zero
    state[3] = state[3] or 1.0
    return state, np.random.default_rng(seed).standard_normal(n_biases)


# ------------------------------------------------------------------------- the set
@dataclass(frozen=True)
class SensorSet:
    """The sensors a control law is given, and the seed of their noise and biases.

    Parameters
    ----------
    sensors : sequence
        :class:`Accelerometer`, :class:`RateGyro`, :class:`StrokeSensor`,
        :class:`FrameAccelerometer` objects; empty: the ideal set (the law reads the exact
        state, as without a sensor set).
    seed : int
        Seed of the noise stream and the channels' biases. Not part of the compiled code:
        runs of other seeds share one library.
    """

    sensors: tuple = ()
    seed: int = 0

    def __post_init__(self) -> None:
        if isinstance(self.sensors, str) or not isinstance(self.sensors, Sequence):
            raise TypeError(f"sensors = {self.sensors!r}: expected a sequence of sensors")
        object.__setattr__(self, "sensors", tuple(self.sensors))
        for s in self.sensors:
            if not isinstance(s, SENSOR_KINDS):
                raise TypeError(
                    f"sensors: {s!r} is not a sensor "
                    f"({', '.join(k.__name__ for k in SENSOR_KINDS)})"
                )
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ParameterError(f"seed = {self.seed!r}: expected a whole number >= 0")

    @classmethod
    def ideal(cls) -> SensorSet:
        """No sensors: a law reads the exact state (the run equals one without a set)."""
        return cls(())

    @classmethod
    def default(cls, seed: int = 0) -> SensorSet:
        """A production cab's set: a vertical accelerometer over each mount, a three-axis
        rate gyro, a stroke sensor per mount (data-sheet parts, module docstring)."""
        cab = tuple(Accelerometer(f"mount_{m}", "z") for m in MOUNT_NAMES)
        return cls((*cab, RateGyro(), StrokeSensor()), seed=seed)

    @property
    def is_ideal(self) -> bool:
        """Whether this is the ideal set (no sensors)."""
        return not self.sensors

    def with_seed(self, seed: int) -> SensorSet:
        """The same sensors with another seed."""
        return replace(self, seed=seed)

    def for_analysis(self) -> SensorSet:
        """The same sensors without noise and quantisation: what a stability analysis of
        the loop runs on. The noise is a forcing, not a dynamics of the loop; the
        resolution's staircase makes two runs a perturbation apart read values one step
        apart, which a perturbed pair takes for growth (a spurious positive exponent).
        Bandwidth, sampling, latency, offsets and full scale stay."""
        quiet = {"noise_density": None, "noise_rms": None, "resolution": None}
        return replace(
            self, sensors=tuple(replace(s, model=replace(s.model, **quiet)) for s in self.sensors)
        )

    def structure_key(self) -> str:
        """The sensors, without the seed (which only sets the initial state)."""
        return repr(self.sensors)

    def channels(self) -> list[Channel]:
        """Every channel of the set, in order; names must be distinct."""
        out = [c for s in self.sensors for c in s.channels()]
        names = [c.name for c in out]
        twice = sorted({n for n in names if names.count(n) > 1})
        if twice:
            raise ParameterError(f"sensors: channels {twice} given twice; name the sensors apart")
        return out

    def channel_names(self) -> tuple[str, ...]:
        """The channels' names, in order."""
        return tuple(c.name for c in self.channels())

    # ---------------------------------------------------------------- the chain's state
    def _plan(self, period: float) -> dict:
        channels = self.channels()
        models = [c.model for c in channels]
        delays = np.array([m.delay_steps(period) for m in models])
        return {
            "channels": channels,
            "n": len(channels),
            "depth": math.ceil(delays.max() - 1e-12) if channels else 0,
            "delay": delays,
            "alpha": np.array([m.smoothing(period) for m in models]),
            "sigma": np.array([m.noise_std() for m in models]),
            "hold": np.array([m.hold_steps(period) for m in models]),
            "lsb": [m.resolution for m in models],
            "full": [m.full_scale for m in models],
        }

    def state_sizes(self, period: float) -> dict[str, int]:
        """The chain's state by name: the stream (6), per channel its bias, filter, held
        sample and hold counter, and the delay line (``depth`` past samples per channel)."""
        plan = self._plan(period)
        n, depth = plan["n"], plan["depth"]
        sizes = {"rng": 6, "bias": n, "filtered": n, "held": n, "count": n}
        if depth:
            sizes["past"] = n * depth
        return sizes

    def initial_state(self, period: float) -> dict[str, Any]:
        """The chain's state at t = 0: the stream from the seed, the biases drawn from it,
        the filters and held samples at the true value of the design pose (zero)."""
        plan = self._plan(period)
        n = plan["n"]
        rng, normal = seed_state(self.seed, n)
        bias = np.array([c.model.bias_std for c in plan["channels"]]) * normal
        state = {
            "rng": rng,
            "bias": bias,
            "filtered": bias.copy(),
            "held": bias.copy(),
            "count": np.zeros(n),
        }
        if plan["depth"]:
            state["past"] = np.tile(bias, plan["depth"])
        return state

    # ---------------------------------------------------------------- one step, twice
    @staticmethod
    def _chain(plan, state, true_values, normals, lib):
        """The chain of one control step (module docstring) on CasADi or numpy vectors
        (``lib``: :data:`_CASADI` or :data:`_NUMPY`)."""
        n, depth = plan["n"], plan["depth"]
        c = lib.const
        v = true_values + state["bias"]
        filtered = v + c(1 - plan["alpha"]) * (state["filtered"] - v)  # exactly v without
        sample = filtered + c(plan["sigma"]) * normals
        held = lib.where(state["count"] < 0.5, sample, state["held"])
        count = state["count"] + 1
        count = lib.where(count >= c(plan["hold"]), 0 * count, count)
        history = [held] + [state["past"][j * n : (j + 1) * n] for j in range(depth)]
        out = []
        for i in range(n):
            d0 = math.floor(plan["delay"][i] + 1e-12)
            beta = plan["delay"][i] - d0
            value = history[d0][i]
            if beta > 1e-12:
                value = (1 - beta) * value + beta * history[d0 + 1][i]
            full, lsb = plan["full"][i], plan["lsb"][i]
            if full is not None:
                value = lib.fmin(lib.fmax(value, -full), full)
            if lsb is not None:
                value = lsb * lib.floor(value / lsb + 0.5)
            out.append(value)
        state_next = {"bias": state["bias"], "filtered": filtered, "held": held, "count": count}
        if depth:
            state_next["past"] = lib.stack(history[:depth])
        return out, state_next

    def symbolic_step(self, state: Mapping, sensors, params: CabParams, period: float):
        """``(measured {name: SX}, next state {name: SX})`` of one control step on the ideal
        ``sensors`` (:class:`~controllers.protocol.Sensors`) and the chain's ``state``."""
        plan = self._plan(period)
        true_values = ca.vertcat(*(ch.truth(sensors, params) for ch in plan["channels"]))
        rng = state["rng"]
        normals, rng_next = _normals([rng[i] for i in range(6)], plan["n"], _CASADI)
        out, state_next = self._chain(plan, state, true_values, ca.vertcat(*normals), _CASADI)
        state_next["rng"] = ca.vertcat(*rng_next)
        measured = {ch.name: out[i] for i, ch in enumerate(plan["channels"])}
        return measured, state_next

    def reference(self, true_values, period: float) -> np.ndarray:
        """The measured channels, (steps, channels), from their true values at the control
        steps, (steps, channels), computed in numpy: the compiled chain's twin."""
        plan = self._plan(period)
        true_values = np.atleast_2d(np.asarray(true_values, dtype=float))
        if true_values.shape[1] != plan["n"]:
            raise ParameterError(
                f"true_values: {true_values.shape[1]} columns, expected one per channel "
                f"({plan['n']})"
            )
        state = {k: np.array(v, dtype=float) for k, v in self.initial_state(period).items()}
        rng = list(state.pop("rng"))
        out = np.empty_like(true_values)
        for j, v in enumerate(true_values):
            normals, rng = _normals(rng, plan["n"], _NUMPY)
            out[j], state = self._chain(plan, state, v, np.array(normals), _NUMPY)
        return out


@dataclass(frozen=True)
class _Ops:
    """The operations the chain and the stream take, CasADi's or numpy's."""

    const: Any
    where: Any
    floor: Any
    fmin: Any
    fmax: Any
    fmod: Any
    log: Any
    sqrt: Any
    cos: Any
    sin: Any
    stack: Any


_CASADI = _Ops(
    lambda a: ca.DM(np.asarray(a, dtype=float)),
    ca.if_else,
    ca.floor,
    ca.fmin,
    ca.fmax,
    ca.fmod,
    ca.log,
    ca.sqrt,
    ca.cos,
    ca.sin,
    lambda parts: ca.vertcat(*parts),
)
_NUMPY = _Ops(
    lambda a: np.asarray(a, dtype=float),
    np.where,
    np.floor,
    np.minimum,
    np.maximum,
    np.fmod,
    np.log,
    np.sqrt,
    np.cos,
    np.sin,
    np.concatenate,
)


#: The named sensor sets of the command line (``--sensors default:seed=3``).
SENSOR_SETS = {"ideal": SensorSet.ideal, "default": SensorSet.default}


def parse_sensors(spec: str) -> SensorSet:
    """A named sensor set, ``NAME`` or ``NAME:seed=N`` (:data:`SENSOR_SETS`: ``ideal``,
    ``default``), as the command line's ``--sensors`` takes it.

    Raises
    ------
    ParameterError
        An unknown name, an option other than ``seed``, a seed that is not a whole number.
    """
    if not isinstance(spec, str):
        raise TypeError(f"sensors = {spec!r}: expected a spec string such as 'default:seed=3'")
    name, _, options = spec.strip().partition(":")
    if name not in SENSOR_SETS:
        raise ParameterError(
            f"sensors = {spec!r}: unknown set {name!r}; sets are {', '.join(SENSOR_SETS)}"
        )
    seed = None
    for item in filter(None, (o.strip() for o in options.split(","))):
        key, eq, value = item.partition("=")
        if key.strip() != "seed" or not eq:
            raise ParameterError(f"sensors = {spec!r}: {item!r}: the only option is seed=N")
        if seed is not None:
            raise ParameterError(f"sensors = {spec!r}: seed given twice")
        try:
            seed = int(value)
        except ValueError:
            raise ParameterError(
                f"sensors = {spec!r}: seed = {value!r}: expected a whole number >= 0"
            ) from None
    if name == "ideal":
        if options.strip():
            raise ParameterError(f"sensors = {spec!r}: the ideal set has no noise to seed")
        return SensorSet.ideal()
    return SensorSet.default(seed=0 if seed is None else seed)
