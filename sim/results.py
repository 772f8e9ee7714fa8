"""What the physics measured, typed: a pick, a drive, a stop's execution, a trial, a sweep's run record.

These are the only shapes results take across module lines: the executor
returns :class:`DriveResult` and :class:`ExecutionResult`; the trial
summarises each stop in a :class:`StopOutcome` (one row of results.csv) and
each head in a :class:`HeadAccount`, keyed by :class:`HeadKey`; the sweep
stores a :class:`RunRecord` per run (``to_json`` / ``from_json``), which the
report, the replay and the CLI read. A new measurement is a new field here,
not a new dict key in five readers.

A run record keeps what the physics did apart from what the computer's clock
measured (planning and wall time), so its physics part is the same for the
same seed on any machine, worker count or resume.
"""

from __future__ import annotations

import dataclasses
import enum
import functools
import json
import typing
from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
from numpy.typing import NDArray

from safpick.planner.learned.weights import WeightsIdentity
from safpick.sim.field import Field, Stop, UnreachableHead
from safpick.sim.picking import PickingConfig

if TYPE_CHECKING:  # a replay's cell; reading run records needs no MuJoCo
    from safpick.sim.cell import Cell


class PickOutcome(enum.StrEnum):
    """How one attempted pick ended; the value is the text reports show."""

    PICKED = "picked"
    NOT_SETTLED = "did not settle within tolerance"
    LEFT_TOLERANCE = "left tolerance during dwell"
    NOT_REACHED = "not reached: the simulation diverged"
    CAPTURE_FAILED = "capture failed after retries"
    """The compliant crop's capture rule (sim.picking) refused every attempt."""
    OUT_OF_REACH = "moved out of reach"
    """Contact pushed the head where the arm cannot pick it."""


class HeadStatus(enum.StrEnum):
    """How a trial left a head of the worked rows."""

    PICKED = "picked"
    MISSED = "missed"
    """Attempted in the physics and not picked (the last attempt's outcome says why)."""
    UNREACHABLE = "unreachable"
    """Never attempted: no stop could reach it, or its stop could not be worked."""


@dataclass(frozen=True)
class PickRecord:
    """One head of the sequence and what happened to it."""

    point: int
    """Index into the sequenced points."""
    head: int
    """Field head index (-1 if the caller gave bare points)."""
    outcome: PickOutcome
    arrive_time_s: float
    """When the approach ended and the TCP was within tolerance (or the wait gave up); like
    ``done_time_s``, on the executor's clock (in a trial it starts with the drive to the stop)."""
    done_time_s: float
    """When the retreat ended."""
    max_dwell_error_mm: float
    attempts: int = 1
    """Approaches made at this head: 1, plus each retry after a failed capture."""
    capture_offset_mm: float = float("nan")
    """The last attempt's largest head-to-nozzle offset during the dwell (compliant crop; NaN else)."""
    settle_wait_s: float = 0.0
    """Time spent waiting for the swinging head to slow down before approaching it (s)."""
    aim_error_mm: float = float("nan")
    """How far the last attempt's aim point was from the head's true centre when the arm set off on
    its approach (mm): the perception's error plus any motion since the head was seen. NaN where the
    arm never aimed (out of reach, never reached) or the point is no field head."""

    @property
    def retries(self) -> int:
        return max(self.attempts - 1, 0)

    @property
    def picked(self) -> bool:
        return self.outcome is PickOutcome.PICKED


@dataclass(frozen=True, eq=False)
class Trace:
    """Sampled time series of an executor's run, for replays (arm frame, SI units)."""

    time: NDArray[np.float64]
    """Sample times (s, executor clock) of the sensor columns."""
    qpos_time: NDArray[np.float64]
    """Times of the ``qpos`` rows (after each kept step)."""
    qpos: NDArray[np.float64]
    tcp: NDArray[np.float64]
    reference_tcp: NDArray[np.float64]
    tracking_error: NDArray[np.float64]
    loop_gap: NDArray[np.float64]
    shoulder_torque: NDArray[np.float64]
    """(T, 3) each shoulder's actuator torque (N m)."""
    torque_limit: NDArray[np.float64]
    """(T, 3) the torque each shoulder's drive could give at its speed at each sample (N m): a
    gearmotor's envelope; for ideal servos the sum of their two clamps."""
    contact_time: NDArray[np.float64] = dataclasses.field(default_factory=lambda: np.zeros(0))
    """(C,) sample time of each arm-crop contact kept (one row per touched part and kept sample)."""
    contact_geom: NDArray[np.int64] = dataclasses.field(default_factory=lambda: np.zeros(0, np.int64))
    """(C,) the crop geom touched (a MuJoCo geom id of the cell)."""
    contact_point: NDArray[np.float64] = dataclasses.field(default_factory=lambda: np.zeros((0, 3)))
    """(C, 3) where the arm pushed it (world frame, m)."""
    contact_force: NDArray[np.float64] = dataclasses.field(default_factory=lambda: np.zeros((0, 3)))
    """(C, 3) the arm's push on the part (N, world frame)."""


