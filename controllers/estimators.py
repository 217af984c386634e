"""State estimators, and any control law run on the estimate made from a sensor set.

A law reads :class:`~controllers.protocol.Sensors`. Given a
:class:`~controllers.sensing.SensorSet`, :func:`on_sensors` wraps it in :class:`OnSensors`,
an ordinary control law whose step is, every control period,

1. the sensor chain (:mod:`controllers.sensing`): the measured channels from the true state;
2. an estimator: the estimate of what the law reads, from the measured channels and the
   damping the valves were told to apply (the controller knows it);
3. the law's own step on the estimate.

The sensor chain's, the estimator's and the law's states are all in the wrapper's state, so
the whole loop is one compiled step, as for a law on the ideal state.

Two estimators:

* :class:`BandLimitedEstimator` -- the production skyhook estimator: each mount's absolute
  velocity from its accelerometer by band-limited integration ``s / (s + w_c)^2`` (a
  high-pass that removes the bias, then a leaky integrator), the stroke rate by a
  filtered derivative ``w_d s / (s + w_d)`` of the stroke sensor, the frame velocity as their
  difference. It gives the mount signals only (no ``x``).
* :class:`KalmanEstimator` -- a steady-state Kalman filter designed on the linear cab
  (:func:`cabctl.linear.plant.damper_plant`) at the control period with python-control's
  ``dlqe``: the cab's 12 states, the frame's vertical motion at the four frame points as a
  second-order random process (the disturbance the filter estimates) and a random-walk bias
  per accelerometer and gyro channel. The known input is the force of the damping beyond
  the design rate, ``-(k - k_0) s'``. It gives everything a law reads (``x``, ``xdot``
  from the nonlinear model at the estimate, the frame motion, the mount signals).

:func:`default_estimator` picks the band-limited one for a law that declares it reads the
mount signals only (``needs``), the Kalman filter otherwise.
"""

from __future__ import annotations

import dataclasses
import math
from abc import ABC, abstractmethod
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any, ClassVar

import casadi as ca
import numpy as np

from cabctl.cab.params import CabParams
from cabctl.core.errors import ParameterError
from cabctl.core.signals import MOUNT_NAMES, SENSORS
from cabctl.core.validation import check_number
from cabctl.excitation.base import wheelbase
from cabctl.excitation.road import (
    DEFAULT_TRACK_M,
    MIN_SPATIAL_FREQUENCY,
    REFERENCE_SPATIAL_FREQUENCY,
    ROAD_CLASSES,
    track_weights,
)
from cabctl.linear.plant import PLANT_OUTPUTS, held_input_discretization, plant_matrices
from cabctl.model.nonlinear import CabModel
from controllers.protocol import (
    ControlLaw,
    Estimate,
    Sensors,
    Step,
    Unusable,
    describe,
    nested_step,
)
from controllers.sensing import SensorSet

__all__ = [
    "ESTIMATORS",
    "BandLimitedEstimator",
    "Estimator",
    "KalmanEstimator",
    "NoEstimator",
    "OnSensors",
    "default_estimator",
    "on_sensors",
]

#: The Sensors fields made from the mount signals alone.
MOUNT_FIELDS = (*SENSORS, "k_applied", "time")
#: Every field of :class:`~controllers.protocol.Sensors`.
ALL_FIELDS = tuple(f.name for f in dataclasses.fields(Sensors))
#: The default control period a wrapper is built for [s] (:class:`cabctl.RunSettings`'s).
DEFAULT_PERIOD = 5e-3
#: ``z_c`` of the fit ``1 - gamma(z) ~ z^2 / (z^2 + z_c^2)`` of the isotropic coherence
#: ``gamma(z) = z K_1(z)``, ``z = 2 pi n b`` (waviness 2): within 0.035 for every ``z`` [-].
COHERENCE_CORNER = 1.2
#: The speed a :class:`KalmanEstimator` without one is designed for where the run's
#: excitation has no speed [m/s] (60 km/h).
DEFAULT_DESIGN_SPEED = 60 / 3.6


# ------------------------------------------------------------------------- protocol
@dataclass(frozen=True)
class Estimator(ABC):
    """What an estimator gives (``provides``, Sensors fields) and its step."""

    provides: ClassVar[tuple[str, ...]] = ()

    @abstractmethod
    def state_sizes(self, sensors: SensorSet, period: float = DEFAULT_PERIOD) -> dict[str, int]:
        """Its state by name and size, for the control period ``period`` [s]."""

    def initial_state(
        self, sensors: SensorSet, params: CabParams, period: float = DEFAULT_PERIOD
    ) -> dict[str, Any]:
        """Its state at t = 0 (zeros: the design pose)."""
        sizes = self.state_sizes(sensors, period)
        return {n: np.zeros(k) if k > 1 else 0.0 for n, k in sizes.items()}

    @abstractmethod
    def symbolic_step(
        self,
        state,
        measured: Mapping,
        sensors: Sensors,
        sensor_set: SensorSet,
        params: CabParams,
        period: float,
    ) -> tuple[dict, dict]:
        """``(estimate {field: SX}, next state {name: SX})`` of one control step from the
        ``measured`` channels of ``sensor_set``; of the true ``sensors`` it may read only
        ``k_applied`` and ``time`` (what the controller knows)."""

    def for_excitation(self, excitation) -> Estimator:
        """The estimator for a run on ``excitation`` (what a filter scheduled on the run's
        conditions, such as the vehicle speed, is designed for); itself by default."""
        return self


