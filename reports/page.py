"""The report: tables, figures and findings of a results folder, as one page.

`write_report(results_dir, out)` writes into `out` (default RESULTS_DIR/report):
tables.md and table_4_*.csv, fig_4_*.png, report.md (referencing the PNG files)
and report.html (self-contained: the figures embedded as base64 PNG). What the
folder lacks (a condition, a run's file) is skipped and listed in Report.missing.
"""

from __future__ import annotations

import base64
import html
import json
import platform
from dataclasses import dataclass, field
from pathlib import Path

from taiphero.reports import figures
from taiphero.reports.bias import poor_resource_bias
from taiphero.reports.density import pheromone_density, places, position_density
from taiphero.reports.findings import baseline_far_above, trail_formation
from taiphero.reports.following import wrong_way
from taiphero.reports.gradient import density_toward_home
from taiphero.reports.paths import paths_grid
from taiphero.reports.results import Results, Run, load
from taiphero.reports.tables import (
    TABLE_NOTES,
    fmt,
    markdown_table,
    reproduction_markdown,
    reproduction_tables,
    table_slug,
    write_csv,
)
from taiphero.reports.thesis import BASELINE_OF, RESULTS

# thesis figure number -> (file name, caption)
FIGURES = {
    "4.1": ("fig_4_1_total.png", "Total resources collected, pheromone runs against the "
            "baseline"),
    "4.2": ("fig_4_2_detection.png", "Time until a resource is first detected"),
    "4.3": ("fig_4_3_rate.png", "Resources collected per second after the first detection"),
    "4.4": ("fig_4_4_collection.png", "Resource collection over time for each scenario "
            "against the baseline"),
    "4.5": ("fig_4_5_density_one.png", "Pheromone and position density, scenario one"),
    "4.6": ("fig_4_6_density_two.png", "Pheromone and position density, scenario two"),
    "4.7": ("fig_4_7_density_three.png", "Pheromone and position density, scenario three"),
    "4.8": ("fig_4_8_paths_one.png", "Paths of every run in four time quarters, scenario "
            "one"),
    "4.9": ("fig_4_9_paths_two.png", "Paths of every run in four time quarters, scenario "
            "two"),
    "4.10": ("fig_4_10_paths_three.png", "Paths of every run in four time quarters, "
             "scenario three"),
}
DENSITY_FIGURE = dict(zip(RESULTS, ("4.5", "4.6", "4.7"), strict=True))
PATHS_FIGURE = dict(zip(RESULTS, ("4.8", "4.9", "4.10"), strict=True))


@dataclass
class Report:
    folder: Path
    files: list[Path] = field(default_factory=list)
    missing: list[str] = field(default_factory=list)
    findings: list[dict] = field(default_factory=list)


def expected_conditions() -> list[str]:
    """The thesis's matrix: every scenario's pheromone runs and the baselines it uses."""
    out = []
    for name in RESULTS:
        for cond in (f"{name}-pheromone", f"{BASELINE_OF[name]}-baseline"):
            if cond not in out:
                out.append(cond)
    return out


def _with(runs: list[Run], *files: str) -> list[Run]:
    return [r for r in runs if all(r.has(f) for f in files)]


def _duration(results: Results, cond: str) -> float:
    rows = results.frame[results.frame["condition"] == cond]
    if "sim_time_s" in rows and rows["sim_time_s"].notna().any():
        return float(rows["sim_time_s"].max())
    return float(results.configs[cond]["scenario"]["duration_s"])


