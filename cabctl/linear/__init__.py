"""The linear cab: Eq. 10/11 and the general small-motion model as python-control systems,
and what is read off them.

:mod:`~cabctl.linear.models` (Eq. 10/11 of the paper, typos fixed, and the exact
small-motion model of any layout with the preload), :mod:`~cabctl.linear.modes` (coupled
modes), :mod:`~cabctl.linear.ratios` and :mod:`~cabctl.linear.adverse_map` (Table 1's
adverse frequency ratios), :mod:`~cabctl.linear.response` (frame-to-seat transmissibility,
Bode) and :mod:`~cabctl.linear.locus` (poles versus damping).
"""

from cabctl.linear.adverse_map import AdverseMap, adverse_map
from cabctl.linear.locus import DampingLocus, damping_locus
from cabctl.linear.models import (
    SecondOrderModel,
    eq10_model,
    general_model,
    general_state_space,
    geometric_stiffness,
    heave_invariant_frequency,
    natural_frequencies,
    second_order,
    state_space,
    subsystems,
)
from cabctl.linear.modes import Mode, ModeSet, coupled_modes, modal_frequencies
from cabctl.linear.ratios import AdverseRatios, ExcitationSource, adverse_ratios
from cabctl.linear.response import Transmissibility, transmissibility

__all__ = [
    "AdverseMap",
    "AdverseRatios",
    "DampingLocus",
    "ExcitationSource",
    "Mode",
    "ModeSet",
    "SecondOrderModel",
    "Transmissibility",
    "adverse_map",
    "adverse_ratios",
    "coupled_modes",
    "damping_locus",
    "eq10_model",
    "general_model",
    "general_state_space",
    "geometric_stiffness",
    "heave_invariant_frequency",
    "modal_frequencies",
    "natural_frequencies",
    "second_order",
    "state_space",
    "subsystems",
    "transmissibility",
]
