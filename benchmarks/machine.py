"""What a benchmark ran on, written into its JSON beside the numbers."""

from __future__ import annotations

import os
import platform
from pathlib import Path


def cpu_name() -> str:
    """The processor's model name (Linux), else what the platform module knows."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def describe(**extra: object) -> dict[str, object]:
    return {
        "processor": cpu_name(),
        "cores": os.cpu_count(),
        "platform": platform.platform(),
        "python": platform.python_version(),
        **extra,
    }


def weights_of(planner_name: str) -> dict[str, object] | None:
    """Which trained weights a learned planner runs with: file, SHA-256 and training step, so a
    result names the weights it measured; None for a planner without a checkpoint."""
    import torch

    from safpick.planner.learned.weights import WeightsIdentity, planner_checkpoint

    path = planner_checkpoint(planner_name, {})
    if path is None:
        return None
    payload = torch.load(path, map_location="cpu", weights_only=True)
    return {
        "file": "/".join(path.parts[-5:]),  # planner/<model>/checkpoints/<name>/model.pt
        "sha256": WeightsIdentity.of_file(path).sha256,
        "step": int(payload["step"]),
    }
