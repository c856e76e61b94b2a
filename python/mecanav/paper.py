"""The paper's experiments (Fig. 8, 9, 10 and the slip-method comparison) over many seeds.

:func:`run_paper` runs every arm of every experiment in the SIL for each seed (in parallel worker
processes), saves each run's ``metrics.json`` and ``log.csv`` under ``DIR/runs/``, computes the
statistics from those runs, draws the figures and writes ``DIR/report.md``, ``DIR/report.html``
and ``DIR/summary.json`` — all atomically (the whole of DIR appears at once, see
:mod:`mecanav.outputs`).

Fairness rules kept here: both arms of a comparison use the same scenario (robot, floor, route,
speeds, rates, noise) and the same seeds, so the same unit-to-unit spread and sensor noise; only the
controller mode differs. Every setting is listed in the report with the reason for its value
(:func:`experiments`).

Statistics (:mod:`mecanav.analysis`): mean and sample standard deviation over seeds; improvement
= 100 (1 - mean(improved) / mean(baseline)); its 95 % interval is a paired percentile bootstrap
over seeds (4000 resamples, fixed generator seed).
"""

from __future__ import annotations

import concurrent.futures as cf
import copy
import dataclasses
import json
import math
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import analysis, outputs
from . import report as rp

DEFAULT_SEEDS = 10
CI_METHOD = ("paired percentile bootstrap over seeds (4000 resamples of the seed set, improvement "
             "of the resampled means, 2.5 and 97.5 percentiles; generator seed 20260101)")

# --- the paper's hardware: what one loop iteration costs on the ATmega2560 ----------------------

#: Soft-float / integer cycle costs on the AVR (DESIGN section 6, measured with simavr).
AVR_CYCLES = {"fmul": 145, "fadd": 134, "fdiv": 487, "sqrt": 487, "sin": 1860, "cos": 1844,
              "atan2": 2960, "i2f": 134, "f2i": 134}
AVR_HZ = 16_000_000

#: Work of one single-loop iteration on the master (position + four wheel-speed PIDs), counted
#: operation by operation from the algorithms (docs/paper.md): (step, {op: count}).
SINGLE_LOOP_OPS = [
    ("encoder counts -> 4 wheel speeds (int->float, scale)", {"i2f": 4, "fmul": 4}),
    ("gyro word -> rate (int->float, scale)", {"i2f": 1, "fmul": 1}),
    ("least-squares forward kinematics (3x4 matrix times vector)", {"fmul": 12, "fadd": 9}),
    ("heading: one sin and one cos, rotate the twist to the field", {"sin": 1, "cos": 1, "fmul": 4, "fadd": 2}),
    ("pose integration (exact arc, 2nd-order terms)", {"fmul": 8, "fadd": 6, "fdiv": 1}),
    ("trapezoidal profile: distance to go, speed limit sqrt(2 a d)", {"fmul": 5, "fadd": 4, "sqrt": 2, "fdiv": 2}),
    ("position/heading feedback and rotation into the robot frame", {"fmul": 10, "fadd": 8, "atan2": 1}),
    ("inverse kinematics to 4 wheel speeds + desaturation", {"fmul": 9, "fadd": 8, "fdiv": 1}),
    ("4 wheel-speed PIDs (P, clamped I, filtered D, feedforward, clamp, duty)",
     {"fmul": 4 * 6, "fadd": 4 * 9, "f2i": 4}),
]
#: Overhead factor on the counted floating-point work: loads/stores, calls, compares, the UART
#: and SPI interrupt handlers. 1.5 is a round allowance (call/return and 4-byte float moves cost
#: ~20-40 cycles around every ~140-cycle operation).
OVERHEAD = 1.5
#: Bytes on each master<->slave line per iteration: the wire protocol's frames (docs/protocol.md:
#: payload + 6 framing bytes + COBS code + delimiter), as the SIL sends them once per loop tick.
UART_FRAME_BYTES = {"master->slave SLAVE_SETPOINT (2 x f32 + flags)": 9 + 6 + 1 + 1,
                    "slave->master SLAVE_STATUS (2 counts, 2 speeds, 2 duties, faults, ack)": 26 + 6 + 1 + 1}
GYRO_SPI_S = 4 * 8 / 2_000_000  # one 32-bit ADXRS450 transfer at SPI fosc/8 = 2 MHz


def single_loop_budget(uart_baud: int = 115200, rpm_hz: int = 1000) -> dict:
    """How fast the paper's master could run the single loop (position + RPM control in one loop).

    One iteration must, in sequence: read both slaves' counts (one frame each way per line; the
    two lines work in parallel), read the gyro, compute odometry + position control + four PIDs,
    and send the duties. Returns the step cycle counts, the times and the highest loop rate that
    divides ``rpm_hz`` (the SIL needs integer rate ratios) and fits the period.
    """
    rows = []
    total_cycles = 0
    for step, ops in SINGLE_LOOP_OPS:
        cyc = sum(AVR_CYCLES[o] * n for o, n in ops.items())
        rows.append((step, ops, cyc))
        total_cycles += cyc
    compute_s = OVERHEAD * total_cycles / AVR_HZ
    byte_s = 11.0 / uart_baud
    uart_s = sum(UART_FRAME_BYTES.values()) * byte_s
    period_s = compute_s + uart_s + GYRO_SPI_S
    max_hz = 1.0 / period_s
    candidates = [h for h in range(1, rpm_hz + 1) if rpm_hz % h == 0 and h <= max_hz]
    return {"steps": rows, "counted_cycles": total_cycles, "overhead": OVERHEAD,
            "compute_s": compute_s, "uart_bytes": dict(UART_FRAME_BYTES), "uart_byte_s": byte_s,
            "uart_s": uart_s, "gyro_s": GYRO_SPI_S, "period_s": period_s, "max_hz": max_hz,
            "rate_hz": max(candidates)}


# --- configuration ----------------------------------------------------------------------------


@dataclass(frozen=True)
class PaperConfig:
    """Every setting of the reproduction (defaults = the report's values; tests shrink them)."""

    robot: str = "reference"
    floor_mu: float = 0.7
    spread_scale: float = 1.0
    gyro_noise_scale: float = 1.0
    gyro_bias_scale: float = 1.0
    position_hz: int = 100
    rpm_hz: int = 1000
    plant_hz: int = 10000
    uart_baud: int = 115200
    single_hz: int | None = None  # None: single_loop_budget(...)["rate_hz"]
    tolerance_m: float = 0.02
    fig9_length_m: float = 4.0
    fig9_speed_mps: float = 0.5
    fig9_accel_mps2: float = 1.0
    fig10_length_m: float = 4.0
    fig10_speed_mps: float = 1.5
    fig10_accel_mps2: float = 2.0
    fig8_length_m: float = 4.0
    fig8_speed_mps: float = 2.0
    fig8_accel_mps2: float = 4.0
    fig8_patch_mu: float = 0.2
    #: patch length along x; shorter than the wheelbase (2 lx = 0.44 m) so that one wheel at a time is on it
    fig8_patch_len_m: float = 0.3
    fig10_sweep_hz: tuple = (50, 25, 20, 10)
    #: fig10 diagnostic arm: a single loop this slow that keeps the fast loop's gains (not retuned)
    fig10_untuned_hz: int = 10
    #: start-up gyro bias averaging at rest (s), as the firmware does before it accepts a route
    gyro_calibration_s: float = 1.0
    #: the master's maths in every arm: "float" (the core's float modules) or "fixed" (the
    #: fixed-point twins the ATmega2560 firmware runs, mecanav/fixed.h)
    arithmetic: str = "float"
    settle_margin_s: float = 3.0

    def single_rate(self) -> int:
        return self.single_hz or single_loop_budget(self.uart_baud, self.rpm_hz)["rate_hz"]


@dataclass
class Arm:
    name: str  # "baseline", "improved", or an extra arm's name
    label: str
    mode: str
    scenario: dict
    #: extra arms only: "alt-baseline" (compared with the improved arm) or "alt-improved"
    #: (compared with the baseline arm)
    role: str = ""


