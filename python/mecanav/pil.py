"""Processor-in-the-loop runs: the firmware ELF files on simulated chips (``build/pil/mecanav-pil``,
C on libsimavr, sources in ``pil/``) closing the loop through the plant.

Two layers:

- :func:`run_harness` runs the C harness on a settings dict (keys: ``docs/pil.md``) in a work
  directory and returns a :class:`HarnessRun` (summary JSON, truth log, the bytes the master sent
  on its host UART with their times). Used by the harness tests with the harness's own test
  firmware.
- :func:`run` runs a scenario (same files as ``mecanav run``) on the product firmware: the host
  commands (goal / waypoints, start) come from the scenario as a timed script, the master's
  telemetry is decoded with :mod:`mecanav.protocol`, and the result is a
  :class:`mecanav.result.RunResult` with the SIL's columns, so :mod:`mecanav.outputs` writes the same
  files.
"""

from __future__ import annotations

import json
import os
import subprocess
import time
from pathlib import Path
from typing import Any

import numpy as np

from . import paths
from .errors import MecanavError
from .modes import controller_odom_values
# the harness's files and the log built from a run: their own modules, their names available here
from .pil_harness import (F_CPU_HZ, HarnessRun, firmware_paths, harness_path, read_host_log, read_truth,
                          write_host_script, write_settings)
from .pil_log import _log_from, decode_host, firmware_report, tick_phase

REPO_ROOT = paths.ROOT


def run_harness(settings: dict[str, Any], workdir: "str | Path", *, host_script: list[tuple[float, bytes]] | None = None,
                timeout_s: float = 600.0, check: bool = True, show_output: bool = False) -> HarnessRun:
    """Run build/pil/mecanav-pil with ``settings`` in ``workdir``.

    The output files (truth.csv, host.log, summary.json) are placed in workdir unless the settings
    name them. ``host_script`` (list of (t_s, bytes)) selects host = script.
    Raises MecanavError when the binary is missing or exits with an error (``check``).
    """
    wd = Path(workdir)
    wd.mkdir(parents=True, exist_ok=True)
    exe = harness_path()
    if not exe.exists():
        raise MecanavError(f"{exe} is not built; run `make pil`")
    s = {"out.truth": wd / "truth.csv", "host.log": wd / "host.log", "out.summary": wd / "summary.json"}
    if host_script is not None:
        write_host_script(wd / "host_script.txt", host_script)
        s.update({"host": "script", "host.script": wd / "host_script.txt"})
    s.update(settings)
    cfg = wd / "pil.cfg"
    write_settings(cfg, s)
    # the harness dies with this process (PR_SET_PDEATHSIG in pil_main.c; it checks this pid)
    env = dict(os.environ, MECANAV_PIL_PARENT_PID=str(os.getpid()))
    try:
        if show_output:  # interactive (pty): the user sees the pty path and the RTF line as they come
            proc = subprocess.run([str(exe), str(cfg)], cwd=wd, stderr=subprocess.PIPE, text=True,
                                  timeout=timeout_s, env=env)
            proc.stdout = ""
        else:
            proc = subprocess.run([str(exe), str(cfg)], cwd=wd, capture_output=True, text=True,
                                  timeout=timeout_s, env=env)
    except subprocess.TimeoutExpired:
        raise MecanavError(f"mecanav-pil did not finish within {timeout_s:g} s (stopped)") from None
    if check and proc.returncode != 0:
        raise MecanavError(f"mecanav-pil failed ({proc.returncode}): {proc.stderr.strip()[-2000:]}")
    summary = json.loads(Path(s["out.summary"]).read_text()) if Path(s["out.summary"]).exists() else {}
    return HarnessRun(summary, read_truth(Path(s["out.truth"])), read_host_log(Path(s["host.log"])),
                      proc.stdout, wd, s)


# --------------------------------------------------------------------------------------------
# Scenario runs on the product firmware
# --------------------------------------------------------------------------------------------

