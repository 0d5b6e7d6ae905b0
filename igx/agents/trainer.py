"""The one trainer every algorithm runs: collect -> shape rewards -> advantages -> update.

The algorithm's streams (``igx.agents.spec``) say what differs; nothing below branches on the
algorithm's name.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

import environments
from igx.agents import spec
from igx.agents.evaluate import EvalResult, evaluate
from igx.agents.gae import compute_gae
from igx.agents.nets import ActorCritic, build_network
from igx.agents.rollout import Collector, Rollout
from igx.agents.terms import LOSS_TERMS, MinibatchView, RolloutView, shaped_reward, weighted_loss


def seed_words(seed: int, stream: int, count: int = 1) -> list[int]:
    """decisions.md seeds: SeedSequence([seed, stream]) -> plain ints for torch generators."""
    words = np.random.SeedSequence([seed, stream]).generate_state(count, np.uint64)
    return [int(w & 0x7FFF_FFFF_FFFF_FFFF) for w in words]


def make_generator(seed_value: int) -> torch.Generator:
    generator = torch.Generator()
    generator.manual_seed(seed_value)
    return generator


TRAIN_ENVS, EVAL_ENVS, LEARNER_RNG, EVAL_RNG = 0, 1, 2, 3


@dataclass
class StreamState:
    stream: spec.Stream
    collector: Collector
    optimizer: torch.optim.Optimizer


class Trainer:
    """A run's learning state: networks, optimisers, env sets, generators and counters."""

    def __init__(self, config: dict, seed: int):
        self.config = config
        self.seed = seed
        self.algorithm = spec.get_algorithm(config["algo"])
        self.env_info = environments.get_env_info(config["env"])
        self.frames = 0
        self.updates = 0
        init_seed, learner_seed = seed_words(seed, LEARNER_RNG, 2)
        self.generator = make_generator(learner_seed)
        self.eval_generator = make_generator(seed_words(seed, EVAL_RNG)[0])
        self.networks = self.build_networks(init_seed)
        self.streams = [self.build_stream(s) for s in self.algorithm.streams]
        self.eval_env = environments.make_vec(
            config["env"], [np.random.SeedSequence([seed, EVAL_ENVS, j]) for j in range(int(config["eval_episodes"]))]
        )

    # -- construction -------------------------------------------------------------------------
    def train_env(self):
        n = int(self.config["num_envs"])
        return environments.make_vec(self.config["env"], [np.random.SeedSequence([self.seed, TRAIN_ENVS, i]) for i in range(n)])

    def build_networks(self, init_seed: int) -> dict[str, ActorCritic]:
        probe = self.train_env()
        names = sorted({s.network for s in self.algorithm.streams})
        networks = {}
        with torch.random.fork_rng(devices=[]):  # initialise from the run's seed, never the global RNG
            torch.manual_seed(init_seed)
            for name in names:
                networks[name] = build_network(self.env_info.family, probe.num_actions,
                                               int(self.config["hidden_size"]), probe)
        return networks

    def build_stream(self, stream: spec.Stream) -> StreamState:
        network = self.networks[stream.network]
        optimizer = torch.optim.Adam(network.parameters(), lr=float(self.config["lr"]),
                                     eps=float(self.config["adam_eps"]))
        return StreamState(stream, Collector(self.train_env(), int(self.config["steps_per_env"])), optimizer)

    @property
    def deployed(self) -> ActorCritic:
        """The policy that is evaluated and shipped: the network of the last stream."""
        return self.networks[self.algorithm.streams[-1].network]

    # -- one update ---------------------------------------------------------------------------
    def active_streams(self) -> list[StreamState]:
        progress = self.frames / float(self.config["frames"])
        return [s for s in self.streams if s.stream.window[0] <= progress < s.stream.window[1]]

    def update(self) -> dict[str, float]:
        """One collection and optimisation for every active stream; returns metric values."""
        metrics: dict[str, float] = {}
        active = self.active_streams()
        prefix_streams = len(self.streams) > 1
        for state in active:
            rollout = state.collector.collect(self.networks[state.stream.network], state.stream.data_policy, self.generator)
            stream_metrics = self.learn(state, rollout)
            prefix = f"{state.stream.name}/" if prefix_streams else ""
            metrics.update({f"{prefix}{k}": v for k, v in stream_metrics.items()})
            self.frames += rollout.num_samples
        self.updates += 1
        return metrics

    def learn(self, state: StreamState, rollout: Rollout) -> dict[str, float]:
        view = RolloutView(env_rewards=rollout.env_rewards, actions=rollout.actions, expert=rollout.expert)
        rewards = shaped_reward(view, state.stream.rewards, self.config)
        advantages, returns = compute_gae(rewards, rollout.values, rollout.next_values, rollout.terminated,
                                          rollout.truncated, float(self.config["gamma"]), float(self.config["gae_lambda"]))
        losses = self.optimise(state, rollout, advantages, returns)
        metrics = {f"loss/{k}": v for k, v in losses.items()}
        if rollout.episode_returns:
            metrics["train/return_mean"] = float(np.mean(rollout.episode_returns))
            metrics["train/episode_length_mean"] = float(np.mean(rollout.episode_lengths))
            metrics["train/success_rate"] = float(np.mean(rollout.episode_successes))
        metrics["train/reward_mean"] = float(rewards.mean())
        return metrics

    def optimise(self, state: StreamState, rollout: Rollout, advantages, returns) -> dict[str, float]:
        network = self.networks[state.stream.network]
        flat = lambda t: t.reshape(-1, *t.shape[2:])  # noqa: E731 - (T, N, ...) -> (T*N, ...)
        obs = {k: flat(v) for k, v in rollout.obs.items()}
        records = {name: flat(t) for name, t in (("actions", rollout.actions), ("expert", rollout.expert),
                                                 ("old_log_prob", rollout.log_probs), ("old_values", rollout.values),
                                                 ("advantages", advantages), ("returns", returns))}
        coefficients = {t.name: float(self.config[t.coef]) for t in state.stream.losses}
        sums = {t.name: 0.0 for t in state.stream.losses}
        batch, size = rollout.num_samples, int(self.config["minibatch_size"])
        steps = 0
        for _ in range(int(self.config["epochs"])):
            order = torch.randperm(batch, generator=self.generator)
            for start in range(0, batch - size + 1, size):
                rows = order[start:start + size]
                logits, values = network({k: v[rows] for k, v in obs.items()})
                mb = MinibatchView(logits=logits, values=values, clip_eps=float(self.config["clip_eps"]),
                                   **{k: v[rows] for k, v in records.items()})
                terms = {t.name: LOSS_TERMS[t.name](mb) for t in state.stream.losses}
                loss = weighted_loss(terms, coefficients)
                state.optimizer.zero_grad(set_to_none=True)
                loss.backward()
                torch.nn.utils.clip_grad_norm_(network.parameters(), float(self.config["max_grad_norm"]))
                state.optimizer.step()
                for name, values_ in terms.items():
                    sums[name] += float(values_.detach().mean())
                steps += 1
        return {name: total / max(steps, 1) for name, total in sums.items()}

    def evaluate(self) -> EvalResult:
        return evaluate(self.deployed, self.eval_env, self.eval_generator, self.frames)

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
        }

    def load_state_dict(self, state: dict) -> None:
        from igx.agents.state import decode

        self.frames = int(state["frames"])
        self.updates = int(state["updates"])
        for name, net in self.networks.items():
            net.load_state_dict(state["networks"][name])
        for s in self.streams:
            s.optimizer.load_state_dict(state["optimizers"][s.stream.name])
            s.collector.load_state_dict(decode(state["collectors"][s.stream.name]))
        self.eval_env.load_state_dict(decode(state["eval_env"]))
        self.generator.set_state(state["generator"])
        self.eval_generator.set_state(state["eval_generator"])
