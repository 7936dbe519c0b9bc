"""Broken input files, as a user might write them, are refused through the command line
with exit code 2 and exactly one line that names the file (property-based)."""

import contextlib
import io

import cv2
import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from taiphero.app.cli import main

from .test_sim import SMALL

MAP_YAML = {"image": "room.pgm", "resolution": "0.05", "origin": "[0.0, 0.0, 0.0]",
            "negate": "0", "occupied_thresh": "0.65", "free_thresh": "0.25"}
SCENARIO_ON_MAP = """name = "onmap"
duration_s = 10
[map]
yaml = "room.yaml"
[home]
x = 0.5
y = 0.5
radius = 0.2
[[resources]]
name = "R"
x = 1.5
y = 1.0
radius = 0.3
quality = 50
"""

settings.register_profile("inputs", max_examples=40, deadline=None,
                          suppress_health_check=[HealthCheck.function_scoped_fixture])


def check(path) -> tuple[int, list[str]]:
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = main(["check", str(path)])
    return code, err.getvalue().strip().splitlines()


def refused(path, name: str) -> None:
    code, lines = check(path)
    assert code == 2, lines
    assert len(lines) == 1 and lines[0].startswith("taiphero: error: "), lines
    assert name in lines[0], lines


def room_pgm(path):
    img = np.full((50, 50), 254, np.uint8)  # a 2.5 m room with a one-cell wall
    img[0, :] = img[-1, :] = img[:, 0] = img[:, -1] = 0
    cv2.imwrite(str(path), img)


def write_map(folder, yaml_fields: dict, pgm_bytes: bytes | None = None):
    if pgm_bytes is None:
        room_pgm(folder / "room.pgm")
    else:
        (folder / "room.pgm").write_bytes(pgm_bytes)
    (folder / "room.yaml").write_text("".join(f"{k}: {v}\n" for k, v in yaml_fields.items()))
    (folder / "s.toml").write_text(SCENARIO_ON_MAP)
    return folder / "s.toml"


def test_the_valid_files_pass(tmp_path):
    (tmp_path / "small.toml").write_text(SMALL)
    assert check(tmp_path / "small.toml")[0] == 0
    assert check(write_map(tmp_path, MAP_YAML))[0] == 0


# --- scenario files: text edits that break them ------------------------------------

EDITS = [
    ("truncate", lambda t, k: t[: max(1, k % len(t))] + "\n[[resources"),
    ("garbage", lambda t, k: t + f"\n{'=' * (1 + k % 3)} oops\n"),
    ("unknown key", lambda t, k: t.replace("[home]", f"[home]\nsize{k % 7} = 1")),
    ("wrong type", lambda t, k: t.replace("duration_s = 150", 'duration_s = "long"')),
    ("negative", lambda t, k: t.replace("radius = 0.3", f"radius = -{1 + k % 5}")),
    ("home in a wall", lambda t, k: t.replace("x = 0.5\ny = 0.5", "x = 0.0\ny = 0.0")),
    ("resource outside", lambda t, k: t.replace("x = 2.3", f"x = {10 + k % 50}")),
    ("no resources", lambda t, k: t[: t.index("[[resources]]")]),
    ("unstable diffusion", lambda t, k: t + f"[pheromone]\ndiffusion = {0.3 + (k % 5) / 10}\n"
                                           "update_period_s = 1\n"),
    ("too many robots", lambda t, k: t + f"[robots]\ncount = {5000 + k}\n"),
    ("duplicate table", lambda t, k: t + "[home]\nx = 1\n"),
]


@settings(settings.get_profile("inputs"))
@given(st.sampled_from(EDITS), st.integers(0, 10_000))
def test_broken_scenario_files_are_refused_in_one_line(tmp_path, edit, k):
    name, change = edit
    path = tmp_path / "broken.toml"
    path.write_text(change(SMALL, k))
    refused(path, str(path))


# --- map files: YAML fields and images that break them ------------------------------

FIELD_BREAKS = [
    ("resolution", ["0", "-0.05", "abc", "[1]", ""]),
    ("origin", ["[0, 0]", "[a, b, c]", "5", "[0, 0, 0, 0]"]),
    ("negate", ["2", "0.5", "maybe"]),
    ("occupied_thresh", ["0.1", "1.5", "-1", "high"]),
    ("free_thresh", ["0.9", "-0.2", "low"]),
    ("image", ["missing.pgm", "room.yaml", "", "[1, 2]"]),
    ("mode", ["fancy", "3"]),
]


@settings(settings.get_profile("inputs"))
@given(st.sampled_from(FIELD_BREAKS), st.integers(0, 100), st.booleans())
def test_broken_map_yaml_is_refused_in_one_line(tmp_path, breaks, k, drop):
    field, values = breaks
    fields = dict(MAP_YAML)
    if drop and field != "mode":
        del fields[field]  # a required key left out
    else:
        fields[field] = values[k % len(values)]
    scenario = write_map(tmp_path, fields)
    refused(scenario, str(tmp_path / "room.yaml"))


@settings(settings.get_profile("inputs"))
@given(st.sampled_from(["header", "truncated", "empty", "text"]), st.integers(1, 2000))
def test_broken_map_images_are_refused_in_one_line(tmp_path, kind, k):
    room_pgm(tmp_path / "good.pgm")
    good = (tmp_path / "good.pgm").read_bytes()
    data = {"header": b"P9\n50 50\n255\n" + good[-2500:],
            "truncated": good[: max(12, len(good) - k)],
            "empty": b"",
            "text": b"not an image at all " * (k % 5 + 1)}[kind]
    scenario = write_map(tmp_path, MAP_YAML, data)
    refused(scenario, str(tmp_path / "room.yaml"))


def test_a_garbled_map_yaml_is_one_line(tmp_path):
    scenario = write_map(tmp_path, MAP_YAML)
    (tmp_path / "room.yaml").write_text("image: room.pgm\nresolution: [0.05\n")
    refused(scenario, str(tmp_path / "room.yaml"))
