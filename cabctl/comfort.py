"""ISO 2631-1:1997 whole-body vibration at the driver seat: weightings and comfort metrics.

Frequency weightings (ISO 2631-1 Annex A)
-----------------------------------------
Each weighting is the product of four analog factors, ``W = H_h H_l H_t H_s``, with
``w_i = 2 pi f_i`` and ``s`` the Laplace variable:

- band limiting, high pass: ``H_h = s^2 / (s^2 + s w1/Q1 + w1^2)``, ``Q1 = 1/sqrt(2)``;
- band limiting, low pass: ``H_l = w2^2 / (s^2 + s w2/Q2 + w2^2)``, ``Q2 = 1/sqrt(2)``;
- acceleration-velocity transition: ``H_t = (1 + s/w3) / (1 + s/(Q4 w4) + s^2/w4^2)``
  (``f3`` infinite for ``Wf``: ``H_t = 1 / (1 + s/(Q4 w4) + s^2/w4^2)``);
- upward step (``Wk``, ``Wf`` only):
  ``H_s = (s^2 + s w5/Q5 + w5^2) / (s^2 + s w6/Q6 + w6^2)``, unit gain at high frequency
  and ``(f5/f6)^2`` at low frequency.

The parameters are :data:`WEIGHTING_PARAMETERS` (ISO 2631-1 Table A.1, repeated in
ISO 8041 with the same transfer functions). ``H_s`` is written in the form used by
ISO 8041 (unit gain at high frequency); that is the form that reproduces the weighting
factors of ISO 2631-1 Tables 3 and 4 (e.g. ``|Wk(1 Hz)| = 0.482``), which the tests check
at every one-third-octave frequency.

Digital filter
--------------
:func:`discrete_weighting` turns each factor into one second-order section by the
bilinear transform with pre-warping, ``s = K (1 - z^-1) / (1 + z^-1)``,
``K = w_p / tan(w_p dt / 2)``, which matches the analog response exactly at the pre-warp
frequency ``w_p``. Pre-warping each section at its own corner frequency leaves 1.4 % of
magnitude error at 80 Hz at 1 kHz sampling (the frequency axis of the bilinear transform is
compressed by ``tan``); so the pre-warp frequencies of the low-pass and transition sections
are then tuned (Nelder-Mead, from the corners) to minimise the largest magnitude error over
the weighting's band (:data:`DESIGN_BANDS_HZ`). At 1 kHz the result is within 0.3 % of the
analog weighting from 0.1 to 80 Hz; the achieved error is reported as
:attr:`DiscreteWeighting.max_error`. The filter runs as cascaded second-order sections
(``scipy.signal.sosfilt``) from rest (zero initial state), like an instrument switched on
at the first sample.

Metrics (ISO 2631-1 clause 6)
-----------------------------
Weighted r.m.s. ``a_w`` (Eq. 1); the running r.m.s. with integration time ``tau``
(default 1 s) by *linear* integration over the last ``tau`` (Eq. 6, the default; the
exponential form of Eq. 7 is available) and the MTVV as its maximum (Eq. 8); the VDV
``(int a_w^4 dt)^(1/4)`` [m/s^1.75] (Eq. 9); the crest factor ``max |a_w| / a_w``; the
vibration total value of the seat surface ``a_v = sqrt(sum (k_i a_wi)^2)`` (Eq. 11) with the
seat weightings x, y: ``Wd``, z: ``Wk`` and the axis factors of :data:`AXIS_FACTORS`
(comfort, 8.2.2: 1, 1, 1; health, 7.2.2: 1.4, 1.4, 1); the total VDV
``(sum (k_i VDV_i)^4)^(1/4)``; and the comfort reaction of Annex C.2.3
(:func:`comfort_labels`, :func:`comfort_label`).
"""

from __future__ import annotations

import functools
import math
import warnings
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from cabctl.core.errors import ParameterError
from cabctl.core.plotting import new_figure
from cabctl.core.rational import rational_response
from cabctl.core.signals import AXES
from cabctl.core.validation import check_choice, check_number

__all__ = [
    "AXIS_FACTORS",
    "COMFORT_LABEL_THRESHOLDS",
    "COMFORT_REACTIONS",
    "DEFAULT_TAU",
    "DESIGN_BANDS_HZ",
    "RUNNING_RMS_METHODS",
    "SEAT_WEIGHTINGS",
    "WARN_ERROR",
    "WEIGHTINGS",
    "WEIGHTING_PARAMETERS",
    "AxisComfort",
    "DiscreteWeighting",
    "SeatComfort",
    "WeightingParameters",
    "axis_factors",
    "combined_value",
    "combined_vdv",
    "comfort_label",
    "comfort_labels",
    "crest_factor",
    "discrete_weighting",
    "mtvv",
    "plot_weightings",
    "running_rms",
    "seat_comfort",
    "seat_comfort_of",
    "vdv",
    "weighted",
    "weighted_rms",
    "weighting",
    "weighting_factors",
    "weighting_magnitude",
]

if TYPE_CHECKING:
    import control


@dataclass(frozen=True)
class WeightingParameters:
    """Parameters of one ISO 2631-1 frequency weighting (Table A.1), frequencies in [Hz].

    ``f3 = inf`` means no zero in the transition factor; ``f5 = f6 = None`` no upward step.
    """

    f1: float
    f2: float
    f3: float
    f4: float
    q4: float
    f5: float | None = None
    q5: float | None = None
    f6: float | None = None
    q6: float | None = None
    q1: float = 1.0 / math.sqrt(2.0)
    q2: float = 1.0 / math.sqrt(2.0)


