"""A single bump or pothole passed at constant speed: :class:`Bump`."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from cabctl.cab.params import CabParams
from cabctl.excitation.base import Excitation, check_times, require_params, wheelbase
from cabctl.excitation.fields import PLAUSIBLE_SPEED, SPEED_KMH, check_fields, spec_field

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
    needs ``params``. The bump shape is applied to the frame points directly (no
    primary-suspension filter): it describes the frame motion, e.g. as measured under the
    cab.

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
    """

    height_m: float = spec_field("height", "m", plausible=(0.3, "a bump or pothole"))
    length_m: float = spec_field("length", "m", positive=True)
    speed_m_s: float = spec_field(
        "speed", "m/s", positive=True, aliases=(SPEED_KMH,), plausible=PLAUSIBLE_SPEED
    )
    start_s: float = spec_field("start", "s", default=0.5, nonnegative=True)
    side: str = spec_field("side", default="both", choices=MOUNT_SIDES)
    shape: str = spec_field("shape", default="cosine", choices=BUMP_SHAPES)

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
        then decayed to about 15 %."""
        return (
            self.start_s
            + (self.length_m + self._MAX_WHEELBASE_M) / self.speed_m_s
            + (self._SETTLE_S)
        )

    def arrival_times(self, params: CabParams) -> np.ndarray:
        """Time each mount (order :data:`cabctl.core.signals.MOUNT_NAMES`) reaches the bump's
        start [s]."""
        delay = wheelbase(require_params(params, "Bump")) / self.speed_m_s
        return self.start_s + np.array([0.0, 0.0, delay, delay])

    def sampling_key(self, params: CabParams | None) -> tuple:
        """The wheelbase [m]: all the motion reads of the cab."""
        return () if params is None else (wheelbase(params),)

    def _axis_motion(self, t: np.ndarray, params: CabParams | None = None):
        """Frame motion at the times ``t`` [s]; ``params`` gives the wheelbase."""
        t = check_times(t)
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
