"""Which of the thesis's findings (chapter 4) hold in a results folder, with the numbers.

Each finding is a dict: id, title, the thesis's claim, holds (True, False, or None
when the folder lacks the runs to judge) and one line of numbers per scenario.
The thresholds are stated in each line so a reader can judge them too.
"""

from __future__ import annotations

import numpy as np

from taiphero.reports.density import Place, trail_corridor
from taiphero.reports.tables import fmt

FAR_BELOW_PCT = 50.0  # "far above": the pheromone median under half the baseline's
TRAIL_RATIO = 2.0  # a trail: density along the path at least twice that elsewhere


def _finding(fid, title, thesis, lines, verdicts) -> dict:
    holds = None if not verdicts else all(verdicts)
    return {"id": fid, "title": title, "thesis": thesis, "holds": holds,
            "lines": lines or ["no runs to judge this by"]}


def baseline_far_above(tables: dict) -> dict:
    """(a) Table 4.1: the baseline outperforms the pheromone runs in median and both
    quartiles."""
    lines, verdicts = [], []
    for row in tables["4.1 total collected"]:
        if not row["runs"] or not row["baseline runs"]:
            continue
        pct = row["% of baseline"]
        below = row["total q3"] < row["baseline q1"]
        ok = pct is not None and pct < FAR_BELOW_PCT and below
        verdicts.append(ok)
        lines.append(
            f"scenario {row['scenario']}: median total {fmt(row['total'])} is "
            f"{fmt(pct)} % of the baseline's {fmt(row['baseline'])} (thesis "
            f"{fmt(row['thesis %'])} %); upper quartile {fmt(row['total q3'])} "
            f"{'<' if below else '>='} the baseline's lower quartile "
            f"{fmt(row['baseline q1'])} ({row['runs']} and {row['baseline runs']} runs)"
            f" - {'holds' if ok else 'does not hold'} (under {FAR_BELOW_PCT:g} % and "
            "quartiles apart)")
    return _finding("a", "The baseline collects far more than the pheromone runs",
                    "the median, the lower quartile and the upper quartile are consistently "
                    "outperformed by the baseline run (4.1); about 23 %, 31 % and 10 % of the "
                    "baseline (4.6)", lines, verdicts)


def _mean(values: np.ndarray, mask: np.ndarray) -> float:
    return float(values[mask].mean()) if mask.any() else float("nan")


def _ratio(a: float, b: float) -> float:
    return a / b if b > 0 else (float("inf") if a > 0 else float("nan"))


def _times(ratio: float) -> str:
    return "none elsewhere" if ratio == float("inf") else f"{ratio:.1f} x"


def trail(densities: dict) -> tuple[dict, dict]:
    """(b) a trail between home and each resource: mean pheromone density within 0.5 m
    of the shortest free path against the other free cells; (b2) along the trail the
    density grows toward home. densities: scenario -> (occ, home, resources,
    pheromone density or None, position density or None)."""
    lines, verdicts, lines2, verdicts2 = [], [], [], []
    for name, (occ, home, resources, pher, pos) in densities.items():
        if pher is None:
            continue
        if not pher.max() > 0:
            verdicts.append(False)
            lines.append(f"scenario {name}: no pheromone was laid in any run - does not hold")
            continue
        free = occ.free_mask()
        for res in resources:
            got = trail_corridor(occ, home, res)
            if got is None:
                lines.append(f"scenario {name}: resource {res.name} is unreachable from home "
                             "on the map")
                continue
            corridor, along = got
            rest = free & ~corridor
            ratio = _ratio(_mean(pher, corridor), _mean(pher, rest))
            pos_ratio = _ratio(_mean(pos, corridor), _mean(pos, rest)) if pos is not None \
                else float("nan")
            judged = len(resources) == 1  # the thesis claims it of scenarios one and two
            ok = ratio >= TRAIL_RATIO
            if judged:
                verdicts.append(ok)
            lines.append(
                f"scenario {name}, home to {res.name}: mean pheromone density "
                f"{_mean(pher, corridor):.3f} within 0.5 m of the shortest path against "
                f"{_mean(pher, rest):.3f} on the other free cells, {_times(ratio)}; robot "
                f"positions {_times(pos_ratio)}"
                + (f" - {'holds' if ok else 'does not hold'} (at least {TRAIL_RATIO:g} x)"
                   if judged else " (not judged: two resources)"))
            # the trail's ends are home and the resource themselves: compare the
            # middle 80 % of the way, home half against resource half
            near_home = corridor & (along >= 0.1) & (along < 0.5)
            near_res = corridor & (along >= 0.5) & (along <= 0.9)
            h, r = _mean(pher, near_home), _mean(pher, near_res)
            if judged and np.isfinite(h) and np.isfinite(r):
                verdicts2.append(h > r)
                lines2.append(f"scenario {name}: pheromone density on the home half of the "
                              f"trail {h:.3f}, on the resource half {r:.3f} - "
                              f"{'holds' if h > r else 'does not hold'}")
    a = _finding("b", "A trail forms between home and the resource",
                 "the pheromone and position density maps for scenario one and two show a "
                 "clearly developed path between home location and resource (4.6)",
                 lines, verdicts)
    b = _finding("b2", "The density along the trail grows toward home",
                 "an area of higher density on this path which gravitates towards the home "
                 "location (4.4, scenarios one and two)", lines2, verdicts2)
    return a, b


