"""Collecting a (T, N) rollout from a vectorised environment under a stream's data policy.

`collect_rollouts` is the one collection loop, for S seeds in lockstep (its step's bookkeeping:
`igx.agents.collection`); it asks for the networks' outputs and the env steps, so that the same
loop serves a group's feed-forward networks in one stacked pass (`igx.agents.group_rollout`) and a
recurrent network one seed at a time, with its memory (`Collector.collection`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch

from igx.agents.collection import (EpisodeTracker, memory_rows, reset_memory, seed_slice, stack_rows, stack_steps,
                                   step_record, truncated_finals)
from igx.agents.nets import ActorCritic
from igx.agents.sections import section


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
    """The same along time with the memory: each value reads the memory before its own step. The
    encoder (`encode_steps`) and the heads run over all steps' observations at once, only the LSTM
    step by step; a truncated step's final observation is valued from the memory after its step."""
    steps, n = rollout.actions.shape
    finals = {t: (envs, final) for t, envs, final in rollout.truncations}
    encoded = network.encode_steps(torch.cat([rollout.obs["image"], rollout.last_obs["image"].unsqueeze(0)]))
    memory, features, following = rollout.first_memory, [], torch.zeros(steps, n)
    for t in range(steps):
        memory = memory * (~rollout.starts[t]).float().unsqueeze(1)
        h, memory = network.trunk.recur(encoded[t], memory)
        features.append(h)
        if t in finals:
            envs, final = finals[t]
            following[t, envs] = network.step(final, memory[envs])[1]
    last_start = rollout.terminated[-1] | rollout.truncated[-1]
    features.append(network.trunk.recur(encoded[steps], memory * (~last_start).float().unsqueeze(1))[0])
    values = network.heads(torch.cat(features))[1].reshape(steps + 1, n)
    return values[:-1], torch.where(rollout.truncated, following, values[1:])


@dataclass
class Forward:
    """What a collection coroutine asks for: the trainer's network named `network` (a
    `Stream.network`) on `obs` (N, ...) (with its memory, if any), and the network named `peer`
    on the same, if any.

    The answer is (logits, values, auxiliary logits or None, memory after the step or None, the
    peer's logits or None). Collections ask instead of calling the network so that a group's seeds
    can be answered together (`igx.agents.group`).
    """

    network: str
    obs: dict[str, torch.Tensor]
    memory: torch.Tensor | None
    peer: str | None = None


@dataclass
class EnvStep:
    """What a collection coroutine asks for between its forwards: its env set stepped with
    `actions` (answered with the env's (obs, reward, terminated, truncated, info)); a group's env
    sets can then be stepped as one."""

    env: object
    actions: np.ndarray


@dataclass
class ForwardAll:
    """The collection loop's request: every seed's network `network` on its rows of `obs` (S, N, ...),
    with its memory (S, N, M) or None, and the network `peer` on the same if any (asked together:
    networks that share a trunk take one trunk step); answered (logits (S, N, A), values (S, N),
    memory after or None, the peer's logits (S, N, A) or None)."""

    network: str
    obs: dict[str, torch.Tensor]
    memory: torch.Tensor | None
    peer: str | None = None


@dataclass
class ForwardOne:
    """The collection loop's request: seed `seed`'s network alone on (B, ...) rows (the final
    observations of its truncated envs), with their memory (B, M) or None; answered with values (B,)."""

    seed: int
    network: str
    obs: dict[str, torch.Tensor]
    memory: torch.Tensor | None


@dataclass
class StepEnvs:
    """The collection loop's request: every seed's env set stepped with its row of `actions` (S, N);
    answered (obs, reward, terminated, truncated, info), all (S, N, ...)."""

    actions: np.ndarray


