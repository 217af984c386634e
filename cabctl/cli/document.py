"""The JSON document of a command (stdout with ``--json``, and the ``.json`` files)."""

from __future__ import annotations

import json

import numpy as np

from cabctl.core.errors import SimulationError

__all__ = ["dumps"]


def _json_default(obj):
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, complex):
        return [obj.real, obj.imag]
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def dumps(doc) -> str:
    """``doc`` as indented JSON: arrays as lists, complex numbers as ``[re, im]``.

    Raises
    ------
    SimulationError
        ``doc`` holds a NaN or an infinity (JSON has neither).
    """
    try:
        return json.dumps(doc, indent=2, default=_json_default, allow_nan=False)
    except ValueError as exc:  # NaN or infinity: JSON has neither
        raise SimulationError(
            f"the result holds a number that is not finite ({exc}); the input is likely "
            "outside what the model can represent"
        ) from None
