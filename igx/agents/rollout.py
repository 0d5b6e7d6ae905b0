"""Collecting a (T, N) rollout from a vectorised environment under a stream's data policy."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch

from igx.agents.nets import ActorCritic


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
    expert_log_prob: torch.Tensor  # log pi(a_E | s_t) under the collecting network
    controlled: torch.Tensor  # True where the stream's own network chose the action
    last_obs: dict[str, torch.Tensor]  # s_T, the observation after the last step
    truncations: list[tuple[int, torch.Tensor, dict[str, torch.Tensor]]]  # (t, envs, final obs)
    starts: torch.Tensor | None = None  # True where obs_t begins an episode
    memory: torch.Tensor | None = None  # recurrent nets: (T, N, M) memory fed with obs_t
    first_memory: torch.Tensor | None = None  # memory fed with obs_0
    episode_returns: list[float] = field(default_factory=list)
    episode_lengths: list[int] = field(default_factory=list)
    episode_successes: list[bool] = field(default_factory=list)

    @property
    def num_samples(self) -> int:
        return int(self.actions.numel())


@torch.no_grad()
def state_values(network: ActorCritic, rollout: Rollout) -> tuple[torch.Tensor, torch.Tensor]:
    """(V(s_t), V(s_{t+1})) of `network` along the rollout, final observations where truncated."""
    if getattr(network, "recurrent", False):
        return recurrent_state_values(network, rollout)
    steps, n = rollout.actions.shape
    stacked = {k: torch.cat([v, rollout.last_obs[k].unsqueeze(0)]).reshape(-1, *v.shape[2:])
               for k, v in rollout.obs.items()}
    values = network(stacked)[1].reshape(steps + 1, n)
    following = values[1:].clone()
    for t, envs, final in rollout.truncations:
        following[t, envs] = network(final)[1]
    return values[:-1], following


def recurrent_state_values(network, rollout: Rollout) -> tuple[torch.Tensor, torch.Tensor]:
    """The same along time with the memory: each value reads the memory before its own step."""
    steps, n = rollout.actions.shape
    finals = {t: (envs, final) for t, envs, final in rollout.truncations}
    memory, current, following = rollout.first_memory, [], torch.zeros(steps, n)
    for t in range(steps):
        obs = {k: v[t] for k, v in rollout.obs.items()}
        memory = memory * (~rollout.starts[t]).float().unsqueeze(1)
        _, values, _, memory = network.step(obs, memory)
        current.append(values)
        if t in finals:
            envs, final = finals[t]
            following[t, envs] = network.step(final, memory[envs])[1]
    current = torch.stack(current)
    last_start = rollout.terminated[-1] | rollout.truncated[-1]
    _, last_values, _, _ = network.step(rollout.last_obs, memory * (~last_start).float().unsqueeze(1))
    shifted = torch.cat([current[1:], last_values.unsqueeze(0)])  # V(obs_{t+1}) within the episode
    return current, torch.where(rollout.truncated, following, shifted)


STEP_RECORDS = ("obs", "actions", "log_probs", "values", "next_values", "rewards", "terminated",
                "truncated", "expert_log_prob", "controlled", "starts", "memory")


@dataclass
class Forward:
    """What a collection asks for: the trainer's network named `network` (a `Stream.network`) on
    `obs` (with its memory, if any).

    The answer is (logits, values, auxiliary logits or None, memory after the step or None).
    Collections ask instead of calling the network so that a group's seeds can be answered
    together, in one stacked pass (`igx.agents.group`).
    """

    network: str
    obs: dict[str, torch.Tensor]
    memory: torch.Tensor | None


@dataclass
class EnvStep:
    """What a collection asks for between its forwards: its env set stepped with `actions`
    (answered with the env's (obs, reward, terminated, truncated, info)); a group's env sets can
    then be stepped as one."""

    env: object
    actions: np.ndarray


class Collector:
    """Owns one vectorised env set, its current observation and the stream's data policy."""

    def __init__(self, env, steps: int, policy, memory: torch.Tensor | None = None):
        self.env = env
        self.steps = steps
        self.policy = policy
        self.obs = env.reset()
        n = env.num_envs
        self.running_return = np.zeros(n, dtype=np.float64)
        self.running_length = np.zeros(n, dtype=np.int64)
        self.starts = torch.ones(n, dtype=torch.bool)  # does the current observation begin an episode?
        self.memory = memory  # recurrent nets: memory fed with the current observation

    @torch.no_grad()
    def collection(self, network: str, generator: torch.Generator):
        """The rollout as a coroutine: yields Forward and EnvStep requests, is sent their answers,
        returns the Rollout (driven by `igx.agents.group.collect_group`)."""
        records: dict[str, list] = {k: [] for k in STEP_RECORDS}
        finished: dict[str, list] = {"returns": [], "lengths": [], "successes": []}
        truncations = []
        first_memory = self.memory
        obs_t = to_tensors(self.obs)
        logits, values, _, memory_after = yield Forward(network, obs_t, self.memory)
        for t in range(self.steps):
            peer_logits = None
            if self.policy.peer_network is not None:  # recurrent: the trunk (and memory) is shared
                peer_logits = (yield Forward(self.policy.peer_network, obs_t, self.memory))[0]
            actions, controlled = self.policy.act(obs_t, logits, generator, peer_logits)
            next_obs, reward, terminated, truncated, info = yield EnvStep(self.env, actions.numpy())
            done = terminated | truncated
            next_obs_t = to_tensors(next_obs)
            next_memory = reset_memory(memory_after, done)
            next_logits, next_values, _, next_memory_after = yield Forward(network, next_obs_t, next_memory)
            bootstrap = next_values.clone()
            if truncated.any():
                envs = torch.from_numpy(np.flatnonzero(truncated))
                final = {k: torch.from_numpy(np.ascontiguousarray(v[truncated])) for k, v in info["final_obs"].items()}
                bootstrap[envs] = (yield Forward(network, final, select(memory_after, envs)))[1]
                truncations.append((t, envs, final))
            log_probs = torch.log_softmax(logits, dim=-1)  # once for the action taken and the expert's
            step = {"obs": obs_t, "actions": actions, "log_probs": pick(log_probs, actions), "values": values,
                    "next_values": bootstrap, "rewards": torch.from_numpy(reward.astype(np.float32)),
                    "terminated": torch.from_numpy(terminated), "truncated": torch.from_numpy(truncated),
                    "expert_log_prob": pick(log_probs, obs_t["expert"].long()), "controlled": controlled,
                    "starts": self.starts, "memory": self.memory}
            for key, value in step.items():
                records[key].append(value)
            self.track_episodes(reward, done, info, finished)
            self.policy.episodes_ended(done, generator)
            obs_t, logits, values, memory_after = next_obs_t, next_logits, next_values, next_memory_after
            self.obs, self.memory, self.starts = next_obs, next_memory, torch.from_numpy(done)
        return self.assemble(records, obs_t, truncations, finished, first_memory)

    def assemble(self, records, last_obs, truncations, finished, first_memory) -> Rollout:
        stacked = {k: torch.stack(v) for k, v in records.items() if k not in ("obs", "memory")}
        stacked["obs"] = {k: torch.stack([o[k] for o in records["obs"]]) for k in last_obs}
        stacked["memory"] = torch.stack(records["memory"]) if first_memory is not None else None
        return build_rollout(stacked, last_obs, truncations, finished, first_memory)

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
            "policy": self.policy.state_dict(),
            "starts": self.starts.clone(),
            "memory": self.memory.clone() if self.memory is not None else None,
        }

    def load_state_dict(self, state: dict) -> None:
        self.env.load_state_dict(state["env"])
        self.obs = {k: np.asarray(v) for k, v in state["obs"].items()}
        self.running_return = np.asarray(state["running_return"], dtype=np.float64).copy()
        self.running_length = np.asarray(state["running_length"], dtype=np.int64).copy()
        self.policy.load_state_dict(state.get("policy", {}))
        self.starts = state["starts"].clone()
        self.memory = state["memory"].clone() if state["memory"] is not None else None


