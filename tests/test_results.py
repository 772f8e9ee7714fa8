"""Run records: what a run file holds reads back as the same typed record; damage is named."""

from __future__ import annotations

import dataclasses
import json

import pytest

from sim import sweep
from sim.results import HeadStatus, PickOutcome, RecordError, RunRecord


@pytest.fixture(scope="module")
def record() -> RunRecord:
    spec = sweep.expand(
        ["field-yuhong1"], [sweep.PlannerSpec("nearest-neighbour")], ["euclidean"], [0], row_length=0.5
    )[0]
    return sweep.run_one(spec).record


def test_a_run_record_survives_its_json_file(record):
    text = json.dumps(record.to_json(), indent=1, sort_keys=True)  # as sweep writes run files
    again = RunRecord.from_json(json.loads(text))
    assert again == record
    assert again.physics() == record.physics()
    assert all(isinstance(h.status, HeadStatus) for h in again.heads)
    assert again.totals.picked == sum(s.picked for s in again.stops) > 0


def test_physics_and_clock_are_kept_apart(record):
    data = record.to_json()
    assert "planning_time_s" not in data["physics"]["stops"][0]
    assert "planning_time_s" not in data["physics"]["totals"]
    assert [s["planning_time_s"] for s in data["clock"]["stops"]] == [s.planning_time_s for s in record.stops]


@pytest.mark.parametrize(
    "damage",
    [
        lambda d: d.pop("physics"),
        lambda d: d["physics"]["stops"][0].pop("picked"),
        lambda d: d["physics"]["heads"][0].update(status="eaten"),
        lambda d: d["physics"]["totals"].update(picked=None),  # valid JSON, wrong type
        lambda d: d["physics"]["stops"][0].update(chassis_x="0.25"),
        lambda d: d["key"].update(seed=True),
        lambda d: d["clock"]["stops"].append({"planning_time_s": 0.0}),  # more clock rows than stops
        lambda d: d.update(key=[1, 2]),
    ],
)
def test_a_damaged_record_is_refused_with_what_is_wrong(record, damage):
    data = json.loads(json.dumps(record.to_json()))
    damage(data)
    with pytest.raises(RecordError, match="not a run record"):
        RunRecord.from_json(data)


def test_outcomes_read_as_the_text_reports_show():
    assert str(PickOutcome.NOT_SETTLED) == "did not settle within tolerance"
    assert json.dumps([PickOutcome.PICKED, HeadStatus.UNREACHABLE]) == '["picked", "unreachable"]'
    assert PickOutcome("left tolerance during dwell") is PickOutcome.LEFT_TOLERANCE


def test_a_record_is_immutable(record):
    with pytest.raises(dataclasses.FrozenInstanceError):
        record.totals.picked = 0  # type: ignore[misc]
    assert isinstance(record.stops, tuple) and isinstance(record.heads, tuple)
    with pytest.raises(dataclasses.FrozenInstanceError):
        record.stops[0].picked = 0  # type: ignore[misc]


def test_heads_are_keyed_by_row_and_head(record):
    accounts = record.accounts
    assert len(accounts) == len(record.heads)
    for (row, head), account in accounts.items():
        assert (account.row, account.head) == (row, head)


def test_a_file_from_before_pick_outcomes_were_stored_still_reads(record):
    data = json.loads(json.dumps(record.to_json()))
    for head in data["physics"]["heads"]:
        del head["outcome"]
    old = RunRecord.from_json(data)
    assert all(h.outcome is None for h in old.heads)
    assert old.stops == record.stops and old.totals == record.totals
