"""The linear cab: Eq. 10/11 and the general small-motion model as python-control systems,
and what is read off them.

:mod:`~cabctl.linear.models` (Eq. 10/11 of the paper, typos fixed, and the exact
small-motion model of any layout with the preload), :mod:`~cabctl.linear.modes` (coupled
modes), :mod:`~cabctl.linear.ratios` and :mod:`~cabctl.linear.adverse_map` (Table 1's
adverse frequency ratios), :mod:`~cabctl.linear.response` (frame-to-seat transmissibility,
Bode), :mod:`~cabctl.linear.locus` (poles versus damping) and :mod:`~cabctl.linear.chassis`
(the truck chassis: road to the frame under the cab).
"""

from cabctl.core.lazy import lazy_exports

#: Public name -> the module that defines it (loaded on first use).
_EXPORTS = {
    "AdverseMap": "cabctl.linear.adverse_map",
    "AdverseRatios": "cabctl.linear.ratios",
    "DampingLocus": "cabctl.linear.locus",
    "ExcitationSource": "cabctl.linear.ratios",
    "Mode": "cabctl.linear.modes",
    "RoadTransmissibility": "cabctl.linear.chassis",
    "chassis_modes": "cabctl.linear.chassis",
    "chassis_sources": "cabctl.linear.ratios",
    "chassis_state_space": "cabctl.linear.chassis",
    "road_transmissibility": "cabctl.linear.chassis",
    "ModeSet": "cabctl.linear.modes",
    "SecondOrderModel": "cabctl.linear.models",
    "Transmissibility": "cabctl.linear.response",
    "adverse_map": "cabctl.linear.adverse_map",
    "adverse_ratios": "cabctl.linear.ratios",
    "coupled_modes": "cabctl.linear.modes",
    "damping_locus": "cabctl.linear.locus",
    "eq10_model": "cabctl.linear.models",
    "general_model": "cabctl.linear.models",
    "general_state_space": "cabctl.linear.models",
    "geometric_stiffness": "cabctl.linear.models",
    "heave_invariant_frequency": "cabctl.linear.models",
    "modal_frequencies": "cabctl.linear.modes",
    "natural_frequencies": "cabctl.linear.models",
    "second_order": "cabctl.linear.models",
    "state_space": "cabctl.linear.models",
    "subsystems": "cabctl.linear.models",
    "transmissibility": "cabctl.linear.response",
}
__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
