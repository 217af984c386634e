"""Does a control law follow the protocol? A conformance checker, like gymnasium's ``check_env``.

:func:`check_law` builds the law's step on its own (no cab simulation) and checks what the
engine relies on: the declarations, the parameters by name, the shapes of the command, of the
next state and of the signals, that the command stays within each mount's ``k_min ..
k_max`` after the actuator, and that every numeric field reaches the step only through the
parameter vector. The engine runs it once for each new law structure; a defect raises
``TypeError`` naming the law and the defect.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass

import casadi as ca
import numpy as np

from cabctl.cab.params import CabParams, check_params
from cabctl.core.errors import ParameterError
from controllers.protocol import (
    _SENSOR_FIELDS,
    ControlLaw,
    DamperActuator,
    Layout,
    describe,
    law_function,
    parameter_layout,
    parameter_vector,
    state_layout,
    state_vector,
)

#: Sensor values at which a law is evaluated: zero, and random states of the size of a
#: cab's motion (centimetres, tenths of a metre per second, degrees).
_SAMPLES = 6
_SCALES = {
    "x": np.array([0.01] * 3 + [0.02] * 3 + [0.1] * 3 + [0.1] * 3),
    "xdot": np.array([0.1] * 3 + [0.1] * 3 + [1.0] * 3 + [1.0] * 3),
    "frame": np.array([0.01] * 12 + [0.1] * 12),
    "stroke": np.full(4, 0.02),
    "stroke_rate": np.full(4, 0.1),
    "mount_velocity": np.full(4, 0.1),
    "mount_acceleration": np.full(4, 1.0),
    "frame_velocity": np.full(4, 0.1),
}


@dataclass(frozen=True)
class LawReport:
    """What :func:`check_law` found in a conforming law.

    Attributes
    ----------
    law : str
        The law's label and class.
    structure_key : str
        What makes two instances compile to the same code.
    parameters : Layout
        Names and shapes of its numeric parameters.
    states : Layout
        Names and sizes of its state.
    signal_names : tuple of str
        Its reported signals.
    checked_fields : tuple of str
        Numeric fields proven to reach the step only through the parameter vector.
    """

    law: str
    structure_key: str
    parameters: Layout
    states: Layout
    signal_names: tuple[str, ...]
    checked_fields: tuple[str, ...]


def check_law(law, params: CabParams, period: float = 5e-3) -> LawReport:
    """Check ``law`` against the control-law protocol of :mod:`controllers.protocol`.

    Parameters
    ----------
    law : ControlLaw
        The law to check.
    params : CabParams
        The cab it will run on (its damping range bounds the command).
    period : float
        Control period [s].

    Returns
    -------
    LawReport

    Raises
    ------
    TypeError
        The law does not follow the protocol; the message names the law and the defect.
        Or ``params`` is not a :class:`~cabctl.cab.params.CabParams`.
    ParameterError
        The law's own validation rejected its values for this cab.
    """
    if not isinstance(law, ControlLaw):
        raise TypeError(
            f"{law!r} is not a control law: subclass controllers.ControlLaw (a frozen "
            "dataclass) and implement parameters() and symbolic_step()"
        )
    params = check_params(params)
    who = describe(law)
    _check_declarations(law, who)
    layout = parameter_layout(law, params)
    law_params = parameter_vector(law, params, layout)
    if not np.all(np.isfinite(law_params)):
        raise TypeError(f"{who}: parameters() has non-finite values {law_params.tolist()}")
    z0 = state_vector(law, params)
    if not np.all(np.isfinite(z0)):
        raise TypeError(f"{who}: initial_state() has non-finite values {z0.tolist()}")
    step = law_function(law, params, period)
    inputs = _sample_inputs(law, params, z0)
    _check_outputs(law, params, step, inputs, law_params, period, who)
    checked = _check_numeric_fields(law, params, step, inputs, layout, law_params, period, who)
    return LawReport(
        law=who,
        structure_key=law.structure_key(),
        parameters=layout,
        states=state_layout(law),
        signal_names=tuple(law.signal_names),
        checked_fields=checked,
    )


def _check_declarations(law: ControlLaw, who: str) -> None:
    if not dataclasses.is_dataclass(law) or not type(law).__dataclass_params__.frozen:
        raise TypeError(
            f"{who}: a control law must be a frozen dataclass (@dataclass(frozen=True))"
        )
    fields = {f.name for f in dataclasses.fields(law)}
    unknown = [n for n in law.numeric_fields if n not in fields]
    if unknown:
        raise TypeError(f"{who}: numeric_fields {unknown} are not fields of {type(law).__name__}")
    names = law.signal_names
    if not isinstance(names, tuple) or not all(isinstance(n, str) for n in names):
        raise TypeError(f"{who}: signal_names must be a tuple of strings, got {names!r}")
    if len(set(names)) != len(names):
        raise TypeError(f"{who}: signal_names has duplicates: {names!r}")
    sizes = law.state_sizes
    if not isinstance(sizes, Mapping) or not all(
        isinstance(n, str) and isinstance(k, int) and k >= 1 for n, k in sizes.items()
    ):
        raise TypeError(f"{who}: state_sizes must map names to positive sizes, got {sizes!r}")
    if law.semi_active and not isinstance(law.actuator, DamperActuator):
        raise TypeError(f"{who}: actuator must be a DamperActuator, got {law.actuator!r}")
    if not isinstance(law.label, str):
        raise TypeError(f"{who}: label must be a string, got {law.label!r}")
    key = law.structure_key()
    if not isinstance(key, str) or key != law.structure_key():
        raise TypeError(f"{who}: structure_key() must return the same string every time")


def _sample_inputs(law: ControlLaw, params: CabParams, z0: np.ndarray) -> list[dict]:
    """Sensor values and law states to evaluate the step at: rest, then random motion."""
    rng = np.random.default_rng(20261215)
    k_mid = 0.5 * (np.asarray(params.damping_min) + np.asarray(params.damping_max))
    samples = []
    for i in range(_SAMPLES):
        values = {"state": z0, "k_applied": k_mid, "time": np.array([0.1 * i])}
        for name in _SENSOR_FIELDS:
            if name in _SCALES:
                scale = 0.0 if i == 0 else _SCALES[name]
                values[name] = scale * rng.standard_normal(np.shape(_SCALES[name]))
        samples.append(values)
    return samples


def _evaluate(step: ca.Function, values: dict, law_params: np.ndarray) -> tuple[np.ndarray, ...]:
    out = step(**values, parameters=law_params)
    names = ("state_next", "k_command", "k_target", "signals")
    return tuple(np.asarray(out[name]).ravel() for name in names)


def _check_outputs(law, params, step, inputs, law_params, period, who) -> None:
    k_min, k_max = np.asarray(params.damping_min), np.asarray(params.damping_max)
    tolerance = 1e-9 * float(np.max(k_max))
    for values in inputs:
        z_next, command, target, signals = _evaluate(step, values, law_params)
        where = f"at sensors {_short(values)}"
        checked = (("k_command", command), ("next state", z_next), ("signals", signals))
        for name, array in checked:
            if not np.all(np.isfinite(array)):
                raise TypeError(f"{who}: {name} is not finite {where}: {array.tolist()}")
        if law.semi_active:
            k = law.actuator.advance(ca.DM(values["k_applied"]), ca.DM(target), period)
            k = np.asarray(ca.evalf(k)).ravel()
            if np.any(k < k_min - tolerance) or np.any(k > k_max + tolerance):
                raise TypeError(
                    f"{who}: k_z after the actuator {k.tolist()} [N s/m] leaves the damper "
                    f"range {k_min.tolist()} .. {k_max.tolist()} {where}"
                )
        elif np.any(target < 0):
            raise TypeError(
                f"{who}: a passive law commands negative damping {target.tolist()} [N s/m]"
            )


def _short(values: dict) -> str:
    return "rest" if not np.any(values["x"]) else f"x = {np.round(values['x'], 4).tolist()}"


def _variant(law: ControlLaw, name: str, resolved: dict):
    """``law`` with the numeric field ``name`` changed, or None if no valid change is found.

    A field left at None (resolved from the cab) is set to a value near the one it resolved
    to, when ``parameters()`` has an entry of the same name.
    """
    value = getattr(law, name)
    if value is None and name in resolved:
        value = np.asarray(resolved[name], dtype=float)
        if value.ndim == 1 and np.all(value == value[0]):
            value = float(value[0])
    if value is None or isinstance(value, bool | str):
        return None
    array = np.asarray(value, dtype=float)
    for factor in (0.9, 1.25, 1.05):
        changed = np.where(array == 0, 0.1 * factor, array * factor)
        new = float(changed) if array.ndim == 0 else changed
        try:
            return dataclasses.replace(law, **{name: new})
        except (ParameterError, ValueError, TypeError):
            continue
    return None


def _check_numeric_fields(law, params, step, inputs, layout, law_params, period, who) -> tuple:
    """Two instances that differ in one numeric field: same structure key, different
    parameter vectors, and the first one's step with the second one's parameters gives the
    second one's results (nothing of the first instance is compiled in)."""
    checked = []
    resolved = law.parameters(params)
    candidates = [(name, _variant(law, name, resolved)) for name in law.numeric_fields]
    for where, nested in law.nested_laws().items():
        inner = nested.parameters(params)
        for name in nested.numeric_fields:
            changed = _variant(nested, name, inner)
            other = None
            if changed is not None:
                try:
                    other = dataclasses.replace(law, **{where: changed})
                except (ParameterError, ValueError, TypeError):
                    other = None
            candidates.append((f"{where}.{name}", other))
    for name, other in candidates:
        if other is None:
            continue
        variant = describe(other)
        if other.structure_key() != law.structure_key():
            raise TypeError(
                f"{who}: changing the numeric field {name!r} changes structure_key(); "
                "numeric fields must not be part of the structure"
            )
        other_layout = parameter_layout(other, params)
        if other_layout != layout:
            raise TypeError(
                f"{who}: parameters() of another instance ({name!r} changed) has the layout "
                f"{other_layout.entries}, not {layout.entries}: one structure, one layout"
            )
        other_params = parameter_vector(other, params, layout)
        if np.array_equal(other_params, law_params):
            raise TypeError(
                f"{who}: the numeric field {name!r} does not reach parameters(): two laws "
                f"that differ in {name!r} get the same parameter vector"
            )
        other_step = law_function(other, params, period)
        for values in inputs:
            ours = _evaluate(step, values, other_params)
            theirs = _evaluate(other_step, values, other_params)
            for a, b in zip(ours, theirs, strict=True):
                scale = 1 + (np.abs(b).max() if b.size else 0.0)
                if not np.allclose(a, b, rtol=1e-12, atol=1e-12 * scale):
                    raise TypeError(
                        f"{who}: its step depends on {name!r} other than through "
                        f"parameters(): with the parameters of {variant} it gives {a.tolist()}, "
                        f"that law gives {b.tolist()} (a value read from self is compiled in)"
                    )
        checked.append(name)
    return tuple(checked)


__all__ = ["LawReport", "check_law"]
