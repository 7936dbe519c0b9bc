"""Figures 4.8-4.10 as the thesis draws them: every run's paths as small multiples.

Each run is a 2 x 2 block of small map panels, one per quarter of the experiment
(top left the first quarter, then along the rows), one colour per robot, the blocks
in seed order on a grid of BLOCKS_WIDE_MAX blocks a row at most. The figure is
WIDTH_PX wide; its height follows the number of runs and the map's aspect
(paths_size).
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.patches import Circle  # noqa: E402

from taiphero.core.maps import OccupancyMap  # noqa: E402
from taiphero.reports.density import Place  # noqa: E402

WIDTH_PX = 1400
BLOCKS_WIDE_MAX = 6
DPI = 100
TOP_PX, BOTTOM_PX, LABEL_PX, GAP_PX = 50, 30, 14, 10


def layout(n_runs: int) -> tuple[int, int]:
    """(blocks per row, rows of blocks)."""
    wide = max(1, min(BLOCKS_WIDE_MAX, math.ceil(math.sqrt(max(n_runs, 1)))))
    return wide, max(1, math.ceil(n_runs / wide))


def _panel_px(occ: OccupancyMap, n_runs: int) -> tuple[float, float]:
    wide, _ = layout(n_runs)
    pw = (WIDTH_PX - GAP_PX * (wide + 1)) / (2 * wide)
    return pw, pw * occ.frame.height / occ.frame.width


def paths_size(occ: OccupancyMap, n_runs: int) -> tuple[int, int]:
    """(width, height) in pixels of the figure for n_runs runs on this map."""
    _, rows = layout(n_runs)
    _, ph = _panel_px(occ, n_runs)
    return WIDTH_PX, int(round(TOP_PX + BOTTOM_PX + rows * (2 * ph + LABEL_PX + GAP_PX)))


def _extent(occ: OccupancyMap) -> tuple[float, float, float, float]:
    ox, oy, _ = occ.frame.origin
    w, h = occ.frame.size_m
    return ox, ox + w, oy, oy + h


def _panel(ax, occ, image, home, resources) -> None:
    ax.imshow(image, cmap="gray", vmin=0, vmax=1, origin="lower", extent=_extent(occ),
              interpolation="nearest")
    f = occ.frame
    ox, oy, _ = f.origin

    def at(p):
        cx, cy = f.world_to_cell(p.x, p.y)
        return ox + float(cx) * f.resolution, oy + float(cy) * f.resolution

    ax.plot(*at(home), "x", color="red", ms=4, mew=1.2)
    for r in resources:
        ax.add_patch(Circle(at(r), r.radius, fill=False, ec="lime", lw=0.8))
    ax.set_xticks([])
    ax.set_yticks([])
    ax.set_xlim(*_extent(occ)[:2])
    ax.set_ylim(*_extent(occ)[2:])


def paths_grid(number: str, name: str, occ: OccupancyMap, home: Place,
               resources: list[Place], runs: list[tuple[int, object]], duration: float,
               path: Path) -> Path:
    """runs: (seed, trajectory frame) in the order drawn."""
    width, height = paths_size(occ, len(runs))
    fig = Figure(figsize=(width / DPI, height / DPI), dpi=DPI)
    wide, _ = layout(len(runs))
    pw, ph = _panel_px(occ, len(runs))
    image = np.where(occ.unknown_mask(), 0.8, np.where(occ.occupied_mask(), 0.1, 1.0))
    f = occ.frame
    ox, oy, _ = f.origin
    colours = matplotlib.colormaps["tab10"]
    robots_seen: set = set()
    for k, (seed, traj) in enumerate(runs):
        bx, by = k % wide, k // wide
        left = GAP_PX + bx * (2 * pw + GAP_PX)
        top = TOP_PX + by * (2 * ph + LABEL_PX + GAP_PX) + LABEL_PX
        fig.text(left / width, 1 - (top - 2) / height, f"run {seed}", fontsize=8,
                 va="bottom", ha="left")
        robots = sorted(traj["robot"].unique())
        robots_seen.update(robots)
        for q in range(4):
            x0 = left + (q % 2) * pw
            y0 = top + (q // 2 + 1) * ph
            ax = fig.add_axes((x0 / width, 1 - y0 / height, pw / width, ph / height))
            _panel(ax, occ, image, home, resources)
            lo, hi = q * duration / 4, (q + 1) * duration / 4
            part = traj[(traj["t"] >= lo) & (traj["t"] <= hi)]
            for i, robot in enumerate(robots):
                r = part[part["robot"] == robot]
                cx, cy = f.world_to_cell(r["x"].to_numpy(), r["y"].to_numpy())
                ax.plot(ox + cx * f.resolution, oy + cy * f.resolution, color=colours(i % 10),
                        lw=0.6)
    handles = [Line2D([], [], color=colours(i % 10), label=f"robot {robot}")
               for i, robot in enumerate(sorted(robots_seen))]
    if handles:
        fig.legend(handles=handles, loc="lower center", ncol=len(handles), fontsize=9,
                   frameon=False)
    fig.suptitle(f"Figure {number}: paths of all {len(runs)} runs in scenario {name}; each "
                 f"block one run, its quarters {duration / 4 / 60:.3g} min each (top left "
                 "first, along the rows)", fontsize=11, y=1 - 12 / height, va="top")
    fig.savefig(path, dpi=DPI, format="png")
    return path
