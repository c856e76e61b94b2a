"""Benchmarks against the peers a user would pick instead (issue 8): ``mecanav bench``.

Four groups, each a key of ``bench/results.json``:

``odometry``
    Odometry under slip. Every run of every benchmark scenario is simulated once by the SIL; the
    SAME logged encoder counts and gyro readings are then fed, offline, to each estimator: mecanav's
    wheels-only mode, robotpy-wpimath's ``MecanumDriveOdometry`` (least squares with the gyro's
    heading, as FRC teams use it), the paper's triplet rule and mecanav's slip identifier. The
    error of a run is the distance between the estimator's final position and the plant's true
    final position. Reported per method: ``error_m`` {mean, std (sample, ddof=1), n} and
    ``ratio_vs_wpilib`` (mean error / WPILib's mean error on the same runs); also per scenario,
    the diagnostic ``oracle-triplet`` (a perfect single-wheel namer) and the identifier's naming
    against the plant's true slip (``slip_naming``).
``tracking``
    Path following at 0.5, 1.5 and 2.0 m/s: mecanav's position controller vs WPILib's
    ``HolonomicDriveController`` fed by a ``TrapezoidProfile``-timed trajectory, both driving the
    same plant through the same RPM loops at the same rate.
``compute``
    Host time per odometry update per mode (the C bench, and through Python), next to
    robotpy-wpimath's update in the same process; callgrind instruction counts of both; AVR
    cycles from ``build/cycles.json``.
``sim``
    Plant substeps per second, SIL and PIL real-time factors.

Every timing is either a ratio to a baseline measured in the same invocation or a count that does
not depend on machine load; the table says which. Computing is kept apart from printing: the
``*_bench`` functions return plain dicts, :func:`format_table` turns them into text.
"""

from __future__ import annotations

import datetime as _dt
import json
import math
import os
import platform
import re
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterable, Mapping, Sequence

import numpy as np

from .errors import InputError

WHEELS = ("fl", "fr", "rl", "rr")
#: Estimators compared in the odometry benchmark, in table order.
ODOM_METHODS = ("wheels", "wpilib", "paper-triplet", "slip-id")
#: mecanav odometry mode of each mecanav estimator (names of mecanav.odometry's modes).
MECANAV_MODES = {"wheels": "wheels", "paper-triplet": "paper-triplet", "slip-id": "slip-id",
                 "lsq-gyro": "lsq-gyro"}
#: Diagnostics scored on the same runs (not competitors): see oracle_triplet_odometry.
DIAGNOSTIC_METHODS = ("oracle-triplet",)
TRACKING_SPEEDS_MPS = (0.5, 1.5, 2.0)

ROOT = Path(__file__).resolve().parents[2]
BENCH_DIR = ROOT / "bench"
SCENARIO_DIR = BENCH_DIR / "scenarios"


# --------------------------------------------------------------------------------------------
# Inputs shared by every estimator
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class OdomGeometry:
    """What an estimator needs to know about the robot (nominal values, not the drawn spread).

    ``counts_per_wheel_rev`` is the number of decoded encoder counts per wheel turn
    (encoder counts per channel per motor turn x decoding factor x gear ratio); ``gear_ratio``
    is motor turns per wheel turn; ``wheel_free_speed_radps`` the nominal no-load wheel speed at
    full duty (the identifier's motor model, configured as the SIL's master configures it).
    """

    lx_m: float
    ly_m: float
    radius_m: float
    counts_per_wheel_rev: float
    gear_ratio: float = 15.0
    wheel_free_speed_radps: float = 7580.0 * 2 * math.pi / 60 / 15.0

    def counts_to_m(self, counts) -> np.ndarray:
        return np.asarray(counts, dtype=float) * (2.0 * math.pi * self.radius_m / self.counts_per_wheel_rev)


@dataclass
class OdomInputs:
    """One logged run as the estimators see it: one row per position-loop tick.

    ``counts`` are the cumulative decoded counts (N, 4) in wheel order FL, FR, RL, RR;
    ``gyro_radps`` the gyro rate as measured (N,); ``setpoint_radps`` / ``command`` the wheel
    setpoints (rad/s) and motor commands (duty, -1..1) when the log has them. ``start`` and
    ``true_final`` are true poses (x m, y m, theta rad).
    """

    t_s: np.ndarray
    counts: np.ndarray
    gyro_radps: np.ndarray
    geometry: OdomGeometry
    start: tuple[float, float, float]
    true_final: tuple[float, float, float]
    setpoint_radps: np.ndarray | None = None
    command: np.ndarray | None = None
    label: str = ""
    slip_true_mps: np.ndarray | None = None  # the plant's contact slip (N, 4): diagnostics only

    @classmethod
    def from_log(cls, log: Mapping[str, np.ndarray], geometry: OdomGeometry, label: str = "") -> "OdomInputs":
        """Build from a SIL log (column names of issue 4's log.csv)."""
        counts = np.stack([np.asarray(log[f"enc_{w}"]) for w in WHEELS], axis=1).astype(np.int64)
        setp = None
        if all(f"rpm_set_{w}" in log for w in WHEELS):
            setp = np.stack([np.asarray(log[f"rpm_set_{w}"], dtype=float) for w in WHEELS], axis=1) * (2 * math.pi / 60)
        cmd = None
        if all(f"duty_{w}" in log for w in WHEELS):
            cmd = np.stack([np.asarray(log[f"duty_{w}"], dtype=float) for w in WHEELS], axis=1)
        x, y, th = (np.asarray(log[k], dtype=float) for k in ("x", "y", "theta"))
        return cls(
            t_s=np.asarray(log["t"], dtype=float),
            counts=counts,
            gyro_radps=np.asarray(log["gyro_rate"], dtype=float),
            geometry=geometry,
            start=(float(x[0]), float(y[0]), float(th[0])),
            true_final=(float(x[-1]), float(y[-1]), float(th[-1])),
            setpoint_radps=setp,
            command=cmd,
            label=label,
            slip_true_mps=(np.stack([np.asarray(log[f"slip_true_{w}"], dtype=float) for w in WHEELS], axis=1)
                           if all(f"slip_true_{w}" in log for w in WHEELS) else None),
        )


def gyro_heading(inp: OdomInputs) -> np.ndarray:
    """Heading from the gyro alone: theta_k = theta_0 + sum_{j<=k} rate_j * (t_j - t_{j-1}).

    The rate logged at row k is the sample the master read at tick k, used for the interval that
    ends at tick k (the same rule mecanav's odometry applies to its gyro input).
    """
    dt = np.diff(inp.t_s)
    return inp.start[2] + np.concatenate(([0.0], np.cumsum(inp.gyro_radps[1:] * dt)))


# --------------------------------------------------------------------------------------------
# Estimators: each takes OdomInputs and returns the final (x, y, theta)
# --------------------------------------------------------------------------------------------
def wpilib_odometry(inp: OdomInputs) -> tuple[float, float, float]:
    """robotpy-wpimath ``MecanumDriveOdometry`` on the logged counts and gyro.

    Conventions converted explicitly: wheel positions FL (+lx, +ly), FR (+lx, -ly), RL (-lx, +ly),
    RR (-lx, -ly) (WPILib's order = mecanav's); each wheel's distance in metres = counts x
    2 pi r / counts per wheel turn; the gyro angle is a ``Rotation2d`` of the integrated gyro rate
    (:func:`gyro_heading`), counter-clockwise positive as WPILib expects.
    """
    from wpimath.geometry import Pose2d, Rotation2d, Translation2d
    from wpimath.kinematics import MecanumDriveKinematics, MecanumDriveOdometry, MecanumDriveWheelPositions

    g = inp.geometry
    kin = MecanumDriveKinematics(Translation2d(g.lx_m, g.ly_m), Translation2d(g.lx_m, -g.ly_m),
                                 Translation2d(-g.lx_m, g.ly_m), Translation2d(-g.lx_m, -g.ly_m))
    dist = g.counts_to_m(inp.counts)
    heading = gyro_heading(inp)

    def positions(k: int) -> MecanumDriveWheelPositions:
        p = MecanumDriveWheelPositions()
        p.frontLeft, p.frontRight, p.rearLeft, p.rearRight = (float(v) for v in dist[k])
        return p

    x0, y0, th0 = inp.start
    odo = MecanumDriveOdometry(kin, Rotation2d(th0), positions(0), Pose2d(x0, y0, Rotation2d(th0)))
    pose = odo.getPose()
    for k in range(1, len(inp.t_s)):
        pose = odo.update(Rotation2d(float(heading[k])), positions(k))
    return (pose.X(), pose.Y(), pose.rotation().radians())


