"""Damper laws designed from the linear model: clipped-optimal LQ, and LQ with road preview.

Design model
------------
The plant is :func:`cabctl.linear.plant.damper_plant` at ``k_0 = k_min``: the linear cab
(preload included) with its dampers at the lowest rate and a force ``u_i`` per mount
(positive: extending the mount). It is augmented, in this order, by

- the **seat weighting** of ISO 2631-1 (:func:`seat_weighting_filter`): ``Wk`` on the
  vertical seat acceleration, ``Wd`` on the longitudinal and lateral ones (the comfort
  weightings of the seat surface, :data:`cabctl.comfort.SEAT_WEIGHTINGS`), driven by the
  plant's seat acceleration. The 100 Hz band limit ``H_l`` is left out: it lies at the
  Nyquist frequency of a 5 ms control step and far above the dampers' reach, and would only
  add two fast states per axis; ``H_h``, ``H_t`` (and ``H_s`` for ``Wk``) are kept, 14
  states in all;
- the **vertical frame displacement** ``g`` of the four frame points, a leaky integral of
  the frame velocity ``v``, ``g' = -a g + v`` with ``a = 2 pi`` :data:`FRAME_LEAK_HZ`.
  The leak makes the (uncontrollable) frame states stable, as the Riccati equation needs;
  at 0.05 Hz it is far below the cab's modes. With ``g`` in the state the stroke
  ``s = S q + S_g g`` is a state output, so the law penalises the stroke, not the cab's
  absolute displacement, and feeds the measured frame displacement forward. Horizontal
  frame motion is not in the design (roads move the frame vertically).

The frame velocity ``v`` is the disturbance. The cost is

    J = int ( a_wz^2 + lateral_weight (a_wx^2 + a_wy^2)
              + sum_i (s_i / stroke_scale)^2 + sum_i (u_i / force_scale)^2 ) dt,

``a_w`` the weighted seat acceleration [m/s^2]: ``stroke_scale`` [m] is the stroke that
costs as much as 1 m/s^2 of weighted acceleration, ``force_scale`` [N] the force that does.

Clipping
--------
The demand ``u = -K xi`` is a force; a semi-active damper gives ``-k v_rel`` (``v_rel``
the stroke rate, sign of :mod:`controllers.hooks`). The plant already holds ``k_0`` of
it, so the damper at ``k = k_0 - u / v_rel`` gives exactly ``u`` -- where that ``k`` lies
in ``k_min .. k_max``. Elsewhere ``k`` is clipped to the range: where ``u`` would push
along ``v_rel`` (inject power), ``k_min``; where it asks for more than ``k_max`` can,
``k_max``. The division is guarded: ``|v_rel|`` is floored at ``min_stroke_rate``, its sign
kept. The damper power ``-k v_rel^2`` is then never positive (:func:`clipped_damping`).

Discretisation
--------------
The weighting filter runs in the law's state, discretised exactly (zero-order hold on the
sampled seat acceleration, matrix exponential) at the control period. The seat
acceleration comes from the measured state derivative, ``a_seat = seat_map
sensors.xdot[6:12]`` (at the applied damping: what an accelerometer measures at the step's
start). :class:`ClippedLQ`'s gain is the continuous LQ gain (``control.lqr``), applied at
every control step (5 ms against closed-loop modes below 3 Hz); :class:`PreviewLQ` is a
discrete design (``control.dlqr`` on the zero-order-hold model at ``period_s``), because
its preview gains count control steps.

Preview
-------
On a road the rear frame points see the front ones' road ``L / V`` later (``L`` the mount
spacing, :func:`cabctl.excitation.base.wheelbase`; ``V`` the speed). With the frame rigid
between the wheel tracks (:class:`cabctl.excitation.RoadExcitation`) a mount pair's motion
is linear in the lateral position ``y``, so the rear pair's motion is the front pair's
mapped by the lateral positions alone (:func:`front_to_rear`), whatever the track width.
:class:`PreviewLQ` keeps the last front frame velocities in a delay line (its state) and
applies the standard discrete LQ preview gains: for ``xi+ = A xi + B u + E w`` with ``w``
known ``N`` steps ahead,

    u_k = -K xi_k - (R + B'PB)^-1 B' sum_{j=0}^{N} (A_c')^j P E w_{k+j},   A_c = A - B K,

the future rear velocities ``w_{k+j}`` read from the delay line (linear interpolation
between samples for a delay that is not a whole number of steps), the current front ones
measured, later ones unknown (zero).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import ClassVar

import casadi as ca
import numpy as np

from cabctl.cab.params import CabParams
from cabctl.comfort import SEAT_WEIGHTINGS, weighting_factors
from cabctl.core.errors import ParameterError
from cabctl.core.signals import AXES, FRAME_INPUTS, MOUNT_NAMES
from cabctl.core.validation import check_number
from cabctl.excitation.base import wheelbase
from cabctl.linear.models import general_model
from cabctl.linear.plant import held_input_discretization, plant_matrices
from controllers.common import DEFAULT_MIN_STROKE_RATE, damping_range
from controllers.protocol import ControlLaw, Step

__all__ = [
    "DESIGN_SECTIONS",
    "FORCE_LAWS_SWITCH",
    "FRAME_LEAK_HZ",
    "ClippedLQ",
    "DesignModel",
    "LQDesign",
    "PreviewDesign",
    "PreviewLQ",
    "clipped_damping",
    "design_model",
    "filter_step_matrices",
    "front_to_rear",
    "lq_design",
    "preview_design",
    "seat_weighting_filter",
]

#: Corner of the leaky integral that models the frame displacement in the design [Hz].
FRAME_LEAK_HZ = 0.05
#: The factors of the ISO 2631-1 weightings kept in the design filter (not the 100 Hz band
#: limit ``H_l``).
DESIGN_SECTIONS = ("H_h", "H_t", "H_s")

#: Default stroke that costs as much as 1 m/s^2 of weighted seat acceleration [m].
DEFAULT_STROKE_SCALE = 0.02
#: Default force that costs as much as 1 m/s^2 of weighted seat acceleration [N].
DEFAULT_FORCE_SCALE = 2000.0

#: Indices of the vertical frame displacements and velocities in the frame inputs.
FRAME_Z = tuple(FRAME_INPUTS.index(f"frame_z_{m}") for m in MOUNT_NAMES)
FRAME_VZ = tuple(FRAME_INPUTS.index(f"frame_vz_{m}") for m in MOUNT_NAMES)
_FORCE_SIGNALS = tuple(f"force_demand_{m}" for m in MOUNT_NAMES)


# ---------------------------------------------------------------------- design model
@functools.lru_cache(maxsize=1)
def seat_weighting_filter() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(A, B, C)`` of the design's seat weighting: inputs the seat acceleration along x,
    y, z [m/s^2], outputs the weighted ones [m/s^2] (``Wd``, ``Wd``, ``Wk`` without the band
    limit :data:`DESIGN_SECTIONS`); no feedthrough (the weightings are strictly proper
    without ``H_l``). Each factor is realised on its own and put in series (better
    conditioned than one companion form)."""
    import control

    blocks = []
    for axis in AXES:
        factors = weighting_factors(SEAT_WEIGHTINGS[axis])
        system = None
        for name in DESIGN_SECTIONS:
            if name in factors:
                section = control.ss(factors[name])
                system = section if system is None else control.series(system, section)
        blocks.append(system)
    total = control.append(*blocks)
    if np.any(np.asarray(total.D) != 0):  # the weightings above are strictly proper
        raise RuntimeError("seat weighting filter: unexpected feedthrough")
    return tuple(np.array(m, dtype=float) for m in (total.A, total.B, total.C))


