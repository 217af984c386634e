"""Sensor sets (controllers.sensing): the random stream against its published values, the
compiled chain against its numpy twin, the channels against the model, the ideal set."""

import dataclasses

import casadi as ca
import numpy as np
import pytest

import cabctl
from cabctl.core.errors import ParameterError
from cabctl.model.nonlinear import CabModel
from cabctl.sim.codegen import compiled
from controllers import Passive, Sensors
from controllers.sensing import (
    Accelerometer,
    ChannelModel,
    RateGyro,
    SensorSet,
    StrokeSensor,
    mrg32k3a,
)

PERIOD = 5e-3
P = cabctl.CabParams.default()


def test_stream_is_lecuyers_mrg32k3a():
    # the first uniforms of MRG32k3a from the seeds 12345 x 6, as L'Ecuyer's reference
    # implementation gives them (printed to 17 digits: the float form is exact, so equal)
    state = [12345.0] * 6
    first = []
    for _ in range(2):
        u, state = mrg32k3a(state)
        first.append(float(u))
    assert first == [0.12701112204657714, 0.3185275653967945]


#: The fields of Sensors, in order (its class attributes, such as ``estimated``, are not).
_FIELDS = tuple(f.name for f in dataclasses.fields(Sensors))


def _chain_function(sensors: SensorSet):
    """(chain state, Sensors fields) -> (measured, next chain state), and the true values."""
    sizes = sensors.state_sizes(PERIOD)
    state = {n: ca.SX.sym(n, k) for n, k in sizes.items()}
    s = Sensors.symbols()
    fields = [getattr(s, f) for f in _FIELDS]
    measured, nxt = sensors.symbolic_step(state, s, P, PERIOD)
    truth = ca.vertcat(*(c.truth(s, P) for c in sensors.channels()))
    packed = ca.vertcat(*(state[n] for n in sizes))
    step = ca.Function(
        "chain",
        [packed, *fields],
        [ca.vertcat(*measured.values()), ca.vertcat(*(nxt[n] for n in sizes))],
    )
    return step, ca.Function("truth", fields, [truth]), sizes


def _random_sensors(rng, n):
    """n random values of every Sensors field (a cab moving a few cm, rad and m/s)."""
    sizes = {f: Sensors.symbols().__getattribute__(f).numel() for f in _FIELDS}
    return [{f: 0.05 * rng.standard_normal(k) for f, k in sizes.items()} for _ in range(n)]


@pytest.mark.parametrize("seed", [0, 7])
def test_compiled_chain_equals_its_numpy_twin(seed):
    # same operations in the same order; the uniforms are bit for bit, the normals differ by
    # libm's last bit at most: 1e-12 of a channel's full scale is far above that and far
    # below one LSB (a wrong filter, delay or stream is off by whole noise samples)
    sensors = SensorSet.default(seed=seed)
    step, truth, sizes = _chain_function(sensors)
    fast = compiled(step)
    rng = np.random.default_rng(seed)
    inputs = _random_sensors(rng, 300)
    init = sensors.initial_state(PERIOD)
    state = np.concatenate([np.atleast_1d(init[n]) for n in sizes])
    measured, true = [], []
    for values in inputs:
        args = [values[f] for f in _FIELDS]
        out, state = fast(state, *args)
        measured.append(np.asarray(out).ravel())
        true.append(np.asarray(truth(*args)).ravel())
    reference = sensors.reference(np.array(true), PERIOD)
    scale = np.array([c.model.full_scale for c in sensors.channels()])
    assert np.all(np.abs(np.array(measured) - reference) <= 1e-12 * scale)


