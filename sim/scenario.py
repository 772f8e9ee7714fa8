"""Scenario files: TOML, one table per component, validated into frozen dataclasses.

Tables (every key optional; defaults are the documented physical defaults)::

    [scenario]        name, description, seed
    [field]           kind = "sampled" (sim.field.SampledFieldConfig keys), "explicit"
                      (sim.field.ExplicitFieldConfig: points, frame = "arm" | "unit_cube",
                      mapping_scale) or "csv" (sim.detections.CsvFieldConfig: path,
                      frame = "world" | "arm", row_length)
    [robot]           sim.robot.DeltaGeometry keys (SI units, angles in rad)
    [robot.dynamics]  sim.dynamics.ArmDynamics keys
    [robot.chassis]   sim.arm_model.ChassisGeometry keys
    [robot.drive]     sim.drives.ShoulderDrive keys (model = "ideal" | "gearmotor")
    [motion]          sim.motion.MotionConfig keys
    [crop]            sim.crop.CropConfig keys (kind = "compliant" | "rigid")
    [picking]         sim.picking.PickingConfig keys: capture, aim, settle, retries
    [perception]      sim.camera.PerceptionConfig keys: the stereo rig, the detector, when to look
    [sim]             sim.arm_model.SimConfig keys
    [trial]           sim.rows.TrialConfig keys

Each config is defined and validated by the module that uses it; this module
only reads the file and composes them into a :class:`Scenario`.

Unknown tables and keys, wrong types and bad values are rejected with a
:class:`ScenarioError` whose one-line message names the file, the key and the
value (PyVRP's ``SolveParams.from_file`` does the same).
"""

from __future__ import annotations

import dataclasses
import json
import tomllib
import typing
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from safpick.sim.arm_model import ChassisGeometry, SimConfig
from safpick.sim.atomic import read_user_text
from safpick.sim.camera import PerceptionConfig
from safpick.sim.crop import CropConfig
from safpick.sim.detections import CsvField, CsvFieldConfig, read_heads, read_text
from safpick.sim.drive_limits import ArmTiming
from safpick.sim.drives import ShoulderDrive
from safpick.sim.dynamics import ArmDynamics, holding_torques
from safpick.sim.field import ExplicitFieldConfig, SampledFieldConfig, UnitCubeMapping
from safpick.sim.motion import MotionConfig, motion_envelope
from safpick.sim.picking import PickingConfig
from safpick.sim.robot import DeltaGeometry, Reach, check_reach, ik, workspace_grid
from safpick.sim.rows import TrialConfig
from safpick.sim.shipped import SCENARIO_DIR

DEFAULT_SCENARIO = "field-yuhong1"


class ScenarioError(ValueError):
    """A scenario file or value is wrong; the message is one line meant for the user."""


