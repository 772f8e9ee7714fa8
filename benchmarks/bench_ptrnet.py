"""The pointer network against the proven optimum: the paper's Table 7 and Table 6 analogues.

    python benchmarks/bench_ptrnet.py [--models CHECKPOINT ...] [--instances 1000] [--samples 128]

By default the four ablation models (``planner/ptrnet/checkpoints/ablation``,
baseline / DEMA / DEMA + pruning / full, trained to the same step count) and
the two shipped models. For each checkpoint: on the seed paper's three
instances and on ``--instances`` seeded uniform random instances with n = 40,
the mean tour length and the mean gap to the exact solver's proven optimum
(all instances, decoded in batches), and the median inference time per
instance through the planner (the first 100, one at a time), for greedy
decoding, sampling ``--samples`` tours in one batch, and sampling then
2-opt / Or-opt; greedy time also at n = 50. Then the Table 6 columns: parameters before and after
pruning, sparsity, median seconds per training step (from the run's
``log.csv`` beside the checkpoint), steps trained. The optima are cached in
``benchmarks/results/optima_n40.json`` (recomputed when the instance set
changes). Prints the tables and writes ``benchmarks/results/bench_ptrnet.json``.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
import time
from pathlib import Path

import numpy as np
import torch

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from benchmarks.machine import describe  # noqa: E402
from safpick import planner  # noqa: E402
from safpick.planner.local_search import local_search  # noqa: E402
from safpick.planner.normalise import unit_cube  # noqa: E402
from safpick.planner.ptrnet.infer import CHECKPOINTS, PtrNetPlanner, load_actor  # noqa: E402
from safpick.planner.ptrnet.prune import parameter_report  # noqa: E402
from safpick.planner.ptrnet.train import load_model  # noqa: E402
from safpick.planner.types import closed_tour_length  # noqa: E402
from safpick.sim.atomic import write_atomically  # noqa: E402

DEFAULT_MODELS = [
    *(CHECKPOINTS / "ablation" / v / "model.pt" for v in ("baseline", "dema", "dema-prune", "full")),
    CHECKPOINTS / "baseline" / "model.pt",
    CHECKPOINTS / "full" / "model.pt",
]
COMPONENTS = {  # Table 7's columns: DEMA, pruning, enhanced critic
    "baseline": ("x", "x", "x"),
    "dema": ("v", "x", "x"),
    "nodist-dema": ("v (no dist.)", "x", "x"),
    "dema-prune": ("v", "v", "x"),
    "full": ("v", "v", "v"),
}
SEED_BASE = 4_000_000

PAPER = json.loads((ROOT / "tests" / "data" / "paper_instances.json").read_text())
PAPER_MODEL = {"25": 5.826, "31": 6.356, "43": 10.784}
MODES = {
    "greedy": {"decode": "greedy"},
    "sample": {"decode": "sample"},
    "sample+2opt": {"decode": "sample", "polish": True},
}


def _with_samples(params: dict, samples: int) -> dict:
    """A mode's parameters with the sample count where it samples (greedy refuses one)."""
    return {**params, "samples": samples} if params["decode"] == "sample" else params


def _instances(count: int, n: int = 40) -> list[np.ndarray]:
    return [np.random.default_rng(SEED_BASE + k).random((n, 3)) for k in range(count)]


OPTIMA_N40 = ROOT / "benchmarks" / "results" / "optima_n40.json"
"""The proven optima of the seeded n = 40 set, which the decoding, polish and training benchmarks reuse."""


def _optima(instances: list[np.ndarray], cache: Path) -> list[float]:
    """Proven optima of the random set, from the cache when it holds this set or a larger one
    (instance k is seeded alone, so a smaller set is a larger one's first instances): a smaller
    run reads a larger cache and leaves it as it is."""
    key = {"seed_base": SEED_BASE, "count": len(instances), "n": int(instances[0].shape[0])}
    if cache.exists():
        stored = json.loads(cache.read_text())
        held = stored.get("key", {})
        if {**held, "count": len(instances)} == key and held.get("count", 0) >= len(instances):
            return stored["optima"][: len(instances)]
    exact = planner.get("exact")
    optima = []
    for k, points in enumerate(instances, 1):
        result = exact.solve(planner.PickInstance(points))
        if not result.optimal:
            raise RuntimeError(f"instance {k - 1}: the exact solver did not prove optimality")
        optima.append(result.cost)
        if k % 50 == 0 or k == len(instances):
            print(f"optima: {k}/{len(instances)}", flush=True)
    cache.parent.mkdir(parents=True, exist_ok=True)
    cache.write_text(json.dumps({"key": key, "optima": optima}) + "\n")
    return optima


