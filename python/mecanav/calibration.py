"""Experimental R (paper section III.B) as a least-squares fit: wrapper over ``calibration.c``.

Example
-------
>>> from mecanav.calibration import RCalibration
>>> cal = RCalibration(r0_m=0.3323)
>>> for g in (0.5, 1.0, 1.5):
...     cal.add(omega_wheels_radps=1.02 * g, omega_gyro_radps=g)
>>> res = cal.result()
>>> round(res.scale, 6), res.count
(1.02, 3)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import _native
from .errors import InputError, check_status
from .kinematics import Kinematics, _finite, _vec

ffi = _native.ffi
lib = _native.lib


@dataclass(frozen=True)
class CalibrationResult:
    scale: float               # w_wheels / w_gyro (1 when the nominal R is right)
    r_m: float                 # fitted R = scale * r0
    rms_residual_radps: float  # RMS of w_wheels - scale * w_gyro
    rms_residual_mps: float    # the same times r0 (R w units)
    count: int


class RCalibration:
    """Incremental least-squares fit of R (wraps ``mn_calib_r_t``)."""

    def __init__(self, r0_m: float):
        r0 = _finite("r0_m", r0_m, "a finite number > 0")
        if not r0 > 0:
            raise InputError("r0_m", r0_m, "a finite number > 0")
        self._c = ffi.new("mn_calib_r_t *")
        check_status(lib.mn_calib_r_init(self._c, r0), "mn_calib_r_init", {"r0_m": "a finite number > 0"}, value=r0_m)

    def add(self, omega_wheels_radps: float, omega_gyro_radps: float) -> None:
        y = _finite("omega_wheels_radps", omega_wheels_radps)
        g = _finite("omega_gyro_radps", omega_gyro_radps)
        check_status(lib.mn_calib_r_add(self._c, y, g), "mn_calib_r_add",
                     {"omega_wheels_radps, omega_gyro_radps": "finite numbers"}, value=(omega_wheels_radps, omega_gyro_radps))

    def add_wheels(self, kinematics: Kinematics, wheel_radps, omega_gyro_radps: float) -> None:
        w = _vec("wheel_radps", wheel_radps, 4)
        if w.ndim != 1:
            raise InputError("wheel_radps", wheel_radps, "four values")
        g = _finite("omega_gyro_radps", omega_gyro_radps)
        ws = ffi.new("mn_wheel_speeds_t *")
        ws.w_radps = list(w)
        check_status(lib.mn_calib_r_add_wheels(self._c, kinematics._c, ws, g), "mn_calib_r_add_wheels",
                     {"wheel_radps, omega_gyro_radps": "finite numbers"}, value=(wheel_radps, omega_gyro_radps))

    def result(self) -> CalibrationResult:
        out = ffi.new("mn_calib_r_result_t *")
        st = lib.mn_calib_r_result(self._c, out)
        if st == lib.MN_ERR_STATE:
            raise InputError("samples", int(self._c.count), "at least one sample with omega_gyro_radps != 0")
        check_status(st, "mn_calib_r_result", {"samples": "samples whose fit is finite"}, value=int(self._c.count))
        return CalibrationResult(out.scale, out.r_m, out.rms_residual_radps, out.rms_residual_mps, int(out.count))


def fit_r(r0_m: float, omega_wheels_radps, omega_gyro_radps) -> CalibrationResult:
    """Fit over whole arrays of samples (same length)."""
    y = np.asarray(omega_wheels_radps, dtype=float)
    g = np.asarray(omega_gyro_radps, dtype=float)
    if y.shape != g.shape or y.ndim != 1:
        raise InputError("omega_gyro_radps", g.shape, f"the shape of omega_wheels_radps {y.shape}")
    cal = RCalibration(r0_m)
    for a, b in zip(y, g):
        cal.add(a, b)
    return cal.result()
