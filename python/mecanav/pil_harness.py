"""The PIL harness's files: where its binary and the product firmware are, its settings and host
script files, what it leaves behind (:class:`HarnessRun`). Running it: :func:`mecanav.pil.run_harness`."""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from . import paths

F_CPU_HZ = 16_000_000


def harness_path() -> Path:
    """The harness binary: $MECANAV_PIL_BIN, else build/pil/mecanav-pil of this checkout."""
    env = os.environ.get("MECANAV_PIL_BIN")
    return Path(env) if env else paths.BUILD_DIR / "pil" / "mecanav-pil"


def firmware_paths() -> dict[str, Path]:
    """The product firmware ELFs ($MECANAV_FW_DIR, else build/firmware of this checkout)."""
    d = Path(os.environ.get("MECANAV_FW_DIR", paths.BUILD_DIR / "firmware"))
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
