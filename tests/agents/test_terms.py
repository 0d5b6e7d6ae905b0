"""Each loss term on a few hand-made samples with known answers."""

import math

import pytest
import torch

from igx.agents import terms, weights
from igx.agents.sampling import log_prob, sample_actions


def view(logits, actions, old_log_prob, advantages, values=None, old_values=None, returns=None, expert=None):
    n = logits.shape[0]
    zeros = torch.zeros(n)
    return terms.MinibatchView(
        logits=logits, values=zeros if values is None else values, actions=actions,
        expert=actions if expert is None else expert, old_log_prob=old_log_prob,
        old_values=zeros if old_values is None else old_values, advantages=advantages,
        returns=zeros if returns is None else returns, clip_eps=0.2, controlled=torch.ones(n, dtype=torch.bool),
    )


def test_ppo_clip_takes_the_pessimistic_side():
    logits = torch.zeros(3, 2)  # p = 0.5 for every action
    actions = torch.tensor([0, 0, 1])
    current = log_prob(logits, actions)
    ratios = torch.tensor([1.5, 1.5, 0.5])
    mb = view(logits, actions, current - torch.log(ratios), torch.tensor([1.0, -1.0, 1.0]))
    # +A: min(1.5, 1.2) = 1.2; -A: min(-1.5, -1.2) = -1.5; ratio .5, +A: min(.5, .8) = .5
    assert terms.ppo_clip(mb).tolist() == pytest.approx([-1.2, 1.5, -0.5], abs=1e-6)


def test_value_clipped_takes_the_larger_error():
    mb = view(torch.zeros(2, 2), torch.tensor([0, 0]), torch.zeros(2), torch.zeros(2),
              values=torch.tensor([1.0, 0.6]), old_values=torch.tensor([0.5, 0.5]), returns=torch.tensor([2.0, 0.0]))
    # (1-2)^2 = 1 vs (0.5+0.2-2)^2 = 1.69; (0.6-0)^2 = .36 inside the clip
    assert terms.value_clipped(mb).tolist() == pytest.approx([1.69, 0.36], abs=1e-6)


def test_entropy_bonus_is_negative_entropy():
    mb = view(torch.zeros(1, 7), torch.tensor([0]), torch.zeros(1), torch.zeros(1))
    assert terms.entropy_bonus(mb).item() == pytest.approx(-math.log(7), abs=1e-6)


def test_expert_ce_is_minus_log_prob_of_the_label():
    logits = torch.tensor([[0.0, math.log(3.0)]])  # p = (0.25, 0.75)
    mb = view(logits, torch.tensor([0]), torch.zeros(1), torch.zeros(1), expert=torch.tensor([1]))
    assert terms.expert_ce(mb).item() == pytest.approx(-math.log(0.75), abs=1e-6)


def test_weighted_loss_sums_coefficient_times_mean():
    total = weights.weighted_loss({"a": torch.tensor([1.0, 3.0]), "b": torch.tensor([4.0])}, {"a": 0.5, "b": -0.25})
    assert total.item() == pytest.approx(0.5 * 2.0 - 0.25 * 4.0)


def test_sampling_follows_the_distribution_and_the_generator():
    logits = torch.log(torch.tensor([[0.2, 0.5, 0.3]])).repeat(20000, 1)
    draws = sample_actions(logits, torch.Generator().manual_seed(1))
    freq = torch.bincount(draws, minlength=3).float() / draws.numel()
    assert freq.tolist() == pytest.approx([0.2, 0.5, 0.3], abs=0.015)
    again = sample_actions(logits, torch.Generator().manual_seed(1))
    assert torch.equal(draws, again)


def test_a_shared_value_is_reused_only_by_gradient_free_readers():
    """The diagnostics read the loss terms' log-probabilities and entropy instead of recomputing
    them; a loss term always computes its own, so that each keeps its node in the graph."""
    logits = torch.tensor([[0.3, -1.0, 2.0], [0.0, 0.5, -0.5]], requires_grad=True)
    mb = view(logits, torch.tensor([2, 0]), torch.zeros(2), torch.ones(2))
    calls = []

    def computed():
        calls.append(torch.is_grad_enabled())
        return log_prob(mb.logits, mb.actions)

    with torch.no_grad():
        first = mb.shared("lp", computed)  # before any term: computed, without a graph
    by_term = mb.shared("lp", computed)  # a term is not handed the gradient-free value
    assert by_term.grad_fn is not None and first.grad_fn is None
    assert mb.shared("lp", computed) is not by_term  # nor another term's
    with torch.no_grad():
        assert mb.shared("lp", computed) is not None and len(calls) == 3
        assert mb.shared("lp", computed) is mb.computed["lp"]  # the diagnostics: the last term's value
    assert calls == [False, True, True]
    assert torch.equal(mb.action_log_prob(), log_prob(logits, mb.actions))
    assert torch.equal(mb.entropy(), -terms.entropy_bonus(mb))
