"""Tests of cabctl.linear.ratios: Table 1 adverse frequency ratios and their detuning.

The natural frequencies are picked by hand (a dict in rad/s) so that the relations that hold,
and their detuning, are known exactly. Detuning is compared to 1e-9 % (pure arithmetic, only
round-off).
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
import textwrap

import pytest
from conftest import lam_hz

from cabctl import CabParams, ParameterError
from cabctl.linear.models import natural_frequencies
from cabctl.linear.ratios import (
    DEFAULT_SOURCES,
    RELATIONS,
    AdverseRatios,
    ExcitationSource,
    adverse_ratios,
    parse_source,
    relations,
)

TWO_PI = 2.0 * math.pi


def by_relation(result: AdverseRatios, label: str):
    return [m for m in result.matches if m.relation == label]


# ------------------------------------------------------------------- the relations data
def test_relations_are_table_1_plus_two_parametric():
    kinds = [r.kind for r in RELATIONS]
    assert kinds.count("external") == 13
    assert kinds.count("internal") == 2
    assert kinds.count("parametric") == 2
    labels = [r.label for r in RELATIONS]
    assert len(set(labels)) == len(labels)
    for label in (
        "lambda4 + lambda5 ≈ omega_s",
        "|2 lambda4 - lambda5| ≈ omega_s",
        "lambda4 ≈ 2 omega_s",
        "lambda4 ≈ 2 lambda2",
        "lambda5 ≈ 2 lambda1",
        "2 lambda4 ≈ omega_s",
        "2 lambda5 ≈ omega_s",
    ):
        assert label in labels
    assert all("NOT in Table 1" in r.note for r in RELATIONS if r.kind == "parametric")
    assert all(r.kind != "parametric" for r in relations(include_parametric=False))


@pytest.mark.parametrize(
    ("label", "expected_hz", "k"),
    [
        ("lambda3 ≈ omega_s", 0.7, 1),
        ("lambda4 ≈ 2 omega_s", 1.0, 2),
        ("lambda4 + lambda5 ≈ omega_s", 2.5, 1),
        ("|lambda4 - lambda5| ≈ 2 omega_s", 0.5, 2),
        ("lambda4 + 2 lambda5 ≈ omega_s", 4.0, 1),
        ("2 lambda4 + lambda5 ≈ omega_s", 3.5, 1),
        ("|2 lambda4 - lambda5| ≈ omega_s", 0.5, 1),
        ("|lambda4 - 2 lambda5| ≈ omega_s", 2.0, 1),
        ("2 lambda5 ≈ omega_s", 3.0, 1),
    ],
)
def test_combination_values(label, expected_hz, k):
    rel = next(r for r in RELATIONS if r.label == label)
    assert rel.combination(lam_hz()) / TWO_PI == pytest.approx(expected_hz, rel=1e-12)
    assert rel.multiple == k


# -------------------------------------------------------------------- adverse_ratios
def test_exact_combination_resonance_is_the_only_match():
    # lambda4 + lambda5 = 1.0 + 1.5 = 2.5 Hz; no other relation is within 10 % of 2.5 Hz
    # (nearest: 2 lambda5 = 3 Hz, +20 %; 2 lambda4 = 2 Hz, -20 %).
    result = adverse_ratios(lam_hz(), sources=[ExcitationSource("shaker", 2.5)])
    assert len(result.matches) == 1
    m = result.matches[0]
    assert m.relation == "lambda4 + lambda5 ≈ omega_s"
    assert m.kind == "external"
    assert m.source == "shaker"
    assert m.source_frequency_hz == 2.5
    assert m.combination_hz == pytest.approx(2.5, rel=1e-12)
    assert m.detuning_percent == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize(("ratio", "expected"), [(1.05, 5.0), (0.95, -5.0)])
def test_detuning_has_magnitude_and_sign(ratio, expected):
    # L = ratio * omega_s: delta = (L - omega_s) / omega_s = ratio - 1.
    source = ExcitationSource("shaker", 2.5 / ratio)
    result = adverse_ratios(lam_hz(), sources=[source], include_parametric=False)
    (m,) = by_relation(result, "lambda4 + lambda5 ≈ omega_s")
    assert m.detuning_percent == pytest.approx(expected, abs=1e-9)
    assert f"{expected:+.1f}" in result.table()


def test_eleven_percent_is_outside_ten_percent_tolerance():
    source = ExcitationSource("shaker", 2.5 / 1.11)
    label = "lambda4 + lambda5 ≈ omega_s"
    assert by_relation(adverse_ratios(lam_hz(), sources=[source]), label) == []
    (m,) = by_relation(adverse_ratios(lam_hz(), sources=[source], tolerance_percent=12), label)
    assert m.detuning_percent == pytest.approx(11.0, abs=1e-9)


def test_half_frequency_relation_uses_multiple_two():
    # lambda4 ≈ 2 omega_s: lambda4 = 1 Hz, source at 0.5 Hz.
    result = adverse_ratios(lam_hz(), sources=[ExcitationSource("slow", 0.5)])
    (m,) = by_relation(result, "lambda4 ≈ 2 omega_s")
    assert m.target_hz == pytest.approx(1.0)
    assert m.detuning_percent == pytest.approx(0.0, abs=1e-9)


def test_parametric_resonance_only_when_included():
    # 2 lambda4 = 2 Hz = omega_s: principal parametric resonance of roll.
    source = [ExcitationSource("modulation", 2.0)]
    label = "2 lambda4 ≈ omega_s"
    (m,) = by_relation(adverse_ratios(lam_hz(), sources=source), label)
    assert m.kind == "parametric"
    assert m.detuning_percent == pytest.approx(0.0, abs=1e-9)
    assert by_relation(adverse_ratios(lam_hz(), source, include_parametric=False), label) == []


def test_internal_resonance_detected_without_source():
    lam = lam_hz(l1=0.5, l2=0.5, l4=1.0, l5=1.5)  # lambda4 = 2 lambda2; lambda5 = 3 lambda1
    result = adverse_ratios(lam, sources=())
    assert [m.relation for m in result.matches] == ["lambda4 ≈ 2 lambda2"]
    m = result.matches[0]
    assert m.kind == "internal"
    assert m.source is None and m.source_frequency_hz is None
    assert m.target_hz == pytest.approx(1.0)
    assert m.detuning_percent == pytest.approx(0.0, abs=1e-9)


def test_internal_detuning_formula():
    lam = lam_hz(l1=0.5, l2=0.5, l4=1.04, l5=1.5)  # (1.04 - 1.0) / 1.0 = +4 %
    (m,) = adverse_ratios(lam, sources=()).matches
    assert m.detuning_percent == pytest.approx(4.0, abs=1e-9)


def test_matches_sorted_by_absolute_detuning():
    sources = [
        ExcitationSource("a", 2.5 / 1.08),  # +8 %
        ExcitationSource("b", 2.5 / 0.97),  # -3 %
        ExcitationSource("c", 2.5 / 1.05),  # +5 %
    ]
    result = adverse_ratios(lam_hz(), sources=sources, include_parametric=False)
    detunings = [m.detuning_percent for m in result.matches]
    assert [abs(d) for d in detunings] == sorted(abs(d) for d in detunings)
    names = [m.source for m in by_relation(result, "lambda4 + lambda5 ≈ omega_s")]
    assert names == ["b", "c", "a"]


def test_sources_may_be_given_as_text():
    result = adverse_ratios(lam_hz(), sources=["shaker=2.5"])
    assert result.sources == (ExcitationSource("shaker", 2.5),)
    assert result.matches[0].source == "shaker"


def test_no_match_table_says_so():
    result = adverse_ratios(lam_hz(), sources=[ExcitationSource("far", 100.0)])
    assert result.matches == ()
    assert "no adverse frequency ratio" in result.table()


def test_result_is_frozen():
    result = adverse_ratios(lam_hz())
    with pytest.raises(AttributeError):
        result.tolerance_percent = 5.0  # type: ignore[misc]


# ------------------------------------------------------------------------ sources
def test_from_speed_60_kmh_over_5_m():
    source = ExcitationSource.from_speed(60.0 / 3.6, 5.0)
    assert source.name == "road"
    assert source.frequency_hz == pytest.approx(10.0 / 3.0, rel=1e-12)  # 3.333 Hz
    assert source.angular_frequency == pytest.approx(TWO_PI * 10.0 / 3.0)


def test_parse_source():
    assert parse_source("frame_bending=8") == ExcitationSource("frame_bending", 8.0)
    assert parse_source(" road = 3.5 ") == ExcitationSource("road", 3.5)


def test_default_sources():
    hz = {s.name: s.frequency_hz for s in DEFAULT_SOURCES}
    assert hz == {
        "sprung_mass_vertical": 1.8,
        "sprung_mass_pitch": 2.0,
        "sprung_mass_roll": 1.4,
        "axle_hop": 10.5,
        "frame_torsion": 5.5,
        "frame_bending": 8.0,
    }


# ------------------------------------------------------------- hand-computed matches
#: Table 1 and the parametric relations written out by hand, independently of RELATIONS:
#: label -> (L [Hz] from {1: lambda1, ..., 6: lambda6} [Hz], k).
HAND_EXTERNAL = {
    "lambda3 ≈ omega_s": (lambda f: f[3], 1),
    "lambda4 ≈ omega_s": (lambda f: f[4], 1),
    "lambda5 ≈ omega_s": (lambda f: f[5], 1),
    "lambda4 ≈ 2 omega_s": (lambda f: f[4], 2),
    "lambda5 ≈ 2 omega_s": (lambda f: f[5], 2),
    "lambda4 + lambda5 ≈ omega_s": (lambda f: f[4] + f[5], 1),
    "lambda4 + lambda5 ≈ 2 omega_s": (lambda f: f[4] + f[5], 2),
    "|lambda4 - lambda5| ≈ omega_s": (lambda f: abs(f[4] - f[5]), 1),
    "|lambda4 - lambda5| ≈ 2 omega_s": (lambda f: abs(f[4] - f[5]), 2),
    "lambda4 + 2 lambda5 ≈ omega_s": (lambda f: f[4] + 2 * f[5], 1),
    "2 lambda4 + lambda5 ≈ omega_s": (lambda f: 2 * f[4] + f[5], 1),
    "|2 lambda4 - lambda5| ≈ omega_s": (lambda f: abs(2 * f[4] - f[5]), 1),
    "|lambda4 - 2 lambda5| ≈ omega_s": (lambda f: abs(f[4] - 2 * f[5]), 1),
    "2 lambda4 ≈ omega_s": (lambda f: 2 * f[4], 1),
    "2 lambda5 ≈ omega_s": (lambda f: 2 * f[5], 1),
}
#: Internal relations: label -> (L, R) [Hz].
HAND_INTERNAL = {
    "lambda4 ≈ 2 lambda2": lambda f: (f[4], 2 * f[2]),
    "lambda5 ≈ 2 lambda1": lambda f: (f[5], 2 * f[1]),
}


def hand_matches(lam_rad_s, sources, tol=10.0) -> dict:
    """``{(relation, source name or None): detuning [%]}`` of every pair within ``tol`` [%]."""
    f = {int(k[-1]): v / TWO_PI for k, v in lam_rad_s.items()}
    expected = {}
    for label, (combination, k) in HAND_EXTERNAL.items():
        for s in sources:
            delta = (combination(f) - k * s.frequency_hz) / (k * s.frequency_hz) * 100.0
            if abs(delta) <= tol:
                expected[label, s.name] = delta
    for label, pair in HAND_INTERNAL.items():
        left, right = pair(f)
        if right > 0.0 and abs((left - right) / right * 100.0) <= tol:
            expected[label, None] = (left - right) / right * 100.0
    return expected


def test_hand_relations_cover_every_relation():
    assert set(HAND_EXTERNAL) | set(HAND_INTERNAL) == {r.label for r in RELATIONS}


def test_several_relations_hold_with_the_hand_computed_detunings():
    # lambda2 0.51, lambda4 1.00, lambda5 1.53 Hz; source a at 0.49 Hz, b at 2.55 Hz.
    # Within 10 %: lambda4 ≈ 2 omega_a (1.00 vs 0.98), |2 lambda4 - lambda5| ≈ omega_a
    # (0.47 vs 0.49), |lambda4 - lambda5| ≈ omega_a (0.53 vs 0.49), lambda4 + lambda5 ≈
    # omega_b (2.53 vs 2.55) and lambda4 ≈ 2 lambda2 (1.00 vs 1.02). Every other relation
    # is at least 19 % off.
    lam = lam_hz(l2=0.51, l4=1.0, l5=1.53)
    sources = [ExcitationSource("a", 0.49), ExcitationSource("b", 2.55)]
    result = adverse_ratios(lam, sources=sources)
    expected = [  # closest first
        ("lambda4 + lambda5 ≈ omega_s", "b", 2.53, 2.55, (2.53 - 2.55) / 2.55 * 100),
        ("lambda4 ≈ 2 lambda2", None, 1.00, 1.02, (1.00 - 1.02) / 1.02 * 100),
        ("lambda4 ≈ 2 omega_s", "a", 1.00, 0.98, (1.00 - 0.98) / 0.98 * 100),
        ("|2 lambda4 - lambda5| ≈ omega_s", "a", 0.47, 0.49, (0.47 - 0.49) / 0.49 * 100),
        ("|lambda4 - lambda5| ≈ omega_s", "a", 0.53, 0.49, (0.53 - 0.49) / 0.49 * 100),
    ]
    assert [(m.relation, m.source) for m in result.matches] == [e[:2] for e in expected]
    for m, (_, _, combination, target, delta) in zip(result.matches, expected, strict=True):
        assert m.combination_hz == pytest.approx(combination, rel=1e-12)
        assert m.target_hz == pytest.approx(target, rel=1e-12)
        assert m.detuning_percent == pytest.approx(delta, abs=1e-9)
    assert [m.kind for m in result.matches] == ["external", "internal", *["external"] * 3]
    assert result.matches[1].source_frequency_hz is None
    assert {m.source_frequency_hz for m in result.matches if m.source == "a"} == {0.49}


@pytest.mark.parametrize("cab", ["default", "symmetric"])
def test_cab_matches_equal_the_hand_computation(cab):
    """The built-in cabs and the default sources: exactly the (relation, source) pairs the
    hand formulas put within 10 %, with the same detuning."""
    p = CabParams.default() if cab == "default" else CabParams.symmetric()
    lam = natural_frequencies(p)
    result = adverse_ratios(p)
    expected = hand_matches(lam, DEFAULT_SOURCES)
    assert len(expected) >= 5  # the default sources hit the built-in cabs several times
    got = {(m.relation, m.source): m.detuning_percent for m in result.matches}
    assert got.keys() == expected.keys()
    for key, delta in expected.items():
        assert got[key] == pytest.approx(delta, abs=1e-9)
    assert result.natural_frequencies == pytest.approx(lam)
    json.loads(json.dumps(result.to_dict(), allow_nan=False))


def test_default_cab_table():
    """The text table: header, one dashed run per column as wide as the column, one row
    per match in the order of ``matches`` with its numbers as printed, no trailing blanks."""
    result = adverse_ratios(CabParams.default())
    lines = result.table().split("\n")
    assert lines[0].startswith("natural frequencies [Hz]: lambda1 4.038, lambda2 4.038, ")
    assert lines[1].startswith("sources [Hz]: sprung_mass_vertical 1.8, sprung_mass_pitch 2, ")
    assert lines[2] == "adverse frequency ratios within ±10 %:"
    titles = ("relation", "kind", "source", "f_s [Hz]", "L [Hz]", "target [Hz]", "detuning [%]")
    assert lines[3].split() == " ".join(titles).split()
    widths = [len(run) for run in lines[4].split("  ")]
    assert widths == [
        max(len(m.relation) for m in result.matches),
        max(len(m.kind) for m in result.matches),
        max(len(m.source) for m in result.matches),
        *(len(t) for t in titles[3:]),
    ]
    rows = lines[5:]
    assert len(rows) == len(result.matches)
    for row, m in zip(rows, result.matches, strict=True):
        assert row.startswith(m.relation + " ")
        assert row.split()[-4:] == [
            f"{m.source_frequency_hz:.3f}",
            f"{m.combination_hz:.3f}",
            f"{m.target_hz:.3f}",
            f"{m.detuning_percent:+.1f}",
        ]
        assert len(row) == len(lines[4]) and row == row.rstrip()


def test_importing_ratios_and_the_map_leaves_matplotlib_unloaded():
    """A process that imports cabctl.linear.ratios, cabctl.linear.adverse_map and
    cabctl.core.text, and
    computes ratios and a map without drawing, has no matplotlib module loaded."""
    code = textwrap.dedent(
        """
        import sys
        import cabctl.linear.adverse_map
        import cabctl.linear.ratios
        import cabctl.core.text
        p = cabctl.CabParams.default()
        cabctl.linear.ratios.adverse_ratios(p).table()
        cabctl.linear.adverse_map.adverse_map(p).to_dict()
        print(",".join(m for m in sys.modules if m.split(".")[0] == "matplotlib"))
        """
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=300
    )
    assert out.stdout.strip() == ""


# ------------------------------------------------------------------- invalid input
GOOD = lam_hz()


def _without(key):
    return {k: v for k, v in GOOD.items() if k != key}


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (
            lambda: ExcitationSource("frame_bending", -3),
            r"sources\.frame_bending = -3(\.0)? \[Hz\]: must be positive",
        ),
        (lambda: ExcitationSource("x", 0.0), r"sources\.x = 0\.0 \[Hz\]: must be positive"),
        (lambda: ExcitationSource("x", math.nan), r"sources\.x = nan \[Hz\]: must be finite"),
        (lambda: ExcitationSource("x", math.inf), r"must be finite"),
        (lambda: ExcitationSource("x", "8"), r"sources\.x = '8': expected a number \[Hz\]"),
        (lambda: ExcitationSource("", 1.0), r"non-empty name"),
        (lambda: ExcitationSource.from_speed(0.0, 5.0), r"speed = 0\.0 \[m/s\]"),
        (lambda: ExcitationSource.from_speed(10.0, -5.0), r"wavelength = -5\.0 \[m\]"),
        (lambda: parse_source("frame_bending"), r"expected NAME=HZ"),
        (lambda: parse_source("=8"), r"expected NAME=HZ"),
        (lambda: parse_source("road="), r"expected NAME=HZ"),
        (lambda: parse_source("road=fast"), r"sources\.road = 'fast' \[Hz\]: expected a number"),
        (lambda: parse_source("road=-3"), r"sources\.road = -3\.0 \[Hz\]: must be positive"),
        (lambda: parse_source("road=nan"), r"must be finite"),
        (lambda: parse_source("road=1e300"), r"sources\.road = 1e\+300 \[Hz\]: must be <= 10000"),
        (
            lambda: adverse_ratios(GOOD, tolerance_percent=0),
            r"tolerance_percent = 0(\.0)? \[%\]: must be positive",
        ),
        (lambda: adverse_ratios(GOOD, tolerance_percent=-5), r"tolerance_percent = -5(\.0)? \[%\]"),
        (lambda: adverse_ratios(GOOD, tolerance_percent=100), r"must be below 100"),
        (lambda: adverse_ratios(GOOD, tolerance_percent=math.nan), r"tolerance_percent"),
        (lambda: adverse_ratios(_without("lambda6")), r"missing lambda6 \[rad/s\]"),
        (lambda: adverse_ratios({**GOOD, "lambda7": 1.0}), r"unknown key.*lambda7"),
        (
            lambda: adverse_ratios({**GOOD, "lambda4": -1.0}),
            r"natural_frequencies\.lambda4 = -1\.0 \[rad/s\]",
        ),
        (lambda: adverse_ratios({**GOOD, "lambda5": math.nan}), r"lambda5 = nan \[rad/s\]"),
        (lambda: adverse_ratios([1, 2, 3]), r"expected a CabParams or a dict"),
        (lambda: adverse_ratios(GOOD, sources=["a=1", "a=2"]), r"sources\.a: given more"),
        (lambda: adverse_ratios(GOOD, sources=[2.5]), r"not an ExcitationSource"),
        (lambda: adverse_ratios(GOOD, sources=["bad"]), r"expected NAME=HZ"),
    ],
)
def test_invalid_input(call, match):
    with pytest.raises(ParameterError, match=match):
        call()


def test_parameter_error_is_value_error():
    with pytest.raises(ValueError):
        parse_source("nonsense")


def test_a_speed_is_checked_and_taken_only_with_a_truck():
    from cabctl import TruckParams

    cab = CabParams.default()
    with pytest.raises(ParameterError, match=r"speed_m_s = 10.0 \[m/s\]: only with truck"):
        adverse_ratios(cab, speed_m_s=10.0)
    with pytest.raises(ParameterError, match=r"speed_m_s = -1.0 \[m/s\]: must be positive"):
        adverse_ratios(cab, truck=TruckParams.default(), speed_m_s=-1.0)
    with_speed = adverse_ratios(cab, truck=TruckParams.default(), speed_m_s=16.7)
    assert with_speed.to_dict()["matches"] != adverse_ratios(cab).to_dict()["matches"]


def test_the_ratios_figure_draws_each_match_at_its_detuning():
    """One bar a match at its detuning [%], the closest at the top, in the tolerance band;
    no match: the figure says so."""
    from cabctl.cab.truck import TruckParams

    ratios = adverse_ratios(CabParams.default(), truck=TruckParams.default())
    assert ratios.matches
    ax = ratios.plot().axes[0]
    bars = sorted(ax.patches[1:], key=lambda b: -b.get_y())  # [0]: the tolerance band
    assert [b.get_width() for b in bars] == [m.detuning_percent for m in ratios.matches]
    assert ax.get_xlabel().startswith("detuning δ [%]")
    none = adverse_ratios(CabParams.default(), tolerance_percent=1e-6, include_parametric=False)
    assert not none.matches
    texts = [t.get_text() for t in none.plot().axes[0].texts]
    assert texts == ["no adverse frequency ratio within ±1e-06 %"]
