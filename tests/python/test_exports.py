"""ROS 2 bags and WPILib logs of a run (mecanav.ros2bag, mecanav.wpilog, `mecanav export`), read
back with the other tools' own readers: rosbags (its rosbag2 reader, its MCAP storage and its
stock ROS 2 Humble message types, not the definitions we embed) for the bag, and robotpy's
wpiutil DataLogReader with wpimath's Pose2d struct decoder for the .wpilog. Every topic / entry,
its type and its message count are checked against the run's log.csv, and the values too."""

from __future__ import annotations

import math
import os
import tomllib
from pathlib import Path

import numpy as np
import pytest

from mecanav import cli, outputs, paths
from mecanav.errors import InputError

ROOT = paths.ROOT
W = ("fl", "fr", "rl", "rr")

ROS2_TOPICS = {
    "/odom": "nav_msgs/msg/Odometry",
    "/tf": "tf2_msgs/msg/TFMessage",
    "/imu": "sensor_msgs/msg/Imu",
    "/joint_states": "sensor_msgs/msg/JointState",
    "/ground_truth/odom": "nav_msgs/msg/Odometry",
    "/mecanav/reference": "geometry_msgs/msg/PoseStamped",
}
WPILOG_ENTRIES = {
    "/mecanav/Pose/True": "struct:Pose2d",
    "/mecanav/Pose/Estimated": "struct:Pose2d",
    "/mecanav/Pose/Reference": "struct:Pose2d",
    "/mecanav/Wheels/SetpointRadps": "double[]",
    "/mecanav/Wheels/MeasuredRadps": "double[]",
    "/mecanav/Wheels/SlipTrueMps": "double[]",
    "/mecanav/Wheels/SlipFlag": "boolean[]",
    "/mecanav/Wheels/EncoderCounts": "int64[]",
    "/mecanav/Gyro/RateRadps": "double",
    "/mecanav/Error/TrackingM": "double",
    "/mecanav/Error/OdometryM": "double",
}


def _yaw(q) -> float:
    """Heading of a rotation about z from its quaternion (x, y, z, w)."""
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def _wrap(a):
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def _run_dir(tmp_path_factory, scenario: str) -> Path:
    out = tmp_path_factory.mktemp("run") / "out"
    rc = cli.main(["run", str(ROOT / "scenarios" / scenario), "--out", str(out), "--no-plots", "--ros2", "--wpilog",
                   "--progress", "never"])
    assert rc == 0
    return out


@pytest.fixture(scope="module")
def slip_run(tmp_path_factory):
    """A slip scenario run with `mecanav run --ros2 --wpilog`: its directory and log.csv."""
    out = _run_dir(tmp_path_factory, "slippery_patch.toml")
    return out, outputs.read_log_csv(out / "log.csv")


def _bag(path: Path):
    """{topic: [(log time ns, deserialized message)]} and {topic: (type, count)} by rosbags."""
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    msgs: dict[str, list] = {}
    with Reader(path) as r:
        conns = {c.topic: (c.msgtype, c.msgcount) for c in r.connections}
        for conn, t, raw in r.messages():
            msgs.setdefault(conn.topic, []).append((t, ts.deserialize_cdr(raw, conn.msgtype)))
    return msgs, conns


def _counts_per_wheel_rev(robot_name: str) -> float:
    """x4 decoding of the robot file's encoder (lines per channel per motor turn) through its gear."""
    robot = tomllib.loads((ROOT / "robots" / f"{robot_name}.toml").read_text())
    return 4.0 * float(robot["encoder"]["cpr"]) * float(robot["gear"]["ratio"])


