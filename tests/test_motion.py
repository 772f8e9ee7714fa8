"""The motion model: closed-form durations equal ruckig's, the time matrix equals the plan, limits hold."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from ruckig import InputParameter, Ruckig, Trajectory

from safpick.planner.types import cycle_cost
from safpick.sim.excite import random_workspace_points
from safpick.sim.motion import (
    Limits,
    MotionConfig,
    joint_reference,
    pick_cycle_time,
    plan_motion,
    planning_time_matrix,
    rest_to_rest_duration,
    time_cost_matrix,
    transfer_limits,
)
from safpick.sim.robot import DeltaGeometry

CARTESIAN = MotionConfig(timing="cartesian")
"""The first stage's timing, which these tests are about (tests/test_topp.py has the drive timing)."""


def ruckig_duration(distance: float, limits: Limits) -> float:
    otg, inp, trajectory = Ruckig(1), InputParameter(1), Trajectory(1)
    inp.current_position = [0.0]
    inp.target_position = [distance]
    inp.max_velocity = [limits.speed]
    inp.max_acceleration = [limits.acceleration]
    inp.max_jerk = [limits.jerk]
    otg.calculate(inp, trajectory)
    return trajectory.duration


@pytest.mark.parametrize(
    "limits",
    [Limits(0.55, 4.5, 120.0), Limits(0.25, 3.0, 60.0), Limits(2.0, 1.0, 5.0), Limits(0.1, 20.0, 1000.0)],
)
def test_closed_form_duration_equals_ruckig(limits):
    # Short moves (pure jerk), medium (acceleration-limited) and long (cruising).
    for d in np.concatenate([np.geomspace(1e-6, 1.0, 60), [0.0]]):
        assert rest_to_rest_duration(d, limits) == pytest.approx(ruckig_duration(d, limits), abs=1e-9)


@pytest.mark.parametrize("transfer", ["direct", "arch"])
def test_time_matrix_cycle_equals_the_planned_duration(transfer):
    motion = dataclasses.replace(CARTESIAN, transfer=transfer)
    geometry = DeltaGeometry()
    rng = np.random.default_rng(1)
    heads = random_workspace_points(geometry, 12, rng)
    home = np.array([0.0, 0.0, geometry.workspace_top])
    matrix = time_cost_matrix(heads, home, motion)
    order = rng.permutation(12)
    cycle = np.concatenate([[0], order + 1])
    plan = plan_motion(heads, order, home, motion)
    assert matrix[cycle, np.roll(cycle, -1)].sum() == pytest.approx(plan.duration, rel=1e-12)
    assert np.all(matrix >= 0) and np.all(np.diag(matrix) == 0)


@pytest.mark.parametrize("transfer", ["direct", "arch"])
def test_transfers_are_symmetric_and_the_pick_is_charged_to_its_head(transfer):
    motion = dataclasses.replace(CARTESIAN, transfer=transfer)
    geometry = DeltaGeometry()
    heads = random_workspace_points(geometry, 20, np.random.default_rng(2))
    matrix = time_cost_matrix(heads, np.array([0.0, 0.0, geometry.workspace_top]), motion)
    assert matrix.shape == (21, 21)
    approach = rest_to_rest_duration(motion.approach_distance, Limits(0.25, 3.0, 60.0))
    pick = 2 * approach + motion.dwell_time
    transfer_part = matrix.copy()
    transfer_part[:, 1:] -= pick
    np.fill_diagonal(transfer_part, 0.0)
    assert np.allclose(transfer_part, transfer_part.T, atol=1e-12)
    assert np.all(transfer_part[~np.eye(21, dtype=bool)] > 0)


