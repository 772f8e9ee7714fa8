"""Actor-critic REINFORCE training of the pointer network (section 1.3.3-1.3.4).

Each step samples a fresh batch of uniform random instances in the unit cube
(n = 40, batch 256 by default), samples one tour per instance from the actor,
and takes one Adam step on each network:

* actor: ``L = -mean(A * sum_t log p(a_t))`` with the advantage
  ``A = R - V(s)`` (Eq. 14, 16), the critic's value detached;
* critic: ``mean((R - V(s))^2)`` (Eq. 15);

``R`` is the negative tour cost: Euclidean length by default, the paper's
squared length (Eq. 6) with ``reward = "squared"``. Adam at 1e-3 for both,
learning rates multiplied by 0.96 every 5000 steps, gradients clipped to norm
1.0 (Bello et al. 2016's setting; the paper names none). Pruned weights are
zeroed again after every actor step.

Variants (the paper's Table 7 ablation): ``baseline`` (Bahdanau attention,
LSTM critic), ``dema``, ``nodist-dema``, ``dema-prune`` (DEMA + Group C
pruning) and ``full`` (DEMA + pruning + the enhanced critic); and the
attentions of its Table 5 in DEMA's place (``gat``, ``emsa``, ``sea``; LSTM
critic, no pruning, as ``dema``).

Checkpoints (``latest.pt``, and ``best.pt`` on the best validation length)
hold the configuration, all weights and optimiser state, the pruning masks
and the random generator state, so ``--resume`` continues the same run; they
load with ``torch.load(weights_only=True)``.
"""

from __future__ import annotations

import csv
import math
import time
import typing
from dataclasses import asdict, dataclass, field
from pathlib import Path

import torch

from safpick.planner.learned.config import check_ranges, check_types
from safpick.planner.learned.training import (
    check_entries,
    plot_log,
    read_payload,
    resolve_device,
    save_payload,
    truncate_log,
    validation_set,
)
from safpick.planner.ptrnet.critic import BaselineCritic, EnhancedCritic
from safpick.planner.ptrnet.model import ActorConfig, PointerActor, tour_lengths
from safpick.planner.ptrnet.prune import PruneConfig, Pruner, parameter_report

VARIANTS = ("baseline", "dema", "nodist-dema", "dema-prune", "full", "gat", "emsa", "sea")
ATTENTION_VARIANTS = ("gat", "emsa", "sea")
"""The paper's Table 5 alternatives to DEMA (planner.ptrnet.model): baseline critic, no pruning."""
FORMAT_VERSION = 1


TRAIN_RANGES: dict[str, tuple[float, float]] = {
    # What this machine can train and a pointer network can use; n = 1 has no tour to learn.
    "n": (2, 1000),
    "batch": (1, 65536),
    "steps": (1, 10**8),
    "lr": (0, 1),
    "lr_decay": (0, 1),
    "lr_decay_every": (1, 10**8),
    "grad_clip": (0, 1e6),
    "hidden": (1, 4096),
    "heads": (1, 64),
    "validation_size": (1, 100_000),
    "validate_every": (1, 10**8),
    "checkpoint_every": (1, 10**8),
    "seed": (0, 2**63 - 1),
    "shared_rollouts": (2, 65536),
}
"""Valid range of each number of a training configuration (both ends included)."""


