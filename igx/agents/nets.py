"""The learner's networks (docs/reference.md "Minigrid network", docs/decisions.md "ELF's networks").

Every network maps an observation dict of tensors to (policy logits, value). None of them reads
the privileged ``expert`` key: the learner sees only what the paper's agent sees.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from igx.agents import stacked

NUM_OBJECT_IDS = 11
NUM_COLOR_IDS = 6
EMBED_DIM = 16
VIEW_CELLS = 9


def head(width: int, out: int) -> nn.Sequential:
    return nn.Sequential(nn.Linear(width, width), nn.Tanh(), nn.Linear(width, out))


def init_normalized_rows(module: nn.Module) -> None:
    """The rl-starter init of the original: N(0, 1) weights, each output row scaled to unit norm.

    One initialisation for every algorithm, ELF included (the original skipped it for ELF):
    docs/decisions.md "One initialisation for every algorithm".
    """
    for layer in module.modules():
        if isinstance(layer, nn.Linear):
            with torch.no_grad():
                layer.weight.normal_(0.0, 1.0)
                layer.weight.div_(layer.weight.norm(dim=1, keepdim=True))
                layer.bias.zero_()


class ActorCritic(nn.Module):
    """Shared trunk, a policy head and a value head; feed-forward (no memory)."""

    recurrent = False
    stackable = True  # seeds of a group can learn in one stacked pass (igx.agents.stacked)

    def __init__(self, trunk_width: int, num_actions: int, aux_policy: bool = False):
        super().__init__()
        self.policy_head = head(trunk_width, num_actions)
        self.value_head = head(trunk_width, 1)
        # ADVISOR's auxiliary imitation head (same shape as the policy head, shared trunk)
        self.aux_policy_head = head(trunk_width, num_actions) if aux_policy else None

    def features(self, obs: dict[str, torch.Tensor]) -> torch.Tensor:
        raise NotImplementedError

    def forward(self, obs: dict[str, torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
        z = self.features(obs)
        return self.policy_head(z), self.value_head(z).squeeze(-1)

    def outputs(self, obs: dict[str, torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor | None]:
        """(logits, values, auxiliary logits or None) from one pass through the trunk."""
        z = self.features(obs)
        aux = self.aux_policy_head(z) if self.aux_policy_head is not None else None
        return self.policy_head(z), self.value_head(z).squeeze(-1), aux

    def policy_logits(self, obs: dict[str, torch.Tensor]) -> torch.Tensor:
        """The policy head alone: what acting without learning (evaluation) needs."""
        return self.policy_head(self.features(obs))

    def input_keys(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        """One int64 per row that is equal exactly where the rows' inputs to the network are:
        rows with equal keys get equal outputs, so a batch can be computed once per distinct key."""
        raise NotImplementedError

    def stacked_features(self, params: stacked.Params, obs: dict[str, torch.Tensor]) -> torch.Tensor:
        raise NotImplementedError

    def stacked_outputs(self, params: stacked.Params, obs: dict[str, torch.Tensor]):
        """`outputs` for S seeds at once: stacked parameters (S, ...), observations (S, B, ...)."""
        z = self.stacked_features(params, obs)
        aux = stacked.apply(self.aux_policy_head, params, "aux_policy_head.", z) if self.aux_policy_head is not None else None
        policy = stacked.apply(self.policy_head, params, "policy_head.", z)
        return policy, stacked.apply(self.value_head, params, "value_head.", z).squeeze(-1), aux

    def initial_memory(self, batch: int) -> None:
        return None

    def step(self, obs: dict[str, torch.Tensor], memory=None):
        """The recurrent interface for a network without memory: (logits, values, aux, None)."""
        return (*self.outputs(obs), None)


class MinigridActorCritic(ActorCritic):
    """The paper's Minigrid model: 3x3 view embeddings + the remembered colour tiled over all cells.

    object and colour embeddings are summed per cell (x-major cell order), the remembered colour's
    own embedding is added to all 9 cells, then ReLU -> 144 -> 256 -> 256 (ReLU each), tanh heads.
    236,920 parameters at width 256, as the original.
    """

    def __init__(self, num_actions: int, hidden_size: int = 256, aux_policy: bool = False):
        super().__init__(hidden_size, num_actions, aux_policy)
        self.object_embedding = nn.Embedding(NUM_OBJECT_IDS, EMBED_DIM)
        self.color_embedding = nn.Embedding(NUM_COLOR_IDS, EMBED_DIM)
        self.memory_embedding = nn.Embedding(NUM_COLOR_IDS, EMBED_DIM)
        self.trunk = nn.Sequential(
            nn.ReLU(),
            nn.Linear(VIEW_CELLS * EMBED_DIM, hidden_size),
            nn.ReLU(),
            nn.Linear(hidden_size, hidden_size),
            nn.ReLU(),
        )
        init_normalized_rows(self)
        stacked.lay_out_for_stacking(self)

    def features(self, obs: dict[str, torch.Tensor]) -> torch.Tensor:
        image = obs["image"].long()  # (B, view_x, view_y, channel)
        batch = image.shape[0]
        cells = self.object_embedding(image[..., 0]) + self.color_embedding(image[..., 1])
        cells = cells.reshape(batch, VIEW_CELLS, EMBED_DIM)  # x-major: cell = 3x + y
        cells = cells + self.memory_embedding(obs["observed_color"].long()).unsqueeze(1)
        return self.trunk(cells.reshape(batch, VIEW_CELLS * EMBED_DIM))

    def input_keys(self, obs):
        """The view's object and colour ids (the state channel is not read) and the remembered
        colour, as digits of one number: 66^9 * 6 < 2^63."""
        image = obs["image"].astype(np.int64)
        cells = (image[..., 0] * NUM_COLOR_IDS + image[..., 1]).reshape(len(image), VIEW_CELLS)
        base = NUM_OBJECT_IDS * NUM_COLOR_IDS
        return cells @ base ** np.arange(VIEW_CELLS, dtype=np.int64) + obs["observed_color"].astype(np.int64) * base ** VIEW_CELLS

    def stacked_features(self, params, obs):
        image = obs["image"].long()  # (S, B, view_x, view_y, channel)
        seeds, batch = image.shape[:2]
        cells = stacked.embed(params, "object_embedding", image[..., 0]) + stacked.embed(params, "color_embedding", image[..., 1])
        cells = cells.reshape(seeds, batch, VIEW_CELLS, EMBED_DIM)
        cells = cells + stacked.embed(params, "memory_embedding", obs["observed_color"].long()).unsqueeze(2)
        return stacked.apply(self.trunk, params, "trunk.", cells.reshape(seeds, batch, VIEW_CELLS * EMBED_DIM))


class GraphActorCritic(ActorCritic):
    """Tabular learner for the Section 4 examples: a joint one-hot of (node, knowledge)."""

    KNOWLEDGE_VALUES = 3  # 0, 1, or 2 = unknown

    def __init__(self, num_actions: int, num_nodes: int, hidden_size: int = 64, aux_policy: bool = False):
        super().__init__(hidden_size, num_actions, aux_policy)
        self.num_inputs = num_nodes * self.KNOWLEDGE_VALUES
        self.trunk = nn.Sequential(
            nn.Linear(self.num_inputs, hidden_size),
            nn.ReLU(),
            nn.Linear(hidden_size, hidden_size),
            nn.ReLU(),
        )
        init_normalized_rows(self)
        stacked.lay_out_for_stacking(self)

    def one_hot(self, obs: dict[str, torch.Tensor]) -> torch.Tensor:
        joint = obs["node"].long() * self.KNOWLEDGE_VALUES + obs["knowledge"].long()
        return nn.functional.one_hot(joint, self.num_inputs).float()

    def features(self, obs: dict[str, torch.Tensor]) -> torch.Tensor:
        return self.trunk(self.one_hot(obs))

    def input_keys(self, obs):
        return obs["node"].astype(np.int64) * self.KNOWLEDGE_VALUES + obs["knowledge"].astype(np.int64)

    def stacked_features(self, params, obs):
        return stacked.apply(self.trunk, params, "trunk.", self.one_hot(obs))


def build_network(family: str, num_actions: int, hidden_size: int, env, aux_policy: bool = False,
                  trunk=None) -> ActorCritic:
    """The network of an environment family, sized from the env (graph: its node count).

    `trunk` shares a recurrent trunk between networks (ViZDoom ELF); None builds a new one.
    """
    from igx.agents.recurrent import RecurrentActorCritic

    builders = {
        "minigrid": lambda: MinigridActorCritic(num_actions, hidden_size, aux_policy),
        "graph": lambda: GraphActorCritic(num_actions, int(env.num_nodes), hidden_size, aux_policy),
        "vizdoom": lambda: RecurrentActorCritic(num_actions, trunk, aux_policy),
    }
    if family not in builders:
        raise KeyError(f"no network for environment family {family!r}")
    return builders[family]()