#: ISO 2631-1 Table A.1 (same values in ISO 8041): principal weightings ``Wk`` (z, seat),
#: ``Wd`` (x, y), ``Wf`` (motion sickness) and the rotational weighting ``We``.
WEIGHTING_PARAMETERS = {
    "Wk": WeightingParameters(0.4, 100.0, 12.5, 12.5, 0.63, 2.37, 0.91, 3.35, 0.91),
    "Wd": WeightingParameters(0.4, 100.0, 2.0, 2.0, 0.63),
    "We": WeightingParameters(0.4, 100.0, 1.0, 1.0, 0.63),
    "Wf": WeightingParameters(0.08, 0.63, math.inf, 0.25, 0.86, 0.0625, 0.80, 0.10, 0.80),
}
#: Names of the available weightings.
WEIGHTINGS = tuple(WEIGHTING_PARAMETERS)
#: Frequency band [Hz] over which :func:`discrete_weighting` minimises the magnitude error
#: (the range of the weighting factors in ISO 2631-1 Tables 3 and 4).
DESIGN_BANDS_HZ = {"Wk": (0.1, 80.0), "Wd": (0.1, 80.0), "We": (0.1, 80.0), "Wf": (0.02, 4.0)}
#: Weighting of each seat-surface axis (ISO 2631-1 Table 1, seated person).
SEAT_WEIGHTINGS = {"x": "Wd", "y": "Wd", "z": "Wk"}
#: Axis factors ``(k_x, k_y, k_z)`` of the seat surface: comfort (8.2.2), health (7.2.2).
AXIS_FACTORS = {"comfort": (1.0, 1.0, 1.0), "health": (1.4, 1.4, 1.0)}
#: Comfort reactions of ISO 2631-1 Annex C.2.3: label and range [m/s^2] (``(low, high)``,
#: both inclusive except "less than 0.315" and "greater than 2"). The ranges overlap.
COMFORT_REACTIONS = (
    ("not uncomfortable", 0.0, 0.315),
    ("a little uncomfortable", 0.315, 0.63),
    ("fairly uncomfortable", 0.5, 1.0),
    ("uncomfortable", 0.8, 1.6),
    ("very uncomfortable", 1.25, 2.5),
    ("extremely uncomfortable", 2.0, math.inf),
)
#: Where :func:`comfort_label` switches from one reaction to the next [m/s^2]: the lower
#: bound of the next range where ranges only touch, else the midpoint of the overlap.
COMFORT_LABEL_THRESHOLDS = (0.315, 0.565, 0.9, 1.425, 2.25)
#: Default running-r.m.s. integration time [s] (ISO 2631-1 6.3.1).
DEFAULT_TAU = 1.0
#: Running-r.m.s. methods: ISO 2631-1 Eq. 6 (linear) and Eq. 7 (exponential).
RUNNING_RMS_METHODS = ("linear", "exponential")
#: Largest acceptable error of a discrete weighting before a warning (relative).
WARN_ERROR = 0.01


# --------------------------------------------------------------------------------------
# names and checks
# --------------------------------------------------------------------------------------


def _weighting_name(name) -> str:
    return check_choice("weighting", name, WEIGHTINGS)


def _purpose(purpose) -> str:
    return check_choice("purpose", purpose, tuple(AXIS_FACTORS))


def _signal(field_name: str, value, unit: str, minimum: int = 2) -> np.ndarray:
    """``value`` as a 1-D finite float array of at least ``minimum`` samples."""
    try:
        x = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"{field_name}: expected an array of numbers [{unit}]") from exc
    if x.ndim != 1:
        raise ParameterError(f"{field_name}: expected a 1-D array [{unit}], got shape {x.shape}")
    if x.size < minimum:
        raise ParameterError(
            f"{field_name}: {x.size} samples [{unit}], too short: need at least {minimum}"
        )
    bad = np.flatnonzero(~np.isfinite(x))
    if bad.size:
        raise ParameterError(
            f"{field_name}[{bad[0]}] = {float(x[bad[0]])!r} [{unit}]: must be finite"
        )
    return x


def _dt(dt) -> float:
    return check_number("dt", dt, "s", positive=True)


# --------------------------------------------------------------------------------------
# analog weightings
# --------------------------------------------------------------------------------------


def _sections(name: str) -> list[tuple[str, np.ndarray, np.ndarray, float]]:
    """Analog factors of a weighting: (label, numerator, denominator, corner [Hz]).

    Numerator and denominator are length-3 coefficient arrays in descending powers of s.
    """
    p = WEIGHTING_PARAMETERS[name]

    def w(f):
        return 2.0 * math.pi * f

    w1, w2, w4 = w(p.f1), w(p.f2), w(p.f4)
    sections = [
        ("H_h", np.array([1.0, 0.0, 0.0]), np.array([1.0, w1 / p.q1, w1**2]), p.f1),
        ("H_l", np.array([0.0, 0.0, w2**2]), np.array([1.0, w2 / p.q2, w2**2]), p.f2),
    ]
    transition_den = np.array([1.0, w4 / p.q4, w4**2])
    if math.isinf(p.f3):
        transition_num = np.array([0.0, 0.0, w4**2])
    else:
        w3 = w(p.f3)
        transition_num = np.array([0.0, w4**2 / w3, w4**2])
    sections.append(("H_t", transition_num, transition_den, p.f4))
    if p.f5 is not None:
        w5, w6 = w(p.f5), w(p.f6)
        sections.append(
            (
                "H_s",
                np.array([1.0, w5 / p.q5, w5**2]),
                np.array([1.0, w6 / p.q6, w6**2]),
                math.sqrt(p.f5 * p.f6),
            )
        )
    return sections


