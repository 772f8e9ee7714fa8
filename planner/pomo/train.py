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

Checkpoints load with ``torch.load(weights_only=True)`` and carry their own format tag
(:data:`FORMAT`): a pointer-network checkpoint is refused here, and this one there.
"""

from __future__ import annotations

import csv
import hashlib
import math
import time
import typing
import warnings
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import ClassVar

import numpy as np
import torch
from rl4co.models import POMO
from rl4co.utils.ops import unbatchify

from safpick.planner.learned.config import check_ranges, check_types
from safpick.planner.learned.training import (
    plot_log,
    resolve_device,
    truncate_log,
    validation_set,
    write_whole,
)
from safpick.planner.pomo.model import PolicyConfig, every_node_first, instances, make_env, make_policy
from safpick.planner.pomo.stops import TrainingStops, rollout_costs

FORMAT = "safpick-pomo/1"
DISTRIBUTIONS = ("uniform", "field")

RANGES: dict[str, tuple[float, float]] = {
    "n": (2, 1000),
    "batch": (1, 65536),
    "steps": (1, 10**8),
    "lr": (0, 1),
    "weight_decay": (0, 1),
    "validation_size": (1, 100_000),
    "validate_every": (1, 10**8),
    "checkpoint_every": (1, 10**8),
    "seed": (0, 2**63 - 1),
    "pool_fields": (1, 100_000),
}
"""Valid range of each number of a POMO training configuration (both ends included)."""


@dataclass(frozen=True)
class PomoTrainConfig:
    variant: ClassVar[str] = "pomo"
    """Not a setting: the model a configuration file names with ``variant = "pomo"``."""
    n: int = 40
    batch: int = 64
    steps: int = 20_000
    lr: float = 1e-4
    weight_decay: float = 1e-6
    validation_size: int = 256
    validate_every: int = 200
    checkpoint_every: int = 100
    seed: int = 0
    embed_dim: int = 128
    encoder_layers: int = 6
    heads: int = 8
    feedforward: int = 512
    distribution: str = "uniform"
    """'uniform' (unit-cube points, n each) or 'field' (the bench's field stops, planner.pomo.stops)."""
    objective: str = "length"
    """'length' (tour length) or 'time' (the time objective's matrix; field stops only)."""
    pool_fields: int = 2000
    """Field distribution: seeded fields of each field scenario the training stops come from."""

    def __post_init__(self) -> None:
        check_types(self, _FIELD_TYPES)
        check_ranges(self, RANGES)
        if self.lr <= 0:
            raise ValueError(f"lr must be > 0, got {self.lr!r}")
        if self.distribution not in DISTRIBUTIONS:
            raise ValueError(f"distribution must be one of {DISTRIBUTIONS}, got {self.distribution!r}")
        if self.objective not in ("length", "time"):
            raise ValueError(f"objective must be 'length' or 'time', got {self.objective!r}")
        if self.objective == "time" and self.distribution != "field":
            raise ValueError("objective 'time' needs distribution = 'field' (a time matrix for each stop)")
        self.policy_config()  # its own checks, named

    def policy_config(self) -> PolicyConfig:
        return PolicyConfig(self.embed_dim, self.encoder_layers, self.heads, self.feedforward)


_FIELD_TYPES: dict[str, type] = typing.get_type_hints(PomoTrainConfig)


@dataclass
class PomoState:
    config: PomoTrainConfig
    model: POMO
    """rl4co's POMO module: the policy, the environment and the shared baseline's loss."""
    optimizer: torch.optim.Optimizer
    generator: torch.Generator
    """The training instances' generator (CPU: the same batches on any device); the rollouts sample
    from torch's global generator on the model's device."""
    device: torch.device = field(default_factory=lambda: torch.device("cpu"))
    stops: TrainingStops | None = None
    """The field stops a ``distribution = 'field'`` run draws from."""
    init: dict | None = None
    """A warm-started run's origin (:func:`warm_start`): the weights' file name and step."""
    step: int = 0
    best_validation: float = math.inf
    history: list[dict] = field(default_factory=list)

    @property
    def policy(self) -> torch.nn.Module:
        return self.model.policy


def new_state(config: PomoTrainConfig, device: str = "cpu", stops: TrainingStops | None = None) -> PomoState:
    dev = resolve_device(device)
    torch.manual_seed(config.seed)  # the weights' initialisation, then the rollouts' sampling
    env = make_env()
    with warnings.catch_warnings():  # Lightning's advice on saving hyperparameters: no Lightning here
        warnings.simplefilter("ignore")
        model = POMO(env, make_policy(config.policy_config()))
    model.policy.to(dev)
    optimizer = torch.optim.Adam(model.policy.parameters(), lr=config.lr, weight_decay=config.weight_decay)
    generator = torch.Generator().manual_seed(config.seed)
    if (config.distribution == "field") != (stops is not None):
        raise ValueError(
            f"distribution {config.distribution!r} with{'out' if stops is None else ''} field stops"
        )
    return PomoState(config, model, optimizer, generator, dev, stops)


def train_step(state: PomoState) -> dict[str, float]:
    c = state.config
    state.policy.train()
    if state.stops is None:
        points, matrices = torch.rand(c.batch, c.n, 3, generator=state.generator), None
    else:
        points, matrices = state.stops.draw(c.batch, state.generator)
    n = points.shape[1]
    batch = instances(points.to(state.device))
    td = state.model.env.reset(batch)
    env = state.model.env
    out = state.policy(td, env, phase="train", num_starts=n, select_start_nodes_fn=every_node_first)
    if c.objective == "time":  # the stop's own time matrix prices each rollout
        out["reward"] = -rollout_costs(matrices.to(state.device), out["actions"])
    reward = unbatchify(out["reward"], n)  # (batch, starts)
    log_likelihood = unbatchify(out["log_likelihood"], n)
    state.model.calculate_loss(td, batch, out, reward, log_likelihood)
    state.optimizer.zero_grad()
    out["loss"].backward()
    state.optimizer.step()
    state.step += 1
    return {"reward": float(reward.mean()), "best_of_starts": float(reward.max(dim=1).values.mean())}


@torch.no_grad()
def multistart_cost(
    policy: torch.nn.Module, points: torch.Tensor, matrices: torch.Tensor | None = None
) -> torch.Tensor:
    """Each instance's cheapest greedy tour from every first node (B,): its length over ``points``
    (B, n, 3), or its cost over ``matrices`` (B, n, n) when given."""
    policy.eval()
    env = make_env()
    n = points.shape[1]
    device = next(policy.parameters()).device
    if n == 1:
        return torch.zeros(len(points))
    out = policy(
        env.reset(instances(points.to(device))),
        env,
        phase="test",
        num_starts=n,
        return_actions=True,
        select_start_nodes_fn=every_node_first,
    )
    reward = out["reward"] if matrices is None else -rollout_costs(matrices.to(device), out["actions"])
    return -unbatchify(reward, n).max(dim=1).values.cpu()


def multistart_length(policy: torch.nn.Module, points: torch.Tensor) -> float:
    """Mean over instances of the shortest greedy tour from every first node."""
    return float(multistart_cost(policy, points).mean())


@dataclass
class ValidationStops:
    """Held-out field stops by node count: points (k, n, 3) and, for the time objective, matrices."""

    points: dict[int, torch.Tensor]
    matrices: dict[int, torch.Tensor] | None

    def mean_cost(self, policy: torch.nn.Module) -> float:
        costs = [
            multistart_cost(policy, p, None if self.matrices is None else self.matrices[n])
            for n, p in self.points.items()
        ]
        return float(torch.cat(costs).mean())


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
    payload = checkpoint_payload(state)
    write_whole(path, lambda tmp: torch.save(payload, tmp))


def load_checkpoint(path: Path | str) -> dict:
    """A POMO checkpoint's contents, refused with a one-line reason if it is not one."""
    path = Path(path)
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except FileNotFoundError:
        raise ValueError(f"{path}: checkpoint not found") from None
    except Exception as exc:  # torch raises several types for a damaged file
        raise ValueError(f"{path}: not a readable checkpoint ({type(exc).__name__})") from None
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        what = (
            f"a pointer-network checkpoint (variant {payload['train_config'].get('variant')!r})"
            if isinstance(payload, dict)
            and isinstance(payload.get("train_config"), dict)
            and "variant" in payload["train_config"]
            else "not one"
        )
        raise ValueError(f"{path}: not an attention-model (POMO) checkpoint ({FORMAT}): {what}")
    return payload


def config_of(payload: dict, path: Path | str) -> PomoTrainConfig:
    try:
        return PomoTrainConfig(**payload["train_config"])
    except (KeyError, TypeError, ValueError) as exc:
        raise ValueError(f"{path}: its training configuration does not match this code ({exc})") from None


def parameter_count(policy: torch.nn.Module) -> int:
    return sum(p.numel() for p in policy.parameters())


def _load_weights(policy: torch.nn.Module, payload: dict, path: Path | str) -> None:
    """``payload``'s weights into ``policy``, or a one-line ValueError naming ``path``."""
    try:
        policy.load_state_dict(payload["policy"])
    except (RuntimeError, KeyError, TypeError) as exc:
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise ValueError(f"{path}: weights do not match the model configuration ({first})") from None


def load_policy(path: Path | str) -> tuple[PomoTrainConfig, torch.nn.Module, int]:
    """The trained policy of a full or exported checkpoint, in eval mode, with its config and step."""
    payload = load_checkpoint(path)
    config = config_of(payload, path)
    policy = make_policy(config.policy_config())
    _load_weights(policy, payload, path)
    policy.eval()
    return config, policy, int(payload["step"])


def export_weights(source: Path | str, target: Path | str) -> None:
    """``source`` without optimiser, generator state and history: it serves inference, not resume."""
    payload = load_checkpoint(source)
    weights = {k: payload[k] for k in ("format", "train_config", "policy", "step", "best_validation")}
    weights["init"] = payload.get("init")
    write_whole(Path(target), lambda tmp: torch.save(weights, tmp))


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
    if trained_on and stops is not None and stops.key != trained_on:
        raise ValueError(
            f"{path}: trained on the stop pool {trained_on}, but the scenario files now draw "
            f"{stops.key}; a resumed run would train on other stops (start a new --out)"
        )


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
    step = payload.get("step")
    if not isinstance(step, int) or isinstance(step, bool) or step < 0:
        raise ValueError(f"{weights}: its step {step!r} is not a count of steps")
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
    _load_weights(state.policy, payload, weights)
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
        "sha256": hashlib.sha256(weights.read_bytes()).hexdigest(),
        "step": step,
        "init": payload.get("init"),  # where those weights started, if they were warm-started too
    }
    return theirs


