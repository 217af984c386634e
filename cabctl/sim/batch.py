"""Many simulations of one cab in parallel, keeping per-run metrics only: :func:`sweep`."""

from __future__ import annotations

import threading
import warnings
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np

from cabctl.cab.params import CabParams, check_params
from cabctl.cab.vector import structure_key
from cabctl.core.errors import CabDependentError, ParameterError
from cabctl.core.layout import Layout
from cabctl.core.plotting import new_figure
from cabctl.core.resources import check_steps
from cabctl.core.tasks import Tasks
from cabctl.core.validation import check_count, check_flag, check_number
from cabctl.excitation import Excitation
from cabctl.sim.engine import (
    GUARD_SLOTS,
    as_excitation,
    as_law,
    chunk_sampler,
    cut,
    get_engine,
    initial_state,
    lane_sampler,
    sample_frame,
)
from cabctl.sim.lanes import lane_width
from cabctl.sim.library_cache import compile_counts
from cabctl.sim.metrics import METRICS, metric_names
from cabctl.sim.settings import RunSettings
from cabctl.sim.step_limit import applied_extremes, check_design_steps
from controllers.estimators import on_sensors
from controllers.protocol import describe, parameter_layout
from controllers.sensing import SensorSet

#: Wall-clock time of a run per simulated second on one worker [s/s], at the default step,
#: for sizing work before it starts (:class:`cabctl.core.work.WorkPlan`): 10 s runs at
#: 310-330 runs/s on two threads of one cab's engine (``"shared"``), and 66-80 designs/s
#: on two processes of the parametric engine, a cab per run (``"parametric"``), on a
#: two-core machine (docs/performance.md).
RUN_SECONDS_PER_SIMULATED_S = {"shared": 6.4e-4, "parametric": 2.7e-3}


