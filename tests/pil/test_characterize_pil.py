"""`mecanav characterize` in the PIL: the routine driven by the real firmware over the host link,
the fit checked against the harness plant's own values (the same parameters and seed as the SIL's
plant: mecanav.pil.scenario_settings), as tests/python/test_characterize.py does in the SIL.

Seeds: MECANAV_CHARACTERIZE_PIL_SEEDS (comma-separated; default "1"); `make characterize-pil-test`
runs seeds 1..10 (about 6 min of harness time per seed)."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "python"))
import charact_truth as T  # noqa: E402

from mecanav import characterize as C  # noqa: E402
from mecanav import characterize_log as CL  # noqa: E402
from mecanav import sil  # noqa: E402

SEEDS = [int(s) for s in os.environ.get("MECANAV_CHARACTERIZE_PIL_SEEDS", "1").split(",") if s.strip()]
_keep: list = []


@pytest.fixture(scope="module")
def pil_fits():
    tests = C.routine()
    out = {}
    for seed in SEEDS:
        logs = C.run_routine(tests, seed, "pil", jobs=max(1, min(6, os.cpu_count() or 1)))
        s = sil.Simulation(tests[0].scenario, seed=seed)
        _keep.append(s)
        out[seed] = (logs, C.fit(logs), s.sim.plant.params, T.unit_values(s.sim.plant))
    return out


def test_pil_fit_recovers_the_plant(pil_fits):
    bad = {seed: T.failures(res, p, u) for seed, (_, res, p, u) in pil_fits.items()}
    assert not any(bad.values()), bad
    for seed, (_, res, _, _) in pil_fits.items():
        assert res["wheel_directions"]["encoder_swapped"] == [] and res["wheel_directions"]["motor_swapped"] == []


@pytest.mark.parametrize("what", ["encoder", "motor"])
def test_pil_swapped_direction_named(pil_fits, what):
    logs = next(iter(pil_fits.values()))[0]
    flipped = {}
    for k, lg in logs.items():
        c, d = lg.counts.copy(), lg.duty.copy()
        if what == "encoder":
            c[:, 1] *= -1
        else:
            d[:, 1] *= -1
        flipped[k] = CL.RobotLog(t_s=lg.t_s, counts=c, gyro_radps=lg.gyro_radps, duty=d, truth=lg.truth,
                                 source=lg.source, report=dict(lg.report))
    res = C.fit(flipped)
    assert res["wheel_directions"]["encoder_swapped" if what == "encoder" else "motor_swapped"] == ["fr"]
    assert "wiring" in res["verdict"]
