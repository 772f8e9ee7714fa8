"""Run a picking sequence in MuJoCo, headless, and measure what the physics did.

The motion model (:mod:`sim.motion`) turns the sequence into straight TCP
segments; their joint reference drives the split-PD shoulder servos through
``mujoco.rollout`` one segment at a time, so no Python runs per physics step, and
the statistics of many rollouts are taken together (sim.batched), to the bit what
taking them one by one gives.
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

With a camera (a :class:`Lookout`, sim.replanning) the picks are closed-loop on
either crop: the arm aims at where the camera last placed each head, the
capture rule judges the head's true offset from the nozzle, and every
``redetect_every`` heads the arm holds still for a look that may hand it a new
sequence, whose moves are then planned head by head from where the arm is. The
wait for a swinging head still watches the head itself (a camera tracking its
target at frame rate would see it swing; assumed).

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
from typing import NamedTuple, Protocol

import mujoco
import numpy as np
from mujoco import rollout
from numpy.typing import NDArray

from safpick.sim.arm_model import CROP_BIT, MAX_RUN_LOOP_GAP, ShoulderJoint
from safpick.sim.batched import add_per_rollout, add_rows_per_rollout
from safpick.sim.cell import Cell
from safpick.sim.disturbance import CropWatch
from safpick.sim.field import UnreachableHead
from safpick.sim.motion import (
    JointReference,
    Limits,
    MotionConfig,
    MotionPlan,
    Segment,
    approach_point,
    joint_reference,
    motion_envelope,
    pick_moves,
    plan_motion,
    rest_to_rest_duration,
    sample_segment,
    segments_reference,
    transfer_moves,
)
from safpick.sim.results import (
    DriveResult,
    ExecutionResult,
    PickEvent,
    PickOutcome,
    PickRecord,
    Trace,
)
from safpick.sim.robot import DeltaGeometry, Reach, check_reach, home_angles, ik

PICKED_RGBA = (0.55, 0.55, 0.55, 0.35)


class Resequence(NamedTuple):
    """A new sequence for the heads left, from where the arm is: ``points[order]`` (arm frame, m)."""

    points: NDArray[np.float64]
    order: NDArray[np.int64]
    head_ids: NDArray[np.int64]


class Lookout(Protocol):
    """What the executor asks of the camera at a stop (sim.replanning keeps one): where a head was
    last seen, and, every ``redetect_every`` heads, a look and perhaps a new sequence."""

    redetect_every: int
    detection_time_s: float

    def where(self, head: int) -> NDArray[np.float64] | None:
        """The head's latest detected position (arm frame, m); None if the camera never placed it."""
        ...

    def look_again(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        here: NDArray[np.float64],
        done: set[int],
        picked: set[int],
    ) -> Resequence | None:
        """Look from where the arm stands (``here``, its TCP) with ``done`` heads finished at this stop
        (``picked`` of them taken); a new sequence for what is left, or None to keep the current one."""
        ...


SETTLE_CHUNK_S = 0.01
"""Waits are simulated in chunks of this length while the TCP (or a swinging head) is checked."""

PENDING_STEPS = 2048
"""Rollouts' statistics are taken together once this many steps (about 20 MB of states and sensors
on a stop cell) wait, or sooner (Executor._take_stats): numpy's per-call cost is paid once for many
10 ms waits, not once each. One long rollout (a drive) is taken as soon as it ends."""


class RolloutRunner:
    """``mujoco.rollout`` of one trajectory on the calling thread, without the general wrapper's
    per-call shape checks (``skip_checks``) and with its outputs allocated here: the executor calls it
    thousands of times a stop (every 10 ms of a wait), where those checks cost about a tenth of a
    5-step rollout."""

    def __init__(self) -> None:
        self._rollout = rollout.Rollout(nthread=0)

    def __call__(
        self, model: mujoco.MjModel, data: mujoco.MjData, state: NDArray, control: NDArray
    ) -> tuple[NDArray, NDArray]:
        """States (T, nstate) after each step and sensors (T, nsensordata) at its start, for
        ``control`` (T, nu) from ``state`` (FULLPHYSICS); ``data`` is the scratch it steps in."""
        n = len(control)
        states = np.empty((1, n, len(state)))
        sensors = np.empty((1, n, model.nsensordata))
        self._rollout.rollout(
            [model],
            [data],
            state[None],
            np.ascontiguousarray(control)[None],
            skip_checks=True,
            nstep=n,
            state=states,
            sensordata=sensors,
        )
        return states[0], sensors[0]


