"""Floquet stability of the cab under periodic frame motion.

The cab driven by a steady sine with fixed dampers has a periodic steady response
(:mod:`cabctl.floquet.cab_period_map`). Its Floquet multipliers
(:mod:`cabctl.floquet.orbits`) say whether that response is stable, and if not, how fast a
disturbance grows (``ln|mu|_max / T``) and in which motion: a principal parametric roll is a
roll-dominated multiplier leaving through -1 (the cab rolling at half the excitation
frequency), a roll that grows in step with the forcing one leaving through +1 (the default
cab's, under heave into its stops).

Where several periodic responses coexist (a resonance bent over by the progressive
stops: between its folds, a large and a small orbit and an unstable one between them),
Newton's method finds the one nearest its guess. :func:`stability` therefore starts it
from the response the cab settles to from rest -- the one a rig started at rest finds --
unless given ``x_guess``:

1. settle: step the period map from rest for as many periods as the slowest mode of the
   linear cab at this damping needs to decay by 1e-3, ending sooner once the measured
   transient has (:func:`~cabctl.floquet.cab_period_map.settle`);
2. Newton's method with a backtracking line search from there
   (:func:`~cabctl.floquet.orbits.shoot`): a step into a region where the map is not
   finite, or one that does not lower the residual, is shortened, never taken;
3. where it does not converge, :data:`RECURRENCE_PERIODS` more periods: their stroboscopic
   samples are the evidence of what the response is (periodic, subharmonic, quasi-periodic
   or irregular; :func:`~cabctl.floquet.verdict.recurrence`), and Newton's method starts
   once more from the last of them;
4. where that fails too, no verdict: a :class:`~cabctl.core.errors.NoVerdictError` whose
   ``reason`` (:class:`~cabctl.floquet.verdict.NoVerdict`) names why, with the evidence or
   the final residual.

A chart (:mod:`cabctl.floquet.cab_chart`) then tries natural-parameter continuation from
a neighbouring point whose orbit was found (:func:`stability_by_continuation`).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from cabctl.cab.params import CabParams
from cabctl.core.errors import NoVerdictError, ParameterError
from cabctl.core.signals import DOF, STATES
from cabctl.core.validation import check_number
from cabctl.excitation import Excitation, Sine
from cabctl.floquet.cab_period_map import (
    compiled_period_map,
    compiled_state_map,
    forcing_parameters,
    settle_requests,
    settling_periods,
    strobe_requests,
)
from cabctl.floquet.closed_loop import (
    AD,
    LYAPUNOV,
    LYAPUNOV_PERIODS,
    PERTURBATION,
    LyapunovEstimate,
    closed_loop_map,
    lyapunov_exponent,
    lyapunov_multiplier,
    periodic_frequency,
    resolve_method,
    settled,
    shoot_orbit,
)
from cabctl.floquet.orbits import MAX_ITERATIONS, PeriodicOrbit, answered, shoot_requests
from cabctl.floquet.verdict import (
    DIVERGED,
    NOT_PERIODIC,
    SEARCH_FAILED,
    SUBHARMONIC,
    NoVerdict,
    Recurrence,
    recurrence,
)
from cabctl.linear.modes import motion_name
from cabctl.sim.engine import as_law
from cabctl.sim.settings import RunSettings
from controllers.protocol import describe

__all__ = [
    "AD_CHECK_RELATIVE",
    "AD_CHECK_TOLERANCE_PER_S",
    "CONTINUATION_ITERATIONS",
    "MAX_SETTLE_PERIODS",
    "ORBIT_SECONDS",
    "RECURRENCE_PERIODS",
    "SETTLE_STEP_S",
    "ClosedLoopStability",
    "OrbitSearch",
    "Stability",
    "check_periodic",
    "closed_loop_stability",
    "critical_motion",
    "resolve_damping",
    "stability",
    "stability_by_continuation",
    "vector_motion",
]

#: Wall-clock time of one stability verdict [s]: the settled start, the periodic orbit and
#: its Floquet multipliers, 0.05-0.13 s (median 0.07) for the default cab on heave sines of
#: 24-36 mm at 1.0-1.4 Hz on a loaded two-core machine; for sizing work before it starts
#: (:class:`cabctl.core.work.WorkPlan`).
ORBIT_SECONDS = 0.07
#: Most forcing periods a settling may be asked for [-]: 10 000 periods of a 1 Hz sine
#: take about 15 s here (1000 took 1.4 s), a 0.1 Hz one ten times longer.
MAX_SETTLE_PERIODS = 10_000


@dataclass(frozen=True, eq=False)
class Stability:
    """The Floquet verdict on the cab's periodic response.

    Attributes
    ----------
    orbit : PeriodicOrbit
        The periodic orbit (state at phase zero, monodromy, multipliers).
    damping : ndarray
        The fixed k_z of each mount [N s/m].
    excitation : Sine
        The forcing.
    motion : str
        The motion the critical multiplier's eigenvector lies in (``"roll"``, ``"heave"``,
        ...; :func:`cabctl.linear.modes.motion_name`).
    settle_periods : int
        Forcing periods the cab settled for from rest before the search that found the
        orbit [-] (0: none).
    found_by : str
        How the orbit was found: ``"settled N periods from rest"``, ``"Newton's method from
        the guess"``, ``"continued from F Hz, A mm ..."``.
    """

    orbit: PeriodicOrbit
    damping: np.ndarray
    excitation: Sine
    motion: str
    settle_periods: int = 0
    found_by: str = ""

    @property
    def multipliers(self) -> np.ndarray:
        """Floquet multipliers, largest modulus first."""
        return self.orbit.multipliers

    @property
    def max_multiplier(self) -> float:
        """``|mu|_max`` [-]."""
        return self.orbit.max_multiplier

    @property
    def growth_rate_per_s(self) -> float:
        """``ln|mu|_max / T`` [1/s]: positive, a disturbance grows."""
        return self.orbit.growth_rate_per_s

    @property
    def period_s(self) -> float:
        """The forcing period ``T`` [s]."""
        return self.orbit.period

    @property
    def stable(self) -> bool:
        """Whether the periodic response is stable."""
        return self.orbit.stable

    @property
    def kind(self) -> str:
        """How the critical multiplier sits: period doubling, fold or complex pair."""
        return self.orbit.kind

    def to_dict(self) -> dict:
        """JSON-ready summary."""
        return {
            "excitation": self.excitation.describe(),
            **self._verdict_dict(),
            "orbit_residual": self.orbit.residual,
            "settle_periods": self.settle_periods,
            "found_by": self.found_by,
        }

    def _verdict_dict(self) -> dict:
        """The verdict's entries of :meth:`to_dict`, open or closed loop."""
        return {
            "damping_n_s_m": self.damping.tolist(),
            "period_s": self.period_s,
            "max_multiplier": self.max_multiplier,
            "growth_rate_per_s": self.growth_rate_per_s,
            "stable": self.stable,
            "critical_motion": self.motion,
            "critical_kind": self.kind,
            "multipliers": [[float(m.real), float(m.imag)] for m in self.multipliers],
        }

    def plot(self, ax=None):
        """The Floquet multipliers in the complex plane with the unit circle."""
        fig, ax = _axes(ax)
        circle = np.linspace(0.0, 2 * np.pi, 361)
        ax.plot(np.cos(circle), np.sin(circle), color="0.5", lw=0.8)
        mu = np.asarray(self.multipliers)
        ax.plot(mu.real, mu.imag, "x", color="C3" if not self.stable else "C0")
        ax.set_aspect("equal")
        ax.set_xlabel("Re μ [-]")
        ax.set_ylabel("Im μ [-]")
        ax.set_title(
            f"{sine_title(self.excitation)}\n|μ|max {self.max_multiplier:.4g}, "
            f"{self.growth_rate_per_s:+.3g} 1/s ({'stable' if self.stable else 'unstable'})",
            fontsize=10,
        )
        return fig


