"""The variational chunk with a step's four Jacobians in vector lanes
(:mod:`cabctl.floquet.stage_lanes`) against the fused step's chunk it replaces by default:
the same period map and monodromy to rounding, and the same stability verdicts."""

from __future__ import annotations

import numpy as np
import pytest

import cabctl.floquet.cab_period_map as cab_period_map
from cabctl import CabParams
from cabctl.core.errors import NoVerdictError
from cabctl.design.scenarios import scenario
from cabctl.excitation import Sine
from cabctl.floquet import stability
from cabctl.floquet.cab_period_map import (
    compiled_period_map,
    forced_rhs,
    forcing_parameters,
    variational_chunk,
)
from cabctl.floquet.cab_stability import resolve_damping
from cabctl.floquet.stage_lanes import stage_lanes_chunk
from cabctl.sim.codegen import c_compiler
from cabctl.sim.lanes import lane_width

CAB = CabParams.default()
needs_lanes = pytest.mark.skipif(
    c_compiler() is None or lane_width() < 2, reason="no vector lanes on this machine"
)

#: Relative tolerance of the state and of the monodromy (over its norm) [-]: the two chunks
#: do the same arithmetic in the same order but round differently -- the vector math
#: library's last bits of sin and cos, and multiply-adds contracted in the fused build only
#: -- about 1e-16 a step, measured up to 4e-14 of the monodromy's norm over a period.
RTOL = 1e-12

#: (amplitude [m], frequency [Hz], pattern, axis, end stops): heave, roll (torsion) and
#: pitch (bending) of the frame, lateral and fore-aft, small and large (on the end stops)
#: amplitudes; without end stops an orbit off them.
CASES = [
    (0.01, 1.3, "heave", "z", False),
    (0.01, 1.3, "heave", "z", True),
    (0.15, 2.0, "heave", "z", True),
    (0.08, 1.3, "heave", "z", True),
    (0.1, 1.5, "torsion", "z", True),
    (0.05, 1.2, "bending", "z", True),
    (0.05, 1.0, "heave", "y", True),
    (0.05, 1.0, "heave", "x", True),
]


def _compare(sine: Sine, bump_stops: bool) -> None:
    """The staged and the fused period maps from a state near the orbit (five fused
    periods from a small random state): the end state within :data:`RTOL` relative, the
    monodromy within :data:`RTOL` of its norm, the multipliers within :data:`RTOL` relative
    to the largest (each one within ``RTOL`` of itself where at least 1 % of the largest:
    a tiny multiplier of a strongly damped mode is ill-conditioned, measured 6e-12 relative
    to itself)."""
    period = 1 / sine.frequency_hz
    p = forcing_parameters(sine, resolve_damping(CAB, "soft"))
    fused, steps = compiled_period_map(CAB, sine.axis, bump_stops, period, exact=True)
    staged, staged_steps = compiled_period_map(CAB, sine.axis, bump_stops, period, exact=False)
    assert staged_steps == steps
    x = 1e-3 * np.random.default_rng(0).normal(size=12)
    for _ in range(5):
        x = fused(x, period, p)[0]
    (x_f, m_f), (x_s, m_s) = fused(x, period, p), staged(x, period, p)
    assert np.abs(x_s - x_f).max() <= RTOL * np.abs(x_f).max()
    assert np.abs(m_s - m_f).max() <= RTOL * np.linalg.norm(m_f, 2)
    mu_f, mu_s = np.linalg.eigvals(m_f), np.linalg.eigvals(m_s)
    nearest = np.array([mu_s[np.argmin(np.abs(mu_s - mu))] for mu in mu_f])
    largest = np.abs(mu_f).max()
    assert np.abs(nearest - mu_f).max() <= RTOL * largest
    big = np.abs(mu_f) >= 1e-2 * largest
    assert np.all(np.abs(nearest - mu_f)[big] <= RTOL * np.abs(mu_f)[big])


@needs_lanes
def test_the_staged_chunk_is_built_where_lanes_are():
    """The default variational chunk is the staged one, the fused one there with
    ``exact=True``: two different libraries."""
    chunk, why = stage_lanes_chunk(forced_rhs(CAB, "z", True), 32, "cab_variational_z_staged")
    assert chunk is not None, why
    assert variational_chunk(CAB, "z", True).name() == chunk.name()
    assert variational_chunk(CAB, "z", True, True).name() != chunk.name()


