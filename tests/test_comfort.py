"""Tests of cabctl.comfort: ISO 2631-1 weightings, the digital filter and the metrics."""

from __future__ import annotations

import json
import math
import warnings
from decimal import Decimal
from types import SimpleNamespace

import control
import numpy as np
import pytest
from scipy import signal

from cabctl import CabParams, ParameterError
from cabctl import comfort as cf

DT = 1e-3

# ISO 2631-1:1997 Tables 3 and 4: weighting factors x 1000 at the *nominal* one-third-octave
# frequencies (the standard evaluates the Annex A formulas there, not at 10^(n/10) Hz:
# tabulated Wk deviates by up to 1.8 % from the formulas at the exact band centres, by
# less than one printed digit at the nominal ones). Transcribed from third-party copies
# of the tables found with the code search (three independent copies of Wk and Wd agree);
# kept as strings so that each entry's printed precision sets its tolerance.
NOMINAL_HZ = (
    "0.1 0.125 0.16 0.2 0.25 0.315 0.4 0.5 0.63 0.8 1 1.25 1.6 2 2.5 3.15 4 5 6.3 8 "
    "10 12.5 16 20 25 31.5 40 50 63 80 100 125 160 200 250 315 400"
).split()
TABLE_X1000 = {
    "Wk": (
        "31.2 48.6 79.0 121 182 263 352 418 459 477 482 484 494 531 631 804 967 1039 1054 "
        "1036 988 902 768 636 513 405 314 246 186 132 88.7 54.0 28.5 15.2 7.90 3.98 1.95"
    ).split(),
    # The 10 Hz entry reads 212 in every copy found, but the Annex A formula gives 201.7
    # (and its neighbours 253 and 161 fall off as 1/f, which puts 10 Hz at 202): taken as a
    # misprint of the table and left out (None); see test_wd_10_hz_entry.
    "Wd": (
        "62.4 97.3 158 243 365 530 713 853 944 992 1011 1008 968 890 776 642 512 409 323 "
        "253 None 161 125 100 80.0 63.2 49.4 38.8 29.5 21.1 14.1 8.63 4.55 2.43 1.26 0.64 "
        "0.31"
    ).split(),
    "We": (
        "62.5 97.5 159 245 368 536 723 862 939 941 880 772 632 512 409 323 253 202 160 125 "
        "100 80.1 62.5 50.0 39.9 31.6 24.7 19.4 14.8 10.5"
    ).split(),
}
WF_NOMINAL_HZ = (
    "0.02 0.025 0.0315 0.04 0.05 0.063 0.08 0.1 0.125 0.16 0.2 0.25 0.315 0.4 0.5 0.63 "
    "0.8 1 1.25 1.6 2 2.5 3.15 4"
).split()
WF_TABLE_X1000 = (
    "24.2 37.7 59.7 97.1 157 267 461 695 895 1006 992 854 619 384 224 116 53.0 23.5 9.98 "
    "3.77 1.55 0.64 0.25 0.097"
).split()


def _annex_a(name: str, f) -> np.ndarray:
    """ISO 2631-1 Annex A, evaluated here independently of the module with complex numbers."""
    table = {  # Table A.1: f1, f2, f3, f4, Q4, f5, Q5, f6, Q6 [Hz]
        "Wk": (0.4, 100.0, 12.5, 12.5, 0.63, 2.37, 0.91, 3.35, 0.91),
        "Wd": (0.4, 100.0, 2.0, 2.0, 0.63, None, None, None, None),
        "We": (0.4, 100.0, 1.0, 1.0, 0.63, None, None, None, None),
        "Wf": (0.08, 0.63, math.inf, 0.25, 0.86, 0.0625, 0.80, 0.10, 0.80),
    }
    f1, f2, f3, f4, q4, f5, q5, f6, q6 = table[name]
    q1 = q2 = 1.0 / math.sqrt(2.0)
    p = 2j * np.pi * np.asarray(f, dtype=float)
    w1, w2, w3, w4 = (2.0 * np.pi * x for x in (f1, f2, f3, f4))
    h_h = 1.0 / (1.0 + w1 / (q1 * p) + (w1 / p) ** 2)
    h_l = 1.0 / (1.0 + p / (q2 * w2) + (p / w2) ** 2)
    h_t = (1.0 + p / w3) / (1.0 + p / (q4 * w4) + (p / w4) ** 2)
    h_s = 1.0
    if f5 is not None:
        w5, w6 = 2.0 * np.pi * f5, 2.0 * np.pi * f6
        h_s = (p**2 + p * w5 / q5 + w5**2) / (p**2 + p * w6 / q6 + w6**2)
    return h_h * h_l * h_t * h_s


