"""ISO 8608 random road: the class PSD, the profile generator and :class:`RoadExcitation`.

:func:`iso8608_psd` and :func:`iso8608_profile` describe and generate one wheel track;
:func:`isotropic_coherence` is the coherence of two parallel tracks of an isotropic
surface; :class:`RoadExcitation` drives the cab over two such tracks, the frame rigid
between them (:func:`track_weights`), the rear mounts delayed by the wheelbase, through
the truck's primary suspension (:mod:`cabctl.excitation.chassis`).
"""

from __future__ import annotations

import dataclasses
import functools
import math
import numbers
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from cabctl.cab.params import CabParams
from cabctl.cab.truck import TruckParams
from cabctl.core.errors import ParameterError
from cabctl.core.validation import check_choice, check_number
from cabctl.excitation.base import Excitation, check_times, require_params, wheelbase
from cabctl.excitation.chassis import (
    frame_response,
    mount_profiles,
    mount_road_offsets,
    truck_of,
    truck_text,
)
from cabctl.excitation.fields import PLAUSIBLE_SPEED, SPEED_KMH, check_fields, spec_field
from cabctl.excitation.periodic import _ramp

__all__ = [
    "DEFAULT_ROAD_UNIT_M",
    "DEFAULT_TRACK_M",
    "MIN_SPATIAL_FREQUENCY",
    "REFERENCE_SPATIAL_FREQUENCY",
    "ROAD_CLASSES",
    "TRUCK_RAMP_S",
    "PeriodicHermite",
    "RoadExcitation",
    "RoadLanes",
    "RoadProfile",
    "iso8608_profile",
    "iso8608_psd",
    "isotropic_coherence",
    "lane_key",
    "track_weights",
]

#: ISO 8608 class mean displacement PSD ``Gd(n0)`` at ``n0 = 0.1`` cycles/m [m^3]; each
#: class is 4x (6 dB in amplitude) above the previous one.
ROAD_CLASSES = {c: 16e-6 * 4.0**i for i, c in enumerate("ABCDEFGH")}

#: ISO 8608 reference spatial frequency ``n0`` [cycles/m].
REFERENCE_SPATIAL_FREQUENCY = 0.1

#: Long-wave end of the generated band [cycles/m] (ISO 8608 band 0.011 .. 2.83 cycles/m):
#: longer waves are grade changes, not roughness.
MIN_SPATIAL_FREQUENCY = 0.011

#: Default wheel-track spacing [m]: the lateral distance between the left and right wheel
#: paths of a heavy truck (track widths of steer and drive axles are about 1.9 .. 2.1 m).
DEFAULT_TRACK_M = 2.0

#: Ramp-in [s] of a road through a truck unless ``ramp_s`` says otherwise: about 1.5
#: periods of the cab's lowest (roll) mode, so the cab settles onto the moving frame.
TRUCK_RAMP_S = 2.0

#: Unit [m] to which the default road length is rounded up (see RoadExcitation).
DEFAULT_ROAD_UNIT_M = 1000.0

_MAX_PROFILE_POINTS = 2**26


def _check_road_class(value) -> str:
    return check_choice("road_class", value, ROAD_CLASSES)


@dataclass(frozen=True, eq=False)
class RoadProfile:
    """A sampled road height profile, periodic with period ``length_m``.

    Attributes
    ----------
    x : ndarray, shape (N,)
        Distance along the road, ``0, dx, ..., (N - 1) dx`` [m].
    height : ndarray, shape (N,)
        Road height [m] (zero mean).
    road_class : str
        ISO 8608 class, ``"A"`` .. ``"H"``.
    waviness : float
        PSD exponent ``w`` [-].
    """

    x: np.ndarray
    height: np.ndarray
    road_class: str
    waviness: float = 2.0

    def __post_init__(self) -> None:
        x = np.array(self.x, dtype=float)
        h = np.array(self.height, dtype=float)
        if x.ndim != 1 or x.shape != h.shape or x.size < 2:
            raise ParameterError(
                f"RoadProfile: x [m] and height [m] must be equal 1-D arrays, got "
                f"{x.shape} and {h.shape}"
            )
        x.setflags(write=False)
        h.setflags(write=False)
        object.__setattr__(self, "x", x)
        object.__setattr__(self, "height", h)
        object.__setattr__(self, "road_class", _check_road_class(self.road_class))

    @property
    def dx_m(self) -> float:
        """Sample spacing [m]."""
        return float(self.x[1] - self.x[0])

    @property
    def length_m(self) -> float:
        """Period of the profile, ``N dx`` [m]."""
        return self.x.size * self.dx_m


def iso8608_psd(n, road_class: str = "C", waviness: float = 2.0) -> np.ndarray:
    """ISO 8608 class mean displacement PSD ``Gd(n) = Gd(n0) (n / n0)^-w`` [m^3].

    Parameters
    ----------
    n : array_like
        Spatial frequency [cycles/m], > 0.
    road_class : str
        ``"A"`` .. ``"H"`` (case-insensitive).
    waviness : float
        Exponent ``w`` [-] (2 in ISO 8608).
    """
    level = ROAD_CLASSES[_check_road_class(road_class)]
    w = check_number("waviness", waviness, "-", positive=True)
    return level * (np.asarray(n, dtype=float) / REFERENCE_SPATIAL_FREQUENCY) ** (-w)


