"""Occupancy maps: ROS map_server YAML + image files, and wall rasterization.

Loading follows nav2_map_server's ``map_io.cpp`` (loadMapYaml / loadMapFromFile):

- shade = mean of the pixel's R, G, B channels on 0..1; in *trinary* mode an
  alpha channel, if present, is averaged in as a fourth channel (opaque = 1).
- occ = 1 - shade (negate 0) or shade (negate 1).
- trinary: occ > occupied_thresh -> 100, occ < free_thresh -> 0, else -1.
- scale: any pixel that is not fully opaque -> -1; else as trinary, except that
  the band between the thresholds maps linearly to rint(0..100).
- raw: round(shade * 255) when it lies in 0..100, else -1 (negate and alpha ignored).

The image's first row is the map's top; arrays here have row 0 at the bottom
(see taiphero.core.grid). Saving follows nav2's map_saver (trinary: 0 / 254 / 205).
"""

from __future__ import annotations

import math
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import yaml
from scipy import ndimage

from taiphero.core.errors import InputError, did_you_mean
from taiphero.core.grid import GridFrame

OCCUPIED = 100
FREE = 0
UNKNOWN = -1

MODES = ("trinary", "scale", "raw")
REQUIRED_KEYS = ("image", "resolution", "origin", "negate", "occupied_thresh", "free_thresh")
KNOWN_KEYS = REQUIRED_KEYS + ("mode",)


@dataclass(frozen=True, eq=False)
class OccupancyMap:
    """An occupancy grid: int8 ``data[iy, ix]`` (row 0 = bottom), -1 unknown, 0..100."""

    data: np.ndarray
    frame: GridFrame
    source: str | None = None

    def __post_init__(self):
        data = np.asarray(self.data)
        if data.shape != self.frame.shape:
            raise ValueError(f"data shape {data.shape} != frame shape {self.frame.shape}")
        if data.size and (data.min() < UNKNOWN or data.max() > OCCUPIED):
            raise ValueError("occupancy values must lie in -1..100")
        object.__setattr__(self, "data", np.ascontiguousarray(data, dtype=np.int8))

    def occupied_mask(self, threshold: int = 65) -> np.ndarray:
        return self.data >= threshold

    def unknown_mask(self) -> np.ndarray:
        return self.data < 0

    def free_mask(self, threshold: int = 65) -> np.ndarray:
        return (self.data >= 0) & (self.data < threshold)

    def value_at(self, x, y, outside: int = UNKNOWN):
        """Occupancy value at world (x, y); ``outside`` where the point is off the grid."""
        ix, iy = self.frame.cell_of(x, y)
        ok = self.frame.inside(ix, iy)
        h, w = self.frame.shape
        vals = self.data[np.clip(iy, 0, h - 1), np.clip(ix, 0, w - 1)]
        return np.where(ok, vals, outside)

    def is_free_at(self, x, y, threshold: int = 65):
        """True where world (x, y) lies in a free cell (off-grid points are not free)."""
        v = self.value_at(x, y, outside=UNKNOWN)
        return (v >= 0) & (v < threshold)

    def with_data(self, new: np.ndarray) -> OccupancyMap:
        """Same frame and source, new cell values."""
        return OccupancyMap(new, self.frame, self.source)


# --- loading -----------------------------------------------------------------


def _number(src: str, key: str, value) -> float:
    # PyYAML (YAML 1.1) reads `5e-2` as a string while nav2's yaml-cpp reads it as
    # a number, so numeric strings are accepted as numbers.
    if isinstance(value, bool) or not isinstance(value, (int, float, str)):
        raise InputError(src, key, f"expected a number, got {_describe(value)}")
    try:
        v = float(value)
    except ValueError:
        raise InputError(src, key, f"expected a number, got {value!r}") from None
    if not math.isfinite(v):
        raise InputError(src, key, f"expected a finite number, got {value!r}")
    return v


def _describe(value) -> str:
    return f"{type(value).__name__} {value!r}"


def _parse_yaml(src: str, path: Path) -> dict:
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise InputError(src, None, f"cannot read map YAML: {e}") from None
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(e, "problem", None) or str(e)
        raise InputError(src, None, f"YAML syntax error{where}: {problem}") from None
    if not isinstance(doc, dict):
        raise InputError(
            src, None, f"expected a mapping of map_server keys, got {type(doc).__name__}"
        )
    for key in doc:
        if not isinstance(key, str) or key not in KNOWN_KEYS:
            raise InputError(
                src,
                str(key),
                f"unknown key{did_you_mean(str(key), KNOWN_KEYS)}; "
                f"map_server keys are {', '.join(KNOWN_KEYS)}",
            )
    for key in REQUIRED_KEYS:
        if key not in doc:
            raise InputError(src, key, "missing required key")
    return doc


