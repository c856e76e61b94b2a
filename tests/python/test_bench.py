"""The benchmark harness: WPILib arm conventions, aggregation recomputed from the runs, JSON keys.

Runs on synthetic logs (counts generated from robotpy-wpimath's kinematics with injected slip),
so it checks the harness, not the SIL; a tiny run keeps it to a few seconds.
"""

import json
import math

import numpy as np
import pytest

from mecanav import bench
from mecanav.errors import InputError

G = bench.REFERENCE_GEOMETRY


def _inputs(**kw):
    return bench.OdomInputs.from_log(bench.synthetic_log(3, **kw), G)


def test_wpilib_arm_without_slip_tracks_truth():
    # 6 m of travel, counts quantised to 1/30720 turn, gyro noise 2 mrad/s: error well under 1 cm
    inp = _inputs(slip_wheel=None)
    assert math.hypot(inp.true_final[0], inp.true_final[1]) > 4.0
    err = bench.final_position_error(bench.wpilib_odometry(inp), inp.true_final)
    assert err < 0.01


def test_wpilib_arm_error_matches_least_squares_closed_form():
    # One wheel (FL) runs 0.4 m/s ahead of the ground for the acceleration phase (t = 2/3 s) while
    # the robot barely turns. Least squares spreads the extra distance d of FL as
    # (dvx, dvy) = (d/4, -d/4) (row of FL: [1, -1, -(lx+ly)]), heading from the gyro: |error| =
    # d * sqrt(2) / 4 with d = 0.4 * 2/3 m.
    inp = _inputs(slip_wheel=0, slip_braking=False, omega_amp_radps=0.0)
    err = bench.final_position_error(bench.wpilib_odometry(inp), inp.true_final)
    expected = 0.4 * (2.0 / 3.0) * math.sqrt(2) / 4
    assert err == pytest.approx(expected, rel=0.05)


def test_counts_to_metres():
    assert G.counts_to_m(30720) == pytest.approx(2 * math.pi * 0.0762)


def test_aggregation_is_computed_from_the_runs(tmp_path):
    res = bench.odometry_bench(["s_noslip", "s_slip"], [1, 2, 3], runner=bench.synthetic_runner,
                               methods=("wpilib",), workers=1)
    runs = res["runs"]
    assert len(runs) == 6
    errs = np.array([r["errors"]["wpilib"] for r in runs])
    assert res["wpilib"]["error_m"]["mean"] == pytest.approx(errs.mean())
    assert res["wpilib"]["error_m"]["std"] == pytest.approx(errs.std(ddof=1))
    assert res["wpilib"]["ratio_vs_wpilib"] == pytest.approx(1.0)
    slip = np.array([r["errors"]["wpilib"] for r in runs if r["scenario"] == "s_slip"])
    assert res["by_scenario"]["s_slip"]["wpilib"]["error_m"]["mean"] == pytest.approx(slip.mean())
    # slipping runs are worse than clean ones (the harness sees the slip)
    assert slip.mean() > 3 * res["by_scenario"]["s_noslip"]["wpilib"]["error_m"]["mean"]


def test_ratio_uses_runs_where_both_methods_ran():
    runs = [{"scenario": "a", "seed": 1, "errors": {"wpilib": 0.2, "x": 0.1}},
            {"scenario": "a", "seed": 2, "errors": {"wpilib": 0.4, "x": 0.1}},
            {"scenario": "a", "seed": 3, "errors": {"wpilib": 0.6, "x": {"unavailable": "no"}}}]
    s = bench.aggregate_odometry(runs, methods=("wpilib", "x"))
    assert s["x"]["ratio_vs_wpilib"] == pytest.approx(0.1 / 0.3)
    assert s["x"]["error_m"]["n"] == 2
    assert s["wpilib"]["error_m"]["mean"] == pytest.approx(0.4)
    assert s["x"]["unavailable"] == ["no"]


def test_results_json_has_the_issue_keys(tmp_path):
    res = bench.run_all(seeds=2, scenarios=[], sections=("compute",), log=lambda s: None,
                        callgrind=False)
    od = bench.odometry_bench(["s_slip"], [1, 2], runner=bench.synthetic_runner, methods=bench.ODOM_METHODS,
                              workers=1)
    res["odometry"] = od
    path = tmp_path / "results.json"
    bench.write_results(res, path)
    back = json.loads(path.read_text())
    for key in ("date", "command", "machine", "odometry", "compute"):
        assert key in back
    for m in bench.ODOM_METHODS:
        assert set(back["odometry"][m]) >= {"error_m", "ratio_vs_wpilib"}
        assert set(back["odometry"][m]["error_m"]) >= {"mean", "std"}
    assert back["compute"]["wpilib"]["update_only_ns"] > 0
    table = bench.format_table(back)
    assert "| wpilib |" in table


def test_parse_bench_output():
    text = "plant substeps/s = 1.5e6\nratio: 0.25\n{\"mode\": \"wheels\", \"ns\": 120.5}\nnoise line\n"
    v = bench.parse_bench_output(text)
    assert v["plant substeps/s"] == 1.5e6
    assert v["ratio"] == 0.25
    assert v["ns"] == 120.5


def test_unknown_method_is_an_input_error():
    with pytest.raises(InputError):
        bench.estimator("kalman")


def _has_odometry():
    from mecanav import _native

    return hasattr(_native.lib, "mn_odom_update")


@pytest.mark.skipif(not _has_odometry(), reason="mn_odom_* not in this build yet")
def test_mecanav_lsq_gyro_replay_equals_wpilib_on_the_same_log():
    # Same maths (least-squares translation, gyro heading, exact arc) in two independent
    # implementations: the replay's conversions (counts, wheel order, gyro) must agree.
    inp = _inputs(slip_wheel=1)
    a = bench.mecanav_odometry(inp, "lsq-gyro")
    b = bench.wpilib_odometry(inp)
    assert math.hypot(a[0] - b[0], a[1] - b[1]) < 1e-6
    assert a[2] == pytest.approx(b[2], abs=1e-9)


