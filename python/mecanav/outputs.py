"""Writing a run to disk: ``metrics.json``, ``log.csv``, PNG plots and an MCAP file for Foxglove.

All of a run's files appear at once or not at all. :class:`AtomicDir` builds the output in a
hidden temporary directory beside the destination (same file system), fsyncs every file and the
directory, then swaps it into place with one ``rename``. If anything fails or the user presses
Ctrl-C before the swap, the temporary directory is removed and the destination is untouched; after
a hard crash (power, SIGKILL) at worst a hidden ``.NAME.tmp-*`` directory is left in the parent,
never a half-written file in the destination.

The destination must be new, empty, or a previous mecanav output (it has the marker file
``.mecanav-output``): an existing directory of someone else's files is never replaced. A
previous output that is read-only (its folder or one below it lacks the owner's write bit) is
refused by name before anything runs. A destination given as a symbolic link is written into the
link's target (the link itself stays and keeps pointing there). A file system error while writing
(disk full, permissions) is a :class:`~mecanav.errors.OutputError` naming the option and the file;
the previous output stays.

While a process writes, it holds an ``flock`` on its temporary directory; temporary
directories of the same destination that no live process holds (left by SIGKILL or a power cut)
and older than :data:`STALE_AGE_S` are removed by the next write to that destination. The same
holds for :func:`work_dir`, the scratch folders of ``mecanav pil`` in the system's temporary
directory.
"""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import errno
import fcntl
import io
import json
import os
import re
import shutil
import stat
import tempfile
import time
from pathlib import Path

import numpy as np

from . import analysis
from .errors import InputError, MecanavError, OutputError

MARKER = ".mecanav-output"
_RENAME_EXCHANGE = 2  # linux/fs.h
STALE_AGE_S = 60.0  # an unlocked temporary directory older than this is a crashed run's leftover
WORK_PREFIX = "mecanav-"  # work_dir(): mecanav-<what>-<pid>-XXXXXXXX in the temporary directory


def _lock(path: Path) -> int | None:
    """An fd holding an exclusive flock on the directory ``path``; None if another process holds it."""
    fd = os.open(path, os.O_RDONLY | os.O_DIRECTORY | os.O_NOFOLLOW)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        return None
    except BaseException:
        os.close(fd)
        raise
    return fd


def _rmtree(path: Path) -> None:
    """Remove a tree we own, read-only folders in it included."""
    def onerror(fn, p, exc_info):
        try:
            os.chmod(os.path.dirname(p), 0o700)
            if os.path.isdir(p) and not os.path.islink(p):
                os.chmod(p, 0o700)
                shutil.rmtree(p, ignore_errors=True)
            else:
                os.unlink(p)
        except OSError:
            pass

    shutil.rmtree(path, onerror=onerror)


def clean_stale(parent: Path, pattern: "str | re.Pattern", min_age_s: float = STALE_AGE_S) -> list[Path]:
    """Remove the directories in ``parent`` whose name matches ``pattern`` (a regular expression)
    that no process holds locked and that are older than ``min_age_s``; returns them."""
    rx = re.compile(pattern) if isinstance(pattern, str) else pattern
    removed = []
    try:
        names = os.listdir(parent)
    except OSError:
        return removed
    now = time.time()
    for name in names:
        if not rx.fullmatch(name):
            continue
        p = Path(parent) / name
        try:
            st = p.lstat()
            if not stat.S_ISDIR(st.st_mode) or now - st.st_mtime < min_age_s:
                continue
            fd = _lock(p)
        except OSError:
            continue
        if fd is None:
            continue  # a live run holds it
        try:
            _rmtree(p)
            removed.append(p)
        except OSError:
            pass
        finally:
            os.close(fd)
    return removed


