"""Odometry and slip identification: wrappers over ``core/src/odometry.c`` and ``slip_id.c``.

Modes: ``"wheels"``, ``"lsq-gyro"`` (WPILib's method), ``"paper-triplet"`` (the paper's rule),
``"slip-id"`` (mecanav's wheel-naming identifier). See ``mecanav/odometry.h``.

Example
-------
>>> from mecanav.kinematics import Kinematics
>>> from mecanav.odometry import Odometry
>>> odo = Odometry(Kinematics.mecanum(0.22, 0.25, 0.0762), mode="lsq-gyro")
>>> rep = odo.update([30720] * 4, dt_s=1.0, gyro_rate_radps=0.0)   # one wheel turn each
>>> round(odo.pose[0], 6)   # one circumference: 2 pi r
0.478779
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import _native
from .errors import InputError, check_status
from .kinematics import Kinematics, _finite
from .modes import odom_mode_values

ffi = _native.ffi
lib = _native.lib

MODES = odom_mode_values(lib)  # the one table of names: mecanav.modes
MODE_NAMES = {v: k for k, v in MODES.items()}
EVIDENCE = {
    lib.MN_SLIP_EV_NONE: "none",
    lib.MN_SLIP_EV_GYRO: "gyro",
    lib.MN_SLIP_EV_TORQUE: "torque",
    lib.MN_SLIP_EV_TRACKING: "tracking",
    lib.MN_SLIP_EV_HISTORY: "history",
    lib.MN_SLIP_EV_NO_INFO: "no-info",
    lib.MN_SLIP_EV_LOAD: "load",
    lib.MN_SLIP_EV_TORQUE_MAG: "torque-magnitude",
}
SLIP_KEYS = ("residual_threshold_radps", "pair_threshold_radps", "load_accel_mps2", "gyro_tolerance_radps", "wheel_free_speed_radps", "torque_deadband",
             "hold_updates")


# A wheel's count may change by at most this much between two updates: the counters are int32
# that wrap, so a change of 2^31 or more cannot be told from one the other way round. 2^30 counts
# are 35,000 wheel turns at the reference 30,720 counts per turn; a larger change is a broken
# counter or a missed reset, and Odometry.update raises InputError (the pose is left unchanged).
MAX_COUNT_STEP = 2**30


def _mode(mode) -> int:
    if isinstance(mode, str):
        if mode not in MODES:
            raise InputError("mode", mode, "one of " + ", ".join(MODES))
        return MODES[mode]
    if isinstance(mode, int) and not isinstance(mode, bool) and mode in MODE_NAMES:
        return int(mode)
    raise InputError("mode", mode, "one of " + ", ".join(MODES))


def _int_in(name: str, value, lo: int, hi: int, allowed: str | None = None) -> int:
    """``value`` as an int in [lo, hi] (bool, non-integral, NaN, inf, None rejected)."""
    allowed = allowed or f"an integer {lo}..{hi}"
    if isinstance(value, bool):
        raise InputError(name, value, allowed)
    if isinstance(value, (int, np.integer)):
        v = int(value)
    elif isinstance(value, (float, np.floating)) and math.isfinite(value) and float(value).is_integer():
        v = int(value)
    else:
        raise InputError(name, value, allowed)
    if not lo <= v <= hi:
        raise InputError(name, value, allowed)
    return v


def _opt4(name: str, values, bound: float | None = None):
    if values is None:
        return None
    try:
        a = np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        raise InputError(name, values, "four finite numbers (FL, FR, RL, RR)") from None
    if a.shape != (4,):
        raise InputError(name, values, "four values (FL, FR, RL, RR)")
    if not np.all(np.isfinite(a)):
        raise InputError(name, values, "finite values")
    if bound is not None and np.any(np.abs(a) > bound):
        raise InputError(name, values, f"values in [-{bound}, {bound}]")
    return a


def _slip_config(c, slip: dict | None) -> None:
    check_status(lib.mn_slip_config_default(c), "mn_slip_config_default")
    for key, value in (slip or {}).items():
        if key not in SLIP_KEYS:
            raise InputError(f"slip.{key}", value, "one of " + ", ".join(SLIP_KEYS))
        if key == "hold_updates":
            c.hold_updates = _int_in("slip.hold_updates", value, 0, 255)
            continue
        v = _finite(f"slip.{key}", value)
        positive = key in ("residual_threshold_radps", "pair_threshold_radps", "gyro_tolerance_radps")
        if (positive and not v > 0) or v < 0:
            raise InputError(f"slip.{key}", value, "> 0" if positive else ">= 0")
        setattr(c, key, v)


@dataclass(frozen=True)
class OdomReport:
    """Report of one update (``mn_odom_report_t``)."""

    wheel_radps: tuple
    residual_radps: float
    triplet_omega_radps: tuple
    gyro_mismatch_radps: tuple
    slip_mask: int
    slip_wheel: int
    triplet_used: int
    evidence: str
    mode_used: str
    gyro_used: bool
    chassis: tuple  # (vx_mps, vy_mps, omega_radps), robot frame


def _report(r) -> OdomReport:
    return OdomReport(
        wheel_radps=tuple(r.wheel_radps),
        residual_radps=r.residual_radps,
        triplet_omega_radps=tuple(r.triplet_omega_radps),
        gyro_mismatch_radps=tuple(r.gyro_mismatch_radps),
        slip_mask=int(r.slip_mask),
        slip_wheel=int(r.slip_wheel),
        triplet_used=int(r.triplet_used),
        evidence=EVIDENCE.get(int(r.evidence), str(int(r.evidence))),
        mode_used=MODE_NAMES.get(int(r.mode_used), str(int(r.mode_used))),
        gyro_used=bool(r.gyro_used),
        chassis=(r.chassis.vx_mps, r.chassis.vy_mps, r.chassis.omega_radps),
    )


def _counts(name: str, counts) -> list[int]:
    try:
        vals = list(counts)
    except TypeError:
        raise InputError(name, counts, "four integer counts") from None
    if len(vals) != 4:
        raise InputError(name, counts, "four integer counts")
    c = [_int_in(f"{name}[{i}]", x, -2**63, 2**63 - 1, "a finite integer count (|count| < 2^63)")
         for i, x in enumerate(vals)]
    # cumulative counters are int32 that wrap: reduce modulo 2^32 into the int32 range
    return [((v + 2**31) % 2**32) - 2**31 for v in c]


def _pose(name: str, pose) -> tuple[float, float, float]:
    try:
        x, y, th = pose
    except (TypeError, ValueError):
        raise InputError(name, pose, "(x_m, y_m, theta_rad)") from None
    return (_finite(f"{name}.x_m", x), _finite(f"{name}.y_m", y), _finite(f"{name}.theta_rad", th))


class Odometry:
    """Dead reckoning from cumulative encoder counts and a gyro (wraps ``mn_odometry_t``)."""

    def __init__(self, kinematics: Kinematics, mode="slip-id", counts_per_turn: int = 512, decoding: int = 4,
                 gear_ratio: float = 15.0, counts=(0, 0, 0, 0), pose=(0.0, 0.0, 0.0), slip: dict | None = None):
        if not isinstance(kinematics, Kinematics):
            raise InputError("kinematics", kinematics, "a mecanav.kinematics.Kinematics")
        self.kinematics = kinematics  # keeps the C struct alive: the odometry points to it
        cfg = ffi.new("mn_odom_config_t *")
        check_status(lib.mn_odom_config_default(cfg), "mn_odom_config_default")
        cfg.mode = _mode(mode)
        cpt = _int_in("counts_per_turn", counts_per_turn, 1, 2**31 - 1)
        if isinstance(decoding, bool) or not isinstance(decoding, (int, float)) or decoding not in (1, 2, 4):
            raise InputError("decoding", decoding, "1, 2 or 4 (x1/x2/x4 quadrature decoding)")
        g = _finite("gear_ratio", gear_ratio, "a finite number > 0")
        if not g > 0:
            raise InputError("gear_ratio", gear_ratio, "a finite number > 0")
        cfg.encoder.counts_per_turn = cpt
        cfg.encoder.decoding = int(decoding)
        cfg.encoder.gear_ratio = g
        _slip_config(ffi.addressof(cfg.slip), slip)
        self._c = ffi.new("mn_odometry_t *")
        p = ffi.new("mn_pose2d_t *", _pose("pose", pose))
        c = ffi.new("int32_t[4]", _counts("counts", counts))
        check_status(lib.mn_odom_init(self._c, kinematics._c, cfg, c, p), "mn_odom_init",
                     {"counts_per_turn": "> 0", "decoding": "1, 2, 4", "gear_ratio": "> 0"})
        self._in = ffi.new("mn_odom_input_t *")
        self._rep = ffi.new("mn_odom_report_t *")
        self._last_counts = _counts("counts", counts)

    @property
    def mode(self) -> str:
        return MODE_NAMES[int(self._c.cfg.mode)]

    @mode.setter
    def mode(self, mode) -> None:
        check_status(lib.mn_odom_set_mode(self._c, _mode(mode)), "mn_odom_set_mode",
                     {"mode": "one of " + ", ".join(MODES)}, value=mode)

    @property
    def rad_per_count(self) -> float:
        return float(self._c.rad_per_count)

    @property
    def pose(self) -> tuple[float, float, float]:
        """(x_m, y_m, theta_rad) in the field frame."""
        p = self._c.pose
        return (p.x_m, p.y_m, p.theta_rad)

    def reset(self, counts, pose=(0.0, 0.0, 0.0)) -> None:
        """Reset from the current readings (nothing needs zeroing)."""
        c = ffi.new("int32_t[4]", _counts("counts", counts))
        p = ffi.new("mn_pose2d_t *", _pose("pose", pose))
        self._last_counts = list(c)
        check_status(lib.mn_odom_reset(self._c, c, p), "mn_odom_reset", {"counts": "four int32 counts",
                     "pose": "a finite pose"}, value=(counts, pose))

    def update(self, counts, dt_s: float, gyro_rate_radps: float | None = None, setpoint_radps=None,
               motor_cmd=None) -> OdomReport:
        """One update. ``gyro_rate_radps=None`` means no valid gyro reading this update.

        A wheel's count changing by :data:`MAX_COUNT_STEP` (2^30) or more since the last update
        raises InputError naming ``counts[i]`` and leaves the pose unchanged."""
        dt = _finite("dt_s", dt_s, "a finite number > 0")
        if not dt > 0:
            raise InputError("dt_s", dt_s, "a finite number > 0")
        inp = self._in
        cs = _counts("counts", counts)
        for i, (a, b) in enumerate(zip(cs, self._last_counts)):
            step = ((a - b + 2**31) % 2**32) - 2**31  # the change as the int32 counter wrapped
            if abs(step) >= MAX_COUNT_STEP:
                raise InputError(f"counts[{i}]", counts[i] if hasattr(counts, "__getitem__") else cs[i],
                                 f"a change of less than 2^30 counts since the last update (was {b})",
                                 f"a jump of {step} counts: a broken counter or a missed reset")
        inp.counts = cs
        if gyro_rate_radps is None:
            inp.gyro_valid = False
            inp.gyro_rate_radps = 0.0
        else:
            inp.gyro_valid = True
            inp.gyro_rate_radps = _finite("gyro_rate_radps", gyro_rate_radps)
        sp = _opt4("setpoint_radps", setpoint_radps)
        inp.setpoint_valid = sp is not None
        inp.setpoint_radps = list(sp) if sp is not None else [0.0] * 4
        mc = _opt4("motor_cmd", motor_cmd, bound=1.0)
        inp.motor_cmd_valid = mc is not None
        inp.motor_cmd = list(mc) if mc is not None else [0.0] * 4
        check_status(lib.mn_odom_update(self._c, inp, dt, self._rep), "mn_odom_update",
                     {"counts, dt_s, gyro_rate_radps": "counts that change by a finite speed, dt_s > 0"},
                     value=(counts, dt_s, gyro_rate_radps))
        self._last_counts = cs
        return _report(self._rep)

    def run(self, counts, dt_s: float, gyro_rate_radps=None, setpoint_radps=None, motor_cmd=None):
        """Feed a whole log: ``counts`` (N, 4); optional ``gyro_rate_radps`` (N,) (NaN = invalid),
        ``setpoint_radps`` (N, 4), ``motor_cmd`` (N, 4). Returns (poses (N, 3), list of reports)."""
        c = np.asarray(counts)
        if c.ndim != 2 or c.shape[1] != 4:
            raise InputError("counts", counts, "an array of shape (N, 4)")
        n = c.shape[0]

        def rows(name, a, width):
            if a is None:
                return [None] * n
            a = np.asarray(a, dtype=float)
            if a.shape != ((n,) if width == 1 else (n, width)):
                raise InputError(name, a.shape, f"shape ({n},)" if width == 1 else f"shape ({n}, {width})")
            return list(a)

        g = rows("gyro_rate_radps", gyro_rate_radps, 1)
        sp = rows("setpoint_radps", setpoint_radps, 4)
        mc = rows("motor_cmd", motor_cmd, 4)
        poses = np.empty((n, 3))
        reports = []
        for k in range(n):
            gk = None if g[k] is None or not math.isfinite(g[k]) else float(g[k])
            reports.append(self.update(c[k], dt_s, gk, sp[k], mc[k]))
            poses[k] = self.pose
        return poses, reports


@dataclass(frozen=True)
class SlipVerdict:
    """Verdict of the identifier (``mn_slip_verdict_t``)."""

    residual_radps: float
    triplet_omega_radps: tuple
    gyro_mismatch_radps: tuple
    candidate_mask: int
    slip_mask: int
    slip_wheel: int
    evidence: str
    slip_radps: float
    pair_discrepancy_radps: tuple
    chassis: tuple


class SlipIdentifier:
    """The wheel-naming slip identifier on wheel speeds (wraps ``mn_slip_id_t``)."""

    def __init__(self, kinematics: Kinematics, **slip):
        if not isinstance(kinematics, Kinematics):
            raise InputError("kinematics", kinematics, "a mecanav.kinematics.Kinematics")
        self.kinematics = kinematics
        cfg = ffi.new("mn_slip_config_t *")
        _slip_config(cfg, slip)
        self._c = ffi.new("mn_slip_id_t *")
        check_status(lib.mn_slip_id_init(self._c, kinematics._c, cfg), "mn_slip_id_init",
                     {"slip": "see mecanav.odometry.SLIP_KEYS"}, value=slip)
        self._obs = ffi.new("mn_slip_obs_t *")
        self._out = ffi.new("mn_slip_verdict_t *")

    def reset(self) -> None:
        check_status(lib.mn_slip_id_reset(self._c), "mn_slip_id_reset", {"identifier": "an initialised one"})

    def update(self, wheel_radps, gyro_rate_radps: float | None = None, setpoint_radps=None,
               motor_cmd=None) -> SlipVerdict:
        w = _opt4("wheel_radps", wheel_radps)
        if w is None:
            raise InputError("wheel_radps", wheel_radps, "four finite values")
        o = self._obs
        o.wheel_radps = list(w)
        o.gyro_valid = gyro_rate_radps is not None
        o.gyro_rate_radps = 0.0 if gyro_rate_radps is None else _finite("gyro_rate_radps", gyro_rate_radps)
        sp = _opt4("setpoint_radps", setpoint_radps)
        o.setpoint_valid = sp is not None
        o.setpoint_radps = list(sp) if sp is not None else [0.0] * 4
        mc = _opt4("motor_cmd", motor_cmd, bound=1.0)
        o.motor_cmd_valid = mc is not None
        o.motor_cmd = list(mc) if mc is not None else [0.0] * 4
        check_status(lib.mn_slip_id_update(self._c, self.kinematics._c, o, self._out), "mn_slip_id_update",
                     {"wheel_radps, gyro_rate_radps, setpoint_radps, motor_cmd": "finite values"},
                     value=(wheel_radps, gyro_rate_radps, setpoint_radps, motor_cmd))
        v = self._out
        return SlipVerdict(
            residual_radps=v.residual_radps,
            triplet_omega_radps=tuple(v.triplet_omega_radps),
            gyro_mismatch_radps=tuple(v.gyro_mismatch_radps),
            candidate_mask=int(v.candidate_mask),
            slip_mask=int(v.slip_mask),
            slip_wheel=int(v.slip_wheel),
            evidence=EVIDENCE.get(int(v.evidence), str(int(v.evidence))),
            slip_radps=v.slip_radps,
            pair_discrepancy_radps=tuple(v.pair_discrepancy_radps),
            chassis=(v.chassis.vx_mps, v.chassis.vy_mps, v.chassis.omega_radps),
        )


def integrate_twist(pose, twist, dt_s: float) -> tuple[float, float, float]:
    """Exact-arc pose after ``dt_s`` at constant robot-frame ``twist`` (vx, vy, omega)."""
    p = ffi.new("mn_pose2d_t *", _pose("pose", pose))
    try:
        tw = list(twist)
    except TypeError:
        tw = []
    if len(tw) != 3:
        raise InputError("twist", twist, "(vx_mps, vy_mps, omega_radps), three finite numbers")
    vx, vy, om = (_finite("twist[0]", tw[0]), _finite("twist[1]", tw[1]), _finite("twist[2]", tw[2]))
    t = ffi.new("mn_chassis_speeds_t *", (vx, vy, om))
    dt = _finite("dt_s", dt_s, "a finite number > 0")
    if not dt > 0:
        raise InputError("dt_s", dt_s, "a finite number > 0")
    check_status(lib.mn_odom_integrate_twist(p, t, dt), "mn_odom_integrate_twist",
                 {"pose, twist, dt_s": "finite, dt_s > 0"}, value=(pose, twist, dt_s))
    out = (p.x_m, p.y_m, p.theta_rad)
    if not all(math.isfinite(v) for v in out):
        raise InputError("twist, dt_s", (twist, dt_s), "a motion whose end pose is finite",
                         "the product overflows a double")
    return out
