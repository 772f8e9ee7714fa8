"""The ``safpick`` command line.

Every user mistake (a bad scenario, a missing file, a bad option) ends with one
line on stderr, ``safpick: error: ...``, and exit status 2; no traceback. Output
files are written whole or not at all.
"""

from __future__ import annotations

import ctypes.util
import os
import sys

if (
    sys.platform.startswith("linux")
    and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    and ctypes.util.find_library("EGL")
):
    # No window system: MuJoCo renders offscreen through EGL (scene --png). MuJoCo reads this when it
    # is imported, which the imports below do; without the EGL library the default stays, since a
    # backend whose library is missing would break every command, not only the picture.
    os.environ.setdefault("MUJOCO_GL", "egl")

import argparse
import contextlib
import dataclasses
import json
import math
import shlex
import time
import tomllib
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import TYPE_CHECKING

from safpick.sim import __version__
from safpick.sim.atomic import MACHINE_ERRNOS, read_user_text, write_all_atomically, write_atomically
from safpick.sim.objectives import COST_UNITS, OBJECTIVES
from safpick.sim.scenario import DEFAULT_SCENARIO, ScenarioError, is_csv_of_heads, shipped_names

if TYPE_CHECKING:  # the commands import their modules when they run, to start fast
    from safpick.sim.planner_spec import PlannerSpec
    from safpick.sim.results import RunRecord
    from safpick.sim.sweep import RunSpec
    from safpick.sim.trial import StopRun


class UserError(Exception):
    """A mistake the user can fix; printed as one line."""


def _write_output(path: Path | str, data: str | bytes) -> None:
    """Write a file the user named, whole or not at all (sim.atomic); a failure is one line."""
    path = Path(path)
    if path.is_dir():
        raise UserError(f"{path}: is a directory; give a file name")
    try:
        write_atomically(path, data)
    except OSError as exc:
        raise UserError(f"{path}: cannot write ({exc.strerror or exc})") from None


def _write_files(files: Iterable[tuple[Path, str | bytes]]) -> None:
    """Several files that belong together (a model and its meshes): all of them, or, if one cannot
    be written (a full disk), none, the files they would replace left as they were
    (sim.atomic.write_all_atomically), and no folder made for them left behind."""
    made: list[Path] = []
    staged: list[tuple[Path, str | bytes]] = []
    try:
        for path, data in files:
            path = Path(path)
            if path.is_dir():
                raise UserError(f"{path}: is a directory; give a file name")
            made += reversed([f for f in (path.parent, *path.parent.parents) if not f.exists()])
            staged.append((path, data))
        write_all_atomically(staged)
    except (OSError, UserError) as exc:
        for folder in reversed(sorted(set(made), key=lambda f: len(f.parts))):  # deepest first
            with contextlib.suppress(OSError):
                folder.rmdir()  # only if empty: never a folder the user had files in
        if isinstance(exc, UserError):
            raise
        raise UserError(f"{exc.filename or 'an output file'}: cannot write ({exc.strerror or exc})") from None


def _write_json(path: Path | str, payload: object) -> None:
    """``payload`` as the indented JSON every ``--json`` option writes."""
    _write_output(path, json.dumps(payload, indent=2) + "\n")


def _check_output(path: str | None) -> None:
    """Refuse an output path that cannot be written, before any work is done."""
    if path is None:
        return
    if not path.strip():
        raise UserError("an output file name is empty (give a path, or leave the option out)")
    target = Path(path)
    if target.is_dir():
        raise UserError(f"{path}: is a directory; give a file name")
    _check_folder(target.parent, path)


def _check_folder(folder: Path, label: str) -> None:
    """Refuse a folder that cannot be created or written: its nearest existing ancestor decides."""
    existing = folder
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        raise UserError(f"{label}: {existing} is a file, not a folder")
    if not os.access(existing, os.W_OK):
        raise UserError(f"{label}: cannot write there (no permission in {existing})")


def _load_scenario(name: str, seed: int | None, frame: str | None = None):
    from safpick.sim import scenario as scenario_mod

    loaded = scenario_mod.load(name, frame)
    return loaded.with_seed(seed) if seed is not None else loaded


ROW_HELP = "the row, from 0, as a trial works it: a CSV's row R, or a sampled field's R-th row"


def _check_stop(stop: int, count: int) -> None:
    if not 0 <= stop < count:
        raise UserError(f"--stop {stop}: the scenario has stops 0..{count - 1}")


def _row_field(sc, row: int):
    """The field of the row ``--row`` names, refused in one line if the scenario has no such row."""
    from safpick.sim.trial import row_field

    try:
        sc.check_row(row)
    except ValueError as exc:
        raise UserError(f"--{exc}") from None
    return row_field(sc, row)


def cmd_scene(args: argparse.Namespace) -> int:
    from safpick.sim import cell as cell_mod
    from safpick.sim import scene

    if args.step is not None and not (math.isfinite(args.step) and 0 < args.step <= 3600):
        raise UserError(f"--step must be a number of seconds in (0, 3600], got {args.step}")
    for out in (args.xml, args.json, args.png):
        _check_output(out)
    if args.png and Path(args.png).suffix.lower() != ".png":
        raise UserError(f"--png {args.png}: a picture file must end in .png")
    sc = _load_scenario(args.scenario, args.seed, args.frame)
    cell = cell_mod.build_cell(sc, _row_field(sc, args.row))
    _check_stop(args.stop, len(cell.stops))
    report = scene.step_check(cell, args.stop, args.step) if args.step else None
    summary = scene.summarise_scene(cell, report, args.stop, row=args.row)
    print("\n".join(summary.lines()))
    if args.xml:
        _write_files(scene.mjcf_files(cell, Path(args.xml)))
        print(f"wrote     {args.xml} (meshes in {Path(args.xml).stem}_meshes/)")
    if args.json:
        _write_json(args.json, summary.to_json())
        print(f"wrote     {args.json}")
    if args.png:
        _write_picture(cell, args.stop, args.png)
        print(f"wrote     {args.png} (the robot at stop {args.stop})")
    problems = summary.step.problems() if summary.step is not None else []
    if problems:
        print(f"safpick: error: {'; '.join(problems)} (try a smaller sim.timestep)", file=sys.stderr)
        return 1
    return 0


def _write_picture(cell, stop: int, path: str) -> None:
    from safpick.sim import render

    try:
        render.write_png(cell, stop, path)
    except render.RenderError as exc:
        raise UserError(str(exc)) from None
    except OSError as exc:
        raise UserError(f"{path}: cannot write ({exc.strerror})") from None


