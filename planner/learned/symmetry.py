"""The 48 symmetries of the cube: what leaves a tour's Euclidean length unchanged.

Points normalised to the unit cube (``planner.normalise.unit_cube``) stay in it under every permutation of the
three axes (6) combined with a reflection ``x -> 1 - x`` of any subset of them (8): the cube's full
symmetry group, 48 elements, each an isometry, so a tour over the copied points is as long as over
the originals. A learned planner sees each copy as a new instance: decoding several and keeping the
best tour is the augmentation of Kwon et al. (POMO, 2020) in 3D, where the plane's 8 become 48.
"""

from __future__ import annotations

import itertools

import torch

CUBE_SYMMETRIES: tuple[tuple[tuple[int, int, int], tuple[bool, bool, bool]], ...] = tuple(
    (axes, flips)
    for axes in itertools.permutations(range(3))
    for flips in itertools.product((False, True), repeat=3)
)
"""(axis order, reflected axes) of each symmetry; the identity first."""

UPRIGHT_SYMMETRIES = tuple(
    i for i, (axes, flips) in enumerate(CUBE_SYMMETRIES) if axes[2] == 2 and not flips[2]
)
"""Indices into CUBE_SYMMETRIES of the 8 that keep z where it is (the identity first): x and y
reflected or swapped. A field's vertical is not a symmetry (gravity, the arm above the crop)."""


def apply_symmetry(points: torch.Tensor, index: int) -> torch.Tensor:
    """Unit-cube ``points`` (..., 3) under CUBE_SYMMETRIES[index]: the axes reordered, then the
    reflected ones taken to ``1 - x``."""
    axes, flips = CUBE_SYMMETRIES[index]
    copy = points[..., list(axes)]
    return torch.where(torch.tensor(flips), 1.0 - copy, copy)


def symmetric_copies(points: torch.Tensor, count: int, group: tuple[int, ...] | None = None) -> torch.Tensor:
    """The first ``count`` symmetric copies of unit-cube ``points`` (N, 3): (count, N, 3), of the
    cube's 48 in order, or of ``group`` (indices into CUBE_SYMMETRIES, the identity first)."""
    group = tuple(range(len(CUBE_SYMMETRIES))) if group is None else group
    if not 1 <= count <= len(group):
        raise ValueError(f"symmetries must lie in 1..{len(group)}, got {count!r}")
    return torch.stack([apply_symmetry(points, index) for index in group[:count]])
