"""The co-simulation harness (pil/) against its own test firmware (tests/pil/fw): every simavr part
checked against what the wiring and the datasheets say, independently of the product firmware."""

from __future__ import annotations

import numpy as np
import pytest

from mecanav import pil

from conftest import decode_telemetry, duty_cmd


def base(fw, **extra):
    s = {"master.elf": fw["master"], "slave0.elf": fw["slave"], "slave1.elf": fw["slave"],
         "duration_s": 1.0, "seed": 3}
    s.update(extra)
    return s


@pytest.fixture(scope="module")
def drive_run(test_fw, tmp_path_factory):
    """Drive 0.05..0.6 s with 300/800 duty forward on all wheels, then duty 0 (the bridge shorts the
    motor for the off time: the wheels coast down with the short-circuit brake and stand still by 2 s)."""
    script = [(0.05, duty_cmd(300, 300, 300, 300)), (0.6, duty_cmd(0, 0, 0, 0))]
    return pil.run_harness(base(test_fw, duration_s=2.0), tmp_path_factory.mktemp("drive"), host_script=script)


def test_chips_run_in_lockstep(drive_run):
    chips = drive_run.summary["chips"]
    cycles = [chips[c]["cycles"] for c in ("master", "slave0", "slave1")]
    assert min(cycles) >= 2.0 * pil.F_CPU_HZ
    # each chip ends within one batch (+ one instruction) of the others
    assert max(cycles) - min(cycles) <= 32 + 8
    assert all(chips[c]["state"] in ("running", "sleeping") for c in chips)


def test_pwm_duty_and_dir_reach_the_plant(drive_run):
    tr = drive_run.truth
    on = (tr["t_s"] > 0.1) & (tr["t_s"] < 0.55)
    # test firmware: OCR1x = 300 - 1 in mode 14 with ICR1 = 799 -> (OCR + 1) / (TOP + 1) = 300/800
    for w in ("fl", "fr", "rl", "rr"):
        assert np.allclose(tr[f"duty_{w}"][on], 300 / 800, atol=1e-9)
        assert np.all(tr[f"brake_{w}"][on] == 0)
    # before the host's command the master forwards duty 0: PWM pin low, no brake
    early = (tr["t_s"] > 0.025) & (tr["t_s"] < 0.045)
    assert np.all(tr["duty_fl"][early] == 0) and np.all(tr["brake_fl"][early] == 0)
    # after the stop command the duty is 0 again
    assert np.all(tr["duty_rr"][tr["t_s"] > 0.65] == 0)


def test_encoder_counts_on_the_slaves_match_the_plant(drive_run):
    tel = decode_telemetry(drive_run)
    tr = drive_run.truth
    # the robot moved: ~0.5 s at 37.5 % duty
    assert tr["x_m"][-1] > 0.2
    # at the end the wheels stand still; the slaves' x2 counts (A edges only) must equal the plant's
    # x4 count / 2 (an A edge is every second quadrature edge), to within one count of rounding
    for k, w in enumerate(("fl", "fr", "rl", "rr")):
        plant_x4 = tr[f"count_{w}"][-1]
        slave_x2 = tel[f"c_{w}"][-1]
        assert plant_x4 > 10000
        assert abs(slave_x2 - plant_x4 / 2) <= 1, (w, slave_x2, plant_x4)
    # no edge was lost, and each reached its pin within a few cycles of the plant's edge time: cycle
    # timers run between instructions (longest AVR instruction: 5 cycles) and a chip may be one
    # instruction ahead of the master when the plant step runs
    for e in drive_run.summary["encoders"]:
        assert e["dropped"] == 0
        assert e["edges_out"] > 10000
        assert e["max_delay_cycles"] <= 8
        assert e["mean_delay_cycles"] < 2
    assert drive_run.summary["plant"]["edges_dropped"] == 0