def test_ros2_bag_topics_types_counts_and_values(slip_run):
    out, log = slip_run
    n = len(log["t"])
    assert int(np.count_nonzero(np.asarray(log["slip_flag_fl"]) | np.asarray(log["slip_flag_fr"])
                                | np.asarray(log["slip_flag_rl"]) | np.asarray(log["slip_flag_rr"]))) > 0, \
        "a slip scenario: some tick flags a slipping wheel"
    msgs, conns = _bag(out / "ros2")
    ref_rows = np.isfinite(log["x_ref"]) & np.isfinite(log["y_ref"]) & np.isfinite(log["theta_ref"])
    expected_counts = {t: (int(np.count_nonzero(ref_rows)) if t == "/mecanav/reference" else n) for t in ROS2_TOPICS}
    assert conns == {t: (ROS2_TOPICS[t], expected_counts[t]) for t in ROS2_TOPICS}
    assert {t: len(m) for t, m in msgs.items()} == expected_counts
    t_ns = np.round(np.asarray(log["t"]) * 1e9).astype(np.int64)

    odom = msgs["/odom"]
    for i, (lt, m) in enumerate(odom):
        assert lt == t_ns[i] == m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
        assert (m.header.frame_id, m.child_frame_id) == ("odom", "base_link")  # REP-105
    pos = np.array([[m.pose.pose.position.x, m.pose.pose.position.y, m.pose.pose.position.z] for _, m in odom])
    np.testing.assert_array_equal(pos[:, 0], log["x_est"])
    np.testing.assert_array_equal(pos[:, 1], log["y_est"])
    assert not pos[:, 2].any()
    yaw = np.array([_yaw(m.pose.pose.orientation) for _, m in odom])
    np.testing.assert_allclose(_wrap(yaw - log["theta_est"]), 0.0, atol=1e-12)
    # no covariance column in this log: all zeros (ROS: unknown)
    assert all(not np.any(m.pose.covariance) for _, m in odom)

    tf = msgs["/tf"]
    for (lt, m), (_, o) in zip(tf, odom):
        (tr,) = m.transforms
        assert (tr.header.frame_id, tr.child_frame_id) == ("odom", "base_link")
        assert tr.header.stamp == o.header.stamp and lt == tr.header.stamp.sec * 10**9 + tr.header.stamp.nanosec
        assert (tr.transform.translation.x, tr.transform.translation.y) == (o.pose.pose.position.x,
                                                                              o.pose.pose.position.y)
        assert tr.transform.rotation == o.pose.pose.orientation

    imu = msgs["/imu"]
    assert all(m.header.frame_id == "base_link" for _, m in imu)
    np.testing.assert_array_equal([m.angular_velocity.z for _, m in imu], log["gyro_rate"])
    assert all(m.orientation_covariance[0] == -1 and m.linear_acceleration_covariance[0] == -1 for _, m in imu)

    js = msgs["/joint_states"]
    cpr = _counts_per_wheel_rev("reference")
    for i, (_, m) in enumerate(js):
        assert list(m.name) == [f"wheel_{w}_joint" for w in W]
        np.testing.assert_allclose(m.position, [log[f"enc_{w}"][i] * 2 * math.pi / cpr for w in W], rtol=1e-15)
        np.testing.assert_allclose(m.velocity, [log[f"rpm_meas_{w}"][i] * 2 * math.pi / 60 for w in W], rtol=1e-15)

    gt = msgs["/ground_truth/odom"]
    np.testing.assert_array_equal([m.pose.pose.position.x for _, m in gt], log["x"])
    np.testing.assert_array_equal([m.pose.pose.position.y for _, m in gt], log["y"])
    np.testing.assert_allclose(_wrap(np.array([_yaw(m.pose.pose.orientation) for _, m in gt]) - log["theta"]), 0,
                               atol=1e-12)

    ref = msgs["/mecanav/reference"]
    np.testing.assert_array_equal([m.pose.position.x for _, m in ref], np.asarray(log["x_ref"])[ref_rows])
    assert all(m.header.frame_id == "odom" for _, m in ref)


def test_ros2_bag_embeds_the_standard_definitions(slip_run):
    """Each schema record holds the message definition with its dependencies: parsed by rosbags'
    own .msg parser, every type has the fields (names and order) of rosbags' stock Humble types."""
    from mcap.reader import make_reader
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    stock = get_typestore(Stores.ROS2_HUMBLE)
    out, _ = slip_run
    with open(out / "ros2" / "ros2_0.mcap", "rb") as f:
        reader = make_reader(f)
        header = reader.get_header()
        summary = reader.get_summary()
    assert header.profile == "ros2"
    assert {c.message_encoding for c in summary.channels.values()} == {"cdr"}
    schemas = {s.name: s for s in summary.schemas.values()}
    assert set(schemas) == set(ROS2_TOPICS.values())
    for name, s in schemas.items():
        assert s.encoding == "ros2msg"
        sections = s.data.decode().split("=" * 80 + "\n")
        parsed = dict(get_types_from_msg(sections[0], name))
        for sec in sections[1:]:
            head, _, body = sec.partition("\n")
            assert head.startswith("MSG: ")
            pkg, typ = head[5:].split("/")
            parsed.update(get_types_from_msg(body, f"{pkg}/msg/{typ}"))
        for tname, (_, fields) in parsed.items():
            assert [f[0] for f in fields] == [f[0] for f in stock.fielddefs[tname][1]], tname