def _digit(text: str) -> float:
    """One unit in the last printed digit of ``text``."""
    return 10.0 ** Decimal(text).as_tuple().exponent


# --------------------------------------------------------------------------------------
# analog weightings
# --------------------------------------------------------------------------------------


def test_parameters_are_table_a1():
    p = cf.WEIGHTING_PARAMETERS
    assert cf.WEIGHTINGS == ("Wk", "Wd", "We", "Wf")
    assert (p["Wk"].f1, p["Wk"].f2, p["Wk"].f3, p["Wk"].f4, p["Wk"].q4) == (
        0.4,
        100.0,
        12.5,
        12.5,
        0.63,
    )
    assert (p["Wk"].f5, p["Wk"].q5, p["Wk"].f6, p["Wk"].q6) == (2.37, 0.91, 3.35, 0.91)
    assert (p["Wd"].f3, p["Wd"].f4, p["Wd"].f5) == (2.0, 2.0, None)
    assert (p["We"].f3, p["We"].f4, p["We"].f5) == (1.0, 1.0, None)
    assert (p["Wf"].f1, p["Wf"].f2, p["Wf"].f3, p["Wf"].f4, p["Wf"].q4) == (
        0.08,
        0.63,
        math.inf,
        0.25,
        0.86,
    )
    assert (p["Wf"].f5, p["Wf"].q5, p["Wf"].f6, p["Wf"].q6) == (0.0625, 0.80, 0.10, 0.80)
    assert p["Wk"].q1 == p["Wk"].q2 == pytest.approx(1.0 / math.sqrt(2.0), rel=1e-15)


@pytest.mark.parametrize("name", cf.WEIGHTINGS)
def test_transfer_function_is_the_annex_a_product(name):
    # Same formulas, two codings (polynomial product in python-control vs. the factors in
    # complex arithmetic here): they agree to round-off; 1e-9 leaves room for the
    # cancellation in Wf's eighth-order polynomials with coefficients spanning 1e-9..1e9.
    sys = cf.weighting(name)
    assert isinstance(sys, control.TransferFunction)
    f = np.geomspace(0.01, 1000.0, 97)
    np.testing.assert_allclose(sys(2j * np.pi * f), _annex_a(name, f), rtol=1e-9)
    np.testing.assert_allclose(cf.weighting_magnitude(name, f), np.abs(_annex_a(name, f)))
    assert abs(sys(0.0)) == 0.0  # band limiting: no response to a static acceleration


@pytest.mark.parametrize("name", ["Wk", "Wd", "We", "Wf"])
def test_weighting_factors_of_tables_3_and_4(name):
    # Tolerance: one unit in each entry's last printed digit (3 significant figures, fewer
    # for the smallest Wd/Wf entries; 0.1-0.2 % for most entries): half a digit is the
    # printed rounding, and the standard's own evaluation differs from the formulas here by
    # up to 0.7 digit more (Wk at 16 Hz: 768 printed, 768.7 computed). Still far below the
    # 1.8 % between evaluating at nominal and at exact band centres.
    if name == "Wf":
        frequencies, table = WF_NOMINAL_HZ, WF_TABLE_X1000
    else:
        frequencies, table = NOMINAL_HZ[: len(TABLE_X1000[name])], TABLE_X1000[name]
    checked = 0
    for f, entry in zip(frequencies, table, strict=True):
        if entry == "None":
            continue
        computed = 1000.0 * cf.weighting_magnitude(name, float(f))
        assert abs(computed - float(entry)) <= _digit(entry), (f, entry, computed)
        checked += 1
    assert checked >= 23


