"""Linear cab models as python-control state-space systems.

Two models share one second-order form

    M q'' + D q' + K q = B_f f + B_g g + B_v g'

with ``q = (x, y, z, theta, psi, phi)`` (:mod:`cabctl.core.kinematics`), generalized forces
``f = (F_x, F_y, F_z [N], M_x, M_y, M_z [N m])`` and the frame (base) motion at the four
mounts, displacement ``g`` [m] and velocity ``g'`` [m/s], three axes per mount.

* **Eq. 10** (:func:`state_space`, :func:`subsystems`): the paper's quasi-linear model with
  the roll-damping typo fixed (``4 k_xy z0^2 + 4 k_z y0^2``, not ``... + 4 k_z z0^2``). The
  paper writes it per unit mass/inertia: its ``H_x(t)`` is ``F_x / M``, its ``M_x(t)`` is
  ``M_x / J_x``. For a layout that is not symmetric each ``4 c g(x0, y0, z0)`` becomes the
  sum over the mounts, which drops exactly the couplings between the four blocks that a
  symmetric layout cancels. Eq. 10 has no gravity and uses the principal moments only.
* **General** (:func:`general_state_space`): the exact small-motion model of any layout,
  assembled from the mount geometry, including the geometric stiffness of the preloaded
  mounts (:func:`geometric_stiffness`). With ``gravity = 0`` and a symmetric layout it
  equals Eq. 10 to round-off.

Each mount element acts along its axis ``n_i`` (vertical unless tilted, :class:`~cabctl.Mount`);
the horizontal bushings act on the X and Y displacement of the attachment point. Eq. 10 is
the paper's model of vertical mounts: it reads each mount's axial stiffness as vertical and
leaves out tilt, anti-roll bars and rods; the general model has them all
(:mod:`cabctl.cab.linkage`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from cabctl.cab.params import CabParams, check_params
from cabctl.core.kinematics import point_jacobian, point_jacobians, rigid_body_mass_matrix
from cabctl.core.signals import AXES, DOF, FORCE_INPUTS, MOUNT_NAMES, RATES, frame_input_names
from cabctl.core.validation import check_choice

__all__ = [
    "BLOCKS",
    "MODELS",
    "SecondOrderModel",
    "check_model",
    "design_matrices",
    "eq10_model",
    "general_matrices",
    "general_model",
    "general_state_space",
    "geometric_stiffness",
    "heave_invariant_frequency",
    "linkage_matrices",
    "natural_frequencies",
    "second_order",
    "state_space",
    "stroke_maps",
    "subsystems",
    "to_state_space",
]

if TYPE_CHECKING:  # python-control loads when a state space is built
    import control

#: The four Eq. 10 blocks: their coordinates and the frame-motion axes that drive them.
BLOCKS = {
    "vertical": (("z",), ("z",)),
    "yaw": (("phi",), ("x", "y")),
    "longitudinal_pitch": (("x", "psi"), ("x", "z")),
    "lateral_roll": (("y", "theta"), ("y", "z")),
}

_VERTICAL = np.array([0.0, 0.0, 1.0])
_HORIZONTAL = np.diag([1.0, 1.0, 0.0])
_EYE3 = np.eye(3)
for _constant in (_VERTICAL, _HORIZONTAL, _EYE3):
    _constant.setflags(write=False)


@dataclass(frozen=True)
class SecondOrderModel:
    """``M q'' + D q' + K q = B_f f + B_g g + B_v g'`` with the output maps of the cab.

    Attributes
    ----------
    mass, damping, stiffness : ndarray, shape (6, 6)
        ``M`` [kg, kg m^2], ``D`` [N s/m ...], ``K`` [N/m ...] in the coordinates ``q``.
    frame_stiffness, frame_damping : ndarray, shape (6, 12)
        ``B_g``, ``B_v``: generalized force per frame displacement / velocity, columns
        ordered mount by mount (:data:`MOUNT_NAMES`), axes x, y, z within a mount.
    seat_map : ndarray, shape (3, 6)
        Small displacement of the driver-seat point per ``q``.
    stroke_map : ndarray, shape (4, 6)
        Axial extension of each mount per ``q`` (cab side).
    stroke_frame_map : ndarray, shape (4, 12)
        Axial extension of each mount per frame displacement ``g`` (``-n_i^T`` on its own
        frame point).
    label : str
        Which model this is: ``"eq10"`` or ``"general"``.
    """

    mass: np.ndarray
    damping: np.ndarray
    stiffness: np.ndarray
    frame_stiffness: np.ndarray
    frame_damping: np.ndarray
    seat_map: np.ndarray
    stroke_map: np.ndarray
    stroke_frame_map: np.ndarray
    label: str

    def state_matrix(self) -> np.ndarray:
        """``A = [[0, I], [-M^-1 K, -M^-1 D]]`` of the states ``(q, q')`` (12x12)."""
        n = self.mass.shape[0]
        Minv = np.linalg.inv(self.mass)
        return np.block(
            [[np.zeros((n, n)), np.eye(n)], [-Minv @ self.stiffness, -Minv @ self.damping]]
        )


# ------------------------------------------------------------------------------- Eq. 11
def natural_frequencies(params: CabParams) -> dict[str, float]:
    """Partial natural frequencies ``lambda1 .. lambda6`` of Eq. 11 [rad/s].

    ``lambda1^2 = lambda2^2 = 4 c_xy / M``, ``lambda3^2 = 4 c_z / M``,
    ``lambda4^2 = (4 c_xy z0^2 + 4 c_z y0^2) / J_x``,
    ``lambda5^2 = (4 c_xy z0^2 + 4 c_z x0^2) / J_y``,
    ``lambda6^2 = 4 c_xy (x0^2 + y0^2) / J_z``, with the sums over the mounts in place of
    ``4 (...)`` for a layout that is not symmetric. ``c_z`` is each mount's tangent
    stiffness at the design pose.
    """
    params = check_params(params)
    K = _eq10_stiffness(params)
    lam = np.sqrt(np.diag(K) / _eq10_mass(params))
    return {f"lambda{i + 1}": float(v) for i, v in enumerate(lam)}


def heave_invariant_frequency(params: CabParams) -> float:
    """The heave invariant frequency ``sqrt(2) lambda3 / (2 pi)`` of the cab [Hz].

    For a base-excited mass on a spring and damper every transmissibility curve, whatever
    the damping, passes through 1 at ``sqrt(2) omega_n``: below it more damping lowers the
    transmissibility, above it less damping does. ``lambda3 = sqrt(sum c_z / M)`` is the
    uncoupled heave frequency of Eq. 11 (:func:`natural_frequencies`).
    """
    return float(np.sqrt(2.0) * natural_frequencies(params)["lambda3"] / (2 * np.pi))


def _eq10_mass(params: CabParams) -> np.ndarray:
    J = params.inertia_matrix
    return np.array([params.mass, params.mass, params.mass, J[0, 0], J[1, 1], J[2, 2]])


def _eq10_coefficients(params: CabParams, axial: np.ndarray, bushing: np.ndarray) -> np.ndarray:
    """The Eq. 10 coefficient matrix for axial (c_z or k_z) and bushing (c_xy or k_xy) values.

    Row ``i`` holds the coefficients of the equation of ``q_i`` times its mass/inertia.
    """
    x, y, h = (
        params.positions[:, 0],
        params.positions[:, 1],
        -params.positions[:, 2],
    )  # h: CG above mount
    X, Y, Z, TH, PS, PH = range(6)
    C = np.zeros((6, 6))
    C[X, X] = bushing.sum()  # lambda1^2 M
    C[X, PS] = -(bushing * h).sum()  # - 4 c_xy z0 psi
    C[Y, Y] = bushing.sum()  # lambda2^2 M
    C[Y, TH] = (bushing * h).sum()  # + 4 c_xy z0 theta
    C[Z, Z] = axial.sum()  # lambda3^2 M
    C[TH, TH] = (bushing * h**2).sum() + (axial * y**2).sum()  # lambda4^2 J_x (typo fixed)
    C[TH, Y] = (bushing * h).sum()  # + 4 c_xy z0 y
    C[PS, PS] = (bushing * h**2).sum() + (axial * x**2).sum()  # lambda5^2 J_y
    C[PS, X] = -(bushing * h).sum()  # - 4 c_xy z0 x
    C[PH, PH] = (bushing * (x**2 + y**2)).sum()  # lambda6^2 J_z
    return C


def _eq10_stiffness(params: CabParams) -> np.ndarray:
    return _eq10_coefficients(params, params.vertical_stiffness, params.bushing_stiffness)


def _frame_inputs(
    params: CabParams, with_preload: bool, axes=None
) -> tuple[np.ndarray, np.ndarray]:
    """``B_g``, ``B_v``: mount point stiffness/damping mapped to generalized forces."""
    Kp, Dp = (m[0] for m in _mount_point_matrices((params,), with_preload, axes))
    Jt = _mount_jacobians((params,))[0].transpose(0, 2, 1)
    # mount i's columns 3 i .. 3 i + 2: (6, 4, 3) laid out as (6, 12)
    Bg = (Jt @ Kp).transpose(1, 0, 2).reshape(6, 12)
    Bv = (Jt @ Dp).transpose(1, 0, 2).reshape(6, 12)
    return Bg, Bv


def _per_cab(cabs, name: str) -> np.ndarray:
    """The attribute ``name`` of each of ``cabs``, stacked: shape ``(n, *its shape)``."""
    return np.array([getattr(cab, name) for cab in cabs], dtype=float)


def _mount_jacobians(cabs) -> np.ndarray:
    """:func:`~cabctl.core.kinematics.point_jacobian` of each mount's cab point of each of
    ``cabs``, (n, 4, 3, 6)."""
    return point_jacobians(_per_cab(cabs, "positions"))


def _mount_point_matrices(cabs, with_preload: bool, axes=None):
    """``(K_p, D_p)``, each (n, 4, 3, 3): per cab of ``cabs`` and mount, the stiffness and
    damping of the cab point relative to the frame.

    ``K_p = c n n^T + c_xy P_h - (F0 / L) (I - n n^T)``, ``D_p = k n n^T + k_xy P_h``: axial
    element along its axis ``n`` (``axes`` (4, 3), default the mounts'), bushings in X and
    Y, and the pendulum stiffness of the preloaded element (negative: a strut under
    compression below the cab tips over). All mounts at once, each element as one mount's
    own products.
    """
    axes = _per_cab(cabs, "axes") if axes is None else np.asarray(axes, dtype=float)
    loads = _per_cab(cabs, "static_loads") if with_preload else np.zeros((len(cabs), 4))
    names = ("vertical_stiffness", "damping", "bushing_stiffness", "bushing_damping")
    c, k, cxy, kxy, f0, length = (
        v[..., None, None]
        for v in (*(_per_cab(cabs, name) for name in names), loads, _per_cab(cabs, "lengths"))
    )
    nn = axes[..., :, None] * axes[..., None, :]
    Kp = c * nn + cxy * _HORIZONTAL - (f0 / length) * (_EYE3 - nn)
    Dp = k * nn + kxy * _HORIZONTAL
    return Kp, Dp


def stroke_maps(params: CabParams, axes=None) -> tuple[np.ndarray, np.ndarray]:
    """Each mount's small axial extension ``u = S q + S_g g`` [m]: ``S`` (4, 6) per
    coordinate, ``n_i^T J_i``; ``S_g`` (4, 12) per frame displacement, ``-n_i^T`` on the
    mount's own frame point (``axes`` default the mounts')."""
    axes = params.axes if axes is None else axes
    return _axial_maps((params,), axes)[0], _frame_stroke_map(axes)


def _frame_stroke_map(axes) -> np.ndarray:
    """``S_g`` of :func:`stroke_maps` for the mount axes ``axes`` (4, 3), (4, 12)."""
    S_g = np.zeros((4, 12))
    for i, n in enumerate(axes):
        S_g[i, 3 * i : 3 * i + 3] = -n
    return S_g


def _axial_maps(cabs, axes=None) -> np.ndarray:
    """``S`` of :func:`stroke_maps` of each of ``cabs``, (n, 4, 6): ``n_i^T J_i``, each
    mount's row-vector product (``axes`` (4, 3), default each cab's mounts')."""
    axes = _per_cab(cabs, "axes") if axes is None else np.asarray(axes, dtype=float)
    J = _mount_jacobians(cabs)
    return (np.broadcast_to(axes, (*J.shape[:-2], 3))[..., None, :] @ J)[..., 0, :]


def _output_maps(params: CabParams, axes=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    seat = point_jacobian(params.seat)
    return (seat, *stroke_maps(params, axes))


def linkage_matrices(params: CabParams) -> dict[str, np.ndarray]:
    """Stiffness ``K``, damping ``D`` (6, 6) and frame inputs ``B_g``, ``B_v`` (6, 12) of
    the anti-roll bars and rods (:mod:`cabctl.cab.linkage`), for the general model.

    A bar is a rate ``k_t / a^2`` on the stroke difference ``u_L - u_R``; a rod an axial
    spring-damper on its elongation ``d^T (J_c q - W g)``, ``d`` its direction, ``J_c``
    its cab point's Jacobian and ``W`` the bilinear weights of its frame bracket. An
    element of rate ``k`` on ``e = s q + s_g g`` adds ``k s^T s`` to ``K`` and
    ``-k s^T s_g`` to ``B_g`` (and likewise its damping to ``D``, ``B_v``).
    """
    return _linkage(params, frame=True)


def _linkage(params: CabParams, frame: bool) -> dict[str, np.ndarray]:
    """:func:`linkage_matrices`; without ``frame``, ``K`` and ``D`` only (the same numbers)."""
    return {name: m[0] for name, m in _linkages((params,), frame).items()}


def _linkages(cabs, frame: bool) -> dict[str, np.ndarray]:
    """:func:`_linkage` of each of ``cabs``, stacked ((n, 6, 6), (n, 6, 12)); the cabs
    share their linkage's layout (:func:`_linkage_layout`)."""
    n = len(cabs)
    out = {"K": np.zeros((n, 6, 6)), "D": np.zeros((n, 6, 6))}
    if frame:
        out["Bg"], out["Bv"] = np.zeros((n, 6, 12)), np.zeros((n, 6, 12))

    def add(stiffness, damping, s, s_g):
        ss = s[:, :, None] * s[:, None, :]
        stiffness, damping = (
            np.asarray(v, dtype=float)[:, None, None] for v in (stiffness, damping)
        )
        out["K"] += stiffness * ss
        out["D"] += damping * ss
        if frame:
            out["Bg"] -= stiffness * (s[:, :, None] * s_g[:, None, :])
            out["Bv"] -= damping * (s[:, :, None] * s_g[:, None, :])

    first = cabs[0]
    if not (first.anti_roll_bars or first.rods):
        return out
    S = _axial_maps(cabs)
    S_g = np.array([_frame_stroke_map(cab.axes) for cab in cabs]) if frame else None
    for j, bar in enumerate(first.anti_roll_bars):
        left, right = bar.mounts
        s_g = S_g[:, left] - S_g[:, right] if frame else None
        add(
            [cab.anti_roll_bars[j].rate for cab in cabs], np.zeros(n), S[:, left] - S[:, right], s_g
        )
    for j in range(len(first.rods)):
        rods = [cab.rods[j] for cab in cabs]
        d = np.array([rod.direction for rod in rods])
        J = point_jacobians([rod.cab_point for rod in rods])
        s_g = None
        if frame:
            weights = np.array([cab.rod_frame_weights[j] for cab in cabs])
            s_g = -(weights[:, :, None] * d[:, None, :]).reshape(n, 12)  # np.kron of each
        add([r.stiffness for r in rods], [r.damping for r in rods], (d[:, None, :] @ J)[:, 0], s_g)
    return out


def _linkage_layout(params: CabParams) -> tuple:
    """What the stacked linkage terms (:func:`_linkages`) need the same in their cabs: the
    mounts each anti-roll bar joins, and the number of rods."""
    return tuple(bar.mounts for bar in params.anti_roll_bars), len(params.rods)


def eq10_model(params: CabParams) -> SecondOrderModel:
    """The paper's Eq. 10 (typo fixed) in second-order form (vertical mounts: the axes,
    anti-roll bars and rods of ``p`` are left out)."""
    params = check_params(params)
    vertical = np.tile(_VERTICAL, (4, 1))
    Bg, Bv = _frame_inputs(params, with_preload=False, axes=vertical)
    seat, strokes, stroke_frame = _output_maps(params, vertical)
    return SecondOrderModel(
        mass=np.diag(_eq10_mass(params)),
        damping=_eq10_coefficients(params, params.damping, params.bushing_damping),
        stiffness=_eq10_stiffness(params),
        frame_stiffness=Bg,
        frame_damping=Bv,
        seat_map=seat,
        stroke_map=strokes,
        stroke_frame_map=stroke_frame,
        label="eq10",
    )


# ------------------------------------------------------------------------ general model
def geometric_stiffness(params: CabParams) -> np.ndarray:
    """Stiffness of the static loads acting on the moving cab [N/m, N, N m/rad] (6x6).

    ``K_geo = -sum_i [F0_i J_i^T (I - n_i n_i^T) J_i / L_i + blockdiag(0, S(f_i, r_i))]``
    with ``J_i = [I, -[r_i]x]`` and ``S(f, r) = (f r^T + r f^T) / 2 - (f . r) I``: the
    pendulum stiffness of each preloaded element (its load ``f_i = F0_i n_i`` turns as the
    element tilts) plus every static force turning with its lever arm ``r_i`` -- the axial
    loads and the bushings' static shears ``(B0_i, 0)``, which keep their direction. For
    the symmetric cab this is ``-M g (z0 + z0^2 / L)`` in roll and pitch, ``-M g / L``
    sideways (see ``tests/test_linear.py``). Zero when gravity is zero.
    """
    return _geometric_stiffness((params,))[0]


def _geometric_stiffness(cabs) -> np.ndarray:
    """:func:`geometric_stiffness` of each of ``cabs``, (n, 6, 6)."""
    r, n = _per_cab(cabs, "positions"), _per_cab(cabs, "axes")
    f0 = _per_cab(cabs, "static_loads")
    J = _mount_jacobians(cabs)
    tilt = _EYE3 - n[..., :, None] * n[..., None, :]
    pendulum = f0[..., None, None] * (
        J.swapaxes(-1, -2) @ tilt @ J / _per_cab(cabs, "lengths")[..., None, None]
    )
    shear = np.zeros((*r.shape[:-1], 3))
    shear[..., :2] = _per_cab(cabs, "static_bushing_loads")
    levers = _levers(f0[..., None] * n, r) + _levers(shear, r)
    K = np.zeros((len(cabs), 6, 6))
    for i in range(r.shape[1]):  # mount by mount, in order
        K -= pendulum[:, i]
        K[:, 3:, 3:] -= levers[:, i]
    return K


def _levers(f: np.ndarray, r: np.ndarray) -> np.ndarray:
    """``S(f_i, r_i) = (f_i r_i^T + r_i f_i^T) / 2 - (f_i . r_i) I`` of each row pair of
    ``f`` and ``r`` (..., 3): the stiffness of a force ``f_i`` turning with its lever arm
    ``r_i`` (:func:`geometric_stiffness`), (..., 3, 3)."""
    dots = (f[..., None, :] @ r[..., :, None])[..., 0, 0]
    fr = f[..., :, None] * r[..., None, :]
    rf = r[..., :, None] * f[..., None, :]
    return 0.5 * (fr + rf) - dots[..., None, None] * _EYE3


def general_matrices(params: CabParams) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(M, K, D)`` of :func:`general_model`, the same numbers, without its frame inputs
    and output maps: mass [kg, kg m^2], stiffness [N/m ...] and damping [N s/m ...] in
    the coordinates ``q`` (6, 6)."""
    M, K, D, _ = _general((params,), frame=False)
    return M[0], K[0], D[0]


def design_matrices(designs) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`general_matrices` and the stroke map ``S`` (:func:`stroke_maps`) of many cabs
    at once (a design sweep's, what its RK4 step check reads), the same numbers as one cab
    at a time: ``(M, K, D)`` (n, 6, 6) [kg, kg m^2; N/m ...; N s/m ...] and ``S`` (n, 4, 6)
    [m per unit of ``q``], stacked in the order of ``designs``. Cabs whose anti-roll bars
    and rods are laid out alike are assembled together, array by array."""
    designs = list(designs)
    groups: dict = {}
    for i, params in enumerate(designs):
        groups.setdefault(_linkage_layout(params), []).append(i)
    out = tuple(np.empty((len(designs), *shape)) for shape in ((6, 6), (6, 6), (6, 6), (4, 6)))
    for rows in groups.values():
        cabs = [designs[i] for i in rows]
        M, K, D, _ = _general(cabs, frame=False)
        for array, part in zip(out, (M, K, D, _axial_maps(cabs)), strict=True):
            array[rows] = part
    return out


def _general(cabs, frame: bool):
    """``(M, K, D, links)`` of the general model of each of ``cabs`` (stacked, (n, 6, 6)),
    ``links`` the :func:`_linkages` terms (with their frame inputs if ``frame``); the cabs
    share their linkage's layout."""
    Kp, Dp = _mount_point_matrices(cabs, with_preload=False)
    J = _mount_jacobians(cabs)
    Jt = J.swapaxes(-1, -2)
    mounts_K, mounts_D = Jt @ Kp @ J, Jt @ Dp @ J
    K = np.zeros((len(cabs), 6, 6))
    D = np.zeros((len(cabs), 6, 6))
    for i in range(J.shape[1]):  # mount by mount, in order
        K += mounts_K[:, i]
        D += mounts_D[:, i]
    K += _geometric_stiffness(cabs)  # the pendulum part of K_p with preload, plus the lever arms
    links = _linkages(cabs, frame)
    M = np.array([rigid_body_mass_matrix(cab.mass, cab.inertia_matrix) for cab in cabs])
    return M, K + links["K"], D + links["D"], links


def general_model(params: CabParams) -> SecondOrderModel:
    """The exact small-motion model of the layout, with preload, in second-order form."""
    params = check_params(params)
    M, K, D, links = _general((params,), frame=True)
    M, K, D, links = M[0], K[0], D[0], {name: m[0] for name, m in links.items()}
    Bg, Bv = _frame_inputs(params, with_preload=True)
    seat, strokes, stroke_frame = _output_maps(params)
    return SecondOrderModel(
        mass=M,
        damping=D,
        stiffness=K,
        frame_stiffness=Bg + links["Bg"],
        frame_damping=Bv + links["Bv"],
        seat_map=seat,
        stroke_map=strokes,
        stroke_frame_map=stroke_frame,
        label="general",
    )


# ------------------------------------------------------------------------- state space
def to_state_space(
    model: SecondOrderModel,
    dofs=DOF,
    frame_axes=AXES,
    name: str | None = None,
) -> control.StateSpace:
    """State-space system of ``model`` restricted to the coordinates ``dofs``.

    States: the coordinates, then their rates. Inputs: the generalized forces of
    ``dofs``, then frame displacement ``frame_<axis>_<mount>`` [m] and velocity
    ``frame_v<axis>_<mount>`` [m/s] for ``frame_axes``. Outputs: the coordinates [m, rad];
    ``cg_acceleration_<x|y|z>`` [m/s^2] and ``angular_acceleration_<x|y|z>`` [rad/s^2] of
    the coordinates kept; ``seat_acceleration_<x|y|z>`` [m/s^2] at the driver seat; and
    ``stroke_<mount>`` [m], each mount's axial extension relative to the frame (positive:
    rebound).

    Restricted to a block, the seat accelerations are that block's contribution (the
    blocks superpose exactly); the strokes include the block's own frame inputs, exact for
    a frame motion that excites that block alone.
    """
    idx = [DOF.index(d) for d in dofs]
    cols = [3 * m + AXES.index(a) for m in range(4) for a in AXES if a in frame_axes]
    n = len(idx)
    M = model.mass[np.ix_(idx, idx)]
    Minv = np.linalg.inv(M)
    K = model.stiffness[np.ix_(idx, idx)]
    D = model.damping[np.ix_(idx, idx)]
    B_force = np.eye(6)[np.ix_(idx, idx)]
    B_in = np.hstack(
        [B_force, model.frame_stiffness[np.ix_(idx, cols)], model.frame_damping[np.ix_(idx, cols)]]
    )
    n_in = B_in.shape[1]

    A = np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ K, -Minv @ D]])
    B = np.vstack([np.zeros((n, n_in)), Minv @ B_in])
    # accelerations q'' = C_acc x + D_acc u
    C_acc, D_acc = A[n:], B[n:]

    seat = model.seat_map[:, idx]
    strokes = model.stroke_map[:, idx]
    frame_sel = np.zeros((4, n_in))  # minus the frame's displacement along the mount axis
    frame_sel[:, n : n + len(cols)] = model.stroke_frame_map[:, cols]

    C = np.vstack(
        [
            np.hstack([np.eye(n), np.zeros((n, n))]),
            C_acc,
            seat @ C_acc,
            np.hstack([strokes, np.zeros((4, n))]),
        ]
    )
    Dm = np.vstack([np.zeros((n, n_in)), D_acc, seat @ D_acc, frame_sel])

    acc_names = [
        f"cg_acceleration_{d}" if d in ("x", "y", "z") else f"angular_acceleration_{AXES[i - 3]}"
        for d, i in zip(dofs, idx, strict=True)
    ]
    disp_in, vel_in = frame_input_names(frame_axes)
    import control

    return control.ss(
        A,
        B,
        C,
        Dm,
        states=[*dofs, *(RATES[i] for i in idx)],
        inputs=[*(FORCE_INPUTS[i] for i in idx), *disp_in, *vel_in],
        outputs=[
            *dofs,
            *acc_names,
            *(f"seat_acceleration_{a}" for a in AXES),
            *(f"stroke_{m}" for m in MOUNT_NAMES),
        ],
        name=name or model.label,
    )


