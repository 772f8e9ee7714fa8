"""The pointer network: training lowers tour length, valid decoding, pruning, DEMA, checkpoints."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from safpick.planner import PickInstance
from safpick.planner.learned import config as train_config
from safpick.planner.learned.training import validation_set
from safpick.planner.ptrnet.infer import PtrNetPlanner
from safpick.planner.ptrnet.model import ActorConfig, PointerActor, ema_weights, tour_lengths
from safpick.planner.ptrnet.train import (
    TrainConfig,
    export_weights,
    greedy_length,
    load_checkpoint,
    load_model,
    new_state,
    resume_state,
    save,
    train_step,
)

TINY = {"hidden": 32, "heads": 4, "batch": 64, "n": 10, "validation_size": 64}


def resolve_config(config_file, overrides, out, **kwargs):
    """The pointer networks' configuration, as the train command resolves it."""
    return train_config.resolve_config(config_file, overrides, out, TrainConfig, load_checkpoint, **kwargs)


@pytest.mark.parametrize("variant", ["baseline", "full"])
def test_short_training_lowers_the_validation_length(variant):
    torch.manual_seed(0)
    state = new_state(TrainConfig(variant=variant, seed=3, **TINY))
    validation = validation_set(64, 10)
    before = greedy_length(state.actor, validation)
    for _ in range(40):
        train_step(state)
    after = greedy_length(state.actor, validation)
    assert after < before


def test_a_run_from_before_a_setting_existed_resumes_with_its_default(tmp_path):
    save(new_state(TrainConfig(variant="baseline", steps=5, **TINY)), tmp_path / "latest.pt")
    payload = torch.load(tmp_path / "latest.pt", weights_only=True)
    del payload["train_config"]["baseline"], payload["train_config"]["shared_rollouts"]
    torch.save(payload, tmp_path / "latest.pt")
    critic = tmp_path / "critic.toml"
    critic.write_text('baseline = "critic"\n')
    assert resolve_config(critic, {"steps": 9}, tmp_path, resume=True).baseline == "critic"
    shared = tmp_path / "shared.toml"
    shared.write_text('baseline = "shared"\n')
    with pytest.raises(ValueError, match="was trained with baseline = 'critic'"):
        resolve_config(shared, {}, tmp_path, resume=True)
    with pytest.raises(ValueError, match=r"shared_rollouts must lie in \[2, 65536\], got 0"):
        TrainConfig(baseline="shared", shared_rollouts=0)


def test_the_shared_baseline_trains_without_its_critic():
    # Kool et al. 2019's leave-one-out baseline over 8 tours per instance, as a documented option.
    state = new_state(TrainConfig(variant="full", seed=3, baseline="shared", shared_rollouts=8, **TINY))
    critic_before = [p.clone() for p in state.critic.parameters()]
    validation = validation_set(64, 10)
    before = greedy_length(state.actor, validation)
    for _ in range(40):
        metrics = train_step(state)
    assert greedy_length(state.actor, validation) < before and np.isnan(metrics["critic_loss"])
    assert all(torch.equal(a, b) for a, b in zip(critic_before, state.critic.parameters(), strict=True))
    with pytest.raises(ValueError, match=r"batch \(60\) must be a multiple of shared_rollouts \(8\)"):
        TrainConfig(baseline="shared", batch=60)
    with pytest.raises(ValueError, match="baseline must be 'critic' or 'shared'"):
        TrainConfig(baseline="rollout")


@pytest.mark.parametrize("attention", ["bahdanau", "dema", "gat", "emsa", "sea"])
def test_decoding_gives_permutations_for_every_size(attention):
    torch.manual_seed(1)
    actor = PointerActor(ActorConfig(hidden=16, heads=2, attention=attention)).eval()
    generator = torch.Generator().manual_seed(0)
    for n in range(1, 61):
        points = torch.rand(3, n, 3, generator=generator)
        for decode in ("greedy", "sample"):
            with torch.no_grad():
                tours, logp = actor(points, decode=decode, generator=generator)
            assert torch.all(torch.sort(tours, dim=1).values == torch.arange(n))
            assert torch.all(torch.isfinite(logp))


