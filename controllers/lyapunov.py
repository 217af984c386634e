"""The Lyapunov-derivative-triggered k_z raise: the paper's suppression method 1, online.

The law watches the energy of the three oscillating subsystems of Eq. 10 -- lateral-roll
``(y, theta)``, longitudinal-pitch ``(x, psi)`` and vertical ``(z)`` -- through a Lyapunov
function ``V_s`` of each and its time derivative ``dV_s/dt`` *along the nonlinear model*,
derived symbolically (``jacobian(V_s, x) @ f(x, k_z, frame)``). Energy that keeps growing
over a window of the order of a mode period means resonance build-up or instability, and
then, following the paper ("it is necessary to increase the damping coefficient k_z"), the
law raises k_z on all four mounts (each of the three subsystems is damped by all four) and
releases it after a hold time once the energy has stopped growing.

Detector, every control period ``T_c``:

1. ``V_s`` and ``dV_s/dt`` at the current state and applied damping;
2. averages over the window ``T_w``: ``<V_s>``, ``<dV_s/dt>``, each through two cascaded
   first-order filters of time constant ``T_w / 2`` (the ripple of a steady oscillation at
   2 x its frequency is cut about 6x more than by one filter of ``T_w``, with the same lag);
3. growth rate ``g_s = <dV_s/dt> / max(<V_s>, V_floor)`` [1/s]; decision signal
   ``g = max_s g_s`` (the relative rate at which the fastest-growing subsystem gains energy);
4. latch with hysteresis: raise after ``g > threshold`` for ``persist_s``; release after
   ``g <= release_threshold`` for ``hold_s``. No chattering: between the two it keeps its
   state, and it cannot switch twice within ``hold_s``.

Lyapunov functions. ``"energy"`` (default): ``V_s = 1/2 (q_s'^T M_s q_s' + q_s^T K_s q_s)``,
the quadratic energy of the subsystem's coordinates with the mass and stiffness blocks of
the general linear model at equilibrium (preload included) -- dimensionally consistent [J],
and for the unforced linear cab ``dV/dt = -q'^T D q' <= 0``. ``"paper"``: Eq. 12,
``V3 = x^2 + V_x^2 + psi^2 + omega_psi^2``, ``V4 = y^2 + V_y^2 + theta^2 + omega_theta^2``
(and ``z^2 + V_z^2`` for the vertical subsystem), which adds m^2 to (m/s)^2 and rad^2; its
derivative is taken symbolically too -- the paper's Eq. 13/14 are not the time derivatives
of Eq. 12 (:func:`paper_eq14` and ``tests/test_lyapunov.py`` show the difference).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import casadi as ca
import numpy as np

from cabctl.errors import ParameterError, check_number
from cabctl.linear import general_model, natural_frequencies
from cabctl.model import STATES, CabModel
from cabctl.params import CabParams
from cabctl.signals import DOF
from controllers.base import ControlLaw, DamperActuator, Sensors, Step, bounds

#: The watched subsystems and their coordinates.
SUBSYSTEMS = {
    "lateral_roll": ("y", "theta"),
    "longitudinal_pitch": ("x", "psi"),
    "vertical": ("z",),
}
LYAPUNOV_FUNCTIONS = ("energy", "paper")


def lyapunov_functions(params: CabParams, kind: str = "energy") -> ca.Function:
    """``V(x) -> (V_lateral_roll, V_longitudinal_pitch, V_vertical)`` as a CasADi function."""
    if kind not in LYAPUNOV_FUNCTIONS:
        raise ParameterError(f"lyapunov = {kind!r}: must be one of {', '.join(LYAPUNOV_FUNCTIONS)}")
    x = ca.SX.sym("x", 12)
    model = general_model(params) if kind == "energy" else None
    values = []
    for dofs in SUBSYSTEMS.values():
        idx = [DOF.index(d) for d in dofs]
        q, v = x[idx], x[[6 + i for i in idx]]
        if kind == "energy":
            M = ca.DM(model.mass[np.ix_(idx, idx)])
            K = ca.DM(model.stiffness[np.ix_(idx, idx)])
            values.append(0.5 * (ca.bilin(M, v, v) + ca.bilin(K, q, q)))
        else:
            values.append(ca.sumsqr(q) + ca.sumsqr(v))
    return ca.Function("lyapunov", [x], [ca.vertcat(*values)], ["x"], ["V"])


def lyapunov_derivative(params: CabParams, kind: str = "energy") -> ca.Function:
    """``(x, k_z, frame) -> (V, dV/dt)`` per subsystem, ``dV/dt`` along the nonlinear model."""
    model = CabModel(params)
    V = lyapunov_functions(params, kind)
    x, k, frame = model.x_sym, model.k_sym, model.frame_sym
    values = V(x)
    rate = ca.jacobian(values, x) @ model.rhs(x, k, frame, ca.DM.zeros(6))
    return ca.Function(
        "lyapunov_rate", [x, k, frame], [values, rate], ["x", "k_z", "frame"], ["V", "dV_dt"]
    )


def paper_eq14(x, params: CabParams) -> float:
    """The paper's Eq. 14 for dV4/dt, as printed (symmetric-layout coefficients)."""
    x = np.asarray(x, float)
    y, th, vy, wth = x[STATES.index("y")], x[3], x[7], x[9]
    M, Jx = params.mass, params.inertia_matrix[0, 0]
    z0 = float(-params.positions[:, 2].mean())
    y0 = float(np.abs(params.positions[:, 1]).mean())
    kxy = float(params.bushing_damping.mean())
    cxy = float(params.bushing_stiffness.mean())
    kz = float(params.damping.mean())
    lam = natural_frequencies(params)
    return (
        -4 * kxy * (z0 / Jx * vy * wth + vy**2 / M + z0 / M * vy * wth + z0**2 / Jx * wth**2)
        - 4 * cxy * (vy * th / M + z0 / Jx * y * wth)
        - 4 * kz * y0**2 / Jx * wth**2
        + y * vy
        + th * wth
        - lam["lambda2"] ** 2 * y * vy
        - lam["lambda4"] ** 2 * th * wth
    )


