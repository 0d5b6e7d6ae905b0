"""One update of one or several trainers of a group: each collects on its own, then they learn.

Feed-forward networks (Minigrid, the graph examples) learn through stacked parameters
(`igx.agents.stacked`): the seeds' minibatches go through one batched forward and backward pass.
A trainer alone takes the same path with a stack of one, so a seed's results do not depend on
what else shares its process. Each seed draws its minibatch order from its own generator, in the
order it would alone. Recurrent networks (ViZDoom) learn one seed after another.
"""

from __future__ import annotations

import numpy as np
import torch

from igx.agents import stacked
from igx.agents.batching import FlatBatches
from igx.agents.diagnostics import UpdateStats, weights_by_name
from igx.agents.group_rollout import SeedsForward, collect_seeds, stack_rows
from igx.agents.rollout import EnvStep
from igx.agents.terms import LOSS_TERMS, MinibatchView
from igx.agents.trainer import Trainer, episode_metrics, flat, minibatch_records
from igx.agents.weights import WEIGHTS, weighted_loss


def update_together(trainers: list[Trainer]) -> list[dict[str, float]]:
    """One update of every trainer (one group, in lockstep); each trainer's metrics."""
    active = [trainer.active_streams() for trainer in trainers]
    layouts = {tuple(state.stream.name for state in streams) for streams in active}
    if len(layouts) != 1:
        raise RuntimeError(f"trainers of one group are at different phases: {sorted(layouts)}")
    rollouts = collect_together(trainers, active)
    prepared = [trainer.prepare(list(zip(streams, mine))) for trainer, streams, mine in zip(trainers, active, rollouts)]
    metrics: list[dict[str, float]] = [{} for _ in trainers]
    for position in range(len(prepared[0])):  # streams learn in table order (ELF: follower first)
        column = [streams[position] for streams in prepared]
        for trainer, out, (state, rollout, (rewards, _, _)), learned in zip(trainers, metrics, column,
                                                                              learn(trainers, column)):
            learned.update(episode_metrics(rollout, rewards))
            learned.update(rollout.diagnostics)
            prefix = f"{state.stream.name}/" if len(trainer.streams) > 1 else ""
            out.update({f"{prefix}{k}": v for k, v in learned.items()})
            trainer.frames += rollout.num_samples
    for trainer in trainers:
        trainer.updates += 1
    return metrics


def collect_together(trainers: list[Trainer], active: list[list]) -> list[list]:
    """Each trainer's rollouts of its active streams. A trainer's streams collect one after the
    other (they draw from its one generator, in table order); the trainers collect in lockstep:
    feed-forward networks as one (S, N) batch (`igx.agents.group_rollout`), recurrent ones as
    coroutines whose every round of requests is answered together."""
    answer = GroupAnswer(trainers)
    rollouts: list[list] = [[] for _ in trainers]
    for position in range(len(active[0])):
        states = [streams[position] for streams in active]
        role = states[0].stream.network
        envs = GroupEnvs([state.collector.env for state in states])
        try:
            if getattr(trainers[0].networks[role], "stackable", False):
                results = collect_seeds([state.collector for state in states], role,
                                        [trainer.generator for trainer in trainers], answer, envs.step_seeds)
            else:
                collections = [state.collector.collection(role, trainer.generator) for trainer, state in zip(trainers, states)]
                results = drive_together(collections, answer, envs)
        finally:
            envs.release()
        for mine, rollout in zip(rollouts, results):
            mine.append(rollout)
    return rollouts


def drive_together(collections: list, answer, envs: "GroupEnvs") -> list:
    """Run collection coroutines side by side: forward requests are answered a round at a time,
    env steps once every collection asks for one."""
    results: list = [None] * len(collections)
    pending = {index: next(collection) for index, collection in enumerate(collections)}
    while pending:
        forwards = {i: r for i, r in pending.items() if not isinstance(r, EnvStep)}
        replies = answer(forwards) if forwards else envs.step(pending)
        for index, reply in replies.items():
            try:
                pending[index] = collections[index].send(reply)
            except StopIteration as finished:
                results[index] = finished.value
                del pending[index]
    return results


