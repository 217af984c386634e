"""Frame excitations: exact velocities, pattern signs, sweep frequency, bump delay, ISO 8608
road PSD and classes, the primary-suspension filter, reproducibility, and the CLI specs."""

from __future__ import annotations

import itertools
import json
import re
import subprocess
import sys
import textwrap
import warnings

import numpy as np
import pytest
from matplotlib.figure import Figure
from scipy import signal

from cabctl import MOUNT_NAMES, CabParams, ParameterError
from cabctl.excitation import (
    ROAD_CLASSES,
    Bump,
    Chirp,
    FrameMotion,
    RoadExcitation,
    Sine,
    chassis_transfer,
    frame_response,
    iso8608_profile,
    iso8608_psd,
    parse_excitation,
    wheelbase,
)
from cabctl.excitation.spec import KINDS, spec_keys

P = CabParams.default()


# ----------------------------------------------------------- velocity = d displacement/dt
EXCITATIONS = {
    "sine heave ramp": Sine(0.005, 3.0, ramp_s=0.7),
    "sine per mount": Sine.per_mount([0.001, 0.004, 0.0, 0.002], [0.0, 1.0, 2.0, -0.5], 1.3),
    "sine lateral": Sine(0.002, 2.0, pattern="torsion", axis="y", phase_rad=0.3),
    "sweep linear up": Chirp(0.004, 0.5, 8.0, 1.5, pattern="bending"),
    "sweep log down ramp": Chirp(0.004, 8.0, 0.5, 1.5, law="log", pattern="warp", ramp_s=0.4),
    "bump cosine": Bump(0.04, 0.6, 8.0, start_s=0.2),
    "pothole half sine": Bump(-0.03, 0.5, 5.0, start_s=0.1, shape="half_sine", side="left"),
    "road chassis": RoadExcitation("D", seed=3),
    "road direct": RoadExcitation("C", seed=4, chassis_hz=None, track_correlation=0.5),
    "road truck ramp": RoadExcitation("D", seed=3, truck="6x4", ramp_s=0.3),
    "bump truck": Bump(0.04, 0.6, 8.0, start_s=0.2, truck="4x2"),
}


@pytest.mark.parametrize("name", list(EXCITATIONS))
def test_velocity_is_the_time_derivative_of_the_displacement(name):
    """Central differences ``(d(t+h) - d(t-h)) / 2h`` against the returned velocity.

    Truncation error ``h^2 |d'''| / 6``: with h = 1 us and the fastest content here (the
    direct road up to 1 / (2 dx) * v = 167 Hz, w ~ 1e3 rad/s) that is ~ 2e-7 of the
    velocity scale; round-off is ``eps |d| / h`` ~ 1e-12 m/s. The road's Hermite spline is
    only C1 (its second derivative jumps at grid points), which adds an O(h) error, largest
    for the direct road. Tolerance: 1e-5 of the largest velocity, above that O(h) error and
    far above the closed forms' truncation. Kinks of the half-sine bump
    (velocity jumps at its ends) are excluded.
    """
    exc = EXCITATIONS[name]
    h = 1e-6
    t = np.random.default_rng(0).uniform(0.0, 2.0, 2000)
    mid = exc.sample(t, P)
    fd = (exc.sample(t + h, P).displacement - exc.sample(t - h, P).displacement) / (2 * h)
    ok = np.ones_like(t, dtype=bool)
    if isinstance(exc, Bump):
        start = exc.arrival_times(P)
        ends = np.concatenate([start, start + exc.length_m / exc.speed_m_s])
        ok = np.all(np.abs(t[:, None] - ends[None, :]) > 2 * h, axis=1)
    scale = np.abs(mid.velocity).max()
    assert scale > 0
    np.testing.assert_allclose(fd[ok], mid.velocity[ok], rtol=0, atol=1e-5 * scale)


def test_frame_motion_shapes_read_only_and_axes():
    fm = Sine(0.002, 2.0, axis="y").sample(np.linspace(0, 1, 11))
    assert fm.t.shape == (11,)
    assert fm.displacement.shape == fm.velocity.shape == (11, 4, 3)
    assert np.all(fm.displacement[:, :, [0, 2]] == 0)
    with pytest.raises(ValueError, match="read-only"):
        fm.displacement[0, 0, 0] = 1.0
    with pytest.raises(ParameterError, match=r"displacement: expected shape \(2, 4, 3\) \[m\]"):
        FrameMotion(t=[0, 1], displacement=np.zeros((2, 4)), velocity=np.zeros((2, 4, 3)))


@pytest.mark.parametrize(
    ("exc", "axis", "direction"),
    [
        (Bump(0.04, 0.6, 8.0, side="left"), "z", "vertical"),
        (Sine.per_mount([0.001, 0.004, 0.0, 0.002], [0, 1, 2, 3], 1.3, axis="y"), "y", "lateral"),
    ],
    ids=["bump-z", "sine-y"],
)
def test_plot_draws_each_mount_displacement_in_mm(exc, axis, direction):
    """One axes, time [s] against the displacement along ``axis`` [mm], one line per mount
    (order and names of MOUNT_NAMES) holding exactly the sampled motion times 1000."""
    fm = exc.sample(np.linspace(0, 1.5, 300), P)
    fig = fm.plot(axis)
    assert isinstance(fig, Figure)
    (ax,) = fig.axes
    assert ax.get_xlabel() == "time [s]"
    assert ax.get_ylabel() == f"{direction} frame displacement [mm]"
    assert ax.get_title() == fm.label
    assert len(ax.lines) == 4
    assert [line.get_label() for line in ax.lines] == [n.replace("_", " ") for n in MOUNT_NAMES]
    j = "xyz".index(axis)
    for i, line in enumerate(ax.lines):
        np.testing.assert_array_equal(line.get_xdata(), fm.t)
        np.testing.assert_array_equal(line.get_ydata(), 1e3 * fm.displacement[:, i, j])
    assert max(np.abs(line.get_ydata()).max() for line in ax.lines) > 1.0  # mm, not m
    with pytest.raises(ParameterError, match=r"axis = 'w': must be one of x, y, z"):
        fm.plot("w")


