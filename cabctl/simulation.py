"""Closed-loop simulation: controller and RK4 fused into one compiled CasADi step.

One *control step* (``control_period``, default 5 ms) is a single symbolic function: the
controller maps the measured state and frame motion to ``k_z`` per mount, then ``m`` RK4
sub-steps of ``dt`` (default 1 ms) integrate the cab with the frame motion sampled at every
RK4 stage time (the half-step grid), recording the state, the named outputs and the applied
``k_z`` after every sub-step. ``chunk_steps`` control steps are chained into one function,
compiled with the system C compiler as a C loop over the step and cached on disk
(:func:`cabctl.compile.compiled_chain`); the horizon is a handful of calls of that
function, with no Python in the time loop.

Controllers written with CasADi operations fuse into the step; the protocol is documented in
:mod:`controllers.base`. Semi-active commands pass through the damper actuator (bounds, valve
lag, rate limit) sub-step by sub-step; the law's reported signals are recorded with the
states.
"""

from __future__ import annotations

import math
import threading
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from cabctl.compile import chain, compiled_chain
from cabctl.errors import ParameterError, check_number
from cabctl.excitation import Excitation
from cabctl.model import PITCH_LIMIT, CabModel
from cabctl.params import MOUNT_NAMES, CabParams
from cabctl.signals import SENSORS, STATES
from controllers.base import DamperActuator, Passive, Sensors, Step

#: Default integration step [s].
DEFAULT_DT = 1e-3
#: Default control period [s].
DEFAULT_CONTROL_PERIOD = 5e-3
#: Control steps per compiled call.
CHUNK_STEPS = 200
#: Chunks of frame inputs sampled in one go (10 s at the defaults): one sampling call
#: instead of ten, while a long run's inputs stay bounded.
SAMPLED_CHUNKS = 10


#: How a chunk chains its steps (:func:`cabctl.compile.chain`): ``(carried, constant)``.
#: The history step (s, frames, theta): s carried, theta constant, frames per step.
RECORD_CHAIN = ({0: 0}, (2,))
#: The metrics step (s, acc, frames, active, theta): s and acc carried, theta constant.
METRICS_CHAIN = ({0: 0, 1: 1}, (4,))

#: Per-run metrics of :func:`sweep`, as in :meth:`SimulationResult.summary`.
SWEEP_METRICS = (
    "peak_roll_rad",
    "peak_pitch_rad",
    "peak_yaw_rad",
    "max_mount_stroke_m",
    "seat_rms_x_m_s2",
    "seat_rms_y_m_s2",
    "seat_rms_z_m_s2",
)
#: What the metrics step accumulates: 4 running peaks, 3 sums of squares.
_ACCUMULATORS = (*SWEEP_METRICS[:4], "sum_sq_seat_x", "sum_sq_seat_y", "sum_sq_seat_z")


class SimulationError(RuntimeError):
    """A simulation diverged; the message names the time and the state."""


