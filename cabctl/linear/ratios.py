"""Adverse frequency ratios of the suspended cab (paper Table 1, section 3.1).

The paper lists frequency ratios between the cab's partial natural frequencies
``lambda1 .. lambda6`` (Eq. 11, :func:`cabctl.linear.models.natural_frequencies`) and an external
excitation frequency ``omega_s`` at which the quasi-linear cab of Eq. 10 resonates or loses
stability. Each ratio is a :class:`AdverseRelation`: a combination ``L`` of the natural
frequencies that should not be close to ``k omega_s``.

* **external** -- Table 1 as printed, "external resonance": ``L ≈ k omega_s`` with
  ``L`` one of ``lambda3``, ``lambda4``, ``lambda5``, ``lambda4 + lambda5``,
  ``|lambda4 - lambda5|``, ``lambda4 + 2 lambda5``, ``2 lambda4 + lambda5``,
  ``|2 lambda4 - lambda5|``, ``|lambda4 - 2 lambda5|`` and ``k`` = 1 or 2.
* **internal** -- Table 1, "internal resonance": ``lambda4 ≈ 2 lambda2`` and
  ``lambda5 ≈ 2 lambda1``; no excitation frequency is involved.
* **parametric** -- *not in Table 1 as printed*: the principal parametric (Mathieu)
  resonances ``2 lambda4 ≈ omega_s`` and ``2 lambda5 ≈ omega_s``. The table has
  ``lambda4 ≈ 2 omega_s`` (excitation at *half* the natural frequency, a superharmonic
  resonance), but the principal instability region of a parametrically excited oscillator
  ``q'' + lambda^2 (1 + eps cos(omega_s t)) q = 0`` lies at ``omega_s ≈ 2 lambda``. Roll and
  pitch stiffness of an air-bellow cab depend on heave, so the excitation that drives heave
  also modulates them. Switch these off with ``include_parametric=False``.

Detuning
--------
For an external or parametric relation and a source of frequency ``f_s`` [Hz],
``omega_s = 2 pi f_s`` and the detuning is

    delta = (L - k omega_s) / (k omega_s) * 100   [%],

for an internal one ``delta = (lambda4 - 2 lambda2) / (2 lambda2) * 100`` (likewise for
``lambda5``, ``lambda1``). A relation *holds* when ``|delta| <= tolerance_percent``; the paper
gives no tolerance, 10 % is this module's default. Solving for the source frequency gives the
band of adverse excitation frequencies of a relation,
``L / (2 pi k (1 + tol)) <= f_s <= L / (2 pi k (1 - tol))``, drawn by
:func:`cabctl.linear.adverse_map.adverse_map`.

The natural frequencies of Eq. 11 are *partial* frequencies: roll is coupled to lateral
motion and pitch to longitudinal motion through the bushings (``4 c_xy z0`` terms of Eq. 10),
so the coupled modal frequencies can differ a lot from ``lambda4`` and ``lambda5``.
:func:`adverse_ratios` (and the map) also take a dict of frequencies, so coupled modal
values (:func:`cabctl.linear.modes.modal_frequencies`) can be checked as well.

Matplotlib is loaded only when a figure is drawn (:meth:`AdverseRatios.plot`, the matches;
the map over frequency ratios lives in :mod:`cabctl.linear.adverse_map`).
"""

from __future__ import annotations

import math
import textwrap
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from cabctl.cab.params import CabParams
from cabctl.core.errors import ParameterError
from cabctl.core.plotting import new_figure
from cabctl.core.text import Column, format_table
from cabctl.core.validation import check_number, reject_unknown_keys
from cabctl.linear.chassis import chassis_modes
from cabctl.linear.models import natural_frequencies

__all__ = [
    "DEFAULT_SOURCES",
    "FREQUENCY_NAMES",
    "RELATIONS",
    "AdverseRatios",
    "AdverseRelation",
    "ExcitationSource",
    "RatioMatch",
    "adverse_ratios",
    "chassis_sources",
    "check_frequencies",
    "check_sources",
    "check_tolerance",
    "frequencies_hz",
    "internal_match",
    "parse_source",
    "relations",
]

