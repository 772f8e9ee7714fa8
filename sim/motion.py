"""The motion model: how the arm gets from pick to pick, and how long it takes.

A pick of head ``h`` is: **transfer** to the approach point above ``h``,
**approach** straight down the nozzle axis to the capitulum, **dwell** (suction)
and **retreat** straight back up. Transfers are ``direct`` (one straight move
between approach points) or an ``arch`` over the canopy: lift to the apex
height, traverse, descend; the apex is ``arch_clearance`` above the higher of
the two approach points.

Two timings (``motion.timing``):

* ``"drive"`` (default): each path (sim.paths: lines, and arches whose corners
  are blended so the nozzle does not stop there) timed time-optimally under the
  shoulders' speed, acceleration and drive-torque limits by sim.topp; the
  time-cost matrix from its batched version, within 2 % of it per entry.
* ``"cartesian"``: every segment a straight TCP line, planned by ruckig as a
  1-DoF rest-to-rest motion within one isotropic TCP speed, acceleration and
  jerk (the Euclidean norm, not per axis); the arch stops at its corners (ruckig's
  waypoint mode needs its cloud service). The defaults (0.55 m/s, 4.5 m/s^2,
  120 m/s^3 for transfers; 0.25 m/s, 3 m/s^2, 60 m/s^3 for approach and retreat)
  keep the shoulders below their 5 rad/s limit everywhere the TCP goes: the
  Jacobian's smallest singular value over the workspace and the 0.07 m of
  headroom above it is 0.1195 m/rad, and 0.55 / 0.1195 = 4.6 rad/s
  (tests/test_motion.py checks speed and acceleration on sampled paths). A
  1-DoF rest-to-rest profile has a closed-form duration, so the time-cost
  matrix is one vectorised expression, equal to the plan (a test checks it
  against ruckig to 1e-9 s).

Joint references come from the sampled TCP path by vectorised closed-form IK,
with shoulder rates from the Jacobian (a drive-timed move gives them itself),
for the shoulder servos' feedforward.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from ruckig import InputParameter, Result, Ruckig, Trajectory

from safpick.sim.drive_limits import ArmTiming
from safpick.sim.paths import TcpPath, arch, line
from safpick.sim.ranges import check_ranges
from safpick.sim.robot import DeltaGeometry, ik, jacobian
from safpick.sim.topp import TimedMove, time_path
from safpick.sim.topp_batch import batch_durations

TIMINGS = ("drive", "cartesian")

MOTION_RANGES: dict[str, tuple[float, float, str]] = {
    # Speeds and accelerations up to 1.5x what a fast industrial delta does (ABB's IRB 360
    # FlexPicker datasheet: 10 m/s, 100 m/s^2), down to where a stop's trajectories stay within
    # memory (1e-9 m/s once asked for 216 GiB of samples); the rest plausible for a picking cell.
    "tcp_max_speed": (0.01, 15.0, "m/s"),
    "tcp_max_acceleration": (0.1, 150.0, "m/s^2"),
    "tcp_max_jerk": (1.0, 1e5, "m/s^3"),
    "approach_speed": (0.001, 15.0, "m/s"),
    "approach_acceleration": (0.01, 150.0, "m/s^2"),
    "approach_jerk": (0.1, 1e5, "m/s^3"),
    "settle_timeout": (0.0, 60.0, "s"),
    "blend_radius": (0.0, 0.2, "m"),
    "arch_clearance": (0.0, 0.5, "m"),
    "approach_distance": (0.0, 0.3, "m"),
    "dwell_time": (0.0, 60.0, "s"),
    "pick_tolerance": (0.0, 0.05, "m"),
}
"""Valid range of each [motion] number (low, high, unit); see _POSITIVE for open lower ends."""
_POSITIVE = frozenset({"settle_timeout", "blend_radius", "pick_tolerance"})


@dataclass(frozen=True)
class MotionConfig:
    """How a pick moves: the ``[motion]`` table of a scenario file."""

    transfer: str = "arch"
    """'direct' (straight to the next approach point) or 'arch' (lift, traverse, descend)."""
    arch_clearance: float = 0.04
    """Arch apex above the higher of the two approach points (m)."""
    approach_distance: float = 0.03
    """Straight approach and retreat along the nozzle axis (m)."""
    dwell_time: float = 0.25
    """Suction dwell at the capitulum (s)."""
    pick_tolerance: float = 0.003
    """TCP distance to the capitulum that counts as on target during the dwell (m)."""
    tcp_max_speed: float = 0.55
    """Transfer speed limit of the TCP (m/s); keeps the shoulders under 5 rad/s (module docstring)."""
    tcp_max_acceleration: float = 4.5
    """Transfer acceleration limit (m/s^2)."""
    tcp_max_jerk: float = 120.0
    """Transfer jerk limit (m/s^3)."""
    approach_speed: float = 0.25
    """Speed limit of the approach and retreat along the nozzle axis (m/s): gentle near the flower."""
    approach_acceleration: float = 3.0
    approach_jerk: float = 60.0
    settle_timeout: float = 0.5
    """Longest wait for the TCP to come within pick_tolerance before a dwell (s); then the pick fails."""
    timing: str = "drive"
    """'drive': every path timed time-optimally under the shoulders' speed, acceleration and torque
    limits (sim.topp), arches blended; 'cartesian': the TCP limits above, rest to rest per line."""
    blend_radius: float = 0.03
    """Drive timing: an arch's corner blend starts and ends this far from the corner (m)."""
    torque_share: float = 0.9
    """Drive timing: the share of each drive's torque envelope the timing plans with; the rest is the
    servo loop's, to correct tracking errors without saturating (assumed, a common design margin)."""

    def __post_init__(self) -> None:
        if self.transfer not in ("direct", "arch"):
            raise ValueError(f"motion.transfer must be 'direct' or 'arch', got {self.transfer!r}")
        if self.timing not in TIMINGS:
            raise ValueError(f"motion.timing must be one of {', '.join(TIMINGS)}, got {self.timing!r}")
        check_ranges("motion", self, MOTION_RANGES, _POSITIVE)
        if not (math.isfinite(self.torque_share) and 0 < self.torque_share <= 1):
            raise ValueError(f"motion.torque_share must lie in (0, 1], got {self.torque_share!r}")


