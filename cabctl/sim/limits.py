"""The physical limits of a cab simulation, in one place.

A simulation refuses to start from, and stops on reaching, a state that no cab on four mounts
can be in, and refuses a time step at which its RK4 integrator cannot be stable. The limits:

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
* **Time step**: RK4 is stable for ``h lambda`` inside its stability region (on the negative
  real axis to -2.785, on the imaginary axis to +-2.828) for every eigenvalue ``lambda`` of
  the cab linearised at the design pose, with each mount's stiffest end stop added along its
  axis, at its tangent stiffness at the deepest penetration the travel allows (a progressive
  stop stiffens as it is compressed; :func:`rk4_step_limit`); ``dt`` must stay below
  :data:`STEP_MARGIN` (80 %) of that limit, since the linearisation leaves out the air
  bellows' stiffening in deep compression.

:func:`check_initial_state` applies the state limits to ``x0`` (as ParameterError, before
anything is compiled); :func:`limit_ratio`, inside the compiled step, reduces them to one
number per recorded row (> 1: beyond), the column a run's check reads, and the peak a
sweep keeps (a run beyond 1 is flagged diverged); :func:`divergence` finds the first row
beyond and says what (the engine raises SimulationError); :func:`check_step` checks
``dt``.
"""

from __future__ import annotations

import functools
import threading
from dataclasses import dataclass

import numpy as np

from cabctl.cab.params import CabParams
from cabctl.core.errors import ParameterError, check_number
from cabctl.core.signals import MOUNT_NAMES, STATES

#: Largest roll and pitch [rad] (30 deg; module docstring).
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
#: RK4's stability limit on the negative real axis, ``h lambda >= -2.785`` [-].
RK4_REAL_LIMIT = 2.785
#: RK4's stability limit on the imaginary axis, ``|h lambda| <= 2 sqrt(2)`` [-].
RK4_IMAGINARY_LIMIT = 2.0 * np.sqrt(2.0)
#: Largest ``dt`` as a fraction of the linear RK4 limit [-].
STEP_MARGIN = 0.8

_ANGLES = {"theta": ("roll", ROLL_LIMIT), "psi": ("pitch", PITCH_LIMIT)}
_VELOCITIES = ("v_x", "v_y", "v_z")
_RATES = ("omega_x", "omega_y", "omega_z")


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
    for name, (_, limit) in _ANGLES.items():
        state[STATES.index(name)] = limit
    for name in _VELOCITIES:
        state[STATES.index(name)] = VELOCITY_LIMIT
    for name in _RATES:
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


def _degrees(value: float) -> str:
    return f"{np.degrees(value):.0f} deg"


def _state_reason(name: str, value: float, params: CabParams) -> str | None:
    """Why the state ``name = value`` is beyond its limit (None: within)."""
    if name in _ANGLES:
        motion, limit = _ANGLES[name]
        if abs(value) > limit:
            axis = 1 if name == "theta" else 0  # roll moves the mounts by y, pitch by x
            i = int(np.argmax(np.abs(params.positions[:, axis])))
            mount = params.mounts[i]
            lever = abs(params.positions[i, axis])
            return (
                f"{motion} beyond the cab's limit of {limit:.2f} rad ({_degrees(limit)}): "
                f"there the mount {mount.name}, {lever:.3g} m from the CG, moves "
                f"{lever * np.sin(limit):.2f} m on a {mount.length:g} m strut (the Tait-Bryan "
                "angles would hold to 90 deg pitch)"
            )
    elif name in _VELOCITIES:
        if abs(value) > VELOCITY_LIMIT:
            return (
                f"beyond the limit of {VELOCITY_LIMIT:g} m/s, the speed of a 5 m free fall "
                "(cab vibration stays below about 1 m/s)"
            )
    elif name in _RATES and abs(value) > RATE_LIMIT:
        return (
            f"beyond the limit of {RATE_LIMIT:g} rad/s, which would move a mount 1 m from the "
            "CG at 10 m/s (cab vibration stays below about 2 rad/s)"
        )
    return None


def _stroke_reason(params: CabParams, i: int, stroke: float) -> str | None:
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


