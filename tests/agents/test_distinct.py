"""Minibatches computed once per distinct input: the same function and gradient as the full pass.

The distinct-input pass (igx.agents.distinct) is exact in exact arithmetic; in floating point it
sums the gradients of equal rows in another order than the full pass, so it is compared with the
full pass to rounding here, on a real rollout of a real Minigrid map. That a seed's rounding does
not depend on its group is tests/agents/test_together.py's (bit for bit).
"""

from __future__ import annotations

import numpy as np
import pytest
import torch

from igx.agents import stacked
from igx.agents.config import resolve
from igx.agents.distinct import DistinctInputs, bucket_outputs, bucket_size, seed_runs, stack_buckets
from igx.agents.group import active_streams, collect_group
from igx.agents.optimise import StackedLearner
from igx.agents.trainer import Trainer

SMALL = {"num_envs": 8, "steps_per_env": 64, "minibatch_size": 128}


def test_bucket_sizes_are_powers_of_two_from_eight():
    assert [bucket_size(c) for c in (0, 1, 7, 8, 9, 16, 17, 100, 128, 129, 256)] == \
        [8, 8, 8, 8, 16, 16, 32, 128, 128, 256, 256]


def prepared_column(algo: str, env: str, family: str, seeds: int):
    config = resolve(algo, env, family, SMALL).config
    trainers = [Trainer({**config, "seed": s}, s) for s in range(seeds)]
    streams = active_streams(trainers)
    rollouts = collect_group(trainers, streams)
    batches = [trainer.prepare(mine, collected) for trainer, mine, collected in zip(trainers, streams, rollouts)]
    return trainers, [mine[0] for mine in batches]


def group_inputs(seeds: int):
    """A prepared group's trainers, stream column, network, stacked observations (S, samples, ...)
    and their distinct inputs."""
    trainers, column = prepared_column("ppo", "late_explore", "minigrid", seeds=seeds)
    network = trainers[0].networks[column[0].state.stream.network]
    obs = {k: torch.stack([column[s].rollout.obs[k].reshape(-1, *column[s].rollout.obs[k].shape[2:])
                           for s in range(seeds)]) for k in column[0].rollout.obs}
    return trainers, column, network, obs, DistinctInputs(network, obs)


def view_and_gradients(trainers, column, by_distinct_input: bool, rows: torch.Tensor):
    learner = StackedLearner.__new__(StackedLearner)
    learner.by_distinct_input = by_distinct_input
    learner.__init__(trainers, column)
    mb = learner.view(rows)
    loss = (mb.logits.log_softmax(-1).sum((1, 2)) + (mb.values ** 2).sum(1)).sum()
    if mb.aux_logits is not None:
        loss = loss + mb.aux_logits.log_softmax(-1).sum()
    return mb, torch.autograd.grad(loss, list(learner.params.values())), learner


@pytest.mark.parametrize("algo, env, family", [("ppo", "late_explore", "minigrid"), ("advisor", "example_4", "graph")])
def test_the_distinct_pass_gives_the_full_passs_outputs_and_gradients(algo, env, family):
    trainers, column = prepared_column(algo, env, family, seeds=3)
    samples = column[0].rollout.num_samples
    generator = torch.Generator().manual_seed(0)
    rows = torch.cat([torch.randperm(samples, generator=generator)[:128] + s * samples for s in range(3)])
    full, full_grads, _ = view_and_gradients(trainers, column, False, rows)
    once, once_grads, learner = view_and_gradients(trainers, column, True, rows)
    distinct = learner.distinct.of(rows)
    assert distinct.count < len(rows) / 2  # the rollout repeats its inputs: the pass has something to save
    torch.testing.assert_close(once.logits, full.logits, rtol=1e-5, atol=1e-6)
    torch.testing.assert_close(once.values, full.values, rtol=1e-5, atol=1e-6)
    if once.aux_logits is not None:
        torch.testing.assert_close(once.aux_logits, full.aux_logits, rtol=1e-5, atol=1e-6)
    for mine, reference in zip(once_grads, full_grads):
        torch.testing.assert_close(mine, reference, rtol=1e-4, atol=1e-5)