def weighting_factors(name: str) -> dict[str, control.TransferFunction]:
    """The analog factors ``H_h``, ``H_l``, ``H_t`` (and ``H_s``) of a weighting.

    Parameters
    ----------
    name : str
        One of :data:`WEIGHTINGS` (case-insensitive).

    Returns
    -------
    dict of str to control.TransferFunction
        Each factor, from acceleration [m/s^2] to weighted acceleration [m/s^2].
    """
    import control  # lazily: python-control loads scipy.signal and matplotlib

    name = _weighting_name(name)
    return {
        label: control.TransferFunction(np.trim_zeros(num, "f"), den)
        for label, num, den, _ in _sections(name)
    }


def weighting(name: str) -> control.TransferFunction:
    """ISO 2631-1 frequency weighting as an analog transfer function.

    Parameters
    ----------
    name : str
        ``"Wk"``, ``"Wd"``, ``"We"`` or ``"Wf"`` (:data:`WEIGHTINGS`, case-insensitive).

    Returns
    -------
    control.TransferFunction
        ``H_h H_l H_t H_s`` (module docstring), from acceleration [m/s^2] to frequency-weighted
        acceleration [m/s^2] (``We``: angular acceleration [rad/s^2] to weighted [rad/s^2]).

    Raises
    ------
    ParameterError
        Unknown name (the message suggests the closest).
    """
    import control

    name = _weighting_name(name)
    num, den = np.array([1.0]), np.array([1.0])
    for _, b, a, _ in _sections(name):
        num, den = np.polymul(num, b), np.polymul(den, a)
    return control.TransferFunction(
        np.trim_zeros(num, "f"), den, name=name, inputs="a", outputs="a_w"
    )


def weighting_magnitude(name: str, frequency) -> np.ndarray:
    """``|W(j 2 pi f)|`` of the analog weighting at frequencies ``frequency`` [Hz]."""
    name = _weighting_name(name)
    s = 2j * np.pi * np.asarray(frequency, dtype=float)
    h = np.ones_like(s)
    for _, b, a, _ in _sections(name):
        h = h * rational_response(b, a, s)
    return np.abs(h)


# --------------------------------------------------------------------------------------
# discrete weightings
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class DiscreteWeighting:
    """A weighting as second-order sections for signals sampled every ``dt``.

    Attributes
    ----------
    name : str
        The weighting.
    dt : float
        Sampling interval [s].
    sos : ndarray, shape (n, 6)
        Second-order sections for ``scipy.signal.sosfilt`` (read-only).
    prewarp_hz : tuple of float
        Pre-warp frequency of each section (``H_h``, ``H_l``, ``H_t``, ``H_s``) [Hz].
    band_hz : tuple of float
        Band over which the error was minimised and measured [Hz].
    max_error : float
        Largest relative magnitude error ``| |H_d| / |H_a| - 1 |`` over ``band_hz`` (on a
        400-point logarithmic grid).
    """

    name: str
    dt: float
    sos: np.ndarray = field(compare=False, repr=False)
    prewarp_hz: tuple[float, ...]
    band_hz: tuple[float, float]
    max_error: float


def _bilinear_section(b, a, prewarp_hz: float, dt: float) -> np.ndarray:
    """One analog biquad ``b(s)/a(s)`` to a digital one, matched at ``prewarp_hz``."""
    wp = 2.0 * math.pi * prewarp_hz
    k = wp / math.tan(wp * dt / 2.0)
    k2 = k * k

    def z_coefficients(c):
        c2, c1, c0 = c
        return np.array([c2 * k2 + c1 * k + c0, 2.0 * (c0 - c2 * k2), c2 * k2 - c1 * k + c0])

    num, den = z_coefficients(b), z_coefficients(a)
    return np.concatenate([num / den[0], den / den[0]])


def _sos_response(sos: np.ndarray, frequency: np.ndarray, dt: float) -> np.ndarray:
    """Complex response of second-order sections at ``frequency`` [Hz]."""
    z1 = np.exp(-2j * np.pi * frequency * dt)
    z2 = z1 * z1
    h = np.ones_like(z1)
    for b0, b1, b2, a0, a1, a2 in sos:
        h = h * (b0 + b1 * z1 + b2 * z2) / (a0 + a1 * z1 + a2 * z2)
    return h