class GroupEnvs:
    """The env sets of a group's collections. The (S, N) collection steps them in one call where
    the env type can join sets (`joining`/`join`/`split`, Minigrid), else one by one; while
    joined, the state lives in the joined set and `release` hands it back (before any checkpoint).
    Coroutine collections (recurrent networks) step their own sets."""

    def __init__(self, envs: list):
        self.envs = envs
        self.joinable = len(envs) > 1 and hasattr(type(envs[0]), "joining") and len({type(e) for e in envs}) == 1
        self.joined = None

    def step(self, requests: dict) -> dict:
        """Coroutine requests: each env set stepped with its own actions."""
        return {i: r.env.step(r.actions) for i, r in requests.items()}

    def step_seeds(self, actions: np.ndarray) -> tuple:
        """Every env set stepped with its row of `actions` (S, N): the answers stacked (S, N, ...)."""
        if self.joinable:
            if self.joined is None:
                self.joined = type(self.envs[0]).joining(self.envs)
                self.joined.join(self.envs)
            return by_seed(self.joined.step(actions.reshape(-1)), len(self.envs))
        answers = [env.step(row) for env, row in zip(self.envs, actions)]
        obs, reward, terminated, truncated, info = zip(*answers)
        return (stack_rows(obs), np.stack(reward), np.stack(terminated), np.stack(truncated),
                {"final_obs": stack_rows([i["final_obs"] for i in info]), "success": np.stack([i["success"] for i in info])})

    def release(self) -> None:
        if self.joined is not None:
            self.joined.split(self.envs)
            self.joined = None


def by_seed(answer: tuple, seeds: int) -> tuple:
    """A joined env set's step answer, (S*N, ...) arrays, viewed as (S, N, ...) (no copies: the
    env's step returns new arrays every call)."""
    obs, reward, terminated, truncated, info = answer

    def split(array: np.ndarray) -> np.ndarray:
        return array.reshape(seeds, -1, *array.shape[1:])

    return ({k: split(v) for k, v in obs.items()}, split(reward), split(terminated), split(truncated),
            {"final_obs": {k: split(v) for k, v in info["final_obs"].items()}, "success": split(info["success"])})


class GroupAnswer(SeedsForward):
    """Answers a group's collection: stackable networks in one stacked pass for all seeds (a
    seed's own stack of one for its few truncated envs); recurrent networks' coroutine requests
    seed by seed. Parameters are stacked once per update (nothing learns while the group
    collects), in bf16 runs with their Linear layers cast to bf16 once (`stacked.for_acting`)."""

    def __init__(self, trainers: list[Trainer]):
        self.trainers = trainers
        self.precision = str(trainers[0].config.get("precision", "fp32"))
        self.stacks: dict[str, stacked.Params] = {}

    def params(self, role: str) -> stacked.Params:
        if role not in self.stacks:
            networks = [t.networks[role] for t in self.trainers]
            self.stacks[role] = stacked.for_acting(stacked.stack_parameters(networks, trainable=False),
                                                   networks[0], self.precision)
        return self.stacks[role]

    def __call__(self, requests: dict) -> dict:
        """Coroutine requests (recurrent networks): each seed's own network, with its memory."""
        return {i: self.trainers[i].networks[r.role].step(r.obs, r.memory) for i, r in requests.items()}

    def all(self, role, obs):
        return self.outputs(role, self.params(role), obs)

    def one(self, seed, role, obs):
        params = {k: v[seed:seed + 1] for k, v in self.params(role).items()}
        logits, values = self.outputs(role, params, {k: v.unsqueeze(0) for k, v in obs.items()})
        return logits[0], values[0]

    def outputs(self, role: str, params: stacked.Params, obs: dict) -> tuple[torch.Tensor, torch.Tensor]:
        with stacked.precision_context(self.precision):
            logits, values, _ = self.trainers[0].networks[role].stacked_outputs(params, obs)
        return logits.float(), values.float()


def learn(trainers: list[Trainer], column: list) -> list[dict[str, float]]:
    """Optimise one stream of every trainer: stacked where the network allows it."""
    network = trainers[0].networks[column[0][0].stream.network]
    if getattr(network, "stackable", False):
        return optimise_stacked(trainers, column)
    return [trainer.optimise(state, rollout, advantages, returns)
            for trainer, (state, rollout, (_, advantages, returns)) in zip(trainers, column)]


