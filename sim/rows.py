"""How the chassis works rows: where it stops, how it drives between stops, and the headland turn.

The stop spacing is read where a cell's stops are planned (sim.cell.make_stops);
the drive limits, the arrival test, the number of rows and the headland turn
where a trial runs (sim.trial). A module of its own, importing nothing from sim,
so that both can read it from below (the layers in pyproject.toml).
"""

from __future__ import annotations

import math
from dataclasses import dataclass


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
        if not (isinstance(self.rows, int) and not isinstance(self.rows, bool) and self.rows >= 1):
            raise ValueError(f"trial.rows must be an integer >= 1, got {self.rows!r}")
        for key in ("drive_speed", "drive_acceleration", "drive_jerk", "arrive_tolerance", "arrive_speed"):
            value = getattr(self, key)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"trial.{key} must be positive, got {value!r}")
        for key in ("arrive_timeout", "row_change_time"):
            value = getattr(self, key)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"trial.{key} must be >= 0, got {value!r}")
