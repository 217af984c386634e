"""Quantities with their units, and the warnings for values in the wrong unit."""

from __future__ import annotations

import math
import warnings

import pytest

from cabctl import CabParams
from cabctl.core.errors import ImplausibleValueWarning, ParameterError
from cabctl.core.units import UNITS, parse_quantity
from cabctl.excitation import parse_excitation


@pytest.mark.parametrize(
    ("text", "unit", "value"),
    [
        ("60", "m/s", 60.0),
        ("60km/h", "m/s", 60 / 3.6),
        ("60 km/h", "m/s", 60 / 3.6),
        ("16.7m/s", "km/h", 16.7 * 3.6),
        ("35mm", "m", 0.035),
        ("3.5cm", "m", 0.035),
        ("500ms", "s", 0.5),
        ("2min", "s", 120.0),
        ("90deg", "rad", math.pi / 2),
        ("4.8kN s/m", "N s/m", 4800.0),
        ("2.3l", "m^3", 0.0023),
        ("1e-3m", "m", 1e-3),
        ("1.32Hz", "Hz", 1.32),
    ],
)
def test_a_number_with_its_unit_is_converted_to_the_fields_unit(text, unit, value):
    assert parse_quantity(text, unit, "x") == pytest.approx(value, rel=1e-12)


@pytest.mark.parametrize(
    ("text", "unit", "message"),
    [
        ("35furlong", "m", r"unknown unit 'furlong'; for \[m\] write one of m, mm, cm, km"),
        ("1km/h", "Hz", r"km/h is not a unit of \[Hz\]"),
        ("3m", "-", r"m is not a unit of \[-\]"),
        ("fast", "m/s", r"expected a number \[m/s\]"),
    ],
)
def test_a_unit_of_another_dimension_is_refused(text, unit, message):
    with pytest.raises(ParameterError, match=message):
        parse_quantity(text, unit, "x")


def test_every_unit_has_a_dimension_and_a_positive_factor():
    for spelling, (dimension, factor) in UNITS.items():
        assert spelling == spelling.lower() and dimension and factor > 0, spelling


def test_specs_take_values_with_units():
    kmh = parse_excitation("road:class=C,speed=60km/h,seed=1")
    assert kmh == parse_excitation("road:class=C,speed_kmh=60,seed=1")
    assert parse_excitation("sine:amplitude=35mm,frequency=1.32").amplitude_m == 0.035
    with pytest.raises(ParameterError, match=r"sine.frequency = '1km/h': km/h is not a unit"):
        parse_excitation("sine:amplitude=3mm,frequency=1km/h")


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        ("road:class=C,speed=60", r"road.speed = 60 \[m/s\] is above 50 m/s"),
        ("bump:height=0.04,length=0.6,speed=80", r"bump.speed = 80 \[m/s\] is above 50"),
        ("sine:amplitude=35,frequency=1", r"sine.amplitude = 35 \[m\] is above 0.2 m"),
    ],
)
def test_a_value_in_the_wrong_unit_most_likely_warns(spec, message):
    with pytest.warns(ImplausibleValueWarning, match=message):
        parse_excitation(spec)


def test_plausible_values_do_not_warn():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        parse_excitation("road:class=C,speed=60km/h")
        parse_excitation("road:class=C,speed=16.7")
        parse_excitation("sine:amplitude=0.035,frequency=1.32")


def test_a_parameter_file_with_damping_in_kn_s_per_m_warns(tmp_path):
    path = tmp_path / "cab.toml"
    path.write_text("[mounts.front_left]\ndamping = 4.8\n", encoding="utf-8")
    with pytest.warns(ImplausibleValueWarning, match=r"mount front_left: damping = 4.8 \[N s/m\]"):
        cab = CabParams.from_toml(path)
    assert cab.mounts[0].damping == 4.8  # accepted, as written
    path.write_text("[mounts.front_left]\ndamping = 4800\n", encoding="utf-8")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        CabParams.from_toml(path)