@dataclass
class Experiment:
    key: str
    title: str
    paper_figure: str
    paper_improvement_pct: float | None
    error: str  # the per-run error used: "lateral_end_m", "rms_path_m", "final_m"
    error_text: str
    arms: list
    goal: tuple
    conditions: str
    settings: list = field(default_factory=list)  # (setting, value, why)
    #: even seeds run on the floor mirrored left<->right (y -> -y), odd seeds as drawn
    mirror_even_seeds: bool = False

    def arm(self, name: str) -> Arm:
        return next(a for a in self.arms if a.name == name)


def _scenario(cfg: PaperConfig, name: str, length_m: float, speed_mps: float, accel_mps2: float,
              patches=(), position_hz=None, mode="nested") -> dict:
    cruise_s = length_m / speed_mps + speed_mps / accel_mps2
    return {
        "name": name,
        "description": f"paper reproduction: {name}",
        "seed": 1,
        "duration_s": round(cruise_s + cfg.settle_margin_s, 3),
        "robot": cfg.robot,
        "floor": {"mu": cfg.floor_mu, "patch": [dict(p) for p in patches]},
        "start": {"x_m": 0.0, "y_m": 0.0, "theta_rad": 0.0},
        "route": {"goal": [length_m, 0.0, 0.0], "tolerance_m": cfg.tolerance_m},
        "speeds": {"v_max_mps": speed_mps, "a_max_mps2": accel_mps2},
        "controller": {"mode": mode, "position_hz": position_hz or cfg.position_hz,
                       "rpm_hz": cfg.rpm_hz, "plant_hz": cfg.plant_hz, "uart_baud": cfg.uart_baud,
                       "arithmetic": cfg.arithmetic},
        "sensors": {"gyro_noise_scale": cfg.gyro_noise_scale, "gyro_bias_scale": cfg.gyro_bias_scale,
                    "spread_scale": cfg.spread_scale, "gyro_calibration_s": cfg.gyro_calibration_s},
    }


def mirrored(sc: dict) -> dict:
    """The scenario with its floor patches mirrored left <-> right (y -> -y)."""
    out = copy.deepcopy(sc)
    for p in out["floor"]["patch"]:
        p["y_min_m"], p["y_max_m"] = -p["y_max_m"], -p["y_min_m"]
    return out


def arm_scenario(e: "Experiment", a: "Arm", seed: int) -> dict:
    """The scenario one arm runs for one seed (the same for every arm of the experiment)."""
    return mirrored(a.scenario) if e.mirror_even_seeds and seed % 2 == 0 else a.scenario


def untuned_single_gains(rate_hz: int = 100) -> dict:
    """The single loop's gains that the SIL's per-rate rule gives at ``rate_hz`` (scenario keys)."""
    from . import _native

    ffi, lib = _native.ffi, _native.lib
    cfg = ffi.new("mns_config_t *")
    lib.mns_config_default(cfg)
    lib.mns_single_gains_for_rate(ffi.addressof(cfg.gains), rate_hz)
    g = cfg.gains
    return {"single_rpm_kp": round(float(g.rpm_single.kp), 9), "single_rpm_ki": round(float(g.rpm_single.ki), 9),
            "single_k_pos_per_s": round(float(g.single_k_pos_per_s), 9),
            "single_k_cross_per_s": round(float(g.single_k_cross_per_s), 9),
            "single_k_heading_per_s": round(float(g.single_k_heading_per_s), 9)}


def _with_gains(sc: dict, gains: dict) -> dict:
    out = copy.deepcopy(sc)
    out.setdefault("gains", {}).update(gains)
    return out


def _traction_mps2(mu: float) -> float:
    """Acceleration one mecanum wheel's share of the mass can get from friction mu (equal loads)."""
    return 9.81 * mu * math.cos(math.pi / 4)


def _with_sensors(sc: dict, **sensors) -> dict:
    out = copy.deepcopy(sc)
    out["sensors"].update(sensors)
    return out


def _with_rate(sc: dict, position_hz: int) -> dict:
    out = copy.deepcopy(sc)
    out["controller"]["position_hz"] = position_hz
    return out


def _common_settings(cfg: PaperConfig) -> list:
    return [
        ("robot", cfg.robot, "the reference robot of DESIGN section 4 (20 kg, maxon RE 40 with 15:1 "
         "gearhead, 152 mm wheels, LMD18200 drivers, ADXRS450 gyro); the paper's robot as far as it "
         "is described, the rest are documented assumptions in the robot file"),
        ("floor mu", f"{cfg.floor_mu:g}", "an ordinary indoor floor (DESIGN section 4); the paper "
         "gives no value"),
        ("unit-to-unit spread", f"x{cfg.spread_scale:g} (wheel radius +-0.5 %, motor constants +-5 %, "
         "friction +-10 %)", "what makes a real open loop drift; drawn per seed, so both arms of a "
         "comparison drive the same robot"),
        ("gyro noise / bias", f"x{cfg.gyro_noise_scale:g} / x{cfg.gyro_bias_scale:g} of the ADXRS450 datasheet",
         "the sensor the paper used, at its datasheet values"),
        ("gyro start-up calibration", f"{cfg.gyro_calibration_s:g} s at rest",
         "what a firmware does before it accepts a route: the robot stands still while the master "
         "averages the gyro, and subtracts that bias afterwards"),
        ("rates (nested)", f"position {cfg.position_hz} Hz on the master, RPM {cfg.rpm_hz} Hz on the "
         f"slaves, plant {cfg.plant_hz} Hz", "the SIL's defaults: the master's loop with room for the "
         "slip negation, the slaves' loop fast enough that the wheel speed settles within one "
         "position tick (the paper's Fig. 3), the plant 10x the fastest controller"),
        ("master arithmetic", cfg.arithmetic, "float: the core's float modules; fixed: their "
         "fixed-point twins, the maths the ATmega2560 firmware runs (mecanav/fixed.h)"),
        ("UART", f"{cfg.uart_baud} baud, 11 bit times per byte, one-tick latency",
         "a standard AVR rate at 16 MHz; the paper gives none"),
        ("gains", "the SIL's tuned defaults (docs/sil.md), the same for every experiment; each "
         "experiment lists its arms' values",
         "tuned once by the SIL (a sweep of the PID and position gains on a 1.5 m/s straight run) as a "
         "user's default; the single loop's by the SIL's rule for its rate (found by the same sweep at "
         "10-100 Hz), so the baseline is tuned with the same care; nothing is tuned per experiment"),
        ("seeds", "1..N, the same for both arms", "pairs the runs: the comparison sees only the "
         "controller's effect"),
    ]


