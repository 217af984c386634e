"""The nonlinear cab: the CasADi 6-DOF model, its numpy twin, Lyapunov functions."""

from cabctl.model.nonlinear import CabModel, Equilibrium

__all__ = ["CabModel", "Equilibrium"]
