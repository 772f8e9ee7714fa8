"""The shoulder drives: a servo motor through a planetary gearbox, as the physics sees it.

``model = "gearmotor"`` (the ``[robot.drive]`` table) makes each shoulder a real
drive: one torque limit for the whole servo loop, the motor's peak torque times
the gear ratio and the gearbox efficiency, falling with speed along the motor's
voltage line to zero at its no-load speed; the rotor's and the gearbox input's
inertia reflected through the ratio squared (MuJoCo's joint armature); the
gearbox's Coulomb and viscous friction at the output (joint frictionloss and
damping); and the arm's weight carried by the actuators (no gravity
compensation). ``model = "ideal"`` keeps the first stage's servos: a clamp far
above any torque the moves need, the weight held by MuJoCo outside the
actuators, and the armature and damping of ``[robot.dynamics]``; with the
Cartesian motion timing it reproduces the first stage's results bit for bit.

The defaults are a Yaskawa Sigma-7 SGM7J-04A (400 W) through a WITTENSTEIN
alpha NPT025 two-stage planetary gearbox at i = 20, the class of drive an
agricultural delta of this reach would use (assets/delta_arm/README.md, "Drives",
gives every figure with its source and marks the assumed ones).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from safpick.sim.ranges import check_ranges

DRIVE_MODELS = ("gearmotor", "ideal")


DRIVE_RANGES: dict[str, tuple[float, float, str]] = {
    # Servo motors and gearboxes from the smallest to far past this arm's 400 W size (torques to
    # 1000 N m at the motor, speeds to about 19 000 rpm, a gearbox ratio to 1000); friction to the
    # output torque's order.
    "motor_rated_torque": (0.0, 1e3, "N m"),
    "motor_peak_torque": (0.0, 1e3, "N m"),
    "motor_no_load_speed": (0.0, 2e3, "rad/s"),
    "motor_rotor_inertia": (0.0, 1.0, "kg m^2"),
    "gearbox_ratio": (1.0, 1e3, ""),
    "gearbox_efficiency": (0.0, 1.0, ""),
    "gearbox_input_inertia": (0.0, 1.0, "kg m^2"),
    "coulomb_friction": (0.0, 1e3, "N m"),
    "viscous_friction": (0.0, 1e3, "N m s/rad"),
}
"""Valid range of each [robot.drive] number (low, high, unit); friction may be 0, nothing else."""
_DRIVE_OPEN = frozenset(set(DRIVE_RANGES) - {"gearbox_ratio", "coulomb_friction", "viscous_friction"})


@dataclass(frozen=True)
class ShoulderDrive:
    """One shoulder's motor and gearbox (SI units; motor-side figures at the motor shaft)."""

    model: str = "gearmotor"
    """``gearmotor`` or ``ideal`` (module docstring)."""
    motor_rated_torque: float = 1.27
    """SGM7J-04A rated torque (N m), Sigma-7 product manual, ratings table."""
    motor_peak_torque: float = 4.46
    """SGM7J-04A instantaneous maximum torque (N m)."""
    motor_no_load_speed: float = 628.0
    """Where the peak-torque line reaches zero (rad/s): the 6000 rpm maximum speed; the motor's
    back-EMF (0.31 V s/rad line to line) at 200 V gives about the same. A linear fall from zero
    speed is conservative: the datasheet's intermittent zone stays flat well past rated speed."""
    motor_rotor_inertia: float = 0.486e-4
    """SGM7J-04A rotor inertia (kg m^2)."""
    gearbox_ratio: float = 20.0
    """NPT025 MA two-stage, i = 20."""
    gearbox_efficiency: float = 0.95
    """NPT025 two-stage efficiency at full load."""
    gearbox_input_inertia: float = 0.30e-4
    """NPT025 MA i = 20 inertia at the input, 14 mm clamping hub (kg m^2)."""
    coulomb_friction: float = 2.0
    """At the output (N m). Assumed: half of the gearbox's no-load running torque at the input
    (about 0.2 N m at 3000 rpm, from the NP/NPT025 tables) times the ratio; no datasheet splits
    Coulomb from viscous."""
    viscous_friction: float = 0.13
    """At the output (N m s/rad). Assumed: the other half of that running torque at 3000 rpm,
    reflected through the ratio squared."""
    gravity_compensation: bool = False
    """A gearmotor with MuJoCo holding the arm's weight outside the actuators, as the ideal servos
    have it: for comparing what carrying the weight costs. Ideal drives always have it."""

    def __post_init__(self) -> None:
        if self.model not in DRIVE_MODELS:
            raise ValueError(
                f"ShoulderDrive.model must be one of {', '.join(DRIVE_MODELS)}, got {self.model!r}"
            )
        check_ranges("ShoulderDrive", self, DRIVE_RANGES, _DRIVE_OPEN)
        derived = {
            "peak torque": self.peak_torque,
            "armature": self.armature,
            "no-load speed": self.no_load_speed,
        }
        for what, value in derived.items():
            if not (math.isfinite(value) and value > 0):
                raise ValueError(
                    f"ShoulderDrive.gearbox_ratio = {self.gearbox_ratio!r} makes the {what} {value!r}"
                )
        if self.motor_rated_torque > self.motor_peak_torque:
            raise ValueError(
                f"ShoulderDrive.motor_rated_torque ({self.motor_rated_torque}) must not exceed "
                f"motor_peak_torque ({self.motor_peak_torque})"
            )

    @property
    def is_gearmotor(self) -> bool:
        return self.model == "gearmotor"

    @property
    def peak_torque(self) -> float:
        """The most the shoulder gets at standstill (N m): motor peak x ratio x efficiency."""
        return self.motor_peak_torque * self.gearbox_ratio * self.gearbox_efficiency

    @property
    def rated_torque(self) -> float:
        """The continuous torque at the shoulder (N m)."""
        return self.motor_rated_torque * self.gearbox_ratio * self.gearbox_efficiency

    @property
    def no_load_speed(self) -> float:
        """The shoulder speed at which the drive has no torque left (rad/s)."""
        return self.motor_no_load_speed / self.gearbox_ratio

    @property
    def armature(self) -> float:
        """Rotor and gearbox input inertia reflected to the shoulder (kg m^2)."""
        # A product, not **: a float power overflows with an exception, a product gives inf.
        ratio = self.gearbox_ratio
        return (self.motor_rotor_inertia + self.gearbox_input_inertia) * ratio * ratio

    def torque_limit(self, speed: ArrayLike) -> NDArray[np.float64]:
        """The torque the drive can give at shoulder ``speed`` (rad/s, either sign), N m >= 0."""
        fraction = 1.0 - np.abs(np.asarray(speed, dtype=float)) / self.no_load_speed
        return self.peak_torque * np.clip(fraction, 0.0, 1.0)