def sine_title(sine: Sine) -> str:
    """A figure title's words for the sine ``sine``: its pattern, axis, amplitude [mm] and
    frequency [Hz]."""
    return (
        f"frame {sine.pattern} ({sine.axis}), {1e3 * sine.amplitude_m:.3g} mm at "
        f"{sine.frequency_hz:.4g} Hz"
    )


def _axes(ax):
    """``(figure, axes)``: ``ax``'s, or a new figure's."""
    if ax is not None:
        return ax.figure, ax
    from cabctl.core.plotting import new_figure  # lazily: matplotlib, 0.1 s

    fig = new_figure(6.0, 5.0)
    return fig, fig.subplots()


@dataclass(frozen=True, eq=False)
class ClosedLoopStability(Stability):
    """The verdict on the cab's response in closed loop under a control law
    (:func:`stability` with ``law``; :mod:`cabctl.floquet.closed_loop`).

    With ``method == "ad"``, :attr:`orbit` is the closed loop's periodic orbit, its state
    :attr:`state_names` (the cab, the applied ``k_z`` [N s/m], the law's state) and its
    multipliers all of the closed loop's; with ``"lyapunov"`` there is no orbit
    (:attr:`orbit` None), :attr:`lyapunov` holds the measured exponent, and
    :attr:`multipliers` is the one multiplier it stands for, ``exp(lambda T)`` (negative for
    a disturbance that flips sign every period).

    Attributes
    ----------
    law : str
        The law (``label (ClassName)``).
    method : str
        ``"ad"`` (Floquet multipliers by automatic differentiation) or ``"lyapunov"``
        (the largest Lyapunov exponent of a perturbed pair of runs).
    requested_frequency_hz : float
        The frequency asked for [Hz]; :attr:`excitation` is the sine analysed, at the
        nearest frequency whose period is :attr:`control_steps` control periods.
    control_period_s : float
        The control period [s].
    control_steps : int
        Control steps per forcing period [-].
    state_names : tuple of str
        The map's state (``method == "ad"``).
    lyapunov : LyapunovEstimate or None
        The Lyapunov measurement (``method == "lyapunov"``).
    """

    law: str = ""
    method: str = AD
    requested_frequency_hz: float = math.nan
    control_period_s: float = math.nan
    control_steps: int = 0
    state_names: tuple = ()
    lyapunov: LyapunovEstimate | None = None

    @property
    def multipliers(self) -> np.ndarray:
        """Floquet multipliers, largest modulus first (Lyapunov: the one estimated)."""
        if self.orbit is not None:
            return self.orbit.multipliers
        return np.array([lyapunov_multiplier(self.lyapunov, self.period_s)])

    @property
    def max_multiplier(self) -> float:
        """``|mu|_max`` [-] (Lyapunov: ``exp(lambda T)``)."""
        return float(np.abs(self.multipliers[0]))

    @property
    def growth_rate_per_s(self) -> float:
        """``ln|mu|_max / T`` [1/s], or the Lyapunov exponent [1/s]."""
        if self.orbit is not None:
            return self.orbit.growth_rate_per_s
        return self.lyapunov.exponent_per_s

    @property
    def period_s(self) -> float:
        """The forcing period analysed, ``control_steps * control_period_s`` [s]."""
        return self.control_steps * self.control_period_s

    @property
    def stable(self) -> bool:
        """Whether a disturbance decays (growth rate below zero)."""
        return self.growth_rate_per_s < 0

    @property
    def kind(self) -> str:
        """How the critical multiplier sits (Lyapunov: how the disturbance repeats)."""
        return self.orbit.kind if self.orbit is not None else self.lyapunov.kind

    def to_dict(self) -> dict:
        """JSON-ready summary."""
        out = {
            "law": self.law,
            "method": self.method,
            "excitation": self.excitation.describe(),
            "requested_frequency_hz": self.requested_frequency_hz,
            "frequency_hz": self.excitation.frequency_hz,
            "control_period_s": self.control_period_s,
            "control_steps": self.control_steps,
            **self._verdict_dict(),
            "settle_periods": self.settle_periods,
            "found_by": self.found_by,
        }
        if self.orbit is not None:
            out["orbit_residual"] = self.orbit.residual
            out["state_names"] = list(self.state_names)
        else:
            out["growth_rate_convergence_per_s"] = self.lyapunov.convergence_per_s
        return out

    def plot(self, ax=None):
        """The multipliers (``"ad"``), or the disturbance's growth each period of the
        Lyapunov pair (``"lyapunov"``) with the fitted exponent."""
        if self.orbit is not None:
            return super().plot(ax)
        fig, ax = _axes(ax)
        g = self.lyapunov.growths
        t = (np.arange(g.size) + 1) * self.period_s
        ax.plot(t, g / self.period_s, ".", label="ln(|d_k| / d_0) / T, each period")
        ax.axhline(self.growth_rate_per_s, color="C3", label="Lyapunov exponent")
        ax.axhline(0.0, color="0.5", lw=0.8)
        ax.set_xlabel("time after settling [s]")
        ax.set_ylabel("growth rate [1/s]")
        ax.set_title(f"{self.law}\n{sine_title(self.excitation)}", fontsize=10)
        ax.legend()
        return fig


