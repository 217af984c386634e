"""Eq. 10/11 against hand formulas, against the general assembly, and the general assembly
against finite differences of the exact nonlinear static forces."""

from __future__ import annotations

import dataclasses

import control
import numpy as np
import pytest
from conftest import bare_cab, linked_cab, mixed_cab

from cabctl import CabParams, ParameterError, linear
from cabctl.core.signals import DOF
from cabctl.linear import models

# A symmetric cab whose y0, z0 and x0 all differ, so a z0/y0 mix-up cannot hide.
M, JX, JY, JZ = 1100.0, 1400.0, 1200.0, 1500.0
X0, Y0, Z0 = 0.95, 0.62, 1.10
CZ, KZ, CXY, KXY = 21e3, 3.2e3, 150e3, 1.8e3
LENGTH = 0.28


def paper_cab(gravity: float = 0.0) -> CabParams:
    return CabParams.symmetric(
        M, JX, JY, JZ, X0, Y0, Z0, CZ, KZ, CXY, KXY, gravity=gravity, length=LENGTH
    )


def test_natural_frequencies_equal_eq11_by_hand():
    lam = linear.natural_frequencies(paper_cab())
    expected = {
        "lambda1": np.sqrt(4 * CXY / M),
        "lambda2": np.sqrt(4 * CXY / M),
        "lambda3": np.sqrt(4 * CZ / M),
        "lambda4": np.sqrt((4 * CXY * Z0**2 + 4 * CZ * Y0**2) / JX),
        "lambda5": np.sqrt((4 * CXY * Z0**2 + 4 * CZ * X0**2) / JY),
        "lambda6": np.sqrt(4 * CXY * (X0**2 + Y0**2) / JZ),
    }
    assert lam.keys() == expected.keys()
    for key, value in expected.items():
        assert lam[key] == pytest.approx(value, rel=1e-13), key


def _row(sys, state):
    """Row of A for the derivative of `state`'s rate, as {state: coefficient}."""
    i = sys.state_labels.index(state)
    return dict(zip(sys.state_labels, sys.A[i], strict=True))


def test_eq10_coefficients_as_printed_with_the_roll_damping_typo_fixed():
    """Each Eq. 10 line, read off the paper: V' = -(coefficients) . state + input."""
    sys = linear.state_space(paper_cab())
    vx, vy, vz = _row(sys, "v_x"), _row(sys, "v_y"), _row(sys, "v_z")
    wth, wps, wph = _row(sys, "omega_x"), _row(sys, "omega_y"), _row(sys, "omega_z")
    lam = linear.natural_frequencies(paper_cab())
    rel = {"rel": 1e-12}
    # x line: V_x' + l1^2 x + 4kxy/M V_x - 4cxy z0/M psi - 4kxy z0/M w_psi = H_x
    assert -vx["x"] == pytest.approx(lam["lambda1"] ** 2, **rel)
    assert -vx["v_x"] == pytest.approx(4 * KXY / M, **rel)
    assert -vx["psi"] == pytest.approx(-4 * CXY * Z0 / M, **rel)
    assert -vx["omega_y"] == pytest.approx(-4 * KXY * Z0 / M, **rel)
    # y line
    assert -vy["theta"] == pytest.approx(4 * CXY * Z0 / M, **rel)
    assert -vy["omega_x"] == pytest.approx(4 * KXY * Z0 / M, **rel)
    # z line
    assert -vz["z"] == pytest.approx(lam["lambda3"] ** 2, **rel)
    assert -vz["v_z"] == pytest.approx(4 * KZ / M, **rel)
    # theta line, with the typo fixed: (4 kxy z0^2 + 4 kz y0^2) / Jx
    assert -wth["theta"] == pytest.approx(lam["lambda4"] ** 2, **rel)
    assert -wth["omega_x"] == pytest.approx((4 * KXY * Z0**2 + 4 * KZ * Y0**2) / JX, **rel)
    printed = (4 * KXY * Z0**2 + 4 * KZ * Z0**2) / JX
    assert abs(-wth["omega_x"] - printed) > 0.05 * printed  # the printed term is not used
    assert -wth["y"] == pytest.approx(4 * CXY * Z0 / JX, **rel)
    assert -wth["v_y"] == pytest.approx(4 * KXY * Z0 / JX, **rel)
    # psi line
    assert -wps["psi"] == pytest.approx(lam["lambda5"] ** 2, **rel)
    assert -wps["omega_y"] == pytest.approx((4 * KXY * Z0**2 + 4 * KZ * X0**2) / JY, **rel)
    assert -wps["x"] == pytest.approx(-4 * CXY * Z0 / JY, **rel)
    assert -wps["v_x"] == pytest.approx(-4 * KXY * Z0 / JY, **rel)
    # phi line
    assert -wph["phi"] == pytest.approx(lam["lambda6"] ** 2, **rel)
    assert -wph["omega_z"] == pytest.approx(4 * KXY * (X0**2 + Y0**2) / JZ, **rel)
    # nothing else couples the blocks
    for row, allowed in (
        (vz, {"z", "v_z"}),
        (wph, {"phi", "omega_z"}),
        (vx, {"x", "v_x", "psi", "omega_y"}),
        (wth, {"y", "v_y", "theta", "omega_x"}),
    ):
        assert all(v == 0 for k, v in row.items() if k not in allowed)


