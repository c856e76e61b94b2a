"""The product firmware (build/firmware/{master,slave}.elf) in the co-simulation: the short PIL
scenario against the SIL (agreement within the tolerance derived in docs/pil.md), the lost-link
failsafe, the other faults, and `mecanav connect` on the PIL pseudo-terminal."""

from __future__ import annotations

import math
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from mecanav import pil, sil
from mecanav.result import distance_to_polyline_m

SCENARIO = Path(__file__).parent / "scenarios" / "pil_short.toml"

# docs/pil.md, "SIL vs PIL agreement": both controllers latch arrival anywhere inside the 1 cm
# disk around the goal in their own estimate (2 x 10 mm apart at worst); both calibrate the gyro
# bias for 1 s at rest from independent noise (2.5e-4 rad/s per side, sqrt(2) apart, over the
# 4.5 s run and the 1 m route: 1.6 mm 1 sigma, 4.9 mm 3 sigma); the angle random walk during the
# run (3 sigma: 2.3 mm), encoder x2 vs x4 quantisation (0.03 mm) and float vs double (< 0.01 mm):
# 27.2 mm, rounded up to 28 mm. The same bound holds for the geometric distance of the PIL path to
# the SIL path (the corner is a stop point latched the same way).
TOL_FINAL_M = 0.028
TOL_PATH_M = 0.028
TOL_HEADING_RAD = 2 * 0.02 + 0.003 + 0.005  # latch, random walk, calibration (3 sigma each)


@pytest.fixture(scope="session")
def product_fw() -> dict[str, Path]:
    fw = pil.firmware_paths()
    for p in (*fw.values(), pil.harness_path()):
        if not p.exists():
            pytest.fail(f"{p} is missing: `make pil-test` builds the firmware and the harness first")
    return fw


@pytest.fixture(scope="module")
def pil_run(product_fw, tmp_path_factory):
    return pil.run(SCENARIO, workdir=tmp_path_factory.mktemp("pil_short"))


@pytest.fixture(scope="module")
def sil_run():
    sc, _ = pil.load_scenario(SCENARIO)
    return sil.run(sc)


def test_pil_run_arrives_and_reports(pil_run):
    m = pil_run.metrics
    assert m["arrived"]
    assert m["final_error_m"] < 0.02
    rep = pil_run.info["pil"]
    assert rep["telemetry_frames"] > 400
    assert sum(rep["telemetry_rejected"].values()) == 0
    # loop timings measured on the marker pins: every iteration within its period
    assert rep["master_loop_overruns"] == 0 and rep["loop_overrun_reports"] == 0
    assert 0 < rep["master_cpu_load_pct"] < 100
    for s in ("slave0", "slave1"):
        assert 0 < rep[f"{s}_cpu_load_pct"] < 100
    # wall-clock speed depends on the machine's load: reported here, its figures live in make bench
    assert math.isfinite(m["sim_realtime_factor"]) and m["sim_realtime_factor"] > 0
    # the firmware's own counters, read from RAM by symbol: every tick ran, none overran, and its
    # longest iteration (Timer1 counts of 4 us) matches the PA0 marker's measurement
    diag = rep["firmware_diag"]
    assert diag["master"]["loops"] > 400 and diag["master"]["overruns"] == 0
    assert abs(diag["master"]["loop_ticks_max"] * 4.0 - rep["master_loop_max_us"]) <= 8.0
    for s in ("slave0", "slave1"):
        assert diag[s]["setpoints"] > 400 and diag[s]["overruns"] == 0
        assert 0 < diag[s]["load_pct"] < 100


def test_clean_run_has_no_fault_bits(pil_run):
    """A clean run: no fault bit in any slave status frame (the link monitor decodes every frame on
    both wires) and no fault flag in any telemetry frame. Before 06:27 UTC the slaves decoded a
    setpoint and encoded their status in the same 1 ms tick, which overran the tick and set
    MN_FAULT_LOOP_OVERRUN in ~10 % of the status frames (-> MN_TELEM_SLAVE_FAULT in ~20 % of the
    telemetry frames)."""
    rep = pil_run.info["pil"]
    for s in ("slave0", "slave1"):
        faults = rep["links"][s]["status_faults"]
        assert rep["links"][s]["to_master"]["frames_received"] > 400
        assert all(v == 0 for v in faults.values()), (s, faults)
    assert rep["slave_fault_reports"] == 0 and rep["gyro_fault_reports"] == 0
    assert rep["first_slave_timeout_t_s"] is None and rep["loop_overrun_reports"] == 0
    # the start-up gyro calibration ended before the route start: no frame of the run flags it
    assert rep["gyro_calibrating_reports"] == 0


