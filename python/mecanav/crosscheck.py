"""Cross-check of the plant against MuJoCo with explicit rollers (docs/mujoco.md).

The same open-loop duty profiles run through mecanav's plant (``mnp_step``) and through a MuJoCo
model of the same robot built from geometry (:mod:`mecanav.mjcf`: hubs with free-spinning
45-degree rollers, each with its own contact, on floor tiles with their own friction). Both are
driven by the same drive: in MuJoCo each wheel's actuator receives, every MuJoCo step, the shaft
torque of the plant's own motor/gearhead/driver model (``mnp_drive_substep``, the function
``mnp_step`` itself calls) evaluated at MuJoCo's wheel speed; only the mechanics differ.

Compared per profile: RMS difference of chassis speed (planar twist, yaw rate times the wheel
lever lx + ly) and of wheel speed, both as a share of the plant's peak; top acceleration; slip
onset (first time a wheel's contact slips by more than :data:`SLIP_ONSET_MPS` along its roller
axis, s_i = a_i . h_i - r cos(gamma_i) w_i, computed the same way from both engines' chassis and
wheel motion); slip speed on the low-mu patch; creep of gripping wheels.

Run: ``mecanav crosscheck [--out DIR]`` or ``make crosscheck`` (part of ``make bench``).
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from .errors import InputError

#: Goals (docs/mujoco.md): chassis speed RMS on the dry profiles, top acceleration, slip onset.
GOAL_SPEED_RMS = 0.05
GOAL_TOP_ACCEL = 0.10
GOAL_ONSET_S = 0.050
#: A wheel slips once its contact slides faster than this along the roller axis (the plant's
#: validation uses the same threshold for "slips").
SLIP_ONSET_MPS = 0.05
#: Command and log period (the SIL's control period order); the duty is held over it in both.
LOG_DT_S = 0.001
#: Settling time of the MuJoCo model on its contacts before t = 0 (the plant starts settled).
SETTLE_S = 0.2
#: "Top acceleration" is the largest acceleration sustained over this window (the peak of its
#: moving average): the traction- or current-limited plateau the plant's closed-form checks
#: describe. What the window removes is reported as the acceleration ripple (RMS of the
#: 1 ms acceleration about that average): roller handovers and stick-slip, which the plant lacks.
ACCEL_WINDOW_S = 0.100
#: Slip is judged on its moving average over this window (one roller pitch at about 2 m/s), so
#: that a roller handover spike is not taken for the onset of slip.
SLIP_WINDOW_S = 0.025
BATTERY_V = 24.0
#: The plant's contact regularisation in robots/reference.toml (the creep fit scales it).
SLIP_EPS_MPS_REF = 0.01


def trapezoid(level: float, up_s: float, hold_s: float, down_s: float) -> Callable[[float], float]:
    """Duty magnitude: ramp 0 -> level over up_s, hold, ramp back to 0 over down_s, then 0."""
    def f(t: float) -> float:
        if t < up_s:
            return level * t / up_s
        if t < up_s + hold_s:
            return level
        if t < up_s + hold_s + down_s:
            return level * (1.0 - (t - up_s - hold_s) / down_s)
        return 0.0
    return f


def step_then_zero(level: float, hold_s: float) -> Callable[[float], float]:
    return lambda t: level if t < hold_s else 0.0


@dataclass
class Profile:
    name: str
    description: str
    signs: tuple[float, float, float, float]   # per wheel FL, FR, RL, RR
    magnitude: Callable[[float], float]
    duration_s: float
    pose: tuple[float, float, float] = (0.0, 0.0, 0.0)
    dry: bool = True
    patch_wheels: tuple[int, ...] = ()
    hold: tuple[float, float] | None = None   # steady cruise window (s) for the kinematic scale

    def duty(self, t: float) -> list[float]:
        m = self.magnitude(t)
        return [s * m for s in self.signs]


def profiles(short: bool = False) -> list[Profile]:
    """The cross-check's profiles; ``short``: the first 0.6 s of straight and strafe (the test)."""
    if short:
        up = trapezoid(0.4, 1.0, 0.8, 0.6)
        return [Profile("straight", "ramp to duty 0.4 (first 0.6 s)", (1, 1, 1, 1), up, 0.6),
                Profile("strafe", "strafe left, ramp to duty 0.4 (first 0.6 s)", (-1, 1, 1, -1), up, 0.6)]
    trap = trapezoid(0.4, 1.0, 0.8, 0.6)
    return [
        Profile("straight", "ramp to duty 0.4 in 1 s, hold 0.8 s, ramp down 0.6 s", (1, 1, 1, 1), trap, 2.6, hold=(1.3, 1.8)),
        Profile("strafe", "the same, strafing left", (-1, 1, 1, -1), trap, 2.6, hold=(1.3, 1.8)),
        Profile("diagonal", "the same on FR and RL only (front-left diagonal)", (0, 1, 1, 0), trap, 2.6, hold=(1.3, 1.8)),
        Profile("spin", "the same, turning on the spot (counter-clockwise)", (-1, 1, -1, 1), trap, 2.6,
                hold=(1.3, 1.8)),
        Profile("hard", "duty step 1.0 for 0.6 s (traction limit), then 0 (short brake)", (1, 1, 1, 1),
                step_then_zero(1.0, 0.6), 1.0),
        Profile("patch-wheel", "FL starts on a 0.3 m mu 0.15 patch, RL crosses it; ramp to 0.5 in 1 s",
                (1, 1, 1, 1), trapezoid(0.5, 1.0, 0.6, 0.0), 1.6, pose=(0.0, 3.0, 0.0), dry=False,
                patch_wheels=(0, 2)),
        Profile("patch-side", "both left wheels cross a 1 m mu 0.15 patch while accelerating; ramp to 0.6 in 1.5 s",
                (1, 1, 1, 1), trapezoid(0.6, 1.5, 0.3, 0.0), 1.8, pose=(0.0, 6.0, 0.0), dry=False,
                patch_wheels=(0, 2)),
    ]


