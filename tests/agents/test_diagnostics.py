"""Per-update diagnostics (igx.agents.diagnostics): hand-computed values, the keys an ELF update
records, and that recording them changes no result."""

import math

import pytest
import torch

import igx.agents.diagnostics as diagnostics
import igx.agents.trainer as trainer_module
from igx.agents.config import resolve
from igx.agents.terms import MinibatchView
from igx.agents.group import update_group
from igx.agents.trainer import Trainer


def view(logits, actions, old_log_prob):
    n = len(actions)
    zeros = torch.zeros(n)
    return MinibatchView(logits=logits, values=zeros, actions=actions, expert=actions, old_log_prob=old_log_prob,
                         old_values=zeros, advantages=zeros, returns=zeros,
                         controlled=torch.ones(n, dtype=torch.bool), clip_eps=0.2)


def test_kl_clip_fraction_entropy_and_weight_share_against_hand_values():
    logits = torch.log(torch.tensor([[0.5, 0.5], [0.9, 0.1]]))
    actions = torch.tensor([0, 1])
    # old probabilities of the taken actions: 0.25 (ratio 2, clipped) and 0.1 (ratio 1, not clipped)
    old = torch.log(torch.tensor([0.25, 0.1]))
    stats = diagnostics.UpdateStats()
    weights = {"peer_gate": (torch.tensor([1.0, 0.0]), True)}
    stats.minibatch(view(logits, actions, old), {"ppo_clip": None}, weights, torch.tensor(0.7))
    stats.minibatch(view(logits, actions, old), {"ppo_clip": None}, weights, torch.tensor(1.3))
    got = stats.per_seed(1)[0]
    kl_first = (2.0 - 1.0) - math.log(2.0)  # (r - 1) - log r at r = 2; 0 at r = 1
    entropy = (math.log(2.0) + -(0.9 * math.log(0.9) + 0.1 * math.log(0.1))) / 2
    assert got["diag/approx_kl"] == pytest.approx(kl_first / 2)
    assert got["diag/clip_fraction"] == pytest.approx(0.5)
    assert got["diag/entropy"] == pytest.approx(entropy)
    assert got["diag/grad_norm"] == pytest.approx(1.0) and got["diag/grad_norm_max"] == pytest.approx(1.3)
    assert got["diag/peer_gate_share"] == pytest.approx(0.5)


def test_stacked_seeds_get_their_own_values():
    stats = diagnostics.UpdateStats()
    logits = torch.zeros(2, 3, 2)
    actions = torch.zeros(2, 3, dtype=torch.long)
    old = torch.log(torch.tensor([[0.5, 0.5, 0.5], [0.25, 0.25, 0.25]]))  # seed 0 ratio 1, seed 1 ratio 2
    stats.minibatch(view(logits, actions, old), {"ppo_clip": None}, {}, torch.tensor([0.1, 0.2]))
    seed0, seed1 = stats.per_seed(2)
    assert seed0["diag/approx_kl"] == pytest.approx(0.0) and seed0["diag/clip_fraction"] == 0.0
    assert seed1["diag/approx_kl"] == pytest.approx(1.0 - math.log(2.0)) and seed1["diag/clip_fraction"] == 1.0
    assert (seed0["diag/grad_norm"], seed1["diag/grad_norm"]) == pytest.approx((0.1, 0.2))


def elf_trainer() -> Trainer:
    config = resolve("elf", "example_3", "graph", {"frames": 2**14}).config
    return Trainer({**config, "seed": 0}, 0)


def test_an_elf_update_records_both_streams_diagnostics():
    metrics = update_group([elf_trainer()])[0]
    for stream in ("follower", "explorer"):
        assert metrics[f"{stream}/diag/grad_norm_max"] >= metrics[f"{stream}/diag/grad_norm"] > 0
        assert metrics[f"{stream}/diag/entropy"] > 0 and f"{stream}/diag/advantage_std" in metrics
    assert 0.0 <= metrics["explorer/diag/approx_kl"] and 0.0 <= metrics["explorer/diag/clip_fraction"] <= 1.0
    assert 0.0 <= metrics["explorer/diag/peer_gate_share"] <= 1.0
    assert 0.0 <= metrics["follower/diag/own_control_share"] <= 1.0
    assert metrics["follower/diag/switch_horizon"] >= 1
    assert "explorer/diag/reward/peer_value_shaping_abs_mean" in metrics
    assert "follower/diag/approx_kl" not in metrics  # the follower has no PPO term: no ratio to speak of


def test_recording_diagnostics_changes_no_result(monkeypatch):
    recorded = elf_trainer()
    for _ in range(2):
        update_group([recorded])[0]
    monkeypatch.setattr(diagnostics.UpdateStats, "minibatch", lambda self, *args: None)
    monkeypatch.setattr(trainer_module, "rollout_stats", lambda *args: {})
    silent = elf_trainer()
    for _ in range(2):
        metrics = update_group([silent])[0]
    assert not any("/diag/" in key for key in metrics)
    for name, network in recorded.networks.items():
        for (key, a), b in zip(network.state_dict().items(), silent.networks[name].state_dict().values()):
            assert torch.equal(a, b), f"{name}.{key} differs"
