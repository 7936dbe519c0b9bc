"""Parameter sweeps (`taiphero sweep SPEC`): a grid of scenario values x repetitions,
run through the batch machinery, one tidy table back.

A spec is a TOML file (or the name of a built-in study, taiphero/runs/studies/):

    name = "my-sweep"
    scenarios = ["one", "two"]        # built-in names or paths
    kinds = ["pheromone", "baseline"] # either or both
    seeds = "0-7"                     # a range or a list
    # duration_s = 600                # optional override
    # design = "grid"                 # or "one-at-a-time"
    [parameters]                      # any scenario key, as --set takes it
    "robots.count" = [1, 3, 8]
    "pheromone.evaporation" = { scale = [0.5, 1, 2] }   # x the scenario's own value

With design "grid" the points are the product of the parameters' values; with
"one-at-a-time" each key takes its values alone while the others keep the
scenario's, and the point where every key has its scenario value (or scale 1) runs
once. Every point is validated against every scenario before anything runs: an
unknown key, an empty or non-list value, a value the scenario check refuses, or an
empty grid is one InputError naming the spec file and the key.

A sweep folder is a batch folder whose conditions are `p<k>-<scenario>-<kind>`;
points.json holds each point's values, and summary.csv gets a column per swept key
(named as in the spec; a scaled key also gets `<key> scale`).
"""

from __future__ import annotations

import functools
import itertools
import json
import math
import os
import tomllib
from dataclasses import dataclass
from importlib.resources import files
from pathlib import Path
from typing import Any

from taiphero.core.config import load_scenario, to_dict
from taiphero.core.errors import InputError, did_you_mean
from taiphero.runs.batch import Task, condition_name, parse_seeds

KEYS = ("name", "scenarios", "kinds", "seeds", "duration_s", "design", "parameters")
KINDS = ("pheromone", "baseline")
DESIGNS = ("grid", "one-at-a-time")


@dataclass(frozen=True)
class Axis:
    """One swept key: its values, or its scale factors (values = factor x the
    scenario's own value)."""

    key: str
    values: tuple
    scaled: bool = False


@dataclass(frozen=True)
class Spec:
    name: str
    source: str
    scenarios: tuple[str, ...]
    kinds: tuple[str, ...]
    seeds: tuple[int, ...]
    axes: tuple[Axis, ...]
    design: str = "grid"
    duration_s: float | None = None


def studies() -> list[str]:
    """The built-in studies' names."""
    return sorted(p.name[:-5] for p in files(__package__).joinpath("studies").iterdir()
                  if p.name.endswith(".toml"))


def locate(spec: str) -> Path:
    """The spec file: a path, or a built-in study's file."""
    if spec in studies():
        return Path(str(files(__package__).joinpath("studies", f"{spec}.toml")))
    path = Path(spec)
    if not path.is_file():
        raise InputError(spec, None, "no such sweep spec file, and no built-in study of that "
                         f"name{did_you_mean(spec, studies())}; built-in: {', '.join(studies())}")
    return path


