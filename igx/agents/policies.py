"""Data policies: who acts in a stream's environments while it collects.

`learner`: the stream's own network samples. `expert`: the privileged expert's action (Teacher
Distill). `switch`: ELF's follower dataset: the explorer (the peer network) acts until a switching
time drawn uniformly from {0..H-1} for each episode, then the follower acts to the end, where H is
the mean length of the last 16 explorer episodes (max_steps until one has finished).
"""

from __future__ import annotations

from collections import deque

import numpy as np
import torch

from igx.agents.sampling import sample_stacked

# H is the mean length of the last 16 explorer episodes finished (docs/decisions.md "ELF's switching horizon")
HORIZON_EPISODES = 16


class LearnerPolicy:
    peer_network: str | None = None  # the network whose logits `act` also needs (ELF's explorer)

    def act(self, obs: dict[str, torch.Tensor], logits: torch.Tensor, generator: torch.Generator,
            peer_logits: torch.Tensor | None = None):
        """(actions, controlled) from the stream's own logits (and the peer's, where it needs them)."""
        actions, controlled = type(self).act_stacked([self], {k: v.unsqueeze(0) for k, v in obs.items()},
                                                   logits.unsqueeze(0), [generator],
                                                   None if peer_logits is None else peer_logits.unsqueeze(0))
        return actions[0], controlled[0]

    @staticmethod
    def act_stacked(policies: list, obs: dict[str, torch.Tensor], logits: torch.Tensor,
                    generators: list[torch.Generator], peer_logits: torch.Tensor | None = None):
        """`act` for S seeds' policies of this type at once: (S, N, ...) in, (S, N) out."""
        return sample_stacked(logits, generators), torch.ones(logits.shape[:2], dtype=torch.bool)

    def episodes_ended(self, done: np.ndarray, generator: torch.Generator) -> None:
        pass

    def observe_peer_episodes(self, lengths: list[int]) -> None:
        pass

    def state_dict(self) -> dict:
        return {}

    def load_state_dict(self, state: dict) -> None:
        pass


class ExpertPolicy(LearnerPolicy):
    @staticmethod
    def act_stacked(policies, obs, logits, generators, peer_logits=None):
        actions = obs["expert"].long()
        return actions, torch.zeros_like(actions, dtype=torch.bool)


class SwitchPolicy(LearnerPolicy):
    """ELF's switching policy; `peer_network` names the explorer network, `controlled` marks follower steps."""

    def __init__(self, peer_network: str, num_envs: int, max_steps: int, generator: torch.Generator):
        self.peer_network = peer_network
        self.max_steps = max_steps
        self.recent_lengths: deque[int] = deque(maxlen=HORIZON_EPISODES)
        self.switch_at = torch.zeros(num_envs, dtype=torch.long)
        self.draw(np.ones(num_envs, dtype=bool), generator)

    @property
    def horizon(self) -> int:
        if not self.recent_lengths:
            return self.max_steps
        return max(1, int(round(float(np.mean(self.recent_lengths)))))

    def draw(self, envs: np.ndarray, generator: torch.Generator) -> None:
        rows = torch.from_numpy(np.flatnonzero(envs))
        if len(rows):
            self.switch_at[rows] = torch.randint(0, self.horizon, (len(rows),), generator=generator)

    @staticmethod
    def act_stacked(policies, obs, logits, generators, peer_logits=None):
        switch_at = torch.stack([policy.switch_at for policy in policies])
        controlled = obs["step"].long() >= switch_at
        mixed = torch.where(controlled.unsqueeze(-1), logits, peer_logits)
        return sample_stacked(mixed, generators), controlled

    def episodes_ended(self, done, generator):
        self.draw(done, generator)

    def observe_peer_episodes(self, lengths):
        self.recent_lengths.extend(lengths)

    def state_dict(self) -> dict:
        return {"switch_at": self.switch_at.clone(), "recent_lengths": list(self.recent_lengths)}

    def load_state_dict(self, state: dict) -> None:
        self.switch_at = state["switch_at"].clone()
        self.recent_lengths = deque(state["recent_lengths"], maxlen=HORIZON_EPISODES)


def build_policy(name: str, *, peer: str | None, num_envs: int, max_steps: int, generator: torch.Generator):
    builders = {
        "learner": lambda: LearnerPolicy(),
        "expert": lambda: ExpertPolicy(),
        "switch": lambda: SwitchPolicy(peer, num_envs, max_steps, generator),
    }
    return builders[name]()
