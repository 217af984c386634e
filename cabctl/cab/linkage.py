"""Mount-set elements: anti-roll (stabilizer) bars and rods between the cab and the frame.

Four air bellows alone leave a cab with a high centre of mass soft in roll and pitch: the
cab rocks about a point near the mount plane. Real four-point cab suspensions add

* an **anti-roll bar** across an axle of mounts: a torsion bar on the frame whose two arms
  of length ``a`` follow the left and right mount strokes through drop links. It twists by
  ``(u_L - u_R) / a`` (small-angle arms) and pushes each mount along its axis with
  ``-+ (k_t / a^2) (u_L - u_R)``: a spring of rate ``k_t / a^2`` [N/m] on the stroke
  difference, which stiffens roll and leaves heave and pitch alone;
* **rods** (a Panhard rod across the cab, a longitudinal reaction rod): a straight link
  from a cab point to a frame bracket, an axial spring-damper of its rubber-bushed ends,
  unloaded at the design pose. Attached above the mount plane, a rod moves the roll or
  pitch centre up towards the centre of mass.

A rod's frame end is a bracket on the truck frame. The frame motion is known at the four
mount frame points (:mod:`cabctl.excitation`); the bracket moves as their bilinear
interpolation in the frame's X-Y plane, ``d(x, y) = c0 + c1 x + c2 y + c3 x y`` through the
four points (exact for any rigid translation and any motion that is affine in ``x, y``,
including frame torsion), the bracket's height ignored.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from cabctl.cab.ranges import RANGES
from cabctl.core.errors import ParameterError
from cabctl.core.signals import MOUNT_NAMES
from cabctl.core.validation import check_choice, check_number, check_vector, short_repr

__all__ = ["AXLES", "AntiRollBar", "Rod", "frame_weights"]

#: The mounts (left, right) that an anti-roll bar joins, by axle.
AXLES: dict[str, tuple[int, int]] = {
    "front": (MOUNT_NAMES.index("front_left"), MOUNT_NAMES.index("front_right")),
    "rear": (MOUNT_NAMES.index("rear_left"), MOUNT_NAMES.index("rear_right")),
}


def _ranges():
    return RANGES


@dataclass(frozen=True)
class AntiRollBar:
    """A torsion (stabilizer) bar joining the left and right mounts of an axle.

    Parameters
    ----------
    axle : str
        ``"front"`` or ``"rear"``: the pair of mounts it joins.
    torsional_stiffness : float
        Torsional stiffness of the bar ``k_t`` [N m/rad] (a steel bar of diameter ``d``
        and free length ``l``: ``G pi d^4 / (32 l)``, about 2 kN m/rad for 24 mm and 1.3 m).
    arm_length : float
        Length of each arm, from the bar's axis to the drop link ``a`` [m].
    """

    axle: str
    torsional_stiffness: float
    arm_length: float
    units: ClassVar[dict[str, str]] = {
        "axle": "-",
        "torsional_stiffness": "N m/rad",
        "arm_length": "m",
    }

    def __post_init__(self) -> None:
        ranges = _ranges()
        object.__setattr__(self, "axle", check_choice("anti_roll_bars.axle", self.axle, AXLES))
        for name in ("torsional_stiffness", "arm_length"):
            value = check_number(
                f"anti_roll_bars.{name}",
                getattr(self, name),
                self.units[name],
                positive=True,
                limits=ranges[name],
            )
            object.__setattr__(self, name, value)

    @property
    def mounts(self) -> tuple[int, int]:
        """Indices of the (left, right) mounts it joins (:data:`MOUNT_NAMES` order)."""
        return AXLES[self.axle]

    @property
    def rate(self) -> float:
        """Equivalent linear rate on the stroke difference ``k_t / a^2`` [N/m]."""
        return self.torsional_stiffness / self.arm_length**2

    def roll_stiffness(self, track: float) -> float:
        """Roll stiffness it adds to a cab on vertical mounts ``track`` apart,
        ``k_t (track / a)^2`` [N m/rad]."""
        return self.rate * track**2


@dataclass(frozen=True)
class Rod:
    """A straight link from a cab point to a frame bracket (Panhard or reaction rod).

    Parameters
    ----------
    name : str
        A label (``"panhard"``, ``"pitch"``...), unique among the cab's rods.
    cab_point : tuple of float
        Attachment on the cab, relative to the CG, body frame [m].
    frame_point : tuple of float
        Attachment on the frame at the design pose, relative to the CG [m].
    stiffness : float
        Axial stiffness of the rod with its rubber end bushings [N/m].
    damping : float
        Axial damping of the end bushings [N s/m] (0: none).
    """

    name: str
    cab_point: tuple[float, float, float]
    frame_point: tuple[float, float, float]
    stiffness: float
    damping: float = 0.0
    units: ClassVar[dict[str, str]] = {
        "name": "-",
        "cab_point": "m",
        "frame_point": "m",
        "stiffness": "N/m",
        "damping": "N s/m",
    }

    def __post_init__(self) -> None:
        ranges = _ranges()
        if not isinstance(self.name, str) or not self.name.strip():
            raise ParameterError(f"rods.name = {short_repr(self.name)}: expected a non-empty label")
        where = f"rods.{self.name}"
        for name in ("cab_point", "frame_point"):
            value = check_vector(
                f"{where}.{name}", getattr(self, name), "m", limits=ranges["position"]
            )
            object.__setattr__(self, name, value)
        object.__setattr__(
            self,
            "stiffness",
            check_number(
                f"{where}.stiffness",
                self.stiffness,
                "N/m",
                positive=True,
                limits=ranges["rod_stiffness"],
            ),
        )
        object.__setattr__(
            self,
            "damping",
            check_number(
                f"{where}.damping",
                self.damping,
                "N s/m",
                nonnegative=True,
                limits=ranges["rod_damping"],
            ),
        )
        length = self.length
        limits = ranges["rod_length"]
        if not limits.accepts(length):
            raise ParameterError(
                f"{where}: length |cab_point - frame_point| = {length:.4g} [m] must be "
                f"{limits.describe()} ({limits.reason})"
            )

    @property
    def length(self) -> float:
        """Length of the rod at the design pose [m]."""
        return float(np.linalg.norm(np.subtract(self.cab_point, self.frame_point)))

    @property
    def direction(self) -> np.ndarray:
        """Unit vector from the frame end to the cab end at the design pose [-]."""
        return np.subtract(self.cab_point, self.frame_point) / self.length


def frame_weights(frame_points: np.ndarray, points) -> np.ndarray:
    """Weights of the four mount frame points that interpolate the frame's motion at
    ``points`` (bilinear in X-Y, module docstring), shape (len(points), 4) [-].

    Raises
    ------
    ParameterError
        The four frame points do not span a bilinear patch (three of them collinear).
    """
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    if not len(points):
        return np.zeros((0, 4))

    def basis(xy):
        x, y = np.asarray(xy, dtype=float).T[:2]
        return np.column_stack([np.ones_like(x), x, y, x * y])

    phi = basis(frame_points)
    if np.linalg.cond(phi) > 1e12:
        raise ParameterError(
            "mounts.position: the frame points do not span the frame's plane, so a rod's "
            "frame bracket cannot follow the frame"
        )
    return basis(points) @ np.linalg.inv(phi)
