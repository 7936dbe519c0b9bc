"""Grid frame, ROS map_server maps and wall rasterization."""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np
import pytest
from scipy import ndimage

from taiphero.core.errors import InputError
from taiphero.core.grid import GridFrame
from taiphero.core.maps import (
    OccupancyMap,
    load_ros_map,
    mark_outside_unknown,
    rasterize_walls,
    save_ros_map,
)

# nav2_map_server's test map, listed from the bottom row (y smallest) upwards,
# as in ../shared/maps/README.md; row 0 of our arrays is the bottom row.
CONFORMANCE = np.array(
    [
        [0, 0, 0, 0, 0, 0, 0, 0, 0, 0],
        [100, 100, 100, 100, 0, 0, 100, 100, 100, 0],
        [100, 100, 100, 100, 0, 0, 100, 100, 100, 0],
        [100, 0, 0, 0, 0, 0, 0, 0, 0, 0],
        [100, 0, 0, 0, 0, 0, 0, 0, 0, 0],
        [100, 0, 0, 0, 0, 0, 100, 100, 0, 0],
        [100, 0, 0, 0, 0, 0, 100, 100, 0, 0],
        [100, 0, 0, 0, 0, 0, 100, 100, 0, 0],
        [100, 0, 0, 0, 0, 0, 100, 100, 0, 0],
        [100, 0, 0, 0, 0, 0, 0, 0, 0, 0],
    ],
    dtype=np.int8,
)

VALID_META = {
    "resolution": "0.1",
    "origin": "[2.0, 3.0, 1.0]",
    "negate": "0",
    "occupied_thresh": "0.65",
    "free_thresh": "0.196",
}


def need(folder: Path, name: str) -> Path:
    path = folder / name
    if not path.exists():
        pytest.skip(f"{path} not found in the shared maps folder")
    return path


def write_yaml(path: Path, image: str, **overrides) -> Path:
    """A map YAML with VALID_META, `overrides` (None drops a key) and the image line."""
    meta = {"image": image, **VALID_META, **overrides}
    path.write_text("".join(f"{k}: {v}\n" for k, v in meta.items() if v is not None))
    return path


def write_pgm(path: Path, pixels_top_first: np.ndarray) -> Path:
    h, w = pixels_top_first.shape
    path.write_bytes(f"P5\n{w} {h}\n255\n".encode() + pixels_top_first.astype(np.uint8).tobytes())
    return path


def tiny_map(tmp_path: Path, pixels, name="m", **overrides) -> Path:
    """YAML + image for `pixels` (image rows, top first); PNG if it has channels."""
    pixels = np.asarray(pixels, dtype=np.uint8)
    if pixels.ndim == 2:
        image = write_pgm(tmp_path / f"{name}.pgm", pixels)
    else:
        image = tmp_path / f"{name}.png"
        assert cv2.imwrite(str(image), pixels)
    return write_yaml(tmp_path / f"{name}.yaml", image.name, **overrides)


# --- conformance (nav2_map_server test data) --------------------------------


def test_conformance_yaml_loads_expected_grid(shared_maps_dir):
    m = load_ros_map(need(shared_maps_dir, "conformance/testmap.yaml"))
    assert m.data.dtype == np.int8
    np.testing.assert_array_equal(m.data, CONFORMANCE)
    assert m.frame.resolution == 0.1
    assert m.frame.origin == (2.0, 3.0, 1.0)
    assert (m.frame.width, m.frame.height) == (10, 10)


@pytest.mark.parametrize("ext", ["pgm", "png", "bmp"])
def test_conformance_every_image_format(shared_maps_dir, tmp_path, ext):
    image = need(shared_maps_dir, f"conformance/testmap.{ext}")
    yaml_path = write_yaml(tmp_path / "testmap.yaml", str(image.resolve()), mode="trinary")
    m = load_ros_map(yaml_path)
    np.testing.assert_array_equal(m.data, CONFORMANCE)
    assert m.frame.resolution == 0.1
    assert m.frame.origin == (2.0, 3.0, 1.0)


def test_conformance_invalid_image_refused(shared_maps_dir):
    with pytest.raises(InputError) as e:
        load_ros_map(need(shared_maps_dir, "conformance/invalid_image.yaml"))
    assert e.value.field == "image"
    assert "invalid.png" in e.value.message