def test_importing_the_excitations_loads_no_analysis_library():
    """``import cabctl.excitation`` leaves matplotlib (loaded by FrameMotion.plot),
    scipy.interpolate (the road spline), scipy.signal and python-control unloaded."""
    code = textwrap.dedent(
        """
        import sys
        import cabctl.excitation
        heavy = ("matplotlib", "scipy.interpolate", "scipy.signal", "control")
        print(",".join(m for m in heavy if m in sys.modules))
        """
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=300
    )
    assert out.stdout.strip() == ""


# ------------------------------------------------------------------------------ patterns
@pytest.mark.parametrize(
    ("pattern", "signs"),
    [
        ("heave", {"front_left": 1, "front_right": 1, "rear_left": 1, "rear_right": 1}),
        ("torsion", {"front_left": 1, "front_right": -1, "rear_left": 1, "rear_right": -1}),
        ("bending", {"front_left": 1, "front_right": 1, "rear_left": -1, "rear_right": -1}),
        ("warp", {"front_left": 1, "front_right": -1, "rear_left": -1, "rear_right": 1}),
    ],
)
@pytest.mark.parametrize("kind", ["sine", "chirp"])
def test_pattern_signs_per_mount(pattern, signs, kind):
    """At a crest (sin = 1) each mount is at +-A with the pattern's sign (exact)."""
    a = 0.003
    if kind == "sine":
        exc = Sine(a, 1.0, pattern=pattern, phase_rad=np.pi / 2)
        t = np.array([0.0])
    else:
        exc = Chirp(a, 1.0, 1.0, 5.0, pattern=pattern)  # constant 1 Hz: crest at 0.25 s
        t = np.array([0.25])
    z = exc.sample(t).displacement[0, :, 2]
    expected = [a * signs[m] for m in MOUNT_NAMES]
    np.testing.assert_allclose(z, expected, rtol=1e-12)


def test_per_mount_amplitudes_and_phases():
    amps, phases = [0.001, 0.002, 0.0, 0.003], [0.1, 0.2, 0.3, 0.4]
    exc = Sine.per_mount(amps, phases, 2.0)
    t = np.linspace(0, 1, 50)
    z = exc.sample(t).displacement[:, :, 2]
    expected = np.asarray(amps) * np.sin(2 * np.pi * 2.0 * t[:, None] + np.asarray(phases))
    np.testing.assert_allclose(z, expected, rtol=1e-12, atol=1e-18)


def test_ramp_starts_at_rest_and_reaches_full_amplitude():
    exc = Sine(0.005, 1.0, ramp_s=2.0)
    fm = exc.sample(np.array([-1.0, 0.0, 2.25, 3.25]))
    np.testing.assert_allclose(fm.displacement[:2], 0.0, atol=1e-18)
    np.testing.assert_allclose(fm.velocity[:2], 0.0, atol=1e-18)
    np.testing.assert_allclose(fm.displacement[2:, :, 2], [[0.005] * 4, [0.005] * 4])


# --------------------------------------------------------------------------------- sweep
@pytest.mark.parametrize(
    ("law", "f0", "f1"),
    [("linear", 0.5, 5.0), ("linear", 5.0, 0.5), ("log", 0.5, 5.0), ("log", 6.0, 0.3)],
)
def test_sweep_instantaneous_frequency_matches_zero_crossings(law, f0, f1):
    """In each 2 s window the displacement's zero-crossing count equals ``2 int f dt`` of
    :meth:`instantaneous_frequency` within 1: crossings are where ``Phi = m pi``, so the
    count is ``(Phi(b) - Phi(a)) / pi`` rounded either way (independent of the phase
    formula; the integral is a fine trapezoid, error < 1e-6). Includes 4 s past the end,
    where the sweep continues at ``f_end``."""
    T = 20.0
    exc = Chirp(0.005, f0, f1, T, law=law)
    t = np.arange(0.0, T + 4.0, 1e-4)
    z = exc.sample(t).displacement[:, 0, 2]
    f = exc.instantaneous_frequency(t)
    assert f[0] == pytest.approx(f0) and f[-1] == pytest.approx(f1)
    assert np.all(np.diff(f) * np.sign(f1 - f0) >= 0)  # up-sweep rises, down-sweep falls
    crossing = np.signbit(z[1:]) != np.signbit(z[:-1])
    for a in np.arange(0.0, T + 4.0, 2.0):
        w = (t >= a) & (t <= a + 2.0)
        count = int(np.count_nonzero(crossing[w[1:] & w[:-1]]))
        expected = 2.0 * np.trapezoid(f[w], t[w])
        assert abs(count - expected) <= 1.0 + 1e-6, (a, count, expected)


@pytest.mark.filterwarnings("ignore::cabctl.core.errors.ImplausibleValueWarning")  # 1 m
def test_sweep_phase_closed_forms():
    """Spot values of the documented phase laws (exact, round-off)."""
    lin = Chirp(1.0, 1.0, 3.0, 10.0)
    assert lin.phase(10.0)[0] == pytest.approx(2 * np.pi * (10.0 + 2.0 * 100 / 20))
    log = Chirp(1.0, 1.0, 4.0, 10.0, law="log")
    assert log.phase(5.0)[0] == pytest.approx(2 * np.pi * 10.0 / np.log(4.0) * (2.0 - 1.0))
    assert log.phase(12.0)[0] == pytest.approx(log.phase(10.0)[0] + 2 * np.pi * 4.0 * 2.0)


