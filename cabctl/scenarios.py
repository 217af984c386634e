"""Named test scenarios for damper control laws.

Each scenario is built for a cab, because its frequencies follow the cab's modes (computed
with the dampers at their soft end, ``k_min``, where resonance and instability live):

- ``parametric_roll`` (default): vertical frame motion -- all four mounts in phase,
  35 mm at twice the roll-mode frequency -- for 60 s, from a 1 mrad roll. The air bellows'
  tangent stiffness n p A^2 / V rises and falls with the heave stroke, so the roll stiffness
  is modulated at twice the roll frequency: the principal (Mathieu) parametric resonance.
  Measured on the default cab: the soft passive cab's roll grows about tenfold in 55 s and
  oscillates at half the excitation frequency, while the hard passive cab's decays.
- ``roll_resonance``: frame torsion (left/right anti-phase), 3 mm at the roll-mode
  frequency, 30 s -- the classic resonance of the paper's Fig. 7.
- ``pitch_resonance``: frame bending (front/rear anti-phase), 3 mm at the pitch-mode
  frequency, 30 s.
- ``accelerating``: a logarithmic frame-torsion sweep, 3 mm, 0.2 -> 3 Hz over 60 s: the
  excitation frequencies a vehicle accelerating sweeps through, crossing the roll and pitch
  modes and Table 1's adverse ratios.
- ``random_road``: ISO 8608 class C road at 60 km/h, 30 s, with the isotropic road's
  wavelength-dependent coherence of wheel tracks 2 m apart, through the truck's primary
  suspension (:class:`cabctl.excitation.RoadExcitation`).
"""

from __future__ import annotations

import difflib
from collections.abc import Callable
from dataclasses import dataclass, field

from cabctl.errors import ParameterError
from cabctl.excitation import RoadExcitation, Sine, Sweep
from cabctl.modes import coupled_modes
from cabctl.params import CabParams


@dataclass(frozen=True)
class Scenario:
    """An excitation, a horizon and an initial state, for one cab.

    Attributes
    ----------
    name : str
        Scenario name.
    description : str
        One line for reports.
    excitation : object
        Frame motion (:mod:`cabctl.excitation`).
    t_end : float
        Simulated time [s].
    x0 : dict
        Initial state offsets (:data:`cabctl.signals.STATES` names) [m, rad, m/s, rad/s].
    """

    name: str
    description: str
    excitation: object
    t_end: float
    x0: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        """JSON-ready description."""
        return {
            "name": self.name,
            "description": self.description,
            "excitation": self.excitation.describe(),
            "t_end_s": self.t_end,
            "x0": dict(self.x0),
        }


def _soft_mode_hz(params: CabParams, motion: str) -> float:
    soft = params.with_damping(params.damping_min)
    return coupled_modes(soft).by_motion(motion).damped_frequency_hz


def parametric_roll(params: CabParams) -> Scenario:
    f_roll = _soft_mode_hz(params, "roll")
    return Scenario(
        "parametric_roll",
        f"frame heave 35 mm at 2 x roll mode ({2 * f_roll:.3f} Hz), from 1 mrad roll",
        Sine(amplitude_m=0.035, frequency_hz=2 * f_roll, pattern="heave", ramp_s=2.0),
        60.0,
        {"theta": 1e-3},
    )


def roll_resonance(params: CabParams) -> Scenario:
    f_roll = _soft_mode_hz(params, "roll")
    return Scenario(
        "roll_resonance",
        f"frame torsion 3 mm at the roll mode ({f_roll:.3f} Hz)",
        Sine(amplitude_m=0.003, frequency_hz=f_roll, pattern="torsion", ramp_s=2.0),
        30.0,
    )


def pitch_resonance(params: CabParams) -> Scenario:
    f_pitch = _soft_mode_hz(params, "pitch")
    return Scenario(
        "pitch_resonance",
        f"frame bending 3 mm at the pitch mode ({f_pitch:.3f} Hz)",
        Sine(amplitude_m=0.003, frequency_hz=f_pitch, pattern="bending", ramp_s=2.0),
        30.0,
    )


def accelerating(params: CabParams) -> Scenario:
    return Scenario(
        "accelerating",
        "frame torsion 3 mm, log sweep 0.2 -> 3 Hz over 60 s (vehicle accelerating)",
        Sweep(
            amplitude_m=0.003,
            f_start_hz=0.2,
            f_end_hz=3.0,
            duration_s=60.0,
            law="log",
            pattern="torsion",
        ),
        60.0,
    )


def random_road(params: CabParams) -> Scenario:
    return Scenario(
        "random_road",
        "ISO 8608 class C road at 60 km/h, coherent wheel tracks",
        RoadExcitation("C", 60 / 3.6, seed=1),
        30.0,
    )


SCENARIOS: dict[str, Callable[[CabParams], Scenario]] = {
    "parametric_roll": parametric_roll,
    "roll_resonance": roll_resonance,
    "pitch_resonance": pitch_resonance,
    "accelerating": accelerating,
    "random_road": random_road,
}


def scenario(name: str, params: CabParams) -> Scenario:
    """The scenario ``name`` for the cab ``params``."""
    if name not in SCENARIOS:
        close = difflib.get_close_matches(name, list(SCENARIOS), n=1, cutoff=0.5)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise ParameterError(f"scenario = {name!r}: unknown{hint} (known: {', '.join(SCENARIOS)})")
    return SCENARIOS[name](params)
