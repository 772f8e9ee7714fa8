"""What ``safpick scene`` reports about a built cell: its size, field, stops and a step check.

:func:`summarise_scene` turns a :class:`~sim.cell.Cell` (and optionally the
:class:`~sim.excite.StepReport` of :func:`step_check`) into a
:class:`SceneSummary`: typed, printable as the summary's lines and as the JSON
``scene --json`` writes (``to_json`` keeps that file's keys and their order).
:func:`mjcf_files` are the files of the compiled cell exported with its meshes beside it.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from safpick.sim.arm_model import MAX_LOOP_GAP, SimConfig
from safpick.sim.camera import PerceptionConfig, StereoRig
from safpick.sim.cell import Cell, build_cell, make_field, make_stops, stop_window
from safpick.sim.excite import StepReport, play_reference, random_smooth_reference
from safpick.sim.field import Stop
from safpick.sim.robot import Reach
from safpick.sim.scenario import Scenario

MAX_TILT_DEG = 1.0
"""A step check fails above this platform tilt (deg): the loops let the platform rotate."""
STEP_SEGMENT_S = 0.6
"""Length of each random smooth shoulder move of the step check (s)."""


@dataclass(frozen=True)
class ModelSize:
    """The compiled MuJoCo model's size and timing."""

    bodies: int
    dof: int
    nq: int
    equality_constraints: int
    actuators: int
    geoms: int
    crop_collision_geoms: int
    arm_collision_geoms: int
    sensors: int
    timestep_s: float
    control_dt_s: float
    n_substeps: int


@dataclass(frozen=True)
class FieldSize:
    kind: object
    """The field's ``metadata["kind"]`` (None where it has none)."""
    heads: int
    plants: int
    worked_row_heads: int
    pickable_at_no_stop: int
    """Worked-row heads that no stop can pick (under no stop's workspace, or out of reach from every
    stop that sees them): a trial counts them unreachable. Many of a CSV's heads here usually mean
    a wrong frame, row or offset."""


@dataclass(frozen=True)
class StopSummary:
    index: int
    chassis_x_m: float
    in_workspace: int
    reachable: int
    unreachable: int
    """Heads over the workspace's footprint (or listed for the stop) that no pick can reach."""
    unreachable_by_reason: dict[str, int]
    """Those heads counted by :class:`~sim.robot.Reach` reason name."""


@dataclass(frozen=True)
class StepCheck:
    """A few seconds of random smooth shoulder moves: step rate and how well the loops held."""

    simulated_s: float
    steps: int
    steps_per_second: float
    real_time_factor: float
    max_loop_violation_mm: float
    max_platform_tilt_deg: float
    max_tracking_error_mm: float
    warnings: dict[str, int]
    finite: bool
    stop: int

    def problems(self) -> list[str]:
        """Why the physics cannot be trusted at this timestep; empty if it can."""
        problems = []
        if not self.finite or self.warnings:
            problems.append("the simulation diverged or warned")
        if self.max_loop_violation_mm > MAX_LOOP_GAP * 1e3:
            problems.append(
                f"loop-closure gap {self.max_loop_violation_mm:.2f} mm exceeds {MAX_LOOP_GAP * 1e3:g} mm"
            )
        if self.max_platform_tilt_deg > MAX_TILT_DEG:
            tilt = self.max_platform_tilt_deg
            problems.append(f"platform tilt {tilt:.2f} deg exceeds {MAX_TILT_DEG:g} deg")
        return problems

    def line(self) -> str:
        return (
            f"step      {self.simulated_s:.2f} s of random smooth shoulder moves at stop {self.stop}: "
            f"{self.steps_per_second:,.0f} steps/s ({self.real_time_factor:.1f}x real time), "
            f"loop gap <= {self.max_loop_violation_mm:.3f} mm, "
            f"tilt <= {self.max_platform_tilt_deg:.3f} deg, "
            f"tracking <= {self.max_tracking_error_mm:.2f} mm, warnings: {self.warnings or 'none'}"
        )


