"""Scenario files: robot, floor, route, speeds, controller, sensors — validated before anything runs.

A scenario is a TOML file (read with :mod:`tomllib`) or a dict of the same shape. Every key is
checked before a simulation starts: an unknown key, a value of the wrong type or a value outside
its range raises :class:`mecanav.errors.InputError` whose message names the key by its dotted
path (``controller.mode``, ``route.waypoints[2]``), the value and what is allowed.

Layout (every section and key optional except ``route``; defaults in brackets)::

    name = "straight"                 # free text [file stem]
    description = "..."               # free text [""]
    seed = 1                          # 0 .. 2**32-1 [1]
    duration_s = 20.0                 # 0 < t <= 3600, the run stops here at the latest [60];
                                      # duration_s * position_hz <= 720000 (log rows, see MAX_LOG_ROWS)
    settle_s = 0.5                    # 0 .. 60: ... or this long after arrival; 0 = run to duration_s
    robot = "default"                 # a robot file robots/<name>.toml, a path, or an inline table

    [floor]
    mu = 0.7                          # 0 < mu <= 2 [0.7]
    [[floor.patch]]                   # up to 16 rectangles with their own mu (later ones win)
    x_min_m = 1.0
    x_max_m = 1.5
    y_min_m = -0.3
    y_max_m = 0.0
    mu = 0.15

    [start]
    x_m = 0.0                         # [0]
    y_m = 0.0                         # [0]
    theta_rad = 0.0                   # [0]

    [route]                           # either goal or waypoints (not both)
    goal = [2.0, 0.0, 0.0]            # [x_m, y_m, theta_rad]
    waypoints = [[1, 0, 0], [1, 1, 0]]  # up to 16 poses, driven in order, stop at the last
    tolerance_m = 0.01                # arrival radius [robots/controller.toml pos_tol_m: 0.01]
    heading_tolerance_rad = 0.02      # arrival heading band [heading_tol_rad: 0.02]

    [speeds]
    v_max_mps = 0.5                   # 0 < v <= 5 [0.5]
    a_max_mps2 = 1.0                  # 0 < a <= 20 [1.0]
    omega_max_radps = 2.0             # 0 < w <= 20 [2.0]
    alpha_max_radps2 = 4.0            # 0 < alpha <= 100 [4.0]

    [controller]
    mode = "nested"                   # open, single, nested, nested-slip-paper, nested-slip
    position_hz = 100                 # 1 .. 2000 [100, the firmware's]; the single loop runs at this rate
    rpm_hz = 1000                     # 10 .. 20000 [1000, the firmware's], a multiple of position_hz
    plant_hz = 10000                  # 5000 .. 200000 [10000], a multiple of rpm_hz (the plant's
                                      # substep 1/plant_hz is at most 0.2 ms, robot key sim.substep_s)
    uart_baud = 250000                # 1200 .. 2000000 [250000, the firmware's master <-> slave link]
    arithmetic = "float"              # the master's maths: "float" (the core's float modules) or
                                      # "fixed" (their fixed-point twins, as the ATmega2560 runs them)
    traction = false                  # traction control: slip-limited wheel loops + grip-aware limits
                                      # (nested modes, float arithmetic; docs/control.md)

    [traction]                        # its parameters [robots/controller.toml [traction]]
    slip_margin = 0.3                 # 0.05 .. 3, wheel loop: detection margin on the grip inertia
    grip_use = 0.9                    # 0.3 .. 1, torque cap = this x the floor's torque at a slip
    release_per_s = 0.5               # 0.01 .. 100, duty per second the cap rises while gripping
    min_torque_duty = 0.02            # 0 .. 0.5, no slip judgement below this duty above back-EMF
    backoff = 0.8                     # 0.3 .. 0.95, master: limit factor per slip episode
    recover_mps2_per_s = 0.5          # 0 .. 100, its rise once the wheels grip
    hold_s = 0.3                      # 0.01 .. 10, ... after this long without slip
    a_min_mps2 = 0.5                  # > 0 .. 20, never below this

    [gains]                           # optional SIL-only overrides of robots/controller.toml, the
                                      # gains the firmware runs (`mecanav pil` refuses this table)
    rpm_kp = 0.06                     # slaves' wheel-speed PID: duty per rad/s of error
    rpm_ki = 3.0                      # ... per rad of integrated error
    rpm_kd = 0.0                      # ... per rad/s^2 (derivative on measurement)
    rpm_kff = 0.0189                  # feedforward, duty per rad/s of setpoint [1 / free wheel speed]
    rpm_slew_per_s = 20.0             # duty slew limit, 0 = none
    k_pos_per_s = 4.0                 # position controller: along-track, cross-track, heading
    k_cross_per_s = 4.0
    k_heading_per_s = 4.0
    single_rpm_kp = 0.02              # the single loop's PID and position gains; when none is given
    single_rpm_ki = 0.8               # they follow the rate rule of docs/sil.md (lower below 70 Hz)
    single_k_pos_per_s = 4.0
    single_k_cross_per_s = 4.0
    single_k_heading_per_s = 4.0

    [sensors]
    gyro_noise_scale = 1.0            # 0 .. 10, times the ADXRS450 noise density [1]
    gyro_bias_scale = 1.0             # 0 .. 10, times the ADXRS450 bias and drift [1]
    spread_scale = 1.0                # 0 .. 10, times the unit-to-unit spread [1]
    gyro_calibration_s = 1.0          # 0 .. 60, start-up gyro bias averaging at rest [1, the firmware's]

The robot is a name (``robots/<name>.toml``), a path to a robot TOML (relative to the scenario
file's folder, never the current folder; made absolute in the validated data), or an inline table of the same sections (in a file: ``[robot.motor] resistance_ohm =
0.3``); it is read by :func:`mecanav.robot.load_robot`, which checks every key, type and range
against the plant's parameter table before anything runs.
"""

