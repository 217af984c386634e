"""The truck chassis model: closed forms (quarter car, wheelbase filter), the earlier filter
reproduced, the modal frame against a beam on the same suspension, python-control as a
second opinion, the road and bump through the truck, and Table 1's sources."""

from __future__ import annotations

import dataclasses

import control
import numpy as np
import pytest
from scipy import linalg

from cabctl import CabParams, ParameterError
from cabctl.cab.truck import SIDES, Axle, TruckParams
from cabctl.excitation import Bump, RoadExcitation, chassis_transfer, parse_excitation
from cabctl.excitation.chassis import (
    chassis_matrices,
    chassis_matrices_at,
    chassis_response,
    mount_profiles,
    track_transfer,
    truck_of,
    truck_text,
)
from cabctl.excitation.road import track_weights
from cabctl.linear.chassis import (
    chassis_modes,
    chassis_state_space,
    road_input_names,
    road_transmissibility,
)
from cabctl.linear.ratios import adverse_ratios, chassis_sources

P = CabParams.default()
TRUCK = TruckParams.default()


# ------------------------------------------------------------- the earlier filter, exactly
@pytest.mark.parametrize(("hz", "zeta", "track"), [(1.8, 0.25, 2.0), (2.3, 0.4, 1.7)])
def test_one_axle_truck_reproduces_the_filter_to_1e_12(hz, zeta, track):
    """The one-axle stand-in (rigid tyres, roll inertia m (b/2)^2) against
    :func:`chassis_transfer` with the frame rigid between the tracks, and the road through
    it against today's road: both to 1e-12 of the largest value (round-off of a 2x2 solve
    and of the FFTs)."""
    truck = TruckParams.filter(hz, zeta, track)
    f = np.linspace(0.0, 60.0, 301)
    h = chassis_response(chassis_matrices(truck, P), f)  # (f, 4, 2)
    expected = chassis_transfer(f, hz, zeta)[:, None, None] * track_weights(
        P.positions[:, 1], track
    )
    assert np.abs(h - expected).max() <= 1e-12 * np.abs(expected).max()
    t = np.linspace(0.0, 20.0, 4001)
    old = RoadExcitation("D", seed=5, chassis_hz=hz, chassis_damping=zeta, track_m=track).sample(
        t, P
    )
    new = RoadExcitation("D", seed=5, track_m=track, truck=truck, ramp_s=0.0).sample(t, P)
    for a, b in ((old.displacement, new.displacement), (old.velocity, new.velocity)):
        assert np.abs(a - b).max() <= 1e-12 * np.abs(a).max()


# ----------------------------------------------------------------------- quarter car
def _quarter_car(damping: float = 0.0, tyre_damping: float = 0.0) -> TruckParams:
    """One elastic-tyre axle whose roll inertia m (s/2)^2 makes each side a quarter car of
    sprung mass m / 2 and unsprung mass m_axle / 2."""
    axle = Axle(
        name="axle",
        x=0.0,
        mass=800.0,
        tyre_stiffness=9e5,
        tyre_damping=tyre_damping,
        suspension_stiffness=2e5,
        suspension_damping=damping,
        track=1.0,
        spring_track=1.0,
    )
    m = 8000.0
    return TruckParams((axle,), m, m * 0.25, m, 0.0, 0.0, name="quarter")


def test_quarter_car_has_its_two_closed_form_frequencies():
    """Undamped 2-DOF quarter car ``m_s m_u w^4 - (m_s (k + k_t) + m_u k) w^2 + k k_t = 0``
    (sprung 4000 kg, unsprung 400 kg per side): the bounce and hop frequencies to 1e-10
    (the eigenvalues of a well-conditioned 6x6 matrix)."""
    ms, mu, k, kt = 4000.0, 400.0, 2e5, 9e5
    roots = np.roots([ms * mu, -(ms * (k + kt) + mu * k), k * kt])
    expected = np.sort(np.sqrt(roots)) / (2 * np.pi)
    modes = chassis_modes(_quarter_car(), P)
    got = sorted({round(m.natural_frequency_hz, 12) for m in modes})
    assert got == pytest.approx(expected, rel=1e-10)
    assert {m.motion for m in modes} == {"bounce", "roll", "hop_axle", "tramp_axle"}


