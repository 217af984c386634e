"""The protocol every damper control law follows.

A control law is a frozen dataclass deriving from :class:`ControlLaw`. It declares

- ``numeric_fields`` -- the fields that are numbers (gains, thresholds, damping levels).
  They reach the compiled step only through the law's parameter vector, so a sweep over them
  needs no recompilation; every other field is *structural* and part of
  :meth:`~ControlLaw.structure_key`;
- ``signal_names`` -- the signals it reports (recorded by the simulation, e.g. a detector's
  decision signal);
- ``state_sizes`` -- its internal state by name and size (filters, timers, latches);
- ``semi_active`` and ``actuator`` -- True: the engine clips the command to ``k_min ..
  k_max`` of each mount and passes it through the :class:`DamperActuator` (valve lag, rate
  limit); False: the command is applied as is (a passive damper);
- ``label`` -- a short name for tables and plots;
- ``needs`` -- the :class:`Sensors` fields its step reads (``"x"``, ``"xdot"``,
  ``"frame"``, ``"stroke"``, ``"stroke_rate"``, ``"mount_velocity"``,
  ``"mount_acceleration"``, ``"frame_velocity"``, ``"k_applied"``, ``"time"``), or None
  (the default): unknown, it may read any of them. A sensor set or an estimator that
  supplies only some channels compares them with it;

and implements two methods:

- ``parameters(params) -> {name: value}`` -- its numeric parameters [SI], numbers or arrays,
  by name; the engine packs them into one vector (:class:`Layout`);
- ``symbolic_step(state, sensors, parameters, params, period) -> Step`` -- one control step
  written with CasADi operations: ``state`` and ``parameters`` are read by name
  (``parameters["k_on"]``), the :class:`Sensors` by name or attribute
  (``sensors["omega_x"]``, ``sensors.stroke_rate``); it returns the commanded ``k_z`` per
  mount [N s/m], the next state by name and the signals by name.

``params`` is the cab the law runs on (a :class:`~cabctl.cab.params.CabParams`, or a
stand-in whose numbers are symbols, :class:`~cabctl.cab.vector.DampingRangeCab`);
``parameters`` are the law's own numbers.

The engine (:mod:`cabctl.sim.engine`) builds the step once per structure through
:func:`build_step`, from a copy of the law whose numeric fields cannot be read (reading one
inside ``symbolic_step`` raises ``TypeError``: it would be compiled in as a constant and
silently shared by every law of the same structure), and fuses it with the RK4 sub-steps
into one compiled function, so no Python runs inside the time loop.
:func:`controllers.check_law` checks a law against this protocol.
"""

from __future__ import annotations

import copy
import dataclasses
from abc import ABC, abstractmethod
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, ClassVar

import casadi as ca
import numpy as np

from cabctl.cab.params import CabParams
from cabctl.core.errors import CabDependentError, ParameterError
from cabctl.core.layout import Layout, NamedValues, as_expression
from cabctl.core.signals import FRAME_INPUTS, SENSORS, STATES
from cabctl.core.validation import check_number


