"""mecanav.pil / mecanav.connect without the simulator: input checking, scenario [pil] table,
firmware limits, the host link's frames (through the core protocol) on a loopback port."""

from __future__ import annotations

import subprocess
import sys

import pytest

from mecanav import pil
from mecanav.errors import InputError


def test_fault_settings_map_and_reject():
    s = pil.fault_settings({"silence_slave": 1, "silence_t_s": 0.5, "corrupt_link": "host", "corrupt_rate": 0.01,
                            "corrupt_t_s": 0.0, "gyro_bad_parity_every": 9})
    assert s["fault.silence_slave"] == 1
    assert s["fault.silence_t_s"] == pytest.approx(pil.ROUTE_T_S + 0.5)  # relative to the route start
    assert s["fault.corrupt_link"] == "host" and s["gyro.bad_parity_every"] == 9
    for bad in ({"silence_slave": 2, "silence_t_s": 1}, {"corrupt_rate": 1.5}, {"freeze_wheel": 4, "freeze_t_s": 1},
                {"gyro_drop_t_s": -1}, {"unknown": 1}, {"silence_slave": 0}):
        with pytest.raises(InputError):
            pil.fault_settings(bad)


@pytest.mark.parametrize("key", ["silence_t_s", "corrupt_t_s", "freeze_t_s", "gyro_drop_t_s"])
@pytest.mark.parametrize("value", [float("nan"), float("inf"), -float("inf"), 1e9])
def test_fault_times_nan_and_inf_are_named_errors(key, value):
    """A NaN fault time compared false with every clock: the fault was armed and never fired, with
    no message (before 16:00 UTC). Now a named error with the allowed range."""
    pair = {"silence_t_s": ("silence_slave", 0), "corrupt_t_s": ("corrupt_link", 1),
            "freeze_t_s": ("freeze_wheel", 2)}.get(key)
    faults = {key: value}
    if pair:
        faults[pair[0]] = pair[1]
    with pytest.raises(InputError) as e:
        pil.fault_settings(faults)
    assert f"pil.faults.{key}" in str(e.value) and "finite time 0..3600 s" in str(e.value)


@pytest.mark.parametrize("setting", ["fault.freeze_t_s=nan", "fault.gyro_drop_t_s=inf", "fault.corrupt_rate=nan",
                                     "duration_s=nan", "battery_v=-inf"])
def test_harness_rejects_nan_and_inf_settings(tmp_path, setting):
    """The harness's own config parser (pil/src/pil_config.c): strtod accepts "nan" and "inf", the
    harness does not; the message names the key and what it accepts."""
    import subprocess

    if not pil.harness_path().exists():
        pytest.fail(f"{pil.harness_path()} is missing: `make pil-test` builds it first")
    key = setting.split("=")[0]
    cfg = tmp_path / "pil.cfg"
    cfg.write_text(setting.replace("=", " = ") + "\n")
    p = subprocess.run([str(pil.harness_path()), str(cfg)], capture_output=True, text=True, timeout=30)
    assert p.returncode == 2
    assert f"for '{key}' (allowed: " in p.stderr, p.stderr
    (tmp_path / "empty.cfg").write_text("# nothing\n")
    p = subprocess.run([str(pil.harness_path()), str(tmp_path / "empty.cfg"), setting], capture_output=True, text=True,
                       timeout=30)
    assert p.returncode == 2
    assert f"bad value {setting} (allowed: " in p.stderr, p.stderr


def test_scenario_pil_table(tmp_path):
    base = (pil.REPO_ROOT / "tests" / "pil" / "scenarios" / "pil_short.toml").read_text()
    f = tmp_path / "s.toml"
    f.write_text(base + "\n[pil.faults]\ngyro_drop_t_s = 1.0\n")
    sc, extra = pil.load_scenario(f)
    assert extra == {"faults": {"gyro_drop_t_s": 1.0}}
    assert sc.seed == 7
    f.write_text(base + "\n[pil]\nbogus = 1\n")
    with pytest.raises(InputError):
        pil.run(f)


def test_firmware_speeds_are_the_controller_files():
    import tomllib

    pl = tomllib.loads((pil.REPO_ROOT / "robots" / "controller.toml").read_text())["position_loop"]
    assert pil.firmware_speeds() == {k: pl[k] for k in ("v_max_mps", "a_max_mps2", "omega_max_radps", "alpha_max_radps2")}


def test_modes_the_firmware_lacks_are_input_errors():
    with pytest.raises(InputError):
        pil.run(pil.REPO_ROOT / "tests" / "pil" / "scenarios" / "pil_short.toml", mode="open")
    r = subprocess.run([sys.executable, "-m", "mecanav.cli", "pil", "tests/pil/scenarios/pil_short.toml", "--out",
                        "/nonexistent-dir/x", "--seed", "-1"], capture_output=True, text=True, cwd=pil.REPO_ROOT)
    assert r.returncode == 2


def test_host_link_frames_on_a_loopback_port():
    import serial

    from mecanav import protocol as P
    from mecanav.connect import HostLink

    ser = serial.serial_for_url("loop://", timeout=0.05)
    link = HostLink("loop://", serial_obj=ser)
    link.set_telemetry(20)
    link.set_waypoints([(1, 0, 0), (1, 1, 0.5)])
    link.start("nested-slip")
    link.stop()
    msgs = link.poll()  # the loopback returns what was sent: decode it as the master would
    assert [m.type for m in msgs] == ["set_telemetry", "set_waypoints", "start", "stop"]
    assert [m.seq for m in msgs] == [0, 1, 2, 3]
    assert msgs[1].fields["wp"] == [(1.0, 0.0, 0.0), (1.0, 1.0, 0.5)] or tuple(msgs[1].fields["wp"]) == ((1.0, 0.0, 0.0), (1.0, 1.0, 0.5))
    assert msgs[2].fields["odom_mode"] == 3  # MN_ODOM_SLIP_ID
    with pytest.raises(InputError):
        link.set_goal((1, float("nan"), 0))
    with pytest.raises(InputError):
        link.set_waypoints([])
    assert int(P.lib.MN_ODOM_SLIP_ID) == 3


def test_live_plot_and_terminal_line(monkeypatch):
    import matplotlib

    matplotlib.use("Agg")
    from mecanav.connect import LivePlot, format_line, telemetry_row

    t = {"t_ms": 1500, "pose": (0.5, 0.25, 0.1), "chassis": (0.2, 0.0, 0.0), "wheel_set_radps": (1, 2, 3, 4),
         "wheel_meas_radps": (1, 2, 3, 4), "gyro_radps": 0.01, "slip_mask": 0b0100, "posctl_mode": 1,
         "target_index": 1, "flags": 1 | 4, "host_t_s": 12.0}
    line = format_line(t)
    assert "x= +0.500" in line and "arrived" in line and "gyro-fault" in line and "slip=0100" in line
    row = telemetry_row(t)
    assert row[2:5] == [0.5, 0.25, 0.1] and row[-1] == 5
    plot = LivePlot()
    monkeypatch.setattr(plot, "last", -1e9)
    # a clock that moves 0.05 s per call: the test does not depend on how fast the machine draws
    import types

    import mecanav.connect as connect

    ticks = iter([100.0 + 0.05 * k for k in range(10)])
    monkeypatch.setattr(connect, "time", types.SimpleNamespace(monotonic=lambda: next(ticks)))
    for k in range(3):
        plot(dict(t, pose=(0.1 * k, 0.0, 0.0)))
    assert plot.xs == [0.0, 0.1, 0.2]
    assert list(plot.line.get_xdata()) == [0.0]  # drawn at most every 0.2 s: the first point only
