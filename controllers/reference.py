"""Reference semi-active damper laws: skyhook, groundhook, ADD, mixed SH-ADD, Lyapunov bang-bang.

Every law here follows the protocol of :mod:`controllers.base`: written with CasADi
operations, vectorised over the four mounts (SX vectors of length 4, order
:data:`cabctl.params.MOUNT_NAMES`), fused by :mod:`cabctl.simulation` into the compiled step.
All are ``semi_active``: the engine clips the command to ``k_min .. k_max`` of each mount and
passes it through the law's ``actuator`` (:class:`~controllers.base.DamperActuator`, valve lag
15 ms by default). Their numeric parameters travel in ``theta`` (:meth:`parameters`), so a
sweep over them does not recompile.

Sign convention
---------------
The mount stroke ``u`` is the element's *extension* (positive: rebound), ``v_rel =
sensors.stroke_rate = du/dt``. At the design pose the element axis ``n`` points from the frame
point up to the cab point, ``n ~ +z``, so to first order ``v_rel = v_abs - v_frame`` with
``v_abs = sensors.mount_velocity`` (cab attachment point) and ``v_frame =
sensors.frame_velocity``. The damper force on the cab is ``-k v_rel n``: along +z it is

    F_cab = -k v_rel,        and on the frame   F_frame = +k v_rel,       k >= 0.

It always dissipates, ``P = F_cab v_rel = -k v_rel^2 <= 0`` (the model's ``damper_power``).

* **Skyhook** (Karnopp): the ideal skyhook force on the cab is ``-c_sky v_abs``. Setting
  ``-k v_rel = -c_sky v_abs`` gives ``k = c_sky v_abs / v_rel``, which a passive-only damper
  can realise (``k >= 0``) exactly where ``v_abs v_rel > 0``. Elsewhere the best it can do is
  the least force, ``k_min``. On-off: ``k_on`` there, ``k_min`` elsewhere.
* **Groundhook**: the ideal force on the frame is ``-c_ground v_frame``; ``+k v_rel =
  -c_ground v_frame`` gives ``k = -c_ground v_frame / v_rel >= 0`` where
  ``v_frame v_rel < 0``. The frame motion is prescribed here (no frame dynamics in
  :mod:`cabctl.model`), so groundhook can only be judged by what it does to the cab: it is a
  reference, not a candidate.
* **ADD** (acceleration-driven damper, Savaresi et al. 2005): with ``a_abs =
  sensors.mount_acceleration``, ``m a = F_spring - k v_rel``; raising ``k`` reduces ``|a|``
  where ``a`` and ``-k v_rel`` have opposite signs, i.e. where ``a_abs v_rel > 0`` -- the same
  rule as the textbook's ``z_s'' (z_s' - z_u') > 0``, because our stroke is the extension
  ``z_s - z_u`` too.
* **SH-ADD** (Savaresi & Spelta 2007): skyhook where ``a^2 - alpha^2 v^2 <= 0`` (slow,
  velocity-dominated motion), ADD elsewhere (fast, acceleration-dominated motion), with
  ``alpha = 2 pi crossover_hz`` [rad/s].
* **Lyapunov bang-bang**: see :class:`LyapunovBangBang`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, ClassVar

import casadi as ca
import numpy as np

from cabctl.errors import ParameterError, check_number
from cabctl.kinematics import point_jacobian, rigid_body_mass_matrix
from cabctl.linear import general_model, natural_frequencies
from cabctl.params import MOUNT_NAMES, CabParams
from controllers.base import ControlLaw, DamperActuator, Sensors, Step, bounds, on_off

#: Default skyhook / groundhook coefficient per mount [N s/m]: on the default cab about 60 %
#: of critical damping in heave (4 x 3000 N s/m against 2 sqrt(K M) = 20.2 kN s/m).
DEFAULT_HOOK_DAMPING = 3000.0
#: Default stroke rate below which the continuous laws stop dividing by it [m/s].
DEFAULT_MIN_STROKE_RATE = 1e-4

_VERTICAL = np.array([0.0, 0.0, 1.0])


def _mount_signals(prefix: str) -> tuple[str, ...]:
    return (*(f"{prefix}_{m}" for m in MOUNT_NAMES), f"{prefix}_fraction")


def _per_mount(name: str, value, unit: str, params: CabParams, default=None) -> np.ndarray:
    """``value`` broadcast to the four mounts and checked (``None``: ``default``)."""
    if value is None:
        return np.array(default, dtype=float)
    try:
        values = np.broadcast_to(np.asarray(value, dtype=float), (4,)).copy()
    except (TypeError, ValueError):
        raise ParameterError(
            f"{name} = {value!r} [{unit}]: expected a number or one per mount (4)"
        ) from None
    for mount, v in zip(MOUNT_NAMES, values, strict=True):
        check_number(f"{name}[{mount}]", v, unit, nonnegative=True)
    return values


def _hook_theta(name: str, damping, min_stroke_rate: float, params: CabParams) -> np.ndarray:
    """``[hook damping per mount (4) [N s/m], min_stroke_rate [m/s]]`` of a continuous
    skyhook or groundhook law, checked."""
    c = _per_mount(name, damping, "N s/m", params)
    floor = check_number("min_stroke_rate", min_stroke_rate, "m/s", positive=True)
    return np.concatenate([c, [floor]])


def _tuple(value):
    """A hashable copy of a number or a per-mount sequence (frozen dataclasses compare)."""
    if value is None or np.ndim(value) == 0:
        return value
    return tuple(float(v) for v in np.ravel(value))


def _condition_signals(condition) -> Any:
    """The per-mount switching condition (0/1) and its mean over the mounts."""
    return ca.vertcat(condition, ca.sum1(condition) / 4)


def _ratio(numerator, denominator, floor):
    """``|numerator| / max(|denominator|, floor)``: the continuous laws' guarded division."""
    return ca.fabs(numerator) / ca.fmax(ca.fabs(denominator), floor)


