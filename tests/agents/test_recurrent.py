"""The recurrent path (ViZDoom): truncated BPTT replays the collection's memory exactly, every
algorithm trains on Monster Room 1, ELF shares the trunk, and resume stays exact."""

import io
import math

import pytest
import torch

from igx.agents import spec
from igx.agents.batching import make_batches
from igx.agents.config import resolve
from igx.agents.recurrent import RecurrentActorCritic
from igx.agents.group import collect_group
from igx.agents.group import update_group
from igx.agents.trainer import Trainer
from igx.cpu import bf16_units

TINY = {"frames": 128, "eval_every": 64, "eval_episodes": 2, "eval_pool": 2, "num_envs": 2, "steps_per_env": 32,
        "recurrence": 8, "minibatch_size": 16, "epochs": 1}


def tiny(algo: str, **extra) -> dict:
    return {**resolve(algo, "monster_room_1", "vizdoom", {**TINY, **extra}).config, "seed": 0}


def test_sequences_recompute_the_collected_outputs_exactly():
    trainer = Trainer(tiny("ppo"), 0)
    try:
        state = trainer.streams[0]
        network = trainer.networks["policy"]
        rollout = collect_group([trainer], [[state]])[0][0]
        assert rollout.starts[0].all() and rollout.memory.shape == (32, 2, RecurrentActorCritic.memory_size)
        batches = make_batches(network, rollout, 16, 8)
        obs = {k: v.reshape(-1, *v.shape[2:]) for k, v in rollout.obs.items()}
        seen = torch.zeros(64, dtype=torch.bool)
        with torch.no_grad():
            for rows in batches.index_sets(torch.Generator().manual_seed(0)):
                logits, values, _ = batches.outputs(network, obs, rows)
                assert torch.allclose(values, rollout.values.reshape(-1)[rows], atol=1e-5)
                taken = rollout.actions.reshape(-1)[rows]
                logp = torch.log_softmax(logits, -1).gather(-1, taken.unsqueeze(-1)).squeeze(-1)
                assert torch.allclose(logp, rollout.log_probs.reshape(-1)[rows], atol=1e-5)
                seen[rows] = True
        assert seen.all()  # every sample lies in exactly one sequence
    finally:
        trainer.close()


@pytest.mark.parametrize("algo", spec.algorithm_ids())
def test_every_algorithm_trains_on_monster_room_1(algo):
    trainer = Trainer(tiny(algo), 0)
    try:
        while trainer.frames < trainer.config["frames"]:
            metrics = update_group([trainer])[0]
            assert metrics and all(math.isfinite(v) for v in metrics.values())
        result = trainer.evaluate()
        assert result.episodes == 2 and -2.5 <= result.return_mean <= 2.5
    finally:
        trainer.close()


def test_elf_shares_the_trunk_on_vizdoom_only():
    trainer = Trainer(tiny("elf"), 0)
    try:
        assert trainer.networks["follower"].trunk is trainer.networks["explorer"].trunk
        assert trainer.networks["follower"].policy_head is not trainer.networks["explorer"].policy_head
    finally:
        trainer.close()
    minigrid = Trainer({**resolve("elf", "late_explore", "minigrid", {}).config, "seed": 0}, 0)
    assert not any(p is q for p in minigrid.networks["follower"].parameters()
                   for q in minigrid.networks["explorer"].parameters())


@pytest.mark.parametrize("algo", ["ppo", "elf"])
def test_resume_is_exact_on_vizdoom(algo):
    config = tiny(algo, frames=256)
    straight, first, second = Trainer(config, 0), Trainer(config, 0), Trainer(config, 0)
    try:
        while straight.frames < 256:
            update_group([straight])[0]
        update_group([first])[0]
        buffer = io.BytesIO()
        torch.save(first.state_dict(), buffer)
        second.load_state_dict(torch.load(io.BytesIO(buffer.getvalue()), weights_only=True))
        while second.frames < 256:
            update_group([second])[0]
        for name, net in straight.networks.items():
            for key, tensor in net.state_dict().items():
                assert torch.equal(tensor, second.networks[name].state_dict()[key]), f"{name}.{key}"
        assert straight.evaluate() == second.evaluate()
    finally:
        for trainer in (straight, first, second):
            trainer.close()


def test_a_recurrent_collection_acts_without_autograd(monkeypatch):
    """The coroutines' forwards are answered outside the coroutines (`drive_collections`): with
    autograd on there, every step's graph (conv activations, ~2 MiB a step) stayed alive with
    the records, a third of a ViZDoom worker's peak memory."""
    from igx.agents import group

    modes = []
    answer = group.GroupAnswer.__call__
    monkeypatch.setattr(group.GroupAnswer, "__call__", lambda self, requests: (modes.append(torch.is_grad_enabled()),
                                                                               answer(self, requests))[1])
    trainer = Trainer(tiny("elf"), 0)
    try:
        rollouts = collect_group([trainer], [trainer.active_streams()])[0]
    finally:
        trainer.close()
    assert modes and not any(modes)
    assert not any(r.values.requires_grad or r.log_probs.requires_grad for r in rollouts)