def _has_display() -> bool:
    if sys.platform == "darwin" or sys.platform.startswith("win"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def _check_window_system() -> None:
    """MuJoCo's viewer exits the process if GLFW cannot start; find out first, politely."""
    import warnings

    import glfw

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ok = glfw.init()
    if not ok:
        display = os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
        raise UserError(f"cannot open a window on display {display!r}: the window system did not start")
    glfw.terminate()


def cmd_view(args: argparse.Namespace) -> int:
    from safpick.sim import cell as cell_mod

    sc = _load_scenario(args.scenario, args.seed, args.frame)
    if not _has_display():
        raise UserError(
            "no display: 'safpick view' opens a window and needs DISPLAY or WAYLAND_DISPLAY; "
            "on a headless machine use 'safpick scene SCENARIO --xml cell.xml' and open the file elsewhere"
        )
    _check_window_system()
    cell = cell_mod.build_cell(sc)
    import mujoco.viewer

    data = cell.make_data()
    try:
        mujoco.viewer.launch(cell.model, data)
    except Exception as exc:  # GLFW/OpenGL failures surface here as various types
        display = os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
        raise UserError(f"could not open a viewer window on display {display!r}: {exc}") from None
    return 0


def _parse_params(pairs: list[str]) -> dict[str, object]:
    """``key=value`` pairs; values read as TOML literals (numbers, booleans), else strings."""
    from safpick.sim.planner_spec import parse_value

    params: dict[str, object] = {}
    for pair in pairs:
        key, sep, raw = pair.partition("=")
        if not sep or not key.strip():
            raise UserError(f"--param must look like key=value, got {pair!r}")
        params[key.strip()] = parse_value(raw)
    return params


class _ProgressBar:
    """Planner progress as a tqdm bar on stderr (silent when stderr is not a terminal)."""

    def __init__(self, total: int | None, label: str) -> None:
        from tqdm import tqdm

        self.bar = tqdm(total=total, desc=label, unit="eval", leave=False, disable=None)
        self.seen = 0

    def on_progress(self, iteration: int, evaluations: int, best_cost: float) -> None:
        if evaluations > self.seen:
            self.bar.update(evaluations - self.seen)
            self.seen = evaluations
        self.bar.set_postfix(best=f"{best_cost:.5g}", refresh=False)

    def on_redo(self, path: Path, why: str) -> None:
        self.bar.write(f"redo      {path}: {why}", file=sys.stderr)

    def close(self) -> None:
        self.bar.close()


def _planner_seed(args: argparse.Namespace, sc) -> int:
    if args.planner_seed is not None:
        return args.planner_seed
    return sc.seed if args.seed is None else args.seed


def cmd_plan(args: argparse.Namespace) -> int:
    from safpick import planner
    from safpick.planner.budget import WorkTooLarge
    from safpick.sim import cell as cell_mod
    from safpick.sim.instance import stop_problem
    from safpick.sim.planned import assess_plan

    _check_output(args.json)
    if not (math.isfinite(args.optimum_time) and args.optimum_time >= 0):
        raise UserError(f"--optimum-time must be a number of seconds >= 0, got {args.optimum_time}")
    if args.objective == "time" and args.home == "no":
        raise UserError("--home no: the time objective always starts and ends at the arm's home pose")
    sc = _load_scenario(args.scenario, args.seed, args.frame)
    params = _parse_params(args.param or [])
    try:
        solver = planner.get(args.planner, **params)
    except (TypeError, ValueError) as exc:
        raise UserError(str(exc)) from None
    field_ = _row_field(sc, args.row)
    stops = cell_mod.make_stops(sc, field_)
    _check_stop(args.stop, len(stops))
    with_home = {"auto": None, "yes": True, "no": False}[args.home]
    try:
        problem = stop_problem(sc, field_, stops[args.stop], args.objective, with_home)
    except ValueError as exc:
        raise UserError(str(exc)) from None
    bar = _ProgressBar(getattr(solver.params, "evaluations", None), args.planner)
    try:
        result = solver.solve(problem.instance, seed=_planner_seed(args, sc), callback=bar)
    except WorkTooLarge as exc:
        raise UserError(str(exc)) from None
    except Exception as exc:  # a planner (perhaps another package's) failing is one line, not a traceback
        raise UserError(f"planner '{args.planner}' failed: {type(exc).__name__}: {exc}") from None
    finally:
        bar.close()
    planned = assess_plan(sc, problem, result, args.optimum_time)
    print("\n".join(planned.lines()))
    if args.json:
        _write_json(args.json, planned.to_json())
        print(f"wrote     {args.json}")
    return 0


def cmd_run(args: argparse.Namespace) -> int:
    from safpick import planner
    from safpick.sim import scene
    from safpick.sim.cell import make_stops
    from safpick.sim.trial import run_stop

    for out in (args.json, args.replay):
        _check_output(out)
    if args.replay and Path(args.replay).suffix != ".rrd":
        raise UserError(f"--replay {args.replay}: a replay file must end in .rrd")
    if args.replay and args.json and Path(args.replay).resolve() == Path(args.json).resolve():
        raise UserError("--replay and --json name the same file")
    if args.camera_images and not args.replay:
        raise UserError("--camera-images: the images go into the replay; give --replay OUT.rrd too")
    sc = _load_scenario(args.scenario, args.seed, args.frame)
    try:
        scene.check_physics(sc)  # coarse [sim] settings fail here, not as picks of a broken physics
    except ValueError as exc:
        raise UserError(f"{args.scenario}: {exc}") from None
    if args.camera_images and not sc.perception.enabled:
        raise UserError(
            f"--camera-images: scenario '{sc.name}' has no camera ([perception] kind = 'ground_truth')"
        )
    params = _parse_params(args.param or [])
    seed = _planner_seed(args, sc)
    try:
        planner.get(args.planner, **params)  # a bad planner or parameter fails before any work
    except (TypeError, ValueError) as exc:
        raise UserError(str(exc)) from None
    field_ = _row_field(sc, args.row)
    _check_stop(args.stop, len(make_stops(sc, field_)))
    bar = _ProgressBar(None, f"plan {args.planner}")
    try:
        result = run_stop(
            sc,
            args.stop,
            args.planner,
            params,
            seed=seed,
            objective=args.objective,
            field_=field_,
            record=bool(args.replay),
            callback=bar,
            camera_images=args.camera_images,
        )
    except (TypeError, ValueError, RuntimeError) as exc:
        raise UserError(str(exc)) from None
    finally:
        bar.close()
    replay_time = _write_run_replay(args.replay, result) if args.replay else None
    print("\n".join(result.lines(replay_time)))
    if args.replay and replay_time is not None:
        print(f"wrote     {args.replay} (open with: rerun {args.replay})")
    elif args.replay:
        print("replay    not written: the run kept no trace")
    ex = result.execution
    if args.json:
        payload = {
            "scenario": sc.name,
            "stop": result.stop.index,
            "objective": args.objective,
            "seed": seed,
            "planner": result.planner,
            "planner_params": result.plan.params,
            "cost": result.plan.cost,
            "cost_unit": COST_UNITS[args.objective],
            **ex.summary(),
            "planning_time_s": result.plan.planning_time_s,
            **result.perception_summary(),
            "tour": [int(h) for h in result.problem.heads[result.plan.tour.order]],
            "visited": [p.head for p in ex.picks],
            "wall_time_s": result.wall_time_s,
            "real_time_factor": result.real_time_factor,
        }
        _write_json(args.json, payload)
        print(f"wrote     {args.json}")
    if ex.diverged:
        print(f"safpick: error: the simulation diverged: {ex.diverged}", file=sys.stderr)
        return 1
    return 0


def _write_run_replay(path: str, result: StopRun) -> float | None:
    """Write the stop's replay to ``path`` whole or not at all; the seconds it took (None: no trace)."""
    from safpick.sim.atomic import atomic_path
    from safpick.sim.record import record_run

    if result.execution.trace is None:
        return None
    start = time.perf_counter()
    try:
        with atomic_path(path) as tmp:
            record_run(tmp, result)
    except OSError as exc:
        raise UserError(f"{path}: cannot write ({exc.strerror})") from None
    return time.perf_counter() - start


def _field_training_data(config, out: Path, resume: bool) -> tuple[float, dict]:
    """A field run's training stops (cached in OUT/pool.npz), held-out stops and LKH's mean cost
    on them under the run's objective."""
    from safpick.planner.pomo.state import ValidationStops
    from safpick.planner.pomo.stops import TrainingStops
    from safpick.sim import stop_pool

    if resume:  # refused now, before a changed pool is drawn over the run's cache
        from safpick.planner.pomo.checkpoint import check_pool, load_checkpoint

        key = stop_pool.pool_key(config.pool_fields, stop_pool.TRAINING_SEED_BASE)
        # A checkpoint from before pools were recorded: the run's own cache says what it drew.
        trained_on = load_checkpoint(out / "latest.pt").get("pool") or stop_pool.cached_key(out / "pool.npz")
        try:
            check_pool({"pool": trained_on}, out / "latest.pt", TrainingStops({}, {}, key))
        except ValueError as exc:
            raise UserError(str(exc)) from None
    print(f"drawing the training stops ({config.pool_fields} fields of each field scenario) ...")
    pool = stop_pool.training_pool(config.pool_fields, out / "pool.npz")
    held_out = stop_pool.held_out_pool(config.validation_size)
    print(
        f"{pool.stops} training stops; scoring {held_out.stops} held-out stops with LKH "
        f"({config.objective}) ..."
    )
    reference = stop_pool.reference_cost(held_out, config.objective)
    seen = TrainingStops.of(held_out.coords, held_out.time)
    validation = ValidationStops(seen.points, seen.time if config.objective == "time" else None)
    stops = TrainingStops.of(pool.coords, pool.time, pool.key)
    return reference, {"stops": stops, "validation": validation}


@dataclasses.dataclass(frozen=True)
class _Trainer:
    """What the train command needs of a model's training code."""

    config_class: type
    load_checkpoint: Callable
    train: Callable
    describe: Callable
    """The trained state in a few words (parameters, pruning)."""


def _trainer(pomo: bool) -> _Trainer:
    """The attention model's training code, or the pointer networks'."""
    if pomo:
        from safpick.planner.pomo import checkpoint, config, state, train

        def pomo_summary(trained) -> str:
            return f"{state.parameter_count(trained.policy):,} parameters"

        return _Trainer(config.PomoTrainConfig, checkpoint.load_checkpoint, train.train, pomo_summary)
    from safpick.planner.ptrnet import train as ptrnet

    def ptrnet_summary(trained) -> str:
        rep = ptrnet.report(trained)
        return (
            f"parameters {rep['params_initial']:,} -> {rep['params_pruned']:,} "
            f"(sparsity {rep['sparsity_pct']:.2f}%)"
        )

    return _Trainer(ptrnet.TrainConfig, ptrnet.load_checkpoint, ptrnet.train, ptrnet_summary)


def _check_init(weights: str, config) -> None:
    """A warm start's weights refused now (unreadable, another architecture, no steps left), not
    after the validation reference and the field pool are built."""
    from safpick.planner.pomo.warm_start import check_warm_start

    try:
        check_warm_start(weights, config)
    except ValueError as exc:
        raise UserError(f"--init {exc}") from None


def _config_file_variant(path: str | None) -> str | None:
    """The ``variant`` a training configuration file names, if any (read before torch loads, so
    that ``variant = "pomo"`` in the file picks the attention model's settings and extras)."""
    if path is None:
        return None
    try:
        values = tomllib.loads(read_user_text(Path(path), "training configuration"))
    except ValueError:  # unreadable or malformed: refused with its reason when the file is read
        return None
    variant = values.get("variant")
    if variant is not None and variant not in TRAIN_VARIANTS:
        raise UserError(f"{path}: variant = {variant!r} is not one of {', '.join(TRAIN_VARIANTS)}")
    return variant


def _train_variant(args: argparse.Namespace) -> str | None:
    """--variant, else "pomo" when the config file names it (the other variants are the pointer
    networks' TrainConfig's to read); a file and an option naming different models are refused."""
    in_file = _config_file_variant(args.config)
    if in_file is not None and args.variant is not None and "pomo" in (in_file, args.variant):
        if in_file != args.variant:
            raise UserError(f"--variant {args.variant}: {args.config} configures variant = {in_file!r}")
    return "pomo" if args.variant is None and in_file == "pomo" else args.variant


def cmd_train(args: argparse.Namespace) -> int:
    from safpick import planner

    args.variant = _train_variant(args)
    needs = ("torch", "rl4co") if args.variant == "pomo" else ("torch",)
    if not planner.learned_planners_installed(needs):
        raise UserError(
            f"train --variant {args.variant or 'full'} needs {' and '.join(needs)}, safpick's 'learned' "
            f"extra: {planner.LEARNED_EXTRA_HINT}"
        )
    from safpick.planner.learned import config as train_config
    from safpick.planner.learned.training import validation_reference

    for option in ("distribution", "objective", "init"):
        if getattr(args, option) is not None and args.variant != "pomo":
            raise UserError(f"--{option}: a setting of the attention model (--variant pomo) only")
    if args.threads is not None and args.threads < 1:
        raise UserError(f"--threads must be >= 1, got {args.threads}")
    out = Path(args.out)
    overrides = {key: getattr(args, key) for key in train_config.OVERRIDABLE}
    pomo = args.variant == "pomo"
    trainer = _trainer(pomo)
    try:
        config = train_config.resolve_config(
            args.config,
            overrides,
            out,
            trainer.config_class,
            trainer.load_checkpoint,
            args.resume,
            args.device,
        )
    except ValueError as exc:
        raise UserError(str(exc)) from None
    if args.init is not None:
        _check_init(args.init, config)
    if not args.out.strip():
        raise UserError("--out: the folder name is empty (training would write into the current folder)")
    _check_output(str(out / "latest.pt"))
    try:  # made now, so a folder that cannot be (under /proc, say) fails before the LKH reference
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"--out {args.out}: cannot create it ({exc.strerror})") from None
    pomo_inputs = {}
    if pomo and config.distribution == "field":
        reference, pomo_inputs = _field_training_data(config, out, args.resume)
    else:
        print(f"scoring the validation set ({config.validation_size} instances, n = {config.n}) with LKH ...")
        reference = validation_reference(config)
    if pomo:
        pomo_inputs["init"] = args.init
    try:
        state = trainer.train(
            config,
            out,
            resume=args.resume,
            reference_length=reference,
            device=args.device,
            threads=args.threads,
            **pomo_inputs,
        )
    except ValueError as exc:
        raise UserError(str(exc)) from None
    best = state.best_validation
    gap = f"{best:.4f} against LKH {reference:.4f} (gap {100 * (best / reference - 1):.2f}%)"
    decoding = "multi-start" if pomo else "greedy"
    print(
        f"trained {state.step} steps ({config.variant}); best {decoding} validation length "
        f"{gap}; {trainer.describe(state)}"
    )
    print(f"wrote     {out}/latest.pt, best.pt, log.csv, curves.png")
    return 0


