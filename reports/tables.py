"""Plain-text tables from lists of records (dicts): Markdown for README and reports."""

from __future__ import annotations

from collections.abc import Sequence


def fmt(value) -> str:
    """Numbers to 3 significant figures (integers in full), the rest as str."""
    if isinstance(value, bool) or value is None:
        return "" if value is None else str(value)
    if isinstance(value, int):
        return str(value)
    if isinstance(value, tuple):  # an interval
        return "[" + ", ".join(fmt(v) for v in value) + "]"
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


def _summary(runs: list[dict], key: str) -> dict:
    from taiphero.reports.stats import summary

    return summary([r[key] for r in runs])


def _lengths(runs: list[dict]) -> float | None:
    got = [r["length"] for r in runs if r["length"] is not None]
    return max(got) if got else None


def reproduction_tables(source, problems: list | None = None) -> dict[str, list[dict]]:
    """Tables 4.1-4.3 laid out as the thesis's, each with the thesis's values beside
    ours, 95 % bootstrap intervals (taiphero.reports.bootstrap), the ratio ours /
    thesis, quartiles (hinges, see taiphero.reports.stats) and run counts. Scenario
    three's baseline is two's.

    source: a Results (taiphero.reports.results.load) or a bare summary.csv frame. With
    a Results, a baseline whose runs are longer than the scenario compared against it
    (two's baseline run for three's 3000 s, compared with two's 2400 s) is recomputed
    from events.csv up to that scenario's length (taiphero.reports.runstats); a frame
    cannot be, and the runs are used whole (noted in `problems`, when given)."""
    from taiphero.reports.bootstrap import (
        censored_median,
        censored_values,
        interval,
        ratio_interval,
    )
    from taiphero.reports.runstats import condition_figures, scenario_length
    from taiphero.reports.stats import summary
    from taiphero.reports.thesis import BASELINE_OF, DURATION_S, RESULTS

    problems = [] if problems is None else problems
    totals, detection, rates = [], [], []
    for name, (t_tot, t_base, t_tur, t_btur, t_rate, t_brate) in RESULTS.items():
        cond, base = f"{name}-pheromone", f"{BASELINE_OF[name]}-baseline"
        duration = scenario_length(source, name)
        runs, p1 = condition_figures(source, cond)
        bruns, p2 = condition_figures(source, base, duration)
        problems += [p for p in p1 + p2 if p not in problems]
        tot, btot = _summary(runs, "total"), _summary(bruns, "total")
        v, bv = [r["total"] for r in runs], [r["total"] for r in bruns]
        totals.append({
            "scenario": name, "runs": len(runs), "total": tot["median"],
            "total 95% CI": interval(v), "thesis total": t_tot, "total q1": tot["q1"],
            "total q3": tot["q3"], "baseline runs": len(bruns), "baseline": btot["median"],
            "baseline 95% CI": interval(bv), "thesis baseline": t_base,
            "baseline q1": btot["q1"], "baseline q3": btot["q3"],
            "baseline length (s)": _lengths(bruns),
            "% of baseline": _pct(tot["median"], btot["median"]),
            "% of baseline 95% CI": ratio_interval(v, bv), "thesis %": _pct(t_tot, t_base),
            "total / thesis": _ratio(tot["median"], t_tot),
            "baseline / thesis": _ratio(btot["median"], t_base)})
        # the thesis's table 4.2 has a row per scenario and kind; its scenario-three
        # baseline row is scenario two's baseline as a share of three's 3000 s
        for kind, group, thesis_tur in (("pheromone", runs, t_tur), ("baseline", bruns,
                                                                      t_btur)):
            times = [r["first"] for r in group]
            lengths = [r["length"] if r["length"] is not None else duration for r in group]
            values = censored_values(times, lengths)
            med, censored = censored_median(times, lengths)
            quart = summary(values.tolist())
            detection.append({
                "scenario": name, "kind": kind, "runs": len(group),
                "detected": sum(t is not None for t in times), "tuR (s)": med,
                "tuR censored": censored, "tuR 95% CI": interval(values),
                "thesis tuR (s)": thesis_tur, "tuR q1": quart["q1"], "tuR q3": quart["q3"],
                "run length (s)": _lengths(group) or duration,
                "% of experiment": _pct(med, duration),
                "thesis %": _pct(thesis_tur, DURATION_S[name]),
                "tuR / thesis": _ratio(med, thesis_tur)})
        rate, brate = _summary(runs, "rate"), _summary(bruns, "rate")
        v, bv = [r["rate"] for r in runs], [r["rate"] for r in bruns]
        rates.append({
            "scenario": name, "runs": len(runs), "rate (q/s)": rate["mean"],
            "rate 95% CI": interval(v, "mean"), "thesis rate": t_rate,
            "rate median": rate["median"], "rate q1": rate["q1"], "rate q3": rate["q3"],
            "baseline runs": len(bruns), "baseline rate": brate["mean"],
            "baseline rate 95% CI": interval(bv, "mean"),
            "thesis baseline rate": t_brate, "baseline q1": brate["q1"],
            "baseline q3": brate["q3"], "% of baseline": _pct(rate["mean"], brate["mean"]),
            "% of baseline 95% CI": ratio_interval(v, bv, "mean"),
            "thesis %": _pct(t_rate, t_brate), "rate / thesis": _ratio(rate["mean"], t_rate),
            "baseline / thesis": _ratio(brate["mean"], t_brate)})
    return {"4.1 total collected": totals, "4.2 time until a resource is detected": detection,
            "4.3 collection rate after detection": rates}


