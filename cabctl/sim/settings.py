"""How a run is integrated: the RK4 step, the control period, the end stops, compiled or not.

One frozen :class:`RunSettings` carries these through the engine, :func:`cabctl.simulate`,
:func:`cabctl.sweep` and everything built on them, checked once where it is made.
``simulate`` and ``sweep`` also take each field as a keyword of their own
(``simulate(params, exc, dt=2e-3)``), resolved here by :meth:`RunSettings.resolve`.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from cabctl.core.errors import ParameterError
from cabctl.core.validation import check_flag, check_number

__all__ = ["DEFAULT_CONTROL_PERIOD", "DEFAULT_DT", "RunSettings"]

#: Default integration step [s].
DEFAULT_DT = 1e-3
#: Default control period [s].
DEFAULT_CONTROL_PERIOD = 5e-3


@dataclass(frozen=True)
class RunSettings:
    """How a run is integrated.

    Parameters
    ----------
    dt : float
        RK4 step [s], > 0. It must also lie within RK4's stability limit for the cab
        (:func:`cabctl.sim.step_limit.check_step`, checked where the cab is known).
    control_period : float
        Controller period [s], a whole multiple of ``dt``.
    bump_stops : bool
        Model the end stops.
    compiled : bool
        Compile the step to C (default); False evaluates it in CasADi's virtual machine
        (slower, the same numbers to round-off).

    Raises
    ------
    ParameterError
        ``dt`` or ``control_period`` not positive and finite, or the period not a whole
        multiple of the step.
    TypeError
        A flag that is not True or False.
    """

    dt: float = DEFAULT_DT
    control_period: float = DEFAULT_CONTROL_PERIOD
    bump_stops: bool = True
    compiled: bool = True

    def __post_init__(self) -> None:
        # a step below a microsecond resolves nothing a cab does; a control period beyond a
        # second controls nothing: both bound the step counts made from them
        dt = check_number("dt", self.dt, "s", positive=True, minimum=1e-6)
        period = check_number(
            "control_period", self.control_period, "s", positive=True, maximum=1.0
        )
        ratio = period / dt
        if abs(ratio - round(ratio)) > 1e-9 * ratio or round(ratio) < 1:
            raise ParameterError(
                f"control_period = {period:g} [s]: must be a whole multiple of dt = {dt:g} [s]"
            )
        object.__setattr__(self, "dt", dt)
        object.__setattr__(self, "control_period", period)
        object.__setattr__(self, "bump_stops", check_flag("bump_stops", self.bump_stops))
        object.__setattr__(self, "compiled", check_flag("compiled", self.compiled))

    @property
    def substeps(self) -> int:
        """RK4 steps per control step [-]."""
        return round(self.control_period / self.dt)

    @property
    def period(self) -> float:
        """The control period on the step's grid, ``substeps * dt`` [s]."""
        return self.substeps * self.dt

    @classmethod
    def resolve(cls, settings: RunSettings | None = None, **fields) -> RunSettings:
        """``settings`` (default :class:`RunSettings()`) with the fields given as keywords
        that are not None, checked.

        Raises
        ------
        TypeError
            ``settings`` is not a RunSettings, or a keyword is not one of its fields.
        """
        if settings is None:
            settings = cls()
        elif not isinstance(settings, RunSettings):
            raise TypeError(
                f"settings = {settings!r}: expected a RunSettings "
                "(cabctl.sim.settings.RunSettings(dt=..., control_period=...))"
            )
        given = {name: value for name, value in fields.items() if value is not None}
        return replace(settings, **given) if given else settings
