"""Validation figures of the plant: each check runs the C plant and compares a measured number
with its closed-form value (derivations in docs/plant.md and tests/c/plant/test_plant.c, which
assert the same checks). :func:`validate` returns the rows; ``mecanav plant-check`` prints them.

Examples
--------
>>> rows = validate(["free_speed"])
>>> rows[0].ok
True
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

from .plant import Plant
from .robot import params_from_dict

G = 9.80665
RPM = 2.0 * math.pi / 60.0
NO_SPREAD = {"spread": {"wheel_radius": 0.0, "motor_constants": 0.0, "friction": 0.0}}


@dataclass(frozen=True)
class Check:
    name: str
    quantity: str
    unit: str
    expected: float
    measured: float
    tolerance: float  # relative; for mode "min" unused
    why: str
    mode: str = "rel"  # "rel": |measured/expected - 1| <= tolerance; "min": measured >= expected

    @property
    def error(self) -> float:
        return self.measured / self.expected - 1.0

    @property
    def ok(self) -> bool:
        if self.mode == "min":
            return self.measured >= self.expected
        return abs(self.error) <= self.tolerance


def _params(extra: dict | None = None):
    d = {k: dict(v) for k, v in NO_SPREAD.items()}
    for s, t in (extra or {}).items():
        d.setdefault(s, {}).update(t)
    return params_from_dict(d)


def _run(pl: Plant, duty, t_s: float, dt_s: float = 1e-3, **kw) -> None:
    for _ in range(round(t_s / dt_s)):
        pl.step(duty, dt_s, **kw)


def check_max_acceleration() -> Check:
    p = _params({"driver": {"current_limit_a": 40.0}})
    pl = Plant(params=p, seed=3)
    _run(pl, [1.0] * 4, 0.1)
    v0 = pl.state.vx_mps
    _run(pl, [1.0] * 4, 0.2)
    a = (pl.state.vx_mps - v0) / 0.2
    exp = G * math.cos(math.pi / 4) * (p.floor_mu - p.rolling_resistance)
    return Check("max_acceleration", "a_x, all wheels slipping", "m/s^2", exp, a, 0.01,
                 "g (mu cos45 - c_rr sin45): rollers push only along their axis")


def check_load_transfer() -> Check:
    p = _params()
    pl = Plant(params=p, seed=3)
    _run(pl, [1.0] * 4, 0.15)
    s = pl.state
    exp = p.mass_kg * G / 4 - p.mass_kg * s.body_ax_mps2 * p.cg_height_m / (4 * p.lx_m)
    return Check("load_transfer", "front-left normal load", "N", exp, s.normal_load_n[0], 0.01,
                 "m g/4 - m a h/(4 lx)")


def _free_params():
    return _params({"robot": {"floor_mu": 0.0, "wheel_inertia_kgm2": 0.0},
                    "gear": {"inertia_kgm2": 0.0, "efficiency": 1.0}})


def check_free_speed() -> Check:
    p = _free_params()
    pl = Plant(params=p, seed=5)
    _run(pl, [1.0] * 4, 0.5)
    rt = p.motor_resistance_ohm + 2 * p.driver_switch_resistance_ohm
    exp = p.motor_kv_rpm_per_v * (24.0 - rt * p.motor_no_load_current_a)
    return Check("free_speed", "free motor speed at 24 V", "rpm", exp, pl.state.motor_speed_radps[0] / RPM, 0.003,
                 "kv (V - (R + 2 R_sw) I0)")


def check_time_constant() -> Check:
    p = _free_params()
    pl = Plant(params=p, seed=5)
    dt = 50e-6
    speeds = []
    for _ in range(2400):
        pl.step([0.2] * 4, dt)
        speeds.append(pl.state.motor_speed_radps[0])
    target = 0.63212 * speeds[-1]
    k = next(i for i, w in enumerate(speeds) if w >= target)
    t63 = (k + (target - speeds[k - 1]) / (speeds[k] - speeds[k - 1])) * dt
    ke = 1.0 / (p.motor_kv_rpm_per_v * RPM)
    rt = p.motor_resistance_ohm + 2 * p.driver_switch_resistance_ohm
    exp = p.motor_rotor_inertia_kgm2 * rt / (p.motor_kt_nm_per_a * ke)
    return Check("time_constant", "mechanical time constant (63 %)", "ms", exp * 1e3, t63 * 1e3, 0.03,
                 "RE 40 J R/(kt ke) = 4.66 ms x (R + 2 R_sw)/R")


def check_energy() -> Check:
    floor = {"default_mu": 0.7, "region": [{"x_min_m": 0.3, "y_min_m": -1.0, "x_max_m": 0.6, "y_max_m": 0.0, "mu": 0.15}]}
    pl = Plant(params=params_from_dict({}), floor=floor, seed=11)
    for duty in ([0.9, 0.7, 0.8, 1.0], [-0.3, 0.6, 0.6, -0.3], [-0.8] * 4, [0.0] * 4):
        _run(pl, duty, 0.3, 50e-6)
    e = pl.state.energy
    out = (e.motor_copper_j + e.driver_j + e.motor_friction_j + e.gear_loss_j + e.slip_j + e.rolling_j
           + e.kinetic_j - e.kinetic0_j + e.magnetic_j)
    return Check("energy", "losses + stored energy vs supply", "J", e.supply_j, out, 0.01,
                 "energy balance over a 1.2 s run with slip")


def check_patch() -> Check:
    floor = {"default_mu": 0.7, "region": [{"x_min_m": 0.1, "y_min_m": 0.15, "x_max_m": 0.6, "y_max_m": 0.35, "mu": 0.15}]}
    pl = Plant(params=_params({"driver": {"current_limit_a": 3.0}}), floor=floor, seed=9)
    _run(pl, [1.0] * 4, 0.2)
    s = pl.state
    others = max(abs(s.slip_mps[i]) for i in (1, 2, 3))
    return Check("patch", "|slip FL| / max |slip others|, FL on a mu 0.15 patch", "1", 10.0,
                 abs(s.slip_mps[0]) / max(others, 1e-12), 0.0, "the patch wheel slips, the others grip",
                 mode="min")


CHECKS: dict[str, Callable[[], Check]] = {
    "max_acceleration": check_max_acceleration,
    "load_transfer": check_load_transfer,
    "free_speed": check_free_speed,
    "time_constant": check_time_constant,
    "energy": check_energy,
    "patch": check_patch,
}


def validate(names: list[str] | None = None) -> list[Check]:
    """Run the named checks (all by default) and return their rows."""
    return [CHECKS[n]() for n in (names or list(CHECKS))]


def format_table(rows: list[Check]) -> str:
    lines = [f"{'check':<17} {'expected':>11} {'measured':>11} {'error':>8} {'tol':>6}  ok  quantity [unit] - why"]
    for r in rows:
        err = f"{100 * r.error:>7.2f}%" if r.mode == "rel" else f"{'':>8}"
        tol = f"{100 * r.tolerance:>5.1f}%" if r.mode == "rel" else f"{'>=':>6}"
        lines.append(f"{r.name:<17} {r.expected:>11.5g} {r.measured:>11.5g} {err} {tol}"
                     f"  {'yes' if r.ok else 'NO '} {r.quantity} [{r.unit}] - {r.why}")
    return "\n".join(lines)
