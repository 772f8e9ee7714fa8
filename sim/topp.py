"""Time-optimal timing of a TCP path under what the shoulders can do (``motion.timing = "drive"``).

A path (sim.paths) is mapped to joint space by closed-form IK of its points and
``q' = J^-1 p'``, ``q'' = J^-1 (p'' - J' q')`` from its closed-form derivatives
(``J' q'`` by a forward difference). Its timing law ``s(t)`` is the time-optimal
one under, at grid points at most 4 mm apart (8 at least on each piece, whose
ends are grid points):

* each shoulder's speed limit (``robot.max_joint_velocity``) and, where the
  path asks for it, a TCP speed limit (the gentle approach to a flower);
* each shoulder's acceleration limit (``robot.max_joint_acceleration``);
* each drive's torque: ``|tau| <= k T_peak (1 - |qdot| / w_0) - T_coulomb - b |qdot|``,
  the share ``k`` (``motion.torque_share``, 0.9) of the drive's envelope at the
  speed the shoulder has, the rest left to the servo loop's feedback, less the
  gearbox friction, with ``tau`` from the lumped rigid-body model (sim.dynamics,
  weight included where the actuators carry it). The envelope is linear in
  ``|qdot| = |q'| sqrt(x)`` (``x = sdot^2``); it enters as its tangent at the
  grid point's largest allowed ``x``, which lies above ``sqrt`` everywhere, so
  the constraint is linear in ``(sddot, x)`` and never looser than the true
  envelope.

Those constraints are linear in ``(sddot, sdot^2)``: TOPP-RA (Pham & Pham
2018, "A new approach to time-optimal path parameterization based on
reachability analysis", IEEE T-RO 34(3)) solves the problem exactly on the
grid, and the ``toppra`` package (its authors') does it here; a chosen library
over hand-written code, and the one that handles these constraints directly.

TOPP-RA's profiles are bang-bang in ``sddot``; jerk is not a constraint it
knows. Following Biagiotti & Melchiorri (2012, "FIR filters for online
trajectory planning with time- and frequency-domain specifications", Control
Eng. Practice 20(12)), ``s(t)`` is passed through a moving average of length
``T_f = 2 max_joint_acceleration / max_joint_jerk`` (20 ms by default): the
path is unchanged, the move lasts exactly ``T_f`` longer, and ``s``'s jerk is
the change of ``sddot`` over the window divided by ``T_f``. Jerk is not a
constraint here: ``max_joint_jerk`` sets the window, so that the part of a
joint's jerk along the path (``q'`` times the jerk of ``s``) stays within it even
where a profile switches from full acceleration to full braking; the path's
curvature adds to that, and the joint jerk of random arches peaks at 1.6x
``max_joint_jerk`` (median over 40 arches) and 2.4x at most, for a few
milliseconds a move, which the servo loop follows (tracking error under 2 mm,
benchmarks/bench_drives.py). Averaging mixes the speeds of neighbouring points, so it
can lift acceleration, speed or torque a little above a limit where the limit
changes along the path, most on the blends: there the timing keeps 10 % of the
acceleration limit back, and the filtered move is checked every millisecond
against every limit (torque by the same inverse dynamics); where one is still
exceeded, that limit is lowered by the excess around that place and the path
retimed.

:func:`transfer_durations` times many paths at once for the planners' time
matrix: the same constraints on a coarser grid, and TOPP-RA's backward
(controllable sets) and forward (greedy) passes written out in numpy across all
paths, since a library call per pair would take seconds at n = 50.
tests/test_topp.py holds it to the full timing within the stated error.
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from safpick.sim.drives import ShoulderDrive
from safpick.sim.dynamics import ArmDynamics, LumpedDynamics
from safpick.sim.paths import TcpPath, sample_alike
from safpick.sim.robot import DeltaGeometry, fk, ik, jacobian

MATRIX_LINE_SPACING = 0.015
MATRIX_BLEND_STEPS = 12
"""The batched timing of the time matrix: a line's grid steps at most this far apart (m), rounded up
to a multiple of 4 (so that paths fall into few batches), and so many steps on each blend."""
RETIME_ATTEMPTS = 8
"""Retimings of a filtered move that overshot a limit, at most (each lowers that limit there)."""
CHECK_SHARE = 0.99
"""A filtered move, sampled every millisecond, must stay within this share of every limit, so that
between the samples (up to 0.84 % more, measured at 0.25 ms) the limits themselves hold."""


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
class _Rows:
    """Linear constraints at each grid point, in pairs: ``alpha u + beta_plus x + gamma_plus <= 0`` and
    ``-alpha u + beta_minus x + gamma_minus <= 0`` for ``u = sddot``, ``x = sdot^2`` (each (..., N, m):
    acceleration and torque of each shoulder), and ``x <= x_max`` (..., N) from the speed limits."""

    alpha: NDArray[np.float64]
    beta_plus: NDArray[np.float64]
    gamma_plus: NDArray[np.float64]
    beta_minus: NDArray[np.float64]
    gamma_minus: NDArray[np.float64]
    x_max: NDArray[np.float64]

    def __getitem__(self, paths: NDArray) -> _Rows:
        """The rows of some paths of a batch (a mask or indices on the first axis)."""
        return _Rows(*(getattr(self, f.name)[paths] for f in dataclasses.fields(self)))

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


def _constraint_rows(
    arm: ArmTiming,
    path: PathSamples,
    path_speed: float | None,
    scale: NDArray[np.float64] | float = 1.0,
    tangent: NDArray[np.float64] | None = None,
) -> _Rows:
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
    return _Rows(
        alpha=np.concatenate([dq, a_tau], axis=-1),
        beta_plus=np.concatenate([ddq, b_tau + slope], axis=-1),
        gamma_plus=np.concatenate([-limit, c_tau - available], axis=-1),
        beta_minus=np.concatenate([-ddq, -b_tau + slope], axis=-1),
        gamma_minus=np.concatenate([-limit, -c_tau - available], axis=-1),
        x_max=x_max,
    )


@functools.cache
def _toppra():
    """toppra and the constraint class built on it, imported on first use: toppra imports
    matplotlib.pyplot, a second of start-up that no Cartesian run needs."""
    import logging

    import toppra
    import toppra.algorithm
    import toppra.constraint
    import toppra.interpolator
    from toppra.constraint.linear_constraint import canlinear_colloc_to_interpolate

    logging.getLogger("toppra").setLevel(logging.ERROR)  # a failed parameterisation is our error to raise

    class ToppraPath(toppra.interpolator.AbstractGeometricPath):
        """A :class:`JointPath` as toppra's algorithms read a path."""

        def __init__(self, joints: JointPath) -> None:
            self.joints = joints
            self._last: tuple[bytes, tuple] | None = None

        def __call__(self, path_positions, order=0):
            # toppra asks for orders 0, 1 and 2 at the same grid in turn: compute them once.
            key = np.asarray(path_positions, dtype=np.float64).tobytes()
            if self._last is None or self._last[0] != key:
                found = self.joints.samples(path_positions)
                self._last = (key, (found.q, found.dq, found.ddq))
            return self._last[1][order].reshape(*np.shape(path_positions), 3)

        @property
        def dof(self) -> int:
            return 3

        @property
        def path_interval(self) -> NDArray[np.float64]:
            return np.array([0.0, self.joints.path.span])

    class DriveConstraint(toppra.constraint.LinearConstraint):
        """The rows of :func:`_constraint_rows` as one canonical linear constraint (collocated)."""

        def __init__(
            self,
            arm: ArmTiming,
            path_speed: float | None,
            scale: NDArray[np.float64],
            tangent: NDArray | None,
        ) -> None:
            super().__init__()
            self.arm, self.path_speed, self.scale, self.tangent = arm, path_speed, scale, tangent
            self.dof = 3
            self.identical = True

        def compute_constraint_params(self, path, gridpoints, *args, **kwargs):
            rows = _constraint_rows(
                self.arm, path.joints.samples(gridpoints), self.path_speed, self.scale, self.tangent
            )
            a, b, c = rows.canonical()
            m = a.shape[-1]
            xbound = np.stack([np.zeros_like(rows.x_max), rows.x_max], axis=1)
            # Interpolated: each point's rows also hold at the next point's x = x + 2 ds u, so a
            # bang-bang switch cannot overshoot between grid points.
            a, b, c, f, g, _, _ = canlinear_colloc_to_interpolate(
                a, b, c, np.eye(m), np.zeros(m), None, None, gridpoints, identical=True
            )
            return a, b, c, f, g, None, xbound

    return ToppraPath, DriveConstraint, toppra.algorithm.TOPPRA


