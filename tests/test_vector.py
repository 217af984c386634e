"""The parametric step (cabctl.cab.vector): same motion as the constant-folded step, one
library per structure in a design sweep, clear errors."""

import dataclasses
import pickle
import warnings

import casadi as ca
import numpy as np
import pytest
from conftest import design

from cabctl import CabParams
from cabctl.cab.vector import (
    DampingRangeCab,
    cab_layout,
    cab_values,
    cab_vector,
    structure_key,
)
from cabctl.core.errors import CabDependentError, ParameterError
from cabctl.core.layout import Layout
from cabctl.excitation import Sine
from cabctl.sim.batch import sweep
from cabctl.sim.engine import get_engine
from cabctl.sim.settings import RunSettings
from controllers import ADD, LyapunovTriggered, Passive, SkyhookOnOff
from controllers.common import bounds
from controllers.protocol import damping_range

EXCITATION = Sine(amplitude_m=0.005, frequency_hz=0.9, pattern="torsion")
#: The reference runs of a design, on its own constant-folded step, evaluated by CasADi's
#: virtual machine: the same operations in the same order as the generated C (the chunk's C
#: loop and the virtual machine agree bit for bit, tests/test_codegen.py), without a compile
#: per design.
REFERENCE = RunSettings(compiled=False)


def run(engine, params, t_end=10.0):
    law = Passive()
    s0 = engine.initial_state(np.zeros(12), law, params=params)
    n = engine.control_steps(t_end)
    record, _, _ = engine.run(
        s0, EXCITATION, engine.parameter_vector(law, params), n, params=params
    )
    return record


@pytest.mark.parametrize(
    "cab",
    [
        design(CabParams.default(), 0.08, 1.25, "wide, stiff"),
        design(CabParams.default(), -0.06, 0.8, "narrow, soft"),
        design(CabParams.symmetric(), 0.05, 1.3, "symmetric, wide, stiff"),
    ],
    ids=lambda cab: cab.name,
)
@pytest.mark.slow
def test_parametric_step_moves_as_the_constant_one(cab):
    """One parametric engine per structure, built on the *base* cab, runs another design as
    that design's own constant-folded engine does, over 10 s. Tolerance: the two evaluate
    the same formulas in another order (products of inputs instead of folded constants),
    so they differ by round-off grown over 20 000 RK4 steps: 1e-10 of each state's peak
    (or 1e-3 of its group's largest, where symmetry keeps a motion at zero; measured up
    to 5e-12); the accelerations and forces are sums of kN preloads that
    cancel to small values, so their round-off relative to their peak is larger (measured
    up to 3e-10): 1e-8 of their peak."""
    base = CabParams.symmetric() if cab.name.startswith("symmetric") else CabParams.default()
    parametric = get_engine(base, parametric=True)
    constant = get_engine(cab, settings=REFERENCE)
    got, want = run(parametric, cab), run(constant, cab)
    assert got.shape == want.shape
    peak = np.abs(want).max(axis=0)
    # a motion that symmetry leaves at zero is round-off on both sides: it is measured
    # against its group's (positions, angles, velocities, rates), the outputs against 1e-3
    # of their unit at least (1 mm/s^2, 1 mN, 1 mm)
    floor = np.full_like(peak, 1e-3)
    for group in (slice(0, 3), slice(3, 6), slice(6, 9), slice(9, 12)):
        floor[group] = 1e-3 * peak[group].max()
    error = np.abs(got - want).max(axis=0) / np.maximum(peak, floor)
    assert error[:12].max() < 1e-10
    assert error.max() < 1e-8
    assert np.abs(got[:, :12]).max() > 1e-3  # the cab moved


@pytest.mark.slow
def test_design_sweep_compiles_once(tmp_path, monkeypatch):
    """N designs differing in stiffness and mount positions, a fresh cache: one compile
    (the metrics chunk of the one parametric engine), none for a second sweep; the
    metrics equal each design's own single-cab sweep on its constant-folded engine
    (1e-9: round-off, as above)."""
    monkeypatch.setenv("CABCTL_CACHE", str(tmp_path))
    monkeypatch.setattr("cabctl.sim.engine._ENGINES", {})
    base = CabParams.default()
    designs = [
        design(base, spread, stiffness, f"d{i}")
        for i, (spread, stiffness) in enumerate(
            [(-0.05, 0.8), (0.0, 1.0), (0.04, 1.2), (0.08, 1.4)]
        )
    ]
    result = sweep(designs, EXCITATION, t_end=2.0)
    assert result.info["compiles"] == 1
    assert result.info["libraries"] == 1
    assert result.info["engines"] == ["parametric"]
    again = sweep(designs[::-1], EXCITATION, t_end=2.0)
    assert again.info["compiles"] == 0
    for name, values in result.metrics.items():
        np.testing.assert_allclose(again.metrics[name][::-1], values, rtol=1e-12)
    roll = result.metrics["peak_roll_rad"]
    assert len(set(np.round(roll, 9))) == len(designs)  # the designs differ
    single = sweep(designs[2], EXCITATION, t_end=2.0, parametric=False, settings=REFERENCE)
    for name, values in result.metrics.items():
        np.testing.assert_allclose(values[2], single.metrics[name][0], rtol=1e-9)


