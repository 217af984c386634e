"""The truck under the cab: axles, tyres, primary suspension, the sprung frame and its first
flexible modes (SI units; validated on construction; TOML).

Conventions (ISO 8855): X forward, Y left, Z up. Longitudinal positions ``x`` are measured
from the front axle along the truck, so rear axles and points behind the front axle have
``x < 0``. Lateral positions are from the truck's centre line, ``y > 0`` on the left.

A :class:`TruckParams` is

- its **axles** (:class:`Axle`), front to rear: each a beam axle of two wheel sides, with
  the tyres' vertical rate and damping per side, the primary suspension's rate and
  damping per side (springs ``spring_track`` apart), an anti-roll bar and the axle's mass
  (shared equally by its two sides, each side a wheel-hop mass of its own);
- the **sprung frame**: its mass, roll and pitch inertia about its centre of mass
  ``frame_cg_x``, moving as a rigid body (heave, roll, pitch) plus
- its first flexible **modes** (:class:`FrameMode`, typically first torsion and first
  vertical bending), given as modal data: frequency and damping ratio of the free frame,
  generalized mass, and the mode-shape values at the axles' spring seats and at the four
  cab-mount frame points;
- where the **cab** sits: ``cab_x``, the cab's centre of mass from the front axle; the
  cab-mount frame points are at ``cab_x + G_x`` (``CabParams.frame_points``), ``G_y``.

The chassis model built from it (:mod:`cabctl.excitation.chassis`,
:mod:`cabctl.linear.chassis`) is linear and one-way: the frame drives the cab, the cab's
dynamic reaction on the frame is left out (its mass is a part of ``frame_mass``).

Built in: :meth:`TruckParams.default` (a 6x4 heavy rigid truck, the three-axle truck under
the default cab), :meth:`TruckParams.two_axle` (a 4x2) and :meth:`TruckParams.filter`, the
one-axle stand-in that is the road's primary-suspension filter of earlier versions. The
plausible range of every number is :data:`cabctl.cab.ranges.TRUCK_RANGES`.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

import numpy as np

from cabctl.cab._toml import _number, _value, checked_tables
from cabctl.cab.params import CabParams
from cabctl.cab.ranges import TRUCK_RANGES
from cabctl.core.errors import ParameterError
from cabctl.core.files import read_toml_file
from cabctl.core.signals import MOUNT_NAMES
from cabctl.core.validation import check_number, reject_unknown_keys, short_repr

__all__ = [
    "SIDES",
    "Axle",
    "FrameMode",
    "TruckParams",
    "uniform_bending_shape",
    "uniform_torsion_shape",
]

#: The two wheel sides of an axle, left (y > 0) first.
SIDES = ("left", "right")

#: ``beta L`` and ``sigma`` of the first free-free bending mode of a uniform beam.
_BETA_L = 4.730040744862704
_SIGMA = (math.cosh(_BETA_L) - math.cos(_BETA_L)) / (math.sinh(_BETA_L) - math.sin(_BETA_L))


def _checked(where: str, value, key: str, signed: bool = False) -> float:
    """``value`` checked against ``TRUCK_RANGES[key]`` (its magnitude when ``signed``)."""
    r = TRUCK_RANGES[key]
    number = check_number(where, value, r.unit)
    if not r.accepts(abs(number) if signed else number):
        what = "in magnitude " if signed else ""
        raise ParameterError(
            f"{where} = {number!r} [{r.unit}]: must be {what}{r.describe()} ({r.reason})"
        )
    return number


def _name(where: str, value) -> str:
    if not isinstance(value, str) or not value.strip() or value != value.strip():
        raise ParameterError(f"{where} = {short_repr(value)}: expected a non-empty name")
    return value


@dataclass(frozen=True)
class Axle:
    """One beam axle: two wheel sides on tyres, under the frame on its primary suspension.

    Parameters
    ----------
    name : str
        Label, unique among the truck's axles (``"front"``, ``"rear1"``, ...).
    x : float
        Longitudinal position from the front axle [m] (front axle 0, rear axles < 0).
    mass : float
        Unsprung mass of the axle with its wheels [kg], half on each side.
    tyre_stiffness : float
        Vertical rate of one side's tyres [N/m] (twin tyres: both); 0: a rigid tyre, the
        wheel follows the road (no wheel hop; the axle's mass then plays no part).
    tyre_damping : float
        Vertical damping of one side's tyres [N s/m].
    suspension_stiffness : float
        Rate of one side's primary spring at its seat [N/m].
    suspension_damping : float
        Damping of one side's primary damper at the spring seat [N s/m].
    track : float
        Lateral distance between the left and right tyres (the wheel paths) [m].
    spring_track : float
        Lateral distance between the left and right spring seats [m].
    roll_stiffness : float
        Anti-roll bar between the frame and the axle [N m/rad] (0: none).
    """

    name: str
    x: float
    mass: float
    tyre_stiffness: float
    tyre_damping: float
    suspension_stiffness: float
    suspension_damping: float
    track: float = 2.0
    spring_track: float = 1.0
    roll_stiffness: float = 0.0

    units: ClassVar[dict[str, str]] = {
        "name": "-",
        "x": "m",
        "mass": "kg",
        "tyre_stiffness": "N/m",
        "tyre_damping": "N s/m",
        "suspension_stiffness": "N/m",
        "suspension_damping": "N s/m",
        "track": "m",
        "spring_track": "m",
        "roll_stiffness": "N m/rad",
    }
    #: TRUCK_RANGES key of each numeric field.
    ranges: ClassVar[dict[str, str]] = {
        "x": "x",
        "mass": "axle_mass",
        "tyre_stiffness": "tyre_stiffness",
        "tyre_damping": "tyre_damping",
        "suspension_stiffness": "suspension_stiffness",
        "suspension_damping": "suspension_damping",
        "track": "track",
        "spring_track": "spring_track",
        "roll_stiffness": "roll_stiffness",
    }

    def __post_init__(self) -> None:
        _name("axles.name", self.name)
        for field, key in self.ranges.items():
            value = _checked(f"axles.{self.name}.{field}", getattr(self, field), key, field == "x")
            object.__setattr__(self, field, value)

    @property
    def rigid_tyres(self) -> bool:
        """Whether the wheels follow the road (``tyre_stiffness == 0``)."""
        return self.tyre_stiffness == 0.0


@dataclass(frozen=True)
class FrameMode:
    """One flexible mode of the free frame, as modal data.

    The modal coordinate ``eta`` [m] moves each frame point vertically by ``shape * eta``:
    ``eta`` is the displacement of wherever the shape is 1. The mode adds
    ``m (eta'' + 2 zeta w eta' + w^2 eta) = sum_seats shape_seat F_seat`` to the frame,
    ``w = 2 pi frequency_hz`` (the free frame's, off its suspension).

    Parameters
    ----------
    name : str
        ``"torsion"``, ``"bending"`` or another label, unique among the truck's modes.
    frequency_hz : float
        Natural frequency of the free frame in this mode [Hz].
    damping_ratio : float
        Modal damping ratio [-] (steel frames: 0.02 .. 0.05).
    modal_mass : float
        Generalized mass ``m = int shape^2 dm`` [kg].
    axle_shapes : tuple of (float, float)
        Shape value at each axle's left and right spring seat, axles in the truck's order [-].
    mount_shapes : tuple of 4 float
        Shape value at the four cab-mount frame points, in the order of
        :data:`cabctl.core.signals.MOUNT_NAMES` [-].
    """

    name: str
    frequency_hz: float
    damping_ratio: float
    modal_mass: float
    axle_shapes: tuple[tuple[float, float], ...]
    mount_shapes: tuple[float, float, float, float]

    units: ClassVar[dict[str, str]] = {
        "name": "-",
        "frequency_hz": "Hz",
        "damping_ratio": "-",
        "modal_mass": "kg",
        "axle_shapes": "-",
        "mount_shapes": "-",
    }

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        name = _name("modes.name", self.name)
        where = f"modes.{name}"
        set_(
            self,
            "frequency_hz",
            _checked(f"{where}.frequency_hz", self.frequency_hz, "mode_frequency"),
        )
        set_(
            self,
            "damping_ratio",
            _checked(f"{where}.damping_ratio", self.damping_ratio, "mode_damping"),
        )
        set_(self, "modal_mass", _checked(f"{where}.modal_mass", self.modal_mass, "modal_mass"))
        mounts = _sequence(f"{where}.mount_shapes", self.mount_shapes, len(MOUNT_NAMES))
        set_(
            self,
            "mount_shapes",
            tuple(
                _checked(f"{where}.mount_shapes[{i}]", v, "shape", signed=True)
                for i, v in enumerate(mounts)
            ),
        )
        seats = []
        for i, pair in enumerate(_sequence(f"{where}.axle_shapes", self.axle_shapes)):
            pair = _sequence(f"{where}.axle_shapes[{i}]", pair, 2)
            seats.append(
                tuple(
                    _checked(f"{where}.axle_shapes[{i}][{j}]", v, "shape", signed=True)
                    for j, v in enumerate(pair)
                )
            )
        set_(self, "axle_shapes", tuple(seats))


def _sequence(where: str, value, length: int | None = None) -> tuple:
    if isinstance(value, str | bytes | dict) or not hasattr(value, "__iter__"):
        raise ParameterError(f"{where} = {short_repr(value)}: expected a list")
    items = tuple(value)
    if length is not None and len(items) != length:
        raise ParameterError(f"{where} = {short_repr(value)}: expected {length} values")
    return items


def uniform_bending_shape(x, front_x: float, length: float) -> np.ndarray:
    """First free-free vertical bending shape of a uniform beam at positions ``x`` [-].

    ``phi = (cosh bx + cos bx - sigma (sinh bx + sin bx)) / 2`` with ``b = 4.7300 / L`` and
    ``x`` measured back from the front end ``front_x`` [m]; 1 at either end, generalized
    mass ``m_frame / 4`` for a frame of mass ``m_frame`` spread evenly along it.

    Parameters
    ----------
    x : array_like
        Longitudinal positions from the front axle [m].
    front_x : float
        The frame's front end [m].
    length : float
        The frame's length [m].
    """
    u = _BETA_L * (front_x - np.asarray(x, dtype=float)) / length
    return 0.5 * (np.cosh(u) + np.cos(u) - _SIGMA * (np.sinh(u) + np.sin(u)))


def uniform_torsion_shape(x, y, front_x: float, length: float, reference_y: float) -> np.ndarray:
    """First free-free torsion shape of a uniform frame at points ``(x, y)`` [-].

    The frame twists by ``cos(pi s / L)`` (``s`` back from the front end ``front_x``), so
    a point ``y`` off the centre line moves ``y / reference_y cos(pi s / L)``: 1 at the
    front end ``reference_y`` to the left. Its generalized mass is
    ``J_roll / (2 reference_y^2)`` for a frame of roll inertia ``J_roll`` spread evenly.
    """
    s = front_x - np.asarray(x, dtype=float)
    return np.asarray(y, dtype=float) / reference_y * np.cos(np.pi * s / length)


@dataclass(frozen=True)
class TruckParams:
    """The truck under the cab (module docstring); validated on construction.

    Parameters
    ----------
    axles : tuple of Axle
        Front to rear (``x`` strictly decreasing), at least one.
    frame_mass : float
        Sprung mass: the frame with its load and the cab [kg].
    frame_roll_inertia, frame_pitch_inertia : float
        Its roll and pitch inertia about its centre of mass [kg m^2].
    frame_cg_x : float
        Its centre of mass from the front axle [m].
    cab_x : float
        The cab's centre of mass from the front axle [m].
    modes : tuple of FrameMode
        The frame's flexible modes (none: a rigid frame).
    name : str
        Label.

    Raises
    ------
    ParameterError
        A value outside :data:`cabctl.cab.ranges.TRUCK_RANGES`, axles out of order or with
        repeated names, a mode without one seat shape pair per axle, or a frame that the
        axles cannot carry (one axle under a frame that could pitch is read as the
        one-axle stand-in, see :meth:`filter`).
    """

    axles: tuple[Axle, ...]
    frame_mass: float
    frame_roll_inertia: float
    frame_pitch_inertia: float
    frame_cg_x: float
    cab_x: float
    modes: tuple[FrameMode, ...] = ()
    name: str = "truck"

    units: ClassVar[dict[str, str]] = {
        "name": "-",
        "frame_mass": "kg",
        "frame_roll_inertia": "kg m^2",
        "frame_pitch_inertia": "kg m^2",
        "frame_cg_x": "m",
        "cab_x": "m",
    }
    _ranges: ClassVar[dict[str, str]] = {
        "frame_mass": "frame_mass",
        "frame_roll_inertia": "frame_inertia",
        "frame_pitch_inertia": "frame_inertia",
        "frame_cg_x": "position_x",
        "cab_x": "position_x",
    }

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        _name("name", self.name)
        for field, key in self._ranges.items():
            set_(self, field, _checked(field, getattr(self, field), key, field.endswith("_x")))
        axles = _sequence("axles", self.axles)
        if not axles:
            raise ParameterError("axles = (): expected at least one Axle")
        for i, axle in enumerate(axles):
            if not isinstance(axle, Axle):
                raise ParameterError(f"axles[{i}] = {short_repr(axle)}: expected an Axle")
        names = [a.name for a in axles]
        for label in names:
            if names.count(label) > 1:
                raise ParameterError(f"axles: two axles named {label!r}; names must be unique")
        for front, rear in itertools.pairwise(axles):
            if not rear.x < front.x:
                raise ParameterError(
                    f"axles.{rear.name}.x = {rear.x!r} [m]: must lie behind axles.{front.name}.x"
                    f" = {front.x!r} [m] (axles front to rear, x decreasing)"
                )
        set_(self, "axles", axles)
        modes = _sequence("modes", self.modes)
        for i, mode in enumerate(modes):
            if not isinstance(mode, FrameMode):
                raise ParameterError(f"modes[{i}] = {short_repr(mode)}: expected a FrameMode")
            if len(mode.axle_shapes) != len(axles):
                raise ParameterError(
                    f"modes.{mode.name}.axle_shapes: {len(mode.axle_shapes)} seat pairs for "
                    f"{len(axles)} axles; give one (left, right) pair per axle"
                )
        labels = [m.name for m in modes]
        for label in labels:
            if labels.count(label) > 1:
                raise ParameterError(f"modes: two modes named {label!r}; names must be unique")
        if len(axles) == 1 and modes:
            raise ParameterError(
                "modes: a one-axle truck (the primary-suspension filter) has no frame modes"
            )
        set_(self, "modes", modes)

    # ------------------------------------------------------------------------ layout
    @property
    def wheelbase(self) -> float:
        """Front axle to the rearmost axle [m] (0 with one axle)."""
        return float(self.axles[0].x - self.axles[-1].x)

    @property
    def wheel_names(self) -> tuple[str, ...]:
        """The wheel sides, axle by axle, left then right (``"front_left"``, ...)."""
        return tuple(f"{a.name}_{side}" for a in self.axles for side in SIDES)

    def mount_points(self, params) -> np.ndarray:
        """The cab-mount frame points ``(x, y)`` in truck coordinates, shape (4, 2) [m]:
        ``cab_x + G_x`` and ``G_y`` of the cab ``params`` (a :class:`~cabctl.CabParams`)."""
        g = np.asarray(params.frame_points, dtype=float)
        return np.column_stack([self.cab_x + g[:, 0], g[:, 1]])

    def mount_shape_matrix(self) -> np.ndarray:
        """Mode-shape values at the four cab-mount frame points, shape (4, modes) [-]."""
        return np.array([m.mount_shapes for m in self.modes], dtype=float).reshape(-1, 4).T

    # ------------------------------------------------------------------ constructors
    @classmethod
    def default(cls, cab: CabParams | None = None) -> TruckParams:
        """The built-in 6x4 heavy rigid truck under the default cab (``docs/truck-chassis.md``
        lists the values and their sources).

        Front steer axle on leaf springs, a tandem of drive axles 3.8 and 5.15 m behind it
        on air springs with twin tyres; 16 t of sprung frame and load on a uniform 8.6 m
        frame from 1.4 m ahead of the front axle; first frame torsion 5.0 Hz and first
        vertical bending 8.5 Hz, 3 % damped, with the shapes of a uniform free-free frame
        (:func:`uniform_torsion_shape`, :func:`uniform_bending_shape`) at the default cab's
        mount points (cab centre of mass 0.2 m ahead of the front axle), or at those of
        ``cab`` when given (a cab whose mounts sit elsewhere on the frame).
        """
        front = Axle(
            name="front",
            x=0.0,
            mass=750.0,
            tyre_stiffness=900e3,
            tyre_damping=1.5e3,
            suspension_stiffness=450e3,
            suspension_damping=15e3,
            track=2.05,
            spring_track=0.95,
            roll_stiffness=150e3,
        )

        def drive(name, x):
            return Axle(
                name=name,
                x=x,
                mass=1100.0,
                tyre_stiffness=1.8e6,
                tyre_damping=3e3,
                suspension_stiffness=450e3,
                suspension_damping=20e3,
                track=1.85,
                spring_track=1.2,
                roll_stiffness=200e3,
            )

        axles = (front, drive("rear1", -3.8), drive("rear2", -5.15))
        return cls._uniform_frame(
            axles,
            frame_mass=16e3,
            frame_roll_radius=0.85,
            front_x=1.4,
            length=8.6,
            cab_x=0.2,
            torsion_hz=5.0,
            bending_hz=8.5,
            modal_damping=0.03,
            name="6x4",
            cab=cab,
        )

    @classmethod
    def two_axle(cls, cab: CabParams | None = None) -> TruckParams:
        """A 4x2 heavy rigid truck: the default truck's front axle and one drive axle 4.2 m
        behind it, 11 t of sprung frame and load on a 7.2 m frame, torsion 5.5 Hz and
        bending 9.0 Hz; the mode shapes at the default cab's mount points, or ``cab``'s."""
        base = cls.default()
        front, drive = base.axles[0], base.axles[1]
        axles = (front, dataclasses.replace(drive, name="rear", x=-4.2, suspension_stiffness=500e3))
        return cls._uniform_frame(
            axles,
            frame_mass=11e3,
            frame_roll_radius=0.85,
            front_x=1.4,
            length=7.2,
            cab_x=0.2,
            torsion_hz=5.5,
            bending_hz=9.0,
            modal_damping=0.03,
            name="4x2",
            cab=cab,
        )

    @classmethod
    def filter(
        cls, chassis_hz: float = 1.8, chassis_damping: float = 0.25, track_m: float = 2.0
    ) -> TruckParams:
        """The one-axle stand-in: each wheel track through ``H(s) = (2 zeta w s + w^2) /
        (s^2 + 2 zeta w s + w^2)`` to the frame, ``w = 2 pi chassis_hz``.

        One axle on rigid tyres, its springs ``track_m`` apart on the wheel paths, under a
        10 t frame whose roll inertia ``m (track_m / 2)^2`` makes its roll frequency its
        heave frequency: each side of the frame then follows its own track through ``H``
        and the frame is rigid between them. The frame has no pitch (one axle): as in
        earlier versions, each cab-mount pair meets the road at its own position, as if
        the axle ran under it. :class:`~cabctl.excitation.RoadExcitation` with this truck
        gives the motion of its ``chassis_hz`` filter (tested to 1e-12).
        """
        f_n = check_number("chassis_hz", chassis_hz, "Hz", positive=True)
        zeta = check_number("chassis_damping", chassis_damping, "-", positive=True)
        b = check_number("track_m", track_m, "m", positive=True)
        mass = 10e3
        w = 2.0 * math.pi * f_n
        axle = Axle(
            name="axle",
            x=0.0,
            mass=1000.0,
            tyre_stiffness=0.0,
            tyre_damping=0.0,
            suspension_stiffness=0.5 * mass * w * w,
            suspension_damping=zeta * w * mass,
            track=b,
            spring_track=b,
        )
        return cls(
            axles=(axle,),
            frame_mass=mass,
            frame_roll_inertia=mass * (0.5 * b) ** 2,
            frame_pitch_inertia=mass,
            frame_cg_x=0.0,
            cab_x=0.0,
            name=f"filter {f_n:g} Hz",
        )

    @classmethod
    def _uniform_frame(
        cls,
        axles,
        *,
        frame_mass,
        frame_roll_radius,
        front_x,
        length,
        cab_x,
        torsion_hz,
        bending_hz,
        modal_damping,
        name,
        cab=None,
    ) -> TruckParams:
        """A truck whose sprung mass is spread evenly along a frame ``length`` long from
        ``front_x``: centre of mass at its middle, pitch inertia ``m L^2 / 12``, and the
        uniform free-free torsion and bending shapes at the default cab's mount points
        and at the spring seats (torsion normalised 1 at the front end, 0.5 m left)."""
        points = np.array((CabParams.default() if cab is None else cab).frame_points[:, :2])
        points[:, 0] += cab_x
        roll = frame_mass * frame_roll_radius**2
        ref_y = 0.5
        seat_x = np.array([a.x for a in axles])
        seat_y = np.array([[0.5 * a.spring_track, -0.5 * a.spring_track] for a in axles])

        def pairs(values):
            return tuple((float(a), float(b)) for a, b in values)

        torsion = FrameMode(
            name="torsion",
            frequency_hz=torsion_hz,
            damping_ratio=modal_damping,
            modal_mass=roll / (2 * ref_y**2),
            axle_shapes=pairs(
                uniform_torsion_shape(seat_x[:, None], seat_y, front_x, length, ref_y)
            ),
            mount_shapes=tuple(
                float(v)
                for v in uniform_torsion_shape(points[:, 0], points[:, 1], front_x, length, ref_y)
            ),
        )
        bend_seat = uniform_bending_shape(seat_x, front_x, length)
        bending = FrameMode(
            name="bending",
            frequency_hz=bending_hz,
            damping_ratio=modal_damping,
            modal_mass=frame_mass / 4.0,
            axle_shapes=pairs(np.column_stack([bend_seat, bend_seat])),
            mount_shapes=tuple(
                float(v) for v in uniform_bending_shape(points[:, 0], front_x, length)
            ),
        )
        return cls(
            axles=tuple(axles),
            frame_mass=frame_mass,
            frame_roll_inertia=roll,
            frame_pitch_inertia=frame_mass * length**2 / 12.0,
            frame_cg_x=front_x - 0.5 * length,
            cab_x=cab_x,
            modes=(torsion, bending),
            name=name,
        )

    # -------------------------------------------------------------------------- TOML
    @classmethod
    def from_toml(cls, path: str | Path) -> TruckParams:
        """Read a truck from a TOML file (format: :meth:`to_toml`).

        Top-level keys left out keep the default truck's values; ``[[axles]]`` and
        ``[[modes]]``, when given, replace the default's lists and must be complete.

        Raises
        ------
        ParameterError
            Unreadable file, TOML syntax error, unknown key (with the closest known one),
            wrong type or invalid value; the message starts with the path.
        """
        path = Path(path)
        data = read_toml_file(path, "truck file", "a truck's parameters nest 3")
        try:
            return cls.from_mapping(data)
        except ParameterError as exc:
            raise ParameterError(f"{path}: {exc}") from None

    @classmethod
    def from_mapping(cls, data: dict, base: TruckParams | None = None) -> TruckParams:
        """A truck from a nested mapping (parsed TOML) on top of ``base`` (the default)."""
        base = cls.default() if base is None else base
        if not isinstance(data, dict):
            raise ParameterError(f"truck parameters must be a table, got {type(data).__name__}")
        reject_unknown_keys(data, [*cls.units, "axles", "modes"], "")
        changes: dict = {}
        for key, value in data.items():
            if key == "axles":
                changes[key] = tuple(_tables(Axle, value, "axles"))
            elif key == "modes":
                changes[key] = tuple(_tables(FrameMode, value, "modes"))
            elif key == "name":
                changes[key] = _name("name", value)
            else:
                changes[key] = _number(key, value, cls.units[key])
        if "axles" in changes and "modes" not in changes and base.modes:
            if len(changes["axles"]) != len(base.axles):
                raise ParameterError(
                    f"axles: {len(changes['axles'])} axles, but the base truck's modes have "
                    f"seat shapes for {len(base.axles)}; give [[modes]] too (or modes = [])"
                )
        return dataclasses.replace(base, **changes)

    def to_mapping(self) -> dict:
        """Nested mapping of all parameters, the inverse of :meth:`from_mapping`."""
        out: dict = {"name": self.name}
        for key in self._ranges:
            out[key] = getattr(self, key)
        out["axles"] = [
            {f.name: getattr(a, f.name) for f in dataclasses.fields(a)} for a in self.axles
        ]
        out["modes"] = [
            {
                "name": m.name,
                "frequency_hz": m.frequency_hz,
                "damping_ratio": m.damping_ratio,
                "modal_mass": m.modal_mass,
                "axle_shapes": [list(p) for p in m.axle_shapes],
                "mount_shapes": list(m.mount_shapes),
            }
            for m in self.modes
        ]
        return out

    def to_toml(self) -> str:
        """Annotated TOML text that :meth:`from_toml` reads back to an equal object."""
        data = self.to_mapping()
        lines = [
            "# cabctl truck chassis, SI units. Axes ISO 8855: X forward, Y left, Z up;",
            "# x from the front axle (rear axles negative), y from the centre line.",
            "",
        ]
        for key in self.units:
            help_ = _TRUCK_HELP[key]
            lines.append(_truck_line(key, data[key], self.units[key], help_, self._ranges.get(key)))
        if not data["modes"]:
            lines.append(_truck_line("modes", [], None, "none: a rigid frame", None))
        for table in data["axles"]:
            lines += ["", "[[axles]]"]
            for key, value in table.items():
                lines.append(
                    _truck_line(key, value, Axle.units[key], _AXLE_HELP[key], Axle.ranges.get(key))
                )
        for table in data["modes"]:
            lines += ["", "[[modes]]"]
            for key, value in table.items():
                lines.append(
                    _truck_line(
                        key, value, FrameMode.units[key], _MODE_HELP[key], _MODE_RANGES.get(key)
                    )
                )
        return "\n".join(lines) + "\n"

    def save(self, path: str | Path) -> None:
        """Write :meth:`to_toml` to ``path``."""
        Path(path).write_text(self.to_toml(), encoding="utf-8")


_TRUCK_HELP = {
    "name": "label",
    "frame_mass": "sprung mass: frame, load and cab",
    "frame_roll_inertia": "its roll inertia about its centre of mass",
    "frame_pitch_inertia": "its pitch inertia about its centre of mass",
    "frame_cg_x": "its centre of mass from the front axle",
    "cab_x": "the cab's centre of mass from the front axle",
}
_AXLE_HELP = {
    "name": "label, unique among the axles",
    "x": "position from the front axle (rear < 0), axles front to rear",
    "mass": "unsprung mass of the axle and its wheels",
    "tyre_stiffness": "tyre rate per side (0: rigid tyres)",
    "tyre_damping": "tyre damping per side",
    "suspension_stiffness": "primary spring rate per side",
    "suspension_damping": "primary damping per side",
    "track": "tyre track (wheel path spacing)",
    "spring_track": "spring seat spacing",
    "roll_stiffness": "anti-roll bar (0: none)",
}
_MODE_HELP = {
    "name": "label, unique among the modes",
    "frequency_hz": "natural frequency of the free frame",
    "damping_ratio": "modal damping ratio",
    "modal_mass": "generalized mass, int shape^2 dm",
    "axle_shapes": "shape at each axle's [left, right] spring seat",
    "mount_shapes": "shape at the cab-mount frame points " + "/".join(MOUNT_NAMES),
}
_MODE_RANGES = {
    "frequency_hz": "mode_frequency",
    "damping_ratio": "mode_damping",
    "modal_mass": "modal_mass",
}


def _truck_line(key, value, unit, help_, range_key) -> str:
    """An annotated TOML line, the range from :data:`TRUCK_RANGES`."""
    text = f"{key} = {_value(value)}"
    note = f"[{unit}] {help_}" if unit not in (None, "-") else help_
    text = f"{text:<44} # {note}"
    if range_key:
        r = TRUCK_RANGES[range_key]
        text += f"; range {'0 or ' if r.zero else ''}{r.low:g} .. {r.high:g}"
    return text


def _tables(cls, value, key: str):
    """Axles or modes from an array of TOML tables."""
    for where, table in checked_tables(cls, value, key):
        kwargs = {}
        for name, item in table.items():
            if name == "name":
                kwargs[name] = item
            elif name == "axle_shapes":
                kwargs[name] = tuple(
                    tuple(p) if isinstance(p, list) else p
                    for p in _sequence(f"{where}.{name}", item)
                )
            elif name == "mount_shapes":
                kwargs[name] = _sequence(f"{where}.{name}", item)
            else:
                kwargs[name] = _number(f"{where}.{name}", item, cls.units[name])
        try:
            yield cls(**kwargs)
        except ParameterError as exc:
            raise ParameterError(f"{where}: {exc}") from None
