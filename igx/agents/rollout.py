"""Collecting a (T, N) rollout from a vectorised environment under a stream's data policy."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch

from igx.agents.nets import ActorCritic
from igx.agents.sampling import log_prob, sample_actions


def to_tensors(obs: dict[str, np.ndarray]) -> dict[str, torch.Tensor]:
    return {key: torch.from_numpy(np.ascontiguousarray(value)) for key, value in obs.items()}


@dataclass
class Rollout:
    obs: dict[str, torch.Tensor]  # (T, N, ...)
    actions: torch.Tensor
    log_probs: torch.Tensor  # under the trained network, of the action actually taken
    values: torch.Tensor
    next_values: torch.Tensor  # V(s_{t+1}) of the same episode (final obs where truncated)
    env_rewards: torch.Tensor
    terminated: torch.Tensor
    truncated: torch.Tensor
    expert: torch.Tensor
    episode_returns: list[float] = field(default_factory=list)
    episode_lengths: list[int] = field(default_factory=list)
    episode_successes: list[bool] = field(default_factory=list)

    @property
    def num_samples(self) -> int:
        return int(self.actions.numel())


def choose_actions(data_policy: str, logits: torch.Tensor, obs: dict[str, torch.Tensor],
                   generator: torch.Generator) -> torch.Tensor:
    """The data policy decides who acts: the stream's learner, or the privileged expert."""
    policies = {
        "learner": lambda: sample_actions(logits, generator),
        "expert": lambda: obs["expert"].long(),
    }
    return policies[data_policy]()


class Collector:
    """Owns one vectorised env set and its current observation between rollouts."""

    def __init__(self, env, steps: int):
        self.env = env
        self.steps = steps
        self.obs = env.reset()
        n = env.num_envs
        self.running_return = np.zeros(n, dtype=np.float64)
        self.running_length = np.zeros(n, dtype=np.int64)

    @torch.no_grad()
    def collect(self, network: ActorCritic, data_policy: str, generator: torch.Generator) -> Rollout:
        records: dict[str, list] = {k: [] for k in ("obs", "actions", "log_probs", "values",
                                                    "next_values", "rewards", "terminated", "truncated")}
        finished: dict[str, list] = {"returns": [], "lengths": [], "successes": []}
        obs_t = to_tensors(self.obs)
        logits, values = network(obs_t)
        for _ in range(self.steps):
            actions = choose_actions(data_policy, logits, obs_t, generator)
            next_obs, reward, terminated, truncated, info = self.env.step(actions.numpy())
            next_obs_t = to_tensors(next_obs)
            next_logits, next_values = network(next_obs_t)
            bootstrap = next_values.clone()
            if truncated.any():
                bootstrap[torch.from_numpy(truncated)] = self.final_values(network, info, truncated)
            for key, value in (("obs", obs_t), ("actions", actions), ("log_probs", log_prob(logits, actions)),
                               ("values", values), ("next_values", bootstrap),
                               ("rewards", torch.from_numpy(reward.astype(np.float32))),
                               ("terminated", torch.from_numpy(terminated)),
                               ("truncated", torch.from_numpy(truncated))):
                records[key].append(value)
            self.track_episodes(reward, terminated | truncated, info, finished)
            obs_t, logits, values = next_obs_t, next_logits, next_values
            self.obs = next_obs
        stacked_obs = {k: torch.stack([o[k] for o in records["obs"]]) for k in obs_t}
        return Rollout(
            obs=stacked_obs,
            actions=torch.stack(records["actions"]),
            log_probs=torch.stack(records["log_probs"]),
            values=torch.stack(records["values"]),
            next_values=torch.stack(records["next_values"]),
            env_rewards=torch.stack(records["rewards"]),
            terminated=torch.stack(records["terminated"]),
            truncated=torch.stack(records["truncated"]),
            expert=stacked_obs["expert"].long(),
            episode_returns=finished["returns"],
            episode_lengths=finished["lengths"],
            episode_successes=finished["successes"],
        )

    @staticmethod
    def final_values(network: ActorCritic, info: dict, truncated: np.ndarray) -> torch.Tensor:
        final = {k: v[truncated] for k, v in info["final_obs"].items()}
        return network(to_tensors(final))[1]

    def track_episodes(self, reward, done, info, finished) -> None:
        self.running_return += reward
        self.running_length += 1
        for i in np.flatnonzero(done):
            finished["returns"].append(float(self.running_return[i]))
            finished["lengths"].append(int(self.running_length[i]))
            finished["successes"].append(bool(info["success"][i]))
        self.running_return[done] = 0.0
        self.running_length[done] = 0

    def state_dict(self) -> dict:
        return {
            "env": self.env.state_dict(),
            "obs": dict(self.obs),
            "running_return": self.running_return.copy(),
            "running_length": self.running_length.copy(),
        }

    def load_state_dict(self, state: dict) -> None:
        self.env.load_state_dict(state["env"])
        self.obs = {k: np.asarray(v) for k, v in state["obs"].items()}
        self.running_return = np.asarray(state["running_return"], dtype=np.float64).copy()
        self.running_length = np.asarray(state["running_length"], dtype=np.int64).copy()
