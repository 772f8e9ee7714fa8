"""A sweep's statistics, typed: planners compared on executed time over paired fields.

Statistics are per scenario and objective, over seeds (each seed is one field,
worked by every planner, so comparisons are paired):

* mean and 95% t-interval of executed time (driving + picking), heads per
  hour, executed TCP path and planning time per run;
* for each planner against the best one (lowest mean executed time among
  those that picked the most heads): the mean paired difference, its 95%
  interval, and a paired t-test (the seed paper used t-tests), Holm-adjusted
  over the planners compared with the same best (the best is chosen on the same
  data, and every other planner is tested against it), with a Wilcoxon
  signed-rank test beside it, as executed times need not be normal;
* time-aware against length-optimal sequencing: for each planner run with both
  objectives, the paired change in executed time.

Runs whose physics diverged (or whose chassis did not settle) are listed, and
their fields (scenario, objective, seed) are left out of the statistics for
every planner: their times are not the robot's, and what remains stays paired.
"""

from __future__ import annotations

import dataclasses
import math
from collections import Counter, defaultdict
from collections.abc import Hashable, Mapping
from dataclasses import dataclass
from typing import TypeVar

import numpy as np

from safpick.planner.learned.weights import WeightsIdentity
from safpick.sim.results import RunRecord

K = TypeVar("K", bound=Hashable)


@dataclass(frozen=True)
class MeanCI:
    """A mean over runs and the half-width of its 95% t-interval (nan for a single run)."""

    mean: float
    half_width: float


@dataclass(frozen=True)
class PairedChange:
    """Paired differences of executed time (s) between two sets of runs on the same fields."""

    mean: float
    half_width: float
    """Half-width of the 95% t-interval of the mean difference."""
    t_p: float
    """Paired t-test p (nan where undefined: one field, or no spread in the differences)."""
    wilcoxon_p: float
    n: int
    """Fields compared."""
    picked_diff: float = math.nan
    """Mean difference in heads picked: a difference in time between unequal work."""
    t_p_holm: float = math.nan
    """The t-test p, Holm-adjusted over the planners compared with the same best."""


@dataclass(frozen=True)
class PlannerRow:
    """One planner on one (scenario, objective): its means over seeds, and its change against the best."""

    seeds: int
    picked: float
    heads: float
    reachable: float
    executed_time_s: MeanCI
    heads_per_hour: MeanCI
    path_length_m: MeanCI
    tour_length_m: MeanCI
    planning_time_s: MeanCI
    collateral_contacts: MeanCI
    energy_j: MeanCI
    retries: MeanCI
    damaged_parts: MeanCI
    heads_knocked_out: MeanCI
    time_with_planning_s: MeanCI
    """Executed time plus every plan's wall-clock time (the clock's; the robot would have waited)."""
    heads_never_detected: MeanCI
    localisation_failures: MeanCI
    replans: MeanCI
    vs_best: PairedChange


@dataclass(frozen=True)
class GroupSummary:
    scenario: str
    objective: str
    best: str
    planners: dict[str, PlannerRow]


@dataclass(frozen=True)
class TimeAwareChange:
    """Executed time with the ``time`` objective minus with a length objective, same planner and fields."""

    scenario: str
    planner: str
    length_objective: str
    change: PairedChange
    reduction_pct: float


@dataclass(frozen=True)
class TrialSummary:
    groups: tuple[GroupSummary, ...]
    time_aware: tuple[TimeAwareChange, ...]
    problems: tuple[str, ...]
    """One line per run whose physics did not complete; its field is left out of every group."""
    weights: dict[str, WeightsIdentity] = dataclasses.field(default_factory=dict)
    """The trained weights each learned planner ran with, by planner label (one SHA-256 per label:
    :func:`check_one_setting`; the file as one of its runs names it)."""
    weights_unrecorded: dict[str, int] = dataclasses.field(default_factory=dict)
    """Of a planner in :attr:`weights`, how many runs record no weights (run files written before
    weights were recorded); planners with none such are left out."""

    def group(self, scenario: str, objective: str) -> GroupSummary:
        for g in self.groups:
            if (g.scenario, g.objective) == (scenario, objective):
                return g
        raise KeyError(f"no runs of scenario {scenario!r} with objective {objective!r} in the summary")

    def to_json(self) -> dict[str, object]:
        return dataclasses.asdict(self)


SUMMARY_METRICS = (
    "executed_time_s",
    "heads_per_hour",
    "path_length_m",
    "tour_length_m",
    "planning_time_s",
    "collateral_contacts",
    "energy_j",
    "retries",
    "damaged_parts",
    "heads_knocked_out",
    "time_with_planning_s",
    "heads_never_detected",
    "localisation_failures",
    "replans",
)
"""Per-run figures the summary gives a mean and interval for (planning time, and so the time with
planning, are the clock's)."""