@pytest.mark.parametrize("transfer", ["direct", "arch"])
def test_the_planning_matrix_ranks_every_tour_as_the_full_time_matrix_does(transfer):
    motion = dataclasses.replace(CARTESIAN, transfer=transfer)
    geometry = DeltaGeometry()
    rng = np.random.default_rng(4)
    heads = random_workspace_points(geometry, 15, rng)
    home = np.array([0.0, 0.0, geometry.workspace_top])
    full = time_cost_matrix(heads, home, motion)
    reduced = planning_time_matrix(heads, home, motion)
    off = ~np.eye(16, dtype=bool)
    assert np.allclose(reduced, reduced.T, atol=1e-12) and reduced[off].min() == 0.0
    offsets = []
    for _ in range(20):
        cycle = np.concatenate([[0], rng.permutation(15) + 1])
        offsets.append(cycle_cost(full, cycle) - cycle_cost(reduced, cycle))
    # The same constant for every tour: N pick cycles and N + 1 times the shortest transfer.
    assert np.ptp(offsets) < 1e-9
    transfers = full.copy()
    transfers[:, 1:] -= pick_cycle_time(motion)
    np.fill_diagonal(transfers, 0.0)
    assert offsets[0] == pytest.approx(15 * pick_cycle_time(motion) + 16 * transfers[off].min(), abs=1e-9)


def test_segments_are_straight_and_approach_is_vertical():
    motion = CARTESIAN
    geometry = DeltaGeometry()
    heads = random_workspace_points(geometry, 5, np.random.default_rng(3))
    plan = plan_motion(heads, np.arange(5), np.array([0.0, 0.0, geometry.workspace_top]), motion)
    reference = joint_reference(plan, geometry, 0.002)
    for k, segment in enumerate(plan.segments):
        start, stop = reference.segment_bounds[k]
        path = reference.tcp[start:stop]
        if segment.length > 0:
            direction = (segment.end - segment.start) / segment.length
            offsets = path - segment.start
            off_line = offsets - np.outer(offsets @ direction, direction)
            assert np.max(np.linalg.norm(off_line, axis=1)) < 1e-12
        if segment.kind in ("approach", "retreat"):
            assert np.allclose(path[:, :2], segment.end[:2], atol=1e-12)  # straight down the nozzle axis
        # Each sample is commanded for the step it starts: a segment begins at its start,
        # and the next one begins where this one ends.
        assert np.allclose(path[0], segment.start, atol=1e-12)
        if k + 1 < len(plan.segments):
            nxt = reference.tcp[reference.segment_bounds[k + 1][0]]
            assert np.allclose(nxt, segment.end, atol=1e-12)


@pytest.mark.parametrize("transfer", ["direct", "arch"])
def test_default_limits_keep_the_shoulders_within_theirs(transfer):
    motion = dataclasses.replace(CARTESIAN, transfer=transfer)
    geometry = DeltaGeometry()
    rng = np.random.default_rng(4)
    # Heads at the top rim are the hard case: the arm is most stretched upwards there.
    heads = random_workspace_points(geometry, 40, rng)
    rim = np.linspace(0, 2 * np.pi, 8, endpoint=False)
    heads[:8] = np.column_stack([0.3 * np.cos(rim), 0.3 * np.sin(rim), np.full(8, geometry.workspace_top)])
    plan = plan_motion(heads, rng.permutation(40), np.array([0.0, 0.0, geometry.workspace_top]), motion)
    reference = joint_reference(plan, geometry, 0.002)
    assert np.abs(reference.qdot).max() <= geometry.max_joint_velocity
    acceleration = np.diff(reference.qdot, axis=0) / reference.dt
    assert np.abs(acceleration).max() <= geometry.max_joint_acceleration


def test_transfer_limits_come_from_the_scenario():
    motion = dataclasses.replace(CARTESIAN, tcp_max_speed=0.3)
    assert transfer_limits(motion).speed == 0.3
    slow = rest_to_rest_duration(0.3, transfer_limits(motion))
    fast = rest_to_rest_duration(0.3, transfer_limits(CARTESIAN))
    assert slow > fast
