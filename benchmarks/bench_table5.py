"""The seed paper's Table 5 analogue: attention mechanisms at n = 20, 28, 37, 46 against the optimum.

    python benchmarks/bench_table5.py [--instances 100] [--threads 1]

Six models trained to the same budget (2000 steps of batch 256 at n = 40, seed 0, the Table 7
ablation's): the baseline (Bahdanau) and DEMA from ``planner/ptrnet/checkpoints/ablation/``, and
GAT, EMSA, SeA and NoDist-DEMA from ``planner/ptrnet/checkpoints/table5/`` (planner.ptrnet.model
says how each is built). All have the LSTM critic and no pruning, so only the attention differs.
Each is decoded greedily through the planner on ``--instances`` seeded uniform unit-cube
instances of each size (closed tours), each solved to proven optimality by the exact solver
(cached in ``benchmarks/results/optima_table5.json``). Length is the mean tour length in the unit
cube (the paper reports centimetres over its own instances), time the median planning time per
instance on ``--threads`` torch threads. Prints the table and writes
``benchmarks/results/bench_table5.json`` and ``bench_table5.png``.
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
from safpick.planner.ptrnet.params import CHECKPOINTS  # noqa: E402

SIZES = (20, 28, 37, 46)
SEED_BASE = 5_000_000
"""Instance k of size n is drawn from seed SEED_BASE + 1000 n + k (apart from every other set)."""
MODELS = {
    "baseline": CHECKPOINTS / "ablation" / "baseline" / "model.pt",
    "GAT": CHECKPOINTS / "table5" / "gat" / "model.pt",
    "EMSA": CHECKPOINTS / "table5" / "emsa" / "model.pt",
    "SeA": CHECKPOINTS / "table5" / "sea" / "model.pt",
    "NoDist-DEMA": CHECKPOINTS / "table5" / "nodist-dema" / "model.pt",
    "DEMA": CHECKPOINTS / "ablation" / "dema" / "model.pt",
}
PAPER_TABLE5 = {  # length (cm) and time (s) per n, the paper's Table 5
    "baseline": ((6.769, 90.83), (8.524, 183.26), (10.299, 368.36), (11.806, 511.05)),
    "GAT": ((7.399, 98.46), (12.064, 197.85), (16.638, 414.79), (23.665, 602.34)),
    "EMSA": ((8.321, 126.12), (11.992, 254.96), (15.251, 496.07), (19.019, 582.41)),
    "SeA": ((6.675, 63.07), (8.404, 185.84), (9.940, 327.68), (11.433, 510.73)),
    "NoDist-DEMA": ((6.719, 59.32), (8.346, 123.94), (10.145, 231.76), (11.402, 304.78)),
    "DEMA": ((6.674, 51.01), (8.302, 113.74), (10.058, 224.29), (11.398, 334.62)),
}


def instances(n: int, count: int) -> list[np.ndarray]:
    return [np.random.default_rng(SEED_BASE + 1000 * n + k).random((n, 3)) for k in range(count)]


def optima(count: int, cache: Path) -> dict[int, list[float]]:
    """Proven optima of each size's set, from the cache when it holds these sets or larger ones
    (instance k of a size is the same in any count, so a smaller set is a larger one's first
    ``count``): a smaller run reads a larger cache and leaves it as it is."""
    key = {"seed_base": SEED_BASE, "count": count, "sizes": list(SIZES)}
    if cache.exists():
        stored = json.loads(cache.read_text())
        held = stored.get("key", {})
        if {**held, "count": count} == key and held.get("count", 0) >= count:
            return {int(n): v[:count] for n, v in stored["optima"].items()}
    exact, found = planner.get("exact"), {}
    for n in SIZES:
        found[n] = []
        for k, points in enumerate(instances(n, count)):
            result = exact.solve(planner.PickInstance(points))
            if not result.optimal:
                raise RuntimeError(f"n = {n}, instance {k}: the exact solver did not prove optimality")
            found[n].append(result.cost)
        print(f"optima: n = {n} done", flush=True)
    cache.write_text(json.dumps({"key": key, "optima": found}) + "\n")
    return found


def evaluate(path: Path, count: int) -> dict[int, dict[str, float]]:
    solver = planner.get("ptrnet", checkpoint=str(path), decode="greedy")
    rows = {}
    for n in SIZES:
        runs = [solver.solve(planner.PickInstance(p), seed=0) for p in instances(n, count)]
        rows[n] = {
            "lengths": [r.cost for r in runs],
            "median_ms": float(1e3 * np.median([r.planning_time_s for r in runs])),
        }
    return rows


def plot(results: dict, best: dict[int, list[float]], png: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4))
    for name, rows in results.items():
        gaps = [100 * (np.mean(rows[n]["lengths"]) / np.mean(best[n]) - 1) for n in SIZES]
        left.plot(SIZES, gaps, marker="o", label=name)
        right.plot(SIZES, [rows[n]["median_ms"] for n in SIZES], marker="o", label=name)
    left.set_ylabel("greedy gap to the proven optimum (%)")
    right.set_ylabel("median planning time (ms)")
    for ax in (left, right):
        ax.set_xlabel("points n")
        ax.grid(alpha=0.3)
    left.legend()
    fig.suptitle("Table 5 analogue: attention mechanisms at the same training budget")
    fig.tight_layout()
    fig.savefig(png, dpi=110)
    plt.close(fig)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--instances", type=int, default=100)
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    missing = [str(p) for p in MODELS.values() if not p.exists()]
    if missing:
        raise SystemExit(f"not trained yet: {', '.join(missing)} (docs/learned-planner.md says how)")
    results_dir = ROOT / "benchmarks" / "results"
    best = optima(args.instances, results_dir / "optima_table5.json")
    results = {name: evaluate(path, args.instances) for name, path in MODELS.items()}
    header = " | ".join(f"n={n} length / gap / ms" for n in SIZES)
    print(f"Table 5 analogue, {args.instances} instances per size, greedy, {args.threads} thread(s)")
    print(f"| model | {header} |")
    print("|---|" + "---|" * len(SIZES))
    for name, rows in results.items():
        cells = []
        for n in SIZES:
            mean = float(np.mean(rows[n]["lengths"]))
            cells.append(
                f"{mean:.3f} / {100 * (mean / np.mean(best[n]) - 1):.2f}% / {rows[n]['median_ms']:.1f}"
            )
        print(f"| {name} | " + " | ".join(cells) + " |")
    print("| proven optimum | " + " | ".join(f"{np.mean(best[n]):.3f}" for n in SIZES) + " |")
    payload = {
        "machine": describe(threads=args.threads),
        "instances": args.instances,
        "optimum_mean": {n: float(np.mean(best[n])) for n in SIZES},
        "models": {
            name: {
                n: {"mean_length": float(np.mean(r[n]["lengths"])), "median_ms": r[n]["median_ms"]}
                for n in SIZES
            }
            for name, r in results.items()
        },
        "paper_table5": PAPER_TABLE5,
    }
    (results_dir / "bench_table5.json").write_text(json.dumps(payload, indent=2) + "\n")
    plot(results, best, results_dir / "bench_table5.png")
    print(f"wrote {results_dir / 'bench_table5.json'} and bench_table5.png")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
