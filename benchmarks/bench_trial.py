"""Field-trial benchmark: a 10 m row against the clock, time-aware sequencing, the motion model's accuracy.

    python benchmarks/bench_trial.py [--n-seeds 10] [--workers 2]

1. Speed: one 10 m row of the default field scenario with LKH on length, in
   this process: wall time, stops, heads, executed time, real-time factor; at
   the scenario's stop spacing and again with a stop at every plant.
2. Time-aware against length-optimal sequencing: LKH over the motion model's
   time-cost matrix against LKH over Euclidean length, on every shipped field
   scenario for ``--n-seeds`` fields (3 m rows, run as a sweep): executed time
   per objective, the paired change (also as a share of the transfer time,
   the part of picking time an order can change), a paired t-test.
3. The motion model against the physics: (executed - predicted) / predicted
   picking time over every stop of part 2.

Prints the tables and writes ``benchmarks/results/bench_trial.json`` and
``bench_trial.png`` (the paired change per field).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from benchmarks.machine import describe  # noqa: E402
from safpick.sim import motion, summary, sweep  # noqa: E402
from safpick.sim import scenario as scenario_mod  # noqa: E402
from safpick.sim.results import RunRecord  # noqa: E402
from safpick.sim.trial import run_trial  # noqa: E402

FIELD_SCENARIOS = ("field-yuhong1", "field-yunhong5")


def speed(row_length: float, stop_overlap: float | None = None) -> dict:
    """One row with LKH in this process; ``stop_overlap`` (m) overrides the scenario's stop spacing."""
    sc = scenario_mod.load("field-yuhong1")
    sc = dataclasses.replace(sc, field=dataclasses.replace(sc.field, row_length=row_length))
    if stop_overlap is not None:
        sc = dataclasses.replace(sc, trial=dataclasses.replace(sc.trial, stop_overlap=stop_overlap))
    label = f"{row_length:g} m row, stop overlap {sc.trial.stop_overlap:g} m"
    start = time.perf_counter()
    result = run_trial(
        sc, "lkh", seed=0, progress=lambda d, t: print(f"\r{label}: stop {d}/{t}", end="", flush=True)
    )
    wall = time.perf_counter() - start
    print()
    totals = result.totals()
    return {
        "row_length_m": row_length,
        "stop_overlap_m": sc.trial.stop_overlap,
        "stops": len(result.stops),
        "heads": totals.heads,
        "picked": totals.picked,
        "executed_time_s": totals.executed_time_s,
        "wall_time_s": wall,
        "real_time_factor": totals.executed_time_s / wall,
    }


def transfer_time(record: RunRecord, cycle: float) -> float:
    """Executed picking time less each executed pick's cycle: the transfers, which an order can change."""
    return sum(s.picking_time_s - (s.heads - s.skipped) * cycle for s in record.stops)


def time_aware(seeds: int, workers: int) -> tuple[dict, list[RunRecord]]:
    specs = sweep.expand(FIELD_SCENARIOS, [sweep.PlannerSpec("lkh")], ["euclidean", "time"], range(seeds))
    with tempfile.TemporaryDirectory() as tmp:
        done = [0]

        def progress(spec, record, resumed):
            done[0] += 1
            print(f"\rtime-aware sweep: {done[0]}/{len(specs)} runs", end="", flush=True)

        records = sweep.run_sweep(specs, Path(tmp), workers=workers, on_done=progress)
    print()
    stats = summary.summarise(records)
    out = {}
    for aware in stats.time_aware:
        scenario, planner, change = aware.scenario, aware.planner, aware.change
        length = [r for r in records if r.key.scenario == scenario and r.key.objective == "euclidean"]
        timed = [r for r in records if r.key.scenario == scenario and r.key.objective == "time"]
        sc = scenario_mod.load(scenario)
        # The part of a pick no order changes: one figure under the Cartesian timing only (the drive
        # timing's depends on where each head is, which a run record does not hold).
        cartesian = sc.motion.timing == "cartesian"
        cycle = motion.pick_cycle_time(sc.motion, sc.sim.control_dt) if cartesian else float("nan")
        length_transfer = np.array([transfer_time(r, cycle) for r in length])
        timed_transfer = np.array([transfer_time(r, cycle) for r in timed])
        out[scenario] = {
            "planner": planner,
            "seeds": change.n,
            "length_executed_s": float(np.mean([r.totals.executed_time_s for r in length])),
            "time_executed_s": float(np.mean([r.totals.executed_time_s for r in timed])),
            "change_s": change.mean,
            "change_ci_s": change.half_width,
            "reduction_pct": aware.reduction_pct,
            "pick_cycle_s": cycle,
            "length_transfer_s": float(length_transfer.mean()),
            "transfer_reduction_pct": float(100 * (1 - timed_transfer.sum() / length_transfer.sum())),
            "t_p": change.t_p,
            "wilcoxon_p": change.wilcoxon_p,
            "per_seed_change_s": [
                b.totals.executed_time_s - a.totals.executed_time_s
                for a, b in zip(length, timed, strict=True)
            ],
            "stops_worse": int(
                sum(
                    sb.picking_time_s > sa.picking_time_s + 1e-9
                    for a, b in zip(length, timed, strict=True)
                    for sa, sb in zip(a.stops, b.stops, strict=True)
                )
            ),
            "stops": sum(len(r.stops) for r in length),
        }
    return out, records


