"""Coupled vibration modes of a linear cab model: frequency, damping ratio, shape.

A mode is an eigenvalue ``s`` of the state matrix (one of each complex-conjugate pair, or a
real eigenvalue of an overdamped motion) with ``natural frequency |s| / 2 pi`` [Hz] and
damping ratio ``-Re(s) / |s|``, the convention of ``control.damp``. Its shape is the
displacement part of the eigenvector; the dominant coordinate is the one holding the
largest share of the mode's kinetic energy ``M_kk |phi_k|^2`` (translations and rotations
are then comparable).

Naming. Lateral and roll (and longitudinal and pitch) couple through the bushings, and a
cab's two modes in such a plane often split the energy nearly evenly, so the largest share
alone names them by a coin toss. cabctl names a mode of a coupled plane by its rotation
centre instead, as vehicle engineers do: the mode that rocks about a centre *below* the CG
(the cab rolling on its mounts) is ``roll`` (``pitch``), the one turning about a centre
above it is ``lateral`` (``longitudinal``); when one coordinate holds more than 80 % of the
plane's energy, that coordinate names the mode.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cabctl.cab.params import CabParams
from cabctl.core.plotting import pole_map
from cabctl.core.signals import DOF, MOTION
from cabctl.core.text import Column, format_table
from cabctl.linear.models import SecondOrderModel, second_order

__all__ = [
    "MODAL_LAMBDAS",
    "Mode",
    "ModeSet",
    "coupled_modes",
    "modal_frequencies",
    "modes_of",
    "motion_name",
]


@dataclass(frozen=True)
class Mode:
    """One coupled mode.

    Attributes
    ----------
    pole : complex
        Eigenvalue ``s`` [rad/s] (``Im s >= 0``).
    natural_frequency_hz : float
        ``|s| / 2 pi`` [Hz].
    damped_frequency_hz : float
        ``Im(s) / 2 pi`` [Hz] (0 for an overdamped, real pole).
    damping_ratio : float
        ``-Re(s) / |s|`` [-]; negative for an unstable mode.
    shape : dict
        Displacement eigenvector per coordinate, scaled so the dominant entry is 1.
    energy_fractions : dict
        Share of the mode's kinetic energy per coordinate [-], summing to 1.
    dominant : str
        Coordinate with the largest energy share (``"theta"``, ...).
    motion : str
        Name of the mode (``"roll"``, ``"heave"``, ...; rule in the module docstring).
    """

    pole: complex
    natural_frequency_hz: float
    damped_frequency_hz: float
    damping_ratio: float
    shape: dict[str, complex]
    energy_fractions: dict[str, float]
    dominant: str
    motion: str

    @property
    def stable(self) -> bool:
        """Whether the mode decays."""
        return self.pole.real < 0

    def to_dict(self) -> dict:
        """JSON-ready summary."""
        return {
            "motion": self.motion,
            "dominant": self.dominant,
            "natural_frequency_hz": self.natural_frequency_hz,
            "damped_frequency_hz": self.damped_frequency_hz,
            "damping_ratio": self.damping_ratio,
            "pole": [self.pole.real, self.pole.imag],
            "energy_fractions": self.energy_fractions,
            "shape": {k: [v.real, v.imag] for k, v in self.shape.items()},
        }


@dataclass(frozen=True)
class ModeSet:
    """The coupled modes of one model, by ascending natural frequency."""

    modes: tuple[Mode, ...]
    model: str

    def __iter__(self):
        return iter(self.modes)

    def __len__(self) -> int:
        return len(self.modes)

    def by_motion(self, motion: str) -> Mode:
        """The lowest mode whose dominant motion is ``motion`` (``"roll"``, ...)."""
        for mode in self.modes:
            if mode.motion == motion:
                return mode
        raise KeyError(f"no {motion!r} mode in the {self.model} model")

    def to_dict(self) -> list[dict]:
        """JSON-ready list of the modes."""
        return [{"model": self.model, **m.to_dict()} for m in self.modes]

    def plot(self, zoom_hz: float = 2.0):
        """The s-plane map of these modes (:func:`cabctl.core.plotting.pole_map`; the right
        panel zoomed on the modes below ``zoom_hz`` [Hz])."""
        return pole_map(self, title=f"Pole map, {self.model} model", zoom_hz=zoom_hz)

    def table(self) -> str:
        """Plain-text table of the modes: motion, natural and damped frequency [Hz], damping
        ratio [-] and the coordinates holding at least 5 % of the mode's kinetic energy."""
        rows = []
        for m in self.modes:
            shares = sorted(m.energy_fractions.items(), key=lambda kv: -kv[1])
            part = ", ".join(f"{MOTION.get(k, k)} {v:.0%}" for k, v in shares if v >= 0.05)
            rows.append(
                (m.motion, m.natural_frequency_hz, m.damped_frequency_hz, m.damping_ratio, part)
            )
        return format_table(
            _MODE_COLUMNS, rows, title=f"coupled modes, {self.model} model", rule="header"
        )


