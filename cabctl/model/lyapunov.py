"""Lyapunov functions of the cab: subsystem energies and their derivative along the model,
the paper's Eq. 12-14, and the quadratic Lyapunov design of the linear model.

The three oscillating subsystems of Eq. 10 are lateral-roll ``(y, theta)``,
longitudinal-pitch ``(x, psi)`` and vertical ``(z)`` (:data:`SUBSYSTEMS`).

- ``"energy"`` (default): ``V_s = 1/2 (q_s'^T M_s q_s' + q_s^T K_s q_s)``, the quadratic
  energy of the subsystem's coordinates with the mass and stiffness blocks of the general
  linear model at equilibrium (preload included) -- dimensionally consistent [J], and for the
  unforced linear cab ``dV/dt = -q'^T D q' <= 0``.
- ``"paper"``: Eq. 12, ``V3 = x^2 + V_x^2 + psi^2 + omega_psi^2``, ``V4 = y^2 + V_y^2 +
  theta^2 + omega_theta^2`` (and ``z^2 + V_z^2`` for the vertical subsystem), which adds m^2
  to (m/s)^2 and rad^2.

Both derivatives are taken symbolically along the nonlinear model
(``jacobian(V, x) @ f(x, k_z, frame)``): the paper's Eq. 13/14 are not the time derivatives
of Eq. 12 as printed (:func:`paper_eq14` keeps the printed form to show the difference).

:func:`lyapunov_design` solves ``A^T P + P A = -Q`` for the general linear model at the
softest damping, the design of the Lyapunov bang-bang law.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import casadi as ca
import numpy as np

from cabctl.cab.params import CabParams
from cabctl.core.errors import ParameterError
from cabctl.core.kinematics import point_jacobian, rigid_body_mass_matrix
from cabctl.core.signals import DOF, STATES
from cabctl.core.validation import check_choice
from cabctl.linear.models import general_model, natural_frequencies
from cabctl.model.nonlinear import CabModel

#: The watched subsystems and their coordinates.
SUBSYSTEMS = {
    "lateral_roll": ("y", "theta"),
    "longitudinal_pitch": ("x", "psi"),
    "vertical": ("z",),
}
#: The kinds of Lyapunov function.
LYAPUNOV_FUNCTIONS = ("energy", "paper")


def lyapunov_functions(params: CabParams, kind: str = "energy") -> ca.Function:
    """``V(x) -> (V_lateral_roll, V_longitudinal_pitch, V_vertical)`` as a CasADi function
    ([J] for ``"energy"``, mixed units for ``"paper"``)."""
    kind = check_choice("lyapunov", kind, LYAPUNOV_FUNCTIONS)
    x = ca.SX.sym("x", 12)
    model = general_model(params) if kind == "energy" else None
    values = []
    for dofs in SUBSYSTEMS.values():
        idx = [DOF.index(d) for d in dofs]
        q, v = x[idx], x[[6 + i for i in idx]]
        if kind == "energy":
            M = ca.DM(model.mass[np.ix_(idx, idx)])
            K = ca.DM(model.stiffness[np.ix_(idx, idx)])
            values.append(0.5 * (ca.bilin(M, v, v) + ca.bilin(K, q, q)))
        else:
            values.append(ca.sumsqr(q) + ca.sumsqr(v))
    return ca.Function("lyapunov", [x], [ca.vertcat(*values)], ["x"], ["V"])


def lyapunov_derivative(params: CabParams, kind: str = "energy") -> ca.Function:
    """``(x, k_z, frame) -> (V, dV/dt)`` per subsystem, ``dV/dt`` along the nonlinear model."""
    model = CabModel(params)
    V = lyapunov_functions(params, kind)
    x, k, frame = model.x_sym, model.k_sym, model.frame_sym
    values = V(x)
    rate = ca.jacobian(values, x) @ model.rhs(x, k, frame, ca.DM.zeros(6))
    return ca.Function(
        "lyapunov_rate", [x, k, frame], [values, rate], ["x", "k_z", "frame"], ["V", "dV_dt"]
    )


def paper_eq14(x, params: CabParams) -> float:
    """The paper's Eq. 14 for dV4/dt, as printed (symmetric-layout coefficients)."""
    x = np.asarray(x, float)
    s = {name: x[STATES.index(name)] for name in ("y", "theta", "v_y", "omega_x")}
    y, th, vy, wth = s["y"], s["theta"], s["v_y"], s["omega_x"]
    M, Jx = params.mass, params.inertia_matrix[0, 0]
    z0 = float(-params.positions[:, 2].mean())
    y0 = float(np.abs(params.positions[:, 1]).mean())
    kxy = float(params.bushing_damping.mean())
    cxy = float(params.bushing_stiffness.mean())
    kz = float(params.damping.mean())
    lam = natural_frequencies(params)
    return (
        -4 * kxy * (z0 / Jx * vy * wth + vy**2 / M + z0 / M * vy * wth + z0**2 / Jx * wth**2)
        - 4 * cxy * (vy * th / M + z0 / Jx * y * wth)
        - 4 * kz * y0**2 / Jx * wth**2
        + y * vy
        + th * wth
        - lam["lambda2"] ** 2 * y * vy
        - lam["lambda4"] ** 2 * th * wth
    )


