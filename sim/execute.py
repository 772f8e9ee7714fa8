"""Run a picking sequence in MuJoCo, headless, and measure what the physics did.

The motion model (:mod:`sim.motion`) turns the sequence into straight TCP
segments; their joint reference drives the split-PD shoulder servos through
``mujoco.rollout`` one segment at a time, so no Python runs per physics step.
The executor reacts where a real controller would:

* after each approach it holds the reference until the TCP (measured) is
  within ``pick_tolerance`` of the capitulum, for at most ``settle_timeout``;
* it then dwells; the pick succeeds if the TCP stays within tolerance for the
  whole dwell, and the head is marked picked (recoloured, its collisions off);
* after the last segment it waits likewise for the TCP to be back home.

In a field trial the executor first drives the chassis to the stop
(:meth:`Executor.drive`) with the arm held at home, and the picks start from
where the chassis measurably stands. Heads picked at earlier stops are marked
picked in the model before anything runs.

So executed time is the planned time plus every wait the physics forced.
Everything measured comes from sensors computed in C each step: TCP path,
tracking error against the reference, loop-closure gaps, shoulder torques and
rates (effort and energy), and per-geom touch counts for collateral contacts
(arm against any crop geom other than the capitulum being picked, counted as
contact onsets). MuJoCo warnings and non-finite states stop the run and are
reported with the simulation time.
"""

from __future__ import annotations

import copy
import dataclasses
from collections.abc import Iterable
from dataclasses import dataclass, field

import mujoco
import numpy as np
from mujoco import rollout
from numpy.typing import NDArray

from safpick.sim.arm_model import ShoulderJoint
from safpick.sim.cell import Cell
from safpick.sim.field import UnreachableHead
from safpick.sim.motion import (
    Limits,
    MotionConfig,
    MotionPlan,
    Segment,
    approach_point,
    joint_reference,
    motion_envelope,
    plan_motion,
    rest_to_rest_duration,
    sample_segment,
)
from safpick.sim.results import DriveResult, ExecutionResult, PickOutcome, PickRecord, Trace
from safpick.sim.robot import DeltaGeometry, Reach, check_reach, home_angles

PICKED_RGBA = (0.55, 0.55, 0.55, 0.35)
SETTLE_CHUNK_S = 0.01
"""Waits are simulated in chunks of this length while the TCP is checked."""


@dataclass
class _PhaseStats:
    """Scalar statistics of one phase of the executor's run (a drive, or a stop's picks)."""

    path: float = 0.0
    track_sq: float = 0.0
    track_max: float = 0.0
    samples: int = 0
    loop_max: float = 0.0
    torque_sq: float = 0.0
    torque_sq_per_shoulder: NDArray = field(default_factory=lambda: np.zeros(3))
    torque_peak: float = 0.0
    """Largest |shoulder torque| of any step (N m)."""
    saturated_steps: int = 0
    """Steps in which some shoulder's torque sat at its drive's limit."""
    energy: float = 0.0
    """Shoulder work, sum of |torque x rate| dt (J)."""
    chassis_energy: float = 0.0
    """Chassis drive work, sum of |F v| dt (J)."""
    collateral: int = 0
    collateral_geoms: set[str] = field(default_factory=set)