DEFAULT_TRIAL_PLANNERS = ("nearest-neighbour", "lkh", "aco", "ac-rl-ptrnet[polish=true]")
"""A representative set for the default trial: a construction heuristic, the strongest classical
solver, the paper's best swarm baseline, and the paper's model with the 2-opt polish that lets it
follow the time objective."""


def cmd_trial(args: argparse.Namespace) -> int:
    from safpick.sim import report, sweep

    if args.camera_images and args.replays != "best":
        raise UserError(f"--camera-images goes into the best run's replay: not with --replays {args.replays}")
    out = Path(args.out)
    scenarios, planner_specs, objectives, specs = _trial_specs(args, out)
    workers = args.workers or os.cpu_count() or 1
    where = f"Ray at {args.ray}" if args.ray else f"{min(workers, len(specs))} worker(s)"
    print(
        f"trial     {len(specs)} runs ({len(scenarios)} scenario(s) x {len(planner_specs)} planner(s) x "
        f"{len(objectives)} objective(s) x {args.n_seeds} seed(s)) on {where}, results in {out}"
    )
    progress = _SweepProgress(len(specs))
    started = time.perf_counter()
    try:
        records = sweep.run_sweep(
            specs,
            out,
            workers=workers,
            ray_address=args.ray,
            replay=args.replays == "all",
            on_done=progress.on_done,
            on_redo=progress.on_redo,
        )
    except KeyboardInterrupt:
        progress.close()
        finished = sweep.finished_runs(out)
        done = sum(s.run_id in finished for s in specs)
        print(
            f"safpick: interrupted; {done} finished run(s) are kept in {out}/runs: run the same command "
            "to resume",
            file=sys.stderr,
        )
        return 130
    except sweep.SweepError as exc:
        raise UserError(str(exc)) from None
    finally:
        progress.close()
    if progress.resumed:
        print(f"resumed   {progress.resumed} run(s) were already done in {out}/runs")
    print(f"done      {len(specs) - progress.resumed} run(s) in {time.perf_counter() - started:.0f} s wall")
    meta = report.ReportMeta.of_records(records, shlex.join(["safpick", *args.argv]))
    _write_report(records, out, meta)
    for scenario in dict.fromkeys(r.key.scenario for r in records):
        runs = [r for r in records if r.key.scenario == scenario]
        if all(r.totals.heads == r.totals.unreachable for r in runs):
            _warn(f"no head of {scenario} could be picked from any stop: check its field (a CSV's frame?)")
    others = len(sweep.read_run_files(out).records.keys() - {s.run_id for s in specs})
    if others:
        _warn(
            f"this report covers this command's {len(records)} run(s); {others} other run(s) in "
            f"{out}/runs are left out of it (safpick report {shlex.quote(str(out))} reports them all)"
        )
    if args.replays == "all":
        print(f"wrote     {len(records)} replay(s) in {out / 'replays'} (open with: rerun FILE.rrd)")
    elif args.replays == "best":
        _replay_showcase(specs, records, out, args.camera_images)
    return 0


