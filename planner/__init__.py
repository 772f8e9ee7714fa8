"""safpick planners: pick-sequencing solvers on points and cost matrices (no MuJoCo here).

import planner
result = planner.get("lkh").solve(planner.PickInstance(points), seed=0)
"""

from planner.registry import available, describe, get, parameters, register
from planner.types import PickInstance, PlanResult, ProgressCallback, Tour

__all__ = [
    "PickInstance",
    "PlanResult",
    "ProgressCallback",
    "Tour",
    "available",
    "describe",
    "get",
    "parameters",
    "register",
]
