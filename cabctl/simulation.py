"""Closed-loop simulation of the nonlinear cab: :func:`simulate`.

The work is done by the compiled engine (:mod:`cabctl.engine`); the result is a
:class:`cabctl.result.SimulationResult`.
"""

from __future__ import annotations

import math

import numpy as np

from cabctl.engine import (
    DEFAULT_CONTROL_PERIOD,
    DEFAULT_DT,
    as_excitation,
    as_law,
    check_flag,
    check_params,
    get_engine,
    initial_state,
)
from cabctl.errors import check_number
from cabctl.limits import check_step
from cabctl.params import CabParams
from cabctl.result import SimulationResult
from cabctl.signals import STATES


def simulate(
    params: CabParams,
    excitation=None,
    controller=None,
    t_end: float = 10.0,
    dt: float = DEFAULT_DT,
    control_period: float = DEFAULT_CONTROL_PERIOD,
    x0=None,
    bump_stops: bool = True,
    compile: bool = True,
) -> SimulationResult:
    """Simulate the nonlinear cab in closed loop.

    Parameters
    ----------
    params : CabParams
        The cab.
    excitation : object or str, optional
        Frame motion with ``sample(t, params)`` (:mod:`cabctl.excitation`), or a spec string
        parsed as on the command line (``"sine:amplitude=0.005,frequency=0.45"``,
        :func:`cabctl.excitation.parse_excitation`); default none.
    controller : ControlLaw, optional
        Damper control law (:mod:`controllers`); default passive ``k_z`` from ``params``.
    t_end : float
        Simulated time [s], rounded up to whole control periods.
    dt : float
        RK4 step [s], within RK4's stability limit on this cab
        (:func:`cabctl.limits.check_step`).
    control_period : float
        Controller period [s], a whole multiple of ``dt``.
    x0 : array or dict, optional
        Initial state (12 numbers, :data:`cabctl.signals.STATES`) or ``{name: value}``
        [m, rad, m/s, rad/s]; default the static equilibrium. Checked against the cab's
        limits (:mod:`cabctl.limits`) before anything is compiled.
    bump_stops : bool
        Model the end stops.
    compile : bool
        Compile the step to C (cached on disk); False runs CasADi's virtual machine.

    Raises
    ------
    ParameterError
        A value out of range: ``t_end``, ``dt`` (beyond RK4's stability limit), ``x0``
        (beyond the cab's limits), an excitation spec that does not parse.
    SimulationError
        The run left the cab's limits (:func:`cabctl.limits.divergence`: non-finite, roll or
        pitch beyond 30 deg, a rate, a strut through the frame, a stroke beyond the mount's
        travel): names the time, the state and the limit.
    TypeError
        An argument of the wrong kind (``params``, ``excitation``, ``x0``, ``bump_stops``,
        ``compile``), or ``controller`` is not a control law or does not follow the
        protocol (:func:`controllers.check_law`).
    """
    params = check_params(params)
    t_end = check_number("t_end", t_end, "s", positive=True)
    bump_stops, compile = check_flag("bump_stops", bump_stops), check_flag("compile", compile)
    law = as_law(controller)
    excitation = as_excitation(excitation)
    x0 = initial_state(x0, params)  # checked before anything is compiled
    check_step(params, dt, bump_stops)
    engine = get_engine(params, law, dt, control_period, bump_stops, compile)
    n_control = math.ceil(t_end / engine.control_period - 1e-9)
    n_steps = n_control * engine.substeps
    law_params = engine.parameter_vector(law)
    s0 = engine.initial_state(initial_state(x0), law)
    record, frame = engine.run(s0, excitation, law_params, n_control)
    n_y, n_sig = len(engine.recorded_outputs), len(engine.signal_names)
    x, y, k = record[:, :12], record[:, 12 : 12 + n_y], record[:, -4:]
    signals = record[:, 12 + n_y : 12 + n_y + n_sig]
    signals[-1] = signals[-2]  # the final point's control step never ran: hold the last
    recorded = {name: y[:, i] for i, name in enumerate(engine.recorded_outputs)}
    outputs = {
        name: x[:, STATES.index(name)] if name in STATES else recorded[name]
        for name in engine.output_names
    }
    return SimulationResult(
        t=np.arange(n_steps + 1) * engine.dt,
        x=x,
        k_z=k,
        outputs=outputs,
        frame=frame,
        signals={name: signals[:, i] for i, name in enumerate(engine.signal_names)},
        info={
            "dt_s": engine.dt,
            "control_period_s": engine.control_period,
            "controller": law.label,
            "compiled": engine.compiled,
            "excitation": excitation.describe() if hasattr(excitation, "describe") else None,
        },
        params=params,
    )


__all__ = ["simulate"]
