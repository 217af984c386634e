"""Frequency responses of the cab under a steady sine of fixed amplitude.

:func:`frequency_response` continues the cab's periodic responses over frequency
(:func:`cabctl.floquet.continuation.trace_branch` on the cab's period map), through its
folds and onto the branches crossing it at its branch points; :func:`stepped_sine_response`
is the rig's view of the same case, a simulated sine stepped up and back down in frequency.
With ``law``, :func:`frequency_response` is the closed loop's stepped sine, each point with
its closed-loop verdict (:mod:`cabctl.floquet.closed_loop_response`).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass

import numpy as np

from cabctl.cab.params import CabParams
from cabctl.core.errors import NoVerdictError, ParameterError
from cabctl.core.plotting import new_figure, run_style
from cabctl.core.progress import ProgressParts, progress_for
from cabctl.core.signals import AXES, MOUNT_NAMES, MOUNT_PATTERNS, STATES
from cabctl.core.tasks import Tasks
from cabctl.core.validation import check_choice, check_count, check_number
from cabctl.core.work import WorkPlan
from cabctl.excitation import Sine
from cabctl.floquet.cab_chart import draw_marks, mode_marks
from cabctl.floquet.cab_period_map import (
    CHUNK_STEPS,
    RESPONSE_ROWS,
    branch_lane_maps,
    chained_calls,
    forcing_parameters,
    output_chunk,
    run_outputs,
    run_variational,
    state_chunk,
    variational_chunk,
)
from cabctl.floquet.cab_stability import resolve_damping, stability
from cabctl.floquet.closed_loop import resolve_method
from cabctl.floquet.closed_loop_response import (
    ClosedLoopPoints,
    closed_loop_sweeps,
    stepped_frequencies,
)
from cabctl.floquet.continuation import (
    Branch,
    BranchFailure,
    SteppedSine,
    check_span,
    empty_branch,
    orbit_at,
    plot_branch,
    trace_branch,
)
from cabctl.floquet.lockstep import Lockstep, run_in_lockstep
from cabctl.sim.engine import as_law
from cabctl.sim.lanes import lane_width
from cabctl.sim.settings import RunSettings
from cabctl.sim.simulation import simulate
from controllers import Passive
from controllers.protocol import describe

__all__ = [
    "CONTINUATION_STEP_S",
    "MAX_RESTARTS",
    "POINTS_PER_HZ",
    "SECONDS_HZ_PER_POINT",
    "START_TRIES",
    "FrequencyResponse",
    "FrequencyResponses",
    "branch_plan",
    "frequency_response",
    "frequency_responses",
    "stepped_sine_response",
]


#: Largest RK4 step along a frequency response [s]: twice the simulation's, since each
#: branch point needs several period maps (measured: multipliers within 1e-3 of the 1 ms
#: ones off the stops, where the orbits are smooth).
CONTINUATION_STEP_S = 2e-3


class _CabBranchMap:
    """The cab's period map over the forcing frequency for :func:`trace_branch`: a fixed
    number of steps (so the map is smooth in ``w``), ``dx(T)/dw`` by a one-sided difference
    on the state-only map."""

    def __init__(self, params, sine: Sine, k, steps: int, bump_stops: bool):
        self.chunk = variational_chunk(params, sine.axis, bump_stops)
        self.outputs = output_chunk(params, sine.axis, bump_stops)
        self.state_map = chained_calls(
            state_chunk(params, sine.axis, bump_stops), steps // CHUNK_STEPS
        )
        self.forcing = forcing_parameters(sine, k)
        self.calls = steps // CHUNK_STEPS
        self.steps = steps
        self.n = 12

    def _p(self, w):
        p = self.forcing.copy()
        p[0] = w
        return p

    def advance(self, x0, w):
        return run_variational(self.chunk, self.calls, x0, 2 * math.pi / w / self.steps, self._p(w))

    def __call__(self, x0, w):
        xT, M = self.advance(x0, w)
        dw = 1e-7 * w  # one-sided: the truncation error 1e-7 relative is below Newton's tol
        h = 2 * math.pi / (w + dw) / self.steps
        moved = np.asarray(self.state_map(np.asarray(x0, dtype=float), self._p(w + dw), h))
        return xT, M, (moved.ravel() - xT) / dw  # the state-only map: half the outputs' cost

    def _states(self, x0, w):
        """The end state and the recorded rows over one period (no sensitivities)."""
        return run_outputs(self.outputs, self.calls, x0, 2 * math.pi / w / self.steps, self._p(w))

    def amplitude(self, x0, w):
        rows = self._states(x0, w)[1]
        return 0.5 * (rows.max(axis=1) - rows.min(axis=1))


@dataclass(frozen=True, eq=False)
class FrequencyResponse:
    """The cab's periodic responses over frequency under a steady sine of fixed amplitude.

    Attributes
    ----------
    branch : Branch
        The branch continued from the response the cab settles to at the first frequency
        (or at the first frequency of the span with an orbit, ``branch.start``);
        ``branch.amplitude`` has the rows of :data:`RESPONSE_ROWS`, ``branch.secondary``
        the branches that cross it at its branch points (for a left-right symmetric cab,
        the symmetric response giving way to a pair of mirror-image rolling ones) and
        those restarted past a failure of the continuation; ``branch.failures`` every
        place where the continuation failed, and why.
    pattern, axis : str
        The frame pattern and its direction.
    amplitude_m : float
        The frame amplitude [m].
    damping : ndarray (4,)
        The fixed k_z [N s/m].
    marks_hz : dict
        Mode frequencies and twice them [Hz].
    cab : str
        The cab's name.
    law : str
        The control law of a closed-loop response (``""``: fixed dampers, :attr:`damping`).
        Its :attr:`branch` is then the sine stepped up through the span from rest, its one
        secondary branch the sine stepped back down (no folds or branch points are located:
        a jump shows as a step between neighbouring points), and :attr:`damping` the
        law's initial damping.
    method : str
        A closed-loop response's verdict method (``"ad"`` or ``"lyapunov"``; ``""``
        otherwise).
    closed_loop : tuple of ClosedLoopPoints
        A closed-loop response's account of each point, one per branch (up, down): how it
        was found (continued or settled), by which method, its growth rate
        (:class:`~cabctl.floquet.closed_loop_response.ClosedLoopPoints`); empty otherwise.
    control_period_s : float
        A closed-loop response's control period [s] (NaN otherwise).
    """

    branch: Branch
    pattern: str
    axis: str
    amplitude_m: float
    damping: np.ndarray
    marks_hz: dict
    cab: str
    law: str = ""
    method: str = ""
    closed_loop: tuple[ClosedLoopPoints, ...] = ()
    control_period_s: float = math.nan

    @property
    def frequencies_hz(self) -> np.ndarray:
        """``branch.omega / 2 pi`` [Hz], in branch order (it turns back at folds)."""
        return self.branch.omega / (2 * math.pi)

    @property
    def folds_hz(self) -> np.ndarray:
        """Frequencies of the main branch's folds [Hz]: the jumps of a stepped sine."""
        return self.branch.folds / (2 * math.pi)

    @property
    def branch_points_hz(self) -> np.ndarray:
        """Frequencies of the main branch's branch points [Hz]."""
        return self.branch.branch_points / (2 * math.pi)

    @property
    def branches(self) -> tuple:
        """The main branch, then its secondary branches."""
        return self.branch.branches

    def response(self, row: str, branch: int = 0) -> np.ndarray:
        """Half the peak-to-peak of one of :data:`RESPONSE_ROWS` along a branch (0: the
        main one, k: its k-th secondary branch)."""
        return self.branches[branch].amplitude[:, RESPONSE_ROWS.index(row)]

    def stepped_sine(self) -> SteppedSine:
        """A closed-loop response as a :class:`~cabctl.floquet.SteppedSine` (its up and down
        sweeps; ``.jumps()`` finds the steps across which a row jumps).

        Raises
        ------
        ParameterError
            An open-loop response (its branches are continued, not stepped).
        """
        if not self.law:
            raise ParameterError(
                "stepped_sine(): an open-loop frequency response is continued, not stepped; "
                "simulate the rig with stepped_sine_response"
            )
        up, down = self.branches[0], self.branches[1]
        return SteppedSine(up.omega, up.amplitude, down.omega, down.amplitude)

    def hysteresis_hz(self, row: str = "seat_acceleration_z", relative: float = 0.05):
        """A closed-loop response's frequencies [Hz] at which the sweeps up and down settle
        to different responses: ``row``'s amplitudes (one of :data:`RESPONSE_ROWS`) differ
        by more than ``relative`` [-] of the larger (coexisting responses, the sweep having
        jumped between them on one way and not the other)."""
        check_number("relative", relative, "-", positive=True)
        sweep = self.stepped_sine()
        i = RESPONSE_ROWS.index(row)
        down = dict(zip(sweep.omega_down.tolist(), sweep.amplitude_down[:, i], strict=True))
        out = []
        for w, a in zip(sweep.omega_up.tolist(), sweep.amplitude_up[:, i], strict=True):
            b = down.get(w)
            if b is not None and abs(a - b) > relative * max(abs(a), abs(b)):
                out.append(w / (2 * math.pi))
        return np.array(out)

    def largest_stroke_m(self, branch: int = 0) -> np.ndarray:
        """The largest mount's stroke amplitude along a branch [m]."""
        return np.max([self.response(f"stroke_{m}", branch) for m in MOUNT_NAMES], axis=0)

    def largest_seat_acceleration_m_s2(self, branch: int = 0) -> np.ndarray:
        """The seat's acceleration amplitude along a branch, the largest of its three axes
        [m/s^2]."""
        return np.max([self.response(f"seat_acceleration_{a}", branch) for a in AXES], axis=0)

    def _branch_dict(self, k: int) -> dict:
        b = self.branches[k]
        return {
            "frequencies_hz": (b.omega / (2 * math.pi)).tolist(),
            "stable": b.stable.tolist(),
            "max_multiplier": [  # None: a closed-loop point without a verdict
                float(v) if np.isfinite(v) else None for v in np.abs(b.multipliers[:, 0])
            ],
            "folds_hz": (b.folds / (2 * math.pi)).tolist(),
            "branch_points_hz": (b.branch_points / (2 * math.pi)).tolist(),
            "start": b.start,
            "end": b.end,
            "failures": [failure.to_dict() for failure in b.failures],
            "seat_acceleration_amplitude_m_s2": {
                a: self.response(f"seat_acceleration_{a}", k).tolist() for a in AXES
            },
            "largest_stroke_amplitude_m": self.largest_stroke_m(k).tolist(),
            **({"closed_loop": self.closed_loop[k].to_dict()} if self.closed_loop else {}),
        }

    def to_dict(self) -> dict:
        """JSON-ready summary: the main branch's points at the top level, the secondary
        branches under ``"secondary"``."""
        return {
            "cab": self.cab,
            "pattern": self.pattern,
            "axis": self.axis,
            "amplitude_m": self.amplitude_m,
            "damping_n_s_m": self.damping.tolist(),
            **(
                {"law": self.law, "method": self.method, "control_period_s": self.control_period_s}
                if self.law
                else {}
            ),
            **self._branch_dict(0),
            "secondary": [self._branch_dict(k) for k in range(1, len(self.branches))],
            "marks_hz": dict(self.marks_hz),
        }

    def plot(self, sweep=None):
        """Seat acceleration amplitude (three axes) and the largest stroke amplitude against
        frequency, every branch: stable parts solid, unstable dashed, folds (grey lines) and
        branch points (circles) marked, mode frequencies dotted. Secondary branches are
        drawn thinner, the stroke of each in its own colour. ``sweep``, a
        :func:`stepped_sine_response` of the same case, adds its up and down sweeps'
        largest stroke (triangles)."""
        fig = new_figure(9.0, 7.0)
        top, bottom = fig.subplots(2, 1, sharex=True)
        colours = {a: f"C{i}" for i, a in enumerate(AXES)}
        for k, b in enumerate(self.branches):
            f = b.omega / (2 * math.pi)
            lw = 1.8 if k == 0 else 0.9
            for a in AXES:
                plot_branch(
                    top,
                    f,
                    self.response(f"seat_acceleration_{a}", k),
                    b.stable,
                    label=a if k == 0 else None,
                    color=colours[a],
                    lw=lw,
                )
            stroke = 1e3 * self.largest_stroke_m(k)
            colour = "k" if k == 0 else f"C{k + 2}"
            if self.law:
                name = "stepped up" if k == 0 else "stepped down"
            else:
                name = f"branch {k + 1}" if k else "main branch"
            plot_branch(bottom, f, stroke, b.stable, label=name, color=colour, lw=lw)
            if self.closed_loop:  # each point, marked by its verdict's method
                points = self.closed_loop[k]
                for method, marker in (("ad", "o"), ("lyapunov", "s"), ("", "x")):
                    at = points.method == method
                    if at.any():
                        what = {"ad": "AD multipliers", "lyapunov": "Lyapunov pair"}
                        bottom.plot(
                            f[at],
                            stroke[at],
                            marker,
                            ms=4,
                            mfc="none" if k else colour,
                            color=colour,
                            ls="none",
                            label=f"{name}: {what.get(method, 'no verdict')}",
                        )
            for w in b.branch_points / (2 * math.pi):
                i = int(np.argmin(np.abs(f - w)))
                bottom.plot(w, stroke[i], "o", mfc="none", mec="k", ms=7)
        for ax in (top, bottom):
            for w in np.concatenate([b.folds for b in self.branches]) / (2 * math.pi):
                ax.axvline(w, color="k", lw=0.8, alpha=0.4)
            ax.grid(True, alpha=0.3)
        failed = np.array([f.omega for b in self.branches for f in b.failures]) / (2 * math.pi)
        if failed.size:  # where the continuation failed: its reasons in to_dict()
            bottom.plot(
                failed,
                np.zeros_like(failed),
                "x",
                color="C3",
                ms=8,
                mew=2,
                clip_on=False,
                label=f"{'no verdict' if self.law else 'continuation failed'} "
                f"({failed.size}: reasons in the JSON)",
            )
        reached = [b.omega for b in self.branches if b.omega.size] + [2 * math.pi * failed]
        low = min(w.min() for w in reached if w.size) / (2 * math.pi)
        high = max(w.max() for w in reached if w.size) / (2 * math.pi)
        draw_marks(top, self.marks_hz, low, high, label_at=top.get_ylim()[1])
        draw_marks(bottom, self.marks_hz, low, high)
        top.set_ylabel("seat acceleration amplitude [m/s²]")
        top.legend(title="seat axis (dashed: unstable)")
        bottom.set_ylabel("largest stroke amplitude [mm]")
        bottom.set_xlabel("excitation frequency [Hz]")
        if sweep is not None:
            for name, w, amp, marker in (
                ("stepped up", sweep.omega_up, sweep.amplitude_up, "^"),
                ("stepped down", sweep.omega_down, sweep.amplitude_down, "v"),
            ):
                strokes = [RESPONSE_ROWS.index(f"stroke_{m}") for m in MOUNT_NAMES]
                bottom.plot(
                    w / (2 * math.pi),
                    1e3 * amp[:, strokes].max(axis=1),
                    marker,
                    ms=4,
                    mfc="none",
                    color="0.35",
                    label=f"{name} (simulated)",
                )
        if len(self.branches) > 1 or sweep is not None or failed.size:
            title = "dashed: unstable" if self.law else "o: branch point"
            bottom.legend(title=title, fontsize="small")
        k = ", ".join(f"{v / 1e3:g}" for v in np.unique(self.damping))
        under = (
            f"stepped sine\nin closed loop under {self.law}"
            if self.law
            else f"k_z = {k} kN s/m (grey lines: folds)"
        )
        top.set_title(
            f"Frequency response, {self.cab} cab, frame {self.pattern} "
            f"{1e3 * self.amplitude_m:g} mm, {under}"
        )
        return fig


