"""Bad input, as a user and a hostile tester would give it: every case must end with a named error
(the message names the option or key) and a non-zero exit, no Python traceback, no hang, and
nothing left behind (no temporary folder, no half-written output, the previous output intact).

Run as a script (``python tests/python/test_attack.py``) it prints the figures: cases tried /
handled cleanly / tracebacks / hangs / leftovers. Under pytest every case is one test.

Which item each group covers: ``FILES`` (directories, non-UTF-8 files, 400-digit integers,
missing files; named errors instead of tracebacks), ``OUT`` (--out: a file, an executable file as
its parent, a read-only previous output, a full disk; leftovers), ``LIMITS`` (the largest
scenario, a singular wheel layout), ``CONNECT`` (silent or garbage port, refused START, nan
times, --log into a missing folder), ``API`` (the Python API's errors name the argument).
"""

from __future__ import annotations

import contextlib
import errno
import io
import math
import os
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import pytest

MECANAV = str(Path(sys.executable).with_name("mecanav"))
GOOD = '[route]\ngoal = [0.3, 0.0, 0.0]\n'  # a valid scenario (with duration_s = 2.0 it is quick)
BIG = "1" + "0" * 399  # a 400-digit integer


@dataclass
class Case:
    id: str
    argv: list[str] | None = None  # mecanav arguments (in-process), {d} = the case's folder
    files: dict[str, "str | bytes | None"] = field(default_factory=dict)  # None = a directory
    names: tuple[str, ...] = ()  # the message must contain one of these (the option or key)
    api: Callable[[Path], None] | None = None  # a Python API call that must raise InputError
    subprocess_s: float | None = None  # run as a process with this time limit (hang detection)
    setup: Callable[[Path], object] | None = None
    check: Callable[[Path], None] | None = None  # extra checks after the command (leftovers)
    gives_up_after_s: float | None = None  # connect: it must end this soon (its --timeout)


def _scen(extra: str = "", head: str = "") -> str:
    return head + "duration_s = 2.0\n" + GOOD + extra


