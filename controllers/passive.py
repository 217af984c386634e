"""Passive dampers: fixed ``k_z`` per mount, and the two ends of the semi-active range."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from cabctl.cab.params import CabParams
from cabctl.core.errors import ParameterError
from controllers.common import bounds, per_mount
from controllers.protocol import ControlLaw, Step


@dataclass(frozen=True)
class Passive(ControlLaw):
    """Fixed damping ``k_z`` per mount [N s/m] (default: the cab's passive values).

    Not semi-active: the value is applied as is, even outside ``k_min .. k_max``.

    Parameters
    ----------
    k_z : float or tuple of 4 float or None
        Damping of every mount or of each [N s/m]; None: the cab's ``damping``.
    """

    k_z: float | tuple[float, ...] | None = None

    semi_active: ClassVar[bool] = False
    needs: ClassVar[tuple[str, ...]] = ()
    switching: ClassVar[bool] = False
    numeric_fields: ClassVar[tuple[str, ...]] = ("k_z",)

    def parameters(self, params: CabParams) -> dict:
        """``{"k_z": damping per mount [N s/m]}``."""
        return {"k_z": per_mount("k_z", self.k_z, "N s/m", default=params.damping)}

    def symbolic_step(self, state, sensors, parameters, params, period) -> Step:
        return Step(k_command=parameters["k_z"])

    def initial_damping(self, params: CabParams) -> np.ndarray:
        """Its own damping [N s/m]: a passive damper is never anything else."""
        return np.asarray(self.parameters(params)["k_z"], dtype=float)

    def structure_key(self) -> str:
        if type(self).symbolic_step is Passive.symbolic_step:
            return "Passive"  # every passive law compiles to the same code; k_z is an input
        return super().structure_key()  # a subclass with a step of its own

    @property
    def label(self) -> str:
        if self.k_z is None:
            return "passive"
        try:
            return f"passive {float(np.mean(self.k_z)):.0f} N s/m"
        except (TypeError, ValueError):  # not numbers: parameters() says what is wrong
            return "passive"


class _RangeEnd(Passive):
    """Passive at one end of the semi-active range (``end``: 0 soft, 1 hard)."""

    numeric_fields: ClassVar[tuple[str, ...]] = ()
    end: ClassVar[int] = 0

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.k_z is not None:  # the field of Passive, which this law does not read
            bound = ("k_min", "k_max")[self.end]
            raise ParameterError(
                f"k_z = {self.k_z!r} [N s/m]: {type(self).__name__} applies each mount's "
                f"{bound}; for a damping of your own use Passive(k_z=...)"
            )

    def parameters(self, params: CabParams) -> dict:
        return {"k_z": bounds(params)[self.end]}


@dataclass(frozen=True)
class PassiveSoft(_RangeEnd):
    """Passive at the soft end of the semi-active range, ``k_min`` of each mount."""

    label = "passive soft"


@dataclass(frozen=True)
class PassiveHard(_RangeEnd):
    """Passive at the hard end of the semi-active range, ``k_max`` of each mount."""

    end: ClassVar[int] = 1
    label = "passive hard"


__all__ = ["Passive", "PassiveHard", "PassiveSoft"]
