"""Run outputs: log.csv round trip, metrics.json, plots, MCAP contents, atomic writes, the CLI."""

from __future__ import annotations

import json
import math
import os
import sys
import types

import numpy as np
import pytest

from mecanav import analysis, cli, outputs
from mecanav.errors import InputError

from fake_runs import straight_run

FIXED_COLUMNS = (  # docs/outputs.md, log.csv
    "t, x, y, theta, x_est, y_est, theta_est, x_ref, y_ref, theta_ref, enc_fl, enc_fr, enc_rl, enc_rr, "
    "gyro_rate, rpm_set_fl, rpm_set_fr, rpm_set_rl, rpm_set_rr, rpm_meas_fl, rpm_meas_fr, rpm_meas_rl, "
    "rpm_meas_rr, slip_true_fl, slip_true_fr, slip_true_rl, slip_true_rr, slip_flag_fl, slip_flag_fr, "
    "slip_flag_rl, slip_flag_rr"
).split(", ")

METRIC_KEYS = ("final_error_m", "final_heading_error_rad", "rms_path_error_m", "max_path_error_m",
               "odom_final_error_m", "duration_s", "arrived", "sim_realtime_factor")


def _leftovers(parent):
    return [p for p in os.listdir(parent) if ".tmp-" in p]


def test_log_csv_has_the_fixed_columns_and_round_trips_exactly(tmp_path):
    r = straight_run(wobble_m=0.01)
    r.log["duty_fl"] = np.linspace(0, 1, r.log["t"].size)  # an extra column goes after the fixed ones
    out = outputs.write_run(tmp_path / "run", r, plots=False, mcap=False)
    header = (out / "log.csv").read_text().splitlines()[0].split(",")
    assert header == FIXED_COLUMNS + ["duty_fl"]
    back = outputs.read_log_csv(out / "log.csv")
    assert len((out / "log.csv").read_text().splitlines()) == r.log["t"].size + 1
    for c in header:
        np.testing.assert_array_equal(back[c], r.log[c], err_msg=c)  # 17 digits: exact doubles
    assert back["enc_fl"].dtype.kind == "i"


def test_metrics_json_has_every_key_and_run_info(tmp_path):
    r = straight_run()
    out = outputs.write_run(tmp_path / "run", r, plots=False, mcap=False,
                            info={"mode": "nested", "seed": 3})
    m = json.loads((out / "metrics.json").read_text())
    for k in METRIC_KEYS:
        assert m[k] == r.metrics[k]
    assert m["run"] == {"mode": "nested", "seed": 3}


