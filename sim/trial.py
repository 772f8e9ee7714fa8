"""Picking runs: one chassis stop planned and executed in the physics.

:func:`run_stop` is the unit a field trial repeats along a row: build the cell
around the stop, form the instance of its reachable heads, plan with a
registered planner (on length, squared length or predicted motion time),
execute in MuJoCo and optionally write a Rerun replay.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

import planner as planner_pkg
from planner import PickInstance, PlanResult, ProgressCallback
from sim.cell import Cell, build_cell, make_field, make_stops, stop_window
from sim.execute import ExecutionResult, execute_sequence
from sim.field import Field, Stop
from sim.instance import home_tcp, stop_problem
from sim.motion import time_cost_matrix
from sim.scenario import Scenario

OBJECTIVES = ("euclidean", "squared", "time")


@dataclass(frozen=True)
class StopRun:
    scenario: str
    stop: Stop
    plan: PlanResult
    execution: ExecutionResult
    objective: str
    cell: Cell
    instance: PickInstance
    heads: np.ndarray
    wall_time_s: float
    """Everything: cell build, planning, trajectory, physics (not the replay)."""
    replay: Path | None = None
    replay_time_s: float = 0.0
    """Writing the replay, if one was asked for."""

    @property
    def real_time_factor(self) -> float:
        return self.execution.executed_time_s / self.wall_time_s if self.wall_time_s else float("nan")


def planning_instance(
    scenario: Scenario, field_: Field, stop: Stop, objective: str, with_home: bool | None = None
) -> tuple[PickInstance, np.ndarray]:
    """The instance to plan on: geometric objectives as they are, ``time`` over the motion model."""
    if objective not in OBJECTIVES:
        raise ValueError(f"objective must be one of {OBJECTIVES}, got {objective!r}")
    geometric = "euclidean" if objective == "time" else objective
    problem = stop_problem(
        scenario, field_, stop, geometric, with_home=True if objective == "time" else with_home
    )
    instance = problem.instance
    if objective == "time":
        matrix = time_cost_matrix(instance.points, home_tcp(scenario), scenario.motion)
        instance = PickInstance(
            instance.points,
            home=instance.home,
            objective="matrix",
            cost_matrix=matrix,
            name=instance.name + "/time",
        )
    return instance, problem.heads


def run_stop(
    scenario: Scenario,
    stop_index: int,
    planner: str,
    params: dict[str, Any] | None = None,
    *,
    seed: int = 0,
    objective: str = "euclidean",
    field_: Field | None = None,
    replay: Path | str | None = None,
    callback: ProgressCallback | None = None,
) -> StopRun:
    """Plan and execute one stop; the field is sampled from the scenario's seed unless given."""
    start = time.perf_counter()
    field_ = field_ if field_ is not None else make_field(scenario)
    stops = make_stops(scenario, field_)
    if not 0 <= stop_index < len(stops):
        raise ValueError(f"stop {stop_index}: the scenario has stops 0..{len(stops) - 1}")
    stop = stops[stop_index]
    solver = planner_pkg.get(planner, **(params or {}))
    instance, heads = planning_instance(scenario, field_, stop, objective, with_home=True)
    window = None if scenario.is_explicit else stop_window(scenario, stop)
    cell = build_cell(scenario, field_, crop_window=window, context=False, touch_sensors=True)
    plan = solver.solve(instance, seed=seed, callback=callback)
    execution = execute_sequence(
        cell,
        instance.points,
        plan.tour.order,
        chassis_x=stop.chassis_x,
        head_ids=heads,
        planner=planner,
        planning_time_s=plan.planning_time_s,
        record_every=1 / 50 if replay is not None else None,
    )
    if stop.unreachable_heads:
        # Heads over the footprint that the stop's reach check already ruled out.
        execution = dataclasses.replace(
            execution, unreachable=[*stop.unreachable_heads, *execution.unreachable]
        )
    wall = time.perf_counter() - start
    written = None
    replay_start = time.perf_counter()
    if replay is not None and execution.trace:
        from sim.record import record_run

        base = np.array([stop.chassis_x, 0.0, scenario.chassis.mount_height])
        written = record_run(
            replay,
            cell,
            execution,
            instance.points + base,
            stop.chassis_x,
            recording_id=f"{scenario.name}-stop{stop.index}-{planner}-seed{seed}",
        )
    return StopRun(
        scenario=scenario.name,
        stop=stop,
        plan=plan,
        execution=execution,
        objective=objective,
        cell=cell,
        instance=instance,
        heads=heads,
        wall_time_s=wall,
        replay=written,
        replay_time_s=time.perf_counter() - replay_start if written else 0.0,
    )
