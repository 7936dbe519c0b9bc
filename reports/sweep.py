"""The report of a sweep folder (`taiphero sweep`): one figure per metric against each
swept key, median and quartile band per kind, a panel per scenario; report.md and
report.html (self-contained) beside summary.csv.

Per-robot figures sit beside the totals. A swarm-size sweep (a sweep of
robots.count) also gets its headline: where the per-robot rate peaks, where the
total stops growing and the pheromone runs' share of the baseline by size. A
one-at-a-time sweep gets the spread each key causes in each figure.
"""

from __future__ import annotations

import base64
import html
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from taiphero.core.errors import InputError  # noqa: E402
from taiphero.reports.bootstrap import censored_values, difference_interval  # noqa: E402

#: column -> label; the per-robot ones are derived from the totals and robots
METRICS = {
    "total_collected": "total collected (quality)",
    "collected_per_robot": "collected per robot (quality)",
    "collection_rate_after_detection": "rate after detection (quality/s)",
    "rate_per_robot": "rate after detection per robot (quality/s)",
    "time_to_first_detection_s": "first detection (s)",
    "stuck_per_robot_s": "stuck time per robot (s)",
}
KIND_COLORS = {"pheromone": "tab:blue", "baseline": "tab:orange"}
#: the total "stops growing" at the first size whose next size adds less than this share
GROWTH = 0.05


def load(folder) -> tuple[pd.DataFrame, dict]:
    """summary.csv with the per-robot columns and a `kind`, and points.json."""
    folder = Path(folder)
    try:
        points = json.loads((folder / "points.json").read_text())
        frame = pd.read_csv(folder / "summary.csv")
    except (OSError, json.JSONDecodeError, pd.errors.ParserError) as e:
        raise InputError(str(folder), None, f"not a sweep folder ({e})") from None
    if "status" in frame:
        frame = frame[frame["status"] == "ok"].copy()
    frame["kind"] = np.where(frame["baseline"].astype(bool), "baseline", "pheromone")
    robots = frame["robots"].astype(float)
    frame["collected_per_robot"] = frame["total_collected"] / robots
    frame["rate_per_robot"] = frame["collection_rate_after_detection"] / robots
    frame["stuck_per_robot_s"] = frame["stuck_time_s"] / robots
    return frame, points


def axis_column(points: dict, key: str) -> str:
    """The column a key's figures use as x: its scale where it was scaled."""
    return f"{key} scale" if key in points.get("scaled", []) else key


def bands(frame: pd.DataFrame, metric: str, x: str, by: list[str]) -> pd.DataFrame:
    """Median and quartiles of metric per (scenario, by..., x), x ascending."""
    data = frame.dropna(subset=[metric])
    if not len(data):  # e.g. no run found a resource: no first detection to plot
        return pd.DataFrame(columns=["scenario", *by, x, "q1", "median", "q3", "runs"])
    g = data.groupby(["scenario", *by, x])[metric]
    out = g.quantile([0.25, 0.5, 0.75]).unstack()
    out.columns = ["q1", "median", "q3"]
    out["runs"] = g.size()
    return out.reset_index().sort_values(["scenario", *by, x])


def _rows(frame: pd.DataFrame, points: dict, key: str) -> pd.DataFrame:
    """The rows a figure against key shows: in a one-at-a-time sweep, the points
    where key varied and the shared point."""
    if points.get("design") == "one-at-a-time":
        return frame[frame["varied"].isin([key, "none"])]
    return frame


def figure(frame: pd.DataFrame, points: dict, metric: str, key: str, path: Path) -> Path:
    x = axis_column(points, key)
    others = [axis_column(points, k) for k in points["keys"] if k != key
              and points.get("design") != "one-at-a-time"]
    data = bands(_rows(frame, points, key), metric, x, ["kind", *others])
    scenarios = sorted(frame["scenario"].unique())
    fig = Figure(figsize=(4.2 * len(scenarios), 3.4), dpi=100, layout="constrained")
    axes = fig.subplots(1, len(scenarios), squeeze=False)[0]
    for ax, scenario in zip(axes, scenarios, strict=True):
        part = data[data["scenario"] == scenario]
        if not len(part):
            ax.text(0.5, 0.5, "no run has this figure", ha="center", transform=ax.transAxes)
        for label, line in part.groupby(["kind", *others], sort=True):
            label = label if isinstance(label, tuple) else (label,)
            kind = label[0]
            name = ", ".join([kind] + [f"{o}={v}" for o, v in zip(others, label[1:],
                                                                    strict=True)])
            color = KIND_COLORS.get(kind) if not others else None
            ax.plot(line[x], line["median"], "o-", label=name, color=color)
            ax.fill_between(line[x], line["q1"], line["q3"], alpha=0.2, color=color)
        ax.set_title(f"scenario {scenario}")
        ax.set_xlabel(x)
        if len(part) and np.issubdtype(part[x].dtype, np.number) and (part[x] > 0).all() \
                and part[x].max() / part[x].min() >= 8:
            ax.set_xscale("log", base=2)
        ax.set_ylabel(METRICS[metric])
        ax.grid(alpha=0.3)
        if len(part):
            ax.legend(fontsize=8)
    fig.savefig(path, format="png")
    return path