@pytest.mark.parametrize("mode", ["trinary", "raw"])
def test_conformance_round_trip(shared_maps_dir, tmp_path, mode):
    m = load_ros_map(need(shared_maps_dir, "conformance/testmap.yaml"))
    back = load_ros_map(save_ros_map(m, tmp_path / "saved.yaml", mode=mode))
    np.testing.assert_array_equal(back.data, CONFORMANCE)
    assert back.frame == m.frame


def test_world_coordinates_of_rotated_conformance_map(shared_maps_dir):
    # origin yaw 1.0 rad: every cell centre, mapped to the world and back, finds its cell
    m = load_ros_map(need(shared_maps_dir, "conformance/testmap.yaml"))
    iy, ix = np.mgrid[0:10, 0:10]
    x, y = m.frame.cell_center(ix, iy)
    np.testing.assert_array_equal(m.value_at(x, y), m.data)
    # cell (0, 0) is occupied (bottom-left of the listing); its centre is 0.05 m
    # along the rotated grid axes from the origin (2.0, 3.0)
    c, s = math.cos(1.0), math.sin(1.0)
    x0, y0 = 2.0 + 0.05 * (c - s), 3.0 + 0.05 * (s + c)
    assert m.value_at(x0, y0) == 0  # row 0 of the listing is all free
    assert m.value_at(x0 - 0.1 * s, y0 + 0.1 * c) == 100  # one cell up: row 1, col 0


# --- the real maps ----------------------------------------------------------

REAL_MAPS = {
    # name: (width, height, resolution, origin)
    "turtlebot3_world": (384, 384, 0.05, (-10.0, -10.0, 0.0)),
    "depot": (604, 307, 0.05, (0.0, 0.0, 0.0)),
    "warehouse": (1006, 1674, 0.03, (-15.1, -25.0, 0.0)),
}

# World points read off the images (rendered and inspected cell by cell).
KNOWN_POINTS = {
    "turtlebot3_world": {
        # open floor between the 3 x 3 pillars (pillars at about (+-1.1, +-1.1), (0, 0))
        "free": [(0.55, 0.0), (-0.55, 0.55), (0.55, -0.55), (0.0, 1.65), (-1.65, 0.0)],
        # ring of the centre pillar (top, bottom, left) and the hexagon's top wall
        "occupied": [(0.03, 0.13), (0.03, -0.12), (-0.12, 0.03), (0.03, 2.56)],
        # outside the arena, and the unseen inside of the centre pillar
        "unknown": [(-8.0, -8.0), (5.0, 5.0), (0.03, 0.03)],
    },
    "depot": {
        # open floor; (18.3, 3.1) is inside a shelf, grey (205) in the image, which
        # is free here because this YAML's free_thresh is 0.25 (occ 0.196 < 0.25)
        "free": [(5.0, 7.5), (25.0, 9.0), (10.0, 2.0), (3.0, 13.0), (18.3, 3.1)],
        # shelf outline (left, bottom, top), an H-shaped pillar, the west wall
        "occupied": [(17.725, 3.025), (18.275, 2.525), (18.275, 3.775), (7.625, 3.875),
                     (0.1, 7.5)],
        "unknown": [],
    },
    "warehouse": {
        "free": [(-5.5, -12.0), (2.0, -12.0), (0.0, 2.0), (10.0, 0.0), (-12.0, 0.0)],
        # an I-beam pillar's flange and web, a long shelf's outline, the west wall
        "occupied": [(-7.465, -0.205), (-7.555, 0.065), (-2.935, -12.895), (-14.935, -15.0)],
        # inside the pillar, inside the shelf (205 with free_thresh 0.1), beyond the west wall
        "unknown": [(-7.435, 0.065), (-2.0, -12.9), (-15.05, -15.0)],
    },
}


