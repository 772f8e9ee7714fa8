"""The bench's own field stops as training and validation instances for the learned planners.

A pool holds, for many seeded fields of the field scenarios, every stop's sequencing problem as a
planner sees it: the home and the reachable heads in the arm frame (metres, home first, the node
order of the planners' cost matrix) and the time objective's matrix (:func:`sim.motion.
planning_time_matrix`: transfers less the shortest, home as node 0), grouped by node count so that
a training batch shares one size.

The time matrices use the Cartesian timing (closed form, about a millisecond a stop) whatever the
scenario's ``motion.timing``: the drive timing takes about a second a stop, too slow for the tens
of thousands a training run draws from. The two rank the transfers alike (Spearman 0.94-0.95 over
the entries of a stop of each field scenario, a one-off check while choosing), and a planner trained on one is
judged on the scenario's own timing (benchmarks/bench_learned_field.py). Field seeds for training
start at :data:`TRAINING_SEED_BASE`, held-out ones at :data:`HELD_OUT_SEED_BASE`, both far from the
seeds a trial runs (0, 1, ...), so no trial field is trained on.
"""

from __future__ import annotations

import dataclasses
import hashlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from safpick import planner
from safpick.planner.normalise import unit_cube_batch
from safpick.sim import scenario as scenario_files
from safpick.sim.atomic import atomic_path
from safpick.sim.cell import make_field, make_stops
from safpick.sim.instance import stop_problem
from safpick.sim.scenario import Scenario

TRAINING_SEED_BASE = 1_000_000
HELD_OUT_SEED_BASE = 2_000_000
POOL_SCENARIOS = ("field-yuhong1", "field-yunhong5")
"""The shipped field scenarios a pool is drawn from by default."""
POOL_FORMAT = "safpick-stop-pool/1"


@dataclass
class StopPool:
    """Stops grouped by node count n (home included): coordinates (k, n, 3) and time matrices
    (k, n, n), arm frame, metres and seconds."""

    coords: dict[int, NDArray[np.float32]] = field(default_factory=dict)
    time: dict[int, NDArray[np.float32]] = field(default_factory=dict)
    source: dict[int, NDArray[np.int64]] = field(default_factory=dict)
    """(k, 3): scenario index, field seed and stop index of each stop."""
    scenarios: tuple[str, ...] = ()
    fields: int = 0
    """Fields of each scenario it was drawn from, seeds ``seed_base`` on."""
    seed_base: int = 0
    key: str = ""
    """:func:`pool_key` of what it was drawn from ("" for scenarios other than the shipped pair)."""

    @property
    def stops(self) -> int:
        return sum(len(c) for c in self.coords.values())

    def save(self, path: Path) -> None:
        arrays = {
            f"{kind}_{n}": getattr(self, kind)[n]
            for kind in ("coords", "time", "source")
            for n in self.coords
        }
        arrays["scenarios"] = np.array(self.scenarios)
        arrays["fields"] = np.array([self.fields, self.seed_base])
        arrays["key"] = np.array(self.key)
        with atomic_path(Path(path)) as tmp, open(tmp, "wb") as handle:
            np.savez_compressed(handle, **arrays)

    @classmethod
    def load(cls, path: Path) -> StopPool:
        try:
            with np.load(Path(path), allow_pickle=False) as data:
                fields, seed_base = (int(v) for v in data["fields"])
                names = tuple(str(s) for s in data["scenarios"])
                pool = cls(scenarios=names, fields=fields, seed_base=seed_base, key=str(data["key"]))
                for name in data.files:
                    kind, _, n = name.rpartition("_")
                    if kind in ("coords", "time", "source"):
                        getattr(pool, kind)[int(n)] = data[name]
        except (OSError, ValueError, KeyError, EOFError) as exc:
            raise ValueError(f"{path}: not a stop pool ({type(exc).__name__})") from None
        if not (set(pool.coords) == set(pool.time) == set(pool.source)):
            raise ValueError(f"{path}: not a stop pool (sizes without their matrices or sources)")
        return pool