@functools.lru_cache(maxsize=64)
def _design(name: str, dt: float) -> DiscreteWeighting:
    sections = _sections(name)
    lo, hi = DESIGN_BANDS_HZ[name]
    hi = min(hi, 0.4 / dt)
    frequency = np.geomspace(lo, hi, 400)
    analog = weighting_magnitude(name, frequency)
    limit = 0.45 / dt  # pre-warp frequencies stay below 0.9 x Nyquist
    corners = np.array([min(corner, limit) for *_, corner in sections])

    def build(prewarp):
        return np.array(
            [
                _bilinear_section(b, a, fp, dt)
                for (_, b, a, _), fp in zip(sections, prewarp, strict=True)
            ]
        )

    def error(prewarp):
        return np.max(np.abs(np.log(np.abs(_sos_response(build(prewarp), frequency, dt)) / analog)))

    prewarp = corners
    if error(corners) > 1e-4:
        tuned = [1, 2]  # H_l and H_t: the sections whose warping shows inside the band

        def cost(u):
            trial = corners.copy()
            trial[tuned] = np.exp(u)
            if np.any(trial >= limit * (1.0 + 1e-12)) or np.any(trial <= 0.0):
                return np.inf
            return error(trial)

        from scipy import optimize

        best = optimize.minimize(
            cost,
            np.log(corners[tuned]),
            method="Nelder-Mead",
            options={"xatol": 1e-4, "fatol": 1e-7, "maxiter": 2000},
        )
        if best.fun < error(corners):
            prewarp = corners.copy()
            prewarp[tuned] = np.exp(best.x)
    sos = build(prewarp)
    sos.setflags(write=False)
    max_error = float(np.max(np.abs(np.abs(_sos_response(sos, frequency, dt)) / analog - 1.0)))
    return DiscreteWeighting(
        name=name,
        dt=dt,
        sos=sos,
        prewarp_hz=tuple(float(f) for f in prewarp),
        band_hz=(float(lo), float(hi)),
        max_error=max_error,
    )


def discrete_weighting(name: str, dt: float) -> DiscreteWeighting:
    """Digital version of a weighting for signals sampled every ``dt`` (cached).

    Parameters
    ----------
    name : str
        One of :data:`WEIGHTINGS` (case-insensitive).
    dt : float
        Sampling interval [s]; the Nyquist frequency ``1 / (2 dt)`` must lie above the
        weighting's band-limiting low-pass ``f2`` (``dt < 5 ms`` for ``Wk``, ``Wd``, ``We``).

    Returns
    -------
    DiscreteWeighting
        The sections and the achieved accuracy (module docstring). A ``UserWarning`` is
        issued when the error exceeds 1 % over the band (sample faster).

    Raises
    ------
    ParameterError
        Unknown name, or ``dt`` not positive and finite, or too coarse.
    """
    name = _weighting_name(name)
    dt = _dt(dt)
    f2 = WEIGHTING_PARAMETERS[name].f2
    if 0.5 / dt <= f2:
        raise ParameterError(
            f"dt = {dt!r} [s]: too coarse for {name}: the Nyquist frequency {0.5 / dt:g} Hz "
            f"must exceed its band-limiting frequency f2 = {f2:g} Hz (dt < {0.5 / f2:g} s)"
        )
    design = _design(name, dt)
    if design.max_error > WARN_ERROR:
        warnings.warn(
            f"{name} at dt = {dt:g} s deviates up to {100 * design.max_error:.1f} % from the "
            f"analog weighting over {design.band_hz[0]:g}-{design.band_hz[1]:g} Hz; "
            "sample faster for an accurate weighting",
            UserWarning,
            stacklevel=2,
        )
    return design


def weighted(signal_values, dt: float, name: str) -> np.ndarray:
    """Frequency-weight a sampled signal.

    Parameters
    ----------
    signal_values : array_like, shape (n,)
        Acceleration [m/s^2] (``We``: angular acceleration [rad/s^2]), sampled every
        ``dt``, at least 2 samples.
    dt : float
        Sampling interval [s].
    name : str
        One of :data:`WEIGHTINGS` (case-insensitive).

    Returns
    -------
    ndarray, shape (n,)
        Frequency-weighted acceleration [m/s^2], the filter starting from rest.

    Raises
    ------
    ParameterError
        Unknown weighting, invalid ``dt``, or a signal that is not 1-D, finite and at least
        2 samples long.
    """
    design = discrete_weighting(name, dt)
    x = _signal("signal", signal_values, "m/s^2")
    from scipy import signal

    return signal.sosfilt(np.array(design.sos), x)


# --------------------------------------------------------------------------------------
# metrics of a weighted signal
# --------------------------------------------------------------------------------------


def weighted_rms(a_w) -> float:
    """R.m.s. ``a_w = sqrt(mean(a_w(t)^2))`` of a weighted acceleration [m/s^2] (Eq. 1)."""
    x = _signal("a_w", a_w, "m/s^2", minimum=1)
    return float(np.sqrt(np.mean(x * x)))


def _tau(tau, dt: float) -> float:
    tau = check_number("tau", tau, "s", positive=True)
    if tau < dt:
        raise ParameterError(f"tau = {tau!r} [s]: must be at least dt = {dt!r} s")
    return tau


