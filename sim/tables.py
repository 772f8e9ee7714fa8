"""A sweep's tidy tables: one row per stop, per run, and the clock's per stop.

Every column has one meaning, one type and, where it has one, its unit in its
name; the planner's name and its parameters are columns apart, and each cost
carries its unit. Floats are rounded where the digits past are noise (a
micrometre, a microsecond, a tenth of a millijoule), so the same physics writes
the same text on any machine. :data:`COLUMNS` documents each column; the
reference in docs/outputs.md is checked against it.

``planning_time_s``, ``replanning_time_s`` and ``time_with_planning_s`` of
runs.csv and timings.csv and ``wall_time_s`` are the computer's clock;
everything else is the physics, the same for the same seed. The tables are
lists of plain rows here; :mod:`sim.report` writes them as CSV and Parquet.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass

from safpick.sim.objectives import COST_UNITS
from safpick.sim.results import RunRecord, StopOutcome


@dataclass(frozen=True)
class Column:
    kind: type
    """int, float, str or bool: what pandas reads it as."""
    about: str
    decimals: int | None = None
    """Rounded to this many decimals (floats only)."""


_KEY = {
    "scenario": Column(str, "the scenario's name"),
    "planner": Column(str, "the planner's registered name"),
    "planner_params": Column(
        str, 'the parameters the run set, as given, as JSON ({} for none), e.g. {"polish": true}'
    ),
    "objective": Column(str, "what the planner minimised: euclidean, squared or time"),
    "seed": Column(int, "the seed the field was sampled with"),
}

STOP_COLUMNS = {
    **_KEY,
    "row": Column(int, "the row, from 0"),
    "stop": Column(int, "the chassis stop along the row, from 0"),
    "chassis_x_m": Column(float, "measured chassis position along the row while picking (m)", 6),
    "heads": Column(int, "heads sequenced here: reachable and not picked at an earlier stop"),
    "picked": Column(int, "sequenced heads the physics picked here"),
    "missed": Column(int, "sequenced heads the physics did not pick here (a later stop may)"),
    "skipped": Column(int, "sequenced heads the executor's reach check refused"),
    "tour_length_m": Column(float, "planned closed tour from home through the heads, straight-line (m)", 6),
    "tour_cost": Column(float, "the planner's objective value, in cost_unit", 6),
    "cost_unit": Column(str, "the unit of tour_cost: m (euclidean), m^2 (squared) or s (time)"),
    "predicted_time_s": Column(float, "the motion model's picking time for the planned tour (s)", 6),
    "picking_time_s": Column(float, "executed, from arrival at the stop to the arm back home (s)", 6),
    "driving_time_s": Column(float, "executed drive from the previous stop, settling included (s)", 6),
    "path_length_m": Column(float, "executed TCP path of the picks in the arm frame (m)", 6),
    "collateral_contacts": Column(int, "onsets of arm contact with crop other than the head being picked"),
    "energy_j": Column(float, "shoulder actuators' mechanical work; the weight's with a gearmotor (J)", 4),
    "drive_energy_j": Column(float, "chassis drive work during the drive to this stop (J)", 4),
    "max_tracking_error_mm": Column(float, "largest TCP tracking error of the picks (mm)", 4),
    "diverged": Column(bool, "the physics stopped at this stop (the reason is in results.json)"),
    "max_loop_gap_mm": Column(float, "largest loop-closure gap of the picks (mm; scene --step allows 1)", 4),
    "peak_shoulder_torque_n_m": Column(float, "largest shoulder torque of the drive and the picks (N m)", 4),
    "saturated_time_s": Column(float, "time some shoulder sat at its drive's limit, drive and picks (s)", 6),
    "rms_shoulder_torque_n_m": Column(
        float, "RMS torque of the hardest-working shoulder in the picks (N m)", 4
    ),
    "retries": Column(int, "approaches repeated after a failed capture"),
    "settle_wait_s": Column(float, "time the arm waited for swinging heads to settle (s)", 6),
    "stem_contacts": Column(int, "contact onsets on stems in the picks"),
    "branch_contacts": Column(int, "contact onsets on branches in the picks"),
    "head_contacts": Column(int, "contact onsets on heads other than the one being picked"),
    "peak_contact_force_n": Column(float, "largest arm contact force on one plant part (N)", 4),
    "contact_impulse_n_s": Column(float, "arm contact force on the crop summed over time (N s)", 5),
    "max_head_displacement_mm": Column(float, "largest displacement of an unpicked head from rest (mm)", 3),
    "heads_knocked_out": Column(int, "heads pushed beyond the capture radius from rest while unpicked"),
    "damaged_stems": Column(int, "stems bent past their damage angle"),
    "damaged_branches": Column(int, "branches bent past their damage angle"),
    "heads_present": Column(int, "heads there to pick: reachable, not picked before (the ground truth)"),
    "heads_visible": Column(int, "present heads both camera eyes saw enough of at some look"),
    "heads_detected": Column(int, "present heads detected at some look"),
    "heads_never_detected": Column(int, "present heads no look detected"),
    "heads_found_late": Column(int, "heads present first detected at a look after the stop's first"),
    "looks": Column(int, "camera looks: before planning and after every redetect_every heads"),
    "localisation_error_mean_mm": Column(
        float, "mean distance of a detection from the head's centre (mm)", 3
    ),
    "localisation_error_max_mm": Column(
        float, "largest distance of a detection from the head's centre (mm)", 3
    ),
    "localisation_failures": Column(
        int, "failed captures the camera's error alone explains (capture probability at that error below 1/2)"
    ),
    "track_mismatches": Column(int, "identity switches: a head's track went on with another's detection"),
    "replans": Column(int, "times the heads left were sequenced again after a look"),
}
"""results.csv: one row per run and stop, physics only, so the same for the same seed."""

RUN_COLUMNS = {
    **_KEY,
    "row_length_m": Column(float, "the length of each worked row (m)", 6),
    "rows": Column(int, "rows worked"),
    "stops": Column(int, "chassis stops worked"),
    "heads": Column(int, "heads on the worked rows, each once"),
    "picked": Column(int, "heads picked"),
    "missed": Column(int, "heads some stop could reach that the physics did not pick"),
    "unreachable": Column(int, "heads no stop could reach"),
    "executed_time_s": Column(float, "picking plus driving, headland turns included (s)", 6),
    "picking_time_s": Column(float, "executed picking over all stops (s)", 6),
    "driving_time_s": Column(float, "executed driving, headland turns included (s)", 6),
    "predicted_time_s": Column(float, "the motion model's picking time over all stops (s)", 6),
    "heads_per_hour": Column(float, "picked heads over executed time (1/h)", 3),
    "tour_length_m": Column(float, "planned tours' straight-line length over all stops (m)", 6),
    "path_length_m": Column(float, "executed TCP path over all stops (m)", 6),
    "collateral_contacts": Column(int, "onsets of arm contact with crop other than the head being picked"),
    "energy_j": Column(float, "shoulder plus chassis drive work (J)", 4),
    "retries": Column(int, "approaches repeated after a failed capture, all stops"),
    "damaged_parts": Column(int, "stems and branches bent past their damage angle, each once"),
    "heads_knocked_out": Column(int, "heads pushed beyond the capture radius while unpicked, each once"),
    "heads_present": Column(int, "heads there to pick at some stop (the ground truth), each once"),
    "heads_detected": Column(int, "of those, heads some look detected"),
    "heads_never_detected": Column(int, "heads present at some stop that no look detected, each once"),
    "heads_found_late": Column(
        int, "heads present first detected at a look after a stop's first, over the stops"
    ),
    "localisation_failures": Column(int, "failed captures the camera's error alone explains, over the stops"),
    "replans": Column(int, "resequencings after a look, all stops"),
    "completed": Column(bool, "the physics completed every stop"),
    "peak_shoulder_torque_n_m": Column(float, "largest shoulder torque of any stop (N m)", 4),
    "saturated_time_s": Column(float, "time some shoulder sat at its drive's limit, all stops (s)", 6),
    "rms_shoulder_torque_n_m": Column(
        float, "stops' hardest-working shoulder RMS torque, over all picks (N m)", 4
    ),
    "planning_time_s": Column(
        float, "the computer's clock: planning over all stops, replans included (s)", 6
    ),
    "time_with_planning_s": Column(
        float, "executed time plus the planning time the robot would have waited for (s)", 6
    ),
    "wall_time_s": Column(float, "the computer's clock: the whole run (s)", 6),
}
"""runs.csv: one row per run, its totals."""

TIMING_COLUMNS = {
    **_KEY,
    "row": STOP_COLUMNS["row"],
    "stop": STOP_COLUMNS["stop"],
    "planning_time_s": Column(float, "the planner's wall-clock time for the stop's first plan (s)", 6),
    "replanning_time_s": Column(float, "the planner's wall-clock time over the stop's replans (s)", 6),
    "time_with_planning_s": Column(float, "executed picking time plus both planning times (s)", 6),
}
"""timings.csv: the computer's clock, one row per run and stop; differs from one run to the next."""


