"""Speed: a stop's real-time factor against its own step-rate ceiling, and the CLI's start-up.

    python benchmarks/bench_speed.py [--repeats 3] [--startup-repeats 5]

1. Real-time factor of a whole ``run_stop`` (field, cell, planning with LKH,
   timing every move, physics) on stop 0 of ``field-yuhong1`` (41 heads), warm:
   the median of ``--repeats`` runs after one untimed run in the same process.
   Three settings: the rigid crop with the ground truth (the first stage), the
   compliant crop with the ground truth, and the default (compliant crop and the
   stereo camera).
2. The run's own stepping: the time inside its rollout calls (one more run, captured).
   The ceiling: every control step that run sent to MuJoCo, captured as the
   executor rolled it out, replayed in one ``mujoco.rollout`` call from the run's
   first state, with the sensors (as the run reads them) and without. Achieved /
   ceiling is the share of the physics' own rate the run keeps; what is lost is
   Python between rollouts (planning, TOPP-RA, bookkeeping, the camera's looks).
   The replay plays the controls open-loop on the model as the run left it (every
   picked head greyed out from the start), so a compliant run's contacts differ
   from the run's own: its ceiling is the same amount of stepping through a
   similar canopy, not the identical trajectory.
3. Start-up: wall time of ``safpick --help``, ``safpick planners`` and ``safpick
   plan paper-25 --planner lkh`` in fresh processes (median of ``--startup-repeats``).

Prints the tables and writes ``benchmarks/results/bench_speed.json``.
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import json
import statistics
import subprocess
import sys
import time
from pathlib import Path

import mujoco
import numpy as np
from mujoco import rollout

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from benchmarks.machine import describe  # noqa: E402
from safpick.sim import execute  # noqa: E402
from safpick.sim import scenario as scenario_mod  # noqa: E402
from safpick.sim.camera import PerceptionConfig  # noqa: E402
from safpick.sim.crop import CropConfig  # noqa: E402
from safpick.sim.trial import run_stop  # noqa: E402

STOP = 0
SETTINGS = {
    "rigid, ground truth": ("rigid", "ground_truth"),
    "compliant, ground truth": ("compliant", "ground_truth"),
    "compliant, stereo camera": ("compliant", "stereo"),
}


class _Capture:
    """Stands in for the executor's ``execute.RolloutRunner``: rolls out as it would, keeps the calls
    and times the stepping inside them."""

    def __init__(self) -> None:
        self.calls: list[tuple[mujoco.MjModel, np.ndarray, np.ndarray]] = []
        self.stepping_s = 0.0
        capture = self

        class Runner(execute.RolloutRunner):
            def __call__(self, model, data, state, control):
                capture.calls.append((model, np.array(state, copy=True), np.array(control, copy=True)))
                start = time.perf_counter()
                out = super().__call__(model, data, state, control)
                capture.stepping_s += time.perf_counter() - start
                return out

        self.runner = Runner


def _scenario(crop: str, perception: str) -> scenario_mod.Scenario:
    sc = scenario_mod.load("field-yuhong1")
    return dataclasses.replace(sc, crop=CropConfig(kind=crop), perception=PerceptionConfig(kind=perception))


def real_time(label: str, repeats: int) -> dict:
    sc = _scenario(*SETTINGS[label])
    run_stop(sc, STOP, "lkh", seed=0)  # warm: imports, caches
    walls, run = [], None
    for _ in range(repeats):
        start = time.perf_counter()
        run = run_stop(sc, STOP, "lkh", seed=0)
        walls.append(time.perf_counter() - start)
    capture = _Capture()
    execute.RolloutRunner, saved = capture.runner, execute.RolloutRunner
    try:
        run_stop(sc, STOP, "lkh", seed=0)
    finally:
        execute.RolloutRunner = saved
    wall = statistics.median(walls)
    simulated = run.execution.executed_time_s
    return {
        "setting": label,
        "executed_time_s": simulated,
        "wall_s": wall,
        "rtf": simulated / wall,
        # The run's own stepping (the time inside its rollout calls, in the captured run): what the
        # run spends in MuJoCo, so wall minus it is what it spends in Python.
        "run_stepping_s": capture.stepping_s,
        "run_stepping_rtf": simulated / capture.stepping_s,
        **ceiling(capture),
    }


def ceiling(capture: _Capture) -> dict:
    """Every captured control step in one rollout, with and without sensors (median of 3). The one
    call carries the solver's warm start through, where the run's calls each start it afresh."""
    model, state, _ = capture.calls[0]
    controls = np.concatenate([c for _, _, c in capture.calls])
    steps = len(controls)
    out = {"control_steps": steps, "rollout_calls": len(capture.calls)}
    for label, with_sensors in (("ceiling", True), ("ceiling_no_sensors", False)):
        m = model if with_sensors else _without_sensors(model)
        data = mujoco.MjData(m)
        # Outputs allocated and touched before the clock starts (hundreds of MB: first-touch page
        # faults are not stepping), reused by every repeat.
        states = np.zeros((1, steps, len(state)))
        sensors = np.zeros((1, steps, m.nsensordata))
        times = []
        for _ in range(3):
            start = time.perf_counter()
            rollout.rollout(m, data, state, controls[None], state=states, sensordata=sensors)
            times.append(time.perf_counter() - start)
            if data.warning.number.any():  # a replay that diverged would time a reset model
                raise RuntimeError(f"{label}: the replay raised MuJoCo warnings {data.warning.number}")
        rate = steps / statistics.median(times)
        out[f"{label}_steps_per_s"] = rate
        out[f"{label}_rtf"] = rate * model.opt.timestep
    return out


def _without_sensors(model: mujoco.MjModel) -> mujoco.MjModel:
    """The same model with every sensor disabled (MuJoCo skips sensor stages when flagged)."""
    m = copy.copy(model)
    m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_SENSOR
    return m


def startup(repeats: int) -> list[dict]:
    safpick = str(Path(sys.executable).with_name("safpick"))
    rows = []
    for args in (["--help"], ["planners"], ["plan", "paper-25", "--planner", "lkh"]):
        times = []
        for _ in range(repeats):
            start = time.perf_counter()
            subprocess.run([safpick, *args], check=True, capture_output=True)
            times.append(time.perf_counter() - start)
        rows.append(
            {
                "command": "safpick " + " ".join(args),
                "median_s": statistics.median(times),
                "min_s": min(times),
            }
        )
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--startup-repeats", type=int, default=5)
    args = parser.parse_args()
    runs = []
    for label in SETTINGS:
        print(f"{label} ...", flush=True)
        runs.append(real_time(label, args.repeats))
    print(
        "\n| setting | executed | wall | real-time factor | control steps (rollouts) | the run's stepping | "
        "ceiling | achieved / ceiling | ceiling without sensors |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for r in runs:
        print(
            f"| {r['setting']} | {r['executed_time_s']:.1f} s | {r['wall_s']:.2f} s | {r['rtf']:.1f}x | "
            f"{r['control_steps']} ({r['rollout_calls']}) | {r['run_stepping_s']:.2f} s "
            f"({r['run_stepping_rtf']:.1f}x) | {r['ceiling_rtf']:.1f}x "
            f"({r['ceiling_steps_per_s'] / 1000:.1f} k steps/s) | {r['rtf'] / r['ceiling_rtf']:.2f} | "
            f"{r['ceiling_no_sensors_rtf']:.1f}x |"
        )
    starts = startup(args.startup_repeats)
    print("\n| command | median wall | fastest |")
    print("|---|---|---|")
    for s in starts:
        print(f"| `{s['command']}` | {s['median_s']:.2f} s | {s['min_s']:.2f} s |")
    out = ROOT / "benchmarks" / "results" / "bench_speed.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    payload = {"machine": describe(mujoco=mujoco.__version__), "stop": STOP, "runs": runs, "startup": starts}
    out.write_text(json.dumps(payload, indent=2) + "\n")
    print(f"\nwrote {out}")


if __name__ == "__main__":
    main()
