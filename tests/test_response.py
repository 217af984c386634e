"""Transmissibility against the 1-DOF closed form and python-control's own interconnection."""

from __future__ import annotations

import warnings

import control
import numpy as np
import pytest

from cabctl import CabParams, ParameterError, linear
from cabctl.core.signals import AXES, FRAME_PATTERNS, SEAT_OUTPUTS, frame_input_names
from cabctl.linear.models import second_order
from cabctl.linear.response import (
    MAX_FREQUENCY_HZ,
    ZERO_RESPONSE,
    pattern_weights,
    transmissibility,
)


def test_heave_of_the_symmetric_cab_is_the_base_excited_oscillator():
    """T(jw) = (k jw + c) / (-M w^2 + k jw + c), c = 4 c_z, k = 4 k_z (seat z, heave)."""
    p = CabParams.symmetric(gravity=0.0)
    tr = transmissibility(p, patterns=["heave"], model="eq10", n=50)
    jw = 1j * tr.omega
    c, k = 4 * p.vertical_stiffness[0], 4 * p.damping[0]
    expected = (k * jw + c) / (p.mass * jw**2 + k * jw + c)
    np.testing.assert_allclose(tr.response["heave"][2], expected, rtol=1e-10)
    np.testing.assert_allclose(tr.response["heave"][:2], 0.0, atol=1e-12)


@pytest.mark.filterwarnings("ignore:Unused:UserWarning")
@pytest.mark.parametrize("pattern", list(FRAME_PATTERNS))
def test_transmissibility_equals_python_control_interconnection(pattern):
    """Second opinion: drive the model through a double integrator (frame acceleration in,
    frame displacement and velocity out) with control.interconnect, evaluate with control."""
    p = CabParams.default()
    tr = transmissibility(p, patterns=[pattern], n=7, f_min_hz=0.2, f_max_hz=20.0)
    ref = _interconnection(p, pattern)(1j * tr.omega)[:, 0, :]
    np.testing.assert_allclose(tr.response[pattern], ref, rtol=1e-7, atol=1e-9)


def test_low_frequency_limit_is_rigid_following():
    """Slow heave of the frame: the seat moves with it (|T| -> 1, no other axis)."""
    tr = transmissibility(CabParams.default(), patterns=["heave"], f_min_hz=1e-3, n=20)
    assert abs(tr.response["heave"][2, 0]) == pytest.approx(1.0, abs=1e-4)


def test_summary_peaks_are_the_maxima_of_the_response():
    tr = transmissibility(CabParams.default(), n=80)
    peaks = tr.to_dict()["peaks"]
    assert set(peaks) == set(FRAME_PATTERNS)
    for pattern, resp in tr.response.items():
        for axis, row in zip(AXES, np.abs(resp), strict=True):
            i = int(np.argmax(row))
            if row[i] < 1e-9:  # a pattern that does not move the axis: no peak
                assert axis not in peaks[pattern]
                continue
            assert peaks[pattern][axis] == {"peak": row[i], "frequency_hz": tr.frequency_hz[i]}
    assert peaks["heave"]["z"]["peak"] > 1.0  # a resonance above rigid following
    assert 0.5 < peaks["heave"]["z"]["frequency_hz"] < 2.0
    frd = tr.to_frd("torsion")
    assert frd.noutputs == 3 and frd.ninputs == 1
    np.testing.assert_allclose(frd.frdata[:, 0, :], tr.response["torsion"], rtol=1e-14)


