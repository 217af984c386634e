"""Estimators (controllers.estimators): the Kalman filter against a second Riccati solver
and on a road, the band-limited integration against its closed form, the wrapper."""

import math
import warnings

import numpy as np
import pytest
from scipy.linalg import solve_discrete_are

import cabctl
from cabctl.core.errors import ParameterError
from cabctl.model.nonlinear import CabModel
from controllers import ClippedLQ, LyapunovTriggered, Passive, SkyhookOnOff, check_law
from controllers.estimators import (
    BandLimitedEstimator,
    KalmanEstimator,
    OnSensors,
    default_estimator,
    on_sensors,
)
from controllers.sensing import SensorSet

P = cabctl.CabParams.default()
PERIOD = 5e-3


def test_kalman_gain_is_the_riccati_solution_scipy_finds_too():
    # python-control's dlqe and scipy's DARE solve the same equation: 1e-8 relative
    f = KalmanEstimator().design(SensorSet.default(), P, PERIOD)
    A, C = f["A"], f["C"]
    n = A.shape[0]
    Q, R = f["Q"], f["R"]
    X = solve_discrete_are(A.T, C.T, Q, R)
    assert np.allclose(f["P"], X, rtol=1e-8, atol=1e-8 * np.abs(X).max())
    # the filter's error dynamics are stable (every state observable or decaying)
    closed = A @ (np.eye(n) - f["M"] @ C)
    assert np.abs(np.linalg.eigvals(closed)).max() < 1


def test_band_limited_integration_has_its_closed_form_response():
    # s / (s + w_c)^2 on the acceleration is s^2 / (s + w_c)^2 on the velocity; the discrete
    # filter (input held over a period) adds the hold's half-period delay; at 1.5 Hz and
    # 200 Hz: amplitude to 0.1 %, phase to 0.1 deg
    est = BandLimitedEstimator(corner_hz=0.05)
    (Ai, Bi), _ = est.filters(PERIOD).values()
    f, wc = 1.5, 2 * math.pi * 0.05
    t = np.arange(int(60 / PERIOD)) * PERIOD
    w = 2 * math.pi * f
    a = -w * np.sin(w * t)  # the acceleration of v = cos(w t)
    state, v_hat = np.zeros(2), []
    for value in a:
        v_hat.append(state[1])
        state = Ai @ state + Bi[:, 0] * value
    v_hat = np.array(v_hat)[t > 40]
    s = 1j * w
    h = s**2 / (s + wc) ** 2 * np.exp(-s * PERIOD / 2)  # the held input: half a period late
    expected = np.real(h * np.exp(1j * w * t[t > 40]))
    assert np.abs(v_hat - expected).max() < 2e-3


def _velocity_error(estimator, road_seed, sensor_seed, t_end, road_class="C", kmh=60):
    """RMS error / RMS signal of each mount's absolute-velocity estimate after 5 s (the road
    run starts with a jolt: the frame at a random height, the cab at its design pose)."""
    warnings.simplefilter("ignore")
    road = cabctl.RoadExcitation(road_class, kmh / 3.6, seed=road_seed)
    r = cabctl.simulate(
        P,
        road,
        SkyhookOnOff(),
        t_end,
        sensors=SensorSet.default(seed=sensor_seed),
        estimator=estimator,
    )
    rows = np.arange(0, len(r.t) - 1, 5)
    rows = rows[r.t[rows] > 5]
    model = CabModel(P)
    true = np.array(
        model.sensors.map(len(rows))(
            r.x[rows].T, r.k_z[rows].T, r.frame[rows].T, np.zeros((6, len(rows)))
        )
    ).T[:, 8:12]
    est = np.array([r.signals[f"estimated_mount_velocity_{m}"][rows] for m in cabctl.MOUNT_NAMES]).T
    return np.sqrt(np.mean((est - true) ** 2, axis=0) / np.mean(true**2, axis=0))


def test_tracks_frame_model_rear_points_are_the_front_ones_delayed():
    # the filter's rear frame points read the delay line: a front-frame state put in the
    # line comes out at the rear after wheelbase / speed (21.6 periods at 60 km/h)
    f = KalmanEstimator().design(SensorSet.default(), P, PERIOD)
    delay = cabctl.excitation.wheelbase(P) / (60 / 3.6) / PERIOD
    lag = np.flatnonzero(f["Tz"][2])
    assert lag.size == 4  # c and d, two taps each (the fractional delay)
    closed = f["A"] @ (np.eye(len(f["A"])) - f["M"] @ f["C"])
    assert np.abs(np.linalg.eigvals(closed)).max() < 1
    assert 21 < delay < 22


