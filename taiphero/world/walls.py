"""Walls and footprints on the occupancy grid: the static boxes physics builds from the
map's occupied cells, and the Burger's footprint tested against them (the run
invariant that no robot sinks into a wall)."""

from __future__ import annotations

import numpy as np

from taiphero.core.grid import GridFrame
from taiphero.core.maps import OccupancyMap
from taiphero.core.robot import FOOTPRINT

# Wall shapes produced (measured with wall_boxes / PhysicsWorld defaults):
#   map                       occupied cells -> boxes   occupied+unknown -> boxes   shapes
#   scenario "one"  150x102              908 -> 24                3070 -> 23            27
#   scenario "two"  158x202             1580 -> 32               14662 -> 27            31
#   turtlebot3_world 384x384             795 -> 242             139517 -> 162          166
# "shapes" = PhysicsWorld's static shapes: unknown_is_wall=True plus the four border boxes.
# (Treating unknown as wall *reduces* the count: the unknown outside fills the gaps
# between wall fragments, so the runs get longer.)


# --- walls ---------------------------------------------------------------------


def wall_boxes(occupied: np.ndarray) -> list[tuple[int, int, int, int]]:
    """Cover the True cells of ``occupied[iy, ix]`` exactly with few rectangles.

    Greedy: maximal horizontal runs in every row, then runs with identical
    ``(ix0, ix1)`` in consecutive rows are merged into one box. The boxes are
    disjoint and their union is exactly the mask.

    Returns half-open cell boxes ``(ix0, iy0, ix1, iy1)``: the box covers cells
    ``ix0 <= ix < ix1``, ``iy0 <= iy < iy1``, i.e. continuous cell coordinates
    ``[ix0, ix1] x [iy0, iy1]`` (taiphero.core.grid). Sorted by ``(ix0, ix1, iy0)``.
    """
    occ = np.asarray(occupied, dtype=bool)
    if occ.ndim != 2:
        raise ValueError(f"occupied must be a 2-D (H, W) mask, got shape {occ.shape}")
    h, w = occ.shape
    if occ.size == 0 or not occ.any():
        return []
    padded = np.zeros((h, w + 2), dtype=np.int8)
    padded[:, 1:-1] = occ
    d = np.diff(padded, axis=1)  # +1 where a run starts, -1 one past its end
    sy, sx = np.nonzero(d == 1)
    ey, ex = np.nonzero(d == -1)  # row-major order: the k-th start pairs the k-th end
    assert np.array_equal(sy, ey)
    iy, ix0, ix1 = sy, sx, ex
    order = np.lexsort((iy, ix1, ix0))
    iy, ix0, ix1 = iy[order], ix0[order], ix1[order]
    new = np.ones(len(iy), dtype=bool)
    new[1:] = (ix0[1:] != ix0[:-1]) | (ix1[1:] != ix1[:-1]) | (iy[1:] != iy[:-1] + 1)
    first = np.flatnonzero(new)
    last = np.append(first[1:] - 1, len(iy) - 1)
    return [
        (int(a), int(b), int(c), int(e) + 1)
        for a, b, c, e in zip(ix0[first], iy[first], ix1[first], iy[last], strict=True)
    ]


def wall_mask(occ_map: OccupancyMap, unknown_is_wall: bool = True, threshold: int = 65):
    """Cells that become physical walls: occupied (>= threshold), and unknown if asked."""
    mask = occ_map.occupied_mask(threshold)
    if unknown_is_wall:
        mask = mask | occ_map.unknown_mask()
    return mask