def _earlier_log(weights: Path, step: int) -> list[list[str]]:
    """The rows up to ``step`` of the log beside ``weights`` (the run they came from), if any and
    readable, so a warm-started run's curves show the whole training."""
    try:
        with open(weights.parent / "log.csv", newline="") as handle:
            rows = list(csv.reader(handle))
    except (OSError, UnicodeDecodeError, csv.Error):
        return []
    if not rows or rows[0] != LOG_COLUMNS:
        return []
    return [row for row in rows[1:] if row and row[0].isdigit() and int(row[0]) <= step]


def _start_row(state: PomoState, validation: ValidationStops, reference: float | None, earlier: list) -> list:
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


def _cost_label(config: PomoTrainConfig) -> str:
    if config.distribution == "uniform":
        return "training tour length (mean)"
    what = "time objective (s)" if config.objective == "time" else "tour length (unit cube)"
    return f"training {what},\nmean of a batch of one stop size"


_TASK = ("distribution", "objective", "n", "pool_fields", "validation_size")
"""What a run's log figures depend on: a warm start carries the earlier log over only if these match."""

LOG_COLUMNS = ["step", "reward", "best_of_starts", "validation_length", "validation_gap", "seconds_per_step"]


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
        same_task = all(getattr(theirs, k) == getattr(config, k) for k in _TASK)
        earlier = _earlier_log(Path(init), state.step) if same_task else []
    if resume and state.config.steps != config.steps:
        state.config = PomoTrainConfig(**{**asdict(state.config), "steps": config.steps})
    if validation is None:
        points = validation_set(state.config.validation_size, state.config.n)
        validation = ValidationStops({state.config.n: points}, None)
    if init is not None:
        earlier = _start_row(state, validation, reference_length, earlier)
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
                    cost=_cost_label(state.config),
                )
    bar.close()
    return state
