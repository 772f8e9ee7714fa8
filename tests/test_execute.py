"""Sequences executed in the physics: picks, times, paths, skips, refusals, replays, determinism."""

from __future__ import annotations

import dataclasses
import json
import subprocess
from pathlib import Path

import numpy as np
import pytest
from pinned import rigid

from safpick import planner as planner_pkg
from safpick.planner.types import cycle_cost
from safpick.sim import scenario as scenario_mod
from safpick.sim.camera import PerceptionConfig
from safpick.sim.cell import build_cell
from safpick.sim.cli import main
from safpick.sim.execute import execute_sequence
from safpick.sim.field import UnreachableHead
from safpick.sim.record import ENTITY_PATHS
from safpick.sim.results import PickOutcome
from safpick.sim.trial import run_stop

THREE_HEADS = ((0.05, 0.02, -0.70), (-0.10, 0.12, -0.78), (0.15, -0.14, -0.85))


def explicit_cell(tmp_path: Path, points=THREE_HEADS, extra: str = ""):
    path = tmp_path / "three.toml"
    rows = ", ".join(f"[{x}, {y}, {z}]" for x, y, z in points)
    path.write_text(f"[field]\nkind = 'explicit'\npoints = [{rows}]\n{extra}")
    sc = scenario_mod.load(path)
    return sc, build_cell(sc, touch_sensors=True)


def test_three_heads_are_picked_within_tolerance(tmp_path):
    sc, cell = explicit_cell(tmp_path)
    points = np.array(THREE_HEADS)
    result = execute_sequence(cell, points, np.array([0, 1, 2]), head_ids=np.arange(3))
    assert result.diverged is None
    assert result.picked == 3 and result.missed == 0
    for pick in result.picks:
        assert pick.picked and pick.max_dwell_error_mm < 1e3 * sc.motion.pick_tolerance
    # Picked heads are switched off in the executor's model copy, not in the cell's.
    assert np.all(cell.model.geom_contype[cell.handles.head_geoms] != 0)


def test_executed_time_and_path_bound_the_plan(tmp_path):
    sc, cell = explicit_cell(tmp_path)
    points = np.array(THREE_HEADS)
    result = execute_sequence(cell, points, np.array([2, 0, 1]), head_ids=np.arange(3))
    assert result.executed_time_s >= result.predicted_time_s
    assert result.executed_time_s <= 1.05 * result.predicted_time_s
    home = np.array([0.0, 0.0, sc.robot.workspace_top])
    polyline = np.vstack([home, points[[2, 0, 1]], home])
    straight = np.sum(np.linalg.norm(np.diff(polyline, axis=0), axis=1))
    assert result.path_length_m >= straight
    assert result.path_length_m >= result.planned_path_length_m * 0.999


def test_waits_for_the_tolerance_count_in_the_executed_time(tmp_path):
    # A tolerance of a micrometre is tighter than the servo settles: the executor waits
    # at every dwell, gives up after settle_timeout, and says so.
    # The rigid crop judges a pick by the TCP against the tolerance (the compliant crop's capture rule
    # judges the head against the nozzle: tests/test_crop.py).
    extra = "[motion]\npick_tolerance = 0.000001\nsettle_timeout = 0.05\n[crop]\nkind = 'rigid'\n"
    _, cell = explicit_cell(tmp_path, extra=extra)
    result = execute_sequence(cell, np.array(THREE_HEADS), np.array([0, 1, 2]), head_ids=np.arange(3))
    assert result.executed_time_s > result.predicted_time_s
    waits = result.executed_time_s - result.predicted_time_s
    assert waits <= 4 * 0.05 + 1e-9  # three dwells and home, at most
    assert result.missed >= 1
    assert {p.outcome for p in result.picks} <= {
        PickOutcome.PICKED,
        PickOutcome.NOT_SETTLED,
        PickOutcome.LEFT_TOLERANCE,
    }
    assert any(p.outcome == "did not settle within tolerance" for p in result.picks)  # the text reports show


def test_direct_transfers_run_too(tmp_path):
    _, cell = explicit_cell(tmp_path, extra="[motion]\ntransfer = 'direct'\n")
    result = execute_sequence(cell, np.array(THREE_HEADS), np.array([0, 1, 2]), head_ids=np.arange(3))
    assert result.picked == 3
    # Direct moves are shorter than arches over the same heads.
    _, arched = explicit_cell(tmp_path)
    arch = execute_sequence(arched, np.array(THREE_HEADS), np.array([0, 1, 2]), head_ids=np.arange(3))
    assert result.planned_path_length_m < arch.planned_path_length_m