class _PendingRollout(NamedTuple):
    """One rollout's output, kept until its statistics are taken (:meth:`Executor._take_stats`)."""

    t0: float
    states: NDArray
    sensors: NDArray
    ref_tcp: NDArray
    control: NDArray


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
        times: NDArray,
        bounds: NDArray,
        dt: float,
        states: NDArray,
        sensors: NDArray,
        ref_tcp: NDArray,
    ) -> None:
        """Consecutive rollouts, joined (``bounds``: each one's first step, then the number of steps;
        sim.batched): step k starts at ``times[k]``, its sensors read the state then, and states[k] is
        after it."""
        h = self.cell.handles
        tcp = sensors[:, h.tcp_sensor]
        path_points = tcp if self.last_tcp is None else np.vstack([self.last_tcp, tcp])
        # Each step's stretch of path ends at its TCP; the very first step of all has none.
        stretch = np.linalg.norm(np.diff(path_points, axis=0), axis=1)
        stretch_bounds = bounds if self.last_tcp is not None else np.maximum(bounds - 1, 0)
        stats.path = add_per_rollout(stats.path, stretch, stretch_bounds)
        self.last_tcp = tcp[-1]
        error = np.linalg.norm(tcp - ref_tcp, axis=1)
        stats.track_sq = add_per_rollout(stats.track_sq, error**2, bounds)
        stats.track_max = max(stats.track_max, float(error.max()))
        stats.samples += len(error)
        gaps = np.linalg.norm(sensors[:, h.loop_gap_sensor], axis=-1).max(axis=1)
        stats.loop_max = max(stats.loop_max, float(gaps.max()))
        rate = sensors[:, h.shoulder_vel_sensor]
        torque, saturated, limit = self._torques(sensors, rate)
        stats.torque_sq = add_per_rollout(stats.torque_sq, torque**2, bounds)
        stats.torque_sq_per_shoulder = add_rows_per_rollout(stats.torque_sq_per_shoulder, torque**2, bounds)
        stats.torque_peak = max(stats.torque_peak, float(np.abs(torque).max()))
        stats.saturated_steps += int(np.sum(saturated))
        stats.energy = add_per_rollout(stats.energy, np.abs(torque * rate), bounds, dt)
        if self.keep_every is None:
            return
        # Every keep_every-th step of each rollout, counted from its first (as the trace always had it).
        in_rollout = np.arange(len(states)) - np.repeat(bounds[:-1], np.diff(bounds))
        keep = np.flatnonzero(in_rollout % self.keep_every == 0)
        qpos_slice = slice(1, 1 + self.cell.model.nq)  # FULLPHYSICS state: time, qpos, qvel, ...
        kept = {
            "time": times[keep],
            "qpos_time": states[keep, 0],
            "qpos": states[keep, qpos_slice],
            "tcp": tcp[keep],
            "reference_tcp": ref_tcp[keep],
            "tracking_error": error[keep],
            "loop_gap": gaps[keep],
            "shoulder_torque": torque[keep],
            "torque_limit": limit[keep],
        }
        kept.update(self._contacts(kept["time"], sensors[keep]))
        for name, values in kept.items():
            self.columns[name].append(values)

    def _contacts(self, times: NDArray, sensors: NDArray) -> dict[str, NDArray]:
        """The kept samples' arm-crop contacts, one row per touched part (sparse)."""
        h = self.cell.handles
        if len(h.touch_geoms) == 0:
            return {
                "contact_time": np.zeros(0),
                "contact_geom": np.zeros(0, np.int64),
                "contact_point": np.zeros((0, 3)),
                "contact_force": np.zeros((0, 3)),
            }
        sample, part = np.nonzero(sensors[:, h.touch_sensor] > 0)
        return {
            "contact_time": times[sample],
            "contact_geom": h.touch_geoms[part],
            "contact_point": sensors[sample[:, None], h.touch_point_sensor[part]],
            # MuJoCo reports the force the part exerts on the arm; the replay shows the arm's push.
            "contact_force": -sensors[sample[:, None], h.touch_force_sensor[part]],
        }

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
        capture_seed: int | tuple[int, ...] = 0,
    ) -> None:
        """``start_state`` (from :meth:`robot_state` of the previous stop's executor) carries the robot
        over from another cell of the same robot, as it stood; else it starts at home at ``chassis_x``.
        ``picked_heads`` (field indices, picked at earlier stops) are taken before anything runs.
        ``capture_seed`` seeds the compliant crop's capture draws (sim.picking)."""
        self.cell = cell
        self.model = copy.copy(cell.model)
        self.data = cell.make_data(chassis_x)
        h = cell.handles
        if start_state is not None:
            # The robot's joints come first in every cell (sim.cell), so its state is a prefix of
            # each vector; the crop that follows starts at rest.
            sizes = {"qpos": h.robot_nq, "qvel": h.robot_nv, "qacc_warmstart": h.robot_nv}
            for name, value in start_state.items():
                getattr(self.data, name)[: sizes.get(name, len(value))] = value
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
        self.roll = RolloutRunner()
        self.diverged: str | None = None
        self.steps = 0
        """Physics steps run; times are counted in steps so they do not drift with float sums."""
        self.touch_geoms = h.touch_geoms
        self.touch_prev = np.zeros(len(h.touch_geoms), dtype=bool)
        self._target_geom = -1
        self._pending: list[_PendingRollout] = []
        self._pending_steps = 0
        self.stats = _PhaseStats()
        self.picking = cell.scenario.picking
        self.compliant = cell.scenario.crop.compliant
        self.capture_seed = (capture_seed,) if isinstance(capture_seed, int) else tuple(capture_seed)
        self.watch = CropWatch(cell, self.picking.capture_radius)
        self.slot = {int(head): k for k, head in enumerate(h.moving_heads)}
        """Sensor slot of each moving head (field index -> position in CellHandles.moving_heads)."""
        self.last_sensors: NDArray | None = None
        self.events: list[PickEvent] = []
        self.lookout: Lookout | None = None
        for head in picked_heads:
            self._mark_picked(int(head))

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
        position, velocity = self.joint.controls(q, qdot)
        if self.n_sub > 1:
            position, velocity = np.repeat(position, self.n_sub, 0), np.repeat(velocity, self.n_sub, 0)
            # Sample k is the reference at the start of its control step, when that step's
            # sensors read the state: compare them directly.
            ref_tcp = np.repeat(ref_tcp, self.n_sub, axis=0)
            chassis = None if chassis is None else np.repeat(chassis, self.n_sub)
        control = np.empty((len(position), self.model.nu))
        control[:] = self.data.ctrl
        control[:, h.position_actuators] = position
        control[:, h.velocity_actuators] = velocity
        if chassis is not None:
            control[:, h.chassis_actuator] = chassis
        mujoco.mj_getState(self.model, self.data, self.state, self.state_spec)
        t0 = float(self.data.time)
        states, sensors = self.roll(self.model, self.data, self.state, control)
        counts = self.data.warning.number  # one array read, not a Python loop over the warnings
        warned = [mujoco.mjtWarning(i).name for i in np.flatnonzero(counts)] if counts.any() else []
        if not np.all(np.isfinite(states)) or warned:
            self.diverged = self._divergence(states, t0, warned)
            return None
        gaps = np.linalg.norm(sensors[:, h.loop_gap_sensor], axis=-1).max(axis=1)
        if gaps.max() > MAX_RUN_LOOP_GAP:  # the loops opened: what follows is not a delta's motion
            bad = int(np.argmax(gaps > MAX_RUN_LOOP_GAP))
            self.stats.loop_max = max(self.stats.loop_max, float(gaps[: bad + 1].max()))  # on record
            self.diverged = (
                f"loop-closure gap {1e3 * gaps[bad]:.2f} mm exceeds the physics' validity limit "
                f"{1e3 * MAX_RUN_LOOP_GAP:g} mm at t = {t0 + bad * self.dt:.3f} s"
            )
            return None
        mujoco.mj_setState(self.model, self.data, states[-1], self.state_spec)
        self.steps += len(control)
        self.data.ctrl[:] = control[-1]
        self._pending.append(_PendingRollout(t0, states, sensors, ref_tcp, control))
        self._pending_steps += len(control)
        if self._pending_steps >= PENDING_STEPS:
            self._take_stats()
        self.last_sensors = sensors
        return sensors[:, h.tcp_sensor]

    def _take_stats(self) -> None:
        """The statistics of the rollouts run since the last call, taken together: every sum, peak
        and onset count is to the bit the same as taking them rollout by rollout (sim.batched), so
        the executor calls this before anything they depend on changes (the phase, the head being
        picked, a head picked) and before reading them."""
        if not self._pending:
            return
        pending, self._pending, self._pending_steps = self._pending, [], 0
        bounds = np.cumsum([0] + [len(r.states) for r in pending])
        times = np.concatenate([r.t0 + self.dt * np.arange(len(r.states)) for r in pending])
        states = np.concatenate([r.states for r in pending])
        sensors = np.concatenate([r.sensors for r in pending])
        ref_tcp = np.concatenate([r.ref_tcp for r in pending])
        control = np.concatenate([r.control for r in pending])
        self._chassis_work(states, control, bounds)
        self.recorder.add(self.stats, times, bounds, self.dt, states, sensors, ref_tcp)
        onsets = self._count_touches(sensors)
        self.watch.add(states, sensors, onsets, self.dt, bounds)

    @property
    def target_geom(self) -> int:
        """The capitulum being picked (-1: none): touching it is not collateral."""
        return self._target_geom

    @target_geom.setter
    def target_geom(self, geom: int) -> None:
        if geom != self._target_geom:
            self._take_stats()  # the rollouts so far count contacts against the head they ran for
        self._target_geom = geom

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

    def _chassis_work(self, states: NDArray, control: NDArray, bounds: NDArray) -> None:
        """Drive work, sum of |F v| dt, with F the position servo's force recomputed from the state."""
        h = self.cell.handles
        x = states[:, 1 + h.chassis_qpos]
        v = states[:, 1 + self.model.nq + h.chassis_dof]
        act = h.chassis_actuator
        kp, kv = self.model.actuator_gainprm[act, 0], -self.model.actuator_biasprm[act, 2]
        low, high = self.model.actuator_forcerange[act]
        force = np.clip(kp * (control[:, act] - x) - kv * v, low, high)
        self.stats.chassis_energy = add_per_rollout(
            self.stats.chassis_energy, np.abs(force * v), bounds, self.dt
        )

    def _count_touches(self, sensors: NDArray) -> NDArray:
        """Contact onsets per step and touch geom (T, K), the head being picked excluded."""
        if len(self.touch_geoms) == 0:
            return np.zeros((len(sensors), 0), dtype=bool)
        touching = sensors[:, self.cell.handles.touch_sensor] > 0
        before = np.vstack([self.touch_prev[None], touching[:-1]])
        onsets = touching & ~before
        onsets[:, self.touch_geoms == self.target_geom] = False
        if onsets.any():
            self.stats.collateral += int(onsets.sum())
            for g in self.touch_geoms[onsets.any(axis=0)]:
                self.stats.collateral_geoms.add(self.model.geom(int(g)).name)
        self.touch_prev = touching[-1]
        return onsets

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
        self._take_stats()
        finished, self.stats = self.stats, _PhaseStats()
        return finished

    @property
    def chassis_x(self) -> float:
        return float(self.data.qpos[self.cell.handles.chassis_qpos])

    def robot_state(self) -> dict[str, NDArray]:
        """The robot's positions, velocities, controls and warm start (not the crop's): what the next
        stop's executor starts from."""
        h = self.cell.handles
        return {
            "qpos": self.data.qpos[: h.robot_nq].copy(),
            "qvel": self.data.qvel[: h.robot_nv].copy(),
            "act": self.data.act.copy(),
            "ctrl": self.data.ctrl.copy(),
            "qacc_warmstart": self.data.qacc_warmstart[: h.robot_nv].copy(),
        }

    def trace(self) -> Trace | None:
        """Everything recorded so far (None when the executor keeps no trace)."""
        self._take_stats()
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
        """A picked head stays visible, greyed; on the rigid crop it no longer collides (the first
        stage's rule), on the compliant crop it stays on its plant, an obstacle like any other."""
        if geom >= 0:
            self.model.geom_rgba[geom] = PICKED_RGBA
            if not self.compliant:
                self.model.geom_contype[geom] = 0

    def _mark_picked(self, head: int) -> None:
        self._grey_out(int(self.cell.handles.head_geoms[head]))
        if head in self.slot:
            self._take_stats()  # its displacement counted up to now (defensive: _attempt took them)
            self.watch.picked(self.slot[head])

    # -- the picks --------------------------------------------------------------------------

    def execute(
        self,
        points: NDArray[np.float64],
        order: NDArray[np.int64],
        head_ids: NDArray[np.int64] | None = None,
        lookout: Lookout | None = None,
    ) -> ExecutionResult:
        """Pick ``points[order]`` (arm frame, m) from where the robot stands; see :func:`execute_sequence`.

        With a ``lookout`` (the camera) the picks are closed-loop on either crop: the arm aims at where
        the camera last placed each head, the capture rule judges the head's true offset, and every
        ``lookout.redetect_every`` heads the arm holds still for a look that may resequence the rest."""
        check_sequence(points, order)
        self.lookout = lookout
        points = np.asarray(points, dtype=np.float64)
        head_ids = self._check_head_ids(head_ids, len(points))
        keep, unreachable = _reach_filter(self.geometry, self.motion, points, order, head_ids)
        self.unreachable = list(unreachable)
        plan = plan_motion(
            points, keep, self.geometry.home_tcp, self.motion, self.control_dt, self.cell.scenario.arm_timing
        )
        start_steps = self.steps
        self._take_stats()
        self.watch = CropWatch(self.cell, self.picking.capture_radius, self.watch.unpicked)
        closed_loop = self.compliant or lookout is not None
        records = self._play_closed_loop(plan, head_ids) if closed_loop else self._play(plan, head_ids)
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
            unreachable=tuple(self.unreachable),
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
            disturbance=self.watch.result(),
            events=tuple(self.events),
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

    # -- closed-loop picking (compliant crop) -----------------------------------------------------

    def _play_closed_loop(self, plan: MotionPlan, head_ids: NDArray[np.int64]) -> list[PickRecord]:
        """Pick head after head as the plan orders them, aiming where each head is, retrying a failed
        capture; a move is replanned from where the arm is whenever the plan's no longer starts there."""
        self._ref = joint_reference(plan, self.geometry, self.control_dt)
        self._here = plan.home
        records: list[PickRecord] = []
        pending = _per_target(plan.segments)
        while pending and not self.diverged:
            target, indices = pending.pop(0)
            if target < 0:  # the way home
                self._follow(plan, indices, plan.home, "home", -1)
                continue
            records.append(self._pick_head(plan, indices, target, int(head_ids[target])))
            due = self.lookout is not None and len(records) % self.lookout.redetect_every == 0
            if due and not self.diverged:
                new = self._look_again(plan.home, records)
                if new is not None:
                    plan, head_ids = new
                    # Each head's moves are planned on line, from wherever the arm is when it gets there.
                    pending = [(int(t), []) for t in plan.order] + [(-1, [])]
        for target, _ in pending:  # the run stopped early
            if target >= 0:
                records.append(_not_reached(target, int(head_ids[target]), float(self.data.time)))
        if not self.diverged:
            self._wait_until_within(home_angles(self.geometry), plan.home, self.motion.settle_timeout)
        return records

    def _look_again(self, home: NDArray, records: list[PickRecord]) -> tuple[MotionPlan, NDArray] | None:
        """Hold still for the camera and look; a new sequence if the look gave one, as a plan without
        segments (the moves are planned head by head as the arm goes)."""
        assert self.lookout is not None
        wait = self.lookout.detection_time_s
        if wait > 0 and self._hold(ik_hold(self.geometry, self._here), self._here, wait) is None:
            return None
        done, picked = {r.head for r in records}, {r.head for r in records if r.picked}
        new = self.lookout.look_again(self.model, self.data, self._here, done, picked)
        if new is None:
            return None
        points = np.asarray(new.points, dtype=np.float64).reshape(-1, 3)
        keep, unreachable = _reach_filter(self.geometry, self.motion, points, new.order, new.head_ids)
        self.unreachable += unreachable
        plan = MotionPlan(segments=[], home=home, order=keep, heads=points, control_dt=self.control_dt)
        return plan, np.asarray(new.head_ids, dtype=np.int64)

    def _follow(self, plan: MotionPlan, indices: list[int], end: NDArray, kind: str, target: int) -> None:
        """Move to ``end``: the plan's segments ``indices`` where they start where the arm is and end
        at ``end``, else a transfer planned now from where the arm is."""
        segments = [plan.segments[i] for i in indices]
        on_plan = (
            bool(segments)
            and np.allclose(segments[0].start, self._here, atol=1e-12)
            and np.allclose(segments[-1].end, end, atol=1e-12)
        )
        if np.allclose(self._here, end, atol=1e-12) and not on_plan:
            return  # already there (a retry starts where its retreat ended)
        if on_plan:
            for i in indices:
                start, stop = self._ref.segment_bounds[i]
                self._run(*_window(self._ref, start, stop))
        else:
            self._play_moves(transfer_moves(self._here, end, self.motion, target, self._arm, kind))
        self._here = np.asarray(end, dtype=np.float64)

    @property
    def _arm(self):
        return self.cell.scenario.arm_timing if self.motion.timing == "drive" else None

    def _play_moves(self, segments: list[Segment]) -> NDArray | None:
        """Run segments planned on line; returns the TCP of the last one's steps."""
        reference = segments_reference(segments, self.geometry, self.control_dt)
        measured = None
        for start, stop in reference.segment_bounds:
            measured = self._run(*_window(reference, start, stop))
        return measured

    def _head_now(self, head: int, planned: NDArray) -> NDArray:
        """Where the robot believes head ``head`` is now (arm frame): where the camera last placed it,
        with a lookout; else where it is (its planned point if it cannot move)."""
        if self.lookout is not None:
            seen = self.lookout.where(head)
            return planned if seen is None else seen
        if head not in self.slot:
            return planned
        return self._true_head(head)

    def _true_head(self, head: int) -> NDArray:
        """Where head ``head``'s centre really is now (arm frame)."""
        mujoco.mj_kinematics(self.model, self.data)
        h = self.cell.handles
        centre = self.data.geom_xpos[h.head_geoms[head]] if head not in self.slot else None
        if centre is None:
            centre = self.data.xpos[h.head_bodies[self.slot[head]]]
        return centre - self.data.xpos[h.arm_base_body]

    def _aim_at(self, head: int, planned: NDArray) -> NDArray:
        """Where to aim at the head now: the plan's point itself while the head is within
        ``picking.reaim_distance`` of it (so the plan's moves still serve), else where it is."""
        now = self._head_now(head, planned)
        return planned if np.linalg.norm(now - planned) <= self.picking.reaim_distance else now

    def _head_speeds(self, head: int) -> NDArray:
        """The head's speed at each step of the last rollout (m/s); zeros for a head that cannot move."""
        if head not in self.slot or self.last_sensors is None or len(self.last_sensors) < 2:
            return np.zeros(1)
        columns = self.cell.handles.head_pos_sensor[self.slot[head]]
        return np.linalg.norm(np.diff(self.last_sensors[:, columns], axis=0), axis=1) / self.dt

    def _wait_for_head(self, head: int, q: NDArray, tcp: NDArray) -> float:
        """Hold the arm until the head has stayed slower than ``picking.settle_speed`` for
        ``picking.settle_window`` (a swinging head is slow at its turning points too), at most
        ``picking.settle_timeout``; returns the time waited."""
        window = max(1, round(self.picking.settle_window / self.dt))
        recent = self._head_speeds(head)[-window:]
        waited = 0.0
        while recent.max() > self.picking.settle_speed and waited < self.picking.settle_timeout - 1e-12:
            if self._hold(q, tcp, SETTLE_CHUNK_S) is None:
                break
            waited += SETTLE_CHUNK_S
            recent = np.concatenate([recent, self._head_speeds(head)])[-window:]
        if waited:
            settled = "" if recent.max() <= self.picking.settle_speed else " (still swinging: timed out)"
            self._event(head, "settle", f"waited {waited:.2f} s for the head to stop swinging{settled}")
        return waited

    def _event(self, head: int, kind: str, detail: str) -> None:
        self.events.append(PickEvent(time_s=float(self.data.time), head=head, kind=kind, detail=detail))

    def _reachable(self, point: NDArray) -> bool:
        reason = check_reach(self.geometry, point[None])[0]
        above = approach_point(point, self.motion)[None]
        envelope = motion_envelope(self.geometry, self.motion)
        return reason == Reach.OK and check_reach(envelope, above)[0] == Reach.OK

    def _set_collides(self, geom: int, collides: bool) -> None:
        """The head being picked goes into the nozzle's open mouth, which MuJoCo's convex nozzle hull
        cannot hold: its own collisions pause from its approach to the end of its retreat."""
        if geom >= 0:
            self.model.geom_contype[geom] = CROP_BIT if collides else 0

    def _pick_head(self, plan: MotionPlan, indices: list[int], target: int, head: int) -> PickRecord:
        """One head: transfer, settle, re-aim, approach, dwell (capture), retreat; again on a failed
        capture, up to ``picking.max_retries`` times."""
        planned = plan.heads[target]
        moves = [i for i in indices if plan.segments[i].kind not in ("approach", "dwell", "retreat")]
        picks = [i for i in indices if plan.segments[i].kind in ("approach", "dwell", "retreat")]
        aim = planned if self.picking.aim == "planned" else self._aim_at(head, planned)
        if aim is not planned:
            self._event(head, "reaim", f"aimed {1e3 * np.linalg.norm(aim - planned):.1f} mm from the plan")
        geom = int(self.cell.handles.head_geoms[head]) if head >= 0 else -1
        attempts, waited, outcome = 0, 0.0, PickOutcome.CAPTURE_FAILED
        arrive, error, offset, aim_error = np.nan, np.nan, np.nan, np.nan
        while not self.diverged:
            try:
                aim, wait = self._close_in(plan, moves if attempts == 0 else [], planned, aim, head, attempts)
                waited += wait
                if aim is None:
                    outcome = PickOutcome.OUT_OF_REACH
                    self._event(head, "missed", str(outcome))
                    break
                attempts += 1
                aim_error = float(np.linalg.norm(aim - self._true_head(head))) if head >= 0 else np.nan
                planned_pick = picks if aim is planned else []
                arrive, error, offset = self._attempt(plan, planned_pick, aim, target, head, geom)
            except ValueError as exc:  # no move the arm can make reaches where the head went
                outcome = PickOutcome.OUT_OF_REACH
                self._event(head, "missed", f"{outcome}: {exc}")
                break
            if self.diverged:
                outcome = PickOutcome.NOT_REACHED
                break
            if self.picking.captured(offset, self._capture_rng(head, target, attempts)):
                outcome = PickOutcome.PICKED
                self._event(head, "captured", f"offset {1e3 * offset:.1f} mm, attempt {attempts}")
                if head >= 0:
                    self._mark_picked(head)
                break
            if attempts > self.picking.max_retries:
                self._event(head, "missed", f"{outcome}: offset {1e3 * offset:.1f} mm")
                break
            self._event(head, "retry", f"capture failed at {1e3 * offset:.1f} mm offset")
            # A retry aims anew: where the head is (where the camera last placed it, with a camera).
            aim = self._aim_at(head, planned)
        return PickRecord(
            point=target,
            head=head,
            outcome=outcome,
            arrive_time_s=arrive,
            done_time_s=float(self.data.time),
            max_dwell_error_mm=1e3 * error,
            attempts=attempts,
            capture_offset_mm=1e3 * offset,
            settle_wait_s=waited,
            aim_error_mm=1e3 * aim_error,
        )

    def _close_in(
        self, plan: MotionPlan, moves: list[int], planned: NDArray, aim: NDArray, head: int, attempts: int
    ) -> tuple[NDArray | None, float]:
        """Go above ``aim`` (the plan's ``moves`` where they still serve), wait while the head swings,
        and re-aim where it has moved; returns the aim point (None: out of reach) and the wait."""
        if not self._reachable(aim):
            return None, 0.0
        above = approach_point(aim, self.motion)
        self._follow(plan, moves, above, "transfer", plan.segments[moves[0]].target if moves else -1)
        waited = self._wait_for_head(head, ik_hold(self.geometry, above), above)
        now = self._aim_at(head, planned)
        if (self.picking.aim == "current" or attempts > 0) and not np.allclose(
            now, aim, atol=self.picking.reaim_distance
        ):
            self._event(head, "reaim", f"head moved {1e3 * np.linalg.norm(now - aim):.1f} mm: new aim")
            if not self._reachable(now):
                return None, waited
            self._follow(plan, [], approach_point(now, self.motion), "reaim", -1)
            return now, waited
        return aim, waited

    def _capture_rng(self, head: int, point: int, attempt: int) -> np.random.Generator:
        """The draw of one attempt at one head: seeded by the head and the attempt, so every planner's
        visit to the same head at the same offset meets the same luck (paired comparisons)."""
        who = (0, head) if head >= 0 else (1, point)
        return np.random.default_rng([*self.capture_seed, *who, attempt])

    def _attempt(
        self, plan: MotionPlan, planned: list[int], aim: NDArray, target: int, head: int, geom: int
    ) -> tuple[float, float, float]:
        """Approach, dwell and retreat at ``aim`` (the plan's segments where it aims at the plan's
        point); returns when the dwell began, the TCP's largest error in it and the head's largest
        offset from the nozzle in it."""
        if planned:
            segments = [plan.segments[i] for i in planned]
            reference, bounds = self._ref, [self._ref.segment_bounds[i] for i in planned]
        else:
            segments = pick_moves(aim, self.motion, target, self._arm)
            reference = segments_reference(segments, self.geometry, self.control_dt)
            bounds = reference.segment_bounds
        self._set_collides(geom, False)
        self.target_geom = geom
        arrive, error, offset = np.nan, np.nan, np.nan
        try:
            for segment, (start, stop) in zip(segments, bounds, strict=True):
                q, qdot, tcp = _window(reference, start, stop)
                if segment.kind == "dwell":
                    self._wait_until_within(q[0], segment.end, self.motion.settle_timeout)
                    arrive = float(self.data.time)
                measured = self._run(q, qdot, tcp)
                if measured is None:
                    break
                if segment.kind == "dwell":
                    error = float(np.max(np.linalg.norm(measured - segment.end, axis=1)))
                    offset = self._dwell_offset(head, measured, segment.end)
        finally:  # the head collides again whatever happened
            self._set_collides(geom, True)
            self.target_geom = -1
        self._here = approach_point(aim, self.motion)
        return arrive, error, offset

    def _dwell_offset(self, head: int, measured_tcp: NDArray, point: NDArray) -> float:
        """The head's distance from the nozzle mouth that it keeps for ``picking.capture_time`` in the
        dwell (m)."""
        if head not in self.slot:  # a head that cannot move stays where it is
            centre = point if head < 0 or self.lookout is None else self._true_head(head)
            offsets = np.linalg.norm(measured_tcp - centre, axis=1)
        else:
            h = self.cell.handles
            heads = self.last_sensors[:, h.head_pos_sensor[self.slot[head]]]
            offsets = np.linalg.norm(heads - self.last_sensors[:, h.tcp_world_sensor], axis=1)
        return self.picking.held_offset(offsets, self.dt)

    def _dwell_outcome(self, settled: bool, error: float) -> PickOutcome:
        if not settled:
            return PickOutcome.NOT_SETTLED
        if error <= self.motion.pick_tolerance:
            return PickOutcome.PICKED
        return PickOutcome.LEFT_TOLERANCE


