"""mecanav characterize and mecanav replay: the fit checked against the plant's own values (the
unit it drew for the seed, charact_truth's equilibrium of the plant's equations), never against
the fit's output; wiring faults named; bad logs refused by column and row."""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, os.path.dirname(__file__))
import charact_truth as T  # noqa: E402

from mecanav import characterize as C  # noqa: E402
from mecanav import characterize_log as CL  # noqa: E402
from mecanav import sil  # noqa: E402
from mecanav.errors import InputError, MecanavError  # noqa: E402

SEEDS = range(1, 11)
MECANAV = [sys.executable, "-m", "mecanav.cli"]


_keep: list = []


@pytest.fixture(scope="module")
def fits():
    out = {}
    tests = C.routine()
    for seed in SEEDS:
        logs = C.run_routine(tests, seed)
        s = sil.Simulation(tests[0].scenario, seed=seed)
        _keep.append(s)  # the plant's params below point into it
        out[seed] = (logs, C.fit(logs), s.sim.plant.params, T.unit_values(s.sim.plant))
    return out


def test_fit_recovers_the_plant_10_seeds(fits):
    """kV (3 axes) within 3 %, kS (forward, strafe) within 10 %, radius and lateral scale within
    0.003 of the mean of the four drawn radii, the paper's R within 1 % of (lx + ly)/sqrt 2, the
    gyro bias within its noise, for every seed."""
    errs = {seed: T.fit_errors(res, p, u) for seed, (_, res, p, u) in fits.items()}
    bad = {seed: T.failures(res, p, u) for seed, (_, res, p, u) in fits.items()}
    assert not any(bad.values()), bad
    # and the bounds are not trivially met: the nominal values (no fit) would miss some
    nominal_scale_err = [abs(float(np.mean(u["wheel_radius_m"])) / p.wheel_radius_m - 1) for _, _, p, u in fits.values()]
    assert max(nominal_scale_err) > max(e["radius_scale"][0] for e in errs.values())


def _flip(logs, wheel, what):
    out = {}
    i = ("fl", "fr", "rl", "rr").index(wheel)
    for k, lg in logs.items():
        c, d = lg.counts.copy(), lg.duty.copy()
        if what == "encoder":
            c[:, i] *= -1
        else:
            d[:, i] *= -1
        out[k] = CL.RobotLog(t_s=lg.t_s, counts=c, gyro_radps=lg.gyro_radps, duty=d, truth=lg.truth,
                             source=lg.source, report=dict(lg.report))
    return out


@pytest.mark.parametrize("wheel", ["fl", "rr"])
@pytest.mark.parametrize("what", ["encoder", "motor"])
def test_swapped_direction_is_named(fits, wheel, what):
    logs = fits[1][0]
    res = C.fit(_flip(logs, wheel, what))
    key = "encoder_swapped" if what == "encoder" else "motor_swapped"
    other = "motor_swapped" if what == "encoder" else "encoder_swapped"
    assert res["wheel_directions"][key] == [wheel]
    assert res["wheel_directions"][other] == []
    assert "wiring" in res["verdict"] and wheel in res["verdict"]
    assert "forward" not in res  # not fitted around


def test_correct_wiring_passes(fits):
    for seed, (_, res, _, _) in fits.items():
        assert res["wheel_directions"]["encoder_swapped"] == [] and res["wheel_directions"]["motor_swapped"] == []


# ---- bad logs ----------------------------------------------------------------------------------

def _write(tmp_path, header, rows, name="log.csv"):
    p = tmp_path / name
    p.write_text(",".join(header) + "\n" + "\n".join(",".join(str(v) for v in r) for r in rows) + "\n")
    return p


HDR = ["t [s]", "count_fl [count]", "count_fr [count]", "count_rl [count]", "count_rr [count]", "gyro_z [rad/s]"]


def _rows(n=50, step=10):
    return [[0.01 * k, step * k, step * k, step * k, step * k, 0.0] for k in range(n)]


def test_missing_column_named(tmp_path):
    p = _write(tmp_path, HDR[:-1], [r[:-1] for r in _rows()])
    with pytest.raises(InputError, match="gyro_z"):
        CL.read_csv(p)


def test_unknown_column_named_and_mapping(tmp_path):
    p = _write(tmp_path, HDR + ["temp [C]"], [r + [20] for r in _rows()])
    with pytest.raises(InputError, match="'temp'.*unknown column, row 1"):
        CL.read_csv(p)
    assert len(CL.read_csv(p, ignore=("temp",))) == 50
    h = ["t [s]", "enc_lf [count]"] + HDR[2:]
    q = _write(tmp_path, h, _rows(), "mapped.csv")
    assert CL.read_csv(q, mapping={"enc_lf": "count_fl"}).counts[-1, 0] == 490


