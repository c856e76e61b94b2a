"""Traction control on the product firmware (co-simulation): a patch crossing under the left
wheels while the robot accelerates, the same scenario and seed with and without
controller.traction. The slaves' slip-limited wheel loops (core traction.h in slave.elf) must cut
the wheels' slip; the firmware master has no grip-aware limits (docs/control.md), so only the
wheel loops act here."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mecanav import pil, scenario
from mecanav.result import WHEELS

SCENARIO = Path(__file__).parent / "scenarios" / "pil_traction.toml"


def slip_distance_m(log) -> float:
    t = np.asarray(log["t"], dtype=float)
    dt = float(np.mean(np.diff(t)))
    return float(sum(np.nansum(np.abs(np.asarray(log[f"slip_true_{w}"], dtype=float))) * dt for w in WHEELS))


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    fw = pil.firmware_paths()
    for p in (*fw.values(), pil.harness_path()):
        if not p.exists():
            pytest.fail(f"{p} is missing: `make pil-test` builds the firmware and the harness first")
    out = {}
    for trc in (False, True):
        d = scenario.read_toml(SCENARIO)
        d["controller"]["traction"] = trc
        out[trc] = pil.run(d, workdir=tmp_path_factory.mktemp(f"pil_traction_{int(trc)}"))
    return out


def test_the_host_asks_the_firmware_for_traction_control():
    sc = scenario.load(SCENARIO)
    on = sc.with_overrides(traction=True)
    P = pil._proto()
    assert pil.start_odom_byte(sc, sc.mode) == pil.ODOM_MODES[sc.mode]
    assert pil.start_odom_byte(on, on.mode) == pil.ODOM_MODES[sc.mode] | int(P.lib.MN_START_TRACTION)


def test_slave_wheel_loops_cut_the_slip_of_a_patch_crossing(runs):
    off, on = slip_distance_m(runs[False].log), slip_distance_m(runs[True].log)
    # without: the left wheels spin on the patch (metres of slip); with: well under half of it
    assert off > 1.0
    assert on < 0.5 * off, (on, off)
    # the slaves said so (MN_FAULT_SLIP in their status frames, decoded on the wires), only when asked
    for s in ("slave0", "slave1"):
        assert runs[False].info["pil"]["links"][s]["status_faults"]["slip"] == 0
    assert sum(runs[True].info["pil"]["links"][s]["status_faults"]["slip"] for s in ("slave0", "slave1")) > 0
    # the robot still drives the route with traction control on (the caps slow, not stop it)
    x_end = float(np.asarray(runs[True].log["x"])[-1])
    assert x_end > 2.3


def test_a_traction_override_cannot_reach_the_firmware():
    from mecanav.errors import InputError

    d = scenario.read_toml(SCENARIO)
    d["traction"] = {"grip_use": 0.5}
    with pytest.raises(InputError, match="traction.grip_use"):
        pil.run(d)
