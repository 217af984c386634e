"""Small-motion rigid-body kinematics of the cab.

Generalized coordinates ``q = (x, y, z, theta, psi, phi)``
(:data:`cabctl.core.signals.DOF`): CG displacement [m] in the fixed
frame and the small rotations about X (roll theta), Y (pitch psi), Z (yaw phi) [rad]. A cab
point at ``r`` (body frame, relative to the CG) moves by ``t + alpha x r`` to first order.
"""

from __future__ import annotations

import numpy as np

__all__ = ["point_jacobian", "point_jacobians", "rigid_body_mass_matrix", "rotation", "skew"]


def skew(r) -> np.ndarray:
    """Cross-product matrix ``[r]x`` with ``skew(r) @ v == cross(r, v)``."""
    x, y, z = np.asarray(r, dtype=float)
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def point_jacobian(r) -> np.ndarray:
    """Map ``q`` to the small displacement of the cab point ``r`` [m]: ``[I, -[r]x]`` (3x6)."""
    return point_jacobians(r)


def point_jacobians(points) -> np.ndarray:
    """:func:`point_jacobian` of each point of ``points`` [m], shape ``(..., 3)``: the
    Jacobians stacked, ``(..., 3, 6)`` (the same numbers, for many cabs at once)."""
    r = np.asarray(points, dtype=float)
    x, y, z = r[..., 0], r[..., 1], r[..., 2]
    J = np.zeros((*r.shape[:-1], 3, 6))
    for i in range(3):
        J[..., i, i] = 1.0
    J[..., 0, 4], J[..., 0, 5] = z, -y
    J[..., 1, 3], J[..., 1, 5] = -z, x
    J[..., 2, 3], J[..., 2, 4] = y, -x
    return J


def rigid_body_mass_matrix(mass: float, inertia) -> np.ndarray:
    """Mass matrix ``blockdiag(M I, J)`` of the coordinates ``q`` (6x6) [kg, kg m^2]."""
    out = np.zeros((6, 6))
    out[:3, :3] = mass * np.eye(3)
    out[3:, 3:] = np.asarray(inertia, dtype=float)
    return out


def rotation(theta: float, psi: float, phi: float) -> np.ndarray:
    """Rotation matrix body -> fixed of the Tait-Bryan Z-Y-X angles [rad] (numpy)."""
    ct, st = np.cos(theta), np.sin(theta)
    cp, sp = np.cos(psi), np.sin(psi)
    cf, sf = np.cos(phi), np.sin(phi)
    Rx = np.array([[1, 0, 0], [0, ct, -st], [0, st, ct]])
    Ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    Rz = np.array([[cf, -sf, 0], [sf, cf, 0], [0, 0, 1]])
    return Rz @ Ry @ Rx
