"""Tuning a damper law (:mod:`cabctl.design.tune`): any law's numeric fields (a user's own
law, per-mount groups, the Floquet criterion of a constant-damping law), the presets of the
command line, the cab's objective against a dense brute-force grid, constraint handling, the
command line. The searches themselves are tested in ``tests/test_search.py``.

The cab runs are short (a few seconds of road) and coarse: what is tested is the search and
its bookkeeping, which do not depend on the horizon."""

from __future__ import annotations

import dataclasses
import json
import math
import os
import re
import subprocess
import sys
from typing import ClassVar

import casadi as ca
import numpy as np
import pytest

from cabctl import CabParams, ParameterError, SensorSet, simulate
from cabctl.design.scenarios import scenario
from cabctl.design.tune import (
    TunedParameter,
    TuneSetup,
    default_stroke_limit,
    preset,
    tune,
    tune_preset,
)
from cabctl.floquet import stability
from controllers import (
    ClippedLQ,
    ControlLaw,
    LyapunovBangBang,
    LyapunovTriggered,
    Passive,
    PassiveSoft,
    SkyhookOnOff,
    Step,
)
from controllers.estimators import BandLimitedEstimator, KalmanEstimator

CAB = CabParams.default()
#: A short road for the cab tests [s]: a_w against k_z is still unimodal on it (one change
#: of slope sign over a 76-point grid, measured), the property the tolerances rely on.
T_ROAD = 6.0


# ----------------------------------------------------------------------- on the cab
@pytest.fixture(scope="module")
def brute_force():
    """The truth: a dense grid over k_min .. k_max (76 points, 100 N s/m apart)."""
    return tune_preset(CAB, "passive", t_end=T_ROAD, instability=None, method="grid", points=76)


@pytest.mark.parametrize("method", ["refine", "brent"])
@pytest.mark.slow
def test_optimiser_agrees_with_a_dense_brute_force_grid(brute_force, method):
    """The same objective on a grid 100 N s/m apart: the grid's best lies within half a
    spacing of the true minimiser of this unimodal curve, the search's within its own
    final spacing (11.7 N s/m), so they differ by at most 50 + 11.7 N s/m; and the
    search's a_w is no worse than the grid's (it evaluates finer near the same minimum),
    within 1e-4 relative for Brent's last step."""
    grid = brute_force
    assert grid.info["spacing"] == [100.0] and grid.info["evaluations"] == 76
    result = tune_preset(CAB, "passive", t_end=T_ROAD, instability=None, method=method)
    k_grid, k_best = grid.optimum.values["k_z"], result.optimum.values["k_z"]
    assert abs(k_best - k_grid) <= 50.0 + result.info["spacing"][0]
    assert result.optimum.seat_weighted_rms_m_s2 <= grid.optimum.seat_weighted_rms_m_s2 * (1 + 1e-4)
    assert result.info["evaluations"] < 30  # against the brute force's 76
    assert grid.optimum.feasible and result.feasible


@pytest.mark.slow
def test_a_binding_stroke_limit_moves_the_optimum_to_the_boundary(brute_force):
    """A limit of 25 mm binds (the unconstrained optimum strokes 35 mm): the optimum moves
    up to where the stroke falls to the limit. The brute force's strokes locate that edge
    independently, to within its spacing: the optimum lies in the grid cell where the
    stroke crosses 25 mm, and strokes at least 99 % of the limit (the edge, not a point
    well inside)."""
    limit = 0.025
    grid = brute_force
    k, stroke = grid.trace.points[:, 0], grid.stroke_m
    assert grid.optimum.max_mount_stroke_m > limit  # unconstrained: the limit binds
    first_ok = k[np.argmax(stroke <= limit)]  # stroke falls with k_z on this grid
    result = tune_preset(CAB, "passive", t_end=T_ROAD, instability=None, stroke_limit_m=limit)
    k_opt = result.optimum.values["k_z"]
    assert result.feasible and result.optimum.stroke_ok
    assert first_ok - 100.0 <= k_opt <= first_ok
    assert 0.99 * limit <= result.optimum.max_mount_stroke_m <= limit
    assert k_opt > grid.optimum.values["k_z"] + 1000.0
    # the reported stroke is the one a recorded run of that law has
    run = simulate(CAB, result.road[0].excitation, Passive(k_z=k_opt), t_end=T_ROAD)
    assert run.metrics(["max_mount_stroke_m"])["max_mount_stroke_m"] == pytest.approx(
        result.optimum.max_mount_stroke_m, rel=1e-9
    )