@dataclass(frozen=True)
class TrainConfig:
    variant: str = "full"
    n: int = 40
    batch: int = 256
    steps: int = 20_000
    lr: float = 1e-3
    lr_decay: float = 0.96
    lr_decay_every: int = 5000
    grad_clip: float = 1.0
    reward: str = "euclidean"
    hidden: int = 128
    heads: int = 8
    prune_group: str = "C"
    baseline: str = "critic"
    """The REINFORCE baseline: 'critic' (the paper's, Eq. 13-16) or 'shared' (Kool et al. 2019's
    leave-one-out mean of ``shared_rollouts`` tours sampled per instance; no critic step)."""
    shared_rollouts: int = 8
    """With the shared baseline: tours sampled per instance (``batch`` counts tours, so a step
    costs the same as the critic's; batch / shared_rollouts instances)."""
    validation_size: int = 256
    validate_every: int = 200
    checkpoint_every: int = 200
    seed: int = 0

    def __post_init__(self) -> None:
        check_types(self, _FIELD_TYPES)  # the type first: a string learning rate is named, not compared
        if self.variant not in VARIANTS:
            raise ValueError(f"variant must be one of {VARIANTS}, got {self.variant!r}")
        if self.reward not in ("euclidean", "squared"):
            raise ValueError(f"reward must be 'euclidean' or 'squared', got {self.reward!r}")
        if self.baseline not in ("critic", "shared"):
            raise ValueError(f"baseline must be 'critic' or 'shared', got {self.baseline!r}")
        check_ranges(self, TRAIN_RANGES)
        if self.baseline == "shared" and self.batch % self.shared_rollouts:
            raise ValueError(
                f"batch ({self.batch}) must be a multiple of shared_rollouts ({self.shared_rollouts}) "
                "with the shared baseline"
            )
        for key in ("lr", "lr_decay", "grad_clip"):  # open at 0: a zero rate or clip trains nothing
            if getattr(self, key) <= 0:
                raise ValueError(f"{key} must be > 0, got {getattr(self, key)!r}")
        if self.variant != "baseline" and self.hidden % self.heads:
            raise ValueError(f"hidden ({self.hidden}) must be a multiple of heads ({self.heads})")

    def actor_config(self) -> ActorConfig:
        if self.variant == "baseline":
            return ActorConfig(hidden=self.hidden, attention="bahdanau")
        if self.variant in ATTENTION_VARIANTS:
            return ActorConfig(hidden=self.hidden, attention=self.variant, heads=self.heads)
        return ActorConfig(
            hidden=self.hidden,
            attention="dema",
            heads=self.heads,
            distance_encoding=self.variant != "nodist-dema",
        )

    @property
    def pruned(self) -> bool:
        return self.variant in ("dema-prune", "full")

    @property
    def enhanced_critic(self) -> bool:
        return self.variant == "full"


_FIELD_TYPES: dict[str, type] = typing.get_type_hints(TrainConfig)
"""Each setting's type, from the annotations (resolved: they are strings under ``from __future__``)."""


def build(config: TrainConfig) -> tuple[PointerActor, torch.nn.Module, Pruner | None]:
    actor = PointerActor(config.actor_config())
    critic = EnhancedCritic(config.hidden) if config.enhanced_critic else BaselineCritic(config.hidden)
    pruner = Pruner(actor, PruneConfig.group(config.prune_group)) if config.pruned else None
    return actor, critic, pruner


@dataclass
class TrainState:
    config: TrainConfig
    actor: PointerActor
    critic: torch.nn.Module
    pruner: Pruner | None
    actor_opt: torch.optim.Optimizer
    critic_opt: torch.optim.Optimizer
    actor_sched: torch.optim.lr_scheduler.LRScheduler
    critic_sched: torch.optim.lr_scheduler.LRScheduler
    generator: torch.Generator
    """CPU generator for the training instances: the same batches on any device."""
    sample_generator: torch.Generator
    """Generator on the model's device for the actor's sampling."""
    device: torch.device = field(default_factory=lambda: torch.device("cpu"))
    step: int = 0
    best_validation: float = math.inf
    history: list[dict] = field(default_factory=list)


