"""Sweeps: many runs of one compiled engine in threads, per-run metrics only."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import design

from cabctl import CabParams, ParameterError, SensorSet
from cabctl.excitation import RoadExcitation, Sine
from cabctl.sim.batch import sweep
from cabctl.sim.metrics import SUMMARY_METRICS
from cabctl.sim.simulation import simulate
from controllers import Passive, SkyhookOnOff


@pytest.mark.slow
def test_sweep_metrics_equal_single_simulations():
    """The compiled accumulators see the samples a history has, the final one included:
    peaks equal exactly, sums to round-off (1e-12 relative covers the different order of
    the compiled and the numpy sums over ~1300 samples)."""
    cab = CabParams.default()
    exc = Sine(amplitude_m=0.004, frequency_hz=0.7, pattern="torsion")
    ks = [600.0, 2500.0, 7000.0]
    result = sweep(cab, exc, [Passive(k_z=k) for k in ks], t_end=1.3)
    assert len(result) == 3 and not result.diverged.any()
    np.testing.assert_allclose(
        result.parameters["k_z"], np.repeat(np.array(ks)[:, None], 4, axis=1)
    )
    for i, k in enumerate(ks):
        single = simulate(cab, exc, Passive(k_z=k), t_end=1.3).summary()
        for name in SUMMARY_METRICS:
            assert result.metrics[name][i] == pytest.approx(single[name], rel=1e-12), name
    per_run = sweep(cab, [exc, Sine(amplitude_m=0.004, frequency_hz=1.4)], t_end=0.5)
    assert per_run.metrics["peak_roll_rad"][1] < per_run.metrics["peak_roll_rad"][0]


@pytest.mark.slow
@pytest.mark.filterwarnings("ignore::cabctl.core.errors.ImplausibleValueWarning")  # on purpose
def test_sweep_sees_the_same_road_as_simulate_beyond_one_kilometre():
    """A road whose length follows the horizon (length_m=None) must be the same road in a
    sweep as in simulate: 3 s at 400 m/s is a 1.2 km trip, past the 1 km unit, so a road
    sampled chunk by chunk would change within the run (the regression this guards)."""
    cab = CabParams.default()
    roads = [RoadExcitation(road_class="B", speed_m_s=400.0, seed=s) for s in (3, 4)]
    laws = [Passive(k_z=k) for k in (2000.0, 5000.0)]
    result = sweep(cab, roads, laws, t_end=3.0)
    for i, (road, law) in enumerate(zip(roads, laws, strict=True)):
        single = simulate(cab, road, law, t_end=3.0).summary()
        for name in SUMMARY_METRICS:
            assert result.metrics[name][i] == pytest.approx(single[name], rel=1e-12), name


@pytest.mark.slow
@pytest.mark.filterwarnings("ignore::cabctl.core.errors.ImplausibleValueWarning")  # on purpose
def test_sweep_flags_a_diverged_run_and_keeps_the_others():
    cab = CabParams.default()
    calm = Sine(amplitude_m=0.002, frequency_hz=1.0)
    crushing = Sine(amplitude_m=3.0, frequency_hz=1.0)  # without end stops: past solid
    result = sweep(cab, [calm, crushing, calm], t_end=1.0, bump_stops=False)
    assert result.diverged.tolist() == [False, True, False]
    assert np.isnan(result.metrics["peak_roll_rad"][1])
    assert np.isfinite(result.metrics["seat_rms_z_m_s2"][[0, 2]]).all()


def test_sweep_rejects_mismatched_lists():
    with pytest.raises(ParameterError, match="different lengths"):
        sweep(CabParams.default(), [None, None], [Passive(), Passive(), Passive()], t_end=0.1)


@pytest.mark.slow
def test_sweep_table_names_the_parameters_and_rejects_other_kinds_of_input():
    pd = pytest.importorskip("pandas")
    result = sweep(
        CabParams.default(), None, [SkyhookOnOff(k_sky=k) for k in (1000.0, 2000.0)], t_end=0.2
    )
    df = result.to_pandas()
    assert isinstance(df, pd.DataFrame) and len(df) == 2
    assert list(df.columns[:4]) == [f"k_sky[{i}]" for i in range(4)]
    np.testing.assert_array_equal(df["k_sky[2]"], [1000.0, 2000.0])
    assert set(SUMMARY_METRICS) <= set(df.columns) and "diverged" in df
    with pytest.raises(TypeError, match=r"laws\[1\] = 'skyhook': expected a control law"):
        sweep(CabParams.default(), None, [Passive(), "skyhook"], t_end=0.1)
    with pytest.raises(ParameterError, match=r"one kind of law per sweep.*'Passive', 'Skyhook"):
        sweep(CabParams.default(), None, [Passive(), SkyhookOnOff()], t_end=0.1)
    with pytest.raises(ParameterError, match=r"metrics = \['peak_rol'\]: unknown"):
        sweep(CabParams.default(), None, Passive(), t_end=0.1, metrics=["peak_rol"])


@pytest.mark.slow
def test_a_shared_excitation_is_sampled_once_per_cab_geometry_it_reads(monkeypatch):
    """A sine moves the frame the same under every design: sampled once for the sweep; a
    road reads the mounts' positions (wheelbase, tracks): each design whose mounts moved
    samples its own in its thread, as each does where the horizon is too long to hold.
    Either way each run's metrics equal the design's own sweep on the same parametric
    engine, bit for bit up to the order of sums (1e-12)."""
    import cabctl.sim.batch as sweep_module

    base = CabParams.default()
    designs = [design(base, spread, 1.0, f"d{i}") for i, spread in enumerate((-0.04, 0.0, 0.06))]
    sine = Sine(amplitude_m=0.004, frequency_hz=0.9, pattern="torsion")
    road = RoadExcitation(road_class="C", speed_m_s=15.0, seed=2)
    assert {sine.sampling_key(d) for d in designs} == {()}
    assert len({road.sampling_key(d) for d in designs}) == len(designs)
    stiffer = design(base, 0.0, 1.3, "stiffer")  # mounts in place: the same road
    assert road.sampling_key(stiffer) == road.sampling_key(base)
    calls = []
    original = sweep_module.sample_frame
    monkeypatch.setattr(
        sweep_module, "sample_frame", lambda *a: calls.append(a[2].name) or original(*a)
    )
    for excitation, sampled, limit in ((sine, 1, None), (road, 0, None), (sine, 0, 1000)):
        calls.clear()
        if limit is not None:  # a horizon too long to hold: sampled block-wise per run
            monkeypatch.setattr(sweep_module, "SHARED_SAMPLE_BYTES", limit)
        result = sweep(designs, [excitation] * len(designs), t_end=1.0)
        assert len(calls) == sampled
        for i, d in enumerate(designs):
            alone = sweep(d, excitation, t_end=1.0, parametric=True)
            for name, values in result.metrics.items():
                assert values[i] == pytest.approx(alone.metrics[name][0], rel=1e-12), name


class _Foreign:
    """A user's excitation (not a cabctl Excitation), noting the thread of every call."""

    def __init__(self, inner):
        self.inner, self.threads = inner, []

    def sample(self, t, params):
        import threading

        self.threads.append(threading.current_thread())
        return self.inner.sample(t, params)


