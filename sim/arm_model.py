"""The delta arm on its chassis as a ``mujoco.MjSpec``, built from a :class:`DeltaGeometry`.

Structure (world frame: x along the row, z up, ground at z = 0)::

    world
    ├── chassis            slide joint ``chassis_x`` along the row, position-servo drive
    │   └── arm_base       base plate, fixed at ``mount_height``; the arm frame of sim.robot
    │       └── upper_arm_i   hinge ``shoulder_i`` about the base-circle tangent
    │           └── rod_i_j   ball joint at the elbow (two rods per arm: a parallelogram)
    └── platform           free joint; closed to the six rod tips by ``connect`` equalities

The platform must be a child of the world to carry a free joint; the loop
equalities tie it to the rods wherever the chassis is. Every body is placed at
the IK home pose, so ``qpos0`` is already assembled (residual ~1e-16 m) and the
``home`` keyframe equals it.

Collision bits: MuJoCo tests a pair when ``contype_a & conaffinity_b`` or
``contype_b & conaffinity_a`` is non-zero. Arm geoms that can touch the crop
have ``contype = 0``, ``conaffinity = CROP_BIT``; crop geoms have
``contype = CROP_BIT``, ``conaffinity = 0``. So arm-crop pairs are tested, and
arm-arm, crop-crop, chassis and ground pairs never are: no self-collision of
the closed chains, and a cheap broadphase.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
from numpy.typing import NDArray

from safpick.sim import names
from safpick.sim.drives import ShoulderDrive
from safpick.sim.dynamics import TUBE_MASS_SHARE, ArmDynamics
from safpick.sim.ranges import check_ranges
from safpick.sim.robot import (
    DeltaGeometry,
    elbow_positions,
    home_angles,
    platform_offsets,
    shoulder_positions,
)
from safpick.sim.shipped import ASSET_DIR

CROP_BIT = 2
"""Set in crop geoms' contype and in arm geoms' conaffinity: arm-crop pairs only."""

DELTA_MESH_DIR = ASSET_DIR / "delta_arm" / "meshes"

# Stiff loop closures hold the parallelograms: with MuJoCo's soft defaults a fast transient can flip
# the platform into the other assembly mode (assets/delta_arm/README.md, "Loop closure").
LOOP_SOLREF = (0.005, 1.0)
LOOP_SOLIMP = (0.99, 0.999, 0.0001, 0.5, 2.0)


@dataclass(frozen=True)
class ShoulderJoint:
    """What the physics gets of a shoulder from its dynamics and its drive, and how it is commanded.

    Ideal drives: the first stage's split PD, a position and a velocity actuator each clamped on
    its own at ``max_torque``, the weight held by gravity compensation. A gearmotor, modelled per
    physics step in MuJoCo itself: the position actuator is the whole PD with the reference
    velocity fed forward (its command leads the position by kv/kp times that velocity), clamped at
    the drive's peak torque (its current limit); the velocity actuator, commanded 0, is the motor's
    back-EMF, -T_peak/w_0 x speed, unclamped, with the PD's own damping lowered by as much so the
    loop is the same PD below saturation; and the joint's actuator torque is clamped at the peak
    torque too, so braking is capped. Saturated, the torque is T_peak (1 - speed/w_0): the drive's
    envelope at the speed the shoulder really has, step by step.
    """

    armature: float
    damping: float
    frictionloss: float
    gravcomp: float
    """1: MuJoCo holds the arm's weight outside the actuators (ideal drives); 0: the drives do."""
    max_torque: float
    """The clamp of the position actuator (N m): ideal servos' limit, or the drive's peak torque."""
    gearmotor: bool
    kp: float
    pd_damping: float
    """The position actuator's damping for a gearmotor (kv less the back-EMF), N m s/rad."""
    back_emf: float
    """The velocity actuator's gain for a gearmotor (N m s/rad); the ideal servos' kv otherwise."""
    velocity_lead: float
    """kv/kp (s): a gearmotor's position command leads its reference by this times the velocity."""

    @classmethod
    def of(cls, dynamics: ArmDynamics, drive: ShoulderDrive) -> ShoulderJoint:
        if not drive.is_gearmotor:
            return cls(
                armature=dynamics.shoulder_armature,
                damping=dynamics.shoulder_damping,
                frictionloss=0.0,
                gravcomp=1.0,
                max_torque=dynamics.max_torque,
                gearmotor=False,
                kp=dynamics.kp,
                pd_damping=0.0,
                back_emf=dynamics.kv,
                velocity_lead=0.0,
            )
        back_emf = drive.peak_torque / drive.no_load_speed
        return cls(
            armature=drive.armature,
            damping=drive.viscous_friction,
            frictionloss=drive.coulomb_friction,
            gravcomp=1.0 if drive.gravity_compensation else 0.0,
            max_torque=drive.peak_torque,
            gearmotor=True,
            kp=dynamics.kp,
            pd_damping=dynamics.kv - back_emf,
            back_emf=back_emf,
            velocity_lead=dynamics.kv / dynamics.kp,
        )

    def controls(self, q: NDArray, qdot: NDArray) -> tuple[NDArray, NDArray]:
        """The position and velocity actuators' commands for reference angles and rates."""
        if not self.gearmotor:
            return q, qdot
        return q + self.velocity_lead * qdot, np.zeros_like(qdot)