def filter_step_matrices(period: float) -> tuple[np.ndarray, np.ndarray]:
    """``(Phi, Gamma)``: the seat weighting filter over one control step of ``period`` [s],
    its input held (``x+ = Phi x + Gamma a_seat``; exact for a held input)."""
    A, B, _ = seat_weighting_filter()
    return held_input_discretization(A, B, period)


@dataclass(frozen=True)
class DesignModel:
    """The augmented linear design model of the module docstring.

    State ``xi = [x (12), seat filter (14), g (4)]``; ``xi' = A xi + B u + E v``, ``u`` the
    mount forces [N], ``v`` the vertical frame velocities [m/s].

    Attributes
    ----------
    A, B, E : ndarray
        State, force and frame-velocity matrices.
    C_weighted : ndarray (3, n)
        Weighted seat acceleration along x, y, z [m/s^2].
    C_stroke : ndarray (4, n)
        Mount strokes [m].
    C_mount_acceleration, D_mount_acceleration_u, D_mount_acceleration_v : ndarray
        Vertical acceleration of the cab attachment points [m/s^2]: from the state, the
        forces and the frame velocities.
    seat_map : ndarray (3, 6)
        Seat acceleration from the generalised accelerations.
    k0 : ndarray (4,)
        The dampers' rate in the plant [N s/m] (``k_min``).
    n_filter : int
        Number of weighting-filter states.
    """

    A: np.ndarray
    B: np.ndarray
    E: np.ndarray
    C_weighted: np.ndarray
    C_stroke: np.ndarray
    C_mount_acceleration: np.ndarray
    D_mount_acceleration_u: np.ndarray
    D_mount_acceleration_v: np.ndarray
    seat_map: np.ndarray
    k0: np.ndarray
    n_filter: int

    @property
    def n_states(self) -> int:
        """Size of ``xi``."""
        return self.A.shape[0]


