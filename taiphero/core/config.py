"""Scenario configuration: TOML files -> typed, frozen dataclasses.

SI units throughout (m, s, rad), except where a key's name says otherwise (`_deg`).
The loader is generic: it walks the dataclass fields and their type hints, so a new
key or section is just a new field. Per-field limits live in the field metadata
(see `_f`); checks across fields live in each class's `_problems` method.

Every bad input raises `InputError(source, "dotted.key", message)`, where source is
the scenario file (or "--set" for a command-line override).
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import math
import os
import re
import tomllib
import types
from collections.abc import Iterator, Sequence
from dataclasses import MISSING, dataclass, field
from pathlib import Path
from typing import Any, Literal, Union, get_args, get_origin, get_type_hints

from taiphero import scenarios
from taiphero.core import robot
from taiphero.core.errors import InputError, did_you_mean

__all__ = [
    "BehaviourConfig",
    "Circle",
    "LidarConfig",
    "LocalizationConfig",
    "MapConfig",
    "NavigationConfig",
    "PheromoneConfig",
    "Resource",
    "RobotsConfig",
    "Scenario",
    "SensorConfig",
    "apply_overrides",
    "from_dict",
    "load_scenario",
    "parse_override",
    "to_dict",
]


def _f(default: Any = MISSING, **limits: Any) -> Any:
    """A dataclass field with limits checked by the loader.

    gt / ge / le: numeric bounds; odd: an odd integer; nonempty: a non-empty string
    or array; internal: not a TOML key (set by the loader, kept by to_dict/from_dict).
    """
    return field(default=default, metadata=limits)


def _must_exceed(obj, key: str, other: str) -> Iterator[tuple[str, str]]:
    """The check that obj.key > obj.other, as a _problems entry for key."""
    value, bound = getattr(obj, key), getattr(obj, other)
    if value <= bound:
        yield key, f"must be greater than {other} ({bound:g}), got {value:g}"


@dataclass(frozen=True)
class Circle:
    """A disc in world coordinates: centre (x, y) in m, radius in m."""

    x: float
    y: float
    radius: float = _f(gt=0)


@dataclass(frozen=True)
class Resource:
    """A resource patch: centre (x, y) and radius in m, quality in 0..100."""

    name: str = _f(nonempty=True)
    x: float
    y: float
    radius: float = _f(gt=0)
    quality: float = _f(ge=0, le=100)


@dataclass(frozen=True)
class MapConfig:
    """The arena: a ROS map YAML, or wall segments [x0, y0, x1, y1] in m (exactly one).

    yaml is resolved against the scenario file's folder at load time, so a loaded
    Scenario holds an absolute path. resolution (m per cell) and wall_thickness (m)
    apply when rasterising walls.
    """

    yaml: str | None = _f(None, nonempty=True)
    walls: tuple[tuple[float, float, float, float], ...] = ()
    resolution: float = _f(0.05, gt=0)
    wall_thickness: float = _f(0.05, gt=0)

    def _problems(self) -> Iterator[tuple[str | None, str]]:
        if self.yaml is not None and self.walls:
            yield None, "give either yaml (a ROS map) or walls (segments), not both"
        if self.yaml is None and not self.walls:
            yield None, "needs yaml (a ROS map YAML file) or walls (a list of [x0, y0, x1, y1])"


@dataclass(frozen=True)
class RobotsConfig:
    """The swarm: number of robots, and the delay in s between robot starts."""

    count: int = _f(3, ge=1)
    start_delay_s: float = _f(2.0, ge=0)


@dataclass(frozen=True)
class PheromoneConfig:
    """The pheromone grid and its deposits.

    evaporation: epsilon in 1/s; diffusion: gamma in 1/s per neighbour; the grid is
    updated every update_period_s s, with P' = (1 - eps*dt) (P + gamma*dt Laplacian(P)).
    integer: floor to integers 0..100 after each update (as the thesis) or keep floats.
    A deposit is a blob_size x blob_size Gaussian of blob_sigma_cells cells, normalised
    to unit peak or unit sum, times the quality. Robots send their local map every
    broadcast_period_s s. merge "accumulate" (the thesis): the central node adds each
    received map (what the robot laid since its last message) clamped, and its own map
    evaporates; "latest": the central map is the clamped sum of the latest local maps,
    which evaporate (taiphero.foraging.pheromone).
    """

    evaporation: float = _f(0.002, ge=0)
    diffusion: float = _f(0.01, ge=0)
    update_period_s: float = _f(5.0, gt=0)
    integer: bool = True
    blob_size: int = _f(11, ge=1, odd=True)
    blob_sigma_cells: float = _f(1.2, gt=0)
    blob_normalization: Literal["peak", "sum"] = "peak"
    broadcast_period_s: float = _f(1.0, gt=0)
    merge: Literal["accumulate", "latest"] = "accumulate"

    def _problems(self) -> Iterator[tuple[str | None, str]]:
        gamma_dt = self.diffusion * self.update_period_s
        if gamma_dt > 0.25:
            yield "diffusion", (
                f"diffusion * update_period_s = {gamma_dt:g} exceeds 0.25, where the "
                "diffusion stencil becomes unstable; lower diffusion or update_period_s"
            )
        eps_dt = self.evaporation * self.update_period_s
        if eps_dt > 1:
            yield "evaporation", (
                f"evaporation * update_period_s = {eps_dt:g} exceeds 1, which would make "
                "pheromone negative; lower evaporation or update_period_s"
            )


@dataclass(frozen=True)
class SensorConfig:
    """The pheromone sensor: `sectors` sectors over angle_deg degrees, radius_m in m."""

    sectors: int = _f(5, ge=1)
    angle_deg: float = _f(180.0, gt=0, le=360)
    radius_m: float = _f(0.5, gt=0)


@dataclass(frozen=True)
class LidarConfig:
    """The laser scanner (LDS-01): beams, range limits in m, noise sigma in m, rate in Hz."""

    beams: int = _f(360, ge=1)
    range_min: float = _f(0.12, gt=0)
    range_max: float = _f(3.5, gt=0)
    noise_sigma: float = _f(0.01, ge=0)
    rate_hz: float = _f(5.0, gt=0)

    def _problems(self) -> Iterator[tuple[str | None, str]]:
        yield from _must_exceed(self, "range_max", "range_min")


@dataclass(frozen=True)
class BehaviourConfig:
    """The foraging behaviour's parameters the thesis does not give (see the README).

    Levy walk (random_walk): uniform direction, step length Pareto with exponent
    levy_mu from levy_min_step_m, truncated at levy_max_step_m; each goal gets
    walk_timeout_s; a goal keeps walk_wall_margin_m from obstacles (a step that ends
    nearer is cut back along its ray, or drawn again with walk_blocked_end "redraw").
    Pheromone follower (p_follower): follower_mode
    "nav_goal" sends a goal follower_distance_m toward the strongest sector with
    follower_timeout_s;
    "reactive" sets wheel speeds from the strongest sector. A sector sum of at least
    detection_threshold counts as pheromone seen. Driving home, a robot deposits every
    deposit_spacing_m travelled.
    """

    levy_mu: float = _f(1.5, gt=1)
    levy_min_step_m: float = _f(0.11, gt=0)
    levy_max_step_m: float = _f(5.0, gt=0)
    walk_timeout_s: float = _f(40.0, gt=0)
    walk_wall_margin_m: float = _f(0.3, ge=0)
    walk_blocked_end: Literal["pull_back", "redraw"] = "redraw"
    follower_mode: Literal["nav_goal", "reactive"] = "nav_goal"
    follower_distance_m: float = _f(0.5, gt=0)
    follower_timeout_s: float = _f(10.0, gt=0)
    detection_threshold: float = _f(100.0, gt=0)
    deposit_spacing_m: float = _f(0.1, gt=0)
    home_timeout_s: float = _f(120.0, gt=0)

    def _problems(self) -> Iterator[tuple[str | None, str]]:
        yield from _must_exceed(self, "levy_max_step_m", "levy_min_step_m")


@dataclass(frozen=True)
class LocalizationConfig:
    """How robots know where they are (every virtual act happens at this estimate).

    mode: "amcl" (particle filter on odometry and laser, as the thesis), "odometry"
    (noisy wheel odometry alone, which drifts) or "ground_truth". The other keys are
    amcl's, with turtlebot3_navigation's values: a fixed particle count, the
    likelihood-field model (z_hit, z_rand, sigma_hit in m, likelihood_max_dist in m,
    max_beams), the odometry noise alphas (odom_alpha1..4), the motion that triggers
    an update (update_min_d in m, update_min_a in rad) and the initial pose's spread
    (init_sigma_xy in m, init_sigma_theta in rad). recorded_map: the robots localize
    and plan on a map recorded by a simulated mapping tour (slightly wrong, as the
    thesis's gmapping map), while physics keeps the true walls; every run of an arena
    uses the one map its tour with seed map_seed records, as the thesis recorded one
    (the built-in arenas set it; a ROS map of your own is a recorded map already).
    """

    mode: Literal["amcl", "odometry", "ground_truth"] = "amcl"
    particles: int = _f(500, ge=10)
    max_beams: int = _f(180, ge=1)
    z_hit: float = _f(0.5, ge=0, le=1)
    z_rand: float = _f(0.5, ge=0, le=1)
    sigma_hit: float = _f(0.2, gt=0)
    likelihood_max_dist: float = _f(2.0, gt=0)
    odom_alpha1: float = _f(0.1, ge=0)
    odom_alpha2: float = _f(0.1, ge=0)
    odom_alpha3: float = _f(0.1, ge=0)
    odom_alpha4: float = _f(0.1, ge=0)
    update_min_d: float = _f(0.2, ge=0)
    update_min_a: float = _f(0.2, ge=0)
    init_sigma_xy: float = _f(0.5, ge=0)
    init_sigma_theta: float = _f(0.2618, ge=0)
    recorded_map: bool = False
    map_seed: int = _f(0, ge=0)

    @property
    def alphas(self) -> tuple[float, float, float, float]:
        return (self.odom_alpha1, self.odom_alpha2, self.odom_alpha3, self.odom_alpha4)

    @property
    def init_sigma(self) -> tuple[float, float, float]:
        return (self.init_sigma_xy, self.init_sigma_xy, self.init_sigma_theta)


@dataclass(frozen=True)
class NavigationConfig:
    """move_base as turtlebot3_navigation configures it for the Burger (2018-2020 ROS1
    releases), in SI units; the robot's footprint is taiphero.core.robot.FOOTPRINT.

    Costmap (costmap_common_params_burger): inscribed_radius (costmap_2d derives it
    from the footprint: the centre's distance to the nearest edge), inflation_radius,
    cost_scaling_factor, obstacle_range, raytrace_range. DWA
    (dwa_local_planner_params_burger): sim_time_s, vx_samples x vth_samples velocity
    samples, max_vel_x, max_vel_theta, acc_lim_x, acc_lim_theta, xy_goal_tolerance;
    the arc score is path_distance_bias x (distance from the path) +
    goal_distance_bias x (distance to the carrot) + occdist_scale x (the arc's
    highest cost), distances per 0.05 m cell as DWA scores them, plus
    heading_bias (rad) and speed_bias (the speed deficit as a share of max_vel_x),
    which stand for DWA's forward point and its preference for speed;
    forward_point_distance is the carrot's distance along the path. Where
    slow_distance_m > 0, the top speed shrinks linearly from slow_distance_m to
    stop_distance_m of free laser range ahead (not DWA's: off by default). move_base
    (move_base_params): planner_patience_s, oscillation_timeout_s,
    oscillation_distance_m; no_arc_patience_s of no valid arc count as stuck; after
    max_recoveries recoveries without progress the goal aborts.
    """

    inscribed_radius: float = _f(robot.INSCRIBED_RADIUS, gt=0)
    inflation_radius: float = _f(1.0, gt=0)
    cost_scaling_factor: float = _f(3.0, gt=0)
    obstacle_range: float = _f(3.0, gt=0)
    raytrace_range: float = _f(3.5, gt=0)
    sim_time_s: float = _f(1.5, gt=0)
    vx_samples: int = _f(8, ge=2)
    vth_samples: int = _f(15, ge=2)
    max_vel_x: float = _f(0.22, gt=0, le=0.22)
    max_vel_theta: float = _f(2.75, gt=0, le=2.84)
    acc_lim_x: float = _f(2.5, gt=0)
    acc_lim_theta: float = _f(3.2, gt=0)
    xy_goal_tolerance: float = _f(0.05, gt=0)
    path_distance_bias: float = _f(32.0, ge=0)
    goal_distance_bias: float = _f(20.0, ge=0)
    occdist_scale: float = _f(0.02, ge=0)
    heading_bias: float = _f(0.25, ge=0)
    speed_bias: float = _f(0.15, ge=0)
    forward_point_distance: float = _f(0.325, gt=0)
    slow_distance_m: float = _f(0.0, ge=0)
    stop_distance_m: float = _f(0.0, ge=0)
    planner_patience_s: float = _f(5.0, gt=0)
    oscillation_timeout_s: float = _f(10.0, gt=0)
    oscillation_distance_m: float = _f(0.2, gt=0)
    no_arc_patience_s: float = _f(3.0, gt=0)
    max_recoveries: int = _f(3, ge=0)

    def _problems(self) -> Iterator[tuple[str | None, str]]:
        yield from _must_exceed(self, "inflation_radius", "inscribed_radius")
        if self.raytrace_range < self.obstacle_range:
            yield "raytrace_range", (
                f"must be at least obstacle_range ({self.obstacle_range:g}), "
                f"got {self.raytrace_range:g}")
        if self.slow_distance_m > 0 and self.stop_distance_m >= self.slow_distance_m:
            yield "stop_distance_m", (
                f"must be less than slow_distance_m ({self.slow_distance_m:g}), "
                f"got {self.stop_distance_m:g}")
        if self.goal_distance_bias == 0 and self.heading_bias == 0:
            yield "goal_distance_bias", "goal_distance_bias and heading_bias are both 0: " \
                "nothing would steer a robot toward its goal"


@dataclass(frozen=True)
class Scenario:
    """A whole scenario; duration_s in s of simulated time.

    source is the file it came from and base_dir the folder that relative paths in it
    are resolved against; both are set by the loader, not written in the TOML.
    """

    name: str = _f(nonempty=True)
    duration_s: float = _f(gt=0)
    map: MapConfig
    home: Circle
    robots: RobotsConfig
    resources: tuple[Resource, ...] = _f(nonempty=True)
    pheromone: PheromoneConfig
    sensor: SensorConfig
    lidar: LidarConfig
    localization: LocalizationConfig
    behaviour: BehaviourConfig
    navigation: NavigationConfig
    description: str = ""
    source: str | None = _f(None, internal=True)
    base_dir: str | None = _f(None, internal=True)

    def _problems(self) -> Iterator[tuple[str | None, str]]:
        first: dict[str, int] = {}
        for i, resource in enumerate(self.resources):
            if resource.name in first:
                yield f"resources.{i}.name", (
                    f'duplicate resource name "{resource.name}" '
                    f"(also resources.{first[resource.name]})"
                )
            first.setdefault(resource.name, i)


# ---------------------------------------------------------------- public functions


def load_scenario(path_or_name: str | os.PathLike, overrides: Sequence[str] = ()) -> Scenario:
    """Load a built-in scenario by name, or a `.toml` file, apply `overrides`, validate."""
    path = _locate(path_or_name)
    source = str(path)
    raw = _read_toml(path, source)
    for key in _internal_keys(Scenario):
        if key in raw:
            raise InputError(source, key, f'unknown key; "{key}" is set by the loader')
    raw, overridden = _apply(raw, overrides, "--set")
    raw.update(source=source, base_dir=os.path.dirname(os.path.abspath(path)))
    try:
        return from_dict(raw, source)
    except InputError as error:
        # A bad value that came from the command line should not blame the file.
        if error.field and any(_is_within(error.field, key) for key in overridden):
            raise InputError("--set", error.field, error.message) from None
        raise


def parse_override(text: str, source: str = "--set") -> tuple[str, Any]:
    """Split `section.key=value` into ("section.key", value).

    The value is read as a TOML value (numbers, booleans, strings, arrays, inline
    tables) and falls back to the plain text, so `map.yaml=maps/a.yaml` works unquoted.
    """
    key, sep, text_value = text.partition("=")
    key = key.strip()
    if not sep or not key or any(not part.strip() for part in key.split(".")):
        raise InputError(source, text or None, "expected section.key=value")
    try:
        parsed = tomllib.loads("v = " + text_value)
    except tomllib.TOMLDecodeError:
        parsed = {}
    value = parsed["v"] if list(parsed) == ["v"] else text_value.strip()
    return ".".join(part.strip() for part in key.split(".")), value


def apply_overrides(raw: dict, overrides: Sequence[str], source: str = "--set") -> dict:
    """A copy of the raw scenario dict with each `section.key=value` override set.

    Keys are checked against the schema; an array of tables is indexed from 0
    (`resources.1.quality=15`) or by name (`resources.B.quality=15`). Tables missing
    from the file are created. Values are checked later, when the dict is loaded.
    """
    return _apply(raw, overrides, source)[0]


def to_dict(scenario: Scenario) -> dict:
    """The resolved scenario as plain JSON-able data (tables as dicts, arrays as lists)."""
    return _plain(scenario)


def from_dict(data: dict, source: str | None = None) -> Scenario:
    """Build and validate a Scenario from a dict in the TOML (or `to_dict`) layout.

    `source` names the origin in error messages (default: the dict's own "source").
    A relative map.yaml is resolved against the dict's "base_dir" and must exist.
    """
    if source is None and isinstance(data, dict) and isinstance(data.get("source"), str):
        source = data["source"]
    scenario = _build(Scenario, data, source, "")
    if scenario.map.yaml is not None:
        yaml_path = os.path.normpath(os.path.join(scenario.base_dir or "", scenario.map.yaml))
        if not os.path.isfile(yaml_path):
            raise InputError(source, "map.yaml", f"no such file: {yaml_path}")
        scenario = dataclasses.replace(
            scenario, map=dataclasses.replace(scenario.map, yaml=yaml_path)
        )
    return scenario


# ---------------------------------------------------------------- reading files


def _locate(path_or_name: str | os.PathLike) -> Path:
    text = os.fspath(path_or_name)
    if not isinstance(path_or_name, os.PathLike) and text in scenarios.names():
        return scenarios.path(text)
    looks_like_path = (
        isinstance(path_or_name, os.PathLike)
        or text.endswith(".toml")
        or "/" in text
        or os.sep in text
        or os.path.exists(text)
    )
    if looks_like_path:
        return Path(text)
    return scenarios.path(text)  # raises InputError, with a "did you mean"


def _read_toml(path: Path, source: str) -> dict:
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise InputError(source, None, "no such file") from None
    except IsADirectoryError:
        raise InputError(source, None, "is a directory, not a TOML file") from None
    except OSError as error:
        raise InputError(source, None, f"cannot read: {error.strerror or error}") from None
    try:
        return tomllib.loads(data.decode("utf-8"))
    except UnicodeDecodeError:
        raise InputError(source, None, "is not UTF-8 text") from None
    except tomllib.TOMLDecodeError as error:
        message = str(error)
        where = re.search(r"\s*\(at (line \d+, column \d+)\)", message)
        if where:
            message = message[: where.start()] + message[where.end() :]
        raise InputError(
            source, where.group(1) if where else None, f"invalid TOML: {message}"
        ) from None


# ---------------------------------------------------------------- the generic loader


@functools.cache
def _schema(cls: type) -> dict[str, tuple[dataclasses.Field, Any]]:
    """Field name -> (field, resolved type hint)."""
    hints = get_type_hints(cls)
    return {f.name: (f, hints[f.name]) for f in dataclasses.fields(cls)}


def _toml_keys(cls: type) -> list[str]:
    return [name for name, (f, _) in _schema(cls).items() if not f.metadata.get("internal")]


def _internal_keys(cls: type) -> list[str]:
    return [name for name, (f, _) in _schema(cls).items() if f.metadata.get("internal")]


def _has_default(f: dataclasses.Field) -> bool:
    return f.default is not MISSING or f.default_factory is not MISSING


def _join(prefix: str, key: str | int) -> str:
    return f"{prefix}.{key}" if prefix else str(key)


def _is_within(field_key: str, key: str) -> bool:
    return field_key == key or field_key.startswith(key + ".")


def _describe(value: Any) -> str:
    if isinstance(value, bool):
        return f"a boolean ({str(value).lower()})"
    if isinstance(value, int):
        return f"an integer ({value})"
    if isinstance(value, float):
        return f"a number ({value:g})"
    if isinstance(value, str):
        return f'a string ("{value}")' if len(value) <= 40 else "a string"
    if isinstance(value, (list, tuple)):
        return "an array"
    if isinstance(value, dict):
        return "a table"
    if value is None:
        return "nothing (null)"
    return f"a {type(value).__name__}"


def _expected(hint: Any) -> str:
    if dataclasses.is_dataclass(hint):
        return "a table"
    if get_origin(hint) is tuple:
        return "an array"
    if get_origin(hint) is Literal:
        return "one of " + ", ".join(f'"{choice}"' for choice in get_args(hint))
    names = {bool: "true or false", int: "an integer", float: "a number", str: "a string"}
    return names.get(hint, str(hint))


def _build(cls: type, raw: Any, source: str | None, prefix: str) -> Any:
    """An instance of dataclass `cls` from the table `raw` found at key `prefix`."""
    if not isinstance(raw, dict):
        raise InputError(source, prefix or None, f"expected a table, got {_describe(raw)}")
    schema = _schema(cls)
    # Internal keys (source, base_dir) are only accepted at the top (from_dict).
    known = _toml_keys(cls) if prefix else list(schema)
    for key in raw:
        if key not in known:
            raise _unknown_key(source, prefix, str(key), _toml_keys(cls))
    values = {}
    for name, (f, hint) in schema.items():
        key = _join(prefix, name)
        if name in raw:
            values[name] = _convert(hint, raw[name], source, key)
            _check_limits(values[name], f.metadata, source, key)
        elif not _has_default(f):
            values[name] = _default_table(hint, source, key)
    obj = cls(**values)
    problems = obj._problems() if hasattr(obj, "_problems") else ()
    for key, message in problems:
        raise InputError(source, _join(prefix, key) if key else prefix or None, message)
    return obj


def _default_table(hint: Any, source: str | None, key: str) -> Any:
    """A left-out table is all defaults; it is required when those are not valid."""
    if dataclasses.is_dataclass(hint):
        try:
            return _build(hint, {}, source, key)
        except InputError:
            raise InputError(source, key, f"missing required table [{key}]") from None
    if get_origin(hint) is tuple and dataclasses.is_dataclass(get_args(hint)[0]):
        raise InputError(source, key, f"missing: at least one [[{key}]] table is required")
    raise InputError(source, key, "missing required key")


def _unknown_key(source: str | None, prefix: str, key: str, known: list[str]) -> InputError:
    hint = did_you_mean(key, known) or "; expected one of: " + ", ".join(known)
    return InputError(source, _join(prefix, key), f"unknown key{hint}")


def _convert(hint: Any, value: Any, source: str | None, key: str) -> Any:
    """`value` checked against the type `hint` (and made immutable)."""
    origin, args = get_origin(hint), get_args(hint)

    def wrong_type() -> InputError:
        return InputError(source, key, f"expected {_expected(hint)}, got {_describe(value)}")

    if dataclasses.is_dataclass(hint):
        return _build(hint, value, source, key)
    if origin in (Union, types.UnionType):  # only `X | None` is used
        if value is None and type(None) in args:
            return None
        (inner,) = [arg for arg in args if arg is not type(None)]
        return _convert(inner, value, source, key)
    if origin is Literal:
        if not isinstance(value, str):
            raise wrong_type()
        if value not in args:
            choices = [str(choice) for choice in args]
            raise InputError(
                source,
                key,
                f'must be one of {", ".join(choices)}, got "{value}"{did_you_mean(value, choices)}',
            )
        return value
    if origin is tuple:
        if not isinstance(value, (list, tuple)):
            raise wrong_type()
        if len(args) == 2 and args[1] is Ellipsis:
            item_hints = [args[0]] * len(value)
        else:
            if len(value) != len(args):
                what = "numbers" if all(arg is float for arg in args) else "items"
                raise InputError(
                    source, key, f"expected an array of {len(args)} {what}, got {len(value)}"
                )
            item_hints = list(args)
        return tuple(
            _convert(item_hint, item, source, _join(key, i))
            for i, (item_hint, item) in enumerate(zip(item_hints, value, strict=True))
        )
    if hint is bool:
        if not isinstance(value, bool):
            raise wrong_type()
        return value
    if hint is int:
        # bool is a subclass of int in Python, but `count = true` is a mistake.
        if isinstance(value, bool) or not isinstance(value, int):
            raise wrong_type()
        return value
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise wrong_type()
        try:
            number = float(value)
        except OverflowError:
            number = math.inf
        if not math.isfinite(number):
            raise InputError(source, key, f"must be a finite number, got {value}")
        return number
    if hint is str:
        if not isinstance(value, str):
            raise wrong_type()
        return value
    raise TypeError(f"config: unsupported type hint {hint!r} for {key}")


def _check_limits(value: Any, limits: dict, source: str | None, key: str) -> None:
    def fail(message: str) -> None:
        raise InputError(source, key, message)

    if value is None:
        return
    shown = f"{value:g}" if isinstance(value, float) else str(value)
    if "gt" in limits and not value > limits["gt"]:
        fail(f"must be > {limits['gt']}, got {shown}")
    if "ge" in limits and not value >= limits["ge"]:
        fail(f"must be >= {limits['ge']}, got {shown}")
    if "le" in limits and not value <= limits["le"]:
        fail(f"must be <= {limits['le']}, got {shown}")
    if limits.get("odd") and value % 2 != 1:
        fail(f"must be odd (so that there is a centre cell), got {shown}")
    if limits.get("nonempty") and len(value) == 0:
        fail("must have at least one entry" if isinstance(value, tuple) else "must not be empty")


def _plain(value: Any) -> Any:
    if dataclasses.is_dataclass(value):
        return {f.name: _plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, (list, tuple)):
        return [_plain(item) for item in value]
    return value


# ---------------------------------------------------------------- overrides


def _apply(raw: dict, overrides: Sequence[str], source: str) -> tuple[dict, list[str]]:
    """apply_overrides, also returning each override's key with names turned into indexes."""
    raw = copy.deepcopy(raw)
    keys = [_set(raw, *parse_override(text, source), source) for text in overrides]
    return raw, keys


def _set(raw: dict, dotted: str, value: Any, source: str) -> str:
    """Set raw[dotted] = value, walking the schema alongside the dict; the key set."""
    node: Any = raw
    hint: Any = Scenario
    done = ""
    parts = dotted.split(".")
    for depth, part in enumerate(parts):
        if dataclasses.is_dataclass(hint):
            keys = _toml_keys(hint)
            if part not in keys:
                raise _unknown_key(source, done, part, keys)
            slot: str | int = part
            hint = _schema(hint)[part][1]
        elif get_origin(hint) is tuple:
            slot = _index(node, part, source, done)
            args = get_args(hint)
            variadic = len(args) == 2 and args[1] is Ellipsis
            hint = args[0] if variadic else args[min(slot, len(args) - 1)]
        else:
            raise InputError(source, _join(done, part), f"{done} is a single value, not a table")
        while get_origin(hint) in (Union, types.UnionType):  # `X | None`: walk into X
            (hint,) = [arg for arg in get_args(hint) if arg is not type(None)]
        done = _join(done, slot)

        if depth == len(parts) - 1:
            node[slot] = value
            return done
        if isinstance(node, dict) and slot not in node and dataclasses.is_dataclass(hint):
            node[slot] = {}  # a table the file left out (all defaults)
        node = node[slot] if isinstance(node, list) else node.get(slot)
        if dataclasses.is_dataclass(hint) and not isinstance(node, dict):
            raise InputError(source, done, f"is not a table in the scenario, cannot set {dotted}")
    raise AssertionError("unreachable")


def _index(node: Any, part: str, source: str, done: str) -> int:
    """The position in the array `node` named by `part`: a 0-based index or a name."""
    if not isinstance(node, list):
        raise InputError(source, done, "is not an array in the scenario")
    if part.isascii() and part.isdigit():
        if int(part) < len(node):
            return int(part)
        raise InputError(
            source, _join(done, part), f"no such entry: {done} has {len(node)} (indexed from 0)"
        )
    names = [str(item.get("name")) for item in node if isinstance(item, dict) and "name" in item]
    for i, item in enumerate(node):
        if isinstance(item, dict) and item.get("name") == part:
            return i
    raise InputError(
        source,
        _join(done, part),
        f'no entry named "{part}"{did_you_mean(part, names)}; use an index from 0 or a name',
    )
