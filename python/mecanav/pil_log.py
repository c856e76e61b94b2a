"""A PIL run's log, built from what the firmware reported: the master's host-UART frames decoded
(:func:`decode_host`), the SIL-shaped log of its telemetry next to the plant's truth
(:func:`_log_from`), and the firmware's own reports beside the harness's measurements
(:func:`firmware_report`)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .pil_harness import F_CPU_HZ, HarnessRun


def decode_host(host_rx: list[tuple[float, bytes]], tick_phase_s: float | None = None,
                tick_period_s: float = 0.01):
    """Messages the master sent on its host UART: list of (t_s, Message), and the decoder (its
    counters say how many frames were rejected and why).

    t_s is the harness time of the master tick that produced the message when ``tick_phase_s``
    (the start of any position-loop iteration, from the PA0 marker) is given: the master sends a
    frame in the tick it computed it, so the tick is the last one that started before the frame's
    first byte left. Otherwise t_s is the time its first byte was seen (200 us resolution)."""
    from . import protocol as P

    dec = P.Decoder()
    out = []
    frame = bytearray()
    t_first = None
    for t, chunk in host_rx:
        for byte in chunk:
            if t_first is None:
                t_first = t
            frame.append(byte)
            if byte == 0:
                for m in dec.feed(bytes(frame)):
                    ts = t_first
                    if tick_phase_s is not None:
                        # the chunk time is when the poll saw the byte: up to 200 us after it left
                        k = math.floor((t_first - 2e-4 - tick_phase_s) / tick_period_s + 1e-9)
                        ts = tick_phase_s + k * tick_period_s
                    out.append((ts, m))
                frame.clear()
                t_first = None
    return out, dec


def tick_phase(h: HarnessRun) -> float | None:
    """Start of the master's first position-loop iteration (PA0 marker), harness time."""
    lp = h.summary.get("loops", {}).get("master_position_loop", {})
    v = lp.get("first_start_s")
    return float(v) if v is not None and v >= 0 else None


def _interp(t: np.ndarray, tt: np.ndarray, yy: np.ndarray) -> np.ndarray:
    return np.interp(t, tt, yy) if len(tt) else np.full(len(t), np.nan)


def _log_from(h: HarnessRun, msgs, t0: float) -> dict[str, np.ndarray]:
    """SIL-shaped log (mecanav.result columns), one row per telemetry message after t0."""
    from .result import EXTRA_COLUMNS, LOG_COLUMNS, WHEELS

    tel = [(t, m) for t, m in msgs if m.type == "telemetry"]
    ts = np.array([t for t, _ in tel], dtype=float)
    keep = ts >= t0 - 1e-9
    tel = [x for x, k in zip(tel, keep) if k]
    ts = ts[keep]
    tr = h.truth
    tt = tr.get("t_s", np.array([]))
    log: dict[str, np.ndarray] = {"t": ts - t0}
    for k in ("x", "y", "theta"):
        log[k] = _interp(ts, tt, tr[f"{k}_m" if k != "theta" else "theta_rad"])
    pose = np.array([m.fields["pose"] for _, m in tel], dtype=float).reshape(-1, 3)
    log["x_est"], log["y_est"], log["theta_est"] = pose[:, 0], pose[:, 1], pose[:, 2]
    # the controller's reference: MASTER_REFERENCE, sent right after its telemetry frame with the
    # same t_ms while a path runs (NaN where none came: no path, or the frame was lost)
    refs = {int(m.fields["t_ms"]): m.fields["ref"] for _, m in msgs if m.type == "reference"}
    ref = np.array([refs.get(int(m.fields["t_ms"]), (np.nan, np.nan, np.nan)) for _, m in tel],
                   dtype=float).reshape(-1, 3)
    log["x_ref"], log["y_ref"], log["theta_ref"] = ref[:, 0], ref[:, 1], ref[:, 2]
    for w in WHEELS:
        log[f"enc_{w}"] = np.round(_interp(ts, tt, tr[f"count_{w}"])).astype(np.int64)
    log["gyro_rate"] = np.array([m.fields["gyro_radps"] for _, m in tel], dtype=float)
    log["gyro_raw"] = log["gyro_rate"]  # + the start-up bias, added by run() from fw_diag.gyro_bias
    to_rpm = 60.0 / (2.0 * np.pi)
    wset = np.array([m.fields["wheel_set_radps"] for _, m in tel], dtype=float).reshape(-1, 4)
    wmeas = np.array([m.fields["wheel_meas_radps"] for _, m in tel], dtype=float).reshape(-1, 4)
    slip = np.array([m.fields["slip_mask"] for _, m in tel], dtype=np.int64)
    flags = np.array([m.fields["flags"] for _, m in tel], dtype=np.int64)
    for i, w in enumerate(WHEELS):
        log[f"rpm_set_{w}"] = wset[:, i] * to_rpm
        log[f"rpm_meas_{w}"] = wmeas[:, i] * to_rpm
        log[f"slip_true_{w}"] = _interp(ts, tt, tr[f"slip_{w}_mps"])
        log[f"slip_flag_{w}"] = (slip >> i) & 1
        log[f"current_{w}"] = _interp(ts, tt, tr[f"i_{w}_a"])
        log[f"duty_{w}"] = _interp(ts, tt, tr[f"duty_{w}"])
    th = log["theta"]
    bvx, bvy = _interp(ts, tt, tr["vx_mps"]), _interp(ts, tt, tr["vy_mps"])
    log["vx"] = bvx * np.cos(th) - bvy * np.sin(th)
    log["vy"] = bvx * np.sin(th) + bvy * np.cos(th)
    log["omega"] = _interp(ts, tt, tr["omega_radps"])
    log["arrived"] = flags & 1
    log["_flags"] = flags
    # a column the SIL has and the firmware cannot report: NaN (documented in docs/pil.md)
    return {k: log.get(k, np.full(len(ts), np.nan)) for k in (*LOG_COLUMNS, *EXTRA_COLUMNS, "_flags")}