def test_pruned_weights_stay_zero_and_sparsity_matches_the_masks():
    state = new_state(TrainConfig(variant="dema-prune", **TINY))
    pruner = state.pruner
    params = dict(state.actor.named_parameters())
    for _ in range(3):
        train_step(state)
    for name, mask in pruner.masks.items():
        assert torch.all(params[name][~mask] == 0), name
    hidden = TINY["hidden"]
    enc = pruner.masks["encoder.weight_hh_l0"]
    # Only the input and output gate rows are pruned, at the encoder's 35%.
    assert torch.all(enc[hidden : 3 * hidden])
    assert (~enc[:hidden]).float().mean().item() == pytest.approx(0.35, abs=0.02)
    dec = pruner.masks["decoder.weight_ih"]
    assert (~dec[:hidden]).float().mean().item() == pytest.approx(0.25, abs=0.02)
    assert (~dec[3 * hidden :]).float().mean().item() == pytest.approx(0.25, abs=0.02)
    from safpick.planner.ptrnet.prune import parameter_report

    # The report counts what is really zero in the trained weights, not the masks it was built from.
    zeros = sum(int((params[name] == 0).sum()) for name in pruner.masks)
    report = parameter_report(state.actor, state.critic, pruner)
    removed = report["params_initial"] - report["params_pruned"]
    assert removed == zeros
    total = sum(p.numel() for p in state.actor.parameters()) + sum(
        p.numel() for p in state.critic.parameters()
    )
    assert report["sparsity_pct"] == pytest.approx(100 * zeros / total)


def test_dema_reduces_to_the_plain_attention():
    torch.manual_seed(2)
    plain = PointerActor(ActorConfig(hidden=16, attention="bahdanau"))
    dema = PointerActor(
        ActorConfig(hidden=16, attention="dema", heads=1, distance_encoding=False, fixed_beta=1.0)
    )
    with torch.no_grad():
        dema.w_ref.weight.copy_(plain.w_ref.weight)
        dema.w_query.weight.copy_(plain.w_query.weight)
        dema.v.copy_(plain.v)
    ref = torch.randn(4, 9, 16)
    query = torch.randn(4, 16)
    visited = torch.zeros(4, 9, dtype=torch.bool)
    visited[:, :3] = True
    s_plain = plain.scores(ref, query, None).masked_fill(visited[:, None], float("-inf"))
    s_dema = dema.scores(ref, query, torch.rand(4, 9)).masked_fill(visited[:, None], float("-inf"))
    weights = ema_weights(torch.softmax(s_dema, -1), torch.rand(4, 1, 9), visited, torch.ones(4))
    expected = torch.log_softmax(s_plain[:, 0], dim=-1)
    got = torch.log(weights.mean(1)).masked_fill(visited, float("-inf"))
    assert torch.allclose(got[~visited], expected[~visited], atol=1e-6)


def test_fixed_beta_switches_the_moving_average_off():
    config = ActorConfig(hidden=16, attention="dema", heads=2, distance_encoding=False, fixed_beta=1.0)
    actor = PointerActor(config)
    visited = torch.zeros(3, 9, dtype=torch.bool)
    visited[:, 0] = True
    beta = actor._beta(torch.rand(3, 9), visited, torch.zeros(3, dtype=torch.long))
    assert torch.equal(beta, torch.ones(3))
    attn, previous = torch.rand(3, 2, 9), torch.rand(3, 2, 9)
    assert torch.equal(ema_weights(attn, previous, visited, beta), attn)
    # The learned beta does smooth: with history the weights move toward the previous ones.
    learned = PointerActor(ActorConfig(hidden=16, attention="dema", heads=2))
    near = torch.full((3, 9), 0.05)  # every unvisited node close by: high density, beta < 1
    beta = learned._beta(near, visited, torch.zeros(3, dtype=torch.long))
    assert torch.all(beta < 1)
    assert not torch.allclose(ema_weights(attn, previous, visited, beta), attn)