@dataclass(frozen=True)
class DriveResult:
    """The chassis driving to a stop with the arm held at home, as the physics measured it."""

    arrived: bool
    """Settled within the arrival tolerance and speed before the timeout."""
    time_s: float
    """From the drive's start to settled (or to giving up)."""
    chassis_x: float
    """Where the chassis stands at the end (m, measured)."""
    energy_j: float
    """Chassis drive work, sum of |F v| dt (J)."""
    arm_energy_j: float
    """Shoulder work holding home during the drive (J)."""
    collateral_contacts: int
    diverged: str | None = None
    peak_shoulder_torque_n_m: float = 0.0
    """Largest |shoulder torque| while the arm held home (N m)."""
    saturated_time_s: float = 0.0
    """How long some shoulder sat at its drive's limit during the drive (s)."""

    @property
    def problem(self) -> str:
        """Why the stop cannot be worked after this drive ('' when it can)."""
        if self.diverged:
            return f"the simulation diverged during the drive: {self.diverged}"
        if not self.arrived:
            return "the chassis did not settle at the stop"
        return ""


PLANT_PARTS = ("stem", "branch", "head")


@dataclass(frozen=True)
class PickEvent:
    """One decision of the closed-loop executor, for the replay and ``run --json``."""

    time_s: float
    head: int
    kind: str
    """'reaim' (the head moved: new aim point), 'settle' (waited for it to stop swinging), 'retry'
    (capture failed, trying again), 'missed' (given up), 'captured'."""
    detail: str


@dataclass(frozen=True, eq=False)
class Look:
    """One look of the stereo camera (sim.perception): every head it could have seen, and what it saw.

    Arrays have one row per candidate head: the worked row's unpicked heads in the cell whose
    centre lies in both eyes' field of view. Positions are in the arm frame (m)."""

    index: int
    """0: the stop's first look, before planning; 1, 2, ...: the looks after picks."""
    time_s: float
    """On the executor's clock."""
    heads: NDArray[np.int64]
    visible_fraction: NDArray[np.float64]
    """(N, 2): the share of each head's facing surface in sight of the left and the right eye."""
    seen: NDArray[np.bool_]
    """Both eyes see enough of the head (``perception.min_visible_fraction``): it is visible."""
    detected: NDArray[np.bool_]
    true_positions: NDArray[np.float64]
    measured: NDArray[np.float64]
    """(N, 3): where the rig put each detected head (calibration offset included); NaN if not detected."""
    rgb: NDArray[np.uint8] | None = None
    """The left eye's image (H, W, 3), when images were asked for."""
    depth: NDArray[np.float32] | None = None
    """The left eye's depth image (H, W), metres along the optical axis."""

    @property
    def errors_m(self) -> NDArray[np.float64]:
        """Localisation error of each detected head (m)."""
        return np.linalg.norm(self.measured[self.detected] - self.true_positions[self.detected], axis=1)


@dataclass(frozen=True)
class Replan:
    """The heads left sequenced again after a look (sim.replanning)."""

    time_s: float
    heads: int
    """Heads in the new sequence."""
    planning_time_s: float
    """The planner's time on this computer's clock: the robot would have waited this long."""