# ------------------------------------------------------------------- quadratic design
@dataclass(frozen=True)
class LyapunovDesign:
    """A quadratic Lyapunov function of the linear cab, ``V = x^T P x``.

    Attributes
    ----------
    A : ndarray, shape (12, 12)
        State matrix of the general linear model at ``k_min`` damping (states ``(q, q')``,
        :data:`cabctl.core.signals.STATES` to first order).
    B : ndarray, shape (12, 4)
        Column ``i``: state derivative per unit axial force [N] on the cab at mount ``i``,
        ``[0; M^-1 J_i^T n]`` (:func:`mount_force_input_matrix`).
    Q : ndarray, shape (12, 12)
        The weight in ``A^T P + P A = -Q`` [J per (state unit)^2]; with the default
        ``x^T Q x`` [J] is twice the energy of the linearised cab.
    P : ndarray, shape (12, 12)
        Its symmetric positive definite solution [J s per (state unit)^2]; ``V = x^T P x``
        [J s], ``dV/dt = -x^T Q x`` at ``k_min``.
    """

    A: np.ndarray
    B: np.ndarray
    Q: np.ndarray
    P: np.ndarray

    def lyapunov(self, x) -> np.ndarray:
        """``V = x^T P x`` [J s] of states ``x``, shape (12,) or (n, 12)."""
        x = np.asarray(x, dtype=float)
        return np.einsum("...i,ij,...j->...", x, self.P, x)


def mount_force_input_matrix(params: CabParams) -> np.ndarray:
    """``B`` (12, 4): state derivative of the linear cab per unit axial force [N] on the
    cab at each mount, ``[0; M^-1 J_i^T n_i]`` (``n_i`` the mount's axis)."""
    Minv = np.linalg.inv(rigid_body_mass_matrix(params.mass, params.inertia_matrix))
    B = np.zeros((12, 4))
    for i, (r, n) in enumerate(zip(params.positions, params.axes, strict=True)):
        B[6:, i] = Minv @ point_jacobian(r).T @ n
    return B


def lyapunov_design(params: CabParams, Q=None) -> LyapunovDesign:
    """``A``, ``B``, ``Q`` and ``P`` of the general linear cab at ``k_min`` damping (cached:
    the arrays are read-only).

    Parameters
    ----------
    params : CabParams
        The cab.
    Q : array_like (12, 12) or None
        Symmetric positive definite weight; None: ``blockdiag(K, M)`` of the linear model
        (stiffness [N/m, N m/rad] and mass [kg, kg m^2]), so that ``x^T Q x = 2 E``.

    Raises
    ------
    ParameterError
        ``Q`` not symmetric positive definite, or ``A`` at ``k_min`` not asymptotically
        stable (e.g. ``k_min = 0``), so that no positive definite ``P`` exists.
    """
    if Q is not None:
        Q = tuple(tuple(float(v) for v in row) for row in np.asarray(Q, dtype=float))
    return _design(params, Q)


@functools.lru_cache(maxsize=16)
def _design(params: CabParams, Q) -> LyapunovDesign:
    model = general_model(params.with_damping(params.damping_min))
    A = model.state_matrix()
    B = mount_force_input_matrix(params)
    if Q is None:
        Q = np.zeros((12, 12))
        Q[:6, :6] = 0.5 * (model.stiffness + model.stiffness.T)
        Q[6:, 6:] = model.mass
    else:
        Q = np.array(Q, dtype=float)
        if Q.shape != (12, 12) or not np.all(np.isfinite(Q)):
            raise ParameterError(f"Q: expected a finite 12x12 matrix, got shape {Q.shape}")
    if not np.allclose(Q, Q.T, rtol=1e-12, atol=1e-12 * np.abs(Q).max()):
        raise ParameterError("Q: must be symmetric")
    if np.linalg.eigvalsh(Q).min() <= 0:
        raise ParameterError("Q: must be positive definite (the default needs K > 0)")
    poles = np.linalg.eigvals(A)
    growth = poles.real.max()
    if growth >= -1e-9 * np.abs(poles).max():  # an undamped pole comes out as ~ +-1e-15
        raise ParameterError(
            f"damping_min = {params.damping_min.tolist()} [N s/m]: the linear cab at k_min "
            f"is not asymptotically stable (largest real part of a pole {growth:.3g} "
            "[1/s]), so A^T P + P A = -Q has no positive definite solution"
        )
    from scipy.linalg import solve_continuous_lyapunov  # scipy.linalg: 0.15 s to import

    P = solve_continuous_lyapunov(A.T, -Q)
    design = LyapunovDesign(A=A, B=B, Q=Q, P=0.5 * (P + P.T))
    for array in (design.A, design.B, design.Q, design.P):
        array.setflags(write=False)
    return design


__all__ = [
    "LYAPUNOV_FUNCTIONS",
    "SUBSYSTEMS",
    "LyapunovDesign",
    "lyapunov_derivative",
    "lyapunov_design",
    "lyapunov_functions",
    "mount_force_input_matrix",
    "paper_eq14",
]
