"""One update of a group's trainers (a group of one included), read as the loop it is:
collect -> prepare (rewards, GAE) -> optimise, the hand-offs named (`StreamBatch`).

Collection: feed-forward networks (Minigrid, the graph examples) as one (S, N) batch
(`igx.agents.group_rollout`), recurrent ones (ViZDoom) as per-seed coroutines answered together.
Optimisation: `igx.agents.optimise`, stacked for feed-forward networks, network by network for
recurrent ones. A trainer alone takes the same paths as a group of one, so a seed's results do
not depend on what else shares its process.
"""

from __future__ import annotations

import numpy as np
import torch

from igx.agents import stacked
from igx.agents.acting import ActingTable
from igx.agents.diagnostics import episode_metrics
from igx.agents.collection import stack_rows
from igx.agents.group_rollout import GroupForward, collect_stacked
from igx.agents.optimise import optimise_group
from igx.agents.recurrent import step_with_peer
from igx.agents.rollout import EnvStep, Rollout
from igx.agents.sections import section
from igx.agents.trainer import StreamBatch, StreamState, Trainer


def update_group(trainers: list[Trainer]) -> list[dict[str, float]]:
    """One update of every trainer of a group (a group of one included), each trainer's metrics:
    collect -> prepare (rewards, GAE) -> optimise, the streams learning in table order (ELF: the
    follower first, so that the explorer's gate reads the follower just updated)."""
    with section("update"):
        streams = active_streams(trainers)
        with section("collect"):
            rollouts = collect_group(trainers, streams)
        with section("advantages"):
            batches = [trainer.prepare(mine, collected) for trainer, mine, collected in zip(trainers, streams, rollouts)]
        metrics: list[dict[str, float]] = [{} for _ in trainers]
        for position in range(len(streams[0])):
            column = [mine[position] for mine in batches]
            with section("optimise"):
                learned = optimise_group(trainers, column)
            for trainer, out, batch, values in zip(trainers, metrics, column, learned):
                out.update(stream_metrics(trainer, batch, values))
        for trainer, mine in zip(trainers, batches):
            trainer.count_update(sum(batch.rollout.num_samples for batch in mine))
    return metrics


def active_streams(trainers: list[Trainer]) -> list[list[StreamState]]:
    """Each trainer's streams active now; one group's trainers are all in the same phase."""
    active = [trainer.active_streams() for trainer in trainers]
    layouts = {tuple(state.stream.name for state in streams) for streams in active}
    if len(layouts) != 1:
        raise RuntimeError(f"trainers of one group are at different phases: {sorted(layouts)}")
    return active


def stream_metrics(trainer: Trainer, batch: StreamBatch, learned: dict[str, float]) -> dict[str, float]:
    """A stream's metrics of one update: its losses and diagnostics, its rollout's episodes and
    scales; named `{stream}/...` where the algorithm has several streams."""
    values = {**learned, **episode_metrics(batch.rollout, batch.rewards), **batch.diagnostics}
    prefix = f"{batch.state.stream.name}/" if len(trainer.streams) > 1 else ""
    return {f"{prefix}{key}": value for key, value in values.items()}


def collect_group(trainers: list[Trainer], active: list[list[StreamState]]) -> list[list[Rollout]]:
    """Each trainer's rollouts of its active streams. A trainer's streams collect one after the
    other (they draw from its one generator, in table order); the trainers collect in lockstep:
    feed-forward networks as one (S, N) batch (`igx.agents.group_rollout`), recurrent ones as
    coroutines whose every round of requests is answered together."""
    answer = GroupAnswer(trainers)
    rollouts: list[list] = [[] for _ in trainers]
    for position in range(len(active[0])):
        states = [streams[position] for streams in active]
        network = states[0].stream.network
        envs = GroupEnvs([state.collector.env for state in states])
        try:
            if getattr(trainers[0].networks[network], "stackable", False):
                results = collect_stacked([state.collector for state in states], network,
                                          [trainer.generator for trainer in trainers], answer, envs.step_stacked)
            else:
                collections = [state.collector.collection(network, trainer.generator)
                               for trainer, state in zip(trainers, states)]
                results = drive_collections(collections, answer, envs)
        finally:
            envs.release()
        for mine, rollout in zip(rollouts, results):
            mine.append(rollout)
    answer.keep_met_inputs()
    return rollouts