def cached_optima_n40(count: int) -> np.ndarray:
    """The proven optima of the first ``count`` seeded n = 40 instances, as this benchmark cached
    them; the benchmarks that reuse its set stop in one line when the cache does not cover it."""
    path = OPTIMA_N40
    if not path.is_file():
        raise SystemExit(f"{path}: no optima cache; run benchmarks/bench_ptrnet.py first")
    cache = json.loads(path.read_text())
    key = cache["key"]
    if key["seed_base"] != SEED_BASE or key["n"] != 40 or key["count"] < count:
        raise SystemExit("run benchmarks/bench_ptrnet.py first: its optima cache does not cover this set")
    return np.array(cache["optima"][:count])


def _greedy_ms_n50(model: Path, count: int = 100) -> float:
    solver = PtrNetPlanner(checkpoint=str(model), decode="greedy")
    times = []
    for points in _instances(count, n=50):
        start = time.perf_counter()
        solver.solve(planner.PickInstance(points), seed=0)
        times.append(time.perf_counter() - start)
    return 1e3 * float(np.median(times))


TIMED = 100
"""Instances timed one at a time through the planner (the first ones of the set)."""
CHUNK = 8
"""Instances decoded together in the batched quality pass (CHUNK x samples tours per forward)."""


@torch.no_grad()
def _batched_quality(model: Path, instances: list[np.ndarray], samples: int) -> dict[str, list[float]]:
    """Tour lengths of greedy, best-of-``samples`` and polished decoding, decoded in batches.

    The same model, normalisation and decoding as the planner, with many
    instances per forward pass so 1000 instances take minutes, not an hour;
    the sampled tours come from one generator per chunk instead of one per
    instance, so they are other draws from the same distribution.
    """
    actor = load_actor(str(model))
    unit = torch.from_numpy(np.stack([unit_cube(p) for p in instances])).float()
    greedy_tours, _ = actor(unit, decode="greedy")
    costs = {mode: [] for mode in MODES}
    costs["greedy"] = [closed_tour_length(p, t) for p, t in zip(instances, greedy_tours.numpy(), strict=True)]
    generator = torch.Generator().manual_seed(0)
    for first in range(0, len(instances), CHUNK):
        chunk = instances[first : first + CHUNK]
        x = unit[first : first + CHUNK].repeat_interleave(samples, dim=0)
        tours, _ = actor(x, decode="sample", generator=generator)
        tours = tours.numpy().reshape(len(chunk), samples, -1)
        for points, drawn in zip(chunk, tours, strict=True):
            lengths = [closed_tour_length(points, t) for t in drawn]
            best = drawn[int(np.argmin(lengths))]
            costs["sample"].append(min(lengths))
            matrix = np.linalg.norm(points[:, None] - points[None], axis=-1)
            cycle = np.roll(best, -int(np.flatnonzero(best == 0)[0]))
            polished, _ = local_search(matrix, cycle)
            costs["sample+2opt"].append(closed_tour_length(points, polished))
    return costs


CACHE = ROOT / "benchmarks" / "results" / ".cache"


def _cached_quality(model: Path, instances: list[np.ndarray], samples: int) -> dict[str, list[float]]:
    """:func:`_batched_quality`, kept per checkpoint content (the slow part; timing is always redone)."""
    import hashlib

    digest = hashlib.sha256(model.read_bytes()).hexdigest()[:16]
    path = CACHE / f"quality-{digest}-{SEED_BASE}-{len(instances)}-{samples}.json"
    if path.exists():
        return json.loads(path.read_text())
    costs = _batched_quality(model, instances, samples)
    write_atomically(path, json.dumps(costs))  # a run stopped mid-write leaves no damaged cache
    return costs


