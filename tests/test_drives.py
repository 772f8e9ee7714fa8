"""The shoulder drives: a gearmotor carries the arm's weight as statics says, its torque is clipped
to its envelope in the physics, and a bad drive table is a one-line error naming the key."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest

from safpick.sim import names
from safpick.sim.arm_model import build_arm_spec
from safpick.sim.cli import main
from safpick.sim.crop import CropConfig
from safpick.sim.drives import ShoulderDrive
from safpick.sim.dynamics import ArmDynamics, holding_torques
from safpick.sim.robot import DeltaGeometry, ik, workspace_grid

GEARMOTOR = ShoulderDrive(model="gearmotor")


def test_the_default_drive_is_the_datasheets():
    """SGM7J-04A (4.46 N m peak, 6000 rpm) through an NPT025 at i = 20, 95 % efficient."""
    assert GEARMOTOR.peak_torque == pytest.approx(84.74)
    assert GEARMOTOR.rated_torque == pytest.approx(24.13)
    assert GEARMOTOR.no_load_speed == pytest.approx(31.4)
    assert GEARMOTOR.armature == pytest.approx(0.03144)
    limit = GEARMOTOR.torque_limit([0.0, -5.0, 5.0, 31.4, 100.0])
    assert limit[0] == pytest.approx(84.74) and limit[1] == limit[2] == pytest.approx(84.74 * (1 - 5 / 31.4))
    assert limit[3] == pytest.approx(0.0) and limit[4] == 0.0


def _arm_model(drive: ShoulderDrive) -> mujoco.MjModel:
    return build_arm_spec(drive=drive).compile()


def _hold(model: mujoco.MjModel, angles: np.ndarray, seconds: float = 1.5) -> tuple[np.ndarray, np.ndarray]:
    """Command the shoulders to ``angles`` from the assembled home pose; the settled shoulder angles
    and the actuators' total torque per shoulder."""
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    act = lambda name: mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, name)  # noqa: E731
    joint = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, names.shoulder_joint(a)) for a in names.ARMS]
    position = [act(names.position_actuator(a)) for a in names.ARMS]
    velocity = [act(names.velocity_actuator(a)) for a in names.ARMS]
    # Ramp the target over the first half so the loops stay closed, then hold.
    start = data.qpos[model.jnt_qposadr[joint]].copy()
    steps = round(seconds / model.opt.timestep)
    for k in range(steps):
        share = min(1.0, 2 * k / steps)
        data.ctrl[position] = start + share * (angles - start)
        mujoco.mj_step(model, data)
    torque = data.actuator_force[position] + data.actuator_force[velocity]
    return data.qpos[model.jnt_qposadr[joint]].copy(), torque


def test_a_gearmotor_holds_the_platform_with_the_torques_statics_predicts():
    """Across the workspace, the physics' holding torques (the actuators carry the weight now) match
    the closed-form statics at the measured angles within 5 %. Coulomb friction is off here: with it
    the torque that holds still is any value within the friction band, not one number."""
    geometry, dynamics = DeltaGeometry(), ArmDynamics()
    model = _arm_model(dataclasses.replace(GEARMOTOR, coulomb_friction=0.0))
    grid = workspace_grid(geometry, spacing=0.05)
    points = grid[np.random.default_rng(7).choice(len(grid), size=8, replace=False)]
    angles, reachable = ik(geometry, points)
    assert reachable.all()
    for target in angles:
        held, torque = _hold(model, target)
        expected = holding_torques(geometry, dynamics, held)[0]
        assert np.linalg.norm(torque - expected) <= 0.05 * np.linalg.norm(expected), (
            target,
            torque,
            expected,
        )
        assert np.abs(held - target).max() < 1e-3  # the servo loop holds it there


@pytest.mark.parametrize(
    "drive",
    [
        ShoulderDrive(model="ideal"),
        dataclasses.replace(GEARMOTOR, gravity_compensation=True, coulomb_friction=0.0),
    ],
    ids=["ideal", "gearmotor with gravity compensation"],
)
def test_gravity_compensation_leaves_the_weight_to_mujoco(drive):
    """The first stage's servos, or a gearmotor for comparison: gravity compensation holds the arm,
    the actuators hold nothing."""
    geometry = DeltaGeometry()
    model = _arm_model(drive)
    target = ik(geometry, np.array([[0.05, -0.05, -0.8]]))[0][0]
    _, torque = _hold(model, target)
    assert np.abs(torque).max() < 0.02 * np.abs(holding_torques(geometry, ArmDynamics(), target)).max()