@pytest.mark.slow
def test_a_shared_excitation_of_another_kind_is_sampled_on_the_calling_thread():
    """An object that is not a cabctl Excitation may not be safe to sample from several
    threads: over designs whose mounts differ it is sampled once per design, on the thread
    that called sweep, and each run equals the design's own sweep (1e-12: the same
    samples)."""
    import threading

    base = CabParams.default()
    designs = [design(base, spread, 1.0, f"d{i}") for i, spread in enumerate((-0.04, 0.05))]
    road = _Foreign(RoadExcitation(road_class="C", speed_m_s=15.0, seed=2, length_m=1000.0))
    result = sweep(designs, road, t_end=0.5)
    assert len(road.threads) == 2 and set(road.threads) == {threading.current_thread()}
    for i, d in enumerate(designs):
        alone = sweep(d, road, t_end=0.5, parametric=True)
        for name, values in result.metrics.items():
            assert values[i] == pytest.approx(alone.metrics[name][0], rel=1e-12), name


# ------------------------------------------------------------------------- on sensors
def test_sweep_on_no_sensors_or_the_ideal_set_is_the_sweep_without_them():
    """``sensors=None`` and ``SensorSet.ideal()`` leave the laws as they are: the same
    compiled step on the same inputs, so the metrics are equal bit for bit."""
    cab = CabParams.default()
    exc = Sine(amplitude_m=0.004, frequency_hz=1.2)
    laws = [SkyhookOnOff(k_sky=k) for k in (1500.0, 4000.0)]
    plain = sweep(cab, exc, laws, t_end=0.4)
    for sensors in (None, SensorSet.ideal(), [SensorSet.ideal(), None]):
        other = sweep(cab, exc, laws, t_end=0.4, sensors=sensors)
        for name, values in plain.metrics.items():
            np.testing.assert_array_equal(other.metrics[name], values, err_msg=name)
        np.testing.assert_array_equal(other.parameter_vectors, plain.parameter_vectors)
        assert other.info["controller"] == "SkyhookOnOff"