def _warn(message: str) -> None:
    """Something the user should know that does not stop the command: one line on stderr."""
    print(f"safpick: warning: {message}", file=sys.stderr)


def _write_report(records: list[RunRecord], out: Path, meta) -> None:
    from safpick.sim import report, summary

    try:
        files = report.write_report(records, out, meta)
    except summary.MixedRunsError as exc:
        raise UserError(f"{out}: {exc}") from None
    print()
    print(files.summary.read_text())
    for path in files.all():
        print(f"wrote     {path}")


def cmd_report(args: argparse.Namespace) -> int:
    """The report of every run stored in a folder, whichever commands ran them."""
    from safpick.sim import report, summary, sweep

    out = Path(args.dir)
    if not (out / sweep.RUNS_DIR).is_dir():
        raise UserError(f"{args.dir}: no {sweep.RUNS_DIR}/ folder here (the --out of a trial)")
    try:
        found = sweep.read_run_files(out)
    except sweep.SweepError as exc:
        raise UserError(str(exc)) from None
    for path, why in found.damaged:
        _warn(f"{path}: left out, {why}")
    if found.legacy:
        _warn(f"{len(found.legacy)} run file(s) of an older safpick left out")
    if not found.records:
        raise UserError(f"{args.dir}: no readable run in {sweep.RUNS_DIR}/")
    records = summary.canonical_order(list(found.records.values()))
    _check_folder(out, args.dir)
    _write_report(records, out, report.ReportMeta.of_records(records, shlex.join(["safpick", *args.argv])))
    return 0