def experiments(cfg: PaperConfig | None = None) -> list[Experiment]:
    """The experiments with their arms, scenarios, error definitions and settings."""
    cfg = cfg or PaperConfig()
    single_hz = cfg.single_rate()
    budget = single_loop_budget(cfg.uart_baud, cfg.rpm_hz)
    untuned = untuned_single_gains(cfg.position_hz)
    exps = []

    s9 = _scenario(cfg, "fig9_open_vs_closed", cfg.fig9_length_m, cfg.fig9_speed_mps, cfg.fig9_accel_mps2)
    exps.append(Experiment(
        key="fig9_open_vs_closed", title="Fig. 9: open loop vs closed position loop",
        paper_figure="Fig. 9", paper_improvement_pct=91.0, error="lateral_end_m",
        error_text="|Y - Y_dest| at the end of the run (the paper's error)",
        arms=[Arm("baseline", "open loop (\"manual\": constant drive from the nominal motor model)", "open", s9),
              Arm("improved", "closed position loop (nested, no slip negation)", "nested", s9),
              Arm("gyro_uncalibrated", "closed position loop without the start-up gyro calibration", "nested",
                  _with_sensors(s9, gyro_calibration_s=0.0), role="alt-improved")],
        goal=(cfg.fig9_length_m, 0.0, 0.0),
        conditions=(f"straight {cfg.fig9_length_m:g} m along x at {cfg.fig9_speed_mps:g} m/s "
                    f"(a {cfg.fig9_accel_mps2:g} m/s^2), mu {cfg.floor_mu:g}"),
        settings=[
            ("route", f"straight, {cfg.fig9_length_m:g} m along x", "the paper's run to X_dest; long "
             "enough for open-loop drift from the wheel spread to build up (several seconds)"),
            ("speed", f"{cfg.fig9_speed_mps:g} m/s", "the paper's 50 cm/s"),
            ("acceleration", f"{cfg.fig9_accel_mps2:g} m/s^2", "gentle, far below the traction "
             f"limit (a mecanum contact force acts at 45 deg to the wheel's rolling direction, so a wheel "
             f"holds about mu g cos 45 = {_traction_mps2(cfg.floor_mu):.1f} m/s^2 of its share): this "
             "experiment is about feedback, not slip"),
            ("open-loop arm", "duty from the nominal motor model for the route's wheel speeds, "
             "stopped after the nominal travel time", "the paper's manual run: the operator drives "
             "at constant speed and stops at X_dest; with perfect timing, so only drift is measured"),
            ("closed-loop arm", "nested loops, least squares + gyro heading odometry",
             "the paper's closed loop here has no slip elimination"),
            ("extra arm: no gyro calibration", "gyro_calibration_s = 0",
             "not the paper's comparison (the paper does not say whether it zeroed its gyro): the closed "
             "loop with the gyro's start-up bias (0.2 deg/s sigma in the plant) left in, to show how much "
             "of the closed loop's error is heading drift that no position feedback can see"),
        ]))

    s10n = _scenario(cfg, "fig10_single_vs_nested", cfg.fig10_length_m, cfg.fig10_speed_mps, cfg.fig10_accel_mps2)
    s10s = copy.deepcopy(s10n)
    s10s["controller"]["position_hz"] = single_hz
    exps.append(Experiment(
        key="fig10_single_vs_nested", title="Fig. 10: single loop vs nested loops",
        paper_figure="Fig. 10", paper_improvement_pct=80.0, error="rms_path_m",
        error_text="path error: RMS over the run of the distance from the true position to the route",
        arms=[Arm("baseline", f"single loop (position + RPM control together at {single_hz} Hz)", "single", s10s),
              Arm("improved", f"nested loops (position {cfg.position_hz} Hz, RPM {cfg.rpm_hz} Hz)", "nested", s10n)]
        + [Arm(f"single_{hz}hz", f"single loop at {hz} Hz (gains for its rate)", "single",
               _with_rate(s10n, hz), role="alt-baseline")
           for hz in cfg.fig10_sweep_hz if hz < single_hz and cfg.rpm_hz % hz == 0]
        + [Arm(f"single_{cfg.fig10_untuned_hz}hz_untuned",
               f"single loop at {cfg.fig10_untuned_hz} Hz keeping the {cfg.position_hz} Hz gains (not retuned, diagnostic)",
               "single", _with_gains(_with_rate(s10n, cfg.fig10_untuned_hz), untuned),
               role="alt-baseline")]
        + [Arm(f"nested_{single_hz}hz", f"nested loops with the position loop at {single_hz} Hz "
               "(the single loop's rate, diagnostic)", "nested", _with_rate(s10n, single_hz), role="alt-improved")],
        goal=(cfg.fig10_length_m, 0.0, 0.0),
        conditions=(f"straight {cfg.fig10_length_m:g} m at {cfg.fig10_speed_mps:g} m/s "
                    f"(a {cfg.fig10_accel_mps2:g} m/s^2), single loop {single_hz} Hz, nested "
                    f"{cfg.position_hz}/{cfg.rpm_hz} Hz"),
        settings=[
            ("route", f"straight, {cfg.fig10_length_m:g} m along x", "\"the same setup as above\" "
             "(the paper), at the higher speed"),
            ("speed", f"{cfg.fig10_speed_mps:g} m/s", "the paper's 150 cm/s"),
            ("acceleration", f"{cfg.fig10_accel_mps2:g} m/s^2", "brisk but below the traction limit"),
            ("single-loop rate", f"{single_hz} Hz", f"the fastest the paper's master could run "
             f"position and RPM control in one loop: {budget['counted_cycles']} counted cycles x "
             f"{budget['overhead']:g} overhead = {1000 * budget['compute_s']:.2f} ms of computing, "
             f"plus {1000 * budget['uart_s']:.2f} ms for the counts and duty frames on the UART, "
             f"plus the gyro read, gives {1000 * budget['period_s']:.2f} ms, at most "
             f"{budget['max_hz']:.0f} Hz; the largest rate that divides the slaves' {cfg.rpm_hz} Hz "
             f"tick is {budget['rate_hz']} Hz (derivation below)"),
            ("single-loop gains", "the SIL's single-loop RPM PID, tuned at that rate",
             "the baseline gets its own tuning, not the nested loop's gains"),
            ("slower single loops", ", ".join(f"{hz} Hz" for hz in cfg.fig10_sweep_hz),
             "extra arms, not the paper's comparison: how slow the single loop must be before it "
             "oscillates (a master busier than our budget assumes, e.g. with unoptimised float code); "
             "each with the SIL's gains for its rate"),
            ("untuned single loop", f"{cfg.fig10_untuned_hz} Hz with the single-loop gains the SIL uses at "
             f"{cfg.position_hz} Hz (" + ", ".join(f"{k} {v:g}" for k, v in untuned.items()) + ")",
             "diagnostic, not a baseline: a slow single loop whose gains were not lowered for its rate, "
             "one way a real single loop ends up oscillating"),
            ("nested at the single loop's rate", f"position loop {single_hz} Hz",
             "diagnostic: separates the effect of the master's rate from that of the loop structure"),
        ]))

    L8, pl = cfg.fig8_length_m, cfg.fig8_patch_len_m
    patches = [
        # under the left wheels where the robot accelerates: FL starts on it, RL rolls onto it
        {"x_min_m": 0.05, "x_max_m": 0.05 + pl, "y_min_m": 0.05, "y_max_m": 0.6, "mu": cfg.fig8_patch_mu},
        # under the right wheels where the robot brakes: FR is on it while the robot stops
        {"x_min_m": L8 - pl / 2, "x_max_m": L8 + pl / 2, "y_min_m": -0.6, "y_max_m": -0.05, "mu": cfg.fig8_patch_mu},
    ]
    s8 = _scenario(cfg, "fig8_slip_negation", cfg.fig8_length_m, cfg.fig8_speed_mps, cfg.fig8_accel_mps2,
                   patches=patches)
    exps.append(Experiment(
        key="fig8_slip_negation", title="Fig. 8: nested loop without vs with the paper's slip negation",
        paper_figure="Fig. 8", paper_improvement_pct=None, error="final_m",
        error_text="final position error (true end position to the goal); the odometry error at the "
                   "end is reported beside it",
        arms=[Arm("baseline", "nested, least squares + gyro heading (no slip negation)", "nested", s8),
              Arm("improved", "nested + the paper's triplet slip negation", "nested-slip-paper", s8),
              Arm("identifier", "nested + mecanav's wheel-naming slip identifier", "nested-slip", s8,
                  role="alt-improved")],
        goal=(cfg.fig8_length_m, 0.0, 0.0),
        conditions=(f"straight {cfg.fig8_length_m:g} m at {cfg.fig8_speed_mps:g} m/s, a "
                    f"{cfg.fig8_accel_mps2:g} m/s^2, two {pl:g} m patches of mu {cfg.fig8_patch_mu:g}: "
                    f"left side where it accelerates, right side where it brakes"),
        settings=[
            ("speed", f"{cfg.fig8_speed_mps:g} m/s", "the paper's 200 cm/s, \"deliberately increasing slip\""),
            ("acceleration", f"{cfg.fig8_accel_mps2:g} m/s^2", "hard, as a real run at 2 m/s starts: "
             "within what the drive can give (6 A peak per driver: ~5.8 m/s^2 at 20 kg) but above "
             f"what a wheel on mu {cfg.fig8_patch_mu:g} holds (mu g cos 45 = {_traction_mps2(cfg.fig8_patch_mu):.1f} "
             f"m/s^2 of its share, before load transfer), so the "
             "wheels on the patch spin while the robot accelerates"),
            ("slippery patches", f"mu {cfg.fig8_patch_mu:g}, {pl:g} m long: x {0.05:g} to {0.05 + pl:g} m "
             f"under the left wheels (y 0.05 to 0.6 m), x {L8 - pl / 2:g} to {L8 + pl / 2:g} m under "
             "the right wheels (y -0.6 to -0.05 m)",
             "DESIGN's slippery range (0.15-0.3, a dusty or wet tile) where the robot accelerates and "
             "where it brakes, the two moments a wheel needs grip; under one side only, as real slip "
             "happens, and shorter than the wheelbase (0.44 m) so one wheel at a time slips: the "
             "case the paper's method is meant for (it \"works only if a single wheel slips\")"),
            ("floor side", "odd seeds as drawn, even seeds mirrored left <-> right",
             "the paper's rule breaks the tie between the two gyro-consistent triplets by the order of "
             "its equations (9)-(12), which resolves a slipping left wheel correctly and a slipping "
             "right wheel wrongly (see the finding); alternating the side gives both sides equal weight "
             "instead of letting the choice of side decide the result"),
            ("third arm", "nested + mecanav's identifier", "shown for reference; it is not part of "
             "the paper's comparison"),
        ], mirror_even_seeds=True))
    return exps