@dataclass(frozen=True)
class TimedMove:
    """A path with its time-optimal, jerk-filtered timing law."""

    joints: JointPath
    grid: NDArray[np.float64]
    """Arc length at TOPP-RA's grid points (m)."""
    sdot: NDArray[np.float64]
    """Path speed at the grid points (m/s), before the filter."""
    filter_time: float
    scale: NDArray[np.float64]
    """(N, 3) per grid point, what the speed, acceleration and torque limits were scaled by where a
    filtered timing overshot one (1 elsewhere)."""

    @property
    def unfiltered_duration(self) -> float:
        return float(np.sum(2 * np.diff(self.grid) / (self.sdot[1:] + self.sdot[:-1])))

    @property
    def duration(self) -> float:
        return self.unfiltered_duration + self.filter_time

    def law(self, times: NDArray[np.float64]) -> tuple[NDArray, NDArray, NDArray]:
        """The filtered timing law at ``times``: ``s``, ``sdot``, ``sddot``."""
        raw = _RawLaw(self.grid, self.sdot)
        if self.filter_time <= 0:
            return raw.position(times), raw.speed(times), raw.acceleration(times)
        width = self.filter_time
        s = (raw.integral(times) - raw.integral(times - width)) / width
        sd = (raw.position(times) - raw.position(times - width)) / width
        sdd = (raw.speed(times) - raw.speed(times - width)) / width
        return s, sd, sdd

    def joint_motion(self, times: NDArray[np.float64]) -> tuple[NDArray, NDArray, NDArray]:
        """Shoulder angles, rates and accelerations (T, 3) at ``times``."""
        s, sd, sdd = self.law(times)
        found = self.joints.samples(s)
        q, dq, ddq = found.q, found.dq, found.ddq
        return q, dq * sd[:, None], ddq * (sd**2)[:, None] + dq * sdd[:, None]

    def sample(self, dt: float, reverse: bool = False) -> tuple[NDArray, NDArray, NDArray]:
        """Angles, rates and TCP points every ``dt`` for the move's whole control steps (see
        motion.sample_segment); ``reverse`` runs it backwards (a retreat down its approach's path)."""
        steps = max(1, int(np.ceil(self.duration / dt - 1e-9)))
        times = np.minimum(np.arange(steps) * dt, self.duration)
        if reverse:
            times = self.duration - times
        q, qd, _ = self.joint_motion(times)
        return q, (-qd if reverse else qd), fk(self.joints.geometry, q)


