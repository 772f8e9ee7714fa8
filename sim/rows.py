"""How the chassis works rows: where it stops, how it drives between stops, and the headland turn.

The stop spacing is read where a cell's stops are planned (sim.cell.make_stops);
the drive limits, the arrival test, the number of rows and the headland turn
where a trial runs (sim.trial). A module of its own, importing from sim only its
bottom layer (sim.ranges), so that both can read it from below (the layers in pyproject.toml).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from safpick.sim.ranges import check_ranges

TRIAL_RANGES: dict[str, tuple[float, float, str]] = {
    # A field chassis crawls at well under 5 m/s; below 1 cm/s a drive between stops would take
    # hours of simulated time (and its samples the memory); waits and turns within what a trial is.
    "drive_speed": (0.01, 5.0, "m/s"),
    "drive_acceleration": (0.01, 20.0, "m/s^2"),
    "drive_jerk": (0.1, 1000.0, "m/s^3"),
    "arrive_tolerance": (0.0, 0.1, "m"),
    "arrive_speed": (0.0, 1.0, "m/s"),
    "arrive_timeout": (0.0, 60.0, "s"),
    "row_change_time": (0.0, 3600.0, "s"),
}
"""Valid range of each [trial] number (low, high, unit); _POSITIVE keys exclude 0."""
_POSITIVE = frozenset({"arrive_tolerance", "arrive_speed"})


MAX_ROWS = 100
"""The most rows one trial works: a hundred 200 m rows is 20 km, days of field work."""


@dataclass(frozen=True)
class TrialConfig:
    """How the chassis works rows: the ``[trial]`` table of a scenario file."""

    stop_overlap: float = 0.10
    """Overlap of consecutive workspace discs along the row (m)."""
    rows: int = 1
    """Rows worked in a trial; each is sampled independently from the field settings."""
    drive_speed: float = 0.40
    """Chassis speed limit between stops (m/s). ASSUMED: a slow field crawl; the paper gives none."""
    drive_acceleration: float = 0.50
    """Chassis acceleration limit (m/s^2), ASSUMED, gentle for a 260 kg chassis on soil."""
    drive_jerk: float = 2.0
    """Chassis jerk limit (m/s^3), ASSUMED."""
    arrive_tolerance: float = 0.001
    """The chassis has arrived when within this distance of the stop (m) ..."""
    arrive_speed: float = 0.005
    """... and slower than this (m/s); picking then starts from the measured position."""
    arrive_timeout: float = 3.0
    """Longest wait for the chassis to settle after its profile ends (s)."""
    row_change_time: float = 30.0
    """Headland turn from one row's end to the next row's start (s), ASSUMED; added to driving time."""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.stop_overlap) and self.stop_overlap >= 0):
            raise ValueError(f"trial.stop_overlap must be >= 0, got {self.stop_overlap!r}")
        if not (
            isinstance(self.rows, int) and not isinstance(self.rows, bool) and 1 <= self.rows <= MAX_ROWS
        ):
            raise ValueError(f"trial.rows must be an integer in 1..{MAX_ROWS}, got {self.rows!r}")
        check_ranges("trial", self, TRIAL_RANGES, _POSITIVE)
