"""The Lyapunov-derivative-triggered k_z raise: the paper's suppression method 1, online.

The law watches the energy of the three oscillating subsystems of Eq. 10 -- lateral-roll
``(y, theta)``, longitudinal-pitch ``(x, psi)`` and vertical ``(z)`` -- through a Lyapunov
function ``V_s`` of each and its time derivative ``dV_s/dt`` *along the nonlinear model*
(:mod:`cabctl.lyapunov`). Energy that keeps growing over a window of the order of a mode
period means resonance build-up or instability, and then, following the paper ("it is
necessary to increase the damping coefficient k_z"), the law raises k_z on all four mounts
(each of the three subsystems is damped by all four) and releases it after a hold time once
the energy has stopped growing.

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
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import casadi as ca
import numpy as np

from cabctl.errors import ParameterError, check_choice, check_number
from cabctl.lyapunov import LYAPUNOV_FUNCTIONS, SUBSYSTEMS, lyapunov_functions
from cabctl.params import CabParams
from controllers.common import bounds
from controllers.protocol import ControlLaw, Step

#: Units and checks of the numeric fields of :class:`LyapunovTriggered`.
_CHECKS = {
    "k_low": ("N s/m", {"nonnegative": True}),
    "k_high": ("N s/m", {"nonnegative": True}),
    "window_s": ("s", {"positive": True}),
    "threshold_per_s": ("1/s", {"positive": True}),
    "persist_s": ("s", {"nonnegative": True}),
    "release_threshold_per_s": ("1/s", {}),
    "hold_s": ("s", {"nonnegative": True}),
    "energy_floor": ("J", {"positive": True}),
}
_N = len(SUBSYSTEMS)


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
        (coupled modes of the general model at ``k_low``).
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
        ``"energy"`` (default) or ``"paper"`` (Eq. 12), :mod:`cabctl.lyapunov`.

    Signals
    -------
    ``V_<subsystem>``, ``dV_dt_<subsystem>``, ``growth_rate`` (``g`` [1/s]) and ``raised``
    (0/1).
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

    state_sizes: ClassVar[dict[str, int]] = {
        "rate_stage_1": _N,  # <dV/dt>, first filter stage
        "rate_average": _N,  # <dV/dt>
        "energy_stage_1": _N,  # <V>, first filter stage
        "energy_average": _N,  # <V>
        "raised": 1,  # the latch, 0 or 1
        "time_above": 1,  # how long g has been above the threshold [s]
        "time_calm": 1,  # how long g has been at or below the release threshold [s]
    }
    signal_names: ClassVar[tuple[str, ...]] = (
        *(f"V_{s}" for s in SUBSYSTEMS),
        *(f"dV_dt_{s}" for s in SUBSYSTEMS),
        "growth_rate",
        "raised",
    )
    numeric_fields: ClassVar[tuple[str, ...]] = tuple(_CHECKS)

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(
            self, "lyapunov", check_choice("lyapunov", self.lyapunov, LYAPUNOV_FUNCTIONS)
        )
        for name, (unit, kw) in _CHECKS.items():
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

    def window(self, cab: CabParams) -> float:
        """The averaging window [s] for the cab."""
        if self.window_s is not None:
            return float(self.window_s)
        from cabctl.modes import coupled_modes

        k_low = self.damping_levels(cab)[0]
        ms = coupled_modes(cab.with_damping(k_low))
        slowest = min(ms.by_motion(m).natural_frequency_hz for m in ("roll", "pitch"))
        return 1.0 / slowest

    def damping_levels(self, cab: CabParams) -> tuple[np.ndarray, np.ndarray]:
        """``(k_low, k_high)`` per mount [N s/m]."""
        k_min, k_max = bounds(cab)
        low = k_min if self.k_low is None else np.full(4, float(self.k_low))
        high = k_max if self.k_high is None else np.full(4, float(self.k_high))
        return low, high

    def parameters(self, cab: CabParams) -> dict:
        """Damping levels per mount [N s/m], window [s], thresholds [1/s], persist and
        hold times [s], energy floor [J]."""
        low, high = self.damping_levels(cab)
        window = self.window(cab)
        return {
            "k_low": low,
            "k_high": high,
            "window_s": window,
            "threshold_per_s": self.threshold_per_s,
            "persist_s": self.persist_s,
            "release_threshold_per_s": self.release_threshold_per_s,
            "hold_s": 2 * window if self.hold_s is None else float(self.hold_s),
            "energy_floor": self.energy_floor,
        }

    def symbolic_step(self, state, sensors, parameters, cab, period) -> Step:
        p = parameters
        V_fun = lyapunov_functions(cab, self.lyapunov)
        x_sym = ca.SX.sym("x", 12)
        gradient = ca.Function("dV_dx", [x_sym], [ca.jacobian(V_fun(x_sym), x_sym)])
        V = V_fun(sensors.x)
        dV_dt = gradient(sensors.x) @ sensors.xdot  # along the model, at the applied k_z
        # exact first-order step of time constant T_w / 2
        alpha = 1 - ca.exp(-2 * period / p["window_s"])

        def smooth(previous, value):
            return previous + alpha * (value - previous)

        rate_1 = smooth(state["rate_stage_1"], dV_dt)
        rate_avg = smooth(state["rate_average"], rate_1)
        energy_1 = smooth(state["energy_stage_1"], V)
        energy_avg = smooth(state["energy_average"], energy_1)
        g = ca.mmax(rate_avg / ca.fmax(energy_avg, p["energy_floor"]))
        raised = state["raised"]
        above = ca.if_else(g > p["threshold_per_s"], state["time_above"] + period, 0)
        calm = ca.if_else(g <= p["release_threshold_per_s"], state["time_calm"] + period, 0)
        rise = ca.logic_and(raised < 0.5, above >= p["persist_s"])
        fall = ca.logic_and(raised > 0.5, calm >= p["hold_s"])
        raised = ca.if_else(rise, 1, ca.if_else(fall, 0, raised))
        calm = ca.if_else(rise, 0, calm)
        signals = {f"V_{s}": V[i] for i, s in enumerate(SUBSYSTEMS)}
        signals.update({f"dV_dt_{s}": dV_dt[i] for i, s in enumerate(SUBSYSTEMS)})
        signals.update(growth_rate=g, raised=raised)
        return Step(
            k_command=p["k_low"] + raised * (p["k_high"] - p["k_low"]),
            state={
                "rate_stage_1": rate_1,
                "rate_average": rate_avg,
                "energy_stage_1": energy_1,
                "energy_average": energy_avg,
                "raised": raised,
                "time_above": above,
                "time_calm": calm,
            },
            signals=signals,
        )


__all__ = ["LyapunovTriggered"]
