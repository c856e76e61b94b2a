"""A run as an MCAP file that Foxglove opens: JSON messages on channels with Foxglove schema names.

Channels (message encoding ``json``, schema encoding ``jsonschema``; log time = simulated time):

========================  =========================  ==============================================
topic                     schema                     content
========================  =========================  ==============================================
``/tf``                   foxglove.FrameTransform    ``field`` -> ``base_link`` (the true pose)
``/pose/true``            foxglove.PoseInFrame       true pose (plant), frame ``field``
``/pose/estimated``       foxglove.PoseInFrame       odometry estimate
``/pose/reference``       foxglove.PoseInFrame       reference pose of the position controller
``/scene``                foxglove.SceneUpdate       reference route (line) and the robot's footprint
``/wheels``               mecanav.WheelState         per wheel: rpm setpoint/measured, slip, flags
``/errors``               mecanav.Errors             tracking and odometry error, gyro rate
``/odom/fused``           nav_msgs/Odometry          fused estimate with pose and twist covariance
========================  =========================  ==============================================

``/odom/fused`` has ROS's ``nav_msgs/Odometry`` shape (header, child_frame_id, pose and twist each
with a row-major 6 x 6 ``covariance`` over x, y, z, rotation about x, y, z; the planar filter
fills x, y, yaw and vx, vy, yaw rate, and puts 1e6 on the diagonal of the three axes it does not
estimate, the ROS convention for "unknown"). It is written when the log has the fused columns.

In Foxglove: a 3D panel (fixed frame ``field``) shows the route, the robot and the three poses;
a Plot panel takes e.g. ``/wheels.rpm_meas[0]`` or ``/errors.tracking_error_m``. The two
``mecanav.*`` schemas are this project's own; the ``foxglove.*`` ones follow Foxglove's published
message schemas (field names and nesting; JSON times are ``{sec, nsec}`` objects).
"""

from __future__ import annotations

import io
import json
import math

import numpy as np

from . import analysis
from .result import POSE_COV_COLUMNS, TWIST_COV_COLUMNS

FIELD_FRAME = "field"
ROBOT_FRAME = "base_link"

_TIME = {"type": "object", "properties": {"sec": {"type": "integer", "minimum": 0},
                                          "nsec": {"type": "integer", "minimum": 0}}}
_VEC3 = {"type": "object", "properties": {a: {"type": "number"} for a in "xyz"}}
_QUAT = {"type": "object", "properties": {a: {"type": "number"} for a in "xyzw"}}
_POSE = {"type": "object", "properties": {"position": _VEC3, "orientation": _QUAT}}
_COV36 = {"type": "array", "items": {"type": "number"}, "minItems": 36, "maxItems": 36}
_COLOR = {"type": "object", "properties": {a: {"type": "number"} for a in "rgba"}}

SCHEMAS = {
    "nav_msgs/Odometry": {
        "title": "nav_msgs/Odometry", "type": "object",
        "properties": {
            "header": {"type": "object", "properties": {"stamp": _TIME, "frame_id": {"type": "string"}}},
            "child_frame_id": {"type": "string"},
            "pose": {"type": "object", "properties": {"pose": _POSE, "covariance": _COV36}},
            "twist": {"type": "object", "properties": {
                "twist": {"type": "object", "properties": {"linear": _VEC3, "angular": _VEC3}},
                "covariance": _COV36}},
        },
    },
    "foxglove.FrameTransform": {
        "title": "foxglove.FrameTransform", "type": "object",
        "properties": {"timestamp": _TIME, "parent_frame_id": {"type": "string"},
                       "child_frame_id": {"type": "string"}, "translation": _VEC3, "rotation": _QUAT},
    },
    "foxglove.PoseInFrame": {
        "title": "foxglove.PoseInFrame", "type": "object",
        "properties": {"timestamp": _TIME, "frame_id": {"type": "string"}, "pose": _POSE},
    },
    "foxglove.SceneUpdate": {
        "title": "foxglove.SceneUpdate", "type": "object",
        "properties": {
            "deletions": {"type": "array", "items": {"type": "object"}},
            "entities": {"type": "array", "items": {
                "type": "object",
                "properties": {
                    "timestamp": _TIME, "frame_id": {"type": "string"}, "id": {"type": "string"},
                    "lifetime": _TIME, "frame_locked": {"type": "boolean"},
                    "metadata": {"type": "array", "items": {"type": "object"}},
                    "cubes": {"type": "array", "items": {"type": "object", "properties": {
                        "pose": _POSE, "size": _VEC3, "color": _COLOR}}},
                    "lines": {"type": "array", "items": {"type": "object", "properties": {
                        "type": {"type": "integer", "description": "0 LINE_STRIP, 1 LINE_LOOP, 2 LINE_LIST"},
                        "pose": _POSE, "thickness": {"type": "number"},
                        "scale_invariant": {"type": "boolean"},
                        "points": {"type": "array", "items": _VEC3}, "color": _COLOR,
                        "colors": {"type": "array", "items": _COLOR},
                        "indices": {"type": "array", "items": {"type": "integer"}}}}},
                },
            }},
        },
    },
    "mecanav.WheelState": {
        "title": "mecanav.WheelState", "type": "object",
        "description": "Per-wheel state, arrays in wheel order FL, FR, RL, RR.",
        "properties": {
            "timestamp": _TIME,
            "rpm_set": {"type": "array", "items": {"type": "number"}},
            "rpm_meas": {"type": "array", "items": {"type": "number"}},
            "slip_true_mps": {"type": "array", "items": {"type": "number"}},
            "slip_flag": {"type": "array", "items": {"type": "integer"}},
            "enc_counts": {"type": "array", "items": {"type": "integer"}},
        },
    },
    "mecanav.Errors": {
        "title": "mecanav.Errors", "type": "object",
        "properties": {"timestamp": _TIME, "tracking_error_m": {"type": "number"},
                       "odometry_error_m": {"type": "number"}, "gyro_rate_radps": {"type": "number"}},
    },
}