def test_reference_columns_from_the_firmware(pil_run):
    """log.csv's x_ref/y_ref/theta_ref come from the firmware's MASTER_REFERENCE messages. The
    route is (0, 0) -> (0.6, 0) -> (0.6, 0.4), heading 0 throughout, so every reference point must
    lie on that polyline (to float32 rounding) with theta_ref = 0, and it is the point of the
    current segment at the estimate's along-track position, so it stays within the tracking error
    of the estimate (the controller keeps the estimate on the route within a few cm)."""
    L = pil_run.log
    ok = np.isfinite(L["x_ref"])
    assert ok.mean() > 0.95  # every telemetry row of the run after the start has its reference
    x, y, th = L["x_ref"][ok], L["y_ref"][ok], L["theta_ref"][ok]
    on_seg0 = (np.abs(y) < 1e-6) & (x >= -1e-6) & (x <= 0.6 + 1e-6)
    on_seg1 = (np.abs(x - 0.6) < 1e-6) & (y >= -1e-6) & (y <= 0.4 + 1e-6)
    assert np.all(on_seg0 | on_seg1)
    assert np.all(np.abs(th) < 1e-6)
    d = np.hypot(x - L["x_est"][ok], y - L["y_est"][ok])
    assert d.max() < 0.05, d.max()
    assert x.max() > 0.59 and y.max() > 0.39  # it went along the whole route


def test_scenario_speed_limits_reach_the_firmware(product_fw, tmp_path):
    """[speeds] v_max_mps = 0.5 goes to the master as HOST_SET_LIMITS (acknowledged MN_OK) and
    replaces its compiled 2 m/s: on the 0.6 m first leg (accelerating at 2 m/s^2 takes 0.25 s and
    6 cm, braking the same) the robot cruises at 0.5 m/s from 0.5 to 1.0 s, where the compiled
    limit would have had it near 0.9 m/s."""
    f = tmp_path / "slow.toml"
    text = SCENARIO.read_text()
    assert "v_max_mps = 2.0" in text
    f.write_text(text.replace("v_max_mps = 2.0", "v_max_mps = 0.5"))
    r = pil.run(f, workdir=tmp_path / "run")
    rep = r.info["pil"]
    assert rep["speed_limits_ack"] == 0 and rep["speeds_used"]["v_max_mps"] == 0.5
    assert not rep["speeds_differ_from_scenario"]
    L = r.log
    v = np.hypot(L["vx"], L["vy"])
    cruise = (L["t"] > 0.5) & (L["t"] < 1.0)
    assert abs(np.median(v[cruise]) - 0.5) < 0.03, np.median(v[cruise])
    assert r.metrics["arrived"]


def test_startup_gyro_calibration(pil_run):
    """The master averaged the gyro at rest for MST_GYRO_CAL_S (1 s = 100 ticks) without a restart
    (the robot stands braked, no fault) and measured the plant's start-up bias. Reference: the
    plant's own reading (truth.csv gyro_radps, every 5 ms) averaged over the same second at rest.
    The two means differ by the noise of their samples: 0.015 deg/s/sqrt(Hz) through the 77.5 Hz
    two-pole filter is ~0.15 deg/s = 2.6e-3 rad/s per sample, nearly independent at 10 ms, so
    2.6e-4 rad/s for the firmware's 100; tolerance 1e-3 rad/s (~4 sigma), while this seed's bias
    is -3.6e-3 rad/s, so a missing or sign-flipped correction fails."""
    rep = pil_run.info["pil"]
    d = rep["firmware_diag"]["master"]
    assert d["gyro_cal_samples"] == 100 and d["gyro_cal_restarts"] == 0
    b = (d["gyro_bias"] - 65536 if d["gyro_bias"] >= 32768 else d["gyro_bias"]) * 1e-5
    rest = rep["truth_gyro_at_rest"]
    assert rest["max_abs_omega_radps"] == 0.0 and rest["samples"] >= 190
    ref = rest["mean_radps"]
    assert abs(ref) > 2e-3
    assert abs(b - ref) < 1e-3, (b, ref)
    # the log's raw column is the corrected rate plus that bias
    L = pil_run.log
    # the odometry restarted when the calibration ended: at the route start (0.5 s later) its
    # heading holds only the corrected rate's error (< 1e-3 rad; without the restart, 1 s of this
    # seed's bias: 3.6e-3 rad)
    assert abs(L["theta_est"][0]) < 1e-3, L["theta_est"][0]
    assert np.allclose(L["gyro_raw"] - L["gyro_rate"], b)


