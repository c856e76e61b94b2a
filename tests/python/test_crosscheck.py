"""The MuJoCo cross-check (docs/mujoco.md): the model file against the robot file, the model's
geometry through MuJoCo's own computations, the drive function against the plant, the metrics on
traces with known answers, and a short straight and strafe agreeing in both engines."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import mujoco  # the test extra (pyproject.toml) installs it: make setup

from mecanav import crosscheck as cc
from mecanav import mjcf
from mecanav.plant import Plant
from mecanav.robot import default_params, get_param, load_robot, set_param

ROOT = Path(__file__).resolve().parents[2]
MODEL = ROOT / "plant" / "mujoco" / "mecanum.xml"
WHEELS = ("fl", "fr", "rl", "rr")


@pytest.fixture(scope="module")
def model():
    return mujoco.MjModel.from_xml_path(str(MODEL))


def test_model_file_is_the_generated_one():
    """plant/mujoco/mecanum.xml is what the generator makes from robots/reference.toml
    (rewrite it with python -m mecanav.mjcf --out plant/mujoco/mecanum.xml)."""
    assert MODEL.read_text() == mjcf.generate(load_robot("reference"))


def test_viewer_module_imports():
    """python -m mujoco.viewer --mjcf=plant/mujoco/mecanum.xml needs a display; its module must
    at least import here (headless)."""
    import mujoco.viewer  # noqa: F401

    assert hasattr(mujoco.viewer, "launch")


def test_model_matches_robot_file(model):
    """Mass, CG height, yaw inertia, wheel positions, wheel inertia, armature, gear and roller
    angles as MuJoCo computes them from the file, against robots/reference.toml."""
    p = load_robot("reference")
    d = mujoco.MjData(model)
    mujoco.mj_forward(model, d)
    ch = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "chassis")
    assert model.body_subtreemass[ch] == pytest.approx(get_param(p, "robot.mass_kg"), rel=1e-9)
    com = d.subtree_com[ch]
    assert com[2] == pytest.approx(get_param(p, "robot.cg_height_m"), abs=1e-9)
    assert abs(com[0]) < 1e-9 and abs(com[1]) < 1e-9
    # inertia of the whole robot about the vertical through its CG, from every body's mass,
    # principal inertia and pose
    izz = 0.0
    for b in range(1, model.nbody):
        r = d.xipos[b] - com
        rot = d.ximat[b].reshape(3, 3)
        izz += model.body_mass[b] * (r[0] ** 2 + r[1] ** 2) + (rot[2] ** 2) @ model.body_inertia[b]
    assert izz == pytest.approx(get_param(p, "robot.yaw_inertia_kgm2"), rel=1e-6)
    lx, ly = get_param(p, "robot.lx_m"), get_param(p, "robot.ly_m")
    n = get_param(p, "gear.ratio")
    arm = (get_param(p, "motor.rotor_inertia_kgm2") + get_param(p, "gear.inertia_kgm2")) * n * n
    for i, w in enumerate(WHEELS):
        hub = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"hub_{w}")
        assert d.xpos[hub][:2] == pytest.approx([lx if i < 2 else -lx, ly if i % 2 == 0 else -ly], abs=1e-12)
        # wheel (hub and rollers) inertia about its axle through the hub centre
        axle = np.array([0.0, 1.0, 0.0])
        iw = 0.0
        for b in range(model.nbody):
            if b == hub or model.body_parentid[b] == hub:
                r = d.xipos[b] - d.xpos[hub]
                rot = d.ximat[b].reshape(3, 3)
                iw += model.body_mass[b] * (r @ r - (r @ axle) ** 2) + ((rot.T @ axle) ** 2) @ model.body_inertia[b]
        assert iw == pytest.approx(get_param(p, "robot.wheel_inertia_kgm2"), rel=1e-6)
        j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"wheel_{w}")
        assert model.dof_armature[model.jnt_dofadr[j]] == pytest.approx(arm, rel=1e-9)
        a = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, f"motor_{w}")
        assert model.actuator_gear[a][0] == pytest.approx(n)
        # the bottom roller's axis is the roller angle's direction a_i in the floor plane
        g = get_param(p, f"robot.roller_angle_{w}_rad")
        rb = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"roller_{w}0")
        axis = d.xmat[rb].reshape(3, 3)[:, 0]
        assert axis == pytest.approx([math.cos(g), math.sin(g), 0.0], abs=1e-9)


def test_roller_envelope_is_the_wheel_circle(model):
    """MuJoCo's own distance between the rollers and the floor, as a wheel turns through one
    roller pitch with the chassis held at axle height r: within the stated ripple of zero (the
    rollers' envelope is the wheel circle of radius r)."""
    d = mujoco.MjData(model)
    r = get_param(default_params(), "robot.wheel_radius_m")
    ripple = mjcf.roller_ripple_m(r, math.pi / 4)
    assert ripple < 25e-6
    tile = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "tile0")
    j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "wheel_fl")
    hub = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "hub_fl")
    rollers = [g for g in range(model.ngeom) if model.body_parentid[model.geom_bodyid[g]] == hub
               and model.geom_type[g] == mujoco.mjtGeom.mjGEOM_ELLIPSOID]
    assert len(rollers) == mjcf.ROLLERS
    fromto = np.zeros(6)
    worst = 0.0
    for psi in np.linspace(0.0, 2.0 * math.pi / mjcf.ROLLERS, 25):
        d.qpos[:] = model.qpos0
        d.qpos[model.jnt_qposadr[j]] = psi
        mujoco.mj_forward(model, d)
        dist = min(mujoco.mj_geomDistance(model, d, g, tile, 0.01, fromto) for g in rollers)
        worst = max(worst, abs(dist))
    assert worst <= ripple + 2e-6


