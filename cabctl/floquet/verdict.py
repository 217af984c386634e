"""Why there is no Floquet verdict: the reasons, and the evidence that a response is not
periodic.

A Floquet verdict needs a periodic orbit of the forcing period. Where none is found, the
reason is one of :data:`NO_VERDICT_KINDS`:

``"not periodic"``
    The response the system settles to does not repeat: quasi-periodic (a secondary
    oscillation at a frequency incommensurate with the forcing, its stroboscopic samples on
    a closed curve) or irregular (chaotic, or a transient slower than the samples). The
    evidence (:class:`Recurrence`) is the spread of the stroboscopic samples ``x(nT)`` (the
    Poincare section) against the response's amplitude, their closest return and their
    spectrum's strongest line.
``"subharmonic"``
    The response repeats every ``k > 1`` forcing periods (a period doubling's period-2
    response, for one): the orbit of the forcing period, if there is one, is unstable and
    Newton's method did not find it.
``"diverged"``
    The response from rest went non-finite: the model left its domain.
``"search failed"``
    The response settles to a periodic one (or the evidence is not conclusive), but
    Newton's method did not converge; the reason gives its final residual.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = [
    "DIVERGED",
    "LINE_SHARE",
    "NOT_PERIODIC",
    "NO_VERDICT_KINDS",
    "PERIODIC_SPREAD",
    "RETURN_TOLERANCE",
    "SEARCH_FAILED",
    "SUBHARMONIC",
    "NoVerdict",
    "Recurrence",
    "recurrence",
]

NOT_PERIODIC = "not periodic"
SUBHARMONIC = "subharmonic"
DIVERGED = "diverged"
SEARCH_FAILED = "search failed"

#: The kinds of a missing verdict (module docstring).
NO_VERDICT_KINDS = (NOT_PERIODIC, SUBHARMONIC, DIVERGED, SEARCH_FAILED)

#: A spread of the stroboscopic samples up to this share of the response's amplitude is a
#: periodic response of the forcing period [-] (a settled orbit's samples differ by
#: round-off, 1e-15 of it, measured on the default cab).
PERIODIC_SPREAD = 1e-6

#: Samples ``k`` periods apart that all agree to this share of the amplitude repeat with
#: period ``k`` [-].
RETURN_TOLERANCE = 1e-3

#: The samples are quasi-periodic when their three strongest spectral lines (each with its
#: two neighbouring bins, the Hann window's main lobe) hold at least this share of their
#: variance; broadband samples, chaotic ones, hold less [-].
LINE_SHARE = 0.9


@dataclass(frozen=True)
class Recurrence:
    """The stroboscopic samples ``x(nT)`` of a response, as evidence of whether it is
    periodic (:func:`recurrence`).

    Attributes
    ----------
    periods : int
        Samples analysed [periods].
    spread : float
        Poincare-section spread: the largest, over the states, of the samples' range over
        twice the state's amplitude within a period [-]; 0 for a response of the forcing
        period.
    closest_return : float
        The smallest, over the lags ``k = 1 .. max_lag``, of the largest ``|x_(n+k) -
        x_n|`` over twice the amplitude [-]: near 0 for a response of period ``k T``.
    return_lag : int
        The lag of the closest return [periods].
    line_frequency : float
        The strongest line of the samples' spectrum, in cycles per forcing period [-]: a
        secondary oscillation's frequency as a share of the forcing's (0 to 0.5).
    line_share : float
        The share of the samples' variance in their three strongest lines [-]
        (:data:`LINE_SHARE`).
    converging : bool
        Whether the samples' changes from one period to the next shrink tenfold over the
        samples: still settling to a periodic response.
    returning : bool
        Whether their differences at the lag of the closest return shrink tenfold over the
        samples: still settling to a response of that period.
    """

    periods: int
    spread: float
    closest_return: float
    return_lag: int
    line_frequency: float
    line_share: float
    converging: bool
    returning: bool = False

    @property
    def kind(self) -> str:
        """``"periodic"`` (of the forcing period, or still settling to it),
        ``"subharmonic"``, ``"quasi-periodic"`` or ``"irregular"``."""
        if self.spread <= PERIODIC_SPREAD or self.converging:
            return "periodic"
        if self.return_lag > 1 and (self.closest_return <= RETURN_TOLERANCE or self.returning):
            return "subharmonic"
        return "quasi-periodic" if self.line_share >= LINE_SHARE else "irregular"

    def describe(self) -> str:
        """The evidence in words."""
        return (
            f"the stroboscopic samples x(nT) of {self.periods} periods spread over "
            f"{self.spread:.3g} of twice the response amplitude and return no closer than "
            f"{self.closest_return:.3g} of it (at a lag of {self.return_lag} periods); their "
            f"strongest line, at {self.line_frequency:.3f} of the forcing frequency, and the "
            f"next two hold {self.line_share:.0%} of their variance"
        )

    def to_dict(self) -> dict:
        """JSON-ready."""
        return {
            "periods": self.periods,
            "spread": self.spread,
            "closest_return": self.closest_return,
            "return_lag": self.return_lag,
            "line_frequency_per_period": self.line_frequency,
            "line_share": self.line_share,
            "converging": self.converging,
            "returning": self.returning,
            "kind": self.kind,
        }


def recurrence(samples, amplitude, max_lag: int = 8) -> Recurrence:
    """The :class:`Recurrence` of the stroboscopic samples ``samples`` (periods, states),
    each state scaled by twice its ``amplitude`` within a period (a state that hardly
    moves, below 1e-6 of the largest amplitude, by that floor instead: its round-off is
    not evidence).

    Parameters
    ----------
    samples : array_like (m, n)
        ``x(nT)`` at successive forcing periods, at least ``2 max_lag`` of them.
    amplitude : array_like (n,)
        Half the peak-to-peak of each state over one period (state units).
    max_lag : int
        Longest period of a subharmonic looked for [periods].
    """
    x = np.asarray(samples, dtype=float)
    m = x.shape[0]
    if m < 2 * max_lag:
        raise ValueError(f"samples: expected at least {2 * max_lag} periods, got {m}")
    a = 2 * np.abs(np.asarray(amplitude, dtype=float))
    scale = np.maximum(a, 1e-6 * max(float(a.max()), 1e-300))
    y = x / scale
    spread = float(np.ptp(y, axis=0).max())
    returns = [float(np.abs(y[k:] - y[:-k]).max()) for k in range(1, max_lag + 1)]
    lag = int(np.argmin(returns)) + 1
    converging = _shrinks(np.abs(np.diff(y, axis=0)).max(axis=1))
    returning = _shrinks(np.abs(y[lag:] - y[:-lag]).max(axis=1))
    # the spectrum of the state that spreads most
    s = y[:, int(np.argmax(np.ptp(y, axis=0)))]
    s = (s - s.mean()) * np.hanning(m)
    power = np.abs(np.fft.rfft(s)) ** 2
    total = float(power.sum())
    if total > 0:
        taken, lines = np.zeros(power.size, bool), []
        for _ in range(3):
            rest = np.where(taken, -1.0, power)
            k = int(np.argmax(rest))
            lines.append(k)
            taken[max(0, k - 1) : k + 2] = True
        share = float(power[taken].sum() / total)
        line = lines[0] / m
    else:
        share, line = 1.0, 0.0
    return Recurrence(
        periods=m,
        spread=spread,
        closest_return=returns[lag - 1],
        return_lag=lag,
        line_frequency=float(line),
        line_share=share,
        converging=converging,
        returning=returning,
    )


def _shrinks(d: np.ndarray) -> bool:
    """Whether the mean of the last quarter of ``d`` is at most a tenth of the first's."""
    quarter = max(1, d.size // 4)
    return bool(d[-quarter:].mean() <= 0.1 * d[:quarter].mean())


@dataclass(frozen=True)
class NoVerdict:
    """Why there is no Floquet verdict (module docstring).

    Attributes
    ----------
    kind : str
        One of :data:`NO_VERDICT_KINDS`.
    reason : str
        The reason in words, with its evidence.
    residual : float
        The orbit search's final residual ``|x(T) - x(0)|_inf`` (state units); NaN where
        no search ran.
    evidence : Recurrence or None
        The stroboscopic samples' evidence, where they were taken.
    """

    kind: str
    reason: str
    residual: float = math.nan
    evidence: Recurrence | None = None

    def to_dict(self) -> dict:
        """JSON-ready (a NaN residual as None)."""
        return {
            "kind": self.kind,
            "reason": self.reason,
            "residual": self.residual if math.isfinite(self.residual) else None,
            "evidence": None if self.evidence is None else self.evidence.to_dict(),
        }
