"""Drives and drive timing: throughput against the Cartesian limits, what an order can change,
time-aware against length-optimal sequencing, and the size of the drives.

    python benchmarks/bench_drives.py [--n-seeds 10] [--size-seeds 5] [--workers 2]

On both shipped field scenarios, 3 m rows, LKH, run as sweeps:

1. Timing: the first stage (ideal servos, Cartesian TCP limits), gearmotors
   under the same Cartesian limits, and gearmotors with the drive timing (the
   default): picking time per head, heads per hour, executed against
   predicted time, peak and RMS shoulder torque against the drive's rated
   torque, time at the drive's limit. ``--n-seeds`` fields each.
2. What an order can change, per stop of those fields (row 0), from the
   motion model: the share of a stop's time that is transfers, and the share
   above the floor no order can go below (every head's pick cycle plus
   N + 1 times the shortest transfer), for LKH's time-optimal order.
3. Time-aware against length-optimal sequencing under the drive timing: LKH
   on the time matrix against LKH on length, paired over the same fields
   (t-test and Wilcoxon), per scenario.
4. Drive sizes: the motor's torque (peak and rated) scaled by 0.1 to 2,
   both objectives, ``--size-seeds`` fields: throughput, time at the limit,
   and what time-aware sequencing gains.

Prints the tables and writes ``benchmarks/results/bench_drives.json`` and
``bench_drives.png``.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from benchmarks.machine import describe  # noqa: E402
from safpick import planner as planner_pkg  # noqa: E402
from safpick.planner.types import cycle_cost  # noqa: E402
from safpick.sim import scenario as scenario_mod  # noqa: E402
from safpick.sim import summary, sweep  # noqa: E402
from safpick.sim.cell import make_field, make_stops  # noqa: E402
from safpick.sim.drives import ShoulderDrive  # noqa: E402
from safpick.sim.instance import stop_problem  # noqa: E402
from safpick.sim.motion import pick_cycle_times, time_cost_matrix  # noqa: E402
from safpick.sim.results import RunRecord  # noqa: E402
from safpick.sim.shipped import SCENARIO_DIR  # noqa: E402

FIELD_SCENARIOS = ("field-yuhong1", "field-yunhong5")
SETTINGS = {
    "first stage": ('model = "ideal"', 'timing = "cartesian"'),
    "gearmotor, Cartesian": ('model = "gearmotor"', 'timing = "cartesian"'),
    "gearmotor, drive timing": ('model = "gearmotor"', 'timing = "drive"'),
}
SIZES = {"robot's joint limits": (0.1, 0.25, 1.0), "fast arm": (0.1, 0.25, 0.5, 1.0, 2.0)}
"""Motor torque factors per arm: at the robot's joint limits the torque binds only below about 0.25x
(a 1-seed run gave 0.5x and 2x the very same times as 1x), so those two are left out there."""
RATED, PEAK = ShoulderDrive().motor_rated_torque, ShoulderDrive().motor_peak_torque  # the default motor's


ARMS = {
    "robot's joint limits": "",
    "fast arm": (
        "[robot]\nmax_joint_velocity = 15.0\nmax_joint_acceleration = 300.0\nmax_joint_jerk = 30000.0\n"
    ),
}
"""Part 4's two arms: the robot's default joint limits (5 rad/s, 50 rad/s^2), and an arm allowed
what the drives can do (15 rad/s, about the motor's rated 3000 rpm through i = 20; 300 rad/s^2):
there the torque, and so the drive's size, is what binds."""


def variant(folder: Path, scenario: str, label: str, drive: str, timing: str, robot: str = "") -> str:
    """A shipped field scenario with its drive and timing set, as a file the sweep reads."""
    text = (SCENARIO_DIR / f"{scenario}.toml").read_text()
    slug = "".join(c for c in label.replace(" ", "-") if c.isalnum() or c in "-.")
    path = folder / f"{scenario}--{slug}.toml"
    path.write_text(f"{text}\n{robot}\n[robot.drive]\n{drive}\n\n[motion]\n{timing}\n")
    return str(path)


def run(specs: list[sweep.RunSpec], out: Path, workers: int, label: str) -> list[RunRecord]:
    done = [0]

    def progress(spec, record, resumed):
        done[0] += 1
        print(f"{label}: {done[0]}/{len(specs)} runs", flush=True)

    return sweep.run_sweep(specs, out, workers=workers, on_done=progress)


def per_stop(records: list[RunRecord], rated: float) -> dict:
    stops = [s for r in records for s in r.stops]
    picked = sum(s.picked for s in stops)
    picking = sum(s.picking_time_s for s in stops)
    errors = np.array([s.picking_time_s / s.predicted_time_s - 1 for s in stops if s.predicted_time_s > 0])
    return {
        "runs": len(records),
        "stops": len(stops),
        "picked": picked,
        "picking_time_per_head_s": picking / max(picked, 1),
        "heads_per_hour": float(np.mean([r.totals.heads_per_hour for r in records])),
        "executed_time_s": float(np.mean([r.totals.executed_time_s for r in records])),
        "prediction_error_mean_pct": 100 * float(errors.mean()),
        "prediction_error_max_abs_pct": 100 * float(np.abs(errors).max()),
        "peak_torque_n_m": max(s.peak_shoulder_torque_n_m for s in stops),
        "rms_torque_max_n_m": max(s.rms_shoulder_torque_n_m for s in stops),
        "rated_torque_n_m": rated,
        "saturated_time_s": sum(s.saturated_time_s for s in stops),
        "max_tracking_error_mm": max(s.max_tracking_error_mm for s in stops),
        "energy_per_head_j": sum(s.energy_j for s in stops) / max(picked, 1),
    }


def order_share(scenario_path: str, seeds: range) -> dict:
    """From the motion model, per stop of row 0: transfers' share of the stop's time, and the share
    above the floor no order goes below, for LKH's time-optimal order."""
    transfer_share, above_floor = [], []
    lkh = planner_pkg.get("lkh")
    for seed in seeds:
        sc = scenario_mod.load(scenario_path).with_seed(seed)
        field_ = make_field(sc)
        for stop in make_stops(sc, field_):
            if len(stop.reachable) < 2:
                continue
            problem = stop_problem(sc, field_, stop, "time")
            points = problem.instance.points
            arm = sc.arm_timing
            transfers = time_cost_matrix(points, sc.robot.home_tcp, sc.motion, sc.sim.control_dt, False, arm)
            cycles = pick_cycle_times(points, sc.motion, sc.sim.control_dt, arm)
            order = lkh.solve(problem.instance, seed=seed).tour.order
            total = cycle_cost(transfers, np.concatenate([[0], order + 1])) + cycles.sum()
            shortest = transfers[~np.eye(len(transfers), dtype=bool)].min()
            floor = cycles.sum() + (len(points) + 1) * shortest
            transfer_share.append(1 - cycles.sum() / total)
            above_floor.append(1 - floor / total)
    return {
        "stops": len(transfer_share),
        "transfer_share_pct": 100 * float(np.mean(transfer_share)),
        "order_dependent_share_pct": 100 * float(np.mean(above_floor)),
    }


def time_aware(records: list[RunRecord]) -> dict:
    out = {}
    for aware in summary.summarise(records).time_aware:
        change = aware.change
        out[Path(aware.scenario).stem.split("--")[0]] = {
            "seeds": change.n,
            "change_s": change.mean,
            "change_ci_s": change.half_width,
            "reduction_pct": aware.reduction_pct,
            "t_p": change.t_p,
            "wilcoxon_p": change.wilcoxon_p,
        }
    return out


def plot(timing: dict, sizes: dict, png: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4.2))
    labels = list(next(iter(timing.values())))
    width = 0.8 / len(timing)
    for k, (scenario, rows) in enumerate(timing.items()):
        values = [rows[label]["picking_time_per_head_s"] for label in labels]
        left.bar(np.arange(len(labels)) + (k - 0.5) * width, values, width, label=scenario)
    left.set_xticks(range(len(labels)), labels, fontsize=8)
    left.set_ylabel("executed picking time per head (s)")
    left.set_title("Timing and drives (LKH on length, 3 m rows)", fontsize=9)
    left.legend(fontsize=8)
    for arm, by_scenario in sizes.items():
        factors = sorted(float(f) for f in next(iter(by_scenario.values())))
        for objective, style in (("length", "o-"), ("time", "s--")):
            mean = [
                np.mean([rows[str(f)][objective]["heads_per_hour"] for rows in by_scenario.values()])
                for f in factors
            ]
            right.plot(factors, mean, style, label=f"{arm}, LKH on {objective}")
    right.set_xscale("log")
    right.set_xlabel("motor torque, x the SGM7J-04A's")
    right.set_ylabel("heads per hour (mean of both field scenarios)")
    right.set_title("Drive size under the drive timing", fontsize=9)
    right.legend(fontsize=7)
    for ax in (left, right):
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(png, dpi=110)
    plt.close(fig)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n-seeds", type=int, default=10, help="fields (seeds) per scenario, parts 1-3")
    parser.add_argument("--size-seeds", type=int, default=5, help="fields per scenario and drive size")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "bench_drives.json"))
    parser.add_argument(
        "--work", help="folder for the sweeps' run files (kept, so a rerun resumes); default a temporary one"
    )
    args = parser.parse_args()
    lkh = [sweep.PlannerSpec("lkh")]
    seeds, size_seeds = range(args.n_seeds), range(args.size_seeds)
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(args.work or tmp)
        folder.mkdir(parents=True, exist_ok=True)
        files = {
            (scenario, label): variant(folder, scenario, label, *lines)
            for scenario in FIELD_SCENARIOS
            for label, lines in SETTINGS.items()
        }
        specs = [
            spec
            for (scenario, label), path in files.items()
            for spec in sweep.expand(
                [path],
                lkh,
                ["euclidean", "time"] if label == "gearmotor, drive timing" else ["euclidean"],
                seeds,
            )
        ]
        records = run(specs, folder / "timing", args.workers, "timing sweep")
        by_file = {path: [r for r in records if r.key.scenario == path] for path in files.values()}
        timing = {
            scenario: {
                label: per_stop(
                    [r for r in by_file[files[scenario, label]] if r.key.objective == "euclidean"],
                    ShoulderDrive().rated_torque,
                )
                for label in SETTINGS
            }
            for scenario in FIELD_SCENARIOS
        }
        aware = time_aware([r for r in records if r.key.scenario.endswith("drive-timing.toml")])
        shares = {
            scenario: {
                label: order_share(files[scenario, label], seeds)
                for label in ("gearmotor, Cartesian", "gearmotor, drive timing")
            }
            for scenario in FIELD_SCENARIOS
        }
        size_files = {
            (scenario, arm, factor): variant(
                folder,
                scenario,
                f"{arm} size {factor:g}",
                f'model = "gearmotor"\nmotor_peak_torque = {PEAK * factor:.6g}\n'
                f"motor_rated_torque = {RATED * factor:.6g}",
                'timing = "drive"',
                ARMS[arm],
            )
            for scenario in FIELD_SCENARIOS
            for arm in ARMS
            for factor in SIZES[arm]
            if (arm, factor) != ("robot's joint limits", 1.0)
        }
        size_specs = [
            s
            for path in size_files.values()
            for s in sweep.expand([path], lkh, ["euclidean", "time"], size_seeds)
        ]
        size_records = run(size_specs, folder / "sizes", args.workers, "drive-size sweep")
        sizes: dict = {}
        for arm in ARMS:
            for scenario in FIELD_SCENARIOS:
                rows = sizes.setdefault(arm, {}).setdefault(scenario, {})
                for factor in SIZES[arm]:
                    if (arm, factor) == ("robot's joint limits", 1.0):
                        group = [
                            r
                            for r in by_file[files[scenario, "gearmotor, drive timing"]]
                            if r.key.seed in size_seeds
                        ]
                    else:
                        group = [
                            r for r in size_records if r.key.scenario == size_files[scenario, arm, factor]
                        ]
                    rated = ShoulderDrive().rated_torque * factor
                    rows[str(factor)] = {
                        "length": per_stop([r for r in group if r.key.objective == "euclidean"], rated),
                        "time": per_stop([r for r in group if r.key.objective == "time"], rated),
                        "time_aware": next(iter(time_aware(group).values()), {}),
                    }
    report(args, timing, shares, aware, sizes)
    return 0


