"""What the commands share: the cab of ``--params``, refused if it cannot stand."""

from __future__ import annotations

import re

import numpy as np

from cabctl.cab.params import CabParams
from cabctl.core.errors import ParameterError
from cabctl.core.signals import DOF, MOTION
from cabctl.linear.models import general_model

__all__ = ["check_standing", "load_params", "named_specs", "slug"]

_NAMED = re.compile(r"([A-Za-z_][\w-]*)=(.+)\Z", re.S)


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


def named_specs(items, option: str) -> dict[str, str]:
    """``[NAME=]SPEC`` items of a repeatable option as ``{name: spec}``; an item without a
    name is named by its spec. ``NAME`` is a plain word: ``skyhook_on_off:k_sky=4000``
    has none (its ``=`` follows a ``:``), ``sky=skyhook_on_off:k_sky=4000`` is named."""
    named: dict[str, str] = {}
    for item in items or []:
        match = _NAMED.match(item.strip())
        name, spec = (match.group(1), match.group(2)) if match else (item.strip(), item.strip())
        if not spec:
            raise ParameterError(f"{option} {item!r}: empty")
        if name in named:
            raise ParameterError(f"{option} {item!r}: the name {name!r} is given twice")
        named[name] = spec
    return named


def slug(name: str) -> str:
    """``name`` as a file-name part: letters, digits, ``_`` and ``-``."""
    return re.sub(r"[^A-Za-z0-9_-]+", "_", name).strip("_") or "case"
