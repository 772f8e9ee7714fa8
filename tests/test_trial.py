"""Field trials and sweeps: head accounting, determinism across workers and Ray, resume, retries, errors."""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import io
import json
import math
import os
import signal
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from pinned import rigid_file

from safpick.sim import report, summary, sweep, tables
from safpick.sim.camera import PerceptionConfig
from safpick.sim.cli import main
from safpick.sim.crop import CropConfig
from safpick.sim.results import HeadStatus, PickOutcome, StopKey
from safpick.sim.scenario import load
from safpick.sim.shipped import SCENARIO_DIR
from safpick.sim.trial import run_trial

SHORT = 0.8  # m of row: two stops that overlap, so some heads are in reach twice


def short_scenario(
    length: float = SHORT, seed: int = 0, crop: str = "rigid", perception: str = "ground_truth"
):
    """The default scenario on a short row; the rigid crop and the ground truth unless asked (the
    machinery under test depends on neither, and the compliant crop costs several times the physics)."""
    sc = dataclasses.replace(
        load("field-yuhong1").with_seed(seed),
        crop=CropConfig(kind=crop),
        perception=PerceptionConfig(kind=perception),
    )
    return dataclasses.replace(sc, field=dataclasses.replace(sc.field, row_length=length))


def test_a_short_row_picks_every_reachable_head_once_and_explains_the_rest():
    sc = short_scenario()
    result = run_trial(sc, "nearest-neighbour", seed=0, record=True)
    from safpick.sim.cell import make_field, make_stops

    field_ = make_field(sc)
    stops = make_stops(sc, field_)
    assert len(result.stops) == len(stops) == 2
    reachable = {int(h) for s in stops for h in s.reachable}
    overlap = set(map(int, stops[0].reachable)) & set(map(int, stops[1].reachable))
    assert overlap, "the test needs heads in reach at both stops"
    picks = Counter(p.head for run in result.replays for p in run.execution.picks if p.picked)
    assert set(picks) == reachable and set(picks.values()) == {1}
    # Every head of the row is accounted for exactly once.
    worked = set(map(int, field_.worked_row_heads()))
    assert {k.head for k in result.heads} == worked and {k.row for k in result.heads} == {0}
    assert all(key == account.key for key, account in result.heads.items())
    status = Counter(h.status for h in result.heads.values())
    assert status[HeadStatus.PICKED] == len(reachable) and status[HeadStatus.MISSED] == 0
    for h in result.heads.values():
        if h.status is HeadStatus.UNREACHABLE:
            assert h.head not in reachable and h.reason and h.outcome is None
        else:
            assert h.outcome is PickOutcome.PICKED and h.reason == "picked"
    totals = result.totals()
    assert totals.picked == sum(s.picked for s in result.stops) == len(reachable)
    assert totals.executed_time_s == pytest.approx(totals.picking_time_s + totals.driving_time_s)
    assert totals.heads_per_hour == pytest.approx(3600 * totals.picked / totals.executed_time_s)
    # Each stop starts when the one before it ended, on the trial's clock.
    assert result.stop_start_s[result.stops[0].key] == 0.0
    assert result.stop_start_s[result.stops[1].key] == pytest.approx(result.stops[0].picking_time_s)
    assert result.end_time_s == pytest.approx(totals.executed_time_s)
    # The chassis really drove: the second stop needed time, and picking started where it settled.
    assert result.stops[0].driving_time_s == 0 and result.stops[1].driving_time_s > 1.0
    assert abs(result.stops[1].chassis_x - stops[1].chassis_x) <= sc.trial.arrive_tolerance
    # Picking time is the picks' alone: the motion model predicts it within 2% at every stop.
    for stop in result.stops:
        assert abs(stop.picking_time_s / stop.predicted_time_s - 1) <= 0.02