def test_wd_10_hz_entry():
    # The formula's value, which rounds to 202 (not the tabulated 212) and sits on the
    # velocity-proportional slope |Wd| ~ f3/f = 0.2 of the transition above 2 Hz.
    assert round(1000.0 * float(cf.weighting_magnitude("Wd", 10.0))) == 202


def test_anchor_values():
    # |Wk(1 Hz)| = 0.482 (Table 3), Wk peaks at 1.054-1.055 between 5 and 6.5 Hz (Table 3:
    # 1.039 at 5 Hz, 1.054 at 6.3 Hz); ISO 8041 reference values at 100 rad/s (15.915 Hz):
    # Wd 0.1261, We 0.06287 (4 significant figures: half a digit tolerance).
    assert float(cf.weighting_magnitude("Wk", 1.0)) == pytest.approx(0.482, abs=5e-4)
    f = np.linspace(4.0, 8.0, 4001)
    magnitude = cf.weighting_magnitude("Wk", f)
    assert 5.0 <= f[np.argmax(magnitude)] <= 6.5
    assert magnitude.max() == pytest.approx(1.0545, abs=5e-4)
    f_ref = 100.0 / (2.0 * math.pi)
    assert float(cf.weighting_magnitude("Wd", f_ref)) == pytest.approx(0.1261, abs=5e-5)
    assert float(cf.weighting_magnitude("We", f_ref)) == pytest.approx(0.06287, abs=5e-6)


def test_weighting_factors_multiply_to_the_weighting():
    factors = cf.weighting_factors("wk")  # names are case-insensitive
    assert list(factors) == ["H_h", "H_l", "H_t", "H_s"]
    assert list(cf.weighting_factors("Wd")) == ["H_h", "H_l", "H_t"]
    s = 2j * np.pi * np.array([0.3, 3.0, 30.0])
    product = np.prod([tf(s) for tf in factors.values()], axis=0)
    np.testing.assert_allclose(product, cf.weighting("Wk")(s), rtol=1e-12)


# --------------------------------------------------------------------------------------
# digital filter
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("name", "band"),
    [("Wk", (0.5, 80.0)), ("Wd", (0.5, 80.0)), ("We", (0.5, 80.0)), ("Wf", (0.02, 4.0))],
)
def test_discrete_filter_matches_analog(name, band):
    # Required: within 1 % (0.1 dB) of the analog magnitude over the band at 1 kHz. The
    # pre-warp tuning achieves about 0.3 %; corner pre-warping alone gives 1.4 % at 80 Hz.
    design = cf.discrete_weighting(name, DT)
    f = np.geomspace(*band, 500)
    _, h = signal.sosfreqz(design.sos, worN=f, fs=1.0 / DT)
    error = np.abs(h) / cf.weighting_magnitude(name, f) - 1.0
    assert np.max(np.abs(error)) < 0.01
    assert design.max_error < 0.01
    poles = np.concatenate([np.roots(section[3:]) for section in design.sos])
    assert np.all(np.abs(poles) < 1.0)  # stable


def test_sine_through_the_filter():
    # 4 Hz sine, 20 s at 1 kHz; r.m.s. over the last 10 s (40 whole periods), after the
    # start-up transient (slowest pole: the 0.4 Hz high pass, decay 1.8 1/s: e^-18 left).
    # Tolerance 0.2 %: the filter's magnitude error at 4 Hz is below 0.1 % (asserted).
    amplitude, f = 1.3, 4.0
    t = np.arange(20000) * DT
    a_w = cf.weighted(amplitude * np.sin(2 * np.pi * f * t), DT, "Wk")
    expected = amplitude / math.sqrt(2.0) * float(cf.weighting_magnitude("Wk", f))
    _, h = signal.sosfreqz(cf.discrete_weighting("Wk", DT).sos, worN=[f], fs=1.0 / DT)
    assert abs(abs(h[0]) / cf.weighting_magnitude("Wk", f) - 1.0) < 1e-3
    assert cf.weighted_rms(a_w[10000:]) == pytest.approx(expected, rel=2e-3)