class _Recorder:
    """Accumulates sensor statistics per phase, and the sampled trace of every rollout."""

    def __init__(self, cell: Cell, keep_every: int | None, joint: ShoulderJoint) -> None:
        """Keep every ``keep_every``-th sample for the trace; None keeps none (statistics only).
        ``joint`` is the executor's: how its shoulders are driven and clamped."""
        self.cell = cell
        self.keep_every = keep_every
        self.joint = joint
        self.columns: dict[str, list[NDArray]] = {f.name: [] for f in dataclasses.fields(Trace)}
        self.last_tcp: NDArray | None = None
        """The path runs on across phases: a phase's first step continues from the last one."""

    def add(
        self,
        stats: _PhaseStats,
        t0: float,
        dt: float,
        states: NDArray,
        sensors: NDArray,
        ref_tcp: NDArray,
    ) -> None:
        """Sensors of step k read the state at its start, t0 + k dt; states[k] is after it."""
        h = self.cell.handles
        tcp = sensors[:, h.tcp_sensor]
        path_points = tcp if self.last_tcp is None else np.vstack([self.last_tcp, tcp])
        stats.path += float(np.sum(np.linalg.norm(np.diff(path_points, axis=0), axis=1)))
        self.last_tcp = tcp[-1]
        error = np.linalg.norm(tcp - ref_tcp, axis=1)
        stats.track_sq += float(np.sum(error**2))
        stats.track_max = max(stats.track_max, float(error.max()))
        stats.samples += len(error)
        gaps = np.linalg.norm(sensors[:, h.loop_gap_sensor], axis=-1).max(axis=1)
        stats.loop_max = max(stats.loop_max, float(gaps.max()))
        rate = sensors[:, h.shoulder_vel_sensor]
        torque, saturated, limit = self._torques(sensors, rate)
        stats.torque_sq += float(np.sum(torque**2))
        stats.torque_sq_per_shoulder = stats.torque_sq_per_shoulder + np.sum(torque**2, axis=0)
        stats.torque_peak = max(stats.torque_peak, float(np.abs(torque).max()))
        stats.saturated_steps += int(np.sum(saturated))
        stats.energy += float(np.sum(np.abs(torque * rate)) * dt)
        if self.keep_every is None:
            return
        keep = slice(None, None, self.keep_every)
        qpos_slice = slice(1, 1 + self.cell.model.nq)  # FULLPHYSICS state: time, qpos, qvel, ...
        kept = {
            "time": (t0 + dt * np.arange(len(states)))[keep],
            "qpos_time": states[keep, 0],
            "qpos": states[keep, qpos_slice],
            "tcp": tcp[keep],
            "reference_tcp": ref_tcp[keep],
            "tracking_error": error[keep],
            "loop_gap": gaps[keep],
            "shoulder_torque": torque[keep],
            "torque_limit": limit[keep],
        }
        for name, values in kept.items():
            self.columns[name].append(values)

    def _torques(self, sensors: NDArray, rate: NDArray) -> tuple[NDArray, NDArray, NDArray]:
        """Per step: each shoulder's torque (T, 3), whether some shoulder's drive gave all it had (T,),
        and what each could give at its speed (T, 3)."""
        parts = sensors[:, self.cell.handles.shoulder_force_sensor]  # (T, 3, 2): position, velocity
        edge = self.joint.max_torque * (1 - 1e-9)  # at the clamp, to within float rounding
        if not self.joint.gearmotor:
            # Split PD: each part has its own clamp, and the sum is the torque (as the first stage had it).
            torque = parts.sum(axis=2)
            saturated = np.any(np.abs(parts) >= edge, axis=(1, 2))
            return torque, saturated, np.full(torque.shape, 2 * self.joint.max_torque)
        torque = sensors[:, self.cell.handles.shoulder_torque_sensor]  # after the joint's clamp
        saturated = np.any((np.abs(parts[:, :, 0]) >= edge) | (np.abs(torque) >= edge), axis=1)
        return torque, saturated, self.cell.scenario.drive.torque_limit(rate)

    def trace(self) -> Trace | None:
        if not self.columns["time"]:
            return None
        joined = {
            name: (np.vstack(parts) if parts[0].ndim == 2 else np.concatenate(parts))
            for name, parts in self.columns.items()
        }
        return Trace(**joined)