@contextlib.contextmanager
def work_dir(what: str):
    """A scratch directory ``mecanav-<what>-<pid>-XXXXXXXX`` in the temporary directory, locked
    while in use and removed on exit; unlocked ones older than :data:`STALE_AGE_S` (crashed runs)
    are removed first."""
    root = Path(tempfile.gettempdir())
    clean_stale(root, rf"{re.escape(WORK_PREFIX + what)}-\d+-[a-z0-9_]{{8}}")
    d = Path(tempfile.mkdtemp(prefix=f"{WORK_PREFIX}{what}-{os.getpid()}-", dir=root))
    fd = _lock(d)
    try:
        yield d
    finally:
        try:
            _rmtree(d)
        finally:
            if fd is not None:
                os.close(fd)


def _fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY | os.O_DIRECTORY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _exchange(a: Path, b: Path) -> bool:
    """Atomically swap two existing paths (Linux renameat2 RENAME_EXCHANGE). False if unsupported."""
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
        fn = libc.renameat2
    except (OSError, AttributeError):
        return False
    AT_FDCWD = -100
    rc = fn(AT_FDCWD, os.fsencode(a), AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE)
    if rc == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.EINVAL, errno.ENOSYS, errno.EOPNOTSUPP):
        return False
    raise OSError(err, os.strerror(err), str(b))


def _read_only_dir(top: Path) -> Path | None:
    """The first folder in ``top`` (itself included) without the owner's write bit, or None."""
    for d, dirs, _ in os.walk(top):
        try:
            if not os.lstat(d).st_mode & stat.S_IWUSR or not os.access(d, os.W_OK):
                return Path(d)
        except OSError:
            return Path(d)
    return None


def check_destination(out_dir, option: str = "--out") -> Path:
    """Validate an output directory before any work is done; returns it as an absolute Path
    (a symbolic link resolved to its target)."""
    out = Path(out_dir).expanduser().absolute()
    if out.is_symlink():
        out = out.resolve()  # write into the link's target; the link stays and keeps working
    if out.exists():
        if not out.is_dir():
            raise InputError(option, str(out_dir), "a directory path (this is an existing file)")
        if any(out.iterdir()) and not (out / MARKER).exists():
            raise InputError(option, str(out_dir),
                             "a new or empty directory, or one mecanav wrote before "
                             "(it is not empty and has no .mecanav-output marker)")
        ro = _read_only_dir(out)
        if ro is not None:
            raise InputError(option, str(out_dir), "a previous output that may be replaced",
                             f"{ro} is read-only; make it writable (chmod -R u+w) or choose another {option}")
    parent = out.parent
    while not parent.exists() and not parent.is_symlink():
        parent = parent.parent
    if not parent.is_dir():
        raise InputError(option, str(out_dir), "a path whose folders are directories",
                         f"{parent} is a file, not a directory")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise InputError(option, str(out_dir), "a directory under a writable parent")
    return out