#: Names of the Eq. 11 natural frequencies, in order.
FREQUENCY_NAMES = ("lambda1", "lambda2", "lambda3", "lambda4", "lambda5", "lambda6")

#: Relation kinds.
KINDS = ("external", "internal", "parametric")

Kind = Literal["external", "internal", "parametric"]

_TWO_PI = 2.0 * math.pi
#: Highest excitation frequency a source may have [Hz]: far above anything a cab on its
#: mounts answers (its modes lie below 10 Hz, the weightings end at 80 Hz).
MAX_SOURCE_HZ = 1e4


# ---------------------------------------------------------------------------- sources
@dataclass(frozen=True)
class ExcitationSource:
    """A named excitation of the cab at one frequency.

    Parameters
    ----------
    name : str
        Name of the source, e.g. ``"frame_torsion"``; no ``=`` and no surrounding blanks.
    frequency_hz : float
        Excitation frequency ``f_s`` [Hz], positive, at most :data:`MAX_SOURCE_HZ`.

    Raises
    ------
    ParameterError
        If the name is empty or the frequency is not a positive finite number.
    """

    name: str
    frequency_hz: float

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name.strip() or "=" in self.name:
            raise ParameterError(
                f"sources name = {self.name!r}: expected a non-empty name without '='"
            )
        if self.name != self.name.strip():
            object.__setattr__(self, "name", self.name.strip())
        hz = check_number(
            f"sources.{self.name}",
            self.frequency_hz,
            "Hz",
            positive=True,
            maximum=MAX_SOURCE_HZ,
        )
        object.__setattr__(self, "frequency_hz", hz)

    @property
    def angular_frequency(self) -> float:
        """``omega_s = 2 pi f_s`` [rad/s]."""
        return _TWO_PI * self.frequency_hz

    @classmethod
    def from_speed(
        cls, speed_m_s: float, wavelength_m: float, name: str = "road"
    ) -> ExcitationSource:
        """The excitation of a periodic road profile at a driving speed, ``f = v / wavelength``.

        Parameters
        ----------
        speed_m_s : float
            Vehicle speed ``v`` [m/s] (60 km/h = 16.67 m/s).
        wavelength_m : float
            Wavelength of the road profile [m].
        name : str, optional
            Name of the source.

        Returns
        -------
        ExcitationSource
            The source at ``v / wavelength`` [Hz].
        """
        v = check_number("speed", speed_m_s, "m/s", positive=True)
        wavelength = check_number("wavelength", wavelength_m, "m", positive=True)
        return cls(name, v / wavelength)

    def to_dict(self) -> dict:
        """``{"name": ..., "frequency_hz": ...}``, JSON-ready."""
        return {"name": self.name, "frequency_hz": float(self.frequency_hz)}


#: Typical excitation sources of a truck cab (typical values, replace with your vehicle's):
#:
#: * ``sprung_mass_vertical`` 1.8 Hz -- vertical (bounce) mode of the sprung mass (chassis
#:   on the axle suspension);
#: * ``sprung_mass_pitch`` 2.0 Hz -- pitch mode of the sprung mass;
#: * ``sprung_mass_roll`` 1.4 Hz -- roll mode of the sprung mass;
#: * ``axle_hop`` 10.5 Hz -- vertical mode of the vehicle on its tyres (unsprung mass, axle
#:   hop);
#: * ``frame_torsion`` 5.5 Hz -- first torsional mode of the frame (undercarriage);
#: * ``frame_bending`` 8.0 Hz -- first vertical bending mode of the frame.
#:
#: These are the ``omega_s`` sources of Table 1's right-hand column.
DEFAULT_SOURCES: tuple[ExcitationSource, ...] = (
    ExcitationSource("sprung_mass_vertical", 1.8),
    ExcitationSource("sprung_mass_pitch", 2.0),
    ExcitationSource("sprung_mass_roll", 1.4),
    ExcitationSource("axle_hop", 10.5),
    ExcitationSource("frame_torsion", 5.5),
    ExcitationSource("frame_bending", 8.0),
)