def _read_image(src: str, path: Path) -> np.ndarray:
    if not path.is_file():
        what = "is not a file" if path.exists() else "does not exist"
        raise InputError(src, "image", f"image file {path} {what}")
    try:
        buf = np.fromfile(path, dtype=np.uint8)
    except OSError as e:
        raise InputError(src, "image", f"cannot read image file {path}: {e}") from None
    if buf.size == 0:
        raise InputError(src, "image", f"image file {path} is empty")
    # imdecode is cv2.imread on bytes we read ourselves, which tells an unreadable
    # file apart from a non-image and copes with non-ASCII paths.
    # OpenCV logs decoder failures to stderr itself; we report them as InputError
    level = cv2.utils.logging.getLogLevel()
    cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_SILENT)
    try:
        img = cv2.imdecode(buf, cv2.IMREAD_UNCHANGED)
    except cv2.error:
        img = None
    finally:
        cv2.utils.logging.setLogLevel(level)
    if img is None:
        raise InputError(
            src, "image", f"{path} is not an image OpenCV can decode (use PGM, PNG or BMP)"
        )
    if img.size == 0:
        raise InputError(src, "image", f"image {path} has no pixels")
    if img.dtype not in (np.uint8, np.uint16):
        raise InputError(src, "image", f"image {path} has {img.dtype} pixels; expected 8 or 16 bit")
    if img.ndim == 3 and img.shape[2] not in (1, 3, 4):
        raise InputError(src, "image", f"image {path} has {img.shape[2]} channels")
    return img


def _pixels_to_occupancy(img, mode, negate, occ_t, free_t) -> np.ndarray:
    """Image (top row first) -> int8 cells (top row first), as nav2 loadMapFromFile."""
    qmax = float(np.iinfo(img.dtype).max)
    px = img.astype(np.float64)
    if px.ndim == 2:
        px = px[:, :, None]
    # grey counts as R = G = B; cv2 gives BGR(A), and only the channel sum matters
    rgb_sum = 3.0 * px[:, :, 0] if px.shape[2] == 1 else px[:, :, :3].sum(axis=2)
    alpha = px[:, :, 3] if px.shape[2] == 4 else None

    if mode == "trinary" and alpha is not None:
        shade = (rgb_sum + alpha) / 4.0 / qmax
    else:
        shade = rgb_sum / 3.0 / qmax

    if mode == "raw":
        value = np.floor(shade * 255.0 + 0.5)  # std::round, shade >= 0
        return np.where((value >= 0) & (value <= 100), value, UNKNOWN).astype(np.int8)

    occ = shade if negate else 1.0 - shade
    out = np.full(occ.shape, UNKNOWN, dtype=np.int8)
    if mode == "scale":
        between = np.rint((occ - free_t) / (occ_t - free_t) * 100.0)
        out[:] = np.clip(between, 0, 100).astype(np.int8)
    out[occ < free_t] = FREE
    out[occ > occ_t] = OCCUPIED
    if mode == "scale" and alpha is not None:
        out[alpha != qmax] = UNKNOWN
    return out


def load_ros_map(yaml_path) -> OccupancyMap:
    """Load a ROS map_server map (YAML + image) as nav2 map_server does.

    Raises InputError(str(yaml_path), key, message) for every malformed input.
    """
    src = str(yaml_path)
    path = Path(yaml_path)
    doc = _parse_yaml(src, path)

    image = doc["image"]
    if not isinstance(image, str):
        raise InputError(src, "image", f"expected an image file name, got {_describe(image)}")
    if not image:
        raise InputError(src, "image", "the image file name is empty")
    image_path = Path(image)
    if not image_path.is_absolute():
        image_path = path.parent / image_path

    resolution = _number(src, "resolution", doc["resolution"])
    if resolution <= 0:
        raise InputError(src, "resolution", f"must be > 0 (metres per cell), got {resolution}")

    origin = doc["origin"]
    if not isinstance(origin, (list, tuple)) or len(origin) != 3:
        raise InputError(src, "origin", f"expected [x, y, yaw] (3 numbers), got {origin!r}")
    origin = tuple(_number(src, "origin", v) for v in origin)

    negate = doc["negate"]
    if negate not in (0, 1) or isinstance(negate, float):
        raise InputError(src, "negate", f"expected 0 or 1 (or true/false), got {negate!r}")

    thresholds = {}
    for key in ("occupied_thresh", "free_thresh"):
        v = _number(src, key, doc[key])
        if not 0.0 <= v <= 1.0:
            raise InputError(src, key, f"must lie in [0, 1], got {v}")
        thresholds[key] = v
    occ_t, free_t = thresholds["occupied_thresh"], thresholds["free_thresh"]
    if free_t >= occ_t:
        raise InputError(
            src, "free_thresh", f"must be smaller than occupied_thresh ({free_t} >= {occ_t})"
        )

    mode = doc.get("mode", "trinary")
    if not isinstance(mode, str):
        raise InputError(src, "mode", f"expected one of {', '.join(MODES)}, got {mode!r}")
    mode = mode.lower()  # nav2 map_mode_from_string lowercases
    if mode not in MODES:
        raise InputError(
            src, "mode", f"unknown mode {mode!r}{did_you_mean(mode, MODES)}; "
            f"expected one of {', '.join(MODES)}"
        )

    img = _read_image(src, image_path)
    cells = _pixels_to_occupancy(img, mode, bool(negate), occ_t, free_t)
    frame = GridFrame(cells.shape[1], cells.shape[0], resolution, origin)
    return OccupancyMap(np.flipud(cells), frame, src)


