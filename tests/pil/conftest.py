"""Fixtures of the PIL tests: the harness binary and the test firmware built by `make pil-test`."""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
import pytest

from mecanav import pil

FW_DIR = pil.REPO_ROOT / "build" / "pil" / "fw"


@pytest.fixture(scope="session")
def test_fw() -> dict[str, Path]:
    """The harness's own test firmware (tests/pil/fw), built by `make pil-fw`."""
    fw = {"master": FW_DIR / "test_master_m2560.elf", "slave": FW_DIR / "test_slave_m32.elf"}
    for p in (*fw.values(), pil.harness_path()):
        if not p.exists():
            pytest.fail(f"{p} is missing: run `make pil-test` (it builds the harness and the test firmware)")
    return fw


TELEMETRY = struct.Struct("<cHIB4i2B")  # tests/pil/fw/test_master.c, with the gyro word re-read BE


def decode_telemetry(run: pil.HarnessRun) -> dict[str, np.ndarray]:
    """Decode the test master's 26-byte 'T' frames: time of arrival, tick, gyro word, parity flag,
    the four counts (x2) and the two slave reply sequence numbers."""
    rows = []
    buf = bytearray()
    times = []
    for t, b in run.host_rx:
        buf += b
        times += [t] * len(b)
    i = 0
    while i + TELEMETRY.size <= len(buf):
        if buf[i] != ord("T"):
            i += 1
            continue
        _, tick, _, ok, c0, c1, c2, c3, s0, s1 = TELEMETRY.unpack_from(buf, i)
        gyro = int.from_bytes(buf[i + 3:i + 7], "big")
        rows.append((times[i + TELEMETRY.size - 1], tick, gyro, ok, c0, c1, c2, c3, s0, s1))
        i += TELEMETRY.size
    a = np.array(rows, dtype=float).reshape(-1, 10)
    names = ("t", "tick", "gyro", "ok", "c_fl", "c_fr", "c_rl", "c_rr", "seq0", "seq1")
    return {n: a[:, k] for k, n in enumerate(names)}


def duty_cmd(fl: int, fr: int, rl: int, rr: int) -> bytes:
    return struct.pack("<c4h", b"D", fl, fr, rl, rr)