# Controller modes the firmware implements (nested loops; the odometry mode is the host's choice,
# mapped as the SIL maps them so that the two runs compare like with like).
ODOM_MODES = controller_odom_values()  # mn_odom_mode_t per controller mode, as sil.c maps them
def firmware_gyro_cal_s() -> float:
    """The master's start-up gyro calibration time (robots/controller.toml [master]
    gyro_calibration_s, which the firmware is built with: master_config.h MST_GYRO_CAL_S)."""
    from . import tuning

    return float(tuning.load()["master"]["gyro_calibration_s"])


ROUTE_T_S = 0.5 + firmware_gyro_cal_s()
"""Harness time at which the host sends the route and starts: the chips boot, the slaves' first
status frames arrive and the master initialises its odometry within a few ticks, then averages
the gyro at rest for MST_GYRO_CAL_S (the master refuses START until then); 0.5 s of margin on top.
The run's log time t = 0 is this instant, as the SIL's t = 0 is its start (after its own
`gyro_calibration_s` at rest)."""
TELEMETRY_PERIOD_MS = 10
TRUTH_PERIOD_S = 0.005

# What the firmware knows at compile time (robots/controller.toml, built into master_config.h):
# its limits until a HOST_SET_LIMITS changes them (the scripted session sends the scenario's).
_FW_SPEED_KEYS = ("v_max_mps", "a_max_mps2", "omega_max_radps", "alpha_max_radps2")


def firmware_speeds() -> dict[str, float]:
    """The speed limits compiled into the master firmware (robots/controller.toml [position_loop])."""
    from . import tuning

    pl = tuning.load()["position_loop"]
    return {k: float(pl[k]) for k in _FW_SPEED_KEYS}


# Scenario settings the SIL honours that the host link cannot carry: the firmware has them built in
# (robots/controller.toml, hal/pins.h), so a scenario that asks for another value is refused by name.
# scenario key -> (controller.toml section, key)
_FW_FIXED = {
    "controller.position_hz": ("master", "position_hz"),
    "controller.rpm_hz": ("master", "rpm_hz"),
    "controller.uart_baud": ("master", "slave_baud"),
    "route.tolerance_m": ("position_loop", "pos_tol_m"),
    "route.heading_tolerance_rad": ("position_loop", "heading_tol_rad"),
    "sensors.gyro_calibration_s": ("master", "gyro_calibration_s"),
}
# scenario [gains] key -> controller.toml (section, key); the single_* keys only act in the
# single mode, which the firmware does not run (refused with the mode)
_FW_GAINS = {
    "rpm_kp": ("wheel_loop", "kp"), "rpm_ki": ("wheel_loop", "ki"), "rpm_kd": ("wheel_loop", "kd"),
    "rpm_slew_per_s": ("wheel_loop", "slew_per_s"), "k_pos_per_s": ("position_loop", "k_pos_per_s"),
    "k_cross_per_s": ("position_loop", "k_cross_per_s"), "k_heading_per_s": ("position_loop", "k_heading_per_s"),
}
# robot parameters the master's firmware is built for (master_config.h, slave_config.h): the
# reference robot's. The plant takes any robot; the SIL's master uses the robot's nominal values
# for these, the firmware cannot.
_FW_ROBOT_KEYS = (("robot", "lx_m"), ("robot", "ly_m"), ("robot", "wheel_radius_m"),
                  ("robot", "roller_angle_fl_rad"), ("robot", "roller_angle_fr_rad"),
                  ("robot", "roller_angle_rl_rad"), ("robot", "roller_angle_rr_rad"),
                  ("encoder", "cpr"), ("gear", "ratio"), ("motor", "no_load_speed_rpm"))


