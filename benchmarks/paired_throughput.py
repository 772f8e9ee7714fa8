"""Planners against a reference on picks and throughput, paired by field, from a finished trial.

    python benchmarks/paired_throughput.py benchmarks/results/trial_learned [--reference lkh]

A trial's summary compares executed time against the fastest planner among those that picked
the most heads. Where the crop and the camera decide the picks, planners pick different numbers
of heads on the same field, and a missed head saves its pick time, so a time difference compares
unequal work. This reads the trial's ``runs.csv`` and gives, per scenario and objective, each
planner's paired difference from ``--reference`` on the same fields (seeds) in heads picked, in
heads per hour of executed time, and in executed time: the mean, its 95 % t-interval, the raw
paired t-test p, and for each metric the p Holm-adjusted over the planners of that scenario and
objective (one family per scenario, objective and metric). A planner is its name and settings
(``pomo-field[symmetries=4]`` is not ``pomo-field``). As in the trial's summary, a field on which
some run's physics did not complete is left out for every planner. It prints a table and writes
``paired_throughput.json`` beside ``runs.csv``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import pandas as pd

from safpick.sim.summary import holm, paired

METRICS = ("picked", "heads_per_hour", "executed_time_s")
"""The runs.csv columns paired with the reference."""
COLUMNS = ("scenario", "planner", "planner_params", "objective", "seed", "completed", *METRICS)


class BadTrial(Exception):
    """A runs.csv this script cannot pair: the message names the file and what is wrong."""


def planner_label(name: str, params: str) -> str:
    """``name[key=value,...]`` for non-default settings, as the trial names its planners."""
    settings = json.loads(params) if isinstance(params, str) and params.strip() else {}
    if not settings:
        return name
    return name + "[" + ",".join(f"{k}={v}" for k, v in sorted(settings.items())) + "]"


def read_runs(source: Path) -> pd.DataFrame:
    """runs.csv with a ``label`` column, checked, and only the fields every run completed on."""
    try:
        runs = pd.read_csv(source)
    except (OSError, pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as error:
        raise BadTrial(f"{source}: not a readable runs table ({type(error).__name__})") from None
    missing = [c for c in COLUMNS if c not in runs.columns]
    if missing:
        raise BadTrial(f"{source}: no column {', '.join(missing)} (is it a trial's runs.csv?)")
    for column in ("seed", *METRICS):
        if not pd.api.types.is_numeric_dtype(runs[column]) or runs[column].isna().any():
            raise BadTrial(f"{source}: column {column} holds a value that is not a number")
    runs["label"] = [planner_label(n, p) for n, p in zip(runs.planner, runs.planner_params, strict=True)]
    repeated = runs.duplicated(["scenario", "objective", "label", "seed"])
    if repeated.any():
        row = runs[repeated].iloc[0]
        raise BadTrial(
            f"{source}: {row.label} on {row.scenario} / {row.objective} seed {row.seed} is there twice"
        )
    # As the trial's summary does (sim.summary.comparable): a field some run did not finish is no one's.
    field = ["scenario", "objective", "seed"]
    broken = runs.loc[~runs.completed.astype(bool), field].drop_duplicates()
    kept = runs.merge(broken, on=field, how="left", indicator=True)
    return kept[kept._merge == "left_only"].drop(columns="_merge")


def paired_with_reference(runs: pd.DataFrame, reference: str, source: Path) -> list[dict]:
    """One row per (scenario, objective, planner other than ``reference``)."""
    rows = []
    for (scenario, objective), group in runs.groupby(["scenario", "objective"], sort=False):
        base = group[group.label == reference].set_index("seed")
        if base.empty:
            raise BadTrial(f"{source}: no {reference!r} runs on {scenario} / {objective} to pair with")
        found = []
        for label, by_label in group[group.label != reference].groupby("label", sort=False):
            runs_by_seed = by_label.set_index("seed")
            seeds = sorted(set(runs_by_seed.index) & set(base.index))
            if len(seeds) < 2:
                raise BadTrial(
                    f"{source}: {label} shares {len(seeds)} field(s) with {reference} on "
                    f"{scenario} / {objective}; pairing needs 2 or more"
                )
            row = {"scenario": scenario, "objective": objective, "planner": label, "fields": len(seeds)}
            for column in METRICS:
                change = paired(runs_by_seed.loc[seeds, column].tolist(), base.loc[seeds, column].tolist())
                row[column] = {"mean": change.mean, "half_width": change.half_width, "t_p": change.t_p}
            found.append(row)
        for column in METRICS:
            adjusted = holm({r["planner"]: r[column]["t_p"] for r in found})
            for r in found:
                r[column]["t_p_holm"] = adjusted[r["planner"]]
        rows += found
    return rows


def _cell(value: dict, digits: int) -> str:
    return f"{value['mean']:+.{digits}f} ± {value['half_width']:.{digits}f}"


def _p(value: float) -> str:
    return "–" if math.isnan(value) else f"{value:.2g}"


def table(rows: list[dict], reference: str) -> str:
    lines = [
        f"| scenario | objective | planner | fields | picked vs {reference} (Holm p) "
        f"| heads/h vs {reference} (Holm p) | executed time vs {reference}, s (Holm p) |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        cells = [
            f"{_cell(r[m], d)} ({_p(r[m]['t_p_holm'])})" for m, d in zip(METRICS, (1, 0, 1), strict=True)
        ]
        lines.append(
            f"| {Path(r['scenario']).stem} | {r['objective']} | {r['planner']} | {r['fields']} | "
            + " | ".join(cells)
            + " |"
        )
    return "\n".join(lines)


def _finite(value: object) -> object:
    """JSON without NaN (strict parsers refuse it): an undefined p or interval is null."""
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_finite(v) for v in value]
    if isinstance(value, float) and math.isnan(value):
        return None
    return value


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("trial", type=Path, help="a finished trial's output folder (holds runs.csv)")
    parser.add_argument("--reference", default="lkh", help="the planner every other is paired against")
    args = parser.parse_args(argv)
    source = args.trial / "runs.csv"
    try:
        if not source.is_file():
            raise BadTrial(f"{source}: no such file (run the trial first)")
        rows = paired_with_reference(read_runs(source), args.reference, source)
    except BadTrial as error:
        print(f"paired_throughput: {error}", file=sys.stderr)
        return 2
    print(table(rows, args.reference))
    out = args.trial / "paired_throughput.json"
    payload = {"source": str(source), "reference": args.reference, "rows": rows}
    out.write_text(json.dumps(_finite(payload), indent=2, allow_nan=False))
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
