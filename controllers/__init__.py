"""Semi-active damper control laws for cabctl.

Every law follows one protocol (:mod:`controllers.protocol`); :func:`check_law` checks a law
against it. ``import controllers`` works on its own, before or after ``import cabctl``.
"""

from controllers.acceleration import ADD, SHADD
from controllers.bang_bang import LyapunovBangBang
from controllers.check import LawReport, check_law
from controllers.h2 import H2Law
from controllers.hooks import Groundhook, SkyhookContinuous, SkyhookOnOff
from controllers.optimal import ClippedLQ, PreviewLQ
from controllers.passive import Passive, PassiveHard, PassiveSoft
from controllers.predictive import ModelPredictive
from controllers.protocol import ControlLaw, DamperActuator, Sensors, Step
from controllers.spec import LAWS, law_spec, parse_law
from controllers.triggered import LyapunovTriggered

__all__ = [
    "ADD",
    "LAWS",
    "SHADD",
    "ClippedLQ",
    "ControlLaw",
    "DamperActuator",
    "Groundhook",
    "H2Law",
    "LawReport",
    "LyapunovBangBang",
    "LyapunovTriggered",
    "ModelPredictive",
    "Passive",
    "PassiveHard",
    "PassiveSoft",
    "PreviewLQ",
    "Sensors",
    "SkyhookContinuous",
    "SkyhookOnOff",
    "Step",
    "check_law",
    "law_spec",
    "parse_law",
]
