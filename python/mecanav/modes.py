"""The odometry mode names, in one table, and the odometry mode each SIL controller mode runs.

Odometry modes (``mn_odom_mode_t`` in ``core/include/mecanav/odometry.h``): ``wheels``,
``lsq-gyro`` (WPILib's method), ``paper-triplet`` (the paper's rule), ``slip-id`` (mecanav's
wheel-naming identifier). The closed-loop controller modes of the SIL and the PIL choose one of
them for the master, as ``sil/src/sil.c`` maps them (a test reads the map back from the SIL).

The enumerators' values come from the compiled core (:mod:`mecanav._native`), looked up when
asked for, so importing this module needs no build.
"""

from __future__ import annotations

#: odometry mode name -> mn_odom_mode_t enumerator, in the enum's order
ODOM_MODE_ENUMS = {
    "wheels": "MN_ODOM_WHEELS",
    "lsq-gyro": "MN_ODOM_LSQ_GYRO",
    "paper-triplet": "MN_ODOM_PAPER_TRIPLET",
    "slip-id": "MN_ODOM_SLIP_ID",
}
ODOM_MODE_NAMES = tuple(ODOM_MODE_ENUMS)

#: closed-loop controller mode (SIL, PIL) -> the odometry mode its master runs
CONTROLLER_ODOM_MODE = {
    "nested": "lsq-gyro",
    "nested-slip-paper": "paper-triplet",
    "nested-slip": "slip-id",
}


def _lib(lib=None):
    if lib is None:
        from ._native import lib
    return lib


def odom_mode_values(lib=None) -> dict[str, int]:
    """``{odometry mode name: mn_odom_mode_t value}``."""
    lib = _lib(lib)
    return {name: int(getattr(lib, enum)) for name, enum in ODOM_MODE_ENUMS.items()}


def controller_odom_values(lib=None) -> dict[str, int]:
    """``{controller mode: mn_odom_mode_t value of the odometry it runs}``."""
    values = odom_mode_values(lib)
    return {ctl: values[odo] for ctl, odo in CONTROLLER_ODOM_MODE.items()}


def host_start_modes(lib=None) -> dict[str, int]:
    """The names the host link's START accepts: odometry modes and, as the SIL maps them,
    controller modes (``{name: mn_odom_mode_t value}``)."""
    return {**odom_mode_values(lib), **controller_odom_values(lib)}
