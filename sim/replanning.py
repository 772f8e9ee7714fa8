"""A stop worked from what the camera sees: look, plan, pick, look again, resequence.

:class:`StopLookout` is the executor's lookout (sim.execute.Lookout) at one
stop. Its first look, from the home pose as the chassis comes to rest, gives
the first plan: the detected heads whose detected position the arm can reach,
a closed tour from home. After every ``redetect_every`` heads done (picked or
given up) the executor holds the arm still for ``detection_time`` and the
lookout looks again from wherever the arm stands, so the arm itself may hide
heads. New detections are matched to the known heads (below), and with
``replan = "after_detection"`` the heads left are sequenced again by the same
planner as an open path from the arm's TCP back to home
(planner.PickInstance's ``end``); with ``"never"`` the first plan stands,
re-detections only refresh where the arm aims, and heads found late wait for a
later stop.

**Matching.** Detections carry no identity. Each is matched to the nearest
known head within ``match_gate``, nearest pairs first, one detection per head;
a detection left over is a new head. A matched head's position becomes the
new detection, so the arm aims where the head was last seen. A head never
re-detected keeps its last position. The simulation knows which head each
detection came from: a track that goes on with another head's detections than
its last is an identity switch (a mismatch; heads whose spheres overlap are the
usual cause), and each head is sequenced once even if the gate left it two tracks
(its latest), as a tracker that also compares appearance would.

Planning latency: the planner's time (this computer's clock) is kept for each
plan; executed time leaves it out, and ``time_with_planning`` adds it where the
robot would have waited (sim.results.StopPerception).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import NDArray

from safpick.planner import PickInstance, PlanResult, ProgressCallback
from safpick.planner.base import CyclePlanner
from safpick.planner.budget import WorkTooLarge
from safpick.sim.camera import StereoRig
from safpick.sim.cell import Cell
from safpick.sim.execute import Resequence, reach_reasons
from safpick.sim.field import ExplicitFieldConfig, Stop
from safpick.sim.instance import StopProblem, resequence_instance, seen_problem
from safpick.sim.perception import Detector
from safpick.sim.results import Look, Replan, StopPerception
from safpick.sim.robot import Reach
from safpick.sim.scenario import Scenario


class PlannerError(ValueError):
    """A planner raised while planning a stop (the message names it and what it raised)."""


def solve(
    solver: CyclePlanner, instance: PickInstance, seed: int, callback: ProgressCallback | None = None
) -> PlanResult:
    """Plan, with a planner's own failure reported as the planner's."""
    try:
        return solver.solve(instance, seed=seed, callback=callback)
    except WorkTooLarge as exc:  # the user's parameters, not the planner's fault
        raise PlannerError(str(exc)) from exc
    except Exception as exc:  # a planner (perhaps another package's) failing is the planner's error
        raise PlannerError(f"planner '{solver.name}' failed: {type(exc).__name__}: {exc}") from exc


CALIBRATION_STREAM = 7
"""Seeds the rig's calibration offset apart from the field's draws: [scenario seed, this]."""


def calibration_offset(scenario: Scenario) -> NDArray[np.float64]:
    """The run's fixed camera-to-arm offset: one draw per scenario seed, the same for every planner
    (so comparisons stay paired) and every stop."""
    rig = StereoRig(scenario.perception)
    return rig.calibration_offset(np.random.default_rng([scenario.seed, CALIBRATION_STREAM]))


@dataclass
class _Track:
    head: int
    """The field head its first detection came from (the simulation's knowledge, not the robot's)."""
    position: NDArray[np.float64]
    last_look: int
    seen_at: NDArray[np.float64]
    """Where its head truly was at its latest detection (the simulation's knowledge)."""
    follows: int = -1
    """The head its latest detection came from: a change is an identity switch."""

    def __post_init__(self) -> None:
        if self.follows < 0:
            self.follows = self.head


class StopLookout:
    """The camera and the planner at one stop (module docstring)."""

    def __init__(
        self,
        scenario: Scenario,
        cell: Cell,
        stop: Stop,
        solver: CyclePlanner,
        objective: str,
        seed: int,
        look_seed: tuple[int, ...],
        calibration_offset: NDArray[np.float64],
        picked_before: set[int],
        images: bool = False,
    ) -> None:
        """``images``: render the left eye's images at every look, for a replay."""
        config = scenario.perception
        self.scenario, self.stop, self.solver, self.objective, self.seed = (
            scenario,
            stop,
            solver,
            objective,
            seed,
        )
        self.detector = Detector(cell, config, look_seed, calibration_offset, images)
        self.redetect_every = config.redetect_every
        self.detection_time_s = config.detection_time
        self.replan = config.replan == "after_detection"
        self.gate = config.match_gate
        self.picked_before = set(picked_before)
        self.present = tuple(int(h) for h in stop.reachable if int(h) not in self.picked_before)
        self.footprint = {int(h) for h in stop.in_workspace} | {u.head for u in stop.unreachable_heads}
        """The stop's own heads: over its workspace's footprint (ground truth, as the stop plan)."""
        self.tracks: list[_Track] = []
        self.looks: list[Look] = []
        self.replans: list[Replan] = []
        self.first_seen: dict[int, int] = {}
        self.mismatches = 0
        self.sequenced: set[int] = set()
        """Heads some plan at this stop sequenced."""
        self.first_planned: set[int] = set()
        self.not_sequenced: dict[int, str] = {}
        """Detected heads no plan took, and why."""

    # -- the executor's lookout -------------------------------------------------------------------

    def where(self, head: int) -> NDArray[np.float64] | None:
        track = self._latest().get(head)
        return None if track is None else track.position.copy()

    def look_again(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        here: NDArray[np.float64],
        done: set[int],
        picked: set[int],
    ) -> Resequence | None:
        self._look(model, data, done, picked)
        if not self.replan:
            heads, _ = self._pickable(done)
            for h in set(map(int, heads)) - self.sequenced:
                how = "found late" if self.first_seen[h] > 0 else "came into reach"
                self.not_sequenced[h] = f"{how}, not replanned (perception.replan = 'never')"
            return None
        heads, points = self._to_pick(done)
        if len(heads) == 0:
            return Resequence(np.zeros((0, 3)), np.zeros(0, dtype=np.int64), heads)
        name = f"{self.scenario.name}/stop{self.stop.index}/look{len(self.looks) - 1}"
        instance = resequence_instance(self.scenario, points, here, self.objective, name)
        plan = solve(self.solver, instance, self.seed)
        self.replans.append(Replan(float(data.time), len(heads), plan.planning_time_s))
        return Resequence(points, plan.tour.order, heads)

    # -- the stop ---------------------------------------------------------------------------------

    def first_plan(self, model: mujoco.MjModel, data: mujoco.MjData) -> tuple[StopProblem, PlanResult] | None:
        """The first look and the plan of what it found (None: nothing in reach was detected)."""
        self._look(model, data, set(), set())
        heads, points = self._to_pick(set())
        self.first_planned = set(map(int, heads))
        if len(heads) == 0:
            return None
        problem = seen_problem(self.scenario, self.stop, points, heads, self.objective)
        return problem, solve(self.solver, problem.instance, self.seed)

    def result(self) -> StopPerception:
        """What the camera did at the stop (and the renderer freed: the stop is over)."""
        self.detector.close()
        found_late = tuple(sorted(h for h, k in self.first_seen.items() if k > 0 and h in self.present))
        return StopPerception(
            looks=tuple(self.looks),
            replans=tuple(self.replans),
            present=self.present,
            found_late=found_late,
            came_into_reach=tuple(sorted(self.sequenced - self.first_planned - set(found_late))),
            not_sequenced={h: r for h, r in self.not_sequenced.items() if h not in self.sequenced},
            mismatches=self.mismatches,
            belief_errors_m={
                h: float(np.linalg.norm(t.position - t.seen_at)) for h, t in self._latest().items()
            },
        )

    def _latest(self) -> dict[int, _Track]:
        """Each head's latest track."""
        latest: dict[int, _Track] = {}
        for track in sorted(self.tracks, key=lambda t: t.last_look):
            latest[track.head] = track
        return latest

    def _look(self, model: mujoco.MjModel, data: mujoco.MjData, done: set[int], picked: set[int]) -> None:
        look = self.detector.look(model, data, len(self.looks), frozenset(self.picked_before | picked))
        self.looks.append(look)
        self._match(look, done)

    def _match(self, look: Look, done: set[int]) -> None:
        """Nearest pairs within the gate first; leftover detections are new heads. The tracks of heads
        done here are retired: the robot knows which ones it has finished with."""
        heads, positions = look.heads[look.detected], look.measured[look.detected]
        truth = look.true_positions[look.detected]
        where_truly = {int(h): p for h, p in zip(look.heads, look.true_positions, strict=True)}
        for h in map(int, heads):
            self.first_seen.setdefault(h, look.index)
        taken: set[int] = set()
        taken_tracks = {j for j, t in enumerate(self.tracks) if t.head in done}
        if self.tracks and len(heads):
            known = np.array([t.position for t in self.tracks])
            dist = np.linalg.norm(positions[:, None, :] - known[None, :, :], axis=2)
            for i, j in zip(*np.unravel_index(np.argsort(dist, axis=None), dist.shape), strict=True):
                if dist[i, j] > self.gate:
                    break
                if i in taken or j in taken_tracks:
                    continue
                taken.add(int(i))
                taken_tracks.add(int(j))
                track = self.tracks[j]
                track.position, track.last_look = positions[i].copy(), look.index
                track.seen_at = where_truly.get(track.head, truth[i])  # its own head's place, if in view
                self.mismatches += track.follows != int(heads[i])
                track.follows = int(heads[i])
        for i in range(len(heads)):
            if i not in taken:
                self.tracks.append(_Track(int(heads[i]), positions[i].copy(), look.index, truth[i]))

    def _to_pick(self, done: set[int]) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
        """The heads to sequence now, marked as sequenced."""
        heads, points = self._pickable(done)
        self.sequenced.update(map(int, heads))
        return heads, points

    def _pickable(self, done: set[int]) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
        """Known heads not done nor picked before, over the workspace's footprint and in reach where
        last seen; the others over the footprint get their reason."""
        skip = done | self.picked_before
        heads = sorted({t.head for t in self.tracks} - skip)
        points = np.array([self.where(h) for h in heads]).reshape(-1, 3)
        if not isinstance(self.scenario.field, ExplicitFieldConfig):
            # Placed beyond the footprint: another stop's head, as the stop plan counts them (an
            # explicit list's heads are all meant for its one stop). Reported only for this stop's own.
            over = np.hypot(points[:, 0], points[:, 1]) <= self.scenario.robot.workspace_radius
            for h, keep in zip(heads, over, strict=True):
                if not keep and h in self.footprint:
                    self.not_sequenced[h] = "placed beyond the workspace's footprint"
            heads, points = [h for h, keep in zip(heads, over, strict=True) if keep], points[over]
        reasons = reach_reasons(self.scenario.robot, self.scenario.motion, points)
        ok = reasons == Reach.OK
        for h, reason in zip(heads, reasons, strict=True):
            if reason != Reach.OK:
                self.not_sequenced[h] = f"detected out of reach: {Reach(int(reason)).description}"
        return np.array(heads, dtype=np.int64)[ok], points[ok]
