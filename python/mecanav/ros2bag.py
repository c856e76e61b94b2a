"""A run as a ROS 2 bag (rosbag2 directory: ``metadata.yaml`` + one MCAP file), without ROS.

Messages are ROS 2 messages in CDR, written with ``mcap-ros2-support``; each schema record holds
the standard message definition (below) with its dependencies, as rosbag2 stores them, so
``ros2 bag play DIR``, rviz, robot_localization and Nav2 take the bag as it is.

========================  ============================  =========================================
topic                     type                          content
========================  ============================  =========================================
``/odom``                 nav_msgs/msg/Odometry         the estimate: ``odom`` -> ``base_link``
``/tf``                   tf2_msgs/msg/TFMessage        the same transform, ``odom`` -> ``base_link``
``/imu``                  sensor_msgs/msg/Imu           yaw rate (gyro), frame ``base_link``
``/joint_states``         sensor_msgs/msg/JointState    four wheels: angle (rad), speed (rad/s)
``/ground_truth/odom``    nav_msgs/msg/Odometry         the plant's true pose and twist
``/mecanav/reference``    geometry_msgs/msg/PoseStamped the position controller's reference
========================  ============================  =========================================

Conventions (REP-103, REP-105): x forward, y left, z up, yaw counter-clockwise; the odometry's
frame ``odom`` is the field frame the run starts in (the estimate starts at the true start
pose); ``base_link`` is the robot. Stamps are the run's simulated time (``t``, from 0).

Covariances: the pose covariance of ``/odom`` comes from the log's ``cov_<a>_<b>`` columns
(a, b in x, y, theta; the estimator's covariance) when the log has them (the fused estimator's own
``cov_xx`` ... columns describe its pose, not this one, and are not used); otherwise the whole
matrix is zero, which ROS reads as "covariance unknown". The twist (the estimate's finite
differences, in ``base_link``) has no covariance estimate: zero. ``/imu`` has no orientation
and, unless the log has ``accel_x``/``accel_y`` columns (m/s^2, robot frame) with ``accel_valid``
set (where the log has that column), no linear acceleration: element 0 of those covariances is -1
(sensor_msgs/Imu: "no estimate").
"""

from __future__ import annotations

import io
import math

import numpy as np

from . import analysis
from .errors import InputError

ODOM_FRAME = "odom"
BASE_FRAME = "base_link"
JOINT_NAMES = tuple(f"wheel_{w}_joint" for w in analysis.WHEELS)
BAG_FILE = "ros2_0.mcap"

# The standard ROS 2 message definitions (Humble and later; comments left out), one per type.
_DEFS = {
    "builtin_interfaces/Time": "int32 sec\nuint32 nanosec\n",
    "std_msgs/Header": "builtin_interfaces/Time stamp\nstring frame_id\n",
    "geometry_msgs/Point": "float64 x\nfloat64 y\nfloat64 z\n",
    "geometry_msgs/Vector3": "float64 x\nfloat64 y\nfloat64 z\n",
    "geometry_msgs/Quaternion": "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n",
    "geometry_msgs/Pose": "geometry_msgs/Point position\ngeometry_msgs/Quaternion orientation\n",
    "geometry_msgs/PoseWithCovariance": "geometry_msgs/Pose pose\nfloat64[36] covariance\n",
    "geometry_msgs/Twist": "geometry_msgs/Vector3 linear\ngeometry_msgs/Vector3 angular\n",
    "geometry_msgs/TwistWithCovariance": "geometry_msgs/Twist twist\nfloat64[36] covariance\n",
    "geometry_msgs/Transform": "geometry_msgs/Vector3 translation\ngeometry_msgs/Quaternion rotation\n",
    "geometry_msgs/TransformStamped": "std_msgs/Header header\nstring child_frame_id\n"
                                      "geometry_msgs/Transform transform\n",
    "geometry_msgs/PoseStamped": "std_msgs/Header header\ngeometry_msgs/Pose pose\n",
    "nav_msgs/Odometry": "std_msgs/Header header\nstring child_frame_id\n"
                         "geometry_msgs/PoseWithCovariance pose\ngeometry_msgs/TwistWithCovariance twist\n",
    "sensor_msgs/Imu": "std_msgs/Header header\ngeometry_msgs/Quaternion orientation\n"
                       "float64[9] orientation_covariance\ngeometry_msgs/Vector3 angular_velocity\n"
                       "float64[9] angular_velocity_covariance\ngeometry_msgs/Vector3 linear_acceleration\n"
                       "float64[9] linear_acceleration_covariance\n",
    "sensor_msgs/JointState": "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\n"
                              "float64[] effort\n",
    "tf2_msgs/TFMessage": "geometry_msgs/TransformStamped[] transforms\n",
}

