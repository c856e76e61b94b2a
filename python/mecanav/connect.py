"""Host link to the master board over a serial port (a USB bridge, or the PIL's pseudo-terminal).

:class:`HostLink` speaks the host messages of the core protocol (``core/include/mecanav/protocol.h``
through :mod:`mecanav.protocol`): set goal, set waypoints, start (with the odometry mode), stop,
set the telemetry period; and it decodes the master's telemetry and acknowledgements.
:func:`session` is what ``mecanav connect`` runs: send the commands, stream telemetry to a
callback (the terminal, a CSV log, a live plot) until arrival, a time-out or Ctrl-C.

Giving up: when nothing valid (no telemetry, no acknowledgement) has come from the master for
``timeout_s`` (:data:`DEFAULT_TIMEOUT_S` unless given; garbage and corrupted frames do not count)
:func:`session` raises :class:`NoAnswer`; when the master refuses START (its acknowledgement
carries a status other than MN_OK, e.g. MN_ERR_STATE while its start-up gyro calibration runs,
still so after retrying for ``timeout_s``) it raises :class:`StartRefused` with the status and the
reason the telemetry flags give.

Example (against ``mecanav-pil`` with ``host = pty``)::

    from mecanav.connect import HostLink
    with HostLink("/dev/pts/5") as link:
        link.set_telemetry(10)
        link.set_goal((1.0, 0.0, 0.0))
        link.start("nested-slip")
        for t in link.telemetry(timeout_s=10):
            print(t["pose"])
"""

from __future__ import annotations

import csv
import math
import time
from typing import Any, Callable, Iterator

from .errors import InputError, MecanavError, Terminated
from .modes import host_start_modes

BAUD = 115200  # hal/pins.h HAL_MST_HOST_BAUD
DEFAULT_TIMEOUT_S = 5.0  # give up after this long without a valid message from the master
# telemetry flag bits (mn_telem_flags, protocol.h) and what they mean for a refused START
FLAG_NAMES = ((1, "arrived"), (2, "overrun"), (4, "gyro-fault"), (8, "slave-fault"), (16, "slave-timeout"),
              (32, "gyro-calibrating"))
_REFUSAL_REASONS = {32: "the master's start-up gyro calibration has not finished (it needs the robot at rest "
                        "and a run of good gyro frames)",
                    16: "a slave does not answer", 8: "a slave reports a fault", 4: "the gyro reports a fault"}

# odometry modes by name (mn_odom_mode_t); the SIL's controller-mode names map as the SIL maps them
ODOM_MODES = host_start_modes()

TELEMETRY_CSV_COLUMNS = ("host_t_s", "t_ms", "x_m", "y_m", "theta_rad", "vx_mps", "vy_mps", "omega_radps",
                         "w_set_fl", "w_set_fr", "w_set_rl", "w_set_rr", "w_meas_fl", "w_meas_fr", "w_meas_rl",
                         "w_meas_rr", "gyro_radps", "slip_mask", "posctl_mode", "target_index", "flags")


def _proto():
    from . import protocol

    return protocol


def _pose(name: str, v) -> tuple[float, float, float]:
    try:
        x, y, th = (float(a) for a in v)
    except (TypeError, ValueError):
        raise InputError(name, v, "three numbers x_m y_m theta_rad") from None
    if not all(math.isfinite(a) for a in (x, y, th)):
        raise InputError(name, v, "finite numbers")
    return (x, y, th)


class LinkClosed(MecanavError):
    """The port went away (USB unplugged, the PIL harness ended)."""


class NoAnswer(MecanavError):
    """Nothing valid came from the master within the time-out."""


class StartRefused(MecanavError):
    """The master acknowledged START with a status other than MN_OK; ``status`` and ``reason``."""

    def __init__(self, status: int, status_name: str, reason: str):
        self.status = status
        self.reason = reason
        super().__init__(f"the master refused START: status {status} ({status_name}): {reason}")


