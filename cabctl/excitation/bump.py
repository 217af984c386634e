"""A single bump or pothole passed at constant speed: :class:`Bump`."""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from cabctl.cab.params import CabParams
from cabctl.cab.truck import TruckParams
from cabctl.excitation.base import Excitation, check_times, require_params, wheelbase
from cabctl.excitation.chassis import (
    chassis_matrices_at,
    mount_profiles,
    mount_road_offsets,
    truck_of,
    truck_text,
)
from cabctl.excitation.fields import PLAUSIBLE_SPEED, SPEED_KMH, check_fields, spec_field
from cabctl.excitation.road import PeriodicHermite

__all__ = ["BUMP_SHAPES", "MOUNT_SIDES", "Bump"]

#: Bump shapes (see :class:`Bump`).
BUMP_SHAPES = ("cosine", "half_sine")

#: Which mounts (order :data:`cabctl.core.signals.MOUNT_NAMES`) meet the bump, per side [-].
MOUNT_SIDES = {
    "both": (1.0, 1.0, 1.0, 1.0),
    "left": (1.0, 0.0, 1.0, 0.0),
    "right": (0.0, 1.0, 0.0, 1.0),
}


@dataclass(frozen=True)
class Bump(Excitation):
    """A single bump (or pothole) passed at constant speed, vertical frame motion.

    The front mount points meet the start of the bump at ``start_s``; a point that is
    ``xi = speed (t - t_i)`` past the start rises to

    - ``cosine``: ``h(xi) = height (1 - cos(2 pi xi / length)) / 2`` (smooth, C1),
    - ``half_sine``: ``h(xi) = height sin(pi xi / length)`` (kinks at both ends),

    for ``0 <= xi <= length`` and is 0 elsewhere. The rear mount points meet it at
    ``t_i = start_s + wheelbase / speed``, with ``wheelbase`` the mean front minus mean
    rear mount x of the cab (:func:`~cabctl.excitation.wheelbase`), so :meth:`sample`
    needs ``params``. Without a ``truck`` the bump shape is applied to the frame points
    directly (no primary-suspension filter): it describes the frame motion, e.g. as
    measured under the cab.

    With a ``truck`` (:class:`~cabctl.cab.truck.TruckParams`) the bump is on the road: the
    front axle meets it at ``start_s`` and each axle ``-x / speed`` later, its wheels on
    the bump's side(s), and the frame at the mounts follows through the truck's chassis
    model (:mod:`cabctl.excitation.chassis`; a one-axle truck: each mount pair meets the
    bump as above, through its filter). The response is computed exactly per Fourier
    harmonic of the bump repeated with a period long enough for the chassis to come to
    rest in between (its slowest mode decayed by ``e^-25``), on a grid of ``length / 100``
    (at most 2 cm), and is 0 outside that period.

    Parameters
    ----------
    height_m : float
        Bump height [m]; negative for a pothole.
    length_m : float
        Bump length along the road [m], > 0.
    speed_m_s : float
        Vehicle speed [m/s], > 0.
    start_s : float
        Time the front mounts reach the bump [s], >= 0.
    side : str
        ``"both"`` tracks, or only the ``"left"`` / ``"right"`` mounts.
    shape : str
        ``"cosine"`` or ``"half_sine"``.
    truck : TruckParams, str or None
        The truck the bump is passed by; text names a built-in truck (``6x4``, ``4x2``,
        ``filter``) or a truck file ``FILE.toml``; None (default): the frame meets the
        bump itself.
    """

    height_m: float = spec_field("height", "m", plausible=(0.3, "a bump or pothole"))
    length_m: float = spec_field("length", "m", positive=True)
    speed_m_s: float = spec_field(
        "speed", "m/s", positive=True, aliases=(SPEED_KMH,), plausible=PLAUSIBLE_SPEED
    )
    start_s: float = spec_field("start", "s", default=0.5, nonnegative=True)
    side: str = spec_field("side", default="both", choices=MOUNT_SIDES)
    shape: str = spec_field("shape", default="cosine", choices=BUMP_SHAPES)
    truck: TruckParams | None = spec_field(  # noqa: RUF009 - a frozen dataclass, or None
        "truck", default=None, optional=True, convert=truck_of, text=truck_text
    )

    kind: ClassVar[str] = "bump"
    #: Wheelbase bound [m] and settling time [s] in :attr:`duration_hint`.
    _MAX_WHEELBASE_M: ClassVar[float] = 3.0
    _SETTLE_S: ClassVar[float] = 3.0

    def __post_init__(self) -> None:
        check_fields(self)

    @property
    def duration_hint(self) -> float:
        """``start_s + (length_m + 3 m) / speed_m_s + 3 s`` [s]: both mount pairs of any cab
        with a wheelbase up to 3 m are past the bump, and a 1 Hz mode with 10 % damping has
        then decayed to about 15 %; with a truck, its wheelbase in place of the 3 m when
        longer."""
        base = self._MAX_WHEELBASE_M
        if self.truck is not None:
            base = max(base, self.truck.wheelbase)
        return self.start_s + (self.length_m + base) / self.speed_m_s + self._SETTLE_S

    def _truck_motion(self, t: np.ndarray, params: CabParams):
        """Frame motion at the times ``t`` [s] through the truck (class docstring)."""
        offsets = mount_road_offsets(self.truck, wheelbase(params))
        points = tuple(map(tuple, self.truck.mount_points(params)))
        spline = _bump_response(self, points, float(offsets.max()))
        d = np.zeros((t.size, 4))
        dv = np.zeros((t.size, 4))
        for offset in np.unique(offsets):
            at = np.flatnonzero(offsets == offset)
            x = offset + self.speed_m_s * t
            inside = np.flatnonzero((x >= 0.0) & (x < spline.period))
            xi = x[inside]
            d[np.ix_(inside, at)] = spline(xi)[:, at]
            dv[np.ix_(inside, at)] = self.speed_m_s * spline(xi, 1)[:, at]
        what = "bump" if self.height_m >= 0 else "pothole"
        label = (
            f"{what} {1e3 * self.height_m:g} mm x {self.length_m:g} m at "
            f"{self.speed_m_s:g} m/s ({self.side}) under the {self.truck.name} truck"
        )
        return t, "z", d, dv, label

    def arrival_times(self, params: CabParams) -> np.ndarray:
        """Time each mount (order :data:`cabctl.core.signals.MOUNT_NAMES`) reaches the bump's
        start [s]."""
        delay = wheelbase(require_params(params, "Bump")) / self.speed_m_s
        return self.start_s + np.array([0.0, 0.0, delay, delay])

    def sampling_key(self, params: CabParams | None) -> tuple:
        """The wheelbase [m] (with a truck, also the mounts' frame points, x and y): all
        the motion reads of the cab."""
        if params is None:
            return ()
        if self.truck is not None:
            return (wheelbase(params), *(float(v) for v in np.ravel(params.frame_points[:, :2])))
        return (wheelbase(params),)

    def _axis_motion(self, t: np.ndarray, params: CabParams | None = None):
        """Frame motion at the times ``t`` [s]; ``params`` gives the wheelbase."""
        t = check_times(t)
        if self.truck is not None:
            return self._truck_motion(t, require_params(params, "Bump"))
        arrival = self.arrival_times(params)
        xi = self.speed_m_s * (t[:, None] - arrival[None, :])
        on = (xi >= 0.0) & (xi <= self.length_m)
        side = np.asarray(MOUNT_SIDES[self.side], dtype=float)[None, :]
        k = np.pi / self.length_m
        if self.shape == "cosine":
            d = 0.5 * self.height_m * (1.0 - np.cos(2.0 * k * xi))
            v = self.height_m * k * self.speed_m_s * np.sin(2.0 * k * xi)
        else:
            d = self.height_m * np.sin(k * xi)
            v = self.height_m * k * self.speed_m_s * np.cos(k * xi)
        what = "bump" if self.height_m >= 0 else "pothole"
        label = (
            f"{what} {1e3 * self.height_m:g} mm x {self.length_m:g} m at "
            f"{self.speed_m_s:g} m/s ({self.side})"
        )
        return t, "z", np.where(on, d, 0.0) * side, np.where(on, v, 0.0) * side, label


