"""Skyhook and groundhook: semi-active emulations of a damper hooked to the sky or the ground.

Every law here is written with CasADi operations, vectorised over the four mounts (SX vectors
of length 4, order :data:`cabctl.core.signals.MOUNT_NAMES`). Their numeric parameters travel in
the parameter vector, so a sweep over them does not recompile.

Sign convention
---------------
The mount stroke ``u`` is the element's *extension* (positive: rebound), ``v_rel =
sensors.stroke_rate = du/dt``. At the design pose the element axis ``n`` points from the frame
point up to the cab point, ``n ~ +z``, so to first order ``v_rel = v_abs - v_frame`` with
``v_abs = sensors.mount_velocity`` (cab attachment point) and ``v_frame =
sensors.frame_velocity``. The damper force on the cab is ``-k v_rel n``: along +z it is

    F_cab = -k v_rel,        and on the frame   F_frame = +k v_rel,       k >= 0.

It always dissipates, ``P = F_cab v_rel = -k v_rel^2 <= 0`` (the model's ``damper_power``).

* **Skyhook** (Karnopp): the ideal skyhook force on the cab is ``-k_sky v_abs``. Setting
  ``-k v_rel = -k_sky v_abs`` gives ``k = k_sky v_abs / v_rel``, which a passive-only damper
  can realise (``k >= 0``) exactly where ``v_abs v_rel > 0``. Elsewhere the best it can do is
  the least force, ``k_min``. On-off: ``k_sky`` there, ``k_min`` elsewhere.
* **Groundhook**: the ideal force on the frame is ``-k_ground v_frame``; ``+k v_rel =
  -k_ground v_frame`` gives ``k = -k_ground v_frame / v_rel >= 0`` where
  ``v_frame v_rel < 0``. The frame motion is prescribed here (no frame dynamics in
  :mod:`cabctl.model.nonlinear`), so groundhook can only be judged by what it does to the
  cab: it is a reference, not a candidate.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import casadi as ca

from cabctl.cab.params import CabParams
from cabctl.core.validation import check_number
from controllers.common import (
    DEFAULT_HOOK_DAMPING,
    DEFAULT_MIN_STROKE_RATE,
    OnOffLaw,
    bounds,
    damping_range,
    guarded_ratio,
    mount_signal_names,
    mount_signals,
    on_off,
    per_mount,
)
from controllers.protocol import ControlLaw, Step


def _hook_parameters(name: str, k_hook, min_stroke_rate, params: CabParams) -> dict:
    """The parameters of a continuous hook law, checked: the hook coefficient per mount
    [N s/m] and the stroke-rate floor of the division [m/s]."""
    return {
        name: per_mount(name, k_hook, "N s/m", default=bounds(params)[1]),
        "min_stroke_rate": check_number("min_stroke_rate", min_stroke_rate, "m/s", positive=True),
    }


@dataclass(frozen=True)
class SkyhookOnOff(OnOffLaw, on_field="k_sky", signal_prefix="skyhook_on"):
    """On-off skyhook (Karnopp): ``k_sky`` where ``v_abs v_rel > 0``, else ``k_min``.

    ``v_abs`` is the absolute vertical velocity of the cab attachment point, ``v_rel`` the
    stroke rate (extension rate); see the module docstring for the sign.

    Parameters
    ----------
    k_sky : float or tuple of 4 float or None
        The skyhook's on state [N s/m], per mount or for all; None (default): each mount's
        ``k_max``. The actuator clips it to ``k_min .. k_max``.

    Signals
    -------
    ``skyhook_on_<mount>`` (1 where the condition holds) and ``skyhook_on_fraction``.
    """

    k_sky: float | tuple[float, ...] | None = None
    label = "skyhook on-off"
    needs: ClassVar[tuple[str, ...]] = ("mount_velocity", "stroke_rate")

    def condition(self, sensors, parameters):
        return sensors.mount_velocity * sensors.stroke_rate > 0


@dataclass(frozen=True)
class SkyhookContinuous(ControlLaw):
    """Continuous (clipped) skyhook: ``k = k_sky v_abs / v_rel`` where ``v_abs v_rel > 0``.

    Elsewhere ``k_min``. The ratio is ``k_sky |v_abs| / max(|v_rel|, min_stroke_rate)``
    (guarded division, then at most ``k_max``): where ``|v_rel|`` is tiny the damper cannot
    make the skyhook force anyway and saturates. Where it can, the cab feels exactly the ideal
    (active) skyhook force ``-k_sky v_abs``; elsewhere only ``-k_min v_rel`` -- the
    semi-active emulation equals the ideal skyhook only where the damper can.

    Parameters
    ----------
    k_sky : float or tuple of 4 float
        Skyhook coefficient per mount [N s/m] (default 3000 N s/m: about 60 % of critical
        heave damping on the default cab).
    min_stroke_rate : float
        Floor of ``|v_rel|`` in the division [m/s] (default 1e-4 m/s).

    Signals
    -------
    ``skyhook_on_<mount>`` (1 where ``v_abs v_rel > 0``) and ``skyhook_on_fraction``.
    """

    k_sky: float | tuple[float, ...] = DEFAULT_HOOK_DAMPING
    min_stroke_rate: float = DEFAULT_MIN_STROKE_RATE

    numeric_fields: ClassVar[tuple[str, ...]] = ("k_sky", "min_stroke_rate")
    #: The clipped ratio is continuous where ``v_abs`` crosses zero; where ``v_rel`` does,
    #: the command jumps to ``k_min``, but the force ``k v_rel`` is zero there.
    switching: ClassVar[bool] = False
    signal_names: ClassVar[tuple[str, ...]] = mount_signal_names("skyhook_on")
    needs: ClassVar[tuple[str, ...]] = ("mount_velocity", "stroke_rate")
    label = "skyhook continuous"

    def parameters(self, params: CabParams) -> dict:
        """``{"k_sky": [N s/m] per mount, "min_stroke_rate": [m/s]}``."""
        return _hook_parameters("k_sky", self.k_sky, self.min_stroke_rate, params)

    def symbolic_step(self, state, sensors, parameters, params, period) -> Step:
        k_min, k_max = damping_range(params)
        v_abs, v_rel = sensors.mount_velocity, sensors.stroke_rate
        condition = v_abs * v_rel > 0
        ratio = guarded_ratio(v_abs, v_rel, parameters["min_stroke_rate"])
        k_sky = ca.fmin(parameters["k_sky"] * ratio, k_max)
        return Step(
            k_command=on_off(condition, k_min, k_sky),
            signals=mount_signals("skyhook_on", condition),
        )


@dataclass(frozen=True)
class Groundhook(ControlLaw):
    """Groundhook: emulate ``-k_ground v_frame`` on the frame side.

    ``k = k_ground |v_frame| / max(|v_rel|, min_stroke_rate)`` (at most ``k_max``) where
    ``v_frame v_rel < 0``, else ``k_min``; with ``on_off=True``, ``k_max`` there instead.
    ``v_frame`` is the vertical velocity of the frame point (module docstring: the frame is
    prescribed here, so this is a reference law).

    Parameters
    ----------
    k_ground : float or tuple of 4 float
        Groundhook coefficient per mount [N s/m] (default 3000 N s/m).
    min_stroke_rate : float
        Floor of ``|v_rel|`` in the division [m/s] (default 1e-4 m/s).
    on_off : bool
        Switch between ``k_min`` and ``k_max`` instead of the continuous ratio.

    Signals
    -------
    ``groundhook_on_<mount>`` and ``groundhook_on_fraction``.
    """

    k_ground: float | tuple[float, ...] = DEFAULT_HOOK_DAMPING
    min_stroke_rate: float = DEFAULT_MIN_STROKE_RATE
    on_off: bool = False

    numeric_fields: ClassVar[tuple[str, ...]] = ("k_ground", "min_stroke_rate")
    signal_names: ClassVar[tuple[str, ...]] = mount_signal_names("groundhook_on")
    needs: ClassVar[tuple[str, ...]] = ("frame_velocity", "stroke_rate")

    @property
    def switching(self) -> bool:  # type: ignore[override]
        """The on-off groundhook switches; the continuous one does not (as skyhook)."""
        return bool(self.on_off)

    def parameters(self, params: CabParams) -> dict:
        """``{"k_ground": [N s/m] per mount, "min_stroke_rate": [m/s]}``."""
        return _hook_parameters("k_ground", self.k_ground, self.min_stroke_rate, params)

    def symbolic_step(self, state, sensors, parameters, params, period) -> Step:
        k_min, k_max = damping_range(params)
        v_frame, v_rel = sensors.frame_velocity, sensors.stroke_rate
        condition = v_frame * v_rel < 0
        if self.on_off:
            k_on = k_max
        else:
            ratio = guarded_ratio(v_frame, v_rel, parameters["min_stroke_rate"])
            k_on = ca.fmin(parameters["k_ground"] * ratio, k_max)
        return Step(
            k_command=on_off(condition, k_min, k_on),
            signals=mount_signals("groundhook_on", condition),
        )

    @property
    def label(self) -> str:
        return "groundhook on-off" if self.on_off else "groundhook"


__all__ = ["Groundhook", "SkyhookContinuous", "SkyhookOnOff"]
