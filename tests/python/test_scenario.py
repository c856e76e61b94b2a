"""Scenario validation: every shipped file loads; each class of bad input is rejected with a
message naming the key (dotted path), the value and the allowed range, before anything runs."""

from __future__ import annotations

import copy

import pytest

from mecanav import scenario
from mecanav.errors import InputError

BASE = {
    "robot": "reference",
    "route": {"goal": [2.0, 0.0, 0.0]},
}


def _bad(data, key, *fragments):
    with pytest.raises(InputError) as ei:
        scenario.validate(data)
    assert ei.value.name == key
    msg = str(ei.value)
    assert key in msg
    for f in fragments:
        assert f in msg, (f, msg)
    return ei.value


def _with(path, value, base=BASE):
    d = copy.deepcopy(base)
    cur = d
    parts = path.split(".")
    for p in parts[:-1]:
        cur = cur.setdefault(p, {})
    cur[parts[-1]] = value
    return d


def test_every_shipped_scenario_validates():
    names = {p.stem for p in scenario.shipped()}
    assert {"default", "straight", "strafe", "l_route", "square", "slippery_patch", "slippery_side"} <= names
    for p in scenario.shipped():
        sc = scenario.load(p)
        assert sc.mode in scenario.MODES
        assert len(sc.waypoints) >= 1


def test_default_scenario_is_default_toml():
    assert scenario.load(None).path.name == "default.toml"


def test_defaults_filled_in():
    d = scenario.validate(copy.deepcopy(BASE))
    assert d["controller"] == {"mode": "nested", "position_hz": 100, "rpm_hz": 1000, "plant_hz": 10000,
                               "uart_baud": 250000, "arithmetic": "float", "traction": False}  # the firmware's link (robots/controller.toml)
    assert d["route"]["waypoints"] == [[2.0, 0.0, 0.0]]
    assert d["floor"] == {"mu": 0.7, "patch": []}


def test_unknown_keys_named_with_dotted_path():
    _bad(_with("controller.speed", 3), "controller.speed", "unknown key", "mode")
    _bad(_with("colour", "red"), "colour", "unknown key")
    d = _with("floor.patch", [{"x_min_m": 0, "x_max_m": 1, "y_min_m": 0, "y_max_m": 1, "mu": 0.2, "muu": 1}])
    _bad(d, "floor.patch[0].muu", "unknown key")
    _bad(_with("route.goal", {"x_m": 1, "z_m": 2}), "route.goal.z_m", "unknown key")
    _bad(_with("gains.kp", 1.0), "gains.kp", "unknown key", "rpm_kp")


def test_wrong_types_named():
    _bad(_with("speeds.v_max_mps", "fast"), "speeds.v_max_mps", "'fast'", "a number", "str")
    _bad(_with("controller.position_hz", 100.5), "controller.position_hz", "an integer")
    _bad(_with("speeds.v_max_mps", True), "speeds.v_max_mps", "a number")
    _bad(_with("controller.mode", 3), "controller.mode", "'open'", "'nested-slip'")
    _bad(_with("robot", 7), "robot", "robot name")
    _bad(_with("start", 5), "start", "a table")
    _bad(_with("route.goal", "home"), "route.goal", "pose")


def test_out_of_range_values_named_with_range():
    e = _bad(_with("speeds.v_max_mps", 50.0), "speeds.v_max_mps", "50", "0 <", "<= 5")
    assert e.value == 50.0
    _bad(_with("speeds.v_max_mps", 0.0), "speeds.v_max_mps", "0 <")
    _bad(_with("floor.mu", -0.1), "floor.mu", "-0.1")
    _bad(_with("seed", -1), "seed", "-1", "4.29497e+09")
    _bad(_with("duration_s", float("nan")), "duration_s", "not finite")
    _bad(_with("controller.mode", "turbo"), "controller.mode", "'turbo'", "'nested'")
    _bad(_with("route.goal", [1.0, 2.0, 9.0]), "route.goal[2]", "9")
    _bad(_with("gains.rpm_kp", -0.1), "gains.rpm_kp", "-0.1", "0 <= value <= 10")
    _bad(_with("gains.k_pos_per_s", 0.0), "gains.k_pos_per_s", "0 < value")


def test_inconsistent_values_named():
    _bad(_with("controller.rpm_hz", 1050), "controller.rpm_hz", "multiple of controller.position_hz")
    _bad(_with("controller.plant_hz", 15500), "controller.plant_hz", "multiple of controller.rpm_hz")
    p = {"x_min_m": 1.0, "x_max_m": 0.5, "y_min_m": 0, "y_max_m": 1, "mu": 0.2}
    _bad(_with("floor.patch", [p]), "floor.patch[0].x_max_m", "x_min_m = 1")
    d = _with("route.waypoints", [[1, 0, 0]])
    _bad(d, "route.waypoints", "not both")
    _bad({"robot": "reference"}, "route.goal", "missing")
    _bad(_with("route.waypoints", [], base={"robot": "reference", "route": {}}), "route.waypoints", "non-empty")
    many = [[float(i), 0.0, 0.0] for i in range(scenario.MAX_WAYPOINTS + 1)]
    _bad(_with("route.waypoints", many, base={"robot": "reference", "route": {}}), "route.waypoints", "16")


def test_toml_syntax_error_and_missing_file(tmp_path):
    f = tmp_path / "broken.toml"
    f.write_text("[route\ngoal = [1, 0, 0]\n")
    with pytest.raises(InputError) as ei:
        scenario.load(f)
    assert ei.value.name == "scenario" and "TOML" in str(ei.value)
    with pytest.raises(InputError) as ei:
        scenario.load(tmp_path / "nope.toml")
    assert "straight" in str(ei.value)  # lists the shipped scenarios


def test_overrides_are_validated():
    sc = scenario.load("straight")
    assert sc.with_overrides(mode="single", seed=7).mode == "single"
    with pytest.raises(InputError) as ei:
        sc.with_overrides(mode="fast")
    assert ei.value.name == "mode"
    with pytest.raises(InputError) as ei:
        sc.with_overrides(seed=2**40)
    assert ei.value.name == "seed"
