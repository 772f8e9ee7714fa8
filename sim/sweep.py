"""Sweeps of field trials: scenario x planner x objective x seed, in parallel, resumable.

A sweep is a list of :class:`RunSpec`; each run is one :func:`sim.trial.run_trial`
and is independent of every other, so runs go to worker processes (local
cores) or to a Ray cluster as they are. The parent process is the only writer:
each finished run is written atomically to ``OUT/runs/<run id>.json`` the
moment it arrives, so an interrupted sweep resumes by skipping the runs whose
file is there, and a run is never written twice. Run files hold what the
physics did separately from what the computer's clock measured (planning
time, wall time), so ``results.csv`` (physics only) is the same file whether
the sweep ran straight through, resumed, on one worker, on two or on Ray.

A worker that dies (killed, out of memory) takes its runs with it: the local
pool is rebuilt and the unfinished runs resubmitted, Ray retries the task
itself; after ``MAX_RETRIES`` the sweep stops with the run named.

Workers need the package, not the files: a run carries its scenario's TOML
text and returns its replay's bytes, so on a Ray cluster scenario files are
read and replays written on the machine that started the sweep. A resumed run
must come from the same scenario text (its SHA-256 is in the run file); a
changed scenario is refused, not mixed in. Changed code is not detected.

Run seed ``s`` samples the field (the scenario's seed is replaced by ``s``) and
seeds the planner, so runs with the same scenario and seed share their field
and planners are compared on the same heads (paired).
"""

from __future__ import annotations

import dataclasses
import errno
import hashlib
import json
import os
import re
import stat
import tempfile
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from safpick.planner.learned.weights import WeightsIdentity, planner_weights
from safpick.sim.atomic import MACHINE_ERRNOS, write_atomically, write_json_atomically

# A sweep names its planners as PlannerSpecs: sweep.PlannerSpec and sweep.parse_planner are its API too.
from safpick.sim.planner_spec import PlannerSpec, parse_planner  # noqa: F401
from safpick.sim.results import Overrides, RecordError, RunKey, RunOutput, RunRecord

if TYPE_CHECKING:
    from safpick.planner.base import CyclePlanner
    from safpick.sim.scenario import Scenario

RUNS_DIR = "runs"
MAX_RETRIES = 3


class SweepError(RuntimeError):
    """A run could not be completed (its worker kept dying, or it raised on its input)."""


class RunCrashed(RuntimeError):
    """A run raised something no input explains (a bug): reported as an internal error, not the
    user's."""


_RESOURCE_ERRNOS = MACHINE_ERRNOS | {errno.ENOMEM}
"""A run's OSErrors that are the machine's (sim.atomic.MACHINE_ERRNOS, and memory), not bugs."""


def _run_failure(spec: RunSpec, error: BaseException, where: str = "") -> RuntimeError:
    """The sweep's error for a run that raised ``error``, chained to it: the input's (a scenario or
    a planner refusing its values, the machine's memory or disk) as a SweepError, anything else,
    a bug, as RunCrashed (reported as an internal error with its traceback)."""
    from safpick.sim.offscreen import RenderError
    from safpick.sim.replanning import PlannerError
    from safpick.sim.scenario import ScenarioError

    message = f"run {spec.run_id} failed{where}: {type(error).__name__}: {error}"
    theirs = isinstance(error, ScenarioError | PlannerError | RenderError | MemoryError) or (
        isinstance(error, OSError) and error.errno in _RESOURCE_ERRNOS
    )
    failure = SweepError(message) if theirs else RunCrashed(message)
    failure.__cause__ = error
    return failure