def new_state(config: TrainConfig, device: str = "cpu") -> TrainState:
    dev = resolve_device(device)
    torch.manual_seed(config.seed)
    actor, critic, pruner = build(config)
    actor.to(dev)
    critic.to(dev)
    if pruner is not None:
        pruner.masks = {k: v.to(dev) for k, v in pruner.masks.items()}
    actor_opt = torch.optim.Adam(actor.parameters(), lr=config.lr)
    critic_opt = torch.optim.Adam(critic.parameters(), lr=config.lr)

    def sched(opt: torch.optim.Optimizer) -> torch.optim.lr_scheduler.LRScheduler:
        return torch.optim.lr_scheduler.StepLR(opt, step_size=config.lr_decay_every, gamma=config.lr_decay)

    generator = torch.Generator().manual_seed(config.seed)
    sampler = generator if dev.type == "cpu" else torch.Generator(device=dev).manual_seed(config.seed + 1)
    return TrainState(
        config,
        actor,
        critic,
        pruner,
        actor_opt,
        critic_opt,
        sched(actor_opt),
        sched(critic_opt),
        generator,
        sampler,
        dev,
    )


def train_step(state: TrainState) -> dict[str, float]:
    c = state.config
    state.actor.train()
    state.critic.train()
    shared = c.baseline == "shared"
    count = c.batch // c.shared_rollouts if shared else c.batch
    points = torch.rand(count, c.n, 3, generator=state.generator).to(state.device)
    if shared:  # each instance's rollouts side by side: (instance, rollout) flattened
        points = points.repeat_interleave(c.shared_rollouts, dim=0)
    tours, logp = state.actor(points, decode="sample", generator=state.sample_generator)
    cost = tour_lengths(points, tours, squared=c.reward == "squared")
    if shared:
        per = cost.view(count, c.shared_rollouts)
        others = (per.sum(dim=1, keepdim=True) - per) / (c.shared_rollouts - 1)  # leave-one-out mean
        advantage, critic_loss = (per - others).reshape(-1).detach(), None
    else:
        value = state.critic(points)
        advantage = (cost - value).detach()  # cost = -R, so this is -(R - V)
        critic_loss = torch.nn.functional.mse_loss(value, cost)
    actor_loss = (advantage * logp).mean()
    state.actor_opt.zero_grad()
    actor_loss.backward()
    torch.nn.utils.clip_grad_norm_(state.actor.parameters(), c.grad_clip)
    state.actor_opt.step()
    if state.pruner is not None:
        state.pruner.apply()
    if critic_loss is not None:
        state.critic_opt.zero_grad()
        critic_loss.backward()
        torch.nn.utils.clip_grad_norm_(state.critic.parameters(), c.grad_clip)
        state.critic_opt.step()
        state.critic_sched.step()  # an untrained critic's schedule stays where it is
    state.actor_sched.step()
    state.step += 1
    euclid = tour_lengths(points, tours) if c.reward == "squared" else cost
    return {
        "reward": -float(euclid.detach().mean()),
        "critic_loss": float(critic_loss.detach()) if critic_loss is not None else math.nan,
        "actor_loss": float(actor_loss.detach()),
    }


@torch.no_grad()
def greedy_length(actor: PointerActor, points: torch.Tensor) -> float:
    actor.eval()
    points = points.to(next(actor.parameters()).device)
    tours, _ = actor(points, decode="greedy")
    return float(tour_lengths(points, tours).mean())


def checkpoint_payload(state: TrainState) -> dict:
    return {
        "format": FORMAT_VERSION,
        "train_config": asdict(state.config),
        "actor_config": state.actor.config.to_dict(),
        "actor": state.actor.state_dict(),
        "critic": state.critic.state_dict(),
        "actor_opt": state.actor_opt.state_dict(),
        "critic_opt": state.critic_opt.state_dict(),
        "actor_sched": state.actor_sched.state_dict(),
        "critic_sched": state.critic_sched.state_dict(),
        "masks": {k: v.cpu() for k, v in state.pruner.masks.items()} if state.pruner is not None else {},
        "generator": state.generator.get_state(),
        "sample_generator": state.sample_generator.get_state(),
        "step": state.step,
        "best_validation": state.best_validation,
        "history": state.history,
    }


def save(state: TrainState, path: Path) -> None:
    save_payload(checkpoint_payload(state), path)


