"""The cab's numbers as an input of the compiled step, so one library serves a design sweep.

The constant-folded step (:class:`cabctl.model.CabModel` by default) compiles every number
of a :class:`~cabctl.cab.params.CabParams` into its code: each design is a library of its own. The
*parametric* step (``CabModel(params, parametric=True)``) reads them from one more input, the
cab vector of :func:`cab_vector`, laid out by :func:`cab_layout`; what cannot be an input --
the number of anti-roll bars and rods, which axle a bar is on, each spring's kind, an
isothermal bellow, a table's number of points -- is its :func:`structure_key`. Two cabs of
one structure key share the parametric step, the same code to the byte, and so one library.

What enters is what the step computes with, resolved in numpy before the run: the mount
positions, frame points and lengths, the static loads of the levelling rule and the bushings'
static shear (:mod:`cabctl.cab.params`: a least-squares solve, not worth writing symbolically,
and the design pose is then exactly the equilibrium of each design as in a single run), each
spring's numbers (a table's curve resolved at its static load), the stops, the bushings, the
damping range, mass, inertia and its inverse, the seat, the bars' rates, the rods and their
brackets' frame weights, and the inverse stroke bounds of :func:`cabctl.cab.state_limits.bounds`.

A law or a metric that reads the cab's numbers while its step is built would compile the base
cab's into a step shared by other designs: the parametric engine gives them a
:class:`DampingRangeCab`, which has the damping range as entries of the cab vector (what
on-off laws and the raised-fraction metric read, through
:func:`controllers.protocol.damping_range`) and raises :class:`CabDependentError` for any
other use.
"""

from __future__ import annotations

import numpy as np

from cabctl.cab.params import CabParams
from cabctl.cab.springs import spring_inputs, spring_structure, symbolic_spring
from cabctl.cab.state_limits import bounds
from cabctl.cab.stops import EndStop
from cabctl.core.errors import CabDependentError
from cabctl.core.layout import Layout

#: The fields of an end stop that enter the cab vector, per mount.
STOP_FIELDS = ("clearance", "stiffness", "cubic")


def structure_key(params: CabParams) -> tuple:
    """What of ``params`` cannot be an input of the parametric step: per mount its spring's
    :func:`cabctl.cab.springs.spring_structure`, the axle of each anti-roll bar, the number of
    rods. Same key, same parametric step."""
    return (
        tuple(spring_structure(m.spring) for m in params.mounts),
        tuple(bar.axle for bar in params.anti_roll_bars),
        len(params.rods),
    )


def cab_values(params: CabParams) -> dict[str, np.ndarray]:
    """The numbers the parametric step takes, by name, in the order of the cab vector [SI].

    Per-mount quantities are columns, one per mount in :data:`MOUNT_NAMES` order (``positions``
    is (3, 4)); the derived ones (frame points, static loads and shear, the inverse of the
    inertia and of the mass, the stroke bounds' inverses) are computed here in numpy, as the
    constant-folded step computes them.
    """
    b = bounds(params)
    values: dict[str, np.ndarray] = {
        "mass": np.float64(params.mass),
        "gravity": np.float64(params.gravity),
        "inverse_mass": np.float64(1.0 / params.mass),
        "inertia": np.array(params.inertia_matrix),
        "inverse_inertia": np.linalg.inv(params.inertia_matrix),
        "seat": np.array(params.seat),
        "positions": params.positions.T,
        "frame_points": params.frame_points.T,
        "lengths": np.array(params.lengths),
        "static_loads": np.array(params.static_loads),
        "static_shear": params.static_bushing_loads.T,
        "bushing_stiffness": np.array(params.bushing_stiffness),
        "bushing_damping": np.array(params.bushing_damping),
        "damping_min": np.array(params.damping_min),
        "damping_max": np.array(params.damping_max),
        "inverse_stroke_max": 1.0 / b.stroke_max,
        "inverse_stroke_min": 1.0 / b.stroke_min,
    }
    for stop in ("bump_stop", "rebound_stop"):
        for name in STOP_FIELDS:
            values[f"{stop}_{name}"] = np.array(
                [getattr(getattr(m, stop), name) for m in params.mounts]
            )
    for mount, load in zip(params.mounts, params.static_loads, strict=True):
        for name, value in spring_inputs(mount.spring, load).items():
            values[f"spring_{mount.name}_{name}"] = np.asarray(value, dtype=float)
    if params.anti_roll_bars:
        values["bar_rates"] = np.array([bar.rate for bar in params.anti_roll_bars])
    if params.rods:
        rods = params.rods
        values["rod_cab_points"] = np.array([r.cab_point for r in rods]).T
        values["rod_frame_points"] = np.array([r.frame_point for r in rods]).T
        values["rod_frame_weights"] = np.array(params.rod_frame_weights).T
        values["rod_lengths"] = np.array([r.length for r in rods])
        values["rod_stiffness"] = np.array([r.stiffness for r in rods])
        values["rod_damping"] = np.array([r.damping for r in rods])
    return values