def test_ros2_odometry_follows_rep103(tmp_path_factory):
    """x forward, y left, yaw counter-clockwise: driving forward gives a positive body x speed,
    strafing left a positive body y speed, in /odom's twist (base_link) as in the plant's truth."""
    for scenario, axis in (("straight.toml", "x"), ("strafe.toml", "y")):
        out = _run_dir(tmp_path_factory, scenario)
        log = outputs.read_log_csv(out / "log.csv")
        msgs, _ = _bag(out / "ros2")
        mid = slice(len(log["t"]) // 4, len(log["t"]) // 2)  # cruising
        v = {k: np.array([getattr(m.twist.twist.linear, k) for _, m in msgs["/odom"]])[mid] for k in "xy"}
        vt = {k: np.array([getattr(m.twist.twist.linear, k) for _, m in msgs["/ground_truth/odom"]])[mid] for k in "xy"}
        other = "y" if axis == "x" else "x"
        assert np.all(v[axis] > 0.1) and np.all(vt[axis] > 0.1)
        assert np.all(np.abs(v[other]) < 0.2 * v[axis])
        # the field-frame displacement the same way (the robot heads along +x at the start)
        assert log[f"{axis}_est"][-1] > 0.9 * (3.0 if axis == "x" else 2.0)
    # a positive heading is a counter-clockwise rotation about +z: quaternion z > 0
    from mecanav import ros2bag

    q = ros2bag._quat(0.3)
    assert q["z"] > 0 and math.isclose(q["z"], math.sin(0.15)) and math.isclose(q["w"], math.cos(0.15))


def test_ros2_pose_covariance_layout():
    """cov_<a>_<b> columns land in ROS's row-major 6x6 (x, y, z, roll, pitch, yaw), symmetric."""
    from mecanav import ros2bag

    log = {"t": np.array([0.0, 0.01]), "cov_x_x": np.array([1.0, 2.0]), "cov_y_y": np.array([3.0, 4.0]),
           "cov_theta_theta": np.array([5.0, 6.0]), "cov_x_y": np.array([0.5, 0.25]),
           "cov_x_theta": np.array([0.125, 0.0625])}
    c = ros2bag.pose_covariance(log).reshape(2, 6, 6)
    assert c[1, 0, 0] == 2.0 and c[1, 1, 1] == 4.0 and c[1, 5, 5] == 6.0
    assert c[0, 0, 1] == c[0, 1, 0] == 0.5 and c[0, 0, 5] == c[0, 5, 0] == 0.125
    assert np.count_nonzero(c[0]) == 3 + 4
    with pytest.raises(InputError, match="cov_x_z"):
        ros2bag.pose_covariance({"t": np.zeros(1), "cov_x_z": np.zeros(1)})


class _Rec:
    """What a DataLogReader record holds, read out while iterating (the reader reuses them)."""

    _GET = {"double": "getDouble", "double[]": "getDoubleArray", "boolean[]": "getBooleanArray",
            "int64[]": "getIntegerArray"}

    def __init__(self, r, type_: str):
        self.timestamp = r.getTimestamp()
        self.raw = bytes(r.getRaw())
        get = self._GET.get(type_)
        self.value = getattr(r, get)() if get else None


def _wpilog(path: Path):
    from wpiutil.log import DataLogReader

    rd = DataLogReader(str(path))
    assert rd.isValid()
    starts, recs = {}, {}
    for r in rd:
        if r.isStart():
            s = r.getStartData()
            starts[s.entry] = (s.name, s.type, s.metadata)
        elif not r.isControl():
            name, type_, _ = starts[r.getEntry()]
            recs.setdefault(name, []).append(_Rec(r, type_))
    return rd, {v[0]: v[1] for v in starts.values()}, recs


def test_wpilog_entries_types_counts_and_values(slip_run):
    from wpimath.geometry import Pose2d
    from wpiutil import wpistruct

    out, log = slip_run
    n = len(log["t"])
    rd, types, recs = _wpilog(out / "run.wpilog")
    assert rd.getVersion() == 0x0100
    assert {k: v for k, v in types.items() if not k.startswith("/.schema/")} == WPILOG_ENTRIES
    ref_rows = np.isfinite(log["x_ref"]) & np.isfinite(log["y_ref"]) & np.isfinite(log["theta_ref"])
    for name in WPILOG_ENTRIES:
        want = int(np.count_nonzero(ref_rows)) if name in ("/mecanav/Pose/Reference", "/mecanav/Error/TrackingM") else n
        assert len(recs[name]) == want, name
    t_us = np.round(np.asarray(log["t"]) * 1e6).astype(np.int64)
    for name in ("/mecanav/Pose/True", "/mecanav/Wheels/SlipFlag", "/mecanav/Gyro/RateRadps"):
        assert [r.timestamp for r in recs[name]] == list(t_us)

    for name, cols in (("/mecanav/Pose/True", ("x", "y", "theta")), ("/mecanav/Pose/Estimated", ("x_est", "y_est", "theta_est"))):
        poses = [wpistruct.unpack(Pose2d, r.raw) for r in recs[name]]
        np.testing.assert_array_equal([p.X() for p in poses], log[cols[0]])
        np.testing.assert_array_equal([p.Y() for p in poses], log[cols[1]])
        np.testing.assert_allclose(_wrap(np.array([p.rotation().radians() for p in poses]) - log[cols[2]]), 0, atol=1e-12)
    ref = [wpistruct.unpack(Pose2d, r.raw) for r in recs["/mecanav/Pose/Reference"]]
    np.testing.assert_array_equal([p.X() for p in ref], np.asarray(log["x_ref"])[ref_rows])

    flags = np.array([r.value for r in recs["/mecanav/Wheels/SlipFlag"]])
    np.testing.assert_array_equal(flags, np.stack([log[f"slip_flag_{w}"] for w in W], axis=1).astype(bool))
    assert flags.any(), "the slip scenario's flags are in the log"
    np.testing.assert_array_equal([r.value for r in recs["/mecanav/Wheels/EncoderCounts"]],
                                  np.stack([log[f"enc_{w}"] for w in W], axis=1))
    for name, prefix, scale in (("/mecanav/Wheels/SetpointRadps", "rpm_set", 2 * math.pi / 60),
                                ("/mecanav/Wheels/MeasuredRadps", "rpm_meas", 2 * math.pi / 60),
                                ("/mecanav/Wheels/SlipTrueMps", "slip_true", 1.0)):
        np.testing.assert_allclose([r.value for r in recs[name]],
                                   np.stack([log[f"{prefix}_{w}"] for w in W], axis=1) * scale, rtol=1e-15)
    np.testing.assert_array_equal([r.value for r in recs["/mecanav/Gyro/RateRadps"]], log["gyro_rate"])
    odo = np.hypot(np.asarray(log["x"]) - log["x_est"], np.asarray(log["y"]) - log["y_est"])
    np.testing.assert_allclose([r.value for r in recs["/mecanav/Error/OdometryM"]], odo, rtol=1e-15)


def test_wpilog_struct_schemas_match_wpilibs_own_writer(slip_run, tmp_path):
    """The /.schema entries are those WPILib's DataLogWriter writes for a Pose2d struct entry."""
    from wpimath.geometry import Pose2d, Rotation2d
    from wpiutil import DataLogWriter, wpistruct

    ref_path = tmp_path / "wpilib.wpilog"
    w = DataLogWriter(str(ref_path))
    w.addStructSchema(Pose2d)
    entry = w.start("/pose", f"struct:{wpistruct.getTypeName(Pose2d)}")
    w.appendRaw(entry, wpistruct.pack(Pose2d(1.0, 2.0, Rotation2d(0.5))), 0)
    w.flush()
    w.stop()
    _, ref_types, ref_recs = _wpilog(ref_path)
    _, types, recs = _wpilog(slip_run[0] / "run.wpilog")
    want = {k: v for k, v in ref_types.items() if k.startswith("/.schema/")}
    assert want and {k: v for k, v in types.items() if k.startswith("/.schema/")} == want
    for k in want:
        assert recs[k][0].raw == ref_recs[k][0].raw
    assert ref_types["/pose"] == types["/mecanav/Pose/True"]
    assert ref_recs["/pose"][0].raw == __import__("struct").pack("<3d", 1.0, 2.0, 0.5)


# --- bad input: named errors, nothing written ----------------------------------------------------

def _leftovers(parent: Path) -> list[str]:
    return sorted(p for p in os.listdir(parent) if p.startswith("."))


def _export(tmp_path, run_dir, *extra):
    return cli.main(["export", str(run_dir), "--out", str(tmp_path / "exp"), *extra])


def test_export_of_a_run_dir_matches_the_runs_own(slip_run, tmp_path):
    out, log = slip_run
    assert _export(tmp_path, out) == 0
    _, conns = _bag(tmp_path / "exp" / "ros2")
    _, conns0 = _bag(out / "ros2")
    assert conns == conns0
    assert (tmp_path / "exp" / "run.wpilog").read_bytes()[:6] == b"WPILOG"


def test_export_refuses_an_existing_output(slip_run, tmp_path, capsys):
    (tmp_path / "exp").mkdir()
    (tmp_path / "exp" / "keep.txt").write_text("mine")
    assert _export(tmp_path, slip_run[0]) == 2
    err = capsys.readouterr().err
    assert "--out" in err and "does not exist yet" in err
    assert os.listdir(tmp_path / "exp") == ["keep.txt"]


def _copy_run(src: Path, dst: Path, log: dict) -> Path:
    dst.mkdir()
    with open(dst / "log.csv", "w") as f:
        _write_csv(f, log)
    (dst / "scenario.toml").write_bytes((src / "scenario.toml").read_bytes())
    return dst


def _write_csv(f, log):
    """A log.csv of any columns (outputs.write_log_csv insists on the complete set)."""
    cols = list(log)
    f.write(",".join(cols) + "\n")
    for i in range(len(log[cols[0]])):
        f.write(",".join(repr(float(log[c][i])) for c in cols) + "\n")


def test_export_refuses_a_log_without_timestamps(slip_run, tmp_path, capsys):
    out, log = slip_run
    bad = {k: v for k, v in log.items() if k != "t"}
    src = _copy_run(out, tmp_path / "src", bad)
    assert _export(tmp_path, src) == 2
    err = capsys.readouterr().err
    assert "log.csv: t" in err and "no timestamps" in err
    assert not (tmp_path / "exp").exists() and _leftovers(tmp_path) == []


def test_export_refuses_time_going_backwards(slip_run, tmp_path, capsys):
    out, log = slip_run
    bad = dict(log)
    bad["t"] = np.array(log["t"], dtype=float)
    bad["t"][5] = bad["t"][3]
    src = _copy_run(out, tmp_path / "src", bad)
    assert _export(tmp_path, src) == 2
    err = capsys.readouterr().err
    assert "log.csv: t" in err and "non-decreasing" in err and "row 6" in err
    assert not (tmp_path / "exp").exists()


@pytest.mark.parametrize("column,what", [("x_est", "ROS 2 /odom (nav_msgs/msg/Odometry)"),
                                         ("gyro_rate", "ROS 2 /imu (sensor_msgs/msg/Imu)"),
                                         ("slip_flag_rl", "WPILib log entry /mecanav/Wheels/SlipFlag")])
def test_export_refuses_a_log_without_a_needed_column(slip_run, tmp_path, capsys, column, what):
    out, log = slip_run
    src = _copy_run(out, tmp_path / "src", {k: v for k, v in log.items() if k != column})
    wpi_only = column.startswith("slip_flag")
    assert _export(tmp_path, src, *(["--wpilog"] if wpi_only else ["--ros2"])) == 2
    err = capsys.readouterr().err
    assert f"log.csv: {column}" in err and f"needed by {what}" in err
    assert not (tmp_path / "exp").exists() and _leftovers(tmp_path) == []


def test_export_needs_the_scenario_for_the_ros2_joints(slip_run, tmp_path, capsys):
    out, log = slip_run
    src = _copy_run(out, tmp_path / "src", log)
    (src / "scenario.toml").unlink()
    assert _export(tmp_path, src, "--ros2") == 2
    err = capsys.readouterr().err
    assert "run_dir" in err and "scenario.toml" in err and "--scenario" in err
    assert not (tmp_path / "exp").exists()
    # the .wpilog alone needs no scenario; with --scenario the bag is written
    assert _export(tmp_path, src, "--wpilog") == 0 and os.listdir(tmp_path / "exp") != []
    assert cli.main(["export", str(src), "--out", str(tmp_path / "exp2"), "--ros2", "--scenario",
                     str(ROOT / "scenarios" / "slippery_patch.toml")]) == 0
    assert (tmp_path / "exp2" / "ros2" / "metadata.yaml").exists()


def test_a_failure_while_writing_leaves_nothing(slip_run, tmp_path, monkeypatch, capsys):
    """The bag is written, then the .wpilog fails (disk full): no output, no temporary folder."""
    from mecanav import wpilog

    def full(path, log, metadata=None):
        raise OSError(28, "No space left on device", str(path))

    monkeypatch.setattr(wpilog, "write_wpilog", full)
    assert _export(tmp_path, slip_run[0]) == 2
    assert "No space left on device" in capsys.readouterr().err
    assert not (tmp_path / "exp").exists() and _leftovers(tmp_path) == []


def test_run_without_the_options_writes_neither(tmp_path):
    """Without --ros2/--wpilog a run writes neither (the default output is unchanged)."""
    out = tmp_path / "r"
    assert cli.main(["run", str(ROOT / "scenarios" / "straight.toml"), "--out", str(out), "--no-plots",
                     "--progress", "never"]) == 0
    assert (out / "log.csv").exists()
    assert not (out / "ros2").exists() and not (out / "run.wpilog").exists()
