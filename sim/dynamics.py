"""The arm's masses and what they cost the drives: statics and a lumped rigid-body model.

:func:`holding_torques` is the exact statics of the geometry (virtual work).
:class:`LumpedDynamics` is the delta's classic reduced model (Codourey 1998,
"Dynamic modeling of parallel robots for computed-torque control
implementation", IJRR 17(12)): each upper arm a rigid link about its shoulder,
each forearm rod's mass split between its two ends, the platform a point mass
that only translates, rods' own rotational inertia neglected. The torques it
gives are ``tau = I_b qdd + J^T m_p (J qdd + Jdot qd) + g(q)``, quadratic in the
rates, which is what time-optimal path parameterisation needs (sim.topp).
tests/test_topp.py checks it against the torques the MuJoCo model really takes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from safpick.sim import names
from safpick.sim.drives import ShoulderDrive
from safpick.sim.ranges import check_ranges
from safpick.sim.robot import DeltaGeometry, jacobian

DYNAMICS_RANGES: dict[str, tuple[float, float, str]] = {
    # Parts of a picking delta, up to well past ABB's IRB 360 (8 kg payload); gains and torques to
    # about a hundred times this arm's. Every lower end is open (0 itself refused).
    "upper_arm_mass": (0.0, 20.0, "kg"),
    "rod_mass": (0.0, 5.0, "kg"),
    "platform_mass": (0.0, 20.0, "kg"),
    "nozzle_mass": (0.0, 20.0, "kg"),
    "shoulder_armature": (0.0, 10.0, "kg m^2"),
    "shoulder_damping": (0.0, 1e3, "N m s/rad"),
    "rod_spin_damping": (0.0, 10.0, "N m s/rad"),
    "kp": (0.0, 1e6, "N m/rad"),
    "kv": (0.0, 1e4, "N m s/rad"),
    "max_torque": (0.0, 1e4, "N m"),
}
"""Valid range of each [robot.dynamics] number (low, high, unit)."""


@dataclass(frozen=True)
class ArmDynamics:
    """Masses, drive gains and limits of the arm (SI units). Derived in assets/delta_arm/README.md."""

    upper_arm_mass: float = 0.55
    """Carbon tube, elbow crossbar and clamp of one upper arm (kg)."""
    rod_mass: float = 0.06
    """One forearm rod with its two ball cups (kg)."""
    platform_mass: float = 0.35
    """Platform plate (kg)."""
    nozzle_mass: float = 0.15
    """Suction nozzle and hose coupling (kg)."""
    shoulder_armature: float = 0.03
    """Motor rotor inertia reflected through the gearbox (kg m^2); ideal drives only (a gearmotor's
    comes from its [robot.drive] figures)."""
    shoulder_damping: float = 0.05
    """Gearbox viscous friction (N m s/rad); ideal drives only."""
    rod_spin_damping: float = 1e-4
    """Damping on the rods' ball joints; only spins the rods about their axes (N m s/rad)."""
    kp: float = 4000.0
    """Shoulder position gain (N m/rad)."""
    kv: float = 80.0
    """Shoulder velocity gain, fed the reference velocity as feedforward (N m s/rad)."""
    max_torque: float = 150.0
    """Shoulder torque limit per actuator, position and velocity parts each (N m); ideal drives only."""

    def __post_init__(self) -> None:
        check_ranges("ArmDynamics", self, DYNAMICS_RANGES, frozenset(DYNAMICS_RANGES))


TUBE_MASS_SHARE = 0.8
"""Of an upper arm's mass, the carbon tube's (centred on the arm); the rest is the elbow crossbar."""
GRAVITY = 9.81
"""m/s^2: MuJoCo's default, which the cell keeps."""


def holding_torques(geometry: DeltaGeometry, dynamics: ArmDynamics, angles: ArrayLike) -> NDArray[np.float64]:
    """The shoulder torques that hold the arm still against gravity at ``angles`` (N, 3): N m, (N, 3).

    Closed-form statics by virtual work: tau = dV/dtheta for the arm's potential energy V. The
    platform (with the nozzle) only translates, so its height moves as the Jacobian's z row says;
    an upper arm's tube weighs at its middle and its crossbar at the elbow; a forearm rod, uniform,
    weighs at the midpoint of its ends, so half of it moves with the elbow and half with the platform
    (exact in statics). The elbow's height is -L sin(theta) (sim.robot).
    """
    theta = np.asarray(angles, dtype=np.float64).reshape(-1, 3)
    vertical = jacobian(geometry, theta)[:, 2, :]  # d(platform z)/d(theta_i)
    return GRAVITY * (_platform_mass(dynamics) * vertical - _arm_moment(geometry, dynamics) * np.cos(theta))


