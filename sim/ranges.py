"""A config table's numbers checked against their documented ranges, one message for all tables.

Each table keeps its own ``{key: (low, high, unit)}`` (the reasons for the ends beside them); keys
whose lower end is open (0 itself refused) are named apart. Comparisons only: NaN fails them, and a
huge integer compares where ``math.isfinite`` would overflow.
"""

from __future__ import annotations

from collections.abc import Mapping


def check_ranges(
    table: str, config: object, ranges: Mapping[str, tuple[float, float, str]], open_low: frozenset[str]
) -> None:
    """Raise ``ValueError("{table}.{key} must lie in [low, high] unit, got value")`` for the first
    attribute of ``config`` outside its range."""
    for key, (low, high, unit) in ranges.items():
        value = getattr(config, key)
        opened = key in open_low
        if not (low <= value <= high and not (opened and value <= 0)):
            bound = f"({low:g}, {high:g}]" if opened else f"[{low:g}, {high:g}]"
            unit = f" {unit}" if unit else ""
            raise ValueError(f"{table}.{key} must lie in {bound}{unit}, got {value!r}")