def _draw(results: Results, tables: dict, out: Path, report: Report) -> tuple[dict, dict]:
    """Every figure the folder has data for; returns the densities and the pheromone
    runs' trajectories (scenario -> frames) for the findings."""
    miss, files = report.missing, {}
    frame = results.frame
    for number in ("4.1", "4.2", "4.3"):
        files[number] = figures.boxplot(frame, number, out / FIGURES[number][0])

    series = {}
    for name in RESULTS:
        for kind, cond in (("pheromone", f"{name}-pheromone"),
                           ("baseline", f"{BASELINE_OF[name]}-baseline")):
            runs = _with(results.of(cond), "events.csv")
            if len(runs) < len(results.of(cond)):
                miss.append(f"figure 4.4: {len(results.of(cond)) - len(runs)} runs of {cond} "
                            "lack events.csv")
            if not runs:
                continue
            duration = _duration(results, cond)
            t, curves = figures.collected_over_time(runs, duration, max(1.0, duration / 600))
            label = kind if BASELINE_OF[name] == name or kind == "pheromone" else \
                f"baseline ({BASELINE_OF[name]}'s)"
            series.setdefault(name, {})[kind] = (t, curves, label)
    files["4.4"] = figures.collection(series, out / FIGURES["4.4"][0])

    densities, trajectories = {}, {}
    for name in RESULTS:
        cond = f"{name}-pheromone"
        runs = _with(results.of(cond), "map.yaml", "config.json")
        if not runs:
            if results.of(cond):
                miss.append(f"figures {DENSITY_FIGURE[name]} and {PATHS_FIGURE[name]}: no run "
                            f"of {cond} has map.yaml and config.json")
            continue
        occ = runs[0].map()
        home, resources = places(runs[0].config())
        pher, pher_runs, problems = pheromone_density(results.of(cond), occ)
        pos, _, problems2 = position_density(results.of(cond), occ)
        miss.extend(f"figure {DENSITY_FIGURE[name]}: {p}" for p in problems + problems2)
        densities[name] = (occ, home, resources, pher, pos, pher_runs)
        number = DENSITY_FIGURE[name]
        files[number] = figures.density(number, name, occ, home, resources, pher, pos,
                                        max(len(pher_runs), len(results.of(cond))),
                                        out / FIGURES[number][0])
        traced = _with(runs, "trajectory.csv")
        if traced:
            trajectories[name] = [r.trajectory() for r in traced]
            number = PATHS_FIGURE[name]
            files[number] = paths_grid(number, name, occ, home, resources,
                                       list(zip([r.seed for r in traced], trajectories[name],
                                                strict=True)),
                                       _duration(results, cond), out / FIGURES[number][0])
        else:
            miss.append(f"figure {PATHS_FIGURE[name]}: no run of {cond} has trajectory.csv")
    for name, numbers in zip(RESULTS, zip(DENSITY_FIGURE.values(), PATHS_FIGURE.values(),
                                          strict=True), strict=True):
        if not results.of(f"{name}-pheromone"):
            miss.append(f"figures {' and '.join(numbers)}: not drawn, no runs of "
                        f"{name}-pheromone")
    report.files += [files[n] for n in FIGURES if n in files]
    return densities, trajectories


def _findings(results: Results, tables: dict, densities: dict, trajectories: dict
              ) -> list[dict]:
    """(a), (b), (b2), (c) and (d), in that order."""
    three = f"{list(RESULTS)[-1]}-pheromone"
    configured = _with(results.of(three), "config.json")
    resources = places(configured[0].config())[1] if configured else None
    frame = results.frame
    totals = frame[frame["condition"] == three]["total_collected"].dropna().tolist() \
        if "total_collected" in frame else None
    followed, where = {}, {}
    for name in RESULTS:
        runs = _with(results.of(f"{name}-pheromone"), "trajectory.csv", "map.yaml",
                     "config.json")
        if runs:
            followed[name], where[name] = runs, places(runs[0].config())
    return [baseline_far_above(tables), trail_formation(results, densities),
            density_toward_home(densities, trajectories),
            poor_resource_bias(results.of(three), resources, totals),
            wrong_way(followed, where)]