# ------------------------------------------------------------------------------- skyhook
@dataclass(frozen=True)
class SkyhookOnOff(ControlLaw):
    """On-off skyhook (Karnopp): ``k_on`` where ``v_abs v_rel > 0``, else ``k_min``.

    ``v_abs`` is the absolute vertical velocity of the cab attachment point, ``v_rel`` the
    stroke rate (extension rate); see the module docstring for the sign.

    Parameters
    ----------
    c_sky : float or tuple of 4 float or None
        Damping in the on state [N s/m], per mount or for all; None (default): each mount's
        ``k_max``. The actuator clips it to ``k_min .. k_max``.
    actuator : DamperActuator
        Valve lag and rate limit (default: 15 ms lag, no rate limit).

    Signals
    -------
    ``skyhook_on_<mount>`` (1 where the condition holds) and ``skyhook_on_fraction``.
    """

    c_sky: float | tuple[float, ...] | None = None
    actuator: DamperActuator = field(default_factory=DamperActuator)

    numeric_fields: ClassVar[tuple[str, ...]] = ("c_sky",)
    signal_names: ClassVar[tuple[str, ...]] = _mount_signals("skyhook_on")

    def __post_init__(self) -> None:
        object.__setattr__(self, "c_sky", _tuple(self.c_sky))

    def parameters(self, params: CabParams) -> np.ndarray:
        """``theta = k_on`` per mount [N s/m]."""
        return _per_mount("c_sky", self.c_sky, "N s/m", params, bounds(params)[1])

    def symbolic_step(self, z, sensors: Sensors, theta, params: CabParams, period) -> Step:
        k_min = ca.DM(bounds(params)[0])
        condition = sensors.mount_velocity * sensors.stroke_rate > 0
        k = on_off(condition, k_min, theta[:4])
        return Step(z, k, _condition_signals(condition))

    @property
    def label(self) -> str:
        return "skyhook on-off"