DEFAULT_SEEDS = 6
"""Six paired fields are the fewest with which a Wilcoxon signed-rank test can reach p < 0.05."""


def _default_seeds(scenarios: list[str], frame: str | None) -> int:
    """Six fields; but one seed where every scenario's heads are fixed (a CSV of detections), since
    seeds there vary only the planners, and repeating the same field would pass for replication."""
    from safpick.sim import scenario as scenario_mod

    try:
        loaded = [scenario_mod.load(sc, frame if is_csv_of_heads(sc) else None) for sc in scenarios]
    except ValueError:
        return DEFAULT_SEEDS  # the scenario's own error comes, in one line, when the sweep reads it
    if not all(sc.rows_available for sc in loaded):
        return DEFAULT_SEEDS
    print("note      the detected heads do not depend on the seed: 1 seed (--n-seeds N repeats planners)")
    return 1


def _trial_specs(
    args: argparse.Namespace, out: Path
) -> tuple[list[str], list[PlannerSpec], list[str], list[RunSpec]]:
    """The sweep ``trial`` asked for, every option checked and the folder made before any work."""
    from safpick.sim import sweep

    for option, value, low in (("--n-seeds", args.n_seeds, 1), ("--first-seed", args.first_seed, 0)):
        if value is not None and value < low:
            raise UserError(f"{option} must be >= {low}, got {value}")
    for option, value in (("--workers", args.workers), ("--rows", args.rows)):
        if value is not None and value < 1:
            raise UserError(f"{option} must be >= 1, got {value}")
    if args.row_length is not None and not (math.isfinite(args.row_length) and args.row_length > 0):
        raise UserError(f"--row-length must be a positive number of metres, got {args.row_length}")
    _check_folder(out, f"--out {args.out}")
    if args.ray is not None:
        try:
            sweep.check_ray_address(args.ray)
        except ValueError as exc:
            raise UserError(str(exc)) from None
    scenarios = args.scenarios or [DEFAULT_SCENARIO]
    if args.frame is not None and not any(is_csv_of_heads(sc) for sc in scenarios):
        raise UserError("--frame applies to a CSV of heads given as a scenario; none is given")
    if args.n_seeds is None:
        args.n_seeds = _default_seeds(scenarios, args.frame)
    texts = _trial_planners(args.planners)
    if not texts:
        raise UserError("--planners names no planner")
    try:
        planner_specs = [sweep.parse_planner(t) for t in texts]
        objectives = [o.strip() for o in args.objectives.split(",") if o.strip()]
        if unknown := [o for o in objectives if o not in OBJECTIVES]:
            raise ValueError(
                f"--objectives: unknown objective '{unknown[0]}' (known: {', '.join(OBJECTIVES)})"
            )
        runs = len(scenarios) * len(planner_specs) * len(objectives) * args.n_seeds  # before range():
        # len(range(...)) overflows for --n-seeds 2**70
        if runs > MAX_SWEEP_RUNS:
            raise ValueError(
                f"--n-seeds {args.n_seeds}: the sweep would be {runs:,} runs, more than the "
                f"{MAX_SWEEP_RUNS:,} safpick plans at once (each run takes minutes); split it"
                " with --first-seed"
            )
        if args.first_seed > 2**63 - 1:
            raise ValueError(f"--first-seed {args.first_seed}: seeds must lie in [0, 2^63 - 1]")
        seeds = range(args.first_seed, args.first_seed + args.n_seeds)
        # A missing or bad scenario file fails here (reading, then loading), before any work.
        specs = sweep.expand(
            scenarios, planner_specs, objectives, seeds, args.row_length, args.rows, csv_frame=args.frame
        )
        sweep.check(specs)
    except ValueError as exc:
        raise UserError(str(exc)) from None
    try:  # the input is good: the one thing left that can fail before the work is the folder itself
        (out / sweep.RUNS_DIR).mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"--out {args.out}: cannot create it ({exc.strerror})") from None
    return scenarios, planner_specs, objectives, specs


MAX_SWEEP_RUNS = 100_000
"""The most runs one ``trial`` call expands (about 1 GB of run specs held at once)."""


class _SweepProgress:
    """A bar on a terminal; a line per finished run in a log, where a bar would print nothing."""

    def __init__(self, total: int) -> None:
        from tqdm import tqdm

        self.bar = tqdm(total=total, unit="run", disable=None)
        self.total = total
        self.resumed = 0
        self.finished = 0

    def on_done(self, spec: RunSpec, record: RunRecord, was_resumed: bool) -> None:
        self.resumed += was_resumed
        self.finished += 1
        label = f"{spec.scenario} {spec.planner.label} {spec.objective} seed {spec.seed}"
        if not self.bar.disable:
            self.bar.update(1)
            self.bar.set_postfix_str(label, refresh=False)
            return
        state = "already done" if was_resumed else f"{record.wall_time_s:.1f} s wall"
        totals = record.totals
        print(
            f"run       {self.finished}/{self.total} {label}: executed {totals.executed_time_s:.1f} s, "
            f"{totals.picked} picked ({state})",
            flush=True,
        )

    def on_redo(self, path: Path, why: str) -> None:
        self.bar.write(f"redo      {path}: {why}", file=sys.stderr)

    def close(self) -> None:
        self.bar.close()


def _replay_showcase(
    specs: list[RunSpec], records: list[RunRecord], out: Path, camera_images: bool = False
) -> None:
    """Re-run the fastest planner's first field with recording on, and check it reproduced the sweep."""
    from safpick.sim import summary, sweep

    index = summary.showcase_run(records)
    best = specs[index]
    print(f"replay    re-running {best.run_id} (the fastest planner's first field) with recording on")
    again = sweep.run_one(best, replay=True, camera_images=camera_images)
    again = sweep.store_replay(again, out / "replays")
    if again.physics() != records[index].physics():
        _warn("the re-run differs from the sweep's run of it")
    print(f"wrote     {again.replay} (open with: rerun {again.replay})")


