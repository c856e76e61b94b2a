"""Path following: mecanav's position controller vs WPILib's ``HolonomicDriveController`` fed by
a ``TrapezoidProfile``-timed trajectory, both driving the same plant through the same RPM loops at
the same rate (the SIL's nested mode), scored on the plant's true pose."""

from __future__ import annotations

import math
import time
from typing import Sequence

import numpy as np

from ..errors import InputError
from ..result import distance_to_polyline_m
from ..stats import mean_std, rms, settle_time
from .pool import pool_map

TRACKING_SPEEDS_MPS = (0.5, 1.5, 2.0)
#: Routes of the tracking benchmark: goal poses reached from (0, 0, 0), heading held at 0.
TRACKING_ROUTES = {
    "straight_4m": [(4.0, 0.0, 0.0)],
    "l_route": [(3.0, 0.0, 0.0), (3.0, 2.0, 0.0)],
}
TRACKING_A_MAX_MPS2 = 2.0
TRACKING_TOLERANCE_M = 0.02


def _tracking_scenario(route: str, speed_mps: float, seed: int) -> dict:
    """The scenario both arms run: reference robot on an ordinary floor (mu 0.7), no patches."""
    wps = TRACKING_ROUTES[route]
    length = sum(math.dist(a[:2], b[:2]) for a, b in zip([(0.0, 0.0, 0.0)] + wps[:-1], wps))
    t_nom = length / speed_mps + speed_mps / TRACKING_A_MAX_MPS2 + 1.0 * len(wps)
    return {
        "name": f"track_{route}_{speed_mps:g}",
        "seed": int(seed),
        "duration_s": round(t_nom + 4.0, 1),
        "robot": "reference",
        "floor": {"mu": 0.7},
        "route": {"waypoints": [list(w) for w in wps], "tolerance_m": TRACKING_TOLERANCE_M},
        "speeds": {"v_max_mps": float(speed_mps), "a_max_mps2": TRACKING_A_MAX_MPS2},
        "controller": {"mode": "nested"},
        # 5 s start-up gyro calibration at rest, as in bench/scenarios/*.toml
        "sensors": {"gyro_calibration_s": 5.0},
    }


def wpilib_follower(route: str, speed_mps: float, kp_pos: float, kp_heading: float,
                    omega_max: float, alpha_max: float, period_s: float):
    """WPILib's arm: a trajectory through the route (TrajectoryGenerator: clamped cubic spline
    through the waypoints, trapezoidal velocity profile with v_max = speed, a_max =
    TRACKING_A_MAX_MPS2 along the path and as centripetal limit, stopping at the goal) followed
    by ``HolonomicDriveController`` with P gains equal to mecanav's position and heading gains.
    Returns ``(step, total_time_s, reference)``: ``step(t_s, (x, y, theta)) -> (vx, vy, omega)``
    robot-frame chassis speeds, ``reference(t_s) -> (x, y)`` the trajectory's position."""
    from wpimath.controller import HolonomicDriveController, PIDController, ProfiledPIDControllerRadians
    from wpimath.geometry import Pose2d, Rotation2d, Translation2d
    from wpimath.trajectory import TrajectoryConfig, TrajectoryGenerator, TrapezoidProfileRadians

    wps = TRACKING_ROUTES[route]
    pts = [(0.0, 0.0)] + [w[:2] for w in wps]
    # spline end directions: along the first and last legs (the path tangent, not the heading)
    d0 = math.atan2(pts[1][1] - pts[0][1], pts[1][0] - pts[0][0])
    d1 = math.atan2(pts[-1][1] - pts[-2][1], pts[-1][0] - pts[-2][0])
    from wpimath.trajectory.constraint import CentripetalAccelerationConstraint

    cfg = TrajectoryConfig(speed_mps, TRACKING_A_MAX_MPS2)
    # the same acceleration bound in the turns (a careful WPILib user's setting)
    cfg.addConstraint(CentripetalAccelerationConstraint(TRACKING_A_MAX_MPS2))
    traj = TrajectoryGenerator.generateTrajectory(
        Pose2d(pts[0][0], pts[0][1], Rotation2d(d0)), [Translation2d(*p) for p in pts[1:-1]],
        Pose2d(pts[-1][0], pts[-1][1], Rotation2d(d1)), cfg)
    theta = ProfiledPIDControllerRadians(kp_heading, 0.0, 0.0,
                                         TrapezoidProfileRadians.Constraints(omega_max, alpha_max), period_s)
    ctl = HolonomicDriveController(PIDController(kp_pos, 0.0, 0.0, period_s),
                                   PIDController(kp_pos, 0.0, 0.0, period_s), theta)
    theta.reset(0.0)
    heading = Rotation2d(wps[-1][2])
    t_end = traj.totalTime()

    def step(t_s: float, est: tuple[float, float, float]) -> tuple[float, float, float]:
        state = traj.sample(min(t_s, t_end))
        cs = ctl.calculate(Pose2d(est[0], est[1], Rotation2d(est[2])), state, heading)
        return (cs.vx, cs.vy, cs.omega)

    def reference(t_s: float) -> tuple[float, float]:
        p = traj.sample(min(t_s, t_end)).pose
        return (p.X(), p.Y())

    return step, t_end, reference