def check_periodic(excitation) -> Sine:
    """``excitation`` if it is a steady sine, else a ParameterError saying why."""
    if isinstance(excitation, Sine):
        return excitation
    kind = getattr(excitation, "kind", type(excitation).__name__)
    if isinstance(excitation, Excitation):
        raise ParameterError(
            f"excitation = {kind!r}: Floquet analysis needs a periodic excitation, a steady "
            "sine; a road, a bump or a sweep has no period (simulate it instead)"
        )
    raise ParameterError(f"excitation = {excitation!r}: expected a cabctl.excitation.Sine")


def resolve_damping(params: CabParams, damping) -> np.ndarray:
    """The fixed k_z of each mount [N s/m]: ``None`` the cab's passive dampers, ``"soft"``
    / ``"hard"`` the ends of the semi-active range, one number or four."""
    if damping is None:
        return np.array(params.damping)
    if isinstance(damping, str):
        if damping not in ("soft", "hard"):
            raise ParameterError(
                f"damping = {damping!r}: expected 'soft', 'hard', a number or 4 numbers [N s/m]"
            )
        return np.array(params.damping_min if damping == "soft" else params.damping_max)
    return np.array(params.with_damping(damping).damping)


def stability(
    params: CabParams,
    excitation: Sine,
    damping=None,
    *,
    x_guess=None,
    settle_periods: int | None = None,
    bump_stops: bool = True,
    parametric: bool = False,
    law=None,
    method: str = "auto",
    settings: RunSettings | None = None,
    perturbation: float = PERTURBATION,
    lyapunov_periods: int = LYAPUNOV_PERIODS,
) -> Stability:
    """Floquet stability of the cab's periodic response to a steady sine.

    The orbit search (module docstring): the cab settles from rest on the period map's
    own steps, then Newton's method with a line search (:func:`~cabctl.floquet.orbits.shoot`)
    starts from the settled state; where it does not converge, the cab runs
    :data:`RECURRENCE_PERIODS` more periods, whose stroboscopic samples are the evidence of
    what the response is (:func:`~cabctl.floquet.verdict.recurrence`), and Newton starts
    once more from the last of them.

    Parameters
    ----------
    params : CabParams
        The cab.
    excitation : Sine
        The periodic frame motion (its ramp is left out).
    damping : None, "soft", "hard", float or 4 floats
        Fixed k_z [N s/m]: None the cab's passive dampers, "soft"/"hard" k_min/k_max.
    x_guess : array_like (12), optional
        Guess of the orbit's state at phase zero: Newton's method starts there, with no
        settling.
    settle_periods : int, optional
        Forcing periods the cab settles for from rest before the search [-]. None
        (default): as many as the slowest mode of the linear cab at this damping needs to
        decay by :data:`~cabctl.floquet.cab_period_map.SETTLE_DECAY`
        (:func:`~cabctl.floquet.cab_period_map.settling_periods`, 3 to 200), ending sooner
        once the measured transient has decayed by that much
        (:func:`~cabctl.floquet.cab_period_map.settle`). A number: exactly that many. 0:
        Newton's method from the design pose (the orbit nearest it, which need not be the
        one the cab settles to; where the pose is far from every orbit, the search may
        fail).
    bump_stops : bool
        Include the end stops.
    parametric : bool
        False (default): the period map's compiled code has the cab's numbers folded in,
        one library per cab, about 1.17x faster a step. True: they are an input (the cab
        vector of :mod:`cabctl.cab.vector`), so every cab of one
        :func:`~cabctl.cab.vector.structure_key` shares one library: a design sweep
        compiles once. The multipliers are the same to round-off.
    law : ControlLaw, optional
        The closed loop under this law instead of fixed dampers (``damping`` must then be
        None): the simulation's discrete system (:mod:`cabctl.floquet.closed_loop`), its
        state the cab, the applied ``k_z`` and the law's state. The sine runs at the
        nearest frequency whose period is a whole number of control periods (the result
        says which).
    method : str
        With ``law``: ``"auto"`` (default: ``"lyapunov"`` for a switching law,
        :func:`~cabctl.floquet.closed_loop.is_switching`, else ``"ad"``), ``"ad"`` (the
        periodic orbit by Newton's method, its multipliers by automatic differentiation)
        or ``"lyapunov"`` (the largest Lyapunov exponent of the settled response from a
        perturbed pair of runs). Without ``law``, ``method``, ``settings``,
        ``perturbation`` and ``lyapunov_periods`` do not apply: giving one is a
        ParameterError.
    settings : RunSettings, optional
        With ``law``: the control period, RK4 step and end stops of the closed loop
        (default :class:`~cabctl.sim.settings.RunSettings`; its ``bump_stops`` wins over
        ``bump_stops``).
    perturbation : float
        The Lyapunov pair's distance [m, rad, m/s, rad/s: the cab state's 2-norm].
    lyapunov_periods : int
        The Lyapunov pair's periods [-] (the first
        :data:`~cabctl.floquet.closed_loop.TRANSIENT_PERIODS` not averaged).

    Returns
    -------
    Stability
        With :attr:`~Stability.settle_periods` and :attr:`~Stability.found_by` saying how
        the orbit was found; with ``law``, a :class:`ClosedLoopStability`.

    Raises
    ------
    ParameterError
        The excitation is not a steady sine, or the damping or the guess is invalid; or
        ``method``, ``settings``, ``perturbation`` or ``lyapunov_periods`` is given without
        ``law``.
    NoVerdictError
        No periodic orbit found (a :class:`~cabctl.core.errors.SimulationError`); its
        ``reason`` (:class:`~cabctl.floquet.verdict.NoVerdict`) says why: the response is
        not periodic or diverged (with the evidence), or the search failed (with its final
        residual).
    """
    sine = check_periodic(excitation)
    if law is not None:
        if damping is not None:
            raise ParameterError(
                f"damping = {damping!r} with law = {describe(law)}: the law sets the damping; "
                "give one or the other"
            )
        return closed_loop_stability(
            params,
            sine,
            law,
            method=method,
            settings=RunSettings(bump_stops=bump_stops) if settings is None else settings,
            settle_periods=settle_periods,
            x_guess=x_guess,
            perturbation=perturbation,
            lyapunov_periods=lyapunov_periods,
        )
    given = {
        "method": method != "auto",
        "settings": settings is not None,
        "perturbation": perturbation != PERTURBATION,
        "lyapunov_periods": lyapunov_periods != LYAPUNOV_PERIODS,
    }
    if any(given.values()):
        raise ParameterError(
            f"{', '.join(name for name, set_ in given.items() if set_)}: only with law "
            "(fixed dampers: the orbit's Floquet multipliers)"
        )
    k = resolve_damping(params, damping)
    search = OrbitSearch(params, sine, k, bump_stops, parametric)
    if x_guess is not None:
        guess = np.asarray(x_guess, dtype=float).ravel()
        if guess.shape != (12,) or not np.all(np.isfinite(guess)):
            raise ParameterError(f"x_guess: expected 12 finite numbers (the state), got {guess}")
        return search.verdict(search.shoot(guess), 0, "Newton's method from the guess")
    return answered(search.from_rest_requests(settle_periods), search.answer)