def running_rms(a_w, dt: float, tau: float = DEFAULT_TAU, method: str = "linear") -> np.ndarray:
    """Running r.m.s. of a weighted acceleration (ISO 2631-1 Eq. 6 or 7).

    Parameters
    ----------
    a_w : array_like, shape (n,)
        Weighted acceleration [m/s^2], sampled every ``dt``.
    dt : float
        Sampling interval [s].
    tau : float
        Integration time [s], default 1 s (ISO 2631-1 6.3.1).
    method : str
        ``"linear"`` (default, Eq. 6): ``sqrt((1/tau) int_{t-tau}^{t} a_w^2 dt)`` over the
        last ``N = round(tau / dt)`` samples, the signal taken as zero before its first
        sample (so the first ``tau`` ramps up and never exceeds the first full window).
        ``"exponential"`` (Eq. 7): ``sqrt((1/tau) int_{-inf}^{t} a_w^2 exp((s-t)/tau) ds)``,
        a one-pole average of ``a_w^2`` from rest.

    Returns
    -------
    ndarray, shape (n,)
        Running r.m.s. [m/s^2] at every sample.
    """
    dt = _dt(dt)
    tau = _tau(tau, dt)
    method = check_choice("method", method, RUNNING_RMS_METHODS)
    x = _signal("a_w", a_w, "m/s^2", minimum=1)
    square = x * x
    if method == "linear":
        n = max(1, round(tau / dt))
        total = np.concatenate([[0.0], np.cumsum(square)])
        window = total[1:] - total[np.maximum(np.arange(1, x.size + 1) - n, 0)]
        mean_square = window / n
    else:
        decay = math.exp(-dt / tau)
        from scipy import signal

        mean_square = signal.lfilter([dt / tau], [1.0, -decay], square)
    return np.sqrt(np.maximum(mean_square, 0.0))


def mtvv(a_w, dt: float, tau: float = DEFAULT_TAU, method: str = "linear") -> float:
    """Maximum transient vibration value: the largest :func:`running_rms` [m/s^2] (Eq. 8)."""
    return float(np.max(running_rms(a_w, dt, tau, method)))


def vdv(a_w, dt: float) -> float:
    """Vibration dose value ``(int a_w^4 dt)^(1/4)`` [m/s^1.75] (Eq. 9, rectangle rule).

    Parameters
    ----------
    a_w : array_like, shape (n,)
        Weighted acceleration [m/s^2], sampled every ``dt``.
    dt : float
        Sampling interval [s].
    """
    dt = _dt(dt)
    x = _signal("a_w", a_w, "m/s^2", minimum=1)
    return float((np.sum(x**4) * dt) ** 0.25)


def crest_factor(a_w) -> float:
    """Crest factor ``max |a_w| / a_w`` (dimensionless); NaN for an all-zero signal."""
    x = _signal("a_w", a_w, "m/s^2", minimum=1)
    rms = math.sqrt(float(np.mean(x * x)))
    return float(np.max(np.abs(x)) / rms) if rms > 0.0 else math.nan


def axis_factors(purpose: str = "comfort") -> tuple[float, float, float]:
    """Seat-surface axis factors ``(k_x, k_y, k_z)``: comfort 1, 1, 1; health 1.4, 1.4, 1."""
    return AXIS_FACTORS[_purpose(purpose)]


def combined_value(a_x: float, a_y: float, a_z: float, purpose: str = "comfort") -> float:
    """Vibration total value ``sqrt((k_x a_x)^2 + (k_y a_y)^2 + (k_z a_z)^2)`` [m/s^2].

    Parameters
    ----------
    a_x, a_y, a_z : float
        Weighted r.m.s. per axis [m/s^2] (x, y with ``Wd``, z with ``Wk``).
    purpose : str
        ``"comfort"`` or ``"health"`` (:data:`AXIS_FACTORS`).
    """
    k = axis_factors(purpose)
    values = [
        check_number(f"a_{axis}", a, "m/s^2", nonnegative=True)
        for axis, a in zip(AXES, (a_x, a_y, a_z), strict=True)
    ]
    return math.sqrt(sum((ki * a) ** 2 for ki, a in zip(k, values, strict=True)))


def combined_vdv(v_x: float, v_y: float, v_z: float, purpose: str = "comfort") -> float:
    """Total VDV ``((k_x VDV_x)^4 + (k_y VDV_y)^4 + (k_z VDV_z)^4)^(1/4)`` [m/s^1.75]."""
    k = axis_factors(purpose)
    values = [
        check_number(f"vdv_{axis}", v, "m/s^1.75", nonnegative=True)
        for axis, v in zip(AXES, (v_x, v_y, v_z), strict=True)
    ]
    return sum((ki * v) ** 4 for ki, v in zip(k, values, strict=True)) ** 0.25


def comfort_labels(a_v: float) -> tuple[str, ...]:
    """Every comfort reaction of ISO 2631-1 Annex C.2.3 whose range holds ``a_v``.

    Parameters
    ----------
    a_v : float
        Vibration total value [m/s^2].

    Returns
    -------
    tuple of str
        One or two labels, mildest first: "less than 0.315" is "not uncomfortable" (0.315
        itself is "a little uncomfortable"), the bounded ranges are inclusive at both ends,
        "greater than 2" is strict (2.0 is only "very uncomfortable").
    """
    a = check_number("a_v", a_v, "m/s^2", nonnegative=True)
    labels = []
    for label, low, high in COMFORT_REACTIONS:
        if label == "not uncomfortable":
            inside = a < high
        elif math.isinf(high):
            inside = a > low
        else:
            inside = low <= a <= high
        if inside:
            labels.append(label)
    return tuple(labels)


