"""The experiments of the reproduction: every setting (:class:`PaperConfig`), each experiment's
arms and scenarios, its error definition and the reason for every value (:func:`experiments`).

Fairness rules kept here: both arms of a comparison use the same scenario (robot, floor, route,
speeds, rates, noise) and the same seeds, so the same unit-to-unit spread and sensor noise; only the
controller mode differs.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field

from .budget import single_loop_budget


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
    #: traction experiment (not in the paper): the uniformly slippery floor of the traction goals
    traction_length_m: float = 4.0
    traction_speed_mps: float = 2.0
    traction_accel_mps2: float = 4.0
    traction_mu: float = 0.3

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
    #: the physical optimum time of the route (traction experiment: the floor's bound, s)
    optimum_time_s: float | None = None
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
    from .. import _native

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
        ("robot", cfg.robot, "the reference robot of docs/plant.md (20 kg, maxon RE 40 with 15:1 "
         "gearhead, 152 mm wheels, LMD18200 drivers, ADXRS450 gyro); the paper's robot as far as it "
         "is described, the rest are documented assumptions in the robot file"),
        ("floor mu", f"{cfg.floor_mu:g}", "an ordinary indoor floor (docs/plant.md); the paper "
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
             "the slippery range of docs/plant.md (0.15-0.3, a wet or dusty tile) where the robot "
             "accelerates and "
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
    L, v, a_ask, mu = cfg.traction_length_m, cfg.traction_speed_mps, cfg.traction_accel_mps2, cfg.traction_mu
    st_off = _scenario(cfg, "traction_control", L, v, a_ask, mode="nested-slip")
    st_off["floor"]["mu"] = mu
    st_off["duration_s"] = round(L / v + v / (0.5 * _traction_mps2(mu)) + cfg.settle_margin_s, 3)
    st_on = copy.deepcopy(st_off)
    st_on["controller"]["traction"] = True
    a_floor = _traction_mps2(mu)
    t_opt = L / v + v / a_floor if L >= v * v / a_floor else 2 * math.sqrt(L / a_floor)
    exps.append(Experiment(
        key="traction_control", title="Traction control: slip-limited wheel loops and grip-aware limits (not in the paper)",
        paper_figure="-", paper_improvement_pct=None, error="final_m",
        error_text="final position error (true end position to the goal); slip distance (the integral of "
                   "|slip| over the run, summed over the wheels, from the plant) and time to arrive beside it",
        arms=[Arm("baseline", "nested + mecanav's identifier, no traction control", "nested-slip", st_off),
              Arm("improved", "nested + mecanav's identifier + traction control", "nested-slip", st_on)],
        goal=(L, 0.0, 0.0), optimum_time_s=t_opt,
        conditions=(f"straight {L:g} m at {v:g} m/s asking {a_ask:g} m/s^2 on a uniform mu {mu:g} floor "
                    f"(it holds 0.71 mu g = {a_floor:.2f} m/s^2 straight ahead)"),
        settings=[
            ("floor", f"uniform mu {mu:g}", "every wheel slips at once: the case the slip identifier "
             "cannot help with (it needs a gripping wheel to compare against)"),
            ("acceleration asked", f"{a_ask:g} m/s^2", f"about twice what the floor gives ({a_floor:.2f} "
             "m/s^2, docs/derivations/traction.md): a user who does not know the floor"),
            ("traction control", "controller.traction = true, robots/controller.toml [traction]",
             "the slaves' slip-limited wheel loops and the master's grip estimate; mu is not given to it"),
            ("physical optimum", f"{t_opt:.2f} s", "the route driven at the floor's 0.71 mu g on "
             "acceleration and braking (L / v + v / a)"),
        ]))
    return exps


#: (summary key, label, mecanav.odometry mode) of the compared odometry methods.
SLIP_METHODS = [
    ("wheels", "wheels only (least squares, heading from the wheels)", "wheels"),
    ("lsq_gyro", "least squares + gyro heading (WPILib's way)", "lsq-gyro"),
    ("paper_triplet", "the paper's triplet rule", "paper-triplet"),
    ("slip_id", "mecanav's wheel-naming identifier", "slip-id"),
]