def mecanav_odometry(inp: OdomInputs, mode: str, trace: list | None = None) -> tuple[float, float, float]:
    """mecanav's odometry (the C core, ``mn_odom_*`` through :mod:`mecanav._native`) in ``mode``,
    replayed one position-loop tick at a time on the logged counts, gyro, setpoints and duties.
    With ``trace`` (a list), the wheel each update named slipping (-1 = none) is appended."""
    from . import _native

    ffi, lib = _native.ffi, _native.lib
    if not hasattr(lib, "mn_odom_update"):
        raise NotImplementedError("mn_odom_update is not in this build of mecanav._native")
    mode_enum = {"wheels": lib.MN_ODOM_WHEELS, "lsq-gyro": lib.MN_ODOM_LSQ_GYRO,
                 "paper-triplet": lib.MN_ODOM_PAPER_TRIPLET, "slip-id": lib.MN_ODOM_SLIP_ID}[mode]
    g = inp.geometry
    kin = ffi.new("mn_kinematics_t *")
    _ok(lib.mn_kin_init_mecanum(kin, g.lx_m, g.ly_m, g.radius_m), "mn_kin_init_mecanum")
    cfg = ffi.new("mn_odom_config_t *")
    _ok(lib.mn_odom_config_default(cfg), "mn_odom_config_default")
    cfg.mode = mode_enum
    # the logged counts are x4-decoded counts; express the gear train so that one wheel turn is
    # counts_per_wheel_rev counts (counts_per_turn x decoding x gear_ratio)
    cfg.encoder.decoding = 4
    cfg.encoder.counts_per_turn = int(round(g.counts_per_wheel_rev / (4 * g.gear_ratio)))
    cfg.encoder.gear_ratio = g.gear_ratio
    cfg.slip.wheel_free_speed_radps = g.wheel_free_speed_radps
    odo = ffi.new("mn_odometry_t *")
    pose = ffi.new("mn_pose2d_t *")
    pose.x_m, pose.y_m, pose.theta_rad = inp.start
    counts = _wrap_int32(inp.counts)
    c0 = ffi.new("int32_t[4]", [int(v) for v in counts[0]])
    _ok(lib.mn_odom_init(odo, kin, cfg, c0, pose), "mn_odom_init")
    ins = ffi.new("mn_odom_input_t *")
    ins.gyro_valid = True
    ins.setpoint_valid = inp.setpoint_radps is not None
    ins.motor_cmd_valid = inp.command is not None
    setp = inp.setpoint_radps.tolist() if inp.setpoint_radps is not None else None
    cmd = np.clip(inp.command, -1.0, 1.0).tolist() if inp.command is not None else None
    cl = counts.tolist()
    gy = inp.gyro_radps.tolist()
    dts = np.diff(inp.t_s).tolist()
    update = lib.mn_odom_update
    rep = ffi.new("mn_odom_report_t *") if trace is not None else ffi.NULL
    for k in range(1, len(cl)):
        ins.counts = cl[k]
        ins.gyro_rate_radps = gy[k]
        if setp is not None:
            ins.setpoint_radps = setp[k]
        if cmd is not None:
            ins.motor_cmd = cmd[k]
        _ok(update(odo, ins, dts[k - 1], rep), "mn_odom_update")
        if trace is not None:
            trace.append(int(rep.slip_wheel))
    _ok(lib.mn_odom_get_pose(odo, pose), "mn_odom_get_pose")
    return (pose.x_m, pose.y_m, pose.theta_rad)


def _wrap_int32(counts: np.ndarray) -> np.ndarray:
    """Cumulative counts as the firmware's int32 counters hold them (two's complement wrap)."""
    return ((np.asarray(counts, dtype=np.int64) + 2**31) % 2**32 - 2**31).astype(np.int64)


def _ok(status: int, fn: str) -> None:
    if status != 0:
        from .errors import check_status

        check_status(status, fn)


def oracle_triplet_odometry(inp: OdomInputs, threshold_mps: float | None = None) -> tuple[float, float, float]:
    """Diagnostic, not a competitor: knows from the plant which wheel slips most (|contact slip| >
    threshold) and takes the translation from the core's triplet without it (``mn_kin_forward_
    triplet``; least squares ``mn_kin_forward`` when nothing slips), heading from the gyro,
    integrated by the core's exact arc (``mn_odom_integrate_twist``). The error left is what a
    perfect single-wheel identifier would leave: the bound for any wheel-naming method."""
    from . import _native

    if inp.slip_true_mps is None:
        raise NotImplementedError("the log has no slip_true columns")
    thr = SLIP_THRESHOLD_MPS if threshold_mps is None else threshold_mps
    ffi, lib = _native.ffi, _native.lib
    g = inp.geometry
    kin = ffi.new("mn_kinematics_t *")
    _ok(lib.mn_kin_init_mecanum(kin, g.lx_m, g.ly_m, g.radius_m), "mn_kin_init_mecanum")
    rad_per_count = 2 * math.pi / g.counts_per_wheel_rev
    counts = _wrap_int32(inp.counts)
    dc = np.diff(counts, axis=0)
    dc = (dc + 2**31) % 2**32 - 2**31  # wrap-safe deltas, as the core takes them
    dts = np.diff(inp.t_s)
    slip = np.abs(inp.slip_true_mps)
    pose = ffi.new("mn_pose2d_t *")
    pose.x_m, pose.y_m, pose.theta_rad = inp.start
    ws = ffi.new("mn_wheel_speeds_t *")
    cs = ffi.new("mn_chassis_speeds_t *")
    for k in range(1, len(counts)):
        dt = float(dts[k - 1])
        if dt <= 0:
            continue
        ws.w_radps = (dc[k - 1] * (rad_per_count / dt)).tolist()
        if slip[k].max() > thr:
            _ok(lib.mn_kin_forward_triplet(kin, ws, int(np.argmax(slip[k])), cs), "mn_kin_forward_triplet")
        else:
            _ok(lib.mn_kin_forward(kin, ws, cs), "mn_kin_forward")
        cs.omega_radps = float(inp.gyro_radps[k])
        _ok(lib.mn_odom_integrate_twist(pose, cs, dt), "mn_odom_integrate_twist")
    return (pose.x_m, pose.y_m, pose.theta_rad)


def estimator(method: str) -> Callable[[OdomInputs], tuple[float, float, float]]:
    if method == "wpilib":
        return wpilib_odometry
    if method == "oracle-triplet":
        return oracle_triplet_odometry
    if method in MECANAV_MODES:
        mode = MECANAV_MODES[method]
        return lambda inp: mecanav_odometry(inp, mode)
    raise InputError("method", method, " / ".join(ODOM_METHODS + DIAGNOSTIC_METHODS))


def final_position_error(est: Sequence[float], true: Sequence[float]) -> float:
    return float(math.hypot(est[0] - true[0], est[1] - true[1]))


def evaluate_run(inp: OdomInputs, methods: Sequence[str] = ODOM_METHODS) -> dict:
    """Final position error (m) of every method on one run; a method that cannot run gives its
    reason instead (``{"error": "..."}``), never a number."""
    out: dict[str, object] = {}
    for m in methods:
        try:
            est = estimator(m)(inp)
        except (ImportError, AttributeError, NotImplementedError) as exc:
            out[m] = {"unavailable": f"{type(exc).__name__}: {exc}"}
            continue
        out[m] = final_position_error(est, inp.true_final)
    return out


# --------------------------------------------------------------------------------------------
# Aggregation (pure: per-run numbers in, summary out)
# --------------------------------------------------------------------------------------------
def summarize(values: Iterable[float]) -> dict:
    """mean, sample std (ddof=1; 0 for a single value) and n of a list of numbers."""
    v = np.asarray(list(values), dtype=float)
    if v.size == 0:
        return {"mean": None, "std": None, "n": 0}
    std = float(np.std(v, ddof=1)) if v.size > 1 else 0.0
    return {"mean": float(np.mean(v)), "std": std, "n": int(v.size)}


def aggregate_odometry(runs: Sequence[dict], methods: Sequence[str] = ODOM_METHODS,
                       baseline: str = "wpilib") -> dict:
    """Summary per method over runs (each run: {"scenario", "seed", "errors": {method: m}}).

    Returns ``{method: {"error_m": {mean, std, n}, "ratio_vs_wpilib": r}, ..., "by_scenario":
    {scenario: {method: ...}}, "runs": runs}``.

    ``ratio_vs_wpilib`` is the ratio of mean errors over the runs where both the method and the
    baseline produced a number. Per-scenario summaries are under ``by_scenario``.
    """

    def per_method(rs: Sequence[dict]) -> dict:
        res: dict[str, dict] = {}
        base_ok = [r for r in rs if isinstance(r["errors"].get(baseline), (int, float))]
        for m in methods:
            ok = [r for r in rs if isinstance(r["errors"].get(m), (int, float))]
            entry = {"error_m": summarize(r["errors"][m] for r in ok)}
            both = [r for r in ok if r in base_ok]
            if both:
                num = np.mean([r["errors"][m] for r in both])
                den = np.mean([r["errors"][baseline] for r in both])
                entry["ratio_vs_wpilib"] = float(num / den) if den > 0 else None
            else:
                entry["ratio_vs_wpilib"] = None
            if len(ok) < len(rs):
                why = {str(r["errors"].get(m, {}).get("unavailable", "?")) for r in rs if r not in ok
                       if isinstance(r["errors"].get(m), dict)}
                entry["unavailable"] = sorted(why)
            res[m] = entry
        return res

    out = per_method(runs)
    scen = sorted({r["scenario"] for r in runs})
    out["by_scenario"] = {s: per_method([r for r in runs if r["scenario"] == s]) for s in scen}
    out["runs"] = list(runs)
    return out