def load_checkpoint(path: Path | str) -> dict:
    """A checkpoint's contents, refused with a one-line reason if it is not one of ours."""
    path = Path(path)
    payload = read_payload(path)
    if isinstance(payload, dict) and str(payload.get("format", "")).startswith("safpick-pomo/"):
        raise ValueError(
            f"{path}: an attention-model (POMO) checkpoint, not a pointer network's "
            "(planner pomo-cube40, safpick train --variant pomo)"
        )
    if not isinstance(payload, dict) or payload.get("format") != FORMAT_VERSION:
        raise ValueError(f"{path}: not a safpick pointer-network checkpoint (format {FORMAT_VERSION})")
    check_entries(payload, path, WEIGHT_KEYS)
    return payload


WEIGHT_KEYS = (
    "format",
    "train_config",
    "actor_config",
    "actor",
    "critic",
    "masks",
    "step",
    "best_validation",
)


def export_weights(source: Path | str, target: Path | str) -> None:
    """Write ``source`` without optimiser, scheduler, generator state and history.

    A third of the size; it serves inference and the parameter report but
    cannot be resumed. The ablation models ship this way.
    """
    payload = load_checkpoint(source)
    weights = {key: payload[key] for key in WEIGHT_KEYS}
    save_payload(weights, target)


@dataclass
class TrainedModel:
    config: TrainConfig
    actor: PointerActor
    critic: torch.nn.Module
    pruner: Pruner | None
    step: int


def load_model(path: Path | str) -> TrainedModel:
    """The networks of a full or exported checkpoint, with the pruning masks it trained under."""
    payload = load_checkpoint(path)
    config = _config_of(payload, path)
    actor, critic, pruner = build(config)
    try:
        actor.load_state_dict(payload["actor"])
        critic.load_state_dict(payload["critic"])
        if pruner is not None:
            pruner.masks = {k: v.to(torch.bool) for k, v in payload["masks"].items()}
    except (RuntimeError, TypeError, AttributeError) as exc:
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise ValueError(f"{path}: weights do not match the model configuration ({first})") from None
    return TrainedModel(config, actor, critic, pruner, payload["step"])


def _config_of(payload: dict, path: Path | str) -> TrainConfig:
    try:
        return TrainConfig(**payload["train_config"])
    except (KeyError, TypeError, ValueError) as exc:
        raise ValueError(f"{path}: its training configuration does not match this code ({exc})") from None


def resume_state(path: Path, device: str = "cpu") -> TrainState:
    payload = load_checkpoint(path)
    if "actor_opt" not in payload:
        raise ValueError(f"{path}: holds exported weights only and cannot be resumed")
    config = _config_of(payload, path)
    state = new_state(config, device)
    try:
        state.actor.load_state_dict(payload["actor"])
        state.critic.load_state_dict(payload["critic"])
    except RuntimeError as exc:
        raise ValueError(
            f"{path}: weights do not match the model configuration ({str(exc).splitlines()[0]})"
        ) from None
    try:
        _restore_training(state, payload)
    except (KeyError, TypeError, ValueError, RuntimeError, IndexError, AttributeError) as exc:
        what = f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else 'missing entry'}"
        raise ValueError(
            f"{path}: a damaged checkpoint, its training state cannot be restored ({what})"
        ) from None
    return state