def _trial_planners(option: str | None) -> list[str]:
    """The planners ``--planners`` names; the default set and 'all' leave out, with a note, the
    learned planners when torch is not installed (named one by one, they are an error instead)."""
    from safpick import planner

    texts = _split_planners(option) if option is not None else list(DEFAULT_TRIAL_PLANNERS)
    if option is not None and texts != ["all"]:
        return texts
    if texts == ["all"]:
        texts = _planner_names()
    kept = [t for t in texts if planner.missing_extra(t.split("[", 1)[0].strip()) is None]
    if left_out := [t for t in texts if t not in kept]:
        print(
            f"note      left out {', '.join(left_out)}: needs torch, and rl4co for pomo-* "
            f"({planner.LEARNED_EXTRA_HINT})"
        )
    return kept


def _split_planners(text: str) -> list[str]:
    """Split on commas outside brackets: 'lkh,aco[ants=20,alpha=1]' -> ['lkh', 'aco[ants=20,alpha=1]']."""
    parts, depth, current = [], 0, ""
    for ch in text:
        depth += ch == "["
        depth -= ch == "]"
        if ch == "," and depth == 0:
            parts.append(current)
            current = ""
        else:
            current += ch
    parts.append(current)
    return [p.strip() for p in parts if p.strip()]


def _planner_names() -> list[str]:
    """Every planner, installed packages' included; a broken or clashing plugin is a one-line error."""
    from safpick import planner

    try:
        return planner.available()
    except ValueError as exc:
        raise UserError(str(exc)) from None


def cmd_planners(args: argparse.Namespace) -> int:
    from safpick import planner
    from safpick.sim.planner_spec import format_value

    names = _planner_names()
    width = max(len(n) for n in names)
    for name in names:
        if (missing := planner.missing_extra(name)) is not None:
            print(f"{name:<{width}}  (not installed) {missing}")
            continue
        try:
            about, params = planner.describe(name), planner.parameters(name)
        except ValueError as exc:  # an installed package's planner that does not load
            raise UserError(str(exc)) from None
        print(f"{name:<{width}}  {about}")
        if params:
            shown = ", ".join(f"{key}={format_value(value)}" for key, value in params.items())
            print(f"{'':<{width}}  [{shown}]")
    return 0


OBJECTIVE_CHOICES = OBJECTIVES
TRAIN_VARIANTS = ("baseline", "dema", "nodist-dema", "dema-prune", "full", "gat", "emsa", "sea", "pomo")
"""planner.ptrnet.train.VARIANTS and the attention model (planner.pomo), spelt out: importing them
would load torch for --help."""


class _HelpFormatter(argparse.HelpFormatter):
    """Each option's help ends with its default, where it has one that the text does not already give."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        text = action.help or ""
        no_default = any(action.default is nothing for nothing in (None, False, argparse.SUPPRESS))
        if no_default or "default" in text or not action.option_strings:
            return action.help
        return f"{text} (default: %(default)s)"

    def _fill_text(self, text: str, width: int, indent: str) -> str:
        if text.startswith("Example: "):  # a command to copy: one line, as typed
            return indent + text
        return super()._fill_text(text, width, indent)


class _Renamed(argparse.Action):
    """A flag that was renamed: one line saying to what, not argparse's 'unrecognized arguments'."""

    def __init__(self, option_strings, dest, new: str, **kwargs) -> None:
        self.new = new
        super().__init__(option_strings, dest, nargs=kwargs.pop("nargs", 0), help=argparse.SUPPRESS, **kwargs)

    def __call__(self, parser, namespace, values, option_string=None) -> None:
        parser.error(f"{option_string} was renamed: use {self.new}")


class _Parser(argparse.ArgumentParser):
    """argparse, but a usage mistake is one line, like every other error here; help shows defaults."""

    def __init__(self, *args, **kwargs) -> None:
        kwargs.setdefault("formatter_class", _HelpFormatter)
        super().__init__(*args, **kwargs)

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"safpick: error: {one_line(message)} (see '{self.prog} --help')\n")


def one_line(message: str) -> str:
    """A message as one printable line: a value the user gave may hold newlines or control
    characters (a TOML string, an option's argument), shown escaped as Python would."""
    if message.isprintable():
        return message
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in message)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="safpick",
        description=(
            "Virtual field-trial bench for robotic safflower picking: a MuJoCo delta arm on a "
            "high-clearance chassis picks sampled safflower heads."
        ),
        epilog=(
            f"Shipped scenarios: {', '.join(shipped_names())}. A SCENARIO is one of these, a TOML file "
            "or a CSV of detected heads."
        ),
    )
    parser.add_argument("--version", action="version", version=f"safpick {__version__}")
    parser.add_argument(
        "--debug",
        action="store_true",
        help="show the full traceback of an internal error (by default one line and a report file)",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    commands = (
        _add_scene,
        _add_view,
        _add_plan,
        _add_run,
        _add_train,
        _add_trial,
        _add_report,
        _add_planners,
    )
    for add_command in commands:
        add_command(sub)
    return parser


def _add_scenario_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "scenario",
        nargs="?",
        default=DEFAULT_SCENARIO,
        help=f"shipped name, TOML file, or CSV of detected heads (default: {DEFAULT_SCENARIO})",
    )
    _add_frame_argument(parser)


def _add_frame_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--frame",
        choices=("world", "arm"),
        help="for a CSV of heads given as SCENARIO: x along the row, y across, z up from the ground "
        "(world, the default), or one stop's heads in the arm frame (arm)",
    )


def _add_scene(sub) -> None:
    scene = sub.add_parser(
        "scene",
        help="build the picking cell for a scenario and summarise it",
        description=(
            "Build the cell (robot, chassis, field) for SCENARIO, print its size, the field and the "
            "heads reachable at every chassis stop; optionally step it and write the compiled MJCF "
            "and a JSON summary."
        ),
        epilog="Example: safpick scene field-yuhong1 --stop 1 --step 2 --png cell.png",
    )
    _add_scenario_argument(scene)
    scene.add_argument("--seed", type=int, help="field seed (overrides the scenario's)")
    scene.add_argument("--stop", type=int, default=0, help="chassis stop for --step and --png")
    scene.add_argument("--row", type=int, default=0, help=ROW_HELP)
    scene.add_argument(
        "--step",
        type=float,
        metavar="SECONDS",
        help="also run SECONDS of random smooth shoulder moves and report step rate and loop closure",
    )
    scene.add_argument("--xml", metavar="OUT", help="write the compiled cell as MJCF")
    scene.add_argument("--json", metavar="OUT", help="write the summary as JSON")
    scene.add_argument(
        "--png",
        metavar="OUT",
        help="write a picture of the robot at --stop among the rows (offscreen render)",
    )
    scene.set_defaults(func=cmd_scene)


