"""Wheel-speed PID: a thin wrapper over ``core/src/pid.c`` and ``pid_q.c`` (the control law is in
``mecanav/pid.h``, its fixed-point twin in ``mecanav/pid_q.h``).

Setpoint and measurement are wheel speeds in rad/s; the output is in the units of
``out_min``/``out_max`` (PWM duty -1..1 by default, or volts).

Example
-------
>>> from mecanav.pid import Pid, PidConfig
>>> pid = Pid(PidConfig(kp=0.02, ki=0.5, integral_max=0.5))
>>> round(pid.step(30.0, 10.0, 0.001), 6)   # 0.02 * 20 + 0.5 * 20 * 0.001
0.41
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields, replace

from . import _native
from .errors import InputError, check_status
from .errors import finite as _finite

ffi = _native.ffi
lib = _native.lib

_NONNEG = ("kp", "ki", "kd", "kff", "kfriction", "friction_deadband_radps", "d_filter_tau_s", "integral_max",
           "slew_per_s")


@dataclass(frozen=True)
class PidConfig:
    """Gains and limits (``mn_pid_config_t``); every gain converts rad/s into output units."""

    kp: float = 0.0
    ki: float = 0.0
    kd: float = 0.0
    kff: float = 0.0
    kfriction: float = 0.0
    friction_deadband_radps: float = 0.0
    d_filter_tau_s: float = 0.0
    integral_max: float = 0.0
    out_min: float = -1.0
    out_max: float = 1.0
    slew_per_s: float = 0.0

    def validate(self) -> None:
        """Raise :class:`InputError` naming the first bad field."""
        for f in fields(self):
            v = getattr(self, f.name)
            x = _finite(f.name, v)
            if f.name in _NONNEG and x < 0:
                raise InputError(f.name, v, "a finite number >= 0")
        if not self.out_min < self.out_max:
            raise InputError("out_min", self.out_min, f"a number < out_max ({self.out_max})")

    def _to_c(self):
        self.validate()
        c = ffi.new("mn_pid_config_t *")
        for k, v in asdict(self).items():
            setattr(c, k, float(v))
        return c


class Pid:
    """One controller (``mn_pid_t``). ``config`` may be replaced while running."""

    def __init__(self, config: PidConfig | None = None, **overrides):
        cfg = replace(config or PidConfig(), **overrides)
        self._c = ffi.new("mn_pid_t *")
        check_status(lib.mn_pid_init(self._c, cfg._to_c()), "mn_pid_init", {"config": "see PidConfig"}, value=cfg)
        self._cfg = cfg

    @property
    def config(self) -> PidConfig:
        return self._cfg

    @config.setter
    def config(self, cfg: PidConfig) -> None:
        check_status(lib.mn_pid_set_config(self._c, cfg._to_c()), "mn_pid_set_config", {"config": "see PidConfig"},
                     value=cfg)
        self._cfg = cfg

    def step(self, setpoint_radps: float, measurement_radps: float, dt_s: float) -> float:
        """One control step; returns the output (also kept as :attr:`output`)."""
        sp = _finite("setpoint_radps", setpoint_radps)
        me = _finite("measurement_radps", measurement_radps)
        dt = _finite("dt_s", dt_s)
        if not dt > 0:
            raise InputError("dt_s", dt_s, "a finite number > 0")
        out = ffi.new("mn_real_t *")
        st = lib.mn_pid_step(self._c, sp, me, dt, out)
        check_status(st, "mn_pid_step", {"setpoint_radps - measurement_radps": "a finite difference",
                                         "dt_s": "> 0 with kd / dt_s finite"},
                     value=(setpoint_radps, measurement_radps, dt_s))
        return float(out[0])

    def reset(self, output: float = 0.0) -> None:
        """Clear integral and derivative history; the slew limit restarts from ``output``."""
        check_status(lib.mn_pid_reset(self._c, _finite("output", output)), "mn_pid_reset", {"output": "finite"}, value=output)

    @property
    def integral(self) -> float:
        """Integral term, output units."""
        return float(self._c.integral)

    @property
    def output(self) -> float:
        return float(self._c.output)

    @property
    def last_terms(self) -> dict:
        """P, I, D and feedforward of the last step (output units) and whether it was limited."""
        return {"p": float(self._c.last_p), "i": float(self._c.integral), "d": float(self._c.last_d),
                "ff": float(self._c.last_ff), "limited": bool(self._c.last_limited)}


class PidQ:
    """Fixed-point variant (``mn_pidq_t``), the law the ATmega32 slave runs.

    Speeds are integer counts of ``speed_lsb_radps``, the output integer counts of
    ``output_lsb``; ``dt_s`` is fixed. Quantisation rules and the error bound are in ``mecanav/pid_q.h``.

    >>> q = PidQ(PidConfig(kp=0.02, ki=0.5, integral_max=0.5), speed_lsb_radps=0.0256,
    ...          output_lsb=1 / 799, dt_s=0.001)
    >>> q.speed_lsb(30.0), q.speed_lsb(10.0)            # round(30 / 0.0256), round(10 / 0.0256)
    (1172, 391)
    >>> q.step(1172, 391)    # (kp + ki dt) = 0.4193 counts per count, x 781 = 327.5; gains in 2^-14
    327
    """

    def __init__(self, config: PidConfig, speed_lsb_radps: float, output_lsb: float, dt_s: float):
        self._scale = ffi.new("mn_pidq_scale_t *")
        for name, v in (("speed_lsb_radps", speed_lsb_radps), ("output_lsb", output_lsb), ("dt_s", dt_s)):
            x = _finite(name, v)
            if not x > 0:
                raise InputError(name, v, "a finite number > 0")
        self._scale.speed_lsb_radps = float(speed_lsb_radps)
        self._scale.output_lsb = float(output_lsb)
        self._c = ffi.new("mn_pidq_t *")
        st = lib.mn_pidq_init(self._c, config._to_c(), self._scale, float(dt_s))
        check_status(st, "mn_pidq_init", {"config": "gains representable: each >= 8/2^shift and <= 8191 LSB/LSB",
                                          "config.out_min, config.out_max": "within +-8191 output LSB"}, value=config)
        self.config = config
        self.dt_s = float(dt_s)

    def speed_lsb(self, speed_radps: float) -> int:
        """rad/s -> nearest speed count (saturated to +-32767)."""
        out = ffi.new("int16_t *")
        check_status(lib.mn_pidq_speed_lsb(self._scale, _finite("speed_radps", speed_radps), out),
                     "mn_pidq_speed_lsb", {"speed_radps": "finite"}, value=speed_radps)
        return int(out[0])

    def step(self, setpoint_lsb: int, measurement_lsb: int) -> int:
        for name, v in (("setpoint_lsb", setpoint_lsb), ("measurement_lsb", measurement_lsb)):
            if isinstance(v, bool) or not isinstance(v, int) or not -32768 <= v <= 32767:
                raise InputError(name, v, "an integer -32768..32767")
        return int(lib.mn_pidq_step(self._c, setpoint_lsb, measurement_lsb))

    def reset(self, output_lsb: int = 0) -> None:
        if isinstance(output_lsb, bool) or not isinstance(output_lsb, int) or not -32768 <= output_lsb <= 32767:
            raise InputError("output_lsb", output_lsb, "an integer -32768..32767")
        check_status(lib.mn_pidq_reset(self._c, output_lsb), "mn_pidq_reset", {"output_lsb": "-32768..32767"},
                     value=output_lsb)

    @property
    def shift(self) -> int:
        return int(self._c.shift)

    @property
    def gain_error_max(self) -> float:
        """Largest relative rounding error of a non-zero gain."""
        return float(self._c.gain_error_max)
