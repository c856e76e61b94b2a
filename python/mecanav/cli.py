"""The ``mecanav`` command: a thin layer over the library functions.

Every module in :mod:`mecanav.commands` is one subcommand. It defines ``NAME`` (the subcommand),
``HELP`` (one line for ``mecanav --help``), ``add_arguments(parser)`` and ``run(args) -> int``.
Adding a command means adding a module; nothing here changes.

Signals: SIGTERM, SIGINT and SIGHUP stop any command the same way. The handler first stops every
process the command started (SIGTERM to all of them, SIGKILL to what is left after
:data:`CHILD_GRACE_S`), then raises :class:`Terminated` (for SIGINT: ``KeyboardInterrupt``) in
the main thread so that every ``finally`` and context manager runs: temporary folders are removed
and an output being written is dropped, the previous output stays. Further signals during that
clean-up are ignored. Exit status 128 + the signal number (130 for SIGINT, 143 for SIGTERM).
"""

from __future__ import annotations

import argparse
import importlib
import os
import pkgutil
import signal
import sys
import time

from . import commands as _commands
from . import workers as _workers
from .errors import MecanavError, Terminated

CHILD_GRACE_S = 1.0  # children get this long to exit on SIGTERM before SIGKILL
_SIGNALS = (signal.SIGTERM, signal.SIGINT, signal.SIGHUP)


_main_pid: int | None = None
_stopping = False


def _process_table() -> dict[int, list[tuple[int, bytes]]]:
    """{ppid: [(pid, state), ...]} from /proc (Linux)."""
    table: dict[int, list[tuple[int, bytes]]] = {}
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            with open(f"/proc/{d}/stat", "rb") as f:
                s = f.read()
        except OSError:
            continue
        rest = s[s.rfind(b")") + 2:].split()
        table.setdefault(int(rest[1]), []).append((int(d), rest[0]))
    return table


def descendants(pid: int | None = None) -> list[int]:
    """Every live (not zombie) process below ``pid`` (default: this one)."""
    table = _process_table()
    out: list[int] = []
    stack = [os.getpid() if pid is None else pid]
    while stack:
        for child, state in table.get(stack.pop(), []):
            if state != b"Z":
                out.append(child)
            stack.append(child)
    return out


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat", "rb") as f:
            s = f.read()
    except OSError:
        return False
    return s[s.rfind(b")") + 2:].split()[0] != b"Z"


def _spared() -> set[int]:
    """multiprocessing's resource tracker: it ends by itself once this process is gone; killed
    first, it is relaunched by the dying workers and prints their clean-up as tracebacks."""
    rt = sys.modules.get("multiprocessing.resource_tracker")
    pid = getattr(getattr(rt, "_resource_tracker", None), "_pid", None)
    return {pid} if pid else set()


def stop_children(grace_s: float = CHILD_GRACE_S) -> None:
    """SIGTERM to every descendant, then SIGKILL to those still alive after ``grace_s``."""
    spared = _spared()
    kids = [p for p in descendants() if p not in spared]
    for pid in kids:
        try:
            os.kill(pid, signal.SIGTERM)
        except OSError:
            pass
    t_end = time.monotonic() + grace_s
    while time.monotonic() < t_end:
        kids = [p for p in kids if _alive(p)]
        if not kids:
            return
        time.sleep(0.01)
    for pid in kids + [p for p in descendants() if p not in spared]:
        try:
            os.kill(pid, signal.SIGKILL)
        except OSError:
            pass


def _wait_for_pools(timeout_s: float = CHILD_GRACE_S) -> None:
    """Let every process pool whose workers were stopped finish marking its futures broken
    before the main thread unwinds: CPython 3.11's pool manager thread dies of InvalidStateError
    when the main thread cancels a future at the same moment, and the pool's queue thread then
    blocks the interpreter's exit."""
    mod = sys.modules.get("concurrent.futures.process")
    threads = list(getattr(mod, "_threads_wakeups", {}).keys()) if mod is not None else []
    t_end = time.monotonic() + timeout_s
    for t in threads:
        t.join(max(0.0, t_end - time.monotonic()))


def _on_signal(signum, frame) -> None:
    global _stopping
    if os.getpid() != _main_pid:  # a forked worker inherited this handler: die as by default
        signal.signal(signum, signal.SIG_DFL)
        os.kill(os.getpid(), signum)
        return
    if _stopping:
        return
    _stopping = True
    if _workers.deferring():
        # inside a worker pool's wait (see mecanav.workers): raising here could leave one of the
        # pool's locks held; stop the workers, let the waiting loop raise
        _workers.record_signal(signum)
        stop_children()
        return
    stop_children()
    _wait_for_pools()
    if signum == signal.SIGINT:
        raise KeyboardInterrupt
    raise Terminated(signum)


def install_signal_handlers() -> dict:
    """SIGTERM/SIGINT/SIGHUP -> stop the children, then raise in the main thread (see above).
    Returns the previous handlers (for :func:`restore_signal_handlers`); nothing outside the
    main thread."""
    global _main_pid, _stopping
    import threading

    if threading.current_thread() is not threading.main_thread():
        return {}
    _main_pid = os.getpid()
    _stopping = False
    _workers.clear()
    old = {}
    for s in _SIGNALS:
        if s == signal.SIGHUP and signal.getsignal(s) == signal.SIG_IGN:
            continue  # started under nohup: keep ignoring hang-ups
        old[s] = signal.signal(s, _on_signal)
    return old


def restore_signal_handlers(old: dict) -> None:
    for s, h in old.items():
        signal.signal(s, h)


def _command_modules():
    mods = []
    for info in sorted(pkgutil.iter_modules(_commands.__path__), key=lambda i: i.name):
        if info.name.startswith("_"):
            continue
        mods.append(importlib.import_module(f"{_commands.__name__}.{info.name}"))
    return mods


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="mecanav", description="mecanum navigation stack: simulation and tooling")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for mod in _command_modules():
        p = sub.add_parser(mod.NAME, help=mod.HELP, description=mod.HELP)
        mod.add_arguments(p)
        p.set_defaults(func=mod.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    old = install_signal_handlers()
    try:
        return _main(argv)
    finally:
        restore_signal_handlers(old)


def _main(argv: list[str] | None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except MecanavError as exc:
        print(f"mecanav {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except Terminated as exc:
        print(f"mecanav {args.command}: stopped by {signal.Signals(exc.signum).name}", file=sys.stderr)
        return 128 + exc.signum
    except KeyboardInterrupt:
        print(f"mecanav {args.command}: interrupted", file=sys.stderr)
        return 130
    except OSError as exc:  # the file system refused (disk full, permissions, a path that went away)
        where = f" ({exc.filename})" if exc.filename else ""
        print(f"mecanav {args.command}: error: {exc.strerror or exc}{where}", file=sys.stderr)
        return 2


def console_main() -> None:
    """The ``mecanav`` executable. After a signal, once the command's own clean-up has run, the
    process ends at once: nothing a library left running (a pool's thread) can hold up the exit."""
    rc = main()
    if _stopping:
        for f in (sys.stdout, sys.stderr):
            try:
                f.flush()
            except (OSError, ValueError):
                pass
        os._exit(rc)
    sys.exit(rc)


if __name__ == "__main__":
    console_main()