#: Rows of the plant outputs (:data:`cabctl.linear.plant.PLANT_OUTPUTS`).
_SEAT_ROWS = slice(12, 15)
_STROKE_ROWS = slice(15, 19)
_MOUNT_ACCELERATION_ROWS = slice(27, 31)


def design_model(params: CabParams) -> DesignModel:
    """The augmented design model of ``params`` (module docstring), the plant at
    ``k_0 = params.damping_min``."""
    k0 = np.asarray(params.damping_min, dtype=float)
    plant = plant_matrices(params, k0)
    A_p, B_p, C_p, D_p = plant["A"], plant["B"], plant["C"], plant["D"]
    forces = slice(0, 4)
    disp = [4 + i for i in FRAME_Z]
    vel = [4 + i for i in FRAME_VZ]
    Af, Bf, Cf = seat_weighting_filter()
    nf = Af.shape[0]
    leak = 2 * math.pi * FRAME_LEAK_HZ
    n = 12 + nf + 4
    cab, filt, frame = slice(0, 12), slice(12, 12 + nf), slice(12 + nf, n)
    C_seat, D_seat = C_p[_SEAT_ROWS], D_p[_SEAT_ROWS]
    A = np.zeros((n, n))
    A[cab, cab] = A_p
    A[cab, frame] = B_p[:, disp]
    A[filt, cab] = Bf @ C_seat
    A[filt, filt] = Af
    A[filt, frame] = Bf @ D_seat[:, disp]
    A[frame, frame] = -leak * np.eye(4)
    B = np.zeros((n, 4))
    B[cab] = B_p[:, forces]
    B[filt] = Bf @ D_seat[:, forces]
    E = np.zeros((n, 4))
    E[cab] = B_p[:, vel]
    E[filt] = Bf @ D_seat[:, vel]
    E[frame] = np.eye(4)
    C_weighted = np.zeros((3, n))
    C_weighted[:, filt] = Cf
    C_stroke = np.zeros((4, n))
    C_stroke[:, cab] = C_p[_STROKE_ROWS]
    C_stroke[:, frame] = D_p[_STROKE_ROWS][:, disp]
    C_acc, D_acc = C_p[_MOUNT_ACCELERATION_ROWS], D_p[_MOUNT_ACCELERATION_ROWS]
    C_mount_acceleration = np.zeros((4, n))
    C_mount_acceleration[:, cab] = C_acc
    C_mount_acceleration[:, frame] = D_acc[:, disp]
    return DesignModel(
        A=A,
        B=B,
        E=E,
        C_weighted=C_weighted,
        C_stroke=C_stroke,
        C_mount_acceleration=C_mount_acceleration,
        D_mount_acceleration_u=D_acc[:, forces],
        D_mount_acceleration_v=D_acc[:, vel],
        seat_map=np.array(general_model(params).seat_map, dtype=float),
        k0=k0,
        n_filter=nf,
    )


