"""Picking runs in the physics: one chassis stop, or a field trial along rows of stops.

:func:`run_stop` plans and executes one stop: build the cell around it, form
the instance of its reachable heads, plan with a registered planner (on length,
squared length or predicted motion time) and execute in MuJoCo.

:func:`run_trial` is the field trial: per row, the chassis starts at the first
stop and drives from stop to stop in the physics (:meth:`Executor.drive`); at
each, the heads in reach that are not picked yet are planned from the measured
chassis position and executed. Every head of the worked rows ends up picked,
missed (with the physics' reason) or unreachable (with the reach test's). Time
is the robot's: driving plus picking, plus a headland turn between rows;
planning time is measured on the computer's clock and reported beside it.

This module orchestrates; the executor measures and the results are typed
(:mod:`sim.results`). Replays are written from what these return
(:mod:`sim.record`).
"""

from __future__ import annotations

import dataclasses
import time
import typing
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from safpick import planner as planner_pkg
from safpick.planner import PlanResult, ProgressCallback
from safpick.planner.base import CyclePlanner
from safpick.planner.types import closed_tour_length
from safpick.sim.cell import Cell, build_cell, make_field, make_stops, stop_window
from safpick.sim.detections import CsvField
from safpick.sim.drives import ShoulderDrive
from safpick.sim.execute import Executor
from safpick.sim.field import Field, Stop, UnreachableHead, sample_field
from safpick.sim.instance import StopProblem, stop_problem
from safpick.sim.objectives import check_objective
from safpick.sim.picking import PickingConfig
from safpick.sim.replanning import StopLookout, calibration_offset, solve
from safpick.sim.results import (
    CropDisturbance,
    DriveResult,
    ExecutionResult,
    HeadAccount,
    HeadKey,
    HeadStatus,
    PickOutcome,
    StopKey,
    StopOutcome,
    StopPerception,
    StopReplay,
    TrialResult,
)
from safpick.sim.scenario import Scenario

RECORD_EVERY_S = 1 / 50
"""Trace sampling for replays (50 Hz)."""


