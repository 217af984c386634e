"""Tests of cabctl.cab.springs: the force laws of the mount elastic elements.

Sign convention (module docstring): ``u`` is the axial *extension* [m] (``u > 0`` rebound,
``u < 0`` bump), ``F(u)`` the support force [N], ``F(0) = F0`` the static load share and the
tangent stiffness ``-dF/du`` [N/m].
"""

from __future__ import annotations

import math

import casadi
import numpy as np
import pytest

from cabctl import AirSpring, CubicSpring, EndStop, LinearSpring, ParameterError, TabulatedSpring
from cabctl.cab.springs import (
    SPRING_KINDS,
    STANDARD_ATMOSPHERE,
    hermite_slopes,
    spring_from_mapping,
    spring_to_mapping,
)

#: Static load share used throughout [N]: the default cab's front mount (~3290 N).
F0 = 3290.0

#: Elements with the magnitudes of the default cab (air bellow: the front mount's).
SPRINGS = {
    "linear": LinearSpring(stiffness=20e3),
    "cubic": CubicSpring(stiffness=20e3, cubic=1e8),
    "air": AirSpring(effective_area=95e-4, volume=2.3e-3),
    "air-isothermal": AirSpring(effective_area=95e-4, volume=2.3e-3, polytropic_index=1.0),
    "air-adiabatic": AirSpring(effective_area=95e-4, volume=2.8e-3, polytropic_index=1.4),
}
spring_cases = pytest.mark.parametrize("spring", SPRINGS.values(), ids=SPRINGS.keys())

#: Extensions across the free stroke of the default mounts (+-35 mm) [m].
STROKES = np.linspace(-0.035, 0.035, 15)


def polytropic_force(u, F0, A, V0, n, pa=STANDARD_ATMOSPHERE):
    """Independent closed form: p V^n = const, ``F = A (p - p_a)``, ``V = V0 + A u``."""
    p0 = pa + F0 / A
    return A * (p0 * (V0 / (V0 + A * u)) ** n - pa)


def central_difference(f, u, h):
    """``-dF/du`` by a central difference of step ``h`` [m]."""
    return -(f(u + h) - f(u - h)) / (2 * h)


# --------------------------------------------------------------------------- force laws
@spring_cases
@pytest.mark.parametrize("load", [0.0, 1500.0, F0])
def test_force_at_design_pose_is_the_static_load(spring, load):
    assert spring.force(0.0, load) == pytest.approx(load, rel=1e-14, abs=1e-9)


def test_linear_force_law():
    s = LinearSpring(stiffness=20e3)
    for u in STROKES:
        assert s.force(u, F0) == pytest.approx(F0 - 20e3 * u, rel=1e-14)


def test_cubic_force_law_and_hardening():
    s = CubicSpring(stiffness=20e3, cubic=1e8)
    for u in STROKES:
        assert s.force(u, F0) == pytest.approx(F0 - 20e3 * u - 1e8 * u**3, rel=1e-14)
    # Hardening, symmetric about the design pose: equal extra force either way.
    u = 0.03
    assert F0 - s.force(u, F0) == pytest.approx(s.force(-u, F0) - F0, rel=1e-14)
    assert F0 - s.force(u, F0) > 20e3 * u


def test_cubic_with_zero_hardening_is_linear():
    cubic, linear = CubicSpring(stiffness=20e3, cubic=0.0), LinearSpring(stiffness=20e3)
    np.testing.assert_array_equal(cubic.force(STROKES, F0), linear.force(STROKES, F0))


@pytest.mark.parametrize("spring", [s for s in SPRINGS.values() if s.kind == "air"])
def test_air_force_matches_closed_form_polytropic_pressure(spring):
    A, V0, n = spring.effective_area, spring.volume, spring.polytropic_index
    expected = polytropic_force(STROKES, F0, A, V0, n)
    np.testing.assert_allclose(spring.force(STROKES, F0), expected, rtol=1e-13)
    # and p V^n is the same at every stroke (the polytropic law itself).
    p = spring.force(STROKES, F0) / A + spring.ambient_pressure
    V = V0 + A * STROKES
    np.testing.assert_allclose(p * V**n, spring.static_pressure(F0) * V0**n, rtol=1e-13)


def test_isothermal_air_spring_obeys_boyle():
    s = SPRINGS["air-isothermal"]
    u = -0.02  # 20 mm bump
    V0, V = s.volume, s.volume + s.effective_area * u
    p = s.static_pressure(F0) * V0 / V  # Boyle: p V = p0 V0
    assert s.force(u, F0) == pytest.approx(s.effective_area * (p - STANDARD_ATMOSPHERE), rel=1e-14)


def test_air_static_pressure_and_stroke_to_solid():
    s = SPRINGS["air"]
    assert s.static_pressure(F0) == pytest.approx(101_325.0 + F0 / 95e-4, rel=1e-15)
    assert s.static_pressure(0.0) == s.ambient_pressure
    assert s.stroke_to_solid() == pytest.approx(2.3e-3 / 95e-4, rel=1e-15)


