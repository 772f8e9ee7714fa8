"""benchmarks/machine.py: what a benchmark's JSON says about the weights it measured."""

from __future__ import annotations

import hashlib
import importlib.util
from pathlib import Path

import torch

from safpick.planner.pomo.params import SHIPPED_FIELD

SCRIPT = Path(__file__).resolve().parents[1] / "benchmarks" / "machine.py"
_spec = importlib.util.spec_from_file_location("benchmark_machine", SCRIPT)
machine = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(machine)


def test_weights_of_names_the_shipped_file_its_sha256_and_step_from_any_folder(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # the file is found through the planner, not the working folder
    weights = machine.weights_of("pomo-field")
    assert weights == {
        "file": "planner/pomo/checkpoints/field/model.pt",
        "sha256": hashlib.sha256(SHIPPED_FIELD.read_bytes()).hexdigest(),
        "step": int(torch.load(SHIPPED_FIELD, weights_only=True)["step"]),
    }
    assert machine.weights_of("lkh") is None
