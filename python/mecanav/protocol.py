"""Wire protocol (docs/protocol.md): encode and stream-decode frames through ``core/src/protocol.c``.

A message is a :class:`Message` with a type name, a sequence number and a dict of fields; the
field names and shapes follow ``mecanav/protocol.h``. Poses are ``(x_m, y_m, theta_rad)``.

Example
-------
>>> from mecanav.protocol import Message, Decoder, encode
>>> frame = encode(Message("slave_setpoint", 7, {"w_radps": (1.0, -2.5), "flags": 1}))
>>> frame[-1]
0
>>> dec = Decoder()
>>> [m.fields["w_radps"] for m in dec.feed(frame)]
[(1.0, -2.5)]
"""

from __future__ import annotations

from dataclasses import dataclass, field

from . import _native
from .errors import InputError, check_status, finite

ffi = _native.ffi
lib = _native.lib

FLT_MAX = 3.4028234663852886e38
MAX_ENCODED = int(lib.MN_PROTO_MAX_ENCODED)
MAX_WAYPOINTS = int(lib.MN_PROTO_MAX_WAYPOINTS)

# type name -> (type code, union member, {field: kind}); kinds: real, realN, u8, u16, u32, i16_2, i32_2,
# pose, chassis, poses (1..16 poses, stored with a count)
SCHEMA: dict[str, tuple[int, str, dict[str, str]]] = {
    "slave_setpoint": (lib.MN_MSG_SLAVE_SETPOINT, "setpoint", {"w_radps": "real2", "flags": "u8"}),
    # the fixed-point twin (added to version 1): wheel speeds in 2^-8 rad/s, +-128 rad/s
    "slave_setpoint_q": (lib.MN_MSG_SLAVE_SETPOINT_Q, "setpoint_q", {"w_q8radps": "i16_2", "flags": "u8"}),
    "slave_status": (lib.MN_MSG_SLAVE_STATUS, "status", {
        "counts": "i32_2", "speed_radps": "real2", "command": "real2", "faults": "u8", "ack_seq": "u8"}),
    "set_goal": (lib.MN_MSG_HOST_SET_GOAL, "set_goal", {"goal": "pose"}),
    "set_waypoints": (lib.MN_MSG_HOST_SET_WAYPOINTS, "waypoints", {"wp": "poses"}),
    "start": (lib.MN_MSG_HOST_START, "start", {"odom_mode": "u8"}),
    "stop": (lib.MN_MSG_HOST_STOP, "", {}),
    "set_telemetry": (lib.MN_MSG_HOST_SET_TELEMETRY, "telemetry_cfg", {"period_ms": "u16"}),
    "set_limits": (lib.MN_MSG_HOST_SET_LIMITS, "limits", {"vmax_mps": "real", "amax_mps2": "real",
                                                          "omega_max_radps": "real", "alpha_max_radps2": "real"}),
    "ack": (lib.MN_MSG_MASTER_ACK, "ack", {"acked_seq": "u8", "acked_type": "u8", "status": "u8"}),
    "telemetry": (lib.MN_MSG_MASTER_TELEMETRY, "telemetry", {
        "t_ms": "u32", "pose": "pose", "chassis": "chassis", "wheel_set_radps": "real4",
        "wheel_meas_radps": "real4", "gyro_radps": "real", "slip_mask": "u8", "posctl_mode": "u8",
        "target_index": "u8", "flags": "u8"}),
    "reference": (lib.MN_MSG_MASTER_REFERENCE, "reference", {"t_ms": "u32", "ref": "pose"}),
    # added to version 1: gyro frame counts and rate, why START is refused (START_BLOCK_NAMES),
    # slave link losses
    "health": (lib.MN_MSG_MASTER_HEALTH, "health", {
        "t_ms": "u32", "gyro_ok": "u16", "gyro_bad": "u16", "gyro_bad_permille": "u16", "start_block": "u8",
        "last_refusal": "u8", "slave_missed": "u16_2", "slave_rejects": "u16_2",
        "frozen_mask": "u8"}),
}
# MASTER_HEALTH start_block / last_refusal (mn_start_block_t)
START_BLOCK_NAMES = {
    lib.MN_START_OK: "ok", lib.MN_START_NO_SLAVES: "no-slaves", lib.MN_START_NO_PATH: "no-path",
    lib.MN_START_GYRO_CAL: "gyro-calibrating", lib.MN_START_GYRO_BAD_RATE: "gyro-bad-frame-rate",
    lib.MN_START_GYRO_DEAD: "gyro-dead",
}
TYPE_NAMES = {code: name for name, (code, _, _) in SCHEMA.items()}
RESULT_NAMES = {
    lib.MN_PROTO_MSG: "msg", lib.MN_PROTO_ERR_COBS: "cobs", lib.MN_PROTO_ERR_OVERFLOW: "overflow",
    lib.MN_PROTO_ERR_SHORT: "short", lib.MN_PROTO_ERR_CRC: "crc", lib.MN_PROTO_ERR_VERSION: "version",
    lib.MN_PROTO_ERR_TYPE: "type", lib.MN_PROTO_ERR_LENGTH: "length", lib.MN_PROTO_ERR_VALUE: "value",
}
_INT_RANGES = {"u8": (0, 0xFF), "u16": (0, 0xFFFF), "u32": (0, 0xFFFFFFFF), "i16": (-(2**15), 2**15 - 1),
               "i32": (-(2**31), 2**31 - 1)}
