"""Law specs: every form parses to the law it names, writes back to a spec that parses to
the same law, and every mistake is one clear message naming the spec."""

from __future__ import annotations

import dataclasses
import textwrap

import pytest

from cabctl.core.errors import ParameterError
from controllers import (
    ADD,
    SHADD,
    ClippedLQ,
    Groundhook,
    H2Law,
    LyapunovBangBang,
    LyapunovTriggered,
    ModelPredictive,
    Passive,
    PassiveHard,
    PassiveSoft,
    PreviewLQ,
    SkyhookContinuous,
    SkyhookOnOff,
)
from controllers.protocol import DamperActuator
from controllers.spec import LAW_ALIASES, LAWS, describe, law_spec, parse_law

USER_LAW = '''
from dataclasses import dataclass
from typing import ClassVar

from controllers import ControlLaw, Step


@dataclass(frozen=True)
class RollRate(ControlLaw):
    """k_z = k_min + gain |omega_x|.

    Parameters
    ----------
    gain : float
        Damping per unit roll rate [N s/m per rad/s].
    """

    gain: float = 2e5
    numeric_fields: ClassVar = ("gain",)
    label = "roll rate"

    def parameters(self, params):
        return {"gain": self.gain, "k_min": params.damping_min}

    def symbolic_step(self, state, sensors, parameters, params, period):
        import casadi as ca

        k = parameters["k_min"] + parameters["gain"] * ca.fabs(sensors["omega_x"])
        return Step(k_command=k)
'''


@pytest.mark.parametrize(
    ("spec", "law"),
    [
        ("passive", Passive()),
        ("passive:k_z=2500", Passive(k_z=2500.0)),
        ("passive:k_z=4800/4800/2300/2300", Passive(k_z=(4800.0, 4800.0, 2300.0, 2300.0))),
        ("passive(k_z=2500)", Passive(k_z=2500.0)),
        ("Passive_Soft", PassiveSoft()),
        ("passive_hard", PassiveHard()),
        ("skyhook", SkyhookOnOff()),
        ("skyhook_on_off:k_sky=4000", SkyhookOnOff(k_sky=4000.0)),
        (
            "skyhook_on_off:actuator.time_constant_s=0.02",
            SkyhookOnOff(actuator=DamperActuator(time_constant_s=0.02)),
        ),
        ("skyhook_continuous:k_sky=2000,min_stroke_rate=0.001", SkyhookContinuous(2000.0, 0.001)),
        ("groundhook:on_off=true", Groundhook(on_off=True)),
        ("add:k_on=none", ADD()),
        ("sh_add:crossover_hz=2.5", SHADD(crossover_hz=2.5)),
        ("lyapunov_bang_bang", LyapunovBangBang()),
        ("triggered:base=skyhook_on_off", LyapunovTriggered(base=SkyhookOnOff())),
        (
            "triggered:base=skyhook_on_off(k_sky=3000),alarm_level=1.2",
            LyapunovTriggered(base=SkyhookOnOff(k_sky=3000.0), alarm_level=1.2),
        ),
        ("lyapunov_triggered:lyapunov=paper", LyapunovTriggered(lyapunov="paper")),
        ("triggered:watch=lateral_roll", LyapunovTriggered(watch=("lateral_roll",))),
    ],
)
def test_each_form_names_its_law_and_writes_back(spec, law):
    assert parse_law(spec) == law
    assert parse_law(law_spec(law)) == law


def test_every_law_of_the_package_has_a_name_and_round_trips_with_changed_fields():
    assert set(LAWS.values()) == {
        Passive, PassiveSoft, PassiveHard, SkyhookOnOff, SkyhookContinuous, Groundhook,
        ADD, SHADD, LyapunovBangBang, LyapunovTriggered, ClippedLQ, PreviewLQ, H2Law,
        ModelPredictive,
    }  # fmt: skip
    assert set(LAW_ALIASES.values()) <= set(LAWS)
    for name, cls in LAWS.items():
        assert parse_law(name) == cls()
        law = cls(actuator=DamperActuator(time_constant_s=0.01, rate_limit=5e4))
        assert parse_law(law_spec(law)) == law, name