# --- files: scenario and robot -----------------------------------------------------------------
FILES = [
    Case("scenario-is-a-directory", ["run", "{d}/s.toml", "--out", "{d}/o"], {"s.toml": None}, ("scenario",)),
    Case("scenario-not-utf8", ["run", "{d}/s.toml", "--out", "{d}/o"], {"s.toml": b"name = \"\xff\xfe\"\n" + GOOD.encode()},
         ("scenario",)),
    Case("scenario-binary", ["run", "{d}/s.toml", "--out", "{d}/o"], {"s.toml": bytes(range(256))}, ("scenario",)),
    Case("scenario-missing", ["run", "{d}/nope.toml", "--out", "{d}/o"], {}, ("scenario",)),
    Case("scenario-bad-toml", ["run", "{d}/s.toml", "--out", "{d}/o"], {"s.toml": "[route\n"}, ("scenario",)),
    Case("seed-400-digits", ["run", "{d}/s.toml", "--out", "{d}/o"], {"s.toml": _scen(head=f"seed = {BIG}\n")}, ("seed",)),
    Case("duration-400-digits", ["run", "{d}/s.toml", "--out", "{d}/o"],
         {"s.toml": f"duration_s = {BIG}\n" + GOOD}, ("duration_s",)),
    Case("goal-400-digits", ["run", "{d}/s.toml", "--out", "{d}/o"],
         {"s.toml": f"duration_s = 2.0\n[route]\ngoal = [{BIG}, 0, 0]\n"}, ("route.goal[0]",)),
    Case("position-hz-400-digits", ["run", "{d}/s.toml", "--out", "{d}/o"],
         {"s.toml": _scen(f"[controller]\nposition_hz = -{BIG}\n")}, ("controller.position_hz",)),
    Case("seed-cli-400-digits", ["run", "{d}/s.toml", "--out", "{d}/o", "--seed", BIG], {"s.toml": _scen()}, ("seed",)),
    Case("duration-1e400", ["run", "{d}/s.toml", "--out", "{d}/o"], {"s.toml": "duration_s = 1e400\n" + GOOD},
         ("duration_s",)),
    Case("robot-is-a-directory", ["run", "{d}/s.toml", "--out", "{d}/o"],
         {"s.toml": _scen(head='robot = "r.toml"\n'), "r.toml": None}, ("robot",)),
    Case("robot-not-utf8", ["run", "{d}/s.toml", "--out", "{d}/o"],
         {"s.toml": _scen(head='robot = "r.toml"\n'), "r.toml": b"[robot]\nmass_kg = 2\xff\n"}, ("robot",)),
    Case("robot-missing", ["run", "{d}/s.toml", "--out", "{d}/o"], {"s.toml": _scen(head='robot = "r.toml"\n')},
         ("robot",)),
    Case("robot-400-digits", ["run", "{d}/s.toml", "--out", "{d}/o"],
         {"s.toml": _scen(head='robot = "r.toml"\n'), "r.toml": f"[robot]\nmass_kg = {BIG}\n"}, ("robot.mass_kg",)),
    Case("robot-cmd-directory", ["robot", "{d}/r.toml"], {"r.toml": None}, ("robot",)),
    Case("robot-cmd-not-utf8", ["robot", "{d}/r.toml"], {"r.toml": b"\x80\x81"}, ("robot",)),
    Case("robot-cmd-400-digits", ["robot", "{d}/r.toml"], {"r.toml": f"[encoder]\ncpr = {BIG}\n"},
         ("encoder.cpr",)),
    Case("pil-scenario-is-a-directory", ["pil", "{d}/s.toml", "--out", "{d}/o"], {"s.toml": None}, ("scenario",)),
    Case("pil-scenario-not-utf8", ["pil", "{d}/s.toml", "--out", "{d}/o"], {"s.toml": b"\xff" + GOOD.encode()},
         ("scenario",)),
]

# --- limits ------------------------------------------------------------------------------------
SINGULAR = ("[robot]\nroller_angle_fl_rad = 0.0\nroller_angle_fr_rad = 0.0\nroller_angle_rl_rad = 0.0\n"
            "roller_angle_rr_rad = 0.0\n")
LIMITS = [
    Case("largest-scenario", ["run", "{d}/s.toml", "--out", "{d}/o"],
         {"s.toml": "duration_s = 3600.0\n" + GOOD + "[controller]\nposition_hz = 2000\nrpm_hz = 2000\n"},
         ("duration_s",)),
    Case("plant-hz-below-substep", ["run", "{d}/s.toml", "--out", "{d}/o"],
         {"s.toml": _scen("[controller]\nplant_hz = 2000\n")}, ("controller.plant_hz",)),
    Case("robot-cmd-singular-layout", ["robot", "{d}/r.toml"], {"r.toml": SINGULAR}, ("roller_angle_fl_rad",)),
    Case("run-singular-layout", ["run", "{d}/s.toml", "--out", "{d}/o"],
         {"s.toml": _scen(head='robot = "r.toml"\n'), "r.toml": SINGULAR}, ("roller_angle_fl_rad",)),
]


# --- --out -------------------------------------------------------------------------------------
def _exe_file(d: Path) -> None:
    f = d / "tool.sh"
    f.write_text("#!/bin/sh\nexit 0\n")
    f.chmod(0o755)


def _previous(d: Path, read_only: bool = False) -> None:
    o = d / "o"
    o.mkdir()
    (o / ".mecanav-output").write_text("x\n")
    (o / "metrics.json").write_text("previous\n")
    if read_only:
        o.chmod(0o555)


def _previous_intact(d: Path) -> None:
    o = d / "o"
    assert sorted(os.listdir(o)) == [".mecanav-output", "metrics.json"]
    assert (o / "metrics.json").read_text() == "previous\n"
    o.chmod(0o755)