def test_an_infeasible_stroke_limit_is_said_not_answered():
    """5 mm cannot be met (k_max strokes 20 mm on this road): ``feasible`` is False, the
    optimum row is the least violating point (the stiffest damper) and
    ``require_feasible`` raises with the limit and the best stroke found."""
    result = tune_preset(
        CAB, "passive", t_end=3.0, instability=None, stroke_limit_m=0.005, points=4, rounds=1
    )
    assert not result.feasible and not result.optimum.feasible
    assert result.optimum.values["k_z"] == pytest.approx(8000.0)
    assert "NO FEASIBLE POINT" in result.table()
    assert result.to_dict()["feasible"] is False
    with pytest.raises(ParameterError, match=r"stroke_limit_m = 0\.005 \[m\] not reached"):
        result.require_feasible()


@pytest.mark.slow
def test_floquet_constraint_binds_at_the_multiplier_limit():
    """Asking for |mu|max <= 0.5 on the parametric roll (0.54 at 3000, 0.49 at 3500 N s/m)
    moves the optimum above the unconstrained 2.2 kN s/m to the edge: Floquet at the
    optimum meets the limit, a spacing below it does not."""
    result = tune_preset(CAB, "passive", t_end=T_ROAD, max_multiplier=0.5, points=11, rounds=5)
    k_opt = result.optimum.values["k_z"]
    sine = scenario("parametric_roll", CAB).excitation
    assert result.feasible and 3000.0 < k_opt < 3500.0
    assert result.optimum.stability <= 0.5
    spacing = result.info["spacing"][0]
    below = stability(CAB, sine, k_opt - spacing, settle_periods=10)
    assert below.max_multiplier > 0.5
    assert result.stability.kind == "floquet"
    assert result.default.stability == pytest.approx(0.474, abs=1e-3)  # the cab's own k_z
    assert result.info["floquet_orbits"] >= result.info["evaluations"]


@pytest.mark.slow
def test_skyhook_stability_by_simulation():
    """Skyhook's stability is judged by a run of the parametric roll: k_sky = k_min lets
    the roll grow past twice its start (2 mrad), the others hold it; the peak roll
    reported is the one a recorded run of the optimum has."""
    result = tune_preset(
        CAB, "skyhook", t_end=4.0, instability_t_end=20.0, points=4, rounds=1, threads=2
    )
    assert result.stability.kind == "simulation"
    assert result.stability.limit == pytest.approx(2e-3)
    k = result.trace.points[:, 0]
    soft = np.isclose(k, 500.0)
    assert result.stability_values[soft][0] > 2e-3
    assert np.all(result.stability_values[~soft] <= 2e-3)
    assert result.default.values == {"k_sky": 8000.0}
    case = result.stability.case
    run = simulate(CAB, case.excitation, result.optimum.law, t_end=case.t_end, x0=case.x0)
    assert run.metrics(["peak_roll_rad"])["peak_roll_rad"] == pytest.approx(
        result.optimum.stability, rel=1e-9
    )
    assert isinstance(result.optimum.law, SkyhookOnOff)


def test_skyhook_tuned_in_vector_lanes_finds_the_one_run_paths_points():
    """``lanes=True`` runs every point's road and instability runs in the processor's
    vector lanes: the same points, their values within the lanes' 1e-12, the same
    optimum; ``info["lanes"]`` says how many ran per call."""
    from cabctl.sim.codegen import c_compiler
    from cabctl.sim.lanes import lane_width

    if c_compiler() is None or lane_width() < 2:
        pytest.skip("no vector lanes on this machine")
    how = {"t_end": 2.0, "instability_t_end": 4.0, "method": "grid", "points": 5}
    one = tune_preset(CAB, "skyhook", lanes=False, **how)
    lanes = tune_preset(CAB, "skyhook", lanes=True, **how)
    assert (one.info["lanes"], lanes.info["lanes"]) == (1, lane_width())
    np.testing.assert_array_equal(lanes.trace.points, one.trace.points)
    np.testing.assert_allclose(lanes.trace.objective, one.trace.objective, rtol=1e-12)
    np.testing.assert_allclose(lanes.stability_values, one.stability_values, rtol=1e-12)
    assert lanes.optimum.values == one.optimum.values