def test_plots_are_png_files(tmp_path):
    out = outputs.write_run(tmp_path / "run", straight_run(wobble_m=0.02), mcap=False)
    for name in ("route.png", "position_error.png", "wheel_speeds.png", "slip.png"):
        data = (out / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n", name
        assert len(data) > 5000, name


def test_mcap_has_foxglove_schemas_and_the_logged_poses(tmp_path):
    from mcap.reader import make_reader

    r = straight_run(wobble_m=0.02)
    out = outputs.write_run(tmp_path / "run", r, plots=False)
    n = r.log["t"].size
    counts, poses, wheels = {}, [], []
    with open(out / "run.mcap", "rb") as f:
        reader = make_reader(f)
        for schema, channel, message in reader.iter_messages():
            assert schema.encoding == "jsonschema" and channel.message_encoding == "json"
            counts[(channel.topic, schema.name)] = counts.get((channel.topic, schema.name), 0) + 1
            msg = json.loads(message.data)
            if channel.topic == "/pose/true":
                poses.append((message.log_time, msg))
            if channel.topic == "/wheels":
                wheels.append(msg)
    assert counts[("/pose/true", "foxglove.PoseInFrame")] == n
    assert counts[("/pose/estimated", "foxglove.PoseInFrame")] == n
    assert counts[("/pose/reference", "foxglove.PoseInFrame")] == n
    assert counts[("/tf", "foxglove.FrameTransform")] == n
    assert counts[("/scene", "foxglove.SceneUpdate")] == 1
    assert counts[("/wheels", "mecanav.WheelState")] == n
    k = n // 2
    t_ns, msg = poses[k]
    assert t_ns == round(r.log["t"][k] * 1e9)
    assert msg["timestamp"]["sec"] * 10**9 + msg["timestamp"]["nsec"] == t_ns
    p, q = msg["pose"]["position"], msg["pose"]["orientation"]
    assert p["x"] == pytest.approx(r.log["x"][k]) and p["y"] == pytest.approx(r.log["y"][k])
    # yaw from the quaternion (rotation about z): theta = 2 atan2(qz, qw)
    assert 2 * math.atan2(q["z"], q["w"]) == pytest.approx(r.log["theta"][k], abs=1e-12)
    assert q["x"] ** 2 + q["y"] ** 2 + q["z"] ** 2 + q["w"] ** 2 == pytest.approx(1.0)
    assert wheels[k]["enc_counts"] == [int(r.log[f"enc_{w}"][k]) for w in ("fl", "fr", "rl", "rr")]


@pytest.mark.parametrize("exc", [RuntimeError("disk full"), KeyboardInterrupt()])
def test_failure_mid_write_leaves_nothing(tmp_path, monkeypatch, exc):
    """metrics.json and log.csv are already written when the plots fail: none of it may appear."""
    calls = []

    def failing(directory, figures):
        calls.append(sorted(os.listdir(directory)))
        raise exc

    monkeypatch.setattr(outputs, "write_figures", failing)
    dest = tmp_path / "run"
    with pytest.raises(type(exc)):
        outputs.write_run(dest, straight_run())
    assert calls and "log.csv" in calls[0]  # the failure really came after files were written
    assert not dest.exists()
    assert os.listdir(tmp_path) == []


def test_failure_keeps_the_previous_output_whole(tmp_path, monkeypatch):
    dest = tmp_path / "run"
    outputs.write_run(dest, straight_run(length_m=1.0), plots=False, mcap=False)
    before = {p: (dest / p).read_bytes() for p in os.listdir(dest)}

    def failing(log, info):
        raise OSError("crash while writing the MCAP file")

    from mecanav import foxglove
    monkeypatch.setattr(foxglove, "mcap_bytes", failing)
    with pytest.raises(OSError):
        outputs.write_run(dest, straight_run(length_m=2.0), plots=False)
    assert {p: (dest / p).read_bytes() for p in os.listdir(dest)} == before
    assert _leftovers(tmp_path) == []


def test_replacing_a_previous_output_removes_its_old_files(tmp_path):
    dest = tmp_path / "run"
    outputs.write_run(dest, straight_run(), plots=False, mcap=True)
    assert (dest / "run.mcap").exists()
    outputs.write_run(dest, straight_run(length_m=2.0), plots=False, mcap=False)
    assert not (dest / "run.mcap").exists()
    assert json.loads((dest / "metrics.json").read_text())["duration_s"] == pytest.approx(4.0)
    assert sorted(os.listdir(tmp_path)) == ["run"]


def test_a_foreign_directory_is_never_replaced(tmp_path):
    foreign = tmp_path / "home"
    foreign.mkdir()
    (foreign / "thesis.tex").write_text("precious")
    with pytest.raises(InputError, match="--out"):
        outputs.write_run(foreign, straight_run(), plots=False, mcap=False)
    assert os.listdir(foreign) == ["thesis.tex"]
    f = tmp_path / "file"
    f.write_text("x")
    with pytest.raises(InputError, match="existing file"):
        outputs.check_destination(f)


def _fake_sil(monkeypatch, run):
    import mecanav

    fake = types.ModuleType("mecanav.sil")
    fake.run = run
    monkeypatch.setitem(sys.modules, "mecanav.sil", fake)
    monkeypatch.setattr(mecanav, "sil", fake, raising=False)


def test_cli_run_writes_every_file(tmp_path, monkeypatch, capsys):
    seen = {}

    def run(scenario, *, mode=None, seed=None, progress=None):
        seen.update(scenario=scenario, mode=mode, seed=seed)
        for k in range(5):
            progress(k / 4)
        return straight_run(wobble_m=0.01, seed=seed)

    _fake_sil(monkeypatch, run)
    rc = cli.main(["run", "scen.toml", "--out", str(tmp_path / "o"), "--mode", "single", "--seed", "7"])
    assert rc == 0
    assert seen == {"scenario": "scen.toml", "mode": "single", "seed": 7}
    assert sorted(os.listdir(tmp_path / "o")) == sorted(
        [".mecanav-output", "log.csv", "metrics.json", "position_error.png", "route.png", "run.mcap",
         "slip.png", "wheel_speeds.png"])
    m = json.loads((tmp_path / "o" / "metrics.json").read_text())
    assert m["run"]["mode"] == "single" and m["run"]["seed"] == 7
    assert "final_error_m" in capsys.readouterr().out


def test_cli_bad_scenario_writes_nothing(tmp_path, monkeypatch, capsys):
    def run(scenario, *, mode=None, seed=None, progress=None):
        raise InputError("robot.mass_kg", -3.0, "a number in (0, 500]")

    _fake_sil(monkeypatch, run)
    rc = cli.main(["run", "bad.toml", "--out", str(tmp_path / "o")])
    assert rc == 2
    assert "robot.mass_kg" in capsys.readouterr().err
    assert os.listdir(tmp_path) == []


def test_cli_rejects_unknown_mode(tmp_path):
    with pytest.raises(SystemExit) as e:
        cli.main(["run", "x.toml", "--out", str(tmp_path / "o"), "--mode", "turbo"])
    assert e.value.code == 2


# --- analysis ---------------------------------------------------------------------------------


def test_distance_to_polyline_matches_hand_geometry():
    # L-shaped route (0,0) -> (2,0) -> (2,1)
    px, py = [0.0, 1.0, 2.0, 2.0], [0.0, 0.0, 0.0, 1.0]
    pts_x = [1.0, 2.5, -1.0, 3.0, 1.5]
    pts_y = [0.3, 0.5, 0.0, 2.0, 0.8]
    # hand: above 1st leg -> 0.3; right of 2nd leg -> 0.5; before start -> 1.0;
    # beyond the end (2,1): hypot(1, 1); inside the corner: min(0.8, 0.5) = 0.5
    want = [0.3, 0.5, 1.0, math.sqrt(2.0), 0.5]
    got = analysis.distance_to_polyline_m(pts_x, pts_y, px, py)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)