@dataclass(frozen=True)
class SimulationResult:
    """Time histories of one simulation.

    Attributes
    ----------
    t : ndarray, shape (n,)
        Time [s], every integration step from 0.
    x : ndarray, shape (n, 12)
        States in the order of :data:`cabctl.model.STATES`.
    k_z : ndarray, shape (n, 4)
        Applied damping coefficient per mount [N s/m].
    outputs : dict
        Named outputs of :class:`cabctl.model.CabModel` (angles [rad], accelerations
        [m/s^2, rad/s^2], seat accelerations in the body frame, strokes [m], mount forces
        [N], damper power [W]), each shape (n,).
    frame : ndarray, shape (n, 24)
        Frame displacement and velocity inputs at the same times.
    signals : dict
        The controller's reported signals (its ``signal_names``), each shape (n,); held over
        each control period.
    info : dict
        How the run was made (dt, control period, controller, compiled or not).
    """

    t: np.ndarray
    x: np.ndarray
    k_z: np.ndarray
    outputs: dict[str, np.ndarray]
    frame: np.ndarray
    signals: dict[str, np.ndarray] = field(default_factory=dict)
    info: dict = field(default_factory=dict)

    def state(self, name: str) -> np.ndarray:
        """One state's history, by name (``"theta"``, ``"v_z"``, ...)."""
        return self.x[:, STATES.index(name)]

    def summary(self) -> dict[str, float]:
        """Peak angles [rad], peak stroke [m], seat acceleration RMS [m/s^2] (unweighted)."""
        o = self.outputs
        strokes = np.column_stack([o[f"stroke_{m}"] for m in MOUNT_NAMES])
        seat = np.column_stack([o[f"seat_acceleration_{a}"] for a in "xyz"])
        rms = np.sqrt(np.mean(seat**2, axis=0))
        return {
            "t_end_s": float(self.t[-1]),
            "peak_roll_rad": float(np.abs(o["theta"]).max()),
            "peak_pitch_rad": float(np.abs(o["psi"]).max()),
            "peak_yaw_rad": float(np.abs(o["phi"]).max()),
            "max_mount_stroke_m": float(np.abs(strokes).max()),
            "seat_rms_x_m_s2": float(rms[0]),
            "seat_rms_y_m_s2": float(rms[1]),
            "seat_rms_z_m_s2": float(rms[2]),
        }

    def to_pandas(self):
        """All histories as a ``pandas.DataFrame`` indexed by time [s] (needs pandas)."""
        try:
            import pandas as pd
        except ImportError as exc:  # pragma: no cover - pandas is in the test extra
            raise ImportError("to_pandas() needs pandas: pip install pandas") from exc
        data = {name: self.x[:, i] for i, name in enumerate(STATES)}
        data.update({f"k_z_{m}": self.k_z[:, i] for i, m in enumerate(MOUNT_NAMES)})
        data.update({k: v for k, v in self.outputs.items() if k not in data})
        return pd.DataFrame(data, index=pd.Index(self.t, name="t"))

    def save(self, path) -> None:
        """Write the histories to ``.npz`` or ``.csv`` (chosen by the suffix)."""
        from pathlib import Path

        path = Path(path)
        columns = {"t": self.t}
        columns.update({name: self.x[:, i] for i, name in enumerate(STATES)})
        columns.update({f"k_z_{m}": self.k_z[:, i] for i, m in enumerate(MOUNT_NAMES)})
        columns.update({k: v for k, v in self.outputs.items() if k not in columns})
        if path.suffix == ".npz":
            np.savez_compressed(path, **columns)
        elif path.suffix == ".csv":
            header = ",".join(columns)
            np.savetxt(
                path,
                np.column_stack(list(columns.values())),
                delimiter=",",
                header=header,
                comments="",
                fmt="%.9g",
            )
        else:
            raise ParameterError(f"path = {str(path)!r}: use a .npz or .csv file")

    def plot(self):
        """Angles, strokes, seat accelerations and k_z over time."""
        from cabctl.plotting import new_figure

        fig = new_figure(11.0, 9.0)
        ax = fig.subplots(4, 1, sharex=True)
        for name, label in (("theta", "roll θ"), ("psi", "pitch ψ"), ("phi", "yaw φ")):
            ax[0].plot(self.t, np.degrees(self.outputs[name]), label=label)
        ax[0].set_ylabel("angle [deg]")
        for m in MOUNT_NAMES:
            ax[1].plot(self.t, 1e3 * self.outputs[f"stroke_{m}"], label=m.replace("_", " "))
        ax[1].set_ylabel("mount stroke [mm]")
        for a in "xyz":
            ax[2].plot(self.t, self.outputs[f"seat_acceleration_{a}"], label=f"seat {a}", lw=0.8)
        ax[2].set_ylabel("seat acceleration [m/s²]")
        for i, m in enumerate(MOUNT_NAMES):
            ax[3].plot(self.t, self.k_z[:, i] / 1e3, label=m.replace("_", " "))
        ax[3].set_ylabel("k_z [kN s/m]")
        ax[3].set_xlabel("time [s]")
        for a in ax:
            a.grid(True, alpha=0.3)
            a.legend(fontsize=8, loc="upper right", ncols=4)
        fig.suptitle(f"Simulation ({self.info.get('controller', 'passive')})")
        return fig