def comfort_label(a_v: float) -> str:
    """The single most likely comfort reaction to ``a_v`` [m/s^2] (Annex C.2.3).

    Where two ranges overlap the label switches at the midpoint of the overlap
    (:data:`COMFORT_LABEL_THRESHOLDS`: 0.315, 0.565, 0.9, 1.425, 2.25 m/s^2); a value
    exactly at a threshold takes the harsher label.
    """
    a = check_number("a_v", a_v, "m/s^2", nonnegative=True)
    index = sum(a >= threshold for threshold in COMFORT_LABEL_THRESHOLDS)
    return COMFORT_REACTIONS[index][0]


# --------------------------------------------------------------------------------------
# seat evaluation
# --------------------------------------------------------------------------------------


def _finite_or_none(value: float):
    return float(value) if math.isfinite(value) else None


@dataclass(frozen=True)
class AxisComfort:
    """Metrics of one seat axis.

    Attributes
    ----------
    axis : str
        ``"x"``, ``"y"`` or ``"z"`` (body frame).
    weighting : str
        Its frequency weighting (``Wd``, ``Wd``, ``Wk``).
    k : float
        Its axis factor.
    weighted_rms : float
        ``a_w`` [m/s^2], without the axis factor.
    mtvv : float
        Maximum of the running r.m.s. [m/s^2].
    vdv : float
        Vibration dose value [m/s^1.75], without the axis factor.
    crest_factor : float
        ``max |a_w(t)| / a_w`` (NaN for a zero signal).
    peak : float
        ``max |a_w(t)|`` [m/s^2].
    weighted_acceleration : ndarray, shape (n,)
        ``a_w(t)`` [m/s^2].
    running_rms : ndarray, shape (n,)
        Running r.m.s. [m/s^2].
    """

    axis: str
    weighting: str
    k: float
    weighted_rms: float
    mtvv: float
    vdv: float
    crest_factor: float
    peak: float
    weighted_acceleration: np.ndarray = field(compare=False, repr=False)
    running_rms: np.ndarray = field(compare=False, repr=False)

    def to_dict(self) -> dict:
        """The scalar metrics, JSON-ready (a NaN crest factor becomes None)."""
        return {
            "weighting": self.weighting,
            "k": self.k,
            "weighted_rms_m_s2": self.weighted_rms,
            "mtvv_m_s2": self.mtvv,
            "vdv_m_s1_75": self.vdv,
            "crest_factor": _finite_or_none(self.crest_factor),
            "peak_m_s2": self.peak,
        }


@dataclass(frozen=True)
class SeatComfort:
    """ISO 2631-1 evaluation of the seat-surface vibration.

    Attributes
    ----------
    t : ndarray, shape (n,)
        Time [s].
    x, y, z : AxisComfort
        Per-axis metrics (``Wd``, ``Wd``, ``Wk``).
    purpose : str
        ``"comfort"`` or ``"health"``: which axis factors ``k`` were applied.
    axis_factors : tuple of float
        ``(k_x, k_y, k_z)``.
    seat_weighted_rms : float
        Vibration total value ``a_v = sqrt(sum (k a_w)^2)`` [m/s^2].
    vdv : float
        Total vibration dose value ``(sum (k VDV)^4)^(1/4)`` [m/s^1.75].
    comfort_value : float
        Total value with the comfort factors (1, 1, 1) [m/s^2], the input of the Annex C
        labels; equal to ``seat_weighted_rms`` when ``purpose == "comfort"``.
    comfort_label : str
        Most likely comfort reaction (:func:`comfort_label`).
    comfort_labels : tuple of str
        Every matching reaction (:func:`comfort_labels`).
    dt : float
        Sampling interval [s].
    duration : float
        Evaluated duration ``n dt`` [s].
    tau : float
        Running-r.m.s. integration time [s].
    running_rms_method : str
        ``"linear"`` (Eq. 6) or ``"exponential"`` (Eq. 7).
    """

    t: np.ndarray = field(compare=False, repr=False)
    x: AxisComfort
    y: AxisComfort
    z: AxisComfort
    purpose: str
    axis_factors: tuple[float, float, float]
    seat_weighted_rms: float
    vdv: float
    comfort_value: float
    comfort_label: str
    comfort_labels: tuple[str, ...]
    dt: float
    duration: float
    tau: float
    running_rms_method: str

    @property
    def axes(self) -> tuple[AxisComfort, AxisComfort, AxisComfort]:
        """``(x, y, z)``."""
        return (self.x, self.y, self.z)

    def to_dict(self) -> dict:
        """All scalar results, JSON-ready.

        Keys: ``purpose``, ``axis_factors``, ``seat_weighted_rms_m_s2`` (``a_v``),
        ``vdv_m_s1_75`` (total VDV), ``comfort_value_m_s2``, ``comfort_label``,
        ``comfort_labels``, ``crest_factor_max``, ``duration_s``, ``dt_s``,
        ``running_rms_tau_s``, ``running_rms_method`` and ``axes`` (per axis, see
        :meth:`AxisComfort.to_dict`).
        """
        crest = [a.crest_factor for a in self.axes if math.isfinite(a.crest_factor)]
        return {
            "purpose": self.purpose,
            "axis_factors": dict(zip(AXES, self.axis_factors, strict=True)),
            "seat_weighted_rms_m_s2": self.seat_weighted_rms,
            "vdv_m_s1_75": self.vdv,
            "comfort_value_m_s2": self.comfort_value,
            "comfort_label": self.comfort_label,
            "comfort_labels": list(self.comfort_labels),
            "crest_factor_max": max(crest) if crest else None,
            "duration_s": self.duration,
            "dt_s": self.dt,
            "running_rms_tau_s": self.tau,
            "running_rms_method": self.running_rms_method,
            "axes": {a.axis: a.to_dict() for a in self.axes},
        }

    def plot(self):
        """Weighted accelerations and running r.m.s. per axis over time.

        Returns
        -------
        matplotlib.figure.Figure
        """
        fig = new_figure(10.0, 8.0)
        panels = fig.subplots(3, 1, sharex=True)
        for ax, result in zip(panels, self.axes, strict=True):
            ax.plot(
                self.t,
                result.weighted_acceleration,
                lw=0.6,
                color="0.55",
                label=f"a_w{result.axis} ({result.weighting})",
            )
            ax.plot(
                self.t,
                result.running_rms,
                lw=1.8,
                color="tab:blue",
                label=f"running r.m.s. (τ = {self.tau:g} s, {self.running_rms_method})",
            )
            ax.axhline(
                result.weighted_rms,
                color="tab:red",
                ls="--",
                lw=1.2,
                label=f"a_w = {result.weighted_rms:.3f} m/s²",
            )
            i = int(np.argmax(result.running_rms))
            ax.plot(
                self.t[i],
                result.mtvv,
                "v",
                color="tab:orange",
                label=f"MTVV = {result.mtvv:.3f} m/s²",
            )
            ax.set_ylabel(f"{result.axis}: a_w [m/s²]")
            ax.set_title(
                f"{result.axis} axis, {result.weighting}, k = {result.k:g}: "
                f"VDV = {result.vdv:.3f} m/s^1.75, crest factor = {result.crest_factor:.2f}",
                fontsize=9,
            )
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize=8, loc="upper right", ncols=2)
        panels[-1].set_xlabel("time [s]")
        fig.suptitle(
            f"ISO 2631-1 seat vibration ({self.purpose}): a_v = {self.seat_weighted_rms:.3f} m/s², "
            f"VDV = {self.vdv:.3f} m/s^1.75, {self.comfort_label}"
        )
        return fig