# ------------------------------------------------------------------------ geometry (numpy)
def rotation(theta: float, psi: float, phi: float) -> np.ndarray:
    """Rotation matrix body -> fixed of the Tait-Bryan Z-Y-X angles [rad] (numpy)."""
    ct, st = np.cos(theta), np.sin(theta)
    cp, sp = np.cos(psi), np.sin(psi)
    cf, sf = np.cos(phi), np.sin(phi)
    Rx = np.array([[1, 0, 0], [0, ct, -st], [0, st, ct]])
    Ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    Rz = np.array([[cf, -sf, 0], [sf, cf, 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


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
    from cabctl.core.signals import STATE_UNIT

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
        raise ParameterError(
            f"x0.{name} = {x0[j]:g} [{unit}]: {_state_reason(name, x0[j], params)}"
        )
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
        reason = _stroke_reason(params, i, strokes[i])
        if reason:
            raise ParameterError(f"x0 ({pose}): {reason}")


# ------------------------------------------------------------------------------ divergence
@dataclass(frozen=True)
class Violation:
    """The first recorded row beyond a limit (:func:`divergence`).

    Attributes
    ----------
    row : int
        Its index among the rows checked (``len(rows)``: the state after them).
    what : str
        The quantity, its value and the limit it passed.
    state : ndarray
        The state there (12).
    """

    row: int
    what: str
    state: np.ndarray

    def message(self, t: float) -> str:
        """``simulation diverged at t = ... s: <what>; state ...``."""
        state = ", ".join(f"{n} = {v:.4g}" for n, v in zip(STATES, self.state, strict=True))
        return f"simulation diverged at t = {t:.4f} s: {self.what}; state: {state}"


class RowScan:
    """The fast path of :func:`divergence` for recorded rows of one layout.

    The bounded states (roll, pitch, velocities, rates: columns 3 .. 11) and the strokes
    (columns ``strokes_at`` .. ``strokes_at + 3``, if given) are one span of each row. The
    scan copies that span into a contiguous buffer (one strided copy: numpy reductions
    over a few strided columns pay per row, not per value), takes its magnitude and
    compares it with each column's limit, tiled (inf for the columns in between): no
    element beyond clears the rows. The strokes are compared with their nearer bound, a
    sufficient test for asymmetric ones. A NaN compares false; it never leaves the state
    once there, so a finite ``final`` state is what rules it out. Buffers are per thread
    (engines are shared between threads).

    Parameters
    ----------
    params : CabParams
        The cab.
    strokes_at : int, optional
        Column of the first stroke (mount order); None: states only.
    rows : int
        Rows of the largest block scanned (the limits are tiled for it).
    """

    def __init__(self, params: CabParams, strokes_at: int | None = None, rows: int = 1000):
        self.params = params
        self.strokes_at = strokes_at
        b = bounds(params)
        self.stop = 12 if strokes_at is None else max(12, strokes_at + 4)
        limit = np.full(self.stop - 3, np.inf)
        limit[:9] = b.state[3:12]
        if strokes_at is not None:
            limit[strokes_at - 3 : strokes_at + 1] = np.minimum(-b.stroke_min, b.stroke_max)
        self.limits = np.ascontiguousarray(np.tile(limit, (max(rows, 1), 1)))
        self._local = threading.local()

    def clear(self, rows: np.ndarray, final: np.ndarray) -> bool:
        """Whether ``rows`` and ``final`` are certainly within every limit."""
        if not np.isfinite(final).all():
            return False
        n = len(rows)
        if n > len(self.limits):
            return False  # a block larger than planned: the exact scan decides
        local = self._local
        if getattr(local, "block", None) is None:
            local.block = np.empty_like(self.limits)
            local.beyond = np.empty(self.limits.shape, dtype=bool)
        block, beyond = local.block[:n], local.beyond[:n]
        np.copyto(block, rows[:, 3 : self.stop])
        np.abs(block, out=block)
        return not np.greater(block, self.limits[:n], out=beyond).any()


def divergence(
    rows: np.ndarray,
    final: np.ndarray,
    params: CabParams,
    strokes_at: int | None = None,
    scan: RowScan | None = None,
) -> Violation | None:
    """The first of the recorded ``rows`` beyond a limit, or ``final`` (12, the state after
    them) non-finite; None if all are within.

    ``rows`` (n, >= 12) hold the state in their first 12 columns and, from column
    ``strokes_at`` on, the four strokes [m] (None: not recorded, not checked). ``scan``
    (:class:`RowScan` of the same layout) is a fast path tried first; without it every row
    is scanned.
    """
    if scan is not None and scan.clear(rows, final):
        return None
    b = bounds(params)
    states = rows[:, :12]
    bad = ~np.isfinite(states) | (np.abs(states) > b.state)
    strokes = None if strokes_at is None else rows[:, strokes_at : strokes_at + 4]
    if strokes is not None:
        bad_strokes = ~np.isfinite(strokes) | (strokes < b.stroke_min) | (strokes > b.stroke_max)
        beyond = bad.any(axis=1) | bad_strokes.any(axis=1)
    else:
        beyond = bad.any(axis=1)
    if not beyond.any():
        if np.isfinite(final).all():
            return None
        j = int(np.argmax(~np.isfinite(final)))
        return Violation(len(states), f"state {STATES[j]} = {final[j]}", np.array(final))
    r = int(np.argmax(beyond))
    x = np.array(states[r])
    if not np.isfinite(x).all():
        j = int(np.argmax(~np.isfinite(x)))
        return Violation(r, f"state {STATES[j]} = {x[j]}", x)
    if strokes is not None:
        for i in range(4):
            if not np.isfinite(strokes[r, i]):
                return Violation(r, f"stroke {MOUNT_NAMES[i]} = {strokes[r, i]}", x)
            reason = _stroke_reason(params, i, float(strokes[r, i]))
            if reason:
                return Violation(r, reason, x)
    j = int(np.argmax(bad[r]))
    name = STATES[j]
    if name in _ANGLES:
        motion, limit = _ANGLES[name]
        what = (
            f"{motion} {name} = {np.degrees(x[j]):.1f} deg beyond the cab's limit of "
            f"+-{_degrees(limit)}"
        )
    else:
        unit = "m/s" if name in _VELOCITIES else "rad/s"
        what = f"{name} = {x[j]:.4g} {unit} beyond the limit of +-{b.state[j]:g} {unit}"
    return Violation(r, what, x)


def limit_ratio(x, strokes, params: CabParams, inverse_strokes=None):
    """The largest ratio of a bounded state or a stroke to its limit (> 1: beyond), on
    CasADi symbols: recorded per row by the compiled step (the one column the run's check
    reads) and kept as a peak by a sweep's metrics step.

    ``x`` is the state (12), ``strokes`` the four strokes [m]; ``inverse_strokes``, the
    inverses of :class:`Bounds`'s ``(stroke_max, stroke_min)`` [1/m] (symbols of a parametric
    step, :mod:`cabctl.cab.vector`), default ``params``'s. Branch-free selects, as the
    model's end stops (no libm ``fmax``). A NaN compares false and may not show here: the
    checks rule it out from the state (a NaN never leaves it once there).
    """
    import casadi as ca

    b = bounds(params) if inverse_strokes is None else None
    terms = [
        ca.fabs(x[j]) * (1.0 / STATE_BOUNDS[j]) for j in range(12) if np.isfinite(STATE_BOUNDS[j])
    ]
    if inverse_strokes is None:
        inverse_strokes = (1.0 / b.stroke_max, 1.0 / b.stroke_min)
    inverse_max, inverse_min = inverse_strokes
    for i in range(4):
        u = strokes[i]
        terms.append(ca.if_else(u > 0, u * inverse_max[i], u * inverse_min[i]))
    peak = terms[0]
    for term in terms[1:]:
        peak = ca.if_else(term > peak, term, peak)
    return peak


# ------------------------------------------------------------------------------- time step
@dataclass(frozen=True)
class StepLimit:
    """RK4's stability limit on one cab (:func:`rk4_step_limit`).

    Attributes
    ----------
    dt_max : float
        Largest stable step of the linearised cab [s].
    pole : complex
        The eigenvalue ``lambda`` that sets it [1/s] (``Im >= 0``).
    mode : str
        What makes that mode stiff: the element holding most of its energy
        (``"end stops of front_left, front_right"``, ``"bushings of all four mounts"``), or
        for a real (overdamped) pole the dampers (``"dampers of rear_left, rear_right"``).
    """

    dt_max: float
    pole: complex
    mode: str

    @property
    def frequency_hz(self) -> float:
        """``|lambda| / 2 pi`` [Hz]."""
        return float(abs(self.pole) / (2 * np.pi))

    @property
    def damping_ratio(self) -> float:
        """``-Re(lambda) / |lambda|`` [-] (1 for a real pole)."""
        return float(-self.pole.real / abs(self.pole)) if self.pole else 0.0

    def describe(self) -> str:
        """``stiffest mode: <mode>, f = ... Hz, zeta = ...`` (a real pole: its value)."""
        if self.pole.imag == 0:
            return f"stiffest mode: {self.mode}, a real pole at {self.pole.real:.4g} 1/s"
        return (
            f"stiffest mode: {self.mode}, f = {self.frequency_hz:.2f} Hz, "
            f"zeta = {self.damping_ratio:.2f}"
        )


def rk4_amplification(z) -> np.ndarray:
    """RK4's amplification factor ``|R(z)|``, ``R(z) = 1 + z + z^2/2 + z^3/6 + z^4/24``."""
    z = np.asarray(z, dtype=complex)
    return np.abs(1 + z * (1 + z * (1 / 2 + z * (1 / 6 + z / 24))))


def rk4_radius(direction) -> np.ndarray:
    """How far RK4's stability region reaches from 0 along each ``direction`` (unit complex
    numbers in the closed left half-plane) [-]: the first ``r`` with ``|R(r d)| > 1``.

    2.785 along the negative real axis, 2.828 along the imaginary one (the region's
    boundary touches the axis there and ``|R|`` stays below 1 inside). A grid of ``r`` to
    4, then bisection of the first crossing to round-off, for all directions at once.
    """
    d = np.atleast_1d(np.asarray(direction, dtype=complex))
    step = 4.0 / 400
    r = np.arange(1, 401) * step
    outside = rk4_amplification(np.outer(d, r)) > 1.0 + 1e-12
    found = outside.any(axis=1)
    hi = np.where(found, r[np.argmax(outside, axis=1)], r[-1])
    lo = hi - step
    for _ in range(45):
        mid = 0.5 * (lo + hi)
        inside = rk4_amplification(mid * d) <= 1.0 + 1e-12
        lo, hi = np.where(inside, mid, lo), np.where(inside, hi, mid)
    return np.where(found, lo, r[-1])


@functools.lru_cache(maxsize=32)
def _linear_parts(params: CabParams, bump_stops: bool):
    """``(M^-1, K with the stops, D without the axial dampers, a_i, elements)`` of the
    design-pose linearisation (:func:`cabctl.linear.models.general_model`): ``a_i`` (4, 6) maps
    ``q`` to mount ``i``'s axial stroke, ``elements`` the stiffness matrix of each element
    by (kind, mount) for naming a mode."""
    from cabctl.core.kinematics import point_jacobian
    from cabctl.linear.models import general_model

    model = general_model(params)
    horizontal = np.diag([1.0, 1.0, 0.0])
    axial = model.stroke_map
    K = np.array(model.stiffness)
    D = np.array(model.damping) - sum(
        k * np.outer(a, a) for k, a in zip(params.damping, axial, strict=True)
    )
    elements = {}
    for i, mount in enumerate(params.mounts):
        J = point_jacobian(params.positions[i])
        a = np.outer(axial[i], axial[i])
        elements[("springs", mount.name)] = params.vertical_stiffness[i] * a
        elements[("bushings", mount.name)] = mount.bushing_stiffness * (J.T @ horizontal @ J)
        stiffness = _stop_stiffness(params, i) if bump_stops else 0.0
        if stiffness > 0:
            stop = stiffness * a
            elements[("end stops", mount.name)] = stop
            K = K + stop
    for bar in params.anti_roll_bars:
        s = axial[bar.mounts[0]] - axial[bar.mounts[1]]
        elements[("anti-roll bars", f"the {bar.axle} axle")] = bar.rate * np.outer(s, s)
    for rod in params.rods:
        s = rod.direction @ point_jacobian(rod.cab_point)
        elements[("rods", rod.name)] = rod.stiffness * np.outer(s, s)
    return np.linalg.inv(model.mass), K, D, axial, elements


def _stop_stiffness(params: CabParams, i: int) -> float:
    """The stiffest of mount ``i``'s end stops [N/m]: each stop's tangent stiffness at the
    deepest penetration its direction's stroke bound allows (:func:`bounds`; a stop the
    bound keeps the stroke from reaching counts 0)."""
    stroke_min, stroke_max = _stroke_range(params)[:2]
    mount = params.mounts[i]
    stiffest = 0.0
    reaches = ((mount.bump_stop, -stroke_min[i]), (mount.rebound_stop, stroke_max[i]))
    for stop, reach in reaches:
        if stop.engaged and reach > stop.clearance:
            stiffest = max(stiffest, stop.tangent_stiffness(reach - stop.clearance))
    return stiffest


def rk4_step_limit(params: CabParams, bump_stops: bool = True, damping=None) -> StepLimit:
    """The largest stable RK4 step of the cab linearised at the design pose.

    The eigenvalues ``lambda`` of the first-order system ``[[0, I], [-M^-1 K, -M^-1 D]]``
    (:func:`cabctl.linear.models.general_model`) with, if ``bump_stops``, each mount's stiffest
    end stop added along its axis, at its tangent stiffness at the deepest penetration the
    stroke bounds allow (:func:`bounds`; stiffest while a stop is engaged that deep); the
    step limit of each is :func:`rk4_radius` of its direction over ``|lambda|``, the
    smallest is returned.
    Cached per cab and damping (a few milliseconds the first time).

    Parameters
    ----------
    params : CabParams
        The cab.
    bump_stops : bool
        Add the end stops' stiffness.
    damping : float or array of 4, optional
        The axial damping ``k_z`` [N s/m]; default the worst of the passive values and the
        semi-active range's ends (``damping_min``, ``damping_max``).
    """
    if damping is None:
        return _range_step_limit(params, bool(bump_stops))
    k = np.broadcast_to(np.asarray(damping, dtype=float), (4,))
    return _step_limit(params, bool(bump_stops), tuple(float(v) for v in k))


@functools.lru_cache(maxsize=32)
def _range_step_limit(params: CabParams, bump_stops: bool) -> StepLimit:
    """The smallest step limit of the passive damping and the semi-active range's ends."""
    sets = (params.damping, params.damping_min, params.damping_max)
    limits = [_step_limit(params, bump_stops, tuple(float(v) for v in k)) for k in sets]
    return min(limits, key=lambda s: s.dt_max)


@functools.lru_cache(maxsize=256)
def _step_limit(params: CabParams, bump_stops: bool, k: tuple[float, ...]) -> StepLimit:
    """:func:`rk4_step_limit` for one damping setting ``k`` [N s/m] (4)."""
    *_, axial, elements = _linear_parts(params, bump_stops)
    poles, vectors = np.linalg.eig(_system_matrix(params, bump_stops, k))
    steps = _pole_step_limits(poles)
    if not np.isfinite(steps).any():
        return StepLimit(np.inf, 0j, "none")
    j = int(np.argmin(steps))
    n = len(poles) // 2
    lam = complex(poles[j])
    if abs(lam.imag) < 1e-9 * abs(lam):
        lam = complex(lam.real, 0.0)
    mode = _name_mode(lam, vectors[:n, j], elements, k, axial)
    return StepLimit(dt_max=float(steps[j]), pole=lam, mode=mode)


def _system_matrix(params: CabParams, bump_stops: bool, k) -> np.ndarray:
    """``[[0, I], [-M^-1 K, -M^-1 D]]`` of the design-pose linearisation
    (:func:`_linear_parts`) with the axial damping ``k`` [N s/m] (4)."""
    Minv, K, D0, axial, _ = _linear_parts(params, bool(bump_stops))
    n = K.shape[0]
    D = D0 + np.einsum("i,ij,ik->jk", np.asarray(k, dtype=float), axial, axial)
    return np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ K, -Minv @ D]])