@pytest.mark.slow
def test_sweep_on_sensors_equals_simulate_on_them_run_by_run():
    """Each run's law runs on its own sensor set (one per run, seeds apart: one library):
    the metrics are simulate's on those sensors (to 1e-12, the compiled and numpy sums),
    and a run on other seeds is another run."""
    cab = CabParams.default()
    exc = RoadExcitation("C", 60 / 3.6, seed=4)
    laws = [SkyhookOnOff(k_sky=k) for k in (2000.0, 2000.0, 5000.0)]
    sets = [SensorSet.default(seed=s) for s in (1, 2, 1)]
    result = sweep(cab, exc, laws, t_end=0.6, sensors=sets)
    assert result.info["controller"] == "OnSensors" and result.info["libraries"] == 1
    for i, (law, sensors) in enumerate(zip(laws, sets, strict=True)):
        single = simulate(cab, exc, law, t_end=0.6, sensors=sensors).summary()
        for name in SUMMARY_METRICS:
            assert result.metrics[name][i] == pytest.approx(single[name], rel=1e-12), name
    a_v = result.metrics["seat_rms_z_m_s2"]
    assert a_v[0] != a_v[1]  # the noise and biases of another seed
    one_set = sweep(cab, exc, laws[:2], t_end=0.6, sensors=sets[0])
    assert one_set.metrics["seat_rms_z_m_s2"][1] == a_v[0]


def test_sweep_rejects_what_is_not_a_sensor_set():
    cab = CabParams.default()
    with pytest.raises(TypeError, match=r"sensors\[1\] = 'default'"):
        sweep(cab, None, [Passive(), Passive()], t_end=0.1, sensors=[None, "default"])
    with pytest.raises(ParameterError, match="different lengths"):
        sweep(cab, None, [Passive()] * 3, t_end=0.1, sensors=[SensorSet.default()] * 2)


def test_a_sweeps_result_as_a_dict_and_a_figure():
    """``to_dict`` is plain JSON (a diverged run's metrics None); ``plot`` draws each metric
    against the parameter that varies, with its unit, a diverged run as a cross; a
    parameter the runs do not have is named."""
    import json

    laws = [SkyhookOnOff(k_sky=k) for k in (1000.0, 3000.0, 5000.0)]
    result = sweep(CabParams.default(), "sine:amplitude=0.005,frequency=1.2", laws, t_end=0.5)
    result.diverged[1] = True  # as a run past a limit is reported
    result.metrics["max_mount_stroke_m"][1] = np.nan
    doc = json.loads(json.dumps(result.to_dict(), allow_nan=False))
    assert doc["runs"] == 3 and doc["diverged"] == [False, True, False]
    assert doc["metrics"]["max_mount_stroke_m"][1] is None
    assert doc["parameters"]["k_sky[0]"] == [1000.0, 3000.0, 5000.0]
    fig = result.plot()
    shown = [ax for ax in fig.axes if ax.get_visible()]
    assert len(shown) == len(result.metrics)
    stroke = shown[list(result.metrics).index("max_mount_stroke_m")]
    assert stroke.get_ylabel() == "max_mount_stroke_m [m]"
    assert stroke.get_xlabel() == "k_sky[0] [SI]"
    runs, crosses = stroke.get_lines()
    assert runs.get_xdata().tolist() == [1000.0, 5000.0] and crosses.get_xdata().tolist() == [
        3000.0
    ]
    with pytest.raises(ParameterError, match=r"parameter = 'gain': not a parameter .* k_sky\[0\]"):
        result.plot(parameter="gain")
