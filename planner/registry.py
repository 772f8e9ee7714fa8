"""Planner names -> classes. ``planner.get(name, **params)`` builds one.

Planners register here in one place so the CLI, the benchmarks and the tests
(which are parametrised over every registered name) see the same set.
"""

from __future__ import annotations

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


def register(cls: type[CyclePlanner]) -> type[CyclePlanner]:
    if not cls.name or cls.name in _PLANNERS:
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
    return list(_PLANNERS)


def describe(name: str) -> str:
    """First line of the planner's docstring."""
    doc = (_PLANNERS[name].__doc__ or "").strip()
    return doc.splitlines()[0] if doc else ""


def get(name: str, **params: Any) -> CyclePlanner:
    """A planner by name; an unknown name or parameter lists what is known."""
    try:
        cls = _PLANNERS[name]
    except KeyError:
        raise ValueError(f"unknown planner '{name}' (known: {', '.join(_PLANNERS)})") from None
    return cls(**params)