@dataclass
class Trace:
    """Time series of one run: robot-frame chassis twist, field-frame velocity, wheel speeds,
    slip along each roller axis, floor mu under each wheel (from the plant's map), pose."""
    t: np.ndarray
    twist: np.ndarray      # (n, 3): u, v (m/s), omega (rad/s)
    vel_field: np.ndarray  # (n, 2)
    wheel: np.ndarray      # (n, 4) rad/s
    slip: np.ndarray       # (n, 4) m/s
    mu: np.ndarray         # (n, 4)
    pose: np.ndarray       # (n, 3)
    wall_s: float = 0.0
    mj_wall_s: float = 0.0
    mj_cpu_s: float = 0.0


def reference_params(robot="reference"):
    """The robot's parameters with the unit-to-unit spread off (both engines get the nominal
    robot) and without encoder edge times (not needed)."""
    from .robot import load_robot, set_param

    p = load_robot(robot)
    for k in ("spread.wheel_radius", "spread.motor_constants", "spread.friction"):
        set_param(p, k, 0.0)
    set_param(p, "sim.record_edges", 0)
    return p


def _geometry(params):
    from .robot import get_param

    lx, ly = get_param(params, "robot.lx_m"), get_param(params, "robot.ly_m")
    gam = [get_param(params, f"robot.roller_angle_{w}_rad") for w in ("fl", "fr", "rl", "rr")]
    pos = [(lx, ly), (lx, -ly), (-lx, ly), (-lx, -ly)]
    return pos, gam, get_param(params, "robot.wheel_radius_m"), get_param(params, "gear.ratio")


def slip_from_motion(twist: np.ndarray, wheel: np.ndarray, params) -> np.ndarray:
    """Contact slip along each roller axis, s_i = r cos(gamma_i) (w_ik,i - w_i), from the chassis
    twist (n, 3) and wheel speeds (n, 4): w_ik is the core's inverse kinematics (kinematics.h),
    which is the no-slip condition of the plant's contact (docs/plant.md)."""
    from .kinematics import Kinematics, WheelGeometry

    pos, gam, r, _ = _geometry(params)
    kin = Kinematics([WheelGeometry(x, y, 0.0, g, r) for (x, y), g in zip(pos, gam)])
    w_ik = twist @ kin.inverse_matrix.T
    return r * np.cos(np.asarray(gam))[None, :] * (w_ik - wheel)


