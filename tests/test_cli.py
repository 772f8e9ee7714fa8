"""The ``safpick`` command line: summaries, outputs, and errors without tracebacks."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import mujoco
import numpy as np
import pytest

from safpick.sim.cli import main


def test_scene_prints_summary_and_writes_outputs(tmp_path, capsys):
    out_json, out_xml = tmp_path / "o" / "scene.json", tmp_path / "o" / "cell.xml"
    code = main(["scene", "paper-25", "--step", "0.5", "--json", str(out_json), "--xml", str(out_xml)])
    assert code == 0
    text = capsys.readouterr().out
    assert "25 heads" in text and "6 loop-closure equalities" in text
    summary = json.loads(out_json.read_text())
    assert summary["model"]["dof"] == 28
    assert summary["stops"][0]["reachable"] == 25
    assert summary["paper_units_per_metre"] == pytest.approx(1 / 0.3)
    assert summary["step"]["warnings"] == {} and summary["step"]["finite"]
    model = mujoco.MjModel.from_xml_path(str(out_xml))
    assert model.nv == 28
    assert not list((tmp_path / "o").glob(".*tmp"))


def test_default_scene_reports_every_stop(capsys):
    assert main(["scene"]) == 0
    text = capsys.readouterr().out
    assert "field-yuhong1" in text and "mean heads in workspace per stop" in text


def test_unreachable_explicit_heads_are_counted_not_fatal(tmp_path, capsys):
    path = tmp_path / "far.toml"
    path.write_text(
        "[field]\nkind = 'explicit'\npoints = [[0.0, 0.0, -0.7], [0.5, 0.0, -0.7], [0.0, 0.0, -1.3]]\n"
    )
    out = tmp_path / "far.json"
    assert main(["scene", str(path), "--json", str(out)]) == 0
    stop = json.loads(out.read_text())["stops"][0]
    assert stop["reachable"] == 1
    assert stop["unreachable"] == 2
    assert stop["unreachable_by_reason"] == {"OUTSIDE_WORKSPACE": 2}
    assert "2: outside the workspace cylinder" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("args", "fragment"),
    [
        (["scene", "nope-scenario"], "no such scenario file"),
        (["scene", "paper-25", "--step", "-1"], "--step must be a number of seconds in (0, 3600]"),
        (["scene", "paper-25", "--step", "inf"], "--step must be a number of seconds"),
        (["scene", "paper-25", "--xml", "."], "is a directory"),
        (["scene", "paper-25", "--seed", "-2"], "--seed must be >= 0"),
    ],
)
def test_user_errors_exit_2_with_one_line(args, fragment, capsys):
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("safpick: error:") and fragment in err
    assert "\n" not in err


def test_bad_scenario_from_a_real_process(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("[field]\nplant_spacing = -0.15\n")
    out = tmp_path / "never.json"
    result = subprocess.run(
        [sys.executable, "-m", "safpick.sim.cli", "scene", str(path), "--json", str(out)],
        capture_output=True,
        text=True,
        check=False,
    )
    assert result.returncode == 2
    assert "Traceback" not in result.stderr
    assert result.stderr.strip() == (
        f"safpick: error: {path}: field.plant_spacing must be a positive number, got -0.15"
    )
    assert not out.exists()


def test_view_without_display_says_so(monkeypatch, capsys):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr(sys, "platform", "linux")
    assert main(["view", "paper-25"]) == 2
    assert "no display" in capsys.readouterr().err


@pytest.mark.parametrize("command", [[], ["scene"], ["view"]])
def test_help_explains_itself(command, capsys):
    with pytest.raises(SystemExit) as info:
        main([*command, "--help"])
    assert info.value.code == 0
    assert "usage: safpick" in capsys.readouterr().out


def test_plan_writes_the_documented_json(tmp_path, capsys):
    out = tmp_path / "plan.json"
    assert main(["plan", "paper-25", "--planner", "lkh", "--json", str(out)]) == 0
    payload = json.loads(out.read_text())
    for key in ("planner", "tour", "cost", "cost_paper_units", "optimal_cost", "gap", "planning_time_s"):
        assert key in payload
    assert payload["planner"] == "lkh" and sorted(payload["tour"]) == list(range(25))
    assert payload["cost_paper_units"] == pytest.approx(payload["cost"] / 0.3)
    # The paper's Table 1 optimum in its own units: 5.7346 (the paper's model reached 5.826).
    assert payload["optimal_cost_paper_units"] == pytest.approx(5.7346, abs=1e-4)
    assert payload["gap"] == pytest.approx(0.0, abs=1e-9)
    text = capsys.readouterr().out
    assert "paper units" in text and "gap 0.000%" in text


def test_plan_on_a_field_scenario_starts_from_home(tmp_path):
    out = tmp_path / "plan.json"
    assert (
        main(["plan", "field-yuhong1", "--planner", "local-search", "--stop", "1", "--json", str(out)]) == 0
    )
    payload = json.loads(out.read_text())
    assert payload["home"] is True and payload["cost_paper_units"] is None
    assert payload["gap"] >= 0


def test_planners_lists_every_registered_planner(capsys):
    from safpick import planner

    assert main(["planners"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    names = [line.split()[0] for line in lines if not line.startswith(" ")]
    assert names == planner.available()
    # Each planner's parameters follow it, with their defaults as NAME[key=value] writes them.
    lkh = lines.index(next(line for line in lines if line.startswith("lkh ")))
    assert lines[lkh + 1].strip() == "[runs=1, max_trials=none, max_candidates=8]"
    assert not lines[lines.index(next(x for x in lines if x.startswith("greedy-edge"))) + 1].startswith(" ")


def test_a_planner_spec_and_a_param_read_none_alike():
    from safpick.sim.cli import _parse_params
    from safpick.sim.sweep import parse_planner

    spec = parse_planner("lkh[max_trials=none]")
    assert spec.params == _parse_params(["max_trials=none"]) == {"max_trials": None}
    assert spec.label == "lkh[max_trials=none]"


@pytest.mark.parametrize(
    ("args", "fragment"),
    [
        (["plan", "paper-25", "--planner", "tabu"], "unknown planner 'tabu' (known:"),
        (["plan", "paper-25", "--planner", "pso", "--param", "swarm=3"], "has no parameter 'swarm'"),
        (["plan", "paper-25", "--planner", "pso", "--param", "swarm_size=abc"], "swarm_size must be int"),
        (["plan", "paper-25", "--planner", "pso", "--param", "oops"], "key=value"),
        (["plan", "paper-25", "--planner", "lkh", "--stop", "3"], "stops 0..0"),
        (["plan", "missing.toml", "--planner", "lkh"], "file not found"),
        (["plan", "paper-25", "--planner", "lkh", "--optimum-time", "-1"], "--optimum-time must be"),
        (["plan", "paper-25", "--planner", "lkh", "--optimum-time", "nan"], "--optimum-time must be"),
        (["plan", "paper-25", "--planner", "aco", "--param", "alpha=nan"], "alpha must be finite"),
        (["plan", "paper-25", "--planner", "ortools", "--param", "first_solution=FOO"], "first_solution"),
        # Magnitudes that once reached elkai (TypeError) or LKH (node candidates) or ran for ever.
        (["plan", "paper-25", "--planner", "lkh", "--param", "runs=1099511627776"], "runs must lie within"),
        (["plan", "paper-25", "--planner", "lkh", "--param", f"runs={2**70}"], "runs must lie within"),
        (["plan", "paper-25", "--planner", "lkh", "--param", "max_candidates=1000"], "lie in [2, 50]"),
        (["plan", "paper-25", "--planner", "aco", "--param", f"evaluations={2**70}"], "evaluations must lie"),
        (
            ["plan", "paper-25", "--planner", "pso", "--param", "evaluations=100000000"],
            "evaluations must lie",
        ),
        (
            ["plan", "paper-25", "--planner", "exact", "--param", "time_limit=inf"],
            "time_limit must be finite",
        ),
        (["trial", "--n-seeds", "100000000"], "the sweep would be 800,000,000 runs"),
        # Counts within MAX_COUNT that would still take hours or gigabytes (planner.budget).
        (["plan", "paper-25", "--planner", "lkh", "--param", "runs=10000000"], "more than the 1 h budget"),
        (["plan", "paper-25", "--planner", "nsga2", "--param", "population=40000"], "population must lie"),
        (
            ["plan", "paper-43", "--planner", "ortools", "--param", "solution_limit=10000000"],
            "would run for at least",
        ),
    ],
)
def test_plan_errors_are_one_line(args, fragment, capsys):
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("safpick: error:") and fragment in err and "\n" not in err


def test_coarse_physics_fails_the_step_check(tmp_path, capsys):
    path = tmp_path / "coarse.toml"
    path.write_text(
        "[field]\nkind = 'explicit'\npoints = [[0.0, 0.0, -0.7]]\n[sim]\ntimestep = 0.01\ncontrol_dt = 0.01\n"
    )
    assert main(["scene", str(path), "--step", "2"]) == 1
    assert "loop-closure gap" in capsys.readouterr().err


def test_exported_mjcf_loads_from_anywhere(tmp_path, monkeypatch):
    out = tmp_path / "export" / "cell.xml"
    assert main(["scene", "paper-25", "--xml", str(out)]) == 0
    assert (tmp_path / "export" / "cell_meshes" / "nozzle.stl").exists()
    monkeypatch.chdir(tmp_path)
    assert mujoco.MjModel.from_xml_path(str(out)).nv == 28
    assert 'meshdir="cell_meshes"' in out.read_text()


def test_usage_mistakes_are_one_line_too(capsys):
    with pytest.raises(SystemExit) as info:
        main(["plan", "paper-25", "--planner", "lkh", "--objective", "bad"])
    assert info.value.code == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("safpick: error: argument --objective") and "\n" not in err


def test_planner_seed_keeps_the_field(tmp_path):
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    base = ["plan", "field-yuhong1", "--planner", "pso", "--optimum-time", "0"]
    assert main([*base, "--planner-seed", "1", "--json", str(a)]) == 0
    assert main([*base, "--planner-seed", "2", "--json", str(b)]) == 0
    ta, tb = json.loads(a.read_text())["tour"], json.loads(b.read_text())["tour"]
    assert sorted(ta) == sorted(tb)  # the same heads: the field did not change
    assert ta != tb


def test_view_with_a_dead_display_says_so(monkeypatch, capsys):
    monkeypatch.setenv("DISPLAY", ":97")  # nothing listens there
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr(sys, "platform", "linux")
    assert main(["view", "paper-25"]) == 2
    assert "cannot open a window on display ':97'" in capsys.readouterr().err


def test_plan_offers_every_objective_and_time_is_not_converted_to_paper_units(tmp_path, capsys):
    from safpick.sim.cli import OBJECTIVE_CHOICES
    from safpick.sim.objectives import OBJECTIVES

    assert OBJECTIVE_CHOICES == OBJECTIVES
    out = tmp_path / "plan.json"
    assert main(["plan", "paper-25", "--planner", "lkh", "--objective", "time", "--json", str(out)]) == 0
    payload = json.loads(out.read_text())
    assert payload["objective"] == "time" and payload["home"] is True and payload["cost_unit"] == "s"
    assert payload["cost_paper_units"] is None and payload["optimal_cost_paper_units"] is None
    assert payload["tour_labels"] == [h + 1 for h in payload["tour"]]
    assert payload["gap"] >= 0
    text = capsys.readouterr().out
    assert "objective time" in text and " s (predicted motion time: no paper-unit equivalent)" in text
    assert "paper units" not in text.replace("no paper-unit equivalent", "")


def test_plan_refuses_time_without_home(capsys):
    assert main(["plan", "paper-25", "--planner", "lkh", "--objective", "time", "--home", "no"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("safpick: error: --home no: the time objective") and "\n" not in err


def test_help_shows_the_defaults(capsys):
    with pytest.raises(SystemExit):
        main(["plan", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "chassis stop index (default: 0)" in text and "(default: euclidean)" in text
    assert "(default: 10.0)" in text and "(default: None)" not in text


def test_train_refuses_a_bad_thread_count_before_any_work(tmp_path, capsys):
    assert main(["train", "--threads", "0", "--out", str(tmp_path / "t")]) == 2
    assert "--threads must be >= 1" in capsys.readouterr().err
    assert not (tmp_path / "t").exists()


def test_scene_renders_a_picture_of_the_robot_among_the_rows(tmp_path):
    # A fresh process: MuJoCo picks its GL backend when imported, and this one may have imported it.
    out = tmp_path / "cell.png"
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "DISPLAY", "WAYLAND_DISPLAY")}
    result = subprocess.run(
        [sys.executable, "-m", "safpick.sim.cli", "scene", "field-yuhong1", "--stop", "1", "--png", str(out)],
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
    )
    assert result.returncode == 0, result.stderr
    from matplotlib import image

    picture = image.imread(out)
    assert picture.shape[:2] == (800, 1280)
    # Not a blank frame: the chassis (orange), the ground and the crop give many distinct colours.
    colours = np.unique((picture[..., :3] * 255).astype(np.uint8).reshape(-1, 3), axis=0)
    assert len(colours) > 1000
    assert not list(tmp_path.glob(".*"))


def test_scene_refuses_a_picture_name_that_is_not_png(tmp_path, capsys):
    assert main(["scene", "--png", str(tmp_path / "cell.jpg")]) == 2
    assert "must end in .png" in capsys.readouterr().err


@pytest.mark.parametrize("command", ["scene", "view", "plan", "run", "train", "trial", "planners"])
def test_every_command_help_has_defaults_and_an_example(command, capsys):
    with pytest.raises(SystemExit) as exit_:
        main([command, "--help"])
    assert exit_.value.code == 0
    text = capsys.readouterr().out
    example = [line.strip() for line in text.splitlines() if line.strip().startswith("Example: safpick")]
    assert example and example[0].split()[2] == command
    if command in ("plan", "run", "trial"):
        assert "(default:" in text


@pytest.mark.parametrize(
    ("args", "new"),
    [
        (["trial", "--seeds", "2"], "--n-seeds"),
        (["trial", "--rerun"], "--replays all"),
        (["trial", "--no-replay"], "--replays none"),
        (["run", "--planner", "lkh", "--rerun", "x.rrd"], "--replay OUT.rrd"),
    ],
)
def test_a_renamed_flag_says_what_it_is_called_now(args, new, capsys):
    with pytest.raises(SystemExit) as exit_:
        main(args)
    assert exit_.value.code == 2
    err = capsys.readouterr().err.strip()
    assert "was renamed" in err and new in err and "\n" not in err


def test_an_internal_error_is_one_line_with_a_report_and_debug_shows_the_traceback(
    monkeypatch, capsys, tmp_path
):
    from safpick.sim import cli

    def broken(args):
        raise RuntimeError("a bug deep inside\nsecond line")

    monkeypatch.setattr(cli, "cmd_scene", broken)
    monkeypatch.setattr("tempfile.tempdir", str(tmp_path))
    assert main(["scene"]) == 1
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "Traceback" not in err
    assert err.startswith("safpick: internal error: RuntimeError: a bug deep inside; full report in ")
    report = next(tmp_path.glob("safpick-error-*.txt")).read_text()
    assert "safpick scene" in report and "Traceback" in report and "second line" in report
    with pytest.raises(RuntimeError, match="a bug deep inside"):
        main(["--debug", "scene"])


@pytest.mark.parametrize(
    ("error", "fragment"),
    [
        (MemoryError(), "scene: the work does not fit in this machine's memory"),
        (
            OSError(28, "No space left on device", "/full/disk/results.csv"),
            "No space left on device (/full/disk",
        ),
    ],
)
def test_running_out_of_memory_or_disk_is_one_line_exit_2(monkeypatch, capsys, error, fragment):
    from safpick.sim import cli

    def short_of_resources(args):
        raise error

    monkeypatch.setattr(cli, "cmd_scene", short_of_resources)
    assert main(["scene"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and fragment in err


COARSE = "\n[sim]\ntimestep = 0.01\ncontrol_dt = 0.01\n"


def test_run_and_trial_refuse_physics_the_step_check_fails_before_any_work(tmp_path, capsys):
    """At the largest timestep the delta's loops open by tens of mm: once its picks were counted."""
    from safpick.sim.shipped import SCENARIO_DIR

    explicit = tmp_path / "coarse.toml"
    explicit.write_text("[field]\nkind = 'explicit'\npoints = [[0.05, 0.02, -0.70]]\n" + COARSE)
    out = tmp_path / "stop.json"
    assert main(["run", str(explicit), "--planner", "lkh", "--json", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "[sim] timestep = 0.01, control_dt = 0.01" in err
    assert "loop-closure gap" in err and not out.exists()
    field = tmp_path / "coarse-field.toml"
    field.write_text((SCENARIO_DIR / "field-yuhong1.toml").read_text() + COARSE)
    assert (
        main(["trial", str(field), "--planners", "lkh", "--n-seeds", "1", "--out", str(tmp_path / "t")]) == 2
    )
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "the physics cannot be trusted" in err
    assert not list((tmp_path / "t").rglob("*.json"))


def test_changed_physics_that_passes_the_step_check_runs():
    import dataclasses

    from safpick.sim.arm_model import SimConfig
    from safpick.sim.scenario import load
    from safpick.sim.scene import check_physics

    sc = load("paper-25")
    check_physics(dataclasses.replace(sc, sim=SimConfig(timestep=0.001, control_dt=0.002)))


@pytest.mark.parametrize(
    ("sim", "fragment"),
    [
        ("timestep = 5e-324\ncontrol_dt = 1e300", "sim.timestep must lie in [1e-05, 0.01] s, got 5e-324"),
        ("control_dt = 0.2", "sim.control_dt must lie in [sim.timestep, 0.01] s"),
        ("control_dt = 0.001", "sim.control_dt must lie in [sim.timestep, 0.01] s"),
        ("iterations = 100000000", "sim.iterations must lie in [1, 1000]"),
    ],
)
def test_physics_settings_out_of_range_are_one_line(tmp_path, capsys, sim, fragment):
    path = tmp_path / "bad.toml"
    path.write_text(f"[field]\nkind = 'explicit'\npoints = [[0.05, 0.02, -0.70]]\n[sim]\n{sim}\n")
    assert main(["scene", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and fragment in err


def test_damaged_or_strange_inputs_are_one_line(tmp_path, capsys, monkeypatch):
    """An endless device read in bounded time; a shipped name never a path out of the folder;
    duplicate heads, a head at home and an empty output name each named."""
    from safpick.sim.shipped import SCENARIO_DIR

    outside = tmp_path / "outside.toml"
    outside.write_text((SCENARIO_DIR / "paper-25.toml").read_text())
    cases = [
        (["scene", "/dev/zero"], "/dev/zero: larger than 200 MB"),
        (
            ["scene", os.path.relpath(outside.with_suffix(""), SCENARIO_DIR)],
            "no such scenario file or shipped",
        ),
    ]
    dup = tmp_path / "dup.toml"
    dup.write_text(
        "[field]\nkind = 'explicit'\npoints = [[0.05, 0.02, -0.7], [0.1, 0, -0.7], [0.05, 0.02, -0.7]]\n"
    )
    cases.append((["plan", str(dup), "--planner", "lkh"], "field.points[2] repeats field.points[0]"))
    home = tmp_path / "home.toml"
    home.write_text("[field]\nkind = 'explicit'\npoints = [[0.05, 0.02, -0.7], [0.0, 0.0, -0.62]]\n")
    cases.append((["plan", str(home), "--planner", "lkh"], f"{home}: field.points[1] is the arm's home pose"))
    cases.append((["plan", "paper-25", "--planner", "lkh", "--json", ""], "an output file name is empty"))
    cases.append((["train", "--out", ""], "--out: the folder name is empty"))
    cases.append((["train", "--out", "/proc/safpick-cannot"], "--out /proc/safpick-cannot: cannot create it"))
    crowded = tmp_path / "crowded.toml"
    grid = ", ".join(f"[{0.001 * (i % 40) - 0.02}, {0.001 * (i // 40) - 0.02}, -0.7]" for i in range(1001))
    crowded.write_text(f"[field]\nkind = 'explicit'\npoints = [{grid}]\n")
    cases.append((["plan", str(crowded), "--planner", "lkh"], "field.points holds 1001 points"))
    # Found in review: values that overflowed on their way to a range check.
    huge = tmp_path / "huge.toml"
    huge.write_text("[motion]\ntiming = 'cartesian'\ntcp_max_speed = 1" + "0" * 400 + "\n")
    cases.append((["scene", str(huge)], "motion.tcp_max_speed = 1000"))
    arm = tmp_path / "arm.toml"
    arm.write_text("[robot]\nforearm = 1e300\n")
    cases.append((["scene", str(arm)], "robot.forearm must be at most 5, got 1e+300"))
    cases.append((["trial", "--n-seeds", str(2**70), "--out", str(tmp_path / "t")], "the sweep would be"))
    cases.append(
        (["plan", "paper-25", "--planner", "aco", "--param", "alpha=1e300"], "alpha must lie in [0, 10]")
    )
    heads = tmp_path / "heads.csv"
    heads.write_text("x,y,z\n0.05,0.02,-0.7\n0.1,0.0,-0.7\n0.05,0.02,-0.7\n")
    cases.append((["plan", str(heads), "--frame", "arm", "--planner", "lkh"], "repeats field.points[0]"))
    # A named pipe nobody writes to (open() alone would block for ever).
    from safpick.sim import atomic

    monkeypatch.setattr(atomic, "PIPE_WAIT_S", 0.2)
    os.mkfifo(tmp_path / "pipe.toml")
    cases.append((["scene", str(tmp_path / "pipe.toml")], "pipe.toml: a pipe nobody writes to"))
    # Ranges of the physical tables (issue 17: capture_radius = 1e300 was accepted).
    for table, line, fragment in [
        ("picking", "capture_radius = 1e300", "picking.capture_radius must lie in (0, 0.1] m"),
        ("crop", "elastic_modulus = 1e20", "crop.elastic_modulus must lie in [1e+06, 5e+10] Pa"),
        ("perception", "baseline = 50.0", "perception.baseline must lie in (0, 1] m"),
        ("robot.dynamics", "kp = 1e12", "robot.dynamics.kp must lie in (0, 1e+06] N m/rad"),
        ("robot.drive", "gearbox_ratio = 0.5", "robot.drive.gearbox_ratio must lie in [1, 1000]"),
        ("robot.chassis", "mass = 1e9", "robot.chassis.mass must lie in (0, 50000] kg"),
    ]:
        path = tmp_path / f"{table}.toml"
        path.write_text(f"[{table}]\n{line}\n")
        cases.append((["scene", str(path)], f"{path}: {fragment}"))
    monkeypatch.chdir(tmp_path)
    for args, fragment in cases:
        assert main(args) == 2, args
        err = capsys.readouterr().err.strip()
        assert err.count("\n") == 0 and fragment in err, (args, err)


def test_a_full_disk_while_exporting_leaves_neither_files_nor_folders(tmp_path, monkeypatch, capsys):
    """The second file of an export fails (a full disk, injected at its fsync): no file or folder of
    the export is left, an earlier export's files in the same place are kept as they were, and the
    message names the file that failed."""
    calls = []
    real = os.fsync

    def fills_up(fd):
        calls.append(fd)
        if len(calls) == 2:
            raise OSError(28, "No space left on device")
        return real(fd)

    monkeypatch.setattr(os, "fsync", fills_up)
    out = tmp_path / "export" / "deeper" / "cell.xml"
    assert main(["scene", "paper-25", "--xml", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert "No space left on device" in err and err.count("\n") == 0 and "cell.xml:" not in err
    assert len(calls) == 2 and not (tmp_path / "export").exists()
    # Over an earlier export: every old file stays as it was, no temporary is left beside them.
    monkeypatch.setattr(os, "fsync", real)
    earlier = tmp_path / "earlier" / "cell.xml"
    assert main(["scene", "paper-25", "--xml", str(earlier)]) == 0
    capsys.readouterr()
    before = [p for p in earlier.parent.rglob("*") if p.is_file()]
    for path in before:
        path.write_bytes(b"old " + path.name.encode())
    calls.clear()
    monkeypatch.setattr(os, "fsync", fills_up)
    assert main(["scene", "paper-25", "--xml", str(earlier)]) == 2
    after = {p: p.read_bytes() for p in earlier.parent.rglob("*") if p.is_file()}
    assert after == {p: b"old " + p.name.encode() for p in before} and len(before) > 2