@dataclass(frozen=True, eq=False)
class StopPerception:
    """What the camera did at one stop, and what the plan made of it."""

    looks: tuple[Look, ...]
    replans: tuple[Replan, ...]
    present: tuple[int, ...]
    """Heads there to pick: the stop's reachable heads not picked before it (ground truth)."""
    found_late: tuple[int, ...]
    """Heads present first detected at a look after the first."""
    came_into_reach: tuple[int, ...] = ()
    """The other heads a later plan took: not in the first plan and not found late (placed out of
    reach by the first look, or not present at rest and pushed into reach)."""
    mismatches: int = 0
    """Identity switches: a known head's track went on with another head's detection."""
    not_sequenced: dict[int, str] = dataclasses.field(default_factory=dict)
    """The stop's detected heads no plan at it took, and why (out of reach where detected, placed
    beyond the workspace's footprint; found late or come into reach with ``replan = "never"``)."""
    belief_errors_m: dict[int, float] = dataclasses.field(default_factory=dict)
    """Per head the camera placed: how far its last known position was from where that head truly was
    when that detection was made (m), the perception's own share of an aim's error (a track that took
    another head's detection is as far off as that head was)."""

    def localisation_failures(self, picks: tuple[PickRecord, ...], picking: PickingConfig) -> int:
        """Failed captures the camera's error alone explains: the head's last known position was so far
        from where it was that, had it stayed still, the nozzle would have caught it less often than
        not (capture probability below 1/2). Motion since the look and pushes are not counted: the
        paired difference against the ground truth measures the whole effect."""
        return sum(
            p.outcome is PickOutcome.CAPTURE_FAILED
            and float(picking.capture_probability(self.belief_errors_m.get(p.head, 0.0))) < 0.5
            for p in picks
        )

    @property
    def visible(self) -> set[int]:
        """Present heads both eyes saw enough of at some look."""
        seen: set[int] = set()
        for look in self.looks:
            seen.update(int(h) for h in look.heads[look.seen])
        return seen & set(self.present)

    @property
    def detected(self) -> set[int]:
        """Present heads detected at some look."""
        found = {int(h) for look in self.looks for h in look.heads[look.detected]}
        return found & set(self.present)

    @property
    def never_detected(self) -> set[int]:
        return set(self.present) - self.detected

    @property
    def localisation_errors_m(self) -> NDArray[np.float64]:
        """Every detection's error at this stop (m)."""
        return np.concatenate([look.errors_m for look in self.looks]) if self.looks else np.zeros(0)

    @property
    def replanning_time_s(self) -> float:
        return sum(r.planning_time_s for r in self.replans)


@dataclass(frozen=True)
class PartContacts:
    """The arm's contacts on one kind of plant part during a run (compliant or rigid crop)."""

    onsets: int = 0
    """Contact onsets (a part touched after a step untouched), the picked head's own pick excluded."""
    peak_force_n: float = 0.0
    """Largest net arm contact force on one part at one step (N)."""
    impulse_n_s: float = 0.0
    """Contact force summed over time, over every part of this kind (N s)."""


@dataclass(frozen=True)
class CropDisturbance:
    """What the arm did to the crop during a run: contacts per part, heads moved, parts bent too far."""

    contacts: dict[str, PartContacts]
    """Per plant part (stem, branch, head)."""
    max_head_displacement_mm: float = 0.0
    """Largest displacement of any head from its rest position while it was not yet picked (mm)."""
    mean_head_displacement_mm: float = 0.0
    """Mean over the moving heads of each head's largest displacement while unpicked (mm)."""
    heads_knocked_out_of_capture: int = 0
    """Heads pushed, at some moment while unpicked, farther than the capture radius from where they
    hang (out of the nozzle's reach had it come then); most swing back."""
    max_stem_bend_deg: float = 0.0
    """Largest hinge angle of any stem (deg)."""
    damaged_stems: int = 0
    """Plants whose stem was bent past its damage angle (sim.crop: bending stress above strength)."""
    damaged_branches: int = 0
    moving_heads: int = 0
    """Heads that were bodies of their own (compliant crop); 0 for the rigid crop."""
    damaged: tuple[str, ...] = ()
    """The parts bent past their damage angle, by name (``plant_<p>`` for a stem, ``branch_<h>_body``)."""
    knocked_out: tuple[int, ...] = ()
    """Field index of each head counted in ``heads_knocked_out_of_capture``."""

    def summary(self) -> dict[str, object]:
        out: dict[str, object] = {
            f"{part}_{key}": value
            for part, contacts in self.contacts.items()
            for key, value in dataclasses.asdict(contacts).items()
        }
        out.update({k: v for k, v in dataclasses.asdict(self).items() if k != "contacts"})
        out["damaged"], out["knocked_out"] = list(self.damaged), list(self.knocked_out)
        return out


