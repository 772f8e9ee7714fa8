"""Planners against a reference on picks and throughput, paired by field, from a finished trial.

    python benchmarks/paired_throughput.py benchmarks/results/trial_learned [--reference lkh]

A trial's summary compares executed time against the fastest planner among those that picked
the most heads. Where the crop and the camera decide the picks, planners pick different numbers
of heads on the same field, and a missed head saves its pick time, so a time difference compares
unequal work. This reads the trial's ``runs.csv`` and gives, per scenario and objective, each
planner's paired difference from ``--reference`` on the same fields (seeds) in heads picked, in
heads per hour of executed time, and in executed time, each with its 95 % t-interval and paired
t-test p (Holm-adjusted over the planners of the group). It prints a table and writes
``paired_throughput.json`` beside ``runs.csv``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import pandas as pd

from safpick.sim.summary import holm, paired

METRICS = ("picked", "heads_per_hour", "executed_time_s")
"""The runs.csv columns paired with the reference."""


def compare(runs: pd.DataFrame, reference: str) -> list[dict]:
    """One row per (scenario, objective, planner other than ``reference``)."""
    rows = []
    for (scenario, objective), group in runs.groupby(["scenario", "objective"], sort=False):
        base = group[group.planner == reference].set_index("seed")
        if base.empty:
            raise SystemExit(f"paired_throughput: no {reference!r} runs for {scenario} / {objective}")
        found = []
        for planner, by_planner in group[group.planner != reference].groupby("planner", sort=False):
            runs_by_seed = by_planner.set_index("seed")
            seeds = sorted(set(runs_by_seed.index) & set(base.index))
            row = {"scenario": scenario, "objective": objective, "planner": planner, "fields": len(seeds)}
            for column in METRICS:
                change = paired(runs_by_seed.loc[seeds, column].tolist(), base.loc[seeds, column].tolist())
                row[column] = {"mean": change.mean, "half_width": change.half_width, "t_p": change.t_p}
            found.append(row)
        adjusted = holm({r["planner"]: r["heads_per_hour"]["t_p"] for r in found})
        for r in found:
            r["heads_per_hour"]["t_p_holm"] = adjusted[r["planner"]]
        rows += found
    return rows


def _cell(value: dict, digits: int) -> str:
    return f"{value['mean']:+.{digits}f} ± {value['half_width']:.{digits}f}"


def table(rows: list[dict], reference: str) -> str:
    lines = [
        f"| scenario | objective | planner | picked vs {reference} | heads/h vs {reference} "
        f"| Holm p (heads/h) | executed time vs {reference} (s) |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        p = r["heads_per_hour"]["t_p_holm"]
        lines.append(
            f"| {Path(r['scenario']).stem} | {r['objective']} | {r['planner']} | {_cell(r['picked'], 1)} "
            f"| {_cell(r['heads_per_hour'], 0)} | {p:.2g} | {_cell(r['executed_time_s'], 1)} |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("trial", type=Path, help="a finished trial's output folder (holds runs.csv)")
    parser.add_argument("--reference", default="lkh", help="the planner every other is paired against")
    args = parser.parse_args(argv)
    source = args.trial / "runs.csv"
    if not source.is_file():
        print(f"paired_throughput: {source}: no such file (run the trial first)", file=sys.stderr)
        return 2
    rows = compare(pd.read_csv(source), args.reference)
    print(table(rows, args.reference))
    out = args.trial / "paired_throughput.json"
    out.write_text(json.dumps({"source": str(source), "reference": args.reference, "rows": rows}, indent=2))
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
