"""The truck between the road and the frame under the cab: the chassis model and the
primary-suspension filter.

A module of its own, not part of :mod:`cabctl.excitation.road`: the chassis is a property
of the truck, not of the road, and applies to any road input, generated or measured.

Chassis model
-------------
:func:`chassis_matrices` assembles the linear small-motion model of a
:class:`~cabctl.cab.truck.TruckParams` in second-order form

    M q'' + D q' + K q = K_r r + D_r r'

with ``q`` the sprung frame's heave [m], roll [rad] and pitch [rad] about its centre of
mass, its modal coordinates [m] and the wheel-side heights [m] (one per wheel side on
elastic tyres), and ``r`` the road heights under the wheel sides [m]. Every element is a
spring and damper on a deflection linear in ``q`` and ``r``: each tyre (wheel minus road),
each primary spring (frame at its seat minus wheel) and each anti-roll bar (the difference
of the left and right spring deflections over the spring track). The frame point at
``(x, y)`` moves ``z + y theta - (x - x_cg) psi + sum_k shape_k eta_k`` (ISO 8855: pitch
positive nose down). The outputs are the frame heights at the four cab-mount frame points.

:func:`chassis_response` is its exact frequency response, road heights to those frame
heights, and :func:`mount_spectra` uses it per Fourier harmonic of a road passed at
constant speed, each wheel meeting the road at its axle's position.

A one-axle truck (:meth:`~cabctl.cab.truck.TruckParams.filter`) cannot pitch; there each
cab-mount pair meets the road at its own position (:func:`mount_road_offsets`), the
primary-suspension filter of earlier versions (:func:`chassis_transfer`,
:func:`frame_response`).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cabctl.cab.params import check_params
from cabctl.cab.truck import SIDES, TruckParams
from cabctl.core.errors import ParameterError
from cabctl.core.memo import byte_bounded_cache
from cabctl.core.rational import rational_response
from cabctl.core.signals import MOUNT_NAMES
from cabctl.core.validation import check_number

__all__ = [
    "TRUCK_NAMES",
    "ChassisMatrices",
    "chassis_matrices",
    "chassis_matrices_at",
    "chassis_response",
    "chassis_transfer",
    "check_truck",
    "frame_response",
    "mount_profiles",
    "mount_road_offsets",
    "mount_spectra",
    "track_transfer",
    "truck_of",
    "truck_text",
]

#: The built-in trucks a spec (``truck=6x4``) or an option names, and how each is made.
TRUCK_NAMES = {
    "6x4": TruckParams.default,
    "4x2": TruckParams.two_axle,
    "filter": TruckParams.filter,
}


@functools.cache
def _builtin(name: str) -> TruckParams:
    return TRUCK_NAMES[name]()


def truck_of(name: str, value) -> TruckParams | None:
    """The truck a spec value or argument ``value`` names, checked (``name`` labels errors).

    ``value`` is a :class:`~cabctl.cab.truck.TruckParams`, None, or text: a built-in
    truck of :data:`TRUCK_NAMES` (``6x4``, ``4x2``, ``filter``), ``none``, or the path of
    a truck file ``FILE.toml`` (:meth:`~cabctl.cab.truck.TruckParams.from_toml`).
    """
    if value is None or isinstance(value, TruckParams):
        return value
    if not isinstance(value, str):
        raise ParameterError(
            f"{name} = {value!r}: expected a TruckParams, a built-in truck "
            f"({', '.join(TRUCK_NAMES)}) or a truck file FILE.toml"
        )
    text = value.strip()
    if text.lower() in TRUCK_NAMES:
        return _builtin(text.lower())
    if text.lower() in ("none", "off"):
        return None
    if text.lower().endswith(".toml"):
        truck = TruckParams.from_toml(text)
        object.__setattr__(truck, "_source", str(Path(text).resolve()))
        return truck
    if text.startswith("unsaved("):
        raise ParameterError(
            f"{name} = {value!r}: a truck built in Python has no spec text; save it "
            "(TruckParams.save(path)) and give the file"
        )
    raise ParameterError(
        f"{name} = {value!r}: expected a built-in truck ({', '.join(TRUCK_NAMES)}), none, "
        "or a truck file FILE.toml"
    )


def truck_text(truck: TruckParams) -> str:
    """The spec text of a truck: its built-in name, the file it was read from, or
    ``unsaved(<name>)`` for one built in Python (which no spec reads back)."""
    for key in TRUCK_NAMES:
        if truck == _builtin(key):
            return key
    source = getattr(truck, "_source", None)
    if source is not None:
        return source
    return f"unsaved({truck.name})"


#: Harmonics solved at once by :func:`chassis_response` and :func:`track_transfer` (bounds
#: their work arrays to a few MB).
_CHUNK = 4096
#: Largest matrix product of :func:`track_transfer`, rows x modes x columns: OpenBLAS runs
#: products above about 65 536 on several threads, and on a busy machine its threads
#: waited for a core (a transfer of 10 001 harmonics took 28-30 ms in blocks of 4096
#: against 14-15 ms in blocks of 62, which are as fast on an idle one).
_PRODUCT_SIZE = 2**15


def check_truck(truck, who: str = "chassis") -> TruckParams | None:
    """``truck`` if it is None or a :class:`~cabctl.cab.truck.TruckParams`, else
    ParameterError naming ``who``."""
    if truck is None or isinstance(truck, TruckParams):
        return truck
    raise ParameterError(
        f"{who} = {truck!r}: expected a TruckParams (TruckParams.default(), "
        "TruckParams.from_toml(path)) or None"
    )


@dataclass(frozen=True)
class ChassisMatrices:
    """``M q'' + D q' + K q = K_r r + D_r r'`` of a truck, and its cab-mount output map.

    Attributes
    ----------
    mass, damping, stiffness : ndarray, shape (n, n)
        ``M`` [kg, kg m^2], ``D`` [N s/m ...], ``K`` [N/m ...] in the coordinates ``q``.
    road_stiffness, road_damping : ndarray, shape (n, w)
        ``K_r``, ``D_r``: generalized force per road height / road velocity under each
        wheel side.
    mount_map : ndarray, shape (4, n)
        Frame height at each cab-mount frame point per ``q`` [m/m, m/rad], mounts in the
        order of :data:`~cabctl.core.signals.MOUNT_NAMES`.
    coordinates : tuple of str
        Names of ``q``: ``heave``, ``roll``, ``pitch`` (not with one axle), ``mode_<name>``
        per frame mode, ``wheel_<axle>_<side>`` per wheel side on elastic tyres.
    wheels : tuple of str
        Names of the road inputs ``r``: ``<axle>_<side>``, axle by axle, left first.
    wheel_x : ndarray, shape (w,)
        Longitudinal position of each wheel side from the front axle [m].
    wheel_side : ndarray of int, shape (w,)
        0 for a left wheel side (left road track), 1 for a right one.
    """

    mass: np.ndarray
    damping: np.ndarray
    stiffness: np.ndarray
    road_stiffness: np.ndarray
    road_damping: np.ndarray
    mount_map: np.ndarray
    coordinates: tuple[str, ...]
    wheels: tuple[str, ...]
    wheel_x: np.ndarray
    wheel_side: np.ndarray

    def state_matrix(self) -> np.ndarray:
        """``A = [[0, I], [-M^-1 K, -M^-1 D]]`` of the states ``(q, q')``."""
        n = self.mass.shape[0]
        Minv = np.linalg.inv(self.mass)
        return np.block(
            [[np.zeros((n, n)), np.eye(n)], [-Minv @ self.stiffness, -Minv @ self.damping]]
        )


def chassis_matrices(truck: TruckParams, params) -> ChassisMatrices:
    """The chassis model of ``truck`` under the cab ``params`` (module docstring).

    Parameters
    ----------
    truck : TruckParams
        The truck.
    params : CabParams
        The cab: its mount frame points (``frame_points``, x and y) and the truck's
        ``cab_x`` place the outputs.

    Returns
    -------
    ChassisMatrices
    """
    truck = check_truck(truck, "truck")
    if truck is None:
        raise ParameterError("truck = None: expected a TruckParams")
    params = check_params(params)
    return chassis_matrices_at(truck, tuple(map(tuple, truck.mount_points(params))))


@functools.lru_cache(maxsize=16)
def chassis_matrices_at(truck: TruckParams, points: tuple) -> ChassisMatrices:
    """:func:`chassis_matrices` with the cab-mount frame points given: ``points``, four
    ``(x, y)`` in truck coordinates [m] (hashable); cached, the arrays read-only."""
    one_axle = len(truck.axles) == 1
    coords = ["heave", "roll"] + ([] if one_axle else ["pitch"])
    coords += [f"mode_{m.name}" for m in truck.modes]
    n_rigid = 2 if one_axle else 3
    n_modes = len(truck.modes)
    wheel_dof: dict[tuple[int, int], int] = {}
    for a, axle in enumerate(truck.axles):
        if axle.rigid_tyres:
            continue
        for s, side in enumerate(SIDES):
            wheel_dof[(a, s)] = len(coords)
            coords.append(f"wheel_{axle.name}_{side}")
    n = len(coords)
    wheels = truck.wheel_names
    n_w = len(wheels)

    def frame_row(x: float, y: float, shapes) -> np.ndarray:
        row = np.zeros(n)
        row[0] = 1.0
        row[1] = y
        if not one_axle:
            row[2] = -(x - truck.frame_cg_x)
        row[n_rigid : n_rigid + n_modes] = shapes
        return row

    M = np.zeros((n, n))
    M[0, 0] = truck.frame_mass
    M[1, 1] = truck.frame_roll_inertia
    if not one_axle:
        M[2, 2] = truck.frame_pitch_inertia
    for k, mode in enumerate(truck.modes):
        M[n_rigid + k, n_rigid + k] = mode.modal_mass
    K = np.zeros((n, n))
    D = np.zeros((n, n))
    for k, mode in enumerate(truck.modes):
        w = 2.0 * np.pi * mode.frequency_hz
        K[n_rigid + k, n_rigid + k] = mode.modal_mass * w * w
        D[n_rigid + k, n_rigid + k] = 2.0 * mode.damping_ratio * w * mode.modal_mass
    Kr = np.zeros((n, n_w))
    Dr = np.zeros((n, n_w))

    def element(a_row, b_row, stiffness, damping):
        nonlocal K, D, Kr, Dr
        K += stiffness * np.outer(a_row, a_row)
        D += damping * np.outer(a_row, a_row)
        Kr += stiffness * np.outer(a_row, b_row)
        Dr += damping * np.outer(a_row, b_row)

    for a, axle in enumerate(truck.axles):
        deflections = []
        for s in range(2):
            y = (0.5 if s == 0 else -0.5) * axle.spring_track
            shapes = [mode.axle_shapes[a][s] for mode in truck.modes]
            seat = frame_row(axle.x, y, shapes)
            road = np.zeros(n_w)
            road[2 * a + s] = 1.0
            wheel = np.zeros(n)
            if axle.rigid_tyres:  # the spring's lower end rides on the road
                spring_a, spring_b = seat, road
            else:
                wheel[wheel_dof[(a, s)]] = 1.0
                spring_a, spring_b = seat - wheel, np.zeros(n_w)
                M[wheel_dof[(a, s)], wheel_dof[(a, s)]] = 0.5 * axle.mass
                element(wheel, road, axle.tyre_stiffness, axle.tyre_damping)
            element(spring_a, spring_b, axle.suspension_stiffness, axle.suspension_damping)
            deflections.append((spring_a, spring_b))
        if axle.roll_stiffness > 0.0:
            (aL, bL), (aR, bR) = deflections
            element(
                (aL - aR) / axle.spring_track,
                (bL - bR) / axle.spring_track,
                axle.roll_stiffness,
                0.0,
            )
    shapes = truck.mount_shape_matrix()
    C = np.array([frame_row(x, y, shapes[i]) for i, (x, y) in enumerate(points)])
    for array in (M, D, K, Kr, Dr, C):
        array.setflags(write=False)
    return ChassisMatrices(
        mass=M,
        damping=D,
        stiffness=K,
        road_stiffness=Kr,
        road_damping=Dr,
        mount_map=C,
        coordinates=tuple(coords),
        wheels=wheels,
        wheel_x=np.array([axle.x for axle in truck.axles for _ in SIDES]),
        wheel_side=np.array([s for _ in truck.axles for s in range(2)]),
    )


def chassis_response(chassis: ChassisMatrices, frequency_hz) -> np.ndarray:
    """Frame height at the cab mounts per road height under each wheel side, ``H(j 2 pi f)``.

    ``H = C (K - w^2 M + j w D)^-1 (K_r + j w D_r)``, solved frequency by frequency (exact
    to round-off; no modal truncation).

    Parameters
    ----------
    chassis : ChassisMatrices
        From :func:`chassis_matrices`.
    frequency_hz : array_like, shape (m,)
        Frequencies [Hz], >= 0.

    Returns
    -------
    ndarray of complex, shape (m, 4, w)
        ``H`` [-]: mount by mount (:data:`~cabctl.core.signals.MOUNT_NAMES`), wheel side by
        wheel side (``chassis.wheels``).
    """
    f = np.atleast_1d(np.asarray(frequency_hz, dtype=float))
    if f.ndim != 1 or not np.all(np.isfinite(f)) or np.any(f < 0):
        raise ParameterError("frequency_hz: expected finite frequencies [Hz] >= 0")
    M, D, K = chassis.mass, chassis.damping, chassis.stiffness
    out = np.empty((f.size, len(MOUNT_NAMES), len(chassis.wheels)), dtype=complex)
    for start in range(0, f.size, _CHUNK):
        w = 2.0 * np.pi * f[start : start + _CHUNK]
        jw = 1j * w[:, None, None]
        lhs = K - (w * w)[:, None, None] * M + jw * D
        rhs = chassis.road_stiffness + jw * chassis.road_damping
        out[start : start + _CHUNK] = chassis.mount_map @ np.linalg.solve(lhs, rhs)
    return out


def mount_road_offsets(truck: TruckParams, mount_spacing_m: float) -> np.ndarray:
    """Road position at ``t = 0`` of the point whose road each mount's frame motion is
    read over, per mount [m] (at time ``t`` it is ``v t`` further on).

    With two or more axles every mount reads the frame over the front axle's road
    position (the wheels' own positions are in :func:`mount_spectra`'s phases), which
    starts at the wheelbase: the rearmost axle starts at 0. With one axle each cab-mount
    pair meets the road at its own position, the front pair ``mount_spacing_m`` (the
    cab-mount spacing, :func:`~cabctl.excitation.wheelbase`) ahead of the rear pair, as
    the primary-suspension filter of earlier versions does.
    """
    if len(truck.axles) == 1:
        return np.array([mount_spacing_m, mount_spacing_m, 0.0, 0.0])
    return np.full(len(MOUNT_NAMES), truck.wheelbase)


def mount_spectra(
    truck: TruckParams, params, spectra: np.ndarray, spatial_frequency, speed_m_s: float
) -> np.ndarray:
    """Fourier coefficients of the frame height at the cab mounts for a road passed at speed.

    Each wheel side runs in its road track (left or right) and meets the road ``x`` of its
    axle behind the reference point (the front axle): its input harmonic is
    ``R_k exp(j 2 pi n_k x_axle)``, and the frame height at mount ``i`` is
    ``sum_wheels H_i,wheel(j w_k) R_k,track exp(j 2 pi n_k x_axle)``, ``w_k = 2 pi v n_k``.
    A one-axle truck applies no phase (:func:`mount_road_offsets`).

    Parameters
    ----------
    truck : TruckParams
    params : CabParams or ChassisMatrices
        The cab (or the truck's :func:`chassis_matrices` under it).
    spectra : ndarray, shape (N, 2)
        Fourier coefficients of the left and right road track [m].
    spatial_frequency : ndarray, shape (N,)
        Their spatial frequencies ``n_k`` [cycles/m], >= 0.
    speed_m_s : float
        Vehicle speed [m/s].

    Returns
    -------
    ndarray of complex, shape (N, 4)
        Coefficients of the frame height at each mount, over the reference point's road
        distance [m].
    """
    chassis = params if isinstance(params, ChassisMatrices) else chassis_matrices(truck, params)
    transfer = track_transfer(truck, chassis, spatial_frequency, speed_m_s)
    return np.einsum("kis,ks->ki", transfer, spectra)


def track_transfer(
    truck: TruckParams, chassis: ChassisMatrices, spatial_frequency, speed_m_s: float
) -> np.ndarray:
    """Frame height at each cab mount per harmonic of the left and of the right road track.

    ``G_i,track(n_k) = sum_(wheels in the track) H_i,wheel(j 2 pi v n_k)
    exp(j 2 pi n_k x_wheel)`` (:func:`mount_spectra`; no phase with one axle), from the
    modal form of the state space (:func:`_modal_form`): with the residues
    ``Q_mode,(axle, i, track) = (C V)_i,mode (V^-1 B)_mode,wheel``,
    ``G(n_k) = sum_axle exp(j 2 pi n_k x_axle) sum_mode Q_mode,(axle, i, track) /
    (j w_k - lambda_mode)``: the matrix products in blocks of a few dozen harmonics
    (:data:`_PRODUCT_SIZE`).

    Returns
    -------
    ndarray of complex, shape (N, 4, 2)
        ``G`` [-], mount by mount, left then right track.
    """
    n = np.asarray(spatial_frequency, dtype=float)
    speed = check_number("speed_m_s", speed_m_s, "m/s", positive=True)
    poles, residues, axle_x = _track_residues(chassis)
    n_axles = axle_x.size
    rows = max(1, _PRODUCT_SIZE // residues.size)
    out = np.empty((n.size, len(MOUNT_NAMES) * 2), dtype=complex)
    for start in range(0, n.size, _CHUNK):
        part = slice(start, start + _CHUNK)
        gain = 1.0 / (2j * np.pi * speed * n[part, None] - poles)  # (m, modes)
        m = gain.shape[0]
        per_axle = np.empty((m, residues.shape[1]), dtype=complex)
        for row in range(0, m, rows):
            np.matmul(gain[row : row + rows], residues, out=per_axle[row : row + rows])
        per_axle = per_axle.reshape(m, n_axles, -1)
        if len(truck.axles) > 1:
            per_axle *= np.exp(2j * np.pi * n[part, None] * axle_x[None, :])[:, :, None]
        total = out[part]
        np.copyto(total, per_axle[:, 0])
        for axle in range(1, n_axles):
            total += per_axle[:, axle]
    return out.reshape(n.size, len(MOUNT_NAMES), 2)


def _track_residues(chassis: ChassisMatrices):
    """``(lambda, Q, x_axle)`` of :func:`track_transfer`: the poles, the residues
    ``Q`` of shape ``(modes, axles * 4 * 2)`` (axle, then mount, then track) and the axles'
    positions [m]."""
    left_modes, poles, right_modes = _modal_form(chassis)
    sides = [np.flatnonzero(chassis.wheel_side == side) for side in range(2)]
    per_wheel = np.stack([right_modes[:, wheels] for wheels in sides], axis=-1)  # (modes, axles, 2)
    residues = left_modes.T[:, None, :, None] * per_wheel[:, :, None, :]
    return poles, residues.reshape(poles.size, -1), chassis.wheel_x[sides[0]]


def _modal_form(chassis: ChassisMatrices):
    """``(C V, lambda, V^-1 B)`` of the state space ``x = (q, q' - M^-1 D_r r)``: the
    displacement response ``H(s) = C V diag(1 / (s - lambda)) V^-1 B``, one division per
    mode and harmonic instead of a solve (the chassis's modes are distinct and damped, the
    eigenvector matrix well conditioned: the same to ~1e-13 as :func:`chassis_response`,
    tested)."""
    Minv = np.linalg.inv(chassis.mass)
    E = Minv @ chassis.road_damping
    A = chassis.state_matrix()
    B = np.vstack([E, Minv @ (chassis.road_stiffness - chassis.damping @ E)])
    poles, V = np.linalg.eig(A)
    C = np.hstack([chassis.mount_map, np.zeros_like(chassis.mount_map)])
    return C @ V, poles, np.linalg.solve(V, B)


def chassis_transfer(frequency_hz, chassis_hz: float, chassis_damping: float) -> np.ndarray:
    """Primary-suspension transmissibility ``H(j 2 pi f)`` from road to frame [-].

    ``H(s) = (2 zeta w s + w^2) / (s^2 + 2 zeta w s + w^2)``, ``w = 2 pi chassis_hz``: the
    base-excited single-degree-of-freedom oscillator (frame mass on the axle suspension).

    Parameters
    ----------
    frequency_hz : array_like
        Excitation frequency [Hz].
    chassis_hz : float
        Natural frequency of the frame on the primary suspension [Hz].
    chassis_damping : float
        Damping ratio ``zeta`` [-].

    Returns
    -------
    ndarray of complex, shape of ``frequency_hz``
        ``H`` at each frequency [-].
    """
    f_n = check_number("chassis_hz", chassis_hz, "Hz", positive=True)
    zeta = check_number("chassis_damping", chassis_damping, "-", positive=True)
    w = 2.0 * np.pi * f_n
    omega = 2.0 * np.pi * np.atleast_1d(np.asarray(frequency_hz, dtype=float))
    s = 1j * omega
    h = rational_response([2.0 * zeta * w, w**2], [1.0, 2.0 * zeta * w, w**2], s)
    return h.reshape(np.shape(frequency_hz))


def frame_response(
    height,
    dx_m: float,
    speed_m_s: float,
    chassis_hz: float | None = 1.8,
    chassis_damping: float = 0.25,
) -> tuple[np.ndarray, np.ndarray]:
    """Steady-state frame displacement and velocity for a periodic road driven at speed.

    The profile (period ``N dx``) passed at constant speed is a periodic input; its
    steady-state response through :func:`chassis_transfer` is computed exactly per
    Fourier harmonic, ``Z_k = H(j w_k) R_k`` with ``w_k = 2 pi v k / (N dx)``, and the
    velocity is ``j w_k Z_k``: the filter's state derivative, exact on the grid. With
    ``chassis_hz=None`` the road itself is returned with velocity ``v dh/dx`` (spectral
    gradient). The Nyquist harmonic of an even-length profile is dropped (the generator
    never puts power there).

    Parameters
    ----------
    height : array_like, shape (N,) or (N, m)
        Road height on a uniform grid, one column per track [m].
    dx_m : float
        Grid spacing [m].
    speed_m_s : float
        Vehicle speed [m/s].
    chassis_hz : float or None
        Primary-suspension natural frequency [Hz]; None: no filter.
    chassis_damping : float
        Primary-suspension damping ratio [-].

    Returns
    -------
    displacement, velocity : ndarray, same shape as ``height``
        Frame displacement [m] and velocity [m/s] at the grid points, the vehicle being at
        ``x = 0, dx, ...``.
    """
    h = np.asarray(height, dtype=float)
    dx = check_number("dx_m", dx_m, "m", positive=True)
    speed = check_number("speed_m_s", speed_m_s, "m/s", positive=True)
    n_points = h.shape[0]
    spectrum = np.fft.rfft(h, axis=0)
    freq_hz, transfer = _harmonics(n_points, dx, speed, chassis_hz, chassis_damping)
    shape = (-1,) + (1,) * (h.ndim - 1)
    if chassis_hz is not None:
        spectrum = spectrum * transfer.reshape(shape)
    if n_points % 2 == 0:
        spectrum[-1] = 0.0
    velocity = np.fft.irfft(2j * np.pi * freq_hz.reshape(shape) * spectrum, n=n_points, axis=0)
    return np.fft.irfft(spectrum, n=n_points, axis=0), velocity


@functools.lru_cache(maxsize=8)
def _harmonics(n_points: int, dx: float, speed: float, chassis_hz, chassis_damping):
    """``(frequencies [Hz], chassis transfer or None)`` of :func:`frame_response`'s
    harmonics: the same for every road of one length, spacing and speed, so made once for
    a sweep of roads that differ in their seeds (read-only)."""
    freq_hz = speed * np.arange(n_points // 2 + 1) / (n_points * dx)
    transfer = None
    if chassis_hz is not None:
        transfer = chassis_transfer(freq_hz, chassis_hz, chassis_damping)
        transfer.setflags(write=False)
    freq_hz.setflags(write=False)
    return freq_hz, transfer


def mount_profiles(
    truck: TruckParams, points: tuple, heights: np.ndarray, dx_m: float, speed_m_s: float
) -> tuple[np.ndarray, np.ndarray]:
    """Steady-state frame height and its slope at the cab mounts over a periodic road.

    The road's two tracks ``heights`` (period ``N dx``) are passed at constant speed; the
    frame height at each mount, over the road distance of its reference point
    (:func:`mount_road_offsets`), is the inverse FFT of :func:`mount_spectra` (the Nyquist
    harmonic of an even-length road dropped), its slope the inverse FFT of
    ``j 2 pi n_k Z_k``: the velocity over the speed, exact on the grid.

    Parameters
    ----------
    truck : TruckParams
    points : tuple
        The cab-mount frame points, four ``(x, y)`` in truck coordinates [m]
        (:meth:`~cabctl.cab.truck.TruckParams.mount_points`).
    heights : ndarray, shape (N, 2)
        Left and right road track on a uniform grid [m].
    dx_m : float
        Grid spacing [m].
    speed_m_s : float
        Vehicle speed [m/s].

    Returns
    -------
    height, slope : ndarray, shape (N, 4)
        Frame height [m] and its derivative over the distance [m/m], mount by mount.
    """
    dx = check_number("dx_m", dx_m, "m", positive=True)
    speed = check_number("speed_m_s", speed_m_s, "m/s", positive=True)
    n_points = heights.shape[0]
    spectra = np.fft.rfft(heights, axis=0)
    n = np.arange(spectra.shape[0]) / (n_points * dx)
    z = np.einsum("kis,ks->ki", _grid_transfer(truck, points, speed, n_points, dx), spectra)
    del spectra
    if n_points % 2 == 0:
        z[-1] = 0.0
    height = np.fft.irfft(z, n=n_points, axis=0)
    z *= 2j * np.pi * n[:, None]
    return height, np.fft.irfft(z, n=n_points, axis=0)


#: What the per-speed transfers of :func:`_grid_transfer` may hold together [B]: about
#: 50 speeds of a 1 km road (1.3 MB each), so that runs cycling through a few speeds (a
#: tuning's roads) compute each once.
TRANSFER_CACHE_BYTES = 64 * 2**20


@byte_bounded_cache(TRANSFER_CACHE_BYTES)
def _grid_transfer(
    truck: TruckParams, points: tuple, speed: float, n_points: int, dx: float
) -> np.ndarray:
    """:func:`track_transfer` on the harmonics of an ``n_points`` road of spacing ``dx``;
    cached (read-only), since every road at one speed shares it."""
    n = np.arange(n_points // 2 + 1) / (n_points * dx)
    return track_transfer(truck, chassis_matrices_at(truck, points), n, speed)