@pytest.mark.slow
def test_triggered_thresholds_keep_release_below_alarm():
    """The triggered law's three thresholds: every point evaluated has release <= alarm
    (its latch needs it), the default is the law's own (0.9, 0.25, 0.2)."""
    result = tune_preset(CAB, "triggered", t_end=4.0, instability=None, points=3, rounds=1)
    names = result.names
    assert names == ("alarm_level", "release_level", "drift_per_s")
    x = result.trace.points
    assert np.all(x[:, 1] <= x[:, 0])
    assert result.default.values == {
        "alarm_level": 0.9,
        "release_level": 0.25,
        "drift_per_s": 0.2,
    }
    assert isinstance(result.optimum.law, LyapunovTriggered)
    assert result.optimum.law.alarm_level == result.optimum.values["alarm_level"]


def test_per_axle_seeds_and_the_result_object():
    """Per axle: two parameters, front and rear mounts set apart; a_w averaged over the
    seeds and the stroke their largest; the JSON summary and the figure."""
    result = tune_preset(
        CAB,
        "passive",
        per_axle=True,
        seeds=[1, 2],
        t_end=3.0,
        instability=None,
        points=3,
        rounds=1,
    )
    assert result.names == ("k_z_front", "k_z_rear")
    assert result.default.values == {"k_z_front": 4800.0, "k_z_rear": 2300.0}
    assert result.label == "passive" and result.to_dict()["law"] == "passive"
    law = result.optimum.law
    k = law.parameters(CAB)["k_z"]
    assert k[0] == k[1] == result.optimum.values["k_z_front"]
    assert k[2] == k[3] == result.optimum.values["k_z_rear"]
    assert [c.excitation.seed for c in result.road] == [1, 2]
    runs = [simulate(CAB, c.excitation, law, t_end=3.0) for c in result.road]
    metrics = [r.metrics(["seat_weighted_rms_m_s2", "max_mount_stroke_m"]) for r in runs]
    assert result.optimum.seat_weighted_rms_m_s2 == pytest.approx(
        np.mean([m["seat_weighted_rms_m_s2"] for m in metrics]), rel=1e-9
    )
    assert result.optimum.max_mount_stroke_m == pytest.approx(
        max(m["max_mount_stroke_m"] for m in metrics), rel=1e-9
    )
    doc = json.loads(json.dumps(result.to_dict(), allow_nan=False))
    assert doc["optimum"]["values"] == result.optimum.values
    assert len(doc["evaluations"]) == result.info["evaluations"] == len(result.trace)
    assert result.info["road_runs"] == 2 * (result.info["evaluations"] + 1)  # and the default
    fig = result.plot()
    labels = {ax.get_xlabel() for ax in fig.axes} | {ax.get_ylabel() for ax in fig.axes}
    assert {"k_z_front [N s/m]", "k_z_rear [N s/m]", "largest stroke [mm]"} <= labels
    assert "seat a_w [m/s²]" in labels


def test_default_stroke_limit_is_the_free_stroke():
    assert default_stroke_limit(CAB) == pytest.approx(0.035)


PRESET_BAD_INPUT = {
    "unknown preset": ({"name": "semi"}, r"preset = 'semi': must be one of passive, skyhook"),
    "unknown method": ({"method": "newton"}, r"method = 'newton': must be one of refine"),
    "negative stroke limit": (
        {"stroke_limit_m": -0.01},
        r"stroke_limit_m = -0\.01 \[m\]: must be positive",
    ),
    "bounds reversed": (
        {"bounds": {"k_z": (6000.0, 1000.0)}},
        r"bounds\[k_z\] = \(6000, 1000\) \[N s/m\]: low must be below high",
    ),
    "unknown bound": ({"bounds": {"k_zz": (1, 2)}}, r"bounds name = 'k_zz'.*did you mean 'k_z'"),
    "negative bound": (
        {"bounds": {"k_z": (-1.0, 2.0)}},
        r"bounds\[k_z\] low = -1\.0 \[N s/m\]: must not be negative",
    ),
    "skyhook above k_max": (
        {"name": "skyhook", "bounds": {"k_sky": (500.0, 9000.0)}},
        r"bounds\[k_sky\] high = 9000 \[N s/m\]: above the dampers' k_max",
    ),
    "unparsable road": ({"road": "road:class=Z"}, r"road\.class = 'Z': must be one of A"),
    "neither scenario nor spec": (
        {"road": "random_raod"},
        r"road = 'random_raod': neither a scenario .* did you mean 'random_road'",
    ),
    "seeds on a sine": (
        {"road": "sine:amplitude=0.005,frequency=1", "seeds": [1]},
        r"seeds = \[1\]: the road .* is not a random road",
    ),
    "a seed twice": ({"seeds": [1, 1]}, r"seeds = \[1, 1\]: a seed given twice"),
    "Floquet on a road": (
        {"instability": "random_road"},
        r"instability = 'random_road': .*needs a periodic excitation",
    ),
    "brent in 2-D": (
        {"per_axle": True, "method": "brent"},
        r"method = 'brent': tunes one parameter, here 2 \(k_z_front, k_z_rear\)",
    ),
    "triggered per axle": ({"name": "triggered", "per_axle": True}, r"per_axle = True: only"),
    "alarm level zero": (
        {"name": "triggered", "bounds": {"alarm_level": (0.0, 1.0)}},
        r"bounds\[alarm_level\] low = 0 \[-\]: alarm_level must be positive",
    ),
    "per axle not a flag": ({"per_axle": "yes"}, r"per_axle = 'yes': expected True or False"),
    "one grid point": ({"points": 1}, r"points = 1 \[-\]: must be 2 \.\. 101"),
    "rounds not a number": ({"rounds": 2.5}, r"rounds = 2\.5: expected a whole number"),
    "negative roll limit": (
        {"name": "skyhook", "roll_limit_rad": -1e-3},
        r"roll_limit_rad = -0\.001 \[rad\]: must be positive",
    ),
    "zero multiplier": ({"max_multiplier": 0.0}, r"max_multiplier = 0\.0 \[-\]: must be positive"),
}


