"""A POMO run on disk: checkpoints (full, or weights only) and the log's columns; reading,
resuming and exporting them.

Checkpoints load with ``torch.load(weights_only=True)`` and carry their own format tag
(:data:`FORMAT`): a pointer-network checkpoint is refused here, and this one there.
"""

from __future__ import annotations

import csv
from dataclasses import asdict
from pathlib import Path
from typing import NamedTuple

import torch

from safpick.planner.learned.training import (
    check_entries,
    plot_log,
    read_payload,
    resolve_device,
    rows_up_to,
    save_payload,
    write_rows,
)
from safpick.planner.pomo.config import PomoTrainConfig, cost_label
from safpick.planner.pomo.model import make_policy
from safpick.planner.pomo.state import PomoState, new_state
from safpick.planner.pomo.stops import TrainingStops

FORMAT = "safpick-pomo/1"

LOG_COLUMNS = ["step", "reward", "best_of_starts", "validation_length", "validation_gap", "seconds_per_step"]
"""The columns of a run's ``log.csv``."""


INFERENCE_KEYS = ("train_config", "policy", "step")
"""What every checkpoint, full or exported, holds: the entries inference reads."""


def checkpoint_payload(state: PomoState, weights_only: bool = False) -> dict:
    payload = {
        "format": FORMAT,
        "device": state.device.type,
        "train_config": asdict(state.config),
        "policy": state.policy.state_dict(),
        "step": state.step,
        "best_validation": state.best_validation,
        "init": state.init,
        "pool": state.stops.key if state.stops is not None else None,
    }
    if not weights_only:
        payload |= {
            "optimizer": state.optimizer.state_dict(),
            "generator": state.generator.get_state(),
            "torch_rng": _sampling_state(state.device),
            "history": state.history,
        }
    return payload


def _sampling_state(device: torch.device) -> torch.Tensor:
    """The state of the generator the rollouts sample from: torch's on the model's device."""
    return torch.cuda.get_rng_state(device) if device.type == "cuda" else torch.get_rng_state()


def save(state: PomoState, path: Path) -> None:
    save_payload(checkpoint_payload(state), path)


def load_checkpoint(path: Path | str) -> dict:
    """A POMO checkpoint's contents, refused with a one-line reason if it is not one."""
    path = Path(path)
    payload = read_payload(path)
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        what = (
            f"a pointer-network checkpoint (variant {payload['train_config'].get('variant')!r})"
            if isinstance(payload, dict)
            and isinstance(payload.get("train_config"), dict)
            and "variant" in payload["train_config"]
            else "not one"
        )
        raise ValueError(f"{path}: not an attention-model (POMO) checkpoint ({FORMAT}): {what}")
    check_entries(payload, path, INFERENCE_KEYS)
    return payload


def config_of(payload: dict, path: Path | str) -> PomoTrainConfig:
    try:
        return PomoTrainConfig(**payload["train_config"])
    except (KeyError, TypeError, ValueError) as exc:
        raise ValueError(f"{path}: its training configuration does not match this code ({exc})") from None


def load_weights(policy: torch.nn.Module, payload: dict, path: Path | str) -> None:
    """``payload``'s weights into ``policy``, or a one-line ValueError naming ``path``."""
    try:
        policy.load_state_dict(payload["policy"])
    except (RuntimeError, KeyError, TypeError) as exc:
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise ValueError(f"{path}: weights do not match the model configuration ({first})") from None


class LoadedPolicy(NamedTuple):
    config: PomoTrainConfig
    """The settings it was trained with."""
    policy: torch.nn.Module
    """The trained policy, in eval mode."""
    step: int
    """The training step of its weights."""


def load_policy(path: Path | str) -> LoadedPolicy:
    """The trained policy of a full or exported checkpoint, with its config and step."""
    payload = load_checkpoint(path)
    config = config_of(payload, path)
    policy = make_policy(config.policy_config())
    load_weights(policy, payload, path)
    policy.eval()
    return LoadedPolicy(config, policy, payload["step"])