def optimise_stacked(trainers: list[Trainer], column: list) -> list[dict[str, float]]:
    """PPO-style epochs over each seed's own rollout, every minibatch step of all seeds at once."""
    config = trainers[0].config
    stream = column[0][0].stream
    networks = [trainer.networks[stream.network] for trainer in trainers]
    params = stacked.stack_parameters(networks)
    adam = stacked.StackedAdam([state.optimizer for state, _, _ in column], networks, params)
    peer = stacked_peer(trainers, stream.peer)
    rollouts = [rollout for _, rollout, _ in column]
    obs = {key: torch.stack([flat(r.obs[key]) for r in rollouts]) for key in rollouts[0].obs}
    per_seed = [minibatch_records(rollout, advantages, returns) for _, rollout, (_, advantages, returns) in column]
    records = {key: torch.stack([flat(seed[key]) for seed in per_seed]) for key in per_seed[0]}
    coefficients = {t.name: float(config[t.coef]) for t in stream.losses}
    sums = {t.name: torch.zeros(len(trainers)) for t in stream.losses}
    stats = UpdateStats()
    steps = 0
    precision = str(config.get("precision", "fp32"))
    batches = FlatBatches(rollouts[0].num_samples, int(config["minibatch_size"]))
    offsets = (torch.arange(len(trainers)) * rollouts[0].num_samples).unsqueeze(1)
    for _ in range(int(config["epochs"])):
        for row_sets in zip(*[batches.index_sets(trainer.generator) for trainer in trainers]):
            # each seed's own sample, as flat rows s * samples + row of the (S, samples, ...) tensors
            rows = (torch.stack(row_sets) + offsets).reshape(-1)
            picked = {key: stacked.select_rows(value, rows) for key, value in obs.items()}
            with stacked.precision_context(precision):
                logits, values, aux_logits = networks[0].stacked_outputs(params, picked)
            mb = MinibatchView(logits=logits.float(), values=values.float(),
                               aux_logits=aux_logits.float() if aux_logits is not None else None,
                               clip_eps=float(config["clip_eps"]), peer=peer(picked, precision),
                               **{key: stacked.select_rows(value, rows) for key, value in records.items()})
            terms = {t.name: LOSS_TERMS[t.name](mb) for t in stream.losses}
            weights = {t.name: WEIGHTS[t.weight](mb, config) for t in stream.losses if t.weight}
            loss = weighted_loss(terms, coefficients, weights)  # (S,): one loss per seed
            norms = step_with(adam, params, loss, float(config["max_grad_norm"]))
            for name, term_values in terms.items():
                sums[name] += term_values.detach().mean(dim=-1)
            stats.minibatch(mb, terms, weights_by_name(stream.losses, weights), norms)
            steps += 1
    adam.write_back()
    stacked.write_back(networks, params)
    diagnostics = stats.per_seed(len(trainers))
    return [{**{f"loss/{name}": float(total[s]) / max(steps, 1) for name, total in sums.items()}, **diagnostics[s]}
            for s in range(len(trainers))]


def step_with(adam: stacked.StackedAdam, params: stacked.Params, loss: torch.Tensor, max_norm: float) -> torch.Tensor:
    """Gradients of every seed's loss (seeds share no parameter, so one backward of the sum gives
    each its own), clipped per seed, then Adam; parameters no loss term reaches keep no gradient.
    Returns each seed's gradient norm before clipping."""
    trainable = list(params.values())
    grads = torch.autograd.grad(loss.sum(), trainable, allow_unused=True)
    present = [g for g in grads if g is not None]
    norms = stacked.clip_grad_norms(present, max_norm)
    adam.step(list(grads))
    return norms


def stacked_peer(trainers: list[Trainer], peer_name: str | None):
    """A maker of lazily evaluated, cached, gradient-free peer outputs (logits, values) on a
    minibatch, from the peers' parameters as they are now (ELF: the follower just updated)."""
    if peer_name is None:
        return lambda picked, precision: None
    peers = [trainer.networks[peer_name] for trainer in trainers]
    params = stacked.stack_parameters(peers, trainable=False)

    def make(picked, precision):
        cache: list = []

        def outputs():
            if not cache:
                with torch.no_grad(), stacked.precision_context(precision):
                    logits, values, _ = peers[0].stacked_outputs(params, picked)
                cache.append((logits.float(), values.float()))
            return cache[0]

        return outputs

    return make
