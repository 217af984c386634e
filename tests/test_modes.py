"""Coupled modes against control.damp and closed forms."""

from __future__ import annotations

import control
import numpy as np
import pytest
from conftest import bare_cab

from cabctl import CabParams, linear
from cabctl.core.plotting import MOTION_COLOURS, pole_map
from cabctl.core.signals import MOTION
from cabctl.linear.modes import coupled_modes


@pytest.mark.parametrize("model", ["general", "eq10"])
@pytest.mark.parametrize(
    "cab", [CabParams.default(), CabParams.symmetric()], ids=["default", "symmetric"]
)
def test_modes_agree_with_control_damp(cab, model):
    """Natural frequency and damping ratio of each mode equal python-control's damp()."""
    ms = coupled_modes(cab, model)
    sys = linear.general_state_space(cab) if model == "general" else linear.state_space(cab)
    wn, zeta, poles = control.damp(sys, doprint=False)
    upper = poles.imag >= 0
    ref = sorted(zip(wn[upper] / (2 * np.pi), zeta[upper], strict=True))
    got = sorted((m.natural_frequency_hz, m.damping_ratio) for m in ms)
    np.testing.assert_allclose(got, ref, rtol=1e-9)


def test_symmetric_heave_and_yaw_modes_in_closed_form():
    """Uncoupled 1-DOF modes: w_n = lambda, zeta = k / (2 sqrt(c m))."""
    p = CabParams.symmetric(gravity=0.0)
    lam = linear.natural_frequencies(p)
    ms = coupled_modes(p, "eq10")
    heave, yaw = ms.by_motion("heave"), ms.by_motion("yaw")
    m = p.mass
    c_z, k_z = p.vertical_stiffness[0], p.damping[0]
    assert heave.natural_frequency_hz == pytest.approx(lam["lambda3"] / (2 * np.pi), rel=1e-12)
    assert heave.damping_ratio == pytest.approx(4 * k_z / (2 * np.sqrt(4 * c_z * m)), rel=1e-12)
    r2 = (p.positions[:, :2] ** 2).sum(axis=1)
    Jz = p.inertia_matrix[2, 2]
    zeta_yaw = (p.bushing_damping * r2).sum() / (2 * np.sqrt((p.bushing_stiffness * r2).sum() * Jz))
    assert yaw.natural_frequency_hz == pytest.approx(lam["lambda6"] / (2 * np.pi), rel=1e-12)
    assert yaw.damping_ratio == pytest.approx(zeta_yaw, rel=1e-12)
    assert heave.energy_fractions["z"] == pytest.approx(1.0)
    assert heave.shape["z"] == pytest.approx(1.0, abs=1e-12)


def test_mode_names_follow_the_rotation_centre():
    """The low lateral-roll mode rocks about a centre below the CG, the high one above."""
    ms = coupled_modes(CabParams.default())
    names = [m.motion for m in ms]
    assert sorted(names) == sorted(["roll", "pitch", "heave", "yaw", "lateral", "longitudinal"])
    roll, lateral = ms.by_motion("roll"), ms.by_motion("lateral")
    assert roll.natural_frequency_hz < lateral.natural_frequency_hz
    centre_roll = (roll.shape["y"] / roll.shape["theta"]).real  # d_y = y - theta z_c
    centre_lateral = (lateral.shape["y"] / lateral.shape["theta"]).real
    assert centre_roll < 0 < centre_lateral
    # mass-orthogonality of an undamped pair: z1 z2 = -Jx / M (both centres on one axis)
    p = CabParams.symmetric(k_z=0.0, k_xy=0.0, gravity=0.0)
    undamped = coupled_modes(p, "eq10")
    a, b = undamped.by_motion("roll"), undamped.by_motion("lateral")
    product = (a.shape["y"] / a.shape["theta"]).real * (b.shape["y"] / b.shape["theta"]).real
    assert product == pytest.approx(-p.inertia_matrix[0, 0] / p.mass, rel=1e-9)


def test_preload_softens_roll_and_pitch():
    p = bare_cab()  # Eq. 10 has no anti-roll bars or rods to compare with
    general, eq10 = coupled_modes(p), coupled_modes(p, "eq10")
    for motion in ("roll", "pitch"):
        assert (
            general.by_motion(motion).natural_frequency_hz
            < eq10.by_motion(motion).natural_frequency_hz
        )