def test_checkpoints_reload_identically_and_bad_ones_are_refused(tmp_path):
    state = new_state(TrainConfig(variant="full", **TINY))
    train_step(state)
    path = tmp_path / "model.pt"
    save(state, path)
    again = resume_state(path)
    points = torch.rand(5, 12, 3)
    state.actor.eval(), again.actor.eval()
    with torch.no_grad():
        assert torch.equal(state.actor(points, decode="greedy")[0], again.actor(points, decode="greedy")[0])
    # A planner built on it sequences a scenario-sized instance in metres.
    planner = PtrNetPlanner(checkpoint=str(path), decode="sample", samples=8, polish=True)
    instance = PickInstance(np.random.default_rng(0).random((15, 3)) * 0.3, home=[0.15, 0.15, 0.5])
    result = planner.solve(instance, seed=0)
    assert sorted(result.tour.tolist()) == list(range(15))
    # Corrupt and mismatched files get one clear line.
    corrupt = tmp_path / "corrupt.pt"
    corrupt.write_bytes(b"not a checkpoint")
    with pytest.raises(ValueError, match="not a readable checkpoint"):
        load_checkpoint(corrupt)
    payload = torch.load(path, weights_only=True)
    payload["actor_config"] = {**payload["actor_config"], "hidden": 64, "heads": 4}
    mismatched = tmp_path / "mismatched.pt"
    torch.save(payload, mismatched)
    with pytest.raises(ValueError, match="does not match"):
        PtrNetPlanner(checkpoint=str(mismatched))


def test_tour_lengths_are_closed_tours():
    points = torch.tensor([[[0.0, 0, 0], [1, 0, 0], [1, 1, 0]]])
    tours = torch.tensor([[0, 1, 2]])
    assert tour_lengths(points, tours).item() == pytest.approx(2 + 2**0.5)
    assert tour_lengths(points, tours, squared=True).item() == pytest.approx(4.0)
    assert dataclasses.asdict(ActorConfig())["hidden"] == 128


def test_train_command_writes_checkpoints_log_and_plot(tmp_path, capsys):
    from safpick.sim.cli import main

    out = tmp_path / "run"
    args = ["train", "--variant", "dema", "--steps", "2", "--batch", "8", "--n", "6", "--out", str(out)]
    assert main(args) == 0
    for name in ("latest.pt", "best.pt", "log.csv", "curves.png"):
        assert (out / name).exists(), name
    # A run stopped after logging a step it never checkpointed: resuming drops that row.
    with open(out / "log.csv", "a") as handle:
        handle.write("3,-1.0,0.1,,,0.01\n")
    assert main([*args[:-4], "--steps", "4", "--out", str(out), "--resume"]) == 0
    assert load_checkpoint(out / "latest.pt")["step"] == 4
    steps = [line.split(",")[0] for line in (out / "log.csv").read_text().splitlines()[1:]]
    assert steps == ["1", "2", "3", "4"]
    capsys.readouterr()
    if not torch.cuda.is_available():  # on a GPU machine this would start a real run
        assert main(["train", "--device", "cuda", "--out", str(tmp_path / "x")]) == 2
        assert "no CUDA device" in capsys.readouterr().err
    bad = tmp_path / "bad.toml"
    bad.write_text("lernrate = 0.1\n")
    assert main(["train", "--config", str(bad), "--out", str(tmp_path / "y")]) == 2
    assert "unknown key 'lernrate'" in capsys.readouterr().err


