"""The printed table of ``mecanav bench`` (Markdown, so the README can take it as is), made from
the results dict alone: computing is kept apart from printing."""

from __future__ import annotations

import math

import numpy as np

from ..modes import ODOM_MODE_ENUMS, ODOM_MODE_NAMES
from .estimators import DIAGNOSTIC_METHODS, ODOM_METHODS, SLIP_THRESHOLD_MPS
from .fused_loop import fused_loop_lines


def _fmt(v, spec: str = ".3f") -> str:
    if v is None:
        return "n/a"
    if isinstance(v, (int, float)) and not isinstance(v, bool):
        if isinstance(v, float) and not math.isfinite(v):
            return "n/a"
        if abs(v) >= 1e4:
            return f"{v:,.0f}"
        return format(v, spec)
    return str(v)


def format_table(results: dict) -> str:
    """The printed table (Markdown, so the README can take it as is)."""
    lines: list[str] = []
    lines.append(f"mecanav bench - {results.get('date', '')} - `{results.get('command', '')}`")
    mi = results.get("machine", {})
    lines.append(f"machine: {mi.get('cpu', '?')}, {mi.get('cores', '?')} cores, load {_fmt(mi.get('load_avg_1m'), '.2f')}")
    od = results.get("odometry")
    if od and ("unavailable" in od or "failed" in od):
        lines.append("")
        lines.append(f"### Odometry under slip: {od.get('unavailable') or 'FAILED ' + od.get('failed', '')}")
    elif od:
        st = od.get("setup", {})
        lines.append("")
        lines.append(f"### Odometry under slip ({len(st.get('scenarios', []))} scenarios x {len(st.get('seeds', []))} seeds,"
                     f" final position error, same logged counts+gyro for every method)")
        lines.append("")
        lines.append("| method | mean error m | std m | n | ratio vs WPILib |")
        lines.append("|---|---:|---:|---:|---:|")
        for m in ODOM_METHODS + DIAGNOSTIC_METHODS:
            e = od.get(m)
            if not e:
                continue
            em = e["error_m"]
            note = " (unavailable)" if em.get("n", 0) == 0 else ""
            if m in DIAGNOSTIC_METHODS:
                note += " (diagnostic: knows the slipping wheel)"
            lines.append(f"| {m}{note} | {_fmt(em['mean'], '.4f')} | {_fmt(em['std'], '.4f')} | {em['n']} |"
                         f" {_fmt(e.get('ratio_vs_wpilib'), '.3f')} |")
        by = od.get("by_scenario", {})
        if by:
            lines.append("")
            ms = [m for m in ODOM_METHODS + DIAGNOSTIC_METHODS if m in od]
            lines.append("| scenario | distance m | max slip m/s | " + " | ".join(f"{m} mean m" for m in ms) + " |")
            lines.append("|---|---:|---:|" + "---:|" * len(ms))
            for sc, d in by.items():
                rs = [r for r in od.get("runs", []) if r.get("scenario") == sc]
                dist = float(np.mean([r["distance_m"] for r in rs])) if rs else None
                slip = float(np.max([r["max_slip_mps"] for r in rs])) if rs else None
                lines.append(f"| {sc} | {_fmt(dist, '.1f')} | {_fmt(slip, '.2f')} | "
                             + " | ".join(_fmt(d.get(m, {}).get("error_m", {}).get("mean"), ".4f") for m in ms) + " |")
        nm = od.get("slip_naming")
        if nm:
            lines.append("")
            lines.append(f"slip-id vs the plant's true slip (|slip| > {SLIP_THRESHOLD_MPS} m/s), position ticks over all seeds:")
            lines.append("")
            lines.append("| scenario | ticks slipping | 2+ wheels at once | one wheel: named right | false alarms |")
            lines.append("|---|---:|---:|---:|---:|")
            for sc, d in nm.items():
                lines.append(f"| {sc} | {d['ticks_slipping']} | {d['ticks_multi_wheel']} ({100 * d['share_multi_wheel']:.0f} %) |"
                             f" {d['single_named_right']}/{d['ticks_single_wheel']} | {d['false_alarms']} |")
        lines.extend(_fused_lines(od))
        lines.extend(fused_loop_lines(od.get("fused_loop") or {}))
        g = od.get("goals")
        if g:
            lines.append("")
            lines.append("goals (ratio of mean errors over all runs; per scenario in brackets):")
            lines.append("")
            for k, v in g.items():
                ps = ", ".join(f"{sc} {_fmt(x, '.2f')}" for sc, x in (v.get("per_scenario") or {}).items())
                lines.append(f"- {k}: {_fmt(v.get('value'), '.3f')} (goal <= {v.get('goal')}): "
                             f"{'MET' if v.get('met') else 'NOT MET'} overall, "
                             f"{'met' if v.get('met_in_every_scenario') else 'not met'} in every scenario ({ps})")
    tr = results.get("tracking")
    if tr and tr.get("rows"):
        lines.append("")
        lines.append("### Path following (same plant, same RPM loops, same rate)")
        lines.append("")
        st = tr.get("setup", {})
        lines.append(f"Mean over seeds {st.get('seeds')}; a_max {st.get('a_max_mps2')} m/s^2; arrival = the estimate stays"
                     f" within {st.get('tolerance_m')} m of the goal; times are simulated seconds (deterministic, not"
                     " wall-clock).")
        lines.append("")
        lines.append("| route | v m/s | controller | final error m (true) | time to arrive s |"
                     " RMS error vs own reference m | max distance from polyline m | arrived |")
        lines.append("|---|---:|---|---:|---:|---:|---:|---|")
        for r in tr["rows"]:
            lines.append(f"| {r.get('route', '')} | {_fmt(r['speed_mps'], '.1f')} | {r['controller']} |"
                         f" {_fmt(r.get('final_error_m'), '.4f')} | {_fmt(r.get('time_to_arrive_s'), '.2f')} |"
                         f" {_fmt(r.get('rms_ref_error_m'), '.3f')} | {_fmt(r.get('max_path_error_m'), '.3f')} |"
                         f" {r.get('arrived')} |")
    elif tr:
        lines.append("")
        lines.append(f"### Path following: {tr.get('unavailable') or 'FAILED ' + tr.get('failed', 'not run')}")
    tc = results.get("traction")
    if tc and tc.get("scenarios"):
        lines.append("")
        lines.extend(_traction_table(tc))
    elif tc:
        lines.append("")
        lines.append(f"### Traction control: {tc.get('unavailable') or 'FAILED ' + tc.get('failed', 'not run')}")
    co = results.get("compute")
    if co and co.get("rows"):
        lines.append("")
        lines.extend(_compute_table(co))
    si = results.get("sim")
    if si and si.get("rows"):
        lines.append("")
        lines.append("### Simulation speed")
        lines.append("")
        lines.append("| what | value | unit | kind | notes |")
        lines.append("|---|---:|---|---|---|")
        for r in si["rows"]:
            lines.append(f"| {r['what']} | {_fmt(r.get('value'), '.4g')} | {r.get('unit', '')} | {r.get('kind', '')} |"
                         f" {r.get('notes', '')} |")
    sc = results.get("scale")
    if sc and sc.get("dask"):
        from .scale import scale_table

        lines.append("")
        lines.extend(scale_table(sc))
    elif sc:
        lines.append("")
        lines.append(f"### Scale: {sc.get('unavailable') or 'FAILED ' + sc.get('failed', 'not run')}")
    lines.append("")
    lines.append(f"total wall time: {_fmt(results.get('wall_s'), '.1f')} s")
    return "\n".join(lines)


