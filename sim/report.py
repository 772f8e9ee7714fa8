"""A sweep's report files: the tables, results.json, summary.md and plots.

The statistics come from :mod:`sim.summary` and the tables from :mod:`sim.tables`;
this module turns them and the run records into files, each written whole or
not at all. Each table is written as CSV (``results.csv`` per stop, ``runs.csv``
per run, ``timings.csv`` the clock per stop) and as Parquet beside it.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from safpick.sim import tables
from safpick.sim.atomic import atomic_path, write_atomically, write_json_atomically
from safpick.sim.results import RunRecord
from safpick.sim.summary import (
    GroupSummary,
    MeanCI,
    TimeAwareChange,
    TrialSummary,
    canonical_order,
    comparable,
    mean_ci,
    summarise,
)


def to_csv(rows: list[dict[str, object]], columns: dict[str, tables.Column]) -> str:
    """The header always, then the rows; floats in their shortest exact form (the same file for the
    same numbers), booleans as pandas reads them back (True / False)."""
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=list(columns), lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: repr(v) if isinstance(v, float) else v for k, v in row.items()})
    return buffer.getvalue()


def write_parquet(rows: list[dict[str, object]], columns: dict[str, tables.Column], path: Path) -> None:
    """The same table with each column's type stated, so an empty table keeps its schema too."""
    import pandas as pd

    # Text as pandas's own default for text (what read_csv gives back), so the two read alike.
    dtypes = {int: "int64", float: "float64", str: str, bool: "bool"}
    frame = pd.DataFrame(rows, columns=list(columns))
    frame = frame.astype({name: dtypes[column.kind] for name, column in columns.items()})
    with atomic_path(path) as tmp:
        frame.to_parquet(tmp, index=False)


def _picked_note(picked_diff: float) -> str:
    """A mark on a time difference that compares unequal work (a missed head saves its pick time)."""
    return "" if math.isnan(picked_diff) or abs(picked_diff) < 0.05 else f" ({picked_diff:+.1f} picked)"


def _fmt(value: MeanCI | tuple[float, float], digits: int = 1) -> str:
    mean, half = (value.mean, value.half_width) if isinstance(value, MeanCI) else value
    if math.isnan(half):
        return f"{mean:.{digits}f}"
    return f"{mean:.{digits}f} ± {half:.{digits}f}"


def _p(value: float) -> str:
    if math.isnan(value):
        return "–"
    return f"{value:.2g}" if value >= 1e-4 else "<1e-4"


def _pct(value: float) -> str:
    return "–" if math.isnan(value) else f"{value:.2f}%"


MARKDOWN_INTRO = (
    "Executed time is the robot's (driving + picking, in the physics); planning time is this "
    "computer's clock and is not included in it. ± is the 95% t-interval over seeds; "
    "differences are paired by seed (same field), with a paired t-test (raw, and Holm-adjusted over "
    "the planners compared with the same best) and a Wilcoxon signed-rank test (with fewer than 6 seeds "
    "its smallest possible p is above 0.05). The best planner is the fastest of those that picked the "
    "most heads; a difference marked '(-1.0 picked)' compares unequal work, as a missed head saves its "
    "pick time. Reachable heads pass the reach test at some stop; the others are reported unreachable."
)