def test_uart_frame_time_is_the_real_8n1_frame(drive_run):
    links = drive_run.summary["links"]
    # 250000 baud 8N1: 10 bits of 64 cycles (UBRR = 3, U2X = 0: 16 * (3 + 1))
    for l in ("slave0", "slave1"):
        for d in ("to_slave", "to_master"):
            assert links[l][d]["cycles_per_byte"] == 10 * 16 * 4
            assert links[l][d]["baud_mismatch"] == 0
    # host link 115200 with U2X, UBRR 16: 8 * 17 = 136 cycles per bit
    assert drive_run.summary["host"]["cycles_per_byte"] == 10 * 8 * 17
    # every tick the master sends 5 bytes per slave, each slave answers 10
    ticks = drive_run.summary["loops"]["master_position_loop"]["iterations"]
    assert abs(links["slave0"]["to_slave"]["bytes"] - 5 * ticks) <= 5
    assert abs(links["slave0"]["to_master"]["bytes"] - 10 * ticks) <= 10
    # the master's loop sends 26 telemetry bytes at 115200 (U2X, UBRR 16: 8 * 17 = 136 cycles per
    # bit): it cannot take less than the 24 bytes that queue behind the 2-byte transmit buffer
    assert drive_run.summary["loops"]["master_position_loop"]["min_cycles"] >= 24 * 10 * 136


def test_gyro_frames_have_valid_parity_and_follow_the_plant(test_fw, tmp_path):
    # spin in place: FL, RL backwards, FR, RR forwards -> positive yaw rate
    script = [(0.02, duty_cmd(-250, 250, -250, 250))]
    r = pil.run_harness(base(test_fw, duration_s=0.8), tmp_path, host_script=script)
    tel = decode_telemetry(r)
    g = tel["gyro"].astype(np.int64)
    assert np.all(tel["ok"] == 1)  # P0 over 31:16 and P over 31:0 both odd in every response
    st = (g >> 26) & 3
    assert st[0] == 0  # power-up response
    assert np.all(st[5:] == 1)  # then valid sensor data
    rate = ((g >> 10) & 0xFFFF).astype(np.int64)
    rate = np.where(rate >= 0x8000, rate - 0x10000, rate)
    tr = r.truth
    late = tel["t"] > 0.5
    # the rate field is the plant's ADXRS450 reading (80 LSB per deg/s) one frame earlier; compare
    # the mean over the steady part with the plant's own reading over the same time
    plant_mean = np.mean(tr["gyro_lsb"][tr["t_s"] > 0.5])
    assert plant_mean > 800  # > 10 deg/s: the test is about a real signal
    assert abs(np.mean(rate[late]) - plant_mean) < 0.02 * plant_mean