TOPICS = {
    "/odom": "nav_msgs/msg/Odometry",
    "/tf": "tf2_msgs/msg/TFMessage",
    "/imu": "sensor_msgs/msg/Imu",
    "/joint_states": "sensor_msgs/msg/JointState",
    "/ground_truth/odom": "nav_msgs/msg/Odometry",
    "/mecanav/reference": "geometry_msgs/msg/PoseStamped",
}

#: log columns each topic needs (the run's own columns; ``cov_*``/``accel_*`` are optional)
NEEDED_COLUMNS = {
    "/odom": ("t", "x_est", "y_est", "theta_est"),
    "/tf": ("t", "x_est", "y_est", "theta_est"),
    "/imu": ("t", "gyro_rate"),
    "/joint_states": ("t", *(f"enc_{w}" for w in analysis.WHEELS), *(f"rpm_meas_{w}" for w in analysis.WHEELS)),
    "/ground_truth/odom": ("t", "x", "y", "theta"),
    "/mecanav/reference": ("t", "x_ref", "y_ref", "theta_ref"),
}

_COV_AXES = {"x": 0, "y": 1, "theta": 5}  # index in ROS's (x, y, z, roll, pitch, yaw)


def _short(datatype: str) -> str:
    pkg, _, name = datatype.rpartition("/")
    return f"{pkg.split('/')[0]}/{name}"


def _deps(short: str, seen: list[str]) -> None:
    for line in _DEFS[short].splitlines():
        ftype = line.split()[0].split("[")[0]
        if "/" in ftype and ftype not in seen:
            seen.append(ftype)
            _deps(ftype, seen)


def message_definition(datatype: str) -> str:
    """The concatenated definition of ``datatype`` (e.g. ``nav_msgs/msg/Odometry``) as rosbag2
    stores it in an MCAP schema: the type's own fields, then each dependency after a line of
    ``=`` and ``MSG: pkg/Name``."""
    short = _short(datatype)
    seen: list[str] = []
    _deps(short, seen)
    parts = [_DEFS[short]]
    for d in seen:
        parts.append("=" * 80 + f"\nMSG: {d}\n" + _DEFS[d])
    return "\n".join(parts)


def check_timestamps(log: dict, where: str = "log") -> np.ndarray:
    """The log's ``t`` as float seconds: present, finite, >= 0 and non-decreasing, else
    InputError naming ``<where>: t``."""
    if "t" not in log:
        raise InputError(f"{where}: t", None, "a time column t (s) in the log", "the log has no timestamps")
    t = np.asarray(log["t"], dtype=float)
    if t.size == 0:
        raise InputError(f"{where}: t", "no rows", "at least one logged tick")
    bad = ~np.isfinite(t) | (t < 0)
    if bad.any():
        i = int(np.argmax(bad))
        raise InputError(f"{where}: t", float(t[i]), "finite times >= 0 s", f"row {i + 1}")
    back = np.diff(t) < 0
    if back.any():
        i = int(np.argmax(back)) + 1
        raise InputError(f"{where}: t", float(t[i]), "non-decreasing times (s)",
                         f"row {i + 1} is earlier than row {i}")
    return t


def check_columns(log: dict, needed: dict, fmt: str, where: str = "log", types: dict | None = None) -> None:
    """Every column each message needs is in the log, else InputError naming the column and the
    message (``fmt`` topic, its type from ``types``) it is for."""
    for topic, cols in needed.items():
        for c in cols:
            if c not in log:
                kind = f" ({types[topic]})" if types and topic in types else ""
                raise InputError(f"{where}: {c}", None, f"a column {c} (needed by {fmt} {topic}{kind})",
                                 "the log lacks it")


def pose_covariance(log: dict) -> np.ndarray | None:
    """(N, 36) row-major 6x6 pose covariances from the ``cov_<a>_<b>`` columns, or None.

    The fused estimator's columns (``cov_xx`` ... ``cov_ww``, :data:`mecanav.result.POSE_COV_COLUMNS`
    and ``TWIST_COV_COLUMNS``) are not these: they belong to the fused pose (``x_fused`` ...), not to
    the estimate ``/odom`` carries, and are left out of it."""
    from .result import POSE_COV_COLUMNS, TWIST_COV_COLUMNS

    fused = set(POSE_COV_COLUMNS) | set(TWIST_COV_COLUMNS)
    names = [k for k in log if k.startswith("cov_") and k not in fused]
    if not names:
        return None
    n = len(np.asarray(log["t"]))
    cov = np.zeros((n, 6, 6))
    for k in names:
        parts = k[4:].split("_")
        if len(parts) != 2 or parts[0] not in _COV_AXES or parts[1] not in _COV_AXES:
            raise InputError(f"log: {k}", None, "covariance columns cov_<a>_<b> with a, b in x, y, theta")
        i, j = _COV_AXES[parts[0]], _COV_AXES[parts[1]]
        v = np.asarray(log[k], dtype=float)
        cov[:, i, j] = v
        cov[:, j, i] = v
    return cov.reshape(n, 36)


