"""`mecanav sweep` / `mecanav tune` on Dask (mecanav.scale): a real scheduler and two workers as
separate processes give the same results as the local run; resumable state; bad specs named
before any run; the tuned controller file is one the firmware generator takes."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from mecanav.errors import InputError, MecanavError
from mecanav.scale import backend as be_mod
from mecanav.scale.spec import load_sweep_spec, load_tune_spec
from mecanav.scale.sweep import run_sweep
from mecanav.scale.tune import controller_toml, pareto_front, run_tune

ROOT = Path(__file__).resolve().parents[2]
BIN = Path(sys.executable).parent

SHORT = """
name = "short"
duration_s = 5.0
[route]
waypoints = [[0.8, 0.0, 0.0], [0.8, 0.3, 0.0]]
[speeds]
v_max_mps = 1.0
"""

SWEEP = """
[sweep]
scenarios = ["straight", "short.toml"]
seeds = [1, 2]
[sweep.parameters]
"speeds.v_max_mps" = [0.5, 1.0]
"floor.mu" = { min = 0.3, max = 0.7, steps = 2 }
"""

TUNE = """
[tune]
scenarios = ["short.toml"]
speeds_mps = [1.0]
floors_mu = [0.7]
seeds = 2
trials = 3
sampler_seed = 7
[tune.parameters]
rpm_kp = { min = 0.02, max = 0.2, log = true }
k_pos_per_s = { min = 2.0, max = 8.0 }
[tune.validation]
seeds = [101, 102]
floors_mu = [0.5]
"""

METRICS = ("final_error_m", "max_path_error_m", "time_to_arrive_s", "odom_final_error_m")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    """`dask scheduler` and two `dask worker` processes on localhost; yields the address."""
    port = _free_port()
    addr = f"tcp://127.0.0.1:{port}"
    d = tmp_path_factory.mktemp("dask")
    env = dict(os.environ, DASK_DISTRIBUTED__WORKER__DAEMON="False")
    procs = [subprocess.Popen([str(BIN / "dask"), "scheduler", "--host", "127.0.0.1", "--port", str(port),
                               "--no-dashboard"], cwd=d, env=env, stdout=subprocess.DEVNULL,
                              stderr=open(d / "scheduler.log", "w"), start_new_session=True)]
    for i in range(2):
        procs.append(subprocess.Popen([str(BIN / "dask"), "worker", addr, "--nthreads", "1", "--no-dashboard",
                                       "--name", f"w{i}"], cwd=d, env=env, stdout=subprocess.DEVNULL,
                                      stderr=open(d / f"worker{i}.log", "w"), start_new_session=True))
    try:
        from distributed import Client

        c = Client(addr, timeout="30s")
        c.wait_for_workers(2, timeout=60)
        c.close()
        yield addr
    finally:
        for p in procs:
            try:
                os.killpg(p.pid, signal.SIGTERM)
            except ProcessLookupError:
                pass
        for p in procs:
            try:
                p.wait(10)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait()


def _rows(res: list[dict]) -> list[tuple]:
    return [(r["scenario"], r["seed"], r["speeds.v_max_mps"], r["floor.mu"], *(r[k] for k in METRICS)) for r in res]


def test_sweep_on_a_real_cluster_equals_the_local_run(tmp_path, cluster):
    (tmp_path / "short.toml").write_text(SHORT)
    spec = tmp_path / "sweep.toml"
    spec.write_text(SWEEP.replace('seeds = [1, 2]', 'seeds = [2]'))
    remote = run_sweep(spec, tmp_path / "remote", scheduler=cluster)
    local = run_sweep(spec, tmp_path / "local", jobs=2)
    assert remote["meta"]["runs"] == 2 * 2 * 2 * 1  # values x steps x scenarios x seeds
    assert remote["meta"]["failed"] == 0 and "2 workers" in remote["meta"]["backend"]
    assert _rows(remote["rows"]) == _rows(local["rows"])
    # and the local cluster gives what one in-process SIL run gives
    from mecanav import sil
    r0 = next(r for r in local["rows"] if r["scenario"] == "short" and r["seed"] == 2
              and r["speeds.v_max_mps"] == 0.5 and r["floor.mu"] == 0.3)
    from mecanav import scenario as sc_mod
    s = sc_mod.load(str(tmp_path / "short.toml")).to_dict()
    s["speeds"]["v_max_mps"], s["floor"]["mu"] = 0.5, 0.3
    d = sil.run(s, seed=2)
    assert r0["final_error_m"] == d.metrics["final_error_m"]
    # the Parquet file holds every row with its parameters
    import pyarrow.parquet as pq
    t = pq.read_table(tmp_path / "remote" / "results.parquet").to_pylist()
    assert len(t) == 8 and {"speeds.v_max_mps", "floor.mu", "seed", "final_error_m", "error"} <= set(t[0])
    assert sorted(x["final_error_m"] for x in t) == sorted(r["final_error_m"] for r in remote["rows"])


def test_tune_on_a_real_cluster_equals_the_local_run(tmp_path, cluster):
    (tmp_path / "short.toml").write_text(SHORT)
    spec = tmp_path / "tune.toml"
    spec.write_text(TUNE)
    a = run_tune(spec, tmp_path / "remote", scheduler=cluster)
    b = run_tune(spec, tmp_path / "local", jobs=2)
    assert a["tuned_gains"] == b["tuned_gains"]
    assert a["best_objective_train"] == b["best_objective_train"]
    assert a["validation"]["tuned"]["objective"] == b["validation"]["tuned"]["objective"]
    # the first trial is today's hand-set gains (inside the ranges): the best can only be as good
    from mecanav import tuning
    t = tuning.load()
    trials = json.loads((tmp_path / "local" / "summary.json").read_text())
    assert trials["handset_gains"] == {"rpm_kp": t["wheel_loop"]["kp"], "k_pos_per_s": t["position_loop"]["k_pos_per_s"]}
    import pyarrow.parquet as pq
    tr = pq.read_table(tmp_path / "local" / "trials.parquet").to_pylist()
    assert len(tr) == 3
    assert tr[0]["param.rpm_kp"] == t["wheel_loop"]["kp"]
    assert b["best_objective_train"] == min(x["objective"] for x in tr) <= tr[0]["objective"]
    text = (tmp_path / "local" / "controller.toml").read_text()
    parsed = tuning.parse(text)
    assert parsed["wheel_loop"]["kp"] == pytest.approx(b["tuned_gains"]["rpm_kp"], rel=0, abs=0)
    assert parsed["position_loop"]["k_pos_per_s"] == b["tuned_gains"]["k_pos_per_s"]
    for f in ("report.md", "report.html", "objective_history.png", "pareto.png", "validation.parquet"):
        assert (tmp_path / "local" / f).is_file(), f


class _Here:
    """Runs in this process, one after the other (the store's logic without a cluster)."""

    def describe(self) -> str:
        return "this process"

    def map(self, fn, items, on_done=None):
        out = []
        for p in items:
            out.append(fn(p))
            if on_done is not None:
                on_done(out[-1])
        return out

    def close(self):
        pass


class _NoBackend:
    def describe(self) -> str:
        return "none"

    def map(self, fn, items, on_done=None):
        if items:
            raise AssertionError(f"{len(items)} runs were run again")
        return []

    def close(self):
        pass


def test_sweep_resumes_finished_runs_and_ignores_a_torn_line(tmp_path):
    spec = tmp_path / "s.toml"
    spec.write_text('[sweep]\nscenarios = ["straight"]\nseeds = 3\n')
    first = run_sweep(spec, tmp_path / "o", backend=_Here())
    state = tmp_path / "o.state" / "runs.jsonl"
    assert len(state.read_text().splitlines()) == 3
    with open(state, "a") as f:
        f.write('{"key": "torn')  # a run killed while its line was being written
    again = run_sweep(spec, tmp_path / "o", backend=_NoBackend())  # nothing may run again
    assert _m(again) == _m(first)
    # one more seed: only that one runs
    spec.write_text('[sweep]\nscenarios = ["straight"]\nseeds = 4\n')

    class One(_NoBackend):
        def map(self, fn, items, on_done=None):
            assert [p["seed"] for p in items] == [4]
            out = [fn(p) for p in items]
            for r in out:
                on_done(r)
            return out

    more = run_sweep(spec, tmp_path / "o", backend=One())
    assert _m(more)[:3] == _m(first) and len(_m(more)) == 4


def _m(res):
    return [r["final_error_m"] for r in res["rows"]]


def test_a_failed_run_is_recorded_and_does_not_stop_the_sweep(tmp_path):
    from mecanav.scale.points import run_point
    from mecanav import scenario as sc_mod

    good = {"scenario": sc_mod.load("straight").to_dict(), "seed": 1, "mode": None, "params": {}}
    bad = dict(good, seed=-1)  # refused by the SIL's seed check inside the run
    rows = [run_point(p) for p in (bad, good)]
    assert rows[0]["error"] and "seed" in rows[0]["error"] and rows[0]["final_error_m"] is None
    assert rows[1]["error"] is None and rows[1]["final_error_m"] is not None


@pytest.mark.parametrize("body, key", [
    ('"speeds.v_maxx" = [0.5]', "sweep.parameters.speeds.v_maxx"),  # unknown parameter
    ('"speeds.v_max_mps" = []', "sweep.parameters.speeds.v_max_mps"),  # empty range
    ('"floor.mu" = { min = 0.5, max = 0.5, steps = 2 }', "sweep.parameters.floor.mu.max"),  # empty range
    ('"floor.mu" = { min = 0.5, max = 3.0, steps = 2 }', "sweep.parameters.floor.mu"),  # outside what is allowed
    ('"robot.motor.nope" = [1.0]', "sweep.parameters.robot.motor.nope"),  # unknown robot key
    ('"floor.mu" = { min = 0.2, max = 0.5 }', "sweep.parameters.floor.mu.steps"),  # a grid needs steps
])
def test_bad_sweep_specs_name_the_key_before_any_run(tmp_path, body, key):
    spec = tmp_path / "s.toml"
    spec.write_text(f'[sweep]\nscenarios = ["straight"]\n[sweep.parameters]\n{body}\n')
    with pytest.raises(InputError) as e:
        run_sweep(spec, tmp_path / "o", backend=_NoBackend())
    assert e.value.name == key, str(e.value)
    assert not (tmp_path / "o").exists() and not (tmp_path / "o.state").exists()


def test_a_robot_parameter_out_of_its_range_names_its_allowed_range(tmp_path):
    spec = tmp_path / "s.toml"
    spec.write_text('[sweep]\nscenarios = ["straight"]\n[sweep.parameters]\n"robot.motor.resistance_ohm" = [-1.0]\n')
    with pytest.raises(InputError) as e:
        load_sweep_spec(spec)
    assert e.value.name == "sweep.parameters.robot.motor.resistance_ohm" and "robot.motor.resistance_ohm" in str(e.value)


@pytest.mark.parametrize("params, key", [
    ("nope = { min = 1.0, max = 2.0 }", "tune.parameters.nope"),
    ("rpm_kp = { min = 0.1, max = 20.0 }", "tune.parameters.rpm_kp.max"),  # the scenario allows 0..10
    ("rpm_kp = { min = 0.2, max = 0.1 }", "tune.parameters.rpm_kp.max"),
    ("rpm_kp = [0.1, 0.2]", "tune.parameters.rpm_kp"),
])
def test_bad_tune_specs_name_the_key(tmp_path, params, key):
    spec = tmp_path / "t.toml"
    spec.write_text(f'[tune]\nscenarios = ["straight"]\n[tune.parameters]\n{params}\n[tune.validation]\nseeds = [101]\n')
    with pytest.raises(InputError) as e:
        load_tune_spec(spec)
    assert e.value.name == key, str(e.value)


def test_validation_seeds_must_be_held_out(tmp_path):
    spec = tmp_path / "t.toml"
    spec.write_text('[tune]\nscenarios = ["straight"]\nseeds = 3\n[tune.parameters]\n'
                    'rpm_kp = { min = 0.02, max = 0.2 }\n[tune.validation]\nseeds = [3, 4]\n')
    with pytest.raises(InputError) as e:
        load_tune_spec(spec)
    assert e.value.name == "tune.validation.seeds"


def test_an_unreachable_scheduler_is_named_before_any_run(tmp_path):
    spec = tmp_path / "s.toml"
    spec.write_text('[sweep]\nscenarios = ["straight"]\nseeds = 1\n')
    addr = f"tcp://127.0.0.1:{_free_port()}"  # nothing listens there
    t0 = time.monotonic()
    with pytest.raises(MecanavError) as e:
        be_mod.open_backend(addr, timeout_s=2.0)
    assert addr in str(e.value) and time.monotonic() - t0 < 20
    r = subprocess.run([str(BIN / "mecanav"), "sweep", str(spec), "--out", str(tmp_path / "o"), "--scheduler",
                        "http://nowhere"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "--scheduler" in r.stderr and "tcp://HOST:PORT" in r.stderr
    assert not (tmp_path / "o").exists() and not (tmp_path / "o.state").exists()


def test_random_sampler_is_seeded_and_stays_in_its_ranges(tmp_path):
    spec = tmp_path / "s.toml"
    spec.write_text('[sweep]\nscenarios = ["straight"]\nseeds = 1\nsampler = "random"\nsamples = 50\n'
                    '[sweep.parameters]\n"floor.mu" = { min = 0.2, max = 0.8 }\n'
                    '"robot.motor.resistance_ohm" = { min = 0.2, max = 0.8, log = true }\n'
                    '"speeds.v_max_mps" = [0.5, 1.5]\n')
    a, b = load_sweep_spec(spec).param_points(), load_sweep_spec(spec).param_points()
    assert a == b and len(a) == 50
    mu = np.array([p["floor.mu"] for p in a])
    r = np.array([p["robot.motor.resistance_ohm"] for p in a])
    assert mu.min() >= 0.2 and mu.max() <= 0.8 and r.min() >= 0.2 and r.max() <= 0.8
    assert {p["speeds.v_max_mps"] for p in a} == {0.5, 1.5}
    # log-uniform: the median of the log lies near the log of the geometric mean
    assert abs(np.median(np.log(r)) - np.log(0.4)) < 0.2
    pts = load_sweep_spec(spec).points()
    assert pts[0]["scenario"]["robot"]["motor"]["resistance_ohm"] == a[0]["robot.motor.resistance_ohm"]


def test_pareto_front_matches_its_definition():
    rng = np.random.default_rng(3)
    a, b = rng.random(60), rng.random(60)
    front = set(pareto_front(a, b))
    for i in range(60):
        dominated = any(a[j] <= a[i] and b[j] <= b[i] and (a[j] < a[i] or b[j] < b[i]) for j in range(60))
        assert (i in front) == (not dominated)


def test_the_tuned_controller_file_feeds_the_firmware_generator(tmp_path):
    gains = {"rpm_kp": 0.0731, "rpm_ki": 2.5, "k_pos_per_s": 5.25}
    f = tmp_path / "controller.toml"
    f.write_text(controller_toml(gains, "test"))
    h = tmp_path / "tuning.h"
    subprocess.run([sys.executable, str(ROOT / "tools" / "gen_gains.py"), "--controller", str(f), "-o", str(h)], check=True)
    text = h.read_text()
    assert "MN_TUNE_WHEEL_LOOP_KP 0.0731" in text and "MN_TUNE_WHEEL_LOOP_KI 2.5" in text
    assert "MN_TUNE_POSITION_LOOP_K_POS_PER_S 5.25" in text
    # everything not tuned is the shipped file's
    from mecanav import tuning
    shipped, tuned = tuning.load(), tuning.parse(f.read_text())
    assert tuned["position_loop"]["k_cross_per_s"] == shipped["position_loop"]["k_cross_per_s"]
    assert tuned["wheel_loop"]["slew_per_s"] == shipped["wheel_loop"]["slew_per_s"]


def test_sigterm_stops_a_sweep_with_its_dask_workers(tmp_path):
    from test_signals import session_pids, wait_for

    spec = tmp_path / "s.toml"
    spec.write_text('[sweep]\nscenarios = ["l_route"]\nseeds = 200\n')
    err = tmp_path / "err.txt"
    p = subprocess.Popen([str(BIN / "mecanav"), "sweep", str(spec), "--out", str(tmp_path / "o"), "--jobs", "2"],
                         cwd=tmp_path, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=open(err, "w"),
                         start_new_session=True)
    state = tmp_path / "o.state" / "runs.jsonl"
    try:
        wait_for(lambda: (state.exists() and len(state.read_text().splitlines()) >= 2) or p.poll() is not None,
                 90, "the first finished runs")
        assert p.poll() is None, err.read_text()
        t0 = time.monotonic()
        p.send_signal(signal.SIGTERM)
        p.wait(30)
        wait_for(lambda: not session_pids(p.pid), 30, "the sweep's workers to end")
        dt = time.monotonic() - t0
    finally:
        for q in session_pids(p.pid):
            os.kill(q, signal.SIGKILL)
        if p.poll() is None:
            p.kill()
    assert p.returncode == 143, err.read_text()
    assert dt < 10.0, dt  # stops at once (1 s grace for the workers), with room for a loaded machine
    assert "Traceback" not in err.read_text(), err.read_text()
    assert not (tmp_path / "o").exists()  # no half-written output; the finished runs are kept
    lines = state.read_text().splitlines()
    assert all(json.loads(x)["error"] is None for x in lines[:-1])