# --------------------------------------------------------------------------------------------
# Synthetic runs (tests, and a harness check independent of the SIL): counts from kinematics
# --------------------------------------------------------------------------------------------
REFERENCE_GEOMETRY = OdomGeometry(lx_m=0.22, ly_m=0.25, radius_m=0.0762, counts_per_wheel_rev=512 * 4 * 15)


def synthetic_log(seed: int, *, duration_s: float = 4.0, rate_hz: float = 100.0, v_max_mps: float = 2.0,
                  accel_mps2: float = 3.0, slip_wheel: int | None = 0, slip_mps: float = 0.4,
                  slip_braking: bool = True, omega_amp_radps: float = 0.3,
                  gyro_noise_radps: float = 0.002, geometry: OdomGeometry = REFERENCE_GEOMETRY) -> dict:
    """A log with issue 4's columns generated from kinematics, independent of the SIL and the core.

    Chassis: accelerate along x at ``accel_mps2`` to ``v_max_mps`` while turning slowly, cruise,
    brake. Wheel surface speeds come from robotpy-wpimath's ``MecanumDriveKinematics`` (an
    independent implementation); ``slip_wheel`` spins ``slip_mps`` faster than the ground while the
    robot accelerates (and slower while it brakes when ``slip_braking``), the way a wheel at its
    traction limit does. The yaw rate is ``omega_amp_radps`` x sin(pi t / duration) (x a
    seed-drawn factor 1 +- 0.2).
    Counts are the floor of the wheel's turned angle in counts; the gyro is the true rate plus
    white noise. Truth integrates the chassis twist exactly (constant twist per 1 ms substep).
    """
    from wpimath.geometry import Translation2d
    from wpimath.kinematics import ChassisSpeeds, MecanumDriveKinematics

    g = geometry
    rng = np.random.default_rng(seed)
    kin = MecanumDriveKinematics(Translation2d(g.lx_m, g.ly_m), Translation2d(g.lx_m, -g.ly_m),
                                 Translation2d(-g.lx_m, g.ly_m), Translation2d(-g.lx_m, -g.ly_m))
    sub = 10
    dt = 1.0 / (rate_hz * sub)
    n = int(round(duration_s * rate_hz)) + 1
    t_acc = v_max_mps / accel_mps2
    t_brake = duration_s - t_acc
    omega_amp = omega_amp_radps * (1 + 0.2 * rng.standard_normal())
    x = y = th = 0.0
    dist = np.zeros(4)
    rows = {k: [] for k in ["t", "x", "y", "theta", "gyro_rate"] + [f"enc_{w}" for w in WHEELS]
            + [f"rpm_set_{w}" for w in WHEELS] + [f"slip_true_{w}" for w in WHEELS]}
    cps = g.counts_per_wheel_rev / (2 * math.pi * g.radius_m)
    for k in range(n):
        tk = k / rate_hz
        # substeps over (t_{k-1}, t_k]
        if k > 0:
            for j in range(sub):
                ts = (k - 1) / rate_hz + (j + 0.5) * dt
                v = min(accel_mps2 * ts, v_max_mps, max(0.0, accel_mps2 * (duration_s - ts)))
                om = omega_amp * math.sin(math.pi * ts / duration_s)
                ws = kin.toWheelSpeeds(ChassisSpeeds(v, 0.0, om))
                surf = np.array([ws.frontLeft, ws.frontRight, ws.rearLeft, ws.rearRight])
                slip = np.zeros(4)
                if slip_wheel is not None:
                    if ts < t_acc:
                        slip[slip_wheel] = slip_mps
                    elif ts > t_brake and slip_braking:
                        slip[slip_wheel] = -slip_mps
                dist += (surf + slip) * dt
                # exact arc for a constant twist over dt (robot frame vx = v, vy = 0)
                dth = om * dt
                if abs(dth) > 1e-12:
                    s_, c_ = math.sin(dth) / dth, (1 - math.cos(dth)) / dth
                else:
                    s_, c_ = 1.0, 0.0
                dxr, dyr = v * dt * s_, v * dt * c_
                x += dxr * math.cos(th) - dyr * math.sin(th)
                y += dxr * math.sin(th) + dyr * math.cos(th)
                th += dth
        v_now = min(accel_mps2 * tk, v_max_mps, max(0.0, accel_mps2 * (duration_s - tk)))
        om_now = omega_amp * math.sin(math.pi * tk / duration_s)
        ws = kin.toWheelSpeeds(ChassisSpeeds(v_now, 0.0, om_now))
        # the rate the gyro reports for the interval ending at t_k: mean true rate + noise
        om_mean = (omega_amp * (math.cos(math.pi * (tk - 1 / rate_hz) / duration_s) - math.cos(math.pi * tk / duration_s))
                   * duration_s / math.pi * rate_hz) if k > 0 else 0.0
        rows["t"].append(tk)
        rows["x"].append(x)
        rows["y"].append(y)
        rows["theta"].append(th)
        rows["gyro_rate"].append(om_mean + gyro_noise_radps * rng.standard_normal())
        for i, w in enumerate(WHEELS):
            rows[f"enc_{w}"].append(int(math.floor(dist[i] * cps)))
            sp = (ws.frontLeft, ws.frontRight, ws.rearLeft, ws.rearRight)[i]
            rows[f"rpm_set_{w}"].append(sp / g.radius_m * 60 / (2 * math.pi))
            s_now = 0.0
            if slip_wheel == i and k > 0:
                ts = tk - 0.5 / rate_hz  # the interval ending at t_k
                s_now = slip_mps if ts < t_acc else (-slip_mps if (ts > t_brake and slip_braking) else 0.0)
            rows[f"slip_true_{w}"].append(s_now)
    return {k: np.asarray(v) for k, v in rows.items()}


# --------------------------------------------------------------------------------------------
# Odometry benchmark over scenarios x seeds
# --------------------------------------------------------------------------------------------
def bench_scenarios() -> list[Path]:
    """The benchmark's scenario files (bench/scenarios/*.toml), sorted."""
    return sorted(SCENARIO_DIR.glob("*.toml"))


def geometry_from_result(result) -> OdomGeometry:
    """The nominal geometry the estimators assume (what the firmware knows, no unit spread): the
    robot parameters of the run's scenario as the SIL hands them to its master."""
    from . import sil

    p = sil.native_config(result.scenario).plant
    return OdomGeometry(lx_m=float(p.lx_m), ly_m=float(p.ly_m), radius_m=float(p.wheel_radius_m),
                        counts_per_wheel_rev=4.0 * int(p.encoder_cpr) * float(p.gear_ratio),
                        gear_ratio=float(p.gear_ratio),
                        wheel_free_speed_radps=float(p.motor_no_load_speed_rpm) * 2 * math.pi / 60 / float(p.gear_ratio))


def sil_runner(scenario: str | Path, seed: int, mode: str = "nested") -> tuple[dict, OdomGeometry, dict]:
    """One SIL run: its log, the nominal geometry and its metrics."""
    from . import sil

    res = sil.run(str(scenario), mode=mode, seed=seed)
    return dict(res.log), geometry_from_result(res), dict(res.metrics)


def synthetic_runner(scenario: str | Path, seed: int, mode: str = "nested") -> tuple[dict, OdomGeometry, dict]:
    """Stand-in for :func:`sil_runner` built on :func:`synthetic_log` (tests, harness checks).
    The scenario name picks the slipping wheel: a name containing 'noslip' has none."""
    name = Path(str(scenario)).stem
    wheel = None if "noslip" in name else (seed % 4)
    return synthetic_log(seed, slip_wheel=wheel), REFERENCE_GEOMETRY, {}


SLIP_THRESHOLD_MPS = 0.05


def slip_naming(log: Mapping[str, np.ndarray], named: Sequence[int], threshold_mps: float = SLIP_THRESHOLD_MPS) -> dict:
    """How the identifier's named wheel compares with the plant's true contact slip, per tick
    (rows 1..N-1, the updates): ticks where any wheel slips (|slip| > threshold), where exactly
    one does and was named, where two or more slip at once, and false alarms."""
    slip = np.stack([np.abs(np.asarray(log[f"slip_true_{w}"], dtype=float)) for w in WHEELS], axis=1)[1:]
    named = np.asarray(named[: len(slip)])
    over = slip > threshold_mps
    n_over = over.sum(axis=1)
    single = n_over == 1
    true_wheel = np.where(single, np.argmax(over, axis=1), -1)
    return {
        "ticks": int(len(slip)),
        "ticks_slipping": int((n_over > 0).sum()),
        "ticks_single_wheel": int(single.sum()),
        "ticks_multi_wheel": int((n_over > 1).sum()),
        "single_named_right": int((single & (named == true_wheel)).sum()),
        "false_alarms": int(((n_over == 0) & (named >= 0)).sum()),
    }