#: Source name of each chassis mode motion (:func:`cabctl.linear.chassis.chassis_modes`),
#: the names of :data:`DEFAULT_SOURCES`; an axle's modes are ``axle_hop_<axle>`` and
#: ``axle_tramp_<axle>``, any other frame mode ``frame_<name>``.
CHASSIS_SOURCE_NAMES = {
    "bounce": "sprung_mass_vertical",
    "pitch": "sprung_mass_pitch",
    "roll": "sprung_mass_roll",
    "torsion": "frame_torsion",
    "bending": "frame_bending",
}


def chassis_sources(truck, params=None, speed_m_s: float | None = None):
    """Table 1's excitation sources of a truck: its chassis modes, and at a speed the
    frequencies at which its axles pass one point of the road.

    Each mode of :func:`cabctl.linear.chassis.chassis_modes` is a source at its natural
    frequency, named as in :data:`DEFAULT_SOURCES` (``sprung_mass_vertical`` for the
    bounce mode, ``frame_torsion``, ...; :data:`CHASSIS_SOURCE_NAMES`), an axle's hop and
    tramp ``axle_hop_<axle>`` and ``axle_tramp_<axle>``. With ``speed_m_s`` every pair of
    axles ``d`` apart adds ``passing_<front>_<rear>`` at ``v / d``: a road feature (a
    joint, a pothole) met by one axle is met by the other that much later, so a train of
    them repeats at that frequency.

    Parameters
    ----------
    truck : TruckParams
        The truck.
    params : CabParams, optional
        The cab (where it sits does not change the truck's modes; default the built-in).
    speed_m_s : float, optional
        Vehicle speed [m/s].

    Returns
    -------
    tuple of ExcitationSource
        The modes by frequency, then the passing frequencies.
    """
    if params is None:
        params = CabParams.default()
    sources: list[ExcitationSource] = []
    names: set[str] = set()
    for mode in chassis_modes(truck, params):
        motion = mode.motion
        if motion.startswith(("hop_", "tramp_")):
            name = f"axle_{motion}"
        else:
            name = CHASSIS_SOURCE_NAMES.get(motion, f"frame_{motion}")
        base, k = name, 2
        while name in names:
            name, k = f"{base}_{k}", k + 1
        names.add(name)
        sources.append(ExcitationSource(name, mode.natural_frequency_hz))
    if speed_m_s is not None:
        v = check_number("speed_m_s", speed_m_s, "m/s", positive=True)
        for i, front in enumerate(truck.axles):
            for rear in truck.axles[i + 1 :]:
                sources.append(
                    ExcitationSource(f"passing_{front.name}_{rear.name}", v / (front.x - rear.x))
                )
    return tuple(sources)


def parse_source(text: str) -> ExcitationSource:
    """Parse ``"NAME=HZ"`` (command-line form) into an :class:`ExcitationSource`.

    Parameters
    ----------
    text : str
        ``"frame_bending=8.0"``: a name, ``=``, a frequency [Hz].

    Returns
    -------
    ExcitationSource

    Raises
    ------
    ParameterError
        If the text is not of the form ``NAME=HZ`` or the frequency is not a positive
        finite number.
    """
    if not isinstance(text, str):
        raise ParameterError(f"source {text!r}: expected text NAME=HZ, e.g. 'frame_bending=8.0'")
    name, sep, value = text.partition("=")
    name, value = name.strip(), value.strip()
    if not sep or not name or not value:
        raise ParameterError(f"source {text!r}: expected NAME=HZ, e.g. 'frame_bending=8.0'")
    try:
        hz = float(value)
    except ValueError:
        raise ParameterError(
            f"sources.{name} = {value!r} [Hz]: expected a number, e.g. '{name}=8.0'"
        ) from None
    return ExcitationSource(name, hz)