def _key(record: RunRecord) -> dict[str, object]:
    key = record.key
    return {
        "scenario": key.scenario,
        "planner": key.planner.split("[", 1)[0],
        "planner_params": json.dumps(record.planner_params, sort_keys=True),
        "objective": key.objective,
        "seed": key.seed,
    }


def _typed(row: dict[str, object], columns: dict[str, Column]) -> dict[str, object]:
    """The row in the table's column order, each value of its column's type, floats rounded."""
    if row.keys() != columns.keys():  # a column added to one side only: the tables' own mistake
        raise KeyError(f"row and columns differ in {sorted(set(row) ^ set(columns))}")
    typed = {}
    for name, column in columns.items():
        value = column.kind(row[name])
        if column.decimals is not None:
            value = round(value, column.decimals) + 0.0  # + 0.0: no "-0.0" in a file
        typed[name] = value
    return typed


def stop_rows(records: list[RunRecord]) -> list[dict[str, object]]:
    rows = []
    for record in records:
        key = _key(record)
        for stop in record.stops:
            physics = stop.physics()
            physics["chassis_x_m"] = physics.pop("chassis_x")
            physics["diverged"] = bool(physics["diverged"])
            physics["cost_unit"] = COST_UNITS[record.key.objective]
            rows.append(_typed({**key, **physics}, STOP_COLUMNS))
    return rows