@dataclass(frozen=True)
class RunSpec:
    scenario: str
    """Name of a shipped scenario or a path to a TOML file."""
    planner: PlannerSpec
    objective: str
    seed: int
    row_length: float | None = None
    """Overrides the scenario's ``field.row_length`` (m)."""
    rows: int | None = None
    """Overrides the scenario's ``trial.rows``."""
    scenario_text: str | None = dataclasses.field(default=None, compare=False, repr=False)
    """The scenario's TOML, read where the sweep starts (a Ray worker need not have the file);
    read from ``scenario`` when not given."""
    field_text: str | None = dataclasses.field(default=None, compare=False, repr=False)
    """The CSV of detected heads a ``kind = "csv"`` field reads, read with the TOML (None otherwise)."""

    def __post_init__(self) -> None:
        if self.scenario_text is None:
            from safpick.sim import scenario as scenario_mod

            path, text = scenario_mod.read(self.scenario)
            object.__setattr__(self, "scenario_text", text)
            object.__setattr__(self, "field_text", scenario_mod.field_data_text(text, path))

    @property
    def run_id(self) -> str:
        """A file-safe name, unique within a sweep."""
        if self.scenario.lower().endswith((".toml", ".csv")):
            # Two files of the same name in different folders must not share results.
            where = hashlib.sha1(str(Path(self.scenario).resolve()).encode()).hexdigest()[:8]
            stem = f"{Path(self.scenario).stem}-{where}"
        else:
            stem = self.scenario
        raw = f"{stem}__{self.planner.label}__{self.objective}__seed{self.seed}"
        if self.row_length is not None:
            raw += f"__length{self.row_length:g}"
        if self.rows is not None:
            raw += f"__rows{self.rows}"
        return re.sub(r"[^A-Za-z0-9_.=,+-]", "_", raw.replace("[", "(").replace("]", ")"))

    @property
    def scenario_sha256(self) -> str:
        """Of the scenario text, and of its CSV of heads where it has one: a resume refuses either edited."""
        content = self.scenario_text
        if self.field_text is not None:
            content += "\n[field data]\n" + self.field_text
        return hashlib.sha256(content.encode()).hexdigest()

    def key(self) -> RunKey:
        return RunKey(self.scenario, self.planner.label, self.objective, self.seed)

    @property
    def overrides(self) -> Overrides:
        return Overrides(self.row_length, self.rows)


def expand(
    scenarios: Iterable[str],
    planners: Iterable[PlannerSpec],
    objectives: Iterable[str],
    seeds: Iterable[int],
    row_length: float | None = None,
    rows: int | None = None,
    csv_frame: str | None = None,
) -> list[RunSpec]:
    """Every combination in a fixed order (scenario, seed, objective, planner); reads the scenario files
    (a CSV of heads given as a scenario is read in ``csv_frame``)."""
    from safpick.sim import scenario as scenario_mod

    planners, objectives, scenarios = list(planners), list(objectives), list(scenarios)
    files = {  # each file once; the frame is a CSV's alone
        sc: scenario_mod.read(sc, csv_frame if scenario_mod.is_csv_of_heads(sc) else None)
        for sc in dict.fromkeys(scenarios)
    }
    texts = {sc: (text, scenario_mod.field_data_text(text, path)) for sc, (path, text) in files.items()}
    return [
        RunSpec(sc, p, obj, seed, row_length, rows, *texts[sc])
        for sc in scenarios
        for seed in seeds
        for obj in objectives
        for p in planners
    ]


def load_scenario_for(spec: RunSpec):
    """The scenario a run works: its seed, and the sweep's overrides of row length and rows."""
    from safpick.sim import scenario as scenario_mod

    # The path names an unnamed scenario after its file; the file itself is not read here.
    path = Path(spec.scenario) if spec.scenario.endswith(".toml") else None
    sc = scenario_mod.loads(
        spec.scenario_text, source=spec.scenario, path=path, field_text=spec.field_text
    ).with_seed(spec.seed)
    if spec.row_length is not None:
        if sc.is_explicit:
            raise ValueError(f"{spec.scenario}: a fixed head list has no row length to override")
        try:
            sc = sc.with_row_length(spec.row_length)
        except ValueError as exc:
            raise ValueError(f"--row-length {spec.row_length:g}: {spec.scenario}: {exc}") from None
    if spec.rows is not None:
        sc = dataclasses.replace(sc, trial=dataclasses.replace(sc.trial, rows=spec.rows))
    return sc