@dataclass(frozen=True)
class Limits:
    """Scalar path limits: speed (m/s), acceleration (m/s^2), jerk (m/s^3)."""

    speed: float
    acceleration: float
    jerk: float


def transfer_limits(motion: MotionConfig) -> Limits:
    return Limits(motion.tcp_max_speed, motion.tcp_max_acceleration, motion.tcp_max_jerk)


def approach_limits(motion: MotionConfig) -> Limits:
    return Limits(motion.approach_speed, motion.approach_acceleration, motion.approach_jerk)


def rest_to_rest_duration(distance: NDArray[np.float64] | float, limits: Limits) -> NDArray[np.float64]:
    """Time-optimal jerk-limited rest-to-rest time over ``distance`` (vectorised, closed form).

    The profile is the classic seven-phase S-curve: the peak speed is the limit
    if the distance allows it, otherwise the speed at which the accelerating and
    braking halves meet; the peak acceleration is the limit if that speed allows
    it, otherwise ``sqrt(speed * jerk)``.
    """
    d = np.abs(np.asarray(distance, dtype=np.float64))
    v, a, j = limits.speed, limits.acceleration, limits.jerk

    def accel_time(vp: NDArray) -> NDArray:
        full = vp >= a * a / j  # constant-acceleration phase exists
        return np.where(full, vp / a + a / j, 2.0 * np.sqrt(np.maximum(vp, 0.0) / j))

    t_v = accel_time(np.asarray(v))
    d_v = v * t_v  # distance of accelerating to v and braking from it
    cruise = d >= d_v
    # Peak speed when v is not reached: with a constant-acceleration phase ...
    vp_full = 0.5 * a * (-a / j + np.sqrt((a / j) ** 2 + 4.0 * d / a))
    # ... or without one (pure jerk ramps).
    vp_jerk = (0.5 * d * np.sqrt(j)) ** (2.0 / 3.0)
    vp = np.where(vp_full >= a * a / j, vp_full, vp_jerk)
    short = 2.0 * accel_time(vp)
    long = 2.0 * t_v + (d - d_v) / v
    return np.where(d <= 0, 0.0, np.where(cruise, long, short))


