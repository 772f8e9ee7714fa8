"""Picking runs in the physics: one chassis stop, or a field trial along rows of stops.

:func:`run_stop` plans and executes one stop: build the cell around it, form
the instance of its reachable heads, plan with a registered planner (on length,
squared length or predicted motion time), execute in MuJoCo and optionally
write a Rerun replay.

:func:`run_trial` is the field trial: per row, the chassis starts at the first
stop and drives from stop to stop in the physics (:meth:`Executor.drive`); at
each, the heads in reach that are not picked yet are planned from the measured
chassis position and executed. Every head of the worked rows ends up picked,
missed (with the physics' reason) or unreachable (with the reach test's). Time
is the robot's: driving plus picking, plus a headland turn between rows;
planning time is measured on the computer's clock and reported beside it.
"""

from __future__ import annotations

import dataclasses
import time
import typing
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

import planner as planner_pkg
from planner import PickInstance, PlanResult, ProgressCallback
from planner.types import closed_tour_length
from sim.cell import Cell, build_cell, make_field, make_stops, stop_window
from sim.execute import ExecutionResult, Executor, execute_sequence
from sim.field import Field, Stop
from sim.instance import stop_problem
from sim.motion import Limits
from sim.scenario import Scenario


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
    problem = stop_problem(scenario, field_, stop, objective, with_home=True)
    instance, heads = problem.instance, problem.heads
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


# -- field trials: the chassis works along rows, stop after stop ---------------------------------


@dataclass(frozen=True)
class StopOutcome:
    """What happened at one stop of a trial (plain numbers, one row of results.csv)."""

    row: int
    stop: int
    chassis_x: float
    """Measured chassis position while picking (m)."""
    heads: int
    """Heads sequenced here: reachable and not picked at an earlier stop."""
    picked: int
    missed: int
    """Sequenced heads the physics did not pick here (a later stop may still pick them)."""
    skipped: int
    """Sequenced heads the executor's reach check refused (approach point out of reach)."""
    tour_length_m: float
    """Planned closed tour from home through the heads, straight-line length (m)."""
    tour_cost: float
    """The planner's objective value: m, m^2, or for ``time`` s (see motion.planning_time_matrix)."""
    predicted_time_s: float
    picking_time_s: float
    """Executed in the physics, from arrival at the stop to the arm back home."""
    driving_time_s: float
    """Executed driving from the previous stop, settle included."""
    planning_time_s: float
    path_length_m: float
    """Executed TCP path of the picks in the arm frame (m)."""
    collateral_contacts: int
    """Onsets of arm contact with crop other than the head being picked, drive included."""
    energy_j: float
    """Shoulder actuators' mechanical work (J), arm weight excluded, the hold during the drive included."""
    drive_energy_j: float
    """Chassis drive work (J)."""
    max_tracking_error_mm: float
    """Of the picks (the drive's sway at home is far smaller)."""
    diverged: str = ""

    WALL_CLOCK: typing.ClassVar[tuple[str, ...]] = ("planning_time_s",)
    """Fields measured on the computer's clock; everything else is the same for the same seed."""


@dataclass(frozen=True)
class TrialResult:
    scenario: str
    planner: str
    objective: str
    seed: int
    stops: list[StopOutcome]
    heads: dict[int, dict[str, object]]
    """Every head of the worked rows: ``{"row", "status": picked|missed|unreachable, "reason", "stop"}``,
    keyed by ``row * HEAD_KEY + head index``."""
    row_change_time_s: float
    wall_time_s: float
    stop_runs: list[dict[str, object]] = dataclasses.field(default_factory=list, repr=False)
    """Per stop, for replays: the cell, the execution and the sequenced heads (kept when asked)."""

    def totals(self) -> dict[str, float]:
        picked = sum(s.picked for s in self.stops)
        picking = sum(s.picking_time_s for s in self.stops)
        driving = sum(s.driving_time_s for s in self.stops) + self.row_change_time_s
        status = [h["status"] for h in self.heads.values()]
        total = picking + driving
        return {
            "heads": len(self.heads),
            "picked": picked,
            "missed": status.count("missed"),
            "unreachable": status.count("unreachable"),
            "picking_time_s": picking,
            "driving_time_s": driving,
            "executed_time_s": total,
            "heads_per_hour": 3600.0 * picked / total if total > 0 else 0.0,
            "planning_time_s": sum(s.planning_time_s for s in self.stops),
            "path_length_m": sum(s.path_length_m for s in self.stops),
            "tour_length_m": sum(s.tour_length_m for s in self.stops),
            "predicted_time_s": sum(s.predicted_time_s for s in self.stops),
            "collateral_contacts": sum(s.collateral_contacts for s in self.stops),
            "energy_j": sum(s.energy_j + s.drive_energy_j for s in self.stops),
        }


