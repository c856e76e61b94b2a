"""MuJoCo model (MJCF) of a mecanav robot with explicit rollers, generated from its parameters.

The model is built from geometry, not from the plant's contact equations: each wheel is a hub on
a hinge with ``ROLLERS`` free-spinning rollers on passive hinges whose axes lie at the wheel's
roller angle (45 degrees) to the hub; each roller is an ellipsoid with its own contact, and the
floor is made of box tiles, one per friction value of the floor map, each with its own friction.
What is taken from the robot file: mass, yaw inertia, CG height, wheel positions, wheel radius and
inertia, roller angles, motor rotor and gear inertia (as the wheel joint's armature), gear ratio
(as the actuator's gear) and the floor friction. Not in the file: the motor, gearhead loss and
driver (the cross-check drives each wheel actuator with the plant's own drive,
``mnp_drive_substep``) and the rolling resistance (the cross-check applies it to each loaded
roller from that roller's contact normal force, see :mod:`mecanav.crosscheck`); the rollers'
bearings are frictionless.

Roller shape. A roller at wheel angle psi (0 = at the bottom) with semi-axes A (along its axis)
and B, centred at distance d from the axle, has its lowest point at

    z(psi) = -d cos(psi) - sqrt(B^2 + (A^2 - B^2) cos^2(gamma) sin^2(psi))

(support function of the ellipsoid along the vertical). With d + B = R and
A^2 = B^2 + d B / cos^2(gamma) the envelope matches the wheel circle of radius R to second order
in psi; a slightly longer A (:func:`roller_shape`) spreads the error evenly over the roller
pitch. :func:`roller_ripple_m` gives what remains (the change of the wheel's rolling radius as
the contact passes from one roller to the next).

Generated file: ``plant/mujoco/mecanum.xml`` is this module's output for the reference robot on
:data:`REFERENCE_FLOOR` (``python -m mecanav.mjcf --out plant/mujoco/mecanum.xml`` rewrites it; a
test checks that the checked-in file is up to date). It loads in MuJoCo's viewer:
``python -m mujoco.viewer --mjcf=plant/mujoco/mecanum.xml``.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any, Mapping, Sequence

from .errors import InputError

#: Rollers per wheel.
ROLLERS = 12
#: Roller centre distance from the axle as a share of the wheel radius (sets B = R - d).
ROLLER_CENTRE_SHARE = 0.72
#: Mass of one roller and of one hub (kg); the hub's inertia makes up the wheel inertia.
ROLLER_MASS_KG = 0.03
HUB_MASS_KG = 0.5
#: Simulation step and contact softness (MuJoCo's solref time constant and damping ratio).
TIMESTEP_S = 0.0005
CONTACT_TIMECONST_S = 0.008
CONTACT_DAMPRATIO = 1.0
#: Vertical compliance of each wheel (rubber of the rollers, hub, mount): a slide joint with this
#: stiffness, 0.5 mm under the static load, damped at ``SUSPENSION_DAMPING_RATIO`` of a quarter of
#: the robot. It decides how the load is shared among four supports of a rigid chassis (the fourth
#: is statically indeterminate): equal springs give the plant's rule. Without it MuJoCo's contact
#: solver shares the load freely between the diagonals once a wheel slides.
SUSPENSION_STIFFNESS_NPM = 1.0e5
SUSPENSION_DAMPING_RATIO = 0.7
#: Half size of the floor (m) and the tiles' thickness.
FLOOR_HALF_M = 20.0
TILE_HALF_THICK_M = 0.05
GRAVITY_MPS2 = 9.81  # the plant's value (plant.c G_MPS2)

#: Floor of the checked-in model: the reference floor (mu 0.7) with the cross-check's two
#: low-mu patches (mu 0.15): one under the left wheels' track of a robot starting at y = 3 m
#: (one wheel at a time: 0.3 m long, shorter than the wheelbase), one under the whole left side of
#: a robot starting at y = 6 m. The dry profiles run around y = 0, away from both.
REFERENCE_FLOOR: dict[str, Any] = {
    "default_mu": 0.7,
    "region": [
        {"x_min_m": 0.12, "y_min_m": 3.15, "x_max_m": 0.42, "y_max_m": 3.35, "mu": 0.15},
        {"x_min_m": 0.5, "y_min_m": 6.05, "x_max_m": 1.5, "y_max_m": 7.0, "mu": 0.15},
    ],
}

WHEELS = ("fl", "fr", "rl", "rr")
_SX = (1.0, 1.0, -1.0, -1.0)
_SY = (1.0, -1.0, 1.0, -1.0)


def roller_shape(wheel_radius_m: float, roller_angle_rad: float) -> tuple[float, float, float]:
    """(d, A, B): centre distance from the axle, semi-axis along the roller axis, radial semi-axis.

    B = R - d puts the middle of the bottom roller on the wheel circle; A is the value that makes
    the largest deviation of the envelope from the circle over one roller pitch smallest
    (golden-section search between the second-order match and 1.3 times it)."""
    d = ROLLER_CENTRE_SHARE * wheel_radius_m
    b = wheel_radius_m - d
    c2 = math.cos(roller_angle_rad) ** 2
    lo = math.sqrt(b * b + d * b / c2)
    hi = 1.3 * lo
    k = (math.sqrt(5.0) - 1.0) / 2.0

    def cost(a: float) -> float:
        return _envelope_deviation_m(wheel_radius_m, roller_angle_rad, d, a, b)

    x1, x2 = hi - k * (hi - lo), lo + k * (hi - lo)
    f1, f2 = cost(x1), cost(x2)
    for _ in range(60):
        if f1 < f2:
            hi, x2, f2 = x2, x1, f1
            x1 = hi - k * (hi - lo)
            f1 = cost(x1)
        else:
            lo, x1, f1 = x1, x2, f2
            x2 = lo + k * (hi - lo)
            f2 = cost(x2)
    return d, 0.5 * (lo + hi), b


def _envelope_deviation_m(r: float, gamma: float, d: float, a: float, b: float, samples: int = 401) -> float:
    half = math.pi / ROLLERS
    return max(abs(roller_lowest_m(-half + 2.0 * half * k / (samples - 1), d, a, b, gamma) - r)
               for k in range(samples))


def roller_lowest_m(psi_rad: float, d: float, a: float, b: float, roller_angle_rad: float) -> float:
    """Depth below the axle of a roller's lowest point at wheel angle psi (support function)."""
    c = math.cos(roller_angle_rad)
    return d * math.cos(psi_rad) + math.sqrt(b * b + (a * a - b * b) * c * c * math.sin(psi_rad) ** 2)