def _weights(stroke_scale, force_scale, lateral_weight) -> tuple[float, float, float]:
    return (
        check_number("stroke_scale", stroke_scale, "m", positive=True),
        check_number("force_scale", force_scale, "N", positive=True),
        check_number("lateral_weight", lateral_weight, "-", nonnegative=True),
    )


def cost_matrices(model: DesignModel, stroke_scale, force_scale, lateral_weight):
    """``(Q, R)`` of the cost of the module docstring on ``model``'s state and forces."""
    stroke_scale, force_scale, lateral_weight = _weights(stroke_scale, force_scale, lateral_weight)
    axis = np.diag([lateral_weight, lateral_weight, 1.0])
    Q = model.C_weighted.T @ axis @ model.C_weighted
    Q += model.C_stroke.T @ model.C_stroke / stroke_scale**2
    R = np.eye(4) / force_scale**2
    return 0.5 * (Q + Q.T), R


@dataclass(frozen=True)
class LQDesign:
    """A continuous LQ design on the design model.

    Attributes
    ----------
    model : DesignModel
        The design model.
    K : ndarray (4, n)
        The gain, ``u = -K xi`` [N per state unit].
    P : ndarray (n, n)
        The Riccati solution (for the cost with ``R`` scaled by ``force_scale^2``).
    Q, R : ndarray
        The cost matrices.
    poles : ndarray
        Closed-loop poles of the unclipped design [rad/s].
    """

    model: DesignModel
    K: np.ndarray
    P: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    poles: np.ndarray


def lq_design(
    params: CabParams,
    stroke_scale: float = DEFAULT_STROKE_SCALE,
    force_scale: float = DEFAULT_FORCE_SCALE,
    lateral_weight: float = 1.0,
) -> LQDesign:
    """The continuous LQ gain of the design model (``control.lqr``; the forces scaled by
    ``force_scale`` so that the Riccati equation sees ``R = I``).

    Parameters
    ----------
    params : CabParams
        The cab.
    stroke_scale : float
        Stroke that costs as much as 1 m/s^2 of weighted seat acceleration [m].
    force_scale : float
        Force that costs as much as 1 m/s^2 of weighted seat acceleration [N].
    lateral_weight : float
        Weight of the longitudinal and lateral weighted accelerations against the
        vertical one [-].
    """
    import control

    model = design_model(params)
    Q, R = cost_matrices(model, stroke_scale, force_scale, lateral_weight)
    scale = float(force_scale)
    K_scaled, P, poles = control.lqr(model.A, model.B * scale, Q, np.eye(4))
    K = np.asarray(K_scaled) * scale  # u = scale u_scaled
    return LQDesign(model=model, K=K, P=np.asarray(P), Q=Q, R=R, poles=np.asarray(poles))


# ---------------------------------------------------------------------------- clipping
def _guarded(stroke_rate, floor):
    """The stroke rate with ``|v| >= floor``, its sign kept (0 counts as positive)."""
    return ca.if_else(stroke_rate >= 0, ca.fmax(stroke_rate, floor), ca.fmin(stroke_rate, -floor))