def _mu_under(floor_c, pose, pos):
    from . import _native as n

    c, s = math.cos(pose[2]), math.sin(pose[2])
    out = []
    mu = n.ffi.new("double *")
    for (xi, yi) in pos:
        n.lib.mnp_floor_mu_at(floor_c, pose[0] + c * xi - s * yi, pose[1] + s * xi + c * yi, mu)
        out.append(mu[0])
    return out


def _trace(rows, wall):
    a = np.array(rows, dtype=float)
    return Trace(t=a[:, 0], twist=a[:, 1:4], vel_field=a[:, 4:6], wheel=a[:, 6:10], slip=a[:, 10:14],
                 mu=a[:, 14:18], pose=a[:, 18:21], wall_s=wall)


def run_plant(profile: Profile, params, floor) -> Trace:
    """The profile through mecanav's plant (duty held over each LOG_DT_S)."""
    from .plant import Plant
    from .robot import floor_from_dict

    pos, gam, r, _ = _geometry(params)
    fl = floor_from_dict(floor)
    pl = Plant(params=params, floor=fl, seed=0, pose=profile.pose)
    st = pl.state
    n = int(round(profile.duration_s / LOG_DT_S))
    rows = []
    t0 = time.perf_counter()

    def record(t):
        tw = (st.body_vx_mps, st.body_vy_mps, st.omega_radps)
        wh = [st.wheel_speed_radps[i] for i in range(4)]
        pose = (st.pose.x_m, st.pose.y_m, st.pose.theta_rad)
        rows.append((t, *tw, st.vx_mps, st.vy_mps, *wh, *[st.slip_mps[i] for i in range(4)],
                     *_mu_under(fl, pose, pos), *pose))

    record(0.0)
    for k in range(n):
        pl.step(profile.duty(k * LOG_DT_S), LOG_DT_S, battery_v=BATTERY_V)
        record((k + 1) * LOG_DT_S)
    return _trace(rows, time.perf_counter() - t0)