@dataclass(frozen=True)
class Scenario:
    name: str
    field: SampledFieldConfig | ExplicitFieldConfig | CsvField
    description: str = ""
    seed: int = 0
    robot: DeltaGeometry = field(default_factory=DeltaGeometry)
    dynamics: ArmDynamics = field(default_factory=ArmDynamics)
    drive: ShoulderDrive = field(default_factory=ShoulderDrive)
    chassis: ChassisGeometry = field(default_factory=ChassisGeometry)
    motion: MotionConfig = field(default_factory=MotionConfig)
    crop: CropConfig = field(default_factory=CropConfig)
    picking: PickingConfig = field(default_factory=PickingConfig)
    perception: PerceptionConfig = field(default_factory=PerceptionConfig)
    sim: SimConfig = field(default_factory=SimConfig)
    trial: TrialConfig = field(default_factory=TrialConfig)
    path: Path | None = None

    @property
    def is_explicit(self) -> bool:
        return isinstance(self.field, ExplicitFieldConfig)

    @property
    def paper_mapping(self) -> UnitCubeMapping | None:
        """The unit-cube mapping where the scenario is one of the paper's instances."""
        if isinstance(self.field, ExplicitFieldConfig) and self.field.frame == "unit_cube":
            return self.field.mapping(self.robot)
        return None

    @property
    def arm_timing(self) -> ArmTiming:
        """What the drive timing may ask of the shoulders (motion.timing = 'drive')."""
        return ArmTiming.of(self.robot, self.dynamics, self.drive, self.motion.torque_share)

    def with_seed(self, seed: int) -> Scenario:
        return dataclasses.replace(self, seed=seed)

    @property
    def rows_available(self) -> int | None:
        """Rows the field holds: the CSV's, 1 for a fixed head list, None for a sampled field (any
        row r is drawn from the seed and r)."""
        if isinstance(self.field, CsvField):
            return self.field.heads.n_rows
        return 1 if self.is_explicit else None

    def check_row(self, row: int) -> None:
        """Refuse, in one line, a row the field does not hold."""
        available = self.rows_available
        if row < 0 or (available is not None and row >= available):
            held = "rows from 0" if available is None else f"rows 0..{available - 1}"
            held = "only row 0" if available == 1 else held
            raise ValueError(f"row {row}: scenario '{self.name}' has {held}")

    def with_row_length(self, row_length: float) -> Scenario:
        """The same scenario worked over another row length (m); a fixed head list has none."""
        if self.is_explicit:
            raise ValueError(f"{self.name}: a fixed head list has no row length to override")
        if isinstance(self.field, CsvField):
            config = dataclasses.replace(self.field.config, row_length=row_length)
            return dataclasses.replace(self, field=CsvField(config, self.field.heads))
        return dataclasses.replace(self, field=dataclasses.replace(self.field, row_length=row_length))


def resolve_path(name_or_path: str | Path) -> Path:
    """A file path, or the name of a shipped scenario (``paper-25`` -> scenarios/paper-25.toml)."""
    path = Path(name_or_path)
    if path.suffix == ".toml" or path.exists():
        return path
    known = ", ".join(shipped_names())
    # A name is one of the shipped files' stems, never a path through them (``../x`` left the folder).
    if str(name_or_path) not in shipped_names():
        raise ScenarioError(f"{name_or_path}: no such scenario file or shipped scenario (shipped: {known})")
    shipped = SCENARIO_DIR / f"{name_or_path}.toml"
    if shipped.exists():
        return shipped
    raise ScenarioError(f"{name_or_path}: no such scenario file or shipped scenario (shipped: {known})")


def shipped_names() -> list[str]:
    return sorted(p.stem for p in SCENARIO_DIR.glob("*.toml"))


def load(name_or_path: str | Path, csv_frame: str | None = None) -> Scenario:
    """A shipped scenario by name, a scenario file, or a CSV of heads (in ``csv_frame``)."""
    path, text = read(name_or_path, csv_frame)
    return loads(text, source=str(path), path=path)


CSV_FRAMES = ("world", "arm")


def is_csv_of_heads(name_or_path: str | Path) -> bool:
    """A scenario argument that names a CSV of detected heads rather than a scenario."""
    return Path(name_or_path).suffix.lower() == ".csv"


def read(name_or_path: str | Path, csv_frame: str | None = None) -> tuple[Path, str]:
    """A scenario file's path and TOML text, with one-line errors for a missing or unreadable file.

    A ``.csv`` file of detected heads stands for the scenario that reads it in ``csv_frame``
    (world by default) with safpick's defaults for everything else; its text is that scenario's.
    """
    if is_csv_of_heads(name_or_path):
        return Path(name_or_path), csv_scenario_text(Path(name_or_path), csv_frame or "world")
    if csv_frame is not None:
        raise ScenarioError(
            f"{name_or_path}: --frame applies to a CSV of heads given as the scenario; "
            "a scenario file sets field.frame"
        )
    path = resolve_path(name_or_path)
    return path, read_user_text(path, "scenario file", error=ScenarioError)


