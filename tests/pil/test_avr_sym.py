"""avr-sym (pil/src/pil_elf.c, libelf), the one ELF symbol lookup of the harnesses, against
binutils' avr-nm, an independent reader of the same symbol table: every symbol that avr-nm lists
with a size has the same value, size and kind (code: nm types T t W; data: B b D d)."""

from __future__ import annotations

import subprocess

import pytest

from mecanav import pil

AVR_SYM = pil.harness_path().parent / "avr-sym"


def _nm(elf) -> dict[str, tuple[int, int, str]]:
    out = subprocess.run(["avr-nm", "-S", str(elf)], capture_output=True, text=True, check=True).stdout
    syms = {}
    for line in out.splitlines():
        p = line.split()
        if len(p) == 4 and p[2] in "TtWBbDd":
            syms[p[3]] = (int(p[0], 16), int(p[1], 16), "code" if p[2] in "TtW" else "data")
    return syms


FIRMWARE = pil.REPO_ROOT / "build" / "firmware"


@pytest.mark.parametrize("which", ["test:master", "test:slave", "product:master.elf", "product:slave.elf"])
def test_avr_sym_agrees_with_avr_nm(test_fw, which):
    kind, name = which.split(":")
    elf = test_fw[name] if kind == "test" else FIRMWARE / name
    if not elf.exists():
        pytest.fail(f"{elf} is missing: run `make pil-test` (it builds the firmware first)")
    nm = _nm(elf)
    assert len(nm) > 5
    # names that occur once (static functions of two files may share a name)
    counts = {}
    for line in subprocess.run(["avr-nm", str(elf)], capture_output=True, text=True, check=True).stdout.splitlines():
        counts[line.split()[-1]] = counts.get(line.split()[-1], 0) + 1
    names = sorted(n for n in nm if counts[n] == 1)
    out = subprocess.run([str(AVR_SYM), str(elf), *names], capture_output=True, text=True, check=True).stdout
    got = {}
    for line in out.splitlines():
        n, v, s, k = line.split()
        got[n] = (int(v, 16), int(s), k)
    assert got == {n: nm[n] for n in names}


def test_avr_sym_names_a_missing_symbol(test_fw):
    r = subprocess.run([str(AVR_SYM), str(test_fw["master"]), "no_such_symbol"], capture_output=True, text=True)
    assert r.returncode == 1 and "no symbol no_such_symbol" in r.stderr
