"""PID and position controller through the binding: hand-calculated terms, closed loops on toy
plants written here, and errors that name the argument."""

import math

import numpy as np
import pytest

from mecanav.errors import InputError
from mecanav.kinematics import Kinematics
from mecanav.pid import Pid, PidConfig
from mecanav.posctl import PositionController, PosctlConfig


def test_pid_terms_by_hand():
    pid = Pid(PidConfig(kp=0.1, ki=2.0, kff=0.01, integral_max=1.0))
    # e = 5: P = 0.5, I = 2 * 5 * 0.01 = 0.1, FF = 0.01 * 5 = 0.05
    assert pid.step(5.0, 0.0, 0.01) == pytest.approx(0.65, abs=1e-12)
    t = pid.last_terms
    assert t["p"] == pytest.approx(0.5) and t["i"] == pytest.approx(0.1) and t["ff"] == pytest.approx(0.05)
    pid.reset()
    assert pid.integral == 0.0


def test_pid_closed_loop_first_order_motor():
    # T dw/dt = K u - w, exact discretisation; PI by pole placement (wn = 40 rad/s, zeta = 1)
    K, T, dt = 52.0, 0.05, 0.001
    pid = Pid(PidConfig(kp=(2 * 40 * T - 1) / K, ki=40 * 40 * T / K, kff=1 / K, integral_max=0.5, slew_per_s=20))
    a = math.exp(-dt / T)
    w, u_prev = 0.0, 0.0
    for _ in range(1000):
        u = pid.step(30.0, w, dt)
        assert abs(u - u_prev) <= 20 * dt + 1e-12
        u_prev = u
        w = a * w + (1 - a) * K * u
    assert w == pytest.approx(30.0, rel=1e-3)


@pytest.mark.parametrize("field,value", [("kp", -1.0), ("ki", float("nan")), ("slew_per_s", float("inf")),
                                         ("integral_max", -0.1)])
def test_pid_bad_config_names_field(field, value):
    with pytest.raises(InputError) as e:
        Pid(PidConfig(**{field: value}))
    assert e.value.name == field


def test_pid_bad_config_keeps_previous():
    pid = Pid(PidConfig(kp=0.5))
    with pytest.raises(InputError) as e:
        pid.config = PidConfig(out_min=1.0, out_max=1.0)
    assert e.value.name == "out_min"
    assert pid.step(1.0, 0.0, 0.01) == pytest.approx(0.5)


@pytest.mark.parametrize("args,name", [((float("nan"), 0, 0.01), "setpoint_radps"),
                                       ((0, float("inf"), 0.01), "measurement_radps"),
                                       ((0, 0, 0.0), "dt_s"), ((0, 0, -1.0), "dt_s")])
def test_pid_bad_step(args, name):
    pid = Pid(PidConfig(kp=1.0))
    with pytest.raises(InputError) as e:
        pid.step(*args)
    assert e.value.name == name


def _integrate(pose, chassis, dt):
    """Perfect robot: exact arc of a constant robot-frame twist."""
    x, y, th = pose
    vx, vy, w = chassis
    if abs(w * dt) < 1e-9:
        fx, fy = vx * dt, vy * dt
    else:
        s, c = math.sin(w * dt) / w, (1 - math.cos(w * dt)) / w
        fx, fy = vx * s - vy * c, vx * c + vy * s
    return (x + math.cos(th) * fx - math.sin(th) * fy, y + math.sin(th) * fx + math.cos(th) * fy, th + w * dt)


KIN = Kinematics.mecanum(0.22, 0.25, 0.0762)


def test_posctl_goal_reached_with_limits():
    cfg = PosctlConfig(vmax_mps=0.8, amax_mps2=0.6)
    pc = PositionController(KIN, cfg)
    pose = (0.2, -0.3, 0.4)
    goal = (1.7, 0.9, -1.0)
    pc.set_goal(pose, goal)
    dt = 0.01
    prev_v = np.zeros(2)
    out = None
    for _ in range(2000):
        out = pc.step(pose, dt)
        th = pose[2]
        v = np.array([math.cos(th) * out.chassis[0] - math.sin(th) * out.chassis[1],
                      math.sin(th) * out.chassis[0] + math.cos(th) * out.chassis[1]])
        assert np.hypot(*v) <= cfg.vmax_mps + 1e-9
        assert np.hypot(*(v - prev_v)) <= cfg.amax_mps2 * dt + 1e-9
        prev_v = v
        # wheel setpoints: the X-layout wheel equations (docs/derivations/kinematics.md) of the command
        vx, vy, w = out.chassis
        L = 0.22 + 0.25
        expect = np.array([vx - vy - L * w, vx + vy + L * w, vx + vy - L * w, vx - vy + L * w]) / 0.0762
        assert np.allclose(out.wheels_radps, expect, atol=1e-9)
        assert np.allclose(out.wheel_rpm, out.wheels_radps * 60 / (2 * math.pi))
        pose = _integrate(pose, out.chassis, dt)
        if out.arrived:
            break
    assert out.arrived and out.mode == "arrived"
    assert math.hypot(pose[0] - goal[0], pose[1] - goal[1]) <= cfg.pos_tol_m
    assert abs(math.atan2(math.sin(pose[2] - goal[2]), math.cos(pose[2] - goal[2]))) <= cfg.heading_tol_rad


