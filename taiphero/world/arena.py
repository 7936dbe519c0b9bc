"""The static world of a scenario: its occupancy map, with home and resources checked.

A scenario names a ROS map or gives wall segments; either way the result is one
OccupancyMap (taiphero.core.maps) whose grid the pheromone maps share (thesis 2.2:
same size, resolution and origin as the environment map).
"""

from __future__ import annotations

from taiphero.core.config import Scenario
from taiphero.core.errors import InputError
from taiphero.core.maps import OccupancyMap, load_ros_map, mark_outside_unknown, rasterize_walls


def scenario_map(scenario: Scenario) -> OccupancyMap:
    """The occupancy map of a scenario; home and every resource must lie in free cells.

    Rasterized arenas mark everything not reachable from home as unknown, as a
    SLAM map of the arena would show it.
    """
    cfg = scenario.map
    if cfg.yaml is not None:
        occ = load_ros_map(cfg.yaml)
    else:
        try:
            occ = rasterize_walls(cfg.walls, cfg.resolution, cfg.wall_thickness)
            occ = mark_outside_unknown(occ, scenario.home.x, scenario.home.y, field="home")
        except InputError as e:
            raise InputError(scenario.source, e.field, e.message) from None
    places = [("home", scenario.home.x, scenario.home.y)]
    places += [(f"resources.{i}", r.x, r.y) for i, r in enumerate(scenario.resources)]
    for key, x, y in places:
        if not bool(occ.frame.inside(*occ.frame.cell_of(x, y))):
            raise InputError(scenario.source, key, f"({x:g}, {y:g}) is outside the map")
        if not bool(occ.is_free_at(x, y)):
            raise InputError(scenario.source, key,
                             f"({x:g}, {y:g}) is not in a free cell of the map")
    check_reachable(scenario, occ)
    return occ


def check_reachable(scenario: Scenario, occ: OccupancyMap, field: str | None = None,
                    which: str = "") -> None:
    """A robot (half its width, taiphero.core.robot.HALF_WIDTH) must fit at home, and from there
    reach some point of every resource patch through cells it fits in. field and which
    name another map than the scenario's own: the key to blame, and words for the map."""
    import numpy as np

    from taiphero.core.reach import EIGHT, fit_regions
    from taiphero.core.robot import HALF_WIDTH

    frame = occ.frame
    _, labels = fit_regions(occ.free_mask(), frame.resolution, HALF_WIDTH, EIGHT)
    room = labels > 0
    home = scenario.home
    ys, xs = np.nonzero(room)
    cx, cy = frame.cell_center(xs, ys)
    at_home = np.hypot(cx - home.x, cy - home.y) <= max(home.radius, frame.resolution)
    if not at_home.any():
        raise InputError(scenario.source, field or "home", f"({home.x:g}, {home.y:g}) is too "
                         f"close to a wall for a robot ({HALF_WIDTH} m half width){which}")
    reach = set(labels[ys[at_home], xs[at_home]].tolist())
    for i, r in enumerate(scenario.resources):
        on = np.hypot(cx - r.x, cy - r.y) <= max(r.radius, frame.resolution)
        if not on.any() or not reach & set(labels[ys[on], xs[on]].tolist()):
            raise InputError(scenario.source, field or f"resources.{i}",
                             f"resource {r.name} at ({r.x:g}, {r.y:g}) cannot be reached from "
                             f"home by a robot{which}")