@pytest.mark.slow
def test_structures_get_their_own_libraries():
    default, symmetric = CabParams.default(), CabParams.symmetric()
    assert structure_key(default) != structure_key(symmetric)
    assert cab_layout(default) != cab_layout(symmetric)
    same = design(default, 0.05, 1.2, "moved")
    assert structure_key(same) == structure_key(default)
    assert cab_layout(same) == cab_layout(default)
    assert not np.array_equal(cab_vector(same), cab_vector(default))
    result = sweep([default, symmetric, same], EXCITATION, t_end=0.5)
    assert result.info["libraries"] == 2
    engine = get_engine(default, parametric=True)
    assert engine is get_engine(same, parametric=True)  # one engine per structure
    assert engine is not get_engine(symmetric, parametric=True)


def test_bad_inputs_are_clear_errors():
    default, symmetric = CabParams.default(), CabParams.symmetric()
    engine = get_engine(default, parametric=True)
    with pytest.raises(ParameterError, match=r"structure .* differs"):
        engine.cab_vector(symmetric)
    with pytest.raises(ParameterError, match="compiled in"):
        get_engine(default).cab_vector(symmetric)
    with pytest.raises(ParameterError, match="lists of different lengths"):
        sweep([default, default], EXCITATION, [Passive(), Passive(), Passive()], t_end=0.5)
    with pytest.raises(ParameterError, match="no runs"):
        sweep([], EXCITATION, t_end=0.5)
    with pytest.raises(TypeError, match="expected a CabParams"):
        sweep([default, "default"], EXCITATION, t_end=0.5)
    with pytest.raises(ParameterError, match=r"params\[0\] .*x0.theta"):
        sweep([default, symmetric], EXCITATION, t_end=0.5, x0={"theta": 1.0})
    with pytest.raises(ParameterError, match="volume"):
        design(default, 0.0, 1e4, "no volume")  # the design itself is checked
    seen = DampingRangeCab(ca.SX.sym("k_min", 4), ca.SX.sym("k_max", 4))
    for name in ("damping_min", "damping_max", "mass", "positions"):  # numpy would read NaN
        with pytest.raises(CabDependentError, match=name):
            getattr(seen, name)
    with pytest.raises(CabDependentError, match="damping_min"):
        bounds(seen)
    k_min, k_max = damping_range(seen)  # the one way in: the symbols themselves
    assert str(k_min) == str(seen.symbolic_damping_range()[0]) and k_max.shape == (4, 1)


def with_range(cab: CabParams, k_min: float, k_max: float, name: str) -> CabParams:
    mounts = tuple(dataclasses.replace(m, damping_min=k_min, damping_max=k_max) for m in cab.mounts)
    return dataclasses.replace(cab, mounts=mounts, name=name)


@pytest.mark.slow
def test_on_off_laws_read_each_designs_damping_range_from_the_cab_vector():
    """An on-off law switches between each design's own k_min and its on state, and the
    raised fraction measures against each design's own range: on the one parametric
    engine, as on each design's constant-folded one (1e-9: round-off, as above)."""
    base = CabParams.default()
    designs = [
        with_range(design(base, 0.03, 1.0, "wide"), 300.0, 9000.0, "wide, soft range"),
        with_range(base, 1500.0, 6000.0, "narrow range"),
    ]
    metrics = ["peak_roll_rad", "max_mount_stroke_m", "k_z_raised_fraction"]
    for law in (SkyhookOnOff(), ADD()):
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # no fall-back to an engine per design
            shared = sweep(designs, EXCITATION, law, t_end=2.0, metrics=metrics)
        assert shared.info["engines"] == ["parametric"]
        own = sweep(
            designs,
            EXCITATION,
            law,
            t_end=2.0,
            metrics=metrics,
            parametric=False,
            settings=REFERENCE,
        )
        assert own.info["engines"] == ["constant", "constant"]
        for name in metrics:
            np.testing.assert_allclose(shared.metrics[name], own.metrics[name], rtol=1e-9)
        assert shared.metrics["k_z_raised_fraction"][0] != shared.metrics["k_z_raised_fraction"][1]


