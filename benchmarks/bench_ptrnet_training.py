"""What the learned-routing literature's training does for the paper's own model (the full AC-RL-PtrNet).

    python benchmarks/bench_ptrnet_training.py [--instances 1000] [--threads 1]

Three runs of 1000 steps from the same seed as the Table 7 ablation's full model (batch 256 at
n = 40, the paper's critic and learning-rate schedule), each changing one thing, and that run
again with the code and on the machine the three ran on; their config files, logs, curves and
weights are in ``planner/ptrnet/checkpoints/experiments/``:

- ``paper-schedule``: the ablation's full run again for its first 1000 steps, same seed and
  settings, on today's code: the full model's code has changed in many commits since that run, and
  its first step no longer matches (mean tour length 26.391 against the ablation log's 26.400,
  where the baseline's first step still matches its log to the last digit), so this is the
  reference the three share, and its difference from the ablation's run is the spread one seed
  leaves;
- ``lr-decay``: the learning rate decayed 0.9 every 100 steps instead of the paper's 0.96 every
  5000 (Bello et al.'s), which has not decayed by step 1000: a faster schedule of our choosing,
  not one from a paper, to see whether decay helps inside this budget;
- ``batch512``: batch 512 for 500 steps (as many sampled tours as the others; the learning rate
  not scaled with the batch, and validated every 100 steps to keep five validations);
- ``shared-baseline``: Kool et al. 2019's shared baseline, 8 tours per instance, instead of the critic.

The ablation's own full run (2000 steps, twice the budget) is the fifth row. From each log: the
greedy validation gap to LKH (the 256 seeded validation instances every run shares, every 200
steps; every 100 for batch 512) after 256 000 sampled training tours, the same number for every
run (step 1000 at batch 256, 500 at batch 512; the shared baseline's are 32 000 instances of 8
tours), at the run's last step and at its best, and the seconds per step on the machine that
trained it. From each run's best validation checkpoint, exported to its weights as the
ablation's were: the greedy and multistart x1 (every first node) gap on the first ``--instances``
of bench_ptrnet's seeded n = 40 instances against their proven optima (bench_ptrnet caches them),
decoded through the ac-rl-ptrnet planner. A folder that is not one finished run (the log short of
its steps, weights not at the best step) is refused in one line. Last, a full-model training step
at batch 256, n = 40 timed here on every core (bench_ptrnet's measurement), against issue 18's
0.5 s. Prints the table and writes ``benchmarks/results/bench_ptrnet_training.json`` and
``bench_ptrnet_training.png`` (the validation curves).
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import sys
from pathlib import Path

import numpy as np
import torch

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from benchmarks.bench_ptrnet import _instances, _step_time, cached_optima_n40  # noqa: E402
from benchmarks.machine import describe  # noqa: E402
from safpick import planner  # noqa: E402
from safpick.planner.ptrnet.params import CHECKPOINTS  # noqa: E402
from safpick.planner.ptrnet.train import load_checkpoint  # noqa: E402

RUNS = {  # name: (folder, steps its log must end at, the processor it trained on, one thread)
    # The ablation's full model is the first 2000 steps of the shipped full model's 20 000-step run.
    "paper's schedule (ablation full)": (CHECKPOINTS / "ablation" / "full", 2000, "2-core Intel Xeon"),
    "paper's schedule, rerun here": (CHECKPOINTS / "experiments" / "paper-schedule", 1000, "2-core AMD EPYC"),
    "lr decay 0.9 / 100 steps": (CHECKPOINTS / "experiments" / "lr-decay", 1000, "2-core AMD EPYC"),
    "batch 512, 500 steps": (CHECKPOINTS / "experiments" / "batch512", 500, "2-core AMD EPYC"),
    "shared baseline (8 tours)": (CHECKPOINTS / "experiments" / "shared-baseline", 1000, "2-core AMD EPYC"),
}
SAME_TOURS = 256_000
"""Sampled training tours (step x batch) at which the runs are compared: step 1000
at batch 256, 500 at batch 512; the shared baseline's 256 a step are 32 instances x 8 tours."""

DECODINGS = {"greedy": {"decode": "greedy"}, "multistart x1": {"decode": "multistart", "symmetries": 1}}
"""Decodings on the test set; x8 would take the full model about 0.7 s an instance here."""


class RunError(Exception):
    """A run folder this benchmark cannot read as a finished run: the one-line reason."""


def read_log(path: Path) -> tuple[dict[int, float], list[float]]:
    """(validation gap per step, seconds of each trained step) from a training log."""
    if not path.is_file():
        raise RunError(f"{path}: no training log")
    gaps, seconds = {}, []
    with open(path, newline="") as handle:
        for row in csv.DictReader(handle):
            if row.get("validation_gap") not in (None, "", "nan"):
                gaps[int(row["step"])] = float(row["validation_gap"])
            if row.get("seconds_per_step") not in (None, "", "nan"):
                seconds.append(float(row["seconds_per_step"]))
    if not gaps or not seconds:
        raise RunError(f"{path}: no validated training steps")
    return gaps, seconds