def _odometry_job(args) -> dict:
    runner, scenario, seed, mode, methods = args
    t0 = time.perf_counter()
    log, geom, metrics = runner(scenario, seed, mode)
    t_sim = time.perf_counter() - t0
    inp = OdomInputs.from_log(log, geom, label=f"{Path(str(scenario)).stem}#{seed}")
    errs = evaluate_run(inp, methods)
    naming = None
    if "slip-id" in methods and isinstance(errs.get("slip-id"), float):
        named: list = []
        mecanav_odometry(inp, "slip-id", trace=named)
        naming = slip_naming(log, named)
    slip = [np.asarray(log[f"slip_true_{w}"], dtype=float) for w in WHEELS if f"slip_true_{w}" in log]
    return {
        "scenario": Path(str(scenario)).stem,
        "seed": int(seed),
        "errors": errs,
        "distance_m": float(np.sum(np.hypot(np.diff(log["x"]), np.diff(log["y"])))),
        "duration_s": float(log["t"][-1] - log["t"][0]),
        "max_slip_mps": float(max((np.max(np.abs(s)) for s in slip), default=0.0)),
        "sim_wall_s": t_sim,
        "sim_realtime_factor": metrics.get("sim_realtime_factor"),
        "slip_naming": naming,
    }


def aggregate_naming(runs: Sequence[dict]) -> dict:
    """Sum of the per-run :func:`slip_naming` counts per scenario, with the shares."""
    out: dict = {}
    for sc in sorted({r["scenario"] for r in runs}):
        rs = [r["slip_naming"] for r in runs if r["scenario"] == sc and r.get("slip_naming")]
        if not rs:
            continue
        tot = {k: int(sum(x[k] for x in rs)) for k in rs[0]}
        sl = max(tot["ticks_slipping"], 1)
        tot["share_multi_wheel"] = tot["ticks_multi_wheel"] / sl
        tot["share_single_named_right"] = tot["single_named_right"] / max(tot["ticks_single_wheel"], 1)
        out[sc] = tot
    return out


def odometry_bench(scenarios: Sequence[str | Path], seeds: Sequence[int], *, runner=sil_runner,
                   mode: str = "nested", methods: Sequence[str] = ODOM_METHODS, workers: int = 2) -> dict:
    """Run every (scenario, seed) once and score every method on the same logged data."""
    jobs = [(runner, s, int(seed), mode, tuple(methods)) for s in scenarios for seed in seeds]
    if workers > 1 and len(jobs) > 1:
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(max_workers=workers) as ex:
            runs = list(ex.map(_odometry_job, jobs))
    else:
        runs = [_odometry_job(j) for j in jobs]
    out = aggregate_odometry(runs, methods)
    out["slip_naming"] = aggregate_naming(runs)
    out["setup"] = {
        "scenarios": [Path(str(s)).stem for s in scenarios],
        "seeds": [int(s) for s in seeds],
        "sil_mode": mode,
        "error": "distance between the estimator's final position and the plant's true final position",
        "std": "sample standard deviation (ddof=1) over all runs",
        "ratio_vs_wpilib": "mean error / WPILib MecanumDriveOdometry mean error on the same runs",
    }
    return out


# --------------------------------------------------------------------------------------------
# Compute: host time per odometry update, measured in this process
# --------------------------------------------------------------------------------------------
def _interleaved(fns: Mapping[str, Callable[[int], object]], n: int, rounds: int = 7) -> dict:
    """CPU ns of this thread per call of each fn(i), n calls per round, rounds interleaved
    (A B C A B C ...) so that a change of machine load hits every candidate alike; the minimum
    over rounds is kept. CPU time, not wall time: time spent descheduled on the shared machine
    does not count (cache and frequency effects of the load still do)."""
    best = {k: math.inf for k in fns}
    clock = time.thread_time_ns
    for _ in range(rounds):
        for k, fn in fns.items():
            t0 = clock()
            for i in range(n):
                fn(i)
            best[k] = min(best[k], (clock() - t0) / n)
    return best


def wpilib_update_ns(n: int = 20000, geometry: OdomGeometry = REFERENCE_GEOMETRY, *, fns_only: bool = False) -> dict:
    """ns per robotpy-wpimath ``MecanumDriveOdometry.update`` from Python, two figures:
    ``update_only`` (the call with prebuilt Rotation2d / wheel positions: C++ work + pybind11
    call overhead) and ``with_inputs`` (also building those objects from plain floats each tick,
    as a robot loop does). Baseline ``python_call``: an empty Python function call, same loop."""
    from wpimath.geometry import Pose2d, Rotation2d, Translation2d
    from wpimath.kinematics import MecanumDriveKinematics, MecanumDriveOdometry, MecanumDriveWheelPositions

    g = geometry
    kin = MecanumDriveKinematics(Translation2d(g.lx_m, g.ly_m), Translation2d(g.lx_m, -g.ly_m),
                                 Translation2d(-g.lx_m, g.ly_m), Translation2d(-g.lx_m, -g.ly_m))
    p0 = MecanumDriveWheelPositions()
    odo = MecanumDriveOdometry(kin, Rotation2d(0.0), p0, Pose2d())
    m = 1024
    pos, rot = [], []
    for i in range(m):
        p = MecanumDriveWheelPositions()
        d = 0.01 * i
        p.frontLeft, p.frontRight, p.rearLeft, p.rearRight = d, d * 1.01, d * 0.99, d
        pos.append(p)
        rot.append(Rotation2d(0.001 * i))

    def upd(i):
        odo.update(rot[i & (m - 1)], pos[i & (m - 1)])

    def upd_in(i):
        p = MecanumDriveWheelPositions()
        d = 0.01 * (i & (m - 1))
        p.frontLeft, p.frontRight, p.rearLeft, p.rearRight = d, d * 1.01, d * 0.99, d
        odo.update(Rotation2d(0.001 * (i & (m - 1))), p)

    def empty(i):
        return None

    fns = {"update_only_ns": upd, "with_inputs_ns": upd_in, "python_call_ns": empty}
    return fns if fns_only else _interleaved(fns, n)


def cycles_from_json(path: Path = ROOT / "build" / "cycles.json") -> dict | None:
    """AVR cycle counts written by ``make cycles`` (the firmware helper), when present."""
    try:
        return json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return None


def area_json(filename: str, bench_name: str, json_args: Sequence[str], build: Path = ROOT / "build") -> dict:
    """The JSON another area's bench target wrote into build/ (``make bench`` runs those targets
    first, in the same invocation). Without the file, the bench executable is run here with
    ``json_args + [tmpfile]``. Returns the JSON plus ``source``."""
    import tempfile

    path = Path(build) / filename
    if path.exists():
        try:
            d = json.loads(path.read_text())
            d["source"] = f"{path.relative_to(ROOT) if path.is_relative_to(ROOT) else path} (written " \
                          f"{_dt.datetime.fromtimestamp(path.stat().st_mtime, _dt.timezone.utc):%Y-%m-%d %H:%M:%S} UTC)"
            return d
        except (OSError, ValueError):
            pass
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d) / filename
        r = run_c_bench(bench_name, args=[*json_args, str(tmp)])
        if "unavailable" in r:
            return r
        try:
            out = json.loads(tmp.read_text())
        except (OSError, ValueError):
            return {"unavailable": f"bench_{bench_name} wrote no JSON", "stdout": r.get("stdout", "")}
        out["source"] = f"bench_{bench_name} run by mecanav bench"
        return out


def run_c_bench(name: str, build_dir: Path = ROOT / "build" / "host", timeout_s: float = 300,
                args: Sequence[str] = ()) -> dict:
    """Run a host bench executable ``bench_<name>`` and return its stdout (and parsed numbers).

    The C benches print human-readable lines; every ``key = number`` / ``key: number`` pair and
    every JSON object line is collected into ``values``."""
    cands = [Path(build_dir) / f"bench_{name}", Path(build_dir) / f"bench_bench_{name}"]
    exe = next((c for c in cands if c.exists()), None)
    if exe is None:
        return {"unavailable": f"{cands[0]} not built"}
    t0 = time.perf_counter()
    p = subprocess.run([str(exe), *args], capture_output=True, text=True, timeout=timeout_s)
    out = {"returncode": p.returncode, "wall_s": time.perf_counter() - t0, "stdout": p.stdout[-8000:]}
    out["values"] = parse_bench_output(p.stdout)
    return out


_NUM = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"


