"""The spec files of ``mecanav sweep`` and ``mecanav tune``: read and checked completely before
anything runs. Every error names the key (``sweep.parameters.floor.mu``) and what is allowed.

A sweep spec::

    [sweep]
    scenarios = ["straight", "l_route"]   # shipped names or paths (relative to this file)
    seeds = 5                             # seeds 1..5, or a list [3, 7, 11]
    modes = ["nested", "nested-slip"]     # optional: each scenario's own mode otherwise
    sampler = "grid"                      # "grid" (every combination) or "random"
    samples = 20                          # random: parameter points drawn
    random_seed = 1                       # random: the draw's seed
    [sweep.parameters]                    # dotted scenario keys, robot.SECTION.KEY for the robot
    "speeds.v_max_mps" = [0.5, 1.0, 2.0]
    "floor.mu" = { min = 0.2, max = 0.8, steps = 4 }   # grid: steps values; random: uniform
    "robot.motor.resistance_ohm" = { min = 0.25, max = 0.4, steps = 2, log = true }

A tune spec: see :class:`TuneSpec` and docs/scale.md.
"""

from __future__ import annotations

import itertools
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from .points import apply_params

MAX_RUNS = 1_000_000
SAMPLERS = ("grid", "random")

# tune parameter -> (scenario [gains] key, robots/controller.toml section.key)
TUNABLE = {
    "rpm_kp": ("rpm_kp", "wheel_loop.kp"),
    "rpm_ki": ("rpm_ki", "wheel_loop.ki"),
    "rpm_kd": ("rpm_kd", "wheel_loop.kd"),
    "rpm_slew_per_s": ("rpm_slew_per_s", "wheel_loop.slew_per_s"),
    "k_pos_per_s": ("k_pos_per_s", "position_loop.k_pos_per_s"),
    "k_cross_per_s": ("k_cross_per_s", "position_loop.k_cross_per_s"),
    "k_heading_per_s": ("k_heading_per_s", "position_loop.k_heading_per_s"),
}


def read_spec(path: str | Path, table: str) -> tuple[dict, Path]:
    p = Path(path)
    try:
        data = tomllib.loads(p.read_text())
    except FileNotFoundError:
        raise InputError("SPEC", str(path), "an existing TOML spec file") from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError("SPEC", str(path), "a valid TOML file", str(exc)) from None
    extra = sorted(set(data) - {table})
    if table not in data or not isinstance(data[table], dict):
        raise InputError(table, None, f"a [{table}] table", f"missing in {path}")
    if extra:
        raise InputError(extra[0], data[extra[0]], f"only the [{table}] table", "unknown table")
    return data[table], p.resolve().parent


def _int(key: str, v: Any, lo: int, hi: int) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
        raise InputError(key, v, f"an integer {lo}..{hi}")
    return v


def _num(key: str, v: Any) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise InputError(key, v, "a finite number")
    return float(v)


def seeds_of(key: str, v: Any) -> list[int]:
    """``N`` (seeds 1..N), ``{first, count}`` or a non-empty list of distinct seeds 0..2**32-1."""
    if isinstance(v, int) and not isinstance(v, bool):
        return list(range(1, _int(key, v, 1, 100_000) + 1))
    if isinstance(v, dict):
        _check_keys(key, v, {"first": True, "count": True})
        first = _int(f"{key}.first", v["first"], 0, 2**32 - 1)
        count = _int(f"{key}.count", v["count"], 1, 100_000)
        if first + count - 1 > 2**32 - 1:
            raise InputError(f"{key}.count", count, f"at most {2**32 - first} (seeds end at 2**32-1)")
        return list(range(first, first + count))
    if not isinstance(v, list) or not v:
        raise InputError(key, v, "a count N (seeds 1..N), {first, count} or a non-empty list of seeds")
    out = [_int(f"{key}[{i}]", s, 0, 2**32 - 1) for i, s in enumerate(v)]
    if len(set(out)) != len(out):
        raise InputError(key, v, "distinct seeds")
    return out


def _check_keys(prefix: str, d: dict, allowed: dict[str, bool]) -> None:
    """``allowed``: key -> required."""
    for k in d:
        if k not in allowed:
            raise InputError(f"{prefix}.{k}", d[k], "one of the keys " + ", ".join(sorted(allowed)), "unknown key")
    for k, req in allowed.items():
        if req and k not in d:
            raise InputError(f"{prefix}.{k}", None, "a value", "missing")


