"""Poles versus k_z against closed forms and direct eigenvalues."""

from __future__ import annotations

import json

import numpy as np
import pytest

from cabctl import CabParams, ParameterError, linear
from cabctl.core.plotting import MOTION_COLOURS
from cabctl.linear.locus import damping_locus


def test_heave_branch_follows_the_closed_form():
    """Symmetric cab, Eq. 10: s = (-4k + sqrt(16 k^2 - 16 M c)) / (2M) along the sweep."""
    p = CabParams.symmetric(gravity=0.0)
    loc = damping_locus(p, steps=41, model="eq10")
    j = loc.labels.index("heave")
    m, c = p.mass, p.vertical_stiffness[0]
    k = loc.damping[:, 0]
    s = (-4 * k + np.sqrt((16 * k**2 - 16 * m * c).astype(complex))) / (2 * m)
    branch = loc.poles[:, j]
    underdamped = np.abs(s.imag) > 1e-6
    np.testing.assert_allclose(branch[underdamped], s[underdamped], rtol=1e-9)


def test_an_overdamped_pair_keeps_its_natural_frequency_and_reports_both_real_poles():
    """The same closed form past critical damping: the heave pair's two real poles
    s1 s2 = 4c/M, so its natural frequency stays sqrt(4c/M) / 2 pi through the change
    (one real pole alone would read as a jump) and zeta = 4k / (2 sqrt(4 c M)) exceeds 1;
    both real poles are reported at k_max."""
    p = CabParams.symmetric(gravity=0.0)
    loc = damping_locus(p, steps=41, model="eq10")
    j = loc.labels.index("heave")
    m, c = p.mass, p.vertical_stiffness[0]
    k = loc.damping[:, 0]
    assert loc.overdamped[-1, j] and not loc.overdamped[0, j]
    np.testing.assert_allclose(loc.natural_frequency_hz[:, j], np.sqrt(4 * c / m) / (2 * np.pi))
    np.testing.assert_allclose(loc.damping_ratio[:, j], 4 * k / (2 * np.sqrt(4 * c * m)))
    disc = np.sqrt(16 * k[-1] ** 2 - 16 * m * c)
    real = sorted(
        abs(r) / (2 * np.pi) for r in ((-4 * k[-1] + disc) / (2 * m), (-4 * k[-1] - disc) / (2 * m))
    )
    (branch,) = [b for b in loc.to_dict()["branches"] if b["motion"] == "heave"]
    assert branch["overdamped_at_k_max"]
    np.testing.assert_allclose(branch["real_poles_hz_at_k_max"], real, rtol=1e-9)
    oscillating = [b for b in loc.to_dict()["branches"] if not b["overdamped_at_k_max"]]
    assert all(b["real_poles_hz_at_k_max"] is None for b in oscillating)


def test_end_points_are_the_eigenvalues_at_k_min_and_k_max():
    p = CabParams.default()
    loc = damping_locus(p, steps=11)
    for row, k in ((0, p.damping_min), (-1, p.damping_max)):
        eig = np.linalg.eigvals(linear.general_model(p.with_damping(k)).state_matrix())
        for pole in loc.poles[row]:
            assert np.min(np.abs(eig - pole)) < 1e-9 * abs(pole)


def test_more_damping_damps_roll_and_pitch():
    """The paper's remedy: raising k_z raises the roll and pitch damping ratios."""
    loc = damping_locus(CabParams.default(), steps=21)
    for motion in ("roll", "pitch"):
        zeta = loc.damping_ratio[:, loc.labels.index(motion)]
        assert np.all(np.diff(zeta) > 0)
    doc = json.loads(json.dumps(loc.to_dict()))
    assert {b["motion"] for b in doc["branches"]} >= {"roll", "pitch", "heave"}


def test_plot_draws_every_branch_and_its_damping_ratio():
    """s-plane panel: one line per branch through its poles, a ring at k_min and a square at
    k_max; right panel: each branch's damping ratio over the mean k_z [kN s/m]."""
    loc = damping_locus(CabParams.default(), steps=11)
    fig = loc.plot()
    ax_s, ax_z = fig.axes
    assert ax_s.get_xlabel() == "Re s [1/s]"
    assert ax_s.get_ylabel() == "Im s [rad/s]"
    assert ax_z.get_xlabel() == "mean damper coefficient k_z [kN s/m]"
    assert ax_z.get_ylabel() == "damping ratio ζ [-]"
    assert fig.get_suptitle() == "Damping locus (general (with preload) model)"
    branches = [line for line in ax_s.get_lines() if len(line.get_xdata()) == 11]
    ends = {"o": [], "s": []}
    for line in ax_s.get_lines():
        if len(line.get_xdata()) == 1:
            ends[line.get_marker()].append((line.get_color(), line.get_xdata()[0]))
    assert len(branches) == len(loc.labels) == 6
    for j, (line, label) in enumerate(zip(branches, loc.labels, strict=True)):
        colour = MOTION_COLOURS[label]
        assert line.get_color() == colour
        np.testing.assert_array_equal(line.get_xdata(), loc.poles[:, j].real)
        np.testing.assert_array_equal(line.get_ydata(), loc.poles[:, j].imag)
        assert ends["o"][j] == (colour, loc.poles[0, j].real)
        assert ends["s"][j] == (colour, loc.poles[-1, j].real)
    zeta_lines = [line for line in ax_z.get_lines() if len(line.get_xdata()) == 11]
    assert [line.get_label() for line in zeta_lines] == list(loc.labels)
    for j, line in enumerate(zeta_lines):
        np.testing.assert_allclose(line.get_xdata(), loc.damping.mean(axis=1) / 1e3)
        np.testing.assert_allclose(line.get_ydata(), loc.damping_ratio[:, j])
    assert [t.get_text() for t in ax_s.get_legend().get_texts()] == [
        *dict.fromkeys(loc.labels),
        "k_min",
        "k_max",
    ]


def test_invalid_steps():
    with pytest.raises(ParameterError, match=r"steps = 1(\.0)? \[-\]: must be >= 2"):
        damping_locus(CabParams.default(), steps=1)
    with pytest.raises(ParameterError, match=r"steps = 100000000(\.0)? \[-\]: must be <= 10000"):
        damping_locus(CabParams.default(), steps=100_000_000)
    with pytest.raises(ParameterError, match=r"steps = 2\.5: expected a whole number"):
        damping_locus(CabParams.default(), steps=2.5)