def test_two_rows_are_two_fields_and_the_turn_counts_as_driving():
    sc = short_scenario(0.5)
    sc = dataclasses.replace(sc, trial=dataclasses.replace(sc.trial, rows=2))
    result = run_trial(sc, "nearest-neighbour", seed=0)
    assert [s.row for s in result.stops] == [0, 1]
    rows = Counter(h.row for h in result.heads.values())
    assert set(rows) == {0, 1}
    first, second = result.fields
    assert first.n_heads != second.n_heads or not np.allclose(first.head_positions, second.head_positions)
    assert result.stops[1].tour_length_m != result.stops[0].tour_length_m
    totals = result.totals()
    drive = sum(s.driving_time_s for s in result.stops)
    assert totals.driving_time_s == pytest.approx(drive + sc.trial.row_change_time)
    # The second row starts after the first row's stop and the headland turn.
    assert result.stop_start_s[StopKey(1, 0)] == pytest.approx(
        result.stops[0].driving_time_s + result.stops[0].picking_time_s + sc.trial.row_change_time
    )


def _specs(planners=("nearest-neighbour", "2-opt"), seeds=(0, 1)):
    # Two stops per run, so the drive and the state carried between stops are compared too.
    return sweep.expand(
        [rigid_file()], [sweep.PlannerSpec(p) for p in planners], ["euclidean"], seeds, row_length=SHORT
    )


def _csv(records) -> str:
    return report.to_csv(tables.stop_rows(records), tables.STOP_COLUMNS)


