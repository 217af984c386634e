"""The truck chassis as a python-control system: road heights in, frame motion at the cab
mounts out; its modes and its road-to-mount transmissibility.

The model is :func:`cabctl.excitation.chassis.chassis_matrices` (the excitation layer
drives the road through it); this module gives it named signals and the tools the cab's
linear model has (:mod:`cabctl.linear.modes`, Bode plots).

Signals
-------
Inputs ``road_<axle>_<side>`` [m]: the road height under each wheel side, axle by axle
(``road_front_left``, ``road_front_right``, ``road_rear1_left``, ...). Outputs, in the
layout of :class:`~cabctl.excitation.FrameMotion` and of the cab's frame inputs
(:func:`cabctl.core.signals.frame_input_names` along z): ``frame_z_<mount>`` [m], then
``frame_vz_<mount>`` [m/s], mounts in the order of :data:`~cabctl.core.signals.MOUNT_NAMES`.

The second-order model ``M q'' + D q' + K q = K_r r + D_r r'`` is written with the states
``x = (q, q' - M^-1 D_r r)``, so the road velocity needs no input of its own: the frame
velocity at the mounts has the direct feedthrough ``C M^-1 D_r`` (rigid tyres, or tyre
damping, pass the road velocity straight into the frame's springs and dampers).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cabctl.cab.truck import TruckParams
from cabctl.core.errors import ParameterError
from cabctl.core.plotting import new_figure
from cabctl.core.signals import MOUNT_NAMES
from cabctl.core.validation import check_number, check_patterns, check_points
from cabctl.excitation.chassis import (
    ChassisMatrices,
    chassis_matrices,
    chassis_response,
    check_truck,
)
from cabctl.linear.modes import ModeSet, second_order_modes

__all__ = [
    "ROAD_PATTERNS",
    "RoadTransmissibility",
    "chassis_modes",
    "chassis_state_space",
    "road_input_names",
    "road_transmissibility",
]

#: Road patterns of :func:`road_transmissibility`: the right track's height per the left's.
ROAD_PATTERNS = {"in_phase": 1.0, "antiphase": -1.0}


def _truck(truck) -> TruckParams:
    truck = check_truck(truck, "truck")
    if truck is None:
        raise ParameterError("truck = None: expected a TruckParams")
    return truck


def road_input_names(truck: TruckParams) -> list[str]:
    """The inputs of :func:`chassis_state_space`: ``road_<axle>_<side>`` [m]."""
    return [f"road_{w}" for w in _truck(truck).wheel_names]


def chassis_state_space(truck: TruckParams, params):
    """The truck's chassis as a ``control.StateSpace`` with named signals (module docstring).

    Parameters
    ----------
    truck : TruckParams
        The truck.
    params : CabParams
        The cab, whose mount frame points are the outputs.

    Returns
    -------
    control.StateSpace
        Inputs ``road_<wheel>`` [m]; outputs ``frame_z_<mount>`` [m] and
        ``frame_vz_<mount>`` [m/s]; states ``<coordinate>`` and ``<coordinate>_rate``.
    """
    import control  # loads with the first state space, as cabctl.linear.models does

    truck = _truck(truck)
    ch = chassis_matrices(truck, params)
    Minv = np.linalg.inv(ch.mass)
    E = Minv @ ch.road_damping
    A = ch.state_matrix()
    B = np.vstack([E, Minv @ (ch.road_stiffness - ch.damping @ E)])
    C = np.block(
        [[ch.mount_map, np.zeros_like(ch.mount_map)], [np.zeros_like(ch.mount_map), ch.mount_map]]
    )
    D = np.vstack([np.zeros((len(MOUNT_NAMES), len(ch.wheels))), ch.mount_map @ E])
    outputs = [f"frame_z_{m}" for m in MOUNT_NAMES] + [f"frame_vz_{m}" for m in MOUNT_NAMES]
    states = list(ch.coordinates) + [f"{c}_rate" for c in ch.coordinates]
    return control.ss(
        A,
        B,
        C,
        D,
        inputs=road_input_names(truck),
        outputs=outputs,
        states=states,
        name=f"chassis_{truck.name}",
    )


def _motion(chassis: ChassisMatrices, phi: np.ndarray, energy: np.ndarray) -> str:
    """Name of a chassis mode: the rigid motion, frame mode or axle holding the most energy;
    an axle's wheels moving together is its ``hop``, in antiphase its ``tramp``."""
    groups: dict[str, float] = {}
    members: dict[str, list[int]] = {}
    for i, name in enumerate(chassis.coordinates):
        if name.startswith("wheel_"):
            axle = name.removeprefix("wheel_").rsplit("_", 1)[0]
            key = f"axle:{axle}"
        elif name.startswith("mode_"):
            key = name.removeprefix("mode_")
        else:
            key = {"heave": "bounce"}.get(name, name)
        groups[key] = groups.get(key, 0.0) + float(energy[i])
        members.setdefault(key, []).append(i)
    key = max(groups, key=groups.get)
    if not key.startswith("axle:"):
        return key
    left, right = members[key]
    axle = key.removeprefix("axle:")
    return f"hop_{axle}" if (phi[left] * np.conj(phi[right])).real >= 0 else f"tramp_{axle}"


def chassis_modes(truck: TruckParams, params) -> ModeSet:
    """The chassis's coupled modes (:class:`~cabctl.linear.modes.ModeSet`).

    Each mode's ``dominant`` is the coordinate holding the largest share of its kinetic
    energy, its ``motion`` the group holding the most: ``bounce``, ``pitch``, ``roll`` of
    the sprung frame, a frame mode's name (``torsion``, ``bending``), or an axle's
    ``hop_<axle>`` (its wheels in phase) or ``tramp_<axle>`` (in antiphase).
    """
    truck = _truck(truck)
    ch = chassis_matrices(truck, params)
    return second_order_modes(
        ch.mass,
        ch.state_matrix(),
        ch.coordinates,
        lambda phi, energy: _motion(ch, phi, energy),
        f"chassis {truck.name}",
    )


