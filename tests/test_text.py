"""Tests of cabctl.core.text.format_table: widths, alignment, formats, headers and rules, and the
layouts of the tables cabctl prints."""

from __future__ import annotations

import doctest

import numpy as np
import pytest

from cabctl import ParameterError
from cabctl.core import text
from cabctl.core.text import Column, format_table


def test_docstring_example():
    assert doctest.testmod(text).failed == 0


def test_auto_width_is_the_widest_of_title_and_cells():
    table = format_table(
        [Column("name"), Column("value", align=">", fmt=".2f")],
        [("a", 1.0), ("longer name", 123.456)],
        sep=" | ",
    )
    assert table.split("\n") == [
        "name        |  value",
        "a           |   1.00",
        "longer name | 123.46",
    ]


def test_fixed_width_is_a_minimum_and_never_cuts():
    table = format_table([Column("x", 3, ">", "d")], [(5,), (123456,)], header=False)
    assert table.split("\n") == ["  5", "123456"]


def test_width_zero_pads_nothing_and_gap_overrides_sep():
    table = format_table(
        [Column("a", 4), Column("ragged", 0, gap="   ")], [("x", "long text"), ("y", "")]
    )
    assert table.split("\n") == ["a      ragged", "x      long text", "y      "]


def test_centred_and_missing_values():
    table = format_table(
        [Column("k", 5, "^"), Column("f [Hz]", align=">", fmt=".1f", missing="n/a")],
        [("a", None), ("b", 2.25)],
        sep=" ",
    )
    assert table.split("\n") == ["  k   f [Hz]", "  a      n/a", "  b      2.2"]


def test_callable_format_gets_the_whole_value():
    table = format_table(
        [Column("range", 14, ">", lambda v: f"{v[0]:.1f} .. {v[1]:.1f}")],
        [((1.0, 2.5),)],
        header=False,
    )
    assert table == "    1.0 .. 2.5"


def test_multi_line_header_blank_below_shorter_titles():
    table = format_table(
        [Column("motion", 8), Column(("f_n [Hz]", "k_min"), 10, ">"), Column("f [Hz]\nk_max")],
        [("roll", "0.42", "0.43")],
        sep=" ",
    )
    assert table.split("\n") == [
        "motion     f_n [Hz] f [Hz]",
        "              k_min k_max ",
        "roll           0.42 0.43  ",
    ]


def test_rules_and_strip():
    columns = [Column("a"), Column("bb", align=">")]
    rows = [("xyz", 1)]
    header = format_table(columns, rows, sep="  ", rule="header", rule_char="=")
    assert header.split("\n")[1] == "=" * len("a    bb")
    per_column = format_table(columns, rows, sep="  ", rule="columns")
    assert per_column.split("\n")[1] == "---  --"
    ragged = format_table([Column("a", 6), Column("b", 0, gap=" ")], [("x", "")], strip=True)
    assert ragged.split("\n") == ["a      b", "x"]


def test_title_lines_come_first_as_given():
    table = format_table([Column("a")], [("1",)], title=["first  ", "second"])
    assert table.split("\n") == ["first  ", "second", "a", "1"]


def test_no_rows_gives_header_only():
    assert format_table([Column("a", 3), Column("b", align=">")], [], rule="header") == (
        "a  b\n----"
    )


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: Column("a", align="right"), r"align = 'right': must be one of <, >, \^"),
        (lambda: Column("a", width=-1), r"width = -1 \[characters\]: expected None or an int"),
        (lambda: Column("a", width=2.5), r"width = 2\.5 \[characters\]"),
        (lambda: Column("a", fmt=3), r"fmt = 3: expected a format specification or a function"),
        (
            lambda: format_table([Column("a"), Column("b")], [("x", 1), ("y",)]),
            r"rows\[1\]: 1 values for 2 columns",
        ),
        (
            lambda: format_table([Column("a")], [], rule="dashes"),
            r"rule = 'dashes': must be one of header, columns",
        ),
        (lambda: format_table([], []), r"columns = \(\): expected one or more Column"),
        (lambda: format_table(["a"], []), r"expected one or more Column"),
    ],
)
def test_invalid_input(call, match):
    with pytest.raises(ParameterError, match=match):
        call()