@pytest.mark.parametrize("spring", [s for s in SPRINGS.values() if s.kind == "air"])
def test_air_spring_is_progressive_stiffer_in_bump_than_in_rebound(spring):
    h = 1e-6
    u = 0.035  # the end of the free stroke of the default mounts
    k_bump = central_difference(lambda v: spring.force(v, F0), -u, h)
    k_static = central_difference(lambda v: spring.force(v, F0), 0.0, h)
    k_rebound = central_difference(lambda v: spring.force(v, F0), u, h)
    assert k_bump > k_static > k_rebound > 0
    # Same stroke either way: the bump force rise exceeds the rebound force drop.
    assert spring.force(-u, F0) - F0 > F0 - spring.force(u, F0) > 0
    # Closed form of the tangent stiffness at any stroke, n p A^2 / V.
    A, V0, n = spring.effective_area, spring.volume, spring.polytropic_index
    for v, k in ((-u, k_bump), (u, k_rebound)):
        V = V0 + A * v
        p = spring.static_pressure(F0) * (V0 / V) ** n
        assert k == pytest.approx(n * p * A**2 / V, rel=1e-7)


def test_default_front_bellow_stiffness_range_documented_in_params():
    """CabParams.default() docstring: front bellow 17 / 34 kN/m at +-35 mm (rebound / bump)."""
    s = SPRINGS["air"]
    k = [central_difference(lambda v: s.force(v, F0), u, 1e-6) for u in (0.035, -0.035)]
    assert k[0] == pytest.approx(17e3, rel=0.03)
    assert k[1] == pytest.approx(34e3, rel=0.03)


# ------------------------------------------------------------------- tangent stiffness
# Step and tolerance of the finite differences: the central difference has truncation
# error h^2/6 |F'''| and round-off ~ eps |F| / h. With h = 1e-6 m, F ~ 3e3 N and
# k ~ 2e4 N/m: cubic |F'''| = 6 c3 = 6e8 N/m^3 gives h^2 c3 / k = 5e-9 relative; the air
# bellow |F'''| ~ (n+1)(n+2) (A/V)^2 k ~ 140 k gives 2e-11; round-off 2e-16 * 3e3 / 1e-6
# / 2e4 ~ 3e-11. rtol = 1e-7 is therefore ~20x above the worst truncation error and far
# above round-off, yet far below any modelling error (a wrong factor n, a missing A_e).
FD_STEP = 1e-6  # [m]
FD_RTOL = 1e-7


@spring_cases
@pytest.mark.parametrize("load", [0.0, 1500.0, F0])
def test_tangent_stiffness_equals_central_difference(spring, load):
    fd = central_difference(lambda u: spring.force(u, load), 0.0, FD_STEP)
    assert spring.tangent_stiffness(load) == pytest.approx(fd, rel=FD_RTOL)


def test_tangent_stiffness_closed_forms():
    assert SPRINGS["linear"].tangent_stiffness(F0) == 20e3
    assert SPRINGS["cubic"].tangent_stiffness(F0) == 20e3  # c3 u^3 has no slope at u = 0
    s = SPRINGS["air"]
    p0 = 101_325.0 + F0 / 95e-4
    assert s.tangent_stiffness(F0) == pytest.approx(1.35 * p0 * (95e-4) ** 2 / 2.3e-3, rel=1e-14)


def test_air_tangent_stiffness_rises_with_static_load():
    s = SPRINGS["air"]
    loads = [0.0, 1000.0, 2000.0, 4000.0]
    k = [s.tangent_stiffness(f) for f in loads]
    assert all(np.diff(k) > 0)
    # affine in the load: d k / d F0 = n A / V0
    assert np.diff(k) / np.diff(loads) == pytest.approx(1.35 * 95e-4 / 2.3e-3, rel=1e-12)


def test_cubic_tangent_stiffness_off_design():
    s = SPRINGS["cubic"]
    for u in (-0.03, 0.01, 0.035):
        fd = central_difference(lambda v: s.force(v, F0), u, FD_STEP)
        assert fd == pytest.approx(20e3 + 3 * 1e8 * u**2, rel=FD_RTOL)


# ------------------------------------------------------------------- numpy and CasADi
@spring_cases
def test_force_on_numpy_arrays_is_elementwise(spring):
    grid = STROKES.reshape(3, 5)
    forces = spring.force(grid, F0)
    assert isinstance(forces, np.ndarray)
    assert forces.shape == grid.shape
    scalar = [[spring.force(float(u), F0) for u in row] for row in grid]
    np.testing.assert_allclose(forces, scalar, rtol=1e-15)
    assert np.all(np.diff(spring.force(STROKES, F0)) < 0)  # extension unloads the mount


@spring_cases
def test_force_on_casadi_symbols(spring):
    u = casadi.SX.sym("u")
    force = spring.force(u, F0)
    assert isinstance(force, casadi.SX)
    f = casadi.Function("force", [u], [force])
    stiffness = casadi.Function("stiffness", [u], [-casadi.jacobian(force, u)])
    # Different but equivalent operation orders: agree to round-off, ~1e-16 of |F| <= 1e4 N.
    for value in STROKES:
        expected = spring.force(float(value), F0)
        assert float(f(value)) == pytest.approx(expected, rel=1e-14, abs=1e-10)
    # The symbolic derivative at the design pose is the tangent stiffness.
    assert float(stiffness(0.0)) == pytest.approx(spring.tangent_stiffness(F0), rel=1e-13)
    # A vector of strokes through map: the same numbers as numpy.
    mapped = np.asarray(f.map(len(STROKES))(STROKES.reshape(1, -1))).ravel()
    np.testing.assert_allclose(mapped, spring.force(STROKES, F0), rtol=1e-14, atol=1e-10)