def roller_ripple_m(wheel_radius_m: float, roller_angle_rad: float, samples: int = 2001) -> float:
    """Largest deviation of the rollers' envelope from the wheel radius over one roller pitch."""
    d, a, b = roller_shape(wheel_radius_m, roller_angle_rad)
    return _envelope_deviation_m(wheel_radius_m, roller_angle_rad, d, a, b, samples)


def floor_tiles(floor: Mapping[str, Any] | None, default_mu: float) -> list[tuple[float, float, float, float, float]]:
    """Non-overlapping rectangles (x0, y0, x1, y1, mu) covering the floor square, one per cell of
    the grid the regions' edges make, each with the friction the plant's floor map gives at the
    cell's centre (``mnp_floor_mu_at``: the same map, later regions winning); neighbouring cells
    of equal friction along x are merged."""
    from .robot import floor_from_dict
    from . import _native as n

    fl = floor_from_dict(floor, default_mu=default_mu)
    regions = list((floor or {}).get("region", []))
    xs = {-FLOOR_HALF_M, FLOOR_HALF_M}
    ys = {-FLOOR_HALF_M, FLOOR_HALF_M}
    for r in regions:
        for k in ("x_min_m", "x_max_m"):
            if not -FLOOR_HALF_M < r[k] < FLOOR_HALF_M:
                raise InputError(f"floor.region.{k}", r[k], f"inside (-{FLOOR_HALF_M:g}, {FLOOR_HALF_M:g}) m")
            xs.add(float(r[k]))
        for k in ("y_min_m", "y_max_m"):
            if not -FLOOR_HALF_M < r[k] < FLOOR_HALF_M:
                raise InputError(f"floor.region.{k}", r[k], f"inside (-{FLOOR_HALF_M:g}, {FLOOR_HALF_M:g}) m")
            ys.add(float(r[k]))
    xs_l, ys_l = sorted(xs), sorted(ys)
    mu = n.ffi.new("double *")
    tiles = []
    for j in range(len(ys_l) - 1):
        y0, y1 = ys_l[j], ys_l[j + 1]
        if y1 - y0 <= 0.0:
            continue
        run: list[float] | None = None
        for i in range(len(xs_l) - 1):
            x0, x1 = xs_l[i], xs_l[i + 1]
            if x1 - x0 <= 0.0:
                continue
            n.lib.mnp_floor_mu_at(fl, 0.5 * (x0 + x1), 0.5 * (y0 + y1), mu)
            if run is not None and run[4] == mu[0]:
                run[2] = x1
            else:
                if run is not None:
                    tiles.append(tuple(run))
                run = [x0, y0, x1, y1, mu[0]]
        tiles.append(tuple(run))
    return tiles