@functools.lru_cache(maxsize=8)
def _bump_response(bump: Bump, points: tuple, start_offset: float) -> PeriodicHermite:
    """The frame height at the mounts over the reference road distance [m], one period of
    the repeated bump (class docstring), as a periodic interpolant (slopes: velocity over
    speed)."""
    truck = bump.truck
    chassis = chassis_matrices_at(truck, points)
    decay = -np.linalg.eigvals(chassis.state_matrix()).real.max()
    settle_m = bump.speed_m_s * 25.0 / decay
    dx = min(bump.length_m / 100.0, 0.02)
    start = start_offset + bump.speed_m_s * bump.start_s
    period = start + bump.length_m + truck.wheelbase + settle_m
    n = int(np.ceil(period / dx))
    x = np.arange(n) * dx - start
    k = np.pi / bump.length_m
    on = (x >= 0.0) & (x <= bump.length_m)
    if bump.shape == "cosine":
        h = 0.5 * bump.height_m * (1.0 - np.cos(2.0 * k * x))
    else:
        h = bump.height_m * np.sin(k * x)
    h = np.where(on, h, 0.0)
    side = MOUNT_SIDES[bump.side]
    heights = np.column_stack([side[0] * h, side[1] * h])
    height, slope = mount_profiles(truck, points, heights, dx, bump.speed_m_s)
    return PeriodicHermite(dx, height, slope)
