"""Sweeps and gain tuning at scale, on Dask: ``mecanav sweep`` and ``mecanav tune``.

Every run is a pure function of (point, seed) — :func:`mecanav.scale.points.run_point` — so it
runs unchanged on this machine's cores or on any Dask cluster whose workers have the package
installed (:mod:`mecanav.scale.backend`). Specs are TOML files checked completely before anything
runs (:mod:`mecanav.scale.spec`); the user guide is docs/scale.md.
"""

from .backend import Backend, open_backend
from .points import run_point
from .spec import SweepSpec, TuneSpec, load_sweep_spec, load_tune_spec

__all__ = ["Backend", "open_backend", "run_point", "SweepSpec", "TuneSpec", "load_sweep_spec", "load_tune_spec"]
