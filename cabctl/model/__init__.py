"""The nonlinear cab: the CasADi 6-DOF model, its numpy twin, Lyapunov functions."""

from cabctl.core.lazy import lazy_exports

#: Public name -> the module that defines it (loaded on first use).
_EXPORTS = {
    "CabModel": "cabctl.model.nonlinear",
    "Equilibrium": "cabctl.model.nonlinear",
}
__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