# --------------------------------------------------------------------------------- sensors
@dataclass(frozen=True)
class Sensors:
    """What a control law measures at the start of a control step (CasADi expressions).

    Read by attribute or by name: ``sensors.stroke_rate`` (4 values, one per mount),
    ``sensors["omega_x"]`` (one state), ``sensors["frame_vz_front_left"]`` (one frame
    input); :meth:`rate` gives a state's time derivative.

    Attributes
    ----------
    x : SX (12)
        The cab state (:data:`cabctl.core.signals.STATES`).
    xdot : SX (12)
        Its time derivative at the applied damping.
    frame : SX (24)
        Frame displacement [m] and velocity [m/s] at the four frame points
        (:data:`cabctl.core.signals.FRAME_INPUTS`).
    k_applied : SX (4)
        Damping applied during the previous control step [N s/m].
    stroke, stroke_rate : SX (4)
        Mount extension [m] and its rate [m/s] (positive: rebound).
    mount_velocity, mount_acceleration : SX (4)
        Absolute vertical velocity [m/s] and acceleration [m/s^2] of each cab attachment
        point.
    frame_velocity : SX (4)
        Vertical velocity of each frame point [m/s].
    time : SX (1)
        Simulated time at the step start [s].
    frame_acceleration : SX (4)
        Vertical acceleration of each frame point [m/s^2] (the frame velocity's difference
        over the first half RK4 step: what a frame accelerometer reads).
    estimated : bool (class attribute)
        False: the true state of the model; True on :class:`Estimate`, what a law run on
        sensors reads (an estimator's output). A law whose step rests on the state
        evolving by the model (a derivative along it) can tell the two apart.
    """

    estimated: ClassVar[bool] = False

    x: Any
    xdot: Any
    frame: Any
    k_applied: Any
    stroke: Any
    stroke_rate: Any
    mount_velocity: Any
    mount_acceleration: Any
    frame_velocity: Any
    time: Any
    frame_acceleration: Any

    def __getitem__(self, name: str):
        if name in STATES:
            return self.x[STATES.index(name)]
        if name in FRAME_INPUTS:
            return self.frame[FRAME_INPUTS.index(name)]
        if name in _SENSOR_FIELDS:
            return getattr(self, name)
        raise KeyError(
            f"sensors[{name!r}]: not a state ({', '.join(STATES)}), a frame input "
            f"(frame_z_front_left, ...) or a sensor ({', '.join(_SENSOR_FIELDS)})"
        )

    def rate(self, name: str):
        """Time derivative of the state ``name`` (``sensors.rate("omega_x")``)."""
        if name not in STATES:
            raise KeyError(f"sensors.rate({name!r}): not a state ({', '.join(STATES)})")
        return self.xdot[STATES.index(name)]

    @classmethod
    def symbols(cls) -> Sensors:
        """Sensors as free CasADi symbols (for building a law's step on its own)."""
        sizes = {"x": 12, "xdot": 12, "frame": 24, "k_applied": 4, "time": 1}
        sizes["frame_acceleration"] = 4
        sizes.update(dict.fromkeys(SENSORS, 4))
        return cls(**{name: ca.SX.sym(name, sizes[name]) for name in _SENSOR_FIELDS})


_SENSOR_FIELDS = tuple(f.name for f in dataclasses.fields(Sensors))


@dataclass(frozen=True)
class Estimate(Sensors):
    """:class:`Sensors` made by an estimator from measured channels (``estimated`` True):
    the same fields, but ``xdot`` is the model's derivative *at the estimate*, which is not
    the rate at which the estimate itself moves (the filter's corrections move it too)."""

    estimated: ClassVar[bool] = True


@dataclass(frozen=True)
class Step:
    """Result of one symbolic control step.

    Attributes
    ----------
    k_command : SX (4)
        Commanded damping per mount [N s/m].
    state : mapping, optional
        The law's next state by name (the names and sizes of its ``state_sizes``).
    signals : mapping, optional
        The reported signals by name (exactly its ``signal_names``), one number each.
    """

    k_command: Any
    state: Mapping[str, Any] | None = None
    signals: Mapping[str, Any] | None = None


# ------------------------------------------------------------------------------- actuator
@dataclass(frozen=True)
class DamperActuator:
    """A continuously variable damper valve.

    Parameters
    ----------
    time_constant_s : float
        First-order lag of the valve [s] (10-20 ms for a real one); 0 for an ideal valve.
    rate_limit : float or None
        Largest change of ``k_z`` per second [N s/m/s], or None.
    """

    time_constant_s: float = 0.015
    rate_limit: float | None = None

    def __post_init__(self) -> None:
        check_number("time_constant_s", self.time_constant_s, "s", nonnegative=True)
        if self.rate_limit is not None:
            check_number("rate_limit", self.rate_limit, "N s/m/s", positive=True)

    def advance(self, k, target, dt: float):
        """``k_z`` after ``dt`` [s] of tracking ``target`` (exact lag, then the rate limit)."""
        if self.time_constant_s > 0:
            k_next = target + (k - target) * float(np.exp(-dt / self.time_constant_s))
        else:
            k_next = target
        if self.rate_limit is not None:
            step = self.rate_limit * dt
            k_next = k + ca.fmin(ca.fmax(k_next - k, -step), step)
        return k_next