def body_twist(t: np.ndarray, x: np.ndarray, y: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """(N, 3) robot-frame twist (vx forward, vy left m/s, omega rad/s) of a field-frame pose
    track: central differences of the position and the unwrapped heading, the velocity turned
    by -theta into the robot frame. Zero where time does not advance."""
    t = np.asarray(t, float)
    if t.size < 2:
        return np.zeros((t.size, 3))
    th = np.unwrap(np.asarray(theta, float))
    with np.errstate(invalid="ignore", divide="ignore"):
        vx, vy, om = (np.gradient(np.asarray(a, float), t) for a in (x, y, th))
    c, s = np.cos(theta), np.sin(theta)
    out = np.stack([c * vx + s * vy, -s * vx + c * vy, om], axis=1)
    return np.where(np.isfinite(out), out, 0.0)


def _stamp(t_ns: int) -> dict:
    return {"sec": int(t_ns // 1_000_000_000), "nanosec": int(t_ns % 1_000_000_000)}


def _quat(theta: float) -> dict:
    return {"x": 0.0, "y": 0.0, "z": math.sin(theta / 2.0), "w": math.cos(theta / 2.0)}


def _pose(x, y, theta) -> dict:
    return {"position": {"x": float(x), "y": float(y), "z": 0.0}, "orientation": _quat(float(theta))}


def _twist(v) -> dict:
    return {"linear": {"x": float(v[0]), "y": float(v[1]), "z": 0.0},
            "angular": {"x": 0.0, "y": 0.0, "z": float(v[2])}}


def messages(log: dict, counts_per_wheel_rev: float):
    """Yield ``(topic, t_ns, message dict)`` in time order. ``counts_per_wheel_rev``: decoded
    encoder counts per wheel turn (the joint angle of ``enc_*``)."""
    t = check_timestamps(log)
    check_columns(log, NEEDED_COLUMNS, "ROS 2", types=TOPICS)
    if not (counts_per_wheel_rev > 0 and math.isfinite(counts_per_wheel_rev)):
        raise InputError("counts_per_wheel_rev", counts_per_wheel_rev, "a finite number > 0")
    col = {k: np.asarray(v) for k, v in log.items()}
    t_ns = np.round(t * 1e9).astype(np.int64)
    cov = pose_covariance(log)
    zero36 = [0.0] * 36
    est_twist = body_twist(t, col["x_est"], col["y_est"], col["theta_est"])
    if all(k in col for k in ("vx", "vy", "omega")):  # the plant's twist (field frame)
        th = col["theta"]
        true_twist = np.stack([np.cos(th) * col["vx"] + np.sin(th) * col["vy"],
                               -np.sin(th) * col["vx"] + np.cos(th) * col["vy"], col["omega"]], axis=1)
    else:
        true_twist = body_twist(t, col["x"], col["y"], col["theta"])
    accel = all(k in col for k in ("accel_x", "accel_y"))
    # the SIL logs accel_x/accel_y always (0 without an accelerometer): accel_valid says which are readings
    valid = (np.asarray(col["accel_valid"]) != 0) if "accel_valid" in col else np.full(len(col["t"]), accel)
    rad_per_count = 2.0 * math.pi / counts_per_wheel_rev
    radps_per_rpm = 2.0 * math.pi / 60.0
    enc = np.stack([col[f"enc_{w}"] for w in analysis.WHEELS], axis=1).astype(float) * rad_per_count
    wspd = np.stack([col[f"rpm_meas_{w}"] for w in analysis.WHEELS], axis=1).astype(float) * radps_per_rpm
    for i in range(t.size):
        ns = int(t_ns[i])
        st = _stamp(ns)
        xe, ye, te = float(col["x_est"][i]), float(col["y_est"][i]), float(col["theta_est"][i])
        yield "/odom", ns, {
            "header": {"stamp": st, "frame_id": ODOM_FRAME}, "child_frame_id": BASE_FRAME,
            "pose": {"pose": _pose(xe, ye, te), "covariance": zero36 if cov is None else [float(v) for v in cov[i]]},
            "twist": {"twist": _twist(est_twist[i]), "covariance": zero36},
        }
        yield "/tf", ns, {"transforms": [{
            "header": {"stamp": st, "frame_id": ODOM_FRAME}, "child_frame_id": BASE_FRAME,
            "transform": {"translation": {"x": xe, "y": ye, "z": 0.0}, "rotation": _quat(te)}}]}
        yield "/imu", ns, {
            "header": {"stamp": st, "frame_id": BASE_FRAME},
            "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0},
            "orientation_covariance": [-1.0] + [0.0] * 8,
            "angular_velocity": {"x": 0.0, "y": 0.0, "z": float(col["gyro_rate"][i])},
            "angular_velocity_covariance": [0.0] * 9,
            "linear_acceleration": {"x": float(col["accel_x"][i]) if accel and valid[i] else 0.0,
                                    "y": float(col["accel_y"][i]) if accel and valid[i] else 0.0, "z": 0.0},
            "linear_acceleration_covariance": ([0.0] if accel and valid[i] else [-1.0]) + [0.0] * 8,
        }
        yield "/joint_states", ns, {
            "header": {"stamp": st, "frame_id": ""}, "name": list(JOINT_NAMES),
            "position": [float(v) for v in enc[i]], "velocity": [float(v) for v in wspd[i]], "effort": [],
        }
        yield "/ground_truth/odom", ns, {
            "header": {"stamp": st, "frame_id": ODOM_FRAME}, "child_frame_id": BASE_FRAME,
            "pose": {"pose": _pose(col["x"][i], col["y"][i], col["theta"][i]), "covariance": zero36},
            "twist": {"twist": _twist(true_twist[i]), "covariance": zero36},
        }
        xr, yr, tr = (float(col[k][i]) for k in ("x_ref", "y_ref", "theta_ref"))
        if math.isfinite(xr) and math.isfinite(yr) and math.isfinite(tr):  # NaN: no path at that tick
            yield "/mecanav/reference", ns, {"header": {"stamp": st, "frame_id": ODOM_FRAME},
                                             "pose": _pose(xr, yr, tr)}


def mcap_bytes(log: dict, counts_per_wheel_rev: float, metadata: dict | None = None) -> tuple[bytes, dict]:
    """The bag's MCAP file in memory and ``{topic: message count}``."""
    from mcap.writer import CompressionType
    from mcap_ros2.writer import Writer

    from .foxglove import _has_zstd

    buf = io.BytesIO()
    w = Writer(buf, compression=CompressionType.ZSTD if _has_zstd() else CompressionType.NONE)
    schemas = {dt: w.register_msgdef(dt, message_definition(dt)) for dt in sorted(set(TOPICS.values()))}
    count = {topic: 0 for topic in TOPICS}
    for topic, ns, msg in messages(log, counts_per_wheel_rev):
        w.write_message(topic, schemas[TOPICS[topic]], msg, log_time=ns, publish_time=ns, sequence=count[topic])
        count[topic] += 1
    meta = {str(k): str(v) for k, v in (metadata or {}).items()}
    meta["pose_covariance"] = "from the log's cov_* columns" if pose_covariance(log) is not None else \
        "not estimated (all zeros = unknown)"
    w.add_metadata("mecanav.run", meta)
    w.finish()
    return buf.getvalue(), count


def metadata_yaml(log: dict, counts: dict, file_name: str = BAG_FILE) -> str:
    """rosbag2's ``metadata.yaml`` (version 5, storage ``mcap``) for the bag's one file."""
    t = check_timestamps(log)
    t_ns = np.round(t * 1e9).astype(np.int64)
    start, dur = int(t_ns[0]), int(t_ns[-1] - t_ns[0])
    total = sum(counts.values())
    lines = ["rosbag2_bagfile_information:", "  version: 5", "  storage_identifier: mcap",
             f"  duration:\n    nanoseconds: {dur}", f"  starting_time:\n    nanoseconds_since_epoch: {start}",
             f"  message_count: {total}", "  topics_with_message_count:"]
    for topic, dt in TOPICS.items():
        lines += ["    - topic_metadata:", f"        name: {topic}", f"        type: {dt}",
                  "        serialization_format: cdr", '        offered_qos_profiles: ""',
                  f"      message_count: {counts[topic]}"]
    lines += ['  compression_format: ""', '  compression_mode: ""', "  relative_file_paths:", f"    - {file_name}",
              "  files:", f"    - path: {file_name}", "      starting_time:",
              f"        nanoseconds_since_epoch: {start}", "      duration:", f"        nanoseconds: {dur}",
              f"      message_count: {total}"]
    return "\n".join(lines) + "\n"


def write_bag(directory, log: dict, counts_per_wheel_rev: float, metadata: dict | None = None) -> dict:
    """Write the bag into the (new, empty) ``directory``; returns ``{topic: message count}``.
    Inside an :class:`mecanav.outputs.AtomicDir` the whole bag appears at once or not at all."""
    from pathlib import Path

    from .outputs import _write_bytes, write_text

    d = Path(directory)
    data, counts = mcap_bytes(log, counts_per_wheel_rev, metadata)
    d.mkdir(exist_ok=True)
    _write_bytes(d / BAG_FILE, data)
    write_text(d / "metadata.yaml", metadata_yaml(log, counts))
    return counts
