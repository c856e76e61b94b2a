"""Processor-in-the-loop runs: the firmware ELF files on simulated chips (``build/pil/mecanav-pil``,
C on libsimavr, sources in ``pil/``) closing the loop through the plant.

Two layers:

- :func:`run_harness` runs the C harness on a settings dict (keys: ``docs/pil.md``) in a work
  directory and returns a :class:`HarnessRun` (summary JSON, truth log, the bytes the master sent
  on its host UART with their times). Used by the harness tests with the harness's own test
  firmware.
- :func:`run` runs a scenario (same files as ``mecanav run``) on the product firmware: the host
  commands (goal / waypoints, start) come from the scenario as a timed script, the master's
  telemetry is decoded with :mod:`mecanav.protocol`, and the result is a
  :class:`mecanav.result.RunResult` with the SIL's columns, so :mod:`mecanav.outputs` writes the same
  files.
"""

from __future__ import annotations

import json
import os
import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .errors import MecanavError

REPO_ROOT = Path(__file__).resolve().parents[2]
F_CPU_HZ = 16_000_000


def harness_path() -> Path:
    """The harness binary: $MECANAV_PIL_BIN, else build/pil/mecanav-pil of this checkout."""
    env = os.environ.get("MECANAV_PIL_BIN")
    return Path(env) if env else REPO_ROOT / "build" / "pil" / "mecanav-pil"


def firmware_paths() -> dict[str, Path]:
    """The product firmware ELFs ($MECANAV_FW_DIR, else build/firmware of this checkout)."""
    d = Path(os.environ.get("MECANAV_FW_DIR", REPO_ROOT / "build" / "firmware"))
    return {"master": d / "master.elf", "slave": d / "slave.elf"}


@dataclass
class HarnessRun:
    """What one harness run left behind: ``summary`` (its JSON), ``truth`` (column -> array, the
    plant's state every ``truth.period_s``), ``host_rx`` (list of (t_s, bytes) the master sent on
    USART0), ``stdout`` and the work directory."""

    summary: dict[str, Any]
    truth: dict[str, np.ndarray]
    host_rx: list[tuple[float, bytes]]
    stdout: str
    workdir: Path
    settings: dict[str, Any] = field(default_factory=dict)

    def host_bytes(self) -> bytes:
        return b"".join(b for _, b in self.host_rx)


def write_settings(path: Path, settings: dict[str, Any]) -> None:
    lines = ["# mecanav-pil settings (docs/pil.md)"]
    for k, v in settings.items():
        if isinstance(v, bool):
            v = int(v)
        lines.append(f"{k} = {v}")
    path.write_text("\n".join(lines) + "\n")


def write_host_script(path: Path, messages: list[tuple[float, bytes]]) -> None:
    """Timed host bytes: one (t_s, bytes) per line, in time order."""
    msgs = sorted(messages, key=lambda m: m[0])
    path.write_text("".join(f"{t:.6f} {bytes(b).hex()}\n" for t, b in msgs))


def read_host_log(path: Path) -> list[tuple[float, bytes]]:
    out = []
    if not path.exists():
        return out
    for line in path.read_text().splitlines():
        t, _, hx = line.partition(" ")
        out.append((float(t), bytes.fromhex(hx)))
    return out


def read_truth(path: Path) -> dict[str, np.ndarray]:
    if not path.exists():
        return {}
    data = np.genfromtxt(path, delimiter=",", names=True)
    data = np.atleast_1d(data)
    return {n: np.asarray(data[n], dtype=float) for n in data.dtype.names}


def run_harness(settings: dict[str, Any], workdir: "str | Path", *, host_script: list[tuple[float, bytes]] | None = None,
                timeout_s: float = 600.0, check: bool = True) -> HarnessRun:
    """Run build/pil/mecanav-pil with ``settings`` in ``workdir``.

    The output files (truth.csv, host.log, summary.json) are placed in workdir unless the settings
    name them. ``host_script`` (list of (t_s, bytes)) selects host = script.
    Raises MecanavError when the binary is missing or exits with an error (``check``).
    """
    wd = Path(workdir)
    wd.mkdir(parents=True, exist_ok=True)
    exe = harness_path()
    if not exe.exists():
        raise MecanavError(f"{exe} is not built; run `make pil`")
    s = {"out.truth": wd / "truth.csv", "host.log": wd / "host.log", "out.summary": wd / "summary.json"}
    if host_script is not None:
        write_host_script(wd / "host_script.txt", host_script)
        s.update({"host": "script", "host.script": wd / "host_script.txt"})
    s.update(settings)
    cfg = wd / "pil.cfg"
    write_settings(cfg, s)
    proc = subprocess.run([str(exe), str(cfg)], cwd=wd, capture_output=True, text=True, timeout=timeout_s)
    if check and proc.returncode != 0:
        raise MecanavError(f"mecanav-pil failed ({proc.returncode}): {proc.stderr.strip()[-2000:]}")
    summary = json.loads(Path(s["out.summary"]).read_text()) if Path(s["out.summary"]).exists() else {}
    return HarnessRun(summary, read_truth(Path(s["out.truth"])), read_host_log(Path(s["host.log"])),
                      proc.stdout, wd, s)