def test_quarter_car_transmissibility_matches_its_closed_form():
    """``Z_s / R = K k_t / ((K - m_s w^2)(K + k_t - m_u w^2) - K^2)``, ``K = k + j w c``, for
    both tracks in phase (no roll), to 1e-10 of the peak."""
    ms, mu, k, kt, c = 4000.0, 400.0, 2e5, 9e5, 8e3
    tr = road_transmissibility(_quarter_car(damping=c), P, f_min_hz=0.1, f_max_hz=40, n=400)
    w = 2 * np.pi * tr.frequency_hz
    K = k + 1j * w * c
    expected = K * kt / ((K - ms * w**2) * (K + kt - mu * w**2) - K**2)
    for row in tr.response["in_phase"]:
        assert np.abs(row - expected).max() <= 1e-10 * np.abs(expected).max()


# ------------------------------------------------------------------ wheelbase filter
def _symmetric_truck(wheelbase: float = 4.0) -> TruckParams:
    axle = TRUCK.axles[0]
    axles = (
        dataclasses.replace(axle, name="front", roll_stiffness=0.0),
        dataclasses.replace(axle, name="rear", x=-wheelbase, roll_stiffness=0.0),
    )
    return TruckParams(axles, 12e3, 8e3, 40e3, -0.5 * wheelbase, -0.5 * wheelbase, name="symmetric")


def test_wheelbase_filter_cancels_pitch_and_heave_at_whole_and_half_wavelengths():
    """A truck symmetric about its centre of mass, the cab's mounts symmetric about it
    (``CabParams.symmetric``), at 60 km/h: where the wheelbase is a whole number of
    wavelengths (``f = k v / W``) both axles meet the same phase and the frame does not
    pitch (front minus rear mount heights vanish); at an odd number of half wavelengths
    (``f = (k + 1/2) v / W``) the axles meet opposite phases and the frame does not heave
    (front plus rear vanish). Zero to 1e-12 of the response near there (round-off)."""
    truck, cab, v = _symmetric_truck(), CabParams.symmetric(), 60 / 3.6
    ch = chassis_matrices(truck, cab)
    for k in (1, 2, 3):
        for f, combine in ((k * v / 4.0, np.subtract), ((k - 0.5) * v / 4.0, np.add)):
            h = chassis_response(ch, [f])[0]  # (4, w)
            phase = np.exp(2j * np.pi * f * ch.wheel_x / v)
            z = h @ phase  # in-phase tracks
            scale = np.abs(h).sum()
            assert abs(combine(z[0], z[2])) <= 1e-12 * scale
            assert abs(combine(z[1], z[3])) <= 1e-12 * scale
            assert abs(z[0]) > 1e-3 * scale  # the other motion is there
    tr = road_transmissibility(truck, cab, v, f_min_hz=1.0, f_max_hz=20.0, n=4000)
    pitch = np.abs(tr.response["in_phase"][0] - tr.response["in_phase"][2])
    i = np.argmin(np.abs(tr.frequency_hz - v / 4.0))
    assert pitch[i] < 0.02 * pitch.max()


# ------------------------------------------------------------------------ torsion mode
@pytest.mark.parametrize("truck", [TruckParams.default(), TruckParams.two_axle()])
def test_torsion_mode_moves_the_frame_points_in_antiphase_across_the_track(truck):
    """The coupled torsion mode: the left and right frame points of each mount pair move in
    antiphase, equal in size (the truck and the cab are mirror-symmetric; to 1e-9 of the
    mode's largest mount motion), and the torsion coordinate holds most of its energy."""
    mode = chassis_modes(truck, P).by_motion("torsion")
    ch = chassis_matrices(truck, P)
    phi = np.array([mode.shape[c] for c in ch.coordinates])
    z = ch.mount_map @ phi
    scale = np.abs(z).max()
    assert abs(z[0] + z[1]) <= 1e-9 * scale and abs(z[2] + z[3]) <= 1e-9 * scale
    assert abs(z[0]) > 0.1 * scale and abs(z[2]) > 0.1 * scale
    assert mode.energy_fractions["mode_torsion"] > 0.9


