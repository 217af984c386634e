"""Coherent left/right wheel tracks of the ISO 8608 road: the isotropic-road coherence
against its derivation, the generated pair's coherence and difference PSD, the limits
(zero spacing, constant correlation), the ``track`` spec key and the rigid frame between
the tracks."""

from __future__ import annotations

import dataclasses
import itertools
import re

import numpy as np
import pytest
from scipy import integrate, signal, special

from cabctl import CabParams, ParameterError
from cabctl.excitation import (
    DEFAULT_TRACK_M,
    RoadExcitation,
    iso8608_profile,
    iso8608_psd,
    isotropic_coherence,
    parse_excitation,
    track_weights,
)
from cabctl.excitation.road import _frame_spline

P = CabParams.default()


# --------------------------------------------------------------- the closed form itself
def _quadrature_coherence(n: float, b: float, w: float) -> tuple[float, float]:
    """Cross-PSD over track PSD of an isotropic surface with ``S2(kappa) = kappa^-(w+1)``,
    by numerical integration over the lateral wavenumber ``m``. The integrands are even in
    ``m``, so both integrals run over ``[0, inf)``. The cross-PSD's ``cos(2 pi b m)``
    weight is QUADPACK's: QAWO on ``[0, M]`` (the peak of width ``n`` at ``m = 0``), QAWF's
    Fourier-integral rule beyond. Returns the ratio and its error bound."""

    def s2(m):
        return (n * n + m * m) ** (-(w + 1) / 2)

    track, track_err = integrate.quad(s2, 0.0, np.inf, epsabs=0.0, epsrel=1e-11)
    cut = max(20 * n, 2 / b)
    kw = {"weight": "cos", "wvar": 2 * np.pi * b}
    near, near_err = integrate.quad(s2, 0.0, cut, epsabs=0.0, epsrel=1e-11, limit=200, **kw)
    far, far_err = integrate.quad(s2, cut, np.inf, epsabs=1e-13 * track, **kw)
    ratio = (near + far) / track
    return ratio, (near_err + far_err) / track + abs(ratio) * track_err / track


@pytest.mark.parametrize("w", [1.5, 2.0, 3.0])
@pytest.mark.parametrize(("n", "b"), [(0.01, 2.0), (0.05, 2.0), (0.3, 2.0), (1.0, 1.0), (0.1, 0.5)])
def test_isotropic_coherence_is_the_quadrature_of_the_2d_psd(n, b, w):
    """The closed form ``2^(1-nu) / Gamma(nu) z^nu K_nu(z)`` against the defining integrals
    of the 2-D PSD (Basset's integral), for coherences from 0.004 to 0.99. QUADPACK's
    error bound is below 2e-11 of the ratio here (asserted < 1e-10); measured, the two
    agree to 1e-15. Tolerance: 1e-9 absolute (relative 3e-7 at the smallest coherence),
    above the quadrature's bound, far below any modelling error."""
    ratio, err = _quadrature_coherence(n, b, w)
    assert err < 1e-10
    assert float(isotropic_coherence(n, b, w)) == pytest.approx(ratio, abs=1e-9)


def test_isotropic_coherence_limits_and_shape():
    """w = 2 is ``z K_1(z)`` (1e-13: the closed form is evaluated through the scaled
    ``kve`` and logarithms, a few ulp per operation); 1 at n = 0 or b = 0 exactly; even
    in n; falling monotonically from 1 to 0; the shape of ``n`` is kept (a scalar gives a
    0-d array); wider tracks are less coherent, a larger waviness (more long-wave power)
    more; bad arguments name the field, the value and the unit."""
    n = np.geomspace(1e-4, 20.0, 400)
    z = 2 * np.pi * n * 2.0
    gamma = isotropic_coherence(n, 2.0)
    np.testing.assert_allclose(gamma, z * special.k1(z), rtol=1e-13, atol=1e-300)
    assert np.all(np.diff(gamma) < 0) and gamma[0] < 1.0 and 0.0 <= gamma[-1] < 1e-50
    np.testing.assert_array_equal(isotropic_coherence(-n, 2.0), gamma)
    np.testing.assert_array_equal(isotropic_coherence(n, 0.0), 1.0)
    assert isotropic_coherence(0.0, 2.0) == 1.0 and isotropic_coherence(0.3, 2.0).shape == ()
    assert isotropic_coherence(np.zeros((2, 3)), 2.0).shape == (2, 3)
    assert isotropic_coherence(0.1, 2.5) < isotropic_coherence(0.1, 2.0)
    assert isotropic_coherence(0.1, 2.0, 3.0) > isotropic_coherence(0.1, 2.0, 2.0)
    with pytest.raises(ParameterError, match=re.escape("track_m = -1.0 [m]: must not be negative")):
        isotropic_coherence(0.1, -1.0)
    with pytest.raises(ParameterError, match=re.escape("waviness = 0.0 [-]: must be positive")):
        isotropic_coherence(0.1, 2.0, 0.0)
    with pytest.raises(ParameterError, match=r"n: spatial frequencies \[cycles/m\] must be finite"):
        isotropic_coherence([0.1, np.nan], 2.0)


