"""A stacked minibatch computed once per distinct input (feed-forward networks).

A Minigrid rollout holds far fewer distinct inputs than rows (a 3x3 view and a remembered
colour): early in training a 256-row minibatch shows a few dozen. The networks' outputs on a
minibatch are computed on each seed's distinct inputs only and gathered back to the rows; the
gather's backward adds the gradients of equal rows, so the loss, its gradient and every update
are those of the full pass in exact arithmetic (tests/agents/test_distinct.py checks them against
the full pass on a real rollout, to rounding).

Rounding must not depend on the group (docs/design.md "The group invariant: results do not depend
on how a run is trained"; docs/decisions.md "A minibatch is computed once per distinct input"): a
seed's products may only take shapes its own data decides. Each seed's distinct count is padded
to a bucket (the next power of two, at least `SMALLEST_BUCKET`), the padding repeats the seed's
own first input, and the seeds of one bucket run as one stack; a seed thus always runs on the
same (bucket, inputs) whichever seeds share its process, and a stack's size does not change a
seed's rounding (the stacked layers are built so: `igx.agents.stacked.kernel_width`). tests/agents/test_together.py
trains a seed alone and in a group of ten, whose seeds fall into different buckets, bit for bit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from igx.agents import stacked

SMALLEST_BUCKET = 8


def bucket_size(count: int) -> int:
    """The padded size of a seed's `count` distinct inputs: a power of two, so that a group's
    seeds share a few shapes, at most twice the work of the exact count."""
    return max(SMALLEST_BUCKET, 1 << max(count - 1, 0).bit_length())


class DistinctInputs:
    """Each seed's samples labelled by distinct input: `labels[s * samples + row]` is
    `s * samples + k` for the seed's k-th distinct input (in the order of the network's keys), and
    `firsts[label]` the flat index of that input's first sample."""

    def __init__(self, network, obs: dict[str, torch.Tensor]):
        seeds, samples = next(iter(obs.values())).shape[:2]
        labels, firsts = [], np.zeros(seeds * samples, dtype=np.int64)
        for seed in range(seeds):
            keys = network.input_keys({k: v[seed].numpy() for k, v in obs.items()})
            _, first, inverse = np.unique(keys, return_index=True, return_inverse=True)
            base = seed * samples
            labels.append(inverse.reshape(-1) + base)
            firsts[base:base + len(first)] = first + base
        self.seeds, self.samples = seeds, samples
        self.labels = torch.from_numpy(np.concatenate(labels))
        self.firsts = torch.from_numpy(firsts)

    def of(self, rows: torch.Tensor) -> "DistinctRows":
        """The minibatch `rows` (flat indices s * samples + row, seed-major, B per seed) as
        buckets of seeds and their distinct inputs."""
        distinct, inverse = torch.unique(self.labels[rows], sorted=True, return_inverse=True)
        owner = torch.div(distinct, self.samples, rounding_mode="floor")
        counts = torch.bincount(owner, minlength=self.seeds)
        first_of_seed = torch.cumsum(counts, 0) - counts  # index in `distinct` of each seed's first
        rank = torch.arange(len(distinct)) - first_of_seed[owner]
        inputs = self.firsts[distinct]  # flat sample indices, seed-major
        buckets, place = stack_buckets([inputs[start:start + count]
                                        for start, count in zip(first_of_seed.tolist(), counts.tolist())])
        # each row's place in the buckets' outputs laid end to end
        gather = (place[owner] + rank)[inverse]
        return DistinctRows(buckets, self.seeds, gather, int(counts.sum()))


def stack_buckets(inputs: list[torch.Tensor]) -> tuple[list["Bucket"], torch.Tensor]:
    """Each seed's distinct inputs (flat sample indices; none: the seed runs nothing) padded to
    its `bucket_size` with its own first input, the seeds of one size as one Bucket; and each
    seed's place, the index of its first output in the buckets' outputs laid end to end."""
    sizes = {seed: bucket_size(len(mine)) for seed, mine in enumerate(inputs) if len(mine)}
    buckets, place, start = [], torch.zeros(len(inputs), dtype=torch.int64), 0
    for size in sorted(set(sizes.values())):
        seeds = [seed for seed, own in sizes.items() if own == size]
        padded = [torch.cat([inputs[s], inputs[s][:1].expand(size - len(inputs[s]))]) for s in seeds]
        buckets.append(Bucket(torch.tensor(seeds), torch.cat(padded), size))
        place[seeds] = start + torch.arange(len(seeds)) * size
        start += len(seeds) * size
    return buckets, place


