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
from dataclasses import dataclass, field

import mujoco
import numpy as np
from mujoco import rollout
from numpy.typing import NDArray

from sim.cell import Cell
from sim.motion import (
    Limits,
    MotionPlan,
    Segment,
    approach_point,
    joint_reference,
    motion_envelope,
    plan_motion,
    rest_to_rest_duration,
    sample_segment,
)
from sim.robot import Reach, check_reach, ik

PICKED_RGBA = (0.55, 0.55, 0.55, 0.35)
SETTLE_CHUNK_S = 0.01
"""Waits are simulated in chunks of this length while the TCP is checked."""


@dataclass(frozen=True)
class PickRecord:
    """One head of the sequence and what happened to it."""

    point: int
    """Index into the sequenced points."""
    head: int
    """Field head index (-1 if the caller gave bare points)."""
    picked: bool
    reason: str
    """'picked', 'did not settle within tolerance', 'left tolerance during dwell'."""
    arrive_time_s: float
    """When the approach ended and the TCP was within tolerance (or the wait gave up); like
    ``done_time_s``, counted from the executor's start (in a trial, the start of the drive)."""
    done_time_s: float
    """When the retreat ended."""
    max_dwell_error_mm: float


@dataclass(frozen=True)
class ExecutionResult:
    planner: str
    executed_time_s: float
    predicted_time_s: float
    path_length_m: float
    """TCP path length in the physics (m)."""
    planned_path_length_m: float
    planned_route: NDArray[np.float64]
    """(K, 3) the planned TCP polyline (arm frame, m), arches included."""
    picks: list[PickRecord]
    unreachable: list[dict[str, object]]
    """Heads skipped before execution, with the reason."""
    collateral_contacts: int
    """Onsets of arm contact with crop geoms other than the capitulum being picked."""
    collateral_geoms: list[str]
    max_tracking_error_mm: float
    rms_tracking_error_mm: float
    max_loop_violation_mm: float
    effort_rms_nm: float
    """RMS of each shoulder's actuator torque over the run (N m). The arm's weight is
    carried by MuJoCo's gravity compensation, outside the actuators, so it is not
    included (assets/delta_arm/README.md)."""
    energy_j: float
    """Mechanical work of the shoulder actuators, sum of |torque x rate| dt (J); weight excluded."""
    diverged: str | None = None
    """Why and when the simulation stopped early, or None."""
    planning_time_s: float = 0.0
    drive_time_s: float = 0.0
    """Driving to the stop and settling there, before the picks (trials only)."""
    drive_energy_j: float = 0.0
    """Mechanical work of the chassis drive, sum of |F v| dt (J).

    Everything else here is the picks' alone: path, tracking, effort, energy and
    contacts count from the end of the drive; times (``PickRecord``) from its start."""
    chassis_x: float = 0.0
    """Where the chassis stood while picking (m, measured)."""
    trace: dict[str, NDArray] = field(default_factory=dict, repr=False)
    """Sampled time series for replays: time, qpos, tcp, reference tcp, tracking error, loop gap."""

    @property
    def picked(self) -> int:
        return sum(p.picked for p in self.picks)

    @property
    def missed(self) -> int:
        return sum(not p.picked for p in self.picks)

    @property
    def prediction_error(self) -> float:
        """(executed - predicted) / predicted."""
        return self.executed_time_s / self.predicted_time_s - 1.0 if self.predicted_time_s else 0.0

    def summary(self) -> dict[str, object]:
        return {
            "planner": self.planner,
            "executed_time_s": self.executed_time_s,
            "predicted_time_s": self.predicted_time_s,
            "prediction_error": self.prediction_error,
            "path_length_m": self.path_length_m,
            "planned_path_length_m": self.planned_path_length_m,
            "picked": self.picked,
            "missed": self.missed,
            "missed_heads": [{"head": p.head, "reason": p.reason} for p in self.picks if not p.picked],
            "unreachable": len(self.unreachable),
            "unreachable_heads": self.unreachable,
            "collateral_contacts": self.collateral_contacts,
            "collateral_geoms": self.collateral_geoms,
            "max_tracking_error_mm": self.max_tracking_error_mm,
            "rms_tracking_error_mm": self.rms_tracking_error_mm,
            "max_loop_violation_mm": self.max_loop_violation_mm,
            "effort_rms_nm": self.effort_rms_nm,
            "energy_j": self.energy_j,
            "planning_time_s": self.planning_time_s,
            "drive_time_s": self.drive_time_s,
            "drive_energy_j": self.drive_energy_j,
            "diverged": self.diverged,
            "pick_times_s": [p.done_time_s for p in self.picks],
        }