def _window(reference: JointReference, start: int, stop: int) -> tuple[NDArray, NDArray, NDArray]:
    """Samples [start, stop) of a reference: shoulder angles, rates and the TCP they trace."""
    return reference.q[start:stop], reference.qdot[start:stop], reference.tcp[start:stop]


def _per_target(segments: list[Segment]) -> list[tuple[int, list[int]]]:
    """The plan's segment indices grouped by the head they serve (-1: the way home), in order."""
    groups: list[tuple[int, list[int]]] = []
    for i, segment in enumerate(segments):
        if not groups or groups[-1][0] != segment.target:
            groups.append((segment.target, []))
        groups[-1][1].append(i)
    return groups


def _not_reached(point: int, head: int, now: float) -> PickRecord:
    return PickRecord(
        point=point,
        head=head,
        outcome=PickOutcome.NOT_REACHED,
        arrive_time_s=np.nan,
        done_time_s=now,
        max_dwell_error_mm=np.nan,
        attempts=0,
    )


def ik_hold(geometry: DeltaGeometry, tcp: NDArray) -> NDArray:
    """Shoulder angles that hold the TCP at ``tcp``."""
    angles, ok = ik(geometry, np.asarray(tcp, dtype=np.float64)[None])
    if not ok[0]:
        raise ValueError(f"cannot hold the arm at {np.round(tcp, 4).tolist()}: out of reach")
    return angles[0]


def reach_reasons(geometry: DeltaGeometry, motion: MotionConfig, points: NDArray[np.float64]) -> NDArray:
    """The reach test of each point (a Reach code): the head, then its approach point."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if len(points) == 0:
        return np.zeros(0, dtype=np.int64)
    head_reason = check_reach(geometry, points)
    approach = np.array([approach_point(p, motion) for p in points]).reshape(-1, 3)
    # The approach point lies above the workspace by design: judge it on the arm alone.
    approach_reason = check_reach(motion_envelope(geometry, motion), approach)
    return np.where(head_reason != Reach.OK, head_reason, approach_reason)


def _reach_filter(
    geometry: DeltaGeometry,
    motion: MotionConfig,
    points: NDArray[np.float64],
    order: NDArray[np.int64],
    head_ids: NDArray[np.int64],
) -> tuple[NDArray[np.int64], list[UnreachableHead]]:
    """The order without the points that fail the reach test (for the head or its approach point)."""
    reason = reach_reasons(geometry, motion, points)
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
