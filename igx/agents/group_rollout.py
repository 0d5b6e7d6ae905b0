"""A group's collection of one stream as one (S, N) batch: feed-forward networks.

The collection loop (`igx.agents.rollout.collect_rollouts`) answered for all S seeds at once:
every forward is one stacked pass for all seeds, every env step one step of their env sets
(joined where the env type joins sets); the few bootstrap values of truncated episodes are a
seed's own stack-of-one pass, as they are alone. A trainer alone takes this path with S = 1, so a
seed's rollout does not depend on what else shares its process.

Recurrent networks answer the same loop one seed at a time (`Collector.collection`): their
memory is per seed and step.
"""

from __future__ import annotations

from typing import Protocol

import torch

from igx.agents.rollout import Collector, ForwardOne, Rollout, StepEnvs, collect_rollouts
from igx.agents.sections import section


class GroupForward(Protocol):
    """What the group collection asks of the networks (given by `group.GroupAnswer`)."""

    def all(self, network: str, obs: dict[str, torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
        """(logits (S, N, A), values (S, N)) of every seed's network named `network` on its rows of obs."""

    def one(self, seed: int, network: str, obs: dict[str, torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
        """(logits, values) of seed `seed`'s network alone on (B, ...) rows."""


@torch.no_grad()
def collect_stacked(collectors: list[Collector], network: str, generators: list[torch.Generator],
                    forward: GroupForward, step_envs) -> list[Rollout]:
    """Each collector's rollout of `steps` steps under its data policy; `step_envs(actions (S, N))`
    steps the env sets and answers (obs, reward, terminated, truncated, info), all (S, N, ...)."""
    loop = collect_rollouts(collectors, network, generators)
    request = next(loop)
    while True:
        try:
            request = loop.send(answer(request, forward, step_envs))
        except StopIteration as finished:
            return finished.value


def answer(request, forward: GroupForward, step_envs):
    """The loop's request answered for every seed at once (feed-forward networks: no memory)."""
    if isinstance(request, StepEnvs):
        with section("env_step"):
            return step_envs(request.actions)
    with section("forward"):
        if isinstance(request, ForwardOne):
            return forward.one(request.seed, request.network, request.obs)[1]
        logits, values = forward.all(request.network, request.obs)
        peer_logits = forward.all(request.peer, request.obs)[0] if request.peer is not None else None
    return logits, values, None, peer_logits