@dataclass(frozen=True)
class SkyhookContinuous(ControlLaw):
    """Continuous (clipped) skyhook: ``k = c_sky v_abs / v_rel`` where ``v_abs v_rel > 0``.

    Elsewhere ``k_min``. The ratio is ``c_sky |v_abs| / max(|v_rel|, min_stroke_rate)``
    (guarded division, then at most ``k_max``): where ``|v_rel|`` is tiny the damper cannot
    make the skyhook force anyway and saturates. Where it can, the cab feels exactly the ideal
    (active) skyhook force ``-c_sky v_abs``; elsewhere only ``-k_min v_rel`` -- the
    semi-active emulation equals the ideal skyhook only where the damper can.

    Parameters
    ----------
    c_sky : float or tuple of 4 float
        Skyhook coefficient per mount [N s/m] (default 3000 N s/m: about 60 % of critical
        heave damping on the default cab).
    min_stroke_rate : float
        Floor of ``|v_rel|`` in the division [m/s] (default 1e-4 m/s).
    actuator : DamperActuator
        Valve lag and rate limit (default: 15 ms lag, no rate limit).

    Signals
    -------
    ``skyhook_on_<mount>`` (1 where ``v_abs v_rel > 0``) and ``skyhook_on_fraction``.
    """

    c_sky: float | tuple[float, ...] = DEFAULT_HOOK_DAMPING
    min_stroke_rate: float = DEFAULT_MIN_STROKE_RATE
    actuator: DamperActuator = field(default_factory=DamperActuator)

    numeric_fields: ClassVar[tuple[str, ...]] = ("c_sky", "min_stroke_rate")
    signal_names: ClassVar[tuple[str, ...]] = _mount_signals("skyhook_on")

    def __post_init__(self) -> None:
        object.__setattr__(self, "c_sky", _tuple(self.c_sky))

    def parameters(self, params: CabParams) -> np.ndarray:
        """``theta = [c_sky (4) [N s/m], min_stroke_rate [m/s]]``."""
        return _hook_theta("c_sky", self.c_sky, self.min_stroke_rate, params)

    def symbolic_step(self, z, sensors: Sensors, theta, params: CabParams, period) -> Step:
        k_min, k_max = (ca.DM(b) for b in bounds(params))
        v_abs, v_rel = sensors.mount_velocity, sensors.stroke_rate
        condition = v_abs * v_rel > 0
        k_sky = ca.fmin(theta[:4] * _ratio(v_abs, v_rel, theta[4]), k_max)
        return Step(z, on_off(condition, k_min, k_sky), _condition_signals(condition))

    @property
    def label(self) -> str:
        return "skyhook continuous"


@dataclass(frozen=True)
class Groundhook(ControlLaw):
    """Groundhook: emulate ``-c_ground v_frame`` on the frame side.

    ``k = c_ground |v_frame| / max(|v_rel|, min_stroke_rate)`` (at most ``k_max``) where
    ``v_frame v_rel < 0``, else ``k_min``; with ``on_off=True``, ``k_max`` there instead.
    ``v_frame`` is the vertical velocity of the frame point (module docstring: the frame is
    prescribed here, so this is a reference law).

    Parameters
    ----------
    c_ground : float or tuple of 4 float
        Groundhook coefficient per mount [N s/m] (default 3000 N s/m).
    min_stroke_rate : float
        Floor of ``|v_rel|`` in the division [m/s] (default 1e-4 m/s).
    on_off : bool
        Switch between ``k_min`` and ``k_max`` instead of the continuous ratio.
    actuator : DamperActuator
        Valve lag and rate limit (default: 15 ms lag, no rate limit).

    Signals
    -------
    ``groundhook_on_<mount>`` and ``groundhook_on_fraction``.
    """

    c_ground: float | tuple[float, ...] = DEFAULT_HOOK_DAMPING
    min_stroke_rate: float = DEFAULT_MIN_STROKE_RATE
    on_off: bool = False
    actuator: DamperActuator = field(default_factory=DamperActuator)

    numeric_fields: ClassVar[tuple[str, ...]] = ("c_ground", "min_stroke_rate")
    signal_names: ClassVar[tuple[str, ...]] = _mount_signals("groundhook_on")

    def __post_init__(self) -> None:
        object.__setattr__(self, "c_ground", _tuple(self.c_ground))

    def parameters(self, params: CabParams) -> np.ndarray:
        """``theta = [c_ground (4) [N s/m], min_stroke_rate [m/s]]``."""
        return _hook_theta("c_ground", self.c_ground, self.min_stroke_rate, params)

    def symbolic_step(self, z, sensors: Sensors, theta, params: CabParams, period) -> Step:
        k_min, k_max = (ca.DM(b) for b in bounds(params))
        v_frame, v_rel = sensors.frame_velocity, sensors.stroke_rate
        condition = v_frame * v_rel < 0
        if self.on_off:
            k_on = k_max
        else:
            k_on = ca.fmin(theta[:4] * _ratio(v_frame, v_rel, theta[4]), k_max)
        return Step(z, on_off(condition, k_min, k_on), _condition_signals(condition))

    @property
    def label(self) -> str:
        return "groundhook on-off" if self.on_off else "groundhook"