@torch.no_grad()
def collect_rollouts(collectors: list["Collector"], network: str, generators: list[torch.Generator]):
    """The one collection loop: each collector's rollout of `steps` steps of its env set under its
    data policy, the S seeds in lockstep. A generator: it yields ForwardAll, ForwardOne and
    StepEnvs requests, is sent their answers and returns the Rollouts. Two drivers answer it: a
    group's stacked pass for feed-forward networks (`group_rollout.collect_stacked`) and a seed's
    own coroutine, with its memory, for recurrent ones (`Collector.collection`, S = 1). Only
    what draws randomness is per seed, in the order a seed draws alone: its action uniforms, then
    its data policy's episode draws."""
    policies = [c.policy for c in collectors]
    act, peer = type(policies[0]).act_stacked, policies[0].peer_network
    episodes, truncations, records = EpisodeTracker(collectors), [[] for _ in collectors], []
    first_memory = [c.memory for c in collectors]
    memory = torch.stack(first_memory) if first_memory[0] is not None else None  # fed with obs_t
    obs, starts = stack_rows([c.obs for c in collectors]), torch.stack([c.starts for c in collectors])
    with section("to_tensors"):
        obs_t = to_tensors(obs)
    logits, values, memory_after, peer_logits = yield ForwardAll(network, obs_t, memory, peer)
    steps = collectors[0].steps
    for t in range(steps):
        with section("act"):
            actions, controlled = act(policies, obs_t, logits, generators, peer_logits)
        next_obs, reward, terminated, truncated, info = yield StepEnvs(actions.numpy())
        done = terminated | truncated
        with section("to_tensors"):
            next_obs_t = to_tensors(next_obs)
        next_memory = reset_memory(memory_after, done)
        following_peer = peer if t + 1 < steps else None  # the peer's logits act at the next step
        next_logits, next_values, next_memory_after, next_peer_logits = yield ForwardAll(
            network, next_obs_t, next_memory, following_peer)
        bootstrap = next_values.clone()  # V(s_{t+1}) of the same episode: where truncated, of its final obs
        for seed, envs, final in truncated_finals(truncated, info["final_obs"]):
            bootstrap[seed, envs] = yield ForwardOne(seed, network, final, memory_rows(memory_after, seed, envs))
            truncations[seed].append((t, envs, final))
        records.append(step_record(obs=obs_t, memory=memory, starts=starts, logits=logits, values=values,
                                   actions=actions, controlled=controlled, next_values=bootstrap, reward=reward,
                                   terminated=terminated, truncated=truncated))
        with section("track_episodes"):
            episodes.track(reward, done, info["success"])
            for policy, ended, generator in zip(policies, done, generators):
                policy.episodes_ended(ended, generator)
        obs, obs_t, logits, values, starts = next_obs, next_obs_t, next_logits, next_values, torch.from_numpy(done)
        peer_logits = next_peer_logits
        memory, memory_after = next_memory, next_memory_after
    leave_state(collectors, obs, starts, memory, episodes)
    stacked = stack_steps(records)
    return [build_rollout(seed_slice(stacked, seed), seed_slice(obs_t, seed), truncations[seed],
                          episodes.finished[seed], first_memory[seed]) for seed in range(len(collectors))]


def leave_state(collectors: list["Collector"], obs, starts, memory, episodes: EpisodeTracker) -> None:
    """What a collection leaves in each Collector, as it would alone: the current observation,
    whether it begins an episode, the memory fed with it, the running episode sums."""
    episodes.write_back(collectors)
    for seed, collector in enumerate(collectors):
        collector.obs = {k: v[seed] for k, v in obs.items()}
        collector.starts = starts[seed].clone()
        collector.memory = memory[seed] if memory is not None else None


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
        """This seed's rollout as a coroutine (`igx.agents.group.drive_collections` drives it): the
        collection loop with S = 1, its requests asked without the seed axis as Forward and
        EnvStep, so that each forward carries this seed's memory. Returns the Rollout."""
        loop = collect_rollouts([self], network, [generator])
        request = next(loop)
        while True:
            answer = yield from self.ask_alone(request)
            try:
                request = loop.send(answer)
            except StopIteration as finished:
                return finished.value[0]

    def ask_alone(self, request):
        """One request of the loop asked as this seed's coroutine request, its answer given the
        seed axis back."""
        if isinstance(request, StepEnvs):
            obs, reward, terminated, truncated, info = yield EnvStep(self.env, request.actions[0])
            return ({k: v[None] for k, v in obs.items()}, reward[None], terminated[None], truncated[None],
                    {"final_obs": {k: v[None] for k, v in info["final_obs"].items()}, "success": info["success"][None]})
        if isinstance(request, ForwardOne):
            return (yield Forward(request.network, request.obs, request.memory))[1]
        obs, memory = {k: v[0] for k, v in request.obs.items()}, request.memory
        logits, values, _, memory_after, peer_logits = yield Forward(
            request.network, obs, memory[0] if memory is not None else None, request.peer)
        return (logits[None], values[None], memory_after[None] if memory_after is not None else None,
                peer_logits[None] if peer_logits is not None else None)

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