# ------------------------------------------------------------------------------ the base
@dataclass(frozen=True)
class ControlLaw(ABC):
    """Abstract base of the damper control laws (module docstring: the protocol).

    Subclasses are frozen dataclasses. Fields listed in ``numeric_fields`` may hold numbers
    or per-mount tuples; the base's ``__post_init__`` turns per-mount sequences into tuples
    so that laws compare and hash.

    Parameters
    ----------
    actuator : DamperActuator, keyword only
        The damper valve of a semi-active law (default: 15 ms lag, no rate limit); a
        structural field: its time constant is compiled into the step.
    """

    #: Fields that reach the step only through :meth:`parameters`.
    numeric_fields: ClassVar[tuple[str, ...]] = ()
    #: Names of the reported signals, in recording order.
    signal_names: ClassVar[tuple[str, ...]] = ()
    #: The law's internal state: name -> size.
    state_sizes: ClassVar[Mapping[str, int]] = {}
    #: Whether the command passes through the clipping and the actuator.
    semi_active: ClassVar[bool] = True
    #: The :class:`Sensors` fields the step reads; None: unknown (any of them).
    needs: ClassVar[tuple[str, ...] | None] = None
    #: Whether the step takes decisions that jump (``if_else`` between levels: on-off,
    #: bang-bang, latches), so its derivative with every decision frozen is wrong at a
    #: switching surface; True unless a law says otherwise (closed-loop Floquet analysis,
    #: :mod:`cabctl.floquet.closed_loop`, then uses a method that holds there).
    switching: ClassVar[bool] = True

    actuator: DamperActuator = field(default_factory=DamperActuator, kw_only=True)

    def __post_init__(self) -> None:
        for name in self.numeric_fields:
            value = getattr(self, name, None)
            if value is None or isinstance(value, str):
                continue
            try:
                sequence = np.ndim(value) > 0
            except ValueError:  # ragged: left for the law's own check to reject
                sequence = False
            if sequence:
                object.__setattr__(self, name, _frozen_numbers(value))

    @property
    def n_states(self) -> int:
        """Size of the law's state vector."""
        return state_layout(self).size

    @property
    def label(self) -> str:
        """A short name for tables and plots."""
        return type(self).__name__

    @abstractmethod
    def parameters(self, params: CabParams) -> Mapping[str, Any]:
        """The numeric parameters by name [SI]: numbers or arrays, the same names and
        shapes for every instance of one structure."""

    @abstractmethod
    def symbolic_step(
        self, state: NamedValues, sensors: Sensors, parameters: NamedValues, params, period: float
    ) -> Step:
        """One control step of ``period`` [s] on CasADi expressions (module docstring)."""

    def initial_damping(self, params: CabParams) -> np.ndarray:
        """The damping applied before the first control step [N s/m] (what the first
        step's sensors see): the cab's passive values, clipped to the damper range."""
        return np.clip(params.damping, params.damping_min, params.damping_max)

    def initial_state(self, params: CabParams) -> Mapping[str, Any]:
        """The law's state at t = 0 by name (zeros unless the law says otherwise)."""
        return {name: np.zeros(n) if n > 1 else 0.0 for name, n in self.state_sizes.items()}

    def nested_laws(self) -> Mapping[str, ControlLaw]:
        """Laws held in fields of this one, by field name (a supervisor's base): their
        numeric fields are numeric parameters of this law too (:func:`~controllers.
        check_law` checks them). None by default."""
        return {}

    def for_analysis(self) -> ControlLaw:
        """The law whose small-perturbation dynamics a stability analysis measures
        (:mod:`cabctl.floquet`): the law itself; a law on sensors leaves out what is no
        dynamics of the loop (the sensors' noise and quantisation)."""
        return self

    def structure_key(self) -> str:
        """Class and every field that is not a numeric parameter: same key, same code."""
        numeric = set(self.numeric_fields)
        fields = {
            f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.name not in numeric
        }
        cls = type(self)
        return f"{cls.__module__}.{cls.__qualname__}{sorted(fields.items())!r}"


def _frozen_numbers(value):
    """A hashable copy of a per-mount sequence or matrix (frozen dataclasses compare)."""
    try:
        array = np.asarray(value)
    except (TypeError, ValueError):
        return value  # ragged: left for the law's own check to reject with its message
    if array.dtype.kind not in "biuf":
        return value  # left for the law's own check to reject with its message
    if array.ndim == 1:
        return tuple(float(v) for v in array)
    return tuple(_frozen_numbers(row) for row in array)


def state_layout(law: ControlLaw) -> Layout:
    """The layout of a law's state (its ``state_sizes``)."""
    return Layout.of_sizes(law.state_sizes)


# ----------------------------------------------------------------- building the law's step
class Unusable:
    """Stands for a value a law's step must not use (a numeric field read from ``self``, a
    sensor its estimator does not give): any use raises TypeError with ``message``."""

    __slots__ = ("_message",)

    def __init__(self, message: str):
        self._message = message

    def _fail(self, *args, **kwargs):
        raise TypeError(self._message)

    __float__ = __int__ = __index__ = __bool__ = __array__ = __iter__ = __len__ = _fail
    __add__ = __radd__ = __sub__ = __rsub__ = __mul__ = __rmul__ = _fail
    __truediv__ = __rtruediv__ = __pow__ = __rpow__ = __neg__ = __pos__ = __abs__ = _fail
    __lt__ = __le__ = __gt__ = __ge__ = __getitem__ = __matmul__ = __rmatmul__ = _fail
    __getattr__ = _fail

    def __repr__(self) -> str:
        return "<numeric field: read parameters[...] instead>"


