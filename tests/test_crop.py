"""The compliant crop: plants that bend as their declared stiffness says, heads the nozzle must
really capture, closed-loop picking with retries, and what the arm does to the crop."""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np
import pytest
from scipy import integrate

from safpick.sim import names
from safpick.sim.camera import PerceptionConfig
from safpick.sim.cell import build_cell
from safpick.sim.crop import CropConfig
from safpick.sim.execute import Executor
from safpick.sim.field import HEAD_RADIUS, Field
from safpick.sim.picking import PickingConfig
from safpick.sim.results import PickOutcome
from safpick.sim.scenario import load
from safpick.sim.trial import run_stop

PLANT_X = 0.6  # m along the row: well away from the arm, held at home over x = 0


def one_plant_field(height: float = 0.7, heads=None, roots=None) -> Field:
    heads = np.zeros((0, 3)) if heads is None else heads
    roots = np.zeros((0, 3)) if roots is None else roots
    n = len(heads)
    return Field(
        head_positions=np.asarray(heads, dtype=np.float64).reshape(-1, 3),
        head_plant=np.zeros(n, dtype=np.int64),
        branch_roots=np.asarray(roots, dtype=np.float64).reshape(-1, 3),
        plant_positions=np.array([[PLANT_X, 0.0, 0.0]]),
        plant_heights=np.array([height]),
        plant_row=np.zeros(1, dtype=np.int64),
        row_length=1.0,
    )


def _stem_tip(cell, data, height: float) -> np.ndarray:
    """The top of the stem's last segment, in the world."""
    segments = cell.scenario.crop.stem_segments
    body = cell.model.body(names.stem_body(0, segments - 1)).id
    return data.xpos[body] + data.xmat[body].reshape(3, 3) @ np.array([0.0, 0.0, height / segments])


def test_a_stem_deflects_as_its_declared_cantilever_stiffness_and_springs_back():
    height, force = 0.7, 0.08
    sc = load("field-yuhong1")
    cell = build_cell(sc, one_plant_field(height), context=False)
    model, data = cell.model, cell.make_data(0.0)
    rest = _stem_tip(cell, data, height)
    top = cell.model.body(names.stem_body(0, sc.crop.stem_segments - 1)).id
    # A horizontal force at the tip, held until the stem is still.
    mujoco.mj_applyFT(model, data, np.array([force, 0, 0]), np.zeros(3), rest, top, data.qfrc_applied)
    for _ in range(round(6.0 / model.opt.timestep)):
        mujoco.mj_step(model, data)
    bent = _stem_tip(cell, data, height) - rest
    # The tapered stem's cantilever, integrated here on its own: delta = F * int (H - z)^2 / (E I(z)) dz.
    crop = sc.crop

    def inverse_rigidity(z: float) -> float:
        r = (crop.stem_base_diameter + z / height * (crop.stem_top_diameter - crop.stem_base_diameter)) / 2
        return (height - z) ** 2 / (crop.elastic_modulus * math.pi * r**4 / 4)

    expected = force * integrate.quad(inverse_rigidity, 0.0, height)[0]
    assert force / crop.stem_tip_stiffness(height) == pytest.approx(expected, rel=1e-9)
    assert bent[0] == pytest.approx(expected, rel=0.10)
    assert abs(bent[1]) < 1e-6 and 0.01 < expected / height < 0.05  # small deflection, in the push's plane
    # Let go: back within a millimetre of rest within 3 s, and it stays there.
    data.qfrc_applied[:] = 0.0
    away = []
    for _ in range(round(5.0 / model.opt.timestep)):
        mujoco.mj_step(model, data)
        away.append(np.linalg.norm(_stem_tip(cell, data, height) - rest))
    away = np.array(away)
    back = np.flatnonzero(away > 1e-3)
    last_away_s = (back[-1] + 1) * model.opt.timestep if len(back) else 0.0
    assert last_away_s < 3.0 and away[-1] < 1e-3