class HostLink:
    """One serial connection to the master. ``port`` is a device path (``/dev/ttyUSB0``, the PIL's
    ``/dev/pts/N``) or any pyserial URL (``loop://`` for tests)."""

    def __init__(self, port: str, baud: int = BAUD, *, serial_obj=None):
        P = _proto()
        self.P = P
        if serial_obj is not None:
            self.ser = serial_obj
        else:
            import serial

            try:
                self.ser = serial.serial_for_url(port, baudrate=baud, timeout=0.05)
            except (serial.SerialException, ValueError) as exc:
                raise InputError("PORT", port, "a serial port that exists and can be opened", str(exc)) from None
        self.dec = P.Decoder()
        self.seq = 0
        self.acks: list[dict[str, Any]] = []
        self._pending: list[Any] = []
        self.bytes_in = 0
        self.last_valid = time.monotonic()  # when the last valid message arrived (or the port opened)
        self.last_flags: int | None = None  # flags of the last telemetry frame
        # a delimiter first: the master's decoder drops whatever partial frame it holds
        self.ser.write(b"\x00")

    def close(self) -> None:
        self.ser.close()

    def __enter__(self) -> "HostLink":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- commands ---------------------------------------------------------------------------
    def send(self, type_name: str, fields: dict[str, Any]) -> int:
        msg = self.P.Message(type_name, self.seq, fields)
        self.ser.write(self.P.encode(msg))
        self.ser.flush()
        seq = self.seq
        self.seq = (self.seq + 1) & 0xFF
        return seq

    def set_goal(self, pose) -> int:
        return self.send("set_goal", {"goal": _pose("goal", pose)})

    def set_waypoints(self, poses) -> int:
        wps = [_pose(f"waypoint[{i}]", p) for i, p in enumerate(poses)]
        if not 1 <= len(wps) <= int(self.P.MAX_WAYPOINTS):
            raise InputError("waypoints", len(wps), f"1..{int(self.P.MAX_WAYPOINTS)} poses")
        return self.send("set_waypoints", {"wp": wps})

    def start(self, mode: str = "nested-slip") -> int:
        if mode not in ODOM_MODES:
            raise InputError("--mode", mode, "one of " + ", ".join(ODOM_MODES))
        return self.send("start", {"odom_mode": ODOM_MODES[mode]})

    def start_when_ready(self, mode: str = "nested-slip", timeout_s: float = 5.0,
                         retry_s: float = 0.2) -> dict[str, Any] | None:
        """START, repeated every ``retry_s`` while the master refuses it with MN_ERR_STATE (just
        booted: the slaves have not answered yet, or its start-up gyro calibration is running,
        telemetry flag MN_TELEM_GYRO_CAL), for at most ``timeout_s``. Returns the last START's
        acknowledgement (None: none came; START is repeated meanwhile). Telemetry received meanwhile is kept for
        :meth:`telemetry`."""
        from ._native import lib

        t_end = time.monotonic() + timeout_s
        while True:
            seq = self.start(mode)
            ack = None
            t_ack = time.monotonic() + retry_s
            while ack is None and time.monotonic() < t_ack:
                for m in self.poll():
                    if m.type == "ack" and int(m.fields["acked_seq"]) == seq:
                        ack = dict(m.fields)
                    elif m.type == "telemetry":
                        self._pending.append(m)
            if (ack is not None and int(ack["status"]) != int(lib.MN_ERR_STATE)) or time.monotonic() >= t_end:
                return ack

    def stop(self) -> int:
        return self.send("stop", {})

    def set_limits(self, vmax_mps: float, amax_mps2: float, omega_max_radps: float, alpha_max_radps2: float) -> int:
        """The position controller's limits (HOST_SET_LIMITS; the master checks them, > 0)."""
        vals = {"vmax_mps": vmax_mps, "amax_mps2": amax_mps2, "omega_max_radps": omega_max_radps,
                "alpha_max_radps2": alpha_max_radps2}
        for k, v in vals.items():
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise InputError("--limits", v, f"{k} > 0")
        return self.send("set_limits", {k: float(v) for k, v in vals.items()})

    def set_telemetry(self, period_ms: int) -> int:
        if not 0 <= int(period_ms) <= 65535:
            raise InputError("--telemetry-ms", period_ms, "0..65535 ms (0 = off)")
        return self.send("set_telemetry", {"period_ms": int(period_ms)})

    # -- reading ----------------------------------------------------------------------------
    def poll(self) -> list[Any]:
        """Messages decoded from whatever arrived (non-blocking beyond the port's time-out)."""
        import serial

        try:
            data = self.ser.read(4096)
        except serial.SerialException as exc:
            raise LinkClosed(str(exc)) from None
        self.bytes_in += len(data)
        msgs = self.dec.feed(data) if data else []
        if msgs:
            self.last_valid = time.monotonic()
        for m in msgs:
            if m.type == "ack":
                self.acks.append(dict(m.fields))
            elif m.type == "telemetry":
                self.last_flags = int(m.fields["flags"])
        return msgs

    def silent_for(self) -> float:
        """Seconds since the last valid message (or since the port was opened)."""
        return time.monotonic() - self.last_valid

    def refusal_reason(self) -> str:
        """Why the master is not ready, from the last telemetry flags."""
        f = self.last_flags
        if f is None:
            return "no telemetry came to tell why"
        why = [r for bit, r in _REFUSAL_REASONS.items() if f & bit]
        names = [n for bit, n in FLAG_NAMES if f & bit]
        return ("; ".join(why) or "the telemetry flags give no reason") + f" (flags: {' '.join(names) or 'none'})"

    def telemetry(self, timeout_s: float | None = None) -> Iterator[dict[str, Any]]:
        """Telemetry messages as dicts (protocol field names plus ``host_t_s``) until timeout_s
        of wall-clock time without ... ending (None: forever)."""
        t_end = None if timeout_s is None else time.monotonic() + timeout_s
        while self._pending:  # kept by start_when_ready()
            d = dict(self._pending.pop(0).fields)
            d["host_t_s"] = time.monotonic()
            yield d
        while t_end is None or time.monotonic() < t_end:
            for m in self.poll():
                if m.type == "telemetry":
                    d = dict(m.fields)
                    d["host_t_s"] = time.monotonic()
                    yield d

    def rejected(self) -> dict[str, int]:
        c = getattr(self.dec, "counts", {})
        return {k: v for k, v in (c.items() if isinstance(c, dict) else []) if k != "msg" and v}


