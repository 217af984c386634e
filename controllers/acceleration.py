"""Acceleration-driven laws: ADD and the mixed skyhook-ADD (SH-ADD).

Sign convention as in :mod:`controllers.hooks` (stroke = extension, ``v_rel = du/dt``).

* **ADD** (acceleration-driven damper, Savaresi et al. 2005): with ``a_abs =
  sensors.mount_acceleration``, ``m a = F_spring - k v_rel``; raising ``k`` reduces ``|a|``
  where ``a`` and ``-k v_rel`` have opposite signs, i.e. where ``a_abs v_rel > 0`` -- the same
  rule as the textbook's ``z_s'' (z_s' - z_u') > 0``, because our stroke is the extension
  ``z_s - z_u`` too.
* **SH-ADD** (Savaresi & Spelta 2007): skyhook where ``a^2 - alpha^2 v^2 <= 0`` (slow,
  velocity-dominated motion), ADD elsewhere (fast, acceleration-dominated motion), with
  ``alpha = 2 pi crossover_hz`` [rad/s].
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import casadi as ca
import numpy as np

from cabctl.cab.params import CabParams
from cabctl.core.validation import check_number
from cabctl.linear.models import heave_invariant_frequency
from controllers.common import (
    OnOffLaw,
    bounds,
    damping_range,
    mount_signal_names,
    mount_signals,
    on_off,
    per_mount,
)
from controllers.protocol import ControlLaw, Step


@dataclass(frozen=True)
class ADD(OnOffLaw, on_field="k_on", signal_prefix="add_on"):
    """Acceleration-driven damper (Savaresi et al. 2005): ``k_on`` where ``a_abs v_rel > 0``.

    Else ``k_min``. ``a_abs`` is the absolute vertical acceleration of the cab attachment
    point (at the damping applied during the previous control step), ``v_rel`` the stroke
    rate (module docstring for the sign).

    Parameters
    ----------
    k_on : float or tuple of 4 float or None
        Damping where ``a_abs v_rel > 0`` [N s/m]; None (default): each mount's ``k_max``.

    Signals
    -------
    ``add_on_<mount>`` and ``add_on_fraction``.
    """

    k_on: float | tuple[float, ...] | None = None
    label = "ADD"
    needs: ClassVar[tuple[str, ...]] = ("mount_acceleration", "stroke_rate")

    def condition(self, sensors, parameters):
        return sensors.mount_acceleration * sensors.stroke_rate > 0


@dataclass(frozen=True)
class SHADD(ControlLaw):
    """Mixed skyhook-ADD (Savaresi & Spelta 2007), per mount.

    With ``v = v_abs``, ``a = a_abs`` and ``alpha = 2 pi crossover_hz``: where
    ``a^2 - alpha^2 v^2 <= 0`` the skyhook rule (``k_on`` where ``v v_rel > 0``), elsewhere
    the ADD rule (``k_on`` where ``a v_rel > 0``); ``k_min`` otherwise. For a harmonic
    motion at ``omega``, ``|a| = omega |v|``: the law is skyhook below ``alpha`` and ADD
    above it -- the crossover of the two laws' filtering. Savaresi and Spelta put ``alpha``
    where the skyhook and ADD responses cross; the default here is the cab's heave invariant
    frequency (:func:`cabctl.linear.models.heave_invariant_frequency`, 1.83 Hz on the default cab),
    where damping stops helping and starts hurting.

    Parameters
    ----------
    crossover_hz : float or None
        Crossover frequency [Hz]; None (default): the heave invariant frequency.
    k_on : float or tuple of 4 float or None
        Damping where the regime's rule says on [N s/m]; None (default): ``k_max``.

    Signals
    -------
    ``shadd_on_<mount>``, ``shadd_on_fraction`` and ``shadd_add_fraction`` (the share of the
    mounts in the ADD regime).
    """

    crossover_hz: float | None = None
    k_on: float | tuple[float, ...] | None = None

    numeric_fields: ClassVar[tuple[str, ...]] = ("crossover_hz", "k_on")
    switching: ClassVar[bool] = True
    signal_names: ClassVar[tuple[str, ...]] = (
        *mount_signal_names("shadd_on"),
        "shadd_add_fraction",
    )
    needs: ClassVar[tuple[str, ...]] = ("mount_velocity", "mount_acceleration", "stroke_rate")
    label = "SH-ADD"

    def crossover(self, params: CabParams) -> float:
        """The crossover frequency [Hz]."""
        if self.crossover_hz is None:
            return heave_invariant_frequency(params)
        return check_number("crossover_hz", self.crossover_hz, "Hz", positive=True)

    def parameters(self, params: CabParams) -> dict:
        """``{"k_on": [N s/m] per mount, "crossover_hz": [Hz]}``."""
        return {
            "k_on": per_mount("k_on", self.k_on, "N s/m", default=bounds(params)[1]),
            "crossover_hz": self.crossover(params),
        }

    def symbolic_step(self, state, sensors, parameters, params, period) -> Step:
        v, a, v_rel = sensors.mount_velocity, sensors.mount_acceleration, sensors.stroke_rate
        alpha = 2 * np.pi * parameters["crossover_hz"]  # [rad/s]
        add_regime = a**2 - alpha**2 * v**2 > 0
        condition = ca.if_else(add_regime, a * v_rel > 0, v * v_rel > 0)
        signals = mount_signals("shadd_on", condition)
        signals["shadd_add_fraction"] = ca.sum1(add_regime) / 4
        k = on_off(condition, damping_range(params)[0], parameters["k_on"])
        return Step(k_command=k, signals=signals)


__all__ = ["ADD", "SHADD"]