def test_mode_set_serialises_and_tabulates():
    import json

    p = CabParams.default()
    ms = coupled_modes(p)
    doc = json.loads(json.dumps(ms.to_dict()))
    assert len(doc) == 6 and {"motion", "natural_frequency_hz", "damping_ratio"} <= doc[0].keys()
    lines = ms.table().split("\n")
    assert lines[0] == "coupled modes, general model"
    assert lines[1] == "motion        f_n [Hz] f_d [Hz]  zeta [-]   participation"
    assert lines[2] == "-" * len(lines[1])
    assert len(lines) == 3 + len(ms)
    for line, m in zip(lines[3:], ms, strict=True):
        assert line[:13].rstrip() == m.motion
        numbers = [float(line[13:22]), float(line[22:31]), float(line[31:41])]
        expected = [m.natural_frequency_hz, m.damped_frequency_hz, m.damping_ratio]
        np.testing.assert_allclose(numbers, expected, atol=5e-4)
        assert line[41:44] == "   "
        shares = dict(part.rsplit(" ", 1) for part in line[44:].split(", "))
        for coordinate, fraction in m.energy_fractions.items():
            name = MOTION[coordinate]
            if fraction >= 0.05:
                assert shares[name] == f"{fraction:.0%}"
            else:
                assert name not in shares
    with pytest.raises(KeyError, match="no 'bounce' mode"):
        ms.by_motion("bounce")


def _markers(ax):
    """``{(marker, colour): sorted poles}`` of the one-point lines (the drawn poles)."""
    drawn = {}
    for line in ax.get_lines():
        if len(line.get_xdata()) == 1:
            pole = complex(line.get_xdata()[0], line.get_ydata()[0])
            drawn.setdefault((line.get_marker(), line.get_color()), []).append(pole)
    return drawn


def test_pole_map_draws_every_pole_at_its_place():
    """Left panel: every pole of both models, marked by model (o general, x Eq. 10) and
    coloured by motion; right panel: only those below 2 Hz. Units on both axes."""
    p = CabParams.default()
    general, eq10 = coupled_modes(p), coupled_modes(p, "eq10")
    fig = pole_map(general, eq10, title="Pole map, default cab")
    assert fig.get_suptitle() == "Pole map, default cab"
    full, zoom = fig.axes
    for ax, title in ((full, "all modes"), (zoom, "modes below 2 Hz")):
        assert ax.get_title() == title
        assert ax.get_xlabel() == "Re s [1/s]"
        assert ax.get_ylabel() == "Im s [rad/s]"
    for ax, limit_hz in ((full, np.inf), (zoom, 2.0 * 1.1)):
        expected = {}
        for marker, ms in (("o", general), ("x", eq10)):
            for m in ms:
                if m.natural_frequency_hz <= limit_hz:
                    key = (marker, MOTION_COLOURS[m.motion])
                    expected.setdefault(key, []).append(m.pole)
        drawn = _markers(ax)
        assert drawn.keys() == expected.keys()
        for key, poles in expected.items():
            np.testing.assert_allclose(sorted(drawn[key], key=abs), sorted(poles, key=abs))
    assert sum(len(v) for v in _markers(full).values()) == 12
    assert sum(len(v) for v in _markers(zoom).values()) == 6  # roll, pitch, heave of each
    # the right panel's view: up to 2.2 Hz on the imaginary axis
    assert zoom.get_ylim()[1] == pytest.approx(1.05 * 2 * np.pi * 2.2)
    labels = [
        f"{m.motion} {m.natural_frequency_hz:.2f} Hz, ζ={m.damping_ratio:.2f}" for m in general
    ]
    assert [t.get_text() for t in full.texts if " Hz, " in t.get_text()] == labels
    legend = [t.get_text() for t in full.get_legend().get_texts()]
    assert legend == ["general (with preload)", "Eq. 10", *MOTION_COLOURS]


def test_a_mode_sets_plot_is_its_pole_map():
    """``ModeSet.plot`` is the pole map of its modes, titled by the model."""
    modes = coupled_modes(CabParams.default(), "eq10")
    fig = modes.plot()
    assert fig.get_suptitle() == "Pole map, eq10 model"
    assert [ax.get_xlabel() for ax in fig.axes] == ["Re s [1/s]"] * 2
