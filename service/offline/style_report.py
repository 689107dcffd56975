"""Write the driving-behaviour report: report.json, report.md (paper layout) and PNGs.

report.md mirrors the paper's section 3: Tables 4-7 (variables per driver x district),
Table 8 (KMO, Bartlett), Table 9 (variance explained), Table 10 (component matrix).
PNGs: ``scree.png``, ``biplot.png`` and, for drive-log inputs, ``style-timeline.png``.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import matplotlib
import numpy as np
from matplotlib.figure import Figure
from numpy.typing import NDArray

from packtherm.models.style.features import (
    FEATURE_NAMES,
    FEATURE_TITLES,
    FeatureSettings,
    StyleThresholds,
)
from packtherm.models.style.pca import PcaResult
from packtherm.service.offline.style_table import FeatureTable

# The paper's grouping of the variables into Tables 4-7, and its decimals.
PAPER_TABLES = (
    ("Table 4. Speed", ("max_speed_kmh", "mean_speed_kmh")),
    ("Table 5. Acceleration", ("max_accel_mps2", "mean_accel_mps2")),
    ("Table 6. Deceleration", ("max_decel_mps2", "mean_decel_mps2")),
    ("Table 7. Idle ratio", ("idle_ratio",)),
)
DIGITS = {"mean_speed_kmh": 1, "max_speed_kmh": 1, "idle_ratio": 3}
SHORT_NAMES = {
    "mean_speed_kmh": "avg speed",
    "max_speed_kmh": "max speed",
    "mean_accel_mps2": "avg accel",
    "max_accel_mps2": "max accel",
    "mean_decel_mps2": "avg decel",
    "max_decel_mps2": "max decel",
    "idle_ratio": "idle ratio",
}


@dataclass(frozen=True)
class DriveTrace:
    """One drive log's samples and style labels, for the timeline plot."""

    driver: str
    time_s: NDArray[np.float64]
    speed_kmh: NDArray[np.float64]
    aggressive: NDArray[np.bool_]
    segments: Sequence[str] | None


@dataclass(frozen=True)
class StyleSetup:
    """What the drive-log analysis used, stated in the report."""

    thresholds: StyleThresholds
    settings: FeatureSettings


def write_report(
    out_dir: Path,
    source: str,
    table: FeatureTable,
    result: PcaResult,
    traces: Sequence[DriveTrace] = (),
    setup: StyleSetup | None = None,
) -> list[Path]:
    """Write every report file into out_dir (created); returns their paths."""
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = [out_dir / "report.json", out_dir / "report.md", out_dir / "scree.png"]
    paths[0].write_text(json.dumps(report_dict(table, result), indent=2) + "\n")
    paths[1].write_text(_markdown(source, table, result, traces, setup))
    _scree_plot(paths[2], result)
    paths.append(out_dir / "biplot.png")
    _biplot(paths[-1], table, result)
    if traces:
        paths.append(out_dir / "style-timeline.png")
        _timeline_plot(paths[-1], traces, setup)
    return paths


def report_dict(table: FeatureTable, result: PcaResult) -> dict:
    """The report.json content (plain floats, variables keyed by name)."""
    names = result.variables
    return {
        "features": [
            {"driver": d, "district": s, **dict(zip(names, map(float, row), strict=True))}
            for d, s, row in zip(table.drivers, table.districts, table.values, strict=True)
        ],
        "eigenvalues": result.eigenvalues.tolist(),
        "variance_pct": result.variance_pct.tolist(),
        "cumulative_pct": result.cumulative_pct.tolist(),
        "loadings": {v: result.loadings[j].tolist() for j, v in enumerate(names)},
        "kmo": result.kmo,
        "kmo_per_variable": dict(zip(names, result.kmo_per_variable.tolist(), strict=True)),
        "bartlett_chi2": result.bartlett_chi2,
        "bartlett_df": result.bartlett_df,
        "bartlett_p": result.bartlett_p,
        "n_components_kaiser": result.n_components_kaiser,
    }


