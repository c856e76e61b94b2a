"""A run as a WPILib data log (``.wpilog``) for AdvantageScope.

Written by this module from the published format (WPILib Data Log File Format 1.0: an 8-byte
header ``WPILOG`` + version 0x0100 + extra-header string, then records of a bit-field header
byte, entry id, payload size, timestamp in microseconds and the payload; entry 0 carries the
Start control records) and WPILib's packed-struct serialization for ``Pose2d`` (three
little-endian doubles: x m, y m, rotation rad; its schema and those of ``Translation2d`` and
``Rotation2d`` are logged as ``structschema`` entries under ``/.schema/``, as WPILib does).

=================================  ================  ==========================================
entry                              type              content
=================================  ================  ==========================================
``/mecanav/Pose/True``             struct:Pose2d     the plant's pose (field frame)
``/mecanav/Pose/Estimated``        struct:Pose2d     the odometry's estimate
``/mecanav/Pose/Reference``        struct:Pose2d     the position controller's reference
``/mecanav/Wheels/SetpointRadps``  double[]          wheel speed setpoints FL, FR, RL, RR (rad/s)
``/mecanav/Wheels/MeasuredRadps``  double[]          measured wheel speeds (rad/s)
``/mecanav/Wheels/SlipTrueMps``    double[]          the plant's contact slip per wheel (m/s)
``/mecanav/Wheels/SlipFlag``       boolean[]         the odometry's slip flag per wheel
``/mecanav/Wheels/EncoderCounts``  int64[]           cumulative encoder counts
``/mecanav/Gyro/RateRadps``        double            the yaw rate the odometry used (rad/s)
``/mecanav/Error/TrackingM``       double            true to reference distance (m)
``/mecanav/Error/OdometryM``       double            true to estimate distance (m)
=================================  ================  ==========================================

One record per entry per logged tick (the reference only where the controller had one), at the
run's simulated time. In AdvantageScope: a 2D Field tab takes the three poses; a Line Graph the
wheel arrays and errors; the slip flags show as discrete fields.
"""

from __future__ import annotations

import json
import math
import struct

import numpy as np

from . import analysis
from .ros2bag import check_columns, check_timestamps

MAGIC = b"WPILOG"
VERSION = 0x0100
CONTROL_START = 0

STRUCT_SCHEMAS = {  # WPILib's schemas of the geometry structs (packed, little-endian)
    "Translation2d": "double x;double y",
    "Rotation2d": "double value",
    "Pose2d": "Translation2d translation;Rotation2d rotation",
}

W = analysis.WHEELS
RPM_TO_RADPS = 2.0 * math.pi / 60.0

#: entry name -> (type, metadata unit, log columns)
ENTRIES = {
    "/mecanav/Pose/True": ("struct:Pose2d", "m, m, rad", ("x", "y", "theta")),
    "/mecanav/Pose/Estimated": ("struct:Pose2d", "m, m, rad", ("x_est", "y_est", "theta_est")),
    "/mecanav/Pose/Reference": ("struct:Pose2d", "m, m, rad", ("x_ref", "y_ref", "theta_ref")),
    "/mecanav/Wheels/SetpointRadps": ("double[]", "rad/s", tuple(f"rpm_set_{w}" for w in W)),
    "/mecanav/Wheels/MeasuredRadps": ("double[]", "rad/s", tuple(f"rpm_meas_{w}" for w in W)),
    "/mecanav/Wheels/SlipTrueMps": ("double[]", "m/s", tuple(f"slip_true_{w}" for w in W)),
    "/mecanav/Wheels/SlipFlag": ("boolean[]", "", tuple(f"slip_flag_{w}" for w in W)),
    "/mecanav/Wheels/EncoderCounts": ("int64[]", "counts", tuple(f"enc_{w}" for w in W)),
    "/mecanav/Gyro/RateRadps": ("double", "rad/s", ("gyro_rate",)),
    "/mecanav/Error/TrackingM": ("double", "m", ("x", "y", "x_ref", "y_ref")),
    "/mecanav/Error/OdometryM": ("double", "m", ("x", "y", "x_est", "y_est")),
}


def _uint_len(v: int) -> int:
    n = 1
    while v >> (8 * n):
        n += 1
    return n