CHASSIS_RANGES: dict[str, tuple[float, float, str]] = {
    # Field robots from a cart to a large tractor (the seed paper's chassis is 1.6 x 1.28 x 1.4 m,
    # 260 kg); drive gains and force to about a hundred times this one's. Every lower end open.
    "length": (0.0, 10.0, "m"),
    "width": (0.0, 10.0, "m"),
    "height": (0.0, 5.0, "m"),
    "mount_height": (0.0, 5.0, "m"),
    "track": (0.0, 10.0, "m"),
    "wheel_radius": (0.0, 2.0, "m"),
    "mass": (0.0, 5e4, "kg"),
    "drive_kp": (0.0, 1e8, "N/m"),
    "drive_kv": (0.0, 1e7, "N s/m"),
    "max_drive_force": (0.0, 1e6, "N"),
}
"""Valid range of each [robot.chassis] number (low, high, unit)."""


@dataclass(frozen=True)
class ChassisGeometry:
    """The high-clearance chassis (m, kg). Overall size from the seed paper, section 1.1.1."""

    length: float = 1.60
    width: float = 1.28
    height: float = 1.40
    mount_height: float = 1.35
    """Height of the arm's base plane above the ground (m)."""
    track: float = 0.60
    """Distance between the left and right wheels: they run in the furrows beside the row (m)."""
    wheel_radius: float = 0.22
    mass: float = 260.0
    drive_kp: float = 2.0e5
    """Drive position gain (N/m)."""
    drive_kv: float = 4.0e4
    """Drive damping gain (N s/m)."""
    max_drive_force: float = 4000.0

    def __post_init__(self) -> None:
        check_ranges("ChassisGeometry", self, CHASSIS_RANGES, frozenset(CHASSIS_RANGES))
        if self.mount_height > self.height:
            raise ValueError(
                f"ChassisGeometry.mount_height ({self.mount_height}) must not exceed height ({self.height})"
            )
        if self.track > self.width:
            raise ValueError(f"ChassisGeometry.track ({self.track}) must not exceed width ({self.width})")


# The names a scenario's [sim] table may give, and the MuJoCo options they stand for.
_INTEGRATORS = {
    "euler": mujoco.mjtIntegrator.mjINT_EULER,
    "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
    "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
    "rk4": mujoco.mjtIntegrator.mjINT_RK4,
}
_SOLVERS = {
    "newton": mujoco.mjtSolver.mjSOL_NEWTON,
    "cg": mujoco.mjtSolver.mjSOL_CG,
    "pgs": mujoco.mjtSolver.mjSOL_PGS,
}


MAX_LOOP_GAP = 1.0e-3
"""The step check's limit on the delta's loop closures in free motion (m): ``scene --step`` (and a
run or trial whose [sim] differs from the shipped settings) fails a timestep that lets them open
further in its random moves, as the solver then no longer holds the parallel linkage."""
MAX_RUN_LOOP_GAP = 5.0e-3
"""The same limit for an executed run (m), where contacts with the crop and full-speed moves load
the loops: valid runs of the shipped settings open them to 1.24 mm (the main job's 288 stops, median
0.90 mm), while too coarse a timestep opens them by 20-90 mm. A run stops at the step it is
exceeded, as if it diverged, and the picks it had not finished are not counted."""