def mean_ci(values: list[float]) -> MeanCI:
    """Mean and half-width of the 95% t-interval (nan half-width for one value)."""
    from scipy import stats

    x = np.asarray(values, dtype=float)
    if len(x) < 2:
        return MeanCI(float(x.mean()) if len(x) else math.nan, math.nan)
    half = float(stats.t.ppf(0.975, len(x) - 1) * x.std(ddof=1) / math.sqrt(len(x)))
    return MeanCI(float(x.mean()), half)


def paired(a: list[float], b: list[float]) -> PairedChange:
    """a - b paired: mean, 95% half-width, t-test and Wilcoxon p-values."""
    from scipy import stats

    d = np.asarray(a, dtype=float) - np.asarray(b, dtype=float)
    m = mean_ci(list(d))
    # No spread in the differences (one seed, or the same change on every field): the tests are undefined.
    if len(d) < 2 or np.ptp(d) <= 1e-9 * max(1.0, float(np.abs(d).max())):
        return PairedChange(m.mean, m.half_width, math.nan, math.nan, len(d))
    t_p = float(stats.ttest_rel(a, b).pvalue)
    try:
        w_p = float(stats.wilcoxon(d).pvalue)
    except ValueError:
        w_p = math.nan
    return PairedChange(m.mean, m.half_width, t_p, w_p, len(d))


def holm(p_values: dict[str, float]) -> dict[str, float]:
    """Holm-Bonferroni adjusted p-values (family-wise error); undefined (nan) ones stay out of the family."""
    defined = sorted((p, name) for name, p in p_values.items() if not math.isnan(p))
    adjusted = dict.fromkeys(p_values, math.nan)
    running = 0.0
    for rank, (p, name) in enumerate(defined):
        running = max(running, min(1.0, (len(defined) - rank) * p))
        adjusted[name] = running
    return adjusted


def paired_runs(runs: dict[int, RunRecord], baseline: dict[int, RunRecord]) -> tuple[PairedChange, list[int]]:
    """``runs`` against ``baseline`` (runs by seed) on their common seeds, which it returns too:
    executed time paired (:func:`paired`), and the mean difference in heads picked (nan without one)."""
    seeds = sorted(set(runs) & set(baseline))
    change = paired(
        [runs[s].totals.executed_time_s for s in seeds], [baseline[s].totals.executed_time_s for s in seeds]
    )
    picked = [runs[s].totals.picked - baseline[s].totals.picked for s in seeds]
    return dataclasses.replace(change, picked_diff=float(np.mean(picked)) if seeds else math.nan), seeds


def fastest(table: Mapping[K, tuple[float, float]]) -> K:
    """Lowest mean executed time among the keys that picked the most heads (a miss saves time).

    ``table`` maps a planner (or any key) to ``(mean heads picked, mean executed time)``.
    """
    most = max(picked for picked, _ in table.values())
    return min((k for k in table if table[k][0] >= most - 0.5), key=lambda k: table[k][1])


def showcase_run(records: list[RunRecord]) -> int:
    """Index of the run a trial replays: the first seed of the fastest (planner, objective) on the
    first scenario, among those that picked the most heads."""
    first = records[0].key.scenario
    runs: dict[tuple[str, str], list[RunRecord]] = {}
    for r in records:
        if r.key.scenario == first:
            runs.setdefault((r.key.planner, r.key.objective), []).append(r)
    table = {
        k: (
            float(np.mean([r.totals.picked for r in v])),
            float(np.mean([r.totals.executed_time_s for r in v])),
        )
        for k, v in runs.items()
    }
    planner, objective = fastest(table)
    return next(
        i
        for i, r in enumerate(records)
        if (r.key.scenario, r.key.planner, r.key.objective) == (first, planner, objective)
    )


def problems(records: list[RunRecord]) -> list[str]:
    """One line per run whose physics diverged or whose chassis did not settle somewhere."""
    return [
        f"{r.key.scenario} {r.key.planner} {r.key.objective} seed {r.key.seed}: " + "; ".join(r.problems())
        for r in records
        if not r.completed
    ]


def comparable(records: list[RunRecord]) -> list[RunRecord]:
    """The runs the statistics use: none on a field where some planner's physics did not complete."""
    broken = {r.key.field for r in records if not r.completed}
    return [r for r in records if r.key.field not in broken]


def _metric(record: RunRecord, name: str) -> float:
    if name == "planning_time_s":
        return record.planning_time_s
    if name == "time_with_planning_s":
        return record.totals.executed_time_s + record.planning_time_s
    return getattr(record.totals, name)