@dataclass(frozen=True, eq=False)
class ExecutionResult:
    """A picking sequence executed at one stop; every figure is the picks' alone (not the drive's)."""

    executed_time_s: float
    predicted_time_s: float
    path_length_m: float
    """TCP path length in the physics (m)."""
    planned_path_length_m: float
    planned_route: NDArray[np.float64]
    """(K, 3) the planned TCP polyline (arm frame, m), arches included."""
    picks: tuple[PickRecord, ...]
    unreachable: tuple[UnreachableHead, ...]
    """Heads skipped before execution (the reach test), with the reason."""
    collateral_contacts: int
    """Onsets of arm contact with crop geoms other than the capitulum being picked."""
    collateral_geoms: tuple[str, ...]
    max_tracking_error_mm: float
    rms_tracking_error_mm: float
    max_loop_violation_mm: float
    rms_shoulder_torque_n_m: float
    """RMS of each shoulder's actuator torque over the picks (N m). With ideal drives the arm's
    weight is carried by MuJoCo's gravity compensation, outside the actuators, and is not
    included; a gearmotor carries it (assets/delta_arm/README.md, "Drives")."""
    energy_j: float
    """Mechanical work of the shoulder actuators, sum of |torque x rate| dt (J); the weight's share
    only with a gearmotor."""
    peak_shoulder_torque_n_m: float
    """Largest |actuator torque| of any shoulder at any step of the picks (N m)."""
    saturated_time_s: float
    """How long some shoulder's torque sat at its drive's limit during the picks (s): where the
    physics could not follow the plan and lagged it."""
    worst_shoulder_rms_torque_n_m: float
    """The RMS torque of the shoulder that worked hardest over the picks (N m): what heats its motor,
    against the drive's rated torque."""
    chassis_energy_j: float
    """Chassis drive work while the picks ran (the servo holding the stop), J."""
    chassis_x: float
    """Where the chassis stood at the end of the picks (m, measured)."""
    started_at_s: float = 0.0
    """Executor clock when the picks began: after the drive, in a trial (pick times are on the same
    clock, so they include the drive)."""
    diverged: str | None = None
    """Why and when the simulation stopped early, or None."""
    trace: Trace | None = dataclasses.field(default=None, repr=False)
    """The executor's whole trace (drive included), when it kept one."""
    disturbance: CropDisturbance | None = None
    """What the arm did to the crop during the picks."""
    events: tuple[PickEvent, ...] = ()
    """What the closed-loop executor decided, in time order (re-aims, settle waits, retries, misses)."""

    @property
    def picked(self) -> int:
        return sum(p.picked for p in self.picks)

    @property
    def retries(self) -> int:
        return sum(p.retries for p in self.picks)

    @property
    def missed(self) -> int:
        return sum(not p.picked for p in self.picks)

    @property
    def prediction_error(self) -> float:
        """(executed - predicted) / predicted."""
        return self.executed_time_s / self.predicted_time_s - 1.0 if self.predicted_time_s else 0.0

    def summary(self) -> dict[str, object]:
        """The JSON ``safpick run --json`` writes."""
        return {
            "executed_time_s": self.executed_time_s,
            "predicted_time_s": self.predicted_time_s,
            "prediction_error": self.prediction_error,
            "path_length_m": self.path_length_m,
            "planned_path_length_m": self.planned_path_length_m,
            "picked": self.picked,
            "missed": self.missed,
            "missed_heads": [{"head": p.head, "reason": str(p.outcome)} for p in self.picks if not p.picked],
            "unreachable": len(self.unreachable),
            "unreachable_heads": [dataclasses.asdict(u) for u in self.unreachable],
            "collateral_contacts": self.collateral_contacts,
            "collateral_geoms": list(self.collateral_geoms),
            "max_tracking_error_mm": self.max_tracking_error_mm,
            "rms_tracking_error_mm": self.rms_tracking_error_mm,
            "max_loop_violation_mm": self.max_loop_violation_mm,
            "rms_shoulder_torque_n_m": self.rms_shoulder_torque_n_m,
            "peak_shoulder_torque_n_m": self.peak_shoulder_torque_n_m,
            "saturated_time_s": self.saturated_time_s,
            "worst_shoulder_rms_torque_n_m": self.worst_shoulder_rms_torque_n_m,
            "energy_j": self.energy_j,
            # The keys a run's JSON has always had: without a drive, the chassis's work is its servo's.
            "drive_time_s": self.started_at_s,
            "drive_energy_j": self.chassis_energy_j,
            "diverged": self.diverged,
            "pick_times_s": [p.done_time_s for p in self.picks],
            "retries": self.retries,
            "retries_per_head": {str(p.head): p.retries for p in self.picks if p.retries},
            "settle_wait_s": sum(p.settle_wait_s for p in self.picks),
            "disturbance": self.disturbance.summary() if self.disturbance is not None else None,
            "events": [dataclasses.asdict(e) for e in self.events],
        }