def _evaluate(model: Path, instances: list[np.ndarray], optima: list[float], samples: int) -> dict:
    costs = _cached_quality(model, instances, samples)
    out = {}
    for mode, params in MODES.items():
        solver = PtrNetPlanner(checkpoint=str(model), **_with_samples(params, samples))
        solver.solve(planner.PickInstance(instances[0]), seed=0)  # warm-up
        times = []
        for points in instances[:TIMED]:
            start = time.perf_counter()
            solver.solve(planner.PickInstance(points), seed=0)
            times.append(time.perf_counter() - start)
        gaps = np.array(costs[mode]) / np.array(optima) - 1
        out[mode] = {
            "mean_length": float(np.mean(costs[mode])),
            "mean_gap_pct": 100 * float(gaps.mean()),
            "max_gap_pct": 100 * float(gaps.max()),
            "ms_per_instance": 1e3 * float(np.median(times)),
        }
    return out


def _paper(model: Path, samples: int) -> dict:
    out = {}
    for n in ("25", "31", "43"):
        points = np.array(PAPER["instances"][n])
        row = {}
        for mode, params in MODES.items():
            solver = PtrNetPlanner(checkpoint=str(model), **_with_samples(params, samples))
            row[mode] = solver.solve(planner.PickInstance(points), seed=0).cost
        out[n] = row
    return out


def _step_time(variant: str, steps: int = 8) -> float:
    """Median seconds per training step (batch 256, n = 40) here, on every core, after a warm-up step."""
    import os

    from safpick.planner.ptrnet.train import TrainConfig, new_state, train_step

    threads = torch.get_num_threads()
    torch.set_num_threads(os.cpu_count() or 1)
    try:
        state = new_state(TrainConfig(variant=variant))
        train_step(state)
        times = []
        for _ in range(steps):
            start = time.perf_counter()
            train_step(state)
            times.append(time.perf_counter() - start)
    finally:
        torch.set_num_threads(threads)
    return float(np.median(times))


def _table6(model: Path) -> dict:
    trained = load_model(model)
    with open(model.parent / "log.csv") as handle:
        rows = [r for r in csv.DictReader(handle) if int(r["step"]) <= trained.step]
    seconds = [float(r["seconds_per_step"]) for r in rows]
    return {
        **parameter_report(trained.actor, trained.critic, trained.pruner),
        "variant": trained.config.variant,
        "steps": trained.step,
        "batch": trained.config.batch,
        "seconds_per_step": float(np.median(seconds)),
        "seconds_per_step_here": _step_time(trained.config.variant),
    }