def _fused_lines(od: dict) -> list[str]:
    """The fused estimator's rows: goals per scenario, covariance calibration, slip naming."""
    fg = od.get("fused_goals")
    if not fg:
        return []
    out = ["", "fused estimator (docs/derivations/fused.md), per scenario: mean error / WPILib's (goal <= 0.2),"
           " / slip-id's (goal <= 1), mean final NEES of (x, y, theta) with its chi-square 95 % band:", "",
           "| method | scenario | vs WPILib | vs slip-id | mean NEES | 95 % band | inside |", "|---|---|---:|---:|---:|---|---|"]
    nees = od.get("fused_nees") or {}
    for m in ("fused", "fused-accel"):
        g = fg.get(m) or {}
        for sc, v in (g.get("per_scenario") or {}).items():
            n = (nees.get(sc) or {}).get(m) or {}
            band = n.get("band95")
            out.append(f"| {m} | {sc} | {_fmt(v['vs_wpilib'], '.3f')} | {_fmt(v['vs_slip_id'], '.3f')} |"
                       f" {_fmt(n.get('mean_nees'), '.2f')} | {_fmt(band[0], '.2f') + '-' + _fmt(band[1], '.2f') if band else ''} |"
                       f" {'yes' if n.get('inside') else 'no'} |")
        if g.get("per_scenario"):
            out.append(f"| {m} | goals | {'MET' if g.get('le_0.2_wpilib_in_every_scenario') else 'NOT MET'} in every scenario |"
                       f" {'MET' if g.get('le_slip_id_in_every_scenario') else 'NOT MET'} in every scenario | |"
                       f" | {'MET' if g.get('nees_inside_band_in_every_scenario') else 'NOT MET'} |")
    out += ["", "slip naming vs the plant's true slip: one wheel named right / single-wheel ticks, false alarms /"
            " all ticks (goals >= 90 %, <= 1 %), 2+ wheels: flagged set = slipping set:", "",
            "| method | scenario | one wheel named right | false alarms | 2+ wheels flagged right | goals |", "|---|---|---:|---:|---:|---|"]
    for m in ("slip-id", "fused", "fused-accel"):
        nm = (fg.get(m) or {}).get("naming") or {}
        for sc, v in (nm.get("per_scenario") or {}).items():
            s1 = v.get("single_named_right")
            out.append(f"| {m} | {sc} | {_fmt(100 * s1, '.1f') + ' %' if s1 is not None else '-'} |"
                       f" {_fmt(100 * v['false_alarms'], '.2f')} % |"
                       f" {_fmt(100 * v['multi_named_right'], '.1f') + ' %' if v.get('multi_named_right') is not None else '-'} | |")
        if nm:
            out.append(f"| {m} | goals | | | | {'MET' if nm.get('met') else 'NOT MET'} |")
    return out