def _full_disk(d: Path):
    """The disk fills up while log.csv is written (ENOSPC from the second write on)."""
    import builtins

    real_open = builtins.open

    class Full(io.TextIOWrapper):
        pass

    def fake_open(path, mode="r", *a, **k):
        f = real_open(path, mode, *a, **k)
        if "w" in mode and str(path).endswith("log.csv"):
            def write(s, _w=f.write):
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))
            f.write = write
        return f

    return fake_open


OUT = [
    Case("out-is-a-file", ["run", "{d}/s.toml", "--out", "{d}/f"], {"s.toml": _scen(), "f": "x"}, ("--out",)),
    Case("out-parent-is-an-executable-file", ["run", "{d}/s.toml", "--out", "{d}/tool.sh/o"], {"s.toml": _scen()},
         ("--out",), setup=_exe_file),
    Case("out-under-an-executable-file-deeper", ["run", "{d}/s.toml", "--out", "{d}/tool.sh/a/b"],
         {"s.toml": _scen()}, ("--out",), setup=_exe_file),
    Case("out-foreign-directory", ["run", "{d}/s.toml", "--out", "{d}/theirs"],
         {"s.toml": _scen(), "theirs": None, "theirs/thesis.tex": "precious"}, ("--out",)),
    Case("bench-out-is-a-directory", ["bench", "--out", "{d}/dir", "--only", "compute"], {"dir": None}, ("--out",)),
    Case("bench-out-under-an-executable-file", ["bench", "--out", "{d}/tool.sh/r.json", "--only", "compute"], {},
         ("--out",), setup=_exe_file),
    Case("paper-out-is-a-file", ["paper", "--out", "{d}/f", "--seeds", "1"], {"f": "x"}, ("--out",)),
    Case("paper-out-under-an-executable-file", ["paper", "--out", "{d}/tool.sh/r", "--seeds", "1"], {}, ("--out",),
         setup=_exe_file),
    Case("pil-out-under-an-executable-file", ["pil", "{d}/s.toml", "--out", "{d}/tool.sh/o"], {"s.toml": _scen()},
         ("--out",), setup=_exe_file),
    Case("out-read-only-previous-output", ["run", "{d}/s.toml", "--out", "{d}/o"], {"s.toml": _scen()}, ("--out",),
         setup=lambda d: _previous(d, read_only=True), check=_previous_intact),
    Case("out-disk-full", ["run", "{d}/s.toml", "--out", "{d}/o", "--no-plots", "--no-mcap"], {"s.toml": _scen()},
         ("--out",), setup=_previous, check=_previous_intact),
]


# --- connect (processes: a hang is a failure) ---------------------------------------------------
class FakeMaster:
    """The master side of a pseudo-terminal: silent, garbage, or a master refusing START."""

    def __init__(self, mode: str):
        self.m, self.s = os.openpty()
        self.name = os.ttyname(self.s)
        self.mode = mode
        self.stop = threading.Event()
        self.t = threading.Thread(target=self._run, daemon=True)
        self.t.start()

    def _run(self):
        import random

        from mecanav import protocol as P

        rng = random.Random(1)
        dec = P.Decoder()
        os.set_blocking(self.m, False)
        t_next = 0.0
        while not self.stop.is_set():
            try:
                data = os.read(self.m, 4096)
            except (BlockingIOError, OSError):
                data = b""
            if self.mode == "garbage":
                os.write(self.m, bytes(rng.randrange(256) for _ in range(64)))
            elif self.mode == "refuse":
                for msg in dec.feed(data) if data else []:
                    if msg.type == "start":
                        ack = P.Message("ack", 0, {"acked_type": int(P.lib.MN_MSG_HOST_START),
                                                   "acked_seq": msg.seq, "status": int(P.lib.MN_ERR_STATE)})
                        os.write(self.m, P.encode(ack))
                if time.monotonic() > t_next:  # telemetry: the gyro calibration never ends
                    t_next = time.monotonic() + 0.05
                    os.write(self.m, P.encode(_telemetry(P, flags=int(P.lib.MN_TELEM_GYRO_CAL))))
            time.sleep(0.01)

    def close(self):
        self.stop.set()
        self.t.join()
        os.close(self.m)
        os.close(self.s)


