"""What the attack found, fixed and kept fixed (beside tests/python/test_attack.py's bad inputs):
robot files relative to the scenario, names with non-BMP characters, --out as a symbolic link,
crashed runs' leftovers, core status errors naming the Python argument, the log-row cap."""

from __future__ import annotations

import fcntl
import os
import time
import tomllib

import pytest

from mecanav import cli, outputs, scenario
from mecanav.errors import InputError

SCEN = 'robot = "myrobot.toml"\nduration_s = 1.0\n[route]\ngoal = [0.2, 0.0, 0.0]\n'


def _robot(path, mass_kg):
    path.write_text(f"[robot]\nmass_kg = {mass_kg}\n")


def test_relative_robot_is_the_scenario_folders_not_the_current_one(tmp_path, monkeypatch):
    a, b = tmp_path / "a", tmp_path / "b"
    a.mkdir()
    b.mkdir()
    (a / "s.toml").write_text(SCEN)
    _robot(a / "myrobot.toml", 25.0)
    _robot(b / "myrobot.toml", 5.0)  # a robot file of the same name in the current folder
    monkeypatch.chdir(b)
    sc = scenario.load(a / "s.toml")
    assert sc.robot_params["robot"]["mass_kg"] == 25.0
    assert sc.data["robot"] == str(a / "myrobot.toml")  # absolute: to_dict() means the same robot anywhere


def test_relative_robot_missing_beside_the_scenario_is_an_error_even_if_the_cwd_has_one(tmp_path, monkeypatch):
    a, b = tmp_path / "a", tmp_path / "b"
    a.mkdir()
    b.mkdir()
    (a / "s.toml").write_text(SCEN)
    _robot(b / "myrobot.toml", 5.0)
    monkeypatch.chdir(b)
    with pytest.raises(InputError) as e:
        scenario.load(a / "s.toml")
    assert e.value.name == "robot file" and str(a / "myrobot.toml") in str(e.value)


def test_rerun_of_the_written_scenario_from_another_folder_uses_the_same_robot(tmp_path, monkeypatch, capsys):
    a, b, c = tmp_path / "a", tmp_path / "b", tmp_path / "c"
    for d in (a, b, c):
        d.mkdir()
    (a / "s.toml").write_text(SCEN)
    _robot(a / "myrobot.toml", 25.0)
    monkeypatch.chdir(a)
    assert cli.main(["run", "s.toml", "--out", str(b / "run"), "--no-plots", "--no-mcap"]) == 0
    _robot(c / "myrobot.toml", 5.0)
    _robot(a / "myrobot.toml", 7.0)  # even the original file changed since
    monkeypatch.chdir(c)
    again = scenario.load(b / "run" / "scenario.toml")
    assert again.robot_params["robot"]["mass_kg"] == 25.0
    text = (b / "run" / "scenario.toml").read_text()
    assert "# robot: " in text and "myrobot.toml" in text


def test_non_bmp_names_round_trip_through_the_written_toml(tmp_path, capsys):
    name = "route \U0001F916 \U0001D11E \u00e9 \"q\" \\ tab\t"
    (tmp_path / "s.toml").write_text(
        f'name = {outputs._toml_str(name)}\ndescription = "\U0001F600"\nduration_s = 1.0\n'
        '[route]\ngoal = [0.2, 0.0, 0.0]\n', encoding="utf-8")
    assert scenario.load(tmp_path / "s.toml").name == name
    assert cli.main(["run", str(tmp_path / "s.toml"), "--out", str(tmp_path / "o"), "--no-plots", "--no-mcap"]) == 0
    raw = (tmp_path / "o" / "scenario.toml").read_bytes()
    assert b"\\ud83e" not in raw.lower()  # no surrogate escapes (tomllib rejects them)
    d = tomllib.loads(raw.decode("utf-8"))
    assert d["name"] == name and d["description"] == "\U0001F600"
    assert scenario.load(tmp_path / "o" / "scenario.toml").name == name


def test_out_as_a_symlink_writes_into_its_target_and_keeps_the_link(tmp_path, capsys):
    (tmp_path / "s.toml").write_text('duration_s = 1.0\n[route]\ngoal = [0.2, 0.0, 0.0]\n')
    target = tmp_path / "real"
    link = tmp_path / "link"
    link.symlink_to(target)  # dangling at first
    for _ in range(2):  # new, then replacing the previous output
        assert cli.main(["run", str(tmp_path / "s.toml"), "--out", str(link), "--no-plots", "--no-mcap"]) == 0
        assert link.is_symlink() and os.readlink(link) == str(target)
        assert (link / "metrics.json").exists() and (target / "metrics.json").exists()
    assert sorted(os.listdir(tmp_path)) == ["link", "real", "s.toml"]  # no .link.tmp-*, no .real.tmp-*


def _old(p, age_s):
    t = time.time() - age_s
    os.utime(p, (t, t))


