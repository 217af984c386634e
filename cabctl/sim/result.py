"""The record of one simulation: time histories with named fields, metrics, files, figures."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cabctl.cab.params import CabParams
from cabctl.core.errors import ParameterError
from cabctl.core.plotting import simulation_figure
from cabctl.core.signals import MOUNT_NAMES, STATES
from cabctl.core.validation import check_choice
from cabctl.sim.metrics import evaluate, metric_names


@dataclass(frozen=True)
class SimulationResult:
    """Time histories of one simulation.

    Attributes
    ----------
    t : ndarray, shape (n,)
        Time [s], every integration step from 0.
    x : ndarray, shape (n, 12)
        States in the order of :data:`cabctl.core.signals.STATES`.
    k_z : ndarray, shape (n, 4)
        Applied damping coefficient per mount [N s/m].
    outputs : dict
        Named outputs of :class:`cabctl.model.nonlinear.CabModel` (angles [rad], accelerations
        [m/s^2, rad/s^2], seat accelerations in the body frame, strokes [m], mount forces
        [N], damper power [W]), each shape (n,).
    frame : ndarray, shape (n, 24)
        Frame displacement and velocity inputs at the same times.
    signals : dict
        The controller's reported signals (its ``signal_names``), each shape (n,); held over
        each control period.
    info : dict
        How the run was made (dt, control period, controller, compiled or not).
    params : CabParams or None
        The cab that was simulated.
    accumulated : dict
        Metrics accumulated over every integration step while the run was recorded every
        ``info["record_every"]``-th step (:func:`cabctl.simulate` ``metrics=``).
    """

    t: np.ndarray
    x: np.ndarray
    k_z: np.ndarray
    outputs: dict[str, np.ndarray]
    frame: np.ndarray
    signals: dict[str, np.ndarray] = field(default_factory=dict)
    info: dict = field(default_factory=dict)
    params: CabParams | None = None
    accumulated: dict[str, float] = field(default_factory=dict)

    def state(self, name: str) -> np.ndarray:
        """One state's history, by name (``"theta"``, ``"v_z"``, ...).

        Raises
        ------
        ParameterError
            ``name`` is not one of :data:`cabctl.core.signals.STATES`.
        """
        return self.x[:, STATES.index(check_choice("state", name, STATES))]

    def summary(self) -> dict[str, float]:
        """The simulated time [s] and :data:`cabctl.sim.metrics.SUMMARY_METRICS`: peak angles
        [rad], peak stroke [m], seat acceleration r.m.s. [m/s^2] (unweighted)."""
        return {"t_end_s": float(self.t[-1]), **self.metrics()}

    def metrics(self, names=None) -> dict[str, float]:
        """Metrics of the run by name (:data:`cabctl.sim.metrics.METRICS`; default the summary's).

        Of a run recorded at every step, from its histories; of a thinned record
        (``record_every`` > 1), the ones accumulated at full resolution during the run.
        """
        every = self.info.get("record_every", 1)
        if every == 1:
            return evaluate(self, names)
        names = metric_names(names)
        missing = [n for n in names if n not in self.accumulated]
        if missing:
            raise ParameterError(
                f"metrics {missing}: this run was recorded every {every} steps and only "
                f"{sorted(self.accumulated)} were accumulated at full resolution; pass "
                "metrics=[...] to simulate"
            )
        return {n: self.accumulated[n] for n in names}

    def columns(self) -> dict[str, np.ndarray]:
        """Every history by name: time, states, ``k_z_<mount>``, then the other outputs."""
        columns = {"t": self.t}
        columns.update({name: self.x[:, i] for i, name in enumerate(STATES)})
        columns.update({f"k_z_{m}": self.k_z[:, i] for i, m in enumerate(MOUNT_NAMES)})
        columns.update({k: v for k, v in self.outputs.items() if k not in columns})
        return columns

    def to_pandas(self):
        """All histories as a ``pandas.DataFrame`` indexed by time [s] (needs pandas)."""
        try:
            import pandas as pd
        except ImportError as exc:  # pragma: no cover - pandas is in the test extra
            raise ImportError("to_pandas() needs pandas: pip install pandas") from exc
        data = self.columns()
        t = data.pop("t")
        return pd.DataFrame(data, index=pd.Index(t, name="t"))

    def save(self, path) -> None:
        """Write the histories to ``.npz`` or ``.csv`` (chosen by the suffix)."""
        path = Path(path)
        columns = self.columns()
        if path.suffix == ".npz":
            np.savez_compressed(path, **columns)
        elif path.suffix == ".csv":
            np.savetxt(
                path,
                np.column_stack(list(columns.values())),
                delimiter=",",
                header=",".join(columns),
                comments="",
                fmt="%.9g",
            )
        else:
            raise ParameterError(f"path = {str(path)!r}: use a .npz or .csv file")

    def plot(self):
        """Angles, strokes, seat accelerations and k_z over time
        (:func:`cabctl.core.plotting.simulation_figure`)."""
        return simulation_figure(self)


__all__ = ["SimulationResult"]