# ---------------------------------------------------------------------------- ADD, SH-ADD
@dataclass(frozen=True)
class ADD(ControlLaw):
    """Acceleration-driven damper (Savaresi et al. 2005): ``k_on`` where ``a_abs v_rel > 0``.

    Else ``k_min``. ``a_abs`` is the absolute vertical acceleration of the cab attachment
    point (at the damping applied during the previous control step), ``v_rel`` the stroke
    rate (module docstring for the sign).

    Parameters
    ----------
    c_on : float or tuple of 4 float or None
        Damping in the on state [N s/m]; None (default): each mount's ``k_max``.
    actuator : DamperActuator
        Valve lag and rate limit (default: 15 ms lag, no rate limit).

    Signals
    -------
    ``add_on_<mount>`` and ``add_on_fraction``.
    """

    c_on: float | tuple[float, ...] | None = None
    actuator: DamperActuator = field(default_factory=DamperActuator)

    numeric_fields: ClassVar[tuple[str, ...]] = ("c_on",)
    signal_names: ClassVar[tuple[str, ...]] = _mount_signals("add_on")

    def __post_init__(self) -> None:
        object.__setattr__(self, "c_on", _tuple(self.c_on))

    def parameters(self, params: CabParams) -> np.ndarray:
        """``theta = k_on`` per mount [N s/m]."""
        return _per_mount("c_on", self.c_on, "N s/m", params, bounds(params)[1])

    def symbolic_step(self, z, sensors: Sensors, theta, params: CabParams, period) -> Step:
        k_min = ca.DM(bounds(params)[0])
        condition = sensors.mount_acceleration * sensors.stroke_rate > 0
        return Step(z, on_off(condition, k_min, theta[:4]), _condition_signals(condition))

    @property
    def label(self) -> str:
        return "ADD"


def heave_invariant_frequency(params: CabParams) -> float:
    """The heave invariant frequency ``sqrt(2) lambda3 / (2 pi)`` of the cab [Hz].

    For a base-excited mass on a spring and damper every transmissibility curve, whatever
    the damping, passes through 1 at ``sqrt(2) omega_n``: below it more damping lowers the
    transmissibility, above it less damping does. ``lambda3 = sqrt(sum c_z / M)`` is the
    uncoupled heave frequency of Eq. 11 (:func:`cabctl.linear.natural_frequencies`).
    """
    return float(np.sqrt(2.0) * natural_frequencies(params)["lambda3"] / (2 * np.pi))


@dataclass(frozen=True)
class SHADD(ControlLaw):
    """Mixed skyhook-ADD (Savaresi & Spelta 2007), per mount.

    With ``v = v_abs``, ``a = a_abs`` and ``alpha = 2 pi crossover_hz``: where
    ``a^2 - alpha^2 v^2 <= 0`` the skyhook rule (``k_on`` where ``v v_rel > 0``), elsewhere
    the ADD rule (``k_on`` where ``a v_rel > 0``); ``k_min`` otherwise. For a harmonic
    motion at ``omega``, ``|a| = omega |v|``: the law is skyhook below ``alpha`` and ADD
    above it -- the crossover of the two laws' filtering. Savaresi and Spelta put ``alpha``
    where the skyhook and ADD responses cross; the default here is the cab's heave invariant
    frequency (:func:`heave_invariant_frequency`, 1.83 Hz on the default cab), where damping
    stops helping and starts hurting.

    Parameters
    ----------
    crossover_hz : float or None
        Crossover frequency [Hz]; None (default): :func:`heave_invariant_frequency`.
    c_on : float or tuple of 4 float or None
        Damping in the on state [N s/m]; None (default): each mount's ``k_max``.
    actuator : DamperActuator
        Valve lag and rate limit (default: 15 ms lag, no rate limit).

    Signals
    -------
    ``shadd_on_<mount>``, ``shadd_on_fraction`` and ``shadd_add_fraction`` (the share of the
    mounts in the ADD regime).
    """

    crossover_hz: float | None = None
    c_on: float | tuple[float, ...] | None = None
    actuator: DamperActuator = field(default_factory=DamperActuator)

    numeric_fields: ClassVar[tuple[str, ...]] = ("crossover_hz", "c_on")
    signal_names: ClassVar[tuple[str, ...]] = (*_mount_signals("shadd_on"), "shadd_add_fraction")

    def __post_init__(self) -> None:
        object.__setattr__(self, "c_on", _tuple(self.c_on))

    def crossover_rad_s(self, params: CabParams) -> float:
        """``alpha`` [rad/s]."""
        if self.crossover_hz is None:
            return 2 * np.pi * heave_invariant_frequency(params)
        return 2 * np.pi * check_number("crossover_hz", self.crossover_hz, "Hz", positive=True)

    def parameters(self, params: CabParams) -> np.ndarray:
        """``theta = [k_on (4) [N s/m], alpha [rad/s]]``."""
        k_on = _per_mount("c_on", self.c_on, "N s/m", params, bounds(params)[1])
        return np.concatenate([k_on, [self.crossover_rad_s(params)]])

    def symbolic_step(self, z, sensors: Sensors, theta, params: CabParams, period) -> Step:
        k_min = ca.DM(bounds(params)[0])
        v, a, v_rel = sensors.mount_velocity, sensors.mount_acceleration, sensors.stroke_rate
        alpha = theta[4]
        add_regime = a**2 - alpha**2 * v**2 > 0
        condition = ca.if_else(add_regime, a * v_rel > 0, v * v_rel > 0)
        signals = ca.vertcat(_condition_signals(condition), ca.sum1(add_regime) / 4)
        return Step(z, on_off(condition, k_min, theta[:4]), signals)

    @property
    def label(self) -> str:
        return "SH-ADD"


