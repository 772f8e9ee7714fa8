"""What the drive timing may ask of the shoulders, as linear constraints along a path.

:class:`ArmTiming` holds each shoulder's speed and acceleration limits, the
share of its drive's torque envelope the timing may use, and the lumped
inverse dynamics (sim.dynamics) that say what a move costs. Along a path
sampled at grid points (sim.joint_path), every limit is linear in
``u = sddot`` and ``x = sdot^2``: the rows that TOPP-RA solves, through toppra
for one path (sim.topp) or batched in numpy for the time matrix
(sim.topp_batch). The torque envelope, linear in ``|qdot| = |q'| sqrt(x)``,
enters as a tangent of ``sqrt``: a bound everywhere, exact where it touches.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from safpick.sim.drives import ShoulderDrive
from safpick.sim.dynamics import ArmDynamics, LumpedDynamics
from safpick.sim.joint_path import PathSamples
from safpick.sim.paths import TcpPath
from safpick.sim.robot import DeltaGeometry


@dataclass(frozen=True)
class ArmTiming:
    """What the timing may ask of the shoulders, and the model that says what it costs them."""

    model: LumpedDynamics
    max_speed: float
    """rad/s, each shoulder."""
    max_acceleration: float
    """rad/s^2, each shoulder."""
    torque_at_rest: float
    """N m the timing may use for motion and weight at standstill: its share of the drive's peak, less
    the Coulomb friction."""
    torque_per_speed: float
    """N m per rad/s the drive loses with speed: its envelope's slope plus its viscous friction."""
    carries_weight: bool
    """False when MuJoCo holds the weight outside the actuators (gravity compensation)."""
    filter_time: float
    """The moving average that limits jerk (s)."""

    @classmethod
    def of(
        cls, geometry: DeltaGeometry, dynamics: ArmDynamics, drive: ShoulderDrive, torque_share: float
    ) -> ArmTiming:
        """``torque_share`` of the drive's envelope is planned with (motion.torque_share); friction
        is taken off what is left."""
        if drive.is_gearmotor:
            share = torque_share * drive.peak_torque
            at_rest = share - drive.coulomb_friction
            per_speed = share / drive.no_load_speed + drive.viscous_friction
            weight = not drive.gravity_compensation
        else:  # the first stage's servos: a clamp, no envelope, the weight held by MuJoCo
            at_rest, per_speed = torque_share * dynamics.max_torque, dynamics.shoulder_damping
            weight = False
        return cls(
            model=LumpedDynamics.of(geometry, dynamics, drive),
            max_speed=geometry.max_joint_velocity,
            max_acceleration=geometry.max_joint_acceleration,
            torque_at_rest=at_rest,
            torque_per_speed=per_speed,
            carries_weight=weight,
            filter_time=2 * geometry.max_joint_acceleration / geometry.max_joint_jerk,
        )

    @property
    def geometry(self) -> DeltaGeometry:
        return self.model.geometry

    def torque_limit(self, qdot: NDArray[np.float64]) -> NDArray[np.float64]:
        """What each shoulder may use at rates ``qdot`` (N m)."""
        return self.torque_at_rest - self.torque_per_speed * np.abs(qdot)

    def torques(self, q: NDArray, qd: NDArray, qdd: NDArray) -> NDArray[np.float64]:
        return self.model.torques(q, qd, qdd, gravity=self.carries_weight)


@dataclass(frozen=True)
class ConstraintRows:
    """Linear constraints at each grid point, in pairs: ``alpha u + beta_plus x + gamma_plus <= 0`` and
    ``-alpha u + beta_minus x + gamma_minus <= 0`` for ``u = sddot``, ``x = sdot^2`` (each (..., N, m):
    acceleration and torque of each shoulder), and ``x <= x_max`` (..., N) from the speed limits."""

    alpha: NDArray[np.float64]
    beta_plus: NDArray[np.float64]
    gamma_plus: NDArray[np.float64]
    beta_minus: NDArray[np.float64]
    gamma_minus: NDArray[np.float64]
    x_max: NDArray[np.float64]

    def __getitem__(self, paths: NDArray) -> ConstraintRows:
        """The rows of some paths of a batch (a mask or indices on the first axis)."""
        return ConstraintRows(*(getattr(self, f.name)[paths] for f in dataclasses.fields(self)))

    def canonical(self) -> tuple[NDArray, NDArray, NDArray]:
        """toppra's ``a u + b x + c <= 0`` (..., N, 2m)."""
        return (
            np.concatenate([self.alpha, -self.alpha], axis=-1),
            np.concatenate([self.beta_plus, self.beta_minus], axis=-1),
            np.concatenate([self.gamma_plus, self.gamma_minus], axis=-1),
        )

    def stages(self, ds: NDArray[np.float64]) -> tuple[NDArray, NDArray, NDArray]:
        """Rows ``a u + b x + c <= 0`` of each stage in TOPP-RA's interpolation scheme: point i's
        rows, and point i+1's rows at ``x + 2 ds u`` (the last point repeats its own); ``ds`` is
        (..., N-1), the result (..., N, 4m) with the plus rows first, so the two halves pair up."""

        def after(v: NDArray[np.float64]) -> NDArray[np.float64]:
            return np.concatenate([v[..., 1:, :], v[..., -1:, :]], axis=-2)

        step = 2 * np.concatenate([ds, np.zeros_like(ds[..., -1:])], axis=-1)[..., None]
        a_plus, a_minus = self.alpha, -self.alpha
        return (
            np.concatenate(
                [
                    a_plus,
                    after(a_plus) + step * after(self.beta_plus),
                    a_minus,
                    after(a_minus) + step * after(self.beta_minus),
                ],
                axis=-1,
            ),
            np.concatenate(
                [self.beta_plus, after(self.beta_plus), self.beta_minus, after(self.beta_minus)], axis=-1
            ),
            np.concatenate(
                [self.gamma_plus, after(self.gamma_plus), self.gamma_minus, after(self.gamma_minus)], axis=-1
            ),
        )