def test_exported_weights_decode_the_same_and_keep_the_masks_but_do_not_resume(tmp_path):
    state = new_state(TrainConfig(variant="dema-prune", **TINY))
    for _ in range(2):
        train_step(state)
    full, slim = tmp_path / "latest.pt", tmp_path / "model.pt"
    save(state, full)
    export_weights(full, slim)
    assert slim.stat().st_size < full.stat().st_size
    model = load_model(slim)
    assert model.step == 2 and model.config == state.config
    assert model.pruner is not None and model.pruner.pruned() == state.pruner.pruned()
    points = torch.rand(3, 11, 3)
    state.actor.eval(), model.actor.eval()
    with torch.no_grad():
        assert torch.equal(state.actor(points, decode="greedy")[0], model.actor(points, decode="greedy")[0])
    with pytest.raises(ValueError, match="cannot be resumed"):
        resume_state(slim)


def test_shipped_models_are_registered_planners_that_import_torch_lazily():
    import subprocess
    import sys

    code = (
        "import sys; from safpick import planner; names = planner.available(); "
        "assert 'torch' not in sys.modules, 'torch imported by the registry'; "
        "learned = ['ptrnet', 'ac-rl-ptrnet', 'pomo-cube40', 'pomo-field', 'pomo-field-time']; "
        "assert names[-5:] == learned, names; "
        "planner.parameters('pomo-cube40'); assert 'rl4co' not in sys.modules, 'rl4co for a listing'; "
        "p = planner.get('ac-rl-ptrnet', decode='sample', samples=4); "
        "assert 'torch' in sys.modules and p.params.checkpoint.endswith('full/model.pt'); "
        "assert 'rl4co' not in sys.modules, 'rl4co for a pointer network'; "
        "q = planner.get('pomo-cube40'); assert q.params.checkpoint.endswith('cube40/model.pt')"
    )
    subprocess.run([sys.executable, "-c", code], check=True)
    from safpick import planner

    with pytest.raises(ValueError, match="decode must be one of greedy, sample, multistart"):
        planner.get("ptrnet", decode="beam")
    with pytest.raises(ValueError, match="checkpoint not found"):
        planner.get("ptrnet", checkpoint="/nonexistent/model.pt")


def test_the_cli_offers_every_variant():
    from safpick.planner.ptrnet.train import VARIANTS
    from safpick.sim.cli import TRAIN_VARIANTS

    assert TRAIN_VARIANTS == (*VARIANTS, "pomo")


def test_a_config_file_and_overrides_resolve_with_one_line_refusals(tmp_path):

    good = tmp_path / "good.toml"
    good.write_text('variant = "dema"\nsteps = 7\nreward = "squared"\n')
    config = resolve_config(good, {"steps": 9, "seed": None}, tmp_path / "run")
    assert (config.variant, config.steps, config.reward, config.seed) == ("dema", 9, "squared", 0)
    refusals = {
        "unknown key 'lernrate'": ("lernrate = 0.1\n", {}),
        "malformed TOML": ("steps = \n", {}),
        r"--steps 0: steps must lie in \[1, 100000000\]": ("", {"steps": 0}),
        r"--n 1: n must lie in \[2, 1000\]": ("", {"n": 1}),
        r"c.toml: lr must be float, got 'fast'": ('lr = "fast"\n', {}),
        r"c.toml: grad_clip must lie in": ("grad_clip = nan\n", {}),
        r"c.toml: lr_decay_every must lie in \[1,": ("lr_decay_every = 0\n", {}),
        r"c.toml: n must be int, got 4.5": ("n = 4.5\n", {}),
        "variant must be one of": ('variant = "tiny"\n', {}),
    }
    for fragment, (text, overrides) in refusals.items():
        path = tmp_path / "c.toml"
        path.write_text(text)
        with pytest.raises(ValueError, match=fragment):
            resolve_config(path, overrides, tmp_path / "run")
    with pytest.raises(ValueError, match="file not found"):
        resolve_config(tmp_path / "missing.toml", {}, tmp_path / "run")
    with pytest.raises(ValueError, match="is a directory, not a training configuration"):
        resolve_config(tmp_path, {}, tmp_path / "run")
    with pytest.raises(ValueError, match=r"--resume: .*latest\.pt does not exist"):
        resolve_config(None, {}, tmp_path / "run", resume=True)