@dataclass(frozen=True)
class SimConfig:
    """Physics timing and solver: the ``[sim]`` table of a scenario file.

    Kept beside the spec builder because :meth:`apply` writes it into a spec's options.
    ``control_dt`` (the executor's control period) must be a whole number of timesteps.
    """

    timestep: float = 0.002
    """Physics step (s). 2 ms meets the settling and loop-closure checks (tests/test_physics.py)
    and keeps a stop cell with crop contacts above 50x real time (benchmarks/bench_cell.py)."""
    control_dt: float = 0.002
    integrator: str = "implicitfast"
    solver: str = "newton"
    iterations: int = 50
    ls_iterations: int = 20

    def __post_init__(self) -> None:
        # Ranges: below 10 us a stop's minutes of simulated time would take hours of stepping; above
        # 10 ms the loops open (scene --step); a servo loop slower than 100 Hz is no delta's.
        if not (math.isfinite(self.timestep) and 1e-5 <= self.timestep <= 0.01):
            raise ValueError(f"sim.timestep must lie in [1e-05, 0.01] s, got {self.timestep!r}")
        if not (math.isfinite(self.control_dt) and self.timestep <= self.control_dt <= 0.01):
            raise ValueError(
                f"sim.control_dt must lie in [sim.timestep, 0.01] s (a servo loop of 100 Hz or faster), "
                f"got {self.control_dt!r}"
            )
        ratio = self.control_dt / self.timestep
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise ValueError(
                f"sim.control_dt ({self.control_dt}) must be a whole multiple of sim.timestep "
                f"({self.timestep})"
            )
        if self.integrator not in _INTEGRATORS:
            raise ValueError(f"sim.integrator must be one of {tuple(_INTEGRATORS)}, got {self.integrator!r}")
        if self.solver not in _SOLVERS:
            raise ValueError(f"sim.solver must be one of {tuple(_SOLVERS)}, got {self.solver!r}")
        for key in ("iterations", "ls_iterations"):
            if not 1 <= getattr(self, key) <= 1000:
                raise ValueError(f"sim.{key} must lie in [1, 1000], got {getattr(self, key)!r}")

    @property
    def n_substeps(self) -> int:
        return round(self.control_dt / self.timestep)

    def apply(self, spec: mujoco.MjSpec) -> None:
        """Set the spec's timestep, integrator and solver options (``control_dt`` is the executor's)."""
        spec.option.timestep = self.timestep
        spec.option.integrator = _INTEGRATORS[self.integrator]
        spec.option.solver = _SOLVERS[self.solver]
        spec.option.iterations = self.iterations
        spec.option.ls_iterations = self.ls_iterations


def _quat_from_z(direction: np.ndarray) -> np.ndarray:
    """Unit quaternion (wxyz) turning +z onto ``direction``."""
    d = direction / np.linalg.norm(direction)
    z = np.array([0.0, 0.0, 1.0])
    axis = np.cross(z, d)
    s = np.linalg.norm(axis)
    c = float(np.dot(z, d))
    if s < 1e-12:
        return np.array([1.0, 0.0, 0.0, 0.0]) if c > 0 else np.array([0.0, 1.0, 0.0, 0.0])
    angle = math.atan2(s, c)
    axis = axis / s
    return np.concatenate([[math.cos(angle / 2)], math.sin(angle / 2) * axis])


def _quat_about_z(angle: float) -> np.ndarray:
    return np.array([math.cos(angle / 2), 0.0, 0.0, math.sin(angle / 2)])


def _quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ]
    )


def _rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    out = np.zeros(3)
    mujoco.mju_rotVecQuat(out, v, q)
    return out


def _conjugate(q: np.ndarray) -> np.ndarray:
    return np.array([q[0], -q[1], -q[2], -q[3]])


def _add_materials(spec: mujoco.MjSpec) -> None:
    palette = {
        "steel": (0.55, 0.57, 0.60, 1.0),
        "chassis_paint": (0.85, 0.45, 0.10, 1.0),
        "rubber": (0.08, 0.08, 0.08, 1.0),
        "carbon": (0.15, 0.15, 0.17, 1.0),
        "aluminium": (0.78, 0.79, 0.80, 1.0),
        "nozzle": (0.20, 0.45, 0.85, 1.0),
        "ground": (0.45, 0.36, 0.25, 1.0),
    }
    for name, rgba in palette.items():
        mat = spec.add_material(name=name)
        mat.rgba = list(rgba)


