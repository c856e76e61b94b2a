"""The paper report: its table and summary.json are computed from the saved runs."""

from __future__ import annotations

import json
import math
import os
import re
import statistics

import numpy as np
import pytest

from mecanav import outputs, paper

from fake_runs import fake_runner, route_distance

KEYS = ("fig9_open_vs_closed", "fig10_single_vs_nested", "fig8_slip_negation")
TINY = paper.PaperConfig(fig9_length_m=0.4, fig10_length_m=0.6, fig8_length_m=0.6, settle_margin_s=0.5)


def _recompute(out, key, arm, length):
    """Per-seed errors of one arm, from the saved log.csv / metrics.json only."""
    base = out / "runs" / key / arm
    errs = {"lateral": [], "rms_path": [], "final": [], "odom": []}
    for d in sorted(base.glob("seed-*")):
        log = outputs.read_log_csv(d / "log.csv")
        x, y = log["x"], log["y"]
        errs["lateral"].append(abs(y[-1] - 0.0))
        errs["rms_path"].append(math.sqrt(float(np.mean(route_distance(x, y, length) ** 2))))
        errs["final"].append(math.hypot(x[-1] - length, y[-1]))
        errs["odom"].append(math.hypot(x[-1] - log["x_est"][-1], y[-1] - log["y_est"][-1]))
        m = json.loads((d / "metrics.json").read_text())
        assert m["run"]["arm"] == arm
    return errs


def _check(entry, base, imp):
    assert entry["baseline_error_m"]["mean"] == pytest.approx(statistics.fmean(base), rel=1e-9)
    assert entry["baseline_error_m"]["std"] == pytest.approx(statistics.stdev(base), rel=1e-9)
    assert entry["improved_error_m"]["mean"] == pytest.approx(statistics.fmean(imp), rel=1e-9)
    assert entry["improved_error_m"]["std"] == pytest.approx(statistics.stdev(imp), rel=1e-9)
    want = 100.0 * (1.0 - statistics.fmean(imp) / statistics.fmean(base))
    assert entry["improvement_pct"]["mean"] == pytest.approx(want, rel=1e-9)
    lo, hi = entry["improvement_pct"]["ci95_low"], entry["improvement_pct"]["ci95_high"]
    # with 2 seeds the bootstrap can only pick (a,a), (a,b), (b,b): its range is bounded by the
    # improvements of the single seeds
    singles = [100 * (1 - i / b) for b, i in zip(base, imp)]
    assert min(singles) - 1e-9 <= lo <= want <= hi <= max(singles) + 1e-9


