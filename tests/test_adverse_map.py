"""Tests of cabctl.linear.adverse_map: the bands of adverse excitation frequency and their figure.

The natural frequencies are picked by hand (``lam_hz``: lambda4 1 Hz, lambda5 1.5 Hz) so the
band of every relation is known in closed form. Band edges are compared to 1e-12 relative,
detuning to 1e-9 %.
"""

from __future__ import annotations

import json
import math
import warnings

import numpy as np
import pytest
from conftest import lam_hz
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

from cabctl import CabParams, ParameterError
from cabctl.linear.adverse_map import AdverseMap, adverse_map
from cabctl.linear.ratios import DEFAULT_SOURCES, ExcitationSource, adverse_ratios, relations

TWO_PI = 2.0 * math.pi


def by_relation(result, label: str):
    return [m for m in result.matches if m.relation == label]


def test_band_edges_equal_closed_form():
    tol = 10.0
    result = adverse_map(lam_hz(), f_min_hz=0.1, f_max_hz=50.0, tolerance_percent=tol)
    bands = {b.relation: b for b in result.bands}
    # lambda4 + lambda5 ≈ 2 omega_s: L / (2 pi k) = 2.5 / 2 = 1.25 Hz.
    band = bands["lambda4 + lambda5 ≈ 2 omega_s"]
    assert band.f_center_hz == pytest.approx(1.25, rel=1e-12)
    assert band.f_low_hz == pytest.approx(1.25 / 1.1, rel=1e-12)
    assert band.f_high_hz == pytest.approx(1.25 / 0.9, rel=1e-12)
    assert band.kind == "external"
    # every relation: centre L/(2 pi k), edges at detuning -tol and +tol
    for rel in relations():
        if rel.kind == "internal":
            continue
        b = bands[rel.label]
        centre = rel.combination(lam_hz()) / (TWO_PI * rel.multiple)
        assert b.f_center_hz == pytest.approx(centre, rel=1e-12)
        assert rel.detuning_percent(lam_hz(), b.f_low_hz) == pytest.approx(tol, abs=1e-9)
        assert rel.detuning_percent(lam_hz(), b.f_high_hz) == pytest.approx(-tol, abs=1e-9)


def test_map_agrees_with_adverse_ratios():
    # A source inside a band makes that relation hold; just outside, it does not.
    result = adverse_map(lam_hz(), f_min_hz=0.1, f_max_hz=50.0)
    for band in result.bands:
        inside = ExcitationSource("in", math.sqrt(band.f_low_hz * band.f_high_hz))
        outside = ExcitationSource("out", band.f_high_hz * 1.001)
        assert by_relation(adverse_ratios(lam_hz(), [inside]), band.relation)
        assert not by_relation(adverse_ratios(lam_hz(), [outside]), band.relation)


def test_bands_clipped_and_out_of_range_left_out():
    result = adverse_map(lam_hz(), f_min_hz=1.2, f_max_hz=1.3)
    bands = {b.relation: b for b in result.bands}
    band = bands["lambda4 + lambda5 ≈ 2 omega_s"]  # 1.136 .. 1.389 Hz, clipped
    assert (band.f_low_hz, band.f_high_hz) == (1.2, 1.3)
    assert "lambda4 + 2 lambda5 ≈ omega_s" not in bands  # 3.6 .. 4.4 Hz
    assert "lambda4 + 2 lambda5 ≈ omega_s" in result.relations


def test_map_reports_internal_detuning():
    result = adverse_map(lam_hz(l1=0.5, l2=0.5))
    internal = {m.relation: m for m in result.internal}
    assert internal["lambda4 ≈ 2 lambda2"].detuning_percent == pytest.approx(0.0, abs=1e-9)
    assert internal["lambda5 ≈ 2 lambda1"].detuning_percent == pytest.approx(50.0, abs=1e-9)
    holds = {d["relation"]: d["holds"] for d in result.to_dict()["internal"]}
    assert holds == {"lambda4 ≈ 2 lambda2": True, "lambda5 ≈ 2 lambda1": False}
    assert all(b.kind != "internal" for b in result.bands)


def test_map_without_parametric():
    result = adverse_map(lam_hz(), include_parametric=False)
    assert all(b.kind == "external" for b in result.bands)
    assert len(result.relations) == 13


