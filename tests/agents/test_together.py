"""Seeds trained together: one stacked pass per minibatch, and nothing a seed could notice.

A seed trained alone and the same seed trained in a group of ten give the same evaluation rows,
networks and Adam moments, bit for bit (docs/design.md "The group invariant: results do not depend
on how a run is trained"). The
stacked pieces are checked against their one-network references, and a group resumes exactly,
also from checkpoints taken at different points.
"""

from __future__ import annotations

import io

import pytest
import torch

from igx.agents import stacked
from igx.agents.config import resolve
from igx.agents.loop import Requests, TrainingRun, in_lockstep, train_group
from igx.agents.nets import MinigridActorCritic
from igx.agents.group import update_group
from igx.cpu import bf16_units
from igx.agents.trainer import Trainer

SMALL = {"frames": 2048, "eval_every": 512, "eval_episodes": 16, "num_envs": 4, "steps_per_env": 64,
         "minibatch_size": 64}  # 8 updates of 256 frames (ELF: 4 of 512)


def config_of(algo: str, env: str, family: str, **extra) -> dict:
    return resolve(algo, env, family, {**SMALL, **extra}).config


def train_together(config: dict, seeds: list[int]) -> tuple[list[Trainer], dict[int, list]]:
    trainers = [Trainer({**config, "seed": s}, s) for s in seeds]
    evaluations: dict[int, list] = {s: [] for s in seeds}
    while trainers[0].frames < config["frames"]:
        update_group(trainers)
        if trainers[0].frames % config["eval_every"] == 0:
            for seed, trainer in zip(seeds, trainers):
                evaluations[seed].append(trainer.evaluate())
    return trainers, evaluations


def assert_same_state(a: Trainer, b: Trainer) -> None:
    for name, net in a.networks.items():
        for key, tensor in net.state_dict().items():
            assert torch.equal(tensor, b.networks[name].state_dict()[key]), f"{name}.{key}"
    for mine, theirs in zip(a.streams, b.streams):
        for p, q in zip(mine.optimizer.state.values(), theirs.optimizer.state.values()):
            assert all(torch.equal(p[k], q[k]) for k in ("step", "exp_avg", "exp_avg_sq"))


@pytest.mark.parametrize("algo, env, family, precision", [
    ("ppo", "late_explore", "minigrid", "fp32"),
    # a minute where bf16 is emulated (no AMX / AVX-512 BF16 units): then it runs with -m slow
    pytest.param("ppo", "late_explore", "minigrid", "bf16", marks=[] if bf16_units() else [pytest.mark.slow]),
    ("elf", "late_explore", "minigrid", "fp32"),
    ("advisor", "example_4", "graph", "fp32"),
    ("teacher_distill_ppo", "example_2", "graph", "fp32"),
])
def test_a_seed_alone_and_in_a_group_of_ten_train_identically(algo, env, family, precision):
    config = config_of(algo, env, family, precision=precision)
    group, grouped = train_together(config, list(range(10)))
    for seed in (0, 7):
        alone, alone_rows = train_together(config, [seed])
        assert alone_rows[seed] == grouped[seed] and len(alone_rows[seed]) == 4
        assert_same_state(alone[0], group[seed])


def test_bf16_is_its_own_group_and_trains_differently():
    fp32, bf16 = (resolve("ppo", "late_explore", "minigrid", {"precision": p}) for p in ("fp32", "bf16"))
    assert fp32.group != bf16.group
    assert fp32.group == resolve("ppo", "late_explore", "minigrid", {}).group  # the default is fp32
    _, rows32 = train_together(config_of("ppo", "late_explore", "minigrid"), [3])
    _, rows16 = train_together(config_of("ppo", "late_explore", "minigrid", precision="bf16"), [3])
    assert rows32[3] != rows16[3]  # the switch is not a no-op


def test_stacked_network_outputs_match_each_network():
    torch.manual_seed(0)
    networks = [MinigridActorCritic(7) for _ in range(3)]
    obs = {"image": torch.randint(0, 6, (3, 32, 3, 3, 2)), "observed_color": torch.randint(0, 6, (3, 32))}
    logits, values, _ = networks[0].stacked_outputs(stacked.stack_parameters(networks), obs)
    for s, net in enumerate(networks):
        own_logits, own_values = net({k: v[s] for k, v in obs.items()})
        torch.testing.assert_close(logits[s], own_logits, rtol=1e-5, atol=1e-6)
        torch.testing.assert_close(values[s], own_values, rtol=1e-5, atol=1e-6)


