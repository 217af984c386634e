"""Pieces the damper laws share: per-mount values, the damper range, on-off switching."""

from __future__ import annotations

from abc import abstractmethod
from typing import ClassVar

import casadi as ca
import numpy as np

from cabctl.cab.params import CabParams
from cabctl.core.errors import ParameterError
from cabctl.core.signals import MOUNT_NAMES
from cabctl.core.validation import check_number
from controllers.protocol import ControlLaw, Step, damping_range

#: Default skyhook / groundhook coefficient per mount [N s/m]: on the default cab about 60 %
#: of critical damping in heave (4 x 3000 N s/m against 2 sqrt(K M) = 20.2 kN s/m).
DEFAULT_HOOK_DAMPING = 3000.0
#: Default stroke rate below which the continuous laws stop dividing by it [m/s].
DEFAULT_MIN_STROKE_RATE = 1e-4


def bounds(params: CabParams) -> tuple[np.ndarray, np.ndarray]:
    """The semi-active range of each mount, ``(k_min, k_max)`` [N s/m]."""
    return np.array(params.damping_min), np.array(params.damping_max)


def per_mount(name: str, value, unit: str, default=None) -> np.ndarray:
    """``value`` broadcast to the four mounts and checked non-negative (None: ``default``)."""
    if value is None:
        return np.array(default, dtype=float)
    try:
        values = np.broadcast_to(np.asarray(value, dtype=float), (4,)).copy()
    except (TypeError, ValueError):
        raise ParameterError(
            f"{name} = {value!r} [{unit}]: expected a number or one per mount (4)"
        ) from None
    for mount, v in zip(MOUNT_NAMES, values, strict=True):
        check_number(f"{name}[{mount}]", v, unit, nonnegative=True)
    return values


def on_off(condition, k_low, k_high):
    """``k_high`` where ``condition`` holds, else ``k_low`` (element-wise, CasADi)."""
    return ca.if_else(condition, k_high, k_low)


def mount_signal_names(prefix: str) -> tuple[str, ...]:
    """``prefix_<mount>`` for the four mounts and ``prefix_fraction``."""
    return (*(f"{prefix}_{m}" for m in MOUNT_NAMES), f"{prefix}_fraction")


def mount_signals(prefix: str, condition) -> dict:
    """The per-mount switching condition (0/1) and its mean, by the names of
    :func:`mount_signal_names`."""
    signals = {f"{prefix}_{m}": condition[i] for i, m in enumerate(MOUNT_NAMES)}
    signals[f"{prefix}_fraction"] = ca.sum1(condition) / 4
    return signals


def guarded_ratio(numerator, denominator, floor):
    """``|numerator| / max(|denominator|, floor)``: the continuous laws' division."""
    return ca.fabs(numerator) / ca.fmax(ca.fabs(denominator), floor)


class OnOffLaw(ControlLaw):
    """A law that sets each mount to its on-state damping where a condition holds, else to
    ``k_min``.

    A subclass names, in its class header, the field of its on-state damping (its one
    numeric field: per mount or for all [N s/m]; None: each mount's ``k_max``) and the
    prefix of its signals (``<prefix>_<mount>``, 1 where the condition holds, and
    ``<prefix>_fraction``), and implements :meth:`condition`::

        class ADD(OnOffLaw, on_field="k_on", signal_prefix="add_on"): ...
    """

    signal_prefix: ClassVar[str] = "on"
    switching: ClassVar[bool] = True

    def __init_subclass__(
        cls, on_field: str | None = None, signal_prefix: str | None = None, **kwargs
    ):
        super().__init_subclass__(**kwargs)
        if on_field is not None:
            cls.numeric_fields = (on_field,)
        if signal_prefix is not None:
            cls.signal_prefix = signal_prefix
        cls.signal_names = mount_signal_names(cls.signal_prefix)

    @abstractmethod
    def condition(self, sensors, parameters):
        """Where the damper goes to its on state (CasADi, one value per mount)."""

    def parameters(self, params: CabParams) -> dict:
        """``{<the on-state field>: damping per mount [N s/m]}``."""
        (name,) = self.numeric_fields
        return {name: per_mount(name, getattr(self, name), "N s/m", default=bounds(params)[1])}

    def symbolic_step(self, state, sensors, parameters, params, period) -> Step:
        (name,) = self.numeric_fields
        condition = self.condition(sensors, parameters)
        k = on_off(condition, damping_range(params)[0], parameters[name])
        return Step(k_command=k, signals=mount_signals(self.signal_prefix, condition))


__all__ = [
    "DEFAULT_HOOK_DAMPING",
    "DEFAULT_MIN_STROKE_RATE",
    "OnOffLaw",
    "bounds",
    "damping_range",
    "guarded_ratio",
    "mount_signal_names",
    "mount_signals",
    "on_off",
    "per_mount",
]