def check_agreement(sil_run, pil_run):
    s, p = sil_run.log, pil_run.log
    assert sil_run.metrics["arrived"] and pil_run.metrics["arrived"]
    d_final = math.hypot(s["x"][-1] - p["x"][-1], s["y"][-1] - p["y"][-1])
    assert d_final <= TOL_FINAL_M, d_final
    d_path = distance_to_polyline_m(p["x"], p["y"], s["x"], s["y"])
    assert d_path.max() <= TOL_PATH_M, d_path.max()
    dth = abs((s["theta"][-1] - p["theta"][-1] + math.pi) % (2 * math.pi) - math.pi)
    assert dth <= TOL_HEADING_RAD
    assert abs(sil_run.metrics["final_error_m"] - pil_run.metrics["final_error_m"]) <= TOL_FINAL_M


def test_sil_and_pil_agree(pil_run, sil_run):
    check_agreement(sil_run, pil_run)


def test_sil_and_pil_agree_with_lsq_gyro_odometry(product_fw, tmp_path):
    """The same check in mode "nested" (least-squares translation, heading from the gyro)."""
    sc, _ = pil.load_scenario(SCENARIO)
    check_agreement(sil.run(sc, mode="nested"), pil.run(SCENARIO, mode="nested", workdir=tmp_path))


def test_lost_link_brakes_within_50_ms_and_master_reports(product_fw, tmp_path):
    r = pil.run(SCENARIO, faults={"silence_slave": 0, "silence_t_s": 1.0}, workdir=tmp_path)
    rep = r.info["pil"]
    fs = rep["failsafe"][0]
    assert fs["fault_t_s"] == pytest.approx(1.0, abs=1e-3)
    assert fs["brake_delay_s"] is not None and fs["brake_delay_s"] <= 0.050
    # the master notices the silent slave and reports it in its telemetry
    assert rep["first_slave_timeout_t_s"] is not None
    assert 1.0 < rep["first_slave_timeout_t_s"] <= 1.0 + 0.050 + 0.010 + 0.010
    # ... and stops the route: the other slave's motors stop being driven (PWM 0 or brake) within
    # 50 ms as well
    other = rep["failsafe"][1]
    assert other["stop_t_s"] is not None and other["stop_t_s"] - other["fault_t_s"] <= 0.050
    L = r.log
    late = L["t"] > rep["first_slave_timeout_t_s"] + 0.1
    for w in ("rl", "rr"):
        assert np.all(np.abs(L[f"rpm_set_{w}"][late]) < 1e-6)
    assert not r.metrics["arrived"]


def test_corrupted_frames_never_become_setpoints(product_fw, tmp_path):
    r = pil.run(SCENARIO, faults={"corrupt_link": 1, "corrupt_rate": 0.003, "corrupt_t_s": 0.0}, workdir=tmp_path)
    clean = r.info["pil"]["links"]["slave0"]
    for d in ("to_slave", "to_master"):  # the monitor matches every frame of the clean link
        assert clean[d]["frames_sent"] > 400
        assert clean[d]["frames_received"] == clean[d]["frames_sent"]
        assert clean[d]["frames_altered"] == 0 and clean[d]["frames_rejected"] == 0
    link = r.info["pil"]["links"]["slave1"]
    for d in ("to_slave", "to_master"):
        assert link[d]["corrupted"] > 5
        # every corrupted frame rejected by the CRC; none decoded into something that was not sent
        assert link[d]["frames_altered"] == 0
        assert link[d]["frames_rejected"] >= 1
    # a corrupted byte that becomes 0x00 splits one frame into two rejected pieces: each corrupted
    # byte adds at most one piece to the count
    ts = link["to_slave"]
    assert ts["frames_received"] + ts["frames_rejected"] <= ts["frames_sent"] + ts["corrupted"]
    assert ts["frames_received"] < ts["frames_sent"]  # the corrupted frames did not arrive
    # the robot stays on its route (the stale setpoints hold or the master stops it)
    assert r.metrics["max_path_error_m"] < 0.05