def _deliveries(run, resources: list[Place]) -> dict[str, float]:
    """Deliveries per resource: from events.csv, else from summary.json's quality."""
    if run.has("events.csv"):
        ev = run.events()
        d = ev[ev["event"] == "delivered"]
        return {r.name: float((d["resource"].astype(str) == r.name).sum()) for r in resources}
    by = run.summary().get("collected_by_resource", {})
    return {r.name: by.get(r.name, 0.0) / r.quality for r in resources}


def poor_resource_bias(runs, resources: list[Place] | None, pos: np.ndarray | None,
                       occ=None) -> dict:
    """(c) scenario three: the robots collect from the poorer resource more often."""
    lines, verdicts = [], []
    if runs and resources and len(resources) >= 2:
        poor = min(resources, key=lambda r: r.quality)
        rich = max(resources, key=lambda r: r.quality)
        counts = [_deliveries(run, resources) for run in runs]
        n_poor = sum(c[poor.name] for c in counts)
        n_rich = sum(c[rich.name] for c in counts)
        mostly_poor = sum(c[poor.name] > c[rich.name] for c in counts)
        some = sum(c[poor.name] + c[rich.name] > 0 for c in counts)
        ok = n_poor > n_rich
        if n_poor + n_rich > 0:  # with no delivery at all there is no bias to judge
            verdicts.append(ok)
        lines.append(
            f"deliveries from {poor.name} (q {poor.quality:g}): {n_poor:g}, from {rich.name} "
            f"(q {rich.quality:g}): {n_rich:g} over {len(runs)} runs - "
            + (f"{'holds' if ok else 'does not hold'} (more from {poor.name})"
               if n_poor + n_rich > 0 else "no deliveries to judge by"))
        lines.append(f"runs with more deliveries from {poor.name} than from {rich.name}: "
                     f"{mostly_poor} of {len(runs)} ({some} delivered at all; the thesis: "
                     "about half of the runs)")
        if pos is not None and occ is not None:
            f = occ.frame
            cx, cy = np.meshgrid(np.arange(f.width) + 0.5, np.arange(f.height) + 0.5)
            x, y = f.cell_to_world(cx, cy)

            def near(r):
                return _mean(pos, np.hypot(x - r.x, y - r.y) <= r.radius + 0.5)

            lines.append(f"mean robot position density within 0.5 m of {poor.name}: "
                         f"{near(poor):.3f}, of {rich.name}: {near(rich):.3f}")
    return _finding("c", "Scenario three: a bias toward the poorer resource A",
                    "for scenario three a bias towards resource A, the lower quality one, is "
                    "visible (4.6); about half of the runs stick to it (4.3)", lines, verdicts)