def state_space(params: CabParams) -> control.StateSpace:
    """The full 12-state Eq. 10 model (typo fixed) as a named ``control.StateSpace``."""
    return to_state_space(eq10_model(params), name="eq10")


def subsystems(params: CabParams) -> dict[str, control.StateSpace]:
    """The four decoupled Eq. 10 blocks: ``vertical``, ``yaw``, ``longitudinal_pitch``,
    ``lateral_roll``, each a named ``control.StateSpace`` (see :func:`to_state_space`)."""
    model = eq10_model(params)
    return {
        name: to_state_space(model, dofs, axes, name=name) for name, (dofs, axes) in BLOCKS.items()
    }


def general_state_space(params: CabParams) -> control.StateSpace:
    """Exact small-motion model of a general layout, with the preload's geometric
    stiffness, as a named ``control.StateSpace`` with the signals of :func:`state_space`."""
    return to_state_space(general_model(params), name="general")


MODELS = {"general": general_model, "eq10": eq10_model}


def second_order(params: CabParams, model: str = "general") -> SecondOrderModel:
    """The second-order form of ``model`` (``"general"`` or ``"eq10"``) for ``p``.

    Raises
    ------
    ParameterError
        ``model`` is not one of :data:`MODELS`.
    TypeError
        ``params`` is not a :class:`~cabctl.cab.params.CabParams`.
    """
    return MODELS[check_model(model)](params)


def check_model(model) -> str:
    """``model`` checked to be one of :data:`MODELS` (case-insensitive), else
    :class:`~cabctl.core.errors.ParameterError` listing them."""
    return check_choice("model", model, MODELS)