#: (summary key, label, mecanav.odometry mode) of the compared odometry methods.
SLIP_METHODS = [
    ("wheels", "wheels only (least squares, heading from the wheels)", "wheels"),
    ("lsq_gyro", "least squares + gyro heading (WPILib's way)", "lsq-gyro"),
    ("paper_triplet", "the paper's triplet rule", "paper-triplet"),
    ("slip_id", "mecanav's wheel-naming identifier", "slip-id"),
]


# --- runs -------------------------------------------------------------------------------------


def sil_runner(scenario: dict, mode: str, seed: int):
    """The default runner: one SIL run (``mecanav.sil.run``)."""
    from . import sil

    return sil.run(scenario, mode=mode, seed=seed)


def _decimate(n: int, k: int = 800) -> np.ndarray:
    return np.unique(np.linspace(0, n - 1, min(n, k)).round().astype(int)) if n else np.zeros(0, int)


def run_errors(log: dict, metrics: dict, goal) -> dict:
    """Every error the report uses, for one run (m)."""
    y = np.asarray(log["y"], dtype=float)
    return {
        "lateral_end_m": float(abs(y[-1] - goal[1])),
        "rms_path_m": float(metrics["rms_path_error_m"]),
        "max_path_m": float(metrics["max_path_error_m"]),
        "final_m": float(metrics["final_error_m"]),
        "odom_m": float(metrics["odom_final_error_m"]),
    }


def arm_gains(scenario: dict, mode: str) -> str:
    """The controller gains an arm runs with, read from the SIL's configuration for its scenario
    (the single loop's after the SIL's per-rate rule), as text for the report."""
    from . import _native
    from . import scenario as _sc
    from . import sil

    cfg = sil.native_config(_sc.from_dict(scenario), mode=mode)
    g = cfg.gains
    hz = int(cfg.position_hz)
    if mode == "open":
        return f"none (open loop); duty scale on the nominal motor model {g.open_speed_margin:g}"
    if mode == "single":
        if g.single_auto:
            _native.lib.mns_single_gains_for_rate(_native.ffi.addressof(cfg.gains), hz)
        p = g.rpm_single
        return (f"master PID at {hz} Hz: kp {p.kp:.3g}, ki {p.ki:.3g}, kd {p.kd:.3g}, kff {p.kff:.3g} "
                f"duty per rad/s; position k_pos {g.single_k_pos_per_s:.3g}, k_cross "
                f"{g.single_k_cross_per_s:.3g}, k_heading {g.single_k_heading_per_s:.3g} 1/s"
                + ("" if g.single_auto else " (given, not the per-rate rule)"))
    p = g.rpm_nested
    return (f"slave PID at {int(cfg.rpm_hz)} Hz: kp {p.kp:.3g}, ki {p.ki:.3g}, kd {p.kd:.3g}, kff {p.kff:.3g} "
            f"duty per rad/s; position ({hz} Hz) k_pos {g.k_pos_per_s:.3g}, k_cross {g.k_cross_per_s:.3g}, "
            f"k_heading {g.k_heading_per_s:.3g} 1/s")


def replay_geometry(scenario: dict):
    """The nominal robot the master's odometry assumes (what the SIL gives its odometry).

    Returns ``(Kinematics, encoder counts per turn, gear ratio, wheel free speed rad/s)``: wheel
    positions (+-lx, +-ly), roller angles and radius of the scenario's robot without the drawn
    spread, like the SIL's master.
    """
    from . import scenario as _sc
    from . import sil
    from .kinematics import Kinematics, WheelGeometry

    cfg = sil.native_config(_sc.from_dict(scenario))
    p = cfg.plant
    sx, sy = (1, 1, -1, -1), (1, -1, 1, -1)
    kin = Kinematics([WheelGeometry(sx[w] * p.lx_m, sy[w] * p.ly_m, 0.0, p.roller_angle_rad[w], p.wheel_radius_m)
                      for w in range(4)])
    free_radps = p.motor_no_load_speed_rpm * (2 * math.pi / 60) / p.gear_ratio
    return kin, int(p.encoder_cpr), float(p.gear_ratio), float(free_radps)


def replay_odometry(log: dict, scenario: dict, modes) -> dict:
    """Final odometry error of each core odometry mode fed the run's logged readings (m).

    The logged cumulative counts, gyro rate, wheel setpoints (``rpm_set_*``) and duties
    (``duty_*``) of every position-loop tick go through :class:`mecanav.odometry.Odometry` (the C
    core) once per mode, from the scenario's start pose; the error is the distance between the
    final estimate and the true final position. ``modes``: ``[(key, odometry mode name), ...]``.
    """
    from . import odometry as mo

    kin, cpr, gear, free = replay_geometry(scenario)
    W = analysis.WHEELS
    counts = np.stack([np.asarray(log[f"enc_{w}"]) for w in W], axis=1).astype(np.int64)
    gyro = np.asarray(log["gyro_rate"], dtype=float)
    setp = np.stack([np.asarray(log[f"rpm_set_{w}"], dtype=float) for w in W], axis=1) * (2 * math.pi / 60)
    duty = (np.clip(np.stack([np.asarray(log[f"duty_{w}"], dtype=float) for w in W], axis=1), -1, 1)
            if all(f"duty_{w}" in log for w in W) else None)
    t = np.asarray(log["t"], dtype=float)
    st = scenario["start"]
    start = (st["x_m"], st["y_m"], st["theta_rad"])
    x, y = float(log["x"][-1]), float(log["y"][-1])
    out = {}
    for key, mode in modes:
        odo = mo.Odometry(kin, mode=mode, counts_per_turn=cpr, decoding=4, gear_ratio=gear,
                          counts=[int(c) for c in counts[0]], pose=start, slip={"wheel_free_speed_radps": free})
        for k in range(1, t.size):
            dt = t[k] - t[k - 1]
            if not dt > 0:
                continue
            odo.update([int(c) for c in counts[k]], dt, float(gyro[k]), setp[k],
                       None if duty is None else duty[k])
        ex, ey, _ = odo.pose
        out[key] = float(math.hypot(ex - x, ey - y))
    return out


def _job(job, runner=None):
    """One run: simulate, save metrics.json + log.csv, return the numbers and the curves."""
    runner = runner or sil_runner
    t0 = time.perf_counter()
    res = runner(job["scenario"], job["mode"], job["seed"])
    wall = time.perf_counter() - t0
    log, metrics = res.log, dict(res.metrics)
    d = Path(job["tmp_root"]) / job["rel"]
    d.mkdir(parents=True, exist_ok=True)
    info = {"experiment": job["key"], "arm": job["arm"], "mode": job["mode"], "seed": job["seed"],
            "floor_mirrored": job.get("mirrored", False)}
    outputs.write_json(d / "metrics.json", dict(metrics, run=info))
    outputs.write_text(d / "log.csv", outputs.log_csv_text(log))
    goal = job["goal"]
    errs = run_errors(log, metrics, goal)
    x = np.asarray(log["x"], dtype=float)
    y = np.asarray(log["y"], dtype=float)
    t = np.asarray(log["t"], dtype=float)
    dist = analysis.distance_travelled_m(log)
    route = np.array([[job["scenario"]["start"]["x_m"], job["scenario"]["start"]["y_m"]], [goal[0], goal[1]]])
    curves = {
        "lateral_m": np.abs(y - goal[1]),
        "path_m": analysis.distance_to_polyline_m(x, y, route[:, 0], route[:, 1]),
        "odom_m": analysis.odometry_error_m(log),
    }
    idx = _decimate(t.size)
    out = {
        "key": job["key"], "arm": job["arm"], "role": job.get("role", ""), "mirrored": job.get("mirrored", False), "seed": job["seed"], "mode": job["mode"], "rel": job["rel"],
        "metrics": metrics, "errors": errs, "wall_s": wall,
        "x": x[idx], "y": y[idx], "t": t[idx], "dist": dist[idx],
        "curves": {k: v[idx] for k, v in curves.items()},
    }
    if job.get("oscillation"):
        # full-rate heading and one wheel's speed for the fig10 oscillation close-up
        out["osc"] = {"t": t, "y": y, "theta": np.asarray(log["theta"], dtype=float),
                      "rpm_meas_fl": np.asarray(log["rpm_meas_fl"], dtype=float),
                      "rpm_set_fl": np.asarray(log["rpm_set_fl"], dtype=float)}
    if job.get("replay"):
        try:
            out["replay"] = replay_odometry(log, job["scenario"], [(k, m) for k, _, m in SLIP_METHODS])
        except (ImportError, AttributeError, NotImplementedError) as exc:
            out["replay_error"] = f"{type(exc).__name__}: {exc}"
    return out


