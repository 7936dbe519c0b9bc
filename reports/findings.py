"""Which of the thesis's findings (chapter 4) hold in a results folder, with the numbers.

Each finding is a dict: id, title, the thesis's own sentence, holds (True, False, or
None when the folder lacks the runs to judge) and one line of numbers per scenario.
The thresholds are constants fixed up front and stated in each line. (a) and (b)
are here; (b2) in taiphero.reports.gradient, (c) in .bias, (d) in .following.
"""

from __future__ import annotations

import numpy as np

from taiphero.reports.density import trail_corridor
from taiphero.reports.tables import fmt
from taiphero.reports.trails import TRAIL_SHARE, definition, joined_share

FAR_BELOW_PCT = 50.0  # "far above": the pheromone median under half the baseline's


def finding(fid, title, thesis, lines, verdicts) -> dict:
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
            f"{fmt(row['baseline q1'])} ({row['runs']} and {row['baseline runs']} runs; 95 % "
            f"CI of the share {fmt(row['% of baseline 95% CI'])} %)"
            f" - {'holds' if ok else 'does not hold'} (under {FAR_BELOW_PCT:g} % and "
            "quartiles apart)")
    return finding("a", "The baseline collects far more than the pheromone runs",
                    "As the table 4.1 and fig. 4.1 show, the median, the lower quartile and "
                    "the upper quartile are consistently outperformed by the baseline run "
                    "(4.1)", lines, verdicts)


def _mean(values: np.ndarray, mask: np.ndarray) -> float:
    return float(values[mask].mean()) if mask.any() else float("nan")


def _times(a: float, b: float) -> str:
    if not b > 0:
        return "some, none elsewhere" if a > 0 else "none laid"
    return f"{a / b:.1f} x the other free cells' mean"


def trail_formation(results, densities: dict) -> dict:
    """(b) per scenario and resource: each run's share of post-detection snapshots in
    which a sensed trail joins home and the resource (taiphero.reports.trails), the
    median over the runs that detected; judged for the single-resource scenarios.
    Beside it the mean pheromone density within 0.5 m of the shortest path against the
    other free cells. densities: scenario -> (occ, home, resources, pheromone, ...)."""
    lines, verdicts, config = [], [], None
    for name, (occ, home, resources, pher, *_) in densities.items():
        runs = [r for r in results.of(f"{name}-pheromone")
                if all(r.has(f) for f in ("pheromone.npz", "config.json", "summary.json"))]
        if not runs:
            continue
        config = runs[0].config()
        loaded = []
        for run in runs:
            t, maps = run.pheromone()
            if maps.ndim == 3 and maps.shape[1:] == occ.frame.shape:
                s = run.summary()
                loaded.append((run, t, maps, s.get("time_to_first_detection_s"),
                               float(s.get("sim_time_s") or t.max(initial=0.0))))
        judged = len(resources) == 1  # the thesis claims it of scenarios one and two
        for res in resources:
            shares = []
            for run, t, maps, first, length in loaded:
                share, _ = joined_share(t, maps, run.config(), occ, home, res, first, length)
                if share is not None:
                    shares.append(share)
            got = trail_corridor(occ, home, res)
            context = ""
            if got is not None and pher is not None:
                near, rest = got[0], occ.free_mask() & ~got[0]
                context = (f"; pheromone density within 0.5 m of the shortest path: "
                           f"{_times(_mean(pher, near), _mean(pher, rest))}")
            if not shares:
                lines.append(f"scenario {name}, home to {res.name}: no run detected a "
                             f"resource ({len(loaded)} runs){context} - cannot be judged")
                continue
            q = np.percentile(shares, [25, 50, 75])
            ok = bool(q[1] >= TRAIL_SHARE)
            if judged:
                verdicts.append(ok)
            lines.append(
                f"scenario {name}, home to {res.name}: joined in a median {100 * q[1]:.0f} % "
                f"of the post-detection time (quartiles {100 * q[0]:.0f}-{100 * q[2]:.0f} %, "
                f"{len(shares)} of {len(loaded)} runs detected){context} - "
                + (f"{'holds' if ok else 'does not hold'} (median at least "
                   f"{100 * TRAIL_SHARE:g} %)" if judged else "not judged: two resources"))
    if config is not None:
        lines.insert(0, "definition: " + definition(config))
    return finding("b", "A trail forms between home and the resource",
                    "The pheromone and position density maps for scenario one and two show a "
                    "clearly developed path between home location and resource (4.6)",
                    lines, verdicts)

