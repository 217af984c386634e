"""Cab parameters: mass, inertia, the four mounts, the driver seat, gravity (SI units).

Conventions (ISO 8855): X forward, Y left, Z up, body frame at the cab's centre of mass
(CG). Mount ``i`` joins the cab point ``E_i`` (``position``, body frame, relative to the
CG) to the frame point ``G_i``, which at the design pose lies ``length`` metres below
``E_i`` along the mount's ``axis`` (default: straight below). The four mounts are, in this
order, front-left, front-right, rear-left, rear-right. Anti-roll bars and rods
(:mod:`cabctl.cab.linkage`) may join them.

Static load rule
----------------
Four vertical supports carry the cab statically indeterminately (three equations: vertical
force, roll and pitch moment about the CG; four loads). cabctl takes the **minimum-norm**
load shares, ``F0 = A^T (A A^T)^-1 [M g, 0, 0]``: the loads are then an affine function of
the mount position ``F0_i = a + b x_i + c y_i`` -- what a rigid cab on four equal springs
settles to -- and levelling valves set each air bellow's pressure for its share.

Tilted mounts carry their loads ``F0_i`` along their axes ``n_i``, so all six equations of
the cab's balance, ``sum F0_i n_i = (0, 0, M g)`` and ``sum r_i x F0_i n_i = 0``, bind the
four loads; a mirror-symmetric tilt balances exactly, as vertical mounts do. What the
axial loads cannot balance -- the side thrust of mounts all leaning forward, say -- the
rubber bushings carry as a static shear ``B0_i`` (X, Y), set at assembly: cabctl takes the
least shear (minimum norm) that leaves the axial loads a balance they can carry, then the
minimum-norm axial loads, so the design pose is an exact equilibrium. Anti-roll bars and
rods are unloaded at the design pose.

The plausible range of every number is :mod:`cabctl.cab.ranges`'s; a mount is a
:class:`cabctl.cab.mount.Mount`.
"""

from __future__ import annotations

import dataclasses
import warnings
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np

from cabctl.cab import _toml
from cabctl.cab.linkage import AntiRollBar, Rod, frame_weights
from cabctl.cab.mount import DEFAULT_BUMP_STOP, DEFAULT_REBOUND_STOP, QUADRANTS, Mount
from cabctl.cab.ranges import RANGES
from cabctl.cab.springs import (
    AirSpring,
    LinearSpring,
    TabulatedSpring,
    spring_to_mapping,
)
from cabctl.cab.stops import stop_to_mapping
from cabctl.core.errors import CabDependentError, ImplausibleValueWarning, ParameterError
from cabctl.core.files import MAX_DEPTH, read_toml_file
from cabctl.core.signals import MOUNT_NAMES
from cabctl.core.validation import check_number, check_vector, short_repr

__all__ = ["MAX_DEPTH", "STANDARD_GRAVITY", "CabParams", "check_params", "warn_implausible_damping"]

#: Standard gravity [m/s^2].
STANDARD_GRAVITY = 9.80665


def warn_implausible_damping(params: CabParams, where: str) -> None:
    """An :class:`~cabctl.core.errors.ImplausibleValueWarning` for each mount whose passive
    ``damping`` lies outside its semi-active range ``damping_min .. damping_max`` by more
    than a factor of ten: a value in kN s/m written where N s/m is meant, most likely
    (``damping = 4.8`` for 4.8 kN s/m)."""
    for m in params.mounts:
        low, high = m.damping_min, m.damping_max
        if high <= 0 or m.damping == 0 or 0.1 * low <= m.damping <= 10 * high:
            continue
        warnings.warn(
            f"{where}: mount {m.name}: damping = {m.damping:g} [N s/m] is far outside its "
            f"semi-active range {low:g} .. {high:g} N s/m; damping is in N s/m "
            f"({m.damping:g} kN s/m would be {1e3 * m.damping:g})",
            ImplausibleValueWarning,
            stacklevel=3,
        )