# ------------------------------------------------------------------ the generated pair
def test_right_track_is_the_per_harmonic_mix():
    """rfft(right) = gamma(n_k) rfft(left) + sqrt(1 - gamma^2) rfft(independent), the
    independent profile seeded from ``SeedSequence(seed).spawn(1)[0]``; the left track is
    ``iso8608_profile(..., seed)`` bit for bit. Tolerance: 1e-12 of the largest
    coefficient (two FFT round trips of 20 000 points: ~ eps log2(N) ~ 3e-15)."""
    road = RoadExcitation("D", seed=11, dx_m=0.1, waviness=2.5, track_m=1.9)
    left, right = road.profiles(2000.0)
    np.testing.assert_array_equal(left.height, iso8608_profile("D", 2000.0, 0.1, 11, 2.5).height)
    other_seed = np.random.SeedSequence(11).spawn(1)[0]
    other = iso8608_profile("D", 2000.0, 0.1, other_seed, 2.5).height
    spectra = [np.fft.rfft(h) for h in (left.height, right.height, other)]
    gamma = isotropic_coherence(np.fft.rfftfreq(left.x.size, 0.1), 1.9, 2.5)
    expected = gamma * spectra[0] + np.sqrt(1 - gamma**2) * spectra[2]
    np.testing.assert_allclose(spectra[1], expected, rtol=0, atol=1e-12 * np.abs(expected).max())
    assert right.road_class == "D" and right.waviness == 2.5
    np.testing.assert_array_equal(right.x, left.x)