def check_firmware_settings(sc, raw: dict[str, Any] | None = None) -> None:
    """Refuse (InputError naming the key) a scenario setting that the SIL honours but that cannot
    reach the firmware: the speeds go through HOST_SET_LIMITS and the plant, floor, start, route,
    sensor factors and seed through the harness; everything else the firmware has built in
    (robots/controller.toml) must be asked for at its built-in value. ``raw`` is the file's table
    before defaults: ``controller.arithmetic = "float"`` is refused only when the file says so
    (the firmware always runs its fixed-point twins; the SIL's default is float)."""
    from . import robot as _robot
    from . import tuning
    from .errors import InputError

    t = tuning.load()
    d = sc.data
    for key, (sec, k) in _FW_FIXED.items():
        a, b = key.split(".")
        v, fw = d[a][b], t[sec][k]
        if v != fw:
            raise InputError(key, v, f"{fw!r}: the value the firmware is built with (robots/controller.toml "
                             f"[{sec}] {k}); the host link cannot change it")
    for key, v in d.get("gains", {}).items():
        if key in _FW_GAINS:
            sec, k = _FW_GAINS[key]
            if v != t[sec][k]:
                raise InputError(f"gains.{key}", v, f"{t[sec][k]!r}: the firmware's gain (robots/controller.toml "
                                 f"[{sec}] {k}); [gains] overrides act in the SIL only")
        elif key == "rpm_kff":
            raise InputError("gains.rpm_kff", v, "no value: the firmware's feedforward is built in "
                             "(robots/controller.toml [wheel_loop] kff_free_speed_share)")
    for key, v in d.get("traction", {}).items():
        if v != t["traction"][key]:
            raise InputError(f"traction.{key}", v, f"{t['traction'][key]!r}: the firmware's value "
                             f"(robots/controller.toml [traction] {key}); a [traction] override acts in the SIL only")
    arith = ((raw or {}).get("controller") or {}).get("arithmetic")
    if arith is not None and arith != "fixed":
        raise InputError("controller.arithmetic", arith, '"fixed": the firmware runs the fixed-point twins')
    if sc.robot_params:
        ref = _robot.params_to_dict(_robot.default_params())
        for sec, k in _FW_ROBOT_KEYS:
            v = sc.robot_params[sec][k]
            if v != ref[sec][k]:
                raise InputError(f"robot.{sec}.{k}", v, f"{ref[sec][k]!r}: the reference robot's, which the "
                                 "firmware is built for (master_config.h, slave_config.h)")


def _proto():
    from . import protocol  # core-ctl's wrapper of core/src/protocol.c

    return protocol


def host_commands(entries: Any) -> list[tuple[float, str, dict[str, Any]]]:
    """Scenario ``[[pil.host]]`` entries -> (t_s after the route start, message type, fields).

    Each entry: ``t_s`` and ``type`` = "stop", "start" (optional ``mode``), "set_goal" (``goal`` =
    [x, y, theta]), "set_waypoints" (``waypoints``) or "set_telemetry" (``period_ms``)."""
    from .errors import InputError

    out = []
    if entries is None:
        return out
    if not isinstance(entries, list):
        raise InputError("pil.host", entries, "an array of tables [[pil.host]]")
    for i, e in enumerate(entries):
        key = f"pil.host[{i}]"
        if not isinstance(e, dict) or "t_s" not in e or "type" not in e:
            raise InputError(key, e, "a table with t_s and type")
        t = e["t_s"]
        if isinstance(t, bool) or not isinstance(t, (int, float)) or t < 0:
            raise InputError(f"{key}.t_s", t, "a time >= 0 s after the route start")
        typ = e["type"]
        extra = {k: v for k, v in e.items() if k not in ("t_s", "type")}
        if typ == "stop" and not extra:
            out.append((float(t), "stop", {}))
        elif typ == "start" and set(extra) <= {"mode"}:
            m = extra.get("mode", "nested-slip")
            if m not in ODOM_MODES:
                raise InputError(f"{key}.mode", m, "one of " + ", ".join(ODOM_MODES))
            out.append((float(t), "start", {"odom_mode": ODOM_MODES[m]}))
        elif typ == "set_goal" and set(extra) == {"goal"}:
            out.append((float(t), "set_goal", {"goal": tuple(float(v) for v in extra["goal"])}))
        elif typ == "set_waypoints" and set(extra) == {"waypoints"}:
            out.append((float(t), "set_waypoints", {"wp": [tuple(float(v) for v in w) for w in extra["waypoints"]]}))
        elif typ == "set_telemetry" and set(extra) == {"period_ms"}:
            out.append((float(t), "set_telemetry", {"period_ms": int(extra["period_ms"])}))
        else:
            raise InputError(key, e, "type stop | start [mode] | set_goal goal | set_waypoints waypoints | "
                             "set_telemetry period_ms")
    return out