def _time_step(t: np.ndarray) -> float:
    """Uniform sampling interval of ``t`` [s] or ParameterError."""
    steps = np.diff(t)
    dt = float((t[-1] - t[0]) / (t.size - 1))
    if not dt > 0.0 or np.any(steps <= 0.0):
        i = int(np.argmax(steps <= 0.0))
        raise ParameterError(
            f"t[{i + 1}] = {t[i + 1]!r} [s]: time must increase strictly (t[{i}] = {t[i]!r})"
        )
    deviation = np.abs(steps - dt)
    if np.max(deviation) > 1e-6 * dt:
        i = int(np.argmax(deviation))
        raise ParameterError(
            f"t[{i + 1}] - t[{i}] = {steps[i]!r} [s]: samples must be uniformly spaced "
            f"(mean step {dt!r} s)"
        )
    return dt


def seat_comfort(
    t,
    ax,
    ay,
    az,
    purpose: str = "comfort",
    tau: float = DEFAULT_TAU,
    running_rms_method: str = "linear",
) -> SeatComfort:
    """ISO 2631-1 evaluation of seat-surface accelerations.

    Parameters
    ----------
    t : array_like, shape (n,)
        Uniformly spaced time [s]; the record must last at least ``tau``.
    ax, ay, az : array_like, shape (n,)
        Unweighted seat acceleration along x (forward), y (left), z (up) [m/s^2].
    purpose : str
        ``"comfort"`` (axis factors 1, 1, 1; ISO 2631-1 8.2.2) or ``"health"``
        (1.4, 1.4, 1; 7.2.2).
    tau : float
        Running-r.m.s. integration time [s].
    running_rms_method : str
        ``"linear"`` (Eq. 6, default) or ``"exponential"`` (Eq. 7).

    Returns
    -------
    SeatComfort

    Raises
    ------
    ParameterError
        Non-uniform or non-increasing ``t``, mismatched lengths, non-finite samples, a
        record shorter than ``tau``, unknown ``purpose`` or method, or a sampling interval
        too coarse for the weightings (``dt < 5 ms``).
    """
    purpose = _purpose(purpose)
    running_rms_method = check_choice("running_rms_method", running_rms_method, RUNNING_RMS_METHODS)
    t = _signal("t", t, "s")
    accelerations = []
    for axis, values in zip(AXES, (ax, ay, az), strict=True):
        a = _signal(f"a{axis}", values, "m/s^2")
        if a.size != t.size:
            raise ParameterError(
                f"a{axis}: {a.size} samples [m/s^2], but t has {t.size}: lengths must match"
            )
        accelerations.append(a)
    dt = _time_step(t)
    tau = _tau(tau, dt)
    duration = t.size * dt
    if duration < tau * (1.0 - 1e-9):
        raise ParameterError(
            f"t: duration {duration:g} [s] is too short: at least tau = {tau:g} s is needed "
            "for the running r.m.s. and MTVV"
        )
    k = AXIS_FACTORS[purpose]
    results = []
    for axis, a, ki in zip(AXES, accelerations, k, strict=True):
        name = SEAT_WEIGHTINGS[axis]
        a_w = weighted(a, dt, name)
        running = running_rms(a_w, dt, tau, running_rms_method)
        results.append(
            AxisComfort(
                axis=axis,
                weighting=name,
                k=ki,
                weighted_rms=weighted_rms(a_w),
                mtvv=float(np.max(running)),
                vdv=vdv(a_w, dt),
                crest_factor=crest_factor(a_w),
                peak=float(np.max(np.abs(a_w))),
                weighted_acceleration=a_w,
                running_rms=running,
            )
        )
    rms = [r.weighted_rms for r in results]
    a_v = combined_value(*rms, purpose=purpose)
    comfort = combined_value(*rms, purpose="comfort")
    return SeatComfort(
        t=t,
        x=results[0],
        y=results[1],
        z=results[2],
        purpose=purpose,
        axis_factors=k,
        seat_weighted_rms=a_v,
        vdv=combined_vdv(*(r.vdv for r in results), purpose=purpose),
        comfort_value=comfort,
        comfort_label=comfort_label(comfort),
        comfort_labels=comfort_labels(comfort),
        dt=dt,
        duration=duration,
        tau=tau,
        running_rms_method=running_rms_method,
    )