def constraint_rows(
    arm: ArmTiming,
    path: PathSamples,
    path_speed: float | None,
    scale: NDArray[np.float64] | float = 1.0,
    tangent: NDArray[np.float64] | None = None,
) -> ConstraintRows:
    """The rows along a path sampled at its grid points (..., N), with the speed, acceleration and
    torque limits multiplied by ``scale`` (..., N, 3) (retiming where a filtered move overshot), and
    the drive's envelope linearised at ``x = tangent`` (..., N) (default: the largest x allowed)."""
    q, dq, ddq = path.q, path.dq, path.ddq
    shape = q.shape
    scale = np.broadcast_to(np.asarray(scale, dtype=np.float64), shape)
    speed_scale, accel_scale, torque_scale = (scale[..., k : k + 1] for k in range(3))
    flat = lambda v: v.reshape(-1, 3)  # noqa: E731
    with np.errstate(divide="ignore"):
        x_max = np.min((speed_scale * arm.max_speed / np.abs(dq)) ** 2, axis=-1)
        if path_speed is not None:
            tcp_rate = np.linalg.norm(path.d_tcp, axis=-1)
            x_max = np.minimum(x_max, (speed_scale[..., 0] * path_speed / tcp_rate) ** 2)
    x_max = np.minimum(x_max, 1e6)
    coefficients = arm.model.path_coefficients(
        flat(q),
        flat(dq),
        flat(ddq),
        path.jac.reshape(-1, 3, 3),
        flat(path.d_tcp),
        flat(path.dd_tcp),
        gravity=arm.carries_weight,
    )
    a_tau, b_tau, c_tau = (v.reshape(shape) for v in coefficients)
    # The envelope's tangent at x0: |qdot| <= |q'| (sqrt(x0) / 2 + x / (2 sqrt(x0))), any x0 > 0.
    x0 = x_max if tangent is None else np.clip(tangent, 1e-8, x_max)
    root = np.sqrt(x0)[..., None]
    loss = torque_scale * arm.torque_per_speed * np.abs(dq)
    available = torque_scale * arm.torque_at_rest - loss * root / 2
    slope = loss / (2 * root)
    limit = accel_scale * arm.max_acceleration + 0 * dq
    return ConstraintRows(
        alpha=np.concatenate([dq, a_tau], axis=-1),
        beta_plus=np.concatenate([ddq, b_tau + slope], axis=-1),
        gamma_plus=np.concatenate([-limit, c_tau - available], axis=-1),
        beta_minus=np.concatenate([-ddq, -b_tau + slope], axis=-1),
        gamma_minus=np.concatenate([-limit, -c_tau - available], axis=-1),
        x_max=x_max,
    )


BLEND_ACCELERATION_SHARE = 0.9
"""Of the acceleration limit, what the timing may use on a blend: the filter averages the speed
into a blend, where the path's curvature asks most of the acceleration; with 10 % held back the
filtered move meets the limit without retiming on all but a few paths (tests/test_topp.py)."""


def initial_scale(path: TcpPath, grid: NDArray[np.float64]) -> NDArray[np.float64]:
    """(N, 3) limits' scale at each grid point before any retiming: the blends keep a share of the
    acceleration limit back for the filter, which averages the speed into them."""
    scale = np.ones((len(grid), 3))
    offset = 0.0
    for piece in path.pieces:
        if len(piece.control) > 2:
            inside = (grid >= offset - 1e-12) & (grid <= offset + piece.span + 1e-12)
            scale[inside, 1] = BLEND_ACCELERATION_SHARE
        offset += piece.span
    return scale


def torque_bound(rows: ConstraintRows, x: NDArray[np.float64], ds: NDArray[np.float64]) -> NDArray[np.bool_]:
    """(...,) whether the timing ``x = sdot^2`` (..., N) runs into the linearised torque rows anywhere:
    each stage's rows at its start and, with the same ``sddot``, at its end (so a path and its
    reverse are judged alike)."""
    u = np.diff(x, axis=-1) / (2 * ds)
    torque = slice(3, 6)  # the rows after the three acceleration rows

    def worst(k: slice, xs: NDArray) -> NDArray:
        alpha, plus, minus = (
            rows.alpha[..., k, torque],
            rows.gamma_plus[..., k, torque],
            rows.gamma_minus[..., k, torque],
        )
        up = alpha * u[..., None] + rows.beta_plus[..., k, torque] * xs[..., None] + plus
        down = -alpha * u[..., None] + rows.beta_minus[..., k, torque] * xs[..., None] + minus
        # Relative to the torque the row allows at rest: active within 1 % of it.
        return np.maximum(up / np.maximum(-plus, 1e-9), down / np.maximum(-minus, 1e-9)).max(axis=(-2, -1))

    start, end = slice(0, -1), slice(1, None)
    return np.maximum(worst(start, x[..., :-1]), worst(end, x[..., 1:])) > -0.01


def stuck(x: NDArray[np.float64]) -> NDArray[np.bool_]:
    """(P,) paths with no timing: infeasible (NaN), or at rest somewhere inside (it never gets there)."""
    return np.isnan(x).any(axis=-1) | np.any(x[..., 1:-1] <= 0.0, axis=-1)