# ------------------------------------------------------------------- cabctl's layouts
#: A metrics table in the layout of the damper-law comparison: the law name in 22
#: characters, right-aligned numbers, no separators, a title line, a header and a dashed rule
#: as long as the header.
COMPARISON_COLUMNS = (
    Column("law", 22),
    Column("roll [deg]", 11, ">", ".3f"),
    Column("pitch [deg]", 12, ">", ".3f"),
    Column("stroke [mm]", 12, ">", ".1f"),
    Column("a_w [m/s2]", 11, ">", ".3f"),
    Column("VDV", 8, ">", ".3f"),
    Column("raised", 8, ">", ".0%"),
)

METRICS = {
    "passive (k_min)": {
        "peak_roll_rad": 0.0523,
        "peak_pitch_rad": 0.0101,
        "max_mount_stroke_m": 0.04127,
        "seat_weighted_rms_m_s2": 0.8123,
        "vdv_m_s1_75": 2.3456,
        "k_z_raised_fraction": 0.0,
    },
    "lyapunov detector (the long name)": {
        "peak_roll_rad": -0.001,
        "peak_pitch_rad": 0.12345,
        "max_mount_stroke_m": 0.1,
        "seat_weighted_rms_m_s2": 12.5,
        "vdv_m_s1_75": 0.0,
        "k_z_raised_fraction": 1.0,
    },
    "skyhook": {
        "peak_roll_rad": 0.02,
        "peak_pitch_rad": 0.005,
        "max_mount_stroke_m": 0.0123,
        "seat_weighted_rms_m_s2": 0.4,
        "vdv_m_s1_75": 1.0,
        "k_z_raised_fraction": 0.337,
    },
}


def _comparison_by_hand(title: str, metrics: dict) -> str:
    """The layout written out with f-strings, as the comparison table prints it."""
    head = (
        f"{'law':<22}{'roll [deg]':>11}{'pitch [deg]':>12}{'stroke [mm]':>12}"
        f"{'a_w [m/s2]':>11}{'VDV':>8}{'raised':>8}"
    )
    lines = [title, head, "-" * len(head)]
    for name, m in metrics.items():
        lines.append(
            f"{name:<22}{np.degrees(m['peak_roll_rad']):>11.3f}"
            f"{np.degrees(m['peak_pitch_rad']):>12.3f}{1e3 * m['max_mount_stroke_m']:>12.1f}"
            f"{m['seat_weighted_rms_m_s2']:>11.3f}{m['vdv_m_s1_75']:>8.3f}"
            f"{m['k_z_raised_fraction']:>8.0%}"
        )
    return "\n".join(lines)


def test_comparison_layout_equals_the_hand_written_one():
    title = "parametric_roll: frame torsion at twice the roll frequency"
    rows = [
        (
            name,
            np.degrees(m["peak_roll_rad"]),
            np.degrees(m["peak_pitch_rad"]),
            1e3 * m["max_mount_stroke_m"],
            m["seat_weighted_rms_m_s2"],
            m["vdv_m_s1_75"],
            m["k_z_raised_fraction"],
        )
        for name, m in METRICS.items()
    ]
    table = format_table(COMPARISON_COLUMNS, rows, title=title, rule="header")
    assert table == _comparison_by_hand(title, METRICS)
    lines = table.split("\n")
    assert lines[1] == (
        "law                    roll [deg] pitch [deg] stroke [mm] a_w [m/s2]     VDV  raised"
    )
    assert lines[2] == "-" * 84
    assert lines[3] == (
        "passive (k_min)             2.997       0.579        41.3      0.812   2.346      0%"
    )
    assert lines[4].startswith("lyapunov detector (the long name)     -0.057 ")  # not cut
    assert lines[5].endswith("     34%")


def test_mode_table_layout():
    """The coupled-mode table: fixed widths, a ragged participation column after three
    blanks, a dashed rule as long as the header."""
    columns = (
        Column("motion", 13),
        Column("f_n [Hz]", 9, ">", ".3f"),
        Column("f_d [Hz]", 9, ">", ".3f"),
        Column("zeta [-]", 10, ">", ".3f"),
        Column("participation", 0, gap="   "),
    )
    table = format_table(
        columns, [("roll", 0.4244, 0.3931, 0.3777, "roll 52%, lateral 48%")], rule="header"
    )
    assert table.split("\n") == [
        "motion        f_n [Hz] f_d [Hz]  zeta [-]   participation",
        "-" * 57,
        "roll             0.424    0.393     0.378   roll 52%, lateral 48%",
    ]