from __future__ import annotations

import copy
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from . import paths
from . import tuning as _tuning
from .errors import InputError

_TUNE = _tuning.load()  # robots/controller.toml: the firmware's values are the SIL's defaults
MODES = ("open", "single", "nested", "nested-slip-paper", "nested-slip", "nested-fused")
ARITHMETICS = ("float", "fixed")
MAX_WAYPOINTS = 16
MAX_PATCHES = 16
SEED_MAX = 2**32 - 1
# One run's log holds at most this many rows (one per position-loop tick): duration_s *
# controller.position_hz is checked against it. The log is kept in memory while the run is
# written; the largest allowed run (360 s at 2000 Hz) peaked at 975 MB resident in `mecanav run`
# with plots and MCAP (docs/sil.md, "Logs and metrics").
MAX_LOG_ROWS = 720_000

ROOT = paths.ROOT
SCENARIO_DIR = paths.SCENARIO_DIR
ROBOT_DIR = paths.ROBOT_DIR
DEFAULT_SCENARIO = SCENARIO_DIR / "default.toml"


# --- schema -------------------------------------------------------------------------------------
@dataclass(frozen=True)
class _Num:
    """A number (int accepted for float) in [lo, hi]; lo_open/hi_open make a bound strict."""

    default: float | None
    lo: float
    hi: float
    lo_open: bool = False
    hi_open: bool = False
    integer: bool = False

    def allowed(self) -> str:
        kind = "an integer" if self.integer else "a number"
        lo = f"{self.lo:g} <{'' if self.lo_open else '='}"
        hi = f"<{'' if self.hi_open else '='} {self.hi:g}"
        return f"{kind} with {lo} value {hi}"

    def check(self, key: str, v: Any) -> float | int:
        if isinstance(v, bool) or not isinstance(v, (int, float)) or (self.integer and not isinstance(v, int)):
            raise InputError(key, v, self.allowed(), f"got {type(v).__name__}")
        if isinstance(v, int) and abs(v) > 2**63:  # beyond every range here (and float's exact range)
            raise InputError(key, v, self.allowed(), "out of range")
        if not math.isfinite(v):
            raise InputError(key, v, self.allowed(), "not finite")
        if (v < self.lo or (self.lo_open and v == self.lo)) or (v > self.hi or (self.hi_open and v == self.hi)):
            raise InputError(key, v, self.allowed())
        return int(v) if self.integer else float(v)


def read_toml(path: "str | Path", key: str = "scenario") -> dict[str, Any]:
    """A TOML file as a dict; :class:`InputError` naming ``key`` for a missing file, a directory,
    a file that is not UTF-8 text, one that cannot be read, or bad TOML syntax."""
    path = Path(path)
    if path.is_dir():
        raise InputError(key, str(path), "a TOML file", "this is a directory")
    try:
        with open(path, "rb") as f:
            raw = f.read()
    except FileNotFoundError:
        raise InputError(key, str(path), "an existing TOML file", "no such file") from None
    except OSError as exc:
        raise InputError(key, str(path), "a readable TOML file", exc.strerror or str(exc)) from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(key, str(path), "a UTF-8 text file (TOML)",
                         f"byte {exc.start} is not UTF-8: {raw[exc.start:exc.start + 1]!r}") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(key, str(path), "a valid TOML file", str(exc)) from None