def tracking_run(controller: str, route: str, speed_mps: float, seed: int = 1) -> dict:
    """One closed-loop run in the SIL (nested mode: same plant, slaves' RPM loops at 1 kHz,
    master at 100 Hz, UART model, odometry lsq-gyro) with mecanav's posctl or WPILib's follower
    in the master's position-loop slot. Scored on the plant's true pose."""
    from .. import scenario as _scenario
    from .. import sil

    ffi, lib = sil._native()
    if not hasattr(lib, "mns_set_chassis_command"):
        raise NotImplementedError("mns_set_chassis_command is not in this build of mecanav._native")
    sc = _scenario.load(_tracking_scenario(route, speed_mps, seed))
    cfg = sil.native_config(sc)
    cfg.settle_s = 0.0  # both arms run the whole duration; scored at the same time
    sim = ffi.new("mns_sim_t *")
    st = lib.mns_init(sim, cfg)
    if st != 0:
        raise RuntimeError(f"mns_init: {ffi.string(lib.mn_status_str(st)).decode()}")
    rec = ffi.new("mns_log_record_t *")
    period = 1.0 / int(cfg.position_hz)
    follower = None
    if controller == "wpilib":
        follower, t_plan, ref_fn = wpilib_follower(route, speed_mps, _gain(cfg.gains, "k_pos_per_s", "pos_kp_per_s"),
                                           _gain(cfg.gains, "k_heading_per_s", "heading_kp_per_s"),
                                           float(cfg.omega_max_radps), float(cfg.alpha_max_radps2), period)
    elif controller != "mecanav":
        raise InputError("controller", controller, "mecanav / wpilib")
    cmd = ffi.new("mn_chassis_speeds_t *")
    t, xs, ys, ths, xe, ye, xr, yr = [], [], [], [], [], [], [], []
    k = 0
    t0 = time.perf_counter()
    while not lib.mns_finished(sim):
        if follower is not None:
            p = sim.master.odom.pose
            cmd.vx_mps, cmd.vy_mps, cmd.omega_radps = follower(k * period, (p.x_m, p.y_m, p.theta_rad))
            st = lib.mns_set_chassis_command(sim, cmd)
            if st != 0:
                raise RuntimeError(f"mns_set_chassis_command: {ffi.string(lib.mn_status_str(st)).decode()}")
        if lib.mns_step(sim, rec) != 0:
            break
        t.append(rec.t_s)
        xs.append(rec.x_m)
        ys.append(rec.y_m)
        ths.append(rec.theta_rad)
        xe.append(rec.x_est_m)
        ye.append(rec.y_est_m)
        if follower is not None:
            rx, ry = ref_fn(k * period)
        else:
            rx, ry = rec.x_ref_m, rec.y_ref_m
        xr.append(rx)
        yr.append(ry)
        k += 1
    wall = time.perf_counter() - t0
    gx, gy, gth = TRACKING_ROUTES[route][-1]
    d_true = np.hypot(np.asarray(xs) - gx, np.asarray(ys) - gy)
    d_est = np.hypot(np.asarray(xe) - gx, np.asarray(ye) - gy)
    t_arr = settle_time(np.asarray(t), d_est, TRACKING_TOLERANCE_M)
    poly = np.asarray([(0.0, 0.0)] + [w[:2] for w in TRACKING_ROUTES[route]], dtype=float)
    dpath = distance_to_polyline_m(xs, ys, poly[:, 0], poly[:, 1]) if xs else np.zeros(0)
    return {"controller": controller, "route": route, "speed_mps": float(speed_mps), "seed": int(seed),
            "final_error_m": float(d_true[-1]) if d_true.size else None,
            "final_error_est_m": float(d_est[-1]) if d_est.size else None,
            "final_heading_error_rad": float(abs((ths[-1] - gth + math.pi) % (2 * math.pi) - math.pi)) if ths else None,
            "time_to_arrive_s": t_arr, "arrived": t_arr is not None,
            "rms_path_error_m": rms(dpath) if dpath.size else None,
            "rms_ref_error_m": float(np.sqrt(np.mean((np.asarray(xs) - xr) ** 2 + (np.asarray(ys) - yr) ** 2))) if xs else None,
            "max_path_error_m": float(np.max(dpath)) if dpath.size else None,
            "duration_s": float(t[-1]) if t else 0.0, "wall_s": wall}