@dataclass(frozen=True)
class CabParams:
    """Parameters of a suspended cab, SI units; validated on construction.

    Parameters
    ----------
    mass : float
        Cab mass ``M`` [kg].
    inertia : tuple of tuple of float
        Inertia tensor about the CG in body axes [kg m^2]; products of inertia allowed.
    mounts : tuple of Mount
        The four mounts, in the order of :data:`MOUNT_NAMES`.
    seat : tuple of float
        Driver-seat point relative to the CG, body frame [m].
    gravity : float
        Gravitational acceleration [m/s^2]; 0 turns the preload (and its geometric
        stiffness) off.
    anti_roll_bars : tuple of AntiRollBar
        Stabilizer bars, at most one per axle (:mod:`cabctl.cab.linkage`).
    rods : tuple of Rod
        Rods between the cab and the frame, uniquely named (:mod:`cabctl.cab.linkage`).
    name : str
        A label for plots and reports.

    Raises
    ------
    ParameterError
        A value outside its :data:`RANGES` entry, an inertia tensor that is not
        symmetric positive definite (or no rigid body's), mounts that are not the four
        :class:`Mount` objects in order, or a layout that cannot carry the cab.
    """

    mass: float
    inertia: tuple[tuple[float, float, float], ...]
    mounts: tuple[Mount, ...]
    seat: tuple[float, float, float]
    gravity: float = STANDARD_GRAVITY
    anti_roll_bars: tuple[AntiRollBar, ...] = ()
    rods: tuple[Rod, ...] = ()
    name: str = "cab"

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(
            self,
            "mass",
            check_number("mass", self.mass, "kg", positive=True, limits=RANGES["mass"]),
        )
        set_(
            self,
            "gravity",
            check_number(
                "gravity", self.gravity, "m/s^2", nonnegative=True, limits=RANGES["gravity"]
            ),
        )
        set_(self, "seat", check_vector("seat", self.seat, "m", limits=RANGES["seat"]))
        set_(self, "inertia", _checked_inertia(self.inertia))
        expected = f"the four Mount objects {', '.join(MOUNT_NAMES)}, in this order"
        if isinstance(self.mounts, str | bytes | dict) or not hasattr(self.mounts, "__iter__"):
            raise ParameterError(f"mounts = {short_repr(self.mounts)}: expected {expected}")
        mounts = tuple(self.mounts)
        for i, m in enumerate(mounts):
            if not isinstance(m, Mount):
                raise ParameterError(
                    f"mounts[{i}] = {short_repr(m)}: expected a Mount ({expected})"
                )
        names = tuple(m.name for m in mounts)
        if names != MOUNT_NAMES:
            raise ParameterError(
                f"mounts = {list(names)}: expected exactly the four mounts {list(MOUNT_NAMES)}"
            )
        set_(self, "mounts", mounts)
        if not isinstance(self.name, str):
            raise ParameterError(f"name = {short_repr(self.name)}: expected a string")
        set_(self, "anti_roll_bars", _check_elements("anti_roll_bars", self.anti_roll_bars))
        set_(self, "rods", _check_elements("rods", self.rods))
        axles = [bar.axle for bar in self.anti_roll_bars]
        for axle in set(axles):
            if axles.count(axle) > 1:
                raise ParameterError(
                    f"anti_roll_bars: {axles.count(axle)} bars on the {axle} axle; "
                    "at most one per axle"
                )
        names = [rod.name for rod in self.rods]
        for label in set(names):
            if names.count(label) > 1:
                raise ParameterError(f"rods: two rods named {label!r}; rod names must be unique")
        if self.rods:
            self.rod_frame_weights  # noqa: B018 - the frame points must span the frame
        for mount, load in zip(mounts, self.static_loads, strict=True):
            if self.gravity > 0 and load <= 0:
                raise ParameterError(
                    f"mounts.{mount.name}: static load share {load:.1f} [N] is not positive "
                    "under the minimum-norm load rule (loads affine in mount x, y); "
                    "the mounts cannot carry the cab, move them towards a rectangle about the CG"
                )
            if isinstance(mount.spring, TabulatedSpring):
                low, high = mount.spring.load_range
                if not low <= load <= high:
                    cause = " (gravity = 0: no preload)" if self.gravity == 0 else ""
                    raise ParameterError(
                        f"mounts.{mount.name}.spring: static load share {load:.1f} [N]{cause} "
                        f"outside the table's force range {low:g} .. {high:g} [N] "
                        f"(deflection {1e3 * mount.spring.deflection[0]:g} .. "
                        f"{1e3 * mount.spring.deflection[-1]:g} mm); the mount must sit on "
                        "its curve: extend the table to the load"
                    )

    def __hash__(self) -> int:
        """The hash of the compared fields, as the dataclass's, made once per cab: a sweep
        looks its cabs up in several tables per run, and hashing the nested mounts costs
        tens of microseconds each time. Not pickled (:meth:`__getstate__`): a string's
        hash differs from process to process."""
        cached = self.__dict__.get("_hash")
        if cached is None:
            cached = hash(tuple(getattr(self, name) for name in _HASHED_FIELDS))
            self.__dict__["_hash"] = cached
        return cached

    def __getstate__(self) -> dict:
        """The pickled state: the fields and the derived arrays, without the hash."""
        state = dict(self.__dict__)
        state.pop("_hash", None)
        return state

    # ----------------------------------------------------------------------------- layout
    @cached_property
    def positions(self) -> np.ndarray:
        """Cab attachment points ``E_i`` relative to the CG, shape (4, 3) [m]."""
        return _frozen(np.array([m.position for m in self.mounts], dtype=float))

    @cached_property
    def axes(self) -> np.ndarray:
        """Unit axis ``n_i`` of each mount at the design pose, frame to cab, (4, 3) [-]."""
        return _frozen(np.array([m.axis for m in self.mounts], dtype=float))

    @cached_property
    def frame_points(self) -> np.ndarray:
        """Frame attachment points ``G_i = E_i - L_i n_i`` at the design pose, (4, 3) [m]."""
        lengths = np.array([m.length for m in self.mounts])
        return _frozen(self.positions - lengths[:, None] * self.axes)

    @cached_property
    def rod_frame_weights(self) -> np.ndarray:
        """Weights of the four mount frame points in each rod's frame bracket motion,
        shape (number of rods, 4) [-] (:func:`cabctl.cab.linkage.frame_weights`)."""
        points = np.reshape([rod.frame_point for rod in self.rods], (-1, 3))
        frame = self.frame_points
        key = ("rod_frame_weights", frame.tobytes(), points.dtype.str, points.tobytes())
        return _layout_memo(key, lambda: _frozen(frame_weights(frame, points)))

    @cached_property
    def inertia_matrix(self) -> np.ndarray:
        """Inertia tensor about the CG, shape (3, 3) [kg m^2]."""
        return _frozen(np.array(self.inertia, dtype=float))

    @cached_property
    def _static_balance(self) -> tuple[np.ndarray, np.ndarray]:
        weight, positions, axes = self.mass * self.gravity, self.positions, self.axes
        key = ("static_balance", weight.hex(), positions.tobytes(), axes.tobytes())
        return _layout_memo(
            key, lambda: tuple(map(_frozen, _static_loads(weight, positions, axes)))
        )

    @cached_property
    def static_loads(self) -> np.ndarray:
        """Static axial load of each mount ``F0_i`` [N] (minimum-norm rule, module doc)."""
        return self._static_balance[0]

    @cached_property
    def static_bushing_loads(self) -> np.ndarray:
        """Static shear ``B0_i`` of each mount's bushings in X, Y, (4, 2) [N]: zero unless
        tilted mounts leave a side thrust the axial loads cannot balance (module doc)."""
        return self._static_balance[1]

    @cached_property
    def vertical_stiffness(self) -> np.ndarray:
        """Tangent axial stiffness of each mount at the design pose [N/m]."""
        return _frozen(
            np.array(
                [
                    m.spring.tangent_stiffness(f)
                    for m, f in zip(self.mounts, self.static_loads, strict=True)
                ]
            )
        )

    def _per_mount(self, name: str) -> np.ndarray:
        return _frozen(np.array([getattr(m, name) for m in self.mounts], dtype=float))

    @property
    def damping(self) -> np.ndarray:
        """Passive axial damping of each mount ``k_z`` [N s/m]."""
        return self._per_mount("damping")

    @property
    def damping_min(self) -> np.ndarray:
        """Lower bound of each semi-active damper ``k_min`` [N s/m]."""
        return self._per_mount("damping_min")

    @property
    def damping_max(self) -> np.ndarray:
        """Upper bound of each semi-active damper ``k_max`` [N s/m]."""
        return self._per_mount("damping_max")

    @property
    def bushing_stiffness(self) -> np.ndarray:
        """Horizontal bushing stiffness of each mount ``c_xy`` [N/m]."""
        return self._per_mount("bushing_stiffness")

    @property
    def bushing_damping(self) -> np.ndarray:
        """Horizontal bushing damping of each mount ``k_xy`` [N s/m]."""
        return self._per_mount("bushing_damping")

    @property
    def lengths(self) -> np.ndarray:
        """Element length of each mount at the design pose [m]."""
        return self._per_mount("length")

    def with_damping(self, damping) -> CabParams:
        """A copy with the passive axial damping ``k_z`` changed.

        Parameters
        ----------
        damping : float or sequence of 4 float
            One value for every mount, or one per mount in the order of
            :data:`MOUNT_NAMES` [N s/m].

        Raises
        ------
        ParameterError
            ``damping`` is not a number or four numbers, or a value is out of range.
        """
        try:
            values = np.asarray(damping)
        except (ValueError, TypeError):  # ragged nesting and the like
            values = None
        if values is None or values.dtype.kind not in "iuf" or values.shape not in ((), (4,)):
            raise ParameterError(
                f"damping = {short_repr(damping)}: expected a number or 4 numbers "
                f"({', '.join(MOUNT_NAMES)}) [N s/m]"
            )
        values = np.broadcast_to(values.astype(float), (4,))
        mounts = tuple(
            dataclasses.replace(m, damping=float(k))
            for m, k in zip(self.mounts, values, strict=True)
        )
        return dataclasses.replace(self, mounts=mounts)

    def with_linear_springs(self) -> CabParams:
        """A copy with each mount's spring replaced by a linear spring of its tangent rate
        at the design load (:attr:`vertical_stiffness`): the same static deflection and
        small-motion rate, without the spring's progression."""
        mounts = tuple(
            dataclasses.replace(m, spring=LinearSpring(float(k)))
            for m, k in zip(self.mounts, self.vertical_stiffness, strict=True)
        )
        return dataclasses.replace(self, mounts=mounts, name=f"{self.name}, linear springs")

    # ----------------------------------------------------------------------- constructors
    @classmethod
    def default(cls) -> CabParams:
        """The built-in real cab (MathWorks Simscape 3-axle truck cab, adapted).

        The adaptations are tabulated in ``docs/model-and-conventions.md``.

        Mass, inertia and mount positions are the published ones. The published progressive
        springs (front 13.5 kN/m rebound / 40 kN/m bump, rear 13.8 / 20 kN/m, the rate
        rising steeply, to hundreds of kN/m, near +-35 mm) are represented by polytropic air
        bellows (A_e = 95 cm^2, n = 1.35, V0 = 2.3 l front / 2.8 l rear: tangent stiffness
        23.7 / 17.2 kN/m at the design pose, 17 / 34 kN/m front and 13 / 23 kN/m rear at
        +-35 mm) and end stops at +-35 mm (:data:`DEFAULT_BUMP_STOP`,
        :data:`DEFAULT_REBOUND_STOP`): a progressive rubber bump stop, 100 kN/m at contact
        rising to 160 / 340 / 640 kN/m 10 / 20 / 30 mm into it, where it carries 1.2 / 3.6
        / 8.4 kN (about 1 / 3 static load shares at 20 / 30 mm), and a linear 300 kN/m
        rebound strap. Passive damping is the mean of the published bump and rebound values
        (front 4.8, rear 2.3 kN s/m); the semi-active range is 0.5 .. 8 kN s/m. Bushings
        (not published) are 200 kN/m and 2 kN s/m per mount (loss factor ~0.2 at 3 Hz).

        On bellows and bushings alone the cab rocks about a point near its mount plane, its
        centre of mass 1.05 m above: roll 0.42 Hz and pitch 0.73 Hz, below the published
        0.6-0.9 and 0.9-1.2 Hz (which are the frequencies of the cab turning about its
        centre of mass on the published spring rates). Two elements that are not in the
        published data, with typical values, bring them into range (roll 0.72 Hz, pitch
        1.02 Hz, :mod:`cabctl.cab.linkage`): a front anti-roll bar of 2 kN m/rad (a 24 mm steel
        bar 1.3 m long) on 0.30 m arms, and a longitudinal reaction rod from the cab's back
        wall, 0.33 m above the rear mounts, to a frame bracket 0.60 m behind: 1 MN/m and
        2 kN s/m with its rubber end bushings.
        """
        area = 95e-4

        def mount(name, position, volume, damping):
            return Mount(
                name=name,
                position=position,
                spring=AirSpring(effective_area=area, volume=volume),
                damping=damping,
                damping_min=500.0,
                damping_max=8000.0,
                bushing_stiffness=200e3,
                bushing_damping=2e3,
                bump_stop=DEFAULT_BUMP_STOP,
                rebound_stop=DEFAULT_REBOUND_STOP,
            )

        return cls(
            mass=1242.63,
            inertia=((1490.0, 0.0, 0.0), (0.0, 1273.0, 0.0), (0.0, 0.0, 1476.4)),
            mounts=(
                mount("front_left", (0.828, 0.655, -1.016), 2.3e-3, 4800.0),
                mount("front_right", (0.828, -0.655, -1.016), 2.3e-3, 4800.0),
                mount("rear_left", (-0.972, 0.600, -1.075), 2.8e-3, 2300.0),
                mount("rear_right", (-0.972, -0.600, -1.075), 2.8e-3, 2300.0),
            ),
            seat=(0.45, 0.50, -0.40),
            anti_roll_bars=(
                AntiRollBar(axle="front", torsional_stiffness=2000.0, arm_length=0.30),
            ),
            rods=(
                Rod(
                    name="pitch",
                    cab_point=(-1.10, 0.0, -0.75),
                    frame_point=(-1.70, 0.0, -0.75),
                    stiffness=1e6,
                    damping=2000.0,
                ),
            ),
            name="default",
        )

    @classmethod
    def symmetric(
        cls,
        mass: float = 1242.63,
        Jx: float = 1490.0,
        Jy: float = 1273.0,
        Jz: float = 1476.4,
        x0: float = 0.90,
        y0: float = 0.6275,
        z0: float = 1.0455,
        c_z: float = 20.5e3,
        k_z: float = 3.55e3,
        c_xy: float = 200e3,
        k_xy: float = 2e3,
        *,
        k_min: float = 500.0,
        k_max: float = 8000.0,
        seat: tuple[float, float, float] = (0.45, 0.50, -0.40),
        gravity: float = STANDARD_GRAVITY,
        length: float = 0.30,
        name: str = "symmetric",
    ) -> CabParams:
        """The paper's symmetric layout: 4 equal linear mounts at ``(+-x0, +-y0, -z0)``.

        Defaults are the default cab averaged to a symmetric one.

        Parameters
        ----------
        mass : float
            Cab mass ``M`` [kg].
        Jx, Jy, Jz : float
            Principal moments of inertia about X (roll), Y (pitch), Z (yaw) [kg m^2].
        x0, y0, z0 : float
            Mount distances from the CG: forward/back, sideways, below [m].
        c_z, k_z : float
            Vertical stiffness [N/m] and damping [N s/m] of each mount.
        c_xy, k_xy : float
            Horizontal bushing stiffness [N/m] and damping [N s/m] of each mount.
        k_min, k_max : float
            Semi-active damper range [N s/m].
        seat : tuple of float
            Driver-seat point relative to the CG [m].
        gravity : float
            Gravitational acceleration [m/s^2].
        length : float
            Element length at the design pose [m].
        name : str
            Label.
        """
        for label, value, unit in (("x0", x0, "m"), ("y0", y0, "m"), ("z0", z0, "m")):
            check_number(label, value, unit, positive=True)
        mounts = tuple(
            Mount(
                name=n,
                position=(sx * x0, sy * y0, -z0),
                spring=LinearSpring(c_z),
                damping=k_z,
                damping_min=k_min,
                damping_max=k_max,
                bushing_stiffness=c_xy,
                bushing_damping=k_xy,
                length=length,
            )
            for n, (sx, sy) in QUADRANTS.items()
        )
        inertia = ((Jx, 0.0, 0.0), (0.0, Jy, 0.0), (0.0, 0.0, Jz))
        return cls(mass=mass, inertia=inertia, mounts=mounts, seat=seat, gravity=gravity, name=name)

    # ------------------------------------------------------------------------------ TOML
    @classmethod
    def from_toml(cls, path: str | Path) -> CabParams:
        """Read parameters from a TOML file (format: ``cabctl params --template``).

        Keys left out keep the built-in default cab's value; a ``spring`` table whose
        ``kind`` differs from the default must be complete. A tabulated spring's ``csv``
        file is found relative to the TOML file's folder.

        The file must be a regular file of at most :data:`MAX_FILE_BYTES` bytes of UTF-8
        text, nested at most :data:`MAX_DEPTH` levels deep; every number must be finite
        and in its :data:`RANGES`.

        Raises
        ------
        ParameterError
            Unreadable file (missing, not a regular file, too large, not UTF-8), TOML
            syntax error, too deep nesting, unknown key (with the closest known one),
            wrong type or invalid value.
        """
        path = Path(path)
        data = read_toml_file(path)
        _toml.resolve_csv_paths(data, path.parent)
        try:
            params = cls.from_mapping(data)
        except ParameterError as exc:
            raise ParameterError(f"{path}: {exc}") from None
        warn_implausible_damping(params, str(path))
        return params

    @classmethod
    def from_mapping(cls, data: dict, base: CabParams | None = None) -> CabParams:
        """Build parameters from a nested mapping (parsed TOML) on top of ``base``."""
        return _toml.params_from_mapping(cls, data, base if base is not None else cls.default())

    def to_mapping(self) -> dict:
        """Nested mapping of all parameters, the inverse of :meth:`from_mapping`."""
        return {
            "name": self.name,
            "mass": self.mass,
            "inertia": [list(row) for row in self.inertia],
            "seat": list(self.seat),
            "gravity": self.gravity,
            "mounts": {
                m.name: {
                    **{
                        f.name: (list(v) if isinstance(v := getattr(m, f.name), tuple) else v)
                        for f in dataclasses.fields(m)
                        if f.name not in ("name", "spring", "bump_stop", "rebound_stop")
                    },
                    "spring": spring_to_mapping(m.spring),
                    "bump_stop": stop_to_mapping(m.bump_stop),
                    "rebound_stop": stop_to_mapping(m.rebound_stop),
                }
                for m in self.mounts
            },
            "anti_roll_bars": [_element_mapping(bar) for bar in self.anti_roll_bars],
            "rods": [_element_mapping(rod) for rod in self.rods],
        }

    def to_toml(self) -> str:
        """Annotated TOML text that :meth:`from_toml` reads back to an equal object."""
        return _toml.dumps(self.to_mapping())

    def save(self, path: str | Path) -> None:
        """Write :meth:`to_toml` to ``path``."""
        Path(path).write_text(self.to_toml(), encoding="utf-8")


