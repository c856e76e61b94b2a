"""The Arduino library (arduino/Mecanav): its examples built for the Mega by `make arduino`, and
the GoToGoal example run in simavr as the master of the product wheel-board firmware, against the
plant (the PIL harness: build/pil/mecanav-pil, the same parts and wiring as `mecanav pil`)."""

from __future__ import annotations

import math
import re
import subprocess
import tomllib
from pathlib import Path

import numpy as np
import pytest

from mecanav import paths, pil

ROOT = paths.ROOT
LIB = ROOT / "arduino" / "Mecanav"
BUILD = ROOT / "build" / "arduino"
EXAMPLES = sorted(p.name for p in (LIB / "examples").iterdir() if p.is_dir())
MEGA_FLASH_B = 256 * 1024 - 8 * 1024  # ATmega2560 flash less the Mega's 8 KiB bootloader section
MEGA_RAM_B = 8 * 1024


def _elf(example: str) -> Path:
    p = BUILD / example / "build" / f"{example}.ino.elf"
    if not p.exists():
        pytest.fail(f"{p} is missing: run `make arduino`")
    return p


def test_library_layout_follows_the_specification():
    props = dict(line.split("=", 1) for line in (LIB / "library.properties").read_text().splitlines() if "=" in line)
    for key in ("name", "version", "author", "maintainer", "sentence", "paragraph", "category", "url",
                "architectures"):
        assert props.get(key), f"library.properties lacks {key}"
    assert re.fullmatch(r"\d+\.\d+\.\d+", props["version"])
    assert (LIB / "src" / props["includes"]).exists()
    for ex in EXAMPLES:  # each example is a folder with a sketch of the same name
        assert (LIB / "examples" / ex / f"{ex}.ino").exists()
    assert {"WheelOdometry", "SlipAwareOdometry", "GoToGoal"} <= set(EXAMPLES)


def test_core_sources_are_not_kept_twice():
    """The library's src/ in git holds the wrappers only; the core is copied in by make."""
    tracked = subprocess.run(["git", "ls-files", "arduino"], cwd=ROOT, capture_output=True, text=True,
                             check=True).stdout.split()
    core = {p.name for p in (ROOT / "core").rglob("*") if p.suffix in (".c", ".h")}
    assert tracked, "arduino/ is not tracked"
    assert not [t for t in tracked if Path(t).name in core]
    staged = BUILD / "libraries" / "Mecanav" / "src"
    for name in (ROOT / "core" / "sources.txt").read_text().split():
        assert (staged / name).read_bytes() == (ROOT / "core" / "src" / name).read_bytes()


@pytest.mark.parametrize("example", EXAMPLES)
def test_example_fits_the_mega(example):
    out = subprocess.run(["avr-size", "-A", str(_elf(example))], capture_output=True, text=True, check=True).stdout
    sec = {m.group(1): int(m.group(2)) for m in re.finditer(r"^\.(text|data|bss)\s+(\d+)", out, re.M)}
    flash, ram = sec["text"] + sec["data"], sec["data"] + sec.get("bss", 0)
    assert 0 < flash <= MEGA_FLASH_B
    assert 0 < ram <= MEGA_RAM_B - 1024  # leaves at least 1 KiB for the stack


def _sketch_constants(example: str) -> dict[str, float]:
    text = (LIB / "examples" / example / f"{example}.ino").read_text()
    consts = {k: float(v) for k, v in re.findall(r"\b([A-Z_]+_M) = ([0-9.]+)f", text)}
    goal = re.search(r"GOAL = \{([-0-9.]+)f, ([-0-9.]+)f, ([-0-9.]+)f\}", text)
    consts.update(goal_x=float(goal[1]), goal_y=float(goal[2]), goal_theta=float(goal[3]))
    return consts


def _lines(host_rx):
    """(t_s of the last byte, text) of each complete line the sketch printed."""
    out, buf = [], b""
    for t, b in host_rx:
        for ch in b:
            if ch == 0x0A:
                out.append((t, buf.decode("ascii", "replace").strip()))
                buf = b""
            else:
                buf += bytes([ch])
    return out


@pytest.fixture(scope="module")
def go_to_goal(tmp_path_factory):
    fw = {"master": _elf("GoToGoal").resolve(), "slave": pil.firmware_paths()["slave"]}
    for p in (fw["slave"], pil.harness_path()):
        if not p.exists():
            pytest.fail(f"{p} is missing: run `make pil firmware`")
    sc, _ = pil.load_scenario(ROOT / "tests" / "pil" / "scenarios" / "pil_short.toml")
    wd = tmp_path_factory.mktemp("gotogoal")
    settings = pil.scenario_settings(sc, "nested-slip", sc.seed, wd, fw)
    settings["duration_s"] = 6.0
    # host = script with no commands: the harness records what the sketch prints on Serial
    run = pil.run_harness(settings, wd, host_script=[])
    return run, sc


