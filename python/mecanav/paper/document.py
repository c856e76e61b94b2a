"""The report: its tables, the finding of each experiment (worded from the runs' own numbers) and
the document written as ``report.md`` and ``report.html`` (:mod:`mecanav.report`)."""

from __future__ import annotations

import math

from .. import report as rp
from .budget import AVR_CYCLES, single_loop_budget
from .experiments import SLIP_METHODS, Experiment, _common_settings

CI_METHOD = ("paired percentile bootstrap over seeds (4000 resamples of the seed set, improvement "
             "of the resampled means, 2.5 and 97.5 percentiles; generator seed 20260101)")


def arm_gains(scenario: dict, mode: str) -> str:
    """The controller gains an arm runs with, read from the SIL's configuration for its scenario
    (the single loop's after the SIL's per-rate rule), as text for the report."""
    from .. import _native
    from .. import scenario as _sc
    from .. import sil

    cfg = sil.native_config(_sc.from_dict(scenario), mode=mode)
    g = cfg.gains
    hz = int(cfg.position_hz)
    if mode == "open":
        return f"none (open loop); duty scale on the nominal motor model {g.open_speed_margin:g}"
    if mode == "single":
        if g.single_auto:
            _native.lib.mns_single_gains_for_rate(_native.ffi.addressof(cfg.gains), hz)
        p = g.rpm_single
        return (f"master PID at {hz} Hz: kp {p.kp:.3g}, ki {p.ki:.3g}, kd {p.kd:.3g}, kff {p.kff:.3g} "
                f"duty per rad/s; position k_pos {g.single_k_pos_per_s:.3g}, k_cross "
                f"{g.single_k_cross_per_s:.3g}, k_heading {g.single_k_heading_per_s:.3g} 1/s"
                + ("" if g.single_auto else " (given, not the per-rate rule)"))
    p = g.rpm_nested
    return (f"slave PID at {int(cfg.rpm_hz)} Hz: kp {p.kp:.3g}, ki {p.ki:.3g}, kd {p.kd:.3g}, kff {p.kff:.3g} "
            f"duty per rad/s; position ({hz} Hz) k_pos {g.k_pos_per_s:.3g}, k_cross {g.k_cross_per_s:.3g}, "
            f"k_heading {g.k_heading_per_s:.3g} 1/s")




def _mm(ms: dict) -> str:
    if ms["mean"] is None:
        return "n/a"
    return f"{1000 * ms['mean']:.1f} +- {1000 * ms['std']:.1f}"


def _pct(p: dict) -> str:
    if p["mean"] is None or not math.isfinite(p["mean"]):
        return "n/a"
    return f"{p['mean']:.0f} % [{p['ci95_low']:.0f}, {p['ci95_high']:.0f}]"


TABLE_HEADER = ["experiment", "baseline error (mm, mean +- std)", "improved error (mm, mean +- std)",
                "improvement (95 % CI)", "paper", "conditions"]


def table_rows(exps: list, summary: dict) -> list:
    """The report's main table, from summary.json's numbers."""
    rows = []
    for e in exps:
        s = summary[e.key]
        paper = f"{e.paper_improvement_pct:.0f} %" if e.paper_improvement_pct is not None else "no number"
        rows.append([f"{e.key}: {s['baseline']['mode']} vs {s['improved']['mode']}",
                     _mm(s["baseline_error_m"]), _mm(s["improved_error_m"]), _pct(s["improvement_pct"]),
                     paper, f"{e.conditions}; error: {e.error_text.split(' (')[0].split(':')[0]}"])
        if "odometry_error_m" in s:
            o = s["odometry_error_m"]
            rows.append([f"{e.key} (odometry error at the end)", _mm(o["baseline"]), _mm(o["improved"]),
                         _pct(o["improvement_pct"]), "no number", "same runs"])
    sm = summary["slip_methods"]
    base = sm["methods"]["lsq_gyro"]
    for key, label, _ in SLIP_METHODS:
        if key == "lsq_gyro":
            continue
        m = sm["methods"][key]
        pct = _pct(m["improvement_vs_lsq_gyro_pct"]) if "improvement_vs_lsq_gyro_pct" in m else "n/a"
        rows.append([f"slip_methods: {label} vs least squares + gyro", _mm(base["error_m"]), _mm(m["error_m"]),
                     pct, "-", "the fig8 runs; error: odometry error at the end"])
    return rows


