"""A move_base-style costmap: static layer, sensed-obstacle layer, inflation.

Values and formulas follow ROS costmap_2d as configured by turtlebot3_navigation
(inflation_radius 1.0 m, cost_scaling_factor 3.0, robot radius 0.105 m):

- ``LETHAL`` (254) on an obstacle cell, ``INSCRIBED`` (253) where the cell centre
  lies within the inscribed radius of an obstacle cell centre, then
  ``int(252 * exp(-k * (d - r_inscribed)))`` up to the inflation radius, 0 beyond
  (costmap_2d's InflationLayer::computeCost, ``(unsigned char)((INSCRIBED-1) *
  factor)``, so the value is truncated, not rounded).
- ``NO_INFORMATION`` (255) on unknown cells when unknown space is not lethal;
  as in InflationLayer::updateCosts, an unknown cell takes an inflated cost only
  when it is inscribed or lethal (``inflate_unknown`` false).

Layers: ``static_lethal`` (the map's occupied cells, and its unknown cells with
``unknown_is_lethal=True``) never changes; ``sensed`` is the obstacle layer that
laser scans mark and clear (``mark_and_clear``) and that the "clear costmap"
recovery wipes (``clear_sensed``). ``update()`` recomputes the inflated ``cost``
only in the window that a change of lethal cells can reach (the changed cells'
bounding box padded by the inflation radius, as costmap_2d's update bounds) and
returns the flat indices of the cells whose cost changed, which is what an
incremental planner (taiphero.robot.dstar_lite.DStarLite.update_cells) needs.

``step_cost`` turns costs into the per-cell traversal cost the planner uses.
"""

from __future__ import annotations

import functools
import math

import cv2
import numpy as np

from taiphero.core import robot
from taiphero.core.maps import OccupancyMap

LETHAL = 254
INSCRIBED = 253
FREE = 0
NO_INFORMATION = 255

INFLATION_RADIUS = 1.0
COST_SCALING_FACTOR = 3.0
# costmap_2d's inscribed radius of the Burger's footprint: the centre's distance to
# the nearest edge
INSCRIBED_RADIUS = robot.INSCRIBED_RADIUS
# static cells' neighbours (1.5 cells) where laser returns off a wall are not marked
MARK_BLIND_M = 0.075
MAX_WINDOWS = 32  # changed windows a costmap keeps apart (then merged, see changed_since)

# navfn (move_base's default global planner, used by turtlebot3_navigation)
NEUTRAL_COST = 50.0
COST_FACTOR = 0.8


def cost_of_distance(
    d,
    inscribed_radius: float = INSCRIBED_RADIUS,
    inflation_radius: float = INFLATION_RADIUS,
    cost_scaling: float = COST_SCALING_FACTOR,
) -> np.ndarray:
    """Inflation cost (uint8) of cells whose centres lie ``d`` metres from the nearest obstacle."""
    d = np.asarray(d, dtype=np.float64)
    out = np.zeros(d.shape, dtype=np.uint8)
    mid = (d > inscribed_radius) & (d <= inflation_radius)
    # (unsigned char)((INSCRIBED - 1) * exp(-k (d - r))): truncation toward zero
    out[mid] = ((INSCRIBED - 1) * np.exp(-cost_scaling * (d[mid] - inscribed_radius))).astype(
        np.uint8
    )
    out[d <= inscribed_radius] = INSCRIBED
    out[d == 0] = LETHAL
    return out


