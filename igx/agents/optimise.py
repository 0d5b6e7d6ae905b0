"""One stream's optimisation: PPO-style epochs of minibatch steps over each seed's own rollout.

`optimise` is the one loop every algorithm and every network runs; a `Learner` is how one
stream's networks of a group take it, in one of two ways:

- `StackedLearner` (feed-forward networks): the seeds' parameters stacked along a seed axis
  (`igx.agents.stacked`), every minibatch step one batched forward and backward pass for all
  seeds, gradients clipped per seed, one stacked Adam; a seed alone is a stack of one;
- `NetworkLearner` (recurrent networks): one seed's own network and optimiser over whole
  sequences (truncated BPTT), the seeds of a group one after another.

Each seed draws its minibatch order from its own generator, in the order it would alone, so a
seed's results do not depend on what else shares its process.
"""

from __future__ import annotations

from typing import Iterator, Protocol

import torch

from igx.agents import spec, stacked
from igx.agents.batching import FlatBatches, flat, make_batches, minibatch_records
from igx.agents.diagnostics import UpdateStats, weights_by_name
from igx.agents.distinct import DistinctInputs
from igx.agents.recurrent import shares_trunk
from igx.agents.sections import section
from igx.agents.settings import Settings
from igx.agents.terms import LOSS_TERMS, MinibatchView, once
from igx.agents.trainer import StreamBatch, Trainer
from igx.agents.weights import WEIGHTS, weighted_loss


class Learner(Protocol):
    """How one stream's networks of a group (S of them, S >= 1) learn from their batches."""

    seeds: int

    def minibatches(self) -> Iterator[torch.Tensor]:
        """One epoch's minibatches, as rows; each seed's drawn from its own generator."""

    def view(self, rows: torch.Tensor) -> MinibatchView:
        """What the loss terms read on `rows`: the networks' outputs now and the records."""

    def step(self, loss: torch.Tensor) -> torch.Tensor:
        """One gradient step on each seed's loss; each seed's gradient norm before clipping."""

    def loss_sum(self) -> torch.Tensor:
        """The zero each loss term's per-step means are summed onto."""

    def finish(self) -> None:
        """Hand what was learned back to the seeds' own networks and optimisers."""


def optimise(learner: Learner, stream: spec.Stream, settings: Settings) -> list[dict[str, float]]:
    """`epochs` passes of minibatch steps; each seed's mean losses and `diag/` statistics."""
    coefficients = {t.name: settings.coefficients[t.coef] for t in stream.losses}
    sums = {t.name: learner.loss_sum() for t in stream.losses}
    stats = UpdateStats()
    steps = 0
    for _ in range(settings.epochs):
        for rows in learner.minibatches():
            with section("forward"):
                mb = learner.view(rows)
            with section("loss_terms"):
                terms = {t.name: LOSS_TERMS[t.name](mb) for t in stream.losses}
                weights = {t.name: WEIGHTS[t.weight](mb, settings.coefficients) for t in stream.losses if t.weight}
            with section("weighted_loss"):
                loss = weighted_loss(terms, coefficients, weights)  # (S,) for stacked seeds
            norms = learner.step(loss)
            for name, term_values in terms.items():
                sums[name] = sums[name] + term_values.detach().mean(dim=-1)
            stats.minibatch(mb, terms, weights_by_name(stream.losses, weights), norms)
            steps += 1
    learner.finish()
    diagnostics = stats.per_seed(learner.seeds)
    return [{**{f"loss/{name}": float(total.reshape(-1)[seed]) / max(steps, 1) for name, total in sums.items()},
             **diagnostics[seed]} for seed in range(learner.seeds)]


def optimise_group(trainers: list[Trainer], column: list[StreamBatch]) -> list[dict[str, float]]:
    """Optimise one stream of every trainer of a group: stacked where the network allows it."""
    stream = column[0].state.stream
    if getattr(trainers[0].networks[stream.network], "stackable", False):
        return optimise(StackedLearner(trainers, column), stream, trainers[0].settings)
    return [optimise(NetworkLearner(trainer, batch), stream, trainer.settings)[0]
            for trainer, batch in zip(trainers, column)]