def _progress(total: int, desc: str):
    from tqdm import tqdm

    tty = sys.stderr.isatty()
    return tqdm(total=total, desc=desc, file=sys.stderr, unit="run", delay=0.0 if tty else 10.0,
                mininterval=0.2 if tty else 10.0, leave=tty, dynamic_ncols=True)


def _ignore_sigint() -> None:
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)


def run_jobs(jobs: list, n_workers: int, runner=None, desc: str = "mecanav paper") -> list:
    """Run the jobs, up to ``n_workers`` at once in worker processes, with a progress bar."""
    results = []
    bar = _progress(len(jobs), desc)
    try:
        if n_workers <= 1:
            for j in jobs:
                results.append(_job(j, runner))
                bar.update(1)
        else:
            # Workers ignore SIGINT: Ctrl-C reaches the whole process group, and a worker that dies
            # of KeyboardInterrupt would leave the pool waiting forever. The main process stops
            # the workers itself and re-raises (the caller's AtomicDir then removes everything).
            ex = cf.ProcessPoolExecutor(max_workers=n_workers, initializer=_ignore_sigint)
            futs = []
            try:
                futs = [ex.submit(_job, j, runner) for j in jobs]
                for f in cf.as_completed(futs):
                    results.append(f.result())
                    bar.update(1)
            except BaseException:
                for f in futs:
                    f.cancel()
                for proc in list((getattr(ex, "_processes", None) or {}).values()):
                    proc.terminate()
                ex.shutdown(wait=True, cancel_futures=True)
                raise
            ex.shutdown(wait=True)
    finally:
        bar.close()
    order = {(j["key"], j["arm"], j["seed"]): n for n, j in enumerate(jobs)}
    results.sort(key=lambda r: order[(r["key"], r["arm"], r["seed"])])
    return results


def make_jobs(exps: list, seeds: list, tmp_root: Path) -> list:
    jobs = []
    for e in exps:
        for a in e.arms:
            for s in seeds:
                jobs.append({
                    "key": e.key, "arm": a.name, "seed": s, "mode": a.mode, "scenario": arm_scenario(e, a, s),
                    "mirrored": bool(e.mirror_even_seeds and s % 2 == 0),
                    "goal": e.goal, "tmp_root": str(tmp_root), "rel": f"runs/{e.key}/{a.name}/seed-{s:03d}",
                    "oscillation": e.key == "fig10_single_vs_nested" and s == seeds[0],
                    "replay": e.key == "fig8_slip_negation" and a.name in ("baseline", "improved"),
                })
    return jobs


# --- statistics -------------------------------------------------------------------------------


def _by(results: list, key: str, arm: str) -> list:
    return sorted((r for r in results if r["key"] == key and r["arm"] == arm), key=lambda r: r["seed"])


def summarize(exps: list, results: list, seeds: list) -> dict:
    """summary.json's content, computed from the per-run results only."""
    out = {}
    for e in exps:
        base = _by(results, e.key, "baseline")
        imp = _by(results, e.key, "improved")
        assert [r["seed"] for r in base] == [r["seed"] for r in imp] == list(seeds)
        b = [r["errors"][e.error] for r in base]
        i = [r["errors"][e.error] for r in imp]
        entry = {
            "baseline_error_m": analysis.mean_std(b),
            "improved_error_m": analysis.mean_std(i),
            "improvement_pct": analysis.improvement_summary(b, i),
            "paper_improvement_pct": e.paper_improvement_pct,
            "seeds": list(seeds),
            "conditions": e.conditions,
            "error": e.error_text,
            "baseline": {"label": e.arm("baseline").label, "mode": e.arm("baseline").mode,
                         "per_seed_error_m": b,
                         "arrived": sum(bool(r["metrics"].get("arrived")) for r in base)},
            "improved": {"label": e.arm("improved").label, "mode": e.arm("improved").mode,
                         "per_seed_error_m": i,
                         "arrived": sum(bool(r["metrics"].get("arrived")) for r in imp)},
        }
        if e.key == "fig8_slip_negation":
            bo = [r["errors"]["odom_m"] for r in base]
            io = [r["errors"]["odom_m"] for r in imp]
            entry["odometry_error_m"] = {"baseline": analysis.mean_std(bo), "improved": analysis.mean_std(io),
                                         "improvement_pct": analysis.improvement_summary(bo, io)}
            sides = {}
            for side, flag in (("as_drawn", False), ("mirrored", True)):
                sides[side] = {arm: analysis.mean_std([r["errors"][e.error] for r in _by(results, e.key, arm)
                                                       if r["mirrored"] == flag])
                               for arm in [a.name for a in e.arms]}
            entry["by_floor_side"] = sides
            # the odometry replay in the nested-loop runs vs the loop's own estimate (same method)
            chk = [abs(r["replay"]["lsq_gyro"] - r["errors"]["odom_m"]) for r in base if "replay" in r]
            if chk:
                entry["replay_check_m"] = {"max_abs_diff_lsq_gyro_vs_in_loop": max(chk)}
        if e.key == "fig10_single_vs_nested":
            entry["max_path_error_m"] = {"baseline": analysis.mean_std([r["errors"]["max_path_m"] for r in base]),
                                         "improved": analysis.mean_std([r["errors"]["max_path_m"] for r in imp])}
        extras = {}
        for a in e.arms:
            if a.name in ("baseline", "improved"):
                continue
            rr = _by(results, e.key, a.name)
            v = [r["errors"][e.error] for r in rr]
            x = {"label": a.label, "mode": a.mode, "role": a.role, "error_m": analysis.mean_std(v),
                 "per_seed_error_m": v, "arrived": sum(bool(r["metrics"].get("arrived")) for r in rr),
                 "position_hz": a.scenario["controller"]["position_hz"]}
            # alt-baseline: how much better the improved arm is than it; alt-improved: how much
            # better it is than the baseline
            x["improvement_pct"] = (analysis.improvement_summary(v, i) if a.role == "alt-baseline"
                                    else analysis.improvement_summary(b, v))
            if e.key == "fig8_slip_negation":
                x["odometry_error_m"] = analysis.mean_std([r["errors"]["odom_m"] for r in rr])
            extras[a.name] = x
        if extras:
            entry["extra_arms"] = extras
        out[e.key] = entry
    out["slip_methods"] = summarize_slip_methods(exps, results, seeds)
    return out