@pytest.mark.parametrize("name", sorted(REAL_MAPS))
def test_real_map_loads(shared_maps_dir, name):
    width, height, res, origin = REAL_MAPS[name]
    m = load_ros_map(need(shared_maps_dir, f"{name}.yaml"))
    assert (m.frame.width, m.frame.height) == (width, height)
    assert m.data.shape == (height, width)
    assert m.frame.resolution == res
    assert m.frame.origin == origin
    pts = KNOWN_POINTS[name]
    for label, expected in (("free", 0), ("occupied", 100), ("unknown", -1)):
        if not pts[label]:
            continue
        x, y = np.array(pts[label]).T
        np.testing.assert_array_equal(m.value_at(x, y), expected, err_msg=f"{name} {label}")
    fx, fy = np.array(pts["free"]).T
    assert m.is_free_at(fx, fy).all()
    ox, oy = np.array(pts["occupied"]).T
    assert not m.is_free_at(ox, oy).any()


@pytest.mark.parametrize("name", sorted(REAL_MAPS))
def test_real_map_round_trip(shared_maps_dir, tmp_path, name):
    m = load_ros_map(need(shared_maps_dir, f"{name}.yaml"))
    back = load_ros_map(save_ros_map(m, tmp_path / f"{name}.yaml"))
    np.testing.assert_array_equal(back.data, m.data)
    assert back.frame == m.frame


# --- GridFrame --------------------------------------------------------------


def test_grid_frame_round_trip_and_shapes():
    rng = np.random.default_rng(1)
    for yaw in (0.0, 0.7, -2.5):
        f = GridFrame(40, 30, 0.05, (-1.0, 2.0, yaw))
        ix = rng.integers(-5, 45, size=100)
        iy = rng.integers(-5, 35, size=100)
        x, y = f.cell_center(ix, iy)
        cx, cy = f.world_to_cell(x, y)
        np.testing.assert_allclose(cx, ix + 0.5, atol=1e-9)
        np.testing.assert_allclose(cy, iy + 0.5, atol=1e-9)
        jx, jy = f.cell_of(x, y)
        np.testing.assert_array_equal(jx, ix)
        np.testing.assert_array_equal(jy, iy)
        on_grid = (ix >= 0) & (ix < 40) & (iy >= 0) & (iy < 30)
        np.testing.assert_array_equal(f.inside(ix, iy), on_grid)
    f = GridFrame(40, 30, 0.05, (-1.0, 2.0, 0.0))
    assert f.shape == (30, 40)
    assert f.size_m == pytest.approx((2.0, 1.5))
    assert f.bounds() == pytest.approx((-1.0, 2.0, 1.0, 3.5))
    ix, iy = f.cell_of(-0.99, 2.01)  # scalars in, numpy integer scalars out
    assert (ix, iy) == (0, 0) and isinstance(ix, np.integer)
    assert f.inside(ix, iy) and not f.inside(40, 0) and not f.inside(0, -1)


def test_grid_frame_yaw_rotates_world_into_grid():
    # yaw = 90 deg: the grid's +x axis points along world +y, its +y along world -x
    f = GridFrame(10, 10, 0.1, (1.0, 2.0, math.pi / 2))
    assert f.world_to_cell(1.0, 2.25) == pytest.approx((2.5, 0.0))
    assert f.world_to_cell(0.75, 2.0) == pytest.approx((0.0, 2.5))
    assert f.cell_center(0, 0) == pytest.approx((0.95, 2.05))
    assert f.heading_to_grid(math.pi / 2 + 0.3) == pytest.approx(0.3)
    assert f.heading_to_world(0.3) == pytest.approx(math.pi / 2 + 0.3)
    assert f.bounds() == pytest.approx((0.0, 2.0, 1.0, 3.0))


def test_image_top_left_pixel_is_last_row(tmp_path):
    # a 3 x 2 image, black only in the top-left pixel: the map's top-left cell
    pixels = np.full((2, 3), 254, dtype=np.uint8)
    pixels[0, 0] = 0
    m = load_ros_map(tiny_map(tmp_path, pixels, resolution="0.5", origin="[1.0, 2.0, 0.0]"))
    h, w = m.data.shape
    assert (h, w) == (2, 3)
    expected = np.zeros((2, 3), dtype=np.int8)
    expected[h - 1, 0] = 100
    np.testing.assert_array_equal(m.data, expected)
    assert m.value_at(1.25, 2.75) == 100  # centre of cell (0, 1): top-left in the world
    assert m.value_at(1.25, 2.25) == 0
    assert m.frame.cell_center(0, h - 1) == pytest.approx((1.25, 2.75))


# --- nav2 pixel rules -------------------------------------------------------