class Engine:
    """The compiled closed loop of one cab, controller structure and time grid.

    Parameters
    ----------
    params : CabParams
        The cab.
    controller : object, optional
        A controller (module docstring); default :class:`Passive`.
    dt : float
        RK4 step [s].
    control_period : float
        Controller period [s], a whole multiple of ``dt``.
    bump_stops : bool
        Model the end stops.
    compile : bool
        Compile to C (default); False evaluates in CasADi's virtual machine.
    """

    def __init__(
        self,
        params: CabParams,
        controller=None,
        dt: float = DEFAULT_DT,
        control_period: float = DEFAULT_CONTROL_PERIOD,
        bump_stops: bool = True,
        compile: bool = True,
        chunk_steps: int = CHUNK_STEPS,
    ):
        self.params = params
        self.controller = Passive() if controller is None else controller
        self.dt = check_number("dt", dt, "s", positive=True)
        period = check_number("control_period", control_period, "s", positive=True)
        ratio = period / self.dt
        if abs(ratio - round(ratio)) > 1e-9 * ratio or round(ratio) < 1:
            raise ParameterError(
                f"control_period = {period:g} [s]: must be a whole multiple of dt = {dt:g} [s]"
            )
        self.substeps = round(ratio)
        self.control_period = self.substeps * self.dt
        self.chunk_steps = int(chunk_steps)
        self.model = CabModel(params, bump_stops=bump_stops)
        self.output_names = self.model.output_names
        # outputs that repeat a state (position, angles) are not recorded twice
        self.recorded_outputs = tuple(n for n in self.output_names if n not in STATES)
        self._recorded = [self.output_names.index(n) for n in self.recorded_outputs]
        self.n_states = 12 + 4 + 1 + int(self.controller.n_states)
        self.signal_names = tuple(self.controller.signal_names)
        self._compile = compile
        self._step = None
        self._record_chunk = None
        self._metrics_chunk = None
        self._final_output = None
        self._block_times: dict[int, np.ndarray] = {}
        self._buffers = threading.local()

    @property
    def chunk(self) -> ca.Function:
        """``chunk_steps`` control steps recording histories: (s, frames, theta) ->
        (s, record); built, compiled and cached on first use."""
        if self._record_chunk is None:
            self._record_chunk = self._chain(self.step, *RECORD_CHAIN, "cab_chunk")
        return self._record_chunk

    @property
    def step(self) -> ca.Function:
        """One control step, symbolic (uncompiled): (s, frames, theta) -> (s_next, record),
        record columns ``[x; y (the :attr:`recorded_outputs`); signals; k]`` per sub-step."""
        if self._step is None:
            self._step = self._control_step()
        return self._step

    @property
    def compiled(self) -> bool:
        """Whether the history chunk runs as compiled C (False: CasADi's virtual machine)."""
        return self.chunk.is_a("External")

    # ---------------------------------------------------------------------- the step
    def _integrate(self, s, frames, theta):
        """One control step on symbols: controller, then ``m`` RK4 sub-steps.

        ``s = [x (12), k_z applied (4), time (1), controller state]``. Returns the next
        ``s`` and, per sub-step, ``(x, y, signals, k)`` at its start.
        """
        m, h = self.substeps, self.dt
        ctrl = self.controller
        x, k, time, z = s[:12], s[12:16], s[16], s[17:]
        wrench = ca.DM.zeros(6)
        f0 = frames[:, 0]
        sensed = ca.vertsplit(self.model.sensors(x, k, f0, wrench), 4)
        sensors = Sensors(
            x=x,
            xdot=self.model.rhs(x, k, f0, wrench),
            frame=f0,
            k_applied=k,
            time=time,
            **dict(zip(SENSORS, sensed, strict=True)),
        )
        step: Step = ctrl.symbolic_step(z, sensors, theta, self.params, self.control_period)
        signals = ca.SX.zeros(0) if step.signals is None else ca.vertcat(step.signals)
        target = step.k_command
        if ctrl.semi_active:
            target = ca.fmin(
                ca.fmax(target, ca.DM(self.params.damping_min)), ca.DM(self.params.damping_max)
            )
            actuator = getattr(ctrl, "actuator", DamperActuator())
        else:
            k = target
        rhs, rhs_and_output = self.model.rhs, self.model.rhs_and_output
        samples = []
        for j in range(m):
            f0, f_half, f1 = frames[:, 2 * j], frames[:, 2 * j + 1], frames[:, 2 * j + 2]
            k1, y = rhs_and_output(x, k, f0, wrench)
            samples.append((x, y, signals, k))
            k2 = rhs(x + 0.5 * h * k1, k, f_half, wrench)
            k3 = rhs(x + 0.5 * h * k2, k, f_half, wrench)
            k4 = rhs(x + h * k3, k, f1, wrench)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            if ctrl.semi_active:  # the valve moves; k_z is held over each 1 ms sub-step
                k = actuator.advance(k, target, h)
        z_next = step.z_next if ctrl.n_states else ca.SX.zeros(0)
        return ca.vertcat(x, k, time + self.control_period, z_next), samples

    def _symbols(self):
        m = self.substeps
        n_theta = len(self.controller.parameters(self.params))
        return (
            ca.SX.sym("s", self.n_states),
            ca.SX.sym("frames", 24, 2 * m + 1),
            ca.SX.sym("theta", n_theta),
        )

    def _control_step(self) -> ca.Function:
        """(s, frames, theta) -> (s_next, record), record columns
        ``[x; y (the :attr:`recorded_outputs`); signals; k]``."""
        s, frames, theta = self._symbols()
        s_next, samples = self._integrate(s, frames, theta)
        kept = self._recorded
        record = ca.horzcat(*(ca.vertcat(x, y[kept], sig, k) for x, y, sig, k in samples))
        return ca.Function(
            "cab_step",
            [s, frames, theta],
            [s_next, record],
            ["s", "frames", "theta"],
            ["s_next", "record"],
            {"cse": True},
        )

    def _metrics_step(self) -> ca.Function:
        """(s, acc, frames, theta) -> (s_next, acc_next), accumulating :data:`SWEEP_METRICS`
        (running peaks and sums of squares) instead of recording histories."""
        s, frames, theta = self._symbols()
        acc = ca.SX.sym("acc", len(_ACCUMULATORS))
        active = ca.SX.sym("active")  # 1 for a real control step, 0 for padding
        s_next, samples = self._integrate(s, frames, theta)
        names = self.output_names
        strokes = [names.index(f"stroke_{m}") for m in MOUNT_NAMES]
        seat = [names.index(f"seat_acceleration_{a}") for a in "xyz"]
        peaks, squares = acc[:4], acc[4:]
        for x, y, _, _ in samples:
            stroke = ca.mmax(ca.fabs(y[strokes]))
            peaks = ca.fmax(peaks, active * ca.vertcat(ca.fabs(x[3:6]), stroke))
            squares = squares + active * y[seat] ** 2  # NaN propagates: marks a diverged run
        return ca.Function(
            "cab_metrics_step",
            [s, acc, frames, active, theta],
            [s_next, ca.vertcat(peaks, squares)],
            ["s", "acc", "frames", "active", "theta"],
            ["s_next", "acc_next"],
            {"cse": True},
        )

    @property
    def metrics_chunk(self) -> ca.Function:
        """``chunk_steps`` metrics steps: (s, acc, frames, active, theta) -> (s, acc),
        compiled and cached like :attr:`chunk`."""
        if self._metrics_chunk is None:
            self._metrics_chunk = self._chain(
                self._metrics_step(), *METRICS_CHAIN, "cab_metrics_chunk"
            )
        return self._metrics_chunk

    def _chain(self, step: ca.Function, carried, constant, name: str) -> ca.Function:
        """``chunk_steps`` of ``step`` in one function (:func:`cabctl.compile.chain`):
        compiled as a C loop, or for CasADi's virtual machine."""
        make = compiled_chain if self._compile else chain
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

    def run(self, x0, excitation, theta, n_control: int, z0=None):
        """Integrate ``n_control`` control steps under ``excitation``.

        The frame motion is sampled at :meth:`block_times`, :data:`SAMPLED_CHUNKS` chunks
        at a time (:func:`chunk_sampler`), so a long run's inputs stay bounded.
        Returns ``(record, frame)``. ``record``, shape (m n_control + 1, n_rec), has one
        row per sub-step, at its start -- the state, the :attr:`recorded_outputs`, the
        controller's signals, the applied k_z -- and a last row with the final state, its
        outputs and the last k_z (the signals there are left to the caller); ``frame``,
        shape (m n_control + 1, 24), the frame inputs at the same times. Arrays are handed
        to the compiled function through CasADi buffers, without copies.
        """
        m, n_chunk = self.substeps, self.chunk_steps
        n_pad = self.padded(n_control)
        width, rows = (2 * m + 1) * n_chunk, m * n_chunk
        frames_of = chunk_sampler(
            excitation, self.block_times(n_control), width, self.params, self._sample_buffer()
        )
        s_in = initial_augmented_state(x0, self.controller, self.params, z0)
        s_out = np.empty_like(s_in)
        theta = np.ascontiguousarray(theta, dtype=float)
        record = np.empty((n_pad * m + 1, self.chunk.size_out(1)[0]))  # + 1: the final point
        frame = np.empty((n_pad * m + 1, 24))
        buf, evaluate = self.chunk.buffer()
        buf.set_arg(2, memoryview(theta))
        buf.set_res(0, memoryview(s_out))
        for c in range(n_pad // n_chunk):
            frames = frames_of(c)
            buf.set_arg(0, memoryview(s_in))
            buf.set_arg(1, memoryview(frames))
            buf.set_res(1, memoryview(record[c * rows : (c + 1) * rows]))
            evaluate()
            # only the horizon counts: the padding after it may do as it likes
            end = min((c + 1) * rows, n_control * m)
            final = s_out[:12] if end == (c + 1) * rows else record[end, :12]
            self._check(record[c * rows : end, :12], final, start=c * rows)
            s_in[:] = s_out
            # the frame at the sub-step starts: every other row of each step's block
            per_step = frames.reshape(n_chunk, 2 * m + 1, 24)
            frame[c * rows : (c + 1) * rows].reshape(n_chunk, m, 24)[:] = per_step[:, : 2 * m : 2]
            last = n_control - 1 - c * n_chunk  # the horizon's last step, if in this chunk
            if 0 <= last < n_chunk:
                frame[n_control * m] = per_step[last, -1]  # at its end time
        n = n_control * m
        if n_pad == n_control:  # the final state is the last chunk's output
            record[n, :12] = s_out[:12]
        self._check(record[n : n + 1, :12], record[n, :12], start=n)  # its pitch too
        record[n, -4:] = record[n - 1, -4:]  # the last applied k_z
        self._final_outputs(record[n], frame[n])
        return record[: n + 1], frame[: n + 1]

    def _sample_buffer(self) -> np.ndarray:
        """This thread's buffer for a block of sampled inputs (kept between runs)."""
        rows = SAMPLED_CHUNKS * (2 * self.substeps + 1) * self.chunk_steps
        buffer = getattr(self._buffers, "samples", None)
        if buffer is None or len(buffer) != rows:
            buffer = self._buffers.samples = np.empty((rows, 24))
        return buffer

    def _final_outputs(self, row: np.ndarray, frame: np.ndarray) -> None:
        """Fill the outputs of a record ``row`` from its state and k_z (in place)."""
        if self._final_output is None:
            x, k, f = self.model.x_sym, self.model.k_sym, self.model.frame_sym
            y = self.model.output(x, k, f, ca.DM.zeros(6))[self._recorded]
            self._final_output = ca.Function("cab_final_output", [x, k, f], [y])
        buf, evaluate = self._final_output.buffer()  # one per call: threads may share self
        n_y = len(self.recorded_outputs)
        for i, array in enumerate((row[:12], row[-4:], frame)):
            buf.set_arg(i, memoryview(array))
        buf.set_res(0, memoryview(row[12 : 12 + n_y]))
        evaluate()

    def _check(self, states: np.ndarray, final: np.ndarray, start: int) -> None:
        """Raise SimulationError at the first non-finite state or pitch past the limit.

        ``states`` are a chunk's recorded states, ``final`` its end state. A non-finite
        state stays non-finite (RK4 adds to it), so a finite ``final`` and the pitch column
        within bounds clear the chunk without scanning every entry.
        """
        if np.isfinite(final).all() and np.abs(states[:, 4]).max() <= PITCH_LIMIT:
            return
        x = states.T
        bad = ~np.isfinite(x) | (np.abs(x[4]) > PITCH_LIMIT)[None, :]
        if bad.any():
            col = int(np.argmax(bad.any(axis=0)))
            row = int(np.argmax(bad[:, col]))
            if not np.isfinite(x[row, col]):
                what = f"state {STATES[row]} = {x[row, col]}"
            else:
                what = f"pitch psi = {np.degrees(x[4, col]):.1f} deg beyond +-80 deg"
            t = (start + col) * self.dt  # record column j holds the state at step j
            raise SimulationError(f"simulation diverged at t = {t:.4f} s: {what}")


_ENGINES: dict[tuple, Engine] = {}


def get_engine(
    params: CabParams,
    controller=None,
    dt: float = DEFAULT_DT,
    control_period: float = DEFAULT_CONTROL_PERIOD,
    bump_stops: bool = True,
    compile: bool = True,
) -> Engine:
    """An :class:`Engine`, reused within the process for the same compiled structure
    (the controller's numeric parameters are inputs and may differ)."""
    ctrl = Passive() if controller is None else controller
    key = (params, ctrl.structure_key(), float(dt), float(control_period), bump_stops, compile)
    if key not in _ENGINES:
        if len(_ENGINES) >= 16:
            _ENGINES.pop(next(iter(_ENGINES)))
        _ENGINES[key] = Engine(params, ctrl, dt, control_period, bump_stops, compile)
    return _ENGINES[key]


def initial_augmented_state(x0, controller, params: CabParams, z0=None) -> np.ndarray:
    """``[x, k_z applied, time, controller state]`` at t = 0; a semi-active damper starts at
    the cab's passive value clipped to its range, a passive one at its command."""
    if controller.semi_active:
        k0 = np.clip(params.damping, params.damping_min, params.damping_max)
    else:
        k0 = controller.parameters(params)
    z0 = controller.initial_state(params) if z0 is None else z0
    return np.concatenate([x0, k0, [0.0], z0]).astype(float)


def _initial_state(x0) -> np.ndarray:
    if x0 is None:
        return np.zeros(12)
    if isinstance(x0, dict):
        state = np.zeros(12)
        for name, value in x0.items():
            if name not in STATES:
                raise ParameterError(f"x0: unknown state {name!r}; states are {', '.join(STATES)}")
            state[STATES.index(name)] = check_number(f"x0.{name}", value, "SI")
        return state
    state = np.asarray(x0, dtype=float).ravel()
    if state.shape != (12,) or not np.all(np.isfinite(state)):
        raise ParameterError(f"x0: expected 12 finite numbers ({', '.join(STATES)})")
    return state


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
    excitation : object, optional
        Frame motion with ``sample(t, params)`` (:mod:`cabctl.excitation`); default none.
    controller : object, optional
        Damper control law (module docstring); default passive ``k_z`` from ``params``.
    t_end : float
        Simulated time [s], rounded up to whole control periods.
    dt : float
        RK4 step [s].
    control_period : float
        Controller period [s], a whole multiple of ``dt``.
    x0 : array or dict, optional
        Initial state (12, :data:`cabctl.model.STATES`) or ``{name: value}``; default the
        static equilibrium.
    bump_stops : bool
        Model the end stops.
    compile : bool
        Compile the step to C (cached on disk); False runs CasADi's virtual machine.

    Raises
    ------
    SimulationError
        The run diverged (non-finite state or pitch beyond 80 deg): names time and state.
    """
    t_end = check_number("t_end", t_end, "s", positive=True)
    controller = Passive() if controller is None else controller
    engine = get_engine(params, controller, dt, control_period, bump_stops, compile)
    state0 = _initial_state(x0)
    n_control = math.ceil(t_end / engine.control_period - 1e-9)
    n_steps = n_control * engine.substeps
    theta, z0 = controller.parameters(params), controller.initial_state(params)
    record, frame = engine.run(state0, excitation, theta, n_control, z0)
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
            "controller": controller.label,
            "compiled": engine.compiled,
            "excitation": excitation.describe() if hasattr(excitation, "describe") else None,
        },
    )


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
        return _cut(sample_frame(excitation, times, params), width)
    source = excitation.for_horizon(float(times.max()), params)
    span = SAMPLED_CHUNKS * width
    held: dict[int, np.ndarray] = {}  # the block of chunks sampled last

    def frames_of(c: int) -> np.ndarray:
        block, first = divmod(c * width, span)
        if block not in held:
            held.clear()
            t = times[block * span : (block + 1) * span]
            out = None if buffer is None else buffer[: len(t)]
            held[block] = source.inputs(t, params, out=out)
        return held[block][first : first + width]

    return frames_of


def _cut(frames: np.ndarray, width: int):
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


@dataclass(frozen=True)
class SweepResult:
    """Per-run metrics of a :func:`sweep`.

    Attributes
    ----------
    metrics : dict
        Each of :data:`SWEEP_METRICS`, an array over the runs (NaN for a diverged run).
    diverged : ndarray of bool
        Runs that went non-finite or past the pitch limit.
    theta : ndarray, shape (n_runs, n_parameters)
        The controllers' numeric parameters per run (``k_z`` for passive runs) [SI].
    info : dict
        How the sweep was made.
    """

    metrics: dict[str, np.ndarray]
    diverged: np.ndarray
    theta: np.ndarray
    info: dict = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.diverged)

    def to_pandas(self):
        """The metrics as a ``pandas.DataFrame``, one row per run (needs pandas)."""
        import pandas as pd

        data = {f"theta_{i}": self.theta[:, i] for i in range(self.theta.shape[1])}
        data.update(self.metrics)
        data["diverged"] = self.diverged
        return pd.DataFrame(data)


def _as_list(value) -> list | None:
    """``value`` as a list if it is one (a per-run sequence), else None (shared)."""
    return list(value) if isinstance(value, list | tuple) else None


def sweep(
    params: CabParams,
    excitations=None,
    controllers=None,
    t_end: float = 10.0,
    dt: float = DEFAULT_DT,
    control_period: float = DEFAULT_CONTROL_PERIOD,
    x0=None,
    bump_stops: bool = True,
    threads: int = 2,
) -> SweepResult:
    """Many simulations of one cab in parallel, keeping per-run metrics only.

    The compiled metrics step accumulates running peaks and sums of squares in the graph,
    so no histories are stored; ``threads`` threads each run every ``threads``-th run to
    its end on their own CasADi buffer (it releases the GIL), sampling per-run
    excitations block-wise as :func:`simulate` does. Controllers
    must share one structure; their numeric parameters (``k_z`` for :class:`Passive`) vary
    per run without recompiling.

    Parameters
    ----------
    params : CabParams
        The cab.
    excitations : excitation or list, optional
        One excitation shared by all runs (sampled once), or one per run.
    controllers : controller or list, optional
        One for all runs, or one per run (e.g. ``[Passive(k) for k in ...]``).
    t_end, dt, control_period, x0, bump_stops
        As in :func:`simulate`.
    threads : int
        Parallel threads.
    """
    t_end = check_number("t_end", t_end, "s", positive=True)
    exc_list = _as_list(excitations)
    ctrl_list = _as_list(controllers)
    sizes = {len(v) for v in (exc_list, ctrl_list) if v is not None}
    if len(sizes) > 1:
        raise ParameterError(
            f"excitations and controllers: lists of different lengths {sorted(sizes)}"
        )
    n_runs = sizes.pop() if sizes else 1
    if n_runs < 1:
        raise ParameterError("sweep: no runs (empty list)")
    ctrl_list = ctrl_list or [controllers] * n_runs
    ctrl_list = [Passive() if c is None else c for c in ctrl_list]
    keys = {c.structure_key() for c in ctrl_list}
    if len(keys) > 1:
        raise ParameterError(f"controllers: one structure per sweep, got {sorted(keys)}")
    engine = get_engine(params, ctrl_list[0], dt, control_period, bump_stops, True)
    m, n_chunk = engine.substeps, engine.chunk_steps
    n_control = math.ceil(t_end / engine.control_period - 1e-9)
    n_chunks = engine.padded(n_control) // n_chunk
    width = (2 * m + 1) * n_chunk
    times = engine.block_times(n_control)
    # 1 for a real control step, 0 for the padding of the last chunk
    active = (np.arange(n_chunks * n_chunk) < n_control).astype(float).reshape(n_chunks, -1)
    shared = exc_list is None
    # a shared excitation is sampled once for all runs; a run's own one block-wise, as in
    # simulate (chunk_sampler: one road per run even where its length follows the horizon)
    shared_frames = sample_frame(excitations, times, params) if shared else None
    state0 = _initial_state(x0)
    s0 = np.vstack([initial_augmented_state(state0, c, params) for c in ctrl_list])
    theta = np.vstack([c.parameters(params) for c in ctrl_list])
    acc_final = np.empty((n_runs, len(_ACCUMULATORS)))
    threads = max(1, min(int(check_number("threads", threads, "-", minimum=1)), n_runs))

    chunk = engine.metrics_chunk  # built (or loaded) once, before the threads start

    def run_all(first: int) -> None:
        """Runs ``first, first + threads, ...``, each to the end, on one CasADi buffer
        (it releases the GIL while it evaluates, so the threads run in parallel)."""
        buf, evaluate = chunk.buffer()
        buffer = None if shared else engine._sample_buffer()
        s_in, acc_in = np.empty(s0.shape[1]), np.empty(acc_final.shape[1])
        s_out, acc_out = np.empty_like(s_in), np.empty_like(acc_in)
        for i, array in ((0, s_in), (1, acc_in)):
            buf.set_arg(i, memoryview(array))
        buf.set_res(0, memoryview(s_out))
        buf.set_res(1, memoryview(acc_out))
        for r in range(first, n_runs, threads):
            if shared:
                frames_of = _cut(shared_frames, width)
            else:
                frames_of = chunk_sampler(exc_list[r], times, width, params, buffer)
            s_in[:], acc_in[:] = s0[r], 0.0
            buf.set_arg(4, memoryview(theta[r]))
            for c in range(n_chunks):
                buf.set_arg(2, memoryview(frames_of(c)))
                buf.set_arg(3, memoryview(active[c]))
                evaluate()
                s_in[:], acc_in[:] = s_out, acc_out
            acc_final[r] = acc_in

    with ThreadPoolExecutor(max_workers=threads) as pool:
        list(pool.map(run_all, range(threads)))  # list(): re-raises a thread's exception
    n_samples = n_control * m
    metrics = {name: acc_final[:, i].copy() for i, name in enumerate(SWEEP_METRICS[:4])}
    for axis, column in zip("xyz", acc_final[:, 4:].T, strict=True):
        metrics[f"seat_rms_{axis}_m_s2"] = np.sqrt(column / n_samples)
    diverged = ~np.isfinite(acc_final).all(axis=1) | (metrics["peak_pitch_rad"] > PITCH_LIMIT)
    for values in metrics.values():
        values[diverged] = np.nan
    return SweepResult(
        metrics=metrics,
        diverged=diverged,
        theta=theta,
        info={
            "runs": n_runs,
            "t_end_s": n_control * engine.control_period,
            "shared_excitation": shared,
            "threads": int(threads),
            "controller": type(ctrl_list[0]).__name__,
        },
    )