def test_coarse_sampling_warns():
    # At 250 Hz the 100 Hz band limit sits just below the Nyquist frequency: the digital
    # filter is inaccurate near 80 Hz, which the user is told.
    with pytest.warns(UserWarning, match="sample faster"):
        design = cf.discrete_weighting("Wk", 4e-3)
    assert design.max_error > 0.01


# --------------------------------------------------------------------------------------
# metrics
# --------------------------------------------------------------------------------------


def test_vdv_of_a_sine():
    # sum(sin^4) over whole periods is exactly 3/8 per sample (>= 5 samples per period), so
    # the rectangle rule reproduces (3/8 A^4 T)^(1/4) to round-off.
    amplitude, f, n = 0.8, 5.0, 7000
    t = np.arange(n) * DT
    x = amplitude * np.sin(2 * np.pi * f * t)
    assert cf.vdv(x, DT) == pytest.approx((3.0 / 8.0 * amplitude**4 * n * DT) ** 0.25, rel=1e-12)


def test_crest_factor_and_rms_of_a_sine():
    # 5 Hz at 1 kHz: 200 samples per period, the crest itself is a sample (t = 50 ms).
    x = 2.0 * np.sin(2 * np.pi * 5.0 * np.arange(2000) * DT)
    assert cf.weighted_rms(x) == pytest.approx(2.0 / math.sqrt(2.0), rel=1e-12)
    assert cf.crest_factor(x) == pytest.approx(math.sqrt(2.0), rel=1e-12)
    assert math.isnan(cf.crest_factor(np.zeros(10)))


def test_running_rms_of_a_stationary_sine():
    amplitude, f = 1.5, 5.0
    t = np.arange(12000) * DT
    x = amplitude * np.sin(2 * np.pi * f * t)
    target = amplitude / math.sqrt(2.0)
    # Linear (Eq. 6): every full 1 s window holds 5 whole periods: exact to round-off.
    linear = cf.running_rms(x, DT, tau=1.0)
    np.testing.assert_allclose(linear[1000:], target, rtol=1e-9)
    assert np.all(linear[:999] <= target * (1 + 1e-12))  # the ramp-up never overshoots
    assert cf.mtvv(x, DT) == pytest.approx(target, rel=1e-9)
    # Exponential (Eq. 7): the one-pole average passes the 2f component of sin^2 with gain
    # g = 1/sqrt(1 + (4 pi f tau)^2), a ripple of +-g/2 on the r.m.s.; after 10 tau the
    # start-up (e^-10) is negligible.
    g = 1.0 / math.sqrt(1.0 + (4.0 * math.pi * f) ** 2)
    exponential = cf.running_rms(x, DT, tau=1.0, method="exponential")
    assert np.max(np.abs(exponential[10000:] / target - 1.0)) <= g / 2 + 1e-3


def test_combined_values_by_hand():
    assert cf.combined_value(0.3, 0.4, 1.2) == pytest.approx(math.sqrt(0.09 + 0.16 + 1.44))
    assert cf.combined_value(0.3, 0.4, 1.2, purpose="health") == pytest.approx(
        math.sqrt(1.96 * 0.09 + 1.96 * 0.16 + 1.44)
    )
    assert cf.combined_vdv(1.0, 2.0, 3.0, "health") == pytest.approx(
        (1.4**4 * (1.0 + 16.0) + 81.0) ** 0.25
    )
    assert cf.axis_factors("comfort") == (1.0, 1.0, 1.0)
    assert cf.axis_factors("health") == (1.4, 1.4, 1.0)


