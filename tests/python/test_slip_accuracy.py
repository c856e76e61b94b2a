"""Accuracy of the wheel-naming identifier on synthetic single slips, per wheel, against the
paper's triplet rule and WPILib-style least squares (model: slip_synth.py, docs/derivations/slip.md).

Run `make slip-accuracy` (or `python tests/python/slip_synth.py N`) for the full table."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np
import pytest
from hypothesis import assume, given, settings, strategies as st

import slip_synth
from mecanav.kinematics import Kinematics
from mecanav.odometry import SlipIdentifier

N = 300  # slips per wheel: ~1 s in total through the binding


def test_identifier_accuracy_per_wheel():
    res = slip_synth.run_study(N, seed=11, inputs="cmd+setpoint", slip_model="loop")
    print("\n" + slip_synth.table(res))
    sid, paper, ls = res["slip-id"], res["paper-triplet"], res["lsq-gyro"]
    for k in range(4):
        assert sid[k].accuracy >= 0.80, (k, sid[k].accuracy)  # measured 0.86-0.87 at 1000 per wheel
        # negation works: translation error well below least squares and the paper's rule
        assert np.mean(sid[k].trans_err) < 0.3 * np.mean(ls[k].trans_err)
    # the paper's rule cannot tell the diagonal partners apart: by its tie order it always names
    # the wheel excluded by the earlier equation, i.e. FL for the pair FL/RR and RL for FR/RL
    assert [round(t.accuracy, 2) for t in paper] == [1.0, 0.0, 1.0, 0.0]
    paper_err = np.mean([np.mean(t.trans_err) for t in paper])
    sid_err = np.mean([np.mean(t.trans_err) for t in sid])
    assert sid_err < 0.5 * paper_err
    out = Path(os.environ.get("MN_BUILD", "build")) / "slip_accuracy.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({
        "model": "loop", "inputs": "cmd+setpoint", "slips_per_wheel": N, "seed": 11,
        "accuracy": {m: [t.accuracy for t in ts] for m, ts in res.items()},
        "mean_translation_error_mps": {m: [float(np.mean(t.trans_err)) for t in ts] for m, ts in res.items()},
    }, indent=2))


def test_setpoints_only_beat_chance():
    """Without motor commands the tracking cue alone still names the wheel more often than the
    50 % a coin (or the paper's rule, averaged over the pair) gives."""
    res = slip_synth.run_study(150, seed=12, inputs="setpoint", slip_model="loop")
    for t in res["slip-id"]:
        assert t.accuracy > 0.6


LX, LY, R = slip_synth.LX, slip_synth.LY, slip_synth.RADIUS
PARTNER = {0: 3, 3: 0, 1: 2, 2: 1}


@settings(max_examples=200, deadline=None)
@given(st.tuples(st.floats(-2, 2), st.floats(-2, 2), st.floats(-2, 2)),
       st.tuples(st.floats(-6, 6), st.floats(-6, 6), st.floats(-12, 12)),
       st.integers(0, 3), st.floats(1.5, 15.0))
def test_identifier_names_wheel_when_torques_agree(v, a, k, mag):
    """Whenever the slipping wheel and its diagonal partner are asked for torque in the same
    sense (accelerating or braking the pair together), a slip in the sense of the torque is
    attributed to the right wheel, and the chassis speed is recovered exactly."""
    kin = Kinematics.mecanum(LX, LY, R)
    demand = kin.inverse(a)
    p = PARTNER[k]
    if not (demand[k] * demand[p] > 0 and min(abs(demand[k]), abs(demand[p])) > 5.0):
        assume(False)  # not the case this property is about
    wg = kin.inverse(v)
    assume(np.max(np.abs(wg)) < 0.8 * slip_synth.W_FREE)  # a motor cannot drive beyond its free speed
    w = wg.copy()
    slip = math.copysign(mag, demand[k])
    w[k] += slip
    assume(abs(w[k]) < 0.9 * slip_synth.W_FREE)  # nor spin a slipping wheel beyond it
    current = np.clip(demand / np.max(np.abs(demand)), -1, 1)
    current[k] = math.copysign(0.4, slip)
    duty = np.clip(w / slip_synth.W_FREE + slip_synth.RI_OVER_V * current, -1, 1)
    if abs(duty[k] - w[k] / slip_synth.W_FREE) < 0.05 or abs(duty[p] - w[p] / slip_synth.W_FREE) < 0.05:
        assume(False)  # clipped at full duty: the torque is not observable
    verdict = SlipIdentifier(kin).update(w, gyro_rate_radps=v[2], setpoint_radps=kin.inverse(np.add(v, np.multiply(a, 0.1))),
                                         motor_cmd=duty)
    assert verdict.slip_wheel == k
    assert verdict.evidence == "torque"
    assert verdict.slip_radps == pytest.approx(slip, abs=1e-9)
    assert np.allclose(verdict.chassis, v, atol=1e-9)



@settings(max_examples=200, deadline=None)
@given(st.tuples(st.floats(-1.5, 1.5), st.floats(-1.5, 1.5), st.floats(-1.5, 1.5)),
       st.tuples(st.floats(-6, 6), st.floats(-6, 6), st.floats(-12, 12)),
       st.sampled_from([0, 3]), st.sampled_from([1, 2]), st.floats(1.5, 8.0), st.floats(1.5, 8.0))
def test_one_slip_per_diagonal_pair(v, a, ka, kb, mag_a, mag_b):
    """One wheel slipping in each diagonal pair at once (e.g. both front wheels, or one side): with
    the gyro each pair is judged on its own; when each pair is driven in one sense both wheels are
    named and the chassis speed is recovered exactly."""
    kin = Kinematics.mecanum(LX, LY, R)
    demand = kin.inverse(a)
    for k in (ka, kb):
        p = PARTNER[k]
        assume(demand[k] * demand[p] > 0 and min(abs(demand[k]), abs(demand[p])) > 5.0)
    wg = kin.inverse(v)
    w = wg.copy()
    w[ka] += math.copysign(mag_a, demand[ka])
    w[kb] += math.copysign(mag_b, demand[kb])
    assume(np.max(np.abs(w)) < 0.9 * slip_synth.W_FREE)
    current = np.clip(demand / np.max(np.abs(demand)), -1, 1)
    duty = np.clip(w / slip_synth.W_FREE + slip_synth.RI_OVER_V * current, -1, 1)
    assume(np.all(np.abs(duty - w / slip_synth.W_FREE) > 0.05))
    verdict = SlipIdentifier(kin).update(w, gyro_rate_radps=v[2], motor_cmd=duty)
    assert verdict.slip_mask == (1 << ka) | (1 << kb)
    assert np.allclose(verdict.chassis, v, atol=1e-9)
    assert sorted(abs(x) for x in verdict.pair_discrepancy_radps) == pytest.approx(sorted([mag_a, mag_b]), abs=1e-9)