def scenario_limits(sc) -> dict[str, float]:
    """HOST_SET_LIMITS fields from a scenario's ``[speeds]`` table."""
    sp = sc.data["speeds"]
    return {"vmax_mps": float(sp["v_max_mps"]), "amax_mps2": float(sp["a_max_mps2"]),
            "omega_max_radps": float(sp["omega_max_radps"]), "alpha_max_radps2": float(sp["alpha_max_radps2"])}


def start_odom_byte(sc, mode: str) -> int:
    """START's odom_mode byte: the mode's mn_odom_mode_t, | MN_START_TRACTION when the scenario
    asks for traction control (the slaves' wheel loops; the firmware master has no grip-aware
    limits, docs/control.md)."""
    return ODOM_MODES[mode] | (int(_proto().lib.MN_START_TRACTION) if sc.data["controller"]["traction"] else 0)


def host_script_for(sc, mode: str, t_route_s: float = ROUTE_T_S,
                    extra: list[tuple[float, str, dict[str, Any]]] | None = None) -> list[tuple[float, bytes]]:
    """The scripted host session of a scenario: telemetry on, the scenario's ``[speeds]`` limits
    (HOST_SET_LIMITS), the route, start (with the odometry mode), as ``mecanav connect`` would send
    them; then the scenario's ``[[pil.host]]`` commands."""
    P = _proto()
    wps = [tuple(map(float, w)) for w in sc.waypoints]
    msgs = [
        (t_route_s - 0.2, P.encode(P.Message("set_telemetry", 0, {"period_ms": TELEMETRY_PERIOD_MS}))),
        (t_route_s - 0.1, P.encode(P.Message("set_limits", 1, scenario_limits(sc)))),
        (t_route_s - 0.01, P.encode(P.Message("set_waypoints", 2, {"wp": wps}))),
        (t_route_s, P.encode(P.Message("start", 3, {"odom_mode": start_odom_byte(sc, mode)}))),
    ]
    for k, (t, typ, fields) in enumerate(extra or []):
        msgs.append((t_route_s + t, P.encode(P.Message(typ, (4 + k) & 0xFF, fields))))
    # a leading 0x00 resynchronises the master's decoder (protocol.h: empty frames are ignored)
    return [(t, b"\x00" + b) for t, b in msgs]


def _blob(ffi, ptr) -> bytes:
    return bytes(ffi.buffer(ptr))


def scenario_settings(sc, mode: str, seed: int, workdir: Path, fw: dict[str, Path]) -> dict[str, Any]:
    """Harness settings for a scenario: plant parameters and floor exactly as the SIL builds them
    (mecanav.sil.native_config, with the scenario's sensor and spread scale factors and its
    integration step 1/plant_hz applied as sil.c applies them), the start pose, the duration
    (route time + the boot margin)."""
    from . import sil
    from ._native import ffi

    cfg = sil.native_config(sc, mode=mode, seed=seed)
    p = ffi.new("mnp_params_t *")
    p[0] = cfg.plant
    p.gyro_noise_density_dps_rthz *= cfg.gyro_noise_scale
    p.gyro_bias_sigma_dps *= cfg.gyro_bias_scale
    p.gyro_bias_drift_dps_rts *= cfg.gyro_bias_scale
    p.spread_wheel_radius *= cfg.spread_scale
    p.spread_motor_constants *= cfg.spread_scale
    p.spread_friction *= cfg.spread_scale
    p.substep_s = (1.0 / cfg.plant_hz) * (1.0 + 1e-9)  # the SIL's plant step (sil.c), controller.plant_hz
    (workdir / "plant_params.bin").write_bytes(_blob(ffi, p))
    floor = ffi.new("mnp_floor_t *")
    floor[0] = cfg.floor
    (workdir / "plant_floor.bin").write_bytes(_blob(ffi, floor))
    x0, y0, th0 = sc.start
    return {
        "master.elf": fw["master"], "slave0.elf": fw["slave"], "slave1.elf": fw["slave"],
        "duration_s": ROUTE_T_S + float(sc.data["duration_s"]), "seed": int(seed),
        "plant.params": workdir / "plant_params.bin", "plant.floor": workdir / "plant_floor.bin",
        "pose.x_m": x0, "pose.y_m": y0, "pose.theta_rad": th0,
        "battery_v": float(cfg.plant.driver_supply_v), "truth.period_s": TRUTH_PERIOD_S,
    }