def _pole_step_limits(poles: np.ndarray) -> np.ndarray:
    """The RK4 step limit [s] of each pole (:func:`rk4_radius` over ``|lambda|``; inf for
    a rigid or unstable mode, no step matter, and for the lower of a conjugate pair)."""
    size = np.abs(poles)
    keep = (size > 1e-9) & (poles.real <= 1e-9 * size) & (poles.imag >= 0)
    steps = np.full(poles.shape, np.inf)
    steps[keep] = rk4_radius(poles[keep] / size[keep]) / size[keep]
    return steps


def _name_mode(lam, shape, elements, k, axial) -> str:
    """The element kind holding most of the mode's energy (dampers' dissipation for an
    overdamped, real mode), and the mounts where it holds at least 80 % of the largest."""
    if lam.imag == 0:  # overdamped: the dampers set it
        share = {("dampers", MOUNT_NAMES[i]): k[i] * abs(axial[i] @ shape) ** 2 for i in range(4)}
    else:
        share = {key: float(np.real(np.conj(shape) @ Ke @ shape)) for key, Ke in elements.items()}
    kinds: dict[str, float] = {}
    for (kind, _), value in share.items():
        kinds[kind] = kinds.get(kind, 0.0) + value
    kind = max(kinds, key=kinds.get)
    values = {label: v for (kind_, label), v in share.items() if kind_ == kind}
    top = max(values.values())
    labels = [label for label, v in values.items() if v >= 0.8 * top]
    where = "all four mounts" if labels == list(MOUNT_NAMES) else ", ".join(labels)
    return f"{kind} of {where}"