@dataclass(frozen=True, eq=False)
class FrequencyResponses:
    """The frequency responses of one cab at several amplitudes of one sine
    (:func:`frequency_responses`): a sequence of :class:`FrequencyResponse`, in the order
    of the amplitudes.

    Attributes
    ----------
    responses : tuple of FrequencyResponse
        One per amplitude, same cab, pattern, axis, span and damping.
    """

    responses: tuple[FrequencyResponse, ...]

    def __len__(self) -> int:
        return len(self.responses)

    def __iter__(self):
        return iter(self.responses)

    def __getitem__(self, i):
        return self.responses[i]

    @property
    def amplitudes_m(self) -> np.ndarray:
        """The frame amplitudes [m]."""
        return np.array([r.amplitude_m for r in self.responses])

    def to_dict(self) -> dict:
        """JSON-ready summary: what the responses share, then each one's
        :meth:`FrequencyResponse.to_dict` under ``"responses"``."""
        first = self.responses[0]
        return {
            "cab": first.cab,
            "pattern": first.pattern,
            "axis": first.axis,
            "damping_n_s_m": first.damping.tolist(),
            "amplitudes_m": self.amplitudes_m.tolist(),
            "responses": [r.to_dict() for r in self.responses],
        }

    def plot(self):
        """The seat's acceleration amplitude (the largest of its three axes) and the
        largest stroke amplitude against frequency, one colour per amplitude: every branch,
        the main one thicker, stable parts solid, unstable dashed, folds (diamonds: where a
        stepped sine jumps) and branch points (circles) marked, mode frequencies dotted."""
        from matplotlib.lines import Line2D

        fig = new_figure(9.0, 7.0)
        top, bottom = fig.subplots(2, 1, sharex=True)
        reached = []
        for i, fr in enumerate(self.responses):
            colour = run_style(i)["color"]
            for k, b in enumerate(fr.branches):
                f = b.omega / (2 * math.pi)
                if not f.size:
                    continue
                reached.append(f)
                for ax, y in (
                    (top, fr.largest_seat_acceleration_m_s2(k)),
                    (bottom, 1e3 * fr.largest_stroke_m(k)),
                ):
                    plot_branch(ax, f, y, b.stable, color=colour, lw=1.8 if k == 0 else 0.9)
                    for marks, marker in ((b.folds, "D"), (b.branch_points, "o")):
                        for w in marks / (2 * math.pi):
                            j = int(np.argmin(np.abs(f - w)))
                            ax.plot(w, y[j], marker, mfc="none", mec=colour, ms=6)
        first = self.responses[0]
        if reached:
            low = min(f.min() for f in reached)
            high = max(f.max() for f in reached)
            draw_marks(top, first.marks_hz, low, high, label_at=top.get_ylim()[1])
            draw_marks(bottom, first.marks_hz, low, high)
        for ax in (top, bottom):
            ax.grid(True, alpha=0.3)
        top.set_ylabel("seat acceleration amplitude,\nlargest axis [m/s²]")
        # the legend's own lines: a branch's first run may be an unstable (dashed) one
        amplitudes = [
            Line2D([], [], color=run_style(i)["color"], lw=1.8, label=f"{1e3 * a:g} mm")
            for i, a in enumerate(self.amplitudes_m)
        ]
        top.legend(handles=amplitudes, title="frame amplitude", fontsize="small")
        bottom.set_ylabel("largest stroke amplitude [mm]")
        bottom.set_xlabel("excitation frequency [Hz]")
        k = ", ".join(f"{v / 1e3:g}" for v in np.unique(first.damping))
        top.set_title(
            f"Frequency responses, {first.cab} cab, frame {first.pattern} ({first.axis}), "
            f"k_z = {k} kN s/m\n◇ fold (a stepped sine jumps), ○ branch point, "
            "dashed: unstable"
        )
        return fig