def test_the_batched_encoder_gives_the_step_by_step_outputs_and_gradients(monkeypatch):
    """Sequences run their encoder and heads once over the batch and the LSTM step by step: the
    same function and gradient as `step` called per time step, to rounding; so are the values of
    the value pass, whose encoder runs in chunks of ENCODER_ROWS images (5 here: chunks that cut
    a step's images apart)."""
    from igx.agents import recurrent

    monkeypatch.setattr(recurrent, "ENCODER_ROWS", 5)
    trainer = Trainer(tiny("ppo"), 0)
    try:
        network = trainer.networks["policy"]
        rollout = collect_group([trainer], [[trainer.streams[0]]])[0][0]
        obs = {k: v.reshape(-1, *v.shape[2:]) for k, v in rollout.obs.items()}
        rows = next(iter(make_batches(network, rollout, 16, 8).index_sets(torch.Generator().manual_seed(0))))
        results = []
        for batched in (True, False):
            network.batched_encoder = batched  # this instance only
            logits, values, _ = make_batches(network, rollout, 16, 8).outputs(network, obs, rows)
            grads = torch.autograd.grad(logits.log_softmax(-1).sum() + values.square().sum(),
                                        list(network.parameters()), allow_unused=True)
            results.append((logits, values, grads))
        (logits, values, grads), (step_logits, step_values, step_grads) = results
        torch.testing.assert_close(logits, step_logits, rtol=1e-5, atol=1e-6)
        torch.testing.assert_close(values, step_values, rtol=1e-5, atol=1e-6)
        for mine, reference in zip(grads, step_grads):
            assert (mine is None) == (reference is None)
            if mine is not None:
                torch.testing.assert_close(mine, reference, rtol=1e-4, atol=1e-5)
        from igx.agents.rollout import recurrent_state_values

        with torch.no_grad():
            network.batched_encoder = True
            batched = recurrent_state_values(network, rollout)
            network.batched_encoder = False
            for mine, reference in zip(batched, recurrent_state_values(network, rollout)):
                torch.testing.assert_close(mine, reference, rtol=1e-5, atol=1e-6)
        assert RecurrentActorCritic.batched_encoder  # the default
    finally:
        trainer.close()


def test_bf16_runs_the_recurrent_products_in_bf16():
    """`--precision bf16` on ViZDoom: acting and updates in bf16 (it once trained in fp32 without a
    word), the answers and the memory kept in fp32."""
    fp32, bf16 = Trainer(tiny("ppo"), 0), Trainer(tiny("ppo", precision="bf16"), 0)
    try:
        assert all(torch.equal(p, q) for p, q in zip(fp32.networks["policy"].parameters(),
                                                     bf16.networks["policy"].parameters()))
        exact = collect_group([fp32], [fp32.active_streams()])[0][0]
        rounded = collect_group([bf16], [bf16.active_streams()])[0][0]
        assert rounded.values.dtype == rounded.memory.dtype == torch.float32
        # the same network on the same first observations: bf16's rounding only
        assert not torch.equal(rounded.values[0], exact.values[0])
        torch.testing.assert_close(rounded.values[0], exact.values[0], atol=0.05, rtol=0.05)
        before = [p.clone() for p in bf16.networks["policy"].parameters()]
        metrics = update_group([bf16])[0]
        assert all(math.isfinite(v) for v in metrics.values())
        assert any(not torch.equal(p, q) for p, q in zip(before, bf16.networks["policy"].parameters()))
    finally:
        fp32.close()
        bf16.close()