def check_step(
    params: CabParams, dt, bump_stops: bool = True, damping=None, field: str = "dt"
) -> float:
    """``dt`` [s] checked to be a positive number within :data:`STEP_MARGIN` of the RK4 limit
    (:func:`rk4_step_limit`, ``damping`` as there); returns it.

    Raises
    ------
    ParameterError
        ``dt`` is not a positive finite number, or too large for this cab (the message
        gives the limit and the mode that sets it).
    """
    dt = check_number(field, dt, "s", positive=True)
    limit = rk4_step_limit(params, bump_stops, damping)
    if dt > STEP_MARGIN * limit.dt_max:
        stops = "with" if bump_stops else "without"
        raise ParameterError(
            f"{field} = {dt:g} s is too large for this cab: RK4 is stable up to about "
            f"{limit.dt_max:.3g} s here ({limit.describe()}, linearised {stops} end stops); "
            f"use dt <= {STEP_MARGIN * limit.dt_max:.3g} s ({STEP_MARGIN:.0%} of it: the "
            "linearisation leaves out the air bellows' stiffening in deep compression)"
        )
    return dt


#: System matrices per batched eigenvalue solve of :func:`check_design_steps` (bounds its
#: memory: 4.6 kB a matrix).
_BATCH = 2048


def _batch_step_limits(matrices: list) -> np.ndarray:
    """The RK4 step limit [s] of each first-order system matrix (:func:`rk4_step_limit`'s
    rule), in one batched eigenvalue solve."""
    return _pole_step_limits(np.linalg.eigvals(np.array(matrices))).min(axis=1)