def _f(x: float) -> str:
    return f"{x:.9g}"


def _vec(v: Sequence[float]) -> str:
    return " ".join(_f(x) for x in v)


def _quat_axis_angle(axis: Sequence[float], angle: float) -> tuple[float, float, float, float]:
    s = math.sin(0.5 * angle)
    return (math.cos(0.5 * angle), axis[0] * s, axis[1] * s, axis[2] * s)


def _quat_mul(p, q):
    w1, x1, y1, z1 = p
    w2, x2, y2, z2 = q
    return (w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2)


def model_values(params) -> dict[str, float]:
    """The robot's figures the model uses, by plant parameter key."""
    from .robot import get_param

    keys = ("robot.mass_kg", "robot.yaw_inertia_kgm2", "robot.lx_m", "robot.ly_m", "robot.cg_height_m",
            "robot.wheel_radius_m", "robot.wheel_inertia_kgm2", "robot.roller_angle_fl_rad",
            "robot.roller_angle_fr_rad", "robot.roller_angle_rl_rad", "robot.roller_angle_rr_rad",
            "robot.rolling_resistance", "robot.floor_mu", "motor.rotor_inertia_kgm2", "gear.ratio",
            "gear.inertia_kgm2")
    return {k: float(get_param(params, k)) for k in keys}


def inertia_split(v: Mapping[str, float]) -> dict[str, float]:
    """Masses and inertias of hub, rollers and chassis that add up to the robot's figures."""
    r = v["robot.wheel_radius_m"]
    out: dict[str, float] = {}
    mags = [abs(v[f"robot.roller_angle_{w}_rad"]) for w in WHEELS]
    if max(mags) - min(mags) > 1e-12:
        raise InputError("robot.roller_angle_fl_rad .. robot.roller_angle_rr_rad", mags,
                         "one roller angle magnitude for all four wheels (the model's roller shape)")
    d, a, b = roller_shape(r, v["robot.roller_angle_fl_rad"])
    m_r = ROLLER_MASS_KG
    i_axis = 0.4 * m_r * b * b                       # solid ellipsoid about its long axis
    i_perp = 0.2 * m_r * (a * a + b * b)
    # roller inertia about the wheel axle: the roller axis makes the angle gamma with the hub
    # plane, so its axle-direction component is sin(gamma) for every roller position
    sg2 = math.sin(v["robot.roller_angle_fl_rad"]) ** 2
    i_roll_axle = ROLLERS * (m_r * d * d + i_axis * sg2 + i_perp * (1.0 - sg2))
    i_hub_axle = v["robot.wheel_inertia_kgm2"] - i_roll_axle
    if i_hub_axle <= 0.0:
        raise InputError("robot.wheel_inertia_kgm2", v["robot.wheel_inertia_kgm2"],
                         f"more than the rollers' {i_roll_axle:.3g} kg m^2")
    m_w = HUB_MASS_KG + ROLLERS * m_r
    m_c = v["robot.mass_kg"] - 4.0 * m_w
    if m_c <= 0.0:
        raise InputError("robot.mass_kg", v["robot.mass_kg"], f"more than four wheels ({4 * m_w:.3g} kg)")
    # hub as a disc 40 mm thick: about a diameter, half its inertia about the axle plus m t^2 / 12
    lever2 = v["robot.lx_m"] ** 2 + v["robot.ly_m"] ** 2
    i_hub_vert = 0.5 * i_hub_axle + HUB_MASS_KG * 0.04 ** 2 / 12.0
    out.update(roller_d_m=d, roller_a_m=a, roller_b_m=b, roller_mass_kg=m_r, roller_i_axis=i_axis,
               roller_i_perp=i_perp, hub_mass_kg=HUB_MASS_KG, hub_i_axle=i_hub_axle, hub_i_vert=i_hub_vert,
               wheel_mass_kg=m_w, chassis_mass_kg=m_c, lever2_m2=lever2)
    return out