@dataclass(frozen=True)
class StopRun:
    """One stop planned and executed (``safpick run``)."""

    scenario: str
    stop: Stop
    planner: str
    objective: str
    problem: StopProblem
    plan: PlanResult
    execution: ExecutionResult
    cell: Cell
    wall_time_s: float
    """Everything: cell build, planning, trajectory, physics."""
    perception: StopPerception | None = None
    """What the camera saw and the replans it caused (None: the planner saw the ground truth)."""

    @property
    def real_time_factor(self) -> float:
        return self.execution.executed_time_s / self.wall_time_s if self.wall_time_s else float("nan")

    def perception_summary(self) -> dict[str, object]:
        """The camera's figures as ``run --json`` writes them ({} where the planner saw the truth)."""
        seen = self.perception
        if seen is None:
            return {}
        columns = _perception_columns(seen, self.execution, self.cell.scenario.picking)
        waited = self.plan.planning_time_s + seen.replanning_time_s
        return {
            "perception": {
                **columns,
                "never_detected": sorted(seen.never_detected),
                "found_late": list(seen.found_late),
                "came_into_reach": list(seen.came_into_reach),
                "replanning_times_s": [r.planning_time_s for r in seen.replans],
                "time_with_planning_s": self.execution.executed_time_s + waited,
            }
        }

    def lines(self, replay_time_s: float | None = None) -> list[str]:
        """The report ``safpick run`` prints; ``replay_time_s``: the replay's writing time, if one was."""
        ex, stop = self.execution, self.stop
        rate = f"; {ex.picked / ex.executed_time_s * 3600:.0f} heads/h" if ex.executed_time_s else ""
        n, seed = self.problem.instance.n, self.plan.seed
        first = " for the first plan" if self.perception is not None and self.perception.replans else ""
        speed = f"speed     {self.wall_time_s:.2f} s wall, {self.real_time_factor:.1f}x real time"
        if replay_time_s is not None:
            total = self.wall_time_s + replay_time_s
            speed += f"; with the replay {total:.2f} s, {ex.executed_time_s / total:.1f}x"
        return [
            f"scenario  {self.scenario}, stop {stop.index} (chassis at x = {stop.chassis_x:.3f} m): "
            f"{n} heads{' in the first plan' if self.perception else ''}, planner {self.planner} on "
            f"{self.objective}, seed {seed}",
            f"time      executed {ex.executed_time_s:.3f} s, predicted {ex.predicted_time_s:.3f} s "
            f"({100 * ex.prediction_error:+.2f}%{first}), planning {1e3 * self.plan.planning_time_s:.1f} ms",
            f"path      {ex.path_length_m:.3f} m executed TCP path "
            f"({ex.planned_path_length_m:.3f} m planned)",
            f"picks     {ex.picked} picked, {ex.missed} missed, {len(ex.unreachable)} unreachable{rate}",
            *(f"          missed head {p.head}: {p.outcome}" for p in ex.picks if not p.picked),
            *(f"          unreachable head {u.head}: {u.reason}" for u in ex.unreachable),
            *_closed_loop_lines(ex),
            f"contacts  {ex.collateral_contacts} collateral contact onsets on {len(ex.collateral_geoms)} "
            "plant parts other than the head being picked",
            *_crop_lines(ex),
            *_perception_lines(self.perception, ex, self.plan.planning_time_s, self.cell.scenario),
            f"tracking  max {ex.max_tracking_error_mm:.2f} mm, RMS {ex.rms_tracking_error_mm:.2f} mm; "
            f"loop gap max {ex.max_loop_violation_mm:.3f} mm",
            *_effort_lines(ex, self.cell.scenario.drive),
            speed,
            *([f"diverged  {ex.diverged}"] if ex.diverged else []),
        ]


def _closed_loop_lines(ex: ExecutionResult) -> list[str]:
    """What the closed-loop executor did beyond the plan (nothing on the rigid crop)."""
    waited = sum(p.settle_wait_s for p in ex.picks)
    reaims = sum(e.kind == "reaim" for e in ex.events)
    if not (ex.retries or waited or reaims):
        return []
    retried = sum(p.retries > 0 for p in ex.picks)
    return [
        f"retries   {ex.retries} retries at {retried} heads; {reaims} re-aims at moved heads; "
        f"{waited:.2f} s waiting for swinging heads"
    ]


def _crop_lines(ex: ExecutionResult) -> list[str]:
    """The crop's disturbance, where the plants could move."""
    d = ex.disturbance
    if d is None or not d.moving_heads:
        return []
    peak = max(c.peak_force_n for c in d.contacts.values())
    return [
        f"crop      {d.heads_knocked_out_of_capture} of {d.moving_heads} heads pushed beyond the capture "
        f"radius, largest displacement {d.max_head_displacement_mm:.0f} mm; peak contact force {peak:.1f} N",
        f"          {d.damaged_stems} stem(s) and {d.damaged_branches} branch(es) bent past their damage "
        f"angle (largest stem bend {d.max_stem_bend_deg:.1f} deg)",
    ]


def _perception_lines(
    seen: StopPerception | None, ex: ExecutionResult, planning_s: float, scenario: Scenario
) -> list[str]:
    """What the camera saw, and the time the robot would have waited for its planner."""
    if seen is None:
        return []
    errors = 1e3 * seen.localisation_errors_m
    error = (
        f"localisation error mean {errors.mean():.1f} mm, max {errors.max():.1f} mm" if len(errors) else ""
    )
    failed = _perception_columns(seen, ex, scenario.picking)["localisation_failures"]
    waited = planning_s + seen.replanning_time_s
    return [
        f"camera    {len(seen.looks)} looks: {len(seen.detected)} of {len(seen.present)} heads in reach "
        f"detected ({len(seen.visible)} visible), {len(seen.never_detected)} never, "
        f"{len(seen.found_late)} found late; {error}",
        f"          {failed} failed capture(s) the camera's error alone explains; "
        f"{seen.mismatches} identity switch(es)",
        f"replans   {len(seen.replans)} ({scenario.perception.replan}), planning "
        f"{1e3 * waited:.1f} ms in all: executed time with planning {ex.executed_time_s + waited:.3f} s",
    ]