def _check_sine_case(pattern, axis, amplitude_m) -> tuple[str, str, float]:
    """The frame pattern, its direction and a positive amplitude [m], checked."""
    return (
        check_choice("pattern", pattern, MOUNT_PATTERNS),
        check_choice("axis", axis, AXES),
        check_number("amplitude_m", amplitude_m, "m", positive=True),
    )


#: Points of a branch per hertz of its span [1/Hz] and the time of a point per hertz of
#: the span's lowest frequency [s Hz], for sizing a branch before it starts: 62 points over
#: 0.2-2 Hz at 5 mm of heave in 3.7 s, 41 over 0.5-2.5 Hz at 20 mm in 1.1 s (0.012 and
#: 0.0135 s Hz a point; the period map's steps grow as the lowest frequency falls), default
#: cab and damping, on a two-core machine whose speed drifts by 2-3x.
POINTS_PER_HZ, SECONDS_HZ_PER_POINT = 30.0, 0.015


def branch_plan(f_span_hz, responses: int = 1, workers: int = 1, lanes: bool = False) -> WorkPlan:
    """The :class:`~cabctl.core.work.WorkPlan` of the main branches of ``responses``
    frequency responses over ``f_span_hz`` [Hz] (:data:`POINTS_PER_HZ`,
    :data:`SECONDS_HZ_PER_POINT`), dealt out over ``workers`` processes and one after
    another on each; each branch switched to at a branch point adds about as much again.
    Its libraries: the variational, state-only and outputs' chunks, and with ``lanes``
    (:func:`frequency_responses`) the two lane libraries."""
    low, high = sorted(float(f) for f in f_span_hz)
    per_branch = max(2, math.ceil(POINTS_PER_HZ * (high - low)))
    workers = max(1, min(int(workers), int(responses)))
    return WorkPlan(
        "frequency response" if responses == 1 else "frequency responses",
        per_branch * int(responses),
        "points of the main branch" if responses == 1 else "points of the main branches",
        per_branch * math.ceil(responses / workers) * SECONDS_HZ_PER_POINT / low,
        workers=workers,
        libraries=3 + (2 if lanes and responses > 1 else 0),
        basis="rates measured on a two-core machine; each branch switched to adds about "
        "as much again (cabctl.floquet.cab_response)",
    )


