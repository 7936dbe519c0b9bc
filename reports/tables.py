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


def _median(frame, condition, column):
    rows = frame[frame["condition"] == condition] if len(frame) else frame
    values = rows[column].dropna() if len(rows) else []
    return (float(values.median()) if len(values) else None), len(rows)


def _mean(frame, condition, column):
    rows = frame[frame["condition"] == condition] if len(frame) else frame
    values = rows[column].dropna() if len(rows) else []
    return float(values.mean()) if len(values) else None


def reproduction_tables(frame) -> dict[str, list[dict]]:
    """Tables 4.1-4.3 from a batch's summary.csv frame, each with the thesis's values
    beside ours and the ratio of ours to theirs."""
    from taiphero.reports.thesis import BASELINE_OF, DURATION_S, RESULTS

    totals, detection, rates = [], [], []
    for name, (t_tot, t_base, t_tur, t_btur, t_rate, t_brate) in RESULTS.items():
        cond, base = f"{name}-pheromone", f"{BASELINE_OF[name]}-baseline"
        tot, n = _median(frame, cond, "total_collected")
        btot, bn = _median(frame, base, "total_collected")
        totals.append({"scenario": name, "runs": n, "baseline runs": bn, "total": tot,
                       "baseline": btot, "% of baseline": _pct(tot, btot), "thesis total": t_tot,
                       "thesis baseline": t_base, "thesis %": _pct(t_tot, t_base),
                       "total / thesis": _pct(tot, t_tot), "baseline / thesis":
                       _pct(btot, t_base)})
        tur, _ = _median(frame, cond, "time_to_first_detection_s")
        btur, _ = _median(frame, base, "time_to_first_detection_s")
        detection.append({"scenario": name, "tuR (s)": tur, "% of experiment":
                          _pct(tur, DURATION_S[name]), "baseline tuR (s)": btur,
                          "thesis tuR (s)": t_tur, "thesis baseline tuR (s)": t_btur,
                          "tuR / thesis %": _pct(tur, t_tur)})
        rate = _mean(frame, cond, "collection_rate_after_detection")
        brate = _mean(frame, base, "collection_rate_after_detection")
        rates.append({"scenario": name, "rate (q/s)": rate, "baseline rate": brate,
                      "% of baseline": _pct(rate, brate), "thesis rate": t_rate,
                      "thesis baseline rate": t_brate, "thesis %": _pct(t_rate, t_brate)})
    return {"4.1 total collected": totals, "4.2 time until a resource is detected": detection,
            "4.3 collection rate after detection": rates}


def reproduction_markdown(tables: dict[str, list[dict]]) -> str:
    parts = []
    for title, rows in tables.items():
        parts.append(f"### Table {title}\n\n" + markdown_table(rows, list(rows[0])))
    return "\n\n".join(parts) + "\n"
