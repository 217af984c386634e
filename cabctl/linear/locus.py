"""Poles versus damper setting: the root locus of the semi-active damping ``k_z``.

Every damper is set to the same fraction ``s`` of its own range,
``k_z,i = k_min,i + s (k_max,i - k_min,i)``, ``s`` from 0 to 1. The eigenvalues are
followed from one setting to the next by minimum-distance assignment, so each branch is one
mode; a branch is named by its dominant motion at ``k_min``.
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment

from cabctl.cab.params import CabParams, check_params
from cabctl.core.errors import ParameterError
from cabctl.core.plotting import MODEL_NAMES, MOTION_COLOURS, damping_ratio_rays, new_figure
from cabctl.core.validation import check_number
from cabctl.core.work import WorkPlan
from cabctl.linear.models import check_model, second_order
from cabctl.linear.modes import modes_of

__all__ = ["MAX_STEPS", "SECONDS_PER_STEP", "DampingLocus", "damping_locus"]


@dataclass(frozen=True)
class DampingLocus:
    """Poles of the cab for damper settings across ``k_min .. k_max``.

    Attributes
    ----------
    fraction : ndarray, shape (n,)
        Setting ``s`` of the dampers within their range [-].
    damping : ndarray, shape (n, 4)
        Damping coefficient of each mount [N s/m].
    poles : ndarray, shape (n, b)
        One column per branch with ``Im s >= 0`` at ``k_min`` [rad/s].
    partner_poles : ndarray, shape (n, b)
        The other pole of each branch's pair: the track that starts at the conjugate of
        the branch's pole [rad/s]. While the pair oscillates it is the conjugate; once the
        damping overdamps it, the pair's two poles are real and distinct, the branch
        following one of them.
    labels : tuple of str
        Dominant motion of each branch at ``k_min``.
    model : str
        The linear model used.
    """

    fraction: np.ndarray
    damping: np.ndarray
    poles: np.ndarray
    partner_poles: np.ndarray
    labels: tuple[str, ...]
    model: str

    @property
    def mean_damping(self) -> np.ndarray:
        """Mean damping coefficient over the mounts at each setting [N s/m]."""
        return self.damping.mean(axis=1)

    @property
    def natural_frequency_hz(self) -> np.ndarray:
        """The pair's natural frequency ``sqrt(p q) / 2 pi`` [Hz], shape (n, b): ``|p| / 2
        pi`` while it oscillates, and, overdamped, the geometric mean of its two real
        poles (continuous through the change; one real pole alone would read as a jump)."""
        return np.sqrt(np.abs(self.poles * self.partner_poles)) / (2 * np.pi)

    @property
    def damping_ratio(self) -> np.ndarray:
        """The pair's damping ratio ``-(p + q) / (2 sqrt(p q))`` [-], shape (n, b):
        ``-Re p / |p|`` while it oscillates, above 1 once overdamped."""
        pair_sum = (self.poles + self.partner_poles).real
        return -pair_sum / (2 * np.sqrt(np.abs(self.poles * self.partner_poles)))

    @property
    def overdamped(self) -> np.ndarray:
        """Where a pair's two poles are real, shape (n, b)."""
        tol = 1e-9 * np.abs(self.poles)
        return (np.abs(self.poles.imag) <= tol) & (np.abs(self.partner_poles.imag) <= tol)

    def to_dict(self) -> dict:
        """JSON-ready summary: per branch, frequency and damping ratio at both ends and the
        best setting."""
        zeta, f_n = self.damping_ratio, self.natural_frequency_hz
        branches = []
        for j, label in enumerate(self.labels):
            best = int(np.argmax(np.minimum(zeta[:, j], 1.0)))  # the first critical setting
            ends = (self.poles[-1, j], self.partner_poles[-1, j])
            real_hz = sorted(float(abs(p.real) / (2 * np.pi)) for p in ends)
            branches.append(
                {
                    "motion": label,
                    "natural_frequency_hz_at_k_min": float(f_n[0, j]),
                    "natural_frequency_hz_at_k_max": float(f_n[-1, j]),
                    "overdamped_at_k_max": bool(self.overdamped[-1, j]),
                    "real_poles_hz_at_k_max": real_hz if self.overdamped[-1, j] else None,
                    "damping_ratio_at_k_min": float(zeta[0, j]),
                    "damping_ratio_at_k_max": float(zeta[-1, j]),
                    "best_fraction": float(self.fraction[best]),
                    "best_damping_ratio": float(zeta[best, j]),
                }
            )
        return {
            "model": self.model,
            "k_min_n_s_m": self.damping[0].tolist(),
            "k_max_n_s_m": self.damping[-1].tolist(),
            "branches": branches,
        }

    def plot(self):
        """The locus in the s-plane (coloured by motion) and the pairs' damping ratio versus
        ``k_z`` (above 1 where a pair is overdamped: two real poles)."""
        fig = new_figure(13.0, 6.0)
        ax_s, ax_z = fig.subplots(1, 2)
        radius = np.abs(self.poles).max() * 1.05
        damping_ratio_rays(ax_s, radius=radius)
        k_mean = self.mean_damping / 1e3
        for j, label in enumerate(self.labels):
            colour = MOTION_COLOURS[label]
            branch = self.poles[:, j]
            ax_s.plot(branch.real, branch.imag, color=colour, lw=1.5)
            ax_s.plot(branch.real[0], branch.imag[0], "o", color=colour, mfc="none")
            ax_s.plot(branch.real[-1], branch.imag[-1], "s", color=colour)
            ax_z.plot(k_mean, self.damping_ratio[:, j], color=colour, label=label)
        for label in dict.fromkeys(self.labels):
            ax_s.plot([], [], color=MOTION_COLOURS[label], label=label)
        ax_s.plot([], [], "o", color="k", mfc="none", label="k_min")
        ax_s.plot([], [], "s", color="k", label="k_max")
        ax_s.axvline(0.0, color="k", lw=0.8)
        ax_s.set_xlabel("Re s [1/s]")
        ax_s.set_ylabel("Im s [rad/s]")
        ax_s.set_title("Poles versus damper setting k_z")
        ax_s.legend(fontsize=8, loc="upper left")
        ax_s.grid(True, alpha=0.3)
        if self.damping_ratio.max() > 1.0:
            ax_z.axhline(1.0, color="k", lw=0.8, ls="--", label="ζ = 1: overdamped above")
        ax_z.set_xlabel("mean damper coefficient k_z [kN s/m]")
        ax_z.set_ylabel("damping ratio ζ [-]")
        ax_z.set_title("Modal damping versus k_z")
        ax_z.grid(True, alpha=0.3)
        ax_z.legend(fontsize=8)
        fig.suptitle(f"Damping locus ({MODEL_NAMES.get(self.model, self.model)} model)")
        return fig