@dataclass(frozen=True)
class SceneSummary:
    scenario: str
    file: str | None
    seed: int
    model: ModelSize
    field: FieldSize
    stops: list[StopSummary]
    paper_units_per_metre: float | None
    seed_note: str | None
    step: StepCheck | None = None
    row: int = 0
    """The row shown (``scene --row``): the field, stops and counts are that row's."""
    camera: str = ""
    """What the planner sees: the stereo rig and when it looks, or the ground truth."""

    def to_json(self) -> dict:
        """The dict ``scene --json`` writes (no ``step`` key without a step check)."""
        summary = asdict(self)
        if self.step is None:
            del summary["step"]
        return summary

    def lines(self) -> list[str]:
        """The summary as ``safpick scene`` prints it."""
        m, f = self.model, self.field
        plants = f" on {f.plants} plants" if f.plants else " (explicit list)"
        if f.kind == "csv":
            plants = " (detected, from a CSV)"
        lines = [
            f"scenario  {self.scenario} (seed {self.seed}, row {self.row})  {self.file or ''}",
            f"model     {m.bodies} bodies, {m.dof} dof (nq {m.nq}), "
            f"{m.equality_constraints} loop-closure equalities, {m.actuators} actuators, "
            f"{m.geoms} geoms ({m.arm_collision_geoms} arm and {m.crop_collision_geoms} crop "
            f"collision geoms), {m.sensors} sensors",
            f"timing    timestep {m.timestep_s * 1e3:g} ms, control every {m.control_dt_s * 1e3:g} ms "
            f"({m.n_substeps} substeps)",
            f"field     {f.heads} heads{plants}; {f.worked_row_heads} on the worked row, "
            f"{f.pickable_at_no_stop} pickable at no stop",
        ]
        if f.kind == "csv" and f.pickable_at_no_stop:
            lines.append(
                f"warning   {f.pickable_at_no_stop} of the CSV's {f.worked_row_heads} heads on row "
                f"{self.row} can be picked at no stop: check the file's frame and coordinates"
            )
        if self.camera:
            lines.append(f"camera    {self.camera}")
        if self.seed_note:
            lines.append(f"note      {self.seed_note}")
        if self.paper_units_per_metre:
            lines.append(f"units     1 m = {self.paper_units_per_metre:.4g} paper units (unit-cube mapping)")
        lines += self._stop_lines()
        if self.step is not None:
            lines.append(self.step.line())
        return lines

    def _stop_lines(self) -> list[str]:
        lines = ["stops     stop  chassis_x/m  in_workspace  reachable  not_pickable"]
        for s in self.stops:
            why = ", ".join(f"{n}: {Reach[k].description}" for k, n in s.unreachable_by_reason.items())
            lines.append(
                f"          {s.index:>4}  {s.chassis_x_m:>11.3f}  {s.in_workspace:>12}  "
                f"{s.reachable:>9}  {s.unreachable:>12}" + (f"  ({why})" if why else "")
            )
        lines.append(
            "          not_pickable: heads over the workspace's footprint (or listed for the stop) "
            "that no pick can reach, by reason"
        )
        if len(self.stops) > 1:
            mean = np.mean([s.in_workspace for s in self.stops])
            lines.append(f"          mean heads in workspace per stop: {mean:.1f}")
        return lines


PHYSICS_CHECK_S = 2.0
"""Seconds of the step check a run or a trial applies to a scenario that changes ``[sim]``."""


def check_physics(scenario: Scenario) -> None:
    """Refuse ``[sim]`` settings under which the step check fails (the test ``safpick scene --step``
    applies: the simulation finite and silent, loop gaps within 1 mm, tilt within 1 deg), before a
    run or a trial does any work; a ValueError naming the keys. The shipped settings pass it (tested),
    so only a scenario that changes them pays the 2 s of simulation."""
    if scenario.sim == SimConfig():
        return
    field_ = make_field(scenario)
    stop = make_stops(scenario, field_)[0]
    window = None if scenario.is_explicit else stop_window(scenario, stop)
    cell = build_cell(scenario, field_, crop_window=window, context=False)
    check = _step_check(step_check(cell, 0, PHYSICS_CHECK_S), 0)
    if problems := check.problems():
        sim = scenario.sim
        raise ValueError(
            f"[sim] timestep = {sim.timestep:g}, control_dt = {sim.control_dt:g}: the physics cannot be "
            f"trusted ({'; '.join(problems)} in {PHYSICS_CHECK_S:g} s of random moves; "
            "`safpick scene --step 2` shows the check); try a smaller timestep"
        )


def step_check(cell: Cell, stop_index: int, seconds: float) -> StepReport:
    """Play ``seconds`` of random smooth shoulder moves (seeded by the scenario) at one stop."""
    sc = cell.scenario
    data = cell.make_data(cell.stops[stop_index].chassis_x)
    reference = random_smooth_reference(
        sc.robot, seconds, sc.sim.control_dt, np.random.default_rng(sc.seed), segment_time=STEP_SEGMENT_S
    )
    return play_reference(cell, data, reference)