# Largest fault time accepted (s after the route start): the longest scenario the schema allows.
FAULT_T_MAX_S = 3600.0


def fault_settings(faults: dict[str, Any] | None) -> dict[str, Any]:
    """Scenario ``[pil.faults]`` table -> harness keys (times relative to the route start).

    Keys: ``silence_slave`` (0/1) + ``silence_t_s`` (+ ``silence_dir``: both, to_master, to_slave);
    ``corrupt_link`` (0, 1 or "host") + ``corrupt_rate`` (per byte) + ``corrupt_t_s``;
    ``freeze_wheel`` (0..3, FL FR RL RR) + ``freeze_t_s``; ``gyro_drop_t_s``; ``gyro_bad_parity_every``.
    """
    from .errors import InputError

    out: dict[str, Any] = {}
    if not faults:
        return out
    allowed = {"silence_slave", "silence_t_s", "silence_dir", "corrupt_link", "corrupt_rate", "corrupt_t_s",
               "freeze_wheel", "freeze_t_s", "gyro_drop_t_s", "gyro_bad_parity_every"}
    for k, v in faults.items():
        if k not in allowed:
            raise InputError(f"pil.faults.{k}", v, "one of " + ", ".join(sorted(allowed)), "unknown key")
        if k.endswith("_t_s"):
            # not (v >= 0): NaN fails every comparison and would arm a fault that never fires
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (0 <= v <= FAULT_T_MAX_S):
                raise InputError(f"pil.faults.{k}", v, f"a finite time 0..{FAULT_T_MAX_S:g} s after the route start")
            out[f"fault.{k}"] = ROUTE_T_S + float(v)
        elif k == "gyro_bad_parity_every":
            if isinstance(v, bool) or not isinstance(v, int) or v < 0:
                raise InputError(f"pil.faults.{k}", v, "an integer >= 0 (0 = never)")
            out["gyro.bad_parity_every"] = v
        elif k == "silence_slave":
            if v not in (0, 1) or isinstance(v, bool):
                raise InputError(f"pil.faults.{k}", v, "0 (FL, FR) or 1 (RL, RR)")
            out[f"fault.{k}"] = v
        elif k == "silence_dir":
            if v not in ("both", "to_master", "to_slave"):
                raise InputError(f"pil.faults.{k}", v, "both, to_master or to_slave")
            out[f"fault.{k}"] = v
        elif k == "corrupt_link":
            if v not in (0, 1, "host") or isinstance(v, bool):
                raise InputError(f"pil.faults.{k}", v, '0, 1 or "host"')
            out[f"fault.{k}"] = v
        elif k == "corrupt_rate":
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0 <= v <= 1:
                raise InputError(f"pil.faults.{k}", v, "a probability per byte, 0..1")
            out[f"fault.{k}"] = float(v)
        elif k == "freeze_wheel":
            if v not in (0, 1, 2, 3) or isinstance(v, bool):
                raise InputError(f"pil.faults.{k}", v, "0..3 (FL, FR, RL, RR)")
            out[f"fault.{k}"] = v
    for pair in (("silence_slave", "silence_t_s"), ("corrupt_link", "corrupt_t_s"), ("freeze_wheel", "freeze_t_s")):
        if (pair[0] in faults) != (pair[1] in faults):
            raise InputError(f"pil.faults.{pair[1]}", faults.get(pair[1]), f"given together with {pair[0]}")
    return out


