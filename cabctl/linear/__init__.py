"""The linear cab: Eq. 10/11 and the general small-motion model as python-control systems."""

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

__all__ = [
    "SecondOrderModel",
    "eq10_model",
    "general_model",
    "general_state_space",
    "geometric_stiffness",
    "heave_invariant_frequency",
    "natural_frequencies",
    "second_order",
    "state_space",
    "subsystems",
]
