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
from dataclasses import dataclass
from typing import Any, ClassVar

import casadi as ca
import numpy as np

from cabctl.cab.params import CabParams
from cabctl.core.errors import ParameterError
from cabctl.core.signals import MOUNT_NAMES, SENSORS
from cabctl.core.validation import check_number
from cabctl.excitation.road import (
    MIN_SPATIAL_FREQUENCY,
    REFERENCE_SPATIAL_FREQUENCY,
    ROAD_CLASSES,
)
from cabctl.linear.plant import PLANT_OUTPUTS, plant_matrices
from cabctl.model.nonlinear import CabModel
from controllers.protocol import (
    ControlLaw,
    Sensors,
    Step,
    describe,
    nested_step,
)
from controllers.sensing import SensorSet

__all__ = [
    "BandLimitedEstimator",
    "Estimator",
    "KalmanEstimator",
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


def _zoh(A: np.ndarray, B: np.ndarray, T: float) -> tuple[np.ndarray, np.ndarray]:
    """``(A_d, B_d)``: ``x' = A x + B u`` over ``T`` [s] with ``u`` held (exact)."""
    from scipy.linalg import expm

    n, m = B.shape
    block = np.zeros((n + m, n + m))
    block[:n, :n], block[:n, n:] = A, B
    E = expm(block * T)
    return E[:n, :n], E[:n, n:]


# ------------------------------------------------------------------------- protocol
@dataclass(frozen=True)
class Estimator(ABC):
    """What an estimator gives (``provides``, Sensors fields) and its step."""

    provides: ClassVar[tuple[str, ...]] = ()

    @abstractmethod
    def state_sizes(self, sensors: SensorSet) -> dict[str, int]:
        """Its state by name and size."""

    def initial_state(self, sensors: SensorSet, params: CabParams) -> dict[str, Any]:
        """Its state at t = 0 (zeros: the design pose)."""
        return {n: np.zeros(k) if k > 1 else 0.0 for n, k in self.state_sizes(sensors).items()}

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

    def state_sizes(self, sensors: SensorSet) -> dict[str, int]:
        return {"high_pass": 4, "velocity": 4, "derivative": 4}

    def filters(self, period: float) -> dict[str, np.ndarray]:
        """The filters at ``period`` [s] (held input): ``integrate`` (A_d, B_d) of the states
        ``(w, v)``, ``w' = -w_c w + a``, ``v' = -w_c v + a - w_c w``; ``derivative`` of
        ``q' = -w_d q + s``, the rate ``w_d (s - w_d q)``."""
        wc, wd = 2 * math.pi * self.corner_hz, 2 * math.pi * self.derivative_hz
        Ai, Bi = _zoh(np.array([[-wc, 0.0], [-wc, -wc]]), np.array([[1.0], [1.0]]), period)
        Ad, Bd = _zoh(np.array([[-wd]]), np.array([[1.0]]), period)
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
@dataclass(frozen=True)
class KalmanEstimator(Estimator):
    """A steady-state Kalman filter on the linear cab (module docstring).

    The frame's disturbance model is the road under it: at each frame point the road height
    ``r`` is integrated white velocity (an ISO 8608 road of waviness 2 has a flat velocity
    spectrum, two-sided intensity ``q = 2 pi^2 G_d(n_0) n_0^2 V``), made stationary below
    the road's long-wave end ``2 pi 0.011 V`` [rad/s], and the frame follows it through the
    primary suspension ``(2 zeta w s + w^2) / (s^2 + 2 zeta w s + w^2)`` (as
    :class:`cabctl.RoadExcitation` makes it). The filter's state: the cab (12), the frame's
    height and vertical velocity (4 + 4), the road height (4), the model error (6) and a
    random-walk bias per accelerometer and gyro channel.

    Parameters
    ----------
    damping : float or array of 4, optional
        The design rate ``k_0`` of the filter's linear cab [N s/m] (default the cab's
        passive damping); the force of the damping beyond it is the filter's known input.
    road_class : str
        The ISO 8608 class the filter expects (``"A"`` .. ``"H"``).
    speed : float
        The vehicle speed the filter expects [m/s].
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
        Random walk of each accelerometer's and gyro's bias [unit/s/sqrt(Hz)].
    """

    damping: Any = None
    road_class: str = "C"
    speed: float = 60 / 3.6
    chassis_hz: float = 1.8
    chassis_damping: float = 0.25
    model_error: float = 0.3
    model_error_hz: float = 5.0
    bias_drift: float = 1e-4
    provides: ClassVar[tuple[str, ...]] = ALL_FIELDS

    def __post_init__(self) -> None:
        if self.damping is not None and np.ndim(self.damping) > 0:
            object.__setattr__(self, "damping", tuple(float(v) for v in self.damping))
        if self.road_class not in ROAD_CLASSES:
            raise ParameterError(
                f"road_class = {self.road_class!r}: expected one of {', '.join(ROAD_CLASSES)}"
            )
        check_number("speed", self.speed, "m/s", positive=True)
        check_number("chassis_hz", self.chassis_hz, "Hz", positive=True)
        check_number("chassis_damping", self.chassis_damping, "-", positive=True)
        check_number("model_error", self.model_error, "m/s^2", positive=True)
        check_number("model_error_hz", self.model_error_hz, "Hz", positive=True)
        check_number("bias_drift", self.bias_drift, "unit/s/sqrt(Hz)", nonnegative=True)

    @staticmethod
    def _biased(sensors: SensorSet) -> list[int]:
        """The channels with a bias state: accelerometers and gyros (m/s^2, rad/s)."""
        return [i for i, c in enumerate(sensors.channels()) if c.model.unit != "m"]

    def state_sizes(self, sensors: SensorSet) -> dict[str, int]:
        return {"prior": 30 + len(self._biased(sensors))}

    def design(self, sensors: SensorSet, params: CabParams, period: float) -> dict:
        """The filter at ``period`` [s]: ``A`` (A_d), ``B`` (force input), ``C``, ``D``,
        ``Q``, ``R`` (the noise covariances), ``M`` (the correction gain), ``L``
        (python-control's predictor gain), ``P`` (the prior covariance), ``k0``, the channel
        names and the biased channels."""
        import control

        k0 = np.asarray(params.damping if self.damping is None else self.damping, float)
        k0 = np.broadcast_to(k0, (4,))
        plant = plant_matrices(params, k0)
        channels = sensors.channels()
        biased = self._biased(sensors)
        n_b = len(biased)
        n = 30 + n_b
        w, zeta = 2 * math.pi * self.chassis_hz, self.chassis_damping
        eps = 2 * math.pi * MIN_SPATIAL_FREQUENCY * self.speed
        n0 = REFERENCE_SPATIAL_FREQUENCY
        q = 2 * math.pi**2 * ROAD_CLASSES[self.road_class] * n0**2 * self.speed
        Z, V, R_, W = slice(12, 16), slice(16, 20), slice(20, 24), slice(24, 30)
        beta = 2 * math.pi * self.model_error_hz
        I4 = np.eye(4)
        Ac = np.zeros((n, n))
        Ac[:12, :12] = plant["A"]
        B_frame = plant["B"][:, 4:]
        up = [3 * i + 2 for i in range(4)]  # the frame's vertical displacement inputs
        Ac[:12, Z] = B_frame[:, up]
        Ac[:12, V] = B_frame[:, [12 + i for i in up]]
        Ac[Z, V] = I4
        Ac[V, Z] = -(w**2) * I4
        Ac[V, V] = -2 * zeta * w * I4
        Ac[V, R_] = (w**2 - 2 * zeta * w * eps) * I4
        Ac[R_, R_] = -eps * I4
        Ac[6:12, W] = np.eye(6)  # the model error: accelerations the linear cab leaves out
        Ac[W, W] = -beta * np.eye(6)
        Bc = np.zeros((n, 4))
        Bc[:12] = plant["B"][:, :4]
        G = np.zeros((n, 4))  # the road's white velocity, one per frame point
        G[R_], G[V] = I4, 2 * zeta * w * I4
        Qc = q * G @ G.T
        radii = np.sqrt(np.diag(params.inertia_matrix) / params.mass)
        cab = np.concatenate([np.ones(3), 1 / radii]) * self.model_error
        Qc[W, W] = 2 * beta * np.diag(cab**2)
        Qc[30:, 30:] = self.bias_drift**2 * np.eye(n_b)
        Ad, Bd = _zoh(Ac, Bc, period)
        Qd = _van_loan(Ac, Qc, period)
        # the channels, linearized on the nonlinear model at the design pose
        C, D, H_rates = _linear_channels(channels, params, k0, CabModel(params), plant, w, zeta)
        Cn = np.zeros((len(channels), n))
        Cn[:, :24] = C
        Cn[:, W] = H_rates  # an accelerometer reads the model error too
        for j, i in enumerate(biased):
            Cn[i, 30 + j] = 1.0
        R = np.diag(
            [
                c.model.noise_std() ** 2 + (c.model.resolution or 0.0) ** 2 / 12 + 1e-18
                for c in channels
            ]
        )
        L, P, _ = control.dlqe(Ad, np.eye(n), Cn, Qd, R)
        M = P @ Cn.T @ np.linalg.inv(Cn @ P @ Cn.T + R)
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
            "k0": k0,
            "channels": [c.name for c in channels],
            "biased": biased,
        }

    def symbolic_step(self, state, measured, sensors, sensor_set, params, period):
        f = self.design(sensor_set, params, period)
        y = ca.vertcat(*(_channel(measured, name, type(self).__name__) for name in f["channels"]))
        k = sensors.k_applied
        plant_rates = ca.DM(_stroke_rate_map(params, f["k0"]))
        C, D = ca.DM(f["C"]), ca.DM(f["D"])

        def force(xa):  # the known input: the damping beyond k0 on the estimated stroke rate
            return -(k - ca.DM(f["k0"])) * (plant_rates @ xa[:20])

        prior = state["prior"]
        innovation = y - C @ prior - D @ force(prior)
        post = prior + ca.DM(f["M"]) @ innovation
        nxt = {"prior": ca.DM(f["A"]) @ post + ca.DM(f["B"]) @ force(post)}
        x = post[:12]
        frame = ca.SX.zeros(24)
        for i in range(4):
            frame[3 * i + 2] = post[12 + i]
            frame[12 + 3 * i + 2] = post[16 + i]
        model = CabModel(params)
        wrench = ca.DM.zeros(6)
        sensed = ca.vertsplit(model.sensors(x, k, frame, wrench), 4)
        w, zeta = 2 * math.pi * self.chassis_hz, self.chassis_damping
        road_rate = -2 * math.pi * MIN_SPATIAL_FREQUENCY * self.speed * post[20:24]
        estimate = {
            "x": x,
            "xdot": model.rhs(x, k, frame, wrench),
            "frame": frame,
            "frame_acceleration": w**2 * (post[20:24] - post[12:16])
            + 2 * zeta * w * (road_rate - post[16:20]),
            **dict(zip(SENSORS, sensed, strict=True)),
        }
        return estimate, nxt


