"""Finding (b2): along the home-resource path, density grows toward home.

Thesis 4.4 (fig. 4.5): "there is an area of higher density on this path which
gravitates towards the home location". The path corridor is the free cells whose
geodesic detour over the shortest home-resource path (geodesic from home + geodesic
to the resource - the shortest length) is at most CORRIDOR_SLACK_M; each corridor
cell's place along the path is s = geodesic from home / (from home + to resource),
0 at home, 1 at the resource. The discs of home and the resource, their radius plus
EXCLUDE_MARGIN_M, are left out (the robots wait at home and stop at the resource).
Robot positions (trajectory.csv, true x, y, once a second, all runs: counts per
cell, not smoothed) and pheromone (the sum of every snapshot of every run) are
judged separately: their mean per cell in the home half (s < 0.5) against the
resource half, with a 95 % bootstrap interval of that ratio over the runs (each run's
two halves resampled together), and Spearman's rank correlation of the mean per cell
in BINS bins with s (negative: growing toward home); each bin's mean is printed too,
so that a trail dense at both ends (converging on home and on the resource) shows as
such.
"""

from __future__ import annotations

import numpy as np
from scipy import stats

from taiphero.core.gridgraph import geodesic
from taiphero.core.maps import OccupancyMap
from taiphero.reports.bootstrap import sum_ratio_interval
from taiphero.reports.density import Place, nearest_free

CORRIDOR_SLACK_M = 1.0
EXCLUDE_MARGIN_M = 0.5
BINS = 10
TOWARD_HOME_RATIO = 1.2  # (b2) holds: home half at least 1.2 x the resource half per cell


def place_cell(occ: OccupancyMap, p: Place) -> tuple[int, int]:
    f = occ.frame
    ix, iy = f.cell_of(p.x, p.y)
    return nearest_free(occ.free_mask(), (int(np.clip(iy, 0, f.height - 1)),
                                           int(np.clip(ix, 0, f.width - 1))))


def path_coordinates(occ: OccupancyMap, home: Place, resource: Place,
                     slack_m: float = CORRIDOR_SLACK_M, margin_m: float = EXCLUDE_MARGIN_M
                     ) -> tuple[np.ndarray, np.ndarray] | None:
    """(corridor cells less the two discs, s per cell in [0, 1]); None when the resource
    cannot be reached from home."""
    f, free = occ.frame, occ.free_mask()
    from_home = geodesic(free, f.resolution, place_cell(occ, home))
    to_res = geodesic(free, f.resolution, place_cell(occ, resource))
    length = from_home[place_cell(occ, resource)]
    if not np.isfinite(length):
        return None
    detour = from_home + to_res
    corridor = free & np.isfinite(detour) & (detour <= length + slack_m)
    cx, cy = np.meshgrid(np.arange(f.width) + 0.5, np.arange(f.height) + 0.5)
    x, y = f.cell_to_world(cx, cy)
    for p in (home, resource):
        corridor &= np.hypot(x - p.x, y - p.y) > p.radius + margin_m
    with np.errstate(invalid="ignore", divide="ignore"):
        s = np.where(corridor, from_home / np.where(corridor, detour, 1.0), np.nan)
    return corridor, s


def position_counts(trajectories, occ: OccupancyMap) -> np.ndarray:
    """Robot samples per cell (true x, y at whole seconds) over the trajectories."""
    f = occ.frame
    counts = np.zeros(f.shape)
    for traj in trajectories:
        t = traj["t"].to_numpy(np.float64)
        keep = np.abs(t - np.rint(t)) < 1e-6
        ix, iy = f.cell_of(traj["x"].to_numpy()[keep], traj["y"].to_numpy()[keep])
        ok = (ix >= 0) & (ix < f.width) & (iy >= 0) & (iy < f.height)
        np.add.at(counts, (iy[ok], ix[ok]), 1.0)
    return counts