def check(specs: list[RunSpec]) -> None:
    """Fail before any work: scenarios load, planners exist with valid parameters, objectives known."""
    from safpick import planner as planner_pkg
    from safpick.sim import scene
    from safpick.sim.objectives import check_objective

    if not specs:
        raise ValueError("the sweep has no runs")
    _check_unique(specs)
    largest: dict[str, int] = {}
    for sc in sorted({s.scenario for s in specs}):
        loaded = load_scenario_for(next(s for s in specs if s.scenario == sc))
        if loaded.is_explicit:
            raise ValueError(
                f"scenario '{sc}' is a fixed head list for one stop; a trial needs rows "
                "(a sampled field, or a CSV in the world frame)"
            )
        try:  # coarse [sim] settings fail here, not as picks of a broken physics
            scene.check_physics(loaded)
        except ValueError as exc:
            raise ValueError(f"scenario '{sc}': {exc}") from None
        available = loaded.rows_available
        if available is not None and loaded.trial.rows > available:
            raise ValueError(
                f"scenario '{sc}': {loaded.trial.rows} rows to work (trial.rows, or --rows), but "
                f"{loaded.field.heads.source} has heads on {available} row(s)"
            )
        largest[sc] = _largest_stop(loaded)
    for label, p in sorted({s.planner.label: s.planner for s in specs}.items()):
        try:
            solver = planner_pkg.get(p.name, **p.params)
        except (TypeError, ValueError) as exc:
            said = str(exc)
            raise ValueError(
                said if said.startswith(f"planner '{p.name}'") else f"planner {label}: {said}"
            ) from None
        _check_planning_work(solver, largest)
    for objective in sorted({s.objective for s in specs}):
        check_objective(objective)


def _largest_stop(scenario: Scenario) -> int:
    """Cycle nodes of the largest stop of the scenario's first row at its seed (its heads and home):
    a sample of the sizes the sweep's planners will meet."""
    from safpick.sim.cell import make_stops
    from safpick.sim.trial import row_field

    stops = make_stops(scenario, row_field(scenario, 0))
    return 1 + max((len(stop.reachable) for stop in stops), default=0)


def _check_planning_work(solver: CyclePlanner, largest: dict[str, int]) -> None:
    """Refuse, before any run, planner parameters whose work is over budget on a stop as large as
    the largest of a scenario's first row (planner.budget); a larger stop later is still checked
    when it comes."""
    from safpick.planner.base import SMALLEST_SEARCHED
    from safpick.planner.budget import WorkTooLarge, check_work

    for scenario, nodes in sorted(largest.items()):
        if nodes >= SMALLEST_SEARCHED:  # smaller stops are enumerated, whatever the planner
            try:
                check_work(solver.name, solver.work(nodes), nodes)
            except WorkTooLarge as exc:
                raise ValueError(f"{exc} (the largest stop of scenario '{scenario}', first row)") from None


def _check_unique(specs: list[RunSpec]) -> None:
    seen: set[str] = set()
    for spec in specs:
        if spec.run_id in seen:
            raise ValueError(
                f"the sweep names run {spec.run_id} twice: a scenario, planner or objective is listed twice"
            )
        seen.add(spec.run_id)


def run_one(spec: RunSpec, replay: bool = False, camera_images: bool = False) -> RunOutput:
    """One trial and its run record; a plain module function, so it pickles to any worker.

    With ``replay`` the output also carries the Rerun replay's bytes, for the
    process that started the sweep to store (:func:`store_replay`);
    ``camera_images`` puts the camera's images in it.
    """
    _limit_threads()
    from safpick.sim.trial import run_trial

    sc = load_scenario_for(spec)
    weights = planner_weights(spec.planner.name, spec.planner.params)  # before: the file that plans
    result = run_trial(
        sc,
        spec.planner.name,
        spec.planner.params,
        seed=spec.seed,
        objective=spec.objective,
        record=replay,
        camera_images=replay and camera_images,
    )
    replay_bytes = None
    if replay:
        from safpick.sim.record import record_trial

        with tempfile.TemporaryDirectory(prefix="safpick-replay-") as tmp:
            replay_bytes = record_trial(Path(tmp) / f"{spec.run_id}.rrd", sc, result).read_bytes()
    record = RunRecord(
        run_id=spec.run_id,
        key=spec.key(),
        scenario_sha256=spec.scenario_sha256,
        planner_params=spec.planner.params,
        overrides=spec.overrides,
        row_length=sc.field.row_length,
        rows=sc.trial.rows,
        totals=result.totals(),
        stops=result.stops,
        heads=tuple(result.heads.values()),
        wall_time_s=result.wall_time_s,
        planning_time_s=result.planning_time_s,
        planner_weights=weights,
    )
    return RunOutput(record, replay_bytes)