def _first_stage_csv(records) -> str:
    """results.csv as the first stage wrote it: the planner's label, unrounded floats in their
    shortest exact form, the stop's physics fields by their own names. What the golden file holds."""
    buffer = io.StringIO()
    columns = GOLDEN.read_text().splitlines()[0].split(",")  # the first stage's, no later ones
    rows = [
        {
            **{k: getattr(r.key, k) for k in ("planner", "objective", "seed")},
            "scenario": Path(r.key.scenario).stem,
            **stop.physics(),
        }
        for r in records
        for stop in r.stops
    ]
    rows = [{k: row[k] for k in columns} for row in rows]
    writer = csv.DictWriter(buffer, fieldnames=list(rows[0]), lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: repr(v) if isinstance(v, float) else v for k, v in row.items()})
    return buffer.getvalue()


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The small sweep run straight through in this process."""
    out = tmp_path_factory.mktemp("reference")
    return _csv(sweep.run_sweep(_specs(), out, workers=1))


def test_two_workers_give_the_same_results(reference, tmp_path):
    assert _csv(sweep.run_sweep(_specs(), tmp_path, workers=2)) == reference


def test_a_local_ray_instance_gives_the_same_results(reference, tmp_path):
    assert _csv(sweep.run_sweep(_specs(), tmp_path, ray_address="local")) == reference


class _Stop(Exception):
    pass


def test_a_stopped_sweep_resumes_without_redoing_runs(reference, tmp_path):
    calls = []

    def counting(spec, replay_dir):
        calls.append(spec.run_id)
        return sweep.run_one(spec, replay_dir)

    def stop_after_two(spec, record, resumed):
        if len(calls) == 2:
            raise _Stop

    with pytest.raises(_Stop):
        sweep.run_sweep(_specs(), tmp_path, workers=1, on_done=stop_after_two, runner=counting)
    assert len(list((tmp_path / "runs").glob("*.json"))) == 2
    first = list(calls)
    records = sweep.run_sweep(_specs(), tmp_path, workers=1, runner=counting)
    assert calls[2:] == [s.run_id for s in _specs() if s.run_id not in first]
    assert _csv(records) == reference


def dying_runner(spec, replay_dir):
    """Kills its worker process the first time it sees each seed-1 run (marker files remember)."""
    marker = Path(os.environ["SAFPICK_TEST_MARKERS"]) / spec.run_id
    if spec.seed == 1 and not marker.exists():
        marker.touch()
        os._exit(17)
    return sweep.run_one(spec, replay_dir)


def test_a_run_whose_worker_dies_is_retried_and_nothing_is_lost_or_doubled(reference, tmp_path, monkeypatch):
    markers = tmp_path / "markers"
    markers.mkdir()
    monkeypatch.setenv("SAFPICK_TEST_MARKERS", str(markers))
    out = tmp_path / "out"
    finished = Counter()
    records = sweep.run_sweep(
        _specs(),
        out,
        workers=2,
        runner=dying_runner,
        on_done=lambda spec, r, resumed: finished.update([spec.run_id]),
    )
    assert len(list(markers.iterdir())) == 2  # both seed-1 runs killed a worker once
    assert finished == Counter(s.run_id for s in _specs())  # each run finished exactly once
    assert sorted(p.stem for p in (out / "runs").glob("*.json")) == sorted(s.run_id for s in _specs())
    assert _csv(records) == reference


def always_dying_runner(spec, replay_dir):
    os._exit(17)


def test_a_run_that_always_kills_its_worker_stops_the_sweep_by_name(tmp_path):
    with pytest.raises(sweep.SweepError, match="worker died"):
        sweep.run_sweep(_specs(seeds=(0,)), tmp_path, workers=2, runner=always_dying_runner)


def invalid_input_runner(spec, replay):
    from safpick.sim.replanning import PlannerError

    raise PlannerError("planner 'x': parameters over budget")


def buggy_runner(spec, replay):
    raise KeyError("a bug")


def numpy_bug_runner(spec, replay):
    raise ValueError("operands could not be broadcast together")  # numpy's: a bug, not the user's


@pytest.mark.parametrize("workers", [1, 2])
def test_a_run_raising_on_its_input_is_the_users_error_a_bug_is_not(tmp_path, workers):
    with pytest.raises(sweep.SweepError, match="failed: PlannerError: planner 'x'"):
        sweep.run_sweep(_specs(seeds=(0,)), tmp_path / "a", workers=workers, runner=invalid_input_runner)
    for runner, name in ((buggy_runner, "KeyError"), (numpy_bug_runner, "ValueError")):
        with pytest.raises(sweep.RunCrashed, match=f"failed: {name}") as caught:
            sweep.run_sweep(_specs(seeds=(0,)), tmp_path / name, workers=workers, runner=runner)
        # The report keeps the run's own exception (from the worker, with its traceback).
        assert type(caught.value.__cause__).__name__ == name


def test_a_bug_in_a_run_is_an_internal_error_with_a_report(tmp_path, monkeypatch, capsys):
    real = sweep.run_sweep
    monkeypatch.setattr(sweep, "run_sweep", lambda *a, **k: real(*a, **{**k, "runner": buggy_runner}))
    args = ["trial", rigid_file(), "--planners", "nearest-neighbour", "--n-seeds", "1", "--workers", "1"]
    assert main([*args, "--row-length", "0.5", "--out", str(tmp_path / "t")]) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith("safpick: internal error: RunCrashed: run ") and "KeyError" in err
    report = Path(err.rsplit("full report in ", 1)[1].split()[0])
    assert "KeyError: 'a bug'" in report.read_text()


def test_runs_done_when_ctrl_c_arrives_are_kept(tmp_path, monkeypatch):
    """Ctrl-C lands while the pool waits, after both runs have finished but before the sweep saw
    them (injected): both are written, so a resume redoes neither."""
    import concurrent.futures

    real_wait = concurrent.futures.wait

    def interrupted_wait(futures, return_when=None):
        real_wait(futures, return_when=concurrent.futures.ALL_COMPLETED)
        raise KeyboardInterrupt

    monkeypatch.setattr(concurrent.futures, "wait", interrupted_wait)
    specs = _specs(planners=("nearest-neighbour",), seeds=(0, 1))
    with pytest.raises(KeyboardInterrupt):
        sweep.run_sweep(specs, tmp_path, workers=2)
    assert sorted(sweep.finished_runs(tmp_path)) == sorted(s.run_id for s in specs)


def terminated_runner(spec, replay):
    os.kill(os.getpid(), signal.SIGTERM)  # looks like the pool's own shutdown: no run is charged


def test_a_pool_that_keeps_breaking_without_finishing_a_run_stops_the_sweep(tmp_path):
    with pytest.raises(sweep.SweepError, match="broke 4 times in a row"):
        sweep.run_sweep(_specs(seeds=(0,)), tmp_path, workers=2, runner=terminated_runner)


def test_trial_command_writes_the_report_and_replays(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("PATH", str(Path(sys.executable).parent) + ":" + os.environ["PATH"])
    out = tmp_path / "trial"
    args = [
        "trial",
        "--planners",
        "nearest-neighbour,2-opt",
        "--objectives",
        "euclidean,time",
        "--n-seeds",
        "2",
    ]
    args += ["--row-length", "0.5", "--workers", "1", "--out", str(out), "--replays", "all"]
    assert main(args) == 0
    printed = capsys.readouterr().out
    assert "Time-aware against length-optimal" in printed and "| 2-opt |" in printed
    written = ("results.csv", "runs.csv", "timings.csv", "results.parquet", "runs.parquet", "timings.parquet")
    for name in (*written, "results.json", "summary.md", "executed_time.png"):
        assert (out / name).stat().st_size > 0, name
    payload = json.loads((out / "results.json").read_text())
    assert len(payload["runs"]) == 8
    rows = (out / "results.csv").read_text().splitlines()
    assert rows[0].startswith("scenario,planner,planner_params,objective,seed,row,stop,")
    assert len(rows) == 1 + 8  # one stop per run on half a metre of row
    replays = sorted((out / "replays").glob("*.rrd"))
    assert len(replays) == 8
    verify = subprocess.run(
        ["rerun", "rrd", "verify", str(replays[0])], capture_output=True, text=True, timeout=120
    )
    assert verify.returncode == 0, verify.stderr
    assert not list(out.rglob(".*.tmp"))
    # The same command again resumes every run; by default it replays the fastest planner's first run.
    for replay in replays:
        replay.unlink()
    assert main(args[:-2]) == 0
    captured = capsys.readouterr()
    assert "resumed   8 run(s)" in captured.out
    assert "differs" not in captured.err  # the replay's re-run reproduced the sweep's run
    assert len(list((out / "replays").glob("*.rrd"))) == 1


@pytest.mark.parametrize(
    ("args", "fragment"),
    [
        (["--planners", "lkh,nope"], "unknown planner 'nope'"),
        (["--planners", "aco[ants=0]"], "planner aco[ants=0]:"),
        (["missing-scenario.toml"], "missing-scenario.toml"),
        (["--n-seeds", "0"], "--n-seeds must be >= 1"),
        (["--objectives", "euclidean,fast"], "unknown objective 'fast'"),
        (["paper-25"], "fixed head list"),
        (["--planners", "lkh,lkh[]"], "listed twice"),
        (["field-yuhong1", "field-yuhong1"], "listed twice"),
        (["--ray", "bogus"], "--ray bogus: give 'local', 'auto', HOST:PORT or ray://HOST:PORT"),
        (["--ray", "127.0.0.1:1"], "--ray 127.0.0.1:1: no Ray cluster answers there"),  # Ray hung here
        (["--ray", "ray://127.0.0.1:1"], "no Ray cluster answers there"),
        (["--ray", "10.0.0.1:99999"], "give 'local', 'auto'"),
    ],
)
def test_bad_trial_input_is_one_line_before_any_work(args, fragment, tmp_path, capsys):
    out = tmp_path / "never"
    assert main(["trial", *args, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert fragment in err and len(err.splitlines()) == 1
    assert not out.exists()


def test_planner_specs_parse_parameters_and_label_runs():
    spec = sweep.parse_planner("ac-rl-ptrnet[polish=true,samples=16, decode=sample]")
    assert spec.params == {"polish": True, "samples": 16, "decode": "sample"}
    assert spec.label == "ac-rl-ptrnet[decode=sample,polish=true,samples=16]"
    with pytest.raises(ValueError, match="key=value"):
        sweep.parse_planner("aco[ants]")
    ids = {s.run_id for s in sweep.expand(["field-yuhong1"], [spec], ["time"], [0, 1])}
    assert len(ids) == 2 and all("/" not in i for i in ids)
    assert np.all([i.endswith(("seed0", "seed1")) for i in ids])


def test_a_resume_refuses_runs_of_another_sweep_and_redoes_damaged_files(tmp_path):
    specs = _specs(planners=("nearest-neighbour",), seeds=(0,))
    sweep.run_sweep(specs, tmp_path, workers=1)
    run_file = tmp_path / "runs" / f"{specs[0].run_id}.json"
    record = json.loads(run_file.read_text())
    record["planner_params"] = {"other": 1}
    run_file.write_text(json.dumps(record))
    with pytest.raises(sweep.SweepError, match="holds a different run"):
        sweep.run_sweep(specs, tmp_path, workers=1)
    run_file.write_bytes(b"\xff\xfe not json")
    calls = []
    sweep.run_sweep(
        specs, tmp_path, workers=1, runner=lambda spec, d: calls.append(1) or sweep.run_one(spec, d)
    )
    assert calls == [1] and json.loads(run_file.read_text())["run_id"] == specs[0].run_id


def test_a_learned_planners_run_names_its_weights_and_a_resume_refuses_them_retrained(tmp_path, capsys):
    import hashlib
    import shutil

    from safpick.planner.learned import weights
    from safpick.planner.ptrnet.params import SHIPPED_BASELINE, SHIPPED_FULL

    model = tmp_path / "model.pt"
    shutil.copyfile(SHIPPED_BASELINE, model)
    planners = [
        sweep.PlannerSpec("ptrnet", {"checkpoint": str(model)}),
        sweep.PlannerSpec("nearest-neighbour"),
    ]
    specs = sweep.expand([rigid_file()], planners, ["euclidean"], [0], row_length=SHORT)
    out = tmp_path / "out"
    learned, plain = sweep.run_sweep(specs, out, workers=1)
    assert learned.planner_weights.file == str(model.resolve()) and plain.planner_weights is None
    assert learned.planner_weights.sha256 == hashlib.sha256(model.read_bytes()).hexdigest()
    stored = json.loads((out / "runs" / f"{specs[0].run_id}.json").read_text())
    assert sweep.RunRecord.from_json(stored).planner_weights == learned.planner_weights

    def no_run(spec, replay):
        raise AssertionError(f"{spec.run_id} was run again")

    assert sweep.run_sweep(specs, out, runner=no_run)[0].planner_weights == learned.planner_weights
    meta = report.ReportMeta(1, ("f",), ("a",), ("euclidean",), "0..0", "0.3 m", "1", "safpick trial")
    older = dataclasses.replace(  # a run file written before weights were recorded
        learned, run_id="older", key=dataclasses.replace(learned.key, seed=2), planner_weights=None
    )
    text = report.markdown(summary.summarise([learned, older, plain]), meta)
    assert f"| {learned.key.planner} | `{model.resolve()}` | `{learned.planner_weights.sha256}` |" in text
    assert f"1 run(s) of {learned.key.planner} record no weights" in text
    assert "of nearest-neighbour record" not in text  # a planner without weights is not listed
    shipped = weights.planner_weights("ptrnet", {})  # named by its place in the package, not this install's
    assert shipped.file == "safpick/planner/ptrnet/checkpoints/baseline/model.pt"
    other = dataclasses.replace(
        learned,
        run_id="other",
        key=dataclasses.replace(learned.key, seed=1),
        planner_weights=dataclasses.replace(learned.planner_weights, sha256="0" * 64),
    )
    with pytest.raises(
        summary.MixedRunsError, match=r"ran different weights \(SHA-256 [0-9a-f]{12} and 000000000000\)"
    ):
        summary.check_one_setting([learned, other])
    shutil.copyfile(SHIPPED_FULL, model)  # retrained into the same file: same parameters, other weights
    with pytest.raises(
        sweep.SweepError, match=r"was run with the weights .*model\.pt \(SHA-256 [0-9a-f]{12}\), but"
    ):
        sweep.run_sweep(specs, out, runner=no_run)
    args = [rigid_file(), "--planners", f"ptrnet[checkpoint={model}],nearest-neighbour", "--n-seeds", "1"]
    args += ["--objectives", "euclidean", "--row-length", str(SHORT), "--replays", "none", "--out", str(out)]
    assert main(["trial", *args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "was run with the weights" in err[0] and "use another --out folder" in err[0]


def test_a_resume_refuses_runs_of_an_edited_scenario_file_but_not_another_spelling_of_its_path(
    tmp_path, monkeypatch
):
    monkeypatch.chdir(tmp_path)
    text = (Path(__file__).parent.parent / "scenarios" / "field-yuhong1.toml").read_text()
    Path("field.toml").write_text(text)
    planners = [sweep.PlannerSpec("nearest-neighbour")]
    out = tmp_path / "out"
    sweep.run_sweep(sweep.expand(["field.toml"], planners, ["euclidean"], [0], row_length=0.5), out)
    calls = []

    def counting(spec, replay):
        calls.append(spec.run_id)
        return sweep.run_one(spec, replay)

    again = sweep.expand(["./field.toml"], planners, ["euclidean"], [0], row_length=0.5)
    resumed = sweep.run_sweep(again, out, runner=counting)
    assert calls == []  # the same file, spelt differently: resumed
    assert resumed[0].key.scenario == "./field.toml"  # grouped as this sweep names it
    Path("field.toml").write_text(text.replace("stop_overlap = 0.10", "stop_overlap = 0.12"))
    edited = sweep.expand(["field.toml"], planners, ["euclidean"], [0], row_length=0.5)
    with pytest.raises(sweep.SweepError, match="scenario file changed"):
        sweep.run_sweep(edited, out, runner=counting)
    assert calls == []


def test_a_sweep_names_an_unnamed_scenario_file_after_the_file(tmp_path):
    text = (Path(__file__).parent.parent / "scenarios" / "field-yuhong1.toml").read_text()
    unnamed = "\n".join(line for line in text.splitlines() if not line.startswith("name"))
    path = tmp_path / "my-field.toml"
    path.write_text(unnamed)
    spec = sweep.expand([str(path)], [sweep.PlannerSpec("lkh")], ["euclidean"], [0])[0]
    path.unlink()  # a worker elsewhere has only the text the run carries
    assert sweep.load_scenario_for(spec).name == "my-field"


GOLDEN = Path(__file__).parent / "data" / "trial_results_golden.csv"


def test_the_physics_is_what_the_first_stage_wrote(tmp_path):
    """tests/data/trial_results_golden.csv was written by the code of commit 68c6093 (before the trial
    layer was typed) from this sweep: two 1 m rows, so real drives and a headland turn, both objectives.
    The physics and its float arithmetic must not drift: every stop's figures, unrounded, in that
    file's form (results.csv itself now rounds them and names their units), are compared to 1e-9
    relative (bit for bit on the processor that wrote them; see _same_figure). The first stage's
    drives were ideal servos, its moves Cartesian-timed, its crop rigid and its planner saw the
    ground truth: the scenario pins all four."""
    pinned = tmp_path / "field-yuhong1.toml"
    shipped = (SCENARIO_DIR / "field-yuhong1.toml").read_text()
    pinned.write_text(
        shipped
        + '\n[robot.drive]\nmodel = "ideal"\n\n[motion]\ntiming = "cartesian"\n\n[crop]\nkind = "rigid"\n'
        + '\n[perception]\nkind = "ground_truth"\n'
    )
    specs = sweep.expand(
        [str(pinned)],
        [sweep.PlannerSpec("nearest-neighbour"), sweep.PlannerSpec("lkh")],
        ["euclidean", "time"],
        [0],
        row_length=1.0,
        rows=2,
    )
    records = sweep.run_sweep(specs, tmp_path / "sweep", workers=1)
    assert sum(len(r.stops) for r in records) == 16 and all(r.completed for r in records)
    got = list(csv.DictReader(io.StringIO(_first_stage_csv(records))))
    want = list(csv.DictReader(io.StringIO(GOLDEN.read_text())))
    assert len(got) == len(want) and list(got[0]) == list(want[0])
    for row, (mine, first) in enumerate(zip(got, want, strict=True)):
        for column, value in first.items():
            assert _same_figure(mine[column], value), f"row {row}, {column}: {mine[column]} != {value}"


def _same_figure(mine: str, first: str) -> bool:
    """Texts and whole numbers exactly; floats to 1e-9 relative. The golden file was written on an
    Intel Xeon; on an AMD EPYC the same code gives the same figures to 6.3e-12 relative or closer
    (measured: tour cost 1.6e-16, path length 1.1e-14, tracking error 6.3e-12), because numpy's and
    MuJoCo's vectorised kernels round differently on another processor. Any change to the physics,
    the timing or a planner moves a figure far more than 1e-9."""
    if mine == first:
        return True
    try:
        is_float = any(mark in first for mark in ".eE") or first.lower() in ("inf", "-inf")
        return is_float and math.isclose(float(mine), float(first), rel_tol=1e-9, abs_tol=1e-12)
    except ValueError:
        return False


def test_a_run_file_from_an_older_safpick_stops_only_the_sweep_that_names_it(tmp_path):
    specs = _specs(planners=("nearest-neighbour",), seeds=(0,))
    sweep.run_sweep(specs, tmp_path, workers=1)
    # An older safpick's file of another run (no scenario SHA-256) in the same folder is no obstacle ...
    older = {"run_id": "field-yuhong1__lkh__euclidean__seed9", "key": {}, "physics": {}, "clock": {}}
    (tmp_path / "runs" / f"{older['run_id']}.json").write_text(json.dumps(older))
    calls = []
    sweep.run_sweep(specs, tmp_path, workers=1, runner=lambda s, r: calls.append(1) or sweep.run_one(s, r))
    assert calls == []
    # ... but a sweep that names that run cannot tell whether its scenario changed, and says so.
    older["run_id"] = specs[0].run_id
    (tmp_path / "runs" / f"{specs[0].run_id}.json").write_text(json.dumps(older))
    with pytest.raises(sweep.SweepError, match="older safpick"):
        sweep.run_sweep(specs, tmp_path, workers=1)


def test_ray_auto_without_a_cluster_is_one_line(tmp_path, capsys, monkeypatch):
    """'auto' can only be tried by Ray itself (the test extras install it): its own error, as one line,
    and no run file written."""
    out = tmp_path / "t"
    monkeypatch.delenv("RAY_ADDRESS", raising=False)  # a machine with a cluster configured has one
    # 'auto' also joins any Ray process it finds running: another test process (pytest-xdist) may be
    # running a local instance at this moment, which is not the cluster this test is about.
    from ray._private import services

    monkeypatch.setattr(services, "find_gcs_addresses", frozenset)
    args = ["trial", "--ray", "auto", "--planners", "lkh", "--n-seeds", "1", "--row-length", "0.5"]
    assert main([*args, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("safpick: error: --ray auto:") and len(err.splitlines()) == 1
    assert not list((out / "runs").glob("*.json"))


@pytest.mark.parametrize(
    ("reply", "accepted"),
    [
        (b"HTTP/1.0 400 Bad request\r\n\r\n", False),  # a web server on the port: ray.init hung 81 s
        (b"", False),  # accepts and says nothing
        (bytes([0, 0, 0x18, 4, 0, 0, 0, 0, 0]), True),  # a SETTINGS frame, as Ray's GCS answers
    ],
)
def test_ray_address_must_answer_grpc_handshake(reply, accepted, monkeypatch):
    import socket
    import threading

    monkeypatch.setattr(sweep, "RAY_CONNECT_TIMEOUT_S", 2.0)  # ample for a loaded machine's thread switch
    server = socket.create_server(("127.0.0.1", 0))
    port = server.getsockname()[1]

    def serve():
        connection, _ = server.accept()
        with connection:
            connection.recv(64)
            if reply:
                connection.sendall(reply)
            threading.Event().wait(3.0)  # keep the line open past the client's timeout

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    try:
        if accepted:
            sweep.check_ray_address(f"127.0.0.1:{port}")
        else:
            with pytest.raises(ValueError, match=f"--ray 127.0.0.1:{port}: what answers there is not a Ray"):
                sweep.check_ray_address(f"127.0.0.1:{port}")
    finally:
        server.close()


def test_oversized_run_files_are_redone_special_ones_refused(tmp_path, monkeypatch):
    runs = tmp_path / "runs"
    runs.mkdir()
    (runs / "big.json").write_text("[" + "0," * 100 + "0]")
    monkeypatch.setattr(sweep, "MAX_RUN_FILE_BYTES", 100)
    damaged = dict(sweep.read_run_files(tmp_path).damaged)
    assert damaged == {runs / "big.json": "203 bytes, more than a run file holds"}
    # A pipe (read_text() would block on it for ever) or a folder under a run file's name could not
    # be replaced by the run's file either: refused before any run, naming it.
    for name, make, remove in (("pipe.json", os.mkfifo, os.unlink), ("folder.json", os.mkdir, os.rmdir)):
        make(runs / name)
        with pytest.raises(sweep.SweepError, match=f"{name}: not a regular file, where a run file belongs"):
            sweep.read_run_files(tmp_path)
        remove(runs / name)


@pytest.mark.parametrize(("errno", "why"), [(28, "No space left on device"), (13, "Permission denied")])
def test_a_full_disk_or_read_only_folder_mid_sweep_is_one_line_and_the_resume_is_exact(
    tmp_path, monkeypatch, capsys, errno, why
):
    """The write of the second run fails (a full disk; a folder made read-only, injected, as the
    tests may run as root): one line, the first run's file intact; with the folder restored the
    resumed sweep's results.csv is the uninterrupted sweep's, byte for byte."""
    calls = []
    real = sweep.write_json_atomically

    def fails(path, payload):
        calls.append(path)
        if len(calls) == 2:
            raise OSError(errno, why, str(path))
        return real(path, payload)

    args = ["trial", rigid_file(), "--planners", "nearest-neighbour", "--objectives", "euclidean"]
    args += ["--n-seeds", "2", "--row-length", "0.5", "--workers", "1"]
    assert main([*args, "--out", str(tmp_path / "straight")]) == 0
    out = tmp_path / "t"
    monkeypatch.setattr(sweep, "write_json_atomically", fails)
    assert main([*args, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.splitlines()[-1].startswith(f"safpick: error: trial: {why}")
    assert "Traceback" not in err and len(list((out / "runs").glob("*.json"))) == 1
    monkeypatch.setattr(sweep, "write_json_atomically", real)
    assert main([*args, "--out", str(out)]) == 0
    assert "resumed   1 run(s)" in capsys.readouterr().out
    assert (out / "results.csv").read_bytes() == (tmp_path / "straight" / "results.csv").read_bytes()


def test_ctrl_c_stops_a_sweep_keeps_its_finished_runs_and_the_resume_is_exact(tmp_path):
    """SIGINT to the whole process group, as a terminal sends it, once a run has finished: exit 130
    with one line, the runs in flight stopped (no longer awaited: that took 12-19 s), and the resumed
    sweep's results.csv equal to an uninterrupted one's."""
    args = ["trial", rigid_file(), "--planners", "nearest-neighbour", "--objectives", "euclidean"]
    # Enough runs that some are still to come when the first lands (a fast machine finished 4 short ones).
    args += ["--n-seeds", "8", "--row-length", "1.0", "--workers", "2"]
    out = tmp_path / "interrupted"
    safpick = str(Path(sys.executable).with_name("safpick"))
    process = subprocess.Popen(
        [safpick, *args, "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        start_new_session=True,
        # A background job (CI started with &) inherits SIGINT ignored; a terminal's sweep does not.
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    while not list((out / "runs").glob("*.json")) and process.poll() is None:
        time.sleep(0.2)  # until a run is on disk (the test waits for it; it times nothing)
    with contextlib.suppress(ProcessLookupError):  # it cannot have finished all 8 by now, but be safe
        os.killpg(process.pid, signal.SIGINT)
    _, err = process.communicate(timeout=300)
    assert process.returncode == 130, err
    lines = err.decode().strip().splitlines()
    assert lines[-1].startswith("safpick: interrupted;") and "Traceback" not in err.decode()
    kept = len(list((out / "runs").glob("*.json")))
    assert 1 <= kept < 8
    assert main([*args, "--out", str(out)]) == 0
    assert main([*args, "--out", str(tmp_path / "straight")]) == 0
    assert (out / "results.csv").read_bytes() == (tmp_path / "straight" / "results.csv").read_bytes()