class MujocoRobot:
    """The MJCF model of ``params`` on ``floor`` with the plant's drive on each wheel actuator."""

    def __init__(self, params, floor, xml: str | None = None):
        try:
            import mujoco
        except ImportError as exc:
            from .errors import MecanavError

            raise MecanavError("the cross-check needs the mujoco package (pip install 'mecanav[crosscheck]'; "
                               f"make setup installs it): {exc}") from exc

        from . import _native as nat
        from . import mjcf
        from .plant import Plant

        self.mj = mujoco
        self.params = params
        self.xml = xml if xml is not None else mjcf.generate(params, floor)
        self.model = mujoco.MjModel.from_xml_string(self.xml)
        self.data = mujoco.MjData(self.model)
        self.pos, self.gam, self.r, self.ratio = _geometry(params)
        m = self.model
        jid = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, f"wheel_{w}") for w in mjcf.WHEELS]
        self.wheel_dof = [int(m.jnt_dofadr[j]) for j in jid]
        self.act = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, f"motor_{w}") for w in mjcf.WHEELS]
        # the drive: a plant object whose motors, gearheads and drivers alone are used
        self._ffi, self._lib = nat.ffi, nat.lib
        self.bank = Plant(params=params, seed=0)
        self._inp = nat.ffi.new("mnp_motor_input_t *")
        self._tq = nat.ffi.new("double *")
        self.h = float(m.opt.timestep)
        # rolling resistance on the rollers: geom -> roller dof
        from .robot import get_param

        self.c_rr = float(get_param(params, "robot.rolling_resistance"))
        self.eps = float(get_param(params, "sim.slip_eps_mps"))
        self.geom_dof = np.full(m.ngeom, -1, dtype=int)
        for g in range(m.ngeom):
            name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, int(m.geom_bodyid[g])) or ""
            if name.startswith("roller_"):
                self.geom_dof[g] = int(m.jnt_dofadr[m.body_jntadr[m.geom_bodyid[g]]])
        self.mj_wall_s = 0.0
        self.mj_cpu_s = 0.0

    def reset(self, pose=(0.0, 0.0, 0.0)):
        from .plant import Plant

        mj, m, d = self.mj, self.model, self.data
        mj.mj_resetData(m, d)
        d.qpos[0], d.qpos[1] = pose[0], pose[1]
        d.qpos[3:7] = (math.cos(0.5 * pose[2]), 0.0, 0.0, math.sin(0.5 * pose[2]))
        mj.mj_forward(m, d)
        self.bank = Plant(params=self.params, seed=0)
        for _ in range(int(round(SETTLE_S / self.h))):
            self.step_drive([0.0] * 4)
        self.bank = Plant(params=self.params, seed=0)  # the drive starts at rest, like the plant
        self.mj_wall_s = 0.0
        self.mj_cpu_s = 0.0

    def step_drive(self, duty: Sequence[float]) -> None:
        """One MuJoCo step with the plant's drive on every wheel at the step's start speed."""
        d, lib, inp, tq = self.data, self._lib, self._inp, self._tq
        for i in range(4):
            du = float(duty[i])
            inp.pwm_duty = abs(du)
            inp.dir = 1 if du >= 0.0 else 0
            inp.brake = 0
            st = lib.mnp_drive_substep(self.bank.state, i, inp, BATTERY_V, d.qvel[self.wheel_dof[i]] * self.ratio,
                                       self.h, tq)
            if st != 0:
                raise InputError("duty", list(duty), "each in [-1, 1]",
                                 self._ffi.string(lib.mn_status_str(st)).decode())
            d.ctrl[self.act[i]] = tq[0]
        self._rolling_resistance()
        t0, c0 = time.perf_counter(), time.process_time()
        self.mj.mj_step(self.model, d)
        self.mj_wall_s += time.perf_counter() - t0
        self.mj_cpu_s += time.process_time() - c0

    def _rolling_resistance(self) -> None:
        """Torque on each loaded roller: the plant's rolling resistance law along the roller's
        free direction, -c_rr N rho sgn_eps(rho w_r), with N that roller's contact normal force
        (last step's contacts), rho the distance of the contact from the roller axis and rho w_r
        the roller surface speed (the hub's speed along b_i when the roller rolls)."""
        d = self.data
        d.qfrc_applied[:] = 0.0
        nc = d.ncon
        if nc == 0:
            return
        con = d.contact
        g = np.asarray(con.geom[:nc])
        # each contact is a roller against a floor tile, in either order
        rg = np.where(self.geom_dof[g[:, 1]] >= 0, g[:, 1], g[:, 0])
        dof = self.geom_dof[rg]
        ok = dof >= 0
        if not ok.any():
            return
        rg, dof = rg[ok], dof[ok]
        normal = d.efc_force[np.asarray(con.efc_address[:nc])[ok]]
        axis = d.geom_xmat[rg][:, [0, 3, 6]]            # roller axis (body x) in the world
        rel = np.asarray(con.pos[:nc])[ok] - d.geom_xpos[rg]
        rho = np.linalg.norm(rel - np.sum(rel * axis, axis=1)[:, None] * axis, axis=1)
        vs = rho * d.qvel[dof]
        tq = -self.c_rr * normal * rho * vs / np.sqrt(vs * vs + self.eps * self.eps)
        np.add.at(d.qfrc_applied, dof, tq)

    def state(self):
        """(robot-frame twist, field velocity, wheel speeds, pose) of the chassis now."""
        d = self.data
        qw, qx, qy, qz = d.qpos[3:7]
        th = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
        R = np.empty(9)
        self.mj.mju_quat2Mat(R, d.qpos[3:7])
        wz = float(R[6:9] @ d.qvel[3:6])  # world-frame yaw rate (free joint: angular in body frame)
        vx, vy = float(d.qvel[0]), float(d.qvel[1])
        c, s = math.cos(th), math.sin(th)
        tw = (c * vx + s * vy, -s * vx + c * vy, wz)
        wh = [float(d.qvel[j]) for j in self.wheel_dof]
        return tw, (vx, vy), wh, (float(d.qpos[0]), float(d.qpos[1]), th)


