"""Reading robot logs: the documented CSV format for real robots (docs/characterize.md), and
mecanav's own ``log.csv`` (SIL and PIL runs), into the columns the replay and the fit use.

The real-robot format: a CSV file whose header names every column and its unit in brackets,
``name [unit]``; one row per sample. Columns (``W`` is one of fl, fr, rl, rr):

=================  ============================  ========================================
column             units                         meaning
=================  ============================  ========================================
``t``              s, ms, us                     sample time (increasing)
``count_W``        count                         cumulative decoded encoder counts
``gyro_z``         rad/s, deg/s                  yaw rate as measured (bias included)
``duty_W``         1                             motor command, -1 .. 1 (optional)
``voltage_W``      V                             motor terminal voltage (optional)
``current_W``      A                             motor current (optional)
``battery``        V                             battery voltage (optional)
``setpoint_W``     rad/s, rpm                    wheel speed setpoint (optional)
``x_true``         m, mm                         ground truth position (optional) ...
``y_true``         m, mm
``theta_true``     rad, deg                      ... and heading
=================  ============================  ========================================

Everything a reader finds wrong names the column and the row (header = row 1, the first sample
row 2). Rows with a NaN or an empty cell are dropped and listed in the report; counters that wrap
(16-bit or int32) are unwrapped; time that goes backwards is an error; gaps are reported.
"""

from __future__ import annotations

import csv
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping

import numpy as np

from .errors import InputError
from .result import WHEELS

#: column -> {unit: factor to SI}
UNITS: dict[str, dict[str, float]] = {
    "t": {"s": 1.0, "ms": 1e-3, "us": 1e-6},
    "gyro_z": {"rad/s": 1.0, "deg/s": math.pi / 180},
    "battery": {"V": 1.0},
    "x_true": {"m": 1.0, "mm": 1e-3},
    "y_true": {"m": 1.0, "mm": 1e-3},
    "theta_true": {"rad": 1.0, "deg": math.pi / 180},
}
for _w in WHEELS:
    UNITS[f"count_{_w}"] = {"count": 1.0}
    UNITS[f"duty_{_w}"] = {"1": 1.0}
    UNITS[f"voltage_{_w}"] = {"V": 1.0}
    UNITS[f"current_{_w}"] = {"A": 1.0}
    UNITS[f"setpoint_{_w}"] = {"rad/s": 1.0, "rpm": 2 * math.pi / 60}
REQUIRED = ("t", *(f"count_{w}" for w in WHEELS), "gyro_z")
#: columns that must all be there or all be absent (one per wheel), and share a unit
GROUPS = ("count", "duty", "voltage", "current", "setpoint")
TRUTH = ("x_true", "y_true", "theta_true")

#: a gap: a time step this many times the median step or more
GAP_FACTOR = 5.0


@dataclass
class RobotLog:
    """A log in SI units: ``t_s`` (N,), ``counts`` (N, 4) int64 unwrapped, ``gyro_radps`` (N,),
    optional ``duty`` / ``voltage_v`` / ``current_a`` / ``setpoint_radps`` (N, 4), ``battery_v``
    (N,), ``truth`` (N, 3) x m, y m, theta rad. ``report`` says what was dropped or changed."""

    t_s: np.ndarray
    counts: np.ndarray
    gyro_radps: np.ndarray
    duty: np.ndarray | None = None
    voltage_v: np.ndarray | None = None
    current_a: np.ndarray | None = None
    setpoint_radps: np.ndarray | None = None
    battery_v: np.ndarray | None = None
    truth: np.ndarray | None = None
    source: str = ""
    report: dict = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.t_s)

    def voltages(self, default_battery_v: float) -> np.ndarray | None:
        """Motor voltages (N, 4): the logged ones, else duty x battery (the logged battery, else
        ``default_battery_v``)."""
        if self.voltage_v is not None:
            return self.voltage_v
        if self.duty is None:
            return None
        b = self.battery_v if self.battery_v is not None else np.full(len(self), float(default_battery_v))
        return self.duty * b[:, None]


