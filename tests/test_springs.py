"""Tests of cabctl.springs: the force laws of the mount elastic elements.

Sign convention (module docstring): ``u`` is the axial *extension* [m] (``u > 0`` rebound,
``u < 0`` bump), ``F(u)`` the support force [N], ``F(0) = F0`` the static load share and the
tangent stiffness ``-dF/du`` [N/m].
"""

from __future__ import annotations

import math

import casadi
import numpy as np
import pytest

from cabctl import AirSpring, CubicSpring, LinearSpring, ParameterError
from cabctl.springs import (
    SPRING_KINDS,
    STANDARD_ATMOSPHERE,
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
    assert SPRING_KINDS == {"linear": LinearSpring, "cubic": CubicSpring, "air": AirSpring}


def test_air_mapping_defaults_optional_parameters():
    s = spring_from_mapping({"kind": "air", "effective_area": 0.01, "volume": 0.003}, "sp")
    assert s == AirSpring(effective_area=0.01, volume=0.003)
    assert s.polytropic_index == 1.35 and s.ambient_pressure == STANDARD_ATMOSPHERE


@pytest.mark.parametrize(
    ("table", "match"),
    [
        ({"kind": "rubber"}, r"^sp\.kind = 'rubber': must be one of 'linear', 'cubic', 'air'$"),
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