@dataclass(frozen=True)
class ReportMeta:
    """What the report says about the sweep it reports (also results.json's ``meta``)."""

    runs: int
    scenarios: tuple[str, ...]
    planners: tuple[str, ...]
    """Planner labels, parameters included."""
    objectives: tuple[str, ...]
    seeds: str
    """The seed range, as ``first..last``."""
    row_length: str
    """Each scenario's row length as worked, e.g. ``3 m, 3 m``."""
    rows: str
    command: str
    """The command that ran the sweep, quoted for a shell."""

    @classmethod
    def of_records(cls, records: list[RunRecord], command: str) -> ReportMeta:
        """What the runs themselves say they cover, in the report's order of runs."""
        records = canonical_order(records)

        def firsts(values) -> tuple:
            return tuple(dict.fromkeys(values))

        seeds = sorted({r.key.seed for r in records})
        contiguous = bool(seeds) and seeds == list(range(seeds[0], seeds[-1] + 1))
        by_scenario = {r.key.scenario: r for r in records}  # a scenario's runs share its rows
        return cls(
            runs=len(records),
            scenarios=firsts(r.key.scenario for r in records),
            planners=firsts(r.key.planner for r in records),
            objectives=firsts(r.key.objective for r in records),
            seeds=f"{seeds[0]}..{seeds[-1]}" if contiguous else ", ".join(map(str, seeds)),
            row_length=", ".join(f"{r.row_length:g} m" for r in by_scenario.values()),
            rows=", ".join(str(r.rows) for r in by_scenario.values()),
            command=command,
        )


@dataclass(frozen=True)
class ReportFiles:
    tables: tuple[Path, ...]
    """Each table's CSV, then its Parquet."""
    json: Path
    summary: Path
    plots: tuple[Path, ...]

    @property
    def csv(self) -> Path:
        """results.csv, the per-stop table."""
        return self.tables[0]

    def all(self) -> list[Path]:
        return [*self.tables, self.json, self.summary, *self.plots]


def markdown(summary: TrialSummary, meta: ReportMeta) -> str:
    lines = [
        "# Virtual field trial",
        "",
        f"{meta.runs} runs: scenarios {', '.join(meta.scenarios)}; seeds {meta.seeds}; "
        f"row length {meta.row_length}; rows {meta.rows}.",
        MARKDOWN_INTRO,
        "",
        f"Command: `{meta.command}`",
        "",
    ]
    for group in summary.groups:
        lines += _group_table(group)
    if summary.problems:
        lines += [
            "## Runs the physics did not complete",
            "",
            "Their fields (scenario, objective, seed) are left out of the statistics for every planner.",
            "",
        ]
        lines += [f"- {line}" for line in summary.problems]
        lines.append("")
    if summary.time_aware:
        lines += _time_aware_table(summary.time_aware)
    if summary.weights:
        lines += ["## Trained weights", "", "| planner | model file | SHA-256 |", "|---|---|---|"]
        lines += [f"| {p} | `{w.file}` | `{w.sha256}` |" for p, w in sorted(summary.weights.items())]
        lines.append("")
        lines += [
            f"{n} run(s) of {p} record no weights (run files written before weights were recorded)."
            for p, n in sorted(summary.weights_unrecorded.items())
        ]
        lines += [""] if summary.weights_unrecorded else []
    return "\n".join(lines)