def clipped_damping(force, stroke_rate, k0, k_min, k_max, floor):
    """The damping that gives the force ``force`` [N] (positive: extending) with the
    dampers at ``k0`` in the plant, ``k = k0 - force / v_rel``, clipped to ``k_min ..
    k_max`` [N s/m]; ``|v_rel|`` floored at ``floor`` [m/s] (module docstring). Returns
    ``(k, clipped)``, ``clipped`` 1 where the range bound ``k``. CasADi, per mount."""
    raw = k0 - force / _guarded(stroke_rate, floor)
    k = ca.fmin(ca.fmax(raw, k_min), k_max)
    return k, ca.logic_or(raw < k_min, raw > k_max)


def _force_step(force, sensors, parameters, params):
    """Clip a force demand; the command and the signals of the force laws."""
    k_min, k_max = damping_range(params)
    k, clipped = clipped_damping(
        force, sensors.stroke_rate, k_min, k_min, k_max, parameters["min_stroke_rate"]
    )
    signals = {name: force[i] for i, name in enumerate(_FORCE_SIGNALS)}
    signals["clipped_fraction"] = ca.sum1(clipped) / 4
    return k, signals


def _frame_displacement(sensors):
    return ca.vertcat(*(sensors.frame[i] for i in FRAME_Z))


def _seat_filter_next(state, sensors, parameters, period):
    Phi, Gamma = filter_step_matrices(period)
    a_seat = parameters["seat_map"] @ sensors.xdot[6:12]
    return ca.DM(Phi) @ state["seat_filter"] + ca.DM(Gamma) @ a_seat


def _check_min_stroke_rate(value) -> float:
    return check_number("min_stroke_rate", value, "m/s", positive=True)


# ------------------------------------------------------------------------------- laws
#: Whether the force laws' step switches (:attr:`controllers.protocol.ControlLaw.switching`):
#: no. The demand ``u = -K xi`` is linear in the law's inputs and ``k = k_0 - u / v_rel``
#: clipped to the range is continuous in them, with one exception: where ``v_rel`` changes
#: sign (the guarded division's ``if_else``) the clipped command jumps between ``k_min`` and
#: ``k_max``, but the force ``k v_rel`` it makes is zero there, as the continuous skyhook's
#: (:class:`controllers.SkyhookContinuous`); no decision between levels, no floor, no
#: latch. Closed-loop Floquet analysis takes them as continuous (its ``"auto"`` check by
#: the Lyapunov pair catches an orbit that this kink makes wrong).
FORCE_LAWS_SWITCH = False