@dataclass(frozen=True)
class RoadTransmissibility:
    """Frame height at the cab mounts per road height, the truck driven at one speed.

    Attributes
    ----------
    frequency_hz : ndarray
        Frequencies [Hz] (the road's spatial frequency times the speed).
    response : dict
        Per road pattern (:data:`ROAD_PATTERNS`), complex array of shape (4, n): frame height
        at each mount (:data:`~cabctl.core.signals.MOUNT_NAMES`) per left-track height [-].
    speed_m_s : float
        The speed [m/s].
    truck : str
        The truck's name.
    """

    frequency_hz: np.ndarray
    response: dict[str, np.ndarray]
    speed_m_s: float
    truck: str

    def peaks(self) -> dict[str, dict[str, dict[str, float]]]:
        """Per pattern and mount, the peak magnitude [-] and its frequency [Hz]."""
        out = {}
        for pattern, resp in self.response.items():
            out[pattern] = {}
            for mount, row in zip(MOUNT_NAMES, np.abs(resp), strict=True):
                i = int(np.argmax(row))
                out[pattern][mount] = {
                    "peak": float(row[i]),
                    "frequency_hz": float(self.frequency_hz[i]),
                }
        return out

    def to_dict(self) -> dict:
        """JSON-ready summary (the peaks)."""
        return {"truck": self.truck, "speed_m_s": self.speed_m_s, "peaks": self.peaks()}

    def plot(self):
        """Magnitude per road pattern, one line per mount.

        Returns
        -------
        matplotlib.figure.Figure
            One panel per pattern: ``|z_frame / h_road|`` [-] (log-log) against the
            frequency [Hz].
        """
        fig = new_figure(12.0, 4.8)
        axes = np.atleast_1d(fig.subplots(1, len(self.response), sharey=True))
        styles = ("-", "-", "--", "--")
        for ax, (pattern, resp) in zip(axes, self.response.items(), strict=True):
            for name, row, ls in zip(MOUNT_NAMES, np.abs(resp), styles, strict=True):
                ax.loglog(self.frequency_hz, row, ls=ls, label=name.replace("_", " "))
            ax.set_title(f"road tracks {pattern.replace('_', ' ')}")
            ax.set_xlabel("frequency [Hz]")
            ax.grid(True, which="both", alpha=0.3)
            ax.set_xmargin(0.0)
        axes[0].set_ylabel("|frame height / road height| [-]")
        axes[0].legend(fontsize=8)
        fig.suptitle(
            f"Road → cab-mount frame points, {self.truck} truck at {3.6 * self.speed_m_s:g} km/h"
        )
        return fig


def road_transmissibility(
    truck: TruckParams,
    params,
    speed_m_s: float = 60 / 3.6,
    patterns=tuple(ROAD_PATTERNS),
    f_min_hz: float = 0.2,
    f_max_hz: float = 30.0,
    n: int = 600,
) -> RoadTransmissibility:
    """Frame height at the cab mounts per road height for a sinusoidal road at a speed.

    The left track is ``h cos(2 pi n s)``, the right one the same (``in_phase``) or its
    negative (``antiphase``); each axle meets it its ``x`` behind the front axle, so the
    frequency ``f = v n`` reaches the axles with the phases ``2 pi f x / v``:
    ``T_i(f) = sum_wheels H_i,wheel(j 2 pi f) p_side exp(j 2 pi f x_wheel / v)``. The
    wheelbase filter shows as the dips where the axle spacing is a whole number of
    wavelengths (pitch cancelled) or an odd number of half wavelengths (heave cancelled).

    Parameters
    ----------
    truck : TruckParams
    params : CabParams
    speed_m_s : float
        Vehicle speed [m/s].
    patterns : str or sequence of str
        Names from :data:`ROAD_PATTERNS` (at least one).
    f_min_hz, f_max_hz : float
        Frequency range [Hz], log-spaced.
    n : int
        Number of frequencies [-], 1 .. :data:`~cabctl.core.validation.MAX_POINTS`.
    """
    truck = _truck(truck)
    v = check_number("speed_m_s", speed_m_s, "m/s", positive=True)
    f_min = check_number("f_min_hz", f_min_hz, "Hz", positive=True)
    f_max = check_number("f_max_hz", f_max_hz, "Hz", positive=True)
    if f_min >= f_max:
        raise ParameterError(f"f_min_hz = {f_min:g} [Hz] must be below f_max_hz = {f_max:g} [Hz]")
    n = check_points(n)
    patterns = check_patterns(patterns, ROAD_PATTERNS)
    freq = np.logspace(np.log10(f_min), np.log10(f_max), n)
    ch = chassis_matrices(truck, params)
    h = chassis_response(ch, freq)  # (n, 4, w)
    phase = np.exp(2j * np.pi * freq[:, None] * ch.wheel_x[None, :] / v)
    if len(truck.axles) == 1:
        phase = np.ones_like(phase)
    response = {}
    for pattern in patterns:
        sign = ROAD_PATTERNS[pattern]
        side = np.where(ch.wheel_side == 0, 1.0, sign)
        response[pattern] = np.einsum("fiw,fw->if", h, phase * side[None, :])
    return RoadTransmissibility(frequency_hz=freq, response=response, speed_m_s=v, truck=truck.name)
