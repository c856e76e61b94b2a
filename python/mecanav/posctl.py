"""Position controller (go-to-pose, waypoints): a thin wrapper over ``core/src/posctl.c``.

The control law, stop points and limits are documented in ``mecanav/posctl.h``. Poses are
``(x_m, y_m, theta_rad)`` in the field frame; outputs are robot-frame chassis speeds and wheel
setpoints (FL, FR, RL, RR) in rad/s and RPM.

Example
-------
>>> from mecanav.kinematics import Kinematics
>>> from mecanav.posctl import PositionController, PosctlConfig
>>> pc = PositionController(Kinematics.mecanum(0.22, 0.25, 0.0762), PosctlConfig(amax_mps2=0.5))
>>> pc.set_goal((0, 0, 0), (1, 0, 0))
>>> out = pc.step((0, 0, 0), 0.01)     # first step: accelerating at 0.5 m/s^2
>>> round(out.chassis[0], 6)
0.005
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from typing import Sequence

import numpy as np

from . import _native
from .errors import InputError, check_status
from .kinematics import Kinematics

ffi = _native.ffi
lib = _native.lib

MODE_NAMES = {lib.MN_POSCTL_IDLE: "idle", lib.MN_POSCTL_RUNNING: "running", lib.MN_POSCTL_ARRIVED: "arrived"}
MAX_WAYPOINTS = int(lib.MN_POSCTL_MAX_WAYPOINTS)


@dataclass(frozen=True)
class PosctlConfig:
    """Limits, gains and tolerances (``mn_posctl_config_t``)."""

    vmax_mps: float = 1.0
    amax_mps2: float = 1.0
    omega_max_radps: float = 2.0
    alpha_max_radps2: float = 4.0
    k_pos_per_s: float = 3.0
    k_cross_per_s: float = 2.0
    k_heading_per_s: float = 4.0
    pos_tol_m: float = 0.01
    heading_tol_rad: float = 0.01
    corner_max_rad: float = 0.3
    wheel_max_radps: float = 50.0

    def validate(self) -> None:
        """Raise :class:`InputError` naming the first bad field."""
        for f in fields(self):
            v = getattr(self, f.name)
            try:
                x = float(v)
            except (TypeError, ValueError):
                raise InputError(f.name, v, "a finite number") from None
            if f.name == "corner_max_rad":
                if not (math.isfinite(x) and 0 <= x <= math.pi):
                    raise InputError(f.name, v, "0 <= value <= pi")
            elif not (math.isfinite(x) and x > 0):
                raise InputError(f.name, v, "a finite number > 0")

    def _to_c(self):
        self.validate()
        c = ffi.new("mn_posctl_config_t *")
        for k, v in asdict(self).items():
            setattr(c, k, float(v))
        return c


@dataclass(frozen=True)
class PosctlOutput:
    chassis: tuple[float, float, float]  # vx_mps, vy_mps, omega_radps (robot frame)
    wheels_radps: np.ndarray             # (4,) FL, FR, RL, RR
    wheel_rpm: np.ndarray
    along_m: float
    cross_m: float
    dist_to_stop_m: float
    heading_err_rad: float
    target_index: int
    mode: str
    arrived: bool
    desaturated: bool


def _pose(name: str, p, out) -> None:
    try:
        vals = [float(v) for v in p]
    except (TypeError, ValueError):
        raise InputError(name, p, "(x_m, y_m, theta_rad), finite") from None
    if len(vals) != 3 or not all(math.isfinite(v) for v in vals):
        raise InputError(name, p, "(x_m, y_m, theta_rad), finite")
    out.x_m, out.y_m, out.theta_rad = vals


class PositionController:
    """One controller bound to a :class:`Kinematics` (kept alive by this object)."""

    def __init__(self, kinematics: Kinematics, config: PosctlConfig | None = None):
        if not isinstance(kinematics, Kinematics):
            raise InputError("kinematics", kinematics, "a mecanav.kinematics.Kinematics")
        cfg = config or PosctlConfig()
        self._kin = kinematics
        self._c = ffi.new("mn_posctl_t *")
        check_status(lib.mn_posctl_init(self._c, cfg._to_c(), kinematics._c), "mn_posctl_init",
                     {"config": "see PosctlConfig"}, value=cfg)
        self._cfg = cfg

    @property
    def config(self) -> PosctlConfig:
        return self._cfg

    @config.setter
    def config(self, cfg: PosctlConfig) -> None:
        check_status(lib.mn_posctl_set_config(self._c, cfg._to_c()), "mn_posctl_set_config",
                     {"config": "see PosctlConfig"}, value=cfg)
        self._cfg = cfg

    def set_path(self, current, waypoints: Sequence) -> None:
        """Follow ``waypoints`` (1..16 poses) from the robot's ``current`` pose."""
        wps = list(waypoints)
        if not 1 <= len(wps) <= MAX_WAYPOINTS:
            raise InputError("waypoints", waypoints, f"1..{MAX_WAYPOINTS} poses")
        cur = ffi.new("mn_pose2d_t *")
        _pose("current", current, cur)
        arr = ffi.new("mn_pose2d_t[]", len(wps))
        for i, w in enumerate(wps):
            _pose(f"waypoints[{i}]", w, arr[i])
        check_status(lib.mn_posctl_set_path(self._c, cur, arr, len(wps)), "mn_posctl_set_path",
                     {"waypoints": "1..16 finite poses"}, value=waypoints)

    def set_goal(self, current, goal) -> None:
        """Go to one pose."""
        self.set_path(current, [goal])

    def stop(self) -> None:
        """Idle: zero output from the next step."""
        check_status(lib.mn_posctl_stop(self._c), "mn_posctl_stop", {"controller": "an initialised controller"})

    def step(self, pose, dt_s: float) -> PosctlOutput:
        """One control step from the current pose estimate."""
        p = ffi.new("mn_pose2d_t *")
        _pose("pose", pose, p)
        try:
            dt = float(dt_s)
        except (TypeError, ValueError):
            raise InputError("dt_s", dt_s, "a finite number > 0") from None
        if not (math.isfinite(dt) and dt > 0):
            raise InputError("dt_s", dt_s, "a finite number > 0")
        o = ffi.new("mn_posctl_output_t *")
        check_status(lib.mn_posctl_step(self._c, p, dt, o), "mn_posctl_step", {"pose": "finite", "dt_s": "> 0"},
                     value=(pose, dt_s))
        return PosctlOutput(
            chassis=(float(o.chassis.vx_mps), float(o.chassis.vy_mps), float(o.chassis.omega_radps)),
            wheels_radps=np.array(list(o.wheels.w_radps), dtype=float),
            wheel_rpm=np.array(list(o.wheel_rpm), dtype=float),
            along_m=float(o.along_m),
            cross_m=float(o.cross_m),
            dist_to_stop_m=float(o.dist_to_stop_m),
            heading_err_rad=float(o.heading_err_rad),
            target_index=int(o.target_index),
            mode=MODE_NAMES.get(int(o.mode), str(int(o.mode))),
            arrived=bool(o.arrived),
            desaturated=bool(o.desaturated),
        )

    @property
    def mode(self) -> str:
        return MODE_NAMES.get(int(self._c.mode), str(int(self._c.mode)))

    @property
    def target_index(self) -> int:
        return int(self._c.index)

    @property
    def stop_mask(self) -> int:
        """Bit i set: waypoint i is a stop point."""
        return int(self._c.stop_mask)