def iso8608_profile(
    road_class: str,
    length_m: float,
    dx_m: float,
    seed=None,
    waviness: float = 2.0,
) -> RoadProfile:
    """An ISO 8608 random road profile by harmonic superposition with random phases.

    ``h(x) = sum_k sqrt(2 Gd(n_k) dn) cos(2 pi n_k x + phi_k)`` with ``n_k = k / L``,
    ``dn = 1 / L`` and ``phi_k`` uniform on ``[0, 2 pi)``, evaluated exactly on the grid by
    an inverse real FFT. The band is ``max(1 / L, 0.011) <= n < 1 / (2 dx)`` cycles/m: the
    long-wave end is capped at 0.011 cycles/m (90 m waves) as ISO 8608 does; the Nyquist
    frequency itself is left out. The one-sided PSD of the profile is ``Gd(n)`` across the
    band, and the profile is periodic with period ``L = N dx``.

    Parameters
    ----------
    road_class : str
        ``"A"`` (very good) .. ``"H"`` (very poor), case-insensitive; class mean
        ``Gd(0.1 cycles/m)`` in :data:`ROAD_CLASSES`.
    length_m : float
        Profile length [m]; rounded to ``N = round(length_m / dx_m)`` samples.
    dx_m : float
        Sample spacing [m].
    seed : int, numpy.random.SeedSequence or numpy.random.Generator, optional
        Seed for ``numpy.random.default_rng``; same seed, same profile. The phases of the
        classes share the stream, so for one seed class B is exactly 2x class A.
    waviness : float
        PSD exponent ``w`` [-], default 2.
    """
    spectrum, n_points, dx, road_class, w = _iso8608_spectrum(
        road_class, length_m, dx_m, seed, waviness
    )
    return _profile(spectrum, n_points, dx, road_class, w)


