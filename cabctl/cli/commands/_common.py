"""What the commands share: the cab of ``--params``, refused if it cannot stand."""

from __future__ import annotations

import numpy as np

from cabctl.cab.params import CabParams
from cabctl.core.errors import ParameterError
from cabctl.core.signals import DOF, MOTION
from cabctl.linear.models import general_model

__all__ = ["check_standing", "load_params"]


def load_params(args) -> CabParams:
    """The cab of ``--params`` (or the default); one that cannot stand is refused
    (``cabctl params``, which only shows it, reads it without this check)."""
    params = CabParams.from_toml(args.params) if args.params else CabParams.default()
    check_standing(params)
    return params


def check_standing(params) -> None:
    """Refuse a cab that tips over at its design pose: the preload's negative (pendulum)
    stiffness beats the springs and bushings, so the general model's static stiffness
    ``M^-1 K`` has a negative eigenvalue and every analysis would show a runaway mode."""
    model = general_model(params)
    values, vectors = np.linalg.eig(np.linalg.solve(model.mass, model.stiffness))
    i = int(np.argmin(values.real))
    if values.real[i] < 0:
        dof = DOF[int(np.argmax(np.abs(vectors[:, i])))]
        raise ParameterError(
            f"the cab cannot stand at its design pose: its static stiffness is negative in "
            f"{MOTION[dof]} ({dof}; eigenvalue {values.real[i]:.4g} 1/s^2 of M^-1 K, "
            "general model): the preload's pendulum stiffness (static load / length) "
            "exceeds what the bushings and springs hold; use stiffer bushings, longer "
            "elements or a lighter cab"
        )