def on_control_grid(duration: NDArray[np.float64] | float, control_dt: float | None) -> NDArray[np.float64]:
    """Durations rounded up to whole control steps, as the controller plays them (s).

    A segment starts on a control tick and ends on one, so a 2 ms controller
    stretches each move by up to 2 ms; the prediction includes that.
    """
    d = np.asarray(duration, dtype=np.float64)
    if control_dt is None:
        return d
    return np.where(d > 0, np.ceil(d / control_dt - 1e-9) * control_dt, 0.0)


@dataclass(frozen=True)
class Segment:
    """A rest-to-rest TCP move: straight and timed by ruckig within ``limits`` (Cartesian timing), or
    along ``move``'s path with its time-optimal timing (drive timing); a hold when neither."""

    kind: str
    """'transfer', 'lift', 'traverse', 'descend', 'approach', 'retreat', 'dwell', 'home'."""
    start: NDArray[np.float64]
    end: NDArray[np.float64]
    duration: float
    limits: Limits | None
    target: int = -1
    """Index (into the instance's points) of the head this segment serves; -1 for home moves."""
    move: TimedMove | None = None
    """The drive-timed path this segment runs (None: a straight line or a hold)."""
    reverse: bool = False
    """Run ``move`` from its end to its start (a retreat up its approach's line)."""

    @property
    def length(self) -> float:
        if self.move is not None:
            return self.move.joints.path.length()
        return float(np.linalg.norm(self.end - self.start))

    def waypoints(self) -> NDArray[np.float64]:
        """Points along the planned TCP path, start included, end excluded (for the route)."""
        if self.move is None or self.move.joints.path.kind == "line":
            return self.start[None]
        path = self.move.joints.path
        points = path.at(np.linspace(0.0, path.span, ROUTE_POINTS_PER_PATH + 1))
        return (points[::-1] if self.reverse else points)[:-1]


ROUTE_POINTS_PER_PATH = 24
"""Points of a drive-timed arch in the planned route (MotionPlan.route)."""


def _line(kind: str, start, end, limits: Limits, target: int) -> Segment:
    start = np.asarray(start, dtype=np.float64)
    end = np.asarray(end, dtype=np.float64)
    duration = float(rest_to_rest_duration(np.linalg.norm(end - start), limits))
    return Segment(kind, start, end, duration, limits, target)


def motion_envelope(geometry: DeltaGeometry, motion: MotionConfig) -> DeltaGeometry:
    """The workspace cylinder extended up by the room picks move through above the heads.

    Approach points sit ``approach_distance`` above a head, and arches rise
    ``arch_clearance`` above those; the arm must reach all of it.
    """
    headroom = motion.approach_distance + (motion.arch_clearance if motion.transfer == "arch" else 0.0)
    return dataclasses.replace(
        geometry,
        workspace_top=geometry.workspace_top + headroom,
        workspace_height=geometry.workspace_height + headroom,
    )


def approach_point(head: NDArray[np.float64], motion: MotionConfig) -> NDArray[np.float64]:
    """Where the approach starts: straight above the head along the (vertical) nozzle axis."""
    return np.asarray(head, dtype=np.float64) + np.array([0.0, 0.0, motion.approach_distance])


