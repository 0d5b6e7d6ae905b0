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
    `firsts[label]` the flat index of that input's first sample. Kept as numpy arrays: a minibatch's
    bookkeeping is a few dozen operations on arrays of a few thousand, which numpy runs several
    times faster than torch's per-call dispatch (docs/decisions.md "A minibatch is computed once per
    distinct input")."""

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
        self.labels = np.concatenate(labels)
        self.firsts = firsts

    def of(self, rows: torch.Tensor) -> "DistinctRows":
        """The minibatch `rows` (flat indices s * samples + row, seed-major, B per seed) as
        buckets of seeds and their distinct inputs."""
        distinct, inverse = np.unique(self.labels[rows.numpy()], return_inverse=True)
        owner = distinct // self.samples
        counts = np.bincount(owner, minlength=self.seeds)
        first_of_seed = np.cumsum(counts) - counts  # index in `distinct` of each seed's first
        rank = np.arange(len(distinct)) - first_of_seed[owner]
        # flat sample indices, seed-major: each seed's distinct inputs in `counts` consecutive runs
        buckets, place = stacks_of(self.firsts[distinct], counts, extra_stacks=1)
        # each row's place in the buckets' outputs laid end to end
        gather = (place[owner] + rank)[inverse]
        return DistinctRows(buckets, self.seeds, torch.from_numpy(gather), int(counts.sum()))


def stack_buckets(inputs: list, extra_stacks: int = 0) -> tuple[list["Bucket"], torch.Tensor]:
    """Each seed's distinct inputs (flat sample indices, a tensor or an array each; none: the seed
    runs nothing) padded to its `bucket_size` with its own first input, as stacks of seeds of one
    size (Buckets); and each seed's place, the index of its first output in the buckets' outputs
    laid end to end. `stacks_of` with the seeds' inputs as one array."""
    arrays = [np.asarray(mine, dtype=np.int64).reshape(-1) for mine in inputs]
    flat = np.concatenate(arrays) if arrays else np.zeros(0, dtype=np.int64)
    buckets, place = stacks_of(flat, np.array([len(mine) for mine in arrays], dtype=np.int64), extra_stacks)
    return buckets, torch.from_numpy(place)


def stacks_of(flat: np.ndarray, counts: np.ndarray, extra_stacks: int = 0) -> tuple[list["Bucket"], np.ndarray]:
    """`stack_buckets` of seeds whose distinct inputs lie in `flat` one seed after another,
    `counts[s]` of seed s's; `place` as an array.

    Two ways to stack, the same arithmetic (a seed's rounding does not depend on its stack): all
    seeds of one size as one stack, whose parameters are gathered out of the group's stack; or one
    stack per run of consecutive seeds of one size, whose parameters are views of it (no gather;
    `bucket_parameters`). Runs are taken where they need at most `extra_stacks` stacks more than
    sizes: a minibatch step (1) gathers with gradient, a gather whose backward (a zero tensor and
    an index_add per parameter) costs more than one more small pass; acting (0) gathers without.
    """
    counts_list = counts.tolist()
    sizes = {seed: bucket_size(count) for seed, count in enumerate(counts_list) if count}
    by_size = [[seed for seed, own in sizes.items() if own == size] for size in sorted(set(sizes.values()))]
    runs = seed_runs(sizes)
    stacks = runs if len(runs) <= len(by_size) + extra_stacks else by_size
    starts = np.cumsum(counts) - counts
    buckets, place, start = [], np.zeros(len(counts_list), dtype=np.int64), 0
    for seeds in stacks:
        size = sizes[seeds[0]]
        mine = np.array(seeds, dtype=np.int64)
        column = np.arange(size)
        # row j of seed s: its j-th input, past its count its first (the padding repeats it)
        picked = starts[mine, None] + np.where(column < counts[mine, None], column, 0)
        buckets.append(Bucket(tuple(seeds), torch.from_numpy(flat[picked].reshape(-1)), size))
        place[mine] = start + np.arange(len(seeds)) * size
        start += len(seeds) * size
    return buckets, place


def seed_runs(sizes: dict[int, int]) -> list[list[int]]:
    """The seeds (in order) as maximal runs of consecutive seed numbers of one bucket size."""
    runs: list[list[int]] = []
    for seed in sorted(sizes):
        if runs and runs[-1][-1] == seed - 1 and sizes[runs[-1][-1]] == sizes[seed]:
            runs[-1].append(seed)
        else:
            runs.append([seed])
    return runs


def bucket_outputs(network, params: stacked.Params, obs: dict[str, torch.Tensor], buckets: list["Bucket"],
                   seeds: int) -> list[tuple]:
    """`network.stacked_outputs` of each bucket's seeds on their inputs: (logits (n, size, A),
    values (n, size), aux logits or None) a bucket. `params` and `obs` hold all `seeds` seeds."""
    pieces = []
    for bucket, mine in zip(buckets, bucket_parameters(params, buckets, seeds)):
        picked = {k: flat_rows(v, bucket.inputs).reshape(len(bucket.seed_ids), bucket.size, *v.shape[2:])
                  for k, v in obs.items()}
        pieces.append(network.stacked_outputs(mine, picked))
    return pieces


def bucket_parameters(params: stacked.Params, buckets: list["Bucket"], seeds: int) -> list[stacked.Params]:
    """Each bucket's stack of parameters. Buckets of consecutive seeds in seed order (runs) take
    views of the group's stack: one split, whose backward is one concatenation, and the seeds
    between them (no inputs) split off unused. Otherwise the buckets' seeds are gathered once, in
    bucket order, and split: gathering each bucket's seeds on its own would, in backward, scatter
    every bucket's gradient into a zero tensor of the whole stack and add those up."""
    pieces = run_pieces(buckets, seeds)
    if pieces is not None:
        sizes, used = pieces
        split = {k: v.split(sizes) if len(sizes) > 1 else (v,) for k, v in params.items()}
        return [{k: parts[i] for k, parts in split.items()} for i in used]
    order = torch.tensor([seed for bucket in buckets for seed in bucket.seed_ids], dtype=torch.int64)
    gathered = {k: v.index_select(0, order) for k, v in params.items()}
    sizes = [len(bucket.seed_ids) for bucket in buckets]
    split = {k: v.split(sizes) for k, v in gathered.items()}
    return [{k: parts[i] for k, parts in split.items()} for i in range(len(buckets))]


def run_pieces(buckets: list["Bucket"], seeds: int) -> tuple[list[int], list[int]] | None:
    """Where every bucket holds consecutive seeds and the buckets follow in seed order: the sizes
    that split the stack of `seeds` into the buckets and the seeds between them, and which pieces
    are the buckets'. None otherwise."""
    sizes, used, at = [], [], 0
    for bucket in buckets:
        first, count = bucket.seed_ids[0], len(bucket.seed_ids)
        if first < at or bucket.seed_ids != tuple(range(first, first + count)):
            return None
        if first > at:
            sizes.append(first - at)
        used.append(len(sizes))
        sizes.append(count)
        at = first + count
    if at < seeds:
        sizes.append(seeds - at)
    return sizes, used


@dataclass(frozen=True)
class Bucket:
    seed_ids: tuple[int, ...]  # the seeds of the stack, in order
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