def inflate(
    lethal_mask,
    resolution: float,
    inscribed_radius: float = INSCRIBED_RADIUS,
    inflation_radius: float = INFLATION_RADIUS,
    cost_scaling: float = COST_SCALING_FACTOR,
) -> np.ndarray:
    """Inflated cost (uint8, same shape) of a boolean mask of lethal cells.

    d = Euclidean distance between cell centres (exact EDT) times ``resolution``.
    OpenCV's exact EDT (DIST_MASK_PRECISE) is several times faster than scipy's here;
    its float32 distances are square roots of integers, so rounding their squares
    recovers the exact squared cell distance, and a table per squared distance gives
    the cost: the same values as cost_of_distance(sqrt(d2) * resolution).
    """
    lethal = np.asarray(lethal_mask, dtype=bool)
    if not lethal.any():
        return np.zeros(lethal.shape, dtype=np.uint8)
    d = cv2.distanceTransform((~lethal).astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    d2 = np.rint(np.square(d, dtype=np.float64)).astype(np.int64)
    lut = _cost_table(float(resolution), float(inscribed_radius), float(inflation_radius),
                      float(cost_scaling))
    return lut[np.minimum(d2, len(lut) - 1)]


@functools.lru_cache(maxsize=16)
def _cost_table(resolution, inscribed_radius, inflation_radius, cost_scaling) -> np.ndarray:
    """Cost (uint8) for each squared cell distance 0..K; K lies past the inflation radius."""
    k = int((inflation_radius / resolution) ** 2) + 2
    table = cost_of_distance(np.sqrt(np.arange(k + 1)) * resolution, inscribed_radius,
                             inflation_radius, cost_scaling)
    table.flags.writeable = False
    return table


def step_cost(cost, neutral_cost: float = NEUTRAL_COST, cost_factor: float = COST_FACTOR):
    """Per-cell traversal cost (float64) for the planner, in units of a free cell.

    navfn's cell cost ``neutral_cost + cost_factor * cost`` (50 + 0.8 c), divided by
    the neutral cost so that a free cell costs exactly 1 per cell length: a cell of
    cost c costs ``1 + 0.016 c`` (1 + c / 252 * 4.03; at most 5.03 next to the
    inscribed zone). Lethal (254), inscribed (253) and no-information (255) cells are
    impassable (inf): the robot's centre must never enter the inscribed zone.
    """
    cost = np.asarray(cost)
    out = (neutral_cost + cost_factor * cost.astype(np.float64)) / neutral_cost
    out[cost >= INSCRIBED] = np.inf
    return out


def costmap_stack(costmaps: list[Costmap]) -> tuple[np.ndarray, np.ndarray]:
    """(M, H, W) uint8 costs holding every costmap's, and each one's index in it: the
    costmaps' CostmapStack itself where they all live in one (no copy), else a
    stacked copy."""
    stack = costmaps[0].stack
    if all(cm.stack is stack for cm in costmaps):
        robots = stack.cost.shape[1]
        which = [b * robots + i for b, i in (cm.at for cm in costmaps)]
        return stack.cost.reshape(-1, *stack.shape), np.array(which, np.int32)
    return np.stack([cm.cost for cm in costmaps]), np.arange(len(costmaps), dtype=np.int32)


class CostmapStack:
    """The layers of B worlds x R robots' costmaps as stacked arrays, so that one kernel
    launch marks, clears (taiphero.kernels.costmap) and inflates (`update_stack`) them
    all: sensed, lethal (the mask each cost was computed from) and cost (B, R, H, W),
    changed_at (int32, the costmap version that last changed each cell), and each
    world's static layers, static and unknown (B, H, W). A Costmap given the stack and
    its place `at` = (world, robot) works on views of these. All costmaps of a stack
    share one set of inflation parameters."""

    def __init__(self, worlds: int, robots: int, shape: tuple[int, int]):
        self.shape = tuple(shape)
        full = (worlds, robots, *self.shape)
        self.sensed = np.zeros(full, bool)
        self.lethal = np.zeros(full, bool)
        self.cost = np.zeros(full, np.uint8)
        self.changed_at = np.zeros(full, np.int32)
        # the inflation kernel's vertical distances to lethal cells, and whether they
        # are still those of `lethal` (0: recompute, e.g. after Costmap.update)
        self.column = np.zeros(full, np.uint8)
        self.column_ok = np.zeros(worlds * robots, np.uint8)
        self.static = np.zeros((worlds, *self.shape), bool)
        self.unknown = np.zeros((worlds, *self.shape), bool)
        self._params = None
        self.lut = None  # the stack's cost per squared cell distance (see inflate)
        self.pad = 0  # the cells one lethal cell can influence, plus one
        self._scratch = None

    def register(self, cm: Costmap) -> None:
        """Take a costmap's inflation parameters (the same for every one of the stack)."""
        p = (cm.resolution, cm.inscribed_radius, cm.inflation_radius, cm.cost_scaling)
        if self._params is None:
            self._params, self.lut, self.pad = p, _cost_table(*p), cm.pad
        elif p != self._params:
            raise ValueError(f"costmaps of one stack need the same inflation parameters: "
                             f"{p} differs from {self._params}")


def update_stack(stack: CostmapStack, costmaps: list[Costmap], box: np.ndarray,
                 slots: int = 64) -> np.ndarray:
    """Every costmap's update(window) in one kernel launch (taiphero.kernels.inflation).

    costmaps: the stack's costmaps in (world, robot) order; box: (B, R, 4) int32
    windows of changed sensed cells (y_max -1: unchanged), as mark_and_clear returns
    them; slots: robots inflated in parallel. Returns the
    count (B * R) in the same order of cells whose cost changed; each costmap with
    changes moves to its next version, as update() does."""
    from taiphero.kernels import inflation

    B, R = box.shape[:2]
    versions = np.array([cm.version for cm in costmaps], np.int32)
    slots = min(B * R, slots)
    H, W = stack.shape
    if stack._scratch is None or stack._scratch[0].size != slots * (W + 1):
        stack._scratch = (np.zeros(slots * (W + 1), np.int32),
                          np.zeros(slots * (W + 1), np.int64),
                          np.zeros(slots * (W + 1), np.int64),
                          np.zeros(slots * (W + 1), np.int32))
    changes = np.zeros(B * R, np.int32)

    def flat(a):
        return a.reshape(-1).view(np.uint8) if a.dtype == np.bool_ else a.reshape(-1)

    inflation.inflate_boxes(flat(stack.sensed), flat(stack.lethal), flat(stack.static),
                            flat(stack.unknown), flat(stack.cost), flat(stack.changed_at),
                            flat(stack.column), stack.column_ok, versions,
                            box.reshape(B * R, 4), stack.lut, stack.pad, R, H, W,
                            *stack._scratch, changes)
    # the kernel's window of each robot's cells whose cost can change (half-open)
    y0 = np.maximum(np.maximum(box[..., 0], 0) - stack.pad, 0).reshape(-1)
    y1 = np.minimum(np.minimum(box[..., 1], H - 1) + stack.pad + 1, H).reshape(-1)
    x0 = np.maximum(np.maximum(box[..., 2], 0) - stack.pad, 0).reshape(-1)
    x1 = np.minimum(np.minimum(box[..., 3], W - 1) + stack.pad + 1, W).reshape(-1)
    for k in np.flatnonzero(changes):
        cm = costmaps[k]
        cm.version += 1
        cm._note_change(int(y0[k]), int(y1[k]), int(x0[k]), int(x1[k]))
    return changes


class Costmap:
    """Static + sensed obstacle layers and their inflated cost, on an OccupancyMap's grid.

    ``like``: a costmap of the same map and parameters whose static layers this one
    shares instead of computing its own (the robots of a world). ``stack``, ``at``:
    the CostmapStack whose arrays (at world, robot) hold this costmap's layers; by
    default a stack of its own.

    Attributes: ``static_lethal`` and ``sensed`` (bool (H, W)), ``cost`` (uint8 (H, W),
    as of the last update()), ``frame`` (the map's GridFrame). Cells with occupancy
    >= ``occupied_threshold`` are static obstacles; unknown cells too when
    ``unknown_is_lethal``, else they read NO_INFORMATION. Writing ``sensed`` directly
    is allowed; update() picks the change up.
    """

    def __init__(
        self,
        occupancy: OccupancyMap,
        inscribed_radius: float = INSCRIBED_RADIUS,
        inflation_radius: float = INFLATION_RADIUS,
        cost_scaling: float = COST_SCALING_FACTOR,
        unknown_is_lethal: bool = True,
        occupied_threshold: int = 65,
        stack: CostmapStack | None = None,
        at: tuple[int, int] = (0, 0),
        like: Costmap | None = None,
    ):
        self.frame = occupancy.frame
        self.resolution = self.frame.resolution
        self.inscribed_radius = float(inscribed_radius)
        self.inflation_radius = float(inflation_radius)
        self.cost_scaling = float(cost_scaling)
        shape = self.frame.shape
        if stack is None:
            stack = CostmapStack(1, 1, shape)
            at = (0, 0)
        elif stack.shape != shape:
            raise ValueError(f"the stack holds {stack.shape} grids, not {shape}")
        b, i = at
        self.stack, self.at = stack, (b, i)
        if like is not None:  # share its static layers (read only): a world's robots do
            static, unknown = like.static_lethal, like.unknown
        else:
            static = occupancy.occupied_mask(occupied_threshold)
            unknown = occupancy.unknown_mask()
            if unknown_is_lethal:
                static = static | unknown
                unknown = np.zeros_like(unknown)
            # unknown cells that are not lethal show NO_INFORMATION
            unknown = unknown & ~static
        if not np.shares_memory(static, stack.static[b]):  # else: like's, in this stack
            stack.static[b], stack.unknown[b] = static, unknown
        static, unknown = stack.static[b], stack.unknown[b]
        self.static_lethal = static
        self.unknown = unknown
        # the layers are views of the stack's arrays (a simulation's robots all share
        # one stack: its kernels mark, clear and inflate every robot's at once)
        self.sensed = stack.sensed[b, i]
        self.sensed[...] = False
        # cells a lethal cell can influence: ceil(radius / resolution), plus one for safety
        self.pad = int(math.ceil(self.inflation_radius / self.resolution)) + 1
        self._lethal = stack.lethal[b, i]  # the combined lethal mask the cost was computed from
        self._lethal[...] = static
        self._column_ok = stack.column_ok[b * stack.cost.shape[1] + i:][:1]
        self._column_ok[...] = 0
        self.cost = stack.cost[b, i]  # the inflated cost
        self.cost[...] = self._costs(self._lethal, self.unknown)
        # Where no robot centre can ever be (the static map's inscribed zones).
        self.static_blocked = like.static_blocked if like is not None else self.cost >= INSCRIBED
        # Returns off a wall land, with range noise, in the cells just before it: the
        # static obstacles' neighbours (within MARK_BLIND_M) are not marked, since
        # marking them would only churn the cost of every cell within the inflation
        # radius at each scan (a departure from ObstacleLayer).
        self.mark_blind = like.mark_blind if like is not None else self.cost >= cost_of_distance(
            MARK_BLIND_M, self.inscribed_radius, self.inflation_radius, self.cost_scaling)
        self.version = 0  # +1 at every update() that changed a cost
        self._changed_at = stack.changed_at[b, i]  # version per cell
        self._changed_at[...] = 0
        # [version, y0, y1, x0, x1]: a window holding every cell that version changed;
        # merged windows carry the newest version among them (a superset for older ones)
        self._windows: list[list[int]] = []
        stack.register(self)

    # --- layers ----------------------------------------------------------------

    @property
    def shape(self) -> tuple[int, int]:
        return self.frame.shape

    def lethal(self) -> np.ndarray:
        """Combined lethal mask: static or sensed."""
        return self.static_lethal | self.sensed

    def _costs(self, lethal: np.ndarray, unknown: np.ndarray) -> np.ndarray:
        cost = inflate(
            lethal, self.resolution, self.inscribed_radius, self.inflation_radius,
            self.cost_scaling,
        )
        # InflationLayer (inflate_unknown false): unknown keeps NO_INFORMATION unless
        # the inflated cost there is inscribed or lethal
        cost[unknown & (cost < INSCRIBED)] = NO_INFORMATION
        return cost

    def clear_sensed(self) -> None:
        """move_base's "clear costmap" recovery: forget every sensed obstacle."""
        self.sensed[:] = False

    def update(self, window: tuple[int, int, int, int] | None = None) -> np.ndarray:
        """Recompute the inflated cost after layer changes.

        window: (y_min, y_max, x_min, x_max), inclusive: the caller knows that the
        sensed layer changed only there since the last update (the obstacle-layer
        kernel reports it), so only there is it compared; default the whole grid.
        Returns the flat indices (``iy * width + ix``, int64, ascending) of the cells
        whose ``cost`` changed since the last update. A consumer that does not see
        every update() (several planners on one costmap, or update() called elsewhere)
        should keep ``version`` and ask ``changed_since`` instead.
        """
        h, w = self.shape
        wy0, wy1, wx0, wx1 = (0, h - 1, 0, w - 1) if window is None else window
        wy0, wx0 = max(int(wy0), 0), max(int(wx0), 0)
        wy1, wx1 = min(int(wy1), h - 1) + 1, min(int(wx1), w - 1) + 1
        if wy1 <= wy0 or wx1 <= wx0:
            return np.empty(0, dtype=np.int64)
        part = (slice(wy0, wy1), slice(wx0, wx1))
        lethal_part = self.static_lethal[part] | self.sensed[part]
        diff = lethal_part != self._lethal[part]
        if not diff.any():
            return np.empty(0, dtype=np.int64)
        ys, xs = np.nonzero(diff)
        ys, xs = ys + wy0, xs + wx0
        self._lethal[part] = lethal_part
        self._column_ok[...] = 0  # the stack's kernel recomputes its column distances
        lethal = self._lethal
        p = self.pad
        # cells whose cost can change ...
        y0, y1 = max(int(ys.min()) - p, 0), min(int(ys.max()) + p + 1, h)
        x0, x1 = max(int(xs.min()) - p, 0), min(int(xs.max()) + p + 1, w)
        # ... and the lethal cells that can influence them
        oy0, oy1 = max(y0 - p, 0), min(y1 + p, h)
        ox0, ox1 = max(x0 - p, 0), min(x1 + p, w)
        sub = self._costs(lethal[oy0:oy1, ox0:ox1], self.unknown[oy0:oy1, ox0:ox1])
        new = sub[y0 - oy0 : y1 - oy0, x0 - ox0 : x1 - ox0]
        old = self.cost[y0:y1, x0:x1]
        cy, cx = np.nonzero(new != old)
        old[...] = new
        idx = (cy + y0).astype(np.int64) * w + (cx + x0)
        if idx.size:
            self.version += 1
            self._changed_at.flat[idx] = self.version
            self._note_change(y0, y1, x0, x1)
        return idx

    def _note_change(self, y0: int, y1: int, x0: int, x1: int) -> None:
        """The current version changed cells only in [y0, y1) x [x0, x1)."""
        self._windows.append([self.version, y0, y1, x0, x1])
        if len(self._windows) > MAX_WINDOWS:  # the older half as one window
            old, keep = self._windows[:MAX_WINDOWS // 2], self._windows[MAX_WINDOWS // 2:]
            merged = [max(w[0] for w in old), min(w[1] for w in old), max(w[2] for w in old),
                      min(w[3] for w in old), max(w[4] for w in old)]
            self._windows = [merged, *keep]

    def changed_since(self, version: int) -> np.ndarray:
        """Flat indices (ascending) of the cells whose cost changed after ``version``:
        searched only within the windows of the versions since."""
        after = [w for w in self._windows if w[0] > version]
        if not after:
            return np.empty(0, dtype=np.int64)
        y0, y1 = min(w[1] for w in after), max(w[2] for w in after)
        x0, x1 = min(w[3] for w in after), max(w[4] for w in after)
        iy, ix = np.nonzero(self._changed_at[y0:y1, x0:x1] > version)
        return (iy + y0).astype(np.int64) * self.shape[1] + (ix + x0)

    # --- queries ---------------------------------------------------------------

    def traversal_cost(self) -> np.ndarray:
        """``step_cost(self.cost)``: the planner's per-cell cost."""
        return step_cost(self.cost)

    def cost_at(self, x, y):
        """Cost at world (x, y); NO_INFORMATION off the grid."""
        f = self.frame
        ox, oy, yaw = f.origin
        dx, dy = np.asarray(x, np.float64) - ox, np.asarray(y, np.float64) - oy
        if yaw != 0.0:  # the general case of GridFrame.cell_of
            c, s = math.cos(yaw), math.sin(yaw)
            dx, dy = c * dx + s * dy, -s * dx + c * dy
        ix = np.floor(dx / f.resolution).astype(np.int64)
        iy = np.floor(dy / f.resolution).astype(np.int64)
        h, w = f.height, f.width
        ok = (ix >= 0) & (ix < w) & (iy >= 0) & (iy < h)
        v = self.cost.ravel()[np.where(ok, iy * w + ix, 0)]
        return np.where(ok, v, NO_INFORMATION)

    def cost_at_point(self, x: float, y: float) -> int:
        """cost_at for one point, in plain Python (the controller asks once a step)."""
        f = self.frame
        ox, oy, yaw = f.origin
        dx, dy = float(x) - ox, float(y) - oy
        if yaw != 0.0:
            c, s = math.cos(yaw), math.sin(yaw)
            dx, dy = c * dx + s * dy, -s * dx + c * dy
        ix, iy = math.floor(dx / f.resolution), math.floor(dy / f.resolution)
        if 0 <= ix < f.width and 0 <= iy < f.height:
            return int(self.cost[iy, ix])
        return NO_INFORMATION

    def is_lethal_at(self, x, y):
        """True where world (x, y) lies in a static or sensed obstacle cell, or off the grid.

        Reads the layers directly, so it reflects marks not yet passed to update().
        """
        ix, iy = self.frame.cell_of(x, y)
        ok = self.frame.inside(ix, iy)
        h, w = self.shape
        iy, ix = np.clip(iy, 0, h - 1), np.clip(ix, 0, w - 1)
        v = self.static_lethal[iy, ix] | self.sensed[iy, ix]
        return np.where(ok, v, True)
