"""An H2 output-feedback damper law: ``control.h2syn`` on the design model, force clipped.

Generalised plant
-----------------
The design model of :mod:`controllers.optimal` (the linear cab at ``k_min`` with a force
per mount, the ISO 2631-1 seat weighting, the leaky frame displacement) with

- **disturbance**: per frame point, a unit white noise ``w`` through the frame-spectrum
  filter :func:`frame_spectrum_filter` to the vertical frame velocity: the primary
  suspension of :class:`cabctl.excitation.RoadExcitation` (``(2 zeta w s + w^2) / (s^2 +
  2 zeta w s + w^2)``, 1.8 Hz, ``zeta = 0.25``) on a white road velocity of the density of
  an ISO 8608 class C road at 60 km/h (:data:`ROAD_VELOCITY_DENSITY`: ISO 8608 roads of
  waviness 2 have a white velocity spectrum). The four points are taken as independent
  (the tracks' coherence and the front-to-rear delay are not modelled: that is
  :class:`~controllers.optimal.PreviewLQ`'s business);
- **performance outputs**: the weighted seat acceleration (x, y scaled by
  ``sqrt(lateral_weight)``), the strokes over ``stroke_scale``, the forces over
  ``force_scale`` -- the cost of :class:`~controllers.optimal.ClippedLQ`;
- **measurements**: the four mount strokes [m] (``sensors.stroke``) and vertical
  accelerations of the cab attachment points [m/s^2] (``sensors.mount_acceleration``),
  each with white noise of density ``stroke_noise`` [m/sqrt(Hz)] and
  ``acceleration_noise`` [m/s^2/sqrt(Hz)].

The accelerations feel the mount forces at once (a feedthrough ``D22``); ``h2syn``
(SLICOT ``SB10HD``) is given the plant without it, and the law removes it from the
measurement: ``y = a_mount - D22 u_applied``, ``u_applied = -(k_applied - k_min) v_rel``
the force the damper actually made during the last step (not the demand). Measurements and
forces are scaled to unit noise and unit cost before the synthesis, which then sees
``D12' D12 = I`` and ``D21 D21' = I``.

``h2syn``'s controller (38 states, the plant's order) comes in observer form, ``x' = A x
+ B2 u + H (C2 x - y)``, ``u = F x`` (``K.A = A + B2 F + H C2``, ``K.B = -H``, ``K.C = F``,
``K.D = 0``; :func:`h2_design` checks it). It is itself unstable on the default cab (poles
up to +71 rad/s: the closed loop is stable, the controller alone is not), so run as it is
it diverges as soon as the damper cannot make its force. The law therefore runs the
observer form and feeds the observer the force the clipped damper makes,
``u = -(k - k_min) v_rel``, instead of the demand: the observer's own dynamics ``A + H C2``
are stable, and wherever the clipping is inactive the law is exactly ``h2syn``'s
controller. The observer is discretised at ``period_s`` by a zero-order hold on its inputs
and runs in the law's state; the force demand ``F x`` is clipped as in
:func:`controllers.optimal.clipped_damping`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import casadi as ca
import numpy as np

from cabctl.cab.params import CabParams
from cabctl.core.errors import ParameterError
from cabctl.core.validation import check_number
from cabctl.linear.plant import held_input_discretization
from controllers.common import DEFAULT_MIN_STROKE_RATE, damping_range
from controllers.optimal import (
    _FORCE_SIGNALS,
    DEFAULT_FORCE_SCALE,
    DEFAULT_STROKE_SCALE,
    FORCE_LAWS_SWITCH,
    _check_min_stroke_rate,
    _force_step,
    _weights,
    design_model,
)
from controllers.protocol import ControlLaw, Step

__all__ = [
    "CHASSIS_DAMPING",
    "CHASSIS_HZ",
    "ROAD_VELOCITY_DENSITY",
    "H2Design",
    "H2Law",
    "frame_spectrum_filter",
    "generalized_plant",
    "h2_design",
]

#: The frame-spectrum filter: the primary suspension of the road excitation [Hz], [-].
CHASSIS_HZ = 1.8
CHASSIS_DAMPING = 0.25
#: Density of the white road velocity of the disturbance model [m/s/sqrt(Hz)]: ISO 8608
#: class C (``Gd(n0) = 256e-6 m^3`` at ``n0 = 0.1 /m``) at 60 km/h, one-sided
#: ``G_v = (2 pi n0)^2 Gd(n0) V``, density ``sqrt(G_v)``.
ROAD_VELOCITY_DENSITY = math.sqrt((2 * math.pi * 0.1) ** 2 * 256e-6 * (60 / 3.6))
#: Order of the generalised plant (and of the H2 controller): cab 12, seat filter 14,
#: frame displacement 4, frame-spectrum filter 8.
ORDER = 38


def frame_spectrum_filter() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(A, B, C)`` of the frame-spectrum filter for the four frame points (module
    docstring): input unit white noise, output the vertical frame velocity [m/s]."""
    w = 2 * math.pi * CHASSIS_HZ
    z = CHASSIS_DAMPING
    A1 = np.array([[0.0, 1.0], [-(w**2), -2 * z * w]])
    B1 = np.array([[0.0], [ROAD_VELOCITY_DENSITY]])
    C1 = np.array([[w**2, 2 * z * w]])
    eye = np.eye(4)
    return np.kron(eye, A1), np.kron(eye, B1), np.kron(eye, C1)


