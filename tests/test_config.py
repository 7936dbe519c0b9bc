"""Scenario TOML -> typed, frozen dataclasses; every bad input is one InputError."""

from __future__ import annotations

import copy
import dataclasses
import json
import math
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from taiphero import scenarios
from taiphero.core.config import (
    Circle,
    MapConfig,
    PheromoneConfig,
    Resource,
    Scenario,
    apply_overrides,
    from_dict,
    load_scenario,
    parse_override,
    to_dict,
)
from taiphero.core.errors import InputError

MINIMAL = {
    "name": "box",
    "duration_s": 600,
    "map": {"walls": [[0, 0, 4, 0], [4, 0, 4, 4], [4, 4, 0, 4], [0, 4, 0, 0]]},
    "home": {"x": 0.5, "y": 0.5, "radius": 0.3},
    "resources": [
        {"name": "A", "x": 3.0, "y": 3.0, "radius": 0.4, "quality": 100},
        {"name": "B", "x": 3.0, "y": 1.0, "radius": 0.4, "quality": 15},
    ],
}


def _value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float) and not math.isfinite(v):
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf")
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, str):
        return json.dumps(v)
    return repr(v)


def to_toml(d: dict) -> str:
    """Enough of a TOML writer for these fixtures: scalars, tables, arrays of tables."""
    lines = [f"{k} = {_value(v)}" for k, v in d.items() if not isinstance(v, (dict, list))]
    lines += [f"{k} = {_value(v)}" for k, v in d.items() if isinstance(v, list) and not v]
    for k, v in d.items():
        if isinstance(v, dict):
            lines.append(f"[{k}]")
            lines += [f"{kk} = {_value(vv)}" for kk, vv in v.items()]
        elif isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
            for item in v:
                lines.append(f"[[{k}]]")
                lines += [f"{kk} = {_value(vv)}" for kk, vv in item.items()]
        elif isinstance(v, list) and v:
            lines.insert(0, f"{k} = {_value(v)}")
    return "\n".join(lines) + "\n"


def write(tmp_path: Path, d: dict, name: str = "scenario.toml") -> Path:
    path = tmp_path / name
    path.write_text(to_toml(d))
    return path


