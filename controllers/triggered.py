"""The Lyapunov-derivative-triggered k_z raise: the paper's suppression method 1, online.

The law watches the energy of the three oscillating subsystems of Eq. 10 -- lateral-roll
``(y, theta)``, longitudinal-pitch ``(x, psi)`` and vertical ``(z)`` -- through a Lyapunov
function ``V_s`` of each and its time derivative ``dV_s/dt`` *along the nonlinear model*
(:mod:`cabctl.model.lyapunov`). It raises k_z to ``k_high`` when it detects *growth* -- an
instability or a build-up that carries a subsystem's energy well past the cab's energy
scale -- and not mere motion: a stationary random response, however large, keeps its energy
within a bounded band, an exponential growth does not. While calm, k_z is ``k_low`` or, in
supervisor mode (``base=``), whatever the base law (e.g. skyhook) commands.

Detector, every control period ``T_c``:

1. ``V_s`` and ``dV_s/dt`` at the current state and applied damping;
2. averages over the window ``T_w`` (about one slow-mode period): ``<V_s>``,
   ``<dV_s/dt>``, each through two cascaded first-order filters of time constant
   ``T_w / 2`` (the ripple of a steady oscillation at 2 x its frequency is cut about 6x more
   than by one filter of ``T_w``, with the same lag);
3. growth rate of the *normalised* log-energy, ``g_s = <dV_s/dt> / (<V_s> + E_s)``
   [1/s], which is ``d/dt ln(1 + <V_s>/E_s)``. On an estimate (a law run on sensors)
   ``<dV_s/dt>`` is instead the rate of ``<V_s>`` itself, its change over the control
   step (``energy_rate``): the model's derivative at the estimate is not the rate at
   which the estimated energy moves, and its average is biased. ``E_s``, the
   subsystem's energy scale, is its energy when its motion alone strokes the
   most-levered mount by ``stroke_fraction`` of the free stroke to the end stop
   (:func:`energy_scales`): growth of motions far below that scale hardly moves
   ``ln(1 + V/E)``, so the start from rest and sensor-size motion do not count;
4. a one-sided CUSUM (Page test) per subsystem, ``S_s <- max(0, S_s + (min(g_s, g_max) -
   nu) T_c)`` with the drift ``nu`` (``drift_per_s``) and the rate cap ``g_max``
   (``max_rate_per_s``): ``S_s`` is how far the normalised log-energy has risen above its
   running minimum, less ``nu`` per second -- in nepers [-]. A bounded response's
   log-energy only wanders within its band; an exponential growth at a rate above ``nu``
   accumulates without bound. The cap makes a sudden jump (a bump, a pothole) count as at
   most ``g_max`` times its duration, so only growth sustained over several periods
   accumulates. ``S = max_s S_s`` over the watched subsystems (default roll and pitch:
   the vertical one is driven directly by every frame input, and no Floquet instability
   of the default cab is vertical; ``watch=`` adds it);
5. start-up: ``S_s`` is held at 0 for ``startup_s`` after t = 0 (the filters settle and a
   run that starts from rest builds up its response; growth after that still counts);
6. latch with hysteresis and hold: raise when ``S > alarm_level``; release when ``S <=
   release_level`` has held for ``hold_s``; never two switches within ``hold_s``.

k_high goes to all four mounts: on the cab layouts here every mount carries between 20 %
and 30 % of the damping of each subsystem (roll, pitch and heave), so none can be left out
(``studies/detector.py`` reports the shares).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import ClassVar

import casadi as ca
import numpy as np

from cabctl.cab.params import CabParams
from cabctl.core.errors import ParameterError
from cabctl.core.kinematics import point_jacobian
from cabctl.core.signals import DOF
from cabctl.core.validation import check_choice, check_number
from cabctl.linear.models import general_model
from cabctl.linear.modes import coupled_modes
from cabctl.model.lyapunov import LYAPUNOV_FUNCTIONS, SUBSYSTEMS, lyapunov_functions
from controllers.common import bounds
from controllers.protocol import ControlLaw, Step, describe, nested_step

#: Units and checks of the numeric fields of :class:`LyapunovTriggered`.
_CHECKS = {
    "k_low": ("N s/m", {"nonnegative": True}),
    "k_high": ("N s/m", {"nonnegative": True}),
    "window_s": ("s", {"positive": True}),
    "stroke_fraction": ("-", {"positive": True, "maximum": 1.0}),
    "drift_per_s": ("1/s", {"nonnegative": True}),
    "max_rate_per_s": ("1/s", {"positive": True}),
    "alarm_level": ("-", {"positive": True}),
    "release_level": ("-", {"nonnegative": True}),
    "startup_s": ("s", {"nonnegative": True}),
    "hold_s": ("s", {"nonnegative": True}),
}
_N = len(SUBSYSTEMS)
#: How the detector takes the rate of the averaged energy ``<dV_s/dt>``: ``"model"``, the
#: average of ``dV_s/dt`` along the model at the state read; ``"difference"``, the change
#: of ``<V_s>`` over the control step divided by it.
ENERGY_RATES = ("model", "difference")
#: The coordinate whose stroke sets each subsystem's energy scale (its slow mode's).
SCALE_COORDINATES = {"lateral_roll": "theta", "longitudinal_pitch": "psi", "vertical": "z"}
#: The subsystems the detector watches by default: roll and pitch, the ones a frame heave
#: modulates; the vertical one is driven directly by every frame input (module docstring).
WATCHED = ("lateral_roll", "longitudinal_pitch")
#: Prefix of the base law's state, parameter names in a supervisor's vectors.
BASE_PREFIX = "base_"


def energy_scales(params: CabParams, stroke_fraction: float, kind: str = "energy") -> np.ndarray:
    """Energy scale ``E_s`` of each subsystem (order of :data:`cabctl.model.lyapunov.SUBSYSTEMS`).

    ``E_s`` is the subsystem's Lyapunov function at the amplitude ``q_ref`` of its
    coordinate (:data:`SCALE_COORDINATES`: roll angle, pitch angle, heave) at which the
    most-levered mount strokes ``stroke_fraction`` times the smallest free stroke to an end
    stop: the mean of ``V`` at displacement ``q_ref`` and at velocity ``omega q_ref``
    (``omega^2 = K/M`` of that coordinate), i.e. ``1/2 K q_ref^2`` [J] for the energy
    function, ``(1 + omega^2) q_ref^2 / 2`` for the paper's.

    Parameters
    ----------
    cab : CabParams
        The cab.
    stroke_fraction : float
        Fraction of the free stroke [-].
    kind : str
        ``"energy"`` or ``"paper"`` (:mod:`cabctl.model.lyapunov`).
    """
    clearance = min(min(m.bump_stop.clearance, m.rebound_stop.clearance) for m in params.mounts)
    model = general_model(params)
    V = lyapunov_functions(params, kind)
    scales = []
    for i, name in enumerate(SUBSYSTEMS):
        j = DOF.index(SCALE_COORDINATES[name])
        unit = np.zeros(6)
        unit[j] = 1.0
        lever = max(
            abs(float(n @ point_jacobian(r) @ unit))
            for r, n in zip(params.positions, params.axes, strict=True)
        )
        q_ref = stroke_fraction * clearance / lever
        omega = np.sqrt(model.stiffness[j, j] / model.mass[j, j])
        x_q, x_v = np.zeros(12), np.zeros(12)
        x_q[j], x_v[6 + j] = q_ref, omega * q_ref
        scales.append(0.5 * (float(V(x_q)[i]) + float(V(x_v)[i])))
    return np.array(scales)


@dataclass(frozen=True)
class LyapunovTriggered(ControlLaw):
    """Raise ``k_z`` when a subsystem's normalised energy keeps growing (CUSUM detector).

    Parameters
    ----------
    base : ControlLaw or None
        Supervisor mode: while calm, the base law (e.g. ``SkyhookOnOff()``) commands k_z;
        None: ``k_low``. Its numeric parameters stay numeric (a sweep over them does not
        recompile); its own actuator is not used, the supervisor's is. A base that is
        itself a triggered law is rejected.
    k_low : float or None
        Damping while calm without a base [N s/m]; None: each mount's ``k_min``.
    k_high : float or None
        Damping while triggered [N s/m], all mounts; None: each mount's ``k_max``.
    window_s : float or None
        Averaging window ``T_w`` [s]; None: one period of the slowest roll/pitch mode
        (coupled modes of the general model at the calm damping, ``k_low`` or ``k_min``).
    stroke_fraction : float
        Sets the energy scale: the energy at which the subsystem's motion strokes a mount
        by this fraction of its free stroke to the end stop [-] (:func:`energy_scales`).
    drift_per_s : float
        CUSUM drift ``nu`` [1/s]: energy growth rate (of ``ln(1 + V/E)``) that is not
        accumulated.
    max_rate_per_s : float
        Cap ``g_max`` of the growth rate the CUSUM accumulates [1/s].
    alarm_level : float
        CUSUM level that raises k_z [-] (nepers of normalised energy).
    release_level : float
        CUSUM level at or below which the cab counts as calm [-]; at most ``alarm_level``.
    startup_s : float
        Time after t = 0 during which the CUSUM is held at 0 [s].
    hold_s : float or None
        Calm time before a release, and the least time between two switches [s]; None:
        two windows.
    lyapunov : str
        ``"energy"`` (default) or ``"paper"`` (Eq. 12), :mod:`cabctl.model.lyapunov`.
    watch : tuple of str
        The subsystems whose CUSUM raises k_z (:data:`cabctl.model.lyapunov.SUBSYSTEMS`); default
        :data:`WATCHED`.
    energy_rate : str or None
        ``<dV_s/dt>`` of the growth rate (:data:`ENERGY_RATES`): ``"model"``, ``dV_s/dt``
        along the model averaged like ``V_s``; ``"difference"``, the change of ``<V_s>``
        over the control step over its length [J/s]. The two are the same rate where the
        law reads the true state (in continuous time exactly, the averages being linear
        filters). None (default): ``"model"`` on the true state, ``"difference"`` on an
        estimate (:class:`controllers.protocol.Estimate`), where the model's derivative at
        the estimate leaves out the filter's corrections and is biased.

    Defaults were chosen by measurement (``studies/detector.py``; docs/results.md).

    Signals
    -------
    ``V_<subsystem>``, ``dV_dt_<subsystem>`` (along the model at the state read, whatever
    ``energy_rate``), ``growth_rate_<subsystem>`` (``g_s`` [1/s]),
    ``cusum_<subsystem>`` (``S_s`` [-]), ``growth_rate`` and ``cusum`` (``max g_s``
    and ``S`` over the watched subsystems), ``raised`` (0/1), then the base law's signals.
    """

    base: ControlLaw | None = None
    k_low: float | None = None
    k_high: float | None = None
    window_s: float | None = None
    stroke_fraction: float = 0.02
    drift_per_s: float = 0.2
    max_rate_per_s: float = 1.0
    alarm_level: float = 0.9
    release_level: float = 0.25
    startup_s: float = 3.0
    hold_s: float | None = None
    lyapunov: str = "energy"
    watch: tuple[str, ...] = WATCHED
    energy_rate: str | None = None

    own_state_sizes: ClassVar[dict[str, int]] = {
        "rate_stage_1": _N,  # <dV/dt>, first filter stage
        "rate_average": _N,  # <dV/dt>
        "energy_stage_1": _N,  # <V>, first filter stage
        "energy_average": _N,  # <V>
        "cusum": _N,  # S_s [-]
        "raised": 1,  # the latch, 0 or 1
        "time_calm": 1,  # how long S has been at or below the release level [s]
        "time_since_switch": 1,  # since the last switch (or t = 0) [s]
    }
    own_signal_names: ClassVar[tuple[str, ...]] = (
        *(f"V_{s}" for s in SUBSYSTEMS),
        *(f"dV_dt_{s}" for s in SUBSYSTEMS),
        *(f"growth_rate_{s}" for s in SUBSYSTEMS),
        *(f"cusum_{s}" for s in SUBSYSTEMS),
        "growth_rate",
        "cusum",
        "raised",
    )
    numeric_fields: ClassVar[tuple[str, ...]] = tuple(_CHECKS)
    #: The latch raises k_z at a CUSUM level: a decision that jumps.
    switching: ClassVar[bool] = True

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(
            self, "lyapunov", check_choice("lyapunov", self.lyapunov, LYAPUNOV_FUNCTIONS)
        )
        for name, (unit, kw) in _CHECKS.items():
            value = getattr(self, name)
            if value is not None:
                check_number(name, value, unit, **kw)
        watch = self.watch
        if isinstance(watch, str):
            watch = (watch,)
        if not isinstance(watch, tuple | list) or not watch:
            raise ParameterError(
                f"watch = {watch!r}: expected one or more of {', '.join(SUBSYSTEMS)}"
            )
        watch = tuple(check_choice("watch", w, SUBSYSTEMS) for w in watch)
        if len(set(watch)) != len(watch):
            raise ParameterError(f"watch = {watch!r}: a subsystem given twice")
        object.__setattr__(self, "watch", watch)
        if self.energy_rate is not None:
            object.__setattr__(
                self, "energy_rate", check_choice("energy_rate", self.energy_rate, ENERGY_RATES)
            )
        if self.release_level > self.alarm_level:
            raise ParameterError(
                f"release_level = {self.release_level:g} [-] exceeds alarm_level = "
                f"{self.alarm_level:g} [-]: the latch needs release <= alarm"
            )
        base = self.base
        if base is not None:
            if not isinstance(base, ControlLaw):
                raise ParameterError(
                    f"base = {base!r}: expected a control law (a controllers.ControlLaw, "
                    "e.g. SkyhookOnOff()) or None"
                )
            if isinstance(base, LyapunovTriggered):
                raise ParameterError(
                    f"base = {describe(base)}: a triggered law cannot supervise another "
                    "triggered law; give it the comfort law directly (base=SkyhookOnOff())"
                )
            if self.k_low is not None:
                raise ParameterError(
                    f"k_low = {self.k_low:g} [N s/m] with base = {describe(base)}: while calm "
                    "the base commands k_z; give one or the other"
                )
            clash = set(base.signal_names) & set(self.own_signal_names)
            if clash:
                raise ParameterError(
                    f"base = {describe(base)}: its signals {sorted(clash)} clash with the "
                    "triggered law's"
                )

    # ----------------------------------------------------------- composition with a base
    @property
    def state_sizes(self) -> dict[str, int]:  # type: ignore[override]
        sizes = dict(self.own_state_sizes)
        if self.base is not None:
            sizes.update({BASE_PREFIX + n: k for n, k in self.base.state_sizes.items()})
        return sizes

    @property
    def signal_names(self) -> tuple[str, ...]:  # type: ignore[override]
        base = () if self.base is None else tuple(self.base.signal_names)
        return (*self.own_signal_names, *base)

    @property
    def needs(self) -> tuple[str, ...] | None:  # type: ignore[override]
        """The state, its derivative and the time, and what the base reads (None if the
        base does not say)."""
        own = ("x", "xdot", "time")
        if self.base is None:
            return own
        base = self.base.needs
        return None if base is None else tuple(dict.fromkeys((*own, *base)))

    def nested_laws(self) -> dict[str, ControlLaw]:
        """``{"base": the base law}`` in supervisor mode (:func:`controllers.check_law`
        checks its numeric fields too)."""
        return {} if self.base is None else {"base": self.base}

    def structure_key(self) -> str:
        """The base enters by its own structure key: a base with other numbers (a sweep
        over ``k_sky``) compiles to the same code."""
        plain = dataclasses.replace(self, base=None) if self.base is not None else self
        key = ControlLaw.structure_key(plain)
        return key if self.base is None else f"{key}[base={self.base.structure_key()}]"

    @property
    def label(self) -> str:
        text = "Lyapunov-triggered" + (" (paper V)" if self.lyapunov == "paper" else "")
        return text if self.base is None else f"{text} over {self.base.label}"

    def initial_state(self, params: CabParams) -> dict:
        state = {n: np.zeros(k) if k > 1 else 0.0 for n, k in self.own_state_sizes.items()}
        if self.base is not None:
            base = self.base.initial_state(params)
            state.update({BASE_PREFIX + n: v for n, v in base.items()})
        return state

    # ------------------------------------------------------------------- parameters
    def window(self, params: CabParams) -> float:
        """The averaging window [s] for the cab."""
        if self.window_s is not None:
            return float(self.window_s)

        k_low = self.damping_levels(params)[0]
        ms = coupled_modes(params.with_damping(k_low))
        slowest = min(ms.by_motion(m).natural_frequency_hz for m in ("roll", "pitch"))
        return 1.0 / slowest

    def damping_levels(self, params: CabParams) -> tuple[np.ndarray, np.ndarray]:
        """``(k_low, k_high)`` per mount [N s/m] (``k_low``: the calm damping without a
        base; ``k_min`` in supervisor mode, for the default window)."""
        k_min, k_max = bounds(params)
        low = k_min if self.k_low is None else np.full(4, float(self.k_low))
        high = k_max if self.k_high is None else np.full(4, float(self.k_high))
        return low, high

    def parameters(self, params: CabParams) -> dict:
        """Damping levels per mount [N s/m], window [s], energy scales per subsystem [J],
        drift [1/s], CUSUM levels [-], start-up and hold times [s], then the base's
        parameters (``base_<name>``)."""
        low, high = self.damping_levels(params)
        window = self.window(params)
        out = {
            "k_low": low,
            "k_high": high,
            "window_s": window,
            "energy_scale": energy_scales(params, self.stroke_fraction, self.lyapunov),
            "drift_per_s": self.drift_per_s,
            "max_rate_per_s": self.max_rate_per_s,
            "alarm_level": self.alarm_level,
            "release_level": self.release_level,
            "startup_s": self.startup_s,
            "hold_s": 2 * window if self.hold_s is None else float(self.hold_s),
        }
        if self.base is not None:
            out.update({BASE_PREFIX + n: v for n, v in self.base.parameters(params).items()})
        return out

    # ------------------------------------------------------------------------ the step
    def rate_of(self, sensors) -> str:
        """The :data:`ENERGY_RATES` entry the step uses on ``sensors``: ``energy_rate``, or
        when None ``"difference"`` on an estimate and ``"model"`` on the true state."""
        if self.energy_rate is not None:
            return self.energy_rate
        return "difference" if sensors.estimated else "model"

    def symbolic_step(self, state, sensors, parameters, params, period) -> Step:
        p = parameters
        V_fun = lyapunov_functions(params, self.lyapunov)
        x_sym = ca.SX.sym("x", 12)
        gradient = ca.Function("dV_dx", [x_sym], [ca.jacobian(V_fun(x_sym), x_sym)])
        V = V_fun(sensors.x)
        dV_dt = gradient(sensors.x) @ sensors.xdot  # along the model, at the applied k_z
        # exact first-order step of time constant T_w / 2
        alpha = 1 - ca.exp(-2 * period / p["window_s"])

        def smooth(previous, value):
            return previous + alpha * (value - previous)

        rate_1 = smooth(state["rate_stage_1"], dV_dt)
        rate_avg = smooth(state["rate_average"], rate_1)
        energy_1 = smooth(state["energy_stage_1"], V)
        energy_avg = smooth(state["energy_average"], energy_1)
        if self.rate_of(sensors) == "model":
            rate = rate_avg
        else:
            rate = (energy_avg - state["energy_average"]) / period
        g = rate / (ca.fmax(energy_avg, 0) + p["energy_scale"])
        armed = sensors.time >= p["startup_s"] - 0.5 * period  # the step nearest startup_s
        increment = (ca.fmin(g, p["max_rate_per_s"]) - p["drift_per_s"]) * period
        cusum = ca.if_else(armed, ca.fmax(0, state["cusum"] + increment), ca.SX.zeros(_N))
        watched = [list(SUBSYSTEMS).index(w) for w in self.watch]
        S = ca.mmax(cusum[watched])
        raised = state["raised"]
        since = state["time_since_switch"] + period
        calm = ca.if_else(S <= p["release_level"], state["time_calm"] + period, 0)
        may_switch = since >= p["hold_s"]
        rise = ca.logic_and(ca.logic_and(raised < 0.5, S > p["alarm_level"]), may_switch)
        fall = ca.logic_and(ca.logic_and(raised > 0.5, calm >= p["hold_s"]), may_switch)
        switched = ca.logic_or(rise, fall)
        raised = ca.if_else(rise, 1, ca.if_else(fall, 0, raised))
        k_high = p["k_high"]
        next_state = {}
        if self.base is None:
            k_calm, base_signals = p["k_low"], {}
        else:
            k_calm, next_state, base_signals = nested_step(
                self.base, BASE_PREFIX, state, sensors, parameters, params, period
            )
        signals = {f"V_{s}": V[i] for i, s in enumerate(SUBSYSTEMS)}
        signals.update({f"dV_dt_{s}": dV_dt[i] for i, s in enumerate(SUBSYSTEMS)})
        signals.update({f"growth_rate_{s}": g[i] for i, s in enumerate(SUBSYSTEMS)})
        signals.update({f"cusum_{s}": cusum[i] for i, s in enumerate(SUBSYSTEMS)})
        signals.update(growth_rate=ca.mmax(g[watched]), cusum=S, raised=raised, **base_signals)
        next_state.update(
            rate_stage_1=rate_1,
            rate_average=rate_avg,
            energy_stage_1=energy_1,
            energy_average=energy_avg,
            cusum=cusum,
            raised=raised,
            time_calm=ca.if_else(switched, 0, calm),
            time_since_switch=ca.if_else(switched, 0, since),
        )
        return Step(
            k_command=k_calm + raised * (k_high - k_calm), state=next_state, signals=signals
        )


__all__ = ["ENERGY_RATES", "SCALE_COORDINATES", "WATCHED", "LyapunovTriggered", "energy_scales"]