RODS_PER_ARM = len(names.RODS)


def _platform_mass(dynamics: ArmDynamics) -> float:
    """What moves with the platform: plate, nozzle and half of every rod (kg)."""
    return dynamics.platform_mass + dynamics.nozzle_mass + 3 * RODS_PER_ARM * dynamics.rod_mass / 2


def _arm_moment(geometry: DeltaGeometry, dynamics: ArmDynamics) -> float:
    """First moment of mass of one upper arm with its share of the rods about the shoulder (kg m)."""
    return geometry.upper_arm * (
        TUBE_MASS_SHARE * dynamics.upper_arm_mass / 2
        + (1 - TUBE_MASS_SHARE) * dynamics.upper_arm_mass
        + RODS_PER_ARM * dynamics.rod_mass / 2
    )


@dataclass(frozen=True)
class LumpedDynamics:
    """The delta's reduced rigid-body model (module docstring), for the drives' torques along a path."""

    geometry: DeltaGeometry
    dynamics: ArmDynamics
    shoulder_inertia: float
    """I_b: upper arm, the elbow's share of the rods and the drive's armature about the shoulder (kg m^2)."""

    @classmethod
    def of(cls, geometry: DeltaGeometry, dynamics: ArmDynamics, drive: ShoulderDrive) -> LumpedDynamics:
        length = geometry.upper_arm
        tube = TUBE_MASS_SHARE * dynamics.upper_arm_mass
        at_elbow = dynamics.upper_arm_mass - tube + RODS_PER_ARM * dynamics.rod_mass / 2
        arm = tube * length**2 / 3 + at_elbow * length**2
        armature = drive.armature if drive.is_gearmotor else dynamics.shoulder_armature
        return cls(geometry, dynamics, arm + armature)

    @property
    def platform_mass(self) -> float:
        return _platform_mass(self.dynamics)

    def path_coefficients(
        self,
        q: NDArray[np.float64],
        dq: NDArray[np.float64],
        ddq: NDArray[np.float64],
        jac: NDArray[np.float64],
        d_tcp: NDArray[np.float64],
        dd_tcp: NDArray[np.float64],
        gravity: bool = True,
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """Along a path ``q(s)`` with derivatives ``dq``, ``ddq`` (N, 3), Jacobians ``jac`` (N, 3, 3)
        and the TCP's path derivatives ``d_tcp = J q'``, ``dd_tcp = J q'' + J' q'`` (N, 3): the
        torques are ``a sddot + b sdot^2 + c`` (each (N, 3)), since the TCP's acceleration is
        ``d_tcp sddot + dd_tcp sdot^2`` and the shoulders' ``q' sddot + q'' sdot^2``."""
        jac_t = np.swapaxes(jac, 1, 2)
        mass, inertia = self.platform_mass, self.shoulder_inertia
        a = inertia * dq + mass * (jac_t @ d_tcp[..., None])[..., 0]
        b = inertia * ddq + mass * (jac_t @ dd_tcp[..., None])[..., 0]
        c = GRAVITY * (
            self.platform_mass * jac[:, 2, :] - _arm_moment(self.geometry, self.dynamics) * np.cos(q)
        )
        return a, b, (c if gravity else np.zeros_like(q))

    def _jdot(self, q: NDArray[np.float64], qd: NDArray[np.float64]) -> NDArray[np.float64]:
        """``Jdot qd``: the derivative of ``J`` along ``qd`` times ``qd`` (central difference,
        O(h^2) exact), so the torques stay exactly quadratic in the rates as the model is."""
        step = 1e-6
        forward, backward = jacobian(self.geometry, q + step * qd), jacobian(self.geometry, q - step * qd)
        return ((forward - backward) @ qd[..., None])[..., 0] / (2 * step)

    def torques(
        self, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike, gravity: bool = True
    ) -> NDArray[np.float64]:
        """Shoulder torques (N, 3) that move the arm along angles ``q`` at rates ``qd`` and ``qdd``."""
        q = np.asarray(q, dtype=np.float64).reshape(-1, 3)
        qd = np.asarray(qd, dtype=np.float64).reshape(-1, 3)
        qdd = np.asarray(qdd, dtype=np.float64).reshape(-1, 3)
        jac = jacobian(self.geometry, q)
        force = self.platform_mass * ((jac @ qdd[..., None])[..., 0] + self._jdot(q, qd))
        tau = self.shoulder_inertia * qdd + (np.swapaxes(jac, 1, 2) @ force[..., None])[..., 0]
        if gravity:
            tau = tau + holding_torques(self.geometry, self.dynamics, q)
        return tau