def test_noise_latency_and_quantisation_are_what_the_part_says():
    noisy = ChannelModel("rad/s", noise_density=1e-3, sample_rate_hz=200.0)
    late = ChannelModel("rad/s", latency_s=2 * PERIOD)
    coarse = ChannelModel("m", resolution=1e-3)
    sensors = SensorSet(
        (RateGyro("x", noisy), RateGyro("y", late, name="late"), StrokeSensor(model=coarse)),
        seed=3,
    )
    n = 4000
    t = np.arange(n) * PERIOD
    true = np.zeros((n, len(sensors.channels())))
    true[:, 1] = np.sin(2 * np.pi * 2.0 * t)
    true[:, 2:] = 0.01 * np.sin(2 * np.pi * 1.3 * t)[:, None]
    out = sensors.reference(true, PERIOD)
    # white noise sampled at 200 Hz: sigma = N sqrt(fs / 2) = 1e-3 * 10; the sample std of
    # 4000 draws is within 1/sqrt(2 n) = 1.1 % of it (5 %: four and a half of those)
    assert np.std(out[:, 0]) == pytest.approx(1e-2, rel=0.05)
    # a latency of two control periods is a delay of exactly two samples
    assert np.array_equal(out[2:, 1], true[:-2, 1])
    # quantised to 1 mm, rounding to the nearest step
    assert np.allclose(out[:, 2], np.round(true[:, 2] / 1e-3) * 1e-3, atol=1e-15)


def test_channels_read_what_the_model_says():
    # exact channels (no noise, bias, filter, delay) on a rolling cab: the gyro is the body
    # rate, the stroke the model's; the accelerometer's zeroed specific force equals the
    # mount point's vertical acceleration to second order in the angles
    exact = SensorSet(
        (
            Accelerometer("mount_front_left", "z", ChannelModel("m/s^2")),
            RateGyro("x", ChannelModel("rad/s")),
            StrokeSensor(("rear_right",), ChannelModel("m")),
        )
    )
    r = cabctl.simulate(
        P, "sine:amplitude=0.01,frequency=1.5,pattern=torsion", Passive(), 2.0, sensors=exact
    )
    model = CabModel(P)
    rows = np.arange(0, len(r.t) - 1, 5)[100:]
    sensed = np.array(
        model.sensors.map(len(rows))(
            r.x[rows].T, r.k_z[rows].T, r.frame[rows].T, np.zeros((6, len(rows)))
        )
    ).T
    acc = r.signals["measured_acc_mount_front_left_z"][rows]
    # the difference is second order: the tilt times the point's accelerations, and
    # g (1 - cos theta cos psi)
    tilt = np.abs(r.x[rows, 3:5]).sum(axis=1).max()
    bound = 2 * tilt * np.abs(r.outputs["seat_acceleration_y"]).max() + P.gravity * tilt**2
    assert np.abs(acc - sensed[:, 12]).max() <= bound
    assert np.allclose(r.signals["measured_gyro_x"][rows], r.x[rows, 9], rtol=0, atol=1e-15)
    assert np.allclose(
        r.signals["measured_stroke_rear_right"][rows],
        r.outputs["stroke_rear_right"][rows],
        atol=1e-15,
    )


def test_the_ideal_set_is_the_run_without_sensors():
    road = cabctl.RoadExcitation("C", 60 / 3.6, seed=2)
    law = cabctl.simulate(P, road, None, 1.0)
    ideal = cabctl.simulate(P, road, None, 1.0, sensors=SensorSet.ideal())
    assert np.array_equal(law.x, ideal.x) and np.array_equal(law.k_z, ideal.k_z)


def test_seeds_share_a_library_and_differ():
    from controllers.estimators import on_sensors

    a = on_sensors(Passive(), SensorSet.default(seed=1))
    b = on_sensors(Passive(), SensorSet.default(seed=2))
    assert a.structure_key() == b.structure_key()
    assert not np.array_equal(a.initial_state(P)["sensor_rng"], b.initial_state(P)["sensor_rng"])


@pytest.mark.parametrize(
    "make, match",
    [
        (lambda: ChannelModel("m", noise_density=1.0, noise_rms=1.0), "give one of them"),
        (lambda: ChannelModel("m", bandwidth_hz=-1.0), r"bandwidth_hz = -1.0 \[Hz\]"),
        (lambda: ChannelModel("m", latency_s=5.0), r"latency_s = 5.0 \[s\]"),
        (lambda: Accelerometer("roof"), "point = 'roof'"),
        (lambda: Accelerometer(axes="w"), "axes = 'w'"),
        (lambda: StrokeSensor(("front",)), "'front' is not a mount"),
        (lambda: SensorSet((RateGyro(), RateGyro())).channels(), "given twice"),
        (lambda: SensorSet(seed=-1), "seed = -1"),
    ],
)
def test_bad_sensors_are_refused_by_name(make, match):
    with pytest.raises(ParameterError, match=match):
        make()