def telemetry_row(t: dict[str, Any]) -> list[Any]:
    x, y, th = t["pose"]
    ch = t["chassis"]
    vx, vy, om = (ch["vx_mps"], ch["vy_mps"], ch["omega_radps"]) if isinstance(ch, dict) else tuple(ch)
    return [f"{t['host_t_s']:.3f}", t["t_ms"], x, y, th, vx, vy, om, *t["wheel_set_radps"], *t["wheel_meas_radps"],
            t["gyro_radps"], t["slip_mask"], t["posctl_mode"], t["target_index"], t["flags"]]


def format_line(t: dict[str, Any]) -> str:
    x, y, th = t["pose"]
    flags = t["flags"]
    names = [n for bit, n in FLAG_NAMES if flags & bit]
    return (f"t={t['t_ms'] / 1000:8.2f}s  x={x:+7.3f} y={y:+7.3f} th={th:+6.3f}  gyro={t['gyro_radps']:+6.3f}"
            f"  slip={t['slip_mask']:04b} wp={t['target_index']}  {' '.join(names)}")


class LivePlot:
    """Estimated path, drawn as telemetry arrives (matplotlib, interactive backend)."""

    def __init__(self):
        import matplotlib.pyplot as plt

        self.plt = plt
        plt.ion()
        self.fig, self.ax = plt.subplots()
        (self.line,) = self.ax.plot([], [], "-")
        self.ax.set_xlabel("x (m)")
        self.ax.set_ylabel("y (m)")
        self.ax.set_aspect("equal", adjustable="datalim")
        self.xs: list[float] = []
        self.ys: list[float] = []
        self.last = 0.0

    def __call__(self, t: dict[str, Any]) -> None:
        self.xs.append(t["pose"][0])
        self.ys.append(t["pose"][1])
        now = time.monotonic()
        if now - self.last > 0.2:
            self.last = now
            self.line.set_data(self.xs, self.ys)
            self.ax.relim()
            self.ax.autoscale_view()
            self.plt.pause(0.001)


