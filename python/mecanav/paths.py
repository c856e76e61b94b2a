"""Where mecanav finds its files: the shipped scenarios and robots, and the checkout's build tree.

Two layouts are supported, and every module asks this one for paths:

- **a checkout** (``pip install -e .``, ``make setup``, or ``python/`` on ``sys.path``): the
  package lives in ``<checkout>/python/mecanav``; scenarios and robots are the top-level
  ``scenarios/`` and ``robots/`` folders, edited in place; build products (``build/``), the
  firmware sources and the benchmark scenarios (``bench/scenarios``) are there too.
- **an installed wheel** (``pip install .``): the build copies ``scenarios/*.toml`` and
  ``robots/*.toml`` into the package as ``mecanav/data/scenarios`` and ``mecanav/data/robots``
  (see ``setup.py``), so ``mecanav run default`` works from any directory. There is no build
  tree: :data:`ROOT` is then the current directory, so the tools that need one (``mecanav
  bench``, ``mecanav pil``) look in ``./build`` and say what is missing.

The one exception is the cffi build script ``_build_native.py``: it runs before the package
exists, from the source tree, and finds the C sources next to itself.
"""

from __future__ import annotations

from pathlib import Path

PACKAGE_DIR = Path(__file__).resolve().parent
DATA_DIR = PACKAGE_DIR / "data"


def checkout_root(package_dir: Path = PACKAGE_DIR) -> Path | None:
    """The source checkout the package is imported from (``<root>/python/mecanav``), or None
    when it is an installed copy."""
    root = package_dir.parents[1]
    if package_dir.parent.name == "python" and (root / "pyproject.toml").is_file() \
            and (root / "core" / "include" / "mecanav").is_dir():
        return root
    return None


CHECKOUT = checkout_root()
#: The checkout, or the current directory for an installed copy: where build/ is looked for.
ROOT = CHECKOUT if CHECKOUT is not None else Path.cwd()


def shipped_dir(name: str) -> Path:
    """``scenarios`` or ``robots``: the checkout's top-level folder, else the package data."""
    if CHECKOUT is not None and (CHECKOUT / name).is_dir():
        return CHECKOUT / name
    return DATA_DIR / name


SCENARIO_DIR = shipped_dir("scenarios")
ROBOT_DIR = shipped_dir("robots")
BUILD_DIR = ROOT / "build"
#: The benchmark's scenarios (checkout only; ``mecanav bench`` needs the checkout's C benches).
BENCH_SCENARIO_DIR = ROOT / "bench" / "scenarios"


def display(path: Path) -> str:
    """``path`` relative to :data:`ROOT` when it lies inside it (for messages and reports)."""
    p = Path(path)
    return str(p.relative_to(ROOT)) if p.is_relative_to(ROOT) else str(p)
