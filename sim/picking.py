"""How the physics judges a pick: the nozzle's capture rule, and how the executor aims and retries.

A pick succeeds when the capitulum's centre (the body, wherever contact has
pushed it) stays within ``capture_radius`` of the nozzle mouth (the TCP) for
``capture_time`` within the dwell, with a probability that falls with the
offset ``d`` it keeps that long (the smallest, over the dwell, of the largest
offset in any ``capture_time`` window):

    p(d) = 1                                      for d <= certain_radius
    p(d) = (capture_radius - d) / (capture_radius - certain_radius)   up to capture_radius
    p(d) = 0                                      beyond

The offset is the 3D distance of the head's centre from the mouth: the arm aims
the mouth at the head's centre (where the planners' points are), so a head pushed
down, up or aside counts alike. The defaults come from the model's own nozzle and
the measured head size: the capitulum is 25.15 mm across on average (Zhang
Zhenguo et al., Trans. CSAM 2024, safflower cutting end effector), so
``capture_radius`` is its radius, 12.6 mm (a head whose centre is farther than
that from the mouth has its filaments out of the mouth's draw, assumed), and the
mouth (9 mm radius, ``assets/delta_arm``) lies wholly within the head's outline up
to 12.6 - 9 = 3.6 mm off its centre (``certain_radius``). The linear fall between
is assumed. Each draw is seeded by the scenario's seed, the row, the stop, the head
and the attempt, so planners that bring the nozzle to the same head at the same
offset meet the same luck.

The executor (``aim = "current"``, the default) aims every attempt at where the
head is at the start of its transfer and again at the start of its approach,
waits (up to ``settle_timeout``) for a swinging head to stay slower than
``settle_speed`` for ``settle_window``, and retries a failed capture up to ``max_retries`` times, each
retry a new approach, dwell and retreat from where the arm is. ``aim =
"planned"`` aims the first attempt at the plan's point, as an open-loop robot
would; only its retries look again.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from safpick.sim.ranges import check_ranges

AIMS = ("current", "planned")


PICKING_RANGES: dict[str, tuple[float, float, str]] = {
    # Offsets within a nozzle mouth's reach (a 25 mm head; a mouth wider than 0.1 m would swallow a
    # neighbour); times of the order of the dwell and a stem's sway periods; speeds to 1 m/s, far
    # above a swinging head's (tens of mm/s); a re-aim threshold within the workspace.
    "capture_radius": (0.0, 0.1, "m"),
    "certain_radius": (0.0, 0.1, "m"),
    "capture_time": (0.0, 10.0, "s"),
    "settle_speed": (0.0, 1.0, "m/s"),
    "settle_window": (0.0, 10.0, "s"),
    "settle_timeout": (0.0, 10.0, "s"),
    "reaim_distance": (0.0, 0.5, "m"),
}
"""Valid range of each [picking] number (low, high, unit); see _PICKING_OPEN for open lower ends."""
_PICKING_OPEN = frozenset({"capture_radius", "settle_speed"})


@dataclass(frozen=True)
class PickingConfig:
    """The ``[picking]`` table (m, s)."""

    capture_radius: float = 0.0126
    """Largest offset of the head's centre from the nozzle mouth at which it can be captured."""
    certain_radius: float = 0.0036
    """Offset up to which capture is certain."""
    capture_time: float = 0.1
    """How long the head must stay near the mouth within the dwell for its filaments to be drawn in (s,
    assumed): the offset judged is the smallest that the head keeps for this long."""
    max_retries: int = 1
    """Further attempts after a failed capture (each its own approach, dwell and retreat)."""
    aim: str = "current"
    """'current': aim at where the head is now; 'planned': the first attempt aims at the plan's point."""
    settle_speed: float = 0.02
    """A head slower than this (m/s) has stopped swinging."""
    settle_window: float = 0.1
    """A head has stopped swinging when it stays slower than ``settle_speed`` this long (s)."""
    settle_timeout: float = 1.5
    """Longest wait for a swinging head before the approach goes ahead anyway (s): one to three sway
    periods of a stem (sim.crop's plants sway at 0.9-2.2 Hz in their first mode)."""
    reaim_distance: float = 0.001
    """A head that moved more than this from where the arm is headed gets a new aim point (m)."""

    def __post_init__(self) -> None:
        check_ranges("picking", self, PICKING_RANGES, _PICKING_OPEN)
        if not self.certain_radius <= self.capture_radius:
            raise ValueError(
                f"picking.certain_radius must lie in [0, capture_radius = {self.capture_radius}], "
                f"got {self.certain_radius!r}"
            )
        if not (isinstance(self.max_retries, int) and 0 <= self.max_retries <= 10):
            raise ValueError(f"picking.max_retries must be an integer in 0..10, got {self.max_retries!r}")
        if self.aim not in AIMS:
            raise ValueError(f"picking.aim must be one of {', '.join(AIMS)}, got {self.aim!r}")

    def capture_probability(self, offset: float | NDArray[np.float64]) -> NDArray[np.float64]:
        """p(d) of the module docstring, for offsets ``d`` (m)."""
        d = np.asarray(offset, dtype=np.float64)
        span = self.capture_radius - self.certain_radius
        if span <= 0:
            return np.where(d <= self.capture_radius, 1.0, 0.0)
        return np.clip((self.capture_radius - d) / span, 0.0, 1.0)

    def held_offset(self, offsets: NDArray[np.float64], dt: float) -> float:
        """The offset the head keeps for ``capture_time``: over the dwell's per-step offsets, the smallest
        of the largest offset in each window of that length (the whole dwell if it is shorter)."""
        offsets = np.asarray(offsets, dtype=np.float64)
        window = min(len(offsets), max(1, round(self.capture_time / dt)))
        return float(np.lib.stride_tricks.sliding_window_view(offsets, window).max(axis=1).min())

    def captured(self, offset: float, rng: np.random.Generator) -> bool:
        """One capture decided: always within ``certain_radius``, never beyond ``capture_radius``."""
        p = float(self.capture_probability(offset))
        if p >= 1.0:
            return True
        if p <= 0.0:
            return False
        return bool(rng.random() < p)
