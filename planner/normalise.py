"""The unit cube the learned planners see an instance in, without torch.

Nodes are shifted to the origin and scaled by their largest side, one scale for all axes so the
shape is kept, whatever the scenario's units: how the networks were trained (uniform points in
the unit cube, or the bench's field stops mapped the same way).
"""

from __future__ import annotations

import numpy as np


def unit_cube(coords: np.ndarray) -> np.ndarray:
    """(n, 3) nodes in the unit cube."""
    low = coords.min(axis=0)
    side = float((coords.max(axis=0) - low).max())
    return (coords - low) / (side if side > 0 else 1.0)


def unit_cube_batch(coords: np.ndarray) -> np.ndarray:
    """Each of (k, n, 3) instances in the unit cube, as :func:`unit_cube` maps one."""
    low = coords.min(axis=1, keepdims=True)
    side = (coords.max(axis=1, keepdims=True) - low).max(axis=2, keepdims=True)
    return (coords - low) / np.where(side > 0, side, 1.0)