HEAD_KEY = 1_000_000
"""Heads of row r are keyed ``r * HEAD_KEY + index`` in :attr:`TrialResult.heads`."""


def row_field(scenario: Scenario, row: int) -> Field:
    """Row 0 is the scenario's field (as ``safpick scene`` shows it); row r > 0 its own sample."""
    if row == 0 or scenario.is_explicit:
        return make_field(scenario)
    from sim.field import sample_field

    return sample_field(scenario.field, np.random.default_rng([scenario.seed, row]))


def run_trial(
    scenario: Scenario,
    planner: str,
    params: dict[str, Any] | None = None,
    *,
    seed: int = 0,
    objective: str = "euclidean",
    keep_runs: bool = False,
    progress: typing.Callable[[int, int], None] | None = None,
) -> TrialResult:
    """Work ``scenario.trial.rows`` rows: at every stop drive there, plan the heads still in reach, pick.

    The field comes from the scenario's seed; ``seed`` seeds the planner. Each
    row starts with the chassis at its first stop, the arm at home; from there
    the robot's state carries from stop to stop (each stop has its own cell,
    cropped to the plants around it). At a stop the instance is the heads that
    pass the reach test from the nominal stop position and are not picked yet,
    in the arm frame of the measured chassis position (the executor checks
    reach again on those coordinates); a head the physics missed stays eligible
    at later stops. ``progress(done, total)`` is called after every stop.
    ``keep_runs`` keeps each stop's cell, execution and trace for a replay.
    """
    if scenario.is_explicit:
        raise ValueError(
            f"scenario '{scenario.name}' is a fixed head list for one stop, not a field to trial"
        )
    start = time.perf_counter()
    solver = planner_pkg.get(planner, **(params or {}))
    tc = scenario.trial
    limits = Limits(tc.drive_speed, tc.drive_acceleration, tc.drive_jerk)
    fields = [row_field(scenario, r) for r in range(tc.rows)]
    stops_per_row = [make_stops(scenario, f) for f in fields]
    total = sum(len(s) for s in stops_per_row)
    outcomes: list[StopOutcome] = []
    heads: dict[int, dict[str, object]] = {}
    stop_runs: list[dict[str, object]] = []
    done = 0
    for row, (field_, stops) in enumerate(zip(fields, stops_per_row, strict=True)):
        row_state = _RowState()
        for stop in stops:
            outcome, run = _work_stop(
                scenario, field_, stop, row_state, solver, seed, objective, limits, row, keep_runs
            )
            outcomes.append(outcome)
            if run is not None:
                stop_runs.append(run)
            done += 1
            if progress is not None:
                progress(done, total)
        heads.update(_head_accounts(field_, stops, row_state, row))
    return TrialResult(
        scenario=scenario.name,
        planner=planner,
        objective=objective,
        seed=seed,
        stops=outcomes,
        heads=heads,
        row_change_time_s=tc.row_change_time * (tc.rows - 1),
        wall_time_s=time.perf_counter() - start,
        stop_runs=stop_runs,
    )


@dataclass
class _RowState:
    """What a row's stops hand on to each other."""

    picked: set[int] = dataclasses.field(default_factory=set)
    attempts: dict[int, tuple[str, int]] = dataclasses.field(default_factory=dict)
    """Head -> (reason, stop) of its last attempt in the physics."""
    skips: dict[int, tuple[str, int]] = dataclasses.field(default_factory=dict)
    """Head -> (reason, stop) of the first time it was sequenced but not attempted."""
    robot: dict[str, np.ndarray] | None = None
    """The robot's state at the end of the last stop; None at the row's start (or after a divergence)."""
    x: float | None = None