def prediction(records: list[RunRecord]) -> dict:
    errors = np.array(
        [
            s.picking_time_s / s.predicted_time_s - 1
            for r in records
            for s in r.stops
            if s.predicted_time_s > 0
        ]
    )
    tracking = max(s.max_tracking_error_mm for r in records for s in r.stops)
    return {
        "stops": len(errors),
        "mean_pct": 100 * float(errors.mean()),
        "max_abs_pct": 100 * float(np.abs(errors).max()),
        "max_tracking_error_mm": tracking,
    }


def plot(aware: dict, png: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.2))
    for k, row in enumerate(aware.values()):
        change = np.array(row["per_seed_change_s"])
        ax.scatter(np.full(len(change), k) + np.linspace(-0.15, 0.15, len(change)), change, s=14)
        ax.hlines(change.mean(), k - 0.3, k + 0.3, color="k")
    ax.axhline(0, color="0.5", linewidth=0.8)
    ax.set_xticks(range(len(aware)), list(aware))
    ax.set_ylabel("executed time, time objective - length objective (s)")
    ax.set_title("LKH on the motion model's time-cost matrix vs on length, per field (3 m rows)", fontsize=9)
    ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    fig.savefig(png, dpi=110)
    plt.close(fig)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n-seeds", type=int, default=10, help="fields (seeds) per scenario")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--row-length", type=float, default=10.0)
    parser.add_argument(
        "--dense-overlap", type=float, default=0.45, help="stop overlap (m) of the dense speed run"
    )
    parser.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "bench_trial.json"))
    args = parser.parse_args()

    # The scenario's spacing (a workspace diameter less 0.1 m), then one stop per plant (150 mm).
    fast = [speed(args.row_length), speed(args.row_length, stop_overlap=args.dense_overlap)]
    aware, records = time_aware(args.n_seeds, args.workers)
    accuracy = prediction(records)

    print(f"\nSpeed: one {args.row_length:g} m row, field-yuhong1, LKH, one process")
    print("| stop overlap | stops | heads (picked) | executed time | wall time | real-time factor |")
    print("|---|---|---|---|---|---|")
    for row in fast:
        print(
            f"| {row['stop_overlap_m']:g} m | {row['stops']} | {row['heads']} ({row['picked']}) | "
            f"{row['executed_time_s']:.1f} s | {row['wall_time_s']:.1f} s | {row['real_time_factor']:.1f}x |"
        )
    print(f"\nTime-aware against length-optimal sequencing (LKH, 3 m rows, {args.n_seeds} fields each)")
    print(
        "| scenario | executed, length obj. | executed, time obj. | change | of transfer time "
        "| t-test p | slower stops |"
    )
    print("|---|---|---|---|---|---|---|")
    for scenario, row in aware.items():
        print(
            f"| {scenario} | {row['length_executed_s']:.2f} s | {row['time_executed_s']:.2f} s | "
            f"{row['change_s']:+.2f} ± {row['change_ci_s']:.2f} s ({-row['reduction_pct']:+.2f}%) | "
            f"{-row['transfer_reduction_pct']:+.2f}% of {row['length_transfer_s']:.1f} s | "
            f"{row['t_p']:.2g} | {row['stops_worse']} of {row['stops']} |"
        )
    print(
        f"\nMotion model against the physics over {accuracy['stops']} stops: mean "
        f"{accuracy['mean_pct']:+.3f}%, max |error| {accuracy['max_abs_pct']:.3f}%; "
        f"largest tracking error {accuracy['max_tracking_error_mm']:.2f} mm"
    )
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    payload = {
        "benchmark": "bench_trial",
        "machine": describe(),
        "speed": fast,
        "time_aware": aware,
        "prediction_error": accuracy,
    }
    out.write_text(json.dumps(payload, indent=2) + "\n")
    plot(aware, out.with_suffix(".png"))
    print(f"\nwrote {out} and {out.with_suffix('.png')}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
