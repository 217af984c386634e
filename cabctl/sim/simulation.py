"""Closed-loop simulation of the nonlinear cab: :func:`simulate`.

The work is done by the compiled engine (:mod:`cabctl.sim.engine`); the result is a
:class:`cabctl.sim.result.SimulationResult`.
"""

from __future__ import annotations

import numbers

import numpy as np

from cabctl.cab.params import CabParams, check_params
from cabctl.core.errors import ParameterError
from cabctl.core.progress import progress_for
from cabctl.core.resources import check_memory, check_steps
from cabctl.core.signals import STATES
from cabctl.core.validation import check_number
from cabctl.sim.engine import as_excitation, as_law, get_engine, initial_state
from cabctl.sim.metrics import metric_names
from cabctl.sim.result import SimulationResult
from cabctl.sim.settings import RunSettings
from cabctl.sim.step_limit import check_applied_damping, check_step
from controllers.estimators import on_sensors


def simulate(
    params: CabParams,
    excitation=None,
    law=None,
    t_end: float = 10.0,
    *,
    x0=None,
    settings: RunSettings | None = None,
    dt: float | None = None,
    control_period: float | None = None,
    bump_stops: bool | None = None,
    compiled: bool | None = None,
    record_every: int = 1,
    metrics=None,
    memory_limit_mb: float | None = None,
    progress=False,
    sensors=None,
    estimator=None,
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
    law : ControlLaw, optional
        Damper control law (:mod:`controllers`); default passive ``k_z`` from ``params``.
    t_end : float
        Simulated time [s], rounded up to whole control periods.
    x0 : array or dict, optional
        Initial state (12 numbers, :data:`cabctl.core.signals.STATES`) or ``{name: value}``
        [m, rad, m/s, rad/s]; default the static equilibrium. Checked against the cab's
        limits (:mod:`cabctl.cab.state_limits`) before anything is compiled.
    settings : RunSettings, optional
        RK4 step, control period, end stops, compiled
        (:class:`cabctl.sim.settings.RunSettings`; default its defaults: 1 ms, 5 ms, end
        stops modelled, compiled to C). The step must lie within RK4's stability limit on
        this cab (:func:`cabctl.sim.step_limit.check_step`).
    dt, control_period, bump_stops, compiled : optional
        Each replaces that field of ``settings`` ([s], [s], bool, bool).
    record_every : int
        Keep every ``record_every``-th integration step (and the final point) in the
        result; the run itself streams chunk by chunk, so a long run's memory follows the
        kept rows. With more than 1, the ``metrics`` are accumulated over every step.
    metrics : sequence of str, optional
        With ``record_every`` > 1: the metrics (:data:`cabctl.sim.metrics.METRICS`) to
        accumulate at full resolution; default :data:`cabctl.sim.metrics.SUMMARY_METRICS`.
        Checked against the registry whatever ``record_every`` is.
    memory_limit_mb : float, optional
        Refuse a run whose record would exceed this [MB] (default: half the available
        memory, or ``$CABCTL_MEMORY_LIMIT_MB``; :mod:`cabctl.core.resources`).
    progress : bool or callable
        ``True``: a progress line on stderr (on a terminal) in simulated seconds; a
        callable ``progress(done, total)``: called after each compiled chunk (1 s of
        simulated time by default) with the chunks done (:func:`cabctl.core.progress.
        progress_for`); default nothing.
    sensors : SensorSet, optional
        What the law measures (:class:`cabctl.SensorSet`): the law runs on the estimate made
        from those channels (:func:`controllers.estimators.on_sensors`); None or the ideal
        set: on the exact state (the same run, bit for bit). The measured channels are
        recorded as ``signals["measured_<channel>"]``.
    estimator : Estimator, optional
        With ``sensors``: the estimator (default
        :func:`controllers.estimators.default_estimator` of the law), made for the run's
        excitation (a ``KalmanEstimator`` without a speed takes the road's).

    Raises
    ------
    ParameterError
        A value out of range: ``t_end``, ``dt`` (beyond RK4's stability limit), ``x0``
        (beyond the cab's limits), ``record_every``, an unknown metric, an excitation spec
        that does not parse; or a run that would exceed the step or memory limits
        (:mod:`cabctl.core.resources`).
    SimulationError
        The run left the cab's limits (:func:`cabctl.sim.divergence.divergence`: non-finite, roll or
        pitch beyond 30 deg, a rate, a strut through the frame, a stroke beyond the mount's
        travel): names the time, the state and the limit.
    TypeError
        An argument of the wrong kind (``params``, ``excitation``, ``x0``, ``settings``,
        ``bump_stops``, ``compiled``), or ``law`` is not a control law or does not follow the
        protocol (:func:`controllers.check_law`).
    """
    params = check_params(params)
    t_end = check_number("t_end", t_end, "s", positive=True)
    if isinstance(record_every, bool) or not isinstance(record_every, numbers.Integral):
        raise ParameterError(f"record_every = {record_every!r}: expected a whole number >= 1")
    record_every = int(check_number("record_every", record_every, "-", minimum=1))
    settings = RunSettings.resolve(
        settings, dt=dt, control_period=control_period, bump_stops=bump_stops, compiled=compiled
    )
    dt = settings.dt
    metrics = metric_names(metrics)  # checked whether or not the run is thinned
    check_steps(f"t_end = {t_end:g} s at dt = {dt:g} s", t_end / dt)
    excitation = as_excitation(excitation)
    law = on_sensors(as_law(law), sensors, estimator, settings.period, excitation)
    x0 = initial_state(x0, params)  # checked before anything is compiled
    check_step(params, dt, settings.bump_stops)
    check_applied_damping(params, dt, settings.bump_stops, [law])
    engine = get_engine(params, law, settings)
    n_control = engine.control_steps(t_end)
    check_memory(
        f"t_end = {t_end:g} s recorded every {record_every} step(s)",
        engine.record_bytes(n_control, record_every),
        memory_limit_mb,
        "record every N-th step (record_every, --record-every) or shorten the run",
    )
    plan = engine.metrics_plan(metrics) if record_every > 1 else None
    law_params = engine.parameter_vector(law)
    s0 = engine.initial_state(x0, law)
    chunks = engine.padded(n_control) // engine.chunk_steps
    with progress_for(progress, chunks, unit="s simulated", label="simulate") as bar:
        record, frame, accumulated = engine.run(
            s0, excitation, law_params, n_control, record_every, plan, progress=bar.update
        )
        bar.finish()
    n_y, n_sig = len(engine.recorded_outputs), len(engine.signal_names)
    x, y, k = record[:, :12], record[:, 12 : 12 + n_y], record[:, -4:]
    signals = record[:, 12 + n_y : 12 + n_y + n_sig]
    recorded = {name: y[:, i] for i, name in enumerate(engine.recorded_outputs)}
    outputs = {
        name: x[:, STATES.index(name)] if name in STATES else recorded[name]
        for name in engine.output_names
    }
    n_steps = n_control * engine.substeps
    steps = np.arange(0, n_steps + 1, record_every)
    if steps[-1] != n_steps:
        steps = np.append(steps, n_steps)
    return SimulationResult(
        t=steps * engine.dt,
        x=x,
        k_z=k,
        outputs=outputs,
        frame=frame,
        signals={name: signals[:, i] for i, name in enumerate(engine.signal_names)},
        info={
            "dt_s": engine.dt,
            "control_period_s": engine.control_period,
            "record_every": record_every,
            "controller": law.label,
            "compiled": engine.compiled,
            "excitation": excitation.describe() if hasattr(excitation, "describe") else None,
        },
        params=params,
        accumulated={} if plan is None else plan.finish(accumulated, n_steps + 1),
    )


__all__ = ["simulate"]
