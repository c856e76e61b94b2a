"""Software-in-the-loop runs from Python: the C runner (sil/, ``mns_``) through the binding.

:func:`run` takes a scenario (path, shipped name, dict or :class:`mecanav.scenario.Scenario`),
validates it completely, then runs the plant, the slaves' RPM loops and the master's position
loop in C at their own rates and returns a :class:`mecanav.result.RunResult`. Nothing touches the
disk. Files, plots and the CLI (``mecanav run``) are built on top of this in
:mod:`mecanav.outputs`.

Example::

    from mecanav import sil
    r = sil.run("straight", mode="nested", seed=3)
    print(r.metrics["final_error_m"], r.log["x"][-1])
"""

from __future__ import annotations

import time
from typing import Any, Callable

import numpy as np

from . import scenario as _scenario
from .errors import InputError, MecanavError
from .result import EXTRA_COLUMNS, LOG_COLUMNS, POSE_COV_COLUMNS, TWIST_COV_COLUMNS, WHEELS, RunResult

MODES = _scenario.MODES
MODE_ENUM = {
    "open": "MNS_MODE_OPEN",
    "single": "MNS_MODE_SINGLE",
    "nested": "MNS_MODE_NESTED",
    "nested-slip-paper": "MNS_MODE_NESTED_SLIP_PAPER",
    "nested-slip": "MNS_MODE_NESTED_SLIP",
    "nested-fused": "MNS_MODE_NESTED_FUSED",
}

ProgressFn = Callable[[float, float], Any]
"""``progress(simulated_s, duration_s)``: called after every simulated second (and at the end)."""


def _native():
    try:
        from . import _native as nat
    except ImportError as exc:  # pragma: no cover - the package is always built with the extension
        raise MecanavError(f"the native extension is not built ({exc}); run `make native`") from exc
    if not hasattr(nat.lib, "mns_init"):
        raise MecanavError("the SIL runner (sil/src, mns_init) is not in this build of mecanav._native")
    return nat.ffi, nat.lib


def _check_status(status: int, what: str) -> None:
    if status == 0:
        return
    ffi, lib = _native()
    raise MecanavError(f"{what} failed: {ffi.string(lib.mn_status_str(status)).decode()}")


def _plant_params(ffi, lib, sc: _scenario.Scenario):
    """The robot's mnp_params_t (validated when the scenario was loaded)."""
    from . import robot as _robot

    return _robot.params_from_dict(sc.robot_params) if sc.robot_params else _robot.default_params()