def bucket_outputs(network, params: stacked.Params, obs: dict[str, torch.Tensor], buckets: list["Bucket"],
                   seeds: int) -> list[tuple]:
    """`network.stacked_outputs` of each bucket's seeds on their inputs: (logits (n, size, A),
    values (n, size), aux logits or None) a bucket. `params` and `obs` hold all `seeds` seeds."""
    pieces = []
    for bucket, mine in zip(buckets, bucket_parameters(params, buckets, seeds)):
        picked = {k: flat_rows(v, bucket.inputs).reshape(len(bucket.seeds), bucket.size, *v.shape[2:])
                  for k, v in obs.items()}
        pieces.append(network.stacked_outputs(mine, picked))
    return pieces


def bucket_parameters(params: stacked.Params, buckets: list["Bucket"], seeds: int) -> list[stacked.Params]:
    """Each bucket's stack of parameters: the buckets' seeds gathered once, in bucket order, and
    split. Gathering each bucket's seeds on its own would, in backward, scatter every bucket's
    gradient into a zero tensor of the whole stack and add those up; a split's backward is one
    concatenation. Where the buckets already hold the seeds in order, the stack is split as it is."""
    order = torch.cat([bucket.seeds for bucket in buckets])
    in_order = len(order) == seeds and bool(torch.equal(order, torch.arange(seeds)))
    gathered = params if in_order else {k: v.index_select(0, order) for k, v in params.items()}
    sizes = [len(bucket.seeds) for bucket in buckets]
    if len(sizes) == 1:
        return [gathered]
    split = {k: v.split(sizes) for k, v in gathered.items()}
    return [{k: parts[i] for k, parts in split.items()} for i in range(len(buckets))]


@dataclass(frozen=True)
class Bucket:
    seeds: torch.Tensor  # (n,) the seeds of the stack
    inputs: torch.Tensor  # (n * size,) flat sample indices: each seed's distinct inputs, padded
    size: int


@dataclass(frozen=True)
class DistinctRows:
    """One minibatch as buckets of distinct inputs, and where each of its rows reads its outputs."""

    buckets: list[Bucket]
    seeds: int
    gather: torch.Tensor  # (S * B,) row -> place in the buckets' outputs laid end to end
    count: int  # distinct inputs over all seeds, before padding

    def outputs(self, network, params: stacked.Params, obs: dict[str, torch.Tensor]):
        """`network.stacked_outputs` on the minibatch's rows: (logits (S, B, A), values (S, B),
        aux logits or None), computed on the distinct inputs. `obs` holds (S, samples, ...)."""
        pieces = bucket_outputs(network, params, obs, self.buckets, self.seeds)
        return tuple(self.rows([piece[i] for piece in pieces]) if pieces[0][i] is not None else None
                     for i in range(3))

    def rows(self, outputs: list[torch.Tensor]) -> torch.Tensor:
        """The buckets' (n, size, ...) outputs laid end to end, read back as (S, B, ...) rows, in
        fp32: the gather's backward adds the gradients of equal rows, a sum bf16 would round at
        every term (a full pass sums them in the products' fp32 accumulators)."""
        table = torch.cat([out.float().reshape(-1, *out.shape[2:]) for out in outputs])
        return table.index_select(0, self.gather).reshape(self.seeds, -1, *table.shape[1:])


def flat_rows(tensor: torch.Tensor, flat_indices: torch.Tensor) -> torch.Tensor:
    """(S, samples, ...) -> (K, ...): the rows at flat indices s * samples + row."""
    return tensor.reshape(-1, *tensor.shape[2:]).index_select(0, flat_indices)