# ---------------------------------------------------------------------------------- bump
def test_bump_rear_delay_is_wheelbase_over_speed():
    """Default cab: wheelbase 0.828 + 0.972 = 1.8 m; at 8 m/s the rear mounts follow the
    front ones 0.225 s later, exactly (the same closed form, shifted)."""
    assert wheelbase(P) == pytest.approx(1.8, abs=1e-12)
    bump = Bump(0.04, 0.6, 8.0, start_s=0.5)
    delay = 1.8 / 8.0
    np.testing.assert_allclose(bump.arrival_times(P), [0.5, 0.5, 0.5 + delay, 0.5 + delay])
    t = np.linspace(0.0, 1.5, 3001)
    front = bump.sample(t, P).displacement[:, :2, 2]
    rear = bump.sample(t + delay, P).displacement[:, 2:, 2]
    np.testing.assert_allclose(rear, front, atol=1e-12)
    first = [t[np.argmax(bump.sample(t, P).displacement[:, i, 2] > 0)] for i in range(4)]
    np.testing.assert_allclose(first, [0.5, 0.5, 0.5 + delay, 0.5 + delay], atol=1e-3)
    peak = bump.sample(np.array([0.5 + 0.3 / 8.0]), P).displacement[0, :2, 2]
    np.testing.assert_allclose(peak, 0.04)


def test_bump_side_and_pothole():
    t = np.linspace(0.0, 2.0, 801)
    z = Bump(-0.03, 0.5, 5.0, side="right").sample(t, P).displacement[:, :, 2]
    assert np.all(z[:, [0, 2]] == 0.0)
    assert z[:, [1, 3]].min() == pytest.approx(-0.03, rel=1e-3)
    assert z.max() == 0.0


def test_bump_and_road_need_params():
    for exc in (Bump(0.04, 0.6, 8.0), RoadExcitation()):
        with pytest.raises(ParameterError, match=r"params is required \[CabParams\].*wheelbase"):
            exc.sample(np.linspace(0, 1, 5))


# ----------------------------------------------------------------------------- ISO 8608
def test_iso8608_profile_is_reproducible_by_seed():
    a = iso8608_profile("C", 500.0, 0.1, seed=7)
    b = iso8608_profile("c", 500.0, 0.1, seed=7)
    c = iso8608_profile("C", 500.0, 0.1, seed=8)
    np.testing.assert_array_equal(a.height, b.height)
    assert not np.allclose(a.height, c.height)
    assert a.road_class == "C" and a.length_m == pytest.approx(500.0)


def test_road_excitation_is_reproducible_by_seed():
    t = np.linspace(0.0, 5.0, 501)
    a = RoadExcitation("C", seed=1).sample(t, P).displacement
    b = RoadExcitation("C", seed=1).sample(t, P).displacement
    c = RoadExcitation("C", seed=2).sample(t, P).displacement
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)
    drawn = RoadExcitation("C", seed=None)  # a seed is drawn once and kept
    assert isinstance(drawn.seed, int)
    np.testing.assert_array_equal(drawn.sample(t, P).displacement, drawn.sample(t, P).displacement)
    # Horizons up to 1 km share the road (default length rounds up to whole km).
    short = RoadExcitation("C", seed=1).sample(t[:101], P).displacement
    np.testing.assert_array_equal(short, a[:101])


@pytest.mark.parametrize("road_class", ["A", "C", "H"])
def test_iso8608_psd_matches_the_class_level(road_class):
    """Welch PSD (Hann, 4096-point segments = 410 m, 50 % overlap) of 4 km profiles,
    4 seeds averaged, in octave bands 0.02 .. 2.56 cycles/m, against the band mean of
    ``Gd(n)``. Statistics: a band holds >= 8 bins of ~ 38 segment averages (19 per
    profile x 4 seeds x Hann overlap), so the relative standard error is <= 1 / sqrt(8 *
    38 / 2) ~ 8 % in the lowest band and ~ 1 % from 0.16 cycles/m up (random phases with
    exact amplitudes scatter less than Gaussian noise). Tolerance: 15 % in the two lowest
    bands, 5 % above; the fitted log-log slope equals -w within 0.05."""
    fs = 10.0
    psd = []
    for seed in range(4):
        profile = iso8608_profile(road_class, 4000.0, 1 / fs, seed=seed)
        f, pxx = signal.welch(profile.height, fs=fs, nperseg=4096)
        psd.append(pxx)
    psd = np.mean(psd, axis=0)
    edges = 0.02 * 2.0 ** np.arange(8)
    for i, (lo, hi) in enumerate(itertools.pairwise(edges)):
        band = (f >= lo) & (f < hi)
        ratio = psd[band].mean() / iso8608_psd(f[band], road_class).mean()
        assert ratio == pytest.approx(1.0, rel=0.15 if i < 2 else 0.05), (lo, hi)
    band = (f >= 0.02) & (f < 2.56)
    slope = np.polyfit(np.log(f[band]), np.log(psd[band]), 1)[0]
    assert slope == pytest.approx(-2.0, abs=0.05)


def test_road_classes_are_4x_apart():
    """Gd(n0) x4 per class (6 dB in amplitude); with one seed the phases are shared, so the
    next class's profile is exactly twice as high (round-off)."""
    levels = [ROAD_CLASSES[c] for c in "ABCDEFGH"]
    np.testing.assert_allclose(np.diff(np.log2(levels)), 2.0, rtol=1e-12)
    assert ROAD_CLASSES["A"] == pytest.approx(16e-6) and ROAD_CLASSES["H"] == pytest.approx(
        262144e-6
    )
    prev = iso8608_profile("A", 300.0, 0.1, seed=5).height
    for c in "BCDEFGH":
        h = iso8608_profile(c, 300.0, 0.1, seed=5).height
        np.testing.assert_allclose(h, 2.0 * prev, rtol=1e-12, atol=0)
        prev = h