def test_bode_plot_draws_the_computed_response():
    """Each panel holds one line per pattern that moves its axis, at the computed
    frequencies, with |T| and the unwrapped phase [deg] of the computed response."""
    tr = transmissibility(CabParams.default(), n=80)
    fig = tr.plot()
    assert len(fig.axes) == 6
    magnitude, phase = fig.axes[:3], fig.axes[3:]
    for j, axis in enumerate(AXES):
        moving = [p for p, r in tr.response.items() if np.abs(r[j]).max() >= 1e-9]
        assert [line.get_label() for line in magnitude[j].get_lines()] == moving
        assert [line.get_label() for line in phase[j].get_lines()] == moving
        for mag_line, phase_line in zip(
            magnitude[j].get_lines(), phase[j].get_lines(), strict=True
        ):
            resp = tr.response[mag_line.get_label()][j]
            np.testing.assert_array_equal(mag_line.get_xdata(), tr.frequency_hz)
            np.testing.assert_array_equal(phase_line.get_xdata(), tr.frequency_hz)
            np.testing.assert_allclose(mag_line.get_ydata(), np.abs(resp), rtol=1e-14)
            np.testing.assert_allclose(
                phase_line.get_ydata(), np.degrees(np.unwrap(np.angle(resp))), rtol=1e-14
            )
        assert magnitude[j].get_title() == f"driver seat, {axis} axis"
        assert magnitude[j].get_ylabel() == "|a_seat / a_frame| [-]"
        assert (magnitude[j].get_xscale(), magnitude[j].get_yscale()) == ("log", "log")
        assert phase[j].get_ylabel() == "phase [deg]"
        assert phase[j].get_xlabel() == "frequency [Hz]"
        assert phase[j].get_xscale() == "log"
        legend = [t.get_text() for t in magnitude[j].get_legend().get_texts()]
        assert legend == moving
    # lateral seat motion: only the patterns that roll or shift the cab sideways
    assert [line.get_label() for line in magnitude[1].get_lines()] == ["torsion", "lateral"]
    assert fig.get_suptitle() == (
        "Transmissibility frame → driver-seat acceleration (general (with preload) model)"
    )


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"patterns": ["twist"]}, r"pattern = 'twist': must be one of heave, bending, torsion, "),
        ({"f_min_hz": -1.0}, r"f_min_hz = -1.0 \[Hz\]"),
        ({"f_min_hz": 10.0, "f_max_hz": 1.0}, r"f_min_hz = 10 \[Hz\] must be below"),
        ({"model": "nonlinear"}, "model = 'nonlinear'"),
    ],
)
def test_invalid_arguments(kwargs, match):
    with pytest.raises((ParameterError, ValueError), match=match):
        transmissibility(CabParams.default(), **kwargs)


def test_the_peaks_leave_out_an_axis_a_pattern_does_not_move():
    """Frame heave of the symmetric cab moves neither seat x nor y: no 'peak' of round-off
    is listed for them."""
    from cabctl import CabParams
    from cabctl.linear.response import ZERO_RESPONSE, transmissibility

    tr = transmissibility(CabParams.symmetric(), model="eq10")
    peaks = tr.peaks()
    assert set(peaks["heave"]) == {"z"}
    assert set(peaks["torsion"]) == {"y", "z"}
    for pattern, by_axis in peaks.items():
        for axis, v in by_axis.items():
            assert v["peak"] >= ZERO_RESPONSE, (pattern, axis)


def _interconnection(p, pattern):
    """python-control's frame-acceleration-to-seat system of a pattern (double integrator
    into the general plant), for second opinions."""
    plant = linear.general_state_space(p)
    wd, wv = pattern_weights(pattern)
    disp, vel = frame_input_names()
    frame = control.ss(
        [[0, 1], [0, 0]],
        [[0], [1]],
        np.vstack([np.outer(wd, [1, 0]), np.outer(wv, [0, 1])]),
        0,
        inputs=["a"],
        outputs=disp + vel,
        states=["g", "gdot"],
        name="frame",
    )
    return control.interconnect([frame, plant], inplist=["a"], outlist=list(SEAT_OUTPUTS))


@pytest.mark.filterwarnings("ignore:Unused:UserWarning")
def test_high_frequencies_warn_nothing_and_agree_with_python_control():
    """Up to 1e12 Hz no floating-point warning (they are errors here) and every point of
    every axis a pattern moves agrees with python-control's ``frequency_response`` of the
    interconnection to 1e-8 relative or 1e-15 of the axis's peak, the high-frequency tail
    (|T| ~ 1e-13 at 1e12 Hz) included. Measured: 6e-11 relative at worst with
    python-control's own evaluation; with slycot installed python-control evaluates through
    TB05AD: 3.1e-9 relative on a small axis at 0.1 Hz, and entries far below the peak with
    an absolute error of ~5e-20 (0.13 relative on a 4e-19 entry), hence both parts."""
    p = CabParams.default()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        tr = transmissibility(p, f_min_hz=0.1, f_max_hz=1e12, n=53)
        tr.plot().canvas.draw()  # the figure of the range draws without a warning too
    for pattern in FRAME_PATTERNS:
        ref = control.frequency_response(_interconnection(p, pattern), tr.omega).complex
        ref = ref.reshape(3, -1)
        got = tr.response[pattern]
        assert np.isfinite(got).all() and np.isfinite(ref).all()
        for j in range(3):
            if np.abs(ref[j]).max() < ZERO_RESPONSE:  # an axis the pattern does not move
                continue
            peak = np.abs(ref[j]).max()
            np.testing.assert_allclose(got[j], ref[j], rtol=1e-8, atol=1e-15 * peak)


