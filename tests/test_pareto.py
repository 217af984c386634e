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