def frequency_response(
    params: CabParams,
    pattern: str,
    amplitude_m: float,
    f_span_hz,
    damping=None,
    *,
    axis: str = "z",
    ds: float = 0.02,
    bump_stops: bool = True,
    switch: bool = True,
    progress=False,
    on_plan=None,
    law=None,
    method: str = "auto",
    settings: RunSettings | None = None,
    points: int | None = None,
) -> FrequencyResponse:
    """The cab's branch of periodic responses over ``f_span_hz = (f_start, f_end)`` [Hz]
    under a sine of ``amplitude_m`` [m] with the frame ``pattern``, by pseudo-arclength
    continuation from the response the cab settles to at ``f_start``
    (:func:`cabctl.floquet.continuation.trace_branch`). The period map takes the same
    number of steps all along (the lowest frequency's, at most :data:`CONTINUATION_STEP_S`
    each).

    Nothing is raised where no orbit is found; the branches say where and why
    (``Branch.failures``). The start is the orbit :func:`stability` finds at ``f_start``
    (settling from rest, Newton's method with a line search), or, where there is none, at
    the first frequency with one, stepping by 1/:data:`START_TRIES` of the span (none in
    the whole span: a main branch of no points). Where the corrector fails at its
    smallest step, the branch ends there, and the continuation restarts at the next
    frequency with an orbit beyond it (at most :data:`MAX_RESTARTS` times): the restarted
    branch is among the secondary ones, its ``start`` saying so.

    ``progress``: ``True`` for a progress line on stderr (on a terminal), or a callable
    ``progress(done, total)`` called after each continuation step with the share of the
    span covered [%]: 100 for the main branch, 100 more for each way off each of its
    branch points (with ``switch``), the total growing when they are found
    (:func:`cabctl.core.progress.progress_for`); default nothing.

    ``on_plan``: called with the :class:`~cabctl.core.work.WorkPlan` of the main branch
    (:func:`branch_plan`) once the inputs are checked, before any work; it may raise to
    refuse it (the command line's ``--max-hours`` and ``--dry-run``).

    ``law``: the closed loop under this control law instead of fixed dampers (``damping``
    must then be None): a stepped sine on the closed-loop period map up through the span
    from rest and back down, ``points`` frequencies (default
    :data:`~cabctl.floquet.closed_loop_response.CLOSED_LOOP_POINTS_PER_HZ` per hertz, at
    least 3), each analysed at the nearest frequency of whole control periods, each
    point's response continued from its neighbour's orbit (a continuous law, by AD) or
    settled from the previous response, with its closed-loop verdict by ``method``
    (``"auto"``, ``"ad"``, ``"lyapunov"``, as :func:`stability` takes it) under
    ``settings`` (its ``bump_stops`` wins over ``bump_stops``;
    :mod:`cabctl.floquet.closed_loop_response`). The result's ``law``, ``method`` and
    ``closed_loop`` say so; ``ds`` and ``switch`` do not apply, ``on_plan`` gets the plan
    of the sweep's points (:func:`~cabctl.floquet.closed_loop_response.closed_loop_plan`).
    """
    pattern, axis, amplitude = _check_sine_case(pattern, axis, amplitude_m)
    f0, f1 = check_span("f_span_hz", f_span_hz, "Hz")
    if law is not None:
        return _closed_loop_response(
            params, pattern, axis, amplitude, (f0, f1), damping, law, method, settings,
            bump_stops, points, progress, on_plan,
        )  # fmt: skip
    if points is not None or method != "auto" or settings is not None:
        raise ParameterError(
            "points, method, settings: only with law (fixed dampers: continuation through folds)"
        )
    # a step below 1e-4 of the span's arclength would take a million points
    ds = check_number("ds", ds, "-", minimum=1e-4, maximum=1.0)
    k = resolve_damping(params, damping)
    if on_plan is not None:
        on_plan(branch_plan((f0, f1)))
    sine = Sine(amplitude_m=amplitude, frequency_hz=f0, pattern=pattern, axis=axis)
    P = _CabBranchMap(params, sine, k, _branch_steps(f0, f1), bool(bump_stops))
    search = _Starts(params, sine, k, bool(bump_stops), P, (f0, f1))
    return _response(params, sine, k, search.trace(f0, ds, switch, progress))