def test_air_force_with_symbolic_static_load():
    """The levelling-valve preload may itself be a CasADi symbol (e.g. for sensitivities)."""
    s = SPRINGS["air"]
    u, load = casadi.SX.sym("u"), casadi.SX.sym("F0")
    f = casadi.Function("force", [u, load], [s.force(u, load)])
    assert float(f(0.0, F0)) == pytest.approx(F0, rel=1e-14)
    assert float(f(-0.02, 2000.0)) == pytest.approx(s.force(-0.02, 2000.0), rel=1e-14)


# ---------------------------------------------------------------- TOML table mapping
@spring_cases
def test_mapping_round_trip(spring):
    table = spring_to_mapping(spring)
    assert table["kind"] == spring.kind
    assert spring_from_mapping(table, "spring") == spring


def test_spring_kinds_registry():
    assert SPRING_KINDS == {
        "linear": LinearSpring,
        "cubic": CubicSpring,
        "air": AirSpring,
        "table": TabulatedSpring,
    }


def test_air_mapping_defaults_optional_parameters():
    s = spring_from_mapping({"kind": "air", "effective_area": 0.01, "volume": 0.003}, "sp")
    assert s == AirSpring(effective_area=0.01, volume=0.003)
    assert s.polytropic_index == 1.35 and s.ambient_pressure == STANDARD_ATMOSPHERE


@pytest.mark.parametrize(
    ("table", "match"),
    [
        (
            {"kind": "rubber"},
            r"^sp\.kind = 'rubber': must be one of 'linear', 'cubic', 'air', 'table'$",
        ),
        ({}, r"^sp\.kind = None: must be one of"),
        ({"kind": ["air"]}, r"^sp\.kind = \['air'\]: must be one of"),
        ({"kind": "linear"}, r"^sp: a 'linear' spring needs stiffness \[N/m\]$"),
        ({"kind": "cubic"}, r"^sp: a 'cubic' spring needs cubic, stiffness \[N/m\^3, N/m\]$"),
        ({"kind": "air", "volume": 1e-3}, r"^sp: a 'air' spring needs effective_area \[m\^2\]$"),
        (
            {"kind": "linear", "stiffnes": 1.0},
            r"unknown key 'sp\.stiffnes'; did you mean 'sp\.stiffness'",
        ),
        (
            {"kind": "linear", "stiffness": "stiff"},
            r"^sp\.stiffness = 'stiff': expected a number \[N/m\]$",
        ),
        (
            {"kind": "linear", "stiffness": True},
            r"^sp\.stiffness = True: expected a number \[N/m\]$",
        ),
        (
            {"kind": "linear", "stiffness": -5.0},
            r"^sp\.stiffness = -5\.0 \[N/m\]: must be positive$",
        ),
    ],
)
def test_invalid_mapping(table, match):
    with pytest.raises(ParameterError, match=match):
        spring_from_mapping(table, "sp")


# ----------------------------------------------------------------------- validation
@pytest.mark.parametrize(
    ("build", "match"),
    [
        (lambda: LinearSpring(0.0), r"stiffness = 0\.0 \[N/m\]: must be positive"),
        (lambda: LinearSpring(-1e4), r"stiffness = -10000\.0 \[N/m\]: must be positive"),
        (lambda: LinearSpring(math.nan), r"stiffness = nan \[N/m\]: must be finite"),
        (lambda: LinearSpring(math.inf), r"stiffness = inf \[N/m\]: must be finite"),
        (lambda: LinearSpring("20e3"), r"stiffness = '20e3': expected a number \[N/m\]"),
        (lambda: CubicSpring(0.0, 1e8), r"stiffness = 0\.0 \[N/m\]: must be positive"),
        (lambda: CubicSpring(2e4, -1.0), r"cubic = -1\.0 \[N/m\^3\]: must not be negative"),
        (lambda: AirSpring(0.0, 1e-3), r"effective_area = 0\.0 \[m\^2\]: must be positive"),
        (lambda: AirSpring(1e-2, -1e-3), r"volume = -0\.001 \[m\^3\]: must be positive"),
        (lambda: AirSpring(1e-2, 1e-3, 0.99), r"polytropic_index = 0\.99 \[-\]: must be between 1"),
        (lambda: AirSpring(1e-2, 1e-3, 1.41), r"polytropic_index = 1\.41 \[-\]: must be between 1"),
        (lambda: AirSpring(1e-2, 1e-3, 1.3, -1.0), r"ambient_pressure = -1\.0 \[Pa\]: must not"),
    ],
)
def test_invalid_parameters(build, match):
    with pytest.raises(ParameterError, match=match):
        build()


@pytest.mark.parametrize("n", [1.0, 1.2, 1.4])
def test_polytropic_index_bounds_are_inclusive(n):
    assert AirSpring(1e-2, 1e-3, n).polytropic_index == n


def test_numpy_scalars_are_accepted():
    s = AirSpring(np.float32(0.0095), np.float64(2.3e-3), np.int64(1))
    assert s.tangent_stiffness(F0) > 0
    assert LinearSpring(np.int64(20000)).force(0.01, F0) == pytest.approx(F0 - 200.0)


def test_springs_are_frozen_and_hashable():
    s = SPRINGS["air"]
    with pytest.raises(AttributeError):
        s.volume = 1.0
    assert len({s, AirSpring(effective_area=95e-4, volume=2.3e-3)}) == 1