def check_sources(sources) -> tuple[ExcitationSource, ...]:
    """Excitation sources as a tuple of :class:`ExcitationSource`.

    Parameters
    ----------
    sources : ExcitationSource, str or iterable of them
        Sources, or their ``"NAME=HZ"`` text (:func:`parse_source`).

    Returns
    -------
    tuple of ExcitationSource
        In the order given.

    Raises
    ------
    ParameterError
        For an item that is neither, or a name given more than once.
    """
    if isinstance(sources, ExcitationSource | str):
        sources = (sources,)
    if not isinstance(sources, Iterable):
        raise ParameterError(f"sources = {sources!r}: expected ExcitationSource objects")
    checked: list[ExcitationSource] = []
    for item in sources:
        if isinstance(item, str):
            item = parse_source(item)
        if not isinstance(item, ExcitationSource):
            raise ParameterError(f"sources: {item!r} is not an ExcitationSource or 'NAME=HZ' text")
        if any(s.name == item.name for s in checked):
            raise ParameterError(f"sources.{item.name}: given more than once")
        checked.append(item)
    return tuple(checked)


# -------------------------------------------------------------------------- relations
@dataclass(frozen=True)
class AdverseRelation:
    """One adverse frequency ratio: ``L ≈ k omega_s`` (external) or ``L ≈ R`` (internal).

    Parameters
    ----------
    label : str
        Human-readable relation, e.g. ``"|2 lambda4 - lambda5| ≈ omega_s"``.
    kind : {"external", "internal", "parametric"}
        Table 1 external resonance, Table 1 internal resonance, or a parametric resonance
        that is not in Table 1 as printed.
    terms : tuple of (int, str)
        ``L = |sum(c * lambda_name)|`` [rad/s] as ``(c, name)`` pairs.
    multiple : int
        ``k``: the relation holds when ``L ≈ k omega_s`` (external and parametric; 0 for
        internal relations).
    reference_terms : tuple of (int, str)
        Internal relations only: ``R``, the right-hand side, as ``(c, name)`` pairs.
    note : str
        Where the relation comes from.
    """

    label: str
    kind: Kind
    terms: tuple[tuple[int, str], ...]
    multiple: int = 1
    reference_terms: tuple[tuple[int, str], ...] = ()
    note: str = ""

    def combination(self, frequencies: Mapping[str, float]) -> float:
        """``L`` [rad/s] for natural frequencies ``lambda1 .. lambda6`` [rad/s]."""
        return abs(sum(c * frequencies[name] for c, name in self.terms))

    def reference(self, frequencies: Mapping[str, float]) -> float:
        """Right-hand side ``R`` [rad/s] of an internal relation."""
        return abs(sum(c * frequencies[name] for c, name in self.reference_terms))

    def detuning_percent(
        self, frequencies: Mapping[str, float], source_frequency_hz: float | None = None
    ) -> float:
        """Detuning ``delta`` [%] of this relation.

        Parameters
        ----------
        frequencies : mapping
            ``lambda1 .. lambda6`` [rad/s].
        source_frequency_hz : float, optional
            Excitation frequency ``f_s`` [Hz]; required for external and parametric
            relations, ignored for internal ones.

        Returns
        -------
        float
            ``(L - k omega_s) / (k omega_s) * 100`` or ``(L - R) / R * 100`` [%]; ``inf``
            for an internal relation whose reference ``R`` is zero.
        """
        L = self.combination(frequencies)
        if self.kind == "internal":
            target = self.reference(frequencies)
        else:
            if source_frequency_hz is None:
                raise ParameterError(f"{self.label}: needs an excitation frequency [Hz]")
            target = self.multiple * _TWO_PI * source_frequency_hz
        if target == 0.0:
            return math.inf
        return (L - target) / target * 100.0

    def to_dict(self) -> dict:
        """The relation as JSON-ready data."""
        data = {
            "label": self.label,
            "kind": self.kind,
            "terms": [[c, name] for c, name in self.terms],
            "multiple": self.multiple,
        }
        if self.reference_terms:
            data["reference_terms"] = [[c, name] for c, name in self.reference_terms]
        if self.note:
            data["note"] = self.note
        return data


def _ext(label: str, terms, k: int = 1) -> AdverseRelation:
    return AdverseRelation(
        label, "external", tuple(terms), multiple=k, note="Table 1, external resonance"
    )


_L4, _L5 = (1, "lambda4"), (1, "lambda5")