@dataclass(frozen=True)
class H2Design:
    """An H2 design on the generalised plant.

    Attributes
    ----------
    plant : control.StateSpace
        The scaled generalised plant: inputs ``[w (4), noise (8), u/force_scale (4)]``,
        outputs ``[z (11), y/noise (8)]``.
    controller : control.StateSpace
        ``h2syn``'s controller on the scaled plant, ``u_scaled = K y_scaled``.
    A, B_force, B_measured, F : ndarray
        Its observer form in physical units, discretised at ``period`` [s]: ``x+ = A x +
        B_force u + B_measured y``, demand ``F x`` [N] (``y`` the 8 measurements [m, m/s^2],
        ``u`` the forces the dampers make [N]).
    D22 : ndarray (4, 4)
        The mount accelerations' feedthrough from the forces [m/s^2/N].
    closed_loop_h2 : float
        H2 norm of the scaled closed loop (``control.norm(..., p=2)``) [-].
    period : float
        Control period [s].
    """

    plant: object
    controller: object
    A: np.ndarray
    B_force: np.ndarray
    B_measured: np.ndarray
    F: np.ndarray
    D22: np.ndarray
    closed_loop_h2: float
    period: float


def generalized_plant(
    params: CabParams,
    stroke_scale: float = DEFAULT_STROKE_SCALE,
    force_scale: float = DEFAULT_FORCE_SCALE,
    lateral_weight: float = 1.0,
    stroke_noise: float = 2e-5,
    acceleration_noise: float = 5e-3,
):
    """The scaled generalised plant of the module docstring and the feedthrough ``D22``.

    Returns
    -------
    plant : control.StateSpace
        Inputs ``w_*`` (4), ``n_*`` (8), ``u_*`` (4, forces over ``force_scale``);
        outputs ``z_*`` (11), ``y_*`` (8, measurements over their noise).
    D22 : ndarray (4, 4)
        Mount accelerations from the forces [m/s^2/N] (left out of ``plant``).
    """
    import control

    stroke_scale, force_scale, lateral_weight = _weights(stroke_scale, force_scale, lateral_weight)
    stroke_noise = check_number("stroke_noise", stroke_noise, "m/sqrt(Hz)", positive=True)
    acceleration_noise = check_number(
        "acceleration_noise", acceleration_noise, "m/s^2/sqrt(Hz)", positive=True
    )
    m = design_model(params)
    As, Bs, Cs = frame_spectrum_filter()
    n_xi, n_s = m.n_states, As.shape[0]
    n = n_xi + n_s
    A = np.zeros((n, n))
    A[:n_xi, :n_xi] = m.A
    A[:n_xi, n_xi:] = m.E @ Cs
    A[n_xi:, n_xi:] = As
    B1 = np.zeros((n, 12))
    B1[n_xi:, :4] = Bs
    B2 = np.zeros((n, 4))
    B2[:n_xi] = m.B * force_scale
    axis = np.sqrt(np.array([lateral_weight, lateral_weight, 1.0]))
    C1 = np.zeros((11, n))
    C1[:3, :n_xi] = axis[:, None] * m.C_weighted
    C1[3:7, :n_xi] = m.C_stroke / stroke_scale
    D12 = np.zeros((11, 4))
    D12[7:] = np.eye(4)
    noise = np.concatenate([np.full(4, stroke_noise), np.full(4, acceleration_noise)])
    C2 = np.zeros((8, n))
    C2[:4, :n_xi] = m.C_stroke
    C2[4:, :n_xi] = m.C_mount_acceleration
    C2[4:, n_xi:] = m.D_mount_acceleration_v @ Cs
    C2 /= noise[:, None]
    D21 = np.zeros((8, 12))
    D21[:, 4:] = np.eye(8)
    mounts = ("fl", "fr", "rl", "rr")
    plant = control.ss(
        A,
        np.hstack([B1, B2]),
        np.vstack([C1, C2]),
        np.block([[np.zeros((11, 12)), D12], [D21, np.zeros((8, 4))]]),
        inputs=[
            *(f"w_{i}" for i in mounts),
            *(f"n_stroke_{i}" for i in mounts),
            *(f"n_acc_{i}" for i in mounts),
            *(f"u_{i}" for i in mounts),
        ],
        outputs=[
            "z_ax",
            "z_ay",
            "z_az",
            *(f"z_stroke_{i}" for i in mounts),
            *(f"z_force_{i}" for i in mounts),
            *(f"y_stroke_{i}" for i in mounts),
            *(f"y_acc_{i}" for i in mounts),
        ],
        name="h2_plant",
    )
    return plant, m.D_mount_acceleration_u, noise