def native_config(sc: _scenario.Scenario, *, mode: str | None = None, seed: int | None = None):
    """Fill a C ``mns_config_t`` from a validated scenario (returns the cffi pointer)."""
    ffi, lib = _native()
    d = sc.data
    cfg = ffi.new("mns_config_t *")
    _check_status(lib.mns_config_default(cfg), "mns_config_default")
    cfg.mode = getattr(lib, MODE_ENUM[mode or sc.mode])
    c = d["controller"]
    cfg.position_hz, cfg.rpm_hz, cfg.plant_hz, cfg.uart_baud = c["position_hz"], c["rpm_hz"], c["plant_hz"], c["uart_baud"]
    cfg.fixed_point = c["arithmetic"] == "fixed"
    cfg.duration_s = d["duration_s"]
    cfg.settle_s = d["settle_s"]
    cfg.seed = sc.seed if seed is None else seed
    cfg.start_pose = list(sc.start)
    wps = sc.waypoints
    cfg.n_waypoints = len(wps)
    for i, w in enumerate(wps):
        cfg.waypoints[i] = list(w)
    sp = d["speeds"]
    cfg.v_max_mps, cfg.a_max_mps2 = sp["v_max_mps"], sp["a_max_mps2"]
    cfg.omega_max_radps, cfg.alpha_max_radps2 = sp["omega_max_radps"], sp["alpha_max_radps2"]
    cfg.tolerance_m = d["route"]["tolerance_m"]
    cfg.heading_tolerance_rad = d["route"]["heading_tolerance_rad"]
    se = d["sensors"]
    cfg.gyro_noise_scale, cfg.gyro_bias_scale, cfg.spread_scale = se["gyro_noise_scale"], se["gyro_bias_scale"], se["spread_scale"]
    cfg.gyro_cal_s = se["gyro_calibration_s"]
    cfg.plant = _plant_params(ffi, lib, sc)[0]
    # kff follows the robot's motor (mns_config_default computed it for the reference robot)
    from . import tuning as _tuning

    share = _tuning.load()["wheel_loop"]["kff_free_speed_share"]
    cfg.gains.rpm_nested.kff = share / _tuning.wheel_free_radps(cfg.plant.motor_no_load_speed_rpm, cfg.plant.gear_ratio)
    cfg.gains.rpm_single.kff = cfg.gains.rpm_nested.kff
    _check_status(lib.mns_single_gains_for_rate(ffi.addressof(cfg.gains), cfg.position_hz), "mns_single_gains_for_rate")
    g = d.get("gains", {})
    for key, field in (("rpm_kp", "kp"), ("rpm_ki", "ki"), ("rpm_kd", "kd"), ("rpm_kff", "kff"),
                       ("rpm_slew_per_s", "slew_per_s")):
        if key in g:
            setattr(cfg.gains.rpm_nested, field, g[key])
            if key not in ("rpm_kp", "rpm_ki"):
                setattr(cfg.gains.rpm_single, field, g[key])
    for key in ("k_pos_per_s", "k_cross_per_s", "k_heading_per_s"):
        if key in g:
            setattr(cfg.gains, key, g[key])
    single = {k: v for k, v in g.items() if k.startswith("single_")}
    if single:
        cfg.gains.single_auto = 0
        for key, v in single.items():
            if key == "single_rpm_kp":
                cfg.gains.rpm_single.kp = v
            elif key == "single_rpm_ki":
                cfg.gains.rpm_single.ki = v
            else:
                setattr(cfg.gains, key, v)
    cfg.traction.enabled = bool(c["traction"])
    for key, v in d["traction"].items():
        setattr(cfg.traction, key, v)
    fl = d["floor"]
    _check_status(lib.mnp_floor_init(ffi.addressof(cfg.floor), fl["mu"]), "mnp_floor_init")
    for i, p in enumerate(fl["patch"]):
        st = lib.mnp_floor_add_rect(ffi.addressof(cfg.floor), p["x_min_m"], p["y_min_m"], p["x_max_m"], p["y_max_m"], p["mu"])
        if st != 0:
            raise InputError(f"floor.patch[{i}]", p, "a rectangle with min < max and 0 < mu <= 2")
    return cfg


_WHEEL_ARRAYS = {
    "enc_counts": "enc", "rpm_set": "rpm_set", "rpm_meas": "rpm_meas", "slip_true_mps": "slip_true",
    "slip_flag": "slip_flag", "current_a": "current", "duty": "duty", "trc_slip": "trc_slip",
}
_SCALARS = {
    "t_s": "t", "x_m": "x", "y_m": "y", "theta_rad": "theta", "x_est_m": "x_est", "y_est_m": "y_est",
    "theta_est_rad": "theta_est", "x_ref_m": "x_ref", "y_ref_m": "y_ref", "theta_ref_rad": "theta_ref",
    "gyro_rate_radps": "gyro_rate", "gyro_raw_radps": "gyro_raw", "vx_mps": "vx", "vy_mps": "vy", "omega_radps": "omega", "arrived": "arrived",
    "a_grip_mps2": "a_grip", "mu_est": "mu_est",
}
_FUSED_ARRAYS = {
    "accel_mps2": ("accel_x", "accel_y"),
    "fused_pose": ("x_fused", "y_fused", "theta_fused"),
    "fused_pose_cov": POSE_COV_COLUMNS,
    "fused_twist": ("vx_fused", "vy_fused", "omega_fused"),
    "fused_twist_cov": TWIST_COV_COLUMNS,
}
_FUSED_INTS = {"accel_valid": "accel_valid", "fused_accel_status": "accel_status", "fused_deweight_mask": "fused_deweight"}
_CTYPES = {"double": "<f8", "int32_t": "<i4", "uint8_t": "u1"}


def record_dtype(ffi) -> np.dtype:
    """numpy dtype matching the C ``mns_log_record_t`` layout (field offsets from cffi)."""
    t = ffi.typeof("mns_log_record_t")
    names, formats, offsets = [], [], []
    for name, f in t.fields:
        ft = f.type
        if ft.kind == "array":
            formats.append((_CTYPES[ft.item.cname], (ft.length,)))
        else:
            formats.append(_CTYPES[ft.cname])
        names.append(name)
        offsets.append(f.offset)
    return np.dtype({"names": names, "formats": formats, "offsets": offsets, "itemsize": ffi.sizeof(t)})


