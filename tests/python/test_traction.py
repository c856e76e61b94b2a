"""Traction control (core traction.h): the wheel loop against a wheel model integrated here from
its own equations (J dw/dt = torque - floor torque), the grip estimate against its stated law, the
mecanum direction factor against the closed form, and the keys' validation."""
from __future__ import annotations

import math

import pytest

from mecanav import scenario
from mecanav.errors import InputError

ffi = pytest.importorskip("mecanav._native").ffi
lib = pytest.importorskip("mecanav._native").lib

# reference robot (robots/reference.toml)
ROBOT = dict(mass_kg=20.0, wheel_radius_m=0.0762, wheel_inertia_kgm2=0.003, rotor_inertia_kgm2=1.42e-5,
             gear_inertia_kgm2=9e-8, gear_ratio=15.0, gear_efficiency=0.81, kt_nm_per_a=0.0302,
             kv_rpm_per_v=317.0, motor_resistance_ohm=0.299, switch_resistance_ohm=0.3, supply_v=24.0,
             current_limit_a=6.0, no_load_current_a=0.137, rolling_resistance=0.02)
SPEED_LSB = 0.0128  # rad/s (the slave firmware's unit)
DUTY_LSB = 1 / 800


def trc_config(**over):
    cfg = ffi.new("mn_trc_config_t *")
    rb = ffi.new("mn_trc_robot_t *", ROBOT)
    assert lib.mn_trc_config_robot(cfg, rb) == lib.MN_OK
    fields = dict(slip_margin=0.3, grip_use=0.9, release_per_s=0.5, min_torque_duty=0.02,
                  speed_lsb_radps=SPEED_LSB, duty_lsb=DUTY_LSB, dt_s=1e-3)
    fields.update(over)
    for k, v in fields.items():
        setattr(cfg, k, v)
    return cfg


def test_robot_part_follows_the_data_sheet():
    cfg = trc_config()
    n, eff = 15.0, 0.81
    r_total = 0.299 + 0.6
    assert cfg.wheel_inertia_kgm2 == pytest.approx(0.003 + (1.42e-5 + 9e-8) * n * n, rel=1e-6)
    assert cfg.mass_share_kg == pytest.approx(5.0)
    assert cfg.torque_per_duty_nm == pytest.approx(n * eff * 0.0302 * 24.0 / r_total, rel=1e-6)
    assert cfg.emf_duty_per_radps == pytest.approx(n / (317.0 * 2 * math.pi / 60 * 24.0), rel=1e-6)
    assert cfg.current_limit_duty == pytest.approx(6.0 * r_total / 24.0, rel=1e-6)
    assert cfg.brake_torque_ratio == pytest.approx((2 - eff) / eff, rel=1e-6)
    assert cfg.friction_duty == pytest.approx(0.137 * r_total / 24.0 + 0.02 * 20.0 * 9.80665 / 4 * 0.0762
                                              / (n * eff * 0.0302 * 24.0 / r_total), rel=1e-5)


def run_wheel(floor_torque_nm, grip: bool, duty_request: float, ticks=400):
    """A wheel under a constant duty request through the loop, with the friction the loop's model
    states. grip: the wheel moves its chassis share (inertia J + m r^2); otherwise it spins on a
    floor that holds floor_torque_nm. Returns (flags seen, [(applied duty, duty above back-EMF)
    per tick from the first slip judgement on])."""
    cfg = trc_config()
    t = ffi.new("mn_trc_t *")
    assert lib.mn_trc_init(t, cfg) == lib.MN_OK
    j_w = cfg.wheel_inertia_kgm2
    j = j_w + cfg.mass_share_kg * cfg.wheel_radius_m ** 2 if grip else j_w
    k_tau, ke = cfg.torque_per_duty_nm, cfg.emf_duty_per_radps
    w, u, seen, after = 0.0, 0.0, 0, []
    req = int(round(duty_request / DUTY_LSB))
    for _ in range(ticks):
        torque = k_tau * min(max(u - ke * w, -cfg.current_limit_duty), cfg.current_limit_duty)
        friction = k_tau * cfg.friction_duty * (1.0 if w > 0 else -1.0 if w < 0 else 0.0)
        w += (torque - friction - (0.0 if grip else floor_torque_nm)) / j * 1e-3
        u = lib.mn_trc_step(t, req, int(round(w / SPEED_LSB))) * DUTY_LSB
        seen |= t.slip
        if seen:
            after.append((u, u - ke * w))
    return seen, after


