"""The drive timing: limits hold on what is played, it beats the Cartesian limits where the drives
allow more, it differs across the workspace as the Jacobian says, the batched time matrix matches
the full timing, and the inverse dynamics it uses match the physics."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest

from safpick.sim import names
from safpick.sim.arm_model import build_arm_spec
from safpick.sim.drive_limits import ArmTiming, constraint_rows, initial_scale
from safpick.sim.drives import ShoulderDrive
from safpick.sim.dynamics import ArmDynamics, LumpedDynamics
from safpick.sim.excite import random_workspace_points
from safpick.sim.joint_path import JointPath
from safpick.sim.motion import (
    MotionConfig,
    approach_point,
    joint_reference,
    on_control_grid,
    plan_motion,
    rest_to_rest_duration,
    time_cost_matrix,
    transfer_limits,
    transfer_path,
)
from safpick.sim.paths import arch, line
from safpick.sim.robot import DeltaGeometry, fk, ik, jacobian
from safpick.sim.topp import path_grid, time_path, toppra_speeds
from safpick.sim.topp_batch import parameterise_batch

GEOMETRY = DeltaGeometry()
GEARMOTOR = ShoulderDrive(model="gearmotor")
DRIVE = MotionConfig(timing="drive")
ARM = ArmTiming.of(GEOMETRY, ArmDynamics(), GEARMOTOR, DRIVE.torque_share)
DT = 0.002


def _played_limits(q: np.ndarray, qdot: np.ndarray, arm: ArmTiming, dt: float) -> tuple[float, float, float]:
    """The largest ratio of speed, acceleration and torque to its limit along a played reference
    (angles and rates every ``dt``), the acceleration by differencing the rates and the torque by the
    inverse dynamics at those rates."""
    qdd = np.gradient(qdot, dt, axis=0)
    torque = arm.torques(q, qdot, qdd)
    return (
        float(np.abs(qdot).max() / arm.max_speed),
        float(np.abs(qdd).max() / arm.max_acceleration),
        float(np.max(np.abs(torque) / arm.torque_limit(qdot))),
    )


@pytest.mark.parametrize(
    "drive",
    [GEARMOTOR, dataclasses.replace(GEARMOTOR, motor_peak_torque=0.7, motor_rated_torque=0.3)],
    ids=["default", "small"],
)
def test_the_played_reference_keeps_every_joint_limit(drive):
    """Along a whole plan (arches, approaches, retreats), sampled at the control step: joint speed,
    acceleration and torque (the lumped inverse dynamics, weight included) stay within their
    limits. With the small drive (15 % of the torque) the torque is what binds, and still holds."""
    arm = ArmTiming.of(GEOMETRY, ArmDynamics(), drive, DRIVE.torque_share)
    rng = np.random.default_rng(4)
    heads = random_workspace_points(GEOMETRY, 10, rng)
    plan = plan_motion(heads, rng.permutation(10), GEOMETRY.home_tcp, DRIVE, DT, arm)
    reference = joint_reference(plan, GEOMETRY, DT)
    speed, accel, torque = _played_limits(reference.q, reference.qdot, arm, DT)
    # Differencing at 2 ms smears a 20 ms jerk ramp by at most a few per mille.
    assert speed <= 1 + 1e-6 and accel <= 1.01 and torque <= 1.01
    # Something binds: the timing is not merely slow.
    assert max(speed, accel, torque) > 0.97
    if drive is not GEARMOTOR:
        assert torque > 0.97
    # The TCP follows the planned path: the reference's points lie on the segments' paths.
    np.testing.assert_allclose(fk(GEOMETRY, reference.q), reference.tcp, atol=1e-9)


def test_the_timing_law_meets_every_limit_by_inverse_dynamics_on_random_arches():
    """The timing's own check, sampled at 0.5 ms on 25 random arches across the workspace."""
    rng = np.random.default_rng(5)
    points = random_workspace_points(GEOMETRY, 50, rng) + np.array([0.0, 0.0, 0.03])
    for a, b in points.reshape(25, 2, 3):
        move = time_path(arch(a, b, max(a[2], b[2]) + 0.04, 0.03), ARM)
        times = np.arange(0.0, move.duration, 0.5e-3)
        q, qd, qdd = move.joint_motion(times)
        torque = ARM.torques(q, qd, qdd)
        assert np.abs(qd).max() <= ARM.max_speed * (1 + 1e-6)
        assert np.abs(qdd).max() <= ARM.max_acceleration * (1 + 1e-6)
        assert np.all(np.abs(torque) <= ARM.torque_limit(qd) + 1e-6)