def h2_design(
    params: CabParams,
    period: float = 5e-3,
    stroke_scale: float = DEFAULT_STROKE_SCALE,
    force_scale: float = DEFAULT_FORCE_SCALE,
    lateral_weight: float = 1.0,
    stroke_noise: float = 2e-5,
    acceleration_noise: float = 5e-3,
) -> H2Design:
    """The H2 controller of the module docstring (``control.h2syn``), in physical units and
    discretised at ``period`` [s]. Arguments as :class:`H2Law`'s fields."""
    import control

    period = check_number("period_s", period, "s", positive=True)
    plant, D22, noise = generalized_plant(
        params, stroke_scale, force_scale, lateral_weight, stroke_noise, acceleration_noise
    )
    K = control.h2syn(plant, nmeas=8, ncon=4)
    if K.nstates != ORDER:
        raise RuntimeError(f"h2syn: a controller of {K.nstates} states, not {ORDER}")
    closed = plant.lft(K)
    if np.max(closed.poles().real) >= 0:
        raise RuntimeError("h2syn: the closed loop is not stable")
    h2 = float(control.norm(closed, p=2))
    A, B2, C2 = plant.A, plant.B[:, 12:], plant.C[11:]
    F, H = np.asarray(K.C), -np.asarray(K.B)
    observer = A + H @ C2
    form = np.max(np.abs(K.A - (A + B2 @ F + H @ C2))) / np.max(np.abs(K.A))
    if form > 1e-9 or np.any(np.asarray(K.D) != 0):
        raise RuntimeError(f"h2syn: the controller is not in observer form ({form:.2g})")
    force_scale = float(force_scale)
    inputs = np.hstack([B2 / force_scale, -H / noise[None, :]])  # physical u [N], y
    Ad, Bd = held_input_discretization(observer, inputs, period)
    return H2Design(plant, K, Ad, Bd[:, :4], Bd[:, 4:], F * force_scale, D22, h2, period)


