"""How much a planner's parameters ask of the machine, checked before it starts.

Each planner estimates the work its parameters mean on a problem of ``nodes`` cycle nodes
(:meth:`planner.base.CyclePlanner.work`): the memory it will hold at once and its running time,
from rates measured on the 2-core Xeon of benchmarks/README.md (benchmarks/bench_budget.py sets each
estimate against the measured time: the rates are chosen so that it errs low, towards accepting).
Work beyond the budgets below is refused with one line that says how big it would be, before
anything is allocated: an nsga2 population of 40 000 once asked for 12 GiB, and LKH at
``runs = 10**7`` would run for about 9 hours.

The budgets are fixed numbers, not this machine's free memory, so that whether a scenario is valid
does not depend on where it runs.
"""

from __future__ import annotations

from dataclasses import dataclass

MEMORY_BUDGET_BYTES = 8 * 2**30
"""The most memory one planning call may ask for: a third of the 24 GiB development machine."""
TIME_BUDGET_S = 3600.0
"""The longest one planning call may be expected to run: an hour for one stop's sequence is already
far past any field use (the shipped planners take milliseconds to seconds)."""


class WorkTooLarge(ValueError):
    """A planner's parameters ask for more than the budgets on this problem (the user's to change)."""


@dataclass(frozen=True)
class Work:
    """What a planning call is expected to need; ``what`` names the parameters that decide it."""

    seconds: float = 0.0
    """The running time expected on the reference machine (s), erring low."""
    bytes: float = 0.0
    """The memory held at once (bytes)."""
    what: str = ""


def check_work(planner: str, work: Work, nodes: int, smallest: bool = False) -> None:
    """Raise :class:`WorkTooLarge` naming the planner, the parameters and the size when ``work`` is
    over budget; ``smallest``: ``nodes`` is the smallest problem searched (the check before any)."""
    size = f"even on the smallest stop searched ({nodes} nodes)" if smallest else f"on {nodes} nodes"
    where = f"planner '{planner}': {work.what} {size}"
    if not work.bytes <= MEMORY_BUDGET_BYTES:
        raise WorkTooLarge(
            f"{where} would hold about {work.bytes / 2**30:.3g} GiB, "
            f"more than the {MEMORY_BUDGET_BYTES / 2**30:g} GiB budget: lower them"
        )
    if not work.seconds <= TIME_BUDGET_S:
        raise WorkTooLarge(
            f"{where} would run for at least {_duration(work.seconds)}, "
            f"more than the {_duration(TIME_BUDGET_S)} budget: lower them"
        )


def _duration(seconds: float) -> str:
    if seconds >= 86400 * 365:
        return f"{seconds / (86400 * 365):.3g} years"
    if seconds >= 86400:
        return f"{seconds / 86400:.3g} days"
    if seconds >= 3600:
        return f"{seconds / 3600:.3g} h"
    return f"{seconds / 60:.3g} min"
