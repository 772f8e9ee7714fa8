"""Write scenarios/paper-{25,31,43}.toml from the seed paper's Tables 1-3.

    python scenarios/make_paper_scenarios.py tests/data/paper_instances.json

The points are kept in the paper's normalised units (``frame = "unit_cube"``);
sim.field.UnitCubeMapping places them in the workspace at load time, so the
files hold the published numbers exactly.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent

TEMPLATE = """# The seed paper's Table {table}: {n} safflower heads located by the field robot's
# stereo camera, each axis normalised to [0, 1] (DEMA-3D TSP, section 1.1.2).
# Mapped into the arm's workspace by sim.field.UnitCubeMapping: 0.30 m per unit on
# every axis, centred on the workspace cylinder, so a length in metres divided by
# 0.30 is the paper's length (squared lengths: divided by 0.09).

[scenario]
name = "paper-{n}"
description = "Seed paper Table {table}: {n} heads, normalised coordinates mapped into the workspace"
seed = 0

[field]
kind = "explicit"
frame = "unit_cube"
mapping_scale = 0.30
points = [
{points}
]
"""


def main(path: str) -> None:
    data = json.loads(Path(path).read_text())
    for table, n in ((1, "25"), (2, "31"), (3, "43")):
        rows = "\n".join(
            f"  [{x:.5f}, {y:.5f}, {z:.5f}],  # {i + 1}" for i, (x, y, z) in enumerate(data["instances"][n])
        )
        out = HERE / f"paper-{n}.toml"
        out.write_text(TEMPLATE.format(table=table, n=n, points=rows))
        print(f"wrote {out.relative_to(HERE.parent)}")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else str(HERE.parent / "tests/data/paper_instances.json"))