# ------------------------------------------------- the modal frame against a beam model
def _beam_truck(truck: TruckParams, n_elements: int = 172):
    """An independent model of the default truck: its frame a uniform beam of cubic
    bending elements (vertical deflection and slope per node) and linear torsion elements
    (twist per node), with the frame's mass, roll inertia and the free frame's bending and
    torsion frequencies, on the same axles. Returns ``(K, M, mount_rows)``: undamped
    stiffness and mass, and the vertical displacement of each cab-mount frame point per
    coordinate."""
    front, length = 1.4, 8.6
    mu = truck.frame_mass / length
    iota = truck.frame_roll_inertia / length
    bend, tors = truck.modes[1], truck.modes[0]
    EI = mu * length**4 * (2 * np.pi * bend.frequency_hz) ** 2 / 4.730040745**4
    GJ = iota * (2 * np.pi * tors.frequency_hz * length / np.pi) ** 2
    h = length / n_elements
    nodes = n_elements + 1
    nb = 2 * nodes  # w, w' per node
    n_wheels = 2 * len(truck.axles)
    n = nb + nodes + n_wheels
    K, M = np.zeros((n, n)), np.zeros((n, n))
    ke = (
        EI
        / h**3
        * np.array(
            [
                [12, 6 * h, -12, 6 * h],
                [6 * h, 4 * h * h, -6 * h, 2 * h * h],
                [-12, -6 * h, 12, -6 * h],
                [6 * h, 2 * h * h, -6 * h, 4 * h * h],
            ]
        )
    )
    me = (
        mu
        * h
        / 420
        * np.array(
            [
                [156, 22 * h, 54, -13 * h],
                [22 * h, 4 * h * h, 13 * h, -3 * h * h],
                [54, 13 * h, 156, -22 * h],
                [-13 * h, -3 * h * h, -22 * h, 4 * h * h],
            ]
        )
    )
    for e in range(n_elements):
        i = slice(2 * e, 2 * e + 4)
        K[i, i] += ke
        M[i, i] += me
        j = slice(nb + e, nb + e + 2)
        K[j, j] += GJ / h * np.array([[1, -1], [-1, 1]])
        M[j, j] += iota * h / 6 * np.array([[2, 1], [1, 2]])

    def point(x, y):
        """Vertical displacement at (x, y) per coordinate: Hermite interpolation of w,
        linear of the twist."""
        s = front - x
        e = min(int(s / h), n_elements - 1)
        u = s / h - e
        row = np.zeros(n)
        # Hermite shape functions in the beam's own coordinate s (w' = dw/ds)
        row[2 * e : 2 * e + 4] = [
            1 - 3 * u**2 + 2 * u**3,
            h * (u - 2 * u**2 + u**3),
            3 * u**2 - 2 * u**3,
            h * (-(u**2) + u**3),
        ]
        row[nb + e] = y * (1 - u)
        row[nb + e + 1] = y * u
        return row

    for a, axle in enumerate(truck.axles):
        defl = []
        for s, _ in enumerate(SIDES):
            y = (0.5 if s == 0 else -0.5) * axle.spring_track
            wheel = np.zeros(n)
            wheel[nb + nodes + 2 * a + s] = 1.0
            M[nb + nodes + 2 * a + s, nb + nodes + 2 * a + s] = 0.5 * axle.mass
            K += axle.tyre_stiffness * np.outer(wheel, wheel)
            d = point(axle.x, y) - wheel
            K += axle.suspension_stiffness * np.outer(d, d)
            defl.append(d)
        r = (defl[0] - defl[1]) / axle.spring_track
        K += axle.roll_stiffness * np.outer(r, r)
    mounts = np.array([point(x, y) for x, y in truck.mount_points(P)])
    return K, M, mounts


def _beam_mode(K, M, mounts, target_hz):
    w2, vectors = linalg.eigh(K, M)
    f = np.sqrt(np.abs(w2)) / (2 * np.pi)
    i = int(np.argmin(np.abs(f - target_hz)))
    return f[i], mounts @ vectors[:, i]


