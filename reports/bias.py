"""Finding (c): scenario three's runs stick to the poorer resource A in about half.

Thesis 4.3: "a bundle of poorly performing runs with a low resource collection rate
which consists of about half of all runs ... probably results from the robots
finding resource A and then sticking to it"; 4.4: "a tendency of the robots to
collect from resource A". Judged by the share of runs that deliver more often from
A (the lowest quality) than from B (the highest): it holds when that share lies in
A_RUN_SHARE. Beside it, not judged: the time share of robot positions within
NEAR_M of each resource's disc, and the best two-group split of the runs' totals.
"""

from __future__ import annotations

import numpy as np

from taiphero.reports.density import Place
from taiphero.reports.tables import fmt

A_RUN_SHARE = (30.0, 70.0)  # % of runs: "about half"
NEAR_M = 0.5  # beyond a resource's radius, for the position time share


def deliveries(run, resources: list[Place]) -> dict[str, float]:
    """Deliveries per resource: from events.csv, else from summary.json's quality."""
    if run.has("events.csv"):
        ev = run.events()
        d = ev[ev["event"] == "delivered"]
        return {r.name: float((d["resource"].astype(str) == r.name).sum()) for r in resources}
    by = run.summary().get("collected_by_resource", {})
    return {r.name: by.get(r.name, 0.0) / r.quality for r in resources}


def two_groups(values) -> dict | None:
    """The split of the sorted values into a lower and an upper group with the least
    within-group sum of squares (1-D two-means): lower group size, its largest value,
    the upper group's smallest, and the share of the variance the split explains."""
    v = np.sort(np.asarray(values, dtype=np.float64))
    if len(v) < 2 or np.ptp(v) == 0:
        return None
    best = None
    for k in range(1, len(v)):
        lo, hi = v[:k], v[k:]
        within = ((lo - lo.mean()) ** 2).sum() + ((hi - hi.mean()) ** 2).sum()
        if best is None or within < best[0]:
            best = (within, k)
    within, k = best
    return {"lower": k, "runs": len(v), "lower max": float(v[k - 1]),
            "upper min": float(v[k]),
            "explained": float(1.0 - within / ((v - v.mean()) ** 2).sum())}


def near_share(trajectories, place: Place, near_m: float = NEAR_M) -> float:
    """Share of the robot position samples within the place's radius + near_m."""
    n = hits = 0
    for traj in trajectories:
        d = np.hypot(traj["x"].to_numpy() - place.x, traj["y"].to_numpy() - place.y)
        n += len(d)
        hits += int((d <= place.radius + near_m).sum())
    return hits / n if n else float("nan")


def poor_resource_bias(runs, resources: list[Place] | None, totals=None) -> dict:
    """(c) scenario three: runs sticking to A. totals: the runs' total collected."""
    from taiphero.reports.findings import finding

    lines, verdicts = [], []
    if runs and resources and len(resources) >= 2:
        poor = min(resources, key=lambda r: r.quality)
        rich = max(resources, key=lambda r: r.quality)
        counts = [deliveries(run, resources) for run in runs]
        n_poor = sum(c[poor.name] for c in counts)
        n_rich = sum(c[rich.name] for c in counts)
        lines.append(f"deliveries from {poor.name} (q {poor.quality:g}): {n_poor:g}, from "
                     f"{rich.name} (q {rich.quality:g}): {n_rich:g} over {len(runs)} runs")
        mostly = sum(c[poor.name] > c[rich.name] for c in counts)
        some = sum(c[poor.name] + c[rich.name] > 0 for c in counts)
        share = 100.0 * mostly / len(runs)
        lo, hi = A_RUN_SHARE
        ok = lo <= share <= hi
        if some:  # with no delivery at all there is nothing to stick to
            verdicts.append(ok)
        verdict = (f"{'holds' if ok else 'does not hold'} (between {lo:g} and {hi:g} %)"
                   if some else "cannot be judged (no deliveries)")
        lines.append(f"runs with more deliveries from {poor.name} than from {rich.name}: "
                     f"{mostly} of {len(runs)} ({share:.0f} %; {some} delivered at all) - "
                     + verdict)
        traced = [run.trajectory() for run in runs if run.has("trajectory.csv")]
        if traced:
            a, b = near_share(traced, poor), near_share(traced, rich)
            lines.append(f"robot time within {NEAR_M:g} m of {poor.name}'s disc: "
                         f"{100 * a:.1f} %, of {rich.name}'s: {100 * b:.1f} % "
                         f"({len(traced)} runs)")
        split = two_groups(totals) if totals is not None else None
        if split is not None:
            lines.append(f"totals split best into {split['lower']} lower runs (up to "
                         f"{fmt(split['lower max'])}) and {split['runs'] - split['lower']} "
                         f"upper (from {fmt(split['upper min'])}), the split explaining "
                         f"{100 * split['explained']:.0f} % of the variance (the thesis: a "
                         "lower half below about 1000)")
    return finding("c", "Scenario three: about half the runs stick to the poorer resource A",
                    "For scenario three there is a bundle of poorly performing runs with a "
                    "low resource collection rate which consists of about half of all runs "
                    "... probably results from the robots finding resource A and then "
                    "sticking to it (4.3); So clearly there is a tendency of the robots to "
                    "collect from resource A (4.4)", lines, verdicts)
