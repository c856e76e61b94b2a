"""cffi builder: compiles the C core, plant and SIL into ``mecanav._native``.

The binding is declared from the public headers themselves, not from a second hand-written API:
every ``*.h`` under ``core/include/mecanav``, ``plant/include/mecanav`` and ``sil/include/mecanav``
is run through the C preprocessor with ``MN_CDEF`` defined (which skips system headers, see
``mn_types.h``) and the result is given to ``ffi.cdef``.

Rules for public headers so that this works: no ``static inline`` functions or function-like
macros outside ``#ifndef MN_CDEF``; integer constants that Python needs as enums, not ``#define``.
"""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

from cffi import FFI

ROOT = Path(__file__).resolve().parents[2]
LAYERS = ("core", "plant", "sil")


def _include_dirs() -> list[str]:
    return [str(ROOT / layer / "include") for layer in LAYERS if (ROOT / layer / "include").is_dir()]


def _headers() -> list[str]:
    headers: list[str] = []
    for layer in LAYERS:
        d = ROOT / layer / "include" / "mecanav"
        if d.is_dir():
            headers += sorted(f"mecanav/{p.name}" for p in d.glob("*.h"))
    return headers


def _lines(path: Path) -> list[str]:
    return [line.strip() for line in path.read_text().splitlines() if line.strip()]


def _sources() -> list[str]:
    """The core's files from core/sources.txt (its one build definition, core/core.mk), every
    ``.c`` file of the other layers."""
    srcs = [f"core/src/{name}" for name in _lines(ROOT / "core" / "sources.txt")]
    for layer in LAYERS[1:]:
        d = ROOT / layer / "src"
        if d.is_dir():
            srcs += sorted(os.path.relpath(p, ROOT) for p in d.glob("*.c"))
    return srcs


def _cdef(headers: list[str]) -> str:
    umbrella = "".join(f'#include "{h}"\n' for h in headers)
    cc = os.environ.get("CC", "cc")
    cmd = [cc, "-E", "-P", "-DMN_CDEF", "-x", "c", "-"] + [f"-I{d}" for d in _include_dirs()]
    out = subprocess.run(cmd, input=umbrella, capture_output=True, text=True, check=True).stdout
    return out


HEADERS = _headers()
ffibuilder = FFI()
ffibuilder.cdef(_cdef(HEADERS))
ffibuilder.set_source(
    "mecanav._native",
    "".join(f'#include "{h}"\n' for h in HEADERS),
    sources=_sources(),
    include_dirs=_include_dirs() + [str(ROOT / "core" / "src")],
    extra_compile_args=["-std=c11", "-O2"] + _lines(ROOT / "core" / "warnings.txt"),
    libraries=["m"],
)

if __name__ == "__main__":
    ffibuilder.compile(verbose=True)