@pytest.mark.parametrize(
    ("kwargs", "match"), PRESET_BAD_INPUT.values(), ids=PRESET_BAD_INPUT.keys()
)
def test_preset_bad_input_names_field_value_and_unit(kwargs, match):
    with pytest.raises(ParameterError, match=match):
        tune_preset(CAB, **{"name": "passive", **kwargs})


# ------------------------------------------------------------------ any law, any fields
@dataclasses.dataclass(frozen=True)
class RollRateDamper(ControlLaw):
    """A user's law: k_z = k_min + gain |omega_x| on every mount (semi-active)."""

    gain: float = 1e5  # [N s/m per rad/s]

    numeric_fields: ClassVar = ("gain",)
    label = "roll-rate damper"

    def parameters(self, cab):
        return {"gain": self.gain, "k_min": cab.damping_min}

    def symbolic_step(self, state, sensors, parameters, cab, period):
        return Step(
            k_command=parameters["k_min"] + parameters["gain"] * ca.fabs(sensors["omega_x"])
        )


@dataclasses.dataclass(frozen=True)
class AxleDampers(ControlLaw):
    """A user's law of constant damping: k_front on the front mounts, k_rear on the rear
    (semi-active: the engine clips them to k_min .. k_max)."""

    k_front: float = 3000.0  # [N s/m]
    k_rear: float = 2000.0  # [N s/m]

    numeric_fields: ClassVar = ("k_front", "k_rear")

    def parameters(self, cab):
        return {"k_front": self.k_front, "k_rear": self.k_rear}

    def symbolic_step(self, state, sensors, parameters, cab, period):
        front, rear = parameters["k_front"], parameters["k_rear"]
        return Step(k_command=ca.vertcat(front, front, rear, rear))


@pytest.mark.slow
def test_a_users_law_is_tuned_end_to_end():
    """A law defined here, tuned on a short road: its command depends on the roll rate, so
    its stability is simulated; the optimum is a law of its own class with the tuned gain,
    every candidate shares the given law's structure (one compiled step), and the numbers
    reported for the optimum are those of recorded runs of it."""
    law = RollRateDamper()
    unit = "N s/m per rad/s"
    result = tune(
        CAB,
        law,
        {"gain": (0.0, 4e5)},
        units={"gain": unit},
        t_end=3.0,
        instability_t_end=10.0,
        points=3,
        rounds=1,
    )
    assert result.parameters == (TunedParameter("gain", unit, 0.0, 4e5, 1e5, "gain", None),)
    assert result.label == "roll-rate damper" and result.stability.kind == "simulation"
    assert result.default.law is law and result.default.values == {"gain": 1e5}
    best = result.optimum.law
    assert isinstance(best, RollRateDamper) and best.gain == result.optimum.values["gain"]
    assert result.info["evaluations"] == len(result.trace) >= 3
    keys = {dataclasses.replace(law, gain=float(g)).structure_key() for (g,) in result.trace.points}
    assert keys == {law.structure_key()}
    road = simulate(CAB, result.road[0].excitation, best, t_end=3.0)
    metrics = road.metrics(["seat_weighted_rms_m_s2", "max_mount_stroke_m"])
    assert result.optimum.seat_weighted_rms_m_s2 == pytest.approx(
        metrics["seat_weighted_rms_m_s2"], rel=1e-9
    )
    assert result.optimum.max_mount_stroke_m == pytest.approx(
        metrics["max_mount_stroke_m"], rel=1e-9
    )
    case = result.stability.case
    run = simulate(CAB, case.excitation, best, t_end=case.t_end, x0=case.x0)
    assert run.metrics(["peak_roll_rad"])["peak_roll_rad"] == pytest.approx(
        result.optimum.stability, rel=1e-9
    )
    assert f"gain [{unit}]" in result.table().splitlines()[1]
    doc = json.loads(json.dumps(result.to_dict(), allow_nan=False))
    assert doc["law"] == "roll-rate damper" and doc["parameters"][0]["unit"] == unit