def _group_table(group: GroupSummary) -> list[str]:
    best = group.best
    lines = [
        f"## {group.scenario}, objective `{group.objective}`",
        "",
        "| planner | seeds | picked / reachable | executed time (s) | heads per hour | "
        f"planned tour (m) | TCP path (m) | retries | damaged parts | heads knocked out | "
        f"never detected | localisation misses | replans | planning (s/run) | with planning (s) | "
        f"vs {best} (s) | t-test p | Holm p | Wilcoxon p |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for planner, row in sorted(group.planners.items(), key=lambda kv: kv[1].executed_time_s.mean):
        diff = row.vs_best
        is_best = planner == best
        vs = "best" if is_best else _fmt((diff.mean, diff.half_width), 2) + _picked_note(diff.picked_diff)
        tests = ["–"] * 3 if is_best else [_p(diff.t_p), _p(diff.t_p_holm), _p(diff.wilcoxon_p)]
        lines.append(
            f"| {planner} | {row.seeds} | {row.picked:.1f} / {row.reachable:.1f} | "
            f"{_fmt(row.executed_time_s)} | {_fmt(row.heads_per_hour, 0)} | "
            f"{_fmt(row.tour_length_m, 2)} | {_fmt(row.path_length_m, 2)} | "
            f"{_fmt(row.retries, 1)} | {_fmt(row.damaged_parts, 1)} | {_fmt(row.heads_knocked_out, 1)} | "
            f"{_fmt(row.heads_never_detected, 1)} | {_fmt(row.localisation_failures, 1)} | "
            f"{_fmt(row.replans, 1)} | {_fmt(row.planning_time_s, 3)} | {_fmt(row.time_with_planning_s)} | "
            f"{vs} | " + " | ".join(tests) + " |"
        )
    lines.append("")
    return lines


def _time_aware_table(changes: tuple[TimeAwareChange, ...]) -> list[str]:
    lines = [
        "## Time-aware against length-optimal sequencing",
        "",
        "Executed time with the `time` objective (the motion model's time-cost matrix) minus executed "
        "time with the length objective, same planner, same fields.",
        "",
        "| scenario | planner | length objective | change (s) | reduction | t-test p | Wilcoxon p |",
        "|---|---|---|---|---|---|---|",
    ]
    for t in changes:
        c = t.change
        lines.append(
            f"| {t.scenario} | {t.planner} | {t.length_objective} | "
            f"{_fmt((c.mean, c.half_width), 2)}{_picked_note(c.picked_diff)} | "
            f"{_pct(t.reduction_pct)} | {_p(c.t_p)} | {_p(c.wilcoxon_p)} |"
        )
    lines.append("")
    return lines


def plot(records: list[RunRecord], out: Path) -> list[Path]:
    """executed_time.png, time_vs_length.png, per_stop.png; returns the paths written."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    planners = list(dict.fromkeys(r.key.planner for r in records))
    colours = {p: plt.cm.tab20(k % 20) for k, p in enumerate(planners)}
    return [
        _save_figure(_plot_executed_time(records, planners), out / "executed_time.png"),
        _save_figure(_plot_time_vs_length(records, planners, colours), out / "time_vs_length.png"),
        _save_figure(_plot_per_stop(records, colours), out / "per_stop.png"),
    ]


def _plot_executed_time(records: list[RunRecord], planners: list[str]):
    """Executed time against the best run on the same field (scenario and seed): paired, so the
    spread between fields does not hide the differences between planners. Each field is a point,
    with the mean and its 95% t-interval over fields. One panel per scenario, stacked, so a dozen
    planners stay readable."""
    import matplotlib.pyplot as plt

    scenarios = list(dict.fromkeys(r.key.scenario for r in records))
    objectives = list(dict.fromkeys(r.key.objective for r in records))
    best: dict[tuple[str, int], float] = {}
    usable = comparable(records)
    for r in usable:
        t = r.totals.executed_time_s
        if t > 0:  # a field with no reachable head takes no time: nothing to compare
            best[(r.key.scenario, r.key.seed)] = min(best.get((r.key.scenario, r.key.seed), math.inf), t)
    fig, axes = plt.subplots(
        len(scenarios),
        1,
        figsize=(max(6.5, 0.55 * len(planners) * len(objectives) + 2), 3.4 * len(scenarios) + 0.6),
        squeeze=False,
    )
    width = 0.8 / len(objectives)
    for ax, scenario in zip(axes[:, 0], scenarios, strict=True):
        for j, objective in enumerate(objectives):
            for k, p in enumerate(planners):
                rel = [
                    100 * (r.totals.executed_time_s / best[(scenario, r.key.seed)] - 1)
                    for r in usable
                    if (r.key.planner, r.key.scenario, r.key.objective) == (p, scenario, objective)
                    and (scenario, r.key.seed) in best
                ]
                if not rel:
                    continue
                x = k + (j - (len(objectives) - 1) / 2) * width
                label = objective if k == 0 else None
                # Every field a point; the mean with its 95% t-interval (the table's), not a box
                # that a handful of fields cannot draw.
                ax.scatter(np.full(len(rel), x), rel, s=9, color=plt.cm.tab10(j), alpha=0.6, label=label)
                ci = mean_ci(rel)
                error = None if math.isnan(ci.half_width) else ci.half_width
                ax.errorbar(x, ci.mean, yerr=error, fmt="_", ms=12, color="black", capsize=3, zorder=4)
        ax.set_xticks(range(len(planners)), planners, rotation=30, ha="right", fontsize=7)
        ax.set_title(scenario, fontsize=9)
        ax.set_ylabel("executed time above the best\nrun on the same field (%)", fontsize=8)
        ax.set_xlim(-0.6, len(planners) - 0.4)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(title="objective", fontsize=7, title_fontsize=7)
        ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    return fig


def _plot_time_vs_length(records: list[RunRecord], planners: list[str], colours: dict):
    """Each stop's executed picking time against its planned tour length, per planner."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 5))
    for p in planners:
        stops = [s for r in records if r.key.planner == p for s in r.stops if s.heads]
        ax.scatter(
            [s.tour_length_m for s in stops],
            [s.picking_time_s for s in stops],
            s=8,
            alpha=0.6,
            color=colours[p],
            label=p,
        )
    ax.set_xlabel("planned tour length at the stop (m)")
    ax.set_ylabel("executed picking time at the stop (s)")
    ax.legend(fontsize=7, markerscale=2)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def _plot_per_stop(records: list[RunRecord], colours: dict):
    """Picking and driving per stop, for the first scenario, objective and seed."""
    import matplotlib.pyplot as plt

    first = records[0].key.field
    chosen = [r for r in records if r.key.field == first]
    stops_shown = chosen[0].stops
    fig, ax = plt.subplots(figsize=(max(7, 0.6 * len(stops_shown) * len(chosen) / 3), 4.8))
    width = 0.8 / len(chosen)
    for j, r in enumerate(chosen):
        x = np.arange(len(r.stops)) + j * width
        drive = [s.driving_time_s for s in r.stops]
        ax.bar(x, drive, width, color="0.6")
        pick = [s.picking_time_s for s in r.stops]
        ax.bar(x, pick, width, bottom=drive, color=colours[r.key.planner], label=r.key.planner)
    ax.set_xticks(
        np.arange(len(stops_shown)) + 0.4 - width / 2, [f"{s.row}.{s.stop}" for s in stops_shown], fontsize=7
    )
    ax.set_xlabel("row.stop (grey: driving)")
    ax.set_ylabel("time at the stop (s)")
    scenario, objective, seed = first
    ax.set_title(f"{scenario}, {objective}, seed {seed}", fontsize=9)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0))  # beside the bars, not on them
    ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    return fig