def test_track_correlation_mixes_independent_tracks():
    """right = c left + sqrt(1 - c^2) independent, exactly (both tracks from one seed)."""
    left0, right0 = RoadExcitation(seed=9, track_correlation=0.0).profiles(200.0)
    left1, right1 = RoadExcitation(seed=9, track_correlation=1.0).profiles(200.0)
    _, right = RoadExcitation(seed=9, track_correlation=0.6).profiles(200.0)
    np.testing.assert_array_equal(left0.height, left1.height)
    np.testing.assert_array_equal(right1.height, left1.height)
    assert abs(np.corrcoef(left0.height, right0.height)[0, 1]) < 0.5
    np.testing.assert_allclose(right.height, 0.6 * left0.height + 0.8 * right0.height)
    np.testing.assert_array_equal(left0.height, iso8608_profile("C", 200.0, 0.05, seed=9).height)


@pytest.mark.parametrize("correlation", [None, 0.3])
def test_road_rear_mounts_follow_the_front_mounts_by_the_wheelbase(correlation):
    """The rear pair at t sees the frame the front pair saw at t - wheelbase / v (same
    spline, same road point). The pairs sit at different lateral positions (0.655 and
    0.6 m), so it is the frame under them that repeats: its height at y = 0 (the pair's
    mean) and its roll ``(left - right) / (2 y)`` (the frame rigid between the tracks)."""
    exc = RoadExcitation("C", speed_m_s=15.0, seed=2, track_correlation=correlation)
    delay = wheelbase(P) / 15.0
    t = np.linspace(0.5, 6.0, 500)
    now = exc.sample(t, P)
    before = exc.sample(t - delay, P)
    y = P.positions[:, 1]
    for field, atol in (("displacement", 1e-12), ("velocity", 1e-10)):
        rear, front = getattr(now, field)[:, 2:, 2], getattr(before, field)[:, :2, 2]
        np.testing.assert_allclose(rear.mean(axis=1), front.mean(axis=1), atol=atol)
        np.testing.assert_allclose(
            (rear[:, 0] - rear[:, 1]) / (y[2] - y[3]),
            (front[:, 0] - front[:, 1]) / (y[0] - y[1]),
            atol=10 * atol,
        )


# ------------------------------------------------------------------- primary suspension
@pytest.mark.parametrize("f_road", [0.5, 1.8, 5.0, 20.0])
def test_chassis_filter_steady_state_is_the_transfer_function(f_road):
    """A sinusoidal road of a whole number of periods: the frame follows with amplitude
    |H(jw)| and phase arg H(jw) (exact per harmonic: round-off tolerance 1e-9); H itself
    is checked against the closed form of the base-excited oscillator."""
    fn, zeta, v = 1.8, 0.25, 10.0
    dx = v / f_road / 200  # 200 points per road period, 100 periods
    x = np.arange(100 * 200) * dx
    road = 0.01 * np.sin(2 * np.pi * f_road / v * x)
    z, zdot = frame_response(road, dx, v, fn, zeta)
    w, wn = 2 * np.pi * f_road, 2 * np.pi * fn
    h = (2j * zeta * wn * w + wn**2) / (-(w**2) + 2j * zeta * wn * w + wn**2)
    assert chassis_transfer(f_road, fn, zeta) == pytest.approx(h, rel=1e-12)
    phase = 2 * np.pi * f_road / v * x + np.angle(h)
    np.testing.assert_allclose(z, 0.01 * abs(h) * np.sin(phase), atol=1e-9 * 0.01)
    np.testing.assert_allclose(zdot, 0.01 * abs(h) * w * np.cos(phase), atol=1e-9 * 0.01 * w)


def test_chassis_filter_equals_lsim_after_the_transient():
    """Second opinion: scipy.signal.lsim of H(s) on the same road from rest, compared after
    15 s (the transient decays as exp(-zeta w_n t) = exp(-42)). lsim holds the input
    linear between samples (dt = 1 ms): relative error ~ (w dt)^2 / 8 ~ 1e-4 at 5 Hz;
    tolerance 1e-3 of the amplitude."""
    fn, zeta, v, dx = 1.8, 0.25, 10.0, 0.01
    profile = iso8608_profile("C", 200.0, dx, seed=3)
    z, _ = frame_response(profile.height, dx, v, fn, zeta)
    wn = 2 * np.pi * fn
    sys = signal.lti([2 * zeta * wn, wn**2], [1, 2 * zeta * wn, wn**2])
    t = np.arange(profile.x.size) * dx / v
    _, y, _ = signal.lsim(sys, profile.height, t)
    late = t > 15.0
    np.testing.assert_allclose(y[late], z[late], atol=1e-3 * np.abs(z).max())


def test_road_without_chassis_filter_is_the_profile():
    """With the tracks as far apart as the rear mounts (2 x 0.6 m), the rear frame points
    are on the wheel paths and follow the profiles (the frame between the tracks:
    tests/test_road_coherence.py)."""
    track = 2 * P.positions[2, 1]
    exc = RoadExcitation(
        "B", speed_m_s=10.0, seed=6, chassis_hz=None, length_m=100.0, track_m=track
    )
    left, right = exc.profiles()
    base = wheelbase(P)
    t = (np.arange(0, 500) * exc.dx_m) / 10.0  # rear mounts on grid points
    fm = exc.sample(t, P)
    np.testing.assert_allclose(fm.displacement[:, 2, 2], left.height[:500], atol=1e-15)
    np.testing.assert_allclose(fm.displacement[:, 3, 2], right.height[:500], atol=1e-15)
    assert base > 0 and exc.duration_hint == pytest.approx(10.0)


