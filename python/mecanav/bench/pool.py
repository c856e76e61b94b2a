"""Running the benchmark's jobs in worker processes."""

from __future__ import annotations

from typing import Callable, Sequence


def pool_map(fn: Callable, jobs: Sequence, workers: int) -> list:
    """``[fn(j) for j in jobs]``, in up to ``workers`` processes when there is more than one job
    (``fn`` and the jobs must be picklable then); results in job order."""
    if workers > 1 and len(jobs) > 1:
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(max_workers=workers) as ex:
            return list(ex.map(fn, jobs))
    return [fn(j) for j in jobs]
