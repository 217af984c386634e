"""The truck chassis description: the built-in trucks, validation with field, value and unit,
the TOML round trip, and the uniform-frame mode shapes against a lumped-mass beam."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy import linalg

from cabctl import CabParams, ParameterError
from cabctl.cab.ranges import TRUCK_RANGES, ranges_table
from cabctl.cab.truck import (
    Axle,
    FrameMode,
    TruckParams,
    uniform_bending_shape,
    uniform_torsion_shape,
)

BUILT_IN = {"6x4": TruckParams.default, "4x2": TruckParams.two_axle, "filter": TruckParams.filter}


@pytest.mark.parametrize("name", list(BUILT_IN))
def test_toml_round_trip_gives_an_equal_truck(name, tmp_path):
    truck = BUILT_IN[name]()
    path = tmp_path / "truck.toml"
    truck.save(path)
    assert TruckParams.from_toml(path) == truck


def test_toml_keys_left_out_keep_the_default_and_lists_replace_it(tmp_path):
    path = tmp_path / "t.toml"
    path.write_text('name = "loaded"\nframe_mass = 20000.0\n', encoding="utf-8")
    truck = TruckParams.from_toml(path)
    assert truck == dataclasses.replace(TruckParams.default(), name="loaded", frame_mass=20e3)
    two = TruckParams.two_axle().to_mapping()
    assert TruckParams.from_mapping(two) == TruckParams.two_axle()


def test_annotated_toml_quotes_units_and_ranges():
    text = TruckParams.default().to_toml()
    assert "frame_mass = 16000.0" in text and "[kg]" in text
    assert "range 50 .. 5000" in text  # the axle mass's range
    assert "[[modes]]" in text and "[[axles]]" in text
    assert "`tyre_stiffness`" in ranges_table(TRUCK_RANGES)


def _axle(**changes):
    base = dict(
        name="a",
        x=0.0,
        mass=700.0,
        tyre_stiffness=9e5,
        tyre_damping=1e3,
        suspension_stiffness=3e5,
        suspension_damping=1e4,
    )
    return Axle(**{**base, **changes})


@pytest.mark.parametrize(
    ("changes", "match"),
    [
        ({"mass": 0.0}, r"axles\.a\.mass = 0\.0 \[kg\]: must be between 50 kg"),
        ({"tyre_stiffness": -1.0}, r"tyre_stiffness = -1\.0 \[N/m\]"),
        (
            {"suspension_stiffness": float("nan")},
            r"suspension_stiffness = nan \[N/m\]: must be finite",
        ),
        ({"track": 9.0}, r"track = 9\.0 \[m\]: must be between 0\.5 m and 3\.5 m"),
        ({"x": 30.0}, r"x = 30\.0 \[m\]: must be in magnitude"),
        ({"name": ""}, r"axles\.name = '': expected a non-empty name"),
    ],
)
def test_bad_axle_values_name_field_value_and_unit(changes, match):
    with pytest.raises(ParameterError, match=match):
        _axle(**changes)


def test_bad_truck_layouts_are_refused():
    t = TruckParams.default()
    with pytest.raises(ParameterError, match=r"axles\.rear1\.x .* must lie behind axles\.front\.x"):
        dataclasses.replace(
            t, axles=(t.axles[0], dataclasses.replace(t.axles[1], x=1.0), t.axles[2])
        )
    with pytest.raises(ParameterError, match="two axles named 'rear1'"):
        dataclasses.replace(
            t, axles=(t.axles[0], t.axles[1], dataclasses.replace(t.axles[2], name="rear1"))
        )
    with pytest.raises(
        ParameterError, match=r"modes\.torsion\.axle_shapes: 3 seat pairs for 2 axles"
    ):
        dataclasses.replace(t, axles=t.axles[:2])
    with pytest.raises(ParameterError, match=r"frame_mass = -1\.0 \[kg\]"):
        dataclasses.replace(t, frame_mass=-1.0)
    with pytest.raises(ParameterError, match="expected at least one Axle"):
        dataclasses.replace(t, axles=(), modes=())
    with pytest.raises(ParameterError, match=r"modes\.bending\.damping_ratio = 0\.9 \[-\]"):
        dataclasses.replace(t.modes[1], damping_ratio=0.9)
    with pytest.raises(ParameterError, match=r"mount_shapes = .*expected 4 values"):
        dataclasses.replace(t.modes[1], mount_shapes=(1.0, 2.0))


def test_bad_toml_is_refused_with_the_path_and_the_closest_key(tmp_path):
    path = tmp_path / "t.toml"
    path.write_text("frame_mas = 1.0\n", encoding="utf-8")
    with pytest.raises(
        ParameterError, match=r"t\.toml: unknown key 'frame_mas'; did you mean 'frame_mass'"
    ):
        TruckParams.from_toml(path)
    path.write_text('[[axles]]\nname = "front"\n', encoding="utf-8")
    with pytest.raises(ParameterError, match=r"axles\[0\]: needs x, mass"):
        TruckParams.from_toml(path)
    path.write_text("frame_mass = 'heavy'\n", encoding="utf-8")
    with pytest.raises(ParameterError, match=r"frame_mass = 'heavy': expected a number \[kg\]"):
        TruckParams.from_toml(path)


def test_mount_points_place_the_cab_over_the_chassis():
    t, p = TruckParams.default(), CabParams.default()
    points = t.mount_points(p)
    assert points[:, 0] == pytest.approx(t.cab_x + p.frame_points[:, 0], abs=1e-15)
    assert points[:, 1] == pytest.approx(p.frame_points[:, 1], abs=1e-15)
    assert t.wheelbase == pytest.approx(5.15)
    assert t.wheel_names[:2] == ("front_left", "front_right")


# --------------------------------------------------------------- uniform frame vs a beam
def _beam_modes(n_elements: int, length: float):
    """Free-free modes of a uniform Euler-Bernoulli beam (cubic Hermite elements, consistent
    mass, unit mass per length and unit EI) and of a uniform torsion shaft (linear elements):
    an independent discretisation solved by eigen decomposition."""
    h = length / n_elements
    ke = (
        np.array(
            [
                [12, 6 * h, -12, 6 * h],
                [6 * h, 4 * h * h, -6 * h, 2 * h * h],
                [-12, -6 * h, 12, -6 * h],
                [6 * h, 2 * h * h, -6 * h, 4 * h * h],
            ]
        )
        / h**3
    )
    me = (
        np.array(
            [
                [156, 22 * h, 54, -13 * h],
                [22 * h, 4 * h * h, 13 * h, -3 * h * h],
                [54, 13 * h, 156, -22 * h],
                [-13 * h, -3 * h * h, -22 * h, 4 * h * h],
            ]
        )
        * h
        / 420
    )
    n = 2 * (n_elements + 1)
    K, M = np.zeros((n, n)), np.zeros((n, n))
    kt, mt = np.zeros((n_elements + 1,) * 2), np.zeros((n_elements + 1,) * 2)
    for e in range(n_elements):
        i = slice(2 * e, 2 * e + 4)
        K[i, i] += ke
        M[i, i] += me
        j = slice(e, e + 2)
        kt[j, j] += np.array([[1, -1], [-1, 1]]) / h
        mt[j, j] += np.array([[2, 1], [1, 2]]) * h / 6
    wb, vb = linalg.eigh(K, M)
    wt, vt = linalg.eigh(kt, mt)
    return (wb[2], vb[0::2, 2]), (wt[1], vt[:, 1]), M[0::2, 0::2], mt


def test_uniform_shapes_match_a_lumped_beam_at_the_cab_mounts():
    """The first free-free bending and torsion shapes of :func:`uniform_bending_shape` /
    :func:`uniform_torsion_shape` at the default truck's cab-mount frame points and spring
    seats, against a 200-element beam. Discretisation error of the shapes with 200 cubic
    elements is ~1e-8, of linear torsion elements O(h^2) ~ 1e-4: tolerance 1e-3. The
    generalized masses (m / 4 and J / (2 r^2)) to 1e-3 likewise; the frequency parameters
    beta L = 4.7300 and pi to 1e-4."""
    length, front = 8.6, 1.4
    (wb2, shape_b), (wt2, shape_t), mass_b, mass_t = _beam_modes(200, length)
    nodes = front - np.linspace(0.0, length, 201)
    assert (wb2 * length**4) ** 0.25 == pytest.approx(4.730040745, rel=1e-4)
    assert np.sqrt(wt2) * length == pytest.approx(np.pi, rel=1e-4)
    shape_b = shape_b / shape_b[0]
    shape_t = shape_t / shape_t[0]
    t, p = TruckParams.default(), CabParams.default()
    points = t.mount_points(p)
    xs = np.concatenate([points[:, 0], [a.x for a in t.axles]])
    beam_b = np.interp(-xs, -nodes, shape_b)  # nodes run front to back
    beam_t = np.interp(-xs, -nodes, shape_t)
    assert uniform_bending_shape(xs, front, length) == pytest.approx(beam_b, abs=1e-3)
    ref_y = 0.5
    ys = np.concatenate([points[:, 1], np.full(3, ref_y)])
    assert uniform_torsion_shape(xs, ys, front, length, ref_y) == pytest.approx(
        ys / ref_y * beam_t, abs=1e-3
    )
    # generalized masses of the shapes, for unit mass per length / unit roll inertia per length
    assert shape_b @ mass_b @ shape_b == pytest.approx(length / 4, rel=1e-3)
    assert shape_t @ mass_t @ shape_t == pytest.approx(length / 2, rel=1e-3)
    # and the default truck's modal data is these shapes at its points
    torsion, bending = t.modes
    assert bending.mount_shapes == pytest.approx(beam_b[:4], abs=1e-3)
    assert bending.modal_mass == pytest.approx(t.frame_mass / 4)
    assert torsion.mount_shapes == pytest.approx(points[:, 1] / ref_y * beam_t[:4], abs=1e-3)
    assert torsion.modal_mass == pytest.approx(t.frame_roll_inertia / (2 * ref_y**2))


def test_frame_mode_shapes_are_refused_for_a_one_axle_truck():
    f = TruckParams.filter()
    mode = FrameMode("torsion", 5.0, 0.03, 100.0, ((1.0, -1.0),), (1.0, -1.0, 1.0, -1.0))
    with pytest.raises(ParameterError, match="one-axle truck"):
        dataclasses.replace(f, modes=(mode,))


def test_built_in_trucks_take_their_mode_shapes_at_a_given_cabs_mounts():
    cab = CabParams.symmetric(x0=0.7)
    truck = TruckParams.default(cab)
    points = truck.mount_points(cab)
    bending = truck.modes[1]
    assert bending.mount_shapes == pytest.approx(uniform_bending_shape(points[:, 0], 1.4, 8.6))
    assert truck.modes[0].axle_shapes == TruckParams.default().modes[0].axle_shapes
    assert TruckParams.two_axle(CabParams.default()) == TruckParams.two_axle()