def _branch_steps(f0: float, f1: float) -> int:
    """RK4 steps per period along a frequency response over ``(f0, f1)`` [Hz]: the same
    all along, so the map is smooth in w -- the lowest frequency's, each at most
    :data:`CONTINUATION_STEP_S` long."""
    low = min(f0, f1)
    return CHUNK_STEPS * max(4, math.ceil(1.0 / low / CONTINUATION_STEP_S / CHUNK_STEPS))


def _response(params, sine: Sine, k, branch: Branch) -> FrequencyResponse:
    return FrequencyResponse(
        branch=branch,
        pattern=sine.pattern,
        axis=sine.axis,
        amplitude_m=sine.amplitude_m,
        damping=k,
        marks_hz=mode_marks(params, k),
        cab=params.name,
    )


def frequency_responses(
    params: CabParams,
    pattern: str,
    amplitudes_m,
    f_span_hz,
    damping=None,
    *,
    axis: str = "z",
    ds: float = 0.02,
    bump_stops: bool = True,
    switch: bool = True,
    lanes: bool = False,
    workers: int = 2,
    progress=False,
    on_plan=None,
) -> FrequencyResponses:
    """:func:`frequency_response` at each of ``amplitudes_m`` [m] (same cab, pattern,
    axis, span and damping), dealt out over ``workers`` processes (the ``i``-th amplitude
    to process ``i mod workers``, the compiled libraries built before they start; 1: all
    in this process), each process tracing its amplitudes one after another: each response
    is :func:`frequency_response`'s, to the bit.

    ``lanes=True``: each process traces its amplitudes side by side in the processor's
    vector lanes instead, where it has three or more (:data:`LANES_PAY_FROM`): each in a
    thread (twice the lane width of them at once, each taking the next amplitude when its
    own is done), the period maps they ask for evaluated together
    (:mod:`cabctl.floquet.lockstep`), up to :func:`~cabctl.sim.lanes.lane_width` per call,
    each lane at its own frequency (:class:`~cabctl.floquet.cab_period_map.BranchLaneMaps`).
    Each response is then :func:`frequency_response`'s to the vector math library's
    rounding (about 1e-15 relative a step; where the continuation's decisions -- a step's
    acceptance, a branch test's sign -- sit on such a margin, a point can differ). On an
    AMD EPYC core this no longer pays: a call of 4 lanes costs 2.6-2.7x a map of the
    one-run path, and four amplitudes took 0.90-1.06x the time of one after another
    (docs/performance.md); where no lane library can be had (one lane, no C compiler, a
    failed build), one after another.

    ``progress``: as :func:`frequency_response`'s, the shares of the spans covered summed
    over the amplitudes (100 for each main branch, 100 more for each way off each branch
    point); on worker processes, 100 for each response as its process ends.
    ``on_plan``: called with the :class:`~cabctl.core.work.WorkPlan` of the main branches
    (:func:`branch_plan`) once the inputs are checked, before any work.

    Returns
    -------
    FrequencyResponses
        The responses in the order of ``amplitudes_m``.
    """
    amplitudes = np.atleast_1d(np.asarray(amplitudes_m, dtype=float))
    if amplitudes.ndim != 1 or amplitudes.size == 0:
        raise ParameterError(
            f"amplitudes_m = {amplitudes_m!r} [m]: expected one amplitude or a list of them"
        )
    cases = [_check_sine_case(pattern, axis, a) for a in amplitudes]
    values, counts = np.unique(amplitudes, return_counts=True)
    repeated = values[counts > 1].tolist()
    if repeated:
        raise ParameterError(
            f"amplitudes_m = {amplitudes.tolist()!r} [m]: {repeated[0]!r} m is given more "
            "than once (the same response would be traced again)"
        )
    f0, f1 = check_span("f_span_hz", f_span_hz, "Hz")
    ds = check_number("ds", ds, "-", minimum=1e-4, maximum=1.0)
    k = resolve_damping(params, damping)
    workers = check_count("workers", workers)
    if workers > 256:
        raise ParameterError(f"workers = {workers} [-]: at most 256 processes")
    workers = min(workers, len(cases))
    if on_plan is not None:
        on_plan(branch_plan((f0, f1), responses=len(cases), workers=workers, lanes=lanes))
    how = (params, (f0, f1), k, ds, bool(bump_stops), bool(switch), bool(lanes))
    with progress_for(
        progress, 100 * len(cases), unit="% of the spans", label="frequency responses"
    ) as bar:
        if workers > 1:
            responses = _responses_in_processes(how, cases, workers, bar)
        else:
            responses = _responses_side_by_side(how, cases, ProgressParts(bar, len(cases), 100))
        bar.finish()
    return FrequencyResponses(responses)