def test_modal_frame_matches_a_beam_on_the_same_suspension():
    """The coupled modes of the default truck (rigid frame + first torsion + first bending,
    undamped) against the same truck with its frame a 172-element beam (every frame mode
    kept): frequency within 0.5 % (torsion, bending) and 1 % (bounce, pitch, roll), and the
    mode's motion at the four cab-mount frame points with a modal assurance criterion above
    0.9999. What differs is the modal truncation (the beam's higher modes couple in through
    the suspension): measured 0.03 % for torsion, 4e-4 % for bending, 0.2 / 0.09 / 0.66 %
    for bounce / pitch / roll; MAC 1 - 5e-9, 1 - 1.5e-7 and above 1 - 2e-5."""
    undamped = dataclasses.replace(
        TRUCK,
        axles=tuple(
            dataclasses.replace(a, tyre_damping=0.0, suspension_damping=0.0) for a in TRUCK.axles
        ),
        modes=tuple(dataclasses.replace(m, damping_ratio=1e-4) for m in TRUCK.modes),
    )
    modes = chassis_modes(undamped, P)
    ch = chassis_matrices(undamped, P)
    K, M, mounts = _beam_truck(undamped)
    for name, rel in (
        ("torsion", 0.005),
        ("bending", 0.005),
        ("bounce", 0.01),
        ("pitch", 0.01),
        ("roll", 0.01),
    ):
        mode = modes.by_motion(name)
        phi = np.array([mode.shape[c] for c in ch.coordinates]).real
        z_modal = ch.mount_map @ phi
        f_beam, z_beam = _beam_mode(K, M, mounts, mode.natural_frequency_hz)
        assert mode.natural_frequency_hz == pytest.approx(f_beam, rel=rel), name
        mac = (z_modal @ z_beam) ** 2 / ((z_modal @ z_modal) * (z_beam @ z_beam))
        assert mac > 0.9999, name


# ------------------------------------------------------------------ default truck modes
#: Bands of loaded heavy trucks' chassis modes [Hz] (docs/truck-chassis.md, Sources); the
#: bounce's upper end is the published 2.0 Hz of Directive 96/53/EC, Annex II.
MODE_BANDS_HZ = {
    "bounce": (1.5, 2.0),
    "pitch": (1.5, 3.0),
    "roll": (1.0, 2.0),
    "hop": (8.0, 12.0),
    "tramp": (8.0, 12.0),
    "torsion": (3.0, 8.0),
    "bending": (6.0, 12.0),
}


@pytest.mark.parametrize("truck", [TruckParams.default(), TruckParams.two_axle()])
def test_default_trucks_modes_lie_in_their_bands(truck):
    modes = chassis_modes(truck, P)
    assert len(modes) == 3 + 2 + 2 * len(truck.axles)
    for mode in modes:
        low, high = MODE_BANDS_HZ[mode.motion.split("_")[0]]
        assert low <= mode.natural_frequency_hz <= high, mode.motion


# ---------------------------------------------------------- python-control, second opinion
def test_state_space_has_named_signals_and_the_exact_frequency_response():
    """python-control evaluates the state space at ``j w``: frame heights and velocities
    equal :func:`chassis_response` and ``j w`` times it, to 1e-10 of the largest value
    (round-off of a 22-state solve)."""
    ss = chassis_state_space(TRUCK, P)
    assert ss.input_labels == road_input_names(TRUCK)
    assert ss.output_labels[:4] == [
        f"frame_z_{m}" for m in ("front_left", "front_right", "rear_left", "rear_right")
    ]
    assert ss.output_labels[4] == "frame_vz_front_left"
    f = np.array([0.3, 1.5, 5.2, 9.7, 25.0])
    H = ss(2j * np.pi * f)  # (outputs, inputs, f)
    h = chassis_response(chassis_matrices(TRUCK, P), f)
    scale = np.abs(h).max()
    assert np.abs(H[:4].transpose(2, 0, 1) - h).max() <= 1e-10 * scale
    vel = 2j * np.pi * f[:, None, None] * h
    assert np.abs(H[4:].transpose(2, 0, 1) - vel).max() <= 1e-10 * np.abs(vel).max()
    poles = np.sort_complex(control.poles(ss))
    assert np.all(poles.real < 0)


