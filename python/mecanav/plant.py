"""Thin Python handle on the C plant (``mecanav/plant.h``); all physics stays in C.

Examples
--------
>>> from mecanav.plant import Plant
>>> pl = Plant(seed=1)
>>> pl.step(duty=[0.3] * 4, dt_s=0.01)
>>> pl.state.body_vx_mps > 0
True
"""

from __future__ import annotations

from typing import Sequence

from .errors import InputError
from .robot import default_params, floor_from_dict


def _native():
    from . import _native as n

    return n


class Plant:
    """One simulated robot. ``state`` is the C ``mnp_plant_t`` (read its fields directly)."""

    def __init__(self, params=None, floor=None, seed: int = 0, pose: Sequence[float] = (0.0, 0.0, 0.0)):
        n = _native()
        ffi, lib = n.ffi, n.lib
        if params is None:
            params = default_params()
        if floor is not None and not isinstance(floor, ffi.CData):
            floor = floor_from_dict(floor, default_mu=params.floor_mu)
        if not (isinstance(seed, int) and 0 <= seed < 2**64):
            raise InputError("seed", seed, "integer in [0, 2**64)")
        p0 = ffi.new("mnp_pose_t *", {"x_m": pose[0], "y_m": pose[1], "theta_rad": pose[2]})
        self.state = ffi.new("mnp_plant_t *")
        self._inputs = ffi.new("mnp_inputs_t *")
        st = lib.mnp_init(self.state, params, floor if floor is not None else ffi.NULL, seed, p0)
        if st != 0:
            raise InputError("params", "mnp_params_t", "parameters in their table ranges",
                             ffi.string(lib.mn_status_str(st)).decode())

    def step(self, duty: Sequence[float], dt_s: float, dir: Sequence[int] | None = None,
             brake: Sequence[int] | None = None, battery_v: float = 24.0) -> None:
        """Advance by ``dt_s`` with the LMD18200 pins held. A negative duty means DIR = 0."""
        n = _native()
        inp = self._inputs
        inp.battery_v = battery_v
        for i in range(4):
            d = float(duty[i])
            inp.motor[i].pwm_duty = abs(d)
            inp.motor[i].dir = int(dir[i]) if dir is not None else int(d >= 0.0)
            inp.motor[i].brake = int(brake[i]) if brake is not None else 0
        st = n.lib.mnp_step(self.state, inp, dt_s)
        if st != 0:
            raise InputError("mnp_step", {"duty": list(duty), "dt_s": dt_s, "battery_v": battery_v},
                             "duty in [-1, 1], dir/brake 0 or 1, battery 0..100 V, 0 < dt_s <= 1",
                             n.ffi.string(n.lib.mn_status_str(st)).decode())