def test_distance_travelled_and_errors():
    log = {"x": np.array([0.0, 3.0, 3.0]), "y": np.array([0.0, 4.0, 5.0]),
           "x_ref": np.array([0.0, 3.0, 3.0]), "y_ref": np.array([0.0, 4.0, 4.0]),
           "x_est": np.array([0.0, 0.0, 0.0]), "y_est": np.array([0.0, 0.0, 0.0])}
    np.testing.assert_allclose(analysis.distance_travelled_m(log), [0.0, 5.0, 6.0])
    np.testing.assert_allclose(analysis.tracking_error_m(log), [0.0, 0.0, 1.0])
    np.testing.assert_allclose(analysis.odometry_error_m(log), [0.0, 5.0, math.hypot(3, 5)])
    assert analysis.final_lateral_error_m(log) == pytest.approx(1.0)


def test_statistics():
    assert analysis.mean_std([1.0, 3.0]) == {"mean": 2.0, "std": math.sqrt(2.0)}
    assert analysis.mean_std([4.0]) == {"mean": 4.0, "std": 0.0}
    assert analysis.improvement_pct([10.0, 10.0], [1.0, 0.8]) == pytest.approx(91.0)
    s = analysis.improvement_summary([2.0, 2.0, 2.0], [1.0, 1.0, 1.0])
    assert s == {"mean": 50.0, "ci95_low": 50.0, "ci95_high": 50.0}
    rng = np.random.default_rng(1)
    b = 1.0 + 0.1 * rng.standard_normal(12)
    i = 0.2 + 0.05 * rng.standard_normal(12)
    s = analysis.improvement_summary(b, i)
    assert s["ci95_low"] < s["mean"] < s["ci95_high"]
    assert 70 < s["ci95_low"] and s["ci95_high"] < 90


class _Stream:
    def __init__(self, tty):
        self.tty, self.text = tty, ""

    def isatty(self):
        return self.tty

    def write(self, s):
        self.text += s

    def flush(self):
        pass


def test_progress_bar_on_a_terminal_and_silent_for_short_runs_elsewhere():
    from mecanav.commands.run import ProgressBar

    tty = _Stream(True)
    bar = ProgressBar("always", stream=tty)
    bar(5.0, 10.0)  # the SIL's progress(simulated_s, duration_s)
    bar(10.0, 10.0)
    bar.close()
    assert "100%" in tty.text
    log = _Stream(False)
    bar = ProgressBar("auto", stream=log)  # not a terminal: only after 10 s
    bar(0.5)
    bar(1.0)
    bar.close()
    assert log.text == ""


def test_scenario_toml_round_trips():
    import tomllib

    from mecanav import paper

    sc = paper.experiments(paper.PaperConfig())
    for e in sc:
        for a in e.arms:
            assert tomllib.loads(paper.scenario_toml(a.scenario)) == a.scenario
