"""SIGTERM and SIGINT to the long commands (run, paper, bench, connect): each stops with every
process it started within 2 s, leaves no temporary folder, and keeps the previous output.
(`mecanav pil`, which needs the harness, is tested the same way in tests/pil/test_pil_signals.py.)

Every command runs in its own session (``start_new_session``), so that "no process left" is
checked for the whole session, grandchildren included; TMPDIR points into the test's folder.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

STOP_WITHIN_S = 2.0
MECANAV = str(Path(sys.executable).with_name("mecanav"))


def session_pids(sid: int) -> list[int]:
    """Live processes of session ``sid`` (zombies excluded)."""
    out = []
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            s = open(f"/proc/{d}/stat", "rb").read()
        except OSError:
            continue
        f = s[s.rfind(b")") + 2:].split()
        if int(f[3]) == sid and f[0] != b"Z":
            out.append(int(d))
    return out


def children(pid: int) -> list[int]:
    out = []
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                s = open(f"/proc/{d}/stat", "rb").read()
            except OSError:
                continue
            f = s[s.rfind(b")") + 2:].split()
            if int(f[1]) == pid and f[0] != b"Z":
                out.append(int(d))
    return out


def wait_for(cond, timeout_s: float, what: str) -> None:
    t_end = time.monotonic() + timeout_s
    while time.monotonic() < t_end:
        if cond():
            return
        time.sleep(0.05)
    raise AssertionError(f"timed out waiting for {what}")


def previous_output(d: Path) -> None:
    """A previous mecanav output: the marker file and one file whose content is checked after."""
    d.mkdir(parents=True)
    (d / ".mecanav-output").write_text("written by mecanav\n")
    (d / "metrics.json").write_text('{"previous": true}\n')


def assert_previous_output(d: Path) -> None:
    assert sorted(os.listdir(d)) == [".mecanav-output", "metrics.json"]
    assert (d / "metrics.json").read_text() == '{"previous": true}\n'


def start(args: list[str], tmp_path: Path) -> tuple[subprocess.Popen, Path]:
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    env = dict(os.environ, TMPDIR=str(tmp))
    err = tmp_path / "stderr.txt"
    proc = subprocess.Popen([MECANAV, *args], cwd=tmp_path, env=env, stdin=subprocess.DEVNULL,
                            stdout=subprocess.DEVNULL, stderr=open(err, "w"), start_new_session=True)
    return proc, tmp


def stop_and_check(proc: subprocess.Popen, sig: int, tmp: Path, err: Path, code: int | None = None) -> float:
    """Send ``sig``; returns the seconds until the command and every process of its session ended."""
    assert proc.poll() is None, f"the command ended before the signal: {err.read_text()}"
    t0 = time.monotonic()
    proc.send_signal(sig)
    try:
        proc.wait(timeout=30)
        wait_for(lambda: not session_pids(proc.pid), 30, "the session's processes to end")
    finally:
        for p in session_pids(proc.pid):  # never leave anything behind, even on failure
            os.kill(p, signal.SIGKILL)
        if proc.poll() is None:
            proc.kill()
    dt = time.monotonic() - t0
    assert proc.returncode == (128 + sig if code is None else code), (proc.returncode, err.read_text())
    assert os.listdir(tmp) == [], f"left in TMPDIR: {os.listdir(tmp)}"
    assert "Traceback" not in err.read_text(), err.read_text()
    return dt


SIGNALS = [pytest.param(signal.SIGTERM, id="SIGTERM"), pytest.param(signal.SIGINT, id="SIGINT")]


@pytest.mark.parametrize("sig", SIGNALS)
def test_run_stops_on_signal_and_keeps_the_previous_output(tmp_path, sig):
    sc = tmp_path / "long.toml"
    sc.write_text('duration_s = 600.0\nsettle_s = 0.0\n[route]\ngoal = [50.0, 0.0, 0.0]\n')
    out = tmp_path / "out"
    previous_output(out)
    proc, tmp = start(["run", str(sc), "--out", str(out), "--progress", "always"], tmp_path)
    err = tmp_path / "stderr.txt"
    wait_for(lambda: "%|" in err.read_text() or proc.poll() is not None, 60, "the run to start")
    time.sleep(0.5)
    dt = stop_and_check(proc, sig, tmp, err)
    assert dt <= STOP_WITHIN_S, dt
    assert_previous_output(out)
    assert [p for p in os.listdir(tmp_path) if ".tmp-" in p] == []


@pytest.mark.parametrize("delay_s", [pytest.param(0.0, id="submitting"), pytest.param(1.0, id="running")])
@pytest.mark.parametrize("sig", SIGNALS)
def test_paper_stops_with_its_workers(tmp_path, sig, delay_s):
    """The signal lands while thousands of jobs are being handed to the pool (0 s after its
    workers appear) or while they run: a signal raised inside the pool's own code once left one
    of its locks held and the command waiting for ever."""
    out = tmp_path / "report"
    previous_output(out)
    proc, tmp = start(["paper", "--out", str(out), "--seeds", "200", "--jobs", "2"], tmp_path)
    err = tmp_path / "stderr.txt"
    wait_for(lambda: len(children(proc.pid)) >= 2 or proc.poll() is not None, 90, "the paper's workers")
    time.sleep(delay_s)
    workers = children(proc.pid)
    assert len(workers) >= 2
    dt = stop_and_check(proc, sig, tmp, err)
    assert dt <= STOP_WITHIN_S, dt
    assert_previous_output(out)
    assert [p for p in os.listdir(tmp_path) if ".tmp-" in p] == []


@pytest.mark.parametrize("sig", SIGNALS)
def test_bench_stops_with_its_workers(tmp_path, sig):
    out = tmp_path / "results.json"
    out.write_text('{"previous": true}\n')
    proc, tmp = start(["bench", "--only", "odometry", "--seeds", "500", "--workers", "2", "--out", str(out)],
                      tmp_path)
    err = tmp_path / "stderr.txt"
    wait_for(lambda: len(children(proc.pid)) >= 2 or proc.poll() is not None, 90, "the bench's workers")
    time.sleep(1.0)
    dt = stop_and_check(proc, sig, tmp, err)
    assert dt <= STOP_WITHIN_S, dt
    assert out.read_text() == '{"previous": true}\n'
    assert sorted(os.listdir(tmp_path)) == ["results.json", "stderr.txt", "tmp"]


@pytest.mark.parametrize("sig", SIGNALS)
def test_connect_stops_on_signal(tmp_path, sig):
    master, slave = os.openpty()
    try:
        name = os.ttyname(slave)
        log = tmp_path / "run.csv"
        proc, tmp = start(["connect", name, "--until-arrived", "--timeout", "600", "--log", str(log)], tmp_path)
        err = tmp_path / "stderr.txt"

        def port_open():
            try:
                return any(os.readlink(f"/proc/{proc.pid}/fd/{fd}") == name for fd in os.listdir(f"/proc/{proc.pid}/fd"))
            except OSError:
                return False

        wait_for(lambda: port_open() or proc.poll() is not None, 60, "connect to open the port")
        time.sleep(0.5)
        os.set_blocking(master, False)
        # Ctrl-C is connect's documented way out: STOP sent, summary printed, exit 1 as not arrived;
        # SIGTERM: STOP sent, then it ends as killed (143)
        dt = stop_and_check(proc, sig, tmp, err, code=1 if sig == signal.SIGINT else None)
        assert dt <= STOP_WITHIN_S, dt
        sent = b""
        try:
            while chunk := os.read(master, 4096):
                sent += chunk
        except (BlockingIOError, OSError):
            pass
        from mecanav import protocol

        types = [m.type for m in protocol.Decoder().feed(sent)]
        assert types[0] == "set_telemetry" and types[-1] == "stop", types  # the robot is told to stop
        assert log.read_text() == ",".join(__import__("mecanav.connect").connect.TELEMETRY_CSV_COLUMNS) + "\n"
    finally:
        os.close(master)
        os.close(slave)


def test_sigterm_while_the_output_is_being_written_leaves_no_hidden_folder(tmp_path):
    sc = tmp_path / "s.toml"  # quick to simulate, a few seconds to write (plots and MCAP of 30,000 rows)
    sc.write_text('duration_s = 60.0\nsettle_s = 0.0\n[route]\ngoal = [50.0, 0.0, 0.0]\n'
                  '[controller]\nposition_hz = 500\nrpm_hz = 1000\n')
    out = tmp_path / "out"
    previous_output(out)
    proc, tmp = start(["run", str(sc), "--out", str(out)], tmp_path)
    err = tmp_path / "stderr.txt"

    def writing():
        return any(n.startswith(".out.tmp-") for n in os.listdir(tmp_path)) or proc.poll() is not None

    wait_for(writing, 120, "the write to start")
    time.sleep(0.2)
    dt = stop_and_check(proc, signal.SIGTERM, tmp, err)
    assert dt <= STOP_WITHIN_S, dt
    assert_previous_output(out)
    assert sorted(os.listdir(tmp_path)) == ["out", "s.toml", "stderr.txt", "tmp"]
