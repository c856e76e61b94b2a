"""Four-wheel holonomic kinematics: thin numpy-friendly wrappers over the C core.

All maths is in ``core/src/kinematics.c``; this module converts arrays and names bad arguments.
Conventions (``docs/derivations/kinematics.md``): robot frame x forward, y left; wheel order FL, FR, RL, RR; wheel
speeds in rad/s, positive driving the robot along the wheel's drive direction.

Example
-------
>>> from mecanav.kinematics import Kinematics
>>> kin = Kinematics.mecanum(0.22, 0.25, 0.0762)
>>> w = kin.inverse([1.0, 0.0, 0.0])
>>> [round(float(x), 4) for x in w]
[13.1234, 13.1234, 13.1234, 13.1234]
>>> [round(float(x), 12) for x in kin.forward(w)]
[1.0, 0.0, 0.0]
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from . import _native
from .errors import InputError, check_status
from .errors import finite as _finite

ffi = _native.ffi
lib = _native.lib

WHEEL_NAMES = ("FL", "FR", "RL", "RR")


def _positive(name: str, value: float) -> float:
    v = _finite(name, value, "a finite number > 0")
    if not v > 0:
        raise InputError(name, value, "a finite number > 0")
    return v


def _vec(name: str, values, n: int) -> np.ndarray:
    """Array of shape (n,) or (N, n), finite."""
    try:
        a = np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        raise InputError(name, values, f"an array of shape ({n},) or (N, {n})") from None
    if a.shape[-1:] != (n,) or a.ndim > 2:
        raise InputError(name, values, f"an array of shape ({n},) or (N, {n})")
    if not np.all(np.isfinite(a)):
        raise InputError(name, values, "finite values (no NaN or infinity)")
    return a


def _finite_out(name: str, values, out: np.ndarray) -> None:
    """Finite input whose result overflows a double (|speed| near 1e308): InputError, not inf/NaN."""
    if not np.all(np.isfinite(out)):
        raise InputError(name, values, "speeds small enough that the result is finite (|value| < ~1e300)",
                         "the result overflows a double")


@dataclass(frozen=True)
class WheelGeometry:
    """One wheel in the robot frame (see ``mn_wheel_geom_t``)."""

    x_m: float
    y_m: float
    drive_angle_rad: float
    roller_angle_rad: float
    radius_m: float


class Kinematics:
    """Precomputed kinematics of one layout (wraps ``mn_kinematics_t``)."""

    def __init__(self, wheels: Sequence[WheelGeometry]):
        if len(wheels) != 4:
            raise InputError("wheels", wheels, "four WheelGeometry entries (FL, FR, RL, RR)")
        geom = ffi.new("mn_wheel_geom_t[4]")
        for i, w in enumerate(wheels):
            nm = f"wheels[{i}]"
            geom[i].x_m = _finite(f"{nm}.x_m", w.x_m)
            geom[i].y_m = _finite(f"{nm}.y_m", w.y_m)
            geom[i].drive_angle_rad = _finite(f"{nm}.drive_angle_rad", w.drive_angle_rad)
            g = _finite(f"{nm}.roller_angle_rad", w.roller_angle_rad)
            if not abs(g) < math.pi / 2:
                raise InputError(f"{nm}.roller_angle_rad", w.roller_angle_rad, "|angle| < pi/2")
            geom[i].roller_angle_rad = g
            geom[i].radius_m = _positive(f"{nm}.radius_m", w.radius_m)
        self._c = ffi.new("mn_kinematics_t *")
        st = lib.mn_kin_init(self._c, geom)
        if st == lib.MN_ERR_SINGULAR:
            raise InputError("wheels", wheels, "a layout that observes vx, vy and omega", "singular layout")
        check_status(st, "mn_kin_init", {"wheels": "finite geometry, radius > 0, |roller angle| < pi/2"}, value=wheels)
        self.wheels = tuple(wheels)

    @classmethod
    def mecanum(cls, lx_m: float, ly_m: float, radius_m: float) -> "Kinematics":
        """The paper's layout: X-pattern mecanum, half wheelbase ``lx_m``, half track ``ly_m``."""
        lx = _positive("lx_m", lx_m)
        ly = _positive("ly_m", ly_m)
        r = _positive("radius_m", radius_m)
        q = math.pi / 4
        return cls(
            [
                WheelGeometry(lx, ly, 0.0, -q, r),
                WheelGeometry(lx, -ly, 0.0, q, r),
                WheelGeometry(-lx, ly, 0.0, q, r),
                WheelGeometry(-lx, -ly, 0.0, -q, r),
            ]
        )

    # --- matrices (read-only copies) ------------------------------------------------------------
    @property
    def inverse_matrix(self) -> np.ndarray:
        """4x3: wheel rad/s per (vx, vy, omega)."""
        return np.array([[self._c.inv[i][j] for j in range(3)] for i in range(4)])

    @property
    def forward_matrix(self) -> np.ndarray:
        """3x4 least-squares pseudo-inverse."""
        return np.array([[self._c.fwd[i][j] for j in range(4)] for i in range(3)])

    def triplet_matrix(self, excluded_wheel: int) -> np.ndarray:
        """3x4 matrix of the triplet without ``excluded_wheel`` (its column is zero)."""
        k = self._wheel_index("excluded_wheel", excluded_wheel)
        return np.array([[self._c.triplet[k][i][j] for j in range(4)] for i in range(3)])

    @property
    def null_vector(self) -> np.ndarray:
        """Unit left null vector n (residual = n . w)."""
        return np.array([self._c.null_vec[i] for i in range(4)])

    @property
    def triplet_mask(self) -> int:
        return int(self._c.triplet_mask)

    # --- maps -------------------------------------------------------------------------------------
    @staticmethod
    def _wheel_index(name: str, k) -> int:
        if isinstance(k, str) and k.upper() in WHEEL_NAMES:
            return WHEEL_NAMES.index(k.upper())
        try:
            ki = int(k)
        except (TypeError, ValueError):
            raise InputError(name, k, "a wheel index 0..3 or FL/FR/RL/RR") from None
        if ki != k or not 0 <= ki <= 3:
            raise InputError(name, k, "a wheel index 0..3 or FL/FR/RL/RR")
        return ki

    def inverse(self, chassis) -> np.ndarray:
        """(vx m/s, vy m/s, omega rad/s) -> wheel rad/s; shape (3,) -> (4,), (N, 3) -> (N, 4)."""
        a = _vec("chassis", chassis, 3)
        rows = np.atleast_2d(a)
        out = np.empty((rows.shape[0], 4))
        cs = ffi.new("mn_chassis_speeds_t *")
        ws = ffi.new("mn_wheel_speeds_t *")
        for n, (vx, vy, om) in enumerate(rows):
            cs.vx_mps, cs.vy_mps, cs.omega_radps = vx, vy, om
            check_status(lib.mn_kin_inverse(self._c, cs, ws), "mn_kin_inverse", {"chassis": "finite"}, value=chassis)
            out[n] = list(ws.w_radps)
        _finite_out("chassis", chassis, out)
        return out[0] if a.ndim == 1 else out

    def _wheel_map(self, fn, name, wheels, *extra) -> np.ndarray:
        a = _vec("wheels", wheels, 4)
        rows = np.atleast_2d(a)
        out = np.empty((rows.shape[0], 3))
        ws = ffi.new("mn_wheel_speeds_t *")
        cs = ffi.new("mn_chassis_speeds_t *")
        for n, row in enumerate(rows):
            ws.w_radps = list(row)
            check_status(fn(self._c, ws, *extra, cs), name, {"wheels": "finite"}, value=wheels)
            out[n] = (cs.vx_mps, cs.vy_mps, cs.omega_radps)
        _finite_out("wheels", wheels, out)
        return out[0] if a.ndim == 1 else out

    def forward(self, wheels) -> np.ndarray:
        """Wheel rad/s -> (vx, vy, omega) by least squares; (4,) -> (3,), (N, 4) -> (N, 3)."""
        return self._wheel_map(lib.mn_kin_forward, "mn_kin_forward", wheels)

    def forward_triplet(self, wheels, excluded_wheel) -> np.ndarray:
        """Chassis speeds from the three wheels other than ``excluded_wheel``."""
        k = self._wheel_index("excluded_wheel", excluded_wheel)
        if not self.triplet_mask & (1 << k):
            raise InputError("excluded_wheel", excluded_wheel, f"a triplet in mask {self.triplet_mask:#x}",
                             "this triplet cannot observe the motion")
        return self._wheel_map(lib.mn_kin_forward_triplet, "mn_kin_forward_triplet", wheels, k)

    def residual(self, wheels) -> np.ndarray | float:
        """Consistency residual n . w in rad/s; (4,) -> float, (N, 4) -> (N,)."""
        a = _vec("wheels", wheels, 4)
        rows = np.atleast_2d(a)
        ws = ffi.new("mn_wheel_speeds_t *")
        r = ffi.new("mn_real_t *")
        out = np.empty(rows.shape[0])
        for n, row in enumerate(rows):
            ws.w_radps = list(row)
            check_status(lib.mn_kin_residual(self._c, ws, r), "mn_kin_residual", {"wheels": "finite"}, value=wheels)
            out[n] = r[0]
        _finite_out("wheels", wheels, out)
        return float(out[0]) if a.ndim == 1 else out


def desaturate(wheels, max_radps: float) -> np.ndarray:
    """Scale the four speeds by one factor so none exceeds ``max_radps`` (> 0)."""
    m = _positive("max_radps", max_radps)
    a = _vec("wheels", wheels, 4)
    rows = np.atleast_2d(a)
    out = np.empty_like(rows)
    ws = ffi.new("mn_wheel_speeds_t *")
    wo = ffi.new("mn_wheel_speeds_t *")
    for n, row in enumerate(rows):
        ws.w_radps = list(row)
        check_status(lib.mn_kin_desaturate(ws, m, wo), "mn_kin_desaturate", {"max_radps": "> 0"}, value=max_radps)
        out[n] = list(wo.w_radps)
    _finite_out("wheels", wheels, out)
    return out[0] if a.ndim == 1 else out


def paper_wheel_map() -> list[tuple[int, int]]:
    """THE table of the paper's V1..V4: ``[(mecanav wheel index, sign), ...]`` with
    ``V_n = sign * r * w_wheel / sqrt(2)`` (``mn_paper_wheel_map`` in the C core)."""
    return [(int(lib.mn_paper_wheel_map[n].wheel), int(lib.mn_paper_wheel_map[n].sign)) for n in range(4)]