def _telemetry(P, flags: int):
    return P.Message("telemetry", 0, {
        "t_ms": 1000, "pose": (0.0, 0.0, 0.0), "chassis": (0.0, 0.0, 0.0), "wheel_set_radps": [0.0] * 4,
        "wheel_meas_radps": [0.0] * 4, "gyro_radps": 0.0, "slip_mask": 0, "posctl_mode": 0, "target_index": 0,
        "flags": flags})


CONNECT = [
    Case("connect-silent-until-arrived", ["connect", "{port:silent}", "--until-arrived", "--timeout", "2"], {},
         ("nothing valid",), gives_up_after_s=2, subprocess_s=20),
    Case("connect-silent-goal", ["connect", "{port:silent}", "--goal", "1", "0", "0", "--until-arrived",
                                 "--timeout", "2"], {}, ("START",), gives_up_after_s=2, subprocess_s=20),
    Case("connect-garbage-until-arrived", ["connect", "{port:garbage}", "--until-arrived", "--timeout", "2"], {},
         ("nothing valid",), gives_up_after_s=2, subprocess_s=20),
    Case("connect-start-refused", ["connect", "{port:refuse}", "--goal", "1", "0", "0", "--until-arrived",
                                   "--timeout", "1"], {}, ("refused START: status 5", "gyro calibration"),
         gives_up_after_s=1, subprocess_s=20),
    Case("connect-default-timeout-silent", ["connect", "{port:silent}", "--until-arrived"], {}, ("5 s",),
         gives_up_after_s=5, subprocess_s=25),
    Case("connect-duration-nan", ["connect", "{port:silent}", "--duration", "nan"], {}, ("--duration",)),
    Case("connect-duration-inf", ["connect", "{port:silent}", "--duration", "inf"], {}, ("--duration",)),
    Case("connect-duration-negative", ["connect", "{port:silent}", "--duration", "-1"], {}, ("--duration",)),
    Case("connect-wait-nan", ["connect", "{port:silent}", "--wait", "nan"], {}, ("--wait",)),
    Case("connect-wait-negative", ["connect", "{port:silent}", "--wait", "-1"], {}, ("--wait",)),
    Case("connect-wait-huge", ["connect", "{port:silent}", "--wait", "1e9"], {}, ("--wait",)),
    Case("connect-timeout-nan", ["connect", "{port:silent}", "--timeout", "nan"], {}, ("--timeout",)),
    Case("connect-timeout-zero", ["connect", "{port:silent}", "--timeout", "0"], {}, ("--timeout",)),
    Case("connect-telemetry-ms-negative", ["connect", "{port:silent}", "--telemetry-ms", "-5"], {}, ("--telemetry-ms",)),
    Case("connect-log-missing-folder", ["connect", "{port:silent}", "--log", "{d}/nope/run.csv"], {}, ("--log",)),
    Case("connect-log-is-a-directory", ["connect", "{port:silent}", "--log", "{d}/dir"], {"dir": None}, ("--log",)),
    Case("connect-no-such-port", ["connect", "{d}/no-such-port"], {}, ("PORT",)),
]


# --- Python API --------------------------------------------------------------------------------
def _kin():
    from mecanav.kinematics import Kinematics

    return Kinematics.mecanum(0.22, 0.25, 0.0762)


def _odo(**kw):
    from mecanav.odometry import Odometry

    return Odometry(_kin(), **kw)


def _jump(_):
    o = _odo()
    o.update([100, 100, 100, 100], 0.01, 0.0)
    o.update([100 + 2**31, 100, 100, 100], 0.01, 0.0)


def _pid_overflow(_):
    from mecanav.pid import Pid, PidConfig

    Pid(PidConfig(kp=1.0)).step(1e308, -1e308, 0.001)


