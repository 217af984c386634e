"""Many simulations of one cab in parallel, keeping per-run metrics only: :func:`sweep`."""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np

from cabctl.engine import (
    DEFAULT_CONTROL_PERIOD,
    DEFAULT_DT,
    GUARD_SLOTS,
    as_excitation,
    as_law,
    check_count,
    check_flag,
    check_params,
    chunk_sampler,
    cut,
    get_engine,
    initial_state,
    sample_frame,
)
from cabctl.errors import ParameterError, check_number
from cabctl.limits import check_applied_damping, check_step
from cabctl.metrics import metric_names
from cabctl.params import CabParams
from controllers.protocol import Layout


@dataclass(frozen=True)
class SweepResult:
    """Per-run metrics of a :func:`sweep`.

    Attributes
    ----------
    metrics : dict
        Each requested metric (:data:`cabctl.metrics.METRICS`), an array over the runs (NaN
        for a diverged run).
    diverged : ndarray of bool
        Runs that went non-finite or past a limit of :mod:`cabctl.limits` (roll, pitch, a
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
    metrics=None,
) -> SweepResult:
    """Many simulations of one cab in parallel, keeping per-run metrics only.

    The compiled metrics step updates the metrics' accumulators (:mod:`cabctl.metrics`)
    sample by sample, so no histories are stored; ``threads`` threads each run every
    ``threads``-th run to its end on their own CasADi buffer (it releases the GIL), sampling
    per-run excitations block-wise as :func:`cabctl.simulate` does. Laws must share one
    structure; their numeric parameters (``k_z`` for :class:`controllers.Passive`) vary per
    run without recompiling. Every metric equals the one of the recorded run
    (:meth:`cabctl.result.SimulationResult.metrics`) to round-off.

    Parameters
    ----------
    params : CabParams
        The cab.
    excitations : excitation, str or list, optional
        One excitation shared by all runs (sampled once), or one per run; a spec string is
        parsed as on the command line (:func:`cabctl.excitation.parse_excitation`).
    controllers : ControlLaw or list, optional
        One for all runs, or one per run (e.g. ``[Passive(k) for k in ...]``).
    t_end, dt, control_period, x0, bump_stops
        As in :func:`cabctl.simulate`.
    threads : int
        Parallel threads.
    metrics : sequence of str, optional
        Metric names (default :data:`cabctl.metrics.SUMMARY_METRICS`).

    Raises
    ------
    ParameterError, TypeError
        As :func:`cabctl.simulate`; ``threads`` not an integer >= 1, unknown metrics.
    """
    params = check_params(params)
    t_end = check_number("t_end", t_end, "s", positive=True)
    bump_stops = check_flag("bump_stops", bump_stops)
    threads = check_count("threads", threads)
    names = metric_names(metrics)
    exc_list = _as_list(excitations)
    if exc_list is None:
        excitations = as_excitation(excitations, "excitations")
    else:
        exc_list = [as_excitation(e, f"excitations[{i}]") for i, e in enumerate(exc_list)]
    ctrl_list = _as_list(controllers)
    sizes = {len(v) for v in (exc_list, ctrl_list) if v is not None}
    if len(sizes) > 1:
        raise ParameterError(
            f"excitations and controllers: lists of different lengths {sorted(sizes)}"
        )
    n_runs = sizes.pop() if sizes else 1
    if n_runs < 1:
        raise ParameterError("sweep: no runs (empty list)")
    if ctrl_list is None:
        laws = [as_law(controllers, "controllers")] * n_runs
    else:
        laws = [as_law(c, f"controllers[{i}]") for i, c in enumerate(ctrl_list)]
    state0 = initial_state(x0, params)  # checked before anything is compiled
    check_step(params, dt, bump_stops)
    check_applied_damping(params, dt, bump_stops, laws)
    keys = {law.structure_key() for law in laws}
    if len(keys) > 1:
        raise ParameterError(f"controllers: one structure per sweep, got {sorted(keys)}")
    engine = get_engine(params, laws[0], dt, control_period, bump_stops, True)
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
    shared = exc_list is None
    # a shared excitation is sampled once for all runs; a run's own one block-wise, as in
    # simulate (chunk_sampler: one road per run even where its length follows the horizon)
    shared_frames = sample_frame(excitations, times, params) if shared else None
    s0 = np.vstack([engine.initial_state(state0, law) for law in laws])
    law_params = np.vstack([engine.parameter_vector(law) for law in laws])
    threads = min(threads, n_runs)
    plan, chunk, final = engine.metrics_chunk(names)  # built once, before the threads start
    n_acc = plan.size + GUARD_SLOTS
    acc_final = np.empty((n_runs, n_acc))

    def run_all(first: int) -> None:
        """Runs ``first, first + threads, ...``, each to the end, on one CasADi buffer
        (it releases the GIL while it evaluates, so the threads run in parallel)."""
        buf, evaluate = chunk.buffer()
        end_buf, end_evaluate = final.buffer()
        buffer = None if shared else engine._sample_buffer()
        s_in, acc_in = np.empty(s0.shape[1]), np.empty(n_acc)
        s_out, acc_out = np.empty_like(s_in), np.empty_like(acc_in)
        frame_end = np.empty(24)
        for i, array in ((0, s_in), (1, acc_in)):
            buf.set_arg(i, memoryview(array))
        buf.set_res(0, memoryview(s_out))
        buf.set_res(1, memoryview(acc_out))
        end_buf.set_arg(0, memoryview(acc_in))
        end_buf.set_arg(1, memoryview(frame_end))
        for r in range(first, n_runs, threads):
            if shared:
                frames_of = cut(shared_frames, width)
            else:
                frames_of = chunk_sampler(exc_list[r], times, width, params, buffer)
            s_in[:], acc_in[:] = s0[r], 0.0
            buf.set_arg(4, memoryview(law_params[r]))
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

    with ThreadPoolExecutor(max_workers=threads) as pool:
        list(pool.map(run_all, range(threads)))  # list(): re-raises a thread's exception
    n_samples = n_control * m + 1
    values = [plan.finish(acc, n_samples) for acc in acc_final]
    bad, peak_ratio = acc_final[:, plan.size], acc_final[:, plan.size + 1]
    diverged = ~np.isfinite(acc_final[:, : plan.size + 2]).all(axis=1) | (bad > 0)
    diverged |= peak_ratio > 1.0  # beyond a limit of cabctl.limits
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
        },
    )


__all__ = ["SweepResult", "sweep"]