def test_a_resumed_run_keeps_its_configuration(tmp_path):
    from safpick.planner.ptrnet import train as trainer

    state = new_state(TrainConfig(variant="dema", **TINY))
    save(state, tmp_path / "latest.pt")
    kept = resolve_config(None, {"steps": 50}, tmp_path, resume=True)
    assert kept.steps == 50
    with pytest.raises(ValueError, match=r"--batch 99: .* was trained with batch = "):
        resolve_config(None, {"batch": 99}, tmp_path, resume=True)
    assert not hasattr(trainer, "main")  # one entry point: safpick train


def test_training_sets_the_threads_it_is_given(tmp_path):
    from safpick.planner.ptrnet import limit_threads
    from safpick.planner.ptrnet.train import train

    before = torch.get_num_threads()
    try:
        train(TrainConfig(variant="dema", **{**TINY, "steps": 1}), tmp_path, progress=False, threads=1)
        assert torch.get_num_threads() == 1
        limit_threads(2)
        assert torch.get_num_threads() == 2
    finally:
        torch.set_num_threads(before)


def test_listing_planners_loads_neither_torch_nor_scipys_optimizer():
    """`safpick planners` describes the pointer networks from a torch-free module, and what it shows
    is what the loaded classes say."""
    import subprocess
    import sys

    code = (
        "import contextlib, io, sys; from safpick.sim.cli import main\n"
        "with contextlib.redirect_stdout(io.StringIO()) as out: assert main(['planners']) == 0\n"
        "assert 'ac-rl-ptrnet' in out.getvalue() and 'decode=greedy' in out.getvalue()\n"
        "loaded = sorted(m for m in ('torch', 'scipy.optimize') if m in sys.modules)\n"
        "assert not loaded, loaded\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)
    from safpick import planner
    from safpick.planner.ptrnet.infer import ACRLPtrNetPlanner, PtrNetPlanner

    for cls in (PtrNetPlanner, ACRLPtrNetPlanner):
        assert planner.describe(cls.name) == cls.__doc__
        assert planner.parameters(cls.name) == dataclasses.asdict(cls.Params())


def test_a_resume_alone_continues_with_the_checkpoints_settings_and_logs_the_same_gaps(tmp_path):
    """Once, --resume without --config or --n scored the reference on the default validation set,
    logged wrong gaps and printed the wrong variant; the weights stayed right."""
    from safpick.sim.cli import main

    config = tmp_path / "small.toml"
    config.write_text("validate_every = 1\nvalidation_size = 8\ncheckpoint_every = 1\n")
    args = ["train", "--config", str(config), "--variant", "dema", "--batch", "8", "--n", "6"]
    assert main([*args, "--steps", "4", "--out", str(tmp_path / "straight")]) == 0
    assert main([*args, "--steps", "2", "--out", str(tmp_path / "stopped")]) == 0
    assert main(["train", "--resume", "--steps", "4", "--out", str(tmp_path / "stopped")]) == 0

    def gaps(folder):
        rows = (tmp_path / folder / "log.csv").read_text().splitlines()[1:]
        return [row.split(",")[4] for row in rows]

    assert gaps("stopped") == gaps("straight") and len(gaps("straight")) == 4


def test_a_crafted_checkpoint_is_refused_before_training(tmp_path):
    from safpick.planner.ptrnet import train as trainer

    state = new_state(TrainConfig(variant="dema", **TINY))
    train_step(state)
    save(state, tmp_path / "latest.pt")
    good = torch.load(tmp_path / "latest.pt", weights_only=True)
    crafted = {
        "no generator state": {k: v for k, v in good.items() if k != "generator"},
        "a generator state of the wrong type": {**good, "generator": [1, 2, 3]},
        "a history of the wrong type": {**good, "history": "oops"},
        "a step beyond its own steps": {**good, "step": 10**6},
    }
    for payload in crafted.values():
        torch.save(payload, tmp_path / "crafted.pt")
        with pytest.raises(ValueError, match="a damaged checkpoint"):
            trainer.resume_state(tmp_path / "crafted.pt")