def _gain(gains, *names: str) -> float:
    for n in names:
        if hasattr(gains, n):
            return float(getattr(gains, n))
    raise AttributeError(f"mns_gains_t has none of {names}")


def _tracking_job(args) -> dict:
    return tracking_run(*args)


def tracking_bench(*, workers: int = 2, seeds: Sequence[int] = (1, 2, 3),
                   speeds: Sequence[float] = TRACKING_SPEEDS_MPS, routes: Sequence[str] = tuple(TRACKING_ROUTES)) -> dict:
    """Both controllers x speeds x routes x seeds; rows are means over seeds."""
    jobs = [(c, r, v, s) for r in routes for v in speeds for c in ("mecanav", "wpilib") for s in seeds]
    runs = pool_map(_tracking_job, jobs, workers)
    rows = []
    for r in routes:
        for v in speeds:
            for c in ("mecanav", "wpilib"):
                rs = [x for x in runs if x["route"] == r and x["speed_mps"] == v and x["controller"] == c]
                arr = [x["time_to_arrive_s"] for x in rs if x["time_to_arrive_s"] is not None]
                rows.append({"controller": c, "route": r, "speed_mps": v,
                             "final_error_m": float(np.mean([x["final_error_m"] for x in rs])),
                             "final_error_std_m": mean_std(x["final_error_m"] for x in rs)["std"],
                             "final_error_est_m": float(np.mean([x["final_error_est_m"] for x in rs])),
                             "rms_path_error_m": float(np.mean([x["rms_path_error_m"] for x in rs])),
                             "rms_ref_error_m": float(np.mean([x["rms_ref_error_m"] for x in rs])),
                             "max_path_error_m": float(np.max([x["max_path_error_m"] for x in rs])),
                             "time_to_arrive_s": float(np.mean(arr)) if len(arr) == len(rs) else None,
                             "arrived": f"{len(arr)}/{len(rs)}"})
    return {"rows": rows, "runs": runs, "setup": {
        "routes": {k: v for k, v in TRACKING_ROUTES.items() if k in routes}, "seeds": list(seeds),
        "a_max_mps2": TRACKING_A_MAX_MPS2, "tolerance_m": TRACKING_TOLERANCE_M,
        "plant": "reference robot, mu 0.7, SIL nested mode: RPM loops 1 kHz on the slaves, position 100 Hz, UART",
        "wpilib": "TrajectoryGenerator (trapezoidal velocity, v_max, a_max) + HolonomicDriveController, "
                  "P gains = mecanav's pos_kp_per_s / heading_kp_per_s, fed the master's odometry pose",
        "final_error": "distance of the true position from the goal at the end of the run (same duration for "
                       "both); includes the odometry's error, which both arms share",
        "final_error_est": "distance of the odometry's estimate from the goal at the end (the controller's own error)",
        "time_to_arrive": "first time from which the estimated position stays within tolerance_m of the goal",
        "rms_path_error": "RMS distance of the true position from the route polyline (start, waypoints); "
                          "WPILib's spline rounds corners by design",
        "rms_ref_error": "RMS distance of the true position from the arm's own reference at the same time "
                         "(mecanav: posctl's reference; WPILib: trajectory sample)"}}