# ------------------------------------------------------------------------------- specs
@pytest.mark.parametrize(
    ("spec", "expected"),
    [
        ("sine:amplitude=0.005,frequency=1.0,pattern=torsion", Sine(0.005, 1.0, "torsion")),
        (
            "chirp:amplitude=0.005,f_start=0.5,f_end=5,duration=20,law=log,pattern=heave",
            Chirp(0.005, 0.5, 5.0, 20.0, law="log"),
        ),
        ("bump:height=0.04,length=0.6,speed=8", Bump(0.04, 0.6, 8.0)),
        ("road:class=C,speed_kmh=60,seed=1", RoadExcitation("C", 60 / 3.6, seed=1)),
        ("road", RoadExcitation()),
        (" Sine : Amplitude=0.002, frequency=2, AXIS=Y ", Sine(0.002, 2.0, axis="y")),
        (
            "bump:height=-0.03,length=0.5,speed_kmh=36,side=left",
            Bump(-0.03, 0.5, 10.0, side="left"),
        ),
        (
            "road:class=h,chassis_hz=none,correlation=0.5",
            RoadExcitation("H", chassis_hz=None, track_correlation=0.5),
        ),
        (
            "sine:amplitude=0.004,frequency=1.5,weights=1/0.5/0/1,phases=0/1/2/3",
            Sine(0.004, 1.5, "custom", weights=(1, 0.5, 0, 1), phases=(0, 1, 2, 3)),
        ),
    ],
)
def test_parse_excitation(spec, expected):
    exc = parse_excitation(spec)
    assert exc == expected
    assert parse_excitation(exc.to_spec()) == exc
    json.dumps(exc.describe())


@pytest.mark.parametrize("kind", list(KINDS))
def test_parse_excitation_documents_every_key_with_its_unit(kind):
    """The hand-written key list of the docstring names every declared key of the kind,
    a number key with its unit in brackets."""
    doc = " ".join(parse_excitation.__doc__.split())
    section = doc.split(f"- ``{kind}`` (")[1].split(" - ``")[0]
    for key, k in spec_keys(KINDS[kind]).items():
        assert f"``{key}``" in section, key
        if not k.spec.choices:
            assert f"``{key}`` [{k.unit}]" in section, key


@pytest.mark.parametrize(
    "exc",
    [
        Sine.per_mount([0.001, 0.002, 0.0, 0.003], [0.3, -1.0, 2.0, 0.1], 2.7, ramp_s=1.0),
        Chirp(0.003, 7.0, 0.4, 12.5, law="linear", pattern="warp", axis="x", ramp_s=0.5),
        Bump(-0.05, 1.2, 13.9, start_s=1.0, shape="half_sine"),
        RoadExcitation("E", 22.2, seed=None, length_m=2000.0, dx_m=0.02, waviness=2.5),
    ],
)
def test_to_spec_round_trips(exc):
    assert parse_excitation(exc.to_spec()) == exc
    d = exc.describe()
    assert d["kind"] == exc.kind and d["spec"] == exc.to_spec()
    json.dumps(d)


INVALID_SPECS = [
    ("sinus:amplitude=0.005,frequency=1", r"kind 'sinus'.*did you mean 'sine'\?"),
    ("", r"excitation kind ''.*known: bump, chirp, road, sine"),
    (
        "sine:amplitdue=0.005,frequency=1",
        r"unknown key 'sine\.amplitdue'; did you mean 'sine\.amplitude'",
    ),
    ("sine:amplitude=abc,frequency=1", r"sine\.amplitude = 'abc': expected a number \[m\]"),
    ("sine:amplitude=-0.005,frequency=1", r"sine\.amplitude = -0\.005 \[m\]: must not be negative"),
    ("sine:amplitude=0.005,frequency=0", r"sine\.frequency = 0\.0 \[Hz\]: must be positive"),
    ("sine:amplitude=0.005,frequency=inf", r"sine\.frequency = inf \[Hz\]: must be finite"),
    (
        "sine:amplitude=0.005,frequency=1,pattern=torsoin",
        r"sine\.pattern = 'torsoin'.*did you mean 'torsion'",
    ),
    ("sine:amplitude=0.005", r"sine\.frequency \[Hz\] is required"),
    ("sine:amplitude=0.005,frequency", r"'frequency' is not key=value"),
    ("sine:amplitude=0.005,amplitude=0.004,frequency=1", r"sine\.amplitude given twice"),
    (
        "sine:amplitude=0.005,frequency=1,weights=1/2/3",
        r"sine\.weights = '1/2/3': expected 4 numbers \[-\]",
    ),
    (
        "sine:amplitude=0.005,frequency=1,pattern=custom",
        r"excitation sine: pattern = 'custom' needs weights",
    ),
    ("sine:amplitude=0.005,frequency=1,ramp=-1", r"sine\.ramp = -1\.0 \[s\]: must not be negative"),
    (
        "chirp:amplitude=0.005,f_start=0.5,f_end=5,duration=-20",
        r"chirp\.duration = -20\.0 \[s\]: must be positive",
    ),
    (
        "chirp:amplitude=0.005,f_start=0.5,f_end=5,duration=20,law=exp",
        r"chirp\.law = 'exp': must be one of linear, log",
    ),
    (
        "chirp:amplitude=0.005,f_start=0,f_end=5,duration=20",
        r"chirp\.f_start = 0\.0 \[Hz\]: must be positive",
    ),
    ("bump:height=0.04,length=0.6", r"bump\.speed \[m/s\] or bump\.speed_kmh \[km/h\] is required"),
    ("bump:height=0.04,length=0.6,speed=8,speed_kmh=30", r"either bump\.speed or bump\.speed_kmh"),
    ("bump:height=0.04,length=0,speed=8", r"bump\.length = 0\.0 \[m\]: must be positive"),
    (
        "bump:height=0.04,length=0.6,speed=8,side=top",
        r"bump\.side = 'top': must be one of both, left, right",
    ),
    ("bump:height=x,length=0.6,speed=8", r"bump\.height = 'x': expected a number \[m\]"),
    ("road:class=J", r"road\.class = 'J': must be one of A, B, C, D, E, F, G, H"),
    ("road:seed=1.5", r"road\.seed = '1\.5': expected a non-negative integer \[-\]"),
    ("road:correlation=1.5", r"road\.correlation = 1\.5 \[-\]: must be <= 1"),
    ("road:speed_kmh=-60", r"road\.speed_kmh = -60\.0 \[km/h\]: must be positive"),
    ("road:chassis_hz=0", r"road\.chassis_hz = 0\.0 \[Hz\]: must be positive"),
    ("road:clas=C", r"unknown key 'road\.clas'; did you mean 'road\.class'"),
]