#: All relations: Table 1 external (13), Table 1 internal (2), parametric (2, not in Table 1).
RELATIONS: tuple[AdverseRelation, ...] = (
    _ext("lambda3 ≈ omega_s", [(1, "lambda3")]),
    _ext("lambda4 ≈ omega_s", [_L4]),
    _ext("lambda5 ≈ omega_s", [_L5]),
    _ext("lambda4 ≈ 2 omega_s", [_L4], 2),
    _ext("lambda5 ≈ 2 omega_s", [_L5], 2),
    _ext("lambda4 + lambda5 ≈ omega_s", [_L4, _L5]),
    _ext("lambda4 + lambda5 ≈ 2 omega_s", [_L4, _L5], 2),
    _ext("|lambda4 - lambda5| ≈ omega_s", [_L4, (-1, "lambda5")]),
    _ext("|lambda4 - lambda5| ≈ 2 omega_s", [_L4, (-1, "lambda5")], 2),
    _ext("lambda4 + 2 lambda5 ≈ omega_s", [_L4, (2, "lambda5")]),
    _ext("2 lambda4 + lambda5 ≈ omega_s", [(2, "lambda4"), _L5]),
    _ext("|2 lambda4 - lambda5| ≈ omega_s", [(2, "lambda4"), (-1, "lambda5")]),
    _ext("|lambda4 - 2 lambda5| ≈ omega_s", [_L4, (-2, "lambda5")]),
    AdverseRelation(
        "lambda4 ≈ 2 lambda2",
        "internal",
        (_L4,),
        multiple=0,
        reference_terms=((2, "lambda2"),),
        note="Table 1, internal resonance",
    ),
    AdverseRelation(
        "lambda5 ≈ 2 lambda1",
        "internal",
        (_L5,),
        multiple=0,
        reference_terms=((2, "lambda1"),),
        note="Table 1, internal resonance",
    ),
    AdverseRelation(
        "2 lambda4 ≈ omega_s",
        "parametric",
        ((2, "lambda4"),),
        note="NOT in Table 1 as printed: principal parametric (Mathieu) resonance of roll",
    ),
    AdverseRelation(
        "2 lambda5 ≈ omega_s",
        "parametric",
        ((2, "lambda5"),),
        note="NOT in Table 1 as printed: principal parametric (Mathieu) resonance of pitch",
    ),
)


def relations(include_parametric: bool = True) -> tuple[AdverseRelation, ...]:
    """The relations checked by :func:`adverse_ratios` and
    :func:`cabctl.linear.adverse_map.adverse_map`.

    Parameters
    ----------
    include_parametric : bool, optional
        Also return the parametric resonances ``2 lambda4 ≈ omega_s`` and
        ``2 lambda5 ≈ omega_s`` (not in Table 1 as printed).

    Returns
    -------
    tuple of AdverseRelation
        In Table 1 order: external, internal, then parametric.
    """
    return tuple(r for r in RELATIONS if include_parametric or r.kind != "parametric")


# ---------------------------------------------------------------------------- results
@dataclass(frozen=True)
class RatioMatch:
    """One relation evaluated for one source (or, if internal, for the cab alone).

    Attributes
    ----------
    relation : str
        Label of the :class:`AdverseRelation`.
    kind : str
        ``"external"``, ``"internal"`` or ``"parametric"``.
    source : str or None
        Name of the excitation source; ``None`` for internal relations.
    source_frequency_hz : float or None
        ``f_s`` [Hz]; ``None`` for internal relations.
    combination_hz : float
        ``L / (2 pi)`` [Hz].
    detuning_percent : float
        ``delta`` [%]: positive when ``L`` lies above ``k omega_s`` (or above ``R``).
    target_hz : float
        The frequency ``L`` is compared with, ``k f_s`` or ``R / (2 pi)`` [Hz].
    """

    relation: str
    kind: str
    source: str | None
    source_frequency_hz: float | None
    combination_hz: float
    detuning_percent: float
    target_hz: float

    def to_dict(self) -> dict:
        """JSON-ready dict of the fields, plain floats."""
        return {
            "relation": self.relation,
            "kind": self.kind,
            "source": self.source,
            "source_frequency_hz": _plain(self.source_frequency_hz),
            "combination_hz": float(self.combination_hz),
            "target_hz": float(self.target_hz),
            "detuning_percent": float(self.detuning_percent),
        }