def _effort_lines(ex: ExecutionResult, drive: ShoulderDrive) -> list[str]:
    """The shoulders' effort; a gearmotor's against its rated (thermal) and peak torque."""
    effort = (
        f"effort    RMS shoulder torque {ex.rms_shoulder_torque_n_m:.2f} N m, peak "
        f"{ex.peak_shoulder_torque_n_m:.1f} N m, at the drive's limit {ex.saturated_time_s:.2f} s; "
        f"energy {ex.energy_j:.1f} J"
    )
    if not drive.is_gearmotor:
        return [effort]
    share = ex.worst_shoulder_rms_torque_n_m / drive.rated_torque
    lines = [
        effort,
        f"          drive: hardest-working shoulder's RMS {100 * share:.0f}% of the rated "
        f"{drive.rated_torque:.1f} N m, peak "
        f"{100 * ex.peak_shoulder_torque_n_m / drive.peak_torque:.0f}% of its {drive.peak_torque:.1f} N m",
    ]
    if share > 1:
        lines.append("          warning: RMS above the rated torque: kept up, the motor would overheat")
    return lines


def _plan_and_execute(
    solver: CyclePlanner,
    problem: StopProblem,
    executor: Executor,
    seed: int,
    callback: ProgressCallback | None = None,
) -> tuple[PlanResult, ExecutionResult]:
    """Plan the stop's instance, then pick the planned order from where the executor's robot stands."""
    plan = solve(solver, problem.instance, seed, callback)
    execution = executor.execute(problem.instance.points, plan.tour.order, problem.heads)
    return plan, execution


class _Picks(NamedTuple):
    """A stop's picks: what was planned and what the physics did with it."""

    problem: StopProblem
    plan: PlanResult
    execution: ExecutionResult


def _look_plan_and_execute(
    scenario: Scenario,
    stop: Stop,
    solver: CyclePlanner,
    executor: Executor,
    seed: int,
    objective: str,
    look_seed: tuple[int, ...],
    picked_before: set[int],
    images: bool = False,
) -> tuple[_Picks | None, StopPerception]:
    """Look, plan what the camera found, pick with the camera looking again (sim.replanning)."""
    lookout = StopLookout(
        scenario,
        executor.cell,
        stop,
        solver,
        objective,
        seed,
        look_seed,
        calibration_offset(scenario),
        picked_before,
        images,
    )
    try:
        first = lookout.first_plan(executor.model, executor.data)
        if first is None:
            return None, lookout.result()
        problem, plan = first
        execution = executor.execute(problem.instance.points, plan.tour.order, problem.heads, lookout)
        return _Picks(problem, plan, execution), lookout.result()
    finally:
        lookout.detector.close()  # a planner's error too frees the renderer


