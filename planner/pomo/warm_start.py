"""A new run from trained weights (``safpick train --init``): the checks made before any work,
the weights and their step, the earlier log and the first validation row."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import torch

from safpick.planner.learned.training import rows_up_to
from safpick.planner.learned.weights import WeightsIdentity
from safpick.planner.pomo.checkpoint import LOG_COLUMNS, config_of, load_checkpoint, load_weights
from safpick.planner.pomo.config import PomoTrainConfig
from safpick.planner.pomo.state import PomoState, ValidationStops

_TASK = ("distribution", "objective", "n", "pool_fields", "validation_size")
"""What a run's log figures depend on: a warm start carries the earlier log over only if these match."""


def check_warm_start(weights: Path | str, config: PomoTrainConfig) -> tuple[dict, PomoTrainConfig]:
    """The checkpoint at ``weights`` and its training configuration if a run of ``config`` can start
    from it (the same architecture, steps left to train), else a one-line ValueError naming the file;
    cheap, so the CLI asks it before any work."""
    weights = Path(weights)
    payload = load_checkpoint(weights)
    theirs = config_of(payload, weights)
    if theirs.policy_config() != config.policy_config():
        raise ValueError(
            f"{weights}: its model ({theirs.policy_config()}) is not this run's ({config.policy_config()})"
        )
    step = payload["step"]  # load_checkpoint has checked it is a count
    if step >= config.steps:
        raise ValueError(
            f"{weights}: already trained {step} steps, and --steps is the total to train to: give more "
            f"than {step} (now {config.steps})"
        )
    return payload, theirs


def warm_start(state: PomoState, weights: Path | str) -> PomoTrainConfig:
    """Start a fresh run from ``weights`` (an exported or full checkpoint of the same architecture):
    the policy takes their weights and the step count goes on from theirs; the optimiser starts
    anew, and the instance generator and the rollouts' sampling are reseeded from the run's seed
    and that step, so the batches are not the first run's again. The distribution and objective
    may differ from the weights' own (a cube model fine-tuned on field stops, say). Returns the
    weights' own training configuration."""
    weights = Path(weights)
    payload, theirs = check_warm_start(weights, state.config)
    step = payload["step"]
    load_weights(state.policy, payload, weights)
    seed = int(np.random.SeedSequence([state.config.seed, step]).generate_state(1, np.uint64)[0] >> 1)
    state.generator.manual_seed(seed)
    if state.device.type == "cuda":
        torch.cuda.manual_seed(seed)
    else:
        torch.manual_seed(seed)
    state.step = step
    state.init = {
        "weights": weights.name,
        "folder": weights.parent.name,
        "sha256": WeightsIdentity.of_file(weights).sha256,
        "step": step,
        "init": payload.get("init"),  # where those weights started, if they were warm-started too
    }
    return theirs


def earlier_log(
    weights: Path | str, theirs: PomoTrainConfig, config: PomoTrainConfig, step: int
) -> list[list[str]]:
    """The log rows a warm start carries over: those of the run the weights came from, if it was the
    same task (the figures would not compare otherwise)."""
    if not all(getattr(theirs, k) == getattr(config, k) for k in _TASK):
        return []
    return _log_rows(Path(weights), step)


def _log_rows(weights: Path, step: int) -> list[list[str]]:
    """The rows up to ``step`` of the log beside ``weights`` (the run they came from), if any and
    readable, so a warm-started run's curves show the whole training."""
    try:
        with open(weights.parent / "log.csv", newline="") as handle:
            rows = list(csv.reader(handle))
    except (OSError, UnicodeDecodeError, csv.Error):
        return []
    if not rows or rows[0] != LOG_COLUMNS:
        return []
    try:
        return rows_up_to(rows, step)
    except ValueError:  # a damaged log: the new run's curves start at the warm start
        return []


def start_row(state: PomoState, validation: ValidationStops, reference: float | None, earlier: list) -> list:
    """A warm start's weights scored on this run's validation before its first step: the baseline a
    fine-tuning is judged against, and the best so far (``best.pt``). Replaces the carried log's row
    for that step if it has one (the same weights, the same set: the same figure)."""
    length = validation.mean_cost(state.policy)
    state.best_validation = length
    gap = length / reference - 1 if reference else math.nan
    row = {"step": state.step, "validation_length": length, "validation_gap": gap}
    if earlier and int(earlier[-1][0]) == state.step:
        row = {**dict(zip(LOG_COLUMNS, earlier[-1], strict=True)), **row}
        earlier = earlier[:-1]
    return [*earlier, [row.get(key, "") for key in LOG_COLUMNS]]