def test_each_row_reads_its_own_seeds_output_of_its_own_input():
    trainers, column, network, obs, inputs = group_inputs(seeds=2)
    samples = column[0].rollout.num_samples
    rows = torch.tensor([0, 5, 5, 17, samples + 3, samples + 3, samples + 40, samples])
    picked = inputs.of(rows)
    params = stacked.stack_parameters([t.networks[column[0].state.stream.network] for t in trainers])
    with torch.no_grad():
        logits, values, _ = picked.outputs(network, params, obs)
        for s in range(2):
            mine = rows[s * 4:(s + 1) * 4] - s * samples
            own = {k: v[s][mine] for k, v in obs.items()}
            expected, expected_values, _ = trainers[s].networks[column[0].state.stream.network].outputs(own)
            torch.testing.assert_close(logits[s], expected, rtol=1e-5, atol=1e-6)
            torch.testing.assert_close(values[s], expected_values, rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("precision", ["fp32", "bf16"])
@pytest.mark.parametrize("rows, out", [(1, 1), (4, 1), (8, 1), (4, 4), (8, 7), (16, 1)])
def test_a_stacked_layer_rounds_a_seed_alike_in_every_stack_size(precision, rows, out):
    """The last layer of a head on an output near zero (cancellation shows any change of summation
    order): a seed's result is the same in a stack of one as in stacks of 2 to 10."""
    generator = torch.Generator().manual_seed(rows * 100 + out)
    x = torch.randn(10, rows, 256, generator=generator).tanh()
    weight = torch.randn(10, 256, out, generator=generator) / 16
    bias = -(x[:, :1] @ weight).squeeze(1)  # seed s's first row sums to about zero
    with stacked.precision_context(precision):
        alone = [stacked.linear(x[s:s + 1], weight[s:s + 1], bias[s:s + 1])[0] for s in range(10)]
        for size in range(2, 11):
            together = stacked.linear(x[:size], weight[:size], bias[:size])
            for s in range(size):
                assert torch.equal(together[s], alone[s]), (size, s)


def test_seed_runs_break_at_a_change_of_size_and_at_a_missing_seed():
    assert seed_runs({0: 16, 1: 16, 2: 32, 3: 16, 5: 16, 6: 16}) == [[0, 1], [2], [3], [5, 6]]
    assert seed_runs({}) == []


def sample_lists(counts: list[int]) -> list[torch.Tensor]:
    """Seed s's distinct inputs as `counts[s]` flat sample indices of its own (0: none)."""
    return [torch.arange(count) + 1000 * seed for seed, count in enumerate(counts)]


@pytest.mark.parametrize("counts, extra, expected", [
    ([12, 12, 12, 12], 0, [[0, 1, 2, 3]]),  # one size: one stack, no gather either way
    ([12, 12, 30, 12], 1, [[0, 1], [2], [3]]),  # runs: one stack more than sizes
    ([12, 12, 30, 12], 0, [[0, 1, 3], [2]]),  # acting gathers instead
    ([12, 30, 12, 30, 12], 1, [[0, 2, 4], [1, 3]]),  # runs would need three more stacks
    ([12, 0, 12, 12], 1, [[0], [2, 3]]),  # a seed without inputs breaks a run
    ([12, 0, 12, 12], 0, [[0, 2, 3]]),
])
def test_stacks_are_runs_where_they_cost_few_more_passes_than_sizes(counts, extra, expected):
    buckets, place = stack_buckets(sample_lists(counts), extra_stacks=extra)
    assert [list(bucket.seed_ids) for bucket in buckets] == expected
    start = 0  # each seed's place: where its first output lies, the buckets laid end to end
    for bucket in buckets:
        for i, seed in enumerate(list(bucket.seed_ids)):
            assert place[seed] == start + i * bucket.size
            assert bucket.inputs[i * bucket.size].item() == 1000 * seed  # its own inputs, first first
        start += len(bucket.seed_ids) * bucket.size


@pytest.mark.parametrize("precision", ["fp32", "bf16"])
def test_runs_and_gathered_stacks_give_every_seed_the_same_bits(precision):
    """Seeds 0, 1 and 3 in one size, 2 in another: as runs (views of the group's stack, no
    gather) and as stacks of one size (gathered) every output and every gradient is bit-equal."""
    trainers, column, network, obs, inputs = group_inputs(seeds=4)
    samples = column[0].rollout.num_samples
    firsts = [np.unique(inputs.labels[s * samples:(s + 1) * samples]) for s in range(4)]
    counts = [6, 6, 12, 6]  # distinct inputs each (buckets 8, 8, 16, 8)
    assert all(len(mine) >= count for mine, count in zip(firsts, counts))
    chosen = [inputs.firsts[mine[:count]] for mine, count in zip(firsts, counts)]
    results = []
    for extra in (1, 0):
        buckets, _ = stack_buckets(chosen, extra_stacks=extra)
        params = stacked.stack_parameters([t.networks[column[0].state.stream.network] for t in trainers])
        with stacked.precision_context(precision):
            pieces = bucket_outputs(network, params, obs, buckets, 4)
        by_seed = {}
        for bucket, (logits, values, _) in zip(buckets, pieces):
            for i, seed in enumerate(list(bucket.seed_ids)):
                by_seed[seed] = (logits[i].float(), values[i].float())
        loss = sum((logits.log_softmax(-1)[:, 0] * (s + 1)).sum() + (values ** 2).sum()
                   for s, (logits, values) in by_seed.items())
        grads = torch.autograd.grad(loss, list(params.values()))
        results.append(([list(bucket.seed_ids) for bucket in buckets], by_seed, grads))
    (runs, outs_runs, grads_runs), (sizes, outs_sizes, grads_sizes) = results
    assert runs == [[0, 1], [2], [3]] and sizes == [[0, 1, 3], [2]]
    for seed in range(4):
        assert torch.equal(outs_runs[seed][0], outs_sizes[seed][0]) and torch.equal(outs_runs[seed][1], outs_sizes[seed][1])
    for mine, other in zip(grads_runs, grads_sizes):
        assert torch.equal(mine, other)