def run_stop(
    scenario: Scenario,
    stop_index: int,
    planner: str,
    params: dict[str, Any] | None = None,
    *,
    seed: int = 0,
    objective: str = "euclidean",
    field_: Field | None = None,
    record: bool = False,
    callback: ProgressCallback | None = None,
    camera_images: bool = False,
) -> StopRun:
    """Plan and execute one stop; the field is sampled from the scenario's seed unless given.

    ``record`` keeps the executor's trace (at 50 Hz) for a replay (:func:`sim.record.record_run`);
    ``camera_images`` renders the left eye's images at every look for it (needs OpenGL).
    """
    start = time.perf_counter()
    field_ = field_ if field_ is not None else make_field(scenario)
    stops = make_stops(scenario, field_)
    if not 0 <= stop_index < len(stops):
        raise ValueError(f"stop {stop_index}: the scenario has stops 0..{len(stops) - 1}")
    stop = stops[stop_index]
    solver = planner_pkg.get(planner, **(params or {}))
    window = None if scenario.is_explicit else stop_window(scenario, stop)
    cell = build_cell(scenario, field_, crop_window=window, context=False, touch_sensors=True)
    executor = Executor(
        cell, stop.chassis_x, RECORD_EVERY_S if record else None, capture_seed=(scenario.seed, 0, stop.index)
    )
    seen = None
    if scenario.perception.enabled:
        look_seed = (scenario.seed, 0, stop.index)
        picks, seen = _look_plan_and_execute(
            scenario, stop, solver, executor, seed, objective, look_seed, set(), camera_images
        )
        if picks is None:
            raise ValueError(
                f"stop {stop_index}: the camera detected none of the {len(stop.reachable)} heads in reach "
                "(see [perception] in docs/scenarios.md)"
            )
        problem, plan, execution = picks
    else:
        problem = stop_problem(scenario, field_, stop, objective, with_home=True)
        plan, execution = _plan_and_execute(solver, problem, executor, seed, callback)
    # Heads over the footprint that the stop's reach check already ruled out; with the camera, the
    # detected heads no plan took (the camera decides what there is).
    skipped = stop.unreachable_heads if seen is None else _not_sequenced(seen)
    if skipped:
        execution = dataclasses.replace(execution, unreachable=(*skipped, *execution.unreachable))
    return StopRun(
        scenario=scenario.name,
        stop=stop,
        planner=planner,
        objective=objective,
        problem=problem,
        plan=plan,
        execution=execution,
        cell=cell,
        wall_time_s=time.perf_counter() - start,
        perception=seen,
    )


# -- field trials: the chassis works along rows, stop after stop ---------------------------------


def row_field(scenario: Scenario, row: int) -> Field:
    """Row 0 is the scenario's field (as ``safpick scene`` shows it); row r > 0 its own sample, or
    the CSV's heads of row r."""
    if row == 0 or scenario.is_explicit or isinstance(scenario.field, CsvField):
        return make_field(scenario, row)
    return sample_field(scenario.field, np.random.default_rng([scenario.seed, row]))


