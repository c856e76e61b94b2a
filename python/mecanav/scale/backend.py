"""Where the runs run: a Dask cluster — by default a local one on this machine's cores, or an
existing one given as ``--scheduler tcp://HOST:PORT``.

Tasks are plain functions of picklable arguments (:func:`mecanav.scale.points.run_point`, the
paper's jobs); a worker needs only the installed mecanav package. :meth:`Backend.map` returns the
results in input order, calls ``on_done`` as each finishes (progress bars), and is stoppable by a
signal at any moment: it waits with the CLI's signals deferred (:mod:`mecanav.workers`), cancels
what is left and raises the signal's exception.
"""

from __future__ import annotations

import logging
import os
import re
from typing import Callable, Sequence

from .. import workers as _workers
from ..errors import InputError, MecanavError

CONNECT_TIMEOUT_S = 10.0
WAIT_S = 0.2  # longest wait before looking for a deferred signal
_ADDRESS = re.compile(r"^tcp://(?P<host>[A-Za-z0-9_.\-]+|\[[0-9A-Fa-f:]+\]):(?P<port>[0-9]{1,5})$")


def check_scheduler(value: str | None) -> str | None:
    """``None``/``"local"`` (a local cluster) or ``tcp://HOST:PORT``; else InputError naming --scheduler."""
    if value is None or value == "local":
        return None
    m = _ADDRESS.match(str(value))
    if not m or not 1 <= int(m.group("port")) <= 65535:
        raise InputError("--scheduler", value, "'local' or a Dask scheduler address tcp://HOST:PORT (port 1..65535)")
    return str(value)


class Backend:
    """A connected Dask client (and the local cluster it owns, if any)."""

    def __init__(self, client, cluster, address: str | None):
        self.client = client
        self.cluster = cluster
        self.address = address  # None: the local cluster

    @property
    def n_workers(self) -> int:
        return len(self.client.scheduler_info(n_workers=-1).get("workers", {}))

    def describe(self) -> str:
        where = self.address or "a local Dask cluster"
        return f"{where} ({self.n_workers} workers)"

    def map(self, fn: Callable, items: Sequence, on_done: Callable | None = None) -> list:
        items = list(items)
        if not items:
            return []
        futs = self.client.map(fn, items, pure=False)
        index = {f.key: n for n, f in enumerate(futs)}
        results: list = [None] * len(items)
        pending = list(futs)
        from distributed import wait as _wait

        try:
            with _workers.deferred_signals():
                while pending:
                    _workers.raise_if_stopped()
                    try:  # wakes as soon as one finishes; the timeout lets a deferred signal through
                        _wait(pending, timeout=WAIT_S, return_when="FIRST_COMPLETED")
                    except TimeoutError:
                        pass
                    _workers.raise_if_stopped()
                    still, done = [], []
                    for f in pending:
                        (done if f.done() else still).append(f)
                    for f in done:
                        results[index[f.key]] = f.result()  # a task's exception is raised here
                        if on_done is not None:
                            on_done(results[index[f.key]])
                    pending = still
        except BaseException:
            try:
                self.client.cancel(pending)
            except Exception:  # noqa: BLE001 - the cluster may be gone already (a signal stopped it)
                pass
            raise
        return results

    def close(self) -> None:
        for obj in (self.client, self.cluster):
            if obj is not None:
                try:
                    obj.close()
                except Exception:  # noqa: BLE001 - closing a cluster whose workers a signal stopped
                    pass

    def __enter__(self) -> "Backend":
        return self

    def __exit__(self, exc_type, exc, tb) -> bool:
        if exc_type is not None and issubclass(exc_type, KeyboardInterrupt):
            # a signal: its handler stopped our worker processes already; closing would wait on them
            return False
        self.close()
        return False


class LazyBackend:
    """A :class:`Backend` opened on the first :meth:`map` that has work: a rerun whose runs are
    all stored starts no cluster."""

    def __init__(self, scheduler: str | None, jobs: int | None):
        self.scheduler = check_scheduler(scheduler)
        self.jobs = jobs
        self._be: Backend | None = None

    def _open(self) -> Backend:
        if self._be is None:
            self._be = open_backend(self.scheduler, self.jobs)
        return self._be

    def describe(self) -> str:
        if self._be is None:
            return self.scheduler or f"a local Dask cluster ({self.jobs or os.cpu_count()} workers)"
        return self._be.describe()

    def map(self, fn: Callable, items: Sequence, on_done: Callable | None = None) -> list:
        if not items:
            return []
        return self._open().map(fn, items, on_done)

    def close(self) -> None:
        if self._be is not None:
            self._be.close()

    __enter__ = Backend.__enter__
    __exit__ = Backend.__exit__


def open_backend(scheduler: str | None = None, jobs: int | None = None,
                 timeout_s: float = CONNECT_TIMEOUT_S) -> Backend:
    """Connect to ``scheduler`` (``tcp://HOST:PORT``), or start a local cluster of ``jobs``
    single-threaded worker processes (default: this machine's cores). An address that does not
    answer within ``timeout_s`` is a :class:`MecanavError` naming it, raised before any run."""
    address = check_scheduler(scheduler)
    if jobs is not None and not (isinstance(jobs, int) and 1 <= jobs <= 1024):
        raise InputError("--jobs", jobs, "an integer 1..1024")
    import dask
    from distributed import Client, LocalCluster

    # worker processes, not threads: the SIL holds its state in C; no dashboard, quiet logs.
    # Dask starts its workers with MALLOC_TRIM_THRESHOLD_=65536, which makes glibc hand memory
    # back after every run's log arrays: measured 20-30 % slower SIL runs. Keep its other settings.
    env = {k: v for k, v in (dask.config.get("distributed.nanny.pre-spawn-environ", {}) or {}).items()
           if k != "MALLOC_TRIM_THRESHOLD_"}
    dask.config.set({"distributed.worker.daemon": False, "logging.distributed": "error",
                     "distributed.nanny.pre-spawn-environ": env})
    for name in ("distributed", "distributed.scheduler", "distributed.worker", "distributed.nanny",
                 "distributed.core", "distributed.comm"):
        logging.getLogger(name).setLevel(logging.ERROR)
    if address is None:
        n = jobs or os.cpu_count() or 1
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=":0",
                               silence_logs=logging.ERROR)
        return Backend(Client(cluster), cluster, None)
    try:
        client = Client(address, timeout=f"{timeout_s}s")
        client.wait_for_workers(1, timeout=timeout_s)
    except Exception as exc:  # noqa: BLE001 - any failure to connect (a signal is no Exception)
        raise MecanavError(f"--scheduler {address}: no Dask scheduler with a worker answered within "
                           f"{timeout_s:g} s ({type(exc).__name__}: {exc})") from None
    return Backend(client, None, address)