def test_go_to_goal_arrives_in_simavr(go_to_goal):
    run, sc = go_to_goal
    c = _sketch_constants("GoToGoal")
    lines = _lines(run.host_rx)
    assert lines and lines[0][1] == "mecanav GoToGoal"
    arrived = [(t, s) for t, s in lines if s.startswith("arrived ")]
    assert len(arrived) == 1, "the sketch reports arrival once"
    t_arr = arrived[0][0]
    est_arr = np.array([float(v) for v in arrived[0][1].split()[2:5]])
    poses = [(t, np.array([float(v) for v in s.split()[2:5]]), s.split()[-1]) for t, s in lines if s.startswith("pose ")]
    est = poses[-1][1]  # the last report, the robot at rest (checked below)
    tr = run.truth
    assert tr["t_s"][-1] >= t_arr + 0.5  # the run went on after the arrival: the robot holds still
    final = np.array([tr["x_m"][-1], tr["y_m"][-1], tr["theta_rad"][-1]])

    # Bound of the wheel odometry's error, from the plant's per-wheel radius spread s (robot TOML):
    # each wheel's rolled distance is off by at most s times its travel, which for this move is at
    # most T = |dx| + |dy| + (lx + ly) |dtheta| (mecanum inverse kinematics). The forward
    # kinematics average the four wheels: x and y each off by <= s T, heading by <= s T / (lx + ly);
    # the heading error turns the whole displacement D by that much.
    robot = tomllib.loads((ROOT / "robots" / f"{sc.data['robot']}.toml").read_text())
    s = float(robot["spread"]["wheel_radius"])
    lxy = c["LX_M"] + c["LY_M"]
    dx, dy, dth = c["goal_x"], c["goal_y"], c["goal_theta"]
    T = abs(dx) + abs(dy) + lxy * abs(dth)
    D = math.hypot(dx, dy)
    theta_bound = s * T / lxy
    pos_bound = math.sqrt(2) * s * T + D * theta_bound + 1e-4  # + the printed rounding
    assert math.hypot(*(est[:2] - final[:2])) <= pos_bound
    assert abs(est[2] - final[2]) <= theta_bound + 1e-4

    # the goal reached: the controller's tolerances (robots/controller.toml, tuning.h) on the
    # estimate, plus the estimate's error bound above
    tuning = tomllib.loads((ROOT / "robots" / "controller.toml").read_text())["position_loop"]
    goal = np.array([dx, dy, dth])
    assert math.hypot(*(final[:2] - goal[:2])) <= float(tuning["pos_tol_m"]) + pos_bound
    assert abs(final[2] - goal[2]) <= float(tuning["heading_tol_rad"]) + theta_bound
    # the estimate at the arrival report within the controller's tolerance of the goal
    assert math.hypot(*(est_arr[:2] - goal[:2])) <= float(tuning["pos_tol_m"]) + 1e-4
    assert abs(est_arr[2] - goal[2]) <= float(tuning["heading_tol_rad"]) + 1e-4

    # after the arrival the robot is braked: the reports say "arrived" (2), the last ones no
    # longer change, and the plant stands still
    assert all(mode == "2" for t, _, mode in poses if t > t_arr + 0.05)
    assert np.max(np.abs(poses[-1][1] - poses[-3][1])) <= 1e-4
    after = tr["t_s"] > tr["t_s"][-1] - 0.5
    assert np.ptp(tr["x_m"][after]) < 1e-3 and np.ptp(tr["y_m"][after]) < 1e-3


@pytest.mark.parametrize("example", EXAMPLES)
def test_example_builds_without_warnings_of_ours(example):
    """`make arduino` builds with -warnings all: no warning in the library, the core copied into
    it or the sketch (the Arduino core's own files are not ours)."""
    _elf(example)
    log = (BUILD / example / "build.log").read_text()
    ours = [ln for ln in log.splitlines() if "warning:" in ln and not ln.startswith("/usr/share/arduino/")]
    assert ours == []


