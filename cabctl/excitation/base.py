"""The excitation protocol, the sampled frame motion and the helpers every kind shares.

:class:`Excitation` is what the simulation engine consumes (``sample``, ``inputs``,
``for_horizon``, ``describe``, ``to_spec``); :class:`FrameMotion` is a sampled motion of
the four frame points with its plot. The time, parameter and output-array checks and
:func:`wheelbase` are shared by the kinds.
"""

from __future__ import annotations

import dataclasses
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from cabctl.cab.params import CabParams
from cabctl.core.errors import ParameterError
from cabctl.core.plotting import new_figure
from cabctl.core.signals import AXES, MOUNT_NAMES
from cabctl.core.validation import check_choice
from cabctl.excitation.fields import field_specs, to_spec

__all__ = ["Excitation", "FrameMotion", "check_times", "inputs_out", "require_params", "wheelbase"]

if TYPE_CHECKING:  # matplotlib loads with the first figure (import time)
    from matplotlib.figure import Figure

#: Plain-language direction of the motion along each axis, for plot labels.
_DIRECTION = {"x": "longitudinal", "y": "lateral", "z": "vertical"}


# ------------------------------------------------------------------------------ helpers
def check_times(t) -> np.ndarray:
    """``t`` as a non-empty 1-D float array of finite times [s], or ParameterError."""
    try:
        times = np.asarray(t, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(f"t = {t!r}: expected an array of times [s]") from None
    if times.ndim == 0:
        times = times.reshape(1)
    if times.ndim != 1 or times.size == 0:
        raise ParameterError(f"t: expected a non-empty 1-D array of times [s], got {times.shape}")
    if not np.all(np.isfinite(times)):
        raise ParameterError("t: times [s] must be finite")
    return times


def require_params(params, who: str) -> CabParams:
    """``params`` if it is a :class:`CabParams`, else ParameterError saying why ``who``
    (the excitation's class name) needs it."""
    if params is None:
        raise ParameterError(
            f"{who}.sample(t, params): params is required [CabParams]: the rear mounts meet "
            "the road wheelbase / speed after the front mounts, and the wheelbase (mean front "
            "minus mean rear mount x) comes from the cab's mount positions"
        )
    if not isinstance(params, CabParams):
        raise ParameterError(f"params = {params!r}: expected a CabParams")
    return params


def wheelbase(params: CabParams) -> float:
    """Longitudinal spacing of the cab mounts: mean front minus mean rear mount x [m].

    This is the delay distance between the front and rear mount pairs on the frame (1.8 m
    for :meth:`CabParams.default`), not the truck's axle wheelbase.
    """
    x = params.positions[:, 0]
    return float(x[:2].mean() - x[2:].mean())


def inputs_out(out, n: int) -> np.ndarray:
    """The (n, 24) array that :meth:`Excitation.inputs` fills: ``out`` checked, or new."""
    if out is None:
        return np.empty((n, 24))
    if not (
        isinstance(out, np.ndarray)
        and out.shape == (n, 24)
        and out.dtype == np.float64
        and out.flags.c_contiguous
        and out.flags.writeable
    ):
        raise ParameterError(
            f"out: expected a writeable C-contiguous float64 array of shape {(n, 24)} [m, m/s]"
        )
    return out


def _motion(t, axis: str, displacement, velocity, label: str) -> FrameMotion:
    """FrameMotion with ``(n, 4)`` displacement [m] and velocity [m/s] along one axis."""
    j = AXES.index(axis)
    disp = np.zeros((t.size, 4, 3))
    vel = np.zeros((t.size, 4, 3))
    disp[:, :, j] = displacement
    vel[:, :, j] = velocity
    return FrameMotion._owned(np.asarray(t, dtype=float), disp, vel, label)


def _jsonable(value):
    if isinstance(value, tuple):
        return [_jsonable(v) for v in value]
    return value


# --------------------------------------------------------------------------- FrameMotion
@dataclass(frozen=True, eq=False)
class FrameMotion:
    """Sampled motion of the four frame attachment points.

    Attributes
    ----------
    t : ndarray, shape (n,)
        Times [s].
    displacement : ndarray, shape (n, 4, 3)
        Displacement of each frame point from its design position [m]: mounts in the order
        of :data:`cabctl.core.signals.MOUNT_NAMES`, axes x, y, z.
    velocity : ndarray, shape (n, 4, 3)
        Its time derivative [m/s].
    label : str
        Description for plot titles.
    """

    t: np.ndarray
    displacement: np.ndarray
    velocity: np.ndarray
    label: str = ""

    def __post_init__(self) -> None:
        t = np.array(self.t, dtype=float)
        if t.ndim != 1:
            raise ParameterError(f"FrameMotion.t: expected shape (n,) [s], got {t.shape}")
        for name, unit in (("displacement", "m"), ("velocity", "m/s")):
            value = np.array(getattr(self, name), dtype=float)
            if value.shape != (t.size, 4, 3):
                raise ParameterError(
                    f"FrameMotion.{name}: expected shape {(t.size, 4, 3)} [{unit}], "
                    f"got {value.shape}"
                )
            value.setflags(write=False)
            object.__setattr__(self, name, value)
        t.setflags(write=False)
        object.__setattr__(self, "t", t)

    @classmethod
    def _owned(cls, t, displacement, velocity, label: str = "") -> FrameMotion:
        """Wrap freshly built, correctly shaped float arrays without copying them."""
        motion = object.__new__(cls)
        for name, value in (("t", t), ("displacement", displacement), ("velocity", velocity)):
            value.setflags(write=False)
            object.__setattr__(motion, name, value)
        object.__setattr__(motion, "label", label)
        return motion

    def plot(self, axis: str = "z") -> Figure:
        """Displacement of each mount's frame point [mm] against time [s].

        Parameters
        ----------
        axis : str
            ``"z"`` (vertical, default), ``"x"`` or ``"y"``.

        Returns
        -------
        matplotlib.figure.Figure
            One axes, one line per mount (front solid, rear dashed).
        """
        axis = check_choice("axis", axis, AXES)
        j = AXES.index(axis)
        fig = new_figure(9.0, 4.5)
        ax = fig.subplots()
        styles = ("-", "-", "--", "--")
        for i, (name, ls) in enumerate(zip(MOUNT_NAMES, styles, strict=True)):
            ax.plot(self.t, 1e3 * self.displacement[:, i, j], ls=ls, label=name.replace("_", " "))
        ax.set_xlabel("time [s]")
        ax.set_ylabel(f"{_DIRECTION[axis]} frame displacement [mm]")
        ax.set_title(self.label or "Frame motion at the cab mounts")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8, ncols=2)
        return fig