# ------------------------------------------------------------- ranges, no overflow
def test_out_of_range_values_are_parameter_errors_not_overflow():
    """1e300 used to overflow in the tangent stiffness (A_e**2); now it is out of range."""
    for kwargs, field in (
        ({"effective_area": 1e300, "volume": 2.3e-3}, "effective_area"),
        ({"effective_area": 95e-4, "volume": 1e300}, "volume"),
        ({"effective_area": 1e-300, "volume": 2.3e-3}, "effective_area"),
        ({"effective_area": 95e-4, "volume": 2.3e-3, "ambient_pressure": 1e300}, "ambient"),
    ):
        with pytest.raises(ParameterError, match=rf"^{field}\w* = .*: must be between"):
            AirSpring(**kwargs)
    with pytest.raises(ParameterError, match=r"^stiffness = 1e\+300 \[N/m\]: must be between"):
        LinearSpring(1e300)
    with pytest.raises(ParameterError, match=r"^cubic = 1e-300 \[N/m\^3\]: must be 0 or between"):
        CubicSpring(2e4, 1e-300)
    with pytest.raises(ParameterError, match=r"^sp\.stiffness = 9+\.\.\.9+ \[N/m\]: must be"):
        spring_from_mapping({"kind": "linear", "stiffness": int("9" * 400)}, "sp")


@pytest.mark.parametrize("area", [1e-4, 1.0])
@pytest.mark.parametrize("volume", [1e-5, 1.0])
@pytest.mark.parametrize("n", [1.0, 1.4])
@pytest.mark.parametrize("ambient", [10e3, 200e3])
def test_no_overflow_anywhere_inside_the_ranges(area, volume, n, ambient):
    """Every corner of the ranges, the largest static load (20 t at 30 m/s^2 on one mount)
    and strokes up to 99 % of the way to solid: finite numbers, no warning, no error."""
    s = AirSpring(area, volume, n, ambient)
    solid = s.stroke_to_solid()
    u = np.concatenate([np.linspace(-0.99 * solid, 0.5, 7), [0.0]])
    with np.errstate(all="raise"):
        for load in (0.0, 20e3 * 30.0):
            assert math.isfinite(s.tangent_stiffness(load)) and s.tangent_stiffness(load) > 0
            assert np.all(np.isfinite(s.force(u, load)))
            assert np.all(np.isfinite(s.potential(u, load)))
            for v in u:  # python floats too (they raise OverflowError, not warn)
                assert math.isfinite(s.force(float(v), load))
                assert math.isfinite(s.potential(float(v), load))
    for spring in (LinearSpring(1e8), CubicSpring(1e8, 1e12)):
        assert np.all(np.isfinite(spring.force(np.linspace(-0.5, 0.5, 5), 6e5)))


# ------------------------------------------------------------- air bellow, sloped area
#: A rolling-lobe bellow whose effective area grows 0.02 m^2/m in bump (flared piston).
SLOPED = AirSpring(effective_area=95e-4, volume=2.3e-3, area_slope=-0.02)


def test_constant_area_is_the_default_bit_for_bit():
    """area_slope = 0 keeps the constant-area law's own operations: the force, potential
    and tangent are the same floats as the formula ``A (p0 (1 + A u / V0)^-n - p_a)``."""
    s = SPRINGS["air"]
    assert AirSpring(95e-4, 2.3e-3, area_slope=0.0) == s
    A, V0, n, pa = 95e-4, 2.3e-3, 1.35, STANDARD_ATMOSPHERE
    p0 = pa + F0 / A
    np.testing.assert_array_equal(
        s.force(STROKES, F0), A * (p0 * (1.0 + (A / V0) * STROKES) ** -n - pa)
    )
    v = V0 + A * STROKES
    potential = p0 * V0**n * (V0 ** (1 - n) - v ** (1 - n)) / (1 - n) + pa * A * STROKES
    np.testing.assert_array_equal(s.potential(STROKES, F0), potential)
    assert s.tangent_stiffness(F0) == n * p0 * A**2 / V0
    assert s.stroke_to_solid() == V0 / A


@pytest.mark.parametrize("n", [1.0, 1.35])
@pytest.mark.parametrize("slope", [-0.05, 0.03])
def test_sloped_bellow_against_finite_differences(n, slope):
    """Tangent at the design pose and the closed form ``-a (p - p_a) + n p A^2 / V`` at any
    stroke equal central differences of the force; ``dU/du = -F`` (FD_RTOL, as above:
    the area's slope adds no third derivative of a larger size)."""
    s = AirSpring(95e-4, 2.3e-3, n, area_slope=slope)
    force = lambda v: s.force(v, F0)  # noqa: E731
    assert s.tangent_stiffness(F0) == pytest.approx(
        central_difference(force, 0.0, FD_STEP), rel=FD_RTOL
    )
    for u in STROKES:
        A, V = s.area(u), s.air_volume(u)
        p = s.static_pressure(F0) * (s.volume / V) ** n
        k = -slope * (p - s.ambient_pressure) + n * p * A**2 / V
        assert central_difference(force, u, FD_STEP) == pytest.approx(k, rel=FD_RTOL)
        dU = (s.potential(u + FD_STEP, F0) - s.potential(u - FD_STEP, F0)) / (2 * FD_STEP)
        assert dU == pytest.approx(-s.force(u, F0), rel=FD_RTOL)
    assert s.force(0.0, F0) == pytest.approx(F0, rel=1e-14)
    assert s.potential(0.0, F0) == 0.0


