"""A training run's plumbing, whatever the model: its device, whole-file writes, the CSV log and
its plot, and the seeded validation set with LKH's reference on it."""

from __future__ import annotations

import csv
import reprlib
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch

from safpick.sim.atomic import atomic_path


def resolve_device(name: str) -> torch.device:
    if name not in ("cpu", "cuda"):
        raise ValueError(f"device must be 'cpu' or 'cuda', got {name!r}")
    if name == "cuda" and not torch.cuda.is_available():
        raise ValueError(
            "device 'cuda' asked for, but torch sees no CUDA device (is the CUDA build installed?)"
        )
    return torch.device(name)


def validation_set(size: int, n: int, seed: int = 12345) -> torch.Tensor:
    """A fixed seeded set of uniform instances (independent of the training seed)."""
    return torch.from_numpy(np.random.default_rng(seed).random((size, n, 3))).float()


def lkh_reference(points: torch.Tensor) -> float:
    """Mean LKH tour length over a validation set (the gap's denominator)."""
    from safpick import planner

    solver = planner.get("lkh")
    lengths = [solver.solve(planner.PickInstance(p.numpy().astype(float)), seed=0).cost for p in points]
    return float(np.mean(lengths))


def validation_reference(config) -> float:
    """LKH's mean tour length on the validation set of ``config`` (any training configuration with
    ``validation_size`` and ``n``): what the validation gap is against."""
    return lkh_reference(validation_set(config.validation_size, config.n))


def write_whole(path: Path, write: Callable[[Path], object]) -> None:
    """``write(tmp)`` to a temporary file of the same name, then rename it onto ``path``, fsynced:
    a reader or a resume never sees half a checkpoint, log or plot (:func:`sim.atomic.atomic_path`)."""
    with atomic_path(path) as tmp:
        write(tmp)


def save_payload(payload: dict, path: Path | str) -> None:
    """A checkpoint's ``payload`` to ``path``, whole or not at all."""
    write_whole(Path(path), lambda tmp: torch.save(payload, tmp))


def read_payload(path: Path) -> object:
    """What a checkpoint file holds, read with ``weights_only=True`` onto the CPU; a missing or
    unreadable file is a one-line ValueError. The caller checks that it is its model's."""
    try:
        return torch.load(path, map_location="cpu", weights_only=True)
    except FileNotFoundError:
        raise ValueError(f"{path}: checkpoint not found") from None
    except Exception as exc:  # torch raises several types for a damaged file
        raise ValueError(f"{path}: not a readable checkpoint ({type(exc).__name__})") from None


def check_entries(payload: dict, path: Path, keys: tuple[str, ...]) -> None:
    """Refuse, in one line naming ``path``, a checkpoint of the right format that lacks one of
    ``keys`` or whose ``step`` is not a count: what inference reads from it, checked before use."""
    missing = [key for key in keys if key not in payload]
    if missing:
        raise ValueError(f"{path}: a damaged checkpoint, it has no {', '.join(missing)}")
    step = payload.get("step")
    if "step" in keys and (not isinstance(step, int) or isinstance(step, bool) or step < 0):
        # reprlib: a damaged step can be a whole tensor, and the message stays one short line.
        shown = reprlib.repr(step).replace("\n", " ")
        raise ValueError(f"{path}: a damaged checkpoint, its step {shown} is not a count of steps")
    if "train_config" in keys and not isinstance(payload["train_config"], dict):
        raise ValueError(f"{path}: a damaged checkpoint, its train_config is not a table of settings")


def write_rows(path: Path, rows: list[list[str]]) -> None:
    """CSV ``rows`` to ``path``, whole or not at all."""

    def write(tmp: Path) -> None:
        with open(tmp, "w", newline="") as handle:
            csv.writer(handle).writerows(rows)

    write_whole(path, write)


def rows_up_to(rows: list[list[str]], step: int) -> list[list[str]]:
    """A CSV training log's data rows (after its header) logged at or before ``step``: the rows
    that describe weights of that step or earlier. ``ValueError`` for a row whose step is not a
    number."""
    return [row for row in rows[1:] if row and int(row[0]) <= step]


def truncate_log(log_path: Path, step: int) -> None:
    """Drop rows logged after the checkpoint (a run stopped between checkpoints) before appending."""
    with open(log_path, newline="") as handle:
        rows = list(csv.reader(handle))
    kept = rows[:1] + rows_up_to(rows, step)
    if len(kept) != len(rows):
        write_rows(log_path, kept)


def plot_log(
    log_path: Path, png: Path, validation: str = "greedy", cost: str = "training tour length (mean)"
) -> None:
    """Training ``cost`` (minus the logged reward) and the ``validation`` (decoding) gap against
    step, from the CSV log."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    with open(log_path, newline="") as handle:
        rows = list(csv.DictReader(handle))
    if not rows:
        return
    trained = [r for r in rows if r["reward"] != ""]  # a warm start's first row is a validation only
    steps = np.array([int(r["step"]) for r in trained])
    reward = np.array([float(r["reward"]) for r in trained])
    val = [
        (int(r["step"]), float(r["validation_gap"])) for r in rows if r["validation_gap"] not in ("", "nan")
    ]
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    window = max(1, len(reward) // 100)
    smooth = np.convolve(reward, np.ones(window) / window, mode="valid")
    top.plot(steps[window - 1 :], -smooth)
    top.set_ylabel(cost)
    if val:
        vs, vg = zip(*val, strict=True)
        bottom.plot(vs, 100 * np.array(vg), marker="o", markersize=3)
    bottom.set_ylabel(f"{validation} validation gap to LKH (%)")
    bottom.set_xlabel("step")
    for ax in (top, bottom):
        ax.grid(alpha=0.3)
    fig.tight_layout()
    try:
        write_whole(png, lambda tmp: fig.savefig(tmp, dpi=110, format=png.suffix.lstrip(".")))
    finally:
        plt.close(fig)
