"""SIL with the master on the firmware's fixed-point twins (``controller.arithmetic = "fixed"``):
the same robot, floor and seeds as the float master give the same closed-loop outcome within
what the formats allow (mecanav/fixed.h: 15 um positions, Q14 cos/sin), and the option really
switches the maths (the two estimate logs differ)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mecanav import scenario, sil
from mecanav.errors import InputError


def _with(name: str, **controller) -> dict:
    d = scenario.load(name).to_dict()
    d["controller"].update(controller)
    return d


@pytest.mark.parametrize("mode", ["single", "nested", "nested-slip-paper", "nested-slip"])
@pytest.mark.parametrize("name", ["straight", "square", "slippery_patch"])
def test_fixed_master_matches_float(name, mode):
    for seed in (1, 2, 3):
        rf = sil.run(_with(name, arithmetic="float"), mode=mode, seed=seed)
        rq = sil.run(_with(name, arithmetic="fixed"), mode=mode, seed=seed)
        assert rq.metrics["arrived"] == rf.metrics["arrived"]
        # same plant and seed: the true final positions differ only by the controllers' rounding
        # (a few quanta of the command each tick, fed back by the loop): 3 mm on runs of 2-4 m
        dfin = math.hypot(rq.log["x"][-1] - rf.log["x"][-1], rq.log["y"][-1] - rf.log["y"][-1])
        assert dfin < 3e-3
        assert abs(rq.metrics["odom_final_error_m"] - rf.metrics["odom_final_error_m"]) < 3e-3
        # the option is not ignored: the estimates are not bit-identical
        n = min(len(rq.log["x_est"]), len(rf.log["x_est"]))
        assert np.any(rq.log["x_est"][:n] != rf.log["x_est"][:n])


def test_fixed_master_keeps_the_slip_negation_benefit():
    # slippery patch: the wheel-naming identifier reduces the odometry's final error in both maths
    for arith in ("float", "fixed"):
        base = [sil.run(_with("slippery_patch", arithmetic=arith), mode="nested", seed=s).metrics["odom_final_error_m"]
                for s in (1, 2, 3)]
        slip = [sil.run(_with("slippery_patch", arithmetic=arith), mode="nested-slip", seed=s).metrics["odom_final_error_m"]
                for s in (1, 2, 3)]
        assert np.mean(slip) < 0.6 * np.mean(base), (arith, base, slip)


def test_bad_arithmetic_is_named():
    with pytest.raises(InputError) as ei:
        scenario.from_dict(_with("straight", arithmetic="double"))
    assert "controller.arithmetic" in str(ei.value)
    assert "'fixed'" in str(ei.value)
