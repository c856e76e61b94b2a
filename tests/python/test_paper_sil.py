"""The paper pipeline on the real SIL (tiny runs): numbers recomputed from the saved logs, and
`mecanav run` writing what the run API returned."""

from __future__ import annotations

import json
import math
import statistics

import numpy as np
import pytest

from mecanav import cli, outputs, paper, sil

from fake_runs import route_distance

TINY = paper.PaperConfig(fig9_length_m=0.5, fig10_length_m=0.6, fig8_length_m=0.8, settle_margin_s=0.5,
                         fig10_sweep_hz=(10,))


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    out = tmp_path_factory.mktemp("sil") / "paper"
    res = paper.run_paper(out, seeds=2, jobs=2, cfg=TINY)
    return out, res


def test_summary_recomputed_from_the_sil_logs(report):
    out, _ = report
    s = json.loads((out / "summary.json").read_text())
    spec = {"fig9_open_vs_closed": (TINY.fig9_length_m, "lateral"),
            "fig10_single_vs_nested": (TINY.fig10_length_m, "path"),
            "fig8_slip_negation": (TINY.fig8_length_m, "final")}
    for key, (length, kind) in spec.items():
        per_arm = {}
        for arm in ("baseline", "improved"):
            v = []
            for d in sorted((out / "runs" / key / arm).glob("seed-*")):
                log = outputs.read_log_csv(d / "log.csv")
                x, y = log["x"], log["y"]
                if kind == "lateral":
                    v.append(abs(y[-1]))
                elif kind == "path":
                    v.append(math.sqrt(float(np.mean(route_distance(x, y, length) ** 2))))
                else:
                    v.append(math.hypot(x[-1] - length, y[-1]))
            per_arm[arm] = v
        b, i = per_arm["baseline"], per_arm["improved"]
        assert len(b) == len(i) == 2
        e = s[key]
        assert e["baseline_error_m"]["mean"] == pytest.approx(statistics.fmean(b), rel=1e-6, abs=1e-9)
        assert e["baseline_error_m"]["std"] == pytest.approx(statistics.stdev(b), rel=1e-6, abs=1e-9)
        assert e["improved_error_m"]["mean"] == pytest.approx(statistics.fmean(i), rel=1e-6, abs=1e-9)
        want = 100 * (1 - statistics.fmean(i) / statistics.fmean(b))
        assert e["improvement_pct"]["mean"] == pytest.approx(want, rel=1e-6, abs=1e-6)


def test_slip_methods_replay_matches_the_loops_own_estimate(report):
    out, _ = report
    s = json.loads((out / "summary.json").read_text())
    sm = s["slip_methods"]
    assert "fed again through the core odometry" in sm["source"]
    assert set(sm["methods"]) == {"wheels", "lsq_gyro", "paper_triplet", "slip_id"}
    # the nested runs' in-loop odometry is least squares + gyro: the replay must reproduce it
    assert s["fig8_slip_negation"]["replay_check_m"]["max_abs_diff_lsq_gyro_vs_in_loop"] < 2e-3


def test_cli_run_on_a_shipped_scenario_writes_what_the_api_returns(tmp_path):
    out = tmp_path / "run"
    assert cli.main(["run", "straight", "--out", str(out), "--seed", "3", "--no-mcap"]) == 0
    r = sil.run("straight", seed=3)
    back = outputs.read_log_csv(out / "log.csv")
    for c in ("t", "x", "y", "theta", "x_est", "enc_fl", "gyro_rate", "rpm_meas_rr", "slip_flag_fl"):
        np.testing.assert_array_equal(back[c], r.log[c], err_msg=c)
    m = json.loads((out / "metrics.json").read_text())
    for k in ("final_error_m", "rms_path_error_m", "odom_final_error_m", "arrived"):
        assert m[k] == r.metrics[k]
    assert m["run"]["seed"] == 3 and m["run"]["mode"] == "nested"
    # the scenario.toml written beside it is the scenario as run: rerunning it gives the same log
    from mecanav import scenario
    again = scenario.load(out / "scenario.toml")
    assert again.data == r.scenario.data
    r2 = sil.run(out / "scenario.toml")
    np.testing.assert_array_equal(r2.log["x"], r.log["x"])


def test_cli_bad_scenario_key_writes_nothing(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('[route]\ngoal = [1.0, 0.0, 0.0]\n[speeds]\nv_max_mps = 99.0\n')
    out = tmp_path / "out"
    assert cli.main(["run", str(bad), "--out", str(out)]) == 2
    assert not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.toml"]


def test_ctrl_c_during_the_paper_run_leaves_nothing(tmp_path):
    """SIGINT to the whole process group (what Ctrl-C does) while the workers run: exit 130 quickly,
    no report directory, no temporary directory."""
    import os
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "rep"
    p = subprocess.Popen([sys.executable, "-m", "mecanav.cli", "paper", "--out", str(out), "--seeds", "40",
                          "--jobs", "2"], start_new_session=True, stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True,
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.monotonic() + 60
    while not any(".tmp-" in n for n in os.listdir(tmp_path)):  # the runs have started
        assert p.poll() is None and time.monotonic() < deadline, "mecanav paper did not start"
        time.sleep(0.05)
    time.sleep(1.0)
    os.killpg(p.pid, signal.SIGINT)
    try:
        _, err = p.communicate(timeout=30)
    except subprocess.TimeoutExpired:
        os.killpg(p.pid, signal.SIGKILL)
        raise AssertionError("mecanav paper did not stop after Ctrl-C")
    assert p.returncode == 130, err
    assert "interrupted" in err
    assert os.listdir(tmp_path) == []


def test_single_loop_budget_uses_the_frames_the_sil_sends():
    """The budget's UART bytes per loop tick are those the SIL's links carry (two slaves, one frame
    each way per tick)."""
    r = sil.run("straight", mode="single", seed=1)
    per_tick = r.info["uart_bytes"] / r.info["position_ticks"]
    assert per_tick == pytest.approx(2 * sum(paper.UART_FRAME_BYTES.values()), rel=0.01)
