"""Stability charts in vector lanes: the batched period maps against the one-run maps, and
a chart's points in lanes against the one-point path (the accuracy contract of
``stability_chart(lanes=...)``)."""

from __future__ import annotations

import numpy as np
import pytest

import cabctl.floquet.cab_chart as cab_chart
from cabctl import CabParams, ParameterError
from cabctl.core.errors import NoVerdictError
from cabctl.excitation import Sine
from cabctl.floquet import stability, stability_chart
from cabctl.floquet.cab_chart import (
    LANES_BUILD_PAYS_POINTS,
    LANES_RTOL,
    chart_lanes,
    lane_searches,
)
from cabctl.floquet.cab_period_map import (
    compiled_period_map,
    compiled_state_map,
    forcing_parameters,
    lane_maps,
)
from cabctl.floquet.cab_stability import SETTLE_STEP_S, OrbitSearch, resolve_damping
from cabctl.sim.codegen import c_compiler
from cabctl.sim.lanes import lane_width

CAB = CabParams.default()
needs_lanes = pytest.mark.skipif(
    c_compiler() is None or lane_width() < 2, reason="no vector lanes on this machine"
)


def _sine(amplitude: float, frequency: float) -> Sine:
    return Sine(amplitude_m=amplitude, frequency_hz=frequency, pattern="heave")


@needs_lanes
def test_lane_maps_give_the_one_run_maps_to_rounding():
    """Fewer forcings than lanes (the spare lanes repeat one), each of the three maps
    against the one-run map of the same steps: the same RK4 of the same equations, the
    vector math library's last bits apart (measured up to 2e-14 relative over a period of
    770 steps)."""
    period = 1 / 1.3
    k = resolve_damping(CAB, "soft")
    maps, why = lane_maps(CAB, "z", True, period, lane_width(), SETTLE_STEP_S)
    assert maps is not None, why
    rng = np.random.default_rng(1)
    forcings = [forcing_parameters(_sine(a, 1.3), k) for a in (0.01, 0.03, 0.04)]
    states = [1e-3 * rng.normal(size=12) for _ in forcings]
    evaluate, steps = compiled_period_map(CAB, "z", True, period)
    assert maps.steps == steps
    for (xT, M), x, p in zip(
        maps.evaluate("variational", states, forcings), states, forcings, strict=True
    ):
        one_xT, one_M = evaluate(x, period, p)
        assert np.abs(xT - one_xT).max() <= 1e-12 * np.abs(one_xT).max()
        assert np.abs(M - one_M).max() <= 1e-12 * np.abs(one_M).max()
    for kind, step in (("states", 1e-3), ("coarse", SETTLE_STEP_S)):
        one = compiled_state_map(CAB, "z", True, period, max_step_s=step)
        for y, x, p in zip(maps.evaluate(kind, states, forcings), states, forcings, strict=True):
            expected = one.advance(x, period, p)
            assert np.abs(y - expected).max() <= 1e-12 * np.abs(expected).max(), kind


@needs_lanes
def test_a_chart_in_lanes_has_the_one_point_verdicts():
    """Stable and unstable points (the parametric roll at 35 mm), in lanes and one at a
    time: the same verdicts, found the same way, the multipliers within LANES_RTOL
    (measured up to 3e-14 relative)."""
    f, a = [1.2, 1.3227], [0.01, 0.02, 0.035]
    lanes = stability_chart(CAB, "heave", f, a, "soft", workers=1, lanes=True)
    one = stability_chart(CAB, "heave", f, a, "soft", workers=1, lanes=False)
    for name in ("found_by", "kind", "motion", "no_verdict_kind", "unstable", "no_orbit"):
        assert getattr(lanes, name).tolist() == getattr(one, name).tolist(), name
    np.testing.assert_allclose(lanes.max_multiplier, one.max_multiplier, rtol=LANES_RTOL)
    rate_tolerance = LANES_RTOL * np.array(f)[None, :]  # LANES_RTOL over the period
    assert np.all(np.abs(lanes.growth_rate_per_s - one.growth_rate_per_s) <= rate_tolerance)
    assert lanes.unstable[2, 1] and not lanes.unstable[0, 0]


@needs_lanes
def test_searches_in_lanes_end_as_stability_does_without_a_verdict_too():
    """At 1.7 Hz: 50 mm has no orbit of the forcing period (a response of four periods,
    after the recurrence evidence and the second search), 30 mm an orbit; searched
    together in lanes, each ends as stability() ends, the subharmonic with the same reason
    (its evidence and residual to the digits it quotes)."""
    k = resolve_damping(CAB, "soft")
    amplitudes = (0.03, 0.05, 0.045)
    searches = [OrbitSearch(CAB, _sine(a, 1.7), k, True, False) for a in amplitudes]
    maps, why = lane_maps(CAB, "z", True, 1 / 1.7, lane_width(), SETTLE_STEP_S)
    assert maps is not None, why
    results = lane_searches(maps, searches, [s.from_rest_requests(None) for s in searches])
    kinds = []
    for a, result in zip(amplitudes, results, strict=True):
        try:
            single = stability(CAB, _sine(a, 1.7), "soft")
        except NoVerdictError as e:
            assert result.kind == e.reason.kind and result.reason == e.reason.reason
            kinds.append(result.kind)
        else:
            assert result.found_by == single.found_by and result.kind == single.kind
            assert result.max_multiplier == pytest.approx(single.max_multiplier, rel=LANES_RTOL)
            kinds.append("orbit")
    assert kinds[:2] == ["orbit", "subharmonic"]