@dataclass(frozen=True)
class _RawLaw:
    """TOPP-RA's timing law: constant ``sddot`` between grid points, rest before and after."""

    grid: NDArray[np.float64]
    sdot: NDArray[np.float64]

    def __post_init__(self) -> None:
        ds = np.diff(self.grid)
        dt = 2 * ds / (self.sdot[1:] + self.sdot[:-1])
        object.__setattr__(self, "_t", np.concatenate([[0.0], np.cumsum(dt)]))
        object.__setattr__(self, "_u", (self.sdot[1:] ** 2 - self.sdot[:-1] ** 2) / (2 * ds))
        # The integral of s up to each grid time, for the moving average.
        pieces = self.grid[:-1] * dt + self.sdot[:-1] * dt**2 / 2 + self._u * dt**3 / 6
        object.__setattr__(self, "_area", np.concatenate([[0.0], np.cumsum(pieces)]))

    def _where(self, times: NDArray[np.float64]):
        t = np.asarray(times, dtype=np.float64)
        k = np.clip(np.searchsorted(self._t, t, side="right") - 1, 0, len(self._u) - 1)
        tau = np.clip(t - self._t[k], 0.0, self._t[k + 1] - self._t[k])
        return t, k, tau

    def position(self, times):
        t, k, tau = self._where(times)
        s = self.grid[k] + self.sdot[k] * tau + self._u[k] * tau**2 / 2
        return np.where(t <= 0, 0.0, np.where(t >= self._t[-1], self.grid[-1], s))

    def speed(self, times):
        t, k, tau = self._where(times)
        return np.where((t <= 0) | (t >= self._t[-1]), 0.0, self.sdot[k] + self._u[k] * tau)

    def acceleration(self, times):
        t, k, _ = self._where(times)
        return np.where((t < 0) | (t >= self._t[-1]), 0.0, self._u[k])

    def integral(self, times):
        t, k, tau = self._where(times)
        area = self._area[k] + self.grid[k] * tau + self.sdot[k] * tau**2 / 2 + self._u[k] * tau**3 / 6
        after = self._area[-1] + self.grid[-1] * (t - self._t[-1])
        return np.where(t <= 0, 0.0, np.where(t >= self._t[-1], after, area))


