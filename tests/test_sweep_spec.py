"""Sweep specs: names, values and samples, every value checked before any run."""

from __future__ import annotations

import numpy as np
import pytest

from cabctl import CabParams, ParameterError
from cabctl.sweep_spec import axis_values, latin_hypercube, load_spec, set_cab

CAB = CabParams.default()

SPEC = {
    "base": {"t_end": 5.0, "metrics": ["seat_weighted_rms_m_s2", "max_mount_stroke_m"]},
    "scenarios": {
        "road": "road:class=C,speed_kmh=60,seed=1",
        "heave": "sine:amplitude=0.035,frequency=1.32,pattern=heave",
    },
    "laws": {
        "skyhook": {"law": "SkyhookOnOff", "k_sky": 3000.0},
        "supervised": {"law": "LyapunovTriggered", "base": "SkyhookOnOff"},
    },
    "sweep": {
        "mounts.*.position.y": {"start": 0.55, "stop": 0.75, "num": 3},
        "mounts.*.spring.volume": [0.008, 0.012],
        "law.k_sky": [2000.0, 4000.0],
        "law.base.k_sky": [1500.0],
        "excitation.speed_kmh": [30, 90],
    },
}


def test_a_grid_spec_has_every_combination_and_realises_each_run():
    spec = load_spec(SPEC)
    assert len(spec.points) == 3 * 2 * 2 * 1 * 2
    runs = spec.runs()
    assert len(runs) == len(spec.points) * 2 * 2
    run = next(r for r in runs if r["scenario"] == "road" and r["law"] == "skyhook")
    params, excitation, law = spec.realise(run)
    ys = sorted(m.position[1] for m in params.mounts)
    assert ys == pytest.approx([-run["mounts.*.position.y"]] * 2 + [run["mounts.*.position.y"]] * 2)
    assert all(m.spring.volume == run["mounts.*.spring.volume"] for m in params.mounts)
    assert law.k_sky == run["law.k_sky"]
    assert excitation.speed_m_s == pytest.approx(run["excitation.speed_kmh"] / 3.6)
    sup = next(r for r in runs if r["law"] == "supervised" and r["scenario"] == "heave")
    _, sine, law = spec.realise(sup)
    assert law.base.k_sky == 1500.0 and sine.frequency_hz == 1.32  # no speed on a sine


def test_mount_selections_and_cab_numbers():
    front = set_cab(CAB, "mounts.front.damping_max", 9000.0)
    assert [m.damping_max == 9000.0 for m in front.mounts] == [
        m.position[0] > 0 for m in CAB.mounts
    ]
    one = set_cab(CAB, f"mounts.{CAB.mounts[2].name}.bump_stop.clearance", 0.04)
    assert [m.bump_stop.clearance for m in one.mounts].count(0.04) == 1
    assert set_cab(CAB, "inertia.xz", 55.0).inertia[2][0] == 55.0
    assert set_cab(CAB, "seat.z", -0.3).seat[2] == -0.3


def test_ranges_and_latin_hypercube():
    assert axis_values("a", {"start": 1, "stop": 100, "num": 3, "log": True}) == pytest.approx(
        (1, 10, 100)
    )
    assert axis_values("a", {"start": 0, "stop": 1, "step": 0.25}) == pytest.approx(
        (0, 0.25, 0.5, 0.75, 1)
    )
    samples = latin_hypercube({"a": (0.0, 1.0), "b": (10.0, 20.0)}, 50, seed=3)
    a = np.array([s["a"] for s in samples])
    b = np.array([s["b"] for s in samples])
    # one sample in each of the 50 strata of each quantity
    assert sorted(np.floor(a * 50).astype(int)) == list(range(50))
    assert sorted(np.floor((b - 10) / 10 * 50).astype(int)) == list(range(50))
    assert latin_hypercube({"a": (0.0, 1.0)}, 5, seed=3) == latin_hypercube({"a": (0.0, 1.0)}, 5, 3)


def test_a_sampled_spec():
    spec = load_spec(
        {
            "sweep": {"mass": {"low": 1100.0, "high": 1400.0}},
            "sample": {"n": 8, "seed": 2},
        }
    )
    assert len(spec.points) == 8
    assert all(1100 <= p["mass"] <= 1400 for p in spec.points)


@pytest.mark.parametrize(
    "change, match",
    [
        ({"sweep": {"masss": [1.0]}}, r"masss: not a swept cab quantity; expected one of mass"),
        ({"sweep": {"mounts.*.spring.volumes": [1.0]}}, "not a number of a mount; expected"),
        ({"sweep": {"mounts.middle.damping": [1.0]}}, "no such mount; expected one of"),
        ({"sweep": {"law.k_skyy": [1.0]}}, "no law of the spec has it; their numbers"),
        ({"sweep": {"excitation.colour": [1]}}, "no scenario's excitation has that key"),
        ({"sweep": {"mass": [1000.0, -5.0]}}, r"sweep point .*mass"),
        ({"sweep": {"mass": {"start": 1, "stop": 2}}}, "expected keys start, stop and num"),
        ({"laws": {"x": {"law": "Nope"}}}, "law = 'Nope'; expected one of"),
        ({"scenarios": {"r": "road:clas=C"}}, r"\[scenarios\] r"),
        ({"base": {"metrics": ["comfort"]}}, "comfort"),
        ({"bases": {}}, "unknown tables bases"),
        ({"sweep": {"mass": [1.0]}, "sample": {"n": 4}}, "with \\[sample\\], expected"),
    ],
)
def test_bad_specs_are_rejected_before_any_run(change, match):
    with pytest.raises(ParameterError, match=match):
        load_spec(change)


def test_a_base_cab_beside_the_spec_and_swept_excitation_values_keep_every_digit(tmp_path):
    sub = tmp_path / "study"
    sub.mkdir()
    CAB.save(sub / "cab.toml")
    spec_file = sub / "spec.toml"
    spec_file.write_text(
        '[base]\nparams = "cab.toml"\n[sweep]\n"excitation.speed_kmh" = [61.23456789]\n'
    )
    spec = load_spec(spec_file)  # read from elsewhere: the cab file is found beside it
    assert spec.base.mass == CAB.mass
    _, road, _ = spec.realise(spec.runs()[0])
    assert road.speed_m_s == pytest.approx(61.23456789 / 3.6, rel=1e-12)


def test_a_spec_file(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text('[sweep]\n"mounts.*.damping" = [1000.0, 2000.0]\n')
    assert len(load_spec(path).points) == 2
    (tmp_path / "bad.toml").write_text("[sweep\n")
    with pytest.raises(ParameterError, match="not valid TOML"):
        load_spec(tmp_path / "bad.toml")
    with pytest.raises(ParameterError, match="cannot read it"):
        load_spec(tmp_path / "missing.toml")