def test_paper_generalized_forces_enter_per_unit_mass():
    sys = linear.state_space(paper_cab())
    B = dict(zip(sys.input_labels, sys.B.T, strict=True))
    assert B["F_y"][sys.state_labels.index("v_y")] == pytest.approx(1 / M)
    assert B["M_x"][sys.state_labels.index("omega_x")] == pytest.approx(1 / JX)


@pytest.mark.parametrize("gravity", [0.0])
def test_eq10_equals_general_assembly_without_gravity(gravity):
    """Symmetric cab, no preload: the geometry-assembled model is Eq. 10 to round-off."""
    p = paper_cab(gravity)
    a, b = linear.state_space(p), linear.general_state_space(p)
    assert a.state_labels == b.state_labels
    assert a.input_labels == b.input_labels
    assert a.output_labels == b.output_labels
    for name in "ABCD":
        x, y = getattr(a, name), getattr(b, name)
        assert np.abs(x - y).max() <= 1e-12 * max(np.abs(x).max(), 1.0), name


def test_eq10_is_the_general_model_with_the_block_couplings_removed():
    """Asymmetric cab, no gravity: Eq. 10's sums are the general K, D inside the blocks."""
    p = dataclasses.replace(bare_cab(), gravity=0.0)
    eq10, gen = linear.eq10_model(p), linear.general_model(p)
    mask = np.zeros((6, 6), bool)
    for dofs, _ in models.BLOCKS.values():
        idx = [DOF.index(d) for d in dofs]
        mask[np.ix_(idx, idx)] = True
    for name in ("stiffness", "damping"):
        e, g = getattr(eq10, name), getattr(gen, name)
        np.testing.assert_allclose(e[mask], g[mask], rtol=1e-12, atol=1e-9)
        assert np.all(e[~mask] == 0)
        assert np.abs(g[~mask]).max() > 1.0  # the default cab's asymmetry couples them


def test_geometric_stiffness_of_the_symmetric_cab_in_closed_form():
    """Preload F0 = Mg/4 per mount: general(g) - general(0) is the hand-derived matrix."""
    g = 9.81
    K_g = linear.general_model(paper_cab(g)).stiffness
    K_0 = linear.general_model(paper_cab(0.0)).stiffness
    W = M * g
    x, y, _, th, ps, ph = range(6)
    expected = np.zeros((6, 6))
    expected[x, x] = expected[y, y] = -W / LENGTH  # inverted-pendulum struts
    expected[y, th] = expected[th, y] = -W * Z0 / LENGTH
    expected[x, ps] = expected[ps, x] = +W * Z0 / LENGTH
    expected[th, th] = expected[ps, ps] = -W * (Z0 + Z0**2 / LENGTH)  # M g h + pendulum
    expected[ph, ph] = -W * (X0**2 + Y0**2) / LENGTH
    np.testing.assert_allclose(K_g - K_0, expected, rtol=1e-12, atol=1e-8)
    np.testing.assert_allclose(linear.geometric_stiffness(paper_cab(g)), expected, atol=1e-8)