def build_rollout(stacked: dict, last_obs, truncations, finished, first_memory=None) -> Rollout:
    """A Rollout from the step records stacked along time ((T, N, ...); "obs" a dict of them)."""
    return Rollout(
        obs=stacked["obs"], actions=stacked["actions"], log_probs=stacked["log_probs"], values=stacked["values"],
        next_values=stacked["next_values"], env_rewards=stacked["rewards"], terminated=stacked["terminated"],
        truncated=stacked["truncated"], expert=stacked["obs"]["expert"].long(),
        expert_log_prob=stacked["expert_log_prob"], controlled=stacked["controlled"], last_obs=last_obs,
        truncations=truncations, starts=stacked["starts"], memory=stacked.get("memory"), first_memory=first_memory,
        episode_returns=finished["returns"], episode_lengths=finished["lengths"],
        episode_successes=finished["successes"],
    )


def pick(log_probs: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
    """log pi(a | s) from log-probabilities (N, A) and actions (N,), as sampling.log_prob."""
    return log_probs.gather(-1, actions.unsqueeze(-1)).squeeze(-1)


def reset_memory(memory: torch.Tensor | None, done: np.ndarray) -> torch.Tensor | None:
    """Memory for the next observation: zero where that observation begins a new episode."""
    if memory is None:
        return None
    return memory * torch.from_numpy(~done).float().unsqueeze(1)


def select(memory: torch.Tensor | None, rows: torch.Tensor) -> torch.Tensor | None:
    return None if memory is None else memory[rows]