def test_seat_comfort_combines_the_axes():
    t = np.arange(8000) * DT
    ax = 0.3 * np.sin(2 * np.pi * 1.0 * t)
    ay = 0.2 * np.sin(2 * np.pi * 2.0 * t + 0.5)
    az = 0.6 * np.sin(2 * np.pi * 6.0 * t)
    comfort = cf.seat_comfort(t, ax, ay, az)
    health = cf.seat_comfort(t, ax, ay, az, purpose="health")
    assert (comfort.x.weighting, comfort.y.weighting, comfort.z.weighting) == ("Wd", "Wd", "Wk")
    wx, wy, wz = (r.weighted_rms for r in comfort.axes)
    vx, vy, vz = (r.vdv for r in comfort.axes)
    # By hand; pure arithmetic on the per-axis values, so round-off only.
    assert comfort.seat_weighted_rms == pytest.approx(math.sqrt(wx**2 + wy**2 + wz**2), 1e-12)
    assert health.seat_weighted_rms == pytest.approx(
        math.sqrt((1.4 * wx) ** 2 + (1.4 * wy) ** 2 + wz**2), 1e-12
    )
    assert comfort.vdv == pytest.approx((vx**4 + vy**4 + vz**4) ** 0.25, 1e-12)
    assert health.vdv == pytest.approx(((1.4 * vx) ** 4 + (1.4 * vy) ** 4 + vz**4) ** 0.25, 1e-12)
    # The per-axis a_w is the weighted sine's r.m.s.: A/sqrt(2) |W(f)| up to the start-up
    # transient of the 0.4 Hz band limit, which over 8 s costs 0.2 % at 6 Hz (1 % tolerance).
    assert wz == pytest.approx(0.6 / math.sqrt(2) * cf.weighting_magnitude("Wk", 6.0), rel=0.01)
    # The Annex C label always uses the comfort total value.
    assert health.comfort_value == pytest.approx(comfort.seat_weighted_rms, rel=1e-12)
    assert health.comfort_label == comfort.comfort_label
    assert comfort.comfort_label == cf.comfort_label(comfort.seat_weighted_rms)
    assert comfort.duration == pytest.approx(8.0)
    assert comfort.dt == pytest.approx(DT)


@pytest.mark.parametrize(
    ("a_v", "labels", "primary"),
    [
        (0.0, ("not uncomfortable",), "not uncomfortable"),
        (0.3149, ("not uncomfortable",), "not uncomfortable"),
        (0.315, ("a little uncomfortable",), "a little uncomfortable"),
        (0.5, ("a little uncomfortable", "fairly uncomfortable"), "a little uncomfortable"),
        (0.565, ("a little uncomfortable", "fairly uncomfortable"), "fairly uncomfortable"),
        (0.63, ("a little uncomfortable", "fairly uncomfortable"), "fairly uncomfortable"),
        (0.64, ("fairly uncomfortable",), "fairly uncomfortable"),
        (0.8, ("fairly uncomfortable", "uncomfortable"), "fairly uncomfortable"),
        (1.0, ("fairly uncomfortable", "uncomfortable"), "uncomfortable"),
        (1.01, ("uncomfortable",), "uncomfortable"),
        (1.25, ("uncomfortable", "very uncomfortable"), "uncomfortable"),
        (1.6, ("uncomfortable", "very uncomfortable"), "very uncomfortable"),
        (2.0, ("very uncomfortable",), "very uncomfortable"),
        (2.01, ("very uncomfortable", "extremely uncomfortable"), "very uncomfortable"),
        (2.5, ("very uncomfortable", "extremely uncomfortable"), "extremely uncomfortable"),
        (4.0, ("extremely uncomfortable",), "extremely uncomfortable"),
    ],
)
def test_comfort_labels(a_v, labels, primary):
    assert cf.comfort_labels(a_v) == labels
    assert cf.comfort_label(a_v) == primary


# --------------------------------------------------------------------------------------
# invalid input
# --------------------------------------------------------------------------------------

