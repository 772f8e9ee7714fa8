"""Property-based input fuzzing (Hypothesis): whatever a scenario file, an option or a planner
parameter holds, safpick exits 0 or 2 with at most one line of error, never a traceback or an
internal error, and an output file is either complete or absent.

CI runs a fixed number of examples with a fixed seed (``derandomize``), so the suite stays within its
time; before a release run more, for example::

    SAFPICK_FUZZ_EXAMPLES=2000 python -m pytest tests/test_fuzz.py

(docs/reliability.md records what the longer runs tried and found).
"""

from __future__ import annotations

import dataclasses
import json
import math
import os

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from safpick import planner
from safpick.sim.arm_model import SimConfig
from safpick.sim.camera import PerceptionConfig
from safpick.sim.cli import main
from safpick.sim.crop import CropConfig
from safpick.sim.field import ExplicitFieldConfig
from safpick.sim.motion import MotionConfig
from safpick.sim.picking import PickingConfig
from safpick.sim.robot import DeltaGeometry
from safpick.sim.rows import TrialConfig

EXAMPLES = int(os.environ.get("SAFPICK_FUZZ_EXAMPLES", "25"))
FUZZ = settings(
    max_examples=EXAMPLES,
    derandomize=True,  # the same examples every run: a CI failure reproduces
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)

TABLES = {
    "motion": MotionConfig,
    "sim": SimConfig,
    "crop": CropConfig,
    "picking": PickingConfig,
    "perception": PerceptionConfig,
    "trial": TrialConfig,
}
KEYS = [(table, f.name) for table, cls in TABLES.items() for f in dataclasses.fields(cls)]
KEYS += [("robot", f.name) for f in dataclasses.fields(DeltaGeometry)]
KEYS += [("field", f.name) for f in dataclasses.fields(ExplicitFieldConfig) if f.name != "points"]
KEYS += [("motion", "no_such_key"), ("nonsense", "key")]

EXTREME_FLOATS = st.sampled_from(
    [0.0, -0.0, 5e-324, 1e-300, 1e-9, 1e300, -1e300, math.inf, -math.inf, math.nan, 0.5, 2.0, -1.0]
)
HUGE_INTS = st.sampled_from([0, 1, -1, 2, 7, 2**31, 2**40, 2**63 - 1, 2**70, -(2**70)])
SCALARS = st.one_of(
    EXTREME_FLOATS,
    HUGE_INTS,
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-(2**80), max_value=2**80),
    st.booleans(),
    st.text(max_size=12),
)
VALUES = st.one_of(
    SCALARS, st.lists(SCALARS, max_size=4), st.lists(st.lists(SCALARS, max_size=3), max_size=3)
)


def _toml(value: object) -> str:
    """A value as TOML (floats as TOML spells nan and inf, strings as JSON's escapes, which TOML reads)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, int):
        return str(value)
    if isinstance(value, str):
        return json.dumps(value)
    return "[" + ", ".join(_toml(v) for v in value) + "]"


def _assert_clean(code: int, err: str) -> None:
    assert code in (0, 2), err
    assert "Traceback" not in err and "internal error" not in err, err
    if code == 2:
        assert len(err.strip().splitlines()) == 1, err


@FUZZ
@given(overrides=st.lists(st.tuples(st.sampled_from(KEYS), VALUES), min_size=1, max_size=3))
def test_any_scenario_file_is_a_clean_answer(tmp_path_factory, capsys, overrides):
    tables: dict[str, dict[str, object]] = {"field": {"kind": "explicit", "points": [[0.05, 0.02, -0.7]]}}
    for (table, key), value in overrides:
        tables.setdefault(table, {})[key] = value
    text = "\n".join(
        f"[{table}]\n" + "\n".join(f"{key} = {_toml(value)}" for key, value in keys.items())
        for table, keys in tables.items()
    )
    path = tmp_path_factory.mktemp("scenario") / "fuzz.toml"
    path.write_text(text + "\n")
    code = main(["scene", str(path)])
    _assert_clean(code, capsys.readouterr().err)


PLANNERS = [name for name in planner.available() if name not in ("ortools",)]  # ortools: 30 s a solve


@FUZZ
@given(
    name=st.sampled_from(PLANNERS),
    params=st.lists(
        st.tuples(
            st.sampled_from(
                [
                    "runs",
                    "max_trials",
                    "max_candidates",
                    "evaluations",
                    "population",
                    "ants",
                    "alpha",
                    "rho",
                    "time_limit",
                    "max_rounds",
                    "max_moves",
                    "samples",
                    "polish",
                    "decode",
                    "swarm_size",
                    "nope",
                ]
            ),
            # Extreme values only: an ordinary count like 5 000 000 evaluations is valid and would
            # simply run for minutes.
            st.one_of(EXTREME_FLOATS, HUGE_INTS, st.booleans(), st.text(max_size=8)),
        ),
        max_size=2,
    ),
)
def test_any_planner_parameter_is_a_clean_answer_and_outputs_are_whole(
    tmp_path_factory, capsys, name, params
):
    out = tmp_path_factory.mktemp("plan") / "plan.json"
    args = ["plan", "paper-25", "--planner", name, "--json", str(out), "--optimum-time", "0"]
    for key, value in params:
        args += ["--param", f"{key}={_toml(value) if not isinstance(value, str) else value}"]
    code = main(args)
    _assert_clean(code, capsys.readouterr().err)
    if code == 0:
        json.loads(out.read_text())  # complete
    else:
        assert not out.exists()


OPTIONS = st.sampled_from(
    [
        "--stop",
        "--seed",
        "--planner-seed",
        "--row",
        "--step",
        "--n-seeds",
        "--first-seed",
        "--workers",
        "--rows",
        "--row-length",
        "--ray",
        "--objectives",
        "--planners",
        "--frame",
        "--threads",
        "--n",
        "--init",
    ]
)


@FUZZ
@given(
    command=st.sampled_from(["scene", "plan", "run", "trial", "train", "report", "planners"]),
    options=st.lists(st.tuples(OPTIONS, st.one_of(st.text(max_size=8), SCALARS.map(str))), max_size=3),
)
def test_any_command_line_is_a_clean_answer(tmp_path_factory, capsys, command, options):
    folder = tmp_path_factory.mktemp("cli")
    args = [command]
    for option, value in options:
        args += [option, value]
    # Where every fuzzed option happens to be valid, the work stays small: the options appended last
    # win. A trial gets --help: only argparse sees its options here (their checks before work are
    # tested one by one in tests/test_trial.py), as a valid trial of whole rows would run for minutes.
    if command == "trial":
        args += ["--out", str(folder / "out"), "--help"]
    if command == "train":
        args += ["--steps", "1", "--batch", "2", "--n", "5", "--out", str(folder / "out")]
    if command == "report":
        args += ["--out", str(folder / "out")]
    if command == "run":
        args += ["--planner", "nearest-neighbour"]
    try:
        code = main(args)
    except SystemExit as exc:  # argparse's own usage errors and --help
        code = exc.code if isinstance(exc.code, int) else 2
    _assert_clean(code, capsys.readouterr().err)