def test_sloped_bellow_hand_computed():
    """A_e = 100 cm^2, a = -0.02 m^2/m, V0 = 2 l, isothermal, p_a = 100 kPa, F0 = 3 kN:
    p0 = 400 kPa. 20 mm of bump: A = 0.0104 m^2, V = 2 - 0.2 - 0.004 = 1.796 l,
    p = 400 kPa x 2 / 1.796 = 445.4343 kPa, F = 0.0104 (p - p_a) = 3592.517 N; the
    potential -p0 V0 ln(V / V0) + p_a (V - V0) = 86.0682 - 20.4 = 65.6682 J; the
    tangent at the design pose 0.02 x 3000 / 0.01 + 400e3 x 0.01^2 / 0.002 = 26 kN/m."""
    s = AirSpring(0.01, 2e-3, 1.0, 100e3, area_slope=-0.02)
    assert s.static_pressure(3000.0) == 400e3
    assert s.area(-0.02) == pytest.approx(0.0104, rel=1e-14)
    assert s.air_volume(-0.02) == pytest.approx(1.796e-3, rel=1e-14)
    assert s.force(-0.02, 3000.0) == pytest.approx(3592.5167037862, rel=1e-12)
    assert s.potential(-0.02, 3000.0) == pytest.approx(65.668168544, rel=1e-10)
    assert s.tangent_stiffness(3000.0) == pytest.approx(26e3, rel=1e-14)


def test_sloped_bellow_stroke_to_solid_uses_the_volume_law():
    for slope in (-0.05, 0.01):
        s = AirSpring(95e-4, 2.3e-3, area_slope=slope)
        solid = s.stroke_to_solid()
        assert s.air_volume(-solid) == pytest.approx(0.0, abs=1e-15)
        assert 0 < solid and (s.air_volume(-0.99 * solid) > 0)
    # an area shrinking in bump faster than the volume: it vanishes first, at A_e / a
    s = AirSpring(95e-4, 2.3e-3, area_slope=0.1)
    assert s.stroke_to_solid() == pytest.approx(0.095) and s.air_volume(-0.095) > 0


def test_sloped_bellow_on_casadi_symbols():
    u = casadi.SX.sym("u")
    f = casadi.Function("f", [u], [SLOPED.force(u, F0), -casadi.jacobian(SLOPED.force(u, F0), u)])
    for value in STROKES:
        force = float(f(value)[0])
        assert force == pytest.approx(SLOPED.force(float(value), F0), rel=1e-14)
    assert float(f(0.0)[1]) == pytest.approx(SLOPED.tangent_stiffness(F0), rel=1e-13)


def test_area_slope_range_is_on_its_magnitude():
    assert AirSpring(95e-4, 2.3e-3, area_slope=-1.0).area_slope == -1.0
    with pytest.raises(ParameterError, match=r"^area_slope = -2\.0 \[m\^2/m\]: its magnitude"):
        AirSpring(95e-4, 2.3e-3, area_slope=-2.0)
    with pytest.raises(ParameterError, match=r"^area_slope = nan \[m\^2/m\]: must be finite"):
        AirSpring(95e-4, 2.3e-3, area_slope=math.nan)


# ------------------------------------------------------------------- tabulated spring
def sampled(curve, n: int, x_max: float) -> TabulatedSpring:
    """A table of ``curve(x)`` [N] at ``n`` equally spaced deflections 0 .. ``x_max`` [m]."""
    x = np.linspace(0.0, x_max, n)
    return TabulatedSpring(x, curve(x))


def test_table_of_a_linear_spring_reproduces_it_to_round_off():
    """On straight data Steffen's slopes are the secant: the interpolant is the line itself,
    extrapolation included (to round-off of the ~1e4 N forces: 1e-11 N)."""
    spring, stiffness = LinearSpring(20e3), 20e3
    table = sampled(lambda x: stiffness * x, 12, 0.3)
    assert table.static_deflection(F0) == pytest.approx(F0 / stiffness, rel=1e-14)
    u = np.linspace(-0.3, 0.3, 601)  # the table spans u = -0.1355 .. 0.1645
    np.testing.assert_allclose(table.force(u, F0), spring.force(u, F0), rtol=0, atol=1e-11)
    np.testing.assert_allclose(table.potential(u, F0), spring.potential(u, F0), atol=1e-11)
    assert table.tangent_stiffness(F0) == pytest.approx(stiffness, rel=1e-14)
    assert table.force(0.0, F0) == F0 and table.potential(0.0, F0) == 0.0


def _air_derivatives(spring, u, order):
    """``|d^k F / du^k|`` of a constant-area bellow at ``u`` [m] (closed form)."""
    A, V0, n = spring.effective_area, spring.volume, spring.polytropic_index
    r = 1 + A * u / V0
    factor = np.prod([n + j for j in range(order)])
    return A * spring.static_pressure(F0) * factor * (A / V0) ** order * r ** (-n - order)