def check_settle_periods(settle_periods, maximum: int = MAX_SETTLE_PERIODS) -> int:
    """``settle_periods`` [-] as a whole number of periods, 0 .. ``maximum`` (default
    :data:`MAX_SETTLE_PERIODS`)."""
    periods = check_number("settle_periods", settle_periods, "-", nonnegative=True, maximum=maximum)
    if periods != int(periods):
        raise ParameterError(
            f"settle_periods = {settle_periods!r} [-]: expected a whole number of periods"
        )
    return int(periods)


#: Periods run after a failed search from the settled state: the stroboscopic samples that
#: are the evidence of what the response is, and the start of a second search [-].
RECURRENCE_PERIODS = 64

#: Largest RK4 step while the cab settles from rest [s]: twice the period map's. Settling
#: only gives Newton's method its start, within the settling tolerance of the orbit, far
#: above the two step sizes' difference; it costs half as much.
SETTLE_STEP_S = 2e-3


class OrbitSearch:
    """The orbit search of :func:`stability` for one cab, sine and damping (``k`` [N s/m],
    four), on the compiled period maps at the sine's period.

    Its steps are generators of the period maps they need
    (:meth:`from_rest_requests`, :meth:`settled_requests`, :meth:`shoot_requests`), so
    the same search runs whoever evaluates the maps: :meth:`answer`, one map at a time
    (:func:`stability`), or a chart's vector lanes, several searches' maps in one call
    (:func:`~cabctl.floquet.cab_chart.stability_chart`).

    Attributes
    ----------
    period : float
        The forcing period [s].
    forcing : ndarray (13,)
        ``p`` of :func:`~cabctl.floquet.cab_period_map.forced_rhs`.
    steps : int
        RK4 steps per period of the period map [-].
    """

    def __init__(self, params, sine: Sine, k, bump_stops: bool, parametric: bool):
        self.params, self.sine, self.k = params, sine, k
        self.period = 1.0 / sine.frequency_hz
        self.forcing = forcing_parameters(sine, k)
        self.map, self.steps = compiled_period_map(
            params, sine.axis, bool(bump_stops), self.period, parametric=bool(parametric)
        )
        self.states = compiled_state_map(
            params, sine.axis, bool(bump_stops), self.period, parametric=bool(parametric)
        )
        self.coarse = compiled_state_map(
            params, sine.axis, bool(bump_stops), self.period, bool(parametric), SETTLE_STEP_S
        )

    def shoot(self, x0, max_iterations: int = MAX_ITERATIONS) -> PeriodicOrbit:
        return answered(self.shoot_requests(x0, max_iterations), self.answer)

    def verdict(self, orbit: PeriodicOrbit, periods: int, found_by: str) -> Stability:
        motion = critical_motion(self.params, orbit)
        return Stability(orbit, self.k, self.sine, motion, periods, found_by)

    def from_rest_requests(self, settle_periods: int | None):
        """The search of :func:`stability` from rest with its ``settle_periods``, as a
        generator of its period maps (:meth:`settled_requests`)."""
        if settle_periods is None:
            budget = settling_periods(self.params, self.k, self.period)
            return (yield from self.settled_requests(budget, early=True))
        periods = check_settle_periods(settle_periods)
        if periods == 0:
            orbit = yield from self.shoot_requests(np.zeros(12))
            return self.verdict(orbit, 0, "Newton's method from rest")
        return (yield from self.settled_requests(periods, early=False))

    def answer(self, request):
        """The answer to one request of :meth:`settled_requests`, by the one-run maps."""
        kind, x = request
        if kind == "coarse":
            return self.coarse.advance(x, self.period, self.forcing)
        if kind == "states":
            return self.states.advance(x, self.period, self.forcing)
        if kind == "variational":
            return self.map(x, self.period, self.forcing)
        return self.states.within_period(x, self.period, self.forcing)

    def settled_requests(self, budget: int, early: bool):
        """Settle from rest for ``budget`` periods (``early``: until settled), then search;
        on failure the recurrence evidence and a second search (:func:`stability`); as a
        generator of its period maps: it yields ``(kind, x)``, one
        period from the state ``x`` (phase zero) under this search's forcing -- ``kind``
        ``"coarse"`` (the settling map), ``"states"`` (the period map, the state alone),
        ``"variational"`` (the period map and its monodromy, ``(x(T), M)``) or
        ``"within"`` (:meth:`~cabctl.floquet.cab_period_map.StateMap.within_period`) --
        is sent the answer, and returns the :class:`Stability` (or raises the
        :class:`~cabctl.core.errors.NoVerdictError`). One search, whoever answers it:
        :meth:`answer` one request at a time, a chart many searches' requests together
        in vector lanes (:mod:`cabctl.floquet.cab_chart`)."""
        settling = yield from _tagged("coarse", settle_requests(budget, early=early))
        if settling.diverged:
            self.diverged(settling.periods + 1, f"of at most {budget} from rest")
        try:
            orbit = yield from self.shoot_requests(settling.state)
        except NoVerdictError:
            pass
        else:
            return self.verdict(
                orbit, settling.periods, f"settled {settling.periods} periods from rest"
            )
        samples = yield from _tagged("states", strobe_requests(settling.state, RECURRENCE_PERIODS))
        if not np.all(np.isfinite(samples[-1])):
            self.diverged(settling.periods + len(samples) - 1, "from rest")
        amplitude = 0.5 * np.ptp((yield ("within", samples[-1])), axis=0)
        evidence = recurrence(samples[1:], amplitude)
        periods = settling.periods + RECURRENCE_PERIODS
        try:
            orbit = yield from self.shoot_requests(samples[-1])
        except NoVerdictError as e:
            raise self.no_orbit(evidence, periods, e.reason) from None
        return self.verdict(orbit, periods, f"settled {periods} periods from rest")

    def shoot_requests(self, x0, max_iterations: int = MAX_ITERATIONS):
        """:meth:`shoot` as requests of kind ``"variational"`` (:meth:`settled_requests`)."""
        return _tagged(
            "variational",
            shoot_requests(self.period, x0, self.steps, max_iterations=max_iterations),
        )

    def diverged(self, period: int, budget: str):
        f, a = self.sine.frequency_hz, self.sine.amplitude_m
        reason = (
            f"diverged: at {f:g} Hz, {1e3 * a:g} mm the response went non-finite in period "
            f"{period} {budget} (the model left its domain): no periodic response to "
            "analyse; try a smaller amplitude or more damping"
        )
        raise NoVerdictError(reason, NoVerdict(DIVERGED, reason))

    def no_orbit(self, evidence: Recurrence, periods: int, failed) -> NoVerdictError:
        """The error of a search that failed twice, its kind from ``evidence``."""
        f, a = self.sine.frequency_hz, self.sine.amplitude_m
        where = f"at {f:g} Hz, {1e3 * a:g} mm, after {periods} periods from rest"
        residual = failed.residual if failed is not None else math.nan
        kind = evidence.kind
        if kind == "subharmonic":
            reason = (
                f"subharmonic: {where} the response repeats every {evidence.return_lag} "
                f"periods, not every one ({evidence.describe()}); an orbit of the forcing "
                "period, if any, is unstable and Newton's method did not find it "
                f"(residual {residual:.3g})"
            )
            return NoVerdictError(reason, NoVerdict(SUBHARMONIC, reason, residual, evidence))
        if kind in ("quasi-periodic", "irregular"):
            what = (
                "quasi-periodic (a few incommensurate lines)"
                if kind == "quasi-periodic"
                else "irregular (broadband: chaotic, or a transient slower than the samples)"
            )
            reason = (
                f"not periodic: {where} the response is {what}: {evidence.describe()}; "
                f"Newton's method found no orbit of the forcing period (residual "
                f"{residual:.3g})"
            )
            return NoVerdictError(reason, NoVerdict(NOT_PERIODIC, reason, residual, evidence))
        reason = (
            f"search failed: {where} the response settles to a periodic one "
            f"({evidence.describe()}), but Newton's method did not converge from it: final "
            f"residual |x(T) - x(0)| = {residual:.3g}"
        )
        return NoVerdictError(reason, NoVerdict(SEARCH_FAILED, reason, residual, evidence))


