"""Checkpoint payload encoding and the paper's network."""

import io

import numpy as np
import torch

from igx.agents.nets import GraphActorCritic, MinigridActorCritic
from igx.agents.state import decode, encode


def test_encoded_state_survives_weights_only_load():
    rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence([3, 0, 1])))
    rng.random(5)
    state = {"rng": rng.bit_generator.state, "grid": np.arange(12, dtype=np.uint8).reshape(3, 4),
             "u64": np.array([2**64 - 1, 5], dtype=np.uint64), "flags": np.array([True, False]),
             "nested": [1, 2.5, "x", {"k": np.float32(1.5)}]}
    buffer = io.BytesIO()
    torch.save(encode(state), buffer)
    restored = decode(torch.load(io.BytesIO(buffer.getvalue()), weights_only=True))
    assert restored["rng"] == rng.bit_generator.state
    assert restored["grid"].dtype == np.uint8 and np.array_equal(restored["grid"], state["grid"])
    assert restored["u64"].dtype == np.uint64 and restored["u64"].tolist() == [2**64 - 1, 5]
    assert restored["flags"].tolist() == [True, False]
    assert restored["nested"] == [1, 2.5, "x", {"k": 1.5}]
    twin = np.random.Generator(np.random.PCG64())
    twin.bit_generator.state = restored["rng"]
    assert twin.random() == rng.random()


def minigrid_obs(batch=5, seed=0):
    g = torch.Generator().manual_seed(seed)
    image = torch.stack([torch.randint(0, 11, (batch, 3, 3), generator=g), torch.randint(0, 6, (batch, 3, 3), generator=g),
                         torch.zeros(batch, 3, 3, dtype=torch.long)], dim=-1).to(torch.uint8)
    return {"image": image, "observed_color": torch.randint(0, 6, (batch,), generator=g),
            "expert": torch.randint(0, 7, (batch,), generator=g), "step": torch.zeros(batch, dtype=torch.long)}


def test_minigrid_network_has_the_original_parameter_count():
    assert sum(p.numel() for p in MinigridActorCritic(7, 256).parameters()) == 236_920


def test_minigrid_network_never_reads_the_expert_label():
    net = MinigridActorCritic(7, 256)
    obs = minigrid_obs()
    logits, values = net(obs)
    permuted = dict(obs, expert=obs["expert"].flip(0) + 1)
    logits2, values2 = net(permuted)
    assert torch.equal(logits, logits2) and torch.equal(values, values2)
    changed = dict(obs, observed_color=(obs["observed_color"] + 1) % 6)
    assert not torch.equal(net(changed)[0], logits)  # it does read what the agent sees


def test_graph_network_reads_node_and_knowledge_only():
    net = GraphActorCritic(3, num_nodes=6, hidden_size=64)
    obs = {"node": torch.tensor([0, 1, 2]), "knowledge": torch.tensor([2, 0, 1]), "expert": torch.tensor([0, 1, 2]),
           "step": torch.tensor([0, 1, 2])}
    logits, _ = net(obs)
    assert logits.shape == (3, 3)
    assert torch.equal(net(dict(obs, expert=torch.tensor([2, 2, 2]), step=torch.tensor([9, 9, 9])))[0], logits)


def test_normalised_row_init():
    net = MinigridActorCritic(7, 256)
    weight = net.trunk[1].weight
    assert torch.allclose(weight.norm(dim=1), torch.ones(weight.shape[0]), atol=1e-5)
    assert torch.count_nonzero(net.trunk[1].bias) == 0
