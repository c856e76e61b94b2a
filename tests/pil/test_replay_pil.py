"""`mecanav replay` on a PIL log reproduces the firmware's own estimate (the fixed-point
odometry on the ATmega2560, reported in MASTER_TELEMETRY) within the bound of
docs/characterize.md ("Replaying a PIL log"), on a route that turns while it drives."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from mecanav import outputs

ROUTE = """name = "turn-square"
description = "square with heading changes"
seed = 3
duration_s = 30.0
robot = "reference"
[route]
waypoints = [[1.2, 0.0, 0.0], [1.2, 1.2, 1.5], [0.0, 1.2, -1.5], [0.0, 0.0, 0.0]]
[speeds]
v_max_mps = 0.6
a_max_mps2 = 1.0
[controller]
mode = "nested"
"""
COUNT_DELAY_MS = 17.4      # the firmware's count latency (docs/characterize.md)
PHASE_S = 0.5e-3           # the slaves' 1 kHz tick phase: the latency's uncertainty
FIXED_STEP_REL = 1.4e-4    # per coordinate of each step (docs/derivations/odometry_q.md)
LSB_M = 2.0 ** -16


@pytest.fixture(scope="module")
def pil_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("pilreplay")
    (d / "route.toml").write_text(ROUTE)
    subprocess.run([sys.executable, "-m", "mecanav.cli", "pil", str(d / "route.toml"), "--out", str(d / "run"),
                    "--no-plots", "--no-mcap"], check=True, capture_output=True)
    return d


def _replay(d, delay_ms):
    out = d / f"rep{delay_ms}"
    subprocess.run([sys.executable, "-m", "mecanav.cli", "replay", str(d / "run" / "log.csv"), "--out", str(out),
                    "--no-plots", "--no-mcap", "--start", "estimate", "--count-delay-ms", str(delay_ms)], check=True, capture_output=True)
    tr = np.loadtxt(out / "trajectory_lsq-gyro.csv", delimiter=",", skiprows=1, ndmin=2)
    return tr, json.loads((out / "replay.json").read_text())


def test_replay_reproduces_the_firmware_estimate(pil_run):
    log = outputs.read_log_csv(pil_run / "run" / "log.csv")
    t, dt = log["t"], np.diff(log["t"])
    v = np.hypot(log["vx"], log["vy"])
    w = np.abs(log["omega"])
    path = float(np.sum(v[1:] * dt))
    assert float(np.sum(w[1:] * dt)) > 2.5  # it does turn while it drives
    bound = PHASE_S * (float(v.max()) + float(np.sum(v[1:] * w[1:] * dt))) + FIXED_STEP_REL * path * 2 ** 0.5 + 4 * LSB_M
    tr, rep = _replay(pil_run, COUNT_DELAY_MS)
    assert np.allclose(tr[:, 0], t[1:])
    diff = np.hypot(tr[:, 1] - log["x_est"][1:], tr[:, 2] - log["y_est"][1:])
    assert diff.max() <= bound, (diff.max(), bound)
    assert np.max(np.abs(tr[:, 3] - log["theta_est"][1:])) < 1e-5  # the same gyro values integrated
    assert rep["max_difference_from_firmware_m"]["lsq-gyro"] == pytest.approx(diff.max(), abs=1e-12)
    # the latency matters: the plant's counts as they are at the tick miss the bound
    tr0, _ = _replay(pil_run, 0.0)
    diff0 = np.hypot(tr0[:, 1] - log["x_est"][1:], tr0[:, 2] - log["y_est"][1:])
    assert diff0.max() > 3 * bound