GRID_SPACING = 0.004
"""Path parameter between TOPP-RA's grid points at most (m)."""
MIN_STEPS = 8
"""Grid steps per piece at least: a blend's curvature needs them however short it is."""


def path_grid(
    path: TcpPath, spacing: float = GRID_SPACING, min_steps: int = MIN_STEPS
) -> NDArray[np.float64]:
    """Grid points along ``path``: each piece (line or blend) evenly, its ends among them, since the
    curvature changes there."""
    parts, offset = [np.zeros(1)], 0.0
    for piece in path.pieces:
        steps = max(min_steps, int(np.ceil(piece.span / spacing - 1e-9)))
        parts.append(offset + np.linspace(0.0, piece.span, steps + 1)[1:])
        offset += piece.span
    grid = np.concatenate(parts)
    grid[-1] = path.span
    return grid


@dataclass(frozen=True)
class PathSamples:
    """A path at sample points: shoulder angles and their path derivatives ``q``, ``q'``, ``q''``
    (..., 3), the Jacobians (..., 3, 3), and the TCP's path derivatives ``p'``, ``p''`` (..., 3)."""

    q: NDArray[np.float64]
    dq: NDArray[np.float64]
    ddq: NDArray[np.float64]
    jac: NDArray[np.float64]
    d_tcp: NDArray[np.float64]
    dd_tcp: NDArray[np.float64]

    def __getitem__(self, paths: NDArray) -> PathSamples:
        """The samples of some paths of a batch (a mask or indices on the first axis)."""
        return PathSamples(*(getattr(self, f.name)[paths] for f in dataclasses.fields(self)))


def joint_derivatives(
    geometry: DeltaGeometry, points: NDArray, d_points: NDArray, dd_points: NDArray
) -> PathSamples:
    """The path in joint space at TCP points and their path derivatives (..., 3): ``q = ik(p)``,
    ``q' = J^-1 p'``, ``q'' = J^-1 (p'' - J' q')``."""
    shape = points.shape
    points, d_points, dd_points = (v.reshape(-1, 3) for v in (points, d_points, dd_points))
    q, ok = ik(geometry, points)
    if not np.all(ok):
        bad = points[int(np.flatnonzero(~ok)[0])]
        raise ValueError(f"the motion passes an unreachable point {bad.round(4).tolist()}")
    jac = jacobian(geometry, q, points)  # the TCP is known: no forward kinematics
    dq = np.linalg.solve(jac, d_points[..., None])[..., 0]
    # J' q' by a forward difference along q' (the path moves the TCP by p' h there).
    step = 1e-6
    ahead = jacobian(geometry, q + step * dq, points + step * d_points)
    jdot_dq = ((ahead - jac) @ dq[..., None])[..., 0] / step
    ddq = np.linalg.solve(jac, (dd_points - jdot_dq)[..., None])[..., 0]
    return PathSamples(
        q.reshape(shape),
        dq.reshape(shape),
        ddq.reshape(shape),
        jac.reshape(*shape, 3),
        d_points.reshape(shape),
        dd_points.reshape(shape),
    )


