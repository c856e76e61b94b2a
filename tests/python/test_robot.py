"""Robot TOML loader: reference file = plant defaults; bad keys, types and ranges are rejected
with an InputError that names the key, the value and the allowed range."""

import math

import pytest

from mecanav import robot
from mecanav.errors import InputError


def test_reference_file_is_the_plant_default():
    loaded = robot.params_to_dict(robot.load_robot(robot.REFERENCE_ROBOT))
    default = robot.params_to_dict(robot.default_params())
    assert loaded == default
    # every key of the table is written out in the reference file (nothing implicit)
    import tomllib

    with open(robot.REFERENCE_ROBOT, "rb") as f:
        data = tomllib.load(f)
    written = {f"{s}.{k}" for s, t in data.items() for k in t}
    assert written == {p.key for p in robot.param_table()}


def test_reference_values_follow_design_section_4():
    p = robot.default_params()
    assert (p.mass_kg, p.yaw_inertia_kgm2, p.lx_m, p.ly_m, p.cg_height_m) == (20.0, 1.3, 0.22, 0.25, 0.12)
    assert p.wheel_radius_m == 0.0762 and p.floor_mu == 0.7 and p.rolling_resistance == 0.02
    assert (p.motor_resistance_ohm, p.motor_inductance_h, p.motor_kt_nm_per_a) == (0.299, 0.082e-3, 30.2e-3)
    assert (p.motor_kv_rpm_per_v, p.motor_rotor_inertia_kgm2) == (317.0, 142e-7)
    assert (p.motor_no_load_speed_rpm, p.motor_no_load_current_a) == (7580.0, 0.137)
    assert (p.gear_ratio, p.gear_efficiency, p.encoder_cpr) == (15.0, 0.81, 512)
    assert (p.driver_switch_resistance_ohm, p.driver_sense_a_per_a) == (0.3, 377e-6)
    assert (p.gyro_lsb_per_dps, p.gyro_range_dps, p.gyro_noise_density_dps_rthz) == (80.0, 300.0, 0.015)
    assert [round(a, 12) for a in p.roller_angle_rad] == [round(x * math.pi / 4, 12) for x in (-1, 1, 1, -1)]
    assert (p.spread_wheel_radius, p.spread_motor_constants, p.spread_friction) == (0.005, 0.05, 0.10)


def test_partial_file_keeps_the_rest(tmp_path):
    f = tmp_path / "r.toml"
    f.write_text("[robot]\nmass_kg = 25\n[encoder]\ncpr = 1024\n")
    p = robot.load_robot(f)
    assert p.mass_kg == 25.0 and p.encoder_cpr == 1024 and p.motor_resistance_ohm == 0.299


@pytest.mark.parametrize(
    "data, key, value",
    [
        ({"robot": {"mass_kgg": 20.0}}, "robot.mass_kgg", 20.0),
        ({"robot": {"mass_kg": "20"}}, "robot.mass_kg", "20"),
        ({"robot": {"mass_kg": True}}, "robot.mass_kg", True),
        ({"robot": {"mass_kg": -3.0}}, "robot.mass_kg", -3.0),
        ({"gear": {"efficiency": 1.2}}, "gear.efficiency", 1.2),
        ({"encoder": {"cpr": 512.5}}, "encoder.cpr", 512.5),
        ({"encoder": {"cpr": 0}}, "encoder.cpr", 0),
        ({"motor": {"inductance_h": float("nan")}}, "motor.inductance_h", float("nan")),
        ({"wheels": {"x": 1}}, "wheels", {"x": 1}),
        ({"robot": 3}, "robot", 3),
    ],
)
def test_bad_values_name_key_value_and_range(data, key, value):
    with pytest.raises(InputError) as ei:
        robot.params_from_dict(data)
    e = ei.value
    assert e.name == key
    assert e.value == value or (isinstance(value, float) and math.isnan(value))
    assert e.allowed
    assert key in str(e)


def test_range_message_gives_the_table_range():
    with pytest.raises(InputError) as ei:
        robot.params_from_dict({"gear": {"efficiency": 1.2}})
    assert "[0.1, 1]" in ei.value.allowed


def test_load_robot_by_name_path_or_table(tmp_path):
    ref = robot.params_to_dict(robot.default_params())
    assert robot.params_to_dict(robot.load_robot("reference")) == ref
    assert robot.params_to_dict(robot.load_robot("default")) == ref
    assert robot.load_robot({"robot": {"mass_kg": 30.0}}).mass_kg == 30.0
    with pytest.raises(InputError) as ei:
        robot.load_robot("no_such_robot")
    assert ei.value.name == "robot"


def test_load_robot_errors(tmp_path):
    with pytest.raises(InputError):
        robot.load_robot(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[robot\nmass_kg = 1\n")
    with pytest.raises(InputError):
        robot.load_robot(bad)


def test_floor_from_dict():
    fl = robot.floor_from_dict({"default_mu": 0.6, "region": [
        {"x_min_m": 0, "y_min_m": 0, "x_max_m": 1, "y_max_m": 1, "mu": 0.15}]})
    assert fl.default_mu == 0.6 and fl.count == 1 and fl.region[0].mu == 0.15
    with pytest.raises(InputError) as ei:
        robot.floor_from_dict({"region": [{"x_min_m": 0, "y_min_m": 0, "x_max_m": 1, "y_max_m": 1, "mu": 5}]})
    assert ei.value.name == "floor.region[0].mu"
    with pytest.raises(InputError):
        robot.floor_from_dict({"region": [{"x_min_m": 2, "y_min_m": 0, "x_max_m": 1, "y_max_m": 1, "mu": 0.2}]})
    with pytest.raises(InputError):
        robot.floor_from_dict({"regions": []})
    with pytest.raises(InputError):
        robot.floor_from_dict({"region": [{"x_min_m": 0, "y_min_m": 0, "x_max_m": 1, "y_max_m": 1, "mu": 0.2}] * 17})


def test_cli_robot_command(tmp_path, capsys):
    from mecanav import cli

    f = tmp_path / "r.toml"
    f.write_text("[robot]\nmass_kg = 22\n")
    assert cli.main(["robot", str(f), "--changed"]) == 0
    out = capsys.readouterr().out
    assert "robot.mass_kg" in out and "reference 20" in out and "motor.resistance_ohm" not in out
    f.write_text("[gear]\nefficiency = 2\n")
    assert cli.main(["robot", str(f)]) == 2
    assert "gear.efficiency" in capsys.readouterr().err


def test_docstring_examples_run():
    import doctest

    import mecanav.plant
    import mecanav.plant_validation
    import mecanav.robot

    for mod in (mecanav.robot, mecanav.plant, mecanav.plant_validation):
        res = doctest.testmod(mod)
        assert res.attempted > 0 and res.failed == 0