def test_gyro_bad_parity_and_drop(test_fw, tmp_path):
    r = pil.run_harness(base(test_fw, duration_s=0.5, **{"gyro.bad_parity_every": 7, "fault.gyro_drop_t_s": 0.3}),
                        tmp_path)
    tel = decode_telemetry(r)
    before = tel["t"] < 0.28
    bad = np.count_nonzero(tel["ok"][before] == 0)
    n = np.count_nonzero(before)
    assert abs(bad - n // 7) <= 1
    after = tel["t"] > 0.33
    assert np.all(tel["gyro"][after] == 0) and np.all(tel["ok"][after] == 0)


def test_silenced_slave_brakes_by_its_watchdog(test_fw, tmp_path):
    script = [(0.02, duty_cmd(200, 200, 200, 200))]
    r = pil.run_harness(base(test_fw, duration_s=0.5, **{"fault.silence_slave": 0, "fault.silence_t_s": 0.25}),
                        tmp_path, host_script=script)
    fs = r.summary["failsafe"][0]
    # test slave: brakes after 30 ms without a command, counted on its 1 kHz tick; the last command
    # arrived up to one 10 ms master period before the cut; the plant samples every 0.5 ms
    assert 0.030 - 0.010 - 0.0015 <= fs["brake_delay_s"] <= 0.030 + 0.0015
    # the test master does not react to a lost slave: the other slave keeps driving
    assert r.summary["failsafe"][1]["stop_t_s"] is None and r.summary["failsafe"][1]["brake_t_s"] is None
    tr = r.truth
    assert np.all(tr["brake_rl"][tr["t_s"] > 0.3] == 0)  # the other slave keeps driving


def test_frozen_encoder_stops_counting(test_fw, tmp_path):
    script = [(0.02, duty_cmd(300, 300, 300, 300))]
    r = pil.run_harness(base(test_fw, duration_s=0.6, **{"fault.freeze_wheel": 2, "fault.freeze_t_s": 0.3}),
                        tmp_path, host_script=script)
    tel = decode_telemetry(r)
    late = tel["t"] > 0.35
    assert np.ptp(tel["c_rl"][late]) == 0
    assert np.ptp(tel["c_fl"][late]) > 1000
    assert r.truth["count_rl"][-1] > 2 * tel["c_rl"][-1] + 1000  # the wheel kept turning


def test_corrupted_bytes_at_the_configured_rate(test_fw, tmp_path):
    rate = 0.02
    r = pil.run_harness(base(test_fw, duration_s=1.0, **{"fault.corrupt_link": 1, "fault.corrupt_rate": rate,
                                                        "fault.corrupt_t_s": 0.0}), tmp_path)
    l = r.summary["links"]["slave1"]
    n = l["to_slave"]["bytes"] + l["to_master"]["bytes"]
    k = l["to_slave"]["corrupted"] + l["to_master"]["corrupted"]
    # binomial(n, p): mean n p, sd sqrt(n p (1 - p)); 5 sd bounds
    mean, sd = n * rate, (n * rate * (1 - rate)) ** 0.5
    assert abs(k - mean) < 5 * sd
    assert r.summary["links"]["slave0"]["to_slave"]["corrupted"] == 0


def test_pty_host_link(test_fw, tmp_path):
    """host = pty: a program on the pseudo-terminal talks to the master's USART0 (real-time pacing)."""
    import subprocess
    import time

    import serial

    path_file = tmp_path / "pty_path"
    s = base(test_fw, duration_s=1.5, host="pty", realtime=1, **{"host.pty_path_file": path_file,
                                                                 "out.summary": tmp_path / "summary.json",
                                                                 "out.truth": tmp_path / "truth.csv"})
    pil.write_settings(tmp_path / "pil.cfg", s)
    proc = subprocess.Popen([str(pil.harness_path()), str(tmp_path / "pil.cfg")], stdout=subprocess.PIPE, text=True)
    try:
        t_end = time.monotonic() + 10
        while not path_file.exists() and time.monotonic() < t_end:
            time.sleep(0.01)
        port = path_file.read_text().strip()
        assert port in proc.stdout.readline()  # the path is printed too
        with serial.serial_for_url(port, baudrate=115200, timeout=0.05) as ser:
            ser.write(duty_cmd(250, 250, 250, 250))
            data = bytearray()
            while proc.poll() is None:
                try:
                    data += ser.read(4096)
                except serial.SerialException:  # the harness ended and closed the pty
                    break
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0
    frames = data.count(b"T")  # at least one 'T' per 26-byte frame
    assert len(data) >= 26 * 100  # ~150 frames in 1.5 s at 100 Hz; some may be lost before we opened
    assert frames >= 100
    summary = pil.json.loads((tmp_path / "summary.json").read_text())
    assert summary["host"]["bytes_to_master"] == 9
    truth = pil.read_truth(tmp_path / "truth.csv")
    assert truth["x_m"][-1] > 0.05  # the duty command reached the wheels
    # real-time pacing: 1.5 s simulated take at least ~1.5 s
    assert summary["wall_time_s"] >= 1.4


def test_deterministic_for_a_seed(test_fw, tmp_path):
    """Same settings and seed -> byte-identical truth and host logs (no wall clock, no threads)."""
    script = [(0.02, duty_cmd(300, -200, 100, 250))]
    runs = [pil.run_harness(base(test_fw, duration_s=0.4), tmp_path / f"r{i}", host_script=script) for i in range(2)]
    assert (runs[0].workdir / "truth.csv").read_bytes() == (runs[1].workdir / "truth.csv").read_bytes()
    assert runs[0].host_rx == runs[1].host_rx
    other = pil.run_harness(base(test_fw, duration_s=0.4, seed=4), tmp_path / "r_other", host_script=script)
    assert (other.workdir / "truth.csv").read_bytes() != (runs[0].workdir / "truth.csv").read_bytes()