EXTRA_HEADER = ["experiment", "compared arms", "baseline error (mm)", "improved error (mm)", "improvement (95 % CI)"]


def extra_rows(exps: list, summary: dict) -> list:
    """Sensitivity and diagnostic arms (not the paper's comparisons), against the main arms."""
    rows = []
    for e in exps:
        s = summary[e.key]
        for name, x in s.get("extra_arms", {}).items():
            if x["role"] == "alt-baseline":
                rows.append([e.key, f"{x['label']} vs {s['improved']['label']}", _mm(x["error_m"]),
                             _mm(s["improved_error_m"]), _pct(x["improvement_pct"])])
            else:
                rows.append([e.key, f"{s['baseline']['label']} vs {x['label']}", _mm(s["baseline_error_m"]),
                             _mm(x["error_m"]), _pct(x["improvement_pct"])])
    return rows


def text_table(exps: list, summary: dict) -> str:
    """The main table as Markdown text (what `mecanav demo` prints)."""
    t = rp.Table(TABLE_HEADER, table_rows(exps, summary))
    return rp.to_markdown(rp.Document("x", [t])).split("\n", 2)[2].rstrip() + "\n"


def _finding(e: Experiment, s: dict) -> str:
    p = s["improvement_pct"]
    if p["mean"] is None or not math.isfinite(p["mean"]):
        return "No improvement could be computed (baseline error zero or missing)."
    txt = (f"Measured improvement {p['mean']:.0f} % (95 % CI {p['ci95_low']:.0f} to {p['ci95_high']:.0f} %) "
           f"over {len(s['seeds'])} seeds.")
    if e.key == "traction_control":
        sd, ta = s["slip_distance_m"], s["time_to_arrive_s"]
        opt, tb, ti = ta["optimum_s"], ta["baseline"]["mean"], ta["improved"]["mean"]
        num = lambda v, spec: format(v, spec) if isinstance(v, (int, float)) and math.isfinite(v) else "n/a"  # noqa: E731
        txt += (f" Slip distance {num(sd['baseline']['mean'], '.3f')} m without, {num(sd['improved']['mean'], '.3f')} m "
                f"with traction control ({_pct(sd['improvement_pct'])} less). Time to arrive {num(tb, '.2f')} s "
                f"without, {num(ti, '.2f')} s with (the controller's arrival flag; the run without it arrives early "
                f"only in its own estimate: its wheels spin, so its odometry runs ahead); the physical optimum is "
                f"{opt:.2f} s")
        if isinstance(ti, (int, float)) and math.isfinite(ti):
            txt += f", so traction control takes {ti / opt:.2f} x the optimum (goal <= 1.15: {'met' if ti <= 1.15 * opt else 'not met'})"
        fe = s["improved_error_m"]["mean"]
        txt += (f". Final error goal <= 20 mm: {'met' if isinstance(fe, float) and fe <= 0.02 else 'not met'}. "
                "Not a figure of the paper.")
        return txt
    if e.paper_improvement_pct is None:
        txt += " The paper gives no number for this figure."
        x = s.get("extra_arms", {}).get("identifier")
        if e.key == "fig8_slip_negation" and x:
            bs = s.get("by_floor_side", {})
            if bs:
                a, m = bs["as_drawn"]["improved"], bs["mirrored"]["improved"]
                txt += (f" The paper's rule gives {_mm(a)} mm on the floor as drawn (the slipping wheels "
                        f"during the acceleration are left wheels, which its tie-break resolves) and "
                        f"{_mm(m)} mm on the mirrored floor (right wheels: it negates the wrong one), "
                        f"against {_mm(bs['as_drawn']['baseline'])} / {_mm(bs['mirrored']['baseline'])} mm "
                        "without negation.")
            p = s["improvement_pct"]
            if p["ci95_low"] <= 0 <= p["ci95_high"]:
                txt += (" Over both sides it is not measurably better than least squares, with a larger "
                        "spread: what the paper's erratum predicts for the rule implemented literally "
                        "(docs/derivations/kinematics.md).")
            txt += (f" mecanav's identifier in the same loop: {_mm(x['error_m'])} mm "
                    f"({_pct(x['improvement_pct'])} better than without negation)"
                    + (f"; {_mm(bs['as_drawn']['identifier'])} / {_mm(bs['mirrored']['identifier'])} mm by floor side."
                       if bs and "identifier" in bs["as_drawn"] else "."))
        return txt
    if p["ci95_high"] < e.paper_improvement_pct:
        return txt + f" This is below the paper's {e.paper_improvement_pct:.0f} %. " + _why_below(e, s)
    if p["ci95_low"] > e.paper_improvement_pct:
        return txt + f" This is above the paper's {e.paper_improvement_pct:.0f} %."
    return txt + f" The paper's {e.paper_improvement_pct:.0f} % lies within the interval."