@pytest.mark.parametrize(("spec", "match"), INVALID_SPECS)
def test_invalid_specs_are_rejected_clearly(spec, match):
    with pytest.raises(ParameterError, match=match):
        parse_excitation(spec)


INVALID_CONSTRUCTORS = [
    (lambda: Sine(-0.001, 1.0), r"amplitude_m = -0\.001 \[m\]: must not be negative"),
    (lambda: Sine(float("nan"), 1.0), r"amplitude_m = nan \[m\]: must be finite"),
    (lambda: Sine(0.001, 0.0), r"frequency_hz = 0\.0 \[Hz\]: must be positive"),
    (lambda: Sine(0.001, 1.0, axis="w"), r"axis = 'w': must be one of x, y, z"),
    (lambda: Sine(0.001, 1.0, weights=(1, 1, 1, 1)), r"need pattern = 'custom'"),
    (lambda: Sine.per_mount([0.001, -0.001, 0, 0], [0] * 4, 1.0), r"amplitudes\[1\] = -0\.001"),
    (lambda: Chirp(0.001, 1.0, 2.0, 0.0), r"duration_s = 0\.0 \[s\]: must be positive"),
    (lambda: Chirp(0.001, 1.0, 2.0, 5.0, pattern="custom"), r"pattern = 'custom': must be one"),
    (lambda: Bump(0.04, -0.6, 8.0), r"length_m = -0\.6 \[m\]: must be positive"),
    (lambda: Bump(0.04, 0.6, 8.0, shape="square"), r"shape = 'square'"),
    (lambda: RoadExcitation("Z"), r"road_class = 'Z': must be one of A, B"),
    (
        lambda: RoadExcitation(track_correlation=1.2),
        r"track_correlation = 1\.2 \[-\]: must be <= 1",
    ),
    (lambda: RoadExcitation(seed=-1), r"seed = -1: expected a non-negative integer"),
    (
        lambda: RoadExcitation(chassis_damping=0.0),
        r"chassis_damping = 0\.0 \[-\]: must be positive",
    ),
    (lambda: iso8608_profile("C", 0.2, 0.1), r"fewer than 4 samples"),
    (lambda: iso8608_profile("C", 100.0, 0.0), r"dx_m = 0\.0 \[m\]: must be positive"),
    (lambda: iso8608_profile("C", 1000.0, 50.0), r"below the ISO 8608 long-wave end"),
    (lambda: Sine(0.001, 1.0).sample([0.0, np.nan]), r"t: times \[s\] must be finite"),
]


@pytest.mark.parametrize(("make", "match"), INVALID_CONSTRUCTORS)
def test_invalid_constructor_arguments_are_rejected(make, match):
    with pytest.raises(ParameterError, match=match):
        make()


# The required arguments of each kind, as constructor fields and as spec keys.
REQUIRED = {
    "sine": ({"amplitude_m": 0.005, "frequency_hz": 1.0}, {"amplitude": "0.005", "frequency": "1"}),
    "chirp": (
        {"amplitude_m": 0.005, "f_start_hz": 0.5, "f_end_hz": 5.0, "duration_s": 20.0},
        {"amplitude": "0.005", "f_start": "0.5", "f_end": "5", "duration": "20"},
    ),
    "bump": (
        {"height_m": 0.04, "length_m": 0.6, "speed_m_s": 8.0},
        {"height": "0.04", "length": "0.6", "speed": "8"},
    ),
    "road": ({}, {}),
}