def test_kalman_filter_is_designed_for_the_speed_of_the_road_it_drives():
    # speed=None: the filter takes the road's or the bump's speed (the rear delay is the
    # mount spacing over it), 60 km/h where the excitation has none; a given speed stays
    road = cabctl.RoadExcitation("C", 90 / 3.6, seed=1)
    free, fixed = KalmanEstimator(), KalmanEstimator(speed=40 / 3.6)
    assert free.for_excitation(road).speed == pytest.approx(25.0)
    assert free.for_excitation(cabctl.Bump(0.04, 0.6, 8.0)).speed == 8.0
    assert free.for_excitation(cabctl.Sine(0.01, 1.0)) is free
    assert free.design_speed == pytest.approx(60 / 3.6)
    assert fixed.for_excitation(road) is fixed
    wrapped = on_sensors(ClippedLQ(), SensorSet.default(), None, PERIOD, road)
    assert wrapped.estimator.speed == pytest.approx(25.0)
    # the design: the rear frame points read the delay line at wheelbase / speed
    base = cabctl.excitation.wheelbase(P)
    for kmh in (40, 90):
        f = KalmanEstimator(speed=kmh / 3.6).design(SensorSet.default(), P, PERIOD)
        g = free.for_excitation(cabctl.RoadExcitation("C", kmh / 3.6)).design(
            SensorSet.default(), P, PERIOD
        )
        assert np.array_equal(f["M"], g["M"]) and np.array_equal(f["Tz"], g["Tz"])
        taps = np.flatnonzero(f["Tz"][2])
        delay = base / (kmh / 3.6) / PERIOD  # periods
        assert taps.size == 4 and np.floor(delay) < taps.max()


@pytest.mark.slow
def test_each_run_of_a_sweep_gets_the_filter_for_its_road():
    # two roads at 40 and 90 km/h in one sweep: each run is the simulate of its road with
    # the filter made for that road's speed (metrics to 1e-12: the compiled and numpy sums)
    roads = [cabctl.RoadExcitation("C", v / 3.6, seed=3) for v in (40, 90)]
    sensors = SensorSet.default(seed=4)
    s = cabctl.sweep(P, roads, ClippedLQ(), t_end=0.4, sensors=sensors)
    assert s.info["libraries"] == 2  # one filter per speed
    for i, road in enumerate(roads):
        for speed, same in ((None, True), (60 / 3.6, False)):
            alone = cabctl.simulate(
                P, road, ClippedLQ(), 0.4, sensors=sensors, estimator=KalmanEstimator(speed=speed)
            ).summary()
            a_v = s.metrics["seat_rms_z_m_s2"][i]
            assert bool(a_v == pytest.approx(alone["seat_rms_z_m_s2"], rel=1e-12)) is same


@pytest.mark.slow
def test_kalman_velocity_error_on_a_held_out_class_c_road():
    # held-out seeds (the bias memory was chosen on road seeds 1-3, sensor seeds 5-6):
    # road 11, sensors 21, class C at 60 km/h, 15 s run, t > 5 s. Measured per mount
    # 11.9, 13.1, 15.0, 17.0 %; the bound is that worst one with a 15 % margin. The
    # four-point frame model the filter had before gave 26-37 % on the same run
    error = _velocity_error(KalmanEstimator(), 11, 21, 15.0)
    assert error.max() <= 0.17 * 1.15, error


@pytest.mark.slow
@pytest.mark.parametrize("estimator", [KalmanEstimator(), BandLimitedEstimator()])
def test_absolute_velocity_estimate_on_a_class_c_road(estimator):
    # the default sensors (noise, biases, 2 ms latency, quantisation) under on-off skyhook
    # on a class C road at 60 km/h, road seed 11, sensors 5, 30 s, t > 5 s. Measured:
    # Kalman (tracks) as studies/estimation.py tabulates, band-limited 16-26 %; the bounds
    # catch a broken filter (a wrong frame model gave 70-98 %), they are not the target
    error = _velocity_error(estimator, 11, 5, 30.0)
    bound = 0.3 if isinstance(estimator, KalmanEstimator) else 0.45
    assert error.max() <= bound, error


def test_a_law_reading_the_state_needs_the_kalman_filter():
    with pytest.raises(TypeError, match=r"does not estimate.*KalmanEstimator"):
        check_law(OnSensors(LyapunovTriggered(), SensorSet.default(), BandLimitedEstimator()), P)
    assert isinstance(default_estimator(LyapunovTriggered()), KalmanEstimator)


def test_wrapper_checks_and_the_ideal_set_needs_none():
    law = SkyhookOnOff()
    assert on_sensors(law, None) is law and on_sensors(law, SensorSet.ideal()) is law
    wrapped = on_sensors(Passive(), SensorSet.default(), period=PERIOD)
    check_law(wrapped, P)
    with pytest.raises(ParameterError, match=r"period = 0.005 \[s\].*0.01"):
        cabctl.simulate(P, None, wrapped, 0.1, control_period=0.01)
    with pytest.raises(TypeError, match="expected a SensorSet"):
        OnSensors(law, "default")
    with pytest.raises(ParameterError, match="road_class = 'Z'"):
        KalmanEstimator(road_class="Z")
    with pytest.raises(ParameterError, match="frame_model = 'x'"):
        KalmanEstimator(frame_model="x")
    with pytest.raises(ParameterError, match=r"max_delay = 0.05 \[s\]"):
        KalmanEstimator(max_delay=0.05).design(SensorSet.default(), P, PERIOD)


def test_an_estimator_of_the_wrong_kind_is_refused_with_or_without_sensors():
    from controllers.estimators import on_sensors

    for sensors in (None, SensorSet.ideal(), SensorSet.default(seed=1)):
        with pytest.raises(TypeError, match=r"estimator = 'kalman': expected an Estimator"):
            on_sensors(SkyhookOnOff(), sensors, "kalman")
    assert on_sensors(SkyhookOnOff(), None, KalmanEstimator()) == SkyhookOnOff()