def shown_components(result: PcaResult) -> int:
    """Components printed in the component matrix: the Kaiser ones, at least two."""
    return min(len(result.eigenvalues), max(2, result.n_components_kaiser))


def _markdown(
    source: str,
    table: FeatureTable,
    result: PcaResult,
    traces: Sequence[DriveTrace],
    setup: StyleSetup | None,
) -> str:
    lines = [
        "# Driving-behaviour analysis",
        "",
        f"Source: {source}; {result.n_samples} rows (driver x district) of "
        f"{len(result.variables)} behaviour variables.",
        "",
    ]
    if setup is not None:
        lines += _style_section(traces, setup)
    lines += _variable_tables(table)
    lines += _adequacy_section(result)
    lines += _variance_section(result)
    lines += _loadings_section(result)
    lines += _scores_section(table, result)
    return "\n".join(lines) + "\n"


def _style_section(traces: Sequence[DriveTrace], setup: StyleSetup) -> list[str]:
    thr, st = setup.thresholds, setup.settings
    lines = [
        "## Driving style (Table 3)",
        "",
        f"Aggressive: acceleration >= {thr.accel_mps2:g} m/s^2 or <= {thr.decel_mps2:g} m/s^2; "
        "gentle otherwise. Averages of acceleration/deceleration are over samples beyond "
        f"+/-{st.dead_band_mps2:g} m/s^2; idle = speed < {st.idle_speed_kmh:g} km/h.",
        "",
        "| Driver | Samples | Duration (s) | Aggressive share |",
        "|---|---:|---:|---:|",
    ]
    for tr in traces:
        lines.append(
            f"| {tr.driver} | {tr.time_s.size} | {tr.time_s[-1] - tr.time_s[0]:.0f} "
            f"| {tr.aggressive.mean():.3f} |"
        )
    return [*lines, ""]


def _variable_tables(table: FeatureTable) -> list[str]:
    drivers = list(dict.fromkeys(table.drivers))
    districts = list(dict.fromkeys(table.districts))
    cells = {
        (d, s): row for d, s, row in zip(table.drivers, table.districts, table.values, strict=True)
    }
    col = {name: j for j, name in enumerate(FEATURE_NAMES)}
    if len(cells) < len(table.drivers):  # repeated driver x district: no grid, one row each
        lines = [
            "## Behaviour variables (Tables 4-7)",
            "",
            "| Driver | District | " + " | ".join(FEATURE_TITLES[n] for n in FEATURE_NAMES) + " |",
            "|---|---|" + "---:|" * len(FEATURE_NAMES),
        ]
        for d, s, row in zip(table.drivers, table.districts, table.values, strict=True):
            lines.append(
                f"| {d} | {s} | " + " | ".join(_fmt(n, row[col[n]]) for n in FEATURE_NAMES) + " |"
            )
        return [*lines, ""]
    lines = ["## Behaviour variables (Tables 4-7)", ""]
    for title, names in PAPER_TABLES:
        lines += [
            f"### {title}",
            "",
            "| Variable | District | " + " | ".join(f"Driver {d}" for d in drivers) + " |",
            "|---|---|" + "---:|" * len(drivers),
        ]
        for n in names:
            for k, s in enumerate(districts):
                values = [_fmt(n, cells[d, s][col[n]]) if (d, s) in cells else "-" for d in drivers]
                head = FEATURE_TITLES[n] if k == 0 else ""
                lines.append(f"| {head} | {s} | " + " | ".join(values) + " |")
        lines.append("")
    return lines