_INT_PAIRS = {"i16_2": "i16", "i32_2": "i32", "u16_2": "u16"}  # two integers of that kind


@dataclass
class Message:
    type: str
    seq: int = 0
    fields: dict = field(default_factory=dict)


def _real(name: str, v) -> float:
    x = finite(name, v, "a finite number within float32 range")
    if abs(x) > FLT_MAX:
        raise InputError(name, v, "a finite number within float32 range")
    return x


def _int(name: str, v, kind: str) -> int:
    lo, hi = _INT_RANGES[kind]
    if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
        raise InputError(name, v, f"an integer {lo}..{hi}")
    return v


def _reals(name: str, v, n: int) -> list[float]:
    try:
        vals = list(v)
    except TypeError:
        raise InputError(name, v, f"{n} finite numbers") from None
    if len(vals) != n:
        raise InputError(name, v, f"{n} finite numbers")
    return [_real(f"{name}[{i}]", x) for i, x in enumerate(vals)]


def _to_c(msg: Message):
    if msg.type not in SCHEMA:
        raise InputError("type", msg.type, "one of " + ", ".join(SCHEMA))
    code, member, schema = SCHEMA[msg.type]
    m = ffi.new("mn_proto_msg_t *")
    m.type = code
    m.seq = _int("seq", msg.seq, "u8")
    unknown = set(msg.fields) - set(schema)
    if unknown:
        raise InputError("fields", sorted(unknown), f"fields of {msg.type}: {', '.join(schema) or 'none'}")
    u = getattr(m.u, member) if member else None
    for name, kind in schema.items():
        if name not in msg.fields:
            raise InputError(name, None, f"a value (required by {msg.type})")
        v = msg.fields[name]
        if kind in _INT_RANGES:
            setattr(u, name, _int(name, v, kind))
        elif kind in _INT_PAIRS:
            try:
                vals = list(v)
            except TypeError:
                raise InputError(name, v, "2 integers") from None
            if len(vals) != 2:
                raise InputError(name, v, "2 integers")
            getattr(u, name)[0:2] = [_int(f"{name}[{i}]", x, _INT_PAIRS[kind]) for i, x in enumerate(vals)]
        elif kind == "real":
            setattr(u, name, _real(name, v))
        elif kind.startswith("real"):
            n = int(kind[4:])
            getattr(u, name)[0:n] = _reals(name, v, n)
        elif kind == "pose":
            p = getattr(u, name)
            p.x_m, p.y_m, p.theta_rad = _reals(name, v, 3)
        elif kind == "chassis":
            c = getattr(u, name)
            c.vx_mps, c.vy_mps, c.omega_radps = _reals(name, v, 3)
        elif kind == "poses":
            try:
                wps = list(v)
            except TypeError:
                raise InputError(name, v, f"1..{MAX_WAYPOINTS} poses") from None
            if not 1 <= len(wps) <= MAX_WAYPOINTS:
                raise InputError(name, v, f"1..{MAX_WAYPOINTS} poses")
            u.count = len(wps)
            for i, w in enumerate(wps):
                p = u.wp[i]
                p.x_m, p.y_m, p.theta_rad = _reals(f"{name}[{i}]", w, 3)
    return m