@dataclass(frozen=True)
class _Bool:
    default: bool | None

    def allowed(self) -> str:
        return "true or false"

    def check(self, key: str, v: Any) -> bool:
        if not isinstance(v, bool):
            raise InputError(key, v, self.allowed(), f"got {type(v).__name__}")
        return v


@dataclass(frozen=True)
class _Str:
    default: str | None
    choices: tuple[str, ...] | None = None

    def allowed(self) -> str:
        return "one of " + ", ".join(repr(c) for c in self.choices) if self.choices else "a string"

    def check(self, key: str, v: Any) -> str:
        if not isinstance(v, str):
            raise InputError(key, v, self.allowed(), f"got {type(v).__name__}")
        if self.choices and v not in self.choices:
            raise InputError(key, v, self.allowed())
        return v


_POS = 1e4  # coordinates in m: +-10 km is plenty and keeps the maths finite
_SCHEMA: dict[str, Any] = {
    "name": _Str(""),
    "description": _Str(""),
    "seed": _Num(1, 0, SEED_MAX, integer=True),
    "duration_s": _Num(60.0, 0.0, 3600.0, lo_open=True),
    "settle_s": _Num(0.5, 0.0, 60.0),
    "robot": None,  # special: str or table
    "pil": None,  # PIL-only options ([pil.faults], [[pil.host]]): checked by mecanav.pil, ignored by the SIL
    "floor": {
        "mu": _Num(0.7, 0.0, 2.0, lo_open=True),
        "patch": None,  # special: array of tables
    },
    "start": {
        "x_m": _Num(0.0, -_POS, _POS),
        "y_m": _Num(0.0, -_POS, _POS),
        "theta_rad": _Num(0.0, -2 * math.pi, 2 * math.pi),
    },
    "route": {
        "goal": None,  # special: pose
        "waypoints": None,  # special: list of poses
        "tolerance_m": _Num(_TUNE["position_loop"]["pos_tol_m"], 0.0, 1.0, lo_open=True),
        "heading_tolerance_rad": _Num(_TUNE["position_loop"]["heading_tol_rad"], 0.0, math.pi, lo_open=True),
    },
    "speeds": {
        "v_max_mps": _Num(0.5, 0.0, 5.0, lo_open=True),
        "a_max_mps2": _Num(1.0, 0.0, 20.0, lo_open=True),
        "omega_max_radps": _Num(2.0, 0.0, 20.0, lo_open=True),
        "alpha_max_radps2": _Num(4.0, 0.0, 100.0, lo_open=True),
    },
    "controller": {
        "mode": _Str("nested", MODES),
        "position_hz": _Num(_TUNE["master"]["position_hz"], 1, 2000, integer=True),
        "rpm_hz": _Num(_TUNE["master"]["rpm_hz"], 10, 20000, integer=True),
        "plant_hz": _Num(10000, 5000, 200000, integer=True),
        "uart_baud": _Num(_TUNE["master"]["slave_baud"], 1200, 2000000, integer=True),
        "arithmetic": _Str("float", ARITHMETICS),
        "traction": _Bool(False),
    },
    "traction": {  # traction control's parameters (robots/controller.toml [traction] by default)
        "slip_margin": _Num(_TUNE["traction"]["slip_margin"], 0.05, 3.0),
        "grip_use": _Num(_TUNE["traction"]["grip_use"], 0.3, 1.0),
        "release_per_s": _Num(_TUNE["traction"]["release_per_s"], 0.01, 100.0),
        "min_torque_duty": _Num(_TUNE["traction"]["min_torque_duty"], 0.0, 0.5),
        "backoff": _Num(_TUNE["traction"]["backoff"], 0.3, 0.95),
        "recover_mps2_per_s": _Num(_TUNE["traction"]["recover_mps2_per_s"], 0.0, 100.0),
        "hold_s": _Num(_TUNE["traction"]["hold_s"], 0.01, 10.0),
        "a_min_mps2": _Num(_TUNE["traction"]["a_min_mps2"], 0.0, 20.0, lo_open=True),
    },
    "gains": {  # every key optional (SIL only): robots/controller.toml otherwise (mns_config_default)
        "rpm_kp": _Num(None, 0.0, 10.0),
        "rpm_ki": _Num(None, 0.0, 100.0),
        "rpm_kd": _Num(None, 0.0, 1.0),
        "rpm_kff": _Num(None, 0.0, 1.0),
        "rpm_slew_per_s": _Num(None, 0.0, 1000.0),
        "k_pos_per_s": _Num(None, 0.0, 100.0, lo_open=True),
        "k_cross_per_s": _Num(None, 0.0, 100.0, lo_open=True),
        "k_heading_per_s": _Num(None, 0.0, 100.0, lo_open=True),
        "single_rpm_kp": _Num(None, 0.0, 10.0),
        "single_rpm_ki": _Num(None, 0.0, 100.0),
        "single_k_pos_per_s": _Num(None, 0.0, 100.0, lo_open=True),
        "single_k_cross_per_s": _Num(None, 0.0, 100.0, lo_open=True),
        "single_k_heading_per_s": _Num(None, 0.0, 100.0, lo_open=True),
    },
    "sensors": {
        "gyro_noise_scale": _Num(1.0, 0.0, 10.0),
        "gyro_bias_scale": _Num(1.0, 0.0, 10.0),
        "spread_scale": _Num(1.0, 0.0, 10.0),
        "gyro_calibration_s": _Num(_TUNE["master"]["gyro_calibration_s"], 0.0, 60.0),
    },
}
_OPTIONAL_TABLES = {"gains"}  # their keys have no default here: absent = the C default
_PATCH = {
    "x_min_m": _Num(None, -_POS, _POS),
    "x_max_m": _Num(None, -_POS, _POS),
    "y_min_m": _Num(None, -_POS, _POS),
    "y_max_m": _Num(None, -_POS, _POS),
    "mu": _Num(None, 0.0, 2.0, lo_open=True),
}
_POSE_AXES = (_Num(None, -_POS, _POS), _Num(None, -_POS, _POS), _Num(0.0, -2 * math.pi, 2 * math.pi))
_POSE_ALLOWED = "a pose [x_m, y_m, theta_rad] or a table {x_m, y_m, theta_rad}"