def transfer_segments(
    start: NDArray[np.float64], end: NDArray[np.float64], motion: MotionConfig, target: int
) -> list[Segment]:
    """The transfer between two approach points (or home), direct or arched."""
    limits = transfer_limits(motion)
    if motion.transfer == "direct":
        return [_line("transfer", start, end, limits, target)]
    apex = max(start[2], end[2]) + motion.arch_clearance
    lift_to = np.array([start[0], start[1], apex])
    over = np.array([end[0], end[1], apex])
    moves = [("lift", start, lift_to), ("traverse", lift_to, over), ("descend", over, end)]
    return [_line(kind, a, b, limits, target) for kind, a, b in moves if np.linalg.norm(b - a) > 1e-12]


def pick_segments(head: NDArray[np.float64], motion: MotionConfig, target: int) -> list[Segment]:
    above = approach_point(head, motion)
    limits = approach_limits(motion)
    return [
        _line("approach", above, head, limits, target),
        Segment("dwell", np.asarray(head, float), np.asarray(head, float), motion.dwell_time, None, target),
        _line("retreat", head, above, limits, target),
    ]


@dataclass(frozen=True)
class MotionPlan:
    """The whole sequence as segments, from home through every pick and back."""

    segments: list[Segment]
    home: NDArray[np.float64]
    order: NDArray[np.int64]
    heads: NDArray[np.float64]
    """(N, 3) the instance's head positions, arm frame (m)."""
    control_dt: float | None = None
    """Control step the plan is played at; None for continuous time."""

    @property
    def duration(self) -> float:
        """Predicted time of the whole sequence (s), on the control grid if one is set."""
        if self.control_dt is None:
            return float(sum(s.duration for s in self.segments))
        steps = sum(
            round(float(on_control_grid(s.duration, self.control_dt)) / self.control_dt)
            for s in self.segments
        )
        return steps * self.control_dt

    def route(self) -> NDArray[np.float64]:
        """The planned TCP polyline: every segment's start (and points along a blended arch), then
        the final end, (K, 3)."""
        moves = [s for s in self.segments if s.length > 0]
        if not moves:
            return self.home[None]
        return np.vstack([*(s.waypoints() for s in moves), moves[-1].end[None]])

    def pick_time_per_head(self) -> dict[int, float]:
        """Planned time spent on each head: its transfer, approach, dwell and retreat."""
        times: dict[int, float] = {}
        for s in self.segments:
            if s.target >= 0:
                times[s.target] = times.get(s.target, 0.0) + s.duration
        return times


def _drive_timing(motion: MotionConfig, arm: ArmTiming | None) -> ArmTiming | None:
    """The arm to time by, or None for the Cartesian timing; refuses drive timing without one."""
    if motion.timing == "cartesian":
        return None
    if arm is None:
        raise ValueError("motion.timing = 'drive' needs the robot's drives (an ArmTiming) to time the moves")
    return arm


def _drive_transfer(start, end, motion: MotionConfig, arm: ArmTiming, kind: str, target: int) -> Segment:
    start, end = np.asarray(start, float), np.asarray(end, float)
    if np.linalg.norm(end - start) <= 1e-12:  # already there (a duplicate head, an empty sequence)
        return Segment(kind, start, end, 0.0, None, target)
    move = timed_transfer(
        tuple(start), tuple(end), motion.transfer, motion.arch_clearance, motion.blend_radius, arm
    )
    return Segment(kind, start, end, move.duration, None, target, move)


def _drive_pick(
    head: NDArray[np.float64], motion: MotionConfig, arm: ArmTiming, target: int
) -> list[Segment]:
    above = approach_point(head, motion)
    head = np.asarray(head, float)
    dwell = Segment("dwell", head, head, motion.dwell_time, None, target)
    if motion.approach_distance <= 0:  # no approach: the transfer ends at the head
        return [
            Segment("approach", above, head, 0.0, None, target),
            dwell,
            Segment("retreat", head, above, 0.0, None, target),
        ]
    move = timed_approach(tuple(above), tuple(head), motion.approach_speed, arm)
    return [
        Segment("approach", above, head, move.duration, None, target, move),
        dwell,
        Segment("retreat", head, above, move.duration, None, target, move, reverse=True),
    ]


