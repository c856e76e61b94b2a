"""The controller's gains and limits: robots/controller.toml, the one source for the firmware, the
SIL and the PIL.

:func:`load` reads and checks the file (every key required, no other key; an error names the key
and what is allowed). ``tools/gen_gains.py`` loads this module by its path (standard library
only, so it runs before the package is installed) to write ``core/include/mecanav/tuning.h``,
which the firmware and ``sil/src/sil.c`` include.

Example::

    from mecanav import tuning
    t = tuning.load()
    t["wheel_loop"]["kp"], t["position_loop"]["pos_tol_m"]
"""

from __future__ import annotations

import math
import tomllib
from functools import lru_cache
from pathlib import Path

try:
    from .paths import ROBOT_DIR as _ROBOT_DIR  # the checkout's robots/ or the package data
except ImportError:  # loaded by its path (tools/gen_gains.py), before the package is installed
    _ROBOT_DIR = Path(__file__).resolve().parents[2] / "robots"
CONTROLLER_TOML = _ROBOT_DIR / "controller.toml"

# section -> key -> kind: "real" (> 0), "real0" (>= 0), "int" (integer > 0)
SCHEMA: dict[str, dict[str, str]] = {
    "wheel_loop": {"kp": "real0", "ki": "real0", "kd": "real0", "kff_free_speed_share": "real0",
                   "integral_max": "real0", "out_max": "real", "slew_per_s": "real0"},
    "position_loop": {"k_pos_per_s": "real", "k_cross_per_s": "real", "k_heading_per_s": "real",
                      "corner_max_rad": "real0", "wheel_max_radps": "real", "pos_tol_m": "real",
                      "heading_tol_rad": "real", "v_max_mps": "real", "a_max_mps2": "real",
                      "omega_max_radps": "real", "alpha_max_radps2": "real"},
    "master": {"gyro_calibration_s": "real0", "position_hz": "int", "rpm_hz": "int", "slave_baud": "int"},
    "sil": {"single_kp": "real0", "single_slew_per_s": "real0", "single_ki_per_hz": "real0",
            "single_ki_max": "real0", "single_k_per_hz": "real", "single_k_max_per_s": "real",
            "open_speed_margin": "real"},
    "traction": {"slip_margin": "real", "grip_use": "real", "release_per_s": "real", "min_torque_duty": "real0",
                 "backoff": "real", "recover_mps2_per_s": "real0", "hold_s": "real",
                 "a_min_mps2": "real"},
}


class TuningError(ValueError):
    """A bad controller file; the message names the key and what is allowed."""


_ALLOWED = {"int": "an integer > 0", "real": "a finite number > 0", "real0": "a finite number >= 0"}


def _check(key: str, kind: str, v: object) -> float | int:
    bad = TuningError(f"{key} = {v!r}: allowed: {_ALLOWED[kind]}")
    if kind == "int":
        if isinstance(v, bool) or not isinstance(v, int) or v <= 0:
            raise bad
        return v
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise bad
    if v < 0 or (kind == "real" and v == 0):
        raise bad
    return float(v)


def parse(text: str, source: str = "controller.toml") -> dict[str, dict[str, float | int]]:
    """Check a controller file's text against SCHEMA: {section: {key: value}} in SCHEMA order."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise TuningError(f"{source}: not valid TOML ({exc})") from None
    for sec in data:
        if sec not in SCHEMA:
            raise TuningError(f"{sec}: unknown section; allowed: {', '.join(SCHEMA)}")
    out: dict[str, dict[str, float | int]] = {}
    for sec, keys in SCHEMA.items():
        table = data.get(sec)
        if not isinstance(table, dict):
            raise TuningError(f"{sec}: allowed: a table [{sec}] (required)")
        for k in table:
            if k not in keys:
                raise TuningError(f"{sec}.{k}: unknown key; allowed: {', '.join(keys)}")
        out[sec] = {}
        for k, kind in keys.items():
            if k not in table:
                raise TuningError(f"{sec}.{k}: missing; allowed: {_ALLOWED[kind]} (required)")
            out[sec][k] = _check(f"{sec}.{k}", kind, table[k])
    return out


def read(path: str | Path) -> dict[str, dict[str, float | int]]:
    p = Path(path)
    return parse(p.read_text(), str(p))


@lru_cache(maxsize=1)
def _default() -> dict[str, dict[str, float | int]]:
    return read(CONTROLLER_TOML)


def load() -> dict[str, dict[str, float | int]]:
    """robots/controller.toml, checked (a fresh copy: callers may change it)."""
    return {s: dict(t) for s, t in _default().items()}


def wheel_free_radps(no_load_speed_rpm: float, gear_ratio: float) -> float:
    """Wheel speed at full duty without load, rad/s: the motor's no-load speed through the gear."""
    return no_load_speed_rpm * 2.0 * math.pi / 60.0 / gear_ratio


def header_macros(t: dict[str, dict[str, float | int]] | None = None) -> dict[str, float | int]:
    """The macro names and values of core/include/mecanav/tuning.h for a controller file (without
    MN_TUNE_WHEEL_FREE_RADPS, which comes from the robot file)."""
    t = t or load()
    return {f"MN_TUNE_{s.upper()}_{k.upper()}": v for s, keys in t.items() for k, v in keys.items()}