def _unreadable_field(law: ControlLaw, name: str) -> str:
    return (
        f"{law.label} ({type(law).__name__}).symbolic_step reads the numeric field "
        f"{name!r} from self: it would be compiled in as a constant and shared by every "
        f"law of the same structure; read parameters[{name!r}] instead (and return it "
        "from parameters())"
    )


def structural_copy(law: ControlLaw) -> ControlLaw:
    """A copy of ``law`` whose numeric fields raise ``TypeError`` when used."""
    twin = copy.copy(law)
    for name in law.numeric_fields:
        object.__setattr__(twin, name, Unusable(_unreadable_field(law, name)))
    return twin


def describe(law) -> str:
    """``label (ClassName)`` of a law, for messages."""
    try:
        label = law.label
    except Exception:  # a broken label must not hide the defect being reported
        label = "?"
    return f"{label} ({type(law).__name__})"


@dataclass(frozen=True)
class BuiltStep:
    """The law's part of one control step, as CasADi expressions.

    Attributes
    ----------
    state_next : SX (n_states)
        The packed next state.
    command : SX (4)
        The law's command [N s/m], as it returned it.
    target : SX (4)
        The damping to apply [N s/m]: the command, clipped to ``k_min .. k_max`` for a
        semi-active law.
    signals : SX (n_signals)
        The signals packed in the order of ``signal_names``.
    """

    state_next: Any
    command: Any
    target: Any
    signals: Any


def build_step(
    law: ControlLaw,
    state,
    sensors: Sensors,
    law_params,
    params: CabParams,
    period: float,
    *,
    layout: Layout | None = None,
):
    """The law's step on the packed ``state`` and parameter vector ``law_params`` (CasADi).

    Built from :func:`structural_copy`, with named views of state and parameters; checks
    what the law returns and raises ``TypeError`` naming the law and the defect.
    ``layout`` (default :func:`parameter_layout` of ``law`` on ``cab``) lays out
    ``law_params``; :func:`damping_range` of ``cab`` clips a semi-active command. The
    parametric step (:mod:`cabctl.sim.engine`) passes a layout and, as ``cab``, a stand-in
    whose damping range is symbols and whose other use raises
    :class:`cabctl.core.errors.CabDependentError`, which is passed on as it is.
    """
    who = describe(law)
    states = state_layout(law)
    layout = parameter_layout(law, params) if layout is None else layout
    twin = structural_copy(law)
    try:
        step = twin.symbolic_step(
            states.view(state), sensors, layout.view(law_params), params, period
        )
    except (ParameterError, CabDependentError):
        raise
    except Exception as exc:
        raise TypeError(f"{who}: symbolic_step raised {type(exc).__name__}: {exc}") from exc
    if not isinstance(step, Step):
        raise TypeError(f"{who}: symbolic_step returned {type(step).__name__}, not a Step")
    command = as_expression(step.k_command, f"{who}: k_command")
    if command.shape != (4, 1):
        raise TypeError(
            f"{who}: k_command has shape {command.shape}; expected one value per mount (4, 1)"
        )
    state_next = states.pack_symbolic(step.state or {}, f"{who}: Step.state")
    signals = _pack_signals(law, step.signals, who)
    target = command
    if law.semi_active:
        k_min, k_max = damping_range(params)
        target = ca.fmin(ca.fmax(command, k_min), k_max)
    return BuiltStep(state_next=state_next, command=command, target=target, signals=signals)


def nested_step(law: ControlLaw, prefix: str, state, sensors, parameters, params, period):
    """``law``'s step inside another law's: on the entries ``<prefix><name>`` of the outer
    law's named ``state`` and ``parameters`` (packed in ``law``'s layouts), with ``sensors``.
    Returns ``(k_command, next state by prefixed name, signals by name)``."""
    states, layout = state_layout(law), parameter_layout(law, params)
    z = _prefixed_column(state, states, prefix)
    theta = _prefixed_column(parameters, layout, prefix)
    step = structural_copy(law).symbolic_step(
        NamedValues(states, z), sensors, NamedValues(layout, theta), params, period
    )
    if not isinstance(step, Step):
        raise TypeError(f"{describe(law)}: symbolic_step returned {type(step).__name__}")
    next_state = {prefix + n: v for n, v in (step.state or {}).items()}
    return ca.SX(step.k_command), next_state, dict(step.signals or {})


