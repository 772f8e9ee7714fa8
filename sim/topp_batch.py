"""TOPP-RA for many paths at once, in numpy: the drive timing's time-cost matrix.

The planners' time objective needs every pair of picks timed (1275 transfers
at n = 50); toppra takes about 15 ms a path. The same constraints
(sim.drive_limits) on a coarser grid, and TOPP-RA's two passes (Pham & Pham
2018: the backward pass of controllable sets, the greedy forward pass) written
out across all paths: each stage's feasible interval of ``x`` from its rows by
Fourier-Motzkin elimination of ``u``. On toppra's own grid it gives toppra's
timing to 1e-6; on its coarser grid, with the filter's fixed 20 ms added, it
stays within 2 % of the full timing per entry (tests/test_topp.py;
benchmarks/bench_timing.py).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from safpick.sim.drive_limits import (
    ArmTiming,
    ConstraintRows,
    constraint_rows,
    initial_scale,
    stuck,
    torque_bound,
)
from safpick.sim.joint_path import PathSamples, joint_derivatives
from safpick.sim.paths import TcpPath, sample_alike

MATRIX_LINE_SPACING = 0.015
MATRIX_BLEND_STEPS = 12
"""The batched timing of the time matrix: a line's grid steps at most this far apart (m), rounded up
to a multiple of 8 (so that paths fall into few batches), and so many steps on each blend."""


BIG = 1e30
"""Stands for an unbounded ``u`` or ``x`` in the batched passes (finite, so no inf - inf)."""


def _x_interval(a: NDArray, b: NDArray, c: NDArray) -> tuple[NDArray, NDArray]:
    """For rows ``a u + b x + c <= 0`` (..., R): the interval ``[low, high]`` of ``x`` for which some
    ``u`` meets every row (Fourier-Motzkin: each lower bound on ``u`` below each upper bound);
    ``low > high`` where none does."""
    eps = 1e-12
    upper, lower = a > eps, a < -eps
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        inverse = np.where(upper | lower, 1 / a, 0)
        slope, offset = -b * inverse, -c * inverse  # the bound on u is slope x + offset
    high, low, never = _pair_bounds(slope, offset, slope, offset, lower[..., :, None] & upper[..., None, :])
    level = ~(upper | lower)  # rows without u: b x + c <= 0
    with np.errstate(divide="ignore", invalid="ignore"):
        high = np.minimum(high, np.min(np.where(level & (b > eps), -c / b, BIG), axis=-1))
        low = np.maximum(low, np.max(np.where(level & (b < -eps), -c / b, -BIG), axis=-1))
    never |= np.any(level & (np.abs(b) <= eps) & (c > 1e-9), axis=-1)
    return np.where(never, -BIG, low), np.where(never, -BIG, high)


def _pair_bounds(
    slope_low: NDArray, offset_low: NDArray, slope_up: NDArray, offset_up: NDArray, pair: NDArray | None
) -> tuple[NDArray, NDArray, NDArray]:
    """Bounds on ``x`` from each lower bound ``slope_low x + offset_low`` on ``u`` (..., L) lying below
    each upper one (..., U): ``(high, low, never)`` over the pairs ``pair`` (..., L, U), all if None."""
    eps = 1e-12
    k = slope_low[..., :, None] - slope_up[..., None, :]
    m = offset_low[..., :, None] - offset_up[..., None, :]
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        bound = -m / k
    positive, negative = k > eps, k < -eps
    if pair is not None:
        positive, negative = positive & pair, negative & pair
    high = np.min(np.where(positive, bound, BIG), axis=(-2, -1))
    low = np.max(np.where(negative, bound, -BIG), axis=(-2, -1))
    flat = ~(positive | negative) if pair is None else pair & ~(positive | negative)
    never = np.any(flat & (m > 1e-9), axis=(-2, -1))
    return high, low, never


def _x_interval_paired(a: NDArray, b: NDArray, c: NDArray) -> tuple[NDArray, NDArray]:
    """:func:`_x_interval` for rows that come in pairs, the second half of the rows' last axis
    pairing with the first (a limit from above and from below), plus a last pair of rows:
    where each pair has one row bounding ``u`` from above and one from below, only those pairs'
    crossings are formed (a quarter of all); anywhere else falls back to all pairs."""
    half = a.shape[-1] // 2
    first, second = slice(0, half), slice(half, None)
    swap = a[..., second] > a[..., first]  # make the first of each pair the upper one
    a_up = np.where(swap, a[..., second], a[..., first])
    a_low = np.where(swap, a[..., first], a[..., second])
    regular = np.all(a_up > 1e-12, axis=-1) & np.all(a_low < -1e-12, axis=-1)
    low, high = np.empty(a.shape[:-1]), np.empty(a.shape[:-1])
    if (~regular).any():
        low[~regular], high[~regular] = _x_interval(a[~regular], b[~regular], c[~regular])
    if regular.any():
        pick = lambda v, upper: np.where(swap == upper, v[..., second], v[..., first])[regular]  # noqa: E731
        a_up, a_low = a_up[regular], a_low[regular]
        high_r, low_r, never = _pair_bounds(
            -pick(b, False) / a_low,
            -pick(c, False) / a_low,
            -pick(b, True) / a_up,
            -pick(c, True) / a_up,
            None,
        )
        low[regular] = np.where(never, -BIG, low_r)
        high[regular] = np.where(never, -BIG, high_r)
    return low, high


def _with_pair(rows: NDArray, up: NDArray, down: NDArray) -> NDArray:
    """Rows (P, 2R) in two paired halves with one more pair appended: ``up`` to the first, ``down``
    to the second."""
    half = rows.shape[-1] // 2
    return np.concatenate([rows[:, :half], up, rows[:, half:], down], axis=1)


def parameterise_batch(rows: ConstraintRows, ds: NDArray[np.float64]) -> NDArray[np.float64]:
    """TOPP-RA's two passes (interpolation scheme, as toppra is run here) across a batch of paths
    on their grids: ``x = sdot^2`` (P, N), rest to rest; NaN rows where a path has no feasible
    timing. ``ds`` (P, N-1) are the grid steps."""
    a, b, c = rows.stages(ds)
    paths, points = rows.x_max.shape
    ones, zeros = np.ones(paths), np.zeros(paths)
    high = np.zeros((paths, points))  # controllable sets [0, high]; rest at the end
    for i in range(points - 2, -1, -1):
        # Also: the next x = x + 2 ds u lies in the next set (a pair of rows, one per half); and
        # 0 <= x <= x_max.
        two_ds = 2 * ds[:, i, None]
        low_i, high_i = _x_interval_paired(
            _with_pair(a[:, i], two_ds, -two_ds),
            _with_pair(b[:, i], ones[:, None], -ones[:, None]),
            _with_pair(c[:, i], -high[:, i + 1, None], zeros[:, None]),
        )
        high_i = np.minimum(high_i, rows.x_max[:, i])
        high[:, i] = np.where(
            np.maximum(low_i, 0.0) <= high_i * (1 + 1e-5) + 1e-9, np.maximum(high_i, 0.0), np.nan
        )
    x = np.zeros((paths, points))
    for i in range(points - 1):  # greedy forward: the largest next x the stage allows
        upper = a[:, i] > 1e-12
        with np.errstate(divide="ignore", invalid="ignore"):
            u_bounds = np.where(upper, -(b[:, i] * x[:, i, None] + c[:, i]) / a[:, i], BIG)
        x[:, i + 1] = np.clip(x[:, i] + 2 * ds[:, i] * np.min(u_bounds, axis=1), 0.0, high[:, i + 1])
    return np.where(np.isnan(high).any(axis=1)[:, None], np.nan, x)


def batch_durations(
    paths: list[TcpPath], arm: ArmTiming, path_speed: float | None = None
) -> NDArray[np.float64]:
    """Time-optimal, filtered rest-to-rest durations (s) of many paths at once (module docstring):
    TOPP-RA on a coarser grid (``MATRIX_LINE_SPACING``, ``MATRIX_BLEND_STEPS``), plus the filter's
    ``arm.filter_time``. Paths whose pieces get the same steps are timed together."""
    durations = np.zeros(len(paths))
    groups: dict[tuple[int, ...], list[int]] = {}
    for k, path in enumerate(paths):
        if path.span > 0:
            steps = tuple(
                8 * max(1, int(np.ceil(p.span / MATRIX_LINE_SPACING / 8)))
                if len(p.control) == 2
                else MATRIX_BLEND_STEPS
                for p in path.pieces
            )
            groups.setdefault(steps, []).append(k)
    for steps, members in groups.items():
        grid, points, d_points, dd_points = sample_alike([paths[k] for k in members], steps)
        found = joint_derivatives(arm.geometry, points, d_points, dd_points)
        ds = np.diff(grid, axis=1)
        scale = np.stack([initial_scale(paths[k], grid[row]) for row, k in enumerate(members)])
        root = np.sqrt(_batch_speeds_squared(arm, found, grid, path_speed, scale))
        with np.errstate(divide="ignore", invalid="ignore"):
            durations[members] = np.sum(2 * ds / (root[:, 1:] + root[:, :-1]), axis=1) + arm.filter_time
    return durations


def _batch_speeds_squared(
    arm: ArmTiming, found: PathSamples, grid: NDArray, path_speed: float | None, scale: NDArray
) -> NDArray[np.float64]:
    """``x = sdot^2`` (P, N) with the envelope linearised as :func:`_timed_speeds` does it, path by
    path: at the largest speed, else a fifth of it, then at the speeds found where torque is near."""
    ds = np.diff(grid, axis=1)
    rows = constraint_rows(arm, found, path_speed, scale)
    x = parameterise_batch(rows, ds)
    failed = stuck(x)
    tangent = np.where(failed[:, None], rows.x_max / 25, rows.x_max)
    if failed.any():
        x[failed] = parameterise_batch(
            constraint_rows(arm, found, path_speed, scale, tangent)[failed], ds[failed]
        )
    near = ~stuck(x)
    used = constraint_rows(arm, found, path_speed, scale, tangent) if failed.any() else rows
    near[near] = torque_bound(used[near], x[near], ds[near])
    if near.any():
        tangent = np.maximum(x, 1e-6 * rows.x_max)
        refined = parameterise_batch(constraint_rows(arm, found, path_speed, scale, tangent)[near], ds[near])
        ok = ~stuck(refined)
        rows_near = np.flatnonzero(near)
        x[rows_near[ok]] = refined[ok]
    return x