def summarise_scene(
    cell: Cell, step_report: StepReport | None = None, stop_index: int = 0, row: int = 0
) -> SceneSummary:
    """The summary of a cell built for ``row``; with ``step_report`` (played at ``stop_index``) its
    step check too."""
    sc = cell.scenario
    return SceneSummary(
        scenario=sc.name,
        file=str(sc.path) if sc.path else None,
        seed=sc.seed,
        model=_model_size(cell),
        field=_field_size(cell),
        stops=[_stop_summary(stop) for stop in cell.stops],
        paper_units_per_metre=(1.0 / sc.paper_mapping.scale) if sc.paper_mapping else None,
        seed_note=(
            "the explicit field does not depend on the seed"
            if sc.is_explicit
            else "the detected heads do not depend on the seed"
            if cell.field.metadata.get("kind") == "csv"
            else None
        ),
        step=_step_check(step_report, stop_index) if step_report is not None else None,
        row=row,
        camera=_camera_line(sc.perception),
    )


def _camera_line(config: PerceptionConfig) -> str:
    if not config.enabled:
        return "none: the planner sees the ground truth ([perception] kind = 'ground_truth')"
    width, height = StereoRig(config).image_size
    every = f"every {config.redetect_every} head(s)"
    return (
        f"stereo, baseline {1e3 * config.baseline:g} mm, {config.horizontal_fov:g} x {config.vertical_fov:g} "
        f"deg, {width} x {height} px; looks before planning and {every}, replan {config.replan}"
    )


def _model_size(cell: Cell) -> ModelSize:
    model, sim = cell.model, cell.scenario.sim
    return ModelSize(
        bodies=model.nbody,
        dof=model.nv,
        nq=model.nq,
        equality_constraints=model.neq,
        actuators=model.nu,
        geoms=model.ngeom,
        crop_collision_geoms=int(np.sum(model.geom_contype != 0)),
        arm_collision_geoms=int(np.sum(model.geom_conaffinity != 0)),
        sensors=model.nsensor,
        timestep_s=model.opt.timestep,
        control_dt_s=sim.control_dt,
        n_substeps=sim.n_substeps,
    )


def _field_size(cell: Cell) -> FieldSize:
    field_ = cell.field
    pickable = {int(h) for stop in cell.stops for h in stop.reachable}
    return FieldSize(
        kind=field_.metadata.get("kind"),
        heads=field_.n_heads,
        plants=field_.n_plants,
        worked_row_heads=len(field_.worked_row_heads()),
        pickable_at_no_stop=len(set(field_.worked_row_heads().tolist()) - pickable),
    )


def _stop_summary(stop: Stop) -> StopSummary:
    return StopSummary(
        index=stop.index,
        chassis_x_m=round(stop.chassis_x, 6),
        in_workspace=len(stop.in_workspace),
        reachable=len(stop.reachable),
        unreachable=int(sum(stop.unreachable.values())),
        unreachable_by_reason=stop.unreachable,
    )


def _step_check(report: StepReport, stop_index: int) -> StepCheck:
    return StepCheck(
        simulated_s=report.seconds,
        steps=report.steps,
        steps_per_second=report.steps_per_second,
        real_time_factor=report.real_time_factor,
        max_loop_violation_mm=report.max_loop_violation * 1e3,
        max_platform_tilt_deg=float(np.degrees(report.max_tilt)),
        max_tracking_error_mm=report.max_tracking_error * 1e3,
        warnings=report.warnings,
        finite=report.finite,
        stop=stop_index,
    )


def mjcf_files(cell: Cell, path: Path) -> list[tuple[Path, str | bytes]]:
    """The files of the cell exported as MJCF at ``path``: its meshes (first), then the XML.

    The meshes go into ``<stem>_meshes/`` beside the XML, which names that folder,
    so the export is portable. The caller writes them (and reports failures).
    """
    mesh_dir = Path(cell.spec.meshdir)
    xml = cell.spec.to_xml().replace(f'meshdir="{mesh_dir}"', f'meshdir="{path.stem}_meshes"')
    meshes = [
        (path.parent / f"{path.stem}_meshes" / mesh.name, mesh.read_bytes())
        for mesh in sorted(mesh_dir.glob("*.stl"))
    ]
    return [*meshes, (path, xml)]
