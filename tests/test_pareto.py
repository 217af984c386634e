"""The Pareto front against its definition, checked pair by pair."""

from __future__ import annotations

import numpy as np
import pytest

from cabctl import ParameterError
from cabctl.design.pareto import pareto_front, pareto_mask


def brute_force(values, senses):
    """On the front: finite, and no finite design at least as good everywhere and better
    somewhere (the definition, O(n^2))."""
    v = np.asarray(values, float) * np.array([1 if s == "min" else -1 for s in senses])
    finite = np.all(np.isfinite(v), axis=1)
    out = np.zeros(len(v), bool)
    for i in np.nonzero(finite)[0]:
        out[i] = not any(
            finite[j] and np.all(v[j] <= v[i]) and np.any(v[j] < v[i])
            for j in range(len(v))
            if j != i
        )
    return out


@pytest.mark.parametrize("senses", [("min", "min"), ("min", "max"), ("max", "min", "min")])
def test_front_is_the_definition_on_random_designs_with_ties_and_failures(senses):
    rng = np.random.default_rng(len(senses))
    v = rng.integers(0, 6, size=(300, len(senses))).astype(float)  # many ties
    v[rng.choice(300, 20, replace=False), rng.integers(0, len(senses))] = np.nan
    np.testing.assert_array_equal(pareto_mask(v, senses), brute_force(v, senses))


def test_a_small_known_front():
    v = [[1, 5], [2, 3], [3, 4], [4, 1], [2, 3], [np.nan, 0]]
    f = pareto_front(v, ["a_v [m/s²]", "stroke [mm]"], ["min", "min"])
    assert f.on_front.tolist() == [True, True, False, True, True, False]
    assert f.indices.tolist() == [0, 1, 4, 3]
    assert f.table(labels="abcdef")[0] == {"design": "a", "a_v [m/s²]": 1.0, "stroke [mm]": 5.0}
    fig = f.plot()
    assert fig.axes[0].get_xlabel() == "a_v [m/s²] (min)"


@pytest.mark.parametrize(
    "values, senses, match",
    [
        ([1, 2, 3], ["min"], "2-D array"),
        ([[1, 2]], ["min"], "one of"),
        ([[1, 2]], ["min", "up"], "one of"),
    ],
)
def test_bad_input_is_an_error(values, senses, match):
    with pytest.raises(ParameterError, match=match):
        pareto_mask(values, senses)


def test_the_front_plots_every_objective_in_engineering_units_with_its_key_designs():
    """Three objectives: three panels (every pair once), strokes in mm, the Floquet rate
    visible; the knee, the best design of each objective and the default design marked
    and named by their swept values."""
    names = ["seat_weighted_rms_m_s2", "max_mount_stroke_m", "floquet_growth_rate_per_s"]
    values = np.array(
        [[0.50, 0.030, -0.2], [0.40, 0.040, 0.1], [0.45, 0.032, -0.1], [0.60, 0.050, 0.3]]
    )
    front = pareto_front(values, names, ["min", "min", "min"])
    assert front.on_front.tolist() == [True, True, True, False]
    assert front.best() == {names[0]: 1, names[1]: 0, names[2]: 0}
    assert front.knee == 2  # the balanced one: near the best of all three
    labels = [{"mounts.*.position.y": y} for y in (0.55, 0.6, 0.65, 0.7)]
    fig = front.plot_matrix(labels=labels, default=[0.55, 0.035, 0.0])
    panels = [ax for ax in fig.axes if ax.get_visible()]
    assert len(panels) == 3
    pairs = {(ax.get_xlabel(), ax.get_ylabel()) for ax in panels}
    a_v, stroke, rate = (
        "seat weighted rms [m/s²] (min)",
        "max mount stroke [mm] (min)",
        "floquet growth rate [1/s] (min)",
    )
    assert pairs == {(a_v, stroke), (a_v, rate), (stroke, rate)}
    (panel,) = [ax for ax in panels if ax.get_xlabel() == a_v and ax.get_ylabel() == stroke]
    lines = {line.get_label(): line for line in panel.get_lines()}
    np.testing.assert_allclose(lines["dominated"].get_ydata(), 1e3 * values[:, 1])
    assert "knee: y = 0.65" in lines and "best max mount stroke: y = 0.55" in lines
    assert lines["the default design"].get_ydata()[0] == pytest.approx(35.0)
    (legend,) = fig.legends
    assert "best floquet growth rate: y = 0.55" in [t.get_text() for t in legend.get_texts()]
    with pytest.raises(ParameterError, match="needs 2 objectives"):
        pareto_front(values[:, :1], names[:1], ["min"]).plot_matrix()