def plan_motion(
    heads: NDArray[np.float64],
    order: NDArray[np.int64],
    home: NDArray[np.float64],
    motion: MotionConfig,
    control_dt: float | None = None,
    arm: ArmTiming | None = None,
) -> MotionPlan:
    """Segments for picking ``heads[order]`` from ``home`` and returning there; ``arm`` (the robot's
    drives) is needed for ``motion.timing = 'drive'``."""
    heads = np.asarray(heads, dtype=np.float64).reshape(-1, 3)
    home = np.asarray(home, dtype=np.float64)
    drive = _drive_timing(motion, arm)
    segments: list[Segment] = []
    here = home
    for target in np.asarray(order, dtype=np.int64):
        head = heads[target]
        above = approach_point(head, motion)
        if drive is None:
            segments += transfer_segments(here, above, motion, int(target))
            segments += pick_segments(head, motion, int(target))
        else:
            segments.append(_drive_transfer(here, above, motion, drive, "transfer", int(target)))
            segments += _drive_pick(head, motion, drive, int(target))
        here = above
    if drive is None:
        segments += [
            Segment(s.kind if s.kind != "transfer" else "home", s.start, s.end, s.duration, s.limits, -1)
            for s in transfer_segments(here, home, motion, -1)
        ]
    else:
        segments.append(_drive_transfer(here, home, motion, drive, "home", -1))
    return MotionPlan(
        segments=segments, home=home, order=np.asarray(order), heads=heads, control_dt=control_dt
    )


def transfer_moves(
    start: NDArray[np.float64],
    end: NDArray[np.float64],
    motion: MotionConfig,
    target: int,
    arm: ArmTiming | None = None,
    kind: str = "transfer",
) -> list[Segment]:
    """The transfer from ``start`` to ``end`` under the motion's timing, as plan_motion makes it: what
    an executor replans from where the arm is when a head has moved."""
    drive = _drive_timing(motion, arm)
    if drive is None:
        return [
            dataclasses.replace(s, kind=kind if s.kind == "transfer" else s.kind)
            for s in transfer_segments(np.asarray(start, float), np.asarray(end, float), motion, target)
        ]
    return [_drive_transfer(start, end, motion, drive, kind, target)]


def pick_moves(
    head: NDArray[np.float64], motion: MotionConfig, target: int, arm: ArmTiming | None = None
) -> list[Segment]:
    """A pick's approach, dwell and retreat at ``head`` under the motion's timing."""
    drive = _drive_timing(motion, arm)
    if drive is None:
        return pick_segments(np.asarray(head, float), motion, target)
    return _drive_pick(np.asarray(head, float), motion, drive, target)


def transfer_path(start, end, transfer: str, arch_clearance: float, blend_radius: float) -> TcpPath:
    """The drive timing's path between two approach points (or home): a line, or a blended arch."""
    start, end = np.asarray(start, np.float64), np.asarray(end, np.float64)
    if transfer == "direct":
        return line(start, end)
    return arch(start, end, max(start[2], end[2]) + arch_clearance, blend_radius)


@functools.lru_cache(maxsize=4096)
def timed_transfer(
    start: tuple, end: tuple, transfer: str, arch_clearance: float, blend_radius: float, arm: ArmTiming
) -> TimedMove:
    """A transfer's time-optimal timing, kept: every planner of a trial asks for many of the same."""
    return time_path(transfer_path(start, end, transfer, arch_clearance, blend_radius), arm)


@functools.lru_cache(maxsize=1024)
def timed_approach(above: tuple, head: tuple, approach_speed: float, arm: ArmTiming) -> TimedMove:
    """The approach down the nozzle axis, within the gentle TCP speed; its retreat runs it backwards
    (the inverse dynamics are the same reversed in time, so is its optimal timing)."""
    return time_path(line(above, head), arm, path_speed=approach_speed)