@dataclass(frozen=True)
class SweepResult:
    """Per-run metrics of a :func:`sweep`.

    Attributes
    ----------
    metrics : dict
        Each requested metric (:data:`cabctl.sim.metrics.METRICS`), an array over the runs (NaN
        for a diverged run).
    diverged : ndarray of bool
        Runs that went non-finite or past a limit of :mod:`cabctl.cab.state_limits` (roll, pitch, a
        rate, a strut through the frame, a stroke beyond the mount's travel).
    layout : Layout
        Names and shapes of the laws' numeric parameters.
    parameter_vectors : ndarray, shape (n_runs, layout.size)
        The laws' numeric parameters per run, packed [SI] (``k_z`` for passive runs).
    info : dict
        How the sweep was made.
    """

    metrics: dict[str, np.ndarray]
    diverged: np.ndarray
    layout: Layout
    parameter_vectors: np.ndarray
    info: dict = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.diverged)

    @property
    def parameters(self) -> dict[str, np.ndarray]:
        """The laws' numeric parameters by name, arrays of shape ``(n_runs, *shape)``."""
        rows = [self.layout.unpack(v) for v in self.parameter_vectors]
        return {name: np.array([row[name] for row in rows]) for name in self.layout.names}

    def to_pandas(self):
        """The parameters and metrics as a ``pandas.DataFrame``, one row per run (needs
        pandas); a parameter array gets one column per element, ``k_sky[0]`` ..."""
        import pandas as pd

        names = self.layout.element_names()
        data = {name: self.parameter_vectors[:, j] for j, name in enumerate(names)}
        data.update(self.metrics)
        data["diverged"] = self.diverged
        return pd.DataFrame(data)

    def to_dict(self) -> dict:
        """JSON-ready dict: per run each metric (None for a diverged run), whether it
        diverged and each parameter element (:meth:`to_pandas`' columns), and ``info``."""
        names = self.layout.element_names()
        return {
            "runs": len(self),
            "metrics": {name: _plain_list(v) for name, v in self.metrics.items()},
            "diverged": [bool(d) for d in self.diverged],
            "parameters": {
                n: _plain_list(self.parameter_vectors[:, j]) for j, n in enumerate(names)
            },
            "info": dict(self.info),  # plain numbers, text and lists (sweep's)
        }

    def plot(self, parameter: str | None = None):
        """Each metric against the law parameter that varies over the runs (an element
        name of :meth:`to_pandas`, ``"k_sky[0]"``; default the first that varies, else the
        run's index), one panel a metric; a diverged run is a red cross on the axis."""
        names = self.layout.element_names()
        columns = dict(zip(names, self.parameter_vectors.T, strict=True))
        if parameter is None:
            varying = [n for n in names if np.ptp(columns[n]) > 0]
            parameter = varying[0] if varying else None
        elif parameter not in columns:
            raise ParameterError(
                f"parameter = {parameter!r}: not a parameter of these runs (they have "
                f"{', '.join(names) or 'none'})"
            )
        x = np.arange(len(self)) if parameter is None else columns[parameter]
        n = max(len(self.metrics), 1)
        cols = min(n, 3)
        fig = new_figure(4.2 * cols, 3.4 * (-(-n // cols)))
        axes = np.atleast_1d(fig.subplots(-(-n // cols), cols)).ravel()
        ok = ~self.diverged
        for ax, (name, values) in zip(axes, self.metrics.items(), strict=False):
            ax.plot(x[ok], values[ok], "o", ms=4, label="runs")
            if self.diverged.any():
                ax.plot(x[self.diverged], np.zeros(self.diverged.sum()), "x", color="tab:red",
                        transform=ax.get_xaxis_transform(), clip_on=False,
                        label="diverged")  # fmt: skip
                ax.legend(fontsize=8)
            ax.set_ylabel(f"{name} [{METRICS[name].unit}]", fontsize=9)
            ax.set_xlabel("run [-]" if parameter is None else f"{parameter} [SI]", fontsize=9)
            ax.grid(alpha=0.3)
        for ax in axes[len(self.metrics) :]:
            ax.set_visible(False)
        fig.suptitle(
            f"Sweep of {len(self)} runs ({self.info.get('controller', 'law')}, "
            f"{self.info.get('t_end_s', float('nan')):g} s each), "
            f"{int(self.diverged.sum())} diverged",
            fontsize=10,
        )
        return fig


def _plain_list(values) -> list:
    """``values`` as a list of floats, None where not finite."""
    return [float(v) if np.isfinite(v) else None for v in np.asarray(values, dtype=float)]


def _engine_groups(cabs, law, names, settings, parametric):
    """``[(engine, runs)]``: the engines of the runs' cabs ``cabs`` and the runs of each,
    one parametric engine per structure (default where the cabs differ) or one
    constant-folded engine per cab; a law or metrics that read the cab
    (:class:`cabctl.core.errors.CabDependentError`) fall back to the latter, with a warning."""
    distinct = list(dict.fromkeys(cabs))
    if parametric is None:
        parametric = len(distinct) > 1
    if parametric:
        groups: dict = {}
        try:
            for r, cab in enumerate(cabs):
                key = structure_key(cab)
                if key not in groups:
                    engine = get_engine(cab, law, settings, parametric=True)
                    engine.metrics_chunk(names)  # builds the step: a CabDependentError shows here
                    groups[key] = (engine, [])
                groups[key][1].append(r)
            return list(groups.values())
        except CabDependentError as exc:
            warnings.warn(
                f"cabctl.sim.batch: {describe(law)} or the metrics {list(names)} {exc}; running "
                f"one constant-folded engine per design ({len(distinct)})",
                RuntimeWarning,
                stacklevel=3,
            )
    runs_of: dict = {}
    for r, cab in enumerate(cabs):
        runs_of.setdefault(cab, []).append(r)
    return [(get_engine(cab, law, settings), runs) for cab, runs in runs_of.items()]


def _structure_groups(cabs, laws, names, settings, parametric):
    """``[(engine, runs)]`` of :func:`_engine_groups` for each law structure among the
    runs: laws of one kind whose structures differ only in what they fold in as constants
    (a filter designed per road speed) share the parameter layout, and so one sweep;
    laws of other layouts are refused."""
    by_key: dict = {}
    for r, law in enumerate(laws):
        by_key.setdefault(law.structure_key(), []).append(r)
    firsts = [laws[rows[0]] for rows in by_key.values()]
    if len({parameter_layout(law, cabs[0]) for law in firsts}) > 1:  # before any compile
        raise ParameterError(
            "laws: one kind of law per sweep (their parameters in one table), got "
            f"{sorted({type(law).__name__ for law in firsts})}"
        )
    groups = []
    for rows in by_key.values():
        found = _engine_groups([cabs[r] for r in rows], laws[rows[0]], names, settings, parametric)
        groups += [(engine, [rows[i] for i in runs]) for engine, runs in found]
    return groups


#: ``sweep(lanes=None)``: the least work [simulated run-seconds] of one engine's runs for
#: which lanes pay where their library is cached already (making its code and loading it
#: take about 0.2 s; 4 lanes save about 0.2 ms of wall time per simulated run-second on
#: two threads of a 2-core AVX2 machine, 2.5x on about 320 runs/s of 10 s, 8 lanes of an
#: AVX-512 one about 0.28 ms, 5x; docs/performance.md), and for which they pay where it has
#: to be compiled first (12-26 s with AVX2, 6-8 s with AVX-512, against 1-3 s for the
#: one-run library).
LANES_LOAD_PAYS_S = 1_000.0
LANES_BUILD_PAYS_S = 100_000.0


#: Largest sample of a shared excitation held for a whole horizon [bytes]; a longer one is
#: sampled block-wise by each run, as simulate does (64 MB: 159 s at the default steps).
SHARED_SAMPLE_BYTES = 64 * 2**20


def _sampling_key(excitation, cab: CabParams):
    """What of ``cab`` the samples of ``excitation`` depend on
    (:meth:`cabctl.excitation.Excitation.sampling_key`; all of it for an object of
    another kind, nothing for no excitation)."""
    if excitation is None:
        return ()
    key = getattr(excitation, "sampling_key", None)
    return cab if key is None else key(cab)


def _as_list(value) -> list | None:
    """``value`` as a list if it is one (a per-run sequence), else None (shared)."""
    return list(value) if isinstance(value, list | tuple) else None


@dataclass
class _LaneRun:
    """Runs of one engine, up to ``lanes`` at a time, in the lanes of its
    :meth:`~cabctl.sim.engine.Engine.lane_chunk`; each call runs one batch of runs to the
    horizon on its own CasADi buffer (it releases the GIL, so threads run batches in
    parallel) and writes their accumulators, with the sample at the horizon's end, into
    ``acc_final``. Per-run excitations are sampled straight into the lane layout
    (:func:`~cabctl.sim.engine.lane_sampler`); spare lanes of a last, partial batch are
    masked from the start (their numbers are never read)."""

    engine: object
    chunk: object
    final: object
    lanes: int
    n_acc: int
    bad_slot: int
    n_chunks: int
    active: np.ndarray
    width: int
    end_chunk: int
    end_row: int
    times: np.ndarray
    shared_frames: np.ndarray | None
    excitation_of: object
    s0: dict
    vectors: dict
    cabs: list
    acc_final: np.ndarray

    def __call__(self, batch: list[int]) -> None:
        lanes, engine, k = self.lanes, self.engine, len(batch)
        runs = batch + [batch[-1]] * (lanes - k)  # spare lanes: the last run's, masked
        s_in = np.empty((engine.n_states, lanes))  # one lane per column: struct-of-arrays
        law_params = np.empty((engine.layout.size, lanes))
        for lane, r in enumerate(runs):
            s_in[:, lane] = self.s0[r]
            law_params[:, lane] = self.vectors[r]
        acc_in = np.zeros((self.n_acc, lanes))
        acc_in[self.bad_slot, k:] = 1.0
        s_out, acc_out = np.empty_like(s_in), np.empty_like(acc_in)
        buf, evaluate = self.chunk.buffer()
        for i, array in ((0, s_in), (1, acc_in), (4, law_params)):
            buf.set_arg(i, memoryview(array))
        buf.set_res(0, memoryview(s_out))
        buf.set_res(1, memoryview(acc_out))
        end_buf, end_evaluate = self.final.buffer()
        acc_lane, frame_end = np.empty(self.n_acc), np.empty((k, 24))
        end_buf.set_arg(0, memoryview(acc_lane))
        cab_vectors = None
        if engine.parametric:
            cab_vectors = [engine.cab_vector(self.cabs[r]) for r in batch]
            cab_columns = np.empty((len(cab_vectors[0]), lanes))
            for lane in range(lanes):
                cab_columns[:, lane] = cab_vectors[min(lane, k - 1)]
            buf.set_arg(5, memoryview(cab_columns))
        if self.shared_frames is None:
            frames_of = lane_sampler(
                [self.excitation_of(r) for r in batch],
                self.times,
                self.width,
                [self.cabs[r] for r in batch],
                engine._lane_frames(lanes),
                engine._sample_buffer(),
            )
        else:
            frames_of = cut(self.shared_frames, self.width)
        for c in range(self.n_chunks):
            frames = frames_of(c)
            if c == self.end_chunk:
                if self.shared_frames is None:
                    frame_end[:] = frames.reshape(self.width, 24, lanes)[self.end_row, :, :k].T
                else:
                    frame_end[:] = frames[self.end_row]
            buf.set_arg(2, memoryview(frames))
            buf.set_arg(3, memoryview(self.active[c]))
            evaluate()
            s_in[:], acc_in[:] = s_out, acc_out
        for lane, r in enumerate(batch):  # the sample at the horizon's end
            acc_lane[:] = acc_in[:, lane]
            end_buf.set_arg(1, memoryview(frame_end[lane]))
            if cab_vectors is not None:
                end_buf.set_arg(2, memoryview(cab_vectors[lane]))
            end_buf.set_res(0, memoryview(self.acc_final[r]))
            end_evaluate()


def sweep(
    params: CabParams,
    excitations=None,
    laws=None,
    t_end: float = 10.0,
    *,
    x0=None,
    settings: RunSettings | None = None,
    dt: float | None = None,
    control_period: float | None = None,
    bump_stops: bool | None = None,
    compiled: bool | None = None,
    threads: int = 2,
    metrics=None,
    parametric: bool | None = None,
    sensors=None,
    estimator=None,
    lanes: bool | int | None = None,
) -> SweepResult:
    """Many simulations of one cab in parallel, keeping per-run metrics only.

    The compiled metrics step updates the metrics' accumulators (:mod:`cabctl.sim.metrics`)
    sample by sample, so no histories are stored; ``threads`` threads each run every
    ``threads``-th run to its end on their own CasADi buffer (it releases the GIL), sampling
    per-run excitations block-wise as :func:`cabctl.simulate` does. Laws must share one
    structure; their numeric parameters (``k_z`` for :class:`controllers.Passive`) vary per
    run without recompiling. Every metric equals the one of the recorded run
    (:meth:`cabctl.sim.result.SimulationResult.metrics`) to round-off.

    A design sweep gives ``params`` as a list, one cab per run: the cabs of one structure
    (:func:`cabctl.cab.vector.structure_key`: spring kinds, bars, rods) then share one
    parametric engine, whose compiled step takes the cab's numbers as an input, so the
    sweep compiles (at most) once per structure; ``info["compiles"]`` counts the C
    compiler's runs during the sweep, ``info["libraries"]`` the engines used. A law or a
    metric that reads the cab's numbers while its step is built
    (:class:`cabctl.core.errors.CabDependentError`) cannot share a parametric step: its sweep runs
    one constant-folded engine per design instead, with a ``RuntimeWarning``.

    Parameters
    ----------
    params : CabParams or list of CabParams
        The cab, or one per run (a design sweep).
    excitations : excitation, str or list, optional
        One excitation shared by all runs (sampled once where the runs' cabs do not differ
        in what it reads of them, :meth:`~cabctl.excitation.Excitation.sampling_key`, else
        by each run in its thread), or one per run; a spec string is
        parsed as on the command line (:func:`cabctl.excitation.parse_excitation`).
    laws : ControlLaw or list, optional
        One for all runs, or one per run (e.g. ``[Passive(k) for k in ...]``).
    t_end, x0, settings, dt, control_period, bump_stops, compiled
        As in :func:`cabctl.simulate`.
    threads : int
        Parallel threads.
    metrics : sequence of str, optional
        Metric names (default :data:`cabctl.sim.metrics.SUMMARY_METRICS`).
    parametric : bool, optional
        Run on parametric engines (True) or one constant-folded engine per design (False);
        default: parametric when the runs have more than one cab.
    sensors : SensorSet or list of SensorSet, optional
        What the laws read, as in :func:`cabctl.simulate`: each run's law runs on the
        estimate made from these sensors
        (:func:`controllers.estimators.on_sensors` ``(law, sensors, estimator,
        settings.period)``); one set for all runs or one per run (sets of one structure
        that differ in their seed share one compiled library). None or the ideal set: the
        laws read the exact state, the sweep is the one without sensors, bit for bit.
    estimator : Estimator, optional
        With ``sensors``: the estimator (default
        :func:`controllers.estimators.default_estimator` of the law), made for the run's
        excitation (a ``KalmanEstimator`` without a speed takes the road's).
    lanes : bool, int or None
        Run several runs at once in the vector lanes of one compiled call
        (:mod:`cabctl.sim.lanes`): True for as many as the processor's vectors hold (8
        with AVX-512, 4 with AVX2), or a number of lanes; False runs one run at a time,
        the exact one-run path (every metric equal to the recorded run's to round-off).
        None (default): lanes where they pay, per engine of the sweep -- the processor has
        vectors of 2 or more doubles, the step is compiled, the engine has 2 runs or more,
        and they amount to at least :data:`LANES_LOAD_PAYS_S` simulated run-seconds with
        the lane library in the disk cache already, or :data:`LANES_BUILD_PAYS_S` where it
        must be compiled first; else one run at a time. Where lanes cannot be had (a
        processor without AVX2, no C compiler, ``compiled=False``), the sweep runs one run
        at a time; ``info["lanes"]`` says how many ran per call. Lanes asked for (True or a
        number) run even a single run in them, so a run's numbers do not depend on how
        many others share its sweep (a lane computes the same whichever lane it is and
        whatever runs beside it). The metrics equal the one-run-at-a-time sweep's within 1e-12
        relative (the vector math library rounds some last bits differently), or within
        1e-12 of the largest metric of the same unit for a small one that is the residue
        of a larger motion (the pitch of a torsion run), which rounds as differently
        between the constant-folded and the parametric engine; a run that diverges is
        flagged the same, and its lane stops computing.

    Raises
    ------
    ParameterError, TypeError
        As :func:`cabctl.simulate`; ``threads`` not an integer >= 1, unknown metrics,
        ``sensors`` not a sensor set (or a list of another length than the runs').
    """
    designs = _as_list(params)
    if designs is None:
        designs = [check_params(params)]
    else:
        designs = [check_params(d) for d in designs]
        if not designs:
            raise ParameterError("sweep: no runs (empty list of cabs)")
    t_end = check_number("t_end", t_end, "s", positive=True)
    settings = RunSettings.resolve(
        settings, dt=dt, control_period=control_period, bump_stops=bump_stops, compiled=compiled
    )
    check_steps(f"t_end = {t_end:g} s at dt = {settings.dt:g} s", t_end / settings.dt)
    threads = check_count("threads", threads)
    auto = lanes is None
    if auto:
        n_lanes = lane_width() if settings.compiled else 1
    elif isinstance(lanes, bool | np.bool_):
        n_lanes = lane_width() if check_flag("lanes", lanes) else 1
    else:
        n_lanes = check_count("lanes", lanes)
    names = metric_names(metrics)
    exc_list = _as_list(excitations)
    if exc_list is None:
        excitations = as_excitation(excitations, "excitations")
    else:
        exc_list = [as_excitation(e, f"excitations[{i}]") for i, e in enumerate(exc_list)]
    ctrl_list = _as_list(laws)
    sensor_list = _as_list(sensors)
    for i, s in enumerate([sensors] if sensor_list is None else sensor_list):
        if s is not None and not isinstance(s, SensorSet):
            where = "sensors" if sensor_list is None else f"sensors[{i}]"
            raise TypeError(f"{where} = {s!r}: expected a cabctl.SensorSet or None")
    per_design = designs if len(designs) > 1 or isinstance(params, list | tuple) else None
    sizes = {len(v) for v in (exc_list, ctrl_list, per_design, sensor_list) if v is not None}
    if len(sizes) > 1:
        raise ParameterError(
            f"params, excitations, laws and sensors: lists of different lengths {sorted(sizes)}"
        )
    n_runs = sizes.pop() if sizes else 1
    if exc_list and all(e == exc_list[0] for e in exc_list):  # one excitation, given per run
        excitations, exc_list = exc_list[0], None
    if n_runs < 1:
        raise ParameterError("sweep: no runs (empty list)")
    cabs = designs if per_design is not None else designs * n_runs
    if ctrl_list is None:
        laws = [as_law(laws, "laws")] * n_runs
    else:
        laws = [as_law(c, f"laws[{i}]") for i, c in enumerate(ctrl_list)]
    if sensor_list is None:
        sensor_list = [sensors] * n_runs
    runs_on = exc_list if exc_list is not None else [excitations] * n_runs
    laws = [
        on_sensors(law, s, estimator, settings.period, e)
        for law, s, e in zip(laws, sensor_list, runs_on, strict=True)
    ]
    # every design checked before anything is compiled, the step of all of them at once
    states0, labels = {}, {}
    for i, cab in enumerate(cabs):
        if cab not in states0:
            labels[cab] = f"params[{i}] ({cab.name!r}): " if per_design is not None else ""
            try:
                states0[cab] = initial_state(x0, cab)
            except ParameterError as exc:
                raise ParameterError(f"{labels[cab]}{exc}") from None
    fixed: dict = {}  # per cab, the damping of the laws that apply it as it is
    for cab, law in zip(cabs, laws, strict=True):
        if not law.semi_active:
            fixed.setdefault(cab, []).append(law.initial_damping(cab))
    check_design_steps(
        list(states0),
        settings.dt,
        settings.bump_stops,
        applied=[applied_extremes(fixed.get(cab, [])) for cab in states0],
        labels=list(labels.values()),
    )
    counts_before = compile_counts()
    groups = _structure_groups(cabs, laws, names, settings, parametric)
    shared = exc_list is None
    n_acc = None
    acc_final = None
    law_params = None
    engine = None
    used_lanes = 1
    cancelled = threading.Event()  # set by an interrupt: each thread stops between runs
    for engine, runs in groups:
        m, n_chunk = engine.substeps, engine.chunk_steps
        n_control = engine.control_steps(t_end)
        n_chunks = engine.padded(n_control) // n_chunk
        width = (2 * m + 1) * n_chunk
        times = engine.block_times(n_control)
        # 1 for a real control step, 0 for the padding of the last chunk
        active = (np.arange(n_chunks * n_chunk) < n_control).astype(float).reshape(n_chunks, -1)
        # the row of the chunk input at the horizon's end: the last step's end time
        end_chunk, end_step = divmod(n_control - 1, n_chunk)
        end_row = end_step * (2 * m + 1) + 2 * m
        # a shared excitation that reads nothing of the cabs that differs between them (a
        # sine; a road under cabs of one mount layout) is sampled once, for the whole
        # horizon if that is not too long; otherwise each run samples its own block-wise in
        # its thread, as simulate does (chunk_sampler), so memory stays bounded however many
        # designs there are and however long the horizon
        shared_frames, own_frames = None, {}
        held = times.size * 24 * 8 <= SHARED_SAMPLE_BYTES or not isinstance(excitations, Excitation)
        if shared and held and len({_sampling_key(excitations, cabs[r]) for r in runs}) == 1:
            shared_frames = sample_frame(excitations, times, cabs[runs[0]])
        elif shared and not isinstance(excitations, Excitation):
            # an object of another kind may not be safe to sample from several threads:
            # sampled here, once per cab
            for r in runs:
                if cabs[r] not in own_frames:
                    own_frames[cabs[r]] = sample_frame(excitations, times, cabs[r])
        s0 = {r: engine.initial_state(states0[cabs[r]], laws[r], params=cabs[r]) for r in runs}
        vectors = {r: engine.parameter_vector(laws[r], cabs[r]) for r in runs}
        if law_params is None:
            law_params = np.empty((n_runs, engine.layout.size))
        for r in runs:
            law_params[r] = vectors[r]
        n_threads = min(threads, len(runs))
        plan, chunk, final = engine.metrics_chunk(names)  # built once, before the threads
        n_acc = plan.size + GUARD_SLOTS
        if acc_final is None:
            acc_final = np.full((n_runs, n_acc), np.nan)
        parametric_group = engine.parametric
        lane_chunk = None
        work = len(runs) * n_control * engine.control_period  # simulated run-seconds
        if n_lanes > 1 and (not auto or (len(runs) > 1 and work >= LANES_LOAD_PAYS_S)):
            build = not auto or work >= LANES_BUILD_PAYS_S
            lane_chunk, _ = engine.lane_chunk(names, n_lanes, shared_frames is not None, build)
        if lane_chunk is not None:
            used_lanes = n_lanes

            def excitation_of(r, own_frames=own_frames):
                if cabs[r] in own_frames:  # sampled here, once per cab
                    return own_frames[cabs[r]]
                return excitations if shared else exc_list[r]

            batches = [runs[i : i + n_lanes] for i in range(0, len(runs), n_lanes)]
            n_threads = min(threads, len(batches))
            lane_run = _LaneRun(
                engine=engine,
                chunk=lane_chunk,
                final=final,
                lanes=n_lanes,
                n_acc=n_acc,
                bad_slot=plan.size,
                n_chunks=n_chunks,
                active=active,
                width=width,
                end_chunk=end_chunk,
                end_row=end_row,
                times=times,
                shared_frames=shared_frames,
                excitation_of=excitation_of,
                s0=s0,
                vectors=vectors,
                cabs=cabs,
                acc_final=acc_final,
            )

            # each thread takes the next batch when it is done with one: a batch whose lanes
            # all diverge early ends early
            with Tasks(ThreadPoolExecutor(max_workers=n_threads), lane_run, batches) as tasks:
                tasks.results()  # re-raises a thread's exception
            continue

        def run_all(
            first: int,
            runs=runs,
            engine=engine,
            chunk=chunk,
            final=final,
            n_acc=n_acc,
            n_chunks=n_chunks,
            active=active,
            width=width,
            times=times,
            end_chunk=end_chunk,
            end_row=end_row,
            shared_frames=shared_frames,
            own_frames=own_frames,
            s0=s0,
            vectors=vectors,
            n_threads=n_threads,
            parametric_group=parametric_group,
            acc_final=acc_final,
        ) -> None:
            """Runs ``first, first + threads, ...`` of the group, each to the end, on one
            CasADi buffer (it releases the GIL while it evaluates, so the threads run in
            parallel)."""
            buf, evaluate = chunk.buffer()
            end_buf, end_evaluate = final.buffer()
            buffer = engine._sample_buffer() if shared_frames is None else None
            s_in, acc_in = np.empty(engine.n_states), np.empty(n_acc)
            s_out, acc_out = np.empty_like(s_in), np.empty_like(acc_in)
            frame_end = np.empty(24)
            for i, array in ((0, s_in), (1, acc_in)):
                buf.set_arg(i, memoryview(array))
            buf.set_res(0, memoryview(s_out))
            buf.set_res(1, memoryview(acc_out))
            end_buf.set_arg(0, memoryview(acc_in))
            end_buf.set_arg(1, memoryview(frame_end))
            for r in runs[first::n_threads]:
                if cancelled.is_set():  # an interrupt: the runs not started never start
                    return
                if shared_frames is not None:
                    frames_of = cut(shared_frames, width)
                elif cabs[r] in own_frames:
                    frames_of = cut(own_frames[cabs[r]], width)
                else:
                    excitation = excitations if shared else exc_list[r]
                    frames_of = chunk_sampler(excitation, times, width, cabs[r], buffer)
                s_in[:], acc_in[:] = s0[r], 0.0
                buf.set_arg(4, memoryview(vectors[r]))
                if parametric_group:  # the cab vector, made here beside the other threads
                    cab_vector = engine.cab_vector(cabs[r])
                    buf.set_arg(5, memoryview(cab_vector))
                    end_buf.set_arg(2, memoryview(cab_vector))
                for c in range(n_chunks):
                    frames = frames_of(c)
                    if c == end_chunk:
                        frame_end[:] = frames[end_row]
                    buf.set_arg(2, memoryview(frames))
                    buf.set_arg(3, memoryview(active[c]))
                    evaluate()
                    s_in[:], acc_in[:] = s_out, acc_out
                end_buf.set_res(0, memoryview(acc_final[r]))
                end_evaluate()  # the sample at the horizon's end

        pool = ThreadPoolExecutor(max_workers=n_threads)
        with Tasks(pool, run_all, range(n_threads), cancelled) as tasks:
            tasks.results()  # re-raises a thread's exception
    counts_after = compile_counts()
    n_samples = n_control * m + 1
    values = [plan.finish(acc, n_samples) for acc in acc_final]
    bad, peak_ratio = acc_final[:, plan.size], acc_final[:, plan.size + 1]
    diverged = ~np.isfinite(acc_final[:, : plan.size + 2]).all(axis=1) | (bad > 0)
    diverged |= peak_ratio > 1.0  # beyond a limit of cabctl.cab.state_limits
    result = {name: np.array([v[name] for v in values]) for name in names}
    for column in result.values():
        column[diverged] = np.nan
    return SweepResult(
        metrics=result,
        diverged=diverged,
        layout=engine.layout,
        parameter_vectors=law_params,
        info={
            "runs": n_runs,
            "t_end_s": n_control * engine.control_period,
            "shared_excitation": shared,
            "threads": int(threads),
            "controller": type(laws[0]).__name__,
            "metrics": list(names),
            "designs": len(set(cabs)),
            "engines": [("parametric" if e.parametric else "constant") for e, _ in groups],
            "libraries": len(groups),
            "compiles": counts_after["compiles"] - counts_before["compiles"],
            "library_loads": counts_after["loads"] - counts_before["loads"],
            "lanes": used_lanes,
        },
    )


__all__ = [
    "LANES_BUILD_PAYS_S",
    "LANES_LOAD_PAYS_S",
    "RUN_SECONDS_PER_SIMULATED_S",
    "SweepResult",
    "sweep",
]