class AtomicDir:
    """Context manager: a temporary directory that replaces ``dest`` on a clean exit.

    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp()) / "out"
    >>> with AtomicDir(d) as tmp:
    ...     write_text(tmp / "a.txt", "hello")
    >>> (d / "a.txt").read_text()
    'hello'
    """

    def __init__(self, dest, option: str = "--out"):
        self.option = option
        self.dest = check_destination(dest, option)
        self.tmp: Path | None = None
        self._fd: int | None = None

    def __enter__(self) -> Path:
        try:
            self.dest.parent.mkdir(parents=True, exist_ok=True)
            prefix = f".{self.dest.name}.tmp-"
            clean_stale(self.dest.parent, re.escape(prefix) + r".+")
            self.tmp = Path(tempfile.mkdtemp(prefix=prefix, dir=self.dest.parent))
            self._fd = _lock(self.tmp)
        except OSError as exc:
            raise self._error(exc) from exc
        return self.tmp

    def _error(self, exc: OSError) -> OutputError:
        what = exc.strerror or str(exc)
        where = exc.filename or self.dest
        return OutputError(f"{self.option} {self.dest}: could not write {where}: {what}"
                           + ("; the previous output is unchanged" if self.dest.exists() else ""))

    def _drop(self) -> None:
        try:
            if self.tmp is not None and os.path.lexists(self.tmp):
                _rmtree(self.tmp)
        finally:
            if self._fd is not None:
                os.close(self._fd)
                self._fd = None

    def __exit__(self, exc_type, exc, tb) -> bool:
        assert self.tmp is not None
        if exc_type is not None:
            self._drop()
            if isinstance(exc, OSError) and not isinstance(exc, MecanavError):
                raise self._error(exc) from exc
            return False
        try:
            self._commit()
        except OSError as e:
            self._drop()
            raise self._error(e) from e
        except BaseException:
            self._drop()
            raise
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None
        return False

    def _commit(self) -> None:
        tmp, dest = self.tmp, self.dest
        write_text(tmp / MARKER, "written by mecanav; this directory may be replaced by the next run\n")
        _fsync_dir(tmp)
        os.chmod(tmp, 0o755 & ~_umask())
        if dest.exists():
            check_destination(dest)  # still ours (it may have changed while we ran)
            if _exchange(tmp, dest):
                old = tmp  # after the swap the old contents live at the temporary name
            else:
                old = dest.parent / (tmp.name + ".old")
                os.rename(dest, old)
                os.rename(tmp, dest)
            _fsync_dir(dest.parent)
            self.tmp = old  # only the old contents remain to be removed (by _rmtree, or _drop)
            _rmtree(old)
        else:
            os.rename(tmp, dest)
            _fsync_dir(dest.parent)


def _umask() -> int:
    m = os.umask(0)
    os.umask(m)
    return m


def _write_bytes(path: Path, data: bytes) -> None:
    with open(path, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())


def write_text(path: Path, text: str) -> None:
    """Write a text file and fsync it (used inside an :class:`AtomicDir`)."""
    _write_bytes(Path(path), text.encode())


def write_json(path: Path, obj) -> None:
    write_text(path, json.dumps(analysis.finite_or_none(obj), indent=2, sort_keys=False) + "\n")


_BARE_KEY = __import__("re").compile(r"^[A-Za-z0-9_-]+$")


def _toml_key(k) -> str:
    k = str(k)
    return k if _BARE_KEY.match(k) else _toml_str(k)


