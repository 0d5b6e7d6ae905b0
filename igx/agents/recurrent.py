"""The ViZDoom network (docs/reference.md "ViZDoom network"): a conv encoder, an LSTM memory, MLP heads.

Input (B, 1, 84, 84) grayscale; conv 32/8/4, 64/4/2, 64/3/1 -> fc 512 -> LSTMCell(512) -> heads
Linear-ReLU-Linear-ReLU-Linear (512 wide). The memory is [h, c] (B, 1024), zeroed at episode
starts. ELF's follower and explorer share the trunk (encoder and LSTM) with their own heads, as in
the original, so one memory per environment serves both. PyTorch's default initialisation, as the
original's ViZDoom models.
"""

from __future__ import annotations

import torch
from torch import nn

from igx.agents.sequence_lstm import lstm_sequence, packed_products_available

FEATURES = 512
# images a batched encoder pass takes at once: a minibatch's (256 rows) in one, a whole rollout's
# value pass (129 x 16 images) in chunks, whose activations (about 50 KiB an image in fp32, and
# their ReLUs beside them) would otherwise be a worker's peak memory
ENCODER_ROWS = 256


def mlp_head(out: int) -> nn.Sequential:
    return nn.Sequential(nn.Linear(FEATURES, FEATURES), nn.ReLU(), nn.Linear(FEATURES, FEATURES), nn.ReLU(),
                         nn.Linear(FEATURES, out))


class VizdoomTrunk(nn.Module):
    def __init__(self):
        super().__init__()
        self.encoder = nn.Sequential(
            nn.Conv2d(1, 32, 8, stride=4), nn.ReLU(),
            nn.Conv2d(32, 64, 4, stride=2), nn.ReLU(),
            nn.Conv2d(64, 64, 3, stride=1), nn.ReLU(),
            nn.Flatten(), nn.Linear(64 * 7 * 7, FEATURES), nn.ReLU(),
        )
        self.memory_cell = nn.LSTMCell(FEATURES, FEATURES)

    def forward(self, image: torch.Tensor, memory: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return self.recur(self.encode(image), memory)

    def encode(self, image: torch.Tensor) -> torch.Tensor:
        """The encoder alone, (B, 1, 84, 84) -> (B, FEATURES): it has no memory, so the images of
        a whole sequence batch can pass it at once."""
        return self.encoder(image.float() / 255.0)

    def recur(self, encoded: torch.Tensor, memory: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """One LSTM step: (features, memory after the step)."""
        h, c = self.memory_cell(encoded, (memory[:, :FEATURES], memory[:, FEATURES:]))
        return h, torch.cat([h, c], dim=1)


class RecurrentActorCritic(nn.Module):
    """Heads over a (possibly shared) recurrent trunk; `step` carries the memory."""

    recurrent = True
    stackable = False  # sequences with memory learn one seed at a time
    # updates and value passes run the encoder once over all of a batch's steps, the LSTM step by
    # step (`encode_steps`); off only to measure what that buys (igx bench --vizdoom)
    batched_encoder = True
    # updates run the LSTM over a sequence batch with one product per weight gradient
    # (`igx.agents.sequence_lstm`); off, the LSTMCell step by step (igx bench --vizdoom's A/B)
    sequence_lstm = True
    # the sequence LSTM's recurrent product with W_hh packed once a minibatch (oneDNN, where torch
    # has it: `igx.agents.sequence_lstm`); off, MKL's product a step (igx bench's A/B)
    packed_recurrence = packed_products_available()
    # where ELF's follower and explorer share the trunk (`shares_trunk`), one trunk pass serves
    # both: the explorer's minibatches read the follower's outputs from their own pass, the
    # follower's collection the explorer's logits from its step; off, each network's own trunk
    # pass (igx bench's A/B)
    shared_trunk_features = True
    memory_size = 2 * FEATURES

    def __init__(self, num_actions: int, trunk: VizdoomTrunk | None = None, aux_policy: bool = False):
        super().__init__()
        self.trunk = trunk if trunk is not None else VizdoomTrunk()
        self.policy_head = mlp_head(num_actions)
        self.value_head = mlp_head(1)
        self.aux_policy_head = mlp_head(num_actions) if aux_policy else None

    def initial_memory(self, batch: int) -> torch.Tensor:
        return torch.zeros(batch, self.memory_size)

    def step(self, obs: dict[str, torch.Tensor], memory: torch.Tensor):
        """(logits, values, aux logits or None, memory after this observation)."""
        features, memory = self.trunk(obs["image"], memory)
        return (*self.heads(features), memory)

    def heads(self, features: torch.Tensor):
        """(logits, values, aux logits or None) of the trunk's features (B, FEATURES)."""
        aux = self.aux_policy_head(features) if self.aux_policy_head is not None else None
        return self.policy_head(features), self.value_head(features).squeeze(-1), aux

    def encode_steps(self, images: torch.Tensor) -> torch.Tensor:
        """The encoder over R steps of C images (R, C, ...) -> (R, C, FEATURES): in passes of at
        most ENCODER_ROWS images (`batched_encoder`), or step by step (what igx bench compares
        it with)."""
        steps, count = images.shape[:2]
        if not self.batched_encoder:
            return torch.stack([self.trunk.encode(step) for step in images])
        flat = images.reshape(steps * count, *images.shape[2:])
        return torch.cat([self.trunk.encode(part) for part in flat.split(ENCODER_ROWS)]).reshape(steps, count, -1)

    def sequence_features(self, images: torch.Tensor, memory: torch.Tensor, keep: torch.Tensor) -> torch.Tensor:
        """The trunk's features (R*C, FEATURES) over R steps of C sequences, time-major rows: the
        encoder (`encode_steps`) over all R*C images, the LSTM step by step from `memory` (C, M),
        which `keep` (R*C, 1) zeroes where a step begins an episode, its weight gradients one
        product each (`sequence_lstm`). With `heads`, the same function as R calls of `step`, in
        far fewer and larger products."""
        steps, count = keep.shape[0] // memory.shape[0], memory.shape[0]
        encoded = self.encode_steps(images.reshape(steps, count, *images.shape[1:]))
        if self.sequence_lstm:
            features, _ = lstm_sequence(self.trunk.memory_cell, encoded, memory, keep.reshape(steps, count, 1),
                                        packed=self.packed_recurrence)
            return features.reshape(steps * count, -1)
        features = []
        for j in range(steps):
            if j:
                memory = memory * keep.reshape(steps, count, 1)[j]
            h, memory = self.trunk.recur(encoded[j], memory)
            features.append(h)
        return torch.cat(features)


def shares_trunk(network, peer) -> bool:
    """Whether `peer` reads `network`'s own trunk (ViZDoom ELF's follower and explorer, as the
    original) and the lever is on: the trunk's features on an input are one computation for both."""
    return getattr(network, "shared_trunk_features", False) and getattr(peer, "trunk", None) is network.trunk


def step_with_peer(network, peer, obs: dict[str, torch.Tensor], memory: torch.Tensor | None):
    """`network.step` on `obs` with `memory`, and the logits of `peer` (or None) on the same:
    (logits, values, aux or None, memory after, the peer's logits or None). Where the peer reads
    the network's trunk (`shares_trunk`), one trunk step serves both: the same features."""
    if peer is None:
        return (*network.step(obs, memory), None)
    if shares_trunk(network, peer):
        features, memory_after = network.trunk(obs["image"], memory)
        return (*network.heads(features), memory_after, peer.heads(features)[0])
    return (*network.step(obs, memory), peer.step(obs, memory)[0])