def _stroke_rate_map(params: CabParams, k0) -> np.ndarray:
    """The stroke rates (4) per augmented state ``(x (12), frame z (4), frame v (4))``."""
    m = plant_matrices(params, k0)
    rows = [PLANT_OUTPUTS.index(f"stroke_rate_{mount}") for mount in MOUNT_NAMES]
    C, D = m["C"][rows], m["D"][rows]
    up = [3 * i + 2 for i in range(4)]
    out = np.zeros((4, 20))
    out[:, :12] = C
    out[:, 16:20] = D[:, [4 + 12 + i for i in up]]
    return out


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


def _linear_channels(channels, params, k0, model, plant, w, zeta):
    """``(C (channels, 24), D (channels, 4), H (channels, 6))``: each channel's true
    value to first order in ``(x, frame height, frame velocity, road height)`` and the
    force input, at the design pose (a frame accelerometer reads the frame model's
    acceleration, the road's white part left out); ``H`` is its part per acceleration of
    the six rates."""
    x = ca.SX.sym("x", 12)
    zf = ca.SX.sym("zf", 4)
    vf = ca.SX.sym("vf", 4)
    road = ca.SX.sym("road", 4)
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
        frame_acceleration=w**2 * (road - zf) - 2 * zeta * w * vf,
        **dict(zip(SENSORS, sensed, strict=True)),
    )
    h = ca.vertcat(*(c.truth(true, params) for c in channels))
    xa = ca.vertcat(x, zf, vf, road)
    h_total = ca.substitute(h, xd, model.rhs(x, k, frame, wrench))
    args = [x, zf, vf, road, xd]
    at = [np.zeros(12), np.zeros(4), np.zeros(4), np.zeros(4), np.zeros(12)]
    C = np.asarray(ca.Function("C", args, [ca.jacobian(h_total, xa)])(*at))
    H_xd = np.asarray(ca.Function("H", args, [ca.jacobian(h, xd)])(*at))
    D = H_xd @ plant["B"][:, :4]
    return C, D, H_xd[:, 6:12]


