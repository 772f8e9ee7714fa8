"""Planner names -> classes. ``planner.get(name, **params)`` builds one.

Planners register here in one place so the CLI, the benchmarks and the tests
(which are parametrised over every registered name) see the same set. The
pointer networks are registered by module path and imported on first use, so
torch loads only when one of them is asked for.
"""

from __future__ import annotations

import importlib
from typing import Any

from planner.aco import ACOPlanner
from planner.base import CyclePlanner
from planner.construct import CheapestInsertionPlanner, GreedyEdgePlanner, NearestNeighbourPlanner
from planner.exact import ExactPlanner
from planner.lkh import LKHPlanner
from planner.local_search import LocalSearchPlanner, TwoOptPlanner
from planner.nsga import NSGAPlanner
from planner.ortools import ORToolsPlanner
from planner.pso import PSOPlanner

_PLANNERS: dict[str, type[CyclePlanner]] = {}
_LAZY: dict[str, str] = {
    "ptrnet": "planner.ptrnet.infer:PtrNetPlanner",
    "ac-rl-ptrnet": "planner.ptrnet.infer:ACRLPtrNetPlanner",
}


def register(cls: type[CyclePlanner]) -> type[CyclePlanner]:
    if not cls.name or (cls.name in _PLANNERS and _PLANNERS[cls.name] is not cls):
        raise ValueError(f"planner name {cls.name!r} is empty or taken")
    _PLANNERS[cls.name] = cls
    return cls


for _cls in (
    NearestNeighbourPlanner,
    GreedyEdgePlanner,
    CheapestInsertionPlanner,
    TwoOptPlanner,
    LocalSearchPlanner,
    LKHPlanner,
    ORToolsPlanner,
    ExactPlanner,
    PSOPlanner,
    ACOPlanner,
    NSGAPlanner,
):
    register(_cls)


def available() -> list[str]:
    return [name for name in _PLANNERS if name not in _LAZY] + list(_LAZY)


def planner_class(name: str) -> type[CyclePlanner]:
    """The class registered as ``name``, importing a lazily registered one."""
    if name not in _PLANNERS and name in _LAZY:
        module, attr = _LAZY[name].split(":")
        cls = getattr(importlib.import_module(module), attr)
        if cls.name != name:
            raise RuntimeError(f"{_LAZY[name]} is named {cls.name!r}, registered as {name!r}")
        _PLANNERS[name] = cls
    try:
        return _PLANNERS[name]
    except KeyError:
        raise ValueError(f"unknown planner '{name}' (known: {', '.join(available())})") from None


def describe(name: str) -> str:
    """First line of the planner's docstring."""
    doc = (planner_class(name).__doc__ or "").strip()
    return doc.splitlines()[0] if doc else ""


def get(name: str, **params: Any) -> CyclePlanner:
    """A planner by name; an unknown name or parameter lists what is known."""
    return planner_class(name)(**params)