def build_pool(scenarios: list[Scenario], fields: int, seed_base: int, progress=None) -> StopPool:
    """Every stop with at least two reachable heads of ``fields`` seeded fields of each scenario
    (seeds ``seed_base`` on), first row; ``progress(done, total)`` after each field."""
    groups: dict[int, list[tuple[NDArray, NDArray, tuple[int, int, int]]]] = {}
    total = fields * len(scenarios)
    for which, scenario in enumerate(scenarios):
        cartesian = dataclasses.replace(
            scenario, motion=dataclasses.replace(scenario.motion, timing="cartesian")
        )
        for k in range(fields):
            seeded = cartesian.with_seed(seed_base + k)
            field_ = make_field(seeded)
            for stop in make_stops(seeded, field_):
                if len(stop.reachable) < 2:
                    continue
                instance = stop_problem(seeded, field_, stop, objective="time").instance
                coords = np.vstack([instance.home, instance.points])
                groups.setdefault(len(coords), []).append(
                    (coords, instance.cost_matrix, (which, seed_base + k, stop.index))
                )
            if progress is not None:
                progress(which * fields + k + 1, total)
    shipped = [s.name for s in scenarios] == list(POOL_SCENARIOS)
    key = pool_key(fields, seed_base) if shipped else ""
    pool = StopPool(scenarios=tuple(s.name for s in scenarios), fields=fields, seed_base=seed_base, key=key)
    for n in sorted(groups):
        coords, time, source = zip(*groups[n], strict=True)
        pool.coords[n] = np.stack(coords).astype(np.float32)
        pool.time[n] = np.stack(time).astype(np.float32)
        pool.source[n] = np.array(source, dtype=np.int64)
    return pool


def pool_scenarios() -> list[Scenario]:
    return [scenario_files.load(name) for name in POOL_SCENARIOS]


def pool_key(fields: int, seed_base: int) -> str:
    """What a pool is drawn from: the format, the scenario files' text (a changed scenario is a
    different pool), the number of fields and the first seed."""
    digest = hashlib.sha256(POOL_FORMAT.encode())
    for name in POOL_SCENARIOS:
        digest.update(scenario_files.read(name)[1].encode())
    return f"{POOL_FORMAT}:{digest.hexdigest()[:16]}:{fields}:{seed_base}"


def cached_key(path: Path) -> str | None:
    """The key of the pool cached at ``path`` (its one small member, not the stops), or None when
    there is none or it is not a pool."""
    try:
        with np.load(Path(path), allow_pickle=False) as data:
            return str(data["key"])
    except (OSError, ValueError, KeyError, EOFError):
        return None


def training_pool(fields: int, cache: Path, progress=None) -> StopPool:
    """The training stops of ``fields`` fields of each field scenario, read from ``cache`` when it
    holds that pool (it is deterministic: the same seeds and scenario files give the same stops),
    else built there; a cache that is damaged or of another pool is rebuilt."""
    key = pool_key(fields, TRAINING_SEED_BASE)
    if cache.exists():
        try:
            pool = StopPool.load(cache)
            if pool.key == key:
                return pool
        except ValueError:
            pass
    pool = build_pool(pool_scenarios(), fields, TRAINING_SEED_BASE, progress)
    pool.save(cache)
    return pool


def held_out_pool(stops: int) -> StopPool:
    """At least ``stops`` held-out stops (fields from HELD_OUT_SEED_BASE, every scenario alike)."""
    fields = 1
    while True:
        pool = build_pool(pool_scenarios(), fields, HELD_OUT_SEED_BASE)
        if pool.stops >= stops:
            return pool
        fields = max(fields + 1, int(np.ceil(fields * stops / max(pool.stops, 1))))


def reference_cost(pool: StopPool, objective: str) -> float:
    """LKH's mean cost over the pool's stops as the learned planners are scored on them: tour length
    in each stop's unit cube, or time (s) over its matrix."""
    solver = planner.get("lkh")
    costs = []
    for n, coords in pool.coords.items():
        unit = unit_cube_batch(coords.astype(np.float64))
        for k, nodes in enumerate(unit):
            if objective == "time":
                matrix = pool.time[n][k].astype(np.float64)
                instance = planner.PickInstance(
                    nodes[1:], home=nodes[0], objective="matrix", cost_matrix=matrix
                )
            else:
                instance = planner.PickInstance(nodes[1:], home=nodes[0])
            costs.append(solver.solve(instance, seed=0).cost)
    return float(np.mean(costs))