@pytest.mark.parametrize("model", ["general", "eq10"])
def test_the_whole_float_range_of_frequency_is_finite_and_asymptotic(model):
    """From 1e-300 Hz to MAX_FREQUENCY_HZ: no warning, finite values; at the bottom the
    static deflection, ``T -> S K^-1 B_g w_d`` (rigid following, heave z = 1, for the general
    model), at the top the dampers alone pass the motion,
    ``T s -> S M^-1 B_v w_v`` (the next term is smaller by ``|D| / (|M| w)``, below 1e-15
    from 1e20 Hz). Underflow (to 0 or subnormal) is not a warning numpy shows, nor one
    here."""
    p = CabParams.default()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        tr = transmissibility(p, f_min_hz=1e-300, f_max_hz=MAX_FREQUENCY_HZ, n=200, model=model)
    assert tr.frequency_hz[-1] == MAX_FREQUENCY_HZ
    sm = second_order(p, model)
    top = tr.frequency_hz > 1e20
    for pattern, resp in tr.response.items():
        assert np.isfinite(resp).all(), pattern
        _, wv = pattern_weights(pattern)
        tail = sm.seat_map @ np.linalg.solve(sm.mass, sm.frame_damping @ wv)
        s = 2j * np.pi * tr.frequency_hz[top]
        np.testing.assert_allclose(
            resp[:, top] * s, tail[:, None] * np.ones(s.size), rtol=1e-12, atol=1e-12
        )
        wd, _ = pattern_weights(pattern)
        static = sm.seat_map @ np.linalg.solve(sm.stiffness, sm.frame_stiffness @ wd)
        np.testing.assert_allclose(resp[:, 0], static, rtol=1e-12, atol=1e-12)
    if model == "general":  # exact for any layout: the cab follows a slow heave rigidly
        assert tr.response["heave"][2, 0] == pytest.approx(1.0, abs=1e-12)


@pytest.mark.parametrize("field", ["f_min_hz", "f_max_hz"])
def test_a_frequency_beyond_the_float_range_of_omega_is_refused(field):
    """Above MAX_FREQUENCY_HZ the angular frequency 2 pi f is not a finite float: refused
    with the field, the value and the unit."""
    kwargs = {"f_min_hz": 1.0, "f_max_hz": 1e308}
    if field == "f_min_hz":
        kwargs = {"f_min_hz": 1e308, "f_max_hz": 1.5e308}
    with pytest.raises(ParameterError, match=rf"{field} = 1e\+308 \[Hz\]: must be <= 2\.86"):
        transmissibility(CabParams.default(), **kwargs)


@pytest.mark.parametrize(
    ("n", "match"),
    [
        (0, r"n = 0.0 \[-\]: must be >= 1"),
        (-5, r"n = -5.0 \[-\]: must be >= 1"),
        (2.5, r"n = 2.5: expected a whole number of frequencies \[-\]"),
        (True, r"n = True: expected a whole number"),
        (10**9, r"n = 1000000000.0 \[-\]: must be <= 100000"),
    ],
)
def test_the_number_of_frequencies_is_checked_by_name(n, match):
    with pytest.raises(ParameterError, match=match):
        transmissibility(CabParams.default(), n=n)


def test_a_whole_number_of_frequencies_may_be_a_float():
    """``n = 400.0`` or ``np.float64(400)`` (what ``np.ceil`` gives) is 400 frequencies."""
    p = CabParams.default()
    for n in (40.0, np.float64(40.0)):
        assert transmissibility(p, n=n).frequency_hz.size == 40
    with pytest.raises(ParameterError, match=r"n = nan: expected a whole number"):
        transmissibility(p, n=float("nan"))


def test_patterns_are_one_name_or_a_sequence_of_at_least_one():
    p = CabParams.default()
    one = transmissibility(p, patterns="torsion", n=5)
    assert list(one.response) == ["torsion"]
    np.testing.assert_array_equal(
        one.response["torsion"], transmissibility(p, patterns=["torsion"], n=5).response["torsion"]
    )
    with pytest.raises(ParameterError, match=r"patterns = \[\]: name at least one of heave"):
        transmissibility(p, patterns=())
    with pytest.raises(TypeError, match=r"patterns = 5: expected a pattern name"):
        transmissibility(p, patterns=5)