@dataclass(frozen=True)
class LyapunovTriggered(ControlLaw):
    """Raise ``k_z`` when the subsystems' Lyapunov functions keep growing.

    Parameters
    ----------
    k_low : float or None
        Damping while calm [N s/m]; None: each mount's ``k_min``.
    k_high : float or None
        Damping while triggered [N s/m]; None: each mount's ``k_max``.
    window_s : float or None
        Averaging window ``T_w`` [s]; None: one period of the slowest roll/pitch mode
        (Eq. 11 ... coupled modes of the general model at ``k_low``).
    threshold_per_s : float
        Growth rate that triggers [1/s] (0.05: energy growing by 5 % per second).
    persist_s : float
        How long the growth rate must stay above the threshold before k_z rises [s].
    release_threshold_per_s : float
        Growth rate at or below which the oscillation counts as calm [1/s]. Not 0: a steady
        forced oscillation's averaged dV/dt still ripples about zero (by +-0.03 1/s for the
        default cab's heave at 0.85 Hz), so "non-positive" has to mean "within that
        ripple", or the law would never release.
    hold_s : float or None
        How long it must stay calm before k_z is released [s]; None: two windows.
    energy_floor : float
        Smallest averaged energy used as the denominator of the growth rate [J] ([-] for
        the paper's V); keeps numerical noise at rest from triggering.
    lyapunov : str
        ``"energy"`` (default) or ``"paper"`` (Eq. 12).
    actuator : DamperActuator
        The damper valve.
    """

    k_low: float | None = None
    k_high: float | None = None
    window_s: float | None = None
    threshold_per_s: float = 0.05
    persist_s: float = 0.5
    release_threshold_per_s: float = 0.03
    hold_s: float | None = None
    energy_floor: float = 0.02
    lyapunov: str = "energy"
    actuator: DamperActuator = field(default_factory=DamperActuator)

    n_states: ClassVar[int] = 15  # 2-stage <dV/dt> (6), 2-stage <V> (6), raised, above, calm
    signal_names: ClassVar[tuple[str, ...]] = (
        "V_lateral_roll",
        "V_longitudinal_pitch",
        "V_vertical",
        "dV_dt_lateral_roll",
        "dV_dt_longitudinal_pitch",
        "dV_dt_vertical",
        "growth_rate",
        "raised",
    )
    numeric_fields: ClassVar[tuple[str, ...]] = (
        "k_low",
        "k_high",
        "window_s",
        "threshold_per_s",
        "persist_s",
        "release_threshold_per_s",
        "hold_s",
        "energy_floor",
    )

    def __post_init__(self) -> None:
        if self.lyapunov not in LYAPUNOV_FUNCTIONS:
            raise ParameterError(
                f"lyapunov = {self.lyapunov!r}: must be one of {', '.join(LYAPUNOV_FUNCTIONS)}"
            )
        for name, unit, kw in (
            ("k_low", "N s/m", {"nonnegative": True}),
            ("k_high", "N s/m", {"nonnegative": True}),
            ("window_s", "s", {"positive": True}),
            ("threshold_per_s", "1/s", {"positive": True}),
            ("persist_s", "s", {"nonnegative": True}),
            ("release_threshold_per_s", "1/s", {}),
            ("hold_s", "s", {"nonnegative": True}),
            ("energy_floor", "J", {"positive": True}),
        ):
            value = getattr(self, name)
            if value is not None:
                check_number(name, value, unit, **kw)
        if self.release_threshold_per_s > self.threshold_per_s:
            raise ParameterError(
                f"release_threshold_per_s = {self.release_threshold_per_s:g} [1/s] exceeds "
                f"threshold_per_s = {self.threshold_per_s:g} [1/s]"
            )

    @property
    def label(self) -> str:
        return "Lyapunov-triggered" + (" (paper V)" if self.lyapunov == "paper" else "")

    def window(self, params: CabParams) -> float:
        """The averaging window [s] for ``params``."""
        if self.window_s is not None:
            return float(self.window_s)
        from cabctl.modes import coupled_modes

        k_low = self.damping_levels(params)[0]
        ms = coupled_modes(params.with_damping(k_low))
        slowest = min(ms.by_motion(m).natural_frequency_hz for m in ("roll", "pitch"))
        return 1.0 / slowest

    def damping_levels(self, params: CabParams) -> tuple[np.ndarray, np.ndarray]:
        """``(k_low, k_high)`` per mount [N s/m]."""
        k_min, k_max = bounds(params)
        low = k_min if self.k_low is None else np.full(4, float(self.k_low))
        high = k_max if self.k_high is None else np.full(4, float(self.k_high))
        return low, high

    def parameters(self, params: CabParams) -> np.ndarray:
        low, high = self.damping_levels(params)
        window = self.window(params)
        hold = 2 * window if self.hold_s is None else float(self.hold_s)
        return np.concatenate(
            [
                low,
                high,
                [
                    window,
                    self.threshold_per_s,
                    self.persist_s,
                    self.release_threshold_per_s,
                    hold,
                    self.energy_floor,
                ],
            ]
        )

    def symbolic_step(self, z, sensors: Sensors, theta, params: CabParams, period) -> Step:
        low, high = theta[0:4], theta[4:8]
        window, threshold, persist, release, hold, floor = (theta[8 + i] for i in range(6))
        V_fun = lyapunov_functions(params, self.lyapunov)
        x_sym = ca.SX.sym("x", 12)
        gradient = ca.Function("dV_dx", [x_sym], [ca.jacobian(V_fun(x_sym), x_sym)])
        V = V_fun(sensors.x)
        dV_dt = gradient(sensors.x) @ sensors.xdot  # along the model, at the applied k_z
        alpha = 1 - ca.exp(-2 * period / window)  # exact first-order step, time constant T_w/2
        rate_1 = z[0:3] + alpha * (dV_dt - z[0:3])
        rate_avg = z[3:6] + alpha * (rate_1 - z[3:6])
        V_1 = z[6:9] + alpha * (V - z[6:9])
        V_avg = z[9:12] + alpha * (V_1 - z[9:12])
        growth = rate_avg / ca.fmax(V_avg, floor)
        g = ca.mmax(growth)
        raised, above, calm = z[12], z[13], z[14]
        above = ca.if_else(g > threshold, above + period, 0)
        calm = ca.if_else(g <= release, calm + period, 0)
        rise = ca.logic_and(raised < 0.5, above >= persist)
        fall = ca.logic_and(raised > 0.5, calm >= hold)
        raised = ca.if_else(rise, 1, ca.if_else(fall, 0, raised))
        calm = ca.if_else(rise, 0, calm)
        k_command = low + raised * (high - low)
        z_next = ca.vertcat(rate_1, rate_avg, V_1, V_avg, raised, above, calm)
        return Step(z_next, k_command, ca.vertcat(V, dV_dt, g, raised))

    def structure_key(self) -> str:
        return f"LyapunovTriggered[{self.lyapunov}, {self.actuator!r}]"
