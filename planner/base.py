"""What every planner shares: parameters, timing, trivial sizes, the result.

A planner subclasses :class:`CyclePlanner`, declares a frozen ``Params``
dataclass, and implements :meth:`CyclePlanner.solve_cycle` on the reduced
problem (a closed tour from node 0 over ``instance.cycle_matrix``; see
:mod:`planner.types`). :meth:`CyclePlanner.solve` does the rest the same way for
all of them: it times the call, answers instances of three nodes or fewer by
enumeration, maps the cycle back to a :class:`~planner.types.Tour`, and
recomputes the cost from the instance so a planner can never misreport it.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import time
import types
import typing
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from safpick.planner.budget import Work, check_work
from safpick.planner.types import PickInstance, PlanResult, ProgressCallback, cycle_cost


@dataclass(frozen=True)
class NoParams:
    """For planners without parameters."""


@dataclass
class CycleAnswer:
    """What :meth:`CyclePlanner.solve_cycle` returns."""

    cycle: NDArray[np.int64]
    evaluations: int = 0
    iterations: int = 0
    lower_bound: float | None = None
    optimal: bool = False
    extra: dict[str, Any] = dataclasses.field(default_factory=dict)


def _type_ok(value: Any, annotation: Any) -> bool:
    options = (
        typing.get_args(annotation)
        if typing.get_origin(annotation) in (types.UnionType, typing.Union)
        else (annotation,)
    )
    for option in options:
        if option is type(None) and value is None:
            return True
        if option is bool and isinstance(value, bool):
            return True
        if option is int and isinstance(value, int | np.integer) and not isinstance(value, bool):
            return True
        if option is float and isinstance(value, int | float | np.number) and not isinstance(value, bool):
            return True
        if option is str and isinstance(value, str):
            return True
    return False


def check_params(params_type: type, values: dict[str, Any], planner: str) -> Any:
    """Build ``params_type(**values)``; a bad key or type names the planner and the parameter."""
    hints = typing.get_type_hints(params_type)
    known = {f.name for f in dataclasses.fields(params_type)}
    for key, value in values.items():
        if key not in known:
            names = ", ".join(sorted(known)) or "none"
            raise ValueError(f"planner '{planner}' has no parameter '{key}' (known: {names})")
        if not _type_ok(value, hints[key]):
            hint = hints[key]
            expected = hint.__name__ if isinstance(hint, type) else str(hint).replace("typing.", "")
            raise ValueError(f"planner '{planner}': parameter {key} must be {expected}, got {value!r}")
        _check_magnitude(planner, key, value)
    return params_type(**values)


MAX_COUNT = 10**7
"""The largest count any planner parameter may take (runs, trials, evaluations, moves, rounds...):
beyond it the work would not finish on this machine (ACO's 20 000 evaluations take 5 s on a 241-head
row), and libraries below (LKH's C ints) overflow."""


def _check_magnitude(planner: str, key: str, value: Any) -> None:
    """Numbers every planner refuses, whatever its own rules: non-finite, or counts beyond MAX_COUNT."""
    if isinstance(value, bool) or not isinstance(value, int | float | np.number):
        return
    if isinstance(value, float | np.floating) and not math.isfinite(value):
        raise ValueError(f"planner '{planner}': parameter {key} must be finite, got {value!r}")
    if isinstance(value, int | np.integer) and abs(int(value)) > MAX_COUNT:
        raise ValueError(
            f"planner '{planner}': parameter {key} must lie within +-{MAX_COUNT:.0e}, got {value!r}"
        )


def enumerate_cycles(matrix: NDArray[np.float64]) -> tuple[NDArray[np.int64], float]:
    """The best closed tour from node 0 by enumeration; for tiny ``M`` only."""
    m = len(matrix)
    best, best_cost = None, float("inf")
    for rest in itertools.permutations(range(1, m)):
        cycle = np.array((0, *rest), dtype=np.int64)
        cost = cycle_cost(matrix, cycle)
        if cost < best_cost:
            best, best_cost = cycle, cost
    return best, best_cost


SMALLEST_SEARCHED = 4
"""The fewest cycle nodes a planner's own search sees; three or fewer are enumerated by solve()."""


class CyclePlanner:
    """Base class of the registered planners."""

    name: ClassVar[str] = ""
    Params: ClassVar[type] = NoParams

    def __init__(self, **params: Any) -> None:
        self.params = check_params(self.Params, params, self.name)
        # Work that does not grow with the stop (a population's size) is refused here, before a
        # trial starts; the rest when the stop's size is known, in solve().
        check_work(self.name, self.work(SMALLEST_SEARCHED), SMALLEST_SEARCHED, smallest=True)

    def work(self, nodes: int) -> Work:
        """What these parameters ask for on ``nodes`` cycle nodes (planner.budget); override where a
        parameter can make the work unbounded."""
        return Work()

    def solve_cycle(
        self,
        instance: PickInstance,
        rng: np.random.Generator,
        callback: ProgressCallback | None,
    ) -> CycleAnswer:
        raise NotImplementedError

    def solve(
        self, instance: PickInstance, *, seed: int = 0, callback: ProgressCallback | None = None
    ) -> PlanResult:
        if not isinstance(seed, int | np.integer) or seed < 0:
            raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
        start = time.perf_counter()
        matrix = instance.cycle_matrix
        if len(matrix) <= 3:
            cycle, _ = enumerate_cycles(matrix)
            answer = CycleAnswer(cycle=cycle, evaluations=2, optimal=True)
            answer.lower_bound = cycle_cost(matrix, cycle)
        else:
            check_work(self.name, self.work(len(matrix)), len(matrix))
            answer = self.solve_cycle(instance, np.random.default_rng(seed), callback)
        elapsed = time.perf_counter() - start
        tour = instance.tour_from_cycle(answer.cycle)
        cost = instance.cost(tour)
        if callback is not None:
            callback.on_progress(answer.iterations, answer.evaluations, cost)
        return PlanResult(
            planner=self.name,
            tour=tour,
            cost=cost,
            planning_time_s=elapsed,
            seed=int(seed),
            params=dataclasses.asdict(self.params),
            evaluations=answer.evaluations,
            iterations=answer.iterations,
            lower_bound=answer.lower_bound,
            optimal=answer.optimal,
            extra=answer.extra,
        )


class BestSoFar:
    """Tracks the best cost and forwards improvements to an optional callback."""

    def __init__(self, callback: ProgressCallback | None) -> None:
        self.callback = callback
        self.cost = float("inf")
        self.cycle: NDArray[np.int64] | None = None

    def offer(self, cycle: NDArray[np.int64], cost: float, iteration: int, evaluations: int) -> None:
        if cost < self.cost:
            self.cost = cost
            self.cycle = np.array(cycle, dtype=np.int64)
        if self.callback is not None:
            self.callback.on_progress(iteration, evaluations, self.cost)
