"""Shared test cabs."""

from __future__ import annotations

import dataclasses
import math

from cabctl import CabParams, CubicSpring, LinearSpring, Mount


def with_clearance(mount: Mount, clearance: float) -> Mount:
    """``mount`` with both end stops' clearance set to ``clearance`` [m]."""
    return dataclasses.replace(
        mount,
        bump_stop=dataclasses.replace(mount.bump_stop, clearance=clearance),
        rebound_stop=dataclasses.replace(mount.rebound_stop, clearance=clearance),
    )


def mixed_cab() -> CabParams:
    """The default cab with a product of inertia and linear/cubic springs of unequal
    stiffness: asymmetric in every way the general model must handle."""
    base = CabParams.default()
    springs = [LinearSpring(25e3), CubicSpring(23e3, 4e7), LinearSpring(16e3), LinearSpring(18e3)]
    return dataclasses.replace(
        base,
        inertia=((1490.0, 0.0, -90.0), (0.0, 1273.0, 0.0), (-90.0, 0.0, 1476.4)),
        mounts=tuple(
            dataclasses.replace(m, spring=s) for m, s in zip(base.mounts, springs, strict=True)
        ),
        name="mixed",
    )


def lam_hz(l1=3.0, l2=3.0, l3=0.7, l4=1.0, l5=1.5, l6=3.3) -> dict[str, float]:
    """Natural frequencies ``lambda1 .. lambda6`` [rad/s] from values in [Hz]; the defaults
    (lambda4 1 Hz, lambda5 1.5 Hz) are the hand-picked case of the ratio tests."""
    return {f"lambda{i + 1}": 2.0 * math.pi * f for i, f in enumerate((l1, l2, l3, l4, l5, l6))}