def _restore_training(state: TrainState, payload: dict) -> None:
    """Optimisers, schedules, masks, generators, step, best length and history from ``payload``, each
    checked for what it must be (a crafted file fails here, not later in training)."""
    state.actor_opt.load_state_dict(payload["actor_opt"])
    state.critic_opt.load_state_dict(payload["critic_opt"])
    state.actor_sched.load_state_dict(payload["actor_sched"])
    state.critic_sched.load_state_dict(payload["critic_sched"])
    if state.pruner is not None:
        state.pruner.masks = {k: v.bool().to(state.device) for k, v in payload["masks"].items()}
        state.pruner.apply()
    for key in ("generator", "sample_generator"):
        if key in payload and not isinstance(payload[key], torch.ByteTensor):
            raise TypeError(f"{key} must be a generator state (a byte tensor)")
    state.generator.set_state(payload["generator"])
    if "sample_generator" in payload and state.sample_generator is not state.generator:
        state.sample_generator.set_state(payload["sample_generator"])
    step, best, history = payload["step"], payload["best_validation"], payload["history"]
    if not isinstance(step, int) or isinstance(step, bool) or not 0 <= step <= state.config.steps:
        raise ValueError(f"step {step!r} is not a count within its own {state.config.steps} steps")
    if not isinstance(best, float | int) or not (math.isfinite(best) or best == math.inf):
        raise ValueError(f"best_validation {best!r} is not a length")
    if not isinstance(history, list) or not all(isinstance(row, dict) for row in history):
        raise TypeError(f"history must be a list of rows, got {type(history).__name__}")
    state.step, state.best_validation, state.history = step, float(best), list(history)


def train(
    config: TrainConfig,
    out: Path,
    resume: bool = False,
    reference_length: float | None = None,
    progress: bool = True,
    device: str = "cpu",
    threads: int | None = None,
) -> TrainState:
    """Train to ``config.steps`` steps, checkpointing into ``out``; returns the final state.

    ``threads`` sets torch's CPU threads (None: torch's default), here rather than
    by the caller, so that only planner.ptrnet imports torch.
    """
    if threads:
        torch.set_num_threads(threads)
    out = Path(out)
    latest = out / "latest.pt"
    state = resume_state(latest, device) if resume and latest.exists() else new_state(config, device)
    if resume and state.config.steps != config.steps:
        state.config = TrainConfig(**{**asdict(state.config), "steps": config.steps})
    validation = validation_set(state.config.validation_size, state.config.n)
    from tqdm import tqdm

    bar = tqdm(total=state.config.steps, initial=state.step, disable=not progress, unit="step")
    log_path = out / "log.csv"
    out.mkdir(parents=True, exist_ok=True)
    new_log = not log_path.exists() or not resume
    if not new_log:
        truncate_log(log_path, state.step)
    with open(log_path, "w" if new_log else "a", newline="") as handle:
        writer = csv.writer(handle)
        if new_log:
            writer.writerow(
                ["step", "reward", "critic_loss", "validation_length", "validation_gap", "seconds_per_step"]
            )
        while state.step < state.config.steps:
            tic = time.perf_counter()
            metrics = train_step(state)
            seconds = time.perf_counter() - tic
            row = {"step": state.step, **metrics, "seconds_per_step": seconds}
            if state.step % state.config.validate_every == 0 or state.step == state.config.steps:
                length = greedy_length(state.actor, validation)
                row["validation_length"] = length
                row["validation_gap"] = length / reference_length - 1 if reference_length else float("nan")
                if length < state.best_validation:
                    state.best_validation = length
                    save(state, out / "best.pt")
            state.history.append(row)
            writer.writerow(
                [
                    row["step"],
                    row["reward"],
                    row["critic_loss"],
                    row.get("validation_length", ""),
                    row.get("validation_gap", ""),
                    row["seconds_per_step"],
                ]
            )
            handle.flush()
            bar.update(1)
            gap = state.best_validation / reference_length - 1 if reference_length else math.nan
            bar.set_postfix(
                reward=f"{metrics['reward']:.3f}",
                critic=f"{metrics['critic_loss']:.3f}",
                val_gap=f"{100 * gap:.2f}%",
                refresh=False,
            )
            if state.step % state.config.checkpoint_every == 0 or state.step == state.config.steps:
                save(state, latest)
                plot_log(log_path, out / "curves.png")
    bar.close()
    return state


def report(state: TrainState) -> dict[str, float]:
    return parameter_report(state.actor, state.critic, state.pruner)
