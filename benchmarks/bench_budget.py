"""Planning budgets: each planner's work estimate set against the time and memory it really took.

    python benchmarks/bench_budget.py

planner.budget refuses a planning call whose estimate (CyclePlanner.work) passes an hour or 8 GiB.
The estimates are rates measured here; this benchmark checks them: for each planner with a
parameter that can make the work unbounded, a few settings at 40 to 400 cycle nodes (uniform
points in the unit cube with home at the origin, seed 0), each solved once in a fresh process
after one small warm-up solve, its wall time and the process's peak resident memory growth set
against the estimate. A ratio (estimate / measured) below 1 means the estimate errs low, towards
accepting; the README quotes the range, which bounds how long an accepted call can really take.

Prints the table and writes ``benchmarks/results/bench_budget.json``.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
OUT = ROOT / "benchmarks" / "results"

from benchmarks.machine import describe  # noqa: E402

CASES: list[tuple[str, int, dict[str, object]]] = [
    ("aco", 40, {}),
    ("aco", 400, {"evaluations": 4000}),
    ("pso", 40, {}),
    ("pso", 400, {"evaluations": 40000, "swarm_size": 4000}),
    ("nsga2", 40, {}),
    ("nsga2", 40, {"population": 4000, "evaluations": 8000}),
    ("nsga2", 200, {"population": 2000, "evaluations": 20000}),
    ("lkh", 40, {"runs": 20}),
    ("lkh", 160, {"runs": 5}),
    ("lkh", 400, {"runs": 3}),
    ("ortools", 40, {"solution_limit": 200}),
    ("ortools", 160, {"solution_limit": 200}),
    ("ptrnet", 40, {"decode": "sample", "samples": 4096}),
    ("ptrnet", 160, {"decode": "sample", "samples": 1024}),
    ("ac-rl-ptrnet", 160, {"decode": "sample", "samples": 256}),
]

_ONE = """
import json, resource, sys, time
import numpy as np
from safpick.planner.registry import planner_class
from safpick.planner.types import PickInstance
name, nodes, params = sys.argv[1], int(sys.argv[2]), json.loads(sys.argv[3])
warm = PickInstance(points=np.random.default_rng(1).random((9, 3)), home=np.zeros(3))
planner_class(name)(**params).solve(warm, seed=0) if "population" not in params else None
solver = planner_class(name)(**params)
instance = PickInstance(points=np.random.default_rng(0).random((nodes - 1, 3)), home=np.zeros(3))
before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
work = solver.work(nodes)
start = time.perf_counter()
solver.solve(instance, seed=0)
seconds = time.perf_counter() - start
grown = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024 - before
print(json.dumps({"estimate_s": work.seconds, "measured_s": seconds,
                  "estimate_bytes": work.bytes, "peak_growth_bytes": grown}))
"""


def main() -> int:
    rows = []
    print(
        f"{'planner':13s} {'nodes':>5s}  {'parameters':44s} {'est s':>8s} {'meas s':>8s} {'ratio':>6s}"
        f" {'est MB':>8s} {'peak MB':>8s}"
    )
    for name, nodes, params in CASES:
        done = subprocess.run(
            [sys.executable, "-c", _ONE, name, str(nodes), json.dumps(params)],
            capture_output=True,
            text=True,
            check=True,
        )
        row = {"planner": name, "nodes": nodes, "params": params, **json.loads(done.stdout)}
        row["ratio"] = row["estimate_s"] / row["measured_s"]
        rows.append(row)
        print(
            f"{name:13s} {nodes:5d}  {json.dumps(params):44s} {row['estimate_s']:8.3g} "
            f"{row['measured_s']:8.3g} {row['ratio']:6.2f} {row['estimate_bytes'] / 1e6:8.0f} "
            f"{row['peak_growth_bytes'] / 1e6:8.0f}",
            flush=True,
        )
    ratios = [row["ratio"] for row in rows]
    print(f"estimate / measured time: {min(ratios):.2f} to {max(ratios):.2f}")
    OUT.mkdir(parents=True, exist_ok=True)
    payload = {"machine": describe(), "rows": rows, "ratio_min": min(ratios), "ratio_max": max(ratios)}
    (OUT / "bench_budget.json").write_text(json.dumps(payload, indent=2))
    print(f"wrote {OUT / 'bench_budget.json'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
