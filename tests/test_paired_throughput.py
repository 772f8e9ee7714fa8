"""benchmarks/paired_throughput.py: planners paired with a reference by field, from a trial's runs.csv."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pandas as pd
import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "benchmarks" / "paired_throughput.py"
_spec = importlib.util.spec_from_file_location("paired_throughput", SCRIPT)
paired_throughput = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(paired_throughput)


def _runs(rows: list[tuple]) -> pd.DataFrame:
    columns = ["planner", "planner_params", "seed", "picked", "executed_time_s", "completed"]
    runs = pd.DataFrame(rows, columns=columns)
    runs.insert(0, "scenario", "field-a")
    runs.insert(3, "objective", "euclidean")
    runs["heads_per_hour"] = runs.picked / runs.executed_time_s * 3600
    return runs


def _write(tmp_path: Path, runs: pd.DataFrame) -> Path:
    runs.to_csv(tmp_path / "runs.csv", index=False)
    return tmp_path


def test_pairs_by_field_whatever_the_row_order_and_keeps_settings_apart(tmp_path, capsys):
    rows = []
    for seed in range(4):
        rows.append(("lkh", "{}", seed, 80 + seed, 500.0, True))
        rows.append(("pomo-field", "{}", seed, 82 + seed, 510.0 + seed, True))
        rows.append(("pomo-field", '{"symmetries": 4}', seed, 79 + seed, 490.0, True))
    runs = _runs(rows[::-1])  # the reference last and the seeds reversed: pairing is by seed
    assert paired_throughput.main([str(_write(tmp_path, runs))]) == 0
    result = json.loads((tmp_path / "paired_throughput.json").read_text())
    by_planner = {r["planner"]: r for r in result["rows"]}
    assert set(by_planner) == {"pomo-field", "pomo-field[symmetries=4]"}
    assert by_planner["pomo-field"]["picked"]["mean"] == pytest.approx(2.0)
    assert by_planner["pomo-field"]["executed_time_s"]["mean"] == pytest.approx(11.5)
    assert by_planner["pomo-field[symmetries=4]"]["picked"]["mean"] == pytest.approx(-1.0)
    assert by_planner["pomo-field"]["fields"] == 4
    assert "pomo-field[symmetries=4]" in capsys.readouterr().out


def test_a_field_some_run_did_not_complete_is_left_out_for_every_planner(tmp_path):
    rows = [("lkh", "{}", s, 80, 500.0, True) for s in range(4)]
    rows += [("ptrnet", "{}", s, 80 + s, 500.0, s != 3) for s in range(4)]
    assert paired_throughput.main([str(_write(tmp_path, _runs(rows)))]) == 0
    (row,) = json.loads((tmp_path / "paired_throughput.json").read_text())["rows"]
    assert row["fields"] == 3 and row["picked"]["mean"] == pytest.approx(1.0)


@pytest.mark.parametrize(
    "damage, message",
    [
        (lambda runs: runs.drop(columns="heads_per_hour"), "no column heads_per_hour"),
        (lambda runs: runs.assign(picked="many"), "column picked holds a value that is not a number"),
        (lambda runs: pd.concat([runs, runs.iloc[:1]]), "lkh on field-a / euclidean seed 0 is there twice"),
        (lambda runs: runs[runs.planner != "lkh"], "no 'lkh' runs on field-a / euclidean"),
        (lambda runs: runs[(runs.planner == "lkh") | (runs.seed == 0)], "shares 1 field(s) with lkh"),
    ],
)
def test_a_table_it_cannot_pair_is_one_line_naming_the_file(damage, message, tmp_path, capsys):
    rows = [(p, "{}", s, 80, 500.0 + s, True) for p in ("lkh", "ptrnet") for s in range(3)]
    folder = _write(tmp_path, damage(_runs(rows)))
    assert paired_throughput.main([str(folder)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(folder / "runs.csv") in err[0] and message in err[0]
    assert not (folder / "paired_throughput.json").exists()


def test_an_empty_or_missing_table_is_one_line(tmp_path, capsys):
    assert paired_throughput.main([str(tmp_path)]) == 2
    (tmp_path / "runs.csv").write_text("")
    assert paired_throughput.main([str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and "no such file" in err[0] and "not a readable runs table" in err[1]