@dataclass(frozen=True)
class JointPath:
    """A TCP path in joint space, exactly: closed-form IK of its points, and the path derivatives
    ``q' = J^-1 p'`` and ``q'' = J^-1 (p'' - J' q')``."""

    path: TcpPath
    geometry: DeltaGeometry

    def samples(self, s: ArrayLike) -> PathSamples:
        """The path at path parameters ``s`` (N,)."""
        s = np.asarray(s, dtype=np.float64).ravel()
        return joint_derivatives(self.geometry, self.path.at(s), self.path.at(s, 1), self.path.at(s, 2))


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


def toppra_speeds(
    joints: JointPath,
    grid: NDArray[np.float64],
    arm: ArmTiming,
    path_speed: float | None,
    scale: NDArray,
    tangent: NDArray | None = None,
) -> NDArray[np.float64] | None:
    """toppra's time-optimal path speeds ``sdot`` at ``grid``, rest to rest, under the rows of
    :func:`_constraint_rows` (interpolation scheme, seidel solver); None where it finds no timing."""
    toppra_path, drive_constraint, algorithm_class = _toppra()
    algorithm = algorithm_class(
        [drive_constraint(arm, path_speed, scale, tangent)],
        toppra_path(joints),
        gridpoints=grid,
        solver_wrapper="seidel",
    )
    algorithm.compute_parameterization(0.0, 0.0)
    sdot = algorithm.problem_data.sd_vec
    if sdot is None or _stuck(np.asarray(sdot) ** 2):
        return None
    return np.maximum(sdot, 0.0)


def torque_bound(rows: _Rows, x: NDArray[np.float64], ds: NDArray[np.float64]) -> NDArray[np.bool_]:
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


def _timed_speeds(
    joints: JointPath, grid: NDArray, arm: ArmTiming, path_speed: float | None, scale: NDArray
) -> tuple[NDArray[np.float64], NDArray | None]:
    """The path speeds, and where the envelope was linearised (None: at the largest speed allowed).

    The envelope's tangent at the largest speed is a bound everywhere but loose at low speed, which
    a weak drive needs to hold the arm: where it finds no timing, the tangent at a fifth of that
    speed is tried. Where the timing runs into the linearised torque rows, the path is timed once
    more with the tangent at the speeds found: that timing is feasible there (each tangent is a
    bound), so the new one is at least as fast, and exact where it runs at those speeds."""
    samples = joints.samples(grid)
    x_max = _constraint_rows(arm, samples, path_speed, scale).x_max
    tangent = None
    sdot = toppra_speeds(joints, grid, arm, path_speed, scale)
    if sdot is None:
        tangent = x_max / 25
        sdot = toppra_speeds(joints, grid, arm, path_speed, scale, tangent)
    if sdot is None:
        path = joints.path
        raise ValueError(
            f"the drives cannot move the arm along the {path.kind} from {path.start.round(4).tolist()} to "
            f"{path.end.round(4).tolist()}: no timing within their torque (raise "
            "robot.drive.motor_peak_torque or gearbox_ratio, or motion.torque_share)"
        )
    if torque_bound(_constraint_rows(arm, samples, path_speed, scale, tangent), sdot**2, np.diff(grid)):
        found = np.maximum(sdot**2, 1e-6 * x_max)
        refined = toppra_speeds(joints, grid, arm, path_speed, scale, found)
        if refined is not None:
            return refined, found
    return sdot, tangent