@pytest.mark.parametrize(
    ("name", "s_ref", "x_max", "n"), [("cubic", 0.025, 0.06, 13), ("air", 0.05, 0.1, 21)]
)
def test_table_sampled_from_a_curve_reproduces_it_within_the_interpolation_error(
    name, s_ref, x_max, n
):
    """Points 5 mm apart of the cubic (u = -35 .. 25 mm) or air-bellow (-50 .. 50 mm)
    curve. Tolerances from the Hermite error: the slopes are the three-point parabola's
    (the limiter does not act on smooth monotone data), ``h^2/3 |f'''|`` off at the ends
    (``h^2/6`` inside); slope errors ``dm`` at an interval's ends move its values by at
    most ``h dm / 4`` (``max |h10| + |h11| = max t (1 - t)``) and its slopes by ``dm``;
    with exact slopes the error is ``h^4/384 |f''''|`` (slope ``sqrt(3)/216 h^3
    |f''''|``). So force <= h/4 (h^2/3 M3) + h^4/384 M4, tangent <= h^2/3 M3 +
    sqrt(3)/216 h^3 M4, potential <= |u| x the force bound (M3, M4 the largest third and
    fourth derivatives over the table: cubic 6 c3 and 0, the bellow's in closed form)."""
    spring = SPRINGS[name]
    h = x_max / (n - 1)

    def curve(x):  # the spring's force at the deflection x, with F(0) = F0 at s_ref
        return spring.force(s_ref - np.asarray(x), F0)

    def slope(x):  # its derivative in x: the spring's tangent at u = s_ref - x
        u = s_ref - np.asarray(x)
        if name == "cubic":
            return spring.stiffness + 3 * spring.cubic * u**2
        A, V0, k = spring.effective_area, spring.volume, spring.polytropic_index
        V = V0 + A * u
        return k * spring.static_pressure(F0) * (V0 / V) ** k * A**2 / V

    if name == "cubic":
        M3, M4 = 6 * spring.cubic, 0.0
    else:  # the largest at the deepest compression, u = s_ref - x_max
        M3, M4 = (_air_derivatives(spring, s_ref - x_max, k) for k in (3, 4))
    slope_error = h**2 / 3 * M3
    force_tol = h / 4 * slope_error + h**4 / 384 * M4
    tangent_tol = slope_error + math.sqrt(3) / 216 * h**3 * M4

    table = sampled(curve, n, x_max)
    s0 = table.static_deflection(F0)
    assert abs(s0 - s_ref) * slope(s_ref) <= force_tol
    x = np.linspace(0.0, x_max, 2001)
    force_error = np.abs(table.force(s0 - x, F0) - curve(x)).max()
    assert force_error <= force_tol
    assert force_error > 0.1 * force_tol  # the bound is the error's size, not far above it
    u = s0 - x  # the potential from the table's design pose; the curve's shifted to it
    shift = s_ref - s0
    exact = spring.potential(u + shift, F0) - spring.potential(shift, F0)
    assert np.all(np.abs(table.potential(u, F0) - exact) <= np.abs(u) * force_tol + 1e-9)
    for load in np.linspace(curve(0.0) + 1.0, curve(x_max) - 1.0, 25):
        s = table.static_deflection(load)
        assert abs(table.tangent_stiffness(load) - slope(s)) <= tangent_tol


def hermite(x, y, m, X):
    """The cubic Hermite interpolant of values ``y`` and slopes ``m`` at knots ``x``,
    evaluated at ``X`` inside them (the textbook basis, independent of the element)."""
    k = np.clip(np.searchsorted(x, X, side="right") - 1, 0, len(x) - 2)
    h = x[k + 1] - x[k]
    t = (X - x[k]) / h
    return (
        (2 * t**3 - 3 * t**2 + 1) * y[k]
        + (t**3 - 2 * t**2 + t) * h * m[k]
        + (-2 * t**3 + 3 * t**2) * y[k + 1]
        + (t**3 - t**2) * h * m[k + 1]
    )


#: A curve with a flat part (20 N/mm from 5 to 20 mm) and a steep one (1140 N/mm next).
FLAT_STEEP = (
    np.array([0.0, 5.0, 10.0, 15.0, 20.0, 25.0, 30.0]) * 1e-3,
    np.array([0.0, 2000.0, 2100.0, 2200.0, 2300.0, 8000.0, 20000.0]),
)


def test_the_limiter_keeps_flat_and_steep_data_monotone():
    """Unlimited (parabolic) slopes overshoot next to the step: 580 N/mm at 20 mm, 29 times
    the flat part's secant, and the interpolant falls below its data. Steffen's limited
    slopes keep every interval between its end values and the force non-decreasing on a
    dense grid, the extrapolation included; the element is that interpolant (to
    round-off)."""
    x, y = FLAT_STEEP
    X = np.linspace(x[0], x[-1], 30001)
    unlimited = hermite(x, y, hermite_slopes(x, y, monotone=False), X)
    assert np.diff(unlimited).min() < 0  # falls: overshoot
    k = np.clip(np.searchsorted(x, X, side="right") - 1, 0, len(x) - 2)
    outside = np.maximum(y[k] - unlimited, unlimited - y[k + 1]).max()
    assert outside > 1.0  # [N] beyond its interval's end values
    table = TabulatedSpring(x, y)
    load = 2050.0  # the design pose on the flat part
    s0 = table.static_deflection(load)
    f = table.force(s0 - X, load)
    np.testing.assert_allclose(f, hermite(x, y, hermite_slopes(x, y), X), rtol=0, atol=1e-9)
    assert np.all(np.diff(f) >= 0)
    assert np.all((f >= y[k] - 1e-9) & (f <= y[k + 1] + 1e-9))
    wide = np.linspace(-0.05, 0.08, 20001)  # beyond both ends
    assert np.all(np.diff(table.force(s0 - wide, load)) >= 0)
    # the symbolic derivative: never negative (a stiffness, -dF/du >= 0)
    u = casadi.SX.sym("u")
    stiffness = casadi.Function("k", [u], [-casadi.jacobian(table.force(u, load), u)])
    assert np.asarray(stiffness.map(wide.size)(s0 - wide)).min() >= 0