# Every number key: (kind, key, constructor field or None for a unit alias, unit, an
# out-of-range value or None when any finite number is allowed, the rule it breaks).
NUMBER_KEYS = [
    ("sine", "amplitude", "amplitude_m", "m", -0.001, "must not be negative"),
    ("sine", "frequency", "frequency_hz", "Hz", 0.0, "must be positive"),
    ("sine", "phase", "phase_rad", "rad", None, None),
    ("sine", "ramp", "ramp_s", "s", -1.0, "must not be negative"),
    ("chirp", "amplitude", "amplitude_m", "m", -0.002, "must not be negative"),
    ("chirp", "f_start", "f_start_hz", "Hz", 0.0, "must be positive"),
    ("chirp", "f_end", "f_end_hz", "Hz", -5.0, "must be positive"),
    ("chirp", "duration", "duration_s", "s", 0.0, "must be positive"),
    ("chirp", "ramp", "ramp_s", "s", -0.5, "must not be negative"),
    ("bump", "height", "height_m", "m", None, None),
    ("bump", "length", "length_m", "m", 0.0, "must be positive"),
    ("bump", "speed", "speed_m_s", "m/s", -8.0, "must be positive"),
    ("bump", "speed_kmh", None, "km/h", 0.0, "must be positive"),
    ("bump", "start", "start_s", "s", -0.1, "must not be negative"),
    ("road", "speed", "speed_m_s", "m/s", 0.0, "must be positive"),
    ("road", "speed_kmh", None, "km/h", -60.0, "must be positive"),
    ("road", "length", "length_m", "m", -100.0, "must be positive"),
    ("road", "track", "track_m", "m", -1.0, "must not be negative"),
    ("road", "correlation", "track_correlation", "-", 1.5, "must be <= 1"),
    ("road", "correlation", "track_correlation", "-", -0.1, "must be >= 0"),
    ("road", "chassis_hz", "chassis_hz", "Hz", 0.0, "must be positive"),
    ("road", "chassis_damping", "chassis_damping", "-", 0.0, "must be positive"),
    ("road", "ramp", "ramp_s", "s", -1.0, "must not be negative"),
    ("road", "dx", "dx_m", "m", 0.0, "must be positive"),
    ("road", "waviness", "waviness", "-", -2.0, "must be positive"),
]
# The other keys: (kind, key, field, spec value, constructor value, the message after
# "NAME = " for the spec and for the constructor).
OTHER_KEYS = [
    (
        "sine",
        "weights",
        "weights",
        "1/2/3",
        (1, 2, 3),
        "'1/2/3': expected 4 numbers [-]",
        "(1, 2, 3): expected 4 numbers [-], got 3",
    ),
    (
        "sine",
        "phases",
        "phases",
        "0/1/2",
        (0, 1, 2),
        "'0/1/2': expected 4 numbers [rad]",
        "(0, 1, 2): expected 4 numbers [rad], got 3",
    ),
    (
        "road",
        "seed",
        "seed",
        "1.5",
        1.5,
        "'1.5': expected a non-negative integer [-]",
        "1.5: expected a non-negative integer [-]",
    ),
    (
        "road",
        "seed",
        "seed",
        "-1",
        -1,
        "'-1': expected a non-negative integer [-]",
        "-1: expected a non-negative integer [-]",
    ),
    *(
        (
            kind,
            "truck",
            "truck",
            "8x8",
            "8x8",
            "'8x8': expected a built-in truck (6x4, 4x2, filter), none, or a truck file FILE.toml",
            "'8x8': expected a built-in truck (6x4, 4x2, filter), none, or a truck file FILE.toml",
        )
        for kind in ("bump", "road")
    ),
    *(
        (
            kind,
            key,
            field,
            bad,
            bad,
            f"{bad!r}: must be one of {choices}",
            f"{bad!r}: must be one of {choices}",
        )
        for kind, key, field, bad, choices in [
            ("sine", "pattern", "pattern", "twist", "heave, torsion, bending, warp, custom"),
            ("sine", "axis", "axis", "w", "x, y, z"),
            ("chirp", "law", "law", "exp", "linear, log"),
            ("chirp", "pattern", "pattern", "custom", "heave, torsion, bending, warp"),
            ("chirp", "axis", "axis", "v", "x, y, z"),
            ("bump", "side", "side", "top", "both, left, right"),
            ("bump", "shape", "shape", "square", "cosine, half_sine"),
            ("road", "class", "road_class", "Z", "A, B, C, D, E, F, G, H"),
        ]
    ),
]


def _bad_number_cases():
    for kind, key, field, unit, value, rule in NUMBER_KEYS:
        for_both = f"'abc': expected a number [{unit}]"
        yield kind, key, field, "abc", "abc", for_both, for_both
        for_both = f"inf [{unit}]: must be finite"
        yield kind, key, field, "inf", float("inf"), for_both, for_both
        if value is not None:
            for_both = f"{value!r} [{unit}]: {rule}"
            yield kind, key, field, repr(value), value, for_both, for_both


BAD_VALUES = [*_bad_number_cases(), *OTHER_KEYS]


def test_the_bad_value_tables_cover_every_spec_key():
    """Each key declared on a field (and each unit alias) has rows below, naming the right
    field: the metadata-driven checks are exercised on every parameter."""
    declared = {
        (kind, key): k.field for kind, cls in KINDS.items() for key, k in spec_keys(cls).items()
    }
    covered = {(kind, key) for kind, key, *_ in BAD_VALUES}
    assert covered == set(declared)
    for kind, key, field, *_ in BAD_VALUES:
        assert field is None or declared[kind, key] == field, (kind, key)


@pytest.mark.parametrize(
    ("kind", "key", "field", "raw", "value", "spec_message", "message"),
    BAD_VALUES,
    ids=[f"{r[0]}.{r[1]}={r[3]}" for r in BAD_VALUES],
)
def test_every_field_rejects_a_bad_value_naming_key_value_and_unit(
    kind, key, field, raw, value, spec_message, message
):
    """Through ``parse_excitation`` the message names ``KIND.KEY``, the value and the unit;
    through the constructor the field, the value and the unit (the same checks)."""
    fields, keys = REQUIRED[kind]
    keys = {k: v for k, v in keys.items() if k != key and (k, key) != ("speed", "speed_kmh")}
    spec = f"{kind}:" + ",".join(f"{k}={v}" for k, v in {**keys, key: raw}.items())
    with pytest.raises(ParameterError, match=re.escape(f"{kind}.{key} = {spec_message}")):
        parse_excitation(spec)
    if field is None:
        return  # a unit alias exists in specs only
    kwargs = {**fields, field: value}
    if field == "weights":
        kwargs["pattern"] = "custom"
    with pytest.raises(ParameterError, match=re.escape(f"{field} = {message}")):
        KINDS[kind](**kwargs)


@pytest.mark.parametrize(("key", "unit"), [("weights", "-"), ("phases", "rad")])
def test_every_mount_value_of_a_vector_is_checked(key, unit):
    weights = "" if key == "weights" else ",weights=1/1/1/1"
    spec = f"sine:amplitude=0.005,frequency=1,pattern=custom{weights},{key}=1/x/0/1"
    with pytest.raises(
        ParameterError, match=re.escape(f"sine.{key}[1] = 'x': expected a number [{unit}]")
    ):
        parse_excitation(spec)
    kwargs = {"pattern": "custom", "weights": (1, 1, 1, 1), key: (1, float("nan"), 0, 1)}
    with pytest.raises(ParameterError, match=re.escape(f"{key}[1] = nan [{unit}]: must be finite")):
        Sine(0.005, 1.0, **kwargs)


