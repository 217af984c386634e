"""RK4's stability limit on a cab: the largest stable time step, and the checks of ``dt``.

RK4 is stable for ``h lambda`` inside its stability region (on the negative
  real axis to -2.785, on the imaginary axis to +-2.828) for every eigenvalue ``lambda`` of
  the cab linearised at the design pose, with each mount's stiffest end stop added along its
  axis, at its tangent stiffness at the deepest penetration the travel allows (a progressive
  stop stiffens as it is compressed; :func:`rk4_step_limit`); ``dt`` must stay below
  :data:`STEP_MARGIN` (80 %) of that limit, since the linearisation leaves out the air
  bellows' stiffening in deep compression.

:func:`check_step` checks ``dt`` for one cab, :func:`check_design_steps` for many at once.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from cabctl.cab.params import CabParams
from cabctl.cab.state_limits import bounds
from cabctl.core.errors import ParameterError
from cabctl.core.kinematics import point_jacobian
from cabctl.core.signals import MOUNT_NAMES
from cabctl.core.validation import check_number
from cabctl.linear.models import design_matrices, stroke_maps

__all__ = [
    "RK4_IMAGINARY_LIMIT",
    "RK4_REAL_LIMIT",
    "STEP_MARGIN",
    "StepLimit",
    "applied_extremes",
    "check_applied_damping",
    "check_design_steps",
    "check_step",
    "rk4_amplification",
    "rk4_radius",
    "rk4_step_limit",
]

#: RK4's stability limit on the negative real axis, ``h lambda >= -2.785`` [-].
RK4_REAL_LIMIT = 2.785
#: RK4's stability limit on the imaginary axis, ``|h lambda| <= 2 sqrt(2)`` [-].
RK4_IMAGINARY_LIMIT = 2.0 * np.sqrt(2.0)
#: Largest ``dt`` as a fraction of the linear RK4 limit [-].
STEP_MARGIN = 0.8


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
def _linear_system(params: CabParams, bump_stops: bool):
    """``(M^-1 K, M^-1 D, M^-1 a_i, a_i)`` of the design-pose linearisation
    (:func:`cabctl.linear.models.general_matrices`, the numbers of
    :func:`~cabctl.linear.models.general_model`), ``K`` with the end stops (if
    ``bump_stops``), ``D`` without the axial dampers: ``a_i`` (4, 6) maps ``q`` to mount
    ``i``'s axial stroke, so the damping ``k`` adds ``M^-1 sum_i k_i a_i a_i^T``."""
    return tuple(part[0] for part in _linear_systems([params], bump_stops))


def _linear_systems(designs: list, bump_stops: bool) -> tuple:
    """:func:`_linear_system` of each of ``designs``, stacked: ``(n, 6, 6)``, ``(n, 6, 6)``,
    ``(n, 6, 4)``, ``(n, 4, 6)`` (:func:`cabctl.linear.models.design_matrices`; the same
    numbers as one cab at a time)."""
    mass, K, damping, axial = design_matrices(designs)
    k = np.array([params.damping for params in designs])
    # a[:, None] * a of each mount: np.outer's products, without its argument handling
    aa = axial[:, :, :, None] * axial[:, :, None, :]
    D = damping - sum(k[:, i, None, None] * aa[:, i] for i in range(axial.shape[1]))
    if bump_stops:
        stops = np.empty((len(designs), 4))
        for row, params in zip(stops, designs, strict=True):
            b = bounds(params)
            row[:] = [_stop_stiffness(params, i, b) for i in range(4)]
        for i in range(axial.shape[1]):
            K = K + stops[:, i, None, None] * aa[:, i]
    Minv = np.linalg.inv(mass)
    return Minv @ K, Minv @ D, Minv @ axial.swapaxes(-1, -2), axial


@functools.lru_cache(maxsize=32)
def _elements(params: CabParams, bump_stops: bool) -> dict:
    """The stiffness matrix of each element of the linearisation by (kind, mount), for
    naming the mode that sets a limit (:func:`_name_mode`)."""
    axial = stroke_maps(params)[0]
    horizontal = np.diag([1.0, 1.0, 0.0])
    elements = {}
    for i, mount in enumerate(params.mounts):
        J = point_jacobian(params.positions[i])
        a = np.outer(axial[i], axial[i])
        elements[("springs", mount.name)] = params.vertical_stiffness[i] * a
        elements[("bushings", mount.name)] = mount.bushing_stiffness * (J.T @ horizontal @ J)
        stiffness = _stop_stiffness(params, i) if bump_stops else 0.0
        if stiffness > 0:
            elements[("end stops", mount.name)] = stiffness * a
    for bar in params.anti_roll_bars:
        s = axial[bar.mounts[0]] - axial[bar.mounts[1]]
        elements[("anti-roll bars", f"the {bar.axle} axle")] = bar.rate * np.outer(s, s)
    for rod in params.rods:
        s = rod.direction @ point_jacobian(rod.cab_point)
        elements[("rods", rod.name)] = rod.stiffness * np.outer(s, s)
    return elements