def _save_figure(fig, path: Path) -> Path:
    """Save whole or not at all: to a temporary name, then renamed."""
    import matplotlib.pyplot as plt

    try:
        with atomic_path(path) as tmp:
            fig.savefig(tmp, dpi=110)
    finally:
        plt.close(fig)
    return path


def _json_safe(value: object) -> object:
    if isinstance(value, dict):
        return {(" / ".join(k) if isinstance(k, tuple) else k): _json_safe(v) for k, v in value.items()}
    if isinstance(value, tuple | list):
        return [_json_safe(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def write_report(records: list[RunRecord], out: Path, meta: ReportMeta) -> ReportFiles:
    """Every file of the report, each written atomically; :class:`~sim.summary.MixedRunsError` (before
    any is written) for runs one report cannot compare."""
    out = Path(out)
    records = canonical_order(records)
    stats = summarise(records)
    csvs = [out / name for name in tables.TABLES]
    for path, table in zip(csvs, tables.TABLES.values(), strict=True):
        rows = table.rows(records)
        write_atomically(path, to_csv(rows, table.columns))
        write_parquet(rows, table.columns, path.with_suffix(".parquet"))
    parquets = [path.with_suffix(".parquet") for path in csvs]
    files = ReportFiles((*csvs, *parquets), json=out / "results.json", summary=out / "summary.md", plots=())
    payload = {
        "meta": dataclasses.asdict(meta),
        "summary": stats.to_json(),
        "runs": [r.to_json() for r in records],
    }
    write_json_atomically(files.json, _json_safe(payload))
    write_atomically(files.summary, markdown(stats, meta))
    return dataclasses.replace(files, plots=tuple(plot(records, out)))