class StackedLearner:
    """Every seed's feed-forward network as one stack: minibatch rows are flat indices
    s * samples + row into the (S, samples, ...) tensors, each seed's own sample."""

    # the networks run once per distinct input of a minibatch (igx.agents.distinct); off only to
    # measure what that buys (igx bench)
    by_distinct_input = True

    def __init__(self, trainers: list[Trainer], column: list[StreamBatch]):
        settings = trainers[0].settings
        stream = column[0].state.stream
        self.seeds = len(trainers)
        self.generators = [trainer.generator for trainer in trainers]
        self.networks = [trainer.networks[stream.network] for trainer in trainers]
        self.params = stacked.stack_parameters(self.networks)
        self.adam = stacked.StackedAdam([batch.state.optimizer for batch in column], self.networks, self.params)
        self.peer = stacked_peer(trainers, stream.peer)
        rollouts = [batch.rollout for batch in column]
        self.obs = {key: torch.stack([flat(r.obs[key]) for r in rollouts]) for key in rollouts[0].obs}
        per_seed = [minibatch_records(batch.rollout, batch.advantages, batch.returns) for batch in column]
        self.records = {key: torch.stack([flat(seed[key]) for seed in per_seed]) for key in per_seed[0]}
        self.precision = settings.precision
        self.clip_eps, self.max_grad_norm = settings.clip_eps, settings.max_grad_norm
        self.batches = FlatBatches(rollouts[0].num_samples, settings.minibatch_size)
        self.offsets = (torch.arange(self.seeds) * rollouts[0].num_samples).unsqueeze(1)
        self.distinct = DistinctInputs(self.networks[0], self.obs) if self.by_distinct_input else None

    def minibatches(self) -> Iterator[torch.Tensor]:
        for row_sets in zip(*[self.batches.index_sets(generator) for generator in self.generators]):
            yield (torch.stack(row_sets) + self.offsets).reshape(-1)

    def view(self, rows: torch.Tensor) -> MinibatchView:
        compute = self.outputs_on(rows)
        with stacked.precision_context(self.precision):
            logits, values, aux_logits = compute(self.networks[0], self.params)
        return MinibatchView(logits=logits.float(), values=values.float(),
                             aux_logits=aux_logits.float() if aux_logits is not None else None,
                             clip_eps=self.clip_eps, peer=self.peer(compute, self.precision),
                             **{key: stacked.select_rows(value, rows) for key, value in self.records.items()})

    def outputs_on(self, rows: torch.Tensor):
        """How a network runs on the minibatch `rows`: once per distinct input of each seed
        (`igx.agents.distinct`), or on every row where `by_distinct_input` is off."""
        if self.distinct is not None:
            distinct = self.distinct.of(rows)
            return lambda network, params: distinct.outputs(network, params, self.obs)
        picked = {key: stacked.select_rows(value, rows) for key, value in self.obs.items()}
        return lambda network, params: network.stacked_outputs(params, picked)

    def step(self, loss: torch.Tensor) -> torch.Tensor:
        """Gradients of every seed's loss (seeds share no parameter, so one backward of the sum
        gives each its own), clipped per seed, then Adam; parameters no loss term reaches keep no
        gradient."""
        with section("backward"):
            grads = torch.autograd.grad(loss.sum(), list(self.params.values()), allow_unused=True)
        with section("clip_grad_norm"):
            norms = stacked.clip_grad_norms([g for g in grads if g is not None], self.max_grad_norm)
        with section("adam_step"):
            self.adam.step(list(grads))
        return norms

    def loss_sum(self) -> torch.Tensor:
        return torch.zeros(self.seeds)

    def finish(self) -> None:
        self.adam.write_back()
        stacked.write_back(self.networks, self.params)


def gradients_laid_out_as_parameters(network) -> None:
    """Each gradient laid out in memory as its parameter (whose own layout may be transposed:
    `stacked.lay_out_for_stacking`): the fused CPU Adam walks a gradient in its parameter's
    memory order whatever the gradient's strides (`StackedAdam.step` says the same)."""
    for parameter in network.parameters():
        if parameter.grad is not None:
            parameter.grad = stacked.laid_out_as(parameter.grad, parameter)


