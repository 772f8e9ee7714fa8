"""The attention model trained POMO-style on rl4co (issue 18, item 4): training, resume, planner."""

from __future__ import annotations

import re
import shutil

import numpy as np
import pytest
import torch

from safpick import planner
from safpick.planner import PickInstance
from safpick.planner.learned.config import read_config_file
from safpick.planner.learned.planner import start_nodes
from safpick.planner.learned.symmetry import UPRIGHT_SYMMETRIES, symmetric_copies
from safpick.planner.learned.training import validation_set
from safpick.planner.normalise import unit_cube
from safpick.planner.pomo.checkpoint import (
    LOG_COLUMNS,
    export_run,
    export_weights,
    load_checkpoint,
    load_policy,
    resume_state,
    save,
)
from safpick.planner.pomo.config import PomoTrainConfig
from safpick.planner.pomo.decode import greedy_tours
from safpick.planner.pomo.params import SHIPPED_CUBE40, SHIPPED_FIELD, UPRIGHT_COUNT
from safpick.planner.pomo.state import multistart_length, new_state, train_step
from safpick.planner.pomo.train import train
from safpick.planner.pomo.warm_start import warm_start
from safpick.planner.ptrnet.params import SHIPPED_FULL
from safpick.planner.ptrnet.train import TrainConfig
from safpick.planner.ptrnet.train import load_checkpoint as load_ptrnet_checkpoint
from safpick.planner.ptrnet.train import new_state as new_ptrnet_state
from safpick.planner.ptrnet.train import save as save_ptrnet
from safpick.planner.types import cycle_cost
from safpick.sim.cli import main

TINY = {
    "n": 10,
    "batch": 16,
    "lr": 1e-3,
    "embed_dim": 32,
    "encoder_layers": 2,
    "heads": 4,
    "feedforward": 64,
    "validation_size": 32,
}


def test_a_few_steps_lower_the_multistart_validation_length():
    state = new_state(PomoTrainConfig(seed=0, **TINY))
    validation = validation_set(32, 10)
    before = multistart_length(state.policy, validation)
    for _ in range(30):
        train_step(state)
    assert multistart_length(state.policy, validation) < before


def test_a_resumed_run_continues_bit_for_bit(tmp_path):
    config = {**TINY, "validate_every": 3, "checkpoint_every": 3}
    whole = train(PomoTrainConfig(steps=6, **config), tmp_path / "whole", progress=False)
    train(PomoTrainConfig(steps=3, **config), tmp_path / "split", progress=False)
    resumed = train(PomoTrainConfig(steps=6, **config), tmp_path / "split", resume=True, progress=False)
    assert [r.get("validation_length") for r in whole.history] == [
        r.get("validation_length") for r in resumed.history
    ]
    for a, b in zip(whole.policy.state_dict().values(), resumed.policy.state_dict().values(), strict=True):
        assert torch.equal(a, b)
    log = (tmp_path / "split" / "log.csv").read_text().splitlines()
    assert len(log) == 7 and log[0].startswith("step,reward,best_of_starts")
    assert (tmp_path / "split" / "curves.png").stat().st_size > 0


WARM = {**TINY, "validate_every": 2, "checkpoint_every": 2}


@pytest.fixture
def first_run(tmp_path):
    """Four steps of a tiny run, exported as a shipped model is: (its final state, the weights)."""
    first = train(PomoTrainConfig(steps=4, **WARM), tmp_path / "first", progress=False)
    export_weights(tmp_path / "first" / "latest.pt", tmp_path / "first" / "model.pt")
    return first, tmp_path / "first" / "model.pt"


def test_a_warm_start_takes_the_weights_and_their_step_but_not_their_batches(first_run):
    first, weights = first_run
    warm = new_state(PomoTrainConfig(steps=8, **WARM))
    warm_start(warm, weights)
    assert warm.step == 4 and {k: warm.init[k] for k in ("weights", "folder", "step")} == {
        "weights": "model.pt",
        "folder": "first",
        "step": 4,
    }
    assert len(warm.init["sha256"]) == 64 and warm.init["init"] is None
    for a, b in zip(first.policy.state_dict().values(), warm.policy.state_dict().values(), strict=True):
        assert torch.equal(a, b)
    # Both generators are reseeded from (seed, step): neither the instances nor the rollouts' sampling
    # repeat the first run's, which began from the plain seed.
    warm_batch, warm_sample = torch.rand(4, generator=warm.generator), torch.rand(4)
    fresh = new_state(PomoTrainConfig(steps=8, **WARM))
    assert not torch.equal(warm_batch, torch.rand(4, generator=fresh.generator))
    assert not torch.equal(warm_sample, torch.rand(4))


