"""Whole-row planning: every planner on a whole row's heads, tour length against the best bound, time.

    python benchmarks/bench_rows.py [--lengths 3,10] [--seed 0] [--timeout 300] [--bound-time 300]
    python benchmarks/bench_rows.py --lkh-budget     # LKH's trial counts on the 10 m yuhong1 row
    python benchmarks/bench_rows.py --fast-tsp       # fast-tsp (pip install fast-tsp) against LKH

One instance per shipped field scenario and row length: every head of the worked
row that some stop can pick, in the world frame, as one closed tour (the way a
planner for a whole row, not a stop, would see them: tight clusters on plants
150 mm apart). Every registered planner runs on it in its own process with its
defaults and ``--timeout`` seconds of wall clock; one that runs out is reported as
not finished. The bound is the exact solver's lower bound after ``--bound-time``
seconds (a valid bound even when it does not close: subtour-elimination MILP
relaxations), its tour the best it knows. Gaps are to the best bound and to the
best tour any planner found.

Prints the table and writes ``benchmarks/results/bench_rows.json`` and ``bench_rows.png``.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import queue
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from benchmarks.machine import describe  # noqa: E402
from safpick import planner  # noqa: E402
from safpick.planner.types import PickInstance  # noqa: E402
from safpick.sim import scenario as scenario_mod  # noqa: E402
from safpick.sim.cell import make_field, make_stops  # noqa: E402

FIELD_SCENARIOS = ("field-yuhong1", "field-yunhong5")
OUT = ROOT / "benchmarks" / "results"


def row_instance(name: str, row_length: float, seed: int) -> PickInstance:
    """Every head of the worked row that some stop can pick, as one closed tour (world frame, m)."""
    sc = scenario_mod.load(name).with_seed(seed).with_row_length(row_length)
    field = make_field(sc)
    heads = sorted({int(h) for stop in make_stops(sc, field) for h in stop.reachable})
    return PickInstance(field.head_positions[heads], name=f"{name}/{row_length:g}m/seed{seed}")


def _solve(name: str, params: dict, points: np.ndarray, answers: multiprocessing.Queue) -> None:
    result = planner.get(name, **params).solve(PickInstance(points), seed=0)
    answers.put(
        {
            "cost": result.cost,
            "planning_time_s": result.planning_time_s,
            "lower_bound": result.lower_bound,
            "optimal": result.optimal,
        }
    )


def timed(name: str, params: dict, instance: PickInstance, timeout: float) -> dict:
    """One planner in its own process, killed after ``timeout`` s of wall clock."""
    answers: multiprocessing.Queue = multiprocessing.Queue()
    process = multiprocessing.Process(target=_solve, args=(name, params, instance.points, answers))
    start = time.perf_counter()
    process.start()
    try:
        answer = answers.get(timeout=timeout)
    except queue.Empty:
        answer = None
    process.join(timeout=5)
    if process.is_alive():
        process.kill()
        process.join()
    wall = time.perf_counter() - start
    if answer is None:
        return {"planner": name, "finished": False, "wall_s": wall}
    return {"planner": name, "finished": True, "wall_s": wall, **answer}


def lkh_budget(seed: int) -> list[dict]:
    """LKH on the 10 m row of field-yuhong1 at several trial counts, the first LKH's own default
    (one trial per node, what the planner used before its budget)."""
    from safpick.planner.lkh import solve_lkh
    from safpick.planner.types import cycle_cost

    matrix = row_instance("field-yuhong1", 10.0, seed).cycle_matrix
    rows = []
    for trials in (len(matrix), 100, 50, 10):
        start = time.perf_counter()
        cycle = solve_lkh(matrix, True, 1, 1, trials)
        row = {
            "max_trials": trials,
            "length_m": cycle_cost(matrix, cycle),
            "time_s": time.perf_counter() - start,
        }
        rows.append(row)
        print(f"max_trials {trials:4d}: {row['length_m']:.5f} m in {row['time_s']:.1f} s", flush=True)
    return rows


def _canonical(tour: list[int]) -> list[int]:
    """A closed tour from node 0, in the direction whose second node is the smaller."""
    k = tour.index(0)
    cycle = tour[k:] + tour[:k]
    return cycle if len(cycle) < 3 or cycle[1] < cycle[-1] else [cycle[0], *cycle[:0:-1]]


def fast_tsp_check(seed: int, lengths: list[float]) -> list[dict]:
    """fast-tsp (``pip install fast-tsp``; not a dependency) on every row instance, twice at each of
    two time budgets: its length against LKH's, and whether the same call twice gives the same tour
    (its budget is wall-clock seconds and it takes no seed)."""
    import fast_tsp

    from safpick.planner.types import cycle_cost

    rows = []
    for scenario in FIELD_SCENARIOS:
        for length in lengths:
            instance = row_instance(scenario, length, seed)
            matrix = instance.cycle_matrix
            lkh = planner.get("lkh").solve(instance, seed=seed)
            # fast-tsp takes integer costs of at most 65 535: the longest move maps to that (0.15 mm
            # a unit on a 10 m row), so ties within that rounding may break either way.
            scale = 65535 / float(matrix.max())
            micrometres = np.minimum(np.rint(matrix * scale), 65535).astype(np.int64).tolist()
            for budget in (1.0, 5.0):
                tours = [fast_tsp.find_tour(micrometres, duration_seconds=budget) for _ in range(2)]
                costs = [cycle_cost(matrix, np.array(t)) for t in tours]
                row = {
                    "scenario": scenario,
                    "row_length_m": length,
                    "heads": len(instance.points),
                    "budget_s": budget,
                    "lengths_m": costs,
                    # The same cycle from another start or in the other direction is the same tour.
                    "same_tour_twice": _canonical(tours[0]) == _canonical(tours[1]),
                    "cost_unit_mm": 1e3 / scale,
                    "lkh_m": lkh.cost,
                    "vs_lkh_pct": [100 * (c / lkh.cost - 1) for c in costs],
                }
                rows.append(row)
                print(
                    f"{scenario} {length:g} m, {budget:g} s: {costs[0]:.5f} / {costs[1]:.5f} m "
                    f"(LKH {lkh.cost:.5f} m), same tour twice: {row['same_tour_twice']}",
                    flush=True,
                )
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--lengths", default="3,10", help="row lengths (m), comma-separated")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--timeout", type=float, default=300.0, help="wall-clock s per planner")
    parser.add_argument("--bound-time", type=float, default=300.0, help="exact solver's time for the bound")
    parser.add_argument("--planners", default=",".join(planner.available()))
    parser.add_argument("--lkh-budget", action="store_true", help="only LKH's trial counts on a 10 m row")
    parser.add_argument("--fast-tsp", action="store_true", help="only fast-tsp (installed apart) against LKH")
    args = parser.parse_args()
    if args.fast_tsp:
        OUT.mkdir(parents=True, exist_ok=True)
        lengths = [float(x) for x in args.lengths.split(",")]
        payload = {"machine": describe(), "rows": fast_tsp_check(args.seed, lengths)}
        (OUT / "bench_rows_fast_tsp.json").write_text(json.dumps(payload, indent=2))
        return
    if args.lkh_budget:
        OUT.mkdir(parents=True, exist_ok=True)
        payload = {"machine": describe(), "rows": lkh_budget(args.seed)}
        (OUT / "bench_rows_lkh_budget.json").write_text(json.dumps(payload, indent=2))
        return
    lengths = [float(x) for x in args.lengths.split(",")]
    names = [n for n in args.planners.split(",") if n != "exact"]
    rows = []
    for scenario in FIELD_SCENARIOS:
        for length in lengths:
            instance = row_instance(scenario, length, args.seed)
            n = len(instance.points)
            print(f"{instance.name}: {n} heads", flush=True)
            bound = timed("exact", {"time_limit": args.bound_time}, instance, args.bound_time + 120)
            entries = [bound, *(timed(name, {}, instance, args.timeout) for name in names)]
            for entry in entries:
                status = f"{entry['cost']:.4f} m" if entry["finished"] else "did not finish"
                print(f"  {entry['planner']:20s} {status} ({entry['wall_s']:.1f} s)", flush=True)
            best_bound = bound.get("lower_bound") if bound["finished"] else None
            best_tour = min(e["cost"] for e in entries if e["finished"])
            for entry in entries:
                entry.update(scenario=scenario, row_length_m=length, heads=n, seed=args.seed)
                if entry["finished"]:
                    entry["gap_to_best_tour_pct"] = 100 * (entry["cost"] / best_tour - 1)
                    if best_bound:
                        entry["gap_to_bound_pct"] = 100 * (entry["cost"] / best_bound - 1)
                rows.append(entry)
    print_table(rows)
    OUT.mkdir(parents=True, exist_ok=True)
    payload = {
        "machine": describe(),
        "args": vars(args),
        "rows": rows,
    }
    (OUT / "bench_rows.json").write_text(json.dumps(payload, indent=2))
    plot(rows, OUT / "bench_rows.png")
    print(f"wrote {OUT / 'bench_rows.json'} and {OUT / 'bench_rows.png'}")


def print_table(rows: list[dict]) -> None:
    head = f"{'row':26s} {'heads':>5s} {'planner':20s} {'tour m':>9s} {'vs bound':>9s} {'vs best':>8s}"
    print(f"\n{head} {'time s':>8s}")
    for r in rows:
        where = f"{r['scenario']} {r['row_length_m']:g} m"
        if not r["finished"]:
            print(f"{where:26s} {r['heads']:5d} {r['planner']:20s} {'(did not finish in time)':>36s}")
            continue
        bound = f"{r['gap_to_bound_pct']:+8.3f}%" if "gap_to_bound_pct" in r else f"{'-':>9s}"
        time_s = r["planning_time_s"]
        print(
            f"{where:26s} {r['heads']:5d} {r['planner']:20s} {r['cost']:9.4f} {bound} "
            f"{r['gap_to_best_tour_pct']:+7.3f}% {time_s:8.2f}"
        )


def plot(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    groups = sorted({(r["scenario"], r["row_length_m"]) for r in rows})
    fig, axes = plt.subplots(1, len(groups), figsize=(4.5 * len(groups), 4.2), squeeze=False)
    for ax, (scenario, length) in zip(axes[0], groups, strict=True):
        done = [r for r in rows if (r["scenario"], r["row_length_m"]) == (scenario, length) and r["finished"]]
        for r in done:
            ax.scatter(r["planning_time_s"], max(r["gap_to_best_tour_pct"], 1e-3))
            ax.annotate(
                r["planner"], (r["planning_time_s"], max(r["gap_to_best_tour_pct"], 1e-3)), fontsize=7
            )
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("planning time (s, this machine)")
        ax.set_ylabel("tour above the best found (%)")
        ax.set_title(
            f"{scenario.removeprefix('field-')}, {length:g} m row ({done[0]['heads'] if done else 0} heads)"
        )
    fig.suptitle("Whole-row planning (benchmarks/bench_rows.py)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)


if __name__ == "__main__":
    main()
