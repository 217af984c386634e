"""The compiled closed loop: control law and RK4 fused into one CasADi step, chained in C.

One *control step* (``control_period``, default 5 ms) is a single symbolic function: the
control law (:mod:`controllers.protocol`) maps the measured state and frame motion to ``k_z``
per mount, then ``m`` RK4 sub-steps of ``dt`` (default 1 ms) integrate the cab with the frame
motion sampled at every RK4 stage time (the half-step grid), recording the state, the named
outputs and the applied ``k_z`` after every sub-step. ``chunk_steps`` control steps are
chained into one function, compiled with the system C compiler as a C loop over the step and
cached on disk (:func:`cabctl.sim.codegen.compiled_chain`); the horizon is a handful of calls of
that function, with no Python in the time loop.

Semi-active commands pass through the damper actuator (bounds, valve lag, rate limit)
sub-step by sub-step; the law's reported signals are recorded with the states. A second
chunk, for sweeps, accumulates the run metrics (:mod:`cabctl.sim.metrics`) instead of recording
histories.
"""

from __future__ import annotations

import math
import numbers
import threading
from collections.abc import Mapping

import casadi as ca
import numpy as np

from cabctl.cab.params import CabParams, check_params
from cabctl.cab.state_limits import check_initial_state
from cabctl.cab.vector import DampingRangeCab, cab_vector, structure_key
from cabctl.core.errors import ParameterError, SimulationError
from cabctl.core.signals import MOUNT_NAMES, SENSORS, STATE_UNIT, STATES
from cabctl.core.validation import check_flag, check_number
from cabctl.excitation import Excitation, parse_excitation
from cabctl.model.nonlinear import CabModel
from cabctl.sim.codegen import chain, compiled_chain
from cabctl.sim.divergence import RowScan, divergence, limit_ratio
from cabctl.sim.lanes import compiled_lanes
from cabctl.sim.library_cache import NOT_CACHED
from cabctl.sim.metrics import AccumulatorPlan, Context, Sample, metric_names
from cabctl.sim.settings import RunSettings
from controllers.check import check_law
from controllers.passive import Passive
from controllers.protocol import (
    ControlLaw,
    Layout,
    Sensors,
    build_step,
    describe,
    parameter_layout,
    state_vector,
)

#: Control steps per compiled call.
CHUNK_STEPS = 200
#: Chunks of frame inputs sampled in one go (10 s at the defaults): one sampling call
#: instead of ten, while a long run's inputs stay bounded.
SAMPLED_CHUNKS = 10

#: How a chunk chains its steps (:func:`cabctl.sim.codegen.chain`): ``(carried, constant)``.
#: The history step (s, frames, law_params): s carried, law_params constant, frames per step.
RECORD_CHAIN = ({0: 0}, (2,))
#: The metrics step (s, acc, frames, active, law_params): s and acc carried, law_params constant.
METRICS_CHAIN = ({0: 0, 1: 1}, (4,))
#: The same of a parametric engine's steps, whose last input, the cab vector, is constant.
PARAMETRIC_RECORD_CHAIN = ({0: 0}, (2, 3))
PARAMETRIC_METRICS_CHAIN = ({0: 0, 1: 1}, (4, 5))

#: Slots the metrics chunk keeps after the registry's accumulators: the count of non-finite
#: samples, the peak ratio of a bounded state or stroke to its limit
#: (:func:`cabctl.sim.divergence.limit_ratio`, > 1: beyond), the state at the horizon's end (12) and
#: the k_z applied over its last sub-step (4) [N s/m].
GUARD_SLOTS = 1 + 1 + 12 + 4


def as_law(law, argument: str = "law") -> ControlLaw:
    """``law`` (None: :class:`laws.Passive`) checked to be a control law.

    Raises
    ------
    TypeError
        Anything else (a law's name, its class instead of an instance), naming ``argument``.
    """
    if law is None:
        return Passive()
    if not isinstance(law, ControlLaw):
        hint = ""
        if isinstance(law, type) and issubclass(law, ControlLaw):
            hint = f" (the class: make one, {law.__name__}())"
        elif isinstance(law, str):
            hint = " (a law object, not its name)"
        raise TypeError(
            f"{argument} = {law!r}: expected a control law (a laws.ControlLaw, "
            f"e.g. laws.SkyhookOnOff()) or None for the cab's passive dampers{hint}"
        )
    return law


def as_excitation(excitation, argument: str = "excitation"):
    """``excitation`` checked to be frame motion: None (the frame at rest), an object with
    ``sample(t, params)`` or ``inputs(t, params)`` (:mod:`cabctl.excitation`), or a spec
    string parsed as on the command line (:func:`cabctl.excitation.parse_excitation`).

    Raises
    ------
    ParameterError
        A spec string that does not parse.
    TypeError
        Anything else, naming ``argument``.
    """
    if excitation is None:
        return None
    if isinstance(excitation, str):
        try:
            return parse_excitation(excitation)
        except ParameterError as exc:
            raise ParameterError(f"{argument} = {excitation!r}: {exc}") from None
    if callable(getattr(excitation, "inputs", None)) or callable(
        getattr(excitation, "sample", None)
    ):
        return excitation
    raise TypeError(
        f"{argument} = {excitation!r}: expected an excitation (a cabctl.excitation object "
        "such as Sine(amplitude_m=0.005, frequency_hz=1.0), any object with "
        "sample(t, params), or a spec string such as 'sine:amplitude=0.005,frequency=1') "
        "or None for the frame at rest"
    )


