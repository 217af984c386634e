"""Names of the cab's signals, in one place: mounts, axes, coordinates, states, inputs,
sensors, outputs and the frame-motion patterns.

Every per-mount array in cabctl is in the order of :data:`MOUNT_NAMES`, every 6-vector of
coordinates in the order of :data:`DOF`, every state vector in the order of :data:`STATES`.
The linear models, the nonlinear model, the excitations, the responses and the control laws
import their names from here.
"""

from __future__ import annotations

#: Mount names, in the order of every per-mount array.
MOUNT_NAMES = ("front_left", "front_right", "rear_left", "rear_right")

#: Axes of the fixed and body frames (ISO 8855: X forward, Y left, Z up).
AXES = ("x", "y", "z")

#: Generalized coordinates: CG displacement [m] and roll, pitch, yaw [rad].
DOF = ("x", "y", "z", "theta", "psi", "phi")
#: Their rates (in the linear model omega_x = d theta/dt, omega_y = d psi/dt, ...).
RATES = ("v_x", "v_y", "v_z", "omega_x", "omega_y", "omega_z")
#: State names of the nonlinear and the linear models, in order.
STATES = (*DOF, *RATES)
#: Unit of each state.
STATE_UNIT = {
    **{d: ("m" if d in AXES else "rad") for d in DOF},
    **{r: ("m/s" if r.startswith("v_") else "rad/s") for r in RATES},
}
#: Plain-language name of each coordinate's motion.
MOTION = {
    "x": "longitudinal",
    "y": "lateral",
    "z": "heave",
    "theta": "roll",
    "psi": "pitch",
    "phi": "yaw",
}
#: Unit of each coordinate.
DOF_UNIT = {d: STATE_UNIT[d] for d in DOF}

#: Generalized-force inputs, one per coordinate: force at the CG [N], moment [N m].
FORCE_INPUTS = ("F_x", "F_y", "F_z", "M_x", "M_y", "M_z")


def frame_input_names(axes=AXES) -> tuple[list[str], list[str]]:
    """Names of the frame displacement and velocity inputs for the given axes.

    Mount by mount, axes in the order of :data:`AXES`: ``frame_z_front_left`` [m] and
    ``frame_vz_front_left`` [m/s].
    """
    disp = [f"frame_{a}_{m}" for m in MOUNT_NAMES for a in AXES if a in axes]
    vel = [f"frame_v{a}_{m}" for m in MOUNT_NAMES for a in AXES if a in axes]
    return disp, vel


#: The 24 frame-motion inputs of the nonlinear model: displacements, then velocities.
FRAME_INPUTS = tuple(name for names in frame_input_names() for name in names)

#: The per-mount sensor groups a control law reads (4 values each, :data:`MOUNT_NAMES`):
#: extension [m] and its rate [m/s] (positive: rebound), absolute vertical velocity [m/s]
#: and acceleration [m/s^2] of the cab attachment point, vertical velocity of the frame
#: point [m/s].
SENSORS = ("stroke", "stroke_rate", "mount_velocity", "mount_acceleration", "frame_velocity")
#: Unit of each sensor group.
SENSOR_UNIT = {
    "stroke": "m",
    "stroke_rate": "m/s",
    "mount_velocity": "m/s",
    "mount_acceleration": "m/s^2",
    "frame_velocity": "m/s",
}

#: Driver-seat acceleration outputs, body frame [m/s^2].
SEAT_OUTPUTS = tuple(f"seat_acceleration_{a}" for a in AXES)
#: Mount stroke outputs [m].
STROKE_OUTPUTS = tuple(f"stroke_{m}" for m in MOUNT_NAMES)

#: Sign of each mount (front_left, front_right, rear_left, rear_right) per pattern:
#: ``heave`` (+ + + +), ``torsion`` (+ - + -: left up, right down, the frame rolling under
#: the cab), ``bending`` (+ + - -: front up, rear down) and ``warp`` (+ - - +: the frame
#: twisting between the front and the rear mount pair).
MOUNT_PATTERNS = {
    "heave": (1.0, 1.0, 1.0, 1.0),
    "torsion": (1.0, -1.0, 1.0, -1.0),
    "bending": (1.0, 1.0, -1.0, -1.0),
    "warp": (1.0, -1.0, -1.0, 1.0),
}
#: Frame-motion patterns of the transmissibility: axis of motion and mount signs.
FRAME_PATTERNS = {
    "heave": ("z", MOUNT_PATTERNS["heave"]),
    "bending": ("z", MOUNT_PATTERNS["bending"]),
    "torsion": ("z", MOUNT_PATTERNS["torsion"]),
    "lateral": ("y", MOUNT_PATTERNS["heave"]),
    "longitudinal": ("x", MOUNT_PATTERNS["heave"]),
}

__all__ = [
    "AXES",
    "DOF",
    "DOF_UNIT",
    "FORCE_INPUTS",
    "FRAME_INPUTS",
    "FRAME_PATTERNS",
    "MOTION",
    "MOUNT_NAMES",
    "MOUNT_PATTERNS",
    "RATES",
    "SEAT_OUTPUTS",
    "SENSORS",
    "SENSOR_UNIT",
    "STATES",
    "STATE_UNIT",
    "STROKE_OUTPUTS",
    "frame_input_names",
]
