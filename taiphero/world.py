"""The static world of a scenario: its occupancy map, with home and resources checked.

A scenario names a ROS map or gives wall segments; either way the result is one
OccupancyMap (taiphero.maps) whose grid the pheromone maps share (thesis 2.2:
same size, resolution and origin as the environment map).
"""

from __future__ import annotations

from taiphero.config import Scenario
from taiphero.errors import InputError
from taiphero.maps import OccupancyMap, load_ros_map, mark_outside_unknown, rasterize_walls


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
    _check_reachable(scenario, occ)
    return occ


def _check_reachable(scenario: Scenario, occ: OccupancyMap) -> None:
    """A robot (half its width, physics.ROBOT_RADIUS) must fit at home, and from there
    reach some point of every resource patch through cells it fits in."""
    import numpy as np
    from scipy import ndimage

    from taiphero.physics import ROBOT_RADIUS

    frame = occ.frame
    room = ndimage.distance_transform_edt(occ.free_mask()) * frame.resolution > ROBOT_RADIUS
    labels, _ = ndimage.label(room, structure=np.ones((3, 3)))
    home = scenario.home
    ys, xs = np.nonzero(room)
    cx, cy = frame.cell_center(xs, ys)
    at_home = np.hypot(cx - home.x, cy - home.y) <= max(home.radius, frame.resolution)
    if not at_home.any():
        raise InputError(scenario.source, "home", f"({home.x:g}, {home.y:g}) is too close "
                         f"to a wall for a robot ({ROBOT_RADIUS} m half width)")
    reach = set(labels[ys[at_home], xs[at_home]].tolist())
    for i, r in enumerate(scenario.resources):
        on = np.hypot(cx - r.x, cy - r.y) <= max(r.radius, frame.resolution)
        if not on.any() or not reach & set(labels[ys[on], xs[on]].tolist()):
            raise InputError(scenario.source, f"resources.{i}",
                             f"({r.x:g}, {r.y:g}) cannot be reached from home by a robot")


def robots_map(scenario: Scenario, true_map: OccupancyMap) -> OccupancyMap:
    """The map the robots know: the true one, or with localization.recorded_map the map
    a simulated mapping tour from home recorded (slightly wrong, as the thesis's
    gmapping map). As in the thesis, an arena has one recorded map that every run
    uses: the tour's seed is localization.map_seed."""
    if not scenario.localization.recorded_map:
        return true_map
    tour_seed = scenario.localization.map_seed
    home = (scenario.home.x, scenario.home.y)
    key = (true_map.data.tobytes(), true_map.frame, home, tour_seed)
    if key not in _RECORDED:
        from taiphero.mapping import mapping_tour

        _RECORDED.clear()  # one arena at a time: a process runs one condition's worlds
        _RECORDED[key] = mapping_tour(true_map, home, seed=tour_seed)[0]
    return _RECORDED[key]


_RECORDED: dict = {}  # the recorded map of the arena last asked for