API = [
    Case("api-counts-per-turn-none", api=lambda d: _odo(counts_per_turn=None), names=("counts_per_turn",)),
    Case("api-counts-per-turn-nan", api=lambda d: _odo(counts_per_turn=math.nan), names=("counts_per_turn",)),
    Case("api-counts-per-turn-inf", api=lambda d: _odo(counts_per_turn=math.inf), names=("counts_per_turn",)),
    Case("api-counts-per-turn-str", api=lambda d: _odo(counts_per_turn="512"), names=("counts_per_turn",)),
    Case("api-mode-list", api=lambda d: _odo(mode=["slip-id"]), names=("mode",)),
    Case("api-mode-dict", api=lambda d: _odo(mode={}), names=("mode",)),
    Case("api-slip-hold-nan", api=lambda d: _odo(slip={"hold_updates": math.nan}), names=("slip.hold_updates",)),
    Case("api-slip-hold-inf", api=lambda d: _odo(slip={"hold_updates": math.inf}), names=("slip.hold_updates",)),
    Case("api-counts-inf", api=lambda d: _odo(counts=(0, 0, 0, math.inf)), names=("counts[3]",)),
    Case("api-counts-nan-update", api=lambda d: _odo().update([0, math.nan, 0, 0], 0.01), names=("counts[1]",)),
    Case("api-counts-strings", api=lambda d: _odo().update(["a", 0, 0, 0], 0.01), names=("counts[0]",)),
    Case("api-counts-jump-2^31", api=_jump, names=("counts[0]",)),
    Case("api-setpoint-strings", api=lambda d: _odo().update([0] * 4, 0.01, setpoint_radps=["x"] * 4),
         names=("setpoint_radps",)),
    Case("api-integrate-twist-short", api=lambda d: __import__("mecanav.odometry").odometry.integrate_twist(
        (0, 0, 0), (1, 0), 0.1), names=("twist",)),
    Case("api-integrate-twist-none", api=lambda d: __import__("mecanav.odometry").odometry.integrate_twist(
        (0, 0, 0), None, 0.1), names=("twist",)),
    Case("api-inverse-1e308", api=lambda d: _kin().inverse([1e308] * 3), names=("chassis",)),
    Case("api-pid-overflow-names-argument", api=_pid_overflow, names=("setpoint_radps - measurement_radps",)),
]

for _c in CONNECT:  # a connect that does not give up would hang the test: always a process with a limit
    _c.subprocess_s = _c.subprocess_s or 20.0

ALL = FILES + LIMITS + OUT + CONNECT + API


# --- running a case ----------------------------------------------------------------------------
@dataclass
class Outcome:
    clean: bool = False
    traceback: bool = False
    hang: bool = False
    leftovers: list[str] = field(default_factory=list)
    message: str = ""


def _make_files(d: Path, files: dict) -> None:
    for name, content in files.items():
        p = d / name
        p.parent.mkdir(parents=True, exist_ok=True)
        if content is None:
            p.mkdir(exist_ok=True)
        elif isinstance(content, bytes):
            p.write_bytes(content)
        else:
            p.write_text(content)


def _leftovers(d: Path, tmp: Path, before: set[str]) -> list[str]:
    left = [str(p.relative_to(d)) for p in d.rglob("*") if ".tmp-" in p.name or p.name.endswith(".tmp")]
    left += [f"TMPDIR/{n}" for n in os.listdir(tmp)]
    if (d / "o").exists() and "o" not in before:
        left.append("o (an output for a bad input)")
    return left