_T = np.arange(2000) * DT
_X = np.sin(2 * np.pi * 3.0 * _T)


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: cf.weighted(_X, math.nan, "Wk"), r"dt = nan \[s\]: must be finite"),
        (lambda: cf.weighted(_X, math.inf, "Wk"), r"dt = inf \[s\]: must be finite"),
        (lambda: cf.weighted(_X, -1e-3, "Wk"), r"dt = -0\.001 \[s\]: must be positive"),
        (lambda: cf.weighted(_X, 0.0, "Wk"), r"dt = 0\.0 \[s\]: must be positive"),
        (lambda: cf.weighted(_X, "1 ms", "Wk"), r"dt = '1 ms': expected a number \[s\]"),
        (lambda: cf.weighted(_X, 0.01, "Wk"), r"dt = 0\.01 \[s\]: too coarse for Wk"),
        (
            lambda: cf.weighted(_X, DT, "Wz"),
            r"weighting = 'Wz': must be one of Wk, Wd, We, Wf; did you mean 'Wk'\?",
        ),
        (lambda: cf.weighting("Xq"), r"weighting = 'Xq': must be one of Wk, Wd, We, Wf$"),
        (lambda: cf.weighted([1.0], DT, "Wk"), r"signal: 1 samples \[m/s\^2\], too short"),
        (lambda: cf.weighted([1.0, math.nan, 0.0], DT, "Wk"), r"signal\[1\] = nan \[m/s\^2\]"),
        (lambda: cf.weighted(np.ones((4, 2)), DT, "Wk"), r"signal: expected a 1-D array"),
        (
            lambda: cf.seat_comfort(_T, _X[:-1], _X, _X),
            r"ax: 1999 samples \[m/s\^2\], but t has 2000: lengths must match",
        ),
        (
            lambda: cf.seat_comfort(_T[:500], _X[:500], _X[:500], _X[:500]),
            r"t: duration 0\.5 \[s\] is too short: at least tau = 1 s",
        ),
        (
            lambda: cf.seat_comfort(_T, _X, _X, _X, tau=2.5),
            r"t: duration 2 \[s\] is too short: at least tau = 2\.5 s",
        ),
        (
            lambda: cf.seat_comfort(np.r_[_T[:10], _T[10:] + 1e-4], _X, _X, _X),
            r"t\[10\] - t\[9\] = .* \[s\]: samples must be uniformly spaced",
        ),
        (lambda: cf.seat_comfort(_T[::-1], _X, _X, _X), r"t\[1\] = .* \[s\]: time must increase"),
        (
            lambda: cf.seat_comfort(_T, _X, _X, _X, purpose="comfrot"),
            r"purpose = 'comfrot': must be one of comfort, health; did you mean 'comfort'\?",
        ),
        (lambda: cf.running_rms(_X, DT, tau=-1.0), r"tau = -1\.0 \[s\]: must be positive"),
        (lambda: cf.running_rms(_X, DT, tau=1e-4), r"tau = 0\.0001 \[s\]: must be at least dt"),
        (
            lambda: cf.running_rms(_X, DT, method="linaer"),
            r"method = 'linaer': must be one of linear, exponential; did you mean 'linear'\?",
        ),
        (lambda: cf.vdv(_X, -DT), r"dt = -0\.001 \[s\]: must be positive"),
        (lambda: cf.comfort_labels(-0.1), r"a_v = -0\.1 \[m/s\^2\]: must not be negative"),
        (lambda: cf.comfort_label(math.nan), r"a_v = nan \[m/s\^2\]: must be finite"),
        (lambda: cf.combined_value(0.1, -0.2, 0.3), r"a_y = -0\.2 \[m/s\^2\]: must not be"),
        (lambda: cf.plot_weightings(10.0, 1.0), r"f_max = 1\.0 \[Hz\]: must exceed f_min"),
    ],
)
def test_invalid_input(call, match):
    with pytest.raises(ParameterError, match=match):
        call()


# --------------------------------------------------------------------------------------
# simulation results and figures
# --------------------------------------------------------------------------------------


def _fake_result(t, theta, psi, seat=None):
    zeros = np.zeros_like(t)
    seat = seat or (zeros, zeros, zeros)
    outputs = {f"seat_acceleration_{a}": s for a, s in zip("xyz", seat, strict=True)}
    outputs.update(theta=theta, psi=psi)
    return SimpleNamespace(t=t, outputs=outputs)


