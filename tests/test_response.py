"""Transmissibility against the 1-DOF closed form and python-control's own interconnection."""

from __future__ import annotations

import control
import numpy as np
import pytest

from cabctl import CabParams, ParameterError, linear
from cabctl.core.signals import AXES, FRAME_PATTERNS, SEAT_OUTPUTS, frame_input_names
from cabctl.linear.response import pattern_weights, transmissibility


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
    loop = control.interconnect([frame, plant], inplist=["a"], outlist=list(SEAT_OUTPUTS))
    ref = loop(1j * tr.omega)[:, 0, :]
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