def summarize_slip_methods(exps: list, results: list, seeds: list) -> dict:
    e8 = next(e for e in exps if e.key == "fig8_slip_negation")
    runs = [r for r in results if r["key"] == e8.key and r["arm"] in ("baseline", "improved")]
    runs.sort(key=lambda r: (r["arm"], r["seed"]))
    replayed = all("replay" in r for r in runs) and runs
    methods = {}
    if replayed:
        source = ("the logged encoder counts and gyro readings of every fig8 run (both arms) fed again "
                  "through the core odometry in each mode; error = final odometry position error")
        for key, label, mode in SLIP_METHODS:
            v = [r["replay"][key] for r in runs]
            methods[key] = {"label": label, "odometry_mode": mode, "error_m": analysis.mean_std(v),
                            "per_run_error_m": v}
    else:
        # the odometry replay is not available: use the in-loop estimate of the SIL arms that ran
        # each mode (wheels-only has no SIL mode and stays empty)
        source = ("in-loop odometry of the fig8 SIL arms (replay through mecanav.odometry not "
                  "available: " + (runs[0].get("replay_error", "") if runs else "") + ")")
        arm_of = {"lsq_gyro": "baseline", "paper_triplet": "improved", "slip_id": "identifier"}
        for key, label, mode in SLIP_METHODS:
            arm = arm_of.get(key)
            rr = _by(results, e8.key, arm) if arm else []
            v = [r["errors"]["odom_m"] for r in rr]
            methods[key] = {"label": label, "odometry_mode": mode,
                            "error_m": analysis.mean_std(v) if v else {"mean": None, "std": None},
                            "per_run_error_m": v}
    ref = methods["lsq_gyro"]["per_run_error_m"]
    for key, m in methods.items():
        v = m["per_run_error_m"]
        if key != "lsq_gyro" and v and len(v) == len(ref):
            m["improvement_vs_lsq_gyro_pct"] = analysis.improvement_summary(ref, v)
    return {"methods": methods, "seeds": list(seeds), "conditions": e8.conditions,
            "error": "odometry error at the end of the run (estimated vs true final position)",
            "source": source, "runs": len(runs) if replayed else None}


# --- figures ----------------------------------------------------------------------------------


def _arm_curves(results, key, arm, curve):
    return [(r["dist"], r["curves"][curve]) for r in _by(results, key, arm)]


def _arm_paths(results, key, arm):
    return [(r["x"], r["y"]) for r in _by(results, key, arm)]


def figures(exps: list, results: list) -> dict:
    """``{relative path: (Figure, caption)}`` for the report."""
    from . import plots

    figs = {}
    by_key = {e.key: e for e in exps}
    for e in exps:
        arms = [a for a in e.arms if a.role != "alt-baseline"]
        ref = (np.array([0.0, e.goal[0]]), np.array([0.0, e.goal[1]]))
        curve = {"lateral_end_m": "lateral_m", "rms_path_m": "path_m", "final_m": "odom_m"}[e.error]
        ylabel = {"lateral_m": "|Y - Y_dest| (mm)", "path_m": "distance to the route (mm)",
                  "odom_m": "odometry error |true - estimate| (mm)"}[curve]
        figs[f"figures/{e.key}_paths.png"] = (
            plots.arms_paths([(a.label, _arm_paths(results, e.key, a.name)) for a in arms], ref,
                             title=f"{e.title}: true paths, every seed", lateral_mm=True),
            f"{e.title}: the true paths of both arms, every seed one line (y in mm; x marks the end).")
        figs[f"figures/{e.key}_error.png"] = (
            plots.error_vs_distance([(a.label, _arm_curves(results, e.key, a.name, curve)) for a in arms],
                                    ylabel=ylabel, title=f"{e.title}: error against distance"),
            f"{e.title}: {ylabel.split(' (')[0]} against distance travelled, every seed.")
    e10 = by_key.get("fig10_single_vs_nested")
    if e10:
        slow = [a for a in e10.arms if a.name.startswith("single_") and not a.name.endswith("untuned")]
        slow = min(slow, key=lambda a: a.scenario["controller"]["position_hz"], default=None)
        shown = [a for a in e10.arms if a.role == "" or a is slow or a.name.endswith("untuned")]
        osc = [(a.label, next((r["osc"] for r in _by(results, e10.key, a.name) if "osc" in r), None))
               for a in shown]
        osc = [(label, o) for label, o in osc if o is not None]
        if osc:
            figs["figures/fig10_oscillation.png"] = (
                _oscillation_figure(osc),
                "Fig. 10 close-up, first seed: lateral deviation, heading and the front-left wheel's "
                "measured speed against time for both arms, the slowest tuned single loop and the "
                "untuned one (where a single loop oscillates).")
    sm = summarize_slip_methods(exps, results, sorted({r["seed"] for r in results}))
    labels, means, stds = [], [], []
    for key, label, _ in SLIP_METHODS:
        m = sm["methods"][key]["error_m"]
        if m["mean"] is not None:
            labels.append(label.split(" (")[0])
            means.append(m["mean"])
            stds.append(m["std"])
    if labels:
        figs["figures/slip_methods.png"] = (
            plots.method_bars(labels, means, stds, title="odometry methods on the fig8 runs"),
            "Odometry error at the end of the fig8 runs per method (mean, whisker = 1 std).")
    return figs


def _oscillation_figure(osc):
    from .plots import _figure

    fig = _figure(9.0, 7.0)
    ax1, ax2, ax3 = fig.subplots(3, 1, sharex=True)
    for n, (label, o) in enumerate(osc):
        ax1.plot(o["t"], 1000.0 * o["y"], color=f"C{n}", lw=1.0, label=label)
        ax2.plot(o["t"], np.degrees(o["theta"]), color=f"C{n}", lw=1.0)
        ax3.plot(o["t"], o["rpm_meas_fl"], color=f"C{n}", lw=1.0)
        ax3.plot(o["t"], o["rpm_set_fl"], color=f"C{n}", lw=0.8, ls="--")
    ax1.set_ylabel("y (mm)")
    ax2.set_ylabel("heading (deg)")
    ax3.set_ylabel("FL wheel rpm\n(dashed: setpoint)")
    ax3.set_xlabel("t (s)")
    for ax in (ax1, ax2, ax3):
        ax.grid(True, alpha=0.3)
    ax1.legend(loc="best", fontsize="small")
    fig.suptitle("Fig. 10 close-up (first seed)")
    return fig


# --- report -----------------------------------------------------------------------------------


def _mm(ms: dict) -> str:
    if ms["mean"] is None:
        return "n/a"
    return f"{1000 * ms['mean']:.1f} +- {1000 * ms['std']:.1f}"


def _pct(p: dict) -> str:
    if p["mean"] is None or not math.isfinite(p["mean"]):
        return "n/a"
    return f"{p['mean']:.0f} % [{p['ci95_low']:.0f}, {p['ci95_high']:.0f}]"


TABLE_HEADER = ["experiment", "baseline error (mm, mean +- std)", "improved error (mm, mean +- std)",
                "improvement (95 % CI)", "paper", "conditions"]


def table_rows(exps: list, summary: dict) -> list:
    """The report's main table, from summary.json's numbers."""
    rows = []
    for e in exps:
        s = summary[e.key]
        paper = f"{e.paper_improvement_pct:.0f} %" if e.paper_improvement_pct is not None else "no number"
        rows.append([f"{e.key}: {s['baseline']['mode']} vs {s['improved']['mode']}",
                     _mm(s["baseline_error_m"]), _mm(s["improved_error_m"]), _pct(s["improvement_pct"]),
                     paper, f"{e.conditions}; error: {e.error_text.split(' (')[0].split(':')[0]}"])
        if "odometry_error_m" in s:
            o = s["odometry_error_m"]
            rows.append([f"{e.key} (odometry error at the end)", _mm(o["baseline"]), _mm(o["improved"]),
                         _pct(o["improvement_pct"]), "no number", "same runs"])
    sm = summary["slip_methods"]
    base = sm["methods"]["lsq_gyro"]
    for key, label, _ in SLIP_METHODS:
        if key == "lsq_gyro":
            continue
        m = sm["methods"][key]
        pct = _pct(m["improvement_vs_lsq_gyro_pct"]) if "improvement_vs_lsq_gyro_pct" in m else "n/a"
        rows.append([f"slip_methods: {label} vs least squares + gyro", _mm(base["error_m"]), _mm(m["error_m"]),
                     pct, "-", "the fig8 runs; error: odometry error at the end"])
    return rows


EXTRA_HEADER = ["experiment", "compared arms", "baseline error (mm)", "improved error (mm)", "improvement (95 % CI)"]


def extra_rows(exps: list, summary: dict) -> list:
    """Sensitivity and diagnostic arms (not the paper's comparisons), against the main arms."""
    rows = []
    for e in exps:
        s = summary[e.key]
        for name, x in s.get("extra_arms", {}).items():
            if x["role"] == "alt-baseline":
                rows.append([e.key, f"{x['label']} vs {s['improved']['label']}", _mm(x["error_m"]),
                             _mm(s["improved_error_m"]), _pct(x["improvement_pct"])])
            else:
                rows.append([e.key, f"{s['baseline']['label']} vs {x['label']}", _mm(s["baseline_error_m"]),
                             _mm(x["error_m"]), _pct(x["improvement_pct"])])
    return rows