def _why_below(e: Experiment, s: dict) -> str:
    """Why a result is below the paper's, from the runs' own numbers."""
    ex = s.get("extra_arms", {})
    if e.key == "fig9_open_vs_closed":
        txt = ("The closed loop's remaining error is mostly heading drift: its odometry takes the heading "
               "from the gyro, and what is left of the gyro's bias turns into a sideways error that grows "
               "with distance and that no position feedback can see. ")
        z = ex.get("gyro_uncalibrated")
        if z:
            txt += (f"Without the start-up calibration the closed loop's error is {_mm(z['error_m'])} mm "
                    f"and the improvement {_pct(z['improvement_pct'])}. ")
        return txt + ("The open loop drifts only as much as the modelled spread makes it (motor "
                      "constants +-5 %, wheel radius +-0.5 %); the paper's manual run had an operator "
                      "and a real floor, and the paper gives neither its spread nor its run length.")
    if e.key == "fig10_single_vs_nested":
        p = s["improvement_pct"]
        b, i = _mm(s["baseline_error_m"]), _mm(s["improved_error_m"])
        if p["ci95_high"] < 0:
            txt = (f"Here the single loop at the rate the budget allows is better than the nested loop "
                   f"({b} vs {i} mm): with gains set for its rate (a PI with feedforward from the nominal "
                   "motor model, docs/sil.md) it holds the wheel speeds well enough, since the drive's "
                   "mechanical time constant (~0.15 s) is long against its "
                   f"{1000 / e.arm('baseline').scenario['controller']['position_hz']:.0f} ms period. ")
        elif p["ci95_low"] <= 0:
            txt = f"The two loops are not measurably different here ({b} vs {i} mm). "
        else:
            txt = f"The nested loop is better ({i} vs {b} mm), but by less than the paper's figure. "
        ex_list = [(x["position_hz"], n, x) for n, x in ex.items()]
        same_rate = [x for hz, n, x in ex_list if x["role"] == "alt-improved"]
        if same_rate:
            x = same_rate[0]
            txt += (f"The nested loop with its position loop at the single loop's {x['position_hz']} Hz: "
                    f"{_mm(x['error_m'])} mm (the master's rate alone). ")
        tuned = sorted(((hz, x) for hz, n, x in ex_list if x["role"] == "alt-baseline" and not n.endswith("untuned")),
                       reverse=True)
        if tuned:
            txt += ("Slower single loops, gains for their rate: " + ", ".join(
                f"{hz} Hz {_mm(x['error_m'])} mm" for hz, x in tuned) + ". ")
            bad = [hz for hz, x in tuned if x["improvement_pct"]["ci95_low"] > 50]
            txt += (f"The paper's margin appears at {max(bad)} Hz. " if bad else
                    f"None of them falls behind the nested loop by the paper's margin. ")
        un = [(hz, x) for hz, n, x in ex_list if n.endswith("untuned")]
        if un:
            hz, x = un[0]
            txt += (f"A {hz} Hz single loop that keeps the gains of a 100 Hz one: {_mm(x['error_m'])} mm "
                    f"(nested {_pct(x['improvement_pct'])} better; close-up figure). ")
        return txt + ("The paper gives neither its loop rates nor its gains, so which of these its single "
                      "loop was cannot be told from it.")
    return ""