def load_spec(spec: str, seeds: str | None = None, duration_s: float | None = None) -> Spec:
    """Read and check a spec (the command line's --seeds and --duration win over its
    own), including every point against every scenario; InputError on the first
    problem, naming the file and the key."""
    path = locate(spec)
    src = str(path)
    try:
        raw = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as e:
        raise InputError(src, None, f"not valid TOML: {e}") from None
    for key in raw:
        if key not in KEYS:
            raise InputError(src, key, f"unknown key{did_you_mean(key, KEYS)}; known: "
                             f"{', '.join(KEYS)}")
    for key in ("name", "scenarios", "kinds", "seeds", "parameters"):
        if key not in raw:
            raise InputError(src, key, "missing")
    if not isinstance(raw["name"], str) or not raw["name"].strip():
        raise InputError(src, "name", "must be a non-empty string")
    scenarios = _names(src, "scenarios", raw["scenarios"])
    kinds = _names(src, "kinds", raw["kinds"])
    for kind in kinds:
        if kind not in KINDS:
            raise InputError(src, "kinds", f'unknown kind "{kind}"{did_you_mean(kind, KINDS)}; '
                             f"kinds: {', '.join(KINDS)}")
    design = raw.get("design", "grid")
    if design not in DESIGNS:
        raise InputError(src, "design", f"must be one of {', '.join(DESIGNS)}, not {design!r}")
    seed_text = seeds if seeds is not None else raw["seeds"]
    if isinstance(seed_text, list):
        seed_text = ",".join(str(v) for v in seed_text)
    got = parse_seeds(str(seed_text), "--seeds" if seeds is not None else f"{src}: seeds")
    duration = duration_s if duration_s is not None else raw.get("duration_s")
    if duration is not None and (isinstance(duration, bool)
                                 or not isinstance(duration, int | float)
                                 or not math.isfinite(duration) or duration <= 0):
        raise InputError(src, "duration_s",
                         f"must be a positive number of seconds, not {duration!r}")
    if not isinstance(raw["parameters"], dict) or not raw["parameters"]:
        raise InputError(src, "parameters", "the grid is empty: give at least one key with a "
                         "list of values")
    axes = tuple(_axis(src, key, value) for key, value in raw["parameters"].items())
    spec = Spec(raw["name"].strip(), src, tuple(scenarios), tuple(dict.fromkeys(kinds)),
                tuple(got), axes, design, None if duration is None else float(duration))
    for scenario in spec.scenarios:
        for point in points(spec, scenario):
            _check(spec, scenario, point)
    return spec


def _names(src: str, key: str, value) -> list[str]:
    if not isinstance(value, list) or not value:
        raise InputError(src, key, "must be a non-empty list of names")
    if not all(isinstance(v, str) and v for v in value):
        raise InputError(src, key, "must list names (strings)")
    return value


def _axis(src: str, key: str, value) -> Axis:
    where = f"parameters.{key}"
    scaled = isinstance(value, dict)
    if scaled:
        if list(value) != ["scale"]:
            raise InputError(src, where, 'a table here holds one key, "scale", a list of factors')
        value = value["scale"]
    if not isinstance(value, list):
        raise InputError(src, where, f"must be a list of values, not {value!r}")
    if not value:
        raise InputError(src, where, "the list of values is empty")
    if scaled and not all(isinstance(v, int | float) and not isinstance(v, bool)
                          and math.isfinite(v) and v > 0 for v in value):
        raise InputError(src, where, "scale factors must be positive numbers")
    if any(isinstance(v, list | dict) for v in value):
        raise InputError(src, where, "each value must be a number, a string or a boolean")
    return Axis(key, tuple(value), scaled)


# --- the points -------------------------------------------------------------------------


def points(spec: Spec, scenario: str) -> list[dict[str, Any]]:
    """Every point of the sweep for one scenario, in order: {key: (value, scale or
    None)}. Scaled keys are resolved against the scenario's own value."""
    own = {a.key: _current(spec, scenario, a.key) for a in spec.axes if a.scaled}

    def entry(axis: Axis, v):
        if axis.scaled:
            value = own[axis.key] * v
            if isinstance(own[axis.key], int) and not isinstance(own[axis.key], bool):
                value = round(value)
            return value, v
        return v, None

    if spec.design == "grid":
        combos = itertools.product(*[a.values for a in spec.axes])
        return [{a.key: entry(a, v) for a, v in zip(spec.axes, combo, strict=True)}
                for combo in combos]
    out = [{a.key: (own[a.key], 1) if a.scaled else (_current(spec, scenario, a.key), None)
            for a in spec.axes}]
    for axis in spec.axes:
        for v in axis.values:
            point = dict(out[0])
            point[axis.key] = entry(axis, v)
            if point != out[0]:
                out.append(point)
    return out


