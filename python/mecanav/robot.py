"""Robot files: a TOML file of plant parameters read into the plant's ``mnp_params_t``.

The keys, units, allowed ranges and sources come from the plant's own parameter table
(``plant/src/plant_params.c``) through the binding, so this module holds no second list of
parameters. A robot file has one table per section (``[robot]``, ``[motor]``, ``[gear]``,
``[driver]``, ``[encoder]``, ``[gyro]``, ``[accel]``, ``[spread]``, ``[sim]``); any key left out
keeps the reference value (``robots/reference.toml``; the hardware: ``docs/plant.md``).

Examples
--------
>>> from mecanav import robot
>>> p = robot.params_from_dict({"robot": {"mass_kg": 25.0}})
>>> p.mass_kg, p.motor_resistance_ohm
(25.0, 0.299)
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

from . import paths
from .errors import InputError

REFERENCE_ROBOT = paths.ROBOT_DIR / "reference.toml"


@dataclass(frozen=True)
class ParamInfo:
    """One entry of the plant's parameter table."""

    index: int
    key: str  # "section.name"
    unit: str
    source: str
    min: float
    max: float
    integer: bool

    @property
    def allowed(self) -> str:
        kind = "integer" if self.integer else "number"
        unit = "" if self.unit == "1" else f" {self.unit}"
        return f"{kind} in [{self.min:g}, {self.max:g}]{unit}"


def _native():
    from . import _native as n

    return n


def param_table() -> list[ParamInfo]:
    """The plant's parameter table, in its order."""
    n = _native()
    ffi, lib = n.ffi, n.lib
    out = []
    for i in range(lib.mnp_param_count()):
        d = lib.mnp_param_desc(i)
        out.append(
            ParamInfo(
                index=i,
                key=ffi.string(d.key).decode(),
                unit=ffi.string(d.unit).decode(),
                source=ffi.string(d.source).decode(),
                min=d.min,
                max=d.max,
                integer=d.kind == lib.MNP_PARAM_UINT,
            )
        )
    return out


def default_params():
    """A new ``mnp_params_t *`` with the reference robot's values."""
    n = _native()
    p = n.ffi.new("mnp_params_t *")
    if n.lib.mnp_params_default(p) != 0:
        raise RuntimeError("mnp_params_default failed")
    return p


def get_param(params, key: str) -> float:
    """Value of one parameter by its key ("motor.resistance_ohm")."""
    n = _native()
    info = _by_key().get(key)
    if info is None:
        raise InputError("key", key, "a key of mecanav.robot.param_table()")
    out = n.ffi.new("double *")
    n.lib.mnp_param_get(params, info.index, out)
    return int(out[0]) if info.integer else out[0]


def set_param(params, key: str, value: Any) -> None:
    """Set one parameter, checking its type and range; raises InputError naming the key."""
    n = _native()
    info = _by_key().get(key)
    if info is None:
        raise InputError(key, value, "a key of the plant's parameter table", "unknown key")
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(key, value, info.allowed, f"wrong type {type(value).__name__}")
    if info.integer and not isinstance(value, int):
        raise InputError(key, value, info.allowed, "must be an integer")
    if isinstance(value, int) and abs(value) > 2**63:  # float() of it may overflow
        raise InputError(key, value, info.allowed, "out of range")
    v = float(value)
    if not math.isfinite(v) or not (info.min <= v <= info.max):
        raise InputError(key, value, info.allowed, "out of range")
    st = n.lib.mnp_param_set(params, info.index, v)
    if st != 0:
        raise InputError(key, value, info.allowed, n.ffi.string(n.lib.mn_status_str(st)).decode())


def params_from_dict(data: Mapping[str, Any], base=None):
    """``mnp_params_t *`` from nested sections ``{"motor": {"resistance_ohm": 0.3}, ...}``.

    Starts from ``base`` (copied) or the reference robot. Unknown sections or keys, wrong types
    and out-of-range values raise :class:`~mecanav.errors.InputError` naming the key.
    """
    n = _native()
    params = n.ffi.new("mnp_params_t *")
    if base is None:
        n.lib.mnp_params_default(params)
    else:
        params[0] = base[0]
    if not isinstance(data, Mapping):
        raise InputError("robot", data, "a table of sections")
    sections = sorted({k.split(".")[0] for k in _by_key()})
    for section, table in data.items():
        if section not in sections:
            raise InputError(str(section), table, f"one of the sections {', '.join(sections)}", "unknown section")
        if not isinstance(table, Mapping):
            raise InputError(str(section), table, "a table of key = value", "wrong type")
        for name, value in table.items():
            set_param(params, f"{section}.{name}", value)
    check_layout(params)
    return params


LAYOUT_KEYS = ("robot.lx_m", "robot.ly_m", "robot.wheel_radius_m", "robot.roller_angle_fl_rad",
               "robot.roller_angle_fr_rad", "robot.roller_angle_rl_rad", "robot.roller_angle_rr_rad")