@pytest.mark.slow
def test_a_law_of_constant_damping_is_judged_by_floquet():
    """A user's law whose command depends on its parameters alone gets the Floquet
    criterion, at the damping the engine applies: the law's command clipped to k_min ..
    k_max (its k_rear = 0 is the cab at k_min on the rear mounts)."""
    result = tune(
        CAB,
        AxleDampers(),
        {"k_rear": (0.0, 4000.0)},
        units={"k_rear": "N s/m"},
        t_end=2.0,
        points=3,
        rounds=0,
    )
    assert result.stability.kind == "floquet" and result.info["floquet_orbits"] >= 4
    sine = scenario("parametric_roll", CAB).excitation
    k_min = CAB.damping_min[2]
    for k_rear, multiplier in zip(result.trace.points[:, 0], result.stability_values, strict=True):
        k = max(k_rear, k_min)  # clipped as the engine clips it
        expected = stability(CAB, sine, (3000.0, 3000.0, k, k), settle_periods=10)
        assert multiplier == expected.max_multiplier
    assert result.trace.points[0, 0] == 0.0


def test_per_mount_groups_of_a_field():
    """``k_z_rear`` alone: the rear mounts take the tuned value, the front keep the law's
    own (the cab's 4800 N s/m); the law as given is a point of this space (the cab's rear
    2300 N s/m)."""
    result = tune(
        CAB,
        Passive(),
        {"k_z_rear": (500.0, 4000.0)},
        units={"k_z": "N s/m"},
        t_end=2.0,
        instability=None,
        points=3,
        rounds=0,
    )
    (p,) = result.parameters
    assert (p.name, p.unit, p.law_field, p.mounts, p.default) == (
        "k_z_rear",
        "N s/m",
        "k_z",
        (2, 3),
        2300.0,
    )
    k = np.array(result.optimum.law.parameters(CAB)["k_z"])
    assert np.array_equal(k, [4800.0, 4800.0, *[result.optimum.values["k_z_rear"]] * 2])
    assert result.default.values == {"k_z_rear": 2300.0}


def test_presets_are_a_law_bounds_and_units():
    """The command line's named problems are plain tune arguments."""
    assert preset("passive", CAB, per_axle=True) == TuneSetup(
        "passive",
        Passive(),
        {"k_z_front": (500.0, 8000.0), "k_z_rear": (500.0, 8000.0)},
        {"k_z": "N s/m"},
    )
    assert preset("skyhook", CAB, bounds={"k_sky": (2000, 6000)}) == TuneSetup(
        "skyhook", SkyhookOnOff(), {"k_sky": (2000.0, 6000.0)}, {"k_sky": "N s/m"}
    )
    setup = preset("triggered", CAB, bounds={"drift_per_s": (0.1, 0.5)})
    assert setup.law == LyapunovTriggered()
    assert setup.bounds == {
        "alarm_level": (0.05, 3.0),
        "release_level": (0.0, 1.0),
        "drift_per_s": (0.1, 0.5),
    }
    assert setup.units == {"alarm_level": "-", "release_level": "-", "drift_per_s": "1/s"}


