"""The learned planners on the bench's own field stops: gap to the proven optimum and time a stop.

    python benchmarks/bench_learned_field.py [--fields 10] [--threads 1]

Test stops: every stop with at least two reachable heads of ``--fields`` seeded fields of each
field scenario, seeds from 3 000 000 (apart from the training pool's 1 000 000 and the held-out
validation's 2 000 000, and from every trial's), each as the trial builds it (sim.instance:
home, reachable heads, arm frame) under two objectives: tour length, and the time objective with
the scenario's own timing (the drive timing by default: the models trained on time saw the
Cartesian one). Each planner solves each stop once (seed 0, ``--threads`` torch threads); the
exact solver proves each optimum. Prints the table and writes
``benchmarks/results/bench_learned_field.json`` and ``bench_learned_field.png``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import torch

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from benchmarks.machine import describe  # noqa: E402
from safpick import planner  # noqa: E402
from safpick.sim import scenario as scenario_files  # noqa: E402
from safpick.sim.cell import make_field, make_stops  # noqa: E402
from safpick.sim.instance import stop_problem  # noqa: E402
from safpick.sim.stop_pool import POOL_SCENARIOS  # noqa: E402

TEST_SEED_BASE = 3_000_000
PLANNERS = {
    "lkh": ("lkh", {}),
    "ac-rl-ptrnet multistart x8": ("ac-rl-ptrnet", {"decode": "multistart", "symmetries": 8}),
    "pomo-cube40 x8": ("pomo-cube40", {}),
    "pomo-field x1": ("pomo-field", {"symmetries": 1}),
    "pomo-field x8": ("pomo-field", {}),
    "pomo-field-time x1": ("pomo-field-time", {"symmetries": 1}),
    "pomo-field-time x8": ("pomo-field-time", {}),
}
OBJECTIVES = ("euclidean", "time")


def test_stops(fields: int) -> dict[str, list[planner.PickInstance]]:
    """Each objective's instances of the test stops, in the same order."""
    stops = {objective: [] for objective in OBJECTIVES}
    for name in POOL_SCENARIOS:
        base = scenario_files.load(name)
        for k in range(fields):
            seeded = base.with_seed(TEST_SEED_BASE + k)
            field_ = make_field(seeded)
            for stop in make_stops(seeded, field_):
                if len(stop.reachable) >= 2:
                    for objective in OBJECTIVES:
                        stops[objective].append(stop_problem(seeded, field_, stop, objective).instance)
        print(f"test stops: {name} done", flush=True)
    return stops


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fields", type=int, default=10)
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    stops = test_stops(args.fields)
    exact = planner.get("exact")
    optimum = {}
    for objective, instances in stops.items():
        results = [exact.solve(i, seed=0) for i in instances]
        if not all(r.optimal for r in results):
            raise RuntimeError(f"{objective}: the exact solver did not prove every optimum")
        optimum[objective] = np.array([r.cost for r in results])
    rows = []
    print(
        f"{len(stops['time'])} test stops; gap to the proven optimum, median ms a stop, "
        f"{args.threads} thread(s)"
    )
    print("| planner | length: gap / ms | time objective: gap / ms |")
    print("|---|---|---|")
    for label, (name, params) in PLANNERS.items():
        solver = planner.get(name, **params)
        row = {"planner": label}
        for objective, instances in stops.items():
            runs = [solver.solve(i, seed=0) for i in instances]
            gaps = np.array([r.cost for r in runs]) / optimum[objective] - 1
            row[objective] = {
                "gap_pct": float(100 * gaps.mean()),
                "worst_gap_pct": float(100 * gaps.max()),
                "median_ms": float(1e3 * np.median([r.planning_time_s for r in runs])),
            }
        rows.append(row)
        cells = [f"{row[o]['gap_pct']:.2f}% / {row[o]['median_ms']:.1f} ms" for o in OBJECTIVES]
        print(f"| {label} | " + " | ".join(cells) + " |", flush=True)
    results = ROOT / "benchmarks" / "results"
    payload = {"machine": describe(threads=args.threads), "stops": len(stops["time"]), "rows": rows}
    (results / "bench_learned_field.json").write_text(json.dumps(payload, indent=2) + "\n")
    _plot(rows, results / "bench_learned_field.png")
    print(f"wrote {results / 'bench_learned_field.json'} and bench_learned_field.png")
    return 0


def _plot(rows: list[dict], png: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5))
    for ax, objective in zip(axes, OBJECTIVES, strict=True):
        for row in rows:
            ax.scatter(row[objective]["median_ms"], row[objective]["gap_pct"], label=row["planner"])
        ax.axhline(2.0, color="grey", linestyle="--", linewidth=0.8)
        ax.axvline(50.0, color="grey", linestyle="--", linewidth=0.8)
        ax.set_xscale("log")
        ax.set_xlabel("median planning time a stop (ms)")
        ax.set_ylabel("mean gap to the proven optimum (%)")
        ax.set_title(f"field stops, {objective}")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(png, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    raise SystemExit(main())