def linear_weights_of(trainer: Trainer) -> list[torch.Tensor]:
    return [module.weight for net in trainer.networks.values() for module in net.modules()
            if isinstance(module, torch.nn.Linear)]


@pytest.mark.parametrize("algo, env, family", [("ppo", "late_explore", "minigrid"), ("advisor", "example_4", "graph")])
def test_linear_weights_are_stored_in_stacking_order_with_the_values_of_the_plain_layout(algo, env, family, monkeypatch):
    """`stacked.lay_out_for_stacking`: each Linear weight of a stackable network lies in memory as
    its (in, out) stack, so stacking is a plain copy; its values are those of the plain layout;
    Adam's moments follow it through an update; a checkpoint brings both back laid out so, one
    from before the layout too."""
    config = {**config_of(algo, env, family), "seed": 5}
    trainer, resumed, from_old = Trainer(config, 5), Trainer(config, 5), Trainer(config, 5)
    with monkeypatch.context() as patched:
        patched.setattr(stacked, "lay_out_for_stacking", lambda network: None)
        plain = Trainer(config, 5)
    try:
        assert all(w.is_contiguous() for w in linear_weights_of(plain))  # the patch took
        for name, net in trainer.networks.items():
            for key, tensor in net.state_dict().items():
                assert torch.equal(tensor, plain.networks[name].state_dict()[key]), f"{name}.{key}"
        update_group([trainer])
        buffer = io.BytesIO()
        torch.save(trainer.state_dict(), buffer)
        buffer.seek(0)
        resumed.load_state_dict(torch.load(buffer, weights_only=False))
        old = trainer.state_dict()  # as a checkpoint of the code before: moments in torch's order
        for optimizer in old["optimizers"].values():  # new dicts: state_dict's are the live ones
            optimizer["state"] = {i: {k: v if k == "step" else v.contiguous() for k, v in state.items()}
                                  for i, state in optimizer["state"].items()}
        from_old.load_state_dict(old)
        for each in (trainer, resumed, from_old):
            weights = linear_weights_of(each)
            assert weights and all(w.t().is_contiguous() for w in weights)
            assert all(not w.is_contiguous() for w in weights if min(w.shape) > 1)
            moments = [s.optimizer.state[w][k] for s in each.streams for w in weights if w in s.optimizer.state
                       for k in ("exp_avg", "exp_avg_sq")]
            assert moments and all(m.t().is_contiguous() for m in moments)
        assert_same_state(resumed, trainer)
        assert_same_state(from_old, trainer)
    finally:
        for t in (trainer, resumed, from_old, plain):
            t.close()


def test_gradient_clipping_takes_each_seeds_own_norm():
    torch.manual_seed(1)
    grads = [torch.randn(4, 16, 8) * torch.tensor([0.1, 1.0, 10.0, 0.01]).reshape(4, 1, 1), torch.randn(4, 8)]
    expected = []
    for s in range(4):
        own = [torch.nn.Parameter(torch.zeros_like(g[s])) for g in grads]
        for parameter, g in zip(own, grads):
            parameter.grad = g[s].clone()
        torch.nn.utils.clip_grad_norm_(own, 0.5)  # clip_grad_norm_ of each seed's own gradients
        expected.append([parameter.grad for parameter in own])
    stacked.clip_grad_norms(grads, 0.5)
    for s in range(4):
        for g, own in zip(grads, expected[s]):
            torch.testing.assert_close(g[s], own)


def test_gradients_under_the_bound_keep_their_tensors_and_a_nan_norm_spreads_as_torchs():
    """No seed over the bound: the multiply by 1 is skipped, the gradients are the same tensors
    with the same bits. A NaN gradient: NaN everywhere in its seed, as clip_grad_norm_ leaves it."""
    torch.manual_seed(3)
    grads = [torch.randn(3, 16, 8) * 1e-3, torch.randn(3, 8) * 1e-3]
    before = [g.clone() for g in grads]
    norms = stacked.clip_grad_norms(grads, 0.5)
    assert (norms < 0.5).all()
    assert all(torch.equal(g, b) for g, b in zip(grads, before))
    grads[0][1, 0, 0] = float("nan")
    own = [torch.nn.Parameter(torch.zeros_like(g[1])) for g in grads]
    for parameter, g in zip(own, grads):
        parameter.grad = g[1].clone()
    torch.nn.utils.clip_grad_norm_(own, 0.5)
    stacked.clip_grad_norms(grads, 0.5)
    assert all(torch.equal(g[1].isnan(), p.grad.isnan()) for g, p in zip(grads, own))
    assert all(g[1].isnan().all() for g in grads)
    assert torch.equal(grads[0][0], before[0][0]) and torch.equal(grads[1][2], before[1][2])