# ---------------------------------------------------------------------- the wrapper
class _Unavailable:
    """A Sensors field the estimator does not give: any use raises TypeError."""

    __slots__ = ("_message",)

    def __init__(self, name: str, estimator: Estimator):
        self._message = (
            f"sensors.{name}: {type(estimator).__name__} does not estimate it (it gives "
            f"{', '.join(estimator.provides)}); run the law with KalmanEstimator()"
        )

    def _fail(self, *args, **kwargs):
        raise TypeError(self._message)

    __float__ = __bool__ = __array__ = __iter__ = __len__ = __getitem__ = _fail
    __add__ = __radd__ = __sub__ = __rsub__ = __mul__ = __rmul__ = __neg__ = _fail
    __truediv__ = __rtruediv__ = __matmul__ = __rmatmul__ = __lt__ = __gt__ = _fail
    __le__ = __ge__ = __pow__ = __abs__ = _fail
    __getattr__ = _fail


def default_estimator(law: ControlLaw) -> Estimator:
    """The band-limited estimator for a law that declares (``needs``) it reads only the
    mount signals, damping and time; the Kalman filter otherwise."""
    needs = getattr(law, "needs", None)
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
    @property
    def semi_active(self) -> bool:  # type: ignore[override]
        return self.law.semi_active

    @property
    def label(self) -> str:
        return f"{self.law.label} on sensors"

    @property
    def state_sizes(self) -> dict[str, int]:  # type: ignore[override]
        sizes = {CHAIN + n: k for n, k in self.sensors.state_sizes(self.period).items()}
        sizes.update({ESTIMATE + n: k for n, k in self.estimator.state_sizes(self.sensors).items()})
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
        est = self.estimator.initial_state(self.sensors, params)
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
        est_state = {n: state[ESTIMATE + n] for n in self.estimator.state_sizes(self.sensors)}
        estimator = self.estimator
        estimate, est_next = estimator.symbolic_step(
            est_state, measured, sensors, self.sensors, params, period
        )
        fields = {"k_applied": sensors.k_applied, "time": sensors.time, **estimate}
        view = Sensors(
            **{
                name: fields[name] if name in fields else _Unavailable(name, estimator)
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


def on_sensors(law: ControlLaw, sensors: SensorSet | None, estimator=None, period=None):
    """``law`` run on ``sensors``: the law itself for None or the ideal set (the run is the
    one without sensors, bit for bit), else :class:`OnSensors`."""
    if sensors is None:
        return law
    if not isinstance(sensors, SensorSet):
        raise TypeError(f"sensors = {sensors!r}: expected a cabctl.SensorSet or None")
    if sensors.is_ideal:
        return law
    return OnSensors(law, sensors, estimator, DEFAULT_PERIOD if period is None else float(period))