def _responses_in_processes(how, cases, workers: int, bar) -> tuple:
    """The responses of :func:`frequency_responses` on ``workers`` processes, case ``i`` on
    process ``i mod workers``, each process's cases as :func:`_responses_side_by_side`
    traces them; ``bar`` advanced by 100 for each response as its process ends."""
    params, span, k, _, bump_stops, _, lanes = how
    groups = [list(range(j, len(cases), workers)) for j in range(workers)]
    # the libraries, built here once: the forked processes inherit them loaded
    first = Sine(
        amplitude_m=cases[0][2], frequency_hz=span[0], pattern=cases[0][0], axis=cases[0][1]
    )
    _CabBranchMap(params, first, k, _branch_steps(*span), bump_stops)
    if lanes and lane_width() > 1 and max(map(len, groups)) >= LANES_PAY_FROM:
        branch_lane_maps(params, first.axis, bump_stops, _branch_steps(*span), lane_width())
    out: list = [None] * len(cases)
    work = functools.partial(_group_responses, how)
    pool = ProcessPoolExecutor(max_workers=workers)
    with Tasks(pool, work, [[cases[i] for i in g] for g in groups]) as tasks:
        for j, responses in tasks.finished():
            for i, response in zip(groups[j], responses, strict=True):
                out[i] = response
            bar.advance(100 * len(groups[j]))
    return tuple(out)


def _group_responses(how, cases) -> tuple:
    """A worker process's cases of :func:`frequency_responses`
    (:func:`_responses_side_by_side`, no progress)."""
    return _responses_side_by_side(how, cases, ProgressParts(progress_for(None, 0), len(cases), 0))