def test_a_warm_started_run_logs_its_start_resumes_and_exports_its_origin(first_run, tmp_path):
    first, weights = first_run
    out = tmp_path / "second"
    second = train(PomoTrainConfig(steps=6, **WARM), out, progress=False, init=weights)
    rows = (out / "log.csv").read_text().splitlines()[1:]
    assert [int(r.split(",")[0]) for r in rows] == list(range(1, 7)) and second.step == 6
    # the weights scored before the first new step, in the row of their step: the first run's figure
    start = dict(zip(LOG_COLUMNS, rows[3].split(","), strict=True))
    assert float(start["validation_length"]) == first.history[3]["validation_length"]
    assert load_checkpoint(out / "best.pt")["step"] in (4, 6)
    resumed = train(PomoTrainConfig(steps=8, **WARM), out, resume=True, progress=False)
    rows = (out / "log.csv").read_text().splitlines()[1:]
    assert [int(r.split(",")[0]) for r in rows] == list(range(1, 9)) and resumed.init["step"] == 4
    export_weights(out / "latest.pt", out / "model.pt")
    assert load_checkpoint(out / "model.pt")["init"]["sha256"] == second.init["sha256"]
    with pytest.raises(ValueError, match="the run resumes; a warm start begins a new --out"):
        train(PomoTrainConfig(steps=9, **WARM), out, resume=True, progress=False, init=weights)


def test_a_warm_start_on_another_task_carries_no_earlier_log(first_run, tmp_path):
    _, weights = first_run
    out = tmp_path / "other"
    train(PomoTrainConfig(steps=6, **{**WARM, "n": 8}), out, progress=False, init=weights)
    rows = [r.split(",") for r in (out / "log.csv").read_text().splitlines()[1:]]
    assert [int(r[0]) for r in rows] == [4, 5, 6]
    assert (
        rows[0][LOG_COLUMNS.index("reward")] == ""
        and float(rows[0][LOG_COLUMNS.index("validation_length")]) > 0
    )


def test_a_warm_start_carries_its_runs_log_up_to_its_step_but_nothing_of_a_damaged_one(first_run):
    from safpick.planner.pomo.warm_start import earlier_log

    first, weights = first_run
    config = PomoTrainConfig(steps=8, **WARM)
    log = weights.parent / "log.csv"
    rows = log.read_text().splitlines()
    carried = earlier_log(weights, first.config, config, 3)
    assert [int(r[0]) for r in carried] == [
        int(r.split(",")[0]) for r in rows[1:] if int(r.split(",")[0]) <= 3
    ]
    assert carried and len(carried) < len(rows) - 1  # the rows after step 3 describe other weights
    log.write_text("\n".join([*rows[:2], "x" + rows[2], *rows[3:]]) + "\n")  # one row's step damaged
    assert earlier_log(weights, first.config, config, 3) == []  # the new run's curves start afresh


def test_a_warm_start_refuses_another_architecture_or_no_steps_left(tmp_path):
    save(new_state(PomoTrainConfig(**TINY)), tmp_path / "tiny.pt")
    wider = new_state(PomoTrainConfig(**{**TINY, "embed_dim": 64}))
    with pytest.raises(ValueError, match=r"tiny\.pt: its model .* is not this run's"):
        warm_start(wider, tmp_path / "tiny.pt")
    state = new_state(PomoTrainConfig(**TINY))
    train_step(state)
    save(state, tmp_path / "one.pt")
    with pytest.raises(ValueError, match=r"one\.pt: already trained 1 steps, and --steps is the total"):
        warm_start(new_state(PomoTrainConfig(**{**TINY, "steps": 1})), tmp_path / "one.pt")