#: Columns of :meth:`AdverseRatios.table` (``-`` for the source of an internal relation).
_MATCH_COLUMNS = (
    Column("relation"),
    Column("kind"),
    Column("source"),
    Column("f_s [Hz]", align=">", fmt=".3f"),
    Column("L [Hz]", align=">", fmt=".3f"),
    Column("target [Hz]", align=">", fmt=".3f"),
    Column("detuning [%]", align=">", fmt="+.1f"),
)


@dataclass(frozen=True)
class AdverseRatios:
    """The adverse frequency ratios that hold for a cab and a set of excitation sources.

    Attributes
    ----------
    natural_frequencies : dict
        ``lambda1 .. lambda6`` [rad/s].
    sources : tuple of ExcitationSource
        The sources checked.
    tolerance_percent : float
        A relation holds when ``|detuning| <= tolerance_percent`` [%].
    include_parametric : bool
        Whether the parametric relations (not in Table 1) were checked.
    matches : tuple of RatioMatch
        The relations that hold, sorted by ``|detuning|``, closest first.
    """

    natural_frequencies: dict[str, float]
    sources: tuple[ExcitationSource, ...]
    tolerance_percent: float
    include_parametric: bool
    matches: tuple[RatioMatch, ...] = field(default=())

    def to_dict(self) -> dict:
        """JSON-ready dict (plain floats, lists), for ``json.dumps`` and ``--json``."""
        return {
            "natural_frequencies_rad_s": _plain_dict(self.natural_frequencies),
            "natural_frequencies_hz": frequencies_hz(self.natural_frequencies),
            "sources": [s.to_dict() for s in self.sources],
            "tolerance_percent": float(self.tolerance_percent),
            "include_parametric": bool(self.include_parametric),
            "matches": [m.to_dict() for m in self.matches],
        }

    def table(self) -> str:
        """The matches as a plain-text table, with the natural frequencies as a header."""
        lines = [
            "natural frequencies [Hz]: " + _format_frequencies(self.natural_frequencies),
            "sources [Hz]: "
            + (", ".join(f"{s.name} {s.frequency_hz:.3g}" for s in self.sources) or "none"),
        ]
        if not self.matches:
            lines.append(f"no adverse frequency ratio within ±{self.tolerance_percent:g} %")
            return "\n".join(lines)
        lines.append(f"adverse frequency ratios within ±{self.tolerance_percent:g} %:")
        rows = [
            (
                m.relation,
                m.kind,
                m.source,
                m.source_frequency_hz,
                m.combination_hz,
                m.target_hz,
                m.detuning_percent,
            )
            for m in self.matches
        ]
        lines.append(format_table(_MATCH_COLUMNS, rows, sep="  ", rule="columns", strip=True))
        return "\n".join(lines)

    def plot(self, ax=None):
        """The matches' detuning [%], one bar a relation and source (closest at the top,
        coloured by kind), inside the ``±tolerance`` band shaded; the natural frequencies
        and the sources in the title."""
        if ax is None:
            fig = new_figure(9.0, 2.0 + 0.32 * max(len(self.matches), 3))
            ax = fig.subplots()
        else:
            fig = ax.figure
        tol = self.tolerance_percent
        ax.axvspan(-tol, tol, color="0.92", zorder=0, label=f"±{tol:g} % (the tolerance)")
        ax.axvline(0.0, color="0.5", lw=0.8)
        labels = [
            m.relation if m.source is None else f"{m.relation}, {m.source}" for m in self.matches
        ]
        y = np.arange(len(self.matches))[::-1]  # closest first, at the top
        colours = {"external": "tab:blue", "internal": "tab:orange", "parametric": "tab:red"}
        for kind, colour in colours.items():
            rows = [i for i, m in enumerate(self.matches) if m.kind == kind]
            if rows:
                widths = [self.matches[i].detuning_percent for i in rows]
                ax.barh(y[rows], widths, color=colour, label=kind)
        ax.set_yticks(y, labels, fontsize=8)
        ax.set_xlim(-1.1 * tol, 1.1 * tol)
        ax.set_xlabel("detuning δ [%] (combination of natural frequencies against the target)")
        if not self.matches:
            ax.text(0, 0.5, f"no adverse frequency ratio within ±{tol:g} %", ha="center",
                    va="center", transform=ax.get_xaxis_transform(),
                    bbox={"facecolor": "white", "edgecolor": "none"})  # fmt: skip
        ax.legend(fontsize=8, loc="lower right")
        sources = ", ".join(f"{s.name} {s.frequency_hz:.3g}" for s in self.sources) or "none"
        lines = (
            f"natural frequencies [Hz]: {_format_frequencies(self.natural_frequencies)}",
            f"sources [Hz]: {sources}",
        )
        ax.set_title(
            f"Adverse frequency ratios: {len(self.matches)} within ±{tol:g} %\n"
            + "\n".join(textwrap.fill(line, 88) for line in lines),
            fontsize=8,
        )
        return fig


