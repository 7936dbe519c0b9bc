"""Figures 4.1-4.7 of the thesis from a results folder (matplotlib, Agg backend);
4.8-4.10 are taiphero.reports.paths.

Every figure is drawn on a bare matplotlib Figure (no pyplot state, so nothing leaks
between figures or threads) of a fixed pixel size, SIZES[number], and saved as PNG.
Boxes use the tables' quartiles (taiphero.reports.stats); the thesis's medians (or
means, for the rates) are drawn beside ours as red diamonds.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from matplotlib.patches import Circle  # noqa: E402

from taiphero.core.maps import OccupancyMap  # noqa: E402
from taiphero.reports.density import Place  # noqa: E402
from taiphero.reports.stats import hinges  # noqa: E402
from taiphero.reports.thesis import BASELINE_OF, DURATION_S, RESULTS  # noqa: E402

DPI = 100
# figure number -> (width, height) in pixels
SIZES = {"4.1": (900, 500), "4.2": (900, 500), "4.3": (900, 500), "4.4": (1500, 480),
         **{n: (1300, 520) for n in ("4.5", "4.6", "4.7")}}
# figures 4.8-4.10 (taiphero.reports.paths) are sized by their number of runs
SCENARIOS = tuple(RESULTS)
PHEROMONE, BASELINE, THESIS = "tab:blue", "tab:orange", "tab:red"


def _figure(number: str) -> Figure:
    w, h = SIZES[number]
    return Figure(figsize=(w / DPI, h / DPI), dpi=DPI, layout="constrained")


def _save(fig: Figure, path: Path) -> Path:
    fig.savefig(path, dpi=DPI, format="png")  # no bbox "tight": keep the pixel size
    return path


def _box(values) -> dict | None:
    """matplotlib bxp statistics from hinges; whiskers reach the furthest values
    within 1.5 box lengths, as boxplot's default."""
    v = np.asarray([x for x in values if x == x], dtype=np.float64)
    if not len(v):
        return None
    q1, med, q3 = (float(x) for x in hinges(v))
    lo, hi = q1 - 1.5 * (q3 - q1), q3 + 1.5 * (q3 - q1)
    inside = v[(v >= lo) & (v <= hi)]
    return {"q1": q1, "med": med, "q3": q3, "mean": float(v.mean()),
            "whislo": float(inside.min()), "whishi": float(inside.max()),
            "fliers": v[(v < lo) | (v > hi)]}


# (column, y label, thesis value index into RESULTS (pheromone, baseline), thesis statistic)
BOXPLOTS = {
    "4.1": ("total_collected", "total collected (quality)", (0, 1), "median"),
    "4.2": ("time_to_first_detection_s", "time until a resource is detected (s)", (2, 3),
            "median"),
    "4.3": ("collection_rate_after_detection", "collection rate after detection (q/s)",
            (4, 5), "mean"),
}


def boxplot(frame, number: str, path: Path) -> Path:
    """Figures 4.1-4.3: per scenario, the pheromone runs beside the baseline runs."""
    column, label, (ti, tbi), stat = BOXPLOTS[number]
    fig = _figure(number)
    ax = fig.add_subplot()
    ticks, names = [], []
    for i, name in enumerate(SCENARIOS):
        for k, (cond, colour, t_index) in enumerate((
                (f"{name}-pheromone", PHEROMONE, ti),
                (f"{BASELINE_OF[name]}-baseline", BASELINE, tbi))):
            x = 3 * i + k
            rows = frame[frame["condition"] == cond] if len(frame) else frame
            box = _box(rows[column].tolist()) if len(rows) and column in rows else None
            kind = "pheromone" if k == 0 else "baseline" + (
                f" ({BASELINE_OF[name]}'s)" if BASELINE_OF[name] != name else "")
            ticks.append(x)
            names.append(f"{name}\n{kind}\n{len(rows)} runs")
            if box is None:
                ax.text(x, 0.5, "no values", transform=ax.get_xaxis_transform(),
                        ha="center", va="center", color="grey", rotation=90)
            else:
                ax.bxp([box], positions=[x], widths=0.6, showmeans=(stat == "mean"),
                       patch_artist=True, boxprops={"facecolor": colour, "alpha": 0.6},
                       medianprops={"color": "black"},
                       meanprops={"marker": "^", "markerfacecolor": "black",
                                  "markeredgecolor": "black"})
            ax.plot([x + 0.42], [RESULTS[name][t_index]], "D", color=THESIS, ms=7,
                    label=f"thesis {stat}" if (i, k) == (0, 0) else None)
    ax.set_xticks(ticks, names, fontsize=8)
    ax.set_ylabel(label)
    ax.set_ylim(bottom=0)
    ax.grid(axis="y", alpha=0.3)
    if stat == "mean":
        ax.plot([], [], "^", color="black", label="our mean")
    ax.legend(loc="upper left")
    ax.set_title(f"Figure {number}: {label}\n(boxes: quartiles and median, whiskers: "
                 "1.5 box lengths)", fontsize=11)
    return _save(fig, path)


def collected_over_time(runs, duration: float, step: float) -> tuple[np.ndarray, np.ndarray]:
    """(t, cumulative quality delivered (runs, len(t))) from the runs' events.csv."""
    t = np.arange(0.0, duration + 1e-9, step)
    curves = []
    for run in runs:
        ev = run.events()
        d = ev[ev["event"] == "delivered"].sort_values("t")
        cum = np.concatenate([[0.0], np.cumsum(d["quality"].to_numpy(np.float64))])
        curves.append(cum[np.searchsorted(d["t"].to_numpy(np.float64), t, side="right")])
    return t, np.array(curves)


