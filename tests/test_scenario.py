"""Scenario files: defaults, overrides, and one-line errors that name file, key and value."""

from __future__ import annotations

from pathlib import Path

import pytest

from safpick.sim import scenario as scenario_mod
from safpick.sim.scenario import ScenarioError


def _write(tmp_path: Path, text: str, name: str = "s.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.mark.parametrize("name", scenario_mod.shipped_names())
def test_shipped_scenarios_load(name):
    sc = scenario_mod.load(name)
    assert sc.name == name
    assert sc.path is not None and sc.path.name == f"{name}.toml"


def test_overrides_reach_the_dataclasses(tmp_path):
    path = _write(
        tmp_path,
        """
[scenario]
seed = 4
[field]
plant_spacing = 0.2
[robot]
forearm = 0.79
[robot.chassis]
mount_height = 1.38
[sim]
timestep = 0.002
control_dt = 0.004
""",
    )
    sc = scenario_mod.load(path)
    assert sc.seed == 4 and sc.field.plant_spacing == 0.2
    assert sc.robot.forearm == 0.79 and sc.chassis.mount_height == 1.38
    assert sc.sim.n_substeps == 2


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("[field\nrow_spacing = 0.6", "malformed TOML"),
        ("[field]\nrow_spacng = 0.6", "unknown key 'field.row_spacng'"),
        ("[feild]\n", "unknown table or key 'feild'"),
        (
            "[field]\nplant_spacing = -0.15",
            "field.plant_spacing must be a positive number, got -0.15",
        ),
        ("[field]\nrow_spacing = 'wide'", "field.row_spacing = 'wide': expected a number"),
        ("[robot]\nupper_arm = 0", "robot.upper_arm must be a positive finite number"),
        ("[robot.dynamics]\nkp = -1", "robot.dynamics.kp must lie in (0, 1e+06] N m/rad, got -1.0"),
        ("[sim]\ncontrol_dt = 0.0025", "sim.control_dt (0.0025) must be a whole multiple"),
        (
            "[field]\nkind = 'explicit'\npoints = [[0.0, 0.0, -0.7], [0.1, nan, -0.7]]",
            "field.points[1] must be finite numbers",
        ),
        (
            "[field]\nkind = 'explicit'\npoints = [[0.0, -0.7]]",
            "field.points[0] = [0.0, -0.7]: expected 3 values",
        ),
        ("[field]\nkind = 'grid'", "field.kind = 'grid'"),
        ("[scenario]\nseed = -3", "scenario.seed must be a non-negative integer"),
        ("[scenario]\ndescription = 5", "scenario.description must be a string"),
        ("[trial]\nstop_overlap = 0.7", "trial.stop_overlap = 0.7: must be below the workspace diameter"),
        ("[robot]\nworkspace_radius = 0.8", "[robot] the arm cannot reach"),
        ("[robot]\nshoulder_azimuths = [0, 0, 0]", "robot.shoulder_azimuths 0 and 1 are 0.0 deg apart"),
        ("[robot]\nshoulder_azimuths = [0, nan, 4]", "robot.shoulder_azimuths must be three finite angles"),
        ("[field]\nheads_per_plant_mean = 1e9", "field.heads_per_plant_mean must be <= 100.0"),
        ("[field]\nplant_spacing = 1e-6", "field.plant_spacing must be >= 0.02"),
        ("[field]\nrow_length = 1e6", "field.row_length must be <= 200.0"),
        (
            "[field]\nkind = 'explicit'\nmapping_scale = 0.2\npoints = [[0.0, 0.0, -0.7]]",
            "field.mapping_scale applies only with field.frame = 'unit_cube'",
        ),
        ("[robot]\nforearm = true", "robot.forearm = True: expected a number"),
    ],
)
def test_bad_input_is_one_line_naming_file_and_key(tmp_path, text, expected):
    path = _write(tmp_path, text)
    with pytest.raises(ScenarioError) as info:
        scenario_mod.load(path)
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(str(path))
    assert expected in message


def test_unreadable_files_are_one_line_errors(tmp_path):
    binary = tmp_path / "binary.toml"
    binary.write_bytes(b"\xff\xfe\x00")
    with pytest.raises(ScenarioError, match="not UTF-8 text"):
        scenario_mod.load(binary)
    folder = tmp_path / "folder.toml"
    folder.mkdir()
    with pytest.raises(ScenarioError, match="is a directory"):
        scenario_mod.load(folder)


def test_missing_file_and_unknown_name(tmp_path):
    with pytest.raises(ScenarioError, match="file not found"):
        scenario_mod.load(tmp_path / "absent.toml")
    with pytest.raises(ScenarioError, match=r"shipped: .*field-yuhong1"):
        scenario_mod.load("no-such-scenario")