def wall_rects(
    occ_map: OccupancyMap,
    unknown_is_wall: bool = True,
    border: float = 1.0,
    threshold: int = 65,
) -> np.ndarray:
    """World rectangles ``(x0, y0, x1, y1)`` (float64 (k, 4)) of the map's walls.

    ``border > 0`` adds four boxes of that thickness just outside the grid, so no
    robot can leave it. Only unrotated maps (origin yaw 0) are supported.
    """
    frame = occ_map.frame
    check_unrotated(frame)
    boxes = wall_boxes(wall_mask(occ_map, unknown_is_wall, threshold))
    cells = np.array(boxes, dtype=np.float64).reshape(-1, 4)
    x0, y0 = frame.cell_to_world(cells[:, 0], cells[:, 1])
    x1, y1 = frame.cell_to_world(cells[:, 2], cells[:, 3])
    rects = np.stack([x0, y0, x1, y1], axis=1).reshape(-1, 4)
    if border > 0:
        bx0, by0, bx1, by1 = frame.bounds()
        b = float(border)
        ring = np.array(
            [
                (bx0 - b, by0 - b, bx1 + b, by0),  # bottom
                (bx0 - b, by1, bx1 + b, by1 + b),  # top
                (bx0 - b, by0, bx0, by1),  # left
                (bx1, by0, bx1 + b, by1),  # right
            ]
        )
        rects = np.concatenate([rects, ring])
    return rects


def check_unrotated(frame: GridFrame) -> None:
    if frame.yaw != 0.0:
        raise ValueError(
            f"physics supports only unrotated maps (origin yaw 0); this map has yaw "
            f"{frame.yaw!r} rad"
        )


# --- robots ----------------------------------------------------------------------


def footprint_polygons(poses: np.ndarray, inset: float = 0.0) -> np.ndarray:
    """World vertices (n, 4, 2) of the footprints at ``poses`` (n, 3).

    ``inset > 0`` shrinks the footprint by that margin on every side.
    """
    p = np.asarray(poses, dtype=np.float64).reshape(-1, 3)
    fp = FOOTPRINT.copy()
    fp[:, 0] = np.where(fp[:, 0] > 0, fp[:, 0] - inset, fp[:, 0] + inset)
    fp[:, 1] = np.where(fp[:, 1] > 0, fp[:, 1] - inset, fp[:, 1] + inset)
    c, s = np.cos(p[:, 2])[:, None], np.sin(p[:, 2])[:, None]
    x = p[:, 0, None] + c * fp[None, :, 0] - s * fp[None, :, 1]
    y = p[:, 1, None] + s * fp[None, :, 0] + c * fp[None, :, 1]
    return np.stack([x, y], axis=-1)


def footprint_points(poses, inset: float = 0.0, spacing: float = 0.01) -> np.ndarray:
    """World points (n, k, 2) filling each footprint shrunk by ``inset`` (a 1 cm lattice)."""
    p = np.asarray(poses, dtype=np.float64).reshape(-1, 3)
    (x0, y0), (x1, y1) = FOOTPRINT.min(axis=0), FOOTPRINT.max(axis=0)
    lx = np.arange(x0 + inset, x1 - inset + 1e-12, spacing)
    ly = np.arange(y0 + inset, y1 - inset + 1e-12, spacing)
    gx, gy = np.meshgrid(np.append(lx, x1 - inset), np.append(ly, y1 - inset))
    gx, gy = gx.ravel(), gy.ravel()
    c, s = np.cos(p[:, 2])[:, None], np.sin(p[:, 2])[:, None]
    return np.stack([p[:, 0, None] + c * gx - s * gy, p[:, 1, None] + s * gx + c * gy], -1)


def in_wall(occ_map: OccupancyMap, pts: np.ndarray, unknown_is_wall: bool = True) -> np.ndarray:
    """True for world points (..., 2) in a wall cell (as PhysicsWorld builds them) or off
    the grid."""
    frame = occ_map.frame
    ix, iy = frame.cell_of(pts[..., 0], pts[..., 1])
    h, w = frame.shape
    walls = wall_mask(occ_map, unknown_is_wall)[np.clip(iy, 0, h - 1), np.clip(ix, 0, w - 1)]
    return walls | ~frame.inside(ix, iy)


def penetrates_wall(occ_map: OccupancyMap, poses, depth: float = 0.02) -> np.ndarray:
    """(n,) True where a robot's footprint reaches more than ``depth`` into a wall: the
    footprint shrunk by ``depth`` already touches a wall cell (the run invariant)."""
    return in_wall(occ_map, footprint_points(poses, inset=depth)).any(axis=-1)