def test_the_drive_envelope_clips_the_torque_at_every_step_at_the_speed_the_shoulder_has():
    """Commanded far beyond what the drive can give (a step of 1.5 rad), the shoulders accelerate
    under the drive's limit, step by step in the physics: driving, the torque never exceeds
    T_peak (1 - speed / w_0) at the speed the shoulder has at that step and meets it while the loop
    asks for more; braking, it never exceeds T_peak."""
    from safpick.sim.arm_model import ShoulderJoint

    model = _arm_model(GEARMOTOR)
    joint = ShoulderJoint.of(ArmDynamics(), GEARMOTOR)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    dofs = [
        model.jnt_dofadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, names.shoulder_joint(a))]
        for a in names.ARMS
    ]
    act = lambda name: mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, name)  # noqa: E731
    position = [act(names.position_actuator(a)) for a in names.ARMS]
    velocity = [act(names.velocity_actuator(a)) for a in names.ARMS]
    start = data.qpos[
        [
            model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, names.shoulder_joint(a))]
            for a in names.ARMS
        ]
    ].copy()
    target = start + np.array([0.8, 0.8, 0.8])  # all three down together: the platform drops straight
    data.ctrl[position], data.ctrl[velocity] = joint.controls(target, np.zeros(3))
    at_envelope = []
    for _ in range(150):
        speed = data.qvel[dofs].copy()  # a step's forces come from the state it starts in
        mujoco.mj_step(model, data)
        torque = data.qfrc_actuator[dofs]
        envelope = GEARMOTOR.torque_limit(speed)
        driving = torque * speed > 0
        assert np.all(np.abs(torque) <= GEARMOTOR.peak_torque * (1 + 1e-9))
        assert np.all(np.abs(torque[driving]) <= envelope[driving] + 1e-6)
        at_envelope += list(speed[driving & (np.abs(np.abs(torque) - envelope) < 1e-6)])
    # It ran at the envelope at speeds where the drive had visibly less than its standstill peak.
    assert at_envelope and max(np.abs(at_envelope)) > 0.2 * GEARMOTOR.no_load_speed


@pytest.mark.parametrize(
    ("line", "fragment"),
    [
        ("motor_peak_torque = 0", "robot.drive.motor_peak_torque must lie in (0, 1000] N m, got 0.0"),
        ("motor_rated_torque = -1", "robot.drive.motor_rated_torque must lie in (0, 1000] N m"),
        ("motor_no_load_speed = 0", "robot.drive.motor_no_load_speed must lie in (0, 2000] rad/s"),
        ("gearbox_ratio = 0", "robot.drive.gearbox_ratio must lie in [1, 1000], got 0.0"),
        ("gearbox_efficiency = 1.2", "robot.drive.gearbox_efficiency must lie in (0, 1], got 1.2"),
        ("gearbox_efficiency = 0", "robot.drive.gearbox_efficiency must lie in (0, 1], got 0.0"),
        ("coulomb_friction = -0.1", "robot.drive.coulomb_friction must lie in [0, 1000] N m, got -0.1"),
        ('model = "servo"', "robot.drive.model must be one of gearmotor, ideal, got 'servo'"),
        (
            "motor_rated_torque = 5.0",
            "robot.drive.motor_rated_torque (5.0) must not exceed motor_peak_torque",
        ),
        ("torque = 3", "unknown key 'robot.drive.torque'"),
        (
            'model = "ideal"\ngearbox_ratio = 10',
            "robot.drive.gearbox_ratio applies only with robot.drive.model = 'gearmotor'",
        ),
    ],
)
def test_a_bad_drive_is_one_line_naming_the_key(tmp_path, capsys, line, fragment):
    path = tmp_path / "bad.toml"
    path.write_text(f"[robot.drive]\n{line}\n")
    assert main(["scene", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and fragment in err and "Traceback" not in err


def test_a_drive_far_too_small_lags_the_plan_and_says_so():
    """A motor 22x too weak (3.8 N m at the shoulder, where the weight alone takes up to 3.1 N m):
    the physics lags, the executor's waits for the TCP to settle show in the executed
    time, the run reports time at the drive's limit, and every pick it reports was made: the TCP held
    within the pick tolerance of its head for the whole dwell, measured in the physics."""
    from safpick.sim import scenario as scenario_mod
    from safpick.sim.trial import run_stop

    sc = scenario_mod.load("paper-25")
    # The Cartesian timing asks what it asks whatever the drive (the drive timing would plan within it).
    sc = dataclasses.replace(sc, motion=dataclasses.replace(sc.motion, timing="cartesian"))
    # The first stage's pick rule (TCP within tolerance of the point through the dwell): the rigid crop.
    sc = dataclasses.replace(sc, crop=CropConfig(kind="rigid"))
    weak = dataclasses.replace(GEARMOTOR, motor_peak_torque=0.2, motor_rated_torque=0.1)
    strong = run_stop(dataclasses.replace(sc, drive=GEARMOTOR), 0, "lkh", seed=0).execution
    run = run_stop(dataclasses.replace(sc, drive=weak), 0, "lkh", seed=0, record=True)
    lagging = run.execution
    assert strong.saturated_time_s == 0.0 and strong.executed_time_s == pytest.approx(strong.predicted_time_s)
    assert lagging.saturated_time_s > 0.5
    # At the envelope: below the standstill peak wherever the shoulder was moving.
    assert 0.8 * weak.peak_torque < lagging.peak_shoulder_torque_n_m <= weak.peak_torque
    assert lagging.executed_time_s > lagging.predicted_time_s + 0.5
    # Every pick it reports was made: the TCP, as the physics traced it, stayed within the pick
    # tolerance of its head through the dwell, which starts when the TCP has arrived.
    points, trace = run.problem.instance.points, run.execution.trace
    dwell = sc.motion.dwell_time
    for pick in run.execution.picks:
        if pick.picked:
            during = (trace.time >= pick.arrive_time_s) & (trace.time <= pick.arrive_time_s + dwell - 0.01)
            off = np.linalg.norm(trace.tcp[during] - points[pick.point], axis=1)
            assert during.any() and off.max() <= sc.motion.pick_tolerance
    assert lagging.missed > 0