def _add_meshes(spec: mujoco.MjSpec) -> None:
    for mesh_name in ("base_plate", "platform_plate", "nozzle"):
        spec.add_mesh(name=mesh_name, file=f"{mesh_name}.stl")


def _visual(body: mujoco.MjsBody, **kwargs: object) -> mujoco.MjsGeom:
    """A geom that is drawn but never collides and adds no mass."""
    geom = body.add_geom(contype=0, conaffinity=0, group=1, density=0, **kwargs)
    return geom


def _build_chassis(spec: mujoco.MjSpec, chassis: ChassisGeometry) -> mujoco.MjsBody:
    body = spec.worldbody.add_body(name=names.CHASSIS_BODY, pos=[0, 0, 0])
    body.add_joint(
        name=names.CHASSIS_JOINT,
        type=mujoco.mjtJoint.mjJNT_SLIDE,
        axis=[1, 0, 0],
        damping=0.0,
    )
    half_l, half_w = chassis.length / 2, chassis.width / 2
    beam = 0.04
    top = chassis.height - beam
    # Mass sits in an invisible box; the visible frame has none (density 0).
    body.add_geom(
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[half_l - 0.1, half_w - 0.1, 0.05],
        pos=[0, 0, top],
        mass=chassis.mass,
        contype=0,
        conaffinity=0,
        group=3,
    )
    leg_x = half_l - beam
    leg_y = chassis.track / 2
    for sx in (-1, 1):
        for sy in (-1, 1):
            _visual(
                body,
                type=mujoco.mjtGeom.mjGEOM_BOX,
                size=[beam, beam, (top - chassis.wheel_radius) / 2],
                pos=[sx * leg_x, sy * leg_y, (top + chassis.wheel_radius) / 2],
                material="chassis_paint",
            )
            _visual(
                body,
                type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                size=[chassis.wheel_radius, 0.06, 0],
                pos=[sx * leg_x, sy * leg_y, chassis.wheel_radius],
                quat=[math.sqrt(0.5), math.sqrt(0.5), 0, 0],
                material="rubber",
            )
    # Frame members stay out of the upper arms' sweep (radius up to base + upper arm
    # = 0.55 m around the base): long beams at the outer edges, cross beams beyond it.
    for sy in (-1, 1):
        _visual(
            body,
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[half_l, beam, beam],
            pos=[0, sy * (half_w - beam), top],
            material="chassis_paint",
        )
    for x in (-leg_x, -0.62, 0.62, leg_x):
        _visual(
            body,
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[beam, half_w, beam],
            pos=[x, 0, top],
            material="chassis_paint",
        )
    return body


def build_arm_spec(
    geometry: DeltaGeometry | None = None,
    dynamics: ArmDynamics | None = None,
    chassis: ChassisGeometry | None = None,
    mesh_dir: Path | str = DELTA_MESH_DIR,
    drive: ShoulderDrive | None = None,
) -> mujoco.MjSpec:
    """The robot (arm + chassis), assembled at home, with materials, actuators and a home key.

    Simulation options (timestep, solver) are set by :mod:`sim.cell` from the
    scenario (:class:`SimConfig`); those set here are its defaults.
    """
    geometry = geometry or DeltaGeometry()
    dynamics = dynamics or ArmDynamics()
    chassis = chassis or ChassisGeometry()
    joint = ShoulderJoint.of(dynamics, drive or ShoulderDrive())
    spec = mujoco.MjSpec()
    spec.modelname = "delta_arm"
    spec.meshdir = str(mesh_dir)
    spec.compiler.autolimits = True
    spec.compiler.degree = False
    spec.option.timestep = 0.002
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.solver = mujoco.mjtSolver.mjSOL_NEWTON
    _add_materials(spec)
    _add_meshes(spec)

    chassis_body = _build_chassis(spec, chassis)
    base = chassis_body.add_body(name=names.ARM_BASE_BODY, pos=[0, 0, chassis.mount_height])
    _visual(base, type=mujoco.mjtGeom.mjGEOM_MESH, meshname="base_plate", material="aluminium")

    theta_home = home_angles(geometry)
    platform_home = geometry.home_tcp + np.array([0.0, 0.0, geometry.tcp_offset])
    for arm in names.ARMS:
        _add_arm_chain(base, geometry, dynamics, joint, arm, theta_home, platform_home)
    platform_pos = platform_home + np.array([0.0, 0.0, chassis.mount_height])
    _add_platform(spec, geometry, dynamics, platform_pos, joint.gravcomp)
    _add_shoulder_actuators(spec, geometry, dynamics, joint)
    _add_sensors(spec)
    drive = spec.add_actuator(
        name=names.CHASSIS_ACTUATOR,
        target=names.CHASSIS_JOINT,
        trntype=mujoco.mjtTrn.mjTRN_JOINT,
    )
    drive.set_to_position(kp=chassis.drive_kp, kv=chassis.drive_kv)
    drive.ctrlrange = [-1000.0, 1000.0]
    drive.forcerange = [-chassis.max_drive_force, chassis.max_drive_force]
    return spec