def _stop_stiffness(params: CabParams, i: int, b=None) -> float:
    """The stiffest of mount ``i``'s end stops [N/m]: each stop's tangent stiffness at the
    deepest penetration its direction's stroke bound allows (``b``, default
    :func:`bounds` of ``params``; a stop the bound keeps the stroke from reaching counts 0)."""
    b = bounds(params) if b is None else b
    stroke_min, stroke_max = b.stroke_min, b.stroke_max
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
    axial = _linear_system(params, bump_stops)[3]
    poles, vectors = np.linalg.eig(_system_matrix(params, bump_stops, k))
    steps = _pole_step_limits(poles)
    if not np.isfinite(steps).any():
        return StepLimit(np.inf, 0j, "none")
    j = int(np.argmin(steps))
    n = len(poles) // 2
    lam = complex(poles[j])
    if abs(lam.imag) < 1e-9 * abs(lam):
        lam = complex(lam.real, 0.0)
    mode = _name_mode(lam, vectors[:n, j], _elements(params, bump_stops), k, axial)
    return StepLimit(dt_max=float(steps[j]), pole=lam, mode=mode)


def _system_matrix(params: CabParams, bump_stops: bool, k) -> np.ndarray:
    """``[[0, I], [-M^-1 K, -M^-1 D]]`` of the design-pose linearisation
    (:func:`_linear_system`) with the axial damping ``k`` [N s/m] (4)."""
    system = (part[None] for part in _linear_system(params, bool(bump_stops)))
    return _system_matrices(*system, np.asarray(k, dtype=float)[None])[0]


def _system_matrices(MK, MD0, Ma, axial, k) -> np.ndarray:
    """:func:`_system_matrix` of each row of stacked linearisations (:func:`_linear_systems`,
    ``(m, ...)``) with its damping setting ``k`` (m, 4) [N s/m]: (m, 12, 12)."""
    m, n = MK.shape[:2]
    A = np.zeros((m, 2 * n, 2 * n))
    A[:, :n, n:] = np.eye(n)
    A[:, n:, :n] = -MK
    A[:, n:, n:] = -(MD0 + (Ma * k[:, None, :]) @ axial)
    return A


def _limiting(poles: np.ndarray) -> np.ndarray:
    """The poles that can limit the step: neither rigid nor unstable (no step matters
    there), the upper one of a conjugate pair."""
    size = np.abs(poles)
    return (size > 1e-9) & (poles.real <= 1e-9 * size) & (poles.imag >= 0)


def _pole_step_limits(poles: np.ndarray) -> np.ndarray:
    """The RK4 step limit [s] of each pole (:func:`rk4_radius` over ``|lambda|``; inf for
    a rigid or unstable mode, no step matter, and for the lower of a conjugate pair)."""
    size = np.abs(poles)
    keep = _limiting(poles)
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


#: Bounds of :func:`rk4_radius` over the closed left half-plane's directions [-]: 2.6156 at
#: its least (about 123 degrees from the positive real axis), 2.9601 at its largest (about
#: 98 degrees), measured on 20 001 directions; rounded outwards.
_RADIUS_BOUNDS = (2.6, 3.0)


def _batch_step_limits(matrices: np.ndarray) -> np.ndarray:
    """The RK4 step limit [s] of each first-order system matrix (:func:`rk4_step_limit`'s
    rule), in one batched eigenvalue solve. Only the poles that can set a matrix's limit
    get their radius: a pole's limit is at least ``2.6 / |lambda|`` and the largest pole's
    at most ``3.0 / |lambda_max|`` (:data:`_RADIUS_BOUNDS`), so one with ``|lambda|`` below
    ``2.6 / 3.0`` of the largest cannot be the least; the result is the same."""
    poles = np.linalg.eigvals(matrices)
    size = np.abs(poles)
    eligible = _limiting(poles)
    largest = np.where(eligible, size, 0.0).max(axis=1, keepdims=True)
    low, high = _RADIUS_BOUNDS
    candidates = eligible & (size >= (low / high) * largest)
    steps = np.full(poles.shape, np.inf)
    steps[candidates] = _pole_step_limits(poles[candidates])
    return steps.min(axis=1)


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
    owner, settings = [], []
    for i, (params, extra) in enumerate(zip(designs, applied, strict=True)):
        seen = set()  # a setting met twice (a passive law's own damping) is solved once
        for k in (params.damping, params.damping_min, params.damping_max, *extra):
            k = np.asarray(k, dtype=float)
            k = k if k.shape == (4,) else np.broadcast_to(k, (4,))
            if k.tobytes() not in seen:
                seen.add(k.tobytes())
                owner.append(i)
                settings.append(k)
    if not settings:
        return dt
    system = _linear_systems(designs, bool(bump_stops))
    owner, settings = np.array(owner), np.array(settings)
    chunks = [slice(a, a + _BATCH) for a in range(0, len(settings), _BATCH)]
    limit = np.concatenate(
        [
            _batch_step_limits(_system_matrices(*(m[owner[c]] for m in system), settings[c]))
            for c in chunks
        ]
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