def run_trial(
    scenario: Scenario,
    planner: str,
    params: dict[str, Any] | None = None,
    *,
    seed: int = 0,
    objective: str = "euclidean",
    record: bool = False,
    progress: typing.Callable[[int, int], None] | None = None,
    camera_images: bool = False,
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
    ``record`` keeps each stop's cell, execution and trace for a replay
    (:func:`sim.record.record_trial`); ``camera_images`` adds the left eye's images at every look.
    """
    if scenario.is_explicit:
        raise ValueError(
            f"scenario '{scenario.name}' is a fixed head list for one stop, not a field to trial"
        )
    check_objective(objective)
    start = time.perf_counter()
    solver = planner_pkg.get(planner, **(params or {}))
    tc = scenario.trial
    fields = tuple(row_field(scenario, r) for r in range(tc.rows))
    stops_per_row = [make_stops(scenario, f) for f in fields]
    total = sum(len(s) for s in stops_per_row)
    outcomes: list[StopOutcome] = []
    starts: dict[StopKey, float] = {}
    heads: dict[HeadKey, HeadAccount] = {}
    replays: list[StopReplay] = []
    clock, knocked, damaged, present, detected = 0.0, 0, 0, 0, 0
    for row, (field_, stops) in enumerate(zip(fields, stops_per_row, strict=True)):
        if row > 0:
            clock += tc.row_change_time  # the headland turn
        work = _RowWork(scenario, field_, row, solver, seed, objective, record, camera_images)
        for stop in stops:
            outcome, replay = work.stop(stop)
            starts[outcome.key] = clock
            clock += outcome.driving_time_s + outcome.picking_time_s
            outcomes.append(outcome)
            if replay is not None:
                replays.append(replay)
            if progress is not None:
                progress(len(outcomes), total)
        heads.update({a.key: a for a in work.accounts(stops)})
        knocked, damaged = knocked + len(work.knocked), damaged + len(work.damaged)
        present, detected = present + len(work.present), detected + len(work.detected & work.present)
    return TrialResult(
        scenario=scenario.name,
        planner=planner,
        objective=objective,
        seed=seed,
        fields=fields,
        stops=tuple(outcomes),
        stop_start_s=starts,
        heads=heads,
        row_change_time_s=tc.row_change_time * (tc.rows - 1),
        wall_time_s=time.perf_counter() - start,
        replays=tuple(replays),
        heads_knocked_out=knocked,
        damaged_parts=damaged,
        heads_present=present,
        heads_detected=detected,
    )


class _RowWork:
    """One row of a trial: its stops one after the other, and what they hand on to each other."""

    def __init__(
        self,
        scenario: Scenario,
        field_: Field,
        row: int,
        solver: CyclePlanner,
        seed: int,
        objective: str,
        record: bool,
        camera_images: bool = False,
    ) -> None:
        self.scenario, self.field, self.row = scenario, field_, row
        self.camera_images = camera_images
        self.solver, self.seed, self.objective, self.record = solver, seed, objective, record
        self.picked: set[int] = set()
        self.attempts: dict[int, tuple[PickOutcome, int]] = {}
        """Head -> (outcome, stop) of its last attempt in the physics."""
        self.skips: dict[int, tuple[str, int]] = {}
        """Head -> (reason, stop) of the first time it was sequenced but not attempted."""
        self.robot: dict[str, np.ndarray] | None = None
        """The robot's state at the end of the last stop; None at the row's start (or after a divergence)."""
        self.knocked: set[int] = set()
        """Heads pushed beyond the capture radius at some stop (each once, though windows overlap)."""
        self.damaged: set[str] = set()
        """Plant parts bent past their damage angle at some stop (each once)."""
        self.present: set[int] = set()
        """Heads there to pick at some stop (with perception)."""
        self.detected: set[int] = set()
        """Of those, the ones some look detected."""
        self.x: float | None = None

    def stop(self, stop: Stop) -> tuple[StopOutcome, StopReplay | None]:
        """Drive to ``stop``, pick what is left in reach; the outcome, and the replay's data if kept."""
        executor = self._executor_to(stop)
        drive = executor.drive(stop.chassis_x)
        eligible = np.array([h for h in stop.reachable if int(h) not in self.picked], dtype=np.int64)
        picks, seen = None, None
        if drive.problem:
            for h in eligible:
                self.skips.setdefault(int(h), (f"not tried: {drive.problem}", stop.index))
        elif self.scenario.perception.enabled:  # the camera decides what there is to pick
            look_seed = (self.scenario.seed, self.row, stop.index)
            picks, seen = _look_plan_and_execute(
                self.scenario,
                stop,
                self.solver,
                executor,
                self.seed,
                self.objective,
                look_seed,
                self.picked,
                self.camera_images,
            )
            if picks is not None:
                self._remember(picks.execution, stop.index)
            self.present.update(seen.present)
            self.detected.update(seen.detected)
            for h, reason in seen.not_sequenced.items():
                self.skips.setdefault(h, (reason, stop.index))
        elif len(eligible):
            problem = stop_problem(
                self.scenario,
                self.field,
                stop,
                self.objective,
                with_home=True,
                heads=eligible,
                chassis_x=drive.chassis_x,
            )
            picks = _Picks(problem, *_plan_and_execute(self.solver, problem, executor, self.seed))
            self._remember(picks.execution, stop.index)
        outcome = _stop_outcome(self.row, stop.index, drive, picks, seen, self.scenario.picking)
        # The next stop starts from here, unless the physics failed: then from a fresh robot at this stop.
        self.x = drive.chassis_x if not outcome.diverged else stop.chassis_x
        self.robot = executor.robot_state() if not outcome.diverged else None
        replay = None
        if self.record:
            execution = picks.execution if picks is not None else None
            trace = execution.trace if execution is not None else executor.trace()
            replay = StopReplay(self.row, stop, executor.cell, trace, execution, self.solver.name, seen)
        return outcome, replay

    def _executor_to(self, stop: Stop) -> Executor:
        """The robot as the last stop left it, in a cell cropped to the plants from there to this stop."""
        x_from = stop.chassis_x if self.x is None else self.x
        low, high = stop_window(self.scenario, stop)
        reach = stop.chassis_x - low
        window = (min(x_from, stop.chassis_x) - reach, max(high, x_from + reach))
        cell = build_cell(self.scenario, self.field, crop_window=window, context=False, touch_sensors=True)
        record_every = RECORD_EVERY_S if self.record else None
        return Executor(
            cell,
            x_from,
            record_every,
            start_state=self.robot,
            picked_heads=sorted(self.picked),
            capture_seed=(self.scenario.seed, self.row, stop.index),
        )

    def _remember(self, execution: ExecutionResult, stop_index: int) -> None:
        if execution.disturbance is not None:
            self.knocked.update(execution.disturbance.knocked_out)
            self.damaged.update(execution.disturbance.damaged)
        for pick in execution.picks:
            if pick.picked:
                self.picked.add(pick.head)
            self.attempts[pick.head] = (pick.outcome, stop_index)
        for skip in execution.unreachable:
            self.skips.setdefault(skip.head, (skip.reason, stop_index))

    def accounts(self, stops: list[Stop]) -> list[HeadAccount]:
        """Every worked-row head once: picked, missed (the last outcome) or unreachable (why not tried)."""
        why_not: dict[int, tuple[str, int]] = {}
        for stop in stops:
            for entry in stop.unreachable_heads:
                why_not.setdefault(entry.head, (entry.reason, stop.index))
        accounts = []
        for h in map(int, self.field.worked_row_heads()):
            outcome = None
            if h in self.attempts:
                outcome, where = self.attempts[h]
                status, reason = HeadStatus.PICKED if h in self.picked else HeadStatus.MISSED, str(outcome)
            elif h in self.skips:
                status, (reason, where) = HeadStatus.UNREACHABLE, self.skips[h]
            elif h in self.present and h not in self.detected:
                status, reason, where = HeadStatus.UNREACHABLE, "never detected by the camera", -1
            else:
                status = HeadStatus.UNREACHABLE
                reason, where = why_not.get(h, ("outside every stop's workspace footprint", -1))
            accounts.append(
                HeadAccount(row=self.row, head=h, status=status, reason=reason, stop=where, outcome=outcome)
            )
        return accounts


def _disturbance_columns(disturbance: CropDisturbance | None) -> dict[str, object]:
    """A stop's crop disturbance as results.csv's columns (the picks'; the arm rests at home while
    the chassis drives)."""
    if disturbance is None:
        return {}
    contacts = disturbance.contacts
    return {
        "stem_contacts": contacts["stem"].onsets,
        "branch_contacts": contacts["branch"].onsets,
        "head_contacts": contacts["head"].onsets,
        "peak_contact_force_n": max(c.peak_force_n for c in contacts.values()),
        "contact_impulse_n_s": sum(c.impulse_n_s for c in contacts.values()),
        "max_head_displacement_mm": disturbance.max_head_displacement_mm,
        "heads_knocked_out": disturbance.heads_knocked_out_of_capture,
        "damaged_stems": disturbance.damaged_stems,
        "damaged_branches": disturbance.damaged_branches,
    }


def _perception_columns(
    seen: StopPerception | None, execution: ExecutionResult | None, picking: PickingConfig | None
) -> dict[str, object]:
    """A stop's perception as results.csv's columns (none without a camera)."""
    if seen is None:
        return {}
    errors = 1e3 * seen.localisation_errors_m
    picks = execution.picks if execution is not None else ()
    return {
        "heads_present": len(seen.present),
        "heads_visible": len(seen.visible),
        "heads_detected": len(seen.detected),
        "heads_never_detected": len(seen.never_detected),
        "heads_found_late": len(seen.found_late),
        "looks": len(seen.looks),
        "localisation_error_mean_mm": float(errors.mean()) if len(errors) else 0.0,
        "localisation_error_max_mm": float(errors.max()) if len(errors) else 0.0,
        "localisation_failures": seen.localisation_failures(picks, picking),
        "track_mismatches": seen.mismatches,
        "replans": len(seen.replans),
        "replanning_time_s": seen.replanning_time_s,
    }


def _not_sequenced(seen: StopPerception) -> tuple[UnreachableHead, ...]:
    return tuple(UnreachableHead(head=h, reason=r, point=-1) for h, r in sorted(seen.not_sequenced.items()))


def _sequenced(execution: ExecutionResult) -> set[int]:
    """Every head some plan at the stop sequenced (with replanning, more than the first plan's)."""
    return {p.head for p in execution.picks} | {u.head for u in execution.unreachable}


def _stop_outcome(
    row: int,
    stop_index: int,
    drive: DriveResult,
    picks: _Picks | None,
    seen: StopPerception | None = None,
    picking: PickingConfig | None = None,
) -> StopOutcome:
    """One stop's row of results.csv: the drive's figures, plus the picks' where any ran."""
    driven = StopOutcome(
        row=row,
        stop=stop_index,
        chassis_x=drive.chassis_x,
        heads=0,
        picked=0,
        missed=0,
        skipped=0,
        tour_length_m=0.0,
        tour_cost=0.0,
        predicted_time_s=0.0,
        picking_time_s=0.0,
        driving_time_s=drive.time_s,
        planning_time_s=0.0,
        path_length_m=0.0,
        collateral_contacts=drive.collateral_contacts,
        energy_j=drive.arm_energy_j,
        drive_energy_j=drive.energy_j,
        max_tracking_error_mm=0.0,
        diverged=drive.problem,
        peak_shoulder_torque_n_m=drive.peak_shoulder_torque_n_m,
        saturated_time_s=drive.saturated_time_s,
    )
    driven = dataclasses.replace(driven, **_perception_columns(seen, None, picking))
    if picks is None:
        return driven
    instance, plan, execution = picks.problem.instance, picks.plan, picks.execution
    return dataclasses.replace(
        driven,
        heads=len(picks.problem.heads) if seen is None else len(_sequenced(execution)),
        picked=execution.picked,
        missed=execution.missed,
        skipped=len(execution.unreachable),
        tour_length_m=closed_tour_length(instance.points, plan.tour.order, instance.home),
        tour_cost=plan.cost,
        predicted_time_s=execution.predicted_time_s,
        picking_time_s=execution.executed_time_s,
        planning_time_s=plan.planning_time_s,
        path_length_m=execution.path_length_m,
        collateral_contacts=drive.collateral_contacts + execution.collateral_contacts,
        energy_j=drive.arm_energy_j + execution.energy_j,
        max_tracking_error_mm=execution.max_tracking_error_mm,
        diverged=execution.diverged or "",
        max_loop_gap_mm=execution.max_loop_violation_mm,
        peak_shoulder_torque_n_m=max(drive.peak_shoulder_torque_n_m, execution.peak_shoulder_torque_n_m),
        saturated_time_s=drive.saturated_time_s + execution.saturated_time_s,
        retries=execution.retries,
        settle_wait_s=sum(p.settle_wait_s for p in execution.picks),
        **_disturbance_columns(execution.disturbance),
        **_perception_columns(seen, execution, picking),
        rms_shoulder_torque_n_m=execution.worst_shoulder_rms_torque_n_m,
    )