def check_layout(params) -> None:
    """The wheel layout (wheels at (+-lx, +-ly), the four roller angles) must let the wheels
    observe vx, vy and omega, as the master's kinematics needs (``mn_kin_init``); else
    :class:`InputError` naming the roller-angle keys."""
    from . import kinematics as _kin

    v = {k: get_param(params, k) for k in LAYOUT_KEYS}
    lx, ly, r = v["robot.lx_m"], v["robot.ly_m"], v["robot.wheel_radius_m"]
    sx, sy = (1, 1, -1, -1), (1, -1, 1, -1)
    angles = [v[f"robot.roller_angle_{w}_rad"] for w in ("fl", "fr", "rl", "rr")]
    wheels = [_kin.WheelGeometry(sx[i] * lx, sy[i] * ly, 0.0, angles[i], r) for i in range(4)]
    try:
        _kin.Kinematics(wheels)
    except InputError as exc:
        raise InputError("robot.roller_angle_fl_rad .. robot.roller_angle_rr_rad",
                         [round(a, 6) for a in angles],
                         "roller angles with which the four wheels at (+-lx_m, +-ly_m) observe vx, vy and "
                         "omega (the X pattern: -pi/4, pi/4, pi/4, -pi/4)", "singular wheel layout") from exc


ROBOT_DIR = REFERENCE_ROBOT.parent


def load_robot(spec: str | Path | Mapping[str, Any]):
    """A new ``mnp_params_t *`` from a robot: a name (``robots/<name>.toml``; ``"default"`` is
    the reference robot), a path to a robot TOML file, or an inline table of sections."""
    if isinstance(spec, Mapping):
        return params_from_dict(spec)
    if not isinstance(spec, (str, Path)):
        raise InputError("robot", spec, "a robot name, a path to a robot TOML file or a table")
    path = Path(spec)
    if isinstance(spec, str) and not spec.endswith(".toml") and "/" not in spec:
        name = "reference" if spec == "default" else spec
        path = ROBOT_DIR / f"{name}.toml"
        if not path.exists() or name == "controller":  # robots/controller.toml: the gains (mecanav.tuning)
            names = sorted(p.stem for p in ROBOT_DIR.glob("*.toml") if p.stem != "controller")
            raise InputError("robot", spec, f"a robot name ({', '.join(names + ['default'])}) or a path")
    from .scenario import read_toml

    return params_from_dict(read_toml(path, "robot file"))


def params_to_dict(params) -> dict[str, dict[str, float]]:
    """Nested sections of every parameter (the inverse of :func:`params_from_dict`)."""
    out: dict[str, dict[str, float]] = {}
    for info in param_table():
        section, name = info.key.split(".")
        out.setdefault(section, {})[name] = get_param(params, info.key)
    return out


def floor_from_dict(data: Mapping[str, Any] | None, default_mu: float = 0.7):
    """``mnp_floor_t *`` from ``{"default_mu": 0.7, "region": [{"x_min_m": .., "y_min_m": ..,
    "x_max_m": .., "y_max_m": .., "mu": ..}, ...]}`` (later regions win where they overlap)."""
    n = _native()
    ffi, lib = n.ffi, n.lib
    data = dict(data or {})
    floor = ffi.new("mnp_floor_t *")
    allowed_top = {"default_mu", "region"}
    for k in data:
        if k not in allowed_top:
            raise InputError(f"floor.{k}", data[k], "default_mu or region", "unknown key")
    mu0 = data.get("default_mu", default_mu)
    _check_number("floor.default_mu", mu0, 0.0, 3.0)
    lib.mnp_floor_init(floor, float(mu0))
    regions = data.get("region", [])
    if not isinstance(regions, list):
        raise InputError("floor.region", regions, "an array of tables")
    if len(regions) > lib.MNP_FLOOR_MAX_REGIONS:
        raise InputError("floor.region", len(regions), f"at most {lib.MNP_FLOOR_MAX_REGIONS} regions")
    names = ("x_min_m", "y_min_m", "x_max_m", "y_max_m", "mu")
    for j, reg in enumerate(regions):
        if not isinstance(reg, Mapping):
            raise InputError(f"floor.region[{j}]", reg, "a table")
        for k in reg:
            if k not in names:
                raise InputError(f"floor.region[{j}].{k}", reg[k], ", ".join(names), "unknown key")
        for k in names:
            if k not in reg:
                raise InputError(f"floor.region[{j}].{k}", None, "a number (required)")
            lo, hi = (0.0, 3.0) if k == "mu" else (-1e6, 1e6)
            _check_number(f"floor.region[{j}].{k}", reg[k], lo, hi)
        if reg["x_min_m"] > reg["x_max_m"] or reg["y_min_m"] > reg["y_max_m"]:
            raise InputError(f"floor.region[{j}]", dict(reg), "x_min_m <= x_max_m and y_min_m <= y_max_m")
        st = lib.mnp_floor_add_rect(floor, *(float(reg[k]) for k in names))
        if st != 0:
            raise InputError(f"floor.region[{j}]", dict(reg), "a valid rectangle", ffi.string(lib.mn_status_str(st)).decode())
    return floor


def _check_number(name: str, value: Any, lo: float, hi: float) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(name, value, f"number in [{lo:g}, {hi:g}]", f"wrong type {type(value).__name__}")
    if not math.isfinite(value) or not (lo <= value <= hi):
        raise InputError(name, value, f"number in [{lo:g}, {hi:g}]", "out of range")


_BY_KEY: dict[str, ParamInfo] | None = None


def _by_key() -> dict[str, ParamInfo]:
    global _BY_KEY
    if _BY_KEY is None:
        _BY_KEY = {p.key: p for p in param_table()}
    return _BY_KEY