def parse_bench_output(text: str) -> dict:
    """Collect JSON object lines and ``name = value`` / ``name: value`` pairs from bench output."""
    vals: dict[str, object] = {}
    for line in text.splitlines():
        s = line.strip()
        if s.startswith("{") and s.endswith("}"):
            try:
                obj = json.loads(s)
                if isinstance(obj, dict):
                    vals.update(obj)
                    continue
            except ValueError:
                pass
        m = re.match(rf"^([A-Za-z_][\w .\-/()]*?)\s*[:=]\s*({_NUM})\b", s)
        if m:
            vals[m.group(1).strip()] = float(m.group(2))
    return vals


# --------------------------------------------------------------------------------------------
# Results file and table
# --------------------------------------------------------------------------------------------
def machine_info() -> dict:
    cpu = ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"cpu": cpu, "cores": os.cpu_count(), "python": platform.python_version(),
            "platform": platform.platform(), "load_avg_1m": os.getloadavg()[0] if hasattr(os, "getloadavg") else None}


def _fmt(v, spec: str = ".3f") -> str:
    if v is None:
        return "n/a"
    if isinstance(v, (int, float)) and not isinstance(v, bool):
        if isinstance(v, float) and not math.isfinite(v):
            return "n/a"
        if abs(v) >= 1e4:
            return f"{v:,.0f}"
        return format(v, spec)
    return str(v)


def format_table(results: dict) -> str:
    """The printed table (Markdown, so the README can take it as is)."""
    lines: list[str] = []
    lines.append(f"mecanav bench - {results.get('date', '')} - `{results.get('command', '')}`")
    mi = results.get("machine", {})
    lines.append(f"machine: {mi.get('cpu', '?')}, {mi.get('cores', '?')} cores, load {_fmt(mi.get('load_avg_1m'), '.2f')}")
    od = results.get("odometry")
    if od and ("unavailable" in od or "failed" in od):
        lines.append("")
        lines.append(f"### Odometry under slip: {od.get('unavailable') or 'FAILED ' + od.get('failed', '')}")
    elif od:
        st = od.get("setup", {})
        lines.append("")
        lines.append(f"### Odometry under slip ({len(st.get('scenarios', []))} scenarios x {len(st.get('seeds', []))} seeds,"
                     f" final position error, same logged counts+gyro for every method)")
        lines.append("")
        lines.append("| method | mean error m | std m | n | ratio vs WPILib |")
        lines.append("|---|---:|---:|---:|---:|")
        for m in ODOM_METHODS + DIAGNOSTIC_METHODS:
            e = od.get(m)
            if not e:
                continue
            em = e["error_m"]
            note = " (unavailable)" if em.get("n", 0) == 0 else ""
            if m in DIAGNOSTIC_METHODS:
                note += " (diagnostic: knows the slipping wheel)"
            lines.append(f"| {m}{note} | {_fmt(em['mean'], '.4f')} | {_fmt(em['std'], '.4f')} | {em['n']} |"
                         f" {_fmt(e.get('ratio_vs_wpilib'), '.3f')} |")
        by = od.get("by_scenario", {})
        if by:
            lines.append("")
            ms = [m for m in ODOM_METHODS + DIAGNOSTIC_METHODS if m in od]
            lines.append("| scenario | distance m | max slip m/s | " + " | ".join(f"{m} mean m" for m in ms) + " |")
            lines.append("|---|---:|---:|" + "---:|" * len(ms))
            for sc, d in by.items():
                rs = [r for r in od.get("runs", []) if r.get("scenario") == sc]
                dist = float(np.mean([r["distance_m"] for r in rs])) if rs else None
                slip = float(np.max([r["max_slip_mps"] for r in rs])) if rs else None
                lines.append(f"| {sc} | {_fmt(dist, '.1f')} | {_fmt(slip, '.2f')} | "
                             + " | ".join(_fmt(d.get(m, {}).get("error_m", {}).get("mean"), ".4f") for m in ms) + " |")
        nm = od.get("slip_naming")
        if nm:
            lines.append("")
            lines.append(f"slip-id vs the plant's true slip (|slip| > {SLIP_THRESHOLD_MPS} m/s), position ticks over all seeds:")
            lines.append("")
            lines.append("| scenario | ticks slipping | 2+ wheels at once | one wheel: named right | false alarms |")
            lines.append("|---|---:|---:|---:|---:|")
            for sc, d in nm.items():
                lines.append(f"| {sc} | {d['ticks_slipping']} | {d['ticks_multi_wheel']} ({100 * d['share_multi_wheel']:.0f} %) |"
                             f" {d['single_named_right']}/{d['ticks_single_wheel']} | {d['false_alarms']} |")
        g = od.get("goals")
        if g:
            lines.append("")
            lines.append("goals (ratio of mean errors over all runs; per scenario in brackets):")
            lines.append("")
            for k, v in g.items():
                ps = ", ".join(f"{sc} {_fmt(x, '.2f')}" for sc, x in (v.get("per_scenario") or {}).items())
                lines.append(f"- {k}: {_fmt(v.get('value'), '.3f')} (goal <= {v.get('goal')}): "
                             f"{'MET' if v.get('met') else 'NOT MET'} overall, "
                             f"{'met' if v.get('met_in_every_scenario') else 'not met'} in every scenario ({ps})")
    tr = results.get("tracking")
    if tr and tr.get("rows"):
        lines.append("")
        lines.append("### Path following (same plant, same RPM loops, same rate)")
        lines.append("")
        st = tr.get("setup", {})
        lines.append(f"Mean over seeds {st.get('seeds')}; a_max {st.get('a_max_mps2')} m/s^2; arrival = the estimate stays"
                     f" within {st.get('tolerance_m')} m of the goal; times are simulated seconds (deterministic, not"
                     " wall-clock).")
        lines.append("")
        lines.append("| route | v m/s | controller | final error m (true) | time to arrive s |"
                     " RMS error vs own reference m | max distance from polyline m | arrived |")
        lines.append("|---|---:|---|---:|---:|---:|---:|---|")
        for r in tr["rows"]:
            lines.append(f"| {r.get('route', '')} | {_fmt(r['speed_mps'], '.1f')} | {r['controller']} |"
                         f" {_fmt(r.get('final_error_m'), '.4f')} | {_fmt(r.get('time_to_arrive_s'), '.2f')} |"
                         f" {_fmt(r.get('rms_ref_error_m'), '.3f')} | {_fmt(r.get('max_path_error_m'), '.3f')} |"
                         f" {r.get('arrived')} |")
    elif tr:
        lines.append("")
        lines.append(f"### Path following: {tr.get('unavailable') or 'FAILED ' + tr.get('failed', 'not run')}")
    co = results.get("compute")
    if co and co.get("rows"):
        lines.append("")
        lines.extend(_compute_table(co))
    si = results.get("sim")
    if si and si.get("rows"):
        lines.append("")
        lines.append("### Simulation speed")
        lines.append("")
        lines.append("| what | value | unit | kind | notes |")
        lines.append("|---|---:|---|---|---|")
        for r in si["rows"]:
            lines.append(f"| {r['what']} | {_fmt(r.get('value'), '.4g')} | {r.get('unit', '')} | {r.get('kind', '')} |"
                         f" {r.get('notes', '')} |")
    lines.append("")
    lines.append(f"total wall time: {_fmt(results.get('wall_s'), '.1f')} s")
    return "\n".join(lines)


_AVR_MODE = {"wheels": "MN_ODOM_WHEELS", "lsq-gyro": "MN_ODOM_LSQ_GYRO", "paper-triplet": "MN_ODOM_PAPER_TRIPLET",
             "slip-id": "MN_ODOM_SLIP_ID"}