def store_replay(output: RunOutput, replay_dir: Path) -> RunRecord:
    """Write a worker's replay bytes to ``replay_dir/<run id>.rrd`` (atomically); the record names it."""
    record = output.record
    if output.replay_rrd is not None:
        path = write_atomically(Path(replay_dir) / f"{record.run_id}.rrd", output.replay_rrd)
        record = dataclasses.replace(record, replay=str(path))
    return record


def _limit_threads() -> None:
    """One thread per worker for the numerical libraries: workers already fill the cores."""
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    from safpick.planner.ptrnet import limit_threads

    limit_threads(1)


@dataclass(frozen=True)
class RunFiles:
    """What a sweep's ``runs/`` folder holds."""

    records: dict[str, RunRecord]
    """Readable run records by run id."""
    legacy: frozenset[str]
    """Runs whose file an older safpick wrote (no scenario SHA-256: a resume cannot tell whether the
    scenario changed)."""
    damaged: tuple[tuple[Path, str], ...]
    """Files that are not a run record, and why; their runs are redone."""


MAX_RUN_FILE_BYTES = 10**9
"""A run file larger than this is not one safpick wrote: it is redone rather than read. A run's file
grows about 15 kB per metre of row worked (7.6 kB for one 0.5 m row, 23 kB for three), and a trial
works at most 100 rows of 200 m (trial.rows, field.row_length): 300 MB."""


def read_run_files(out: Path) -> RunFiles:
    """Every run file in ``out``; reading a sweep's results this way loads neither torch nor MuJoCo."""
    runs, legacy, damaged = {}, set(), []
    for path in sorted((Path(out) / RUNS_DIR).glob("*.json")):
        try:
            status = path.stat()
            if not stat.S_ISREG(status.st_mode):  # it could not be replaced by the run's file either
                raise SweepError(f"{path}: not a regular file, where a run file belongs: remove it")
            if status.st_size > MAX_RUN_FILE_BYTES:
                damaged.append((path, f"{status.st_size:,} bytes, more than a run file holds"))
                continue
            data = json.loads(path.read_text())
        except (ValueError, OSError) as exc:
            damaged.append((path, f"not JSON ({type(exc).__name__})"))
            continue
        if isinstance(data, dict) and "scenario_sha256" not in data and isinstance(data.get("run_id"), str):
            legacy.add(data["run_id"])
            continue
        try:
            record = RunRecord.from_json(data)
        except RecordError as exc:
            damaged.append((path, str(exc)))
            continue
        if record.run_id != path.stem:
            damaged.append((path, f"holds run {record.run_id}, not the run its name says"))
            continue
        runs[record.run_id] = record
    return RunFiles(runs, frozenset(legacy), tuple(damaged))


def finished_runs(out: Path) -> dict[str, RunRecord]:
    """Run files already in ``out`` (a resumed sweep skips them); unreadable or damaged ones are redone."""
    return read_run_files(out).records


def _matches(spec: RunSpec, record: RunRecord) -> bool:
    """A stored run is this spec's: same scenario text, key, parameters and overrides.

    The scenario is compared by content (the run id already names its file), so
    ``a.toml`` and ``./a.toml`` are one scenario and an edited file is another.
    """
    key = dataclasses.replace(spec.key(), scenario=record.key.scenario)
    return (
        record.key == key
        and record.scenario_sha256 == spec.scenario_sha256
        and record.planner_params == spec.planner.params
        and record.overrides == spec.overrides
    )


