"""Floquet stability of the cab under periodic frame motion.

The cab driven by a steady sine with fixed dampers has a periodic steady response
(:mod:`cabctl.floquet.cab_period_map`). Its Floquet multipliers
(:mod:`cabctl.floquet.orbits`) say whether that response is stable, and if not, how fast a
disturbance grows (``ln|mu|_max / T``) and in which motion: a principal parametric roll is a
roll-dominated multiplier leaving through -1 (the cab rolling at half the excitation
frequency), a roll that grows in step with the forcing one leaving through +1 (the default
cab's, under heave into its stops).

Where several periodic responses coexist (a resonance bent over by the progressive
stops: between its folds, a large and a small orbit and an unstable one between them),
Newton's method finds the one nearest its guess; :func:`stability` starts from the design
pose unless given ``x_guess``, for example the end state of a simulation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cabctl.cab.params import CabParams
from cabctl.core.errors import ParameterError
from cabctl.core.signals import DOF, STATES
from cabctl.excitation import Excitation, Sine
from cabctl.floquet.cab_period_map import (
    compiled_period_map,
    forcing_parameters,
    settled_by_period_map,
    settled_state,
)
from cabctl.floquet.orbits import PeriodicOrbit, shoot
from cabctl.linear.modes import motion_name

__all__ = [
    "ORBIT_SECONDS",
    "Stability",
    "check_periodic",
    "critical_motion",
    "resolve_damping",
    "stability",
]

#: Wall-clock time of one stability verdict [s]: the settled start, the periodic orbit and
#: its Floquet multipliers, 0.21-0.24 s for the default cab on a two-core machine; for
#: sizing work before it starts (:class:`cabctl.core.work.WorkPlan`).
ORBIT_SECONDS = 0.25


@dataclass(frozen=True, eq=False)
class Stability:
    """The Floquet verdict on the cab's periodic response.

    Attributes
    ----------
    orbit : PeriodicOrbit
        The periodic orbit (state at phase zero, monodromy, multipliers).
    damping : ndarray
        The fixed k_z of each mount [N s/m].
    excitation : Sine
        The forcing.
    motion : str
        The motion the critical multiplier's eigenvector lies in (``"roll"``, ``"heave"``,
        ...; :func:`cabctl.linear.modes.motion_name`).
    """

    orbit: PeriodicOrbit
    damping: np.ndarray
    excitation: Sine
    motion: str

    @property
    def multipliers(self) -> np.ndarray:
        """Floquet multipliers, largest modulus first."""
        return self.orbit.multipliers

    @property
    def max_multiplier(self) -> float:
        """``|mu|_max`` [-]."""
        return self.orbit.max_multiplier

    @property
    def growth_rate_per_s(self) -> float:
        """``ln|mu|_max / T`` [1/s]: positive, a disturbance grows."""
        return self.orbit.growth_rate_per_s

    @property
    def period_s(self) -> float:
        """The forcing period ``T`` [s]."""
        return self.orbit.period

    @property
    def stable(self) -> bool:
        """Whether the periodic response is stable."""
        return self.orbit.stable

    @property
    def kind(self) -> str:
        """How the critical multiplier sits: period doubling, fold or complex pair."""
        return self.orbit.kind

    def to_dict(self) -> dict:
        """JSON-ready summary."""
        return {
            "excitation": self.excitation.describe(),
            "damping_n_s_m": self.damping.tolist(),
            "period_s": self.period_s,
            "max_multiplier": self.max_multiplier,
            "growth_rate_per_s": self.growth_rate_per_s,
            "stable": self.stable,
            "critical_motion": self.motion,
            "critical_kind": self.kind,
            "multipliers": [[float(m.real), float(m.imag)] for m in self.multipliers],
            "orbit_residual": self.orbit.residual,
        }


def check_periodic(excitation) -> Sine:
    """``excitation`` if it is a steady sine, else a ParameterError saying why."""
    if isinstance(excitation, Sine):
        return excitation
    kind = getattr(excitation, "kind", type(excitation).__name__)
    if isinstance(excitation, Excitation):
        raise ParameterError(
            f"excitation = {kind!r}: Floquet analysis needs a periodic excitation, a steady "
            "sine; a road, a bump or a sweep has no period (simulate it instead)"
        )
    raise ParameterError(f"excitation = {excitation!r}: expected a cabctl.excitation.Sine")


def resolve_damping(params: CabParams, damping) -> np.ndarray:
    """The fixed k_z of each mount [N s/m]: ``None`` the cab's passive dampers, ``"soft"``
    / ``"hard"`` the ends of the semi-active range, one number or four."""
    if damping is None:
        return np.array(params.damping)
    if isinstance(damping, str):
        if damping not in ("soft", "hard"):
            raise ParameterError(
                f"damping = {damping!r}: expected 'soft', 'hard', a number or 4 numbers [N s/m]"
            )
        return np.array(params.damping_min if damping == "soft" else params.damping_max)
    return np.array(params.with_damping(damping).damping)


def stability(
    params: CabParams,
    excitation: Sine,
    damping=None,
    *,
    x_guess=None,
    settle_periods: int = 0,
    bump_stops: bool = True,
    parametric: bool = False,
) -> Stability:
    """Floquet stability of the cab's periodic response to a steady sine.

    Parameters
    ----------
    params : CabParams
        The cab.
    excitation : Sine
        The periodic frame motion (its ramp is left out).
    damping : None, "soft", "hard", float or 4 floats
        Fixed k_z [N s/m]: None the cab's passive dampers, "soft"/"hard" k_min/k_max.
    x_guess : array_like (12), optional
        Guess of the orbit's state at phase zero; default the design pose.
    settle_periods : int
        If > 0 (and no ``x_guess``), the guess is the state after that many forcing periods
        simulated from rest: the response the cab settles to, where several coexist.
    bump_stops : bool
        Include the end stops.
    parametric : bool
        False (default): the period map's compiled code has the cab's numbers folded in,
        one library per cab, about 1.17x faster a step. True: they are an input (the cab
        vector of :mod:`cabctl.cab.vector`), so every cab of one
        :func:`~cabctl.cab.vector.structure_key` shares one library: a design sweep
        compiles once. The multipliers are the same to round-off. ``settle_periods`` then
        settles by the period map itself (a simulation would build the design's own
        engine): the guess differs from the simulated one by the two step grids' error,
        and Newton finds the same orbit from either where both lie in its basin.

    Raises
    ------
    ParameterError
        The excitation is not a steady sine, or the damping is invalid.
    SimulationError
        The orbit search did not converge, or the settling response went non-finite (the
        message says what to try).
    """
    sine = check_periodic(excitation)
    k = resolve_damping(params, damping)
    period = 1.0 / sine.frequency_hz
    forcing = forcing_parameters(sine, k)
    period_map, steps = compiled_period_map(
        params, sine.axis, bump_stops, period, parametric=bool(parametric)
    )
    if x_guess is not None:
        guess = np.asarray(x_guess, dtype=float)
    elif settle_periods > 0 and parametric:
        guess = settled_by_period_map(period_map, period, forcing, int(settle_periods))
    elif settle_periods > 0:
        guess = settled_state(params, sine, k, int(settle_periods), bump_stops)
    else:
        guess = np.zeros(12)
    orbit = shoot(period_map, period, guess, forcing, steps)
    return Stability(orbit, k, sine, critical_motion(params, orbit))


def critical_motion(params: CabParams, orbit: PeriodicOrbit) -> str:
    """The motion of the critical multiplier's eigenvector: its displacement part weighted
    by mass and inertia, named as a mode is (:func:`cabctl.linear.modes.motion_name`)."""
    mu, vectors = np.linalg.eig(orbit.monodromy)
    v = vectors[:, int(np.argmax(np.abs(mu)))]
    q = v[: len(DOF)]
    weights = np.array([params.mass] * 3 + list(np.diag(params.inertia_matrix)))
    energy = weights * np.abs(q) ** 2
    if not energy.sum() > 0:  # a rate-only vector: use the rates
        q = v[len(DOF) : len(STATES)]
        energy = weights * np.abs(q) ** 2
    return motion_name(q, energy / energy.sum())
