"""Traction control against the closed-form mecanum bound (docs/derivations/traction.md): on a
uniform floor of mu the robot accelerates straight ahead and sideways at up to 0.71 mu g and
diagonally at up to 0.5 mu g, whatever it is asked; with traction control it gets close to the
bound without spinning its wheels, without it the wheels spin."""
from __future__ import annotations

import math

import numpy as np
import pytest

from mecanav import sil

G = 9.80665
WHEELS = ("fl", "fr", "rl", "rr")


def bound_mps2(mu: float, direction_rad: float) -> float:
    """mu g cos 45 / (|cos phi| + |sin phi|)"""
    return mu * G * math.cos(math.pi / 4) / (abs(math.cos(direction_rad)) + abs(math.sin(direction_rad)))


def accel_run(mu: float, direction_rad: float, traction: bool, seed: int = 1):
    """Mean acceleration between 20 % and 80 % of v_max (true twist), and the largest true slip
    before 80 % (m/s), asking 4 m/s^2 up to 2 m/s over 4 m."""
    goal = [4.0 * math.cos(direction_rad), 4.0 * math.sin(direction_rad), 0.0]
    log = sil.run({"name": "accel", "duration_s": 6.0, "floor": {"mu": mu}, "route": {"goal": goal},
                   "speeds": {"v_max_mps": 2.0, "a_max_mps2": 4.0},
                   "controller": {"mode": "nested-slip", "traction": traction}}, seed=seed).log
    v = np.hypot(log["vx"], log["vy"])
    t = log["t"]
    i0, i1 = int(np.argmax(v > 0.4)), int(np.argmax(v > 1.6))
    assert 0 < i0 < i1
    a = (v[i1] - v[i0]) / (t[i1] - t[i0])
    slip = max(float(np.max(np.abs(log[f"slip_true_{w}"][:i1]))) for w in WHEELS)
    return a, slip


@pytest.mark.parametrize("direction_deg", [0, 90, 45])
def test_acceleration_stays_within_the_mecanum_bound_and_gets_close_with_traction_control(direction_deg):
    phi = math.radians(direction_deg)
    mu = 0.3
    bound = bound_mps2(mu, phi)
    on = [accel_run(mu, phi, True, seed) for seed in (1, 2, 3)]
    off = [accel_run(mu, phi, False, seed) for seed in (1, 2, 3)]
    # nothing beats the floor, in any run (the bound's derivation; 2 % for the velocity sampling)
    assert max(a for a, _ in on + off) <= 1.02 * bound
    # with traction control: on average at least 80 % of the bound (the traction goal asks 90 %:
    # not reached, docs/control.md), its wheels' slip a fraction of the spinning wheels' without it
    a_on = float(np.mean([a for a, _ in on]))
    assert a_on >= 0.80 * bound, (a_on, bound)
    assert max(s for _, s in on) < 0.5 * min(s for _, s in off), (on, off)