def _toml_str(v: str) -> str:
    """A TOML basic string: every character as itself (non-BMP ones included), except the quote,
    the backslash and control characters, which are escaped."""
    out = []
    for ch in v:
        o = ord(ch)
        if ch == '"':
            out.append('\\"')
        elif ch == "\\":
            out.append("\\\\")
        elif o < 0x20 or o == 0x7F:
            out.append({8: "\\b", 9: "\\t", 10: "\\n", 12: "\\f", 13: "\\r"}.get(o, f"\\u{o:04X}"))
        elif 0xD800 <= o <= 0xDFFF:
            raise InputError("name", v, "text without lone surrogate code points (not Unicode scalar values)")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def _toml_value(v) -> str:
    if isinstance(v, (bool, np.bool_)):
        return "true" if v else "false"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        f = float(v)
        return "nan" if f != f else ("inf" if f == float("inf") else "-inf" if f == -float("inf") else repr(f))
    if isinstance(v, str):
        return _toml_str(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_toml_key(k)} = {_toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(f"no TOML form for {v!r}")


def _is_table_array(v) -> bool:
    return isinstance(v, (list, tuple)) and len(v) > 0 and all(isinstance(x, dict) for x in v)


def toml_text(d: dict) -> str:
    """A dict of the shape of a scenario file as TOML: top-level keys, then one ``[table]`` per
    dict (deeper dicts inline), arrays of tables as ``[[table.key]]``. ``tomllib`` reads it back
    to the same dict."""
    lines = [f"{_toml_key(k)} = {_toml_value(v)}" for k, v in d.items() if not isinstance(v, dict)]
    for name, t in d.items():
        if not isinstance(t, dict):
            continue
        lines += ["", f"[{_toml_key(name)}]"]
        lines += [f"{_toml_key(k)} = {_toml_value(v)}" for k, v in t.items() if not _is_table_array(v)]
        for k, arr in t.items():
            if _is_table_array(arr):
                for item in arr:
                    lines += ["", f"[[{_toml_key(name)}.{_toml_key(k)}]]"]
                    lines += [f"{_toml_key(a)} = {_toml_value(b)}" for a, b in item.items()]
    return "\n".join(lines) + "\n"


CSV_CHUNK_ROWS = 4096  # rows formatted at a time: the CSV never exists whole in memory


def write_log_csv(f, log: dict) -> None:
    """Write the log as CSV to the text stream ``f``: header line, then one row per position-loop
    tick, formatted :data:`CSV_CHUNK_ROWS` rows at a time.

    Integer columns (cumulative encoder counts, slip flags) are written as integers; floats with
    17 significant digits so that reading the file back gives the same doubles.
    """
    cols = analysis.column_order(log)
    n = len(np.asarray(log["t"]))
    f.write(",".join(cols) + "\n")
    if n == 0:
        return
    fmts = []
    arrays = []
    for c in cols:
        a = np.asarray(log[c])
        if a.shape != (n,):
            raise ValueError(f"log column {c} has shape {a.shape}, expected ({n},)")
        integer = analysis.is_integer_column(c) or a.dtype.kind in "iub"
        arrays.append((a, np.int64 if integer else float))
        fmts.append("%d" if integer else "%.17g")
    for i0 in range(0, n, CSV_CHUNK_ROWS):
        i1 = min(n, i0 + CSV_CHUNK_ROWS)
        table = np.empty((i1 - i0, len(cols)), dtype=object)
        for j, (a, dt) in enumerate(arrays):
            table[:, j] = a[i0:i1].astype(dt)
        np.savetxt(f, table, fmt=fmts, delimiter=",")


def log_csv_text(log: dict) -> str:
    """The log as CSV text (see :func:`write_log_csv`)."""
    buf = io.StringIO()
    write_log_csv(buf, log)
    return buf.getvalue()


def read_log_csv(path) -> dict:
    """Read a ``log.csv`` written by :func:`log_csv_text` back into a dict of numpy arrays."""
    with open(path) as f:
        header = f.readline().strip().split(",")
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    out = {}
    for j, c in enumerate(header):
        col = data[:, j] if data.size else np.empty(0)
        out[c] = col.astype(np.int64) if analysis.is_integer_column(c) else col
    return out


def _wheels(log: dict, prefix: str) -> list[np.ndarray]:
    return [np.asarray(log[f"{prefix}_{w}"]) for w in analysis.WHEELS]


def run_figures(log: dict, name: str = "") -> dict:
    """The four run plots as ``{filename: Figure}`` (route, position error, wheel speeds, slip)."""
    from . import plots

    t = np.asarray(log["t"])
    sfx = f" - {name}" if name else ""
    return {
        "route.png": plots.route(log["x"], log["y"], log["x_est"], log["y_est"], log["x_ref"],
                                 log["y_ref"], title=f"route: true vs estimated vs reference{sfx}"),
        "position_error.png": plots.position_error(t, analysis.tracking_error_m(log),
                                                   analysis.odometry_error_m(log),
                                                   title=f"position error{sfx}"),
        "wheel_speeds.png": plots.wheel_speeds(t, _wheels(log, "rpm_set"), _wheels(log, "rpm_meas"),
                                               title=f"wheel speed: setpoint vs measured{sfx}"),
        "slip.png": plots.slip(t, _wheels(log, "slip_true"), _wheels(log, "slip_flag"),
                               title=f"contact slip per wheel{sfx}"),
    }


def write_figures(directory: Path, figures: dict) -> None:
    from . import plots

    for fname, fig in figures.items():
        with open(directory / fname, "wb") as f:
            plots.save_png(fig, f)
            f.flush()
            os.fsync(f.fileno())


def run_info(result, mode=None, seed=None, source=None) -> dict:
    """What identifies a run: scenario source/name, controller mode, seed, mecanav version."""
    from . import __version__

    sc = getattr(result, "scenario", None)
    info = {"mecanav_version": __version__}
    if source is not None:
        info["scenario_file"] = str(source)
    for attr in ("name", "path"):
        v = getattr(sc, attr, None) if sc is not None and not isinstance(sc, dict) else None
        if v is not None and not callable(v):
            info[f"scenario_{attr}"] = str(v)
    for key, val in (("mode", mode), ("seed", seed)):
        v = val
        if v is None and sc is not None:
            v = sc.get(key) if isinstance(sc, dict) else getattr(sc, key, None)
        if v is not None and not callable(v):
            info[key] = v if isinstance(v, (int, float, str, bool)) else str(v)
    return info


def scenario_toml_text(sc) -> str:
    """The scenario as run, for ``DIR/scenario.toml``: every default filled in. A robot given as
    a file is written as an inline table of all its parameters, so that a rerun from any folder,
    on another machine or after the file changed uses the same robot (a shipped robot's name,
    ``robots/<name>.toml``, stays a name: it means the same file from any folder)."""
    d = sc.to_dict()
    head = "# the scenario of this run, every default filled in\n"
    params = getattr(sc, "robot_params", None)
    src = d.get("robot")
    if params is not None and isinstance(src, str) and (src.endswith(".toml") or "/" in src):
        head += f"# robot: {_toml_str(src)}, written out below with every parameter\n"
        d["robot"] = params
    return head + toml_text(d)


def write_run_files(directory: Path, result, *, plots: bool = True, mcap: bool = True,
                    info: dict | None = None, name: str = "", ros2: bool = False,
                    wpilog: bool = False) -> list[str]:
    """Write a run's files into an existing directory (no atomicity here; see :func:`write_run`).
    ``ros2``: also the ROS 2 bag ``ros2/`` (:mod:`mecanav.ros2bag`); ``wpilog``: also
    ``run.wpilog`` (:mod:`mecanav.wpilog`)."""
    directory = Path(directory)
    metrics = dict(result.metrics)
    if info:
        metrics["run"] = info
    write_json(directory / "metrics.json", metrics)
    with open(directory / "log.csv", "w", encoding="utf-8", newline="") as f:
        write_log_csv(f, result.log)
        f.flush()
        os.fsync(f.fileno())
    written = ["metrics.json", "log.csv"]
    sc = getattr(result, "scenario", None)
    if sc is not None and hasattr(sc, "to_dict"):
        # the scenario as run (defaults filled in, --mode/--seed applied): `mecanav run` reruns it
        write_text(directory / "scenario.toml", scenario_toml_text(sc))
        written.append("scenario.toml")
    if plots:
        figs = run_figures(result.log, name)
        write_figures(directory, figs)
        written += list(figs)
    if mcap:
        from . import foxglove

        _write_bytes(directory / "run.mcap", foxglove.mcap_bytes(result.log, info or {}))
        written.append("run.mcap")
    if ros2 or wpilog:
        from . import exports

        written += exports.write_exports(directory, result.log, getattr(result, "scenario", None),
                                         ros2=ros2, wpilog=wpilog, info=info)
    return written


def write_run(out_dir, result, *, plots: bool = True, mcap: bool = True, info: dict | None = None,
              name: str = "", ros2: bool = False, wpilog: bool = False) -> Path:
    """Write a run into ``out_dir`` atomically (all files or none); returns the directory."""
    with AtomicDir(out_dir) as tmp:
        write_run_files(tmp, result, plots=plots, mcap=mcap, info=info, name=name, ros2=ros2, wpilog=wpilog)
    return Path(out_dir)