# bf16 takes 20 s where it is emulated (no AMX / AVX-512 BF16 units): then it runs with -m slow
@pytest.mark.parametrize("precision", ["fp32", pytest.param("bf16", marks=[] if bf16_units() else [pytest.mark.slow])])
def test_elf_follower_and_explorer_take_one_pass_over_the_shared_trunk(monkeypatch, precision):
    """ViZDoom ELF's follower and explorer share the trunk, so one trunk pass serves both: the
    follower's outputs in the explorer's minibatches (its soft CE and gate) are the follower's
    heads on the features of the explorer's own pass, and the explorer's logits in the follower's
    collection come from the follower's step. The same bits as each network's own pass (every
    parameter and metric equal after two updates), with the passes saved counted."""
    from igx.agents.recurrent import VizdoomTrunk

    passes, steps = [], []
    features, trunk_step = RecurrentActorCritic.sequence_features, VizdoomTrunk.forward
    monkeypatch.setattr(RecurrentActorCritic, "sequence_features",
                        lambda self, *args: (passes.append(self), features(self, *args))[1])
    monkeypatch.setattr(VizdoomTrunk, "forward", lambda self, *args: (steps.append(self), trunk_step(self, *args))[1])
    results = {}
    for shared in (True, False):
        trainer = Trainer(tiny("elf", frames=256, precision=precision), 0)
        try:
            trainer.networks["explorer"].shared_trunk_features = shared  # these instances only
            trainer.networks["follower"].shared_trunk_features = shared
            passes.clear(), steps.clear()
            metrics = [update_group([trainer])[0] for _ in range(2)]
            results[shared] = (metrics, {name: {k: v.clone() for k, v in net.state_dict().items()}
                                         for name, net in trainer.networks.items()}, len(passes), len(steps))
        finally:
            trainer.close()
    (metrics, weights, *shared_counts), (own_metrics, own_weights, *own_counts) = results[True], results[False]
    assert metrics == own_metrics
    for name, state in weights.items():
        for key, tensor in state.items():
            assert torch.equal(tensor, own_weights[name][key]), f"{name}.{key}"
    # minibatch passes: 2 updates x 2 streams x 4 minibatches (64 samples, 16 a minibatch, 1 epoch),
    # and the follower's own pass in each of the explorer's 8; trunk steps: the explorer's own
    # step at each of the follower collection's 32 steps, 2 updates
    assert shared_counts[0] == 16 and own_counts[0] == 24
    assert own_counts[1] - shared_counts[1] == 64
    assert RecurrentActorCritic.shared_trunk_features  # the default


def test_recurrent_optimisers_step_fused_and_a_resumed_checkpoint_keeps_the_kernel():
    """ViZDoom's optimisers take torch's fused Adam (one pass a tensor); a checkpoint from code
    that wrote fused=None resumes on the fused kernel too; feed-forward optimisers (state only,
    StackedAdam steps them) keep torch's default."""
    trainer, resumed = Trainer(tiny("elf"), 0), Trainer(tiny("elf"), 0)
    minigrid = Trainer({**resolve("ppo", "late_explore", "minigrid", {}).config, "seed": 0}, 0)
    try:
        assert all(s.optimizer.param_groups[0]["fused"] is True for s in trainer.streams)
        assert all(s.optimizer.param_groups[0]["fused"] is None for s in minigrid.streams)
        update_group([trainer])
        state = trainer.state_dict()
        for optimiser_state in state["optimizers"].values():
            for group in optimiser_state["param_groups"]:
                group["fused"] = None  # as written before recurrent networks stepped fused
        resumed.load_state_dict(state)
        assert all(group["fused"] is True for s in resumed.streams for group in s.optimizer.param_groups)
    finally:
        for t in (trainer, resumed, minigrid):
            t.close()


def test_the_fused_step_matches_adam_to_rounding_even_on_a_transposed_gradient():
    """The fused CPU kernel walks a gradient in its parameter's memory order whatever its strides;
    NetworkLearner hands it gradients laid out as their parameters
    (`gradients_laid_out_as_parameters`), also where the parameter's own storage is transposed
    (`stacked.lay_out_for_stacking`) and the gradient is not."""
    from igx.agents.optimise import gradients_laid_out_as_parameters
    from igx.agents.stacked import lay_out_for_stacking

    torch.manual_seed(4)
    nets = [torch.nn.Sequential(torch.nn.Linear(6, 5), torch.nn.Linear(5, 3)) for _ in range(2)]
    nets[1].load_state_dict(nets[0].state_dict())
    lay_out_for_stacking(nets[0][1])  # in-major storage; its gradients below come out-major
    assert not nets[0][1].weight.is_contiguous()
    fused = torch.optim.Adam(nets[0].parameters(), lr=0.05, fused=True)
    plain = torch.optim.Adam(nets[1].parameters(), lr=0.05)
    for step in range(5):
        for net in nets:
            grads = [torch.randn(p.shape[::-1], generator=torch.Generator().manual_seed(step * 10 + i)).t()
                     if p.dim() == 2 and i == 0
                     else torch.randn(p.shape, generator=torch.Generator().manual_seed(step * 10 + i))
                     for i, p in enumerate(net.parameters())]
            for p, g in zip(net.parameters(), grads):
                p.grad = g
        assert not nets[0][0].weight.grad.is_contiguous() and nets[0][1].weight.grad.is_contiguous()
        gradients_laid_out_as_parameters(nets[0])
        fused.step()
        plain.step()
    for a, b in zip(nets[0].parameters(), nets[1].parameters()):
        torch.testing.assert_close(a, b, rtol=1e-6, atol=1e-7)