def _tagged(kind: str, requests):
    """The generator ``requests`` with each request it yields tagged ``(kind, request)``;
    it returns (or raises) what ``requests`` does."""
    try:
        request = next(requests)
        while True:
            request = requests.send((yield (kind, request)))
    except StopIteration as done:
        return done.value


def stability_by_continuation(
    params: CabParams,
    excitation: Sine,
    damping,
    start: Sine,
    start_x0,
    *,
    bump_stops: bool = True,
    parametric: bool = False,
    max_halvings: int = 3,
) -> Stability:
    """The Floquet verdict at ``excitation`` by natural-parameter continuation from a known
    orbit: ``start_x0``, the orbit's state at phase zero under the sine ``start`` (of the
    same pattern and axis; a neighbouring point of a chart). Amplitude and frequency move
    together from ``start``'s to ``excitation``'s, in one step where Newton's method
    converges from the last orbit (predicted along the secant of the last two), else in
    half steps, down to ``2**-max_halvings`` of the way.

    Raises
    ------
    NoVerdictError
        The continuation stalled: its reason, of kind ``"search failed"``, says where and
        gives the last residual.
    """
    target = check_periodic(excitation)
    k = resolve_damping(params, damping)
    a0, f0 = start.amplitude_m, start.frequency_hz
    a1, f1 = target.amplitude_m, target.frequency_hz
    s, step = 0.0, 1.0
    known = [(0.0, np.asarray(start_x0, dtype=float))]
    residual = math.nan
    while True:
        s_next = min(1.0, s + step)
        sine = dataclasses.replace(
            target, amplitude_m=a0 + s_next * (a1 - a0), frequency_hz=f0 + s_next * (f1 - f0)
        )
        guess = known[-1][1]
        if len(known) > 1:  # the secant of the last two orbits
            (s_a, x_a), (s_b, x_b) = known[-2], known[-1]
            guess = x_b + (s_next - s_b) / (s_b - s_a) * (x_b - x_a)
        search = OrbitSearch(params, sine, k, bump_stops, parametric)
        try:
            orbit = search.shoot(guess, max_iterations=CONTINUATION_ITERATIONS)
        except NoVerdictError as e:
            residual = e.reason.residual
            step /= 2
            if step < 2.0**-max_halvings:
                break
            continue
        if s_next == 1.0:
            return search.verdict(
                orbit,
                0,
                f"continued from {f0:g} Hz, {1e3 * a0:g} mm",
            )
        known.append((s_next, orbit.x0))
        s = s_next
        step = min(2 * step, 1.0)
    reason = (
        f"search failed: continuation from {f0:g} Hz, {1e3 * a0:g} mm stalled "
        f"{s:.3g} of the way to {f1:g} Hz, {1e3 * a1:g} mm (residual {residual:.3g})"
    )
    raise NoVerdictError(reason, NoVerdict(SEARCH_FAILED, reason, residual))