# --- saving ------------------------------------------------------------------


def _write_atomic(path: Path, payload: bytes) -> None:
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(payload)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


def save_ros_map(m: OccupancyMap, yaml_path, mode: str = "trinary") -> Path:
    """Write ``<stem>.pgm`` and the YAML at ``yaml_path``, as nav2 map_saver does.

    mode "trinary": cells <= 20 -> 254 (free), >= 65 -> 0 (occupied), others and
    unknown -> 205; exact round trip for grids of -1 / 0 / 100.
    mode "raw": pixel = cell value, unknown -> 255; exact round trip of any grid.
    Returns the YAML path.
    """
    if mode not in ("trinary", "raw"):
        raise ValueError(f"save mode must be 'trinary' or 'raw', got {mode!r}")
    yaml_path = Path(yaml_path)
    yaml_path.parent.mkdir(parents=True, exist_ok=True)
    pgm_path = yaml_path.parent / (yaml_path.stem + ".pgm")
    occupied_thresh, free_thresh = 0.65, 0.196

    d = m.data.astype(np.int16)
    if mode == "trinary":
        pixels = np.full(d.shape, 205, dtype=np.uint8)
        known = d >= 0
        pixels[known & (d <= round(free_thresh * 100))] = 254
        pixels[known & (d >= round(occupied_thresh * 100))] = 0
    else:
        pixels = np.where(d >= 0, d, 255).astype(np.uint8)

    h, w = pixels.shape
    header = f"P5\n{w} {h}\n255\n".encode("ascii")
    _write_atomic(pgm_path, header + np.flipud(pixels).tobytes())

    ox, oy, yaw = m.frame.origin
    meta = {
        "image": pgm_path.name,
        "mode": mode,
        "resolution": float(m.frame.resolution),
        "origin": [float(ox), float(oy), float(yaw)],
        "negate": 0,
        "occupied_thresh": occupied_thresh,
        "free_thresh": free_thresh,
    }
    text = yaml.safe_dump(meta, sort_keys=False, default_flow_style=None)
    _write_atomic(yaml_path, text.encode("utf-8"))
    return yaml_path


# --- geometry ----------------------------------------------------------------


def _wall_error(message: str) -> InputError:
    return InputError(None, "map.walls", message)


def rasterize_walls(
    walls, resolution: float = 0.05, thickness: float = 0.05, margin: float = 0.25
) -> OccupancyMap:
    """Occupancy grid of wall segments ``[(x0, y0, x1, y1), ...]`` in metres.

    The grid covers the segments' bounding box plus ``margin`` on every side.
    A cell is occupied when its centre lies within max(thickness/2 + res/2,
    res*sqrt(2)/2) of a segment: the first term is "the cell overlaps the thick
    wall"; the second guarantees that every cell the centre line passes through is
    occupied, so walls are 4-connected and no 8-connected fill or ray slips
    through a diagonal wall.
    """
    try:
        seg = np.asarray(walls, dtype=np.float64)
    except (TypeError, ValueError):
        raise _wall_error("expected a list of [x0, y0, x1, y1] segments in metres") from None
    if seg.size == 0:
        raise _wall_error("need at least one wall segment")
    if seg.ndim == 1 and seg.size == 4:
        seg = seg[None, :]
    if seg.ndim != 2 or seg.shape[1] != 4:
        raise _wall_error("expected a list of [x0, y0, x1, y1] segments in metres")
    bad = ~np.isfinite(seg).all(axis=1)
    if bad.any():
        raise _wall_error(f"segment {int(np.argmax(bad))} has a non-finite coordinate")
    lengths = np.hypot(seg[:, 2] - seg[:, 0], seg[:, 3] - seg[:, 1])
    if (lengths == 0).any():
        raise _wall_error(f"segment {int(np.argmax(lengths == 0))} has zero length")
    for name, v in (("resolution", resolution), ("thickness", thickness)):
        if not (math.isfinite(v) and v > 0):
            raise _wall_error(f"{name} must be a positive number of metres, got {v!r}")
    if not (math.isfinite(margin) and margin >= 0):
        raise _wall_error(f"margin must be >= 0 metres, got {margin!r}")

    xmin = min(seg[:, 0].min(), seg[:, 2].min()) - margin
    ymin = min(seg[:, 1].min(), seg[:, 3].min()) - margin
    xmax = max(seg[:, 0].max(), seg[:, 2].max()) + margin
    ymax = max(seg[:, 1].max(), seg[:, 3].max()) + margin
    # the tolerance keeps e.g. 4.5 m / 0.05 m from becoming 91 cells
    width = max(1, math.ceil((xmax - xmin) / resolution - 1e-9))
    height = max(1, math.ceil((ymax - ymin) / resolution - 1e-9))
    frame = GridFrame(width, height, resolution, (xmin, ymin, 0.0))

    r_thick = thickness / 2 + resolution / 2
    r_diag = resolution * math.sqrt(2) / 2
    # Floating-point tolerance: a centre exactly r_diag away (a line through a cell
    # corner) must count, a cell merely touching the thick wall's edge must not, so
    # aligned walls come out exactly `thickness` thick.
    eps = 1e-6 * resolution

    occ = np.zeros(frame.shape, dtype=bool)
    _mark_near_segments(occ, seg, frame, r_thick, r_diag, eps)
    return OccupancyMap(np.where(occ, OCCUPIED, FREE).astype(np.int8), frame, None)