@pytest.mark.parametrize("data", ["flat_steep", "air"])
def test_table_on_casadi_symbols_equals_numpy_and_its_analytic_tangent(data):
    """Same operations on both: numpy and CasADi agree to round-off (1e-14 of the force);
    CasADi's derivative at the design pose is the analytic tangent; the potential's
    derivative is the negative force (central differences, step 1e-7 m: truncation
    |F''| h^2/6 < 1e-8 of F inside an interval, and the knots' jumps in F'' are h/2
    |dF''| ~ 1e-7 relative)."""
    if data == "flat_steep":
        table, load = TabulatedSpring(*FLAT_STEEP), 2050.0
    else:
        table, load = sampled(lambda x: SPRINGS["air"].force(0.05 - x, F0), 15, 0.1), F0
    u = casadi.SX.sym("u")
    expression = table.force(u, load)
    f = casadi.Function("f", [u], [expression, -casadi.jacobian(expression, u)])
    potential = casadi.Function("U", [u], [table.potential(u, load)])
    grid = np.linspace(-0.08, 0.08, 801)
    forces, stiffness = (np.asarray(v).ravel() for v in f.map(grid.size)(grid.reshape(1, -1)))
    scale = np.abs(forces).max()
    np.testing.assert_allclose(forces, table.force(grid, load), rtol=0, atol=1e-14 * scale)
    U = np.asarray(potential.map(grid.size)(grid.reshape(1, -1))).ravel()
    np.testing.assert_allclose(U, table.potential(grid, load), rtol=0, atol=1e-14 * scale)
    assert float(f(0.0)[1]) == pytest.approx(table.tangent_stiffness(load), rel=1e-13)
    assert stiffness.min() >= 0
    h = 1e-7
    dU = (table.potential(grid + h, load) - table.potential(grid - h, load)) / (2 * h)
    np.testing.assert_allclose(dU, -table.force(grid, load), rtol=0, atol=1e-6 * scale)
    dF = -(table.force(grid + h, load) - table.force(grid - h, load)) / (2 * h)
    np.testing.assert_allclose(dF, stiffness, rtol=1e-6, atol=1e-6 * stiffness.max())


def test_table_static_pose_and_load_range():
    table = TabulatedSpring(*FLAT_STEEP)
    assert table.load_range == (0.0, 20000.0)
    assert table.static_deflection(0.0) == 0.0
    assert table.force(0.0, 0.0) == 0.0  # gravity 0: the mount at its free length
    assert table.static_deflection(20000.0) == pytest.approx(0.03, rel=1e-15)
    with pytest.raises(ParameterError, match=r"static load 20001\.0 N outside the table's force"):
        table.force(0.0, 20001.0)
    # a python float in, a number out (not a 0-d array)
    assert isinstance(table.force(0.001, 2050.0), float)


@pytest.mark.parametrize(
    ("deflection", "load", "match"),
    [
        ([0.0, 0.01], [0.0, 100.0], r"^deflection = \[0\.0, 0\.01\]: a table needs 3 to 64"),
        ([0.0, 0.01, 0.02], [0.0, 100.0], r"^load = \[0\.0, 100\.0\]: a table needs 3"),
        ([0.0, 0.01, 0.02], [0.0, 100.0, 200.0, 300.0], r"^deflection and load: 3 and 4 points"),
        ([0.0, math.nan, 0.02], [0, 1, 2], r"^deflection\[1\] = nan \[m\]: must be finite$"),
        ([0.0, 0.02, 0.02], [0, 1, 2], r"^deflection\[2\] = 0\.02 \[m\]: must exceed deflection"),
        (
            [0.0, 0.01, 0.02],
            [0, 5, 5],
            r"^load\[2\] = 5\.0 \[N\]: must exceed load\[1\] = 5\.0 \[N\]",
        ),
        ([-0.01, 0.01, 0.02], [0, 1, 2], r"^deflection\[0\] = -0\.01 \[m\]: must not be negative$"),
        ([0.0, 0.01, 2.0], [0, 1, 2], r"^deflection\[2\] = 2\.0 \[m\]: must be 0 or between"),
        ([0.0, 0.01, 0.02], [0, 1, 1e8], r"^load\[2\] = 100000000\.0 \[N\]: must be 0 or between"),
        ([0.0, 0.01, 0.02], [0, "1", 2], r"^load\[1\] = '1': expected a number \[N\]$"),
        ([0.0, 0.01, 0.02], 5.0, r"^load = 5\.0: expected numbers \[N\]$"),
        (np.linspace(0, 0.1, 65), np.linspace(0, 1e4, 65), r"a table needs 3 to 64 points"),
    ],
)
def test_invalid_tables(deflection, load, match):
    with pytest.raises(ParameterError, match=match):
        TabulatedSpring(deflection, load)


def test_table_mapping_round_trip_and_errors():
    table = TabulatedSpring(*FLAT_STEEP)
    mapping = spring_to_mapping(table)
    assert mapping["kind"] == "table" and mapping["force"] == FLAT_STEEP[1].tolist()
    assert spring_from_mapping(mapping, "sp") == table
    for data, match in (
        (
            {"kind": "table", "deflection": [0, 1e-3, 2e-3]},
            r"^sp: a 'table' spring needs force \[N\]",
        ),
        ({"kind": "table", "deflection": 1.0, "force": [0, 1, 2]}, r"^sp\.deflection = 1\.0: exp"),
        (
            {"kind": "table", "deflection": [0, 1e-3, 1e-3], "force": [0, 1, 2]},
            r"^sp\.deflection\[2\]",
        ),
        (
            {"kind": "table", "deflection": [0, 1e-3, 2e-3], "force": [0, 1, True]},
            r"^sp\.force\[2\] = True",
        ),
        ({"kind": "table", "csv": "a.csv", "force": [0, 1, 2]}, r"^sp: give the curve either"),
        ({"kind": "table", "csv": 5}, r"^sp\.csv = 5: expected the path of a CSV file"),
        (
            {"kind": "table", "forces": [0, 1, 2]},
            r"unknown key 'sp\.forces'; did you mean 'sp\.force'",
        ),
    ):
        with pytest.raises(ParameterError, match=match):
            spring_from_mapping(data, "sp")