# ---------------------------------------------------------------------------- protocol
class Excitation(ABC):
    """Frame motion at the four mounts, sampled on demand.

    Subclasses are frozen dataclasses whose parameters are declared with
    :func:`cabctl.excitation.fields.spec_field`; ``kind`` names them in
    :func:`cabctl.excitation.parse_excitation`.
    """

    kind: ClassVar[str] = ""

    def sample(self, t: np.ndarray, params: CabParams | None = None) -> FrameMotion:
        """Frame displacement and velocity at the times ``t``.

        Parameters
        ----------
        t : array_like, shape (n,)
            Times [s], any spacing.
        params : CabParams, optional
            The cab; its mount positions give the wheelbase delay where one is needed
            (:class:`~cabctl.excitation.Bump`, :class:`~cabctl.excitation.RoadExcitation`).

        Returns
        -------
        FrameMotion
            Displacement [m] and velocity [m/s], shape (n, 4, 3).
        """
        t, axis, displacement, velocity, label = self._axis_motion(t, params)
        return _motion(t, axis, displacement, velocity, label)

    def inputs(
        self, t: np.ndarray, params: CabParams | None = None, out: np.ndarray | None = None
    ) -> np.ndarray:
        """The same motion as the model's 24 frame inputs, shape (n, 24): displacement [m]
        then velocity [m/s], mount by mount, axes x, y, z (what the simulation engine
        consumes).

        ``out``, an (n, 24) float array, is filled and returned instead of a new array (the
        engine reuses one buffer for its blocks of samples).
        """
        t, axis, displacement, velocity, _ = self._axis_motion(t, params)
        j = AXES.index(axis)
        out = inputs_out(out, t.size)
        out[:] = 0.0
        out[:, j:12:3] = displacement
        out[:, 12 + j :: 3] = velocity
        return out

    @abstractmethod
    def _axis_motion(self, t: np.ndarray, params: CabParams | None = None):
        """``(t, axis, displacement (n, 4), velocity (n, 4), label)``: every excitation
        here moves the four frame points along one axis."""

    @classmethod
    def _from_spec(cls, kwargs: dict) -> Excitation:
        """The excitation of checked spec values (by field name): the constructor, unless a
        kind reads its spec with a rule of its own."""
        return cls(**kwargs)

    def for_horizon(self, t_end: float, params: CabParams | None = None) -> Excitation:
        """An excitation equal to this one for all times up to ``t_end`` [s] whose samples
        depend on each time alone, so a horizon may be sampled in pieces (as the simulation
        engine does). Itself, except for a road whose length follows the sampled span
        (:meth:`~cabctl.excitation.RoadExcitation.for_horizon`)."""
        return self

    def sampling_key(self, params: CabParams | None) -> tuple:
        """What of the cab ``params`` the samples depend on: two cabs with equal keys get
        the same samples, so a sweep whose designs all have one key samples a shared
        excitation once (with several, each run samples its own). Every mount position
        unless a kind says less (a sine moves the frame the same under any cab: ``()``)."""
        if params is None:
            return ()
        return tuple(float(v) for v in np.ravel(params.positions))

    @property
    @abstractmethod
    def duration_hint(self) -> float | None:
        """A natural simulation length [s], or None when there is none."""

    def describe(self) -> dict:
        """JSON-ready description: ``kind``, every field, and the ``spec`` string."""
        out = {"kind": self.kind}
        texts = {f.name: spec.text for f, spec in field_specs(type(self)) if spec.text}
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            out[f.name] = (
                texts[f.name](value) if f.name in texts and value is not None else _jsonable(value)
            )
        out["duration_hint_s"] = self.duration_hint
        out["spec"] = self.to_spec()
        return out

    def to_spec(self) -> str:
        """The :func:`~cabctl.excitation.parse_excitation` string of this excitation
        (exact round trip); see :func:`cabctl.excitation.fields.to_spec`."""
        return to_spec(self)