def _arm_tangent(geometry: DeltaGeometry, arm: int) -> np.ndarray:
    """Horizontal unit vector along arm ``arm``'s shoulder hinge axis (base frame)."""
    phi = geometry.shoulder_azimuths[arm]
    return np.array([-math.sin(phi), math.cos(phi), 0.0])


def _add_arm_chain(
    base: mujoco.MjsBody,
    geometry: DeltaGeometry,
    dynamics: ArmDynamics,
    joint: ShoulderJoint,
    arm: int,
    theta_home: np.ndarray,
    platform_home: np.ndarray,
) -> None:
    """One arm at home: the motor housing, the upper arm on its shoulder hinge, and the two
    forearm rods on ball joints, whose tips the loop closures tie to the platform."""
    phi = geometry.shoulder_azimuths[arm]
    tangent = _arm_tangent(geometry, arm)
    shoulder = shoulder_positions(geometry)[arm]
    half_w = geometry.rod_spacing / 2
    # Motor housing on the base, outside the moving chain.
    _visual(
        base,
        type=mujoco.mjtGeom.mjGEOM_CYLINDER,
        size=[0.045, 0.05, 0],
        pos=list(shoulder - 0.07 * tangent),
        quat=list(_quat_from_z(tangent)),
        material="steel",
    )
    # Upper-arm frame: x radial-outward along the arm, y the hinge axis. Rotating
    # about +y by +theta lowers the elbow, matching sim.robot's convention.
    q_arm = _quat_mul(
        _quat_about_z(phi),
        np.array([math.cos(theta_home[arm] / 2), 0, math.sin(theta_home[arm] / 2), 0]),
    )
    upper = base.add_body(
        name=names.upper_arm_body(arm), pos=list(shoulder), quat=list(q_arm), gravcomp=joint.gravcomp
    )
    hinge = upper.add_joint(
        name=names.shoulder_joint(arm),
        type=mujoco.mjtJoint.mjJNT_HINGE,
        axis=[0, 1, 0],
        ref=float(theta_home[arm]),
        range=[geometry.joint_min, geometry.joint_max],
        armature=joint.armature,
        damping=joint.damping,
        frictionloss=joint.frictionloss,
    )
    if joint.gearmotor:  # the drive's current limit on the sum: braking gets no more than driving
        hinge.actfrcrange = [-joint.max_torque, joint.max_torque]
    tube_mass = TUBE_MASS_SHARE * dynamics.upper_arm_mass
    upper.add_geom(
        type=mujoco.mjtGeom.mjGEOM_CAPSULE,
        fromto=[0, 0, 0, geometry.upper_arm, 0, 0],
        size=[0.018, 0, 0],
        mass=tube_mass,
        material="carbon",
        contype=0,
        conaffinity=CROP_BIT,
    )
    upper.add_geom(
        type=mujoco.mjtGeom.mjGEOM_CAPSULE,
        fromto=[geometry.upper_arm, -half_w, 0, geometry.upper_arm, half_w, 0],
        size=[0.012, 0, 0],
        mass=dynamics.upper_arm_mass - tube_mass,
        material="aluminium",
        contype=0,
        conaffinity=CROP_BIT,
    )
    elbow = elbow_positions(geometry, theta_home)[0][arm]
    rod_dir_world = (platform_home + platform_offsets(geometry)[arm]) - elbow
    q_rod = _quat_from_z(_rotate(_conjugate(q_arm), rod_dir_world))
    _add_rods(upper, geometry, dynamics, arm, q_rod, joint.gravcomp)