#: Newton iterations at most for each step of :func:`stability_by_continuation` [-]: from
#: a neighbouring orbit Newton converges in a few or not at all.
CONTINUATION_ITERATIONS = 12


def critical_motion(params: CabParams, orbit: PeriodicOrbit) -> str:
    """The motion of the critical multiplier's eigenvector: its displacement part weighted
    by mass and inertia, named as a mode is (:func:`cabctl.linear.modes.motion_name`)."""
    mu, vectors = np.linalg.eig(orbit.monodromy)
    return vector_motion(params, vectors[:, int(np.argmax(np.abs(mu)))])


def vector_motion(params: CabParams, v) -> str:
    """The motion of a disturbance ``v`` of the cab state (its first 12 entries, the rest
    ignored): as :func:`critical_motion` names an eigenvector."""
    v = np.asarray(v)
    q = v[: len(DOF)]
    weights = np.array([params.mass] * 3 + list(np.diag(params.inertia_matrix)))
    energy = weights * np.abs(q) ** 2
    if not energy.sum() > 0:  # a rate-only vector: use the rates
        q = v[len(DOF) : len(STATES)]
        energy = weights * np.abs(q) ** 2
    return motion_name(q, energy / energy.sum())


def closed_loop_stability(
    params: CabParams,
    sine: Sine,
    law,
    *,
    method: str = "auto",
    settings: RunSettings | None = None,
    settle_periods: int | None = None,
    x_guess=None,
    perturbation: float = PERTURBATION,
    lyapunov_periods: int = LYAPUNOV_PERIODS,
    settle_from=None,
) -> ClosedLoopStability:
    """The verdict of the closed loop under ``law`` (:func:`stability` with ``law``).

    ``settle_from``: a state of the map (:attr:`ClosedLoopStability.state_names`, as
    ``x_guess``) to settle from instead of rest, e.g. a neighbouring point's response
    (``found_by`` then says "settled N periods from the given state")."""
    law = as_law(law).for_analysis()
    how = resolve_method(law, method)
    settings = RunSettings.resolve(settings)
    check_number("perturbation", perturbation, "m, rad, m/s, rad/s", positive=True, maximum=1e-2)
    periods = check_number("lyapunov_periods", lyapunov_periods, "-", positive=True, maximum=1e4)
    if periods != int(periods) or periods < 12:
        raise ParameterError(
            f"lyapunov_periods = {lyapunov_periods!r} [-]: expected a whole number of at "
            "least 12 periods (10 are the transient)"
        )
    if settle_periods is not None:
        settle_periods = check_settle_periods(settle_periods)
    cl = closed_loop_map(params, law, settings)
    control_period = cl.engine.control_period
    frequency, steps = periodic_frequency(sine.frequency_hz, control_period)
    analysed = dataclasses.replace(sine, frequency_hz=frequency, ramp_s=0.0)
    common = {
        "law": describe(law),
        "method": how,
        "requested_frequency_hz": float(sine.frequency_hz),
        "control_period_s": float(control_period),
        "control_steps": steps,
        "state_names": cl.state_names,
    }
    if x_guess is not None:
        guess = _map_state(cl, "x_guess", x_guess)
        periodic, z, n = settled(cl, law, analysed, steps, 0)
        z, found_by = guess / cl.scale, "from the guess"
    elif settle_from is not None:
        start = _map_state(cl, "settle_from", settle_from) / cl.scale
        periodic, z, n = settled(cl, law, analysed, steps, settle_periods, start=start)
        found_by = f"settled {n} periods from the given state"
    else:
        periodic, z, n = settled(cl, law, analysed, steps, settle_periods)
        found_by = f"settled {n} periods from rest"
    if how == AD:
        try:
            orbit = shoot_orbit(periodic, z)
        except NoVerdictError as e:
            if method != "auto":
                raise
            # a law declared continuous may still kink (a clipped ratio's floor): measure
            how, common["method"] = LYAPUNOV, LYAPUNOV
            found_by += f"; Newton's method failed ({e.reason.residual:.3g} residual)"
        else:
            verdict = ClosedLoopStability(
                orbit=orbit,
                damping=np.array(orbit.x0[12:16]),
                excitation=analysed,
                motion=critical_motion(params, orbit),
                settle_periods=n,
                found_by=f"{found_by}; Newton's method",
                **common,
            )
            if method != "auto":
                return verdict
            # the check: the settled response's own Lyapunov exponent, which a kink of the
            # law (a clipped ratio's floor, a sign change) can make differ from the orbit's
            check = lyapunov_exponent(
                periodic, z, perturbation=float(perturbation), periods=int(periods)
            )
            gap = abs(check.exponent_per_s - verdict.growth_rate_per_s)
            if gap <= AD_CHECK_TOLERANCE_PER_S + AD_CHECK_RELATIVE * abs(check.exponent_per_s):
                return dataclasses.replace(
                    verdict, found_by=f"{verdict.found_by}; checked by the Lyapunov pair"
                )
            how, common["method"] = LYAPUNOV, LYAPUNOV
            found_by += (
                f"; the orbit Newton's method found ({verdict.growth_rate_per_s:+.3g} 1/s) is "
                f"not what the settled response does ({check.exponent_per_s:+.3g} 1/s)"
            )
            return _lyapunov_verdict(params, analysed, n, found_by, check, periods, common)
    estimate = lyapunov_exponent(
        periodic, z, perturbation=float(perturbation), periods=int(periods)
    )
    return _lyapunov_verdict(params, analysed, n, found_by, estimate, periods, common)