@pytest.mark.slow
def test_a_law_that_reads_the_cab_falls_back_to_an_engine_per_design():
    """The triggered law's energy functions come from the cab's linear model while its step
    is built: a design sweep warns and runs each design on its own constant-folded engine,
    with the metrics of each design's single run."""
    base = CabParams.default()
    designs = [design(base, s, 1.0, f"d{i}") for i, s in enumerate((-0.03, 0.05))]
    law = LyapunovTriggered()
    with pytest.warns(RuntimeWarning, match=r"reads the cab's .*one constant-folded engine"):
        result = sweep(designs, EXCITATION, law, t_end=1.0, settings=REFERENCE)
    assert result.info["engines"] == ["constant", "constant"]
    for i, d in enumerate(designs):
        alone = sweep(d, EXCITATION, law, t_end=1.0, settings=REFERENCE)
        for name, values in result.metrics.items():
            assert values[i] == alone.metrics[name][0], name


@dataclasses.dataclass(frozen=True)
class _ReadsTheRange(Passive):
    """A passive law whose step reads the damping range the old way, as numbers."""

    def symbolic_step(self, state, sensors, parameters, cab, period):
        from controllers.protocol import Step

        return Step(k_command=ca.DM(np.asarray(cab.damping_min, dtype=float)))


@pytest.mark.slow
def test_a_law_reading_the_range_as_numbers_falls_back_instead_of_reading_nan():
    """The parametric step's cab raises on ``damping_min`` (as numbers its symbols would be
    NaN, and the law would silently command k_min): the sweep falls back to an engine per
    design and the law commands each design's own k_min."""
    base = CabParams.default()
    designs = [with_range(base, k, 8000.0, f"k_min {k:g}") for k in (600.0, 2400.0)]
    with pytest.warns(RuntimeWarning, match="reads the cab's 'damping_min'"):
        result = sweep(designs, EXCITATION, _ReadsTheRange(), t_end=0.5, settings=REFERENCE)
    assert result.info["engines"] == ["constant", "constant"]
    assert result.metrics["peak_roll_rad"][0] > result.metrics["peak_roll_rad"][1]


def test_a_layout_packs_as_its_entries_say_however_often_and_after_pickling():
    """A layout makes its slices once (a sweep packs a vector per run): every pack is the
    entries raveled column-major in order, as a layout made afresh packs them, and a
    pickled layout (as worker processes get it) equals and hashes as its entries."""
    cab = design(CabParams.default(), 0.03, 1.1, "d")
    values = cab_values(cab)
    layout = cab_layout(cab)
    expected = np.concatenate(
        [np.atleast_1d(np.asarray(v, dtype=float)).ravel(order="F") for v in values.values()]
    )
    for _ in range(2):
        assert np.array_equal(layout.pack(values), expected)
    assert layout.size == expected.size and layout.names == tuple(values)
    fresh = Layout(layout.entries)
    copy = pickle.loads(pickle.dumps(layout))
    assert copy == layout == fresh and hash(copy) == hash(fresh)
    assert np.array_equal(copy.pack(values), expected)
    assert np.array_equal(cab_vector(cab, copy), cab_vector(cab))
    back = copy.unpack(expected)
    for name, value in values.items():
        assert np.array_equal(back[name], value)
    with pytest.raises(TypeError, match="names"):
        layout.pack({**values, "extra": 1.0})
    with pytest.raises(TypeError, match="shape"):
        layout.pack({**values, "mass": np.ones(2)})


def test_a_parametric_steps_cab_given_to_a_function_of_the_whole_cab_says_why():
    """``check_params`` (every function of a whole cab) tells a parametric step's stand-in
    cab from a wrong argument: CabDependentError for the former (the fallback to an engine
    per design reads it), TypeError naming ``params`` for the latter; no attribute of the
    stand-in is read."""
    import casadi as ca

    from cabctl.cab.params import check_params
    from cabctl.cab.vector import DampingRangeCab
    from cabctl.core.errors import CabDependentError

    stand_in = DampingRangeCab(ca.SX.sym("k_min", 4), ca.SX.sym("k_max", 4))
    with pytest.raises(CabDependentError, match=r"^reads the cab's numbers \(a function of"):
        check_params(stand_in)
    with pytest.raises(TypeError, match=r"^params = None: expected a CabParams"):
        check_params(None)