def test_gravity_option_adds_the_tilt_of_the_seat_axes():
    # An accelerometer on a rolling (pitching) seat measures g sin(theta) sideways
    # (-g sin(psi) fore-aft); the module adds exactly the Z-Y-X projection of g.
    t = np.arange(6000) * DT
    theta = 0.02 * np.sin(2 * np.pi * 0.8 * t)
    psi = 0.01 * np.sin(2 * np.pi * 1.1 * t)
    g = 9.81
    kinematic = cf.seat_comfort_of(_fake_result(t, theta, psi))
    assert kinematic.seat_weighted_rms == 0.0
    measured = cf.seat_comfort_of(_fake_result(t, theta, psi), gravity=g)
    np.testing.assert_allclose(
        measured.y.weighted_acceleration, cf.weighted(g * np.cos(psi) * np.sin(theta), DT, "Wd")
    )
    np.testing.assert_allclose(
        measured.x.weighted_acceleration, cf.weighted(-g * np.sin(psi), DT, "Wd")
    )
    np.testing.assert_allclose(
        measured.z.weighted_acceleration,
        cf.weighted(g * (np.cos(psi) * np.cos(theta) - 1.0), DT, "Wk"),
        atol=1e-15,
    )
    with pytest.raises(ParameterError, match=r"gravity = -9\.81 \[m/s\^2\]: must not be"):
        cf.seat_comfort_of(_fake_result(t, theta, psi), gravity=-9.81)


@pytest.fixture(scope="module")
def road_run():
    from cabctl import simulate
    from cabctl.excitation import RoadExcitation

    return simulate(CabParams.default(), RoadExcitation("C", 60.0 / 3.6), t_end=5.0)


def test_seat_comfort_of_a_road_simulation(road_run):
    result = cf.seat_comfort_of(road_run)
    # Class C road at 60 km/h under a suspended cab: a_v of a few tenths of m/s^2 is
    # typical; the bounds only catch unit or wiring errors (factor 10 either way).
    assert 0.05 < result.seat_weighted_rms < 3.0
    for axis in result.axes:
        values = (axis.weighted_rms, axis.mtvv, axis.vdv, axis.crest_factor, axis.peak)
        assert all(math.isfinite(v) and v > 0.0 for v in values)
        assert axis.mtvv >= axis.weighted_rms * 0.999  # a 1 s window somewhere is above mean
        assert axis.crest_factor >= 1.0
    assert result.comfort_label in result.comfort_labels
    data = json.loads(json.dumps(result.to_dict()))
    assert data["seat_weighted_rms_m_s2"] == pytest.approx(result.seat_weighted_rms)
    assert data["vdv_m_s1_75"] == pytest.approx(result.vdv)
    assert set(data["axes"]) == {"x", "y", "z"}
    assert data["axes"]["z"]["weighting"] == "Wk"
    health = cf.seat_comfort_of(road_run, purpose="health")
    assert health.seat_weighted_rms > result.seat_weighted_rms  # 1.4 on x and y


def test_seat_comfort_plot_draws_the_computed_signals(road_run):
    """Per axis: the weighted acceleration and its running r.m.s. over time, the overall
    r.m.s. as a dashed line and the MTVV marker at the running r.m.s.'s maximum."""
    result = cf.seat_comfort_of(road_run)
    fig = result.plot()
    assert len(fig.axes) == 3
    for ax, axis in zip(fig.axes, result.axes, strict=True):
        weighted, running, overall, mtvv = ax.get_lines()
        for line in (weighted, running):
            np.testing.assert_array_equal(line.get_xdata(), result.t)
        np.testing.assert_array_equal(weighted.get_ydata(), axis.weighted_acceleration)
        np.testing.assert_array_equal(running.get_ydata(), axis.running_rms)
        assert list(overall.get_ydata()) == [axis.weighted_rms] * 2
        assert overall.get_linestyle() == "--"
        i = int(np.argmax(axis.running_rms))
        assert (mtvv.get_xdata()[0], mtvv.get_ydata()[0]) == (result.t[i], axis.mtvv)
        assert weighted.get_label() == f"a_w{axis.axis} ({axis.weighting})"
        assert mtvv.get_label() == f"MTVV = {axis.mtvv:.3f} m/s²"
        assert ax.get_ylabel() == f"{axis.axis}: a_w [m/s²]"
        assert ax.get_title().startswith(f"{axis.axis} axis, {axis.weighting}, k = {axis.k:g}")
        assert f"VDV = {axis.vdv:.3f} m/s^1.75" in ax.get_title()
    assert fig.axes[-1].get_xlabel() == "time [s]"
    assert fig.get_suptitle() == (
        f"ISO 2631-1 seat vibration (comfort): a_v = {result.seat_weighted_rms:.3f} m/s², "
        f"VDV = {result.vdv:.3f} m/s^1.75, {result.comfort_label}"
    )