def _check_same_weights(
    spec: RunSpec, record: RunRecord, path: Path, known: dict[str, WeightsIdentity | None]
) -> None:
    """Refuse to resume a learned planner's run whose weights are not the ones the planner runs now
    (a model retrained into the same file); ``known`` caches each planner label's weights. A run
    file written before weights were recorded is taken as it is."""
    if record.planner_weights is None:
        return
    label = spec.planner.label
    if label not in known:
        try:
            known[label] = planner_weights(spec.planner.name, spec.planner.params)
        except ValueError as exc:  # its model file unreadable since the sweep's check
            raise SweepError(f"planner {label}: {exc}") from None
    now, then = known[label], record.planner_weights
    if now is None or now.sha256 != then.sha256:
        running = "no weights" if now is None else f"{now.file} (SHA-256 {now.sha256[:12]})"
        raise SweepError(
            f"{path} was run with the weights {then.file} (SHA-256 {then.sha256[:12]}), but {label} now "
            f"runs {running}; use another --out folder"
        )


def run_sweep(
    specs: list[RunSpec],
    out: Path,
    *,
    workers: int = 1,
    ray_address: str | None = None,
    replay: bool = False,
    on_done: Callable[[RunSpec, RunRecord, bool], None] | None = None,
    on_redo: Callable[[Path, str], None] | None = None,
    runner: Callable[[RunSpec, bool], RunOutput] = run_one,
) -> list[RunRecord]:
    """Run every spec not finished in ``out``; returns all run records in ``specs`` order.

    ``on_done(spec, record, resumed)`` is called per run (resumed runs first);
    ``on_redo(path, why)`` for each of this sweep's run files that is damaged and
    will be redone. ``runner`` is the function a worker calls (tests swap in one
    that dies).
    """
    out = Path(out)
    _check_unique(specs)
    ids = [s.run_id for s in specs]
    (out / RUNS_DIR).mkdir(parents=True, exist_ok=True)
    replay_dir = out / "replays"
    records = _resumed(specs, out, replay, on_done, on_redo)
    pending = [s for s in specs if s.run_id not in records]

    def finish(spec: RunSpec, output: RunOutput) -> None:
        record = store_replay(output, replay_dir)
        write_json_atomically(out / RUNS_DIR / f"{spec.run_id}.json", record.to_json())
        records[spec.run_id] = record
        if on_done:
            on_done(spec, record, False)

    if pending:
        if ray_address is not None:
            _run_on_ray(pending, ray_address, replay, finish, runner)
        elif workers <= 1:
            for spec in pending:
                try:
                    output = runner(spec, replay)
                except Exception as exc:  # as the pool and Ray report a run that raised
                    raise _run_failure(spec, exc) from exc
                finish(spec, output)
        else:
            _run_on_pool(pending, workers, replay, finish, runner)
    return [records[i] for i in ids]


def _resumed(
    specs: list[RunSpec],
    out: Path,
    replay: bool,
    on_done: Callable[[RunSpec, RunRecord, bool], None] | None,
    on_redo: Callable[[Path, str], None] | None,
) -> dict[str, RunRecord]:
    """The specs' runs already finished in ``out``; a file holding another sweep's run is refused."""
    files = read_run_files(out)
    done, legacy = files.records, files.legacy
    ids = {s.run_id for s in specs}
    for path, why in files.damaged:
        if on_redo and path.stem in ids:
            on_redo(path, why)
    records: dict[str, RunRecord] = {}
    weights: dict[str, WeightsIdentity | None] = {}
    for spec in specs:
        if spec.run_id in legacy:
            raise SweepError(
                f"{out / RUNS_DIR / spec.run_id}.json was written by an older safpick that did not record "
                "its scenario's SHA-256; use another --out folder"
            )
        record = done.get(spec.run_id)
        if record is None:
            continue
        if not _matches(spec, record):
            raise SweepError(
                f"{out / RUNS_DIR / spec.run_id}.json holds a different run (another sweep's settings, or "
                "the scenario file changed since, or its CSV of heads did); use another --out folder"
            )
        _check_same_weights(spec, record, out / RUNS_DIR / f"{spec.run_id}.json", weights)
        if replay and not (record.replay and Path(record.replay).exists()):
            continue  # redo it to write the replay
        # The same scenario may be spelt another way this time (./a.toml, a.toml): group it as now.
        record = dataclasses.replace(record, key=spec.key())
        records[spec.run_id] = record
        if on_done:
            on_done(spec, record, True)
    return records


def _started_marker(spec: RunSpec, runner: Callable, replay: bool, markers: str) -> RunOutput:
    """Run ``runner`` in a pool worker, leaving ``<run id>.<pid>`` in ``markers`` while it runs."""
    marker = Path(markers) / f"{spec.run_id}.{os.getpid()}"
    marker.touch()
    try:
        return runner(spec, replay)
    finally:
        marker.unlink(missing_ok=True)