def _adequacy_section(result: PcaResult) -> list[str]:
    ok = result.kmo >= 0.6 and result.bartlett_p < 0.05
    verdict = (
        "adequate for PCA (KMO >= 0.6 and Bartlett p < 0.05, the paper's criteria)"
        if ok
        else "NOT adequate for PCA by the paper's criteria (KMO >= 0.6 and Bartlett p < 0.05)"
    )
    lines = [
        "## KMO and Bartlett's test (Table 8)",
        "",
        "| KMO and Bartlett's Test | | |",
        "|---|---|---:|",
        f"| KMO Measure of Sampling Adequacy | | {result.kmo:.3f} |",
        f"| Bartlett's Test of Sphericity | Approx. Chi-Square | {result.bartlett_chi2:.3f} |",
        f"| | df | {result.bartlett_df} |",
        f"| | Sig. | {result.bartlett_p:.3g} |",
        "",
        f"The data are {verdict}.",
        "",
        "| Variable | KMO (MSA) |",
        "|---|---:|",
    ]
    for name, value in zip(result.variables, result.kmo_per_variable, strict=True):
        lines.append(f"| {FEATURE_TITLES.get(name, name)} | {value:.3f} |")
    return [*lines, ""]


def _variance_section(result: PcaResult) -> list[str]:
    lines = [
        "## Total variance explained (Table 9)",
        "",
        "| Components | Total | % of Variance | Cumulative% |",
        "|---|---:|---:|---:|",
    ]
    for k, (ev, pct, cum) in enumerate(
        zip(result.eigenvalues, result.variance_pct, result.cumulative_pct, strict=True)
    ):
        lines.append(f"| PC{k + 1} | {ev:.3f} | {pct:.3f} | {cum:.3f} |")
    return [
        *lines,
        "",
        f"Kaiser criterion (eigenvalue > 1): {result.n_components_kaiser} component(s).",
        "",
    ]


def _loadings_section(result: PcaResult) -> list[str]:
    m = shown_components(result)
    lines = [
        "## Component matrix (Table 10)",
        "",
        "Loadings = correlation of each variable with each component; each component's "
        "sign is chosen so that its loadings sum to a positive number.",
        "",
        "| Variable | " + " | ".join(f"PC{k + 1}" for k in range(m)) + " |",
        "|---|" + "---:|" * m,
    ]
    for j, name in enumerate(result.variables):
        values = " | ".join(f"{x:.3f}" for x in result.loadings[j, :m])
        lines.append(f"| {FEATURE_TITLES.get(name, name)} | {values} |")
    lines.append("")
    for k in range(min(m, max(1, result.n_components_kaiser))):
        main = [SHORT_NAMES.get(v, v) for v in result.variables if result.component_of(v)[0] == k]
        lines.append(f"- PC{k + 1} is mainly: {', '.join(main) or '(no variable loads most here)'}")
    return [*lines, ""]


def _scores_section(table: FeatureTable, result: PcaResult) -> list[str]:
    m = shown_components(result)
    scores = result.scores(table.values)
    lines = [
        "## Component scores",
        "",
        "| Driver | District | " + " | ".join(f"PC{k + 1}" for k in range(m)) + " |",
        "|---|---|" + "---:|" * m,
    ]
    for d, s, row in zip(table.drivers, table.districts, scores, strict=True):
        lines.append(f"| {d} | {s} | " + " | ".join(f"{x:.3f}" for x in row[:m]) + " |")
    lines += [
        "",
        "Mean score per driver (over the driver's districts):",
        "",
        "| Driver | " + " | ".join(f"PC{k + 1}" for k in range(m)) + " |",
        "|---|" + "---:|" * m,
    ]
    drivers = np.asarray(table.drivers)
    for d in dict.fromkeys(table.drivers):
        mean = scores[drivers == d, :m].mean(axis=0)
        lines.append(f"| {d} | " + " | ".join(f"{x:.3f}" for x in mean) + " |")
    return [*lines, ""]


def _fmt(name: str, value: float) -> str:
    return f"{value:.{DIGITS.get(name, 2)}f}"