def run_case(c: Case, d: Path) -> Outcome:
    import tempfile

    d.mkdir(parents=True, exist_ok=True)
    tmp = d.parent / (d.name + "-tmpdir")
    tmp.mkdir(exist_ok=True)
    _make_files(d, c.files)
    fake = c.setup(d) if c.setup is not None else None
    before = set(os.listdir(d))
    out = Outcome()
    old_tempdir = tempfile.tempdir
    tempfile.tempdir = str(tmp)
    masters = []
    try:
        if c.api is not None:
            from mecanav.errors import InputError

            try:
                c.api(d)
                out.message = "no error"
            except InputError as exc:
                out.message = str(exc)
                out.clean = any(n in exc.name or n in str(exc) for n in c.names)
            except Exception as exc:  # noqa: BLE001 - the wrong exception type is the finding
                out.traceback = True
                out.message = f"{type(exc).__name__}: {exc}"
            return out
        argv = []
        for a in c.argv:
            if a.startswith("{port:"):
                fm = FakeMaster(a[6:-1])
                masters.append(fm)
                a = fm.name
            argv.append(a.replace("{d}", str(d)))
        if c.subprocess_s is not None:
            env = dict(os.environ, TMPDIR=str(tmp))
            try:
                p = subprocess.run([MECANAV, *argv], capture_output=True, text=True, timeout=c.subprocess_s,
                                   env=env, stdin=subprocess.DEVNULL)
                rc, err = p.returncode, p.stderr
            except subprocess.TimeoutExpired as exc:
                out.hang = True
                out.message = f"no exit within {c.subprocess_s} s"
                return out
        else:
            from mecanav import cli

            buf_err, buf_out = io.StringIO(), io.StringIO()
            patch = contextlib.nullcontext()
            if c.id == "out-disk-full":
                import builtins
                from unittest import mock

                patch = mock.patch.object(builtins, "open", _full_disk(d))
            try:
                with contextlib.redirect_stderr(buf_err), contextlib.redirect_stdout(buf_out), patch:
                    rc = cli.main(argv)
            except SystemExit as exc:  # argparse: its own named message
                rc = exc.code
            except BaseException as exc:  # noqa: BLE001
                out.traceback = True
                out.message = f"{type(exc).__name__}: {exc}"
                return out
            err = buf_err.getvalue()
        out.message = err.strip().splitlines()[-1] if err.strip() else ""
        out.traceback = "Traceback" in err
        out.clean = rc not in (0, None) and not out.traceback and any(n in err for n in c.names)
    finally:
        tempfile.tempdir = old_tempdir
        for fm in masters:
            fm.close()
    if c.check is not None:
        try:
            c.check(d)
        except AssertionError as exc:
            out.leftovers.append(f"check failed: {exc}")
    out.leftovers += _leftovers(d, tmp, before)
    return out


@pytest.mark.parametrize("case", ALL, ids=[c.id for c in ALL])
def test_bad_input_is_a_named_error(case, tmp_path):
    t0 = time.monotonic()
    o = run_case(case, tmp_path / "case")
    assert not o.hang, o.message
    assert not o.traceback, o.message
    assert o.clean, f"not a named error: {o.message!r} (expected one of {case.names})"
    assert o.leftovers == [], o.leftovers
    if case.gives_up_after_s is not None:  # gave up after its time-out (plus start-up and the START retries)
        assert time.monotonic() - t0 < case.gives_up_after_s + 8.0


def main() -> int:
    import tempfile

    root = Path(tempfile.mkdtemp(prefix="mecanav-attack-"))
    n = clean = tb = hangs = left = 0
    for i, c in enumerate(ALL):
        o = run_case(c, root / f"{i:03d}")
        n += 1
        clean += o.clean and not o.leftovers
        tb += o.traceback
        hangs += o.hang
        left += bool(o.leftovers)
        mark = "ok " if o.clean and not o.leftovers else "BAD"
        print(f"{mark} {c.id:40s} {o.message[:110]}" + (f"  leftovers: {o.leftovers}" if o.leftovers else ""))
    print(f"\ntried {n}  handled cleanly {clean}  tracebacks {tb}  hangs {hangs}  leftovers {left}")
    import shutil

    shutil.rmtree(root, ignore_errors=True)
    return 0 if clean == n else 1


if __name__ == "__main__":
    sys.exit(main())