def test_posctl_waypoints_in_order_and_stop():
    pc = PositionController(KIN, PosctlConfig())
    wps = [(1, 0, 0), (1, 1, 1.57), (0, 1, 3.0)]
    pose = (0.0, 0.0, 0.0)
    pc.set_path(pose, wps)
    assert pc.stop_mask == 0b111
    seen = []
    for _ in range(3000):
        out = pc.step(pose, 0.01)
        if not seen or seen[-1] != out.target_index:
            seen.append(out.target_index)
        pose = _integrate(pose, out.chassis, 0.01)
        if out.arrived:
            break
    assert seen == [0, 1, 2] and out.arrived
    pc.stop()
    out = pc.step(pose, 0.01)
    assert out.mode == "idle" and not out.wheels_radps.any()


def test_posctl_bad_input_names_argument():
    with pytest.raises(InputError) as e:
        PositionController(KIN, PosctlConfig(vmax_mps=0))
    assert e.value.name == "vmax_mps"
    pc = PositionController(KIN)
    with pytest.raises(InputError) as e:
        pc.set_path((0, 0, 0), [])
    assert e.value.name == "waypoints"
    with pytest.raises(InputError) as e:
        pc.set_path((0, 0, 0), [(1, 0, 0), (1, float("nan"), 0)])
    assert e.value.name == "waypoints[1]"
    pc.set_goal((0, 0, 0), (1, 0, 0))
    with pytest.raises(InputError) as e:
        pc.step((0, 0, 0), 0)
    assert e.value.name == "dt_s"
    with pytest.raises(InputError) as e:
        pc.step((0, math.inf, 0), 0.01)
    assert e.value.name == "pose"


def test_docstring_examples_run():
    import doctest

    import mecanav.pid
    import mecanav.posctl
    import mecanav.protocol

    for mod in (mecanav.pid, mecanav.posctl, mecanav.protocol):
        res = doctest.testmod(mod)
        assert res.attempted > 0 and res.failed == 0, mod.__name__


def test_pidq_follows_float_pid_in_closed_loop():
    from mecanav.pid import PidQ

    K, T, dt = 52.0, 0.05, 0.001
    cfg = PidConfig(kp=0.02, ki=0.5, kff=0.019, integral_max=0.4, slew_per_s=40)
    sl, ol = 2 * math.pi / (2048 * 15) / 0.008, 1 / 799
    q, f = PidQ(cfg, sl, ol, dt), Pid(cfg)
    a = math.exp(-dt / T)
    wq = wf = 0.0
    sp = q.speed_lsb(25.0)
    for _ in range(1500):
        uq = q.step(sp, round(wq / sl)) * ol
        uf = f.step(sp * sl, round(wf / sl) * sl, dt)
        wq = a * wq + (1 - a) * K * uq
        wf = a * wf + (1 - a) * K * uf
        assert abs(wq - wf) < 0.5
    assert abs(wq - sp * sl) < 2 * sl and abs(wf - sp * sl) < 2 * sl


def test_pidq_bad_input():
    from mecanav.pid import PidQ

    with pytest.raises(InputError) as e:
        PidQ(PidConfig(kp=0.02), speed_lsb_radps=0.0, output_lsb=1 / 799, dt_s=0.001)
    assert e.value.name == "speed_lsb_radps"
    with pytest.raises(InputError):
        PidQ(PidConfig(kp=0.02), speed_lsb_radps=0.02, output_lsb=1e-5, dt_s=0.001)  # 1 duty = 1e5 LSB
    q = PidQ(PidConfig(kp=0.02), 0.0256, 1 / 799, 0.001)
    with pytest.raises(InputError) as e:
        q.step(40000, 0)
    assert e.value.name == "setpoint_lsb"