_HEADER_RE = re.compile(r"^\s*([A-Za-z_][A-Za-z0-9_]*)\s*(?:\[\s*([^\]]*?)\s*\])?\s*$")


def parse_mapping(items) -> dict[str, str]:
    """``["their_name=count_fl", ...]`` -> ``{their_name: count_fl}``; InputError naming the item."""
    out = {}
    for it in items or ():
        if "=" not in it:
            raise InputError("--map", it, "LOGCOLUMN=COLUMN, e.g. enc_lf=count_fl")
        a, b = (s.strip() for s in it.split("=", 1))
        if b not in UNITS:
            raise InputError("--map", it, "a target column of the format: " + ", ".join(UNITS))
        out[a] = b
    return out


def unwrap_counts(raw: np.ndarray, bits: int) -> np.ndarray:
    """Cumulative counts from a counter of ``bits`` bits that wraps (16 or 32): each row's change
    taken modulo 2**bits into [-2**(bits-1), 2**(bits-1))."""
    raw = np.asarray(raw, dtype=np.int64)
    if len(raw) == 0:
        return raw
    m = 1 << bits
    d = (np.diff(raw) + m // 2) % m - m // 2
    return np.concatenate([[raw[0]], raw[0] + np.cumsum(d)])


def _counter_bits(col: np.ndarray) -> int:
    """16 when every value fits a 16-bit counter (signed or not) and a row changes by more than
    half its range (a wrap); else 32."""
    if len(col) > 1 and np.min(col) >= -32768 and np.max(col) <= 65535 and np.max(np.abs(np.diff(col))) > 32768:
        return 16
    return 32


def read_csv(path, mapping: Mapping[str, str] | None = None, ignore: tuple = (), counter_bits: int | None = None) -> RobotLog:
    """Read a real-robot CSV log (see the module docstring). ``mapping`` renames the file's
    columns (``{their name: format column}``; the unit still comes from the header); ``ignore``
    lists columns to skip; ``counter_bits`` 16 or 32 (None: detected per column)."""
    path = Path(path)
    mapping = dict(mapping or {})
    try:
        with open(path, newline="") as f:
            rows = list(csv.reader(f))
    except FileNotFoundError:
        raise InputError("log", str(path), "an existing CSV file", "no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError("log", str(path), "a readable CSV text file", str(exc)) from None
    if not rows:
        raise InputError("log", str(path), "a CSV file with a header row", "the file is empty")
    header = rows[0]
    cols: dict[str, tuple[int, float, str]] = {}
    for j, h in enumerate(header):
        m = _HEADER_RE.match(h)
        if not m:
            raise InputError(f"column {j + 1} header", h, "name [unit], e.g. 't [s]'", "row 1")
        name, unit = m.group(1), m.group(2)
        if name in ignore:
            continue
        target = mapping.get(name, name)
        if target not in UNITS:
            raise InputError(f"column {name!r}", h, "a column of the format (" + ", ".join(UNITS) +
                             "), --map NAME=COLUMN, or --ignore NAME", "unknown column, row 1")
        if unit is None:
            raise InputError(f"column {name!r}", h, f"a unit in brackets: one of {', '.join(UNITS[target])}",
                             "no unit, row 1")
        if unit not in UNITS[target]:
            raise InputError(f"column {name!r}", h, f"unit one of {', '.join(UNITS[target])}", "unknown unit, row 1")
        if target in cols:
            raise InputError(f"column {name!r}", h, f"one column for {target}", "given twice, row 1")
        cols[target] = (j, UNITS[target][unit], unit)
    for k in REQUIRED:
        if k not in cols:
            raise InputError(f"column {k!r}", None, f"a column '{k} [{'|'.join(UNITS[k])}]'", "missing")
    for g in GROUPS:
        have = [w for w in WHEELS if f"{g}_{w}" in cols]
        if have and len(have) != 4:
            miss = [f"{g}_{w}" for w in WHEELS if w not in have][0]
            raise InputError(f"column {miss!r}", None, f"all four {g}_fl .. {g}_rr or none", "missing")
        units = {cols[f"{g}_{w}"][2] for w in have}
        if len(units) > 1:
            raise InputError(f"columns {g}_fl .. {g}_rr", sorted(units), "one unit for the four wheels",
                             "units disagree, row 1")
    have_truth = [k for k in TRUTH if k in cols]
    if have_truth and len(have_truth) != 3:
        miss = [k for k in TRUTH if k not in cols][0]
        raise InputError(f"column {miss!r}", None, "x_true, y_true and theta_true together or none", "missing")
    if have_truth and cols["x_true"][2] != cols["y_true"][2]:
        raise InputError("columns x_true, y_true", [cols["x_true"][2], cols["y_true"][2]], "one unit", "units disagree, row 1")

    ncol = len(header)
    data = np.full((len(rows) - 1, len(cols)), np.nan)
    names = list(cols)
    dropped: list[dict] = []
    for i, row in enumerate(rows[1:]):
        rownum = i + 2
        if len(row) != ncol:
            raise InputError(f"row {rownum}", len(row), f"{ncol} cells (as the header)", "wrong number of cells")
        for k, name in enumerate(names):
            cell = row[cols[name][0]].strip()
            if cell == "" or cell.lower() in ("nan", "na", "null"):
                continue  # NaN: the row is dropped below
            try:
                data[i, k] = float(cell)
            except ValueError:
                raise InputError(f"column {name!r} row {rownum}", cell, "a number") from None
            if not math.isfinite(data[i, k]):
                data[i, k] = np.nan
    bad = ~np.all(np.isfinite(data), axis=1)
    for i in np.nonzero(bad)[0]:
        missing = [names[k] for k in range(len(names)) if not np.isfinite(data[i, k])]
        dropped.append({"row": int(i + 2), "columns": missing})
    data = data[~bad]
    rownums = np.nonzero(~bad)[0] + 2
    if len(data) < 2:
        raise InputError("log", str(path), "at least 2 rows with every column a number",
                         f"{len(data)} usable rows ({len(dropped)} dropped for NaN or empty cells)")
    col = {n: data[:, k] * cols[n][1] for k, n in enumerate(names)}
    t = col["t"]
    dt = np.diff(t)
    back = np.nonzero(dt <= 0)[0]
    if len(back):
        k = int(back[0]) + 1
        raise InputError(f"column 't' row {int(rownums[k])}", float(t[k]),
                         f"a time after the previous row's {t[k - 1]:.6g} s", "time goes backwards or repeats")
    med = float(np.median(dt))
    gaps = [{"row": int(rownums[k + 1]), "after_s": float(t[k]), "gap_s": float(dt[k])}
            for k in np.nonzero(dt >= GAP_FACTOR * med)[0]]
    counts = np.empty((len(t), 4), dtype=np.int64)
    bits_used = {}
    for i, w in enumerate(WHEELS):
        c = col[f"count_{w}"]
        if np.any(c != np.round(c)):
            k = int(np.nonzero(c != np.round(c))[0][0])
            raise InputError(f"column 'count_{w}' row {int(rownums[k])}", float(c[k]), "an integer count")
        c = c.astype(np.int64)
        bits = counter_bits or _counter_bits(c)
        if bits not in (16, 32):
            raise InputError("counter_bits", bits, "16 or 32")
        counts[:, i] = unwrap_counts(c, bits)
        bits_used[w] = bits
    def wheels(g):
        return np.stack([col[f"{g}_{w}"] for w in WHEELS], axis=1) if f"{g}_fl" in col else None
    duty = wheels("duty")
    if duty is not None and np.any(np.abs(duty) > 1.0 + 1e-9):
        i, j = (int(a[0]) for a in np.nonzero(np.abs(duty) > 1.0 + 1e-9))
        raise InputError(f"column 'duty_{WHEELS[j]}' row {int(rownums[i])}", float(duty[i, j]), "a duty in [-1, 1]")
    truth = np.stack([col[k] for k in TRUTH], axis=1) if have_truth else None
    report = {"rows": len(rows) - 1, "rows_used": int(len(t)), "dropped_rows": dropped, "gaps": gaps,
              "counter_bits": bits_used, "units": {n: cols[n][2] for n in names},
              "renamed": {a: b for a, b in mapping.items() if a in {m.group(1) for m in map(_HEADER_RE.match, header) if m}},
              "ignored": [n for n in ignore]}
    return RobotLog(t_s=t, counts=counts, gyro_radps=col["gyro_z"], duty=duty, voltage_v=wheels("voltage"),
                    current_a=wheels("current"), setpoint_radps=wheels("setpoint"),
                    battery_v=col.get("battery"), truth=truth, source=str(path), report=report)


def from_run_log(log: Mapping[str, np.ndarray], source: str = "", gyro: str = "gyro_raw") -> RobotLog:
    """A mecanav ``log.csv`` (SIL or PIL run, :mod:`mecanav.result` columns) as a RobotLog: the
    plant's true pose is the ground truth, ``gyro_raw`` (the reading before the master's bias
    correction) the gyro."""
    def w(prefix, scale=1.0):
        if not all(f"{prefix}_{x}" in log for x in WHEELS):
            return None
        a = np.stack([np.asarray(log[f"{prefix}_{x}"], dtype=float) for x in WHEELS], axis=1) * scale
        return a if np.all(np.isfinite(a)) else None
    g = np.asarray(log[gyro] if gyro in log and np.all(np.isfinite(log[gyro])) else log["gyro_rate"], dtype=float)
    truth = np.stack([np.asarray(log[k], dtype=float) for k in ("x", "y", "theta")], axis=1) if "x" in log else None
    report = {"rows": len(log["t"]), "rows_used": len(log["t"]), "dropped_rows": [], "gaps": []}
    if all(k in log for k in ("x_est", "y_est", "theta_est")):
        report["estimate"] = np.stack([np.asarray(log[k], dtype=float) for k in ("x_est", "y_est", "theta_est")], axis=1).tolist()
    return RobotLog(t_s=np.asarray(log["t"], dtype=float),
                    counts=np.stack([np.asarray(log[f"enc_{x}"]) for x in WHEELS], axis=1).astype(np.int64),
                    gyro_radps=g, duty=w("duty"), current_a=w("current"),
                    setpoint_radps=w("rpm_set", 2 * math.pi / 60), truth=truth, source=source, report=report)


def read_connect_log(path, counts_per_wheel_rad: float) -> RobotLog:
    """The telemetry CSV of ``mecanav connect --log``: the firmware reports wheel speeds, not
    counts, so the counts are rebuilt as the trapezoid integral of ``w_meas_*`` (x counts per
    wheel radian, rounded): good to the telemetry period's speed changes, not to the count. The
    gyro is the firmware's (bias removed); the firmware's pose goes to ``report["estimate"]``."""
    from .connect import TELEMETRY_CSV_COLUMNS

    path = Path(path)
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    header = rows[0]
    if tuple(header) != TELEMETRY_CSV_COLUMNS:
        raise InputError("log", str(path), "the columns of mecanav connect --log", "another header, row 1")
    data = []
    dropped = []
    for i, r in enumerate(rows[1:]):
        try:
            v = [float(x) for x in r]
        except ValueError:
            dropped.append({"row": i + 2, "columns": [h for h, x in zip(header, r) if not _isnum(x)]})
            continue
        if len(v) != len(header) or not all(math.isfinite(x) for x in v):
            dropped.append({"row": i + 2, "columns": [h for h, x in zip(header, v) if not math.isfinite(x)]})
            continue
        data.append(v)
    a = np.array(data, dtype=float).reshape(-1, len(header))
    col = {h: a[:, j] for j, h in enumerate(header)}
    t = col["t_ms"] * 1e-3
    if len(t) < 2:
        raise InputError("log", str(path), "at least 2 telemetry rows", f"{len(t)} usable rows")
    back = np.nonzero(np.diff(t) <= 0)[0]
    if len(back):
        raise InputError(f"column 't_ms' row {int(back[0]) + 3}", float(col["t_ms"][back[0] + 1]), "increasing times",
                         "time goes backwards or repeats")
    w = np.stack([col[f"w_meas_{x}"] for x in WHEELS], axis=1)
    ang = np.concatenate([np.zeros((1, 4)), np.cumsum(0.5 * (w[1:] + w[:-1]) * np.diff(t)[:, None], axis=0)])
    dt = np.diff(t)
    gaps = [{"row": int(k + 2), "after_s": float(t[k]), "gap_s": float(dt[k])}
            for k in np.nonzero(dt >= GAP_FACTOR * np.median(dt))[0]]
    return RobotLog(t_s=t - t[0], counts=np.round(ang * counts_per_wheel_rad).astype(np.int64), gyro_radps=col["gyro_radps"],
                    setpoint_radps=np.stack([col[f"w_set_{x}"] for x in WHEELS], axis=1), source=str(path),
                    report={"rows": len(rows) - 1, "rows_used": int(len(t)), "dropped_rows": dropped, "gaps": gaps,
                            "counts": "integrated from w_meas_* (mecanav connect --log has no counts)",
                            "gyro_column": "gyro_radps (bias removed by the firmware)",
                            "estimate": np.stack([col["x_m"], col["y_m"], col["theta_rad"]], axis=1).tolist()})


def _isnum(x: str) -> bool:
    try:
        float(x)
        return True
    except ValueError:
        return False


def read_any(path, mapping=None, ignore=(), counter_bits=None, run_log_gyro: str = "gyro_raw",
             counts_per_wheel_rad: float = 4 * 512 * 15 / (2 * math.pi)) -> RobotLog:
    """A real-robot CSV (header with units), a ``mecanav connect --log`` telemetry CSV, or a
    mecanav ``log.csv`` (header ``t,x,y,...``; its
    gyro column ``run_log_gyro``: ``gyro_raw`` as read, ``gyro_rate`` after the master's bias
    correction, as the master's odometry used it)."""
    path = Path(path)
    try:
        with open(path) as f:
            first = f.readline()
    except FileNotFoundError:
        raise InputError("log", str(path), "an existing CSV file", "no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError("log", str(path), "a readable CSV text file", str(exc)) from None
    names = [h.strip() for h in first.strip().split(",")]
    if names[:2] == ["host_t_s", "t_ms"]:
        return read_connect_log(path, counts_per_wheel_rad)
    if "[" not in first and "enc_fl" in names and "t" in names:
        from .outputs import read_log_csv

        lg = from_run_log(read_log_csv(path), source=str(path), gyro=run_log_gyro)
        lg.report["gyro_column"] = run_log_gyro
        return lg
    return read_csv(path, mapping, ignore, counter_bits)


def write_csv_text(lg: RobotLog) -> str:
    """A RobotLog in the real-robot format (the inverse of :func:`read_csv`)."""
    cols = [("t [s]", lg.t_s)] + [(f"count_{w} [count]", lg.counts[:, i]) for i, w in enumerate(WHEELS)]
    cols.append(("gyro_z [rad/s]", lg.gyro_radps))
    for name, arr in (("duty", lg.duty), ("current", lg.current_a), ("voltage", lg.voltage_v)):
        if arr is not None:
            cols += [(f"{name}_{w} [{'1' if name == 'duty' else 'A' if name == 'current' else 'V'}]", arr[:, i])
                     for i, w in enumerate(WHEELS)]
    if lg.truth is not None:
        cols += [("x_true [m]", lg.truth[:, 0]), ("y_true [m]", lg.truth[:, 1]), ("theta_true [rad]", lg.truth[:, 2])]
    lines = [",".join(c for c, _ in cols)]
    arrs = [np.asarray(a) for _, a in cols]
    for k in range(len(lg.t_s)):
        lines.append(",".join(str(int(a[k])) if a.dtype.kind in "iu" else repr(float(a[k])) for a in arrs))
    return "\n".join(lines) + "\n"