TOPICS = {
    "/tf": "foxglove.FrameTransform",
    "/pose/true": "foxglove.PoseInFrame",
    "/pose/estimated": "foxglove.PoseInFrame",
    "/pose/reference": "foxglove.PoseInFrame",
    "/scene": "foxglove.SceneUpdate",
    "/wheels": "mecanav.WheelState",
    "/errors": "mecanav.Errors",
    "/odom/fused": "nav_msgs/Odometry",
}

#: 6 x 6 index (row-major, over x y z rx ry rz) of each planar covariance entry, from the log's
#: upper triangles (x, y, theta) and (vx, vy, omega)
_COV6_AXES = (0, 1, 5)
#: variance put on the axes the planar filter does not estimate (z, roll, pitch)
UNKNOWN_VARIANCE = 1e6


def covariance6(upper3) -> list[float]:
    """Row-major 6 x 6 covariance (x y z rx ry rz) from a planar upper triangle
    (xx, xy, xt, yy, yt, tt): the ROS layout of ``nav_msgs/Odometry`` covariances."""
    a = [float(v) for v in upper3]
    m3 = [[a[0], a[1], a[2]], [a[1], a[3], a[4]], [a[2], a[4], a[5]]]
    out = [0.0] * 36
    for k in (2, 3, 4):
        out[6 * k + k] = UNKNOWN_VARIANCE
    for i, r in enumerate(_COV6_AXES):
        for j, c in enumerate(_COV6_AXES):
            out[6 * r + c] = m3[i][j]
    return out