@dataclass(frozen=True)
class ClippedLQ(ControlLaw):
    """Clipped-optimal LQ: the LQ force of the design model, clipped to what the damper gives.

    Design (module docstring): the linear cab at ``k_min`` with a force per mount, the
    ISO 2631-1 seat weighting (``Wk`` vertical, ``Wd`` horizontal) and the frame
    displacement as augmented states; the cost weighs the weighted seat acceleration, the
    strokes and the forces; continuous LQ gain, computed when the law's parameters are.
    The demand ``u = -K [x; seat filter; frame z]`` becomes ``k = k_min - u / v_rel``,
    clipped to ``k_min .. k_max``.

    Parameters
    ----------
    stroke_scale : float
        Stroke that costs as much as 1 m/s^2 of weighted seat acceleration [m] (default
        0.02 m); smaller: stiffer against stroke.
    force_scale : float
        Force that costs as much as 1 m/s^2 of weighted seat acceleration [N] (default
        2000 N); larger: more force asked.
    lateral_weight : float
        Weight of the longitudinal and lateral weighted seat accelerations against the
        vertical one [-] (default 1, the ISO 2631-1 comfort sum).
    min_stroke_rate : float
        Floor of ``|v_rel|`` in the division [m/s] (default 1e-4 m/s).

    Signals
    -------
    ``force_demand_<mount>`` (the unclipped force [N]) and ``clipped_fraction`` (the share
    of mounts whose damping the range bounds).
    """

    stroke_scale: float = DEFAULT_STROKE_SCALE
    force_scale: float = DEFAULT_FORCE_SCALE
    lateral_weight: float = 1.0
    min_stroke_rate: float = DEFAULT_MIN_STROKE_RATE

    numeric_fields: ClassVar[tuple[str, ...]] = (
        "stroke_scale",
        "force_scale",
        "lateral_weight",
        "min_stroke_rate",
    )
    signal_names: ClassVar[tuple[str, ...]] = (*_FORCE_SIGNALS, "clipped_fraction")
    state_sizes: ClassVar[dict[str, int]] = {"seat_filter": 14}
    needs: ClassVar[tuple[str, ...]] = ("x", "xdot", "frame", "stroke_rate")
    switching: ClassVar[bool] = FORCE_LAWS_SWITCH  # a clipped continuous demand
    label = "clipped LQ"

    def design(self, params: CabParams) -> LQDesign:
        """The LQ design of this law's weights on ``params`` (:func:`lq_design`)."""
        return lq_design(params, self.stroke_scale, self.force_scale, self.lateral_weight)

    def parameters(self, params: CabParams) -> dict:
        """``{"gain": (4, 30) [N per state unit], "seat_map": (3, 6) [-, m],
        "min_stroke_rate": [m/s]}``."""
        return {
            "gain": self.design(params).K,
            "seat_map": design_model(params).seat_map,
            "min_stroke_rate": _check_min_stroke_rate(self.min_stroke_rate),
        }

    def symbolic_step(self, state, sensors, parameters, params, period) -> Step:
        xi = ca.vertcat(sensors.x, state["seat_filter"], _frame_displacement(sensors))
        force = -parameters["gain"] @ xi
        k, signals = _force_step(force, sensors, parameters, params)
        return Step(
            k_command=k,
            state={"seat_filter": _seat_filter_next(state, sensors, parameters, period)},
            signals=signals,
        )


def front_to_rear(params: CabParams) -> np.ndarray:
    """``T`` (2, 2): the rear mount pair's vertical frame motion from the front pair's a
    mount spacing earlier, ``[rear_left, rear_right] = T [front_left, front_right]`` [-]
    (motion linear in the lateral position ``y``: the frame rigid between the tracks)."""
    y = np.asarray(params.positions, dtype=float)[:, 1]
    front = np.array([[1.0, y[0]], [1.0, y[1]]])
    rear = np.array([[1.0, y[2]], [1.0, y[3]]])
    return rear @ np.linalg.inv(front)


@dataclass(frozen=True)
class PreviewDesign:
    """A discrete LQ design with road preview.

    Attributes
    ----------
    model : DesignModel
        The continuous design model.
    A, B, E : ndarray
        Its zero-order-hold discretisation at ``period`` [s].
    K : ndarray (4, n)
        The state gain.
    P : ndarray (n, n)
        The discrete Riccati solution (``R`` scaled by ``force_scale^2``).
    Q, R : ndarray
        The cost matrices (per step).
    preview_gain : ndarray (4, 2 (n_history + 1))
        Gain on the front frame velocities now and ``1 .. n_history`` steps ago [N s/m]:
        ``u = -K xi - preview_gain [v_front(k); v_front(k - 1); ...]``.
    delay_steps : float
        The front-to-rear delay in control steps [-].
    period : float
        Control period [s].
    """

    model: DesignModel
    A: np.ndarray
    B: np.ndarray
    E: np.ndarray
    K: np.ndarray
    P: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    preview_gain: np.ndarray
    delay_steps: float
    period: float