def test_zero_reference_internal_is_json_safe():
    # No bushings: lambda1 = lambda2 = lambda6 = 0, internal detuning undefined.
    lam = lam_hz(l1=0.0, l2=0.0, l6=0.0)
    assert all(m.kind != "internal" for m in adverse_ratios(lam).matches)
    data = adverse_map(lam).to_dict()
    json.dumps(data, allow_nan=False)
    assert all(d["detuning_percent"] is None for d in data["internal"])


# --------------------------------------------------------------------------- plots
def test_plot_draws_one_bar_per_band_at_its_edges():
    result = adverse_map(lam_hz())
    fig = result.plot()
    assert isinstance(fig, Figure)
    (ax,) = fig.axes
    n = len(result.relations)
    assert n == 15 and len(result.bands) == n  # every band lies within 0.2 .. 20 Hz
    bars = [p for p in ax.patches if isinstance(p, Rectangle)]
    assert len(bars) == n
    # one bar per band, on the band's row (first relation on top), from f_low to f_high
    drawn = {round(b.get_y() + b.get_height() / 2): b for b in bars}
    for band in result.bands:
        bar = drawn[n - 1 - result.relations.index(band.relation)]
        assert bar.get_x() == pytest.approx(band.f_low_hz, rel=1e-12)
        assert bar.get_x() + bar.get_width() == pytest.approx(band.f_high_hz, rel=1e-12)
        assert bar.get_facecolor()[:3] == pytest.approx(
            (0.839, 0.153, 0.157) if band.kind == "parametric" else (0.122, 0.467, 0.706),
            abs=2e-3,
        )
    # a solid tick at each band's zero-detuning frequency, across its row
    ticks = [line for line in ax.lines if line.get_linestyle() == "-" and line.get_lw() == 2.0]
    centres = sorted((line.get_xdata()[0], np.mean(line.get_ydata())) for line in ticks)
    expected = sorted(
        (b.f_center_hz, n - 1 - result.relations.index(b.relation)) for b in result.bands
    )
    np.testing.assert_allclose(centres, expected, rtol=1e-12, atol=1e-12)
    # row labels: the relations as mathtext, first relation on top
    labels = [t.get_text() for t in ax.get_yticklabels()]
    assert labels[-1] == r"$\lambda_3 \approx \omega_s$"
    assert labels[0] == r"$2 \lambda_5 \approx \omega_s$"
    assert len(labels) == n


def test_plot_axes_title_sources_and_legend():
    result = adverse_map(lam_hz(), f_min_hz=0.2, f_max_hz=20.0)
    ax = result.plot().axes[0]
    assert ax.get_xlabel() == "excitation frequency $f_s$ [Hz]"
    assert ax.get_ylabel() == "adverse frequency ratio"
    assert ax.get_xscale() == "log"
    assert ax.get_xlim() == pytest.approx((0.2, 20.0))
    assert ax.get_ylim() == pytest.approx((-0.5, 14.5))
    assert [t.get_text() for t in ax.get_xticklabels()] == ["0.2", "0.5", "1", "2", "5", "10", "20"]
    title = ax.get_title()
    assert title.startswith("Adverse excitation frequencies (Table 1), detuning within ±10 %\n")
    assert r"$\lambda_4$ = 1.00 Hz, $\lambda_5$ = 1.50 Hz" in title
    # the sources: a dashed vertical line at each frequency, labelled with name and Hz
    dashed = [line for line in ax.lines if line.get_linestyle() == "--"]
    assert sorted(line.get_xdata()[0] for line in dashed) == sorted(
        s.frequency_hz for s in DEFAULT_SOURCES
    )
    texts = [t.get_text() for t in ax.texts]
    for s in DEFAULT_SOURCES:
        assert f"{s.name} {s.frequency_hz:g} Hz" in texts
    legend = ax.get_legend()
    assert [t.get_text() for t in legend.get_texts()] == [
        "external resonance (Table 1)",
        "parametric resonance (not in Table 1)",
    ]
    # the internal relations, with their detuning [%]: lambda4 = 1 Hz vs 2 lambda2 = 6 Hz
    (box,) = [t for t in texts if t.startswith("internal resonance")]
    assert r"$\lambda_4 \approx 2 \lambda_2$:  -83.3 %" in box
    assert r"$\lambda_5 \approx 2 \lambda_1$:  -75.0 %" in box
    assert "HOLDS" not in box