class Executor:
    """The robot in the physics at one stop: drives the chassis there, then plays a picking sequence.

    It works on its own copy of the cell's model (picked heads are greyed and lose their
    collisions) and returns what it measured; it changes nothing it is given.
    """

    def __init__(
        self,
        cell: Cell,
        chassis_x: float = 0.0,
        record_every: float | None = 1 / 50,
        start_state: dict[str, NDArray] | None = None,
        picked_heads: Iterable[int] = (),
    ) -> None:
        """``start_state`` (from :meth:`robot_state` of the previous stop's executor) carries the robot
        over from another cell of the same robot, as it stood; else it starts at home at ``chassis_x``.
        ``picked_heads`` (field indices, picked at earlier stops) are gone before anything runs."""
        self.cell = cell
        self.model = copy.copy(cell.model)
        self.data = cell.make_data(chassis_x)
        if start_state is not None:
            # Cells differ only in static crop geoms, so the robot's state vectors line up.
            for name, value in start_state.items():
                getattr(self.data, name)[:] = value
            mujoco.mj_forward(self.model, self.data)
        self.motion = cell.scenario.motion
        self.geometry = cell.scenario.robot
        self.joint = ShoulderJoint.of(cell.scenario.dynamics, cell.scenario.drive)
        self.dt = self.model.opt.timestep
        self.n_sub = cell.scenario.sim.n_substeps
        self.control_dt = cell.scenario.sim.control_dt
        keep = None if record_every is None else max(1, round(record_every / self.dt))
        self.recorder = _Recorder(cell, keep, self.joint)
        self.state_spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
        self.state = np.empty(mujoco.mj_stateSize(self.model, self.state_spec))
        self.diverged: str | None = None
        self.steps = 0
        """Physics steps run; times are counted in steps so they do not drift with float sums."""
        h = cell.handles
        self.touch_geoms = h.touch_geoms
        self.touch_prev = np.zeros(len(h.touch_geoms), dtype=bool)
        self.target_geom = -1
        """The capitulum being picked: touching it is not collateral."""
        self.stats = _PhaseStats()
        for head in picked_heads:
            self._grey_out(int(h.head_geoms[int(head)]))

    # -- low level --------------------------------------------------------------------------

    def _run(
        self, q: NDArray, qdot: NDArray, ref_tcp: NDArray, chassis: NDArray | None = None
    ) -> NDArray | None:
        """Roll out control samples (each held for n_substeps steps); returns TCP per step.

        ``chassis`` is the drive's command per sample; without it the drive holds its last one.
        """
        if self.diverged:
            return None
        h = self.cell.handles
        control = np.repeat(np.tile(self.data.ctrl, (len(q), 1)), self.n_sub, axis=0)
        position, velocity = self.joint.controls(q, qdot)
        control[:, h.position_actuators] = np.repeat(position, self.n_sub, axis=0)
        control[:, h.velocity_actuators] = np.repeat(velocity, self.n_sub, axis=0)
        if chassis is not None:
            control[:, h.chassis_actuator] = np.repeat(chassis, self.n_sub)
        # Sample k is the reference at the start of its control step, when that step's
        # sensors read the state: compare them directly.
        ref_steps = np.repeat(ref_tcp, self.n_sub, axis=0)
        mujoco.mj_getState(self.model, self.data, self.state, self.state_spec)
        t0 = float(self.data.time)
        states, sensors = rollout.rollout(self.model, self.data, self.state, control[None])
        states, sensors = states[0], sensors[0]
        warned = [mujoco.mjtWarning(i).name for i, w in enumerate(self.data.warning) if w.number]
        if not np.all(np.isfinite(states)) or warned:
            self.diverged = self._divergence(states, t0, warned)
            return None
        mujoco.mj_setState(self.model, self.data, states[-1], self.state_spec)
        self._chassis_work(states, control)
        self.steps += len(control)
        self.data.ctrl[:] = control[-1]
        self.recorder.add(self.stats, t0, self.dt, states, sensors, ref_steps)
        self._count_touches(sensors)
        return sensors[:, h.tcp_sensor]

    def _divergence(self, states: NDArray, t0: float, warned: list[str]) -> str:
        """Why and when a rollout failed: MuJoCo resets the data when it detects divergence, so the
        time column stops rising (or turns non-finite) at the step that failed."""
        times = states[:, 0]
        ok = np.isfinite(times) & (
            np.abs(times - (t0 + self.dt * np.arange(1, len(times) + 1))) < 0.5 * self.dt
        )
        bad = int(np.argmin(ok)) if not ok.all() else len(states) - 1
        why = ", ".join(warned) if warned else "non-finite state"
        return f"{why} at t = {t0 + bad * self.dt:.3f} s"

    def _chassis_work(self, states: NDArray, control: NDArray) -> None:
        """Drive work, sum of |F v| dt, with F the position servo's force recomputed from the state."""
        h = self.cell.handles
        x = states[:, 1 + h.chassis_qpos]
        v = states[:, 1 + self.model.nq + h.chassis_dof]
        act = h.chassis_actuator
        kp, kv = self.model.actuator_gainprm[act, 0], -self.model.actuator_biasprm[act, 2]
        low, high = self.model.actuator_forcerange[act]
        force = np.clip(kp * (control[:, act] - x) - kv * v, low, high)
        self.stats.chassis_energy += float(np.sum(np.abs(force * v)) * self.dt)

    def _count_touches(self, sensors: NDArray) -> None:
        if len(self.touch_geoms) == 0:
            return
        touching = sensors[:, self.cell.handles.touch_sensor] > 0
        before = np.vstack([self.touch_prev[None], touching[:-1]])
        onsets = touching & ~before
        onsets[:, self.touch_geoms == self.target_geom] = False
        if onsets.any():
            self.stats.collateral += int(onsets.sum())
            for g in self.touch_geoms[onsets.any(axis=0)]:
                self.stats.collateral_geoms.add(self.model.geom(int(g)).name)
        self.touch_prev = touching[-1]

    def _hold(self, q: NDArray, tcp: NDArray, seconds: float) -> NDArray | None:
        n = max(1, round(seconds / self.control_dt))
        return self._run(np.repeat(q[None], n, 0), np.zeros((n, 3)), np.repeat(tcp[None], n, 0))

    def _wait_until_within(self, q: NDArray, target: NDArray, timeout: float) -> bool:
        """Hold ``q`` until the measured TCP is within tolerance of ``target``."""
        tol = self.motion.pick_tolerance
        if np.linalg.norm(self.cell.tcp_in_arm_frame(self.data) - target) <= tol:
            return True
        waited = 0.0
        while waited < timeout - 1e-12:
            tcp = self._hold(q, target, SETTLE_CHUNK_S)
            if tcp is None:
                return False
            waited += SETTLE_CHUNK_S
            if np.linalg.norm(tcp[-1] - target) <= tol:
                return True
        return False

    def _next_phase(self) -> _PhaseStats:
        """The statistics of the phase that ends; the next starts from zero (the trace runs on)."""
        finished, self.stats = self.stats, _PhaseStats()
        return finished

    @property
    def chassis_x(self) -> float:
        return float(self.data.qpos[self.cell.handles.chassis_qpos])

    def robot_state(self) -> dict[str, NDArray]:
        """Positions, velocities, controls and warm start: what the next stop's executor starts from."""
        return {
            name: getattr(self.data, name).copy()
            for name in ("qpos", "qvel", "act", "ctrl", "qacc_warmstart")
        }

    def trace(self) -> Trace | None:
        """Everything recorded so far (None when the executor keeps no trace)."""
        return self.recorder.trace()

    # -- the drive between stops ------------------------------------------------------------

    def drive(self, target_x: float) -> DriveResult:
        """Drive the chassis to ``target_x`` with the arm held at home, as the scenario's trial settings say.

        The chassis follows a jerk-limited rest-to-rest profile (ruckig, as the
        arm's moves) within ``trial.drive_speed``, ``drive_acceleration`` and
        ``drive_jerk``. Its drive is a position servo with damping ``kv``; the
        command leads the profile by ``kv / kp`` times its speed, so the servo's
        damping term tracks the profile's speed instead of braking against it.
        The chassis has arrived when it is within ``trial.arrive_tolerance`` of
        the target and slower than ``arrive_speed``; that wait lasts at most
        ``arrive_timeout``.
        """
        before = self.steps
        arrived = self._drive(target_x)
        stats = self._next_phase()  # the picks' statistics start after the drive
        return DriveResult(
            arrived=arrived,
            time_s=(self.steps - before) * self.dt,
            chassis_x=self.chassis_x,
            energy_j=stats.chassis_energy,
            arm_energy_j=stats.energy,
            collateral_contacts=stats.collateral,
            diverged=self.diverged,
            peak_shoulder_torque_n_m=stats.torque_peak,
            saturated_time_s=stats.saturated_steps * self.dt,
        )

    def _drive(self, target_x: float) -> bool:
        trial = self.cell.scenario.trial
        limits = Limits(trial.drive_speed, trial.drive_acceleration, trial.drive_jerk)
        h = self.cell.handles
        home = self.geometry.home_tcp
        q_home = home_angles(self.geometry)
        act = h.chassis_actuator
        lead = -self.model.actuator_biasprm[act, 2] / self.model.actuator_gainprm[act, 0]
        start = self.chassis_x
        segment = Segment("drive", np.array([start, 0, 0]), np.array([target_x, 0, 0]), 0.0, limits)
        if segment.length > 1e-9:
            segment = dataclasses.replace(
                segment, duration=float(rest_to_rest_duration(segment.length, limits))
            )
            position, velocity = sample_segment(segment, self.control_dt)
            n = len(position)
            command = position[:, 0] + lead * velocity[:, 0]
            held = (np.repeat(q_home[None], n, 0), np.zeros((n, 3)), np.repeat(home[None], n, 0))
            if self._run(*held, command) is None:
                return False
        self.data.ctrl[act] = target_x
        waited = 0.0
        while True:
            x, v = self.chassis_x, float(self.data.qvel[h.chassis_dof])
            if abs(x - target_x) <= trial.arrive_tolerance and abs(v) <= trial.arrive_speed:
                return True
            if waited >= trial.arrive_timeout - 1e-12:
                return False
            if self._hold(q_home, home, SETTLE_CHUNK_S) is None:
                return False
            waited += SETTLE_CHUNK_S

    def _grey_out(self, geom: int) -> None:
        """A picked head stays visible, greyed, and no longer collides."""
        if geom >= 0:
            self.model.geom_rgba[geom] = PICKED_RGBA
            self.model.geom_contype[geom] = 0

    # -- the picks --------------------------------------------------------------------------

    def execute(
        self, points: NDArray[np.float64], order: NDArray[np.int64], head_ids: NDArray[np.int64] | None = None
    ) -> ExecutionResult:
        """Pick ``points[order]`` (arm frame, m) from where the robot stands; see :func:`execute_sequence`."""
        check_sequence(points, order)
        points = np.asarray(points, dtype=np.float64)
        head_ids = self._check_head_ids(head_ids, len(points))
        keep, unreachable = _reach_filter(self.geometry, self.motion, points, order, head_ids)
        plan = plan_motion(
            points, keep, self.geometry.home_tcp, self.motion, self.control_dt, self.cell.scenario.arm_timing
        )
        start_steps = self.steps
        records = self._play(plan, head_ids)
        stats = self._next_phase()
        samples = max(stats.samples, 1)
        return ExecutionResult(
            # Both ends as steps x dt, as the drive's time is: results.csv holds these bits exactly.
            executed_time_s=self.steps * self.dt - start_steps * self.dt,
            predicted_time_s=plan.duration,
            path_length_m=stats.path,
            planned_path_length_m=float(sum(s.length for s in plan.segments)),
            planned_route=plan.route(),
            picks=tuple(records),
            unreachable=tuple(unreachable),
            collateral_contacts=stats.collateral,
            collateral_geoms=tuple(sorted(stats.collateral_geoms)),
            max_tracking_error_mm=1e3 * stats.track_max,
            rms_tracking_error_mm=1e3 * float(np.sqrt(stats.track_sq / samples)),
            max_loop_violation_mm=1e3 * stats.loop_max,
            rms_shoulder_torque_n_m=float(np.sqrt(stats.torque_sq / (3 * samples))),
            worst_shoulder_rms_torque_n_m=float(np.sqrt(stats.torque_sq_per_shoulder.max() / samples)),
            peak_shoulder_torque_n_m=stats.torque_peak,
            saturated_time_s=stats.saturated_steps * self.dt,
            energy_j=stats.energy,
            chassis_energy_j=stats.chassis_energy,
            chassis_x=self.chassis_x,
            started_at_s=start_steps * self.dt,
            diverged=self.diverged,
            trace=self.trace(),
        )

    def _check_head_ids(self, head_ids: NDArray[np.int64] | None, n: int) -> NDArray[np.int64]:
        """Field head index per point; -1 (no head: bare points) for all when not given."""
        if head_ids is None:
            return np.full(n, -1, dtype=np.int64)
        head_ids = np.asarray(head_ids, dtype=np.int64)
        if head_ids.shape != (n,) or np.any(head_ids >= self.cell.field.n_heads):
            raise ValueError(
                f"head_ids must give a field head index (< {self.cell.field.n_heads}) or -1 for each of the "
                f"{n} points"
            )
        return head_ids

    def _play(self, plan: MotionPlan, head_ids: NDArray[np.int64]) -> list[PickRecord]:
        """Run the plan's segments; a pick's outcome is decided by the TCP during its dwell."""
        reference = joint_reference(plan, self.geometry, self.control_dt)
        geoms = [int(self.cell.handles.head_geoms[h]) if h >= 0 else -1 for h in head_ids]
        records: list[PickRecord] = []
        arrive, settled, error, outcome = np.nan, False, np.nan, PickOutcome.NOT_REACHED
        for k, segment in enumerate(plan.segments):
            start, stop = reference.segment_bounds[k]
            q, qdot, tcp = reference.q[start:stop], reference.qdot[start:stop], reference.tcp[start:stop]
            point = segment.target
            if segment.kind == "approach":
                self.target_geom = geoms[point]
            if segment.kind == "dwell":
                # Settle on the capitulum before the suction starts; the dwell runs
                # either way, as the controller cannot know the pick will fail.
                settled = self._wait_until_within(q[0], segment.end, self.motion.settle_timeout)
                arrive = float(self.data.time)
            measured = self._run(q, qdot, tcp)
            if measured is None:
                break
            if segment.kind == "dwell":
                error = float(np.max(np.linalg.norm(measured - segment.end, axis=1)))
                outcome = self._dwell_outcome(settled, error)
                if outcome is PickOutcome.PICKED:
                    self._grey_out(geoms[point])
            if segment.kind == "retreat":
                records.append(
                    PickRecord(
                        point=point,
                        head=int(head_ids[point]),
                        outcome=outcome,
                        arrive_time_s=arrive,
                        done_time_s=float(self.data.time),
                        max_dwell_error_mm=1e3 * error,
                    )
                )
                arrive, error, outcome = np.nan, np.nan, PickOutcome.NOT_REACHED
                self.target_geom = -1
        done = {r.point for r in records}
        for target in plan.order:
            if int(target) not in done:  # the run stopped early
                records.append(
                    PickRecord(
                        point=int(target),
                        head=int(head_ids[target]),
                        outcome=PickOutcome.NOT_REACHED,
                        arrive_time_s=np.nan,
                        done_time_s=float(self.data.time),
                        max_dwell_error_mm=np.nan,
                    )
                )
        if not self.diverged:
            self._wait_until_within(home_angles(self.geometry), plan.home, self.motion.settle_timeout)
        return records

    def _dwell_outcome(self, settled: bool, error: float) -> PickOutcome:
        if not settled:
            return PickOutcome.NOT_SETTLED
        if error <= self.motion.pick_tolerance:
            return PickOutcome.PICKED
        return PickOutcome.LEFT_TOLERANCE


