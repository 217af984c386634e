"""Pareto fronts of design trade-offs: which designs no other design beats on every
objective at once.

A design ``a`` *dominates* ``b`` when it is at least as good on every objective and better on
one. The front is the set of designs nothing dominates. Objectives are minimised or
maximised (``senses``); a design with a NaN objective (a diverged run) is on no front and
dominates nothing. :func:`pareto_mask` sorts by the first objective and sweeps, comparing
each design with the front found so far only, so its cost grows with the number of designs
times the size of the front, not with the square of the designs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cabctl.core.errors import ParameterError
from cabctl.core.plotting import new_figure
from cabctl.core.units import display

__all__ = ["SENSES", "ParetoFront", "pareto_front", "pareto_mask"]

#: The two senses an objective can have.
SENSES = ("min", "max")


def _oriented(values, senses) -> np.ndarray:
    """``values`` (designs x objectives) with every objective turned into one to minimise."""
    v = np.asarray(values, dtype=float)
    if v.ndim != 2 or v.shape[1] < 1:
        raise ParameterError(
            f"values: expected a 2-D array, designs x objectives, got shape {v.shape}"
        )
    senses = tuple(senses)
    if len(senses) != v.shape[1] or any(s not in SENSES for s in senses):
        raise ParameterError(
            f"senses = {senses!r}: expected one of {SENSES} per objective ({v.shape[1]})"
        )
    return v * np.array([1.0 if s == "min" else -1.0 for s in senses])


def pareto_mask(values, senses) -> np.ndarray:
    """Which designs are on the Pareto front.

    Parameters
    ----------
    values : array_like, shape (designs, objectives)
        The objectives of each design (any units; NaN: the design failed).
    senses : sequence of str
        ``"min"`` or ``"max"`` for each objective.

    Returns
    -------
    ndarray of bool, shape (designs,)
        True for the designs no other design dominates. Designs with equal objectives are
        all on the front (none dominates the other).
    """
    v = _oriented(values, senses)
    finite = np.all(np.isfinite(v), axis=1)
    index = np.nonzero(finite)[0]
    order = index[np.lexsort(v[index].T[::-1])]  # by the first objective, then the next
    front: list[int] = []
    for i in order:
        vi = v[i]
        dominated = False
        for j in front:
            vj = v[j]
            if np.all(vj <= vi) and np.any(vj < vi):
                dominated = True
                break
        if not dominated:
            front.append(i)
    mask = np.zeros(len(v), dtype=bool)
    mask[front] = True
    return mask


@dataclass(frozen=True, eq=False)
class ParetoFront:
    """The Pareto front of a set of designs.

    Attributes
    ----------
    values : ndarray (designs, objectives)
        The objectives of every design.
    names : tuple of str
        The objectives' names, with their units (``"seat a_v [m/s²]"``).
    senses : tuple of str
        ``"min"`` or ``"max"`` per objective.
    on_front : ndarray of bool (designs,)
        Which designs are on the front.
    """

    values: np.ndarray
    names: tuple[str, ...]
    senses: tuple[str, ...]
    on_front: np.ndarray

    @property
    def indices(self) -> np.ndarray:
        """The designs on the front, in the order of the first objective."""
        idx = np.nonzero(self.on_front)[0]
        return idx[np.argsort(self.values[idx, 0], kind="stable")]

    def table(self, labels=None) -> list[dict]:
        """The front's designs as rows ``{"design": label, <name>: value, ...}``."""
        labels = list(range(len(self.values))) if labels is None else list(labels)
        return [
            {"design": labels[i], **dict(zip(self.names, map(float, self.values[i]), strict=True))}
            for i in self.indices
        ]

    def plot(self, x: int = 0, y: int = 1, ax=None):
        """Objective ``y`` against objective ``x``: every design faint, the front's designs
        solid and joined in the order of ``x``."""
        if ax is None:
            ax = new_figure(7.0, 5.5).subplots()
        v = self.values
        ax.plot(v[:, x], v[:, y], "o", color="0.6", alpha=0.35, ms=4, label="dominated")
        front = self.indices
        front = front[np.argsort(v[front, x], kind="stable")]
        ax.plot(v[front, x], v[front, y], "o-", color="tab:red", ms=5, label="Pareto front")
        ax.set_xlabel(f"{self.names[x]} ({self.senses[x]})")
        ax.set_ylabel(f"{self.names[y]} ({self.senses[y]})")
        ax.grid(True, alpha=0.3)
        ax.legend()
        return ax.figure

    @property
    def knee(self) -> int | None:
        """The front's design nearest the ideal point (the best value of every objective)
        once each objective is scaled to the front's range: the balanced compromise; None
        for an empty front."""
        front = self.indices
        if front.size == 0:
            return None
        v = _oriented(self.values[front], self.senses)  # every objective minimised
        span = np.ptp(v, axis=0)
        scaled = (v - v.min(axis=0)) / np.where(span > 0, span, 1.0)
        return int(front[int(np.argmin(np.linalg.norm(scaled, axis=1)))])

    def best(self) -> dict[str, int]:
        """Objective name -> the design with its best value (among the designs with every
        objective defined)."""
        v = _oriented(self.values, self.senses)
        finite = np.isfinite(v).all(axis=1)
        out = {}
        for k, name in enumerate(self.names):
            if finite.any():
                column = np.where(finite, v[:, k], np.inf)
                out[name] = int(np.argmin(column))
        return out

    def plot_matrix(self, labels=None, default=None):
        """Every pair of objectives, in engineering units (:func:`cabctl.core.units.display`:
        strokes in mm, angles in deg): every design faint, the front solid, and marked in
        every panel the default design (``default``: its objective values, in the order of
        ``names`` [SI]), the best design of each objective and the knee
        (:attr:`knee`), named in the legend by their ``labels`` (one per design: a mapping
        of swept name -> value, or text).

        Returns
        -------
        matplotlib.figure.Figure
            ``k - 1`` by ``k - 1`` panels for ``k`` objectives (the lower triangle).
        """
        k = len(self.names)
        if k < 2:
            raise ParameterError(f"names = {self.names!r}: a Pareto plot needs 2 objectives")
        shown = [display(n) for n in self.names]
        scale = np.array([f for _, _, f in shown])
        v = self.values * scale
        axis_label = [f"{lab} [{u}] ({sense})" if u else f"{lab} ({sense})"
                      for (lab, u, _), sense in zip(shown, self.senses, strict=True)]  # fmt: skip
        size = 4.2 * (k - 1) + 2.5
        fig = new_figure(size, 4.2 * (k - 1))
        grid = np.atleast_2d(fig.subplots(k - 1, k - 1, squeeze=False))
        front = self.indices
        marks = [("knee", self.knee, "D", "black")] if self.knee is not None else []
        colours = ("tab:blue", "tab:green", "tab:purple", "tab:orange", "tab:brown")
        for n, (name, i) in enumerate(self.best().items()):
            marks.append((f"best {display(name)[0]}", i, "^", colours[n % len(colours)]))
        for r in range(k - 1):
            for c in range(k - 1):
                ax = grid[r, c]
                if c > r:
                    ax.set_visible(False)
                    continue
                x, y = c, r + 1
                ax.plot(v[:, x], v[:, y], "o", color="0.6", alpha=0.35, ms=4, label="dominated")
                order = front[np.argsort(v[front, x], kind="stable")]
                ax.plot(v[order, x], v[order, y], "o-", color="tab:red", ms=5, label="Pareto front")
                for text, i, marker, colour in marks:
                    ax.plot(v[i, x], v[i, y], marker, color=colour, ms=9, mfc="none", mew=2,
                            label=f"{text}: {_label(labels, i)}")  # fmt: skip
                if default is not None:
                    d = np.asarray(default, dtype=float) * scale
                    ax.plot(d[x], d[y], "*", color="black", ms=14, label="the default design")
                ax.set_xlabel(axis_label[x])
                ax.set_ylabel(axis_label[y])
                ax.grid(True, alpha=0.3)
        handles, texts = grid[0, 0].get_legend_handles_labels()
        fig.legend(handles, texts, loc="outside right upper", fontsize=8)
        fig.suptitle(f"Pareto front: {len(front)} of {len(v)} designs, {k} objectives")
        return fig


def _label(labels, i: int) -> str:
    """Design ``i`` as text: its label's swept values (``y = 0.65, volume = 0.0025``)."""
    if labels is None:
        return f"design {i}"
    label = labels[i]
    if isinstance(label, dict):
        return ", ".join(
            f"{name.rsplit('.', 1)[-1]} = "
            + (f"{value:g}" if isinstance(value, int | float) else str(value))
            for name, value in label.items()
        )
    return str(label)


def pareto_front(values, names, senses) -> ParetoFront:
    """The :class:`ParetoFront` of ``values`` (designs x objectives) with the objectives'
    ``names`` and ``senses`` (:func:`pareto_mask`)."""
    v = np.asarray(values, dtype=float)
    names = tuple(str(n) for n in names)
    if len(names) != (v.shape[1] if v.ndim == 2 else -1):
        raise ParameterError(f"names = {names!r}: expected one name per objective")
    mask = pareto_mask(v, senses)
    return ParetoFront(values=v, names=names, senses=tuple(senses), on_front=mask)
