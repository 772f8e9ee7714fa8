"""The pointer network against the proven optimum: the paper's Table 7 and Table 6 analogues.

    python benchmarks/bench_ptrnet.py \
        --models planner/ptrnet/checkpoints/baseline planner/ptrnet/checkpoints/full \
        [--instances 1000] [--samples 128]

For each model folder (a ``safpick train`` output; ``best.pt`` is used): on the
seed paper's three instances and on ``--instances`` seeded uniform random
instances with n = 40, the mean tour length, the mean gap to the exact
solver's proven optimum, and the inference time per instance, for greedy
decoding, sampling ``--samples`` tours in one batch, and sampling then 2-opt /
Or-opt. Then the Table 6 columns: parameters before and after pruning,
sparsity, mean seconds per training step (from the run's log), steps trained.
Prints the tables and writes ``benchmarks/results/bench_ptrnet.json``.
"""

from __future__ import annotations

import argparse
import csv
import json
import platform
import sys
import time
from pathlib import Path

import numpy as np
import torch

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import planner  # noqa: E402
from planner.ptrnet.infer import PtrNetPlanner  # noqa: E402
from planner.ptrnet.train import load_checkpoint, report, resume_state  # noqa: E402

PAPER = json.loads((ROOT / "tests" / "data" / "paper_instances.json").read_text())
PAPER_MODEL = {"25": 5.826, "31": 6.356, "43": 10.784}
MODES = {
    "greedy": {"decode": "greedy"},
    "sample": {"decode": "sample"},
    "sample+2opt": {"decode": "sample", "polish": True},
}


def _instances(count: int) -> list[np.ndarray]:
    return [np.random.default_rng(4_000_000 + k).random((40, 3)) for k in range(count)]


def _evaluate(model: Path, instances: list[np.ndarray], optima: list[float], samples: int) -> dict:
    out = {}
    for mode, params in MODES.items():
        solver = PtrNetPlanner(checkpoint=str(model / "best.pt"), samples=samples, **params)
        costs, times = [], []
        for points in instances:
            start = time.perf_counter()
            result = solver.solve(planner.PickInstance(points), seed=0)
            times.append(time.perf_counter() - start)
            costs.append(result.cost)
        gaps = np.array(costs) / np.array(optima) - 1
        out[mode] = {
            "mean_length": float(np.mean(costs)),
            "mean_gap_pct": 100 * float(gaps.mean()),
            "ms_per_instance": 1e3 * float(np.median(times)),
        }
    return out


def _paper(model: Path, samples: int) -> dict:
    out = {}
    for n in ("25", "31", "43"):
        points = np.array(PAPER["instances"][n])
        row = {}
        for mode, params in MODES.items():
            solver = PtrNetPlanner(checkpoint=str(model / "best.pt"), samples=samples, **params)
            row[mode] = solver.solve(planner.PickInstance(points), seed=0).cost
        out[n] = row
    return out


def _table6(model: Path) -> dict:
    state = resume_state(model / "latest.pt")
    rows = list(csv.DictReader(open(model / "log.csv")))
    seconds = [float(r["seconds_per_step"]) for r in rows]
    return {**report(state), "steps": state.step, "seconds_per_step": float(np.median(seconds))}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--models", nargs="+", required=True)
    parser.add_argument("--instances", type=int, default=1000)
    parser.add_argument("--samples", type=int, default=128)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "bench_ptrnet.json"))
    args = parser.parse_args()
    torch.set_num_threads(args.threads)

    instances = _instances(args.instances)
    exact = planner.get("exact")
    optima = []
    for k, points in enumerate(instances, 1):
        optima.append(exact.solve(planner.PickInstance(points)).cost)
        if k % 100 == 0:
            print(f"optima: {k}/{len(instances)}", flush=True)
    paper_optima = {
        n: exact.solve(planner.PickInstance(np.array(PAPER["instances"][n]))).cost for n in PAPER_MODEL
    }

    results = {}
    for folder in args.models:
        model = Path(folder)
        name = load_checkpoint(model / "best.pt")["train_config"]["variant"]
        print(f"evaluating {name} ({model})", flush=True)
        results[name] = {
            "folder": str(model),
            "random_n40": _evaluate(model, instances, optima, args.samples),
            "paper": _paper(model, args.samples),
            "table6": _table6(model),
        }

    print(
        f"\nRandom n = 40 ({args.instances} instances): mean length, gap to the proven optimum, ms/instance"
    )
    print("| model | greedy | sampling-" + str(args.samples) + " | sampling + 2-opt |")
    print("|---|---|---|---|")
    for name, r in results.items():
        cells = [
            f"{m['mean_length']:.3f} ({m['mean_gap_pct']:.2f}%, {m['ms_per_instance']:.1f} ms)"
            for m in r["random_n40"].values()
        ]
        print(f"| {name} | " + " | ".join(cells) + " |")
    print("\nPaper instances, length in the paper's units (optimum; the paper's AC-RL-PtrNet)")
    print("| model | n | greedy | sampling | sampling + 2-opt | optimum | paper |")
    print("|---|---|---|---|---|---|---|")
    for name, r in results.items():
        for n, row in r["paper"].items():
            print(
                f"| {name} | {n} | {row['greedy']:.3f} | {row['sample']:.3f} | {row['sample+2opt']:.3f} | "
                f"{paper_optima[n]:.3f} | {PAPER_MODEL[n]:.3f} |"
            )
    print("\nTable 6 analogue")
    print("| model | params | after pruning | sparsity | s/step (median) | steps |")
    print("|---|---|---|---|---|---|")
    for name, r in results.items():
        t = r["table6"]
        print(
            f"| {name} | {t['params_initial']:,} | {t['params_pruned']:,} | {t['sparsity_pct']:.2f}% | "
            f"{t['seconds_per_step']:.2f} | {t['steps']} |"
        )
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    payload = {
        "benchmark": "bench_ptrnet",
        "machine": {
            "platform": platform.platform(),
            "python": platform.python_version(),
            "threads": args.threads,
        },
        "instances": args.instances,
        "samples": args.samples,
        "paper_optima": paper_optima,
        "results": results,
    }
    out.write_text(json.dumps(payload, indent=2) + "\n")
    print(f"\nwrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