def _add_rods(
    upper: mujoco.MjsBody,
    geometry: DeltaGeometry,
    dynamics: ArmDynamics,
    arm: int,
    q_rod: np.ndarray,
    gravcomp: float,
) -> None:
    """The parallelogram's two forearm rods at the elbow, on ball joints, with a site at each tip."""
    half_w = geometry.rod_spacing / 2
    for rod, side in zip(names.RODS, (-1.0, 1.0), strict=True):
        rod_body = upper.add_body(
            name=names.rod_body(arm, rod),
            pos=[geometry.upper_arm, side * half_w, 0],
            quat=list(q_rod),
            gravcomp=gravcomp,
        )
        rod_body.add_joint(
            name=names.rod_joint(arm, rod),
            type=mujoco.mjtJoint.mjJNT_BALL,
            damping=dynamics.rod_spin_damping,
        )
        rod_body.add_geom(
            type=mujoco.mjtGeom.mjGEOM_CAPSULE,
            fromto=[0, 0, 0, 0, 0, geometry.forearm],
            size=[0.007, 0, 0],
            mass=dynamics.rod_mass,
            material="carbon",
            contype=0,
            conaffinity=CROP_BIT,
        )
        rod_body.add_site(name=names.rod_tip_site(arm, rod), pos=[0, 0, geometry.forearm])


def _add_platform(
    spec: mujoco.MjSpec,
    geometry: DeltaGeometry,
    dynamics: ArmDynamics,
    world_pos: np.ndarray,
    gravcomp: float,
) -> None:
    """The free-floating platform with the nozzle and TCP site, held to the rods by loop closures."""
    platform = spec.worldbody.add_body(name=names.PLATFORM_BODY, pos=list(world_pos), gravcomp=gravcomp)
    platform.add_freejoint(name=names.PLATFORM_JOINT)
    platform.add_geom(
        type=mujoco.mjtGeom.mjGEOM_MESH,
        meshname="platform_plate",
        mass=dynamics.platform_mass,
        material="aluminium",
        contype=0,
        conaffinity=CROP_BIT,
    )
    platform.add_geom(
        type=mujoco.mjtGeom.mjGEOM_MESH,
        meshname="nozzle",
        mass=dynamics.nozzle_mass,
        material="nozzle",
        contype=0,
        conaffinity=CROP_BIT,
    )
    platform.add_site(
        name=names.TCP_SITE,
        pos=[0, 0, -geometry.tcp_offset],
        size=[0.004, 0, 0],
        rgba=[1, 0.1, 0.1, 1],
    )
    attach = platform_offsets(geometry)
    half_w = geometry.rod_spacing / 2
    for arm in names.ARMS:
        tangent = _arm_tangent(geometry, arm)
        for rod, side in zip(names.RODS, (-1.0, 1.0), strict=True):
            platform.add_site(
                name=names.platform_site(arm, rod), pos=list(attach[arm] + side * half_w * tangent)
            )
            spec.add_equality(
                name=names.loop_equality(arm, rod),
                type=mujoco.mjtEq.mjEQ_CONNECT,
                objtype=mujoco.mjtObj.mjOBJ_SITE,
                name1=names.rod_tip_site(arm, rod),
                name2=names.platform_site(arm, rod),
                solref=list(LOOP_SOLREF),
                solimp=list(LOOP_SOLIMP),
            )