def test_a_plant_sways_with_the_damping_ratio_it_declares():
    """Free sway after a push: the log decrement of the tip's swing gives the first mode's damping
    ratio (plants, branches and heads on the stem included)."""
    sc = load("field-yuhong1")
    heads = np.array([[PLANT_X + 0.08, 0.0, 0.55], [PLANT_X - 0.05, 0.04, 0.50]])
    roots = np.array([[PLANT_X, 0.0, 0.50], [PLANT_X, 0.0, 0.46]])
    cell = build_cell(sc, one_plant_field(0.7, heads, roots), context=False)
    model, data = cell.model, cell.make_data(0.0)
    height = float(cell.model.body(names.stem_body(0, 2)).pos[2]) * 3 / 2  # three equal segments
    rest = _stem_tip(cell, data, height)
    top = model.body(names.stem_body(0, 2)).id
    mujoco.mj_applyFT(model, data, np.array([0.05, 0, 0]), np.zeros(3), rest, top, data.qfrc_applied)
    for _ in range(round(6.0 / model.opt.timestep)):
        mujoco.mj_step(model, data)
    data.qfrc_applied[:] = 0.0
    swing = []
    for _ in range(round(4.0 / model.opt.timestep)):
        mujoco.mj_step(model, data)
        swing.append((_stem_tip(cell, data, height) - rest)[0])
    swing = np.array(swing)
    peaks = [k for k in range(1, len(swing) - 1) if swing[k - 1] < swing[k] > swing[k + 1] and swing[k] > 0]
    assert len(peaks) >= 3
    decrement = np.log(swing[peaks[0]] / swing[peaks[1]])
    zeta = decrement / math.sqrt(4 * math.pi**2 + decrement**2)
    assert zeta == pytest.approx(sc.crop.damping_ratio, rel=0.25)


def test_the_stem_chain_matches_the_whole_stems_cantilever_when_it_does_not_taper():
    uniform = CropConfig(stem_base_diameter=0.01, stem_top_diameter=0.01)
    radius, height = 0.005, 0.7
    cantilever = 3 * uniform.elastic_modulus * math.pi * radius**4 / 4 / height**3
    assert uniform.stem_tip_stiffness(height) == pytest.approx(cantilever, rel=1e-12)
    # A branch is one hinge: its tip stiffness is the cantilever's exactly.
    length = 0.1
    k = uniform.branch_hinge_stiffness(length)
    assert k / length**2 == pytest.approx(3 * uniform.elastic_modulus * math.pi * 0.0025**4 / 4 / length**3)


def test_a_capitulum_beyond_the_capture_radius_is_never_captured_and_one_at_the_tip_always_is():
    picking = PickingConfig()
    rng = np.random.default_rng(7)
    assert all(picking.captured(0.0, rng) for _ in range(2000))
    assert all(picking.captured(picking.certain_radius, rng) for _ in range(500))
    assert not any(picking.captured(picking.capture_radius + 1e-6, rng) for _ in range(2000))
    # In between the chance falls with the offset, as the documented line says.
    middle = (picking.capture_radius + picking.certain_radius) / 2
    share = np.mean([picking.captured(middle, rng) for _ in range(4000)])
    assert share == pytest.approx(0.5, abs=0.03)


def test_the_offset_judged_is_the_one_the_head_keeps_for_the_capture_time():
    picking = PickingConfig(capture_time=0.1)
    dt = 0.002
    offsets = np.full(125, 0.030)  # a 0.25 s dwell, the head far away ...
    offsets[40:70] = 0.001  # ... but near for 60 ms only: not long enough
    assert picking.held_offset(offsets, dt) == pytest.approx(0.030)
    offsets[40:100] = 0.001  # near for 120 ms
    assert picking.held_offset(offsets, dt) == pytest.approx(0.001)


# -- closed-loop picking on a plant built for the purpose -------------------------------------------


def _pushed_head_scene(tmp_path, aim: str, retries: int):
    """Head A free (static); head B 35 mm beside it and 55 mm higher, on a soft, overdamped branch:
    while the nozzle sits on A the platform presses B down, and B creeps back over seconds."""
    a = np.array([0.0, 0.06, 0.56])
    b = a + np.array([0.035, 0.0, 0.055])
    root = b + np.array([0.12, 0.0, -0.02])
    text = (
        "[scenario]\nname = 'pushed'\n"
        "[field]\nkind = 'explicit'\npoints = [[0.0, 0.06, -0.79]]\n"  # replaced by the field below
        "[crop]\nelastic_modulus = 2.0e6\ndamping_ratio = 8.0\n"
        f"[picking]\naim = '{aim}'\nmax_retries = {retries}\nsettle_speed = 0.05\n"
    )
    path = tmp_path / "pushed.toml"
    path.write_text(text)
    sc = load(path)
    field_ = Field(
        head_positions=np.array([a, b]),
        head_plant=np.array([-1, 0]),
        branch_roots=np.array([[np.nan] * 3, root]),
        plant_positions=np.array([[root[0], root[1], 0.0]]),
        plant_heights=np.array([root[2] + 0.05]),
        plant_row=np.zeros(1, dtype=np.int64),
    )
    cell = build_cell(sc, field_, context=False, touch_sensors=True)
    points = field_.head_positions - np.array([0.0, 0.0, sc.chassis.mount_height])
    return cell, points