def _traction_table(tc: dict) -> list[str]:
    """Per scenario: both arms' means, the change with its paired bootstrap interval, the goals."""
    def ch(e):
        c = e.get("change_pct")
        return f"{c['mean']:+.0f} % [{c['ci95_low']:+.0f}, {c['ci95_high']:+.0f}]" if c else "n/a"

    any_sc = next(iter(tc["scenarios"].values()))
    out = [f"### Traction control (controller {tc.get('mode')}, {any_sc['seeds']} seeds, without / with; change = "
           "reduction with its 95 % paired bootstrap interval)", "",
           "| scenario | final error m | time to arrive s (optimum) | slip distance m | max path error m | mu_est |",
           "|---|---|---|---|---|---:|"]
    for name, s in tc["scenarios"].items():
        f, t, sl, mp = (s[k] for k in ("final_error_m", "time_to_arrive_s", "slip_distance_m", "max_path_error_m"))
        out.append(f"| {name} | {_fmt(f['without']['mean'], '.3f')} / {_fmt(f['with']['mean'], '.3f')} ({ch(f)}) |"
                   f" {_fmt(t['without']['mean'], '.2f')} / {_fmt(t['with']['mean'], '.2f')} ({_fmt(s['optimum_time_s'], '.2f')}) |"
                   f" {_fmt(sl['without']['mean'], '.3f')} / {_fmt(sl['with']['mean'], '.3f')} ({ch(sl)}) |"
                   f" {_fmt(mp['without']['mean'], '.3f')} / {_fmt(mp['with']['mean'], '.3f')} |"
                   f" {_fmt(s['mu_est_end']['mean'], '.3f')} |")
    out.append("")
    out.append("goals (traction arm, the four named scenarios):")
    out.append("")
    labels = {"final_error_m": "final error <= 0.02 m", "slip_reduction_pct": "slip distance down >= 80 %",
              "time_over_optimum": "time to arrive <= 1.15 x optimum"}
    for k, label in labels.items():
        vals = ", ".join(f"{n} {_fmt(s['goals'][k]['value'], '.3f')}" for n, s in tc["scenarios"].items())
        out.append(f"- {label}: {'met' if tc['goals_met'][k] else 'NOT met'} ({vals})")
    return out


