"""Minibatches of a rollout: random samples for feed-forward networks, whole sequences for
recurrent ones (truncated backpropagation through time over `recurrence` steps).

Both yield flat row indices into the (T*N) rollout, so the loss terms read their records the same
way; `outputs` runs the network over those rows (for sequences: step by step from the memory
stored at collection, reset at episode starts).
"""

from __future__ import annotations

import torch

from igx.agents.rollout import Rollout


def flat(tensor: torch.Tensor) -> torch.Tensor:
    """(T, N, ...) -> (T*N, ...): row t*N + n."""
    return tensor.reshape(-1, *tensor.shape[2:])


def minibatch_records(rollout: Rollout, advantages: torch.Tensor, returns: torch.Tensor) -> dict[str, torch.Tensor]:
    """The (T, N) records a loss term reads besides the network's outputs, by MinibatchView field."""
    return {"actions": rollout.actions, "expert": rollout.expert, "old_log_prob": rollout.log_probs,
            "old_values": rollout.values, "advantages": advantages, "returns": returns,
            "controlled": rollout.controlled}


class FlatBatches:
    def __init__(self, count: int, size: int):
        self.count, self.size = count, size

    def index_sets(self, generator: torch.Generator):
        order = torch.randperm(self.count, generator=generator)
        for start in range(0, self.count - self.size + 1, self.size):
            yield order[start:start + self.size]

    def outputs(self, network, obs: dict[str, torch.Tensor], rows: torch.Tensor):
        return network.outputs({k: v[rows] for k, v in obs.items()})


class SequenceBatches:
    """Chunks of `recurrence` consecutive steps of one env; `size // recurrence` chunks a batch,
    run through the network's `sequence_features` (its memory step by step from the one stored at
    collection, reset at episode starts) and its heads."""

    def __init__(self, steps: int, envs: int, size: int, recurrence: int, memory: torch.Tensor,
                 starts: torch.Tensor):
        self.steps, self.envs, self.recurrence = steps, envs, recurrence
        self.chunks_per_batch = max(1, size // recurrence)
        self.memory = memory.reshape(steps * envs, -1)  # memory fed with obs_t (reset at starts)
        self.keep = (~starts.reshape(-1)).float().unsqueeze(1)
        self.chunk_starts = torch.tensor([t * envs + n for t in range(0, steps, recurrence) for n in range(envs)])

    def index_sets(self, generator: torch.Generator):
        order = self.chunk_starts[torch.randperm(len(self.chunk_starts), generator=generator)]
        offsets = torch.arange(self.recurrence).unsqueeze(1) * self.envs  # (R, 1): time-major rows
        for first in range(0, len(order) - self.chunks_per_batch + 1, self.chunks_per_batch):
            yield (order[first:first + self.chunks_per_batch].unsqueeze(0) + offsets).reshape(-1)

    def outputs(self, network, obs: dict[str, torch.Tensor], rows: torch.Tensor):
        return network.heads(self.features(network, obs, rows))

    def features(self, network, obs: dict[str, torch.Tensor], rows: torch.Tensor) -> torch.Tensor:
        """The network's trunk features on the sequences of `rows`, which its heads read."""
        first = rows[:len(rows) // self.recurrence]  # time-major: the sequences' first steps
        return network.sequence_features(obs["image"][rows], self.memory[first], self.keep[rows])


def make_batches(network, rollout, size: int, recurrence: int):
    if not getattr(network, "recurrent", False):
        return FlatBatches(rollout.num_samples, size)
    steps, envs = rollout.actions.shape
    return SequenceBatches(steps, envs, size, recurrence, rollout.memory, rollout.starts)