def session(link: HostLink, *, goal=None, waypoints=None, start: bool = False, stop: bool = False,
            mode: str = "nested-slip", telemetry_ms: int = 50, duration_s: float | None = None,
            until_arrived: bool = False, on_telemetry: Callable[[dict[str, Any]], Any] | None = None,
            log_path=None, limits=None, timeout_s: float = DEFAULT_TIMEOUT_S) -> dict[str, Any]:
    """Run one host session; returns a summary (telemetry count, arrived, last pose, acks, rejected).

    Raises :class:`NoAnswer` when nothing valid came for ``timeout_s`` and :class:`StartRefused`
    when the master refused START (after :meth:`HostLink.start_when_ready` retried for
    ``timeout_s``)."""
    if not (isinstance(timeout_s, (int, float)) and math.isfinite(timeout_s) and timeout_s > 0):
        raise InputError("timeout_s", timeout_s, "a time > 0 s")
    if duration_s is not None and not (isinstance(duration_s, (int, float)) and math.isfinite(duration_s)
                                       and duration_s > 0):
        raise InputError("duration_s", duration_s, "a time > 0 s, or None")
    writer = None
    log_file = None
    if log_path is not None:
        try:
            log_file = open(log_path, "w", newline="")
        except OSError as exc:
            raise InputError("--log", str(log_path), "a writable file path", exc.strerror or str(exc)) from None
        writer = csv.writer(log_file)
        writer.writerow(TELEMETRY_CSV_COLUMNS)
    n = 0
    arrived = False
    last = None
    try:
        link.set_telemetry(telemetry_ms)
        if limits is not None:
            link.set_limits(*limits)
        if goal is not None:
            link.set_goal(goal)
        if waypoints:
            link.set_waypoints(waypoints)
        if start or goal is not None or waypoints:
            ack = link.start_when_ready(mode, timeout_s=timeout_s)
            if ack is None:
                raise NoAnswer(f"no acknowledgement of START from the master within {timeout_s:g} s "
                               f"({link.bytes_in} bytes received, rejected frames: {link.rejected() or 0})")
            P = _proto()
            if int(ack["status"]) != int(P.lib.MN_OK):
                st = int(ack["status"])
                raise StartRefused(st, P.ffi.string(P.lib.mn_status_str(st)).decode(), link.refusal_reason())
        if stop:
            link.stop()
        moving_seen = False
        t_end = None if duration_s is None else time.monotonic() + duration_s
        try:
            while t_end is None or time.monotonic() < t_end:
                remaining = None if t_end is None else max(0.0, t_end - time.monotonic())
                got = False
                for t in link.telemetry(timeout_s=min(0.2, remaining) if remaining is not None else 0.2):
                    got = True
                    n += 1
                    last = t
                    if writer is not None:
                        writer.writerow(telemetry_row(t))
                    if on_telemetry is not None:
                        on_telemetry(t)
                    if not (t["flags"] & 1):
                        moving_seen = True
                    if until_arrived and moving_seen and t["flags"] & 1:
                        arrived = True
                        break
                if arrived:
                    break
                if remaining == 0.0 and not got:
                    break
                if link.silent_for() > timeout_s:
                    raise NoAnswer(f"nothing valid from the master for {timeout_s:g} s "
                                   f"({link.bytes_in} bytes received, rejected frames: {link.rejected() or 0})")
        except KeyboardInterrupt as exc:  # Ctrl-C: stop the robot and end the session normally
            try:
                link.stop()
            except Exception:
                pass
            if isinstance(exc, Terminated):  # SIGTERM/SIGHUP: stop the robot, then end as killed
                raise
        except LinkClosed:
            pass
    finally:
        if log_file is not None:
            log_file.close()
    return {"telemetry": n, "arrived": arrived or bool(last and last["flags"] & 1), "last": last,
            "acks": list(link.acks), "rejected": link.rejected(), "bytes_in": link.bytes_in}


__all__ = ["HostLink", "session", "format_line", "LivePlot", "BAUD", "ODOM_MODES"]