def test_a_users_law_by_module_and_by_file(tmp_path, monkeypatch):
    (tmp_path / "my_laws.py").write_text(USER_LAW, encoding="utf-8")
    monkeypatch.syspath_prepend(str(tmp_path))
    by_module = parse_law("my_laws:RollRate(gain=3000)")
    assert by_module.gain == 3000.0 and type(by_module).__name__ == "RollRate"
    assert law_spec(by_module) == "my_laws:RollRate(gain=3000.0)"
    path = tmp_path / "my_laws.py"
    by_file = parse_law(f"{path}:RollRate")
    assert by_file.gain == 2e5
    again = parse_law(law_spec(dataclasses.replace(by_file, gain=10.0)))
    assert again.gain == 10.0 and law_spec(again).startswith(str(path))
    info = describe(type(by_file))
    assert [(f.name, f.unit, f.numeric) for f in info.fields] == [
        ("gain", "N s/m per rad/s", True),
        ("actuator.time_constant_s", "s", False),
        ("actuator.rate_limit", "N s/m/s", False),
    ]


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        ("skyhok", r"unknown law 'skyhok' \(did you mean 'skyhook'\?\); expected one of passive"),
        (
            "skyhook_on_off:k_skyy=3",
            r"SkyhookOnOff takes k_sky \[N s/m\], actuator.time_constant_s \[s\], "
            r"actuator.rate_limit \[N s/m/s\]; got k_skyy \(did you mean 'k_sky'",
        ),
        ("passive_soft:k_z=3", r"PassiveSoft takes no field; got k_z"),
        ("skyhook_on_off:k_sky", r"'k_sky' is not key=value"),
        ("passive:k_z=1/soft", r"mixes numbers and words"),
        ("triggered:base=skyhook(", r"a '\(' without its '\)'"),
        (
            "skyhook_on_off:actuator.lag=0.1",
            r"actuator: DamperActuator takes time_constant_s \[s\], .*; got lag",
        ),
        ("no_such_module_here:Law", r"cannot import 'no_such_module_here'"),
        ("cabctl.core.errors:ParameterError", r"has no control law 'ParameterError'"),
        ("/nowhere/laws.py:Law", r"no file '/nowhere/laws.py'"),
        ("mod:1Law", r"expected MODULE:Class"),
        ("  ", r"empty"),
    ],
)
def test_mistakes_are_one_clear_message(spec, message):
    with pytest.raises(ParameterError, match=message) as info:
        parse_law(spec)
    assert "\n" not in str(info.value)
    if spec.strip():
        assert str(info.value).startswith(f"law {spec!r}: ")


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        ("skyhook_on_off:k_sky=-3", r"k_sky\[front_left\] = -3.0 \[N s/m\]: must not be negative"),
        ("passive:k_z=1/2", r"k_z = \(1.0, 2.0\) \[N s/m\]: expected a number or one per mount"),
    ],
)
def test_values_a_law_takes_but_a_cab_refuses_are_caught_by_check_law(spec, message):
    """A law's numbers are checked against the cab they run on (its mount count, its
    damping range): check_law does it, before anything compiles."""
    from cabctl import CabParams
    from controllers import check_law

    law = parse_law(spec)
    with pytest.raises(ParameterError, match=message):
        check_law(law, CabParams.default())


def test_a_law_spec_is_a_string():
    with pytest.raises(TypeError, match="expected a string"):
        parse_law(SkyhookOnOff())


def test_every_field_of_every_law_is_described_with_its_unit():
    """The units come from the docstrings: every numeric field of the package's laws has
    one, and each law lists exactly the fields a spec may set."""
    for name, cls in LAWS.items():
        info = describe(cls, name)
        assert info.summary and info.label
        names = [f.name for f in info.fields]
        for field in cls.numeric_fields:
            (entry,) = [f for f in info.fields if f.name == field]
            assert entry.numeric and entry.unit, (name, field)
            assert entry.doc, (name, field)
        assert ("actuator.time_constant_s" in names) == cls.semi_active, name
    triggered = describe(LyapunovTriggered)
    units = {f.name: f.unit for f in triggered.fields}
    assert units["drift_per_s"] == "1/s" and units["k_high"] == "N s/m"
    assert units["window_s"] == "s" and units["alarm_level"] == "-"


def test_the_docstring_parser_reads_numpydoc_entries():
    from controllers.spec import _field_docs

    class Law:
        __doc__ = textwrap.dedent(
            """Summary.

            Parameters
            ----------
            a : float
                The first [m]. More text.
            b : tuple of float
                Per mount [N s/m]; None: the cab's.

            Notes
            -----
            c : not a field
                [kg]
            """
        )

    docs = _field_docs(Law)
    assert set(docs) == {"a", "b"}
    assert docs["a"] == "The first [m]. More text."


def test_law_spec_of_what_is_not_a_law_names_it():
    with pytest.raises(TypeError, match=r"law = 'skyhook': expected a control law"):
        law_spec("skyhook")