@dataclass
class Param:
    key: str
    values: list | None = None  # explicit values
    lo: float | None = None
    hi: float | None = None
    steps: int | None = None
    log: bool = False

    def grid(self) -> list:
        if self.values is not None:
            return list(self.values)
        assert self.lo is not None and self.hi is not None and self.steps is not None
        if self.steps == 1:
            return [self.lo]
        pts = np.geomspace(self.lo, self.hi, self.steps) if self.log else np.linspace(self.lo, self.hi, self.steps)
        return [float(x) for x in pts]

    def draw(self, rng: np.random.Generator):
        if self.values is not None:
            return self.values[int(rng.integers(len(self.values)))]
        if self.log:
            return float(math.exp(rng.uniform(math.log(self.lo), math.log(self.hi))))
        return float(rng.uniform(self.lo, self.hi))

    def extremes(self) -> list:
        return list(self.values) if self.values is not None else [self.lo, self.hi]


def parse_param(prefix: str, key: str, v: Any, *, need_steps: bool) -> Param:
    name = f"{prefix}.{key}"
    if isinstance(v, list):
        if not v:
            raise InputError(name, v, "a non-empty list of values or a range {min, max}", "empty range")
        return Param(key, values=list(v))
    if not isinstance(v, dict):
        raise InputError(name, v, "a non-empty list of values or a range {min, max" + (", steps" if need_steps else "") + "}")
    _check_keys(name, v, {"min": True, "max": True, "steps": False, "log": False})
    lo, hi = _num(f"{name}.min", v["min"]), _num(f"{name}.max", v["max"])
    if not lo < hi:
        raise InputError(f"{name}.max", v["max"], f"a number > {name}.min = {lo:g}", "empty range")
    log = v.get("log", False)
    if not isinstance(log, bool):
        raise InputError(f"{name}.log", log, "true or false")
    if log and lo <= 0:
        raise InputError(f"{name}.min", lo, "a number > 0 (log = true)")
    steps = v.get("steps")
    if steps is None and need_steps:
        raise InputError(f"{name}.steps", None, "an integer 2..1000 (a grid needs the number of values)", "missing")
    if steps is not None:
        steps = _int(f"{name}.steps", steps, 2, 1000)
    return Param(key, lo=lo, hi=hi, steps=steps, log=log)


def _load_scenarios(key: str, v: Any, base_dir: Path) -> list:
    from .. import scenario as _scenario

    if not isinstance(v, list) or not v or not all(isinstance(s, str) for s in v):
        raise InputError(key, v, "a non-empty list of scenario names or paths")
    out = []
    for i, s in enumerate(v):
        p = Path(s)
        src = str(p if p.is_absolute() or not (base_dir / p).exists() else base_dir / p)
        try:
            out.append(_scenario.load(src))
        except InputError as exc:
            raise InputError(f"{key}[{i}]" if exc.name == "scenario" else f"{key}[{i}] ({s}): {exc.name}",
                             exc.value, exc.allowed) from None
    return out


def check_params_apply(prefix: str, params: list[Param], scenarios: list) -> None:
    """Every value a parameter can take (list values; a range's ends) applied to every scenario
    must give a valid scenario: the scenario's own checks name the key and its allowed range."""
    from .. import scenario as _scenario

    for p in params:
        for val in p.extremes():
            for sc in scenarios:
                d = apply_params(sc.to_dict(), {p.key: val}, sc.robot_params)
                try:
                    _scenario.from_dict(d, name=sc.name)
                except InputError as exc:
                    raise InputError(f"{prefix}.{p.key}", val, exc.allowed,
                                     f"{exc.name}: " + ("unknown key" if "unknown" in str(exc) else "outside the allowed range")
                                     + f" (scenario {sc.name})") from None


@dataclass
class SweepSpec:
    scenarios: list
    seeds: list[int]
    modes: list
    sampler: str
    params: list[Param]
    samples: int
    random_seed: int
    path: Path | None = None

    def param_points(self) -> list[dict]:
        if not self.params:
            return [{}]
        if self.sampler == "grid":
            keys = [p.key for p in self.params]
            return [dict(zip(keys, combo)) for combo in itertools.product(*(p.grid() for p in self.params))]
        rng = np.random.default_rng(self.random_seed)
        return [{p.key: p.draw(rng) for p in self.params} for _ in range(self.samples)]

    def points(self) -> list[dict]:
        """Every run: parameter point x scenario x mode x seed (a plain dict each)."""
        out = []
        for n, pp in enumerate(self.param_points()):
            for sc in self.scenarios:
                d = apply_params(sc.to_dict(), pp, sc.robot_params)
                for mode in self.modes:
                    for seed in self.seeds:
                        out.append({"scenario": d, "seed": seed, "mode": mode, "params": pp,
                                    "labels": {"point": n, "scenario": sc.name}})
        return out