# -- field trials ------------------------------------------------------------------------------


class HeadKey(NamedTuple):
    """A head of a trial: its row and its index in that row's field."""

    row: int
    head: int


class StopKey(NamedTuple):
    """A stop of a trial: its row and its index along that row."""

    row: int
    stop: int


@dataclass(frozen=True)
class HeadAccount:
    """How a trial left one head of the worked rows, and where that was decided."""

    row: int
    head: int
    status: HeadStatus
    reason: str
    """Why, as text: the last attempt's outcome, or why it was never attempted."""
    stop: int
    """The stop that decided it (-1: outside every stop's workspace footprint)."""
    outcome: PickOutcome | None = None
    """The last attempt's outcome in the physics; None for a head never attempted."""

    @property
    def key(self) -> HeadKey:
        return HeadKey(self.row, self.head)


@dataclass(frozen=True)
class StopOutcome:
    """What happened at one stop of a trial (plain numbers, one row of results.csv)."""

    row: int
    stop: int
    chassis_x: float
    """Measured chassis position while picking (m)."""
    heads: int
    """Heads sequenced here: reachable and not picked at an earlier stop."""
    picked: int
    missed: int
    """Sequenced heads the physics did not pick here (a later stop may still pick them)."""
    skipped: int
    """Sequenced heads the executor's reach check refused (approach point out of reach)."""
    tour_length_m: float
    """Planned closed tour from home through the heads, straight-line length (m)."""
    tour_cost: float
    """The planner's objective value: m, m^2, or for ``time`` s (see motion.planning_time_matrix)."""
    predicted_time_s: float
    picking_time_s: float
    """Executed in the physics, from arrival at the stop to the arm back home."""
    driving_time_s: float
    """Executed driving from the previous stop, settle included."""
    planning_time_s: float
    path_length_m: float
    """Executed TCP path of the picks in the arm frame (m)."""
    collateral_contacts: int
    """Onsets of arm contact with crop other than the head being picked, drive included."""
    energy_j: float
    """Shoulder actuators' mechanical work (J), the hold during the drive included; the arm's weight
    only with a gearmotor (ideal drives leave it to gravity compensation)."""
    drive_energy_j: float
    """Chassis drive work during the drive to this stop (J); the servo's work holding the stop while
    the arm picks is not counted."""
    max_tracking_error_mm: float
    """Of the picks (the drive's sway at home is far smaller)."""
    diverged: str = ""
    max_loop_gap_mm: float = 0.0
    """Largest loop-closure gap of the picks (mm): how well the physics kept the delta's closed
    loops, against the 1 mm ``scene --step`` allows; run files of earlier versions lack it (0)."""
    peak_shoulder_torque_n_m: float = 0.0
    """Largest |shoulder torque| of the drive and the picks (N m); run files of earlier versions lack
    it (0)."""
    saturated_time_s: float = 0.0
    """How long some shoulder sat at its drive's limit during the drive and the picks (s)."""
    rms_shoulder_torque_n_m: float = 0.0
    """RMS torque of the shoulder that worked hardest in the picks (N m): what heats its motor,
    against the drive's rated torque."""
    retries: int = 0
    """Approaches repeated after a failed capture (compliant crop)."""
    settle_wait_s: float = 0.0
    """Time the arm waited for swinging heads to settle (s)."""
    stem_contacts: int = 0
    """Contact onsets on stems in the picks (the crop's disturbance, sim.disturbance; the arm rests at
    home while the chassis drives, and touched no plant in any drive measured)."""
    branch_contacts: int = 0
    head_contacts: int = 0
    """Contact onsets on heads other than the one being picked."""
    peak_contact_force_n: float = 0.0
    """Largest net arm contact force on one plant part at one step (N)."""
    contact_impulse_n_s: float = 0.0
    """Arm contact force on the crop summed over time (N s)."""
    max_head_displacement_mm: float = 0.0
    """Largest displacement of an unpicked head from where it hangs (mm)."""
    heads_knocked_out: int = 0
    """Unpicked heads pushed farther than the capture radius from where they hang."""
    damaged_stems: int = 0
    """Stems bent past their damage angle (bending stress above the tissue's strength)."""
    damaged_branches: int = 0
    heads_present: int = 0
    """Heads there to pick (reachable, not picked at an earlier stop: the ground truth)."""
    heads_visible: int = 0
    """Present heads that both eyes saw enough of at some look (with perception; else 0)."""
    heads_detected: int = 0
    heads_never_detected: int = 0
    """Present heads no look here detected."""
    heads_found_late: int = 0
    """Heads first detected at a look after the stop's first."""
    looks: int = 0
    localisation_error_mean_mm: float = 0.0
    """Over every detection here: distance from where the rig put the head to its centre (mm)."""
    localisation_error_max_mm: float = 0.0
    localisation_failures: int = 0
    """Failed captures the camera's error alone explains (StopPerception.localisation_failures)."""
    track_mismatches: int = 0
    """Identity switches: a known head's track went on with another head's detection."""
    replans: int = 0
    replanning_time_s: float = 0.0
    """The planner's wall-clock time over the replans here (s)."""

    WALL_CLOCK: typing.ClassVar[tuple[str, ...]] = ("planning_time_s", "replanning_time_s")
    """Fields measured on the computer's clock; everything else is the same for the same seed."""

    @classmethod
    def physics_columns(cls) -> list[str]:
        """The fields results.csv holds, in order: everything but the clock's."""
        return [f.name for f in dataclasses.fields(cls) if f.name not in cls.WALL_CLOCK]

    @property
    def key(self) -> StopKey:
        return StopKey(self.row, self.stop)

    def physics(self) -> dict[str, object]:
        return {k: getattr(self, k) for k in self.physics_columns()}

    @property
    def time_with_planning_s(self) -> float:
        """Executed picking time plus every plan's wall-clock time here, where the robot waited for it."""
        return self.picking_time_s + self.planning_time_s + self.replanning_time_s

    def clock(self) -> dict[str, float]:
        return {k: getattr(self, k) for k in sorted(self.WALL_CLOCK)}


