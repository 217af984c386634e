"""Floquet stability of the cab under periodic frame motion.

The nonlinear cab (:class:`cabctl.model.CabModel`) driven by a steady :class:`~cabctl.
excitation.Sine` -- ``A_i sin(2 pi f t + phi_i)`` at every mount along one axis, the ramp
left out, since a periodic orbit is the state after it -- with fixed dampers has a periodic
steady response. Its Floquet multipliers (:mod:`cabctl.floquet.orbits`) say whether that
response is stable, and if not, how fast a disturbance grows (``ln|mu|_max / T``) and in
which motion: a parametric roll is a roll-dominated multiplier leaving through -1 (the cab
rolling at half the excitation frequency).

The period map takes RK4 steps of at most :data:`MAX_STEP_S` (the simulation's own step),
the state and its sensitivity matrix together, in one compiled C loop per cab and axis.
Accuracy, measured against 4x finer steps on the default cab under 35 mm of heave: an
orbit that stays off the end stops has its multipliers to 1e-12; one that strikes the
stops (a kink in the force, whose contact instants fall between steps) to about 1e-3
relative.

Where several periodic responses coexist (a resonance bent over by the progressive
stops: between its folds, a large and a small orbit and an unstable one between them),
Newton's method finds the one nearest its guess; :func:`stability` starts from the design
pose unless given ``x_guess``, for example the end state of a simulation.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from cabctl.errors import ParameterError
from cabctl.excitation import Excitation, Sine
from cabctl.floquet.orbits import PeriodicOrbit, multiplier_kind, shoot
from cabctl.params import CabParams
from cabctl.signals import AXES, DOF, STATES

#: Largest RK4 step of the cab's period map [s]: the simulation's default step.
MAX_STEP_S = 1e-3


@dataclass(frozen=True, eq=False)
class Stability:
    """The Floquet verdict on the cab's periodic response.

    Attributes
    ----------
    orbit : PeriodicOrbit
        The periodic orbit (state at phase zero, monodromy, multipliers).
    damping : ndarray
        The fixed k_z of each mount [N s/m].
    excitation : Sine
        The forcing.
    motion : str
        The motion the critical multiplier's eigenvector lies in (``"roll"``, ``"heave"``,
        ...; :func:`cabctl.modes.motion_name`).
    """

    orbit: PeriodicOrbit
    damping: np.ndarray
    excitation: Sine
    motion: str

    @property
    def multipliers(self) -> np.ndarray:
        """Floquet multipliers, largest modulus first."""
        return self.orbit.multipliers

    @property
    def max_multiplier(self) -> float:
        """``|mu|_max`` [-]."""
        return self.orbit.max_multiplier

    @property
    def growth_rate_per_s(self) -> float:
        """``ln|mu|_max / T`` [1/s]: positive, a disturbance grows."""
        return self.orbit.growth_rate_per_s

    @property
    def period_s(self) -> float:
        """The forcing period ``T`` [s]."""
        return self.orbit.period

    @property
    def stable(self) -> bool:
        """Whether the periodic response is stable."""
        return self.orbit.stable

    @property
    def kind(self) -> str:
        """How the critical multiplier sits: period doubling, fold or complex pair."""
        return multiplier_kind(self.multipliers[0])

    def to_dict(self) -> dict:
        """JSON-ready summary."""
        return {
            "excitation": self.excitation.describe(),
            "damping_n_s_m": self.damping.tolist(),
            "period_s": self.period_s,
            "max_multiplier": self.max_multiplier,
            "growth_rate_per_s": self.growth_rate_per_s,
            "stable": self.stable,
            "critical_motion": self.motion,
            "critical_kind": self.kind,
            "multipliers": [[float(m.real), float(m.imag)] for m in self.multipliers],
            "orbit_residual": self.orbit.residual,
        }


def check_periodic(excitation) -> Sine:
    """``excitation`` if it is a steady sine, else a ParameterError saying why."""
    if isinstance(excitation, Sine):
        return excitation
    kind = getattr(excitation, "kind", type(excitation).__name__)
    if isinstance(excitation, Excitation):
        raise ParameterError(
            f"excitation = {kind!r}: Floquet analysis needs a periodic excitation, a steady "
            "sine; a road, a bump or a sweep has no period (simulate it instead)"
        )
    raise ParameterError(f"excitation = {excitation!r}: expected a cabctl.excitation.Sine")


def resolve_damping(params: CabParams, damping) -> np.ndarray:
    """The fixed k_z of each mount [N s/m]: ``None`` the cab's passive dampers, ``"soft"``
    / ``"hard"`` the ends of the semi-active range, one number or four."""
    if damping is None:
        return np.array(params.damping)
    if isinstance(damping, str):
        if damping not in ("soft", "hard"):
            raise ParameterError(
                f"damping = {damping!r}: expected 'soft', 'hard', a number or 4 numbers [N s/m]"
            )
        return np.array(params.damping_min if damping == "soft" else params.damping_max)
    return np.array(params.with_damping(damping).damping)


@functools.lru_cache(maxsize=16)
def forced_rhs(params: CabParams, axis: str, bump_stops: bool = True) -> ca.Function:
    """``(x, t, p) -> dx/dt`` of the cab under sine frame motion along ``axis``;
    ``p = (omega [rad/s], a_c (4) [m], a_s (4) [m], k_z (4) [N s/m])``: mount ``i`` moves
    ``a_c,i sin(omega t) + a_s,i cos(omega t)``."""
    from cabctl.model import CabModel

    model = CabModel(params, bump_stops=bump_stops)
    x, t, p = ca.SX.sym("x", 12), ca.SX.sym("t"), ca.SX.sym("p", 13)
    omega, a_c, a_s, k = p[0], p[1:5], p[5:9], p[9:13]
    s, c = ca.sin(omega * t), ca.cos(omega * t)
    disp = a_c * s + a_s * c
    vel = omega * (a_c * c - a_s * s)
    j = AXES.index(axis)
    frame_d, frame_v = ca.SX.zeros(3, 4), ca.SX.zeros(3, 4)
    frame_d[j, :] = disp.T
    frame_v[j, :] = vel.T
    frame = ca.vertcat(ca.reshape(frame_d, 12, 1), ca.reshape(frame_v, 12, 1))
    xdot = model.rhs(x, k, frame, ca.DM.zeros(6))
    return ca.Function("cab_forced", [x, t, p], [xdot], ["x", "t", "p"], ["xdot"])


#: RK4 steps per compiled call of the period map [-]: a period is a whole number of calls.
CHUNK_STEPS = 32


@functools.lru_cache(maxsize=16)
def _variational_chunk(params: CabParams, axis: str, bump_stops: bool):
    """:data:`CHUNK_STEPS` RK4 steps of the forced cab with its sensitivity matrix, one
    compiled C loop (:mod:`cabctl.compile`) for every forcing and step size:
    ``(z = [x; vec(Phi)], t, p, h) -> (z, t)`` with ``Phi = dx/dx0`` stepped by RK4 of the
    variational equations (exactly the derivative of the RK4 map)."""
    from cabctl.compile import compiled_chain

    rhs = forced_rhs(params, axis, bump_stops)
    x, t, p, h = ca.SX.sym("x", 12), ca.SX.sym("t"), ca.SX.sym("p", 13), ca.SX.sym("h")
    phi = ca.SX.sym("phi", 12, 12)

    def f(xi, ti):
        return rhs(xi, ti, p)

    k1 = f(x, t)
    k2 = f(x + 0.5 * h * k1, t + 0.5 * h)
    k3 = f(x + 0.5 * h * k2, t + 0.5 * h)
    k4 = f(x + h * k3, t + h)
    x_next = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    phi_next = ca.jtimes(x_next, x, phi)  # (dx_next/dx) Phi: forward mode, 12 directions
    z = ca.vertcat(x, ca.reshape(phi, 144, 1))
    z_next = ca.vertcat(x_next, ca.reshape(phi_next, 144, 1))
    step = ca.Function(
        f"cab_variational_{axis}",
        [z, t, p, h],
        [z_next, t + h],
        ["z", "t", "p", "h"],
        ["z_next", "t_next"],
        {"cse": True},
    )
    return compiled_chain(step, CHUNK_STEPS, {0: 0, 1: 1}, constant=(2, 3))


def compiled_period_map(params, axis: str, bump_stops: bool, period_s: float):
    """``(evaluate(x0, T, p) -> (x(T), M), steps)``: the cab's period map, steps of at
    most :data:`MAX_STEP_S`, a whole number of compiled :data:`CHUNK_STEPS`-step calls."""
    chunk = _variational_chunk(params, axis, bool(bump_stops))
    calls = math.ceil(steps_for(period_s) / CHUNK_STEPS)
    steps = calls * CHUNK_STEPS

    def evaluate(x0, T, p):
        h = T / steps
        z = np.concatenate([np.asarray(x0, dtype=float), np.eye(12).ravel(order="F")])
        t = 0.0
        for _ in range(calls):
            z_dm, t_dm = chunk(z, t, p, h)
            z, t = np.asarray(z_dm, dtype=float).ravel(), float(t_dm)
        return z[:12], z[12:].reshape(12, 12, order="F")

    return evaluate, steps


def forcing_parameters(excitation: Sine, damping: np.ndarray) -> np.ndarray:
    """The ``p`` of :func:`forced_rhs` for a sine and the dampers."""
    a = excitation.amplitudes
    phi = excitation.mount_phases
    omega = 2 * math.pi * excitation.frequency_hz
    return np.concatenate([[omega], a * np.cos(phi), a * np.sin(phi), damping])


def steps_for(period_s: float) -> int:
    """RK4 steps per period: steps of at most :data:`MAX_STEP_S`, at least 100."""
    return max(100, math.ceil(period_s / MAX_STEP_S))


def stability(
    params: CabParams,
    excitation: Sine,
    damping=None,
    *,
    x_guess=None,
    bump_stops: bool = True,
) -> Stability:
    """Floquet stability of the cab's periodic response to a steady sine.

    Parameters
    ----------
    params : CabParams
        The cab.
    excitation : Sine
        The periodic frame motion (its ramp is left out).
    damping : None, "soft", "hard", float or 4 floats
        Fixed k_z [N s/m]: None the cab's passive dampers, "soft"/"hard" k_min/k_max.
    x_guess : array_like (12), optional
        Guess of the orbit's state at phase zero; default the design pose.
    bump_stops : bool
        Include the end stops.

    Raises
    ------
    ParameterError
        The excitation is not a steady sine, or the damping is invalid.
    SimulationError
        The orbit search did not converge (the message says what to try).
    """
    sine = check_periodic(excitation)
    k = resolve_damping(params, damping)
    period = 1.0 / sine.frequency_hz
    guess = np.zeros(12) if x_guess is None else np.asarray(x_guess, dtype=float)
    period_map, steps = compiled_period_map(params, sine.axis, bump_stops, period)
    orbit = shoot(period_map, period, guess, forcing_parameters(sine, k), steps)
    return Stability(orbit, k, sine, critical_motion(params, orbit))


def critical_motion(params: CabParams, orbit: PeriodicOrbit) -> str:
    """The motion of the critical multiplier's eigenvector: its displacement part weighted
    by mass and inertia, named as a mode is (:func:`cabctl.modes.motion_name`)."""
    from cabctl.modes import motion_name

    mu, vectors = np.linalg.eig(orbit.monodromy)
    v = vectors[:, int(np.argmax(np.abs(mu)))]
    q = v[: len(DOF)]
    weights = np.array([params.mass] * 3 + list(np.diag(params.inertia_matrix)))
    energy = weights * np.abs(q) ** 2
    if not energy.sum() > 0:  # a rate-only vector: use the rates
        q = v[len(DOF) : len(STATES)]
        energy = weights * np.abs(q) ** 2
    return motion_name(q, energy / energy.sum())
