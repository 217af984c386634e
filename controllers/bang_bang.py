"""The Lyapunov bang-bang law: switch each damper to make ``dV/dt`` most negative."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import casadi as ca
import numpy as np

from cabctl.cab.params import CabParams
from cabctl.core.errors import ParameterError
from cabctl.core.validation import short_repr
from cabctl.model.lyapunov import LyapunovDesign, lyapunov_design, mount_force_input_matrix
from controllers.common import (
    bounds,
    damping_range,
    mount_signal_names,
    mount_signals,
    on_off,
    per_mount,
)
from controllers.protocol import ControlLaw, Step


@dataclass(frozen=True)
class LyapunovBangBang(ControlLaw):
    """Bang-bang law that makes ``dV/dt`` of a quadratic Lyapunov function most negative.

    Design (:func:`cabctl.model.lyapunov.lyapunov_design`, from the cab): the general linear model
    (preload included) with every damper at ``k_min``, ``x' = A x + sum_i B_i f_i``, where
    ``f_i`` is the *extra* axial force of damper ``i`` on the cab beyond the ``k_min`` already
    in ``A`` and ``B_i = [0; M^-1 J_i^T n]`` (``J_i`` =
    :func:`cabctl.core.kinematics.point_jacobian` of the mount position, ``n`` vertical).
    ``P`` solves ``A^T P + P A = -Q`` (``A`` is Hurwitz at ``k_min > 0``). Along the model,

        dV/dt = d(x^T P x)/dt = -x^T Q x + 2 sum_i (x^T P B_i) f_i,

    and the extra force is ``f_i = -(k_i - k_min,i) v_rel,i`` with ``k_i - k_min,i >= 0``
    (sign convention of :mod:`controllers.hooks`), so the damper term is
    ``-2 sum_i (k_i - k_min,i) s_i v_rel,i`` with the switching function ``s_i = x^T P B_i``.
    It is most negative with ``k_i = k_on`` where ``s_i v_rel,i > 0`` and ``k_min`` elsewhere.

    ``x`` is ``sensors.x``: the design pose is the static equilibrium (levelling rule of
    :mod:`cabctl.cab.params`), so the state is already relative to it.

    Parameters
    ----------
    Q : array_like (12, 12) or None
        Symmetric positive definite weight; None (default): ``blockdiag(K, M)`` of the
        linear model (stiffness [N/m, N m/rad] and mass [kg, kg m^2]), so that
        ``x^T Q x = 2 E``, twice the energy of the linearised cab: ``V`` decays at the rate
        of the energy, not of arbitrary state units.
    k_on : float or tuple of 4 float or None
        Damping where ``s_i v_rel,i > 0`` [N s/m]; None (default): each mount's ``k_max``.

    Signals
    -------
    ``lyapunov_on_<mount>``, ``lyapunov_on_fraction`` and ``lyapunov_V`` (``x^T P x``
    [J s]).
    """

    Q: Any = None
    k_on: float | tuple[float, ...] | None = None

    numeric_fields: ClassVar[tuple[str, ...]] = ("Q", "k_on")
    switching: ClassVar[bool] = True
    signal_names: ClassVar[tuple[str, ...]] = (*mount_signal_names("lyapunov_on"), "lyapunov_V")
    needs: ClassVar[tuple[str, ...]] = ("x", "stroke_rate")
    label = "Lyapunov bang-bang"

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.Q is not None:
            try:
                Q = np.asarray(self.Q, dtype=float)
            except (TypeError, ValueError):
                raise ParameterError(
                    f"Q = {short_repr(self.Q)}: expected a finite 12x12 matrix of numbers"
                ) from None
            if Q.shape != (12, 12) or not np.all(np.isfinite(Q)):
                raise ParameterError(f"Q: expected a finite 12x12 matrix, got shape {Q.shape}")

    def design(self, params: CabParams) -> LyapunovDesign:
        """``A``, ``B``, ``Q`` and ``P`` for the cab
        (:func:`cabctl.model.lyapunov.lyapunov_design`)."""
        return lyapunov_design(params, self.Q)

    def parameters(self, params: CabParams) -> dict:
        """``{"P": (12, 12) [J s per (state unit)^2], "k_on": per mount [N s/m]}``."""
        return {
            "P": self.design(params).P,
            "k_on": per_mount("k_on", self.k_on, "N s/m", default=bounds(params)[1]),
        }

    def symbolic_step(self, state, sensors, parameters, params, period) -> Step:
        B = ca.DM(mount_force_input_matrix(params))
        x = sensors.x
        Px = parameters["P"] @ x
        switching = B.T @ Px  # s_i = x^T P B_i (P symmetric)
        condition = switching * sensors.stroke_rate > 0
        signals = mount_signals("lyapunov_on", condition)
        signals["lyapunov_V"] = ca.dot(x, Px)
        k = on_off(condition, damping_range(params)[0], parameters["k_on"])
        return Step(k_command=k, signals=signals)


__all__ = ["LyapunovBangBang"]