def _unknown(key: str, k: str, allowed: list[str]) -> InputError:
    return InputError(key, k, "one of the keys " + ", ".join(sorted(allowed)), "unknown key")


def _check_table(prefix: str, data: Any, schema: dict[str, Any]) -> dict[str, Any]:
    if not isinstance(data, dict):
        raise InputError(prefix or "scenario", data, "a table", f"got {type(data).__name__}")
    for k in data:
        if k not in schema:
            raise _unknown(f"{prefix}.{k}" if prefix else k, k, list(schema))
    out: dict[str, Any] = {}
    for k, spec in schema.items():
        key = f"{prefix}.{k}" if prefix else k
        if spec is None:
            if k in data:
                out[k] = data[k]
            continue
        if isinstance(spec, dict):
            out[k] = _check_table(key, data.get(k, {}), spec)
            continue
        if k in data:
            out[k] = spec.check(key, data[k])
        elif spec.default is not None:
            out[k] = spec.default
        elif prefix not in _OPTIONAL_TABLES:
            raise InputError(key, None, spec.allowed(), "missing")
    return out


def _check_pose(key: str, v: Any) -> tuple[float, float, float]:
    names = ("x_m", "y_m", "theta_rad")
    if isinstance(v, dict):
        for k in v:
            if k not in names:
                raise _unknown(f"{key}.{k}", k, list(names))
        vals = []
        for name, ax in zip(names, _POSE_AXES):
            if name in v:
                vals.append(ax.check(f"{key}.{name}", v[name]))
            elif ax.default is not None:
                vals.append(ax.default)
            else:
                raise InputError(f"{key}.{name}", None, ax.allowed(), "missing")
        return tuple(vals)  # type: ignore[return-value]
    if isinstance(v, list) and len(v) in (2, 3):
        vals = [ax.check(f"{key}[{i}]", x) for i, (ax, x) in enumerate(zip(_POSE_AXES, v))]
        if len(vals) == 2:
            vals.append(0.0)
        return tuple(vals)  # type: ignore[return-value]
    raise InputError(key, v, _POSE_ALLOWED)


def _check_robot(v: Any) -> Any:
    """A robot name (robots/<name>.toml), a path to a robot file, or an inline table."""
    if v is None:
        return "default"
    if isinstance(v, dict):
        return v
    if isinstance(v, str):
        return v
    raise InputError("robot", v, "a robot name (robots/<name>.toml), a path to a robot file or an inline table")


