"""What the arm does to the crop, measured from each rollout's sensors and states in numpy.

Per plant part kind (stem, branch, head): contact onsets, the peak net contact
force on one part, and the contact impulse (force summed over time). Per moving
head: its largest displacement from rest while it is unpicked. Per crop hinge:
its largest angle, against the damage angle sim.crop derives from the tissue's
bending strength. No Python runs per physics step: the arrays of many rollouts,
joined, are reduced at once (sums rollout by rollout, sim.batched).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from safpick.sim.batched import add_per_rollout
from safpick.sim.cell import Cell
from safpick.sim.results import PLANT_PARTS, CropDisturbance, PartContacts


def part_kind(geom_name: str) -> str:
    """Which plant part a crop geom is, from its name (sim.names)."""
    if geom_name.startswith("branch_"):
        return "branch"
    if geom_name.startswith("stem_"):
        return "stem"
    return "head"


class CropWatch:
    """Accumulates a run's crop disturbance over its rollouts."""

    def __init__(self, cell: Cell, capture_radius: float, unpicked: NDArray | None = None) -> None:
        """``unpicked``: which moving heads are still on the plant (a previous watch's), all else."""
        h = cell.handles
        model = cell.model
        self.cell = cell
        self.capture_radius = capture_radius
        kinds = [part_kind(model.geom(int(g)).name) for g in h.touch_geoms]
        self.part_of_touch = {part: np.array([k == part for k in kinds], dtype=bool) for part in PLANT_PARTS}
        self.onsets = dict.fromkeys(PLANT_PARTS, 0)
        self.peak_force = dict.fromkeys(PLANT_PARTS, 0.0)
        self.impulse = dict.fromkeys(PLANT_PARTS, 0.0)
        self.rest = cell.field.head_positions[h.moving_heads] if len(h.moving_heads) else np.zeros((0, 3))
        self.max_displacement = np.zeros(len(h.moving_heads))
        self.unpicked = (
            np.ones(len(h.moving_heads), dtype=bool) if unpicked is None else np.array(unpicked, dtype=bool)
        )
        # Hinges come in pairs, one body's two bending axes: a part's bend is the pair's norm (a push
        # across both axes bends it by that much, not by either axis' share).
        self.bend_max = np.zeros(len(h.hinge_qpos) // 2)
        self.damage_angle = np.asarray(cell.crop.hinge_damage_angle, dtype=np.float64)[::2]
        self.part_owner = _hinge_owners(cell)[::2]
        self.n_stem_parts = len(cell.crop.stem_hinges) // 2

    def picked(self, slot: int) -> None:
        """The moving head in sensor slot ``slot`` was picked: its displacement no longer counts."""
        self.unpicked[slot] = False

    def add(self, states: NDArray, sensors: NDArray, onsets: NDArray, dt: float, bounds: NDArray) -> None:
        """Consecutive rollouts joined (``bounds``: sim.batched): states and sensors per step, and the
        touch onsets the executor counted."""
        h = self.cell.handles
        if len(h.touch_geoms):
            force = np.linalg.norm(sensors[:, h.touch_force_sensor], axis=-1)  # (T, K)
            for part, columns in self.part_of_touch.items():
                if not columns.any():
                    continue
                self.onsets[part] += int(onsets[:, columns].sum())
                self.peak_force[part] = max(self.peak_force[part], float(force[:, columns].max()))
                self.impulse[part] = add_per_rollout(self.impulse[part], force[:, columns], bounds, dt)
        if len(h.moving_heads):
            heads = sensors[:, h.head_pos_sensor]  # (T, M, 3) world frame
            moved = np.linalg.norm(heads - self.rest, axis=-1).max(axis=0)
            self.max_displacement = np.where(
                self.unpicked, np.maximum(self.max_displacement, moved), self.max_displacement
            )
        if len(h.hinge_qpos):
            angles = states[:, 1 + h.hinge_qpos].reshape(len(states), -1, 2)  # FULLPHYSICS: time, qpos
            self.bend_max = np.maximum(self.bend_max, np.linalg.norm(angles, axis=-1).max(axis=0))

    def result(self) -> CropDisturbance:
        over = self.bend_max > self.damage_angle
        n = self.n_stem_parts
        stems = {self.part_owner[i] for i in np.flatnonzero(over[:n])}
        branches = {self.part_owner[i] for i in np.flatnonzero(over[n:]) + n}
        moved_mm = 1e3 * self.max_displacement
        return CropDisturbance(
            contacts={
                part: PartContacts(self.onsets[part], self.peak_force[part], self.impulse[part])
                for part in PLANT_PARTS
            },
            max_head_displacement_mm=float(moved_mm.max()) if len(moved_mm) else 0.0,
            mean_head_displacement_mm=float(moved_mm.mean()) if len(moved_mm) else 0.0,
            heads_knocked_out_of_capture=int(np.sum(self.max_displacement > self.capture_radius)),
            max_stem_bend_deg=float(np.degrees(self.bend_max[:n].max())) if n else 0.0,
            damaged_stems=len(stems),
            damaged_branches=len(branches),
            damaged=tuple(sorted(stems | branches)),
            knocked_out=tuple(
                int(head)
                for head in self.cell.handles.moving_heads[self.max_displacement > self.capture_radius]
            ),
            moving_heads=len(moved_mm),
        )


def _hinge_owners(cell: Cell) -> list[str]:
    """The part each hinge bends: its body's name without the hinge suffix (one plant's stem hinges
    share the plant)."""
    owners = []
    for name in cell.crop.stem_hinges:
        owners.append(name.split("_stem_")[0])  # plant_<p>
    for name in cell.crop.branch_hinges:
        owners.append(name.rsplit("_bend", 1)[0])
    return owners
