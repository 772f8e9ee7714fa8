"""A sweep's results in pandas: per-stop rows and per-run totals, typed.

safpick trial --out out/trial          # or any sweep folder
python examples/results_in_pandas.py out/trial
"""

import sys
from pathlib import Path

import pandas as pd

from sim.sweep import read_run_files

out = Path(sys.argv[1] if len(sys.argv) > 1 else "out/trial")
stops = pd.read_csv(out / "results.csv")
print(stops.groupby(["planner", "objective"])[["picking_time_s", "driving_time_s"]].sum())

files = read_run_files(out)
runs = pd.DataFrame(
    [
        {**vars(run.key), "executed_time_s": run.totals.executed_time_s, "picked": run.totals.picked}
        for run in files.records.values()
    ]
)
print(runs.sort_values(["scenario", "seed", "executed_time_s"]).to_string(index=False))
