"""Planner names -> classes. ``planner.get(name, **params)`` builds one.

Planners register here in one place so the CLI, the benchmarks and the tests
(which are parametrised over every registered name) see the same set. The
pointer networks are registered by module path and imported on first use, so
torch loads only when one of them is asked for.

Planners of other installed packages join through the ``safpick.planners``
entry-point group (``name = "module:Class"``, the class a
:class:`~planner.base.CyclePlanner` whose ``name`` is the entry point's). They
are found from the installed metadata in every process, so the CLI, spawned
sweep workers and Ray workers all see them, and imported on first use.

The pointer networks need torch, which comes with the ``learned`` extra; asked
for without it, they are a one-line error naming the extra (:func:`missing_extra`).
"""

from __future__ import annotations

import dataclasses
import functools
import importlib
import importlib.util
from importlib import metadata
from typing import Any

from safpick.planner.aco import ACOPlanner
from safpick.planner.base import CyclePlanner
from safpick.planner.construct import CheapestInsertionPlanner, GreedyEdgePlanner, NearestNeighbourPlanner
from safpick.planner.exact import ExactPlanner
from safpick.planner.lkh import LKHPlanner
from safpick.planner.local_search import LocalSearchPlanner, TwoOptPlanner
from safpick.planner.nsga import NSGAPlanner
from safpick.planner.ortools import ORToolsPlanner
from safpick.planner.pso import PSOPlanner

ENTRY_POINT_GROUP = "safpick.planners"

_PLANNERS: dict[str, type[CyclePlanner]] = {}
_LAZY: dict[str, str] = {
    "ptrnet": "safpick.planner.ptrnet.infer:PtrNetPlanner",
    "ac-rl-ptrnet": "safpick.planner.ptrnet.infer:ACRLPtrNetPlanner",
    "pomo-cube40": "safpick.planner.pomo.infer:PomoPlanner",
    "pomo-field": "safpick.planner.pomo.infer:PomoFieldPlanner",
    "pomo-field-time": "safpick.planner.pomo.infer:PomoFieldTimePlanner",
}
_NEEDS: dict[str, tuple[str, ...]] = {
    name: ("torch", "rl4co") for name in ("pomo-cube40", "pomo-field", "pomo-field-time")
}
"""What each learned planner imports beyond torch (the pointer networks need torch only)."""


LEARNED_EXTRA_HINT = "pip install 'safpick[learned]'"
"""How to get torch for the pointer networks: the CPU build of the version the models were made with."""


def learned_planners_installed(needs: tuple[str, ...] = ("torch",)) -> bool:
    """Whether the packages a learned planner ``needs`` can be imported: torch for the pointer
    networks, torch and rl4co for the attention model (:data:`_NEEDS`)."""
    try:
        return all(importlib.util.find_spec(name) is not None for name in needs)
    except (ImportError, ValueError):  # a finder that refuses it, or a half-imported torch
        return False


def missing_extra(name: str) -> str | None:
    """One line naming the extra a planner needs and how to install it, or None when it can load."""
    needs = _NEEDS.get(name, ("torch",))
    if name in _LAZY and name not in _PLANNERS and not learned_planners_installed(needs):
        return (
            f"planner '{name}' needs {' and '.join(needs)}, safpick's 'learned' extra: {LEARNED_EXTRA_HINT}"
        )
    return None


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


def _package(entry: metadata.EntryPoint) -> str:
    """The installed package an entry point comes from (its target where metadata does not say)."""
    return entry.dist.name if entry.dist else entry.value


@functools.cache
def _plugins() -> dict[str, metadata.EntryPoint]:
    """Planners other installed packages declare, by name (read once per process)."""
    found: dict[str, metadata.EntryPoint] = {}
    for entry in metadata.entry_points(group=ENTRY_POINT_GROUP):
        where = _package(entry)
        if entry.name in _BUILTIN or entry.name in _LAZY:
            raise ValueError(f"planner '{entry.name}' of package {where}: the name is safpick's own")
        if entry.name in found:
            raise ValueError(f"planner '{entry.name}' is declared by two installed packages")
        found[entry.name] = entry
    return found