def applied_extremes(dampings) -> tuple:
    """The per-mount largest and smallest of ``dampings`` [N s/m] (arrays of 4), or none:
    the two settings that bound the step limit of every damping between them
    (:func:`check_applied_damping`)."""
    if len(dampings) == 0:
        return ()
    k = np.asarray(dampings, dtype=float)
    return (k.max(axis=0), k.min(axis=0))


def check_design_steps(
    designs, dt, bump_stops: bool = True, applied=None, labels=None, field: str = "dt"
) -> float:
    """:func:`check_step` and :func:`check_applied_damping` of many cabs at once (a design
    sweep's): one batched eigenvalue solve and one :func:`rk4_radius` for all of them,
    instead of a few milliseconds per cab; the same limits (to the eigensolver's
    round-off), and the same error, naming the stiffest mode, for the first cab that fails.

    Parameters
    ----------
    designs : sequence of CabParams
        The cabs (checked already, :func:`cabctl.sim.engine.check_params`).
    dt : float
        The step [s].
    bump_stops : bool
        Add the end stops' stiffness (:func:`rk4_step_limit`).
    applied : sequence, optional
        Per cab, the damping settings [N s/m] (arrays of 4) that laws which are not
        semi-active apply as they are (:func:`check_applied_damping`), checked besides
        the cab's own passive damping and semi-active range.
    labels : sequence of str, optional
        Per cab, what an error starts with (default ``params[i] ('<name>'): ``).
    field : str
        The step's name in an error.

    Returns
    -------
    float
        ``dt`` [s].

    Raises
    ------
    ParameterError
        As :func:`check_step`, prefixed with the failing cab's label.
    """
    dt = check_number(field, dt, "s", positive=True)
    designs = list(designs)
    applied = [()] * len(designs) if applied is None else list(applied)
    if labels is None:
        labels = [f"params[{i}] ({params.name!r}): " for i, params in enumerate(designs)]
    matrices, owner, settings = [], [], []
    for i, (params, extra) in enumerate(zip(designs, applied, strict=True)):
        for k in (params.damping, params.damping_min, params.damping_max, *extra):
            k = np.broadcast_to(np.asarray(k, dtype=float), (4,))
            matrices.append(_system_matrix(params, bump_stops, k))
            owner.append(i)
            settings.append(k)
    if not matrices:
        return dt
    limit = np.concatenate(
        [_batch_step_limits(matrices[a : a + _BATCH]) for a in range(0, len(matrices), _BATCH)]
    )
    for j in np.flatnonzero(dt > STEP_MARGIN * limit):
        i = owner[j]
        try:
            check_step(designs[i], dt, bump_stops, damping=settings[j], field=field)
        except ParameterError as exc:
            raise ParameterError(f"{labels[i]}{exc}") from None
    return dt