def _add_shoulder_actuators(
    spec: mujoco.MjSpec, geometry: DeltaGeometry, dynamics: ArmDynamics, joint: ShoulderJoint
) -> None:
    """A position and a velocity actuator on each hinge (:class:`ShoulderJoint` says what each is)."""
    for arm in names.ARMS:
        pos_act = spec.add_actuator(
            name=names.position_actuator(arm),
            target=names.shoulder_joint(arm),
            trntype=mujoco.mjtTrn.mjTRN_JOINT,
        )
        vel_act = spec.add_actuator(
            name=names.velocity_actuator(arm),
            target=names.shoulder_joint(arm),
            trntype=mujoco.mjtTrn.mjTRN_JOINT,
        )
        speeds = [-3 * geometry.max_joint_velocity, 3 * geometry.max_joint_velocity]
        if joint.gearmotor:
            pos_act.set_to_position(kp=joint.kp, kv=joint.pd_damping)
            reach = joint.velocity_lead * speeds[1]
            pos_act.ctrlrange = [geometry.joint_min - reach, geometry.joint_max + reach]
            pos_act.forcerange = [-joint.max_torque, joint.max_torque]
            vel_act.set_to_velocity(kv=joint.back_emf)  # commanded 0: -back_emf x speed, unclamped
            vel_act.ctrlrange = speeds
        else:
            pos_act.set_to_position(kp=dynamics.kp)
            pos_act.ctrlrange = [geometry.joint_min, geometry.joint_max]
            pos_act.forcerange = [-dynamics.max_torque, dynamics.max_torque]
            vel_act.set_to_velocity(kv=dynamics.kv)
            vel_act.ctrlrange = speeds
            vel_act.forcerange = [-dynamics.max_torque, dynamics.max_torque]


def _add_sensors(spec: mujoco.MjSpec) -> None:
    """Measurements computed in C every step, so rollouts need no Python per step."""
    # XBODY is the body frame; BODY would be its inertial frame.
    site, body, joint = (
        mujoco.mjtObj.mjOBJ_SITE,
        mujoco.mjtObj.mjOBJ_XBODY,
        mujoco.mjtObj.mjOBJ_JOINT,
    )
    spec.add_sensor(
        name=names.TCP_POS_SENSOR,
        type=mujoco.mjtSensor.mjSENS_FRAMEPOS,
        objtype=site,
        objname=names.TCP_SITE,
        reftype=body,
        refname=names.ARM_BASE_BODY,
    )
    spec.add_sensor(
        name=names.PLATFORM_QUAT_SENSOR,
        type=mujoco.mjtSensor.mjSENS_FRAMEQUAT,
        objtype=body,
        objname=names.PLATFORM_BODY,
    )
    for arm in names.ARMS:
        spec.add_sensor(
            name=names.shoulder_pos_sensor(arm),
            type=mujoco.mjtSensor.mjSENS_JOINTPOS,
            objtype=joint,
            objname=names.shoulder_joint(arm),
        )
    for arm in names.ARMS:
        spec.add_sensor(
            name=names.shoulder_vel_sensor(arm),
            type=mujoco.mjtSensor.mjSENS_JOINTVEL,
            objtype=joint,
            objname=names.shoulder_joint(arm),
        )
        spec.add_sensor(
            name=names.shoulder_torque_sensor(arm),
            type=mujoco.mjtSensor.mjSENS_JOINTACTFRC,
            objtype=joint,
            objname=names.shoulder_joint(arm),
        )
        for actuator in (names.position_actuator(arm), names.velocity_actuator(arm)):
            spec.add_sensor(
                name=names.actuator_force_sensor(actuator),
                type=mujoco.mjtSensor.mjSENS_ACTUATORFRC,
                objtype=mujoco.mjtObj.mjOBJ_ACTUATOR,
                objname=actuator,
            )
    for arm in names.ARMS:
        for rod in names.RODS:
            spec.add_sensor(
                name=names.loop_gap_sensor(arm, rod),
                type=mujoco.mjtSensor.mjSENS_FRAMEPOS,
                objtype=site,
                objname=names.rod_tip_site(arm, rod),
                reftype=site,
                refname=names.platform_site(arm, rod),
            )


def add_home_key(spec: mujoco.MjSpec, model: mujoco.MjModel) -> None:
    """A ``home`` keyframe equal to the assembled ``qpos0`` with matching controls."""
    key = spec.add_key(name=names.HOME_KEY)
    key.qpos = list(model.qpos0)
    ctrl = np.zeros(model.nu)
    for arm in names.ARMS:
        act = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, names.position_actuator(arm))
        jnt = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, names.shoulder_joint(arm))
        ctrl[act] = model.qpos0[model.jnt_qposadr[jnt]]
    key.ctrl = list(ctrl)
