"""Running jobs in worker processes, stoppable by a signal at any moment.

One implementation for every command that fans out (``mecanav paper``, ``mecanav bench``).

A signal must never raise inside :mod:`concurrent.futures` itself: an exception thrown between a
future's lock being taken and released leaves the lock held, the pool's manager thread then
blocks on it for ever, and so does ``shutdown`` and the interpreter's exit. So while
:func:`process_map` waits for results it asks :mod:`mecanav.cli`'s handler to *defer*: the handler
stops the worker processes at once and records the signal; the waiting loop (which wakes every
:data:`POLL_S`) sees it and raises the signal's exception from plain code, after dropping the
pool without waiting for it.
"""

from __future__ import annotations

import contextlib
import signal
from typing import Callable, Iterator, Sequence

POLL_S = 0.1  # the waiting loop looks for a deferred signal this often

_defer_depth = 0
_pending: int | None = None


@contextlib.contextmanager
def deferred_signals() -> Iterator[None]:
    """Inside: the CLI's signal handler records the signal (and stops the children) but does not
    raise; call :func:`raise_if_stopped` at safe points."""
    global _defer_depth
    _defer_depth += 1
    try:
        yield
    finally:
        _defer_depth -= 1


def deferring() -> bool:
    return _defer_depth > 0


def record_signal(signum: int) -> None:
    global _pending
    if _pending is None:
        _pending = signum


def clear() -> None:
    """Forget a recorded signal (the CLI calls it when it installs its handlers)."""
    global _pending
    _pending = None


def stop_exception(signum: int) -> KeyboardInterrupt:
    from .errors import Terminated

    return KeyboardInterrupt() if signum == signal.SIGINT else Terminated(signum)


def raise_if_stopped() -> None:
    """Raise the recorded signal's exception (KeyboardInterrupt for SIGINT, Terminated else)."""
    if _pending is not None:
        raise stop_exception(_pending)


def _ignore_sigint() -> None:
    # Ctrl-C reaches the whole process group; a worker dying of KeyboardInterrupt would leave the
    # pool waiting. The main process stops its workers itself.
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def process_map(fn: Callable, jobs: Sequence, workers: int, on_done: Callable | None = None) -> list:
    """``[fn(j) for j in jobs]`` in up to ``workers`` processes (``fn`` and the jobs picklable);
    results in job order. ``on_done(result)`` is called in this process as each job finishes
    (progress bars). One worker, or one job: runs here, no process started."""
    if workers <= 1 or len(jobs) <= 1:
        out = []
        for j in jobs:
            out.append(fn(j))
            if on_done is not None:
                on_done(out[-1])
        return out

    import concurrent.futures as cf

    results: list = [None] * len(jobs)
    ex = cf.ProcessPoolExecutor(max_workers=min(workers, len(jobs)), initializer=_ignore_sigint)
    futs: dict = {}
    try:
        with deferred_signals():
            futs = {ex.submit(fn, j): n for n, j in enumerate(jobs)}
            waiting = set(futs)
            while waiting:
                raise_if_stopped()
                done, waiting = cf.wait(waiting, timeout=POLL_S, return_when=cf.FIRST_COMPLETED)
                raise_if_stopped()
                for f in done:
                    results[futs[f]] = f.result()
                    if on_done is not None:
                        on_done(results[futs[f]])
    except BaseException as exc:
        procs = list((getattr(ex, "_processes", None) or {}).values())
        for p in procs:
            with contextlib.suppress(Exception):
                p.terminate()
        # Let the pool's manager thread finish marking the futures of its dead workers before any
        # future is cancelled here: both at once kill that thread with InvalidStateError (CPython
        # 3.11), printed as a traceback. It ends within moments once the workers are gone.
        mgr = getattr(ex, "_executor_manager_thread", None)
        if mgr is not None and procs:
            mgr.join(1.0)
        ex.shutdown(wait=False, cancel_futures=True)
        for p in procs:
            with contextlib.suppress(Exception):
                p.join(1.0)
        if _pending is not None and not isinstance(exc, KeyboardInterrupt):
            # the workers died because a signal stopped them: report the signal, not the pool
            raise stop_exception(_pending) from None
        raise
    ex.shutdown(wait=True)
    return results