@pytest.fixture(scope="module")
def tiny_report(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper") / "report"
    res = paper.run_paper(out, seeds=2, jobs=2, cfg=TINY, runner=fake_runner)
    return out, res


def test_summary_has_every_key(tiny_report):
    out, _ = tiny_report
    s = json.loads((out / "summary.json").read_text())
    for k in KEYS:
        e = s[k]
        for sub in ("baseline_error_m", "improved_error_m"):
            assert set(e[sub]) >= {"mean", "std"}
        assert set(e["improvement_pct"]) >= {"mean", "ci95_low", "ci95_high"}
        assert e["seeds"] == [1, 2]
        assert isinstance(e["conditions"], str) and e["conditions"]
    assert s["fig9_open_vs_closed"]["paper_improvement_pct"] == 91
    assert s["fig10_single_vs_nested"]["paper_improvement_pct"] == 80
    assert s["fig8_slip_negation"]["paper_improvement_pct"] is None
    methods = s["slip_methods"]["methods"]
    assert set(methods) == {"wheels", "lsq_gyro", "paper_triplet", "slip_id"}
    for m in methods.values():
        assert "mean" in m["error_m"] and "std" in m["error_m"]
    assert s["slip_methods"]["seeds"] == [1, 2] and s["slip_methods"]["conditions"]


def test_table_is_computed_from_the_saved_runs(tiny_report):
    out, res = tiny_report
    s = json.loads((out / "summary.json").read_text())
    lengths = {"fig9_open_vs_closed": TINY.fig9_length_m, "fig10_single_vs_nested": TINY.fig10_length_m,
               "fig8_slip_negation": TINY.fig8_length_m}
    which = {"fig9_open_vs_closed": "lateral", "fig10_single_vs_nested": "rms_path", "fig8_slip_negation": "final"}
    md = (out / "report.md").read_text()
    for k in KEYS:
        b = _recompute(out, k, "baseline", lengths[k])[which[k]]
        i = _recompute(out, k, "improved", lengths[k])[which[k]]
        assert len(b) == len(i) == 2
        _check(s[k], b, i)
        # the report's row shows these numbers (mm, one decimal)
        cell = f"{1000 * statistics.fmean(b):.1f} +- {1000 * statistics.stdev(b):.1f}"
        row = next(line for line in md.splitlines() if line.startswith(f"| {k}:"))
        assert cell in row
        assert f"{100 * (1 - statistics.fmean(i) / statistics.fmean(b)):.0f} %" in row
    ob = _recompute(out, "fig8_slip_negation", "baseline", TINY.fig8_length_m)["odom"]
    oi = _recompute(out, "fig8_slip_negation", "improved", TINY.fig8_length_m)["odom"]
    o = s["fig8_slip_negation"]["odometry_error_m"]
    assert o["baseline"]["mean"] == pytest.approx(statistics.fmean(ob), rel=1e-9)
    assert o["improved"]["mean"] == pytest.approx(statistics.fmean(oi), rel=1e-9)
    assert res["table"].strip().splitlines()[0].startswith("| experiment |")


def test_same_seeds_and_scenario_in_both_arms(tiny_report):
    out, _ = tiny_report
    for k in KEYS:
        seeds = {arm: sorted(p.name for p in (out / "runs" / k / arm).glob("seed-*"))
                 for arm in ("baseline", "improved")}
        assert seeds["baseline"] == seeds["improved"] == ["seed-001", "seed-002"]
    # fig9/fig8: the arms' scenarios are identical; fig10 differs only in the single loop's rate
    import tomllib
    for k in ("fig9_open_vs_closed", "fig8_slip_negation"):
        a = tomllib.loads((out / "runs" / k / "baseline" / "scenario.toml").read_text())
        b = tomllib.loads((out / "runs" / k / "improved" / "scenario.toml").read_text())
        assert a == b
    a = tomllib.loads((out / "runs" / "fig10_single_vs_nested" / "baseline" / "scenario.toml").read_text())
    b = tomllib.loads((out / "runs" / "fig10_single_vs_nested" / "improved" / "scenario.toml").read_text())
    assert a["controller"].pop("position_hz") == paper.single_loop_budget()["rate_hz"]
    b["controller"].pop("position_hz")
    assert a == b


def test_report_html_and_figures(tiny_report):
    out, _ = tiny_report
    html = (out / "report.html").read_text()
    assert html.startswith("<!DOCTYPE html>") and "<table>" in html
    for src in re.findall(r'<img src="([^"]+)"', html):
        assert (out / src).read_bytes()[:4] == b"\x89PNG"
    for name in ("fig9_open_vs_closed_paths.png", "fig10_single_vs_nested_error.png", "fig10_oscillation.png"):
        assert (out / "figures" / name).exists()
    md = (out / "report.md").read_text()
    assert "Derivation: the single loop's rate" in md and "why" in md


def test_a_failing_run_leaves_no_report(tmp_path):
    dest = tmp_path / "report"
    with pytest.raises(RuntimeError):
        paper.run_paper(dest, seeds=2, jobs=1, cfg=TINY, runner=_fails_on_third_run())
    assert not dest.exists()
    assert os.listdir(tmp_path) == []


class _fails_on_third_run:
    def __init__(self):
        self.n = 0

    def __call__(self, scenario, mode, seed):
        self.n += 1
        if self.n == 3:
            raise RuntimeError("simulated crash in the third run")
        return fake_runner(scenario, mode, seed)


def test_bad_arguments():
    from mecanav.errors import InputError

    with pytest.raises(InputError, match="--seeds"):
        paper.run_paper("/nonexistent/x", seeds=0, runner=fake_runner)
    with pytest.raises(InputError, match="--jobs"):
        paper.run_paper("/nonexistent/x", seeds=2, jobs=0, runner=fake_runner)


def test_single_loop_budget_arithmetic():
    b = paper.single_loop_budget(115200, 1000)
    # re-add the cycle table by hand from DESIGN's costs
    cyc = 0
    for _, ops, c in b["steps"]:
        assert c == sum(paper.AVR_CYCLES[o] * n for o, n in ops.items())
        cyc += c
    assert b["counted_cycles"] == cyc
    assert b["uart_s"] == pytest.approx(sum(paper.UART_FRAME_BYTES.values()) * 11 / 115200)
    assert b["period_s"] == pytest.approx(b["overhead"] * cyc / 16e6 + b["uart_s"] + b["gyro_s"])
    assert b["rate_hz"] <= b["max_hz"] and 1000 % b["rate_hz"] == 0
    # a faster UART can only allow a faster (or equal) loop
    assert paper.single_loop_budget(1_000_000, 1000)["rate_hz"] >= b["rate_hz"]