def _current(spec: Spec, scenario: str, key: str):
    """The scenario's own value of a dotted key."""
    node: Any = _resolved(spec.source, scenario)
    for part in key.split("."):
        if isinstance(node, list):
            match = [n for n in node if isinstance(n, dict) and n.get("name") == part]
            node = match[0] if match else (node[int(part)] if part.isdigit()
                                           and int(part) < len(node) else None)
        elif isinstance(node, dict):
            node = node.get(part)
        else:
            node = None
        if node is None:
            break
    if node is None:
        _check(spec, scenario, {key: (0, None)})  # an unknown key: the scenario check says so
        raise InputError(spec.source, f"parameters.{key}", "has no value in scenario "
                         f'"{scenario}" to scale')
    if isinstance(node, bool) or not isinstance(node, int | float):
        raise InputError(spec.source, f"parameters.{key}", f"a scale needs a number, and "
                         f'"{scenario}" has {node!r}')
    return node


@functools.lru_cache(maxsize=32)
def _resolved(source: str, scenario: str) -> dict:
    try:
        return to_dict(load_scenario(scenario))
    except InputError as e:
        raise InputError(source, "scenarios", e.line()) from None


def overrides(spec: Spec, point: dict) -> list[str]:
    """The --set overrides of a point (and the spec's duration)."""
    out = [f"{key}={_toml(value)}" for key, (value, _) in point.items()]
    return out + ([f"duration_s={spec.duration_s:g}"] if spec.duration_s else [])


def _toml(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value)  # a TOML basic string
    return repr(value)


def _check(spec: Spec, scenario: str, point: dict) -> None:
    """The scenario check of one point (the start lattice too); its complaint names
    the spec and the key."""
    from taiphero.foraging.sim import start_at_home
    from taiphero.world.arena import scenario_map

    try:
        sc = load_scenario(scenario, overrides(spec, point))
        start_at_home(sc, scenario_map(sc), sc.robots.count)
    except InputError as e:
        key = next((k for k in point if e.field and (e.field == k or e.field.startswith(k + ".")
                                                   or k.startswith(e.field + "."))), None)
        if e.source == "--set" or key is not None:
            values = ", ".join(f"{k}={v}" for k, (v, _) in point.items())
            raise InputError(spec.source, f"parameters.{key or e.field}",
                             f"{e.message} (scenario {scenario}, point {values})") from None
        if e.field == "scenario":
            raise InputError(spec.source, "scenarios", e.message) from None
        raise


# --- tasks and columns -------------------------------------------------------------------


def plan(spec: Spec, out: Path) -> tuple[list[Task], dict[str, dict]]:
    """Every task of the sweep, and each condition's swept columns."""
    tasks, columns = [], {}
    for scenario in spec.scenarios:
        name = load_scenario(scenario).name
        grid = points(spec, scenario)
        for k, point in enumerate(grid):
            sets = tuple(overrides(spec, point))
            for kind in spec.kinds:
                condition = f"p{k:02d}-{condition_name(name, kind == 'baseline')}"
                cols = {}
                for key, (value, scale) in point.items():
                    cols[key] = value
                    if scale is not None:
                        cols[f"{key} scale"] = scale
                if spec.design == "one-at-a-time":
                    # the one key that differs from the shared point (grid[0])
                    cols["varied"] = next((key for key in point if point[key] != grid[0][key]),
                                          "none")
                columns[condition] = cols
                for seed in spec.seeds:
                    folder = out / "runs" / condition / str(seed)
                    tasks.append(Task(str(scenario), sets, kind == "baseline", seed, str(folder)))
    return tasks, columns


def write_points(spec: Spec, out: Path, columns: dict[str, dict]) -> None:
    """points.json: the spec and each condition's swept values (for the report)."""
    out.mkdir(parents=True, exist_ok=True)
    data = {"name": spec.name, "spec": spec.source, "design": spec.design,
            "keys": [a.key for a in spec.axes],
            "scaled": [a.key for a in spec.axes if a.scaled],
            "conditions": columns}
    tmp = out / ".points.json"
    tmp.write_text(json.dumps(data, indent=1) + "\n")
    os.replace(tmp, out / "points.json")