def preview_design(
    params: CabParams,
    speed_m_s: float,
    period: float = 5e-3,
    n_history: int = 100,
    stroke_scale: float = DEFAULT_STROKE_SCALE,
    force_scale: float = DEFAULT_FORCE_SCALE,
    lateral_weight: float = 1.0,
    preview: bool = True,
) -> PreviewDesign:
    """The discrete LQ preview design (module docstring: Preview).

    Parameters
    ----------
    params : CabParams
        The cab (its mount spacing and lateral positions give the delay and the map).
    speed_m_s : float
        Vehicle speed [m/s].
    period : float
        Control period [s].
    n_history : int
        Length of the delay line of front velocities [control steps].
    stroke_scale, force_scale, lateral_weight : float
        The weights of :func:`lq_design` ([m], [N], [-]).
    preview : bool
        False: the preview gain is zero (the plain discrete LQ).

    Raises
    ------
    ParameterError
        A speed whose delay does not fit the delay line.
    """
    import control

    speed = check_number("speed_m_s", speed_m_s, "m/s", positive=True)
    period = check_number("period_s", period, "s", positive=True)
    model = design_model(params)
    Q_c, R_c = cost_matrices(model, stroke_scale, force_scale, lateral_weight)
    scale = float(force_scale)
    inputs = np.hstack([model.B, model.E])
    A_d, BE = held_input_discretization(model.A, inputs, period)
    B_d, E_d = BE[:, :4], BE[:, 4:]
    Q, R_scaled = Q_c * period, np.eye(4) * period  # the cost integral over one step
    K_scaled, P, _ = control.dlqr(A_d, B_d * scale, Q, R_scaled)
    K_scaled, P = np.asarray(K_scaled), np.asarray(P)
    K = K_scaled * scale  # u = scale u_scaled
    delay = round(wheelbase(params) / speed / period, 9)  # whole steps stay whole
    gain = np.zeros((4, 2 * (n_history + 1)))
    if preview:
        if delay + 1 > n_history:
            raise ParameterError(
                f"speed_m_s = {speed:g} [m/s]: the front-to-rear delay {delay * period:.3g} s "
                f"is longer than the delay line ({n_history} steps of {period:g} s); raise "
                "history_s"
            )
        Bs = B_d * scale
        M = np.linalg.solve(R_scaled + Bs.T @ P @ Bs, Bs.T) * scale  # forces [N]
        A_c = A_d - Bs @ K_scaled
        T = front_to_rear(params)
        gain[:, 0:2] += M @ P @ E_d[:, 0:2]  # the front velocities now
        costate = P @ E_d[:, 2:4]  # (A_c')^j P E_rear
        for j in range(math.floor(delay) + 1):
            lag = delay - j  # rear at k + j = front at k - lag
            i, f = math.floor(lag), lag - math.floor(lag)
            block = M @ costate @ T
            gain[:, 2 * i : 2 * i + 2] += (1 - f) * block
            if f > 0:
                gain[:, 2 * i + 2 : 2 * i + 4] += f * block
            costate = A_c.T @ costate
    return PreviewDesign(
        model=model,
        A=A_d,
        B=B_d,
        E=E_d,
        K=K,
        P=P,
        Q=Q,
        R=R_c * period,
        preview_gain=gain,
        delay_steps=delay,
        period=period,
    )