def test_periodic_road_through_the_truck_is_the_steady_state_of_a_time_simulation():
    """Two harmonics per track through :func:`mount_profiles` (exact per harmonic) against
    python-control's ``forced_response`` of the state space driven by the wheel inputs for
    90 s (the slowest mode decays at 0.7 /s: transient e^-60), compared over the last 10 s.
    ``forced_response`` holds the input linear between 0.5 ms samples: error ~ (w dt)^2 / 12
    of the fastest 3 Hz harmonic, 1e-6; tolerance 1e-4 of the largest value."""
    L, N, v = 200.0, 4000, 10.0
    x = np.arange(N) * (L / N)

    def left(s):
        return 0.01 * np.cos(2 * np.pi * s / 25.0) + 0.004 * np.sin(2 * np.pi * s / (L / 60) + 0.3)

    def right(s):
        return 0.01 * np.cos(2 * np.pi * s / 25.0 + 1.0) + 0.003 * np.cos(2 * np.pi * s / 10.0)

    ch = chassis_matrices(TRUCK, P)
    points = tuple(map(tuple, TRUCK.mount_points(P)))
    height, slope = mount_profiles(TRUCK, points, np.column_stack([left(x), right(x)]), L / N, v)
    t = np.arange(0.0, 90.0, 5e-4)
    p_front = TRUCK.wheelbase + v * t
    u = np.array(
        [
            (left if side == 0 else right)(p_front + xw)
            for xw, side in zip(ch.wheel_x, ch.wheel_side, strict=True)
        ]
    )
    resp = control.forced_response(chassis_state_space(TRUCK, P), t, u)
    last = t > 80.0
    grid = np.mod(p_front[last], L) / (L / N)
    i = np.round(grid).astype(int) % N
    on_grid = np.abs(grid - np.round(grid)) < 1e-6
    expected = height[i[on_grid]]
    got = resp.outputs[:4, last][:, on_grid].T
    assert on_grid.sum() > 100
    assert np.abs(got - expected).max() <= 1e-4 * np.abs(expected).max()
    got_v = resp.outputs[4:, last][:, on_grid].T
    assert np.abs(got_v - v * slope[i[on_grid]]).max() <= 1e-4 * np.abs(v * slope).max()


# ------------------------------------------------------------- the road and bump, truck
def test_road_through_the_truck_delays_the_rear_axles():
    """A road whose right track is the left one (track 0): the frame at the mounts equals
    the per-harmonic sum over the wheels with each axle's phase, checked at the grid
    points against a direct sum of :func:`chassis_response` over the FFT harmonics (1e-10);
    and the spec names the truck and reads back."""
    road = RoadExcitation("C", seed=2, length_m=100.0, track_m=0.0, truck=TRUCK, ramp_s=0.0)
    dx, v = road.dx_m, road.speed_m_s
    t = np.arange(0, 40) * dx / v
    m = road.sample(t, P)
    h = road.profiles()[0].height
    spec = np.fft.rfft(h)
    n = np.arange(spec.size) / 100.0
    ch = chassis_matrices(TRUCK, P)
    H = chassis_response(ch, v * n)  # (k, 4, w)
    Z = np.einsum("kiw,kw->ki", H, spec[:, None] * np.exp(2j * np.pi * n[:, None] * ch.wheel_x))
    Z[-1] = 0.0
    z = np.fft.irfft(Z, n=h.size, axis=0)
    i = np.round((TRUCK.wheelbase + v * t) / dx).astype(int) % h.size
    assert np.abs(m.displacement[:, :, 2] - z[i]).max() <= 1e-10 * np.abs(z).max()
    assert parse_excitation(road.to_spec()) == road
    assert "truck=6x4" in road.to_spec()
    assert road.describe()["truck"] == "6x4"


