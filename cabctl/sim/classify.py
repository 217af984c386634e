"""The oscillation types of a cab's motion: :func:`classify` a simulation, measured channels
or arrays, each degree of freedom's carrier placed against the cab's coupled modes.

The analysis and the verdicts are :mod:`cabctl.core.oscillation`'s; this module picks the
channels (a simulation's six coordinates by default), their units and the cab's modes.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from cabctl.cab.params import CabParams
from cabctl.core.channels import MeasuredChannels, read_channels
from cabctl.core.errors import ParameterError
from cabctl.core.oscillation import Classification, OscillationThresholds, classify_channels
from cabctl.core.signals import DOF, STATE_UNIT
from cabctl.linear.modes import coupled_modes
from cabctl.sim.result import SimulationResult

__all__ = ["classify", "mode_frequencies"]


def mode_frequencies(params: CabParams) -> dict[str, float]:
    """The cab's coupled modes (general linear model) as motion -> natural frequency [Hz];
    a motion named twice gets ``_2`` on its second mode."""
    modes: dict[str, float] = {}
    for mode in coupled_modes(params):
        name, k = mode.motion, 2
        while name in modes:
            name, k = f"{mode.motion}_{k}", k + 1
        modes[name] = mode.natural_frequency_hz
    return modes


def _window(t: np.ndarray, values: dict, start_s, end_s) -> tuple[np.ndarray, dict]:
    start = float(t[0]) if start_s is None else float(start_s)
    end = float(t[-1]) if end_s is None else float(end_s)
    if not t[0] <= start < end <= t[-1] + 1e-12:
        raise ParameterError(
            f"window start_s = {start!r} .. end_s = {end!r} [s]: must lie within the record "
            f"{float(t[0])!r} .. {float(t[-1])!r} s, start before end"
        )
    keep = (t >= start - 1e-12) & (t <= end + 1e-12)
    return t[keep], {k: np.asarray(v, float)[keep] for k, v in values.items()}


def classify(
    source,
    t=None,
    *,
    channels=None,
    units: Mapping[str, str] | None = None,
    params: CabParams | None = None,
    thresholds: OscillationThresholds | None = None,
    start_s: float | None = None,
    end_s: float | None = None,
) -> Classification:
    """The oscillation type of each channel of a time history.

    Parameters
    ----------
    source : SimulationResult, MeasuredChannels, mapping or path
        A run of :func:`cabctl.simulate` (its states and outputs by name), channels read by
        :func:`cabctl.core.channels.read_channels`, a CSV file in that format, or a mapping
        channel name -> 1-D array at times ``t``.
    t : array_like, optional
        Times [s] of a mapping's arrays (only with a mapping).
    channels : sequence of str, optional
        The channels to analyse. Default: the six coordinates ``x, y, z`` [m] and
        ``theta, psi, phi`` [rad] when the source has them all, else every channel.
    units : mapping, optional
        Channel -> unit of a mapping's arrays (default cabctl's unit for the name, or ``-``).
    params : CabParams, optional
        The cab whose coupled modes the carriers are placed against (default: a
        simulation's own cab; none for other sources).
    thresholds : OscillationThresholds, optional
        The verdict's thresholds.
    start_s, end_s : float, optional
        The part of the record analysed [s] (default all of it): skip a run's start-up.

    Returns
    -------
    Classification
        Channel -> :class:`cabctl.core.oscillation.OscillationVerdict`, ``.plot()``,
        ``.to_dict()``.
    """
    if isinstance(source, str | Path):
        source = read_channels(source)
    if isinstance(source, SimulationResult):
        if t is not None:
            raise ParameterError("t: give times only with a mapping of arrays, not a simulation")
        times = source.t
        available = {**source.columns()}
        available.pop("t")
        unit_of = {name: STATE_UNIT.get(name, "-") for name in available}
        params = source.params if params is None else params
        label = f"simulation ({source.info.get('controller', 'passive')})"
    elif isinstance(source, MeasuredChannels):
        if t is not None:
            raise ParameterError("t: the channel file has its own time column")
        times, available, unit_of, label = source.t, source.values, source.units, source.source
    elif isinstance(source, Mapping):
        if t is None:
            raise ParameterError("t: give the times [s] of the arrays")
        times, available, label = np.asarray(t, float), dict(source), "channels"
        unit_of = {name: STATE_UNIT.get(name, "-") for name in available}
        unit_of.update(units or {})
    else:
        raise TypeError(
            f"source: expected a SimulationResult, MeasuredChannels, a mapping or a path, got "
            f"{type(source).__name__}"
        )
    if channels is None:
        names = list(DOF) if all(d in available for d in DOF) else list(available)
    else:
        names = list(channels)
        unknown = [n for n in names if n not in available]
        if unknown:
            raise ParameterError(
                f"channels {unknown}: not in the record; it has {', '.join(available)}"
            )
    times, chosen = _window(times, {n: available[n] for n in names}, start_s, end_s)
    modes = mode_frequencies(params) if params is not None else {}
    return classify_channels(
        times, chosen, {n: unit_of.get(n, "-") for n in names}, thresholds, modes, label
    )