def _robot_path(spec: Any, base_dir: Path | None) -> Any:
    """A robot given as a file (``*.toml`` or a path with ``/``): relative to the scenario file's
    folder (``base_dir``; the current folder for a dict without one), made absolute so that the
    scenario means the same robot from any folder. Names and tables are returned unchanged."""
    if not isinstance(spec, str) or not (spec.endswith(".toml") or "/" in spec):
        return spec
    p = Path(spec).expanduser()
    if not p.is_absolute():
        p = (base_dir if base_dir is not None else Path.cwd()) / p
    return str(p.absolute())


def _validate_robot(spec: Any, base_dir: Path | None) -> dict[str, dict[str, float]]:
    """Load the robot through :mod:`mecanav.robot` (the plant's parameter table checks every key,
    type and range) and return all its parameters as nested sections (picklable)."""
    from . import robot as _robot

    spec = _robot_path(spec, base_dir)
    try:
        params = _robot.load_robot(spec)
    except InputError as exc:
        name = exc.name if exc.name == "robot" or exc.name.startswith("robot ") else f"robot.{exc.name}"
        raise InputError(name, exc.value, exc.allowed) from exc
    return _robot.params_to_dict(params)


def validate(data: dict[str, Any], *, base_dir: Path | None = None, name: str | None = None) -> dict[str, Any]:
    """Check a scenario dict and return it with every default filled in (a new dict)."""
    out = _check_table("", data, _SCHEMA)
    pil_table = out.pop("pil", None)
    if pil_table is not None and not isinstance(pil_table, dict):
        raise InputError("pil", pil_table, "a table of PIL-only options (pil.faults, pil.host)")
    out["robot"] = _check_robot(out.get("robot"))
    if not out["name"]:
        out["name"] = name or "scenario"
    # floor patches
    patches_in = out["floor"].pop("patch", [])
    if not isinstance(patches_in, list):
        raise InputError("floor.patch", patches_in, "an array of tables [[floor.patch]]")
    if len(patches_in) > MAX_PATCHES:
        raise InputError("floor.patch", len(patches_in), f"at most {MAX_PATCHES} patches")
    patches = []
    for i, p in enumerate(patches_in):
        key = f"floor.patch[{i}]"
        q = _check_table(key, p, _PATCH)
        if q["x_max_m"] <= q["x_min_m"]:
            raise InputError(f"{key}.x_max_m", q["x_max_m"], f"a number > x_min_m = {q['x_min_m']:g}")
        if q["y_max_m"] <= q["y_min_m"]:
            raise InputError(f"{key}.y_max_m", q["y_max_m"], f"a number > y_min_m = {q['y_min_m']:g}")
        patches.append(q)
    out["floor"]["patch"] = patches
    # route
    route = out["route"]
    has_goal, has_wp = "goal" in route, "waypoints" in route
    if has_goal and has_wp:
        raise InputError("route.waypoints", route["waypoints"], "either route.goal or route.waypoints, not both")
    if not has_goal and not has_wp:
        raise InputError("route.goal", None, _POSE_ALLOWED, "missing: the route needs a goal or waypoints")
    if has_goal:
        wps = [_check_pose("route.goal", route.pop("goal"))]
    else:
        raw = route.pop("waypoints")
        if not isinstance(raw, list) or not raw:
            raise InputError("route.waypoints", raw, f"a non-empty list of 1 to {MAX_WAYPOINTS} poses")
        if len(raw) > MAX_WAYPOINTS:
            raise InputError("route.waypoints", len(raw), f"1 to {MAX_WAYPOINTS} poses")
        wps = [_check_pose(f"route.waypoints[{i}]", w) for i, w in enumerate(raw)]
    route["waypoints"] = [list(w) for w in wps]
    # rates: integer ratios
    c = out["controller"]
    if c["rpm_hz"] % c["position_hz"]:
        raise InputError("controller.rpm_hz", c["rpm_hz"], f"a multiple of controller.position_hz = {c['position_hz']}")
    if c["plant_hz"] % c["rpm_hz"]:
        raise InputError("controller.plant_hz", c["plant_hz"], f"a multiple of controller.rpm_hz = {c['rpm_hz']}")
    if c["traction"] and (c["arithmetic"] != "float" or c["mode"] in ("open", "single")):
        raise InputError("controller.traction", True, "false with controller.mode open or single or with "
                         "controller.arithmetic = 'fixed' (traction control runs in the slaves' wheel loops "
                         "and the float position controller)")
    rows = out["duration_s"] * c["position_hz"]
    if rows > MAX_LOG_ROWS:
        raise InputError("duration_s", out["duration_s"],
                         f"at most {MAX_LOG_ROWS / c['position_hz']:g} s at controller.position_hz = "
                         f"{c['position_hz']} (duration_s * position_hz <= {MAX_LOG_ROWS} log rows)",
                         f"{rows:.0f} rows: the log would not fit in a bounded memory")
    return out


