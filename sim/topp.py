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

The planners' time matrix uses the same constraints batched across all pairs
(sim.topp_batch).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from safpick.sim.drive_limits import (
    ArmTiming,
    constraint_rows,
    initial_scale,
    stuck,
    torque_bound,
)
from safpick.sim.joint_path import JointPath
from safpick.sim.paths import TcpPath
from safpick.sim.robot import fk

RETIME_ATTEMPTS = 8
"""Retimings of a filtered move that overshot a limit, at most (each lowers that limit there)."""
CHECK_SHARE = 0.99
"""A filtered move, sampled every millisecond, must stay within this share of every limit, so that
between the samples (up to 0.84 % more, measured at 0.25 ms) the limits themselves hold."""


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
            rows = constraint_rows(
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
    if sdot is None or stuck(np.asarray(sdot) ** 2):
        return None
    return np.maximum(sdot, 0.0)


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
    x_max = constraint_rows(arm, samples, path_speed, scale).x_max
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
    if torque_bound(constraint_rows(arm, samples, path_speed, scale, tangent), sdot**2, np.diff(grid)):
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