def run_mujoco(profile: Profile, robot: MujocoRobot, floor) -> Trace:
    from .robot import floor_from_dict

    fl = floor_from_dict(floor)
    robot.reset(profile.pose)
    per = int(round(LOG_DT_S / robot.h))
    if abs(per * robot.h - LOG_DT_S) > 1e-12:
        raise InputError("mjcf timestep", robot.h, f"a divisor of the log period {LOG_DT_S} s")
    n = int(round(profile.duration_s / LOG_DT_S))
    rows = []
    t0 = time.perf_counter()
    robot.mj_wall_s = robot.mj_cpu_s = 0.0

    def record(t):
        tw, vf, wh, pose = robot.state()
        rows.append((t, *tw, *vf, *wh, 0.0, 0.0, 0.0, 0.0, *_mu_under(fl, pose, robot.pos), *pose))

    record(0.0)
    for k in range(n):
        duty = profile.duty(k * LOG_DT_S)
        for _ in range(per):
            robot.step_drive(duty)
        record((k + 1) * LOG_DT_S)
    tr = _trace(rows, time.perf_counter() - t0)
    tr.slip = slip_from_motion(tr.twist, tr.wheel, robot.params)
    tr.mj_wall_s = robot.mj_wall_s
    tr.mj_cpu_s = robot.mj_cpu_s
    return tr


# ---- metrics ------------------------------------------------------------------------------------

def _smooth(x: np.ndarray, n: int) -> np.ndarray:
    if n <= 1:
        return x
    k = np.ones(n) / n
    pad = n // 2
    xp = np.pad(x, ((pad, n - 1 - pad),) + ((0, 0),) * (x.ndim - 1), mode="edge")
    return np.apply_along_axis(lambda c: np.convolve(c, k, mode="valid"), 0, xp)


def _window(seconds: float) -> int:
    return max(1, int(round(seconds / LOG_DT_S)))