def load_sweep_spec(path: str | Path) -> SweepSpec:
    from .. import scenario as _scenario

    t, base = read_spec(path, "sweep")
    _check_keys("sweep", t, {"scenarios": True, "seeds": False, "modes": False, "sampler": False,
                             "samples": False, "random_seed": False, "parameters": False})
    sampler = t.get("sampler", "grid")
    if sampler not in SAMPLERS:
        raise InputError("sweep.sampler", sampler, "one of " + ", ".join(repr(s) for s in SAMPLERS))
    scenarios = _load_scenarios("sweep.scenarios", t["scenarios"], base)
    seeds = seeds_of("sweep.seeds", t.get("seeds", 5))
    modes_in = t.get("modes")
    if modes_in is None:
        modes: list = [None]
    else:
        if not isinstance(modes_in, list) or not modes_in:
            raise InputError("sweep.modes", modes_in, "a non-empty list of modes: " + ", ".join(_scenario.MODES))
        for i, m in enumerate(modes_in):
            if m not in _scenario.MODES:
                raise InputError(f"sweep.modes[{i}]", m, "one of " + ", ".join(_scenario.MODES))
        modes = list(modes_in)
    ptab = t.get("parameters", {})
    if not isinstance(ptab, dict):
        raise InputError("sweep.parameters", ptab, "a table of parameter = values or range")
    flat = _flatten(ptab)
    params = [parse_param("sweep.parameters", k, v, need_steps=(sampler == "grid")) for k, v in flat.items()]
    check_params_apply("sweep.parameters", params, scenarios)
    samples = _int("sweep.samples", t.get("samples", 20), 1, MAX_RUNS)
    random_seed = _int("sweep.random_seed", t.get("random_seed", 1), 0, 2**32 - 1)
    spec = SweepSpec(scenarios, seeds, modes, sampler, params, samples, random_seed, Path(path))
    n_pts = math.prod(len(p.grid()) for p in params) if sampler == "grid" else samples
    n = n_pts * len(scenarios) * len(modes) * len(seeds)
    if n > MAX_RUNS:
        raise InputError("sweep", n, f"at most {MAX_RUNS} runs (parameter points x scenarios x modes x seeds)")
    return spec


def _flatten(d: dict, prefix: str = "") -> dict:
    """``{"speeds": {"v_max_mps": [..]}}`` and ``{"speeds.v_max_mps": [..]}`` alike: a value is a
    list or a range table (one with ``min``)."""
    out = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict) and "min" not in v and "max" not in v:
            out.update(_flatten(v, key + "."))
        else:
            out[key] = v
    return out


# --- tune -----------------------------------------------------------------------------------------
@dataclass
class Ensemble:
    """Scenarios x speeds x floors x seeds (one run each)."""

    scenarios: list
    speeds_mps: list[float | None]
    floors_mu: list[float | None]
    seeds: list[int]
    mode: str | None

    def points(self, gains: dict) -> list[dict]:
        out = []
        for sc in self.scenarios:
            for v in self.speeds_mps:
                for mu in self.floors_mu:
                    pp: dict = {}
                    if v is not None:
                        pp["speeds.v_max_mps"] = v
                    if mu is not None:
                        pp["floor.mu"] = mu
                    d = apply_params(sc.to_dict(), {**pp, **{f"gains.{k}": g for k, g in gains.items()}}, sc.robot_params)
                    for seed in self.seeds:
                        out.append({"scenario": d, "seed": seed, "mode": self.mode, "params": dict(gains),
                                    "labels": {"scenario": sc.name, "speed_mps": v, "floor_mu": mu}})
        return out

    def __len__(self) -> int:
        return len(self.scenarios) * len(self.speeds_mps) * len(self.floors_mu) * len(self.seeds)


@dataclass
class TuneSpec:
    train: Ensemble
    validation: Ensemble
    params: list[Param]
    trials: int
    sampler_seed: int
    time_weight_m_per_s: float
    not_arrived_penalty_m: float
    path: Path | None = None
    notes: list[str] = field(default_factory=list)


def _floats(key: str, v: Any, lo: float, hi: float) -> list:
    if v is None:
        return [None]
    if not isinstance(v, list) or not v:
        raise InputError(key, v, f"a non-empty list of numbers in ({lo:g}, {hi:g}]")
    out = []
    for i, x in enumerate(v):
        x = _num(f"{key}[{i}]", x)
        if not lo < x <= hi:
            raise InputError(f"{key}[{i}]", x, f"a number in ({lo:g}, {hi:g}]")
        out.append(x)
    return out