@pytest.mark.parametrize("truck", [TRUCK, TruckParams.two_axle(), TruckParams.filter()])
def test_track_transfer_is_the_phased_sum_of_the_solved_response(truck, monkeypatch):
    """The modal, blocked :func:`track_transfer` against the wheel-by-wheel sum of
    :func:`chassis_response` (a linear solve per frequency) with each axle's phase
    ``exp(j 2 pi n x_axle)`` (none with one axle), over blocks of 7 harmonics and a short last
    one, their products 3 harmonics at a time: to 1e-12 of the largest value (round-off of
    the eigenvectors and the solves)."""
    from cabctl.excitation import chassis as chassis_module

    monkeypatch.setattr(chassis_module, "_CHUNK", 7)
    ch = chassis_matrices(truck, P)
    columns = 4 * 2 * len(truck.axles)
    monkeypatch.setattr(chassis_module, "_PRODUCT_SIZE", 3 * ch.state_matrix().shape[0] * columns)
    n, v = np.linspace(0.0, 4.0, 31), 70 / 3.6
    H = chassis_response(ch, v * n)  # (k, 4, wheels)
    phase = np.exp(2j * np.pi * n[:, None, None] * ch.wheel_x) if len(truck.axles) > 1 else 1.0
    expected = np.stack(
        [(H * phase)[:, :, ch.wheel_side == side].sum(axis=2) for side in range(2)], axis=-1
    )
    got = track_transfer(truck, ch, n, v)
    assert got.shape == (n.size, 4, 2)
    assert np.abs(got - expected).max() <= 1e-12 * np.abs(expected).max()


def test_road_ramp_starts_the_frame_at_rest_and_is_exact_after():
    road = RoadExcitation("C", seed=1, truck="4x2", ramp_s=2.0)
    steady = dataclasses.replace(road, ramp_s=0.0)
    t = np.linspace(0.0, 5.0, 2001)
    a, b = road.sample(t, P), steady.sample(t, P)
    assert np.all(a.displacement[0] == 0.0) and np.all(a.velocity[0] == 0.0)
    after = t >= 2.0
    assert np.array_equal(a.displacement[after], b.displacement[after])
    assert np.abs(b.displacement[0]).max() > 1e-3  # the unramped road starts displaced


def test_a_road_through_a_truck_ramps_in_by_default_and_the_filter_road_does_not():
    assert RoadExcitation(truck="6x4").ramp_length_s == 2.0
    assert RoadExcitation().ramp_length_s == 0.0
    assert RoadExcitation(truck="6x4", ramp_s=0.5).ramp_length_s == 0.5


@pytest.mark.parametrize("truck", ["6x4", "4x2"])
def test_no_start_jolt_the_first_second_stroke_is_bounded_by_the_steady_ones(truck):
    """A class C road at 60 km/h through the truck, 12 s, three seeds: the largest mount
    stroke of the first second is below the largest of the steady part (after the 2 s
    ramp and a second of settling); measured 4-11 mm against 46-55 mm over 30 s. Without
    the ramp the frame starts up to 28 mm off the cab's design pose (seed 3, 6x4)."""
    import cabctl

    names = [f"stroke_{m}" for m in ("front_left", "front_right", "rear_left", "rear_right")]
    for seed in (1, 2, 3):
        run = cabctl.simulate(P, RoadExcitation("C", seed=seed, truck=truck), t_end=12.0)
        stroke = np.abs(np.column_stack([run.outputs[n] for n in names])).max(axis=1)
        assert stroke[0] < 1e-12  # the cab at its design pose on the frame at rest
        assert stroke[run.t <= 1.0].max() < stroke[run.t >= 3.0].max()
    unramped = RoadExcitation("C", seed=3, truck=truck, ramp_s=0.0).sample([0.0], P)
    assert np.abs(unramped.displacement).max() > 0.01


