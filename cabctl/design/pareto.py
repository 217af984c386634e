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


def pareto_front(values, names, senses) -> ParetoFront:
    """The :class:`ParetoFront` of ``values`` (designs x objectives) with the objectives'
    ``names`` and ``senses`` (:func:`pareto_mask`)."""
    v = np.asarray(values, dtype=float)
    names = tuple(str(n) for n in names)
    if len(names) != (v.shape[1] if v.ndim == 2 else -1):
        raise ParameterError(f"names = {names!r}: expected one name per objective")
    mask = pareto_mask(v, senses)
    return ParetoFront(values=v, names=names, senses=tuple(senses), on_front=mask)