def _add_view(sub) -> None:
    view = sub.add_parser(
        "view",
        help="open the cell in MuJoCo's interactive viewer",
        description="Open SCENARIO's cell in MuJoCo's interactive viewer (needs a display).",
        epilog="Example: safpick view paper-25",
    )
    _add_scenario_argument(view)
    view.add_argument("--seed", type=int, help="field seed (overrides the scenario's)")
    view.set_defaults(func=cmd_view)


def _add_stop_planning_options(parser: argparse.ArgumentParser) -> None:
    """The options ``plan`` and ``run`` share: which stop, which planner, which seeds, which objective."""
    _add_scenario_argument(parser)
    parser.add_argument("--planner", required=True, help="a name from 'safpick planners'")
    parser.add_argument("--stop", type=int, default=0, help="chassis stop index")
    parser.add_argument("--row", type=int, default=0, help=ROW_HELP)
    parser.add_argument("--seed", type=int, help="field and planner seed (default: the scenario's)")
    parser.add_argument(
        "--planner-seed", type=int, help="planner seed alone, keeping the field (default: --seed)"
    )
    parser.add_argument("--param", action="append", metavar="KEY=VALUE", help="planner parameter, repeatable")
    parser.add_argument(
        "--objective",
        choices=OBJECTIVE_CHOICES,
        default="euclidean",
        help="what the planner minimises; 'time' is the motion model's predicted time",
    )


def _add_plan(sub) -> None:
    plan = sub.add_parser(
        "plan",
        help="sequence the heads of one chassis stop with a planner",
        description=(
            "Plan the picking order of the reachable heads at one stop of SCENARIO and print the "
            "sequence, its cost (in metres, square metres or predicted seconds by objective, and "
            "lengths in the paper's units for paper scenarios), the gap to the proven optimum and "
            "the planning time."
        ),
        epilog="Example: safpick plan paper-25 --planner lkh --objective time",
    )
    _add_stop_planning_options(plan)
    plan.add_argument(
        "--home",
        choices=["auto", "yes", "no"],
        default="auto",
        help="start and end at the arm's home pose (auto: yes for field scenarios and the time "
        "objective, no for the paper's)",
    )
    plan.add_argument(
        "--optimum-time",
        type=float,
        default=10.0,
        metavar="SECONDS",
        help="time allowed to prove the optimum for the gap (0 skips it)",
    )
    plan.add_argument("--json", metavar="OUT", help="write the result as JSON")
    plan.set_defaults(func=cmd_plan)


def _add_run(sub) -> None:
    run = sub.add_parser(
        "run",
        help="plan one chassis stop and execute it in the physics",
        description=(
            "Plan the heads of one stop of SCENARIO with a planner, execute the sequence on the "
            "simulated arm (headless) and print executed and predicted time, TCP path, picks, "
            "collateral contacts and tracking error; optionally write a Rerun replay."
        ),
        epilog="Example: safpick run field-yuhong1 --planner aco --param evaluations=5000 --replay run.rrd",
    )
    _add_stop_planning_options(run)
    run.add_argument("--replay", metavar="OUT.rrd", help="write a Rerun replay of the stop to OUT.rrd")
    run.add_argument("--rerun", action=_Renamed, new="--replay OUT.rrd", nargs="?")
    run.add_argument(
        "--camera-images",
        action="store_true",
        help="render the stereo camera's left RGB and depth images at every look into the replay "
        "(needs --replay, and OpenGL: EGL or OSMesa)",
    )
    run.add_argument("--json", metavar="OUT", help="write the metrics as JSON")
    run.set_defaults(func=cmd_run)


def _add_train(sub) -> None:
    train = sub.add_parser(
        "train",
        help="train a learned planner: the seed paper's pointer network or the attention model",
        description=(
            "Train a pointer-network variant with actor-critic REINFORCE, or (--variant pomo) the "
            "attention model POMO-style with rl4co, on random unit-cube instances (or, for pomo, the "
            "bench's own field stops), with a progress bar, validation against LKH, checkpoints, a "
            "CSV log and a PNG of the curves in OUT. "
            "Settings given as options override the --config file's (PomoTrainConfig keys for pomo)."
        ),
        epilog="Example: safpick train --variant baseline --steps 200 --out out/train",
    )
    train.add_argument(
        "--config",
        metavar="FILE",
        help="TOML with training settings (TrainConfig keys; PomoTrainConfig's for pomo, which a file "
        'may pick with variant = "pomo")',
    )
    train.add_argument("--variant", choices=TRAIN_VARIANTS, help="model variant (default: full)")
    train.add_argument("--steps", type=int, help="total training steps (default 20000)")
    train.add_argument("--batch", type=int, help="instances per step (default 256; pomo 64)")
    train.add_argument("--n", type=int, help="points per training instance (default 40)")
    train.add_argument(
        "--distribution",
        choices=["uniform", "field"],
        help="pomo: unit-cube points or the bench's field stops",
    )
    train.add_argument("--objective", choices=["length", "time"], help="pomo: reward on length or on time")
    train.add_argument("--device", choices=["cpu", "cuda"], default="cpu", help="where torch trains")
    train.add_argument("--threads", type=int, help="torch CPU threads (default: torch's choice)")
    train.add_argument("--seed", type=int, help="training seed (default 0)")
    start = train.add_mutually_exclusive_group()
    start.add_argument("--resume", action="store_true", help="continue from OUT/latest.pt")
    start.add_argument(
        "--init",
        metavar="WEIGHTS",
        help="pomo: start a new run from these weights (a shipped model.pt, say); the optimiser starts anew",
    )
    train.add_argument("--out", required=True, metavar="DIR", help="folder for checkpoints, log and plot")
    train.set_defaults(func=cmd_train)