def test_colour_images_use_the_mean_of_the_channels(tmp_path):
    px = np.array([[[255, 0, 0], [255, 255, 0], [255, 255, 255]]], dtype=np.uint8)
    m = load_ros_map(tiny_map(tmp_path, px))
    # means 85, 170, 255 -> occ 0.667 (> 0.65), 0.333 (between), 0
    np.testing.assert_array_equal(m.data, [[100, -1, 0]])


def test_trinary_averages_alpha_in(tmp_path):
    # BGRA: white opaque, white transparent, black opaque, black transparent
    px = np.array([[[255, 255, 255, 255], [255, 255, 255, 0],
                    [0, 0, 0, 255], [0, 0, 0, 0]]], dtype=np.uint8)
    m = load_ros_map(tiny_map(tmp_path, px))
    # transparent white: shade (3*255 + 0) / 4 / 255 = 0.75, occ 0.25 -> unknown
    np.testing.assert_array_equal(m.data, [[0, -1, 100, 100]])


def test_scale_mode(tmp_path):
    px = np.array([[[255, 255, 255, 255], [255, 255, 255, 254], [0, 0, 0, 255],
                    [128, 128, 128, 255], [205, 205, 205, 255]]], dtype=np.uint8)
    m = load_ros_map(tiny_map(tmp_path, px, mode="scale"))
    # any transparency -> unknown; 128: occ 127/255 = 0.498 -> rint(66.5..) = 67;
    # 205: occ 0.19608, just above free_thresh 0.196 -> rint(0.017) = 0
    np.testing.assert_array_equal(m.data, [[0, -1, 100, 67, 0]])


def test_raw_mode(tmp_path):
    px = np.array([[0, 37, 100, 101, 255]], dtype=np.uint8)
    m = load_ros_map(tiny_map(tmp_path, px, mode="raw", negate="1"))  # negate ignored
    np.testing.assert_array_equal(m.data, [[0, 37, 100, -1, -1]])
    bgra = np.array([[[37, 37, 37, 0]]], dtype=np.uint8)  # alpha ignored
    assert load_ros_map(tiny_map(tmp_path, bgra, name="a", mode="raw")).data[0, 0] == 37


def test_negate_and_mode_case(tmp_path):
    px = np.array([[0, 254]], dtype=np.uint8)
    m = load_ros_map(tiny_map(tmp_path, px, negate="true", mode="Trinary"))
    np.testing.assert_array_equal(m.data, [[0, 100]])


def test_save_writes_plain_pgm_and_relative_yaml(tmp_path):
    data = np.array([[0, 100, -1], [100, -1, 0]], dtype=np.int8)
    m = OccupancyMap(data, GridFrame(3, 2, 0.05, (0.1, -0.2, 0.3)))
    path = save_ros_map(m, tmp_path / "out.yaml")
    raw = (tmp_path / "out.pgm").read_bytes()
    header = b"P5\n3 2\n255\n"
    assert raw[: len(header)] == header
    # image rows top first: the map's row 1 comes first; 0 / 254 / 205 as map_saver
    assert list(raw[len(header):]) == [0, 205, 254, 254, 0, 205]
    text = path.read_text()
    assert "image: out.pgm" in text and "negate: 0" in text
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.pgm", "out.yaml"]
    back = load_ros_map(path)
    np.testing.assert_array_equal(back.data, data)
    assert back.frame == m.frame


def test_raw_save_round_trips_every_value(tmp_path):
    rng = np.random.default_rng(3)
    data = rng.integers(-1, 101, size=(17, 23)).astype(np.int8)
    m = OccupancyMap(data, GridFrame(23, 17, 0.025, (-3.3, 1.7, -0.4)))
    back = load_ros_map(save_ros_map(m, tmp_path / "raw.yaml", mode="raw"))
    np.testing.assert_array_equal(back.data, data)
    assert back.frame == m.frame
    trinary = load_ros_map(save_ros_map(m, tmp_path / "tri.yaml"))
    np.testing.assert_array_equal(trinary.data, np.where(data < 0, -1, np.where(
        data <= 20, 0, np.where(data >= 65, 100, -1))))


# --- rasterize_walls and mark_outside_unknown -------------------------------

ROOM = [(0, 0, 4, 0), (4, 0, 4, 3), (4, 3, 0, 3), (0, 3, 0, 0)]