class _Recorder:
    """Accumulates sensor traces of consecutive rollouts."""

    def __init__(self, cell: Cell, keep_every: int | None) -> None:
        """Keep every ``keep_every``-th sample for the trace; None keeps none (summaries only)."""
        self.cell = cell
        self.keep_every = keep_every
        self.time: list[NDArray] = []
        self.qpos_time: list[NDArray] = []
        self.qpos: list[NDArray] = []
        self.tcp: list[NDArray] = []
        self.ref_tcp: list[NDArray] = []
        self.track: list[NDArray] = []
        self.loop: list[NDArray] = []
        self.path = 0.0
        self.last_tcp: NDArray | None = None
        self.track_sq = 0.0
        self.track_max = 0.0
        self.samples = 0
        self.loop_max = 0.0
        self.torque_sq = 0.0
        self.energy = 0.0
        self.touch_prev: NDArray | None = None
        self.touch_onsets: NDArray | None = None

    def take_energy(self) -> float:
        """The shoulder work so far; then every scalar statistic restarts (the trace is kept)."""
        energy = self.energy
        self.path = self.track_sq = self.track_max = self.loop_max = self.torque_sq = self.energy = 0.0
        self.samples = 0
        return energy

    def add(self, t0: float, dt: float, states: NDArray, sensors: NDArray, ref_tcp: NDArray) -> None:
        """Sensors of step k read the state at its start, t0 + k dt; states[k] is after it."""
        h = self.cell.handles
        tcp = sensors[:, h.tcp_sensor]
        path_points = tcp if self.last_tcp is None else np.vstack([self.last_tcp, tcp])
        self.path += float(np.sum(np.linalg.norm(np.diff(path_points, axis=0), axis=1)))
        self.last_tcp = tcp[-1]
        error = np.linalg.norm(tcp - ref_tcp, axis=1)
        self.track_sq += float(np.sum(error**2))
        self.track_max = max(self.track_max, float(error.max()))
        self.samples += len(error)
        gaps = np.linalg.norm(sensors[:, h.loop_gap_sensor], axis=-1).max(axis=1)
        self.loop_max = max(self.loop_max, float(gaps.max()))
        torque = sensors[:, h.shoulder_force_sensor].sum(axis=2)  # (T, 3) position + velocity parts
        rate = sensors[:, h.shoulder_vel_sensor]
        self.torque_sq += float(np.sum(torque**2))
        self.energy += float(np.sum(np.abs(torque * rate)) * dt)
        if self.keep_every is None:
            return
        keep = slice(None, None, self.keep_every)
        self.time.append((t0 + dt * np.arange(len(states)))[keep])
        qpos_slice = slice(1, 1 + self.cell.model.nq)  # FULLPHYSICS state: time, qpos, qvel, ...
        self.qpos_time.append(states[keep, 0])
        self.qpos.append(states[keep, qpos_slice])
        self.tcp.append(tcp[keep])
        self.ref_tcp.append(ref_tcp[keep])
        self.track.append(error[keep])
        self.loop.append(gaps[keep])

    def trace(self) -> dict[str, NDArray]:
        if not self.time:
            return {}
        return {
            "time": np.concatenate(self.time),
            "qpos_time": np.concatenate(self.qpos_time),
            "qpos": np.vstack(self.qpos),
            "tcp": np.vstack(self.tcp),
            "reference_tcp": np.vstack(self.ref_tcp),
            "tracking_error": np.concatenate(self.track),
            "loop_gap": np.concatenate(self.loop),
        }


