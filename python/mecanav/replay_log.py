"""Replaying a robot log (:class:`mecanav.characterize_log.RobotLog`) through every odometry mode
of the core, with :func:`mecanav.replay.replay_odometry` (the one implementation)."""

from __future__ import annotations

import math

import numpy as np

from .modes import ODOM_MODE_NAMES
from .replay import OdomGeometry, OdomInputs, final_position_error, replay_odometry


def geometry_of(robot) -> OdomGeometry:
    from . import robot as _robot

    p = _robot.load_robot(robot)
    g = float(p.gear_ratio)
    return OdomGeometry(lx_m=float(p.lx_m), ly_m=float(p.ly_m), radius_m=float(p.wheel_radius_m),
                        counts_per_wheel_rev=4.0 * int(p.encoder_cpr) * g, gear_ratio=g,
                        wheel_free_speed_radps=float(p.motor_no_load_speed_rpm) * 2 * math.pi / 60 / g,
                        roller_angles_rad=tuple(float(a) for a in p.roller_angle_rad))


def delayed_counts(t_s: np.ndarray, counts: np.ndarray, delay_s: float) -> np.ndarray:
    """The counts as they were ``delay_s`` earlier (linear between rows, rounded; the first row
    held before the log starts)."""
    if delay_s == 0:
        return counts
    c = counts.astype(float)
    return np.stack([np.round(np.interp(t_s - delay_s, t_s, c[:, i])) for i in range(c.shape[1])], axis=1).astype(np.int64)


def inputs_of(lg, geometry: OdomGeometry, gyro_bias_radps: float = 0.0, count_delay_s: float = 0.0) -> OdomInputs:
    start = tuple(float(v) for v in lg.truth[0]) if lg.truth is not None else (0.0, 0.0, 0.0)
    final = tuple(float(v) for v in lg.truth[-1]) if lg.truth is not None else (math.nan,) * 3
    return OdomInputs(t_s=lg.t_s, counts=delayed_counts(lg.t_s, lg.counts, count_delay_s), gyro_radps=lg.gyro_radps - gyro_bias_radps, geometry=geometry,
                      start=start, true_final=final, setpoint_radps=lg.setpoint_radps, command=lg.duty,
                      label=lg.source)


def replay_all(lg, robot="reference", modes=ODOM_MODE_NAMES, gyro_bias_radps: float | None = None,
               count_delay_s: float = 0.0) -> dict:
    """Trajectories ``{mode: [(t, x, y, theta, slip wheel), ...]}``, slip events per mode and wheel,
    final poses and, with ground truth, the final position error per mode. ``count_delay_s``:
    the counts are replayed as they were that long before each row (a PIL log's counts are the
    plant's at the master's tick; the firmware's are older, docs/characterize.md)."""
    from .characterize import fit_gyro_bias, nominal
    from .result import WHEELS

    if gyro_bias_radps is None:
        b = fit_gyro_bias([lg], nominal(robot))
        gyro_bias_radps = b.get("value", 0.0)
    inp = inputs_of(lg, geometry_of(robot), gyro_bias_radps, count_delay_s)
    out = {"log": lg.source, "log_report": lg.report, "gyro_bias_radps": gyro_bias_radps, "count_delay_s": count_delay_s, "trajectories": {},
           "final_pose": {}, "slip_events": {}}
    for mode in modes:
        trace, poses = [], []
        pose = replay_odometry(inp, mode, trace=trace, poses=poses)
        out["trajectories"][mode] = [(*p, s) for p, s in zip(poses, trace)]
        out["final_pose"][mode] = list(pose)
        ev = {}
        for i, w in enumerate(WHEELS):
            on = np.array([s == i for s in trace], dtype=bool)
            starts = np.nonzero(on & ~np.concatenate([[False], on[:-1]]))[0]
            ev[w] = [float(poses[k][0]) for k in starts]
        out["slip_events"][mode] = ev
    if lg.truth is not None:
        out["final_error_m"] = {m: final_position_error(p, inp.true_final) for m, p in out["final_pose"].items()}
        out["true_final"] = list(inp.true_final)
    return out
