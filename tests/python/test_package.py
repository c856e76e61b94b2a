"""The package's single sources: the odometry mode table (mecanav.modes), the path helper
(mecanav.paths), the nominal geometry of the log replay (mecanav.replay) and the statistics
(mecanav.stats), each checked against what it stands for: the C enum and the SIL's own choice of
odometry, the checkout's layout, the robot file, hand values."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import pytest

from mecanav import _native, modes, paths, replay, scenario, sil, stats

ROOT = Path(__file__).resolve().parents[2]


def test_mode_table_is_the_c_enum():
    lib = _native.lib
    values = modes.odom_mode_values()
    assert list(values) == ["wheels", "lsq-gyro", "paper-triplet", "slip-id"]
    # every mn_odom_mode_t value once, in the enum's order
    assert list(values.values()) == list(range(int(lib.MN_ODOM_MODE_COUNT)))


@pytest.mark.parametrize("controller", sorted(modes.CONTROLLER_ODOM_MODE))
def test_controller_modes_run_the_odometry_the_sil_gives_its_master(controller):
    # read back from sil.c: the odometry mode the SIL's master is initialised with
    ffi, lib = _native.ffi, _native.lib
    cfg = sil.native_config(scenario.load("straight"), mode=controller)
    sim = ffi.new("mns_sim_t *")
    assert lib.mns_init(sim, cfg) == 0
    assert int(sim.master.odom.cfg.mode) == modes.odom_mode_values()[modes.CONTROLLER_ODOM_MODE[controller]]


def test_host_start_accepts_odometry_and_controller_modes():
    m = modes.host_start_modes()
    assert set(m) == set(modes.ODOM_MODE_NAMES) | set(modes.CONTROLLER_ODOM_MODE)
    assert m["nested-slip"] == m["slip-id"] and m["nested"] == m["lsq-gyro"]


def test_paths_in_the_checkout():
    assert paths.checkout_root() == ROOT
    assert paths.SCENARIO_DIR == ROOT / "scenarios" and paths.ROBOT_DIR == ROOT / "robots"
    assert (paths.SCENARIO_DIR / "default.toml").is_file()
    assert paths.BENCH_SCENARIO_DIR == ROOT / "bench" / "scenarios"


def test_an_installed_copy_is_not_a_checkout(tmp_path):
    pkg = tmp_path / "lib" / "python3" / "site-packages" / "mecanav"
    pkg.mkdir(parents=True)
    assert paths.checkout_root(pkg) is None
    # a folder named python/ beside a pyproject.toml is not enough: the C sources must be there
    fake = tmp_path / "proj"
    (fake / "python" / "mecanav").mkdir(parents=True)
    (fake / "pyproject.toml").write_text("")
    assert paths.checkout_root(fake / "python" / "mecanav") is None


def test_nominal_geometry_is_the_robot_file():
    with open(ROOT / "robots" / "reference.toml", "rb") as f:
        rob = tomllib.load(f)
    r, gear, rpm = rob["robot"], rob["gear"]["ratio"], rob["motor"]["no_load_speed_rpm"]
    g = replay.nominal_geometry("straight")  # robot = "reference"
    assert (g.lx_m, g.ly_m, g.radius_m) == pytest.approx((r["lx_m"], r["ly_m"], r["wheel_radius_m"]))
    assert g.gear_ratio == pytest.approx(gear)
    assert g.counts_per_wheel_rev == pytest.approx(4 * rob["encoder"]["cpr"] * gear)  # x4 decoding
    assert g.wheel_free_speed_radps == pytest.approx(rpm * 2 * math.pi / 60 / gear)
    assert g.roller_angles_rad == pytest.approx(tuple(r[f"roller_angle_{w}_rad"] for w in ("fl", "fr", "rl", "rr")))


def test_mean_std_with_count_and_empty():
    assert stats.mean_std([1.0, 2.0, 6.0], count=True) == {"mean": 3.0, "std": math.sqrt(7.0), "n": 3}
    assert stats.mean_std(iter([5.0]), count=True) == {"mean": 5.0, "std": 0.0, "n": 1}
    assert stats.mean_std([], count=True) == {"mean": None, "std": None, "n": 0}
    assert stats.mean_std([]) == {"mean": None, "std": None}
    assert stats.rms([3.0, -4.0]) == pytest.approx(math.sqrt(12.5))