# --- headlines ----------------------------------------------------------------------------


def swarm_size(frame: pd.DataFrame) -> list[str]:
    """Per scenario: where the pheromone runs' per-robot rate peaks, where their total
    stops growing, and their total as a share of the baseline's, by size."""
    lines = []
    for scenario, part in frame.groupby("scenario"):
        med = part.groupby(["kind", "robots"])[["total_collected", "rate_per_robot"]].median()
        for kind in ("pheromone", "baseline"):
            if kind not in med.index.get_level_values(0):
                continue
            m = med.loc[kind].sort_index()
            peak = m["rate_per_robot"].idxmax()
            total = m["total_collected"]
            stop = next((n for n, nxt in zip(total.index[:-1], total.index[1:], strict=True)
                         if total[nxt] < total[n] * (1 + GROWTH)), None)
            lines.append(f"scenario {scenario}, {kind}: per-robot rate peaks at {peak} robots "
                         f"({m['rate_per_robot'][peak]:.3f} q/s each); the total "
                         + (f"stops growing (< +{GROWTH:.0%} to the next size) at {stop} robots"
                            if stop is not None else "grows up to the largest size") + ".")
        if {"pheromone", "baseline"} <= set(med.index.get_level_values(0)):
            share = (med.loc["pheromone"]["total_collected"]
                     / med.loc["baseline"]["total_collected"]).dropna()
            lines.append(f"scenario {scenario}: pheromone total as % of the baseline, by size: "
                         + ", ".join(f"{n}: {100 * v:.0f} %" for n, v in share.items()) + ".")
    return lines


def _figure_values(rows: pd.DataFrame, metric: str) -> pd.Series:
    """A figure's values per run; a run that never detects counts at its length for
    the first detection (censored, as in the reproduction's tables), not left out."""
    if metric == "time_to_first_detection_s":
        return pd.Series(censored_values(rows[metric], rows["sim_time_s"]), index=rows.index)
    return rows[metric]


def sensitivity(frame: pd.DataFrame, points: dict) -> list[str]:
    """Per scenario and figure, the keys ranked by how far one of their ends (the
    smallest or the largest value) moves the median from the shared point's, in % of
    it; each end with the 95 % bootstrap interval of its change (seeds resampled in
    pairs where it ran the shared point's seeds, as a sweep's points do): "beyond
    noise" where that interval excludes 0. Both ends are given, since an effect need
    not be monotonic (a value can be best where it is)."""
    lines = []
    figures = ("total_collected", "time_to_first_detection_s",
               "collection_rate_after_detection")
    for scenario, part in frame[frame["kind"] == "pheromone"].groupby("scenario"):
        base = part[part["varied"] == "none"]
        for metric in figures:
            shared = _figure_values(base, metric).groupby(base["seed"]).first()
            ref = shared.median()
            moves = []
            for key in points["keys"]:
                x = axis_column(points, key)
                rows = part[part["varied"] == key]
                if not len(rows) or not ref or not np.isfinite(ref):
                    continue
                values = _figure_values(rows, metric)
                ends = []
                for v in sorted(rows[x].unique()):
                    end = values[rows[x] == v].groupby(rows["seed"]).first()
                    paired = list(end.index) == list(shared.index)
                    ci = difference_interval(end.to_numpy(), shared.to_numpy(), paired=paired)
                    ends.append((v, end.median(), ci))
                moves.append((max(abs(m - ref) for _, m, _ in ends) / abs(ref), key, ends))
            moves.sort(key=lambda r: -r[0])
            if moves:
                lines.append(f"scenario {scenario}, {METRICS[metric]} (shared point {ref:.4g}): "
                             + "; ".join(f"{key} " + ", ".join(_end(x, m, ref, ci)
                                                               for x, m, ci in ends)
                                         for _, key, ends in moves) + ".")
    return lines


def _end(x, median, ref, ci) -> str:
    text = f"x{x:g} {median:.4g} ({100 * (median - ref) / abs(ref):+.0f} %"
    if ci is not None:
        text += f", change {ci[0]:.3g} to {ci[1]:.3g}"
        if ci[0] > 0 or ci[1] < 0:
            text += ", beyond noise"
    return text + ")"


def headlines(frame: pd.DataFrame, points: dict) -> list[str]:
    if points.get("design") == "one-at-a-time":
        return sensitivity(frame, points)
    if points["keys"] == ["robots.count"]:
        return swarm_size(frame)
    return []


OVERVIEW = ("total_collected", "time_to_first_detection_s", "collection_rate_after_detection")