def text_table(exps: list, summary: dict) -> str:
    """The main table as Markdown text (what `mecanav demo` prints)."""
    t = rp.Table(TABLE_HEADER, table_rows(exps, summary))
    return rp.to_markdown(rp.Document("x", [t])).split("\n", 2)[2].rstrip() + "\n"


def _finding(e: Experiment, s: dict) -> str:
    p = s["improvement_pct"]
    if p["mean"] is None or not math.isfinite(p["mean"]):
        return "No improvement could be computed (baseline error zero or missing)."
    txt = (f"Measured improvement {p['mean']:.0f} % (95 % CI {p['ci95_low']:.0f} to {p['ci95_high']:.0f} %) "
           f"over {len(s['seeds'])} seeds.")
    if e.paper_improvement_pct is None:
        txt += " The paper gives no number for this figure."
        x = s.get("extra_arms", {}).get("identifier")
        if e.key == "fig8_slip_negation" and x:
            bs = s.get("by_floor_side", {})
            if bs:
                a, m = bs["as_drawn"]["improved"], bs["mirrored"]["improved"]
                txt += (f" The paper's rule gives {_mm(a)} mm on the floor as drawn (the slipping wheels "
                        f"during the acceleration are left wheels, which its tie-break resolves) and "
                        f"{_mm(m)} mm on the mirrored floor (right wheels: it negates the wrong one), "
                        f"against {_mm(bs['as_drawn']['baseline'])} / {_mm(bs['mirrored']['baseline'])} mm "
                        "without negation.")
            p = s["improvement_pct"]
            if p["ci95_low"] <= 0 <= p["ci95_high"]:
                txt += (" Over both sides it is not measurably better than least squares, with a larger "
                        "spread: what DESIGN section 3 predicts for the rule implemented literally.")
            txt += (f" mecanav's identifier in the same loop: {_mm(x['error_m'])} mm "
                    f"({_pct(x['improvement_pct'])} better than without negation)"
                    + (f"; {_mm(bs['as_drawn']['identifier'])} / {_mm(bs['mirrored']['identifier'])} mm by floor side."
                       if bs and "identifier" in bs["as_drawn"] else "."))
        return txt
    if p["ci95_high"] < e.paper_improvement_pct:
        return txt + f" This is below the paper's {e.paper_improvement_pct:.0f} %. " + _why_below(e, s)
    if p["ci95_low"] > e.paper_improvement_pct:
        return txt + f" This is above the paper's {e.paper_improvement_pct:.0f} %."
    return txt + f" The paper's {e.paper_improvement_pct:.0f} % lies within the interval."


def _why_below(e: Experiment, s: dict) -> str:
    """Why a result is below the paper's, from the runs' own numbers."""
    ex = s.get("extra_arms", {})
    if e.key == "fig9_open_vs_closed":
        txt = ("The closed loop's remaining error is mostly heading drift: its odometry takes the heading "
               "from the gyro, and what is left of the gyro's bias turns into a sideways error that grows "
               "with distance and that no position feedback can see. ")
        z = ex.get("gyro_uncalibrated")
        if z:
            txt += (f"Without the start-up calibration the closed loop's error is {_mm(z['error_m'])} mm "
                    f"and the improvement {_pct(z['improvement_pct'])}. ")
        return txt + ("The open loop drifts only as much as the modelled spread makes it (motor "
                      "constants +-5 %, wheel radius +-0.5 %); the paper's manual run had an operator "
                      "and a real floor, and the paper gives neither its spread nor its run length.")
    if e.key == "fig10_single_vs_nested":
        p = s["improvement_pct"]
        b, i = _mm(s["baseline_error_m"]), _mm(s["improved_error_m"])
        if p["ci95_high"] < 0:
            txt = (f"Here the single loop at the rate the budget allows is better than the nested loop "
                   f"({b} vs {i} mm): with gains set for its rate (a PI with feedforward from the nominal "
                   "motor model, docs/sil.md) it holds the wheel speeds well enough, since the drive's "
                   "mechanical time constant (~0.15 s) is long against its "
                   f"{1000 / e.arm('baseline').scenario['controller']['position_hz']:.0f} ms period. ")
        elif p["ci95_low"] <= 0:
            txt = f"The two loops are not measurably different here ({b} vs {i} mm). "
        else:
            txt = f"The nested loop is better ({i} vs {b} mm), but by less than the paper's figure. "
        ex_list = [(x["position_hz"], n, x) for n, x in ex.items()]
        same_rate = [x for hz, n, x in ex_list if x["role"] == "alt-improved"]
        if same_rate:
            x = same_rate[0]
            txt += (f"The nested loop with its position loop at the single loop's {x['position_hz']} Hz: "
                    f"{_mm(x['error_m'])} mm (the master's rate alone). ")
        tuned = sorted(((hz, x) for hz, n, x in ex_list if x["role"] == "alt-baseline" and not n.endswith("untuned")),
                       reverse=True)
        if tuned:
            txt += ("Slower single loops, gains for their rate: " + ", ".join(
                f"{hz} Hz {_mm(x['error_m'])} mm" for hz, x in tuned) + ". ")
            bad = [hz for hz, x in tuned if x["improvement_pct"]["ci95_low"] > 50]
            txt += (f"The paper's margin appears at {max(bad)} Hz. " if bad else
                    f"None of them falls behind the nested loop by the paper's margin. ")
        un = [(hz, x) for hz, n, x in ex_list if n.endswith("untuned")]
        if un:
            hz, x = un[0]
            txt += (f"A {hz} Hz single loop that keeps the gains of a 100 Hz one: {_mm(x['error_m'])} mm "
                    f"(nested {_pct(x['improvement_pct'])} better; close-up figure). ")
        return txt + ("The paper gives neither its loop rates nor its gains, so which of these its single "
                      "loop was cannot be told from it.")
    return ""