@pytest.fixture(scope="module", params=["float", "double"])
def host_wrappers(request, tmp_path_factory):
    """tests/arduino/host_wrappers.cpp with the staged library (the core's C files included)
    built by gcc/g++ for the PC, in float (as on the AVR) and in double; its printed lines."""
    src = BUILD / "libraries" / "Mecanav" / "src"
    if not (src / "Mecanav.cpp").exists():
        pytest.fail(f"{src} is missing: run `make arduino`")
    d = tmp_path_factory.mktemp(f"host-{request.param}")
    real = ["-DMN_REAL_IS_FLOAT=1"] if request.param == "float" else ["-DMN_REAL_IS_FLOAT=0"]
    objs = []
    for c in sorted(src.glob("*.c")):
        o = d / (c.stem + ".o")
        subprocess.run(["gcc", "-std=c11", "-O1", "-Wall", "-Werror", *real, f"-I{src}", "-c", str(c), "-o", str(o)],
                       check=True)
        objs.append(str(o))
    exe = d / "host_wrappers"
    subprocess.run(["g++", "-std=c++11", "-O1", "-Wall", "-Wextra", "-Werror", *real, f"-I{src}",
                    str(ROOT / "tests" / "arduino" / "host_wrappers.cpp"), str(src / "Mecanav.cpp"), *objs,
                    "-lm", "-o", str(exe)], check=True)
    out = subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout
    return {ln.split()[0]: [float(v) for v in ln.split()[1:]] for ln in out.splitlines()}, request.param


def test_wrappers_kinematics_odometry_pid_controller_protocol(host_wrappers):
    v, _ = host_wrappers
    rel = 1e-6  # the classes take and give float (the geometry 0.0762f etc.), whatever mn_real_t is
    lx, ly, r = 0.22, 0.25, 0.0762
    assert v["kin_begin"] == [1] and v["kin_begin_bad"] == [0]
    # X-pattern mecanum inverse kinematics (rollers at -45, 45, 45, -45 deg seen from above):
    # w = (vx -+ vy -+ (lx + ly) omega) / r with FL (-, -), FR (+, +), RL (+, -), RR (-, +)
    np.testing.assert_allclose(v["wheels_vx"], [1 / r] * 4, rtol=rel)
    np.testing.assert_allclose(v["wheels_vy"], [-1 / r, 1 / r, 1 / r, -1 / r], rtol=rel)
    k = (lx + ly) / r
    np.testing.assert_allclose(v["wheels_omega"], [-k, k, -k, k], rtol=rel)
    # its least-squares inverse: vx = r/4 sum, vy = r/4 (-w0 + w1 + w2 - w3), omega = r/(4(lx+ly)) (-w0 + w1 - w2 + w3)
    w = np.array([10.0, 12.0, 11.0, 13.0])
    np.testing.assert_allclose(v["chassis"], [r / 4 * w.sum(), r / 4 * (-w[0] + w[1] + w[2] - w[3]),
                                              r / (4 * (lx + ly)) * (-w[0] + w[1] - w[2] + w[3])], rtol=rel)
    # one wheel turn of counts on every wheel: 2 pi r forward, no turn
    assert v["odom_begin"] == [1]
    np.testing.assert_allclose(v["odom_forward"], [2 * math.pi * r, 0.0, 0.0], rtol=rel, atol=1e-6)
    # the PID's defaults are robots/controller.toml's wheel loop; feedforward 1 / free speed
    wl = tomllib.loads((ROOT / "robots" / "controller.toml").read_text())["wheel_loop"]
    np.testing.assert_allclose(v["pid_default"], [wl["kp"], wl["ki"], wl["kff_free_speed_share"] / 50.0,
                                                  wl["out_max"]], rtol=1e-7)
    assert v["pid_begin"] == [1]
    assert v["pid_step"][0] == pytest.approx(wl["kp"] * (10.0 - 4.0), rel=1e-6)  # P only: kp * error
    pl = tomllib.loads((ROOT / "robots" / "controller.toml").read_text())["position_loop"]
    np.testing.assert_allclose(v["posctl_default"], [pl["v_max_mps"], pl["a_max_mps2"], pl["omega_max_radps"],
                                                     pl["pos_tol_m"], pl["heading_tol_rad"], pl["wheel_max_radps"]],
                               rtol=1e-7)
    assert v["posctl_begin"] == [1] and v["posctl_goal"] == [1] and v["posctl_running"] == [1]
    # the first step toward a goal straight ahead: all wheels forward, equal, limited by the
    # acceleration limit (a_max dt of speed in one step of 10 ms)
    first = np.array(v["posctl_first_step"])
    assert np.all(first > 0) and np.ptp(first) <= 1e-6 * first.max()
    assert first[0] * r <= pl["a_max_mps2"] * 0.01 * (1 + 1e-6)
    # a setpoint frame through a second link's decoder: the same values back; a corrupted one refused
    assert v["proto"] == [1, 0x01, 0, 3.5, -2.25, 1]
    assert v["proto_bad"] == [1, 1]