def seat_comfort_of(
    result,
    purpose: str = "comfort",
    tau: float = DEFAULT_TAU,
    running_rms_method: str = "linear",
    gravity: float | None = None,
) -> SeatComfort:
    """ISO 2631-1 evaluation of a simulation's driver-seat accelerations.

    Parameters
    ----------
    result : cabctl.sim.simulation.SimulationResult
        A simulation; its outputs ``seat_acceleration_x|y|z`` are the *kinematic*
        accelerations of the driver-seat point (second time derivative of its position),
        resolved in the cab's body frame, gravity excluded, sampled every ``dt``.
    purpose, tau, running_rms_method
        As in :func:`seat_comfort`.
    gravity : float, optional
        Gravitational acceleration [m/s^2]. When given, the evaluation uses what an
        accelerometer fixed to the seat measures instead: the specific force
        ``a - g`` in the body frame, i.e. the kinematic acceleration plus
        ``g (-sin psi, cos psi sin theta, cos psi cos theta - 1)`` from the roll ``theta``
        and pitch ``psi`` (Tait-Bryan Z-Y-X), with the static 1 g of the z axis removed
        (the weightings reject it anyway, but a filter starting from rest would ring).
        At cab roll and pitch frequencies (around 1 Hz) this tilt term ``g theta`` can be
        comparable to the kinematic lateral acceleration. Default: kinematic only.

    Returns
    -------
    SeatComfort
    """
    outputs = result.outputs
    accelerations = [np.asarray(outputs[f"seat_acceleration_{axis}"], dtype=float) for axis in AXES]
    if gravity is not None:
        g = check_number("gravity", gravity, "m/s^2", nonnegative=True)
        theta = np.asarray(outputs["theta"], dtype=float)
        psi = np.asarray(outputs["psi"], dtype=float)
        accelerations[0] = accelerations[0] - g * np.sin(psi)
        accelerations[1] = accelerations[1] + g * np.cos(psi) * np.sin(theta)
        accelerations[2] = accelerations[2] + g * (np.cos(psi) * np.cos(theta) - 1.0)
    return seat_comfort(result.t, *accelerations, purpose, tau, running_rms_method)


# --------------------------------------------------------------------------------------
# figures
# --------------------------------------------------------------------------------------


def plot_weightings(f_min: float = 0.01, f_max: float = 400.0, dt: float | None = None):
    """Magnitude of the four weightings in dB versus frequency.

    Parameters
    ----------
    f_min, f_max : float
        Frequency range [Hz] (logarithmic axis).
    dt : float, optional
        Sampling interval [s]: also draw the digital filters of :func:`discrete_weighting`
        (dashed, up to 0.45 / dt).

    Returns
    -------
    matplotlib.figure.Figure
    """
    f_min = check_number("f_min", f_min, "Hz", positive=True)
    f_max = check_number("f_max", f_max, "Hz", positive=True)
    if f_max <= f_min:
        raise ParameterError(f"f_max = {f_max!r} [Hz]: must exceed f_min = {f_min!r} Hz")
    frequency = np.geomspace(f_min, f_max, 800)
    fig = new_figure(11.0, 5.5)
    ax = fig.subplots()
    colours = {"Wk": "tab:blue", "Wd": "tab:red", "We": "tab:green", "Wf": "tab:purple"}
    for name in WEIGHTINGS:
        magnitude = weighting_magnitude(name, frequency)
        ax.semilogx(frequency, 20.0 * np.log10(magnitude), color=colours[name], lw=1.6, label=name)
        if dt is not None:
            design = discrete_weighting(name, dt)
            shown = frequency[frequency < 0.45 / design.dt]
            h = np.abs(_sos_response(design.sos, shown, design.dt))
            ax.semilogx(
                shown,
                20.0 * np.log10(np.maximum(h, 1e-300)),
                color=colours[name],
                lw=1.0,
                ls="--",
                label=f"{name} digital, dt = {design.dt:g} s",
            )
    ax.axvspan(0.5, 80.0, color="0.92", zorder=0, label="0.5-80 Hz (Wk, Wd, We)")
    ax.set_xlim(f_min, f_max)
    ax.set_ylim(-60.0, 5.0)
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("|W| [dB]")
    ax.set_title("ISO 2631-1 frequency weightings (Annex A, band limiting included)")
    ax.grid(True, which="both", alpha=0.3)
    fig.legend(fontsize=8, loc="outside right upper")
    return fig
