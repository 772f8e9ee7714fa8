"""Scenario files: TOML, one table per component, validated into frozen dataclasses.

Tables (every key optional; defaults are the documented physical defaults)::

    [scenario]        name, description, seed
    [field]           kind = "sampled" (SampledFieldConfig keys) or "explicit"
                      (points, frame = "arm" | "unit_cube", mapping_scale)
    [robot]           DeltaGeometry keys (SI units, angles in rad)
    [robot.dynamics]  ArmDynamics keys
    [robot.chassis]   ChassisGeometry keys
    [motion]          MotionConfig keys
    [sim]             SimConfig keys
    [trial]           TrialConfig keys

Unknown tables and keys, wrong types and bad values are rejected with a
:class:`ScenarioError` whose one-line message names the file, the key and the
value (PyVRP's ``SolveParams.from_file`` does the same).
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
import typing
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from sim.arm_model import ArmDynamics, ChassisGeometry
from sim.field import SampledFieldConfig, UnitCubeMapping
from sim.robot import DeltaGeometry, Reach, check_reach, workspace_grid

SCENARIO_DIR = Path(__file__).resolve().parent.parent / "scenarios"
DEFAULT_SCENARIO = "field-yuhong1"


class ScenarioError(ValueError):
    """A scenario file or value is wrong; the message is one line meant for the user."""


@dataclass(frozen=True)
class ExplicitFieldConfig:
    """Heads given one by one, for a single stop with the chassis at x = 0.

    ``frame = "arm"``: metres in the arm frame (sim.robot). ``frame = "unit_cube"``:
    the seed paper's normalised coordinates, mapped into the workspace by
    :class:`sim.field.UnitCubeMapping` with ``mapping_scale`` metres per unit.
    """

    points: tuple[tuple[float, float, float], ...] = ()
    frame: str = "arm"
    mapping_scale: float = 0.30

    def __post_init__(self) -> None:
        if self.frame not in ("arm", "unit_cube"):
            raise ValueError(f"field.frame must be 'arm' or 'unit_cube', got {self.frame!r}")
        if len(self.points) == 0:
            raise ValueError("field.points must hold at least one [x, y, z] point")
        for i, point in enumerate(self.points):
            if len(point) != 3:
                raise ValueError(f"field.points[{i}] must be [x, y, z], got {list(point)!r}")
            if not all(isinstance(c, int | float) and math.isfinite(c) for c in point):
                raise ValueError(f"field.points[{i}] must be finite numbers, got {list(point)!r}")
        if not (math.isfinite(self.mapping_scale) and self.mapping_scale > 0):
            raise ValueError(f"field.mapping_scale must be positive, got {self.mapping_scale!r}")

    def mapping(self, geometry: DeltaGeometry) -> UnitCubeMapping:
        return UnitCubeMapping.for_workspace(geometry, self.mapping_scale)

    def arm_points(self, geometry: DeltaGeometry) -> np.ndarray:
        pts = np.asarray(self.points, dtype=np.float64)
        return self.mapping(geometry).to_arm(pts) if self.frame == "unit_cube" else pts


@dataclass(frozen=True)
class MotionConfig:
    """How a pick moves (used by the motion model; validated here)."""

    transfer: str = "arch"
    """'direct' (straight to the next approach point) or 'arch' (lift, traverse, descend)."""
    arch_clearance: float = 0.04
    """Arch apex above the higher of the two approach points (m)."""
    approach_distance: float = 0.03
    """Straight approach and retreat along the nozzle axis (m)."""
    dwell_time: float = 0.25
    """Suction dwell at the capitulum (s)."""
    pick_tolerance: float = 0.003
    """TCP distance to the capitulum that counts as on target during the dwell (m)."""
    tcp_max_speed: float = 0.55
    """Transfer speed limit of the TCP (m/s); keeps the shoulders under 5 rad/s (sim/motion.py)."""
    tcp_max_acceleration: float = 4.5
    """Transfer acceleration limit (m/s^2)."""
    tcp_max_jerk: float = 120.0
    """Transfer jerk limit (m/s^3)."""
    approach_speed: float = 0.25
    """Speed limit of the approach and retreat along the nozzle axis (m/s): gentle near the flower."""
    approach_acceleration: float = 3.0
    approach_jerk: float = 60.0
    settle_timeout: float = 0.5
    """Longest wait for the TCP to come within pick_tolerance before a dwell (s); then the pick fails."""

    def __post_init__(self) -> None:
        if self.transfer not in ("direct", "arch"):
            raise ValueError(f"motion.transfer must be 'direct' or 'arch', got {self.transfer!r}")
        for key in (
            "tcp_max_speed",
            "tcp_max_acceleration",
            "tcp_max_jerk",
            "approach_speed",
            "approach_acceleration",
            "approach_jerk",
            "settle_timeout",
        ):
            value = getattr(self, key)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"motion.{key} must be positive, got {value!r}")
        for key in ("arch_clearance", "approach_distance", "dwell_time"):
            value = getattr(self, key)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"motion.{key} must be >= 0, got {value!r}")
        if not (math.isfinite(self.pick_tolerance) and self.pick_tolerance > 0):
            raise ValueError(f"motion.pick_tolerance must be positive, got {self.pick_tolerance!r}")


_INTEGRATORS = ("euler", "implicit", "implicitfast", "rk4")
_SOLVERS = ("newton", "cg", "pgs")


@dataclass(frozen=True)
class SimConfig:
    """Physics timing and solver. ``control_dt`` must be a whole number of timesteps."""

    timestep: float = 0.002
    """Physics step (s). 2 ms meets the settling and loop-closure checks (tests/test_physics.py)
    and keeps a stop cell with crop contacts above 50x real time (benchmarks/bench_cell.py)."""
    control_dt: float = 0.002
    integrator: str = "implicitfast"
    solver: str = "newton"
    iterations: int = 50
    ls_iterations: int = 20

    def __post_init__(self) -> None:
        if not (math.isfinite(self.timestep) and 0 < self.timestep <= 0.01):
            raise ValueError(f"sim.timestep must lie in (0, 0.01] s, got {self.timestep!r}")
        if not (math.isfinite(self.control_dt) and self.control_dt > 0):
            raise ValueError(f"sim.control_dt must be positive, got {self.control_dt!r}")
        ratio = self.control_dt / self.timestep
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise ValueError(
                f"sim.control_dt ({self.control_dt}) must be a whole multiple of sim.timestep "
                f"({self.timestep})"
            )
        if self.integrator not in _INTEGRATORS:
            raise ValueError(f"sim.integrator must be one of {_INTEGRATORS}, got {self.integrator!r}")
        if self.solver not in _SOLVERS:
            raise ValueError(f"sim.solver must be one of {_SOLVERS}, got {self.solver!r}")
        for key in ("iterations", "ls_iterations"):
            if getattr(self, key) < 1:
                raise ValueError(f"sim.{key} must be >= 1, got {getattr(self, key)!r}")

    @property
    def n_substeps(self) -> int:
        return round(self.control_dt / self.timestep)


@dataclass(frozen=True)
class TrialConfig:
    """Where the chassis stops along the worked row."""

    stop_overlap: float = 0.10
    """Overlap of consecutive workspace discs along the row (m)."""
    rows: int = 1
    """Rows worked in a trial; each is sampled independently from the field settings."""
    drive_speed: float = 0.40
    """Chassis speed limit between stops (m/s). ASSUMED: a slow field crawl; the paper gives none."""
    drive_acceleration: float = 0.50
    """Chassis acceleration limit (m/s^2), ASSUMED, gentle for a 260 kg chassis on soil."""
    drive_jerk: float = 2.0
    """Chassis jerk limit (m/s^3), ASSUMED."""
    arrive_tolerance: float = 0.001
    """The chassis has arrived when within this distance of the stop (m) ..."""
    arrive_speed: float = 0.005
    """... and slower than this (m/s); picking then starts from the measured position."""
    arrive_timeout: float = 3.0
    """Longest wait for the chassis to settle after its profile ends (s)."""
    row_change_time: float = 30.0
    """Headland turn from one row's end to the next row's start (s), ASSUMED; added to driving time."""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.stop_overlap) and self.stop_overlap >= 0):
            raise ValueError(f"trial.stop_overlap must be >= 0, got {self.stop_overlap!r}")
        if not (isinstance(self.rows, int) and not isinstance(self.rows, bool) and self.rows >= 1):
            raise ValueError(f"trial.rows must be an integer >= 1, got {self.rows!r}")
        for key in ("drive_speed", "drive_acceleration", "drive_jerk", "arrive_tolerance", "arrive_speed"):
            value = getattr(self, key)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"trial.{key} must be positive, got {value!r}")
        for key in ("arrive_timeout", "row_change_time"):
            value = getattr(self, key)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"trial.{key} must be >= 0, got {value!r}")


@dataclass(frozen=True)
class Scenario:
    name: str
    field: SampledFieldConfig | ExplicitFieldConfig
    description: str = ""
    seed: int = 0
    robot: DeltaGeometry = field(default_factory=DeltaGeometry)
    dynamics: ArmDynamics = field(default_factory=ArmDynamics)
    chassis: ChassisGeometry = field(default_factory=ChassisGeometry)
    motion: MotionConfig = field(default_factory=MotionConfig)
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

    def with_seed(self, seed: int) -> Scenario:
        return dataclasses.replace(self, seed=seed)


def resolve_path(name_or_path: str | Path) -> Path:
    """A file path, or the name of a shipped scenario (``paper-25`` -> scenarios/paper-25.toml)."""
    path = Path(name_or_path)
    if path.suffix == ".toml" or path.exists():
        return path
    shipped = SCENARIO_DIR / f"{name_or_path}.toml"
    if shipped.exists():
        return shipped
    known = ", ".join(shipped_names())
    raise ScenarioError(f"{name_or_path}: no such scenario file or shipped scenario (shipped: {known})")


def shipped_names() -> list[str]:
    return sorted(p.stem for p in SCENARIO_DIR.glob("*.toml"))


def load(name_or_path: str | Path) -> Scenario:
    path, text = read(name_or_path)
    return loads(text, source=str(path), path=path)


def read(name_or_path: str | Path) -> tuple[Path, str]:
    """A scenario file's path and TOML text, with one-line errors for a missing or unreadable file."""
    path = resolve_path(name_or_path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ScenarioError(f"{path}: file not found") from None
    except IsADirectoryError:
        raise ScenarioError(f"{path}: is a directory, not a scenario file") from None
    except OSError as exc:
        raise ScenarioError(f"{path}: cannot read ({exc.strerror})") from None
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"{path}: not UTF-8 text (byte {exc.start})") from None
    return path, text


