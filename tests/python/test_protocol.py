"""Wire protocol through the binding: hand-built frames, hypothesis round trips of random
messages, and random corruption that must never be accepted as a different message."""

import struct

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mecanav.errors import InputError
from mecanav.protocol import SCHEMA, Decoder, Message, crc16, encode, ffi, lib


def cobs(raw: bytes) -> bytes:
    """Reference COBS written from the published algorithm (not the core's)."""
    out, block = bytearray(), bytearray()
    for b in raw:
        if b == 0:
            out += bytes([len(block) + 1]) + block
            block = bytearray()
        else:
            block.append(b)
            if len(block) == 254:
                out += b"\xff" + block
                block = bytearray()
    out += bytes([len(block) + 1]) + block
    return bytes(out)


def test_crc_check_value():
    assert crc16(b"123456789") == 0x29B1


def test_frame_matches_diagram():
    body = bytes([1, 0x10, 42, 12]) + struct.pack("<3f", 2.5, -1.0, 0.25)
    raw = body + crc16(body).to_bytes(2, "big")
    expect = cobs(raw) + b"\x00"
    got = encode(Message("set_goal", 42, {"goal": (2.5, -1.0, 0.25)}))
    assert got == expect
    (m,) = Decoder().feed(expect)
    assert m.type == "set_goal" and m.seq == 42 and m.fields["goal"] == (2.5, -1.0, 0.25)


def test_setpoint_q_frame_matches_diagram():
    # type 0x03, len 5: w_q8radps[2] int16 LE (2^-8 rad/s), flags u8 (docs/protocol.md)
    for seq, w, flags in [(9, (256, -640), 1), (0, (-32768, 32767), 0), (255, (0, 0), 7), (3, (0x00FF, -256), 5)]:
        body = bytes([1, 0x03, seq, 5]) + struct.pack("<2hB", *w, flags)
        raw = body + crc16(body).to_bytes(2, "big")
        expect = cobs(raw) + b"\x00"
        msg = Message("slave_setpoint_q", seq, {"w_q8radps": w, "flags": flags})
        assert encode(msg) == expect
        # the master's fast path (mn_proto_encode_setpoint_q) writes the same bytes
        sp = ffi.new("mn_msg_slave_setpoint_q_t *")
        sp.w_q8radps[0:2] = list(w)
        sp.flags = flags
        buf = ffi.new("uint8_t[]", int(lib.MN_PROTO_SETPOINT_Q_ENCODED))
        n = ffi.new("size_t *")
        assert lib.mn_proto_encode_setpoint_q(sp, seq, buf, len(buf), n) == lib.MN_OK
        assert bytes(ffi.buffer(buf, n[0])) == expect
        (m,) = Decoder().feed(expect)
        assert m.type == "slave_setpoint_q" and m.seq == seq
        assert m.fields == {"w_q8radps": w, "flags": flags}


f32 = st.floats(width=32, allow_nan=False, allow_infinity=False)
pose = st.tuples(f32, f32, f32)
KINDS = {
    "u8": st.integers(0, 255), "u16": st.integers(0, 0xFFFF), "u32": st.integers(0, 0xFFFFFFFF),
    "i32_2": st.tuples(st.integers(-(2**31), 2**31 - 1), st.integers(-(2**31), 2**31 - 1)),
    "i16_2": st.tuples(st.integers(-(2**15), 2**15 - 1), st.integers(-(2**15), 2**15 - 1)),
    "u16_2": st.tuples(st.integers(0, 0xFFFF), st.integers(0, 0xFFFF)),
    "real": f32, "real2": st.tuples(f32, f32), "real4": st.tuples(f32, f32, f32, f32),
    "pose": pose, "chassis": pose, "poses": st.lists(pose, min_size=1, max_size=16),
}


@st.composite
def messages(draw):
    name = draw(st.sampled_from(sorted(SCHEMA)))
    fields = {f: draw(KINDS[k]) for f, k in SCHEMA[name][2].items()}
    return Message(name, draw(st.integers(0, 255)), fields)