def test_unreachable_head_is_skipped_and_reported(tmp_path):
    points = (*THREE_HEADS, (0.0, 0.0, -1.0))  # below the workspace cylinder
    _, cell = explicit_cell(tmp_path, points)
    result = execute_sequence(cell, np.array(points), np.array([3, 0, 1, 2]), head_ids=np.arange(4))
    assert result.picked == 3
    assert result.unreachable == (UnreachableHead(head=3, reason="outside the workspace cylinder", point=3),)
    assert [p.point for p in result.picks] == [0, 1, 2]


@pytest.mark.parametrize(
    ("points", "order", "message"),
    [
        ([[0.0, 0.0, -0.7], [np.nan, 0.0, -0.7]], [0, 1], "NaN or inf coordinates at points \\[1\\]"),
        ([[0.0, 0.0, -0.7], [0.1, 0.0, -0.7]], [0, 0], "visit each of the 2 points once"),
        ([[0.0, 0.0, -0.7], [0.1, 0.0, -0.7]], [0.0, 1.0], "integer indices"),
    ],
)
def test_bad_sequences_are_refused(tmp_path, points, order, message):
    _, cell = explicit_cell(tmp_path)
    with pytest.raises(ValueError, match=message):
        execute_sequence(cell, np.array(points), np.array(order))


def test_divergence_is_reported_with_the_time(tmp_path):
    # A servo far too stiff for a 10 ms step blows up; the run stops and says when.
    _, cell = explicit_cell(
        tmp_path,
        extra="[sim]\ntimestep = 0.01\ncontrol_dt = 0.01\nintegrator = 'euler'\n"
        "[robot.dynamics]\nkp = 1e6\nmax_torque = 1e4\n[robot.drive]\nmodel = 'ideal'\n",
    )
    result = execute_sequence(cell, np.array(THREE_HEADS), np.array([0, 1, 2]), head_ids=np.arange(3))
    assert result.diverged is not None and "at t = " in result.diverged
    # Every head is accounted for: the ones never reached say so.
    assert len(result.picks) == 3
    assert any(p.outcome is PickOutcome.NOT_REACHED for p in result.picks)


def test_same_seed_same_metrics():
    sc = scenario_mod.load("field-yuhong1")
    a = run_stop(sc, 1, "local-search", seed=0).execution.summary()
    b = run_stop(sc, 1, "local-search", seed=0).execution.summary()
    assert a == b  # the execution holds physics only: planning time is the plan's (the clock's)


def test_a_field_stop_runs_cleanly_with_light_crop_contact():
    """The rigid crop's brush: the arm passes through static plants, touching them lightly."""
    sc = rigid("field-yuhong1")
    run = run_stop(sc, 0, "lkh", seed=0)
    ex = run.execution
    assert ex.diverged is None
    assert ex.picked == run.problem.instance.n and not ex.unreachable
    assert abs(ex.prediction_error) < 0.02
    assert ex.max_tracking_error_mm < 5.0 and ex.max_loop_violation_mm < 1.0
    assert ex.collateral_contacts >= len(ex.collateral_geoms) > 0
    assert ex.energy_j > 0 and ex.rms_shoulder_torque_n_m > 0


def test_time_objective_is_never_slower_than_length_on_the_prediction():
    sc = scenario_mod.load("paper-25")
    by_time = run_stop(sc, 0, "exact", objective="time")
    by_length = run_stop(sc, 0, "exact", objective="euclidean")
    assert by_time.execution.predicted_time_s <= by_length.execution.predicted_time_s + 1e-9


def test_aco_plans_faster_sequences_on_the_time_objective_than_on_length():
    # ACO's heuristic 1 / c reads the scale of a cost: over raw times, which all include the pick
    # cycle and the arch's lift and descent, it did worse on time than on length (see planning_time_matrix).
    from safpick.sim.cell import make_field, make_stops
    from safpick.sim.instance import stop_problem
    from safpick.sim.motion import time_cost_matrix

    sc = scenario_mod.load("field-yuhong1")
    field_ = make_field(sc)
    stop = make_stops(sc, field_)[2]
    by_time = stop_problem(sc, field_, stop, "time").instance
    by_length = stop_problem(sc, field_, stop, "euclidean", with_home=True).instance
    duration = time_cost_matrix(by_time.points, sc.robot.home_tcp, sc.motion, arm=sc.arm_timing)

    def predicted(instance) -> float:
        order = planner_pkg.get("aco").solve(instance, seed=0).tour.order
        return cycle_cost(duration, np.concatenate([[0], order + 1]))

    assert predicted(by_time) < predicted(by_length)