def halves(corridor: np.ndarray, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The corridor's home half (s < 0.5) and resource half, as masks."""
    return corridor & (s < 0.5), corridor & (s >= 0.5)


def toward_home(values: np.ndarray, corridor: np.ndarray, s: np.ndarray) -> dict:
    """home half mean, resource half mean, their ratio, and the Spearman correlation of
    the per-bin means with s (nan where undefined)."""
    home_half, res_half = halves(corridor, s)
    h = float(values[home_half].mean()) if home_half.any() else float("nan")
    r = float(values[res_half].mean()) if res_half.any() else float("nan")
    ratio = h / r if r > 0 else (float("inf") if h > 0 else float("nan"))
    edges = np.linspace(0.0, 1.0, BINS + 1)
    by_bin = []  # each bin's mean per cell (nan where the bin holds no cell)
    for lo, hi in zip(edges[:-1], edges[1:], strict=True):
        cells = corridor & (s >= lo) & ((s < hi) | (hi == 1.0))
        by_bin.append(float(values[cells].mean()) if cells.any() else float("nan"))
    centres = [0.5 * (lo + hi) for lo, hi, v in zip(edges[:-1], edges[1:], by_bin,
                                                    strict=True) if v == v]
    means = [v for v in by_bin if v == v]
    rho = float("nan")
    if len(means) >= 3 and np.ptp(means) > 0:
        rho = float(stats.spearmanr(centres, means).statistic)
    return {"home": h, "resource": r, "ratio": ratio, "rho": rho, "bins": by_bin}


def halves_by_run(per_run, corridor: np.ndarray, s: np.ndarray) -> tuple[list, list]:
    """Each run's mean per cell on the home half and on the resource half: their sums
    over the runs are the pooled halves' means (the pooled values are the runs' sum)."""
    home_half, res_half = halves(corridor, s)
    if not (home_half.any() and res_half.any()):
        return [], []
    return ([float(v[home_half].mean()) for v in per_run],
            [float(v[res_half].mean()) for v in per_run])


def _line(name, res, kind, got, ci) -> tuple[str, bool | None]:
    ok = bool(got["ratio"] >= TOWARD_HOME_RATIO) if np.isfinite(got["home"]) and \
        np.isfinite(got["resource"]) and got["ratio"] == got["ratio"] else None
    verdict = {True: "holds", False: "does not hold", None: "cannot be judged"}[ok]
    tenths = ", ".join("none" if v != v else f"{v:.3g}" for v in got["bins"])
    return (f"scenario {name}, home to {res.name}, {kind}: mean per cell {got['home']:.3g} "
            f"on the home half of the path, {got['resource']:.3g} on the resource half "
            f"({got['ratio']:.2f} x; {_ci(ci)}), rank correlation with the distance along the path "
            f"{got['rho']:.2f}; by {BINS} equal parts of the path from home: {tenths} "
            f"- {verdict} (home half at least {TOWARD_HOME_RATIO:g} x)"), ok


def _ci(ci) -> str:
    return "95 % interval over the runs " + (f"{ci[0]:.2f}-{ci[1]:.2f}" if ci else "not defined")


def density_toward_home(densities: dict, trajectories: dict) -> dict:
    """(b2) per single-resource scenario, positions and pheromone separately.
    densities: scenario -> (occ, home, resources, pheromone, positions, each run's
    pheromone sum); trajectories: scenario -> list of trajectory frames."""
    from taiphero.reports.findings import finding

    lines, verdicts = [], []
    for name, (occ, home, resources, pher, _, pher_runs) in densities.items():
        judged = len(resources) == 1  # the thesis says it of scenarios one and two
        kinds = []  # (kind, pooled values, each run's values), for every resource
        if trajectories.get(name):
            runs = [position_counts([traj], occ) for traj in trajectories[name]]
            kinds.append(("robot positions", sum(runs), runs))
        if pher is not None:
            kinds.append(("pheromone", pher, pher_runs))
        for res in resources:
            got = path_coordinates(occ, home, res)
            if got is None:
                lines.append(f"scenario {name}: {res.name} cannot be reached from home")
                continue
            corridor, s = got
            for kind, values, per_run in kinds:
                ci = sum_ratio_interval(*halves_by_run(per_run, corridor, s))
                line, ok = _line(name, res, kind, toward_home(values, corridor, s), ci)
                if judged and ok is not None:
                    verdicts.append(ok)
                lines.append(line if judged else line.split(" - ")[0] + " (not judged: two "
                             "resources)")
    if lines:
        lines.insert(0, f"path corridor: free cells at most {CORRIDOR_SLACK_M:g} m of geodesic "
                     f"detour off the shortest home-resource path, home and resource discs "
                     f"(radius + {EXCLUDE_MARGIN_M:g} m) left out")
    return finding("b2", "The density along the trail grows toward home",
                    "However there is an area of higher density on this path which "
                    "gravitates towards the home location (4.4, fig. 4.5; scenario two: "
                    "the density on that path increases towards the home location)",
                    lines, verdicts)