def overview_lines(frame: pd.DataFrame, points: dict) -> dict:
    """{(scenario, figure, key): median by scale as % of the shared point's median} of
    a one-at-a-time sweep's scaled keys (the shared point is every key's scale 1)."""
    keys = [k for k in points["keys"] if k in points.get("scaled", [])]
    if points.get("design") != "one-at-a-time":
        return {}
    out = {}
    part = frame[frame["kind"] == "pheromone"]
    for scenario, runs in part.groupby("scenario"):
        base = runs[runs["varied"] == "none"]
        for metric in OVERVIEW:
            ref = _figure_values(base, metric).median()
            for key in keys:
                rows = runs[runs["varied"] == key]
                if not len(rows) or not ref or not np.isfinite(ref):
                    continue
                med = _figure_values(rows, metric).groupby(rows[axis_column(points, key)]
                                                           ).median()
                med.loc[1.0] = ref
                out[(scenario, metric, key)] = 100 * med.sort_index() / ref
    return out


def overview_figure(frame: pd.DataFrame, points: dict, path: Path) -> Path | None:
    """The overview_lines side by side: a column per scenario, a row per headline
    figure, a line per key; None for other sweeps."""
    lines = overview_lines(frame, points)
    if not lines:
        return None
    scenarios = sorted({s for s, _, _ in lines})
    fig = Figure(figsize=(4.2 * len(scenarios), 3.0 * len(OVERVIEW)), dpi=100,
                 layout="constrained")
    axes = fig.subplots(len(OVERVIEW), len(scenarios), squeeze=False)
    scales = sorted({float(v) for line in lines.values() for v in line.index})
    for (scenario, metric, key), line in lines.items():
        ax = axes[OVERVIEW.index(metric)][scenarios.index(scenario)]
        ax.plot(line.index, line.to_numpy(), "o-", label=key)
    for row, metric in enumerate(OVERVIEW):
        for col, scenario in enumerate(scenarios):
            ax = axes[row][col]
            ax.axhline(100, color="0.5", lw=0.8)
            ax.set_xscale("log", base=2)
            ax.set_xticks(scales, [f"x{v:g}" for v in scales])
            ax.set_title(f"scenario {scenario}: {METRICS[metric]}", fontsize=9)
            ax.set_xlabel("scale of the key's value")
            ax.set_ylabel("% of the shared point's median")
            ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=7)
    fig.savefig(path, format="png")
    return path


# --- the page -----------------------------------------------------------------------------


def write_report(folder) -> list[Path]:
    """report.md, report.html and the figures (fig_<metric>_<key>.png) in the folder."""
    folder = Path(folder)
    frame, points = load(folder)
    figs = []
    if len(frame):
        for key in points["keys"]:
            for metric in METRICS:
                slug = f"fig_{metric}_{key.replace('.', '_')}.png"
                figs.append((key, metric, figure(frame, points, metric, key, folder / slug)))
    heads = headlines(frame, points) if len(frame) else []
    overview = overview_figure(frame, points, folder / "fig_overview.png") if len(frame) \
        else None
    counts = frame.groupby(["scenario", "kind"]).size().to_dict() if len(frame) else {}
    title = f"Sweep {points['name']}"
    runs = ", ".join(f"{s} {k}: {n}" for (s, k), n in counts.items()) or "none finished"
    md = [f"# {title}", "", f"Spec: `{points['spec']}` ({points['design']}); swept: "
          + ", ".join(f"`{k}`" for k in points["keys"]) + f". Runs: {runs}.", ""]
    if heads:
        md += ["## Headline", ""] + [f"- {h}" for h in heads] + [""]
    if overview is not None:
        md += ["## The keys side by side", "", f"![]({overview.name})", ""]
    md += ["## Figures", ""] + [f"### {METRICS[m]} against {k}\n\n![]({p.name})\n"
                                for k, m, p in figs]
    (folder / "report.md").write_text("\n".join(md) + "\n")
    e = html.escape
    page = [f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{e(title)}</title>"
            "<style>body{font-family:sans-serif;max-width:1400px;margin:1em auto;padding:0 "
            "1em}img{max-width:100%}</style></head><body>", f"<h1>{e(title)}</h1>",
            f"<p>Spec <code>{e(points['spec'])}</code> ({e(points['design'])}); runs: "
            f"{e(runs)}.</p>"]
    if heads:
        page += ["<h2>Headline</h2><ul>"] + [f"<li>{e(h)}</li>" for h in heads] + ["</ul>"]
    if overview is not None:
        data = base64.b64encode(overview.read_bytes()).decode("ascii")
        page.append("<h2>The keys side by side</h2>"
                    f"<img alt='overview' src='data:image/png;base64,{data}'>")
    page.append("<h2>Figures</h2>")
    for k, m, p in figs:
        data = base64.b64encode(p.read_bytes()).decode("ascii")
        page.append(f"<h3>{e(METRICS[m])} against {e(k)}</h3>"
                    f"<img alt='{e(m)}' src='data:image/png;base64,{data}'>")
    page.append("</body></html>\n")
    (folder / "report.html").write_text("\n".join(page))
    return [folder / "report.md", folder / "report.html"] + [p for _, _, p in figs] \
        + ([overview] if overview is not None else [])
