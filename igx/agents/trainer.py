"""The one trainer every algorithm runs: collect -> shape rewards -> advantages -> update.

The algorithm's streams (`igx.agents.spec`) say what differs; nothing below branches on the
algorithm's name. Every active stream collects first (so reward terms that read a peer network,
such as ELF's shaping, see it before this update), then the streams learn in table order (so
ELF's explorer gate sees the follower just updated), as the original's iteration did.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

import environments
from igx.agents import spec, stacked
from igx.agents.diagnostics import rollout_stats
from igx.agents.evaluate import EvalResult, evaluate
from igx.agents.gae import compute_gae
from igx.agents.nets import ActorCritic, build_network
from igx.agents.policies import build_policy
from igx.agents.rollout import Collector, Rollout, state_values
from igx.agents.settings import Settings
from igx.agents.terms import RolloutView, once, weighted_rewards

TRAIN_ENVS, EVAL_ENVS, LEARNER_RNG, EVAL_RNG = 0, 1, 2, 3


def seed_words(seed: int, stream: int, count: int = 1) -> list[int]:
    """SeedSequence([seed, stream]) -> plain ints for torch generators (docs/decisions.md "Seeds")."""
    words = np.random.SeedSequence([seed, stream]).generate_state(count, np.uint64)
    return [int(w & 0x7FFF_FFFF_FFFF_FFFF) for w in words]


def fused_adam(network) -> bool | None:
    """Whether `network`'s own optimiser steps with torch's fused Adam kernel: recurrent networks,
    which step their own optimiser (`NetworkLearner`): one pass over each tensor where the
    for-loop Adam makes several (a ViZDoom ELF update's steps: 12 ms each -> 3.4 ms).
    Feed-forward networks' optimisers only hold the state `stacked.StackedAdam` steps (None:
    torch's default). docs/decisions.md "Recurrent networks step with the fused Adam"."""
    return True if getattr(network, "recurrent", False) else None


def make_generator(seed_value: int) -> torch.Generator:
    generator = torch.Generator()
    generator.manual_seed(seed_value)
    return generator


@dataclass
class StreamState:
    stream: spec.Stream
    collector: Collector
    optimizer: torch.optim.Optimizer


@dataclass(frozen=True)
class StreamBatch:
    """One stream's collection, ready to learn from (as Stable-Baselines3's RolloutBufferSamples):
    the rollout, its shaped rewards, GAE advantages and value targets (all (T, N)), and the scales
    recorded as `diag/` metrics, all computed before any network of the update learns."""

    state: StreamState
    rollout: Rollout
    rewards: torch.Tensor
    advantages: torch.Tensor
    returns: torch.Tensor
    diagnostics: dict[str, float]


class Trainer:
    """A run's learning state: networks, optimisers, env sets, generators and counters."""

    def __init__(self, config: dict, seed: int):
        self.config = config  # as the registry holds it: what group_hash reads
        self.settings = Settings.of(config)
        self.seed = seed
        self.algorithm = spec.get_algorithm(self.settings.algo)
        self.env_info = environments.get_env_info(self.settings.env)
        self.frames = 0
        self.updates = 0
        init_seed, learner_seed = seed_words(seed, LEARNER_RNG, 2)
        self.generator = make_generator(learner_seed)
        self.eval_generator = make_generator(seed_words(seed, EVAL_RNG)[0])
        self.networks = self.build_networks(init_seed)
        self.streams = [self.build_stream(s) for s in self.algorithm.streams]
        # per network: the distinct inputs its acting table met in the last update's collections,
        # which the next update's table computes up front (igx.agents.acting.ActingTable.prefill)
        self.acting_inputs: dict[str, dict[str, torch.Tensor] | None] = {}
        self.eval_env = environments.make_vec(
            self.settings.env, [np.random.SeedSequence([seed, EVAL_ENVS, j]) for j in range(self.settings.eval_envs)])

    # -- construction -------------------------------------------------------------------------
    def train_env(self):
        n = self.settings.num_envs
        return environments.make_vec(self.settings.env, [np.random.SeedSequence([self.seed, TRAIN_ENVS, i]) for i in range(n)])

    def build_networks(self, init_seed: int) -> dict[str, ActorCritic]:
        probe = environments.make_vec(self.settings.env, [0])  # one env: the action count, graph sizes
        family = self.env_info.family
        shared = family in self.algorithm.shared_trunk_families
        networks: dict[str, ActorCritic] = {}
        with torch.random.fork_rng(devices=[]):  # initialise from the run's seed, never the global RNG
            torch.manual_seed(init_seed)
            for net in self.algorithm.networks:
                trunk = next(iter(networks.values())).trunk if shared and networks else None
                networks[net.name] = build_network(family, probe.num_actions, self.settings.hidden_size,
                                                   probe, net.aux_policy, trunk)
        close_env(probe)
        return networks

    def build_stream(self, stream: spec.Stream) -> StreamState:
        network = self.networks[stream.network]
        optimizer = torch.optim.Adam(network.parameters(), lr=self.settings.lr, eps=self.settings.adam_eps,
                                     fused=fused_adam(network))
        env = self.train_env()
        policy = build_policy(stream.data_policy, peer=stream.peer, num_envs=env.num_envs,
                              max_steps=env.max_steps, generator=self.generator)
        collector = Collector(env, self.settings.steps_per_env, policy, network.initial_memory(env.num_envs))
        return StreamState(stream, collector, optimizer)

    @property
    def deployed(self) -> ActorCritic:
        """The policy that is evaluated and shipped (ELF: the explorer; ADVISOR: the main head)."""
        return self.networks[self.algorithm.deployed]

    # -- one update ---------------------------------------------------------------------------
    def active_streams(self) -> list[StreamState]:
        progress = self.frames / float(self.settings.frames)
        return [s for s in self.streams
                if self.settings.window(s.stream.window)[0] <= progress < self.settings.window(s.stream.window)[1]]

    def prepare(self, streams: list[StreamState], rollouts: list[Rollout]) -> list[StreamBatch]:
        """The active streams' rollouts with their shaped rewards, advantages and returns (all
        computed before any network of this update learns)."""
        self.share_episode_lengths(streams, rollouts)
        return [self.advantages(state, rollout) for state, rollout in zip(streams, rollouts)]

    def count_update(self, frames: int) -> None:
        """An update of `frames` frames (every active stream's collection) is done."""
        self.frames += frames
        self.updates += 1

    def share_episode_lengths(self, streams: list[StreamState], rollouts: list[Rollout]) -> None:
        """ELF's switching horizon follows the episodes of the stream training its peer network."""
        by_network = {state.stream.network: rollout for state, rollout in zip(streams, rollouts)}
        for state in streams:
            if state.stream.peer in by_network:
                state.collector.policy.observe_peer_episodes(by_network[state.stream.peer].episode_lengths)

    def rollout_view(self, state: StreamState, rollout: Rollout) -> RolloutView:
        """What the reward terms read; the peer's values are computed once, on first use (before
        any network of this update learns) and kept for the diagnostics."""
        peer = self.networks.get(state.stream.peer)
        return RolloutView(env_rewards=rollout.env_rewards, actions=rollout.actions, expert=rollout.expert,
                           expert_log_prob=rollout.expert_log_prob, terminated=rollout.terminated,
                           peer_values=once(lambda: state_values(peer, rollout)) if peer is not None else None)

    def advantages(self, state: StreamState, rollout: Rollout) -> StreamBatch:
        """Shaped rewards, GAE advantages (own-step excluded terms removed) and value targets."""
        view = self.rollout_view(state, rollout)
        coefficients = self.settings.coefficients
        rewards = weighted_rewards(view, state.stream.rewards, coefficients, names=None)
        advantages, _ = compute_gae(rewards, rollout.values, rollout.next_values, rollout.terminated,
                                    rollout.truncated, self.settings.gamma, self.settings.gae_lambda)
        if state.stream.immediate_excluded:  # N-Distill: -H_{t+1} + r_t, the step's own CE taken out
            advantages = advantages - weighted_rewards(view, state.stream.rewards, coefficients,
                                                       names=state.stream.immediate_excluded)
        diagnostics = rollout_stats(view, state.stream.rewards, rollout.values, advantages, state.collector.policy)
        return StreamBatch(state, rollout, rewards, advantages, rollout.values + advantages, diagnostics)

    def evaluate(self) -> EvalResult:
        return evaluate(self.deployed, self.eval_env, self.eval_generator, self.frames,
                        self.settings.eval_episodes)

    def close(self) -> None:
        """Release what the environments hold outside Python (ViZDoom engines)."""
        for env in [s.collector.env for s in self.streams] + [self.eval_env]:
            close_env(env)

    # -- checkpoint state ---------------------------------------------------------------------
    def state_dict(self) -> dict:
        from igx.agents.state import encode

        return {
            "frames": self.frames,
            "updates": self.updates,
            "networks": {name: net.state_dict() for name, net in self.networks.items()},
            "optimizers": {s.stream.name: s.optimizer.state_dict() for s in self.streams},
            "collectors": {s.stream.name: encode(s.collector.state_dict()) for s in self.streams},
            "eval_env": encode(self.eval_env.state_dict()),
            "generator": self.generator.get_state(),
            "eval_generator": self.eval_generator.get_state(),
            "acting_inputs": self.acting_inputs,
        }

    def load_state_dict(self, state: dict) -> None:
        from igx.agents.state import decode

        self.frames = int(state["frames"])
        self.updates = int(state["updates"])
        for name, net in self.networks.items():
            net.load_state_dict(state["networks"][name])
        for s in self.streams:
            s.optimizer.load_state_dict(state["optimizers"][s.stream.name])
            # a checkpoint's param group carries the kernel choice of the code that wrote it
            # (None before recurrent networks took the fused one): the kernel is this code's choice
            for group in s.optimizer.param_groups:
                group["fused"] = fused_adam(self.networks[s.stream.network])
            moments_laid_out_as_parameters(s.optimizer)
            s.collector.load_state_dict(decode(state["collectors"][s.stream.name]))
        self.eval_env.load_state_dict(decode(state["eval_env"]))
        self.generator.set_state(state["generator"])
        self.eval_generator.set_state(state["eval_generator"])
        # a checkpoint from before the tables prefilled has none: the next table starts empty
        self.acting_inputs = dict(state.get("acting_inputs", {}))


def moments_laid_out_as_parameters(optimizer: torch.optim.Optimizer) -> None:
    """Each loaded moment laid out in memory as its parameter, as Adam lays out the moments it
    creates: a checkpoint written before stackable networks stored their weights in stacking
    order (`igx.agents.stacked.lay_out_for_stacking`) holds them in torch's order, which a group
    would otherwise stack with a transposing copy at every update. Values do not change."""
    for parameter, state in optimizer.state.items():
        for key, value in state.items():
            if isinstance(value, torch.Tensor) and value.shape == parameter.shape:
                state[key] = stacked.laid_out_as(value, parameter)


def close_env(env) -> None:
    if hasattr(env, "close"):
        env.close()