def cab_layout(params: CabParams) -> Layout:
    """The layout of :func:`cab_values` (one per :func:`structure_key`)."""
    return Layout.of(cab_values(params), "cab_values")


def cab_vector(params: CabParams, layout: Layout | None = None) -> np.ndarray:
    """``params`` packed as the parametric step's cab input (by ``layout``, default its own).

    Raises
    ------
    TypeError
        ``params`` does not fit ``layout`` (another structure).
    """
    values = cab_values(params)
    layout = Layout.of(values, "cab_values") if layout is None else layout
    return layout.pack(values, f"cab {params.name!r}")


class _UnreadableCab:
    """Stands for the cab while a parametric step's law and metrics are built."""

    __slots__ = ()
    #: What :func:`cabctl.cab.params.check_params` recognises it by (read on the class: an
    #: instance refuses every attribute).
    unreadable_cab = True

    def __getattr__(self, name):
        raise CabDependentError(
            f"reads the cab's {name!r} while its step is built: a parametric step shares "
            "one code among designs, so the cab's numbers must come from the cab vector"
        )

    def __repr__(self) -> str:
        return "<the cab of a parametric step: its numbers are inputs>"


class DampingRangeCab(_UnreadableCab):
    """The cab a parametric step's law and metrics see: its damping range, per mount, as
    entries of the step's cab vector [N s/m], through
    :func:`controllers.protocol.damping_range` only; every attribute, ``damping_min`` and
    ``damping_max`` too, raises :class:`CabDependentError` (numpy would read those symbols
    as NaN without an error).

    Parameters
    ----------
    damping_min, damping_max : casadi.SX, shape (4, 1)
        The semi-active range's ends.
    """

    __slots__ = ("_k_max", "_k_min")

    def __init__(self, damping_min, damping_max):
        self._k_min, self._k_max = damping_min, damping_max

    def symbolic_damping_range(self) -> tuple:
        """``(k_min, k_max)`` as the step's symbols."""
        return self._k_min, self._k_max

    def __repr__(self) -> str:
        return "<the cab of a parametric step: its damping range and numbers are inputs>"