def time_path(path: TcpPath, arm: ArmTiming, path_speed: float | None = None) -> TimedMove:
    """The time-optimal, jerk-filtered, rest-to-rest timing of ``path`` (module docstring).

    ``path_speed`` caps the TCP's speed along the path (m/s) on top of the drives' limits.
    """
    joints = JointPath(path, arm.geometry)
    grid = path_grid(path)
    scale = initial_scale(path, grid)
    sdot, tangent = _timed_speeds(joints, grid, arm, path_speed, scale)
    move = TimedMove(joints, grid, sdot, arm.filter_time, scale.copy())
    for _ in range(RETIME_ATTEMPTS):
        s, sd, ratios = limit_ratios(move, arm, path_speed)
        ratios = ratios / CHECK_SHARE
        if not np.any(ratios > 1.0):
            return move
        # Tighten the limit that was overshot where the filter's window saw it, and retime.
        for kind in range(3):
            over = ratios[:, kind] > 1.0
            window = sd[over, None] * arm.filter_time + np.diff(grid).max()
            reach = np.abs(grid[None, :] - s[over, None]) <= window
            factor = np.where(reach, 1.0 / (ratios[over, kind, None] * 1.001), 1.0)
            scale[:, kind] *= factor.min(axis=0, initial=1.0)
        retimed = toppra_speeds(joints, grid, arm, path_speed, scale, tangent)
        if retimed is None:  # tighter limits than a feasible timing's: not expected, keep the last
            return move
        move = TimedMove(joints, grid, retimed, arm.filter_time, scale.copy())
    return move