def _element_mapping(element) -> dict:
    """The TOML table of an anti-roll bar or a rod (field -> value, vectors as lists)."""
    return {
        f.name: list(v) if isinstance(v := getattr(element, f.name), tuple) else v
        for f in dataclasses.fields(element)
    }


def _frozen(array: np.ndarray) -> np.ndarray:
    array.setflags(write=False)
    return array


#: What :func:`_layout_memo` keeps: results of the layout's arithmetic (the static loads,
#: the rods' frame weights) by the exact bits of its inputs. The designs of a study that
#: share a layout (their springs or dampers swept) share these read-only arrays.
_LAYOUT: dict[tuple, object] = {}
#: At most so many results are kept; then the memo starts again.
_LAYOUT_SIZE = 256


def _layout_memo(key: tuple, compute):
    """The result ``compute()`` gave for ``key`` (the inputs' name and bytes), computed
    now if not kept; an error is raised each time, never kept."""
    result = _LAYOUT.get(key)
    if result is None:
        result = compute()
        if len(_LAYOUT) >= _LAYOUT_SIZE:
            _LAYOUT.clear()
        _LAYOUT[key] = result
    return result


#: The inertia tensors :func:`_check_inertia` returned lately, by ``id`` (held here, so that
#: no other object takes the id of one while it is listed): a cab built from another's
#: tensor (``dataclasses.replace``, a design of a study) skips the check it passed.
_CHECKED_INERTIA: dict[int, tuple] = {}
#: At most so many are listed; then the list starts again.
_CHECKED_INERTIA_SIZE = 64


