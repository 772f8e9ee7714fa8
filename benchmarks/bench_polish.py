"""2-opt on the k best proposed tours, not only the best: the learned planners' ``polish_top``.

    python benchmarks/bench_polish.py [--instances 100] [--threads 1]

A decoding proposes many tours (128 samples, or x8 multistart's 8 x 40 greedy tours) and keeps
the cheapest; ``polish=true`` then runs 2-opt and Or-opt (planner.local_search) on it. A tour a
little longer than the best can lie in a deeper 2-opt basin, so ``polish_top = k`` polishes the
k cheapest distinct proposals and keeps the best result. For each shipped model (ac-rl-ptrnet,
ptrnet, pomo-cube40), decoding (x48 for pomo-cube40 alone) and k in 1, 2, 4, 8, 16: the mean
gap to the proven optimum on the first ``--instances`` of bench_ptrnet.py's seeded n = 40
unit-cube instances (optima cached in ``benchmarks/results/optima_n40.json``) and the median
planning time per instance, decoding and polishing included, each instance solved through the
planner (``--threads`` torch threads). Then pomo-cube40's sampling at k = 1, 4, 8 again on the
cached instances after those (``--instances`` to 1000), which chose no k. Prints the tables and
writes ``benchmarks/results/bench_polish.json`` and ``bench_polish.png``.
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

from benchmarks.bench_ptrnet import _instances, cached_optima_n40  # noqa: E402
from benchmarks.machine import describe, weights_of  # noqa: E402
from safpick import planner  # noqa: E402

MODELS = ("ac-rl-ptrnet", "ptrnet", "pomo-cube40")
DECODINGS: dict[str, dict[str, object]] = {
    "sample 128": {"decode": "sample", "samples": 128},
    "multistart x8": {"decode": "multistart", "symmetries": 8},
    "multistart x48": {"decode": "multistart", "symmetries": 48},
}
X48_MODELS = ("pomo-cube40",)
"""x48 only for the attention model: the LSTM decoders take 3-5 s an instance there."""
TOPS = (1, 2, 4, 8, 16)
HELD_OUT = ("pomo-cube40", "sample 128", (1, 4, 8))
"""Checked again on the cached instances after the first ``--instances``, which chose nothing."""
HELD_OUT_COUNT = 1000


def measure(name: str, params: dict, top: int, instances: list, optima: np.ndarray) -> dict:
    """Mean and worst gap and median planning time of ``name`` polishing its ``top`` best proposals."""
    solver = planner.get(name, **params, polish=True, polish_top=top)
    results = [solver.solve(instance, seed=0) for instance in instances]
    gaps = np.array([r.cost for r in results]) / optima - 1
    return {
        "gap_pct": float(100 * np.mean(gaps)),
        "max_gap_pct": float(100 * np.max(gaps)),
        "median_s": float(np.median([r.planning_time_s for r in results])),
    }


def plot(rows: list[dict], png: Path) -> None:
    """Gap against k: a colour per model, a line style per decoding."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4.5))
    for k, name in enumerate(MODELS):
        for style, mode in zip(("-", "--", ":"), DECODINGS, strict=True):
            mine = [r for r in rows if r["model"] == name and r["mode"] == mode]
            if not mine:
                continue
            ax.plot(
                [r["polish_top"] for r in mine],
                [r["gap_pct"] for r in mine],
                style,
                marker="o",
                color=f"C{k}",
                label=f"{name}, {mode} + 2-opt",
            )
    ax.axhline(0.5, color="grey", lw=0.8, ls=":")
    ax.annotate(
        "issue 18's target for sampling-128 + 2-opt",
        (1, 0.5),
        fontsize=7,
        xytext=(2, 3),
        textcoords="offset points",
        color="grey",
    )
    ax.set_xscale("log", base=2)
    ax.set_xticks(TOPS, [str(t) for t in TOPS])
    ax.set_yscale("log")
    ax.set_xlabel("polish_top: proposed tours polished (the cheapest k)")
    ax.set_ylabel("mean gap to the proven optimum (%)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7)
    ax.set_title("2-opt on the k best proposals, uniform n = 40")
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
    instances = [planner.PickInstance(p) for p in _instances(args.instances)]
    rows = []
    print("| model | decoding | polish_top | gap (%) | median ms |")
    print("|---|---|---|---|---|")
    for name in MODELS:
        for mode, params in DECODINGS.items():
            if mode == "multistart x48" and name not in X48_MODELS:
                continue
            for top in TOPS:
                row = {"model": name, "mode": mode, "polish_top": top}
                row |= measure(name, params, top, instances, optima)
                rows.append(row)
                ms = 1e3 * row["median_s"]
                print(f"| {name} | {mode} + 2-opt | {top} | {row['gap_pct']:.2f} | {ms:.1f} |", flush=True)
    name, mode, tops = HELD_OUT
    held_out = {
        "model": name,
        "mode": mode,
        "first": args.instances,
        "count": HELD_OUT_COUNT - args.instances,
    }
    rest = [planner.PickInstance(p) for p in _instances(HELD_OUT_COUNT)[args.instances :]]
    rest_optima = cached_optima_n40(HELD_OUT_COUNT)[args.instances :]
    held_out["rows"] = [
        {"polish_top": top} | measure(name, DECODINGS[mode], top, rest, rest_optima) for top in tops
    ]
    for row in held_out["rows"]:
        print(
            f"held out ({len(rest)} more instances): {name} {mode} + 2-opt, polish_top {row['polish_top']}:"
            f" {row['gap_pct']:.2f} % in {1e3 * row['median_s']:.1f} ms",
            flush=True,
        )
    out = ROOT / "benchmarks" / "results" / "bench_polish.json"
    payload = {
        "machine": describe(threads=args.threads),
        "weights": {name: weights_of(name) for name in MODELS},
        "instances": args.instances,
        "rows": rows,
        "held_out": held_out,
    }
    out.write_text(json.dumps(payload, indent=2) + "\n")
    plot(rows, out.with_suffix(".png"))
    print(f"wrote {out} and {out.with_suffix('.png').name}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