def test_a_gripping_wheel_is_never_judged_slipping():
    for duty in (0.05, 0.1, 0.2):
        seen, after = run_wheel(0.0, grip=True, duty_request=duty)
        assert seen == 0 and after == [], duty


def test_a_spinning_wheel_is_caught_and_its_torque_cut_to_the_floor_s():
    # mu 0.3 under a 49 N wheel: the roller axis carries mu N, the wheel's torque r mu N cos 45
    floor = 0.0762 * 0.3 * 49.0 * math.cos(math.pi / 4)
    seen, after = run_wheel(floor, grip=False, duty_request=0.2, ticks=150)
    assert seen & lib.MN_TRC_SLIP_POS and seen & lib.MN_TRC_SLIP_DRIVE
    cfg = trc_config()
    # the cap right after the judgement: grip_use x the floor's torque as duty above back-EMF (the
    # estimate carries the filters' lag: within 0.03 duty), well below the 0.2 asked
    cap = 0.9 * floor / cfg.torque_per_duty_nm
    u, above = after[1]
    assert above <= cap + 0.03
    assert u < 0.2 - 0.05


def test_grip_estimate_backs_off_per_episode_and_recovers():
    g = ffi.new("mn_grip_t *")
    c = ffi.new("mn_grip_config_t *", dict(a_max_mps2=4.0, a_min_mps2=0.5, backoff=0.8, recover_mps2_per_s=0.5,
                                           hold_s=0.3))
    assert lib.mn_grip_init(g, c) == lib.MN_OK
    assert lib.mn_grip_update(g, True, 0.0, 0.0, 0.01) == lib.MN_OK
    assert g.a_grip_mps2 == pytest.approx(3.2)
    for _ in range(10):  # the same episode (within hold_s): no further cut
        lib.mn_grip_update(g, True, 0.0, 0.0, 0.01)
    assert g.a_grip_mps2 == pytest.approx(3.2)
    for _ in range(30):  # 0.3 s without slip: held
        lib.mn_grip_update(g, False, 0.0, 0.0, 0.01)
    a0 = g.a_grip_mps2
    for _ in range(100):  # 1 s more: + 0.5 m/s^2
        lib.mn_grip_update(g, False, 0.0, 0.0, 0.01)
    assert g.a_grip_mps2 - a0 == pytest.approx(0.5, abs=0.01)
    assert g.mu_est == pytest.approx(g.a_grip_mps2 / (9.80665 * math.cos(math.pi / 4)), rel=1e-5)
    assert g.episodes == 1


@pytest.mark.parametrize("field,value", [("slip_margin", 0.0), ("grip_use", 1.5), ("dt_s", 0.5),
                                         ("release_per_s", float("nan"))])
def test_bad_wheel_loop_config_is_refused(field, value):
    cfg = trc_config(**{field: value})
    t = ffi.new("mn_trc_t *")
    assert lib.mn_trc_init(t, cfg) != lib.MN_OK


@pytest.mark.parametrize("key,value", [("slip_margin", 5.0), ("grip_use", 0.1), ("backoff", 1.0),
                                       ("release_per_s", 0.0), ("hold_s", 0.0)])
def test_scenario_keys_are_validated_by_name(key, value):
    with pytest.raises(InputError, match=f"traction.{key}"):
        scenario.load({"route": {"goal": [1, 0, 0]}, "traction": {key: value}})


def test_traction_needs_the_nested_float_controller():
    with pytest.raises(InputError, match="controller.traction"):
        scenario.load({"route": {"goal": [1, 0, 0]}, "controller": {"mode": "single", "traction": True}})
    with pytest.raises(InputError, match="controller.traction"):
        scenario.load({"route": {"goal": [1, 0, 0]}, "controller": {"arithmetic": "fixed", "traction": True}})
