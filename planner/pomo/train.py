"""POMO training of the attention model (Kwon et al. 2020) with rl4co's policy and loss.

Each step draws a fresh batch of unit-cube instances from the run's own seeded generator,
decodes every instance from each of its nodes as the first (multi-start sampling, rl4co's
``multistart_sampling``), and takes one Adam step on REINFORCE with POMO's shared baseline: each
rollout's advantage is its reward less the mean reward of the instance's rollouts (rl4co's
``POMO.calculate_loss`` with its ``SharedBaseline``). No critic. The settings are POMO's for the
TSP: batch 64, Adam at 1e-4 with weight decay 1e-6, no gradient clipping.

The loop is this module's, not Lightning's: on the CPU a resumed run continues bit for bit (the
instance generator, torch's sampling state, the optimiser and the step are all in ``latest.pt``),
which a Lightning resume mid-epoch does not promise; on a GPU some of torch's kernels are not
deterministic, so a resumed run continues the same way but not to the bit, and it must resume on
the kind of device it started on (the sampling state is that device's). Validation decodes the
pointer network's fixed validation set (planner.learned.training.validation_set, n = 40) by
multi-start greedy decoding, so the two models' validation gaps are against the same LKH tours;
a field run validates on held-out field stops (sim.stop_pool).

The run's parts are modules of their own: its settings (planner.pomo.config), its state and
step (planner.pomo.state), its files (planner.pomo.checkpoint) and a warm start
(planner.pomo.warm_start); this module is the loop.
"""

from __future__ import annotations

import csv
import math
import time
from dataclasses import asdict
from pathlib import Path

import torch

from safpick.planner.learned.training import (
    plot_log,
    truncate_log,
    validation_set,
)
from safpick.planner.pomo.checkpoint import LOG_COLUMNS, resume_state, save
from safpick.planner.pomo.config import PomoTrainConfig, cost_label
from safpick.planner.pomo.state import PomoState, ValidationStops, new_state, train_step
from safpick.planner.pomo.stops import TrainingStops
from safpick.planner.pomo.warm_start import earlier_log, start_row, warm_start


def train(
    config: PomoTrainConfig,
    out: Path,
    resume: bool = False,
    reference_length: float | None = None,
    progress: bool = True,
    threads: int | None = None,
    device: str = "cpu",
    stops: TrainingStops | None = None,
    validation: ValidationStops | None = None,
    init: Path | str | None = None,
) -> PomoState:
    """Train to ``config.steps`` steps, checkpointing into ``out`` (``latest.pt``, ``best.pt`` on the
    best validation length, ``log.csv``, ``curves.png``); returns the final state. A field run
    takes its training ``stops`` and held-out ``validation`` stops from the caller (sim.stop_pool);
    a uniform one validates on the pointer networks' validation set. ``init`` warm-starts a fresh
    run from those weights (:func:`warm_start`); a resumed run has no use for it."""
    if threads:
        torch.set_num_threads(threads)
    out = Path(out)
    latest = out / "latest.pt"
    fresh = not (resume and latest.exists())
    state = new_state(config, device, stops) if fresh else resume_state(latest, device, stops)
    if init is not None and not fresh:
        raise ValueError(f"--init: {latest} exists, so the run resumes; a warm start begins a new --out")
    earlier: list[list[str]] = []
    if init is not None:
        theirs = warm_start(state, init)
        earlier = earlier_log(init, theirs, config, state.step)
    if resume and state.config.steps != config.steps:
        state.config = PomoTrainConfig(**{**asdict(state.config), "steps": config.steps})
    if validation is None:
        points = validation_set(state.config.validation_size, state.config.n)
        validation = ValidationStops({state.config.n: points}, None)
    if init is not None:
        earlier = start_row(state, validation, reference_length, earlier)
    from tqdm import tqdm

    out.mkdir(parents=True, exist_ok=True)
    log_path = out / "log.csv"
    new_log = not log_path.exists() or not resume
    if not new_log:
        truncate_log(log_path, state.step)
    bar = tqdm(total=state.config.steps, initial=state.step, disable=not progress, unit="step")
    with open(log_path, "w" if new_log else "a", newline="") as handle:
        writer = csv.writer(handle)
        if new_log:
            writer.writerow(LOG_COLUMNS)
            writer.writerows(earlier)
            if init is not None:
                save(state, out / "best.pt")
        while state.step < state.config.steps:
            tic = time.perf_counter()
            metrics = train_step(state)
            row = {"step": state.step, **metrics, "seconds_per_step": time.perf_counter() - tic}
            if state.step % state.config.validate_every == 0 or state.step == state.config.steps:
                length = validation.mean_cost(state.policy)
                row["validation_length"] = length
                row["validation_gap"] = length / reference_length - 1 if reference_length else math.nan
                if length < state.best_validation:
                    state.best_validation = length
                    save(state, out / "best.pt")
            state.history.append(row)
            writer.writerow([row.get(key, "") for key in LOG_COLUMNS])
            handle.flush()
            bar.update(1)
            gap = state.best_validation / reference_length - 1 if reference_length else math.nan
            bar.set_postfix(reward=f"{metrics['reward']:.3f}", val_gap=f"{100 * gap:.2f}%", refresh=False)
            if state.step % state.config.checkpoint_every == 0 or state.step == state.config.steps:
                save(state, latest)
                plot_log(
                    log_path,
                    out / "curves.png",
                    validation="multi-start greedy",
                    cost=cost_label(state.config),
                )
    bar.close()
    return state