# -------------------------------------------------------------------------- functions
def adverse_ratios(
    params: CabParams | Mapping[str, float],
    sources: Iterable[ExcitationSource] | None = None,
    tolerance_percent: float = 10.0,
    include_parametric: bool = True,
    truck=None,
    speed_m_s: float | None = None,
) -> AdverseRatios:
    """Find the Table 1 adverse frequency ratios that hold for a cab and its sources.

    Without ``sources`` they are the truck's (:func:`chassis_sources`) when a ``truck``
    is given, else the typical set :data:`DEFAULT_SOURCES`.

    Parameters
    ----------
    params : CabParams or mapping
        A cab (its Eq. 11 frequencies are used) or the natural frequencies
        ``{"lambda1": ..., ..., "lambda6": ...}`` [rad/s].
    sources : iterable of ExcitationSource or "NAME=HZ" text, optional
        Excitation sources (default: the truck's, or :data:`DEFAULT_SOURCES`).
    tolerance_percent : float, optional
        Detuning tolerance [%], in (0, 100); a relation holds when ``|delta| <= tol``.
    include_parametric : bool, optional
        Also check the parametric resonances ``2 lambda4 ≈ omega_s``,
        ``2 lambda5 ≈ omega_s`` (not in Table 1 as printed).
    truck : TruckParams, optional
        The truck under the cab: its chassis modes (and, with ``speed_m_s``, its axle
        passing frequencies) are the sources unless ``sources`` is given.
    speed_m_s : float, optional
        Vehicle speed [m/s], for the truck's passing frequencies (only with ``truck``).

    Returns
    -------
    AdverseRatios
        Every (relation, source) pair that holds, and every internal relation that holds,
        sorted by ``|detuning|``.

    Raises
    ------
    ParameterError
        For bad frequencies, sources, tolerance or speed, or a speed without a truck.
    """
    lam = check_frequencies(params)
    if speed_m_s is not None:
        if truck is None:
            raise ParameterError(
                f"speed_m_s = {speed_m_s!r} [m/s]: only with truck (its axles' passing frequencies)"
            )
        check_number("speed_m_s", speed_m_s, "m/s", positive=True)
    if sources is None:
        cab = params if isinstance(params, CabParams) else None
        sources = DEFAULT_SOURCES if truck is None else chassis_sources(truck, cab, speed_m_s)
    sources = check_sources(sources)
    tol = check_tolerance(tolerance_percent)
    matches = []
    for rel in relations(bool(include_parametric)):
        if rel.kind == "internal":
            m = internal_match(rel, lam)
            if abs(m.detuning_percent) <= tol:
                matches.append(m)
            continue
        L = rel.combination(lam)
        for s in sources:
            delta = rel.detuning_percent(lam, s.frequency_hz)
            if abs(delta) <= tol:
                matches.append(
                    RatioMatch(
                        relation=rel.label,
                        kind=rel.kind,
                        source=s.name,
                        source_frequency_hz=s.frequency_hz,
                        combination_hz=L / _TWO_PI,
                        detuning_percent=delta,
                        target_hz=rel.multiple * s.frequency_hz,
                    )
                )
    matches.sort(key=lambda m: (abs(m.detuning_percent), m.relation, m.source or ""))
    return AdverseRatios(
        natural_frequencies=lam,
        sources=sources,
        tolerance_percent=tol,
        include_parametric=bool(include_parametric),
        matches=tuple(matches),
    )