def _time(t_ns: int) -> dict:
    return {"sec": int(t_ns // 1_000_000_000), "nsec": int(t_ns % 1_000_000_000)}


def _quat_z(theta: float) -> dict:
    return {"x": 0.0, "y": 0.0, "z": math.sin(theta / 2.0), "w": math.cos(theta / 2.0)}


def _pose(x: float, y: float, theta: float) -> dict:
    return {"position": {"x": float(x), "y": float(y), "z": 0.0}, "orientation": _quat_z(float(theta))}


def _scene(t_ns: int, log: dict, footprint_m=(0.6, 0.55, 0.12)) -> dict:
    rx = np.asarray(log["x_ref"], dtype=float)
    ry = np.asarray(log["y_ref"], dtype=float)
    step = max(1, rx.size // 2000)
    pts = [{"x": float(a), "y": float(b), "z": 0.0} for a, b in zip(rx[::step], ry[::step])]
    if rx.size:
        pts.append({"x": float(rx[-1]), "y": float(ry[-1]), "z": 0.0})
    ident = _pose(0.0, 0.0, 0.0)
    return {
        "deletions": [],
        "entities": [
            {"timestamp": _time(t_ns), "frame_id": FIELD_FRAME, "id": "route",
             "lifetime": _time(0), "frame_locked": False, "metadata": [],
             "lines": [{"type": 0, "pose": ident, "thickness": 0.01, "scale_invariant": False,
                        "points": pts, "color": {"r": 0.1, "g": 0.1, "b": 0.1, "a": 1.0},
                        "colors": [], "indices": []}], "cubes": []},
            {"timestamp": _time(t_ns), "frame_id": ROBOT_FRAME, "id": "robot",
             "lifetime": _time(0), "frame_locked": True, "metadata": [], "lines": [],
             "cubes": [{"pose": {"position": {"x": 0.0, "y": 0.0, "z": footprint_m[2] / 2},
                                 "orientation": _quat_z(0.0)},
                        "size": {"x": footprint_m[0], "y": footprint_m[1], "z": footprint_m[2]},
                        "color": {"r": 0.2, "g": 0.4, "b": 0.9, "a": 0.6}}]},
        ],
    }


def messages(log: dict):
    """Yield ``(topic, log_time_ns, message_dict)`` for a run's log, in time order."""
    t = np.asarray(log["t"], dtype=float)
    if t.size == 0:
        return
    t_ns = np.round(t * 1e9).astype(np.int64)
    W = analysis.WHEELS
    track = analysis.tracking_error_m(log)
    odom = analysis.odometry_error_m(log)
    col = {k: np.asarray(v) for k, v in log.items()}
    fused = all(k in col for k in ("x_fused", "vx_fused", *POSE_COV_COLUMNS, *TWIST_COV_COLUMNS))
    yield "/scene", int(t_ns[0]), _scene(int(t_ns[0]), log)
    for i in range(t.size):
        ts = _time(int(t_ns[i]))
        ln = int(t_ns[i])
        x, y, th = float(col["x"][i]), float(col["y"][i]), float(col["theta"][i])
        yield "/tf", ln, {"timestamp": ts, "parent_frame_id": FIELD_FRAME, "child_frame_id": ROBOT_FRAME,
                          "translation": {"x": x, "y": y, "z": 0.0}, "rotation": _quat_z(th)}
        yield "/pose/true", ln, {"timestamp": ts, "frame_id": FIELD_FRAME, "pose": _pose(x, y, th)}
        yield "/pose/estimated", ln, {"timestamp": ts, "frame_id": FIELD_FRAME,
                                      "pose": _pose(col["x_est"][i], col["y_est"][i], col["theta_est"][i])}
        yield "/pose/reference", ln, {"timestamp": ts, "frame_id": FIELD_FRAME,
                                      "pose": _pose(col["x_ref"][i], col["y_ref"][i], col["theta_ref"][i])}
        yield "/wheels", ln, {
            "timestamp": ts,
            "rpm_set": [float(col[f"rpm_set_{w}"][i]) for w in W],
            "rpm_meas": [float(col[f"rpm_meas_{w}"][i]) for w in W],
            "slip_true_mps": [float(col[f"slip_true_{w}"][i]) for w in W],
            "slip_flag": [int(col[f"slip_flag_{w}"][i]) for w in W],
            "enc_counts": [int(col[f"enc_{w}"][i]) for w in W],
        }
        yield "/errors", ln, {"timestamp": ts, "tracking_error_m": float(track[i]),
                              "odometry_error_m": float(odom[i]),
                              "gyro_rate_radps": float(col["gyro_rate"][i])}
        if fused:
            yield "/odom/fused", ln, {
                "header": {"stamp": ts, "frame_id": FIELD_FRAME},
                "child_frame_id": ROBOT_FRAME,
                "pose": {"pose": _pose(col["x_fused"][i], col["y_fused"][i], col["theta_fused"][i]),
                         "covariance": covariance6([col[k][i] for k in POSE_COV_COLUMNS])},
                "twist": {"twist": {"linear": {"x": float(col["vx_fused"][i]), "y": float(col["vy_fused"][i]), "z": 0.0},
                                    "angular": {"x": 0.0, "y": 0.0, "z": float(col["omega_fused"][i])}},
                          "covariance": covariance6([col[k][i] for k in TWIST_COV_COLUMNS])},
            }


def mcap_bytes(log: dict, metadata: dict | None = None) -> bytes:
    """The MCAP file of a run, in memory (the caller writes it atomically)."""
    from mcap.writer import CompressionType, Writer

    from . import __version__

    buf = io.BytesIO()
    w = Writer(buf, compression=CompressionType.ZSTD if _has_zstd() else CompressionType.NONE)
    w.start(profile="", library=f"mecanav {__version__}")
    schema_ids = {name: w.register_schema(name=name, encoding="jsonschema",
                                          data=json.dumps(s).encode()) for name, s in SCHEMAS.items()}
    chan = {topic: w.register_channel(topic=topic, message_encoding="json",
                                      schema_id=schema_ids[schema]) for topic, schema in TOPICS.items()
            if topic != "/odom/fused" or "x_fused" in log}
    seq = {topic: 0 for topic in TOPICS}
    for topic, t_ns, msg in messages(log):
        w.add_message(channel_id=chan[topic], log_time=t_ns, publish_time=t_ns, sequence=seq[topic],
                      data=json.dumps(msg, separators=(",", ":")).encode())
        seq[topic] += 1
    if metadata:
        w.add_metadata("mecanav.run", {str(k): str(v) for k, v in metadata.items()})
    w.finish()
    return buf.getvalue()


def _has_zstd() -> bool:
    try:
        import zstandard  # noqa: F401
    except ImportError:
        return False
    return True