def test_units_that_disagree(tmp_path):
    h = HDR + ["setpoint_fl [rad/s]", "setpoint_fr [rpm]", "setpoint_rl [rad/s]", "setpoint_rr [rad/s]"]
    p = _write(tmp_path, h, [r + [1, 1, 1, 1] for r in _rows()])
    with pytest.raises(InputError, match="setpoint_fl .. setpoint_rr.*units disagree"):
        CL.read_csv(p)
    bad = _write(tmp_path, ["t [h]"] + HDR[1:], _rows(), "b.csv")
    with pytest.raises(InputError, match="'t'.*unit one of s, ms, us"):
        CL.read_csv(bad)


def test_time_backwards_names_row(tmp_path):
    rows = _rows()
    rows[20][0] = rows[18][0]
    with pytest.raises(InputError, match="'t' row 22"):
        CL.read_csv(_write(tmp_path, HDR, rows))


def test_gap_reported(tmp_path):
    rows = _rows()
    for r in rows[30:]:
        r[0] += 1.0
    lg = CL.read_csv(_write(tmp_path, HDR, rows))
    assert [g["row"] for g in lg.report["gaps"]] == [32]
    assert lg.report["gaps"][0]["gap_s"] == pytest.approx(1.01)


@pytest.mark.parametrize("bits", [16, 32])
def test_counter_wrap_unwrapped(tmp_path, bits):
    true = np.arange(400) * 700 + (2**31 - 100000 if bits == 32 else 30000)
    m = 1 << bits
    wrapped = ((true + m // 2) % m) - m // 2
    rows = [[0.01 * k] + [int(wrapped[k])] * 4 + [0.0] for k in range(400)]
    lg = CL.read_csv(_write(tmp_path, HDR, rows))
    assert np.all(np.diff(lg.counts[:, 0]) == 700)
    assert lg.report["counter_bits"]["fl"] == bits
    assert np.any(np.diff(wrapped) < 0)  # the raw column did wrap


def test_nan_rows_dropped_and_reported(tmp_path):
    rows = _rows()
    rows[5][5] = "nan"
    rows[7][2] = ""
    lg = CL.read_csv(_write(tmp_path, HDR, rows))
    assert [d["row"] for d in lg.report["dropped_rows"]] == [7, 9]
    assert lg.report["dropped_rows"][0]["columns"] == ["gyro_z"]
    assert len(lg) == 48


def test_too_short_to_fit(tmp_path):
    p = _write(tmp_path, HDR + ["duty_fl [1]", "duty_fr [1]", "duty_rl [1]", "duty_rr [1]"],
               [r + [0.1] * 4 for r in _rows(40)])
    with pytest.raises(MecanavError, match="too short"):
        C.fit([CL.read_csv(p)])


def test_bad_log_leaves_nothing_written(tmp_path):
    rows = _rows()
    rows[20][0] = 0.0
    p = _write(tmp_path, HDR, rows)
    out = tmp_path / "out"
    for cmd in (["characterize", str(p)], ["replay", str(p)]):
        r = subprocess.run(MECANAV + cmd + ["--out", str(out)], capture_output=True, text=True)
        assert r.returncode == 2 and "row 22" in r.stderr
        assert not out.exists() and not list(tmp_path.glob(".out.tmp-*"))


def test_csv_round_trip(fits, tmp_path):
    lg = fits[2][0]["forward-quasistatic"]
    p = tmp_path / "f.csv"
    p.write_text(CL.write_csv_text(lg))
    back = CL.read_csv(p)
    assert np.array_equal(back.counts, lg.counts) and np.allclose(back.duty, lg.duty)


# ---- replay and the robot file -----------------------------------------------------------------

def test_replay_table_matches_the_bench_replay(tmp_path):
    """On a SIL slip scenario the command's error table is the library replay's (the one the
    bench reports) for the same run."""
    from mecanav import outputs, replay

    run = tmp_path / "run"
    subprocess.run(MECANAV + ["run", "slippery_patch", "--seed", "3", "--out", str(run), "--no-plots", "--no-mcap"],
                   check=True, capture_output=True)
    r = subprocess.run(MECANAV + ["replay", str(run / "log.csv"), "--out", str(tmp_path / "rep"), "--no-plots"],
                       check=True, capture_output=True, text=True)
    import json

    table = json.loads((tmp_path / "rep" / "replay.json").read_text())["final_error_m"]
    log = outputs.read_log_csv(run / "log.csv")
    inp = replay.OdomInputs.from_log(log, replay.nominal_geometry("slippery_patch"))
    from mecanav.bench.estimators import wpilib_odometry

    want = replay.replay_errors(inp, [(m, m) for m in table if m != "wpilib"])
    want["wpilib"] = replay.final_position_error(wpilib_odometry(inp), inp.true_final)
    assert set(table) == {"wheels", "lsq-gyro", "paper-triplet", "slip-id", "wpilib"}
    for m in table:
        assert table[m] == pytest.approx(want[m], abs=1e-9)
    assert "slip-id" in r.stdout


WORN = {"robot": {"wheel_radius_m": 0.0745}, "motor": {"resistance_ohm": 0.33}}


def test_fitted_robot_file_tracks_no_worse_than_the_reference(tmp_path):
    """A robot whose wheels are worn (radius 0.0745 m, 2.2 % below the reference file's): the
    robot file from the fit, given to the odometry, ends no worse than the hand-written
    reference file on the same runs (seeds 1..3), and `mecanav run` accepts it."""
    from mecanav import outputs, replay, robot
    from mecanav.replay_log import geometry_of

    tests = C.routine(WORN)
    worse = []
    for seed in (1, 2, 3):
        logs = C.run_routine(tests, seed)
        res = C.fit(logs, "reference")
        s = sil.Simulation(tests[0].scenario, seed=seed)
        true_r = float(np.mean(list(s.sim.plant.unit.wheel_radius_m)))
        fitted_r = 0.0762 * res["radius_scale"]["value"]
        assert abs(fitted_r / true_r - 1) < 0.003, (seed, fitted_r, true_r)  # 2.2 % off before the fit
        path = tmp_path / f"fit{seed}.toml"
        path.write_text(C.robot_toml_text(res, "reference"))
        robot.load_robot(str(path))
        route = {"name": "l", "duration_s": 30.0, "robot": WORN, "route": {"waypoints": [[2.0, 0, 0], [2.0, 1.5, 0]]},
                 "speeds": {"v_max_mps": 0.6, "a_max_mps2": 1.0}, "controller": {"mode": "nested"}}
        log = sil.run(route, seed=seed).log
        errs = {}
        for name, spec in (("reference", "reference"), ("fit", str(path))):
            inp = replay.OdomInputs.from_log(log, geometry_of(spec))
            errs[name] = replay.replay_errors(inp, [("lsq-gyro", "lsq-gyro")])["lsq-gyro"]
        worse.append(errs["fit"] <= errs["reference"])
        assert errs["fit"] <= errs["reference"], (seed, errs)
    r = subprocess.run(MECANAV + ["run", "straight", "--out", str(tmp_path / "r"), "--no-plots", "--no-mcap"],
                       capture_output=True, text=True, env={**os.environ})
    assert r.returncode == 0


def test_connect_telemetry_log_replays(tmp_path):
    """A `mecanav connect --log` file (no counts: rebuilt from the reported wheel speeds) is read
    and replayed; lsq-gyro stays near the master's own pose of the same run."""
    import csv as _csv
    import json

    from mecanav.connect import TELEMETRY_CSV_COLUMNS

    log = sil.run("straight", seed=2).log
    p = tmp_path / "tel.csv"
    with open(p, "w", newline="") as f:
        w = _csv.writer(f)
        w.writerow(TELEMETRY_CSV_COLUMNS)
        for k in range(len(log["t"])):
            meas = [log[f"rpm_meas_{x}"][k] * 2 * math.pi / 60 for x in ("fl", "fr", "rl", "rr")]
            sets = [log[f"rpm_set_{x}"][k] * 2 * math.pi / 60 for x in ("fl", "fr", "rl", "rr")]
            w.writerow([f"{log['t'][k]:.3f}", int(round(log["t"][k] * 1000)), log["x_est"][k], log["y_est"][k],
                        log["theta_est"][k], 0, 0, 0, *sets, *meas, log["gyro_rate"][k], 0, 0, 0, 0])
    out = tmp_path / "rep"
    subprocess.run(MECANAV + ["replay", str(p), "--out", str(out), "--no-plots", "--no-mcap"], check=True, capture_output=True)
    rep = json.loads((out / "replay.json").read_text())
    assert rep["gyro_bias_radps"] == 0.0
    assert rep["max_difference_from_firmware_m"]["lsq-gyro"] < 0.02
    assert "integrated" in rep["log_report"]["counts"]


def test_truth_position_units_must_agree(tmp_path):
    h = HDR + ["x_true [m]", "y_true [mm]", "theta_true [rad]"]
    p = _write(tmp_path, h, [r + [0, 0, 0] for r in _rows()])
    with pytest.raises(InputError, match="x_true, y_true.*units disagree"):
        CL.read_csv(p)
    ok = _write(tmp_path, HDR + ["x_true [mm]", "y_true [mm]", "theta_true [deg]"], [r + [1000, 500, 90] for r in _rows()], "ok.csv")
    lg = CL.read_csv(ok)
    assert lg.truth[0].tolist() == pytest.approx([1.0, 0.5, math.pi / 2])
