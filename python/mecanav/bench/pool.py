"""Running the benchmark's jobs in worker processes."""

from __future__ import annotations

from typing import Callable, Sequence

from ..workers import process_map


def pool_map(fn: Callable, jobs: Sequence, workers: int) -> list:
    """``[fn(j) for j in jobs]``, in up to ``workers`` processes when there is more than one job
    (``fn`` and the jobs must be picklable then); results in job order. Stoppable by a signal
    at any moment (:mod:`mecanav.workers`)."""
    return process_map(fn, jobs, workers)