class Executor:
    """Plays one motion plan on a cell; see the module docstring."""

    def __init__(
        self,
        cell: Cell,
        chassis_x: float = 0.0,
        record_every: float | None = 1 / 50,
        head_ids: NDArray[np.int64] | None = None,
        start_state: dict[str, NDArray] | None = None,
    ) -> None:
        """``start_state`` (from :meth:`robot_state` of the previous stop's executor) carries the robot
        over from another cell of the same robot, as it stood; else it starts at home at ``chassis_x``."""
        self.cell = cell
        # Picking recolours heads and switches their collisions off: work on a copy.
        self.model = copy.copy(cell.model)
        self.data = cell.make_data(chassis_x)
        if start_state is not None:
            # Cells differ only in static crop geoms, so the robot's state vectors line up.
            for name, value in start_state.items():
                getattr(self.data, name)[:] = value
            mujoco.mj_forward(self.model, self.data)
        self.motion = cell.scenario.motion
        self.geometry = cell.scenario.robot
        self.dt = self.model.opt.timestep
        self.n_sub = cell.scenario.sim.n_substeps
        self.control_dt = cell.scenario.sim.control_dt
        keep = None if record_every is None else max(1, round(record_every / self.dt))
        self.recorder = _Recorder(cell, keep)
        self.state_spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
        self.state = np.empty(mujoco.mj_stateSize(self.model, self.state_spec))
        self.head_ids = head_ids
        self.diverged: str | None = None
        self.steps = 0
        """Physics steps run; times are counted in steps so they do not drift with float sums."""
        h = cell.handles
        self.touch_geoms = h.touch_geoms
        self.touch_prev = np.zeros(len(h.touch_geoms), dtype=bool)
        self.collateral = 0
        self.collateral_names: set[str] = set()
        self.target_geom = -1
        self.drive_energy = 0.0
        """Chassis drive work (J)."""
        self.drive_steps = 0
        """Steps spent driving; picking time is the rest."""
        self.drive_arm_energy = 0.0
        """Shoulder work while the arm held home during drives (J)."""
        self.drive_collateral = 0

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
        control[:, h.position_actuators] = np.repeat(q, self.n_sub, axis=0)
        control[:, h.velocity_actuators] = np.repeat(qdot, self.n_sub, axis=0)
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
            # MuJoCo resets the data when it detects divergence, so the time column
            # stops rising (or turns non-finite) at the step that failed.
            times = states[:, 0]
            ok = np.isfinite(times) & (
                np.abs(times - (t0 + self.dt * np.arange(1, len(times) + 1))) < 0.5 * self.dt
            )
            bad = int(np.argmin(ok)) if not ok.all() else len(states) - 1
            why = ", ".join(warned) if warned else "non-finite state"
            self.diverged = f"{why} at t = {t0 + bad * self.dt:.3f} s"
            return None
        mujoco.mj_setState(self.model, self.data, states[-1], self.state_spec)
        self._chassis_work(states, control)
        self.steps += len(control)
        self.data.ctrl[:] = control[-1]
        self.recorder.add(t0, self.dt, states, sensors, ref_steps)
        self._count_touches(sensors)
        return sensors[:, h.tcp_sensor]

    def _chassis_work(self, states: NDArray, control: NDArray) -> None:
        """Drive work, sum of |F v| dt, with F the position servo's force recomputed from the state."""
        h = self.cell.handles
        x = states[:, 1 + h.chassis_qpos]
        v = states[:, 1 + self.model.nq + h.chassis_dof]
        act = h.chassis_actuator
        kp, kv = self.model.actuator_gainprm[act, 0], -self.model.actuator_biasprm[act, 2]
        low, high = self.model.actuator_forcerange[act]
        force = np.clip(kp * (control[:, act] - x) - kv * v, low, high)
        self.drive_energy += float(np.sum(np.abs(force * v)) * self.dt)

    def _count_touches(self, sensors: NDArray) -> None:
        if len(self.touch_geoms) == 0:
            return
        touching = sensors[:, self.cell.handles.touch_sensor] > 0
        before = np.vstack([self.touch_prev[None], touching[:-1]])
        onsets = touching & ~before
        onsets[:, self.touch_geoms == self.target_geom] = False
        if onsets.any():
            self.collateral += int(onsets.sum())
            for g in self.touch_geoms[onsets.any(axis=0)]:
                self.collateral_names.add(self.model.geom(int(g)).name)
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

    def robot_state(self) -> dict[str, NDArray]:
        """Positions, velocities, controls and warm start: what the next stop's executor starts from."""
        return {
            name: getattr(self.data, name).copy()
            for name in ("qpos", "qvel", "act", "ctrl", "qacc_warmstart")
        }

    # -- the drive between stops ------------------------------------------------------------

    def drive(self, target_x: float, limits: Limits, tolerance: float, speed: float, timeout: float) -> bool:
        """Drive the chassis to ``target_x`` with the arm held at home; True once it has settled there.

        The chassis follows a jerk-limited rest-to-rest profile (ruckig, as the
        arm's moves). Its drive is a position servo with damping ``kv``; the
        command leads the profile by ``kv / kp`` times its speed, so the servo's
        damping term tracks the profile's speed instead of braking against it.
        The chassis has arrived when it is within ``tolerance`` of the target
        and slower than ``speed``; that wait lasts at most ``timeout``.
        """
        before = self.steps
        try:
            return self._drive(target_x, limits, tolerance, speed, timeout)
        finally:
            self.drive_steps += self.steps - before
            # The picks' statistics start after the drive; the drive's are kept apart.
            self.drive_arm_energy += self.recorder.take_energy()
            self.drive_collateral += self.collateral
            self.collateral = 0

    def _drive(self, target_x: float, limits: Limits, tolerance: float, speed: float, timeout: float) -> bool:
        h = self.cell.handles
        home = np.array([0.0, 0.0, self.geometry.workspace_top])
        q_home = ik(self.geometry, home[None])[0][0]
        act = h.chassis_actuator
        lead = -self.model.actuator_biasprm[act, 2] / self.model.actuator_gainprm[act, 0]
        start = float(self.data.qpos[h.chassis_qpos])
        segment = Segment("drive", np.array([start, 0, 0]), np.array([target_x, 0, 0]), 0.0, limits)
        if segment.length > 1e-9:
            segment = dataclasses.replace(
                segment, duration=float(rest_to_rest_duration(segment.length, limits))
            )
            position, velocity = sample_segment(segment, self.control_dt)
            n = len(position)
            command = position[:, 0] + lead * velocity[:, 0]
            if (
                self._run(
                    np.repeat(q_home[None], n, 0), np.zeros((n, 3)), np.repeat(home[None], n, 0), command
                )
                is None
            ):
                return False
        self.data.ctrl[act] = target_x
        waited = 0.0
        while True:
            x, v = float(self.data.qpos[h.chassis_qpos]), float(self.data.qvel[h.chassis_dof])
            if abs(x - target_x) <= tolerance and abs(v) <= speed:
                return True
            if waited >= timeout - 1e-12:
                return False
            if self._hold(q_home, home, SETTLE_CHUNK_S) is None:
                return False
            waited += SETTLE_CHUNK_S

    def mark_picked_heads(self, heads: NDArray[np.int64]) -> None:
        """Heads already picked (at earlier stops) are gone: grey and without collisions."""
        for head in heads:
            self._grey_out(int(self.cell.handles.head_geoms[int(head)]))

    def _mark_picked(self, point: int) -> None:
        self._grey_out(self._head_geom(point))

    def _grey_out(self, geom: int) -> None:
        """A picked head stays visible, greyed, and no longer collides."""
        if geom >= 0:
            self.model.geom_rgba[geom] = PICKED_RGBA
            self.model.geom_contype[geom] = 0

    def _head_geom(self, point: int) -> int:
        if self.head_ids is None:
            return -1
        head = int(self.head_ids[point])
        return int(self.cell.handles.head_geoms[head]) if head >= 0 else -1

    # -- the run ----------------------------------------------------------------------------

    def run(self, plan: MotionPlan) -> tuple[list[PickRecord], float]:
        reference = joint_reference(plan, self.geometry, self.control_dt)
        records: list[PickRecord] = []
        pending: dict[str, object] = {}
        for k, segment in enumerate(plan.segments):
            start, stop = reference.segment_bounds[k]
            q, qdot, tcp = reference.q[start:stop], reference.qdot[start:stop], reference.tcp[start:stop]
            point = segment.target
            if segment.kind == "approach":
                self.target_geom = self._head_geom(point)
            if segment.kind == "dwell":
                # Settle on the capitulum before the suction starts; the dwell runs
                # either way, as the controller cannot know the pick will fail.
                settled = self._wait_until_within(q[0], segment.end, self.motion.settle_timeout)
                pending = {"arrive": float(self.data.time), "settled": settled}
            measured = self._run(q, qdot, tcp)
            if measured is None:
                break
            if segment.kind == "dwell":
                error = float(np.max(np.linalg.norm(measured - segment.end, axis=1)))
                pending["error"] = error
                if not pending["settled"]:
                    pending["reason"] = "did not settle within tolerance"
                elif error <= self.motion.pick_tolerance:
                    pending["reason"] = "picked"
                    self._mark_picked(point)
                else:
                    pending["reason"] = "left tolerance during dwell"
            if segment.kind == "retreat":
                records.append(
                    PickRecord(
                        point=point,
                        head=int(self.head_ids[point]) if self.head_ids is not None else -1,
                        picked=pending.get("reason") == "picked",
                        reason=str(pending.get("reason", "not reached")),
                        arrive_time_s=float(pending.get("arrive", float("nan"))),
                        done_time_s=float(self.data.time),
                        max_dwell_error_mm=1e3 * float(pending.get("error", float("nan"))),
                    )
                )
                self.target_geom = -1
        done = {r.point for r in records}
        for target in plan.order:
            if int(target) not in done:  # the run stopped early
                records.append(
                    PickRecord(
                        point=int(target),
                        head=int(self.head_ids[target]) if self.head_ids is not None else -1,
                        picked=False,
                        reason="not reached: the simulation diverged",
                        arrive_time_s=float("nan"),
                        done_time_s=float(self.data.time),
                        max_dwell_error_mm=float("nan"),
                    )
                )
        if not self.diverged:
            q_home, _ = ik(self.geometry, plan.home[None])
            self._wait_until_within(q_home[0], plan.home, self.motion.settle_timeout)
        return records, self.steps * self.dt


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
    planner: str = "",
    planning_time_s: float = 0.0,
    record_every: float | None = 1 / 50,
    executor: Executor | None = None,
) -> ExecutionResult:
    """Pick ``points[order]`` (arm frame, m) on ``cell`` with the chassis at ``chassis_x``.

    Points that fail the reach test (for the head or its approach point) are
    skipped and reported in ``unreachable``; the rest keep their order. An
    ``executor`` that has already driven to the stop carries on from its state
    (``chassis_x`` and ``record_every`` are then its own).
    """
    check_sequence(points, order)
    points = np.asarray(points, dtype=np.float64)
    if head_ids is not None:
        head_ids = np.asarray(head_ids, dtype=np.int64)
        if head_ids.shape != (len(points),) or np.any(head_ids >= cell.field.n_heads):
            raise ValueError(
                f"head_ids must give a field head index (< {cell.field.n_heads}) or -1 for each of the "
                f"{len(points)} points"
            )
    geometry = cell.scenario.robot
    motion = cell.scenario.motion
    home = np.array([0.0, 0.0, geometry.workspace_top])
    head_reason = check_reach(geometry, points)
    approach = np.array([approach_point(p, motion) for p in points]).reshape(-1, 3)
    # The approach point lies above the workspace by design: judge it on the arm alone.
    approach_reason = check_reach(motion_envelope(geometry, motion), approach)
    reason = np.where(head_reason != Reach.OK, head_reason, approach_reason)
    keep = [int(i) for i in order if reason[i] == Reach.OK]
    unreachable = [
        {
            "point": int(i),
            "head": int(head_ids[i]) if head_ids is not None else -1,
            "reason": Reach(int(reason[i])).description,
        }
        for i in order
        if reason[i] != Reach.OK
    ]
    plan = plan_motion(points, np.array(keep, dtype=np.int64), home, motion, cell.scenario.sim.control_dt)
    if executor is None:
        executor = Executor(cell, chassis_x, record_every, head_ids)
    else:
        executor.head_ids = head_ids
    records, end_time = executor.run(plan)
    drive_time = executor.drive_steps * executor.dt
    rec = executor.recorder
    samples = max(rec.samples, 1)
    planned_path = float(sum(s.length for s in plan.segments))
    return ExecutionResult(
        planner=planner,
        executed_time_s=end_time - drive_time,
        predicted_time_s=plan.duration,
        path_length_m=rec.path,
        planned_path_length_m=planned_path,
        planned_route=plan.route(),
        picks=records,
        unreachable=unreachable,
        collateral_contacts=executor.collateral,
        collateral_geoms=sorted(executor.collateral_names),
        max_tracking_error_mm=1e3 * rec.track_max,
        rms_tracking_error_mm=1e3 * float(np.sqrt(rec.track_sq / samples)),
        max_loop_violation_mm=1e3 * rec.loop_max,
        effort_rms_nm=float(np.sqrt(rec.torque_sq / (3 * samples))),
        energy_j=rec.energy,
        diverged=executor.diverged,
        planning_time_s=planning_time_s,
        drive_time_s=drive_time,
        drive_energy_j=executor.drive_energy,
        chassis_x=float(executor.data.qpos[cell.handles.chassis_qpos]),
        trace=rec.trace(),
    )