def _entities(rrd: Path) -> set[str]:
    out = subprocess.run(
        ["rerun", "rrd", "stats", str(rrd)], capture_output=True, text=True, check=True, timeout=120
    ).stdout
    block = out.split("Num chunks per entity", 1)[1]
    return {line.split(":")[0].strip() for line in block.splitlines() if line.startswith("/")}


def test_replay_is_written_and_reads_back(tmp_path, monkeypatch):
    monkeypatch.setenv(
        "PATH", str(Path(__import__("sys").executable).parent) + ":" + __import__("os").environ["PATH"]
    )
    out = tmp_path / "r" / "run.rrd"
    summary = tmp_path / "run.json"
    args = [
        "run",
        "field-yuhong1",
        "--stop",
        "1",
        "--planner",
        "lkh",
        "--replay",
        str(out),
        "--json",
        str(summary),
    ]
    assert main(args) == 0
    verify = subprocess.run(["rerun", "rrd", "verify", str(out)], capture_output=True, text=True, timeout=120)
    assert verify.returncode == 0, verify.stderr
    entities = _entities(out)
    for path in ENTITY_PATHS:
        assert any(e == "/" + path or e.startswith("/" + path + "/") for e in entities), path
    payload = json.loads(summary.read_text())
    for key in (
        "planner",
        "executed_time_s",
        "predicted_time_s",
        "path_length_m",
        "picked",
        "missed",
        "unreachable",
        "collateral_contacts",
        "max_tracking_error_mm",
        "max_loop_violation_mm",
        "planning_time_s",
        "drive_time_s",
        "drive_energy_j",
        "retries",
        "disturbance",
        "events",
    ):
        assert key in payload
    assert payload["drive_time_s"] == 0.0  # run does not drive: the picks start at once
    # The compliant crop decides the picks: every head the arm went for is picked or missed with a
    # reason; the camera's replans add heads found late to the first plan's tour.
    visited = payload["visited"]
    assert payload["picked"] + payload["missed"] == len(visited) == len(set(visited))
    assert payload["picked"] > 0
    assert set(payload["tour"]) <= set(visited)
    # Replanning took heads the first plan did not know: the arm went for heads found late.
    assert set(visited) - set(payload["tour"])
    assert set(payload["perception"]["found_late"]) & set(visited)
    assert payload["perception"]["replans"] > 0
    assert all(m["reason"] for m in payload["missed_heads"])
    assert payload["disturbance"]["moving_heads"] > 0
    assert not list(out.parent.glob(".*tmp"))


@pytest.mark.parametrize(
    ("args", "fragment"),
    [
        (["run", "paper-25", "--planner", "nope"], "unknown planner 'nope'"),
        (["run", "paper-25", "--planner", "lkh", "--stop", "4"], "stops 0..0"),
        (["run", "paper-25", "--planner", "lkh", "--replay", "x.txt"], "must end in .rrd"),
    ],
)
def test_run_errors_are_one_line(args, fragment, capsys):
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("safpick: error:") and fragment in err and "\n" not in err


def test_stop_heads_out_of_reach_are_reported_by_the_run():
    sc = scenario_mod.load("field-yuhong1")
    truth = dataclasses.replace(sc, perception=PerceptionConfig(kind="ground_truth"))
    run = run_stop(truth, 1, "nearest-neighbour")
    not_pickable = sum(run.stop.unreachable.values())
    assert not_pickable > 0
    assert len(run.execution.unreachable) == not_pickable
    assert all(u.reason == "outside the workspace cylinder" for u in run.execution.unreachable)
    # The camera reports what it placed out of reach over the workspace's footprint (which heads:
    # tests/test_perception.py::test_lookout_sorts_heads_by_when_and_where_they_were_seen).
    seen = run_stop(sc, 1, "nearest-neighbour")
    assert seen.execution.unreachable
    for u in seen.execution.unreachable:
        assert u.reason.startswith("detected out of reach") or "footprint" in u.reason


def test_limits_the_shoulders_cannot_follow_are_refused(tmp_path):
    far = ((0.25, 0.1, -0.64), (-0.25, -0.1, -0.9), (0.0, 0.28, -0.64))
    extra = (
        "[motion]\ntiming = 'cartesian'\ntcp_max_speed = 2.0\ntcp_max_acceleration = 30.0\n"
        "tcp_max_jerk = 1000.0\n"
    )
    _, cell = explicit_cell(tmp_path, far, extra=extra)
    with pytest.raises(ValueError, match=r"at a shoulder, above robot\.max_joint"):
        execute_sequence(cell, np.array(far), np.array([0, 1, 2]))