def _checked_inertia(value) -> tuple[tuple[float, float, float], ...]:
    """:func:`_check_inertia` of ``value``, or ``value`` itself if it is a tensor that
    function returned (a tuple of tuples of floats, which nothing can change)."""
    if _CHECKED_INERTIA.get(id(value), _CHECKED_INERTIA) is value:  # the dict: not listed
        return value
    checked = _check_inertia(value)
    if len(_CHECKED_INERTIA) >= _CHECKED_INERTIA_SIZE:
        _CHECKED_INERTIA.clear()
    _CHECKED_INERTIA[id(checked)] = checked
    return checked


def _check_inertia(value) -> tuple[tuple[float, float, float], ...]:
    """Validate an inertia tensor [kg m^2]: symmetric, positive definite, principal moments
    in ``RANGES["inertia"]``, triangle rule."""
    limits = RANGES["inertia"]
    if isinstance(value, str | bytes) or not hasattr(value, "__iter__"):
        raise ParameterError(f"inertia = {short_repr(value)}: expected a 3x3 tensor [kg m^2]")
    try:
        rows = [check_vector(f"inertia[{i}]", row, "kg m^2") for i, row in enumerate(value)]
    except TypeError:
        rows = []
    if len(rows) != 3:
        raise ParameterError(f"inertia = {short_repr(value)}: expected a 3x3 tensor [kg m^2]")
    for i, row in enumerate(rows):
        for j, v in enumerate(row):
            # no moment or product of inertia of a body exceeds its largest principal moment
            if abs(v) > limits.high or (i == j and 0 < v < limits.low):
                raise ParameterError(
                    f"inertia[{i}][{j}] = {v!r} [kg m^2]: must be {limits.describe()} "
                    f"({limits.reason})"
                    + ("" if i == j else " in magnitude, as no product of inertia exceeds them")
                )
    J = np.array(rows)
    if not np.allclose(J, J.T, rtol=1e-12, atol=1e-9 * np.abs(J).max()):
        raise ParameterError(f"inertia = {J.tolist()} [kg m^2]: must be symmetric")
    principal = np.linalg.eigvalsh(J)
    if principal[0] <= 0:
        raise ParameterError(
            f"inertia = {J.tolist()} [kg m^2]: not positive definite "
            f"(principal moments {np.round(principal, 3).tolist()})"
        )
    slack = 1e-9  # round-off of the eigenvalues of a tensor right at a bound
    if any(m < limits.low * (1 - slack) or m > limits.high * (1 + slack) for m in principal):
        raise ParameterError(
            f"inertia = {J.tolist()} [kg m^2]: principal moments "
            f"{np.round(principal, 6).tolist()} must be {limits.describe()} ({limits.reason})"
        )
    a, b, c = principal
    if a + b < c * (1 - 1e-12):
        raise ParameterError(
            f"inertia = {J.tolist()} [kg m^2]: principal moments {np.round(principal, 3).tolist()} "
            "violate the triangle inequality J1 + J2 >= J3 (no rigid body has them)"
        )
    return tuple(tuple(float(v) for v in row) for row in rows)