def stacked_peer(trainers: list[Trainer], peer_name: str | None):
    """A maker of lazily evaluated, cached, gradient-free peer outputs (logits, values) on a
    minibatch, from the peers' parameters as they are now (ELF: the follower just updated);
    `compute` runs a network on the minibatch's rows as the learner does."""
    if peer_name is None:
        return lambda compute, precision: None
    peers = [trainer.networks[peer_name] for trainer in trainers]
    params = stacked.stack_parameters(peers, trainable=False)

    def outputs(compute, precision):
        with torch.no_grad(), stacked.precision_context(precision):
            logits, values, _ = compute(peers[0], params)
        return logits.float(), values.float()

    return lambda compute, precision: once(lambda: outputs(compute, precision))


class NetworkLearner:
    """One seed's own network and optimiser (recurrent networks: minibatches of whole sequences)."""

    seeds = 1

    def __init__(self, trainer: Trainer, batch: StreamBatch):
        settings = trainer.settings
        stream = batch.state.stream
        self.generator = trainer.generator
        self.network = trainer.networks[stream.network]
        self.peer = trainer.networks.get(stream.peer)
        self.optimizer = batch.state.optimizer
        self.obs = {key: flat(value) for key, value in batch.rollout.obs.items()}
        self.records = {name: flat(t) for name, t in minibatch_records(batch.rollout, batch.advantages,
                                                                      batch.returns).items()}
        self.clip_eps, self.max_grad_norm = settings.clip_eps, settings.max_grad_norm
        self.precision = settings.precision
        self.batches = make_batches(self.network, batch.rollout, settings.minibatch_size, settings.recurrence)
        self.peer_shares_trunk = shares_trunk(self.network, self.peer)

    def minibatches(self) -> Iterator[torch.Tensor]:
        return self.batches.index_sets(self.generator)

    def view(self, rows: torch.Tensor) -> MinibatchView:
        features = self.trunk_features(rows) if self.peer_shares_trunk else None
        logits, values, aux_logits = self.outputs(self.network, rows, features)
        return MinibatchView(logits=logits, values=values, aux_logits=aux_logits, clip_eps=self.clip_eps,
                             peer=self.peer_outputs(rows, features), **{k: v[rows] for k, v in self.records.items()})

    def trunk_features(self, rows: torch.Tensor) -> torch.Tensor:
        """The shared trunk's features on the minibatch's sequences, in the run's precision."""
        with stacked.precision_context(self.precision):
            return self.batches.features(self.network, self.obs, rows)

    def outputs(self, network, rows: torch.Tensor, features: torch.Tensor | None = None):
        """(logits, values, aux or None) of `network` on the minibatch (its heads on `features`
        where the trunk's were computed already), its products in the run's precision, the
        outputs fp32 (the loss terms' arithmetic)."""
        with stacked.precision_context(self.precision):
            outputs = self.batches.outputs(network, self.obs, rows) if features is None else network.heads(features)
        return tuple(out.float() if out is not None else None for out in outputs)

    def peer_outputs(self, rows: torch.Tensor, features: torch.Tensor | None = None):
        """The peer network's (logits, values) on the same rows (recurrent: over the same
        sequences, from the memory before each step), gradient-free, computed on first use. A
        peer on the learner's own trunk reads the features the learner's pass computed: the same
        trunk, weights and inputs give the same values, one encoder and LSTM pass fewer."""
        if self.peer is None:
            return None

        def outputs():
            with torch.no_grad():
                return self.outputs(self.peer, rows, None if features is None else features.detach())[:2]

        return once(outputs)

    def step(self, loss: torch.Tensor) -> torch.Tensor:
        self.optimizer.zero_grad(set_to_none=True)
        with section("backward"):
            loss.backward()
        with section("clip_grad_norm"):
            norm = torch.nn.utils.clip_grad_norm_(self.network.parameters(), self.max_grad_norm)
        with section("adam_step"):
            gradients_laid_out_as_parameters(self.network)
            self.optimizer.step()
        return norm

    def loss_sum(self) -> torch.Tensor:
        return torch.zeros((), dtype=torch.float64)  # summed in double, as this path always has

    def finish(self) -> None:
        pass