def _rotation(theta, psi, phi):
    """Tait-Bryan Z-Y-X: R = Rz(phi) Ry(psi) Rx(theta)."""
    c, s = np.cos, np.sin
    Rx = np.array([[1, 0, 0], [0, c(theta), -s(theta)], [0, s(theta), c(theta)]])
    Ry = np.array([[c(psi), 0, s(psi)], [0, 1, 0], [-s(psi), 0, c(psi)]])
    Rz = np.array([[c(phi), -s(phi), 0], [s(phi), c(phi), 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def _wrench(p: CabParams, q, frame_points=None) -> np.ndarray:
    """Exact net force [N] and moment about the CG [N m] (fixed frame) at pose q.

    Written independently of cabctl.linear.models: vectors along each element, its force law,
    bushings on the X/Y displacement of the attachment point with their static shear,
    anti-roll bars on the exact stroke difference, rods as springs between their end
    points (a rod's bracket moves with the frame points by the bilinear weights), gravity
    at the CG.
    """
    t, R = np.asarray(q[:3]), _rotation(*q[3:])
    force = np.array([0.0, 0.0, -p.mass * p.gravity])
    moment = np.zeros(3)
    frame = p.frame_points if frame_points is None else frame_points
    strokes = [
        np.linalg.norm(t + R @ E0 - G) - m.length
        for m, E0, G in zip(p.mounts, p.positions, frame, strict=True)
    ]
    bar = np.zeros(4)
    for b in p.anti_roll_bars:
        left, right = b.mounts
        torque = b.torsional_stiffness * (strokes[left] - strokes[right]) / b.arm_length
        bar[left] -= torque / b.arm_length
        bar[right] += torque / b.arm_length
    for i, (mount, E0, G, G0, f0) in enumerate(
        zip(p.mounts, p.positions, frame, p.frame_points, p.static_loads, strict=True)
    ):
        arm = R @ E0
        E = t + arm
        d = E - G
        length = np.linalg.norm(d)
        F = (mount.spring.force(length - mount.length, f0) + bar[i]) * d / length
        slip = (E - E0) - (G - G0)  # bushing deflection: cab point relative to frame point
        shear = p.static_bushing_loads[i]
        F += np.array([shear[0], shear[1], 0.0])
        F += -mount.bushing_stiffness * np.array([slip[0], slip[1], 0.0])
        force += F
        moment += np.cross(arm, F)
    moved = np.asarray(frame) - p.frame_points
    for rod, w in zip(p.rods, p.rod_frame_weights, strict=True):
        arm = R @ np.asarray(rod.cab_point)
        d = t + arm - (np.asarray(rod.frame_point) + w @ moved)
        length = np.linalg.norm(d)
        F = -rod.stiffness * (length - rod.length) * d / length
        force += F
        moment += np.cross(arm, F)
    return np.concatenate([force, moment])


@pytest.mark.parametrize(
    "cab",
    [
        CabParams.default(),  # asymmetric, air bellows
        mixed_cab(),
        linked_cab(),  # tilted mounts with bushing shear, anti-roll bars, rods
    ],
    ids=["default", "mixed-springs", "linked"],
)
def test_general_stiffness_equals_finite_differences_of_exact_forces(cab):
    """K = -d(wrench)/dq at the design pose; the pose is an equilibrium.

    Central differences with h = 1e-6 m/rad: truncation ~h^2 f''' and round-off
    ~eps |F| / h ~ 1e-6 N/m against entries of 1e3..1e6, so 1e-6 of max |K| is ample.
    """
    np.testing.assert_allclose(_wrench(cab, np.zeros(6)), 0.0, atol=1e-9)
    h = 1e-6
    K_fd = np.empty((6, 6))
    for j in range(6):
        dq = np.zeros(6)
        dq[j] = h
        K_fd[:, j] = -(_wrench(cab, dq) - _wrench(cab, -dq)) / (2 * h)
    K = linear.general_model(cab).stiffness
    np.testing.assert_allclose(K, K_fd, atol=1e-6 * np.abs(K).max())
    np.testing.assert_allclose(K, K.T, atol=1e-9 * np.abs(K).max())


@pytest.mark.parametrize("cab", [CabParams.default(), linked_cab()], ids=["default", "linked"])
def test_frame_inputs_equal_finite_differences_of_exact_forces(cab):
    """B_g = d(wrench)/d(frame displacement): move one frame point, difference the forces."""
    Bg = linear.general_model(cab).frame_stiffness
    h = 1e-6
    for i in range(4):
        for a in range(3):
            col = 3 * i + a

            def moved(step, i=i, a=a):
                G = np.array(cab.frame_points)
                G[i, a] += step
                return _wrench(cab, np.zeros(6), G)

            fd = (moved(h) - moved(-h)) / (2 * h)
            np.testing.assert_allclose(Bg[:, col], fd, atol=1e-6 * np.abs(Bg).max())


def test_rigid_frame_translation_carries_the_cab_along():
    """Static gain: the frame moving as a whole moves the cab as a whole, no stroke."""
    sys = linear.general_state_space(CabParams.default())
    dc = sys.dcgain()
    outs = sys.output_labels
    for axis in ("x", "y", "z"):
        cols = [sys.input_labels.index(f"frame_{axis}_{m}") for m in models.MOUNT_NAMES]
        response = dc[:, cols].sum(axis=1)
        for d in DOF:
            assert response[outs.index(d)] == pytest.approx(float(d == axis), abs=1e-9)
        for m in models.MOUNT_NAMES:
            assert response[outs.index(f"stroke_{m}")] == pytest.approx(0.0, abs=1e-9)


def test_subsystems_are_the_blocks_of_eq10():
    p = paper_cab(9.81)
    blocks = linear.subsystems(p)
    assert set(blocks) == {"vertical", "yaw", "longitudinal_pitch", "lateral_roll"}
    assert blocks["lateral_roll"].state_labels == ["y", "theta", "v_y", "omega_x"]
    assert blocks["vertical"].input_labels[0] == "F_z"
    assert "frame_z_rear_left" in blocks["lateral_roll"].input_labels
    assert "frame_x_rear_left" not in blocks["lateral_roll"].input_labels
    full = linear.state_space(p)
    poles = np.sort_complex(np.concatenate([b.poles() for b in blocks.values()]))
    np.testing.assert_allclose(poles, np.sort_complex(full.poles()), rtol=1e-10)


def test_subsystem_seat_accelerations_superpose_to_the_full_model():
    p = CabParams.default()
    blocks = linear.subsystems(p)
    full = linear.state_space(p)
    jw = 2j * np.pi * np.array([0.3, 1.0, 4.0])
    for inp in ("frame_z_front_left", "frame_vy_rear_right"):
        for out in ("seat_acceleration_x", "seat_acceleration_y", "seat_acceleration_z"):
            total = 0
            for b in blocks.values():
                if inp in b.input_labels:
                    G = b.horner(jw)
                    total = total + G[b.output_labels.index(out), b.input_labels.index(inp)]
            G = full.horner(jw)[full.output_labels.index(out), full.input_labels.index(inp)]
            np.testing.assert_allclose(total, G, rtol=1e-10, atol=1e-12)


def test_lateral_roll_undamped_frequencies_solve_the_characteristic_polynomial():
    """w^4 - (l2^2 + l4^2) w^2 + l2^2 l4^2 - (4 cxy z0)^2 / (M Jx) = 0 for the y-theta block."""
    p = CabParams.symmetric(M, JX, JY, JZ, X0, Y0, Z0, CZ, 0.0, CXY, 0.0, gravity=0.0)
    lam = linear.natural_frequencies(p)
    a, b = lam["lambda2"] ** 2, lam["lambda4"] ** 2
    coupling = (4 * CXY * Z0) ** 2 / (M * JX)
    w2 = np.roots([1.0, -(a + b), a * b - coupling])
    block = linear.subsystems(p)["lateral_roll"]
    wn, zeta, _ = control.damp(block, doprint=False)
    np.testing.assert_allclose(np.sort(wn**2)[::2], np.sort(w2), rtol=1e-9)  # one per pair
    np.testing.assert_allclose(zeta, 0.0, atol=1e-12)


def test_second_order_rejects_unknown_model():
    with pytest.raises(ValueError, match="model = 'linear'"):
        linear.second_order(CabParams.default(), "linear")


@pytest.mark.parametrize(
    "cab",
    [CabParams.default(), mixed_cab(), linked_cab(), bare_cab(), paper_cab(9.81)],
    ids=["default", "mixed-springs", "linked", "bare", "paper"],
)
def test_general_matrices_are_the_general_models_numbers_bit_for_bit(cab):
    """What the RK4 step check reads (general_matrices, without the frame inputs and output
    maps) is the general model's mass, stiffness and damping to the bit, and the linkage
    terms are the same with or without their frame inputs."""
    model = linear.general_model(cab)
    for got, expected in zip(
        models.general_matrices(cab), (model.mass, model.stiffness, model.damping), strict=True
    ):
        assert np.array_equal(got, expected)
    full, coordinates = models.linkage_matrices(cab), models._linkage(cab, frame=False)
    assert set(coordinates) == {"K", "D"}
    for name in ("K", "D"):
        assert np.array_equal(full[name], coordinates[name])


def test_design_matrices_are_each_cabs_own_bit_for_bit():
    """design_matrices of cabs of different linkages (bars, rods, none), mixed, stack each
    cab's general_matrices and stroke map to the bit, in the order given."""
    cabs = [linked_cab(), CabParams.default(), bare_cab(), mixed_cab(), paper_cab(9.81)]
    cabs += [dataclasses.replace(c, mass=1.1 * c.mass) for c in cabs]
    stacked = models.design_matrices(cabs)
    for i, cab in enumerate(cabs):
        own = (*models.general_matrices(cab), models.stroke_maps(cab)[0])
        for got, expected in zip(stacked, own, strict=True):
            assert np.array_equal(got[i], expected)


def _cross_matrix(r) -> np.ndarray:
    """``[r]x``: ``[r]x v = r x v``."""
    x, y, z = r
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def test_general_state_matrix_equals_the_documented_assembly_by_hand():
    """Without gravity (no preload) the general model is ``M q'' + D q' + K q = 0`` with
    ``K = sum J_i^T (c n n^T + c_xy P_h) J_i`` and ``D = sum J_i^T (k_z n n^T + k_xy P_h)
    J_i``, ``J_i = [I, -[r_i]x]``, plus ``k s s^T`` for each bar (``s`` the axle's stroke
    difference) and rod (``s`` its elongation): assembled here mount by mount from the
    documented formulas, on the linked cab (tilted mounts, two bars, damped rods, mixed
    springs) given a product of inertia. The state matrix and python-control's poles agree
    to round-off (1e-12 relative: a few operations on entries of 1e2..1e4 per kg)."""
    base = linked_cab()
    inertia = ((1490.0, 0.0, -120.0), (0.0, 1273.0, 15.0), (-120.0, 15.0, 1476.4))
    cab = dataclasses.replace(base, gravity=0.0, inertia=inertia)
    mass = np.zeros((6, 6))
    mass[:3, :3] = cab.mass * np.eye(3)
    mass[3:, 3:] = np.array(inertia)
    K, D = np.zeros((6, 6)), np.zeros((6, 6))
    horizontal = np.diag([1.0, 1.0, 0.0])
    strokes = []
    for mount, load in zip(cab.mounts, cab.static_loads, strict=True):
        n = np.asarray(mount.axis) / np.linalg.norm(mount.axis)
        J = np.hstack([np.eye(3), -_cross_matrix(mount.position)])
        c = mount.spring.tangent_stiffness(load)
        K += J.T @ (c * np.outer(n, n) + mount.bushing_stiffness * horizontal) @ J
        D += J.T @ (mount.damping * np.outer(n, n) + mount.bushing_damping * horizontal) @ J
        strokes.append(n @ J)
    for bar in cab.anti_roll_bars:
        left, right = (0, 1) if bar.axle == "front" else (2, 3)
        s = strokes[left] - strokes[right]
        K += bar.torsional_stiffness / bar.arm_length**2 * np.outer(s, s)
    for rod in cab.rods:
        a, b = np.asarray(rod.cab_point), np.asarray(rod.frame_point)
        s = (a - b) / np.linalg.norm(a - b) @ np.hstack([np.eye(3), -_cross_matrix(a)])
        K += rod.stiffness * np.outer(s, s)
        D += rod.damping * np.outer(s, s)
    inverse = np.linalg.inv(mass)
    A = np.block([[np.zeros((6, 6)), np.eye(6)], [-inverse @ K, -inverse @ D]])
    plant = linear.general_state_space(cab)
    np.testing.assert_allclose(plant.A, A, rtol=0, atol=1e-12 * np.abs(A).max())
    np.testing.assert_allclose(
        np.sort_complex(control.poles(plant)), np.sort_complex(np.linalg.eigvals(A)), rtol=1e-9
    )


@pytest.mark.parametrize(
    "function",
    [
        models.natural_frequencies,
        models.state_space,
        models.subsystems,
        models.general_state_space,
        linear.coupled_modes,
        linear.damping_locus,
        linear.transmissibility,
    ],
    ids=lambda f: f.__name__,
)
@pytest.mark.parametrize("params", [None, "default", {}], ids=["None", "str", "dict"])
def test_the_linear_cab_refuses_what_is_not_a_cab_by_name(function, params):
    with pytest.raises(TypeError, match=r"params = .*: expected a CabParams"):
        function(params)


def test_an_unknown_linear_model_is_a_parameter_error_listing_the_models():
    p = CabParams.default()
    for call in (
        lambda: linear.coupled_modes(p, "eq11"),
        lambda: linear.damping_locus(p, 3, model="eq11"),
        lambda: linear.transmissibility(p, n=3, model=["general"]),
    ):
        with pytest.raises(ParameterError, match=r"model = .*: must be one of general, eq10"):
            call()
    assert linear.coupled_modes(p, "Eq10").to_dict() == linear.coupled_modes(p, "eq10").to_dict()