@needs_lanes
@pytest.mark.parametrize(("amplitude", "frequency", "pattern", "axis", "bump_stops"), CASES)
def test_staged_period_map_is_the_fused_one(amplitude, frequency, pattern, axis, bump_stops):
    """Each case of :data:`CASES` (:func:`_compare`)."""
    sine = Sine(amplitude_m=amplitude, frequency_hz=frequency, pattern=pattern, axis=axis)
    _compare(sine, bump_stops)


@needs_lanes
def test_staged_period_map_is_the_fused_one_under_parametric_roll():
    """The parametric-roll scenario (35 mm of heave at the roll's parametric resonance, on
    the end stops; :func:`_compare`)."""
    _compare(scenario("parametric_roll", CAB).excitation, True)


def test_without_vector_lanes_the_fused_chunk_is_used(monkeypatch):
    """Where the processor has fewer than 2 lanes, no staged chunk, and why; the default
    variational chunk is then the fused step's."""
    import cabctl.floquet.stage_lanes as stage_lanes

    monkeypatch.setattr(stage_lanes, "lane_width", lambda cc=None: 1)
    chunk, why = stage_lanes_chunk(forced_rhs(CAB, "z", True), 32, "cab_variational_z_staged")
    assert chunk is None and "vector" in why
    variational_chunk.cache_clear()
    try:
        fused = variational_chunk(CAB, "z", True, True).name()
        assert variational_chunk(CAB, "z", True).name() == fused
    finally:
        variational_chunk.cache_clear()


def test_a_stage_lanes_chunk_says_why_not_for_other_inputs():
    """A right-hand side with inputs past ``(x, t, p)`` (the parametric one) is the fused
    step's: no chunk, and why."""
    import casadi as ca

    x, t, p, c = ca.SX.sym("x", 12), ca.SX.sym("t"), ca.SX.sym("p", 13), ca.SX.sym("c")
    rhs = ca.Function("f", [x, t, p, c], [c * x])
    chunk, why = stage_lanes_chunk(rhs, 32, "f_staged")
    assert chunk is None and "inputs" in why


def _verdicts():
    """stability() on a handful of points: stable and unstable, on and off the end
    stops, the parametric roll among them (None: no verdict)."""
    k = "soft"
    sines = [
        Sine(amplitude_m=0.01, frequency_hz=1.3, pattern="heave"),
        Sine(amplitude_m=0.035, frequency_hz=1.3227, pattern="heave"),
        Sine(amplitude_m=0.05, frequency_hz=1.7, pattern="heave"),
        Sine(amplitude_m=0.03, frequency_hz=1.5, pattern="torsion"),
        scenario("parametric_roll", CAB).excitation,
    ]
    found = []
    for sine in sines:
        try:
            found.append(stability(CAB, sine, k, settle_periods=10))
        except NoVerdictError as e:
            found.append(e.reason.reason)
    return found


@needs_lanes
def test_stability_verdicts_are_unchanged(monkeypatch):
    """The same verdicts on the staged chunk as on the fused one, the multipliers within
    :data:`RTOL` relative to the largest (Newton's method converges to the same orbit)."""
    staged = _verdicts()
    monkeypatch.setattr(cab_period_map, "STAGE_LANES", False)
    cab_period_map.variational_chunk.cache_clear()
    try:
        fused = _verdicts()
    finally:
        cab_period_map.variational_chunk.cache_clear()
    assert any(not isinstance(s, str) and not s.stable for s in fused)
    assert any(not isinstance(s, str) and s.stable for s in fused)
    for s, f in zip(staged, fused, strict=True):
        if isinstance(f, str):
            assert s == f
            continue
        assert (s.stable, s.kind, s.motion, s.found_by) == (f.stable, f.kind, f.motion, f.found_by)
        mu_f, mu_s = f.multipliers, s.multipliers
        nearest = np.array([mu_s[np.argmin(np.abs(mu_s - mu))] for mu in mu_f])
        assert np.abs(nearest - mu_f).max() <= RTOL * np.abs(mu_f).max()
        np.testing.assert_allclose(s.orbit.x0, f.orbit.x0, rtol=0, atol=1e-9)