def _channel(measured: Mapping, name: str, who: str):
    try:
        return measured[name]
    except KeyError:
        raise ParameterError(
            f"{who} needs the channel {name!r}; the sensor set has {', '.join(measured)}"
        ) from None


# ------------------------------------------------------------------ band-limited
@dataclass(frozen=True)
class BandLimitedEstimator(Estimator):
    """Mount signals from an accelerometer over each mount and a stroke sensor per mount.

    Parameters
    ----------
    corner_hz : float
        Corner of the band-limited integration ``s / (s + w_c)^2`` [Hz]: below it, the
        velocity estimate rolls off (and a bias is removed); at ``10 w_c`` its phase error is
        11 deg, at ``30 w_c`` 4 deg.
    derivative_hz : float
        Bandwidth of the stroke's filtered derivative [Hz].
    accelerometer : str
        The channel name of each mount's vertical accelerometer, ``{mount}`` replaced.
    stroke : str
        The channel name of each mount's stroke sensor.
    """

    corner_hz: float = 0.03
    derivative_hz: float = 20.0
    accelerometer: str = "acc_mount_{mount}_z"
    stroke: str = "stroke_{mount}"
    provides: ClassVar[tuple[str, ...]] = MOUNT_FIELDS

    def __post_init__(self) -> None:
        check_number("corner_hz", self.corner_hz, "Hz", positive=True)
        check_number("derivative_hz", self.derivative_hz, "Hz", positive=True)

    def state_sizes(self, sensors: SensorSet, period: float = DEFAULT_PERIOD) -> dict[str, int]:
        return {"high_pass": 4, "velocity": 4, "derivative": 4}

    def filters(self, period: float) -> dict[str, np.ndarray]:
        """The filters at ``period`` [s] (held input): ``integrate`` (A_d, B_d) of the states
        ``(w, v)``, ``w' = -w_c w + a``, ``v' = -w_c v + a - w_c w``; ``derivative`` of
        ``q' = -w_d q + s``, the rate ``w_d (s - w_d q)``."""
        wc, wd = 2 * math.pi * self.corner_hz, 2 * math.pi * self.derivative_hz
        Ai, Bi = held_input_discretization(
            np.array([[-wc, 0.0], [-wc, -wc]]), np.array([[1.0], [1.0]]), period
        )
        Ad, Bd = held_input_discretization(np.array([[-wd]]), np.array([[1.0]]), period)
        return {"integrate": (Ai, Bi), "derivative": (Ad, Bd)}

    def symbolic_step(self, state, measured, sensors, sensor_set, params, period):
        who = type(self).__name__
        a = ca.vertcat(
            *(_channel(measured, self.accelerometer.format(mount=m), who) for m in MOUNT_NAMES)
        )
        s = ca.vertcat(*(_channel(measured, self.stroke.format(mount=m), who) for m in MOUNT_NAMES))
        f = self.filters(period)
        (Ai, Bi), (Ad, Bd) = f["integrate"], f["derivative"]
        wc, wd = 2 * math.pi * self.corner_hz, 2 * math.pi * self.derivative_hz
        w, v, q = state["high_pass"], state["velocity"], state["derivative"]
        # the estimate at this step from the states and the new sample (output equations)
        high = a - wc * w
        rate = wd * (s - wd * q)
        estimate = {
            "stroke": s,
            "stroke_rate": rate,
            "mount_velocity": v,
            "mount_acceleration": high,
            "frame_velocity": v - rate,
        }
        nxt = {
            "high_pass": Ai[0, 0] * w + Ai[0, 1] * v + Bi[0, 0] * a,
            "velocity": Ai[1, 0] * w + Ai[1, 1] * v + Bi[1, 0] * a,
            "derivative": Ad[0, 0] * q + Bd[0, 0] * s,
        }
        return estimate, nxt


# ------------------------------------------------------------------------- Kalman
#: The frame models :class:`KalmanEstimator` offers (its ``frame_model`` field).
FRAME_MODELS = ("tracks", "points")