def acceleration(tr: Trace, lever_m: float) -> tuple[float, float]:
    """(top, ripple): the largest magnitude of the ACCEL_WINDOW_S moving average of
    d/dt (vx, vy, lever * omega), and the RMS of the 1 ms acceleration about that average."""
    v = np.column_stack([tr.vel_field, lever_m * tr.twist[:, 2]])
    a = np.gradient(v, tr.t, axis=0)
    n = _window(ACCEL_WINDOW_S)
    am = _smooth(a, n)
    # only windows that lie inside the run (no padding at the ends)
    inner = am[n // 2: len(am) - (n - 1 - n // 2)]
    top = float(np.max(np.linalg.norm(inner, axis=1)))
    ripple = float(np.sqrt(np.mean(np.sum((a - am) ** 2, axis=1))))
    return top, ripple


def slip_onset(tr: Trace) -> tuple[float | None, int | None]:
    """(time, wheel) of the first SLIP_WINDOW_S-averaged |slip| above SLIP_ONSET_MPS, or (None, None)."""
    over = np.abs(_smooth(tr.slip, _window(SLIP_WINDOW_S))) > SLIP_ONSET_MPS
    if not over.any():
        return None, None
    k = int(np.argmax(over.any(axis=1)))
    return float(tr.t[k]), int(np.argmax(over[k]))


def patch_slip(tr: Trace, wheels: Sequence[int], dry_mu: float) -> float | None:
    """Mean |slip| of the given wheels over the samples where they are on a low-mu patch."""
    vals = [np.abs(tr.slip[tr.mu[:, i] < dry_mu, i]) for i in wheels]
    vals = [v for v in vals if v.size]
    return float(np.mean(np.concatenate(vals))) if vals else None


def creep(tr: Trace, dry_mu: float) -> float | None:
    """Creep of gripping wheels: per wheel, the mean (signed) slip over the samples where it grips
    on the dry floor (averaged slip below SLIP_ONSET_MPS) while the chassis speeds up by more
    than 0.5 m/s^2 (the wheels carry traction force, all in the same sense); the mean of its
    magnitude over the wheels. The signed mean is what adds up to a distance error; the roller
    ripple averages out."""
    speed = np.linalg.norm(_smooth(tr.vel_field, _window(ACCEL_WINDOW_S)), axis=1)
    busy = np.gradient(speed, tr.t) > 0.5
    sm = _smooth(tr.slip, _window(SLIP_WINDOW_S))
    vals = []
    for i in range(4):
        mask = busy & (tr.mu[:, i] >= dry_mu) & (np.abs(sm[:, i]) < SLIP_ONSET_MPS)
        if mask.sum() >= 50:
            vals.append(abs(float(np.mean(tr.slip[mask, i]))))
    return float(np.mean(vals)) if vals else None


def kinematic_scale(tr: Trace, profile: Profile, params) -> float | None:
    """|twist| / |forward kinematics of the wheel speeds| (yaw rate times lx + ly) over the
    profile's cruise window: 1 for wheels that roll as the plant's kinematics say."""
    if profile.hold is None:
        return None
    from .kinematics import Kinematics, WheelGeometry
    from .robot import get_param

    pos, gam, r, _ = _geometry(params)
    kin = Kinematics([WheelGeometry(x, y, 0.0, g, r) for (x, y), g in zip(pos, gam)])
    lever = get_param(params, "robot.lx_m") + get_param(params, "robot.ly_m")
    sel = (tr.t >= profile.hold[0]) & (tr.t <= profile.hold[1])
    scale = np.array([1.0, 1.0, lever])
    fk = (tr.wheel[sel] @ kin.forward_matrix.T) * scale
    tw = tr.twist[sel] * scale
    return float(np.mean(np.linalg.norm(tw, axis=1)) / np.mean(np.linalg.norm(fk, axis=1)))


@dataclass
class Row:
    profile: str
    description: str
    dry: bool
    speed_rms: float           # share of the plant's peak
    wheel_rms: float
    accel_plant: float
    accel_mujoco: float
    ripple_plant: float
    ripple_mujoco: float
    onset_plant: float | None
    onset_mujoco: float | None
    onset_wheel_plant: int | None
    onset_wheel_mujoco: int | None
    patch_slip_plant: float | None
    patch_slip_mujoco: float | None
    creep_plant: float | None
    creep_mujoco: float | None
    kin_scale_plant: float | None    # chassis speed / forward kinematics of the wheel speeds, cruise
    kin_scale_mujoco: float | None
    duration_s: float
    mujoco_rtf: float          # simulated / wall time of the co-simulation (MuJoCo + drive + Python)
    mujoco_step_rtf: float     # simulated / wall time inside mj_step alone
    plant_rtf: float           # the same for the plant run (through Python, 1 ms steps)
    mujoco_step_cpu_rtf: float  # simulated / CPU time inside mj_step (load-independent)
    verdicts: dict = field(default_factory=dict)

    @property
    def accel_diff(self) -> float:
        return (self.accel_mujoco - self.accel_plant) / self.accel_plant

    def judge(self) -> dict:
        v = {}
        if self.dry:
            v["speed"] = self.speed_rms <= GOAL_SPEED_RMS
        v["accel"] = abs(self.accel_diff) <= GOAL_TOP_ACCEL
        if self.onset_plant is not None or self.onset_mujoco is not None:
            v["onset"] = (self.onset_plant is not None and self.onset_mujoco is not None
                          and abs(self.onset_mujoco - self.onset_plant) <= GOAL_ONSET_S)
        self.verdicts = v
        return v


def compare(profile: Profile, a: Trace, b: Trace, params, rtf: float, rtf_mj: float = float("nan"),
            rtf_plant: float = float("nan"), rtf_mj_cpu: float = float("nan")) -> Row:
    from .robot import get_param

    lever = get_param(params, "robot.lx_m") + get_param(params, "robot.ly_m")
    dry_mu = get_param(params, "robot.floor_mu")
    ta = np.column_stack([a.twist[:, :2], lever * a.twist[:, 2]])
    tb = np.column_stack([b.twist[:, :2], lever * b.twist[:, 2]])
    peak = float(np.max(np.linalg.norm(ta, axis=1)))
    speed_rms = float(np.sqrt(np.mean(np.sum((tb - ta) ** 2, axis=1)))) / peak
    wpeak = float(np.max(np.abs(a.wheel)))
    wheel_rms = float(np.sqrt(np.mean((b.wheel - a.wheel) ** 2))) / wpeak
    oa, wa = slip_onset(a)
    ob, wb = slip_onset(b)
    acc_a, rip_a = acceleration(a, lever)
    acc_b, rip_b = acceleration(b, lever)
    row = Row(profile.name, profile.description, profile.dry, speed_rms, wheel_rms,
              acc_a, acc_b, rip_a, rip_b, oa, ob, wa, wb,
              patch_slip(a, profile.patch_wheels, dry_mu) if profile.patch_wheels else None,
              patch_slip(b, profile.patch_wheels, dry_mu) if profile.patch_wheels else None,
              creep(a, dry_mu), creep(b, dry_mu), kinematic_scale(a, profile, params),
              kinematic_scale(b, profile, params), profile.duration_s, rtf, rtf_mj, rtf_plant, rtf_mj_cpu)
    row.judge()
    return row


def run(names: Sequence[str] | None = None, short: bool = False, robot="reference", floor=None,
        keep_traces: bool = False):
    """Run the profiles (all, or those named) in both engines; returns (rows, traces)."""
    from . import mjcf

    profs = profiles(short)
    known = [p.name for p in profs]
    for nme in names or []:
        if nme not in known:
            raise InputError("profile", nme, ", ".join(known))
    if names:
        profs = [p for p in profs if p.name in names]
    params = reference_params(robot)
    floor = mjcf.REFERENCE_FLOOR if floor is None else floor
    mjr = MujocoRobot(params, floor)
    rows, traces = [], {}
    for p in profs:
        a = run_plant(p, params, floor)
        b = run_mujoco(p, mjr, floor)
        rows.append(compare(p, a, b, params, p.duration_s / b.wall_s, p.duration_s / b.mj_wall_s,
                            p.duration_s / a.wall_s, p.duration_s / b.mj_cpu_s))
        if keep_traces:
            traces[p.name] = (a, b)
    return rows, traces


# ---- report -------------------------------------------------------------------------------------

_WHEEL = ("FL", "FR", "RL", "RR")


def _ms(x):
    return "-" if x is None else f"{1000 * x:.0f} ms"


def _onset(t, w):
    return "none" if t is None else f"{1000 * t:.0f} ms {_WHEEL[w]}"


def _mm(x):
    return "-" if x is None else f"{1000 * x:.1f}"


def _mark(ok):
    return "met" if ok else "MISSED"


def format_table(rows: Sequence[Row]) -> str:
    head = ("| profile | chassis speed RMS | wheel speed RMS | top accel plant / MuJoCo (diff) | "
            "accel ripple plant / MuJoCo | slip onset plant / MuJoCo | patch slip mm/s plant / MuJoCo | "
            "creep mm/s plant / MuJoCo |")
    out = [head, "|" + "---|" * 8]
    for r in rows:
        v = r.verdicts
        sp = f"{100 * r.speed_rms:.1f} %" + (f" ({_mark(v['speed'])})" if "speed" in v else " (no goal: patch)")
        ac = f"{r.accel_plant:.2f} / {r.accel_mujoco:.2f} m/s^2 ({100 * r.accel_diff:+.1f} %, {_mark(v['accel'])})"
        if "onset" in v:
            on = f"{_onset(r.onset_plant, r.onset_wheel_plant)} / {_onset(r.onset_mujoco, r.onset_wheel_mujoco)}"
            if r.onset_plant is not None and r.onset_mujoco is not None:
                on += f" ({1000 * (r.onset_mujoco - r.onset_plant):+.0f} ms, {_mark(v['onset'])})"
            else:
                on += " (MISSED: only one slips)"
        else:
            on = "no slip in either"
        ps = "-" if r.patch_slip_plant is None else f"{_mm(r.patch_slip_plant)} / {_mm(r.patch_slip_mujoco)}"
        cr = f"{_mm(r.creep_plant)} / {_mm(r.creep_mujoco)}"
        rp = f"{r.ripple_plant:.2f} / {r.ripple_mujoco:.2f} m/s^2"
        out.append(f"| {r.profile} | {sp} | {100 * r.wheel_rms:.1f} % | {ac} | {rp} | {on} | {ps} | {cr} |")
    return "\n".join(out)


#: Why a goal is missed, from the analysis in docs/mujoco.md, by (profile, goal); a miss without
#: an entry is printed as unexplained.
REASONS = {
    ("patch-wheel", "onset"): "MuJoCo's wheel on the patch reaches mu N about 50 ms before the plant's "
                              "(same load), but its sliding grows slowly until the first roller "
                              "handover (wheel angle pi/12); with a pyramidal friction cone it slips "
                              "17 ms before the plant: the onset on a patch is contact-model dependent "
                              "by about +-60 ms (docs/mujoco.md)",
}


def format_report(rows: Sequence[Row]) -> str:
    """The table, the real-time factors and the reason for each missed goal."""
    out = [format_table(rows), ""]
    sim = sum(r.duration_s for r in rows)
    out.append("real-time factor (simulated / wall time, this machine): MuJoCo mj_step alone "
               f"{_rtf(rows, 'mujoco_step_rtf')} (per CPU second {_rtf(rows, 'mujoco_step_cpu_rtf')}); co-simulation with the plant's drive through cffi "
               f"{_rtf(rows, 'mujoco_rtf')}; the plant through Python {_rtf(rows, 'plant_rtf')} "
               f"({sim:.1f} s simulated per engine)")
    ks = [r for r in rows if r.kin_scale_mujoco is not None]
    if ks:
        out.append("kinematic scale at cruise (chassis speed / forward kinematics of the wheel speeds), "
                   "plant / MuJoCo: " + ", ".join(f"{r.profile} {r.kin_scale_plant:.4f} / {r.kin_scale_mujoco:.4f}"
                                                  for r in ks))
    for nme, what in (("straight", "the straight ramp (about a third of the grip)"),
                      ("hard", "the hard step (rear wheels at 80 % of their grip)")):
        st = next((r for r in rows if r.profile == nme and r.creep_plant and r.creep_mujoco), None)
        if st is not None:
            out.append(f"creep of gripping wheels on {what}: plant {1000 * st.creep_plant:.2f} mm/s, "
                       f"MuJoCo {1000 * st.creep_mujoco:.2f} mm/s: the plant would match with slip_eps_mps = "
                       f"{SLIP_EPS_MPS_REF * st.creep_mujoco / st.creep_plant:.4f} (its creep is proportional to it)")
    misses = [(r.profile, k) for r in rows for k, ok in r.verdicts.items() if not ok]
    names = {"speed": f"chassis speed within {100 * GOAL_SPEED_RMS:.0f} % RMS",
             "accel": f"top acceleration within {100 * GOAL_TOP_ACCEL:.0f} %",
             "onset": f"slip onset within {1000 * GOAL_ONSET_S:.0f} ms"}
    if not misses:
        out.append("every goal met")
    for prof, k in misses:
        out.append(f"missed: {prof}, {names[k]}: {REASONS.get((prof, k), 'not explained (new result)')}")
    return "\n".join(out)


def _rtf(rows, attr) -> str:
    v = [getattr(r, attr) for r in rows]
    return f"{min(v):.2f}-{max(v):.2f}"


def plot(traces, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(traces)
    fig, axes = plt.subplots(len(names), 2, figsize=(12, 2.6 * len(names)), squeeze=False)
    for k, nme in enumerate(names):
        a, b = traces[nme]
        ax = axes[k][0]
        for j, lab in enumerate(("u", "v", "omega")):
            ax.plot(a.t, a.twist[:, j], color=f"C{j}", label=f"{lab} plant")
            ax.plot(b.t, b.twist[:, j], color=f"C{j}", ls="--", label=f"{lab} MuJoCo")
        ax.set_title(f"{nme}: chassis (m/s, rad/s)")
        ax.legend(fontsize=6, ncol=3)
        ax = axes[k][1]
        for i in range(4):
            ax.plot(a.t, a.slip[:, i], color=f"C{i}", label=f"{_WHEEL[i]} plant")
            ax.plot(b.t, b.slip[:, i], color=f"C{i}", ls="--", label=f"{_WHEEL[i]} MuJoCo")
        ax.set_title(f"{nme}: slip along the roller axis (m/s)")
        ax.legend(fontsize=6, ncol=4)
    for ax in axes[-1]:
        ax.set_xlabel("t (s)")
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


def write(rows: Sequence[Row], traces, out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    (out / "crosscheck.md").write_text(format_report(rows) + "\n")
    data = {"goals": {"speed_rms": GOAL_SPEED_RMS, "top_accel": GOAL_TOP_ACCEL, "onset_s": GOAL_ONSET_S},
            "rows": [{k: getattr(r, k) for k in r.__dataclass_fields__} | {"accel_diff": r.accel_diff}
                     for r in rows]}
    (out / "crosscheck.json").write_text(json.dumps(data, indent=1) + "\n")
    if traces:
        plot(traces, out / "crosscheck.png")