def _iso8608_spectrum(road_class, length_m, dx_m, seed, waviness):
    """The checked arguments of :func:`iso8608_profile` and the ``rfft`` spectrum of its
    profile: ``(spectrum, n_points, dx, road_class, waviness)``."""
    road_class = _check_road_class(road_class)
    length = check_number("length_m", length_m, "m", positive=True)
    dx = check_number("dx_m", dx_m, "m", positive=True)
    w = check_number("waviness", waviness, "-", positive=True)
    if isinstance(seed, bool) or (isinstance(seed, numbers.Integral) and seed < 0):
        raise ParameterError(f"seed = {seed!r}: expected a non-negative integer [-]")
    ratio = length / dx  # inf for extreme values: checked before it is rounded
    n_points = round(ratio) if ratio <= _MAX_PROFILE_POINTS else math.inf
    if n_points < 4:
        raise ParameterError(
            f"length_m = {length:g} [m] with dx_m = {dx:g} [m]: fewer than 4 samples"
        )
    if n_points > _MAX_PROFILE_POINTS:
        raise ParameterError(
            f"length_m = {length:g} [m] with dx_m = {dx:g} [m]: {ratio:.3g} samples, more "
            f"than {_MAX_PROFILE_POINTS}; use a coarser dx_m or a shorter road"
        )
    period = n_points * dx
    k = np.arange(1, (n_points - 1) // 2 + 1)  # no DC, no Nyquist bin
    n = k / period
    keep = n >= MIN_SPATIAL_FREQUENCY
    if not keep.any():
        raise ParameterError(
            f"dx_m = {dx:g} [m]: the band up to 1 / (2 dx) = {0.5 / dx:g} cycles/m lies below "
            f"the ISO 8608 long-wave end {MIN_SPATIAL_FREQUENCY:g} cycles/m"
        )
    phases = np.random.default_rng(seed).uniform(0.0, 2.0 * np.pi, size=k.size)
    spectrum = np.zeros(n_points // 2 + 1, dtype=complex)
    spectrum[k] = _half_amplitudes(n_points, dx, road_class, w) * np.exp(1j * phases)
    return spectrum, n_points, dx, road_class, w


@functools.lru_cache(maxsize=8)
def _half_amplitudes(n_points: int, dx: float, road_class: str, w: float) -> np.ndarray:
    """``0.5 N a_k`` of :func:`_iso8608_spectrum`'s harmonics ``k = 1 ..`` (the amplitudes
    ``a_k`` of the class PSD, 0 below the long-wave end): the same for every seed, so
    made once for a sweep of roads that differ in their seeds (read-only)."""
    period = n_points * dx
    n = np.arange(1, (n_points - 1) // 2 + 1) / period
    keep = n >= MIN_SPATIAL_FREQUENCY
    amplitude = np.where(keep, np.sqrt(2.0 * iso8608_psd(n, road_class, w) / period), 0.0)
    half = 0.5 * n_points * amplitude
    half.setflags(write=False)
    return half


def _profile(spectrum, n_points: int, dx: float, road_class: str, waviness: float) -> RoadProfile:
    """The profile of an ``rfft`` spectrum on the grid ``0, dx, ..., (N - 1) dx``."""
    return RoadProfile(
        x=np.arange(n_points) * dx,
        height=np.fft.irfft(spectrum, n=n_points),
        road_class=road_class,
        waviness=waviness,
    )


def isotropic_coherence(n, track_m: float, waviness: float = 2.0) -> np.ndarray:
    """Coherence of two parallel wheel tracks ``track_m`` apart on an isotropic road [-].

    For an isotropic (direction-independent) random surface whose single-track PSD is
    the power law ``G(n) = Gd(n0) (n / n0)^-w`` of ISO 8608, the cross-spectral density of
    two parallel tracks a distance ``b`` apart, divided by ``G(n)``, is real and equals

    ``gamma(n) = 2^(1 - nu) / Gamma(nu) z^nu K_nu(z)``, ``z = 2 pi n b``, ``nu = w / 2``,

    with ``K_nu`` the modified Bessel function of the second kind; for the ISO waviness
    ``w = 2`` that is ``z K_1(z)``. It falls from 1 at long wavelengths (or ``b = 0``) to
    0 at wavelengths short against the spacing: for ``b = 2 m`` and ``w = 2`` it is 0.91
    at 40 m wavelength, 0.77 at 20 m, 0.5 at 10 m and 0.06 at 3.3 m.

    Derivation (Robson's use of isotropy for road surfaces; Kamash & Robson 1978; Bogsjo
    2007): the 2-D PSD of an isotropic surface with that track PSD is
    ``S2(kappa) ~ kappa^-(w + 1)``; the track PSD is ``int S2(sqrt(n^2 + m^2)) dm`` and
    the cross-PSD ``int S2(sqrt(n^2 + m^2)) cos(2 pi m b) dm`` over the lateral
    wavenumber ``m``, and Basset's integral gives their ratio in closed form (checked
    against numerical quadrature in the tests).

    Being real, ``gamma`` is both the normalised cross-spectrum and the coherence
    (magnitude of the coherency); ``scipy.signal.coherence`` estimates its square, the
    magnitude-squared coherence ``|G_LR|^2 / (G_LL G_RR)``.

    Parameters
    ----------
    n : array_like
        Spatial frequency [cycles/m], finite; the coherence is even in ``n``.
    track_m : float
        Lateral distance between the two tracks [m], >= 0 (0: identical tracks).
    waviness : float
        PSD exponent ``w`` [-], > 0 (2 in ISO 8608).

    Returns
    -------
    ndarray, shape of ``n``
        ``gamma(n)`` [-], in ``[0, 1]``; exactly 1 where ``n b = 0``.
    """
    from scipy import special  # loaded with the first coherent road, not on import

    b = check_number("track_m", track_m, "m", nonnegative=True)
    w = check_number("waviness", waviness, "-", positive=True)
    freq = np.asarray(n, dtype=float)
    if not np.all(np.isfinite(freq)):
        raise ParameterError("n: spatial frequencies [cycles/m] must be finite")
    z = np.atleast_1d(2.0 * np.pi * b * np.abs(freq))
    nu = 0.5 * w
    gamma = np.ones(z.shape)
    pos = z > 0.0
    zp = z[pos]
    # z^nu K_nu(z) = exp(nu ln z - z) kve(nu, z): no overflow or underflow for z > 0
    log_scale = (1.0 - nu) * math.log(2.0) - special.gammaln(nu)
    gamma[pos] = np.exp(log_scale + nu * np.log(zp) - zp) * special.kve(nu, zp)
    return np.clip(gamma, 0.0, 1.0).reshape(freq.shape)


@functools.lru_cache(maxsize=8)
def _track_coherence(size: int, period: float, track_m: float, w: float):
    """``(gamma, sqrt(1 - gamma^2))`` of :func:`isotropic_coherence` at the harmonics
    ``k / period``, ``k = 0 .. size - 1``: the same for every seed (read-only)."""
    gamma = isotropic_coherence(np.arange(size) / period, track_m, w)
    rest = np.sqrt(1.0 - gamma * gamma)
    for array in (gamma, rest):
        array.setflags(write=False)
    return gamma, rest


def track_weights(y_m, track_m: float) -> np.ndarray:
    """Weights of the left and right wheel track in the frame height at lateral positions
    ``y`` [-]: the frame cross-section rigid between the tracks (a beam axle).

    The left track runs at ``y = +b / 2``, the right at ``-b / 2`` (ISO 8855: Y to the
    left); a frame point at ``y`` moves ``((b / 2 + y) z_L + (b / 2 - y) z_R) / b``, linear
    in ``y`` (beyond a track the beam's overhang extrapolates). For ``b = 0`` the two
    tracks coincide and each point gets their mean.

    Parameters
    ----------
    y_m : array_like, shape (m,)
        Lateral positions of the frame points [m].
    track_m : float
        Wheel-track spacing ``b`` [m], >= 0.

    Returns
    -------
    ndarray, shape (m, 2)
        ``[w_L, w_R]`` per point [-], summing to 1.
    """
    b = check_number("track_m", track_m, "m", nonnegative=True)
    y = np.atleast_1d(np.asarray(y_m, dtype=float))
    if y.ndim != 1 or not np.all(np.isfinite(y)):
        raise ParameterError(f"y_m: expected finite lateral positions [m], got {y_m!r}")
    if b == 0.0:
        return np.full((y.size, 2), 0.5)
    left = (0.5 * b + y) / b
    return np.column_stack([left, (0.5 * b - y) / b])


@dataclass(frozen=True)
class RoadExcitation(Excitation):
    """ISO 8608 random road under the cab mounts, through the truck's primary suspension.

    Modelling choices
    -----------------
    - **Tracks.** Two wheel tracks ``track_m`` apart (the left at ``y = +b / 2``, the
      right at ``-b / 2``). The left track is ``iso8608_profile(road_class, L, dx_m,
      seed)``; the right one mixes it with an independent profile ``O`` of the same class
      (seeded from ``SeedSequence(seed).spawn(1)[0]``). By default
      (``track_correlation=None``) the road is isotropic: per Fourier harmonic ``n_k``
      the right track's coefficient is ``gamma(n_k) L_k + sqrt(1 - gamma(n_k)^2) O_k``
      with ``gamma`` = :func:`isotropic_coherence` ``(n_k, track_m, waviness)``, so both
      tracks have the class PSD and their cross-spectrum is ``gamma(n) G(n)``: coherent
      at wavelengths of tens of metres, independent at a metre or two, and identical for
      ``track_m = 0``. A number ``c = track_correlation`` instead mixes the whole
      profiles, ``c left + sqrt(1 - c^2) O``: one correlation at every wavelength (0:
      independent tracks, 1: identical).
    - **Frame between the tracks.** The cab mounts sit at ``y = +-0.6 .. 0.66 m``, not on
      the wheel paths. The truck frame's cross-section is taken as rigid between the two
      tracks (a beam axle): the frame point of a mount at ``y`` (``params.positions[:, 1]``) moves
      ``((b / 2 + y) z_L + (b / 2 - y) z_R) / b`` (:func:`track_weights`), ``z`` the
      per-track frame motion after the primary suspension (linear, so the order does not
      matter), the velocities alike; for ``b = 0`` the mean of the tracks. So the mounts
      see the frame's roll, ``(z_L - z_R) / b``, times their lateral spacing, and a
      mount pair's height difference is ``2 |y| / b`` of the tracks' (about 0.6 for the
      default cab on 2 m tracks).
    - **Delay.** The front mounts are at road position ``wheelbase + v t`` and the rear
      mounts ``wheelbase`` behind, i.e. they see the same road ``wheelbase / v`` later
      (``wheelbase`` = mean front minus mean rear mount x,
      :func:`~cabctl.excitation.wheelbase`; ``params`` is required, and also gives the
      mounts' lateral positions).
    - **Primary suspension.** The cab mounts sit on the truck frame, not on the road. Each
      track's frame motion follows its road through a base-excited second-order
      filter ``H(s) = (2 zeta w s + w^2) / (s^2 + 2 zeta w s + w^2)`` (natural frequency
      ``chassis_hz``, damping ratio ``chassis_damping``): a quarter-vehicle without tyre
      and wheel hop, frame pitch and flex ignored. Because the generated road is periodic
      and the speed constant, the filter is applied as its exact **steady-state** response
      per Fourier harmonic (:func:`~cabctl.excitation.chassis.frame_response`,
      :func:`~cabctl.excitation.chassis.chassis_transfer`) instead of a
      time-stepping ``lsim``: no start-up transient (the truck has been driving on this
      road forever), no time-step error, any sample spacing, and the same answer as
      ``lsim`` once its transient has decayed (tested). The frame velocity is the filter's
      state derivative ``j w Z``. With ``chassis_hz=None`` the frame follows the road
      directly, velocity ``v dh/dx``.
    - **The truck** (``truck``, a :class:`~cabctl.cab.truck.TruckParams`; None, the
      default, keeps the filter above). The frame under the mounts is the truck's chassis
      model (:mod:`cabctl.excitation.chassis`): its wheels in the two road tracks (left
      wheels in the left one), each axle meeting the road its ``x`` behind the front axle,
      so the frame heaves, pitches with the axle delay, rolls, twists and bends; the
      frame height at each mount point is computed exactly per Fourier harmonic,
      ``Z_i = sum_w H_iw(j w_k) R_k exp(j 2 pi n_k x_w)``, the velocity ``j w_k Z_i``,
      as for the filter. The truck's front axle starts at road position ``wheelbase`` (the
      rearmost at 0). ``chassis_hz`` and ``chassis_damping`` then play no part; a
      one-axle truck (:meth:`~cabctl.cab.truck.TruckParams.filter`) is that filter.
    - **Ramp** (``ramp_s``). The frame motion is multiplied by the cosine ramp
      ``r(t) = (1 - cos(pi t / ramp_s)) / 2`` up to ``ramp_s`` (1 after), the velocity
      by the product rule, as a sine's ``ramp_s`` does: the frame starts at its design
      pose at rest, where the cab starts, so a run has no start jolt; 0 is no ramp, the
      frame starting wherever the road puts it. None (the default) is
      :data:`TRUCK_RAMP_S` = 2 s through a truck and 0 through the filter, whose runs
      stay those of earlier versions.
    - **Between grid points** displacement and velocity come from a periodic cubic
      Hermite interpolant through the grid values and slopes (:class:`PeriodicHermite`),
      so the sampled velocity is the exact derivative of the sampled displacement and
      equals the filter's at the grid.
    - **Length.** ``length_m=None`` generates the shortest whole number of kilometres
      (:data:`DEFAULT_ROAD_UNIT_M`, at least 1 km) that covers the sampled trip
      ``wheelbase + v max(t)``, so runs up to 1 km share the same road for a seed; beyond
      that the road changes with the horizon: pass ``length_m`` to fix it. Beyond
      ``length_m`` the periodic profile repeats.

    Parameters
    ----------
    road_class : str
        ISO 8608 class ``"A"`` .. ``"H"``, case-insensitive.
    speed_m_s : float
        Vehicle speed [m/s] (default 60 km/h).
    seed : int or None
        Seed [-]; None draws one at construction (then kept, so samples repeat).
    length_m : float or None
        Road length [m] (see above).
    track_m : float
        Wheel-track spacing, the lateral distance between the left and right wheel paths
        [m], >= 0 (default :data:`DEFAULT_TRACK_M` = 2 m: heavy-truck track widths are
        about 1.9 .. 2.1 m).
    track_correlation : float or None
        None (default): the isotropic coherence of tracks ``track_m`` apart; a number
        ``c``: one correlation of the right track with the left at every wavelength [-],
        0 .. 1.
    chassis_hz : float or None
        Primary-suspension natural frequency [Hz]; None: no filter.
    chassis_damping : float
        Primary-suspension damping ratio [-], > 0.
    truck : TruckParams, str or None
        The truck under the cab (see The truck); text names a built-in truck (``6x4``,
        ``4x2``, ``filter``) or a truck file ``FILE.toml``; None: the filter.
    ramp_s : float or None
        Length of the ramp-in [s], >= 0; None: 2 s with a truck, 0 without (see Ramp).
    dx_m : float
        Road sample spacing [m] (0.05 m resolves 2 x 167 Hz at 60 km/h).
    waviness : float
        ISO 8608 PSD exponent [-].
    """

    road_class: str = spec_field("class", default="C", choices=ROAD_CLASSES)
    speed_m_s: float = spec_field(
        "speed",
        "m/s",
        default=60.0 / 3.6,
        positive=True,
        aliases=(SPEED_KMH,),
        plausible=PLAUSIBLE_SPEED,
    )
    seed: int | None = spec_field("seed", default=0, seed=True, optional=True)
    length_m: float | None = spec_field("length", "m", default=None, positive=True, optional=True)
    track_m: float = spec_field("track", "m", default=DEFAULT_TRACK_M, nonnegative=True)
    track_correlation: float | None = spec_field(
        "correlation", default=None, minimum=0.0, maximum=1.0, optional=True
    )
    chassis_hz: float | None = spec_field(
        "chassis_hz", "Hz", default=1.8, positive=True, optional=True, spec_none=True
    )
    chassis_damping: float = spec_field("chassis_damping", default=0.25, positive=True)
    truck: TruckParams | None = spec_field(  # noqa: RUF009 - a frozen dataclass, or None
        "truck", default=None, optional=True, convert=truck_of, text=truck_text
    )
    ramp_s: float | None = spec_field("ramp", "s", default=None, nonnegative=True, optional=True)
    dx_m: float = spec_field("dx", "m", default=0.05, positive=True)
    waviness: float = spec_field("waviness", default=2.0, positive=True)

    kind: ClassVar[str] = "road"

    def __post_init__(self) -> None:
        check_fields(self)
        if self.seed is None:  # drawn once, then kept: samples repeat
            object.__setattr__(self, "seed", int(np.random.SeedSequence().entropy))

    @property
    def ramp_length_s(self) -> float:
        """The ramp-in length in effect [s]: ``ramp_s``, or when None :data:`TRUCK_RAMP_S`
        with a truck and 0 without one (the road of earlier versions, unchanged)."""
        if self.ramp_s is not None:
            return self.ramp_s
        return TRUCK_RAMP_S if self.truck is not None else 0.0

    @property
    def duration_hint(self) -> float | None:
        """``length_m / speed_m_s`` [s] when a length is set, else None."""
        return None if self.length_m is None else self.length_m / self.speed_m_s

    def profiles(self, length_m: float | None = None) -> tuple[RoadProfile, RoadProfile]:
        """The left and right track profiles (``length_m`` defaults to the field, or 1 km);
        see Tracks."""
        length = length_m or self.length_m or DEFAULT_ROAD_UNIT_M
        args = (self.road_class, length, self.dx_m)
        spectrum, n_points, dx, road_class, w = _iso8608_spectrum(*args, self.seed, self.waviness)
        left = _profile(spectrum, n_points, dx, road_class, w)
        other_seed = np.random.SeedSequence(self.seed).spawn(1)[0]
        c = self.track_correlation
        if c is not None:
            other = iso8608_profile(*args, other_seed, self.waviness)
            right = c * left.height + math.sqrt(1.0 - c * c) * other.height
            return left, dataclasses.replace(left, height=right)
        if self.track_m == 0.0:  # gamma = 1 at every harmonic: the same track
            return left, left
        other, *_ = _iso8608_spectrum(*args, other_seed, self.waviness)
        gamma, rest = _track_coherence(spectrum.size, n_points * dx, self.track_m, w)
        other *= rest
        other += gamma * spectrum
        del spectrum
        return left, _profile(other, n_points, dx, road_class, w)

    def for_horizon(self, t_end: float, params: CabParams | None = None) -> RoadExcitation:
        """With ``length_m=None``: this road with the length that sampling up to ``t_end``
        picks fixed, so that pieces of the horizon sample the same road (see Length)."""
        if self.length_m is not None:
            return self
        offsets = self._offsets(require_params(params, "RoadExcitation"))
        return dataclasses.replace(self, length_m=self._covering_length(offsets.max(), t_end))

    def _offsets(self, params: CabParams) -> np.ndarray:
        """Road position of each mount's reference point at ``t = 0`` [m] (The truck)."""
        base = wheelbase(params)
        if self.truck is None:
            return np.array([base, base, 0.0, 0.0])
        return mount_road_offsets(self.truck, base)

    def _covering_length(self, base: float, t_max: float) -> float:
        """Whole kilometres of road covering the trip ``base + v t_max`` [m] (``base``: the
        farthest starting point, the wheelbase of the mounts or the truck)."""
        trip = base + self.speed_m_s * max(float(t_max), 0.0)
        return DEFAULT_ROAD_UNIT_M * max(1, math.ceil(trip / DEFAULT_ROAD_UNIT_M))

    def sampling_key(self, params: CabParams | None) -> tuple:
        """The wheelbase and the mounts' lateral positions [m] (with a truck: the mounts'
        frame points, x and y): all the motion reads of the cab."""
        if params is None:
            return ()
        if self.truck is not None:
            return (wheelbase(params), *(float(v) for v in np.ravel(params.frame_points[:, :2])))
        return (wheelbase(params), *(float(y) for y in params.positions[:, 1]))

    def _axis_motion(self, t: np.ndarray, params: CabParams | None = None):
        """Frame motion at the times ``t`` [s]; ``params`` gives the wheelbase."""
        t = check_times(t)
        offsets = self._offsets(require_params(params, "RoadExcitation"))
        v = self.speed_m_s
        length = self.length_m or self._covering_length(offsets.max(), t.max())
        d = np.empty((t.size, 4))
        dv = np.empty((t.size, 4))
        if self.truck is None:
            spline = _frame_spline(self, length)
            weights = track_weights(params.positions[:, 1], self.track_m)  # (4, 2): w_L, w_R
            for pair in (slice(0, 2), slice(2, 4)):  # FL, FR; RL, RR
                x = offsets[pair.start] + v * t
                w_left, w_right = weights[pair, 0], weights[pair, 1]
                z, slope = spline.values_and_slopes(x)  # (n, 2) each: left, right track
                d[:, pair] = z[:, :1] * w_left + z[:, 1:] * w_right
                dv[:, pair] = v * (slope[:, :1] * w_left + slope[:, 1:] * w_right)
            filt = (
                "frame" if self.chassis_hz is None else f"frame via {self.chassis_hz:g} Hz chassis"
            )
        else:
            points = tuple(map(tuple, self.truck.mount_points(params)))
            spline = _truck_spline(self, length, points)
            for offset in np.unique(offsets):
                at = offsets == offset
                z, slope = spline.values_and_slopes(offset + v * t)
                d[:, at] = z[:, at]
                dv[:, at] = v * slope[:, at]
            filt = f"frame on the {self.truck.name} truck"
        ramp_s = self.ramp_length_s
        if ramp_s > 0.0:
            r, dr = _ramp(t, ramp_s)
            dv *= r[:, None]
            dv += dr[:, None] * d
            d *= r[:, None]
            filt += f", ramped in over {ramp_s:g} s"
        c = self.track_correlation
        tracks = f"tracks {self.track_m:g} m apart, " + (
            "isotropic" if c is None else f"correlated {c:g}"
        )
        label = f"ISO 8608 class {self.road_class} road at {3.6 * v:g} km/h ({tracks}; {filt})"
        return t, "z", d, dv, label


def lane_key(road: RoadExcitation, params: CabParams):
    """What roads sampled together by :func:`lane_inputs` must share (speed, spacing,
    length, ramp, track and what they read of the cab), or None for a road that is not
    (one on a truck)."""
    if not isinstance(road, RoadExcitation) or road.truck is not None or road.length_m is None:
        return None
    return (
        road.speed_m_s,
        road.dx_m,
        road.length_m,
        road.ramp_length_s,
        road.track_m,
        road.sampling_key(params),
    )


class RoadLanes:
    """Roads of one :func:`lane_key`, each fixed for the horizon
    (:meth:`RoadExcitation.for_horizon`), sampled together into lanes: their tracks'
    interpolants stacked column-wise (made once, kept for every block of the horizon) and
    evaluated in one cell look-up for every lane, element by element as
    :meth:`RoadExcitation.inputs` evaluates one road, so each lane gets its road's inputs
    bit for bit.

    Parameters
    ----------
    roads : sequence of RoadExcitation
        One per lane.
    params : CabParams
        The cab they run under (its mounts' positions).
    """

    def __init__(self, roads, params: CabParams):
        road = roads[0]
        self.n_lanes = len(roads)
        self.speed = road.speed_m_s
        self.ramp_s = road.ramp_length_s
        self.offsets = road._offsets(params)
        self.weights = track_weights(params.positions[:, 1], road.track_m)  # (4, 2)
        splines = [_frame_spline(r, r.length_m) for r in roads]
        self.dx, self.period = splines[0].dx, splines[0].period
        # rows: the lanes' left tracks, then their right ones, the grid along each row
        self.values = np.vstack(
            [s.values[:, 0] for s in splines] + [s.values[:, 1] for s in splines]
        )
        self.slopes = np.vstack(
            [s.slopes[:, 0] for s in splines] + [s.slopes[:, 1] for s in splines]
        )

    def write(self, t: np.ndarray, out: np.ndarray, lanes) -> None:
        """The frame inputs at the times ``t`` [s] into the lanes ``lanes`` (a slice or a
        list) of ``out``, an ``(n, 24, n_lanes)`` array (the input ``j`` of lane ``l`` at
        ``out[:, j, l]``): the vertical displacements and velocities only, the other
        columns left as they are."""
        t = check_times(t)
        v, m = self.speed, self.n_lanes
        for a in range(0, t.size, LANE_ROWS):  # row blocks that stay in cache
            b = min(a + LANE_ROWS, t.size)
            ta = t[a:b]
            d = np.empty((4, m, b - a))  # mount, lane, time: contiguous rows
            dv = np.empty((4, m, b - a))
            work = np.empty((m, b - a))
            for pair in (slice(0, 2), slice(2, 4)):
                x = self.offsets[pair.start] + v * ta
                z, slope = hermite(self.values, self.slopes, self.dx, self.period, x, axis=1)
                for i in range(pair.start, pair.stop):
                    w_left, w_right = self.weights[i]
                    np.multiply(z[:m], w_left, out=d[i])
                    np.multiply(z[m:], w_right, out=work)
                    d[i] += work
                    np.multiply(slope[:m], w_left, out=dv[i])
                    np.multiply(slope[m:], w_right, out=work)
                    dv[i] += work
                    dv[i] *= v
            if self.ramp_s > 0.0:
                r, dr = _ramp(ta, self.ramp_s)
                dv *= r
                dv += dr * d
                d *= r
            out[a:b, 2:12:3, lanes] = d.transpose(2, 0, 1)
            out[a:b, 14:24:3, lanes] = dv.transpose(2, 0, 1)


#: Rows of a block :meth:`RoadLanes.write` evaluates at once: its temporaries stay in the
#: processor's cache.
LANE_ROWS = 2048


class PeriodicHermite:
    """Periodic cubic Hermite interpolant on a uniform grid: values and slopes at
    ``x_i = i dx``, ``i = 0 .. N-1``, period ``N dx``.

    The same curve as ``scipy.interpolate.CubicHermiteSpline`` through those points with
    periodic extrapolation (to round-off), with the storage of the grid data alone: two
    (N, m) arrays instead of four coefficient arrays -- the difference between 40 and
    160 MB for the 60 km of road of an hour at 60 km/h.

    Parameters
    ----------
    dx : float
        Grid spacing [m].
    values : ndarray, shape (N, m)
        Values at the grid points.
    slopes : ndarray, shape (N, m)
        Derivatives at the grid points [per m].
    """

    def __init__(self, dx: float, values: np.ndarray, slopes: np.ndarray):
        self.dx = float(dx)
        self.values = np.ascontiguousarray(values, dtype=float)
        self.slopes = np.ascontiguousarray(slopes, dtype=float)
        self.period = self.values.shape[0] * self.dx
        for array in (self.values, self.slopes):
            array.setflags(write=False)

    def __call__(self, x, nu: int | tuple = 0):
        """The interpolant (``nu = 0``) or its derivative (``nu = 1``) at ``x`` [m],
        shape ``x.shape + (m,)``; ``nu = (0, 1)``: both, from one cell look-up.

        As ``PPoly``: the cubic in the offset ``t`` [m] from the cell's left point,
        ``y0 + m0 t + c2 t^2 + c3 t^3``, so no precision is lost to a large ``x``.
        """
        n = self.values.shape[0]
        x = np.mod(np.asarray(x, dtype=float), self.period)
        i = np.minimum((x / self.dx).astype(np.intp), n - 1)
        i += (i + 1) * self.dx <= x  # the cells' left points are i dx, as the grid's
        i -= i * self.dx > x
        i[i == n] = 0
        t = (x - i * self.dx)[..., None]
        j = i + 1
        j[j == n] = 0
        y0, m0, m1 = self.values[i], self.slopes[i], self.slopes[j]
        h = self.dx
        secant = (self.values[j] - y0) / h
        c2 = (3 * secant - 2 * m0 - m1) / h
        c3 = (m0 + m1 - 2 * secant) / (h * h)
        if nu == 0:
            return y0 + t * (m0 + t * (c2 + t * c3))
        if nu == 1:
            return m0 + t * (2 * c2 + 3 * c3 * t)
        return y0 + t * (m0 + t * (c2 + t * c3)), m0 + t * (2 * c2 + 3 * c3 * t)

    def values_and_slopes(self, x) -> tuple[np.ndarray, np.ndarray]:
        """``self(x, (0, 1))``, bit for bit (the same operations in the same order), in
        fewer temporaries."""
        return hermite(self.values, self.slopes, self.dx, self.period, x, axis=0)


def hermite(values, slopes, dx: float, period: float, x, axis: int = 0):
    """Values and slopes of the :class:`PeriodicHermite` of ``(dx, values, slopes)`` at
    ``x``, as ``PeriodicHermite(dx, values, slopes)(x, (0, 1))`` computes them, bit for bit
    (the same operations in the same order), in fewer temporaries. ``axis``: where the grid
    runs in ``values`` and ``slopes`` -- 0, ``(N, m)`` arrays, results ``x.shape + (m,)``;
    1, ``(m, N)`` arrays, results ``(m,) + x.shape``, every operation on contiguous rows
    (several roads' tracks sampled together, :class:`RoadLanes`)."""
    n = values.shape[axis]
    x = np.mod(np.asarray(x, dtype=float), period)
    i = np.minimum((x / dx).astype(np.intp), n - 1)
    i += (i + 1) * dx <= x
    i -= i * dx > x
    i[i == n] = 0
    t = x - i * dx
    t = t[..., None] if axis == 0 else t[None]
    j = i + 1
    j[j == n] = 0
    y0 = np.take(values, i, axis=axis)
    m0 = np.take(slopes, i, axis=axis)
    m1 = np.take(slopes, j, axis=axis)
    secant = np.take(values, j, axis=axis)
    secant -= y0
    secant /= dx
    work = np.multiply(m0, 2)
    c2 = np.multiply(secant, 3)
    c2 -= work
    c2 -= m1
    c2 /= dx
    c3 = np.add(m0, m1, out=m1)
    np.multiply(secant, 2, out=work)
    c3 -= work
    c3 /= dx * dx
    value = np.multiply(t, c3, out=secant)  # y0 + t (m0 + t (c2 + t c3))
    value += c2
    value *= t
    value += m0
    value *= t
    value += y0
    slope = np.multiply(c3, 3, out=y0)  # m0 + t (2 c2 + 3 c3 t)
    slope *= t
    np.multiply(c2, 2, out=work)
    slope += work
    slope *= t
    slope += m0
    return value, slope


@functools.lru_cache(maxsize=4)
def _frame_spline(road: RoadExcitation, length: float) -> PeriodicHermite:
    """Periodic interpolant of the left/right track's frame displacement over the road
    distance [m] (slopes: velocity / speed); cached, since a simulation samples it chunk by
    chunk. Two tracks, not four mounts: the mounts combine them at sample time
    (:func:`track_weights`), which halves the memory of a long road."""
    left, right = road.profiles(length)
    heights = np.column_stack([left.height, right.height])
    del left, right
    disp, vel = frame_response(
        heights, road.dx_m, road.speed_m_s, road.chassis_hz, road.chassis_damping
    )
    return PeriodicHermite(road.dx_m, disp, vel / road.speed_m_s)


@functools.lru_cache(maxsize=4)
def _truck_spline(road: RoadExcitation, length: float, points: tuple) -> PeriodicHermite:
    """Periodic interpolant of the frame height at the four cab-mount frame points
    ``points`` (truck coordinates, (x, y) x 4 [m]) over the road distance of their
    reference point (:func:`~cabctl.excitation.chassis.mount_road_offsets`); cached."""
    left, right = road.profiles(length)
    heights = np.column_stack([left.height, right.height])
    del left, right
    disp, slope = mount_profiles(road.truck, points, heights, road.dx_m, road.speed_m_s)
    return PeriodicHermite(road.dx_m, disp, slope)
