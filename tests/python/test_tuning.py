"""One source of gains and limits: robots/controller.toml -> core/include/mecanav/tuning.h (the
firmware and sil.c include it) -> the SIL's defaults; and `mecanav pil` refuses, by name, every
scenario setting the SIL honours that cannot reach the firmware. (That the firmware's config
headers take the same numbers: tests/c/sil/test_firmware_gains.c; that SIL and PIL then agree on
a slip scenario: tests/pil/test_firmware.py.)"""

from __future__ import annotations

import copy
import math
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from mecanav import pil, scenario, sil
from mecanav.errors import InputError

ROOT = Path(__file__).resolve().parents[2]
TOML = ROOT / "robots" / "controller.toml"
HEADER = ROOT / "core" / "include" / "mecanav" / "tuning.h"
GEN = ROOT / "tools" / "gen_gains.py"


def controller() -> dict:
    return tomllib.loads(TOML.read_text())


def header_values() -> dict[str, float]:
    out = {}
    for name, val in re.findall(r"^#define (MN_TUNE_\w+) (\S+)$", HEADER.read_text(), re.M):
        out[name] = float(val.rstrip("u"))
    return out


def test_checked_in_header_is_what_the_generator_writes(tmp_path):
    out = tmp_path / "tuning.h"
    r = subprocess.run([sys.executable, str(GEN), "-o", str(out)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert out.read_text() == HEADER.read_text(), "core/include/mecanav/tuning.h is stale: run `make gains`"


def test_header_holds_every_key_of_the_toml_with_its_value():
    h = header_values()
    keys = set()
    for sec, table in controller().items():
        for k, v in table.items():
            name = f"MN_TUNE_{sec.upper()}_{k.upper()}"
            keys.add(name)
            assert h[name] == v, name  # repr() round trip: the same double
    # plus the free wheel speed of the reference robot: 7580 rpm / 15 (maxon RE 40, GP 42 C 15:1)
    # and the robot file's values for the slaves' traction control, each as in robots/reference.toml
    robot = tomllib.loads((TOML.parent / "reference.toml").read_text())
    robot_names = set()
    for name in (n for n in h if n.startswith("MN_TUNE_ROBOT_")):
        sec, _, key = name[len("MN_TUNE_ROBOT_"):].lower().partition("_")
        assert h[name] == robot[sec][key], name
        robot_names.add(name)
    assert len(robot_names) == 15
    assert set(h) == keys | {"MN_TUNE_WHEEL_FREE_RADPS"} | robot_names
    assert h["MN_TUNE_WHEEL_FREE_RADPS"] == pytest.approx(7580.0 / 15.0 * 2.0 * math.pi / 60.0, rel=1e-12)


def test_sil_runs_the_toml_gains():
    """The gains the SIL reports using for a scenario without [gains] are the TOML's."""
    t = controller()
    w, p, m, s = t["wheel_loop"], t["position_loop"], t["master"], t["sil"]
    cfg = sil.native_config(scenario.load("straight"))
    n, g = cfg.gains.rpm_nested, cfg.gains
    assert (n.kp, n.ki, n.kd, n.slew_per_s) == (w["kp"], w["ki"], w["kd"], w["slew_per_s"])
    assert (n.integral_max, n.out_min, n.out_max) == (w["integral_max"], -w["out_max"], w["out_max"])
    assert n.kff == pytest.approx(w["kff_free_speed_share"] / (7580.0 / 15.0 * 2.0 * math.pi / 60.0), rel=1e-12)
    assert (g.k_pos_per_s, g.k_cross_per_s, g.k_heading_per_s) == (p["k_pos_per_s"], p["k_cross_per_s"], p["k_heading_per_s"])
    assert (g.corner_max_rad, g.wheel_max_radps) == (p["corner_max_rad"], p["wheel_max_radps"])
    assert (cfg.tolerance_m, cfg.heading_tolerance_rad) == (p["pos_tol_m"], p["heading_tol_rad"])
    assert (cfg.position_hz, cfg.rpm_hz, cfg.uart_baud) == (m["position_hz"], m["rpm_hz"], m["slave_baud"])
    assert cfg.gyro_cal_s == m["gyro_calibration_s"]
    assert (g.rpm_single.kp, g.rpm_single.slew_per_s, g.open_speed_margin) == (
        s["single_kp"], s["single_slew_per_s"], s["open_speed_margin"])
    # the single loop's rate rule at 100 Hz and at 10 Hz
    for hz in (100, 10):
        c = sil.native_config(scenario.from_dict({"route": {"goal": [1, 0, 0]}, "controller": {
            "position_hz": hz, "mode": "single"}}))
        assert c.gains.rpm_single.ki == pytest.approx(min(s["single_ki_max"], s["single_ki_per_hz"] * hz))
        assert c.gains.single_k_pos_per_s == pytest.approx(min(s["single_k_max_per_s"], s["single_k_per_hz"] * hz))


def test_scenario_gains_table_still_overrides_in_the_sil():
    cfg = sil.native_config(scenario.from_dict({"route": {"goal": [1, 0, 0]}, "gains": {"rpm_ki": 0.6, "k_pos_per_s": 2.0}}))
    assert (cfg.gains.rpm_nested.ki, cfg.gains.k_pos_per_s) == (0.6, 2.0)


@pytest.mark.parametrize("edit, key", [
    (lambda d: d["wheel_loop"].update(kq=1.0), "wheel_loop.kq"),
    (lambda d: d["position_loop"].pop("k_pos_per_s"), "position_loop.k_pos_per_s"),
    (lambda d: d["wheel_loop"].update(ki=-1.0), "wheel_loop.ki"),
    (lambda d: d["master"].update(position_hz=1.5), "master.position_hz"),
    (lambda d: d.update(extra={}), "extra"),
])
def test_generator_refuses_a_bad_controller_file_naming_the_key(tmp_path, edit, key):
    d = copy.deepcopy(controller())
    edit(d)
    lines = []
    for sec, table in d.items():
        lines.append(f"[{sec}]")
        lines += [f"{k} = {v!r}" for k, v in table.items()]
    bad = tmp_path / "controller.toml"
    bad.write_text("\n".join(lines) + "\n")
    out = tmp_path / "tuning.h"
    r = subprocess.run([sys.executable, str(GEN), "--controller", str(bad), "-o", str(out)], capture_output=True, text=True)
    assert r.returncode == 1 and key in r.stderr and "allowed" in r.stderr, r.stderr
    assert not out.exists()


def test_controller_file_is_not_a_robot():
    with pytest.raises(InputError) as e:
        scenario.from_dict({"route": {"goal": [1, 0, 0]}, "robot": "controller"})
    assert e.value.name == "robot"


# --- what reaches the firmware in the PIL -----------------------------------------------------------
BASE = {"route": {"goal": [1.0, 0.0, 0.0]}, "controller": {"mode": "nested"}}


def with_(section: str, **kv) -> dict:
    d = copy.deepcopy(BASE)
    d.setdefault(section, {}).update(kv)
    return d


@pytest.mark.parametrize("data, key", [
    (with_("controller", uart_baud=115200), "controller.uart_baud"),
    (with_("controller", position_hz=50, rpm_hz=1000), "controller.position_hz"),
    (with_("controller", rpm_hz=2000), "controller.rpm_hz"),
    (with_("route", tolerance_m=0.02), "route.tolerance_m"),
    (with_("route", heading_tolerance_rad=0.05), "route.heading_tolerance_rad"),
    (with_("sensors", gyro_calibration_s=0.5), "sensors.gyro_calibration_s"),
    (with_("gains", rpm_ki=0.6), "gains.rpm_ki"),
    (with_("gains", k_pos_per_s=2.0), "gains.k_pos_per_s"),
    (with_("gains", rpm_kff=0.02), "gains.rpm_kff"),
    (with_("controller", arithmetic="float"), "controller.arithmetic"),
    ({**BASE, "robot": {"robot": {"lx_m": 0.25}}}, "robot.robot.lx_m"),
    ({**BASE, "robot": {"encoder": {"cpr": 1024}}}, "robot.encoder.cpr"),
])
def test_pil_refuses_what_cannot_reach_the_firmware_by_name(data, key):
    sc = scenario.from_dict(data)
    with pytest.raises(InputError) as e:
        pil.check_firmware_settings(sc, data)
    assert e.value.name == key
    # pil.run refuses it before anything runs (no firmware or harness needed)
    with pytest.raises(InputError) as e2:
        pil.run(data, firmware={"master": Path("/nonexistent"), "slave": Path("/nonexistent")})
    assert e2.value.name == key


def test_pil_accepts_the_firmware_values_and_what_the_harness_carries():
    t = controller()
    ok = copy.deepcopy(BASE)
    ok["route"].update(tolerance_m=t["position_loop"]["pos_tol_m"])
    ok["controller"].update(uart_baud=t["master"]["slave_baud"], arithmetic="fixed", plant_hz=20000)
    ok["gains"] = {"rpm_kp": t["wheel_loop"]["kp"], "single_rpm_kp": 0.5}  # single_*: no effect in nested modes
    ok["speeds"] = {"v_max_mps": 0.7}  # sent with HOST_SET_LIMITS
    ok["sensors"] = {"gyro_noise_scale": 2.0}  # the plant's
    ok["robot"] = {"motor": {"resistance_ohm": 0.35}}  # the plant's; the firmware does not know it
    pil.check_firmware_settings(scenario.from_dict(ok), ok)
    for path in sorted((ROOT / "scenarios").glob("*.toml")) + [ROOT / "tests" / "pil" / "scenarios" / "pil_short.toml"]:
        pil.check_firmware_settings(scenario.load(path), tomllib.loads(path.read_text()))