def report(args: argparse.Namespace, timing: dict, shares: dict, aware: dict, sizes: dict) -> None:
    print(f"\n1. Timing and drives (LKH on length, 3 m rows, {args.n_seeds} fields each)")
    print(
        "| scenario | setting | per head | heads/h | executed vs predicted (mean, max) | peak torque | "
        "worst stop RMS / rated | at the limit | max tracking error |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for scenario, rows in timing.items():
        for label, row in rows.items():
            print(
                f"| {scenario} | {label} | {row['picking_time_per_head_s']:.3f} s | "
                f"{row['heads_per_hour']:.0f} | {row['prediction_error_mean_pct']:+.3f} %, "
                f"{row['prediction_error_max_abs_pct']:.3f} % | {row['peak_torque_n_m']:.1f} N m | "
                f"{row['rms_torque_max_n_m']:.1f} / {row['rated_torque_n_m']:.1f} N m | "
                f"{row['saturated_time_s']:.2f} s | {row['max_tracking_error_mm']:.2f} mm |"
            )
    print("\n2. What an order can change (motion model, LKH on time, every stop of row 0)")
    print("| scenario | timing | stops | transfers' share | above the floor no order goes below |")
    print("|---|---|---|---|---|")
    for scenario, rows in shares.items():
        for label, row in rows.items():
            print(
                f"| {scenario} | {label} | {row['stops']} | {row['transfer_share_pct']:.1f} % | "
                f"{row['order_dependent_share_pct']:.1f} % |"
            )
    print(f"\n3. Time-aware against length-optimal sequencing, drive timing (LKH, {args.n_seeds} fields)")
    print("| scenario | change | t-test p | Wilcoxon p |")
    print("|---|---|---|---|")
    for scenario, row in aware.items():
        print(
            f"| {scenario} | {row['change_s']:+.2f} ± {row['change_ci_s']:.2f} s "
            f"({-row['reduction_pct']:+.2f} %) | {row['t_p']:.2g} | {row['wilcoxon_p']:.2g} |"
        )
    print(f"\n4. Drive size (motor torque scaled; drive timing, LKH, {args.size_seeds} fields)")
    print(
        "| arm | scenario | torque | peak at shoulder | per head, length | heads/h, length | at the limit | "
        "worst stop RMS / rated | time-aware change |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for arm, scenario, factor, row in (
        (arm, scenario, factor, row)
        for arm, by_scenario in sizes.items()
        for scenario, rows in by_scenario.items()
        for factor, row in rows.items()
    ):
        length, ta = row["length"], row["time_aware"]
        change = (
            f"{ta['change_s']:+.2f} s ({-ta['reduction_pct']:+.2f} %, p = {ta['wilcoxon_p']:.2g})"
            if ta
            else "-"
        )
        peak = ShoulderDrive().peak_torque * float(factor)
        print(
            f"| {arm} | {scenario} | x{float(factor):g} | {peak:.1f} N m | "
            f"{length['picking_time_per_head_s']:.3f} s | {length['heads_per_hour']:.0f} | "
            f"{length['saturated_time_s']:.2f} s | {length['rms_torque_max_n_m']:.1f} / "
            f"{length['rated_torque_n_m']:.1f} N m | {change} |"
        )
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    payload = {
        "machine": describe(),
        "n_seeds": args.n_seeds,
        "size_seeds": args.size_seeds,
        "timing": timing,
        "order_share": shares,
        "time_aware": aware,
        "drive_sizes": sizes,
    }
    out.write_text(json.dumps(payload, indent=2) + "\n")
    plot(timing, sizes, out.with_suffix(".png"))
    print(f"\nwrote {out} and {out.with_suffix('.png')}")


if __name__ == "__main__":
    raise SystemExit(main())