@dataclass(frozen=True)
class TrialTotals:
    """A whole trial's physics, summed over its stops (the headland turns counted as driving)."""

    heads: int
    picked: int
    missed: int
    unreachable: int
    picking_time_s: float
    driving_time_s: float
    executed_time_s: float
    heads_per_hour: float
    """Picked over executed time."""
    path_length_m: float
    tour_length_m: float
    predicted_time_s: float
    collateral_contacts: int
    energy_j: float
    """Shoulder work (drives and picks) plus chassis work during the drives (J): the sum of the stops'
    ``energy_j`` and ``drive_energy_j``."""
    retries: int = 0
    damaged_parts: int = 0
    """Stems and branches bent past their damage angle at some stop, each counted once."""
    heads_knocked_out: int = 0
    """Heads pushed beyond the capture radius at some stop, each counted once."""
    heads_present: int = 0
    """Worked-row heads there to pick at some stop, each once (with perception; else 0)."""
    heads_detected: int = 0
    """Of those, the ones some look at some stop detected."""
    heads_never_detected: int = 0
    """Worked-row heads present at some stop that no look at any stop detected (with perception)."""
    heads_found_late: int = 0
    """Over the stops: heads first detected at a look after a stop's first."""
    localisation_failures: int = 0
    replans: int = 0


@dataclass(frozen=True, eq=False)
class StopReplay:
    """What a replay needs of one stop: its cell, the executor's trace, the execution (if any ran)."""

    row: int
    stop: Stop
    cell: Cell
    trace: Trace | None
    execution: ExecutionResult | None
    planner: str
    perception: StopPerception | None = None