# --------------------------------------------------------------------- Lyapunov bang-bang
@dataclass(frozen=True)
class LyapunovDesign:
    """The linear design of :class:`LyapunovBangBang`.

    Attributes
    ----------
    A : ndarray, shape (12, 12)
        State matrix of the general linear model at ``k_min`` damping (states ``(q, q')``,
        :data:`cabctl.model.STATES` to first order).
    B : ndarray, shape (12, 4)
        Column ``i``: state derivative per unit axial force [N] on the cab at mount ``i``,
        ``[0; M^-1 J_i^T n]``.
    Q : ndarray, shape (12, 12)
        The weight in ``A^T P + P A = -Q`` [J per (state unit)^2]; with the default
        ``x^T Q x`` [J] is twice the energy of the linearised cab.
    P : ndarray, shape (12, 12)
        Its symmetric positive definite solution [J s per (state unit)^2]; ``V = x^T P x``
        [J s], ``dV/dt = -x^T Q x`` at ``k_min``.
    """

    A: np.ndarray
    B: np.ndarray
    Q: np.ndarray
    P: np.ndarray

    def lyapunov(self, x) -> np.ndarray:
        """``V = x^T P x`` [J s] of states ``x``, shape (12,) or (n, 12)."""
        x = np.asarray(x, dtype=float)
        return np.einsum("...i,ij,...j->...", x, self.P, x)