def firmware_report(h: HarnessRun, msgs, dec, t0: float) -> dict[str, Any]:
    """The firmware's own reports (telemetry flags) next to what the harness measured from the
    loop marker pins (CPU load, longest iteration, overruns) and the link/fault counters."""
    from . import protocol as P

    lib = P.lib
    tel = [(t, m) for t, m in msgs if m.type == "telemetry"]
    # report counts from the route start on (during boot the slaves' first status frames are not
    # there yet and the master rightly flags them)
    flags = np.array([m.fields["flags"] for t, m in tel if t >= t0 - 1e-9], dtype=np.int64)

    def first(bit: int) -> float | None:
        for t, m in tel:
            if m.fields["flags"] & bit and t >= t0 - 1e-9:
                return t - t0
        return None

    loops = h.summary.get("loops", {})
    f_cpu = float(F_CPU_HZ)
    rep = {
        "telemetry_frames": len(tel),
        "telemetry_time": "harness time of the master tick that computed the frame (PA0 marker)",
        "harness_cpu_s": h.summary.get("cpu_time_s"),
        "sim_per_cpu_s": h.summary.get("sim_per_cpu_s"),
        "telemetry_rejected": {k: int(dec.counts.get(k, 0)) for k in ("cobs", "crc", "length", "value", "type", "version", "short", "overflow")}
        if isinstance(getattr(dec, "counts", None), dict) else {},
        "loop_overrun_reports": int(np.count_nonzero(flags & int(lib.MN_TELEM_LOOP_OVERRUN))),
        "gyro_fault_reports": int(np.count_nonzero(flags & int(lib.MN_TELEM_GYRO_FAULT))),
        "gyro_calibrating_reports": int(np.count_nonzero(flags & int(lib.MN_TELEM_GYRO_CAL))),
        "slave_fault_reports": int(np.count_nonzero(flags & int(lib.MN_TELEM_SLAVE_FAULT))),
        "slave_timeout_reports": int(np.count_nonzero(flags & int(lib.MN_TELEM_SLAVE_TIMEOUT))),
        "first_slave_timeout_t_s": first(int(lib.MN_TELEM_SLAVE_TIMEOUT)),
        "first_slave_fault_t_s": first(int(lib.MN_TELEM_SLAVE_FAULT)),
        "first_gyro_fault_t_s": first(int(lib.MN_TELEM_GYRO_FAULT)),
        "acks": [dict(m.fields) for m in (mm for _, mm in msgs) if m.type == "ack"],
    }
    for name, key in (("master", "master_position_loop"), ("slave0", "slave0_rpm_loop"), ("slave1", "slave1_rpm_loop")):
        lp = loops.get(key, {})
        rep[f"{name}_cpu_load_pct"] = lp.get("load_pct")
        rep[f"{name}_loop_max_us"] = lp.get("max_cycles", 0) / f_cpu * 1e6 if lp else None
        rep[f"{name}_loop_overruns"] = lp.get("overruns")
        rep[f"{name}_missed_ticks"] = lp.get("missed_ticks")
    fs = []
    for w in h.summary.get("failsafe", []):
        d = dict(w)
        for k in ("fault_t_s", "brake_t_s", "stop_t_s"):
            if d.get(k) is not None:
                d[k] = d[k] - t0
        fs.append(d)
    rep["failsafe"] = fs
    rep["links"] = h.summary.get("links", {})
    rep["gyro"] = h.summary.get("gyro", {})
    rep["encoders"] = h.summary.get("encoders", [])
    return rep
