"""What the commands share: the cab of ``--params``, refused if it cannot stand."""

from __future__ import annotations

import functools
import re

import numpy as np

from cabctl.cab.params import CabParams
from cabctl.cli.errors import UsageError
from cabctl.core.errors import ParameterError
from cabctl.core.progress import notice
from cabctl.core.signals import DOF, MOTION
from cabctl.core.work import WorkPlan
from cabctl.linear.models import general_model

__all__ = [
    "DryRun",
    "check_standing",
    "load_params",
    "named_specs",
    "sized",
    "slug",
    "start_work",
    "work_hook",
]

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


class DryRun(Exception):  # noqa: N818 - not an error: the end of a --dry-run
    """The work's plan, raised instead of doing it (``--dry-run``); :func:`sized` makes it
    the command's result."""

    def __init__(self, plan: WorkPlan):
        super().__init__(plan.describe())
        self.plan = plan


def start_work(plan: WorkPlan, args) -> None:
    """Refuse ``plan`` beyond ``--max-hours`` (exit 2, the plan in the message), else say
    it on stderr (a notice: on a terminal, unless ``--quiet`` or ``--json``)."""
    plan.check(max_hours=args.max_hours, hours_option="--max-hours")
    notice(plan.describe())


def work_hook(args):
    """The ``on_plan`` of a library call: :func:`start_work`, then, with ``--dry-run``,
    :class:`DryRun` instead of the work."""

    def on_plan(plan: WorkPlan) -> None:
        start_work(plan, args)
        if args.dry_run:
            raise DryRun(plan)

    return on_plan


def sized(command):
    """A command whose work is sized before it starts: with ``--dry-run`` its result (the
    JSON document and the text) is the plan, and it writes no file."""

    @functools.wraps(command)
    def run(args, out):
        try:
            return command(args, out)
        except DryRun as stop:
            return {"plan": stop.plan.to_dict()}, stop.plan.describe()

    return run


def sensors_of(args):
    """``(sensors, estimator)`` of ``--sensors`` and ``--estimator`` (None, None without)."""
    # lazily: the laws' package loads CasADi, which the commands without laws never need
    from controllers.estimators import ESTIMATORS
    from controllers.sensing import parse_sensors  # lazily, as above

    sensors = None if args.sensors is None else parse_sensors(args.sensors)
    if args.estimator is not None and (sensors is None or sensors.is_ideal):
        raise UsageError(
            "--estimator: give --sensors with it (real sensors; the ideal set, the exact state, "
            "needs no estimator)"
        )
    return sensors, None if args.estimator is None else ESTIMATORS[args.estimator]()