@dataclass(frozen=True)
class LyapunovBangBang(ControlLaw):
    """Bang-bang law that makes ``dV/dt`` of a quadratic Lyapunov function most negative.

    Design (at construction of the compiled step, from ``params``): the general linear model
    (:func:`cabctl.linear.general_model`, preload included) with every damper at ``k_min``,
    ``x' = A x + sum_i B_i f_i``, where ``f_i`` is the *extra* axial force of damper ``i``
    on the cab beyond the ``k_min`` already in ``A`` and ``B_i = [0; M^-1 J_i^T n]`` (``J_i``
    = :func:`cabctl.kinematics.point_jacobian` of the mount position, ``n`` vertical). ``P``
    solves ``A^T P + P A = -Q`` (``A`` is Hurwitz at ``k_min > 0``). Along the model,

        dV/dt = d(x^T P x)/dt = -x^T Q x + 2 sum_i (x^T P B_i) f_i,

    and the extra force is ``f_i = -(k_i - k_min,i) v_rel,i`` with ``k_i - k_min,i >= 0``
    (module docstring for the sign), so the damper term is
    ``-2 sum_i (k_i - k_min,i) s_i v_rel,i`` with the switching function ``s_i = x^T P B_i``.
    It is most negative with ``k_i = k_on`` where ``s_i v_rel,i > 0`` and ``k_min`` elsewhere.

    ``x`` is ``sensors.x``: the design pose is the static equilibrium (levelling rule of
    :mod:`cabctl.params`), so the state is already relative to it.

    Parameters
    ----------
    Q : array_like (12, 12) or None
        Symmetric positive definite weight; None (default): ``blockdiag(K, M)`` of the
        linear model (stiffness [N/m, N m/rad] and mass [kg, kg m^2]), so that
        ``x^T Q x = 2 E``, twice the energy of the linearised cab: ``V`` decays at the rate
        of the energy, not of arbitrary state units.
    c_on : float or tuple of 4 float or None
        Damping in the on state [N s/m]; None (default): each mount's ``k_max``.
    actuator : DamperActuator
        Valve lag and rate limit (default: 15 ms lag, no rate limit).

    Signals
    -------
    ``lyapunov_on_<mount>``, ``lyapunov_on_fraction`` and ``lyapunov_V`` (``x^T P x``
    [J s]).
    """

    Q: Any = None
    c_on: float | tuple[float, ...] | None = None
    actuator: DamperActuator = field(default_factory=DamperActuator)

    numeric_fields: ClassVar[tuple[str, ...]] = ("Q", "c_on")
    signal_names: ClassVar[tuple[str, ...]] = (*_mount_signals("lyapunov_on"), "lyapunov_V")

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "c_on", _tuple(self.c_on))
        if self.Q is not None:
            Q = np.asarray(self.Q, dtype=float)
            if Q.shape != (12, 12) or not np.all(np.isfinite(Q)):
                raise ParameterError(f"Q: expected a finite 12x12 matrix, got shape {Q.shape}")
            set_(self, "Q", tuple(tuple(float(v) for v in row) for row in Q))

    def design(self, params: CabParams) -> LyapunovDesign:
        """``A``, ``B``, ``Q`` and ``P`` for the cab ``params``.

        Raises
        ------
        ParameterError
            ``Q`` not symmetric positive definite, or ``A`` at ``k_min`` not asymptotically
            stable (e.g. ``k_min = 0``), so that no positive definite ``P`` exists.
        """
        model = general_model(params.with_damping(params.damping_min))
        A = model.state_matrix()
        B = self._input_matrix(params)
        if self.Q is None:
            Q = np.zeros((12, 12))
            Q[:6, :6] = 0.5 * (model.stiffness + model.stiffness.T)
            Q[6:, 6:] = model.mass
        else:
            Q = np.array(self.Q)
        if not np.allclose(Q, Q.T, rtol=1e-12, atol=1e-12 * np.abs(Q).max()):
            raise ParameterError("Q: must be symmetric")
        if np.linalg.eigvalsh(Q).min() <= 0:
            raise ParameterError("Q: must be positive definite (the default needs K > 0)")
        poles = np.linalg.eigvals(A)
        growth = poles.real.max()
        if growth >= -1e-9 * np.abs(poles).max():  # an undamped pole comes out as ~ +-1e-15
            raise ParameterError(
                f"damping_min = {params.damping_min.tolist()} [N s/m]: the linear cab at k_min "
                f"is not asymptotically stable (largest real part of a pole {growth:.3g} "
                "[1/s]), so A^T P + P A = -Q has no positive definite solution"
            )
        from scipy.linalg import solve_continuous_lyapunov  # scipy.linalg: 0.15 s to import

        P = solve_continuous_lyapunov(A.T, -Q)
        return LyapunovDesign(A=A, B=B, Q=Q, P=0.5 * (P + P.T))

    def parameters(self, params: CabParams) -> np.ndarray:
        """``theta = [P (144, column-major) [J s], k_on (4) [N s/m]]``."""
        k_on = _per_mount("c_on", self.c_on, "N s/m", params, bounds(params)[1])
        return np.concatenate([self.design(params).P.ravel(order="F"), k_on])

    def symbolic_step(self, z, sensors: Sensors, theta, params: CabParams, period) -> Step:
        k_min = ca.DM(bounds(params)[0])
        B = ca.DM(self._input_matrix(params))
        P = ca.reshape(theta[:144], 12, 12)
        x = sensors.x
        Px = P @ x
        switching = B.T @ Px  # s_i = x^T P B_i (P symmetric)
        condition = switching * sensors.stroke_rate > 0
        signals = ca.vertcat(_condition_signals(condition), ca.dot(x, Px))
        return Step(z, on_off(condition, k_min, theta[144:148]), signals)

    @staticmethod
    def _input_matrix(params: CabParams) -> np.ndarray:
        """``B`` of :meth:`design` without solving the Lyapunov equation."""
        Minv = np.linalg.inv(rigid_body_mass_matrix(params.mass, params.inertia_matrix))
        B = np.zeros((12, 4))
        for i, r in enumerate(params.positions):
            B[6:, i] = Minv @ point_jacobian(r).T @ _VERTICAL
        return B

    @property
    def label(self) -> str:
        return "Lyapunov bang-bang"


__all__ = [
    "ADD",
    "SHADD",
    "Groundhook",
    "LyapunovBangBang",
    "LyapunovDesign",
    "SkyhookContinuous",
    "SkyhookOnOff",
    "heave_invariant_frequency",
]