def csv_scenario_text(csv_file: Path, frame: str) -> str:
    """The scenario a CSV of heads stands for: its heads in ``frame``, every other key a default."""
    if frame not in CSV_FRAMES:
        raise ScenarioError(f"--frame {frame}: must be one of {', '.join(CSV_FRAMES)}")
    # json.dumps writes a valid TOML basic string: quotes and backslashes escaped.
    return (
        "# A CSV of detected heads given as the scenario: safpick's defaults for everything else.\n"
        f"[scenario]\nname = {json.dumps(csv_file.stem)}\n"
        f'[field]\nkind = "csv"\npath = {json.dumps(csv_file.name)}\nframe = "{frame}"\n'
    )


_TOP_TABLES = ("scenario", "field", "robot", "motion", "crop", "picking", "perception", "sim", "trial")


def loads(
    text: str, source: str = "<string>", path: Path | None = None, field_text: str | None = None
) -> Scenario:
    """A scenario from its TOML ``text``; ``path`` (the file it came from) names an unnamed scenario
    and anchors a CSV field's relative path; ``field_text`` is that CSV's contents where they travel
    with the text (a sweep's run) instead of being read from disk."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{source}: malformed TOML: {exc}") from None
    for key in data:
        if key not in _TOP_TABLES:
            raise ScenarioError(
                f"{source}: unknown table or key '{key}' (known tables: {', '.join(_TOP_TABLES)})"
            )
        if not isinstance(data[key], dict):
            raise ScenarioError(f"{source}: '{key}' must be a table, got {data[key]!r}")
    meta = _take(data, "scenario", source)
    name = meta.pop("name", path.stem if path else "scenario")
    description = meta.pop("description", "")
    seed = meta.pop("seed", 0)
    _reject_unknown(meta, "scenario", source, ("name", "description", "seed"))
    if not isinstance(name, str):
        raise ScenarioError(f"{source}: scenario.name must be a string, got {name!r}")
    if not isinstance(description, str):
        raise ScenarioError(f"{source}: scenario.description must be a string, got {description!r}")
    if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
        raise ScenarioError(f"{source}: scenario.seed must be a non-negative integer, got {seed!r}")

    field_table = _take(data, "field", source)
    kind = field_table.pop("kind", "sampled")
    if kind == "sampled":
        field_cfg = _build(SampledFieldConfig, field_table, "field", source)
    elif kind == "explicit":
        if field_table.get("frame", "arm") == "arm" and "mapping_scale" in field_table:
            raise ScenarioError(f"{source}: field.mapping_scale applies only with field.frame = 'unit_cube'")
        field_cfg = _build(ExplicitFieldConfig, field_table, "field", source)
    elif kind == "csv":
        config = _build(CsvFieldConfig, field_table, "field", source)
        field_cfg = _csv_field(config, source, path, field_text)
    else:
        raise ScenarioError(f"{source}: field.kind = {kind!r}: must be 'sampled', 'explicit' or 'csv'")

    robot, dynamics, chassis, drive = _robot(_take(data, "robot", source), source)
    motion_table = _take(data, "motion", source)
    motion = _build(MotionConfig, motion_table, "motion", source)
    _check_timing_keys(motion, motion_table, source)
    _check_workspace(robot, motion, source)
    _check_not_at_home(field_cfg, robot, source)
    if motion.timing == "drive":
        _check_drives_hold(robot, dynamics, drive, motion, source)

    trial_table = _take(data, "trial", source)
    trial = _build(TrialConfig, trial_table, "trial", source)
    if isinstance(field_cfg, CsvField) and "rows" not in trial_table:
        trial = _every_csv_row(trial, field_cfg, source)
    if trial.stop_overlap >= 2 * robot.workspace_radius:
        raise ScenarioError(
            f"{source}: trial.stop_overlap = {trial.stop_overlap}: must be below the workspace diameter "
            f"(2 x robot.workspace_radius = {2 * robot.workspace_radius})"
        )
    return Scenario(
        name=name,
        description=description,
        seed=seed,
        field=field_cfg,
        robot=robot,
        dynamics=dynamics,
        drive=drive,
        chassis=chassis,
        motion=motion,
        crop=_build(CropConfig, _take(data, "crop", source), "crop", source),
        picking=_build(PickingConfig, _take(data, "picking", source), "picking", source),
        perception=_perception(_take(data, "perception", source), field_cfg, source),
        sim=_build(SimConfig, _take(data, "sim", source), "sim", source),
        trial=trial,
        path=path,
    )


def _perception(table: dict, field_cfg: object, source: str) -> PerceptionConfig:
    """The ``[perception]`` table; the heads of an explicit list or a CSV are a detector's output
    already (the paper's come from its binocular camera), so there the default is the ground truth."""
    if not isinstance(field_cfg, SampledFieldConfig) and "kind" not in table:
        table = {**table, "kind": "ground_truth"}
    return _build(PerceptionConfig, table, "perception", source)


def csv_path(config: CsvFieldConfig, path: Path | None) -> Path:
    """Where a CSV field's file is: a relative path is taken from the scenario file's folder."""
    where = Path(config.path)
    return path.parent / where if not where.is_absolute() and path is not None else where


def field_data_text(text: str, path: Path) -> str | None:
    """The CSV a scenario's ``[field]`` reads (its text), or None for other fields: what a sweep's run
    carries beside the scenario's TOML, so that workers need no file and a resume sees an edit."""
    try:
        table = tomllib.loads(text).get("field", {})
        config = CsvFieldConfig(path=table["path"]) if table.get("kind") == "csv" else None
    except (tomllib.TOMLDecodeError, KeyError, TypeError, ValueError, AttributeError):
        return None  # not a readable CSV field: loading the scenario says what is wrong
    if config is None:
        return None
    try:
        return read_text(csv_path(config, path))
    except ValueError as exc:
        raise ScenarioError(f"{path}: field.path: {exc}") from None


def _csv_field(
    config: CsvFieldConfig, source: str, path: Path | None, text: str | None
) -> CsvField | ExplicitFieldConfig:
    """The heads of a CSV field, read now so that every command reports a bad file before any work.

    In the arm frame they are one stop's points, exactly as an explicit list."""
    try:
        heads = read_heads(csv_path(config, path), config.frame, text)
    except ValueError as exc:
        # A CSV given as the scenario is its own source: its message names it; no TOML key to add.
        said = str(exc)
        raise ScenarioError(
            said if said.startswith(f"{source}:") else f"{source}: field.path: {said}"
        ) from None
    if config.frame == "arm":
        if config.row_length:
            raise ScenarioError(f"{source}: field.row_length applies only with field.frame = 'world'")
        try:  # the explicit list's own checks (distinct heads, at most a stop's worth), on the file
            return ExplicitFieldConfig(points=tuple(tuple(map(float, p)) for p in heads.positions))
        except ValueError as exc:
            raise ScenarioError(f"{source}: {exc} (the CSV's rows, in file order)") from None
    return CsvField(config, heads)


def _robot(
    robot_table: dict, source: str
) -> tuple[DeltaGeometry, ArmDynamics, ChassisGeometry, ShoulderDrive]:
    """The ``[robot]`` table and its sub-tables, each checked, and the drive against the rest."""
    dynamics_table = robot_table.pop("dynamics", {})
    chassis_table = robot_table.pop("chassis", {})
    drive_table = robot_table.pop("drive", {})
    for sub, value in (("dynamics", dynamics_table), ("chassis", chassis_table), ("drive", drive_table)):
        if not isinstance(value, dict):
            raise ScenarioError(f"{source}: robot.{sub} must be a table, got {value!r}")
    robot = _build(DeltaGeometry, robot_table, "robot", source)
    dynamics = _build(ArmDynamics, dynamics_table, "robot.dynamics", source)
    chassis = _build(ChassisGeometry, chassis_table, "robot.chassis", source)
    drive = _build(ShoulderDrive, drive_table, "robot.drive", source)
    _check_drive(robot, dynamics, drive, drive_table, source)
    return robot, dynamics, chassis, drive


def _every_csv_row(trial: TrialConfig, field_cfg: CsvField, source: str) -> TrialConfig:
    """A CSV of heads is worked on every row it holds, unless ``trial.rows`` says otherwise."""
    try:
        return dataclasses.replace(trial, rows=field_cfg.heads.n_rows)
    except ValueError as exc:
        raise ScenarioError(f"{source}: {exc} (the CSV holds {field_cfg.heads.n_rows} rows)") from None


def _check_not_at_home(field_cfg: object, robot: DeltaGeometry, source: str) -> None:
    """An explicit head at the arm's home pose: every tour starts and ends there, so it cannot be
    one of the tour's stops (the planners' instances refuse it too, without naming the file)."""
    if not isinstance(field_cfg, ExplicitFieldConfig):
        return
    at_home = np.flatnonzero(
        np.all(np.isclose(field_cfg.arm_points(robot), robot.home_tcp, atol=1e-9), axis=1)
    )
    if at_home.size:
        raise ScenarioError(
            f"{source}: field.points[{int(at_home[0])}] is the arm's home pose "
            f"{[round(float(c), 6) for c in robot.home_tcp]}: a head cannot be where every tour starts"
        )


def _check_drive(
    robot: DeltaGeometry, dynamics: ArmDynamics, drive: ShoulderDrive, drive_table: dict, source: str
) -> None:
    """A gearmotor must turn faster than the moves ask and leave the servo loop some damping; ideal
    drives take no motor or gearbox figures (they would be silently unused)."""
    if not drive.is_gearmotor:
        if unused := sorted(set(drive_table) - {"model"}):
            raise ScenarioError(
                f"{source}: robot.drive.{unused[0]} applies only with robot.drive.model = 'gearmotor'"
            )
        return
    if drive.no_load_speed <= robot.max_joint_velocity:
        raise ScenarioError(
            f"{source}: robot.drive.motor_no_load_speed / gearbox_ratio = {drive.no_load_speed:.3g} rad/s: "
            f"the drive must turn faster than robot.max_joint_velocity ({robot.max_joint_velocity} rad/s)"
        )
    back_emf = drive.peak_torque / drive.no_load_speed
    if dynamics.kv < back_emf:
        raise ScenarioError(
            f"{source}: robot.dynamics.kv = {dynamics.kv}: below the drive's back-EMF damping "
            f"({back_emf:.3g} N m s/rad, peak torque / no-load speed), which the loop's damping includes"
        )


CARTESIAN_ONLY = (
    "tcp_max_speed",
    "tcp_max_acceleration",
    "tcp_max_jerk",
    "approach_acceleration",
    "approach_jerk",
)
"""[motion] keys that only the Cartesian timing reads (the drive timing's limits are the robot's)."""
DRIVE_ONLY = ("blend_radius", "torque_share")


def _check_timing_keys(motion: MotionConfig, table: dict, source: str) -> None:
    """A [motion] key the chosen timing does not read is refused: it would be silently unused."""
    unused = CARTESIAN_ONLY if motion.timing == "drive" else DRIVE_ONLY
    other = "cartesian" if motion.timing == "drive" else "drive"
    if found := [key for key in unused if key in table]:
        raise ScenarioError(f"{source}: motion.{found[0]} applies only with motion.timing = '{other}'")


def _check_drives_hold(
    robot: DeltaGeometry, dynamics: ArmDynamics, drive: ShoulderDrive, motion: MotionConfig, source: str
) -> None:
    """Drive timing plans within what the drives give: they must at least hold the arm still
    everywhere picks move (the physics would sag, the timing has no feasible move)."""
    timing = ArmTiming.of(robot, dynamics, drive, motion.torque_share)
    if not timing.carries_weight:
        return
    grid = workspace_grid(motion_envelope(robot, motion), spacing=0.03)
    angles, _ = ik(robot, grid)
    need = float(np.abs(holding_torques(robot, dynamics, angles)).max())
    if need >= timing.torque_at_rest:
        raise ScenarioError(
            f"{source}: robot.drive: the shoulders need up to {need:.3g} N m to hold the arm, above the "
            f"{timing.torque_at_rest:.3g} N m the timing may use at rest (motion.torque_share of the peak "
            "torque, less Coulomb friction): motion.timing = 'drive' cannot plan a move (raise "
            "motor_peak_torque or gearbox_ratio)"
        )


def _check_workspace(robot: DeltaGeometry, motion: MotionConfig, source: str) -> None:
    """The arm must reach the workspace cylinder and the room above it that picks move through.

    Approach points sit ``approach_distance`` above a head and arches rise
    ``arch_clearance`` above those, so the checked cylinder is taller than the
    workspace by both.
    """
    envelope = motion_envelope(robot, motion)
    headroom = envelope.workspace_top - robot.workspace_top
    grid = workspace_grid(envelope, spacing=0.03)
    reasons = check_reach(envelope, grid)
    bad = np.flatnonzero(reasons != Reach.OK)
    if len(bad):
        worst = grid[bad[0]]
        raise ScenarioError(
            f"{source}: [robot] the arm cannot reach {100 * len(bad) / len(grid):.0f}% of its workspace "
            f"cylinder and the {headroom:.2f} m above it that picks move through "
            f"(e.g. [{worst[0]:.3f}, {worst[1]:.3f}, {worst[2]:.3f}] m: "
            f"{Reach(reasons[bad[0]]).description}); change robot.workspace_radius, "
            "robot.workspace_height, robot.workspace_top or the arm's dimensions"
        )


def _take(data: dict, table: str, source: str) -> dict:
    return dict(data.get(table, {}))


def _reject_unknown(table: dict, name: str, source: str, known: typing.Iterable[str]) -> None:
    if table:
        key = next(iter(table))
        raise ScenarioError(f"{source}: unknown key '{name}.{key}' (known: {', '.join(sorted(known))})")


def _coerce(value: object, annotation: object, key: str, source: str) -> object:
    """Check a TOML value against a dataclass field type; ints are accepted as floats."""
    origin = typing.get_origin(annotation)
    if annotation is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ScenarioError(f"{source}: {key} = {value!r}: expected a number")
        try:
            return float(value)
        except OverflowError:  # a TOML integer of 309 digits or more
            raise ScenarioError(f"{source}: {key} = {value}: beyond any floating-point number") from None
    if annotation is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ScenarioError(f"{source}: {key} = {value!r}: expected an integer")
        return value
    if annotation is str:
        if not isinstance(value, str):
            raise ScenarioError(f"{source}: {key} = {value!r}: expected a string")
        return value
    if annotation is bool:
        if not isinstance(value, bool):
            raise ScenarioError(f"{source}: {key} = {value!r}: expected true or false")
        return value
    if origin is tuple:
        if not isinstance(value, list):
            raise ScenarioError(f"{source}: {key} = {value!r}: expected an array")
        args = typing.get_args(annotation)
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_coerce(v, args[0], f"{key}[{i}]", source) for i, v in enumerate(value))
        if len(value) != len(args):
            raise ScenarioError(f"{source}: {key} = {value!r}: expected {len(args)} values")
        return tuple(
            _coerce(v, a, f"{key}[{i}]", source) for i, (v, a) in enumerate(zip(value, args, strict=True))
        )
    raise TypeError(f"no TOML conversion for {key}: {annotation!r}")  # a config field of a new type


def _build(cls: type, table: dict, name: str, source: str) -> object:
    hints = typing.get_type_hints(cls)
    fields = {f.name for f in dataclasses.fields(cls) if f.init}
    kwargs = {}
    for key, value in table.items():
        if key not in fields:
            raise ScenarioError(f"{source}: unknown key '{name}.{key}' (known: {', '.join(sorted(fields))})")
        kwargs[key] = _coerce(value, hints[key], f"{name}.{key}", source)
    try:
        return cls(**kwargs)
    except ValueError as exc:
        message = str(exc)
        # Dataclass messages name their own class ("DeltaGeometry.x ..."); say the table instead.
        message = message.replace(f"{cls.__name__}.", f"{name}.")
        raise ScenarioError(f"{source}: {message}") from None
