"""Synthetic single-wheel slips for measuring slip identifiers (test fixture, not product code).

The model (docs/derivations/slip.md, "Synthetic single slips"):
- true chassis twist v (robot frame) and a commanded chassis acceleration a; the RPM-loop
  setpoints lead the true motion by a lag tau: setpoint = J (v + a tau) (consistent speeds, as
  the position loop's inverse kinematics produce);
- the wheel torque each wheel is asked for has the direction of J a (what accelerating the
  chassis needs from each wheel); the slipping wheel k is one that is asked for torque;
- physics of the slip: the wheel spins away from the ground in the direction of its torque
  (faster under acceleration, slower under braking; a braking wheel at most locks);
- motor command = back-EMF duty of the measured speed + R I / V, with the gripping wheels' current
  proportional to their torque demand (the largest near the driver's current limit) and the
  slipping wheel's current 1-1.5x its demand (the RPM loop keeps pushing a wheel that broke
  traction: its error and integral grow; the current is the loop's output, not the friction);
  duty noise;
- measurement: counts of an x4 512-line encoder on a 15:1 gearhead over dt (quantisation), gyro
  with white noise.
All kinematics go through the C core (mecanav.kinematics); nothing here decides which wheel.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from mecanav.kinematics import Kinematics
from mecanav.odometry import MODES, Odometry

LX, LY, RADIUS = 0.22, 0.25, 0.0762
W_FREE = 7580 * 2 * math.pi / 60 / 15  # wheel rad/s at duty 1, no load
RI_OVER_V = 0.9 * 6.0 / 24.0  # duty needed to push the driver's peak current through ~0.9 ohm
RAD_PER_COUNT = 2 * math.pi / (512 * 4 * 15)
DT = 0.01
GYRO_NOISE = 0.005  # rad/s per sample
DUTY_NOISE = 0.01


@dataclass
class Sample:
    wheel: int            # the slipping wheel
    slip_radps: float     # measured minus ground speed of that wheel
    chassis: np.ndarray   # true twist
    counts: np.ndarray    # count deltas over DT
    gyro: float
    setpoint: np.ndarray
    motor_cmd: np.ndarray
    braking: bool


def make_sample(rng: np.random.Generator, kin: Kinematics, wheel: int, slip_model: str = "loop") -> Sample:
    """slip_model "loop": the RPM loop drives the free-spinning wheel towards its setpoint, so the
    slip is a fraction lambda ~ U(0.3, 1.1) of the setpoint's lead over the ground speed;
    "free": the slip magnitude is drawn independently of the setpoints, U(1.5, 15) rad/s."""
    while True:
        v = np.array([rng.uniform(-2, 2), rng.uniform(-2, 2), rng.uniform(-2, 2)])
        wg = kin.inverse(v)
        peak = np.max(np.abs(wg))
        if peak > 0.85 * W_FREE:
            v *= 0.85 * W_FREE / peak
            wg = kin.inverse(v)
        a = np.array([rng.uniform(-6, 6), rng.uniform(-6, 6), rng.uniform(-12, 12)])
        demand = kin.inverse(a)  # wheel angular acceleration each wheel is asked for
        if abs(demand[wheel]) < 0.25 * np.max(np.abs(demand)):
            continue  # a wheel that is not asked for torque does not slip
        tau = rng.uniform(0.02, 0.2)
        setpoint = kin.inverse(v + a * tau)
        sign = math.copysign(1.0, demand[wheel])
        if slip_model == "loop":
            mag = rng.uniform(0.3, 1.1) * abs(setpoint[wheel] - wg[wheel])
            if mag < 1.5:
                continue  # too small to matter (and to see against quantisation)
        else:
            mag = rng.uniform(1.5, 15.0)
        braking = sign * wg[wheel] < 0
        if braking:
            mag = min(mag, abs(wg[wheel]))  # a braking wheel at most locks
            if mag < 1.5:
                continue
        slip = sign * mag
        w = wg.copy()
        w[wheel] += slip
        counts = np.round(w * DT / RAD_PER_COUNT).astype(np.int64)
        # motor: duty = w / w_free + R I / V
        t_ref = np.max(np.abs(demand)) / rng.uniform(0.6, 1.0)
        current = np.clip(demand / t_ref, -1, 1)
        # the slipping wheel's current is the RPM loop's output, not the ground friction: the loop
        # keeps pushing at least as hard as the demand that broke traction (error and integral grow)
        current[wheel] = sign * min(1.0, abs(current[wheel]) * rng.uniform(1.0, 1.5))
        duty = w / W_FREE + RI_OVER_V * current + rng.normal(0, DUTY_NOISE, 4)
        duty = np.clip(duty, -1, 1)
        gyro = v[2] + rng.normal(0, GYRO_NOISE)
        return Sample(wheel, slip, v, counts, gyro, setpoint, duty, braking)


def make_two(rng: np.random.Generator, kin: Kinematics, wheels: tuple, slip_model: str = "loop"):
    """Two wheels slipping at once (the same model as :func:`make_sample` for each: both asked
    for torque, each spins away in its torque's direction). Returns (sample, v_prev, a): the
    sample's counts carry both slips (``sample.wheel`` is the first, ``sample.slip_radps`` its
    slip), v_prev = v - a dt the twist one update before, a the chassis acceleration."""
    while True:
        s = make_sample(rng, kin, wheels[0], slip_model)
        v = s.chassis
        wg = kin.inverse(v)
        # the acceleration the sample was drawn with is not kept: draw the second wheel's slip
        # from the setpoints' lead (the loop model) in the torque direction the setpoint implies
        lead = s.setpoint - wg
        k = wheels[1]
        if abs(lead[k]) * 0.3 < 1.5 and slip_model == "loop":
            continue
        sign = math.copysign(1.0, lead[k])
        mag = rng.uniform(0.3, 1.1) * abs(lead[k]) if slip_model == "loop" else rng.uniform(1.5, 15.0)
        if sign * wg[k] < 0:
            mag = min(mag, abs(wg[k]))
        if mag < 1.5:
            continue
        w = (s.counts * RAD_PER_COUNT / DT).astype(float)
        w[k] = wg[k] + sign * mag
        s.counts = np.round(w * DT / RAD_PER_COUNT).astype(np.int64)
        s.motor_cmd = np.clip(s.motor_cmd + np.where(np.arange(4) == k, sign * 0.2, 0.0), -1, 1)
        # the chassis acceleration the setpoints ask for (lead = J a tau): a = fwd(lead) / tau;
        # tau is not kept either, so a is the lead's twist over the model's mean lag (0.11 s)
        a = kin.forward(lead) / 0.11
        return s, v - a * DT, a


WARM = 10  # clean updates before a two-wheel slip sample (the fused estimator has a history)


def run_two_study(n_per_pair: int = 300, seed: int = 1, slip_model: str = "loop") -> dict:
    """Per pair of wheels: the share of samples where the method's flagged set is exactly the
    two slipping wheels (slip-id and fused: the report's slip mask), and the
    translation error. Fused runs WARM + 1 clean updates up to the twist one update before, then
    the sample; with "fused-accel" the accelerometer reads the chassis acceleration a (plus
    0.01 m/s^2 noise in the warm-up)."""
    from mecanav.fused import FusedOdometry

    rng = np.random.default_rng(seed)
    kin = Kinematics.mecanum(LX, LY, RADIUS)
    pairs = [(i, j) for i in range(4) for j in range(i + 1, 4)]
    out: dict = {}
    base = np.zeros(4, dtype=np.int64)
    odo = Odometry(kin, mode="slip-id")
    for pr in pairs:
        res = {m: {"n": 0, "right": 0, "trans_err": []} for m in ("slip-id", "fused", "fused-accel")}
        for _ in range(n_per_pair):
            s, v_prev, a = make_two(rng, kin, pr, slip_model)
            true_mask = (1 << pr[0]) | (1 << pr[1])
            odo.reset(base)
            rep = odo.update(base + s.counts, DT, gyro_rate_radps=s.gyro, setpoint_radps=s.setpoint, motor_cmd=s.motor_cmd)
            r = res["slip-id"]
            r["n"] += 1
            r["right"] += int(rep.slip_mask == true_mask)
            r["trans_err"].append(math.hypot(rep.chassis[0] - s.chassis[0], rep.chassis[1] - s.chassis[1]))
            for m in ("fused", "fused-accel"):
                # the accelerometer reads the inertial acceleration in the robot frame:
                # dv/dt + omega x v (the robot frame turns at omega)
                def reading(vv, a=a):
                    return (float(a[0] - vv[2] * vv[1]), float(a[1] + vv[2] * vv[0]))

                acc = reading(0.5 * (v_prev + s.chassis)) if m == "fused-accel" else None
                f = FusedOdometry(kin)
                cum = base.copy()
                # warm-up on clean counts, accelerating at a up to v_prev: the first update
                # without the accelerometer (the filter starts at rest), then WARM with it
                for j in range(WARM + 1):
                    vj = v_prev - (WARM - j) * a * DT
                    wj = kin.inverse(vj)
                    cum = cum + np.round(wj * DT / RAD_PER_COUNT).astype(np.int64)
                    noisy = tuple(np.asarray(reading(vj)) + rng.normal(0, 0.01, 2)) if acc else None
                    f.update(cum, DT, gyro_rate_radps=float(vj[2]), accel=noisy if j > 0 else None, setpoint_radps=wj,
                             motor_cmd=np.clip(wj / W_FREE, -1, 1))
                fr = f.update(cum + s.counts, DT, gyro_rate_radps=s.gyro, accel=acc, setpoint_radps=s.setpoint,
                              motor_cmd=s.motor_cmd)
                r = res[m]
                r["n"] += 1
                r["right"] += int(fr.slip_mask == true_mask)
                r["trans_err"].append(math.hypot(fr.twist[0] - s.chassis[0], fr.twist[1] - s.chassis[1]))
        out["FL FR RL RR".split()[pr[0]] + "+" + "FL FR RL RR".split()[pr[1]]] = {
            m: {"accuracy": r["right"] / r["n"], "mean_trans_err_mps": float(np.mean(r["trans_err"]))} for m, r in res.items()}
    return out


def two_table(res: dict) -> str:
    ms = ("slip-id", "fused", "fused-accel")
    lines = [f"{'pair':<8}" + "".join(f"{m:>13}" for m in ms) + "   mean |v err| m/s: " + " / ".join(ms)]
    for pr, d in res.items():
        lines.append(f"{pr:<8}" + "".join(f"{d[m]['accuracy']:13.3f}" for m in ms) + "   "
                     + " / ".join(f"{d[m]['mean_trans_err_mps']:.4f}" for m in ms))
    return "\n".join(lines)


@dataclass
class Tally:
    n: int = 0
    named_right: int = 0
    named_wrong: int = 0
    not_named: int = 0
    trans_err: list = field(default_factory=list)
    evidence: dict = field(default_factory=dict)
    right_by_evidence: dict = field(default_factory=dict)

    @property
    def accuracy(self) -> float:
        return self.named_right / self.n if self.n else float("nan")


def run_study(n_per_wheel: int = 500, seed: int = 1, inputs: str = "cmd+setpoint", slip_model: str = "loop") -> dict:
    """Per mode and per wheel: how often the slipping wheel is named, and the translation error.

    inputs: "cmd+setpoint" (the paper's hardware), "setpoint" (no motor command) or "gyro" only."""
    rng = np.random.default_rng(seed)
    kin = Kinematics.mecanum(LX, LY, RADIUS)
    modes = ("lsq-gyro", "paper-triplet", "slip-id")
    odos = {m: Odometry(kin, mode=m) for m in modes}
    tallies = {m: [Tally() for _ in range(4)] for m in modes}
    base = np.zeros(4, dtype=np.int64)
    for wheel in range(4):
        for _ in range(n_per_wheel):
            s = make_sample(rng, kin, wheel, slip_model)
            sp = s.setpoint if "setpoint" in inputs else None
            mc = s.motor_cmd if "cmd" in inputs else None
            for m in modes:
                odo = odos[m]
                odo.reset(base)
                rep = odo.update(base + s.counts, DT, gyro_rate_radps=s.gyro, setpoint_radps=sp, motor_cmd=mc)
                t = tallies[m][wheel]
                t.n += 1
                if rep.slip_wheel == wheel:
                    t.named_right += 1
                elif rep.slip_wheel >= 0:
                    t.named_wrong += 1
                else:
                    t.not_named += 1
                t.trans_err.append(math.hypot(rep.chassis[0] - s.chassis[0], rep.chassis[1] - s.chassis[1]))
                t.evidence[rep.evidence] = t.evidence.get(rep.evidence, 0) + 1
                if rep.slip_wheel == wheel:
                    t.right_by_evidence[rep.evidence] = t.right_by_evidence.get(rep.evidence, 0) + 1
    return tallies


def table(tallies: dict) -> str:
    names = ("FL", "FR", "RL", "RR")
    lines = [f"{'mode':<14}" + "".join(f"{n:>8}" for n in names) + "   mean |v err| m/s (per wheel)"]
    for m, ts in tallies.items():
        acc = "".join(f"{t.accuracy:8.3f}" for t in ts)
        err = " ".join(f"{np.mean(t.trans_err):.4f}" for t in ts)
        lines.append(f"{m:<14}{acc}   {err}")
    return "\n".join(lines)


if __name__ == "__main__":
    import sys

    n = int(sys.argv[1]) if len(sys.argv) > 1 else 1000
    print(f"\ntwo wheels slipping at once ({max(n // 4, 50)} per pair, seed 1, slip model loop, cmd+setpoint):"
          " share where the flagged set is exactly the two wheels")
    print(two_table(run_two_study(max(n // 4, 50), 1)))
    for model in ("loop", "free"):
        for inputs in ("cmd+setpoint", "setpoint", "gyro"):
            print(f"\nslip model {model}, inputs {inputs} ({n} slips per wheel, seed 1): fraction naming the slipping wheel")
            t = run_study(n, 1, inputs, model)
            print(table(t))
            ev = t["slip-id"]
            print("slip-id right/total per evidence:",
                  {k: f"{sum(x.right_by_evidence.get(k, 0) for x in ev)}/{sum(x.evidence.get(k, 0) for x in ev)}"
                   for k in sorted({k for x in ev for k in x.evidence})})