def test_plot_weightings_draws_the_magnitudes_in_db():
    ax = cf.plot_weightings(0.05, 300.0).axes[0]
    assert ax.get_xscale() == "log"
    assert ax.get_xlabel() == "frequency [Hz]"
    assert ax.get_ylabel() == "|W| [dB]"
    assert ax.get_xlim() == pytest.approx((0.05, 300.0))
    assert ax.get_ylim() == pytest.approx((-60.0, 5.0))
    lines = ax.get_lines()
    assert [line.get_label() for line in lines] == list(cf.WEIGHTINGS)
    frequency = np.geomspace(0.05, 300.0, 800)
    for line in lines:
        np.testing.assert_allclose(line.get_xdata(), frequency, rtol=1e-14)
        expected = 20.0 * np.log10(cf.weighting_magnitude(line.get_label(), frequency))
        np.testing.assert_allclose(line.get_ydata(), expected, rtol=1e-12)


def test_plot_weightings_with_the_digital_filters():
    dt = DT
    fig = cf.plot_weightings(f_max=1000.0, dt=dt)
    ax = fig.axes[0]
    lines = ax.get_lines()
    labels = [line.get_label() for line in lines]
    assert labels == [x for name in cf.WEIGHTINGS for x in (name, f"{name} digital, dt = {dt:g} s")]
    for analog, line in zip(lines[::2], lines[1::2], strict=True):
        assert line.get_linestyle() == "--"
        assert analog.get_xdata().max() == pytest.approx(1000.0)
        f = line.get_xdata()
        assert 0.4 / dt < f.max() < 0.45 / dt  # up to 0.45 of the sampling rate only
        design = cf.discrete_weighting(line.get_label().split()[0], dt)
        _, h = signal.sosfreqz(design.sos, worN=f, fs=1.0 / dt)
        np.testing.assert_allclose(line.get_ydata(), 20.0 * np.log10(np.abs(h)), atol=1e-9)
    (band,) = ax.patches  # the shaded 0.5-80 Hz range of Wk, Wd, We
    x0, x1 = band.get_x(), band.get_x() + band.get_width()
    assert (x0, x1) == pytest.approx((0.5, 80.0))
    assert [t.get_text() for t in fig.legends[0].get_texts()] == [*labels, "0.5-80 Hz (Wk, Wd, We)"]


@pytest.mark.parametrize("name", cf.WEIGHTINGS)
def test_weighting_magnitude_over_the_whole_float_range_warns_nothing(name):
    """From 1e-300 to 1e307 Hz: no warning (errors here; the product of polyvals overflowed
    to inf/inf = nan above about 1e153 Hz), finite and not negative; inside the Annex A
    range the values are the ones the direct product gives (1e-12 relative)."""
    f = np.geomspace(1e-300, 1e307, 300)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        magnitude = cf.weighting_magnitude(name, f)
    assert np.isfinite(magnitude).all() and (magnitude >= 0.0).all()
    band = np.geomspace(0.01, 1000.0, 41)
    np.testing.assert_allclose(
        cf.weighting_magnitude(name, band), np.abs(_annex_a(name, band)), rtol=1e-12
    )