def _roller_vertical_inertia(s: Mapping[str, float], gamma: float) -> float:
    """Sum over one wheel's rollers of their inertia about the wheel's vertical axis through the
    hub centre."""
    total = 0.0
    for k in range(ROLLERS):
        psi = 2.0 * math.pi * k / ROLLERS
        # vertical component of the roller axis in the wheel frame (x fwd, y axle, z up) after
        # the rotation by psi about the axle, and the roller centre's horizontal offset
        uz = -math.cos(gamma) * math.sin(psi)
        cx = -s["roller_d_m"] * math.sin(psi)
        own = s["roller_i_perp"] + (s["roller_i_axis"] - s["roller_i_perp"]) * uz * uz
        total += own + s["roller_mass_kg"] * cx * cx
    return total


def generate(params=None, floor: Mapping[str, Any] | None = None, name: str = "mecanav reference robot") -> str:
    """MJCF text of the robot ``params`` (default: the reference robot) on ``floor`` (the plant's
    floor dict; default :data:`REFERENCE_FLOOR`). The robot starts at the origin, heading +x."""
    from .robot import default_params

    if params is None:
        params = default_params()
    if floor is None:
        floor = REFERENCE_FLOOR
    v = model_values(params)
    s = inertia_split(v)
    r = v["robot.wheel_radius_m"]
    lx, ly = v["robot.lx_m"], v["robot.ly_m"]
    ratio = v["gear.ratio"]
    armature = (v["motor.rotor_inertia_kgm2"] + v["gear.inertia_kgm2"]) * ratio * ratio
    m_c, m_w = s["chassis_mass_kg"], s["wheel_mass_kg"]
    # CG height: wheels' centres at the axle height r
    zc = (v["robot.mass_kg"] * v["robot.cg_height_m"] - 4.0 * m_w * r) / m_c
    gammas = [v[f"robot.roller_angle_{w}_rad"] for w in WHEELS]
    i_wheel_vert = [s["hub_i_vert"] + _roller_vertical_inertia(s, g) for g in gammas]
    i_c_zz = v["robot.yaw_inertia_kgm2"] - sum(i_wheel_vert) - 4.0 * m_w * s["lever2_m2"]
    if i_c_zz <= 0.0:
        raise InputError("robot.yaw_inertia_kgm2", v["robot.yaw_inertia_kgm2"], "more than the wheels' share")
    # chassis roll and pitch inertia: the yaw inertia split as for a flat plate of the wheel
    # layout's proportions, plus a 0.1 m thickness (they only shape the load transfer transients;
    # the plant's rigid chassis has none)
    i_c_xx = i_c_zz * ly * ly / (lx * lx + ly * ly) + m_c * 0.1 ** 2 / 12.0
    i_c_yy = i_c_zz * lx * lx / (lx * lx + ly * ly) + m_c * 0.1 ** 2 / 12.0
    c_susp = 2.0 * SUSPENSION_DAMPING_RATIO * math.sqrt(SUSPENSION_STIFFNESS_NPM * v["robot.mass_kg"] / 4.0)
    lines: list[str] = []
    add = lines.append
    add(f'<!-- Generated by python -m mecanav.mjcf (mecanav/mjcf.py) from the robot parameters; do not edit. -->')
    add(f'<mujoco model="{name}">')
    add(f'  <compiler angle="radian" autolimits="true"/>')
    add(f'  <option timestep="{_f(TIMESTEP_S)}" gravity="0 0 {_f(-GRAVITY_MPS2)}" integrator="implicitfast" '
        f'cone="elliptic"/>')
    add('  <visual><global offwidth="1280" offheight="720"/></visual>')
    add('  <default>')
    add(f'    <geom contype="0" conaffinity="0" solref="{_f(CONTACT_TIMECONST_S)} {_f(CONTACT_DAMPRATIO)}"/>')
    add(f'    <default class="roller"><geom type="ellipsoid" contype="1" conaffinity="0" condim="3" '
        f'friction="0 0 0" rgba="0.15 0.15 0.15 1"/></default>')
    add(f'    <default class="tile"><geom type="box" contype="0" conaffinity="1" condim="3" priority="1"/></default>')
    add('  </default>')
    add('  <worldbody>')
    add('    <light pos="0 0 4" dir="0 0 -1" directional="true"/>')
    for k, (x0, y0, x1, y1, mu) in enumerate(floor_tiles(floor, v["robot.floor_mu"])):
        shade = 0.35 + 0.5 * min(mu, 1.0)
        add(f'    <geom name="tile{k}" class="tile" pos="{_vec((0.5 * (x0 + x1), 0.5 * (y0 + y1), -TILE_HALF_THICK_M))}" '
            f'size="{_vec((0.5 * (x1 - x0), 0.5 * (y1 - y0), TILE_HALF_THICK_M))}" friction="{_f(mu)} 0 0" '
            f'rgba="{_f(shade)} {_f(shade)} {_f(0.9 if mu < v["robot.floor_mu"] else shade)} 1"/>')
    add(f'    <body name="chassis" pos="0 0 {_f(r)}">')
    add('      <freejoint name="chassis"/>')
    add(f'      <inertial pos="0 0 {_f(zc - r)}" mass="{_f(m_c)}" diaginertia="{_vec((i_c_xx, i_c_yy, i_c_zz))}"/>')
    add(f'      <geom type="box" size="{_vec((lx - 0.02, ly - 0.07, 0.03))}" pos="0 0 {_f(0.04)}" rgba="0.8 0.5 0.1 1" mass="0"/>')
    for i, w in enumerate(WHEELS):
        g = gammas[i]
        add(f'      <body name="hub_{w}" pos="{_vec((_SX[i] * lx, _SY[i] * ly, 0.0))}">')
        add(f'        <joint name="spring_{w}" type="slide" axis="0 0 1" stiffness="{_f(SUSPENSION_STIFFNESS_NPM)}" '
            f'damping="{_f(c_susp)}"/>')
        add(f'        <joint name="wheel_{w}" type="hinge" axis="0 1 0" armature="{_f(armature)}"/>')
        add(f'        <inertial pos="0 0 0" mass="{_f(s["hub_mass_kg"])}" '
            f'diaginertia="{_vec((s["hub_i_vert"], s["hub_i_axle"], s["hub_i_vert"]))}"/>')
        add(f'        <geom type="cylinder" size="{_f(0.5 * r)} {_f(0.01)}" quat="{_vec(_quat_axis_angle((1, 0, 0), math.pi / 2))}" '
            f'rgba="0.6 0.6 0.65 1" mass="0"/>')
        for k in range(ROLLERS):
            psi = 2.0 * math.pi * k / ROLLERS
            # bottom roller: centre (0, 0, -d), axis (cos g, sin g, 0) = body x after a rotation
            # by g about z; then the whole roller is rotated by psi about the axle
            q_psi = _quat_axis_angle((0, 1, 0), psi)
            q = _quat_mul(q_psi, _quat_axis_angle((0, 0, 1), g))
            pos = (-s["roller_d_m"] * math.sin(psi), 0.0, -s["roller_d_m"] * math.cos(psi))
            add(f'        <body name="roller_{w}{k}" pos="{_vec(pos)}" quat="{_vec(q)}">')
            add(f'          <joint name="roller_{w}{k}" type="hinge" axis="1 0 0"/>')
            add(f'          <inertial pos="0 0 0" mass="{_f(s["roller_mass_kg"])}" '
                f'diaginertia="{_vec((s["roller_i_axis"], s["roller_i_perp"], s["roller_i_perp"]))}"/>')
            add(f'          <geom class="roller" size="{_vec((s["roller_a_m"], s["roller_b_m"], s["roller_b_m"]))}" mass="0"/>')
            add('        </body>')
        add('      </body>')
    add('    </body>')
    add('  </worldbody>')
    add('  <actuator>')
    for w in WHEELS:
        add(f'    <motor name="motor_{w}" joint="wheel_{w}" gear="{_f(ratio)}" ctrlrange="-1 1"/>')
    add('  </actuator>')
    add('</mujoco>')
    return "\n".join(lines) + "\n"


REFERENCE_MODEL = Path(__file__).resolve().parents[2] / "plant" / "mujoco" / "mecanum.xml"


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m mecanav.mjcf", description=__doc__.split("\n")[0])
    ap.add_argument("--robot", default="reference", help="robot name or TOML file (default: reference)")
    ap.add_argument("--out", type=Path, default=None, help="output file (default: standard output)")
    args = ap.parse_args(argv)
    from .robot import load_robot

    text = generate(load_robot(args.robot))
    if args.out is None:
        print(text, end="")
    else:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