def _charge_deaths(markers: Path, processes: dict, deaths: dict[str, int]) -> bool:
    """After a pool broke: charge each run whose worker died on its own (the executor terminated
    the others); True if any was charged. A run charged more than ``MAX_RETRIES`` times stops the sweep."""
    import signal

    charged = False
    for marker in markers.iterdir():
        run_id, _, pid = marker.name.rpartition(".")
        marker.unlink()
        process = processes.get(int(pid))
        if process is None or process.exitcode in (0, -signal.SIGTERM):
            continue
        deaths[run_id] += 1
        charged = True
        if deaths[run_id] > MAX_RETRIES:
            raise SweepError(f"run {run_id}: its worker died {deaths[run_id]} times")
    return charged


def _run_on_pool(
    pending: list[RunSpec],
    workers: int,
    replay: bool,
    finish: Callable[[RunSpec, RunOutput], None],
    runner: Callable,
) -> None:
    import multiprocessing
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
    from concurrent.futures.process import BrokenProcessPool

    order = {s.run_id: k for k, s in enumerate(pending)}
    deaths = dict.fromkeys(order, 0)
    todo = list(pending)
    context = multiprocessing.get_context("spawn")  # no inherited threads or MuJoCo state
    fruitless = 0  # breaks in a row that finished nothing and were charged to no run
    with tempfile.TemporaryDirectory(prefix="safpick-workers-") as markers:
        while todo:
            pool = ProcessPoolExecutor(max_workers=min(workers, len(todo)), mp_context=context)
            futures = {
                pool.submit(_started_marker, spec, runner, replay, markers): spec
                for spec in sorted(todo, key=lambda s: order[s.run_id])
            }
            processes = dict(pool._processes or {})  # pid -> Process: to tell which worker died
            todo = []
            failure: RuntimeError | None = None
            broken = False
            finished_before = len(order) - len(futures)
            interrupted = False
            try:
                while futures and not broken and failure is None:
                    finished, _ = wait(futures, return_when=FIRST_COMPLETED)
                    processes.update(pool._processes or {})
                    for future in finished:
                        spec = futures.pop(future)
                        error = future.exception()
                        if error is None:
                            finish(spec, future.result())
                        elif isinstance(error, BrokenProcessPool):
                            broken = True
                            todo.append(spec)
                        elif failure is None:
                            failure = _run_failure(spec, error)
                            todo.append(spec)
                # The pool broke or a run failed: keep what finished, the rest goes round again.
                for future, spec in futures.items():
                    if future.done() and future.exception() is None:
                        finish(spec, future.result())
                    else:
                        todo.append(spec)
            except KeyboardInterrupt:
                interrupted = True  # stop now: the runs in flight are lost, the finished ones kept
                for future, spec in futures.items():  # including those done since the last wait
                    if future.done() and not future.cancelled() and future.exception() is None:
                        finish(spec, future.result())
                raise
            finally:
                # Waiting for the runs in flight made Ctrl-C take 12-19 s; they are stopped instead.
                pool.shutdown(wait=failure is None and not broken and not interrupted, cancel_futures=True)
                for process in processes.values():
                    if process.is_alive():
                        process.terminate()
                        process.join(5)
            if failure is not None:
                raise failure
            if broken:
                charged = _charge_deaths(Path(markers), processes, deaths)
                # A break no run is charged with (a worker killed between runs, or by SIGTERM), and
                # after which nothing finished, counts here, or such a pool would rebuild forever.
                progressed = len(order) - len(todo) > finished_before
                fruitless = 0 if progressed or charged else fruitless + 1
                if fruitless > MAX_RETRIES:
                    raise SweepError(
                        f"the worker pool broke {fruitless} times in a row with no run finishing "
                        f"({len(todo)} run(s) left)"
                    )
            todo.sort(key=lambda s: order[s.run_id])


RAY_CONNECT_TIMEOUT_S = 5.0
"""How long a cluster's address may take to accept a connection before the sweep gives up on it."""


