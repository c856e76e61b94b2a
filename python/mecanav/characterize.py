"""Drive characterization: the test routines, the fit from their logs, a robot file from the fit.

The routines (:func:`routine`) are routes the position controller drives, the same in the SIL,
the PIL and on a real robot over the host link: per axis (forward, strafe, turn) a quasi-static
ramp (a slow, constant acceleration up to the ramp's peak speed and back, out and back again)
and a step (a high acceleration, then a cruise). Each ends with 3 s at rest (the gyro bias).

The fit (:func:`fit`) works on logs (:class:`mecanav.characterize_log.RobotLog`), from any of
those sources or a real robot's CSV:

- wheel signs: the wheel speeds of a mecanum X layout lie in the 3-dimensional space of the
  inverse kinematics; a wheel whose encoder counts the wrong way puts them far outside it
  (flipping that wheel's counts brings them back), a wheel whose motor is wired backwards turns
  against its command. Either is named, never fitted around.
- per axis, kS (V), kV (V per m/s, or per rad/s for turn) and kA (V per m/s^2 or rad/s^2): least
  squares of the mean axis voltage on sign(speed), speed and acceleration, the speeds from the
  encoders with the nominal radius (SysId's model; the ramp's samples and the step's that speed
  up, together).
- wheel-radius scale and lateral scale: ground-truth distance over encoder distance (a
  motion-capture track or the logged true pose), forward and strafe.
- the paper's R: the core's calibration (:mod:`mecanav.calibration`) of the wheels' rotation
  against the bias-corrected gyro on the turn logs, divided by the radius scale.
- gyro bias: mean of the gyro less the wheels' turn rate where the wheels are nearly still; gyro
  scale: the gyro's integrated turn over the ground truth's, on the turn logs.
- motor resistance and back-EMF constant per wheel where currents are logged: V = R_total i + ke w.

Every value has a 95 % confidence interval and a verdict (``ok``, or why the data cannot
support it). Method and the truth it is checked against: docs/characterize.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from .characterize_log import RobotLog
from .errors import InputError
from .result import WHEELS

AXES = ("forward", "strafe", "turn")
#: wheel sign pattern of each axis (FL, FR, RL, RR) for the X layout
AXIS_SIGNS = {"forward": (1, 1, 1, 1), "strafe": (-1, 1, 1, -1), "turn": (-1, 1, -1, 1)}
#: speed window of the kS/kV fit: fraction of the routine's peak speed
WINDOW = (0.15, 0.95)
#: speed derivative: central difference over +-SPAN samples
SPAN = 3
#: fewest samples of an axis the fit accepts
MIN_SAMPLES = 200
#: fit on samples that speed up (away from rest) only
ACCELERATING_ONLY = True
#: accelerations below this (m/s^2) count as the quasi-static ramp
SLOW_ACCEL = 0.15


# ---- routines --------------------------------------------------------------------------------

@dataclass(frozen=True)
class Test:
    name: str
    axis: str
    kind: str  # "quasistatic" or "step"
    scenario: dict


def routine(robot: "str | dict" = "reference", *, distance_m: float = 3.0, turn_rad: float = 3.0,
            ramp_mps2: float = 0.05, step_mps2: float = 1.5, step_mps: float = 0.6, spread_scale: float = 1.0) -> list[Test]:
    """The characterization routine as scenarios (SIL and PIL take them as they are)."""
    nom = nominal(robot)
    L = nom.lx_m + nom.ly_m  # turn rates as wheel-speed equivalents
    out = []
    for axis in AXES:
        if axis == "turn":
            goal = [0.0, 0.0, turn_rad]
        else:
            goal = [distance_m, 0.0, 0.0] if axis == "forward" else [0.0, distance_m, 0.0]
        for kind in ("quasistatic", "step"):
            a = ramp_mps2 if kind == "quasistatic" else step_mps2
            v = 2.0 if kind == "quasistatic" else step_mps
            d = turn_rad * L if axis == "turn" else distance_m
            t_leg = 2 * math.sqrt(d / a) + 2 if kind == "quasistatic" else d / v + v / a + 2
            if axis == "turn":
                t_leg *= 2
            sc = {"name": f"characterize-{axis}-{kind}", "description": f"{kind} {axis} test",
                  "duration_s": round(2 * t_leg + 5.0, 1), "settle_s": 3.0, "robot": robot,
                  "route": {"waypoints": [goal, [0.0, 0.0, 0.0]] if axis != "turn" else
                            [goal, [0.0, 0.0, 0.0], [0.0, 0.0, -turn_rad], [0.0, 0.0, 0.0]]},
                  "speeds": {"v_max_mps": v, "a_max_mps2": a, "omega_max_radps": min(3.0, v / L),
                             "alpha_max_radps2": a / L},
                  "sensors": {"spread_scale": spread_scale},
                  "controller": {"mode": "nested"}}
            out.append(Test(f"{axis}-{kind}", axis, kind, sc))
    return out


def _run_test(job) -> tuple:
    """One test of the routine (a worker's job): (name, log columns)."""
    test, seed, where = job
    if where == "sil":
        from . import sil

        r = sil.run(test.scenario, seed=seed)
    else:
        from . import pil

        r = pil.run(test.scenario, seed=seed)
    return test.name, r.log


def run_routine(tests: Sequence[Test], seed: int, where: str = "sil", progress=None, jobs: int = 1) -> dict[str, RobotLog]:
    """Run every test in the SIL or the PIL (``jobs`` at a time, in worker processes);
    ``{test name: RobotLog}``. ``progress(done, total)`` after each test."""
    from .characterize_log import from_run_log
    from .workers import process_map

    if where not in ("sil", "pil"):
        raise InputError("where", where, "sil or pil")
    if not (isinstance(jobs, int) and jobs >= 1):
        raise InputError("jobs", jobs, "an integer >= 1")
    done = [0]

    def on_done(_):
        done[0] += 1
        if progress is not None:
            progress(done[0], len(tests))

    results = process_map(_run_test, [(t, seed, where) for t in tests], jobs, on_done=on_done)
    out = {}
    for t, (name, log) in zip(tests, results):
        lg = from_run_log(log, source=f"{where}:{t.name}:seed{seed}")
        lg.report["axis"] = t.axis
        lg.report["kind"] = t.kind
        out[name] = lg
    return out


# ---- geometry --------------------------------------------------------------------------------

@dataclass(frozen=True)
class Nominal:
    """What the fit assumes about the robot (a robot file's nominal values)."""

    lx_m: float
    ly_m: float
    radius_m: float
    counts_per_wheel_rad: float
    gear_ratio: float
    battery_v: float
    switch_resistance_ohm: float
    roller_angles_rad: tuple

    @property
    def paper_r_m(self) -> float:
        return (self.lx_m + self.ly_m) / math.sqrt(2)

    def inverse(self) -> np.ndarray:
        """Wheel rad/s per (vx m/s, vy m/s, omega rad/s) (4, 3): r ax w = ax hx + ay hy."""
        sx, sy = (1, 1, -1, -1), (1, -1, 1, -1)
        rows = []
        for i in range(4):
            a = self.roller_angles_rad[i]
            ax, ay = math.cos(a), math.sin(a)
            x, y = sx[i] * self.lx_m, sy[i] * self.ly_m
            rows.append([ax, ay, -ax * y + ay * x])
            rows[-1] = [c / (self.radius_m * ax) for c in rows[-1]]
        return np.array(rows)


def nominal(robot: "str | dict" = "reference") -> Nominal:
    from . import robot as _robot

    p = _robot.load_robot(robot)
    g = float(p.gear_ratio)
    return Nominal(lx_m=float(p.lx_m), ly_m=float(p.ly_m), radius_m=float(p.wheel_radius_m),
                   counts_per_wheel_rad=4.0 * int(p.encoder_cpr) * g / (2 * math.pi), gear_ratio=g,
                   battery_v=float(p.driver_supply_v), switch_resistance_ohm=float(p.driver_switch_resistance_ohm),
                   roller_angles_rad=tuple(float(a) for a in p.roller_angle_rad))


# ---- pieces of the fit -----------------------------------------------------------------------

def wheel_speeds(lg: RobotLog, nom: Nominal, span: int = SPAN):
    """(t (M,), wheel speeds (M, 4) rad/s, row index (M,)): central differences over +-span rows."""
    t, c = lg.t_s, lg.counts.astype(float)
    if len(t) <= 2 * span:
        return t[:0], np.zeros((0, 4)), np.zeros(0, dtype=int)
    dt = t[2 * span:] - t[:-2 * span]
    w = (c[2 * span:] - c[:-2 * span]) / dt[:, None] / nom.counts_per_wheel_rad
    idx = np.arange(span, len(t) - span)
    return t[idx], w, idx


def check_signs(logs: Sequence[RobotLog], nom: Nominal) -> dict:
    """Encoder and motor direction of each wheel. Encoders: the wheel speeds' share outside the
    inverse kinematics' column space (``null_share``), as logged and with each wheel's counts
    flipped; the smallest names the wheel (or none). Motors: the sign of the correlation of each
    wheel's command with its (sign-corrected) speed."""
    M = nom.inverse()
    _, _, vt = np.linalg.svd(M.T)
    null = vt[-1]
    W = np.concatenate([wheel_speeds(lg, nom)[1] for lg in logs]) if logs else np.zeros((0, 4))
    moving = np.linalg.norm(W, axis=1) > 0.5
    W = W[moving]
    if len(W) < 10:
        return {"verdict": "no motion in the logs: wheel directions cannot be checked", "encoder_swapped": [],
                "motor_swapped": []}

    def share(Wx):
        return float(np.sqrt(np.mean((Wx @ null) ** 2) / np.mean(np.sum(Wx ** 2, axis=1))))

    shares = {"none": share(W)}
    for i, w in enumerate(WHEELS):
        f = W.copy()
        f[:, i] *= -1
        shares[w] = share(f)
    best = min(shares, key=shares.get)
    enc = [] if best == "none" or shares[best] > 0.5 * shares["none"] else [best]
    sign = np.ones(4)
    for w in enc:
        sign[WHEELS.index(w)] = -1
    mot = []
    corr = {}
    V = [lg.voltages(nom.battery_v) for lg in logs]
    if all(v is not None for v in V):
        Vs = np.concatenate([v[wheel_speeds(lg, nom)[2]] for v, lg in zip(V, logs)])[moving]
        for i, w in enumerate(WHEELS):
            c = float(np.mean(Vs[:, i] * W[:, i] * sign[i]))
            corr[w] = c
            if c < 0:
                mot.append(w)
    names = [f"encoder {w} counts backwards" for w in enc] + [f"motor {w} turns against its command" for w in mot]
    return {"verdict": "ok" if not names else "; ".join(names), "encoder_swapped": enc, "motor_swapped": mot,
            "null_share": shares, "command_speed_product": corr}


def _ols(X: np.ndarray, y: np.ndarray):
    """Least squares with 95 % intervals, the residuals' lag-1 correlation widening them."""
    coef, *_ = np.linalg.lstsq(X, y, rcond=None)
    res = y - X @ coef
    n, k = X.shape
    s2 = float(res @ res) / max(1, n - k)
    rho = float(np.corrcoef(res[:-1], res[1:])[0, 1]) if n > 3 and np.std(res) > 0 else 0.0
    infl = (1 + max(rho, 0.0)) / (1 - min(max(rho, 0.0), 0.99))
    cov = s2 * np.linalg.inv(X.T @ X) * infl
    return coef, 1.96 * np.sqrt(np.diag(cov)), float(math.sqrt(s2))


def _value(v: float, ci: float, unit: str, verdict: str = "ok") -> dict:
    return {"value": float(v), "ci95": float(ci), "unit": unit, "verdict": verdict}


def axis_samples(lg: RobotLog, nom: Nominal, axis: str, signs=None):
    """(axis speed, axis acceleration, mean axis voltage) of a log's samples; speeds from the
    encoders with the nominal radius (m/s; rad/s for turn)."""
    t, W, idx = wheel_speeds(lg, nom)
    V = lg.voltages(nom.battery_v)
    if V is None or len(t) == 0:
        return None
    s = np.array(AXIS_SIGNS[axis], dtype=float)
    if signs is not None:
        W = W * signs["enc"]
        V = V * signs["mot"]
    L = nom.lx_m + nom.ly_m
    sp = nom.radius_m * (W @ s) / 4
    if axis == "turn":
        sp = sp / L
    acc = np.gradient(sp, t)
    # smooth the acceleration as the speed was (the same span)
    k = np.ones(2 * SPAN + 1) / (2 * SPAN + 1)
    acc = np.convolve(acc, k, mode="same")
    vol = V[idx] @ s / 4
    return sp, acc, vol


def fit_axis(logs: Sequence[RobotLog], nom: Nominal, axis: str, signs=None) -> dict:
    unit_v = "V/(rad/s)" if axis == "turn" else "V/(m/s)"
    unit_a = "V/(rad/s^2)" if axis == "turn" else "V/(m/s^2)"
    parts = [axis_samples(lg, nom, axis, signs) for lg in logs]
    parts = [p for p in parts if p is not None]
    if not parts:
        return {"verdict": f"no {axis} log with motor commands (duty or voltage columns)"}
    sp = np.concatenate([p[0] for p in parts])
    acc = np.concatenate([p[1] for p in parts])
    vol = np.concatenate([p[2] for p in parts])
    peak = float(np.max(np.abs(sp))) if len(sp) else 0.0
    m = (np.abs(sp) > WINDOW[0] * peak) & (np.abs(sp) < WINDOW[1] * peak)
    if ACCELERATING_ONLY:
        # while a wheel brakes the gear's loss acts the other way: of the fast changes keep the
        # ones that speed up; the slow ramp's both halves (their kA terms cancel)
        m &= (acc * np.sign(sp) > 0) | (np.abs(acc) < SLOW_ACCEL * (1 if axis != "turn" else 1 / (nom.lx_m + nom.ly_m)))
    n = int(np.count_nonzero(m))
    if n < MIN_SAMPLES or peak <= 0:
        why = f"{n} samples in motion on the {axis} axis, the fit needs at least {MIN_SAMPLES}: the log is too short"
        return {"verdict": why, "samples": n}
    X = np.stack([np.sign(sp[m]), sp[m], acc[m]], axis=1)
    coef, ci, rms = _ols(X, vol[m])
    spread = float(np.std(np.abs(sp[m])))
    out = {"samples": n, "peak_speed": peak, "rms_residual_v": rms}
    out["kS"] = _value(coef[0], ci[0], "V")
    out["kV"] = _value(coef[1], ci[1], unit_v)
    out["kA"] = _value(coef[2], ci[2], unit_a)
    if np.std(acc[m]) < 1e-3:
        out["kA"]["verdict"] = "no acceleration in the data (add the step test)"
    if spread < 0.1 * peak:
        out["kV"]["verdict"] = out["kS"]["verdict"] = "the speeds cover too narrow a range to separate kS and kV"
    for k in ("kS", "kV", "kA"):
        if out[k]["verdict"] == "ok" and abs(out[k]["ci95"]) > 0.1 * abs(out[k]["value"]):
            out[k]["verdict"] = f"uncertain: the 95 % interval is {100 * out[k]['ci95'] / abs(out[k]['value']):.0f} % of the value"
    out["verdict"] = "ok"
    return out


def fit_scale(logs: Sequence[RobotLog], nom: Nominal, axis: str, signs=None) -> dict:
    """Ground-truth distance over encoder distance on forward or strafe logs, per leg."""
    ratios = []
    for lg in logs:
        if lg.truth is None:
            continue
        c = lg.counts.astype(float) * (signs["enc"] if signs is not None else 1.0)
        W = np.diff(c, axis=0) / nom.counts_per_wheel_rad  # wheel rad per row
        est = np.linalg.pinv(nom.inverse()) @ W.T  # chassis displacement in the robot frame
        k = 0 if axis == "forward" else 1
        d_enc = np.abs(est[k])
        dx, dy = np.diff(lg.truth[:, 0]), np.diff(lg.truth[:, 1])
        d_true = np.hypot(dx, dy)
        # legs: out and back, split where the encoder motion changes sign
        s = np.sign(est[k])
        cut = np.nonzero((s[1:] * s[:-1]) < 0)[0]
        bounds = [0, *(cut + 1), len(s)]
        for a, b in zip(bounds[:-1], bounds[1:]):
            if np.sum(d_enc[a:b]) > 0.2:
                ratios.append(float(np.sum(d_true[a:b]) / np.sum(d_enc[a:b])))
    if not ratios:
        return {"verdict": f"no {axis} log with ground truth (x_true, y_true) or an end pose: no scale"}
    r = np.array(ratios)
    ci = 1.96 * float(np.std(r, ddof=1)) / math.sqrt(len(r)) if len(r) > 1 else float("nan")
    v = _value(float(np.mean(r)), ci, "1")
    v["legs"] = len(r)
    if len(r) < 2:
        v["verdict"] = "one leg only: no interval"
    return v


def rest_mask(lg: RobotLog, min_s: float = 0.3) -> np.ndarray:
    """Rows where no encoder count changed for at least ``min_s`` around them."""
    c = lg.counts
    still = np.concatenate([[True], np.all(np.diff(c, axis=0) == 0, axis=1)])
    out = np.zeros(len(c), dtype=bool)
    k = 0
    while k < len(c):
        if still[k]:
            j = k
            while j < len(c) and still[j]:
                j += 1
            if lg.t_s[j - 1] - lg.t_s[k] >= min_s:
                out[k:j] = True
            k = j
        else:
            k += 1
    return out


def fit_gyro_bias(logs: Sequence[RobotLog], nom: Nominal) -> dict:
    """Mean of (gyro - the wheels' turn rate) where the robot is nearly at rest (every wheel
    below 0.2 rad/s, or no count for 0.3 s): the bias, the residual motion taken out."""
    vals = []
    est = np.linalg.pinv(nom.inverse())
    for lg in logs:
        t, W, idx = wheel_speeds(lg, nom)
        m = (np.max(np.abs(W), axis=1) < 0.2) if len(W) else np.zeros(0, dtype=bool)
        if np.any(m):
            vals.append(lg.gyro_radps[idx][m] - (est @ W[m].T)[2])
        r = rest_mask(lg)
        r[idx[m]] = False
        if np.any(r):
            vals.append(lg.gyro_radps[r])
    if not vals or sum(len(v) for v in vals) < 50:
        return {"verdict": "no rest period in the logs (wheels below 0.2 rad/s): no gyro bias"}
    g = np.concatenate(vals)
    v = _value(float(np.mean(g)), 1.96 * float(np.std(g)) / math.sqrt(len(g)), "rad/s")
    v["samples"] = int(len(g))
    return v


def fit_turn(logs: Sequence[RobotLog], nom: Nominal, bias_radps: float, radius_scale: float | None, signs=None) -> dict:
    """The paper's R (calibration.c's fit of the wheels' rotation on the gyro's), and the gyro scale."""
    from .calibration import fit_r

    om_w, om_g = [], []
    est = np.linalg.pinv(nom.inverse())
    for lg in logs:
        t, W, idx = wheel_speeds(lg, nom)
        if signs is not None:
            W = W * signs["enc"]
        w = (est @ W.T)[2]
        g = lg.gyro_radps[idx] - bias_radps
        m = np.abs(g) > 0.2
        om_w.append(w[m])
        om_g.append(g[m])
    if not om_w or sum(len(a) for a in om_w) < MIN_SAMPLES:
        return {"verdict": "too few turning samples (|gyro| > 0.2 rad/s) to fit R"}
    y, g = np.concatenate(om_w), np.concatenate(om_g)
    res = fit_r(nom.paper_r_m, y, g)
    scale = radius_scale if radius_scale is not None else 1.0
    r = res.r_m / scale
    # interval: the residual's spread over the samples, correlated over the speed window
    ci = 1.96 * res.rms_residual_radps / math.sqrt(float(np.sum(g * g))) * nom.paper_r_m * math.sqrt(2 * SPAN + 1)
    out = {"paper_r_m": _value(r, ci, "m"), "samples": int(len(y))}
    if radius_scale is None:
        out["paper_r_m"]["verdict"] = "no radius scale (no ground truth): R includes the wheel-radius error"
    return out


def fit_gyro_scale(logs: Sequence[RobotLog], bias_radps: float) -> dict:
    """The gyro's integrated (bias-corrected) turn over the ground truth's, per turn log."""
    ratios = []
    for lg in logs:
        if lg.truth is None:
            continue
        th = np.unwrap(lg.truth[:, 2])
        g = lg.gyro_radps - bias_radps
        dt = np.diff(lg.t_s)
        turned = float(np.sum(np.abs(np.diff(th))))
        if turned > 1.0:
            ratios.append(float(np.sum(np.abs(0.5 * (g[1:] + g[:-1]) * dt))) / turned)
    if not ratios:
        return {"verdict": "no turn log with ground truth heading: no gyro scale"}
    r = np.array(ratios)
    ci = 1.96 * float(np.std(r, ddof=1)) / math.sqrt(len(r)) if len(r) > 1 else float("nan")
    v = _value(float(np.mean(r)), ci, "1", "ok" if len(r) > 1 else "one log only: no interval")
    v["logs"] = len(r)
    return v


def fit_motor(logs: Sequence[RobotLog], nom: Nominal, signs=None) -> dict:
    """Per wheel, V = R_total i + ke w_motor on moving samples where the current is logged."""
    parts = []
    for lg in logs:
        V = lg.voltages(nom.battery_v)
        if lg.current_a is None or V is None:
            continue
        t, W, idx = wheel_speeds(lg, nom)
        if signs is not None:
            W = W * signs["enc"]
            V = V * signs["mot"]
        parts.append((V[idx], lg.current_a[idx] * (signs["mot"] if signs is not None else 1.0), W))
    if not parts:
        return {"verdict": "no currents logged: the motor resistance cannot be fitted"}
    V = np.concatenate([p[0] for p in parts])
    I = np.concatenate([p[1] for p in parts])
    W = np.concatenate([p[2] for p in parts])
    out = {}
    for i, w in enumerate(WHEELS):
        m = np.abs(W[:, i]) > 0.5
        if np.count_nonzero(m) < MIN_SAMPLES:
            out[w] = {"verdict": "too few moving samples"}
            continue
        X = np.stack([I[m, i], W[m, i] * nom.gear_ratio], axis=1)
        coef, ci, rms = _ols(X, V[m, i])
        out[w] = {"resistance_ohm": _value(coef[0] - 2 * nom.switch_resistance_ohm, ci[0], "ohm"),
                  "ke_vs_per_rad": _value(coef[1], ci[1], "V s/rad"), "rms_residual_v": rms,
                  "note": "motor resistance = fitted total minus the driver's two switches (robot file)"}
        r = out[w]["resistance_ohm"]
        if not r["value"] > 0:
            r["verdict"] = "not supported: the fitted total is below the driver's switches"
        elif r["ci95"] > 0.1 * r["value"]:
            r["verdict"] = f"uncertain: the 95 % interval is {100 * r['ci95'] / r['value']:.0f} % of the value"
    return out


def fit(logs: "Sequence[RobotLog] | dict[str, RobotLog]", robot: "str | dict" = "reference") -> dict:
    """Fit everything the logs support (see the module docstring). Logs carry their axis in
    ``report["axis"]`` (set by :func:`run_routine`), else it is found from the motion."""
    from .errors import MecanavError

    if isinstance(logs, dict):
        logs = list(logs.values())
    nom = nominal(robot)
    by_axis: dict[str, list[RobotLog]] = {a: [] for a in AXES}
    for lg in logs:
        ax = lg.report.get("axis") or _dominant_axis(lg, nom)
        if ax in by_axis:
            by_axis[ax].append(lg)
    signs = check_signs(logs, nom)
    out: dict[str, Any] = {"robot": robot if isinstance(robot, str) else "inline", "logs": [lg.source for lg in logs],
                           "wheel_directions": signs}
    if signs["encoder_swapped"] or signs["motor_swapped"]:
        out["verdict"] = ("wiring: " + signs["verdict"] + ". Fix the wiring (or the wheel's sign in the "
                          "firmware) and log again: a mis-wired wheel is not fitted around")
        return out
    bias = fit_gyro_bias(logs, nom)
    out["gyro_bias"] = bias
    for a in AXES:
        out[a] = fit_axis(by_axis[a], nom, a) if by_axis[a] else {"verdict": f"no {a} logs"}
    out["radius_scale"] = fit_scale(by_axis["forward"], nom, "forward")
    out["lateral_scale"] = fit_scale(by_axis["strafe"], nom, "strafe")
    rs = out["radius_scale"].get("value")
    if by_axis["turn"]:
        out["turn_calibration"] = fit_turn(by_axis["turn"], nom, bias.get("value", 0.0), rs)
        out["gyro_scale"] = fit_gyro_scale(by_axis["turn"], bias.get("value", 0.0))
    out["motor"] = fit_motor(logs, nom)
    _check_motor(out, nom)
    if not any(isinstance(out[a], dict) and out[a].get("verdict") == "ok" for a in AXES):
        raise MecanavError("the logs support no fit: " + "; ".join(f"{a}: {out[a].get('verdict')}" for a in AXES))
    out["verdict"] = "ok"
    return out


def _check_motor(out: dict, nom: Nominal, tol: float = 0.03) -> None:
    """The back-EMF constant from the currents must agree with the forward kV (kV ~ G ke / r,
    the viscous share is ~0.3 %): where not, the voltages and currents were not logged at the
    same instant and the resistance is not supported."""
    fw = out.get("forward", {}).get("kV", {})
    if fw.get("verdict") != "ok":
        return
    ke_kv = fw["value"] * nom.radius_m * out.get("radius_scale", {}).get("value", 1.0) / nom.gear_ratio
    for w in WHEELS:
        m = out["motor"].get(w)
        if isinstance(m, dict) and "ke_vs_per_rad" in m and abs(m["ke_vs_per_rad"]["value"] / ke_kv - 1) > tol:
            why = (f"inconsistent: ke {m['ke_vs_per_rad']['value']:.5g} from the currents, {ke_kv:.5g} from kV; "
                   "voltage and current not logged at the same instant")
            m["resistance_ohm"]["verdict"] = m["ke_vs_per_rad"]["verdict"] = why


def _dominant_axis(lg: RobotLog, nom: Nominal) -> str | None:
    t, W, _ = wheel_speeds(lg, nom)
    if len(W) == 0:
        return None
    est = np.linalg.pinv(nom.inverse()) @ W.T
    L = nom.lx_m + nom.ly_m
    mag = [float(np.sum(np.abs(est[0]))), float(np.sum(np.abs(est[1]))), float(np.sum(np.abs(est[2]))) * L]
    return AXES[int(np.argmax(mag))] if max(mag) > 0 else None


# ---- robot file from the fit -------------------------------------------------------------------

def robot_from_fit(res: dict, robot: "str | dict" = "reference") -> dict:
    """Sections of a robot TOML: the base robot's values with the fitted ones in their place,
    and a ``[characterized]``-style comment block returned separately (see :func:`robot_toml_text`)."""
    from . import robot as _robot

    base = _robot.params_to_dict(_robot.load_robot(robot))
    nom = nominal(robot)
    changed = {}
    rs = res.get("radius_scale", {})
    if rs.get("verdict") == "ok":
        base["robot"]["wheel_radius_m"] = nom.radius_m * rs["value"]
        changed["robot.wheel_radius_m"] = "wheel-radius scale x the base robot's radius"
    mot = res.get("motor", {})
    def ok(w, k):
        return isinstance(mot.get(w), dict) and mot[w].get(k, {}).get("verdict") == "ok"
    rvals = [mot[w]["resistance_ohm"]["value"] for w in WHEELS if ok(w, "resistance_ohm")]
    kes = [mot[w]["ke_vs_per_rad"]["value"] for w in WHEELS if ok(w, "ke_vs_per_rad")]
    if len(rvals) == 4:
        base["motor"]["resistance_ohm"] = float(np.mean(rvals))
        changed["motor.resistance_ohm"] = "mean of the four fitted motor resistances"
    ke = None
    fw = res.get("forward", {})
    if fw.get("kV", {}).get("verdict") == "ok":
        scale = rs["value"] if rs.get("verdict") == "ok" else 1.0
        ke = fw["kV"]["value"] * nom.radius_m * scale / nom.gear_ratio
    elif len(kes) == 4:
        ke = float(np.mean(kes))
    if ke is not None and ke > 0:
        base["motor"]["kv_rpm_per_v"] = 60.0 / (2 * math.pi) / ke
        changed["motor.kv_rpm_per_v"] = "from the forward kV (G ke / r; else the currents' back-EMF constant)"
    # one unit measured: no spread left to draw (the plant simulates this robot)
    base["spread"] = {"wheel_radius": 0.0, "motor_constants": 0.0, "friction": 0.0}
    changed["spread.*"] = "0: the file describes the characterized unit"
    return {"sections": base, "changed": changed}


def robot_toml_text(res: dict, robot: "str | dict" = "reference") -> str:
    from .outputs import toml_text

    rf = robot_from_fit(res, robot)
    head = ["# robot file written by `mecanav characterize` from the fit (fit.json next to it).",
            "# Values taken from the fit:"]
    head += [f"#   {k}: {v}" for k, v in rf["changed"].items()]
    head.append("# Every other key keeps the base robot's value.")
    return "\n".join(head) + "\n\n" + toml_text(rf["sections"])