@dataclass(frozen=True, eq=False)
class TrialResult:
    scenario: str
    planner: str
    objective: str
    seed: int
    fields: tuple[Field, ...]
    """Each worked row's field (row r drawn r row spacings to the side in replays)."""
    stops: tuple[StopOutcome, ...]
    stop_start_s: dict[StopKey, float]
    """When each stop began on the trial's clock (its drive included), turns between rows counted."""
    heads: dict[HeadKey, HeadAccount]
    """Every head of the worked rows, once."""
    row_change_time_s: float
    wall_time_s: float
    replays: tuple[StopReplay, ...] = dataclasses.field(default=(), repr=False)
    """Per stop, for a replay (kept when asked)."""
    heads_knocked_out: int = 0
    """Heads pushed beyond the capture radius at some stop, each once (stops' windows overlap)."""
    damaged_parts: int = 0
    """Stems and branches bent past their damage angle at some stop, each once. Each stop's cell
    builds its plants anew at rest, so a part broken at one stop stands whole at the next."""
    heads_present: int = 0
    """Heads there to pick at some stop, each once (with perception)."""
    heads_detected: int = 0
    """Of those, the ones some look detected."""

    @property
    def heads_never_detected(self) -> int:
        return self.heads_present - self.heads_detected

    @property
    def planning_time_s(self) -> float:
        """Every plan's wall-clock time, replans included."""
        return sum(s.planning_time_s + s.replanning_time_s for s in self.stops)

    @property
    def time_with_planning_s(self) -> float:
        """Executed time plus every plan's wall-clock time, where the robot waited for the planner."""
        return self.end_time_s + self.planning_time_s

    @property
    def end_time_s(self) -> float:
        """The trial's clock when its last stop ended."""
        if not self.stops:
            return 0.0
        last = self.stops[-1]
        return self.stop_start_s[last.key] + last.driving_time_s + last.picking_time_s

    def totals(self) -> TrialTotals:
        picked = sum(s.picked for s in self.stops)
        picking = sum(s.picking_time_s for s in self.stops)
        driving = sum(s.driving_time_s for s in self.stops) + self.row_change_time_s
        status = [h.status for h in self.heads.values()]
        total = picking + driving
        return TrialTotals(
            heads=len(self.heads),
            picked=picked,
            missed=status.count(HeadStatus.MISSED),
            unreachable=status.count(HeadStatus.UNREACHABLE),
            picking_time_s=picking,
            driving_time_s=driving,
            executed_time_s=total,
            heads_per_hour=3600.0 * picked / total if total > 0 else 0.0,
            path_length_m=sum(s.path_length_m for s in self.stops),
            tour_length_m=sum(s.tour_length_m for s in self.stops),
            predicted_time_s=sum(s.predicted_time_s for s in self.stops),
            collateral_contacts=sum(s.collateral_contacts for s in self.stops),
            energy_j=sum(s.energy_j + s.drive_energy_j for s in self.stops),
            retries=sum(s.retries for s in self.stops),
            damaged_parts=self.damaged_parts,
            heads_knocked_out=self.heads_knocked_out,
            heads_present=self.heads_present,
            heads_detected=self.heads_detected,
            heads_never_detected=self.heads_never_detected,
            heads_found_late=sum(s.heads_found_late for s in self.stops),
            localisation_failures=sum(s.localisation_failures for s in self.stops),
            replans=sum(s.replans for s in self.stops),
        )


# -- a sweep's run record ------------------------------------------------------------------------


@dataclass(frozen=True)
class RunKey:
    """What a run compares: the statistics group and pair runs by these."""

    scenario: str
    planner: str
    """The planner's label, parameters included (``aco[ants=20]``)."""
    objective: str
    seed: int

    @property
    def field(self) -> tuple[str, str, int]:
        """The field a run worked (every planner of a sweep works the same one)."""
        return self.scenario, self.objective, self.seed


@dataclass(frozen=True)
class Overrides:
    """What a sweep changed in its scenarios (None: the scenario's own)."""

    row_length: float | None = None
    """The worked row's length (m)."""
    rows: int | None = None
    """Rows worked."""


class RecordError(ValueError):
    """A run file that does not hold a run record of this shape."""


