"""Named test scenarios for damper control laws.

Each scenario is built for a cab, because its frequencies follow the cab's modes (computed
with the dampers at their soft end, ``k_min``, where resonance and instability live):

- ``parametric_roll`` (default): vertical frame motion -- all four mounts in phase,
  35 mm at 1.85 times the soft cab's roll-mode frequency -- for 60 s, from a 1 mrad roll.
  The mounts' stiffness rises and falls with the heave stroke, so the roll stiffness is
  modulated at the excitation frequency: near twice the roll frequency, the principal
  (Mathieu) parametric resonance. On the default cab (anti-roll bar, progressive stops) the
  heave at these frequencies reaches 55 mm of stroke, into the stops, and it is the stops
  that pump the roll (Floquet, 0.98-1.37 Hz at k_min: growth up to +1.1 1/s with them,
  -0.14 1/s without; linear springs of the bellows' rate alike), and the band where the
  soft cab's roll grows lies below twice the roll mode:
  measured over 40 s at 35 mm, the roll grows from 1 mrad to 13, 10 and 4 mrad at 1.8,
  1.85 and 1.9 times the roll mode and decays at 1.95, 2.0 and 2.1 (and at 10 or 20 mm
  everywhere); the hard passive cab's decays.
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
from dataclasses import dataclass, field, replace

from cabctl.cab.params import CabParams
from cabctl.core.errors import ParameterError
from cabctl.core.validation import check_number
from cabctl.excitation import Chirp, RoadExcitation, Sine
from cabctl.excitation.base import Excitation
from cabctl.linear.modes import coupled_modes
from cabctl.sim.engine import as_excitation

__all__ = [
    "PARAMETRIC_RATIO",
    "SCENARIOS",
    "Scenario",
    "accelerating",
    "as_scenario",
    "parametric_roll",
    "pitch_resonance",
    "random_road",
    "roll_resonance",
    "scenario",
]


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
        Initial state offsets (:data:`cabctl.core.signals.STATES` names) [m, rad, m/s, rad/s].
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


#: Excitation frequency of the parametric-roll scenario over the soft cab's roll mode [-]:
#: the middle of the band where the default cab's soft roll grows under 35 mm of frame heave
#: (1.8-1.9, measured by simulation; module docstring).
PARAMETRIC_RATIO = 1.85


def parametric_roll(params: CabParams) -> Scenario:
    f_roll = _soft_mode_hz(params, "roll")
    f = PARAMETRIC_RATIO * f_roll
    return Scenario(
        "parametric_roll",
        f"frame heave 35 mm at {PARAMETRIC_RATIO:g} x roll mode ({f:.3f} Hz), from 1 mrad roll",
        Sine(amplitude_m=0.035, frequency_hz=f, pattern="heave", ramp_s=2.0),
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
        Chirp(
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


def as_scenario(
    spec,
    params: CabParams,
    *,
    name: str | None = None,
    role: str = "scenario",
    t_end: float | None = None,
    default_t_end: float = 10.0,
    x0: dict | None = None,
) -> Scenario:
    """A :class:`Scenario` from a scenario name, an excitation spec string, an excitation
    or a scenario itself.

    Parameters
    ----------
    spec : str, Excitation or Scenario
        What to run: a name of :data:`SCENARIOS` (built for ``params``), a spec
        ``KIND:key=value,...`` (:func:`cabctl.excitation.parse_excitation`) or an object.
    params : CabParams
        The cab (a named scenario's frequencies follow its modes).
    name : str, optional
        The scenario's name; default the name, or the excitation's spec.
    role : str
        What ``spec`` is, in error messages (``"scenario"``, ``"road"``, ...).
    t_end : float, optional
        Horizon [s], replacing the scenario's.
    default_t_end : float
        Horizon of a bare excitation without a natural length [s].
    x0 : dict, optional
        Initial state offsets of a bare excitation (a named scenario keeps its own).
    """
    if isinstance(spec, str) and spec.strip() in SCENARIOS:
        spec = scenario(spec.strip(), params)
    if isinstance(spec, Scenario):
        case = spec
    else:
        if isinstance(spec, str) and ":" not in spec:
            close = difflib.get_close_matches(spec.strip(), list(SCENARIOS), n=1, cutoff=0.5)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise ParameterError(
                f"{role} = {spec!r}: neither a scenario ({', '.join(SCENARIOS)}) nor an "
                f"excitation spec KIND:key=value,...{hint}"
            )
        excitation = as_excitation(spec, role)
        if not isinstance(excitation, Excitation):
            raise ParameterError(f"{role} = {spec!r}: expected a scenario name or a spec")
        text = excitation.to_spec()  # every field, defaults included
        given = spec.strip() if isinstance(spec, str) else text
        horizon = excitation.duration_hint or default_t_end
        description = text if (name or given) != text else f"{excitation.kind} frame motion"
        case = Scenario(name or given, description, excitation, horizon, dict(x0 or {}))
    if name is not None and case.name != name:
        case = replace(case, name=name)
    if t_end is not None:
        case = replace(case, t_end=check_number(f"{role} t_end", t_end, "s", positive=True))
    return case