def write_ros_map(folder: Path) -> Path:
    """A 4 x 3 ROS map (YAML + binary PGM); returns the YAML's path."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "room.pgm").write_bytes(b"P5\n4 3\n255\n" + bytes([254] * 4 + [0] * 4 + [254] * 4))
    yaml = folder / "room.yaml"
    yaml.write_text(
        "image: room.pgm\nresolution: 0.05\norigin: [0.0, 0.0, 0.0]\n"
        "negate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n"
    )
    return yaml


@pytest.fixture
def minimal(tmp_path) -> Path:
    return write(tmp_path, MINIMAL)


# ---------------------------------------------------------------- valid input


def test_minimal_scenario_typed_values_and_defaults(minimal):
    s = load_scenario(minimal)
    assert s.name == "box" and s.description == ""
    assert s.duration_s == 600.0 and isinstance(s.duration_s, float)
    assert s.map.yaml is None
    assert s.map.walls[1] == (4.0, 0.0, 4.0, 4.0)
    assert all(isinstance(c, float) for wall in s.map.walls for c in wall)
    assert (s.map.resolution, s.map.wall_thickness) == (0.05, 0.05)
    assert s.home == Circle(0.5, 0.5, 0.3)
    assert s.resources == (Resource("A", 3.0, 3.0, 0.4, 100.0), Resource("B", 3.0, 1.0, 0.4, 15.0))
    assert (s.robots.count, s.robots.start_delay_s) == (3, 2.0)
    assert s.pheromone == PheromoneConfig()
    p = s.pheromone
    assert (p.evaporation, p.diffusion, p.update_period_s, p.integer) == (0.002, 0.01, 15.0, True)
    assert (p.blob_size, p.blob_sigma_cells, p.blob_normalization) == (11, 1.2, "peak")
    assert p.broadcast_period_s == 1.0
    assert (s.sensor.sectors, s.sensor.angle_deg, s.sensor.radius_m) == (5, 180.0, 0.5)
    lidar = s.lidar
    assert (lidar.beams, lidar.range_min, lidar.range_max) == (360, 0.12, 3.5)
    assert (lidar.noise_sigma, lidar.rate_hz) == (0.01, 5.0)
    assert s.source == str(minimal)
    assert s.base_dir == str(minimal.parent.resolve())


def test_explicit_sections_are_read(tmp_path):
    d = copy.deepcopy(MINIMAL)
    d["description"] = "two patches"
    d["robots"] = {"count": 8, "start_delay_s": 0}
    d["pheromone"] = {"evaporation": 0, "integer": False, "blob_normalization": "sum"}
    d["sensor"] = {"sectors": 7, "angle_deg": 360}
    d["lidar"] = {"beams": 180, "range_max": 6}
    s = load_scenario(write(tmp_path, d))
    assert s.description == "two patches"
    assert (s.robots.count, s.robots.start_delay_s) == (8, 0.0)
    assert (s.pheromone.evaporation, s.pheromone.integer) == (0.0, False)
    assert s.pheromone.blob_normalization == "sum" and s.pheromone.diffusion == 0.01
    assert (s.sensor.sectors, s.sensor.angle_deg, s.sensor.radius_m) == (7, 360.0, 0.5)
    assert (s.lidar.beams, s.lidar.range_max) == (180, 6.0)


def test_ros_map_yaml_is_resolved_relative_to_the_scenario_file(tmp_path, monkeypatch):
    yaml = write_ros_map(tmp_path / "arena" / "maps")
    d = copy.deepcopy(MINIMAL)
    d["map"] = {"yaml": "maps/room.yaml", "resolution": 0.1}
    path = write(tmp_path / "arena", d)
    monkeypatch.chdir(tmp_path)  # the working directory must not matter
    s = load_scenario(Path("arena") / "scenario.toml")
    assert s.map.yaml == str(yaml) and s.map.walls == ()
    assert s.map.resolution == 0.1
    assert s.base_dir == str(path.parent)


def test_dataclasses_are_frozen(minimal):
    s = load_scenario(minimal)
    for obj, attr in [(s, "name"), (s.map, "walls"), (s.pheromone, "evaporation"),
                      (s.resources[0], "quality"), (s.home, "x")]:
        with pytest.raises(dataclasses.FrozenInstanceError):
            setattr(obj, attr, 1)
    assert isinstance(s.resources, tuple) and isinstance(s.map.walls, tuple)
    hash(s)  # frozen all the way down, so usable as a key


# the thesis's three scenarios (chapter 3): duration, and the resources by name and quality
THESIS_SCENARIOS = {
    "one": (1800.0, {"R": 100.0}),
    "two": (2400.0, {"B": 100.0}),
    "three": (3000.0, {"B": 100.0, "A": 15.0}),
}


def test_builtin_scenarios_load():
    names = scenarios.names()
    assert names == sorted(names)
    assert set(THESIS_SCENARIOS) <= set(names), names
    for name in names:
        assert scenarios.path(name).is_file()
        s = load_scenario(name)
        assert isinstance(s, Scenario)
        assert from_dict(json.loads(json.dumps(to_dict(s)))) == s
    for name, (duration, resources) in THESIS_SCENARIOS.items():
        s = load_scenario(name)
        assert s.name == name and s.duration_s == duration
        assert {r.name: r.quality for r in s.resources} == resources
        assert s.robots.count == 3  # the thesis's swarm of three Burgers
    # scenario three is two's arena with a second, poorer resource A
    two, three = load_scenario("two"), load_scenario("three")
    assert two.map.walls == three.map.walls
    assert [(r.x, r.y) for r in two.resources] == [(r.x, r.y) for r in three.resources
                                                   if r.name == "B"]
    with pytest.raises(InputError, match="unknown scenario"):
        scenarios.path("four")


# ---------------------------------------------------------------- invalid files


def _drop(*keys):
    def mutate(d):
        node = d
        for k in keys[:-1]:
            node = node[k]
        del node[keys[-1]]
    return mutate


def _put(*keys_and_value):
    *keys, value = keys_and_value

    def mutate(d):
        node = d
        for k in keys[:-1]:
            node = node.setdefault(k, {}) if isinstance(node, dict) else node[k]
        node[keys[-1]] = value
    return mutate


BROKEN = [
    # (id, mutation, field, fragment of the message)
    ("no name", _drop("name"), "name", "missing required key"),
    ("empty name", _put("name", ""), "name", "empty"),
    ("no duration", _drop("duration_s"), "duration_s", "missing"),
    ("zero duration", _put("duration_s", 0), "duration_s", "> 0"),
    ("nan duration", _put("duration_s", math.nan), "duration_s", "finite"),
    ("inf duration", _put("duration_s", math.inf), "duration_s", "finite"),
    ("string duration", _put("duration_s", "long"), "duration_s",
     'expected a number, got a string ("long")'),
    ("bool duration", _put("duration_s", True), "duration_s", "got a boolean"),
    ("description type", _put("description", 5), "description", "expected a string"),
    ("no map", _drop("map"), "map", "missing required table [map]"),
    ("map not table", _put("map", 3), "map", "expected a table"),
    ("no home", _drop("home"), "home", "[home]"),
    ("home radius 0", _put("home", "radius", 0), "home.radius", "> 0"),
    ("home radius <0", _put("home", "radius", -1), "home.radius", "> 0"),
    ("home no x", _drop("home", "x"), "home.x", "missing"),
    ("no resources", _drop("resources"), "resources", "[[resources]]"),
    ("empty resources", _put("resources", []), "resources", "at least one"),
    ("quality > 100", _put("resources", 0, "quality", 101), "resources.0.quality", "<= 100"),
    ("quality < 0", _put("resources", 1, "quality", -1), "resources.1.quality", ">= 0"),
    ("resource radius", _put("resources", 1, "radius", 0), "resources.1.radius", "> 0"),
    ("resource no name", _drop("resources", 1, "name"), "resources.1.name", "missing"),
    ("duplicate name", _put("resources", 1, "name", "A"), "resources.1.name", "duplicate"),
    ("resource unknown key", _put("resources", 0, "qualty", 5), "resources.0.qualty",
     'did you mean "quality"'),
    ("count 0", _put("robots", "count", 0), "robots.count", ">= 1"),
    ("count float", _put("robots", "count", 2.5), "robots.count", "expected an integer"),
    ("count bool", _put("robots", "count", True), "robots.count", "got a boolean (true)"),
    ("start delay", _put("robots", "start_delay_s", -1), "robots.start_delay_s", ">= 0"),
    ("resolution", _put("map", "resolution", 0), "map.resolution", "> 0"),
    ("wall thickness", _put("map", "wall_thickness", -0.1), "map.wall_thickness", "> 0"),
    ("wall of 3", _put("map", "walls", [[0, 0, 1, 0], [0, 0, 1]]), "map.walls.1",
     "expected an array of 4 numbers, got 3"),
    ("wall of 5", _put("map", "walls", [[0, 0, 1, 0, 2]]), "map.walls.0", "4 numbers"),
    ("wall not list", _put("map", "walls", "abc"), "map.walls", "expected an array"),
    ("wall coord str", _put("map", "walls", [[0, 0, "a", 0]]), "map.walls.0.2", "a number"),
    ("map both", _put("map", "yaml", "room.yaml"), "map", "not both"),
    ("map neither", _put("map", {"resolution": 0.05}), "map", "yaml"),
    ("map yaml missing", _put("map", {"yaml": "maps/nope.yaml"}), "map.yaml", "no such file"),
    ("evaporation", _put("pheromone", "evaporation", -0.1), "pheromone.evaporation", ">= 0"),
    ("evaporation*dt", _put("pheromone", "evaporation", 2), "pheromone.evaporation", "negative"),
    ("diffusion", _put("pheromone", "diffusion", -1), "pheromone.diffusion", ">= 0"),
    ("unstable", _put("pheromone", "diffusion", 0.3), "pheromone.diffusion", "unstable"),
    ("update period", _put("pheromone", "update_period_s", 0), "pheromone.update_period_s", "> 0"),
    ("broadcast", _put("pheromone", "broadcast_period_s", -1), "pheromone.broadcast_period_s",
     "> 0"),
    ("blob even", _put("pheromone", "blob_size", 10), "pheromone.blob_size", "odd"),
    ("blob zero", _put("pheromone", "blob_size", 0), "pheromone.blob_size", ">= 1"),
    ("sigma", _put("pheromone", "blob_sigma_cells", 0), "pheromone.blob_sigma_cells", "> 0"),
    ("normalization", _put("pheromone", "blob_normalization", "peek"),
     "pheromone.blob_normalization", 'did you mean "peak"'),
    ("integer not bool", _put("pheromone", "integer", 1), "pheromone.integer",
     "expected true or false"),
    ("typo", _put("pheromone", "evaporaton", 0.1), "pheromone.evaporaton",
     'did you mean "evaporation"'),
    ("sectors", _put("sensor", "sectors", 0), "sensor.sectors", ">= 1"),
    ("angle 0", _put("sensor", "angle_deg", 0), "sensor.angle_deg", "> 0"),
    ("angle 361", _put("sensor", "angle_deg", 361), "sensor.angle_deg", "<= 360"),
    ("sensor radius", _put("sensor", "radius_m", 0), "sensor.radius_m", "> 0"),
    ("range_min 0", _put("lidar", "range_min", 0), "lidar.range_min", "> 0"),
    ("range_min > max", _put("lidar", "range_min", 4), "lidar.range_max", "range_min"),
    ("beams", _put("lidar", "beams", 0), "lidar.beams", ">= 1"),
    ("noise", _put("lidar", "noise_sigma", -0.01), "lidar.noise_sigma", ">= 0"),
    ("rate", _put("lidar", "rate_hz", 0), "lidar.rate_hz", "> 0"),
    ("unknown top key", _put("durration_s", 5), "durration_s", 'did you mean "duration_s"'),
    ("unknown table", _put("pheromon", {"evaporation": 0.1}), "pheromon",
     'did you mean "pheromone"'),
    ("unknown, no match", _put("zzz", 1), "zzz", "expected one of: name"),
    ("loader-only key", _put("base_dir", "/tmp"), "base_dir", "unknown key"),
]


@pytest.mark.parametrize(
    "mutate, field, fragment", [b[1:] for b in BROKEN], ids=[b[0] for b in BROKEN]
)
def test_broken_scenarios_name_file_and_field(tmp_path, mutate, field, fragment):
    d = copy.deepcopy(MINIMAL)
    mutate(d)
    path = write(tmp_path, d)
    with pytest.raises(InputError) as info:
        load_scenario(path)
    assert (info.value.source, info.value.field) == (str(path), field)
    assert fragment in info.value.message
    assert "\n" not in str(info.value)


def test_typo_line_reads_well(tmp_path):
    d = copy.deepcopy(MINIMAL)
    d["pheromone"] = {"evaporaton": 0.1}
    path = write(tmp_path, d)
    with pytest.raises(InputError) as info:
        load_scenario(path)
    assert str(info.value) == (
        f'{path}: pheromone.evaporaton: unknown key (did you mean "evaporation"?)'
    )


def test_toml_syntax_error_names_the_line(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text('name = "x"\nduration_s = \n')
    with pytest.raises(InputError) as info:
        load_scenario(path)
    assert info.value.source == str(path)
    assert info.value.field == "line 2, column 14"
    assert info.value.message.startswith("invalid TOML")


@pytest.mark.parametrize("kind", ["missing", "directory", "binary"])
def test_unreadable_files(tmp_path, kind):
    path = tmp_path / "s.toml"
    if kind == "directory":
        path.mkdir()
    elif kind == "binary":
        path.write_bytes(b"name = \"\xff\xfe\"\n")
    with pytest.raises(InputError) as info:
        load_scenario(path)
    assert (info.value.source, info.value.field) == (str(path), None)


def test_unknown_builtin_name(monkeypatch):
    monkeypatch.setattr(scenarios, "names", lambda: ["one", "three", "two"])
    with pytest.raises(InputError) as info:
        load_scenario("tow")
    assert (info.value.source, info.value.field) == (None, "scenario")
    assert 'did you mean "two"' in info.value.message
    with pytest.raises(InputError):
        scenarios.path("nine")


# ---------------------------------------------------------------- overrides


@pytest.mark.parametrize(
    "text, key, value",
    [
        ("duration_s=60", "duration_s", 60),
        ("pheromone.evaporation = 0.02", "pheromone.evaporation", 0.02),
        ("pheromone.integer=false", "pheromone.integer", False),
        ("name=my-arena", "name", "my-arena"),
        ('name="two words"', "name", "two words"),
        ("map.yaml=maps/room.yaml", "map.yaml", "maps/room.yaml"),
        ("map.walls=[[0,0,1,0]]", "map.walls", [[0, 0, 1, 0]]),
        ("home={x=1, y=2, radius=0.5}", "home", {"x": 1, "y": 2, "radius": 0.5}),
        ("description=a=b", "description", "a=b"),
        ("description=1\nx=2", "description", "1\nx=2"),
        ("description=", "description", ""),
    ],
)
def test_parse_override(text, key, value):
    assert parse_override(text) == (key, value)


@pytest.mark.parametrize("text", ["duration_s", "=5", "pheromone.=1", ".x=1"])
def test_parse_override_rejects_malformed(text):
    with pytest.raises(InputError) as info:
        parse_override(text)
    assert info.value.source == "--set"


def test_overrides_apply(minimal):
    s = load_scenario(
        minimal,
        [
            "duration_s=60",
            "name=other",
            "pheromone.evaporation=0.02",
            "sensor.sectors=7",  # a table the file does not have
            "resources.1.quality=15.5",
            "resources.A.radius=0.2",
            "map.walls=[[0,0,1,0]]",
            "map.walls.0.3=2",
        ],
    )
    assert (s.duration_s, s.name) == (60.0, "other")
    assert s.pheromone.evaporation == 0.02 and s.sensor.sectors == 7
    assert s.resources[1].quality == 15.5 and s.resources[0].radius == 0.2
    assert s.map.walls == ((0.0, 0.0, 1.0, 2.0),)


def test_apply_overrides_copies(minimal):
    raw = copy.deepcopy(MINIMAL)
    out = apply_overrides(raw, ["robots.count=9", "resources.0.quality=1"])
    assert raw == MINIMAL
    assert out["robots"] == {"count": 9} and out["resources"][0]["quality"] == 1


@pytest.mark.parametrize(
    "text, field, fragment",
    [
        ("pheromone.evaporaton=0.1", "pheromone.evaporaton", 'did you mean "evaporation"'),
        ("pheromon.evaporation=0.1", "pheromon", 'did you mean "pheromone"'),
        ("durtion_s=5", "durtion_s", 'did you mean "duration_s"'),
        ("source=x.toml", "source", "unknown key"),
        ("resources.5.quality=1", "resources.5", "has 2"),
        ("resources.C.quality=1", "resources.C", "no entry named"),
        ("resources.0.qualty=1", "resources.0.qualty", 'did you mean "quality"'),
        ("duration_s.x=1", "duration_s.x", "single value"),
        ("map.walls.0.9=1", "map.walls.0.9", "has 4"),
        # values are checked when the scenario loads, and still blamed on --set
        ("pheromone.evaporation=lots", "pheromone.evaporation", "expected a number"),
        ("robots.count=0", "robots.count", ">= 1"),
        ("resources.B.quality=101", "resources.1.quality", "<= 100"),
        ("pheromone.diffusion=0.5", "pheromone.diffusion", "unstable"),
        ("map.walls=[[0,0,1]]", "map.walls.0", "4 numbers"),
        # the navigation keys (move_base, DWA, costmap)
        ("navigation.inflation_radus=1", "navigation.inflation_radus",
         'did you mean "inflation_radius"'),
        ("navigation.inflation_radius=0.02", "navigation.inflation_radius",
         "greater than inscribed_radius"),
        ("navigation.raytrace_range=1", "navigation.raytrace_range", "at least obstacle_range"),
        ("navigation.vx_samples=1", "navigation.vx_samples", ">= 2"),
        ("navigation.max_vel_x=0.5", "navigation.max_vel_x", "<= 0.22"),
        ("navigation.occdist_scale=-1", "navigation.occdist_scale", ">= 0"),
        ("navigation.slow_distance_m=-1", "navigation.slow_distance_m", ">= 0"),
        ("behaviour.walk_wall_margin_m=-0.1", "behaviour.walk_wall_margin_m", ">= 0"),
        ("pheromone.merge=sum", "pheromone.merge", "accumulate"),
        ("behaviour.walk_blocked_end=stay", "behaviour.walk_blocked_end", "redraw"),
        ("behaviour.levy_max_step_m=0.05", "behaviour.levy_max_step_m", "greater than"),
        ("localization.map_seed=-1", "localization.map_seed", ">= 0"),
        ("localization.particles=500", "localization.particles",
         'did you mean "min_particles"'),
        ("localization.min_particles=4000", "localization.min_particles",
         "exceeds max_particles = 3000"),
        ("localization.kld_err=0", "localization.kld_err", "> 0"),
        ("localization.odometry_source=gps", "localization.odometry_source", "world"),
    ],
)
def test_bad_overrides_blame_set(minimal, text, field, fragment):
    with pytest.raises(InputError) as info:
        load_scenario(minimal, [text])
    assert (info.value.source, info.value.field) == ("--set", field)
    assert fragment in info.value.message


def test_file_errors_still_blame_the_file(tmp_path):
    d = copy.deepcopy(MINIMAL)
    d["lidar"] = {"beams": 0}
    path = write(tmp_path, d)
    with pytest.raises(InputError) as info:
        load_scenario(path, ["robots.count=4"])
    assert (info.value.source, info.value.field) == (str(path), "lidar.beams")


# ---------------------------------------------------------------- to_dict / from_dict


@pytest.mark.parametrize("with_yaml", [False, True])
def test_round_trip_through_json(tmp_path, with_yaml):
    d = copy.deepcopy(MINIMAL)
    if with_yaml:
        write_ros_map(tmp_path / "maps")
        d["map"] = {"yaml": "maps/room.yaml"}
    s = load_scenario(write(tmp_path, d), ["pheromone.integer=false"])
    plain = to_dict(s)
    text = json.dumps(plain)  # config.json
    assert from_dict(plain) == s
    assert from_dict(json.loads(text)) == s
    assert plain["resources"][1] == {"name": "B", "x": 3.0, "y": 1.0, "radius": 0.4,
                                     "quality": 15.0}
    assert plain["source"] == s.source and plain["map"]["yaml"] == s.map.yaml


def test_from_dict_validates_and_names_its_source():
    with pytest.raises(InputError) as info:
        from_dict({**MINIMAL, "duration_s": -1}, "run/config.json")
    assert (info.value.source, info.value.field) == ("run/config.json", "duration_s")
    with pytest.raises(InputError) as info:
        from_dict({**MINIMAL, "map": MapConfig()})
    assert info.value.field == "map"


# ---------------------------------------------------------------- property tests

ANY_VALUE = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=8),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=8), inner,
                                                                 max_size=3),
    max_leaves=8,
)


def _paths(node, prefix=()):
    """Every (container path, key) in the nested dict/list."""
    items = node.items() if isinstance(node, dict) else enumerate(node)
    for key, value in items:
        yield prefix, key
        if isinstance(value, (dict, list)):
            yield from _paths(value, prefix + (key,))


def _at(node, path):
    for key in path:
        node = node[key]
    return node


FULL = {
    **MINIMAL,
    "description": "all sections",
    "robots": {"count": 3, "start_delay_s": 2.0},
    "pheromone": {"evaporation": 0.01, "blob_normalization": "sum", "integer": False},
    "sensor": {"sectors": 5, "angle_deg": 180.0},
    "lidar": {"beams": 90, "range_min": 0.2},
}


@st.composite
def mutated(draw):
    d = copy.deepcopy(FULL)
    for _ in range(draw(st.integers(1, 3))):
        kind = draw(st.sampled_from(["drop", "insert", "replace"]))
        candidates = list(_paths(d))
        if kind == "insert":
            tables = [()] + [p + (k,) for p, k in candidates if isinstance(_at(d, p + (k,)), dict)]
            _at(d, draw(st.sampled_from(tables)))[draw(st.text(max_size=12))] = draw(ANY_VALUE)
            continue
        if not candidates:
            break
        path, key = draw(st.sampled_from(candidates))
        container = _at(d, path)
        if kind == "drop":
            del container[key]
        else:
            container[key] = draw(ANY_VALUE)
    return d


@settings(max_examples=300, deadline=None)
@given(mutated())
def test_mutated_scenarios_load_or_raise_input_error(d):
    try:
        s = from_dict(d, "mutated.toml")
    except InputError as error:
        assert error.source == "mutated.toml"
    else:
        assert from_dict(to_dict(s)) == s


@settings(
    max_examples=200, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    st.lists(
        st.builds(
            "{}={}".format,
            st.sampled_from(["duration_s", "pheromone.diffusion", "resources.1.quality",
                             "map.walls", "map.walls.0", "resources.B", "robots", "lidar.x",
                             "resources.-1.name", "sensor.sectors.0"]) | st.text(max_size=12),
            st.text(max_size=12) | st.sampled_from(["1", "-1", "0.2", "true", "[1,2]", "{}"]),
        ),
        max_size=3,
    )
)
def test_random_overrides_load_or_raise_input_error(minimal, overrides):
    try:
        load_scenario(minimal, overrides)
    except InputError:
        pass


def test_the_readme_scenario_reference_shows_the_defaults():
    """The README's annotated scenario lists every default as the loader has it."""
    import dataclasses
    import re
    import tomllib
    from pathlib import Path

    from taiphero.core import scenario as S

    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    block = re.search(r"## Scenarios.*?```toml\n(.*?)```", readme, re.S).group(1)
    shown = tomllib.loads(block)
    types = {f.name: f.type for f in dataclasses.fields(S.Scenario)}
    checked = 0
    for section, values in shown.items():
        if not isinstance(values, dict) or section == "home":  # home has no defaults
            continue
        cls = getattr(S, types[section]) if isinstance(types[section], str) else types[section]
        defaults = {f.name: f.default for f in dataclasses.fields(cls)
                    if f.default not in (dataclasses.MISSING, None)}  # None: an example
        for key, value in values.items():
            if key in defaults:
                assert value == defaults[key], f"README [{section}] {key} = {value!r}, " \
                                               f"the default is {defaults[key]!r}"
                checked += 1
    assert checked > 40
