"""Replaying a robot log (:class:`mecanav.characterize_log.RobotLog`) through every odometry mode
of the core, with :func:`mecanav.replay.replay_odometry` (the one implementation)."""

from __future__ import annotations

import math

import numpy as np

from .errors import InputError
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


def inputs_of(lg, geometry: OdomGeometry, gyro_bias_radps: float = 0.0, count_delay_s: float = 0.0,
              start: str = "truth") -> OdomInputs:
    """``start``: the replay starts from the ground truth's first pose ("truth", else the origin)
    or from the logged estimate's first pose ("estimate", a telemetry or PIL log)."""
    if start == "estimate" and "estimate" in lg.report:
        start_pose = tuple(float(v) for v in lg.report["estimate"][0])
    elif start in ("truth", "estimate"):
        start_pose = tuple(float(v) for v in lg.truth[0]) if lg.truth is not None else (0.0, 0.0, 0.0)
    else:
        raise InputError("start", start, "truth or estimate")
    final = tuple(float(v) for v in lg.truth[-1]) if lg.truth is not None else (math.nan,) * 3
    return OdomInputs(t_s=lg.t_s, counts=delayed_counts(lg.t_s, lg.counts, count_delay_s), gyro_radps=lg.gyro_radps - gyro_bias_radps, geometry=geometry,
                      start=start_pose, true_final=final, setpoint_radps=lg.setpoint_radps, command=lg.duty,
                      label=lg.source)


def replay_all(lg, robot="reference", modes=ODOM_MODE_NAMES, gyro_bias_radps: float | None = None,
               count_delay_s: float = 0.0, start: str = "truth") -> dict:
    """Trajectories ``{mode: [(t, x, y, theta, slip wheel), ...]}``, slip events per mode and wheel,
    final poses and, with ground truth, the final position error per mode. ``count_delay_s``:
    the counts are replayed as they were that long before each row (a PIL log's counts are the
    plant's at the master's tick; the firmware's are older, docs/characterize.md)."""
    from .characterize import fit_gyro_bias, nominal
    from .result import WHEELS

    if gyro_bias_radps is None:
        b = fit_gyro_bias([lg], nominal(robot))
        gyro_bias_radps = b.get("value", 0.0)
    inp = inputs_of(lg, geometry_of(robot), gyro_bias_radps, count_delay_s, start)
    out = {"log": lg.source, "log_report": {k: v for k, v in lg.report.items() if k != "estimate"}, "gyro_bias_radps": gyro_bias_radps, "count_delay_s": count_delay_s, "start": start, "trajectories": {},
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
    if "estimate" in lg.report:  # a telemetry log: how far each mode is from the firmware's own pose
        est = np.asarray(lg.report["estimate"], dtype=float)
        out["max_difference_from_firmware_m"] = {
            m: float(np.max(np.hypot(np.array([p[1] for p in tr]) - est[1:len(tr) + 1, 0],
                                     np.array([p[2] for p in tr]) - est[1:len(tr) + 1, 1]))) if tr else None
            for m, tr in out["trajectories"].items()}
    try:  # WPILib's MecanumDriveOdometry (robotpy-wpimath) on the same counts and gyro
        from .bench.estimators import wpilib_odometry

        out["final_pose"]["wpilib"] = list(wpilib_odometry(inp))
    except ImportError:
        out["wpilib"] = "robotpy-wpimath is not installed"
    if lg.truth is not None:
        out["final_error_m"] = {m: final_position_error(p, inp.true_final) for m, p in out["final_pose"].items()}
        out["true_final"] = list(inp.true_final)
    return out


def mode_log(lg, traj) -> dict:
    """A log in :mod:`mecanav.result`'s columns for one mode's trajectory (for the MCAP writer):
    the estimate is the mode's, the true pose the log's ground truth (else the estimate)."""
    from .result import WHEELS

    tr = np.asarray([r[:4] for r in traj], dtype=float).reshape(-1, 4)
    k = np.searchsorted(lg.t_s, tr[:, 0])
    truth = lg.truth[k] if lg.truth is not None else tr[:, 1:4]
    out = {"t": tr[:, 0], "x": truth[:, 0], "y": truth[:, 1], "theta": truth[:, 2],
           "x_est": tr[:, 1], "y_est": tr[:, 2], "theta_est": tr[:, 3],
           "x_ref": truth[:, 0], "y_ref": truth[:, 1], "theta_ref": truth[:, 2],
           "gyro_rate": lg.gyro_radps[k]}
    slip = np.array([r[4] for r in traj])
    for i, w in enumerate(WHEELS):
        sp = lg.setpoint_radps[k, i] * 60 / (2 * math.pi) if lg.setpoint_radps is not None else np.zeros(len(k))
        out[f"rpm_set_{w}"] = sp
        out[f"rpm_meas_{w}"] = np.zeros(len(k))
        out[f"slip_true_{w}"] = np.zeros(len(k))
        out[f"slip_flag_{w}"] = (slip == i).astype(np.int64)
        out[f"enc_{w}"] = lg.counts[k, i]
    return out