def _from_c(m) -> Message:
    name = TYPE_NAMES[int(m.type)]
    _, member, schema = SCHEMA[name]
    u = getattr(m.u, member) if member else None
    out: dict = {}
    for fname, kind in schema.items():
        if kind in _INT_RANGES:
            out[fname] = int(getattr(u, fname))
        elif kind in _INT_PAIRS:
            out[fname] = tuple(int(x) for x in getattr(u, fname))
        elif kind == "real":
            out[fname] = float(getattr(u, fname))
        elif kind.startswith("real"):
            out[fname] = tuple(float(x) for x in getattr(u, fname))
        elif kind == "pose":
            p = getattr(u, fname)
            out[fname] = (float(p.x_m), float(p.y_m), float(p.theta_rad))
        elif kind == "chassis":
            c = getattr(u, fname)
            out[fname] = (float(c.vx_mps), float(c.vy_mps), float(c.omega_radps))
        elif kind == "poses":
            out[fname] = [(float(u.wp[i].x_m), float(u.wp[i].y_m), float(u.wp[i].theta_rad))
                          for i in range(int(u.count))]
    return Message(name, int(m.seq), out)


def encode(msg: Message) -> bytes:
    """One COBS frame with CRC and trailing 0x00 delimiter."""
    m = _to_c(msg)
    buf = ffi.new("uint8_t[]", MAX_ENCODED)
    n = ffi.new("size_t *")
    check_status(lib.mn_proto_encode(m, buf, MAX_ENCODED, n), "mn_proto_encode",
                 {"fields": "finite float32 reals, 1..16 waypoints"})
    return bytes(ffi.buffer(buf, n[0]))


def crc16(data: bytes, crc: int = 0xFFFF) -> int:
    """CRC-16/CCITT-FALSE (the frame checksum)."""
    b = bytes(data)
    return int(lib.mn_crc16_ccitt(crc, ffi.from_buffer(b), len(b))) if b else crc


class Decoder:
    """Streaming decoder (``mn_proto_decoder_t``): feed bytes, get the messages they complete."""

    def __init__(self):
        self._c = ffi.new("mn_proto_decoder_t *")
        lib.mn_proto_decoder_init(self._c)
        self.rejections: list[str] = []  # reason of every rejected frame, in order

    def feed(self, data: bytes) -> list[Message]:
        b = bytes(data)
        msgs: list[Message] = []
        if not b:
            return msgs
        src = ffi.from_buffer(b)
        used = ffi.new("size_t *")
        m = ffi.new("mn_proto_msg_t *")
        pos = 0
        while pos < len(b):
            r = lib.mn_proto_decoder_feed(self._c, src + pos, len(b) - pos, used, m)
            pos += used[0]
            if r == lib.MN_PROTO_MSG:
                msgs.append(_from_c(m))
            elif r != lib.MN_PROTO_NEED_MORE:
                self.rejections.append(RESULT_NAMES.get(int(r), str(int(r))))
        return msgs

    @property
    def counts(self) -> dict[str, int]:
        """Completed frames per outcome ("msg", "crc", ...)."""
        return {name: int(self._c.counts[code]) for code, name in RESULT_NAMES.items()}

    @property
    def seq_lost(self) -> int:
        return int(self._c.seq_lost)