@dataclass(frozen=True)
class KalmanEstimator(Estimator):
    """A steady-state Kalman filter on the linear cab (module docstring).

    The frame's disturbance model is the road under it, as :class:`cabctl.RoadExcitation`
    makes it. An ISO 8608 road of waviness 2 has a flat velocity spectrum, two-sided
    intensity ``q = 2 pi^2 G_d(n_0) n_0^2 V`` per track, made stationary below the road's
    long-wave end ``eps = 2 pi 0.011 V`` [rad/s]; the frame follows it through the primary
    suspension ``(2 zeta w s + w^2) / (s^2 + 2 zeta w s + w^2)``.

    ``frame_model="tracks"`` (default) is the road as it is made: two wheel tracks, written
    as their common part ``c = (L + R) / 2`` and their difference ``d = (L - R) / 2``. The
    isotropic coherence ``gamma`` of tracks ``b`` apart gives ``c`` the velocity spectrum
    ``q (1 + gamma) / 2`` and ``d`` ``q (1 - gamma) / 2``; with ``1 - gamma(z)`` fitted by
    ``z^2 / (z^2 + z_c^2)`` (``z = 2 pi n b``, ``z_c`` = :data:`COHERENCE_CORNER`, within
    0.03 of ``1 - z K_1(z)`` everywhere) that is a first-order lag-lead on ``c``'s white
    velocity and a first-order low-pass of ``d``'s height, both with the corner
    ``w_d = z_c V / b`` [rad/s]. The frame point of a mount at ``y`` moves
    ``c + (w_L - w_R) d`` (:func:`cabctl.excitation.track_weights`); the rear mounts see
    the front frame motion ``wheelbase / V`` later (a delay line of the front frame's
    states, one per control period, read by linear interpolation). The filter's state: the
    cab (12), the front frame's ``(c, c', d, d')`` (4), the road (3), the model error (6),
    the delay line (4 per period of the delay) and the biases.

    ``frame_model="points"`` treats the four frame points as independent roads, each with
    the full intensity ``q`` (the model before the tracks one; kept for comparison).

    Parameters
    ----------
    damping : float or array of 4, optional
        The design rate ``k_0`` of the filter's linear cab [N s/m] (default the cab's
        passive damping); the force of the damping beyond it is the filter's known input.
    road_class : str
        The ISO 8608 class the filter expects (``"A"`` .. ``"H"``).
    speed : float or None
        The vehicle speed the filter is designed for [m/s]. None (default): the speed of
        the road or bump the run drives (:meth:`for_excitation`, as a production filter is
        scheduled on the vehicle speed it reads from the bus), and
        :data:`DEFAULT_DESIGN_SPEED` where the excitation has no speed (a sine).
    chassis_hz : float
        The frame's natural frequency on the primary suspension [Hz].
    chassis_damping : float
        Its damping ratio [-].
    model_error : float
        RMS of the cab accelerations the linear cab leaves out (the progressive springs,
        the stops, the damping beyond its known part) [m/s^2]; the angular ones divided by
        the radii of gyration. A state per coordinate, a first-order random process; the
        accelerometers read it, so the filter tracks it.
    model_error_hz : float
        Its bandwidth [Hz].
    bias_drift : float
        Random walk of each accelerometer's and gyro's bias [unit/s/sqrt(Hz)]: not the
        sensors' drift (far smaller) but the filter's memory of the bias, and so how fast
        it learns the offset a drive starts with.
    stroke_bias_drift : float
        The same for each stroke sensor's offset (tracks model) [m/s/sqrt(Hz)].
    frame_model : str
        ``"tracks"`` or ``"points"`` (above).
    track : float
        Wheel-track spacing ``b`` of the tracks model [m].
    max_delay : float
        The longest front-to-rear delay the tracks model's delay line holds [s]: the
        mount spacing over the speed must not exceed it (0.17 s: 1.8 m at 38 km/h and
        faster); its length is ``max_delay / period + 2`` periods.
    """

    damping: Any = None
    road_class: str = "C"
    speed: float | None = None
    chassis_hz: float = 1.8
    chassis_damping: float = 0.25
    model_error: float = 0.3
    model_error_hz: float = 5.0
    bias_drift: float = 2e-3
    stroke_bias_drift: float = 3e-3
    frame_model: str = "tracks"
    track: float = DEFAULT_TRACK_M
    max_delay: float = 0.17
    provides: ClassVar[tuple[str, ...]] = ALL_FIELDS

    def __post_init__(self) -> None:
        if self.damping is not None and np.ndim(self.damping) > 0:
            object.__setattr__(self, "damping", tuple(float(v) for v in self.damping))
        if self.road_class not in ROAD_CLASSES:
            raise ParameterError(
                f"road_class = {self.road_class!r}: expected one of {', '.join(ROAD_CLASSES)}"
            )
        if self.frame_model not in FRAME_MODELS:
            raise ParameterError(
                f"frame_model = {self.frame_model!r}: expected one of {', '.join(FRAME_MODELS)}"
            )
        if self.speed is not None:
            check_number("speed", self.speed, "m/s", positive=True)
        check_number("chassis_hz", self.chassis_hz, "Hz", positive=True)
        check_number("chassis_damping", self.chassis_damping, "-", positive=True)
        check_number("model_error", self.model_error, "m/s^2", positive=True)
        check_number("model_error_hz", self.model_error_hz, "Hz", positive=True)
        check_number("bias_drift", self.bias_drift, "unit/s/sqrt(Hz)", nonnegative=True)
        check_number("stroke_bias_drift", self.stroke_bias_drift, "m/s/sqrt(Hz)", nonnegative=True)
        check_number("track", self.track, "m", positive=True)
        check_number("max_delay", self.max_delay, "s", positive=True)

    @property
    def design_speed(self) -> float:
        """The speed the filter is designed for [m/s]: ``speed``, else the default."""
        return DEFAULT_DESIGN_SPEED if self.speed is None else float(self.speed)

    def for_excitation(self, excitation) -> KalmanEstimator:
        """This filter with ``speed`` set from ``excitation`` (its ``speed_m_s``) where
        ``speed`` is None; itself otherwise."""
        v = getattr(excitation, "speed_m_s", None)
        return self if self.speed is not None or v is None else replace(self, speed=float(v))

    def _biased(self, sensors: SensorSet) -> list[int]:
        """The channels with a bias state: accelerometers and gyros (m/s^2, rad/s), and for
        the tracks model the stroke sensors too (m): their offsets are not frame heights
        there, since the frame points move together."""
        every = self.frame_model == "tracks"
        return [i for i, c in enumerate(sensors.channels()) if every or c.model.unit != "m"]

    def _delay_taps(self, period: float) -> int:
        """The delay line's length [control periods] (tracks model; 0 for points)."""
        if self.frame_model == "points":
            return 0
        return math.floor(self.max_delay / period + 1e-9) + 2

    def state_sizes(self, sensors: SensorSet, period: float = DEFAULT_PERIOD) -> dict[str, int]:
        n_frame = 12 if self.frame_model == "points" else 7 + 4 * self._delay_taps(period)
        return {"prior": 18 + n_frame + len(self._biased(sensors))}

    def _frame_model(self, params: CabParams, period: float) -> dict:
        """The frame and road part of the filter: the continuous block ``A`` (n_f, n_f) on
        its own states, its noise ``G`` (n_f, noises) of intensities ``q`` (noises), and the
        frame point maps on the whole frame part (its own states and the delay line):
        ``Tz``, ``Tv``, ``Ta`` (4 each: height [m], velocity [m/s], acceleration [m/s^2]
        at the four frame points, read at the step), ``Tz_hold``, ``Tv_hold`` (the same
        half a period later: what the cab's held input is over the step), and ``taps``."""
        w, zeta = 2 * math.pi * self.chassis_hz, self.chassis_damping
        eps = 2 * math.pi * MIN_SPATIAL_FREQUENCY * self.design_speed
        n0 = REFERENCE_SPATIAL_FREQUENCY
        q = 2 * math.pi**2 * ROAD_CLASSES[self.road_class] * n0**2 * self.design_speed
        if self.frame_model == "points":  # z (4), v (4), road height (4)
            I4 = np.eye(4)
            A = np.zeros((12, 12))
            A[0:4, 4:8] = I4
            A[4:8, 0:4] = -(w**2) * I4
            A[4:8, 4:8] = -2 * zeta * w * I4
            A[4:8, 8:12] = (w**2 - 2 * zeta * w * eps) * I4
            A[8:12, 8:12] = -eps * I4
            G = np.zeros((12, 4))
            G[8:12], G[4:8] = I4, 2 * zeta * w * I4
            Tz, Tv = np.hstack([I4, 0 * I4, 0 * I4]), np.hstack([0 * I4, I4, 0 * I4])
            Ta = w**2 * (np.hstack([0 * I4, 0 * I4, I4]) - Tz) - 2 * zeta * w * Tv
            Ta[:, 8:12] -= 2 * zeta * w * eps * I4
            return dict(A=A, G=G, q=np.full(4, q), Tz=Tz, Tv=Tv, Ta=Ta, Tz_hold=Tz, Tv_hold=Tv)
        # tracks: front (zc, vc, zd, vd), road (r_c, m_c, r_d), then the delay line
        wd = COHERENCE_CORNER * self.design_speed / self.track
        h = 1 / math.sqrt(2)
        A = np.zeros((7, 7))
        G = np.zeros((7, 2))  # white road velocity of c (q) and d (q / 2)
        rho_c, rho_d = np.zeros(7), np.zeros(7)  # the road velocities' state parts
        rho_c[5], rho_c[4] = 1 - h, -eps
        rho_d[6] = -wd
        A[4] = rho_c  # r_c' = h n_c + (1 - h) m_c - eps r_c
        A[5, 5] = -wd  # m_c' = -w_d m_c + w_d n_c
        A[6] = rho_d  # r_d' = -w_d r_d + n_d
        G[4, 0], G[5, 0], G[6, 1] = h, wd, 1.0
        for z, v, r, rho in ((0, 1, 4, rho_c), (2, 3, 6, rho_d)):
            A[z, v] = 1.0
            A[v, z], A[v, v] = -(w**2), -2 * zeta * w
            A[v, r] += w**2
            A[v] += 2 * zeta * w * rho
        G[1, 0] = 2 * zeta * w * h
        G[3, 1] = 2 * zeta * w
        accel = A[[1, 3]]  # (c'', d'') from the states, the white part left out
        taps = self._delay_taps(period)
        n = 7 + 4 * taps
        weights = track_weights(params.positions[:, 1], self.track)
        split = weights[:, 0] - weights[:, 1]  # the frame point: c + split d
        delay = wheelbase(params) / self.design_speed / period
        if delay > self.max_delay / period + 1e-9:
            raise ParameterError(
                f"max_delay = {self.max_delay!r} [s]: the rear mounts see the front frame "
                f"{delay * period:.4g} s later at speed = {self.design_speed:g} m/s; raise "
                "max_delay"
            )

        def tap(d: float, j_of: int) -> np.ndarray:
            """Front state ``j_of`` (0..3) ``d`` periods ago, on the frame part."""
            row = np.zeros(n)
            j0 = math.floor(d + 1e-12)
            beta = d - j0
            for j, wgt in ((j0, 1 - beta), (j0 + 1, beta)):
                if wgt:
                    row[j_of if j == 0 else 7 + 4 * (j - 1) + j_of] += wgt
            return row

        def maps(d: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            Tz, Tv, Ta = np.zeros((4, n)), np.zeros((4, n)), np.zeros((4, n))
            for i in range(4):
                if i < 2:  # the front axle: the states
                    Tz[i, [0, 2]] = 1, split[i]
                    Tv[i, [1, 3]] = 1, split[i]
                    Ta[i, :7] = accel[0] + split[i] * accel[1]
                else:
                    Tz[i] = tap(d, 0) + split[i] * tap(d, 2)
                    Tv[i] = tap(d, 1) + split[i] * tap(d, 3)
                    Ta[i] = (
                        tap(d - 0.5, 1)
                        - tap(d + 0.5, 1)
                        + split[i] * (tap(d - 0.5, 3) - tap(d + 0.5, 3))
                    ) / period
            return Tz, Tv, Ta

        Tz, Tv, Ta = maps(delay)
        Tz_hold, Tv_hold, _ = maps(delay - 0.5)
        return dict(
            A=A,
            G=G,
            q=np.array([q, q / 2]),
            Tz=Tz,
            Tv=Tv,
            Ta=Ta,
            Tz_hold=Tz_hold,
            Tv_hold=Tv_hold,
            taps=taps,
        )

    def design(self, sensors: SensorSet, params: CabParams, period: float) -> dict:
        """The filter at ``period`` [s]: ``A`` (A_d), ``B`` (force input), ``C``, ``D``,
        ``Q``, ``R`` (the noise covariances), ``M`` (the correction gain), ``L``
        (python-control's predictor gain), ``P`` (the prior covariance), ``S`` (the
        stroke rates on the state), ``Tz``, ``Tv``, ``Ta`` (the frame points' height,
        velocity and acceleration on the state), ``k0``, the channel names and the biased
        channels. The state: the cab (12), the frame model's (:meth:`_frame_model`:
        its continuous states, then the delay line), the model error (6), the biases."""
        import control

        k0 = np.asarray(params.damping if self.damping is None else self.damping, float)
        k0 = np.broadcast_to(k0, (4,))
        plant = plant_matrices(params, k0)
        channels = sensors.channels()
        biased = self._biased(sensors)
        n_b = len(biased)
        fm = self._frame_model(params, period)
        n_fc = fm["A"].shape[0]  # the frame model's continuous states
        n_f = fm["Tz"].shape[1]  # and with the delay line
        F = slice(12, 12 + n_fc)
        W = slice(12 + n_fc, 18 + n_fc)  # the model error
        n_c = 18 + n_fc  # the continuous block
        D0 = 18 + n_fc  # the delay line
        n = 18 + n_f + n_b
        frame_part = np.r_[12 : 12 + n_fc, D0 : D0 + n_f - n_fc]  # columns of Tz etc.

        def on_state(T: np.ndarray) -> np.ndarray:
            out = np.zeros((T.shape[0], n))
            out[:, frame_part] = T
            return out

        Tz, Tv, Ta = on_state(fm["Tz"]), on_state(fm["Tv"]), on_state(fm["Ta"])
        Tz_hold, Tv_hold = on_state(fm["Tz_hold"]), on_state(fm["Tv_hold"])
        beta = 2 * math.pi * self.model_error_hz
        up = [3 * i + 2 for i in range(4)]  # the frame's vertical inputs
        B_z = plant["B"][:, 4:][:, up]
        B_v = plant["B"][:, 4:][:, [12 + i for i in up]]
        # the continuous block: the cab, the frame model, the model error; the frame inputs
        # that come from the delay line are a held input over the step
        Ac = np.zeros((n_c, n_c))
        Ac[:12, :12] = plant["A"]
        Ac[F, F] = fm["A"]
        Ac[6:12, W] = np.eye(6)  # the model error: accelerations the linear cab leaves out
        Ac[W, W] = -beta * np.eye(6)
        hold = B_z @ Tz_hold + B_v @ Tv_hold  # (12, n): the cab's frame input
        own = np.zeros((n, n))
        own[:12] = hold
        Ac[:12, 12:n_c] += own[:12, 12:n_c]  # the frame model's own states: continuous
        B_held = np.zeros((n_c, n))
        B_held[:12, n_c:] = own[:12, n_c:]  # the delay line's: held over the step
        Bc = np.zeros((n_c, 4 + n))
        Bc[:12, :4] = plant["B"][:, :4]
        Bc[:, 4:] = B_held
        G = np.zeros((n_c, fm["G"].shape[1]))
        G[F] = fm["G"]
        Qc = np.zeros((n_c, n_c))
        Qc[:, :] = G @ np.diag(fm["q"]) @ G.T
        radii = np.sqrt(np.diag(params.inertia_matrix) / params.mass)
        cab = np.concatenate([np.ones(3), 1 / radii]) * self.model_error
        Qc[W, W] = 2 * beta * np.diag(cab**2)
        Ac_d, Bc_d = held_input_discretization(Ac, Bc, period)
        Ad = np.zeros((n, n))
        Ad[:n_c, :n_c] = Ac_d
        Ad[:n_c] += Bc_d[:, 4:]
        taps = fm.get("taps", 0)
        if taps:  # the delay line: the front frame (zc, vc, zd, vd) one period on
            Ad[D0 : D0 + 4, 12:16] = np.eye(4)
            for j in range(1, taps):
                Ad[D0 + 4 * j : D0 + 4 * j + 4, D0 + 4 * (j - 1) : D0 + 4 * j] = np.eye(4)
        Ad[n - n_b :, n - n_b :] = np.eye(n_b)
        Bd = np.zeros((n, 4))
        Bd[:n_c] = Bc_d[:, :4]
        Qd = np.zeros((n, n))
        Qd[:n_c, :n_c] = _van_loan(Ac, Qc, period)
        drift = [
            self.stroke_bias_drift if channels[i].model.unit == "m" else self.bias_drift
            for i in biased
        ]
        Qd[n - n_b :, n - n_b :] = np.diag(np.square(drift)) * period
        # the channels, linearized on the nonlinear model at the design pose
        C_x, C_z, C_v, C_a, D, H_rates = _linear_channels(
            channels, params, k0, CabModel(params), plant
        )
        Cn = np.zeros((len(channels), n))
        Cn[:, :12] = C_x
        Cn += C_z @ Tz + C_v @ Tv + C_a @ Ta
        Cn[:, W] = H_rates  # an accelerometer reads the model error too
        for j, i in enumerate(biased):
            Cn[i, n - n_b + j] = 1.0
        R = np.diag(
            [
                c.model.noise_std() ** 2 + (c.model.resolution or 0.0) ** 2 / 12 + 1e-18
                for c in channels
            ]
        )
        L, P, _ = control.dlqe(Ad, np.eye(n), Cn, Qd, R)
        M = P @ Cn.T @ np.linalg.inv(Cn @ P @ Cn.T + R)
        rate_x, rate_v = _stroke_rate_map(params, k0)
        S = np.zeros((4, n))
        S[:, :12] = rate_x
        S += rate_v @ Tv
        return {
            "A": Ad,
            "B": Bd,
            "C": Cn,
            "D": D,
            "M": M,
            "L": np.asarray(L),
            "P": P,
            "Q": Qd,
            "R": R,
            "S": S,
            "Tz": Tz,
            "Tv": Tv,
            "Ta": Ta,
            "k0": k0,
            "channels": [c.name for c in channels],
            "biased": biased,
        }

    def symbolic_step(self, state, measured, sensors, sensor_set, params, period):
        f = self.design(sensor_set, params, period)
        y = ca.vertcat(*(_channel(measured, name, type(self).__name__) for name in f["channels"]))
        k = sensors.k_applied
        S, C, D = ca.DM(f["S"]), ca.DM(f["C"]), ca.DM(f["D"])

        def force(xa):  # the known input: the damping beyond k0 on the estimated stroke rate
            return -(k - ca.DM(f["k0"])) * (S @ xa)

        prior = state["prior"]
        innovation = y - C @ prior - D @ force(prior)
        post = prior + ca.DM(f["M"]) @ innovation
        nxt = {"prior": ca.DM(f["A"]) @ post + ca.DM(f["B"]) @ force(post)}
        x = post[:12]
        zf, vf = ca.DM(f["Tz"]) @ post, ca.DM(f["Tv"]) @ post
        frame = ca.SX.zeros(24)
        for i in range(4):
            frame[3 * i + 2] = zf[i]
            frame[12 + 3 * i + 2] = vf[i]
        model = CabModel(params)
        wrench = ca.DM.zeros(6)
        sensed = ca.vertsplit(model.sensors(x, k, frame, wrench), 4)
        estimate = {
            "x": x,
            "xdot": model.rhs(x, k, frame, wrench),
            "frame": frame,
            "frame_acceleration": ca.DM(f["Ta"]) @ post,
            **dict(zip(SENSORS, sensed, strict=True)),
        }
        return estimate, nxt


def _stroke_rate_map(params: CabParams, k0) -> tuple[np.ndarray, np.ndarray]:
    """The stroke rates (4) on the cab state (4, 12) and on the frame points' vertical
    velocities (4, 4)."""
    m = plant_matrices(params, k0)
    rows = [PLANT_OUTPUTS.index(f"stroke_rate_{mount}") for mount in MOUNT_NAMES]
    C, D = m["C"][rows], m["D"][rows]
    up = [3 * i + 2 for i in range(4)]
    return C, D[:, [4 + 12 + i for i in up]]


def _van_loan(A: np.ndarray, Qc: np.ndarray, T: float) -> np.ndarray:
    """The discrete process-noise covariance of ``x' = A x + w``, ``E[w w^T] = Qc delta``,
    over ``T`` [s] (Van Loan's method)."""
    from scipy.linalg import expm

    n = A.shape[0]
    block = np.zeros((2 * n, 2 * n))
    block[:n, :n], block[:n, n:], block[n:, n:] = -A, Qc, A.T
    E = expm(block * T)
    Phi = E[n:, n:].T
    Qd = Phi @ E[:n, n:]
    return 0.5 * (Qd + Qd.T)


def _linear_channels(channels, params, k0, model, plant):
    """``(C_x (channels, 12), C_z, C_v, C_a (channels, 4 each), D (channels, 4),
    H (channels, 6))``: each channel's true value to first order in the cab state ``x``,
    the frame points' vertical height, velocity and acceleration and the force input, at
    the design pose; ``H`` is its part per acceleration of the six rates."""
    x = ca.SX.sym("x", 12)
    zf = ca.SX.sym("zf", 4)
    vf = ca.SX.sym("vf", 4)
    af = ca.SX.sym("af", 4)
    xd = ca.SX.sym("xd", 12)
    frame = ca.SX.zeros(24)
    for i in range(4):
        frame[3 * i + 2] = zf[i]
        frame[12 + 3 * i + 2] = vf[i]
    k = ca.DM(k0)
    wrench = ca.DM.zeros(6)
    sensed = ca.vertsplit(model.sensors(x, k, frame, wrench), 4)
    true = Sensors(
        x=x,
        xdot=xd,
        frame=frame,
        k_applied=k,
        time=ca.SX(0),
        frame_acceleration=af,
        **dict(zip(SENSORS, sensed, strict=True)),
    )
    h = ca.vertcat(*(c.truth(true, params) for c in channels))
    h_total = ca.substitute(h, xd, model.rhs(x, k, frame, wrench))
    args = [x, zf, vf, af, xd]
    at = [np.zeros(12), np.zeros(4), np.zeros(4), np.zeros(4), np.zeros(12)]
    jac = ca.Function("C", args, [ca.jacobian(h_total, v) for v in (x, zf, vf, af)])(*at)
    C_x, C_z, C_v, C_a = (np.asarray(m) for m in jac)
    H_xd = np.asarray(ca.Function("H", args, [ca.jacobian(h, xd)])(*at))
    D = H_xd @ plant["B"][:, :4]
    return C_x, C_z, C_v, C_a, D, H_xd[:, 6:12]


# ---------------------------------------------------------------------- the wrapper
def _unavailable(name: str, estimator: Estimator) -> Unusable:
    """A Sensors field the estimator does not give: any use raises TypeError."""
    return Unusable(
        f"sensors.{name}: {type(estimator).__name__} does not estimate it (it gives "
        f"{', '.join(estimator.provides)}); run the law with KalmanEstimator()"
    )


@dataclass(frozen=True)
class NoEstimator(Estimator):
    """For a law that reads no measurement (a passive damper): the damping and the time."""

    provides: ClassVar[tuple[str, ...]] = ("k_applied", "time")

    def state_sizes(self, sensors: SensorSet, period: float = DEFAULT_PERIOD) -> dict[str, int]:
        return {}

    def symbolic_step(self, state, measured, sensors, sensor_set, params, period):
        return {}, {}


def default_estimator(law: ControlLaw) -> Estimator:
    """By what the law declares it reads (``needs``): nothing for one that reads only the
    damping and the time, the band-limited estimator for one that reads only the mount
    signals, the Kalman filter otherwise."""
    needs = getattr(law, "needs", None)
    if needs is not None and set(needs) <= set(NoEstimator.provides):
        return NoEstimator()
    if needs is not None and set(needs) <= set(MOUNT_FIELDS):
        return BandLimitedEstimator()
    return KalmanEstimator()


LAW, CHAIN, ESTIMATE = "law_", "sensor_", "estimator_"


@dataclass(frozen=True)
class OnSensors(ControlLaw):
    """A control law run on the estimate made from a sensor set (module docstring).

    Parameters
    ----------
    law : ControlLaw
        The law; its numeric fields are this one's numeric parameters (``law_<name>``).
    sensors : SensorSet
        The sensors (not the ideal set: a law on the ideal set needs no wrapper).
    estimator : Estimator, optional
        Default :func:`default_estimator` of ``law``.
    period : float
        The control period the step is built for [s]; the run's must be the same.

    Signals: the law's, then ``measured_<channel>`` per channel and, where the estimator
    gives it, ``estimated_mount_velocity_<mount>`` [m/s].
    """

    law: ControlLaw = None
    sensors: SensorSet = None
    estimator: Estimator | None = None
    period: float = DEFAULT_PERIOD
    #: Switching whatever the law: the noise stream's state (in this law's) never repeats, so
    #: the map has no orbit of the forcing period; quantisation floors, the hold counter jumps.
    switching: ClassVar[bool] = True

    def __post_init__(self) -> None:
        if not isinstance(self.law, ControlLaw):
            raise TypeError(f"law = {self.law!r}: expected a control law")
        if isinstance(self.law, OnSensors):
            raise TypeError(f"law = {describe(self.law)}: already on sensors")
        if not isinstance(self.sensors, SensorSet):
            raise TypeError(f"sensors = {self.sensors!r}: expected a SensorSet")
        if self.sensors.is_ideal:
            raise ParameterError("sensors: the ideal set; run the law itself")
        self.sensors.channels()  # distinct names
        estimator = default_estimator(self.law) if self.estimator is None else self.estimator
        if not isinstance(estimator, Estimator):
            raise TypeError(f"estimator = {estimator!r}: expected an Estimator")
        object.__setattr__(self, "estimator", estimator)
        needs = getattr(self.law, "needs", None)
        missing = [] if needs is None else [n for n in needs if n not in estimator.provides]
        if missing:
            raise TypeError(
                f"law = {describe(self.law)} reads sensors.{', sensors.'.join(missing)}, which "
                f"{type(estimator).__name__} does not estimate (it gives "
                f"{', '.join(estimator.provides)}); run the law with KalmanEstimator()"
            )
        check_number("period", self.period, "s", positive=True)
        object.__setattr__(self, "actuator", self.law.actuator)
        super().__post_init__()

    # ------------------------------------------------------------ composition
    def for_analysis(self) -> OnSensors:
        """The law on :meth:`SensorSet.for_analysis` of its sensors (no noise, no
        quantisation), its estimator as it is."""
        return replace(self, sensors=self.sensors.for_analysis())

    @property
    def semi_active(self) -> bool:  # type: ignore[override]
        return self.law.semi_active

    @property
    def label(self) -> str:
        return f"{self.law.label} on sensors"

    @property
    def state_sizes(self) -> dict[str, int]:  # type: ignore[override]
        sizes = {CHAIN + n: k for n, k in self.sensors.state_sizes(self.period).items()}
        est = self.estimator.state_sizes(self.sensors, self.period)
        sizes.update({ESTIMATE + n: k for n, k in est.items()})
        sizes.update({LAW + n: k for n, k in self.law.state_sizes.items()})
        return sizes

    @property
    def signal_names(self) -> tuple[str, ...]:  # type: ignore[override]
        measured = tuple(f"measured_{c}" for c in self.sensors.channel_names())
        velocity = ()
        if "mount_velocity" in self.estimator.provides:
            velocity = tuple(f"estimated_mount_velocity_{m}" for m in MOUNT_NAMES)
        return (*self.law.signal_names, *measured, *velocity)

    def nested_laws(self) -> dict[str, ControlLaw]:
        return {"law": self.law}

    def structure_key(self) -> str:
        return (
            f"{type(self).__module__}.OnSensors[{self.law.structure_key()}]"
            f"[{self.sensors.structure_key()}][{self.estimator!r}][{self.period!r}]"
        )

    def initial_damping(self, params: CabParams) -> np.ndarray:
        return self.law.initial_damping(params)

    def initial_state(self, params: CabParams) -> dict[str, Any]:
        state = {CHAIN + n: v for n, v in self.sensors.initial_state(self.period).items()}
        est = self.estimator.initial_state(self.sensors, params, self.period)
        state.update({ESTIMATE + n: v for n, v in est.items()})
        state.update({LAW + n: v for n, v in self.law.initial_state(params).items()})
        return state

    def parameters(self, params: CabParams) -> dict[str, Any]:
        return {LAW + n: v for n, v in self.law.parameters(params).items()}

    # ------------------------------------------------------------------ the step
    def symbolic_step(self, state, sensors, parameters, params, period) -> Step:
        if abs(period - self.period) > 1e-12 * self.period:
            raise ParameterError(
                f"period = {self.period!r} [s]: this law on sensors is built for that control "
                f"period, the run's is {period!r} s; make it with period={period!r}"
            )
        chain = {n: state[CHAIN + n] for n in self.sensors.state_sizes(period)}
        measured, chain_next = self.sensors.symbolic_step(chain, sensors, params, period)
        sizes = self.estimator.state_sizes(self.sensors, period)
        est_state = {n: state[ESTIMATE + n] for n in sizes}
        estimator = self.estimator
        estimate, est_next = estimator.symbolic_step(
            est_state, measured, sensors, self.sensors, params, period
        )
        fields = {"k_applied": sensors.k_applied, "time": sensors.time, **estimate}
        view = Estimate(
            **{
                name: fields[name] if name in fields else _unavailable(name, estimator)
                for name in ALL_FIELDS
            }
        )
        k, law_next, law_signals = nested_step(
            self.law, LAW, state, view, parameters, params, period
        )
        signals = dict(law_signals)
        signals.update({f"measured_{n}": v for n, v in measured.items()})
        if "mount_velocity" in estimator.provides:
            v = estimate["mount_velocity"]
            signals.update(
                {f"estimated_mount_velocity_{m}": v[i] for i, m in enumerate(MOUNT_NAMES)}
            )
        next_state = {CHAIN + n: v for n, v in chain_next.items()}
        next_state.update({ESTIMATE + n: v for n, v in est_next.items()})
        next_state.update(law_next)
        return Step(k_command=k, state=next_state, signals=signals)


def on_sensors(
    law: ControlLaw, sensors: SensorSet | None, estimator=None, period=None, excitation=None
):
    """``law`` run on ``sensors``: the law itself for None or the ideal set (the run is the
    one without sensors, bit for bit), else :class:`OnSensors`, its estimator (default
    :func:`default_estimator`) made for ``excitation`` (:meth:`Estimator.for_excitation`)
    when one is given. An ``estimator`` that is not an :class:`Estimator` is a TypeError
    even where no sensors use it."""
    if estimator is not None and not isinstance(estimator, Estimator):
        raise TypeError(
            f"estimator = {estimator!r}: expected an Estimator (KalmanEstimator(), "
            "BandLimitedEstimator()) or None"
        )
    if sensors is None:
        return law
    if not isinstance(sensors, SensorSet):
        raise TypeError(f"sensors = {sensors!r}: expected a cabctl.SensorSet or None")
    if sensors.is_ideal:
        return law
    if estimator is None and isinstance(law, ControlLaw):
        estimator = default_estimator(law)
    if excitation is not None and isinstance(estimator, Estimator):
        estimator = estimator.for_excitation(excitation)
    return OnSensors(law, sensors, estimator, DEFAULT_PERIOD if period is None else float(period))


#: The estimators by the names the command line takes (``--estimator kalman``).
ESTIMATORS = {"kalman": KalmanEstimator, "band-limited": BandLimitedEstimator}