class CabNumbers:
    """What the model reads of a cab: the numbers of ``params`` (constant folding) or the
    entries of a symbolic cab vector ``vector`` (a parametric step), by the same names.

    Parameters
    ----------
    params : CabParams
        The cab (its structure; its numbers too where ``vector`` is None).
    vector : casadi.SX, optional
        The cab vector laid out by ``layout``.
    layout : Layout, optional
        :func:`cab_layout` of ``params``.
    """

    def __init__(self, params: CabParams, vector=None, layout: Layout | None = None):
        import casadi as ca

        self.params = params
        self.symbolic = vector is not None
        p = params
        if not self.symbolic:  # the numbers as the constant-folded step has always read them
            self.mass, self.gravity, self.inverse_mass = p.mass, p.gravity, 1.0 / p.mass
            self.inertia = ca.DM(p.inertia_matrix)
            self.inverse_inertia = ca.DM(np.linalg.inv(p.inertia_matrix))
            self.seat = ca.DM(p.seat)
            self.positions = [ca.DM(r) for r in p.positions]
            self.frame_points = [ca.DM(g) for g in p.frame_points]
            self.lengths = [m.length for m in p.mounts]
            self.static_loads = [float(f) for f in p.static_loads]
            self.static_shear = [None if not s.any() else ca.DM(s) for s in p.static_bushing_loads]
            self.bushing_stiffness = [m.bushing_stiffness for m in p.mounts]
            self.bushing_damping = [m.bushing_damping for m in p.mounts]
            self.springs = [m.spring for m in p.mounts]
            self.bump_stops = [m.bump_stop for m in p.mounts]
            self.rebound_stops = [m.rebound_stop for m in p.mounts]
            self.bar_rates = [bar.rate for bar in p.anti_roll_bars]
            self.rods = [
                (
                    ca.DM(r.cab_point),
                    ca.DM(r.frame_point),
                    ca.DM(w),
                    r.length,
                    r.stiffness,
                    r.damping,
                )
                for r, w in zip(p.rods, p.rod_frame_weights, strict=True)
            ]
            b = bounds(p)
            self.inverse_stroke_max = [1.0 / v for v in b.stroke_max]
            self.inverse_stroke_min = [1.0 / v for v in b.stroke_min]
            self.damping_min, self.damping_max = ca.DM(p.damping_min), ca.DM(p.damping_max)
            return
        v = (cab_layout(p) if layout is None else layout).view(vector)
        self.mass, self.gravity, self.inverse_mass = v["mass"], v["gravity"], v["inverse_mass"]
        self.inertia, self.inverse_inertia, self.seat = (
            v["inertia"],
            v["inverse_inertia"],
            v["seat"],
        )
        self.positions = [v["positions"][:, i] for i in range(4)]
        self.frame_points = [v["frame_points"][:, i] for i in range(4)]
        self.lengths = [v["lengths"][i] for i in range(4)]
        self.static_loads = [v["static_loads"][i] for i in range(4)]
        self.static_shear = [v["static_shear"][:, i] for i in range(4)]
        self.bushing_stiffness = [v["bushing_stiffness"][i] for i in range(4)]
        self.bushing_damping = [v["bushing_damping"][i] for i in range(4)]
        self.springs = []
        for mount in p.mounts:
            prefix = f"spring_{mount.name}_"
            own = {n[len(prefix) :]: v[n] for n in v if n.startswith(prefix)}
            self.springs.append(symbolic_spring(mount.spring, own))
        self.bump_stops = [self._stop(v, "bump_stop", i) for i in range(4)]
        self.rebound_stops = [self._stop(v, "rebound_stop", i) for i in range(4)]
        self.bar_rates = [v["bar_rates"][j] for j in range(len(p.anti_roll_bars))]
        self.rods = [
            (
                v["rod_cab_points"][:, j],
                v["rod_frame_points"][:, j],
                v["rod_frame_weights"][:, j],
                v["rod_lengths"][j],
                v["rod_stiffness"][j],
                v["rod_damping"][j],
            )
            for j in range(len(p.rods))
        ]
        self.inverse_stroke_max = [v["inverse_stroke_max"][i] for i in range(4)]
        self.inverse_stroke_min = [v["inverse_stroke_min"][i] for i in range(4)]
        self.damping_min, self.damping_max = v["damping_min"], v["damping_max"]

    @staticmethod
    def _stop(v, which: str, i: int) -> EndStop:
        twin = object.__new__(EndStop)  # unchecked: its numbers are symbols
        for name in STOP_FIELDS:
            object.__setattr__(twin, name, v[f"{which}_{name}"][i])
        return twin


__all__ = [
    "CabDependentError",
    "CabNumbers",
    "DampingRangeCab",
    "cab_layout",
    "cab_values",
    "cab_vector",
    "structure_key",
]