def test_stacked_adam_steps_each_seed_as_adam_even_with_transposed_gradients():
    """The fused CPU Adam applies a non-contiguous gradient in the wrong element order;
    the stacked optimiser hands it contiguous ones (a transposed Linear-weight gradient is the
    common case), so each seed steps as torch.optim.Adam would."""
    torch.manual_seed(2)
    networks = [torch.nn.Sequential(torch.nn.Linear(5, 3)) for _ in range(2)]
    optimizers = [torch.optim.Adam(n.parameters(), lr=0.1) for n in networks]
    references = [torch.nn.Sequential(torch.nn.Linear(5, 3)) for _ in range(2)]
    for ref, net in zip(references, networks):
        ref.load_state_dict(net.state_dict())
    params = stacked.stack_parameters(networks)
    grads = [torch.randn(2, 3, 5).transpose(1, 2), torch.randn(2, 3)]  # (S, in, out) views of (S, out, in)
    adam = stacked.StackedAdam(optimizers, networks, params)
    adam.step(grads)
    adam.write_back()
    stacked.write_back(networks, params)
    for s, (ref, net) in enumerate(zip(references, networks)):
        opt = torch.optim.Adam(ref.parameters(), lr=0.1)
        ref[0].weight.grad, ref[0].bias.grad = grads[0][s].t().clone(), grads[1][s].clone()
        opt.step()
        torch.testing.assert_close(net[0].weight, ref[0].weight)
        torch.testing.assert_close(net[0].bias, ref[0].bias)
        assert float(optimizers[s].state[net[0].weight]["step"]) == 1.0


def test_stacked_adam_is_each_seeds_own_adam_to_the_bit_and_skips_what_has_no_gradient():
    """The stacked step calls the fused kernel directly, not through torch.optim.Adam: each seed's
    parameters and moments must still be, bit for bit, those its own Adam(fused=True) makes (the
    head bias of 3, no whole vector a seed, takes the plain form: its own Adam(foreach=False)),
    and a layer without gradient in a step keeps its parameters, moments and step count, as
    torch.optim.Adam skips a parameter whose .grad is None."""
    torch.manual_seed(3)

    def network():
        return torch.nn.Sequential(torch.nn.Linear(16, 32), torch.nn.Tanh(), torch.nn.Linear(32, 3))

    networks = [network() for _ in range(3)]
    references = [network() for _ in range(3)]
    for ref, net in zip(references, networks):
        ref.load_state_dict(net.state_dict())
    ref_fused = [torch.optim.Adam([r[0].weight, r[0].bias, r[2].weight], lr=0.01, eps=1e-5, fused=True)
                 for r in references]
    ref_plain = [torch.optim.Adam([r[2].bias], lr=0.01, eps=1e-5, foreach=False) for r in references]
    optimizers = [torch.optim.Adam(n.parameters(), lr=0.01, eps=1e-5, fused=True) for n in networks]
    params = stacked.stack_parameters(networks)
    adam = stacked.StackedAdam(optimizers, networks, params)
    assert adam.fused_names == ["0.weight", "0.bias", "2.weight"]  # the bias of 3 is the plain one
    for step in range(3):
        grads = [torch.randn_like(p) for p in params.values()]
        if step == 1:  # no loss term reaches the first layer in this step
            grads[0] = grads[1] = None
        adam.step(grads)
        for s, ref in enumerate(references):
            for (name, _), grad in zip(params.items(), grads):
                layer, kind = name.split(".")
                own = None if grad is None else grad[s].t() if kind == "weight" else grad[s]  # stacked (S, in, out)
                getattr(ref[int(layer)], kind).grad = None if own is None else own.contiguous()
            ref_fused[s].step()
            ref_plain[s].step()
    adam.write_back()
    stacked.write_back(networks, params)
    for s, (ref, net) in enumerate(zip(references, networks)):
        for mine, theirs in zip(net.parameters(), ref.parameters()):
            assert torch.equal(mine, theirs)
            ref_state = {**ref_fused[s].state, **ref_plain[s].state}[theirs]
            state = optimizers[s].state[mine]
            assert float(state["step"]) == float(ref_state["step"])
            assert torch.equal(state["exp_avg"], ref_state["exp_avg"])
            assert torch.equal(state["exp_avg_sq"], ref_state["exp_avg_sq"])
    assert float(optimizers[0].state[networks[0][0].weight]["step"]) == 2.0  # skipped once
    assert float(optimizers[0].state[networks[0][2].weight]["step"]) == 3.0