RUN_TOTALS = (
    "heads",
    "picked",
    "missed",
    "unreachable",
    "executed_time_s",
    "picking_time_s",
    "driving_time_s",
    "predicted_time_s",
    "heads_per_hour",
    "tour_length_m",
    "path_length_m",
    "collateral_contacts",
    "energy_j",
    "retries",
    "damaged_parts",
    "heads_knocked_out",
    "heads_present",
    "heads_detected",
    "heads_never_detected",
    "heads_found_late",
    "localisation_failures",
    "replans",
)
"""The columns of runs.csv that are :class:`~sim.results.TrialTotals` fields of the same name."""


def run_rows(records: list[RunRecord]) -> list[dict[str, object]]:
    rows = []
    for record in records:
        totals = record.totals
        rows.append(
            _typed(
                {
                    **_key(record),
                    "row_length_m": record.row_length,
                    "rows": record.rows,
                    "stops": len(record.stops),
                    **{name: getattr(totals, name) for name in RUN_TOTALS},
                    "completed": record.completed,
                    "peak_shoulder_torque_n_m": max(
                        (s.peak_shoulder_torque_n_m for s in record.stops), default=0.0
                    ),
                    "saturated_time_s": sum(s.saturated_time_s for s in record.stops),
                    "rms_shoulder_torque_n_m": _rms_over_stops(record.stops),
                    "planning_time_s": record.planning_time_s,
                    "time_with_planning_s": record.totals.executed_time_s + record.planning_time_s,
                    "wall_time_s": record.wall_time_s,
                },
                RUN_COLUMNS,
            )
        )
    return rows


def timing_rows(records: list[RunRecord]) -> list[dict[str, object]]:
    rows = []
    for record in records:
        key = _key(record)
        for stop in record.stops:
            row = {
                **key,
                "row": stop.row,
                "stop": stop.stop,
                "planning_time_s": stop.planning_time_s,
                "replanning_time_s": stop.replanning_time_s,
                "time_with_planning_s": stop.time_with_planning_s,
            }
            rows.append(_typed(row, TIMING_COLUMNS))
    return rows


@dataclass(frozen=True)
class Table:
    columns: dict[str, Column]
    rows: Callable[[list[RunRecord]], list[dict[str, object]]]


TABLES = {
    "results.csv": Table(STOP_COLUMNS, stop_rows),
    "runs.csv": Table(RUN_COLUMNS, run_rows),
    "timings.csv": Table(TIMING_COLUMNS, timing_rows),
}
"""Each table by the file it is written to (and its .parquet twin), with the rows it holds."""


def _rms_over_stops(stops: tuple[StopOutcome, ...]) -> float:
    """The RMS shoulder torque over all the picks: each stop's, weighted by its picking time."""
    weight = sum(s.picking_time_s for s in stops)
    if weight <= 0:
        return 0.0
    return (sum(s.rms_shoulder_torque_n_m**2 * s.picking_time_s for s in stops) / weight) ** 0.5
