"""Finished runs kept between invocations, so a rerun of the same spec skips them.

``<DIR>.state/runs.jsonl`` beside the output folder: one JSON row per finished run, appended and
fsynced as each run ends (a run killed half-way leaves at most one torn last line, which is
ignored). Rows are found again by the point's content hash (:func:`points.point_key`), so a
changed spec reuses exactly the runs it shares with the old one. Failed runs are not reused.
"""

from __future__ import annotations

import json
import os
from pathlib import Path


def state_dir(out_dir: str | Path) -> Path:
    out = Path(out_dir).absolute()
    return out.parent / (out.name + ".state")


class RunStore:
    def __init__(self, out_dir: str | Path):
        self.dir = state_dir(out_dir)
        self.path = self.dir / "runs.jsonl"
        self._f = None

    def load(self) -> dict[str, dict]:
        done: dict[str, dict] = {}
        try:
            text = self.path.read_text()
        except FileNotFoundError:
            return done
        for line in text.splitlines():
            try:
                row = json.loads(line)
            except json.JSONDecodeError:
                continue  # a torn last line of a run that was killed
            if isinstance(row, dict) and row.get("error") is None and "key" in row:
                done[row["key"]] = row
        return done

    def append(self, row: dict) -> None:
        if self._f is None:
            self.dir.mkdir(parents=True, exist_ok=True)
            self._f = open(self.path, "a")
        self._f.write(json.dumps(row, default=float) + "\n")
        self._f.flush()
        os.fsync(self._f.fileno())

    def close(self) -> None:
        if self._f is not None:
            self._f.close()
            self._f = None