def test_executing_changes_nothing_it_is_given_and_repeats_exactly(tmp_path):
    _, cell = explicit_cell(tmp_path)
    rgba, contype = cell.model.geom_rgba.copy(), cell.model.geom_contype.copy()
    points, order, heads = np.array(THREE_HEADS), np.array([2, 0, 1]), np.arange(3)
    first = execute_sequence(cell, points, order, head_ids=heads)
    np.testing.assert_array_equal(points, THREE_HEADS)
    np.testing.assert_array_equal(heads, [0, 1, 2])
    assert first.picked == 3
    # Picked heads were greyed and lost their collisions in the executor's own model, not the cell's.
    np.testing.assert_array_equal(cell.model.geom_rgba, rgba)
    np.testing.assert_array_equal(cell.model.geom_contype, contype)
    np.testing.assert_array_equal(order, [2, 0, 1])
    again = execute_sequence(cell, points, order, head_ids=np.arange(3))
    assert again.summary() == first.summary()
    assert again.trace is not None and np.array_equal(again.trace.qpos, first.trace.qpos)


def test_a_drive_reports_what_it_measured_and_the_picks_count_from_its_end():
    from safpick.sim.cell import make_field, make_stops, stop_window
    from safpick.sim.execute import Executor
    from safpick.sim.instance import stop_problem

    sc = rigid("field-yuhong1")  # the drive under test; the rigid crop keeps the picks certain
    field_ = make_field(sc)
    stop = make_stops(sc, field_)[1]
    low, high = stop_window(sc, stop)
    cell = build_cell(sc, field_, crop_window=(low - 0.5, high), context=False, touch_sensors=True)
    executor = Executor(cell, stop.chassis_x - 0.5, record_every=None)
    drive = executor.drive(stop.chassis_x)
    assert drive.arrived and not drive.problem and drive.diverged is None
    assert abs(drive.chassis_x - stop.chassis_x) <= sc.trial.arrive_tolerance
    assert drive.time_s > 1.0 and drive.energy_j > 0
    problem = stop_problem(sc, field_, stop, heads=stop.reachable[:3], chassis_x=drive.chassis_x)
    order = planner_pkg.get("nearest-neighbour").solve(problem.instance, seed=0).tour.order
    execution = executor.execute(problem.instance.points, order, problem.heads)
    assert execution.started_at_s == pytest.approx(drive.time_s)
    assert execution.picked == 3 and execution.trace is None
    # Pick times are on the executor's clock, which started with the drive.
    assert min(p.arrive_time_s for p in execution.picks) > drive.time_s
    assert execution.executed_time_s == pytest.approx(execution.predicted_time_s, rel=0.02)


def test_the_time_objective_refuses_a_tour_without_home():
    from safpick.sim.cell import make_field, make_stops
    from safpick.sim.instance import stop_problem

    sc = scenario_mod.load("paper-25")
    field_ = make_field(sc)
    stop = make_stops(sc, field_)[0]
    assert not stop_problem(sc, field_, stop, "euclidean").instance.has_home  # the paper's own setting
    assert stop_problem(sc, field_, stop, "time").instance.has_home
    with pytest.raises(ValueError, match="home pose"):
        stop_problem(sc, field_, stop, "time", with_home=False)


def test_a_run_whose_loops_open_is_stopped_and_counts_no_picks(tmp_path):
    """Through the library (where no step check ran first), at the largest timestep: once, 3 of 6
    heads came out picked with a 90 mm loop gap; now the run stops where the loops open."""
    from safpick.sim.arm_model import MAX_RUN_LOOP_GAP

    _, cell = explicit_cell(tmp_path, extra="[sim]\ntimestep = 0.01\ncontrol_dt = 0.01\n")
    result = execute_sequence(cell, np.array(THREE_HEADS), np.array([0, 1, 2]), head_ids=np.arange(3))
    assert result.diverged and "loop-closure gap" in result.diverged
    assert f"validity limit {1e3 * MAX_RUN_LOOP_GAP:g} mm" in result.diverged
    assert result.picked == 0 and all(p.outcome is PickOutcome.NOT_REACHED for p in result.picks)
    assert result.max_loop_violation_mm > 1e3 * MAX_RUN_LOOP_GAP  # the gap that stopped it, on record