def test_square_room():
    m = rasterize_walls(ROOM, resolution=0.05, thickness=0.05, margin=0.25)
    assert m.frame.origin == (-0.25, -0.25, 0.0)
    assert m.frame.shape == (70, 90)
    t = np.linspace(0, 1, 101)
    for x0, y0, x1, y1 in ROOM:
        xs, ys = x0 + t * (x1 - x0), y0 + t * (y1 - y0)
        assert (m.value_at(xs, ys) == 100).all()
    assert m.value_at(2.0, 1.5) == 0
    assert m.value_at(0.2, 0.2) == 0 and m.value_at(-0.2, -0.2) == 0

    marked = mark_outside_unknown(m, 2.0, 1.5)
    iy, ix = np.mgrid[0:70, 0:90]
    cx, cy = m.frame.cell_center(ix, iy)
    outside = (cx < 0) | (cx > 4) | (cy < 0) | (cy > 3)
    assert not marked.free_mask()[outside].any()  # no 4-connected leak
    assert (marked.data[outside & (m.data == 0)] == -1).all()
    inside = (cx > 0.1) & (cx < 3.9) & (cy > 0.1) & (cy < 2.9)
    assert (marked.data[inside] == 0).all()
    np.testing.assert_array_equal(marked.occupied_mask(), m.occupied_mask())
    assert marked.value_at(-0.2, -0.2) == -1 and marked.value_at(4.2, 1.5) == -1


@pytest.mark.parametrize("end", [(4.0, 4.0), (4.0, 3.0), (1.3, 4.0)])
def test_diagonal_wall_blocks_flood_fill(end):
    x1, y1 = end
    room = [(0, 0, x1, 0), (x1, 0, x1, y1), (x1, y1, 0, y1), (0, y1, 0, 0)]
    m = rasterize_walls(room + [(0.0, 0.0, x1, y1)], resolution=0.05)
    # a point each side of the diagonal, a quarter of the way across
    below = (0.75 * x1, 0.25 * y1)
    above = (0.25 * x1, 0.75 * y1)
    marked = mark_outside_unknown(m, *below)
    assert marked.value_at(*above) == -1
    assert marked.value_at(*below) == 0
    # walls are 4-connected, so even an 8-connected fill cannot slip through
    labels, _ = ndimage.label(m.free_mask(), structure=np.ones((3, 3)))
    (bx, by), (ax, ay) = m.frame.cell_of(*below), m.frame.cell_of(*above)
    assert labels[by, bx] != labels[ay, ax]
    diag = rasterize_walls([(0.0, 0.0, x1, y1)], resolution=0.05)
    assert ndimage.label(diag.occupied_mask())[1] == 1  # default structure: 4-connected