def _scree_plot(path: Path, result: PcaResult) -> None:
    k = np.arange(1, len(result.eigenvalues) + 1)
    fig = Figure(figsize=(6.4, 4.2), layout="constrained")
    ax = fig.subplots()
    ax.plot(k, result.eigenvalues, "o-", color="tab:blue", label="eigenvalue")
    ax.axhline(1.0, color="tab:red", ls="--", lw=1, label="Kaiser criterion (eigenvalue = 1)")
    ax.set_xlabel("principal component")
    ax.set_ylabel("eigenvalue of the correlation matrix")
    ax.set_xticks(k, [f"PC{i}" for i in k])
    ax2 = ax.twinx()
    ax2.plot(k, result.cumulative_pct, "s:", color="tab:gray", label="cumulative variance")
    ax2.set_ylabel("cumulative variance (%)")
    ax2.set_ylim(0, 105)
    lines = ax.get_legend_handles_labels()
    lines2 = ax2.get_legend_handles_labels()
    ax.legend(lines[0] + lines2[0], lines[1] + lines2[1], loc="center right")
    ax.set_title(f"Scree plot ({result.n_samples} rows, KMO {result.kmo:.3f})")
    fig.savefig(path, dpi=120)


DISTRICT_MARKERS = "osD^vPX*hp"


def _biplot(path: Path, table: FeatureTable, result: PcaResult) -> None:
    biplot_figure(table, result).savefig(path, dpi=120)


