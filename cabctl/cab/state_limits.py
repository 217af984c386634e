"""The states no cab on four mounts can be in: the state and stroke bounds of a cab.

A simulation refuses to start from, and stops on reaching, a state beyond these limits:

* **Roll and pitch** within :data:`ANGLE_LIMIT` (30 deg). At 30 deg a mount at half the cab's
  track from the CG (0.6 .. 0.66 m on the default cab) has moved 0.30 .. 0.33 m vertically:
  its whole 0.30 m strut length. The Tait-Bryan Z-Y-X angles themselves hold to 90 deg pitch,
  so the limit is the cab's, far inside the coordinates' range. Yaw is not bounded by itself:
  a yawed cab shows as tilted, lengthened struts (the mount checks below).
* **Velocities** of the CG within :data:`VELOCITY_LIMIT` (10 m/s, the speed of a 5 m free
  fall) and **body rates** within :data:`RATE_LIMIT` (10 rad/s, which moves a mount 1 m
  from the CG at 10 m/s). Cab vibration stays below about 1 m/s and 2 rad/s; a bump taken at
  speed below 3 m/s.
* **Mounts**: every strut keeps a length above :data:`MIN_LENGTH_FRACTION` of its design
  length (below it the cab point has reached its frame point: the cab through the frame), an
  air bellow stays short of solid (:meth:`cabctl.cab.springs.AirSpring.stroke_to_solid`), and the
  stroke stays within the mount's travel, :data:`TRAVEL_FACTOR` (4) times its stop's
  ``clearance`` in each direction (bump, rebound): the free stroke, then the stop compressed
  by three more, 105 mm at the usual 35 mm: 31.5 kN in a linear 300 kN/m stop -- ten times a
  mount's static load, a blow that breaks the mount -- and 242 kN in the default cab's
  progressive bump stop. The limit holds with ``bump_stops=False`` too: leaving the stops out
  of the model does not give the real mount more travel.

:func:`check_initial_state` applies them to ``x0`` (as ParameterError, before anything is
compiled); the run's checks (:mod:`cabctl.sim.divergence`) apply them to every recorded row;
the RK4 step limit is :mod:`cabctl.sim.step_limit`'s.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from cabctl.cab.params import CabParams
from cabctl.core.errors import ParameterError
from cabctl.core.kinematics import rotation
from cabctl.core.signals import STATE_UNIT, STATES

__all__ = [
    "ANGLES",
    "ANGLE_LIMIT",
    "MIN_LENGTH_FRACTION",
    "PITCH_LIMIT",
    "RATES",
    "RATE_LIMIT",
    "ROLL_LIMIT",
    "STATE_BOUNDS",
    "TRAVEL_FACTOR",
    "VELOCITIES",
    "VELOCITY_LIMIT",
    "Bounds",
    "bounds",
    "check_initial_state",
    "degrees_text",
    "state_reason",
    "stroke_reason",
    "strut_lengths",
]

ANGLE_LIMIT = float(np.radians(30.0))
#: Largest roll [rad].
ROLL_LIMIT = ANGLE_LIMIT
#: Largest pitch [rad].
PITCH_LIMIT = ANGLE_LIMIT
#: Largest CG velocity component [m/s] (a 5 m free fall).
VELOCITY_LIMIT = 10.0
#: Largest body rate component [rad/s].
RATE_LIMIT = 10.0
#: A mount's travel in bump (rebound), in units of its bump (rebound) stop's clearance [-].
TRAVEL_FACTOR = 4.0
#: Shortest strut, as a fraction of its design length [-]: shorter, the cab has reached the
#: frame point (a run records ``|E - G| - L``, which cannot go below ``-L``, so the check
#: needs a band, not zero).
MIN_LENGTH_FRACTION = 0.1
#: The bounded angles: state name -> (motion, limit [rad]).
ANGLES = {"theta": ("roll", ROLL_LIMIT), "psi": ("pitch", PITCH_LIMIT)}
#: The bounded CG velocities.
VELOCITIES = ("v_x", "v_y", "v_z")
#: The bounded body rates.
RATES = ("omega_x", "omega_y", "omega_z")


# ----------------------------------------------------------------------------- the bounds
@dataclass(frozen=True)
class Bounds:
    """The state and stroke bounds of one cab (:func:`bounds`).

    Attributes
    ----------
    state : ndarray, shape (12,)
        ``|x_j| <= state[j]`` [SI] (inf: not bounded by itself: positions, yaw).
    stroke_min, stroke_max : ndarray, shape (4,)
        Each mount's stroke range [m], ``stroke_min < 0 < stroke_max``.
    compression : tuple of str
        Per mount, what sets ``stroke_min``: ``"travel"``, ``"length"`` (the strut's
        shortest, :data:`MIN_LENGTH_FRACTION`) or ``"solid"`` (the air bellow's volume).
    travel : ndarray, shape (4, 2)
        Each mount's travel in bump and in rebound, ``TRAVEL_FACTOR`` times the bump and
        the rebound stop's clearance [m].
    lengths : ndarray, shape (4,)
        Each strut's design length [m].
    """

    state: np.ndarray
    stroke_min: np.ndarray
    stroke_max: np.ndarray
    compression: tuple[str, ...]
    travel: np.ndarray
    lengths: np.ndarray


def _state_bounds() -> np.ndarray:
    state = np.full(12, np.inf)
    for name, (_, limit) in ANGLES.items():
        state[STATES.index(name)] = limit
    for name in VELOCITIES:
        state[STATES.index(name)] = VELOCITY_LIMIT
    for name in RATES:
        state[STATES.index(name)] = RATE_LIMIT
    state.setflags(write=False)
    return state


#: The bound of each state, the same for every cab (inf: unbounded) [m, rad, m/s, rad/s].
STATE_BOUNDS = _state_bounds()


@functools.lru_cache(maxsize=32)
def bounds(params: CabParams) -> Bounds:
    """The state and stroke bounds of ``params`` (module docstring; cached per cab)."""
    state = STATE_BOUNDS.copy()
    stroke_min, stroke_max, why, travel = _stroke_range(params)
    lengths = np.array(params.lengths, dtype=float)
    for array in (state, stroke_min, stroke_max, travel, lengths):
        array.setflags(write=False)
    return Bounds(state, stroke_min, stroke_max, why, travel, lengths)


def _stroke_range(params: CabParams):
    """``(stroke_min, stroke_max, compression, travel)`` of :class:`Bounds` [m]."""
    travel = TRAVEL_FACTOR * np.array(
        [[m.bump_stop.clearance, m.rebound_stop.clearance] for m in params.mounts]
    )
    lowest, why = [], []
    for mount, reach in zip(params.mounts, travel[:, 0], strict=True):
        options = {"travel": reach, "length": (1.0 - MIN_LENGTH_FRACTION) * mount.length}
        solid = getattr(mount.spring, "stroke_to_solid", None)
        if solid is not None:
            options["solid"] = (1.0 - MIN_LENGTH_FRACTION) * solid()
        reason = min(options, key=options.get)
        lowest.append(-options[reason])
        why.append(reason)
    return np.array(lowest), np.array(travel[:, 1]), tuple(why), travel


def degrees_text(value: float) -> str:
    return f"{np.degrees(value):.0f} deg"


def state_reason(name: str, value: float, params: CabParams) -> str | None:
    """Why the state ``name = value`` is beyond its limit (None: within)."""
    if name in ANGLES:
        motion, limit = ANGLES[name]
        if abs(value) > limit:
            axis = 1 if name == "theta" else 0  # roll moves the mounts by y, pitch by x
            i = int(np.argmax(np.abs(params.positions[:, axis])))
            mount = params.mounts[i]
            lever = abs(params.positions[i, axis])
            return (
                f"{motion} beyond the cab's limit of {limit:.2f} rad ({degrees_text(limit)}): "
                f"there the mount {mount.name}, {lever:.3g} m from the CG, moves "
                f"{lever * np.sin(limit):.2f} m on a {mount.length:g} m strut (the Tait-Bryan "
                "angles would hold to 90 deg pitch)"
            )
    elif name in VELOCITIES:
        if abs(value) > VELOCITY_LIMIT:
            return (
                f"beyond the limit of {VELOCITY_LIMIT:g} m/s, the speed of a 5 m free fall "
                "(cab vibration stays below about 1 m/s)"
            )
    elif name in RATES and abs(value) > RATE_LIMIT:
        return (
            f"beyond the limit of {RATE_LIMIT:g} rad/s, which would move a mount 1 m from the "
            "CG at 10 m/s (cab vibration stays below about 2 rad/s)"
        )
    return None


def stroke_reason(params: CabParams, i: int, stroke: float) -> str | None:
    """Why mount ``i``'s stroke [m] is beyond its range (None: within)."""
    b = bounds(params)
    mount = params.mounts[i]
    if stroke < b.stroke_min[i]:
        length = mount.length + stroke
        if b.compression[i] == "length":
            return (
                f"strut {mount.name} {length:.3f} m long ({mount.length:g} m at the design "
                f"pose, {MIN_LENGTH_FRACTION:.0%} of it the shortest): the cab has reached "
                "the frame"
            )
        if b.compression[i] == "solid":
            solid = -mount.spring.stroke_to_solid()
            return (
                f"stroke {mount.name} = {stroke:.3f} m: the air bellow is compressed to "
                f"within {MIN_LENGTH_FRACTION:.0%} of solid ({solid:.3f} m)"
            )
    if stroke < b.stroke_min[i] or stroke > b.stroke_max[i]:
        side = "bump" if stroke < 0 else "rebound"
        stop = mount.bump_stop if stroke < 0 else mount.rebound_stop
        reach = b.travel[i, 0 if stroke < 0 else 1]
        return (
            f"stroke {mount.name} = {stroke:.3f} m beyond the mount's travel in {side} of "
            f"{'-' if stroke < 0 else '+'}{reach:.3f} m ({TRAVEL_FACTOR:g} x its {side} "
            f"stop's clearance {stop.clearance:g} m: the free stroke, then the stop "
            f"compressed by {TRAVEL_FACTOR - 1:g} more)"
        )
    return None


def strut_lengths(x: np.ndarray, params: CabParams, frame: np.ndarray | None = None) -> np.ndarray:
    """Signed length of each strut at state ``x`` [m]: ``|E_i - G_i|``, negative when the cab
    point ``E_i`` is below its frame point ``G_i`` (the cab pushed through the frame).

    ``frame`` is the model's 24 frame inputs (default: at rest); the struts are vertical at
    the design pose, so the sign is that of the vertical component of ``E_i - G_i``.
    """
    x = np.asarray(x, dtype=float)
    displacement = np.zeros((4, 3)) if frame is None else np.reshape(frame[:12], (4, 3))
    R = rotation(*x[3:6])
    d = x[:3] + params.positions @ R.T - (params.frame_points + displacement)
    return np.copysign(np.linalg.norm(d, axis=1), d[:, 2])


# --------------------------------------------------------------------------- initial state
def check_initial_state(x0: np.ndarray, params: CabParams, frame=None) -> None:
    """Raise ParameterError if the initial state ``x0`` (12, :data:`STATES`) is beyond the
    cab's physical limits (module docstring), naming the field, value, unit, limit and why.

    The mounts are checked against the frame at rest (or ``frame``, the 24 frame inputs);
    the run itself checks the same limits against the frame's actual motion.
    """
    x0 = np.asarray(x0, dtype=float)
    if frame is None and not x0.any():
        return  # the design pose with the frame at rest: within every limit
    b = bounds(params)
    bad = ~np.isfinite(x0) | (np.abs(x0) > b.state)
    if bad.any():
        j = int(np.argmax(bad))
        name, unit = STATES[j], STATE_UNIT[STATES[j]]
        if not np.isfinite(x0[j]):
            raise ParameterError(f"x0.{name} = {x0[j]!r} [{unit}]: must be finite")
        raise ParameterError(f"x0.{name} = {x0[j]:g} [{unit}]: {state_reason(name, x0[j], params)}")
    lengths = strut_lengths(x0, params, frame)
    strokes = lengths - b.lengths
    through = lengths <= MIN_LENGTH_FRACTION * b.lengths
    if not (through.any() or (strokes < b.stroke_min).any() or (strokes > b.stroke_max).any()):
        return
    pose = ", ".join(
        f"{name} = {x0[j]:g} {STATE_UNIT[name]}" for j, name in enumerate(STATES[:6]) if x0[j]
    )
    for i, mount in enumerate(params.mounts):
        if through[i]:
            raise ParameterError(
                f"x0 ({pose}): strut {mount.name} would be {lengths[i]:.3f} m long "
                f"({mount.length:g} m at the design pose): the cab point at or below its frame "
                "point, the cab pushed through the frame"
            )
        reason = stroke_reason(params, i, strokes[i])
        if reason:
            raise ParameterError(f"x0 ({pose}): {reason}")