@pytest.fixture(scope="module")
def pushed(tmp_path_factory):
    runs = {}
    for aim, retries in (("planned", 0), ("planned", 1), ("current", 1)):
        cell, points = _pushed_head_scene(tmp_path_factory.mktemp(aim), aim, retries)
        runs[aim, retries] = Executor(cell, 0.0, record_every=None, capture_seed=1).execute(
            points, np.array([0, 1]), head_ids=np.array([0, 1])
        )
    return runs


def test_a_head_pushed_by_the_platform_moves_and_an_approach_at_its_old_place_misses_it(pushed):
    open_loop = pushed["planned", 0]
    first, second = open_loop.picks
    assert first.picked
    assert open_loop.disturbance.max_head_displacement_mm > 1e3 * PickingConfig().capture_radius
    assert open_loop.disturbance.contacts["head"].onsets >= 1
    assert second.outcome is PickOutcome.CAPTURE_FAILED and second.attempts == 1
    assert second.capture_offset_mm > 1e3 * PickingConfig().capture_radius


def test_closed_loop_picking_re_aims_and_captures_it_and_the_retry_costs_time(pushed):
    retried = pushed["planned", 1]
    assert [p.picked for p in retried.picks] == [True, True]
    assert retried.picks[1].attempts == 2 and retried.retries == 1
    assert any(e.kind == "retry" and e.head == 1 for e in retried.events)
    # The retry's approach, dwell and retreat ran in the physics.
    assert retried.executed_time_s > pushed["planned", 0].executed_time_s + retried.picks[1].attempts * 0.25
    assert retried.executed_time_s > retried.predicted_time_s + 0.5
    # Aiming where the head is from the start needs no retry.
    aimed = pushed["current", 1]
    assert [p.picked for p in aimed.picks] == [True, True] and aimed.retries == 0
    assert any(e.kind == "reaim" and e.head == 1 for e in aimed.events)
    assert aimed.executed_time_s < retried.executed_time_s


# -- a field stop ---------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def field_stop():
    sc = load("field-yuhong1")
    sc = dataclasses.replace(sc, field=dataclasses.replace(sc.field, row_length=0.45))
    return sc, run_stop(sc, 0, "nearest-neighbour", seed=0), run_stop(sc, 0, "nearest-neighbour", seed=0)


def test_a_picked_head_stays_on_its_plant_and_collidable(field_stop):
    _, run, _ = field_stop
    picked = [p.head for p in run.execution.picks if p.picked]
    assert picked
    executor = Executor(run.cell, run.stop.chassis_x, record_every=None, picked_heads=picked)
    geoms = run.cell.handles.head_geoms[picked]
    assert np.all(executor.model.geom_contype[geoms] != 0)
    assert not np.allclose(executor.model.geom_rgba[geoms], run.cell.model.geom_rgba[geoms])


def test_the_physics_decides_and_says_what_it_did_to_the_crop(field_stop):
    _, run, _ = field_stop
    ex = run.execution
    assert ex.diverged is None
    assert ex.executed_time_s != ex.predicted_time_s
    for pick in ex.picks:
        assert pick.outcome in (PickOutcome.PICKED, PickOutcome.CAPTURE_FAILED, PickOutcome.OUT_OF_REACH)
        assert pick.attempts >= 1
        if pick.picked:
            assert pick.capture_offset_mm <= 1e3 * PickingConfig().capture_radius
    d = ex.disturbance
    assert d.moving_heads == len(run.cell.handles.moving_heads) > 0
    assert sum(c.onsets for c in d.contacts.values()) == ex.collateral_contacts > 0
    assert d.max_head_displacement_mm > HEAD_RADIUS * 1e3 / 10
    summary = ex.summary()
    assert summary["retries"] == ex.retries and summary["disturbance"]["moving_heads"] == d.moving_heads
    printed = "\n".join(run.lines())
    assert f"of {d.moving_heads} heads pushed beyond the capture radius" in printed
    assert ("retries   " in printed) == bool(ex.retries or ex.events)


def test_same_seed_same_picks_retries_and_damage(field_stop):
    _, a, b = field_stop
    assert a.execution.summary() == b.execution.summary()


