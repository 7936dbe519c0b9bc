"""Each run's headline figures (tables 4.1-4.3), over its full length or cut short.

The thesis's scenario-three baseline is scenario two's, run for 3000 s; for scenario
two it drops the values after 2400 s. A baseline run longer than the scenario it is
compared against is therefore recomputed from its events.csv up to that scenario's
length, with taiphero.runs.record's definitions: total = the quality of every delivery
(t <= length), first detection = the first `resource_found` (t <= length, else
none), rate after detection = total / (length - first detection).
"""

from __future__ import annotations

import math

import pandas as pd

LENGTH_EPS_S = 1e-6  # a run is longer than a length only beyond this


def figures_until(events: pd.DataFrame, length: float) -> dict:
    """total, deliveries, first detection (None: never) and rate after detection (None
    without a detection or time after it) of a run's events up to `length` seconds."""
    t = events["t"].to_numpy(dtype=float)
    keep = t <= length + LENGTH_EPS_S
    delivered = (events["event"] == "delivered").to_numpy() & keep
    found = (events["event"] == "resource_found").to_numpy() & keep
    total = float(sum(events["quality"].to_numpy(dtype=float)[delivered]))
    first = float(t[found].min()) if found.any() else None
    after = length - first if first is not None else 0.0
    return {"total": total, "deliveries": int(delivered.sum()), "first": first,
            "rate": total / after if after > 0 else None, "length": float(length)}


def _num(value) -> float | None:
    if value is None:
        return None
    value = float(value)
    return None if math.isnan(value) else value


def _frame_of(source):
    return source.frame if hasattr(source, "frame") else source


def run_length(row) -> float | None:
    return _num(row.get("sim_time_s")) if hasattr(row, "get") else None


def scenario_length(source, name: str) -> float:
    """A scenario's experiment length: its pheromone runs' median simulated time, else
    its baseline runs', else the thesis's."""
    from taiphero.reports.thesis import DURATION_S

    frame = _frame_of(source)
    if len(frame) and "sim_time_s" in frame:
        for cond in (f"{name}-pheromone", f"{name}-baseline"):
            rows = frame[frame["condition"] == cond]["sim_time_s"].dropna()
            if len(rows):
                return float(rows.median())
    return DURATION_S[name]


def condition_figures(source, condition: str, length: float | None = None
                      ) -> tuple[list[dict], list[str]]:
    """Per run of `condition` (seed order): seed, total, first, rate, length (s) and
    truncated; with `length`, runs longer than it are recomputed up to it from their
    events.csv (source: a Results; a bare summary frame cannot, and says so).
    Returns (runs, problems)."""
    frame = _frame_of(source)
    runs = getattr(source, "runs", {}).get(condition, [])
    by_seed = {r.seed: r for r in runs}
    out, problems = [], []
    if not len(frame) or "condition" not in frame:
        return out, problems
    rows = frame[frame["condition"] == condition]
    for _, row in rows.iterrows():
        seed = int(row["seed"]) if "seed" in row and row["seed"] == row["seed"] else None
        own = run_length(row)
        fig = {"seed": seed, "total": _num(row.get("total_collected")),
               "first": _num(row.get("time_to_first_detection_s")),
               "rate": _num(row.get("collection_rate_after_detection")),
               "length": own if own is not None else length, "truncated": False}
        if length is not None and own is not None and own > length + LENGTH_EPS_S:
            run = by_seed.get(seed)
            if run is not None and run.has("events.csv"):
                fig.update(figures_until(run.events(), length), truncated=True)
                fig.pop("deliveries")
            else:
                problems.append(f"{condition} seed {seed}: {own:g} s, not cut to {length:g} s "
                                "(no events.csv)")
        out.append(fig)
    return out, problems