def test_train_init_is_refused_in_one_line_before_anything_is_written(tmp_path, capsys):
    out = tmp_path / "run"
    save(new_state(PomoTrainConfig(**TINY)), tmp_path / "tiny.pt")
    for weights, why in [("none.pt", "checkpoint not found"), ("tiny.pt", "is not this run's")]:
        code = main(["train", "--variant", "pomo", "--init", str(tmp_path / weights), "--out", str(out)])
        err = capsys.readouterr()
        lines = err.err.strip().splitlines()
        assert (
            code == 2
            and len(lines) == 1
            and lines[0].startswith("safpick: error: --init")
            and why in lines[0]
        )
        assert "LKH" not in err.out and not out.exists()  # refused before the validation reference
    code = main(["train", "--variant", "dema", "--init", str(tmp_path / "tiny.pt"), "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and "--init: a setting of the attention model (--variant pomo) only" in err[-1]
    with pytest.raises(SystemExit):  # argparse: not allowed with --resume
        main(["train", "--variant", "pomo", "--resume", "--init", "x.pt", "--out", str(out)])
    assert "not allowed with argument" in capsys.readouterr().err


def test_exported_weights_decode_the_same_but_do_not_resume(tmp_path):
    state = new_state(PomoTrainConfig(**TINY))
    train_step(state)
    save(state, tmp_path / "latest.pt")
    export_weights(tmp_path / "latest.pt", tmp_path / "model.pt")
    assert "optimizer" not in load_checkpoint(tmp_path / "model.pt")
    points = validation_set(8, 10)
    lengths = [multistart_length(load_policy(tmp_path / f)[1], points) for f in ("latest.pt", "model.pt")]
    assert lengths[0] == lengths[1] == multistart_length(state.policy, points)
    with pytest.raises(ValueError, match="exported weights only and cannot be resumed"):
        resume_state(tmp_path / "model.pt")


def test_a_pointer_network_checkpoint_and_this_one_refuse_each_other(tmp_path):
    save_ptrnet(new_ptrnet_state(TrainConfig(variant="gat", hidden=32, heads=4, n=10)), tmp_path / "gat.pt")
    save(new_state(PomoTrainConfig(**TINY)), tmp_path / "pomo.pt")
    with pytest.raises(
        ValueError, match=r"gat\.pt: not an attention-model \(POMO\) checkpoint .*variant 'gat'"
    ):
        planner.get("pomo-cube40", checkpoint=str(tmp_path / "gat.pt"))
    with pytest.raises(ValueError, match=r"pomo\.pt: an attention-model \(POMO\) checkpoint, not a pointer"):
        load_ptrnet_checkpoint(tmp_path / "pomo.pt")
    with pytest.raises(ValueError, match="an attention-model"):
        planner.get("ac-rl-ptrnet", checkpoint=str(tmp_path / "pomo.pt"))


@pytest.mark.parametrize(
    "planner, damage, reason",
    [
        ("pomo-cube40", lambda p: p.pop("step"), "a damaged checkpoint, it has no step"),
        ("pomo-cube40", lambda p: p.update(step="ten"), "its step 'ten' is not a count"),
        ("pomo-cube40", lambda p: p.update(step=-1), "its step -1 is not a count"),
        ("pomo-cube40", lambda p: p.update(step=True), "its step True is not a count"),
        ("pomo-cube40", lambda p: p.update(step=torch.arange(100)), "its step tensor([ 0,  ..., 97"),
        ("pomo-cube40", lambda p: p.pop("policy"), "a damaged checkpoint, it has no policy"),
        ("pomo-cube40", lambda p: p.update(train_config=[1, 2]), "its train_config is not a table"),
        ("ac-rl-ptrnet", lambda p: p.pop("step"), "a damaged checkpoint, it has no step"),
        ("ac-rl-ptrnet", lambda p: p.update(step=1.5), "its step 1.5 is not a count"),
        ("ac-rl-ptrnet", lambda p: p.pop("masks"), "a damaged checkpoint, it has no masks"),
        ("ac-rl-ptrnet", lambda p: p.update(actor="weights"), "match the model"),
    ],
)
def test_a_damaged_checkpoint_is_one_line_from_the_plan_command(planner, damage, reason, tmp_path, capsys):
    shipped = {"pomo-cube40": SHIPPED_CUBE40, "ac-rl-ptrnet": SHIPPED_FULL}[planner]
    payload = torch.load(shipped, weights_only=True)
    damage(payload)
    torch.save(payload, tmp_path / "damaged.pt")
    args = ["plan", "--stop", "1", "--planner", planner, "--param", f"checkpoint={tmp_path / 'damaged.pt'}"]
    code = main(args)
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "damaged.pt: " in err[0] and reason in err[0]


def test_the_train_command_refuses_to_resume_another_models_run(tmp_path, capsys):
    save_ptrnet(
        new_ptrnet_state(TrainConfig(variant="full", hidden=32, heads=4, n=10)), tmp_path / "latest.pt"
    )
    code = main(["train", "--variant", "pomo", "--resume", "--out", str(tmp_path), "--steps", "5"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "not an attention-model (POMO) checkpoint" in err[0]


def _tiny_model(tmp_path) -> str:
    state = new_state(PomoTrainConfig(**TINY))
    for _ in range(3):
        train_step(state)
    save(state, tmp_path / "model.pt")
    return str(tmp_path / "model.pt")


def test_multistart_returns_the_best_of_its_starts_batched_as_decoded_alone(tmp_path):
    # Against greedy_tours one start and copy at a time; test_pomo_decode checks it against rl4co.
    path = _tiny_model(tmp_path)
    instance = PickInstance(np.random.default_rng(3).random((11, 3)), home=np.zeros(3))
    solver = planner.get("pomo-cube40", checkpoint=path, starts=5, symmetries=3)
    result = solver.solve(instance, seed=0)
    coords = torch.from_numpy(unit_cube(np.vstack([instance.home, instance.points]))).float()
    matrix = instance.cycle_matrix
    alone = []
    for copy in symmetric_copies(coords, 3):
        for start in start_nodes(12, 5):
            tour = greedy_tours(solver.policy, copy[None], start[None])[0]
            assert int(tour[0]) == int(start)
            cycle = solver._to_cycles(tour.numpy()[None], instance, matrix, instance.point_offset)[0]
            alone.append(cycle_cost(matrix, cycle))
    assert result.evaluations == 15 and result.cost == pytest.approx(min(alone), rel=1e-12)


@pytest.mark.parametrize("decode", ["greedy", "sample", "multistart"])
def test_every_decoding_gives_a_tour_for_every_size_and_the_same_one_per_seed(tmp_path, decode):
    path = _tiny_model(tmp_path)
    for n in (1, 2, 3, 7, 25):
        instance = PickInstance(np.random.default_rng(n).random((n, 3)), home=np.zeros(3))
        settings = {"greedy": {}, "sample": {"samples": 20}, "multistart": {"symmetries": 2}}[decode]
        solver = planner.get("pomo-cube40", checkpoint=path, decode=decode, **settings)
        first, again = solver.solve(instance, seed=4), solver.solve(instance, seed=4)
        assert sorted(first.tour.tolist()) == list(range(n))
        assert first.tour.tolist() == again.tour.tolist()


def _first_nodes_of_rollouts(policy, call) -> list[torch.Tensor]:
    """The first node of every rollout the policy decodes while ``call()`` runs."""
    seen = []
    hook = policy.register_forward_hook(
        lambda module, args, kwargs_out: seen.append(kwargs_out["actions"][:, 0])
    )
    try:
        call()
    finally:
        hook.remove()
    return seen


def test_training_and_validation_start_every_instance_from_every_node():
    # rl4co's own start nodes wrap at its generator's 20 locations; past 20 nodes every node must
    # still be a first node once, in rl4co's start-major layout (rollout s * B + b from node s).
    config = PomoTrainConfig(**{**TINY, "n": 25, "batch": 3})
    state = new_state(config)
    for call in (lambda: train_step(state), lambda: multistart_length(state.policy, validation_set(3, 25))):
        (first,) = _first_nodes_of_rollouts(state.policy, call)
        assert torch.equal(first.view(25, 3), torch.arange(25)[:, None].expand(25, 3))


def test_resume_refuses_another_device_and_field_refusals_are_one_line(tmp_path, capsys):
    save(new_state(PomoTrainConfig(**TINY)), tmp_path / "latest.pt")
    payload = torch.load(tmp_path / "latest.pt", weights_only=True)
    payload["device"] = "cuda"
    torch.save(payload, tmp_path / "gpu.pt")
    with pytest.raises(ValueError, match=r"gpu\.pt: trained on cuda, .* resume it with --device cuda"):
        resume_state(tmp_path / "gpu.pt")
    with pytest.raises(ValueError, match=r"pomo-field: symmetries must lie in 1\.\.8"):
        planner.get("pomo-field", symmetries=9)  # refused by the parameters, before any model loads
    cube_model = _tiny_model(tmp_path)  # another checkpoint is judged by its own training distribution
    assert planner.get("pomo-field", checkpoint=cube_model, symmetries=48).symmetry_group is None
    assert UPRIGHT_COUNT == len(UPRIGHT_SYMMETRIES)
    code = main(
        ["train", "--variant", "pomo", "--distribution", "field", "--n", "30", "--out", str(tmp_path / "f")]
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "--n 30: n = 30 is not read with distribution = 'field'" in err[0]
    assert not (tmp_path / "f").exists()  # refused before the output folder is made
    code = main(
        ["train", "--variant", "pomo", "--distribution", "field", "--n", "40", "--out", str(tmp_path / "f")]
    )
    err = capsys.readouterr().err.strip().splitlines()  # the default's own value, given, is refused too
    assert code == 2 and len(err) == 1 and "--n 40: n = 40 is not read" in err[0]
    assert not (tmp_path / "f").exists()


@pytest.mark.parametrize(
    ("settings", "message"),
    [
        ('distribution = "field"\nn = 30\n', "n = 30 is not read with distribution = 'field'"),
        ('distribution = "field"\nn = 40\n', "n = 40 is not read with distribution = 'field'"),
        ("pool_fields = 50\n", "pool_fields = 50 is read only with distribution = 'field'"),
    ],
)
def test_a_config_file_setting_its_distribution_does_not_read_is_one_line(
    settings, message, tmp_path, capsys
):
    config = tmp_path / "run.toml"
    config.write_text('variant = "pomo"\n' + settings)
    code = main(["train", "--config", str(config), "--out", str(tmp_path / "run")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and f"{config}: {message}" in err[0], err
    assert not (tmp_path / "run").exists()


def test_a_checkpoint_saved_with_a_setting_its_distribution_does_not_read_still_loads(tmp_path):
    # Runs trained before the input check could carry such a setting: refused on input, not on load.
    payload = torch.load(SHIPPED_FIELD, weights_only=True)
    payload["train_config"]["n"] = 30
    torch.save(payload, tmp_path / "older.pt")
    config, _, step = load_policy(tmp_path / "older.pt")
    assert (config.distribution, config.n, step) == ("field", 30, payload["step"])


def test_greedy_starts_at_the_home_and_sampling_from_every_node_in_turn(tmp_path):
    # POMO never trains the policy's first-step placeholder, so no decoding may use it.
    path = _tiny_model(tmp_path)
    solver = planner.get("pomo-cube40", checkpoint=path, decode="sample", samples=30)
    points = torch.rand(12, 3, generator=torch.Generator().manual_seed(5))
    (sampled,) = solver._candidate_batches(points, np.random.default_rng(0))
    assert sampled[:, 0].tolist() == [i % 12 for i in range(30)]
    greedy = planner.get("pomo-cube40", checkpoint=path, decode="greedy")
    one_start = planner.get("pomo-cube40", checkpoint=path, decode="multistart", starts=1, symmetries=1)
    ((tour,),) = greedy._candidate_batches(points, np.random.default_rng(0))
    ((alone,),) = one_start._candidate_batches(points, np.random.default_rng(0))
    assert int(tour[0]) == 0 and torch.equal(tour, alone)  # the same decode, from node 0


def test_sampling_draws_other_tours_for_another_seed(tmp_path):
    solver = planner.get("pomo-cube40", checkpoint=_tiny_model(tmp_path), decode="sample", samples=16)
    points = torch.rand(12, 3, generator=torch.Generator().manual_seed(5))
    (first,), (again,) = (solver._candidate_batches(points, np.random.default_rng(s)) for s in (1, 1))
    (other,) = solver._candidate_batches(points, np.random.default_rng(2))
    assert torch.equal(first, again) and not torch.equal(first, other)


def test_a_config_file_naming_variant_pomo_trains_the_attention_model(tmp_path, capsys):
    settings = "\n".join(f"{k} = {v}" for k, v in {**TINY, "steps": 2, "validate_every": 2}.items())
    config = tmp_path / "pomo.toml"
    config.write_text(f'variant = "pomo"\n{settings}\n')
    assert main(["train", "--config", str(config), "--threads", "1", "--out", str(tmp_path / "run")]) == 0
    assert load_checkpoint(tmp_path / "run" / "latest.pt")["step"] == 2
    capsys.readouterr()
    for argv, fragment in (
        (
            ["--variant", "gat", "--config", str(config)],
            "--variant gat: .*pomo.toml configures variant = 'pomo'",
        ),
        (
            ["--config", str(_write(tmp_path / "bad.toml", 'variant = "tiny"\n'))],
            "variant = 'tiny' is not one of",
        ),
    ):
        assert main(["train", *argv, "--out", str(tmp_path / "no")]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and re.search(fragment, err[0]), err
    with pytest.raises(ValueError, match=r"variant = 'full', but this configuration is for 'pomo'"):
        read_config_file(_write(tmp_path / "full.toml", 'variant = "full"\n'), PomoTrainConfig)
    assert not (tmp_path / "no").exists()


def _write(path, text: str):
    path.write_text(text)
    return path


def test_a_run_ships_as_weights_with_its_log_up_to_their_step(first_run, tmp_path):
    run = tmp_path / "first"
    shutil.copy(run / "latest.pt", run / "step4.pt")
    train(PomoTrainConfig(steps=8, **WARM), run, resume=True, progress=False)  # the log runs past it
    step = export_run(run / "step4.pt", tmp_path / "shipped")
    shipped = load_checkpoint(tmp_path / "shipped" / "model.pt")
    assert step == 4 == shipped["step"] and "optimizer" not in shipped
    rows = (tmp_path / "shipped" / "log.csv").read_text().splitlines()
    assert rows[0].split(",") == LOG_COLUMNS and [int(r.split(",")[0]) for r in rows[1:]] == [1, 2, 3, 4]
    assert len((run / "log.csv").read_text().splitlines()) == 9
    assert (tmp_path / "shipped" / "curves.png").stat().st_size > 0


def test_sampling_and_multistart_across_passes_start_where_one_pass_would(tmp_path, monkeypatch):
    from safpick.planner.learned import planner as learned

    path = _tiny_model(tmp_path)
    points = torch.rand(12, 3, generator=torch.Generator().manual_seed(5))
    sampler = planner.get("pomo-cube40", checkpoint=path, decode="sample", samples=30)
    several = planner.get("pomo-cube40", checkpoint=path, decode="multistart", symmetries=5)
    (one_pass,) = several._candidate_batches(points, np.random.default_rng(0))
    monkeypatch.setattr(learned, "SAMPLE_BATCH", 8)
    passes = list(sampler._candidate_batches(points, np.random.default_rng(0)))
    assert [len(b) for b in passes] == [8, 8, 8, 6]
    assert torch.cat(passes)[:, 0].tolist() == [i % 12 for i in range(30)]
    copies = list(several._candidate_batches(points, np.random.default_rng(0)))  # one copy of 12 a pass
    assert [len(b) for b in copies] == [12] * 5  # the same tours, laid out per pass (start-major)
    assert sorted(map(tuple, torch.cat(copies).tolist())) == sorted(map(tuple, one_pass.tolist()))


def test_export_run_refuses_a_run_without_its_log_or_its_own_folder_and_writes_nothing(first_run, tmp_path):
    run = tmp_path / "first"
    with pytest.raises(ValueError, match="the run's own folder; its log goes on"):
        export_run(run / "best.pt", run)
    alone = tmp_path / "alone"
    alone.mkdir()
    shutil.copy(run / "best.pt", alone / "best.pt")
    with pytest.raises(ValueError, match=r"alone/log\.csv: cannot ship the run's log"):
        export_run(alone / "best.pt", tmp_path / "shipped")
    (alone / "log.csv").write_text("step,reward\n1,x\n")
    with pytest.raises(ValueError, match="cannot ship the run's log"):
        export_run(alone / "best.pt", tmp_path / "shipped")
    assert not (tmp_path / "shipped").exists()


@pytest.mark.parametrize("shipped", ["cube40", "field", "field-time"])
def test_each_shipped_models_log_ends_at_its_weights_step(shipped):
    folder = SHIPPED_CUBE40.parent.parent / shipped
    rows = (folder / "log.csv").read_text().splitlines()
    assert rows[0].split(",") == LOG_COLUMNS
    assert int(rows[-1].split(",")[0]) == load_checkpoint(folder / "model.pt")["step"]