def collection(series: dict, path: Path) -> Path:
    """Figure 4.4. series: scenario -> {"pheromone"|"baseline": (t, curves, label)},
    each panel the median over runs and the band between the quartiles."""
    fig = _figure("4.4")
    axes = fig.subplots(1, len(SCENARIOS), squeeze=False)[0]
    for ax, name in zip(axes, SCENARIOS, strict=True):
        got = series.get(name, {})
        for kind, colour, t_index in (("pheromone", PHEROMONE, 0), ("baseline", BASELINE, 1)):
            if kind not in got:
                continue
            t, curves, label = got[kind]
            q1, med, q3 = hinges(curves, axis=0)
            ax.fill_between(t, q1, q3, color=colour, alpha=0.25, lw=0)
            ax.plot(t, med, color=colour, label=f"{label}: median, quartiles "
                    f"({len(curves)} runs)")
            # the thesis's final median, at the end of the thesis's experiment; runs
            # much shorter than it get the values in words rather than a squashed plot
            end = DURATION_S[BASELINE_OF[name] if kind == "baseline" else name]
            if t[-1] >= 0.9 * end:
                ax.plot([end], [RESULTS[name][t_index]], "D", color=THESIS, ms=7,
                        label="thesis median total" if kind == "pheromone" else None)
            else:
                ax.text(0.98, 0.04 + 0.07 * t_index, f"thesis {kind}: "
                        f"{RESULTS[name][t_index]:g} at {end:g} s", transform=ax.transAxes,
                        ha="right", color=THESIS, fontsize=8,
                        bbox={"fc": "white", "alpha": 0.8, "lw": 0})
        if not got:
            ax.text(0.5, 0.5, "no runs", transform=ax.transAxes, ha="center", color="grey")
        ax.set_title(f"scenario {name}")
        ax.set_xlabel("time (s)")
        ax.set_ylabel("collected (quality)")
        ax.set_ylim(bottom=0)
        ax.grid(alpha=0.3)
        if got:
            ax.legend(loc="upper left", fontsize=8)
    fig.suptitle("Figure 4.4: resources collected over time, pheromone runs vs. baseline")
    return _save(fig, path)


def _extent(occ: OccupancyMap) -> tuple[float, float, float, float]:
    # axes in the map's frame, in metres from its origin's position (the world frame
    # when the origin's yaw is 0, as in every built-in scenario)
    ox, oy, _ = occ.frame.origin
    w, h = occ.frame.size_m
    return ox, ox + w, oy, oy + h


def _map_axes(ax, occ: OccupancyMap, home: Place, resources: list[Place]) -> None:
    """The map (walls dark, free white, unknown grey), home and the resources."""
    img = np.where(occ.unknown_mask(), 0.8, np.where(occ.occupied_mask(), 0.1, 1.0))
    ax.imshow(img, cmap="gray", vmin=0, vmax=1, origin="lower", extent=_extent(occ),
              interpolation="nearest")
    f = occ.frame
    ox, oy, _ = f.origin

    def at(p):  # world -> the axes' frame
        cx, cy = f.world_to_cell(p.x, p.y)
        return ox + float(cx) * f.resolution, oy + float(cy) * f.resolution

    hx, hy = at(home)
    ax.plot(hx, hy, "x", color="red", ms=10, mew=2.5)
    ax.annotate("home", (hx, hy), (6, 6), textcoords="offset points", color="red")
    for r in resources:
        x, y = at(r)
        ax.add_patch(Circle((x, y), r.radius, fill=False, ec="lime", lw=1.5))
        # beside the circle, on the side toward the map's centre (clear of the walls)
        left = x > (_extent(occ)[0] + _extent(occ)[1]) / 2
        ax.annotate(f"{r.name} (q {r.quality:g})", (x - r.radius if left else x + r.radius, y),
                    (-3 if left else 3, 0), textcoords="offset points", color="green",
                    fontsize=9, ha="right" if left else "left", va="center")
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")


def density(number: str, name: str, occ: OccupancyMap, home: Place, resources: list[Place],
            pheromone: np.ndarray | None, positions: np.ndarray | None, runs: int,
            path: Path) -> Path:
    """Figures 4.5-4.7: (a) pheromone density, (b) position density, over the map."""
    fig = _figure(number)
    axes = fig.subplots(1, 2)
    panels = ((axes[0], pheromone, "(a) relative pheromone density", "inferno_r"),
              (axes[1], positions, "(b) robot position density (KDE)", "viridis_r"))
    for ax, dens, title, cmap in panels:
        _map_axes(ax, occ, home, resources)
        if dens is None or not dens.max() > 0:
            ax.text(0.5, 0.5, "no data" if dens is None else "zero everywhere",
                    transform=ax.transAxes, ha="center", color="grey")
        if dens is not None:
            # the map shows through where the density is ~0, and the walls stay visible
            shown = np.ma.masked_where((dens <= 0.01) | ~occ.free_mask(), dens)
            im = ax.imshow(shown, cmap=cmap, vmin=0, vmax=1, origin="lower", alpha=0.85,
                           extent=_extent(occ), interpolation="bilinear")
            fig.colorbar(im, ax=ax, shrink=0.8, label="fraction of the maximum")
        ax.set_title(title)
    fig.suptitle(f"Figure {number}: density of pheromone and robot position over all "
                 f"{runs} runs, scenario {name}")
    return _save(fig, path)
