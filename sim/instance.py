"""The sequencing problem at one chassis stop, as a :class:`planner.PickInstance`.

Points are the reachable heads at the stop in the arm frame (metres). Field
scenarios start and end at the arm's home pose (TCP at the top centre of the
workspace); the paper's scenarios are closed tours without home, as the paper
scores them (Tables 7-8).

The objective says what a planner minimises: straight-line length
(``euclidean``), squared length (the paper's Eq. 6), or the motion model's
predicted time (``time``: a cost matrix, always from and back to home, since
the arm's moves start there). ``plan``, ``run`` and ``trial`` all build their
instance here.

:func:`assess_plan` is what ``safpick plan`` reports about a planned stop: the
optimum proven by the exact solver (small stops only), the gap to it, and
lengths in the paper's units for the paper's scenarios.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

import planner
from planner import PickInstance, PlanResult
from sim.field import Field, Stop, UnitCubeMapping, heads_in_arm_frame
from sim.motion import planning_time_matrix
from sim.scenario import Scenario

OBJECTIVES = ("euclidean", "squared", "time")
COST_UNITS = {"euclidean": "m", "squared": "m^2", "time": "s"}
"""The unit of a cost under each objective (``time`` is the motion model's predicted seconds)."""
MAX_OPTIMUM_N = 80
"""The optimum is proven for the gap only up to this many heads: beyond, the exact solver is hopeless."""


@dataclass(frozen=True)
class StopProblem:
    instance: PickInstance
    heads: NDArray[np.int64]
    """Field head index of each instance point."""
    stop: Stop
    objective: str
    """One of :data:`OBJECTIVES` (the instance's own objective is ``matrix`` for ``time``)."""


def check_objective(objective: str) -> None:
    if objective not in OBJECTIVES:
        raise ValueError(f"unknown objective '{objective}' (known: {', '.join(OBJECTIVES)})")


def stop_problem(
    scenario: Scenario,
    field_: Field,
    stop: Stop,
    objective: str = "euclidean",
    with_home: bool | None = None,
    heads: NDArray[np.int64] | None = None,
    chassis_x: float | None = None,
) -> StopProblem:
    """The picks at ``stop``; ``with_home`` None means home for field scenarios only (always for ``time``).

    A trial passes the ``heads`` still to pick (default: every reachable one) and
    the measured ``chassis_x`` (default: the stop's nominal position).
    """
    check_objective(objective)
    heads = np.asarray(stop.reachable if heads is None else heads, dtype=np.int64)
    if len(heads) == 0:
        raise ValueError(f"stop {stop.index} has no reachable heads to sequence")
    if objective == "time":
        with_home = True
    elif with_home is None:
        with_home = scenario.paper_mapping is None
    x = stop.chassis_x if chassis_x is None else chassis_x
    points = heads_in_arm_frame(field_, x, scenario.chassis.mount_height)[heads]
    home = scenario.robot.home_tcp if with_home else None
    name = f"{scenario.name}/stop{stop.index}"
    if objective == "time":
        matrix = planning_time_matrix(points, home, scenario.motion)
        instance = PickInstance(
            points, home=home, objective="matrix", cost_matrix=matrix, name=name + "/time"
        )
    else:
        instance = PickInstance(points, home=home, closed=True, objective=objective, name=name)
    return StopProblem(instance=instance, heads=heads, stop=stop, objective=objective)


OptimumStatus = Literal["proven", "skipped", "too-many-heads", "not-proven"]
"""What became of the proof: done, not asked for (no time), not tried (too big), or out of time."""


@dataclass(frozen=True)
class PlannedStop:
    """A stop's plan with the proven optimum (if any) and, for the paper's scenarios, paper units."""

    scenario: str
    problem: StopProblem
    result: PlanResult
    mapping: UnitCubeMapping | None
    """The paper's unit-cube mapping (None for field scenarios)."""
    optimum: float | None
    """The optimal cost, when the exact solver proved it."""
    optimum_status: OptimumStatus
    optimum_time_s: float
    """Time the exact solver was given."""

    @property
    def tour(self) -> NDArray[np.int64]:
        """Field head indices in picking order."""
        return self.problem.heads[self.result.tour.order]

    @property
    def tour_labels(self) -> NDArray[np.int64] | None:
        """The paper's 1-based head labels in picking order (paper scenarios only)."""
        return self.tour + 1 if self.mapping is not None else None

    @property
    def cost_unit(self) -> str:
        return COST_UNITS[self.problem.objective]

    @property
    def in_paper_units(self) -> bool:
        """Costs convert to the paper's units: a paper scenario, and a length (not seconds)."""
        return self.mapping is not None and self.problem.objective != "time"

    def to_paper(self, value: float | None) -> float | None:
        """``value`` (a cost of this plan's objective) in the paper's units; None where none apply."""
        if not self.in_paper_units or value is None:
            return None
        if self.problem.objective == "squared":
            return self.mapping.squared_length_to_paper(value)
        return self.mapping.length_to_paper(value)

    @property
    def gap(self) -> float | None:
        """Relative excess of the plan's cost over the proven optimum (None without a proof)."""
        if self.optimum is None:
            return None
        if self.optimum > 0:
            return self.result.cost / self.optimum - 1.0
        return 0.0 if self.result.cost == 0 else float("inf")

    def to_json(self) -> dict:
        """The dict ``safpick plan --json`` writes."""
        result = self.result
        labels = self.tour_labels
        payload = {
            "scenario": self.scenario,
            "stop": self.problem.stop.index,
            "objective": self.problem.objective,
            "home": self.problem.instance.has_home,
            "planner": result.planner,
            "params": result.params,
            "seed": result.seed,
            "tour": [int(h) for h in self.tour],
            "tour_labels": [int(h) for h in labels] if labels is not None else None,
            "cost": result.cost,
            "cost_unit": self.cost_unit,
            "cost_paper_units": self.to_paper(result.cost),
            "optimal_cost": self.optimum,
            "optimal_cost_paper_units": self.to_paper(self.optimum),
            "gap": self.gap,
            "planning_time_s": result.planning_time_s,
            "evaluations": result.evaluations,
            "iterations": result.iterations,
        }
        if "front" in result.extra:
            payload["pareto_front"] = result.extra["front"]
        return payload


def prove_optimum(instance: PickInstance, time_limit: float) -> tuple[float | None, OptimumStatus]:
    """The optimal cost by the exact solver within ``time_limit`` s, and what became of the proof."""
    if time_limit <= 0:
        return None, "skipped"
    if instance.n > MAX_OPTIMUM_N:
        return None, "too-many-heads"
    proof = planner.get("exact", time_limit=time_limit).solve(instance)
    return (proof.cost, "proven") if proof.optimal else (None, "not-proven")


def assess_plan(
    scenario: Scenario, problem: StopProblem, result: PlanResult, optimum_time: float
) -> PlannedStop:
    """``result`` for ``problem`` with its optimum proven (given ``optimum_time`` s) where it can be."""
    optimum, status = prove_optimum(problem.instance, optimum_time)
    return PlannedStop(
        scenario=scenario.name,
        problem=problem,
        result=result,
        mapping=scenario.paper_mapping,
        optimum=optimum,
        optimum_status=status,
        optimum_time_s=optimum_time,
    )