@torch.no_grad()  # the answers are computed here, outside the coroutines' own no_grad
def drive_collections(collections: list, answer, envs: "GroupEnvs") -> list:
    """Run collection coroutines side by side: forward requests are answered a round at a time,
    env steps once every collection asks for one."""
    results: list = [None] * len(collections)
    pending = {index: next(collection) for index, collection in enumerate(collections)}
    while pending:
        forwards = {i: r for i, r in pending.items() if not isinstance(r, EnvStep)}
        if forwards:
            with section("forward"):
                replies = answer(forwards)
        else:
            with section("env_step"):
                replies = envs.step(pending)
        for index, reply in replies.items():
            try:
                pending[index] = collections[index].send(reply)
            except StopIteration as finished:
                results[index] = finished.value
                del pending[index]
    return results


class GroupEnvs:
    """The env sets of a group's collections. The (S, N) collection steps them in as few calls as
    the env type allows: sets of one join key (`joining`/`join`/`split`, `join_key`: Minigrid's
    sets of one map) are joined into one set each, the others stepped one by one; while joined,
    the state lives in the joined sets and `release` hands it back (before any checkpoint).
    Coroutine collections (recurrent networks) step their own sets."""

    def __init__(self, envs: list):
        self.envs = envs
        self.parts = join_parts(envs)
        self.joined: list | None = None

    def step(self, requests: dict) -> dict:
        """Coroutine requests: each env set stepped with its own actions."""
        return {i: r.env.step(r.actions) for i, r in requests.items()}

    def step_stacked(self, actions: np.ndarray) -> tuple:
        """Every env set stepped with its row of `actions` (S, N): the answers stacked (S, N, ...)."""
        if not self.parts:
            return stack_answers([env.step(row) for env, row in zip(self.envs, actions)])
        if self.joined is None:
            self.joined = []
            for part in self.parts:
                sets = [self.envs[i] for i in part]
                joined = type(sets[0]).joining(sets) if len(sets) > 1 else None
                if joined is not None:
                    joined.join(sets)
                self.joined.append(joined)
        answers = [by_seed(joined.step(actions[part].reshape(-1)), len(part)) if joined is not None
                   else stack_answers([self.envs[part[0]].step(actions[part[0]])])
                   for part, joined in zip(self.parts, self.joined)]
        if len(answers) == 1:
            return answers[0]
        return in_seed_order(answers, [i for part in self.parts for i in part])

    def release(self) -> None:
        if self.joined is not None:
            for part, joined in zip(self.parts, self.joined):
                if joined is not None:
                    joined.split([self.envs[i] for i in part])
            self.joined = None


def join_parts(envs: list) -> list[list[int]]:
    """The env sets' indices in parts that can be stepped as one (equal type and `join_key`), in
    the order of their first set; [] where no two sets can join (each steps alone)."""
    if len(envs) < 2 or not hasattr(type(envs[0]), "joining"):
        return []
    parts: dict[tuple, list[int]] = {}
    for index, env in enumerate(envs):
        parts.setdefault((type(env), getattr(env, "join_key", None)), []).append(index)
    return list(parts.values()) if any(len(part) > 1 for part in parts.values()) else []


def stack_answers(answers: list[tuple]) -> tuple:
    """Env sets' own step answers, (N, ...) arrays each, stacked (S, N, ...)."""
    obs, reward, terminated, truncated, info = zip(*answers)
    return (stack_rows(obs), np.stack(reward), np.stack(terminated), np.stack(truncated),
            {"final_obs": stack_rows([i["final_obs"] for i in info]), "success": np.stack([i["success"] for i in info])})