def check_ray_address(address: str) -> None:
    """Refuse an address Ray cannot use, before any work: 'local', 'auto', HOST:PORT or
    ray://HOST:PORT, and for the last two something must accept a TCP connection there (Ray itself
    waits for minutes on a closed port); a ValueError naming the address."""
    if address in ("local", "auto"):
        return
    match = re.fullmatch(r"(ray://)?([A-Za-z0-9._\-]+|\[[0-9A-Fa-f:]+\]):([0-9]{1,5})", address)
    if match is None or not 0 < int(match.group(3)) < 65536:
        raise ValueError(f"--ray {address}: give 'local', 'auto', HOST:PORT or ray://HOST:PORT")
    import socket

    host, port = match.group(2).strip("[]"), int(match.group(3))
    try:
        with socket.create_connection((host, port), timeout=RAY_CONNECT_TIMEOUT_S) as connection:
            answer = _http2_handshake(connection)
    except OSError as exc:
        why = exc.strerror or type(exc).__name__
        raise ValueError(f"--ray {address}: no Ray cluster answers there ({why})") from None
    # Ray's GCS and its client server are gRPC services: they answer HTTP/2's preface with a SETTINGS
    # frame (type 4 in a 9-byte header). Anything else (an HTTP/1 server, silence) would leave
    # ray.init waiting for minutes.
    if len(answer) < 9 or answer[3] != 0x04:
        said = (
            "answered, but not with HTTP/2" if answer else f"said nothing within {RAY_CONNECT_TIMEOUT_S:g} s"
        )
        raise ValueError(
            f"--ray {address}: what answers there is not a Ray cluster (it {said}; Ray speaks gRPC)"
        )


_HTTP2_PREFACE = b"PRI * HTTP/2.0\r\n\r\nSM\r\n\r\n" + bytes([0, 0, 0, 4, 0, 0, 0, 0, 0])
"""HTTP/2's client connection preface and an empty SETTINGS frame (RFC 9113, section 3.4)."""


def _http2_handshake(connection) -> bytes:
    """The first 9 bytes the server sends after HTTP/2's preface (fewer if it closes or times out)."""
    connection.settimeout(RAY_CONNECT_TIMEOUT_S)
    connection.sendall(_HTTP2_PREFACE)
    answer = b""
    try:
        while len(answer) < 9:
            chunk = connection.recv(9 - len(answer))
            if not chunk:
                break
            answer += chunk
    except TimeoutError:
        pass
    return answer


def _run_on_ray(
    pending: list[RunSpec],
    address: str,
    replay: bool,
    finish: Callable[[RunSpec, RunOutput], None],
    runner: Callable,
) -> None:
    try:
        import ray
    except ImportError:
        raise SweepError(
            "--ray needs the ray package: pip install 'safpick[ray]' (in a checkout: pip install -e '.[ray]')"
        ) from None
    started_here = not ray.is_initialized()
    if started_here:
        try:
            check_ray_address(address)
            if address == "local":
                # Ray runs its workers at nice 15 by default; a local sweep's workers are the work.
                os.environ.setdefault("RAY_worker_niceness", "0")
                ray.init(include_dashboard=False, log_to_driver=False)
            else:
                ray.init(address=address, log_to_driver=False)
        except Exception as exc:  # Ray's own errors for a cluster that is not there (ConnectionError...)
            first = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
            raise SweepError(first if first.startswith("--ray") else f"--ray {address}: {first}") from None
    try:
        remote = ray.remote(max_retries=MAX_RETRIES, num_cpus=1)(runner)
        refs = {remote.remote(spec, replay): spec for spec in pending}
        try:
            while refs:
                ready, _ = ray.wait(list(refs), num_returns=1)
                for ref in ready:
                    spec = refs.pop(ref)
                    try:
                        record = ray.get(ref)
                    except Exception as exc:
                        # A task error wraps what the run raised (its text holds the remote traceback).
                        raise _run_failure(spec, getattr(exc, "cause", None) or exc, " on Ray")  # noqa: B904
                    finish(spec, record)
        finally:
            for ref in refs:  # after an error or an interrupt, stop what is still queued or running
                ray.cancel(ref, force=True)
    finally:
        if started_here:
            ray.shutdown()