_TOP_TABLES = ("scenario", "field", "robot", "motion", "sim", "trial")


def loads(text: str, source: str = "<string>", path: Path | None = None) -> Scenario:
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
    else:
        raise ScenarioError(f"{source}: field.kind = {kind!r}: must be 'sampled' or 'explicit'")

    robot_table = _take(data, "robot", source)
    dynamics_table = robot_table.pop("dynamics", {})
    chassis_table = robot_table.pop("chassis", {})
    for sub, value in (("dynamics", dynamics_table), ("chassis", chassis_table)):
        if not isinstance(value, dict):
            raise ScenarioError(f"{source}: robot.{sub} must be a table, got {value!r}")
    robot = _build(DeltaGeometry, robot_table, "robot", source)
    dynamics = _build(ArmDynamics, dynamics_table, "robot.dynamics", source)
    chassis = _build(ChassisGeometry, chassis_table, "robot.chassis", source)
    motion = _build(MotionConfig, _take(data, "motion", source), "motion", source)
    _check_workspace(robot, motion, source)

    trial = _build(TrialConfig, _take(data, "trial", source), "trial", source)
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
        chassis=chassis,
        motion=motion,
        sim=_build(SimConfig, _take(data, "sim", source), "sim", source),
        trial=trial,
        path=path,
    )


def _check_workspace(robot: DeltaGeometry, motion: MotionConfig, source: str) -> None:
    """The arm must reach the workspace cylinder and the room above it that picks move through.

    Approach points sit ``approach_distance`` above a head and arches rise
    ``arch_clearance`` above those, so the checked cylinder is taller than the
    workspace by both.
    """
    from sim.motion import motion_envelope  # sim.motion imports this module's MotionConfig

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
        return float(value)
    if annotation is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ScenarioError(f"{source}: {key} = {value!r}: expected an integer")
        return value
    if annotation is str:
        if not isinstance(value, str):
            raise ScenarioError(f"{source}: {key} = {value!r}: expected a string")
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