def _ensemble(prefix: str, t: dict, base: Path, scenarios_default=None, mode=None) -> Ensemble:
    scen = (_load_scenarios(f"{prefix}.scenarios", t["scenarios"], base) if "scenarios" in t
            else scenarios_default)
    if scen is None:
        raise InputError(f"{prefix}.scenarios", None, "a non-empty list of scenario names or paths", "missing")
    return Ensemble(scen, _floats(f"{prefix}.speeds_mps", t.get("speeds_mps"), 0.0, 5.0),
                    _floats(f"{prefix}.floors_mu", t.get("floors_mu"), 0.0, 2.0),
                    seeds_of(f"{prefix}.seeds", t.get("seeds", 20)), mode)


def load_tune_spec(path: str | Path) -> TuneSpec:
    from .. import scenario as _scenario

    t, base = read_spec(path, "tune")
    _check_keys("tune", t, {"scenarios": True, "speeds_mps": False, "floors_mu": False, "seeds": False,
                            "mode": False, "trials": False, "sampler_seed": False, "parameters": True,
                            "objective": False, "validation": True})
    mode = t.get("mode")
    if mode is not None and mode not in _scenario.MODES:
        raise InputError("tune.mode", mode, "one of " + ", ".join(_scenario.MODES))
    train = _ensemble("tune", t, base, mode=mode)
    v = t["validation"]
    if not isinstance(v, dict):
        raise InputError("tune.validation", v, "a table {seeds, floors_mu, speeds_mps, scenarios}")
    _check_keys("tune.validation", v, {"scenarios": False, "speeds_mps": False, "floors_mu": False, "seeds": True})
    val = _ensemble("tune.validation", v, base, scenarios_default=train.scenarios, mode=mode)
    if set(val.seeds) & set(train.seeds):
        both = sorted(set(val.seeds) & set(train.seeds))
        raise InputError("tune.validation.seeds", v["seeds"], "seeds the search never sees (none of tune.seeds)",
                         f"shared: {both[:5]}")
    ptab = t["parameters"]
    if not isinstance(ptab, dict) or not ptab:
        raise InputError("tune.parameters", ptab, "a table of gain = {min, max[, log]}: " + ", ".join(TUNABLE))
    params = []
    limits = _scenario._SCHEMA["gains"]
    for k, r in ptab.items():
        if k not in TUNABLE:
            raise InputError(f"tune.parameters.{k}", r, "one of the gains " + ", ".join(TUNABLE), "unknown parameter")
        p = parse_param("tune.parameters", k, r, need_steps=False)
        if p.values is not None:
            raise InputError(f"tune.parameters.{k}", r, "a range {min, max[, log]}")
        num = limits[TUNABLE[k][0]]
        for end, x in (("min", p.lo), ("max", p.hi)):
            try:
                num.check(f"tune.parameters.{k}.{end}", x)
            except InputError as exc:
                raise InputError(exc.name, x, exc.allowed, "outside what the controller allows") from None
        if TUNABLE[k][1].endswith(("k_pos_per_s", "k_cross_per_s", "k_heading_per_s")) and p.lo <= 0:
            raise InputError(f"tune.parameters.{k}.min", p.lo, "a number > 0")
        params.append(p)
    obj = t.get("objective", {})
    if not isinstance(obj, dict):
        raise InputError("tune.objective", obj, "a table {time_weight_m_per_s, not_arrived_penalty_m}")
    _check_keys("tune.objective", obj, {"time_weight_m_per_s": False, "not_arrived_penalty_m": False})
    w = _num("tune.objective.time_weight_m_per_s", obj.get("time_weight_m_per_s", 0.005))
    pen = _num("tune.objective.not_arrived_penalty_m", obj.get("not_arrived_penalty_m", 0.1))
    if w < 0:
        raise InputError("tune.objective.time_weight_m_per_s", w, "a number >= 0")
    if pen < 0:
        raise InputError("tune.objective.not_arrived_penalty_m", pen, "a number >= 0")
    trials = _int("tune.trials", t.get("trials", 30), 1, 100_000)
    seed = _int("tune.sampler_seed", t.get("sampler_seed", 1), 0, 2**32 - 1)
    if len(train) * trials > MAX_RUNS:
        raise InputError("tune.trials", trials, f"at most {MAX_RUNS // max(1, len(train))} trials of {len(train)} runs")
    return TuneSpec(train, val, params, trials, seed, w, pen, Path(path))


__all__ = ["SweepSpec", "TuneSpec", "Ensemble", "Param", "TUNABLE", "load_sweep_spec", "load_tune_spec"]