#: Welch estimates shared by the statistical tests: 4 seeds x 20 km of class C road at
#: dx = 0.1 m, 2048-point Hann segments (204.8 m, 0.0049 cycles/m resolution), 50 %
#: overlap: 4 x 194 = 776 segments.
_FS, _NPERSEG, _SEEDS, _LENGTH = 10.0, 2048, range(4), 20_000.0
_SEGMENTS = len(_SEEDS) * (2 * int(_LENGTH * _FS) // _NPERSEG - 1)
#: Equivalent number of independent averages: Hann at 50 % overlap correlates adjacent
#: segments by 0.167, so ``K_eff = K / (1 + 2 * 0.167^2) ~ 0.95 K`` (Welch 1967); 0.9 K
#: is used, a little on the safe side.
_K_EFF = 0.9 * _SEGMENTS


@pytest.fixture(scope="module")
def welch_pair():
    """Seed-pooled Welch spectra of the default (isotropic, 2 m) road: the left and right
    auto-PSDs, their CSD and the difference track's PSD, summed over the seeds."""
    sums = {}
    for seed in _SEEDS:
        left, right = RoadExcitation("C", seed=seed, dx_m=1 / _FS).profiles(_LENGTH)
        kw = {"fs": _FS, "nperseg": _NPERSEG}
        f, pxy = signal.csd(left.height, right.height, **kw)
        for name, value in (
            ("xy", pxy),
            ("xx", signal.welch(left.height, **kw)[1]),
            ("yy", signal.welch(right.height, **kw)[1]),
            ("dd", signal.welch(left.height - right.height, **kw)[1]),
        ):
            sums[name] = sums.get(name, 0.0) + value
    return f, {k: v / len(_SEEDS) for k, v in sums.items()}


def _null_floor(n_bins: int, k: float) -> float:
    """The MSC a bin of true coherence 0 exceeds with probability 1e-3 / ``n_bins``: from
    ``k`` averages the estimate is then Beta(1, k - 1), ``P(C > x) = (1 - x)^(k - 1)``
    (~ 12 / k for the ~ 260 bins here); it also covers the bias ``(1 - C)^2 / k``."""
    return 1.0 - (1e-3 / n_bins) ** (1.0 / (k - 1.0))


def _msc_tolerance(c: np.ndarray, k: float) -> np.ndarray:
    """Per-bin tolerance of a Welch MSC estimate from ``k`` averages against the true
    ``c``: 5 standard deviations ``sqrt(2 c / k) (1 - c)`` (Carter 1987), plus
    :func:`_null_floor`, where that first-order deviation vanishes (c ~ 0)."""
    return 5 * np.sqrt(2 * c / k) * (1 - c) + _null_floor(c.size, k)


def test_generated_pair_has_the_isotropic_coherence(welch_pair):
    """Magnitude-squared coherence ``|Pxy|^2 / (Pxx Pyy)`` of the seed-pooled Welch
    spectra against ``gamma(n)^2``, bin by bin over 0.02 .. 1.28 cycles/m (coherence 0.8
    down to 1e-5; below 0.02 cycles/m a bin holds too few harmonics of the 20 km road).

    Statistics: with ``K_eff ~ 700`` averages the MSC scatters by 0.018 at C = 0.2 and
    by ~ 1 / K_eff where C ~ 0; tolerance :func:`_msc_tolerance` (5 standard deviations
    plus the null quantile, 0.018). Measured: the largest error is 0.49 of its tolerance,
    and 2.2 standard deviations where C > 0.05. ``scipy.signal.coherence`` of one seed
    (4x fewer averages) is held to the same rule. The cross-spectrum is real: the
    normalised coherency's real part is ``gamma`` (which the MSC cannot tell from
    ``-gamma``) and its imaginary part 0, each within 5 standard deviations
    ``(1 - C) / sqrt(2 K_eff)`` of a coherency component plus the same floor."""
    f, s = welch_pair
    band = (f >= 0.02) & (f < 1.28)
    gamma = isotropic_coherence(f[band], DEFAULT_TRACK_M)
    c = gamma**2
    msc = np.abs(s["xy"][band]) ** 2 / (s["xx"][band] * s["yy"][band])
    tol = _msc_tolerance(c, _K_EFF)
    assert np.all(np.abs(msc - c) <= tol), np.max(np.abs(msc - c) / tol)
    left, right = RoadExcitation("C", seed=0, dx_m=1 / _FS).profiles(_LENGTH)
    _, coh = signal.coherence(left.height, right.height, fs=_FS, nperseg=_NPERSEG)
    tol_seed = _msc_tolerance(c, _K_EFF / len(_SEEDS))
    assert np.all(np.abs(coh[band] - c) <= tol_seed), np.max(np.abs(coh[band] - c) / tol_seed)
    coherency = s["xy"][band] / np.sqrt(s["xx"][band] * s["yy"][band])
    tol_part = 5 * (1 - c) / np.sqrt(2 * _K_EFF) + _null_floor(c.size, _K_EFF)
    for part, expected in ((coherency.real, gamma), (coherency.imag, 0.0)):
        err = np.abs(part - expected)
        assert np.all(err <= tol_part), np.max(err / tol_part)


def _octave_bands(f):
    edges = 0.02 * 2.0 ** np.arange(7)  # 0.02 .. 1.28 cycles/m
    for lo, hi in itertools.pairwise(edges):
        yield (f >= lo) & (f < hi)


def test_difference_track_psd_and_each_track_psd(welch_pair):
    """The difference track ``z_L - z_R`` has PSD ``2 G(n) (1 - gamma(n))`` (both tracks
    ``G``, cross-spectrum ``gamma G``), and each track the class PSD ``G``: Welch band
    means over octave bands 0.02 .. 1.28 cycles/m against the band means of the model.

    Statistics: a PSD estimate from ``K_eff ~ 700`` averages scatters by ``1 / sqrt(K_eff)``
    ~ 3.8 % per bin; a band of ``m`` bins (adjacent Hann bins correlated, so ~ m / 2
    independent) by ``1 / sqrt(K_eff m / 2)``: 2.7 % in the lowest band (4 bins), 0.5 % in
    the highest (131). Tolerance: 4 of those per band (measured: within 1.5 %)."""
    f, s = welch_pair
    f, s = f[1:], {k: v[1:] for k, v in s.items()}  # no DC
    g = iso8608_psd(f, "C")
    gamma = isotropic_coherence(f, DEFAULT_TRACK_M)
    for band in _octave_bands(f):
        tol = 4 / np.sqrt(_K_EFF * band.sum() / 2)
        expected = 2 * g[band] * (1 - gamma[band])
        assert s["dd"][band].mean() / expected.mean() == pytest.approx(1.0, rel=tol)
        for track in ("xx", "yy"):
            assert s[track][band].mean() / g[band].mean() == pytest.approx(1.0, rel=tol), track


def test_zero_track_spacing_gives_identical_tracks():
    """b = 0: gamma = 1 at every harmonic, the two tracks (and so the four frame points'
    left and right mounts) are the same, bit for bit; a tiny spacing is continuous with it
    (1 mm: 1 - gamma ~ z^2 ln z ~ 1e-5 at the top of the band, so the tracks differ by
    ~ 1e-3 of their height: tolerance 1e-2)."""
    road = RoadExcitation("C", seed=3, track_m=0.0)
    left, right = road.profiles(500.0)
    np.testing.assert_array_equal(left.height, right.height)
    d = road.sample(np.linspace(0.0, 20.0, 2001), P).displacement[:, :, 2]
    np.testing.assert_array_equal(d[:, 0], d[:, 1])
    np.testing.assert_array_equal(d[:, 2], d[:, 3])
    _, near = dataclasses.replace(road, track_m=1e-3).profiles(500.0)
    scale = np.abs(left.height).max()
    np.testing.assert_allclose(near.height, left.height, rtol=0, atol=1e-2 * scale)
    assert np.abs(near.height - left.height).max() > 0


def test_constant_correlation_is_kept_and_ignores_the_coherence():
    """A number for ``track_correlation`` is the old model, ``c left + sqrt(1 - c^2) O``
    on the whole profile (tested exactly in test_excitation.py): the tracks do not depend
    on ``track_m`` (which only places the frame points), and the left track is the same
    in every mode."""
    left_iso, right_iso = RoadExcitation("C", seed=9).profiles(300.0)
    for c in (0.0, 0.8):
        left_a, right_a = RoadExcitation("C", seed=9, track_correlation=c).profiles(300.0)
        _, right_b = RoadExcitation("C", seed=9, track_correlation=c, track_m=0.7).profiles(300.0)
        np.testing.assert_array_equal(right_a.height, right_b.height)
        np.testing.assert_array_equal(left_a.height, left_iso.height)
        assert not np.allclose(right_a.height, right_iso.height)


# ------------------------------------------------------------------------------- spec
def test_track_spec_key_and_defaults():
    """``track`` [m] sets ``track_m`` (0 allowed), ``correlation`` left out is the
    isotropic default (None, not written back by to_spec), both round-trip."""
    road = RoadExcitation()
    assert road.track_m == DEFAULT_TRACK_M == 2.0 and road.track_correlation is None
    assert "correlation" not in road.to_spec() and "track=2.0" in road.to_spec()
    for spec, expected in [
        ("road:track=1.8", RoadExcitation(track_m=1.8)),
        ("road:track=0", RoadExcitation(track_m=0.0)),
        ("road:track=2.1,correlation=0.8", RoadExcitation(track_m=2.1, track_correlation=0.8)),
    ]:
        exc = parse_excitation(spec)
        assert exc == expected
        assert parse_excitation(exc.to_spec()) == exc
    assert "tracks 2 m apart, isotropic" in road.sample([0.0], P).label
    assert "correlated 0.8" in RoadExcitation(track_correlation=0.8).sample([0.0], P).label


@pytest.mark.parametrize(
    ("raw", "value", "message"),
    [
        ("-1", -1.0, "-1.0 [m]: must not be negative"),
        ("inf", float("inf"), "inf [m]: must be finite"),
    ],
)
def test_bad_track_values_name_field_value_and_unit(raw, value, message):
    """The spec names ``road.track``, the constructor ``track_m``; both the value and the
    unit (the same check, declared once on the field)."""
    with pytest.raises(ParameterError, match=re.escape(f"road.track = {message}")):
        parse_excitation(f"road:track={raw}")
    with pytest.raises(ParameterError, match=re.escape(f"track_m = {message}")):
        RoadExcitation(track_m=value)


# ---------------------------------------------------------------- frame between tracks
def test_track_weights_are_the_rigid_beam():
    """Left track at +b/2, right at -b/2, the mean at 0, linear in y (overhang
    extrapolates), the mean everywhere for b = 0; the weights sum to 1."""
    w = track_weights([1.0, -1.0, 0.0, 0.5, 1.5], 2.0)
    np.testing.assert_allclose(
        w, [[1, 0], [0, 1], [0.5, 0.5], [0.75, 0.25], [1.25, -0.25]], rtol=0, atol=1e-15
    )
    np.testing.assert_array_equal(track_weights([0.6, -0.6, 3.0], 0.0), 0.5)
    np.testing.assert_allclose(track_weights(P.positions[:, 1], 1.9).sum(axis=1), 1.0)
    with pytest.raises(ParameterError, match=re.escape("track_m = -0.1 [m]: must not be negative")):
        track_weights([0.0], -0.1)


def test_frame_points_interpolate_between_the_tracks():
    """Without the chassis filter, at times putting the rear mounts on grid points: with
    the tracks exactly as wide as the rear mounts (b = 2 x 0.6 m) the rear-left frame
    point is the left track and the rear-right the right one; with the default 2 m the
    mounts get ``((b/2 + y) z_L + (b/2 - y) z_R) / b`` and a mount pair's mean is the
    frame at y = 0, the tracks' mean. With the filter the same weights apply to the
    filtered tracks (velocities too). Tolerance 1e-15 m / 1e-13 m/s: a sum of two
    products, against the spline's grid values (round-off)."""
    y_rear = P.positions[2, 1]
    assert y_rear == -P.positions[3, 1] > 0
    v = 10.0
    t = np.arange(0, 400) * 0.05 / v
    narrow = RoadExcitation("B", v, seed=6, chassis_hz=None, length_m=100.0, track_m=2 * y_rear)
    left, right = narrow.profiles()
    d = narrow.sample(t, P).displacement[:, :, 2]
    np.testing.assert_allclose(d[:, 2], left.height[:400], rtol=0, atol=1e-15)
    np.testing.assert_allclose(d[:, 3], right.height[:400], rtol=0, atol=1e-15)
    for chassis_hz in (None, 1.8):
        road = RoadExcitation("B", v, seed=6, chassis_hz=chassis_hz, length_m=100.0)
        left, right = road.profiles()
        tracks = _frame_spline(road, 100.0)(np.arange(400) * 0.05)  # rear: x = v t
        tracks_v = v * _frame_spline(road, 100.0)(np.arange(400) * 0.05, 1)
        motion = road.sample(t, P)
        for i in (2, 3):
            y = P.positions[i, 1]
            wl, wr = (1 + y) / 2, (1 - y) / 2
            expected = wl * tracks[:, 0] + wr * tracks[:, 1]
            np.testing.assert_allclose(motion.displacement[:, i, 2], expected, atol=1e-15)
            expected_v = wl * tracks_v[:, 0] + wr * tracks_v[:, 1]
            np.testing.assert_allclose(motion.velocity[:, i, 2], expected_v, atol=1e-13)
        mean = motion.displacement[:, 2:, 2].mean(axis=1)
        np.testing.assert_allclose(mean, tracks.mean(axis=1), rtol=0, atol=1e-15)
        if chassis_hz is None:
            np.testing.assert_allclose(tracks[:, 0], left.height[:400], rtol=0, atol=1e-15)


def test_a_track_with_its_unit_in_a_spec_and_a_string_in_the_constructor():
    """A spec's number may carry its unit (``track=190cm``); a unit of another kind is
    refused naming both; the constructor takes numbers only."""
    assert parse_excitation("road:track=190cm").track_m == pytest.approx(1.9)
    with pytest.raises(ParameterError, match=re.escape("road.track = '2kg': kg is not a unit")):
        parse_excitation("road:track=2kg")
    with pytest.raises(ParameterError, match=re.escape("track_m = '2m': expected a number [m]")):
        RoadExcitation(track_m="2m")