class Engine:
    """The compiled closed loop of one cab, law structure and time grid.

    Parameters
    ----------
    params : CabParams
        The cab.
    law : ControlLaw, optional
        A control law (:mod:`controllers.protocol`); default :class:`controllers.Passive`.
        Checked once (:func:`controllers.check_law`): a defect raises ``TypeError``.
    settings : RunSettings, optional
        RK4 step, control period, end stops, compiled (:class:`cabctl.sim.settings.RunSettings`;
        default its defaults).
    chunk_steps : int
        Control steps per compiled call.
    parametric : bool
        False (default): the cab's numbers are compiled in as constants. True: they are the
        steps' last input, the cab vector (:mod:`cabctl.cab.vector`), and the engine runs
        every cab of ``params``'s :func:`~cabctl.cab.vector.structure_key` (``run(...,
        params=design)``, :func:`cabctl.sim.batch`) on one library. The law and the metrics
        must then not read the cab while their step is built
        (:class:`cabctl.core.errors.CabDependentError`).
    """

    def __init__(
        self,
        params: CabParams,
        law: ControlLaw | None = None,
        settings: RunSettings | None = None,
        chunk_steps: int = CHUNK_STEPS,
        parametric: bool = False,
    ):
        self.params = params
        self.parametric = check_flag("parametric", parametric)
        self.law = as_law(law)
        self.settings = RunSettings.resolve(settings)
        self.dt = self.settings.dt
        self.substeps = self.settings.substeps
        self.control_period = self.settings.period
        self.chunk_steps = int(chunk_steps)
        check_law(self.law, params, self.control_period)
        self.structure_key = self.law.structure_key()
        self.layout: Layout = parameter_layout(self.law, params)
        self.model = CabModel(
            params, bump_stops=self.settings.bump_stops, parametric=self.parametric
        )
        self.cab_layout = self.model.cab_layout  # None: the cab compiled in
        self.cab_structure = structure_key(params)
        self.output_names = self.model.output_names
        # outputs that repeat a state (position, angles) are not recorded twice
        self.recorded_outputs = tuple(n for n in self.output_names if n not in STATES)
        self._recorded = [self.output_names.index(n) for n in self.recorded_outputs]
        self.n_states = 12 + 4 + 1 + self.law.n_states
        self.signal_names = tuple(self.law.signal_names)
        # one symbol for every function of a parametric engine (made here: threads may build
        # its functions at once)
        self._cab_symbol = ca.SX.sym("cab", self.cab_layout.size) if self.parametric else None
        self._step = None
        self._record_chunk = None
        self._metrics: dict[tuple[str, ...], tuple] = {}
        self._metric_steps: dict[tuple[str, ...], ca.Function] = {}
        self._lane_chunks: dict[tuple, tuple] = {}
        self._row_metrics: dict[tuple[str, ...], tuple] = {}
        self._final_output = None
        self._block_times: dict[int, np.ndarray] = {}
        self._buffers = threading.local()

    # ------------------------------------------------------------------- the law's inputs
    def parameter_vector(self, law: ControlLaw, params: CabParams | None = None) -> np.ndarray:
        """``law``'s parameters on ``params`` (default the engine's cab) packed for this
        engine (same structure and layout)."""
        if law.structure_key() != self.structure_key:
            raise TypeError(
                f"{describe(law)}: structure {law.structure_key()!r} differs from this "
                f"engine's {self.structure_key!r}"
            )
        values = law.parameters(self.params if params is None else params)
        layout = Layout.of(values, f"{describe(law)}: parameters()")
        if layout != self.layout:
            raise TypeError(
                f"{describe(law)}: parameters() has the layout {layout.entries}, this "
                f"structure's is {self.layout.entries}: one structure, one layout"
            )
        return self.layout.pack(values)  # the same layout, its slices made once

    def initial_state(
        self, x0: np.ndarray, law: ControlLaw, z0=None, params: CabParams | None = None
    ) -> np.ndarray:
        """``[x, k_z applied, time, law state]`` at t = 0, the damping from the law's
        :meth:`~controllers.ControlLaw.initial_damping`.

        ``x0`` (12) is taken as it is: the callers check it once against the cab's limits
        (:func:`initial_state`), and the step against the damping of a law that is not
        clipped to the semi-active range (:func:`cabctl.sim.step_limit.check_applied_damping`).
        """
        cab = self.params if params is None else params
        k0 = np.asarray(law.initial_damping(cab), dtype=float)
        if k0.shape != (4,) or not np.all(np.isfinite(k0)):
            raise TypeError(f"{describe(law)}: initial_damping() must give 4 finite values")
        return np.concatenate([x0, k0, [0.0], state_vector(law, cab, z0)]).astype(float)

    def cab_vector(self, params: CabParams | None = None) -> np.ndarray:
        """The cab input of a parametric engine's steps for ``params`` (default its own), of
        the engine's structure; an empty vector for a constant-folded engine, which takes
        only its own cab.

        Raises
        ------
        ParameterError
            ``params`` of another :func:`~cabctl.cab.vector.structure_key`, or another cab
            given to a constant-folded engine.
        """
        params = self.params if params is None else check_params(params)
        if not self.parametric:
            if params != self.params:
                raise ParameterError(
                    f"cab {params.name!r}: this engine has cab {self.params.name!r} compiled "
                    "in; build a parametric one (parametric=True) to run other designs"
                )
            return np.zeros(0)
        key = structure_key(params)
        if key != self.cab_structure:
            raise ParameterError(
                f"cab {params.name!r}: structure {key!r} differs from this engine's "
                f"{self.cab_structure!r} (spring kinds, anti-roll bars, rods): another library"
            )
        return cab_vector(params, self.cab_layout)

    # ---------------------------------------------------------------------- the step
    @property
    def chunk(self) -> ca.Function:
        """``chunk_steps`` control steps recording histories: (s, frames, law_params) ->
        (s, record); built, compiled and cached on first use."""
        if self._record_chunk is None:
            how = PARAMETRIC_RECORD_CHAIN if self.parametric else RECORD_CHAIN
            self._record_chunk = self._chain(self.step, *how, "cab_chunk")
        return self._record_chunk

    @property
    def step(self) -> ca.Function:
        """One control step, symbolic (uncompiled): (s, frames, law_params) -> (s_next, record),
        record columns ``[x; y (the :attr:`recorded_outputs`); signals; k]`` per sub-step;
        a parametric engine's takes the cab vector last."""
        if self._step is None:
            self._step = self._control_step()
        return self._step

    @property
    def compiled(self) -> bool:
        """Whether the history chunk runs as compiled C (False: CasADi's virtual machine)."""
        return self.chunk.is_a("External")

    def _integrate(self, s, frames, law_params, cab):
        """One control step on symbols: the law, then ``m`` RK4 sub-steps.

        ``s = [x (12), k_z applied (4), time (1), law state]``, ``cab`` the cab vector's
        symbols (a parametric engine) or None. Returns the next ``s`` and, per sub-step,
        ``(x, y, signals, k)`` at its start.
        """
        m, h = self.substeps, self.dt
        law = self.law
        x, k, time, z = s[:12], s[12:16], s[16], s[17:]
        wrench = ca.DM.zeros(6)
        extra = () if cab is None else (cab,)
        f0 = frames[:, 0]
        sensed = ca.vertsplit(self.model.sensors(x, k, f0, wrench, *extra), 4)
        sensors = Sensors(
            x=x,
            xdot=self.model.rhs(x, k, f0, wrench, *extra),
            frame=f0,
            k_applied=k,
            time=time,
            frame_acceleration=(frames[14::3, 1] - frames[14::3, 0]) * (2 / h),
            **dict(zip(SENSORS, sensed, strict=True)),
        )
        if cab is None:
            built = build_step(law, z, sensors, law_params, self.params, self.control_period)
        else:  # the law sees no cab numbers, the damping range comes from the cab vector
            built = build_step(
                law,
                z,
                sensors,
                law_params,
                self._seen_cab(cab),
                self.control_period,
                layout=self.layout,
            )
        target, signals = built.target, built.signals
        if not law.semi_active:
            k = target
        rhs, rhs_and_output = self.model.rhs, self.model.rhs_and_output
        samples = []
        for j in range(m):
            f0, f_half, f1 = frames[:, 2 * j], frames[:, 2 * j + 1], frames[:, 2 * j + 2]
            k1, y = rhs_and_output(x, k, f0, wrench, *extra)
            samples.append((x, y, signals, k))
            k2 = rhs(x + 0.5 * h * k1, k, f_half, wrench, *extra)
            k3 = rhs(x + 0.5 * h * k2, k, f_half, wrench, *extra)
            k4 = rhs(x + h * k3, k, f1, wrench, *extra)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            if law.semi_active:  # the valve moves; k_z is held over each 1 ms sub-step
                k = law.actuator.advance(k, target, h)
        return ca.vertcat(x, k, time + self.control_period, built.state_next), samples

    def _seen_cab(self, cab) -> DampingRangeCab:
        """What the law and the metrics of a parametric step see of the cab vector ``cab``:
        the damping range, the rest unreadable."""
        view = self.cab_layout.view(cab)
        return DampingRangeCab(view["damping_min"], view["damping_max"])

    def _symbols(self):
        """``(s, frames, law_params, cab)``: the step's inputs, ``cab`` None unless
        parametric (one symbol for every function of the engine, which the metrics' plan
        refers to)."""
        m = self.substeps
        cab = self._cab_symbol
        return (
            ca.SX.sym("s", self.n_states),
            ca.SX.sym("frames", 24, 2 * m + 1),
            ca.SX.sym("law_params", self.layout.size),
            cab,
        )

    def _cab_inputs(self, cab) -> tuple[list, list]:
        """The cab input and its name, as lists to append to a function's (none if None)."""
        return ([], []) if cab is None else ([cab], ["cab"])

    def _control_step(self) -> ca.Function:
        """(s, frames, law_params) -> (s_next, record), record columns
        ``[x; y (the :attr:`recorded_outputs`); signals; limit ratio; k]``: the limit ratio
        (:func:`cabctl.sim.divergence.limit_ratio`, > 1 beyond a limit) is what :meth:`_check` reads
        of a row, computed here while the row is in registers."""
        s, frames, law_params, cab = self._symbols()
        s_next, samples = self._integrate(s, frames, law_params, cab)
        kept, ratio = self._recorded, self._limit_ratio
        record = ca.horzcat(
            *(ca.vertcat(x, y[kept], sig, ratio(x, y, cab), k) for x, y, sig, k in samples)
        )
        extra, extra_names = self._cab_inputs(cab)
        return ca.Function(
            "cab_step",
            [s, frames, law_params, *extra],
            [s_next, record],
            ["s", "frames", "law_params", *extra_names],
            ["s_next", "record"],
            {"cse": True},
        )

    def _limit_ratio(self, x, y, cab=None):
        """:func:`cabctl.sim.divergence.limit_ratio` of the state ``x`` and the outputs ``y`` (the
        stroke bounds from the cab vector ``cab`` of a parametric step)."""
        strokes = [y[self.output_names.index(f"stroke_{m}")] for m in MOUNT_NAMES]
        if cab is None:
            return limit_ratio(x, strokes, self.params)
        view = self.cab_layout.view(cab)
        inverse = (view["inverse_stroke_max"], view["inverse_stroke_min"])
        return limit_ratio(x, strokes, self.params, inverse)

    @property
    def limit_column(self) -> int:
        """The record column of the limit ratio (:meth:`_control_step`)."""
        return 12 + len(self.recorded_outputs) + len(self.signal_names)

    # ------------------------------------------------------------------- metrics
    def metrics_plan(self, names) -> AccumulatorPlan:
        """The accumulators of the metrics ``names`` for this engine's cab and ``dt``."""
        # a parametric step's numbers are its inputs: the plan sees them as symbols
        cab = self._seen_cab(self._symbols()[3]) if self.parametric else self.params
        return AccumulatorPlan.of(names, Context(params=cab, dt=self.dt))

    def _sample(self, x, y, k) -> Sample:
        outputs = dict(zip(self.output_names, ca.vertsplit(y), strict=True))
        return Sample(x=x, outputs=outputs, k_z=k)

    def _accumulate(self, plan: AccumulatorPlan, acc, x, y, k, cab=None):
        """The accumulator vector after one sample: the plan's, then the guard slots."""
        n = plan.size
        guard = acc[n:]
        total = ca.sum1(ca.fabs(x))
        bad = guard[0] + ca.if_else(total <= 1e300, 0, 1)  # NaN and inf compare false
        sample = self._sample(x, y, k)
        ratio = self._limit_ratio(x, y, cab)
        peak = ca.if_else(ratio > guard[1], ratio, guard[1])
        return ca.vertcat(plan.update(acc[:n], sample), bad, peak)

    def _metrics_step(self, plan: AccumulatorPlan) -> ca.Function:
        """(s, acc, frames, active, law_params) -> (s_next, acc_next): the step accumulating the
        metrics of ``plan`` (and the guard slots, :data:`GUARD_SLOTS`) over the samples of
        the active steps instead of recording histories."""
        s, frames, law_params, cab = self._symbols()
        acc = ca.SX.sym("acc", plan.size + GUARD_SLOTS)
        active = ca.SX.sym("active")  # 1 for a real control step, 0 for padding
        s_next, samples = self._integrate(s, frames, law_params, cab)
        running = acc[: plan.size + 2]
        for x, y, _, k in samples:
            running = self._accumulate(plan, running, x, y, k, cab)
        held = ca.vertcat(s_next[:12], samples[-1][3])  # the end state, the last applied k_z
        acc_next = ca.if_else(active > 0.5, ca.vertcat(running, held), acc)
        extra, extra_names = self._cab_inputs(cab)
        return ca.Function(
            "cab_metrics_step",
            [s, acc, frames, active, law_params, *extra],
            [s_next, acc_next],
            ["s", "acc", "frames", "active", "law_params", *extra_names],
            ["s_next", "acc_next"],
            {"cse": True},
        )

    def metrics_chunk(self, names) -> tuple[AccumulatorPlan, ca.Function, ca.Function]:
        """``(plan, chunk, final)`` for the metrics ``names``: ``chunk_steps`` metrics steps,
        (s, acc, frames, active, law_params) -> (s, acc), compiled and cached like :attr:`chunk`,
        and ``final`` (acc, frame) -> acc, which adds the sample at the horizon's end (both
        with the cab vector as their last input, if parametric)."""
        built = self._metrics.get(metric_names(names))  # keyed by the plan's names
        if built is not None:
            return built
        plan = self.metrics_plan(names)
        if plan.names not in self._metrics:
            how = PARAMETRIC_METRICS_CHAIN if self.parametric else METRICS_CHAIN
            step = self._metric_steps[plan.names] = self._metrics_step(plan)
            chunk = self._chain(step, *how, "cab_metrics_chunk")
            acc = ca.SX.sym("acc", plan.size + GUARD_SLOTS)
            frame = ca.SX.sym("frame", 24)
            cab = self._symbols()[3]
            extra, _ = self._cab_inputs(cab)
            n = plan.size + 2
            x, k = acc[n : n + 12], acc[n + 12 :]
            y = self.model.output(x, k, frame, ca.DM.zeros(6), *extra)
            final = ca.Function(
                "cab_metrics_final",
                [acc, frame, *extra],
                [ca.vertcat(self._accumulate(plan, acc[:n], x, y, k, cab), acc[n:])],
            )
            self._metrics[plan.names] = (plan, chunk, final)
        return self._metrics[plan.names]

    def lane_chunk(self, names, lanes: int, shared_frames: bool = True, build: bool = True):
        """``(chunk, None)``: :meth:`metrics_chunk`'s chunk for ``lanes`` runs per call
        (:func:`cabctl.sim.lanes.compiled_lanes`), built from the same step, its inputs and
        outputs in struct-of-arrays layout -- ``s (lanes, n_states)``, ``acc (lanes,
        n_acc)``, ``frames`` as :meth:`metrics_chunk`'s if ``shared_frames`` (every lane
        reads the same), else ``(lanes, 24 (2 m + 1) chunk_steps)``, ``active`` as
        :meth:`metrics_chunk`'s, ``law_params (lanes, size)`` and, if parametric, ``cab
        (lanes, size)``; a lane that goes non-finite or past a limit is masked with its
        accumulators flagged (their non-finite count or limit ratio). ``(None, why)``
        where it cannot be built (fewer than 2 lanes, no C compiler, the virtual machine
        asked for, a failed build): the caller then runs one run at a time. ``build=False``:
        loaded only where the disk cache holds it (else ``why`` is
        :data:`cabctl.sim.library_cache.NOT_CACHED`, and a later call may build it)."""
        plan, _, _ = self.metrics_chunk(names)
        key = (plan.names, int(lanes), bool(shared_frames))
        if build and self._lane_chunks.get(key, (None, None))[1] == NOT_CACHED:
            del self._lane_chunks[key]
        if key not in self._lane_chunks:
            if not self.settings.compiled:
                self._lane_chunks[key] = (None, "the virtual machine asked for (compiled=False)")
            else:
                carried, _ = PARAMETRIC_METRICS_CHAIN if self.parametric else METRICS_CHAIN
                shared = (2, 3) if shared_frames else (3,)
                name = f"cab_metrics_lanes{lanes}" + ("_shared" if shared_frames else "")
                self._lane_chunks[key] = compiled_lanes(
                    self._metric_steps[plan.names],
                    self.chunk_steps,
                    int(lanes),
                    carried,
                    per_step=(2, 3),
                    shared=shared,
                    mask=(0, 1, plan.size, plan.size + 1),
                    name=name,
                    build=build,
                )
        return self._lane_chunks[key]

    def _chain(self, step: ca.Function, carried, constant, name: str) -> ca.Function:
        """``chunk_steps`` of ``step`` in one function (:func:`cabctl.sim.codegen.chain`):
        compiled as a C loop, or for CasADi's virtual machine."""
        make = compiled_chain if self.settings.compiled else chain
        return make(step, self.chunk_steps, carried, constant, name)

    # ---------------------------------------------------------------------- running
    def padded(self, n_control: int) -> int:
        """Control steps rounded up to whole chunks."""
        return -(-n_control // self.chunk_steps) * self.chunk_steps

    def block_times(self, n_control: int) -> np.ndarray:
        """Times of the rows of the chunk input: per control step its 2 m + 1 RK4 stage
        times (the half-step grid, both ends included), for ``n_control`` steps padded to
        whole chunks by holding the final time [s]."""
        times = self._block_times.get(n_control)
        if times is None:  # cached (read-only) for the few horizons in use
            m = self.substeps
            steps = np.arange(self.padded(n_control))
            half = (2 * m * steps)[:, None] + np.arange(2 * m + 1)[None, :]
            times = np.minimum(half.ravel(), 2 * m * n_control) * (self.dt / 2)
            times.setflags(write=False)
            if len(self._block_times) >= 4:
                self._block_times = {}  # replaced, not emptied: safe for other threads
            self._block_times[n_control] = times
        return times

    def control_steps(self, t_end: float) -> int:
        """Control steps of a run of ``t_end`` [s]: rounded up, at least one."""
        return max(1, math.ceil(t_end / self.control_period - 1e-9))

    def recorded_rows(self, n_control: int, record_every: int = 1) -> int:
        """Rows of a run's record: every ``record_every``-th integration step from 0, and
        the final point."""
        n = n_control * self.substeps
        return n // record_every + 1 + (1 if n % record_every else 0)

    def record_bytes(self, n_control: int, record_every: int = 1) -> int:
        """What :meth:`run` allocates for its record and frame inputs [bytes]."""
        n_rec = self.limit_column + 1 + 4  # ..., signals, limit ratio, k_z
        if record_every == 1:  # written in place, whole chunks
            rows = self.padded(n_control) * self.substeps + 1
        else:  # the kept rows, plus one chunk's buffer
            rows = self.recorded_rows(n_control, record_every) + self.chunk_steps * self.substeps
        return 8 * rows * (n_rec + 24)

    def run(
        self,
        s0: np.ndarray,
        excitation,
        law_params,
        n_control: int,
        record_every: int = 1,
        plan: AccumulatorPlan | None = None,
        params: CabParams | None = None,
        progress=None,
    ):
        """Integrate ``n_control`` control steps under ``excitation`` from the augmented
        state ``s0`` (:meth:`initial_state`).

        The frame motion is sampled at :meth:`block_times`, :data:`SAMPLED_CHUNKS` chunks
        at a time (:func:`chunk_sampler`), so a long run's inputs stay bounded.

        Returns ``(record, frame, accumulated)``. ``record`` has one row per kept sub-step
        (every ``record_every``-th, from 0), at its start -- the state, the
        :attr:`recorded_outputs`, the law's signals, the applied k_z -- and a last row at
        the final time with the final state, its outputs and the last applied k_z and
        signals; ``frame`` has the frame inputs at the same times. With ``record_every``
        1 every sub-step is kept and the chunks write into the record in place; otherwise
        each chunk is recorded into a buffer and thinned, so memory follows the kept rows.
        ``accumulated``: with a ``plan`` (:mod:`cabctl.sim.metrics`), its accumulators over
        every sub-step and the final point (full resolution, whatever is kept), else None.
        ``params``: the cab to run, default the engine's; another one (of the same
        structure) only on a parametric engine (:meth:`cab_vector`). ``progress``: called
        as ``progress(chunks_done, chunks)`` after each chunk, if given.
        """
        design = self.params if params is None else params
        cab = self.cab_vector(design)
        m, n_chunk = self.substeps, self.chunk_steps
        r = int(record_every)
        n = n_control * m
        n_pad = self.padded(n_control)
        width, rows = (2 * m + 1) * n_chunk, m * n_chunk
        frames_of = chunk_sampler(
            excitation, self.block_times(n_control), width, design, self._sample_buffer()
        )
        s_in = np.array(s0, dtype=float)
        s_out = np.empty_like(s_in)
        law_params = np.ascontiguousarray(law_params, dtype=float)
        n_rec = self.chunk.size_out(1)[0]
        n_y = len(self.recorded_outputs)
        if r == 1:
            record = np.empty((n_pad * m + 1, n_rec))  # whole chunks, + 1: the final point
            frame = np.empty((n_pad * m + 1, 24))
        else:
            kept = self.recorded_rows(n_control, r)
            record, frame = np.empty((kept, n_rec)), np.empty((kept, 24))
            chunk_record, chunk_frame = np.empty((rows, n_rec)), np.empty((rows, 24))
        accumulate = None if plan is None else self._row_accumulator(plan)
        acc = None if plan is None else np.zeros(plan.size)
        buf, evaluate = self.chunk.buffer()
        buf.set_arg(2, memoryview(law_params))
        if self.parametric:
            buf.set_arg(3, memoryview(cab))
        buf.set_res(0, memoryview(s_out))
        last_row, final_frame = None, None
        for c in range(n_pad // n_chunk):
            start = c * rows
            target = record[start : start + rows] if r == 1 else chunk_record
            frames = frames_of(c)
            buf.set_arg(0, memoryview(s_in))
            buf.set_arg(1, memoryview(frames))
            buf.set_res(1, memoryview(target))
            evaluate()
            # only the horizon counts: the padding after it may do as it likes
            end = min(start + rows, n) - start  # rows of this chunk inside the horizon
            final = s_out[:12] if end == rows else target[end, :12]
            self._check(target[:end], final, start=start, params=design)
            s_in[:] = s_out
            # the frame at the sub-step starts: every other row of each step's block
            per_step = frames.reshape(n_chunk, 2 * m + 1, 24)
            at_starts = frame[start : start + rows] if r == 1 else chunk_frame
            at_starts.reshape(n_chunk, m, 24)[:] = per_step[:, : 2 * m : 2]
            last = n_control - 1 - c * n_chunk  # the horizon's last step, if in this chunk
            if 0 <= last < n_chunk:
                final_frame = per_step[last, -1].copy()  # at its end time
                last_row = target[end - 1].copy()
                if end < rows:  # the final state is the first padded step's start
                    s_final = target[end, :12].copy()
            if r > 1:
                first = (-start) % r  # the first kept row of this chunk
                kept_here = range(first, end, r)
                dest = (start + first) // r
                record[dest : dest + len(kept_here)] = chunk_record[first:end:r]
                frame[dest : dest + len(kept_here)] = chunk_frame[first:end:r]
            if accumulate is not None:
                acc = accumulate(acc, target, end)
            if progress is not None:
                progress(c + 1, n_pad // n_chunk)
        final_row, final_frame_row = (
            record[-1] if r > 1 else record[n],
            frame[-1] if r > 1 else frame[n],
        )
        final_row[:12] = s_out[:12] if n_pad == n_control else s_final
        final_frame_row[:] = final_frame
        # the final point's control step never ran: it holds the last applied k_z and signals
        final_row[12 + n_y :] = last_row[12 + n_y :]
        self._final_outputs(final_row, final_frame_row, cab)  # its outputs and limit ratio
        self._check(final_row[None, :], final_row[:12], start=n, params=design)  # its limits
        if accumulate is not None:
            acc = accumulate(acc, final_row[None, :], 1)
        if r == 1:
            record, frame = record[: n + 1], frame[: n + 1]
        return record, frame, acc

    def _row_accumulator(self, plan: AccumulatorPlan):
        """``accumulate(acc, rows, n_active)``: ``plan``'s accumulators over the first
        ``n_active`` of up to one chunk of record ``rows`` (compiled, cached)."""
        if plan.names not in self._row_metrics:
            n_y = len(self.recorded_outputs)
            acc = ca.SX.sym("acc", plan.size)
            row = ca.SX.sym("row", self.chunk.size_out(1)[0])
            active = ca.SX.sym("active")
            x, y, k = row[:12], row[12 : 12 + n_y], row[row.numel() - 4 :]
            outputs = {
                name: x[STATES.index(name)]
                if name in STATES
                else y[self.recorded_outputs.index(name)]
                for name in self.output_names
            }
            update = plan.update(acc, Sample(x=x, outputs=outputs, k_z=k))
            one = ca.Function(
                "cab_row_metrics", [acc, row, active], [ca.if_else(active > 0.5, update, acc)]
            )
            rows = self.chunk_steps * self.substeps
            self._row_metrics[plan.names] = (
                one,
                (compiled_chain if self.settings.compiled else chain)(
                    one, rows, {0: 0}, (), "cab_row_metrics_chunk"
                ),
            )
        one, chunk = self._row_metrics[plan.names]
        rows = chunk.size_in(1)[1]
        active = np.zeros(rows)

        def accumulate(acc: np.ndarray, record_rows: np.ndarray, n_active: int) -> np.ndarray:
            if len(record_rows) < rows:  # the final point: one row
                return np.asarray(one(acc, record_rows[0], 1.0)).ravel()
            active[:] = np.arange(rows) < n_active
            out = np.empty_like(acc)
            buf, evaluate = chunk.buffer()
            for i, array in enumerate((acc, np.ascontiguousarray(record_rows), active)):
                buf.set_arg(i, memoryview(array))
            buf.set_res(0, memoryview(out))
            evaluate()
            return out

        return accumulate

    def _sample_buffer(self) -> np.ndarray:
        """This thread's buffer for a block of sampled inputs (kept between runs)."""
        rows = SAMPLED_CHUNKS * (2 * self.substeps + 1) * self.chunk_steps
        buffer = getattr(self._buffers, "samples", None)
        if buffer is None or len(buffer) != rows:
            buffer = self._buffers.samples = np.empty((rows, 24))
        return buffer

    def _lane_frames(self, lanes: int) -> LaneFrames:
        """This thread's :class:`LaneFrames` for ``lanes`` lanes (kept between batches)."""
        rows = SAMPLED_CHUNKS * (2 * self.substeps + 1) * self.chunk_steps
        frames = getattr(self._buffers, "lanes", None)
        if frames is None or frames.buffer.shape != (rows, 24, lanes):
            frames = self._buffers.lanes = LaneFrames(rows, lanes)
        return frames

    def _final_outputs(self, row: np.ndarray, frame: np.ndarray, cab: np.ndarray) -> None:
        """Fill the outputs and the limit ratio of a record ``row`` from its state and k_z
        (in place); ``cab`` the cab vector (:meth:`cab_vector`)."""
        if self._final_output is None:
            x, k, f = self.model.x_sym, self.model.k_sym, self.model.frame_sym
            cab_sym = self._symbols()[3]
            extra, _ = self._cab_inputs(cab_sym)
            y = self.model.output(x, k, f, ca.DM.zeros(6), *extra)
            ratio = self._limit_ratio(x, y, cab_sym)
            self._final_output = ca.Function(
                "cab_final_output", [x, k, f, *extra], [y[self._recorded], ratio]
            )
        buf, evaluate = self._final_output.buffer()  # one per call: threads may share self
        n_y, col = len(self.recorded_outputs), self.limit_column
        arrays = (row[:12], row[-4:], frame, *((cab,) if self.parametric else ()))
        for i, array in enumerate(arrays):
            buf.set_arg(i, memoryview(array))
        buf.set_res(0, memoryview(row[12 : 12 + n_y]))
        buf.set_res(1, memoryview(row[col : col + 1]))
        evaluate()

    def _check(self, rows: np.ndarray, final: np.ndarray, start: int, params=None) -> None:
        """Raise SimulationError at the first recorded row beyond the cab's limits
        (:func:`cabctl.sim.divergence.divergence`: non-finite, roll or pitch, a rate, a strut
        through the frame, a stroke beyond the mount's travel), naming time, state, limit.

        ``rows`` are a chunk's recorded rows, ``final`` its end state, ``start`` the first
        row's step. The fast path reads one column, the limit ratio the step recorded
        (:meth:`_control_step`) -- the rows come from memory, not the cache, so it costs
        what reading the pitch did -- and the finite ``final`` (a NaN, which compares
        false, never leaves the state once there); the exact scan runs only past it.
        Rows of the states alone (12 columns) get :class:`cabctl.sim.divergence.RowScan`.
        ``params``: the cab run (default the engine's).
        """
        params = self.params if params is None else params
        if rows.shape[1] <= self.limit_column:  # the states alone
            scan = RowScan(params, None, len(rows))
            violation = divergence(rows, final, params, None, scan)
        elif np.isfinite(final).all() and rows[:, self.limit_column].max() <= 1.0:
            return
        else:
            strokes_at = 12 + self.recorded_outputs.index(f"stroke_{MOUNT_NAMES[0]}")
            violation = divergence(rows, final, params, strokes_at)
        if violation is not None:
            t = (start + violation.row) * self.dt  # row j holds the state at step start + j
            raise SimulationError(violation.message(t))


_ENGINES: dict[tuple, Engine] = {}
_ENGINES_LOCK = threading.Lock()


def get_engine(
    params: CabParams,
    law: ControlLaw | None = None,
    settings: RunSettings | None = None,
    parametric: bool = False,
) -> Engine:
    """An :class:`Engine`, reused within the process for the same compiled structure (the
    law's numeric parameters are inputs and may differ; with ``parametric``, the cab's
    too: one engine for every cab of ``params``'s :func:`~cabctl.cab.vector.structure_key`,
    built on the first); a new structure's law is checked (:func:`controllers.check_law`)
    when its engine is built."""
    law = as_law(law)
    settings = RunSettings.resolve(settings)
    parametric = check_flag("parametric", parametric)
    cab = ("parametric", structure_key(params)) if parametric else params
    key = (cab, law.structure_key(), settings)
    with _ENGINES_LOCK:
        engine = _ENGINES.get(key)
    if engine is None:
        engine = Engine(params, law, settings, parametric=parametric)
        with _ENGINES_LOCK:
            if len(_ENGINES) >= 16:
                _ENGINES.pop(next(iter(_ENGINES)))
            engine = _ENGINES.setdefault(key, engine)
    return engine


def initial_state(x0, params: CabParams | None = None) -> np.ndarray:
    """The cab's initial state (12, :data:`cabctl.core.signals.STATES`) from None (the static
    equilibrium), a ``{name: value}`` mapping or 12 numbers (a 1-D sequence), checked
    against ``params``'s limits (:func:`cabctl.cab.state_limits.check_initial_state`) if given.

    Raises
    ------
    TypeError
        ``x0`` is not a mapping nor a 1-D sequence of numbers (a 2-D array is not
        flattened), or a value is not a number.
    ParameterError
        An unknown state name, not 12 numbers, a non-finite value, or beyond the limits.
    """
    expected = f"a mapping {{name: value}} or 12 numbers ({', '.join(STATES)})"
    if x0 is None:
        state = np.zeros(12)
    elif isinstance(x0, Mapping):
        state = np.zeros(12)
        for name, value in x0.items():
            if name not in STATES:
                raise ParameterError(f"x0: unknown state {name!r}; states are {', '.join(STATES)}")
            if isinstance(value, bool) or not isinstance(value, numbers.Real):
                raise TypeError(f"x0.{name} = {value!r}: expected a number [{STATE_UNIT[name]}]")
            state[STATES.index(name)] = check_number(f"x0.{name}", value, STATE_UNIT[name])
    else:
        if isinstance(x0, str | bytes):
            raise TypeError(f"x0 = {x0!r}: expected {expected}")
        try:
            array = np.asarray(x0)
        except (TypeError, ValueError):
            raise TypeError(f"x0 = {x0!r}: expected {expected}") from None
        if array.dtype.kind not in "iuf" or array.ndim == 0:
            raise TypeError(f"x0 = {x0!r}: expected {expected}")
        if array.ndim != 1:
            raise TypeError(
                f"x0: a {array.ndim}-D array of shape {array.shape}; expected {expected} "
                "(not flattened: which entry is which would be a guess)"
            )
        if array.shape != (12,):
            raise ParameterError(f"x0: expected 12 numbers ({', '.join(STATES)}), got {array.size}")
        state = array.astype(float)
        for j, name in enumerate(STATES):
            check_number(f"x0.{name}", state[j], STATE_UNIT[name])  # finite
    if params is not None:
        check_initial_state(state, params)
    return state


# ----------------------------------------------------------------------- frame sampling
def chunk_sampler(excitation, times: np.ndarray, width: int, params: CabParams, buffer=None):
    """``frames_of(c)``: the frame inputs at ``times[c width : (c + 1) width]``, (width, 24).

    A :class:`cabctl.excitation.Excitation` is fixed for the horizon first
    (:meth:`~cabctl.excitation.Excitation.for_horizon`: a road of horizon-dependent length
    stays one road), then sampled :data:`SAMPLED_CHUNKS` chunks at a time, so the inputs of
    a long run never take more memory than that; any other object with
    ``sample(t, params)`` is sampled over the whole horizon at once and cut, since its
    samples may depend on the span asked for. Call with ``c`` in increasing order.
    ``buffer``, a (SAMPLED_CHUNKS width, 24) array, is reused for the blocks instead of
    allocating one per block (a fresh multi-megabyte array per call costs page faults).
    """
    if excitation is None:
        still = np.zeros((width, 24))
        return lambda c: still
    if not isinstance(excitation, Excitation):
        return cut(sample_frame(excitation, times, params), width)
    source = excitation.for_horizon(float(times.max()), params)

    def sample(start: int, t: np.ndarray) -> np.ndarray:
        return source.inputs(t, params, out=None if buffer is None else buffer[: len(t)])

    return block_sampler(times, width, 1, sample)


def block_sampler(times: np.ndarray, width: int, rows: int, sample):
    """``frames_of(c)``: chunk ``c`` of blocks of :data:`SAMPLED_CHUNKS` chunks, each block
    made by ``sample(start, t)`` (its first index into ``times`` and its times; ``rows``
    rows per time) when a chunk of it is first asked for; only the last block is held."""
    span = SAMPLED_CHUNKS * width
    held: dict[int, np.ndarray] = {}  # the block of chunks sampled last

    def frames_of(c: int) -> np.ndarray:
        block, first = divmod(c * width, span)
        if block not in held:
            held.clear()
            start = block * span
            held[block] = sample(start, times[start : start + span])
        return held[block][first * rows : (first + width) * rows]

    return frames_of


class LaneFrames:
    """A thread's buffer of frame inputs for runs in lanes (:func:`lane_sampler`): a block
    of :data:`SAMPLED_CHUNKS` chunks, ``(rows, 24, lanes)`` -- input ``j`` of lane ``l`` at
    ``[row, j, l]``, so a chunk of it is the ``(24 width, lanes)`` struct-of-arrays input of
    a lane chunk as it stands -- and which lanes hold zeros outside their vertical
    columns (a road writes only those). Made zero, so a spare lane always reads finite
    numbers."""

    def __init__(self, rows: int, lanes: int):
        self.buffer = np.zeros((rows, 24, lanes))
        self.clean = [True] * lanes


def lane_sampler(excitations, times: np.ndarray, width: int, cabs, frames: LaneFrames, scratch):
    """``frames_of(c)``: chunk ``c`` of the frame inputs of ``len(excitations)`` runs in the
    lanes of ``frames`` (run ``l`` in lane ``l``, under ``cabs[l]``), ``(24 width, lanes)``,
    C-contiguous, a view of ``frames.buffer``: sampled straight into the lane layout.

    Roads of one :func:`cabctl.excitation.road.lane_key` are sampled together, one look-up
    of their stacked interpolants for all their lanes (:class:`~cabctl.excitation.road.RoadLanes`);
    any other :class:`~cabctl.excitation.Excitation` is sampled as :func:`chunk_sampler`
    samples it, into ``scratch`` (a ``(rows, 24)`` array), then put in its lane; another
    object is sampled over the whole horizon first, as there. Every lane gets the inputs
    :func:`chunk_sampler` gives its run, bit for bit; an array in ``excitations`` is a
    run's inputs sampled for the whole horizon already. Spare lanes are not written. Call
    with ``c`` in increasing order.
    """
    # loaded lazily: the road module only where runs in lanes sample their own motion
    from cabctl.excitation.road import RoadLanes, lane_key

    t_max = float(times.max())
    sources = [
        e.for_horizon(t_max, cab) if isinstance(e, Excitation) else e
        for e, cab in zip(excitations, cabs, strict=True)
    ]
    together: dict = {}
    for lane, (source, cab) in enumerate(zip(sources, cabs, strict=True)):
        key = lane_key(source, cab)
        if key is not None:
            together.setdefault(key, []).append(lane)
    roads = []
    for lanes in together.values():
        for lane in lanes:
            if not frames.clean[lane]:
                frames.buffer[:, :, lane] = 0.0
                frames.clean[lane] = True
        run = range(lanes[0], lanes[0] + len(lanes))
        where = slice(run.start, run.stop) if lanes == list(run) else lanes
        roads.append((RoadLanes([sources[lane] for lane in lanes], cabs[lanes[0]]), where))
    alone = [lane for lane in range(len(sources)) if not any(lane in g for g in together.values())]
    whole = {}
    for lane in alone:
        frames.clean[lane] = False
        if isinstance(sources[lane], np.ndarray):
            whole[lane] = sources[lane]
        elif sources[lane] is not None and not isinstance(sources[lane], Excitation):
            whole[lane] = sample_frame(sources[lane], times, cabs[lane])
    n_lanes = frames.buffer.shape[2]

    def sample(start: int, t: np.ndarray) -> np.ndarray:
        out = frames.buffer[: len(t)]
        for road_lanes, where in roads:
            road_lanes.write(t, out, where)
        for lane in alone:
            source = sources[lane]
            if source is None:
                out[:, :, lane] = 0.0
            elif lane in whole:
                out[:, :, lane] = whole[lane][start : start + len(t)]
            else:
                out[:, :, lane] = source.inputs(t, cabs[lane], out=scratch[: len(t)])
        return out.reshape(len(t) * 24, n_lanes)

    return block_sampler(times, width, 24, sample)


def cut(frames: np.ndarray, width: int):
    """``frames_of(c)``: chunk ``c`` of frame inputs sampled for the whole horizon."""
    return lambda c: frames[c * width : (c + 1) * width]


def sample_frame(excitation, t: np.ndarray, params: CabParams) -> np.ndarray:
    """Frame motion at times ``t`` as the model's 24 inputs, shape (len(t), 24)."""
    if excitation is None:
        return np.zeros((len(t), 24))
    if hasattr(excitation, "inputs"):  # the excitations of cabctl.excitation: no 3-D detour
        return excitation.inputs(t, params)
    motion = excitation.sample(t, params)
    disp = np.asarray(motion.displacement, float).reshape(len(t), 12)
    vel = np.asarray(motion.velocity, float).reshape(len(t), 12)
    return np.hstack([disp, vel])


__all__ = [
    "CHUNK_STEPS",
    "SAMPLED_CHUNKS",
    "Engine",
    "LaneFrames",
    "as_excitation",
    "as_law",
    "chunk_sampler",
    "get_engine",
    "initial_state",
    "lane_sampler",
    "sample_frame",
]