@pytest.mark.skipif(not _has_odometry(), reason="mn_odom_* not in this build yet")
def test_all_methods_agree_without_slip():
    inp = _inputs(slip_wheel=None)
    errs = bench.evaluate_run(inp)
    assert all(isinstance(v, float) and v < 0.01 for v in errs.values()), errs


def test_settle_time():
    t = np.arange(6) * 0.1
    assert bench.settle_time(t, np.array([5, 1, 0.5, 2, 0.1, 0.1]), 1.0) == pytest.approx(0.4)
    assert bench.settle_time(t, np.array([0.1] * 6), 1.0) == pytest.approx(0.0)
    assert bench.settle_time(t, np.array([0.1, 0.1, 3, 0.1, 0.1, 2]), 1.0) is None


def test_slip_naming_counts():
    log = {f"slip_true_{w}": np.zeros(5) for w in bench.WHEELS}
    log["slip_true_fl"][1:3] = 0.3      # ticks 1, 2: FL alone
    log["slip_true_fr"][3] = -0.2       # tick 3: FR and RR together
    log["slip_true_rr"][3] = 0.2
    named = [0, 1, 3, 2]                # updates for rows 1..4: right, wrong, (multi), false alarm
    d = bench.slip_naming(log, named)
    assert d == {"ticks": 4, "ticks_slipping": 3, "ticks_single_wheel": 2, "ticks_multi_wheel": 1,
                 "single_named_right": 1, "false_alarms": 1}


def _has_sil():
    from mecanav import _native

    return hasattr(_native.lib, "mns_set_chassis_command") and _has_odometry()


@pytest.mark.skipif(not _has_sil(), reason="SIL not in this build yet")
def test_replay_of_a_sil_log_reproduces_the_masters_estimate():
    # The SIL's master runs lsq-gyro odometry on the counts and gyro it logs: replaying the log
    # through mecanav's core and through WPILib must land on the master's own final estimate.
    # Not to the last bit: the master skips a tick when a slave frame is late and integrates the
    # two ticks' counts at once; the replay takes a zero step and then the double one. Over 6 m
    # with the robot yawing on the patch that differs by a fraction of a millimetre; a radius,
    # gear ratio or counts-per-turn wrong by 0.1 % shows as 6 mm, a wrong wheel order or sign as
    # centimetres to metres.
    from mecanav import sil

    r = sil.run(str(bench.SCENARIO_DIR / "patch_one_side.toml"), mode="nested", seed=4)
    inp = bench.OdomInputs.from_log(r.log, bench.nominal_geometry(r.scenario))
    est = (float(r.log["x_est"][-1]), float(r.log["y_est"][-1]))
    for m in ("lsq-gyro", "wpilib"):
        f = bench.mecanav_odometry(inp, "lsq-gyro") if m == "lsq-gyro" else bench.wpilib_odometry(inp)
        assert math.hypot(f[0] - est[0], f[1] - est[1]) < 1e-3, m


@pytest.mark.skipif(not _has_sil(), reason="SIL not in this build yet")
def test_tracking_rows_are_means_of_the_runs():
    res = bench.tracking_bench(workers=1, seeds=(1, 2), speeds=(1.5,), routes=("straight_4m",))
    assert len(res["runs"]) == 4
    for c in ("mecanav", "wpilib"):
        runs = [r for r in res["runs"] if r["controller"] == c]
        row = next(r for r in res["rows"] if r["controller"] == c)
        assert row["final_error_m"] == pytest.approx(np.mean([r["final_error_m"] for r in runs]))
        assert row["time_to_arrive_s"] == pytest.approx(np.mean([r["time_to_arrive_s"] for r in runs]))
        assert row["arrived"] == "2/2"
        # 4 m at 1.5 m/s with a = 2 m/s^2 takes 4/1.5 + 1.5/2 = 3.4 s at best
        assert 3.4 - 0.6 < row["time_to_arrive_s"] < 3.4 + 2.0
    # the two arms really are different controllers
    a = [r["rms_ref_error_m"] for r in res["runs"] if r["controller"] == "mecanav"]
    b = [r["rms_ref_error_m"] for r in res["runs"] if r["controller"] == "wpilib"]
    assert a != b


@pytest.mark.skipif(not _has_odometry(), reason="mn_odom_* not in this build yet")
def test_oracle_triplet_removes_a_known_single_slip():
    # told which wheel slips, the triplet without it is exact: back to the no-slip error
    inp = _inputs(slip_wheel=2)
    assert np.abs(inp.slip_true_mps[:, 2]).max() == pytest.approx(0.4)
    e_or = bench.final_position_error(bench.oracle_triplet_odometry(inp), inp.true_final)
    e_wp = bench.final_position_error(bench.wpilib_odometry(inp), inp.true_final)
    assert e_or < 0.01 < e_wp


def test_substep_rates():
    text = ("bench_plant: 800000 substeps of 50 us\n"
            "  plant, counts only (SIL)        :    1818943 substeps/s   549.8 ns/substep\n"
            "  baseline, rigid body only       :   10627923 substeps/s    94.1 ns/substep\n")
    assert bench.substep_rates(text) == {"plant, counts only (SIL)": 1818943.0, "baseline, rigid body only": 10627923.0}


def test_cli_rejects_bad_seed_count(capsys):
    from mecanav import cli

    assert cli.main(["bench", "--seeds", "0", "--only", "compute"]) == 2
    assert "--seeds" in capsys.readouterr().err
