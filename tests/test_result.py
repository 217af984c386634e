"""The record of a simulation: named histories, files, the summary and the figure."""

from __future__ import annotations

import numpy as np
import pytest

from cabctl import CabParams
from cabctl.core.signals import MOUNT_NAMES, STATES
from cabctl.excitation import Sine
from cabctl.sim.simulation import simulate


@pytest.fixture(scope="module")
def run():
    return simulate(CabParams.default(), Sine(amplitude_m=0.005, frequency_hz=1.0), t_end=0.5)


def test_result_api(run, tmp_path):
    pd = pytest.importorskip("pandas")
    cab = CabParams.default()
    r = run
    assert r.t[0] == 0 and r.t[-1] == pytest.approx(0.5) and len(r.t) == 501
    assert r.x.shape == (501, 12) and r.k_z.shape == (501, 4)
    assert r.params is cab or r.params == cab
    np.testing.assert_allclose(r.k_z, np.broadcast_to(cab.damping, (501, 4)))
    np.testing.assert_array_equal(r.state("theta"), r.outputs["theta"])
    df = r.to_pandas()
    assert isinstance(df, pd.DataFrame) and "seat_acceleration_z" in df and len(df) == 501
    r.save(tmp_path / "run.npz")
    r.save(tmp_path / "run.csv")
    data = np.load(tmp_path / "run.npz")
    np.testing.assert_array_equal(data["theta"], r.outputs["theta"])
    header = (tmp_path / "run.csv").read_text().splitlines()[0].split(",")
    assert header[:13] == ["t", *STATES] and header[13:17] == [f"k_z_{m}" for m in MOUNT_NAMES]
    csv = np.loadtxt(tmp_path / "run.csv", delimiter=",", skiprows=1)
    np.testing.assert_allclose(csv[:, header.index("v_z")], r.state("v_z"), rtol=1e-8, atol=1e-15)


def test_summary_is_the_peaks_and_rms_of_the_histories(run):
    """Independent of the metrics registry: the peaks and r.m.s. computed here by hand."""
    s = run.summary()
    o = run.outputs
    assert s["t_end_s"] == pytest.approx(0.5)
    assert s["peak_roll_rad"] == np.abs(o["theta"]).max()
    strokes = np.column_stack([o[f"stroke_{m}"] for m in MOUNT_NAMES])
    assert s["max_mount_stroke_m"] == np.abs(strokes).max() > 0
    rms = np.sqrt(np.mean(o["seat_acceleration_z"] ** 2))
    assert s["seat_rms_z_m_s2"] == pytest.approx(rms, rel=1e-15)


def test_plot_draws_angles_strokes_seat_and_damping_with_units(run):
    fig = run.plot()
    axes = fig.axes
    assert [a.get_ylabel() for a in axes] == [
        "angle [deg]",
        "mount stroke [mm]",
        "seat acceleration [m/s²]",
        "k_z [kN s/m]",
    ]
    assert axes[-1].get_xlabel() == "time [s]"
    assert [len(a.get_lines()) for a in axes] == [3, 4, 3, 4]
    roll = axes[0].get_lines()[0]
    np.testing.assert_allclose(roll.get_ydata(), np.degrees(run.outputs["theta"]))
    np.testing.assert_array_equal(roll.get_xdata(), run.t)
    stroke = axes[1].get_lines()[2]
    np.testing.assert_allclose(stroke.get_ydata(), 1e3 * run.outputs["stroke_rear_left"])
    np.testing.assert_allclose(axes[3].get_lines()[0].get_ydata(), run.k_z[:, 0] / 1e3)
    assert [t.get_text() for t in axes[1].get_legend().get_texts()] == [
        m.replace("_", " ") for m in MOUNT_NAMES
    ]


def test_a_state_is_read_by_name_and_an_unknown_one_named():
    from cabctl import ParameterError

    r = simulate(CabParams.default(), None, t_end=0.05, x0={"theta": 0.01})
    np.testing.assert_array_equal(r.state("theta"), r.x[:, STATES.index("theta")])
    with pytest.raises(ParameterError, match=r"state = 'roll': must be one of x, y, z, theta"):
        r.state("roll")
