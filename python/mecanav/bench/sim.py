"""Simulation speed: plant substeps per second (the C bench), SIL and PIL real-time factors, each
next to a baseline measured in the same invocation."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

from ..paths import BUILD_DIR, SCENARIO_DIR
from .cbench import MISSING, run_c_bench, substep_rates


def sim_bench() -> dict:
    """Plant substeps per second (C bench), SIL and PIL real-time factors (same invocation)."""
    out: dict = {"rows": []}
    rows = out["rows"]
    cp = run_c_bench("plant")
    out["c_bench_plant"] = cp
    rates = substep_rates(cp.get("stdout", ""))
    out["plant_substeps_per_s"] = rates
    base = next((v for k, v in rates.items() if "baseline" in k), None)
    for k, v in rates.items():
        if "baseline" in k:
            continue
        rows.append({"what": f"plant substeps/s: {k} (bench_plant, C)", "value": v, "unit": "1/s",
                     "kind": "timing" + (f", {v / base:.3f} x the rigid-body-only loop" if base else ""),
                     "notes": "goal >= 1,000,000; baseline = same run"})
    if base:
        rows.append({"what": "baseline: rigid-body-only loop (bench_plant)", "value": base, "unit": "1/s",
                     "kind": "timing (baseline)", "notes": "same invocation"})
    if not rates:
        out["plant_note"] = cp.get("unavailable", "bench_plant printed no '<label>: N substeps/s' line")
    sj = BUILD_DIR / "bench-sil.json"
    if sj.exists():
        try:
            d = json.loads(sj.read_text())
        except ValueError:
            d = None
        if d and "sil_rtf" in d:
            out["sil_area_bench"] = d
            rows.append({"what": f"SIL real-time factor, {d.get('scenario')} (bench/sil_rtf.py, wall)", "value": d["sil_rtf"],
                         "unit": "x", "kind": f"timing, {d.get('ratio_sil_vs_plant', float('nan')):.2f} x plant alone",
                         "notes": f"goal >= 200x; CPU-time RTF {d.get('sil_rtf_cpu', float('nan')):.0f}x"})
            rows.append({"what": "baseline: plant alone, same substep and simulated time", "value": d.get("plant_alone_rtf"),
                         "unit": "x", "kind": "timing (baseline)", "notes": "same invocation (bench-sil)"})
    try:
        from .. import sil

        rtf = {}
        for mode in ("nested", "nested-slip"):
            best = None
            for _ in range(3):
                r = sil.run(None, mode=mode, seed=1)
                best = r if best is None or r.metrics["sim_realtime_factor"] > best.metrics["sim_realtime_factor"] else best
            rtf[mode] = {"rtf": best.metrics["sim_realtime_factor"], "sim_s": best.metrics["duration_s"],
                         "wall_s": best.wall_time_s}
            pa = (out.get("sil_area_bench") or {}).get("plant_alone_rtf")
            rows.append({"what": f"SIL RTF via mecanav.sil.run, default scenario, {mode}", "value": rtf[mode]["rtf"],
                         "unit": "x", "kind": "timing (best of 3)" + (f", {rtf[mode]['rtf'] / pa:.2f} x plant alone" if pa else ""),
                         "notes": f"{rtf[mode]['sim_s']:.1f} s simulated; incl. Python chunking"})
        out["sil"] = rtf
    except MISSING as exc:
        out["sil"] = {"unavailable": f"{type(exc).__name__}: {exc}"}
    out["pil"] = pil_rtf(out.get("sil", {}))
    if "unavailable" in out["pil"]:
        why = " ".join(str(out["pil"]["unavailable"]).split())
        rows.append({"what": "PIL real-time factor", "value": None, "unit": "x", "kind": "not measured",
                     "notes": (why[:160] + " ...") if len(why) > 160 else why})
    if "rtf" in out["pil"]:
        rows.append({"what": "PIL real-time factor (simavr: 1 x ATmega2560 + 2 x ATmega32)", "value": out["pil"]["rtf"],
                     "unit": "x", "kind": "timing", "notes": out["pil"].get("notes", "")})
    return out


def pil_rtf(sil_res: dict, scenario: str = "straight", timeout_s: float = 240) -> dict:
    """Run ``mecanav pil`` on a shipped scenario and read its real-time factor; with the SIL's
    RTF of the same invocation as the baseline when present."""
    import shutil
    import tempfile

    exe = str(Path(sys.executable).with_name("mecanav"))
    if not Path(exe).exists():
        exe = shutil.which("mecanav") or exe
    import importlib.util

    if importlib.util.find_spec("mecanav.commands.pil") is None:
        return {"unavailable": "mecanav pil not present"}
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        scen_path = SCENARIO_DIR / f"{scenario}.toml"
        p = subprocess.run([exe, "pil", str(scen_path), "--out", str(Path(d) / "run"), "--no-plots", "--no-mcap"],
                           capture_output=True, text=True, timeout=timeout_s)
        wall = time.perf_counter() - t0
        if p.returncode != 0:
            return {"unavailable": f"mecanav pil exited {p.returncode}: {p.stderr.strip()[-300:]}"}
        try:
            m = json.loads((Path(d) / "run" / "metrics.json").read_text())
        except (OSError, ValueError) as exc:
            return {"unavailable": f"no metrics.json from mecanav pil ({exc})"}
    out = {"rtf": m.get("sim_realtime_factor"), "scenario": scenario, "wall_s": wall,
           "sim_s": m.get("duration_s"), "metrics": {k: v for k, v in m.items() if not isinstance(v, dict)}}
    base = sil_res.get("nested", {}).get("rtf") if isinstance(sil_res, dict) else None
    if base and out["rtf"]:
        out["notes"] = f"{scenario}; SIL/PIL speed ratio {base / out['rtf']:.0f} (same invocation)"
    return out