def export_weights(source: Path | str, target: Path | str) -> None:
    """``source`` without optimiser, generator state and history: it serves inference, not resume."""
    payload = load_checkpoint(source)
    missing = [k for k in ("train_config", "policy", "step", "best_validation") if k not in payload]
    if missing:
        raise ValueError(f"{source}: not a full training checkpoint (no {', '.join(missing)})")
    weights = {k: payload[k] for k in ("format", "train_config", "policy", "step", "best_validation")}
    weights["init"] = payload.get("init")
    weights["pool"] = payload.get("pool")  # what a field model's stops were drawn from
    save_payload(weights, target)


def export_run(checkpoint: Path | str, folder: Path | str) -> int:
    """Ship a run's ``checkpoint`` (its ``best.pt``, say) into ``folder`` as the shipped models are:
    ``model.pt`` (weights only), the run's ``log.csv`` up to the checkpoint's step (the rows after it
    describe other weights) and their ``curves.png``. Returns that step."""
    checkpoint, folder = Path(checkpoint), Path(folder)
    payload = load_checkpoint(checkpoint)
    step, config = payload["step"], config_of(payload, checkpoint)
    if folder.resolve() == checkpoint.parent.resolve():
        raise ValueError(f"{folder}: the run's own folder; its log goes on past {checkpoint.name}'s step")
    log = checkpoint.parent / "log.csv"
    try:  # read and checked first: nothing is written for a run without a readable log
        with open(log, newline="") as handle:
            rows = list(csv.reader(handle))
        if not rows or rows[0] != LOG_COLUMNS:
            raise ValueError("not a training log")
        kept = rows[:1] + rows_up_to(rows, step)
    except (OSError, UnicodeDecodeError, csv.Error, ValueError) as exc:
        raise ValueError(f"{log}: cannot ship the run's log ({exc})") from None
    folder.mkdir(parents=True, exist_ok=True)
    export_weights(checkpoint, folder / "model.pt")
    write_rows(folder / "log.csv", kept)
    plot_log(
        folder / "log.csv", folder / "curves.png", validation="multi-start greedy", cost=cost_label(config)
    )
    return step


def resume_state(path: Path, device: str = "cpu", stops: TrainingStops | None = None) -> PomoState:
    payload = load_checkpoint(path)
    if "optimizer" not in payload:
        raise ValueError(f"{path}: holds exported weights only and cannot be resumed")
    trained_on = payload.get("device", "cpu")
    if trained_on != resolve_device(device).type:
        raise ValueError(
            f"{path}: trained on {trained_on}, so its sampling state is that device's; resume it with "
            f"--device {trained_on}"
        )
    check_pool(payload, path, stops)
    state = new_state(config_of(payload, path), device, stops)
    try:
        state.policy.load_state_dict(payload["policy"])
        state.optimizer.load_state_dict(payload["optimizer"])
        state.generator.set_state(payload["generator"])
        if state.device.type == "cuda":
            torch.cuda.set_rng_state(payload["torch_rng"], state.device)
        else:
            torch.set_rng_state(payload["torch_rng"])
        step, best, history = payload["step"], payload["best_validation"], payload["history"]
        if not isinstance(step, int) or isinstance(step, bool) or not 0 <= step <= state.config.steps:
            raise ValueError(f"step {step!r} is not a count within its own {state.config.steps} steps")
        if not isinstance(history, list):
            raise TypeError("history must be a list of rows")
        state.step, state.best_validation, state.history = step, float(best), list(history)
        state.init = payload.get("init")
    except (KeyError, TypeError, ValueError, RuntimeError) as exc:
        what = f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else 'missing entry'}"
        raise ValueError(
            f"{path}: a damaged checkpoint, its training state cannot be restored ({what})"
        ) from None
    return state


def check_pool(payload: dict, path: Path | str, stops: TrainingStops | None) -> None:
    """Refuse to resume a field run on stops other than those it trained on (the scenario files
    changed since, say). A checkpoint from before pools were recorded is not checked."""
    trained_on = payload.get("pool")
    if trained_on and stops is not None and stops.key and stops.key != trained_on:
        raise ValueError(
            f"{path}: trained on the stop pool {trained_on}, but the scenario files now draw "
            f"{stops.key}; a resumed run would train on other stops (start a new --out)"
        )
