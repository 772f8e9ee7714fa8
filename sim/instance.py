"""The sequencing problem at one chassis stop, as a :class:`planner.PickInstance`.

Points are the reachable heads at the stop in the arm frame (metres). Field
scenarios start and end at the arm's home pose (TCP at the top centre of the
workspace); the paper's scenarios are closed tours without home, as the paper
scores them (Tables 7-8).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from planner import PickInstance
from sim.field import Field, Stop, heads_in_arm_frame
from sim.scenario import Scenario


@dataclass(frozen=True)
class StopProblem:
    instance: PickInstance
    heads: NDArray[np.int64]
    """Field head index of each instance point."""
    stop: Stop


def home_tcp(scenario: Scenario) -> NDArray[np.float64]:
    return np.array([0.0, 0.0, scenario.robot.workspace_top])


def stop_problem(
    scenario: Scenario,
    field_: Field,
    stop: Stop,
    objective: str = "euclidean",
    with_home: bool | None = None,
    heads: NDArray[np.int64] | None = None,
    chassis_x: float | None = None,
) -> StopProblem:
    """The picks at ``stop``; ``with_home`` None means home for field scenarios only.

    A trial passes the ``heads`` still to pick (default: every reachable one) and
    the measured ``chassis_x`` (default: the stop's nominal position).
    """
    heads = np.asarray(stop.reachable if heads is None else heads, dtype=np.int64)
    if len(heads) == 0:
        raise ValueError(f"stop {stop.index} has no reachable heads to sequence")
    if with_home is None:
        with_home = scenario.paper_mapping is None
    x = stop.chassis_x if chassis_x is None else chassis_x
    points = heads_in_arm_frame(field_, x, scenario.chassis.mount_height)[heads]
    instance = PickInstance(
        points,
        home=home_tcp(scenario) if with_home else None,
        closed=True,
        objective=objective,
        name=f"{scenario.name}/stop{stop.index}",
    )
    return StopProblem(instance=instance, heads=heads, stop=stop)