@pytest.mark.parametrize("crop", ["compliant", "rigid"])
def test_statistics_taken_together_equal_those_taken_after_every_rollout(field_stop, monkeypatch, crop):
    """The executor takes its rollouts' statistics together (hundreds of 10 ms waits at once); the
    contact onsets, touched parts, peak forces, sums and replay samples are those of taking them after
    each rollout, to the bit. The rigid crop with the ground truth plays the plan open-loop, where
    touching the head being picked is not collateral."""
    from safpick.sim import execute

    sc, _, _ = field_stop
    if crop == "rigid":
        sc = dataclasses.replace(
            sc, crop=CropConfig(kind="rigid"), perception=PerceptionConfig(kind="ground_truth")
        )
    together = run_stop(sc, 0, "nearest-neighbour", seed=0, record=True).execution
    monkeypatch.setattr(execute, "PENDING_STEPS", 1)
    each = run_stop(sc, 0, "nearest-neighbour", seed=0, record=True).execution
    assert each.collateral_contacts == together.collateral_contacts > 0
    assert each.collateral_geoms == together.collateral_geoms
    for part, contacts in each.disturbance.contacts.items():
        assert contacts.onsets == together.disturbance.contacts[part].onsets
        assert contacts.peak_force_n == together.disturbance.contacts[part].peak_force_n
        assert contacts.impulse_n_s == pytest.approx(
            together.disturbance.contacts[part].impulse_n_s, rel=1e-12
        )
    assert each.disturbance.max_head_displacement_mm == together.disturbance.max_head_displacement_mm
    assert each.summary() == together.summary()  # path, tracking, torques, energy: every figure
    assert [(p.head, p.outcome, p.done_time_s) for p in each.picks] == [
        (p.head, p.outcome, p.done_time_s) for p in together.picks
    ]
    for column in ("time", "contact_time", "contact_geom", "contact_force", "qpos", "tcp"):
        assert np.array_equal(getattr(each.trace, column), getattr(together.trace, column)), column


def test_a_row_of_two_stops_measures_the_same_with_statistics_taken_together(monkeypatch):
    """The drive between the stops, its phase boundary and the robot carried over: every stop's
    figures to the bit, with statistics taken after each rollout or many at once (far fewer times)."""
    from safpick.sim import execute
    from safpick.sim.trial import run_trial

    sc = load("field-yuhong1")
    sc = dataclasses.replace(sc, field=dataclasses.replace(sc.field, row_length=0.8))
    counts = {"rollouts": 0, "takes": 0}
    run_rollout, take = execute.RolloutRunner.__call__, execute.Executor._take_stats

    def counted_rollout(self, *args):
        counts["rollouts"] += 1
        return run_rollout(self, *args)

    def counted_take(self):
        counts["takes"] += bool(self._pending)
        return take(self)

    monkeypatch.setattr(execute.RolloutRunner, "__call__", counted_rollout)
    monkeypatch.setattr(execute.Executor, "_take_stats", counted_take)
    together = run_trial(sc, "nearest-neighbour", seed=0)
    assert 0 < 4 * counts["takes"] < counts["rollouts"]
    monkeypatch.setattr(execute, "PENDING_STEPS", 1)
    each = run_trial(sc, "nearest-neighbour", seed=0)
    assert len(together.stops) == 2 and together.stops[1].driving_time_s > 0
    assert [repr(s.physics()) for s in each.stops] == [repr(s.physics()) for s in together.stops]


def test_a_compliant_row_of_two_stops_carries_the_robot_and_counts_each_head_once():
    """The robot's state carries over between the stops' cells (their crops differ); heads picked at
    the first stop are not sequenced at the second; a head in both windows is knocked out once."""
    from safpick.sim.trial import run_trial

    sc = load("field-yuhong1")
    sc = dataclasses.replace(sc, field=dataclasses.replace(sc.field, row_length=0.8))
    result = run_trial(sc, "nearest-neighbour", seed=0)
    assert len(result.stops) == 2 and not any(s.diverged for s in result.stops)
    assert result.stops[1].driving_time_s > 0 and result.stops[1].heads > 0
    totals = result.totals()
    assert totals.picked == sum(s.picked for s in result.stops) > 0
    assert totals.picked + totals.missed + totals.unreachable == totals.heads
    assert totals.heads_knocked_out <= sum(s.heads_knocked_out for s in result.stops)
    assert totals.heads_knocked_out <= totals.heads


@pytest.mark.parametrize(
    ("table", "key", "value"),
    [
        ("crop", "elastic_modulus", "-1.0e9"),
        ("crop", "elastic_modulus", "0.0"),
        ("crop", "damping_ratio", "0.0"),
        ("crop", "damping_ratio", "11.0"),
        ("crop", "kind", "'bouncy'"),
        ("crop", "stem_segments", "2"),
        ("picking", "capture_radius", "0.0"),
        ("picking", "capture_radius", "-0.01"),
        ("picking", "max_retries", "-1"),
        ("picking", "certain_radius", "0.05"),
        ("picking", "aim", "'somewhere'"),
    ],
)
def test_a_bad_crop_or_picking_value_is_a_one_line_error_naming_the_key(tmp_path, capsys, table, key, value):
    from safpick.sim.cli import main

    path = tmp_path / "bad.toml"
    path.write_text(f"[{table}]\n{key} = {value}\n")
    assert main(["scene", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and f"{table}.{key}" in err and str(path) in err