def test_lanes_off_or_unavailable_is_the_one_point_path(monkeypatch):
    """``lanes=False``, or a processor without vectors of two doubles: one point at a
    time, bit for bit stability(); ``lanes`` other than a flag or None is refused."""
    assert chart_lanes(CAB, "z", True, False) == 1
    # the default decides by the grid, not by the cache: a small chart, one point at a time
    assert chart_lanes(CAB, "z", True, None, LANES_BUILD_PAYS_POINTS - 1) == 1
    with pytest.raises(ParameterError, match="lanes"):
        stability_chart(CAB, "heave", [1.2], [0.01], "soft", lanes="yes")
    monkeypatch.setattr(cab_chart, "lane_width", lambda: 1)
    assert chart_lanes(CAB, "z", True, True) == 1
    chart = stability_chart(CAB, "heave", [1.2], [0.01], "soft", workers=1)
    assert chart.max_multiplier[0, 0] == stability(CAB, _sine(0.01, 1.2), "soft").max_multiplier


@needs_lanes
def test_a_chart_of_one_frequency_splits_its_column_between_the_workers():
    """One frequency, two workers, two searches a lane and two more amplitudes (10 with 4
    lanes, 18 with 8): the column runs as two blocks (at least two searches a lane each),
    every point reported to the progress callback once, the verdicts those of the
    one-point path."""
    calls = []
    width = lane_width()
    a = np.linspace(0.005, 0.035, 2 * width + 2)
    lanes = stability_chart(
        CAB,
        "heave",
        [1.3227],
        a,
        "soft",
        workers=2,
        lanes=True,
        progress=lambda *c: calls.append(c),
    )
    one = stability_chart(CAB, "heave", [1.3227], a, "soft", workers=2, lanes=False)
    n = a.size
    assert len(calls) == 2 and calls[0][0] in (2, 2 * width) and calls[-1] == (n, n)  # 2 blocks
    assert lanes.found_by.tolist() == one.found_by.tolist()
    np.testing.assert_allclose(lanes.max_multiplier, one.max_multiplier, rtol=LANES_RTOL)


@pytest.fixture
def contraction_off(monkeypatch):
    """Both sides built without contracting multiply-adds (the lanes always are), the
    one-run period map on the fused step (the lane maps' step): the one-run chunks rebuilt
    for the test and dropped after it."""
    import cabctl.floquet.cab_period_map as cab_period_map
    import cabctl.sim.codegen as codegen

    def clear():
        cab_period_map.variational_chunk.cache_clear()
        cab_period_map.state_chunk.cache_clear()
        cab_period_map._LANE_CHUNKS.clear()

    monkeypatch.setattr(codegen, "CFLAGS", (*codegen.CFLAGS, "-ffp-contract=off"))
    monkeypatch.setattr(cab_period_map, "STAGE_LANES", False)
    clear()
    yield
    clear()


@pytest.mark.slow
@needs_lanes
def test_searches_in_exact_lanes_are_stability_to_the_bit(contraction_off):
    """With the scalar math library in the lanes (``exact=True``) and no contraction of
    multiply-adds on either side, searches run together in lanes give stability()'s
    results to the bit, a subharmonic point's reason included: the scheduling of the
    searches changes nothing, only the vector math library's rounding does."""
    k = resolve_damping(CAB, "soft")
    amplitudes = (0.03, 0.05, 0.045, 0.01, 0.02)
    maps, why = lane_maps(CAB, "z", True, 1 / 1.7, lane_width(), SETTLE_STEP_S, exact=True)
    assert maps is not None, why
    searches = [OrbitSearch(CAB, _sine(a, 1.7), k, True, False) for a in amplitudes]
    results = lane_searches(maps, searches, [s.from_rest_requests(None) for s in searches])
    for a, result in zip(amplitudes, results, strict=True):
        try:
            single = stability(CAB, _sine(a, 1.7), "soft")
        except NoVerdictError as e:
            assert result.reason == e.reason.reason and result.residual == e.reason.residual
        else:
            assert result.found_by == single.found_by
            assert np.array_equal(result.orbit.x0, single.orbit.x0)
            assert np.array_equal(result.orbit.monodromy, single.orbit.monodromy)
    assert isinstance(results[1], cab_chart.NoVerdict)