#: Columns of :meth:`ModeSet.table`.
_MODE_COLUMNS = (
    Column("motion", 13),
    Column("f_n [Hz]", 9, ">", ".3f"),
    Column("f_d [Hz]", 9, ">", ".3f"),
    Column("zeta [-]", 10, ">", ".3f"),
    Column("participation", 0, gap="   "),
)


def modes_of(model: SecondOrderModel) -> ModeSet:
    """Coupled modes of a second-order model (see the module docstring)."""
    return second_order_modes(model.mass, model.state_matrix(), DOF, motion_name, model.label)


def second_order_modes(mass, state_matrix, coordinates, motion_of, label: str) -> ModeSet:
    """The modes of a second-order system from its state matrix (``[q, q']``): one of each
    conjugate pair, each scaled so its dominant coordinate (the largest share of the
    kinetic energy ``diag(mass) |phi|^2``) is 1, named by ``motion_of(phi, energy)``,
    sorted by natural frequency.

    Parameters
    ----------
    mass : ndarray, shape (n, n)
        The mass matrix (its diagonal weighs the energy shares).
    state_matrix : ndarray, shape (2n, 2n)
        The first-order system matrix.
    coordinates : sequence of str
        The names of the ``n`` coordinates.
    motion_of : callable
        ``(phi, energy) -> str``: a mode's name.
    label : str
        The model's name, :attr:`ModeSet.model`.
    """
    n = mass.shape[0]
    poles, vectors = np.linalg.eig(state_matrix)
    weights = np.diag(mass)
    modes = []
    for s, v in zip(poles, vectors.T, strict=True):
        if s.imag < -1e-9 * max(abs(s), 1.0):
            continue  # keep one of each conjugate pair
        phi = v[:n]
        energy = weights * np.abs(phi) ** 2
        energy = energy / energy.sum()
        k = int(np.argmax(energy))
        wn = abs(s)
        modes.append(
            Mode(
                pole=complex(s.real, max(s.imag, 0.0)),
                natural_frequency_hz=float(wn / (2 * np.pi)),
                damped_frequency_hz=float(max(s.imag, 0.0) / (2 * np.pi)),
                damping_ratio=float(-s.real / wn) if wn > 0 else 1.0,
                shape={c: complex(x) for c, x in zip(coordinates, phi / phi[k], strict=True)},
                energy_fractions={c: float(e) for c, e in zip(coordinates, energy, strict=True)},
                dominant=coordinates[k],
                motion=motion_of(phi, energy),
            )
        )
    modes.sort(key=lambda m: (m.natural_frequency_hz, m.damping_ratio))
    return ModeSet(modes=tuple(modes), model=label)


#: Coupled planes: (translation, rotation, sign) with the rotation centre height on the body
#: z-axis ``z_c = sign * Re(translation / rotation)`` (``d_x = x + psi z``, ``d_y = y - theta z``).
_PLANES = (("y", "theta", 1.0), ("x", "psi", -1.0))


def motion_name(phi: np.ndarray, energy: np.ndarray) -> str:
    """Name of a motion from its displacement shape ``phi`` (6, complex, over
    :data:`cabctl.core.signals.DOF`) and energy shares ``energy`` (6, summing to 1): the
    dominant coordinate, and in a coupled plane the rotation centre (module docstring)."""
    k = int(np.argmax(energy))
    for trans, rot, sign in _PLANES:
        i, j = DOF.index(trans), DOF.index(rot)
        if k not in (i, j):
            continue
        share = energy[i] / (energy[i] + energy[j])
        if share > 0.8:
            return MOTION[trans]
        if share < 0.2:
            return MOTION[rot]
        centre = sign * (phi[i] / phi[j]).real
        return MOTION[rot] if centre < 0 else MOTION[trans]
    return MOTION[DOF[k]]


def coupled_modes(params: CabParams, model: str = "general") -> ModeSet:
    """Coupled modes of the cab ``p`` in the ``"general"`` or ``"eq10"`` linear model."""
    return modes_of(second_order(params, model))


#: Which coupled mode stands in for each Eq. 11 frequency in :func:`modal_frequencies`.
MODAL_LAMBDAS = {
    "lambda1": "longitudinal",
    "lambda2": "lateral",
    "lambda3": "heave",
    "lambda4": "roll",
    "lambda5": "pitch",
    "lambda6": "yaw",
}


def modal_frequencies(params: CabParams, model: str = "general") -> dict[str, float]:
    """Coupled-mode natural frequencies in the roles of Eq. 11's ``lambda1 .. lambda6``
    [rad/s]: ``lambda4`` is the roll mode, ``lambda5`` the pitch mode, and so on
    (:data:`MODAL_LAMBDAS`).

    Eq. 11's ``lambda4``, ``lambda5`` are partial frequencies with the cab held laterally
    (longitudinally); with stiff bushings they lie far above the roll and pitch modes a
    cab actually shows, so Table 1 is better checked with these.
    """
    ms = coupled_modes(params, model)
    return {
        key: 2 * np.pi * ms.by_motion(motion).natural_frequency_hz
        for key, motion in MODAL_LAMBDAS.items()
    }