def in_seed_order(answers: list[tuple], order: list[int]) -> tuple:
    """Parts' (S_part, N, ...) answers, whose sets are `order`, as one (S, N, ...) answer in the
    group's seed order."""
    where = np.argsort(order)

    def joined(arrays: list[np.ndarray]) -> np.ndarray:
        return np.concatenate(arrays)[where]

    obs, reward, terminated, truncated, info = zip(*answers)
    return ({k: joined([o[k] for o in obs]) for k in obs[0]}, joined(reward), joined(terminated), joined(truncated),
            {"final_obs": {k: joined([i["final_obs"][k] for i in info]) for k in info[0]["final_obs"]},
             "success": joined([i["success"] for i in info])})


def by_seed(answer: tuple, seeds: int) -> tuple:
    """A joined env set's step answer, (S*N, ...) arrays, viewed as (S, N, ...) (no copies: the
    env's step returns new arrays every call)."""
    obs, reward, terminated, truncated, info = answer

    def split(array: np.ndarray) -> np.ndarray:
        return array.reshape(seeds, -1, *array.shape[1:])

    return ({k: split(v) for k, v in obs.items()}, split(reward), split(terminated), split(truncated),
            {"final_obs": {k: split(v) for k, v in info["final_obs"].items()}, "success": split(info["success"])})


class GroupAnswer(GroupForward):
    """Answers a group's collection: stackable networks in one stacked pass for all seeds, once
    per seed and distinct input of the collection (`igx.agents.acting`; a seed's own stack of one
    for its few truncated envs); recurrent networks' coroutine requests seed by seed. Parameters
    are stacked once per update (nothing learns while the group collects), in bf16 runs with
    their Linear layers cast to bf16 once (`stacked.for_acting`)."""

    # stackable networks run once per seed and distinct input of a collection; off, on every row
    # of every step (the A/B of `igx bench`, and the plain-loop tests of the collection's records)
    by_distinct_input = True

    def __init__(self, trainers: list[Trainer]):
        self.trainers = trainers
        self.precision = trainers[0].settings.precision
        self.stacks: dict[str, stacked.Params] = {}
        self.tables: dict[str, ActingTable] = {}

    def params(self, network: str) -> stacked.Params:
        if network not in self.stacks:
            networks = [t.networks[network] for t in self.trainers]
            self.stacks[network] = stacked.for_acting(stacked.stack_parameters(networks, trainable=False),
                                                   networks[0], self.precision)
        return self.stacks[network]

    def __call__(self, requests: dict) -> dict:
        """Coroutine requests (recurrent networks): each seed's own network (and the peer it asks
        for beside it), with its memory; in bf16 runs its products in bf16, the answers (the memory
        included) in fp32."""
        answers = {}
        for i, r in requests.items():
            networks = self.trainers[i].networks
            with stacked.precision_context(self.precision):
                outputs = step_with_peer(networks[r.network], networks.get(r.peer), r.obs, r.memory)
            answers[i] = tuple(out.float() if out is not None else None for out in outputs)
        return answers

    def all(self, network, obs):
        if not self.by_distinct_input:
            return self.outputs(network, self.params(network), obs)
        if network not in self.tables:
            table = self.tables[network] = ActingTable(self.trainers[0].networks[network], self.params(network),
                                                       self.precision)
            table.prefill([trainer.acting_inputs.get(network) for trainer in self.trainers])
        return self.tables[network].outputs(obs)

    def keep_met_inputs(self) -> None:
        """Hand each trainer the inputs its seed met in this update's collections, network by
        network: what its next update's tables prefill (and its checkpoint keeps)."""
        for network, table in self.tables.items():
            for trainer, met in zip(self.trainers, table.met_inputs()):
                trainer.acting_inputs[network] = met

    def one(self, seed, network, obs):
        params = {k: v[seed:seed + 1] for k, v in self.params(network).items()}
        logits, values = self.outputs(network, params, {k: v.unsqueeze(0) for k, v in obs.items()})
        return logits[0], values[0]

    def outputs(self, network: str, params: stacked.Params, obs: dict) -> tuple[torch.Tensor, torch.Tensor]:
        with stacked.precision_context(self.precision):
            logits, values, _ = self.trainers[0].networks[network].stacked_outputs(params, obs)
        return logits.float(), values.float()