GAIN = {"units": {"gain": "N s/m per rad/s"}}
SKY = {"units": {"k_sky": "N s/m"}}
GENERIC_BAD_INPUT = {
    "not a law": (
        "passive",
        {"k_z": (1, 2)},
        {},
        r"law = 'passive': expected a control law .*use tune_preset\(params, 'passive'\)",
    ),
    "a law without numeric fields": (
        PassiveSoft(),
        {"k_z": (1, 2)},
        {},
        r"law = passive soft \(PassiveSoft\): it has no numeric fields to tune",
    ),
    "nothing to tune": (
        SkyhookOnOff(),
        {},
        {},
        r"bounds = \{\}: nothing to tune; .* \(k_sky\)",
    ),
    "bounds not a mapping": (
        SkyhookOnOff(),
        [("k_sky", (1, 2))],
        {},
        r"bounds = \[.*\]: expected a mapping name -> \(low, high\)",
    ),
    "wrong field name": (
        SkyhookOnOff(),
        {"k_skyy": (500, 8000)},
        {},
        r"bounds name = 'k_skyy': must be one of k_sky, k_sky_front, .*did you mean 'k_sky'",
    ),
    "a structural field": (
        LyapunovTriggered(),
        {"lyapunov": (0, 1)},
        {},
        r"bounds name = 'lyapunov': lyapunov = 'energy' is a structural field of "
        r"Lyapunov-triggered \(LyapunovTriggered\), not one of its numeric fields",
    ),
    "a matrix field": (
        LyapunovBangBang(Q=np.eye(12)),
        {"Q": (0, 1)},
        {},
        r"bounds name = 'Q': Q of .* holds \(12, 12\) values \[\?\], not a number or one",
    ),
    "a group of a field that is one number": (
        LyapunovTriggered(),
        {"alarm_level_front": (0.1, 1)},
        {},
        r"bounds name = 'alarm_level_front': alarm_level of .* does not reach its step as one "
        r"value per mount",
    ),
    "a group of a field the law takes as one value": (
        LyapunovTriggered(),
        {"k_high_rear": (500, 8000)},
        {},
        r"bounds name = 'k_high_rear': .* takes k_high as one value, not one per mount",
    ),
    "a field and its group": (
        Passive(),
        {"k_z": (500, 8000), "k_z_front": (500, 8000)},
        {"units": {"k_z": "N s/m"}},
        r"bounds\[k_z_front\]: sets k_z where bounds\[k_z\] does too",
    ),
    "reversed": (
        RollRateDamper(),
        {"gain": (5e5, 1e5)},
        GAIN,
        r"bounds\[gain\] = \(500000, 100000\) \[N s/m per rad/s\]: low must be below high",
    ),
    "empty": (
        SkyhookOnOff(),
        {"k_sky": (3000, 3000)},
        SKY,
        r"bounds\[k_sky\] = \(3000, 3000\) \[N s/m\]: low must be below high",
    ),
    "infinite": (
        SkyhookOnOff(),
        {"k_sky": (500, math.inf)},
        SKY,
        r"bounds\[k_sky\] high = inf \[N s/m\]: must be finite",
    ),
    "not a number": (
        SkyhookOnOff(),
        {"k_sky": (math.nan, 8000)},
        SKY,
        r"bounds\[k_sky\] low = nan \[N s/m\]: must be finite",
    ),
    "text": (
        SkyhookOnOff(),
        {"k_sky": ("low", 8000)},
        SKY,
        r"bounds\[k_sky\] low = 'low': expected a number \[N s/m\]",
    ),
    "not a pair": (
        SkyhookOnOff(),
        {"k_sky": 8000},
        SKY,
        r"bounds\[k_sky\] = 8000 \[N s/m\]: expected \(low, high\)",
    ),
    "unit not given": (
        RollRateDamper(),
        {"gain": (5e5, 1e5)},
        {},
        r"bounds\[gain\] = \(500000, 100000\) \[\?\]: low must be below high",
    ),
    "unit of another field": (
        SkyhookOnOff(),
        {"k_sky": (500, 8000)},
        {"units": {"k_skk": "N s/m"}},
        r"units name = 'k_skk': must be one of k_sky; did you mean 'k_sky'",
    ),
    "no point the law accepts": (
        LyapunovTriggered(),
        {"alarm_level": (0.05, 0.1), "release_level": (0.5, 1.0)},
        {},
        r"tune: no valid point on the coarse grid \(nothing was evaluated\); "
        r"Lyapunov-triggered \(LyapunovTriggered\) refuses alarm_level = 0\.05, "
        r"release_level = 0\.5: release_level = 0\.5 \[-\] exceeds alarm_level",
    ),
}