def test_the_drive_timing_is_no_slower_than_the_cartesian_where_the_drives_allow_more():
    """At 5 rad/s and 50 rad/s^2 the shoulders allow more than the Cartesian 0.55 m/s and 4.5 m/s^2
    everywhere in the workspace (the Jacobian's smallest singular value there is 0.12 m/rad): every
    transfer and approach is at least as fast under the drive timing, on the same control grid."""
    rng = np.random.default_rng(6)
    heads = random_workspace_points(GEOMETRY, 20, rng)
    cartesian = MotionConfig(timing="cartesian")
    for timing, arm in ((cartesian, None), (DRIVE, ARM)):
        matrix = time_cost_matrix(heads, GEOMETRY.home_tcp, timing, DT, arm=arm)
        if arm is None:
            slow = matrix
        else:
            fast = matrix
    off = ~np.eye(len(slow), dtype=bool)
    assert np.all(fast[off] <= slow[off])
    assert np.median(fast[off] / slow[off]) < 0.8


def test_a_fixed_length_transfer_takes_as_long_as_the_jacobian_says_where_it_happens():
    """A 10 cm straight move, centred at several places and in several directions: its time falls
    as the shoulders' speed limit, mapped through the Jacobian, lets the TCP move faster along it.
    The drive timing's durations differ by over 20 % across the workspace, where the Cartesian
    timing gives one duration for all; the ranking follows the TCP speed the Jacobian allows."""
    rng = np.random.default_rng(7)
    centres = random_workspace_points(GEOMETRY, 12, rng)
    directions = rng.normal(size=(12, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    durations, allowed = [], []
    for centre, direction in zip(centres, directions, strict=True):
        a, b = centre - 0.05 * direction, centre + 0.05 * direction
        durations.append(time_path(line(a, b), ARM).duration)
        q, _ = ik(GEOMETRY, centre[None])
        rates = np.linalg.solve(jacobian(GEOMETRY, q)[0], direction)
        allowed.append(ARM.max_speed / np.abs(rates).max())  # the TCP speed the shoulders allow there
    durations, allowed = np.array(durations), np.array(allowed)
    assert durations.max() / durations.min() > 1.2
    cartesian = rest_to_rest_duration(0.1, transfer_limits(MotionConfig(timing="cartesian")))
    assert np.all(durations < cartesian)
    # Rank correlation between time and the allowed speed: strongly negative.
    rank = lambda v: np.argsort(np.argsort(v))  # noqa: E731
    assert np.corrcoef(rank(durations), rank(allowed))[0, 1] < -0.8


def test_the_batched_passes_equal_toppra_on_the_same_grid():
    """The time matrix's numpy TOPP-RA is TOPP-RA: on toppra's own grid, the same durations."""
    rng = np.random.default_rng(8)
    points = random_workspace_points(GEOMETRY, 16, rng) + np.array([0.0, 0.0, 0.03])
    for a, b in points.reshape(8, 2, 3):
        path = arch(a, b, max(a[2], b[2]) + 0.04, 0.03)
        unfiltered = dataclasses.replace(ARM, filter_time=0.0)
        grid = path_grid(path)
        samples = JointPath(path, GEOMETRY).samples(grid)
        rows = constraint_rows(unfiltered, samples, None, initial_scale(path, grid))
        with_axis = dataclasses.replace(
            rows, **{f.name: getattr(rows, f.name)[None] for f in dataclasses.fields(rows)}
        )
        x = parameterise_batch(with_axis, np.diff(grid)[None])[0]
        batched = float(np.sum(2 * np.diff(grid) / (np.sqrt(x[1:]) + np.sqrt(x[:-1]))))
        sdot = toppra_speeds(JointPath(path, GEOMETRY), grid, unfiltered, None, initial_scale(path, grid))
        assert batched == pytest.approx(float(np.sum(2 * np.diff(grid) / (sdot[1:] + sdot[:-1]))), rel=1e-6)


FAST_ARM = DeltaGeometry(max_joint_velocity=15.0, max_joint_acceleration=300.0, max_joint_jerk=30000.0)
SMALL_DRIVE = dataclasses.replace(GEARMOTOR, motor_peak_torque=0.446, motor_rated_torque=0.127)
MARGINAL_DRIVE = dataclasses.replace(GEARMOTOR, motor_peak_torque=0.35, motor_rated_torque=0.1)
"""Just strong enough to hold the arm everywhere (3.98 N m to plan with, 3.19 N m to hold)."""


@pytest.mark.parametrize(
    "geometry, drive",
    [(GEOMETRY, GEARMOTOR), (FAST_ARM, SMALL_DRIVE), (GEOMETRY, MARGINAL_DRIVE)],
    ids=["default", "fast arm, drive 0.1x: torque binds", "a drive that barely holds the arm"],
)
def test_the_time_matrix_matches_the_full_timing_within_two_percent(geometry, drive):
    """Every entry of the drive-timed matrix (transfer and pick cycle, on the control grid) against
    the plan's own toppra timing of the same moves: within 2 % per pair, 1 % on average; also where
    a small drive's torque is what binds (its envelope linearised where the timing runs)."""
    arm = ArmTiming.of(geometry, ArmDynamics(), drive, DRIVE.torque_share)
    rng = np.random.default_rng(9)
    heads = random_workspace_points(geometry, 10, rng)
    home = geometry.home_tcp
    matrix = time_cost_matrix(heads, home, DRIVE, DT, arm=arm)
    points = np.vstack([home, [approach_point(h, DRIVE) for h in heads]])
    errors = []
    for i in range(len(points)):
        for j in range(len(points)):
            if i == j:
                continue
            path = transfer_path(points[i], points[j], "arch", DRIVE.arch_clearance, DRIVE.blend_radius)
            exact = float(on_control_grid(time_path(path, arm).duration, DT))
            if j > 0:
                above, head = points[j], heads[j - 1]
                approach = time_path(line(above, head), arm, path_speed=DRIVE.approach_speed).duration
                exact += 2 * float(on_control_grid(approach, DT)) + DRIVE.dwell_time
            errors.append(matrix[i, j] / exact - 1)
    errors = np.array(errors)
    assert np.abs(errors).max() <= 0.02 and np.abs(errors).mean() <= 0.01


def test_the_time_matrix_of_fifty_heads_is_finite_positive_and_symmetric():
    """n = 50: 1275 transfers timed in batches, every one finite and positive (the timing itself is
    benchmarks/bench_timing.py's to measure)."""
    rng = np.random.default_rng(10)
    heads = random_workspace_points(GEOMETRY, 50, rng)
    matrix = time_cost_matrix(heads, GEOMETRY.home_tcp, DRIVE, DT, arm=ARM)
    off = ~np.eye(51, dtype=bool)
    assert np.all(np.isfinite(matrix)) and np.all(matrix[off] > 0)
    # Transfers are timed once per pair (the timing is the same reversed): symmetric without picks.
    transfers = time_cost_matrix(heads, GEOMETRY.home_tcp, DRIVE, DT, include_pick=False, arm=ARM)
    np.testing.assert_array_equal(transfers, transfers.T)


@pytest.mark.parametrize("drive", [GEARMOTOR, MARGINAL_DRIVE], ids=["default", "barely holds the arm"])
def test_a_path_takes_as_long_backwards(drive):
    """The inverse dynamics are the same reversed in time, so is the optimal timing: the matrix times
    each pair once and a retreat runs its approach backwards. The full timing agrees within 1 %
    forwards and backwards, also where the torque binds (where the envelope is linearised where the
    timing runs, in both directions alike)."""
    arm = ArmTiming.of(GEOMETRY, ArmDynamics(), drive, DRIVE.torque_share)
    points = random_workspace_points(GEOMETRY, 16, np.random.default_rng(11)) + np.array([0.0, 0.0, 0.03])
    for a, b in points.reshape(8, 2, 3):
        forwards = time_path(transfer_path(a, b, "arch", 0.04, 0.03), arm).duration
        backwards = time_path(transfer_path(b, a, "arch", 0.04, 0.03), arm).duration
        assert backwards == pytest.approx(forwards, rel=0.01)


def test_duplicate_heads_an_empty_sequence_and_no_approach_are_holds():
    """Moves of no length under the drive timing are holds of no time, as under the Cartesian one."""
    head = random_workspace_points(GEOMETRY, 1, np.random.default_rng(12))[0]
    twice = plan_motion(np.array([head, head]), np.array([0, 1]), GEOMETRY.home_tcp, DRIVE, DT, ARM)
    once = plan_motion(np.array([head]), np.array([0]), GEOMETRY.home_tcp, DRIVE, DT, ARM)
    # The second pick of the same head: no transfer, one more approach, dwell and retreat.
    cycle = sum(
        float(on_control_grid(s.duration, DT))
        for s in once.segments
        if s.kind in ("approach", "dwell", "retreat")
    )
    assert twice.duration == pytest.approx(once.duration + cycle, abs=1e-9)
    assert [s.duration for s in twice.segments if s.kind == "transfer"][1] == 0.0
    joint_reference(twice, GEOMETRY, DT)  # plays
    empty = plan_motion(np.zeros((0, 3)), np.zeros(0, dtype=np.int64), GEOMETRY.home_tcp, DRIVE, DT, ARM)
    assert empty.duration == 0.0 and joint_reference(empty, GEOMETRY, DT).q.shape[1] == 3
    flat = dataclasses.replace(DRIVE, approach_distance=0.0)
    plan = plan_motion(np.array([head]), np.array([0]), GEOMETRY.home_tcp, flat, DT, ARM)
    matrix = time_cost_matrix(np.array([head]), GEOMETRY.home_tcp, flat, DT, arm=ARM)
    assert matrix[0, 1] + matrix[1, 0] == pytest.approx(plan.duration, rel=0.02)


def test_direct_transfers_under_the_drive_timing():
    """transfer = 'direct' is one straight move per transfer, and faster than the arch."""
    heads = random_workspace_points(GEOMETRY, 6, np.random.default_rng(13))
    direct = dataclasses.replace(DRIVE, transfer="direct")
    fast = plan_motion(heads, np.arange(6), GEOMETRY.home_tcp, direct, DT, ARM)
    slow = plan_motion(heads, np.arange(6), GEOMETRY.home_tcp, DRIVE, DT, ARM)
    assert all(s.move.joints.path.kind == "line" for s in fast.segments if s.move is not None)
    assert fast.duration < slow.duration


def test_the_lumped_model_predicts_the_torques_the_physics_takes():
    """The arm alone, gearmotor without friction, driven along a fast 3D Lissajous path (up to
    5.5 rad/s, 230 rad/s^2): the lumped model's torques at the measured angles, rates and
    accelerations match the actuators' within 10 % RMS of the torque. MuJoCo integrates the servo
    damping implicitly, so the torque that acted is the actuators' force less kv times the step's
    change in rate."""
    drive = dataclasses.replace(GEARMOTOR, coulomb_friction=0.0, viscous_friction=0.0)
    dynamics = ArmDynamics()
    model = build_arm_spec(drive=drive).compile()
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    ident = lambda kind, name: mujoco.mj_name2id(model, kind, name)  # noqa: E731
    joints = [ident(mujoco.mjtObj.mjOBJ_JOINT, names.shoulder_joint(a)) for a in names.ARMS]
    position = [ident(mujoco.mjtObj.mjOBJ_ACTUATOR, names.position_actuator(a)) for a in names.ARMS]
    velocity = [ident(mujoco.mjtObj.mjOBJ_ACTUATOR, names.velocity_actuator(a)) for a in names.ARMS]
    qpos, dofs = model.jnt_qposadr[joints], model.jnt_dofadr[joints]
    dt = model.opt.timestep
    t = np.arange(round(1.5 / dt)) * dt
    ramp = np.minimum(1.0, t / 0.3)[:, None]
    w = 2 * np.pi / 0.75
    wiggle = np.stack([0.15 * np.sin(w * t), 0.12 * np.sin(2 * w * t), 0.05 * np.cos(w * t)], axis=1)
    reference, ok = ik(GEOMETRY, GEOMETRY.home_tcp + np.array([0.0, 0.0, -0.12]) + ramp * wiggle)
    assert ok.all()
    rates = np.gradient(reference, dt, axis=0)
    lead = dynamics.kv / dynamics.kp
    angles, speeds, forces = [], [], []
    for k in range(len(t)):
        data.ctrl[position] = reference[k] + lead * rates[k]
        data.ctrl[velocity] = 0.0
        angles.append(data.qpos[qpos].copy())
        speeds.append(data.qvel[dofs].copy())
        mujoco.mj_step(model, data)
        forces.append(data.actuator_force[position] + data.actuator_force[velocity])
    angles, speeds, forces = np.array(angles), np.array(speeds), np.array(forces)
    change = np.diff(speeds, axis=0, append=speeds[-1:])
    acted = forces - dynamics.kv * change
    predicted = LumpedDynamics.of(GEOMETRY, dynamics, drive).torques(
        angles, speeds, np.gradient(speeds, dt, axis=0)
    )
    settled = slice(round(0.4 / dt), None)
    error = predicted[settled] - acted[settled]
    assert np.abs(acted[settled]).max() > 10.0  # the path asks something of the drives
    assert np.sqrt(np.mean(error**2)) <= 0.10 * np.sqrt(np.mean(acted[settled] ** 2))


@pytest.mark.parametrize(
    "text, fragment",
    [
        ('[motion]\ntiming = "fast"', "motion.timing must be one of drive, cartesian, got 'fast'"),
        (
            "[motion]\ntcp_max_speed = 1.0",
            "motion.tcp_max_speed applies only with motion.timing = 'cartesian'",
        ),
        (
            '[motion]\ntiming = "cartesian"\nblend_radius = 0.02',
            "motion.blend_radius applies only with motion.timing = 'drive'",
        ),
        ("[motion]\nblend_radius = 0", "motion.blend_radius must lie in (0, 0.2] m, got 0"),
        (
            '[motion]\ntiming = "cartesian"\ntcp_max_speed = 1e-9',
            "motion.tcp_max_speed must lie in [0.01, 15] m/s",
        ),
        ("[motion]\ntorque_share = 1.5", "motion.torque_share must lie in (0, 1], got 1.5"),
        (
            "[robot.drive]\ngravity_compensation = 1",
            "robot.drive.gravity_compensation = 1: expected true or false",
        ),
        ("[robot.drive]\nmotor_peak_torque = 0.05\nmotor_rated_torque = 0.01", "the shoulders need up to"),
    ],
)
def test_bad_timing_input_is_one_line_naming_the_key(tmp_path, capsys, text, fragment):
    from safpick.sim.cli import main

    path = tmp_path / "bad.toml"
    path.write_text(text + "\n")
    assert main(["scene", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and fragment in err and "Traceback" not in err
