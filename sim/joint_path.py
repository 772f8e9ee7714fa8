"""A TCP path in joint space: the shoulder angles along it and their path derivatives.

The delta's inverse kinematics is closed form (sim.robot), so a path of the TCP
(sim.paths) maps to joint space point by point: ``q = ik(p)``, and from the
path's own closed-form derivatives ``q' = J^-1 p'`` and ``q'' = J^-1 (p'' - J' q')``
(``J' q'`` by a forward difference along ``q'``). Time-optimal timing needs
exactly these (sim.topp, sim.topp_batch).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from safpick.sim.paths import TcpPath
from safpick.sim.robot import DeltaGeometry, ik, jacobian


@dataclass(frozen=True)
class PathSamples:
    """A path at sample points: shoulder angles and their path derivatives ``q``, ``q'``, ``q''``
    (..., 3), the Jacobians (..., 3, 3), and the TCP's path derivatives ``p'``, ``p''`` (..., 3)."""

    q: NDArray[np.float64]
    dq: NDArray[np.float64]
    ddq: NDArray[np.float64]
    jac: NDArray[np.float64]
    d_tcp: NDArray[np.float64]
    dd_tcp: NDArray[np.float64]

    def __getitem__(self, paths: NDArray) -> PathSamples:
        """The samples of some paths of a batch (a mask or indices on the first axis)."""
        return PathSamples(*(getattr(self, f.name)[paths] for f in dataclasses.fields(self)))


def joint_derivatives(
    geometry: DeltaGeometry, points: NDArray, d_points: NDArray, dd_points: NDArray
) -> PathSamples:
    """The path in joint space at TCP points and their path derivatives (..., 3): ``q = ik(p)``,
    ``q' = J^-1 p'``, ``q'' = J^-1 (p'' - J' q')``."""
    shape = points.shape
    points, d_points, dd_points = (v.reshape(-1, 3) for v in (points, d_points, dd_points))
    q, ok = ik(geometry, points)
    if not np.all(ok):
        bad = points[int(np.flatnonzero(~ok)[0])]
        raise ValueError(f"the motion passes an unreachable point {bad.round(4).tolist()}")
    jac = jacobian(geometry, q, points)  # the TCP is known: no forward kinematics
    dq = np.linalg.solve(jac, d_points[..., None])[..., 0]
    # J' q' by a forward difference along q' (the path moves the TCP by p' h there).
    step = 1e-6
    ahead = jacobian(geometry, q + step * dq, points + step * d_points)
    jdot_dq = ((ahead - jac) @ dq[..., None])[..., 0] / step
    ddq = np.linalg.solve(jac, (dd_points - jdot_dq)[..., None])[..., 0]
    return PathSamples(
        q.reshape(shape),
        dq.reshape(shape),
        ddq.reshape(shape),
        jac.reshape(*shape, 3),
        d_points.reshape(shape),
        dd_points.reshape(shape),
    )


@dataclass(frozen=True)
class JointPath:
    """A TCP path in joint space, exactly: closed-form IK of its points, and the path derivatives
    ``q' = J^-1 p'`` and ``q'' = J^-1 (p'' - J' q')``."""

    path: TcpPath
    geometry: DeltaGeometry

    def samples(self, s: ArrayLike) -> PathSamples:
        """The path at path parameters ``s`` (N,)."""
        s = np.asarray(s, dtype=np.float64).ravel()
        return joint_derivatives(self.geometry, self.path.at(s), self.path.at(s, 1), self.path.at(s, 2))