# ---------------------------------------------------------------------------- helpers
def check_frequencies(params: CabParams | Mapping[str, float]) -> dict[str, float]:
    """The natural frequencies ``lambda1 .. lambda6`` [rad/s] of a cab or a checked mapping.

    Parameters
    ----------
    params : CabParams or mapping
        A cab (its Eq. 11 frequencies, :func:`cabctl.linear.models.natural_frequencies`) or
        ``{"lambda1": ..., ..., "lambda6": ...}`` [rad/s], each finite and not negative.

    Returns
    -------
    dict
        ``{"lambda1": ..., ..., "lambda6": ...}`` [rad/s], plain floats, in order.

    Raises
    ------
    ParameterError
        For a key that is missing or unknown, or a value that is not a finite number >= 0.
    """
    if isinstance(params, CabParams):
        return {k: float(v) for k, v in natural_frequencies(params).items()}
    if not isinstance(params, Mapping):
        raise ParameterError(
            f"natural frequencies = {params!r}: expected a CabParams or a dict "
            "of lambda1 .. lambda6 [rad/s]"
        )
    reject_unknown_keys(params.keys(), FREQUENCY_NAMES, "natural_frequencies")
    missing = [k for k in FREQUENCY_NAMES if k not in params]
    if missing:
        raise ParameterError(
            f"natural_frequencies: missing {', '.join(missing)} [rad/s]; "
            "expected lambda1 .. lambda6"
        )
    return {
        k: check_number(f"natural_frequencies.{k}", params[k], "rad/s", nonnegative=True)
        for k in FREQUENCY_NAMES
    }


def check_tolerance(value) -> float:
    """A detuning tolerance [%] in (0, 100), as a float.

    Raises
    ------
    ParameterError
        If ``value`` is not a number in (0, 100).
    """
    tol = check_number("tolerance_percent", value, "%", positive=True)
    if tol >= 100.0:
        raise ParameterError(f"tolerance_percent = {tol!r} [%]: must be below 100")
    return tol


def internal_match(rel: AdverseRelation, lam: Mapping[str, float]) -> RatioMatch:
    """An internal relation evaluated for natural frequencies ``lam`` [rad/s].

    Parameters
    ----------
    rel : AdverseRelation
        A relation of kind ``"internal"``.
    lam : mapping
        ``lambda1 .. lambda6`` [rad/s].

    Returns
    -------
    RatioMatch
        With ``source`` and ``source_frequency_hz`` ``None``, whether the relation holds or
        not.
    """
    return RatioMatch(
        relation=rel.label,
        kind=rel.kind,
        source=None,
        source_frequency_hz=None,
        combination_hz=rel.combination(lam) / _TWO_PI,
        detuning_percent=rel.detuning_percent(lam),
        target_hz=rel.reference(lam) / _TWO_PI,
    )


def _plain(value):
    return None if value is None else float(value)


def _plain_dict(values: Mapping[str, float]) -> dict[str, float]:
    return {k: float(v) for k, v in values.items()}


def frequencies_hz(values: Mapping[str, float]) -> dict[str, float]:
    """Angular frequencies [rad/s] as frequencies [Hz], ``{name: value / (2 pi)}``.

    Parameters
    ----------
    values : mapping
        ``{"lambda1": ..., ...}`` [rad/s].

    Returns
    -------
    dict
        The same keys, plain floats [Hz].
    """
    return {k: float(v) / _TWO_PI for k, v in values.items()}


def _format_frequencies(values: Mapping[str, float]) -> str:
    return ", ".join(f"{k} {v:.3f}" for k, v in frequencies_hz(values).items())