@pytest.mark.parametrize(
    ("law", "bounds", "kwargs", "match"),
    GENERIC_BAD_INPUT.values(),
    ids=GENERIC_BAD_INPUT.keys(),
)
def test_bad_fields_and_bounds_name_field_value_and_unit(law, bounds, kwargs, match):
    with pytest.raises(ParameterError, match=match):
        tune(CAB, law, bounds, instability=None, t_end=1.0, points=2, rounds=0, **kwargs)


# ---------------------------------------------------------------------- command line
def run_cli(*args, **kwargs) -> subprocess.CompletedProcess:
    env = {**os.environ, "MPLBACKEND": "Agg"}
    return subprocess.run(
        [sys.executable, "-m", "cabctl", "tune", *map(str, args)],
        capture_output=True,
        text=True,
        timeout=300,
        env=env,
        **kwargs,
    )


QUICK = ("--t-end", "3", "--points", "5", "--rounds", "1")


@pytest.mark.slow
def test_cli_writes_the_figure_and_the_summary(tmp_path):
    out = tmp_path / "tuned"
    res = run_cli("passive", *QUICK, "--json", "--out", out)
    assert res.returncode == 0, res.stderr
    doc = json.loads(res.stdout)
    assert json.loads((out / "tune.json").read_text()) == doc
    assert (out / "tune.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert doc["law"] == "passive" and doc["feasible"] is True
    assert doc["stability"]["kind"] == "floquet"
    assert doc["optimum"]["stable"] and doc["optimum"]["stroke_ok"]
    assert set(doc["info"]) >= {"evaluations", "road_runs", "floquet_orbits", "seconds"}


@pytest.mark.slow
def test_cli_prints_the_table():
    res = run_cli("skyhook", *QUICK, "--no-stability", "--bounds", "2000:6000")
    assert res.returncode == 0, res.stderr
    lines = res.stdout.splitlines()
    assert lines[0].startswith("tune skyhook: a_w on random_road (3 s)")
    assert "stability not checked" in lines[0]
    assert any(line.startswith("default ") and "8000" in line for line in lines)
    assert any(line.startswith("optimum ") for line in lines)
    assert "points" in lines[-1] and "against the default" in lines[-1]


CLI_ERRORS = {
    "unknown law": (["semi"], r"^error: law 'semi': unknown law 'semi'; expected one of passive"),
    "negative stroke limit": (
        ["passive", "--stroke-limit", "-0.01"],
        r"^error: --stroke-limit = -0\.01 \[m\]: must be positive$",
    ),
    "bounds reversed": (
        ["passive", "--bounds", "k_z=8000:500"],
        r"^error: bounds\[k_z\] = \(8000, 500\) \[N s/m\]: low must be below high",
    ),
    "bounds unparsable": (["passive", "--bounds", "k_z=1:x"], r"^error: --bounds 'k_z=1:x'"),
    "unparsable spec": (
        ["passive", "--road", "road:speed_kmh=fast"],
        r"^error: .*speed_kmh.*fast",
    ),
    "both stability options": (
        ["passive", "--no-stability", "--instability", "parametric_roll"],
        r"^error: argument --instability: not allowed with argument --no-stability$",
    ),
    "infeasible": (
        ["passive", "--stroke-limit", "0.002", "--no-stability", *QUICK],
        r"^error: tune passive: no feasible point in k_z 500 \.\. 8000 \[N s/m\]; "
        r"stroke_limit_m = 0\.002 \[m\] not reached",
    ),
}


@pytest.mark.parametrize(("args", "match"), CLI_ERRORS.values(), ids=CLI_ERRORS.keys())
def test_cli_bad_input_is_one_error_line_and_nothing_written(tmp_path, args, match):
    """Exit status 2, one ``error:`` line, no traceback, ``--out`` untouched (here it does
    not exist before and must not after); as ``tests/test_cli_errors.py`` checks for every
    command."""
    out = tmp_path / "out"
    res = run_cli(*args, "--out", out)
    assert res.returncode == 2, res.stderr
    assert "Traceback" not in res.stderr
    lines = res.stderr.splitlines()
    assert len(lines) == 1 and re.search(match, lines[0]), res.stderr
    assert not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == []  # no temporary folder either
    assert res.stdout == ""


def test_tune_is_deterministic():
    """Same inputs, same evaluations, bit for bit (fixed seeds and grids, no random step)."""
    a, b = (
        tune_preset(CAB, "passive", t_end=2.0, instability=None, points=4, rounds=2)
        for _ in range(2)
    )
    assert np.array_equal(a.trace.points, b.trace.points)
    assert np.array_equal(a.trace.objective, b.trace.objective)
    assert math.isfinite(a.info["seconds"])


def test_tune_reports_its_evaluations_to_a_progress_callback():
    calls = []
    result = tune(
        CAB,
        SkyhookOnOff(),
        {"k_sky": (500.0, 8000.0)},
        instability=None,
        t_end=0.5,
        points=3,
        rounds=1,
        progress=lambda done, total: calls.append((done, total)),
    )
    dones = [d for d, _ in calls]
    assert dones == sorted(dones) and all(d <= t for d, t in calls)
    # a road run per point, no stability check: the coarse grid of 3 + 2 new + the default
    assert calls[0] == (3, 3 + 2 + 1)
    assert calls[-1] == (len(result.trace) + 1, len(result.trace) + 1)


# ------------------------------------------------------------------------- on sensors
def test_tune_on_no_sensors_or_the_ideal_set_is_the_search_without_them():
    """None and the ideal set leave every candidate as it is: the same trace bit for bit."""
    kwargs = dict(t_end=1.0, instability=None, method="grid", points=3)
    bounds = {"k_sky": (1000.0, 5000.0)}
    plain = tune(CAB, SkyhookOnOff(), bounds, **kwargs)
    for sensors in (None, SensorSet.ideal()):
        other = tune(CAB, SkyhookOnOff(), bounds, sensors=sensors, **kwargs)
        np.testing.assert_array_equal(other.trace.objective, plain.trace.objective)
        np.testing.assert_array_equal(other.stroke_m, plain.stroke_m)
        assert other.optimum == plain.optimum and "sensors" not in other.info


@pytest.mark.slow
def test_tune_on_sensors_runs_every_candidate_on_them():
    """Each candidate is the law itself (``dataclasses.replace``) run on the sensors and the
    estimator: the optimum's numbers are simulate's on them, and the default estimator of
    skyhook (band-limited) is what ran unless another is given."""
    sensors = SensorSet.default(seed=9)
    kwargs = dict(road="road:class=C,speed_kmh=60,seed=3", t_end=1.5, method="grid", points=3)
    result = tune(
        CAB,
        SkyhookOnOff(),
        {"k_sky": (1000.0, 5000.0)},
        sensors=sensors,
        instability=None,
        **kwargs,
    )
    law = result.optimum.law
    assert type(law) is SkyhookOnOff and law == dataclasses.replace(
        SkyhookOnOff(), **result.optimum.values
    )
    assert result.info["sensors"] == {
        "channels": list(sensors.channel_names()),
        "seed": 9,
        "estimator": "BandLimitedEstimator",
    }
    run = simulate(CAB, result.road[0].excitation, law, t_end=1.5, sensors=sensors)
    m = run.metrics(["seat_weighted_rms_m_s2", "max_mount_stroke_m"])
    assert result.optimum.seat_weighted_rms_m_s2 == pytest.approx(
        m["seat_weighted_rms_m_s2"], rel=1e-12
    )
    assert result.optimum.max_mount_stroke_m == pytest.approx(m["max_mount_stroke_m"], rel=1e-12)
    ideal = simulate(CAB, result.road[0].excitation, law, t_end=1.5).metrics(
        ["seat_weighted_rms_m_s2"]
    )
    assert ideal["seat_weighted_rms_m_s2"] != m["seat_weighted_rms_m_s2"]
    kalman = tune(
        CAB,
        SkyhookOnOff(),
        {"k_sky": (1000.0, 5000.0)},
        sensors=sensors,
        estimator=KalmanEstimator(),
        instability=None,
        **kwargs,
    )
    assert kalman.info["sensors"]["estimator"] == "KalmanEstimator"
    assert not np.array_equal(kalman.trace.objective, result.trace.objective)


def test_tune_rejects_sensors_that_are_not_a_set_and_a_law_its_estimator_cannot_feed():
    with pytest.raises(ParameterError, match=r"sensors = 'default': expected a cabctl\.SensorSet"):
        tune(CAB, SkyhookOnOff(), {"k_sky": (1000.0, 5000.0)}, sensors="default")
    with pytest.raises(TypeError, match="BandLimitedEstimator does not estimate"):
        tune(
            CAB,
            ClippedLQ(),
            {"stroke_scale": (0.01, 0.05)},
            sensors=SensorSet.default(),
            estimator=BandLimitedEstimator(),
        )
