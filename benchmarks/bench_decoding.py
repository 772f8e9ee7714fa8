"""Decoding the shipped learned planners: greedy, multistart over first nodes and cube symmetries,
sampling, each with and without 2-opt, against the proven optimum.

    python benchmarks/bench_decoding.py [--instances 100] [--threads 1]

Random set: the first ``--instances`` of bench_ptrnet.py's seeded uniform instances (n = 40 in the
unit cube, closed tours), whose proven optima bench_ptrnet.py caches in
``benchmarks/results/optima_n40.json``. Each instance is solved through the planner one at a time
(``--threads`` torch threads); the time per instance is the planner's own planning time, and the
polished variants add the 2-opt / Or-opt pass (planner.local_search) on the decoded tour, timed
apart, so each tour is decoded once. Also the seed paper's three instances against the paper's own
AC-RL-PtrNet lengths, and each model's greedy time at n = 50 (the first ``--instances`` of
bench_ptrnet's seeded n = 50 set). Prints the tables and writes ``benchmarks/results/bench_decoding.json`` and
``bench_decoding.png`` (gap against time).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import torch

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from benchmarks.bench_ptrnet import PAPER, PAPER_MODEL, _instances, cached_optima_n40  # noqa: E402
from benchmarks.machine import describe, weights_of  # noqa: E402
from safpick import planner  # noqa: E402
from safpick.planner.local_search import local_search  # noqa: E402
from safpick.planner.types import cycle_cost  # noqa: E402

MODES: dict[str, dict[str, object]] = {
    "greedy": {"decode": "greedy"},
    "multistart x1": {"decode": "multistart", "symmetries": 1},
    "multistart x8": {"decode": "multistart", "symmetries": 8},
    "multistart x48": {"decode": "multistart", "symmetries": 48},
    "sample 128": {"decode": "sample", "samples": 128},
}
MODELS = ("ac-rl-ptrnet", "ptrnet", "pomo-cube40")


def _solve(name: str, params: dict, points: np.ndarray) -> tuple[float, float, float, float]:
    """(length, planning s, polished length, planning + polish s) on one instance."""
    instance = planner.PickInstance(points)
    result = planner.get(name, **params).solve(instance, seed=0)
    start = time.perf_counter()
    polished, _ = local_search(instance.cycle_matrix, instance.cycle_from_tour(result.tour.order))
    polish_s = time.perf_counter() - start
    return (
        result.cost,
        result.planning_time_s,
        cycle_cost(instance.cycle_matrix, polished),
        (result.planning_time_s + polish_s),
    )


def plot(rows: list[dict], png: Path) -> None:
    """Gap against time per instance: a colour per model, a point per decoding, hollow with 2-opt."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 5))
    for k, name in enumerate(MODELS):
        mine = [r for r in rows if r["model"] == name]
        colour = f"C{k}"
        for polished, marker, suffix in ((False, "o", ""), (True, "s", " +2-opt")):
            t = [1e3 * r["median_2opt_s" if polished else "median_s"] for r in mine]
            g = [r["gap_2opt_pct" if polished else "gap_pct"] for r in mine]
            ax.plot(
                t,
                g,
                marker=marker,
                color=colour,
                ls="none",
                fillstyle="none" if polished else "full",
                label=name + suffix,
            )
            if not polished:
                for r, x, y in zip(mine, t, g, strict=True):
                    ax.annotate(r["mode"], (x, y), fontsize=7, xytext=(3, 3), textcoords="offset points")
    ax.set_xscale("log")
    ax.set_yscale("symlog", linthresh=0.1)  # 2-opt can reach the optimum: a gap of 0 stays on the plot
    ax.set_ylim(0, 1.6 * max(max(r["gap_pct"], r["gap_2opt_pct"]) for r in rows))
    ax.set_xlabel("median planning time per instance (ms)")
    ax.set_ylabel("mean gap to the proven optimum (%)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    ax.set_title("Decoding the learned planners, uniform n = 40")
    fig.tight_layout()
    fig.savefig(png, dpi=110)
    plt.close(fig)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--instances", type=int, default=100)
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    optima = cached_optima_n40(args.instances)
    instances = _instances(args.instances)
    rows = []
    for name in MODELS:
        for mode, params in MODES.items():
            runs = np.array([_solve(name, params, points) for points in instances])
            paper = {n: _solve(name, params, np.array(PAPER["instances"][n]))[::2] for n in PAPER_MODEL}
            row = {
                "model": name,
                "mode": mode,
                "gap_pct": float(100 * np.mean(runs[:, 0] / optima - 1)),
                "median_s": float(np.median(runs[:, 1])),
                "gap_2opt_pct": float(100 * np.mean(runs[:, 2] / optima - 1)),
                "median_2opt_s": float(np.median(runs[:, 3])),
                "paper": {n: {"length": a, "with_2opt": b} for n, (a, b) in paper.items()},
            }
            rows.append(row)
            papers = " / ".join(f"{row['paper'][n]['length']:.3f}" for n in PAPER_MODEL)
            papers2 = " / ".join(f"{row['paper'][n]['with_2opt']:.3f}" for n in PAPER_MODEL)
            print(
                f"{name:13s} {mode:15s} gap {row['gap_pct']:6.2f} % in {1e3 * row['median_s']:7.1f} ms;"
                f" +2-opt {row['gap_2opt_pct']:6.2f} % in {1e3 * row['median_2opt_s']:7.1f} ms;"
                f" paper {papers} (+2-opt {papers2})",
                flush=True,
            )
    print("the paper's AC-RL-PtrNet: " + " / ".join(f"{v}" for v in PAPER_MODEL.values()))
    at_50 = _instances(args.instances, n=50)
    greedy_n50 = {}
    for name in MODELS:
        solver = planner.get(name, **MODES["greedy"])
        times = [solver.solve(planner.PickInstance(p), seed=0).planning_time_s for p in at_50]
        greedy_n50[name] = 1e3 * float(np.median(times))
    print("greedy at n = 50, median ms: " + ", ".join(f"{k} {v:.1f}" for k, v in greedy_n50.items()))
    out = ROOT / "benchmarks" / "results" / "bench_decoding.json"
    payload = {
        "machine": describe(threads=args.threads),
        "weights": {name: weights_of(name) for name in MODELS},
        "instances": args.instances,
        "rows": rows,
        "greedy_ms_n50": greedy_n50,
    }
    out.write_text(json.dumps(payload, indent=2) + "\n")
    plot(rows, out.with_suffix(".png"))
    print(f"wrote {out} and {out.with_suffix('.png').name}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