def test_crashed_runs_leftovers_are_cleaned_and_live_ones_kept(tmp_path):
    stale = tmp_path / ".out.tmp-crashed1"  # SIGKILL or power cut during an earlier write
    stale.mkdir()
    (stale / "log.csv").write_text("half")
    ro = tmp_path / ".out.tmp-crashed2"  # one with a read-only folder inside
    (ro / "sub").mkdir(parents=True)
    (ro / "sub").chmod(0o555)
    recent = tmp_path / ".out.tmp-justmade"  # younger than STALE_AGE_S: maybe being set up
    recent.mkdir()
    live = tmp_path / ".out.tmp-running"  # another run writing now: it holds the lock
    live.mkdir()
    other = tmp_path / ".other.tmp-crashed"  # another destination's: not this run's business
    other.mkdir()
    for p in (stale, ro, live, other):
        _old(p, outputs.STALE_AGE_S + 5)
    fd = os.open(live, os.O_RDONLY | os.O_DIRECTORY)
    fcntl.flock(fd, fcntl.LOCK_EX)
    try:
        with outputs.AtomicDir(tmp_path / "out") as tmp:
            outputs.write_text(tmp / "a.txt", "new")
        left = sorted(os.listdir(tmp_path))
    finally:
        os.close(fd)
    assert left == [".other.tmp-crashed", ".out.tmp-justmade", ".out.tmp-running", "out"]


def test_core_status_errors_name_the_python_argument_not_the_c_function():
    from mecanav.pid import Pid, PidConfig

    with pytest.raises(InputError) as e:
        Pid(PidConfig(kp=1.0)).step(1e308, -1e308, 0.001)
    assert "setpoint_radps" in e.value.name
    assert "mn_pid" not in str(e.value) and "= 3" not in str(e.value)
    assert e.value.function == "mn_pid_step" and e.value.status == 3  # still there for debugging


def test_count_jump_of_2_31_is_refused_and_leaves_the_pose():
    from mecanav.kinematics import Kinematics
    from mecanav.odometry import MAX_COUNT_STEP, Odometry

    o = Odometry(Kinematics.mecanum(0.22, 0.25, 0.0762), mode="wheels")
    o.update([1000, 1000, 1000, 1000], 0.01)
    pose = o.pose
    with pytest.raises(InputError) as e:
        o.update([1000 + 2**31, 1000, 1000, 1000], 0.01)
    assert e.value.name == "counts[0]" and o.pose == pose
    # just below the bound it is a (huge, but unambiguous) motion
    o.update([1000 + MAX_COUNT_STEP - 1, 1000, 1000, 1000], 1.0)
    assert o.pose != pose


def test_log_row_cap_boundary():
    base = {"route": {"goal": [1.0, 0.0, 0.0]}, "controller": {"position_hz": 2000, "rpm_hz": 2000}}
    rows_max = scenario.MAX_LOG_ROWS
    ok = scenario.validate(dict(base, duration_s=rows_max / 2000))
    assert ok["duration_s"] * 2000 == rows_max
    with pytest.raises(InputError) as e:
        scenario.validate(dict(base, duration_s=rows_max / 2000 + 0.001))
    assert e.value.name == "duration_s" and str(rows_max) in str(e.value)
    # the longest run at the default 100 Hz: the full hour
    assert scenario.validate({"route": {"goal": [1.0, 0.0, 0.0]}, "duration_s": 3600.0})["duration_s"] == 3600.0


def test_full_disk_is_a_named_error_and_keeps_the_previous_output(tmp_path, capsys):
    """A real full file system where one can be mounted (a 512 KB tmpfs, as root); elsewhere the
    same check with ENOSPC raised by the log writer (tests/python/test_attack.py does that too)."""
    import errno
    import subprocess

    disk = tmp_path / "disk"
    disk.mkdir()
    mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=512k", "tmpfs", str(disk)],
                             capture_output=True).returncode == 0
    try:
        (tmp_path / "s.toml").write_text('duration_s = 20.0\nsettle_s = 0.0\n[route]\ngoal = [1.0, 0.0, 0.0]\n')
        out = disk / "o"
        out.mkdir()
        (out / ".mecanav-output").write_text("x\n")
        (out / "metrics.json").write_text("previous\n")
        argv = ["run", str(tmp_path / "s.toml"), "--out", str(out), "--no-plots", "--no-mcap"]
        if mounted:
            rc = cli.main(argv)
        else:
            real = outputs.write_log_csv

            def full(f, log):
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

            outputs.write_log_csv = full
            try:
                rc = cli.main(argv)
            finally:
                outputs.write_log_csv = real
        err = capsys.readouterr().err
        assert rc == 2
        assert f"--out {out}: could not write" in err and "No space left on device" in err
        assert "previous output is unchanged" in err and "Traceback" not in err
        assert sorted(os.listdir(disk)) == ["o"] and (out / "metrics.json").read_text() == "previous\n"
    finally:
        if mounted:
            subprocess.run(["umount", str(disk)], check=True)