def test_duration_hints():
    assert Sine(0.001, 1.0).duration_hint is None
    assert Chirp(0.001, 1.0, 2.0, 17.0).duration_hint == 17.0
    assert Bump(0.04, 0.6, 8.0, start_s=0.5).duration_hint == pytest.approx(0.5 + 3.6 / 8 + 3)
    assert RoadExcitation().duration_hint is None


@pytest.mark.parametrize(
    "exc",
    [
        Sine(amplitude_m=0.004, frequency_hz=0.9, pattern="torsion", ramp_s=0.5),
        Sine(amplitude_m=0.004, frequency_hz=0.9, pattern="heave", axis="y"),
        Chirp(amplitude_m=0.003, f_start_hz=0.5, f_end_hz=3.0, duration_s=4.0, law="log"),
        Bump(height_m=0.03, length_m=0.5, speed_m_s=8.0),
        RoadExcitation("C", 60 / 3.6, seed=2),
    ],
    ids=["sine", "sine-y", "sweep", "bump", "road"],
)
def test_model_inputs_equal_the_sampled_motion(exc):
    """The engine's fast path (n, 24) is the sampled (n, 4, 3) motion, flattened, to
    round-off (the sine and sweep path is one matrix product, whose summation order is
    the BLAS kernel's: 1e-18 m is 1e-15 of the 1 mm amplitudes)."""
    t = np.linspace(0.0, 3.0, 301)
    motion = exc.sample(t, CabParams.default())
    expected = np.hstack([motion.displacement.reshape(301, 12), motion.velocity.reshape(301, 12)])
    np.testing.assert_allclose(exc.inputs(t, CabParams.default()), expected, rtol=1e-15, atol=1e-18)


@pytest.mark.parametrize("name", list(EXCITATIONS))
def test_fixed_for_the_horizon_sampling_in_pieces_equals_sampling_at_once(name):
    """The engine samples ``for_horizon(T)`` in pieces: every piece must equal the
    whole-horizon sample, so a simulation sees one excitation (to 1e-18 m: the sine and
    sweep product may round differently on pieces of other sizes, nothing more)."""
    t_end = 4.0
    t = np.linspace(0.0, t_end, 4001)
    whole = EXCITATIONS[name].inputs(t, P)
    fixed = EXCITATIONS[name].for_horizon(t_end, P)
    pieces = np.vstack([fixed.inputs(piece, P) for piece in np.array_split(t, 7)])
    np.testing.assert_allclose(pieces, whole, rtol=0, atol=1e-18)


def test_a_road_fixed_for_a_long_horizon_is_one_road():
    """Past 1 km of trip the default road length follows the span sampled (documented);
    ``for_horizon`` pins the length the whole horizon picks, so its first second equals
    the whole horizon's first second -- while sampling that second alone differs."""
    road = RoadExcitation("C", speed_m_s=30.0, seed=5)
    t = np.linspace(0.0, 60.0, 6001)  # 1.8 km
    whole = road.inputs(t, P)
    fixed = road.for_horizon(60.0, P)
    assert fixed.length_m == 2000.0 and road.for_horizon(10.0, P).length_m == 1000.0
    np.testing.assert_array_equal(fixed.inputs(t[:101], P), whole[:101])
    assert np.abs(road.inputs(t[:101], P) - whole[:101]).max() > 1e-3
    assert fixed.for_horizon(600.0, P) is fixed  # a set length stays


@pytest.mark.parametrize(
    "name", ["sine per mount", "sweep log down ramp", "bump cosine", "road chassis"]
)
def test_inputs_into_a_given_array(name):
    """``inputs(t, params, out=a)`` fills and returns ``a`` (stale contents overwritten)
    with the values a fresh call returns; a wrong array is refused naming the field."""
    exc = EXCITATIONS[name]
    t = np.linspace(0.0, 2.0, 501)
    buffer = np.full((501, 24), np.nan)
    got = exc.inputs(t, P, out=buffer)
    assert got is buffer
    np.testing.assert_array_equal(got, exc.inputs(t, P))
    for bad in (np.empty((500, 24)), np.empty((501, 24), dtype=np.float32), np.empty((24, 501)).T):
        with pytest.raises(ParameterError, match="out: expected a writeable C-contiguous"):
            exc.inputs(t, P, out=bad)


def test_the_older_kind_name_sweep_reads_as_a_chirp():
    """``sweep:`` was the chirp's spec kind before it was named ``chirp``: old specs still
    parse, to the same excitation."""
    spec = "amplitude=0.004,f_start=0.5,f_end=5,duration=20,law=log"
    assert parse_excitation(f"sweep:{spec}") == parse_excitation(f"chirp:{spec}")
    assert parse_excitation(f"sweep:{spec}").to_spec().startswith("chirp:")


def test_chassis_transfer_over_the_whole_float_range_warns_nothing():
    """From 1e-300 to 1e307 Hz: no warning (errors here), static following (H = 1) at the
    bottom and the damper's roll-off ``2 zeta w_n / s`` at the top (1e-12 relative)."""
    f = np.geomspace(1e-300, 1e307, 200)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        h = chassis_transfer(f, 1.8, 0.25)
    assert np.isfinite(h).all()
    assert h[0] == pytest.approx(1.0, rel=1e-12)
    s = 2j * np.pi * f[-1]
    assert h[-1] == pytest.approx(2 * 0.25 * 2 * np.pi * 1.8 / s, rel=1e-12)
