"""What other parts of the project measure, read by the benchmark: the host C benches
(``build/host/bench_*``), the JSON another area's bench target wrote into ``build/``, and the
AVR cycle counts of ``make cycles``."""

from __future__ import annotations

import datetime as _dt
import json
import re
import subprocess
import time
from pathlib import Path
from typing import Sequence

from ..paths import BUILD_DIR, display

#: Exceptions that mean "a piece is not built or not installed": the result says unavailable.
MISSING = (ImportError, NotImplementedError, FileNotFoundError, AttributeError)


def cycles_from_json(path: Path = BUILD_DIR / "cycles.json") -> dict | None:
    """AVR cycle counts written by ``make cycles`` (the firmware helper), when present."""
    try:
        return json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return None


def area_json(filename: str, bench_name: str, json_args: Sequence[str], build: Path = BUILD_DIR) -> dict:
    """The JSON another area's bench target wrote into build/ (``make bench`` runs those targets
    first, in the same invocation). Without the file, the bench executable is run here with
    ``json_args + [tmpfile]``. Returns the JSON plus ``source``."""
    import tempfile

    path = Path(build) / filename
    if path.exists():
        try:
            d = json.loads(path.read_text())
            d["source"] = f"{display(path)} (written " \
                          f"{_dt.datetime.fromtimestamp(path.stat().st_mtime, _dt.timezone.utc):%Y-%m-%d %H:%M:%S} UTC)"
            return d
        except (OSError, ValueError):
            pass
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d) / filename
        r = run_c_bench(bench_name, args=[*json_args, str(tmp)])
        if "unavailable" in r:
            return r
        try:
            out = json.loads(tmp.read_text())
        except (OSError, ValueError):
            return {"unavailable": f"bench_{bench_name} wrote no JSON", "stdout": r.get("stdout", "")}
        out["source"] = f"bench_{bench_name} run by mecanav bench"
        return out


def run_c_bench(name: str, build_dir: Path = BUILD_DIR / "host", timeout_s: float = 300,
                args: Sequence[str] = ()) -> dict:
    """Run a host bench executable ``bench_<name>`` and return its stdout (and parsed numbers).

    The C benches print human-readable lines; every ``key = number`` / ``key: number`` pair and
    every JSON object line is collected into ``values``."""
    cands = [Path(build_dir) / f"bench_{name}", Path(build_dir) / f"bench_bench_{name}"]
    exe = next((c for c in cands if c.exists()), None)
    if exe is None:
        return {"unavailable": f"{cands[0]} not built"}
    t0 = time.perf_counter()
    p = subprocess.run([str(exe), *args], capture_output=True, text=True, timeout=timeout_s)
    out = {"returncode": p.returncode, "wall_s": time.perf_counter() - t0, "stdout": p.stdout[-8000:]}
    out["values"] = parse_bench_output(p.stdout)
    return out


_NUM = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"


def substep_rates(text: str) -> dict:
    """``label: N substeps/s`` lines of the plant bench -> {label: N}."""
    out = {}
    for line in text.splitlines():
        m = re.match(rf"^\s*(.+?)\s*:\s*({_NUM})\s+substeps/s", line)
        if m:
            out[m.group(1).strip()] = float(m.group(2))
    return out


def parse_bench_output(text: str) -> dict:
    """Collect JSON object lines and ``name = value`` / ``name: value`` pairs from bench output."""
    vals: dict[str, object] = {}
    for line in text.splitlines():
        s = line.strip()
        if s.startswith("{") and s.endswith("}"):
            try:
                obj = json.loads(s)
                if isinstance(obj, dict):
                    vals.update(obj)
                    continue
            except ValueError:
                pass
        m = re.match(rf"^([A-Za-z_][\w .\-/()]*?)\s*[:=]\s*({_NUM})\b", s)
        if m:
            vals[m.group(1).strip()] = float(m.group(2))
    return vals

