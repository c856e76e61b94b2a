"""The tree stands alone: no file names a document a reader of the checkout does not have.

The design facts the project relies on live in its own ``docs/`` (kinematics and the paper's errata
in ``docs/derivations/``, the reference hardware in ``docs/plant.md``, the toolchain and simavr in
``docs/toolchain.md`` and ``docs/pil.md``, the log format in ``docs/outputs.md``). A reference to a
background design brief by section, a numbered issue of a tracker or a source tag pointing at such
a brief tells a newcomer to look in a document that is not here. Each pattern below is one such
reference; each is written so that this file does not match itself.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

#: (what it is, pattern). Case-sensitive where the word is a document's name.
PATTERNS = (
    ("a design brief by name", re.compile(r"\bDES[I]GN\b")),
    ("a numbered issue", re.compile(r"\b[Ii]ssues? *(?:#|no\.? *)?[0-9]+")),
    ("a numbered issue in a name", re.compile(r"[Ii]ssue_?[0-9]+|ISSUE_?[0-9]+")),
    ("a section-number source tag", re.compile(r"\[D[0-9]+\]")),
    ("the background paper's file", re.compile(r"seed-pap[e]r")),
    ("the style guide's file", re.compile(r"\bSTYL[E]\.md\b")),
    ("a brief", re.compile(r"\b[Tt]he brie[f]\b")),
    ("the shared background folder", re.compile(r"shared/referenc[e]")),
)

#: Directories that are not the project's text: version control, build outputs, the virtualenv,
#: caches, and the fuzz corpus (random bytes).
EXCLUDED_DIRS = {".git", ".venv", "build", "__pycache__", ".pytest_cache", ".hypothesis"}
EXCLUDED_PATHS = {Path("tests/fuzz/corpus")}
BINARY_SUFFIXES = {".png", ".jpg", ".jpeg", ".gif", ".pdf", ".mcap", ".so", ".o", ".a", ".elf", ".hex", ".bin"}


def tree_files(root: Path = ROOT):
    """Every text file of the checkout outside the excluded folders."""
    for dirpath, dirnames, filenames in os.walk(root):
        rel_dir = Path(dirpath).relative_to(root)
        dirnames[:] = sorted(d for d in dirnames
                             if d not in EXCLUDED_DIRS and not d.startswith("build-")
                             and not d.endswith(".egg-info") and rel_dir / d not in EXCLUDED_PATHS)
        for name in sorted(filenames):
            path = Path(dirpath) / name
            if path.suffix.lower() in BINARY_SUFFIXES or path.is_symlink():
                continue
            data = path.read_bytes()
            if b"\0" in data[:8192]:
                continue
            yield path, data.decode("utf-8", errors="replace")


def references(text: str):
    """(line number, what, matched text) for every outside reference in text."""
    for lineno, line in enumerate(text.splitlines(), 1):
        for what, pattern in PATTERNS:
            for m in pattern.finditer(line):
                yield lineno, what, m.group(0)


@pytest.mark.parametrize("text, expected", [
    ("see DES" + "IGN section 4", ["a design brief by name"]),
    ("frames (DES" + "IGN.md section 2)", ["a design brief by name"]),
    ("goals (iss" + "ue 8): ...", ["a numbered issue"]),
    ("Iss" + "ue 4's columns first", ["a numbered issue"]),
    ("ISS" + "UE4_COLUMNS = (", ["a numbered issue in a name"]),
    ("mass_kg = 20.0  # [D" + "4]*", ["a section-number source tag"]),
    ("The budget of the bri" + "ef", ["a brief"]),
    ("the log format of docs/outputs.md; a brief pause; D4 on PORTD; [RE40]", []),
])
def test_patterns_catch_each_kind_and_leave_ordinary_text(text, expected):
    assert [what for _, what, _ in references(text)] == expected


def test_the_walk_sees_the_tree_and_skips_the_excluded_folders():
    rel = {p.relative_to(ROOT).as_posix() for p, _ in tree_files()}
    for must in ("README.md", "docs/plant.md", "robots/reference.toml", "core/src/kinematics.c",
                 "tests/python/test_self_contained.py", "Makefile"):
        assert must in rel, must
    assert not any(r.startswith(("build/", ".git/", ".venv/", "tests/fuzz/corpus/")) for r in rel)


def test_no_file_names_a_document_outside_the_tree():
    found = [f"{path.relative_to(ROOT)}:{lineno}: {what}: {match!r}"
             for path, text in tree_files() for lineno, what, match in references(text)]
    assert not found, ("these name documents outside the checkout; state the fact and point to "
                       "docs/ instead:\n" + "\n".join(found))