def test_table_from_csv(tmp_path):
    path = tmp_path / "curve.csv"
    path.write_text(
        "# supplier curve, SI units\ndeflection [m]; force [N]\n0.0; 0\n0.005; 2000\n\n"
        "0.010;2100  # flat\n0.015\t2200\n0.02 2300\n0.025,8000\n0.03, 20000\n",
        encoding="utf-8",
    )
    assert TabulatedSpring.from_csv(path) == TabulatedSpring(*FLAT_STEEP)
    path.write_text("d, f\n0, 0\n0.01, 100\nmid, 150\n", encoding="utf-8")
    with pytest.raises(ParameterError, match=r"curve\.csv: line 4: expected two numbers, "):
        TabulatedSpring.from_csv(path)
    path.write_text("0, 0\n0.01, 100, 3\n", encoding="utf-8")
    with pytest.raises(ParameterError, match=r"curve\.csv: line 2: expected two numbers"):
        TabulatedSpring.from_csv(path)
    path.write_text("0, 0\n0.01, 100\n", encoding="utf-8")
    with pytest.raises(ParameterError, match=r"curve\.csv: deflection = .*: a table needs 3"):
        TabulatedSpring.from_csv(path)
    with pytest.raises(ParameterError, match=r"cannot read parameter file .*missing\.csv"):
        TabulatedSpring.from_csv(tmp_path / "missing.csv")


# -------------------------------------------------------------------------- end stops
STOPS = {
    "linear": EndStop(clearance=0.035, stiffness=300e3),
    "progressive": EndStop(clearance=0.035, stiffness=100e3, cubic=2e8),
    "cubic only": EndStop(clearance=0.02, stiffness=0.0, cubic=1e9),
}


@pytest.mark.parametrize("stop", STOPS.values(), ids=STOPS.keys())
def test_stop_force_potential_and_tangent_against_finite_differences(stop):
    """``dU/de = F`` and ``dF/de = k + 3 k3 e^2`` by central differences (step 1e-7 m on
    penetrations 1 .. 100 mm: the truncation is at most (h / e)^2 = 1e-8 relative,
    round-off ~1e-12)."""
    h = 1e-7
    for e in np.linspace(1e-3, 0.1, 12):
        dU = (stop.potential(e + h) - stop.potential(e - h)) / (2 * h)
        dF = (stop.force(e + h) - stop.force(e - h)) / (2 * h)
        assert dU == pytest.approx(stop.force(e), rel=2e-8)
        assert dF == pytest.approx(stop.tangent_stiffness(e), rel=2e-8)
    assert stop.force(0.0) == 0.0 and stop.potential(0.0) == 0.0
    assert stop.tangent_stiffness() == stop.stiffness
    e = np.linspace(0, 0.1, 5)
    np.testing.assert_array_equal(stop.force(e), [stop.force(float(v)) for v in e])


def test_linear_stops_are_the_former_excess_law_bit_for_bit():
    """A linear stop pair at +-l gives the floats of the former end stop
    ``-k (max(u - l, 0) - max(-u - l, 0))``, in numpy and as the model's CasADi selects."""
    from cabctl.model.nonlinear import _beyond

    stop, k, c = STOPS["linear"], 300e3, 0.035
    u = np.linspace(-0.2, 0.2, 4001)
    old = -k * (np.maximum(u - c, 0) - np.maximum(-u - c, 0))
    new = stop.force(np.maximum(-u - c, 0.0)) - stop.force(np.maximum(u - c, 0.0))
    np.testing.assert_array_equal(new, old)
    x = casadi.SX.sym("u")
    excess = casadi.if_else(x > c, x - c, 0) + casadi.if_else(x < -c, x + c, 0)
    former = casadi.Function("old", [x], [0.0 - k * excess])
    current = casadi.Function(
        "new", [x], [0.0 + stop.force(_beyond(-x, c)) - stop.force(_beyond(x, c))]
    )
    row = u.reshape(1, -1)
    np.testing.assert_array_equal(
        np.asarray(current.map(u.size)(row)), np.asarray(former.map(u.size)(row))
    )


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"clearance": 0.0, "stiffness": 1e5}, r"^clearance = 0\.0 \[m\]: must be positive$"),
        ({"clearance": 0.6, "stiffness": 1e5}, r"^clearance = 0\.6 \[m\]: must be between"),
        ({"clearance": 0.03, "stiffness": -1.0}, r"^stiffness = -1\.0 \[N/m\]: must not be"),
        (
            {"clearance": 0.03, "stiffness": 10.0},
            r"^stiffness = 10\.0 \[N/m\]: must be 0 or between 1000",
        ),
        (
            {"clearance": 0.03, "stiffness": 1e5, "cubic": 1e14},
            r"^cubic = 100000000000000\.0 \[N/m\^3\]: must be 0",
        ),
        (
            {"clearance": 0.03, "stiffness": "1e5"},
            r"^stiffness = '1e5': expected a number \[N/m\]$",
        ),
    ],
)
def test_invalid_stops(kwargs, match):
    with pytest.raises(ParameterError, match=match):
        EndStop(**kwargs)
