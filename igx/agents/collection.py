"""The bookkeeping of a collection step, written once for every collection: the step's record,
the final observations of the episodes the time limit cut, and the running episode sums.

Everything here works on (S, N, ...) arrays: the env sets of S seeds, N envs each, one seed alone
being S = 1. The one loop that calls these pieces is `igx.agents.rollout.collect_rollouts`.
"""

from __future__ import annotations

import numpy as np
import torch

from igx.agents.sampling import log_softmax
from igx.agents.sections import section

Obs = dict[str, torch.Tensor]


def step_record(*, obs: Obs, memory: torch.Tensor | None, starts: torch.Tensor, logits: torch.Tensor,
                values: torch.Tensor, actions: torch.Tensor, controlled: torch.Tensor, next_values: torch.Tensor,
                reward: np.ndarray, terminated: np.ndarray, truncated: np.ndarray) -> dict:
    """One step's record, every entry (S, N, ...): what the step saw (the observation, the memory
    fed with it, whether it begins an episode), the collecting network's outputs on it, what the
    data policy did, what the env answered, and V(s_{t+1}) of the same episode (`next_values`)."""
    with section("log_prob"):
        log_probs = log_softmax(logits)  # once for the action taken and the expert's
        taken, expert = pick(log_probs, actions), pick(log_probs, obs["expert"].long())
    record = {"obs": obs, "starts": starts, "actions": actions, "log_probs": taken, "values": values,
              "next_values": next_values, "rewards": torch.from_numpy(reward.astype(np.float32)),
              "terminated": torch.from_numpy(terminated), "truncated": torch.from_numpy(truncated),
              "expert_log_prob": expert, "controlled": controlled}
    if memory is not None:
        record["memory"] = memory
    return record


def pick(log_probs: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
    """log pi(a | s) from log-probabilities (..., A) and actions (...), as sampling.log_prob."""
    return log_probs.gather(-1, actions.unsqueeze(-1)).squeeze(-1)


def truncated_finals(truncated: np.ndarray, final_obs: dict[str, np.ndarray]) -> list[tuple[int, torch.Tensor, Obs]]:
    """(seed, envs, their final observations) for each seed, in order, whose envs the time limit
    cut at this step: the observations whose values bootstrap the return where the episode was
    cut (the env has already reset those envs, so the next observation is another episode's)."""
    finals = []
    for seed in np.flatnonzero(truncated.any(axis=1)):
        cut = truncated[seed]
        final = {k: torch.from_numpy(np.ascontiguousarray(v[seed][cut])) for k, v in final_obs.items()}
        finals.append((int(seed), torch.from_numpy(np.flatnonzero(cut)), final))
    return finals


def reset_memory(memory: torch.Tensor | None, done: np.ndarray) -> torch.Tensor | None:
    """Memory (S, N, M) for the next observation: zero where that observation begins an episode."""
    if memory is None:
        return None
    return memory * torch.from_numpy(~done).float().unsqueeze(-1)


def memory_rows(memory: torch.Tensor | None, seed: int, envs: torch.Tensor) -> torch.Tensor | None:
    return None if memory is None else memory[seed, envs]


class EpisodeTracker:
    """Running returns and lengths of S x N envs (read from the collectors, written back at the
    end) and each seed's episodes finished during the collection."""

    def __init__(self, collectors: list):
        self.running_return = np.stack([c.running_return for c in collectors])
        self.running_length = np.stack([c.running_length for c in collectors])
        self.finished = [{"returns": [], "lengths": [], "successes": []} for _ in collectors]

    def track(self, reward: np.ndarray, done: np.ndarray, success: np.ndarray) -> None:
        self.running_return += reward
        self.running_length += 1
        for seed, env in zip(*np.nonzero(done)):  # row-major: each seed's envs in order, as alone
            mine = self.finished[seed]
            mine["returns"].append(float(self.running_return[seed, env]))
            mine["lengths"].append(int(self.running_length[seed, env]))
            mine["successes"].append(bool(success[seed, env]))
        self.running_return[done] = 0.0
        self.running_length[done] = 0

    def write_back(self, collectors: list) -> None:
        for seed, collector in enumerate(collectors):
            collector.running_return = self.running_return[seed].copy()
            collector.running_length = self.running_length[seed].copy()


def stack_rows(per_seed: list[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    """Per-seed dicts of (N, ...) arrays -> one dict of (S, N, ...) arrays."""
    return {key: np.stack([obs[key] for obs in per_seed]) for key in per_seed[0]}


def stack_steps(records: list[dict]) -> dict:
    """Per-step records (S, N, ...) -> (S, T, N, ...), "obs" a dict of them; stacked seed-major,
    so that every seed's slice is contiguous."""
    stacked = {key: torch.stack([r[key] for r in records], dim=1) for key in records[0] if key != "obs"}
    stacked["obs"] = {key: torch.stack([r["obs"][key] for r in records], dim=1) for key in records[0]["obs"]}
    return stacked


def seed_slice(stacked: dict, seed: int) -> dict:
    """Seed `seed`'s part of a dict of (S, ...) tensors (nested dicts included)."""
    return {k: seed_slice(v, seed) if isinstance(v, dict) else v[seed] for k, v in stacked.items()}