def test_frozen_encoder_is_flagged(product_fw, tmp_path):
    r = pil.run(SCENARIO, faults={"freeze_wheel": 2, "freeze_t_s": 0.8}, workdir=tmp_path)
    L = r.log
    after = L["t"] > 1.0
    # degraded odometry is flagged: the slip identifier judges some wheel slipping in most of the
    # frames after the freeze (with the gyro it can name the diagonal pair, not the wheel:
    # DESIGN section 3, so any wheel's flag counts)
    flagged = np.zeros(np.count_nonzero(after), dtype=bool)
    for w in ("fl", "fr", "rl", "rr"):
        flagged |= L[f"slip_flag_{w}"][after] > 0
    assert flagged.mean() > 0.2
    assert r.info["pil"]["encoders"][2]["frozen"] == 1


def test_dropped_gyro_is_reported_and_odometry_falls_back(product_fw, tmp_path):
    r = pil.run(SCENARIO, faults={"gyro_drop_t_s": 0.8}, workdir=tmp_path)
    rep = r.info["pil"]
    assert rep["first_gyro_fault_t_s"] is not None and 0.8 <= rep["first_gyro_fault_t_s"] <= 0.8 + 0.1
    L = r.log
    # every frame after the drop carries the gyro fault flag
    assert rep["gyro_fault_reports"] >= np.count_nonzero(L["t"] > 0.9)
    # wheels-only odometry still brings the robot home on a non-slipping floor
    assert r.metrics["arrived"]


def test_connect_on_the_pil_pty(product_fw, tmp_path):
    """`mecanav connect` against the PIL pseudo-terminal: goal sent, robot arrives, telemetry in the log."""
    sc, _ = pil.load_scenario(SCENARIO)
    wd = tmp_path
    settings = pil.scenario_settings(sc, "nested-slip", sc.seed, wd, product_fw)
    settings.update({"host": "pty", "realtime": 1, "host.pty_path_file": wd / "pty", "duration_s": 30.0,
                     "out.summary": wd / "summary.json", "out.truth": wd / "truth.csv", "host.log": wd / "host.log"})
    pil.write_settings(wd / "pil.cfg", settings)
    harness = subprocess.Popen([str(pil.harness_path()), str(wd / "pil.cfg")], stdout=subprocess.DEVNULL)
    try:
        t_end = time.monotonic() + 10
        while not (wd / "pty").exists() and time.monotonic() < t_end:
            time.sleep(0.01)
        port = (wd / "pty").read_text().strip()
        time.sleep(0.3)  # let the chips boot (as a user would wait for the board)
        goal = (0.5, 0.2, 0.0)
        cli = subprocess.run([sys.executable, "-m", "mecanav.cli", "connect", port, "--goal", *map(str, goal),
                              "--telemetry-ms", "20", "--until-arrived", "--duration", "20", "--log",
                              str(wd / "telemetry.csv"), "--quiet"], capture_output=True, text=True, timeout=60)
    finally:
        harness.terminate()
        harness.wait(timeout=10)
    assert cli.returncode == 0, cli.stdout + cli.stderr
    rows = np.genfromtxt(wd / "telemetry.csv", delimiter=",", names=True)
    assert len(rows) > 20
    assert rows["flags"][-1].astype(int) & 1  # the master reports arrival
    assert math.hypot(rows["x_m"][-1] - goal[0], rows["y_m"][-1] - goal[1]) < 0.02  # its estimate
    truth = pil.read_truth(wd / "truth.csv")
    # the truth file is flushed at exit; the true position at the end is at the goal too
    assert math.hypot(truth["x_m"][-1] - goal[0], truth["y_m"][-1] - goal[1]) < 0.03


def test_scripted_stop_from_the_scenario(product_fw, tmp_path):
    """A [[pil.host]] stop command at 1.0 s: the master stops the route (setpoints 0)."""
    f = tmp_path / "stop.toml"
    f.write_text(SCENARIO.read_text() + '\n[[pil.host]]\nt_s = 1.0\ntype = "stop"\n')
    r = pil.run(f, workdir=tmp_path / "run")
    L = r.log
    late = L["t"] > 1.05
    for w in ("fl", "fr", "rl", "rr"):
        assert np.all(np.abs(L[f"rpm_set_{w}"][late]) < 1e-6)
    assert not r.metrics["arrived"]
    # stopped where it was at 1 s, not at the goal
    i = np.searchsorted(L["t"], 1.0)
    assert math.hypot(L["x"][-1] - L["x"][i], L["y"][-1] - L["y"][i]) < 0.15
