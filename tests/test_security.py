"""What a crafted file cannot do: run code when loaded as a checkpoint; and what the code never does
with a user's input (evaluate it, unpickle it, hand it to a shell)."""

from __future__ import annotations

import ast
import pickle
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SOURCES = sorted(
    p for folder in ("sim", "planner", "assets", "scenarios") for p in (ROOT / folder).rglob("*.py")
)


class _RunsCode:
    """Unpickling this calls ``Path.touch`` on the marker: what an attacker's checkpoint would do."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (Path.touch, (self.marker,))


def test_a_checkpoint_whose_unpickling_would_run_code_is_refused_without_running_it(tmp_path):
    import torch  # the learned extra; the test extras install it

    from safpick.planner.ptrnet.train import load_checkpoint

    marker = tmp_path / "the-code-ran"
    crafted = tmp_path / "model.pt"
    torch.save({"format": 1, "actor": _RunsCode(marker)}, crafted)  # torch pickles what it is given
    with pytest.raises(ValueError, match="not a readable checkpoint"):
        load_checkpoint(crafted)
    assert not marker.exists()
    with open(crafted, "wb") as handle:  # a plain pickle stream, not torch's zip, likewise
        pickle.dump(_RunsCode(marker), handle)
    with pytest.raises(ValueError, match="not a readable checkpoint"):
        load_checkpoint(crafted)
    assert not marker.exists()


def _owner(call: ast.Call) -> str:
    """``pickle`` of ``pickle.loads(...)``; empty for a bare name."""
    func = call.func
    return func.value.id if isinstance(func, ast.Attribute) and isinstance(func.value, ast.Name) else ""


def _name(call: ast.Call) -> str:
    func = call.func
    return func.id if isinstance(func, ast.Name) else func.attr if isinstance(func, ast.Attribute) else ""


def _keyword(call: ast.Call, key: str) -> object:
    return next((getattr(k.value, "value", None) for k in call.keywords if k.arg == key), None)


def test_no_eval_exec_unpickling_or_shell_in_the_package():
    assert SOURCES, "the package's sources were not found"
    offenders = []
    for path in SOURCES:
        for call in (n for n in ast.walk(ast.parse(path.read_text())) if isinstance(n, ast.Call)):
            name, owner, where = _name(call), _owner(call), f"{path.relative_to(ROOT)}:{call.lineno}"
            if isinstance(call.func, ast.Name) and name in ("eval", "exec"):
                offenders.append(f"{where}: {name}")
            if owner in ("pickle", "marshal", "dill", "cloudpickle") and name in ("load", "loads"):
                offenders.append(f"{where}: {owner}.{name}")
            if owner == "torch" and name == "load" and _keyword(call, "weights_only") is not True:
                offenders.append(f"{where}: torch.load without weights_only=True")
            if _keyword(call, "shell") is True:
                offenders.append(f"{where}: shell=True")
    assert not offenders, offenders
