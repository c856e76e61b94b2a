"""Property tests (hypothesis) of the kinematics through the binding: round trip on random
layouts, zero residual on consistent speeds, the paper's consistency erratum, and the two
gyro-consistent triplets of a single slip (docs/derivations/kinematics.md, "Errata, proven")."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from mecanav.errors import InputError
from mecanav.kinematics import Kinematics, WheelGeometry, desaturate, paper_wheel_map

speed = st.floats(-3.0, 3.0, allow_nan=False)
rate = st.floats(-4.0, 4.0, allow_nan=False)
chassis = st.tuples(speed, speed, rate)


@st.composite
def layouts(draw):
    """Four wheels near the corners of a rectangle, mecanum-like roller angles, mixed radii."""
    lx = draw(st.floats(0.1, 0.5))
    ly = draw(st.floats(0.1, 0.5))
    wheels = []
    for sx, sy, sg in ((1, 1, -1), (1, -1, 1), (-1, 1, 1), (-1, -1, -1)):
        wheels.append(
            WheelGeometry(
                x_m=sx * lx + draw(st.floats(-0.03, 0.03)),
                y_m=sy * ly + draw(st.floats(-0.03, 0.03)),
                drive_angle_rad=draw(st.floats(-0.2, 0.2)),
                roller_angle_rad=sg * draw(st.floats(0.4, 1.1)),
                radius_m=draw(st.floats(0.03, 0.1)),
            )
        )
    return Kinematics(wheels)


@settings(max_examples=150, deadline=None)
@given(layouts(), chassis)
def test_round_trip_random_layouts(kin, c):
    w = kin.inverse(c)
    back = kin.forward(w)
    assert np.allclose(back, c, rtol=0, atol=1e-9)
    # inverse by the defining formula: a_i . v_hub / (r cos gamma)
    for i, g in enumerate(kin.wheels):
        a = g.drive_angle_rad + g.roller_angle_rad
        vhx, vhy = c[0] - c[2] * g.y_m, c[1] + c[2] * g.x_m
        expect = (math.cos(a) * vhx + math.sin(a) * vhy) / (g.radius_m * math.cos(g.roller_angle_rad))
        assert w[i] == pytest.approx(expect, abs=1e-9)


@settings(max_examples=150, deadline=None)
@given(layouts(), chassis)
def test_residual_zero_and_triplets_exact_on_consistent(kin, c):
    w = kin.inverse(c)
    scale = max(1.0, float(np.max(np.abs(w))))
    assert abs(kin.residual(w)) <= 1e-10 * scale
    for k in range(4):
        assert np.allclose(kin.forward_triplet(w, k), c, atol=1e-8)


@settings(max_examples=100, deadline=None)
@given(layouts(), chassis, st.integers(0, 3), st.floats(0.5, 20.0), st.sampled_from([-1.0, 1.0]))
def test_residual_sees_any_single_slip(kin, c, k, s, sign):
    w = kin.inverse(c)
    w[k] += sign * s
    n = kin.null_vector
    assert kin.residual(w) == pytest.approx(n[k] * sign * s, abs=1e-9)


RADIUS = 0.0762
LX, LY = 0.22, 0.25
PAPER_R = (LX + LY) / math.sqrt(2)


def paper_v(w):
    """V1..V4 from mecanav wheel speeds through THE documented table."""
    return [sign * RADIUS * w[i] / math.sqrt(2) for i, sign in paper_wheel_map()]


@settings(max_examples=200, deadline=None)
@given(chassis)
def test_paper_table_reproduces_equations_2_to_5(c):
    vx, vy, om = c
    v = paper_v(Kinematics.mecanum(LX, LY, RADIUS).inverse(c))
    s = math.sin(math.pi / 4)  # theta = 0 in the paper's equations
    expect = [-vx * s + vy * s + PAPER_R * om, -vx * s - vy * s + PAPER_R * om,
              vx * s - vy * s + PAPER_R * om, vx * s + vy * s + PAPER_R * om]
    assert np.allclose(v, expect, atol=1e-12)


@settings(max_examples=200, deadline=None)
@given(chassis)
def test_erratum_consistency_check(c):
    """Paper: V1 + V2 = V3 + V4. False on consistent data whenever vx != 0 (the difference is
    -2 sqrt2 vx); the true redundancy V1 + V3 = V2 + V4 (= 2 R omega) always holds."""
    vx, _, om = c
    v1, v2, v3, v4 = paper_v(Kinematics.mecanum(LX, LY, RADIUS).inverse(c))
    assert (v1 + v2) - (v3 + v4) == pytest.approx(-2 * math.sqrt(2) * vx, abs=1e-12)
    if abs(vx) > 1e-6:
        assert abs((v1 + v2) - (v3 + v4)) > 1e-6
    assert v1 + v3 == pytest.approx(v2 + v4, abs=1e-12)
    assert v1 + v3 == pytest.approx(2 * PAPER_R * om, abs=1e-12)


PARTNER = {0: 3, 3: 0, 1: 2, 2: 1}  # diagonal partner: FL-RR, FR-RL


@settings(max_examples=200, deadline=None)
@given(chassis, st.integers(0, 3), st.floats(0.5, 20.0), st.sampled_from([-1.0, 1.0]))
def test_single_slip_two_gyro_consistent_triplets(c, k, s, sign):
    """With wheel k slipping, exactly the triplets without k and without its diagonal partner
    match the gyro; the one without the partner carries the full slip in translation."""
    kin = Kinematics.mecanum(LX, LY, RADIUS)
    w = kin.inverse(c)
    w[k] += sign * s
    om_true = c[2]
    consistent = {t for t in range(4) if abs(kin.forward_triplet(w, t)[2] - om_true) < 1e-9}
    assert consistent == {k, PARTNER[k]}
    exact = kin.forward_triplet(w, k)
    assert np.allclose(exact, c, atol=1e-9)
    wrong = kin.forward_triplet(w, PARTNER[k])
    ls = kin.forward(w)
    err_wrong = math.hypot(wrong[0] - c[0], wrong[1] - c[1])
    err_ls = math.hypot(ls[0] - c[0], ls[1] - c[1])
    # hand derivation: full slip r s / sqrt2 in translation vs half of it for least squares
    assert err_wrong == pytest.approx(RADIUS * s / math.sqrt(2), rel=1e-9)
    assert err_ls == pytest.approx(err_wrong / 2, rel=1e-9)


@settings(max_examples=100, deadline=None)
@given(st.lists(st.floats(-100, 100), min_size=4, max_size=4), st.floats(0.1, 50))
def test_desaturate_keeps_ratios(w, m):
    out = desaturate(w, m)
    peak = max(abs(x) for x in w)
    k = min(1.0, m / peak) if peak > 0 else 1.0
    assert np.allclose(out, np.asarray(w) * k, atol=1e-12)
    assert np.max(np.abs(out)) <= m + 1e-12


def test_bad_input_names_argument():
    with pytest.raises(InputError) as e:
        Kinematics.mecanum(0.22, 0.25, 0.0)
    assert e.value.name == "radius_m" and "> 0" in e.value.allowed
    with pytest.raises(InputError) as e:
        Kinematics.mecanum(float("nan"), 0.25, 0.07)
    assert e.value.name == "lx_m"
    kin = Kinematics.mecanum(LX, LY, RADIUS)
    with pytest.raises(InputError) as e:
        kin.inverse([1.0, float("inf"), 0.0])
    assert e.value.name == "chassis"
    with pytest.raises(InputError) as e:
        kin.forward([1.0, 2.0, 3.0])
    assert e.value.name == "wheels"
    with pytest.raises(InputError) as e:
        kin.forward_triplet([1.0, 2.0, 3.0, 4.0], 4)
    assert e.value.name == "excluded_wheel"
    with pytest.raises(InputError) as e:
        desaturate([1, 2, 3, 4], -1)
    assert e.value.name == "max_radps"
    plain = [WheelGeometry(x, y, 0.0, 0.0, 0.05) for x, y in ((0.2, 0.2), (0.2, -0.2), (-0.2, 0.2), (-0.2, -0.2))]
    with pytest.raises(InputError) as e:
        Kinematics(plain)
    assert e.value.name == "wheels" and "singular" in str(e.value)
    bad = [WheelGeometry(0.2, 0.2, 0.0, 1.6, 0.05)] * 4
    with pytest.raises(InputError) as e:
        Kinematics(bad)
    assert e.value.name == "wheels[0].roller_angle_rad"


def test_vectorised_shapes():
    kin = Kinematics.mecanum(LX, LY, RADIUS)
    c = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.5]])
    w = kin.inverse(c)
    assert w.shape == (2, 4)
    assert kin.forward(w).shape == (2, 3)
    assert kin.residual(w).shape == (2,)
