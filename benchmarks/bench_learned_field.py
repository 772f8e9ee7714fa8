"""The learned planners on the bench's own field stops: gap to the proven optimum and time a stop.

    python benchmarks/bench_learned_field.py [--fields 10] [--threads 1]

Test stops: every stop with at least two reachable heads of ``--fields`` seeded fields of each
field scenario, seeds from 3 000 000 (apart from the training pool's 1 000 000 and the held-out
validation's 2 000 000, and from every trial's), each as the trial builds it (sim.instance:
home, reachable heads, arm frame) under two objectives: tour length, and the time objective with
the scenario's own timing (the drive timing by default: the models trained on time saw the
Cartesian one). Each planner solves each stop once (seed 0, ``--threads`` torch threads); the
exact solver proves each optimum. A gap is the mean over stops of each stop's cost over its
optimum, less one. The time objective's gap is on the tour's transfer time: planners see the
transfers less the shortest one (sim.motion.planning_time_matrix, which ranks tours the same),
so the (N + 1) shortest transfers are added back before the ratio; the gap on the shifted matrix,
as training validation reports it, is in the JSON as ``shifted_gap_pct``. Prints the table and writes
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

from benchmarks.machine import describe, weights_of  # noqa: E402
from safpick import planner  # noqa: E402
from safpick.sim import scenario as scenario_files  # noqa: E402
from safpick.sim.cell import make_field, make_stops  # noqa: E402
from safpick.sim.instance import stop_problem  # noqa: E402
from safpick.sim.motion import time_cost_matrix  # noqa: E402
from safpick.sim.stop_pool import POOL_SCENARIOS  # noqa: E402

TEST_SEED_BASE = 3_000_000
PLANNERS = {
    "lkh": ("lkh", {}),
    "ac-rl-ptrnet multistart x8": ("ac-rl-ptrnet", {"decode": "multistart", "symmetries": 8}),
    "pomo-cube40 x8": ("pomo-cube40", {}),
    "pomo-field x1": ("pomo-field", {"symmetries": 1}),
    "pomo-field x4": ("pomo-field", {"symmetries": 4}),
    "pomo-field x8": ("pomo-field", {}),
    "pomo-field-time x1": ("pomo-field-time", {"symmetries": 1}),
    "pomo-field-time x8": ("pomo-field-time", {}),
}
OBJECTIVES = ("euclidean", "time")


def test_stops(fields: int) -> tuple[dict[str, list[planner.PickInstance]], np.ndarray]:
    """Each objective's instances of the test stops, in the same order, and each stop's (N + 1)
    shortest transfers (s), the time its planning matrix leaves out of every tour."""
    stops = {objective: [] for objective in OBJECTIVES}
    left_out = []
    for name in POOL_SCENARIOS:
        base = scenario_files.load(name)
        for k in range(fields):
            seeded = base.with_seed(TEST_SEED_BASE + k)
            field_ = make_field(seeded)
            for stop in make_stops(seeded, field_):
                if len(stop.reachable) >= 2:
                    for objective in OBJECTIVES:
                        stops[objective].append(stop_problem(seeded, field_, stop, objective).instance)
                    left_out.append(_left_out_transfer_time(seeded, stops["time"][-1]))
        print(f"test stops: {name} done", flush=True)
    return stops, np.array(left_out)


def _left_out_transfer_time(scenario, instance: planner.PickInstance) -> float:
    """(N + 1) times the stop's shortest transfer: what planning_time_matrix subtracts from a tour."""
    transfers = time_cost_matrix(
        instance.points, instance.home, scenario.motion, include_pick=False, arm=scenario.arm_timing
    )
    shortest = transfers[~np.eye(len(transfers), dtype=bool)].min()
    return float((len(instance.points) + 1) * shortest)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fields", type=int, default=10)
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    stops, left_out = test_stops(args.fields)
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
    print("| planner | length: gap / ms | time objective (transfer time): gap / ms |")
    print("|---|---|---|")
    for label, (name, params) in PLANNERS.items():
        solver = planner.get(name, **params)
        row = {"planner": label}
        for objective, instances in stops.items():
            runs = [solver.solve(i, seed=0) for i in instances]
            cost = np.array([r.cost for r in runs])
            shifted = cost / optimum[objective] - 1
            added = left_out if objective == "time" else 0.0
            gaps = (cost + added) / (optimum[objective] + added) - 1
            row[objective] = {
                "gap_pct": float(100 * gaps.mean()),
                "worst_gap_pct": float(100 * gaps.max()),
                "shifted_gap_pct": float(100 * shifted.mean()),
                "median_ms": float(1e3 * np.median([r.planning_time_s for r in runs])),
            }
        rows.append(row)
        cells = [f"{row[o]['gap_pct']:.2f}% / {row[o]['median_ms']:.1f} ms" for o in OBJECTIVES]
        print(f"| {label} | " + " | ".join(cells) + " |", flush=True)
    results = ROOT / "benchmarks" / "results"
    payload = {
        "machine": describe(threads=args.threads),
        "weights": {name: weights_of(name) for name in sorted({name for name, _ in PLANNERS.values()})},
        "stops": len(stops["time"]),
        "rows": rows,
    }
    (results / "bench_learned_field.json").write_text(json.dumps(payload, indent=2) + "\n")
    _plot(rows, results / "bench_learned_field.png")
    print(f"wrote {results / 'bench_learned_field.json'} and bench_learned_field.png")
    return 0


def _plot(rows: list[dict], png: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import FixedLocator, NullFormatter, ScalarFormatter

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5))
    for ax, objective in zip(axes, OBJECTIVES, strict=True):
        for row in rows:
            ax.scatter(row[objective]["median_ms"], row[objective]["gap_pct"], label=row["planner"])
        ax.axhline(2.0, color="grey", linestyle="--", linewidth=0.8)
        ax.axvline(50.0, color="grey", linestyle="--", linewidth=0.8)
        ax.set_xscale("log")
        ax.xaxis.set_major_locator(FixedLocator([10, 20, 50, 100, 200, 500, 1000]))
        ax.xaxis.set_major_formatter(ScalarFormatter())
        ax.xaxis.set_minor_formatter(NullFormatter())  # matplotlib's minor log labels overlap here
        ax.set_xlabel("median planning time a stop (ms)")
        ax.set_ylabel("mean gap to the proven optimum (%)")
        ax.set_title(f"field stops, {objective}" + (" (transfer time)" if objective == "time" else ""))
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    fig.savefig(png, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    raise SystemExit(main())