def read_run(folder: Path, budget: int) -> tuple[dict, dict[int, float], list[float]]:
    """The exported weights' training settings and step, with the log, checked to be one finished run."""
    try:
        weights = load_checkpoint(folder / "model.pt")
    except (OSError, ValueError) as exc:
        raise RunError(str(exc).splitlines()[0]) from None
    settings, step = weights["train_config"], int(weights["step"])
    gaps, seconds = read_log(folder / "log.csv")
    last = max(gaps)
    if last != budget:
        raise RunError(f"{folder}: the log ends at step {last}, not at the run's budget of {budget} steps")
    if step != min(gaps, key=gaps.get):
        raise RunError(f"{folder}: model.pt is step {step}, not the log's best validation step")
    if SAME_TOURS // settings["batch"] not in gaps:
        raise RunError(f"{folder}: no validation after {SAME_TOURS} training tours")
    return settings, gaps, seconds


def plot(curves: dict[str, tuple[dict[int, float], int]], png: Path) -> None:
    """Each run's validation gap against the tours it had sampled (step x batch), so batch 512 is
    compared with the others at as many tours."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import FuncFormatter

    fig, ax = plt.subplots(figsize=(8, 4.5))
    for name, (gaps, batch) in curves.items():
        steps = sorted(gaps)
        ax.plot(
            [s * batch / 1000 for s in steps],
            [100 * gaps[s] for s in steps],
            marker="o",
            markersize=3,
            label=name,
        )
    ax.axvline(SAME_TOURS / 1000, color="grey", lw=0.8, ls=":")
    ax.set_yscale("log")
    ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    ax.yaxis.set_minor_formatter(FuncFormatter(lambda v, _: f"{v:g}" if v in (15, 30, 50) else ""))
    ax.set_xlabel("tours sampled in training, step x batch (thousands)")
    ax.set_ylabel("greedy validation gap to LKH (%)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    ax.set_title("The full AC-RL-PtrNet under the literature's training changes, n = 40")
    fig.tight_layout()
    fig.savefig(png, dpi=110)
    plt.close(fig)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--instances", type=int, default=1000)
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    optima = cached_optima_n40(args.instances)
    instances = _instances(args.instances)
    try:
        runs = {
            name: (read_run(folder, budget), trained_on)
            for name, (folder, budget, trained_on) in RUNS.items()
        }
    except RunError as exc:
        raise SystemExit(f"bench_ptrnet_training: {exc}") from None
    rows, curves = [], {}
    for name, ((settings, gaps, seconds), trained_on) in runs.items():
        curves[name] = (gaps, int(settings["batch"]))
        last, best = max(gaps), min(gaps, key=gaps.get)
        row: dict[str, object] = {
            "run": name,
            "settings": settings,
            "trained_on": trained_on,
            "validation_gap_pct": {
                "same_tours": 100 * gaps[SAME_TOURS // settings["batch"]],
                "last": 100 * gaps[last],
                "best": 100 * gaps[best],
            },
            "last_step": last,
            "best_step": best,
            "median_s_per_step": float(np.median(seconds)),
            "core_hours": float(np.sum(seconds) / 3600),
        }
        folder = RUNS[name][0]
        for mode, params in DECODINGS.items():
            solver = planner.get("ac-rl-ptrnet", checkpoint=str(folder / "model.pt"), **params)
            costs = np.array([solver.solve(planner.PickInstance(p), seed=0).cost for p in instances])
            row[f"{mode}_gap_pct"] = float(100 * np.mean(costs / optima - 1))
        rows.append(row)
        v = row["validation_gap_pct"]
        print(
            f"{name:34s} validation gap: at 256k tours {v['same_tours']:6.2f} %, last (step {last}) "
            f"{v['last']:6.2f} %, best {v['best']:6.2f} % at {best};"
            f" test greedy {row['greedy_gap_pct']:6.2f} %,"
            f" multistart x1 {row['multistart x1_gap_pct']:6.2f} %;"
            f" {row['median_s_per_step']:.2f} s/step on the {trained_on}",
            flush=True,
        )
    step_s = _step_time("full")
    print(f"a full-model training step here (batch 256, n = 40, every core): {step_s:.2f} s", flush=True)
    out = ROOT / "benchmarks" / "results" / "bench_ptrnet_training.json"
    payload = {
        "machine": describe(threads=args.threads),
        "instances": args.instances,
        "same_training_tours": SAME_TOURS,
        "rows": rows,
        "full_step_s_here": step_s,
        "full_step_threads": os.cpu_count() or 1,  # _step_time runs on every core
    }
    out.write_text(json.dumps(payload, indent=2) + "\n")
    plot(curves, out.with_suffix(".png"))
    print(f"wrote {out} and {out.with_suffix('.png').name}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