def pick_cycle_time(motion: MotionConfig, control_dt: float | None = None) -> float:
    """One head's approach, dwell and retreat (s) under the Cartesian timing: the same for every
    head and every order. (Under the drive timing it depends on where the head is:
    :func:`pick_cycle_times`.)"""
    if motion.timing != "cartesian":
        raise ValueError(
            "pick_cycle_time is the Cartesian timing's; use pick_cycle_times for motion.timing = 'drive'"
        )
    approach = on_control_grid(
        rest_to_rest_duration(motion.approach_distance, approach_limits(motion)), control_dt
    )
    return 2.0 * float(approach) + float(on_control_grid(motion.dwell_time, control_dt))


def pick_cycle_times(
    heads: NDArray[np.float64],
    motion: MotionConfig,
    control_dt: float | None = None,
    arm: ArmTiming | None = None,
) -> NDArray[np.float64]:
    """Each head's approach, dwell and retreat (s), (N,): no order changes them."""
    heads = np.asarray(heads, dtype=np.float64).reshape(-1, 3)
    drive = _drive_timing(motion, arm)
    if drive is None:
        return np.full(len(heads), pick_cycle_time(motion, control_dt))
    if motion.approach_distance <= 0:
        return np.full(len(heads), float(on_control_grid(motion.dwell_time, control_dt)))
    above = heads + np.array([0.0, 0.0, motion.approach_distance])
    approach = batch_durations(
        [line(a, h) for a, h in zip(above, heads, strict=True)], drive, path_speed=motion.approach_speed
    )
    return 2.0 * on_control_grid(approach, control_dt) + float(on_control_grid(motion.dwell_time, control_dt))


def _transfer_times(
    points: NDArray[np.float64], motion: MotionConfig, control_dt: float | None, arm: ArmTiming | None
) -> NDArray[np.float64]:
    """(K, K) transfer times between points (approach points, home first), symmetric."""
    drive = _drive_timing(motion, arm)
    if drive is not None:
        # The inverse dynamics are the same reversed in time: one timing per unordered pair.
        i, j = np.triu_indices(len(points), k=1)
        paths = [
            transfer_path(points[a], points[b], motion.transfer, motion.arch_clearance, motion.blend_radius)
            for a, b in zip(i, j, strict=True)
        ]
        matrix = np.zeros((len(points), len(points)))
        matrix[i, j] = matrix[j, i] = on_control_grid(batch_durations(paths, drive), control_dt)
        return matrix
    tl = transfer_limits(motion)

    def timed(distance: NDArray[np.float64]) -> NDArray[np.float64]:
        return on_control_grid(rest_to_rest_duration(distance, tl), control_dt)

    if motion.transfer == "direct":
        return timed(np.linalg.norm(points[:, None] - points[None], axis=-1))
    z = points[:, 2]
    apex = np.maximum(z[:, None], z[None, :]) + motion.arch_clearance
    flat = np.linalg.norm(points[:, None, :2] - points[None, :, :2], axis=-1)
    return timed(apex - z[:, None]) + timed(flat) + timed(apex - z[None, :])


def time_cost_matrix(
    heads: NDArray[np.float64],
    home: NDArray[np.float64],
    motion: MotionConfig,
    control_dt: float | None = None,
    include_pick: bool = True,
    arm: ArmTiming | None = None,
) -> NDArray[np.float64]:
    """Predicted motion time (s) between picks, home as node 0: shape (N + 1, N + 1).

    ``T[i, j]`` (i, j >= 1) is the transfer from head i's approach point to head
    j's plus head j's approach, dwell and retreat; ``T[0, j]`` starts at home;
    ``T[i, 0]`` is the transfer from head i back home. A closed tour's cost over
    ``T`` is then the planned duration of the whole sequence
    (:attr:`MotionPlan.duration`), on the same control grid if ``control_dt`` is
    given: exactly under the Cartesian timing (closed form), and within the
    batched timing's error under the drive timing (sim.topp; ``arm`` needed).

    ``include_pick=False`` leaves out the pick cycles, which every order pays
    once per head (:func:`pick_cycle_times`): the transfers alone, a symmetric
    matrix whose tour cost plus the pick cycles is the planned duration.
    """
    heads = np.asarray(heads, dtype=np.float64).reshape(-1, 3)
    points = np.vstack([home, heads + np.array([0.0, 0.0, motion.approach_distance])])
    transfer = _transfer_times(points, motion, control_dt, arm)
    pick = pick_cycle_times(heads, motion, control_dt, arm) if include_pick else np.zeros(len(heads))
    matrix = transfer + np.concatenate([[0.0], pick])[None, :]
    matrix[:, 0] = transfer[:, 0]  # returning home picks nothing
    np.fill_diagonal(matrix, 0.0)
    return matrix