def _norm(m: Message):
    # -0.0 == 0.0 compares equal in Python; compare bit patterns through struct instead
    def n(v):
        if isinstance(v, float):
            return struct.pack("<f", v)
        if isinstance(v, (list, tuple)):
            return tuple(n(x) for x in v)
        return v
    return (m.type, m.seq, {k: n(v) for k, v in m.fields.items()})


@settings(max_examples=300, deadline=None)
@given(st.lists(messages(), min_size=1, max_size=5))
def test_random_messages_round_trip(msgs):
    stream = b"".join(encode(m) for m in msgs)
    dec = Decoder()
    # split the stream at an arbitrary point: the decoder is byte-at-a-time
    half = len(stream) // 3
    got = dec.feed(stream[:half]) + dec.feed(stream[half:])
    assert [_norm(g) for g in got] == [_norm(m) for m in msgs]
    assert dec.counts["msg"] == len(msgs) and not dec.rejections


# derandomize: the corruption property holds with probability ~1 - 2^-16 per frame for multi-byte
# damage; a fixed example set keeps the test deterministic (no flaky CI).
@settings(max_examples=400, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(messages(), st.data())
def test_corruption_never_accepted_as_different(msg, data):
    frame = bytearray(encode(msg))
    k = data.draw(st.integers(1, 3))
    positions = data.draw(st.lists(st.integers(0, len(frame) - 1), min_size=k, max_size=k, unique=True))
    for p in positions:
        frame[p] = data.draw(st.integers(0, 255).filter(lambda v, o=frame[p]: v != o))
    got = Decoder().feed(bytes(frame) + b"\x00")
    for g in got:
        assert _norm(g) == _norm(msg)


def test_rejections_are_counted():
    dec = Decoder()
    good = encode(Message("stop", 1, {}))
    bad = bytearray(good)
    bad[2] ^= 0x40
    assert dec.feed(bytes(bad)) == []
    assert dec.feed(b"\x05\x01\x02\x00") == []  # truncated block
    assert len(dec.feed(encode(Message("stop", 3, {})))) == 1
    assert dec.rejections == ["crc", "cobs"]
    assert dec.counts["crc"] == 1 and dec.counts["cobs"] == 1 and dec.counts["msg"] == 1
    assert dec.seq_lost == 0  # the first accepted frame sets the reference


@pytest.mark.parametrize("msg,name", [
    (Message("nope", 0, {}), "type"),
    (Message("stop", 256, {}), "seq"),
    (Message("slave_setpoint", 0, {"w_radps": (1.0, float("nan")), "flags": 0}), "w_radps[1]"),
    (Message("slave_setpoint", 0, {"w_radps": (1.0, 2.0), "flags": 300}), "flags"),
    (Message("slave_setpoint_q", 0, {"w_q8radps": (0, 32768), "flags": 1}), "w_q8radps[1]"),
    (Message("slave_setpoint_q", 0, {"w_q8radps": (-32769, 0), "flags": 1}), "w_q8radps[0]"),
    (Message("slave_setpoint_q", 0, {"w_q8radps": (1.5, 0), "flags": 1}), "w_q8radps[0]"),
    (Message("slave_setpoint_q", 0, {"w_q8radps": (1,), "flags": 1}), "w_q8radps"),
    (Message("slave_setpoint_q", 0, {"w_q8radps": (1, 2), "flags": 256}), "flags"),
    (Message("set_waypoints", 0, {"wp": []}), "wp"),
    (Message("set_waypoints", 0, {"wp": [(0, 0, 0)] * 17}), "wp"),
    (Message("set_goal", 0, {"goal": (1e39, 0, 0)}), "goal[0]"),
    (Message("set_goal", 0, {}), "goal"),
])
def test_encode_bad_input_names_field(msg, name):
    with pytest.raises(InputError) as e:
        encode(msg)
    assert e.value.name == name


def test_setpoint_q_range_error_states_the_range():
    with pytest.raises(InputError) as e:
        encode(Message("slave_setpoint_q", 0, {"w_q8radps": (40000, 0), "flags": 1}))
    assert "w_q8radps[0]" in str(e.value) and "-32768..32767" in str(e.value)
