"""The drive timing's cost and the time matrix's accuracy.

    python benchmarks/bench_timing.py [--repeats 5]

1. The time matrix under the drive timing (sim.topp's batched TOPP-RA) for
   n = 10 to 50 heads spread over the workspace, one thread: wall time, the
   median of ``--repeats`` (after one warm-up), against the Cartesian
   closed form.
2. Its accuracy against the full timing (toppra on each path, jerk filter
   and checks, as the executor plays it), every ordered pair of picks and
   home: on 20 random workspace heads, and on the first stop of each shipped
   field scenario: the per-entry error (mean, 95th percentile, worst).
3. The full timing's own cost: milliseconds per transfer and per approach.

Prints the tables and writes ``benchmarks/results/bench_timing.json`` and
``bench_timing.png`` (the per-entry errors; matrix time against n).
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")  # one core, as the target is stated
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from benchmarks.machine import describe  # noqa: E402
from safpick.sim import scenario as scenario_mod  # noqa: E402
from safpick.sim.cell import make_field, make_stops  # noqa: E402
from safpick.sim.excite import random_workspace_points  # noqa: E402
from safpick.sim.instance import stop_problem  # noqa: E402
from safpick.sim.motion import (  # noqa: E402
    MotionConfig,
    approach_point,
    on_control_grid,
    time_cost_matrix,
    transfer_path,
)
from safpick.sim.paths import line  # noqa: E402
from safpick.sim.topp import time_path  # noqa: E402

SIZES = (10, 20, 30, 40, 50)
FIELD_SCENARIOS = ("field-yuhong1", "field-yunhong5")


def matrix_time(repeats: int) -> list[dict]:
    sc = scenario_mod.load("field-yuhong1")
    arm, drive, cartesian = sc.arm_timing, sc.motion, MotionConfig(timing="cartesian")
    rows = []
    for n in SIZES:
        heads = random_workspace_points(sc.robot, n, np.random.default_rng(n))
        timed = {}
        for label, motion in (("drive", drive), ("cartesian", cartesian)):
            time_cost_matrix(heads, sc.robot.home_tcp, motion, sc.sim.control_dt, arm=arm)  # warm-up
            walls = []
            for _ in range(repeats):
                start = time.perf_counter()
                time_cost_matrix(heads, sc.robot.home_tcp, motion, sc.sim.control_dt, arm=arm)
                walls.append(time.perf_counter() - start)
            timed[label] = float(np.median(walls))
        rows.append(
            {"n": n, "pairs": n * (n + 1) // 2, "drive_s": timed["drive"], "cartesian_s": timed["cartesian"]}
        )
        print(f"matrix n = {n}: {timed['drive']:.3f} s", flush=True)
    return rows


def entry_errors(heads: np.ndarray, sc: scenario_mod.Scenario) -> tuple[np.ndarray, dict]:
    """Every off-diagonal entry of the drive-timed matrix against the full timing of its moves."""
    motion, arm, dt, home = sc.motion, sc.arm_timing, sc.sim.control_dt, sc.robot.home_tcp
    time_cost_matrix(heads[:3], home, motion, dt, arm=arm)  # warm-up
    start = time.perf_counter()
    matrix = time_cost_matrix(heads, home, motion, dt, arm=arm)
    matrix_s = time.perf_counter() - start
    points = np.vstack([home, [approach_point(h, motion) for h in heads]])
    start = time.perf_counter()
    cycle = []
    for above, head in zip(points[1:], heads, strict=True):
        approach = time_path(line(above, head), arm, path_speed=motion.approach_speed).duration
        cycle.append(2 * float(on_control_grid(approach, dt)) + float(on_control_grid(motion.dwell_time, dt)))
    approach_ms = 1e3 * (time.perf_counter() - start) / len(heads)
    start = time.perf_counter()
    transfer = np.zeros((len(points), len(points)))
    for i in range(len(points)):
        for j in range(len(points)):
            if i == j:
                continue
            # Both directions: the matrix times each pair once, as the same run backwards.
            path = transfer_path(
                points[i], points[j], motion.transfer, motion.arch_clearance, motion.blend_radius
            )
            transfer[i, j] = float(on_control_grid(time_path(path, arm).duration, dt))
    pairs = len(points) * (len(points) - 1)
    transfer_ms = 1e3 * (time.perf_counter() - start) / pairs
    exact = transfer + np.concatenate([[0.0], cycle])[None, :]
    exact[:, 0] = transfer[:, 0]
    off = ~np.eye(len(points), dtype=bool)
    return matrix[off] / exact[off] - 1, {
        "transfer_ms": transfer_ms,
        "approach_ms": approach_ms,
        "matrix_s": matrix_s,
    }


def summary(errors: np.ndarray) -> dict:
    magnitude = np.abs(errors)
    return {
        "entries": len(errors),
        "mean_pct": 100 * float(errors.mean()),
        "mean_abs_pct": 100 * float(magnitude.mean()),
        "p95_abs_pct": 100 * float(np.percentile(magnitude, 95)),
        "max_abs_pct": 100 * float(magnitude.max()),
        "within_2pct": float(np.mean(magnitude <= 0.02)),
    }


def accuracy() -> tuple[dict, dict, dict]:
    sc = scenario_mod.load("field-yuhong1")
    random_heads = random_workspace_points(sc.robot, 20, np.random.default_rng(0))
    marginal = dataclasses.replace(
        sc, drive=dataclasses.replace(sc.drive, motor_peak_torque=0.35, motor_rated_torque=0.1)
    )
    cases = {
        "20 random workspace heads": (random_heads, sc),
        "the same, a drive that barely holds the arm (0.08x)": (random_heads, marginal),
    }
    for name in FIELD_SCENARIOS:
        field_sc = scenario_mod.load(name)
        field_ = make_field(field_sc)
        stop = make_stops(field_sc, field_)[0]
        cases[f"{name}, stop 0"] = (stop_problem(field_sc, field_, stop, "time").instance.points, field_sc)
    out, errors_by_case, cost = {}, {}, {}
    for label, (heads, case_sc) in cases.items():
        errors, cost[label] = entry_errors(heads, case_sc)
        out[label] = summary(errors) | {"heads": len(heads)}
        errors_by_case[label] = errors
        print(f"accuracy {label}: worst {out[label]['max_abs_pct']:.2f} %", flush=True)
    return out, errors_by_case, cost


def plot(times: list[dict], errors: dict, png: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4.0))
    bins = np.linspace(-2.5, 2.5, 51)
    for label, values in errors.items():
        left.hist(100 * values, bins=bins, histtype="step", linewidth=1.4, label=label)
    left.axvline(-2, color="0.5", linestyle=":")
    left.axvline(2, color="0.5", linestyle=":")
    left.set_xlabel("time matrix entry against the full timing (%)")
    left.set_ylabel("entries")
    left.set_title("Batched TOPP-RA against toppra per path (drive timing)", fontsize=9)
    left.legend(fontsize=7)
    n = [row["n"] for row in times]
    right.plot(n, [row["drive_s"] for row in times], "o-", label="drive timing (batched TOPP-RA)")
    right.plot(n, [row["cartesian_s"] for row in times], "s--", label="Cartesian (closed form)")
    right.axhline(1.0, color="0.5", linestyle=":")
    right.set_yscale("log")
    right.set_xlabel("heads")
    right.set_ylabel("time matrix wall time, one thread (s)")
    right.legend(fontsize=8)
    for ax in (left, right):
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(png, dpi=110)
    plt.close(fig)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "bench_timing.json"))
    args = parser.parse_args()
    times = matrix_time(args.repeats)
    errors, by_case, cost = accuracy()
    print("\n1. Time matrix wall time, one thread (median of", args.repeats, "after a warm-up)")
    print("| heads | unordered pairs | drive timing | Cartesian |")
    print("|---|---|---|---|")
    for row in times:
        print(f"| {row['n']} | {row['pairs']} | {row['drive_s']:.3f} s | {1e3 * row['cartesian_s']:.2f} ms |")
    print("\n2. Time matrix entries against the full timing (transfer + pick cycle, control grid)")
    print("| heads | entries | mean | mean abs | 95th pct abs | worst | within 2 % |")
    print("|---|---|---|---|---|---|---|")
    for label, row in errors.items():
        print(
            f"| {label} | {row['entries']} | {row['mean_pct']:+.2f} % | {row['mean_abs_pct']:.2f} % | "
            f"{row['p95_abs_pct']:.2f} % | {row['max_abs_pct']:.2f} % | {100 * row['within_2pct']:.1f} % |"
        )
    print("\n3. The full timing per path (toppra, filter and checks)")
    print("| heads | per transfer | per approach | the batched matrix, once |")
    print("|---|---|---|---|")
    for label, row in cost.items():
        print(
            f"| {label} | {row['transfer_ms']:.1f} ms | {row['approach_ms']:.1f} ms | "
            f"{row['matrix_s']:.3f} s |"
        )
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    payload = {"machine": describe(), "matrix_time": times, "accuracy": errors, "full_timing_cost": cost}
    out.write_text(json.dumps(payload, indent=2) + "\n")
    plot(times, by_case, out.with_suffix(".png"))
    print(f"\nwrote {out} and {out.with_suffix('.png')}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