def planning_time_matrix(
    heads: NDArray[np.float64], home: NDArray[np.float64], motion: MotionConfig, arm: ArmTiming | None = None
) -> NDArray[np.float64]:
    """The time objective as planners get it: transfers less the shortest transfer (s), home as node 0.

    Every closed tour from home through the N heads pays each head's pick cycle
    once and has N + 1 transfers, so dropping the cycles and subtracting the
    shortest transfer from every transfer ranks all tours exactly as the full
    :func:`time_cost_matrix` does (a tour's full cost is its cost here plus the
    pick cycles and ``(N + 1) * shortest``). What is left is the part an order
    changes, which heuristics that read the scale of a cost need: ACO's
    ``eta = 1 / c`` over raw transfer times, all of which include the arch's
    lift and descent, barely tells a neighbour from a far head.
    """
    return _less_shortest(time_cost_matrix(heads, home, motion, include_pick=False, arm=arm))


def _less_shortest(matrix: NDArray[np.float64]) -> NDArray[np.float64]:
    """Every off-diagonal cost less the shortest (in place): the same ranking of tours."""
    off_diagonal = ~np.eye(len(matrix), dtype=bool)
    if off_diagonal.any():
        matrix[off_diagonal] -= matrix[off_diagonal].min()
    return matrix


def resequence_time_matrix(
    heads: NDArray[np.float64],
    start: NDArray[np.float64],
    home: NDArray[np.float64],
    motion: MotionConfig,
    arm: ArmTiming | None = None,
) -> NDArray[np.float64]:
    """The time objective of a path from ``start`` (the TCP where the arm stands) through the heads
    to ``home``: node 0 is ``start`` in row 0 and ``home`` in column 0 (planner.PickInstance's
    ``end``), transfers only, less the shortest, as :func:`planning_time_matrix`."""
    heads = np.asarray(heads, dtype=np.float64).reshape(-1, 3)
    above = heads + np.array([0.0, 0.0, motion.approach_distance])
    transfer = _transfer_times(np.vstack([start, above, home]), motion, None, arm)
    n = len(heads)
    matrix = transfer[: n + 1, : n + 1].copy()
    matrix[:, 0] = transfer[: n + 1, n + 1]
    np.fill_diagonal(matrix, 0.0)
    return _less_shortest(matrix)


@dataclass
class JointReference:
    """A sampled reference for the shoulder servos, with the TCP path it came from."""

    dt: float
    q: NDArray[np.float64]
    """(T, 3) shoulder angles (rad)."""
    qdot: NDArray[np.float64]
    """(T, 3) shoulder rates (rad/s)."""
    tcp: NDArray[np.float64]
    """(T, 3) reference TCP positions, arm frame (m)."""
    segment_index: NDArray[np.int64]
    """(T,) which segment each sample belongs to."""
    segment_bounds: list[tuple[int, int]] = field(default_factory=list)
    """[start, stop) sample range of each segment."""