@dataclass(frozen=True)
class H2Law(ControlLaw):
    """H2 output feedback from mount strokes and accelerations, force clipped.

    The controller of ``control.h2syn`` on the design model (module docstring): measured
    the four mount strokes and vertical accelerations of the cab attachment points, the
    frame velocity shaped as on a class C road, the cost of
    :class:`~controllers.optimal.ClippedLQ`. It runs in observer form (38 states, in the
    law's state, discretised at ``period_s``), the observer fed the force the clipped
    damper makes (module docstring: ``h2syn``'s controller alone is unstable).

    Parameters
    ----------
    stroke_scale : float
        Stroke that costs as much as 1 m/s^2 of weighted seat acceleration [m] (default
        0.02 m).
    force_scale : float
        Force that costs as much as 1 m/s^2 of weighted seat acceleration [N] (default
        2000 N).
    lateral_weight : float
        Weight of the horizontal weighted seat accelerations against the vertical [-].
    stroke_noise : float
        Noise density of the stroke measurement [m/sqrt(Hz)] (default 2e-5: 0.2 mm r.m.s.
        over 100 Hz).
    acceleration_noise : float
        Noise density of the accelerometers [m/s^2/sqrt(Hz)] (default 5e-3: 0.05 m/s^2
        r.m.s. over 100 Hz).
    min_stroke_rate : float
        Floor of ``|v_rel|`` in the division [m/s] (default 1e-4 m/s).
    period_s : float
        Control period the controller is discretised at [s] (default 5 ms); it must be
        the run's.

    Signals
    -------
    ``force_demand_<mount>`` [N] and ``clipped_fraction``.
    """

    stroke_scale: float = DEFAULT_STROKE_SCALE
    force_scale: float = DEFAULT_FORCE_SCALE
    lateral_weight: float = 1.0
    stroke_noise: float = 2e-5
    acceleration_noise: float = 5e-3
    min_stroke_rate: float = DEFAULT_MIN_STROKE_RATE
    period_s: float = 5e-3

    numeric_fields: ClassVar[tuple[str, ...]] = (
        "stroke_scale",
        "force_scale",
        "lateral_weight",
        "stroke_noise",
        "acceleration_noise",
        "min_stroke_rate",
    )
    signal_names: ClassVar[tuple[str, ...]] = (*_FORCE_SIGNALS, "clipped_fraction")
    state_sizes: ClassVar[dict[str, int]] = {"controller": ORDER}
    needs: ClassVar[tuple[str, ...]] = (
        "stroke",
        "mount_acceleration",
        "stroke_rate",
        "k_applied",
    )
    #: As the clipped LQ laws (:data:`controllers.optimal.FORCE_LAWS_SWITCH`): the
    #: controller is linear, its force clipped; the force it feeds back, ``-(k - k_min)
    #: v_rel``, is continuous even where ``v_rel`` changes sign and ``k`` jumps.
    switching: ClassVar[bool] = FORCE_LAWS_SWITCH
    label = "H2"

    def __post_init__(self) -> None:
        super().__post_init__()
        check_number("period_s", self.period_s, "s", positive=True)

    def design(self, params: CabParams) -> H2Design:
        """The H2 design of this law on ``params`` (:func:`h2_design`)."""
        return h2_design(
            params,
            self.period_s,
            self.stroke_scale,
            self.force_scale,
            self.lateral_weight,
            self.stroke_noise,
            self.acceleration_noise,
        )

    def parameters(self, params: CabParams) -> dict:
        """The discretised observer ``A`` (38, 38), ``B_force`` (38, 4), ``B_measured``
        (38, 8), the demand gain ``F`` (4, 38) [N], the feedthrough ``D22`` (4, 4)
        [m/s^2/N] and ``min_stroke_rate`` [m/s]."""
        d = self.design(params)
        return {
            "A": d.A,
            "B_force": d.B_force,
            "B_measured": d.B_measured,
            "F": d.F,
            "D22": d.D22,
            "min_stroke_rate": _check_min_stroke_rate(self.min_stroke_rate),
        }

    def symbolic_step(self, state, sensors, parameters, params, period) -> Step:
        if abs(period - self.period_s) > 1e-9 * self.period_s:
            raise ParameterError(
                f"period_s = {self.period_s:g} [s]: the H2 controller is discretised at that "
                f"control period but runs every {period:g} s; set period_s to the run's"
            )
        k_min = damping_range(params)[0]
        v_rel = sensors.stroke_rate
        made = -(sensors.k_applied - k_min) * v_rel  # the force of the last step [N]
        y = ca.vertcat(sensors.stroke, sensors.mount_acceleration - parameters["D22"] @ made)
        xc = state["controller"]
        force = parameters["F"] @ xc
        k, signals = _force_step(force, sensors, parameters, params)
        given = -(k - k_min) * v_rel  # what the clipped damper makes [N]
        xc_next = (
            parameters["A"] @ xc + parameters["B_force"] @ given + parameters["B_measured"] @ y
        )
        return Step(k_command=k, state={"controller": xc_next}, signals=signals)
