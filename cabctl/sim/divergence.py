"""The run's checks: the first recorded row beyond a cab's limits, and the limit ratio.

:func:`limit_ratio`, inside the compiled step, reduces the limits of
:mod:`cabctl.cab.state_limits` to one number per recorded row (> 1: beyond), the column a
run's check reads and the peak a sweep keeps (a run beyond 1 is flagged diverged);
:func:`divergence` finds the first row beyond and says what (the engine raises
SimulationError).
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

import casadi as ca
import numpy as np

from cabctl.cab.params import CabParams
from cabctl.cab.state_limits import (
    ANGLES,
    STATE_BOUNDS,
    VELOCITIES,
    bounds,
    degrees_text,
    stroke_reason,
)
from cabctl.core.signals import MOUNT_NAMES, STATES

__all__ = ["RowScan", "Violation", "divergence", "limit_ratio"]


@dataclass(frozen=True)
class Violation:
    """The first recorded row beyond a limit (:func:`divergence`).

    Attributes
    ----------
    row : int
        Its index among the rows checked (``len(rows)``: the state after them).
    what : str
        The quantity, its value and the limit it passed.
    state : ndarray
        The state there (12).
    """

    row: int
    what: str
    state: np.ndarray

    def message(self, t: float) -> str:
        """``simulation diverged at t = ... s: <what>; state ...``."""
        state = ", ".join(f"{n} = {v:.4g}" for n, v in zip(STATES, self.state, strict=True))
        return f"simulation diverged at t = {t:.4f} s: {self.what}; state: {state}"


class RowScan:
    """The fast path of :func:`divergence` for recorded rows of one layout.

    The bounded states (roll, pitch, velocities, rates: columns 3 .. 11) and the strokes
    (columns ``strokes_at`` .. ``strokes_at + 3``, if given) are one span of each row. The
    scan copies that span into a contiguous buffer (one strided copy: numpy reductions
    over a few strided columns pay per row, not per value), takes its magnitude and
    compares it with each column's limit, tiled (inf for the columns in between): no
    element beyond clears the rows. The strokes are compared with their nearer bound, a
    sufficient test for asymmetric ones. A NaN compares false; it never leaves the state
    once there, so a finite ``final`` state is what rules it out. Buffers are per thread
    (engines are shared between threads).

    Parameters
    ----------
    params : CabParams
        The cab.
    strokes_at : int, optional
        Column of the first stroke (mount order); None: states only.
    rows : int
        Rows of the largest block scanned (the limits are tiled for it).
    """

    def __init__(self, params: CabParams, strokes_at: int | None = None, rows: int = 1000):
        self.params = params
        self.strokes_at = strokes_at
        b = bounds(params)
        self.stop = 12 if strokes_at is None else max(12, strokes_at + 4)
        limit = np.full(self.stop - 3, np.inf)
        limit[:9] = b.state[3:12]
        if strokes_at is not None:
            limit[strokes_at - 3 : strokes_at + 1] = np.minimum(-b.stroke_min, b.stroke_max)
        self.limits = np.ascontiguousarray(np.tile(limit, (max(rows, 1), 1)))
        self._local = threading.local()

    def clear(self, rows: np.ndarray, final: np.ndarray) -> bool:
        """Whether ``rows`` and ``final`` are certainly within every limit."""
        if not np.isfinite(final).all():
            return False
        n = len(rows)
        if n > len(self.limits):
            return False  # a block larger than planned: the exact scan decides
        local = self._local
        if getattr(local, "block", None) is None:
            local.block = np.empty_like(self.limits)
            local.beyond = np.empty(self.limits.shape, dtype=bool)
        block, beyond = local.block[:n], local.beyond[:n]
        np.copyto(block, rows[:, 3 : self.stop])
        np.abs(block, out=block)
        return not np.greater(block, self.limits[:n], out=beyond).any()


def divergence(
    rows: np.ndarray,
    final: np.ndarray,
    params: CabParams,
    strokes_at: int | None = None,
    scan: RowScan | None = None,
) -> Violation | None:
    """The first of the recorded ``rows`` beyond a limit, or ``final`` (12, the state after
    them) non-finite; None if all are within.

    ``rows`` (n, >= 12) hold the state in their first 12 columns and, from column
    ``strokes_at`` on, the four strokes [m] (None: not recorded, not checked). ``scan``
    (:class:`RowScan` of the same layout) is a fast path tried first; without it every row
    is scanned.
    """
    if scan is not None and scan.clear(rows, final):
        return None
    b = bounds(params)
    states = rows[:, :12]
    bad = ~np.isfinite(states) | (np.abs(states) > b.state)
    strokes = None if strokes_at is None else rows[:, strokes_at : strokes_at + 4]
    if strokes is not None:
        bad_strokes = ~np.isfinite(strokes) | (strokes < b.stroke_min) | (strokes > b.stroke_max)
        beyond = bad.any(axis=1) | bad_strokes.any(axis=1)
    else:
        beyond = bad.any(axis=1)
    if not beyond.any():
        if np.isfinite(final).all():
            return None
        j = int(np.argmax(~np.isfinite(final)))
        return Violation(len(states), f"state {STATES[j]} = {final[j]}", np.array(final))
    r = int(np.argmax(beyond))
    x = np.array(states[r])
    if not np.isfinite(x).all():
        j = int(np.argmax(~np.isfinite(x)))
        return Violation(r, f"state {STATES[j]} = {x[j]}", x)
    if strokes is not None:
        for i in range(4):
            if not np.isfinite(strokes[r, i]):
                return Violation(r, f"stroke {MOUNT_NAMES[i]} = {strokes[r, i]}", x)
            reason = stroke_reason(params, i, float(strokes[r, i]))
            if reason:
                return Violation(r, reason, x)
    j = int(np.argmax(bad[r]))
    name = STATES[j]
    if name in ANGLES:
        motion, limit = ANGLES[name]
        what = (
            f"{motion} {name} = {np.degrees(x[j]):.1f} deg beyond the cab's limit of "
            f"+-{degrees_text(limit)}"
        )
    else:
        unit = "m/s" if name in VELOCITIES else "rad/s"
        what = f"{name} = {x[j]:.4g} {unit} beyond the limit of +-{b.state[j]:g} {unit}"
    return Violation(r, what, x)


def limit_ratio(x, strokes, params: CabParams, inverse_strokes=None):
    """The largest ratio of a bounded state or a stroke to its limit (> 1: beyond), on
    CasADi symbols: recorded per row by the compiled step (the one column the run's check
    reads) and kept as a peak by a sweep's metrics step.

    ``x`` is the state (12), ``strokes`` the four strokes [m]; ``inverse_strokes``, the
    inverses of :class:`Bounds`'s ``(stroke_max, stroke_min)`` [1/m] (symbols of a parametric
    step, :mod:`cabctl.cab.vector`), default ``params``'s. Branch-free selects, as the
    model's end stops (no libm ``fmax``). A NaN compares false and may not show here: the
    checks rule it out from the state (a NaN never leaves it once there).
    """
    b = bounds(params) if inverse_strokes is None else None
    terms = [
        ca.fabs(x[j]) * (1.0 / STATE_BOUNDS[j]) for j in range(12) if np.isfinite(STATE_BOUNDS[j])
    ]
    if inverse_strokes is None:
        inverse_strokes = (1.0 / b.stroke_max, 1.0 / b.stroke_min)
    inverse_max, inverse_min = inverse_strokes
    for i in range(4):
        u = strokes[i]
        terms.append(ca.if_else(u > 0, u * inverse_max[i], u * inverse_min[i]))
    peak = terms[0]
    for term in terms[1:]:
        peak = ca.if_else(term > peak, term, peak)
    return peak