def _mark_near_segments(occ, seg, frame: GridFrame, r_thick, r_diag, eps) -> None:
    """Set occ[iy, ix] where the cell centre is near a segment (see rasterize_walls).

    Segments are cut into pieces about as long as the wall is wide, so that one
    small fixed-size window of cells around each piece covers it and all pieces
    are evaluated at once; a long diagonal wall costs its length, not its
    bounding box.
    """
    res = frame.resolution
    xmin, ymin, _ = frame.origin
    h, w = frame.shape
    r = max(r_thick, r_diag)
    piece_len = 2 * r + 2 * res
    win = math.ceil((piece_len + 2 * r) / res) + 2

    d = seg[:, 2:] - seg[:, :2]
    n = np.maximum(1, np.ceil(np.hypot(d[:, 0], d[:, 1]) / piece_len)).astype(np.int64)
    idx = np.repeat(np.arange(len(seg)), n)
    k = np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n)
    a = seg[idx, :2] + (k / n[idx])[:, None] * d[idx]
    b = seg[idx, :2] + ((k + 1) / n[idx])[:, None] * d[idx]
    b[k + 1 == n[idx]] = seg[idx, 2:][k + 1 == n[idx]]  # exact segment end points

    off = np.arange(win)
    batch = max(1, 2_000_000 // (win * win))
    for s in range(0, len(a), batch):
        pa, pb = a[s : s + batch], b[s : s + batch]
        lo = np.floor((np.minimum(pa, pb) - r - (xmin, ymin)) / res).astype(np.int64)
        ix = lo[:, 0, None, None] + off[None, None, :]
        iy = lo[:, 1, None, None] + off[None, :, None]
        px = xmin + (ix + 0.5) * res - pa[:, 0, None, None]
        py = ymin + (iy + 0.5) * res - pa[:, 1, None, None]
        dx = (pb[:, 0] - pa[:, 0])[:, None, None]
        dy = (pb[:, 1] - pa[:, 1])[:, None, None]
        t = np.clip((px * dx + py * dy) / (dx * dx + dy * dy), 0.0, 1.0)
        ex, ey = px - t * dx, py - t * dy
        d2 = ex * ex + ey * ey
        hit = (d2 < (r_thick - eps) ** 2) | (d2 <= (r_diag + eps) ** 2)
        hit &= (ix >= 0) & (ix < w) & (iy >= 0) & (iy < h)
        ix, iy = np.broadcast_arrays(ix, iy)
        occ[iy[hit], ix[hit]] = True


def mark_outside_unknown(
    m: OccupancyMap, x: float, y: float, field: str | None = None
) -> OccupancyMap:
    """Free cells not 4-connected (through free cells) to world (x, y) become -1.

    Like a SLAM map, where everything outside the arena the robot explored is
    unknown. ``field`` names the input that gave (x, y), for the error message.
    """
    ix, iy = m.frame.cell_of(x, y)
    free = m.free_mask()
    if not (m.frame.inside(ix, iy) and free[iy, ix]):
        where = "outside the map" if not m.frame.inside(ix, iy) else "not in a free cell"
        raise InputError(m.source, field, f"point ({x}, {y}) is {where}")
    labels, _ = ndimage.label(free)  # default structure: 4-connected
    reached = labels == labels[iy, ix]
    data = m.data.copy()
    data[free & ~reached] = UNKNOWN
    return m.with_data(data)