# The firmware's diagnostic structs (firmware/master/diag.h, firmware/slave/slave_diag.h): one
# global of uint16_t fields each, readable by symbol. The harness dumps their RAM at the end.
DIAG_SYMBOLS = {"master": ("fw_diag", "firmware/master/diag.h"), "slave": ("fw_slave_diag", "firmware/slave/slave_diag.h")}


def _symbol(elf: Path, name: str) -> tuple[int, int] | None:
    """(data-space address, size) of a RAM symbol of an AVR ELF, through the harness's avr-sym
    (pil/src/pil_elf.c, built beside mecanav-pil); None if absent."""
    try:
        out = subprocess.run([str(harness_path().parent / "avr-sym"), str(elf), name], capture_output=True, text=True,
                             timeout=30).stdout
    except (OSError, subprocess.TimeoutExpired):
        return None
    parts = out.split()
    if len(parts) == 4 and parts[0] == name and parts[3] == "data":
        return int(parts[1], 16) & 0xFFFF, int(parts[2])  # RAM symbols live at 0x800000 + addr
    return None


def _diag_fields(header: Path) -> list[tuple[str, int]]:
    """(field, count) of the uint16_t-only diag struct in a firmware header."""
    import re

    try:
        text = header.read_text()
    except OSError:
        return []
    m = re.search(r"typedef struct \w+ \{(.*?)\}", text, re.S)
    if not m:
        return []
    fields = []
    for fm in re.finditer(r"uint16_t\s+(\w+)\s*(?:\[(\d+)\])?\s*;", m.group(1)):
        fields.append((fm.group(1), int(fm.group(2) or 1)))
    return fields


def diag_dump_settings(fw: dict[str, Path]) -> tuple[dict[str, Any], dict[str, Any]]:
    """Harness dump.* settings for the firmware's diag structs, and what is needed to decode them."""
    settings: dict[str, Any] = {}
    layout: dict[str, Any] = {}
    for chip, key in (("master", "master"), ("slave0", "slave"), ("slave1", "slave")):
        sym, header = DIAG_SYMBOLS[key]
        loc = _symbol(Path(fw[key]), sym)
        fields = _diag_fields(REPO_ROOT / header)
        if loc is None or not fields or sum(n for _, n in fields) * 2 != loc[1]:
            continue  # absent, or the header does not describe the symbol's size: do not guess
        settings[f"dump.{chip}"] = f"0x{loc[0]:x}:{loc[1]}"
        layout[chip] = fields
    return settings, layout


