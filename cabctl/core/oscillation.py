"""The oscillation type of one time history: its carrier, amplitude envelope, growth rate,
modulation, and a verdict among the paper's three kinds of spatial resonance.

The analysis of a channel ``y(t)`` [its unit] sampled at times ``t`` [s]:

1. **Carrier.** The linear trend is removed (a static offset, a slow drift); the carrier
   ``f_c`` [Hz] is the peak of the Hann-windowed amplitude spectrum (zero-padded eight
   times, the peak placed by a parabola through the three highest bins).
   ``carrier_share`` [-] is the part of the spectrum's power within ``4 / T`` of it
   (``T`` the record length [s]): 1 for a pure tone, small for broadband noise.
2. **Envelope.** The analytic signal of the channel band-passed around the carrier (in
   the frequency domain: flat within half of :attr:`OscillationThresholds.band_octaves`
   either side of ``f_c``, a cosine taper to zero over the other half); the envelope
   ``A(t)`` is its modulus. :attr:`OscillationThresholds.trim_periods` carrier periods are
   dropped at each end, where the band-pass rings (at most :data:`MAX_TRIM` of the record
   at each end).
3. **Growth.** A straight line fitted to ``ln A(t)`` by least squares: its slope is the
   growth rate ``sigma`` [1/s] (negative: decay), ``growth_factor = exp(sigma T_w)`` [-]
   the envelope's growth over the analysed window ``T_w``.
4. **Modulation.** The envelope relative to its slow trend (a polynomial of
   :attr:`OscillationThresholds.trend_degree` in ``ln A``): ``r(t) = A(t) / trend``. Its
   depth is ``(r_hi - r_lo) / (r_hi + r_lo)`` [-] with ``r_hi``, ``r_lo`` its 99.5th and 0.5th
   percentiles (the modulation index ``m`` of ``1 + m cos``; ``A2 / A1`` for two sines of
   amplitudes ``A1 >= A2``). Its frequency [Hz] is the peak of the spectrum of ``r`` between
   :attr:`OscillationThresholds.min_modulation_cycles` cycles per window and ``f_c / 2``;
   ``modulation_regularity`` [-] is the correlation of ``r - mean(r)`` with itself one
   modulation period later: near 1 for a periodic modulation, near 0 for the random
   envelope of noise.

The verdict (thresholds in :class:`OscillationThresholds`):

- ``"beating"``: a periodic modulation (depth and regularity above their thresholds) of a
  high-frequency carrier (``f_c >= high_frequency_hz``) that rises and falls quickly: at
  least ``beating_ratio`` modulation cycles per carrier cycle (the paper's Fig. 9);
- ``"rattle"``: the same, modulated slowly: fewer than ``beating_ratio`` (Fig. 8);
- ``"classic_resonance"``: an unmodulated envelope growing steadily (rate and factor above
  their thresholds) at a low carrier, ``f_c < high_frequency_hz`` (Fig. 7);
- ``"steady"``: an unmodulated envelope neither growing nor decaying: a forced response;
- ``"unclassified"``: anything else (broadband, decaying, irregularly modulated, modulated
  at a low carrier, growing at a high one, too short), with the reason.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping
from dataclasses import asdict, dataclass, field, fields
from typing import TYPE_CHECKING

import numpy as np

from cabctl.core.errors import ParameterError
from cabctl.core.plotting import new_figure
from cabctl.core.validation import check_number

if TYPE_CHECKING:  # matplotlib loads with the first figure
    from matplotlib.figure import Figure

__all__ = [
    "KINDS",
    "Classification",
    "OscillationThresholds",
    "OscillationVerdict",
    "analytic_envelope",
    "analyze_channel",
    "classify_channels",
]

#: The verdicts, in the order of the docs.
KINDS = ("steady", "classic_resonance", "rattle", "beating", "unclassified")
#: Fewest samples of a channel [-].
MIN_SAMPLES = 32
#: Shortest sampling step [s]: 1 ns (a 1 GHz record); below it the fits of the record's
#: trend and growth lose their precision.
MIN_STEP_S = 1e-9
#: Most of the record dropped at each end of the envelope [-] (a low carrier's
#: ``trim_periods`` may ask for more).
MAX_TRIM = 0.15


@dataclass(frozen=True)
class OscillationThresholds:
    """The numbers the verdict is drawn with (module docstring).

    Attributes
    ----------
    high_frequency_hz : float
        Carrier frequency from which an oscillation is "high-frequency" [Hz]. The default
        2 Hz lies between the default cab's sway modes (roll, pitch, heave: 0.7-1.3 Hz) and
        its bushing modes (yaw, lateral, longitudinal: 3.9-7.9 Hz).
    beating_ratio : float
        Modulation frequency over carrier frequency from which a modulation is fast
        (beating) rather than slow (rattle) [-]: 0.1, a rise and fall within ten carrier
        cycles.
    modulation_depth : float
        Depth from which an envelope is modulated [-]; below it, unmodulated.
    modulation_regularity : float
        Least correlation of the envelope's fluctuation with itself one modulation period
        later for the modulation to count as periodic [-].
    min_modulation_cycles : float
        Fewest modulation cycles in the analysed window [-].
    growth_rate_per_s : float
        Least growth rate of a growing envelope (and, negated, of a decaying one) [1/s].
    growth_factor : float
        Least growth of the envelope over the window for growth to count [-] (and its
        inverse for decay).
    carrier_share : float
        Least share of the signal's power at the carrier for the signal to be an
        oscillation rather than broadband motion [-].
    band_octaves : float
        Width of the band-pass either side of the carrier [octaves].
    trim_periods : float
        Carrier periods dropped at each end of the envelope [-].
    trend_degree : int
        Degree of the polynomial in ``ln A`` the modulation is measured against [-].
    min_frequency_hz, max_frequency_hz : float
        Range searched for the carrier [Hz] (also at least three cycles per record and at
        most 0.4 times the sampling rate).
    """

    high_frequency_hz: float = 2.0
    beating_ratio: float = 0.1
    modulation_depth: float = 0.2
    modulation_regularity: float = 0.5
    min_modulation_cycles: float = 2.0
    growth_rate_per_s: float = 0.05
    growth_factor: float = 1.5
    carrier_share: float = 0.3
    band_octaves: float = 1.0
    trim_periods: float = 3.0
    trend_degree: int = 1
    min_frequency_hz: float = 0.05
    max_frequency_hz: float = 100.0

    def __post_init__(self):
        units = {
            "high_frequency_hz": "Hz",
            "growth_rate_per_s": "1/s",
            "band_octaves": "octaves",
            "min_frequency_hz": "Hz",
            "max_frequency_hz": "Hz",
        }
        for f in fields(self):
            value = getattr(self, f.name)
            unit = units.get(f.name, "-")
            if f.name == "trend_degree":
                if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= 4:
                    raise ParameterError(
                        f"thresholds.trend_degree = {value!r} [-]: must be a whole number 0..4"
                    )
                continue
            check_number(f"thresholds.{f.name}", value, unit, positive=f.name != "trim_periods")
            if (
                f.name in ("modulation_depth", "modulation_regularity", "carrier_share")
                and value >= 1
            ):
                raise ParameterError(f"thresholds.{f.name} = {value!r} [-]: must be below 1")
        if self.growth_factor <= 1.0:
            raise ParameterError(
                f"thresholds.growth_factor = {self.growth_factor!r} [-]: must be above 1"
            )
        if self.min_frequency_hz >= self.max_frequency_hz:
            raise ParameterError(
                f"thresholds.min_frequency_hz = {self.min_frequency_hz!r} [Hz]: must be below "
                f"max_frequency_hz = {self.max_frequency_hz!r} [Hz]"
            )

    @classmethod
    def names(cls) -> tuple[str, ...]:
        """The field names."""
        return tuple(f.name for f in fields(cls))

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class OscillationVerdict:
    """The oscillation type of one channel and the numbers behind it (module docstring).

    Attributes
    ----------
    channel, unit : str
        The channel's name and unit.
    kind : str
        One of :data:`KINDS`.
    reason : str
        Why, in words, with the deciding numbers.
    carrier_frequency_hz : float
        Dominant frequency [Hz].
    carrier_share : float
        Share of the power at the carrier [-].
    growth_rate_per_s : float
        Slope of ``ln A`` [1/s].
    growth_factor : float
        Envelope growth over the window, ``exp(sigma T_w)`` [-].
    modulation_frequency_hz : float
        Frequency of the envelope's modulation [Hz].
    modulation_depth : float
        ``(r_hi - r_lo) / (r_hi + r_lo)`` of the envelope over its trend [-].
    modulation_regularity : float
        Correlation of the envelope's fluctuation with itself one modulation period later
        [-]: 1 for a periodic modulation, near 0 for the random envelope of noise.
    modulation_cycles : float
        Modulation cycles in the window [-].
    amplitude : float
        Median envelope over the window [the channel's unit].
    peak : float
        Largest ``|y|`` over the window, trend removed [the channel's unit].
    window_s : tuple of float
        Start and end of the analysed window [s].
    nearest_mode : str or None
        The cab mode nearest the carrier (on a log scale), if modes were given.
    nearest_mode_hz : float
        Its natural frequency [Hz] (NaN without modes).
    mode_ratio : float
        ``carrier_frequency_hz / nearest_mode_hz`` [-].
    t, signal, envelope, trend : ndarray
        Time [s], the channel with its linear trend removed, the envelope and its slow
        trend over the window [the channel's unit] (for :meth:`plot`, not in
        :meth:`to_dict`).
    """

    channel: str
    unit: str
    kind: str
    reason: str
    carrier_frequency_hz: float = math.nan
    carrier_share: float = math.nan
    growth_rate_per_s: float = math.nan
    growth_factor: float = math.nan
    modulation_frequency_hz: float = math.nan
    modulation_depth: float = math.nan
    modulation_regularity: float = math.nan
    modulation_cycles: float = math.nan
    amplitude: float = math.nan
    peak: float = math.nan
    window_s: tuple[float, float] = (math.nan, math.nan)
    nearest_mode: str | None = None
    nearest_mode_hz: float = math.nan
    mode_ratio: float = math.nan
    t: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)
    signal: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)
    envelope: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)
    trend: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)

    _ARRAYS = ("t", "signal", "envelope", "trend")

    def to_dict(self) -> dict:
        """JSON-ready numbers (NaN as None), without the arrays."""
        out = {}
        for f in fields(self):
            if f.name in self._ARRAYS:
                continue
            value = getattr(self, f.name)
            if isinstance(value, tuple):
                value = [_finite_or_none(v) for v in value]
            elif isinstance(value, float):
                value = _finite_or_none(value)
            out[f.name] = value
        return out

    def summary_line(self) -> str:
        """One line: channel, verdict and its main numbers."""
        return (
            f"{self.channel:<8} {self.kind:<18} f_c {self.carrier_frequency_hz:7.3f} Hz  "
            f"sigma {self.growth_rate_per_s:+8.4f} 1/s  f_mod {self.modulation_frequency_hz:7.3f}"
            f" Hz  depth {self.modulation_depth:5.2f}  ({self.reason})"
        )

    def plot(self, ax=None):
        """The signal, its envelope (±) and the envelope's trend over time [s]."""
        if ax is None:
            fig = new_figure(9.0, 3.5)
            ax = fig.subplots()
        else:
            fig = ax.figure
        if self.t.size:
            ax.plot(self.t, self.signal, lw=0.6, color="tab:blue", label="signal")
            ax.plot(self.t, self.envelope, lw=1.4, color="tab:red", label="envelope")
            ax.plot(self.t, -self.envelope, lw=1.4, color="tab:red")
            ax.plot(self.t, self.trend, "--", lw=1.0, color="black", label="trend")
        ax.set_xlabel("time [s]")
        ax.set_ylabel(f"{self.channel} [{self.unit}]")
        ax.grid(True, alpha=0.3)
        kind = self.kind.replace("_", " ")
        if not self.t.size:  # no analysis to draw: the reason, in the panel
            ax.set_title(f"{self.channel}: {kind}", fontsize=9)
            ax.text(
                0.5, 0.5, self.reason, transform=ax.transAxes, ha="center", va="center",
                fontsize=9, wrap=True,
            )  # fmt: skip
            return fig
        ax.set_title(
            f"{self.channel}: {kind} (f_c {self.carrier_frequency_hz:.2f}"
            f" Hz, sigma {self.growth_rate_per_s:+.3f} 1/s, f_mod "
            f"{self.modulation_frequency_hz:.2f} Hz, depth {self.modulation_depth:.2f})",
            fontsize=9,
        )
        ax.legend(fontsize=8, loc="upper left")
        return fig


def _finite_or_none(value):
    return float(value) if value is not None and math.isfinite(value) else None


@dataclass(frozen=True)
class Classification(Mapping):
    """The verdicts of several channels: a mapping channel -> :class:`OscillationVerdict`.

    Attributes
    ----------
    verdicts : dict
        Channel name -> verdict, in the order analysed.
    thresholds : OscillationThresholds
        The thresholds used.
    modes_hz : dict
        The cab modes the carriers were compared with, motion -> natural frequency [Hz].
    source : str
        What was analysed (a file, a simulation).
    """

    verdicts: dict[str, OscillationVerdict]
    thresholds: OscillationThresholds
    modes_hz: dict[str, float] = field(default_factory=dict)
    source: str = ""

    def __getitem__(self, name: str) -> OscillationVerdict:
        try:
            return self.verdicts[name]
        except KeyError:
            raise KeyError(f"no channel {name!r}; analysed: {', '.join(self.verdicts)}") from None

    def __iter__(self) -> Iterator[str]:
        return iter(self.verdicts)

    def __len__(self) -> int:
        return len(self.verdicts)

    def kinds(self) -> dict[str, str]:
        """Channel -> verdict kind."""
        return {name: v.kind for name, v in self.verdicts.items()}

    def to_dict(self) -> dict:
        return {
            "source": self.source,
            "thresholds": self.thresholds.to_dict(),
            "modes_hz": self.modes_hz,
            "channels": {name: v.to_dict() for name, v in self.verdicts.items()},
        }

    def table(self) -> str:
        """One line per channel: verdict and its numbers."""
        return "\n".join(v.summary_line() for v in self.verdicts.values())

    def plot(self, channels=None) -> Figure:
        """One panel per channel (default all): signal, envelope and trend over time [s]."""
        names = list(self.verdicts) if channels is None else list(channels)
        fig = new_figure(10.0, 2.2 * max(len(names), 1) + 0.8)
        axes = np.atleast_1d(fig.subplots(max(len(names), 1), 1, sharex=True, squeeze=False)[:, 0])
        for ax, name in zip(axes, names, strict=False):
            self[name].plot(ax=ax)
        for ax in axes[:-1]:
            ax.set_xlabel("")
        fig.suptitle(f"Oscillation types{f': {self.source}' if self.source else ''}")
        return fig


def _spectrum(y: np.ndarray, dt: float, pad: int = 8) -> tuple[np.ndarray, np.ndarray]:
    """Frequencies [Hz] and power of the Hann-windowed, zero-padded spectrum of ``y``."""
    n = y.size
    nfft = 1 << math.ceil(math.log2(max(pad * n, 16)))
    power = np.abs(np.fft.rfft(y * np.hanning(n), nfft)) ** 2
    return np.fft.rfftfreq(nfft, dt), power


def _peak(freqs: np.ndarray, power: np.ndarray, mask: np.ndarray) -> float:
    """Frequency of the largest ``power`` inside ``mask``, refined by a parabola through
    the log-power of the three bins around it [Hz]."""
    index = np.flatnonzero(mask)
    k = int(index[np.argmax(power[index])])
    if 0 < k < power.size - 1 and min(power[k - 1 : k + 2]) > 0:
        a, b, c = np.log(power[k - 1 : k + 2])
        denom = a - 2 * b + c
        shift = 0.5 * (a - c) / denom if denom < 0 else 0.0
        return float(freqs[k] + np.clip(shift, -0.5, 0.5) * (freqs[1] - freqs[0]))
    return float(freqs[k])


def analytic_envelope(y: np.ndarray, dt: float, centre_hz: float, octaves: float) -> np.ndarray:
    """Envelope of ``y`` band-passed around ``centre_hz`` [Hz]: the modulus of its analytic
    signal, computed in the frequency domain with zero padding (flat within ``octaves / 2``
    of the centre, a cosine taper to zero over the next ``octaves / 2``) [the unit of y]."""
    n = y.size
    nfft = 1 << math.ceil(math.log2(2 * n))
    spectrum = np.fft.fft(y, nfft)
    freqs = np.fft.fftfreq(nfft, dt)
    weight = np.zeros(nfft)
    positive = freqs > 0
    distance = np.abs(np.log2(freqs[positive] / centre_hz)) / octaves  # in band widths
    taper = np.where(distance <= 0.5, 1.0, np.cos(np.pi * (distance - 0.5)) ** 2)
    weight[positive] = np.where(distance < 1.0, taper, 0.0)
    return np.abs(np.fft.ifft(2.0 * weight * spectrum)[:n])


def _uniform(t: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``t``, ``y`` on a uniform grid (linear interpolation at the median step if the
    samples are not evenly spaced already)."""
    steps = np.diff(t)
    dt = float(np.median(steps))
    if np.max(np.abs(steps - dt)) <= 1e-6 * dt:
        return t, y
    grid = t[0] + dt * np.arange(math.floor((t[-1] - t[0]) / dt + 1e-9) + 1)
    return grid, np.interp(grid, t, y)


def _check_history(name: str, t, y) -> tuple[np.ndarray, np.ndarray]:
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    if t.ndim != 1 or y.shape != t.shape:
        raise ParameterError(
            f"channel {name!r}: {y.shape} values against {t.shape} times [s]; give one value "
            "per time"
        )
    if t.size < MIN_SAMPLES:
        raise ParameterError(
            f"channel {name!r}: {t.size} samples; at least {MIN_SAMPLES} are needed"
        )
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(y))):
        raise ParameterError(f"channel {name!r}: times [s] and values must be finite")
    if np.any(np.diff(t) <= 0):
        k = int(np.argmax(np.diff(t) <= 0))
        raise ParameterError(
            f"time t[{k + 1}] = {float(t[k + 1])!r} [s]: times must increase "
            f"(t[{k}] = {float(t[k])!r} s)"
        )
    step = float(np.median(np.diff(t)))
    if step < MIN_STEP_S:
        raise ParameterError(
            f"channel {name!r}: sampling step {step:.6g} [s] (the median): must be at least "
            f"{MIN_STEP_S:g} s (a record sampled at up to 1 GHz)"
        )
    return t, y


def _nearest_mode(f_c: float, modes_hz: Mapping[str, float]) -> tuple[str | None, float]:
    if not modes_hz or not math.isfinite(f_c) or f_c <= 0:
        return None, math.nan
    name = min(modes_hz, key=lambda k: abs(math.log(f_c / modes_hz[k])))
    return name, float(modes_hz[name])


def analyze_channel(
    t,
    y,
    name: str = "signal",
    unit: str = "-",
    thresholds: OscillationThresholds | None = None,
    modes_hz: Mapping[str, float] | None = None,
) -> OscillationVerdict:
    """The oscillation type of one channel (module docstring).

    Parameters
    ----------
    t : array_like, shape (n,)
        Times [s], increasing (resampled onto a uniform grid if not evenly spaced).
    y : array_like, shape (n,)
        Values [``unit``].
    name, unit : str
        The channel's name and unit, for the verdict and its figure.
    thresholds : OscillationThresholds, optional
        The verdict's thresholds (default: the defaults).
    modes_hz : mapping, optional
        Mode name -> natural frequency [Hz] to place the carrier against.

    Returns
    -------
    OscillationVerdict
    """
    th = OscillationThresholds() if thresholds is None else thresholds
    modes_hz = dict(modes_hz or {})
    t, y = _uniform(*_check_history(name, t, y))
    dt = float(t[1] - t[0])
    record = float(t[-1] - t[0])
    size = float(np.max(np.abs(y)))
    y = y - np.polyval(np.polyfit(t - t[0], y, 1), t - t[0])
    base = {"channel": name, "unit": unit}
    if float(np.max(np.abs(y))) <= 1e-12 * size or size == 0.0:
        return OscillationVerdict(**base, kind="unclassified", reason="no oscillation")

    freqs, power = _spectrum(y, dt)
    f_lo = max(th.min_frequency_hz, 3.0 / record)
    f_hi = min(th.max_frequency_hz, 0.4 / dt)
    search = (freqs >= f_lo) & (freqs <= f_hi)
    if f_lo >= f_hi or not np.any(search):
        return OscillationVerdict(
            **base,
            kind="unclassified",
            reason=f"record of {record:.3g} s too short for carriers above {f_lo:.3g} Hz",
        )
    f_c = _peak(freqs, power, search)
    total = float(power[search].sum())
    near = search & (np.abs(freqs - f_c) <= 4.0 / record)
    carrier_share = float(power[near].sum() / total) if total > 0 else 0.0
    mode, mode_hz = _nearest_mode(f_c, modes_hz)
    numbers = {
        "carrier_frequency_hz": f_c,
        "carrier_share": carrier_share,
        "nearest_mode": mode,
        "nearest_mode_hz": mode_hz,
        "mode_ratio": f_c / mode_hz if mode is not None else math.nan,
    }

    envelope = analytic_envelope(y, dt, f_c, th.band_octaves)
    trim = min(th.trim_periods / f_c, MAX_TRIM * record)
    keep = (t >= t[0] + trim) & (t <= t[-1] - trim)
    if keep.sum() < MIN_SAMPLES or t[keep][-1] - t[keep][0] < 3.0 / f_c:
        return OscillationVerdict(
            **base,
            **numbers,
            kind="unclassified",
            reason=f"record of {record:.3g} s too short for an envelope at {f_c:.3g} Hz",
        )
    tw, yw, aw = t[keep], y[keep], np.maximum(envelope[keep], 1e-300)
    span = float(tw[-1] - tw[0])
    tau = tw - tw[0]
    log_a = np.log(aw)
    sigma, _ = np.polyfit(tau, log_a, 1)
    growth = math.exp(float(sigma) * span)
    trend = np.exp(np.polyval(np.polyfit(tau, log_a, th.trend_degree), tau))
    ratio = aw / trend
    r_lo, r_hi = np.percentile(ratio, [0.5, 99.5])
    depth = float((r_hi - r_lo) / (r_hi + r_lo))

    # the modulation: the peak of the spectrum of the envelope over its trend, and how
    # alike the envelope is one modulation period later
    fluctuation = ratio - ratio.mean()
    m_freqs, m_power = _spectrum(fluctuation, dt)
    m_search = (m_freqs >= th.min_modulation_cycles / span) & (m_freqs <= f_c / 2)
    if np.any(m_search) and np.ptp(fluctuation) > 0:
        f_mod = _peak(m_freqs, m_power, m_search)
        lag = round(1.0 / (f_mod * dt))
        a, b = fluctuation[:-lag], fluctuation[lag:]
        regular = float(np.dot(a, b) / math.sqrt(np.dot(a, a) * np.dot(b, b)))
    else:
        f_mod, regular = math.nan, 0.0
    numbers.update(
        growth_rate_per_s=float(sigma),
        growth_factor=growth,
        modulation_frequency_hz=f_mod,
        modulation_depth=depth,
        modulation_regularity=regular,
        modulation_cycles=f_mod * span if math.isfinite(f_mod) else math.nan,
        amplitude=float(np.median(aw)),
        peak=float(np.max(np.abs(yw))),
        window_s=(float(tw[0]), float(tw[-1])),
    )
    kind, reason = _verdict(th, numbers)
    return OscillationVerdict(
        **base, **numbers, kind=kind, reason=reason, t=tw, signal=yw, envelope=aw, trend=trend
    )


def _verdict(th: OscillationThresholds, n: dict) -> tuple[str, str]:
    """The kind and its reason from the numbers of :func:`analyze_channel`."""
    f_c, depth, regular = (
        n["carrier_frequency_hz"],
        n["modulation_depth"],
        n["modulation_regularity"],
    )
    sigma, growth, f_mod = n["growth_rate_per_s"], n["growth_factor"], n["modulation_frequency_hz"]
    high = f_c >= th.high_frequency_hz
    where = f"{'high' if high else 'low'} carrier {f_c:.3g} Hz"
    if n["carrier_share"] < th.carrier_share:
        return "unclassified", (
            f"broadband: the carrier holds {n['carrier_share']:.0%} of the power "
            f"(< {th.carrier_share:.0%})"
        )
    if depth >= th.modulation_depth:
        if regular < th.modulation_regularity or not math.isfinite(f_mod):
            return "unclassified", (
                f"irregular envelope: depth {depth:.2f}, its correlation one modulation period "
                f"later {regular:.2f} (< {th.modulation_regularity:g})"
            )
        speed = f_mod / f_c
        if not high:
            return "unclassified", (
                f"modulated at {f_mod:.3g} Hz (depth {depth:.2f}) on a {where} "
                f"(< {th.high_frequency_hz:g} Hz)"
            )
        if speed >= th.beating_ratio:
            return "beating", (
                f"fast modulation {f_mod:.3g} Hz = {speed:.2f} f_c (>= {th.beating_ratio:g}), "
                f"depth {depth:.2f}, {where}"
            )
        return "rattle", (
            f"slow modulation {f_mod:.3g} Hz = {speed:.2f} f_c (< {th.beating_ratio:g}), "
            f"depth {depth:.2f}, {where}"
        )
    if sigma >= th.growth_rate_per_s and growth >= th.growth_factor:
        if high:
            return "unclassified", f"growing at {sigma:.3g} 1/s on a {where}"
        return "classic_resonance", (
            f"growing at {sigma:.3g} 1/s (x{growth:.3g} over the window), {where}"
        )
    if sigma <= -th.growth_rate_per_s and growth <= 1.0 / th.growth_factor:
        return "unclassified", f"decaying at {sigma:.3g} 1/s: a free response"
    return "steady", f"constant envelope (depth {depth:.2f}, x{growth:.3g}), {where}"


def classify_channels(
    t,
    channels: Mapping[str, np.ndarray],
    units: Mapping[str, str] | None = None,
    thresholds: OscillationThresholds | None = None,
    modes_hz: Mapping[str, float] | None = None,
    source: str = "",
) -> Classification:
    """:func:`analyze_channel` of each of ``channels`` (name -> values at times ``t`` [s]),
    each in its unit of ``units`` (default ``"-"``)."""
    if not channels:
        raise ParameterError("channels: none given; give at least one named channel")
    th = OscillationThresholds() if thresholds is None else thresholds
    units = dict(units or {})
    verdicts = {
        name: analyze_channel(t, y, name, units.get(name, "-"), th, modes_hz)
        for name, y in channels.items()
    }
    return Classification(verdicts, th, dict(modes_hz or {}), source)