def _prefixed_column(values: NamedValues, layout: Layout, prefix: str):
    """The entries ``<prefix><name>`` of named ``values``, packed in ``layout`` (column-major,
    as :class:`Layout` packs)."""
    parts = [ca.reshape(values[prefix + name], -1, 1) for name in layout.names]
    return ca.vertcat(*parts) if parts else ca.SX.zeros(0)


def damping_range(params) -> tuple:
    """``(k_min, k_max)``, the semi-active range per mount as CasADi column vectors
    [N s/m], for a law's symbolic step: a cab's numbers, or the symbols a parametric step
    gives for them (:class:`cabctl.cab.vector.DampingRangeCab`, whose ``damping_min`` and
    ``damping_max`` raise :class:`cabctl.core.errors.CabDependentError` like its other numbers)."""
    symbolic = getattr(type(params), "symbolic_damping_range", None)
    if symbolic is not None:
        return symbolic(params)
    return ca.DM(np.asarray(params.damping_min, dtype=float)), ca.DM(
        np.asarray(params.damping_max, dtype=float)
    )


def _pack_signals(law: ControlLaw, signals, who: str):
    names = tuple(law.signal_names)
    if signals is None:
        signals = {}
    if not isinstance(signals, Mapping):
        raise TypeError(
            f"{who}: Step.signals must map each of signal_names to its value, got "
            f"{type(signals).__name__}"
        )
    if set(signals) != set(names):
        missing = [n for n in names if n not in signals]
        extra = [n for n in signals if n not in names]
        raise TypeError(
            f"{who}: Step.signals does not match signal_names: missing {missing}, "
            f"not declared {extra}"
        )
    parts = []
    for name in names:
        value = as_expression(signals[name], f"{who}: signal {name!r}")
        if value.numel() != 1:
            raise TypeError(f"{who}: signal {name!r} has shape {value.shape}; expected a number")
        parts.append(value)
    return ca.vertcat(*parts) if parts else ca.SX.zeros(0)


def parameter_layout(law: ControlLaw, params: CabParams) -> Layout:
    """The layout of ``law.parameters(params)``."""
    return Layout.of(law.parameters(params), f"{describe(law)}: parameters()")


def parameter_vector(
    law: ControlLaw, params: CabParams, layout: Layout | None = None
) -> np.ndarray:
    """``law.parameters(params)`` packed (by ``layout``, default its own)."""
    values = law.parameters(params)
    layout = Layout.of(values, f"{describe(law)}: parameters()") if layout is None else layout
    return layout.pack(values, f"{describe(law)}: parameters()")


def state_vector(law: ControlLaw, params: CabParams, state=None) -> np.ndarray:
    """The law's initial state packed (``state``: a mapping by name, default its own)."""
    layout = state_layout(law)
    values = law.initial_state(params) if state is None else state
    if not isinstance(values, Mapping):
        values = np.asarray(values, dtype=float).ravel()
        if values.shape != (layout.size,):
            raise TypeError(
                f"{describe(law)}: initial state of size {values.size}, not {layout.size}"
            )
        return values
    return layout.pack(values, f"{describe(law)}: initial_state()")


def law_function(law: ControlLaw, params: CabParams, period: float = 5e-3) -> ca.Function:
    """The law's step as a numeric CasADi function, for inspection and tests.

    Inputs: ``state`` (packed), the :class:`Sensors` fields by name, ``parameters``
    (packed); outputs ``state_next``, ``k_command`` (as the law returns it), ``k_target``
    (after the clipping of a semi-active law, before the actuator) and ``signals``.
    """
    sensors = Sensors.symbols()
    state = ca.SX.sym("state", state_layout(law).size)
    law_params = ca.SX.sym("parameters", parameter_layout(law, params).size)
    built = build_step(law, state, sensors, law_params, params, period)
    inputs = [state, *(getattr(sensors, n) for n in _SENSOR_FIELDS), law_params]
    return ca.Function(
        "law_step",
        inputs,
        [built.state_next, built.command, built.target, built.signals],
        ["state", *_SENSOR_FIELDS, "parameters"],
        ["state_next", "k_command", "k_target", "signals"],
    )


__all__ = [
    "BuiltStep",
    "ControlLaw",
    "DamperActuator",
    "Estimate",
    "Sensors",
    "Step",
    "Unusable",
    "build_step",
    "law_function",
    "nested_step",
    "parameter_layout",
    "parameter_vector",
    "state_layout",
    "state_vector",
    "structural_copy",
]