def _responses_side_by_side(how, cases, parts) -> tuple:
    """The responses of :func:`frequency_responses` in this process, ``how`` its ``(params,
    span, k, ds, bump_stops, switch, lanes)``: in lock-step on lane maps, or one after
    another where there are none; piece ``i`` of ``parts`` gets case ``i``'s progress."""
    params, span, k, ds, bump_stops, switch, lanes = how
    f0, f1 = span
    width = lane_width() if lanes else 1
    steps = _branch_steps(f0, f1)
    maps = None
    if width > 1 and len(cases) >= LANES_PAY_FROM:  # fewer: never a call of lanes that pays
        maps, _ = branch_lane_maps(params, cases[0][1], bump_stops, steps, width)
    sines = [
        Sine(amplitude_m=a, frequency_hz=f0, pattern=pattern_, axis=axis_)
        for pattern_, axis_, a in cases
    ]
    if maps is None:
        return tuple(
            frequency_response(
                params,
                s.pattern,
                s.amplitude_m,
                span,
                k,
                axis=s.axis,
                ds=ds,
                bump_stops=bump_stops,
                switch=switch,
                progress=parts.part(i),
            )
            for i, s in enumerate(sines)
        )
    scalar = [_CabBranchMap(params, sine, k, steps, bump_stops) for sine in sines]
    # twice the lanes at once: a lane call's every lane filled while the others finish
    at_once = min(len(sines), 2 * maps.lanes)
    lockstep = Lockstep(functools.partial(_evaluate_branch_maps, maps), at_once)
    searches = [
        functools.partial(
            _Starts(params, sine, k, bump_stops, _LockstepBranchMap(P, lockstep), span).trace,
            f0,
            ds,
            switch,
            parts.part(i),
        )
        for i, (sine, P) in enumerate(zip(sines, scalar, strict=True))
    ]
    branches = run_in_lockstep(searches, lockstep)
    return tuple(_response(params, s, k, b) for s, b in zip(sines, branches, strict=True))


class _LockstepBranchMap:
    """A :class:`_CabBranchMap` whose period maps are asked of a
    :class:`~cabctl.floquet.lockstep.Lockstep` (:func:`frequency_responses`)."""

    def __init__(self, scalar: _CabBranchMap, lockstep: Lockstep):
        self.scalar, self.lockstep = scalar, lockstep
        self.n, self.steps = scalar.n, scalar.steps

    def __call__(self, x0, w):
        return self.lockstep.ask(("map", self.scalar, np.asarray(x0, dtype=float), float(w)))

    def amplitude(self, x0, w):
        return self.lockstep.ask(("amplitude", self.scalar, np.asarray(x0, dtype=float), float(w)))


#: The fewest period maps worth one call of the lanes [-]: a call of 4 lanes (the fused
#: variational step and the state map at ``w + dw``) costs 2.6-2.7x a map of the one-run
#: path (its four Jacobians of a step in lanes, the state-only map at ``w + dw``),
#: measured at 512 steps on an AMD EPYC core; fewer go one by one.
LANES_PAY_FROM = 3


def _evaluate_branch_maps(maps, requests) -> list:
    """The answers to :class:`_LockstepBranchMap` requests: the period maps with their
    monodromy and ``dx(T)/dw`` (as :meth:`_CabBranchMap.__call__`: a one-sided difference
    on the state map) in lanes, :attr:`~BranchLaneMaps.lanes` at a time -- a group of fewer
    than :data:`LANES_PAY_FROM` by the one-run map, one by one; amplitudes one by one."""
    answers: list = [None] * len(requests)
    wanted = [i for i, r in enumerate(requests) if r[0] == "map"]
    for a in range(0, len(wanted), maps.lanes):
        group = wanted[a : a + maps.lanes]
        if len(group) < LANES_PAY_FROM:
            for i in group:
                answers[i] = requests[i][1](requests[i][2], requests[i][3])
            continue
        xs = [requests[i][2] for i in group]
        ps = [requests[i][1]._p(requests[i][3]) for i in group]
        dws = [1e-7 * requests[i][3] for i in group]
        shifted = [requests[i][1]._p(requests[i][3] + dw) for i, dw in zip(group, dws, strict=True)]
        variational = maps.evaluate("variational", xs, ps)
        moved = maps.evaluate("states", xs, shifted)
        for i, (xT, M), xd, dw in zip(group, variational, moved, dws, strict=True):
            answers[i] = (xT, M, (xd - xT) / dw)
    for i, (kind, scalar, x0, w) in enumerate(requests):
        if kind == "amplitude":
            answers[i] = scalar.amplitude(x0, w)
    return answers


def _closed_loop_response(
    params, pattern, axis, amplitude, span, damping, law, method, settings, bump_stops, points,
    progress, on_plan,
) -> FrequencyResponse:  # fmt: skip
    """:func:`frequency_response` under ``law``: the closed loop's stepped sine."""
    if damping is not None:
        raise ParameterError(
            f"damping = {damping!r} with law = {describe(law)}: the law sets the damping; "
            "give one or the other"
        )
    law = as_law(law).for_analysis()
    resolve_method(law, method)  # a bad method named before any work
    settings = RunSettings(bump_stops=bump_stops) if settings is None else settings
    settings = RunSettings.resolve(settings)
    f = stepped_frequencies(span, points, settings.period)
    sine = Sine(amplitude_m=amplitude, frequency_hz=float(f[0]), pattern=pattern, axis=axis)
    (up, up_points), (down, down_points), how = closed_loop_sweeps(
        params, sine, law, f, method=method, settings=settings, progress=progress, on_plan=on_plan
    )
    k = np.asarray(law.initial_damping(params), dtype=float)
    return FrequencyResponse(
        branch=dataclasses.replace(up, secondary=(down,)),
        pattern=pattern,
        axis=axis,
        amplitude_m=amplitude,
        damping=k,
        marks_hz=mode_marks(params, k),
        cab=params.name,
        law=describe(law),
        method=how,
        closed_loop=(up_points, down_points),
        control_period_s=float(settings.period),
    )


#: Frequencies a frequency response tries across its span for an orbit to start from, or
#: to restart from past a failure of the continuation [-]: every 1/50 of the span.
START_TRIES = 50

#: Restarts past failures of the continuation at most, per frequency response [-].
MAX_RESTARTS = 3