def limit_ratios(
    move: TimedMove, arm: ArmTiming, path_speed: float | None = None, dt: float = 1e-3
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """What ``move`` asks against what is allowed, sampled every ``dt``: the path parameter, the path
    speed, and (T, 3) the largest ratio of speed (joint or TCP), acceleration and torque (inverse
    dynamics) to its limit at each sample (<= 1 where every limit holds)."""
    times = np.arange(0.0, move.duration + dt, dt)
    s, sd, sdd = move.law(times)
    found = move.joints.samples(s)
    q, dq, ddq = found.q, found.dq, found.ddq
    qd, qdd = dq * sd[:, None], ddq * (sd**2)[:, None] + dq * sdd[:, None]
    speed = np.abs(qd).max(axis=1) / arm.max_speed
    if path_speed is not None:
        speed = np.maximum(speed, np.linalg.norm(move.joints.path.at(s, 1), axis=-1) * sd / path_speed)
    accel = np.abs(qdd).max(axis=1) / arm.max_acceleration
    torque = np.max(np.abs(arm.torques(q, qd, qdd)) / np.maximum(arm.torque_limit(qd), 1e-9), axis=1)
    return s, sd, np.stack([speed, accel, torque], axis=1)


BIG = 1e30
"""Stands for an unbounded ``u`` or ``x`` in the batched passes (finite, so no inf - inf)."""


def _x_interval(a: NDArray, b: NDArray, c: NDArray) -> tuple[NDArray, NDArray]:
    """For rows ``a u + b x + c <= 0`` (..., R): the interval ``[low, high]`` of ``x`` for which some
    ``u`` meets every row (Fourier-Motzkin: each lower bound on ``u`` below each upper bound);
    ``low > high`` where none does."""
    eps = 1e-12
    upper, lower = a > eps, a < -eps
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        inverse = np.where(upper | lower, 1 / a, 0)
        slope, offset = -b * inverse, -c * inverse  # the bound on u is slope x + offset
    high, low, never = _pair_bounds(slope, offset, slope, offset, lower[..., :, None] & upper[..., None, :])
    level = ~(upper | lower)  # rows without u: b x + c <= 0
    with np.errstate(divide="ignore", invalid="ignore"):
        high = np.minimum(high, np.min(np.where(level & (b > eps), -c / b, BIG), axis=-1))
        low = np.maximum(low, np.max(np.where(level & (b < -eps), -c / b, -BIG), axis=-1))
    never |= np.any(level & (np.abs(b) <= eps) & (c > 1e-9), axis=-1)
    return np.where(never, -BIG, low), np.where(never, -BIG, high)


def _pair_bounds(
    slope_low: NDArray, offset_low: NDArray, slope_up: NDArray, offset_up: NDArray, pair: NDArray | None
) -> tuple[NDArray, NDArray, NDArray]:
    """Bounds on ``x`` from each lower bound ``slope_low x + offset_low`` on ``u`` (..., L) lying below
    each upper one (..., U): ``(high, low, never)`` over the pairs ``pair`` (..., L, U), all if None."""
    eps = 1e-12
    k = slope_low[..., :, None] - slope_up[..., None, :]
    m = offset_low[..., :, None] - offset_up[..., None, :]
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        bound = -m / k
    positive, negative = k > eps, k < -eps
    if pair is not None:
        positive, negative = positive & pair, negative & pair
    high = np.min(np.where(positive, bound, BIG), axis=(-2, -1))
    low = np.max(np.where(negative, bound, -BIG), axis=(-2, -1))
    flat = ~(positive | negative) if pair is None else pair & ~(positive | negative)
    never = np.any(flat & (m > 1e-9), axis=(-2, -1))
    return high, low, never


def _x_interval_paired(a: NDArray, b: NDArray, c: NDArray) -> tuple[NDArray, NDArray]:
    """:func:`_x_interval` for rows that come in pairs, the second half of the rows' last axis
    pairing with the first (a limit from above and from below), plus a last pair of rows:
    where each pair has one row bounding ``u`` from above and one from below, only those pairs'
    crossings are formed (a quarter of all); anywhere else falls back to all pairs."""
    half = a.shape[-1] // 2
    first, second = slice(0, half), slice(half, None)
    swap = a[..., second] > a[..., first]  # make the first of each pair the upper one
    a_up = np.where(swap, a[..., second], a[..., first])
    a_low = np.where(swap, a[..., first], a[..., second])
    regular = np.all(a_up > 1e-12, axis=-1) & np.all(a_low < -1e-12, axis=-1)
    low, high = np.empty(a.shape[:-1]), np.empty(a.shape[:-1])
    if (~regular).any():
        low[~regular], high[~regular] = _x_interval(a[~regular], b[~regular], c[~regular])
    if regular.any():
        pick = lambda v, upper: np.where(swap == upper, v[..., second], v[..., first])[regular]  # noqa: E731
        a_up, a_low = a_up[regular], a_low[regular]
        high_r, low_r, never = _pair_bounds(
            -pick(b, False) / a_low,
            -pick(c, False) / a_low,
            -pick(b, True) / a_up,
            -pick(c, True) / a_up,
            None,
        )
        low[regular] = np.where(never, -BIG, low_r)
        high[regular] = np.where(never, -BIG, high_r)
    return low, high


def _with_pair(rows: NDArray, up: NDArray, down: NDArray) -> NDArray:
    """Rows (P, 2R) in two paired halves with one more pair appended: ``up`` to the first, ``down``
    to the second."""
    half = rows.shape[-1] // 2
    return np.concatenate([rows[:, :half], up, rows[:, half:], down], axis=1)


def parameterise_batch(rows: _Rows, ds: NDArray[np.float64]) -> NDArray[np.float64]:
    """TOPP-RA's two passes (interpolation scheme, as toppra is run here) across a batch of paths
    on their grids: ``x = sdot^2`` (P, N), rest to rest; NaN rows where a path has no feasible
    timing. ``ds`` (P, N-1) are the grid steps."""
    a, b, c = rows.stages(ds)
    paths, points = rows.x_max.shape
    ones, zeros = np.ones(paths), np.zeros(paths)
    high = np.zeros((paths, points))  # controllable sets [0, high]; rest at the end
    for i in range(points - 2, -1, -1):
        # Also: the next x = x + 2 ds u lies in the next set (a pair of rows, one per half); and
        # 0 <= x <= x_max.
        two_ds = 2 * ds[:, i, None]
        low_i, high_i = _x_interval_paired(
            _with_pair(a[:, i], two_ds, -two_ds),
            _with_pair(b[:, i], ones[:, None], -ones[:, None]),
            _with_pair(c[:, i], -high[:, i + 1, None], zeros[:, None]),
        )
        high_i = np.minimum(high_i, rows.x_max[:, i])
        high[:, i] = np.where(
            np.maximum(low_i, 0.0) <= high_i * (1 + 1e-5) + 1e-9, np.maximum(high_i, 0.0), np.nan
        )
    x = np.zeros((paths, points))
    for i in range(points - 1):  # greedy forward: the largest next x the stage allows
        upper = a[:, i] > 1e-12
        with np.errstate(divide="ignore", invalid="ignore"):
            u_bounds = np.where(upper, -(b[:, i] * x[:, i, None] + c[:, i]) / a[:, i], BIG)
        x[:, i + 1] = np.clip(x[:, i] + 2 * ds[:, i] * np.min(u_bounds, axis=1), 0.0, high[:, i + 1])
    return np.where(np.isnan(high).any(axis=1)[:, None], np.nan, x)


def batch_durations(
    paths: list[TcpPath], arm: ArmTiming, path_speed: float | None = None
) -> NDArray[np.float64]:
    """Time-optimal, filtered rest-to-rest durations (s) of many paths at once (module docstring):
    TOPP-RA on a coarser grid (``MATRIX_LINE_SPACING``, ``MATRIX_BLEND_STEPS``), plus the filter's
    ``arm.filter_time``. Paths whose pieces get the same steps are timed together."""
    durations = np.zeros(len(paths))
    groups: dict[tuple[int, ...], list[int]] = {}
    for k, path in enumerate(paths):
        if path.span > 0:
            steps = tuple(
                4 * max(2, int(np.ceil(p.span / MATRIX_LINE_SPACING / 4)))
                if len(p.control) == 2
                else MATRIX_BLEND_STEPS
                for p in path.pieces
            )
            groups.setdefault(steps, []).append(k)
    for steps, members in groups.items():
        grid, points, d_points, dd_points = sample_alike([paths[k] for k in members], steps)
        found = joint_derivatives(arm.geometry, points, d_points, dd_points)
        ds = np.diff(grid, axis=1)
        scale = np.stack([initial_scale(paths[k], grid[row]) for row, k in enumerate(members)])
        root = np.sqrt(_batch_speeds_squared(arm, found, grid, path_speed, scale))
        with np.errstate(divide="ignore", invalid="ignore"):
            durations[members] = np.sum(2 * ds / (root[:, 1:] + root[:, :-1]), axis=1) + arm.filter_time
    return durations


def _stuck(x: NDArray[np.float64]) -> NDArray[np.bool_]:
    """(P,) paths with no timing: infeasible (NaN), or at rest somewhere inside (it never gets there)."""
    return np.isnan(x).any(axis=-1) | np.any(x[..., 1:-1] <= 0.0, axis=-1)


def _batch_speeds_squared(
    arm: ArmTiming, found: PathSamples, grid: NDArray, path_speed: float | None, scale: NDArray
) -> NDArray[np.float64]:
    """``x = sdot^2`` (P, N) with the envelope linearised as :func:`_timed_speeds` does it, path by
    path: at the largest speed, else a fifth of it, then at the speeds found where torque is near."""
    ds = np.diff(grid, axis=1)
    rows = _constraint_rows(arm, found, path_speed, scale)
    x = parameterise_batch(rows, ds)
    failed = _stuck(x)
    tangent = np.where(failed[:, None], rows.x_max / 25, rows.x_max)
    if failed.any():
        x[failed] = parameterise_batch(
            _constraint_rows(arm, found, path_speed, scale, tangent)[failed], ds[failed]
        )
    near = ~_stuck(x)
    used = _constraint_rows(
        arm, found, path_speed, scale, np.where(failed[:, None], rows.x_max / 25, rows.x_max)
    )
    near[near] = torque_bound(used[near], x[near], ds[near])
    if near.any():
        tangent = np.maximum(x, 1e-6 * rows.x_max)
        refined = parameterise_batch(_constraint_rows(arm, found, path_speed, scale, tangent)[near], ds[near])
        ok = ~_stuck(refined)
        rows_near = np.flatnonzero(near)
        x[rows_near[ok]] = refined[ok]
    return x