def decode_diag(summary: dict[str, Any], layout: dict[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for chip, fields in layout.items():
        dumps = summary.get("memory", {}).get(chip, [])
        if not dumps:
            continue
        raw = bytes.fromhex(dumps[0]["hex"])
        vals = [int.from_bytes(raw[2 * i:2 * i + 2], "little") for i in range(len(raw) // 2)]
        d: dict[str, Any] = {}
        k = 0
        for name, n in fields:
            d[name] = vals[k] if n == 1 else vals[k:k + n]
            k += n
        if "load_permille" in d:
            d["load_pct"] = d["load_permille"] / 10.0
        out[chip] = d
    return out


def load_scenario(source) -> tuple[Any, dict[str, Any]]:
    """A scenario plus its ``[pil]`` table (PIL-only options, e.g. ``[pil.faults]``). The SIL's
    loader knows nothing of ``[pil]``, so it is taken out before validation: the same file then
    also runs in ``mecanav run`` once the table is removed, and everything else is checked by the
    SIL's rules."""
    from . import scenario as _scenario
    from .errors import InputError

    if isinstance(source, dict):
        d = dict(source)
        extra = d.pop("pil", {}) or {}
        return _scenario.from_dict(d), extra
    if isinstance(source, (str, Path)) and str(source).endswith(".toml") and Path(source).exists():
        path = Path(source)
        d = _scenario.read_toml(path, "scenario")
        extra = d.pop("pil", {}) or {}
        if not isinstance(extra, dict):
            raise InputError("pil", extra, "a table")
        return _scenario.from_dict(d, base_dir=path.parent, name=path.stem, path=path), extra
    return _scenario.load(source), {}


def _raw_table(source) -> dict[str, Any] | None:
    """A scenario's table as written (before defaults), for the keys whose default is not the
    firmware's; None for a Scenario object."""
    import tomllib

    from . import scenario as _scenario

    if isinstance(source, dict):
        return source
    if isinstance(source, (str, Path)) or source is None:
        try:
            path = _scenario.DEFAULT_SCENARIO if source is None else _scenario._resolve_name(str(source))
            return tomllib.loads(Path(path).read_text())
        except (OSError, tomllib.TOMLDecodeError):
            return None  # load_scenario already read it: cannot happen short of a race
    return None


def run(scenario: "str | Any | None" = None, *, mode: str | None = None, seed: int | None = None,
        workdir: "str | Path | None" = None, faults: dict[str, Any] | None = None,
        firmware: dict[str, Path] | None = None, timeout_s: float = 900.0, pty: bool = False):
    """Run one scenario on the product firmware in the co-simulation; returns a RunResult.

    The log has the SIL's columns (one row per telemetry message, 100 Hz): the true state from the
    plant, the estimate, wheel setpoints/measurements and slip flags from the firmware's telemetry
    (x_ref, y_ref, theta_ref from the firmware's MASTER_REFERENCE messages). ``info["pil"]``
    holds the firmware's reports, the loop measurements, the failsafe timings and the link
    counters; ``metrics["sim_realtime_factor"]`` is the harness's.
    Faults: ``faults`` dict or the scenario's ``[pil.faults]`` table (see :func:`fault_settings`).
    ``pty=True``: no scripted host; the master's USART0 is a pseudo-terminal (its path is printed)
    for ``mecanav connect``, the run is paced to real time, and the log starts at power-up.
    """
    from . import scenario as _scenario
    from .errors import InputError
    from .result import RunResult

    sc, extra = load_scenario(scenario)
    for k in extra:
        if k not in ("faults", "host"):
            raise InputError(f"pil.{k}", extra[k], "the tables pil.faults and [[pil.host]]", "unknown key")
    cmds = host_commands(extra.get("host"))
    m = mode or sc.mode
    if m not in ODOM_MODES:
        raise InputError("mode", m, "a mode the firmware implements: " + ", ".join(ODOM_MODES),
                         "the firmware runs nested loops only")
    sc = sc.with_overrides(mode=m, seed=seed)
    check_firmware_settings(sc, _raw_table(scenario))
    fw = firmware or firmware_paths()
    for k, p in fw.items():
        if not Path(p).exists():
            raise MecanavError(f"firmware {k} ELF {p} is missing; run `make firmware`")
    if faults is None:
        faults = extra.get("faults")
    fault_keys = fault_settings(faults)
    tmp = None
    if workdir is None:
        from . import outputs as _outputs

        tmp = _outputs.work_dir("pil")
        wd = tmp.__enter__()
    else:
        wd = Path(workdir)
        wd.mkdir(parents=True, exist_ok=True)
    try:
        settings = scenario_settings(sc, m, sc.seed, wd, fw)
        settings.update(fault_keys)
        dump_keys, diag_layout = diag_dump_settings(fw)
        settings.update(dump_keys)
        t0 = time.perf_counter()
        if pty:
            settings.update({"host": "pty", "realtime": 1, "host.pty_path_file": wd / "pty_path"})
            h = run_harness(settings, wd, timeout_s=timeout_s + settings["duration_s"], show_output=True)
            t_route = 0.0
        else:
            h = run_harness(settings, wd, host_script=host_script_for(sc, m, extra=cmds), timeout_s=timeout_s)
            t_route = ROUTE_T_S
        wall = time.perf_counter() - t0
        msgs, dec = decode_host(h.host_rx, tick_phase(h))
        log = _log_from(h, msgs, t_route)
        diag = decode_diag(h.summary, diag_layout)
        bias = diag.get("master", {}).get("gyro_bias")
        if bias is not None:  # int16 in 1e-5 rad/s (diag.h); frames sent before the calibration ended are raw
            b = (bias - 65536 if bias >= 32768 else bias) * 1e-5
            cal = (log["_flags"] & int(_proto().lib.MN_TELEM_GYRO_CAL)) == 0
            log["gyro_raw"] = log["gyro_rate"] + np.where(cal, b, 0.0)
        log.pop("_flags")
        rtf = float(h.summary.get("sim_realtime_factor", float("nan")))
        res = RunResult.from_log(log, sc, sim_realtime_factor=rtf, mode=m, seed=sc.seed, wall_time_s=wall)
        fw_speeds = firmware_speeds()
        speeds = {k: float(sc.data["speeds"][k]) for k in _FW_SPEED_KEYS}
        res.info["pil"] = firmware_report(h, msgs, dec, t_route)
        # MASTER_HEALTH (docs/protocol.md): gyro frame rate, why START is refused, link losses,
        # frozen encoders; the refused STARTs with their reasons
        P = _proto()
        health = [(t, dict(m.fields)) for t, m in msgs if m.type == "health"]
        res.info["pil"]["health_reports"] = len(health)
        res.info["pil"]["health_last"] = health[-1][1] if health else None
        res.info["pil"]["start_refused"] = [
            {"t_s": t - t_route, "status": int(m.fields["status"]),
             "reason": P.START_BLOCK_NAMES.get(next((hf["last_refusal"] for th, hf in health if th >= t), -1))}
            for t, m in msgs if m.type == "ack" and int(m.fields["acked_type"]) == int(P.lib.MN_MSG_HOST_START)
            and int(m.fields["status"]) != int(P.lib.MN_OK)]
        # the scenario's limits were sent with HOST_SET_LIMITS: used if the master acknowledged
        # them with MN_OK, else it kept its compiled ones (master_config.h)
        lim_acks = [m.fields for _, m in msgs if m.type == "ack"
                    and int(m.fields["acked_type"]) == int(_proto().lib.MN_MSG_HOST_SET_LIMITS)]
        accepted = (not pty) and bool(lim_acks) and int(lim_acks[-1]["status"]) == int(_proto().lib.MN_OK)
        res.info["pil"]["speed_limits_ack"] = int(lim_acks[-1]["status"]) if lim_acks else None
        res.info["pil"]["speeds_compiled"] = fw_speeds
        res.info["pil"]["speeds_used"] = speeds if accepted else fw_speeds
        res.info["pil"]["speeds_differ_from_scenario"] = not accepted and speeds != fw_speeds
        res.info["pil"]["route_t_s"] = t_route
        # the firmware's own counters (fw_diag / fw_slave_diag, read from RAM at the end)
        res.info["pil"]["firmware_diag"] = diag
        res.info["pil"]["gyro_calibration_s"] = firmware_gyro_cal_s()
        tt = h.truth.get("t_s", np.array([]))
        rest = (tt >= 0.05) & (tt < 0.05 + firmware_gyro_cal_s())  # the master's calibration window
        if np.any(rest):  # the plant's own readings there (reference for the firmware's bias)
            res.info["pil"]["truth_gyro_at_rest"] = {
                "mean_radps": float(np.mean(h.truth["gyro_radps"][rest])), "samples": int(np.count_nonzero(rest)),
                "max_abs_omega_radps": float(np.max(np.abs(h.truth["omega_radps"][rest])))}
        res.info["pil"]["harness_summary"] = h.summary
        return res
    finally:
        if tmp is not None:
            tmp.__exit__(None, None, None)