# what each table's columns mean, printed under it
TABLE_NOTES = {
    "4.1 total collected": "Medians over runs of the total quality delivered; q1/q3 are "
    "the quartiles (the thesis's 8th and 24th of 31 runs); ratios are ours / thesis; "
    "95% CI: percentile bootstrap interval of the median (of the ratio of medians for % "
    "of baseline, both groups resampled). Scenario three's baseline is scenario two's "
    "(the thesis prints 8300 for it); a baseline run longer than the scenario is cut to "
    "its length (`baseline length (s)`), as the thesis drops two's baseline after 2400 s.",
    "4.2 time until a resource is detected": "Median time until a robot first finds a "
    "resource (tuR); a run that never does (runs - `detected`) counts at its length, and "
    "with half or more such runs the median is only known to be at least the run length "
    "(`tuR censored` True, tuR shows that length); % of the scenario's experiment length. "
    "Scenario three's baseline row is scenario two's baseline.",
    "4.3 collection rate after detection": "Mean (as in the thesis) quality collected per "
    "second after the first detection, over the runs that detected; median and quartiles "
    "beside it; 95% CI: bootstrap interval of the mean (of the ratio of means).",
}


def table_slug(title: str) -> str:
    """'4.1 total collected' -> 'table_4_1' (file names)."""
    return "table_" + title.split()[0].replace(".", "_")


def _flat(row: dict) -> dict:
    """Intervals (tuples) as two columns, `<name> lo` and `<name> hi`."""
    out = {}
    for key, value in row.items():
        if isinstance(value, tuple) or (value is None and key.endswith("CI")):
            lo, hi = value if value is not None else (None, None)
            out[f"{key} lo"], out[f"{key} hi"] = lo, hi
        else:
            out[key] = value
    return out


def write_csv(tables: dict[str, list[dict]], folder) -> list:
    """One CSV per table (full precision, intervals as `lo`/`hi` columns), named by
    table_slug; returns the paths."""
    from pathlib import Path

    import pandas as pd

    paths = []
    for title, rows in tables.items():
        path = Path(folder) / f"{table_slug(title)}.csv"
        pd.DataFrame([_flat(r) for r in rows]).to_csv(path, index=False)
        paths.append(path)
    return paths


def _shown(row: dict) -> dict:
    """A censored median as ">= length" for reading."""
    if row.get("tuR censored"):
        return {**row, "tuR (s)": ">= " + fmt(row["tuR (s)"])}
    return row


def reproduction_markdown(tables: dict[str, list[dict]]) -> str:
    parts = []
    for title, rows in tables.items():
        part = f"### Table {title}\n\n" + markdown_table([_shown(r) for r in rows],
                                                          list(rows[0]))
        if title in TABLE_NOTES:
            part += "\n\n" + TABLE_NOTES[title]
        parts.append(part)
    return "\n\n".join(parts) + "\n"
