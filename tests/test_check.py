"""check_law, the protocol's conformance checker: it passes every law of the package (the
documentation's example law: ``tests/test_docs.py``) and names the law and the defect of
each kind of broken law, also when the engine meets it."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import casadi as ca
import numpy as np
import pytest

import controllers
from cabctl import CabParams, ParameterError, simulate
from cabctl.core.signals import MOUNT_NAMES
from controllers import ControlLaw, DamperActuator, Step, check_law

DEFAULT = CabParams.default()
ALL_LAWS = [
    controllers.Passive(),
    controllers.Passive(k_z=(1000.0, 2000.0, 3000.0, 4000.0)),
    controllers.PassiveSoft(),
    controllers.PassiveHard(),
    controllers.SkyhookOnOff(),
    controllers.SkyhookContinuous(),
    controllers.Groundhook(),
    controllers.Groundhook(on_off=True),
    controllers.ADD(),
    controllers.SHADD(),
    controllers.LyapunovBangBang(),
    controllers.LyapunovTriggered(),
    controllers.LyapunovTriggered(lyapunov="paper"),
    controllers.ModelPredictive(),
]


@pytest.mark.parametrize("law", ALL_LAWS, ids=lambda law: law.label)
def test_every_law_of_the_package_conforms(law):
    report = check_law(law, DEFAULT)
    assert report.structure_key == law.structure_key()
    assert report.signal_names == law.signal_names
    assert report.states.size == law.n_states
    # a numeric field is checked unless it is structural for this instance
    for name in law.numeric_fields:
        if name != "Q":  # None resolves to a P of another name: nothing to vary
            assert name in report.checked_fields, name


# ------------------------------------------------------------------------ broken laws
@dataclass(frozen=True)
class _Base(ControlLaw):
    """A correct law; the broken ones below each change one thing."""

    k_on: float = 4000.0
    numeric_fields: ClassVar[tuple[str, ...]] = ("k_on",)
    signal_names: ClassVar[tuple[str, ...]] = ("on",)

    def parameters(self, cab):
        return {"k_on": self.k_on}

    def symbolic_step(self, state, sensors, parameters, cab, period):
        on = sensors.mount_velocity[0] * sensors.stroke_rate[0] > 0
        k = ca.DM(cab.damping_min) + on * (parameters["k_on"] - ca.DM(cab.damping_min))
        return Step(k_command=k, signals={"on": on})


@dataclass(frozen=True)
class _ThreeMounts(_Base):
    def symbolic_step(self, state, sensors, parameters, cab, period):
        return Step(k_command=ca.DM.ones(3) * parameters["k_on"], signals={"on": 0})


@dataclass(frozen=True)
class _MissingSignal(_Base):
    signal_names: ClassVar[tuple[str, ...]] = ("on", "gain")


@dataclass(frozen=True)
class _WrongState(_Base):
    state_sizes: ClassVar[dict[str, int]] = {"filter": 2}

    def symbolic_step(self, state, sensors, parameters, cab, period):
        step = super().symbolic_step(state, sensors, parameters, cab, period)
        return Step(step.k_command, state={"filter": ca.DM.zeros(3)}, signals=step.signals)


@dataclass(frozen=True)
class _ReadsSelf(_Base):
    def symbolic_step(self, state, sensors, parameters, cab, period):
        return Step(k_command=ca.DM.ones(4) * self.k_on, signals={"on": 1})


@dataclass(frozen=True)
class _IgnoresField(_Base):
    k_off: float = 800.0
    numeric_fields: ClassVar[tuple[str, ...]] = ("k_on", "k_off")


@dataclass(frozen=True)
class _HiddenCopy(_Base):
    """Keeps a copy of k_on in an attribute that is not a field, and uses it."""

    def __post_init__(self):
        super().__post_init__()
        object.__setattr__(self, "_gain", 2.0 * self.k_on)

    def symbolic_step(self, state, sensors, parameters, cab, period):
        k = ca.DM.ones(4) * (parameters["k_on"] + 0 * self._gain) + self._gain * 1e-3
        return Step(k_command=k, signals={"on": 1})


@dataclass(frozen=True)
class _DividesByStrokeRate(_Base):
    def symbolic_step(self, state, sensors, parameters, cab, period):
        k = parameters["k_on"] * sensors.mount_velocity / sensors.stroke_rate
        return Step(k_command=k, signals={"on": 1})


class _Overshooting(DamperActuator):
    def advance(self, k, target, dt):
        return 2 * target - k  # jumps past its target


@dataclass(frozen=True)
class _BadActuator(_Base):
    actuator: DamperActuator = field(default_factory=_Overshooting)


@dataclass(frozen=True)
class _NegativePassive(_Base):
    semi_active: ClassVar[bool] = False

    def parameters(self, cab):
        return {"k_on": -self.k_on}

    def symbolic_step(self, state, sensors, parameters, cab, period):
        return Step(k_command=ca.DM.ones(4) * parameters["k_on"], signals={"on": 0})


@dataclass(frozen=True)
class _UnknownNumericField(_Base):
    numeric_fields: ClassVar[tuple[str, ...]] = ("k_on", "gain")


@dataclass(frozen=True)
class _ReturnsVector(_Base):
    def symbolic_step(self, state, sensors, parameters, cab, period):
        return Step(k_command=ca.DM.ones(4) * parameters["k_on"], signals=ca.DM([1.0]))


@dataclass(frozen=True)
class _ShapeChanges(_Base):
    """One structure whose parameter layout depends on a numeric value."""

    def parameters(self, cab):
        return {"k_on": self.k_on if self.k_on == 4000.0 else np.full(4, self.k_on)}


BROKEN = {
    "not a law": (object(), r"is not a control law: subclass controllers.ControlLaw"),
    "unknown numeric field": (
        _UnknownNumericField(),
        r"numeric_fields \['gain'\] are not fields of _UnknownNumericField",
    ),
    "command of 3 mounts": (_ThreeMounts(), r"k_command has shape \(3, 1\); expected one value"),
    "signals not declared": (
        _MissingSignal(),
        r"Step.signals does not match signal_names: missing \['gain'\]",
    ),
    "signals as a bare vector": (_ReturnsVector(), r"Step.signals must map each of signal_names"),
    "next state of the wrong size": (
        _WrongState(),
        r"Step.state\['filter'\]: shape \(3, 1\), expected \(2,\)",
    ),
    "reads a numeric field from self": (
        _ReadsSelf(),
        r"symbolic_step reads the numeric field 'k_on' from self: .* read parameters\['k_on'\]",
    ),
    "numeric field not in parameters()": (
        _IgnoresField(),
        r"the numeric field 'k_off' does not reach parameters\(\)",
    ),
    "a value kept outside the fields": (
        _HiddenCopy(),
        r"its step depends on 'k_on' other than through parameters\(\)",
    ),
    "non-finite command": (_DividesByStrokeRate(), r"k_command is not finite at sensors rest"),
    "actuator leaves the range": (
        _BadActuator(),
        r"k_z after the actuator .* leaves the damper range \[500\.0, 500\.0, 500\.0, 500\.0\]",
    ),
    "passive law with negative damping": (
        _NegativePassive(),
        r"a passive law commands negative damping",
    ),
    "layout that depends on a value": (_ShapeChanges(), r"one structure, one layout"),
}


@pytest.mark.parametrize("case", BROKEN, ids=list(BROKEN))
def test_broken_laws_are_caught_with_the_law_and_the_defect(case):
    law, match = BROKEN[case]
    with pytest.raises(TypeError, match=match) as info:
        check_law(law, DEFAULT)
    if isinstance(law, ControlLaw):
        assert type(law).__name__ in str(info.value)  # names the law


def test_a_law_that_is_not_frozen_cannot_be_defined():
    """ControlLaw is a frozen dataclass: Python itself refuses a mutable law."""
    with pytest.raises(TypeError, match="frozen"):

        @dataclass
        class Mutable(ControlLaw):
            k_on: float = 4000.0


@pytest.mark.slow
def test_the_engine_checks_a_new_structure_before_it_compiles():
    with pytest.raises(TypeError, match=r"_ReadsSelf\).symbolic_step reads the numeric field"):
        simulate(DEFAULT, None, _ReadsSelf(), t_end=0.1)
    with pytest.raises(TypeError, match=r"law = 'skyhook': expected a control law"):
        simulate(DEFAULT, None, "skyhook", t_end=0.1)
    assert check_law(_Base(), DEFAULT).checked_fields == ("k_on",)
    r = simulate(DEFAULT, None, _Base(), t_end=0.1)
    assert r.signals["on"].shape == r.t.shape


def test_sensors_by_name():
    sensors = controllers.Sensors.symbols()
    assert ca.is_equal(sensors["omega_x"], sensors.x[9])
    assert ca.is_equal(sensors.rate("v_z"), sensors.xdot[8])
    assert ca.is_equal(sensors["frame_vz_rear_right"], sensors.frame[23])
    assert sensors["stroke_rate"] is sensors.stroke_rate
    with pytest.raises(KeyError, match=r"sensors\['roll'\]: not a state"):
        sensors["roll"]
    assert len(MOUNT_NAMES) == sensors.stroke.numel()


def test_check_law_refuses_what_is_not_a_cab_by_name():
    with pytest.raises(TypeError, match=r"params = None: expected a CabParams"):
        check_law(controllers.SkyhookOnOff(), None)


def test_a_passive_law_of_values_that_are_not_numbers_is_refused_by_name():
    with pytest.raises(ParameterError, match=r"k_z = 'x' \[N s/m\]: expected a number"):
        check_law(controllers.Passive(k_z="x"), DEFAULT)
    assert controllers.Passive(k_z="x").label == "passive"
    assert controllers.Passive(k_z=(1000.0, 2000.0, 3000.0, 4000.0)).label == "passive 2500 N s/m"


def test_a_ragged_per_mount_value_is_refused_by_the_laws_own_check():
    with pytest.raises(ParameterError, match=r"k_sky = \[\[1, 2\], \[3\]\] \[N s/m\]: expected"):
        check_law(controllers.SkyhookOnOff(k_sky=[[1, 2], [3]]), DEFAULT)
    with pytest.raises(ParameterError, match=r"Q = \[\[1, 2\], \[3\]\]: expected a finite 12x12"):
        controllers.LyapunovBangBang(Q=[[1, 2], [3]])
    with pytest.raises(ParameterError, match=r"Q = 'x': expected a finite 12x12 matrix"):
        controllers.LyapunovBangBang(Q="x")


@pytest.mark.parametrize("law", [controllers.PassiveSoft, controllers.PassiveHard])
def test_the_ends_of_the_range_take_no_damping_of_their_own(law):
    """PassiveSoft and PassiveHard inherit Passive's k_z but apply k_min / k_max."""
    with pytest.raises(ParameterError, match=rf"k_z = 7000.0 \[N s/m\]: {law.__name__} applies"):
        law(k_z=7000.0)
    assert law().k_z is None
