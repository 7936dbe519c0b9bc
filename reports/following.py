"""Finding (d): robots following the pheromone trail the wrong way, toward home.

Thesis 4.4: "the robots might be turning around while following the pheromone path
and return to the home location ... no quantitative analysis was conducted". Here,
from trajectory.csv (1 Hz, true x, y and the FSM state): each robot's geodesic
distance to home over the map's free cells (taiphero.reports.density's 8-connected
geodesic; a sample off the free cells takes its nearest free cell's distance). A
*follow step* is a pair of consecutive samples of one robot (at most MAX_GAP_S
apart) both in the follow-pheromone state; it moves toward home when the distance
drops by more than MOVE_EPS_M. A *follow episode* is a maximal run of consecutive
follow samples (at least two); it ends closer to home when its last sample is more
than MOVE_EPS_M nearer home than its first.

The share judged counts only the episodes that begin away from home: beyond home's
disc plus EXCLUDE_MARGIN_M (the margin finding (b2) leaves out around it). A robot
that delivers stands at home's centre and, seeing the trail's end there, follows it
out: such an episode cannot end closer to home, nor be the thesis's robot "turning
around ... and return[ing] to the home location", and in the reproduction they were
six in seven of all episodes (README, finding (d)).
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
from scipy import ndimage

from taiphero.core.gridgraph import geodesic
from taiphero.core.maps import OccupancyMap
from taiphero.foraging.controller import State
from taiphero.reports.density import Place
from taiphero.reports.gradient import EXCLUDE_MARGIN_M, place_cell

FOLLOW = State.FOLLOW.value
MOVE_EPS_M = 0.05  # one cell of the built-in maps: smaller changes are no move
MAX_GAP_S = 1.5
WRONG_WAY_SHARE = 0.10  # (d) holds: at least 10 % of follow episodes end closer to home
COUNTS = ("steps", "toward", "away", "episodes", "from_home", "closer")


def home_distance(occ: OccupancyMap, home: Place) -> np.ndarray:
    """Geodesic distance (m) to home of every cell; off the free cells, the nearest free
    cell's; inf where home cannot be reached."""
    free = occ.free_mask()
    d = geodesic(free, occ.frame.resolution, place_cell(occ, home))
    _, (iy, ix) = ndimage.distance_transform_edt(~free, return_indices=True)
    return d[iy, ix]


def follow_motion(traj: pd.DataFrame, dist: np.ndarray, occ: OccupancyMap,
                  home: Place | None = None) -> dict:
    """Counts over one run: steps, steps toward / away from home, episodes, the episodes
    that begin within home's radius + EXCLUDE_MARGIN_M of its centre (none without
    `home`), and of the others those ending closer to home."""
    f = occ.frame
    out = dict.fromkeys(COUNTS, 0)
    for _, r in traj.sort_values(["robot", "t"], kind="stable").groupby("robot"):
        t = r["t"].to_numpy(np.float64)
        x, y = r["x"].to_numpy(np.float64), r["y"].to_numpy(np.float64)
        ix, iy = f.cell_of(x, y)
        ix, iy = np.clip(ix, 0, f.width - 1), np.clip(iy, 0, f.height - 1)
        d = dist[iy, ix]
        follow = (r["state"] == FOLLOW).to_numpy()
        step = follow[:-1] & follow[1:] & (np.diff(t) <= MAX_GAP_S)
        change = np.diff(d)
        out["steps"] += int(step.sum())
        out["toward"] += int((step & (change < -MOVE_EPS_M)).sum())
        out["away"] += int((step & (change > MOVE_EPS_M)).sum())
        # episodes: maximal runs of steps
        edges = np.diff(np.concatenate([[0], step.astype(np.int8), [0]]))
        for a, b in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1), strict=True):
            out["episodes"] += 1
            if home is not None and math.hypot(x[a] - home.x, y[a] - home.y) \
                    <= home.radius + EXCLUDE_MARGIN_M:
                out["from_home"] += 1
            else:
                out["closer"] += int(d[b] < d[a] - MOVE_EPS_M)
    return out


def _pct(a, b) -> str:
    return f"{100.0 * a / b:.1f} %" if b else "n/a"


def wrong_way(runs_by_scenario: dict, places_by_scenario: dict) -> dict:
    """(d) per scenario: runs_by_scenario: scenario -> runs with trajectory.csv and
    map.yaml; places_by_scenario: scenario -> (home, resources)."""
    from taiphero.reports.findings import finding

    lines, verdicts = [], []
    for name, runs in runs_by_scenario.items():
        if not runs or name not in places_by_scenario:
            continue
        home, resources = places_by_scenario[name]
        occ = runs[0].map()
        dist = home_distance(occ, home)
        total = dict.fromkeys(COUNTS, 0)
        for run in runs:
            for k, v in follow_motion(run.trajectory(), dist, occ, home).items():
                total[k] += v
        judged = len(resources) == 1  # the thesis says it of scenario one (and two)
        away = total["episodes"] - total["from_home"]
        share = total["closer"] / away if away else None
        ok = None if share is None else share >= WRONG_WAY_SHARE
        if judged and ok is not None:
            verdicts.append(ok)
        verdict = ("cannot be judged (no follow episodes away from home)" if ok is None else
                   ("holds" if ok else "does not hold")
                   + f" (at least {100 * WRONG_WAY_SHARE:g} % of the episodes judged)")
        lines.append(
            f"scenario {name}: {total['steps']} s following pheromone over {len(runs)} runs, "
            f"{_pct(total['toward'], total['steps'])} of it moving toward home, "
            f"{_pct(total['away'], total['steps'])} away; of {total['episodes']} follow "
            f"episodes {total['from_home']} begin at home, and {total['closer']} of the "
            f"{away} others ({_pct(total['closer'], away)}) end closer to home than they "
            "began - "
            + (verdict if judged else "not judged: two resources"))
    if lines:
        lines.insert(0, f"geodesic distance to home at 1 Hz; a move counts beyond "
                     f"{MOVE_EPS_M:g} m; an episode is a robot's unbroken follow-pheromone "
                     f"span; one that begins within home's radius + {EXCLUDE_MARGIN_M:g} m "
                     "(a robot leaving home along the trail) cannot end closer to home and "
                     "is not judged")
    return finding("d", "Robots follow the trail the wrong way, back toward home",
                    "The first is that the robots might be turning around while following "
                    "the pheromone path and return to the home location. ... While examining "
                    "some sample runs this behavior could certainly be observed but no "
                    "quantitative analysis was conducted (4.4)", lines, verdicts)
