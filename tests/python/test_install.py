"""The package is self-contained: ``pip install .`` into a fresh virtual environment, then
``mecanav run default --out X`` from a directory outside the checkout works, with the scenarios
and robots the wheel ships as package data (setup.py copies scenarios/ and robots/ into it).

Time: the first build compiles the C extension (about a minute on a loaded machine); setuptools
keeps its objects under build/py, so later runs reuse them. The new environment gets the
third-party packages (numpy, matplotlib, cffi, setuptools, pip, ...) of the environment running
the tests through a ``.pth`` file of links, every one except mecanav's own entries, so that it
needs no network and cannot import mecanav from the checkout: that environment's mecanav is an
editable install (a ``.pth`` path to ``python/``), and it is not linked.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

from mecanav import result, sil

ROOT = Path(__file__).resolve().parents[2]


def _deps_dir(dest: Path) -> Path:
    """Links to every entry of this environment's site-packages except mecanav's."""
    dest.mkdir()
    site = Path(sysconfig.get_paths()["purelib"])
    for entry in site.iterdir():
        name = entry.name.lower()
        if name.startswith(("mecanav", "__editable__", "_mecanav")) or name.endswith(".pth"):
            continue
        (dest / entry.name).symlink_to(entry)
    return dest


def _clean_env(venv: Path) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV")}
    env["PATH"] = f"{venv / 'bin'}{os.pathsep}{env.get('PATH', '')}"
    return env


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """A fresh venv with ``pip install .`` of this checkout; returns (venv dir, env)."""
    tmp = tmp_path_factory.mktemp("install")
    venv = tmp / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    py = venv / "bin" / "python"
    env = _clean_env(venv)
    site = subprocess.run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                          check=True, capture_output=True, text=True, env=env).stdout.strip()
    (Path(site) / "_test_deps.pth").write_text(f"{_deps_dir(tmp / 'deps')}\n")
    p = subprocess.run([str(py), "-m", "pip", "install", "--no-index", "--no-deps", "--no-build-isolation",
                        "--disable-pip-version-check", "-q", str(ROOT)],
                       capture_output=True, text=True, env=env, cwd=tmp, timeout=1200)
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    return venv, env


def test_installed_copy_imports_from_the_venv_with_package_data(installed, tmp_path):
    venv, env = installed
    code = ("import json, mecanav, mecanav.paths as p, mecanav._native; "
            "print(json.dumps([mecanav.__file__, mecanav._native.__file__, str(p.CHECKOUT), "
            "str(p.SCENARIO_DIR), str(p.ROBOT_DIR)]))")
    out = subprocess.run([str(venv / "bin" / "python"), "-c", code], check=True, capture_output=True,
                         text=True, env=env, cwd=tmp_path).stdout
    pkg, native, checkout, scen, robots = json.loads(out)
    venv_r = venv.resolve()
    for f in (pkg, native, scen, robots):
        assert Path(f).resolve().is_relative_to(venv_r), f
        assert not Path(f).resolve().is_relative_to(ROOT), f
    assert checkout == "None"
    # every shipped scenario and robot, byte for byte
    for name, d in (("scenarios", scen), ("robots", robots)):
        want = {q.name: q.read_bytes() for q in (ROOT / name).glob("*.toml")}
        got = {q.name: q.read_bytes() for q in Path(d).glob("*.toml")}
        assert got == want, name


def test_installed_mecanav_run_default_from_another_directory(installed, tmp_path):
    venv, env = installed
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    p = subprocess.run([str(venv / "bin" / "mecanav"), "run", "default", "--out", "X", "--no-mcap"],
                       capture_output=True, text=True, env=env, cwd=elsewhere, timeout=600)
    assert p.returncode == 0, p.stdout[-2000:] + p.stderr[-2000:]
    out = elsewhere / "X"
    for f in ("metrics.json", "log.csv", "route.png"):
        assert (out / f).is_file(), f
    # the same run as the checkout's (same scenario file, same seed: the SIL is deterministic)
    got = json.loads((out / "metrics.json").read_text())
    ref = sil.run("default").metrics
    for k in result.METRIC_KEYS:
        if k != "sim_realtime_factor":
            assert got[k] == ref[k], k