def build_report(exps, summary, figs, cfg, meta) -> rp.Document:
    doc = rp.Document("mecanav: reproduction of the paper's experiments")
    doc.add(rp.Para(
        "Software-in-the-loop reproduction of the results section of *Automated high speed "
        "omnidirectional navigation using closed loop implementation of four wheel holonomic mecanum "
        "drive* (Fig. 8, 9, 10), plus a comparison of odometry methods on the slip runs. Each "
        "comparison runs both arms on the same robot, floor, route and seeds; only the controller "
        "differs."),
        rp.Para(f"Command: `{meta['command']}`. Seeds: {meta['seeds']} ({meta['n_runs']} runs), "
                f"{meta['jobs']} worker processes, wall time {meta['wall_time_s']:.1f} s, mecanav "
                f"{meta['version']}."),
        rp.Heading("Results"),
        rp.Table(TABLE_HEADER, table_rows(exps, summary)),
        rp.Para("Sensitivity and diagnostic arms (same seeds and route; not part of the paper's "
                "comparisons, each explained in its experiment's section):"),
        rp.Table(EXTRA_HEADER, extra_rows(exps, summary)),
        rp.Para("Errors are means over seeds +- the sample standard deviation. Improvement = "
                "100 (1 - mean improved / mean baseline); the interval is a " + CI_METHOD + ". "
                "Every run's metrics.json and log.csv are under `runs/<experiment>/<arm>/seed-NNN/`; "
                "summary.json holds the same numbers as this table."))
    doc.add(rp.Heading("Settings common to every experiment"),
            rp.Table(["setting", "value", "why"], [list(map(str, s)) for s in _common_settings(cfg)]))
    for e in exps:
        s = summary[e.key]
        doc.add(rp.Heading(e.title), rp.Para(f"Error: {e.error_text}. Conditions: {e.conditions}."),
                rp.Table(["arm", "controller mode", "position loop", "error (mm)", "arrived"],
                         [[a.label, f"`{a.mode}`", f"{a.scenario['controller']['position_hz']} Hz",
                           _mm(s[a.name + "_error_m"]) if a.name in ("baseline", "improved")
                           else _mm(s["extra_arms"][a.name]["error_m"]),
                           f"{(s[a.name] if a.name in ('baseline', 'improved') else s['extra_arms'][a.name])['arrived']}"
                           f"/{len(s['seeds'])}"] for a in e.arms]),
                rp.Table(["setting", "value", "why"], [list(map(str, x)) for x in e.settings]),
                rp.Table(["arm", "gains (from the SIL's configuration of this scenario)"],
                         [[a.label, arm_gains(a.scenario, a.mode)] for a in e.arms]),
                rp.Para("**Finding.** " + _finding(e, s)))
        if e.key == "fig8_slip_negation":
            o = s["odometry_error_m"]
            bs = s["by_floor_side"]
            doc.add(rp.Para(
                f"Odometry error at the end: {_mm(o['baseline'])} mm without, {_mm(o['improved'])} mm "
                f"with the paper's negation ({_pct(o['improvement_pct'])}). DESIGN section 3: when one "
                "wheel slips, two triplets match the gyro exactly (the one without the slipping wheel and "
                "the one without its diagonal partner); the paper's closest-triplet rule then keeps the "
                "first in its order (9)-(12), i.e. excluding V1 = FL, V2 = RL, V3 = RR, V4 = FR, so it "
                "negates a slipping left wheel correctly and a slipping right wheel wrongly (the wrong "
                "triplet carries the whole slip)."),
                rp.Table(["floor", "seeds"] + [a.label for a in e.arms],
                         [["as drawn (patches as listed)", "odd"] + [_mm(bs["as_drawn"][a.name]) for a in e.arms],
                          ["mirrored left <-> right", "even"] + [_mm(bs["mirrored"][a.name]) for a in e.arms]]),
                rp.Para("Final position error (mm) by floor side: where the paper's rule does well and "
                        "where its tie-break works against it."))
        for path, (_, cap) in figs.items():
            if path.startswith(f"figures/{e.key}"):
                doc.add(rp.Figure(path, cap))
    sm = summary["slip_methods"]
    doc.add(rp.Heading("Slip methods on the fig8 runs"),
            rp.Para(f"Source: {sm['source']}."),
            rp.Table(["method", "odometry mode", "odometry error at the end (mm)"],
                     [[m["label"], f"`{m['odometry_mode']}`", _mm(m["error_m"])]
                      for m in sm["methods"].values()]))
    if "figures/slip_methods.png" in figs:
        doc.add(rp.Figure("figures/slip_methods.png", figs["figures/slip_methods.png"][1]))
    b = single_loop_budget(cfg.uart_baud, cfg.rpm_hz)
    doc.add(rp.Heading("Derivation: the single loop's rate on the paper's hardware"),
            rp.Para("The single loop does everything on the ATmega2560 master (16 MHz, soft float) in "
                    "one iteration: read both slaves' encoder counts over the UART, read the gyro, run "
                    "odometry and the position controller, run the four wheel-speed PIDs and send the "
                    "duties. Cycle costs per operation are DESIGN section 6's simavr measurements "
                    f"({', '.join(f'{k} {v}' for k, v in AVR_CYCLES.items())})."),
            rp.Table(["step", "operations", "cycles"],
                     [[st, ", ".join(f"{n} {o}" for o, n in ops.items()), str(c)] for st, ops, c in b["steps"]]
                     + [["total counted", "", str(b["counted_cycles"])],
                        [f"x {b['overhead']:g} overhead (moves, calls, compares, interrupts)", "",
                         f"{b['overhead'] * b['counted_cycles']:.0f} = {1000 * b['compute_s']:.2f} ms"]]),
            rp.Para(f"UART at {cfg.uart_baud} baud, 11 bit times per byte ({1e6 * b['uart_byte_s']:.1f} us): "
                    + ", ".join(f"{k} {v} bytes" for k, v in b["uart_bytes"].items())
                    + f", {1000 * b['uart_s']:.2f} ms per iteration (the two slave lines run in parallel, "
                    f"but the counts must arrive before the computation and the duties leave after it). "
                    f"Gyro: one 32-bit SPI transfer, {1e6 * b['gyro_s']:.0f} us. Period "
                    f"{1000 * b['period_s']:.2f} ms, so at most {b['max_hz']:.0f} Hz; the SIL needs the "
                    f"slaves' {cfg.rpm_hz} Hz tick to be a multiple of the loop rate, so the single loop "
                    f"runs at **{b['rate_hz']} Hz**. The nested loop's master runs its position loop at "
                    f"{cfg.position_hz} Hz (leaving time for the slip negation's extra triplet solves) "
                    f"and the slaves run the wheel-speed PIDs at {cfg.rpm_hz} Hz, which their own "
                    "budget allows (two PIDs and the encoder counting per ATmega32)."))
    doc.add(rp.Heading("Reproduce"),
            rp.Code(f"{meta['command']}\n# one run of any arm, e.g. the fig8 baseline, seed 1:\n"
                    "mecanav run runs/fig8_slip_negation/scenario.toml --mode nested --seed 1 --out /tmp/r"))
    return doc


def scenario_toml(sc: dict) -> str:
    """A scenario dict (the shape :mod:`mecanav.scenario` reads) as TOML text."""
    return outputs.toml_text(sc)


def run_paper(out_dir, seeds: int = DEFAULT_SEEDS, jobs: int | None = None, cfg: PaperConfig | None = None,
              runner=None, command: str | None = None) -> dict:
    """Run every experiment over ``seeds`` seeds and write the report into ``out_dir``.

    Returns ``{"summary": ..., "table": text, "report": path}``. ``runner(scenario, mode, seed)``
    replaces the SIL (tests); it must be picklable when ``jobs > 1``.
    """
    from .errors import InputError

    if not isinstance(seeds, int) or seeds < 1 or seeds > 1000:
        raise InputError("--seeds", seeds, "an integer from 1 to 1000")
    jobs = jobs if jobs is not None else (os.cpu_count() or 1)
    if not isinstance(jobs, int) or jobs < 1 or jobs > 256:
        raise InputError("--jobs", jobs, "an integer from 1 to 256")
    cfg = cfg or PaperConfig()
    exps = experiments(cfg)
    if runner is None:  # validate every scenario before anything runs
        from . import scenario as _sc

        for e in exps:
            for a in e.arms:
                _sc.from_dict(a.scenario).with_overrides(mode=a.mode)
    seed_list = list(range(1, seeds + 1))
    t0 = time.perf_counter()
    with outputs.AtomicDir(out_dir) as tmp:
        js = make_jobs(exps, seed_list, tmp)
        results = run_jobs(js, min(jobs, len(js)), runner)
        for e in exps:
            for a in e.arms:
                p = tmp / "runs" / e.key / a.name
                outputs.write_text(p / "scenario.toml", scenario_toml(a.scenario))
                if e.mirror_even_seeds:
                    outputs.write_text(p / "scenario_mirrored.toml", scenario_toml(mirrored(a.scenario)))
            outputs.write_text(tmp / "runs" / e.key / "scenario.toml", scenario_toml(e.arm("improved").scenario))
        summary = summarize(exps, results, seed_list)
        wall = time.perf_counter() - t0
        meta = {"command": command or f"mecanav paper --out {out_dir} --seeds {seeds} --jobs {jobs}",
                "seeds": seeds, "jobs": jobs, "n_runs": len(results), "wall_time_s": wall,
                "version": __import__("mecanav").__version__}
        summary["meta"] = {"seeds": seed_list, "jobs": jobs, "runs": len(results), "wall_time_s": wall,
                           "ci_method": CI_METHOD, "mecanav_version": meta["version"],
                           "config": dataclasses.asdict(cfg),
                           "single_loop_rate_hz": cfg.single_rate(),
                           "sim_realtime_factor_mean": float(np.nanmean(
                               [r["metrics"].get("sim_realtime_factor", np.nan) for r in results]))}
        figs = figures(exps, results)
        (tmp / "figures").mkdir(exist_ok=True)
        outputs.write_figures(tmp, {p: f for p, (f, _) in figs.items()})
        doc = build_report(exps, summary, figs, cfg, meta)
        outputs.write_text(tmp / "report.md", rp.to_markdown(doc))
        outputs.write_text(tmp / "report.html", rp.to_html(doc))
        outputs.write_json(tmp / "summary.json", summary)
        table = text_table(exps, summary)
    return {"summary": summary, "table": table, "report": Path(out_dir) / "report.md",
            "wall_time_s": wall}
