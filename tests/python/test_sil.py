"""SIL run API: shipped scenarios reach their goals in every closed-loop mode; seeds; columns;
bad scenarios rejected before anything runs."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mecanav import result, scenario, sil
from mecanav.errors import InputError

CLOSED = ("single", "nested", "nested-slip-paper", "nested-slip")


def _short(name, **over):
    d = scenario.load(name).to_dict()
    for k, v in over.items():
        sec, key = k.split("__") if "__" in k else (None, k)
        (d[sec] if sec else d)[key] = v
    return d


@pytest.mark.parametrize("mode", CLOSED)
@pytest.mark.parametrize("name", ["straight", "strafe", "l_route", "square", "default"])
def test_closed_loop_modes_reach_the_goal(name, mode):
    r = sil.run(name, mode=mode)
    goal = r.scenario.waypoints[-1]
    # the controller reported arrival and the run stopped before its time limit
    assert r.log["arrived"][-1] == 1
    assert r.metrics["duration_s"] < r.scenario.data["duration_s"]
    # independent check of the metric: true final position vs the goal
    err = math.hypot(r.log["x"][-1] - goal[0], r.log["y"][-1] - goal[1])
    assert err == pytest.approx(r.metrics["final_error_m"])
    length = float(np.sum(np.hypot(*np.diff(r.scenario.route_polyline(), axis=0).T)))
    assert err < 0.01 * length + 0.02
    assert r.metrics["max_path_error_m"] < 0.1


@pytest.mark.parametrize("mode", CLOSED)
def test_slippery_patch_crossing_reaches_the_goal(mode):
    r = sil.run("slippery_patch", mode=mode)
    assert r.log["arrived"][-1] == 1
    assert r.metrics["final_error_m"] < 0.05
    # the front-left wheel really slipped on the tile, the right wheels (on mu 0.7) much less
    fl = np.max(np.abs(r.log["slip_true_fl"]))
    assert fl > 0.1
    assert fl > 2 * max(np.max(np.abs(r.log["slip_true_fr"])), np.max(np.abs(r.log["slip_true_rr"])))
    if mode in ("nested-slip", "nested-slip-paper"):
        assert r.log["slip_flag_fl"].sum() > 0 and r.log["slip_flag_fr"].sum() == 0
    else:
        assert not any(r.log[f"slip_flag_{w}"].any() for w in result.WHEELS)  # LSQ_GYRO names none


@pytest.mark.parametrize("mode", CLOSED)
def test_slippery_side_controller_arrives(mode):
    # both left wheels slip alike: the controller arrives at where its odometry says the goal is
    r = sil.run("slippery_side", mode=mode)
    assert r.log["arrived"][-1] == 1
    assert np.max(np.abs(r.log["slip_true_fl"])) > 0.3 and np.max(np.abs(r.log["slip_true_rl"])) > 0.3


def test_log_columns_and_types():
    r = sil.run("straight", mode="nested", seed=4)
    assert list(r.log)[: len(result.LOG_COLUMNS)] == list(result.LOG_COLUMNS)
    n = len(r)
    assert n == r.scenario.data["controller"]["position_hz"] * r.metrics["duration_s"] + 1 or n > 100
    for c in r.columns:
        assert len(r.log[c]) == n
    assert r.log["enc_fl"].dtype == np.int64 and r.log["slip_flag_rr"].dtype == np.int64
    dt = np.diff(r.log["t"])
    assert np.allclose(dt, 0.01)
    # counts are cumulative and grow on a forward run; rpm setpoints positive while cruising
    moving_forward = np.diff(r.log["x"]) > 1e-3
    assert r.log["enc_fl"][-1] > 0 and np.all(np.diff(r.log["enc_fl"])[moving_forward] > 0)
    assert np.max(r.log["rpm_set_fl"]) > 0
    # the counts the master used give the wheel travel: counts / (4 cpr gear) * 2 pi r ~ distance
    travel = r.log["enc_fl"][-1] / (4 * 512 * 15) * 2 * math.pi * 0.0762
    assert travel == pytest.approx(r.log["x"][-1], rel=0.02)
    assert set(result.METRIC_KEYS) <= set(r.metrics)
    # wall-clock speed depends on the machine's load: reported here, its figures live in make bench
    assert math.isfinite(r.metrics["sim_realtime_factor"]) and r.metrics["sim_realtime_factor"] > 0


def test_same_seed_same_log_other_seed_different():
    a = sil.run("straight", mode="nested-slip", seed=11)
    b = sil.run("straight", mode="nested-slip", seed=11)
    c = sil.run("straight", mode="nested-slip", seed=12)
    for k in a.log:
        assert np.array_equal(a.log[k], b.log[k]), k
    assert len(a) != len(c) or not np.array_equal(a.log["x"], c.log["x"])
    assert a.seed == 11 and c.seed == 12


def test_progress_called():
    seen = []
    sil.run("straight", progress=lambda done, total: seen.append((done, total)))
    assert seen and seen[-1][1] == 12.0
    assert all(b >= a for (a, _), (b, _) in zip(seen, seen[1:]))


def test_dict_scenario_and_robot_override():
    base = {"route": {"goal": [1.0, 0.0, 0.0]}, "duration_s": 6.0, "seed": 5}
    light = sil.run({**base, "robot": "reference"}, mode="open")
    heavy = sil.run({**base, "robot": {"robot": {"mass_kg": 40.0}}}, mode="open")
    assert heavy.scenario.robot_params["robot"]["mass_kg"] == 40.0
    assert light.scenario.robot_params["robot"]["mass_kg"] == 20.0
    # same constant drive, twice the mass: it accelerates later, so it lags all the way
    assert heavy.log["x"][50] < light.log["x"][50]
    r = sil.run({**base, "robot": {"robot": {"mass_kg": 40.0}}}, mode="nested")
    assert r.log["arrived"][-1] == 1


@pytest.mark.parametrize("robot, key", [
    ({"robot": {"mass_kgs": 1.0}}, "robot.robot.mass_kgs"),
    ({"robot": {"mass_kg": -1.0}}, "robot.robot.mass_kg"),
    ({"encoder": {"cpr": 512.5}}, "robot.encoder.cpr"),
    ({"motor": {"resistance_ohm": "low"}}, "robot.motor.resistance_ohm"),
    ("no_such_robot", "robot"),
])
def test_bad_robot_rejected(monkeypatch, robot, key):
    _no_native_run(monkeypatch)
    with pytest.raises(InputError) as ei:
        sil.run({"robot": robot, "route": {"goal": [1.0, 0.0, 0.0]}})
    assert ei.value.name == key


def _no_native_run(monkeypatch):
    def boom():
        raise AssertionError("the simulation was started for a bad scenario")

    monkeypatch.setattr(sil, "_native", boom)


@pytest.mark.parametrize("over, key", [
    ({"controller": {"mode": "turbo"}}, "controller.mode"),
    ({"speeds": {"v_max_mps": "fast"}}, "speeds.v_max_mps"),
    ({"speeds": {"v_max_mps": 99.0}}, "speeds.v_max_mps"),
    ({"floor": {"friction": 0.5}}, "floor.friction"),
    ({"controller": {"rpm_hz": 1234}}, "controller.rpm_hz"),
])
def test_bad_scenario_nothing_runs(monkeypatch, over, key):
    _no_native_run(monkeypatch)
    d = {"robot": "reference", "route": {"goal": [1.0, 0.0, 0.0]}}
    for sec, v in over.items():
        d[sec] = v
    with pytest.raises(InputError) as ei:
        sil.run(d)
    assert ei.value.name == key


def test_bad_mode_and_seed_nothing_runs(monkeypatch):
    _no_native_run(monkeypatch)
    with pytest.raises(InputError) as ei:
        sil.run("straight", mode="manual")
    assert ei.value.name == "mode"
    with pytest.raises(InputError) as ei:
        sil.run("straight", seed=-3)
    assert ei.value.name == "seed"


def test_path_distance_against_hand_values():
    poly = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 1.0]])
    pts = np.array([[1.0, 0.5], [2.5, 0.5], [3.0, 2.0], [-1.0, 0.0]])
    d = result.distance_to_polyline_m(pts[:, 0], pts[:, 1], poly[:, 0], poly[:, 1])
    assert d == pytest.approx([0.5, 0.5, math.sqrt(2.0), 1.0])


def test_plant_step_converged_at_10_khz():
    # the SIL's plant tick (1/plant_hz) is the plant's substep: a run at 10 kHz follows the same
    # path as one at 40 kHz to well under the 2 cm arrival tolerance (gyro noise drawn per substep
    # differs, so the paths are not identical)
    base = scenario.load("slippery_patch").to_dict()
    base.pop("name")
    fine = dict(base, controller=dict(base["controller"], plant_hz=40000))
    a, b = sil.run(base), sil.run(fine)
    n = min(len(a), len(b))
    d = np.hypot(a.log["x"][:n] - b.log["x"][:n], a.log["y"][:n] - b.log["y"][:n])
    assert np.max(d) < 0.003


def test_gain_overrides_reach_the_controllers():
    d = scenario.load("straight").to_dict()
    d.pop("name")
    base = sil.run(d, mode="nested")
    d["gains"] = {"rpm_kp": 0.0, "rpm_ki": 0.0}  # feedforward only: the wheels lag their setpoints
    ff = sil.run(d, mode="nested")
    err = lambda r: np.mean(np.abs(r.log["rpm_set_fl"] - r.log["rpm_meas_fl"]))
    assert err(ff) > 1.5 * err(base)
    # single loop: explicit gains switch the rate rule off; equal to the rule's values -> same log
    d = scenario.load("straight").to_dict()
    d.pop("name")
    d["controller"]["position_hz"] = 50
    auto = sil.run(d, mode="single")
    d["gains"] = {"single_rpm_ki": 0.4, "single_k_pos_per_s": 3.0, "single_k_cross_per_s": 3.0,
                  "single_k_heading_per_s": 3.0}  # the rule at 50 Hz: min(0.8, 0.008 fs), min(4, 0.06 fs)
    explicit = sil.run(d, mode="single")
    assert np.array_equal(auto.log["x"], explicit.log["x"])


def test_stepwise_simulation_matches_run():
    whole = sil.run("l_route", mode="nested", seed=3)
    s = sil.Simulation("l_route", mode="nested", seed=3)
    while s.step():
        pass
    assert not s.step()
    stepped = s.result()
    for k in whole.log:
        assert np.array_equal(whole.log[k], stepped.log[k]), k
    assert stepped.metrics["final_error_m"] == whole.metrics["final_error_m"]


def test_stepwise_external_command():
    s = sil.Simulation("straight", mode="nested", seed=1)
    s.set_chassis_command(0.0, 0.4, 0.0)  # strafe left instead of the route
    for _ in range(150):
        s.step()
    assert s.last().y_m > 0.3 and abs(s.last().x_m) < 0.05
    with pytest.raises(InputError):
        s.set_chassis_command(float("nan"))
    y_off = s.last().y_m
    s.set_chassis_command(None)  # back to the route: it returns to the line and heads for x = 3
    for _ in range(100):
        s.step()
    assert s.last().y_m < y_off - 0.1 and s.last().x_m > 0.05


def test_gyro_reading_is_lsb_quantised():
    r = sil.run("square", mode="nested", seed=2)
    lsb = np.radians(1.0 / 80.0)  # ADXRS450: 80 LSB per deg/s
    words = r.log["gyro_raw"] / lsb
    assert np.allclose(words, np.round(words), atol=1e-6)
    bias = r.log["gyro_raw"] - r.log["gyro_rate"]
    assert np.allclose(bias, bias[0])  # one start-up bias, subtracted from every sample
    assert abs(bias[0]) < np.radians(1.0)


def test_settle_zero_runs_to_duration():
    d = scenario.load("straight").to_dict()
    d.pop("name")
    d["settle_s"] = 0.0
    d["duration_s"] = 9.0
    r = sil.run(d)
    assert len(r) == 901 and r.log["t"][-1] == pytest.approx(9.0)
    assert r.log["arrived"][-1] == 1
