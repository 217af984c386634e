"""The numpy twin of the cab model: its equations of motion in plain numpy, vectorized over
the four mounts.

A second, independent implementation of :class:`cabctl.model.nonlinear.CabModel`'s right-hand side:
the tests check the CasADi model against it, and the speed benchmark uses it as the baseline
a user would write for ``scipy.integrate.solve_ivp``.
"""

from __future__ import annotations

import numpy as np

from cabctl.cab.params import CabParams

__all__ = ["NumpyTwin", "rotation_matrix"]


def rotation_matrix(theta: float, psi: float, phi: float) -> np.ndarray:
    """Tait-Bryan Z-Y-X rotation ``Rz(phi) Ry(psi) Rx(theta)`` (body -> fixed)."""
    ct, st, cp, sp, cf, sf = (
        np.cos(theta),
        np.sin(theta),
        np.cos(psi),
        np.sin(psi),
        np.cos(phi),
        np.sin(phi),
    )
    return np.array(
        [
            [cf * cp, cf * sp * st - sf * ct, cf * sp * ct + sf * st],
            [sf * cp, sf * sp * st + cf * ct, sf * sp * ct - cf * st],
            [-sp, cp * st, cp * ct],
        ]
    )


class NumpyTwin:
    """``dx/dt`` of the cab in numpy (states and inputs as in :mod:`cabctl.model.nonlinear`).

    Parameters
    ----------
    params : CabParams
        The cab.
    bump_stops : bool
        Include the end stops.
    """

    def __init__(self, params: CabParams, bump_stops: bool = True):
        self.p = params
        self.r = np.array(params.positions)
        self.G0 = np.array(params.frame_points)
        self.L = params.lengths
        self.F0 = params.static_loads
        self.c_xy = params.bushing_stiffness
        self.k_xy = params.bushing_damping
        # end stops, per mount: clearance [m], rate k [N/m], cubic k3 [N/m^3] (0: left out)
        stops = {
            side: np.array(
                [
                    [
                        getattr(getattr(m, f"{side}_stop"), f)
                        for f in ("clearance", "stiffness", "cubic")
                    ]
                    for m in params.mounts
                ]
            ).T
            for side in ("bump", "rebound")
        }
        self.bump = stops["bump"] * [[1.0], [bump_stops], [bump_stops]]
        self.rebound = stops["rebound"] * [[1.0], [bump_stops], [bump_stops]]
        self.J = params.inertia_matrix
        self.J_inv = np.linalg.inv(self.J)
        self.springs = [m.spring for m in params.mounts]
        self.B0 = params.static_bushing_loads
        self.bars = [(*bar.mounts, bar.rate) for bar in params.anti_roll_bars]
        self.rods = params.rods
        self.W = params.rod_frame_weights  # (rods, 4)

    def _mounts(self, x, frame):
        """Per-mount geometry: rotation, lever arms, attachment points and velocities,
        frame point motion, element axes, strokes and stroke rates."""
        pos, ang, vel, omega = x[0:3], x[3:6], x[6:9], x[9:12]
        R = rotation_matrix(*ang)
        g = np.reshape(frame[:12], (4, 3))
        g_dot = np.reshape(frame[12:], (4, 3))
        arm = self.r @ R.T  # (4, 3): R r_i
        E = pos + arm
        E_dot = vel + np.cross(omega, self.r) @ R.T
        d = E - (self.G0 + g)
        length = np.linalg.norm(d, axis=1)
        n = d / length[:, None]
        u = length - self.L
        u_dot = np.einsum("ij,ij->i", n, E_dot - g_dot)
        return R, arm, E, E_dot, g, g_dot, n, u, u_dot

    def mount_motion(self, x, frame) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Stroke [m], stroke rate [m/s] and absolute vertical velocity of the cab
        attachment point [m/s] per mount (the sensors of :class:`controllers.Sensors`)."""
        _, _, _, E_dot, _, _, _, u, u_dot = self._mounts(x, frame)
        return u, u_dot, E_dot[:, 2]

    def __call__(self, x, k_z, frame) -> np.ndarray:
        """``dx/dt`` for state ``x`` (12), damping ``k_z`` (4) [N s/m], frame (24)."""
        p = self.p
        ang, vel, omega = x[3:6], x[6:9], x[9:12]
        R, arm, E, E_dot, g, g_dot, n, u, u_dot = self._mounts(x, frame)
        elastic = np.array(
            [s.force(ui, f0) for s, ui, f0 in zip(self.springs, u, self.F0, strict=True)]
        )
        (c_b, k_b, k3_b), (c_r, k_r, k3_r) = self.bump, self.rebound
        e_b, e_r = np.maximum(-u - c_b, 0.0), np.maximum(u - c_r, 0.0)  # penetrations
        stops = (k_b * e_b + k3_b * e_b**3) - (k_r * e_r + k3_r * e_r**3)
        axial = elastic + stops - k_z * u_dot
        for left, right, rate in self.bars:  # torque k_t (u_L - u_R) / a on arms a
            axial[left] -= rate * (u[left] - u[right])
            axial[right] += rate * (u[left] - u[right])
        F = axial[:, None] * n
        slip = (E - self.r) - g
        F[:, :2] += self.B0 - (
            self.c_xy[:, None] * slip[:, :2] + self.k_xy[:, None] * (E_dot - g_dot)[:, :2]
        )
        force = F.sum(axis=0) + np.array([0.0, 0.0, -p.mass * p.gravity])
        moment = np.cross(arm, F).sum(axis=0)
        for rod, w in zip(self.rods, self.W, strict=True):
            rod_arm = R @ np.asarray(rod.cab_point)
            d = x[0:3] + rod_arm - (np.asarray(rod.frame_point) + w @ g)
            length = np.linalg.norm(d)
            rate = d @ (vel + np.cross(R @ omega, rod_arm) - w @ g_dot) / length
            F_rod = -(rod.stiffness * (length - rod.length) + rod.damping * rate) * d / length
            force += F_rod
            moment += np.cross(rod_arm, F_rod)
        omega_dot = self.J_inv @ (R.T @ moment - np.cross(omega, self.J @ omega))
        theta, psi = ang[0], ang[1]
        s, c = np.sin(theta), np.cos(theta)
        wx, wy, wz = omega
        angle_rates = np.array(
            [
                wx + (wy * s + wz * c) * np.tan(psi),
                wy * c - wz * s,
                (wy * s + wz * c) / np.cos(psi),
            ]
        )
        return np.concatenate([vel, angle_rates, force / p.mass, omega_dot])
