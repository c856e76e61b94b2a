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
from .result import EXTRA_COLUMNS, LOG_COLUMNS, WHEELS, RunResult

MODES = _scenario.MODES
MODE_ENUM = {
    "open": "MNS_MODE_OPEN",
    "single": "MNS_MODE_SINGLE",
    "nested": "MNS_MODE_NESTED",
    "nested-slip-paper": "MNS_MODE_NESTED_SLIP_PAPER",
    "nested-slip": "MNS_MODE_NESTED_SLIP",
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


def native_config(sc: _scenario.Scenario, *, mode: str | None = None, seed: int | None = None):
    """Fill a C ``mns_config_t`` from a validated scenario (returns the cffi pointer)."""
    ffi, lib = _native()
    from . import silcfg

    return silcfg.fill(ffi, lib, sc, mode=mode or sc.mode, seed=sc.seed if seed is None else seed)


def record_dtype(ffi) -> np.dtype:
    """numpy dtype matching the C ``mns_log_record_t`` layout (field offsets from cffi)."""
    from . import silcfg

    return silcfg.record_dtype(ffi)


def run(scenario: "str | Any | None" = None, *, mode: str | None = None, seed: int | None = None,
        progress: ProgressFn | None = None) -> RunResult:
    """Run one scenario in the SIL and return its log and metrics.

    Parameters
    ----------
    scenario : path, shipped scenario name, dict or Scenario; ``None`` = scenarios/default.toml.
    mode : controller mode overriding the scenario's (``open``, ``single``, ``nested``,
        ``nested-slip-paper``, ``nested-slip``).
    seed : seed overriding the scenario's (0 .. 2**32-1).
    progress : optional ``progress(simulated_s, duration_s)`` callback.

    Raises
    ------
    InputError
        for a bad scenario, mode or seed, before anything runs.
    """
    sc = _scenario.load(scenario)
    if mode is not None and mode not in MODES:
        raise InputError("mode", mode, "one of " + ", ".join(MODES))
    sc = sc.with_overrides(mode=mode, seed=seed)
    ffi, lib = _native()
    from . import silcfg

    cfg = silcfg.fill(ffi, lib, sc, mode=sc.mode, seed=sc.seed)
    sim = ffi.new("mns_sim_t *")
    _check_status(lib.mns_init(sim, cfg), "mns_init")
    n_max = int(lib.mns_max_records(cfg))
    buf = ffi.new("mns_log_record_t[]", n_max)
    chunk = max(1, int(sc.data["controller"]["position_hz"]))
    n_done = 0
    n_out = ffi.new("uint32_t *")
    duration = float(sc.data["duration_s"])
    t0 = time.perf_counter()
    while n_done < n_max and not lib.mns_finished(sim):
        k = min(chunk, n_max - n_done)
        _check_status(lib.mns_run(sim, buf + n_done, k, n_out), "mns_run")
        n_done += int(n_out[0])
        if progress is not None:
            progress(min(float(sim.t_s), duration), duration)
        if n_out[0] == 0:
            break
    wall = time.perf_counter() - t0
    raw = np.frombuffer(ffi.buffer(buf, n_done * ffi.sizeof("mns_log_record_t")), dtype=record_dtype(ffi)).copy()
    log = silcfg.columns(raw)
    sim_t = float(log["t"][-1]) if n_done else 0.0
    rtf = sim_t / wall if wall > 0 else float("inf")
    res = RunResult.from_log(log, sc, sim_realtime_factor=rtf, mode=sc.mode, seed=sc.seed, wall_time_s=wall)
    res.info.update(silcfg.run_info(ffi, lib, sim))
    return res


__all__ = ["run", "MODES", "LOG_COLUMNS", "EXTRA_COLUMNS", "WHEELS", "native_config"]