def _work_stop(
    scenario: Scenario,
    field_: Field,
    stop: Stop,
    state: _RowState,
    solver: planner_pkg.base.CyclePlanner,
    seed: int,
    objective: str,
    limits: Limits,
    row: int,
    keep_run: bool,
) -> tuple[StopOutcome, dict[str, object] | None]:
    tc = scenario.trial
    x_from = stop.chassis_x if state.x is None else state.x
    low, high = stop_window(scenario, stop)
    reach = stop.chassis_x - low
    window = (min(x_from, stop.chassis_x) - reach, max(high, x_from + reach))
    cell = build_cell(scenario, field_, crop_window=window, context=False, touch_sensors=True)
    executor = Executor(cell, x_from, 1 / 50 if keep_run else None, start_state=state.robot)
    executor.mark_picked_heads(np.array(sorted(state.picked), dtype=np.int64))
    arrived = executor.drive(stop.chassis_x, limits, tc.arrive_tolerance, tc.arrive_speed, tc.arrive_timeout)
    x_now = float(executor.data.qpos[cell.handles.chassis_qpos])
    eligible = np.array([h for h in stop.reachable if int(h) not in state.picked], dtype=np.int64)
    problem = ""
    if executor.diverged:
        problem = f"the simulation diverged during the drive: {executor.diverged}"
    elif not arrived:
        problem = "the chassis did not settle at the stop"
    outcome = dict(
        row=row,
        stop=stop.index,
        chassis_x=x_now,
        heads=0,
        picked=0,
        missed=0,
        skipped=0,
        tour_length_m=0.0,
        tour_cost=0.0,
        predicted_time_s=0.0,
        picking_time_s=0.0,
        driving_time_s=executor.drive_steps * executor.dt,
        planning_time_s=0.0,
        path_length_m=0.0,
        collateral_contacts=executor.drive_collateral,
        energy_j=executor.drive_arm_energy,
        drive_energy_j=executor.drive_energy,
        max_tracking_error_mm=0.0,
        diverged=problem,
    )
    execution = None
    if len(eligible) and not problem:
        problem = stop_problem(
            scenario, field_, stop, objective, with_home=True, heads=eligible, chassis_x=x_now
        )
        instance, heads = problem.instance, problem.heads
        plan = solver.solve(instance, seed=seed)
        execution = execute_sequence(
            cell,
            instance.points,
            plan.tour.order,
            head_ids=heads,
            planner=solver.name,
            planning_time_s=plan.planning_time_s,
            executor=executor,
        )
        for pick in execution.picks:
            if pick.picked:
                state.picked.add(pick.head)
            state.attempts[pick.head] = (pick.reason, stop.index)
        for skip in execution.unreachable:
            state.skips.setdefault(int(skip["head"]), (str(skip["reason"]), stop.index))
        outcome.update(
            heads=len(heads),
            picked=execution.picked,
            missed=execution.missed,
            skipped=len(execution.unreachable),
            tour_length_m=closed_tour_length(instance.points, plan.tour.order, instance.home),
            tour_cost=plan.cost,
            predicted_time_s=execution.predicted_time_s,
            picking_time_s=execution.executed_time_s,
            planning_time_s=plan.planning_time_s,
            path_length_m=execution.path_length_m,
            collateral_contacts=executor.drive_collateral + execution.collateral_contacts,
            energy_j=executor.drive_arm_energy + execution.energy_j,
            max_tracking_error_mm=execution.max_tracking_error_mm,
            diverged=execution.diverged or "",
        )
    elif problem:
        for h in eligible:
            state.skips.setdefault(int(h), (f"not tried: {problem}", stop.index))
    # The next stop starts from here, unless the physics failed: then from a fresh robot at this stop.
    state.x = x_now if not outcome["diverged"] else stop.chassis_x
    state.robot = executor.robot_state() if not outcome["diverged"] else None
    run = None
    if keep_run:
        run = {
            "cell": cell,
            "execution": execution,
            "trace": execution.trace if execution is not None else executor.recorder.trace(),
            "points": instance.points if execution is not None else None,
            "row": row,
            "stop": stop,
        }
    return StopOutcome(**outcome), run


def _head_accounts(
    field_: Field, stops: list[Stop], state: _RowState, row: int
) -> dict[int, dict[str, object]]:
    """Every worked-row head once: picked; missed (the physics' last reason); unreachable (why not tried)."""
    why_not: dict[int, tuple[str, int]] = {}
    for stop in stops:
        for entry in stop.unreachable_heads:
            why_not.setdefault(int(entry["head"]), (str(entry["reason"]), stop.index))
    accounts = {}
    for h in map(int, field_.worked_row_heads()):
        if h in state.picked:
            status, (reason, where) = "picked", state.attempts[h]
        elif h in state.attempts:
            status, (reason, where) = "missed", state.attempts[h]
        elif h in state.skips:
            status, (reason, where) = "unreachable", state.skips[h]
        else:
            status = "unreachable"
            reason, where = why_not.get(h, ("outside every stop's workspace footprint", -1))
        accounts[row * HEAD_KEY + h] = {
            "row": row,
            "head": h,
            "status": status,
            "reason": reason,
            "stop": where,
        }
    return accounts
