"""Plain-text tables from lists of records (dicts): Markdown for README and reports."""

from __future__ import annotations

from collections.abc import Sequence


def fmt(value) -> str:
    """Numbers to 3 significant figures (integers in full), the rest as str."""
    if isinstance(value, bool) or value is None:
        return "" if value is None else str(value)
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if value != value:
            return "nan"
        if abs(value) >= 1000:
            return f"{value:,.0f}"
        return f"{value:.3g}"
    return str(value)


def markdown_table(rows: Sequence[dict], columns: Sequence[str]) -> str:
    """A GitHub Markdown table of `rows` (dicts) with the given columns, in order."""
    cells = [[fmt(row.get(c)) for c in columns] for row in rows]
    widths = [max([len(c)] + [len(r[i]) for r in cells]) for i, c in enumerate(columns)]
    def line(values):
        return "| " + " | ".join(v.ljust(w) for v, w in zip(values, widths, strict=True)) + " |"
    out = [line(columns), "|" + "|".join("-" * (w + 2) for w in widths) + "|"]
    out += [line(r) for r in cells]
    return "\n".join(out)


def _pct(a, b):
    return None if a is None or b in (None, 0) else 100.0 * a / b


def _ratio(a, b):
    return None if a is None or b in (None, 0) else a / b


def _column(frame, condition, column) -> tuple[dict, int]:
    """stats.summary of one column over a condition's runs, and the number of runs."""
    from taiphero.reports.stats import summary

    if not len(frame) or column not in frame:
        return summary([]), 0
    rows = frame[frame["condition"] == condition]
    return summary(rows[column].tolist()), len(rows)


def _duration(frame, name: str) -> float:
    """The scenario's experiment length: its runs' simulated time, else the thesis's."""
    from taiphero.reports.thesis import DURATION_S

    if len(frame) and "sim_time_s" in frame:
        rows = frame[frame["condition"].isin([f"{name}-pheromone", f"{name}-baseline"])]
        if rows["sim_time_s"].notna().any():
            return float(rows["sim_time_s"].median())
    return DURATION_S[name]


def reproduction_tables(frame) -> dict[str, list[dict]]:
    """Tables 4.1-4.3 from a batch's summary.csv frame, laid out as the thesis's, each
    with the thesis's values beside ours, the ratio ours / thesis, quartiles (hinges,
    see taiphero.reports.stats) and run counts. Scenario three's baseline is two's."""
    from taiphero.reports.thesis import BASELINE_OF, DURATION_S, RESULTS

    totals, detection, rates = [], [], []
    for name, (t_tot, t_base, t_tur, t_btur, t_rate, t_brate) in RESULTS.items():
        cond, base = f"{name}-pheromone", f"{BASELINE_OF[name]}-baseline"
        tot, n = _column(frame, cond, "total_collected")
        btot, bn = _column(frame, base, "total_collected")
        totals.append({
            "scenario": name, "runs": n, "total": tot["median"], "total q1": tot["q1"],
            "total q3": tot["q3"], "baseline runs": bn, "baseline": btot["median"],
            "baseline q1": btot["q1"], "baseline q3": btot["q3"],
            "% of baseline": _pct(tot["median"], btot["median"]), "thesis total": t_tot,
            "thesis baseline": t_base, "thesis %": _pct(t_tot, t_base),
            "total / thesis": _ratio(tot["median"], t_tot),
            "baseline / thesis": _ratio(btot["median"], t_base)})
        # the thesis's table 4.2 has a row per scenario and kind; its scenario-three
        # baseline row is scenario two's baseline as a share of three's 3000 s
        duration = _duration(frame, name)
        for kind, c, thesis_tur in (("pheromone", cond, t_tur), ("baseline", base, t_btur)):
            tur, runs = _column(frame, c, "time_to_first_detection_s")
            detection.append({
                "scenario": name, "kind": kind, "runs": runs, "detected": tur["n"],
                "tuR (s)": tur["median"], "tuR q1": tur["q1"], "tuR q3": tur["q3"],
                "% of experiment": _pct(tur["median"], duration), "thesis tuR (s)": thesis_tur,
                "thesis %": _pct(thesis_tur, DURATION_S[name]),
                "tuR / thesis": _ratio(tur["median"], thesis_tur)})
        rate, n = _column(frame, cond, "collection_rate_after_detection")
        brate, bn = _column(frame, base, "collection_rate_after_detection")
        rates.append({
            "scenario": name, "runs": n, "rate (q/s)": rate["mean"], "rate median":
            rate["median"], "rate q1": rate["q1"], "rate q3": rate["q3"], "baseline runs": bn,
            "baseline rate": brate["mean"], "baseline q1": brate["q1"],
            "baseline q3": brate["q3"], "% of baseline": _pct(rate["mean"], brate["mean"]),
            "thesis rate": t_rate, "thesis baseline rate": t_brate,
            "thesis %": _pct(t_rate, t_brate), "rate / thesis": _ratio(rate["mean"], t_rate),
            "baseline / thesis": _ratio(brate["mean"], t_brate)})
    return {"4.1 total collected": totals, "4.2 time until a resource is detected": detection,
            "4.3 collection rate after detection": rates}


# what each table's columns mean, printed under it
TABLE_NOTES = {
    "4.1 total collected": "Medians over runs of the total quality delivered; q1/q3 are "
    "the quartiles (the thesis's 8th and 24th of 31 runs); ratios are ours / thesis. "
    "Scenario three's baseline is scenario two's (the thesis prints 8300 for it).",
    "4.2 time until a resource is detected": "Median time until a robot first finds a "
    "resource (tuR), over the runs that found one (`detected`); % of the scenario's "
    "experiment length. Scenario three's baseline row is scenario two's baseline.",
    "4.3 collection rate after detection": "Mean (as in the thesis) quality collected per "
    "second after the first detection; median and quartiles beside it.",
}


def table_slug(title: str) -> str:
    """'4.1 total collected' -> 'table_4_1' (file names)."""
    return "table_" + title.split()[0].replace(".", "_")


def write_csv(tables: dict[str, list[dict]], folder) -> list:
    """One CSV per table (full precision), named by table_slug; returns the paths."""
    from pathlib import Path

    import pandas as pd

    paths = []
    for title, rows in tables.items():
        path = Path(folder) / f"{table_slug(title)}.csv"
        pd.DataFrame(rows).to_csv(path, index=False)
        paths.append(path)
    return paths


def reproduction_markdown(tables: dict[str, list[dict]]) -> str:
    parts = []
    for title, rows in tables.items():
        part = f"### Table {title}\n\n" + markdown_table(rows, list(rows[0]))
        if title in TABLE_NOTES:
            part += "\n\n" + TABLE_NOTES[title]
        parts.append(part)
    return "\n\n".join(parts) + "\n"