def biplot_figure(table: FeatureTable, result: PcaResult) -> Figure:
    """Loadings as arrows, rows as points: colour = driver, marker = district (two legends,
    outside the axes, so no label sits on a point); variable labels nudged apart."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.lines import Line2D

    scores = result.scores(table.values)[:, :2]
    scores = scores / np.sqrt(result.eigenvalues[:2])  # unit-variance scores share the axes
    scores = scores / np.abs(scores).max()
    fig = Figure(figsize=(8.6, 6.0), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    drivers = list(dict.fromkeys(table.drivers))
    districts = list(dict.fromkeys(table.districts))
    colours = matplotlib.colormaps["tab10"]
    marker = {s: DISTRICT_MARKERS[k % len(DISTRICT_MARKERS)] for k, s in enumerate(districts)}
    for (x, y), d, s in zip(scores, table.drivers, table.districts, strict=True):
        ax.scatter(
            x, y, color=colours(drivers.index(d) % 10), marker=marker[s], s=46,
            edgecolors="black", linewidths=0.4, zorder=3,
        )  # fmt: skip
    labels = []
    for j, name in enumerate(result.variables):
        x, y = result.loadings[j, :2]
        ax.annotate("", (x, y), (0, 0), arrowprops={"arrowstyle": "->", "color": "black"})
        labels.append(
            ax.text(x * 1.1, y * 1.1, SHORT_NAMES.get(name, name), ha="center", va="center",
                    fontsize=9, zorder=4, bbox={"fc": "white", "ec": "none", "alpha": 0.7, "pad": 1})
        )  # fmt: skip
    ax.axhline(0, color="gray", lw=0.5)
    ax.axvline(0, color="gray", lw=0.5)
    ax.set_xlim(-1.3, 1.3)
    ax.set_ylim(-1.3, 1.3)
    ax.set_aspect("equal")
    pct = result.variance_pct
    ax.set_xlabel(f"PC1 ({pct[0]:.1f} % of variance): loading / scaled score")
    ax.set_ylabel(f"PC2 ({pct[1]:.1f} % of variance): loading / scaled score")
    ax.set_title("Loadings (arrows) and driver x district rows (points, scaled to fit)")
    by_driver = [
        Line2D([], [], ls="", marker="o", color=colours(i % 10), markeredgecolor="black",
               markeredgewidth=0.4, label=d)
        for i, d in enumerate(drivers)
    ]  # fmt: skip
    fig.legend(handles=by_driver, title="driver (colour)", loc="outside right upper", fontsize=8)
    if len(districts) > 1:
        by_district = [
            Line2D([], [], ls="", marker=marker[s], color="0.55", markeredgecolor="black",
                   markeredgewidth=0.4, label=s)
            for s in districts
        ]  # fmt: skip
        fig.legend(
            handles=by_district, title="district (marker)", loc="outside right lower", fontsize=8
        )
    _spread_labels(fig, ax, labels)
    return fig


def _spread_labels(fig: Figure, ax, texts: list, rounds: int = 200) -> None:
    """Nudge text labels apart until no two of their boxes overlap (a few rounds of pairwise
    pushes along the line between their centres, in display space)."""
    fig.canvas.draw()  # lay out first: the boxes are measured where they will be drawn
    renderer = fig.canvas.get_renderer()  # type: ignore[attr-defined]  # Agg's, after draw()
    to_data = ax.transData.inverted()
    for _ in range(rounds):
        boxes = [t.get_window_extent(renderer).expanded(1.08, 1.25) for t in texts]
        moved = False
        for i in range(len(texts)):
            for j in range(i + 1, len(texts)):
                a, b = boxes[i], boxes[j]
                if not a.overlaps(b):
                    continue
                dx = (b.x0 + b.x1 - a.x0 - a.x1) / 2
                dy = (b.y0 + b.y1 - a.y0 - a.y1) / 2
                # push along the axis of least overlap, half each way
                ox = min(a.x1, b.x1) - max(a.x0, b.x0)
                oy = min(a.y1, b.y1) - max(a.y0, b.y0)
                if oy <= ox:
                    step = np.array([0.0, (oy / 2 + 1) * (1 if dy >= 0 else -1)])
                else:
                    step = np.array([(ox / 2 + 1) * (1 if dx >= 0 else -1), 0.0])
                for t, sign in ((texts[i], -1), (texts[j], 1)):
                    px = ax.transData.transform(t.get_position()) + sign * step
                    t.set_position(tuple(to_data.transform(px)))
                boxes[i] = texts[i].get_window_extent(renderer).expanded(1.08, 1.25)
                boxes[j] = texts[j].get_window_extent(renderer).expanded(1.08, 1.25)
                moved = True
        if not moved:
            return


def _timeline_plot(path: Path, traces: Sequence[DriveTrace], setup: StyleSetup | None) -> None:
    fig = Figure(figsize=(9.0, 2.2 * len(traces) + 0.6), layout="constrained")
    axes = fig.subplots(len(traces), 1, squeeze=False)
    thr = setup.thresholds if setup else None
    for ax, tr in zip(axes[:, 0], traces, strict=True):
        t = tr.time_s - tr.time_s[0]
        ax.plot(t, tr.speed_kmh, color="tab:blue", lw=0.8, label="speed")
        ax.plot(
            t[tr.aggressive], tr.speed_kmh[tr.aggressive], ".", color="tab:red", ms=3,
            label="aggressive sample"
            + (f" (a >= {thr.accel_mps2:g} or <= {thr.decel_mps2:g} m/s^2)" if thr else ""),
        )  # fmt: skip
        if tr.segments is not None:
            seg = np.asarray(tr.segments)
            for k in np.flatnonzero(seg[1:] != seg[:-1]) + 1:
                ax.axvline(t[k], color="gray", ls="--", lw=0.8)
            starts = np.concatenate(([0], np.flatnonzero(seg[1:] != seg[:-1]) + 1))
            for k in starts:
                ax.text(t[k], 1.0, f" {seg[k]}", transform=ax.get_xaxis_transform(), va="top")
        ax.set_ylabel("speed (km/h)")
        ax.set_title(
            f"driver {tr.driver}: aggressive share {tr.aggressive.mean():.1%}", fontsize=10
        )
        ax.legend(loc="upper right", fontsize=8)
    axes[-1, 0].set_xlabel("time since start of the log (s)")
    fig.savefig(path, dpi=110)