def _compute_table(co: dict) -> list[str]:
    """One row per odometry implementation; the figures and what they include in the header."""
    def cell(v, ref=None, spec=".0f"):
        if not isinstance(v, (int, float)):
            return "n/a"
        return f"{v:{spec}}" + (f" ({v / ref:.2f})" if isinstance(ref, (int, float)) and ref else "")

    wp = co.get("wpilib", {})
    mn = co.get("mecanav_python", {})
    cb = (co.get("c_bench_odometry") or {}).get("modes") or {}
    ins = co.get("instructions_per_update") or {}
    wins = co.get("wpilib_instructions_per_update")
    avr = co.get("avr_cycles") or {}
    odo_cyc = avr.get("odometry_update_cycles") or {}
    pos_cyc = avr.get("position_loop_cycles") or {}
    out = ["### Compute: one odometry update",
           "",
           "Python columns: thread CPU ns per call from Python, min of 7 interleaved rounds (ratio to WPILib in "
           "the same process); 'update' = prebuilt inputs, '+ inputs' = also building them from floats. "
           "C: bench_odometry, ns (ratio to wheels, same run). Instructions: callgrind count, C/C++ only (ratio "
           "to WPILib). AVR: simavr cycle counts of the firmware (odometry update / whole position loop).",
           "",
           "| implementation | Python: update ns | Python: + inputs ns | C ns | x86-64 instructions | AVR cycles |",
           "|---|---:|---:|---:|---:|---:|",
           f"| WPILib MecanumDriveOdometry | {cell(wp.get('update_only_ns'), wp.get('update_only_ns'))} |"
           f" {cell(wp.get('with_inputs_ns'), wp.get('with_inputs_ns'))} | n/a | {cell(wins, wins)} | n/a |"]
    for m in ODOM_MODE_INDEX:
        p = mn.get(m, {}) if isinstance(mn, dict) else {}
        c = cb.get(m, {})
        cns = c.get("ns_per_update")
        cstr = f"{cns:.0f} ({c.get('ratio_vs_wheels', float('nan')):.2f})" if isinstance(cns, (int, float)) else "n/a"
        a1, a2 = odo_cyc.get(_AVR_MODE[m]), pos_cyc.get(_AVR_MODE[m])
        astr = f"{a1:,.0f} / {a2:,.0f}" if isinstance(a1, (int, float)) and isinstance(a2, (int, float)) else "n/a"
        out.append(f"| mecanav {m} | {cell(p.get('update_only_ns'), wp.get('update_only_ns'))} |"
                   f" {cell(p.get('with_inputs_ns'), wp.get('with_inputs_ns'))} | {cstr} |"
                   f" {cell(ins.get(m) if isinstance(ins, dict) else None, wins)} | {astr} |")
    extra = []
    if isinstance(wp.get("python_call_ns"), (int, float)):
        extra.append(f"empty Python call {wp['python_call_ns']:.0f} ns")
    for key, label in (("posctl_step_cycles", "AVR position controller step"), ("rpm_loop_cycles", "AVR RPM loop (both motors)"),
                       ("encoder_isr_cycles", "encoder ISR"), ("master_cpu_load_pct", "master CPU load %"),
                       ("slave_cpu_load_pct", "slave CPU load %")):
        v = avr.get(key)
        if isinstance(v, (int, float)):
            extra.append(f"{label} {v:,.0f}" if "pct" not in key else f"{label} {v:.0f}")
    if extra:
        out.append("")
        out.append("; ".join(extra) + (" (at 2 m/s, build/cycles.json)" if avr else ""))
    return out


def odometry_goals(od: dict) -> dict:
    """The issue's goals for the identifier, computed from the summary."""
    def mean(m):
        return od.get(m, {}).get("error_m", {}).get("mean")

    sid, wp, pp = mean("slip-id"), mean("wpilib"), mean("paper-triplet")
    goals = {}
    per = {}
    for sc, d in (od.get("by_scenario") or {}).items():
        a = d.get("slip-id", {}).get("error_m", {}).get("mean")
        b = d.get("wpilib", {}).get("error_m", {}).get("mean")
        c = d.get("paper-triplet", {}).get("error_m", {}).get("mean")
        per[sc] = {"vs_wpilib": a / b if a is not None and b else None, "vs_paper": a / c if a is not None and c else None}
    if sid is not None and wp:
        goals["slip-id / wpilib"] = {"value": sid / wp, "goal": 0.2, "met": sid / wp <= 0.2}
    if sid is not None and pp:
        goals["slip-id / paper-triplet"] = {"value": sid / pp, "goal": 0.5, "met": sid / pp <= 0.5}
    for k, key, lim in (("slip-id / wpilib", "vs_wpilib", 0.2), ("slip-id / paper-triplet", "vs_paper", 0.5)):
        if k in goals:
            goals[k]["per_scenario"] = {sc: v[key] for sc, v in per.items()}
            goals[k]["met_in_every_scenario"] = all(v[key] is not None and v[key] <= lim for v in per.values())
    return goals


def write_results(results: dict, path: Path) -> None:
    """Write atomically (temp file + rename)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(results, indent=1, sort_keys=False, default=_json_default) + "\n")
    os.replace(tmp, path)


def _json_default(o):
    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, (np.floating,)):
        return float(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(type(o).__name__)


# --------------------------------------------------------------------------------------------
# Everything, as `make bench` runs it
# --------------------------------------------------------------------------------------------
_MISSING = (ImportError, NotImplementedError, FileNotFoundError, AttributeError)


def _section(name: str, fn: Callable[[], dict], log: Callable[[str], None]) -> dict:
    """Run one benchmark group; a missing piece (not built yet) is recorded as unavailable,
    any other exception as failed (and makes the command fail)."""
    import traceback

    t0 = time.perf_counter()
    log(f"bench: {name} ...")
    try:
        res = fn()
    except _MISSING as exc:
        res = {"unavailable": f"{type(exc).__name__}: {exc}"}
    except Exception as exc:  # noqa: BLE001 - reported, and the command exits non-zero
        res = {"failed": f"{type(exc).__name__}: {exc}", "traceback": traceback.format_exc()}
    res["wall_s"] = time.perf_counter() - t0
    log(f"bench: {name} done in {res['wall_s']:.1f} s")
    return res


def run_all(*, seeds: int = 20, scenarios: Sequence[str | Path] | None = None, workers: int = 2,
            sections: Sequence[str] = ("odometry", "tracking", "compute", "sim"),
            command: str = "", log: Callable[[str], None] = print, callgrind: bool = True) -> dict:
    """Run the selected benchmark groups and return the results dict (see module docstring)."""
    t0 = time.perf_counter()
    results: dict = {
        "date": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
        "command": command,
        "machine": machine_info(),
    }
    scen = list(scenarios) if scenarios else bench_scenarios()
    if "odometry" in sections:
        def odo():
            r = odometry_bench(scen, range(1, seeds + 1), workers=workers,
                               methods=ODOM_METHODS + DIAGNOSTIC_METHODS)
            r["goals"] = odometry_goals(r)
            return r
        results["odometry"] = _section("odometry", odo, log)
    if "tracking" in sections:
        results["tracking"] = _section("tracking", lambda: tracking_bench(workers=workers), log)
    if "compute" in sections:
        results["compute"] = _section("compute", lambda: compute_bench(callgrind), log)
    if "sim" in sections:
        results["sim"] = _section("sim", sim_bench, log)
    results["wall_s"] = time.perf_counter() - t0
    return results


# --------------------------------------------------------------------------------------------
# Path following: mecanav's position controller vs WPILib's HolonomicDriveController
# --------------------------------------------------------------------------------------------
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
    from . import scenario as _scenario
    from . import sil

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
    from .result import path_distance

    poly = np.asarray([(0.0, 0.0)] + [w[:2] for w in TRACKING_ROUTES[route]], dtype=float)
    dpath = path_distance(np.column_stack([xs, ys]), poly) if xs else np.zeros(0)
    return {"controller": controller, "route": route, "speed_mps": float(speed_mps), "seed": int(seed),
            "final_error_m": float(d_true[-1]) if d_true.size else None,
            "final_error_est_m": float(d_est[-1]) if d_est.size else None,
            "final_heading_error_rad": float(abs((ths[-1] - gth + math.pi) % (2 * math.pi) - math.pi)) if ths else None,
            "time_to_arrive_s": t_arr, "arrived": t_arr is not None,
            "rms_path_error_m": float(np.sqrt(np.mean(dpath ** 2))) if dpath.size else None,
            "rms_ref_error_m": float(np.sqrt(np.mean((np.asarray(xs) - xr) ** 2 + (np.asarray(ys) - yr) ** 2))) if xs else None,
            "max_path_error_m": float(np.max(dpath)) if dpath.size else None,
            "duration_s": float(t[-1]) if t else 0.0, "wall_s": wall}


def settle_time(t: np.ndarray, dist: np.ndarray, tol: float) -> float | None:
    """First time from which ``dist`` stays <= tol until the end (None if it ends outside)."""
    inside = np.asarray(dist) <= tol
    if inside.size == 0 or not inside[-1]:
        return None
    if inside.all():
        return float(t[0])
    last_out = len(inside) - 1 - int(np.argmax(~inside[::-1]))
    return float(t[last_out + 1])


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
    if workers > 1:
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(max_workers=workers) as ex:
            runs = list(ex.map(_tracking_job, jobs))
    else:
        runs = [_tracking_job(j) for j in jobs]
    rows = []
    for r in routes:
        for v in speeds:
            for c in ("mecanav", "wpilib"):
                rs = [x for x in runs if x["route"] == r and x["speed_mps"] == v and x["controller"] == c]
                arr = [x["time_to_arrive_s"] for x in rs if x["time_to_arrive_s"] is not None]
                rows.append({"controller": c, "route": r, "speed_mps": v,
                             "final_error_m": float(np.mean([x["final_error_m"] for x in rs])),
                             "final_error_std_m": summarize(x["final_error_m"] for x in rs)["std"],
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


def mecanav_update_ns(mode: str, n: int = 20000, geometry: OdomGeometry = REFERENCE_GEOMETRY, *,
                      fns_only: bool = False) -> dict:
    """ns per ``mn_odom_update`` called from Python through cffi, like :func:`wpilib_update_ns`:
    ``update_only`` (prebuilt input structs: C work + cffi call overhead) and ``with_inputs``
    (also writing the four counts and the gyro rate from Python floats each tick)."""
    from . import _native

    ffi, lib = _native.ffi, _native.lib
    if not hasattr(lib, "mn_odom_update"):
        raise NotImplementedError("mn_odom_update is not in this build of mecanav._native")
    g = geometry
    kin = ffi.new("mn_kinematics_t *")
    _ok(lib.mn_kin_init_mecanum(kin, g.lx_m, g.ly_m, g.radius_m), "mn_kin_init_mecanum")
    cfg = ffi.new("mn_odom_config_t *")
    _ok(lib.mn_odom_config_default(cfg), "mn_odom_config_default")
    cfg.mode = {"wheels": lib.MN_ODOM_WHEELS, "lsq-gyro": lib.MN_ODOM_LSQ_GYRO,
                "paper-triplet": lib.MN_ODOM_PAPER_TRIPLET, "slip-id": lib.MN_ODOM_SLIP_ID}[mode]
    odo = ffi.new("mn_odometry_t *")
    pose = ffi.new("mn_pose2d_t *")
    _ok(lib.mn_odom_init(odo, kin, cfg, ffi.new("int32_t[4]"), pose), "mn_odom_init")
    m = 1024
    inputs = []
    for i in range(m):
        x = ffi.new("mn_odom_input_t *")
        x.counts = [40 * i, 41 * i, 39 * i, 40 * i + (7 * i if (i // 50) % 2 else 0)]
        x.gyro_rate_radps = 0.01
        x.gyro_valid = True
        x.setpoint_radps = [20.0, 20.5, 19.5, 20.0]
        x.setpoint_valid = True
        x.motor_cmd = [0.3, 0.3, 0.3, 0.3]
        x.motor_cmd_valid = True
        inputs.append(x)
    update = lib.mn_odom_update
    null = ffi.NULL
    one = ffi.new("mn_odom_input_t *")
    one.gyro_valid = True

    def reset():
        _ok(lib.mn_odom_reset(odo, ffi.new("int32_t[4]"), pose), "mn_odom_reset")

    def upd(i):
        if (i & (m - 1)) == 0:
            reset()
        update(odo, inputs[i & (m - 1)], 0.01, null)

    def upd_in(i):
        j = i & (m - 1)
        if j == 0:
            reset()
        one.counts = [40 * j, 41 * j, 39 * j, 40 * j]
        one.gyro_rate_radps = 0.01
        update(odo, one, 0.01, null)

    fns = {"update_only_ns": upd, "with_inputs_ns": upd_in}
    return fns if fns_only else _interleaved(fns, n)


def callgrind_instructions(mode_index: int, n: int = 2000, exe: Path | None = None) -> float:
    """Instructions per ``mn_odom_update`` (inclusive of its callees) in bench_odom_instr, counted
    by callgrind: (Ir(2n) - Ir(n)) / n, so the set-up cost cancels. A count: load-independent."""
    import shutil
    import tempfile

    exe = exe or (ROOT / "build" / "host" / "bench_odom_instr")
    if not Path(exe).exists():
        raise FileNotFoundError(f"{exe} not built")
    if shutil.which("valgrind") is None:
        raise FileNotFoundError("valgrind not installed")
    totals = []
    with tempfile.TemporaryDirectory() as d:
        for k in (n, 2 * n):
            out = Path(d) / f"cg.{k}"
            p = subprocess.run(["valgrind", "--tool=callgrind", "--toggle-collect=mn_odom_update",
                                f"--callgrind-out-file={out}", str(exe), str(mode_index), str(k)],
                               capture_output=True, text=True, timeout=300)
            if p.returncode == 3:
                raise NotImplementedError(p.stdout.strip())
            if p.returncode != 0:
                raise RuntimeError(f"bench_odom_instr failed: {p.stderr[-500:]}")
            txt = out.read_text()
            mt = re.search(r"^(?:summary|totals):\s*(\d+)", txt, re.M)
            if not mt:
                raise RuntimeError("no totals in callgrind output")
            totals.append(int(mt.group(1)))
    return (totals[1] - totals[0]) / n


ODOM_MODE_INDEX = {"wheels": 0, "lsq-gyro": 1, "paper-triplet": 2, "slip-id": 3}

_WPILIB_CG_SCRIPT = """
import sys
from wpimath.geometry import Pose2d, Rotation2d, Translation2d
from wpimath.kinematics import MecanumDriveKinematics, MecanumDriveOdometry, MecanumDriveWheelPositions
n = int(sys.argv[1])
kin = MecanumDriveKinematics(Translation2d(0.22, 0.25), Translation2d(0.22, -0.25),
                             Translation2d(-0.22, 0.25), Translation2d(-0.22, -0.25))