@dataclass(frozen=True)
class PreviewLQ(ControlLaw):
    """Discrete LQ with road preview: the rear mounts' road known from the front ones.

    The design model and weights of :class:`ClippedLQ`, discretised at ``period_s``
    (``control.dlqr``), plus the standard LQ preview feedforward of the rear frame
    velocities over the front-to-rear delay ``L / speed_m_s`` (module docstring), read
    from a delay line of the front frame velocities in the law's state. Clipped as
    :class:`ClippedLQ`.

    Parameters
    ----------
    speed_m_s : float
        Vehicle speed [m/s] (default 60 km/h): sets the delay.
    stroke_scale : float
        Stroke that costs as much as 1 m/s^2 of weighted seat acceleration [m] (default
        0.02 m).
    force_scale : float
        Force that costs as much as 1 m/s^2 of weighted seat acceleration [N] (default
        2000 N).
    lateral_weight : float
        Weight of the horizontal weighted seat accelerations against the vertical [-].
    min_stroke_rate : float
        Floor of ``|v_rel|`` in the division [m/s] (default 1e-4 m/s).
    period_s : float
        Control period the law is designed for [s] (default 5 ms); it must be the run's.
    history_s : float
        Length of the delay line [s] (default 0.5 s: speeds down to 3.7 m/s on the
        default cab's 1.8 m spacing).
    preview : bool
        False: no preview feedforward (the plain discrete LQ, for comparison).

    Signals
    -------
    ``force_demand_<mount>`` [N] and ``clipped_fraction``, as :class:`ClippedLQ`.
    """

    speed_m_s: float = 60.0 / 3.6
    stroke_scale: float = DEFAULT_STROKE_SCALE
    force_scale: float = DEFAULT_FORCE_SCALE
    lateral_weight: float = 1.0
    min_stroke_rate: float = DEFAULT_MIN_STROKE_RATE
    period_s: float = 5e-3
    history_s: float = 0.5
    preview: bool = True

    numeric_fields: ClassVar[tuple[str, ...]] = (
        "speed_m_s",
        "stroke_scale",
        "force_scale",
        "lateral_weight",
        "min_stroke_rate",
    )
    signal_names: ClassVar[tuple[str, ...]] = (*_FORCE_SIGNALS, "clipped_fraction")
    needs: ClassVar[tuple[str, ...]] = ("x", "xdot", "frame", "stroke_rate")
    #: As :class:`ClippedLQ`: the delay line and the preview gains are linear.
    switching: ClassVar[bool] = FORCE_LAWS_SWITCH

    def __post_init__(self) -> None:
        super().__post_init__()
        check_number("period_s", self.period_s, "s", positive=True)
        check_number("history_s", self.history_s, "s", positive=True)

    @property
    def label(self) -> str:
        return "preview LQ" if self.preview else "discrete LQ"

    @property
    def n_history(self) -> int:
        """Length of the delay line [control steps]."""
        return max(1, round(self.history_s / self.period_s))

    @property
    def state_sizes(self) -> dict[str, int]:  # type: ignore[override]
        return {"seat_filter": 14, "front_history": 2 * self.n_history}

    def design(self, params: CabParams) -> PreviewDesign:
        """The preview design of this law on ``params`` (:func:`preview_design`)."""
        return preview_design(
            params,
            self.speed_m_s,
            self.period_s,
            self.n_history,
            self.stroke_scale,
            self.force_scale,
            self.lateral_weight,
            self.preview,
        )

    def parameters(self, params: CabParams) -> dict:
        """``{"gain": (4, 30), "preview_gain": (4, 2 (n_history + 1)) [N s/m],
        "seat_map": (3, 6), "min_stroke_rate": [m/s], "speed_m_s": [m/s]}`` (the speed
        is in the gains; it is passed on as well, so that the plain discrete LQ, whose
        gains do not depend on it, still tells two speeds apart)."""
        design = self.design(params)
        return {
            "gain": design.K,
            "preview_gain": design.preview_gain,
            "seat_map": design.model.seat_map,
            "min_stroke_rate": _check_min_stroke_rate(self.min_stroke_rate),
            "speed_m_s": check_number("speed_m_s", self.speed_m_s, "m/s", positive=True),
        }

    def symbolic_step(self, state, sensors, parameters, params, period) -> Step:
        if abs(period - self.period_s) > 1e-9 * self.period_s:
            raise ParameterError(
                f"period_s = {self.period_s:g} [s]: {self.label} is designed for that control "
                f"period but runs every {period:g} s; set period_s to the run's"
            )
        xi = ca.vertcat(sensors.x, state["seat_filter"], _frame_displacement(sensors))
        front_now = ca.vertcat(sensors.frame[FRAME_VZ[0]], sensors.frame[FRAME_VZ[1]])
        history = state["front_history"]
        velocities = ca.vertcat(front_now, history)
        force = -parameters["gain"] @ xi - parameters["preview_gain"] @ velocities
        k, signals = _force_step(force, sensors, parameters, params)
        return Step(
            k_command=k,
            state={
                "seat_filter": _seat_filter_next(state, sensors, parameters, period),
                "front_history": ca.vertcat(front_now, history[: history.numel() - 2]),
            },
            signals=signals,
        )