def build_report(exps, summary, figs, cfg, meta) -> rp.Document:
    doc = rp.Document("mecanav: reproduction of the paper's experiments")
    doc.add(rp.Para(
        "Software-in-the-loop reproduction of the results section of *Automated high speed "
        "omnidirectional navigation using closed loop implementation of four wheel holonomic mecanum "
        "drive* (Fig. 8, 9, 10), plus a comparison of odometry methods on the slip runs. Each "
        "comparison runs both arms on the same robot, floor, route and seeds; only the controller "
        "differs."),
        rp.Para(f"Command: `{meta['command']}`. Seeds: {meta['seeds']} ({meta['n_runs']} runs), "
                f"{meta['jobs']} worker processes, wall time {meta['wall_time_s']:.1f} s, mecanav "
                f"{meta['version']}."),
        rp.Heading("Results"),
        rp.Table(TABLE_HEADER, table_rows(exps, summary)),
        rp.Para("Sensitivity and diagnostic arms (same seeds and route; not part of the paper's "
                "comparisons, each explained in its experiment's section):"),
        rp.Table(EXTRA_HEADER, extra_rows(exps, summary)),
        rp.Para("Errors are means over seeds +- the sample standard deviation. Improvement = "
                "100 (1 - mean improved / mean baseline); the interval is a " + CI_METHOD + ". "
                "Every run's metrics.json and log.csv are under `runs/<experiment>/<arm>/seed-NNN/`; "
                "summary.json holds the same numbers as this table."))
    doc.add(rp.Heading("Settings common to every experiment"),
            rp.Table(["setting", "value", "why"], [list(map(str, s)) for s in _common_settings(cfg)]))
    for e in exps:
        s = summary[e.key]
        doc.add(rp.Heading(e.title), rp.Para(f"Error: {e.error_text}. Conditions: {e.conditions}."),
                rp.Table(["arm", "controller mode", "position loop", "error (mm)", "arrived"],
                         [[a.label, f"`{a.mode}`", f"{a.scenario['controller']['position_hz']} Hz",
                           _mm(s[a.name + "_error_m"]) if a.name in ("baseline", "improved")
                           else _mm(s["extra_arms"][a.name]["error_m"]),
                           f"{(s[a.name] if a.name in ('baseline', 'improved') else s['extra_arms'][a.name])['arrived']}"
                           f"/{len(s['seeds'])}"] for a in e.arms]),
                rp.Table(["setting", "value", "why"], [list(map(str, x)) for x in e.settings]),
                rp.Table(["arm", "gains (from the SIL's configuration of this scenario)"],
                         [[a.label, arm_gains(a.scenario, a.mode)] for a in e.arms]),
                rp.Para("**Finding.** " + _finding(e, s)))
        if e.key == "fig8_slip_negation":
            o = s["odometry_error_m"]
            bs = s["by_floor_side"]
            doc.add(rp.Para(
                f"Odometry error at the end: {_mm(o['baseline'])} mm without, {_mm(o['improved'])} mm "
                f"with the paper's negation ({_pct(o['improvement_pct'])}). As "
                "docs/derivations/kinematics.md derives: when one "
                "wheel slips, two triplets match the gyro exactly (the one without the slipping wheel and "
                "the one without its diagonal partner); the paper's closest-triplet rule then keeps the "
                "first in its order (9)-(12), i.e. excluding V1 = FL, V2 = RL, V3 = RR, V4 = FR, so it "
                "negates a slipping left wheel correctly and a slipping right wheel wrongly (the wrong "
                "triplet carries the whole slip)."),
                rp.Table(["floor", "seeds"] + [a.label for a in e.arms],
                         [["as drawn (patches as listed)", "odd"] + [_mm(bs["as_drawn"][a.name]) for a in e.arms],
                          ["mirrored left <-> right", "even"] + [_mm(bs["mirrored"][a.name]) for a in e.arms]]),
                rp.Para("Final position error (mm) by floor side: where the paper's rule does well and "
                        "where its tie-break works against it."))
        for path, (_, cap) in figs.items():
            if path.startswith(f"figures/{e.key}"):
                doc.add(rp.Figure(path, cap))
    sm = summary["slip_methods"]
    doc.add(rp.Heading("Slip methods on the fig8 runs"),
            rp.Para(f"Source: {sm['source']}."),
            rp.Table(["method", "odometry mode", "odometry error at the end (mm)"],
                     [[m["label"], f"`{m['odometry_mode']}`", _mm(m["error_m"])]
                      for m in sm["methods"].values()]))
    if "figures/slip_methods.png" in figs:
        doc.add(rp.Figure("figures/slip_methods.png", figs["figures/slip_methods.png"][1]))
    b = single_loop_budget(cfg.uart_baud, cfg.rpm_hz)
    doc.add(rp.Heading("Derivation: the single loop's rate on the paper's hardware"),
            rp.Para("The single loop does everything on the ATmega2560 master (16 MHz, soft float) in "
                    "one iteration: read both slaves' encoder counts over the UART, read the gyro, run "
                    "odometry and the position controller, run the four wheel-speed PIDs and send the "
                    "duties. Cycle costs per operation are the simavr measurements of docs/toolchain.md "
                    f"({', '.join(f'{k} {v}' for k, v in AVR_CYCLES.items())})."),
            rp.Table(["step", "operations", "cycles"],
                     [[st, ", ".join(f"{n} {o}" for o, n in ops.items()), str(c)] for st, ops, c in b["steps"]]
                     + [["total counted", "", str(b["counted_cycles"])],
                        [f"x {b['overhead']:g} overhead (moves, calls, compares, interrupts)", "",
                         f"{b['overhead'] * b['counted_cycles']:.0f} = {1000 * b['compute_s']:.2f} ms"]]),
            rp.Para(f"UART at {cfg.uart_baud} baud, 11 bit times per byte ({1e6 * b['uart_byte_s']:.1f} us): "
                    + ", ".join(f"{k} {v} bytes" for k, v in b["uart_bytes"].items())
                    + f", {1000 * b['uart_s']:.2f} ms per iteration (the two slave lines run in parallel, "
                    f"but the counts must arrive before the computation and the duties leave after it). "
                    f"Gyro: one 32-bit SPI transfer, {1e6 * b['gyro_s']:.0f} us. Period "
                    f"{1000 * b['period_s']:.2f} ms, so at most {b['max_hz']:.0f} Hz; the SIL needs the "
                    f"slaves' {cfg.rpm_hz} Hz tick to be a multiple of the loop rate, so the single loop "
                    f"runs at **{b['rate_hz']} Hz**. The nested loop's master runs its position loop at "
                    f"{cfg.position_hz} Hz (leaving time for the slip negation's extra triplet solves) "
                    f"and the slaves run the wheel-speed PIDs at {cfg.rpm_hz} Hz, which their own "
                    "budget allows (two PIDs and the encoder counting per ATmega32)."))
    doc.add(rp.Heading("Reproduce"),
            rp.Code(f"{meta['command']}\n# one run of any arm, e.g. the fig8 baseline, seed 1:\n"
                    "mecanav run runs/fig8_slip_negation/scenario.toml --mode nested --seed 1 --out /tmp/r"))
    return doc

