"""`mecanav pil` and its harness under signals.

SIGTERM or SIGINT to `mecanav pil`: the command and the harness (build/pil/mecanav-pil) end within
2 s, the scratch folder is removed and the previous output stays. SIGKILL to `mecanav pil` (no
clean-up possible in Python): the harness still ends within 2 s (it dies with its parent,
PR_SET_PDEATHSIG), and the scratch folder it leaves is removed by the next run once it is older
than mecanav.outputs.STALE_AGE_S (no process holds its lock any more).
"""

from __future__ import annotations

import os
import signal
import sys
import time
from pathlib import Path

import pytest

from mecanav import outputs, pil

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "python"))
from test_signals import (STOP_WITHIN_S, assert_previous_output, children, previous_output,  # noqa: E402
                          session_pids, start, stop_and_check, wait_for)

SCENARIO = Path(__file__).parent / "scenarios" / "pil_short.toml"


@pytest.fixture
def long_scenario(tmp_path) -> Path:
    for p in (pil.harness_path(), *pil.firmware_paths().values()):
        if not p.exists():
            pytest.fail(f"{p} is missing: run `make pil-test`")
    f = tmp_path / "pil_long.toml"
    f.write_text(SCENARIO.read_text().replace("duration_s = 5.0", "duration_s = 40.0"))
    return f


def _harness(pid: int) -> list[int]:
    def name(p):
        try:
            return Path(f"/proc/{p}/comm").read_text().strip()
        except OSError:
            return ""
    return [p for p in children(pid) if name(p).startswith("mecanav-pil")]


@pytest.mark.parametrize("sig", [pytest.param(signal.SIGTERM, id="SIGTERM"), pytest.param(signal.SIGINT, id="SIGINT")])
def test_pil_stops_with_its_harness(tmp_path, long_scenario, sig):
    out = tmp_path / "out"
    previous_output(out)
    proc, tmp = start(["pil", str(long_scenario), "--out", str(out), "--no-plots", "--no-mcap"], tmp_path)
    err = tmp_path / "stderr.txt"
    wait_for(lambda: _harness(proc.pid) or proc.poll() is not None, 60, "the harness to start")
    time.sleep(1.0)
    assert len(os.listdir(tmp)) == 1  # the scratch folder, while it runs
    dt = stop_and_check(proc, sig, tmp, err)
    assert dt <= STOP_WITHIN_S, dt
    assert_previous_output(out)
    assert [p for p in os.listdir(tmp_path) if ".tmp-" in p] == []


def test_sigkill_to_pil_ends_the_harness_and_the_next_run_cleans_up(tmp_path, long_scenario, monkeypatch):
    out = tmp_path / "out"
    proc, tmp = start(["pil", str(long_scenario), "--out", str(out), "--no-plots", "--no-mcap"], tmp_path)
    wait_for(lambda: _harness(proc.pid) or proc.poll() is not None, 60, "the harness to start")
    time.sleep(1.0)
    harness = _harness(proc.pid)
    assert len(harness) == 1
    t0 = time.monotonic()
    proc.kill()
    proc.wait(timeout=10)
    try:
        wait_for(lambda: not session_pids(proc.pid), 10, "the orphaned harness to end")
    finally:
        for p in session_pids(proc.pid):
            os.kill(p, signal.SIGKILL)
    assert time.monotonic() - t0 <= STOP_WITHIN_S
    left = os.listdir(tmp)
    assert len(left) == 1 and left[0].startswith("mecanav-pil-")  # SIGKILL: Python could not clean up
    # the next run: the leftover is older than STALE_AGE_S and unlocked -> removed
    old = time.time() - outputs.STALE_AGE_S - 1
    os.utime(tmp / left[0], (old, old))
    monkeypatch.setattr("tempfile.tempdir", str(tmp))
    with outputs.work_dir("pil") as wd:
        assert os.listdir(tmp) == [wd.name]
    assert os.listdir(tmp) == []