def _columns(raw: np.ndarray) -> dict[str, np.ndarray]:
    """Structured records -> log columns named as in log.csv."""
    log: dict[str, np.ndarray] = {}
    for cname, col in _SCALARS.items():
        log[col] = raw[cname].astype(np.int64 if cname == "arrived" else np.float64)
    for cname, prefix in _WHEEL_ARRAYS.items():
        a = raw[cname]
        for i, w in enumerate(WHEELS):
            log[f"{prefix}_{w}"] = a[:, i].astype(np.int64 if cname in ("enc_counts", "slip_flag") else np.float64)
    for cname, names in _FUSED_ARRAYS.items():
        a = raw[cname]
        for i, col in enumerate(names):
            log[col] = a[:, i].astype(np.float64)
    for cname, col in _FUSED_INTS.items():
        log[col] = raw[cname].astype(np.int64)
    log["gyro_dtheta"] = raw["gyro_dtheta_rad"].astype(np.float64)
    return {k: log[k] for k in (*LOG_COLUMNS, *EXTRA_COLUMNS)}


def _run_info(sim) -> dict[str, Any]:
    m = sim.master
    return {
        "uart_frames_master_ok": int(m.frames_ok),
        "uart_frames_master_bad": int(m.frames_bad),
        "uart_frames_dropped": int(sum(sim.down[s].frames_dropped + sim.up[s].frames_dropped for s in range(2))),
        "uart_bytes": int(sum(sim.down[s].bytes_sent + sim.up[s].bytes_sent for s in range(2))),
        "position_ticks": int(sim.pos_ticks),
    }


def run(scenario: "str | Any | None" = None, *, mode: str | None = None, seed: int | None = None,
        progress: ProgressFn | None = None, traction: bool | None = None) -> RunResult:
    """Run one scenario in the SIL and return its log and metrics.

    Parameters
    ----------
    scenario : path, shipped scenario name, dict or Scenario; ``None`` = scenarios/default.toml.
    mode : controller mode overriding the scenario's (``open``, ``single``, ``nested``,
        ``nested-slip-paper``, ``nested-slip``, ``nested-fused``).
    seed : seed overriding the scenario's (0 .. 2**32-1).
    progress : optional ``progress(simulated_s, duration_s)`` callback.
    traction : traction control on/off overriding the scenario's ``controller.traction``.

    Raises
    ------
    InputError
        for a bad scenario, mode or seed, before anything runs.
    """
    sc = _scenario.load(scenario)
    if mode is not None and mode not in MODES:
        raise InputError("mode", mode, "one of " + ", ".join(MODES))
    sc = sc.with_overrides(mode=mode, seed=seed, traction=traction)
    ffi, lib = _native()
    cfg = native_config(sc)
    sim = ffi.new("mns_sim_t *")
    _check_status(lib.mns_init(sim, cfg), "mns_init")
    n_max = int(lib.mns_max_records(cfg))
    # one simulated second per chunk, copied out after each: memory follows the records written
    chunk = max(1, int(sc.data["controller"]["position_hz"]))
    buf = ffi.new("mns_log_record_t[]", chunk)
    dtype = record_dtype(ffi)
    size = ffi.sizeof("mns_log_record_t")
    parts = []
    n_done = 0
    n_out = ffi.new("uint32_t *")
    duration = float(sc.data["duration_s"])
    wall = cpu = 0.0
    while n_done < n_max and not lib.mns_finished(sim):
        k = min(chunk, n_max - n_done)
        t0, c0 = time.perf_counter(), time.process_time()
        st = lib.mns_run(sim, buf, k, n_out)
        wall += time.perf_counter() - t0
        cpu += time.process_time() - c0
        _check_status(st, "mns_run")
        parts.append(np.frombuffer(ffi.buffer(buf, int(n_out[0]) * size), dtype=dtype).copy())
        n_done += int(n_out[0])
        if progress is not None:
            progress(min(float(sim.t_s), duration), duration)
        if n_out[0] == 0:
            break
    raw = np.concatenate(parts) if parts else np.zeros(0, dtype=dtype)
    log = _columns(raw)
    sim_t = float(log["t"][-1]) if n_done else 0.0
    rtf = sim_t / wall if wall > 0 else float("inf")
    res = RunResult.from_log(log, sc, sim_realtime_factor=rtf, mode=sc.mode, seed=sc.seed, wall_time_s=wall)
    res.info.update(_run_info(sim))
    res.info["cpu_time_s"] = cpu
    res.info["sim_cpu_factor"] = sim_t / cpu if cpu > 0 else float("inf")
    return res