def check_applied_damping(params: CabParams, dt, bump_stops: bool, laws) -> None:
    """``dt`` checked (:func:`check_step`) against the damping that laws which are not
    semi-active apply as it is (``law.initial_damping``), once for all of them.

    Checked at the per-mount largest and smallest damping of the laws: two eigenvalue
    problems for a whole sweep instead of one per run. A single mode's ``|lambda|`` is its
    undamped frequency while it is underdamped, whatever the damping, and grows with it
    once overdamped (the fast real pole tends to ``k / m``), so the limit falls as the
    damping rises; in the coupled cab it is not exactly monotone, and a setting between the
    two ends may allow a step up to about 6 % smaller than both (``tests/test_limits.py``
    bounds it by 10 %), which :data:`STEP_MARGIN` (80 % of the limit) covers.
    """
    applied = [law.initial_damping(params) for law in laws if not law.semi_active]
    for k in applied_extremes(applied):
        check_step(params, dt, bump_stops, damping=k)


__all__ = [
    "ANGLE_LIMIT",
    "MIN_LENGTH_FRACTION",
    "PITCH_LIMIT",
    "RATE_LIMIT",
    "RK4_IMAGINARY_LIMIT",
    "RK4_REAL_LIMIT",
    "ROLL_LIMIT",
    "STEP_MARGIN",
    "TRAVEL_FACTOR",
    "VELOCITY_LIMIT",
    "Bounds",
    "RowScan",
    "StepLimit",
    "Violation",
    "applied_extremes",
    "bounds",
    "check_applied_damping",
    "check_design_steps",
    "check_initial_state",
    "check_step",
    "divergence",
    "limit_ratio",
    "rk4_amplification",
    "rk4_radius",
    "rk4_step_limit",
    "strut_lengths",
]