def _print_tables(results: dict, args: argparse.Namespace, paper_optima: dict) -> None:
    k = args.samples
    print(f"\nTable 7 analogue, random n = 40 ({args.instances} instances): gap to the proven optimum")
    print(f"(mean length), median ms per instance; greedy ms also at n = 50; {args.threads} thread(s)")
    print(
        f"| model | DEMA | pruning | critic+ | greedy | sampling-{k} | sampling-{k} + 2-opt | greedy n=50 |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for name, r in results.items():
        cells = [
            f"{m['mean_gap_pct']:.2f}% ({m['mean_length']:.3f}), {m['ms_per_instance']:.1f} ms"
            for m in r["random_n40"].values()
        ]
        flags = COMPONENTS[r["table6"]["variant"]]
        print(f"| {name} | {' | '.join(flags)} | " + " | ".join(cells) + f" | {r['greedy_ms_n50']:.1f} ms |")
    print("\nTable 7 analogue, the paper's instances: length in the paper's units")
    header = " | ".join(f"n={n} greedy / sampling / +2-opt" for n in paper_optima)
    print(f"| model | {header} |")
    print("|---|" + "---|" * len(paper_optima))
    for name, r in results.items():
        cells = [
            f"{row['greedy']:.3f} / {row['sample']:.3f} / {row['sample+2opt']:.3f}"
            for row in r["paper"].values()
        ]
        print(f"| {name} | " + " | ".join(cells) + " |")
    print("| proven optimum | " + " | ".join(f"{v:.3f}" for v in paper_optima.values()) + " |")
    print("| paper's AC-RL-PtrNet | " + " | ".join(f"{PAPER_MODEL[n]:.3f}" for n in paper_optima) + " |")
    print("\nTable 6 analogue")
    print(
        "| model | params | after pruning | sparsity | s/step here (all cores) | "
        "s/step in training (log median) | steps x batch |"
    )
    print("|---|---|---|---|---|---|---|")
    for name, r in results.items():
        t = r["table6"]
        print(
            f"| {name} | {t['params_initial']:,} | {t['params_pruned']:,} | {t['sparsity_pct']:.2f}% | "
            f"{t['seconds_per_step_here']:.2f} | {t['seconds_per_step']:.2f} | {t['steps']} x {t['batch']} |"
        )


def _plot(results: dict, samples: int, png: Path) -> None:
    """Gap to the optimum per model and decoding (left); greedy validation curves (right)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (bars, curves) = plt.subplots(1, 2, figsize=(13, 4.8))
    names = list(results)
    width = 0.8 / len(MODES)
    for j, mode in enumerate(MODES):
        gaps = [results[n]["random_n40"][mode]["mean_gap_pct"] for n in names]
        bars.bar(
            np.arange(len(names)) + j * width,
            gaps,
            width,
            label=mode.replace("sample", f"sampling-{samples}"),
        )
    bars.set_xticks(np.arange(len(names)) + width, names, rotation=20, ha="right", fontsize=8)
    bars.set_ylabel("mean gap to the proven optimum, random n = 40 (%)")
    bars.legend(fontsize=8)
    bars.grid(axis="y", alpha=0.3)
    for name in names:
        log = ROOT / Path(results[name]["checkpoint"]).parent / "log.csv"
        with open(log) as handle:
            rows = [r for r in csv.DictReader(handle) if r["validation_gap"]]
        steps = [int(r["step"]) for r in rows]
        curves.plot(steps, [100 * float(r["validation_gap"]) for r in rows], label=name, linewidth=1)
    curves.set_xlabel("training step (batch 256)")
    curves.set_ylabel("greedy validation gap to LKH (%)")
    curves.set_ylim(bottom=0)
    curves.legend(fontsize=8)
    curves.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(png, dpi=110)
    plt.close(fig)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--models", nargs="+", default=[str(m) for m in DEFAULT_MODELS])
    parser.add_argument("--instances", type=int, default=1000)
    parser.add_argument("--samples", type=int, default=128)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "bench_ptrnet.json"))
    parser.add_argument(
        "--quality-only",
        action="store_true",
        help="only decode the random set with each model into the cache (a later full run reuses it)",
    )
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    if args.quality_only:
        for path in args.models:
            _cached_quality(Path(path), _instances(args.instances), args.samples)
            print(f"decoded {args.instances} instances with {path}", flush=True)
        return 0

    instances = _instances(args.instances)
    optima = _optima(instances, OPTIMA_N40)
    exact = planner.get("exact")
    paper_optima = {
        n: exact.solve(planner.PickInstance(np.array(PAPER["instances"][n]))).cost for n in PAPER_MODEL
    }

    results = {}
    for path in args.models:
        model = Path(path)
        table6 = _table6(model)
        shipped = "ablation" not in model.parts
        name = f"{table6['variant']} @ {table6['steps']}" + (" (shipped)" if shipped else "")
        print(f"evaluating {name} ({model})", flush=True)
        results[name] = {
            "checkpoint": str(model.relative_to(ROOT) if model.is_relative_to(ROOT) else model),
            "random_n40": _evaluate(model, instances, optima, args.samples),
            "greedy_ms_n50": _greedy_ms_n50(model),
            "paper": _paper(model, args.samples),
            "table6": table6,
        }

    _print_tables(results, args, paper_optima)
    _plot(results, args.samples, ROOT / "benchmarks" / "results" / "bench_ptrnet.png")
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    payload = {
        "benchmark": "bench_ptrnet",
        "machine": describe(torch=torch.__version__, threads=args.threads),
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