class Simulation:
    """Step-wise SIL run: one position-loop tick per :meth:`step`, records kept in C memory.

    For harnesses that look at the state between ticks or drive the robot with their own path
    follower (:meth:`set_chassis_command`). :meth:`result` returns the same RunResult as
    :func:`run` for the ticks done so far.

    >>> s = Simulation("straight", mode="nested", seed=2)
    >>> while s.step():
    ...     pass
    >>> s.result().metrics["arrived"]
    True
    """

    def __init__(self, scenario: "str | Any | None" = None, *, mode: str | None = None, seed: int | None = None):
        sc = _scenario.load(scenario)
        if mode is not None and mode not in MODES:
            raise InputError("mode", mode, "one of " + ", ".join(MODES))
        self.scenario = sc.with_overrides(mode=mode, seed=seed)
        self._ffi, self._lib = _native()
        self.config = native_config(self.scenario)
        self.sim = self._ffi.new("mns_sim_t *")
        _check_status(self._lib.mns_init(self.sim, self.config), "mns_init")
        self._cap = int(self._lib.mns_max_records(self.config))
        self._chunk = max(1, int(self.config.position_hz))
        self._bufs: list = []  # buffers of _chunk records, allocated as the run goes
        self.n = 0
        self.wall_time_s = 0.0

    @property
    def finished(self) -> bool:
        return bool(self._lib.mns_finished(self.sim))

    @property
    def t_s(self) -> float:
        return float(self.sim.t_s)

    def step(self) -> bool:
        """Run one position tick; False (and nothing done) once the run has finished."""
        if self.finished or self.n >= self._cap:
            return False
        if self.n == len(self._bufs) * self._chunk:
            self._bufs.append(self._ffi.new("mns_log_record_t[]", self._chunk))
        rec = self._bufs[-1] + (self.n % self._chunk)
        t0 = time.perf_counter()
        _check_status(self._lib.mns_step(self.sim, rec), "mns_step")
        self.wall_time_s += time.perf_counter() - t0
        self.n += 1
        return True

    def last(self):
        """The last record (cffi ``mns_log_record_t``), or None before the first step."""
        return self._bufs[(self.n - 1) // self._chunk][(self.n - 1) % self._chunk] if self.n else None

    def set_chassis_command(self, vx_mps: float | None, vy_mps: float = 0.0, omega_radps: float = 0.0) -> None:
        """Drive with a robot-frame chassis command from the next tick on (None: back to the
        position controller). Not in open-loop mode."""
        if vx_mps is None:
            _check_status(self._lib.mns_set_chassis_command(self.sim, self._ffi.NULL), "mns_set_chassis_command")
            return
        cmd = self._ffi.new("mn_chassis_speeds_t *", [vx_mps, vy_mps, omega_radps])
        st = self._lib.mns_set_chassis_command(self.sim, cmd)
        if st == self._lib.MN_ERR_NONFINITE:
            raise InputError("chassis command", (vx_mps, vy_mps, omega_radps), "finite speeds")
        _check_status(st, "mns_set_chassis_command")

    def result(self) -> RunResult:
        ffi = self._ffi
        size, dtype = ffi.sizeof("mns_log_record_t"), record_dtype(ffi)
        parts = [np.frombuffer(ffi.buffer(b, min(self._chunk, self.n - i * self._chunk) * size), dtype=dtype)
                 for i, b in enumerate(self._bufs)]
        raw = np.concatenate(parts).copy() if parts else np.zeros(0, dtype=dtype)
        sim_t = float(raw["t_s"][-1]) if self.n else 0.0
        rtf = sim_t / self.wall_time_s if self.wall_time_s > 0 else float("inf")
        res = RunResult.from_log(_columns(raw), self.scenario, sim_realtime_factor=rtf, mode=self.scenario.mode,
                                 seed=self.scenario.seed, wall_time_s=self.wall_time_s)
        res.info.update(_run_info(self.sim))
        return res


__all__ = ["run", "Simulation", "MODES", "LOG_COLUMNS", "EXTRA_COLUMNS", "WHEELS", "native_config"]
