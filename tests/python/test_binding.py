"""The binding is generated from the public headers: constants and functions come through."""

from mecanav import _native


def test_status_codes_match_header():
    lib = _native.lib
    assert lib.MN_OK == 0
    assert _native.ffi.string(lib.mn_status_str(lib.MN_ERR_RANGE)) == b"input out of range"


def test_wheel_order_is_wpilib_order():
    lib = _native.lib
    assert (lib.MN_WHEEL_FL, lib.MN_WHEEL_FR, lib.MN_WHEEL_RL, lib.MN_WHEEL_RR) == (0, 1, 2, 3)