def test_floor_tiles_carry_the_floor_map():
    """Each tile's friction is the map's value at its centre; the patches are their own tiles."""
    tiles = mjcf.floor_tiles(mjcf.REFERENCE_FLOOR, 0.7)
    for reg in mjcf.REFERENCE_FLOOR["region"]:
        inside = [t for t in tiles if t[0] >= reg["x_min_m"] and t[2] <= reg["x_max_m"]
                  and t[1] >= reg["y_min_m"] and t[3] <= reg["y_max_m"]]
        assert len(inside) == 1 and inside[0][4] == reg["mu"]
    assert {t[4] for t in tiles} == {0.7, 0.15}
    area = sum((t[2] - t[0]) * (t[3] - t[1]) for t in tiles)
    assert area == pytest.approx((2 * mjcf.FLOOR_HALF_M) ** 2, rel=1e-12)  # no gaps, no overlaps


def _air_params():
    p = cc.reference_params()
    set_param(p, "robot.floor_mu", 0.0)      # no contact force: the wheels spin in the air
    set_param(p, "robot.rolling_resistance", 0.0)
    return p


def test_drive_substep_is_the_plants_drive():
    """With no contact force the plant's wheels obey J dw/dt = shaft torque; integrating that by
    hand with mnp_drive_substep's torque (explicit Euler, the plant's step) reproduces the plant's
    motor speeds and currents."""
    from mecanav import _native as n

    p = _air_params()
    pl = Plant(params=p, seed=0)
    bank = Plant(params=p, seed=0)
    j = pl.state.j_motor_kgm2
    h = get_param(p, "sim.substep_s")
    inp = n.ffi.new("mnp_motor_input_t *")
    tq = n.ffi.new("double *")
    w = [0.0] * 4
    duty = [0.3, -0.6, 1.0, 0.05]
    for _ in range(400):
        pl.step(duty, h)
        for i in range(4):
            inp.pwm_duty, inp.dir, inp.brake = abs(duty[i]), int(duty[i] >= 0), 0
            assert n.lib.mnp_drive_substep(bank.state, i, inp, 24.0, w[i], h, tq) == 0
            w[i] += tq[0] / j * h
    for i in range(4):
        assert w[i] == pytest.approx(pl.state.motor_speed_radps[i], rel=1e-12, abs=1e-12)
        assert bank.state.motor_current_a[i] == pytest.approx(pl.state.motor_current_a[i], rel=1e-12)