def _versions(results: Results) -> list[dict]:
    """The versions that produced the runs (from config.json) and this report."""
    import matplotlib
    import pandas
    import scipy

    from taiphero import __version__

    rows = []
    seen = {}
    for cond, cfg in results.configs.items():
        key = json.dumps(cfg.get("versions", {}), sort_keys=True)
        seen.setdefault(key, []).append(cond)
    for key, conds in seen.items():
        for name, value in json.loads(key).items():
            rows.append({"used by": "runs: " + ", ".join(conds), "package": name,
                         "version": str(value)})
    for name, value in (("taiphero", __version__), ("python", platform.python_version()),
                        ("matplotlib", matplotlib.__version__), ("pandas", pandas.__version__),
                        ("scipy", scipy.__version__)):
        rows.append({"used by": "this report", "package": name, "version": value})
    return rows


def _configurations(results: Results) -> list[tuple[str, str, str]]:
    """(condition, how many runs share the first run's scenario config, its JSON)."""
    out = []
    for cond, cfg in results.configs.items():
        runs = _with(results.of(cond), "config.json")
        same = [r.seed for r in runs if r.config()["scenario"] == cfg["scenario"]]
        differ = sorted(set(r.seed for r in runs) - set(same))
        note = f"all {len(runs)} runs share this scenario configuration" if not differ else \
            f"{len(same)} runs share it; seeds {differ} differ"
        out.append((cond, note, json.dumps(cfg["scenario"], indent=1)))
    return out


def _runs_table(results: Results) -> list[dict]:
    rows = []
    conds = expected_conditions() + sorted(set(results.frame["condition"]) -
                                           set(expected_conditions()))
    for cond in conds:
        part = results.frame[results.frame["condition"] == cond]
        seeds = sorted(int(s) for s in part["seed"]) if "seed" in part else []
        rows.append({"condition": cond, "runs": len(part),
                     "seeds": f"{seeds[0]}-{seeds[-1]}" if seeds else "",
                     "in the thesis's matrix": cond in expected_conditions()})
    return rows


def _finding_lines(f: dict) -> tuple[str, list[str]]:
    verdict = {True: "holds", False: "does not hold", None: "cannot be judged"}[f["holds"]]
    return f"({f['id']}) {f['title']}: {verdict}", f["lines"]


def _findings_markdown(findings: list[dict], level: str = "##") -> str:
    parts = [f"{level} Findings", ""]
    for f in findings:
        head, lines = _finding_lines(f)
        parts += [f"**{head}.** Thesis: \"{f['thesis']}\".", ""]
        parts += [f"- {line}" for line in lines] + [""]
    return "\n".join(parts)


def _markdown(results, tables, findings, versions, configs, report) -> str:
    parts = [f"# Reproduction report: {results.folder}", "",
             "Tables and figures laid out as chapter 4 of the thesis *Virtual Pheromone for "
             "Swarm Robotic Navigation* (2019), with the thesis's values beside ours.", "",
             "## Runs", "", markdown_table(_runs_table(results), ["condition", "runs",
                                                                  "seeds",
                                                                  "in the thesis's matrix"]),
             "", _findings_markdown(findings)]
    parts += ["## Tables", "", reproduction_markdown(tables).replace("### ", "### "),
              "CSV: " + ", ".join(f"[{table_slug(t)}.csv]({table_slug(t)}.csv)"
                                  for t in tables), "", "## Figures", ""]
    drawn = {p.name for p in report.files}
    for number, (name, caption) in FIGURES.items():
        if name in drawn:
            parts += [f"### Figure {number}: {caption}", "", f"![Figure {number}]({name})", ""]
    if report.missing:
        parts += ["## Missing", ""] + [f"- {m}" for m in report.missing] + [""]
    parts += ["## Versions", "", markdown_table(versions, ["used by", "package", "version"]),
              "", "## Configuration", ""]
    for cond, note, text in configs:
        parts += [f"### {cond}", "", note + ":", "", "```json", text, "```", ""]
    return "\n".join(parts)


def _html_table(rows: list[dict], columns=None) -> str:
    columns = columns or list(rows[0])
    head = "".join(f"<th>{html.escape(c)}</th>" for c in columns)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(fmt(r.get(c)))}</td>" for c in columns)
                   + "</tr>" for r in rows)
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