class MemoryCheckpointer:
    """A checkpointer that keeps the latest state, serialised as a real checkpoint is."""

    def __init__(self, state: bytes | None = None):
        self.saved = state

    def load(self, apply):
        if self.saved:
            apply(torch.load(io.BytesIO(self.saved), weights_only=True))
        return bool(self.saved)

    def save(self, state: dict, frames: int) -> None:
        buffer = io.BytesIO()
        torch.save(state, buffer)
        self.saved = buffer.getvalue()


class ListSink:
    def __init__(self):
        self.rows = []

    def metrics(self, frames, values):
        pass

    def evaluation(self, result):
        self.rows.append(result)

    def flush(self):
        pass


def members_of(config: dict, seeds: list[int], saved: dict[int, bytes] | None = None) -> list[TrainingRun]:
    return [TrainingRun(Trainer({**config, "seed": s}, s), ListSink(), MemoryCheckpointer((saved or {}).get(s)), f"s{s}")
            for s in seeds]


def outcomes(members: list[TrainingRun], outcome: str) -> dict[str, str]:
    return {member.key: outcome for member in members}


def stop_after(calls: int):
    count = iter(range(calls + 1))
    return lambda: next(count, calls) >= calls


def test_a_group_resumes_exactly_even_from_checkpoints_of_different_ages():
    config = config_of("ppo", "late_explore", "minigrid")
    seeds = [0, 1, 2]
    straight = members_of(config, seeds)
    assert train_group(straight, lambda: False) == outcomes(straight, "finished")
    early = members_of(config, seeds)
    assert train_group(early, stop_after(2)) == outcomes(early, "interrupted")  # all three at 512 frames
    late = members_of(config, [1])
    train_group(late, stop_after(5))  # seed 1 further on, at 1280 frames
    saved = {m.trainer.seed: m.checkpointer.saved for m in early}
    saved[1] = late[0].checkpointer.saved
    resumed = members_of(config, seeds, saved)
    assert train_group(resumed, lambda: False) == outcomes(resumed, "finished")
    for before, again, member in zip(early, resumed, straight):
        before_rows = before.sink.rows if before.trainer.seed != 1 else late[0].sink.rows
        assert before_rows + again.sink.rows == member.sink.rows
        assert_same_state(again.trainer, member.trainer)


def requests_after(looks: int, **keys):
    """`look` for train_group: nothing for the first `looks` calls, then Requests(**keys)."""
    count = iter(range(looks + 1))
    return lambda: Requests(**{k: frozenset(v) for k, v in keys.items()}) if next(count, looks) >= looks else Requests()


def test_one_member_leaves_the_batch_and_the_others_train_on_unchanged():
    """`igx stop` of one seed (or `igx rm --force`, or a takeover) takes it out at an update
    boundary: its batch-mates end bit-identical to an undisturbed batch, and the stopped seed,
    resumed alone from its checkpoint, ends as if it had never stopped."""
    config = config_of("ppo", "late_explore", "minigrid")
    straight = members_of(config, [0, 1, 2])
    train_group(straight, lambda: False)
    disturbed = members_of(config, [0, 1, 2])
    result = train_group(disturbed, lambda: False, requests_after(2, stop={"s1"}, gone={"s2"}))
    assert result == {"s0": "finished", "s1": "interrupted", "s2": "gone"}
    assert disturbed[1].trainer.frames < straight[1].trainer.frames  # it really left early
    assert disturbed[0].sink.rows == straight[0].sink.rows
    assert_same_state(disturbed[0].trainer, straight[0].trainer)
    resumed = members_of(config, [1], {1: disturbed[1].checkpointer.saved})
    assert train_group(resumed, lambda: False) == {"s1": "finished"}
    assert disturbed[1].sink.rows + resumed[0].sink.rows == straight[1].sink.rows
    assert_same_state(resumed[0].trainer, straight[1].trainer)


def test_members_update_together_only_at_the_same_point_of_the_same_configuration():
    config = config_of("ppo", "example_1", "graph")
    other = config_of("ppo", "example_1", "graph", lr=5e-4)
    members = members_of(config, [0, 1]) + members_of(other, [2])
    update_group([members[0].trainer])
    cohorts = in_lockstep(members)
    assert sorted(sorted(m.trainer.seed for m in c) for c in cohorts) == [[0], [1], [2]]
    update_group([members[1].trainer])
    assert sorted(sorted(m.trainer.seed for m in c) for c in in_lockstep(members)) == [[0, 1], [2]]