def test_drive_substep_stall_torque_and_bad_input():
    """Shaft held at 0, duty 1: the driver holds its current limit, the shaft torque is
    k_t * I_limit (no friction or gear loss at standstill). Bad inputs return their error code
    and leave the drive unchanged."""
    from mecanav import _native as n

    p = cc.reference_params()
    bank = Plant(params=p, seed=0)
    inp = n.ffi.new("mnp_motor_input_t *")
    tq = n.ffi.new("double *")
    inp.pwm_duty, inp.dir, inp.brake = 1.0, 1, 0
    for _ in range(200):
        assert n.lib.mnp_drive_substep(bank.state, 0, inp, 24.0, 0.0, 5e-5, tq) == 0
    expect = get_param(p, "motor.kt_nm_per_a") * get_param(p, "driver.current_limit_a")
    assert tq[0] == pytest.approx(expect, rel=1e-9)
    before = bank.state.motor_current_a[0]
    assert n.lib.mnp_drive_substep(bank.state, 4, inp, 24.0, 0.0, 5e-5, tq) == n.lib.MN_ERR_RANGE
    assert n.lib.mnp_drive_substep(bank.state, 0, inp, 24.0, 0.0, 0.0, tq) == n.lib.MN_ERR_RANGE
    assert n.lib.mnp_drive_substep(bank.state, 0, inp, 24.0, math.nan, 5e-5, tq) == n.lib.MN_ERR_NONFINITE
    inp.pwm_duty = 1.5
    assert n.lib.mnp_drive_substep(bank.state, 0, inp, 24.0, 0.0, 5e-5, tq) == n.lib.MN_ERR_RANGE
    assert bank.state.motor_current_a[0] == before


def test_slip_from_motion_is_the_plants_slip():
    """The cross-check's slip (core inverse kinematics) equals the plant's contact slip."""
    p = cc.reference_params()
    prof = cc.profiles()[-1]  # patch-side: slips, yaws
    tr = cc.run_plant(prof, p, mjcf.REFERENCE_FLOOR)
    assert np.max(np.abs(tr.slip)) > 0.1
    assert np.max(np.abs(cc.slip_from_motion(tr.twist, tr.wheel, p) - tr.slip)) < 1e-12


def _trace(t, vx, slip):
    n = len(t)
    z = np.zeros(n)
    return cc.Trace(t=t, twist=np.column_stack([vx, z, z]), vel_field=np.column_stack([vx, z]),
                    wheel=np.zeros((n, 4)), slip=slip, mu=np.full((n, 4), 0.7), pose=np.zeros((n, 3)))


def test_metrics_on_known_traces():
    """Top acceleration of a speed ramp with a ripple on it, slip onset of a slip step."""
    t = np.arange(0, 1.0001, cc.LOG_DT_S)
    vx = 2.0 * t + 0.002 * np.sin(2 * math.pi * 50 * t)    # 2 m/s^2 and a 50 Hz ripple
    slip = np.zeros((len(t), 4))
    slip[t >= 0.4, 2] = 0.2                                # RL slips from 0.4 s
    top, ripple = cc.acceleration(_trace(t, vx, slip), 0.47)
    assert top == pytest.approx(2.0, rel=0.01)
    # ripple: RMS of the 50 Hz part of the acceleration, 0.002 * 2 pi 50 / sqrt(2)
    assert ripple == pytest.approx(0.002 * 2 * math.pi * 50 / math.sqrt(2), rel=0.05)
    onset, wheel = cc.slip_onset(_trace(t, vx, slip))
    # the 25 ms average crosses 0.05 m/s a quarter of the way into the step
    assert wheel == 2 and onset == pytest.approx(0.4 - cc.SLIP_WINDOW_S / 2 + cc.SLIP_WINDOW_S / 4, abs=0.002)


def test_short_straight_and_strafe_agree():
    """0.6 s of the straight and strafe ramps in both engines: chassis and wheel speeds within the
    stated 5 % RMS, top acceleration within 10 %, neither slips."""
    rows, _ = cc.run(short=True)
    assert [r.profile for r in rows] == ["straight", "strafe"]
    for r in rows:
        assert r.speed_rms <= cc.GOAL_SPEED_RMS, r
        assert r.wheel_rms <= cc.GOAL_SPEED_RMS, r
        assert abs(r.accel_diff) <= cc.GOAL_TOP_ACCEL, r
        assert r.onset_plant is None and r.onset_mujoco is None, r
        assert r.verdicts == {"speed": True, "accel": True}


def test_unknown_profile_is_named():
    from mecanav.errors import InputError

    with pytest.raises(InputError, match="profile"):
        cc.run(["sideways"])


def test_command_rejects_a_file_as_out(tmp_path):
    import argparse

    from mecanav.commands import crosscheck as cmd
    from mecanav.errors import InputError

    f = tmp_path / "f"
    f.write_text("x")
    ns = argparse.Namespace(profiles=[], out=str(f), no_plot=True, strict=False)
    with pytest.raises(InputError, match="--out"):
        cmd.run(ns)