odo = MecanumDriveOdometry(kin, Rotation2d(0), MecanumDriveWheelPositions(), Pose2d())
pos, rot = [], []
for i in range(n):
    p = MecanumDriveWheelPositions()
    d = 0.01 * i
    p.frontLeft, p.frontRight, p.rearLeft, p.rearRight = d, d * 1.01 + (0.003 * i if (i // 50) % 2 else 0), d * 0.99, d
    pos.append(p)
    rot.append(Rotation2d(0.001 * i))
for i in range(n):
    odo.update(rot[i], pos[i])
"""
_WPILIB_UPDATE_SYMBOL = "frc::Odometry<frc::MecanumDriveWheelSpeeds, frc::MecanumDriveWheelPositions>::Update*"


def wpilib_callgrind_instructions(n: int = 1000) -> float:
    """Instructions per WPILib C++ ``Odometry<Mecanum...>::Update`` (inclusive: kinematics solve,
    twist exponential), counted by callgrind inside robotpy-wpimath, (Ir(2n) - Ir(n)) / n. Excludes
    the pybind11 call, so it compares with mecanav's C-only count."""
    import shutil
    import tempfile

    if shutil.which("valgrind") is None:
        raise FileNotFoundError("valgrind not installed")
    totals = []
    with tempfile.TemporaryDirectory() as d:
        script = Path(d) / "wpi.py"
        script.write_text(_WPILIB_CG_SCRIPT)
        for k in (n, 2 * n):
            out = Path(d) / f"cg.{k}"
            p = subprocess.run(["valgrind", "--tool=callgrind", f"--toggle-collect={_WPILIB_UPDATE_SYMBOL}",
                                f"--callgrind-out-file={out}", sys.executable, str(script), str(k)],
                               capture_output=True, text=True, timeout=600)
            if p.returncode != 0:
                raise RuntimeError(f"callgrind on robotpy-wpimath failed: {p.stderr[-300:]}")
            mt = re.search(r"^(?:summary|totals):\s*(\d+)", out.read_text(), re.M)
            if not mt:
                raise RuntimeError("no totals in callgrind output")
            totals.append(int(mt.group(1)))
    if totals[1] <= totals[0]:
        raise RuntimeError(f"callgrind saw no WPILib update calls (symbol {_WPILIB_UPDATE_SYMBOL!r} not found?)")
    return (totals[1] - totals[0]) / n


def compute_bench(callgrind: bool = True) -> dict:
    """Host time per odometry update (C bench; through Python for mecanav and WPILib), instruction
    counts (callgrind), AVR cycles (build/cycles.json)."""
    rows: list[dict] = []
    out: dict = {"rows": rows}
    fns = {f"wpilib/{k}": f for k, f in wpilib_update_ns(fns_only=True).items()}
    try:
        for m in ODOM_MODE_INDEX:
            fns.update({f"{m}/{k}": f for k, f in mecanav_update_ns(m, fns_only=True).items()})
    except _MISSING as exc:
        out["mecanav_python"] = {"unavailable": f"{type(exc).__name__}: {exc}"}
    timed = _interleaved(fns, 20000)
    wp = {k.split("/", 1)[1]: v for k, v in timed.items() if k.startswith("wpilib/")}
    out["wpilib"] = wp
    out["timing_method"] = "thread CPU time, min over 7 interleaved rounds of 20,000 calls each"
    rows.append({"what": "Python call baseline (empty function)", "value": wp["python_call_ns"], "unit": "ns",
                 "kind": "CPU timing (baseline)", "includes": "Python loop + call"})
    rows.append({"what": "WPILib MecanumDriveOdometry.update (Python)", "value": wp["update_only_ns"], "unit": "ns",
                 "kind": "CPU timing, ratio 1.00", "includes": "C++ update + pybind11 call, prebuilt inputs"})
    rows.append({"what": "WPILib update + building its inputs (Python)", "value": wp["with_inputs_ns"],
                 "unit": "ns", "kind": "CPU timing, ratio 1.00", "includes": "Rotation2d + WheelPositions from floats"})
    if "mecanav_python" not in out:
        mn = {m: {k.split("/", 1)[1]: v for k, v in timed.items() if k.startswith(m + "/")} for m in ODOM_MODE_INDEX}
        out["mecanav_python"] = mn
        for m, v in mn.items():
            rows.append({"what": f"mecanav mn_odom_update {m} (Python)", "value": v["update_only_ns"], "unit": "ns",
                         "kind": f"CPU timing, ratio {v['update_only_ns'] / wp['update_only_ns']:.2f} vs WPILib",
                         "includes": "C update + cffi call, prebuilt inputs"})
        for m, v in mn.items():
            rows.append({"what": f"mecanav {m} + writing inputs (Python)", "value": v["with_inputs_ns"], "unit": "ns",
                         "kind": f"CPU timing, ratio {v['with_inputs_ns'] / wp['with_inputs_ns']:.2f} vs WPILib",
                         "includes": "counts + gyro set from Python each tick"})
    c = area_json("bench_odometry.json", "odometry", ["--json"])
    out["c_bench_odometry"] = c
    for m, v in (c.get("modes") or {}).items():
        rows.append({"what": f"bench_odometry (C): {m}", "value": v.get("ns_per_update"), "unit": "ns",
                     "kind": f"timing, ratio {v.get('ratio_vs_wheels', float('nan')):.2f} vs wheels (same run)",
                     "includes": "C only, incl. report"})
    instr: dict = {} if callgrind else {"unavailable": "callgrind counts not requested"}
    for m, idx in (ODOM_MODE_INDEX.items() if callgrind else ()):
        try:
            instr[m] = callgrind_instructions(idx)
        except _MISSING + (RuntimeError, subprocess.TimeoutExpired) as exc:
            instr = {"unavailable": f"{type(exc).__name__}: {exc}"}
            break
    try:
        if not callgrind:
            raise NotImplementedError("callgrind counts not requested")
        wpi_instr = wpilib_callgrind_instructions()
    except _MISSING + (RuntimeError, subprocess.TimeoutExpired) as exc:
        wpi_instr = None
        out["wpilib_instructions_per_update"] = {"unavailable": f"{type(exc).__name__}: {exc}"}
    else:
        out["wpilib_instructions_per_update"] = wpi_instr
        rows.append({"what": "WPILib C++ Odometry::Update: x86-64 instructions / update", "value": wpi_instr,
                     "unit": "instr", "kind": "count (callgrind), ratio 1.00",
                     "includes": "C++ only (kinematics solve + twist exp), robotpy-wpimath wheel build"})
    out["instructions_per_update"] = instr
    if "unavailable" not in instr:
        for m, v in instr.items():
            ratio = f", ratio {v / wpi_instr:.2f} vs WPILib" if wpi_instr else ""
            rows.append({"what": f"mecanav {m}: x86-64 instructions / update", "value": v, "unit": "instr",
                         "kind": f"count (callgrind){ratio}", "includes": "mn_odom_update + callees, C only, -O2"})
    cyc = cycles_from_json()
    if cyc is not None:
        out["avr_cycles"] = cyc
        flat = _flatten(cyc)
        for k, v in flat.items():
            if not isinstance(v, (int, float)) or isinstance(v, bool):
                continue
            if k.startswith(("conditions.", "goals.")) or "_max" in k or k.endswith("_per_s"):
                continue
            unit = "%" if k.endswith("_pct") else ("" if "overruns" in k else "cycles")
            rows.append({"what": f"AVR {k}", "value": v, "unit": unit, "kind": "count (simavr)" if unit == "cycles" else "simavr",
                         "includes": "build/cycles.json (make cycles), 16 MHz"})
    else:
        out["avr_cycles"] = {"unavailable": "build/cycles.json not present (make cycles)"}
    return out


def _flatten(d: Mapping, prefix: str = "") -> dict:
    out: dict = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, Mapping):
            out.update(_flatten(v, key + "."))
        else:
            out[key] = v
    return out


def sim_bench() -> dict:
    """Plant substeps per second (C bench), SIL and PIL real-time factors (same invocation)."""
    out: dict = {"rows": []}
    rows = out["rows"]
    cp = area_json("bench_plant.json", "plant", ["--json"])
    out["c_bench_plant"] = cp
    rates = cp.get("plant_substeps_per_s", {})
    out["plant_substeps_per_s"] = rates
    base = cp.get("baseline_substeps_per_s")
    for k, v in rates.items():
        rows.append({"what": f"plant substeps/s: {k} (bench_plant, C)", "value": v, "unit": "1/s",
                     "kind": "timing" + (f", {v / base:.3f} x the rigid-body-only loop" if base else ""),
                     "notes": "goal >= 1,000,000; baseline = same run"})
    if base:
        rows.append({"what": "baseline: rigid-body-only loop (bench_plant)", "value": base, "unit": "1/s",
                     "kind": "timing (baseline)", "notes": "same invocation"})
    if not rates:
        out["plant_note"] = cp.get("unavailable", "bench_plant wrote no plant_substeps_per_s")
    sj = ROOT / "build" / "bench-sil.json"
    if sj.exists():
        try:
            d = json.loads(sj.read_text())
        except ValueError:
            d = None
        if d and "sil_rtf" in d:
            out["sil_area_bench"] = d
            rows.append({"what": f"SIL real-time factor, {d.get('scenario')} (bench/sil_rtf.py, wall)", "value": d["sil_rtf"],
                         "unit": "x", "kind": f"timing, {d.get('ratio_sil_vs_plant', float('nan')):.2f} x plant alone",
                         "notes": f"goal >= 200x; CPU-time RTF {d.get('sil_rtf_cpu', float('nan')):.0f}x"})
            rows.append({"what": "baseline: plant alone, same substep and simulated time", "value": d.get("plant_alone_rtf"),
                         "unit": "x", "kind": "timing (baseline)", "notes": "same invocation (bench-sil)"})
    try:
        from . import sil

        rtf = {}
        for mode in ("nested", "nested-slip"):
            best = None
            for _ in range(3):
                r = sil.run(None, mode=mode, seed=1)
                best = r if best is None or r.metrics["sim_realtime_factor"] > best.metrics["sim_realtime_factor"] else best
            rtf[mode] = {"rtf": best.metrics["sim_realtime_factor"], "sim_s": best.metrics["duration_s"],
                         "wall_s": best.wall_time_s}
            pa = (out.get("sil_area_bench") or {}).get("plant_alone_rtf")
            rows.append({"what": f"SIL RTF via mecanav.sil.run, default scenario, {mode}", "value": rtf[mode]["rtf"],
                         "unit": "x", "kind": "timing (best of 3)" + (f", {rtf[mode]['rtf'] / pa:.2f} x plant alone" if pa else ""),
                         "notes": f"{rtf[mode]['sim_s']:.1f} s simulated; incl. Python chunking"})
        out["sil"] = rtf
    except _MISSING as exc:
        out["sil"] = {"unavailable": f"{type(exc).__name__}: {exc}"}
    out["pil"] = pil_rtf(out.get("sil", {}))
    if "unavailable" in out["pil"]:
        why = " ".join(str(out["pil"]["unavailable"]).split())
        rows.append({"what": "PIL real-time factor", "value": None, "unit": "x", "kind": "not measured",
                     "notes": (why[:160] + " ...") if len(why) > 160 else why})
    if "rtf" in out["pil"]:
        rows.append({"what": "PIL real-time factor (simavr: 1 x ATmega2560 + 2 x ATmega32)", "value": out["pil"]["rtf"],
                     "unit": "x", "kind": "timing", "notes": out["pil"].get("notes", "")})
    return out


def pil_rtf(sil_res: dict, scenario: str = "straight", timeout_s: float = 240) -> dict:
    """Run ``mecanav pil`` on a shipped scenario and read its real-time factor; with the SIL's
    RTF of the same invocation as the baseline when present."""
    import shutil
    import tempfile

    exe = str(Path(sys.executable).with_name("mecanav"))
    if not Path(exe).exists():
        exe = shutil.which("mecanav") or exe
    import importlib.util

    if importlib.util.find_spec("mecanav.commands.pil") is None:
        return {"unavailable": "mecanav pil not present"}
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        scen_path = ROOT / "scenarios" / f"{scenario}.toml"
        p = subprocess.run([exe, "pil", str(scen_path), "--out", str(Path(d) / "run"), "--no-plots", "--no-mcap"],
                           capture_output=True, text=True, timeout=timeout_s)
        wall = time.perf_counter() - t0
        if p.returncode != 0:
            return {"unavailable": f"mecanav pil exited {p.returncode}: {p.stderr.strip()[-300:]}"}
        try:
            m = json.loads((Path(d) / "run" / "metrics.json").read_text())
        except (OSError, ValueError) as exc:
            return {"unavailable": f"no metrics.json from mecanav pil ({exc})"}
    out = {"rtf": m.get("sim_realtime_factor"), "scenario": scenario, "wall_s": wall,
           "sim_s": m.get("duration_s"), "metrics": {k: v for k, v in m.items() if not isinstance(v, dict)}}
    base = sil_res.get("nested", {}).get("rtf") if isinstance(sil_res, dict) else None
    if base and out["rtf"]:
        out["notes"] = f"{scenario}; SIL/PIL speed ratio {base / out['rtf']:.0f} (same invocation)"
    return out