class _Starts:
    """Where a frequency response starts, and restarts past a failure: the first frequency,
    stepping by 1/:data:`START_TRIES` of the span, at which :func:`stability` finds the
    orbit the cab settles to and the branch map's Newton refines it."""

    def __init__(self, params, sine: Sine, k, bump_stops: bool, P, span):
        self.params, self.sine, self.k, self.bump_stops, self.P = params, sine, k, bump_stops, P
        self.f0, self.f1 = span
        self.step = (self.f1 - self.f0) / START_TRIES
        self.failures: list[BranchFailure] = []

    def find(self, f_from: float):
        """``(f [Hz], x0)`` of the first frequency from ``f_from`` towards the span's end
        with an orbit, or None; each frequency without one recorded in :attr:`failures`."""
        for m in range(START_TRIES + 1):
            f = f_from + m * self.step
            if (f - self.f1) * (self.f1 - self.f0) > 1e-12 * abs(self.f1 - self.f0):
                break
            w = 2 * math.pi * f
            try:
                orbit = stability(
                    self.params,
                    dataclasses.replace(self.sine, frequency_hz=f),
                    self.k,
                    bump_stops=self.bump_stops,
                ).orbit
                return f, orbit_at(self.P, orbit.x0, w, tol=1e-9)
            except NoVerdictError as e:
                self.failures.append(BranchFailure(w, f"no start at {f:.5g} Hz: {e}"))
        return None

    def trace(self, f_start: float, ds: float, switch: bool, progress) -> Branch:
        """The main branch from the first frequency with an orbit, and the branches
        restarted past each failure of the corrector (at most :data:`MAX_RESTARTS`) among
        its secondary ones; every failure in the main branch's ``failures``."""
        w1 = 2 * math.pi * self.f1
        found = self.find(f_start)
        if found is None:
            reason = (
                f"no orbit at the start: none found at any of {START_TRIES + 1} frequencies "
                f"from {self.f0:g} to {self.f1:g} Hz (each one's reason in failures)"
            )
            return dataclasses.replace(
                empty_branch(12, 2 * math.pi * f_start, reason),
                failures=tuple(self.failures),
            )
        f, x = found
        main = trace_branch(
            self.P,
            12,
            2 * math.pi * f,
            w1,
            x,
            ds=ds,
            tol=1e-9,
            switch=switch,
            progress=progress,
            label="frequency response",
        )
        if f != f_start:
            main = dataclasses.replace(
                main, start=f"orbit at {f:.5g} Hz, the first frequency from {f_start:g} Hz with one"
            )
        extra, current = [], main
        for _ in range(MAX_RESTARTS):
            if not current.end.startswith("corrector failed"):
                break
            failed_hz = current.failures[-1].omega / (2 * math.pi)
            found = self.find(failed_hz + self.step)
            if found is None:
                break
            f, x = found
            current = trace_branch(
                self.P, 12, 2 * math.pi * f, w1, x, ds=ds, tol=1e-9, switch=switch
            )
            start = f"restarted at {f:.5g} Hz past the failure at {failed_hz:.5g} Hz"
            extra += [dataclasses.replace(current, start=start, secondary=()), *current.secondary]
        return dataclasses.replace(
            main,
            secondary=(*main.secondary, *extra),
            failures=(*self.failures, *main.failures),
        )


def stepped_sine_response(
    params: CabParams,
    pattern: str,
    amplitude_m: float,
    frequencies_hz,
    damping=None,
    *,
    axis: str = "z",
    settle_periods: int = 40,
    bump_stops: bool = True,
):
    """The rig's view of a frequency response, by simulation (:func:`cabctl.simulate`, its
    own 1 ms steps): a steady sine of ``amplitude_m`` [m] with the frame ``pattern`` stepped
    up through ``frequencies_hz`` (increasing) [Hz] from rest and back down, each step
    ``settle_periods`` periods long and starting from the previous step's end state, so
    the jumps at the folds and their hysteresis show as a test bench records them.

    Returns
    -------
    cabctl.floquet.SteppedSine
        ``omega_*`` [rad/s]; ``amplitude_*`` half the peak-to-peak over each step's last
        period of each of :data:`RESPONSE_ROWS` (columns).
    """
    pattern, axis, amplitude = _check_sine_case(pattern, axis, amplitude_m)
    f = np.asarray(frequencies_hz, dtype=float).ravel()
    if f.size < 2 or not np.all(np.isfinite(f)) or np.any(np.diff(f) <= 0) or f[0] <= 0:
        raise ParameterError(
            f"frequencies_hz = {frequencies_hz!r}: expected at least 2 increasing positive "
            "values [Hz]"
        )
    periods = check_number("settle_periods", settle_periods, "-", positive=True)
    law = Passive(k_z=tuple(float(v) for v in resolve_damping(params, damping)))
    sine = Sine(amplitude_m=amplitude, frequency_hz=float(f[0]), pattern=pattern, axis=axis)

    def sweep(order, x):
        amps = []
        for fk in order:
            step = dataclasses.replace(sine, frequency_hz=float(fk), ramp_s=0.0)
            run = simulate(params, step, law, t_end=int(periods) / fk, x0=x, bump_stops=bump_stops)
            last = np.asarray(run.t) >= run.t[-1] - 1.0 / fk
            rows = [np.asarray(run.x)[last, i] for i in range(len(STATES))]
            rows += [np.asarray(run.outputs[r])[last] for r in RESPONSE_ROWS[len(STATES) :]]
            amps.append([0.5 * np.ptp(r) for r in rows])
            x = np.array(run.x[-1])
        return np.array(amps), x

    up, x = sweep(f, None)
    down, _ = sweep(f[::-1], x)
    w = 2 * math.pi * f
    return SteppedSine(w, up, w[::-1].copy(), down)