def record(entry_id: int, timestamp_us: int, payload: bytes) -> bytes:
    """One record: the header-length byte (entry id, payload size and timestamp lengths - 1 in
    bits 0-1, 2-3, 4-6), then the three fields little-endian in their shortest form, then the
    payload."""
    if not 0 <= entry_id < 2**32 or not 0 <= timestamp_us < 2**64 or len(payload) >= 2**32:
        raise ValueError("record field out of range")
    li, ls, lt = _uint_len(entry_id), _uint_len(len(payload)), _uint_len(timestamp_us)
    head = bytes([(li - 1) | ((ls - 1) << 2) | ((lt - 1) << 4)])
    return (head + entry_id.to_bytes(li, "little") + len(payload).to_bytes(ls, "little")
            + timestamp_us.to_bytes(lt, "little") + payload)


def _lstr(s: str) -> bytes:
    b = s.encode("utf-8")
    return struct.pack("<I", len(b)) + b


def start_record(entry_id: int, name: str, type_: str, metadata: str, timestamp_us: int = 0) -> bytes:
    payload = bytes([CONTROL_START]) + struct.pack("<I", entry_id) + _lstr(name) + _lstr(type_) + _lstr(metadata)
    return record(0, timestamp_us, payload)


def header(extra: str = "") -> bytes:
    return MAGIC + struct.pack("<H", VERSION) + _lstr(extra)


def pose2d(x: float, y: float, theta: float) -> bytes:
    """WPILib's packed Pose2d: translation (x, y), rotation (radians)."""
    return struct.pack("<3d", x, y, theta)


def _payloads(name: str, type_: str, col: dict, i: int) -> bytes | None:
    cols = ENTRIES[name][2]
    if type_ == "struct:Pose2d":
        v = [float(col[c][i]) for c in cols]
        return pose2d(*v) if all(math.isfinite(a) for a in v) else None
    if name in col:  # derived per tick (the errors, by mecanav.analysis)
        d = float(col[name][i])
        return struct.pack("<d", d) if math.isfinite(d) else None
    if type_ == "double":
        return struct.pack("<d", float(col[cols[0]][i]))
    if type_ == "double[]":
        scale = RPM_TO_RADPS if cols[0].startswith("rpm_") else 1.0
        return struct.pack(f"<{len(cols)}d", *(float(col[c][i]) * scale for c in cols))
    if type_ == "boolean[]":
        return bytes(1 if int(col[c][i]) else 0 for c in cols)
    if type_ == "int64[]":
        return struct.pack(f"<{len(cols)}q", *(int(col[c][i]) for c in cols))
    raise AssertionError(type_)


def wpilog_bytes(log: dict, metadata: dict | None = None) -> tuple[bytes, dict]:
    """The ``.wpilog`` of a run in memory and ``{entry name: data record count}``."""
    from . import __version__

    t = check_timestamps(log)
    check_columns(log, {name: ("t", *e[2]) for name, e in ENTRIES.items()}, "WPILib log entry")
    col = {k: np.asarray(v) for k, v in log.items()}
    col["/mecanav/Error/TrackingM"] = analysis.tracking_error_m(log)
    col["/mecanav/Error/OdometryM"] = analysis.odometry_error_m(log)
    t_us = np.round(t * 1e6).astype(np.int64)
    out = bytearray(header(json.dumps({"writer": f"mecanav {__version__}", **{str(k): str(v) for k, v in
                                                                             (metadata or {}).items()}})))
    ids: dict[str, int] = {}
    next_id = 1
    for sname, schema in STRUCT_SCHEMAS.items():  # the schemas first, at time 0
        out += start_record(next_id, f"/.schema/struct:{sname}", "structschema", "")
        out += record(next_id, 0, schema.encode())
        next_id += 1
    for name, (type_, unit, _) in ENTRIES.items():
        ids[name] = next_id
        out += start_record(next_id, name, type_, json.dumps({"source": "mecanav", "unit": unit}))
        next_id += 1
    counts = {name: 0 for name in ENTRIES}
    for i in range(t.size):
        ts = int(t_us[i])
        for name, (type_, _, _) in ENTRIES.items():
            p = _payloads(name, type_, col, i)
            if p is not None:
                out += record(ids[name], ts, p)
                counts[name] += 1
    return bytes(out), counts


def write_wpilog(path, log: dict, metadata: dict | None = None) -> dict:
    """Write the log to ``path`` (inside an :class:`mecanav.outputs.AtomicDir`); entry counts."""
    from pathlib import Path

    from .outputs import _write_bytes

    data, counts = wpilog_bytes(log, metadata)
    _write_bytes(Path(path), data)
    return counts