_BUILTIN = frozenset(_PLANNERS)
"""safpick's own planners; an installed package may not take their names."""


def available() -> list[str]:
    """Every planner name: the built-in ones, the pointer networks, then installed packages' planners."""
    builtin = [name for name in _PLANNERS if name in _BUILTIN]
    plugins = [name for name in _plugins() if name not in builtin]
    registered = [name for name in _PLANNERS if name not in _BUILTIN and name not in _LAZY]
    return [*builtin, *_LAZY, *plugins, *[n for n in registered if n not in plugins]]


def planner_class(name: str) -> type[CyclePlanner]:
    """The class registered as ``name``, importing a lazily registered or an installed package's one."""
    if name not in _PLANNERS and name in _LAZY:
        if (missing := missing_extra(name)) is not None:
            raise ValueError(missing)
        module, attr = _LAZY[name].split(":")
        _PLANNERS[name] = _checked(getattr(importlib.import_module(module), attr), name, _LAZY[name])
    if name not in _PLANNERS and name in _plugins():
        entry = _plugins()[name]
        try:
            cls = entry.load()
        except Exception as exc:  # a broken plugin: say which package, whatever it raised
            where = _package(entry)
            raise ValueError(
                f"planner '{name}' of package {where} ({entry.value}) cannot be loaded: "
                f"{type(exc).__name__}: {exc}"
            ) from None
        _PLANNERS[name] = _checked(cls, name, entry.value)
    try:
        return _PLANNERS[name]
    except KeyError:
        raise ValueError(f"unknown planner '{name}' (known: {', '.join(available())})") from None


def _checked(cls: object, name: str, where: str) -> type[CyclePlanner]:
    """A registered class really is a planner of that name, with parameters that all have defaults."""
    if not (isinstance(cls, type) and issubclass(cls, CyclePlanner)):
        raise ValueError(f"planner '{name}' ({where}) is not a planner.base.CyclePlanner subclass")
    if cls.name != name:
        raise ValueError(f"planner '{name}' ({where}) calls itself {cls.name!r}")
    params = cls.Params
    if not (isinstance(params, type) and dataclasses.is_dataclass(params)):
        raise ValueError(f"planner '{name}' ({where}): its Params must be a dataclass")
    missing = [
        f.name
        for f in dataclasses.fields(params)
        if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
    ]
    if missing:
        raise ValueError(f"planner '{name}' ({where}): parameter {missing[0]} needs a default")
    return cls


def _lazy_about(name: str) -> tuple[str, type] | None:
    """A pointer network's description and parameters, from a module that needs no torch."""
    if name not in _LAZY or name in _PLANNERS:
        return None
    from safpick.planner.pomo import params as pomo
    from safpick.planner.ptrnet import params

    about = {
        "ptrnet": (params.PTRNET_ABOUT, params.PtrNetParams),
        "ac-rl-ptrnet": (params.AC_RL_PTRNET_ABOUT, params.ACRLPtrNetParams),
        "pomo-cube40": (pomo.POMO_CUBE40_ABOUT, pomo.PomoParams),
        "pomo-field": (pomo.POMO_FIELD_ABOUT, pomo.PomoFieldParams),
        "pomo-field-time": (pomo.POMO_FIELD_TIME_ABOUT, pomo.PomoFieldTimeParams),
    }
    return about[name]  # a lazy planner without an entry here is a KeyError, not another's text


def describe(name: str) -> str:
    """First line of the planner's docstring."""
    lazy = _lazy_about(name)
    doc = (lazy[0] if lazy else planner_class(name).__doc__ or "").strip()
    return doc.splitlines()[0] if doc else ""


def parameters(name: str) -> dict[str, Any]:
    """The planner's parameters with their defaults (``name[key=value]`` sets them)."""
    lazy = _lazy_about(name)
    params = lazy[1] if lazy else planner_class(name).Params
    return {f.name: getattr(params(), f.name) for f in dataclasses.fields(params)}


def get(name: str, **params: Any) -> CyclePlanner:
    """A planner by name; an unknown name or parameter lists what is known."""
    return planner_class(name)(**params)