def _compute_table(co: dict) -> list[str]:
    """One row per odometry implementation; the figures and what they include in the header."""
    def cell(v, ref=None, spec=".0f"):
        if not isinstance(v, (int, float)):
            return "n/a"
        return f"{v:{spec}}" + (f" ({v / ref:.2f})" if isinstance(ref, (int, float)) and ref else "")

    wp = co.get("wpilib", {})
    mn = co.get("mecanav_python", {})
    cb = (co.get("c_bench_odometry") or {}).get("modes") or {}
    ins = co.get("instructions_per_update") or {}
    wins = co.get("wpilib_instructions_per_update")
    avr = co.get("avr_cycles") or {}
    odo_cyc = avr.get("odometry_update_cycles") or {}
    pos_cyc = avr.get("position_loop_cycles") or {}
    out = ["### Compute: one odometry update",
           "",
           "Python columns: thread CPU ns per call from Python, min of 7 interleaved rounds (ratio to WPILib in "
           "the same process); 'update' = prebuilt inputs, '+ inputs' = also building them from floats. "
           "C: bench_odometry, ns (ratio to wheels, same run). Instructions: callgrind count, C/C++ only (ratio "
           "to WPILib). AVR: simavr cycle counts of the firmware (odometry update / whole position loop).",
           "",
           "| implementation | Python: update ns | Python: + inputs ns | C ns | x86-64 instructions | AVR cycles |",
           "|---|---:|---:|---:|---:|---:|",
           f"| WPILib MecanumDriveOdometry | {cell(wp.get('update_only_ns'), wp.get('update_only_ns'))} |"
           f" {cell(wp.get('with_inputs_ns'), wp.get('with_inputs_ns'))} | n/a | {cell(wins, wins)} | n/a |"]
    for m in ODOM_MODE_NAMES:
        p = mn.get(m, {}) if isinstance(mn, dict) else {}
        c = cb.get(m, {})
        cns = c.get("ns_per_update")
        cstr = f"{cns:.0f} ({c.get('ratio_vs_wheels', float('nan')):.2f})" if isinstance(cns, (int, float)) else "n/a"
        a1, a2 = odo_cyc.get(ODOM_MODE_ENUMS[m]), pos_cyc.get(ODOM_MODE_ENUMS[m])
        astr = f"{a1:,.0f} / {a2:,.0f}" if isinstance(a1, (int, float)) and isinstance(a2, (int, float)) else "n/a"
        out.append(f"| mecanav {m} | {cell(p.get('update_only_ns'), wp.get('update_only_ns'))} |"
                   f" {cell(p.get('with_inputs_ns'), wp.get('with_inputs_ns'))} | {cstr} |"
                   f" {cell(ins.get(m) if isinstance(ins, dict) else None, wins)} | {astr} |")
    extra = []
    if isinstance(wp.get("python_call_ns"), (int, float)):
        extra.append(f"empty Python call {wp['python_call_ns']:.0f} ns")
    for key, label in (("posctl_step_cycles", "AVR position controller step"), ("rpm_loop_cycles", "AVR RPM loop (both motors)"),
                       ("encoder_isr_cycles", "encoder ISR"), ("master_cpu_load_pct", "master CPU load %"),
                       ("slave_cpu_load_pct", "slave CPU load %")):
        v = avr.get(key)
        if isinstance(v, (int, float)):
            extra.append(f"{label} {v:,.0f}" if "pct" not in key else f"{label} {v:.0f}")
    if extra:
        out.append("")
        out.append("; ".join(extra) + (" (at 2 m/s, build/cycles.json)" if avr else ""))
    return out