CSS = """body{font-family:sans-serif;max-width:1400px;margin:1em auto;padding:0 1em;color:#222}
table{border-collapse:collapse;margin:.5em 0;font-size:13px}
th,td{border:1px solid #bbb;padding:3px 6px;text-align:right}th{background:#eee}
td:first-child,th:first-child{text-align:left}img{max-width:100%;border:1px solid #ddd}
.holds{color:#060}.fails{color:#a00}.unknown{color:#666}pre{background:#f6f6f6;padding:.5em;
font-size:12px;max-height:30em;overflow:auto}.note{color:#555;font-size:13px}
.missing li{color:#a00}"""


def _html(results, tables, findings, versions, configs, report) -> str:
    e = html.escape
    parts = [f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>Reproduction "
             f"report: {e(str(results.folder))}</title><style>{CSS}</style></head><body>",
             f"<h1>Reproduction report: {e(str(results.folder))}</h1>",
             "<p>Tables and figures laid out as chapter 4 of the thesis <i>Virtual Pheromone "
             "for Swarm Robotic Navigation</i> (2019), with the thesis's values beside "
             "ours.</p>", "<h2>Runs</h2>", _html_table(_runs_table(results)),
             "<h2>Findings</h2>"]
    for f in findings:
        head, lines = _finding_lines(f)
        cls = {True: "holds", False: "fails", None: "unknown"}[f["holds"]]
        parts.append(f"<h3 class='{cls}'>{e(head)}</h3><p class='note'>Thesis: "
                     f"&ldquo;{e(f['thesis'])}&rdquo;</p><ul>"
                     + "".join(f"<li>{e(line)}</li>" for line in lines) + "</ul>")
    parts.append("<h2>Tables</h2>")
    for title, rows in tables.items():
        parts.append(f"<h3>Table {e(title)}</h3>{_html_table(rows)}"
                     f"<p class='note'>{e(TABLE_NOTES.get(title, ''))}</p>")
    parts.append("<h2>Figures</h2>")
    drawn = {p.name: p for p in report.files}
    for number, (name, caption) in FIGURES.items():
        if name in drawn:
            data = base64.b64encode(drawn[name].read_bytes()).decode("ascii")
            parts.append(f"<h3>Figure {number}: {e(caption)}</h3><img alt='Figure {number}' "
                         f"src='data:image/png;base64,{data}'>")
    if report.missing:
        parts.append("<h2>Missing</h2><ul class='missing'>"
                     + "".join(f"<li>{e(m)}</li>" for m in report.missing) + "</ul>")
    parts.append("<h2>Versions</h2>" + _html_table(versions) + "<h2>Configuration</h2>")
    for cond, note, text in configs:
        parts.append(f"<details><summary>{e(cond)}: {e(note)}</summary>"
                     f"<pre>{e(text, quote=False)}</pre></details>")
    parts.append("</body></html>\n")
    return "\n".join(parts)


def write_report(results_dir, out=None) -> Report:
    """Write the report of a results folder; InputError when it holds no runs."""
    results = load(results_dir)
    out = Path(out) if out is not None else results.folder / "report"
    out.mkdir(parents=True, exist_ok=True)
    report = Report(out)
    present = set(results.frame["condition"])
    for cond in expected_conditions():
        if cond not in present:
            report.missing.append(f"condition {cond}: no runs")
    tables = reproduction_tables(results, report.missing)
    report.files += write_csv(tables, out)
    densities, trajectories = _draw(results, tables, out, report)
    report.findings = _findings(results, tables, densities, trajectories)
    (out / "tables.md").write_text(reproduction_markdown(tables) + "\n" + _findings_markdown(
        report.findings))
    report.files.insert(0, out / "tables.md")
    versions, configs = _versions(results), _configurations(results)
    (out / "report.md").write_text(_markdown(results, tables, report.findings, versions,
                                             configs, report))
    (out / "report.html").write_text(_html(results, tables, report.findings, versions,
                                           configs, report))
    report.files += [out / "report.md", out / "report.html"]
    return report
