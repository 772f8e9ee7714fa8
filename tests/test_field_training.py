"""Training on the bench's own field stops and on time (issue 18, item 3)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from safpick.planner.learned.symmetry import CUBE_SYMMETRIES, UPRIGHT_SYMMETRIES
from safpick.planner.normalise import unit_cube, unit_cube_batch
from safpick.planner.pomo.config import PomoTrainConfig
from safpick.planner.pomo.state import ValidationStops, new_state, train_step
from safpick.planner.pomo.stops import (
    TrainingStops,
    matrix_tour_cost,
    rollout_costs,
    upright_turn,
)
from safpick.planner.types import cycle_cost
from safpick.sim import scenario as scenario_files
from safpick.sim.cell import make_field, make_stops
from safpick.sim.cli import main
from safpick.sim.instance import stop_problem
from safpick.sim.motion import planning_time_matrix
from safpick.sim.stop_pool import (
    HELD_OUT_SEED_BASE,
    POOL_SCENARIOS,
    TRAINING_SEED_BASE,
    StopPool,
    build_pool,
    reference_cost,
)


@pytest.fixture(scope="module")
def pool():
    return build_pool([scenario_files.load(n) for n in POOL_SCENARIOS], 3, TRAINING_SEED_BASE)


def _cartesian(name: str):
    s = scenario_files.load(name)
    return dataclasses.replace(s, motion=dataclasses.replace(s.motion, timing="cartesian"))


def test_a_pool_holds_each_stop_as_the_planner_sees_it(pool, tmp_path):
    first = _cartesian(POOL_SCENARIOS[0]).with_seed(TRAINING_SEED_BASE)
    field_ = make_field(first)
    stops = [s for s in make_stops(first, field_) if len(s.reachable) >= 2]
    assert pool.stops == sum(len(c) for c in pool.coords.values()) and pool.stops > len(stops)
    for stop in stops:
        instance = stop_problem(first, field_, stop, objective="time").instance
        n = len(instance.points) + 1
        row = np.flatnonzero((pool.source[n] == [0, TRAINING_SEED_BASE, stop.index]).all(axis=1))
        assert len(row) == 1
        assert np.allclose(pool.coords[n][row[0]], np.vstack([instance.home, instance.points]), atol=1e-6)
        assert np.allclose(pool.time[n][row[0]], instance.cost_matrix, atol=1e-5)
    pool.save(tmp_path / "pool.npz")
    again = StopPool.load(tmp_path / "pool.npz")
    assert again.stops == pool.stops and again.fields == 3 and again.seed_base == TRAINING_SEED_BASE
    assert all(np.array_equal(again.time[n], pool.time[n]) for n in pool.time)
    (tmp_path / "bad.npz").write_bytes(b"not a pool")
    with pytest.raises(ValueError, match=r"bad\.npz: not a stop pool"):
        StopPool.load(tmp_path / "bad.npz")


def test_the_upright_symmetries_keep_a_stops_time_matrix(pool):
    assert len(UPRIGHT_SYMMETRIES) == 8 and UPRIGHT_SYMMETRIES[0] == 0
    assert all(CUBE_SYMMETRIES[i][0][2] == 2 and not CUBE_SYMMETRIES[i][1][2] for i in UPRIGHT_SYMMETRIES)
    motion = _cartesian(POOL_SCENARIOS[0]).motion
    n = max(pool.coords, key=lambda k: len(pool.coords[k]))
    metres = pool.coords[n][0].astype(np.float64)
    low, side = metres.min(axis=0), (metres.max(axis=0) - metres.min(axis=0)).max()
    unit = torch.from_numpy(unit_cube(metres)).float()
    for k in range(8):
        turned = upright_turn(unit[None], torch.tensor([k]))[0].double().numpy() * side + low
        again = planning_time_matrix(turned[1:], turned[0], motion)
        assert np.allclose(again, pool.time[n][0], atol=1e-5), k


def test_batches_share_a_size_and_price_tours_by_their_own_matrix(pool):
    stops = TrainingStops.of(pool.coords, pool.time)
    assert stops.count == pool.stops
    points, matrices = stops.draw(16, torch.Generator().manual_seed(0))
    again, _ = stops.draw(16, torch.Generator().manual_seed(0))
    assert (
        torch.equal(points, again) and points.shape[0] == 16 and matrices.shape[1:] == (points.shape[1],) * 2
    )
    assert points.min() >= 0 and points.max() <= 1
    tours = torch.stack(
        [torch.randperm(points.shape[1], generator=torch.Generator().manual_seed(k)) for k in range(16)]
    )
    costs = matrix_tour_cost(matrices, tours)
    for m, t, c in zip(matrices, tours, costs, strict=True):
        assert float(c) == pytest.approx(cycle_cost(m.double().numpy(), t.numpy()), rel=1e-5)


def test_each_rollout_is_priced_by_its_own_instances_matrix():
    # Multi-start rollouts come start-major: rollout s * B + b is instance b's, whatever s.
    generator = torch.Generator().manual_seed(1)
    matrices = torch.rand(3, 6, 6, generator=generator)  # three distinct instances
    actions = torch.stack([torch.randperm(6, generator=generator) for _ in range(4 * 3)])
    costs = rollout_costs(matrices, actions)
    for r in range(12):
        expected = cycle_cost(matrices[r % 3].double().numpy(), actions[r].numpy())
        assert float(costs[r]) == pytest.approx(expected, rel=1e-6)


def test_the_reference_is_lkhs_mean_cost_over_the_stops_in_their_unit_cube(pool):
    # LKH is optimal on stops this small (proven by the exact solver on the first few).
    from safpick import planner

    n = min(pool.coords)
    nodes = unit_cube_batch(pool.coords[n].astype(np.float64))[0]
    single = StopPool(
        coords={n: pool.coords[n][:1]}, time={n: pool.time[n][:1]}, source={n: pool.source[n][:1]}
    )
    exact = planner.get("exact")
    length = exact.solve(planner.PickInstance(nodes[1:], home=nodes[0])).cost
    time = exact.solve(
        planner.PickInstance(
            nodes[1:], home=nodes[0], objective="matrix", cost_matrix=pool.time[n][0].astype(float)
        )
    ).cost
    assert reference_cost(single, "length") == pytest.approx(length, rel=1e-9)
    assert reference_cost(single, "time") == pytest.approx(time, rel=1e-9)


def test_a_damaged_or_stale_pool_cache_is_rebuilt(tmp_path):
    from safpick.sim import stop_pool

    cache = tmp_path / "pool.npz"
    cache.write_bytes(b"half a file")
    pool = stop_pool.training_pool(1, cache)
    assert pool.key == stop_pool.pool_key(1, TRAINING_SEED_BASE) and StopPool.load(cache).key == pool.key
    assert stop_pool.training_pool(2, cache).fields == 2  # another pool's cache is not reused


def test_unit_cube_batch_maps_each_stop_as_the_planner_does(pool):
    n = next(iter(pool.coords))
    coords = pool.coords[n].astype(np.float64)
    assert np.allclose(unit_cube_batch(coords), np.stack([unit_cube(c) for c in coords]))


@pytest.mark.parametrize("objective", ["length", "time"])
def test_a_few_steps_on_field_stops_lower_the_held_out_cost(pool, objective):
    tiny = {"embed_dim": 32, "encoder_layers": 2, "heads": 4, "feedforward": 64, "batch": 8, "lr": 1e-3}
    config = PomoTrainConfig(distribution="field", objective=objective, seed=0, **tiny)
    state = new_state(config, stops=TrainingStops.of(pool.coords, pool.time))
    unseen = build_pool([scenario_files.load(n) for n in POOL_SCENARIOS], 1, HELD_OUT_SEED_BASE)
    seen = TrainingStops.of(unseen.coords, unseen.time)
    held_out = ValidationStops(seen.points, seen.time if objective == "time" else None)
    before = held_out.mean_cost(state.policy)
    for _ in range(15):
        train_step(state)
    assert held_out.mean_cost(state.policy) < before


def test_field_settings_are_refused_where_they_do_not_apply(tmp_path, capsys):
    with pytest.raises(ValueError, match="objective 'time' needs distribution = 'field'"):
        PomoTrainConfig(objective="time")
    with pytest.raises(ValueError, match="distribution 'field' without field stops"):
        new_state(PomoTrainConfig(distribution="field"))
    code = main(["train", "--variant", "full", "--distribution", "field", "--out", str(tmp_path / "x")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "--distribution: a setting of the attention model" in err[0]


def test_a_shipped_field_model_plans_a_real_stop_under_the_upright_symmetries_only():
    from safpick import planner
    from safpick.planner.learned.symmetry import symmetric_copies
    from safpick.planner.pomo.infer import cached_policy
    from safpick.planner.pomo.params import SHIPPED_FIELD

    _, group = cached_policy(str(SHIPPED_FIELD))
    assert group == UPRIGHT_SYMMETRIES
    points = torch.rand(9, 3, generator=torch.Generator().manual_seed(0))
    copies = symmetric_copies(points, len(group), group)
    assert len(copies) == 8 and torch.equal(copies[:, :, 2], points[None, :, 2].expand(8, -1))
    seeded = scenario_files.load(POOL_SCENARIOS[0]).with_seed(3_000_000)
    field_ = make_field(seeded)
    stop = max(make_stops(seeded, field_), key=lambda s: len(s.reachable))
    instance = stop_problem(seeded, field_, stop, "euclidean").instance
    result = planner.get("pomo-field").solve(instance, seed=0)
    optimum = planner.get("exact").solve(instance, seed=0)
    assert sorted(result.tour.order.tolist()) == list(range(len(instance.points)))
    assert optimum.cost <= result.cost <= 1.15 * optimum.cost  # shipped: 1.009; a z-flip is far worse


def test_a_field_run_is_not_resumed_on_other_stops(pool, tmp_path, capsys):
    from safpick.planner.pomo.checkpoint import load_checkpoint, resume_state, save
    from safpick.sim.stop_pool import pool_key

    tiny = {"embed_dim": 32, "encoder_layers": 2, "heads": 4, "feedforward": 64, "batch": 8}
    config = PomoTrainConfig(distribution="field", **tiny)
    save(
        new_state(config, stops=TrainingStops.of(pool.coords, pool.time, "pool-then")), tmp_path / "latest.pt"
    )
    assert load_checkpoint(tmp_path / "latest.pt")["pool"] == "pool-then"
    with pytest.raises(
        ValueError, match="trained on the stop pool pool-then, but the scenario files now draw"
    ):
        resume_state(tmp_path / "latest.pt", stops=TrainingStops.of(pool.coords, pool.time, "pool-now"))
    resumed = resume_state(
        tmp_path / "latest.pt", stops=TrainingStops.of(pool.coords, pool.time, "pool-then")
    )
    assert resumed.stops.key == "pool-then"
    code = main(["train", "--variant", "pomo", "--resume", "--out", str(tmp_path)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "trained on the stop pool pool-then" in err[0]
    assert pool_key(config.pool_fields, TRAINING_SEED_BASE) in err[0] and not (tmp_path / "pool.npz").exists()


def test_a_run_from_before_pools_were_recorded_is_held_to_its_cached_pool(pool, tmp_path, capsys):
    from safpick.planner.pomo.checkpoint import save

    tiny = {"embed_dim": 32, "encoder_layers": 2, "heads": 4, "feedforward": 64, "batch": 8}
    save(
        new_state(
            PomoTrainConfig(distribution="field", **tiny), stops=TrainingStops.of(pool.coords, pool.time)
        ),
        tmp_path / "latest.pt",
    )
    cached = StopPool(key="drawn-before")  # what the run's cache says it trained on
    cached.save(tmp_path / "pool.npz")
    code = main(["train", "--variant", "pomo", "--resume", "--out", str(tmp_path)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "trained on the stop pool drawn-before" in err[0]
    assert StopPool.load(tmp_path / "pool.npz").key == "drawn-before"  # not drawn over


def test_the_train_command_trains_a_field_model_on_time_and_records_its_pool(tmp_path, capsys):
    # The path that trained the shipped pomo-field-time, end to end through the command line.
    from safpick.planner.pomo.checkpoint import load_checkpoint
    from safpick.sim.stop_pool import pool_key

    settings = {
        "variant": '"pomo"',
        "distribution": '"field"',
        "objective": '"time"',
        "pool_fields": 1,
        "validation_size": 2,
        "steps": 2,
        "validate_every": 1,
        "embed_dim": 32,
        "encoder_layers": 2,
        "heads": 4,
        "feedforward": 64,
        "batch": 4,
    }
    config = tmp_path / "field-time.toml"
    config.write_text("\n".join(f"{k} = {v}" for k, v in settings.items()) + "\n")
    out = tmp_path / "run"
    assert main(["train", "--config", str(config), "--threads", "1", "--out", str(out)]) == 0
    capsys.readouterr()
    payload = load_checkpoint(out / "latest.pt")
    assert payload["step"] == 2 and payload["train_config"]["objective"] == "time"
    assert payload["pool"] == pool_key(1, TRAINING_SEED_BASE) == StopPool.load(out / "pool.npz").key
    rows = (out / "log.csv").read_text().splitlines()
    gaps = [float(row.split(",")[4]) for row in rows[1:]]
    assert len(gaps) == 2 and all(np.isfinite(gaps))  # each step validated on the held-out stops
