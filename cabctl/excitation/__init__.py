"""Frame (base) motion at the four cab mounts: sines, sweeps, bumps, ISO 8608 random road.

An *excitation* describes how the four frame attachment points ``G_i`` of the cab mounts
move. It is a small immutable object that samples to arrays: ``exc.sample(t, params)``
returns a :class:`FrameMotion` with the displacement [m] and velocity [m/s] of every mount
point, shape ``(n, 4, 3)``: mounts in the order of :data:`cabctl.core.signals.MOUNT_NAMES`,
axes x, y, z (ISO 8855: X forward, Y left, Z up). The velocity is always the exact time
derivative of the displacement (closed form, or the derivative of the interpolant), so a
simulation driven by both sees a consistent base motion. ``displacement.reshape(n, 12)``
is in the order of :func:`cabctl.core.signals.frame_input_names`.

The simulation engine calls ``exc.inputs(t, params)`` instead: the same motion as the
model's 24 frame inputs, shape ``(n, 24)``, optionally into a given array. It samples a run
in pieces, after ``exc.for_horizon(t_end, params)`` has fixed whatever depends on the span
sampled (a road's default length), so every piece belongs to one excitation.

Kinds
-----
:class:`Sine`
    Steady sine, per-mount sign pattern (:data:`cabctl.core.signals.MOUNT_PATTERNS`) or
    per-mount amplitude and phase (:meth:`Sine.per_mount`), with an optional smooth
    ramp-in.
:class:`Chirp`
    Linear or logarithmic chirp, up (vehicle accelerating) or down (braking).
:class:`Bump`
    A (1 - cos) bump or pothole passed at constant speed; the rear mounts meet it
    ``wheelbase / speed`` after the front mounts.
:class:`RoadExcitation`
    ISO 8608 random road (classes A-H), two wheel tracks with the coherence of an
    isotropic road (:func:`isotropic_coherence`), through the truck's chassis model
    (``truck=``, :class:`~cabctl.cab.truck.TruckParams`: the axles at their positions,
    frame pitch, roll, torsion and bending) or, by default, a primary-suspension filter
    per track with the frame rigid between them and the rear mounts delayed (see its
    docstring for the modelling choices).

:class:`Superposition`
    The sum of several of these (``A + B`` in a spec): two tones, a sine on a road.

:func:`parse_excitation` turns a command-line string (``"sine:amplitude=0.005,
frequency=1.0,pattern=torsion"``) into one of these; ``exc.to_spec()`` is its inverse.
Each parameter's unit, checks and spec key are declared once, on its dataclass field
(:func:`cabctl.excitation.fields.spec_field`): the constructor and the parser check it
from there.

Patterns
--------
A pattern gives each mount a sign (front_left, front_right, rear_left, rear_right):
``heave`` (+ + + +), ``torsion`` (+ - + -: left up, right down, the frame rolling under the
cab), ``bending`` (+ + - -: front up, rear down, frame bending in the vertical plane) and
``warp`` (+ - - +: FL and RR up, FR and RL down, the frame twisting between the front and
the rear mount pair). ``heave``, ``torsion`` and ``bending`` are the vertical patterns of
:data:`cabctl.core.signals.FRAME_PATTERNS`; the direction of motion is the ``axis`` argument.

Modules
-------
:mod:`~cabctl.excitation.base`
    The :class:`Excitation` protocol, :class:`FrameMotion`, the shared sampling helpers.
:mod:`~cabctl.excitation.fields`
    The field metadata (unit, checks, spec key) and the one validation built on it.
:mod:`~cabctl.excitation.periodic`
    :class:`Sine`, :class:`Chirp` and their oscillation basis.
:mod:`~cabctl.excitation.bump`
    :class:`Bump`.
:mod:`~cabctl.excitation.road`
    ISO 8608 PSD, profile generator and :class:`RoadExcitation`.
:mod:`~cabctl.excitation.chassis`
    The truck's chassis model from the road to the frame under the cab, and the
    primary-suspension filter.
:mod:`~cabctl.excitation.spec`
    :func:`parse_excitation`; its inverse is :func:`~cabctl.excitation.fields.to_spec`.
"""

from cabctl.core.lazy import lazy_exports

#: Public name -> the module that defines it (loaded on first use).
_EXPORTS = {
    "DEFAULT_ROAD_UNIT_M": "cabctl.excitation.road",
    "DEFAULT_TRACK_M": "cabctl.excitation.road",
    "MIN_SPATIAL_FREQUENCY": "cabctl.excitation.road",
    "REFERENCE_SPATIAL_FREQUENCY": "cabctl.excitation.road",
    "ROAD_CLASSES": "cabctl.excitation.road",
    "TRUCK_NAMES": "cabctl.excitation.chassis",
    "TRUCK_RAMP_S": "cabctl.excitation.road",
    "ChassisMatrices": "cabctl.excitation.chassis",
    "chassis_matrices": "cabctl.excitation.chassis",
    "chassis_response": "cabctl.excitation.chassis",
    "truck_of": "cabctl.excitation.chassis",
    "Bump": "cabctl.excitation.bump",
    "Chirp": "cabctl.excitation.periodic",
    "Excitation": "cabctl.excitation.base",
    "FrameMotion": "cabctl.excitation.base",
    "RoadExcitation": "cabctl.excitation.road",
    "RoadProfile": "cabctl.excitation.road",
    "Sine": "cabctl.excitation.periodic",
    "Superposition": "cabctl.excitation.superposition",
    "chassis_transfer": "cabctl.excitation.chassis",
    "frame_response": "cabctl.excitation.chassis",
    "iso8608_profile": "cabctl.excitation.road",
    "iso8608_psd": "cabctl.excitation.road",
    "isotropic_coherence": "cabctl.excitation.road",
    "parse_excitation": "cabctl.excitation.spec",
    "track_weights": "cabctl.excitation.road",
    "wheelbase": "cabctl.excitation.base",
}
__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