@dataclass(frozen=True)
class RunRecord:
    """One sweep run as its run file holds it: identity, physics, clock."""

    run_id: str
    key: RunKey
    scenario_sha256: str
    planner_params: dict[str, object]
    overrides: Overrides
    row_length: float
    rows: int
    totals: TrialTotals
    stops: tuple[StopOutcome, ...]
    heads: tuple[HeadAccount, ...]
    """Every head of the worked rows, in the run file's order (:attr:`accounts` keys them)."""
    wall_time_s: float
    planning_time_s: float
    replay: str | None = None
    """Path of the run's Rerun replay, once stored."""
    planner_weights: WeightsIdentity | None = None
    """The trained weights a learned planner ran with (None for the others, and in run files
    written before they were recorded)."""

    @functools.cached_property
    def accounts(self) -> dict[HeadKey, HeadAccount]:
        """The heads keyed by (row, head), as :attr:`TrialResult.heads`."""
        return {h.key: h for h in self.heads}

    @property
    def completed(self) -> bool:
        """The physics completed every stop (no divergence, every chassis settled)."""
        return not any(s.diverged for s in self.stops)

    def problems(self) -> list[str]:
        return [f"row {s.row} stop {s.stop}: {s.diverged}" for s in self.stops if s.diverged]

    def physics(self) -> dict[str, object]:
        """The deterministic part: the same for the same seed on any machine."""
        return {
            "totals": dataclasses.asdict(self.totals),
            "stops": [s.physics() for s in self.stops],
            "heads": [dataclasses.asdict(h) for h in self.heads],
        }

    def to_json(self) -> dict[str, object]:
        return {
            "run_id": self.run_id,
            "key": dataclasses.asdict(self.key),
            "scenario_sha256": self.scenario_sha256,
            "planner_params": self.planner_params,
            "overrides": dataclasses.asdict(self.overrides),
            "row_length": self.row_length,
            "rows": self.rows,
            "physics": self.physics(),
            "clock": {
                "wall_time_s": self.wall_time_s,
                "planning_time_s": self.planning_time_s,
                "stops": [s.clock() for s in self.stops],
            },
            "replay": self.replay,
            "planner_weights": None
            if self.planner_weights is None
            else dataclasses.asdict(self.planner_weights),
        }

    @classmethod
    def from_json(cls, data: object) -> RunRecord:
        """The record of a run file's JSON, every field checked against its type (pydantic, strict);
        :class:`RecordError` says which field is missing or wrong."""
        import pydantic

        try:
            physics, clock = data["physics"], data["clock"]
            stops = [{**stop, **times} for stop, times in zip(physics["stops"], clock["stops"], strict=True)]
            flat = {
                **{k: data[k] for k in ("run_id", "key", "scenario_sha256", "planner_params", "overrides")},
                **{k: data[k] for k in ("row_length", "rows")},
                "totals": physics["totals"],
                "stops": stops,
                "heads": [_with_outcome(h) for h in physics["heads"]],
                "wall_time_s": clock["wall_time_s"],
                "planning_time_s": clock["planning_time_s"],
                "replay": data.get("replay"),
                "planner_weights": data.get("planner_weights"),
            }
            # Validated as JSON text: strict there still reads objects as dataclasses and strings as enums.
            record = _run_record_adapter().validate_json(json.dumps(flat), strict=True)
        except pydantic.ValidationError as exc:
            error = exc.errors()[0]
            where = ".".join(str(part) for part in error["loc"])
            raise RecordError(f"not a run record ({where}: {error['msg']})") from None
        except (KeyError, TypeError, ValueError, AttributeError) as exc:
            raise RecordError(f"not a run record ({type(exc).__name__}: {exc})") from None
        inconsistent = record.inconsistency()
        if inconsistent:
            raise RecordError(f"not a run record ({inconsistent})")
        return record

    def inconsistency(self) -> str:
        """What in the record contradicts itself ('' when nothing does): a file edited by hand, or damaged
        in a way its types do not show."""
        picked = sum(s.picked for s in self.stops)
        if self.totals.picked != picked:
            return f"totals.picked = {self.totals.picked}, but its stops picked {picked}"
        if len(self.accounts) != len(self.heads):
            return "a head is accounted for twice"
        for h in self.heads:
            agrees = {
                HeadStatus.PICKED: h.outcome is PickOutcome.PICKED,
                HeadStatus.MISSED: h.outcome not in (None, PickOutcome.PICKED),
                HeadStatus.UNREACHABLE: h.outcome is None,
            }[h.status]
            if not agrees:
                return f"head {h.key}: status {h.status} with pick outcome {h.outcome}"
        return ""


def _with_outcome(head: object) -> object:
    """A head of a run file written before pick outcomes were stored: for an attempted head the
    reason is the outcome's text, so the outcome is recovered, not lost."""
    if isinstance(head, dict) and "outcome" not in head and head.get("status") in ("picked", "missed"):
        return {**head, "outcome": head.get("reason")}
    return head


@functools.cache
def _run_record_adapter():
    import pydantic

    return pydantic.TypeAdapter(RunRecord)


class RunOutput(NamedTuple):
    """What a sweep worker sends back: the record, and the replay's bytes when one was asked for."""

    record: RunRecord
    replay_rrd: bytes | None = None
