"""The nonlinear 6-DOF cab as a CasADi symbolic model.

State ``x`` (12, the order of :data:`STATES`): CG displacement from the design pose in the
fixed frame ``(x, y, z)`` [m]; Tait-Bryan Z-Y-X angles roll ``theta``, pitch ``psi``, yaw
``phi`` [rad] (``R = Rz(phi) Ry(psi) Rx(theta)``, singular only at pitch +-90 deg -- the
paper's classical Euler angles are singular at the static pose itself); CG velocity in the
fixed frame ``(v_x, v_y, v_z)`` [m/s]; body angular rates ``(omega_x, omega_y, omega_z)``
[rad/s].

Inputs: the damping coefficient of each mount ``k_z`` (4) [N s/m] (semi-active dampers);
the frame motion at the four frame points, displacement ``g`` (12) [m] then velocity ``g'``
(12) [m/s], mount by mount, axes x, y, z (:func:`cabctl.core.signals.frame_input_names`); and an
external wrench (6): force at the CG in the fixed frame [N], moment in the body frame [N m].

Each mount is an axial element between the cab point ``E_i = p + R r_i`` and the frame point
``G_i`` (straight below, or along the mount's tilted axis): extension
``u = |E_i - G_i| - L_i``, support force ``F(u) - k_z u'`` plus the end stops
(:mod:`cabctl.cab.stops`: the bump stop beyond ``u = -clearance``, the rebound stop beyond
``u = +clearance``), along the unit vector ``n_i = (E_i - G_i) / |E_i - G_i|`` -- with
vectors, not the paper's arcsin/arctan angles that break when the element is vertical -- and
horizontal bushings on the X/Y displacement of ``E_i`` relative to the frame point (with
their static shear, if tilted mounts need one). An anti-roll bar adds ``-+ (k_t / a^2)
(u_L - u_R)`` to its two mounts' axial forces; a rod is an axial spring-damper from its cab
point to its frame bracket (:mod:`cabctl.cab.linkage`). The moment is ``sum (R r_i) x F_i``
(the paper's Eq. 8 repeats terms). Gravity acts at the CG; the design pose is the static
equilibrium (levelling valves, :mod:`cabctl.cab.params`).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from cabctl.cab.params import CabParams, check_params
from cabctl.cab.vector import CabNumbers, cab_layout, cab_vector
from cabctl.core.signals import (
    AXES,
    DOF,
    FORCE_INPUTS,
    FRAME_INPUTS,
    MOUNT_NAMES,
    STATES,
)

__all__ = ["CabModel", "Equilibrium", "angle_rates", "rotation"]

if TYPE_CHECKING:  # python-control loads when a state space is built
    import control

#: Index ranges of the state vector.
POSITION, ANGLES, VELOCITY, RATE = slice(0, 3), slice(3, 6), slice(6, 9), slice(9, 12)
# The cab's roll, pitch, rate and stroke limits live in cabctl.cab.state_limits.


def rotation(theta, psi, phi):
    """Rotation matrix body -> fixed of Tait-Bryan Z-Y-X angles (CasADi or floats)."""
    ct, st = ca.cos(theta), ca.sin(theta)
    cp, sp = ca.cos(psi), ca.sin(psi)
    cf, sf = ca.cos(phi), ca.sin(phi)
    Rx = ca.vertcat(ca.horzcat(1, 0, 0), ca.horzcat(0, ct, -st), ca.horzcat(0, st, ct))
    Ry = ca.vertcat(ca.horzcat(cp, 0, sp), ca.horzcat(0, 1, 0), ca.horzcat(-sp, 0, cp))
    Rz = ca.vertcat(ca.horzcat(cf, -sf, 0), ca.horzcat(sf, cf, 0), ca.horzcat(0, 0, 1))
    return Rz @ Ry @ Rx


def angle_rates(angles, omega):
    """Tait-Bryan Z-Y-X angle rates ``(theta', psi', phi')`` from body rates ``omega``."""
    theta, psi = angles[0], angles[1]
    wx, wy, wz = omega[0], omega[1], omega[2]
    s, c = ca.sin(theta), ca.cos(theta)
    phi_dot = (wy * s + wz * c) / ca.cos(psi)
    # tan(psi) as sin/cos: the same sin(psi), cos(psi) as the rotation, no extra tan
    return ca.vertcat(wx + phi_dot * ca.sin(psi), wy * c - wz * s, phi_dot)


def _beyond(v, clearance):
    """How far ``v`` is beyond ``clearance`` (0 before): ``max(v - clearance, 0)``.

    Written with a comparison, which compiles to a branch-free select, rather than ``fmax``,
    which C compilers must call from libm for its NaN rules (8 calls per right-hand side).
    """
    return ca.if_else(v > clearance, v - clearance, 0)


@dataclass(frozen=True)
class Equilibrium:
    """A static equilibrium of the cab.

    Attributes
    ----------
    state : ndarray
        The equilibrium state (12).
    residual_force : ndarray
        Net force on the cab there [N].
    residual_moment : ndarray
        Net moment about the CG there [N m].
    iterations : int
        Newton iterations used.
    """

    state: np.ndarray
    residual_force: np.ndarray
    residual_moment: np.ndarray
    iterations: int


class CabModel:
    """CasADi model of the cab ``params``.

    Parameters
    ----------
    params : CabParams
        The cab.
    bump_stops : bool
        Include the end stops, each mount's ``bump_stop`` and ``rebound_stop`` (default
        True).
    parametric : bool
        False (default): the cab's numbers are constants of the functions. True: they are
        their last input ``cab`` (:func:`cabctl.cab.vector.cab_vector`), so one function
        serves every cab of the same :func:`cabctl.cab.vector.structure_key`.

    Attributes
    ----------
    rhs : casadi.Function
        ``rhs(x[12], k_z[4], frame[24], wrench[6]) -> xdot[12]``.
    output : casadi.Function
        ``output(x, k_z, frame, wrench) -> y`` with the signals of :attr:`output_names`.
    rhs_and_output : casadi.Function
        Both at once, sharing the work: ``(x, k_z, frame, wrench) -> (xdot, y)``.
    sensors : casadi.Function
        ``(x, k_z, frame, wrench) -> s[20]``, per mount in :data:`SENSORS` order: stroke [m],
        stroke rate [m/s], absolute vertical velocity [m/s] and acceleration [m/s^2] of the
        cab attachment point, vertical velocity of the frame point [m/s].
    numbers : CabNumbers
        What the functions read of the cab: constants, or the entries of :attr:`cab_sym`.
    cab_sym : casadi.SX or None
        The cab input of a parametric model (laid out by :attr:`cab_layout`), else None.
    """

    def __init__(self, params: CabParams, bump_stops: bool = True, parametric: bool = False):
        self.params = check_params(params)
        self.bump_stops = bool(bump_stops)
        self.parametric = bool(parametric)
        x = ca.SX.sym("x", 12)
        k = ca.SX.sym("k_z", 4)
        frame = ca.SX.sym("frame", 24)
        wrench = ca.SX.sym("wrench", 6)
        self.cab_layout = cab_layout(params) if self.parametric else None
        self.cab_sym = ca.SX.sym("cab", self.cab_layout.size) if self.parametric else None
        self.numbers = CabNumbers(params, self.cab_sym, self.cab_layout)
        parts = self._mechanics(x, k, frame, wrench)
        self.x_sym, self.k_sym, self.frame_sym, self.wrench_sym = x, k, frame, wrench
        extra, extra_names = ([self.cab_sym], ["cab"]) if self.parametric else ([], [])
        #: this cab's own vector, for the numeric queries of a parametric model
        self._own_cab = (cab_vector(params, self.cab_layout),) if self.parametric else ()
        args = [x, k, frame, wrench, *extra]
        names = ["x", "k_z", "frame", "wrench", *extra_names]
        cse = {"cse": True}
        self.rhs = ca.Function("cab_rhs", args, [parts["xdot"]], names, ["xdot"], cse)
        self.output_names = tuple(parts["output_names"])
        self.output = ca.Function("cab_output", args, [parts["y"]], names, ["y"], cse)
        self.rhs_and_output = ca.Function(
            "cab_rhs_output", args, [parts["xdot"], parts["y"]], names, ["xdot", "y"], cse
        )
        self.wrench_on_cab = ca.Function(
            "cab_wrench", args, [parts["force"], parts["moment_world"]], names, ["force", "moment"]
        )
        self._energy = ca.Function(
            "cab_energy", [x, frame, *extra], [parts["energy"]], ["x", "frame", *extra_names], ["E"]
        )
        self.sensors = ca.Function("cab_sensors", args, [parts["sensors"]], names, ["sensors"], cse)

    # ------------------------------------------------------------------------ mechanics
    def _mechanics(self, x, k, frame, wrench) -> dict:
        p, c = self.params, self.numbers
        pos, angles, vel, omega = x[POSITION], x[ANGLES], x[VELOCITY], x[RATE]
        R = rotation(angles[0], angles[1], angles[2])
        g_disp = ca.reshape(frame[:12], 3, 4)  # column i: frame point i displacement
        g_vel = ca.reshape(frame[12:], 3, 4)
        force = ca.vertcat(0, 0, -c.mass * c.gravity) + wrench[:3]
        moment = ca.SX.zeros(3)  # about the CG, fixed frame
        strokes, axial, damper_power = [], [], []
        stroke_rates, mount_velocity, arms = [], [], []
        potential = c.mass * c.gravity * pos[2]
        omega_w = R @ omega  # angular velocity in the fixed frame
        geometry = []  # per mount: arm, E, E', unit axis, stroke, stroke rate
        for i in range(len(p.mounts)):
            arm = R @ c.positions[i]
            E = pos + arm
            E_vel = vel + ca.cross(omega_w, arm)
            d = E - (c.frame_points[i] + g_disp[:, i])
            length = ca.norm_2(d)
            n = d * (1 / length)
            u = length - c.lengths[i]
            geometry.append((arm, E, E_vel, n, u, ca.dot(n, E_vel - g_vel[:, i])))
        # anti-roll bars: a rate k_t / a^2 on each axle's stroke difference, along the axes
        bar_force = [0.0] * 4
        for bar, rate in zip(p.anti_roll_bars, c.bar_rates, strict=True):
            left, right = bar.mounts
            twist_stroke = geometry[left][4] - geometry[right][4]
            bar_force[left] = bar_force[left] - rate * twist_stroke
            bar_force[right] = bar_force[right] + rate * twist_stroke
            potential += 0.5 * rate * twist_stroke**2
        for i in range(len(p.mounts)):
            arm, E, E_vel, n, u, u_dot = geometry[i]
            f0, spring = c.static_loads[i], c.springs[i]
            elastic = spring.force(u, f0) + bar_force[i]
            potential += spring.potential(u, f0)
            if self.bump_stops:  # the penetrations, >= 0, into the bump and rebound stops
                bump, rebound = c.bump_stops[i], c.rebound_stops[i]
                e_bump, e_rebound = _beyond(-u, bump.clearance), _beyond(u, rebound.clearance)
                elastic += bump.force(e_bump) - rebound.force(e_rebound)
                potential += bump.potential(e_bump) + rebound.potential(e_rebound)
            damper = -k[i] * u_dot
            F = (elastic + damper) * n
            slip = (E - c.positions[i]) - g_disp[:, i]
            slip_rate = E_vel - g_vel[:, i]
            c_xy, k_xy = c.bushing_stiffness[i], c.bushing_damping[i]
            bushing = -c_xy * slip[:2] - k_xy * slip_rate[:2]
            shear = c.static_shear[i]  # None: none (a constant cab's vertical mounts)
            if shear is not None:  # tilted mounts' side thrust, carried by the bushing (params)
                bushing += shear
                potential -= ca.dot(shear, slip[:2])
            F += ca.vertcat(bushing, 0)
            potential += 0.5 * c_xy * ca.sumsqr(slip[:2])
            force += F
            moment += ca.cross(arm, F)
            strokes.append(u)
            stroke_rates.append(u_dot)
            mount_velocity.append(E_vel[2])
            arms.append(arm)
            axial.append(elastic + damper)
            damper_power.append(damper * u_dot)
        for cab_point, frame_point, weights, rod_length, stiffness, damping in c.rods:
            arm = R @ cab_point
            bracket = frame_point + g_disp @ weights
            d = pos + arm - bracket
            length = ca.norm_2(d)
            n = d * (1 / length)
            stretch = length - rod_length
            rate = ca.dot(n, vel + ca.cross(omega_w, arm) - g_vel @ weights)
            F = -(stiffness * stretch + damping * rate) * n
            potential += 0.5 * stiffness * stretch**2
            force += F
            moment += ca.cross(arm, F)
        J, J_inv = c.inertia, c.inverse_inertia
        moment_body = R.T @ moment + wrench[3:]
        omega_dot = J_inv @ (moment_body - ca.cross(omega, J @ omega))
        acc = force * c.inverse_mass  # C keeps x / constant a division; a product is cheaper
        xdot = ca.vertcat(vel, angle_rates(angles, omega), acc, omega_dot)

        seat = c.seat
        rho = R @ seat
        alpha = R @ omega_dot
        seat_acc_world = acc + ca.cross(alpha, rho) + ca.cross(omega_w, ca.cross(omega_w, rho))
        seat_acc_body = R.T @ seat_acc_world
        kinetic = 0.5 * c.mass * ca.sumsqr(vel) + 0.5 * ca.dot(omega, J @ omega)
        mount_acceleration = [
            (acc + ca.cross(alpha, arm) + ca.cross(omega_w, ca.cross(omega_w, arm)))[2]
            for arm in arms
        ]
        sensors = ca.vertcat(
            *strokes, *stroke_rates, *mount_velocity, *mount_acceleration, g_vel[2, :].T
        )
        y = ca.vertcat(
            pos,
            angles,
            acc,
            omega_dot,
            seat_acc_body,
            *strokes,
            *axial,
            *damper_power,
        )
        names = [
            *DOF,
            *(f"cg_acceleration_{a}" for a in AXES),
            *(f"angular_acceleration_{a}" for a in AXES),
            *(f"seat_acceleration_{a}" for a in AXES),
            *(f"stroke_{m}" for m in MOUNT_NAMES),
            *(f"mount_force_{m}" for m in MOUNT_NAMES),
            *(f"damper_power_{m}" for m in MOUNT_NAMES),
        ]
        return {
            "xdot": xdot,
            "y": y,
            "output_names": names,
            "force": force,
            "moment_world": moment + R @ wrench[3:],
            "energy": kinetic + potential,
            "sensors": sensors,
        }

    # -------------------------------------------------------------------------- queries
    @property
    def passive_damping(self) -> np.ndarray:
        """The passive ``k_z`` of each mount [N s/m]."""
        return np.array(self.params.damping)

    def energy(self, x, frame=None) -> float:
        """Kinetic + elastic + gravitational energy [J] at state ``x`` (frame at rest by
        default), zero at the design pose."""
        frame = np.zeros(24) if frame is None else frame
        return float(self._energy(np.asarray(x, float), np.asarray(frame, float), *self._own_cab))

    def derivative(self, x, k_z=None, frame=None, wrench=None) -> np.ndarray:
        """``dx/dt`` at ``x`` (numpy), passive damping and a frame at rest by default."""
        k_z = self.passive_damping if k_z is None else k_z
        frame = np.zeros(24) if frame is None else frame
        wrench = np.zeros(6) if wrench is None else wrench
        return np.asarray(self.rhs(x, k_z, frame, wrench, *self._own_cab)).ravel()

    def outputs(self, x, k_z=None, frame=None, wrench=None) -> dict[str, float]:
        """The named outputs at ``x`` (numpy)."""
        k_z = self.passive_damping if k_z is None else k_z
        frame = np.zeros(24) if frame is None else frame
        wrench = np.zeros(6) if wrench is None else wrench
        y = np.asarray(self.output(x, k_z, frame, wrench, *self._own_cab)).ravel()
        return dict(zip(self.output_names, y.tolist(), strict=True))

    def equilibrium(self, tol: float = 1e-9, max_iterations: int = 20) -> Equilibrium:
        """Static equilibrium by Newton's method from the design pose.

        Solves net force = 0 and net moment = 0 for the pose ``(x, y, z, theta, psi, phi)``
        with the frame at rest. With the levelling rule of :mod:`cabctl.cab.params` the design
        pose is already the equilibrium; the residual says how well.
        """
        q = ca.SX.sym("q", 6)
        x = ca.vertcat(q, ca.SX.zeros(6))
        force, moment = self.wrench_on_cab(
            x, self.passive_damping, ca.DM.zeros(24), ca.DM.zeros(6), *self._own_cab
        )
        scale = self.params.mass * max(self.params.gravity, 1.0)
        res = ca.vertcat(force, moment) / scale
        F = ca.Function("residual", [q], [res, ca.jacobian(res, q)])
        q_val = np.zeros(6)
        it = 0
        for it in range(1, max_iterations + 1):  # noqa: B007 - the count is reported
            r, Jr = (np.asarray(v) for v in F(q_val))
            if np.abs(r).max() * scale < tol:
                break
            q_val = q_val - np.linalg.solve(Jr, r.ravel())
        state = np.concatenate([q_val, np.zeros(6)])
        f, m = self.wrench_on_cab(
            state, self.passive_damping, np.zeros(24), np.zeros(6), *self._own_cab
        )
        return Equilibrium(
            state=state,
            residual_force=np.asarray(f).ravel(),
            residual_moment=np.asarray(m).ravel(),
            iterations=it,
        )

    @cached_property
    def _jacobians(self) -> ca.Function:
        args = [self.x_sym, self.k_sym, self.frame_sym, self.wrench_sym]
        args += [self.cab_sym] if self.parametric else []
        xdot = self.rhs(*args)
        y = self.output(*args)
        u = ca.vertcat(self.wrench_sym, self.frame_sym)
        return ca.Function(
            "cab_jacobians",
            args,
            [
                ca.jacobian(xdot, self.x_sym),
                ca.jacobian(xdot, u),
                ca.jacobian(y, self.x_sym),
                ca.jacobian(y, u),
            ],
        )

    def linearize(self, x=None, k_z=None, name: str = "nonlinear") -> control.StateSpace:
        """Jacobian linearization at ``x`` (default: the equilibrium), as a named
        ``control.StateSpace`` with the signals of :func:`cabctl.linear.models.general_state_space`
        (inputs: wrench, then frame motion; outputs: the coordinates, accelerations,
        seat accelerations and strokes)."""
        x = self.equilibrium().state if x is None else np.asarray(x, float)
        k_z = self.passive_damping if k_z is None else np.asarray(k_z, float)
        A, B, C, D = (
            np.asarray(m)
            for m in self._jacobians(x, k_z, np.zeros(24), np.zeros(6), *self._own_cab)
        )
        keep = [
            i
            for i, n in enumerate(self.output_names)
            if not n.startswith(("mount_force", "damper_power"))
        ]
        import control

        return control.ss(
            A,
            B,
            C[keep],
            D[keep],
            states=list(STATES),
            inputs=[*FORCE_INPUTS, *FRAME_INPUTS],
            outputs=[self.output_names[i] for i in keep],
            name=name,
        )
