"""The linear cab as a control-design plant: mount forces and frame motion in.

A semi-active damper is a passive damper of adjustable rate. For design it is written as the
damper at a fixed rate ``k_0`` plus a force ``u`` along the mount axis, so that a law that
asks for the force ``u`` is a damper at ``k_0 - u / s'`` (``s'`` the stroke rate):

    M q'' + (D + S^T K_0 S) q' + K q = S^T u + B_g g + (B_v - S^T K_0 S_g) g'

with ``S`` the stroke map (:func:`cabctl.linear.models.stroke_maps`; a mount's extension is
``s = S q + S_g g``, positive: rebound), ``K_0 = diag(k_0)`` and ``D, K, B_g, B_v`` the general
linear cab (:func:`cabctl.linear.models.general_model`) without its dampers. A force ``u_i``
[N] pushes the cab away from the frame along mount ``i``'s axis (positive: extending), as the
stroke is counted.

:func:`damper_plant` returns this system as a named ``control.StateSpace``: the plant of the
model-based laws and of the state estimators (:mod:`controllers`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from cabctl.cab.params import CabParams
from cabctl.core.kinematics import point_jacobian
from cabctl.core.signals import AXES, FRAME_INPUTS, MOUNT_NAMES, STATES
from cabctl.core.validation import check_number
from cabctl.linear.models import general_model

if TYPE_CHECKING:
    import control

__all__ = [
    "FORCE_NAMES",
    "PLANT_OUTPUTS",
    "damper_plant",
    "held_input_discretization",
    "plant_matrices",
]

#: The plant's force inputs, one per mount [N] (positive: extending the mount).
FORCE_NAMES = tuple(f"force_{m}" for m in MOUNT_NAMES)
#: The plant's outputs, in order: the states, the seat acceleration [m/s^2], per mount the
#: stroke [m], the stroke rate [m/s], the absolute vertical velocity [m/s] and acceleration
#: [m/s^2] of the cab's attachment point.
PLANT_OUTPUTS = (
    *STATES,
    *(f"seat_acceleration_{a}" for a in AXES),
    *(f"stroke_{m}" for m in MOUNT_NAMES),
    *(f"stroke_rate_{m}" for m in MOUNT_NAMES),
    *(f"mount_velocity_{m}" for m in MOUNT_NAMES),
    *(f"mount_acceleration_{m}" for m in MOUNT_NAMES),
)


def _damping(params: CabParams, damping) -> np.ndarray:
    if damping is None:
        return np.asarray(params.damping_min, dtype=float)
    k = np.broadcast_to(np.asarray(damping, dtype=float), (4,)).copy()
    for name, value in zip(MOUNT_NAMES, k, strict=True):
        check_number(f"damping[{name}]", value, "N s/m", nonnegative=True)
    return k


def plant_matrices(params: CabParams, damping=None) -> dict[str, np.ndarray]:
    """``A, B, C, D`` of :func:`damper_plant` as arrays (inputs: forces, then the 24 frame
    inputs; outputs :data:`PLANT_OUTPUTS`).

    Parameters
    ----------
    params : CabParams
        The cab.
    damping : float or array of 4, optional
        The dampers' fixed rate ``k_0`` [N s/m] (default the lowest the dampers give,
        ``params.damping_min``: what a clipped force law starts from).
    """
    k0 = _damping(params, damping)
    base = general_model(params.with_damping(np.zeros(4)))
    S, S_g = base.stroke_map, base.stroke_frame_map
    K0 = np.diag(k0)
    M = base.mass
    Minv = np.linalg.inv(M)
    D = base.damping + S.T @ K0 @ S
    B_disp = base.frame_stiffness
    B_vel = base.frame_damping - S.T @ K0 @ S_g
    B_q = np.hstack([S.T, B_disp, B_vel])  # generalized force per input
    n_in = B_q.shape[1]
    A = np.block([[np.zeros((6, 6)), np.eye(6)], [-Minv @ base.stiffness, -Minv @ D]])
    B = np.vstack([np.zeros((6, n_in)), Minv @ B_q])
    acc_x, acc_u = A[6:], B[6:]  # q'' = acc_x x + acc_u u
    vertical = np.array([point_jacobian(r)[2] for r in params.positions])  # (4, 6)
    frame_disp = np.zeros((4, n_in))
    frame_disp[:, 4 : 4 + 12] = S_g
    frame_vel = np.zeros((4, n_in))
    frame_vel[:, 16:] = S_g
    zeros = np.zeros((4, 6))
    C = np.vstack(
        [
            np.eye(12),
            base.seat_map @ acc_x,
            np.hstack([S, zeros]),
            np.hstack([zeros, S]),
            np.hstack([zeros, vertical]),
            vertical @ acc_x,
        ]
    )
    Dm = np.vstack(
        [
            np.zeros((12, n_in)),
            base.seat_map @ acc_u,
            frame_disp,
            frame_vel,
            np.zeros((4, n_in)),
            vertical @ acc_u,
        ]
    )
    return {"A": A, "B": B, "C": C, "D": Dm}


def damper_plant(params: CabParams, damping=None) -> control.StateSpace:
    """The linear cab with its dampers at ``damping`` and a force per mount, as a named
    ``control.StateSpace`` (module docstring).

    States :data:`~cabctl.core.signals.STATES` (small motion: ``omega_x = d theta/dt``, ...);
    inputs :data:`FORCE_NAMES` [N], then :data:`~cabctl.core.signals.FRAME_INPUTS`
    (displacement [m], velocity [m/s] of the four frame points); outputs
    :data:`PLANT_OUTPUTS`. ``damping`` as :func:`plant_matrices`.

    Examples
    --------
    >>> from cabctl import CabParams
    >>> from cabctl.linear.plant import damper_plant
    >>> plant = damper_plant(CabParams.default())
    >>> plant.ninputs, plant.noutputs, plant.nstates
    (28, 35, 12)
    """
    import control

    m = plant_matrices(params, damping)
    return control.ss(
        m["A"],
        m["B"],
        m["C"],
        m["D"],
        states=list(STATES),
        inputs=[*FORCE_NAMES, *FRAME_INPUTS],
        outputs=list(PLANT_OUTPUTS),
        name="damper_plant",
    )


def held_input_discretization(A, B, period: float) -> tuple[np.ndarray, np.ndarray]:
    """``(A_d, B_d)`` of ``x' = A x + B u`` over ``period`` [s] with ``u`` held (the exact
    zero-order hold: the exponential of the block ``[[A, B], [0, 0]] T``)."""
    from scipy.linalg import expm  # 0.15 s to import: not on `import cabctl`

    A, B = np.atleast_2d(np.asarray(A, dtype=float)), np.asarray(B, dtype=float)
    B = B.reshape(A.shape[0], -1)
    n, m = B.shape
    block = np.zeros((n + m, n + m))
    block[:n, :n], block[:n, n:] = A, B
    E = expm(block * period)
    return E[:n, :n], E[:n, n:]