def test_plot_marks_an_internal_relation_that_holds():
    ax = adverse_map(lam_hz(l2=0.5)).plot().axes[0]
    (box,) = [t.get_text() for t in ax.texts if t.get_text().startswith("internal")]
    assert r"$\lambda_4 \approx 2 \lambda_2$:  +0.0 %  (HOLDS)" in box


def test_plot_into_given_axes_with_bands_outside_range():
    fig = Figure()
    ax = fig.add_subplot()
    result = adverse_map(lam_hz(), f_min_hz=1.2, f_max_hz=1.3)
    out = result.plot(ax=ax, sources=[ExcitationSource("shaker", 1.25), "far=8"])
    assert out is fig
    outside = [t for t in ax.texts if t.get_text() == "outside range "]
    assert len(outside) == len(result.relations) - len(result.bands) > 0
    bars = [p for p in ax.patches if isinstance(p, Rectangle)]
    assert len(bars) == len(result.bands)
    for bar in bars:  # clipped to the range
        assert 1.2 <= bar.get_x() and bar.get_x() + bar.get_width() <= 1.3 + 1e-12
    dashed = [line.get_xdata()[0] for line in ax.lines if line.get_linestyle() == "--"]
    assert dashed == [1.25]  # the 8 Hz source lies outside the range
    assert ax.get_xlim() == pytest.approx((1.2, 1.3))


# ------------------------------------------------------------------- invalid input
GOOD = lam_hz()


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (
            lambda: adverse_map(GOOD, tolerance_percent=150),
            r"tolerance_percent = 150(\.0)? \[%\]: must be below 100",
        ),
        (
            lambda: adverse_map(GOOD, f_min_hz=5, f_max_hz=5),
            r"f_min = 5(\.0)? \[Hz\]: must be below f_max",
        ),
        (lambda: adverse_map(GOOD, f_min_hz=10, f_max_hz=1), r"f_min = 10(\.0)? \[Hz\]"),
        (lambda: adverse_map(GOOD, f_min_hz=-1), r"f_min = -1(\.0)? \[Hz\]: must be positive"),
        (lambda: adverse_map(GOOD, f_max_hz=math.inf), r"f_max = inf \[Hz\]: must be finite"),
        (
            lambda: adverse_map({k: v for k, v in GOOD.items() if k != "lambda2"}),
            r"missing lambda2 \[rad/s\]",
        ),
        (lambda: adverse_map(GOOD).plot(sources=[2.5]), r"not an ExcitationSource"),
    ],
)
def test_invalid_input(call, match):
    with pytest.raises(ParameterError, match=match):
        call()


def test_default_cab_map_is_json_ready():
    amap = adverse_map(CabParams.default())
    assert isinstance(amap, AdverseMap)
    data = json.loads(json.dumps(amap.to_dict(), allow_nan=False))
    assert [b["relation"] for b in data["bands"]] == [b.relation for b in amap.bands]
    assert {d["relation"] for d in data["internal"]} == {
        "lambda4 ≈ 2 lambda2",
        "lambda5 ≈ 2 lambda1",
    }


@pytest.mark.parametrize(
    "lam",
    [
        {f"lambda{i}": 1e308 for i in range(1, 7)},  # sums overflow to inf
        {f"lambda{i}": 5e-324 for i in range(1, 7)},  # the smallest positive float
        None,  # the default cab
    ],
    ids=["huge", "tiny", "default"],
)
def test_extreme_frequencies_warn_nothing(lam):
    """The ratio table, the map and its drawn figure at the ends of the float range: no
    floating-point warning (errors here). Checked with the transmissibility's overflow,
    which these paths never had; this keeps it so."""
    params = CabParams.default() if lam is None else lam
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        adverse_ratios(params).table()
        for f_min, f_max in [(5e-324, 1e-300), (5e-324, 1.7e308)]:
            figure = adverse_map(params, f_min_hz=f_min, f_max_hz=f_max).plot()
            figure.canvas.draw()