# --- loaded scenario ----------------------------------------------------------------------------
@dataclass
class Scenario:
    """A validated scenario: ``data`` holds every key with its default filled in;
    ``robot_params`` every plant parameter of the robot as nested sections (mecanav.robot)."""

    data: dict[str, Any]
    path: Path | None = None
    robot_params: Any = field(default=None, repr=False)

    @property
    def name(self) -> str:
        return self.data["name"]

    @property
    def mode(self) -> str:
        return self.data["controller"]["mode"]

    @property
    def seed(self) -> int:
        return self.data["seed"]

    @property
    def start(self) -> tuple[float, float, float]:
        s = self.data["start"]
        return (s["x_m"], s["y_m"], s["theta_rad"])

    @property
    def waypoints(self) -> list[tuple[float, float, float]]:
        return [tuple(w) for w in self.data["route"]["waypoints"]]  # type: ignore[misc]

    def route_polyline(self):
        """The reference route: start position followed by every waypoint, shape (n, 2)."""
        import numpy as np

        pts = [self.start[:2]] + [w[:2] for w in self.waypoints]
        return np.asarray(pts, dtype=float)

    def with_overrides(self, *, mode: str | None = None, seed: int | None = None,
                       traction: bool | None = None) -> "Scenario":
        """A copy with another controller mode, seed and/or traction control (validated like the
        file's keys)."""
        d = copy.deepcopy(self.data)
        if mode is not None:
            d["controller"]["mode"] = _SCHEMA["controller"]["mode"].check("mode", mode)
        if seed is not None:
            d["seed"] = _SCHEMA["seed"].check("seed", seed)
        if traction is not None:
            d["controller"]["traction"] = _SCHEMA["controller"]["traction"].check("traction", traction)
        c = d["controller"]
        if c["traction"] and (c["arithmetic"] != "float" or c["mode"] in ("open", "single")):
            raise InputError("traction", True, "false with mode open or single or with arithmetic 'fixed'")
        return Scenario(d, self.path, self.robot_params)

    def to_dict(self) -> dict[str, Any]:
        return copy.deepcopy(self.data)


def _resolve_name(name: str) -> Path:
    p = Path(name)
    if p.exists():
        return p
    cand = SCENARIO_DIR / (name if name.endswith(".toml") else name + ".toml")
    if cand.exists():
        return cand
    shipped = sorted(q.stem for q in SCENARIO_DIR.glob("*.toml")) if SCENARIO_DIR.is_dir() else []
    raise InputError("scenario", name, "an existing TOML file or a shipped scenario: " + ", ".join(shipped))


def from_dict(data: dict[str, Any], *, base_dir: Path | None = None, name: str | None = None, path: Path | None = None) -> Scenario:
    """Validate a scenario dict (same shape as the TOML file)."""
    d = validate(copy.deepcopy(data), base_dir=base_dir, name=name)
    d["robot"] = _robot_path(d["robot"], base_dir)
    robot_params = _validate_robot(d["robot"], base_dir)
    return Scenario(d, path, robot_params)


def load(source: "str | Path | dict[str, Any] | Scenario | None" = None) -> Scenario:
    """Load and validate a scenario: a path, a shipped scenario's name, a dict or a Scenario.

    ``None`` loads ``scenarios/default.toml``. Raises InputError naming the key for bad content,
    and for TOML syntax errors (key ``scenario``, the file and tomllib's message).
    """
    if source is None:
        source = DEFAULT_SCENARIO
    if isinstance(source, Scenario):
        return source
    if isinstance(source, dict):
        return from_dict(source)
    path = _resolve_name(str(source))
    data = read_toml(path, "scenario")
    return from_dict(data, base_dir=path.parent, name=path.stem, path=path)


def shipped() -> list[Path]:
    """Every scenario shipped in scenarios/."""
    return sorted(SCENARIO_DIR.glob("*.toml"))