def sample_segment(segment: Segment, dt: float) -> tuple[NDArray, NDArray]:
    """TCP positions and velocities every ``dt`` along a segment, from ruckig's trajectory.

    Samples are taken at ``0, dt, 2 dt, ...`` for the segment's whole steps on
    the control grid; each is commanded for the step that starts there, and the
    next segment's first sample is this one's end. A hold (dwell) repeats its
    position.
    """
    steps = max(1, int(np.ceil(segment.duration / dt - 1e-9)))
    if segment.limits is None or segment.length <= 1e-12:
        return np.repeat(segment.end[None], steps, axis=0), np.zeros((steps, 3))
    otg = Ruckig(1)
    inp = InputParameter(1)
    inp.current_position = [0.0]
    inp.current_velocity = [0.0]
    inp.current_acceleration = [0.0]
    inp.target_position = [segment.length]
    inp.target_velocity = [0.0]
    inp.target_acceleration = [0.0]
    inp.max_velocity = [segment.limits.speed]
    inp.max_acceleration = [segment.limits.acceleration]
    inp.max_jerk = [segment.limits.jerk]
    trajectory = Trajectory(1)
    result = otg.calculate(inp, trajectory)
    if result not in (Result.Working, Result.Finished):
        raise RuntimeError(f"ruckig failed on a {segment.kind} segment: {result}")
    direction = (segment.end - segment.start) / segment.length
    times = np.minimum(np.arange(steps) * dt, trajectory.duration)
    s = np.empty(steps)
    ds = np.empty(steps)
    for k, t in enumerate(times):
        pos, vel, _ = trajectory.at_time(float(t))
        s[k], ds[k] = pos[0], vel[0]
    return segment.start + s[:, None] * direction, ds[:, None] * direction


def _check_joint_limits(qdot: NDArray[np.float64], dt: float, geometry: DeltaGeometry) -> None:
    """Refuse a reference the shoulders cannot follow (the TCP limits are the scenario's to set)."""
    speed = float(np.abs(qdot).max()) if len(qdot) else 0.0
    if speed > geometry.max_joint_velocity * (1 + 1e-6):
        raise ValueError(
            f"the motion needs {speed:.2f} rad/s at a shoulder, above robot.max_joint_velocity = "
            f"{geometry.max_joint_velocity}; lower motion.tcp_max_speed or motion.approach_speed"
        )
    if len(qdot) > 1:
        accel = float(np.abs(np.diff(qdot, axis=0)).max() / dt)
        if accel > geometry.max_joint_acceleration * (1 + 1e-6):
            raise ValueError(
                f"the motion needs {accel:.1f} rad/s^2 at a shoulder, above "
                f"robot.max_joint_acceleration = {geometry.max_joint_acceleration}; lower "
                "motion.tcp_max_acceleration or motion.tcp_max_jerk"
            )


def joint_reference(plan: MotionPlan, geometry: DeltaGeometry, dt: float) -> JointReference:
    """Sample every segment at ``dt`` and map the TCP path to shoulder angles and rates (a
    drive-timed segment gives them itself)."""
    return segments_reference(plan.segments, geometry, dt)


def segments_reference(segments: list[Segment], geometry: DeltaGeometry, dt: float) -> JointReference:
    """:func:`joint_reference` of a list of segments (a plan's, or moves planned on line)."""
    q_parts, qdot_parts, tcp_parts, index_parts, bounds = [], [], [], [], []
    count = 0
    for k, segment in enumerate(segments):
        if segment.move is not None:
            q, qdot, tcp = segment.move.sample(dt, segment.reverse)
        else:
            tcp, vel = sample_segment(segment, dt)
            q, ok = ik(geometry, tcp)
            if not np.all(ok):
                bad = int(np.flatnonzero(~ok)[0])
                raise ValueError(f"the motion passes an unreachable point {tcp[bad].round(4).tolist()}")
            qdot = np.linalg.solve(jacobian(geometry, q), vel[..., None])[..., 0]
        q_parts.append(q)
        qdot_parts.append(qdot)
        tcp_parts.append(tcp)
        index_parts.append(np.full(len(tcp), k))
        bounds.append((count, count + len(tcp)))
        count += len(tcp)
    qdot = np.vstack(qdot_parts)
    _check_joint_limits(qdot, dt, geometry)
    return JointReference(
        dt=dt,
        q=np.vstack(q_parts),
        qdot=qdot,
        tcp=np.vstack(tcp_parts),
        segment_index=np.concatenate(index_parts),
        segment_bounds=bounds,
    )
