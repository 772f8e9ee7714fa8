"""The seed paper's pointer network: model, critics, pruning, training, inference.

This package's ``__init__`` imports no torch, so ``import planner.ptrnet`` stays
cheap for code (the sweep's workers) that only needs :func:`limit_threads`.
"""

from __future__ import annotations

import sys


def limit_threads(n: int) -> None:
    """Give torch ``n`` intra-op threads if torch is already loaded; never import it for this.

    Importing torch costs seconds and memory, which a caller that runs no
    pointer network (a sweep worker planning with LKH) should not pay.
    """
    torch = sys.modules.get("torch")
    if torch is not None:
        torch.set_num_threads(n)