def _map_state(cl, field: str, value) -> np.ndarray:
    """``value`` as a state of the closed-loop map ``cl`` (its units), or a ParameterError
    naming ``field``."""
    state = np.asarray(value, dtype=float).ravel()
    size = len(cl.state_names)
    if state.shape != (size,) or not np.all(np.isfinite(state)):
        raise ParameterError(
            f"{field}: expected {size} finite numbers ({', '.join(cl.state_names)}), got {state}"
        )
    return state


def _lyapunov_verdict(params, analysed, n, found_by, estimate, periods, common):
    """The :class:`ClosedLoopStability` of a Lyapunov estimate."""
    return ClosedLoopStability(
        orbit=None,
        damping=np.array(estimate.state[12:16]),
        excitation=analysed,
        motion=vector_motion(params, estimate.direction),
        settle_periods=n,
        found_by=f"{found_by}; Lyapunov pair over {int(periods)} periods",
        lyapunov=estimate,
        **common,
    )


#: How close the check of an ``"auto"`` verdict by automatic differentiation must come
#: [1/s] and [-]: the settled response's Lyapunov exponent within 0.02 1/s and 5 % of the
#: orbit's growth rate (measured agreement on smooth responses: 3e-6 relative on a real
#: multiplier, 0.3 % on a complex pair over 60 periods), else the exponent is the verdict.
AD_CHECK_TOLERANCE_PER_S = 0.02
AD_CHECK_RELATIVE = 0.05