def _group(scenario: str, objective: str, by_planner: dict[str, dict[int, RunRecord]]) -> GroupSummary:
    """One (scenario, objective): each planner's row, the best, and each against the best."""
    means = {
        planner: {name: mean_ci([_metric(r, name) for r in by_seed.values()]) for name in SUMMARY_METRICS}
        for planner, by_seed in by_planner.items()
    }
    picked = {
        planner: float(np.mean([r.totals.picked for r in by_seed.values()]))
        for planner, by_seed in by_planner.items()
    }
    best = fastest({p: (picked[p], means[p]["executed_time_s"].mean) for p in by_planner})
    against = {p: paired_runs(by_seed, by_planner[best])[0] for p, by_seed in by_planner.items()}
    adjusted = holm({p: change.t_p for p, change in against.items() if p != best})
    rows = {}
    for planner, by_seed in by_planner.items():
        totals = [r.totals for r in by_seed.values()]
        rows[planner] = PlannerRow(
            seeds=len(totals),
            picked=picked[planner],
            heads=float(np.mean([t.heads for t in totals])),
            reachable=float(np.mean([t.heads - t.unreachable for t in totals])),
            **means[planner],
            vs_best=dataclasses.replace(against[planner], t_p_holm=adjusted.get(planner, math.nan)),
        )
    return GroupSummary(scenario, objective, best, rows)


class MixedRunsError(ValueError):
    """Runs that one report cannot compare; the message is one line meant for the user."""


def check_one_setting(records: list[RunRecord]) -> None:
    """Refuse runs a report would mix up: two of one key (scenario, planner, objective, seed), as
    two scenario files of one name give, one scenario worked over different rows, or one learned
    planner's runs with different weights."""
    seen: dict[tuple, str] = {}
    settings: dict[str, set[tuple[float, int]]] = defaultdict(set)
    weights: dict[str, dict[str, str]] = defaultdict(dict)  # planner -> SHA-256 -> a run with them
    for r in records:
        key = (r.key.scenario, r.key.planner, r.key.objective, r.key.seed)
        if key in seen:
            raise MixedRunsError(
                f"runs {seen[key]} and {r.run_id} are both {' / '.join(map(str, key[:3]))} / seed {key[3]} "
                "(scenario files of one name, or other row settings): report them from separate folders"
            )
        seen[key] = r.run_id
        settings[r.key.scenario].add((r.row_length, r.rows))
        if r.planner_weights is not None:
            weights[r.key.planner].setdefault(r.planner_weights.sha256, r.run_id)
    for planner, by_sha in weights.items():
        if len(by_sha) > 1:
            (sha_a, run_a), (sha_b, run_b) = list(by_sha.items())[:2]
            raise MixedRunsError(
                f"runs {run_a} and {run_b} of {planner} ran different weights (SHA-256 {sha_a[:12]} and "
                f"{sha_b[:12]}): report them from separate folders"
            )
    for scenario, worked in settings.items():
        if len(worked) > 1:
            shown = "; ".join(f"{length:g} m x {rows} row(s)" for length, rows in sorted(worked))
            raise MixedRunsError(
                f"runs of {scenario} over different rows ({shown}) cannot be compared in one report: "
                "report them from separate folders"
            )


def canonical_order(records: list[RunRecord]) -> list[RunRecord]:
    """The order a report lists runs in, however they were gathered: scenario, seed, objective,
    planner (so a trial and a ``safpick report`` of the same runs write the same files)."""
    return sorted(records, key=lambda r: (r.key.scenario, r.key.seed, r.key.objective, r.key.planner))


def summarise(records: list[RunRecord]) -> TrialSummary:
    """The statistics behind the summary, per (scenario, objective), over :func:`comparable` runs."""
    check_one_setting(records)
    groups: dict[tuple[str, str], dict[str, dict[int, RunRecord]]] = defaultdict(lambda: defaultdict(dict))
    for r in comparable(records):
        groups[(r.key.scenario, r.key.objective)][r.key.planner][r.key.seed] = r
    time_aware = []
    for (scenario, objective), by_planner in groups.items():
        if objective == "time" or (scenario, "time") not in groups:
            continue
        timed = groups[(scenario, "time")]
        for planner, by_seed in by_planner.items():
            if planner not in timed:
                continue
            change, seeds = paired_runs(timed[planner], by_seed)
            if not seeds:
                continue
            mean_length = float(np.mean([by_seed[s].totals.executed_time_s for s in seeds]))
            reduction = -100 * change.mean / mean_length if mean_length else math.nan
            time_aware.append(TimeAwareChange(scenario, planner, objective, change, reduction))
    weights = {r.key.planner: r.planner_weights for r in records if r.planner_weights is not None}
    unrecorded = Counter(r.key.planner for r in records if r.planner_weights is None)
    return TrialSummary(
        groups=tuple(
            _group(scenario, objective, by_planner) for (scenario, objective), by_planner in groups.items()
        ),
        time_aware=tuple(time_aware),
        problems=tuple(problems(records)),
        weights=weights,
        weights_unrecorded={p: n for p in weights if (n := unrecorded[p])},
    )