#: Most damper settings of one locus [-] (about 10 s of eigenvalue problems).
MAX_STEPS = 10_000


#: Wall-clock time of one damper setting of a locus [s]: 4.0-4.2 ms on a two-core machine.
SECONDS_PER_STEP = 4.2e-3


def damping_locus(
    params: CabParams, steps: int = 61, model: str = "general", *, on_plan=None
) -> DampingLocus:
    """Follow the cab's poles as every damper goes from ``k_min`` to ``k_max``.

    Parameters
    ----------
    p : CabParams
        The cab; its mounts' ``damping_min`` / ``damping_max`` give the range.
    steps : int
        Number of settings, 2 .. :data:`MAX_STEPS` (each is an eigenvalue problem and a
        pole assignment: :data:`SECONDS_PER_STEP`).
    model : str
        ``"general"`` or ``"eq10"``.
    on_plan : callable, optional
        Called with the :class:`~cabctl.core.work.WorkPlan` once the inputs are checked,
        before any work; it may raise to refuse it (the command line's ``--max-hours`` and
        ``--dry-run``).
    """
    params = check_params(params)
    model = check_model(model)
    if isinstance(steps, float) and steps.is_integer():
        steps = int(steps)
    if isinstance(steps, bool) or not isinstance(steps, numbers.Integral):
        raise ParameterError(f"steps = {steps!r}: expected a whole number of settings [-]")
    steps = int(check_number("steps", steps, "-", minimum=2, maximum=MAX_STEPS))
    if on_plan is not None:
        on_plan(WorkPlan("locus", steps, "damper settings", steps * SECONDS_PER_STEP))
    fraction = np.linspace(0.0, 1.0, steps)
    k_min, k_max = params.damping_min, params.damping_max
    damping = k_min + np.outer(fraction, k_max - k_min)

    def eigenvalues(k):
        return np.linalg.eigvals(second_order(params.with_damping(k), model).state_matrix())

    tracks = np.empty((steps, 12), dtype=complex)
    tracks[0] = eigenvalues(damping[0])
    for i in range(1, steps):
        current = eigenvalues(damping[i])
        cost = np.abs(tracks[i - 1][:, None] - current[None, :])
        _, col = linear_sum_assignment(cost)
        tracks[i] = current[col]

    start = modes_of(second_order(params.with_damping(damping[0]), model))
    keep, partners, labels = [], [], []
    for mode in start:
        j = int(np.argmin(np.abs(tracks[0] - mode.pole)))
        distance = np.abs(tracks[0] - np.conj(mode.pole))
        distance[j] = np.inf  # a real start pole's partner is another track
        keep.append(j)
        partners.append(int(np.argmin(distance)))
        labels.append(mode.motion)
    return DampingLocus(
        fraction=fraction,
        damping=damping,
        poles=tracks[:, keep],
        partner_poles=tracks[:, partners],
        labels=tuple(labels),
        model=start.model,
    )