def _static_loads(
    weight: float, positions: np.ndarray, axes: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Static axial loads (4) and bushing shears (4, 2) [N] of the minimum-norm rule
    (module docstring)."""
    if np.all(axes[:, 2] == 1.0):  # vertical mounts: three equations in closed form
        A = np.vstack([np.ones(len(positions)), positions[:, 0], positions[:, 1]])
        if np.linalg.matrix_rank(A) < 3:
            raise ParameterError(
                "mounts.position: the mounts are collinear and cannot carry the cab's roll "
                "and pitch"
            )
        loads = A.T @ np.linalg.solve(A @ A.T, np.array([weight, 0.0, 0.0]))
        return loads, np.zeros((len(positions), 2))

    def wrench(r, f):  # force and moment about the CG per unit force along f at r
        return np.concatenate([f, np.cross(r, f)])

    target = np.array([0.0, 0.0, weight, 0.0, 0.0, 0.0])
    axial = np.column_stack([wrench(r, n) for r, n in zip(positions, axes, strict=True)])
    bushing = np.column_stack([wrench(r, e) for r in positions for e in np.eye(3)[:2]])
    # the least shear that leaves the axial loads a wrench they can carry exactly ...
    U, sv, _ = np.linalg.svd(axial, full_matrices=False)
    span = U[:, sv > 1e-12 * sv.max()]
    off = np.eye(6) - span @ span.T  # projector off the axial loads' wrenches
    shear = np.linalg.lstsq(off @ bushing, off @ target, rcond=None)[0]
    shear[np.abs(shear) < 1e-9 * max(weight, 1.0)] = 0.0  # none needed: exactly none
    # ... and the minimum-norm axial loads that carry it
    loads = np.linalg.lstsq(axial, target - bushing @ shear, rcond=None)[0]
    rest = target - axial @ loads - bushing @ shear
    shear = shear.reshape(-1, 2)
    if np.abs(rest).max() > 1e-9 * max(weight, 1.0):
        raise ParameterError(
            f"mounts.axis: the mounts cannot carry the cab's weight {weight:.1f} [N]: a "
            f"residual force {np.round(rest[:3], 1).tolist()} [N] and moment "
            f"{np.round(rest[3:], 1).tolist()} [N m] remain; tilt the axes less or "
            "mirror them left to right"
        )
    return loads, shear


def _check_elements(field: str, value) -> tuple:
    """Anti-roll bars or rods: a sequence of elements of the right class."""
    cls = {"anti_roll_bars": AntiRollBar, "rods": Rod}[field]
    if isinstance(value, str | bytes | dict) or not hasattr(value, "__iter__"):
        raise ParameterError(
            f"{field} = {short_repr(value)}: expected a list of {cls.__name__} objects"
        )
    items = tuple(value)
    for i, item in enumerate(items):
        if not isinstance(item, cls):
            raise ParameterError(f"{field}[{i}] = {short_repr(item)}: expected a {cls.__name__}")
    return items


#: The fields :meth:`CabParams.__hash__` hashes: those its ``==`` compares.
_HASHED_FIELDS = tuple(
    f.name for f in dataclasses.fields(CabParams) if (f.compare if f.hash is None else f.hash)
)


def check_params(params) -> CabParams:
    """``params`` checked to be a :class:`CabParams`, else TypeError (a stand-in that may
    not be read, the cab of a parametric step, raises its own
    :class:`~cabctl.core.errors.CabDependentError`)."""
    if not isinstance(params, CabParams):
        if getattr(type(params), "unreadable_cab", False):
            raise CabDependentError(
                "reads the cab's numbers (a function of the whole cab, given a parametric "
                "step's cab) while its step is built: a parametric step shares one code "
                "among designs, so the cab's numbers must come from the cab vector"
            )
        raise TypeError(
            f"params = {params!r}: expected a CabParams (CabParams.default(), "
            "CabParams.from_toml(path), CabParams.symmetric(...))"
        )
    return params
