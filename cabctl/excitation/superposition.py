"""The sum of several frame motions: :class:`Superposition` (two tones, a sine on a road).

In a spec, parts joined by `` + `` (spaces around the plus):
``"sine:amplitude=0.002,frequency=4.7,pattern=torsion + sine:amplitude=0.002,frequency=5.5,
pattern=torsion"``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from cabctl.cab.params import CabParams
from cabctl.core.errors import ParameterError
from cabctl.excitation.base import Excitation, FrameMotion, inputs_out

__all__ = ["SEPARATOR", "Superposition"]

#: What joins the parts of a superposition in a spec.
SEPARATOR = " + "


@dataclass(frozen=True)
class Superposition(Excitation):
    """Frame motion that is the sum of ``parts``: displacements and velocities add, mount
    by mount and axis by axis.

    Parameters
    ----------
    parts : tuple of Excitation
        Two or more excitations (any kinds and axes; a superposition is flattened into
        its parts).
    """

    parts: tuple[Excitation, ...]

    kind: ClassVar[str] = "sum"

    def __post_init__(self) -> None:
        flat: list[Excitation] = []
        for k, part in enumerate(tuple(self.parts)):
            if isinstance(part, Superposition):
                flat.extend(part.parts)
            elif isinstance(part, Excitation):
                flat.append(part)
            else:
                raise ParameterError(
                    f"parts[{k}] = {part!r}: expected an excitation (Sine, Chirp, Bump, "
                    "RoadExcitation)"
                )
        if len(flat) < 2:
            raise ParameterError(f"parts: {len(flat)} given; a superposition needs two or more")
        object.__setattr__(self, "parts", tuple(flat))

    def sample(self, t, params: CabParams | None = None) -> FrameMotion:
        """The sum of the parts' motions at the times ``t`` [s]."""
        motions = [part.sample(t, params) for part in self.parts]
        displacement = np.sum([m.displacement for m in motions], axis=0)
        velocity = np.sum([m.velocity for m in motions], axis=0)
        label = " + ".join(m.label for m in motions)
        return FrameMotion(motions[0].t, displacement, velocity, label)

    def inputs(
        self, t: np.ndarray, params: CabParams | None = None, out: np.ndarray | None = None
    ) -> np.ndarray:
        """The sum of the parts' 24 frame inputs (:meth:`Excitation.inputs`)."""
        t = np.asarray(t, dtype=float)
        out = inputs_out(out, t.size)
        out[:] = self.parts[0].inputs(t, params)
        for part in self.parts[1:]:
            out += part.inputs(t, params)
        return out

    def _axis_motion(self, t, params=None):
        raise TypeError("a superposition moves the frame along several axes: use sample()")

    def for_horizon(self, t_end: float, params: CabParams | None = None) -> Superposition:
        """Each part fixed for the horizon (:meth:`Excitation.for_horizon`)."""
        return Superposition(tuple(p.for_horizon(t_end, params) for p in self.parts))

    def sampling_key(self, params: CabParams | None) -> tuple:
        """The parts' keys."""
        return tuple(p.sampling_key(params) for p in self.parts)

    @property
    def duration_hint(self) -> float | None:
        """The longest of the parts' natural lengths [s] (None if none has one)."""
        hints = [p.duration_hint for p in self.parts if p.duration_hint]
        return max(hints) if hints else None

    @property
    def speed_m_s(self) -> float | None:
        """The vehicle speed of the first part that has one (a road, a bump) [m/s], or None
        (a filter scheduled on the run's speed reads it: a sine on a road drives at the
        road's speed)."""
        for part in self.parts:
            speed = getattr(part, "speed_m_s", None)
            if speed is not None:
                return float(speed)
        return None

    def describe(self) -> dict:
        """JSON-ready: ``kind``, the parts' descriptions and the ``spec``."""
        return {
            "kind": self.kind,
            "parts": [p.describe() for p in self.parts],
            "duration_hint_s": self.duration_hint,
            "spec": self.to_spec(),
        }

    def to_spec(self) -> str:
        """The parts' specs joined by :data:`SEPARATOR`."""
        return SEPARATOR.join(p.to_spec() for p in self.parts)