def _add_trial(sub) -> None:
    trial = sub.add_parser(
        "trial",
        help="virtual field trial: planners compared on executed time (the main job)",
        description=(
            "Work the rows of each SCENARIO with every planner and seed: the chassis drives from stop "
            "to stop in the physics, each stop's heads are planned and picked. Writes to OUT the tables "
            "results.csv (per stop), runs.csv (per run) and timings.csv, each also as Parquet, "
            "results.json, summary.md (mean and 95% interval of executed time, heads per hour, path "
            "and planning time per planner, paired tests against the best) and plots; a sweep that "
            "was stopped resumes where it left off."
        ),
        epilog="Example: safpick trial field-yuhong1 --planners 'lkh,aco[evaluations=5000]' --n-seeds 6",
    )
    trial.add_argument(
        "scenarios",
        nargs="*",
        metavar="SCENARIO",
        help=f"shipped name, TOML file, or CSV of detected heads (default: {DEFAULT_SCENARIO})",
    )
    _add_frame_argument(trial)
    trial.add_argument(
        "--planners",
        metavar="A,B,...|all",
        help=(
            f"planners, each NAME or NAME[key=value,...] (default: {','.join(DEFAULT_TRIAL_PLANNERS)}; "
            "'all': every registered one)"
        ),
    )
    trial.add_argument(
        "--objectives",
        default="euclidean,time",
        metavar="A,B",
        help=f"what planners minimise: {', '.join(OBJECTIVE_CHOICES)} (default: %(default)s)",
    )
    trial.add_argument(
        "--n-seeds",
        type=int,
        metavar="N",
        help="how many seeds (sampled fields) per scenario: --first-seed .. --first-seed + N - 1 "
        f"(default: {DEFAULT_SEEDS}; 1 where the heads are a CSV's, which no seed changes)",
    )
    trial.add_argument("--first-seed", type=int, default=0, metavar="SEED", help="the first seed")
    trial.add_argument("--seeds", action=_Renamed, new="--n-seeds N (a number of seeds)", nargs="?")
    trial.add_argument("--rerun", action=_Renamed, new="--replays all")
    trial.add_argument("--no-replay", action=_Renamed, new="--replays none")
    trial.add_argument("--row-length", type=float, metavar="M", help="override the scenarios' row length (m)")
    trial.add_argument("--rows", type=int, help="override the scenarios' number of rows worked")
    where = trial.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, help="local worker processes (default: one per core)")
    where.add_argument(
        "--ray",
        metavar="ADDRESS",
        help="run on a Ray cluster ('auto', ray://host:port, or 'local' to start one)",
    )
    trial.add_argument(
        "--out", default="out/trial", metavar="DIR", help="results folder (default: %(default)s)"
    )
    trial.add_argument(
        "--replays",
        choices=("best", "all", "none"),
        default="best",
        help="Rerun replays in OUT/replays: the fastest planner's first run (re-run with recording on), "
        "every run, or none",
    )
    trial.add_argument(
        "--camera-images",
        action="store_true",
        help="render the stereo camera's left RGB and depth images at every look into the best run's "
        "replay (needs OpenGL: EGL or OSMesa; with --replays best)",
    )
    trial.set_defaults(func=cmd_trial)


def _add_report(sub) -> None:
    report = sub.add_parser(
        "report",
        help="rebuild a trial folder's report from every run stored in it",
        description=(
            "Read every run in DIR/runs, whichever trial commands ran them, and write the report over "
            "all of them (tables, results.json, summary.md, plots) into DIR. Nothing is run."
        ),
        epilog="Example: safpick report out/trial",
    )
    report.add_argument("dir", metavar="DIR", help="a trial's --out folder")
    report.set_defaults(func=cmd_report)


def _add_planners(sub) -> None:
    planners = sub.add_parser(
        "planners",
        help="list the registered planners and their parameters",
        description=(
            "List every planner (safpick's own, then those of installed packages) with its parameters and "
            "their defaults, as NAME[key=value,...] sets them (safpick trial --planners "
            "'lkh,aco[evaluations=5000]')."
        ),
        epilog="Example: safpick planners",
    )
    planners.set_defaults(func=cmd_planners)


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    args.argv = list(sys.argv[1:] if argv is None else argv)  # the command, as reports quote it
    if args.command is None:
        parser.print_help()
        return 2
    for option in ("seed", "planner_seed"):
        value = getattr(args, option, None)
        if value is not None and value < 0:
            print(f"safpick: error: --{option.replace('_', '-')} must be >= 0, got {value}", file=sys.stderr)
            return 2
    try:
        return args.func(args)
    except (ScenarioError, UserError) as exc:
        print(f"safpick: error: {one_line(str(exc))}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("safpick: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # the reader went away (safpick planners | head): stop quietly
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    except MemoryError:
        print(
            f"safpick: error: {args.command}: the work does not fit in this machine's memory", file=sys.stderr
        )
        return 2
    except OSError as exc:  # a full disk, a folder made read-only under a running command, ...
        if exc.errno not in _RESOURCE_ERRNOS:
            if args.debug:
                raise
            print(f"safpick: internal error: {one_line(_internal_error(args, exc))}", file=sys.stderr)
            return 1
        where = f" ({exc.filename})" if exc.filename else ""
        print(f"safpick: error: {one_line(f'{args.command}: {exc.strerror or exc}{where}')}", file=sys.stderr)
        return 2
    except Exception as exc:
        if args.debug:
            raise
        print(f"safpick: internal error: {one_line(_internal_error(args, exc))}", file=sys.stderr)
        return 1


_RESOURCE_ERRNOS = MACHINE_ERRNOS
"""OSErrors of the machine, not of safpick (sim.atomic.MACHINE_ERRNOS). Any other OSError escaping a
command is a bug, reported as one."""


def _internal_error(args: argparse.Namespace, exc: Exception) -> str:
    """One line for a bug (not the user's mistake): what failed, and where the full report went."""
    import tempfile
    import traceback

    report = "".join(traceback.format_exception(exc))
    what = f"{type(exc).__name__}: {exc}".splitlines()[0][:300]
    try:
        fd, path = tempfile.mkstemp(prefix="safpick-error-", suffix=".txt")
        with os.fdopen(fd, "w") as out:
            out.write(f"safpick {__version__}: {shlex.join(['safpick', *args.argv])}\n\n{report}")
    except OSError:
        return f"{what} (rerun with --debug for the traceback)"
    return f"{what}; full report in {path} (or rerun as safpick --debug COMMAND ...)"


if __name__ == "__main__":
    raise SystemExit(main())