def test_bump_through_the_truck_arrives_axle_by_axle_and_settles():
    """A bump under the 6x4: nothing before the front axle meets it (0.5 s), the frame at
    rest again long after (below 1 % of the peak 20 s later), and the one-axle truck gives
    the bump passed through its filter at each mount pair's own time."""
    bump = Bump(0.04, 0.6, 8.0, truck=TRUCK)
    t = np.linspace(0.0, 25.0, 25001)
    z = bump.sample(t, P).displacement[:, :, 2]
    peak = np.abs(z).max()
    assert np.abs(z[t < 0.5]).max() < 1e-9 * peak
    assert np.abs(z[t > 20.0]).max() < 1e-2 * peak
    assert parse_excitation(bump.to_spec()) == bump
    filt = Bump(0.04, 0.6, 8.0, truck="filter").sample(t, P).displacement[:, :, 2]
    shift = round((P.positions[:2, 0].mean() - P.positions[2:, 0].mean()) / 8.0 / 1e-3)
    assert filt[: t.size - shift, 0] == pytest.approx(
        filt[shift:, 2], abs=1e-3 * np.abs(filt).max()
    )


def test_truck_spec_values_are_checked():
    assert truck_of("t", "6X4") == TruckParams.default()
    assert truck_of("t", "none") is None
    with pytest.raises(ParameterError, match=r"road\.truck = '8x8': expected a built-in truck"):
        parse_excitation("road:truck=8x8")
    with pytest.raises(ParameterError, match="no spec text"):
        parse_excitation("road:truck=unsaved(x)")
    with pytest.raises(ParameterError, match="expected a TruckParams"):
        RoadExcitation(truck=3.0)
    custom = dataclasses.replace(TRUCK, frame_mass=12e3, name="light")
    assert truck_text(custom) == "unsaved(light)"


def test_truck_file_in_a_spec_reads_back(tmp_path):
    path = tmp_path / "light.toml"
    custom = dataclasses.replace(TRUCK, frame_mass=12e3, name="light")
    custom.save(path)
    road = parse_excitation(f"road:class=B,truck={path}")
    assert road.truck == custom
    assert parse_excitation(road.to_spec()) == road


def test_chassis_matrices_at_given_points_equal_the_cabs():
    points = tuple(map(tuple, TRUCK.mount_points(P)))
    a, b = chassis_matrices(TRUCK, P), chassis_matrices_at(TRUCK, points)
    assert np.array_equal(a.mount_map, b.mount_map)


# ------------------------------------------------------------------------- Table 1
def test_table1_sources_come_from_the_truck():
    """The sources are the chassis modes' natural frequencies under the names of the
    typical set, and at a speed the axles' passing frequencies ``v / spacing``."""
    v = 60 / 3.6
    sources = {s.name: s.frequency_hz for s in chassis_sources(TRUCK, P, v)}
    modes = chassis_modes(TRUCK, P)
    assert sources["sprung_mass_vertical"] == pytest.approx(
        modes.by_motion("bounce").natural_frequency_hz
    )
    assert sources["frame_torsion"] == pytest.approx(
        modes.by_motion("torsion").natural_frequency_hz
    )
    assert sources["frame_bending"] == pytest.approx(
        modes.by_motion("bending").natural_frequency_hz
    )
    assert sources["axle_hop_front"] == pytest.approx(
        modes.by_motion("hop_front").natural_frequency_hz
    )
    assert sources["passing_front_rear1"] == pytest.approx(v / 3.8)
    assert sources["passing_rear1_rear2"] == pytest.approx(v / 1.35)
    result = adverse_ratios(P, truck=TRUCK, speed_m_s=v)
    assert {s.name for s in result.sources} == set(sources)
    assert "frame_torsion" in {s.name for s in adverse_ratios(P).sources}  # the typical set
    assert 5.5 not in {s.frequency_hz for s in result.sources}


def test_road_transmissibility_checks_its_grid_patterns_and_cab_by_name():
    truck = TruckParams.default()
    with pytest.raises(ParameterError, match=r"n = 0.0 \[-\]: must be >= 1"):
        road_transmissibility(truck, P, n=0)
    with pytest.raises(ParameterError, match=r"patterns = \[\]: name at least one of in_phase"):
        road_transmissibility(truck, P, patterns=())
    with pytest.raises(TypeError, match=r"params = None: expected a CabParams"):
        road_transmissibility(truck, None)
    assert list(road_transmissibility(truck, P, patterns="antiphase", n=4).response) == [
        "antiphase"
    ]