@pytest.mark.parametrize(
    "thickness, margin, rows",
    [
        # wall on a cell boundary: a cell is occupied when it overlaps the wall
        (0.05, 0.25, 2), (0.1, 0.25, 2), (0.2, 0.25, 4), (0.3, 0.25, 6),
        # wall through cell centres
        (0.05, 0.225, 1), (0.15, 0.225, 3), (0.25, 0.225, 5),
    ],
)
def test_wall_thickness(thickness, margin, rows):
    m = rasterize_walls([(0.0, 0.0, 3.0, 0.0)], resolution=0.05, thickness=thickness,
                        margin=margin)
    column = m.data[:, m.data.shape[1] // 2]
    assert (column == 100).sum() == rows
    assert m.value_at(1.5, 0.0) == 100
    assert m.value_at(1.5, thickness / 2 + 0.06) == 0


def test_rasterize_cut_into_pieces_equals_every_cell_against_every_segment():
    """The rasterizer cuts each segment into pieces and looks only at a small window of
    cells around each: on 100 random walls (one the map's whole diagonal) it marks
    exactly the cells whose centre is near a whole segment, found here by measuring
    every cell centre against every segment."""
    rng = np.random.default_rng(0)
    a = rng.uniform((0, 0), (9.5, 14.5), size=(100, 2))
    b = np.clip(a + rng.uniform(-3, 3, size=(100, 2)), (0, 0), (9.5, 14.5))
    walls = np.hstack([a, b])
    walls[0] = (0, 0, 9.5, 14.5)
    m = rasterize_walls(walls)
    assert m.frame.shape == (300, 200)
    res, (x0, y0, _) = m.frame.resolution, m.frame.origin
    assert (x0, y0) == pytest.approx((-0.25, -0.25))
    cy, cx = np.mgrid[0:300, 0:200]
    px, py = x0 + (cx.ravel() + 0.5) * res, y0 + (cy.ravel() + 0.5) * res
    d = np.full(px.shape, np.inf)
    for sx, sy, ex, ey in walls:
        vx, vy = ex - sx, ey - sy
        t = np.clip(((px - sx) * vx + (py - sy) * vy) / (vx * vx + vy * vy), 0.0, 1.0)
        d = np.minimum(d, np.hypot(px - sx - t * vx, py - sy - t * vy))
    # near: within the 0.05 m wall's half thickness plus half a cell (0.05 m), which here
    # exceeds the half cell diagonal (0.0354 m)
    near = 0.05 / 2 + res / 2
    assert np.abs(d - near).min() > 1e-7  # no centre on the edge: no rounding decides
    expect = np.where((d < near).reshape(300, 200), 100, 0)
    np.testing.assert_array_equal(m.data, expect)


def test_mark_outside_unknown_needs_a_free_start():
    m = rasterize_walls(ROOM)
    with pytest.raises(InputError, match="not in a free cell"):
        mark_outside_unknown(m, 0.0, 1.5, field="home")
    with pytest.raises(InputError, match="outside the map") as e:
        mark_outside_unknown(m, 10.0, 1.5, field="home")
    assert e.value.field == "home"


# --- bad input --------------------------------------------------------------


@pytest.fixture
def good_image(tmp_path) -> str:
    write_pgm(tmp_path / "img.pgm", np.full((4, 5), 254, dtype=np.uint8))
    return "img.pgm"


def load_error(path) -> InputError:
    with pytest.raises(InputError) as e:
        load_ros_map(path)
    assert e.value.source == str(path)
    return e.value


def test_valid_tiny_map_loads(tmp_path, good_image):
    m = load_ros_map(write_yaml(tmp_path / "m.yaml", good_image))
    assert m.data.shape == (4, 5) and (m.data == 0).all()
    assert m.source == str(tmp_path / "m.yaml")


def test_yaml_file_missing(tmp_path):
    assert load_error(tmp_path / "nope.yaml").field is None


def test_yaml_syntax_error(tmp_path):
    path = tmp_path / "m.yaml"
    path.write_text("image: [img.pgm\nresolution: 0.1\n")
    err = load_error(path)
    assert err.field is None and "YAML syntax error at line" in err.message


def test_yaml_not_a_mapping(tmp_path):
    path = tmp_path / "m.yaml"
    path.write_text("- image\n- resolution\n")
    assert load_error(path).field is None


@pytest.mark.parametrize(
    "key", ["image", "resolution", "origin", "negate", "occupied_thresh", "free_thresh"]
)
def test_missing_required_key(tmp_path, good_image, key):
    path = tmp_path / "m.yaml"
    if key == "image":
        write_yaml(path, None)
    else:
        write_yaml(path, good_image, **{key: None})
    err = load_error(path)
    assert err.field == key and "missing" in err.message


def test_unknown_key(tmp_path, good_image):
    path = tmp_path / "m.yaml"
    path.write_text(write_yaml(path, good_image).read_text() + "resolutoin: 0.1\n")
    err = load_error(path)
    assert err.field == "resolutoin"
    assert 'did you mean "resolution"' in err.message


@pytest.mark.parametrize(
    "key, value",
    [
        ("image", "[a.pgm, b.pgm]"),
        ("image", "42"),
        ("resolution", "fine"),
        ("resolution", "[0.1]"),
        ("resolution", ".nan"),
        ("origin", "here"),
        ("origin", "[0.0, x, 0.0]"),
        ("negate", "maybe"),
        ("negate", "2"),
        ("occupied_thresh", "high"),
        ("free_thresh", "true"),
        ("mode", "3"),
    ],
)
def test_wrong_type(tmp_path, good_image, key, value):
    overrides = {key: value} if key != "image" else {}
    path = write_yaml(tmp_path / "m.yaml", value if key == "image" else good_image, **overrides)
    assert load_error(path).field == key


@pytest.mark.parametrize("value", ["0", "-0.05"])
def test_resolution_not_positive(tmp_path, good_image, value):
    err = load_error(write_yaml(tmp_path / "m.yaml", good_image, resolution=value))
    assert err.field == "resolution" and "> 0" in err.message


@pytest.mark.parametrize(
    "key, value, field",
    [
        ("occupied_thresh", "1.5", "occupied_thresh"),
        ("free_thresh", "-0.1", "free_thresh"),
        ("free_thresh", "0.65", "free_thresh"),  # == occupied_thresh
        ("occupied_thresh", "0.1", "free_thresh"),  # below free_thresh
    ],
)
def test_bad_thresholds(tmp_path, good_image, key, value, field):
    assert load_error(write_yaml(tmp_path / "m.yaml", good_image, **{key: value})).field == field


@pytest.mark.parametrize("value", ["[1.0, 2.0]", "[1.0, 2.0, 0.0, 0.0]", "[]"])
def test_origin_not_three_numbers(tmp_path, good_image, value):
    err = load_error(write_yaml(tmp_path / "m.yaml", good_image, origin=value))
    assert err.field == "origin" and "3 numbers" in err.message


def test_unknown_mode(tmp_path, good_image):
    err = load_error(write_yaml(tmp_path / "m.yaml", good_image, mode="trinery"))
    assert err.field == "mode" and 'did you mean "trinary"' in err.message


def test_numbers_in_exponent_form_are_numbers(tmp_path, good_image):
    # PyYAML reads 5e-2 as a string; nav2's yaml-cpp reads it as a number
    m = load_ros_map(write_yaml(tmp_path / "m.yaml", good_image, resolution="5e-2"))
    assert m.frame.resolution == 0.05


def test_image_missing(tmp_path):
    err = load_error(write_yaml(tmp_path / "m.yaml", "missing.pgm"))
    assert err.field == "image" and "does not exist" in err.message


def test_image_empty_name(tmp_path):
    assert load_error(write_yaml(tmp_path / "m.yaml", '""')).field == "image"


def test_image_is_a_folder(tmp_path):
    (tmp_path / "dir.pgm").mkdir()
    assert load_error(write_yaml(tmp_path / "m.yaml", "dir.pgm")).field == "image"


def test_image_not_an_image(tmp_path):
    (tmp_path / "notes.pgm").write_text("this is not a picture\n")
    err = load_error(write_yaml(tmp_path / "m.yaml", "notes.pgm"))
    assert err.field == "image" and "not an image" in err.message


def test_image_truncated(tmp_path):
    (tmp_path / "cut.pgm").write_bytes(b"P5\n10 10\n255\n" + bytes(20))
    assert load_error(write_yaml(tmp_path / "m.yaml", "cut.pgm")).field == "image"


def test_image_empty_file(tmp_path):
    (tmp_path / "empty.pgm").write_bytes(b"")
    err = load_error(write_yaml(tmp_path / "m.yaml", "empty.pgm"))
    assert err.field == "image" and "empty" in err.message


def test_image_with_no_pixels(tmp_path):
    (tmp_path / "zero.pgm").write_bytes(b"P5\n0 0\n255\n")
    assert load_error(write_yaml(tmp_path / "m.yaml", "zero.pgm")).field == "image"


@pytest.mark.parametrize(
    "walls, kwargs",
    [
        ([], {}),
        ([(0, 0, 1)], {}),
        ("walls", {}),
        ([(0, 0, "a", 1)], {}),
        ([(0, 0, 1, 1), (0, 0, math.nan, 1)], {}),
        ([(0, 0, 1, math.inf)], {}),
        ([(0, 0, 1, 1), (2, 2, 2, 2)], {}),
        ([(0, 0, 1, 1)], {"resolution": 0.0}),
        ([(0, 0, 1, 1)], {"resolution": -0.05}),
        ([(0, 0, 1, 1)], {"thickness": 0.0}),
        ([(0, 0, 1, 1)], {"thickness": math.nan}),
        ([(0, 0, 1, 1)], {"margin": -1.0}),
    ],
)
def test_bad_walls(walls, kwargs):
    with pytest.raises(InputError) as e:
        rasterize_walls(walls, **kwargs)
    assert e.value.field == "map.walls" and e.value.source is None