def _reach_filter(
    geometry: DeltaGeometry,
    motion: MotionConfig,
    points: NDArray[np.float64],
    order: NDArray[np.int64],
    head_ids: NDArray[np.int64],
) -> tuple[NDArray[np.int64], list[UnreachableHead]]:
    """The order without the points that fail the reach test (for the head or its approach point)."""
    head_reason = check_reach(geometry, points)
    approach = np.array([approach_point(p, motion) for p in points]).reshape(-1, 3)
    # The approach point lies above the workspace by design: judge it on the arm alone.
    approach_reason = check_reach(motion_envelope(geometry, motion), approach)
    reason = np.where(head_reason != Reach.OK, head_reason, approach_reason)
    keep = np.array([int(i) for i in order if reason[i] == Reach.OK], dtype=np.int64)
    unreachable = [
        UnreachableHead(head=int(head_ids[i]), reason=Reach(int(reason[i])).description, point=int(i))
        for i in order
        if reason[i] != Reach.OK
    ]
    return keep, unreachable


def check_sequence(points: NDArray[np.float64], order: NDArray[np.int64]) -> None:
    """Refuse a sequence that is not a finite set of points visited in a valid order."""
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 3:
        raise ValueError(f"points must have shape (N, 3), got {points.shape}")
    bad = np.flatnonzero(~np.all(np.isfinite(points), axis=1))
    if len(bad):
        raise ValueError(f"the sequence holds NaN or inf coordinates at points {bad.tolist()}")
    order = np.asarray(order)
    if not np.issubdtype(order.dtype, np.integer):
        raise ValueError(f"the order must be integer indices, got dtype {order.dtype}")
    if sorted(order.tolist()) != list(range(len(points))):
        raise ValueError(f"the order must visit each of the {len(points)} points once, got {order.tolist()}")


def execute_sequence(
    cell: Cell,
    points: NDArray[np.float64],
    order: NDArray[np.int64],
    *,
    chassis_x: float = 0.0,
    head_ids: NDArray[np.int64] | None = None,
    record_every: float | None = 1 / 50,
) -> ExecutionResult:
    """Pick ``points[order]`` (arm frame, m) on ``cell`` with the chassis at ``chassis_x``, arm at home.

    Points that fail the reach test (for the head or its approach point) are
    skipped and reported in ``unreachable``; the rest keep their order.
    ``head_ids`` names each point's field head (its geom is greyed once picked,
    and touching it while it is picked is not collateral).
    """
    return Executor(cell, chassis_x, record_every).execute(points, order, head_ids)
